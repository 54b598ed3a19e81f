"""The path tracker: options, return codes and the door to the compiled core.

Every path's whole life runs in C++ (``homotopy/_core``, built at install
time): evaluation of ``H``, ``dH/dx`` and ``dH/dt`` over the sparse terms,
LU with partial pivoting, the predictor, the corrector, step control and the
final Newton refinement, with the GIL released and paths spread over threads.
This module converts options, checks shapes and dtypes, and hands over
contiguous arrays; it is the only module that imports the extension.

The algorithm, per step from ``(x, tau)`` (``tau`` in [0, 1] along a straight
segment ``t = t0 + tau (t1 - t0)``), with the LU of the Jacobian at the
previous predicted point:

1. the Taylor coefficients ``x_1, x_2, x_3`` of the path at ``x``: the
   coefficients of ``H`` are affine in ``t``, so the order-``k`` coefficient
   solves ``J x_k = -[h^k] H(x_0 + ... + x_{k-1} h^{k-1}, t + h)``, whose
   right-hand side is computed by Taylor arithmetic over the monomials of the
   sparse terms (Taylor-mode differentiation), one pair of triangular solves
   each;
2. a Padé (2, 1) prediction ``x + x_1 h + x_2 h^2 / (1 - (x_3 / x_2) h)`` per
   coordinate (Taylor 3 where ``x_2 ~ 0`` or the pole is nearer than ``2h``);
3. *moving orthogonal patches*: the prediction is scaled to unit norm per
   variable group, and the patch row of each group is its conjugate, so no
   fixed affine chart sends a path through huge coordinates;
4. one LU at the prediction, reused for the Newton correction ``d1``, for a
   chord correction ``d2 = -J^-1 H(x + d1)`` (the contraction test
   ``|d2| <= max_contraction |d1|``) and for the next step's Taylor
   coefficients;
5. step control on the predictor error ``|d1| ~ h^4``:
   ``h <- h clip(safety (target_correction / |d1|)^(1/4), min_shrink, growth)``.

Norms are the largest 2-norm over the groups of a unit-norm point (a
projective measure).  At the end of a path, optional Newton iterations with a
fresh Jacobian each and a quality report: the residual (largest ``|H_k|`` of
the polynomial rows at the unit-norm representative) and the Frobenius
condition number ``||J||_F ||J^-1||_F`` with the orthogonal patch rows (an
upper bound on the 2-norm condition number, at most ``n`` times it).

References
----------
B.K.P. Horn, "Relative Orientation Revisited", 1990, App. C, eqs. (82)-(83)
(the Davidenko equation and Newton's method).
P. Breiding, S. Timme, "HomotopyContinuation.jl", ICMS 2018 (moving
orthogonal patches, Padé predictors); T. Timme, "Mixed precision path
tracking for polynomial homotopy continuation", Adv. Comput. Math. 47 (2021).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, fields
from enum import IntEnum

import numpy as np

from . import _core_ext as _core_baseline


def _select_core():
    """The build of the core for this CPU: AVX2 where the CPU has it, else the baseline.

    Both are compiled from the same sources with the same operations in the same
    order (no fused multiply-add contraction), so they give the same results to
    the last bit; ``RELORI_TRACKER_ISA=baseline`` in the environment forces the
    baseline build.
    """
    want = os.environ.get("RELORI_TRACKER_ISA", "auto").lower()
    if want in ("auto", "avx2") and _core_baseline.cpu_supports_avx2():
        try:
            from . import _core_ext_avx2
            return _core_ext_avx2
        except ImportError:     # not built for this platform
            pass
    return _core_baseline


_core_ext = _select_core()

__all__ = ["TrackerOptions", "TrackCode", "TrackState", "track", "track_waypoints", "refine",
           "aligned_basis", "PolynomialMap", "endpoint_report", "cheirality", "normalized_span", "FivePointPlan",
           "DEFAULT", "CONSERVATIVE", "FAST", "PREDICTORS", "default_threads", "track_adaptive",
           "AdaptiveState", "dd_arith", "DD_UNIT_ROUNDOFF", "cauchy_endgame_paths"]

PREDICTORS = {"pade": 0, "taylor3": 1, "taylor2": 2, "euler": 3}


@dataclass(frozen=True)
class TrackerOptions:
    """Settings of the path tracker.

    Step sizes are fractions of a segment (``tau`` in [0, 1]).  The defaults
    come from ``studies/tracker_tuning.py`` (steps per path and reliability
    over random five-point instances, scenes and random bilinear systems).

    Parameters
    ----------
    initial_step : float
        First step. Default 0.1.
    max_step : float
        Largest step. Default 1.
    min_step : float
        A path whose step falls below this ends with ``MIN_STEP_SIZE``.
        Default 1e-12.
    max_steps : int
        Accepted plus rejected steps per path and call before ``MAX_STEPS``.
        Default 2000.
    target_correction : float
        The step controller aims at a first Newton correction ``|d1|`` of this
        size. Default 3e-3.
    max_correction : float
        A larger first correction rejects the step (the prediction left the
        path's basin). Default 5e-2.
    max_contraction : float
        Largest ratio ``|d2| / |d1|`` of the chord correction to the Newton
        correction (a Newton contraction test). Default 0.01.
    newton_tol : float
        A chord correction below this passes the contraction test whatever
        ``|d1|`` (both are then at rounding level). Default 1e-11.
    growth : float
        Largest factor by which a step grows. Default 2.
    shrink : float
        Largest factor applied after a rejection. Default 0.5.
    min_shrink : float
        Smallest factor applied after any step. Default 0.3.
    safety : float
        Safety factor of the step-size formula. Default 0.9.
    predictor : {"pade", "taylor3", "taylor2", "euler"}
        Default ``"pade"``.
    """

    initial_step: float = 0.1
    max_step: float = 1.0
    min_step: float = 1e-12
    max_steps: int = 2000
    target_correction: float = 3e-3
    max_correction: float = 5e-2
    max_contraction: float = 0.01
    newton_tol: float = 1e-11
    growth: float = 2.0
    shrink: float = 0.5
    min_shrink: float = 0.3
    safety: float = 0.9
    predictor: str = "pade"

    def __post_init__(self):
        for name in ("initial_step", "max_step", "min_step", "target_correction", "max_correction",
                     "max_contraction", "newton_tol", "shrink", "min_shrink", "safety"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float, np.floating)) and np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number, got {v!r}")
        if not (isinstance(self.max_steps, (int, np.integer)) and self.max_steps >= 1):
            raise ValueError(f"max_steps must be a positive integer, got {self.max_steps!r}")
        if not self.growth >= 1:
            raise ValueError(f"growth must be >= 1, got {self.growth}")
        if not (self.min_shrink <= self.shrink < 1):
            raise ValueError(f"need min_shrink <= shrink < 1, got {self.min_shrink} and {self.shrink}")
        if self.predictor not in PREDICTORS:
            raise ValueError(f"predictor must be one of {sorted(PREDICTORS)}, got {self.predictor!r}")

    def _settings(self) -> "_core_ext.Settings":
        return self._settings_for(_core_ext)

    def _settings_for(self, core):
        s = _SETTINGS.get((self, core.isa))
        if s is None:
            s = core.Settings()
            for f in fields(self):
                v = getattr(self, f.name)
                if f.name == "predictor":
                    s.predictor = PREDICTORS[v]
                elif f.name == "max_contraction":
                    s.contraction = float(v)
                elif f.name == "max_steps":
                    s.max_steps = int(v)
                else:
                    setattr(s, f.name, float(v))
            if len(_SETTINGS) < 256:
                _SETTINGS[(self, core.isa)] = s
        return s


_SETTINGS: dict = {}    # converted options, per (frozen, hashable) TrackerOptions


# The presets, chosen by the rule of ``studies/tracker_tuning.py`` (stated before the run; 60
# settings on seven families, 13,010 reference-checked paths; studies/results/tracker_tuning.md).
#: The least first-pass cost with at most 1% first-pass failures on every family and no root
#: lacking after repair: no path error on the tuning instances (1 of 13,010 held out).
DEFAULT = TrackerOptions()
#: Uniformly tighter than DEFAULT at least 1.5x its cost, with zero path errors: for
#: re-tracking suspected jumps (about 3x DEFAULT's steps).
CONSERVATIVE = TrackerOptions(initial_step=0.01, max_step=0.05, max_steps=20000,
                              target_correction=1e-5, max_correction=1e-3, max_contraction=0.01,
                              growth=1.5)
#: The least total cost including repair that never lacked a root after repair: for families
#: whose checks catch every miss (the five-point solver's default; 0.94x DEFAULT's old steps).
FAST = TrackerOptions(target_correction=1e-2, max_correction=0.15, max_contraction=0.1, growth=3.0)


class TrackCode(IntEnum):
    """Return codes of :func:`track` (per path)."""

    TRACKING = _core_ext.TRACKING        #: not tracked (inactive)
    REACHED = _core_ext.REACHED          #: reached the end of the last segment
    MIN_STEP_SIZE = _core_ext.MIN_STEP_SIZE
    MAX_STEPS = _core_ext.MAX_STEPS
    FAILED = _core_ext.FAILED            #: non-finite values or a singular start Jacobian


@dataclass
class TrackState:
    """The outcome of a tracking call for every path (arrays of shape (N, P) unless noted).

    Attributes
    ----------
    x : ndarray (N, P, n)
        Last accepted point, every group scaled to unit norm (after the
        refinement, when asked for).
    code : ndarray of int
        A :class:`TrackCode`.
    segment : ndarray of int
        Index of the segment where the path stopped (the last one if it
        reached the end).
    tau : ndarray
        Position reached in that segment (1 at its end).
    t : ndarray of complex
        The value of ``t`` reached.
    accepted, rejected : ndarray of int
    step : ndarray
        Last step size.
    x_waypoints : ndarray (N, P, K + 1, n) or None
        The point at every waypoint reached (when kept).
    residual, condition, newton_step : ndarray or None
        Quality at the end of paths that reached it (when refined): largest
        ``|H_k|`` at the unit-norm representative, the Frobenius condition
        number of the Jacobian, the size of the last Newton correction; inf
        for the other paths.
    good : ndarray of bool (N, P) or None;  clean : ndarray of bool (N,) or None
        The verdict, when asked for (see :func:`track_waypoints`).
    stage : ndarray of uint8 (N, P) or None
        With a checkpoint (see :func:`track_waypoints`): 0 inactive, 1 ended before the
        checkpoint, 2 stopped there, 3 went on past it.
    """

    x: np.ndarray
    code: np.ndarray
    segment: np.ndarray
    tau: np.ndarray
    t: np.ndarray
    accepted: np.ndarray
    rejected: np.ndarray
    step: np.ndarray
    x_waypoints: np.ndarray = None
    residual: np.ndarray = None
    condition: np.ndarray = None
    newton_step: np.ndarray = None
    good: np.ndarray = None
    clean: np.ndarray = None
    stage: np.ndarray = None


def default_threads() -> int:
    """The number of cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _threads(threads) -> int:
    if threads is None:
        return default_threads()
    if not (isinstance(threads, (int, np.integer)) and threads >= 1):
        raise ValueError(f"threads must be a positive integer or None, got {threads!r}")
    return int(threads)


def compile_program(exponents, term_equation, n_equations, group_of):
    """The compiled structure (monomial tree, terms, Jacobian entries) of a homotopy.

    Parameters
    ----------
    exponents : ndarray of int (T, n)
    term_equation : ndarray of int (T,)
    n_equations : int
        Polynomial equations; the other ``n - n_equations`` rows are patches,
        one per group.
    group_of : ndarray of int (n,)
        Group of each working variable (all groups projective).
    """
    return _core_ext.Program(np.ascontiguousarray(exponents, dtype=np.int64),
                             np.ascontiguousarray(term_equation, dtype=np.int64), int(n_equations),
                             np.ascontiguousarray(group_of, dtype=np.int64))


def compile_linear_product_start(n, n_equations, n_draws, n_forms, draw, patch_col, group_start, combo,
                                 combo_term, term_equation, gather, n_roots, target_index, target_equation,
                                 start_index, n_merged):
    """The compiled per-solve arithmetic of a linear-product start (``homotopy/_core/start.cpp``).

    Its ``assemble(draws, target, gamma)`` turns one solve's ``n_draws`` standard normals, the
    target's term coefficients (complex, C-contiguous) and gamma into the patches ``A``
    (groups, n), the start roots ``X0`` (n_roots, n) and the homotopy's ``a``, ``b``, ``delta``
    (1, n_merged) and equation scale (1, n_equations); :func:`homotopy.start.linear_product_homotopy`
    says what each index array holds.  Every index is checked here once, ValueError when out of
    range.
    """
    i = lambda v: np.ascontiguousarray(v, dtype=np.int64)      # noqa: E731
    return _core_ext.LinearProductStart(int(n), int(n_equations), int(n_draws), int(n_forms), i(draw),
                                        i(patch_col), i(group_start), i(combo), i(combo_term), i(term_equation),
                                        i(gather), int(n_roots), i(target_index), i(target_equation),
                                        i(start_index), int(n_merged))


def _c(a, name="array"):
    try:
        return np.ascontiguousarray(a, dtype=np.complex128)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name} must be an array of numbers: {e}") from None


def _mask(active, shape, name="active"):
    if active is None:
        return np.ones(shape, dtype=np.uint8)
    a = np.asarray(active)
    if a.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {a.shape}")
    return np.ascontiguousarray(a.view(np.uint8) if a.dtype == bool else a.astype(bool).view(np.uint8))


def _start_points(x0, n, name="x0"):
    """A C-contiguous complex copy (the tracker writes into it) of points (N, P, n)."""
    try:
        x = np.array(x0, dtype=np.complex128, order="C", copy=True)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name} must be an array of numbers: {e}") from None
    if x.ndim != 3 or x.shape[-1] != n:
        raise ValueError(f"{name} must have shape (N, P, {n}), got {x.shape}")
    return x


def _instance_points(h, x0):
    """:func:`_start_points` for the homotopy ``h``, checked to have one instance or one per row."""
    x = _start_points(x0, h.n)
    if h.n_instances not in (1, x.shape[0]):
        raise ValueError(f"x0: the homotopy has {h.n_instances} instances, x0 has {x.shape[0]}")
    return x


def _points(x0, n, name="x0"):
    x0 = _c(x0, name)
    if x0.ndim != 3 or x0.shape[-1] != n:
        raise ValueError(f"x0 must have shape (N, P, {n}), got {x0.shape}")
    return x0


def track_waypoints(homotopy, x0, waypoints, options: TrackerOptions = DEFAULT, *, active=None,
                    refine_iterations: int = None, quality=None, keep_waypoints: bool = False,
                    verdict=None, image=None, threads=None, checkpoint=None) -> TrackState:
    """Track paths along the straight segments between waypoints of ``t``.

    Parameters
    ----------
    homotopy : StraightLineHomotopy
        Provides ``program``, ``a`` and ``delta`` (coefficients
        ``c(t) = a + t delta`` per instance).
    x0 : ndarray of complex, shape (N, P, n)
        Points on the paths at ``waypoints[..., 0]`` (any scaling).
    waypoints : array_like of complex, shape (K + 1,) or (N, P, K + 1)
        ``t`` at the ends of the K segments.
    options : TrackerOptions
    active : ndarray of bool (N, P), optional
        Paths to track; the others keep ``x0`` and code ``TRACKING``.
    refine_iterations : int, optional
        Largest number of Newton iterations at the last waypoint for paths
        that reach it (stopping early as in :func:`refine`), followed by the
        quality report (residual, condition, last Newton step); ``0`` gives
        the quality alone, ``None`` neither.
    quality : ndarray (N or 1, T), optional
        Coefficients at which the quality is measured instead of ``c(t_K)``
        (the same roots written in other equations, e.g. the user's own).
    keep_waypoints : bool
        Return the point at every waypoint.
    verdict : (residual_tol, singular_condition, duplicate_tol), optional
        Also judge the ends (needs ``refine_iterations``): a path is *good*
        when it reached a refined non-singular root (residual and condition
        within the thresholds, last Newton step within ``max(1e-11, 64 eps
        cond)``), an instance *clean* when every path is good and no two
        endpoints coincide, images included (projective distance below the
        larger of ``max(duplicate_tol, 64 eps cond)``).
    image : array_like of int (n,), optional
        With ``verdict``: a coordinate permutation (a symmetry of the
        homotopy); the images ``x[image]`` of the endpoints take part in the
        coincidence test.
    threads : int, optional
        Worker threads (default: every core of this process).
    checkpoint : (K, groups, thresholds), optional
        Stop each path at waypoint ``K`` (``3 <= K`` and at least one segment after it) and let it go
        on only where the homogenising coordinates show no sign of divergence: with ``m_c`` the
        measure ``min_g |x_h| / ||x_g||`` over the affine groups at waypoint ``c``, every ratio
        ``m_{c+1} / m_c`` for ``c = K - 3 .. K - 1`` above ``thresholds[0]`` and ``m_K`` above
        ``thresholds[1]`` (:func:`homotopy.endgame.clearly_finite`, path by path).  ``groups``:
        int array holding, per affine group, its homogenising coordinate, its size and its
        coordinates.  The rest of a path is then tracked as a second call from its point at
        ``t_K`` would track it (refinement, quality and verdict at the end); the points are kept
        (``keep_waypoints``), the last column at the point where each path ended, and
        :attr:`TrackState.stage` says which paths went on.

    Returns
    -------
    TrackState

    Examples
    --------
    >>> import numpy as np
    >>> from homotopy import parse_system
    >>> from homotopy.start import total_degree_homotopy
    >>> ws, h, X0 = total_degree_homotopy(parse_system("x^2 - 2", "x"), np.random.default_rng(0))
    >>> st = track_waypoints(h, X0, [1.0, 0.0], refine_iterations=3)
    >>> x = np.sort(ws.to_original(st.x[0])[:, 0].real)
    >>> bool((st.code == TrackCode.REACHED).all()), bool(np.allclose(x, [-2 ** 0.5, 2 ** 0.5], rtol=1e-14))
    (True, True)
    """
    h = homotopy
    x = _instance_points(h, x0)
    N, P, n = x.shape
    w = waypoints if type(waypoints) is np.ndarray and waypoints.dtype == np.complex128 and \
        waypoints.flags.c_contiguous else _c(waypoints, "waypoints")
    if w.ndim != 1 and w.shape[:2] != (N, P):
        try:
            w = _c(np.broadcast_to(w, (N, P) + w.shape[-1:]))
        except ValueError:
            raise ValueError(f"waypoints must have shape (K + 1,) or ({N}, {P}, K + 1), got {w.shape}") from None
    if w.shape[-1] < 2:
        raise ValueError(f"waypoints: need at least two values of t (one segment), got {w.shape[-1]}")
    q = None if quality is None else _c(quality, "quality")
    it = -1 if refine_iterations is None else int(refine_iterations)
    xw = np.empty((N, P, w.shape[-1], n) if keep_waypoints else (0,), dtype=np.complex128)
    ints = np.empty((N, P, 4), dtype=np.int32)       # every entry written by the core
    floats = np.empty((N, P, 7))
    if verdict is not None:
        v = np.asarray(verdict, dtype=np.float64)
        good, clean = np.zeros((N, P), dtype=np.uint8), np.zeros(N, dtype=np.uint8)
        img = _NO_IMAGE if image is None else np.ascontiguousarray(image, dtype=np.int64)
    else:
        v, good, clean, img = _NO_VERDICT, _NO_FLAGS, _NO_FLAGS, _NO_IMAGE
    mask = _ALL if active is None else _mask(active, (N, P))
    if checkpoint is None:
        stage = None
        _core_ext.track(h.program, h.a, h.delta, x, w, mask, options._settings(), it, q,
                        xw, ints, floats, v, img, good, clean, _threads(threads))
    else:
        K, groups, thr = checkpoint
        if not keep_waypoints:
            raise ValueError("checkpoint: needs keep_waypoints=True")
        stage = np.empty((N, P), dtype=np.uint8)
        _core_ext.track_checkpoint(h.program, h.a, h.delta, x, w, mask, options._settings(), it, q,
                                   xw, ints, floats, v, img, good, clean, _threads(threads), int(K),
                                   np.ascontiguousarray(groups, dtype=np.int64),
                                   np.ascontiguousarray(thr, dtype=np.float64), stage)
    refined = refine_iterations is not None
    return TrackState(x=x, code=ints[..., 0], segment=ints[..., 1], tau=floats[..., 0],
                      t=floats[..., 2:4].view(np.complex128)[..., 0], accepted=ints[..., 2], rejected=ints[..., 3],
                      step=floats[..., 1], x_waypoints=xw if keep_waypoints else None,
                      residual=floats[..., 4] if refined else None,
                      condition=floats[..., 5] if refined else None,
                      newton_step=floats[..., 6] if refined else None,
                      good=good.view(bool) if verdict is not None else None,
                      clean=clean.view(bool) if verdict is not None else None, stage=stage)


_ALL = np.empty((0, 0), dtype=np.uint8)     # every path active
_NO_VERDICT = np.empty(0)
_NO_FLAGS = np.empty(0, dtype=np.uint8)
_NO_IMAGE = np.empty(0, dtype=np.int64)


def track(homotopy, x0, t0, t1, options: TrackerOptions = DEFAULT, *, active=None,
          threads=None) -> TrackState:
    """Track paths of ``H(x, t) = 0`` along straight segments from ``t0`` to ``t1``.

    Parameters
    ----------
    homotopy : StraightLineHomotopy
    x0 : ndarray of complex, shape (N, P, n)
    t0, t1 : complex or ndarray of shape (N, P)
        Segment ends, per path.
    options : TrackerOptions
    active : ndarray of bool (N, P), optional
    threads : int, optional

    Returns
    -------
    TrackState

    Examples
    --------
    Follow the root of ``x^2 - (1 + 3t)`` (homogenised, one projective group)
    from ``t = 1`` (``x = 2``) to ``t = 0`` (``x = 1``):

    >>> import numpy as np
    >>> from homotopy import PolynomialSystem, VariableGroup, StraightLineHomotopy, track
    >>> F = PolynomialSystem([[[2, 0], [0, 2]]], [[1.0, -1.0]], groups=[VariableGroup((0, 1), True)])
    >>> G = PolynomialSystem([[[2, 0], [0, 2]]], [[1.0, -4.0]], groups=[VariableGroup((0, 1), True)])
    >>> h = StraightLineHomotopy(F, G, F.coefficients(), G.coefficients(), gamma=1.0)
    >>> st = track(h, np.array([[[2.0, 1.0]]]), 1.0, 0.0)
    >>> TrackCode(int(st.code[0, 0])).name, round(complex(st.x[0, 0, 0] / st.x[0, 0, 1]).real, 8)
    ('REACHED', 1.0)
    """
    x0 = _points(x0, homotopy.n)
    N, P, _ = x0.shape
    t0 = np.broadcast_to(np.asarray(t0, dtype=np.complex128), (N, P))
    t1 = np.broadcast_to(np.asarray(t1, dtype=np.complex128), (N, P))
    return track_waypoints(homotopy, x0, np.stack([t0, t1], axis=-1), options, active=active,
                           threads=threads)


def cauchy_endgame_paths(homotopy, x0, radius, patches, options: TrackerOptions = DEFAULT, *, active=None,
                         samples_per_loop: int = 12, max_winding: int = 16, max_rounds: int = 10,
                         ratio: float = 0.25, tol: float = 1e-9, threads=None, adaptive: bool = False,
                         principal: bool = False):
    """The Cauchy endgame of paths, each whole in the compiled core.

    Per path (GIL released, paths spread over threads, each path's result
    independent of the others): rounds at radii ``r, r ratio, ...``; in each,
    loops around ``|t| = r`` through the ``samples_per_loop + 1`` points
    ``r exp(2 pi i k / K)`` until the loop closes (winding number = number of
    loops), the samples taken in the affine chart of ``patches`` and averaged
    (the trapezoid rule for Cauchy's integral); converged when two successive
    estimates agree to ``tol``; else a move along the real axis to
    ``r ratio``.  See :func:`homotopy.endgame.cauchy_endgame` for the method.

    Parameters
    ----------
    homotopy : StraightLineHomotopy
    x0 : ndarray (N, P, n)
        Points on the paths at ``t = radius``.
    radius : float or ndarray (N, P)
        Where each path's endgame starts (real, positive).
    patches : ndarray of complex (N or 1, n_groups, n)
        The chart: group ``g`` of a sample is scaled so that
        ``sum_j patches[., g, j] x_j = 1``.
    options : TrackerOptions
    active : ndarray of bool (N, P), optional
    samples_per_loop, max_winding, max_rounds, ratio, tol
        As in :class:`homotopy.endgame.EndgameOptions`.
    threads : int, optional
    adaptive : bool
        A loop (chord by chord) or move that the double-precision tracker fails is tracked
        again in double-double by the adaptive precision tracker of :func:`track_adaptive`
        before the path stops.
    principal : bool
        Also return the principal part of each path's last round whose loops closed.

    Returns
    -------
    x : ndarray (N, P, n)
        Limit estimates in the chart (the chart of ``x0`` where no loop closed).
    winding, steps : ndarray of int64 (N, P)
    converged : ndarray of bool (N, P)
    accuracy, radius : ndarray (N, P)
        Relative difference of the last two estimates (inf without two); last radius used.
    principal : ndarray (N, P), only with ``principal=True``
        ``max(|a_-1| rho**-1, |a_-2| rho**-2) / (1 + ||x||)`` of the Laurent series
        ``sum_k a_k s**k``, ``s = t**(1/c)``, of the samples on the circle ``|s| = rho``
        (``rho = r**(1/c)``), by the trapezoid rule (inf where no loop closed): the limit of a
        cycle is analytic in ``s``, so only the samples' errors give a principal part; loops that
        enclose other branch points of a cluster of roots give one the size of the cluster.

    References
    ----------
    A.P. Morgan, A.J. Sommese, C.W. Wampler, "Computing singular solutions to
    nonlinear analytic systems", Numer. Math. 58 (1991), eq. (2.3) (the
    limit as the mean of ``x`` over ``c`` loops).
    """
    h = homotopy
    x0 = _points(x0, h.n, "x0")
    N, P, n = x0.shape
    if h.n_instances not in (1, N):
        raise ValueError(f"x0: the homotopy has {h.n_instances} instances, x0 has {N}")
    r = np.ascontiguousarray(np.broadcast_to(np.asarray(radius, dtype=np.float64), (N, P)))
    if not (np.isfinite(r) & (r > 0)).all():
        raise ValueError("radius must be positive and finite")
    A = _c(patches, "patches")
    G = h.program.n_groups
    if A.ndim != 3 or A.shape[0] not in (1, N) or A.shape[1:] != (G, n):
        raise ValueError(f"patches must have shape (N or 1, {G}, {n}), got {A.shape}")
    for name, v, lo in (("samples_per_loop", samples_per_loop, 1), ("max_winding", max_winding, 0),
                        ("max_rounds", max_rounds, 0)):
        if not (isinstance(v, (int, np.integer)) and v >= lo):
            raise ValueError(f"{name} must be an integer >= {lo}, got {v!r}")
    if not (0 < ratio < 1):
        raise ValueError(f"ratio must be in (0, 1), got {ratio!r}")
    if not (tol > 0):
        raise ValueError(f"tol must be positive, got {tol!r}")
    x = np.empty((N, P, n), dtype=np.complex128)
    winding, steps = np.empty((N, P), dtype=np.int64), np.empty((N, P), dtype=np.int64)
    converged = np.empty((N, P), dtype=np.uint8)
    accuracy, rad, pp = np.empty((N, P)), np.empty((N, P)), np.empty((N, P))
    _core_ext.cauchy_endgame(h.program, h.a, h.delta, A, x0, _mask(active, (N, P)), r, options._settings(),
                             int(samples_per_loop), int(max_winding), int(max_rounds), float(ratio), float(tol),
                             x, winding, steps, converged, accuracy, rad, pp, _threads(threads), bool(adaptive))
    out = (x, winding, steps, converged.view(bool), accuracy, rad)
    return out + (pp,) if principal else out


def refine(homotopy, x, t=0.0, *, iterations: int = 3, mask=None, quality=None, threads=None,
           tol: float = 1e-13, contraction: float = 0.25):
    """Newton's method at fixed ``t`` and the quality of the result.

    Parameters
    ----------
    homotopy : StraightLineHomotopy
    x : ndarray (N, P, n)
    t : complex
    iterations : int
        Largest number of Newton iterations (a fresh Jacobian each; stops
        early when a correction is below ``tol`` or, from the second on, exceeds
        ``contraction`` times the one before); 0 for the quality alone.
    mask : ndarray of bool (N, P), optional
    quality : ndarray (N or 1, T), optional
        Coefficients for the quality report instead of ``c(t)``.
    threads : int, optional
    tol : float, default 1e-13
        Newton stops once a correction (in the norm of the unit-norm point) is below this.
    contraction : float, default 0.25
        Newton stops once a correction is not below ``contraction`` times the one before:
        with 0.25, where it no longer converges quadratically (the rounding floor, or a
        multiple root); with ``inf``, only ``tol`` and ``iterations`` end it (Newton's linear
        approach to a cluster of roots is followed through).

    Returns
    -------
    x, residual, condition, newton_step : ndarrays
        Refined points (unit norm per group); residual, Frobenius condition
        number and last Newton correction per path (inf where masked out or
        not finite).
    """
    h = homotopy
    if not (isinstance(contraction, (int, float, np.floating, np.integer)) and contraction > 0):
        raise ValueError(f"contraction must be a positive number (or inf), got {contraction!r}")
    x = _start_points(x, h.n, "x")
    N, P, _ = x.shape
    c = _c(h.a + complex(t) * h.delta)
    q = None if quality is None else _c(quality, "quality")
    floats = np.full((N, P, 3), np.inf)
    _core_ext.refine(h.program, c, x, _mask(mask, (N, P), "mask"), int(iterations), q, float(tol),
                     float(contraction), floats, _threads(threads))
    return x, floats[..., 0], floats[..., 1], floats[..., 2]


def evaluate(homotopy, x, t):
    """``H``, ``dH/dx`` and ``dH/dt`` with the homotopy's fixed patches (see StraightLineHomotopy)."""
    h = homotopy
    x = _points(x, h.n, "x")
    t = _c(np.broadcast_to(np.asarray(t, dtype=np.complex128), x.shape[:2]))
    return _core_ext.evaluate(h.program, h.a, h.delta, x, t, _c(h.patch_vector))


_GROUP_PROGRAMS: dict = {}


def _group_program(group_of):
    """A program without terms: just the variable groups (for projective distances)."""
    g = np.asarray(group_of, dtype=np.int64)
    key = g.tobytes()
    p = _GROUP_PROGRAMS.get(key)
    if p is None:
        n = len(g)
        G = int(g.max()) + 1
        p = compile_program(np.zeros((0, n), dtype=np.int64), np.zeros(0, dtype=np.int64), n - G, g)
        if len(_GROUP_PROGRAMS) < 256:
            _GROUP_PROGRAMS[key] = p
    return p


def coincidences(points, group_of, mask, tol):
    """Clusters of coinciding points of a product of projective spaces.

    The distance of two points is the largest over the groups of
    ``min_phi |y_g / |y_g| - e^{i phi} x_g / |x_g||``, computed without the
    cancellation of ``sqrt(1 - |<x, y>|^2)`` (which cannot resolve distances
    below about 1e-8).

    Parameters
    ----------
    points : ndarray (N, P, n)
    group_of : ndarray of int (n,)
    mask : ndarray of bool (N, P)
        Points that take part.
    tol : float or ndarray (N, P)
        Two points coincide when their distance is below the larger of their tolerances.

    Returns
    -------
    labels : ndarray of int (N, P)
        -1 for points that coincide with no other, else the smallest index
        of a point they coincide with (or their own).
    nearest : ndarray (N, P)
        Distance to the nearest other point taking part.
    """
    X = _c(points, "points")
    if X.ndim != 3:
        raise ValueError(f"points must have shape (N, P, n), got {X.shape}")
    N, P, _ = X.shape
    tol = np.asarray(tol, dtype=np.float64)
    if tol.shape != (N, P):
        tol = np.full((N, P), tol)
    labels = np.empty((N, P), dtype=np.int64)
    nearest = np.empty((N, P))
    _core_ext.coincidences(_group_program(group_of), X, _mask(mask, (N, P), "mask"), np.ascontiguousarray(tol),
                           labels, nearest)
    return labels, nearest


def aligned_basis(vectors, reference):
    """Orthonormal bases of spans, rotated as close as possible to a reference basis.

    For a family whose equations may be replaced by any basis of their span
    (the roots do not change), a parameter homotopy tracks best between
    orthonormal bases that are as close as possible: for each instance, an
    orthonormal basis ``Q`` of ``span(vectors[i])`` (modified Gram-Schmidt,
    twice) times the unitary ``W`` minimising ``||Q W - reference||_F``
    (orthogonal Procrustes: the unitary polar factor of ``Q^H reference``, by
    the scaled Newton iteration).

    Parameters
    ----------
    vectors : array_like (N, k, m)
        k vectors of length m per instance (real or complex).
    reference : array_like (m, k)
        A basis with orthonormal columns.

    Returns
    -------
    basis : ndarray of complex (N, m, k)
        Orthonormal columns spanning the same space as ``vectors[i]``.
    ok : ndarray of bool (N,)
        False where the vectors are numerically dependent (relative residual
        below 1e-14) or the rotation did not converge; ``basis`` is then the
        unrotated orthonormal basis.

    Examples
    --------
    >>> import numpy as np
    >>> V = np.array([[[1.0, 1.0, 0.0], [0.0, 1.0, 1.0]]])
    >>> B0 = np.eye(3)[:, :2]
    >>> B, ok = aligned_basis(V, B0)
    >>> bool(ok[0]), bool(np.allclose(B[0].conj().T @ B[0], np.eye(2)))
    (True, True)
    """
    V = _c(vectors)
    R = _c(reference)
    if V.ndim != 3 or R.shape != (V.shape[2], V.shape[1]):
        raise ValueError(f"vectors must be (N, k, m) and reference (m, k), got {V.shape} and {R.shape}")
    out = np.empty((V.shape[0], V.shape[2], V.shape[1]), dtype=np.complex128)
    ok = np.empty(V.shape[0], dtype=np.uint8)
    _core_ext.aligned_basis(V, R, out, ok)
    return out, ok.astype(bool)


class PolynomialMap:
    """A polynomial system compiled for fast evaluation at many points (any number of equations).

    Parameters
    ----------
    system : PolynomialSystem
        The polynomials (equations) to evaluate; groups are ignored.

    Examples
    --------
    >>> import numpy as np
    >>> from homotopy import PolynomialSystem
    >>> f = PolynomialSystem([[[2, 0], [0, 1]], [[1, 1]], [[0, 0]]], [[1.0, 2.0], [3.0], [-1.0]])
    >>> PolynomialMap(f)(np.array([[[2.0, 1.0]]])).real      # x^2 + 2y, 3xy, -1 at (2, 1)
    array([[[ 6.,  6., -1.]]])
    """

    def __init__(self, system):
        self._order = np.argsort(system.term_equation, kind="stable")
        self.n_variables = system.n_variables
        self.n_equations = system.n_equations
        self.program = _core_ext.Program(np.ascontiguousarray(system.term_exponents[self._order]),
                                         np.ascontiguousarray(system.term_equation[self._order]),
                                         self.n_equations, None)
        self._coefficients = _c(system.term_coefficients[self._order][None])

    def coefficients(self, term_coefficients):
        """The map's own coefficient layout of per-instance term coefficients (..., T)."""
        return _c(np.asarray(term_coefficients)[..., self._order])

    def __call__(self, x, coefficients=None):
        """Values (N, P, m) at points x (N, P, n); coefficients (N or 1, T) in the map's layout."""
        x = _points(x, self.n_variables, "x")
        c = self._coefficients if coefficients is None else _c(coefficients, "coefficients")
        out = np.empty(x.shape[:2] + (self.n_equations,), dtype=np.complex128)
        _core_ext.evaluate_values(self.program, c, x, out)
        return out


_NO_MAP: dict = {}


def endpoint_report(x, group_of, tol, observables=None, coefficients=None, image=None, threads=None):
    """Canonical representatives, realness and observables of points of a product of projective spaces.

    Every group of every point (and of its image under the coordinate
    permutation ``image``, appended as ``P`` more points) is scaled so that
    ``v . v = 1`` (the bilinear form; by the Hermitian norm where
    ``v . v`` nearly vanishes); its *realness* is the largest ``|Im v| / |v|``
    over the groups.  A point whose realness is below its tolerance becomes
    its real part, each group of unit norm with its first coordinate larger
    than 1e-12 in magnitude positive (a canonical real representative).  The
    observables are evaluated at the point so chosen.

    Parameters
    ----------
    x : ndarray (N, P, n)
    group_of : ndarray of int (n,)
    tol : ndarray (N, P') with P' = P, or 2P with an image
        Realness below which a point counts as real (negative: never).
    observables : PolynomialMap, optional
    coefficients : ndarray (N or 1, T), optional
        The map's coefficients (default its own).
    image : ndarray of int (n,), optional
    threads : int, optional
        Worker threads for many points (default: every core of the process).

    Returns
    -------
    z : ndarray (N, P', n), realness : ndarray (N, P'), is_real : ndarray of bool (N, P'),
    values : ndarray (N, P', m) (m = 0 without observables)
    """
    X = _c(x, "x")
    N, P, n = X.shape
    P2 = 2 * P if image is not None else P
    if observables is None:
        prog = _NO_MAP.get(n)
        if prog is None:
            prog = _NO_MAP[n] = _core_ext.Program(np.zeros((0, n), dtype=np.int64), np.zeros(0, dtype=np.int64),
                                                  0, None)
        c = np.zeros((1, 0), dtype=np.complex128)
        m = 0
    else:
        prog, m = observables.program, observables.n_equations
        c = observables._coefficients if coefficients is None else _c(coefficients, "coefficients")
    z = np.empty((N, P2, n), dtype=np.complex128)
    realness = np.empty((N, P2))
    real = np.empty((N, P2), dtype=np.uint8)
    values = np.empty((N, P2, m), dtype=np.complex128)
    img = np.empty(0, dtype=np.int64) if image is None else np.ascontiguousarray(image, dtype=np.int64)
    tol = np.asarray(tol, dtype=np.float64)
    if tol.shape != (N, P2):
        tol = np.broadcast_to(tol, (N, P2))
    _core_ext.report(X, img, np.ascontiguousarray(group_of, dtype=np.int64), np.ascontiguousarray(tol), prog, c,
                     z, realness, real, values, 1 if N * P2 < 512 else _threads(threads))
    return z, realness, real.view(bool), values


def cheirality(observables, z, is_real, left, right):
    """Positivity, sign conventions and essential matrices of relative-orientation endpoints.

    The compiled half of :func:`relori.fivepoint`'s classification (here
    because this module is the one door of the compiled core).  For every
    real endpoint with rotation ``R`` and baseline ``b`` (the real parts of
    ``observables[..., 0:9]`` and ``[..., 9:12]``) and every ray pair
    ``(l, r)`` the signs of the distances ``alpha = (b . l') - (b . r)(r . l')``
    and ``beta = (b . l')(r . l') - (b . r)`` with ``l' = R l`` are counted;
    both are odd in ``b``, so where most are negative the baseline and the
    point's second group ``d`` are negated (in place).  The endpoint is
    *positive* when all ``2k`` distances share one sign.  Every endpoint gets
    ``E = -[b]x R / sqrt(2)``; a real one's takes the sign that makes its
    first entry of at least half the largest magnitude positive.

    Parameters
    ----------
    observables : ndarray of complex (N, P, 12), C-contiguous
        R (row-major) and b per endpoint; b is changed in place.
    z : ndarray of complex (N, P, 8), C-contiguous
        The points ``(q, d)``; ``d`` is negated in place with ``b``.
    is_real : ndarray of bool (N, P)
    left, right : ndarray (N, k, 3)
        Unit rays of each instance.

    Returns
    -------
    E : ndarray of complex (N, P, 3, 3)
    positive : ndarray of bool (N, P)

    References
    ----------
    B.K.P. Horn, "Relative orientation", IJCV 4 (1990), (2)-(5) (the
    distances along the rays) and §9.1; Horn, "Relative orientation
    revisited", JOSA A 8 (1991), (10) (``b = d q*``).
    """
    N, P = is_real.shape
    E = np.empty((N, P, 3, 3), dtype=np.complex128)
    positive = np.empty((N, P), dtype=np.uint8)
    _core_ext.cheirality(observables, z, is_real.view(np.uint8), np.ascontiguousarray(left, dtype=np.float64),
                         np.ascontiguousarray(right, dtype=np.float64), E.reshape(N, P, 9), positive)
    return E, positive.view(bool)


def normalized_span(p, S, reference, tail, extra):
    """Unit-norm linear equations and an aligned orthonormal basis of their span, per instance.

    The compiled set-up of a parameter homotopy whose ``k`` equations may be
    replaced by any basis of their span (relori's five-point family): the
    coefficient vector of equation ``e`` of instance ``i`` is
    ``M_ie = p[i, e] @ S``, scaled to unit 2-norm; the basis is
    :func:`aligned_basis` of the ``M_i`` onto ``reference``.

    Parameters
    ----------
    p : ndarray (N, k * r)
        Each instance's ``k`` parameter vectors of length ``r``.
    S : ndarray (r, m)
        The linear map from parameters to an equation's coefficients.
    reference : ndarray of complex (m, k)
        Orthonormal columns: the start instance's basis.
    tail : complex
        Value of the ``extra`` coefficients appended to every row (those of
        equations outside the span).
    extra : int

    Returns
    -------
    quality, basis : ndarray of complex (N, k * m + extra)
        The unit-norm equations and the aligned basis (column ``e`` of the
        basis as equation ``e``), each followed by the ``extra`` tail values.
    ok : ndarray of bool (N,)
        Whether the equations were independent (see :func:`aligned_basis`).
    """
    p = np.ascontiguousarray(p, dtype=np.float64)
    S = np.ascontiguousarray(S, dtype=np.float64)
    R = _c(reference)
    N = p.shape[0]
    width = R.shape[0] * R.shape[1] + int(extra)
    quality = np.empty((N, width), dtype=np.complex128)
    basis = np.empty((N, width), dtype=np.complex128)
    ok = np.empty(N, dtype=np.uint8)
    _core_ext.normalized_span(p, S, R, float(tail), quality, basis, ok)
    return quality, basis, ok.view(bool)

@dataclass
class FivePointPass:
    """The outcome of :meth:`FivePointPlan.run` (arrays with leading axes (N, P) or (N, 2P))."""

    x: np.ndarray            #: (N, P, 8) end points, unit norm per group
    code: np.ndarray         #: (N, P) TrackCode
    accepted: np.ndarray     #: (N, P)
    rejected: np.ndarray     #: (N, P)
    residual: np.ndarray     #: (N, P) on the unit-norm equations
    condition: np.ndarray    #: (N, P)
    clean: np.ndarray        #: (N,) every path good, no two ends (images included) coincide
    z: np.ndarray            #: (N, 2P, 8) the report's representatives (clean instances only)
    is_real: np.ndarray      #: (N, 2P)
    observables: np.ndarray  #: (N, 2P, m)
    E: np.ndarray            #: (N, 2P, 3, 3)
    positive: np.ndarray     #: (N, 2P)
    seconds: np.ndarray      #: (3,) wall time of the set-up, the tracking and the report


class FivePointPlan:
    """The first pass of relori's five-point parameter homotopy in one compiled call per batch.

    What every call shares is held by the compiled plan; :meth:`run` does, per
    instance, the set-up of :func:`normalized_span` from the parameters
    ``left[e] right[e]^T`` (the target ``a``; ``delta = start - a``), tracks
    the paths from ``x0`` along ``t = 1 -> 0`` with refinement, quality on
    the unit-norm equations and the verdict of :func:`track_waypoints`
    (``image`` the swap symmetry), and, for the instances found clean, the
    :func:`endpoint_report` of the ends and their images (realness tolerance
    ``max(cond, 1e8) * real_tol * 1e-8``) and their :func:`cheirality`: the
    same numbers as those calls one after another, without the Python between
    them.  The instances not clean are for the caller to take the long way.

    Parameters
    ----------
    program : the homotopy's compiled program (``StraightLineHomotopy.program``)
    S, reference, tail
        As in :func:`normalized_span` (``extra``: the program's remaining terms).
    start_coefficients : ndarray of complex (1, T)
    x0 : ndarray of complex (P, n)
        Start roots (one of each swap pair).
    options : TrackerOptions
        The first pass's tracker (:func:`homotopy.solve.first_pass_tracker` resolves a
        ``SolverOptions.tracker`` of None).
    refine_iterations : int
    verdict : (residual_tol, singular_condition, duplicate_tol)
    image : ndarray of int (n,)
    group_of : ndarray of int (n,)
    observables : PolynomialMap
    real_tol : float
    """

    def __init__(self, program, S, reference, tail, start_coefficients, x0, options: TrackerOptions,
                 refine_iterations, verdict, image, group_of, observables, real_tol):
        self._plan = _core_ext.FivePointPlan(
            program, np.ascontiguousarray(S, dtype=np.float64), _c(reference), float(tail), _c(start_coefficients),
            _c(x0, "x0"), options._settings(), int(refine_iterations),
            np.asarray(verdict, dtype=np.float64),
            np.ascontiguousarray(image, dtype=np.int64), np.ascontiguousarray(group_of, dtype=np.int64),
            observables.program, observables._coefficients, float(real_tol))

    def run(self, left, right, threads=None) -> FivePointPass:
        """The pass on unit rays ``left``, ``right`` (N, k, 3)."""
        x, ints, floats, clean, z, real, values, E, positive, seconds = self._plan.run(
            np.ascontiguousarray(left, dtype=np.float64), np.ascontiguousarray(right, dtype=np.float64),
            _threads(threads))
        return FivePointPass(x=x, code=ints[..., 0], accepted=ints[..., 2], rejected=ints[..., 3],
                             residual=floats[..., 4], condition=floats[..., 5], clean=clean.view(bool), z=z,
                             is_real=real.view(bool), observables=values, E=E, positive=positive.view(bool),
                             seconds=seconds)


# ----------------------------------------------------------------------------- adaptive precision
#: Unit roundoff of the double-double arithmetic of the core (a bound on the relative error
#: of one operation, a small multiple of 2^-106: Hida, Li and Bailey 2001).
DD_UNIT_ROUNDOFF = 2.0 ** -104


@dataclass
class AdaptiveState:
    """The outcome of :func:`track_adaptive` for every path (arrays (N, P) unless noted).

    Attributes
    ----------
    x, x_lo : ndarray (N, P, n)
        End point as a double-double: ``x + x_lo`` (each group of unit norm); ``x`` alone
        is its nearest double.
    code : ndarray of int
        A :class:`TrackCode`.
    accepted, rejected : ndarray of int
        Steps in both precisions together.
    high_steps : ndarray of int
        Steps (accepted or rejected) taken in double-double.
    bits : ndarray of int
        Precision at the end: 53 (double) or 106 (double-double).
    t_switch : ndarray of complex
        Where the path switched to double-double (NaN where it never did).
    tau : ndarray
        Position reached in the last segment (1 at its end).
    residual, condition, newton_step : ndarray
        At the refined end point (inf for paths that did not reach it): largest
        ``|H_k|``, the Frobenius condition number, the last Newton correction.
    eval_error : ndarray
        ``u Psi``: the bound on the rounding error of the evaluation of ``H`` at the end
        point in the precision of the end (``u`` its unit roundoff).
    inverse_norm : ndarray
        ``||J^-1||_F`` at the end point.
    """

    x: np.ndarray
    x_lo: np.ndarray
    code: np.ndarray
    accepted: np.ndarray
    rejected: np.ndarray
    high_steps: np.ndarray
    bits: np.ndarray
    t_switch: np.ndarray
    tau: np.ndarray
    residual: np.ndarray
    condition: np.ndarray
    newton_step: np.ndarray
    eval_error: np.ndarray
    inverse_norm: np.ndarray

    @property
    def accuracy(self) -> np.ndarray:
        """``||J^-1||_F (u Psi)``: the forward error the end point's precision allows (AMP criterion C);
        inf where it is not known (a singular Jacobian at an exact evaluation: inf times 0)."""
        with np.errstate(invalid="ignore"):
            a = self.inverse_norm * self.eval_error
        return np.where(np.isnan(a), np.inf, a)


def _dd_parts(c, N, T, name):
    """(hi, lo) C-contiguous complex arrays (N or 1, T) from an array or a pair of arrays."""
    hi, lo = (c, None) if not isinstance(c, tuple) else c
    hi = _c(np.atleast_2d(hi), name)
    lo = np.zeros_like(hi) if lo is None else _c(np.atleast_2d(lo), name)
    if hi.shape != lo.shape or hi.ndim != 2 or hi.shape[1] != T or hi.shape[0] not in (1, N):
        raise ValueError(f"{name} must have shape (N or 1, {T}) (high and low parts alike), "
                         f"got {hi.shape} and {lo.shape}")
    return hi, lo


def track_adaptive(homotopy, x0, waypoints=(1.0, 0.0), options: TrackerOptions = DEFAULT, *,
                   coefficients=None, x0_lo=None, active=None, start_high: bool = False,
                   track: bool = True, final_tol: float = 1e-11, sigma1: float = 1.0, sigma2: float = 1.0,
                   refine_iterations: int = 8, threads=None, mixed: bool = False) -> AdaptiveState:
    """Track paths with adaptive precision: double, and double-double where it is not enough.

    One path at a time in the compiled core (GIL released, paths spread over
    threads), the algorithm of :func:`track_waypoints` written once for both
    precisions (Taylor predictor of order 3 with Padé (2, 1), Newton and chord
    corrections, moving orthogonal patches; here with a fresh Jacobian for the
    Taylor coefficients).  At every corrector point, with ``u`` the unit
    roundoff of the precision of the moment, the AMP criteria

    * A: ``n u ||J^-1|| (||J|| + Psi) 10^sigma1 < 1`` (the linear solves keep digits),
    * B: ``u ||J^-1|| Psi 10^sigma2 <= newton_tol`` (the corrections are resolved),

    are checked, where ``Psi = max_k (D + 2 + t_k) sum |c| |x^e|`` over the
    terms of row ``k`` bounds the evaluation error of ``H`` relative to ``u``;
    a path in double switches to double-double for good when one fails, and
    also when its step size falls below ``min_step`` or an LU fails.  At the
    last waypoint, Newton refinement (up to ``refine_iterations``, stopping at
    rounding level or when the correction stops shrinking quadratically) runs
    in double-double when criterion

    * C: ``u (||J^-1||_F Psi + ||x||) 10^sigma2 <= final_tol`` (the end point is as
      accurate as wanted; ``||x|| = 1`` at the unit-norm point)

    fails in double.  ``||J^-1||`` is estimated by one solve with a fixed unit
    vector during tracking, by the Frobenius norm at the end.  A and C are
    Bertini's criteria with the growth factor of the LU taken as ``n``; B is
    simplified (Bertini's involves the number of Newton iterations left; here
    each step has one Newton and one chord correction).

    Parameters
    ----------
    homotopy : StraightLineHomotopy
    x0 : ndarray (N, P, n)
        Points on the paths at ``waypoints[0]``.
    waypoints : array_like of complex (K + 1,)
        ``t`` at the ends of the K straight segments (shared by every path).
    options : TrackerOptions
        Step control, as in :func:`track_waypoints`.
    coefficients : ((a_hi, a_lo), (d_hi, d_lo)), optional
        The coefficients ``c(t) = a + t delta`` as double-doubles (each part
        (N or 1, T)), e.g. from exact coefficients
        (:func:`homotopy.precision.homotopy_coefficients`); default the
        homotopy's doubles ``a`` and ``delta`` (exact as double-doubles).
    x0_lo : ndarray (N, P, n), optional
        Low parts of double-double start points.
    active : ndarray of bool (N, P), optional
    start_high : bool
        Run in double-double from the start.
    track : bool
        False: only the refinement and the quality at the last waypoint.
    final_tol, sigma1, sigma2 : float
        Tolerance of criterion C; safety digits of the criteria (default 1e-11, 1, 1).
    refine_iterations : int
        Newton iterations at the end (0: the quality alone; negative: neither).
    threads : int, optional
    mixed : bool
        Between double and double-double, a mixed stage: the point, the Jacobian, its LU and
        the predictor in double, the residuals of the corrections in double-double (iterative
        refinement), while criterion

        * M: ``n u ||J^-1|| (||J|| + Psi) 10^sigma1 * ||J^-1|| ||J|| < 1``

        holds in double (the predicted point's rounding stays inside the region of quadratic
        convergence of Newton, about ``1 / cond`` wide); criterion B then takes the unit
        roundoff of double-double.  With ``start_high`` the path starts in the mixed stage;
        ``t_switch`` is where it left double.  Its end point is refined in double-double
        (``bits`` 106); without refinement (``refine_iterations < 0``) a path that ends in the
        mixed stage has ``bits`` 53.  ``high_steps`` does not count its steps.  The Cauchy endgame's loops
        and moves in adaptive precision use it (a step near a singular root of Jacobian
        condition ~1e6 costs a double step and two double-double evaluations of ``H``, not a
        double-double step).  Default False.

    Returns
    -------
    AdaptiveState

    References
    ----------
    D.J. Bates, J.D. Hauenstein, A.J. Sommese and C.W. Wampler, "Adaptive
    multiprecision path tracking", SIAM J. Numer. Anal. 46(2):722-746, 2008.
    C.B. Moler, "Iterative refinement in floating point", J. ACM 14(2):316-321, 1967
    (the mixed stage).
    Y. Hida, X.S. Li and D.H. Bailey, "Algorithms for quad-double precision
    floating point arithmetic", Proc. 15th IEEE Symposium on Computer
    Arithmetic (ARITH-15), 2001.

    Examples
    --------
    ``sqrt(2)`` to double-double accuracy: the root of ``x^2 - 2 h^2``
    (one projective group) from that of ``x^2 - 4 h^2``, in double-double
    from the start:

    >>> import mpmath
    >>> import numpy as np
    >>> from homotopy import PolynomialSystem, VariableGroup, StraightLineHomotopy
    >>> grp = [VariableGroup((0, 1), True)]
    >>> F = PolynomialSystem([[[2, 0], [0, 2]]], [[1.0, -2.0]], groups=grp)
    >>> G = PolynomialSystem([[[2, 0], [0, 2]]], [[1.0, -4.0]], groups=grp)
    >>> h = StraightLineHomotopy(F, G, F.coefficients(), G.coefficients(), gamma=1.0)
    >>> st = track_adaptive(h, np.array([[[2.0, 1.0]]]), start_high=True)
    >>> TrackCode(int(st.code[0, 0])).name, int(st.bits[0, 0])
    ('REACHED', 106)
    >>> ctx = mpmath.MPContext(); ctx.prec = 200
    >>> x, h_ = (ctx.mpf(st.x[0, 0, j].real) + ctx.mpf(st.x_lo[0, 0, j].real) for j in (0, 1))
    >>> bool(abs(x / h_ - ctx.sqrt(2)) < 1e-30)
    True
    """
    h = homotopy
    x = _instance_points(h, x0)
    N, P, n = x.shape
    x_lo = np.zeros_like(x) if x0_lo is None else _start_points(x0_lo, n, "x0_lo")
    if x_lo.shape != x.shape:
        raise ValueError(f"x0_lo must have the shape of x0 {x.shape}, got {x_lo.shape}")
    T = h.program.n_terms
    (a, d) = ((h.a, None), (h.delta, None)) if coefficients is None else coefficients
    a_hi, a_lo = _dd_parts(a if isinstance(a, tuple) else (a, None), N, T, "coefficients (a)")
    d_hi, d_lo = _dd_parts(d if isinstance(d, tuple) else (d, None), N, T, "coefficients (delta)")
    w = _c(np.asarray(waypoints, dtype=np.complex128).ravel(), "waypoints")
    if len(w) < 2:
        raise ValueError(f"waypoints: need at least two values of t (one segment), got {len(w)}")
    for name, v in (("final_tol", final_tol), ("sigma1", sigma1), ("sigma2", sigma2)):
        if not (np.isfinite(v) and v >= 0):
            raise ValueError(f"{name} must be a non-negative number, got {v!r}")
    amp = _core_ext.AmpSettings()
    amp.sigma1, amp.sigma2, amp.final_tol = float(sigma1), float(sigma2), float(final_tol)
    amp.start_high, amp.track, amp.refine_iterations = bool(start_high), bool(track), int(refine_iterations)
    amp.mixed = bool(mixed)
    ints = np.zeros((N, P, 5), dtype=np.int32)
    floats = np.full((N, P, 8), np.inf)
    floats[..., :2] = np.nan
    _core_ext.track_amp(h.program, a_hi, a_lo, d_hi, d_lo, x, x_lo, w, _mask(active, (N, P)),
                        options._settings(), amp, ints, floats, _threads(threads))
    return AdaptiveState(x=x, x_lo=x_lo, code=ints[..., 0], accepted=ints[..., 1], rejected=ints[..., 2],
                         high_steps=ints[..., 3], bits=ints[..., 4],
                         t_switch=floats[..., 0] + 1j * floats[..., 1], tau=floats[..., 2],
                         residual=floats[..., 3], condition=floats[..., 4], newton_step=floats[..., 5],
                         eval_error=floats[..., 6], inverse_norm=floats[..., 7])


_DD_OPS = {"add": 0, "sub": 1, "mul": 2, "div": 3, "sqrt": 4}


def dd_arith(op: str, a, b=None):
    """Elementwise complex double-double arithmetic of the core (for tests and checks).

    Parameters
    ----------
    op : {"add", "sub", "mul", "div", "sqrt"}
        ``"sqrt"`` takes the real square root of ``Re a``.
    a, b : (hi, lo) pairs of complex arrays of one shape

    Returns
    -------
    (hi, lo) : complex ndarrays
    """
    if op not in _DD_OPS:
        raise ValueError(f"op must be one of {sorted(_DD_OPS)}, got {op!r}")
    b = a if b is None else b
    parts = [_c(np.asarray(v), "operand").ravel() for v in (*a, *b)]
    shape = np.shape(a[0])
    if any(p.shape != parts[0].shape for p in parts):
        raise ValueError("a and b: every part must have the same shape")
    hi, lo = np.empty_like(parts[0]), np.empty_like(parts[0])
    _core_ext.dd_arith(_DD_OPS[op], *parts, hi, lo)
    return hi.reshape(shape), lo.reshape(shape)
