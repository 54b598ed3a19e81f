"""The compiled path tracker held to the numpy reference (tests/homotopy/reference_tracker.py).

What is checked
---------------
1. On four kinds of homotopy (random bilinear on P^3 x P^3 from a linear-product
   start, a univariate polynomial, a total-degree start on a dense system, the
   five-point parameter homotopy) the compiled tracker and the reference take
   the same accepted and rejected steps on every path and end at the same
   points.
2. The residuals and condition numbers the compiled tracker reports are those
   numpy computes at its end points.
3. Results are bitwise independent of threads, batching and order.
4. Return codes: MIN_STEP_SIZE, MAX_STEPS, FAILED, inactive paths.
5. Misuse raises ValueError naming the argument.
6. Waypoints.
7. The GIL is released while paths are tracked.

Tolerances
----------
Every bound is a rounding bound: ``EPS`` times the size of what was rounded.
Evaluating row ``k`` of ``H`` (``T_k`` terms of degree at most ``d_k``) at a
point rounds by at most ``gamma(T_k + d_k) sum_t |c_t| |x^e_t|``
(``gamma(j) = 2 j EPS / (1 - 2 j EPS)`` for ``j`` complex operations, the
classical bound for sums of products), and a Jacobian entry likewise with
``e_tj |x^(e_t - e_j)|``; see :func:`rounding`.  A Newton-refined root is then within ``||J^-1|| ||dH||`` of
the exact one, and a condition number computed from an LU has relative error
``~ n EPS cond``.  No tolerance is a number that a run happened to print.
"""

from __future__ import annotations

import threading
import time
from functools import lru_cache
from itertools import product

import numpy as np
import pytest

from homotopy import (DEFAULT, PolynomialSystem, StraightLineHomotopy, TrackCode, TrackerOptions,
                      VariableGroup, homogenize, linear_product_start_system, random_gamma,
                      random_patches, total_degree_start_system, track, track_waypoints)
from homotopy.jumps import projective_distance
from homotopy.tracker import refine
from tests.conftest import EPS
from tests.homotopy import reference_tracker as ref
from tests.homotopy.test_engine import random_bilinear, univariate


# ----------------------------------------------------------------------------- systems
def gamma_homotopy(f, mode, seed):
    """The solver's homotopy for ``f`` (as homotopy.solve builds it): start roots (1, P, n) too."""
    rng = np.random.default_rng(seed)
    ws = homogenize(f, mode, rng)
    if mode == "total_degree":
        st = total_degree_start_system(ws.system.degrees, ws.n)
    else:
        st = linear_product_start_system(ws.degrees, ws.groups, ws.n, rng)
    A = random_patches(ws.groups, ws.n, rng)
    h = StraightLineHomotopy(ws.system, st.system, ws.system.coefficients(),
                             st.system.term_coefficients, random_gamma(rng), A)
    return h, st.roots(A)[None]


def dense_quadrics(seed, n=3):
    """``n`` dense complex quadrics in ``n`` affine variables (2^n finite roots)."""
    rng = np.random.default_rng(seed)
    E = np.array([e for e in product(range(3), repeat=n) if sum(e) <= 2])
    return PolynomialSystem([E] * n, [rng.standard_normal(len(E)) + 1j * rng.standard_normal(len(E))
                                      for _ in range(n)])


def five_point(seeds):
    """The five-point parameter homotopy from the stored instance to random rays: (h, X0, quality)."""
    from relori.fivepoint import _parameters, _setup
    from relori.rays import random_rays
    rays = [random_rays(5, rng=s) for s in seeds]
    su = _setup("parameter", _parameters(np.stack([r.left for r in rays]),
                                         np.stack([r.right for r in rays])), None)
    X0 = np.ascontiguousarray(np.broadcast_to(su.roots, (len(seeds),) + su.roots.shape))
    return su.homotopy, X0, su.quality


@lru_cache(maxsize=None)
def case(name):
    """(homotopy, start points (N, P, n), waypoints, quality or None) of a named test case."""
    if name == "bilinear":
        h, X0 = gamma_homotopy(random_bilinear(np.random.default_rng(6)), "multihomogeneous", 6)
        return h, X0, (1.0, 0.0), None
    if name == "univariate":
        rng = np.random.default_rng(0)
        c = rng.standard_normal(7) + 1j * rng.standard_normal(7)
        h, X0 = gamma_homotopy(univariate(c), "multihomogeneous", 0)
        return h, X0, (1.0, 0.0), None
    if name == "dense_total_degree":       # with an off-axis waypoint: two segments
        h, X0 = gamma_homotopy(dense_quadrics(3), "total_degree", 3)
        return h, X0, (1.0, 0.3 + 0.2j, 0.0), None
    if name == "five_point":
        h, X0, q = five_point([0, 1])
        return h, X0, (1.0, 0.0), q
    raise KeyError(name)


CASES = ["bilinear", "univariate", "dense_total_degree", "five_point"]
REFINE = 3


@lru_cache(maxsize=None)
def compiled(name, predictor="pade", quality=False):
    h, X0, wp, q = case(name)
    return track_waypoints(h, X0, wp, TrackerOptions(predictor=predictor), refine_iterations=REFINE,
                           quality=q if quality else None, keep_waypoints=True, threads=1)


@lru_cache(maxsize=None)
def reference(name, predictor="pade"):
    h, X0, wp, _ = case(name)
    return ref.track_batch(h, X0, wp, TrackerOptions(predictor=predictor), refine_iterations=REFINE)


def system_of(h):
    s = h.structure
    return ref.ReferenceSystem(s.exponents, s.equation, s.groups)


def row(arr, i):
    return arr[0] if len(arr) == 1 else arr[i]


# ----------------------------------------------------------------------------- rounding bounds
def gamma(j):
    """Relative rounding bound of ``j`` complex operations: each product rounds by at most
    ``sqrt(2) gamma_2 < 2 EPS`` and each sum by ``EPS / 2`` (Higham, 2nd ed., 3.6)."""
    return 2 * j * EPS / (1 - 2 * j * EPS)


def rounding(system, c, x):
    """Rounding bounds of one evaluation of ``H`` (n,) and ``J`` (n, n) at ``x`` (patches ``conj(x)``).

    A term of row ``k`` costs at most ``d_k`` products (monomial and
    coefficient) and the row ``T_k`` sums, so row ``k`` rounds by at most
    ``gamma(T_k + d_k) sum_t |c_t| |x^e_t|`` (the same sum of products in
    absolute values, ``Habs``); a Jacobian entry likewise with
    ``e_tj |x^(e_t - e_j)|``; a patch row ``v . x_g - 1`` by
    ``gamma(n_g + 1) (sum |x_g|^2 + 1)``; the patch rows of ``J`` are exact.

    Returns
    -------
    dH (n,), dJ (n, n), Habs (m,), d_k (m,) the degrees of the rows
    """
    m, n = system.m, system.n
    T_k = np.bincount(system.eq, minlength=m)
    d_k = np.zeros(m, dtype=np.int64)
    np.maximum.at(d_k, system.eq, system.E.sum(axis=1))
    g = gamma(T_k + d_k)
    ax = np.abs(x)
    Habs, Jabs = system.evaluate(np.abs(c), ax, ax)
    Habs, Jabs = Habs[:m].real, Jabs[:m].real
    dH = np.empty(n)
    dH[:m] = g * Habs
    for k, idx in enumerate(system.groups):
        dH[m + k] = gamma(len(idx) + 1) * (np.sum(ax[idx] ** 2) + 1)
    dJ = np.zeros((n, n))
    dJ[:m] = g[:, None] * Jabs
    return dH, dJ, Habs, d_k


def root_tolerance(system, c, x):
    """Distance within which two Newton-refined copies of the root near ``x`` agree.

    Each is within ``||J^-1||_2 ||dH||_2 <= ||J^-1||_F ||dH||_2`` of the exact
    root (the limiting accuracy of Newton's method with a residual rounded by
    ``dH``), plus the rounding of normalising and of the distance itself
    (``2 n EPS`` each).
    """
    xp = system.normalize(x)
    _, J = system.evaluate(c, xp, np.conj(xp))
    dH = rounding(system, c, xp)[0]
    return 2 * np.linalg.norm(np.linalg.inv(J)) * np.linalg.norm(dH) + 4 * system.n * EPS


# ----------------------------------------------------------------------------- the reference itself
def test_reference_taylor_coefficients_expand_the_path():
    """With the Jacobian at ``x_0`` itself, the series right-hand sides give the path's Taylor
    polynomial: ``H(x_0 + x_1 h + x_2 h^2 + x_3 h^3, tau + h) = H(x_0) + O(h^4)``.

    Checked independently of the series class: ``H`` is evaluated at ``M``
    points ``rho e^(2 pi i j / M)`` and the coefficients of ``h^1..h^3`` are
    read off by a discrete Fourier transform (exact for a polynomial of degree
    below ``M``).  What is left of coefficient ``k`` is rounding: of the
    samples (``max dH / rho^k``), of the series right-hand side (the same
    series in absolute values times ``gamma``) and of the solve (the backward
    error ``gamma(3 n) |J| |x_k|`` of an LU solve).
    """
    h, X0, _, _ = case("bilinear")
    sy = system_of(h)
    n, m = sy.n, sy.m
    rng = np.random.default_rng(1)
    x0 = sy.normalize(rng.standard_normal(n) + 1j * rng.standard_normal(n))
    t0, dt = 0.7 + 0.1j, -0.7 - 0.1j
    c0, c1 = h.a[0] + t0 * h.delta[0], dt * h.delta[0]
    v = np.conj(x0)
    _, J = sy.evaluate(c0, x0, v)
    X = np.zeros((n, 4), dtype=np.complex128)
    X[:, 0] = x0
    allowed = np.zeros((4, n))
    d = int(sy.E.sum(axis=1).max())
    T = int(np.bincount(sy.eq).max())
    for k in (1, 2, 3):
        X[:, k] = np.linalg.solve(J, sy.series_rhs(c0, c1, X, k))
        series = np.abs(sy.series_rhs(np.abs(c0), np.abs(c1), np.abs(X), k))
        allowed[k] = gamma(T + (k + 1) * d) * series + gamma(3 * n) * np.abs(J) @ np.abs(X[:, k])
    M, rho = 32, 0.25          # degree of H(x(h), tau + h) in h: 2 * 3 + 1 < M
    hs = rho * np.exp(2j * np.pi * np.arange(M) / M)
    samples, bound = [], 0.0
    for s in hs:
        xs = X @ s ** np.arange(4)
        samples.append(sy.evaluate(c0 + s * c1, xs, v, jacobian=False))
        bound = max(bound, rounding(sy, c0 + s * c1, xs)[0].max())
    coef = np.fft.fft(np.array(samples), axis=0) / M / rho ** np.arange(M)[:, None]
    H0 = sy.evaluate(c0, x0, v, jacobian=False)
    assert np.linalg.norm(H0[:m]) > 0.1                   # x0 is off the path: a real test
    for k in (1, 2, 3):
        assert (np.abs(coef[k]) <= 2 * bound / rho ** k + allowed[k]).all()
    assert (np.abs(coef[4]) > 2 * bound / rho ** 4 + allowed[3]).any()   # order 4 is not zero


def test_reference_evaluation_matches_compiled_evaluator():
    """``H`` and ``J`` of the reference equal homotopy.evaluate's within the rounding bounds."""
    h, X0, _, _ = case("five_point")
    sy = system_of(h)
    rng = np.random.default_rng(2)
    x = rng.standard_normal((2, 3, sy.n)) + 1j * rng.standard_normal((2, 3, sy.n))
    t = np.full((2, 3), 0.4 - 0.2j)
    h = StraightLineHomotopy.from_structure(h.structure, h.a, h.b, h.gamma,
                                            random_patches(h.groups, h.n, rng))
    H, J, Ht = h.evaluate(x, t)
    for i, p in np.ndindex(2, 3):
        c = h.a[i] + t[i, p] * h.delta[i]
        Hr, Jr = sy.evaluate(c, x[i, p], h.patch_vector[0])
        dH, dJ, _, _ = rounding(sy, c, x[i, p])
        assert (np.abs(H[i, p] - Hr) <= 2 * dH).all()
        assert (np.abs(J[i, p] - Jr) <= 2 * dJ).all()
        dHt = rounding(sy, h.delta[i], x[i, p])[0]
        assert (np.abs(Ht[i, p, :sy.m] - sy.evaluate(h.delta[i], x[i, p], 0 * x[i, p], False)[:sy.m])
                <= 2 * dHt[:sy.m]).all()


# ----------------------------------------------------------------------------- 1. compiled == reference
def assert_same_tracking(name, c, r):
    h, X0, wp, _ = case(name)
    sy = system_of(h)
    N, P, _ = X0.shape
    for i, p in np.ndindex(N, P):
        q = r[i, p]
        where = f"{name} path {(i, p)}"
        assert q.code == TrackCode.REACHED, where
        assert (c.code[i, p], c.segment[i, p]) == (q.code, q.segment), where
        assert (c.accepted[i, p], c.rejected[i, p]) == (q.accepted, q.rejected), where
        assert c.tau[i, p] == 1.0 and c.t[i, p] == wp[-1], where
        # refined end points: both within the Newton limiting accuracy of the same root
        c_end = row(h.a, i) + wp[-1] * row(h.delta, i)
        tol = root_tolerance(sy, c_end, c.x[i, p])
        assert projective_distance(c.x[i, p], q.x, h.groups) <= tol, where
        # converged: the last correction is below the stopping threshold or at rounding level
        assert max(c.newton_step[i, p], q.newton_step) <= max(ref.REFINE_TOL, tol), where
        # the unrefined points at the intermediate waypoints (the same steps, the same arithmetic
        # up to rounding; the path is attracting, so the points agree to the same accuracy)
        for k in range(1, len(wp) - 1):
            ck = row(h.a, i) + wp[k] * row(h.delta, i)
            tol = root_tolerance(sy, ck, c.x_waypoints[i, p, k])
            assert projective_distance(c.x_waypoints[i, p, k], q.x_waypoints[k], h.groups) <= tol, where


@pytest.mark.parametrize("name", CASES)
def test_compiled_tracker_follows_the_reference(name):
    """Same accepted and rejected steps on every path, same refined end points."""
    c, r = compiled(name), reference(name)
    assert_same_tracking(name, c, r)
    assert (c.rejected > 0).any() and (c.rejected == 0).any()     # both branches of the controller


@pytest.mark.parametrize("predictor", ["taylor3", "taylor2", "euler"])
def test_other_predictors_follow_the_reference(predictor):
    c, r = compiled("univariate", predictor), reference("univariate", predictor)
    assert_same_tracking("univariate", c, r)
    # the predictor matters: the step counts differ from Pade's
    assert (c.accepted != compiled("univariate").accepted).any()


# ----------------------------------------------------------------------------- 2. quality report
def assert_quality_matches_numpy(sy, c, x, residual, condition):
    """The compiled residual and condition at ``x`` against numpy's.

    The compiled values were computed at ``x`` before its last normalisation,
    which rescales each group by ``1 + O(n EPS)`` and so every term of degree
    ``d_k`` by ``1 + O(d_k n EPS)``.  Residual: both evaluations round by
    ``dH`` at most.  Condition ``||J||_F ||J^-1||_F``: a perturbation ``dJ``
    changes it by a relative ``<= 2 ||J^-1|| ||dJ||`` (first order), and each
    inverse computed from an LU carries a relative error ``<= n EPS cond``.
    """
    n = sy.n
    H, J = sy.evaluate(c, x, np.conj(x))
    dH, dJ, Habs, d_k = rounding(sy, c, x)
    renorm = d_k * gamma(n + 2)                  # relative change of a row's terms by renormalising
    res_tol = np.max(2 * dH[:sy.m] + renorm * Habs)
    assert abs(residual - np.abs(H[:sy.m]).max()) <= res_tol
    cond = np.linalg.cond(J, "fro")
    dJ = 2 * dJ
    dJ[:sy.m] += renorm[:, None] * rounding(sy, c, x)[1][:sy.m] / gamma(
        np.bincount(sy.eq, minlength=sy.m) + d_k)[:, None]           # renorm * Jabs
    rel = 2 * np.linalg.norm(np.linalg.inv(J)) * np.linalg.norm(dJ) + 2 * n * EPS * cond
    assert abs(condition - cond) <= rel * cond
    # the documented bracket: the 2-norm condition number <= the Frobenius one <= n times it
    c2 = np.linalg.cond(J, 2)
    assert c2 * (1 - rel) <= condition <= n * c2 * (1 + rel)


@pytest.mark.parametrize("name, use_quality", [(n, False) for n in CASES] + [("five_point", True)])
def test_reported_quality_matches_numpy(name, use_quality):
    """Residual and condition at the refined end points, and at points off the roots (refine with
    0 iterations: the quality alone), equal numpy's recomputations."""
    h, X0, wp, q = case(name)
    sy = system_of(h)
    st = compiled(name, quality=use_quality)
    N, P, _ = X0.shape
    coefs = lambda i: row(q, i) if use_quality else row(h.a, i) + wp[-1] * row(h.delta, i)
    for i, p in np.ndindex(N, P):
        assert st.code[i, p] == TrackCode.REACHED
        assert_quality_matches_numpy(sy, coefs(i), st.x[i, p], st.residual[i, p], st.condition[i, p])
    # away from the roots the residual is far above rounding: the comparison is sharp there
    rng = np.random.default_rng(3)
    Xp = st.x + 1e-3 * (rng.standard_normal(st.x.shape) + 1j * rng.standard_normal(st.x.shape))
    x, res, cond, newton = refine(h, Xp, wp[-1], iterations=0, quality=q if use_quality else None,
                                  threads=1)
    assert (newton == 0).all() and (res > 1e-6).all()
    for i, p in np.ndindex(N, P):
        assert_quality_matches_numpy(sy, coefs(i), x[i, p], res[i, p], cond[i, p])


def test_refine_keeps_refined_end_points():
    """refine() with Newton steps leaves the tracker's refined end points in place (its
    corrections are at the rounding level) and reports the same quality."""
    h, X0, wp, _ = case("bilinear")
    st = compiled("bilinear")
    sy = system_of(h)
    x, res, cond, newton = refine(h, st.x, wp[-1], iterations=REFINE, threads=1)
    for p in range(X0.shape[1]):
        tol = root_tolerance(sy, h.a[0] + wp[-1] * h.delta[0], x[0, p])
        assert projective_distance(x[0, p], st.x[0, p], h.groups) <= tol
        assert 0 < newton[0, p] <= tol
        assert_quality_matches_numpy(sy, h.a[0] + wp[-1] * h.delta[0], x[0, p], res[0, p], cond[0, p])


# ----------------------------------------------------------------------------- 3. determinism
def state_bytes(st, index=(slice(None), slice(None))):
    """Every output of a TrackState (or its paths at ``index``), as bytes."""
    keys = ["x", "code", "segment", "tau", "t", "accepted", "rejected", "step", "x_waypoints",
            "residual", "condition", "newton_step"]
    return {k: np.ascontiguousarray(getattr(st, k)[index]).tobytes() for k in keys
            if getattr(st, k) is not None}


def test_bitwise_determinism_over_threads_batches_and_order():
    h, X0, q = five_point([4, 5, 6])
    N, P, _ = X0.shape
    wp = (1.0, 0.5 + 0.1j, 0.0)
    run = lambda hh, X, qq, threads: track_waypoints(hh, X, wp, refine_iterations=2, quality=qq,
                                                     keep_waypoints=True, threads=threads)
    # (the core runs 4 paths in lockstep per worker for large batches, 2 for small ones: the
    # comparisons below cover both widths, 30 paths on one worker against 15 on each of two
    # and 10 alone)
    base = run(h, X0, q, 1)
    assert (base.code == TrackCode.REACHED).all()
    assert state_bytes(run(h, X0, q, 2)) == state_bytes(base)
    for i in range(N):
        alone = run(h.select([i]), X0[i:i + 1], q[i:i + 1], 1)
        assert state_bytes(alone) == state_bytes(base, (slice(i, i + 1), slice(None)))
    perm_i = np.array([2, 0, 1])
    perm_p = np.random.default_rng(7).permutation(P)
    Xperm = np.ascontiguousarray(X0[perm_i][:, perm_p])
    permuted = run(h.select(perm_i), Xperm, q[perm_i], 2)
    assert state_bytes(permuted) == state_bytes(base, np.ix_(perm_i, perm_p))


# ----------------------------------------------------------------------------- 4. return codes
def branch_point_homotopy():
    """``(1 - t) (x^2 + y^2) / sqrt 2 + t (x^2 - y^2)`` on P^1: a real square-root branch point.

    The two real roots ``x / y = +-sqrt(-c_y(t) / c_x(t))`` meet at ``t*`` where
    the coefficient of ``y^2`` vanishes and are imaginary below it; from real
    start points every iterate stays exactly real, so no path can pass ``t*``.
    """
    g = [VariableGroup((0, 1), True)]
    F = PolynomialSystem([[[2, 0], [0, 2]]], [[1.0, 1.0]], groups=g)
    G = PolynomialSystem([[[2, 0], [0, 2]]], [[1.0, -1.0]], groups=g)
    h = StraightLineHomotopy(F, G, F.coefficients(), G.coefficients(), gamma=1.0)
    iy = int(np.nonzero(h.structure.exponents[:, 1] == 2)[0][0])
    t_star = -h.a[0, iy].real / h.delta[0, iy].real
    return h, np.array([[[1.0, 1.0], [-1.0, 1.0]]]), t_star


def test_path_through_a_branch_point_stops_with_min_step_size():
    h, X0, t_star = branch_point_homotopy()
    st = track(h, X0, 1.0, 0.0)
    assert (st.code == TrackCode.MIN_STEP_SIZE).all()
    assert (st.step < DEFAULT.min_step).all()
    assert (st.x.imag == 0).all()
    # it stopped before the branch point, close to it: near a square-root branch point at
    # distance delta the controller's steps are proportional to delta
    assert ((st.t.real > t_star) & (st.t.real - t_star < np.sqrt(DEFAULT.min_step))).all()
    # the reference stops the same way; step for step only while the path is well conditioned:
    # the last steps shrink geometrically towards t*, where the condition number grows like
    # 1/sqrt(t - t*) and rounding (operation order differs) decides single accept/reject calls
    r = ref.track_batch(h, X0, (1.0, 0.0), DEFAULT)
    for p in range(2):
        assert r[0, p].code == st.code[0, p]
        assert r[0, p].t.real > t_star and r[0, p].t.real - t_star < np.sqrt(DEFAULT.min_step)
        total = int(st.accepted[0, p] + st.rejected[0, p])
        assert abs((r[0, p].accepted + r[0, p].rejected) - total) <= 0.1 * total


def test_max_steps():
    h, X0, wp, _ = case("bilinear")
    opts = TrackerOptions(max_steps=2)
    st = track_waypoints(h, X0, wp, opts, refine_iterations=1)
    assert (st.code == TrackCode.MAX_STEPS).all()
    assert (st.accepted + st.rejected == 2).all() and (st.tau < 1).all()
    assert np.isinf(st.residual).all() and np.isinf(st.condition).all()     # not refined
    assert (st.t == wp[0] + st.tau * (wp[1] - wp[0])).all()
    r = ref.track_batch(h, X0, wp, opts)
    sy = system_of(h)
    for p in range(X0.shape[1]):
        q = r[0, p]
        assert (q.code, q.accepted, q.rejected) == (st.code[0, p], st.accepted[0, p], st.rejected[0, p])
        c = h.a[0] + st.t[0, p] * h.delta[0]
        assert projective_distance(st.x[0, p], q.x, h.groups) <= root_tolerance(sy, c, st.x[0, p])


def test_failed_and_inactive_paths():
    h, X0, wp, _ = case("bilinear")
    X = 3.0 * X0[:, :5].copy()                 # not unit norm: inactive paths must keep it as is
    X[0, 1, 2] = np.nan                        # non-finite start
    X[0, 2] = 0.0                              # zero start: no patch, singular start Jacobian
    active = np.array([[True, True, True, False, True]])
    st = track_waypoints(h, X, wp, active=active, refine_iterations=1)
    assert st.code.tolist() == [[TrackCode.REACHED, TrackCode.FAILED, TrackCode.FAILED,
                                 TrackCode.TRACKING, TrackCode.REACHED]]
    bad = np.array([1, 2])
    assert (st.accepted[0, bad] == 0).all() and (st.rejected[0, bad] == 0).all()
    assert (st.t[0, bad] == wp[0]).all() and np.isinf(st.residual[0, bad]).all()
    # the inactive path keeps its input and no counters
    assert st.x[0, 3].tobytes() == X[0, 3].tobytes()
    assert (st.accepted[0, 3], st.rejected[0, 3]) == (0, 0) and np.isinf(st.residual[0, 3])
    # and the others are not disturbed: the same as tracked alone
    good = track_waypoints(h, X[:, [0, 4]], wp, refine_iterations=1)
    assert state_bytes(good) == state_bytes(st, np.s_[:, [0, 4]])
    r = ref.track_batch(h, X, wp, DEFAULT, paths=[(0, 1), (0, 2)])
    assert r[0, 1].code == r[0, 2].code == TrackCode.FAILED


# ----------------------------------------------------------------------------- 5. misuse
def test_misuse_raises_value_errors_naming_the_argument():
    h, X0, q = five_point([0, 1])
    wp = (1.0, 0.0)
    N, P, n = X0.shape
    bad = [
        (lambda: track(h, X0[0], 1.0, 0.0), "x0"),
        (lambda: track(h, X0[..., :-1], 1.0, 0.0), "x0"),
        (lambda: track(h, np.concatenate([X0, X0[:1]]), 1.0, 0.0), "x0"),
        (lambda: track_waypoints(h, X0, wp, active=np.ones((N, P + 1), bool)), "active"),
        (lambda: track_waypoints(h, X0, [1.0]), "waypoints"),
        (lambda: track_waypoints(h, X0, np.zeros((N, P))), "waypoints"),
        (lambda: track_waypoints(h, X0, wp, refine_iterations=0, quality=q[:, :-1]), "quality"),
        (lambda: track_waypoints(h, X0, wp, threads=0), "threads"),
        (lambda: track_waypoints(h, X0, wp, threads=1.5), "threads"),
        (lambda: refine(h, X0[0]), "x"),
        (lambda: refine(h, X0, quality=np.ones((N + 1, q.shape[1]))), "quality"),
        (lambda: TrackerOptions(max_steps=2.5), "max_steps"),
        (lambda: TrackerOptions(initial_step=np.nan), "initial_step"),
        (lambda: TrackerOptions(predictor="rk4"), "predictor"),
        (lambda: TrackerOptions(growth=0.5), "growth"),
        (lambda: TrackerOptions(shrink=0.1), "shrink"),
    ]
    for call, name in bad:
        with pytest.raises(ValueError, match=name):
            call()


@pytest.mark.parametrize("which", ["refine mask", "waypoints (N, P + 1, K + 1)"])
def test_misuse_names_the_argument(which):
    h, X0, _ = five_point([0])
    N, P, _ = X0.shape
    with pytest.raises(ValueError, match="mask" if which == "refine mask" else "waypoints"):
        if which == "refine mask":
            refine(h, X0, mask=np.ones((N, P + 1), bool))
        else:
            track_waypoints(h, X0, np.zeros((N, P + 1, 2)))


# ----------------------------------------------------------------------------- 6. waypoints
def test_waypoints_split_a_path_without_changing_it():
    """Tracking 1 -> 0.1 -> 0 passes 0.1 exactly where tracking 1 -> 0.1 ends (the first segment
    is the same computation, up to the final normalisation), starts at the normalised start."""
    h, X0, _, _ = case("dense_total_degree")
    both = track_waypoints(h, X0, (1.0, 0.1, 0.0), keep_waypoints=True, threads=1)
    first = track_waypoints(h, X0, (1.0, 0.1), threads=1)
    assert (both.code == TrackCode.REACHED).all() and (first.code == TrackCode.REACHED).all()
    n = h.n
    d = projective_distance(both.x_waypoints[:, :, 1], first.x, h.groups)
    assert (d <= 4 * n * EPS).all()
    assert (both.accepted > first.accepted).all()
    # waypoint 0: the start scaled to unit norm per group
    Xn = X0.copy()
    for g in h.groups:
        Xn[..., list(g)] /= np.linalg.norm(X0[..., list(g)], axis=-1, keepdims=True)
    assert np.abs(both.x_waypoints[:, :, 0] - Xn).max() <= 2 * n * EPS
    assert np.abs(X0 - Xn).max() > 0.1                    # the start was not normalised already
    # the last waypoint is the end point
    assert (projective_distance(both.x_waypoints[:, :, -1], both.x, h.groups) <= 4 * n * EPS).all()
    # zero-length segments are skipped; the point is recorded for them too
    rep = track_waypoints(h, X0, (1.0, 0.1, 0.1, 0.0), keep_waypoints=True, threads=1)
    assert rep.x.tobytes() == both.x.tobytes() and rep.accepted.tobytes() == both.accepted.tobytes()
    assert rep.x_waypoints[:, :, 2].tobytes() == rep.x_waypoints[:, :, 1].tobytes()


# ----------------------------------------------------------------------------- 7. GIL
def test_tracking_releases_the_gil():
    """While a batch is tracked on a worker thread (one C++ thread), the main thread keeps running.

    The measure is CPU time: the worker thread's during the call (the
    tracking itself, ``threads=1`` runs it on the calling thread) against the
    main thread's while it spins on a counter until the call returns.  With
    the GIL released both threads are runnable and the scheduler shares the
    cores fairly (ratio ~1 however loaded the machine is); were the GIL held,
    the main thread would sleep waiting for it for the whole call (ratio ~0:
    in place of the tracker, a GIL-holding C call, ``sorted`` of 2e6 floats,
    gave 0.02 where the tracker gives ~1).
    """
    h, X0, wp, _ = case("bilinear")
    X = np.ascontiguousarray(np.broadcast_to(X0, (100,) + X0.shape[1:]))
    span = {}

    def work():
        span["enter"] = True
        cpu = time.thread_time()
        span["state"] = track_waypoints(h, X, wp, threads=1)
        span["cpu"] = time.thread_time() - cpu
        span["exit"] = True

    worker = threading.Thread(target=work)
    worker.start()
    while "enter" not in span:
        pass
    cpu, count = time.thread_time(), 0
    while "exit" not in span:
        count += 1
    main_cpu = time.thread_time() - cpu
    worker.join()
    assert (span["state"].code == TrackCode.REACHED).all()
    assert span["cpu"] > 0.02                    # long against the 5 ms GIL switch interval
    assert count > 1000                          # the counter advanced substantially
    assert main_cpu > 0.25 * span["cpu"]         # and the main thread ran throughout the call


def test_non_numeric_points_are_misuse():
    h, X0, _ = five_point([0])
    bad = X0.astype(object)
    bad[0, 0, 0] = "one"
    with pytest.raises(ValueError, match="x0"):
        track_waypoints(h, bad, [1.0, 0.0])
    with pytest.raises(ValueError, match="x0"):
        track_waypoints(h, "not points", [1.0, 0.0])


def test_concurrent_callers_and_forked_children_get_the_same_results():
    """The worker pool is shared: Python threads calling at once, and a forked child (which
    has none of the parent's threads), must still get every path, bit for bit."""
    import os
    import threading
    hs = [five_point([k]) for k in range(4)]
    ref = [track_waypoints(h, X0, [1.0, 0.0], threads=1).x for h, X0, _ in hs]
    got = [None] * len(hs)

    def work(k):
        h, X0, _ = hs[k]
        got[k] = track_waypoints(h, X0, [1.0, 0.0], threads=2).x

    ts = [threading.Thread(target=work, args=(k,)) for k in range(len(hs))]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    assert all(np.array_equal(g, r) for g, r in zip(got, ref))
    if not hasattr(os, "fork"):
        return
    pid = os.fork()
    if pid == 0:        # child: use the pool (created in the parent above) again
        h, X0, _ = hs[0]
        ok = np.array_equal(track_waypoints(h, X0, [1.0, 0.0], threads=2).x, ref[0])
        os._exit(0 if ok else 3)
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0
