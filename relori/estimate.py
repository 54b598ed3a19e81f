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
   that fail at a Bonferroni-corrected level are flagged -- by exact
   re-solves up to 200 pairs, above by rank-one downdates of the normal
   equations (one Gauss-Newton step per pair, O(n); :class:`LeaveOneOut`).
5. **Honesty checks** (IJCV sections 5, 7, 12).  Fewer than five distinct
   pairs are refused (:func:`count_distinct_pairs`); a rotation alone that
   explains the rays at the noise level (:func:`fit_rotation`, Horn's
   closed-form absolute orientation of the two bundles) means the baseline
   is undetermined: status -5, with the rotation; a condition number
   (:func:`relori.critical.fit_critical_surface`) of ``1/eps`` or more is a
   critical configuration: status -6; another positive minimum that fits
   within the 95 % likelihood region of the best (Bates & Watts 1988, section
   2.3), outside its linear confidence region, is a second interpretation
   the data cannot rule out (near a critical surface, IJCV section 12):
   status -8; ``1/sqrt(eps)`` or more, a baseline
   with an angular standard deviation above 10 degrees, or repeated pairs
   are warnings (:data:`ESTIMATE_WARNINGS`).

Large ``n``: seeding computes the angular distances of the candidates to the
chosen pairs only (memory O(n)); above 5,000 pairs every start is refined on
a random sample of 2,000 pairs first and only the best minima of the sample
on all pairs (``sample_size``), the weights then differentiated in closed
form; with the downdated leave-one-out, time and memory are O(n) (10^6 pairs:
see ``studies/large_n.py``).

With ``robust=True`` steps 1-3 are replaced by random sampling for data with
many gross errors (wrong matches), through the one robust estimator of the
package, :func:`relori.robust.robust_orientation`:

1. **Search.**  Random subsets of five ray pairs solved in rounds by
   :func:`relori.fivepoint.solve_five_point_batch` (every real positive
   solution a hypothesis), scored by the marginalised MSAC cost of their
   Sampson errors with early rejection (SPRT), locally optimised, until the
   probability that some drawn subset had five inliers reaches
   ``confidence`` at the inlier ratio of the best so far (``RobustOptions``:
   ``confidence``, ``min_subsets``, ``max_subsets``, ``threshold``,
   ``batch_size``); without ``sigma`` it also estimates the noise level.
2. **Scoring of the answer.**  The cost of ``RobustOptions.cost``
   (:data:`ROBUST_COSTS`) of the normalised coplanarity errors ``z_i =
   sqrt(w_i) e_i``, ``w_i`` the weights of IJCV (11) (so ``z_i`` is in units
   of ``sigma``), at the search's pose; pairs behind a camera are outliers.
3. **Refinement.**  Horn's iteration on the search's inliers; the inliers
   are re-classified on all pairs at the refined orientation and the
   refinement repeated until the inlier set repeats.  When the search says
   its inliers do not determine the pose (near a critical surface, or a
   chance consistency), the status is -7.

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
7, 9.2, 10, 11, 12.
D.M. Bates and D.G. Watts, "Relative curvature measures of nonlinearity",
J. R. Statist. Soc. B 42 (1980) 1-25 (the curvature test of the checks);
*Nonlinear Regression Analysis and Its Applications*, Wiley (1988), section
2.3 (likelihood regions, the second-interpretation check).
Rev: B.K.P. Horn, "Relative Orientation Revisited" (1990), sections 2.3, 2.4,
3 and Appendices B-C (five pairs, continuation).
"""

from __future__ import annotations

import dataclasses
import inspect
import numbers
import time

import numpy as np

from relori import _distributions as dist
from relori import groups
from relori import quaternion as quat
from relori.coplanarity import closest_approach, triple_products, weights_ijcv
from relori.critical import CriticalFit, fit_critical_surface, perturb
from relori.iterative import (
    IterationOptions,
    OrientationResult,
    SearchResult,
    _check_sigma,
    _collect,
    _estimated_weights,
    _normal_system,
    _problem,
    _scheme,
    best_baseline,
    refine_many,
)
from relori.rays import RayPairs, _check_radians

__all__ = ["SEED_KINDS", "ESTIMATE_STATUS", "ESTIMATE_WARNINGS", "LEAVE_ONE_OUT_METHODS",
           "ROBUST_COSTS", "ROBUST_PRESETS", "LeaveOneOut", "RobustOptions", "RobustReport",
           "RotationFit", "EstimateResult", "relative_orientation", "fit_rotation",
           "count_distinct_pairs", "spread_subsets"]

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
    -5: "pure rotation: a rotation alone explains the rays at the noise level, so the baseline "
        "is undetermined; q and R are the rotation-only fit (rotation), b is None",
    -6: "normal matrix singular to working precision (condition >= 1/eps or infinite): the "
        "minimum is not locally unique, the scene points lie on a critical surface (critical)",
    -7: "the robust search's inliers do not determine the orientation (robust mode: "
        "relori.robust status 4 or 5, near a critical surface or a chance consistency; the "
        "message says which)",
    -8: "two interpretations: another positive minimum fits the rays within the 95 % "
        "likelihood region of the best, outside its linear confidence region, so the data do "
        "not determine the orientation (too few pairs for the noise, or near a critical "
        "surface, IJCV section 12); the best minimum is kept, the message gives both",
}

#: Warnings of :class:`EstimateResult` (``warnings``): the answer stands but is weak.
ESTIMATE_WARNINGS = {
    "duplicate_pairs": "some ray pairs are repeated: the statistics (chi-square, covariance, "
                       "leave-one-out) count the copies as independent observations",
    "baseline_ill_determined": "the angular standard deviation of the baseline direction "
                               "exceeds 10 degrees",
    "near_critical": "condition number >= 1/sqrt(eps), or the relative curvature along the "
                     "flattest direction fails the Bates-Watts test, or the likelihood region "
                     "reaches far beyond the covariance's along the weakest directions: the scene "
                     "is near a critical surface (numerically or at the noise level), the solution "
                     "is weak and its covariance too small along that direction",
}

#: Methods of the leave-one-out check (``leave_one_out`` of :func:`relative_orientation`).
LEAVE_ONE_OUT_METHODS = ("auto", "exact", "downdate", "off")

#: ``leave_one_out="auto"`` re-solves exactly up to this many used pairs, else downdates.
LOO_EXACT_MAX = 200
#: Two-stage refinement (``sample_size=None``): above this many pairs ...
SAMPLE_ABOVE = 5000
#: ... every start is refined on a random sample of this many pairs first.
SAMPLE_SIZE = 2000
#: Baseline directions with an angular standard deviation above this (radians) are flagged.
BASELINE_STD_MAX = float(np.deg2rad(10.0))
#: Condition numbers from here on are "near critical" (half the digits of a step lost).
NEAR_CRITICAL_CONDITION = float(1.0 / np.sqrt(np.finfo(float).eps))
#: Condition numbers from here on (or infinite) are singular to working precision.
SINGULAR_CONDITION = float(1.0 / np.finfo(float).eps)
#: Ray pairs whose unit rays agree to this (every component) are the same pair.
DISTINCT_TOL = 2.0 ** -40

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
        The cost reported for the search's answer (``hypothesis_cost``):
        ``"msac"``: ``sum_i min(z_i^2, threshold^2)`` (Torr & Zisserman
        2000); ``"ransac"``: minus the number of inliers (Fischler & Bolles
        1981); ``"lmeds"``: the median of ``z_i^2`` (Rousseeuw 1984).  The
        search itself is that of :func:`relori.robust.robust_orientation`
        (marginalised MSAC) for every cost.  ``"lmeds"`` needs no ``sigma``:
        the search estimates the noise level and the inliers are the pairs
        with ``|z_i| <= threshold * s``, ``s`` that level (radians).
    threshold : float, default 3.0
        Inlier bound on ``|z_i|`` in units of ``sigma`` (msac, ransac) or of
        the robust scale (lmeds).
    confidence : float, default 0.99
        Stop when ``1 - (1 - eps^5)^k >= confidence`` for the ``k`` subsets
        drawn and the inlier ratio ``eps`` of the best hypothesis so far.
    batch_size : int, default 16
        Largest number of subsets solved per call of
        ``solve_five_point_batch`` (rounds start at 8 and double; the
        stopping rule is checked between rounds).
    min_subsets : int, default 16
        Draw at least this many subsets.
    max_subsets : int, default 500
        Never draw more; when the confidence is not reached by then the
        result has status 2 (the search's ``max_iterations``).
    require_positive : bool, default True
        Pairs with a distance ``alpha_i`` or ``beta_i`` (IJCV (4)) not
        positive under a hypothesis are outliers of it (IJCV section 3:
        the scene is in front of both cameras).
    max_reestimations : int, default 5
        After refining on the inliers, re-classify all pairs at the refined
        orientation and refine again, at most this many times, until the
        inlier set repeats.
    min_separation : float, default 1e-9
        Radians; kept for compatibility: the search skips (and counts as
        drawn) subsets with two left or two right rays within about 1e-15 of
        each other in cosine (a duplicated keypoint), whatever this value.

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
        Whether each recomputation converged (downdate: whether the
        leverage is below 1, so that the downdated system is regular).
    level : float
        Family-wise significance level.
    method : {"exact", "downdate"}
        ``"exact"``: ``n`` refinements, each of the ``n - 1`` other pairs,
        from the full solution (time and memory O(n^2)).  ``"downdate"``: one
        Gauss-Newton step from the full solution with pair ``i`` removed from
        the normal equations by a rank-one (Sherman-Morrison) downdate, with
        the weights held at their full-solution values (time and memory O(n)).
    leverage : ndarray, shape (n,) or None
        Downdate only: ``h_i = w_i j_i^T Q j_i``, the leverage of pair ``i``
        (``j_i`` its row of the Jacobian, ``Q`` the cofactor on the constraint
        surface); the ``h_i`` of the used pairs sum to the five parameters.

    Notes
    -----
    The downdate is the exact leave-one-out of the problem linearised at the
    full solution: with the bordered normal matrix ``K`` of IJCV (34) / Rev
    (28) (``Q`` its parameter block of ``K^-1``) and the gradient zero at
    the minimum, removing pair ``i`` gives

        E_(i) = E - w_i e_i^2 / (1 - h_i),     delta_(i) = w_i e_i Q j_i / (1 - h_i),

    the deleted-residual identities of linear least squares (Sherman-Morrison
    on ``K``).  It differs from the exact re-solve by the curvature of the
    coplanarity errors over ``delta_(i)`` and by the change of the IJCV (11)
    weights; both are second order in the (small) change ``delta_(i)``.

    Examples
    --------
    >>> from relori.rays import synthetic_scene
    >>> s = synthetic_scene(12, rng=5, noise_px=0.5)
    >>> res = relative_orientation(s.rays, seeds="group", seed=0, sigma=0.5 / 800)
    >>> loo = res.leave_one_out
    >>> loo.statistic.shape, list(loo.outliers), loo.method
    ((12,), [], 'exact')
    >>> fast = relative_orientation(s.rays, seeds="group", seed=0, sigma=0.5 / 800,
    ...                             leave_one_out="downdate").leave_one_out
    >>> fast.method, list(fast.outliers), round(float(np.nansum(fast.leverage)), 6)
    ('downdate', [], 5.0)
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
    method: str = "exact"
    leverage: np.ndarray | None = None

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
        Subsets needed for ``confidence`` at the inlier ratio of the search's
        inliers (at most ``10**9``); more than ``n_subsets`` when the budget
        ran out.
    stop_reason : str
        ``"confidence"`` or ``"max_subsets"``.
    scale : float
        Unit of the threshold: 1 (``sigma``, given or estimated) for
        msac/ransac, the noise level the search estimated (radians) for lmeds.
    hypothesis_q, hypothesis_b : ndarray, shapes (4,) and (3,)
        The five-point solution that became the search's best hypothesis
        (before its local optimisation and refinement).
    hypothesis_cost : float
        The cost of ``options.cost`` at the search's pose (for ransac: minus
        its inlier count).
    hypothesis_inliers : ndarray of bool, shape (n,)
        The search's inliers, which the refinement starts from.
    hypothesis_subset : int
        Index into ``subsets`` of the subset ``hypothesis_q`` solves.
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


@dataclasses.dataclass(frozen=True, eq=False)
class RotationFit:
    """Rotation-only fit ``r_i ~ R l_i`` of the ray pairs, and the test whether it suffices.

    When the baseline is zero (or negligible against the distances of the
    scene points) the rays of a pair are parallel after rotation, every
    ``c_i = l'_i x r_i`` of IJCV (26) vanishes at the true rotation and the
    best-baseline matrix ``C = sum w_i c_i c_i^T`` of IJCV (14) is zero: every
    baseline fits equally well (IJCV section 5), the rotation alone is
    determined.  It is found in closed form as the rotation that maximises
    ``sum w_i r_i . (q l_i q*)`` -- absolute orientation of the two bundles
    of unit rays (Horn 1987, section 4: the eigenvector of the largest
    eigenvalue of the 4x4 matrix ``N``).

    Attributes
    ----------
    q : ndarray, shape (4,)
        Rotation (unit quaternion, canonical sign), left -> right frame.
    R : ndarray, shape (3, 3)
        Its matrix.
    residuals : ndarray, shape (n,)
        ``|r_i - R l_i|`` (radians, to first order); NaN for unused pairs.
    error : float
        ``sum w_i |r_i - R l_i|^2`` with ``w_i = 1 / (sigma_l,i^2 + sigma_r,i^2)``
        (``sigma = 1`` when not given): each pair's two components of
        disagreement, in units of their variance.
    dof : int
        ``2 n - 3``.
    variance_factor : float
        ``error / dof``.
    covariance : ndarray, shape (3, 3)
        Of the small rotation ``δω`` (right frame, radians^2):
        ``variance_factor * (sum w_i (I - l'_i l'_i^T))^-1``, the linearised
        least-squares covariance (``r_i - R l_i ~ δω x l'_i``).
    angle_std : float
        ``sqrt(trace(covariance))``: RMS angle error of the rotation.
    chi2_pvalue : float
        Upper-tail p-value of ``error`` against chi-square with ``dof``
        degrees of freedom; NaN without ``sigma``.
    f_statistic, f_pvalue : float
        The rotation-only model against the general one (rotation, baseline
        and a depth per pair): ``F = ((error - E) / (n + 2)) / (E / (n - 5))``
        with ``E`` the IJCV (11)-weighted coplanarity error of the general
        minimum (same ``sigma``), F(n + 2, n - 5) distributed under a pure
        rotation; NaN when not computed (``fit_rotation`` alone, ``n = 5``).
    exact : bool
        The residuals are at rounding level (RMS at most ``exact_rms`` of
        :class:`~relori.iterative.IterationOptions`): a noise-free rotation.
    is_pure_rotation : bool
        The rotation alone is not rejected: ``exact``, or no test available
        rejects it at ``level`` (chi-square with ``sigma``; F when computed).
    level : float
        Significance level of the tests.
    n : int
        Pairs used.

    References
    ----------
    B.K.P. Horn, "Closed-form solution of absolute orientation using unit
    quaternions", J. Opt. Soc. Am. A 4 (1987) 629-642, section 4 (cited in
    IJCV as [20]); IJCV section 5 and (14), (26).
    """

    q: np.ndarray
    R: np.ndarray
    residuals: np.ndarray
    error: float
    dof: int
    variance_factor: float
    covariance: np.ndarray
    angle_std: float
    chi2_pvalue: float
    f_statistic: float
    f_pvalue: float
    exact: bool
    is_pure_rotation: bool
    level: float
    n: int

    def to_dict(self) -> dict:
        """Plain-Python dict for JSON output (NaN as None)."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray):
                v = np.where(np.isfinite(v), v, None).tolist()
            elif isinstance(v, (float, np.floating)):
                v = float(v) if np.isfinite(v) else None
            elif isinstance(v, (np.bool_, np.integer)):
                v = v.item()
            out[f.name] = v
        return out

    def __str__(self) -> str:
        axis, angle = quat.to_axis_angle(self.q)
        return (f"rotation-only fit (n = {self.n}): {np.degrees(angle):.4f} deg about "
                f"{np.array2string(axis, precision=4)}, RMS angle error "
                f"{np.degrees(self.angle_std):.3g} deg; chi-square p = {self.chi2_pvalue:.3g}, "
                f"F p = {self.f_pvalue:.3g}: "
                + ("pure rotation not rejected" if self.is_pure_rotation else "rejected"))

    __repr__ = __str__


def _rotation_fit(rays, sigma_l, sigma_r, sigma_given, used, level, exact_rms,
                  general_error=None):
    """Horn (1987) closed-form rotation on the used unit rays, with its tests."""
    rows = np.flatnonzero(used)
    m = rows.size
    L, Rr = rays.left[rows], rays.right[rows]
    sl = np.broadcast_to(np.asarray(sigma_l, dtype=float), (rays.n,))[rows]
    sr = np.broadcast_to(np.asarray(sigma_r, dtype=float), (rays.n,))[rows]
    w = 1.0 / (sl * sl + sr * sr)
    S = np.einsum("i,ia,ib->ab", w, L, Rr)  # S_ab = sum w l_a r_b (Horn 1987, (40))
    (xx, xy, xz), (yx, yy, yz), (zx, zy, zz) = S
    N = np.array([  # Horn 1987, section 4 (the matrix N)
        [xx + yy + zz, yz - zy, zx - xz, xy - yx],
        [yz - zy, xx - yy - zz, xy + yx, zx + xz],
        [zx - xz, xy + yx, -xx + yy - zz, yz + zy],
        [xy - yx, zx + xz, yz + zy, -xx - yy + zz],
    ])
    q = quat.canonical(np.linalg.eigh(N)[1][:, -1])
    R = quat.to_matrix(q)
    lp = L @ R.T
    res = Rr - lp
    r2 = np.einsum("ij,ij->i", res, res)
    error = float(np.sum(w * r2))
    dof = 2 * m - 3
    vf = error / dof
    A = np.einsum("i,ab->ab", w, np.eye(3)) - np.einsum("i,ia,ib->ab", w, lp, lp)
    with np.errstate(all="ignore"):
        try:
            cof = np.linalg.inv(A)
        except np.linalg.LinAlgError:
            cof = np.full((3, 3), np.inf)
    cov = vf * cof
    exact = bool(np.sqrt(np.mean(r2)) <= exact_rms)
    chi_p = float(dist.chi2_sf(error, dof)) if sigma_given else np.nan
    f_stat = f_p = np.nan
    if general_error is not None and m > 5 and np.isfinite(general_error):
        with np.errstate(all="ignore"):
            f_stat = float(np.float64(error - general_error) / (m + 2)
                           / (np.float64(general_error) / (m - 5)))
        f_p = float(dist.f_sf(f_stat, m + 2, m - 5)) if not np.isnan(f_stat) else np.nan
    rejected = (np.isfinite(chi_p) and chi_p < level) or (np.isfinite(f_p) and f_p < level) \
        or (np.isnan(chi_p) and np.isnan(f_p))
    full = np.full(rays.n, np.nan)
    full[rows] = np.sqrt(r2)
    return RotationFit(
        q=q, R=R, residuals=full, error=error, dof=int(dof), variance_factor=float(vf),
        covariance=cov, angle_std=float(np.sqrt(max(np.trace(cov), 0.0))), chi2_pvalue=chi_p,
        f_statistic=f_stat, f_pvalue=f_p, exact=exact, is_pure_rotation=bool(exact or not rejected),
        level=float(level), n=int(m))


def fit_rotation(left, right=None, *, sigma=None, sigma_right=None,
                 level: float = 0.05) -> RotationFit:
    """Best rotation taking the left rays onto the right ones, as if the baseline were zero.

    Parameters
    ----------
    left, right : array_like, shape (n, 3)
        Corresponding ray directions (any non-zero length), or a
        :class:`~relori.rays.RayPairs` as ``left``; ``n >= 2``.
    sigma, sigma_right : float or array_like of shape (n,), optional
        Standard deviations (radians) of the left and right ray directions
        (each component perpendicular to the ray); enable the chi-square test
        of the rotation-only model.  ``sigma_right`` defaults to ``sigma``.
    level : float, default 0.05
        Significance level of that test.

    Returns
    -------
    RotationFit
        ``f_statistic`` is NaN (it needs the general solution, see
        :func:`relative_orientation`); ``is_pure_rotation`` is decided by the
        chi-square test, or by ``exact`` alone without ``sigma``.

    Raises
    ------
    ValueError
        Naming the argument: bad rays, ``n < 2``, bad ``sigma`` or ``level``.

    Notes
    -----
    Conventions: as :mod:`relori.iterative` (``r ~ q l q*``, right frame).
    The fit maximises ``sum w_i r_i . R l_i`` (equivalently minimises
    ``sum w_i |r_i - R l_i|^2`` for unit rays) in closed form.

    References
    ----------
    B.K.P. Horn, J. Opt. Soc. Am. A 4 (1987) 629-642, section 4; IJCV section 5.

    Examples
    --------
    >>> from relori.rays import random_rays
    >>> left = random_rays(10, rng=0).left
    >>> q = quat.from_axis_angle([0.0, 0.0, 1.0], 0.3)
    >>> fit = fit_rotation(left, quat.rotate(q, left))
    >>> bool(quat.angle_between(fit.q, q) < 1e-12), fit.exact, fit.is_pure_rotation
    (True, True, True)
    """
    rays = _as_pairs(left, right)
    if rays.n < 2:
        raise ValueError(f"left and right must contain at least 2 ray pairs, got {rays.n}")
    if not isinstance(level, numbers.Real) or not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level!r}")
    if sigma is None and sigma_right is not None:
        raise ValueError("sigma_right needs sigma (the left-ray standard deviation) too")
    sl = 1.0 if sigma is None else _check_sigma(sigma, "sigma", rays.n)
    sr = sl if sigma_right is None else _check_sigma(sigma_right, "sigma_right", rays.n)
    return _rotation_fit(rays, sl, sr, sigma is not None, np.ones(rays.n, dtype=bool), level,
                         IterationOptions().exact_rms)


def count_distinct_pairs(left, right=None, *, tol: float = DISTINCT_TOL) -> int:
    """Number of distinct ray pairs: rows whose unit rays differ by more than ``tol``.

    Two pairs are the same when every component of the unit left rays and of
    the unit right rays agrees to within ``tol`` (default ``2^-40``, about
    ``1e-12`` radians: copies of a pair at different lengths agree to a few
    ``eps``).  Time O(n log n), memory O(n).

    Parameters
    ----------
    left, right : array_like, shape (n, 3)
        Ray directions, or a :class:`~relori.rays.RayPairs` as ``left``.
    tol : float, default 2**-40

    Returns
    -------
    int

    Notes
    -----
    Pairs are hashed on a grid of spacing ``tol``; grid cells are exact up
    to their boundaries, so when fewer than 64 cells are occupied their
    representatives are clustered again pairwise (a pair within ``tol`` of
    another is the same), which makes small counts -- the ones that decide
    whether five distinct pairs exist -- exact.

    Examples
    --------
    >>> from relori.rays import random_rays
    >>> r = random_rays(4, rng=0)
    >>> count_distinct_pairs(np.tile(r.left, (5, 1)), 3 * np.tile(r.right, (5, 1)))
    4
    """
    rays = _as_pairs(left, right)
    if not isinstance(tol, numbers.Real) or not np.isfinite(tol) or tol <= 0:
        raise ValueError(f"tol must be a positive finite number, got {tol!r}")
    X = np.hstack([rays.left, rays.right])
    keys = np.ascontiguousarray(np.floor(X / tol).astype(np.int64))
    _, first = np.unique(keys.view(np.dtype((np.void, 48))).ravel(), return_index=True)
    if first.size >= 64:
        return int(first.size)
    reps = X[np.sort(first)]
    close = np.max(np.abs(reps[:, None, :] - reps[None, :, :]), axis=-1) <= tol
    if np.count_nonzero(close) == len(reps):   # no two cells near: each is its own pair
        return int(len(reps))
    from scipy.sparse.csgraph import connected_components  # noqa: PLC0415
    return int(connected_components(close, directed=False)[0])   # unions of near cells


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
    warnings : tuple of str
        Codes of :data:`ESTIMATE_WARNINGS` (the message says more): the
        answer is given, and its status may be a success, but it is weak.
    rotation : RotationFit or None
        The rotation-only fit and its tests (the pure-rotation check).  With
        status -5 (pure rotation) ``res.q`` and ``res.R`` are its ``q`` and
        ``R`` and every other orientation attribute (``b``, ``E`` ...) is
        None: the baseline is undetermined.
    critical : CriticalFit or None
        :func:`relori.critical.fit_critical_surface` at the solution (IJCV
        weights): the flattest direction, its critical surface, the
        condition number from the singular values of the weighted Jacobian.
    n_distinct : int or None
        Distinct ray pairs (:func:`count_distinct_pairs`).
    sample_size : int or None
        Two-stage refinement: the number of pairs of the random sample on
        which every start was refined first; None for one stage.
    sample_search : SearchResult or None
        The minima found on that sample (the starts of the second stage).
    sigma_estimated : float or None
        With ``robust=True`` and no ``sigma``: the ray-direction standard
        deviation (radians) estimated by :func:`relori.robust.robust_orientation`
        from its inliers and used for the robust cost and the refinement (the
        chi-square test is then not independent of the data).
    curvature : float
        Relative curvature (Bates & Watts 1980) of the whitened coplanarity
        errors along the flattest direction of ``critical``:
        ``s |e''| / |e'|^2``, ``s`` the standard error of unit weight.  With
        ``curvature * sqrt(F(5, n - 5; 0.95)) > 1/2`` the linear
        approximation behind the covariance fails in that direction (the
        points are near a critical surface at the noise level): warning
        ``"near_critical"``.  NaN when not computed.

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
    warnings: tuple = ()
    rotation: RotationFit | None = None
    critical: CriticalFit | None = None
    n_distinct: int | None = None
    sample_size: int | None = None
    sample_search: SearchResult | None = None
    curvature: float = float("nan")
    sigma_estimated: float | None = None

    def __getattr__(self, name):
        if name in _DELEGATED:
            best = object.__getattribute__(self, "best")
            if best is None:
                rot = object.__getattribute__(self, "rotation")
                if name in ("q", "R") and rot is not None and \
                        object.__getattribute__(self, "status") == PURE_ROTATION:
                    return getattr(rot, name)
                return None
            return getattr(best, name)
        raise AttributeError(f"{type(self).__name__!s} has no attribute {name!r}")

    @property
    def baseline_std(self) -> float | None:
        """Angular standard deviation (radians) of the baseline direction: the square root of
        the largest eigenvalue of the ``δb`` block of the covariance; None without a solution."""
        if self.best is None:
            return None
        return _baseline_std(self.best.covariance)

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
            "warnings": list(self.warnings),
            "sigma_estimated": self.sigma_estimated,
            "rotation": None if self.rotation is None else self.rotation.to_dict(),
            "critical": None if self.critical is None else {
                "condition": _finite_or_none(self.critical.condition),
                "form": self.critical.surface.form,
                "direction": self.critical.direction.tolist(),
                "singular_values": self.critical.singular_values.tolist()},
            "baseline_std": _finite_or_none(self.baseline_std),
            "curvature": _finite_or_none(self.curvature),
            "n_distinct": self.n_distinct,
            "sample_size": self.sample_size,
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
        elif self.status == PURE_ROTATION and self.rotation is not None:
            rows.append("  " + str(self.rotation))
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

PURE_ROTATION = -5
SINGULAR = -6
TWO_INTERPRETATIONS = -8


def _finite_or_none(v):
    return float(v) if v is not None and np.isfinite(v) else None


def _baseline_std(cov) -> float:
    """sqrt of the largest eigenvalue of the 3x3 δb block (NaN if not finite)."""
    c = np.asarray(cov)[:3, :3]
    if not np.all(np.isfinite(c)):
        return float("nan")
    return float(np.sqrt(max(np.linalg.eigvalsh(0.5 * (c + c.T))[-1], 0.0)))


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
    gross error can do.  Only the distances of the candidates to the (at most
    four) pairs already chosen are computed: time O(k n), memory O(n).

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
    L, R = rays.left, rays.right
    used = np.zeros(n)
    out: list = []
    seen = set()
    for _ in range(4 * k):
        if len(out) >= k:
            break
        least = np.flatnonzero(used == used.min())
        chosen = [int(gen.choice(least))]
        while len(chosen) < 5:
            # the angular distances of the candidates to the chosen pairs only:
            # memory O(n), no n x n matrix
            avail = np.ones(n, dtype=bool)
            avail[chosen] = False
            cand = np.flatnonzero(avail & (used == used[avail].min()))
            ang = np.arccos(np.clip(L[cand] @ L[chosen].T, -1, 1))
            ang += np.arccos(np.clip(R[cand] @ R[chosen].T, -1, 1))
            score = np.min(ang, axis=1)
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
    p = dist.f_sf(F, 1, dof)
    rot = np.array([quat.angle_between(r.q, best.q) for r in res])
    base = np.array([np.arccos(np.clip(r.b @ best.b, -1.0, 1.0)) for r in res])
    conv = np.array([r.success for r in res], dtype=bool)
    flagged = (p < level / m) & conv
    return LeaveOneOut(
        error=full(err, np.nan), variance_factor=full(vf, np.nan), statistic=full(F, np.nan),
        pvalue=full(p, np.nan), flagged=full(flagged, False), rotation_change=full(rot, np.nan),
        baseline_change=full(base, np.nan), converged=full(conv, False), level=float(level),
    )


def _leave_one_out_downdate(rays, best, prob, S, *, level, used=None):
    """Leave-one-out by rank-one downdates of the normal equations at ``best``: O(n).

    See :class:`LeaveOneOut` (Notes) for the formulas; NaN for unused pairs.
    """
    n = rays.n
    used = np.ones(n, dtype=bool) if used is None else np.asarray(used, dtype=bool)
    rows = np.flatnonzero(used)
    m = rows.size
    q, x = S.state(best.q[None], best.b[None])
    W = np.where(used, best.weights, 0.0)[None]
    K, _, _, _, scale = _normal_system(S, prob, q, x, W)
    e, J = S.linearise(prob, q, x)
    p = S.n_params
    with np.errstate(all="ignore"):
        try:
            Kinv = np.linalg.inv(K[0])
        except np.linalg.LinAlgError:
            Kinv = np.linalg.pinv(K[0])
    Q = Kinv[:p, :p] / scale[0]   # cofactor of the parameters, true weights
    Q = 0.5 * (Q + Q.T)
    Jm, em, wm = J[0, rows], e[0, rows], W[0, rows]
    del J, e
    A = Jm @ Q                                   # a_i = Q j_i
    h = wm * np.einsum("ij,ij->i", A, Jm)        # leverages
    with np.errstate(all="ignore"):
        drop = wm * em * em / (1.0 - h)          # E - E_(i)
        delta = (wm * em / (1.0 - h))[:, None] * A
    err = best.error - drop
    dof = m - 6
    vf = err / dof
    with np.errstate(divide="ignore", invalid="ignore"):
        F = np.maximum(drop, 0.0) / vf
    F = np.where(np.isfinite(F), F, np.inf)
    pv = dist.f_sf(F, 1, dof)
    T = S.to_bw(q, np.asarray(best.b)[None])[0]   # (δb, δω) from the scheme's increments
    bw = delta @ T.T
    rot = np.linalg.norm(bw[:, 3:], axis=1)
    base = np.linalg.norm(bw[:, :3], axis=1)
    conv = np.isfinite(err) & (h < 1.0) & np.all(np.isfinite(bw), axis=1)
    flagged = (pv < level / m) & conv

    def full(values, fill):
        out = np.full(n, fill, dtype=bool if isinstance(fill, bool) else float)
        out[rows] = values
        return out

    return LeaveOneOut(
        error=full(err, np.nan), variance_factor=full(vf, np.nan), statistic=full(F, np.nan),
        pvalue=full(pv, np.nan), flagged=full(flagged, False), rotation_change=full(rot, np.nan),
        baseline_change=full(base, np.nan), converged=full(conv, False), level=float(level),
        method="downdate", leverage=full(h, np.nan),
    )


def _loo_method(leave_one_out, robust: bool) -> str:
    """Resolve ``leave_one_out`` to one of LEAVE_ONE_OUT_METHODS (ValueError if unknown)."""
    if leave_one_out is None:
        return "off" if robust else "auto"
    if leave_one_out is True:
        return "auto"
    if leave_one_out is False:
        return "off"
    if isinstance(leave_one_out, str) and leave_one_out in LEAVE_ONE_OUT_METHODS:
        return leave_one_out
    raise ValueError(f"leave_one_out must be a bool, None or one of {LEAVE_ONE_OUT_METHODS}, "
                     f"got {leave_one_out!r}")


def _run_leave_one_out(method, rays, best, prob, S, *, weights, sigma, sigma_right, opts, level,
                       used=None):
    m = rays.n if used is None else int(np.sum(used))
    if method == "exact" or (method == "auto" and m <= LOO_EXACT_MAX):
        return _leave_one_out(rays, best, scheme=S.name, weights=weights, sigma=sigma,
                              sigma_right=sigma_right, options=opts, level=level, used=used)
    return _leave_one_out_downdate(rays, best, prob, S, level=level, used=used)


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


def _robust(rays, prob, S, opts, ro: RobustOptions, gen, mode, weights, sigma, sigma_right):
    """The search of :func:`relori.robust.robust_orientation`, then Horn's refinement on its inliers.

    One robust code path: the subsets, the five-point hypotheses, their
    scores, the local optimisation, the confidence rule and the noise level
    (without ``sigma``, or for lmeds) are those of ``robust_orientation``
    (``confidence``, ``max_subsets``, ``min_subsets``, ``threshold`` and
    ``batch_size`` from ``ro``).  From its pose and inliers the chosen scheme
    refines on the inliers, re-classifying all pairs by their IJCV (11)
    normalised errors at ``threshold`` (times the robust scale for lmeds)
    until the inlier set repeats.  Without ``sigma`` (msac, ransac) the
    noise level the search estimated (the median over the rays) is used as
    ``sigma``.  Returns ``(refined, report, t1, t_fp, code, sigma_estimated,
    prob, found)`` (``found``: the :class:`~relori.robust.RobustPoseResult`);
    ``code`` -3: no hypothesis, -4: the refinement failed, else 0.

    Raises
    ------
    ValueError
        Without ``sigma`` (msac, ransac), when the search does not determine
        the noise level.
    """
    from relori.robust import robust_orientation  # noqa: PLC0415 (robust imports this module)

    n = rays.n
    given = prob.sigma_given and ro.cost != "lmeds"
    sl = np.broadcast_to(np.asarray(prob.sigma_l, dtype=float), (n,))
    sr = np.broadcast_to(np.asarray(prob.sigma_r, dtype=float), (n,))
    found = robust_orientation(rays.left, rays.right, sigma=sl if given else None,
                               sigma_right=sr if given else None, confidence=ro.confidence,
                               max_iterations=ro.max_subsets, min_iterations=ro.min_subsets,
                               threshold=ro.threshold, batch_size=ro.batch_size,
                               seed=int(gen.integers(2**63)))
    t1 = time.perf_counter()
    t_fp = found.timings["solve"]
    has_pose = found.status != -1 and np.all(np.isfinite(found.hypothesis_R))
    sigma_estimated = None
    scale = 1.0
    if not prob.sigma_given:
        if ro.cost == "lmeds":          # the threshold's unit: the robust scale (radians)
            scale = float(np.median(found.sigma))
        else:                           # no threshold to guess: the estimated noise level
            if not np.isfinite(found.scale) or found.n_inliers < 6:
                raise ValueError("sigma: not given, and the data do not determine it (the robust "
                                 f"estimator found {found.n_inliers} inliers: {found.message}); "
                                 "give sigma")
            sigma_estimated = sigma = float(np.median(found.sigma))
            prob = _problem(rays, weights, sigma, None, opts)
    if has_pose:
        # from the search's pose; a pure rotation (status 2) has no baseline: from its best
        # five-point hypothesis, and the checks of the answer say what it is
        q0, b0 = (found.q, found.b) if np.all(np.isfinite(found.t)) else \
            (quat.canonical(quat.from_matrix(found.hypothesis_R)), -found.hypothesis_t)
        z = _normalised_errors(rays, q0[None], b0[None], prob.sigma_l, prob.sigma_r,
                               ro.require_positive)[0]
        cost = -float(found.n_inliers) if ro.cost == "ransac" else float(_costs(z[None], ro)[0][0])
    hq = quat.canonical(quat.from_matrix(found.hypothesis_R)) \
        if np.all(np.isfinite(found.hypothesis_R)) else None

    def report(inliers, residuals, reest, converged):
        m = int(inliers.sum())
        return RobustReport(
            inliers=inliers, n_inliers=m, inlier_ratio=m / n, residuals=residuals,
            n_subsets=found.n_iterations, n_batches=found.n_rounds,
            n_hypotheses=found.n_hypotheses, n_empty_subsets=found.n_empty_subsets,
            required_subsets=int(min(found.required_iterations, 10**9)),
            stop_reason="confidence" if found.confidence_reached else "max_subsets",
            scale=scale if has_pose else float("nan"), hypothesis_q=hq,
            hypothesis_b=None if hq is None else -found.hypothesis_t,
            hypothesis_cost=cost if has_pose else float("nan"),
            hypothesis_inliers=found.inliers if has_pose else None,
            hypothesis_subset=found.hypothesis_subset, subsets=found.subsets,
            reestimations=reest, converged=converged,
            five_point_mode=str(mode if mode is not None else "parameter"), options=ro)

    if not has_pose:
        none = np.zeros(n, dtype=bool)
        return (None, report(none, np.full(n, np.inf), 0, False), t1, t_fp, -3, sigma_estimated,
                prob, found)
    thr = ro.threshold * scale
    mask = found.inliers.copy()
    res = res_mask = None
    reest = 0
    converged = False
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
        return None, report(mask, z, 0, False), t1, t_fp, -4, sigma_estimated, prob, found
    return res, report(res_mask, z, reest, converged), t1, t_fp, 0, sigma_estimated, prob, found


# ---------------------------------------------------------------------------
# the estimator


def _general_error(rays, prob, q, b, used):
    """IJCV (11)-weighted coplanarity error at (q, b) over the used pairs (given sigma or 1)."""
    mask = used.astype(float)[None]
    W = _estimated_weights(prob, np.asarray(q)[None], np.asarray(b)[None], mask)[0]
    t = triple_products(rays, q, b)
    return float(np.sum(W * t * t))


def _assess(rays, prob, best, search, used, n_distinct, level):
    """The honesty checks of IJCV sections 5, 7 and 12 at the answer.

    Returns ``(status or None, warnings, notes, rotation, critical, curvature)``: a status
    that replaces the search's (pure rotation, singular), warning codes and
    the sentences for the message.
    """
    warnings, notes = [], []
    n_used = int(np.sum(used))
    ref = best
    if ref is None and search.minima:
        ref = min(search.minima, key=lambda m: m.error)
    args = (rays, prob.sigma_l, prob.sigma_r, prob.sigma_given, used, level, prob.opts.exact_rms)
    if ref is not None:
        q_ref, b_ref = ref.q, ref.b
    else:  # nothing converged: the best baseline for the rotation-only fit (IJCV section 5)
        q_ref = _rotation_fit(*args).q
        b_ref = best_baseline(rays, q_ref, weights=used.astype(float)).b
    rot = _rotation_fit(*args, general_error=_general_error(rays, prob, q_ref, b_ref, used))
    if n_distinct < rays.n:
        warnings.append("duplicate_pairs")
        notes.append(f"{rays.n - n_distinct} repeated ray pair(s): {n_distinct} distinct of "
                     f"{rays.n}")
    if rot.is_pure_rotation:
        why = ("the residuals of the rotation alone are at rounding level" if rot.exact else
               f"the rotation alone is not rejected (chi-square p = {rot.chi2_pvalue:.3g}, "
               f"F p = {rot.f_pvalue:.3g} at level {level:g})")
        notes.append(f"{why}; rotation RMS angle error {np.degrees(rot.angle_std):.3g} deg")
        return PURE_ROTATION, warnings, notes, rot, None, float("nan")
    if best is None or n_used < 5:
        return None, warnings, notes, rot, None, float("nan")
    crit = fit_critical_surface(rays, best.q, best.b, weights=np.where(used, best.weights, 0.0))
    cond = max(crit.condition, best.condition)
    cond = cond if np.isfinite(cond) else np.inf
    status = None
    where = (f"condition {cond:.3g}, flattest direction's critical surface a "
             f"{crit.surface.form.replace('_', ' ')}")
    if cond >= SINGULAR_CONDITION:
        status = SINGULAR
        notes.append(where)
    elif cond >= NEAR_CRITICAL_CONDITION:
        warnings.append("near_critical")
        notes.append(f"near-critical: {where}")
    kappa = _relative_curvature(rays, best, crit, used)
    if status is None and "near_critical" not in warnings and np.isfinite(kappa) and n_used > 5:
        if _curvature_fails(kappa, n_used):
            warnings.append("near_critical")
            notes.append(f"near-critical at the noise level: relative curvature {kappa:.3g} along "
                         f"the flattest direction (critical surface a "
                         f"{crit.surface.form.replace('_', ' ')}), the covariance understates "
                         "the uncertainty there")
    if status is None and "near_critical" not in warnings and n_used > 5:
        reach = _profile_reach(rays, prob, best, used)
        if reach is not None:
            warnings.append("near_critical")
            notes.append(reach)
    if status is None:
        alt = _second_interpretation(best, search, n_used, prob.sigma_given)
        if alt is not None:
            status = TWO_INTERPRETATIONS
            notes.append(alt)
    std_b = _baseline_std(best.covariance)
    if std_b > BASELINE_STD_MAX:
        warnings.append("baseline_ill_determined")
        notes.append(f"baseline ill-determined: angular standard deviation "
                     f"{np.degrees(std_b):.3g} deg")
    return status, warnings, notes, rot, crit, kappa


_quantile = dist.quantile


def _likelihood_rise(S, m, level=0.95, p=5):
    """How far above the least squared error ``S`` (``m`` pairs, ``p`` parameters) the
    ``level`` likelihood confidence region reaches: ``S p / (m - p) F(p, m - p; level)``
    (Bates & Watts 1988, section 2.3, the variance estimated from the residuals)."""
    return S * p / (m - p) * _quantile("f", level, p, m - p)


def _curvature_fails(kappa, m, p=5):
    """Bates & Watts (1980), section 2.5: the relative curvature ``kappa`` (``m`` pairs, ``p``
    parameters) makes the linear approximation fail within the 95 % region,
    ``kappa sqrt(F(p, m - p; 0.95)) > 1/2``."""
    return kappa * np.sqrt(_quantile("f", 0.95, p, m - p)) > 0.5


def _second_interpretation(best, search, n_used, sigma_given, level=0.95):
    """A second interpretation of the rays among the search's other positive minima, or None.

    Another positive minimum ``(q', b')`` of squared error ``S'`` is a
    second interpretation of the data when it lies in the ``level``
    likelihood region of the best minimum (error ``S``, ``m`` pairs used,
    ``p = 5`` parameters; Bates & Watts 1988, section 2.3): ``S' - S <= S p /
    (m - p) F(p, m - p; level)`` (the variance estimated from the residuals),
    or, with ``sigma`` given (the errors in units of a known variance),
    ``S' - S <= chi2(p; level)`` when that is larger -- unless the best
    minimum is exact (residuals at rounding level: then the data, not the
    stated noise, bound the answer; another exact positive minimum is then a second
    interpretation too: noise-free rays of a plane have two, Longuet-Higgins 1984); while it
    lies outside the linear confidence
    region of the best, ``delta^T C^+ delta > chi2(p; level)`` (``delta =
    (b' - b, omega)``, ``omega`` the rotation vector of ``q' q*``, ``C`` the
    covariance): not the same answer at the noise level, but one the data
    cannot tell from it.  Near a critical surface two interpretations fit
    the same rays (IJCV section 12), and which of them is the least-squares
    minimum is a matter of the noise.  Returns the sentence for the message.
    """
    if n_used <= 5 or not np.all(np.isfinite(best.covariance)):
        return None
    rise = _likelihood_rise(best.error, n_used, level)
    chi = _quantile("chi2", level, 5)
    if sigma_given and best.status != 2:          # 2: exact, the residuals at rounding level
        rise = max(rise, chi)
    Cp = np.linalg.pinv(0.5 * (best.covariance + best.covariance.T), hermitian=True)
    for m in search.minima:
        both_exact = best.status == 2 and m.status == 2      # two exact fits: the plane's two
        if m is best or not m.mostly_positive or (m.error - best.error > rise and not both_exact):
            continue
        dq = quat.canonical(quat.multiply(m.q, quat.conjugate(best.q)))
        axis, angle = quat.to_axis_angle(dq)
        delta = np.concatenate([m.b - best.b, np.asarray(axis, dtype=float) * float(angle)])
        if float(delta @ Cp @ delta) <= chi:
            continue
        dr = float(np.degrees(angle))
        db = float(np.degrees(np.arccos(np.clip(m.b @ best.b, -1.0, 1.0))))
        fit = ("both exactly (residuals at rounding level, as the two interpretations of a "
               "plane's rays have)" if both_exact else
               f"alike: squared errors {best.error:.4g} and {m.error:.4g}, {100 * level:g} % "
               f"likelihood region up to {best.error + rise:.4g}")
        return (f"two interpretations {dr:.3g} deg (rotation) and {db:.3g} deg (baseline) "
                f"apart fit the {n_used} pairs {fit}: the data do not tell them apart (too few "
                f"pairs for the noise, or near a critical surface)")
    return None


def _relative_curvature(rays, best, crit, used, h=1e-3):
    """Bates & Watts relative curvature of the whitened errors along the flattest direction.

    ``kappa = s |e''(0)| / |e'(0)|^2`` for ``e(t) = sqrt(w) t(q_t, b_t)`` with
    ``(q_t, b_t)`` moved a distance ``t`` along ``crit.direction``
    (:func:`relori.critical.perturb`), ``s^2`` the variance factor, second
    differences with step ``h``; NaN when not defined (``n = 5``).
    """
    s2 = best.variance_factor
    if not np.isfinite(s2) or s2 <= 0:
        return float("nan")
    v = crit.direction
    qt, bt = perturb(best.q, best.b, v[:3], v[3:], [-h, 0.0, h])
    e = np.sqrt(np.where(used, best.weights, 0.0)) * triple_products(rays, qt, bt)
    d1 = np.linalg.norm(e[2] - e[0]) / (2 * h)
    d2 = np.linalg.norm(e[2] - 2 * e[1] + e[0]) / (h * h)
    with np.errstate(all="ignore"):
        return float(np.sqrt(s2) * d2 / (d1 * d1))


def _profile_reach(rays, prob, best, used, level=0.95):
    """The sentence for a likelihood region that reaches far beyond the covariance's, or None.

    The Sampson errors of :mod:`relori.robust` with the noise levels of the
    problem (the IJCV (11) errors to first order), refined from ``best`` on
    the used pairs (a few Gauss-Newton steps: the two minima differ at second
    order), and :func:`relori.robust._profile_reach` there at the ``level``
    likelihood region (``S p / (m - p) F``, or ``chi2(p)`` with ``sigma``
    given when larger): a reach of ``relori.robust._REACH`` or more means the
    region runs along a flat or bent valley out of the covariance's ellipsoid
    -- near a critical surface, where the error grows as the fourth power
    (IJCV section 12) and the relative curvature at the solution can be
    small.
    """
    from relori import robust as rb  # noqa: PLC0415 (relori.robust imports this module)

    n = rays.n
    sl = np.broadcast_to(np.asarray(prob.sigma_l, dtype=float), (n,))[used]
    sr = np.broadcast_to(np.asarray(prob.sigma_r, dtype=float), (n,))[used]
    L, Rr, vl, vr = rays.left[used], rays.right[used], sl * sl, sr * sr
    nb = float(np.linalg.norm(best.b))
    if not (nb > 0 and np.all(np.isfinite(vl + vr)) and np.all(vl + vr > 0)):
        return None
    R, t, S, _ = rb._gauss_newton(quat.to_matrix(best.q), -np.asarray(best.b) / nb, L, Rr, vl, vr,
                                  lambda z: np.ones_like(z), 5)
    m = int(np.sum(used))
    rise = _likelihood_rise(S, m, level)
    if prob.sigma_given and best.status != 2:
        rise = max(rise, _quantile("chi2", level, 5))
    if not rise > 0:
        return None
    reach, (rot, trans), _ = rb._profile_reach(R, t, L, Rr, vl, vr, rise)
    if not reach >= rb._REACH:
        return None
    return (f"near-critical: along the weakest directions the {100 * level:g} % likelihood region "
            f"reaches {reach:.3g} times as far as the covariance says (poses {reach:.3g} times its "
            f"radius away fit as well; within the region the rotation moves up to "
            f"{np.degrees(rot):.3g} deg and the baseline up to {np.degrees(trans):.3g} deg): the "
            "covariance understates the uncertainty")


def _sample_stage(sample_size, n):
    """Pairs of the first refinement stage (n: one stage)."""
    if sample_size is None:
        return SAMPLE_SIZE if n > SAMPLE_ABOVE else n
    if not isinstance(sample_size, numbers.Integral) or isinstance(sample_size, bool) \
            or sample_size < 5:
        raise ValueError(f"sample_size must be None or an int >= 5, got {sample_size!r}")
    return min(int(sample_size), n)


def _subset_arg(v, idx, n):
    """Per-pair arrays (sigma, weights) restricted to ``idx``; strings and scalars as they are."""
    if v is None or isinstance(v, str) or np.ndim(v) == 0:
        return v
    a = np.asarray(v)
    return a[idx] if a.ndim == 1 and a.shape[0] == n else a



def relative_orientation(left, right=None, *, seeds: str = "five_point", seed=None,
                         scheme: str = "rev", weights="ijcv", sigma=None, sigma_right=None,
                         n_subsets: int = 4, group: str = "icosahedral", n_random: int = 30,
                         leave_one_out: bool | None = None, loo_level: float = 0.01,
                         options: IterationOptions | str | None = None,
                         five_point_mode: str | None = None, robust: bool = False,
                         robust_options: RobustOptions | str | None = None,
                         sample_size: int | None = None) -> EstimateResult:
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
    leave_one_out : bool or {"auto", "exact", "downdate", "off"}, optional
        Recompute without each pair in turn and flag gross errors (needs
        ``n >= 7`` used pairs; asking for it explicitly with fewer raises).
        ``"exact"``: ``n`` refinements of ``n - 1`` pairs (O(n^2) time and
        memory); ``"downdate"``: one Gauss-Newton step per pair by a
        rank-one downdate of the normal equations (O(n), see
        :class:`LeaveOneOut`); ``"auto"`` (or True): exact up to
        :data:`LOO_EXACT_MAX` (200) used pairs, downdate above; ``"off"``
        (or False).  Default None: ``"auto"``, except ``"off"`` in robust
        mode (where it runs over the inliers only).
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
        docstring): the search of :func:`relori.robust.robust_orientation`
        (random five-pair subsets drawn from ``seed``, solved in rounds,
        scored, locally optimised, adaptive stopping at the chosen
        confidence; :class:`RobustOptions`), then Horn's iteration
        (``scheme``, ``weights``, ``options``) on its inliers.  ``seeds``,
        ``n_subsets``, ``group`` and ``n_random`` are not used.  Needs ``n
        >= 6``.  Without ``sigma`` (msac and ransac costs) the noise level
        the search estimates (MAD of its inliers' normalised errors) is used
        as ``sigma``; ``sigma_estimated`` and the message say so.
    robust_options : RobustOptions or str, optional
        Settings or a preset name (:data:`ROBUST_PRESETS`); the
        ``"default"`` preset if None.
    sample_size : int, optional
        Two-stage refinement: every start is refined on a random sample of
        this many pairs (drawn from ``seed``; the five-point subsets are
        drawn from it too), then the distinct positive minima of the sample
        within twice its least error (at most three) are refined on all
        pairs.  Default None: :data:`SAMPLE_SIZE` (2000) pairs when ``n >``
        :data:`SAMPLE_ABOVE` (5000), one stage on all pairs otherwise; an
        int ``>= n`` means one stage.  Not used in robust mode.

    Returns
    -------
    EstimateResult
        ``success`` False (with a message) when no positive minimum is found;
        the orientation attributes are then None.  Checked at the answer
        (``status``, ``warnings``, ``message``):

        * *pure rotation* (status -5, not a success): a rotation alone
          explains the rays at the noise level (:class:`RotationFit`:
          residuals at rounding level, or neither the chi-square test of the
          rotation-only model with ``sigma`` nor its F test against the
          general minimum rejects it at ``options.chi2_level``).  The
          baseline is undetermined (IJCV section 5); ``q`` and ``R`` are the
          rotation-only fit, ``res.rotation.angle_std`` its accuracy.
        * *singular* (status -6, not a success; the minimum is kept): the
          condition number (the larger of
          :func:`relori.critical.fit_critical_surface`'s, from the singular
          values of the weighted Jacobian, and ``best.condition``) is infinite
          or at least ``1/eps``: the points are on a critical surface to
          working precision (IJCV section 12), the minimum is not locally
          unique.
        * warning ``"near_critical"``: condition at least ``1/sqrt(eps)``
          (6.7e7) -- a Gauss-Newton step loses half the digits, and data
          errors are amplified by ``sqrt(condition)`` along the flattest
          direction (generic scenes: about 1e4, critical_surfaces study);
          or near a critical surface at the noise level: the relative
          curvature along the flattest direction fails the Bates-Watts
          test (``res.curvature``), so that the covariance understates the
          uncertainty there.  ``res.critical`` gives the direction and its
          surface.
        * *two interpretations* (status -8, not a success; the best minimum
          is kept): another positive minimum of the search lies in the 95 %
          likelihood region of the best (its squared error within
          ``S p / (m - p) F(p, m - p; 0.95)`` of it, or within ``chi2(5;
          0.95)`` with ``sigma`` given, unless the best is exact) and outside
          the best's linear 95 % confidence region: the data do not tell the
          two apart -- near a critical surface (IJCV section 12: two
          interpretations of the same rays), or too few pairs for the noise.
          The message gives their separation and errors.
        * *undetermined in robust mode* (status -7, not a success; the
          minimum is kept): :func:`relori.robust.robust_orientation` found
          that its inliers do not determine the pose (its status 4: a second
          interpretation in the 95 % likelihood region, near a critical
          surface at the noise level, or a large standard deviation; its
          status 5: a chance consistency); the message gives its reason.
        * warning ``"baseline_ill_determined"``: the baseline's angular
          standard deviation (:attr:`EstimateResult.baseline_std`, from the
          covariance) exceeds :data:`BASELINE_STD_MAX` (10 degrees).
        * warning ``"duplicate_pairs"``: repeated pairs (fewer than five
          distinct ones raise).

        Robust mode: ``robust``
        (a :class:`RobustReport`), ``inliers``, ``inlier_ratio`` and
        ``n_subsets_drawn``; the diagnostics of the refined solution
        (``error``, ``variance_factor``, ``chi2_*``, ``covariance``) are
        those of the inliers.

    Raises
    ------
    ValueError
        Naming the argument: rays not of shape (n, 3), not finite, zero,
        unequal counts, ``n < 5`` or fewer than 5 distinct pairs
        (:func:`count_distinct_pairs`); unknown ``seeds``, ``scheme`` or
        ``weights``; a bad ``seed``; bad ``sigma``, ``sigma_right`` (not
        positive, or above :data:`relori.rays.MAX_SIGMA_RADIANS`, 0.05 rad:
        a pixel value), ``n_subsets``, ``n_random``, ``loo_level``;
        ``robust=True`` with ``n < 6``, or without ``sigma`` on data whose
        noise level the robust estimator cannot determine; bad
        ``robust_options``.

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
    IJCV sections 5, 7, 9.2, 10, 11, 12; Rev sections 2.3, 2.4, 3; Horn, J. Opt. Soc. Am. A 4
    (1987) 629-642 (rotation-only fit); Bates & Watts, JRSS B 42 (1980) 1-25 (curvature).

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

    A pure rotation: the rotation is returned, the baseline is not (status -5):

    >>> right = quat.rotate(s.q, s.rays.left)
    >>> rot = relative_orientation(s.rays.left, right, seeds="group", seed=0)
    >>> rot.success, rot.status, rot.b is None, bool(quat.angle_between(rot.q, s.q) < 1e-12)
    (False, -5, True, True)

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
    quat.check_seed(seed, "seed")
    rays = _as_pairs(left, right)
    n = rays.n
    if n < 5:
        raise ValueError(f"left and right must contain at least 5 ray pairs, got {n}")
    for name, s in (("sigma", sigma), ("sigma_right", sigma_right)):
        if s is not None:
            _check_radians(_check_sigma(s, name, n), name)
    n_distinct = count_distinct_pairs(rays)
    if n_distinct < 5:
        raise ValueError(f"left and right must contain at least 5 distinct ray pairs, got "
                         f"{n_distinct} distinct among {n}")
    method = _loo_method(leave_one_out, robust)
    if robust:
        return _relative_orientation_robust(
            t0, rays, seeds=seeds, seed=seed, scheme=scheme, weights=weights, sigma=sigma,
            sigma_right=sigma_right, leave_one_out=method, loo_level=loo_level,
            options=options, five_point_mode=five_point_mode, robust_options=robust_options,
            n_distinct=n_distinct)
    if seeds not in SEED_KINDS:
        raise ValueError(f"seeds must be one of {SEED_KINDS}, got {seeds!r}")
    for name, v in (("n_subsets", n_subsets), ("n_random", n_random)):
        if not isinstance(v, numbers.Integral) or isinstance(v, bool) or v < 1:
            raise ValueError(f"{name} must be an int >= 1, got {v!r}")
    if not isinstance(loo_level, numbers.Real) or not 0 < loo_level < 1:
        raise ValueError(f"loo_level must be in (0, 1), got {loo_level!r}")
    if leave_one_out not in (None, "auto", "off", False) and n < 7:
        raise ValueError(f"leave_one_out={leave_one_out!r} needs at least 7 ray pairs, got {n}")
    n_stage = _sample_stage(sample_size, n)
    # validate weights / sigma / options / scheme once, early, with named errors
    prob = _problem(rays, weights, sigma, sigma_right, options)
    S = _scheme(scheme)
    opts = prob.opts
    seed_rec = int(seed) if isinstance(seed, numbers.Integral) and not isinstance(seed, bool) else None
    gen = quat.as_generator(seed, "seed")

    if seeds == "five_point" and options is None:
        # Abandoning slow paths (Rev 2.2) relies on "the minimum ... will almost
        # certainly be reached from some other starting value": true for dense
        # start sets, not for the few five-point solutions.
        opts = dataclasses.replace(opts, abandon_slow=False)
    # Two stages for large n: every start on a random sample, then the best
    # minima of the sample on all pairs (memory and time O(starts x sample + n)).
    sample = None
    stage_rays, stage_w, stage_s, stage_sr = rays, weights, sigma, sigma_right
    if n_stage < n:
        sample = np.sort(gen.choice(n, n_stage, replace=False))
        stage_rays = RayPairs(rays.left[sample], rays.right[sample])
        stage_w, stage_s, stage_sr = (_subset_arg(v, sample, n) for v in (weights, sigma, sigma_right))
    kind = seeds
    subsets = None
    n_seed_solutions = 0
    b0 = d0 = None
    note = ""
    if kind == "five_point":
        subsets, q0, d0 = _five_point_starts(stage_rays, int(n_subsets), gen, five_point_mode)
        if sample is not None:
            subsets = sample[subsets]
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

    results = refine_many(stage_rays, q0, b0, d=d0, scheme=S.name, weights=stage_w,
                          sigma=stage_s, sigma_right=stage_sr, options=opts)
    search = _collect(results, opts, S.name, seed_rec)
    sample_search = None
    if sample is not None:
        sample_search = search
        mins = list(search.minima)
        if mins and mins[0].mostly_positive:  # positive minima within twice the least error
            mins = [m for m in mins if m.mostly_positive and m.error <= 2.0 * mins[0].error]
        mins = mins[:3]
        if mins:
            # the starts are minima of the sample: the weights estimated there are
            # good, so the unit-weight phase is skipped; none is expendable; the
            # weights are differentiated in closed form (one evaluation, not 2p)
            opts2 = dataclasses.replace(opts, abandon_slow=False, unit_weights_first=False,
                                        weight_gradient="analytic")
            res2 = refine_many(rays, np.array([m.q for m in mins]), np.array([m.b for m in mins]),
                               scheme=S.name, weights=weights, sigma=sigma,
                               sigma_right=sigma_right, options=opts2)
            search = _collect(res2, opts, S.name, seed_rec)
    best = search.best
    t2 = time.perf_counter()

    used = np.ones(n, dtype=bool)
    code, warns, notes, rot, crit, kappa = _assess(rays, prob, best, search, used, n_distinct,
                                                   opts.chi2_level)
    if code == PURE_ROTATION:
        best = None
    t3 = time.perf_counter()

    loo = None
    if method != "off" and best is not None and n >= 7:
        loo = _run_leave_one_out(method, rays, best, prob, S, weights=weights, sigma=sigma,
                                 sigma_right=sigma_right, opts=opts, level=loo_level)
    t4 = time.perf_counter()

    if code is not None:
        status = code
    elif best is not None:
        n_pos_exact = sum(m.mostly_positive and m.status == 2 for m in search.minima)
        status = 1 if (n_distinct == 5 and n_pos_exact > 1) else 0
    else:
        status = -1 if search.n_minima else -2
    msg = ESTIMATE_STATUS[status] + note
    if status in (-1, -2):
        msg += f" ({search.message})"
    if notes:
        msg += "; " + "; ".join(notes)
    if loo is not None and loo.flagged.any():
        msg += f"; leave-one-out flags pair(s) {', '.join(map(str, loo.outliers))}"
    return EstimateResult(
        best=best, search=search, leave_one_out=loo, success=best is not None and status >= 0,
        status=status, message=msg, seeds=kind, seed=seed_rec, n=n, n_starts=int(q0.shape[0]),
        subsets=subsets, n_seed_solutions=int(n_seed_solutions),
        timings={"seeding": t1 - t0, "refinement": t2 - t1, "checks": t3 - t2,
                 "leave_one_out": t4 - t3, "total": t4 - t0},
        warnings=tuple(warns), rotation=rot, critical=crit, n_distinct=int(n_distinct),
        sample_size=None if sample is None else int(n_stage), sample_search=sample_search,
        curvature=kappa,
    )


def _relative_orientation_robust(t0, rays, *, seeds, seed, scheme, weights, sigma, sigma_right,
                                 leave_one_out, loo_level, options, five_point_mode,
                                 robust_options, n_distinct) -> EstimateResult:
    """``relative_orientation(..., robust=True)``: argument checks, :func:`_robust`, the result."""
    n = rays.n
    if n < 6:
        raise ValueError(f"robust=True needs at least 6 ray pairs, got {n}")
    if n_distinct < 6:
        raise ValueError(f"robust=True needs at least 6 distinct ray pairs, got {n_distinct} "
                         f"distinct among {n}")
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
    mode = five_point_mode
    seed_rec = int(seed) if isinstance(seed, numbers.Integral) and not isinstance(seed, bool) else None
    gen = quat.as_generator(seed, "seed")
    if ro.cost != "lmeds" and not prob.sigma_given and sigma_right is not None:
        raise ValueError("sigma_right needs sigma")
    opts = prob.opts
    if options is None:
        opts = dataclasses.replace(opts, abandon_slow=False)  # one start: not expendable

    refined, rep, t1, t_fp, code, sigma_estimated, prob, found = _robust(
        rays, prob, S, opts, ro, gen, mode, weights, sigma, sigma_right)
    if sigma_estimated is not None:
        sigma = sigma_estimated
    search = _collect([] if refined is None else [refined], opts, S.name, seed_rec)
    best = search.best
    t2 = time.perf_counter()
    check, warns, notes, rot, crit, kappa = None, [], [], None, None, float("nan")
    if code >= 0 and rep.n_inliers >= 5:  # the checks of the answer, on its inliers
        check, warns, notes, rot, crit, kappa = _assess(rays, prob, best, search, rep.inliers,
                                                        n_distinct, opts.chi2_level)
        if check == PURE_ROTATION:
            best = None
    t3 = time.perf_counter()
    loo = None
    if leave_one_out != "off" and best is not None and rep.n_inliers >= 7:
        loo = _run_leave_one_out(leave_one_out, rays, best, prob, S, weights=weights,
                                 sigma=sigma, sigma_right=sigma_right, opts=opts,
                                 level=loo_level, used=rep.inliers)
    t4 = time.perf_counter()
    if code < 0:
        status = code
    elif check is not None:
        status = check
    elif best is None:
        status = -1 if search.n_minima else -2
    elif found.status in (4, 5):      # the search's inliers do not determine the pose
        status = -7
    else:
        status = 2 if rep.stop_reason == "max_subsets" else 0
    msg = ESTIMATE_STATUS[status]
    if status in (-1, -2):
        msg += f" ({search.message})"
    if status == -7:
        msg += f" (relori.robust status {found.status}: {found.message})"
    msg += (f"; robust: {rep.n_inliers}/{n} inliers ({100 * rep.inlier_ratio:.1f}%) from "
            f"{rep.n_subsets} subsets")
    if notes:
        msg += "; " + "; ".join(notes)
    if sigma_estimated is not None:
        msg += (f"; sigma not given: estimated as {sigma_estimated:.3g} rad from the robust fit "
                "(the chi-square test is not independent of it)")
    if loo is not None and loo.flagged.any():
        msg += f"; leave-one-out flags pair(s) {', '.join(map(str, loo.outliers))}"
    return EstimateResult(
        best=best, search=search, leave_one_out=loo, success=best is not None and status >= 0,
        status=status, message=msg, seeds="five_point", seed=seed_rec, n=n,
        n_starts=rep.n_hypotheses, subsets=rep.subsets, n_seed_solutions=rep.n_hypotheses,
        sigma_estimated=sigma_estimated,
        timings={"seeding": t1 - t0, "five_point": t_fp, "refinement": t2 - t1,
                 "checks": t3 - t2, "leave_one_out": t4 - t3, "total": t4 - t0},
        robust=rep, warnings=tuple(warns), rotation=rot, critical=crit,
        n_distinct=int(n_distinct), curvature=kappa,
    )
