"""Tests of the homotopy engine on systems with known answers."""

import json
import re

import numpy as np
import pytest

from homotopy import (CONSERVATIVE, FAST, PathStatus, PolynomialSystem, SolverOptions,
                      TrackerOptions, VariableGroup, best_grouping, homogenize,
                      linear_product_start_system, multihomogeneous_bezout_number, parameter_homotopy,
                      solve, system_bounds, total_degree_bezout_number, total_degree_start_system)
from homotopy.homotopy import random_patches


# ----------------------------------------------------------------------------- helpers
def univariate(coeffs):
    """PolynomialSystem for sum c_k x^(deg - k) (numpy.roots order)."""
    deg = len(coeffs) - 1
    return PolynomialSystem([[[deg - k] for k in range(deg + 1)]], [coeffs])


def random_bilinear(rng, real=True):
    """Six random bilinear equations on P^3 x P^3."""
    exps, coefs = [], []
    ii, jj = np.meshgrid(range(4), range(4), indexing="ij")
    e = np.zeros((16, 8), dtype=int)
    e[np.arange(16), ii.ravel()] = 1
    e[np.arange(16), 4 + jj.ravel()] = 1
    for _ in range(6):
        c = rng.standard_normal(16)
        if not real:
            c = c + 1j * rng.standard_normal(16)
        exps.append(e)
        coefs.append(c)
    return PolynomialSystem(exps, coefs, groups=[VariableGroup((0, 1, 2, 3), True),
                                                 VariableGroup((4, 5, 6, 7), True)])


def cyclic(n):
    """The cyclic-n system (Björck-Fröberg)."""
    exps, coefs = [], []
    for k in range(1, n):
        rows = []
        for i in range(n):
            e = np.zeros(n, dtype=int)
            e[[(i + j) % n for j in range(k)]] = 1
            rows.append(e)
        exps.append(np.array(rows))
        coefs.append(np.ones(n))
    e = np.ones((2, n), dtype=int)
    e[1] = 0
    exps.append(e)
    coefs.append(np.array([1.0, -1.0]))
    return PolynomialSystem(exps, coefs)


EPS = np.finfo(float).eps


def term_scale(f, X):
    """Per point, max_k sum_t |c_t| |x^e_t|: the size of the terms whose rounding makes up a
    double-precision residual of F at X (rows of points)."""
    ax = np.abs(np.asarray(X))
    terms = np.abs(f.term_coefficients) * np.prod(ax[..., None, :] ** f.term_exponents, axis=-1)
    return np.max([terms[..., f.term_equation == k].sum(axis=-1) for k in range(f.n_equations)], axis=0)


def match(found, expected, tol=1e-8):
    """Every expected root is within tol of exactly one found root."""
    found = np.asarray(found).reshape(len(found), -1)
    expected = np.asarray(expected).reshape(len(expected), -1)
    D = np.linalg.norm(found[:, None, :] - expected[None, :, :], axis=-1)
    return (D.min(axis=0) < tol).all() and ((D < tol).sum(axis=0) == 1).all()


# ----------------------------------------------------------------------------- systems
def test_evaluation_matches_direct_formula():
    rng = np.random.default_rng(0)
    f = PolynomialSystem([[[2, 1], [0, 3], [1, 0]], [[1, 1], [0, 0]]], [[2, -1, 3], [1j, -4]])
    x = rng.standard_normal((5, 7, 2)) + 1j * rng.standard_normal((5, 7, 2))
    X, Y = x[..., 0], x[..., 1]
    F, J = f.evaluate_and_jacobian(x)
    assert np.allclose(F[..., 0], 2 * X**2 * Y - Y**3 + 3 * X)
    assert np.allclose(F[..., 1], 1j * X * Y - 4)
    assert np.allclose(J[..., 0, 0], 4 * X * Y + 3)
    assert np.allclose(J[..., 0, 1], 2 * X**2 - 3 * Y**2)
    assert np.allclose(J[..., 1, 0], 1j * Y)
    assert np.allclose(J[..., 1, 1], 1j * X)


def test_mpmath_evaluation_agrees_with_numpy():
    import mpmath
    f = cyclic(4)
    x = np.array([0.3 + 0.1j, -1.2, 0.5j, 2.0])
    F, J = f.evaluate_and_jacobian(x)
    with mpmath.workdps(40):
        Fm, Jm = f.evaluate_and_jacobian_mp(x)
        assert np.allclose(np.array(Fm.tolist(), dtype=complex).ravel(), F)
        assert np.allclose(np.array(Jm.tolist(), dtype=complex), J)


def test_parameterised_coefficients_are_affine():
    f = PolynomialSystem([[[1], [0]]], [[1.0, 0.0]], parameter_coefficients=[[[0.0], [-1.0]]])
    assert np.allclose(f.evaluate(np.array([3.0]), p=[3.0]), 0)
    assert np.allclose(f.coefficients(np.array([[1.0], [2.0]])), [[1, -1], [1, -2]])
    with pytest.raises(ValueError, match="p"):
        f.coefficients()


@pytest.mark.parametrize("bad, match_", [
    (dict(exponents=[[[1, -1]]], coefficients=[[1.0]]), "negative"),
    (dict(exponents=[[[1, 0]]], coefficients=[[1.0, 2.0]]), "coefficients"),
    (dict(exponents=[[[1, 0]]], coefficients=[[np.nan]]), "finite"),
    (dict(exponents=[[[1, 0]]], coefficients=[[1.0]], groups=[(0,)]), "partition"),
    (dict(exponents=[[[1, 0], [0, 0]]], coefficients=[[1.0, 1.0]],
          groups=[VariableGroup((0,), True), VariableGroup((1,))]), "homogeneous"),
])
def test_bad_systems_raise(bad, match_):
    with pytest.raises(ValueError, match=match_):
        PolynomialSystem(**bad)


# ----------------------------------------------------------------------------- bounds
def test_rev_b1_example_bounds():
    # a xu + b xv + c yu + d yv = 0, twice: 2-homogeneous bound 2, total degree 4 (Rev (72)-(74))
    assert multihomogeneous_bezout_number([[1, 1], [1, 1]], [1, 1]) == 2
    assert total_degree_bezout_number([2, 2]) == 4


def test_bilinear_bounds():
    f = random_bilinear(np.random.default_rng(1))
    assert system_bounds(f) == {"total_degree": 64, "multihomogeneous": 20}


def test_best_grouping_finds_bilinear_structure():
    # affine bilinear system in (x1, x2) x (y1, y2): 4 equations, degree (1, 1) each
    rng = np.random.default_rng(2)
    exps, coefs = [], []
    rows = [[a, b, c, d] for a, b in [(0, 0), (1, 0), (0, 1)] for c, d in [(0, 0), (1, 0), (0, 1)]]
    for _ in range(4):
        exps.append(np.array(rows))
        coefs.append(rng.standard_normal(9))
    f = PolynomialSystem(exps, coefs)
    groups, bound = best_grouping(f)
    assert bound == 6 and sorted(groups) == [(0, 1), (2, 3)]
    assert total_degree_bezout_number(f.degrees) == 16


def test_cyclic5_root_count():
    # cyclic-5 has 70 isolated roots (Björck-Fröberg); total degree 120
    f = cyclic(5)
    r = solve(f, start_system="total_degree", seed=3)
    assert r.bounds["total_degree"] == 120
    assert r.n_success == 70
    assert r.n_paths == 120
    assert r.n_success + r.n_singular + r.n_at_infinity + r.n_failed == 120
    Z = r.solutions()
    assert (np.abs(f.evaluate(Z)).max(axis=-1) <= 64 * EPS * term_scale(f, Z)).all()


# ----------------------------------------------------------------------------- start systems
def test_linear_product_start_roots_count_and_residual():
    rng = np.random.default_rng(4)
    D = np.array([[1, 2], [2, 1], [1, 1]])
    groups = [(0, 1, 2), (3, 4)]      # P^2 x P^1
    st = linear_product_start_system(D, groups, 5, rng)
    A = random_patches(groups, 5, rng)
    X = st.roots(A)
    assert len(X) == multihomogeneous_bezout_number(D, [2, 1])
    # start roots: 4x4 linear solves, then a product of linear forms of unit-size vectors
    assert st.residual(X).max() <= 64 * EPS * np.abs(X).max() ** 3
    assert np.allclose(X @ A.T, 1)
    assert len(np.unique(np.round(X, 8), axis=0)) == len(X)


def test_total_degree_start_roots():
    st = total_degree_start_system([2, 3], 3)
    A = random_patches(st.groups, 3, np.random.default_rng(5))
    X = st.roots(A)
    # roots of unity times the patch scale: x_k^d - h^d with |x_k| = |h| in the patch chart
    assert len(X) == 6 and st.residual(X).max() <= 16 * EPS * np.abs(X).max() ** 3


# ----------------------------------------------------------------------------- solving
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_univariate_against_numpy_roots(seed):
    rng = np.random.default_rng(seed)
    c = rng.standard_normal(7) + 1j * rng.standard_normal(7)
    r = solve(univariate(c), seed=seed)
    assert r.n_success == 6
    assert match(r.solutions(), np.roots(c), tol=1e-8)


def test_small_dense_system():
    # x^2 + y^2 = 4, x - y = 1: roots (1 +- sqrt 7)/2 shifted
    f = PolynomialSystem([[[2, 0], [0, 2], [0, 0]], [[1, 0], [0, 1], [0, 0]]], [[1, 1, -4], [1, -1, -1]])
    r = solve(f, seed=1)
    s7 = np.sqrt(7)
    expected = np.array([[(1 + s7) / 2, (-1 + s7) / 2], [(1 - s7) / 2, (-1 - s7) / 2]])
    assert r.n_success == 2 and r.n_real == 2
    assert match(r.solutions(only_real=True), expected)


def test_random_bilinear_all_twenty_certified():
    f = random_bilinear(np.random.default_rng(6))
    r = solve(f, seed=6, certify=True)
    assert r.n_paths == 20 and r.n_success == 20
    assert r.certification.n_certified == 20 and r.certification.all_distinct
    assert r.is_complete
    Z = r.solutions()
    assert (np.abs(f.evaluate(Z)).max(axis=-1) <= 64 * EPS * term_scale(f, Z)).all()
    assert r.n_real % 2 == 0


def test_total_degree_start_finds_same_twenty_and_44_at_infinity():
    f = random_bilinear(np.random.default_rng(7), real=False)
    r20 = solve(f, seed=7)
    r64 = solve(f, seed=8, start_system="total_degree")
    assert r64.n_paths == 64
    assert r64.n_success == 20 and r64.n_at_infinity == 44
    # same points of P^3 x P^3: compare canonical representatives
    def canon(Z):
        out = []
        for z in Z:
            q, d = z[:4] / z[np.argmax(abs(z[:4]))], z[4:] / z[4 + np.argmax(abs(z[4:]))]
            out.append(np.concatenate([q, d]))
        return np.array(out)
    assert match(canon(r64.solutions()), canon(r20.solutions()), tol=1e-7)


def test_double_root_winding_number_two():
    # (x - 1)^2 (x + 2) = x^3 - 3x + 2
    r = solve(univariate([1, 0, -3, 2]), seed=2)
    st = r.status_names()
    assert st.count("singular") == 2 and st.count("success") == 1
    sing = r.status == list(PathStatus).index(PathStatus.SINGULAR)
    assert (r.winding_number[sing] == 2).all()
    assert np.allclose(r.solutions_all[sing], 1, atol=1e-6)
    assert np.allclose(r.solutions(), -2)


def test_expect_nonsingular_retracks_singular_ends_and_keeps_true_ones():
    # a genuine double root stays singular after the re-tracks the option asks for
    f = univariate([1, 0, -3, 2])
    r = solve(f, seed=2, options=SolverOptions(expect_nonsingular=True))
    sing = r.status == list(PathStatus).index(PathStatus.SINGULAR)
    assert sing.sum() == 2 and (r.winding_number[sing] == 2).all()
    assert r.retracked[sing].all() and not r.retracked[~sing].any()
    assert np.allclose(r.solutions(), -2)
    assert r.n_steps > solve(f, seed=2).n_steps       # the re-tracks are counted as work


def test_determinism_under_seed():
    f = random_bilinear(np.random.default_rng(9))
    a, b = solve(f, seed=11), solve(f, seed=11)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.status, b.status)
    c = solve(f, seed=12)
    assert not np.array_equal(a.start, c.start)


def test_every_path_has_a_status_and_counters():
    r = solve(cyclic(4), seed=0, start_system="total_degree")   # cyclic-4: positive-dimensional
    assert r.n_paths == 24
    assert r.n_success + r.n_singular + r.n_positive_dimensional + r.n_at_infinity + r.n_failed == r.n_paths
    assert len(r.paths) == 24 and all(p.status in PathStatus for p in r.paths)
    assert r.n_success == 0 and r.n_singular == 0      # no isolated roots
    assert r.n_positive_dimensional == 20 and r.n_at_infinity == 4 and r.n_distinct == 0
    assert (r.accepted_steps > 0).all()
    d = json.loads(r.to_json())
    assert d["status"] == r.status_names() and len(d["solutions"]) == 24
    assert sum(d[k] for k in ("n_success", "n_singular", "n_positive_dimensional", "n_at_infinity",
                              "n_failed")) == 24
    assert re.search(rf"paths tracked\s+{r.n_paths}\n", repr(r))


def test_parameter_homotopy_tracks_to_new_instance():
    f = PolynomialSystem([[[3], [1], [0]]], [[1.0, 0.0, 0.0]],
                         parameter_coefficients=[[[0, 0], [1, 0], [0, 1]]])   # x^3 + p0 x + p1
    rng = np.random.default_rng(3)
    p0 = rng.standard_normal(2) + 1j * rng.standard_normal(2)
    S0 = np.roots([1, 0, p0[0], p0[1]])[:, None]
    targets = np.array([[-2.0, 1.0], [3.0, -5.0]])
    res = parameter_homotopy(f, p0, S0, targets, seed=4)
    for r, p in zip(res, targets):
        assert r.n_success == 3
        assert match(r.solutions(), np.roots([1, 0, p[0], p[1]]), tol=1e-8)


def test_presets_are_options():
    assert CONSERVATIVE.target_correction < FAST.target_correction
    with pytest.raises(ValueError, match="min_step"):
        TrackerOptions(min_step=0)
    with pytest.raises(ValueError, match="mode"):
        homogenize(univariate([1, 2]), "nope")


def test_loose_settings_provoke_jumps_that_are_detected_and_repaired():
    # x^12 + 0.05 x^6 - 1e-3: twelve roots close together; a deliberately reckless
    # tracker jumps between their paths, the re-tracking recovers every root
    c = np.zeros(13)
    c[0], c[6], c[12] = 1.0, 0.05, -1e-3
    loose = TrackerOptions(initial_step=0.5, max_step=1.0, target_correction=0.3,
                           max_correction=5.0, max_contraction=0.9, newton_tol=1e-6, growth=4)
    detected = repaired = 0
    for seed in range(12):
        r = solve(univariate(c), seed=seed, options=SolverOptions(tracker=loose))
        detected += r.jumps_detected
        repaired += r.jumps_repaired
        assert r.n_success == 12 and match(r.solutions(), np.roots(c), tol=1e-8)
        if r.jumps_detected:
            assert r.retracked.any()
    assert detected >= 1 and repaired == detected
    # without repair the same runs lose roots
    lost = 0
    for seed in range(12):
        r = solve(univariate(c), seed=seed,
                  options=SolverOptions(tracker=loose, retrack=loose, max_repair_rounds=0))
        lost += 12 - len(np.unique(np.round(r.solutions().ravel(), 6)))
    assert lost >= 1


def test_tight_retrack_follows_the_paths_that_jumped_onto_retracked_roots():
    # the reckless first pass of the test above, without fresh-gamma rounds: re-tracking the
    # coinciding and failed paths with CONSERVATIVE puts some on roots that another path, not
    # re-tracked, had jumped onto; that path is re-tracked next, so every root is found with
    # the first gamma (a single re-track round left one or two roots duplicated on 11 of these
    # 12 seeds)
    c = np.zeros(13)
    c[0], c[6], c[12] = 1.0, 0.05, -1e-3
    loose = TrackerOptions(initial_step=0.5, max_step=1.0, target_correction=0.3,
                           max_correction=5.0, max_contraction=0.9, newton_tol=1e-6, growth=4)
    for seed in range(12):
        r = solve(univariate(c), seed=seed, options=SolverOptions(tracker=loose, max_repair_rounds=0))
        assert r.n_success == 12 and match(r.solutions(), np.roots(c), tol=1e-8)
        assert r.jumps_repaired == r.jumps_detected


def test_first_pass_tracker_by_start_system_kind():
    # linear-product starts on projective groups only (no path can diverge): FAST; any other kind,
    # DEFAULT; an explicit tracker always wins
    from homotopy import DEFAULT
    from homotopy.solve import first_pass_tracker
    o = SolverOptions()
    assert first_pass_tracker(o, "multihomogeneous", projective_only=True) == FAST
    assert first_pass_tracker(o, "total_degree", projective_only=True) == DEFAULT
    assert first_pass_tracker(o, "multihomogeneous", projective_only=False) == DEFAULT
    loose = TrackerOptions(target_correction=0.05)
    assert first_pass_tracker(SolverOptions(tracker=loose), "multihomogeneous", True) == loose
    # solve() follows it: the default solve is the solve with the kind's preset, step for step
    f = random_bilinear(np.random.default_rng(6))
    for mode, preset in (("multihomogeneous", FAST), ("total_degree", DEFAULT)):
        a = solve(f, seed=6, start_system=mode)
        b = solve(f, seed=6, start_system=mode, options=SolverOptions(tracker=preset))
        assert np.array_equal(a.accepted_steps, b.accepted_steps) and np.array_equal(a.x, b.x)
    u = univariate([1.0, 0.0, 2.0, -1.0])
    a, b = solve(u, seed=1), solve(u, seed=1, options=SolverOptions(tracker=DEFAULT))
    assert np.array_equal(a.accepted_steps, b.accepted_steps) and np.array_equal(a.x, b.x)
    c = solve(f, seed=6, options=SolverOptions(tracker=DEFAULT))
    assert a.n_success == 3 and c.n_success == 20 and c.n_steps > solve(f, seed=6).n_steps
