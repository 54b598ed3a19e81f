"""End-to-end relative orientation for n >= 5 ray pairs: seeded, refined, disambiguated, checked.

:func:`relative_orientation` is the whole job of IJCV sections 10-11 and Rev
section 2 in one call:

1. **Starting values.**  ``seeds="five_point"`` (default): a few well-spread
   subsets of five ray pairs are solved exactly by homotopy continuation
   (:func:`relori.fivepoint.solve_five_point_batch`); every real solution of
   every subset is a start.  Alternatives: ``seeds="group"`` -- the rotations
   of a regular polyhedron's rotation group (IJCV section 9.2, Appendix A),
   and ``seeds="random"`` -- random rotations (IJCV section 11; Rev section
   2.3); for these the starting baseline is the closed-form best baseline of
   IJCV section 5 (Rev section 2.4).
2. **Refinement.**  Every start is iterated on *all* n pairs with Horn's
   scheme (:mod:`relori.iterative`, Rev section 2 by default), all starts at
   once.
3. **Disambiguation.**  Distinct minima modulo the 8-fold symmetry are
   collected and ranked; the positive minimum of least error is returned
   (IJCV section 11), with its diagnostics (error, variance factor,
   chi-square test, covariance, signs of the distances).
4. **Gross-error check.**  The solution is recomputed leaving out one ray
   pair at a time, starting from the full solution (IJCV section 10); the
   drop in error when pair ``i`` is left out is tested against the others
   (an F test, equivalent to the externally studentised residual), and pairs
   that fail at a Bonferroni-corrected level are flagged.

With ``robust=True`` steps 1-3 are replaced by random sampling for data with
many gross errors (wrong matches):

1. **Hypotheses.**  Random subsets of five ray pairs are drawn and solved in
   batches with :func:`relori.fivepoint.solve_five_point_batch`; every real
   positive solution of every subset is a hypothesis.
2. **Scoring.**  Each hypothesis is scored on all ``n`` pairs with a robust
   cost (:data:`ROBUST_COSTS`) of the normalised coplanarity errors
   ``z_i = sqrt(w_i) e_i``, ``w_i`` the weights of IJCV (11) at that
   hypothesis (so ``z_i`` is in units of the standard deviation
   ``sigma``); pairs behind a camera under the hypothesis are outliers.
3. **Adaptive stopping.**  Sampling stops once the probability that some
   drawn subset had five inliers reaches ``confidence``, given the inlier
   ratio of the best hypothesis so far.
4. **Refinement.**  Horn's iteration on the inliers of the best hypothesis;
   the inliers are re-classified on all pairs at the refined orientation
   and the refinement repeated until the inlier set repeats.

Conventions
-----------
As in :mod:`relori.iterative`: ``q`` rotates left-camera vectors into the
right frame, ``b`` (unit) is the baseline in the right frame from the left
centre to the right one, ``d = b q``; ``E`` is the essential matrix in the
OpenCV convention (:mod:`relori.solutions`).  Every random choice derives
from ``seed``; same seed, same result.

References
----------
IJCV: B.K.P. Horn, "Relative Orientation", IJCV 4 (1990) 59-78, sections 5,
7, 9.2, 10, 11.
Rev: B.K.P. Horn, "Relative Orientation Revisited" (1990), sections 2.3, 2.4,
3 and Appendices B-C (five pairs, continuation).
"""

from __future__ import annotations

import dataclasses
import inspect
import numbers
import time

import numpy as np

from relori import groups
from relori import quaternion as quat
from relori import solutions as sol
from relori.coplanarity import closest_approach, triple_products, weights_ijcv
from relori.iterative import (
    IterationOptions,
    OrientationResult,
    SearchResult,
    _collect,
    _problem,
    _scheme,
    refine_many,
)
from relori.rays import RayPairs

__all__ = ["SEED_KINDS", "ESTIMATE_STATUS", "ROBUST_COSTS", "ROBUST_PRESETS", "LeaveOneOut",
           "RobustOptions", "RobustReport", "EstimateResult", "relative_orientation", "spread_subsets"]

#: Kinds of starting values accepted by :func:`relative_orientation`.
SEED_KINDS = ("five_point", "group", "random")

#: Status codes of :class:`EstimateResult`.
ESTIMATE_STATUS = {
    0: "positive global minimum found",
    1: "positive global minimum found, but several positive exact solutions exist (n = 5: "
       "ambiguous)",
    2: "positive minimum found on the inliers, but the subset budget (max_subsets) ran out "
       "before the requested confidence (robust mode)",
    -1: "no positive minimum found",
    -2: "no path converged",
    -3: "no real positive five-point solution in any subset drawn (robust mode)",
    -4: "too few inliers to refine (robust mode)",
}

#: Robust costs of :class:`RobustOptions`: ``"msac"`` (truncated quadratic), ``"ransac"``
#: (inlier count) and ``"lmeds"`` (least median of squares).
ROBUST_COSTS = ("msac", "ransac", "lmeds")


@dataclasses.dataclass(frozen=True)
class RobustOptions:
    """Settings of the robust mode of :func:`relative_orientation`; every default documented.

    Hypotheses are scored by the normalised coplanarity errors
    ``z_i = sqrt(w_i) e_i`` of all pairs, with ``w_i`` the weights of IJCV
    (11) at the hypothesis: ``z_i`` is the distance between the two rays
    divided by its standard deviation from the ray-direction errors
    ``sigma`` (IJCV (5), (9)-(11)), dimensionless.

    Attributes
    ----------
    cost : {"msac", "ransac", "lmeds"}, default "msac"
        ``"msac"``: ``sum_i min(z_i^2, threshold^2)`` (Torr & Zisserman
        2000); ``"ransac"``: the number of pairs with ``|z_i| <= threshold``
        (ties broken by the MSAC cost; Fischler & Bolles 1981); both need
        ``sigma``.  ``"lmeds"``: the median of ``z_i^2`` (Rousseeuw 1984),
        without ``sigma``; its inliers are the pairs with ``|z_i| <=
        threshold * s``, ``s = 1.4826 (1 + 5 / (n - 5)) sqrt(median)`` the
        robust scale of the best hypothesis (floored at ``1e-12`` of the
        ``z`` unit).
    threshold : float, default 3.0
        Inlier bound on ``|z_i|`` in units of ``sigma`` (msac, ransac) or of
        the robust scale (lmeds).
    confidence : float, default 0.99
        Stop when ``1 - (1 - eps^5)^k >= confidence`` for the ``k`` subsets
        drawn and the inlier ratio ``eps`` of the best hypothesis so far.
    batch_size : int, default 16
        Subsets solved per call of ``solve_five_point_batch`` (the stopping
        rule is checked between batches).
    min_subsets : int, default 16
        Draw at least this many subsets.
    max_subsets : int, default 500
        Never draw more; when the confidence is not reached by then the
        result has status 2.
    require_positive : bool, default True
        Pairs with a distance ``alpha_i`` or ``beta_i`` (IJCV (4)) not
        positive under a hypothesis are outliers of it (IJCV section 3:
        the scene is in front of both cameras).
    max_reestimations : int, default 5
        After refining on the inliers, re-classify all pairs at the refined
        orientation and refine again, at most this many times, until the
        inlier set repeats.
    min_separation : float, default 1e-9
        Radians: a drawn subset with two left or two right rays closer than
        this (a duplicated keypoint) is redrawn (up to 20 times).

    Notes
    -----
    Named presets in :data:`ROBUST_PRESETS` and :meth:`preset`:
    ``"default"``; ``"fast"`` (confidence 0.95, at most 64 subsets);
    ``"thorough"`` (confidence 0.999, at least 64 and at most 2000 subsets).
    The number of subsets needed for confidence ``p`` at inlier ratio
    ``eps`` is ``log(1 - p) / log(1 - eps^5)``, rounded up: 17 at ``eps = 0.75``,
    146 at 0.5 and 1,893 at 0.3 (``p = 0.99``).

    References
    ----------
    M.A. Fischler and R.C. Bolles, "Random sample consensus", CACM 24 (1981);
    P.J. Rousseeuw, "Least median of squares regression", JASA 79 (1984);
    P.H.S. Torr and A. Zisserman, "MLESAC", CVIU 78 (2000);
    IJCV (4), (11), section 10 (gross errors).

    Examples
    --------
    >>> RobustOptions().confidence
    0.99
    >>> RobustOptions.preset("fast").max_subsets
    64
    >>> RobustOptions(cost="l1")
    Traceback (most recent call last):
        ...
    ValueError: cost must be one of ('msac', 'ransac', 'lmeds'), got 'l1'
    """

    cost: str = "msac"
    threshold: float = 3.0
    confidence: float = 0.99
    batch_size: int = 16
    min_subsets: int = 16
    max_subsets: int = 500
    require_positive: bool = True
    max_reestimations: int = 5
    min_separation: float = 1e-9

    def __post_init__(self):
        if self.cost not in ROBUST_COSTS:
            raise ValueError(f"cost must be one of {ROBUST_COSTS}, got {self.cost!r}")
        for name in ("threshold", "min_separation"):
            v = getattr(self, name)
            if not isinstance(v, numbers.Real) or not np.isfinite(v) or v <= 0:
                raise ValueError(f"{name} must be a positive finite number, got {v!r}")
        if not isinstance(self.confidence, numbers.Real) or not 0 < self.confidence < 1:
            raise ValueError(f"confidence must be in (0, 1), got {self.confidence!r}")
        for name in ("batch_size", "min_subsets", "max_subsets"):
            v = getattr(self, name)
            if not isinstance(v, numbers.Integral) or isinstance(v, bool) or v < 1:
                raise ValueError(f"{name} must be an int >= 1, got {v!r}")
        if self.min_subsets > self.max_subsets:
            raise ValueError(f"min_subsets must be <= max_subsets, got {self.min_subsets} > "
                             f"{self.max_subsets}")
        v = self.max_reestimations
        if not isinstance(v, numbers.Integral) or isinstance(v, bool) or v < 0:
            raise ValueError(f"max_reestimations must be an int >= 0, got {v!r}")

    @classmethod
    def preset(cls, name: str) -> "RobustOptions":
        """A named preset: ``"default"``, ``"fast"`` or ``"thorough"``.

        Examples
        --------
        >>> RobustOptions.preset("thorough").confidence
        0.999
        """
        try:
            return ROBUST_PRESETS[name]
        except (KeyError, TypeError):
            raise ValueError(f"name must be one of {sorted(ROBUST_PRESETS)}, got {name!r}") from None


#: Named presets of :class:`RobustOptions`.
ROBUST_PRESETS = {
    "default": RobustOptions(),
    "fast": RobustOptions(confidence=0.95, max_subsets=64),
    "thorough": RobustOptions(confidence=0.999, min_subsets=64, max_subsets=2000),
}


@dataclasses.dataclass(frozen=True, eq=False)
class LeaveOneOut:
    """Leave-one-out recomputation for gross-error checks (IJCV section 10), per ray pair.

    Attributes
    ----------
    error : ndarray, shape (n,)
        Error ``E_(i)`` of the solution recomputed without pair ``i``.
    variance_factor : ndarray, shape (n,)
        ``E_(i) / (n - 6)``.
    statistic : ndarray, shape (n,)
        ``F_i = (E - E_(i)) / (E_(i) / (n - 6))``: the drop in error when
        pair ``i`` is left out, relative to the variance factor of the rest;
        F(1, n - 6) distributed for good data (the squared externally
        studentised residual of a linearised least-squares problem).
    pvalue : ndarray, shape (n,)
        ``P(F(1, n - 6) >= F_i)``.
    flagged : ndarray of bool, shape (n,)
        ``pvalue < level / n`` (Bonferroni): likely gross errors, such as an
        incorrect correspondence.
    rotation_change : ndarray, shape (n,)
        Angle (radians) between the full and the leave-one-out rotation.
    baseline_change : ndarray, shape (n,)
        Angle (radians) between the full and the leave-one-out baseline.
    converged : ndarray of bool, shape (n,)
        Whether each recomputation converged.
    level : float
        Family-wise significance level.

    Examples
    --------
    >>> from relori.rays import synthetic_scene
    >>> s = synthetic_scene(12, rng=5, noise_px=0.5)
    >>> res = relative_orientation(s.rays, seeds="group", seed=0, sigma=0.5 / 800)
    >>> loo = res.leave_one_out
    >>> loo.statistic.shape, list(loo.outliers)
    ((12,), [])
    """

    error: np.ndarray
    variance_factor: np.ndarray
    statistic: np.ndarray
    pvalue: np.ndarray
    flagged: np.ndarray
    rotation_change: np.ndarray
    baseline_change: np.ndarray
    converged: np.ndarray
    level: float

    @property
    def outliers(self) -> np.ndarray:
        """Indices of the flagged pairs."""
        return np.flatnonzero(self.flagged)

    def to_dict(self) -> dict:
        """Plain-Python dict for JSON output."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        for k, v in out.items():
            if isinstance(v, np.ndarray):
                out[k] = v.tolist()
        out["outliers"] = self.outliers.tolist()
        return out


@dataclasses.dataclass(frozen=True, eq=False)
class RobustReport:
    """What the robust mode of :func:`relative_orientation` did (``EstimateResult.robust``).

    Attributes
    ----------
    inliers : ndarray of bool, shape (n,)
        Pairs used in the final refinement.
    n_inliers : int
    inlier_ratio : float
        ``n_inliers / n``.
    residuals : ndarray, shape (n,)
        Normalised coplanarity errors ``z_i = sqrt(w_i) e_i`` (IJCV (11)
        weights) of all pairs at the final orientation, in units of
        ``sigma`` (radians without ``sigma``); ``inf`` where a pair is behind
        a camera (with ``require_positive``) or its weight is undefined.
    n_subsets : int
        Subsets of five pairs drawn (and solved).
    n_batches : int
        Calls of ``solve_five_point_batch``.
    n_hypotheses : int
        Real positive five-point solutions scored.
    n_empty_subsets : int
        Subsets without a real positive solution.
    required_subsets : int
        Subsets needed for ``confidence`` at the inlier ratio of the best
        hypothesis (at most ``10**9``, the value also given when the ratio is
        zero); more than ``n_subsets`` when the budget ran out.
    stop_reason : str
        ``"confidence"`` or ``"max_subsets"``.
    scale : float
        Unit of the threshold: 1 (``sigma``) for msac/ransac, the robust
        scale for lmeds.
    hypothesis_q, hypothesis_b : ndarray, shapes (4,) and (3,)
        The best hypothesis (a five-point solution).
    hypothesis_cost : float
        Its cost (for ransac: minus its inlier count).
    hypothesis_inliers : ndarray of bool, shape (n,)
        Its inliers, before refinement.
    hypothesis_subset : int
        Index into ``subsets`` of the subset it solves.
    subsets : ndarray of int, shape (n_subsets, 5)
        All subsets drawn, in order.
    reestimations : int
        Refinements after the first (inlier set re-classified).
    converged : bool
        The inlier set repeated (re-classifying at the final orientation
        gives the pairs it was refined on).
    five_point_mode : str
    options : RobustOptions
    """

    inliers: np.ndarray
    n_inliers: int
    inlier_ratio: float
    residuals: np.ndarray
    n_subsets: int
    n_batches: int
    n_hypotheses: int
    n_empty_subsets: int
    required_subsets: int
    stop_reason: str
    scale: float
    hypothesis_q: np.ndarray | None
    hypothesis_b: np.ndarray | None
    hypothesis_cost: float
    hypothesis_inliers: np.ndarray | None
    hypothesis_subset: int
    subsets: np.ndarray
    reestimations: int
    converged: bool
    five_point_mode: str
    options: RobustOptions

    @property
    def outliers(self) -> np.ndarray:
        """Indices of the pairs not used (``~inliers``)."""
        return np.flatnonzero(~self.inliers)

    def to_dict(self) -> dict:
        """Plain-Python dict for JSON output."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name == "options":
                v = dataclasses.asdict(v)
            elif isinstance(v, np.ndarray):
                v = np.where(np.isfinite(v), v, None).tolist() if v.dtype.kind == "f" else v.tolist()
            elif isinstance(v, (np.floating, float)):
                v = float(v) if np.isfinite(v) else None
            out[f.name] = v
        return out

    def __str__(self) -> str:
        return (f"robust ({self.options.cost}, threshold {self.options.threshold:g}): "
                f"{self.n_inliers}/{self.inliers.size} inliers ({100 * self.inlier_ratio:.1f}%); "
                f"{self.n_subsets} subsets in {self.n_batches} batches ({self.stop_reason}; "
                f"{self.required_subsets} needed for confidence {self.options.confidence:g}), "
                f"{self.n_hypotheses} hypotheses; {self.reestimations} re-estimation(s), "
                f"inlier set {'stable' if self.converged else 'NOT stable'}")

    __repr__ = __str__


_DELEGATED = {f.name for f in dataclasses.fields(OrientationResult)} | {"nit", "std"}
_DELEGATED -= {"success", "status", "message"}


@dataclasses.dataclass(frozen=True, eq=False)
class EstimateResult:
    """Outcome of :func:`relative_orientation`.

    The attributes of the chosen minimum (an
    :class:`~relori.iterative.OrientationResult`) are available directly:
    ``res.q``, ``res.b``, ``res.R``, ``res.E``, ``res.error``,
    ``res.variance_factor``, ``res.chi2_pvalue``, ``res.covariance``,
    ``res.alpha`` ... -- all None when no positive minimum was found.

    Attributes
    ----------
    best : OrientationResult or None
        The positive global minimum (IJCV section 11).
    search : SearchResult
        All distinct minima found, with their hit counts.
    leave_one_out : LeaveOneOut or None
        Per-pair gross-error check (IJCV section 10); None when not requested,
        for ``n < 7`` (no degrees of freedom left) or without a solution.
    success : bool
        A positive minimum was found.
    status : int
        Code from :data:`ESTIMATE_STATUS`.
    message : str
    seeds : str
        Kind of starting values actually used (``"group"`` if five-point
        seeding was asked for but produced no real solution).
    seed : int or None
        The int seed, if one was given.
    n : int
        Number of ray pairs.
    n_starts : int
        Number of starting values refined.
    subsets : ndarray of int, shape (k, 5) or None
        The five-pair subsets solved for the starts.
    n_seed_solutions : int
        Real five-point solutions found on the subsets (0 for other seeds).
    timings : dict
        Seconds spent in ``"seeding"``, ``"refinement"``, ``"leave_one_out"``
        and ``"total"`` (robust mode: ``"seeding"`` is the sampling and
        scoring, of which ``"five_point"`` in the solver).
    robust : RobustReport or None
        What the robust mode did; None without ``robust=True``.  Its
        ``inliers``, ``inlier_ratio`` and ``n_subsets`` are also available as
        :attr:`inliers`, :attr:`inlier_ratio` and :attr:`n_subsets_drawn`.

    Examples
    --------
    >>> from relori.rays import synthetic_scene
    >>> s = synthetic_scene(20, rng=7, noise_px=0.5)
    >>> res = relative_orientation(s.rays, seeds="random", seed=1, sigma=0.5 / 800)
    >>> res.success, bool(quat.angle_between(res.q, s.q) < 0.01), res.chi2_passed
    (True, True, True)
    """

    best: OrientationResult | None
    search: SearchResult
    leave_one_out: LeaveOneOut | None
    success: bool
    status: int
    message: str
    seeds: str
    seed: int | None
    n: int
    n_starts: int
    subsets: np.ndarray | None
    n_seed_solutions: int
    timings: dict
    robust: RobustReport | None = None

    def __getattr__(self, name):
        if name in _DELEGATED:
            best = object.__getattribute__(self, "best")
            return None if best is None else getattr(best, name)
        raise AttributeError(f"{type(self).__name__!s} has no attribute {name!r}")

    @property
    def outliers(self) -> np.ndarray:
        """Indices of the pairs flagged by leave-one-out (empty without the check).

        In robust mode the pairs rejected by the sampling are in
        ``robust.outliers``; this property stays the leave-one-out verdict.
        """
        if self.leave_one_out is None:
            return np.zeros(0, dtype=int)
        return self.leave_one_out.outliers

    @property
    def inliers(self) -> np.ndarray | None:
        """Robust mode: boolean mask of the pairs used (``robust.inliers``); else None."""
        return None if self.robust is None else self.robust.inliers

    @property
    def inlier_ratio(self) -> float | None:
        """Robust mode: fraction of pairs that are inliers; else None."""
        return None if self.robust is None else self.robust.inlier_ratio

    @property
    def n_subsets_drawn(self) -> int | None:
        """Robust mode: number of five-pair subsets drawn; else None."""
        return None if self.robust is None else self.robust.n_subsets

    def to_dict(self) -> dict:
        """Plain-Python dict for JSON output."""
        return {
            "success": self.success, "status": self.status, "message": self.message,
            "seeds": self.seeds, "seed": self.seed, "n": self.n, "n_starts": self.n_starts,
            "subsets": None if self.subsets is None else self.subsets.tolist(),
            "n_seed_solutions": self.n_seed_solutions,
            "best": None if self.best is None else self.best.to_dict(),
            "search": self.search.to_dict(),
            "leave_one_out": None if self.leave_one_out is None else self.leave_one_out.to_dict(),
            "robust": None if self.robust is None else self.robust.to_dict(),
            "timings": dict(self.timings),
        }

    def __str__(self) -> str:
        rows = [
            f"EstimateResult: {self.message}",
            f"  n = {self.n} ray pairs; seeds {self.seeds} ({self.n_starts} starts"
            + (f" from {len(self.subsets)} five-pair subsets" if self.subsets is not None else "")
            + f"); {self.search.n_minima} distinct minima, {self.search.n_positive_minima} positive",
        ]
        if self.robust is not None:
            rows.append("  " + str(self.robust))
        if self.best is not None:
            rows += ["  " + line for line in str(self.best).splitlines()]
        if self.leave_one_out is not None:
            out = self.leave_one_out.outliers
            rows.append(
                f"  leave-one-out: {len(out)} pair(s) flagged"
                + (f": {', '.join(map(str, out))}" if len(out) else "")
            )
        rows.append(f"  time {self.timings.get('total', float('nan')):.3f} s")
        return "\n".join(rows)

    __repr__ = __str__


# ---------------------------------------------------------------------------
# helpers


def _as_pairs(left, right) -> RayPairs:
    if isinstance(left, RayPairs):
        if right is not None:
            raise ValueError("right must be omitted when left is a RayPairs")
        return left
    if right is None:
        raise ValueError("right is required (or pass a RayPairs as left)")
    return RayPairs(left, right)


def spread_subsets(rays: RayPairs, k: int, rng=None) -> np.ndarray:
    """``k`` well-spread subsets of five ray pairs, disjoint as far as ``n`` allows.

    Each subset is grown greedily: the first pair is drawn at random among the
    least-used pairs; each further pair is the least-used one farthest (sum
    of the angular distances between the left rays and between the right
    rays) from those already chosen.  Widely spread rays make the five-pair
    problem better conditioned; disjoint subsets limit the damage a single
    gross error can do.

    Parameters
    ----------
    rays : RayPairs
        ``n >= 5`` ray pairs.
    k : int
        Number of subsets wanted (>= 1); at most ``C(n, 5)`` distinct subsets
        are returned.
    rng : None, int, SeedSequence or numpy.random.Generator

    Returns
    -------
    ndarray of int, shape (k', 5)
        Sorted indices, ``k' <= k`` distinct subsets.

    Notes
    -----
    Conventions: angular distances between unit rays in their own camera
    frames; no rotation estimate is needed.

    References
    ----------
    Rev section 3 (five ray pairs); IJCV section 10 (gross errors).

    Examples
    --------
    >>> from relori.rays import random_rays
    >>> sub = spread_subsets(random_rays(20, rng=0), 4, rng=0)
    >>> sub.shape, len(np.unique(sub))
    ((4, 5), 20)
    """
    if not isinstance(k, numbers.Integral) or isinstance(k, bool) or k < 1:
        raise ValueError(f"k must be an int >= 1, got {k!r}")
    n = rays.n
    if n < 5:
        raise ValueError(f"rays must contain at least 5 ray pairs, got {n}")
    gen = quat.as_generator(rng)
    ang = np.arccos(np.clip(rays.left @ rays.left.T, -1, 1))
    ang += np.arccos(np.clip(rays.right @ rays.right.T, -1, 1))
    used = np.zeros(n)
    out: list = []
    seen = set()
    for _ in range(4 * k):
        if len(out) >= k:
            break
        least = np.flatnonzero(used == used.min())
        chosen = [int(gen.choice(least))]
        while len(chosen) < 5:
            rest = np.setdiff1d(np.arange(n), chosen)
            u = used[rest]
            cand = rest[u == u.min()]
            score = np.min(ang[np.ix_(cand, chosen)], axis=1)
            chosen.append(int(cand[np.argmax(score)]))
        key = tuple(sorted(chosen))
        used[chosen] += 1
        if key not in seen:
            seen.add(key)
            out.append(key)
    return np.array(out, dtype=int)


def _five_point_starts(rays, n_subsets, gen, mode):
    from relori.fivepoint import solve_five_point_batch  # noqa: PLC0415 (optional stage)

    subsets = spread_subsets(rays, n_subsets, gen)
    L = rays.left[subsets]
    R = rays.right[subsets]
    kwargs = {}
    params = inspect.signature(solve_five_point_batch).parameters
    if "seed" in params:
        kwargs["seed"] = int(gen.integers(2**31))
    if "mode" in params and mode is not None:
        kwargs["mode"] = mode
    results = solve_five_point_batch(L, R, **kwargs)
    qs, ds = [], []
    for res in results:
        real = np.asarray(res.is_real, dtype=bool)
        if np.any(real):
            qs.append(np.asarray(res.q)[real].real)
            ds.append(np.asarray(res.d)[real].real)
    if not qs:
        return subsets, np.zeros((0, 4)), np.zeros((0, 4))
    q = np.concatenate(qs)
    d = np.concatenate(ds)
    good = np.all(np.isfinite(q), axis=1) & np.all(np.isfinite(d), axis=1)
    good &= (np.linalg.norm(q, axis=1) > 0) & (np.linalg.norm(d, axis=1) > 0)
    q = q[good] / np.linalg.norm(q[good], axis=1, keepdims=True)
    d = d[good] / np.linalg.norm(d[good], axis=1, keepdims=True)
    # d must not be parallel to q (b = d q* would be zero): project out q
    d = d - np.einsum("ij,ij->i", q, d)[:, None] * q
    nd = np.linalg.norm(d, axis=1)
    keep = nd > 1e-8
    return subsets, q[keep], d[keep] / nd[keep, None]


def _leave_one_out(rays, best, *, scheme, weights, sigma, sigma_right, options, level, used=None):
    """Leave each used pair out in turn (all pairs when ``used`` is None); NaN for unused pairs."""
    n = rays.n
    used = np.ones(n, dtype=bool) if used is None else np.asarray(used, dtype=bool)
    rows = np.flatnonzero(used)
    m = rows.size
    keep = used[None, :] & (np.arange(n)[None, :] != rows[:, None])
    res = refine_many(rays, np.repeat(best.q[None], m, axis=0), np.repeat(best.b[None], m, axis=0),
                      keep=keep, scheme=scheme, weights=weights, sigma=sigma,
                      sigma_right=sigma_right, options=options)

    def full(values, fill):
        out = np.full(n, fill, dtype=bool if isinstance(fill, bool) else float)
        out[rows] = values
        return out

    err = np.array([r.error for r in res])
    dof = m - 6
    vf = err / dof
    with np.errstate(divide="ignore", invalid="ignore"):
        F = np.maximum(best.error - err, 0.0) / vf
    F = np.where(np.isfinite(F), F, np.inf)
    from scipy import stats   # imported when needed: scipy.stats costs ~1 s to import
    p = stats.f.sf(F, 1, dof)
    rot = np.array([quat.angle_between(r.q, best.q) for r in res])
    base = np.array([np.arccos(np.clip(r.b @ best.b, -1.0, 1.0)) for r in res])
    conv = np.array([r.success for r in res], dtype=bool)
    flagged = (p < level / m) & conv
    return LeaveOneOut(
        error=full(err, np.nan), variance_factor=full(vf, np.nan), statistic=full(F, np.nan),
        pvalue=full(p, np.nan), flagged=full(flagged, False), rotation_change=full(rot, np.nan),
        baseline_change=full(base, np.nan), converged=full(conv, False), level=float(level),
    )


# ---------------------------------------------------------------------------
# robust mode: random five-pair subsets, robust scoring, refinement on the inliers


def _normalised_errors(rays, q, b, sigma_l, sigma_r, require_positive, chunk=2_000_000):
    """``z = sqrt(w) e`` with IJCV (11) weights, shape (H, n); inf for unusable pairs."""
    H, n = q.shape[0], rays.n
    z = np.empty((H, n))
    step = max(1, chunk // max(n, 1))
    for lo in range(0, H, step):
        qq, bb = q[lo:lo + step], b[lo:lo + step]
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            t = triple_products(rays, qq, bb)
            w = weights_ijcv(rays, qq, bb, sigma_l, sigma_r)
            zz = np.sqrt(w) * t
            bad = ~np.isfinite(zz)
            if require_positive:
                ca = closest_approach(rays, qq, bb)
                bad |= ~((ca.alpha > 0) & (ca.beta > 0))
        z[lo:lo + step] = np.where(bad, np.inf, zz)
    return z


def _lmeds_scale(z, n):
    med = np.median(np.where(np.isfinite(z), z * z, np.inf), axis=-1)
    return np.maximum(1.4826 * (1.0 + 5.0 / (n - 5)) * np.sqrt(med), 1e-12)


def _costs(z, ro: RobustOptions):
    """Per hypothesis: (primary cost, secondary cost, inlier mask, scale)."""
    n = z.shape[-1]
    a = np.abs(z)
    if ro.cost == "lmeds":
        scale = _lmeds_scale(z, n)
        inl = a <= ro.threshold * scale[:, None]
        med = np.median(np.where(np.isfinite(z), z * z, np.inf), axis=-1)
        return med, np.zeros_like(med), inl, scale
    inl = a <= ro.threshold
    msac = np.sum(np.minimum(a, ro.threshold) ** 2, axis=-1)
    scale = np.ones(z.shape[0])
    if ro.cost == "ransac":
        return -inl.sum(axis=-1).astype(float), msac, inl, scale
    return msac, np.zeros_like(msac), inl, scale


_MAX_REQUIRED = 10**9


def _required_subsets(n_inliers: int, n: int, confidence: float, cap: int = _MAX_REQUIRED) -> int:
    """``ceil(log(1 - p) / log(1 - eps^5))`` for inlier ratio ``eps``, at most ``cap``."""
    p5 = (n_inliers / n) ** 5
    if p5 <= 0:
        return int(cap)
    if p5 >= 1:
        return 1
    return int(min(cap, np.ceil(np.log1p(-confidence) / np.log1p(-p5))))


def _draw_subsets(gen, rays, k, min_sep):
    """``k`` random subsets of five distinct pairs (sorted); near-duplicate rays redrawn."""
    n = rays.n
    cos_max = np.cos(min_sep)
    iu = np.triu_indices(5, 1)
    out = np.empty((k, 5), dtype=int)
    for j in range(k):
        for _ in range(20):
            idx = np.sort(gen.choice(n, 5, replace=False))
            cl = (rays.left[idx] @ rays.left[idx].T)[iu]
            cr = (rays.right[idx] @ rays.right[idx].T)[iu]
            if cl.max() < cos_max and cr.max() < cos_max:
                break
        out[j] = idx
    return out


def _hypotheses(results):
    """Real positive (q, unit b) of each five-point result, with the result's index."""
    qs, bs, which = [], [], []
    for j, res in enumerate(results):
        pos = np.asarray(res.is_real, dtype=bool) & np.asarray(res.is_positive, dtype=bool)
        if not np.any(pos):
            continue
        q = np.asarray(res.q)[pos].real
        d = np.asarray(res.d)[pos].real
        ok = np.all(np.isfinite(q), axis=1) & np.all(np.isfinite(d), axis=1)
        ok &= np.linalg.norm(q, axis=1) > 0
        q, d = q[ok], d[ok]
        if not len(q):
            continue
        q = q / np.linalg.norm(q, axis=1, keepdims=True)
        b = sol.b_from_qd(q, d)
        nb = np.linalg.norm(b, axis=1)
        keep = nb > 1e-12
        qs.append(q[keep])
        bs.append(b[keep] / nb[keep, None])
        which += [j] * int(keep.sum())
    if not qs:
        return np.zeros((0, 4)), np.zeros((0, 3)), np.zeros(0, dtype=int)
    return np.concatenate(qs), np.concatenate(bs), np.array(which, dtype=int)


def _robust(rays, prob, S, opts, ro: RobustOptions, gen, mode, weights, sigma, sigma_right):
    """Sample, score, stop adaptively, refine on the inliers; returns (refined, report, times)."""
    from relori.fivepoint import solve_five_point_batch  # noqa: PLC0415 (optional stage)

    n = rays.n
    kwargs = {}
    params = inspect.signature(solve_five_point_batch).parameters
    t_fp = 0.0
    drawn = []
    best = None  # (primary, secondary, q, b, inliers, scale, subset index)
    n_hyp = n_empty = n_batches = 0
    required = _MAX_REQUIRED
    stop = "max_subsets"
    while len(drawn) < ro.max_subsets:
        k = min(ro.batch_size, ro.max_subsets - len(drawn))
        subs = _draw_subsets(gen, rays, k, ro.min_separation)
        if "seed" in params:
            kwargs["seed"] = int(gen.integers(2**31))
        if "mode" in params and mode is not None:
            kwargs["mode"] = mode
        t = time.perf_counter()
        results = solve_five_point_batch(rays.left[subs], rays.right[subs], **kwargs)
        t_fp += time.perf_counter() - t
        n_batches += 1
        q, b, which = _hypotheses(results)
        n_empty += k - len(np.unique(which))
        n_hyp += len(q)
        if len(q):
            z = _normalised_errors(rays, q, b, prob.sigma_l, prob.sigma_r, ro.require_positive)
            c1, c2, inl, scale = _costs(z, ro)
            order = np.lexsort((np.arange(len(q)), c2, c1))  # first of the least costly
            i = int(order[0])
            if best is None or (c1[i], c2[i]) < (best[0], best[1]):
                best = (float(c1[i]), float(c2[i]), q[i], b[i], inl[i], float(scale[i]),
                        len(drawn) + int(which[i]))
        drawn.extend(subs)
        if best is not None:
            required = _required_subsets(int(best[4].sum()), n, ro.confidence)
        if best is not None and len(drawn) >= max(ro.min_subsets, required):
            stop = "confidence"
            break
    subsets = np.array(drawn, dtype=int).reshape(-1, 5)

    def report(inliers, residuals, reest, converged):
        m = int(inliers.sum())
        return RobustReport(
            inliers=inliers, n_inliers=m, inlier_ratio=m / n, residuals=residuals,
            n_subsets=len(subsets), n_batches=n_batches, n_hypotheses=n_hyp,
            n_empty_subsets=n_empty, required_subsets=int(required), stop_reason=stop,
            scale=float(best[5]) if best else float("nan"),
            hypothesis_q=None if best is None else best[2],
            hypothesis_b=None if best is None else best[3],
            hypothesis_cost=float(best[0]) if best else float("nan"),
            hypothesis_inliers=None if best is None else best[4],
            hypothesis_subset=-1 if best is None else best[6], subsets=subsets,
            reestimations=reest, converged=converged,
            five_point_mode=str(mode if mode is not None else "parameter"), options=ro)

    t1 = time.perf_counter()
    if best is None:
        none = np.zeros(n, dtype=bool)
        return None, report(none, np.full(n, np.inf), 0, False), t1, t_fp, -3
    thr = ro.threshold * best[5]
    mask = best[4].copy()
    q0, b0 = best[2], best[3]
    res = res_mask = None
    reest = 0
    converged = False
    z = np.full(n, np.inf)
    for it_ in range(ro.max_reestimations + 1):
        if mask.sum() < 6:
            break
        r = refine_many(rays, q0[None], b0[None], keep=mask, scheme=S.name, weights=weights,
                        sigma=sigma, sigma_right=sigma_right, options=opts)[0]
        if not r.success:
            if res is None:  # the first refinement failed: report it
                res, res_mask = r, mask
            break
        res, res_mask, reest = r, mask, it_
        z = _normalised_errors(rays, r.q[None], r.b[None], prob.sigma_l, prob.sigma_r,
                               ro.require_positive)[0]
        new = np.abs(z) <= thr
        if np.array_equal(new, mask):
            converged = True
            break
        if it_ == ro.max_reestimations or new.sum() < 6:
            break
        mask, q0, b0 = new, r.q, r.b
    if res is None:
        return None, report(mask, z, 0, False), t1, t_fp, -4
    return res, report(res_mask, z, reest, converged), t1, t_fp, 0


# ---------------------------------------------------------------------------
# the estimator


def relative_orientation(left, right=None, *, seeds: str = "five_point", seed=None,
                         scheme: str = "rev", weights="ijcv", sigma=None, sigma_right=None,
                         n_subsets: int = 4, group: str = "icosahedral", n_random: int = 30,
                         leave_one_out: bool | None = None, loo_level: float = 0.01,
                         options: IterationOptions | str | None = None,
                         five_point_mode: str | None = None, robust: bool = False,
                         robust_options: RobustOptions | str | None = None) -> EstimateResult:
    """Relative orientation from ``n >= 5`` ray pairs: the positive global least-squares minimum.

    Parameters
    ----------
    left, right : array_like, shape (n, 3)
        Corresponding ray directions in the left and right camera frames (any
        non-zero length), or a :class:`~relori.rays.RayPairs` as ``left``.
    seeds : {"five_point", "group", "random"}, default "five_point"
        Starting values: every real solution of ``n_subsets`` well-spread
        five-pair subsets (:func:`spread_subsets`, solved by
        :func:`relori.fivepoint.solve_five_point_batch`); the rotations of
        ``group``; or ``n_random`` random rotations.
    seed : None, int, SeedSequence or numpy.random.Generator
        Source of every random choice (subsets, five-point start systems,
        random starts); same seed, same result.
    scheme : {"rev", "ijcv"}, default "rev"
        Iterative scheme, see :func:`relori.iterative.refine`.
    weights : {"ijcv", "unit"} or array_like of shape (n,), default "ijcv"
        Weighting of the squared coplanarity errors (IJCV (11), Rev (17)).
    sigma, sigma_right : float or array_like of shape (n,), optional
        Standard deviations (radians) of the left and right ray directions
        perpendicular to the epipolar plane; enable the chi-square test.
    n_subsets : int, default 4
        Number of five-pair subsets for ``seeds="five_point"``.
    group : str, default "icosahedral"
        Rotation group for ``seeds="group"`` (:func:`relori.groups.rotation_group`).
    n_random : int, default 30
        Number of random rotations for ``seeds="random"``.
    leave_one_out : bool, optional
        Recompute without each pair in turn and flag gross errors (needs
        ``n >= 7`` used pairs).  Default: True, except in robust mode (where
        it would run over the inliers only: ``n`` refinements of ``n``
        pairs each).
    loo_level : float, default 0.01
        Family-wise level of the leave-one-out test (Bonferroni over pairs).
    options : IterationOptions or str, optional
        Iteration settings or preset name.  By default the ``"default"``
        preset of :data:`relori.iterative.PRESETS`, except that with ``seeds="five_point"`` slow paths
        are not abandoned (there are few starts, and each is an exact solution
        of a subset, so none is expendable).
    five_point_mode : str, optional
        ``mode`` passed to the five-point solver (its default, the fastest, if None).
    robust : bool, default False
        Robust estimation for data with gross errors (see the module
        docstring): random five-pair subsets drawn from ``seed`` and solved
        in batches, every real positive solution a hypothesis scored on all
        pairs (:class:`RobustOptions`), adaptive stopping at the chosen
        confidence, then Horn's iteration (``scheme``, ``weights``,
        ``options``) on the inliers.  ``seeds``, ``n_subsets``, ``group``
        and ``n_random`` are not used.  Needs ``n >= 6`` and, for the msac
        and ransac costs, ``sigma``.
    robust_options : RobustOptions or str, optional
        Settings or a preset name (:data:`ROBUST_PRESETS`); the
        ``"default"`` preset if None.

    Returns
    -------
    EstimateResult
        ``success`` False (with a message) when no positive minimum is found;
        the orientation attributes are then None.  Robust mode: ``robust``
        (a :class:`RobustReport`), ``inliers``, ``inlier_ratio`` and
        ``n_subsets_drawn``; the diagnostics of the refined solution
        (``error``, ``variance_factor``, ``chi2_*``, ``covariance``) are
        those of the inliers.

    Raises
    ------
    ValueError
        Naming the argument: rays not of shape (n, 3), not finite, zero,
        unequal counts or ``n < 5``; unknown ``seeds``, ``scheme`` or
        ``weights``; bad ``sigma``, ``n_subsets``, ``n_random``, ``loo_level``;
        ``robust=True`` with ``n < 6``, or with the msac/ransac cost but
        without ``sigma``; bad ``robust_options``.

    Notes
    -----
    Conventions: see the module docstring.  With ``n = 5`` the minima are the
    exact solutions; several may be positive (status 1).  In robust mode
    the chi-square test is of the inliers, whose errors are truncated at the
    threshold: with the default 3 sigma the expected variance factor is
    0.97 instead of 1, so a pass means the inliers fit; the gross errors
    are in ``robust.outliers``.

    References
    ----------
    IJCV sections 5, 9.2, 10, 11; Rev sections 2.3, 2.4, 3.

    Examples
    --------
    >>> from relori.rays import synthetic_scene
    >>> s = synthetic_scene(20, rng=3, noise_px=0.5)
    >>> res = relative_orientation(s.rays, seeds="group", seed=0, sigma=0.5 / 800)
    >>> res.success, bool(quat.angle_between(res.q, s.q) < 0.01), bool(res.b @ s.b > 0.99)
    (True, True, True)
    >>> relative_orientation(s.rays.left[:4], s.rays.right[:4])
    Traceback (most recent call last):
        ...
    ValueError: left and right must contain at least 5 ray pairs, got 4

    Robust mode on 40 pairs of which 8 are wrong matches:

    >>> from relori.rays import RayPairs
    >>> s = synthetic_scene(40, rng=9, noise_px=0.5)
    >>> wrong = np.arange(0, 40, 5)
    >>> right = s.rays.right.copy()
    >>> right[wrong] = right[np.roll(wrong, 1)]  # swapped partners
    >>> res = relative_orientation(RayPairs(s.rays.left, right), robust=True, seed=0,
    ...                            sigma=0.5 / 800)
    >>> res.success, np.flatnonzero(~res.inliers).tolist() == wrong.tolist()
    (True, True)
    >>> bool(quat.angle_between(res.q, s.q) < 0.01), res.chi2_passed
    (True, True)
    """
    t0 = time.perf_counter()
    rays = _as_pairs(left, right)
    n = rays.n
    if n < 5:
        raise ValueError(f"left and right must contain at least 5 ray pairs, got {n}")
    if robust:
        return _relative_orientation_robust(
            t0, rays, seeds=seeds, seed=seed, scheme=scheme, weights=weights, sigma=sigma,
            sigma_right=sigma_right, leave_one_out=bool(leave_one_out), loo_level=loo_level,
            options=options, five_point_mode=five_point_mode, robust_options=robust_options)
    if leave_one_out is None:
        leave_one_out = True
    if seeds not in SEED_KINDS:
        raise ValueError(f"seeds must be one of {SEED_KINDS}, got {seeds!r}")
    for name, v in (("n_subsets", n_subsets), ("n_random", n_random)):
        if not isinstance(v, numbers.Integral) or isinstance(v, bool) or v < 1:
            raise ValueError(f"{name} must be an int >= 1, got {v!r}")
    if not isinstance(loo_level, numbers.Real) or not 0 < loo_level < 1:
        raise ValueError(f"loo_level must be in (0, 1), got {loo_level!r}")
    # validate weights / sigma / options / scheme once, early, with named errors
    prob = _problem(rays, weights, sigma, sigma_right, options)
    S = _scheme(scheme)
    opts = prob.opts
    seed_rec = int(seed) if isinstance(seed, numbers.Integral) and not isinstance(seed, bool) else None
    gen = quat.as_generator(seed)

    if seeds == "five_point" and options is None:
        # Abandoning slow paths (Rev 2.2) relies on "the minimum ... will almost
        # certainly be reached from some other starting value": true for dense
        # start sets, not for the few five-point solutions.
        opts = dataclasses.replace(opts, abandon_slow=False)
    kind = seeds
    subsets = None
    n_seed_solutions = 0
    b0 = d0 = None
    note = ""
    if kind == "five_point":
        subsets, q0, d0 = _five_point_starts(rays, int(n_subsets), gen, five_point_mode)
        n_seed_solutions = q0.shape[0]
        if n_seed_solutions == 0:
            kind, d0 = "group", None
            note = "; five-point subsets gave no real solution, used group starts"
    if kind == "group":
        opts = prob.opts  # fell back to dense starts: the usual abandoning applies
        q0 = groups.rotation_group(group)
    elif kind == "random":
        q0 = groups.random_rotations(int(n_random), rng=gen)
    t1 = time.perf_counter()

    results = refine_many(rays, q0, b0, d=d0, scheme=S.name, weights=weights, sigma=sigma,
                          sigma_right=sigma_right, options=opts)
    search = _collect(results, opts, S.name, seed_rec)
    best = search.best
    t2 = time.perf_counter()

    loo = None
    if leave_one_out and best is not None and n >= 7:
        loo = _leave_one_out(rays, best, scheme=S.name, weights=weights, sigma=sigma,
                             sigma_right=sigma_right, options=opts, level=loo_level)
    t3 = time.perf_counter()

    if best is not None:
        n_pos_exact = sum(m.mostly_positive and m.status == 2 for m in search.minima)
        status = 1 if (n == 5 and n_pos_exact > 1) else 0
    else:
        status = -1 if search.n_minima else -2
    msg = ESTIMATE_STATUS[status] + note
    if status < 0:
        msg += f" ({search.message})"
    if loo is not None and loo.flagged.any():
        msg += f"; leave-one-out flags pair(s) {', '.join(map(str, loo.outliers))}"
    return EstimateResult(
        best=best, search=search, leave_one_out=loo, success=best is not None, status=status,
        message=msg, seeds=kind, seed=seed_rec, n=n, n_starts=int(q0.shape[0]),
        subsets=subsets, n_seed_solutions=int(n_seed_solutions),
        timings={"seeding": t1 - t0, "refinement": t2 - t1, "leave_one_out": t3 - t2,
                 "total": t3 - t0},
    )


def _relative_orientation_robust(t0, rays, *, seeds, seed, scheme, weights, sigma, sigma_right,
                                 leave_one_out, loo_level, options, five_point_mode,
                                 robust_options) -> EstimateResult:
    """``relative_orientation(..., robust=True)``: argument checks, :func:`_robust`, the result."""
    n = rays.n
    if n < 6:
        raise ValueError(f"robust=True needs at least 6 ray pairs, got {n}")
    if seeds not in SEED_KINDS:
        raise ValueError(f"seeds must be one of {SEED_KINDS}, got {seeds!r}")
    if not isinstance(loo_level, numbers.Real) or not 0 < loo_level < 1:
        raise ValueError(f"loo_level must be in (0, 1), got {loo_level!r}")
    if robust_options is None:
        ro = ROBUST_PRESETS["default"]
    elif isinstance(robust_options, str):
        ro = RobustOptions.preset(robust_options)
    elif isinstance(robust_options, RobustOptions):
        ro = robust_options
    else:
        raise ValueError("robust_options must be a RobustOptions or a preset name, got "
                         f"{type(robust_options).__name__}")
    prob = _problem(rays, weights, sigma, sigma_right, options)
    S = _scheme(scheme)
    if ro.cost != "lmeds" and not prob.sigma_given:
        raise ValueError(f"sigma is required by robust=True with cost {ro.cost!r} (its threshold "
                         "is in units of sigma, the ray-direction standard deviation in radians); "
                         "give sigma or use RobustOptions(cost='lmeds')")
    opts = prob.opts
    if options is None:
        opts = dataclasses.replace(opts, abandon_slow=False)  # one start: not expendable
    mode = five_point_mode
    seed_rec = int(seed) if isinstance(seed, numbers.Integral) and not isinstance(seed, bool) else None
    gen = quat.as_generator(seed)

    refined, rep, t1, t_fp, code = _robust(rays, prob, S, opts, ro, gen, mode, weights, sigma,
                                           sigma_right)
    search = _collect([] if refined is None else [refined], opts, S.name, seed_rec)
    best = search.best
    t2 = time.perf_counter()
    loo = None
    if leave_one_out and best is not None and rep.n_inliers >= 7:
        loo = _leave_one_out(rays, best, scheme=S.name, weights=weights, sigma=sigma,
                             sigma_right=sigma_right, options=opts, level=loo_level,
                             used=rep.inliers)
    t3 = time.perf_counter()
    if code < 0:
        status = code
    elif best is None:
        status = -1 if search.n_minima else -2
    else:
        status = 2 if rep.stop_reason == "max_subsets" else 0
    msg = ESTIMATE_STATUS[status]
    if status in (-1, -2):
        msg += f" ({search.message})"
    msg += (f"; robust: {rep.n_inliers}/{n} inliers ({100 * rep.inlier_ratio:.1f}%) from "
            f"{rep.n_subsets} subsets")
    if loo is not None and loo.flagged.any():
        msg += f"; leave-one-out flags pair(s) {', '.join(map(str, loo.outliers))}"
    return EstimateResult(
        best=best, search=search, leave_one_out=loo, success=best is not None, status=status,
        message=msg, seeds="five_point", seed=seed_rec, n=n, n_starts=rep.n_hypotheses,
        subsets=rep.subsets, n_seed_solutions=rep.n_hypotheses,
        timings={"seeding": t1 - t0, "five_point": t_fp, "refinement": t2 - t1,
                 "leave_one_out": t3 - t2, "total": t3 - t0},
        robust=rep,
    )
