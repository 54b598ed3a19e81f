"""The solve pipeline: start system -> tracking -> endgame -> jumps -> refine -> certify.

:func:`solve` takes any square :class:`~homotopy.system.PolynomialSystem`
and returns a :class:`~homotopy.result.SolveResult` with the status of every
path.  :func:`solve_homotopy` runs the same pipeline on a prepared
:class:`~homotopy.homotopy.StraightLineHomotopy` over many instances at once;
it is what problem-specific solvers (the five-pair solver of ``relori``) and
parameter homotopies build on.

Pipeline per path (all paths and instances advance together):

1. one call of the compiled tracker takes every path from ``t = 1``
   through the endgame radius ``t_e`` (default 0.1) and geometric waypoints
   below it (``t_e 10**-k``, k = 1..10, where the point is kept) to ``t = 0``
   and refines it there with Newton, reporting the residual and the
   condition number;
2. at infinity: a path whose homogenising coordinate decays like a steady
   positive power of ``t`` on the waypoints (its valuation), wherever the
   tracker stopped (:func:`~homotopy.endgame.infinity_valuation`); no
   residual enters this verdict;
3. non-singular: a refined end whose residual and condition number are
   small at the unit-norm homogeneous representative or in the variables'
   own scale (:meth:`~homotopy.homotopy.WorkingSystem.scaled_quality`, which
   does not change when ``x = 10 y``);
4. the rest that reached ``t_e`` run the Cauchy endgame (winding number and
   limit); a limit is a singular root only if its residual is within what
   the limit's accuracy allows
   (:meth:`~homotopy.homotopy.WorkingSystem.root_excess`); a limit that is
   not a root means the circles enclosed another branch point, and the
   endgame runs again from deeper inside (:func:`_deeper_endgames`); a path
   without a verdict stays failed;
5. path jumps: clusters of coinciding non-singular endpoints (under a
   rounding-safe projective distance, and together with their images under
   the homotopy's symmetries when it has any), and paths that ended without
   a verdict, are re-tracked from their start points with
   :data:`~homotopy.tracker.CONSERVATIVE`, and so is, after that, a path not
   re-tracked yet that a re-tracked one now coincides with (the path that
   had jumped onto its root), while there is one; instances still
   inconsistent are re-run on every path with a fresh gamma (the better run
   is kept).

Python orchestrates and works on whole arrays; a well-behaved instance costs
one tracker call and one coincidence test.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from .bezout import multihomogeneous_bezout_number, total_degree_bezout_number
from .cycles import incomplete_cycles
from .endgame import (EndgameOptions, EndgameResult, _chart_patches, cauchy_endgame, clearly_finite,
                      clearly_finite_thresholds, endgame_start, infinity_valuation, to_chart, valuation_waypoints)
from .homotopy import MODES, StraightLineHomotopy, WorkingSystem, homogenize, random_gamma, random_patches
from .jumps import duplicate_clusters, duplicate_tolerance, find_jumps, projective_distance, relative_distance
from .precision import PrecisionOptions, escalate
from .result import STATUS_CODES, PathStatus, SolveResult
from .simple_roots import SIMPLE_CONDITION, chart_simple
from .start import linear_product_homotopy, normalize_to_patches, total_degree_start_system
from .system import PolynomialSystem
from .tracker import (CONSERVATIVE, DEFAULT, FAST, TrackCode, TrackerOptions, TrackState, refine,
                      track_adaptive, track_waypoints)

__all__ = ["SolverOptions", "solve", "solve_homotopy", "parameter_homotopy", "as_generator", "first_pass_tracker"]

_EPS = np.finfo(float).eps
#: Largest principal part (relative) of an endgame's samples whose limit can be a singular root
#: (see _classify_limits): half the digits of double precision.
_PRINCIPAL_TOL = float(np.sqrt(_EPS))
_DD_EPS = 2.0 ** -106           # unit roundoff of double-double
#: Newton steps at t = 0 from outside a cluster of c roots before the polish (see _resolve_clusters):
#: they shrink the distance by (c - 1) / c each; 40 take 0.05 to 5e-14 for c = 2 and to 5e-9 for c = 3.
_CLUSTER_NEWTON = 40
_SUCCESS = STATUS_CODES[PathStatus.SUCCESS]
_SINGULAR = STATUS_CODES[PathStatus.SINGULAR]
_FAILED = STATUS_CODES[PathStatus.FAILED]
_MIN_STEP = STATUS_CODES[PathStatus.MIN_STEP_SIZE]
_MAX_STEPS = STATUS_CODES[PathStatus.MAX_STEPS]
_AT_INFINITY = STATUS_CODES[PathStatus.AT_INFINITY]
_POSITIVE_DIMENSIONAL = STATUS_CODES[PathStatus.POSITIVE_DIMENSIONAL]
_TIME_LIMIT = STATUS_CODES[PathStatus.TIME_LIMIT]
# the tracker's codes as plain ints: numpy compares an array with an IntEnum member about 7x
# slower than with an int (its attribute lookups on the enum class), on every solve's path
_REACHED, _TRACKING = int(TrackCode.REACHED), int(TrackCode.TRACKING)


def as_generator(seed):
    """A ``numpy.random.Generator`` from an int, a SeedSequence, None or a Generator."""
    if isinstance(seed, np.random.Generator):
        return seed
    if seed is not None and not isinstance(seed, (int, np.integer, np.random.SeedSequence)):
        raise ValueError("seed must be an int, a SeedSequence, None or a numpy.random.Generator, "
                         f"got {type(seed).__name__}")
    if isinstance(seed, (int, np.integer)) and seed < 0:
        raise ValueError(f"seed must be non-negative, got {seed}")
    return np.random.default_rng(seed)


@dataclass(frozen=True)
class SolverOptions:
    """Settings of the solve pipeline beyond the tracker.

    Parameters
    ----------
    tracker : TrackerOptions or None
        Main tracking settings.  Default None: by the kind of start system
        (:func:`first_pass_tracker`): :data:`~homotopy.tracker.FAST` for a
        linear-product start on projective groups only (no path can diverge;
        ``studies/projective_presets.py``), :data:`~homotopy.tracker.DEFAULT`
        otherwise.
    retrack : TrackerOptions
        Settings for re-tracking suspected jumps. Default
        :data:`~homotopy.tracker.CONSERVATIVE`.
    endgame : EndgameOptions
    singular_condition : float
        Condition number (Frobenius, at the unit-norm representative with
        orthogonal patch rows) above which an endpoint is singular: in double
        precision a root that close to singular cannot be told from a
        multiple one. Default 1e8.
    at_infinity_tol : float
        ``|h| / |x|`` below which an endpoint reached at ``t = 0`` (or an
        endgame limit) is at infinity. Paths are at infinity first of all
        by their valuation (:func:`~homotopy.endgame.infinity_valuation`, set
        in ``endgame``), whatever their residual. Default 1e-7.
    residual_tol : float
        Largest scaled residual of a non-singular endpoint. Default 1e-9.
    duplicate_tol : float
        Projective distance below which two non-singular endpoints coincide
        (raised to ``64 eps cond`` for ill-conditioned ones). Default 1e-8.
    max_repair_rounds : int
        Rounds of re-tracking with a fresh gamma after the tight re-track.
        Default 2.
    refine_iterations : int
        Largest number of Newton iterations at ``t = 0``. Default 6: the
        refinement stops as soon as a correction is at rounding level (1e-13)
        or no longer shrinks quadratically (by less than 4x), usually after
        2-4 iterations from a tracked endpoint.
    singular_residual_tol : float
        Largest scaled residual of a singular endpoint (the endgame limit is
        less accurate than a Newton-refined root); a converged endgame limit
        above it is a failed path and gets re-tracked. Default 1e-6.
    threads : int or None
        Threads of the compiled tracker; None for every core of the process.
    expect_nonsingular : bool
        The family's roots are non-singular for generic data (the five-point
        problem's 20): a path ending at a singular endpoint is suspect, like a
        failed one, and gets re-tracked with ``retrack`` and then with fresh
        gammas; an endpoint still singular after that is reported singular.
        (Two close simple roots can look like one double root to a loose
        tracker and its endgame.)  A singular endpoint that the re-tracking
        confirms -- the same limit (projective distance below
        ``sqrt(duplicate_tol)``) with the same winding number from the tighter
        tracker, or a winding number ``c`` that ``c`` ends share at that point
        (the whole cycle of a multiple root), or a winding-1 limit that Newton in
        double-double shows to be a simple root no other end shares (singular
        only by its condition, which no gamma changes), or a singular limit that
        a fresh-gamma run found again with its whole cycle -- is no longer
        suspect: fresh gammas are spent only on what the trackers have not
        settled.  The mean of a cluster of simple roots that the endgame's loops
        cannot tell apart (near a critical surface) is resolved into its roots
        by Newton at ``t = 0`` where that can be verified
        (``_resolve_clusters``).  Default False.
    time_limit : float or None
        Seconds a solve may take.  The first pass then tracks the paths in
        blocks (of ``time_block`` paths) and starts no block after the limit;
        re-tracking, repair rounds and endgames start only before it.  Paths
        left unfinished end with status ``time_limit``.  The limit is checked
        between compiled calls, so a solve can overrun it by one block or
        one endgame.  Default None (no limit).
    time_block : int
        Paths per first-pass block under a time limit. Default 256.
    shortfall_rounds : int
        With an expected number of solutions (``solve(expected=...)``),
        rounds of re-tracking, with a fresh gamma and the ``retrack``
        settings each, of the paths that did not end at a finite root while
        fewer roots (with multiplicity) than expected are found.  Default 3.
    """

    tracker: TrackerOptions = None
    retrack: TrackerOptions = CONSERVATIVE
    endgame: EndgameOptions = EndgameOptions()
    singular_condition: float = 1e8
    at_infinity_tol: float = 1e-7
    residual_tol: float = 1e-9
    duplicate_tol: float = 1e-8
    max_repair_rounds: int = 2
    refine_iterations: int = 6
    singular_residual_tol: float = 1e-6
    threads: int = None
    expect_nonsingular: bool = False
    time_limit: float = None
    time_block: int = 256
    shortfall_rounds: int = 3

    def __post_init__(self):
        t = self.time_limit
        if t is not None and not (isinstance(t, (int, float, np.floating, np.integer)) and t > 0):
            raise ValueError(f"time_limit must be a positive number of seconds or None, got {t!r}")
        if not (isinstance(self.time_block, (int, np.integer)) and self.time_block >= 1):
            raise ValueError(f"time_block must be a positive integer, got {self.time_block!r}")
        if not (isinstance(self.shortfall_rounds, (int, np.integer)) and self.shortfall_rounds >= 0):
            raise ValueError(f"shortfall_rounds must be a non-negative integer, got {self.shortfall_rounds!r}")


def first_pass_tracker(options: SolverOptions, start_system: str = "multihomogeneous",
                       projective_only: bool = False) -> TrackerOptions:
    """The tracker settings of the first pass: ``options.tracker``, or when it is None the preset
    for the kind of start system.

    A linear-product start (``start_system="multihomogeneous"``) on a system whose groups are all
    projective has no homogenising coordinate, so no path can diverge and every endpoint is
    judged by the compiled verdict (residual, condition, coincidences), a jump showing as two
    coinciding endpoints that are re-tracked: :data:`~homotopy.tracker.FAST` (about 30% fewer
    steps than :data:`~homotopy.tracker.DEFAULT` on such systems, no root lost, measured by
    ``studies/projective_presets.py``).  Every other kind (affine groups, the total-degree start,
    parameter homotopies): :data:`~homotopy.tracker.DEFAULT`, whose tight contraction test
    the clustered roots of affine systems need (``studies/tracker_tuning.py``).

    Parameters
    ----------
    options : SolverOptions
    start_system : {"multihomogeneous", "total_degree", "parameter"}
        The kind of start: ``"parameter"`` for a parameter homotopy or any other homotopy a
        caller prepared (:func:`solve_homotopy`).
    projective_only : bool
        The system's working groups are all projective groups of the user's (no affine group).

    Returns
    -------
    TrackerOptions
    """
    if options.tracker is not None:
        return options.tracker
    return FAST if start_system == "multihomogeneous" and projective_only else DEFAULT


def _past(deadline) -> bool:
    """The time limit (a ``time.perf_counter`` value, or None for none) has passed."""
    return deadline is not None and time.perf_counter() > deadline


def _first_pass(tw, h, X0, wps, tracker, active, deadline, block, **kw):
    """The first tracking pass: one call, or under a time limit blocks of paths started only before
    the deadline.  Returns the TrackState and the mask of paths it tracked (or that were inactive)."""
    N, P, _ = X0.shape
    if deadline is None:
        return tw(h, X0, wps, tracker, active=active, **kw), np.ones((N, P), dtype=bool)
    parts, stop = [], P
    for a in range(0, P, block):
        if _past(deadline):
            stop = a
            break
        b = slice(a, min(P, a + block))
        parts.append(tw(h, X0[:, b], wps, tracker, active=None if active is None else active[:, b], **kw))
    if stop < P:                             # the rest: not tracked (the core returns them as given)
        parts.append(tw(h, X0[:, stop:], wps, tracker, active=np.zeros((N, P - stop), dtype=bool), **kw))
    done = np.zeros((N, P), dtype=bool)
    done[:, :stop] = True
    return _joined(parts), done


def _joined(states):
    """TrackStates of consecutive blocks of paths as one (``clean`` False: coincidences across the
    blocks are not judged)."""
    fields = {}
    for k in ("x", "code", "segment", "tau", "t", "accepted", "rejected", "step", "x_waypoints",
              "residual", "condition", "newton_step", "good", "stage"):
        v = [getattr(q, k) for q in states]
        fields[k] = None if v[0] is None else np.concatenate(v, axis=1)
    return TrackState(clean=np.zeros(len(states[0].x), dtype=bool), **fields)


def _checkpoint_pass(tw, h, X0, wps, tracker, active, deadline, opts, endgame, infinity, quality, verdict,
                     image):
    """:func:`_checkpoint_block` on all paths at once, or, under a time limit, on blocks of
    ``time_block`` paths, each taken to ``t = 0`` before the next starts (one pass to ``t_K`` over
    every path first would leave no time for the rest: a limit that the whole solve exceeds
    would then end every path unfinished); a block is started only before the deadline."""
    N, P, n = X0.shape
    B = opts.time_block
    if deadline is None or P <= B:
        return _checkpoint_block(tw, h, X0, wps, tracker, active, deadline, opts, endgame, infinity, quality,
                                 verdict, image)
    parts, stop = [], P
    for a in range(0, P, B):
        if _past(deadline):
            stop = a
            break
        b = slice(a, min(P, a + B))
        parts.append(_checkpoint_block(tw, h, X0[:, b], wps, tracker, None if active is None else active[:, b],
                                       deadline, opts, endgame, infinity, quality, verdict, image))
    if stop < P:                             # the rest: not tracked (the core returns them as given)
        st = tw(h, X0[:, stop:], wps, tracker, active=np.zeros((N, P - stop), dtype=bool), keep_waypoints=True,
                refine_iterations=opts.refine_iterations, verdict=verdict, image=image, threads=opts.threads)
        parts.append((st, np.zeros((N, P - stop), dtype=bool), infinity(st.x_waypoints), None))
    st = _joined([q[0] for q in parts])
    tracked = np.concatenate([q[1] for q in parts], axis=1)
    m_wp = np.concatenate([q[2] for q in parts], axis=1)
    val = [q[3] for q in parts]
    valuation = None if any(v is None for v in val) else tuple(np.concatenate(c, axis=1) for c in zip(*val))
    return st, tracked, m_wp, valuation


def _checkpoint_block(tw, h, X0, wps, tracker, active, deadline, opts, endgame, infinity, quality, verdict,
                      image):
    """The first pass with the valuation waypoints: every path to the last geometric waypoint
    ``t_K`` (the point kept at each), then to ``t = 0`` with refinement and the compiled verdict
    only the paths whose valuation does not already show them diverging: a path to infinity
    would spend its step budget on the last segment.  The paths that the measure shows clearly
    finite at ``t_K`` (:func:`~homotopy.endgame.clearly_finite`, path by path) go on in the same
    compiled call (``track_waypoints``' checkpoint) when ``infinity`` is a working system's
    :meth:`~homotopy.homotopy.WorkingSystem.infinity_measure`; the others wait at ``t_K`` for the
    valuation.  Returns one TrackState as if from a single call along ``wps`` (a diverging path
    left at ``t_K`` stopped in the last segment), the mask of paths tracked before the
    deadline, and ``infinity`` at the points of its ``x_waypoints`` (the last column: at ``x``),
    so that nothing measures them again, with the valuation verdict ``(diverging, last)`` of
    :func:`~homotopy.endgame.infinity_valuation` on the returned state (for the paths tracked: an
    inactive one gets ``(False, K)``), or None where a path stopped below ``t_K`` (its last point
    gives the verdict a further estimate: the caller judges again).  Every other path has the
    same inputs to the verdict here as on the returned state, or (one that reached ``t = 0``)
    inputs that can only drop the stalled-path rules, which did not find it diverging here."""
    N, P, _ = X0.shape
    th = opts.threads
    kmax = len(wps) - 2                              # index of t_K
    cp = _checkpoint_of(infinity, kmax, endgame)
    refined = dict(refine_iterations=opts.refine_iterations, quality=quality, verdict=verdict, image=image)
    if cp is not None:                               # to t = 0 where clearly finite, else to t_K
        st, tracked = _first_pass(tw, h, X0, wps, tracker, active, deadline, opts.time_block,
                                  keep_waypoints=True, threads=th, checkpoint=cp, **refined)
        mw = infinity(st.x_waypoints)                # (the last column: at x)
        stage = st.stage
    else:                                            # to t_K, every path
        st, tracked = _first_pass(tw, h, X0, wps[:-1], tracker, active, deadline, opts.time_block,
                                  keep_waypoints=True, threads=th)
        mw = np.concatenate([infinity(st.x_waypoints), infinity(st.x)[..., None]], axis=-1)
        stage = np.where(st.code == _REACHED, _AT_CHECKPOINT, _BEFORE_CHECKPOINT).astype(np.uint8)
    act = tracked if active is None else tracked & active
    went_on = stage == _WENT_ON
    zero = np.zeros((N, P), dtype=bool)
    if (went_on | ~act).all():                       # (the common case: nothing waits at t_K)
        last = np.full((N, P), kmax, dtype=st.segment.dtype)
        valuation = None if (st.code[went_on] != _REACHED).any() else (zero, last)
        return replace(st, stage=None), tracked, mw, valuation
    at_k = stage >= _AT_CHECKPOINT                   # reached t_K (and went on, or waits there)
    seg = np.where(at_k, kmax, st.segment)           # the state at the end of the first part
    if cp is None and (at_k | ~act).all() and clearly_finite(mw[act], endgame):
        div, last = zero, np.full((N, P), kmax, dtype=st.segment.dtype)
    else:
        m_end = np.where(went_on, mw[..., kmax], mw[..., -1])
        t_end = np.where(at_k, wps[kmax], st.t)
        m = np.concatenate([mw[..., :kmax + 1], mw[..., kmax:kmax + 1]], axis=-1)  # (the last not read)
        div, _, last = infinity_valuation(m, seg, zero, endgame, m_end, t_end)
    waits = stage == _AT_CHECKPOINT
    go = waits & ~div & act
    st2, _ = _first_pass(tw, h, st.x, wps[-2:], tracker, go, deadline, opts.time_block, threads=th, **refined)
    on = st2.code != _TRACKING                       # continued (and started before the deadline)
    stopped = waits & ~on                            # left at t_K: stopped in the last segment
    done = went_on | on
    x = np.where(on[..., None], st2.x, st.x)
    code = np.where(on, st2.code, np.where(stopped, TrackCode.MIN_STEP_SIZE, st.code))
    segment = np.where(on, kmax + st2.segment, np.where(went_on, st.segment, seg))
    tau = np.where(on, st2.tau, np.where(stopped, 0.0, st.tau))
    t, step = np.where(on, st2.t, st.t), np.where(on, st2.step, st.step)

    def after(a, b):                                 # a field of a finished path (second part if any)
        return b if a is None else np.where(on, b, a)
    xw = np.array(st.x_waypoints[..., :kmax + 1, :] if cp is None else st.x_waypoints, copy=True)
    if cp is None:
        xw = np.concatenate([xw, x[:, :, None, :]], axis=2)
    else:
        xw[:, :, -1] = x
    good = np.where(on, st2.good, False if st.good is None else st.good & went_on)
    stn = TrackState(x=x, code=code, segment=segment, tau=tau, t=t, accepted=st.accepted + st2.accepted,
                     rejected=st.rejected + st2.rejected, step=step, x_waypoints=xw,
                     residual=after(st.residual, st2.residual), condition=after(st.condition, st2.condition),
                     newton_step=after(st.newton_step, st2.newton_step), good=good,
                     clean=(st2.clean if cp is None else zero[:, 0])
                     & (done | ~(tracked if active is None else active)).all(axis=1))
    stalled = done & (code != _REACHED)              # stopped below t_K: a further estimate
    valuation = None if stalled.any() else (div, last)
    mw = np.concatenate([mw[..., :kmax + 1], infinity(x)[..., None]], axis=-1)
    return stn, tracked & (done | ~at_k | div), mw, valuation


def _checkpoint_of(infinity, kmax, endgame):
    """``track_waypoints``' checkpoint for ``infinity``, when it is a working system's
    :meth:`~homotopy.homotopy.WorkingSystem.infinity_measure` (its affine groups are known to the
    compiled tracker), else None."""
    ws = getattr(infinity, "__self__", None)
    if not isinstance(ws, WorkingSystem) or getattr(infinity, "__func__", None) is not \
            WorkingSystem.infinity_measure or not ws._affine_groups:
        return None
    return kmax, ws._affine_spec, clearly_finite_thresholds(endgame)


#: :attr:`~homotopy.tracker.TrackState.stage` of a checkpoint (the compiled tracker's codes)
_BEFORE_CHECKPOINT, _AT_CHECKPOINT, _WENT_ON = 1, 2, 3


def _nonsingular(res, cond, step, opts):
    """Small residual, moderate condition, and Newton converged to the attainable accuracy.

    A multiple root can have a small residual and a moderate condition number
    at a nearby point, but Newton converges only linearly there: its last
    step stays far above ``eps * cond``.  Accepted: a last step within
    ``64 eps cond`` (the attainable accuracy of a double-precision Newton
    fixed point, with room for the 8-term sums of the correction), or 1e-11.
    """
    return ((res <= opts.residual_tol) & (cond <= opts.singular_condition)
            & (step <= np.maximum(1e-11, 64 * _EPS * cond)))


def _chart_nonsingular(chart, x, step, cond, opts, cap=None):
    """:func:`_nonsingular` with the residual and condition free of the variables' scale (an end
    that only the unit-norm homogeneous representative makes look ill-conditioned, like the roots
    of a Wilkinson polynomial): :func:`~homotopy.simple_roots.chart_simple` (after Newton in the
    chart, where Newton has settled) and the first pass's Newton step within ``64 eps cond`` or
    1e-11: (ok, refined points, relative residual, relative condition) for points (k, n).
    ``cap``: the largest scale-free condition accepted (default ``opts.singular_condition``: for
    an endgame's winding-1 limit, and for an end at ``t = 0`` that no other path shares, see
    :func:`_in_a_cluster`); :data:`~homotopy.simple_roots.SIMPLE_CONDITION` for an end that
    neither vouches for (:func:`_finite_root`)."""
    ok, xr, rr, rc = chart_simple(chart, x, opts.residual_tol, opts.singular_condition if cap is None else cap)
    ok &= step <= np.maximum(1e-11, 64 * _EPS * np.fmin(cond, rc))
    return ok, xr, rr, rc


#: Newton iterations at ``t = 0`` from a diverging path's last waypoint (see _finite_beyond_waypoints)
_BEYOND_ITERATIONS = 24


def _finite_root(chart, infinity, x, res, cond, step, opts):
    """Which points (k, n) at ``t = 0`` are finite non-singular roots, whatever their scale.

    In the chart: :func:`_chart_nonsingular` with a condition of at most
    :data:`~homotopy.simple_roots.SIMPLE_CONDITION`,
    on the points that are roots to half the digits at
    their own scale with a scale-free condition within ``singular_condition`` before Newton in
    the chart (Newton there runs a point near infinity off towards overflow, slowly), and whose
    residual depends on their homogenising coordinates (:func:`_not_at_infinity`: the ends of
    paths to infinity of heart's total-degree homotopy, at ``|h| / ||x||`` of 1e-16 to 1e-23,
    pass the rest), all with ``|h| / ||x||`` above ``eps**2`` (roots beyond ``1 / eps**2`` are
    out of the reach of :func:`_finite_beyond_waypoints`, and their monomials fall out of the
    range of doubles).  Or, for the roots whose relative residual tells nothing (every term of an
    equation vanishing, as at ``(s, 0, ..., 0)`` of katsura-n in ``x = y / s``), the verdict of
    the first pass on an end at ``t = 0``: :func:`_nonsingular` at the unit-norm point (``res``,
    ``cond``, ``step`` of its refinement) and ``|h| / ||x||`` at least ``at_infinity_tol``.
    Returns (ok, points, residual, condition): chart-refined with the scale-free residual and
    condition where the chart accepts, as given elsewhere."""
    xr = np.array(x, dtype=np.complex128, copy=True)
    ok, m, rr, rc = _chart_root(chart, infinity, x, opts.singular_condition)
    i = np.nonzero(ok)[0]
    if len(i):
        ok[i], xi, rr_i, rc_i = _chart_nonsingular(chart, x[i], step[i], cond[i], opts, SIMPLE_CONDITION)
        j = i[ok[i]]
        xr[j], rr[j], rc[j] = xi[ok[i]], rr_i[ok[i]], rc_i[ok[i]]
    with np.errstate(invalid="ignore"):
        alt = ~ok & _nonsingular(res, cond, step, opts) & (m >= opts.at_infinity_tol)
    rr[alt], rc[alt] = res[alt], cond[alt]
    return ok | alt, xr, rr, rc


def _chart_root(chart, infinity, x, cap=np.inf, residual=_PRINCIPAL_TOL):
    """Which points (k, n) are finite roots at their own scale, simple or not: ``|h| / ||x||``
    at least ``eps**2``, a relative residual (:meth:`~homotopy.homotopy.WorkingSystem.scaled_quality`)
    within ``residual`` (default ``sqrt(eps)``) and a scale-free condition within ``cap``, and a
    residual that depends on the homogenising coordinates (:func:`_not_at_infinity`; see
    :func:`_finite_root`).
    Returns (ok, measure, relative residual, relative condition), the last two inf where the
    measure rules a point out."""
    k = len(x)
    m = infinity(x)
    rr, rc = np.full(k, np.inf), np.full(k, np.inf)
    ok = m >= _EPS ** 2
    i = np.nonzero(ok)[0]
    if len(i):
        rr[i], rc[i] = chart.scaled_quality(x[i])
        ok[i] = (rr[i] <= residual) & (rc[i] <= cap)
        i = i[ok[i]]
        ok[i] = _not_at_infinity(chart, x[i])              # (one evaluation, before Newton's four)
    return ok, m, rr, rc


def _not_at_infinity(chart, x):
    """Whether roots (k, n) (unit norm per group) are roots of the system, not of its parts of
    top degree only: their relative residual at their own scale
    (:meth:`~homotopy.homotopy.WorkingSystem.scaled_quality`) rises above ``sqrt(eps)`` when a
    homogenising coordinate below ``sqrt(eps)`` (relative to its group) is multiplied by
    ``sqrt(eps)``, each such coordinate on its own.  At a root of modulus ``R`` the terms below
    the top degree balance the top ones, and that move takes them ``1 / sqrt(eps)`` times
    further below: the residual becomes the top part's relative size there, of order 1 (1 for
    ``x**d - c``, at every ``R``); at a point of a path to infinity whose lower terms are
    already lost in rounding against the top ones (``|h| / ||x||`` of 1e-20 on a degree-4
    system), the top part alone vanishes and the residual stays at rounding level."""
    out = np.ones(len(x), dtype=bool)
    s = float(np.sqrt(_EPS))
    for idx, hc in zip(chart.groups, chart.homogenizer):
        if hc < 0:
            continue
        m = np.abs(x[:, hc]) / np.linalg.norm(x[:, list(idx)], axis=-1)
        far = np.nonzero(out & (m < s))[0]
        if len(far):
            y = x[far].copy()
            y[:, hc] *= s
            out[far] = chart.scaled_quality(y)[0] > s
    return out


def _finite_beyond_waypoints(tw, h, st, inf, last, wps, tracker, opts, quality, chart, infinity, deadline):
    """The paths called at infinity that end at a finite non-singular root of large modulus.

    The target equations have unit coefficient norm, so a path to a root of modulus ``R`` of an
    equation of degree ``d`` turns towards it only at about ``t ~ R**-d``; before that its
    homogenising coordinate decays like a power of ``t``, as on a path to infinity, and
    neither the valuation on the waypoints (down to ``1e-11``) nor ``at_infinity_tol`` at
    ``t = 0`` tells them apart.  The affine chart does (:func:`_finite_root`): a simple finite
    root has the residual and condition free of the variables' scale
    (:meth:`~homotopy.homotopy.WorkingSystem.scaled_quality`) of a root, and its residual
    depends on the terms below the top degree, while a point near infinity is no root at its
    own scale (relative residual of order 1: the ends of eco-5's paths to infinity from its
    linear-product start, whose chart condition is moderate), is ill-conditioned there, or is a
    root of the top-degree parts alone (:func:`_not_at_infinity`); its unit-norm representative
    solves the homogenised equations, so the first pass's own verdict (:func:`_nonsingular`)
    is taken only with ``|h| / ||x||`` at least ``at_infinity_tol``.  Judged so:

    * a path that reached ``t = 0`` (its end refined there);
    * a path stopped at a waypoint (the last geometric one, where the first pass leaves the
      paths it finds diverging), if Newton's method at ``t = 0`` from there converges, in at
      most :data:`_BEYOND_ITERATIONS` steps, to rounding level (a correction below ``1e-11``)
      at a point that :func:`_finite_root` accepts: then the path itself is tracked on from that
      waypoint to ``t = 0``, and its end is judged.  Seen from a point far out on the path, the
      roots near infinity look like one multiple root there: Newton approaches them linearly,
      by ``(k - 1) / k`` per step for ``k`` of them (each step about ``1 / ln 10`` of a decade
      of ``t`` for roots like those of ``x**k = R**k``, so 24 steps reach about 10 decades
      beyond the waypoint), until it is among them, then quadratically; on a path to infinity
      it goes on linearly, or is thrown off.  Newton only selects the paths to track (none
      stops on a growing correction: ``contraction=inf``, since it can overshoot as it
      enters the cluster): a Newton limit that is some other path's root costs a tracking,
      not a false verdict.

    An accepted end must lie where the path can end: within ``64 t cond(z)`` of the path's point
    at its last waypoint ``t`` (``cond`` at the unit-norm point), since a path ending at a
    simple root ``z`` is within about ``t ||H_x(z)^-1|| ||H_t(z)|| <= t cond(z)`` of it at ``t``
    (to first order; target and start of unit coefficient norm).  Newton in the chart can carry
    a point near infinity off to a finite root of another path (two paths of geneig's
    total-degree homotopy to infinity, to its root (0.36, 0.086, ...): 6e9 times that bound
    away; the large roots above are within 0.9 times it).

    A path whose Newton limit (or end at ``t = 0``) is a finite root at its own scale that is not
    taken for a simple one here (:func:`_chart_root`: a root to half the digits, not at
    infinity, of any condition) may be on its way to a multiple root of large modulus: the
    paths to the double root of ``(x - 1e6)**2 (x + 1)`` have ``|h| / ||x||`` decaying like
    ``t**(1/2)`` down to ``t ~ 1e-12``, a steady valuation 1/2 on every waypoint, and then end at
    ``|h| / ||x|| = 1e-6``.  Their Puiseux series in ``s = t**(1/2)`` converges on those
    waypoints as well, so the Cauchy endgame (Morgan, Sommese and Wampler) from there gives the
    limit and the winding number; such paths are returned for it, to be judged by their limits
    (at infinity where the limit is).

    Returns ``(hit, x, residual, condition, steps, endgame)``, all (N, P): the successes, their
    ends (chart-refined, unit norm), their relative residuals and scale-free condition numbers
    (where the chart could not judge an end, those of the unit-norm point), the tracker steps
    spent, and the paths for the endgame.
    """
    N, P = inf.shape
    th = opts.threads
    reached = st.code == _REACHED
    hit = np.zeros((N, P), dtype=bool)
    x, res, cond = st.x.copy(), st.residual.copy(), st.condition.copy()
    step = np.where(reached, st.newton_step, np.inf)
    steps = np.zeros((N, P), dtype=np.int64)
    deep = inf & ~reached & (last >= 1)
    near = np.zeros((N, P), dtype=bool)
    x_last = np.take_along_axis(st.x_waypoints, last[..., None, None], axis=2)[:, :, 0]
    newton = np.where(reached[..., None], x, 0.0)      # where Newton at t = 0 ends (reached: the end)
    converged = inf & reached & np.isfinite(res)        # (the ones that Newton took somewhere finite)
    if deep.any():
        xn, resn, condn, stpn = refine(h, x_last, 0.0, iterations=_BEYOND_ITERATIONS, mask=deep,
                                       contraction=np.inf, threads=th)
        with np.errstate(invalid="ignore"):
            near = deep & (stpn <= 1e-11)
        # (towards a root of multiplicity k Newton moves linearly, by (k - 1) / k a step: 24 steps
        # take the triple root of (x - 1e6)**3 (x + 1) only to a correction of 6e-9)
        converged |= deep & np.isfinite(stpn)
        newton[converged & deep] = xn[converged & deep]
        near[near] = _where_it_can_end(h, x_last[near], xn[near], condn[near], np.abs(wps[last[near]]))
        if near.any():
            near[near] = _finite_root(chart, infinity, xn[near], resn[near], condn[near], stpn[near], opts)[0]
        if near.any() and not _past(deadline):
            w = np.zeros((N, P, 2), dtype=np.complex128)       # from each path's last waypoint to 0
            w[..., 0] = wps[last]
            s = tw(h, x_last, w, tracker, active=near, refine_iterations=opts.refine_iterations, quality=quality,
                   threads=th)
            steps += np.where(near, s.accepted + s.rejected, 0)
            near &= s.code == _REACHED
            x[near], res[near], cond[near], step[near] = (s.x[near], s.residual[near], s.condition[near],
                                                          s.newton_step[near])
        else:
            near[:] = False
    cand = ((inf & reached) | near) & np.isfinite(res)
    if cand.any():
        ok, xr, rr, rc = _finite_root(chart, infinity, x[cand], res[cand], cond[cand], step[cand], opts)
        hit[cand] = ok
        x[hit], res[hit], cond[hit] = xr[ok], rr[ok], rc[ok]
        # (Newton in the chart can carry a point near infinity off to another path's root)
        _, _, cz, _ = refine(h, x, 0.0, iterations=0, mask=hit, threads=th)
        hit[hit] = _where_it_can_end(h, x_last[hit], x[hit], cz[hit], np.abs(wps[last[hit]]))
    # a finite root that is not simple (or not resolved by double Newton): the endgame decides.
    # Newton's linear approach leaves a point d from a k-fold root with a residual of about d**k:
    # after 24 steps towards the triple root of (x - 1e6)**3 (x + 1), 2.6e-7; only points that are
    # no roots at all (residual of order 1, eco-5's ends near infinity) are ruled out here
    singular = converged & ~hit
    simple = np.zeros((N, P), dtype=bool)
    if singular.any():
        ok, _, _, rc = _chart_root(chart, infinity, newton[singular], residual=_EPS ** 0.25)
        simple[singular] = ok & (rc <= SIMPLE_CONDITION)
        singular[singular] = ok
    if singular.any():   # (a simple root the tests above did not take: the endgame may)
        singular &= simple | _shared_limits(chart, newton, singular & ~simple, converged, x, ~inf & np.isfinite(res))
    return hit, x, res, cond, steps, singular


#: Relative distance (in the chart) within which the Newton limit of a path at infinity must have
#: another path's Newton limit or end for the endgame to look for a multiple root there: towards
#: a root of multiplicity k Newton moves by (k - 1) / k of the distance a step, so after
#: _BEYOND_ITERATIONS = 24 steps from a point at most the root's own distance from it, the k paths'
#: limits are within ((k - 1) / k)**24 of it: 6e-8, 6e-5, 1e-3 and 0.04 for k = 2, 3, 4, 8
#: (measured on the far multiple roots of tests/homotopy/test_far_multiple_roots.py: at most
#: 0.022, for the triple root).
_SHARED_LIMIT = 0.1


def _shared_limits(chart, newton, cand, converged, ends, finished):
    """Of the candidate paths ``cand`` (N, P) for a multiple root beyond the waypoints (their Newton
    limits finite roots, not simple ones), those whose
    Newton limit (``newton``, (N, P, n)) another path of the instance shares: the Newton limit
    of another ``converged`` path, or the end (``ends``) of a ``finished`` one, within
    :data:`_SHARED_LIMIT` (:func:`~homotopy.jumps.relative_distance` in the original coordinates).

    A root of multiplicity k >= 2 is the limit of k paths of a generic start system (Morgan,
    Sommese and Wampler), so a Newton limit that no other path comes near is no multiple root
    that paths are on their way to: 133 of the 240 paths at infinity of the (b, q) five-point
    form (``relori.fivepoint.bq_system``) had Newton limits with small residuals and huge
    conditions on the near-solutions that go off to infinity, none of them within 0.44 of
    another, and the endgame that found no limit for each of them tripled the solve time."""
    keep = np.zeros_like(cand)
    for i in np.nonzero(cand.any(axis=1))[0]:
        c, pool = np.nonzero(cand[i])[0], np.nonzero(converged[i] | finished[i])[0]
        with np.errstate(all="ignore"):
            Z = chart.to_original(np.where(converged[i][:, None], newton[i], ends[i]))
        d = relative_distance(Z[c][:, None], Z[pool][None])        # (candidates, pool)
        d[c[:, None] == pool[None]] = np.inf                       # (not itself)
        keep[i, c] = (d <= _SHARED_LIMIT).any(axis=1)
    return keep


def _where_it_can_end(h, x, z, cond, t):
    """Whether a path at ``x`` at ``t`` can end at the simple root ``z`` (condition ``cond`` at the
    unit-norm point) at ``t = 0``: such a path is within about ``t ||H_x(z)^-1|| ||H_t(z)|| <= t
    cond`` of it (to first order; target and start of unit coefficient norm), so not where their
    projective distance exceeds 64 times that.  Arrays (..., n) and (...), for the paths judged
    only (the points of the others may be zero)."""
    with np.errstate(invalid="ignore"):
        return projective_distance(x, z, h.groups) <= 64 * cond * t


def _classify_limits(h, E, eg, ends, opts, infinity, quality, chart, principal_tol=_PRINCIPAL_TOL):
    """Judge the endgame limits of the paths ``eg`` (an :class:`EndgameResult`), updating the
    arrays of ``ends`` (x, status, res, cond, winding) where there is a verdict; returns its mask.

    A converged winding-1 limit that is non-singular after Newton is a success; a limit with
    ``|h| / |x|`` below ``at_infinity_tol`` is at infinity, unless (with ``chart``) it is a root at
    its own scale (:func:`_chart_root`, and within its accuracy as below: the double root of
    ``(x - 1e7)**2 (x + 1)`` has ``|h| / |x|`` just below 1e-7), and so is every limit whose
    ``|h| / |x|`` is within 4 times its accuracy of 0 (at infinity to what the endgame resolves,
    however good a root it looks in the chart: the endgame of lumped's paths to infinity,
    called so by their valuations and taken there by their Newton limits, converged at
    ``|h| / |x|`` of 3e-17 and 1.5e-16, accuracy 1e-16 and 4.9e-16, to points with a chart
    condition of 20 to 170); another converged limit is a singular
    root only if it solves the system to the accuracy of the limit: with ``chart``, its residual
    is within what a point that close to a root can have
    (:meth:`~homotopy.homotopy.WorkingSystem.root_excess`, with the agreement of the endgame's
    last two estimates, at least 64 eps, as the accuracy), and, for winding number 1, to the
    rounding level (:func:`_winding_one_roots`: a near-solution is a root to the estimates'
    accuracy), else below ``singular_residual_tol``; and, for a winding number ``c >= 2``,
    only if the principal part of its loops' samples as a Laurent series in ``s = t**(1/c)``
    (``EndgameResult.principal``) is at most ``sqrt(eps)`` (:data:`_PRINCIPAL_TOL`).  The limit
    of a cycle is analytic in ``s``, so its samples have a principal part only from their errors
    (the corrector leaves ``newton_tol = 1e-11``; the singular limits of the benchmark systems of
    :mod:`homotopy.benchmarks` show at most 3e-12); loops that enclose other branch points, as
    around a double root 1e-3 from a simple one, agree on the mean of the cluster, whose residual
    is tiny, and show a principal part of about the cluster's size times ``(t_b / r)**(1/c)``
    (2e-7 to 6e-5 there, growing as the circle shrinks towards the branch point ``t_b``).  A
    winding-1 limit is not tested so (with ``chart`` it must be a root to the rounding level
    instead): the singular ends of degenerate five-point instances (five equal rays, on a
    solution curve; no chart) show principal parts above ``sqrt(eps)`` in loops that close at
    once, and their verdicts, confirmed by the re-tracking, stay as before.
    """
    N, P, n = E.x.shape
    th = opts.threads
    ok_e = eg & E.converged
    xe, rese, conde, _ = refine(h, E.x, 0.0, iterations=0, mask=ok_e, quality=quality, threads=th)
    xr, resr, condr, stpr = refine(h, E.x, 0.0, iterations=opts.refine_iterations, mask=ok_e,
                                   quality=quality, threads=th)
    nons = ok_e & (E.winding == 1) & _nonsingular(resr, condr, stpr, opts)
    excess = np.full((N, P), np.inf)
    if chart is not None and ok_e.any():
        cn, xc, rr, rc = _chart_nonsingular(chart, xr[ok_e], stpr[ok_e], condr[ok_e], opts)
        sn = np.zeros((N, P), dtype=bool)
        sn[ok_e] = cn & ~nons[ok_e]
        sn &= E.winding == 1
        xr[sn], resr[sn], condr[sn] = xc[sn[ok_e]], rr[sn[ok_e]], rc[sn[ok_e]]
        nons |= sn
        excess[ok_e] = chart.root_excess(xe[ok_e], np.maximum(E.accuracy[ok_e], 64 * _EPS))
    lim_inf = np.zeros((N, P), dtype=bool)
    if infinity is not None:
        with np.errstate(invalid="ignore"):
            m_e = infinity(xe)
            unresolved = ok_e & (m_e <= 4 * np.maximum(E.accuracy, _EPS))   # h is 0 to the limit's accuracy
        nons &= ~unresolved
        lim_inf = ok_e & ~nons & (m_e < opts.at_infinity_tol)
        if chart is not None and lim_inf.any():   # a root at its own scale is finite, however large
            lim_inf[lim_inf] = ~(_chart_root(chart, infinity, xe[lim_inf])[0] & (excess[lim_inf] <= 1.0))
        lim_inf |= unresolved
    if chart is not None:
        sol = excess <= 1.0
        one = ok_e & ~nons & (E.winding == 1)          # (see _winding_one_roots)
        if one.any():
            sol[one] &= _winding_one_roots(chart, xe[one])
    else:
        sol = rese <= opts.singular_residual_tol
    if E.principal is not None:        # loops around a cluster of branch points: its mean, no limit
        sol &= (E.principal <= principal_tol) | (E.winding < 2)
    sing = ok_e & ~nons & ~lim_inf & sol
    done = nons | sing | lim_inf
    ends["x"] = np.where(nons[..., None], xr, np.where(done[..., None], xe, ends["x"]))
    ends["res"] = np.where(nons, resr, np.where(done, rese, ends["res"]))
    ends["cond"] = np.where(nons, condr, np.where(done, conde, ends["cond"]))
    ends["status"][nons] = _SUCCESS
    ends["status"][lim_inf] = _AT_INFINITY
    ends["status"][sing] = _SINGULAR
    ends["winding"] = np.where(done, E.winding, ends["winding"])
    return done


def _winding_one_roots(chart, x):
    """Which singular endgame limits of winding number 1 (points (k, n)) are roots to the rounding
    level: :meth:`~homotopy.homotopy.WorkingSystem.root_excess` at most 1 with the accuracy
    ``64 eps``, the allowance for the rounding of the evaluation, not the agreement of the
    endgame's estimates.

    A path whose loops close after one turn is single-valued, and in the generic chart of the
    homotopy's patches bounded (its projective limit misses a generic hyperplane), so analytic
    at ``t = 0``: the mean of its samples is its limit up to their errors, which the corrector
    leaves at its tolerance (1e-11).  Where such a limit is singular it is, on the systems here,
    a point of a positive-dimensional component, and there the samples' errors lie along the
    component: the limits of cyclic-4, ``x y = 0`` twice and ``x (x - 1), x (y - 1)`` have a
    ``root_excess`` at ``64 eps`` of at most 0.01.  A point of a curve of near-solutions is no
    root at that level, however well the estimates agree: on ``x y = 1`` the system
    ``x^2 y^2 - 1e-10 x - 1, x y - 1`` (no solution at all) has the relative residual
    ``1e-10 |x| / 2``, within what the estimates' agreement (1e-11) allows, and 73 times the
    rounding allowance (seed 5), while its paths go off to infinity below ``t ~ 1e-10`` (the loops'
    principal part, ``1.2e-11 / r`` relative, grows as the circle shrinks).  An isolated
    singular root reached by cycles of winding number 1 and known only to the corrector's
    tolerance would be refused as well (no verdict: the path is re-tracked and may end failed);
    none of the benchmark systems with singular roots that were measured (decker2,
    griewank_osborne, ojika2, ojika3, cbms1, kss5, mth191, dz2, x_minus_10_pow8) ends a path so."""
    return chart.root_excess(x, 64 * _EPS) <= 1.0


def _pipeline(h, X0, active, tracker, endgame, opts, infinity, quality=None, image=None, spread=None,
              chart=None, deadline=None, cycles=None):
    """Track, end and classify; returns a dict of (N, P) arrays (and ``clean``: every instance
    ended at distinct non-singular roots, images under ``image`` included).  ``spread``: a
    :class:`~homotopy.distributed.PathBlocks` that does the tracking and endgames instead.
    ``chart``: the :class:`~homotopy.homotopy.WorkingSystem`, whose affine chart gives residuals
    and condition numbers free of the scale of the variables.  ``deadline``: a
    ``time.perf_counter()`` value after which no more work starts (paths left get TIME_LIMIT).
    ``cycles``: ``(symmetry, others)``, the callable symmetry (or None) and the ends (x, status,
    winding, (N, P) arrays) of the paths outside ``active`` (or None): a singular end of winding
    number ``c`` that fewer than ``c`` ends of its instance share is judged again from deeper
    inside (:func:`_verify_cycles`)."""
    tw = track_waypoints if spread is None else spread.track_waypoints
    ew = _endgame_where_needed if spread is None else spread.endgame
    N, P, n = X0.shape
    te = endgame.start_radius
    th = opts.threads
    # Without affine groups nothing goes to infinity, and the endgame (from t_e) is for the
    # rare singular endpoints: track straight to 0 and re-track those paths to t_e.  With
    # affine groups keep the point at t_e and on geometric waypoints below it of every path
    # (the valuation that decides "at infinity" is read from them).
    checkpoint = infinity is not None
    wps = valuation_waypoints(endgame) if checkpoint else _STRAIGHT
    verdict = (opts.residual_tol, opts.singular_condition, opts.duplicate_tol)
    if checkpoint:
        st, tracked, m_wp, valuation = _checkpoint_pass(tw, h, X0, wps, tracker, active, deadline, opts,
                                                        endgame, infinity, quality, verdict, image)
    else:
        st, tracked = _first_pass(tw, h, X0, wps, tracker, active, deadline, opts.time_block,
                                  refine_iterations=opts.refine_iterations, quality=quality, threads=th,
                                  verdict=verdict, image=image)
    x, res, cond, good = st.x, st.residual, st.condition, st.good      # good: see _nonsingular
    accepted, rejected = st.accepted.astype(np.int64), st.rejected.astype(np.int64)
    steps = accepted + rejected
    if active is None:
        active = np.ones((N, P), dtype=bool)
    if checkpoint:
        # 1. at infinity: the homogenising coordinate decays like a positive power of t (also for
        #    paths that reached a non-singular point of the homogenised system: at infinity when h = 0)
        m_x = m_wp[..., -1]                         # infinity(x), x = st.x
        if valuation is None:
            div, _, last = infinity_valuation(m_wp, st.segment, st.code == _REACHED, endgame, m_x, st.t)
        else:                                       # the first pass's verdict holds (see _checkpoint_pass)
            div, last = valuation
        inf = active & tracked & (div | ((st.code == _REACHED) & (m_x < opts.at_infinity_tol)))
        good = good & ~inf
    if good.all():      # every path ended at a non-singular finite root: nothing more to decide
        return dict(x=x, status=np.full((N, P), _SUCCESS, dtype=np.int64), residual=res, condition=cond,
                    winding=np.ones((N, P), dtype=np.int64), accepted=accepted, rejected=rejected,
                    steps=steps, clean=st.clean)
    timed_out = active & ~tracked
    active = active & tracked
    reached = st.code == _REACHED
    status = np.full((N, P), _FAILED, dtype=np.int64)
    status[good] = _SUCCESS
    winding = good.astype(np.int64)
    open_ = active & ~good                      # paths without a verdict yet
    maybe = np.zeros((N, P), dtype=bool)        # at infinity by the valuation, a finite root by Newton
    if checkpoint:
        reached1 = active & (reached | (st.segment >= 1))    # made it to t_e
        x_last = np.take_along_axis(st.x_waypoints, last[..., None, None], axis=2)[:, :, 0]
        x = np.where((inf & ~reached)[..., None], x_last, x)
        status[inf] = _AT_INFINITY
        open_ &= ~inf
        if chart is not None and inf.any():     # roots of large modulus, beyond the waypoints
            big, xb, rb, cb, sb, maybe = _finite_beyond_waypoints(tw, h, st, inf, last, wps, tracker, opts, quality,
                                                                  chart, infinity, deadline)
            x[big], res[big], cond[big] = xb[big], rb[big], cb[big]
            status[big], winding[big] = _SUCCESS, 1
            steps = steps + sb
            # at infinity unless the endgame finds a finite limit (a multiple root of large modulus)
            open_ |= maybe
            x_inf = np.array(x, copy=True)
        k0, r0 = endgame_start(last, endgame)
        x_te = np.take_along_axis(st.x_waypoints, k0[..., None, None], axis=2)[:, :, 0]
        x_first = st.x_waypoints[:, :, 1]
    else:
        reached1 = active & (reached | (np.abs(st.t) <= te))
        x_te, r0 = None, np.full((N, P), te)
    # 2. an end that is non-singular in the variables' own scale: a refined one at t = 0, or,
    #    from the last waypoint, one where the tracker stalled close to t = 0 (at the rounding
    #    floor of an ill-conditioned unit-norm representative): Newton at t = 0 from there
    #    (not the paths at infinity whose Newton limit is a root: _finite_beyond_waypoints judged
    #    their ends, and only their endgame limits can make them finite)
    if chart is not None:
        cand = open_ & ~maybe & reached & np.isfinite(res)
        step0 = np.where(reached, st.newton_step, np.inf)
        if checkpoint:
            deep = open_ & ~maybe & ~reached & (last > k0)
            if deep.any():
                xd, resd, condd, stpd = refine(h, x_last, 0.0, iterations=opts.refine_iterations, mask=deep,
                                               quality=quality, threads=th)
                x = np.where(deep[..., None], xd, x)
                res, cond, step0 = np.where(deep, resd, res), np.where(deep, condd, cond), np.where(deep, stpd, step0)
                cand |= deep & np.isfinite(resd)
        if cand.any():
            ok, xr, rr, rc = _chart_nonsingular(chart, x[cand], step0[cand], cond[cand], opts)
            hit = np.zeros((N, P), dtype=bool)
            hit[cand] = ok
            x[hit] = xr[ok]
            res[hit], cond[hit] = rr[ok], rc[ok]
            hit &= ~_in_a_cluster(x, hit & (cond > SIMPLE_CONDITION), reached & active, cond, h.groups, opts)
            status[hit] = _SUCCESS
            winding[hit] = 1
            open_ &= ~hit
    if x_te is None:
        redo = open_
        s1 = tw(h, X0, [1.0, te], tracker, active=redo, threads=th)
        steps = steps + s1.accepted + s1.rejected
        reached1 = redo & (s1.code == TrackCode.REACHED)
        x_te = s1.x
    # 3. the Cauchy endgame for the rest that made it to t_e: from the deepest waypoint before
    #    the tracker stopped (see endgame_start) and, where that does not converge, from t_e
    ends = dict(x=x, status=status, res=res, cond=cond, winding=winding)
    eg = reached1 & open_
    if _past(deadline):                   # no time left for the endgame
        timed_out |= eg
        open_ &= ~eg
        eg = eg & False
    ctx = None
    for xs, rs in ((x_te, r0), (x_first, np.full((N, P), te)) if checkpoint else (None, None)):
        if xs is None or not eg.any():
            break
        E = ew(h, xs, eg, endgame, tracker, th, rs)
        steps = steps + E.steps
        done = _classify_limits(h, E, eg, ends, opts, infinity, quality, chart)
        more, extra, where = _deeper_endgames(tw, ew, h, xs, rs, E, eg & E.converged & ~done, ends, endgame,
                                              tracker, opts, infinity, quality, chart, deadline,
                                              None if cycles is None else cycles[0])
        done |= more
        steps = steps + extra
        if cycles is not None:             # where each singular verdict's endgame started
            upd = done & (ends["status"] == _SINGULAR)
            if ctx is None:
                ctx = dict(x=np.array(xs, copy=True), r=np.full((N, P), te), rad=np.full((N, P), te))
            ctx = {k: np.where(upd[..., None] if k == "x" else upd, where[k], v) for k, v in ctx.items()}
        open_ &= ~done
        eg &= ~done & (rs < te)           # deep starts that did not converge: again from t_e
    if maybe.any():                       # no finite limit: at infinity, as the valuation said
        back = maybe & open_
        ends["x"][back] = x_inf[back]
        open_ &= ~back
    if ctx is not None:
        steps = steps + _verify_cycles(tw, ew, h, ends, ctx, active, cycles, endgame, tracker, opts, infinity,
                                       quality, chart, deadline)
    x, status, res, cond, winding = (ends[k] for k in ("x", "status", "res", "cond", "winding"))
    bad = reached1 & open_
    status[bad & (st.code == TrackCode.MIN_STEP_SIZE)] = _MIN_STEP
    # failures before t_e (or before the endgame could start)
    f1 = active & ~reached1 & open_
    status[f1 & (st.code == TrackCode.MIN_STEP_SIZE)] = _MIN_STEP
    status[f1 & (st.code == TrackCode.MAX_STEPS)] = _MAX_STEPS
    status[timed_out] = _TIME_LIMIT
    return dict(x=x, status=status, residual=res, condition=cond, winding=winding,
                accepted=accepted, rejected=rejected, steps=steps, clean=np.zeros(N, dtype=bool))


def _in_a_cluster(x, doubt, ends, cond, groups, opts):
    """Of the chart-accepted ends ``doubt`` (N, P), whose scale-free condition ``cond`` exceeds
    :data:`~homotopy.simple_roots.SIMPLE_CONDITION`, those that another end of ``ends`` (or of
    ``doubt``) coincides with, within the duplicate tolerance of the doubted end
    (``duplicate_tol`` or ``64 eps cond``).

    Above that condition a point near a multiple root passes every local test in double
    precision (:mod:`homotopy.simple_roots`): what tells a multiple root from a simple one there
    is the number of paths that end at it (Morgan, Sommese and Wampler: a root of multiplicity
    ``k`` takes ``k`` paths, in cycles whose winding numbers sum to ``k``).  A doubted end that
    no other path shares is a simple root; one that another shares goes to the Cauchy endgame,
    whose winding number decides (both paths of the double root of ``(x - 1e5)**2 (x + 1)``
    reached ``t = 0`` within 4e-8 (relative) of each other and of the root, scale-free
    conditions 5e7, and were taken for two simple roots)."""
    if not doubt.any():
        return doubt
    tol = np.where(doubt, duplicate_tolerance(cond, opts.duplicate_tol), 0.0)
    involved, _ = find_jumps(x, doubt | ends, groups, tol)
    return doubt & involved


def _deeper_endgames(tw, ew, h, xs, rs, E, wrong, ends, endgame, tracker, opts, infinity, quality, chart,
                     deadline, symmetry=None):
    """The endgame again, from deeper inside, for the paths ``wrong`` whose estimates converged
    to a point that is not a root (no verdict from :func:`_classify_limits`).

    Cauchy estimates on two circles agree whenever the path is analytic between them, also when
    the smaller circle still encloses a branch point other than ``t = 0`` (then they are the
    mean of the path over the circle, not its limit): near a root of multiplicity ``m`` split
    by rounding, or next to another root, a cycle of a larger winding number closes around both.
    Each retry (:func:`_endgame_deeper`) tracks the path from where its last endgame started
    (``xs`` at ``rs``) to ``ratio**2`` times the radius where its estimates agreed, and runs the
    endgame there, while that is not below ``endgame.deepest_start`` (:func:`_deepest_endgame`:
    lower with adaptive loops); the verdicts go into ``ends``.  With adaptive loops, a path
    whose deepest converged estimates were rejected only as the mean of a cluster (their
    samples' principal part, see :func:`_classify_limits`) is judged on them without that test
    once no deeper circle is left: where double-double loops cannot resolve a cluster, as in
    the jumps between the branches of the 131-fold root of the Dayton-Zeng system dz1 at
    ``t ~ 1e-11`` (a principal part of 6e-6 growing like ``r**(-1/11)``, while the estimates
    stay at the root), its mean is the answer the endgame has.  Returns the paths with a
    verdict, the tracker steps spent and where each path's deciding endgame started: a dict of
    ``x`` (N, P, n) and ``r`` at its start and ``rad`` where its estimates agreed (``xs``,
    ``rs`` and ``E.radius`` for the paths decided before).
    """
    N, P = wrong.shape
    got = np.zeros((N, P), dtype=bool)
    steps = np.zeros((N, P), dtype=np.int64)
    x, r = xs, np.broadcast_to(np.asarray(rs, dtype=float), (N, P))
    where = dict(x=np.array(xs, copy=True), r=np.array(r, copy=True), rad=np.array(E.radius, copy=True))
    rd = E.radius * endgame.ratio ** 2
    floor = _deepest_endgame(endgame)
    # the deepest converged estimates of a cluster's mean, and where their endgame started
    last, pend, last_at = E, wrong & _cluster_mean(E), (x, r)
    # a family whose roots are simple for generic data (and no chart): a cluster of them is
    # resolved by Newton at t = 0 where it can be, before the loops go deeper
    resolve = opts.expect_nonsingular and chart is None
    while not _past(deadline):
        if resolve and wrong.any():
            hit = _resolve_clusters(h, x, E, wrong, ends, opts, quality, symmetry)
            got |= hit
            _at(where, hit, x, r, E.radius)
            wrong &= ~hit
            pend &= ~hit
        go = wrong & (rd >= floor) & (rd < r)
        if not go.any():
            break
        go, xg, E, done, spent = _endgame_deeper(tw, ew, h, x, r, rd, go, ends, endgame, tracker, opts, infinity,
                                                 quality, chart)
        steps = steps + spent
        if E is None:
            break
        got |= done
        x, r = np.where(go[..., None], xg, x), np.where(go, rd, r)
        _at(where, done, x, r, E.radius)
        wrong = go & E.converged & ~done
        pend = (pend & ~(go & (done | E.converged))) | (wrong & _cluster_mean(E))
        last = _take(last, E, wrong)
        last_at = (np.where(wrong[..., None], x, last_at[0]), np.where(wrong, r, last_at[1]))
        rd = E.radius * endgame.ratio ** 2
    if endgame.adaptive_loops and (pend & ~got).any():
        late = _classify_limits(h, last, pend & ~got, ends, opts, infinity, quality, chart, principal_tol=np.inf)
        _at(where, late, *last_at, last.radius)
        got |= late
    return got, steps, where


def _with_images(symmetry, x, *same):
    """The points ``x`` (N, P, n) with their images under ``symmetry`` (N, 2P, n), and each array
    of ``same`` (N, P, ...) twice along the paths' axis, the images' copy second; all as given
    when ``symmetry`` is None."""
    if symmetry is None:
        return (x,) + same
    return (np.concatenate([x, symmetry(x)], axis=1),) + tuple(np.concatenate([a, a], axis=1) for a in same)


def _dd_simple(h, x, mask, threads=None):
    """Newton at ``t = 0`` in double-double from the points ``x`` (N, P, n) where ``mask``
    (:func:`~homotopy.tracker.track_adaptive`, no tracking), and which of them it shows to be
    simple roots: the last correction within ``64 u cond`` (``u = 2**-106``), the attainable
    accuracy of a double-double Newton fixed point (at a multiple root or a cluster's mean
    Newton converges only linearly).  Returns the AdaptiveState and that mask."""
    st = track_adaptive(h, x, (0.0, 0.0), active=mask, start_high=True, track=False, threads=threads)
    return st, mask & (st.code == _REACHED) & (st.newton_step <= 64 * _DD_EPS * st.condition)


def _resolve_clusters(h, x, E, wrong, ends, opts, quality, symmetry):
    """Clusters of simple roots whose endgame gave their mean, resolved by Newton at ``t = 0``.

    Near a critical surface a double (or triple) root splits into simple roots a distance
    ``~delta`` apart (``~sqrt(delta)`` for a triple one); the endgame's loops enclose the
    branch points of the cluster down to ``|t| ~ delta**c`` and agree on the mean of its ``c``
    roots (a cycle of winding number ``c``, see :func:`_classify_limits`), so that only loops in
    double-double far inside (``|t| ~ 1e-12``) tell the roots apart, or none.  Here, for the
    paths ``wrong`` with such a mean (winding number ``c >= 2``): Newton at ``t = 0`` from each
    path's point where that endgame started (``x``; outside the cluster Newton contracts
    towards the root in the path's own sector, by ``(c - 1) / c`` a step), then
    polished in double-double (:func:`~homotopy.tracker.track_adaptive`, no tracking).  A
    cluster -- ``c`` ends of the instance with that mean (to ``duplicate_tol`` or 64 times the
    estimates' accuracy) and winding number, images under ``symmetry`` included, no path twice
    -- is resolved when its ``c`` polished points are simple
    roots (last correction within ``64 u cond``, ``u = 2**-106``), pairwise apart by more than
    ``duplicate_tol`` and ``64 u cond``, and their mean in the homotopy's chart is the
    endgame's mean to ``1e-3`` of their smallest distance (the mean of a cycle's samples over
    loops enclosing all its branch points is the mean of its limits; roots not of this cluster
    would move it by a fraction of their distance).  The paths then end at their roots,
    judged as the endgame's winding-1 limits are (:func:`_nonsingular` after Newton in double:
    success, else singular).  Returns the mask of the resolved paths."""
    got = np.zeros(wrong.shape, dtype=bool)
    cand = wrong & E.converged & (E.winding >= 2)
    if not cand.any():
        return got
    N, P = wrong.shape
    groups, tol = h.groups, opts.duplicate_tol
    # members: (path, imaged) -> index p or P + p.  One cycle's means agree to their accuracy in
    # one frame; a mean and an image's differ at second order in the cluster's size (each is a
    # mean in the fixed chart, which the symmetry does not preserve): there below sqrt(duplicate_tol)
    # and within 10x of the image's nearest mean in the other frame (not another cycle's partner)
    M, W, C, acc = _with_images(symmetry, E.x, E.winding, cand, np.fmax(tol, 64 * E.accuracy))
    clusters = []                                    # (instance, member indices) of the whole ones
    for i in np.nonzero(cand.any(axis=1))[0]:
        every = np.nonzero(C[i])[0]
        Dm = projective_distance(M[i][every][:, None, :], M[i][every][None, :, :], groups)
        cross = (every[:, None] >= P) != (every[None, :] >= P)
        nearest = np.where(cross, Dm, np.inf).min(axis=0)              # per member, in the other frame
        same = np.where(cross, (Dm < np.sqrt(tol)) & (Dm <= 10 * nearest[None, :]),
                        Dm < np.fmax(acc[i][every][:, None], acc[i][every][None, :]))
        same &= W[i][every][:, None] == W[i][every][None, :]
        todo = np.arange(len(every))
        while len(todo):
            c = int(W[i, every[todo[0]]])
            near = same[todo[0], todo]
            grp, todo = every[todo[near]], todo[~near]
            if len(grp) == c and len(set((grp % P).tolist())) == c:
                clusters.append((i, grp))
    if not clusters:
        return got
    go = np.zeros((N, P), dtype=bool)
    for i, grp in clusters:
        go[i, grp % P] = True
    # linear convergence until inside the cluster (no stop on a correction that does not shrink)
    xn, _, _, _ = refine(h, x, 0.0, iterations=_CLUSTER_NEWTON, mask=go, contraction=np.inf, threads=opts.threads)
    st, simple = _dd_simple(h, xn, go, opts.threads)
    Z, sep, simple = _with_images(symmetry, st.x, np.fmax(tol, 64 * _DD_EPS * st.condition), simple)
    A = _chart_patches(h)
    Zc = to_chart(Z, groups, A)
    for i, grp in clusters:
        c = len(grp)
        # the frame of a member tracked as it is (else of the images): there the mean of its
        # cycle's samples, E.x, is the mean of the cycle's roots in the chart
        ref = grp[np.argmin(grp >= P)]
        roots = grp if ref < P else grp - P
        if not simple[i][grp].all():
            continue
        Dz = projective_distance(Z[i][grp][:, None, :], Z[i][grp][None, :, :], groups)
        Dz[np.arange(c), np.arange(c)] = np.inf
        mean = E.x[i, ref % P]
        off = np.linalg.norm(Zc[i][roots].mean(axis=0) - mean) / np.linalg.norm(mean)
        if (Dz > np.fmax(sep[i][grp][:, None], sep[i][grp][None, :])).all() and off <= 1e-3 * Dz.min():
            got[i, grp % P] = True
    if not got.any():
        return got
    xr, resr, condr, stpr = refine(h, st.x, 0.0, iterations=opts.refine_iterations, mask=got, quality=quality,
                                   threads=opts.threads)
    nons = got & _nonsingular(resr, condr, stpr, opts)
    _, res0, cond0, _ = refine(h, st.x, 0.0, iterations=0, mask=got & ~nons, quality=quality, threads=opts.threads)
    ends["x"] = np.where(nons[..., None], xr, np.where(got[..., None], st.x, ends["x"]))
    ends["res"] = np.where(nons, resr, np.where(got, res0, ends["res"]))
    ends["cond"] = np.where(nons, condr, np.where(got, cond0, ends["cond"]))
    ends["status"][nons] = _SUCCESS
    ends["status"][got & ~nons] = _SINGULAR
    ends["winding"][got] = 1
    return got


def _endgame_deeper(tw, ew, h, x, r, rd, go, ends, endgame, tracker, opts, infinity, quality, chart):
    """One level deeper for the paths ``go``: from ``x`` at ``t = r`` to ``t = rd`` (N, P)
    (:func:`_move_inward`), the endgame ``ew`` there and its verdicts (:func:`_classify_limits`,
    into ``ends``).  Returns the paths that got there, the points there, the endgame's result
    (None if no path got there), the paths with a verdict and the tracker steps spent."""
    st = _move_inward(tw, h, x, r, np.where(go, rd, r), tracker, go, opts.threads, endgame.adaptive_loops)
    steps = np.where(go, st.accepted + st.rejected, 0)
    go = go & (st.code == TrackCode.REACHED)
    if not go.any():
        return go, st.x, None, go, steps
    E = ew(h, st.x, go, endgame, tracker, opts.threads, np.where(go, rd, r))
    done = _classify_limits(h, E, go, ends, opts, infinity, quality, chart)
    return go, st.x, E, done, steps + E.steps


def _at(where, mask, x, r, rad):
    """``where`` (dict of x, r, rad) set to ``x``, ``r``, ``rad`` on the paths ``mask``, in place."""
    where["x"][mask] = x[mask]
    where["r"][mask] = r[mask]
    where["rad"][mask] = rad[mask]


def _cluster_mean(E):
    """Converged endgame limits of winding number >= 2 whose samples have a principal part above
    :data:`_PRINCIPAL_TOL` (see :func:`_classify_limits`)."""
    if E.principal is None:
        return np.zeros(E.winding.shape, dtype=bool)
    return E.converged & (E.winding >= 2) & (E.principal > _PRINCIPAL_TOL)


def _take(E, F, mask):
    """The endgame results ``F`` where ``mask`` (N, P), ``E`` elsewhere."""
    out = {}
    for k in ("x", "winding", "converged", "accuracy", "radius", "steps", "principal"):
        a, b = getattr(E, k), getattr(F, k)
        out[k] = None if a is None or b is None else np.where(mask[..., None] if a.ndim == 3 else mask, b, a)
    return EndgameResult(**out)


def _move_inward(tw, h, x, r, rd, tracker, go, threads, adaptive):
    """The paths ``go`` tracked from ``t = r`` to ``t = rd`` (N, P) on the real axis: by ``tw``, and
    where that fails with adaptive loops, by :func:`~homotopy.tracker.track_adaptive` (near a
    cluster the double-precision corrector stalls there as on the loops)."""
    st = tw(h, x, np.stack([r, rd], axis=-1).astype(np.complex128), tracker, active=go, threads=threads)
    redo = go & (st.code != TrackCode.REACHED)
    if not (adaptive and redo.any()):
        return st
    for a, b in sorted(set(zip(r[redo].tolist(), rd[redo].tolist())), reverse=True):
        sel = redo & (r == a) & (rd == b)
        sa = track_adaptive(h, x, [a, b], tracker, active=sel, threads=threads)
        st.x[sel], st.code[sel] = sa.x[sel], sa.code[sel]
        st.accepted[sel] += sa.accepted[sel]
        st.rejected[sel] += sa.rejected[sel]
    return st


def _deepest_endgame(endgame):
    """The smallest radius at which a deeper endgame starts: ``endgame.deepest_start``, and two
    levels (``ratio**4``) below it with loops in adaptive precision, which resolve circles inside
    the branch points of a cluster (``|t| ~ 1e-10`` for a double root 1e-3 from a simple one)
    where double-precision loops stall."""
    return endgame.deepest_start * (endgame.ratio ** 4 if endgame.adaptive_loops else 1.0)


def _verify_cycles(tw, ew, h, ends, ctx, active, cycles, endgame, tracker, opts, infinity, quality, chart,
                   deadline):
    """Singular verdicts of the paths ``active`` whose cycle is incomplete, judged again.

    A cycle of winding number ``c`` consists of ``c`` paths with the same limit; a singular end of
    winding number ``c`` that fewer than ``c`` ends of its instance share (counted over the whole
    instance: ``ends`` on ``active``, ``cycles[1]`` elsewhere; images under ``cycles[0]``
    included; the paths of the instance without a verdict count as possible members, so a cycle
    whose other paths failed is left to the repair; see
    :func:`~homotopy.cycles.incomplete_cycles`) came from loops that closed
    around a cluster of branches, e.g. a double root next to a simple one, and its limit is
    their mean.  Its verdict is withdrawn, and its endgame runs again (:func:`_endgame_deeper`,
    with the tracker ``tw`` and the endgame ``ew`` of the pipeline) from ``ratio**2`` times the
    radius where the estimates of the endgame that gave the verdict agreed (``ctx``: its start
    ``x`` at ``r`` and that radius ``rad``), down to ``endgame.deepest_start * ratio**4`` (two
    levels below the deepest double-precision start), with loops in adaptive precision
    (``EndgameOptions.adaptive_loops``: double-precision loops around such a cluster stall at
    the corrector's rounding floor); a limit from there is
    judged by :func:`_classify_limits` and counted again (a limit that is no root goes deeper
    too, as in :func:`_deeper_endgames`).  A path that keeps an incomplete
    cycle ends without a verdict (``failed``, re-tracked by the repair).  Returns the tracker
    steps spent (N, P).
    """
    symmetry, others = cycles
    N, P = active.shape
    steps = np.zeros((N, P), dtype=np.int64)
    groups = h.groups

    def incomplete(cand):
        X, S, W = ends["x"], ends["status"], ends["winding"]
        if others is not None:
            X = np.where(active[..., None], X, others["x"])
            S = np.where(active, S, others["status"])
            W = np.where(active, W, others["winding"])
        cand = cand & active & (S == _SINGULAR) & (W >= 2)
        if chart is not None and cand.any():        # a point of a solution curve is no cycle's limit
            pos = np.zeros((N, P), dtype=bool)
            pos[cand] = chart.on_positive_dimensional(X[cand])
            cand &= ~pos
        return incomplete_cycles(X, S, W, cand, groups, opts.duplicate_tol, symmetry, _SINGULAR, _SUCCESS,
                                 _unfinished(S) & ~(active & (S == _FAILED) & withdrawn))

    withdrawn = np.zeros((N, P), dtype=bool)
    inc = incomplete(np.ones((N, P), dtype=bool))
    if not inc.any():
        return steps
    x, r, rd = ctx["x"], ctx["r"], ctx["rad"] * endgame.ratio ** 2
    deep = _with_adaptive_loops(endgame)
    floor = _deepest_endgame(deep)
    while inc.any():
        ends["status"][inc] = _FAILED            # withdrawn until a deeper endgame decides
        ends["winding"][inc] = 0
        withdrawn |= inc
        go = inc & (rd >= floor) & (rd < r)
        if not go.any() or _past(deadline):
            break
        go, xg, E, done, spent = _endgame_deeper(tw, ew, h, x, r, rd, go, ends, deep, tracker, opts, infinity,
                                                 quality, chart)
        steps += spent
        if E is None:
            break
        wrong = go & E.converged & ~done         # a limit that is not a root: deeper still
        x, r, rd = np.where(go[..., None], xg, x), np.where(go, rd, r), np.where(go, E.radius * endgame.ratio ** 2, rd)
        inc = wrong | incomplete(done)
    return steps


_STRAIGHT = np.array([1.0, 0.0], dtype=np.complex128)     # track straight from 1 to 0
_STRAIGHT.flags.writeable = False


def _loop_tracker(tracker):
    """``tracker`` with first and largest steps at least :data:`~homotopy.tracker.DEFAULT`'s.

    The re-tracking passes' :data:`~homotopy.tracker.CONSERVATIVE` caps a step at 0.05 of a
    segment, against jumps between paths over ``t`` in [0, 1]; on the endgame's chords (1/12 of
    a circle each) that cap, not the corrector, set ~23 steps per chord, and in double-double
    (about 18x the cost of a double step on the five-point system) it made the loops around a
    cluster the bulk of a solve.  The corrector's tolerances (contraction, first correction),
    which keep a step on its path, stay those of ``tracker``."""
    if tracker.initial_step >= DEFAULT.initial_step and tracker.max_step >= DEFAULT.max_step:
        return tracker
    return replace(tracker, initial_step=max(tracker.initial_step, DEFAULT.initial_step),
                   max_step=max(tracker.max_step, DEFAULT.max_step))


def _endgame_where_needed(h, x_te, eg, endgame, tracker, threads, radius=None):
    """The Cauchy endgame on the instances with a path that needs it (the arrays of the others
    are not touched), scattered back to the whole batch; ``radius`` (N, P): where each starts.
    With adaptive loops (the re-tracking passes) the loops keep ``tracker``'s corrector but
    take steps up to :data:`~homotopy.tracker.DEFAULT`'s (:func:`_loop_tracker`)."""
    if endgame.adaptive_loops:
        tracker = _loop_tracker(tracker)
    inst = np.nonzero(eg.any(axis=1))[0]
    N, P = eg.shape
    sub = h if len(inst) == N else h.select(inst)
    E = cauchy_endgame(sub, x_te[inst], eg[inst], endgame, tracker, threads=threads,
                       radius=None if radius is None else radius[inst])
    if len(inst) == N:
        return E
    full = EndgameResult(x=np.array(x_te, copy=True), winding=np.zeros((N, P), dtype=np.int64),
                         converged=np.zeros((N, P), dtype=bool), accuracy=np.full((N, P), np.inf),
                         radius=np.full((N, P), endgame.start_radius) if radius is None else np.array(radius, dtype=float), steps=np.zeros((N, P), dtype=np.int64),
                         principal=np.full((N, P), np.inf))
    for k in ("x", "winding", "converged", "accuracy", "radius", "steps", "principal"):
        if getattr(E, k) is not None:
            getattr(full, k)[inst] = getattr(E, k)
    return full


def _absorb_into_singular(out, groups, tol):
    """A 'non-singular' endpoint that coincides with a singular one belongs to its cycle.

    In double precision a path ending at a multiple root can look regular
    (Newton stalls at ~sqrt(eps) with a tiny residual); the endgame of
    another path of the same cycle reveals the winding number.
    """
    succ = out["status"] == _SUCCESS
    sing = out["status"] == _SINGULAR
    if not (succ.any() and sing.any()):
        return
    for i in np.nonzero(succ.any(axis=1) & sing.any(axis=1))[0]:
        a, b = np.nonzero(succ[i])[0], np.nonzero(sing[i])[0]
        D = projective_distance(out["x"][i][a][:, None, :], out["x"][i][b][None, :, :], groups)
        hit = D.min(axis=1) < np.sqrt(tol)
        j = b[np.argmin(D, axis=1)]
        out["status"][i, a[hit]] = _SINGULAR
        out["winding"][i, a[hit]] = out["winding"][i, j[hit]]


def _confirmed_singular(out, sub, redo, inst, groups, tol):
    """Re-tracked paths (``redo`` (k, P) of the instances ``inst``) that ended singular before and
    after, at the same limit (projective distance below ``sqrt(tol)``) with the same winding."""
    old_s, new_s = out["status"][inst], sub["status"]
    same = redo & (old_s == _SINGULAR) & (new_s == _SINGULAR) & (out["winding"][inst] == sub["winding"])
    if same.any():
        d = projective_distance(out["x"][inst], sub["x"], groups)
        same &= d < np.sqrt(tol)
    return same


def _whole_cycles(out, inst, redo, groups, tol, symmetry):
    """Re-tracked paths (``redo`` (k, P) of the instances ``inst``) ending singular with a winding
    number ``c >= 2`` whose cycle is whole: ``c`` ends of the instance (images under ``symmetry``
    included) at that limit, as :func:`~homotopy.cycles.incomplete_cycles` counts them, with no
    path without a verdict taken for a member -- which two close simple roots mistaken for a
    double one do not give."""
    S, W = out["status"][inst], out["winding"][inst]
    cand = redo & (S == _SINGULAR) & (W >= 2)
    if not cand.any():
        return cand
    return cand & ~incomplete_cycles(out["x"][inst], S, W, cand, groups, tol, symmetry, _SINGULAR, _SUCCESS)


def _simple_singular(h, out, inst, redo, groups, tol, symmetry, threads=None):
    """Re-tracked paths (``redo`` (k, P) of the instances ``inst``, ``h`` their homotopy) ending
    singular with winding number 1 at a simple root that no other end of the instance shares.

    Such an end is the limit of a path whose endgame loops (in adaptive precision) closed after
    one turn, accepted by the endgame's root test: singular only by its condition number (above
    ``singular_condition``), as near a critical surface, where a double root has split into two
    roots a distance ``~delta`` apart with condition ``~1/delta``.  It is polished by Newton at
    ``t = 0`` in double-double (:func:`~homotopy.tracker.track_adaptive`, no tracking); it is a
    simple root when the last correction is within ``64 u cond`` (``u = 2**-106``, the attainable
    accuracy of a double-double Newton fixed point; at a multiple root or a cluster's mean Newton
    converges only linearly).  It is alone when no other finite end of the instance (images under
    ``symmetry`` included) is within the larger of the two ends' tolerances: for such polished
    roots ``duplicate_tol`` or ``64 u cond``, for the other ends
    :func:`~homotopy.jumps.duplicate_tolerance` (``duplicate_tol`` or ``64 eps cond``), the
    distances taken from the polished root.  The condition is the root's, not the path's: a fresh
    gamma finds the same root with the same condition, so the repair rounds are not spent on it;
    two paths at one root (a jump, which the coincidence test of the non-singular ends does not
    see), or a root near a cluster's mean, are not settled.  Returns the mask (k, P)."""
    S, W = out["status"][inst], out["winding"][inst]
    cand = redo & (S == _SINGULAR) & (W == 1)
    if not cand.any():
        return cand
    X = out["x"][inst]
    st, simple = _dd_simple(h, X, cand, threads)
    finite = (S == _SINGULAR) | (S == _SUCCESS)
    Z = np.where(simple[..., None], st.x, X)
    tol = np.where(simple, np.fmax(tol, 64 * _DD_EPS * st.condition), duplicate_tolerance(out["condition"][inst], tol))
    Z2, f2, t2 = _with_images(symmetry, Z, finite, tol)
    alone = np.zeros_like(cand)
    for i in np.nonzero(simple.any(axis=1))[0]:
        p = np.nonzero(simple[i])[0]
        D = projective_distance(Z[i][p][:, None, :], Z2[i][None, :, :], groups)       # (k, P')
        near = (D < np.fmax(tol[i][p][:, None], t2[i][None, :])) & f2[i][None, :]
        near[np.arange(len(p)), p] = False                                           # the end itself
        alone[i, p] = ~near.any(axis=1)
    return alone


def _found_again(old, new, groups, tol, symmetry):
    """Singular ends of ``old`` (dict of (k, P) arrays x, status, winding) that a run with a fresh
    gamma, ``new``, found again: as many ends of ``new`` as of ``old`` (images under ``symmetry``
    included) are singular with that winding number at that limit (projective distance below
    ``sqrt(tol)``).  Paths are not compared one by one: a fresh gamma sends a start point to
    another root, but a singular limit with its whole cycle is a property of the system."""
    def ends(d):
        X, S, W = _with_images(symmetry, d["x"], d["status"], d["winding"])
        return X, S == _SINGULAR, W
    cand = old["status"] == _SINGULAR
    out = np.zeros_like(cand)
    if not cand.any():
        return out
    (Xo, So, Wo), (Xn, Sn, Wn) = ends(old), ends(new)
    r = np.sqrt(tol)
    for i in np.nonzero(cand.any(axis=1))[0]:
        p = np.nonzero(cand[i])[0]
        x, w = old["x"][i][p], old["winding"][i][p]
        n_old = ((projective_distance(x[:, None, :], Xo[i][None], groups) < r) & So[i][None]
                 & (Wo[i][None] == w[:, None])).sum(axis=1)
        n_new = ((projective_distance(x[:, None, :], Xn[i][None], groups) < r) & Sn[i][None]
                 & (Wn[i][None] == w[:, None])).sum(axis=1)
        out[i, p] = n_new == n_old
    return out


def _with_adaptive_loops(endgame):
    """``endgame`` with the loops that double precision cannot track tracked in double-double
    (``EndgameOptions.adaptive_loops``): the endgame of the re-tracking passes and of the
    deeper cycle checks."""
    return endgame if endgame.adaptive_loops else replace(endgame, adaptive_loops=True)


def _ends_of(out, inst):
    """The ends (x, status, winding) of the instances ``inst``: the paths outside a partial pass."""
    return {k: out[k][inst] for k in ("x", "status", "winding")}


def _unfinished(status):
    """Paths that ended without a verdict (failed, step size underflow, step budget)."""
    return (status == _FAILED) | (status == _MIN_STEP) | (status == _MAX_STEPS)


def _merge(dst, src, mask, inst=None):
    for k, v in src.items():
        if inst is None:
            dst[k] = np.where(mask[..., None] if v.ndim == 3 else mask, v, dst[k])
        else:
            dst[k][inst] = np.where(mask[..., None] if v.ndim == 3 else mask, v, dst[k][inst])


def _jumps(out, groups, options, symmetry):
    """Coinciding non-singular endpoints (with their symmetric images): (involved (N, P), n_jumps (N,))."""
    succ = out["status"] == _SUCCESS
    X, cond = out["x"], out["condition"]
    P = X.shape[1]
    X, succ, tol = _with_images(symmetry, X, succ, duplicate_tolerance(cond, options.duplicate_tol))
    involved, nj = find_jumps(X, succ, groups, tol)
    if symmetry is not None:
        involved = involved[:, :P] | involved[:, P:]
        nj = (nj + 1) // 2      # every coincidence is seen twice, once per image
    return involved, nj


def solve_homotopy(h: StraightLineHomotopy, X0, *, options: SolverOptions = SolverOptions(),
                   rng=None, infinity=None, symmetry=None, quality=None, client=None, chart=None,
                   expected=None, deadline=None, _tracker=None):
    """Run the pipeline on a prepared homotopy over instances x paths.

    Parameters
    ----------
    h : StraightLineHomotopy
        ``N`` instances.
    X0 : ndarray (P, n) or (N, P, n)
        Start roots in working coordinates (any scaling per group).
    options : SolverOptions
    rng : numpy.random.Generator, int, SeedSequence or None
        For fresh gammas when repairing jumps (made into a generator only then).
    infinity : callable, optional
        ``infinity(x) -> (N, P)`` measure; endpoints below
        ``options.at_infinity_tol`` are at infinity.
    symmetry : array_like of int (n,) or callable, optional
        An involution that commutes with the homotopy, when only one path of
        each symmetric pair is tracked: a coordinate permutation (the image
        of ``x`` is ``x[..., symmetry]``; checked in the compiled core) or a
        callable ``symmetry(x) -> x'`` on arrays (N, P, n).  The images of the
        endpoints are the other paths' endpoints and take part in the jump
        test.
    quality : ndarray (N or 1, T), optional
        Coefficients (in the homotopy's term order) of the equations on which
        residuals and condition numbers are reported and judged, when they
        differ from the target's (the same roots in other equations).
    client : distributed.Client or homotopy.distributed.PathBlocks, optional
        Track the paths (every pass) and run the endgames on a Dask cluster,
        in blocks of paths; the result is the same (see
        :mod:`homotopy.distributed`).
    chart : WorkingSystem, optional
        The system in working coordinates, whose affine chart gives a
        residual and condition number free of the scale of the variables
        (:meth:`~homotopy.homotopy.WorkingSystem.scaled_quality`).  An end
        that the homogeneous-coordinate test finds ill-conditioned but that
        is non-singular in the chart (after Newton there,
        :meth:`~homotopy.homotopy.WorkingSystem.chart_newton`) is a success,
        and singular endgame limits are judged by this residual against
        their accuracy.  Singular ends on a positive-dimensional component
        get the status ``positive_dimensional``.
    expected : int or array_like of int (N,), optional
        The number of finite isolated solutions, counted with multiplicity,
        that each instance has (a generic count of the family).  While fewer
        paths end at finite roots, the others are re-tracked with a fresh
        gamma and ``options.retrack``, up to ``options.shortfall_rounds``
        times; an endpoint that is a root not found before is adopted for
        its path.  A shortfall that remains is reported, not hidden
        (``SolveResult.shortfall``).
    deadline : float, optional
        A ``time.perf_counter()`` value after which no work starts (default:
        ``options.time_limit`` seconds from now, if set).
    _tracker : TrackerOptions, optional
        Internal: the first pass's settings when the caller resolved them for another kind of
        start (:func:`solve`: ``first_pass_tracker(options, start_system, ...)``); default
        ``first_pass_tracker(options, "parameter")``.

    Returns
    -------
    dict of arrays with leading axes (N, P): x (unit norm per group), status,
    residual, condition, winding, accepted, rejected (steps of the run that
    gave the path's endpoint), retracked, start; and per instance (N,):
    jumps_detected, jumps_repaired, gamma, first_pass_distinct (distinct
    non-singular endpoints before any re-tracking), work (tracker steps over
    every pass: first pass, re-tracking, fresh-gamma rounds and endgames).

    Examples
    --------
    >>> import numpy as np
    >>> from homotopy import parse_system
    >>> from homotopy.start import total_degree_homotopy
    >>> ws, h, X0 = total_degree_homotopy(parse_system("x^3 - 8", "x"), np.random.default_rng(0))
    >>> out = solve_homotopy(h, X0, infinity=ws.infinity_measure)       # X0: (1 instance, 3 paths, n)
    >>> out["status"].tolist(), bool(np.allclose(ws.to_original(out["x"][0]) ** 3, 8))
    ([[0, 0, 0]], True)
    """
    if np.ndim(X0) != 3 or np.shape(X0)[-1] != h.n:
        raise ValueError(f"X0 must have shape (N, P, {h.n}) (instances, paths, working variables), "
                         f"got {np.shape(X0)}")
    if deadline is None and options.time_limit is not None:
        deadline = time.perf_counter() + options.time_limit
    X0 = np.asarray(X0, dtype=np.complex128)
    N = h.n_instances
    if X0.ndim == 2:
        X0 = X0[None]
    if X0.shape[0] != N:
        X0 = np.repeat(X0, N, axis=0)
    X0 = np.ascontiguousarray(X0)
    P = X0.shape[1]
    groups = h.groups
    Q = None if quality is None else np.atleast_2d(np.asarray(quality, dtype=np.complex128))
    pick = (lambda inst: Q if Q is None or len(Q) == 1 else Q[inst])
    image = None
    if symmetry is not None and not callable(symmetry):
        image = np.asarray(symmetry, dtype=np.int64)
        symmetry = (lambda X, perm=image: X[..., perm])
    spread = None
    if client is not None:
        from .distributed import PathBlocks
        spread = PathBlocks.of(client)
    tracker = first_pass_tracker(options, "parameter") if _tracker is None else _tracker
    out = _pipeline(h, X0, None, tracker, options.endgame,
                    options, infinity, Q, image, spread, chart, deadline, cycles=(symmetry, None))
    out["retracked"] = np.zeros((N, P), dtype=bool)
    out["start"] = X0
    work = out.pop("steps").sum(axis=1)
    out["work"] = work
    gamma = h.gamma.copy()
    clean = out.pop("clean")
    # the compiled verdict covers the endpoints and the images of a permutation symmetry; an
    # instance it calls clean needs no repair (a callable symmetry is checked below in Python)
    if clean.all() and (symmetry is None or image is not None):
        zero = np.zeros(N, dtype=np.int64)
        out.update(jumps_detected=zero, jumps_repaired=zero, gamma=gamma,
                   first_pass_distinct=np.full(N, P, dtype=np.int64))
        return out
    all_success = not (out["status"] != _SUCCESS).any()
    if not all_success:
        _absorb_into_singular(out, groups, options.duplicate_tol)
    involved, nj = _jumps(out, groups, options, symmetry)
    detected = nj
    out["first_pass_distinct"] = (P - nj if all_success else (out["status"] == _SUCCESS).sum(axis=1) - nj)
    if all_success and not involved.any():      # the common case: done
        out["jumps_detected"] = out["jumps_repaired"] = np.zeros(N, dtype=np.int64)
        out["gamma"] = gamma
        return out
    suspect = (lambda status: _unfinished(status) | (status == _SINGULAR)) if options.expect_nonsingular \
        else _unfinished
    # 1. re-track jump clusters and failed (or suspect) paths from their start points, tightly;
    #    then, while a cluster holds a path not re-tracked yet (one that jumped onto a root that a
    #    re-tracked path has just reached), that path the same way (each round re-tracks at least
    #    one new path, so at most P rounds; a re-track of a re-tracked path would repeat itself)
    redo = involved | suspect(out["status"])
    confirmed = np.zeros((N, P), dtype=bool)     # singular ends the re-tracking found again
    while redo.any() and not _past(deadline):
        inst = np.nonzero(redo.any(axis=1))[0]
        sub = _pipeline(h.select(inst), X0[inst], redo[inst], options.retrack, _with_adaptive_loops(options.endgame),
                        options, infinity, pick(inst), spread=spread, chart=chart, deadline=deadline,
                        cycles=(symmetry, _ends_of(out, inst)))
        work[inst] += sub.pop("steps").sum(axis=1)
        sub.pop("clean")
        if options.expect_nonsingular:
            confirmed[inst] |= _confirmed_singular(out, sub, redo[inst], inst, groups, options.duplicate_tol)
        _merge(out, sub, redo[inst], inst)
        out["retracked"][inst] |= redo[inst]
        _absorb_into_singular(out, groups, options.duplicate_tol)
        if options.expect_nonsingular:
            confirmed[inst] |= _whole_cycles(out, inst, redo[inst], groups, options.duplicate_tol, symmetry)
            confirmed[inst] |= _simple_singular(h.select(inst), out, inst, redo[inst], groups, options.duplicate_tol,
                                                symmetry, options.threads)
        involved, nj = _jumps(out, groups, options, symmetry)
        redo = (involved | suspect(out["status"])) & ~out["retracked"]
    # 2. instances still inconsistent: every path again with a fresh gamma; keep the better run
    for _ in range(options.max_repair_rounds):
        bad = involved | (suspect(out["status"]) & ~confirmed)
        if not bad.any() or _past(deadline):
            break
        rng = as_generator(rng)          # drawn only when needed (entropy for seed=None is slow)
        inst = np.nonzero(bad.any(axis=1))[0]
        hs = h.select(inst).with_gamma(np.array([random_gamma(rng) for _ in inst]))
        allp = np.ones((len(inst), P), dtype=bool)
        sub = _pipeline(hs, X0[inst], allp, options.retrack, _with_adaptive_loops(options.endgame), options, infinity,
                        pick(inst),
                        spread=spread, chart=chart, deadline=deadline, cycles=(symmetry, None))
        work[inst] += sub.pop("steps").sum(axis=1)
        sub.pop("clean")
        _absorb_into_singular(sub, groups, options.duplicate_tol)
        _, nj2 = _jumps(sub, groups, options, symmetry)
        score_old = nj[inst] + suspect(out["status"][inst]).sum(axis=1)
        score_new = nj2 + suspect(sub["status"]).sum(axis=1)
        better = score_new < score_old
        if options.expect_nonsingular and not better.all():      # a run no better: what it found again
            ib = inst[~better]
            confirmed[ib] |= _found_again(_ends_of(out, ib), {k: sub[k][~better] for k in ("x", "status", "winding")},
                                          groups, options.duplicate_tol, symmetry)
        if better.any():
            bi = inst[better]
            m = np.ones((len(bi), P), dtype=bool)
            _merge(out, {k: v[better] for k, v in sub.items()}, m, bi)
            out["retracked"][bi] = True
            confirmed[bi] = False                # other ends now: nothing about them is confirmed
            gamma[bi] = hs.gamma[better]
        involved, nj = _jumps(out, groups, options, symmetry)
    _absorb_into_singular(out, groups, options.duplicate_tol)
    if chart is not None:
        _mark_positive_dimensional(out, chart)
    if expected is not None:
        _fill_shortfall(h, X0, out, np.broadcast_to(np.asarray(expected, dtype=np.int64), (N,)), options,
                        rng, infinity, pick, spread, chart, deadline, symmetry)
    out["jumps_detected"] = detected
    out["jumps_repaired"] = detected - nj
    out["gamma"] = gamma
    return out


def _is_finite_root(status):
    return (status == _SUCCESS) | (status == _SINGULAR)


def _surplus(x, status, groups):
    """Per instance (N, P): non-singular endpoints that repeat an earlier path's root (a path
    jumped: only one of them can be right), and the roots found counted with multiplicity, a
    repeated non-singular root once (N,)."""
    succ = status == _SUCCESS
    labels = duplicate_clusters(x, succ, groups, 1e-6)
    surplus = succ & (labels >= 0) & (labels != np.arange(status.shape[1])[None, :])
    return surplus, (_is_finite_root(status) & ~surplus).sum(axis=1)


def _fill_shortfall(h, X0, out, expected, options, rng, infinity, pick, spread, chart, deadline, symmetry=None):
    """Rounds of re-tracking, with a fresh gamma and ``options.retrack``, of the paths that did not
    end at a finite root (and of the surplus copies of a repeated non-singular root), in the
    instances where fewer roots than ``expected`` are found (with multiplicity, a repeated
    non-singular root once); an end at a finite root that none of the instance's paths had
    reached (projective distance at least 1e-6, the results' cluster tolerance) is adopted for
    its path, one path per new non-singular root.  With another gamma a start root leads to
    another path, so only roots not found before are taken: the other paths keep theirs, and
    every status stays that of a tracked path."""
    groups = h.groups
    for _ in range(options.shortfall_rounds):
        surplus, found = _surplus(out["x"], out["status"], groups)
        short = found < expected
        if not short.any() or _past(deadline):
            return
        rng = as_generator(rng)
        inst = np.nonzero(short)[0]
        st0 = out["status"][inst]
        redo = (~_is_finite_root(st0) & (st0 != _TIME_LIMIT)) | surplus[inst]
        hs = h.select(inst).with_gamma(np.array([random_gamma(rng) for _ in inst]))
        sub = _pipeline(hs, X0[inst], redo, options.retrack, _with_adaptive_loops(options.endgame), options, infinity,
                        pick(inst),
                        spread=spread, chart=chart, deadline=deadline, cycles=(symmetry, _ends_of(out, inst)))
        out["work"][inst] += sub.pop("steps").sum(axis=1)
        sub.pop("clean")
        if chart is not None:
            _mark_positive_dimensional(sub, chart)
        again, _ = _surplus(sub["x"], np.where(redo, sub["status"], _FAILED), groups)
        for j, i in enumerate(inst):
            new = redo[j] & _is_finite_root(sub["status"][j]) & ~again[j]
            old = _is_finite_root(out["status"][i]) & ~redo[j]
            if not new.any():
                continue
            take = new.copy()
            if old.any():              # (the compiled coincidence test: no (new, old, n) arrays)
                pts = np.concatenate([out["x"][i][old], sub["x"][j][new]])[None]
                lab = duplicate_clusters(pts, np.ones(pts.shape[:2], dtype=bool), groups, 1e-6)[0]
                take[new] = ~((lab[old.sum():] >= 0) & (lab[old.sum():] < old.sum()))
            for k, v in sub.items():
                out[k][i][take] = v[j][take]
            out["retracked"][i] |= take


def _mark_positive_dimensional(out, chart):
    """Singular endpoints on a positive-dimensional component get that status instead (see
    :meth:`~homotopy.homotopy.WorkingSystem.on_positive_dimensional`)."""
    sing = out["status"] == _SINGULAR
    if sing.any():
        pos = np.zeros_like(sing)
        pos[sing] = chart.on_positive_dimensional(out["x"][sing])
        out["status"][pos] = _POSITIVE_DIMENSIONAL


def _result_from(out, i, ws, bounds, kind, seed, timings, certification=None, expected=None, original=None,
                 duplicate_tol=SolverOptions.duplicate_tol):
    x = out["x"][i]
    if original is not None:            # ws.to_original of every instance at once (elementwise)
        sols = original[i].copy()
    else:
        sols = ws.to_original(x) if ws is not None else x
    proj = tuple(g.indices for g in ws.original.groups if g.projective) if ws is not None else ()
    return SolveResult(status=out["status"][i], solutions_all=sols, x=x, start=out["start"][i],
                       residual=out["residual"][i], condition=out["condition"][i],
                       winding_number=out["winding"][i], accepted_steps=out["accepted"][i],
                       rejected_steps=out["rejected"][i], retracked=out["retracked"][i],
                       bounds=bounds, start_system=kind, seed=seed,
                       gamma=complex(out["gamma"][i]),
                       jumps_detected=int(out["jumps_detected"][i]),
                       jumps_repaired=int(out["jumps_repaired"][i]),
                       certification=certification, timings=timings,
                       projective_groups=proj, n_steps=int(out["work"][i]),
                       working_groups=tuple(tuple(g) for g in ws.groups) if ws is not None else (),
                       expected=None if expected is None else int(expected), duplicate_tol=float(duplicate_tol))


def system_bounds(system) -> dict:
    """Total-degree and m-homogeneous Bezout numbers of a square system.

    For projective groups the total-degree count is the one of the
    dehomogenised system (each projective group contributes a linear
    equation), as used by ``start_system="total_degree"``.

    Examples
    --------
    >>> from homotopy import parse_system
    >>> system_bounds(parse_system(["x*y^2 - 1", "x*y^2 + x - 3"], "x, y"))      # one group
    {'total_degree': 9, 'multihomogeneous': 9}
    """
    key = system._structure_key()
    b = _BOUNDS.get(key)               # (the bounds depend on the structure alone)
    if b is None:
        b = (("total_degree", total_degree_bezout_number(tuple(system.degrees.tolist()))),
             ("multihomogeneous", multihomogeneous_bezout_number(system.group_degrees(),
                                                                 tuple(g.dimension for g in system.groups))))
        if len(_BOUNDS) > 512:
            _BOUNDS.clear()
        _BOUNDS[key] = b
    return dict(b)


_BOUNDS: dict = {}


@lru_cache(maxsize=64)
def _precision_options(threads, check_successes) -> PrecisionOptions:
    """solve()'s escalation settings (frozen: one object per setting, not one per solve)."""
    return PrecisionOptions(threads=threads, check_successes=check_successes)


def _check_system(system):
    """ValueError for equations that are no condition (0 = 0) or inconsistent (1 = 0); the
    square check, with its hint on projective groups, is :func:`homogenize`'s.  When no term is
    identically zero the verdict depends on the structure alone (cached).  TypeError for what
    is not a PolynomialSystem."""
    if not isinstance(system, PolynomialSystem):
        raise TypeError(f"system must be a PolynomialSystem (homotopy.parse_system makes one from text), "
                        f"got {type(system).__name__}")
    if system.n_parameters == 0:
        live = system.term_coefficients.all()
    else:
        live = ((system.term_coefficients != 0) | (system.term_parameter_coefficients != 0).any(axis=1)).all()
    if live:                              # every term can be nonzero: the verdict is the structure's
        key = system._structure_key()
        msg = _CHECKED.get(key, False)
        if msg is False:
            msg = _system_defect(system)
            if len(_CHECKED) > 512:
                _CHECKED.clear()
            _CHECKED[key] = msg
    else:
        msg = _system_defect(system)
    if msg is not None:
        raise ValueError(msg)


_CHECKED: dict = {}


def _system_defect(system):
    """:func:`_check_system`'s message, or None for a system without the defect."""
    live = (system.term_coefficients != 0) | (system.term_parameter_coefficients != 0).any(axis=1)
    m = system.n_equations
    has_terms = np.bincount(system.term_equation[live], minlength=m) > 0
    varies = np.bincount(system.term_equation[live & system.term_exponents.any(axis=1)], minlength=m) > 0
    if not has_terms.all():
        k = int(np.argmin(has_terms))
        return (f"system: equation {k} is identically zero (every coefficient is 0): "
                f"it puts no condition on the variables")
    if not varies.all():
        k = int(np.argmin(varies))
        return (f"system: equation {k} is a nonzero constant (no term depends on the "
                f"variables): the system is inconsistent")
    return None


def solve(system, *, start_system: str = "multihomogeneous", seed=None,
          options: SolverOptions = SolverOptions(), certify: bool = False, client=None,
          expected: int = None, time_limit: float = None) -> SolveResult:
    """All isolated solutions of a square polynomial system.

    Parameters
    ----------
    system : PolynomialSystem
        Square in its variable groups (affine or projective).  A system with
        parameters needs them fixed first (see :func:`parameter_homotopy`).
    start_system : {"multihomogeneous", "total_degree"}
        Linear-product start system on the system's groups (Rev App. C), or
        the total-degree start on all variables as one affine group.
    seed : int, numpy.random.Generator or None
        Drives the start system, patches and gamma; same seed, same result.
    options : SolverOptions
    certify : bool
        Certify the non-singular solutions (:func:`homotopy.certify.certify`:
        the Krawczyk test, and the alpha test where it fails).
    client : distributed.Client or homotopy.distributed.PathBlocks, optional
        Spread the paths over a Dask cluster in blocks (tracking and
        endgames; the start system, patches and gammas are drawn here from
        ``seed``): the same result, status for status and endpoint for
        endpoint, as without it (:mod:`homotopy.distributed`; needs the extra
        ``relori[distributed]``).
    expected : int, optional
        The number of finite isolated solutions, counted with multiplicity
        (e.g. the generic count of the family the system belongs to).  A
        shortfall triggers re-tracking of the paths without a finite root
        with fresh gammas and tighter settings
        (``options.shortfall_rounds``); what is still missing is reported in
        ``SolveResult.shortfall`` and the summary.
    time_limit : float, optional
        Seconds the solve may take (overrides ``options.time_limit``); paths
        not finished end with status ``time_limit``.

    Returns
    -------
    SolveResult

    Raises
    ------
    ValueError
        For an unknown ``start_system``, a system with parameters, an
        equation that is identically zero or a nonzero constant, a
        non-positive ``time_limit`` or a negative ``expected``, and a
        system that is not square (saying so when its equations are
        homogeneous in an affine group, which must then be a projective
        :class:`~homotopy.system.VariableGroup`).

    Examples
    --------
    >>> import numpy as np
    >>> from homotopy import PolynomialSystem, solve
    >>> f = PolynomialSystem([[[3], [0]]], [[1, -8]])      # x^3 - 8
    >>> r = solve(f, seed=0)
    >>> r.n_success, r.n_real
    (3, 1)
    >>> np.round(r.solutions(only_real=True).ravel(), 12)
    array([2.])
    """
    t_start = time.perf_counter()
    if time_limit is not None:
        options = replace(options, time_limit=time_limit)
    if expected is not None and not (isinstance(expected, (int, np.integer)) and expected >= 0):
        raise ValueError(f"expected must be a non-negative integer (solutions with multiplicity), got {expected!r}")
    deadline = None if options.time_limit is None else t_start + options.time_limit
    if start_system not in MODES:
        raise ValueError(f"start_system must be 'multihomogeneous' or 'total_degree', got {start_system!r}")
    _check_system(system)
    if system.n_parameters:
        raise ValueError("system: has parameters; use parameter_homotopy or fix them")
    rng = as_generator(seed)
    ws = homogenize(system, start_system, rng)
    tracker = first_pass_tracker(options, start_system, ws.infinity is None)
    n = ws.n
    if start_system == "total_degree":
        st = total_degree_start_system(ws.system.degrees, n, variables=ws.system.variables)
        A = random_patches(ws.groups, n, rng)
        X0 = st.roots(A)
        gamma = random_gamma(rng)
        h = StraightLineHomotopy(ws.system, st.system, ws.system.coefficients(),
                                 st.system.term_coefficients, gamma, A)
        if not np.isfinite(X0).all():          # (roots of unity: never)
            raise RuntimeError("internal error: start roots are not finite")
    else:       # the same numbers as the four steps above with a linear-product start (which
        # checks that its roots are finite)
        h, X0, A, gamma = linear_product_homotopy(ws, rng)
    if expected is not None and expected > len(X0):
        raise ValueError(f"expected: {expected} solutions exceed the {len(X0)} paths of the {start_system} start "
                         "system, which bound the isolated solutions counted with multiplicity")
    t_setup = time.perf_counter()
    out = solve_homotopy(h, X0[None], options=options, rng=rng, infinity=ws.infinity, client=client,
                         chart=ws, expected=expected, deadline=deadline, _tracker=tracker)
    # the paths double precision did not resolve, again with adaptive precision (AMP criteria)
    # and the system's exact coefficients (homotopy.precision); the successes are checked only
    # where the double verdict was reached with rounded coefficients
    check = ws.system.exact_coefficients is not None
    if check or not (out["status"] == _SUCCESS).all():    # (else escalate has nothing to do)
        try:
            prec = _precision_options(options.threads, check)
        except TypeError:                 # threads not hashable: PrecisionOptions and the tracker judge it
            prec = PrecisionOptions(threads=options.threads, check_successes=check)
        out = escalate(h, out, ws.system, prec, infinity=ws.infinity, chart=ws)
    t_track = time.perf_counter()
    bounds = system_bounds(system)
    cert = None
    if certify:
        from .certify import certify as _certify
        succ = out["status"][0] == STATUS_CODES[PathStatus.SUCCESS]
        coef = ws.system.coefficients()
        Xc = normalize_to_patches(out["x"][0][succ], ws.groups, A)
        cert = _certify(ws.system, Xc, coefficients=coef, patches=A)
    timings = {"setup": t_setup - t_start, "track": t_track - t_setup,
               "total": time.perf_counter() - t_start}
    seed_rec = seed if not isinstance(seed, np.random.Generator) else None
    return _result_from(out, 0, ws, bounds, start_system, seed_rec, timings, cert, expected,
                        duplicate_tol=options.duplicate_tol)


def parameter_homotopy(system, start_parameters, start_solutions, target_parameters, *,
                       seed=None, options: SolverOptions = SolverOptions(), client=None, expected=None):
    """Coefficient-parameter continuation from solved instances to new ones.

    Parameters
    ----------
    system : PolynomialSystem
        A family ``F(x; p)`` (coefficients affine in ``p``), square in its groups.
    start_parameters : array_like (n_parameters,)
        ``p0``, a generic (complex) parameter value.
    start_solutions : array_like (P, n)
        All isolated solutions of ``F(x; p0)`` in original coordinates
        (projective groups in any scaling).
    target_parameters : array_like (n_parameters,) or (N, n_parameters)
    seed : int, Generator or None
        Patches and gamma.
    options : SolverOptions
    client : distributed.Client or homotopy.distributed.PathBlocks, optional
        Spread the paths over a Dask cluster in blocks, as in :func:`solve`.
    expected : int, optional
        Finite solutions (with multiplicity) each target should have, as in
        :func:`solve`; for start solutions that are all the isolated
        solutions of a generic member, ``len(start_solutions)``.

    Returns
    -------
    SolveResult or list of SolveResult (one per row of ``target_parameters``)

    Examples
    --------
    ``x^2 + p0 x + p1``: from the roots at a complex generic ``p`` to those at ``p = (-3, 2)``.

    >>> import numpy as np
    >>> from homotopy import PolynomialSystem
    >>> f = PolynomialSystem([[[2], [1], [0]]], [[1.0, 0.0, 0.0]],
    ...                      parameter_coefficients=[[[0, 0], [1, 0], [0, 1]]])
    >>> p0 = np.array([0.3 + 1.1j, -0.7 + 0.4j])
    >>> S0 = np.roots([1, *p0])[:, None]
    >>> r = parameter_homotopy(f, p0, S0, [-3.0, 2.0], seed=0)
    >>> np.sort(r.solutions().ravel().real).round(12)
    array([1., 2.])
    """
    _check_system(system)
    rng = as_generator(seed)
    ws = homogenize(system, "multihomogeneous", rng)
    p1 = np.asarray(target_parameters, dtype=np.complex128)
    single = p1.ndim == 1
    p1 = np.atleast_2d(p1)
    S = np.asarray(start_solutions, dtype=np.complex128)
    X = np.ones((S.shape[0], ws.n), dtype=np.complex128)
    X[:, :system.n_variables] = S
    A = random_patches(ws.groups, ws.n, rng)
    X0 = normalize_to_patches(X, ws.groups, A)
    c0 = ws.system.coefficients(np.asarray(start_parameters, dtype=np.complex128))
    c1 = ws.system.coefficients(p1)
    gamma = random_gamma(rng)
    t0 = time.perf_counter()
    h = StraightLineHomotopy(ws.system, ws.system, c1, c0, gamma, A)
    # no affine chart: its residuals and condition numbers would need each target's coefficients
    # (the family's are affine in p), so the endpoints are judged in homogeneous coordinates
    out = solve_homotopy(h, X0[None], options=options, rng=rng, infinity=ws.infinity, client=client,
                         expected=expected)
    timings = {"total": time.perf_counter() - t0}
    bounds = system_bounds(system)
    seed_rec = seed if not isinstance(seed, np.random.Generator) else None
    original = ws.to_original(out["x"])
    res = [_result_from(out, i, ws, bounds, "parameter", seed_rec, timings, expected=expected, original=original,
                        duplicate_tol=options.duplicate_tol) for i in range(len(p1))]
    return res[0] if single else res
