"""Endpoints near t = 0: valuations (at infinity or not), the Cauchy endgame, winding numbers, limits.

Whether a path goes to infinity is read from its valuation: on geometric
waypoints ``t_k = t_e r**k`` below the endgame radius the homogenising
coordinate of the unit-norm representative decays like ``t**v``, ``v > 0``,
for a diverging path and tends to a nonzero limit for a finite one
(:func:`infinity_valuation`); no residual enters that decision, since points
at infinity of a singular component solve the homogenised equations.

A path ``x(t)`` of a homotopy has a Puiseux expansion in ``s = t**(1/c)``
near ``t = 0``; ``c`` is its *winding number* (cycle number).  Tracking
around the circle ``|t| = r`` returns to the starting point after exactly
``c`` loops, and the limit ``x(0)`` is the mean of ``x`` over those loops
(Cauchy's integral formula in ``s``; the trapezoid rule on equispaced samples
converges geometrically).  Repeating at radii ``r, r * ratio, ...`` until two
estimates agree gives the endpoint of a singular path, whose Jacobian at
``t = 0`` is singular so that plain tracking cannot reach it.

The whole endgame of a path runs in the compiled core
(:func:`homotopy.tracker.cauchy_endgame_paths`, ``homotopy/_core/endgame.cpp``):
each loop is one job of the lane tracker through the ``samples_per_loop + 1``
points of the circle (chords between them), and the next job of a path (a
loop, a move inward) is handed out as the previous one ends, paths spread
over threads.  The samples are averaged in the fixed affine chart of the
homotopy's patches (the tracker's own unit-norm representatives carry a
phase that need not return after a loop).

References
----------
A.P. Morgan, A.J. Sommese, C.W. Wampler, "Computing singular solutions to
nonlinear analytic systems", Numer. Math. 58 (1991).
P. Breiding, S. Timme, "HomotopyContinuation.jl: A package for homotopy
continuation in Julia", ICMS 2018 (valuations and the at-infinity test).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .tracker import DEFAULT, TrackerOptions, cauchy_endgame_paths

__all__ = ["EndgameOptions", "EndgameResult", "cauchy_endgame", "to_chart", "valuation_waypoints",
           "infinity_valuation", "clearly_finite", "endgame_start"]


@dataclass(frozen=True)
class EndgameOptions:
    """Settings of the Cauchy endgame.

    Parameters
    ----------
    start_radius : float
        ``t`` at which the endgame begins. Default 0.1.
    ratio : float
        Radius reduction between estimates. Default 0.25.
    samples_per_loop : int
        Chords per loop around the circle. Default 12.
    max_winding : int
        Largest winding number looked for. Default 16 (the 16-fold roots of
        the Dayton-Zeng system dz2 come in cycles of winding numbers 4 and 12;
        only paths whose loops have not closed take the extra loops).
    max_rounds : int
        Number of radii tried. Default 10.
    tol : float
        Relative agreement of successive estimates that ends the endgame.
        Default 1e-9.
    valuation_ratio : float
        Ratio of the geometric waypoints ``t_k = start_radius * ratio**k``
        below the endgame radius at which the first pass keeps the point of
        every path (for :func:`infinity_valuation`). Default 0.1.
    valuation_points : int
        Number of those waypoints below ``start_radius``. Default 10 (down to
        ``t = 1e-11``).
    min_valuation : float
        A path whose homogenising coordinate decays like ``t**v`` with a
        steady ``v`` at least this is at infinity (its valuation in the
        affine chart is ``-v``; the smallest positive one of a cycle of
        winding number ``c`` is ``1/c``, so the default resolves every cycle
        up to winding number 10; a path diverging more slowly gets no
        verdict here, rather than risk one for a path whose points are lost
        in rounding: near the roots of Wilkinson's polynomial of degree 20
        (condition 5e13) tracked paths wander off with estimates of 0.06-0.08
        over ten decades of ``t``). Default 0.1.
    valuation_spread : float
        Largest spread of the last three valuation estimates, relative to the
        last, that counts as steady (see :func:`infinity_valuation` for why
        it separates finite endpoints of winding number up to 19). Default 0.25.
    infinity_floor : float
        A path that decayed steadily (two agreeing estimates) and whose
        ``|h| / ||x||`` is below this at its last point is at infinity even
        where later estimates are lost in rounding or the tracker stalled.
        Default 1e-6.
    deepest_start : float
        With the valuation waypoints, a path's Cauchy endgame starts at the
        deepest waypoint before the one where the tracker stopped, but not
        below this ``t`` (the deeper, the likelier inside the disc where
        its Puiseux series converges; see :func:`cauchy_endgame`).
        Default 1e-10 (the 131-fold root of the Dayton-Zeng system dz1 from
        a linear-product start: its cycles of winding number 7 give
        agreeing but wrong estimates from 1e-6, which the residual test
        rejects, and the root from 1e-10).
    adaptive_loops : bool
        A loop or move that the double-precision tracker fails (its corrector stalls at the
        rounding floor near a cluster of branches) is tracked again by the compiled adaptive
        precision tracker before the path stops (Bates, Hauenstein, Sommese, Wampler 2008, see
        :func:`homotopy.tracker.track_adaptive`): with the residuals in double-double and the
        linear algebra in double (its ``mixed`` stage) while the Jacobian's condition allows,
        in double-double beyond. Default False: the first
        pass of :func:`homotopy.solve` keeps to double precision, and its re-tracking passes
        (the paths it could not settle) turn this on.
    """

    start_radius: float = 0.1
    ratio: float = 0.25
    samples_per_loop: int = 12
    max_winding: int = 16
    max_rounds: int = 10
    tol: float = 1e-9
    valuation_ratio: float = 0.1
    valuation_points: int = 10
    min_valuation: float = 0.1
    valuation_spread: float = 0.25
    infinity_floor: float = 1e-6
    deepest_start: float = 1e-10
    adaptive_loops: bool = False

    def __post_init__(self):
        if not isinstance(self.adaptive_loops, (bool, np.bool_)):
            raise ValueError(f"adaptive_loops must be a bool, got {self.adaptive_loops!r}")
        for name in ("samples_per_loop", "max_winding", "max_rounds"):
            v = getattr(self, name)
            if not (isinstance(v, (int, np.integer)) and v >= (1 if name == "samples_per_loop" else 0)):
                raise ValueError(f"{name} must be an integer >= {1 if name == 'samples_per_loop' else 0}, got {v!r}")
        for name in ("start_radius", "tol", "deepest_start"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float, np.floating)) and np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number, got {v!r}")
        if not (0 < self.ratio < 1):
            raise ValueError(f"ratio must be in (0, 1), got {self.ratio!r}")
        if not (0 < self.valuation_ratio < 1):
            raise ValueError(f"valuation_ratio must be in (0, 1), got {self.valuation_ratio!r}")
        if not (isinstance(self.valuation_points, (int, np.integer)) and self.valuation_points >= 4):
            raise ValueError(f"valuation_points must be an integer >= 4, got {self.valuation_points!r}")


@dataclass
class EndgameResult:
    """Per-path endgame outcome (arrays of shape (N, P) unless noted).

    Attributes
    ----------
    x : (N, P, n)  limit estimate (in the chart of the homotopy's patches)
    winding : int winding number (0 where the loops did not close)
    converged : bool  two successive estimates agreed to ``tol``
    accuracy : relative difference of the last two estimates
    radius : last radius used
    steps : int  tracker steps (accepted + rejected) spent on the loops and moves
    principal : principal part of the last closed round's samples as a Laurent series in
        ``s = t**(1/c)``, relative (see :func:`homotopy.tracker.cauchy_endgame_paths`; inf where
        no loop closed): well above the samples' error, the loops enclosed other branch points
        and the estimate is the mean of a cluster, not a limit
    """

    x: np.ndarray
    winding: np.ndarray
    converged: np.ndarray
    accuracy: np.ndarray
    radius: np.ndarray
    steps: np.ndarray = None
    principal: np.ndarray = None


def to_chart(X, groups, patches) -> np.ndarray:
    """Scale every group of ``X`` (N, ..., n) so that its patch value is 1.

    ``patches`` has shape (N or 1, n_groups, n).
    """
    X = np.array(X, dtype=np.complex128, copy=True)
    A = np.asarray(patches)
    lead = (A.shape[0],) + (1,) * (X.ndim - 2)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):   # inactive paths' rows
        for g, idx in enumerate(groups):
            idx = list(idx)
            a = A[:, g, idx].reshape(lead + (len(idx),))
            s = (X[..., idx] * a).sum(axis=-1, keepdims=True)
            X[..., idx] /= s
    return X


def endgame_start(last, options: EndgameOptions):
    """Where each path's Cauchy endgame starts: the deepest valuation waypoint before the last one
    on the path, not below ``options.deepest_start``.

    Parameters
    ----------
    last : ndarray of int (N, P)
        Index of the last waypoint on each path (see :func:`infinity_valuation`).
    options : EndgameOptions

    Returns
    -------
    index : ndarray of int (N, P)
        Into :func:`valuation_waypoints` (at least 1, the endgame radius).
    t : ndarray (N, P)
        The waypoints' ``t``.
    """
    o = options
    deepest = 1 + int(np.floor(np.log(o.deepest_start / o.start_radius) / np.log(o.valuation_ratio) + 1e-9))
    k = np.clip(np.asarray(last) - 1, 1, max(1, min(deepest, o.valuation_points + 1)))
    return k, o.start_radius * o.valuation_ratio ** (k - 1.0)


def valuation_waypoints(options: EndgameOptions) -> np.ndarray:
    """The first pass's values of ``t``: 1, the endgame radius, the geometric points below it, 0.

    Parameters
    ----------
    options : EndgameOptions
        ``start_radius``, ``valuation_ratio`` and ``valuation_points``.

    Returns
    -------
    ndarray of complex (valuation_points + 3,), read-only

    Examples
    --------
    >>> valuation_waypoints(EndgameOptions(valuation_points=4)).real
    array([1.e+00, 1.e-01, 1.e-02, 1.e-03, 1.e-04, 1.e-05, 0.e+00])
    """
    return _valuation_waypoints(options)


@lru_cache(maxsize=32)
def _valuation_waypoints(o):
    t = o.start_radius * o.valuation_ratio ** np.arange(o.valuation_points + 1)
    w = np.concatenate([[1.0], t, [0.0]]).astype(np.complex128)
    w.flags.writeable = False              # (shared between calls)
    return w


def infinity_valuation(measure, segment, reached, options: EndgameOptions = EndgameOptions(),
                       final_measure=None, final_t=None):
    """Paths going to infinity, from the decay of their homogenising coordinate.

    Near ``t = 0`` a path has a Puiseux expansion ``x(t) = a t**w + ...`` in
    each coordinate of the affine chart; it goes to infinity exactly when a
    coordinate has a negative valuation ``w``, that is when
    ``m(t) = |h| / ||x||`` (the homogenising coordinate of the unit-norm
    representative) decays like ``t**v`` with ``v = -min w > 0``.  On the
    geometric waypoints ``t_k = t_e r**k`` the estimates
    ``v_k = log(m_{k+1} / m_k) / log r`` converge to ``v`` like
    ``v + A q**k`` with ``q = r**(1/c)`` for a cycle of winding number ``c``.

    A path is at infinity when its last three estimates are at least
    ``min_valuation``, their spread is at most ``valuation_spread`` times the
    last one, and they do not head for 0: they agree to 2%, or they grow
    while ``m`` has fallen below 1e-2 (a tracker lost in rounding near an
    ill-conditioned root, as on Wilkinson's polynomial of degree 20,
    wanders off with slowly growing estimates but no such fall), or their
    differences shrink and Aitken's extrapolation
    ``v_k - (v_k - v_{k-1})**2 / (v_k - 2 v_{k-1} + v_{k-2})`` is at least
    ``min_valuation``.  A finite endpoint has ``v = 0``: close to ``t = 0``
    its estimates shrink by ``q`` per waypoint (Aitken's limit is 0, and
    their spread over three is ``(1 - q**2) / q**2`` times the last, above
    the default 0.25 for winding numbers up to 19 at the default ratio
    0.1); further out, where ``m`` still falls towards its limit, they
    fall by growing differences.  For a path that stalled, the window may
    end one or two estimates before its last if ``m``
    still decays at all (the points where a tracker stalls are the least
    accurate), and the point where it stalled gives one more estimate
    (from the last waypoint to it).  A path with two agreeing estimates
    anywhere whose last ``m`` is below ``infinity_floor`` is at infinity as
    well: below that the decay is lost in the rounding of the unit-norm
    representative, or the tracker stalls.  A path that stalls before two
    estimates gets no verdict here.

    Parameters
    ----------
    measure : ndarray (N, P, K + 1)
        ``m`` at the waypoints of :func:`valuation_waypoints` (index 0 at
        ``t = 1``, index 1 at ``start_radius``, the last at ``t = 0``).
    segment, reached : ndarray (N, P)
        The tracker's segment index and whether the path reached ``t = 0``
        (the waypoints up to ``segment`` hold points of the path).
    options : EndgameOptions
    final_measure, final_t : ndarray (N, P), optional
        ``m`` at the point where a path stopped, and its ``t``.

    Returns
    -------
    diverging : ndarray of bool (N, P)
    valuation : ndarray (N, P)
        The last estimate of ``v`` (NaN where there is none).
    last : ndarray of int (N, P)
        Index of the last waypoint on the path.

    References
    ----------
    P. Breiding, S. Timme, "HomotopyContinuation.jl: A package for homotopy
    continuation in Julia", ICMS 2018 (the valuation-based endgame and its at-infinity test);
    B. Huber, J. Verschelde, "Polyhedral end games for polynomial continuation",
    Numer. Algorithms 18 (1998) (valuations from the path's power series).
    """
    o = options
    m = np.asarray(measure, dtype=float)
    shape = m.shape[:-1]
    # every path on its own: one row per path of flat (M, K + 1) arrays, indexed by row (the
    # estimates of a path never mix with another's)
    m = m.reshape(-1, m.shape[-1])
    reached = _per_path(reached, shape, bool)
    rows = np.arange(len(m))
    kmax = o.valuation_points + 1                 # the last geometric waypoint
    last = np.where(reached, kmax, np.minimum(_per_path(segment, shape), kmax))
    lr = np.log(o.valuation_ratio)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        lm = np.log(m[:, 1:kmax + 1])             # waypoints 1..kmax
        v = np.full((len(m), kmax), np.nan)
        v[:, :-1] = (lm[:, 1:] - lm[:, :-1]) / lr         # v[j]: waypoints j+1 -> j+2
        v[:, :-1][np.arange(2, kmax + 1) > last[:, None]] = np.nan
        J = last - 2                              # index of the last estimate on the path
        m_last = m[rows, last]
        if final_measure is not None:
            fm = _per_path(final_measure, shape)
            t_last = o.start_radius * o.valuation_ratio ** (last - 1.0)
            tf = np.abs(_per_path(final_t, shape))
            vf = np.log(fm / m_last) / np.log(tf / t_last)
            extra = ~reached & (last >= 1) & (tf < 0.5 * t_last) & np.isfinite(vf)
            J = np.where(extra, J + 1, J)
            v[rows[extra], np.maximum(J[extra], 0)] = vf[extra]
            m_last = np.where(extra, np.fmin(m_last, fm), m_last)
        ok = v >= o.min_valuation                 # NaN (off the path) is not

        def at(a, i):                             # a[path, i] per path, False where i < 0
            return a[rows, np.minimum(np.maximum(i, 0), a.shape[-1] - 1)] & (i >= 0)

        v_last = v[rows, np.maximum(J, 0)]
        v_out = np.where(J >= 0, v_last, np.nan).reshape(shape)
        # every verdict below needs one of the last three estimates >= min_valuation, or the last
        # m below infinity_floor: without such a path (none heading for infinity) it is decided
        # (no estimate lies beyond J: there v is NaN, ok False)
        if not ((m_last < o.infinity_floor).any()
                or (ok & (np.arange(kmax) >= J[:, None] - 2)).any()):
            return np.zeros(shape, dtype=bool), v_out, last.reshape(shape)
        v_pos = v > 0

        def steady(w):                            # w agreeing estimates ending at each index
            lo, hi, good = v.copy(), v.copy(), ok.copy()
            for d in range(1, w):
                sh = np.roll(v, d, axis=-1)
                lo, hi = np.fmin(lo, sh), np.fmax(hi, sh)
                good &= np.roll(ok, d, axis=-1)
                good[..., :d] = False
            return good & ((hi - lo) <= o.valuation_spread * np.abs(v))

        # three estimates converging to a positive limit: agreeing to 2%, or differences that
        # shrink (a geometric approach, like v + A q**k) towards an Aitken limit that is positive
        v1, v2 = np.roll(v, 1, axis=-1), np.roll(v, 2, axis=-1)
        d1, d0 = v - v1, v1 - v2
        shrink = np.abs(d1) <= np.abs(d0)
        aitken = v - np.where(shrink & (d1 != d0), d1 * d1 / np.where(d1 != d0, d1 - d0, 1.0), 0.0)
        s3 = steady(3) & ((np.fmax(np.abs(d1), np.abs(d0)) <= 0.02 * np.abs(v))
                          | (shrink & (aitken >= o.min_valuation))
                          | ((d1 >= 0) & (d0 >= 0) & (m_last[:, None] <= 1e-2)))
        diverging = at(s3, J)
        for d in (1, 2):                          # a stalled path's last points are the least accurate
            tail = np.ones(last.shape, dtype=bool)
            for e in range(d):
                tail &= at(v_pos, J - e)
            diverging |= ~reached & tail & at(s3, J - d)
        diverging |= steady(2).any(axis=-1) & (m_last < o.infinity_floor)
    return diverging.reshape(shape), v_out, last.reshape(shape)


def clearly_finite(measure, options: EndgameOptions = EndgameOptions()) -> bool:
    """True when :func:`infinity_valuation` would find no path diverging, for paths that all
    reached the last geometric waypoint, decided from a few ratios of the measure.

    Every verdict of :func:`infinity_valuation` needs one of a path's last three estimates
    ``v_j = log(m_{j+2} / m_{j+1}) / log r`` at least ``min_valuation`` (a ratio
    ``m_{j+2} / m_{j+1}`` at most ``r**min_valuation``) or its last ``m`` below
    ``infinity_floor``.  Both are tested here with a margin of 1e-6 (relative) against the
    rounding of the logarithms, so a True never contradicts the full computation; False means
    only "not decided here" (run :func:`infinity_valuation`).

    Parameters
    ----------
    measure : ndarray (..., K + 1)
        ``m`` at the waypoints of :func:`valuation_waypoints` (the last column, at ``t = 0``,
        is not read); every path at the last geometric waypoint, without a stall point.
    options : EndgameOptions

    Returns
    -------
    bool
    """
    kmax = options.valuation_points + 1
    m = np.asarray(measure, dtype=float)
    tail = m[..., kmax - 3:kmax + 1]                  # the four points of the last three estimates
    q_thr, floor_thr = clearly_finite_thresholds(options)
    with np.errstate(divide="ignore", invalid="ignore"):
        q = tail[..., 1:] / tail[..., :-1]
    return bool((q > q_thr).all() and (tail[..., -1] > floor_thr).all())


def clearly_finite_thresholds(options: EndgameOptions = EndgameOptions()):
    """The bounds of :func:`clearly_finite` (its ratios and its last measure must exceed them), with
    their margins: also the compiled tracker's checkpoint's, which applies the test path by path
    (:func:`homotopy.tracker.track_waypoints`)."""
    o = options
    return o.valuation_ratio ** o.min_valuation * (1 + 1e-6), o.infinity_floor * (1 + 1e-6)


def _per_path(a, shape, dtype=None):
    """``a`` as a flat array with one entry per path of ``shape`` (broadcast if need be)."""
    a = np.asarray(a, dtype=dtype)
    return (a if a.shape == shape else np.broadcast_to(a, shape)).reshape(-1)


def _chart_patches(homotopy):
    if homotopy.patches is not None:
        return homotopy.patches
    rng = np.random.default_rng(0)       # a fixed generic chart; any generic one will do
    A = np.zeros((1, len(homotopy.groups), homotopy.n), dtype=np.complex128)
    for g, idx in enumerate(homotopy.groups):
        v = rng.standard_normal(len(idx)) + 1j * rng.standard_normal(len(idx))
        A[0, g, list(idx)] = v / np.linalg.norm(v)
    return A


def cauchy_endgame(homotopy, x, active, options: EndgameOptions = EndgameOptions(),
                   tracker_options: TrackerOptions = DEFAULT, threads=None, radius=None) -> EndgameResult:
    """Run the Cauchy endgame on the paths marked ``active``.

    Parameters
    ----------
    homotopy : StraightLineHomotopy
    x : ndarray (N, P, n)
        Points on the paths at ``t = radius`` (real).
    active : ndarray of bool (N, P)
    options : EndgameOptions
    tracker_options : TrackerOptions
    threads : int, optional
    radius : float or ndarray (N, P), optional
        Where each path's endgame starts (default ``options.start_radius``).
        Two estimates agree whenever no branch point of the path lies
        between their circles, also outside the disc where the path's
        Puiseux series converges (then the estimates are not its limit):
        the deeper a path's endgame starts, the likelier it starts inside.

    Returns
    -------
    EndgameResult

    Examples
    --------
    A double root: the path from the start root meets the other one at t = 0, and the loops
    around t = 0 close after two turns (winding number 2).

    >>> import numpy as np
    >>> from homotopy import parse_system
    >>> from homotopy.start import total_degree_homotopy
    >>> from homotopy.tracker import track_waypoints
    >>> ws, h, X0 = total_degree_homotopy(parse_system("(x - 2)^2", "x"), np.random.default_rng(0))
    >>> st = track_waypoints(h, X0, [1.0, 0.1])                        # to the endgame's circle
    >>> eg = cauchy_endgame(h, st.x, np.ones((1, 2), dtype=bool), radius=0.1)
    >>> eg.winding.tolist(), bool(np.allclose(ws.to_original(eg.x[0])[:, 0], 2.0, atol=1e-8))
    ([[2, 2]], True)
    """
    o = options
    r0 = o.start_radius if radius is None else radius
    xe, winding, steps, converged, accuracy, rad, pp = cauchy_endgame_paths(
        homotopy, np.asarray(x, dtype=np.complex128), r0, _chart_patches(homotopy), tracker_options, active=active,
        samples_per_loop=o.samples_per_loop, max_winding=o.max_winding, max_rounds=o.max_rounds, ratio=o.ratio,
        tol=o.tol, threads=threads, adaptive=o.adaptive_loops, principal=True)
    return EndgameResult(x=xe, winding=winding, converged=converged, accuracy=accuracy, radius=rad, steps=steps,
                         principal=pp)
