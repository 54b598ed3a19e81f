"""The endgame and the classification of endpoints: at infinity by valuation, scale-free
non-singularity, singular roots only where they solve the system, multiplicities."""

import numpy as np
import pytest

from homotopy import PathStatus, PolynomialSystem, parse_system, solve
from homotopy.endgame import EndgameOptions, infinity_valuation, valuation_waypoints
from homotopy.homotopy import homogenize

from .test_engine import EPS, cyclic

ST = {s: i for i, s in enumerate(PathStatus)}


def wilkinson(d, scale=1.0):
    """prod_{k=1..d} (x - k / scale): the Wilkinson polynomial in the variable x = scale * y."""
    c = np.poly(np.arange(1, d + 1) / scale).real
    return PolynomialSystem([[[d - k] for k in range(d + 1)]], [c])


def winding_family(d):
    """The winding-number family of HomotopyContinuation.jl's endgame tests
    (test/endgame_test.jl): d + 1 finite roots, the other (d + 1)^2 - d - 1 total-degree
    paths diverge along branches of fractional valuation."""
    a = [0.257, -0.139, -1.73, -0.199, 1.79, -1.32]
    return parse_system([f"({a[0]}*x^{d} + ({a[1]})*y)*({a[2]}*x + ({a[3]})*y) + 1",
                         f"({a[0]}*x^{d} + ({a[1]})*y)*({a[4]}*x + ({a[5]})*y) + 1"], "x, y")


# ----------------------------------------------------------------------------- valuation
def _measure(fn, options=EndgameOptions()):
    t = valuation_waypoints(options).real
    return fn(np.where(t > 0, t, 1e-300))[None, None, :]


@pytest.mark.parametrize("c", [1, 2, 3, 7, 8, 16])
def test_valuation_sees_divergence_up_to_its_winding_number(c):
    # |h| / |x| ~ 0.5 t^(1/c) (1 + t^(1/c)): a branch to infinity of winding number c
    m = _measure(lambda t: 0.5 * t ** (1 / c) * (1 + t ** (1 / c)))
    K = m.shape[-1] - 1
    div, v, last = infinity_valuation(m, np.array([[K - 1]]), np.array([[True]]))
    assert abs(v[0, 0] - 1 / c) < 0.25 / c
    # at infinity when the decay is at least min_valuation (0.1: winding numbers up to 10);
    # a slower one (1/16) gets no verdict here (the endgame and the re-tracks decide)
    assert div[0, 0] == (c <= 8)


@pytest.mark.parametrize("c", [1, 2, 4, 8, 16])
def test_valuation_leaves_finite_ends_of_any_winding_number_alone(c):
    # m -> 0.2 along t^(1/c): a finite (possibly singular) end (m = |h| / |x| <= 1)
    m = _measure(lambda t: 0.2 + 0.7 * t ** (1 / c))
    K = m.shape[-1] - 1
    div, v, _ = infinity_valuation(m, np.array([[K - 1]]), np.array([[True]]))
    assert not div[0, 0] and v[0, 0] < 1 / c     # decaying to 0, not steady
    # the same for a path that stalled anywhere below the endgame radius
    for seg in range(2, K):
        div, _, _ = infinity_valuation(m, np.array([[seg]]), np.array([[False]]))
        assert not div[0, 0]


def test_valuation_of_a_path_that_stalled_early_uses_its_last_point():
    # decay like t^3 seen at t = 0.1, 0.01 and at the stall point t = 2e-3: at infinity
    m = _measure(lambda t: 1e-2 * (10 * t) ** 3)
    div, _, last = infinity_valuation(m, np.array([[2]]), np.array([[False]]),
                                      final_measure=np.array([[1e-2 * 0.02 ** 3]]), final_t=np.array([[2e-3]]))
    assert div[0, 0] and last[0, 0] == 2
    # without the stall point two waypoints give a single estimate: no verdict
    div, _, _ = infinity_valuation(m, np.array([[2]]), np.array([[False]]))
    assert not div[0, 0]


def _mixed_paths(n_paths, rng):
    """Valuation inputs of many kinds of paths at once: diverging with winding numbers 1-3,
    finite, stalled anywhere (with and without a stall point), rounding-level decays."""
    t = valuation_waypoints(EndgameOptions()).real
    t = np.where(t > 0, t, 1e-300)
    K = len(t) - 1
    kind = rng.integers(0, 4, n_paths)
    c = rng.integers(1, 4, n_paths)[:, None]
    m = np.where((kind == 0)[:, None], 0.5 * t ** (1.0 / c),
                 np.where((kind == 1)[:, None], 0.2 + 0.7 * t ** (1.0 / c),
                          np.where((kind == 2)[:, None], 1e-3 * t ** 2, 0.3 * (1 + 1e-9 * rng.standard_normal(K + 1)))))
    seg = rng.integers(0, K + 1, n_paths)
    reached = rng.random(n_paths) < 0.5
    t_stop = 10.0 ** -rng.uniform(1, 11, n_paths)
    final = m[:, -2] * rng.uniform(0.01, 1.0, n_paths)
    return m[None], seg[None], reached[None], final[None], t_stop[None]


def test_valuation_judges_every_path_on_its_own():
    # the verdict of a path does not depend on the other paths of the batch (nor on its shape):
    # each path alone, and the batch reshaped to (paths, 1), give the batch's verdict
    m, seg, reached, final, t_stop = _mixed_paths(60, np.random.default_rng(5))
    div, v, last = infinity_valuation(m, seg, reached, final_measure=final, final_t=t_stop)
    assert div.any() and not div.all()           # both verdicts occur
    for j in range(m.shape[1]):
        d1, v1, l1 = infinity_valuation(m[:, j:j + 1], seg[:, j:j + 1], reached[:, j:j + 1],
                                        final_measure=final[:, j:j + 1], final_t=t_stop[:, j:j + 1])
        assert d1[0, 0] == div[0, j] and l1[0, 0] == last[0, j]
        assert np.array_equal(v1[0, 0], v[0, j], equal_nan=True)
    d2, v2, l2 = infinity_valuation(m.reshape(60, 1, -1), seg.reshape(60, 1), reached.reshape(60, 1),
                                    final_measure=final.reshape(60, 1), final_t=t_stop.reshape(60, 1))
    assert np.array_equal(d2.ravel(), div.ravel()) and np.array_equal(l2.ravel(), last.ravel())
    assert np.array_equal(v2.ravel(), v.ravel(), equal_nan=True)


def test_clearly_finite_never_contradicts_the_valuation():
    # its True means infinity_valuation finds no path diverging, on batches of every kind of
    # path that reached the last waypoint (also decays within rounding of the threshold ratio)
    from homotopy.endgame import clearly_finite
    o = EndgameOptions()
    t = valuation_waypoints(o).real
    t = np.where(t > 0, t, 1e-300)
    K = len(t) - 1
    rng = np.random.default_rng(11)
    seen = {True: 0, False: 0}
    for _ in range(400):
        P = int(rng.integers(1, 6))
        v = rng.choice([0.0, 1e-3, o.min_valuation * (1 - 1e-9), o.min_valuation, 0.3, 1.0], size=(P, 1))
        m = rng.uniform(0.05, 1, (P, 1)) * t ** v * (1 + rng.choice([0, 1e-12, 1e-3], size=(P, 1))
                                                      * rng.standard_normal((P, K + 1)))
        m = m[None]
        ans = clearly_finite(m, o)
        seen[ans] += 1
        div, _, _ = infinity_valuation(m, np.full((1, P), K - 1), np.zeros((1, P), dtype=bool), o,
                                       m[..., -2], np.full((1, P), t[-2] + 0j))
        if ans:
            assert not div.any()
    assert seen[True] > 20 and seen[False] > 20
    # a finite end with a converged measure is decided here, a diverging one is not
    assert clearly_finite((0.2 + 0.7 * t)[None, None], o)
    assert not clearly_finite((0.5 * t ** 0.5)[None, None], o)
    assert not clearly_finite(np.full((1, 1, K + 1), 1e-7), o)      # below infinity_floor


@pytest.mark.parametrize("case", ["sextic", "winding", "double_root"])
def test_first_pass_verdict_is_the_verdict_on_the_returned_state(case):
    # _checkpoint_pass hands its valuation verdict to the pipeline instead of judging the
    # returned state again: where it does, the verdict must be the one infinity_valuation
    # gives on that state
    from homotopy import SolverOptions
    from homotopy.solve import _checkpoint_pass
    from homotopy.tracker import DEFAULT, TrackCode, track_waypoints
    from tests.homotopy.test_tracker import gamma_homotopy
    f = {"sextic": PolynomialSystem([[[6 - k] for k in range(7)]], [np.arange(1.0, 8.0)]),
         "winding": winding_family(4),
         "double_root": PolynomialSystem([[[3], [2], [1], [0]]], [[1.0, 0.0, -3.0, 2.0]])}[case]
    mode = "total_degree" if case == "winding" else "multihomogeneous"
    h, X0 = gamma_homotopy(f, mode, 3)
    ws = homogenize(f, mode, np.random.default_rng(3))        # (its infinity measure)
    opts, eg = SolverOptions(), EndgameOptions()
    st_, _, m_wp, valuation = _checkpoint_pass(track_waypoints, h, X0,
                                               valuation_waypoints(eg), DEFAULT, None, None, opts, eg,
                                               ws.infinity, None, (1e-9, 1e8, 1e-8), None)
    div, _, last = infinity_valuation(m_wp, st_.segment, st_.code == TrackCode.REACHED, eg, m_wp[..., -1], st_.t)
    if valuation is not None:
        assert np.array_equal(valuation[0], div) and np.array_equal(valuation[1], last)
    else:     # some path stopped below the last waypoint: the pipeline judges again
        assert ((st_.code != TrackCode.REACHED) & (st_.segment > eg.valuation_points)).any()
    if case == "winding":
        assert div.any()                         # diverging paths are among them
        assert valuation is not None and valuation[0].any()   # handed over, with them


# ----------------------------------------------------------------------------- at infinity
@pytest.mark.parametrize("d", [2, 4, 6])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_winding_family_diverging_paths_are_at_infinity_not_singular(d, seed):
    f = winding_family(d)
    r = solve(f, start_system="total_degree", seed=seed)
    assert r.n_success == d + 1
    assert r.n_at_infinity == (d + 1) ** 2 - d - 1
    assert r.n_singular == 0 and r.n_failed == 0
    Z = r.solutions()
    F, J = f.evaluate_and_jacobian(Z)
    assert len(np.unique(np.round(Z, 6), axis=0)) == d + 1


@pytest.mark.parametrize("start", ["total_degree", "multihomogeneous"])
def test_paths_reaching_a_regular_point_at_infinity_are_not_roots(start):
    # HomotopyContinuation.jl's endgame tests ("Beyond Polyhedral Homotopy Example"): two finite
    # roots; the other two paths reach t = 0 at non-singular points of the homogenised system
    # with h = 0, which the tracker's own verdict finds good
    f = parse_system(["2.3*x^2 + 1.2*y^2 + 3*x - 2*y + 3", "2.3*x^2 + 1.2*y^2 + 5*x + 2*y - 5"], "x, y")
    for seed in (0, 1, 2):
        r = solve(f, start_system=start, seed=seed)
        assert r.n_success == 2 and r.n_at_infinity == 2
        assert np.abs(r.solutions()).max() < 10


def test_cyclic6_every_path_has_a_verdict():
    # cyclic-6: 156 isolated roots (Björck-Fröberg 1991); the other 564 of the 720
    # total-degree paths go to infinity (HomotopyContinuation.jl reports the same split)
    r = solve(cyclic(6), start_system="total_degree", seed=1)
    assert r.n_success == 156 and r.n_at_infinity == 564 and r.n_failed == 0 and r.n_singular == 0
    assert r.jumps_detected == 0 and not r.retracked.any()


# ----------------------------------------------------------------------------- scale
@pytest.mark.parametrize("d", [10, 12])
@pytest.mark.parametrize("scale", [1.0, 10.0])
def test_wilkinson_roots_found_whatever_the_scale_of_x(d, scale):
    f = wilkinson(d, scale)
    r = solve(f, seed=1)
    assert r.n_success == d and r.n_paths == d
    z = r.solutions().ravel()
    order = np.argsort(z.real)
    k = np.arange(1, d + 1) / scale
    # the relative condition of the root k of sum c_t x^t: sum |c_t| k^t / (|f'(k)| k); the
    # condition the result reports bounds the error too (at the representative it was refined in)
    c = np.abs(f.term_coefficients)
    e = f.term_exponents[:, 0]
    S = (c[None, :] * np.abs(k[:, None]) ** e[None, :]).sum(axis=1)
    df = np.polyval(np.polyder(np.poly(k).real), k)
    kappa = np.maximum(S / (np.abs(df) * k), r.condition[r.is_success][order])
    assert (np.abs(z[order] - k) <= 64 * EPS * kappa * k).all()
    assert r.n_real == d


def test_scaled_quality_is_invariant_under_scaling_of_the_variables():
    rng = np.random.default_rng(0)
    f = parse_system(["x^2 + 3*x*y - 2", "y^3 - x + 1"], "x, y")
    g = parse_system(["100*u^2 + 300*u*v - 2", "1000*v^3 - 10*u + 1"], "u, v")        # x = 10 u, y = 10 v
    X = rng.standard_normal((5, 3)) + 1j * rng.standard_normal((5, 3))
    rf, cf = homogenize(f).scaled_quality(X)
    rg, cg = homogenize(g).scaled_quality(X * [0.1, 0.1, 1])
    # the same numbers up to the rounding of the scaled coefficients and points (a few eps
    # relative, amplified by the condition number in the SVD's smallest singular value)
    assert np.allclose(rf, rg, rtol=64 * EPS) and np.allclose(cf, cg, rtol=64 * EPS * cf.max())
    # the residual does not change either when the variables are scaled differently
    h = parse_system(["100*u^2 + 3000*u*v - 2", "1000000*v^3 - 10*u + 1"], "u, v")   # x = 10 u, y = 100 v
    rh, _ = homogenize(h).scaled_quality(X * [0.1, 0.01, 1])
    assert np.allclose(rf, rh, rtol=64 * EPS)


# ----------------------------------------------------------------------------- singular ends
@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_eightfold_root_found_by_every_path_with_winding_number_eight(seed):
    r = solve(parse_system(["(x - 10)^8"], "x"), start_system="total_degree", seed=seed)
    assert r.n_singular == 8 and (r.winding_number == 8).all()
    # an 8-fold root perturbed by eps in its coefficients moves by about eps^(1/8) relative
    assert np.abs(r.solutions(only_nonsingular=False) - 10).max() <= 10 * 8 * EPS ** (1 / 8)


def test_no_singular_endpoint_that_is_not_a_root():
    # wood (total degree, 36 paths): 9 isolated roots (Moré, Garbow, Hillstrom 1981's
    # Wood function's gradient); nothing singular
    f = parse_system(["200*x1^3 - 200*x1*x2 + x1 - 1", "-100*x1^2 + 110.1*x2 + 9.9*x4 - 20",
                      "180*x3^3 - 180*x3*x4 + x3 - 1", "-90*x3^2 + 9.9*x2 + 100.1*x4 - 20"], "x1, x2, x3, x4")
    for seed in (0, 1, 2):
        r = solve(f, start_system="total_degree", seed=seed)
        assert r.n_success == 9 and r.n_singular == 0 and r.n_at_infinity == 27


# ----------------------------------------------------------------------------- multiplicities
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_multiplicities_of_clustered_endpoints(seed):
    # Griewank & Osborne (1983): (0, 0) of multiplicity 3; total degree 6, the rest at infinity
    f = parse_system(["29/16*x^3 - 2*x*y", "y - x^2"], "x, y")
    r = solve(f, start_system="total_degree", seed=seed)
    assert r.n_distinct == 1 and r.multiplicities().tolist() == [3] and r.multiplicities_consistent().all()
    assert r.n_at_infinity == 3 and r.n_failed == 0
    # a triple root computed in double precision: about eps^(1/3) from the truth
    assert np.abs(r.distinct_solutions()).max() <= 8 * EPS ** (1 / 3)
    # ((x - 1)^2 + y, y^2): the point (1, 0) of multiplicity 4 takes all 4 paths
    g = parse_system(["(x - 1)^2 + y", "y^2"], "x, y")
    r = solve(g, start_system="total_degree", seed=seed)
    assert r.multiplicities().tolist() == [4] and np.allclose(r.distinct_solutions(), [[1, 0]], atol=1e-3)


@pytest.mark.parametrize("eqs, variables, expected, roots", [
    # B.H. Dayton, Z. Zeng, "Computing the multiplicity structure in solving polynomial systems",
    # ISSAC 2005: mth191 has (1,0,0), (0,1,0), (0,0,1) of multiplicity 4 and 15 simple roots
    ("x^3 + y^2 + z^2 - 1; x^2 + y^3 + z^2 - 1; x^2 + y^2 + z^3 - 1", "x y z", {1: 15, 4: 3},
     [(1, 0, 0), (0, 1, 0), (0, 0, 1)]),
    # ibid., cbms1: the origin of multiplicity 11 and 16 simple roots (27 = 11 + 16 paths)
    ("x^3 - y*z; y^3 - x*z; z^3 - x*y", "x y z", {1: 16, 11: 1}, [(0, 0, 0)]),
    # ibid., dz2: (0, 0, 0) and (0, 0, -1), each of multiplicity 16 (cycles of winding 4 and 12)
    ("x^4; x^2*y + y^4; z + z^2 - 7*x^3 - 8*x^2", "x y z", {16: 2}, [(0, 0, 0), (0, 0, -1)]),
])
def test_published_multiplicities(eqs, variables, expected, roots):
    f = parse_system(eqs, variables)
    r = solve(f, start_system="total_degree", seed=1)
    m = r.multiplicities()
    assert {int(k): int((m == k).sum()) for k in np.unique(m)} == expected
    assert r.multiplicities_consistent().all() and r.n_failed == 0
    Z = r.distinct_solutions()
    for p in roots:
        k = np.argmin(np.linalg.norm(Z - np.array(p), axis=1))
        # a root of multiplicity mu computed in double precision: within about eps^(1/mu)
        assert np.linalg.norm(Z[k] - np.array(p)) <= 16 * EPS ** (1 / m[k])


def test_distinct_solutions_agree_with_solutions_and_merge_clusters():
    # (x - 1)^2 (x + 2): a double root (two paths, winding number 2) and a simple one
    f = PolynomialSystem([[[3], [1], [0]]], [[1.0, -3.0, 2.0]])
    r = solve(f, seed=2)
    order = np.argsort(r.distinct_solutions().real.ravel())
    assert np.allclose(r.distinct_solutions().ravel()[order], [-2, 1], atol=1e-6)
    assert r.multiplicities()[order].tolist() == [1, 2]
    assert np.array_equal(r.distinct_solutions(only_nonsingular=True), r.solutions())
    assert r.distinct_solutions(only_real=True).dtype == float
    labels = r.solution_labels()
    assert (labels[r.is_finite_root] >= 0).all() and len(set(labels[r.status == ST[PathStatus.SINGULAR]])) == 1
    d = r.to_dict()
    assert sorted(d["multiplicities"]) == [1, 2] and d["n_distinct"] == 2


# ----------------------------------------------------------------------------- positive dimension
def test_positive_dimensional_components_are_reported_as_such():
    # cyclic-4: its solutions are two curves (Björck-Fröberg); none is an isolated root
    r = solve(cyclic(4), start_system="total_degree", seed=1)
    assert r.n_positive_dimensional == 20 and r.n_singular == 0 and r.n_success == 0 and r.n_distinct == 0
    # a circle counted twice over: every finite end lies on it
    f = parse_system(["x^2 + y^2 - 1", "(x^2 + y^2 - 1)*(x - y)"], "x, y")
    r = solve(f, start_system="total_degree", seed=0)
    pos = r.status == ST[PathStatus.POSITIVE_DIMENSIONAL]
    assert pos.sum() == r.n_paths - r.n_at_infinity and pos.sum() > 0
    Z = r.solutions_all[pos]
    assert np.abs(Z[:, 0] ** 2 + Z[:, 1] ** 2 - 1).max() <= 1e-6
    # isolated multiple roots are not: the double root above, the 8-fold root (x - 10)^8
    assert not homogenize(parse_system(["(x - 10)^8"], "x")).on_positive_dimensional(np.array([[10.0, 1.0]])).any()


# ----------------------------------------------------------------------------- no silent miss
def _loose():
    from homotopy import SolverOptions, TrackerOptions
    # a tracker far too loose for cyclic-5 (jumps and lost roots), and no repair rounds
    loose = TrackerOptions(target_correction=0.3, max_correction=0.9, max_contraction=0.9, growth=4.0,
                           max_steps=30)
    return SolverOptions(tracker=loose, max_repair_rounds=0)


def test_expected_count_triggers_retracking_until_every_root_is_found():
    # cyclic-5: 70 isolated roots (Björck-Fröberg 1991)
    f = cyclic(5)
    plain = solve(f, start_system="total_degree", seed=1, options=_loose())
    assert plain.n_distinct < 70 and plain.shortfall == 0 and plain.expected is None
    r = solve(f, start_system="total_degree", seed=1, options=_loose(), expected=70)
    assert r.n_distinct == 70 and r.n_found == 70 and r.shortfall == 0
    assert r.retracked.any() and r.n_steps > plain.n_steps
    Z = r.distinct_solutions()
    from .test_engine import term_scale
    assert (np.abs(f.evaluate(Z)).max(axis=-1) <= 64 * EPS * term_scale(f, Z)).all()


def test_a_shortfall_that_remains_is_reported():
    from dataclasses import replace
    f = cyclic(5)
    r = solve(f, start_system="total_degree", seed=1, options=replace(_loose(), shortfall_rounds=0),
              expected=70)
    assert r.shortfall == 70 - r.n_found > 0
    assert "missing" in repr(r) and r.to_dict()["shortfall"] == r.shortfall


def test_time_limit_leaves_paths_with_their_own_status():
    from homotopy import SolverOptions
    # a limit that has passed before the first block: no path is tracked, and every one says so
    r = solve(cyclic(6), start_system="total_degree", seed=1,
              options=SolverOptions(time_limit=1e-9, time_block=64))
    assert r.n_time_limit == r.n_paths == r.n_failed and set(r.status_names()) == {"time_limit"}
    assert r.n_steps == 0 and "time limit: 720" in repr(r)
    with pytest.raises(ValueError, match="time_limit"):
        solve(cyclic(4), time_limit=0)
    with pytest.raises(ValueError, match="expected"):
        solve(cyclic(4), expected=-1)


def test_time_limit_keeps_the_blocks_finished_before_it(monkeypatch):
    """With a limit, the first pass takes each block of paths to t = 0 before the next starts:
    a limit that passes during the solve keeps the roots found so far (the two stages over every
    path had left none).  The clock is replaced by a count of blocks, so the test does not
    depend on the machine's speed."""
    import sys
    from homotopy import SolverOptions
    S = sys.modules["homotopy.solve"]
    started = [0]
    block = S._checkpoint_block

    def counted(*a, **k):
        started[0] += 1
        return block(*a, **k)
    monkeypatch.setattr(S, "_checkpoint_block", counted)
    monkeypatch.setattr(S, "_past", lambda deadline: deadline is not None and started[0] >= 2)
    g = parse_system("; ".join(f"x{i}^2 - {i + 2}" for i in range(10)), ", ".join(f"x{i}" for i in range(10)))
    r = solve(g, seed=0, options=SolverOptions(time_limit=3600.0, time_block=256))
    assert r.n_success == 256 and r.n_time_limit == 1024 - 256        # the first block, finished
    Z = r.solutions()
    assert np.allclose(Z ** 2, np.arange(2, 12), rtol=1e-12)


def test_chart_measures_at_points_where_the_scaled_jacobian_overflows():
    # a limit with h = 1e-200 is a finite point of the chart whose terms overflow: no number
    # there (the SVD of a matrix with NaN raised LinAlgError), and the other points still measured
    ws = homogenize(parse_system(["29/16*x^3 - 2*x*y", "y - x^2"], "x, y"))
    X = np.array([[1.0, 1.0, 1e-200], [0.3, 0.2, 1.0]], dtype=complex)
    rr, rc = ws.scaled_quality(X)
    assert rc[0] == np.inf and np.isfinite(rc[1]) and np.isfinite(rr[1])
    assert not ws.on_positive_dimensional(X).any()


def test_incomplete_cycles_counts_every_end_of_the_instance_and_the_images():
    from homotopy.cycles import incomplete_cycles
    S, OK = 1, 0                                       # singular, success codes
    a, b = np.array([1.0, 1.0]) / np.sqrt(2), np.array([1.0, -1.0]) / np.sqrt(2)
    x = np.stack([a, a, b, b + 1e-3])[None].astype(complex)          # (1, 4, 2)
    groups = [(0, 1)]
    status = np.array([[S, S, S, OK]])
    # two ends of winding 2 at a: a whole cycle; one of winding 2 at b (the other end 1e-3 off)
    w = np.array([[2, 2, 2, 1]])
    inc = incomplete_cycles(x, status, w, np.ones((1, 4), dtype=bool), groups, 1e-8, None, S, OK)
    assert inc.tolist() == [[False, False, True, False]]
    # winding 3 at a held by two ends: incomplete for both
    inc = incomplete_cycles(x, status, np.array([[3, 3, 2, 1]]), np.ones((1, 4), dtype=bool), groups, 1e-8,
                            None, S, OK)
    assert inc.tolist() == [[True, True, True, False]]
    # the image of the end at b under the swap of the coordinates is -b ~ b: its cycle's other path
    swap = lambda X: X[..., ::-1]
    inc = incomplete_cycles(x, status, w, np.ones((1, 4), dtype=bool), groups, 1e-8, swap, S, OK)
    assert inc.tolist() == [[False, False, False, False]]


@pytest.mark.parametrize("seed", [1, 2, 3, 4, 5, 7, 8, 10])
def test_double_root_next_to_a_simple_one_is_not_reported_at_their_centroid(seed):
    # (x - 1)^2 (x - 1.001) (x + 2): loops that enclose the three branches near 1 agree on their
    # mean 1.000333 (tiny residual) with winding number 3, held by the two paths of the double
    # root only (the cycle is incomplete), or by three paths (seeds 3 and 10: a complete cycle
    # around the cluster, the simple root's path among them); their samples' principal part
    # rejects the mean, and the deeper endgame in adaptive precision finds 1 (seed 7 lost a path
    # and seed 8 put the double root at 1.001 before the principal part was tested)
    r = solve(parse_system("(x-1)^2*(x-1.001)*(x+2) = 0", "x"), seed=seed)
    assert r.n_failed == 0
    roots = r.distinct_solutions()[:, 0]
    mult = r.multiplicities()
    order = np.argsort(roots.real)
    truth = np.array([-2.0, 1.0, 1.001])
    assert len(roots) == 3
    # a double root computed to sqrt(eps) relative accuracy at worst; the false one was 3.3e-4 off
    assert np.all(np.abs(roots[order] - truth) <= 64 * np.sqrt(EPS))
    assert mult[order].tolist() == [1, 2, 1]
    assert all(p.winding_number == 2 for p in r.paths if p.status == PathStatus.SINGULAR)
