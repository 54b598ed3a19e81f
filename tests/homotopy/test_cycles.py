"""The compiled Cauchy endgame's adaptive precision loops (``EndgameOptions.adaptive_loops``).

Near the cluster of (x - 1)^2 (x - 1.001) (x + 2) at 1 the double-precision corrector stalls at its
rounding floor (eps times a condition number of ~1e6, above newton_tol) and the loops end with
MIN_STEP_SIZE below t ~ 1e-8; tracked again in double-double they close, with winding number 3
while the circle encloses the branch point where the three branches meet (|t| ~ 1e-10) and 2
inside it, and the estimates converge to the double root 1.
"""

import importlib

import numpy as np
import pytest

from homotopy import SolverOptions, parse_system, solve
from homotopy.endgame import EndgameOptions, _chart_patches, cauchy_endgame
from homotopy.tracker import TrackCode, cauchy_endgame_paths, track_adaptive, track_waypoints

from .test_engine import EPS

_solve_module = importlib.import_module("homotopy.solve")


def _paths_near_the_cluster(monkeypatch):
    """(homotopy, points at t = 0.1, mask, tracker options) of the paths the first pass sent to
    the endgame from t = 0.1 (the two paths of the double root)."""
    calls = []

    def record(h, x, active, options, tracker_options, threads=None, radius=None):
        r = np.broadcast_to(options.start_radius if radius is None else radius, active.shape)
        if (r[active] == 0.1).all():
            calls.append((h, np.array(x), np.array(active, dtype=bool), tracker_options))
        return cauchy_endgame(h, x, active, options, tracker_options, threads=threads, radius=radius)

    monkeypatch.setattr(_solve_module, "cauchy_endgame", record)
    # (without adaptive loops the deep endgames fail and the one from t = 0.1 runs)
    solve(parse_system("(x-1)^2*(x-1.001)*(x+2) = 0", "x"), seed=1,
          options=SolverOptions(endgame=EndgameOptions(adaptive_loops=False)))
    monkeypatch.undo()
    assert calls
    return calls[0]


def test_adaptive_loops_close_where_double_precision_stalls(monkeypatch):
    h, x, act, tr = _paths_near_the_cluster(monkeypatch)
    N, P = act.shape
    r0 = 1e-11                              # inside the branch point of the cluster
    st = track_adaptive(h, x, [0.1, r0], tr, active=act)
    assert (st.code[act] == TrackCode.REACHED).all()
    A = _chart_patches(h)
    kw = dict(active=act, samples_per_loop=12, max_winding=16, max_rounds=6, ratio=0.25, tol=1e-9)
    xd, wd, _, cd, _, _ = cauchy_endgame_paths(h, st.x, r0, A, tr, adaptive=False, **kw)
    xa, wa, sa, ca, acc, _ = cauchy_endgame_paths(h, st.x, r0, A, tr, adaptive=True, **kw)
    assert not cd[act].any() and (wd[act] == 0).all()          # double precision: no loop closes
    assert ca[act].all() and (wa[act] == 2).all()
    # the estimates agree to the rounding of double-double loops, and are the double root 1
    # (x_1 / x_0 in the homogeneous coordinates) of the rounded coefficients: a double root is
    # determined to about sqrt(eps) by coefficients known to eps (the false limit was 3.3e-4 off)
    assert (acc[act] <= 64 * EPS).all()
    z = xa[..., 1] / xa[..., 0]
    assert (np.abs(z[act] - 1.0) <= np.sqrt(EPS)).all()
    assert (sa[act] > 0).all() and (sa[~act] == 0).all()


def test_principal_part_tells_the_mean_of_a_cluster_from_a_limit(monkeypatch):
    # from t = 0.1 the loops enclose the branch points of the cluster {1, 1, 1.001}: they close
    # after 3 loops and their estimates agree on the cluster's mean 1.000333 (tiny residual);
    # the samples, a Laurent series in s = t^(1/3), then have a principal part far above their
    # errors.  Inside the branch point (t = 1e-11, double-double loops) the double root's cycle
    # is analytic in s = t^(1/2): only the samples' errors remain, below sqrt(eps)
    h, x, act, tr = _paths_near_the_cluster(monkeypatch)
    A = _chart_patches(h)
    kw = dict(active=act, samples_per_loop=12, max_winding=16, max_rounds=6, ratio=0.25, tol=1e-9)
    xc, wc, _, cc, _, _, pc = cauchy_endgame_paths(h, x, 0.1, A, tr, adaptive=False, principal=True, **kw)
    assert cc[act].all() and (wc[act] == 3).all()
    x_mean = xc[..., 0] / xc[..., 1]                  # (x_1 / x_0 is 1 / x in these coordinates)
    assert (np.abs(x_mean[act] - (2 + 1.001) / 3) <= 1e-6).all()        # the mean, not a root
    assert (pc[act] > np.sqrt(EPS)).all()
    st = track_adaptive(h, x, [0.1, 1e-11], tr, active=act)
    xa, wa, _, ca, _, _, pa = cauchy_endgame_paths(h, st.x, 1e-11, A, tr, adaptive=True, principal=True, **kw)
    assert ca[act].all() and (wa[act] == 2).all()
    assert (pa[act] <= np.sqrt(EPS)).all()
    assert np.isinf(pa[~act]).all()
    # the same call without principal=True returns the six arrays of before, the same values
    xb, wb, _, cb, _, _ = cauchy_endgame_paths(h, st.x, 1e-11, A, tr, adaptive=True, **kw)
    assert np.array_equal(xb, xa) and np.array_equal(wb, wa) and np.array_equal(cb, ca)


def test_a_genuine_triple_root_keeps_its_verdict():
    # (x - 1)^3 (x + 2): one cycle of winding number 3 at 1, analytic in t^(1/3) (no principal
    # part beyond the samples' errors), reported as the triple root
    r = solve(parse_system("(x-1)^3*(x+2) = 0", "x"), seed=0)
    assert r.n_failed == 0
    roots, mult = r.distinct_solutions()[:, 0], r.multiplicities()
    o = np.argsort(roots.real)
    assert mult[o].tolist() == [1, 3]
    assert abs(roots[o][1] - 1.0) <= EPS ** (1 / 3) * 64


def _circle(r, K=12):
    return r * np.exp(2j * np.pi * np.arange(K + 1) / K)


def test_mixed_stage_tracks_loops_where_double_stalls_and_hands_over_beyond_criterion_m(monkeypatch):
    # at t = 1e-9 the double root's Jacobian has condition ~2e6: the double corrector stalls
    # (eps * 2e6 > newton_tol) while double linear algebra is accurate, and the mixed stage
    # (residuals in double-double) tracks the loop alone, to the points double-double gives; at
    # t = 1e-11 (condition ~3e7) criterion M fails and double-double takes over
    h, x, act, tr = _paths_near_the_cluster(monkeypatch)
    for r0, mixed_alone in ((1e-9, True), (1e-11, False)):
        st = track_adaptive(h, x, [0.1, r0], tr, active=act, start_high=True)
        w = _circle(r0)
        d = track_waypoints(h, st.x, np.broadcast_to(w, st.x.shape[:2] + w.shape).copy(), tr, active=act)
        assert (d.code[act] != TrackCode.REACHED).all()
        m = track_adaptive(h, st.x, w, tr, active=act, start_high=True, mixed=True, refine_iterations=-1)
        f = track_adaptive(h, st.x, w, tr, active=act, start_high=True, refine_iterations=-1)
        assert (m.code[act] == TrackCode.REACHED).all() and (f.code[act] == TrackCode.REACHED).all()
        assert (np.abs(m.x - f.x)[act] <= tr.newton_tol).all()
        if mixed_alone:
            assert (m.bits[act] == 53).all() and (m.high_steps[act] == 0).all()
        else:
            assert (m.bits[act] == 106).all() and (m.high_steps[act] > 0).all()


def test_adaptive_tracker_takes_the_chords_of_a_circle_whole(monkeypatch):
    # the chords of a circle have lengths equal up to their last bits, so a step carried over
    # from one to the next (rescaled by the ratio of the lengths) can fall short of the chord's
    # end by ~1e-16; that sliver, tracked as a step of its own, used to set the next step size
    # to ~1e-16 and cost ~60 steps to grow back, at every chord (109 steps for this loop in the
    # lane tracker, 16 here)
    h, x, act, tr = _paths_near_the_cluster(monkeypatch)
    st = track_adaptive(h, x, [0.1, 1e-4], tr, active=act)
    w = _circle(1e-4)
    for high in (False, True):
        a = track_adaptive(h, st.x, w, tr, active=act, start_high=high, refine_iterations=-1)
        assert (a.code[act] == TrackCode.REACHED).all()
        assert ((a.accepted + a.rejected)[act] <= 2 * (len(w) - 1)).all()


def test_close_simple_roots_are_two_solutions():
    """x^2 - e^2 with e = 1e-7: two non-singular roots 2e-7 apart (closer than the 1e-6 by which
    singular endpoints are merged) are two solutions of multiplicity 1, as solutions() lists them."""
    e = 1e-7
    r = solve(parse_system(f"x^2 - {e * e!r}", "x"), seed=0)
    assert r.n_success == 2
    roots = np.sort(r.distinct_solutions()[:, 0].real)
    assert np.allclose(roots, [-e, e], rtol=1e-6, atol=0)
    assert list(r.multiplicities()) == [1, 1]
    assert len(r.distinct_solutions(only_nonsingular=True)) == len(r.solutions()) == 2


def test_points_of_a_line_where_a_coordinate_vanishes_are_no_roots():
    """x (x - 1) = x (y - 1) = 0: the line x = 0 and the point (1, 1).  The paths that end on the
    line (x ~ 1e-28: tiny absolute residuals, relative residual 1) are not reported as successes
    (the adaptive-precision re-tracking used to accept them, condition 1e120), and the line is
    found positive-dimensional; an isolated quadruple root at the origin (x^2 = y^2 = 0), whose
    neighbourhood has tiny unit-norm residuals too, is not."""
    from homotopy import PathStatus
    r = solve(parse_system("x*(x - 1); x*(y - 1)", "x, y"), seed=0)
    names = np.array(r.status_names())
    ok = names == PathStatus.SUCCESS.value
    assert ok.sum() == 1 and np.allclose(r.solutions_all[ok][0], [1, 1], atol=1e-12)
    assert (names == PathStatus.POSITIVE_DIMENSIONAL.value).sum() >= 1
    q = solve(parse_system("x^2; y^2", "x, y"), seed=0)
    assert list(q.multiplicities()) == [4]
    assert PathStatus.POSITIVE_DIMENSIONAL.value not in q.status_names()


@pytest.mark.parametrize("start", ["multihomogeneous", "total_degree"])
def test_two_lines_through_the_origin_are_positive_dimensional(start):
    """x y = 0 twice: the lines x = 0 and y = 0.  Every path ends on them, with the total-degree
    start at their crossing (the origin), where every direction is flat and the flattest one found
    bisects the lines; each end is positive-dimensional, none a singular point.  Isolated roots of
    high contact order at the same place (x^k = y^k = 0, k = 2..4) stay singular points."""
    from homotopy import PathStatus
    r = solve(parse_system("x*y; x*y", "x, y"), seed=0, start_system=start)
    assert set(r.status_names()) == {PathStatus.POSITIVE_DIMENSIONAL.value}
    for k in (2, 3, 4):
        q = solve(parse_system(f"x^{k}; y^{k}", "x, y"), seed=0, start_system=start)
        assert set(q.status_names()) == {PathStatus.SINGULAR.value}
        assert list(q.multiplicities()) == [k * k]
