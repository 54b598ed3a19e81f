"""Horn's iterative least-squares relative orientation: the IJCV b/δω scheme and the Rev q/d scheme.

Given ``n >= 5`` ray pairs, find the rotation ``q`` and unit baseline ``b``
minimising the weighted sum of squared coplanarity errors

    E = sum_i w_i e_i^2,      e_i = [b l'_i r_i] = q^T M_i d,   d = b q

(IJCV (12), (37); Rev (15)).  Two Gauss-Newton schemes are implemented, both
exactly as the papers describe them:

``scheme="ijcv"`` (IJCV sections 6-8)
    Increments ``δb`` (with ``b . δb = 0``) and ``δω`` (a small rotation in the
    right frame) from the 7x7 symmetric normal equations (34) with ``C, F, D``
    of (35) and ``c̄, d̄`` of (36), built from ``t_i``, ``c_i = l'_i x r_i`` and
    ``d_i = l'_i x (r_i x b)`` of (26); then ``b <- (b + δb) / |b + δb|`` (40)
    and ``q <- δω̂ q`` with the unit quaternion of (47) (or (46)), (45).
``scheme="rev"`` (Rev section 2)
    Increments ``δq, δd`` from the 11x11 system (28) with ``A, B, C`` of (25)
    and ``s, t`` of (26) (the gradients ``M_i d`` and ``M_i q`` of (31), (33));
    then ``q' = q + δq``, ``d' = d + δd`` (34), the orthogonalising adjustment
    ``q'' = q' + k d'``, ``d'' = d' + k q'`` with ``k`` of (36), and
    renormalisation.

Common machinery (IJCV sections 4, 7, 10; Rev sections 2, 2.2):

* **weights** -- ``"unit"``, ``"ijcv"`` (IJCV (11) = Rev (17), from the ray
  direction standard deviations ``sigma``), or a fixed array.  Estimated
  weights are held constant within a step (in the normal equations) and
  recomputed between steps; the iteration first converges with unit weights
  and then continues with the estimated ones (IJCV section 4: "compute a good
  approximation without the weighting factors ... then use it to start an
  iterative procedure that does take the weights into account").  A trial
  step is judged by the weighted error with the weights at the trial point --
  the sum that is being minimised (IJCV section 11) -- so the weighted phase
  decreases it monotonically and cannot cycle (with one-step-frozen weights
  an outlier can make the iteration oscillate between two points).  Once the
  frozen-weight step cannot lower it (near the end, or when the weights vary
  strongly) the remaining steps include the derivative of the weights (an
  addition to the papers, counted in ``weight_derivative_steps``).
* **step limit** -- the combined magnitude of the increments is limited to
  ``max_step`` (IJCV footnote 14: "a limit between 1/10 and 1 ... works quite
  well").
* **step halving** -- if the error grows, the step is halved, repeatedly
  (Rev section 2.2; IJCV section 10).  If even ``max_halvings`` halvings do not
  reduce the error, the iteration stops: at a minimum this is the limit of the
  arithmetic.
* **stopping rules** -- converged when the step is below ``xtol``, when a
  step lowers the error by less than the fraction ``ftol``, when the error can
  no longer be reduced by halving, or when the coplanarity errors vanish (an
  exact solution, ``n = 5``) (IJCV section 10, Rev section 2.2); a path whose
  step lowers the error by less than ``slow_fraction`` (1%) although the
  linearised error (IJCV (38)) promised at least that much is *abandoned*
  (Rev section 2.2: near a saddle point; "the minimum ... will almost
  certainly be reached from some other starting value").  Paths converging
  slowly to a minimum (large residuals) are not abandoned.
* **sign checks** -- after convergence the baseline is reversed, or the dual
  taken (an extra half turn about the baseline), whichever makes most of the
  distances ``alpha_i, beta_i`` along the rays positive (IJCV sections 9.1,
  10).
* **diagnostics** -- the error, the variance factor estimate
  ``E / (n - 5)`` (IJCV (39)), a chi-square test of it against the given
  ``sigma`` (IJCV section 7), the covariance of the parameters from the
  inverse of the normal matrix (IJCV section 7), the condition number, and the
  signs of the distances.

:func:`global_search` iterates from every start of a set (by default the 60
rotations of the icosahedral group, :mod:`relori.groups`), all starts at
once in vectorised form, and collects the distinct minima modulo the 8-fold
symmetry of the solutions (Rev section 1.2), ranked by error, positive ones
first (IJCV section 11).

Conventions
-----------
* ``q = [w, x, y, z]`` rotates left-camera vectors into the right frame,
  ``l' = q l q*`` (IJCV (53)); ``b`` (unit) is in the right frame from the left
  projection centre to the right one; ``d = b q`` so ``b = d q*``
  (Rev (8)-(10)).  See :mod:`relori.solutions` for ``R``, ``E``, the dual.
* ``δω`` is a rotation vector in the right frame: ``l'' = l' + δω x l'``
  (IJCV (20)), ``q <- δω̂ q`` (IJCV (45)).
* The covariance is reported for both schemes in the coordinates
  ``(δb, δω)`` of the IJCV scheme (6x6, rank 5 because ``b . δb = 0``).
* ``sigma`` is the standard deviation of the error in the direction of a ray
  perpendicular to the epipolar plane (its "vertical disparity"), in radians
  (IJCV section 4); with ``weights="ijcv"`` and no ``sigma`` it is taken as 1,
  so the variance factor then estimates ``sigma^2`` itself.

References
----------
IJCV: B.K.P. Horn, "Relative Orientation", IJCV 4 (1990) 59-78, sections 4-11,
(11), (12)-(17), (20), (26)-(47), footnote 14.
Rev: B.K.P. Horn, "Relative Orientation Revisited" (1990), sections 2-2.4,
(15)-(43).
E.M. Mikhail and F. Ackerman, *Observations and Least Squares* (1976), on
the variance factor and the covariance from the normal matrix.
"""

from __future__ import annotations

import dataclasses
import numbers

import numpy as np

from relori import _distributions as dist
from relori import groups
from relori import quaternion as quat
from relori import solutions as sol
from relori.coplanarity import _as_rays, bilinear_matrices, closest_approach, weights_ijcv

__all__ = [
    "IterationOptions",
    "PRESETS",
    "STATUS_MESSAGES",
    "BaselineFit",
    "OrientationResult",
    "SearchResult",
    "best_baseline",
    "refine",
    "refine_many",
    "global_search",
    "same_solution",
]

SCHEMES = ("rev", "ijcv")

#: Status codes of a solution path and their messages (``status >= 0`` is success).
STATUS_MESSAGES = {
    0: "converged: step below xtol",
    3: "converged: relative decrease of the error below ftol",
    1: "converged: error cannot be reduced further by step halving (limit of the arithmetic)",
    2: "converged: exact solution (RMS coplanarity error below exact_rms)",
    -1: "maximum number of iterations reached",
    -2: "abandoned: error decreased by less than slow_fraction although the linear model "
        "promised more (Rev 2.2, near a saddle point)",
    -3: "stalled: step halving exhausted while steps were large",
    -4: "numerical failure: singular normal equations or non-finite values",
}
_RUNNING = 99
# Largest number of (path, pair) elements evaluated at once where a step would
# otherwise hold p or 4 copies of the (paths x pairs) arrays.
_CHUNK = 2_000_000


# ---------------------------------------------------------------------------
# options


@dataclasses.dataclass(frozen=True)
class IterationOptions:
    """Settings of the iterative schemes and the global search; every default documented.

    Attributes
    ----------
    max_iterations : int, default 50
        Maximum number of steps per phase (the unit-weight phase and the
        weighted phase each get this many).
    max_step : float, default 0.5
        Limit on the combined magnitude of the increments,
        ``|(δb, δω)|`` or ``|(δq, δd)|``; longer steps are scaled down
        (IJCV section 7, footnote 14: between 1/10 and 1).
    max_halvings : int, default 12
        How often a step that increases the error is halved before the
        iteration stops (Rev section 2.2).
    xtol : float, default 1e-10
        Converged when the combined step taken is at most this.
    ftol : float, default 1e-12
        Converged when a step lowers the error by at most this fraction of
        it (0 disables the test).  At a minimum with non-zero residuals
        Gauss-Newton converges linearly, so the error stalls long before the
        step is below ``xtol``; ``ftol = 1e-12`` leaves the parameters within
        about ``1e-6`` of their standard deviations of the minimum.
    exact_rms : float, default 1e-14
        Converged (exact solution) when the RMS of the coplanarity errors
        ``e_i`` is at most this (unit rays, unit quaternions).
    slow_fraction : float, default 0.01
        Abandon a path when a step reduces the error by less than this
        fraction of the old error (Rev section 2.2: "say 1%") although the
        linearised error (IJCV (38)) promised a reduction of at least this
        fraction -- the situation near a saddle point.  Near a minimum the
        linear model promises little and the test does not apply, so paths
        converging slowly to a minimum with large residuals are kept.
    slow_step : float, default 1e-2
        A path whose step halvings are exhausted while the proposed
        (Gauss-Newton) step is longer than this is reported as stalled rather
        than converged.
    abandon_slow : bool, default True
        Whether to abandon slow paths at all (in the unit-weight phase).
    unit_weights_first : bool, default True
        With ``weights="ijcv"``, converge with unit weights first, then
        continue with the estimated weights (IJCV section 4; Rev section 2).
    fix_signs : bool, default True
        After convergence reverse the baseline or take the dual so that most
        distances along the rays are positive (IJCV sections 9.1, 10).
    positive_fraction : float, default 0.9
        A solution counts as *positive* for ranking when at least this
        fraction of the ray pairs have ``alpha_i > 0`` and ``beta_i > 0``
        ("with reasonable data almost all of them should be positive", IJCV
        section 9.1).  ``OrientationResult.is_positive`` is the strict test.
    weight_cap : float, default 1e6
        Estimated weights are capped at this multiple of their median (a
        weight is unbounded when both closest-approach distances vanish);
        weights of parallel ray pairs (undefined) are set to zero.
    rotation_form : {"normalized", "sqrt", "exact"}, default "normalized"
        Unit quaternion of the rotation increment ``δω``: IJCV (47), (46), or
        the exact rotation by ``|δω|`` (IJCV scheme only).
    chi2_level : float, default 0.05
        Significance level of the two-sided chi-square test of the variance
        factor (IJCV section 7).
    distinct_tol : float, default 1e-5
        Two minima are the same when some member of the 8-fold group of one
        (Rev section 1.2) is within this distance of the other in
        ``(q, d)``.
    weight_gradient : {"differences", "analytic"}, default "differences"
        How the steps that include the derivative of the weights (see
        ``weight_derivative_steps``) differentiate the IJCV (11) weights:
        central differences along each of the scheme's increments (``2p``
        weight evaluations per step), or the closed-form derivative (one
        evaluation; used by :func:`relori.estimate.relative_orientation` on
        all pairs of a large problem).  Both lead to the same minimum.

    Notes
    -----
    Named presets are in :data:`PRESETS` and :meth:`preset`: ``"default"``;
    ``"single"`` (``xtol = 1e-6``, ``ftol = 1e-7``: roughly single precision,
    the target of Rev section 2.2's "fewer than ten iterations");
    ``"double"`` (``xtol = 1e-15``, no ``ftol``: run to the limit of double
    precision);
    ``"patient"`` (no abandoning, 200 iterations, for ill-conditioned data).

    Examples
    --------
    >>> IterationOptions().max_step
    0.5
    >>> IterationOptions.preset("single").xtol
    1e-06
    >>> IterationOptions(max_step=-1.0)
    Traceback (most recent call last):
        ...
    ValueError: max_step must be a positive finite number, got -1.0
    """

    max_iterations: int = 50
    max_step: float = 0.5
    max_halvings: int = 12
    xtol: float = 1e-10
    ftol: float = 1e-12
    exact_rms: float = 1e-14
    slow_fraction: float = 0.01
    slow_step: float = 1e-2
    abandon_slow: bool = True
    unit_weights_first: bool = True
    fix_signs: bool = True
    positive_fraction: float = 0.9
    weight_cap: float = 1e6
    rotation_form: str = "normalized"
    chi2_level: float = 0.05
    distinct_tol: float = 1e-5
    weight_gradient: str = "differences"

    def __post_init__(self):
        for name in ("max_iterations", "max_halvings"):
            v = getattr(self, name)
            if not isinstance(v, numbers.Integral) or isinstance(v, bool) or v < 0:
                raise ValueError(f"{name} must be an int >= 0, got {v!r}")
        for name in ("max_step", "xtol", "exact_rms", "slow_step", "weight_cap", "distinct_tol"):
            v = getattr(self, name)
            if not isinstance(v, numbers.Real) or not np.isfinite(v) or v <= 0:
                raise ValueError(f"{name} must be a positive finite number, got {v!r}")
        for name in ("slow_fraction", "positive_fraction", "chi2_level", "ftol"):
            v = getattr(self, name)
            if not isinstance(v, numbers.Real) or not 0 <= v <= 1:
                raise ValueError(f"{name} must be in [0, 1], got {v!r}")
        if self.weight_gradient not in ("differences", "analytic"):
            raise ValueError("weight_gradient must be 'differences' or 'analytic', "
                             f"got {self.weight_gradient!r}")
        if self.rotation_form not in ("normalized", "sqrt", "exact"):
            raise ValueError(
                "rotation_form must be 'normalized', 'sqrt' or 'exact', "
                f"got {self.rotation_form!r}"
            )
        if self.rotation_form == "sqrt" and self.max_step > 2:
            raise ValueError(
                "max_step must be <= 2 with rotation_form='sqrt' (IJCV (46) needs |δω| <= 2), "
                f"got {self.max_step!r}"
            )

    @classmethod
    def preset(cls, name: str) -> "IterationOptions":
        """A named preset: ``"default"``, ``"single"``, ``"double"`` or ``"patient"``.

        Examples
        --------
        >>> IterationOptions.preset("patient").abandon_slow
        False
        """
        try:
            return PRESETS[name]
        except (KeyError, TypeError):
            raise ValueError(f"name must be one of {sorted(PRESETS)}, got {name!r}") from None


#: Named option presets (see :class:`IterationOptions`).
PRESETS = {
    "default": IterationOptions(),
    "single": IterationOptions(xtol=1e-6, ftol=1e-7),
    "double": IterationOptions(xtol=1e-15, ftol=0.0),
    "patient": IterationOptions(max_iterations=200, abandon_slow=False),
}


# ---------------------------------------------------------------------------
# the problem: rays, bilinear matrices, weights


@dataclasses.dataclass(frozen=True, eq=False)
class _Problem:
    rays: object
    M: np.ndarray  # (n, 4, 4)
    mode: str  # "unit", "ijcv", "fixed"
    fixed: np.ndarray | None  # (n,) for mode "fixed"
    sigma_l: np.ndarray | float
    sigma_r: np.ndarray | float
    sigma_given: bool
    opts: IterationOptions

    @property
    def n(self) -> int:
        return self.M.shape[0]


def _check_sigma(s, name: str, n: int):
    a = np.asarray(s)
    if a.dtype == object or not (np.issubdtype(a.dtype, np.number)) or np.iscomplexobj(a):
        raise ValueError(f"{name} must be a positive real number or an array of shape ({n},)")
    a = a.astype(float)
    if a.ndim > 1 or (a.ndim == 1 and a.shape[0] != n):
        raise ValueError(f"{name} must be a scalar or have shape ({n},), got shape {a.shape}")
    if not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise ValueError(f"{name} must be finite and > 0")
    return a if a.ndim else float(a)


def _problem(rays, weights, sigma, sigma_right, options) -> _Problem:
    rays = _as_rays(rays)
    n = rays.n
    if options is None:
        options = PRESETS["default"]
    elif isinstance(options, str):
        options = IterationOptions.preset(options)
    elif not isinstance(options, IterationOptions):
        raise ValueError(
            f"options must be an IterationOptions or a preset name, got {type(options).__name__}"
        )
    fixed = None
    if isinstance(weights, str):
        mode = weights.lower()
        if mode == "rev":
            mode = "ijcv"
        if mode not in ("unit", "ijcv"):
            raise ValueError(
                f"weights must be 'unit', 'ijcv' (or 'rev') or an array of shape ({n},), "
                f"got {weights!r}"
            )
    elif weights is None:
        mode = "unit"
    else:
        w = np.asarray(weights)
        if w.dtype == object or not np.issubdtype(w.dtype, np.number) or np.iscomplexobj(w):
            raise ValueError(f"weights must be a real array of shape ({n},)")
        w = w.astype(float)
        if w.shape != (n,):
            raise ValueError(f"weights must have shape ({n},), got shape {w.shape}")
        if not np.all(np.isfinite(w)) or np.any(w < 0):
            raise ValueError("weights must be finite and >= 0")
        if np.count_nonzero(w) < 5:
            raise ValueError("weights must be positive for at least 5 ray pairs")
        mode, fixed = "fixed", w
    sigma_given = sigma is not None
    sl = 1.0 if sigma is None else _check_sigma(sigma, "sigma", n)
    if sigma_right is None:
        sr = sl
    else:
        if not sigma_given:
            raise ValueError("sigma_right needs sigma (the left-ray standard deviation) too")
        sr = _check_sigma(sigma_right, "sigma_right", n)
    return _Problem(rays, bilinear_matrices(rays), mode, fixed, sl, sr, sigma_given, options)


def _keep(keep, k: int, n: int) -> np.ndarray:
    if keep is None:
        return np.ones((k, n))
    a = np.asarray(keep)
    if a.dtype != bool:
        raise ValueError("keep must be a boolean array")
    a = np.broadcast_to(a, (k, n)) if a.shape in ((n,), (1, n), (k, n)) else None
    if a is None:
        raise ValueError(f"keep must have shape ({n},) or ({k}, {n}), got {np.shape(keep)}")
    if np.any(a.sum(axis=1) < 5):
        raise ValueError("keep must select at least 5 ray pairs for every start")
    return a.astype(float)


def _estimated_weights(prob: _Problem, q, b, mask) -> np.ndarray:
    """IJCV (11) / Rev (17) at (q, b), times mask; NaN -> 0, capped at weight_cap x median."""
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        w = weights_ijcv(prob.rays, q, b, prob.sigma_l, prob.sigma_r)
    w = np.where((mask > 0) & ~np.isnan(w), w, 0.0) * mask
    usable = (w > 0) & np.isfinite(w)
    cnt = usable.sum(axis=-1)
    kth = np.maximum(cnt - 1, 0) // 2
    # the lower median by partial sorting (O(n); the same element as a full sort)
    srt = np.partition(np.where(usable, w, np.inf), np.unique(kth), axis=-1)
    mid = np.take_along_axis(srt, kth[..., None], axis=-1)[..., 0]
    med = np.where(cnt > 0, mid, 1.0)
    return np.minimum(w, prob.opts.weight_cap * med[..., None])


# ---------------------------------------------------------------------------
# the two schemes (batched over paths: leading axis m)


def _unit_b(q, d):
    b = sol.b_from_qd(q, d)
    return b / np.linalg.norm(b, axis=-1, keepdims=True)


class _Rev:
    """Rev section 2: state (q, d), 8 increments, 3 constraints (27)."""

    name = "rev"
    n_params = 8

    @staticmethod
    def state(q, b):
        return q, sol.d_from_qb(q, b)

    @staticmethod
    def qb(q, x):
        qn = q / np.linalg.norm(q, axis=-1, keepdims=True)
        return qn, _unit_b(q, x)

    @staticmethod
    def errors(prob, q, x):
        return np.einsum("ma,nab,mb->mn", q, prob.M, x)

    @staticmethod
    def linearise(prob, q, x):
        Md = np.einsum("nab,mb->mna", prob.M, x)  # r d l* of Rev (25), (31), (33)
        Mq = np.einsum("nab,mb->mna", prob.M, q)  # r* q l
        e = np.einsum("ma,mna->mn", q, Md)
        return e, np.concatenate([Md, Mq], axis=-1)

    @staticmethod
    def constraints(q, x):
        m = q.shape[0]
        G = np.zeros((m, 3, 8))
        G[:, 0, :4] = q
        G[:, 1, 4:] = x
        G[:, 2, :4] = x
        G[:, 2, 4:] = q
        return G

    @staticmethod
    def apply(q, x, step, opts):
        qp = q + step[:, :4]  # Rev (34)
        dp = x + step[:, 4:]
        qd = np.einsum("mk,mk->m", qp, dp)
        k = -qd / (np.einsum("mk,mk->m", qp, qp) + np.einsum("mk,mk->m", dp, dp))  # (36)
        q2 = qp + k[:, None] * dp  # (35)
        d2 = dp + k[:, None] * qp
        q2 = q2 / np.linalg.norm(q2, axis=-1, keepdims=True)
        d2 = d2 / np.linalg.norm(d2, axis=-1, keepdims=True)
        return q2, d2

    @staticmethod
    def to_bw(q, b):
        """Jacobian T (m, 6, 8) of (δb, δω) with respect to (δq, δd) at unit (q, d = b q)."""
        d = sol.d_from_qb(q, b)
        qc = quat.conjugate(q)
        Rqc = quat.right_matrix(qc)[:, 1:, :]  # vec(p q*) = Rqc p
        Ld = quat.left_matrix(d)[:, 1:, :] * np.array([1.0, -1.0, -1.0, -1.0])  # vec(d p*)
        T = np.zeros((q.shape[0], 6, 8))
        T[:, :3, :4] = Ld  # δb = vec(d δq* + δd q*)
        T[:, :3, 4:] = Rqc
        T[:, 3:, :4] = 2.0 * Rqc  # δω = 2 vec(δq q*)
        return T


class _IJCV:
    """IJCV sections 6-8: state (q, b), increments (δb, δω), 1 constraint (32)."""

    name = "ijcv"
    n_params = 6

    @staticmethod
    def state(q, b):
        return q, b

    @staticmethod
    def qb(q, x):
        return (
            q / np.linalg.norm(q, axis=-1, keepdims=True),
            x / np.linalg.norm(x, axis=-1, keepdims=True),
        )

    @staticmethod
    def errors(prob, q, x):
        return np.einsum("ma,nab,mb->mn", q, prob.M, sol.d_from_qb(q, x))

    @staticmethod
    def linearise(prob, q, x):
        lp = quat.rotate(q[:, None, :], prob.rays.left)  # l'_i, IJCV (42)-(43)
        r = prob.rays.right[None]
        c = quat.cross(lp, r)  # IJCV (26)
        dv = quat.cross(lp, quat.cross(r, x[:, None, :]))
        t = np.einsum("mk,mnk->mn", x, c)
        return t, np.concatenate([c, dv], axis=-1)

    @staticmethod
    def constraints(q, x):
        G = np.zeros((q.shape[0], 1, 6))
        G[:, 0, :3] = x  # b . δb = 0, IJCV (32)
        return G

    @staticmethod
    def apply(q, x, step, opts):
        b = x + step[:, :3]  # IJCV (40), normalised
        b = b / np.linalg.norm(b, axis=-1, keepdims=True)
        q2 = quat.update(q, step[:, 3:], form=opts.rotation_form)  # IJCV (45)-(47)
        return q2, b

    @staticmethod
    def to_bw(q, b):
        return np.broadcast_to(np.eye(6), (q.shape[0], 6, 6))


_SCHEME_CLASSES = {"rev": _Rev, "ijcv": _IJCV}


def _scheme(scheme):
    if not isinstance(scheme, str) or scheme.lower() not in _SCHEME_CLASSES:
        raise ValueError(f"scheme must be 'rev' or 'ijcv', got {scheme!r}")
    return _SCHEME_CLASSES[scheme.lower()]


def _bordered(N, G):
    m, p, _ = N.shape
    c = G.shape[1]
    K = np.zeros((m, p + c, p + c))
    K[:, :p, :p] = N
    K[:, :p, p:] = np.swapaxes(G, 1, 2)
    K[:, p:, :p] = G
    return K


def _normal_system(S, prob, q, x, W):
    """Normal matrix (bordered), right-hand side, error: IJCV (34)-(36) / Rev (25)-(28)."""
    e, J = S.linearise(prob, q, x)
    # The increments do not depend on the scale of the weights; solving with
    # weights of mean 1 keeps the bordered matrix balanced against the
    # constraint rows (the weights of IJCV (11) are of order 1/sigma^2).
    scale = np.sum(W, axis=1) / np.maximum(np.count_nonzero(W, axis=1), 1)
    scale = np.where(scale > 0, scale, 1.0)
    Ws = W / scale[:, None]
    N = np.einsum("mn,mni,mnj->mij", Ws, J, J)
    g = np.einsum("mn,mn,mni->mi", Ws, e, J)
    K = _bordered(N, S.constraints(q, x))
    rhs = np.zeros(K.shape[:2])
    rhs[:, : S.n_params] = -g
    return K, rhs, np.einsum("mn,mn->m", W, e * e), e, scale


def _weighted_normal_system(S, prob, q, x, mask, weight_fn, h=1e-6):
    """Gauss-Newton system for the residuals sqrt(w_i(x)) e_i(x), weights differentiated.

    The derivative of sqrt(w_i) is taken by central differences along the
    scheme's increments (mapped onto the constraint surface by ``S.apply``).
    """
    e, J = S.linearise(prob, q, x)
    W = weight_fn(q, x, mask)
    sw = np.sqrt(W)
    m, p = q.shape[0], S.n_params
    if prob.opts.weight_gradient == "analytic":
        dsw = _sqrt_weight_gradient(S, prob, q, x, W, mask)
        return _weighted_system_from(S, q, x, e, J, W, sw, dsw)
    # the 2p perturbed points of all paths, in blocks of whole perturbations so
    # that a block holds at most _CHUNK (path, pair) elements (memory O(n), not
    # O(p n), for large n; the values do not depend on the blocking)
    stp = np.concatenate([h * np.eye(p), -h * np.eye(p)])  # (2p, p)
    n = mask.shape[1]
    per = max(1, _CHUNK // max(m * n, 1))
    swk = np.empty((2 * p, m, n))
    for lo in range(0, 2 * p, per):
        blk = stp[lo:lo + per]
        steps = np.repeat(blk[:, None, :], m, axis=1).reshape(-1, p)
        qk, xk = S.apply(np.tile(q, (len(blk), 1)), np.tile(x, (len(blk), 1)), steps, prob.opts)
        swk[lo:lo + len(blk)] = np.sqrt(
            weight_fn(qk, xk, np.tile(mask, (len(blk), 1)))).reshape(len(blk), m, n)
    swk = swk.reshape(2, p, m, n)
    dsw = np.moveaxis((swk[0] - swk[1]) / (2 * h), 0, -1)  # (m, n, p)
    del swk
    return _weighted_system_from(S, q, x, e, J, W, sw, dsw)


def _sqrt_weight_gradient(S, prob, q, x, W, mask):
    """Analytic derivative of sqrt(w_i) of IJCV (11) along the scheme's increments, (m, n, p).

    With unit rays, ``c = l' x r``, ``a = [b r c]``, ``g = [b l' c]`` and
    ``A = a^2 sigma_l^2 + g^2 sigma_r^2``, ``w = |c|^2 / A``, so
    ``d sqrt(w) = sqrt(w) (c . dc / |c|^2 - (a sigma_l^2 da + g sigma_r^2 dg) / A)``.
    In the IJCV coordinates (``b -> b + δb``, ``l' -> l' + δω x l'``, IJCV
    (20)) the partial derivatives are the vectors

        d|c|^2/2 / dδω = l' x (r x c),      d/dδb: 0,
        da / dδb = r x c,                   da / dδω = l' x (b - (b . r) r),
        dg / dδb = l' x c,                  dg / dδω = l' x (c x b + (l' . r) b),

    and the Rev scheme's ``(δq, δd)`` map to them by ``S.to_bw`` (tangent
    directions, which are all that the bordered system uses).  Weights that
    are zero (omitted, undefined) or capped get a zero derivative.
    """
    qq, bb = S.qb(q, x)
    lp = quat.rotate(qq[:, None, :], prob.rays.left)
    r = np.broadcast_to(prob.rays.right[None], lp.shape)
    b = np.broadcast_to(bb[:, None, :], lp.shape)
    c = np.cross(lp, r)
    c2 = np.einsum("mnk,mnk->mn", c, c)
    a = np.einsum("mnk,mnk->mn", np.cross(b, r), c)
    g = np.einsum("mnk,mnk->mn", np.cross(b, lp), c)
    sl2 = np.broadcast_to(np.asarray(prob.sigma_l, dtype=float) ** 2, c2.shape)
    sr2 = np.broadcast_to(np.asarray(prob.sigma_r, dtype=float) ** 2, c2.shape)
    A = a * a * sl2 + g * g * sr2
    br = np.einsum("mnk,mnk->mn", b, r)[..., None]
    lr = np.einsum("mnk,mnk->mn", lp, r)[..., None]
    rc = np.cross(r, c)
    da = np.concatenate([rc, np.cross(lp, b - br * r)], axis=-1)
    dg = np.concatenate([np.cross(lp, c), np.cross(lp, np.cross(c, b) + lr * b)], axis=-1)
    dc2 = np.concatenate([np.zeros_like(c), np.cross(lp, rc)], axis=-1)
    with np.errstate(all="ignore"):
        with_ = np.sqrt(W)[..., None] * (dc2 / c2[..., None]
                                         - ((a * sl2)[..., None] * da + (g * sr2)[..., None] * dg)
                                         / A[..., None])
        raw = c2 / A   # uncapped weight, sigma_0 = 1
    ok = (W > 0) & np.isfinite(raw) & (np.abs(W - raw * mask) <= 1e-12 * np.abs(W))
    dbw = np.where(ok[..., None] & np.isfinite(with_), with_, 0.0)   # (m, n, 6)
    return np.einsum("mni,mij->mnj", dbw, S.to_bw(qq, bb))


def _weighted_system_from(S, q, x, e, J, W, sw, dsw):
    """Bordered Gauss-Newton system of the residuals sqrt(w) e with the derivative dsw."""
    p = S.n_params
    Jr = sw[:, :, None] * J + e[:, :, None] * dsw
    r = sw * e
    scale = np.sum(W, axis=1) / np.maximum(np.count_nonzero(W, axis=1), 1)
    scale = np.where(scale > 0, scale, 1.0)
    N = np.einsum("mni,mnj->mij", Jr, Jr) / scale[:, None, None]
    g = np.einsum("mn,mni->mi", r, Jr) / scale[:, None]
    K = _bordered(N, S.constraints(q, x))
    rhs = np.zeros(K.shape[:2])
    rhs[:, :p] = -g
    return K, rhs


def _halve(S, prob, qa, xa, ma, step, E0, trial, weight_fn, Wfixed, reweight, halvings=None):
    """Step halving (Rev 2.2) for the paths in ``trial``; returns accepted points and errors."""
    opts = prob.opts
    qn, xn = qa.copy(), xa.copy()
    E1 = np.full(qa.shape[0], np.inf)
    for _h in range(opts.max_halvings + 1 if halvings is None else halvings + 1):
        if trial.size == 0:
            break
        qt, xt = S.apply(qa[trial], xa[trial], step[trial], opts)
        et = S.errors(prob, qt, xt)
        Wt = weight_fn(qt, xt, ma[trial]) if reweight else Wfixed[trial]
        Et = np.einsum("mn,mn->m", Wt, et * et)
        better = Et < E0[trial]
        good = trial[better]
        qn[good], xn[good], E1[good] = qt[better], xt[better], Et[better]
        trial = trial[~better]
        step[trial] *= 0.5
    return qn, xn, E1


def _solve(K, rhs):
    """Batched solve with a least-squares fallback for singular matrices."""
    try:
        x = np.linalg.solve(K, rhs[..., None])[..., 0]
    except np.linalg.LinAlgError:
        x = np.empty_like(rhs)
        for i in range(K.shape[0]):
            try:
                x[i] = np.linalg.solve(K[i], rhs[i])
            except np.linalg.LinAlgError:
                x[i] = np.linalg.lstsq(K[i], rhs[i], rcond=None)[0]
    return x


# ---------------------------------------------------------------------------
# the batched driver


def _run_phase(S, prob, q, x, mask, weight_fn, active, status, nit, hist, allow_abandon,
               reweight=False, full=None):
    """Iterate all active paths in place; one phase with one weighting rule.

    With ``reweight`` the trial points are judged by the weighted error with
    the weights evaluated at the trial point (the objective of IJCV section
    11); the normal equations always use the weights of the current point.
    """
    opts = prob.opts
    p = S.n_params
    if full is None:
        full = np.zeros(q.shape[0], dtype=int)
    use_full = np.zeros(q.shape[0], dtype=bool)
    for _ in range(opts.max_iterations):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        qa, xa, ma = q[idx], x[idx], mask[idx]
        W = weight_fn(qa, xa, ma)
        K, rhs, E0, e, wsc = _normal_system(S, prob, qa, xa, W)
        rms = np.sqrt(np.sum(e * e * ma, axis=1) / ma.sum(axis=1))
        exact = rms <= opts.exact_rms
        with np.errstate(all="ignore"):
            sol_ = _solve(K, rhs)
        delta = sol_[:, :p]
        ok = np.all(np.isfinite(delta), axis=1) & np.isfinite(E0)
        # decrease of the error predicted by the linear model for the full step:
        # E0 - E_lin(delta) = delta^T N delta = -g . delta (IJCV (38))
        with np.errstate(all="ignore"):
            predicted = np.einsum("mi,mi->m", rhs[:, :p], np.where(ok[:, None], delta, 0.0)) * wsc
        gn = np.linalg.norm(np.where(ok[:, None], delta, 0.0), axis=1)
        scale = np.where(gn > opts.max_step, opts.max_step / np.where(gn > 0, gn, 1.0), 1.0)
        step = np.where(ok[:, None], delta, 0.0) * scale[:, None]
        todo = ok & ~exact
        frozen = todo & ~use_full[idx]
        derived = todo & use_full[idx]
        # With frozen weights the step need not lower the weighted error: near
        # the minimum (it only heads for the fixed point of reweighting) and
        # when the weights vary strongly (a gross error).  A path whose
        # frozen-weight step fails (after two halvings) switches to steps with
        # the derivative of the weights included (full Gauss-Newton on
        # sum (sqrt(w_i) e_i)^2) for the rest of the phase.
        qn, xn, E1 = _halve(S, prob, qa, xa, ma, step, E0, np.flatnonzero(frozen), weight_fn, W,
                            reweight, halvings=2 if reweight else None)
        if reweight:
            switch = frozen & ~np.isfinite(E1)
            use_full[idx[switch]] = True
            redo = np.flatnonzero(switch | derived)
            if redo.size:
                with np.errstate(all="ignore"):
                    K2, rhs2 = _weighted_normal_system(S, prob, qa[redo], xa[redo], ma[redo],
                                                       weight_fn)
                    d2 = _solve(K2, rhs2)[:, :p]
                fin = np.all(np.isfinite(d2), axis=1)
                g2 = np.linalg.norm(np.where(fin[:, None], d2, 0.0), axis=1)
                sc2 = np.where(g2 > opts.max_step, opts.max_step / np.where(g2 > 0, g2, 1.0), 1.0)
                step[redo] = np.where(fin[:, None], d2, 0.0) * sc2[:, None]
                gn[redo] = g2
                with np.errstate(all="ignore"):
                    predicted[redo] = np.einsum("mi,mi->m", rhs2[:, :p], step[redo] / sc2[:, None]) * wsc[redo]
                full[idx[redo]] += 1
                q2, x2, E2 = _halve(S, prob, qa, xa, ma, step, E0, redo[fin], weight_fn, W, True)
                take = np.isfinite(E2)
                qn[take], xn[take], E1[take] = q2[take], x2[take], E2[take]
        accepted = np.isfinite(E1)
        taken = np.linalg.norm(step, axis=1)
        nit[idx[todo]] += 1
        # statuses
        st = np.full(idx.size, _RUNNING)
        st[exact] = 2
        st[~ok & ~exact] = -4
        fail = todo & ~accepted
        st[fail & (gn <= opts.slow_step)] = 1
        st[fail & (gn > opts.slow_step)] = -3
        acc = todo & accepted
        q[idx[acc]], x[idx[acc]] = qn[acc], xn[acc]
        col = np.minimum(nit[idx[acc]], hist.shape[1] - 1)
        hist[idx[acc], col] = E1[acc]
        st[acc & (E0 - E1 <= opts.ftol * E0)] = 3
        st[acc & (taken <= opts.xtol)] = 0
        if reweight:
            # frozen-weight steps that stall only reach the fixed point of
            # reweighting: continue with the derivative of the weights
            stall = acc & frozen & ((st == 0) | (st == 3))
            st[stall] = _RUNNING
            use_full[idx[stall]] = True
        with np.errstate(invalid="ignore", divide="ignore"):
            erms = np.sqrt(np.sum(S.errors(prob, qn, xn) ** 2 * ma, axis=1) / ma.sum(axis=1))
        st[acc & (erms <= opts.exact_rms)] = 2
        if allow_abandon:
            # Rev 2.2: abandon a path whose step lowers the error by less than
            # slow_fraction of it -- when the linear model promised at least that
            # much (as near a saddle point).  Near a minimum the model itself
            # promises little, and a path converging there slowly (linearly, with
            # large residuals) is not abandoned.
            slow = acc & (st == _RUNNING) & (E0 - E1 < opts.slow_fraction * E0)
            slow &= predicted >= opts.slow_fraction * E0
            st[slow] = -2
        stopped = st != _RUNNING
        status[idx[stopped]] = st[stopped]
        active[idx[stopped]] = False
    status[active] = -1
    active[:] = False


def _sign_fix(prob, q, b, mask, allow_dual: bool):
    """Choose among (q, b), (q, -b), dual (bq, b), (bq, -b) the one with most positive pairs."""
    d = sol.d_from_qb(q, b)
    cq = np.stack([q, q, d, d], axis=1)
    cb = np.stack([b, -b, b, -b], axis=1)
    counts = np.empty(cq.shape[:2], dtype=int)
    for j in range(4):  # one candidate at a time: memory O(m n), not O(4 m n)
        with np.errstate(invalid="ignore", divide="ignore"):
            ca = closest_approach(prob.rays, cq[:, j], cb[:, j])
        counts[:, j] = np.sum(((ca.alpha > 0) & (ca.beta > 0)) & (mask > 0), axis=-1)
    if not allow_dual:
        counts[:, 2:] = -1
    choice = np.argmax(counts, axis=1)  # ties: keep the current solution
    rows = np.arange(q.shape[0])
    return cq[rows, choice], cb[rows, choice], choice


_ACTIONS = ("none", "reversed", "dual", "dual_reversed")


def _paths(prob: _Problem, S, q0, b0, mask):
    """Run every path (both phases, sign checks) and finalise; returns a dict of arrays."""
    opts = prob.opts
    k = q0.shape[0]
    q = quat.normalize(q0).copy()
    b = b0 / np.linalg.norm(b0, axis=-1, keepdims=True)
    start_q, start_b = q.copy(), b.copy()
    q, x = S.state(q, b)
    q, x = q.copy(), x.copy()
    status = np.full(k, _RUNNING)
    nit = np.zeros(k, dtype=int)
    full = np.zeros(k, dtype=int)
    hist = np.full((k, 3 * opts.max_iterations + 1), np.nan)

    def unit(qa, xa, ma):
        return ma

    def fixed(qa, xa, ma):
        return prob.fixed[None, :] * ma

    def estimated(qa, xa, ma):
        qq, bb = S.qb(qa, xa)
        return _estimated_weights(prob, qq, bb, ma)

    if prob.mode == "unit":
        first, second = unit, None
    elif prob.mode == "fixed":
        first, second = fixed, None
    elif opts.unit_weights_first:
        first, second = unit, estimated
    else:
        first, second = estimated, None

    W0 = first(q, x, mask)
    e0 = S.errors(prob, q, x)
    hist[:, 0] = np.einsum("mn,mn->m", W0, e0 * e0)
    active = np.ones(k, dtype=bool)
    _run_phase(S, prob, q, x, mask, first, active, status, nit, hist, opts.abandon_slow,
               reweight=first is estimated, full=full)

    qq, bb = S.qb(q, x)
    action = np.zeros(k, dtype=int)
    good = status >= 0
    if opts.fix_signs and np.any(good):
        qf, bf, ch = _sign_fix(prob, qq[good], bb[good], mask[good], allow_dual=True)
        qq[good], bb[good], action[good] = qf, bf, ch
    if second is not None:
        cont = good & (status != 2)
        # The weighted error is not exactly invariant under the dual, so a path
        # whose weighted phase ends near a dual is sign-fixed and iterated once more.
        for attempt in range(2):
            if not np.any(cont):
                break
            q2, x2 = S.state(qq[cont], bb[cont])
            q[cont], x[cont] = q2, x2
            act = cont.copy()
            st2 = status.copy()
            _run_phase(S, prob, q, x, mask, second, act, st2, nit, hist, False, reweight=True,
                       full=full)
            status[cont] = st2[cont]
            qc, bc = S.qb(q[cont], x[cont])
            redo = np.zeros(qc.shape[0], dtype=bool)
            if opts.fix_signs:
                qc, bc, ch = _sign_fix(prob, qc, bc, mask[cont], allow_dual=attempt == 0)
                # compose with the earlier action: reversal toggles bit 0, dual bit 1
                action[cont] = action[cont] ^ ch
                redo = (ch >= 2) & (status[cont] >= 0)
            qq[cont], bb[cont] = qc, bc
            idx = np.flatnonzero(cont)
            cont = np.zeros(k, dtype=bool)
            cont[idx[redo]] = True
    qq = quat.canonical(qq)
    q_fin, x_fin = S.state(qq, bb)
    weight_fn = second if second is not None else first
    W = weight_fn(q_fin, x_fin, mask)
    K, _, error, e, wscale = _normal_system(S, prob, q_fin, x_fin, W)
    p = S.n_params
    with np.errstate(all="ignore"):
        try:
            Kinv = np.linalg.inv(K)
        except np.linalg.LinAlgError:
            Kinv = np.linalg.pinv(K)
    Q = Kinv[:, :p, :p] / wscale[:, None, None]
    T = S.to_bw(qq, bb)
    cof = T @ Q @ np.swapaxes(T, 1, 2)
    cof = 0.5 * (cof + np.swapaxes(cof, 1, 2))
    # condition: ratio of the largest to the smallest of the five non-zero
    # eigenvalues of the cofactor (the sixth belongs to the direction b,
    # excluded by b . δb = 0); the same for both schemes.
    with np.errstate(all="ignore"):
        ev = np.linalg.eigvalsh(np.where(np.isfinite(cof), cof, 0.0))[:, 1:]
        cond = np.where(ev[:, 0] > 0, ev[:, -1] / ev[:, 0], np.inf)
    cond = np.where(np.all(np.isfinite(cof), axis=(1, 2)), cond, np.inf)
    with np.errstate(invalid="ignore", divide="ignore"):
        ca = closest_approach(prob.rays, qq, bb)
    return dict(
        q=qq, b=bb, status=status, nit=nit, hist=hist, W=W, e=e, error=error,
        cofactor=cof, cond=cond, alpha=ca.alpha, beta=ca.beta, mask=mask,
        action=action, start_q=start_q, start_b=start_b, full=full,
    )


# ---------------------------------------------------------------------------
# results


@dataclasses.dataclass(frozen=True, eq=False)
class OrientationResult:
    """Outcome of one iterative solve, in the spirit of ``scipy.optimize.OptimizeResult``.

    Attributes
    ----------
    q : ndarray, shape (4,)
        Rotation (unit quaternion, canonical sign), left frame -> right frame.
    d : ndarray, shape (4,)
        ``b q`` (Rev (8)).
    R : ndarray, shape (3, 3)
        Rotation matrix of ``q`` (IJCV (53)).
    b : ndarray, shape (3,)
        Unit baseline in the right frame.
    E : ndarray, shape (3, 3)
        Essential matrix (OpenCV convention, unit Frobenius norm,
        :func:`relori.solutions.essential_from_rb`).
    error : float
        Weighted sum of squared coplanarity errors ``sum w_i e_i^2`` at the
        solution, with the weights evaluated there (IJCV (37)).
    iterations : int
        Number of steps (normal-equation solves) taken, both phases.
    success : bool
        ``status >= 0``.
    status : int
        Code from :data:`STATUS_MESSAGES`.
    message : str
        Its message.
    scheme : str
        ``"rev"`` or ``"ijcv"``.
    n : int
        Number of ray pairs used (with non-zero weight mask).
    weights : ndarray, shape (n_total,)
        Final weights ``w_i`` (zero for omitted pairs).
    residuals : ndarray, shape (n_total,)
        Coplanarity errors ``e_i = [b l'_i r_i]``.
    variance_factor : float
        ``error / (n - 5)``, IJCV (39); NaN for ``n = 5``.
    chi2 : float
        Test statistic ``sum w_i e_i^2 / sigma_0^2`` with the IJCV (11)
        weights of the given ``sigma`` (``sigma_0 = 1``); NaN without
        ``sigma`` or for ``n = 5``.
    chi2_dof : int
        ``n - 5``.
    chi2_pvalue : float
        Two-sided p-value of ``chi2`` against the chi-square distribution with
        ``n - 5`` degrees of freedom.  (IJCV section 7 says "five degrees of
        freedom"; the statistic has ``n - 5``.)
    chi2_passed : bool or None
        ``chi2_pvalue >= chi2_level``; None when not tested.
    covariance : ndarray, shape (6, 6)
        Covariance of ``(δb, δω)`` (right frame), ``variance_factor`` times
        :attr:`cofactor`; NaN for ``n = 5``.
    cofactor : ndarray, shape (6, 6)
        Top-left block of the inverse of the bordered normal matrix, mapped
        to ``(δb, δω)`` coordinates (IJCV section 7); multiply by an a-priori
        ``sigma_0^2`` for the a-priori covariance.
    condition : float
        Ratio of the largest to the smallest variance among the five
        independent directions of :attr:`cofactor` (the condition number of
        the normal matrix on the constraint surface, in ``(δb, δω)``
        coordinates); large near critical surfaces and saddle points (IJCV
        sections 7, 12).
    alpha, beta : ndarray, shape (n_total,)
        Distances along the left and right rays to the points of closest
        approach (IJCV (4)).
    n_positive : int
        Number of used pairs with ``alpha_i > 0`` and ``beta_i > 0``.
    is_positive : bool
        All used pairs positive (IJCV section 3: a *positive solution*).
    mostly_positive : bool
        At least ``positive_fraction`` of the used pairs positive.
    sign_action : str
        What the sign check did: ``"none"``, ``"reversed"`` (baseline),
        ``"dual"`` or ``"dual_reversed"`` (IJCV sections 9.1, 10).
    history : ndarray
        Error at the start (entry 0) and after each accepted step, each with
        the weights of its step (unit weights in the first phase).
    weight_derivative_steps : int
        Steps of the weighted phase taken with the derivative of the weights
        included (full Gauss-Newton on ``sum (sqrt(w_i) e_i)^2``), after a
        step with frozen weights failed to lower the weighted error.  That
        happens near the end (the frozen-weight step heads for the fixed point
        of reweighting, not for the minimum) and early when the weights vary
        strongly (typically a gross error).  Not part of Horn's schemes.
    start_q, start_b : ndarray
        The starting rotation and baseline.
    options : IterationOptions
        The settings used.

    Examples
    --------
    >>> from relori.rays import synthetic_scene
    >>> s = synthetic_scene(12, rng=4)
    >>> res = refine(s.rays, quat.update(s.q, [0.05, -0.03, 0.02]))
    >>> res.success, res.is_positive, bool(quat.angle_between(res.q, s.q) < 1e-10)
    (True, True, True)
    >>> sorted(res.to_dict())[:4]
    ['E', 'R', 'alpha', 'b']
    """

    q: np.ndarray
    d: np.ndarray
    R: np.ndarray
    b: np.ndarray
    E: np.ndarray
    error: float
    iterations: int
    success: bool
    status: int
    message: str
    scheme: str
    n: int
    weights: np.ndarray
    residuals: np.ndarray
    variance_factor: float
    chi2: float
    chi2_dof: int
    chi2_pvalue: float
    chi2_passed: bool | None
    covariance: np.ndarray
    cofactor: np.ndarray
    condition: float
    alpha: np.ndarray
    beta: np.ndarray
    n_positive: int
    is_positive: bool
    mostly_positive: bool
    sign_action: str
    history: np.ndarray
    weight_derivative_steps: int
    start_q: np.ndarray
    start_b: np.ndarray
    options: IterationOptions

    @property
    def nit(self) -> int:
        """Alias of :attr:`iterations` (scipy naming)."""
        return self.iterations

    @property
    def std(self) -> np.ndarray:
        """Standard deviations of ``(δb, δω)``: square roots of the covariance diagonal."""
        return np.sqrt(np.clip(np.diag(self.covariance), 0.0, None))

    def to_dict(self) -> dict:
        """Plain-Python dict (lists, floats, ints, str) for JSON output."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name == "options":
                v = dataclasses.asdict(v)
            elif isinstance(v, np.ndarray):
                v = np.where(np.isfinite(v), v, np.nan).tolist() if v.dtype.kind == "f" else v.tolist()
            elif isinstance(v, (np.floating, float)):
                v = float(v)
            elif isinstance(v, (np.integer,)):
                v = int(v)
            elif isinstance(v, np.bool_):
                v = bool(v)
            out[f.name] = v
        return out

    def __str__(self) -> str:
        axis, angle = quat.to_axis_angle(self.q)
        chi = "not tested (no sigma)"
        if self.chi2_passed is not None:
            chi = (f"T = {self.chi2:.4g}, dof {self.chi2_dof}, p = {self.chi2_pvalue:.3g} "
                   f"({'passed' if self.chi2_passed else 'FAILED'} at {self.options.chi2_level})")
        rows = [
            f"OrientationResult (scheme {self.scheme}, n = {self.n}): {self.message}",
            f"  error            {self.error:.6g}   (variance factor {self.variance_factor:.4g})",
            f"  iterations       {self.iterations}",
            f"  rotation q       {np.array2string(self.q, precision=8)}  "
            f"({np.degrees(angle):.4f} deg about {np.array2string(axis, precision=4)})",
            f"  baseline b       {np.array2string(self.b, precision=8)}",
            f"  positive pairs   {self.n_positive} / {self.n}   sign check: {self.sign_action}",
            f"  chi-square       {chi}",
            f"  condition        {self.condition:.3g}",
        ]
        return "\n".join(rows)

    __repr__ = __str__


def _result(prob: _Problem, S, P: dict, i: int) -> OrientationResult:
    opts = prob.opts
    mask = P["mask"][i] > 0
    n_eff = int(mask.sum())
    q, b = P["q"][i], P["b"][i]
    d = sol.d_from_qb(q, b)
    R = quat.to_matrix(q)
    E = sol.essential_from_rb(R, b)
    error = float(P["error"][i])
    dof = n_eff - 5
    vf = error / dof if dof > 0 else np.nan
    chi2 = np.nan
    pval = np.nan
    passed = None
    if prob.sigma_given and dof > 0:
        if prob.mode == "ijcv":
            chi2 = error
        else:
            wt = _estimated_weights(prob, q[None], b[None], P["mask"][i][None])[0]
            chi2 = float(np.sum(wt * P["e"][i] ** 2))
        cdf = dist.chi2_cdf(chi2, dof)
        pval = float(min(1.0, 2.0 * min(cdf, dist.chi2_sf(chi2, dof))))
        passed = bool(pval >= opts.chi2_level)
    alpha, beta = P["alpha"][i], P["beta"][i]
    n_pos = int(np.sum((alpha > 0) & (beta > 0) & mask))
    hist = P["hist"][i]
    hist = hist[np.isfinite(hist)]
    status = int(P["status"][i])
    cof = P["cofactor"][i]
    return OrientationResult(
        q=q, d=d, R=R, b=b, E=E, error=error, iterations=int(P["nit"][i]),
        success=status >= 0, status=status, message=STATUS_MESSAGES[status],
        scheme=S.name, n=n_eff, weights=P["W"][i], residuals=P["e"][i],
        variance_factor=float(vf), chi2=float(chi2), chi2_dof=int(dof), chi2_pvalue=float(pval),
        chi2_passed=passed, covariance=cof * vf, cofactor=cof, condition=float(P["cond"][i]),
        alpha=alpha, beta=beta, n_positive=n_pos, is_positive=bool(n_pos == n_eff),
        mostly_positive=bool(n_pos >= opts.positive_fraction * n_eff),
        sign_action=_ACTIONS[int(P["action"][i])], history=hist,
        weight_derivative_steps=int(P["full"][i]),
        start_q=P["start_q"][i], start_b=P["start_b"][i], options=opts,
    )


# ---------------------------------------------------------------------------
# public functions


@dataclasses.dataclass(frozen=True, eq=False)
class BaselineFit:
    """Best-fit unit baseline for given rotations (IJCV section 5; Rev section 2.4).

    Attributes
    ----------
    b : ndarray, shape (..., 3)
        Unit eigenvector of ``C = sum w_i c_i c_i^T`` (IJCV (14)) for its
        smallest eigenvalue, sign chosen so that most distances are positive.
    d : ndarray, shape (..., 4)
        ``b q`` (Rev section 2.4).
    error : ndarray, shape (...)
        The smallest eigenvalue, the minimum error for that rotation (IJCV (17)).
    n_positive : ndarray of int, shape (...)
        Ray pairs with both distances positive for the chosen sign.
    """

    b: np.ndarray
    d: np.ndarray
    error: np.ndarray
    n_positive: np.ndarray


def best_baseline(rays, q, weights=None) -> BaselineFit:
    """Closed-form best baseline for given rotations: smallest eigenvector of C (IJCV section 5).

    Minimises ``sum w_i (b . c_i)^2`` with ``c_i = l'_i x r_i`` over unit
    ``b`` (IJCV (12)-(17)); of ``b`` and ``-b`` (same error) the one giving
    more positive distances ``alpha_i, beta_i`` is returned (IJCV section 5,
    last paragraphs).

    Parameters
    ----------
    rays : RayPairs
        ``n >= 2`` ray pairs.
    q : array_like, shape (..., 4)
        Rotations (normalised internally).
    weights : array_like, shape (n,) or (..., n), optional
        Weights ``w_i``; unit weights by default (IJCV footnote 11).

    Returns
    -------
    BaselineFit

    Notes
    -----
    Conventions: ``b`` in the right frame, left centre -> right centre; used
    for the starting values of the iterations (Rev section 2.4).

    References
    ----------
    IJCV (12)-(17), section 5, footnote 11; Rev (37)-(43).

    Examples
    --------
    >>> from relori.rays import synthetic_scene
    >>> s = synthetic_scene(8, rng=3)
    >>> fit = best_baseline(s.rays, s.q)
    >>> # noise-free: the smallest eigenvalue of C is zero up to rounding, a few eps of
    >>> # trace C = sum |c_i|^2 <= n
    >>> bool(np.allclose(fit.b, s.b)), bool(fit.error <= 16 * np.finfo(float).eps * s.n)
    (True, True)
    """
    rays = _as_rays(rays)
    q = quat.normalize(quat._as_array(q, "q", 4, allow_complex=False))
    lp = quat.rotate(q[..., None, :], rays.left)
    c = quat.cross(lp, rays.right)
    w = np.ones(rays.n) if weights is None else np.asarray(weights, dtype=float)
    if w.shape[-1:] != (rays.n,) or not np.all(np.isfinite(w)) or np.any(w < 0):
        raise ValueError(f"weights must be finite, >= 0 and of shape (..., {rays.n})")
    C = np.einsum("...n,...ni,...nj->...ij", np.broadcast_to(w, c.shape[:-1]), c, c)
    vals, vecs = np.linalg.eigh(C)
    b = vecs[..., :, 0]
    with np.errstate(invalid="ignore", divide="ignore"):
        ca = closest_approach(rays, np.stack([q, q], axis=-2), np.stack([b, -b], axis=-2))
    npos = np.sum((ca.alpha > 0) & (ca.beta > 0), axis=-1)
    flip = npos[..., 1] > npos[..., 0]
    b = np.where(flip[..., None], -b, b)
    return BaselineFit(
        b=b, d=sol.d_from_qb(q, b), error=np.maximum(vals[..., 0], 0.0),
        n_positive=np.where(flip, npos[..., 1], npos[..., 0]),
    )


def _starts(rays, q, b, d, prob):
    q = quat._as_array(q, "q", 4, allow_complex=False)
    single = q.ndim == 1
    q = np.atleast_2d(q)
    if q.ndim != 2:
        raise ValueError(f"q must have shape (4,) or (k, 4), got {q.shape}")
    if not np.all(np.isfinite(q)) or np.any(np.linalg.norm(q, axis=1) == 0):
        raise ValueError("q must be finite and non-zero")
    q = quat.normalize(q)
    if b is not None and d is not None:
        raise ValueError("give at most one of b and d")
    if d is not None:
        d = np.atleast_2d(quat._as_array(d, "d", 4, allow_complex=False))
        d = np.broadcast_to(d, q.shape)
        if not np.all(np.isfinite(d)):
            raise ValueError("d must be finite")
        b = sol.b_from_qd(q, d)
    if b is None:
        b = best_baseline(rays, q).b
    else:
        b = np.broadcast_to(np.atleast_2d(quat._as_array(b, "b", 3, allow_complex=False)),
                            (q.shape[0], 3)).copy()
        nb = np.linalg.norm(b, axis=1)
        if not np.all(np.isfinite(b)) or np.any(nb == 0):
            raise ValueError("b must be finite and non-zero (d must not be parallel to q)")
        b = b / nb[:, None]
    return q, b, single


def refine_many(rays, q, b=None, *, d=None, keep=None, scheme: str = "rev",
                weights="ijcv", sigma=None, sigma_right=None, options=None) -> list:
    """Iterate from many starts at once (vectorised); one :class:`OrientationResult` per start.

    Parameters
    ----------
    rays : RayPairs
        ``n >= 5`` ray pairs.
    q : array_like, shape (k, 4)
        Starting rotations.
    b : array_like, shape (k, 3) or (3,), optional
        Starting baselines; by default the best baseline for each rotation
        (:func:`best_baseline`, Rev section 2.4).
    d : array_like, shape (k, 4), optional
        Starting ``d`` instead of ``b`` (``b = d q*``).
    keep : array_like of bool, shape (n,) or (k, n), optional
        Which ray pairs each path uses (others get weight zero) -- e.g. the
        leave-one-out subsets of IJCV section 10.  At least 5 per path.
    scheme, weights, sigma, sigma_right, options
        As in :func:`refine`.

    Returns
    -------
    list of OrientationResult

    Notes
    -----
    Conventions: as :func:`refine`; all paths advance together, one numpy call
    per operation, each with its own status.

    References
    ----------
    IJCV sections 6-10; Rev sections 2-2.4.

    Examples
    --------
    >>> from relori.rays import synthetic_scene
    >>> s = synthetic_scene(10, rng=2)
    >>> q0 = quat.update(np.stack([s.q, s.q]), [[0.1, 0, 0], [0, 0.1, 0]])
    >>> [r.success for r in refine_many(s.rays, q0, weights="unit")]
    [True, True]
    """
    prob = _problem(rays, weights, sigma, sigma_right, options)
    S = _scheme(scheme)
    q, b, _ = _starts(prob.rays, q, b, d, prob)
    if prob.n < 5:
        raise ValueError(f"rays must contain at least 5 ray pairs, got {prob.n}")
    mask = _keep(keep, q.shape[0], prob.n)
    P = _paths(prob, S, q, b, mask)
    return [_result(prob, S, P, i) for i in range(q.shape[0])]


def refine(rays, q, b=None, *, d=None, scheme: str = "rev", weights="ijcv", sigma=None,
           sigma_right=None, options=None) -> OrientationResult:
    """Iterate from one starting rotation (and baseline) to a local minimum.

    Parameters
    ----------
    rays : RayPairs or (left, right)
        ``n >= 5`` ray pairs.
    q : array_like, shape (4,)
        Starting rotation.
    b : array_like, shape (3,), optional
        Starting baseline; by default the closed-form best baseline for ``q``
        (IJCV section 5, Rev section 2.4).
    d : array_like, shape (4,), optional
        Starting ``d = b q`` instead of ``b``.
    scheme : {"rev", "ijcv"}, default "rev"
        Rev section 2 (q, d) or IJCV sections 6-8 (b, δω).
    weights : {"ijcv", "unit"} or array_like of shape (n,), default "ijcv"
        ``"ijcv"`` (alias ``"rev"``): IJCV (11) = Rev (17) from ``sigma``,
        held constant within a step, after a first phase with unit weights;
        ``"unit"``; or fixed weights.
    sigma : float or array_like of shape (n,), optional
        Standard deviation (radians) of the left ray directions
        perpendicular to the epipolar plane; enables the chi-square test.
    sigma_right : float or array_like of shape (n,), optional
        The same for the right rays (default: ``sigma``).
    options : IterationOptions or str, optional
        Settings or a preset name (:data:`PRESETS`).

    Returns
    -------
    OrientationResult
        Failure (not converging, abandoned, singular) is reported in
        ``success``/``status``/``message``, not raised.

    Raises
    ------
    ValueError
        For fewer than 5 ray pairs or malformed arguments (named).

    Notes
    -----
    Conventions: see the module docstring.

    References
    ----------
    IJCV sections 4-10, (11), (26), (34)-(47); Rev sections 2-2.2, (17),
    (25)-(36).

    Examples
    --------
    >>> from relori.rays import synthetic_scene
    >>> s = synthetic_scene(30, rng=0, noise_px=0.5)
    >>> res = refine(s.rays, quat.update(s.q, [0.1, 0.0, -0.1]), sigma=0.5 / 800)
    >>> res.success, res.sign_action, bool(quat.angle_between(res.q, s.q) < 1e-2)
    (True, 'none', True)
    >>> res.chi2_dof, res.chi2_passed
    (25, True)
    >>> res_ijcv = refine(s.rays, res.q, res.b, scheme="ijcv", sigma=0.5 / 800)
    >>> # the same minimum, to the precision that ftol = 1e-12 asks for (~1e-6 std)
    >>> bool(quat.angle_between(res.q, res_ijcv.q) < 1e-5 * np.max(res.std))
    True
    """
    q_arr = quat._as_array(q, "q", 4, allow_complex=False)
    if q_arr.ndim != 1:
        raise ValueError(f"q must have shape (4,), got {q_arr.shape}; use refine_many")
    # (checked here, not cast: a complex b or d is refused with its name, as q is)
    b = None if b is None else quat._as_array(b, "b", 3, allow_complex=False)
    d = None if d is None else quat._as_array(d, "d", 4, allow_complex=False)
    out = refine_many(rays, q_arr[None], None if b is None else b[None],
                      d=None if d is None else d[None], scheme=scheme,
                      weights=weights, sigma=sigma, sigma_right=sigma_right, options=options)
    return out[0]


def same_solution(q1, d1, q2, d2, *, atol: float = 1e-5) -> np.ndarray:
    """Whether ``(q2, d2)`` is one of the eight ``(+-q1, +-d1), (+-d1, +-q1)`` (Rev section 1.2).

    Parameters
    ----------
    q1, d1, q2, d2 : array_like, shape (..., 4)
        Unit quaternions; broadcast.
    atol : float, default 1e-5
        Tolerance on the Euclidean distance in ``(q, d)`` (8 components).

    Returns
    -------
    ndarray of bool, shape (...)

    Notes
    -----
    Conventions: the eight pairs are four physical solutions (``(R, b)``,
    ``(R, -b)``, the swap and the dual), each twice; see
    :func:`relori.solutions.sign_group`.

    References
    ----------
    Rev section 1.2; IJCV section 9.1.

    Examples
    --------
    >>> q, d = np.array([1.0, 0, 0, 0]), np.array([0.0, 0, 0, 1])
    >>> bool(same_solution(q, d, d, -q)), bool(same_solution(q, d, q, [0.0, 1, 0, 0]))
    (True, False)
    """
    qs, ds = sol.sign_group(q1, d1)
    q2 = quat._as_array(q2, "q2", 4)[..., None, :]
    d2 = quat._as_array(d2, "d2", 4)[..., None, :]
    dist = np.sqrt(np.sum((qs - q2) ** 2, axis=-1) + np.sum((ds - d2) ** 2, axis=-1))
    return np.min(dist, axis=-1) <= atol


@dataclasses.dataclass(frozen=True, eq=False)
class SearchResult:
    """Distinct local minima found from many starts (IJCV section 11; Rev section 2.3).

    Attributes
    ----------
    minima : tuple of OrientationResult
        Distinct minima modulo the 8-fold symmetry, positive ones first
        (``mostly_positive``), each group by increasing error.
    hits : ndarray of int, shape (len(minima),)
        How many starts converged to each minimum.
    best : OrientationResult or None
        The positive minimum of least error (IJCV section 11: "choose the
        solution that has all positive signs ... and the smallest total
        error"); None if no positive minimum was found.
    path_status : ndarray of int, shape (n_starts,)
        Status of every path (:data:`STATUS_MESSAGES`).
    path_minimum : ndarray of int, shape (n_starts,)
        Index into ``minima`` reached by every path, -1 for failed paths.
    n_starts, n_converged, n_abandoned, n_failed : int
        Path counts (abandoned: status -2; failed: other negative statuses).
    success : bool
        A positive minimum was found.
    message : str
    scheme : str
    seed : int or None
        The int seed used to draw random starts, if any.

    Examples
    --------
    >>> from relori.rays import synthetic_scene
    >>> s = synthetic_scene(15, rng=1, noise_px=0.3)
    >>> res = global_search(s.rays, "tetrahedral", sigma=0.3 / 800)
    >>> res.success, res.n_starts, bool(quat.angle_between(res.best.q, s.q) < 0.01)
    (True, 12, True)
    """

    minima: tuple
    hits: np.ndarray
    best: OrientationResult | None
    path_status: np.ndarray
    path_minimum: np.ndarray
    n_starts: int
    n_converged: int
    n_abandoned: int
    n_failed: int
    success: bool
    message: str
    scheme: str
    seed: int | None = None

    @property
    def n_minima(self) -> int:
        """Number of distinct minima."""
        return len(self.minima)

    @property
    def n_positive_minima(self) -> int:
        """Number of distinct minima that are (mostly) positive."""
        return sum(m.mostly_positive for m in self.minima)

    def to_dict(self) -> dict:
        """Plain-Python dict for JSON output (minima as dicts, arrays as lists)."""
        return {
            "minima": [m.to_dict() for m in self.minima],
            "hits": self.hits.tolist(),
            "best": None if self.best is None else self.minima.index(self.best),
            "path_status": self.path_status.tolist(),
            "path_minimum": self.path_minimum.tolist(),
            "n_starts": self.n_starts, "n_converged": self.n_converged,
            "n_abandoned": self.n_abandoned, "n_failed": self.n_failed,
            "success": self.success, "message": self.message, "scheme": self.scheme,
            "seed": self.seed,
        }

    def __str__(self) -> str:
        rows = [
            f"SearchResult (scheme {self.scheme}): {self.message}",
            f"  starts {self.n_starts}: converged {self.n_converged}, abandoned "
            f"{self.n_abandoned}, failed {self.n_failed}; distinct minima {self.n_minima}",
            "    #  hits        error   positive  rotation (deg)  baseline",
        ]
        for i, (m, h) in enumerate(zip(self.minima, self.hits)):
            _, ang = quat.to_axis_angle(m.q)
            mark = "*" if m is self.best else " "
            rows.append(
                f"  {mark}{i:2d}  {h:4d}  {m.error:11.4e}  {m.n_positive:4d}/{m.n:<4d}  "
                f"{np.degrees(ang):13.4f}  {np.array2string(m.b, precision=4)}"
            )
        return "\n".join(rows)

    __repr__ = __str__


def _collect(results, opts, scheme, seed=None) -> SearchResult:
    status = np.array([r.status for r in results], dtype=int)
    ok = [i for i, r in enumerate(results) if r.success]
    ok.sort(key=lambda i: results[i].error)
    reps: list = []
    hits: list = []
    which = np.full(len(results), -1)
    for i in ok:
        r = results[i]
        for j, m in enumerate(reps):
            if same_solution(m.q, m.d, r.q, r.d, atol=opts.distinct_tol):
                hits[j] += 1
                which[i] = j
                if r.mostly_positive and not m.mostly_positive:
                    reps[j] = r  # represent the class by a positive member
                break
        else:
            which[i] = len(reps)
            reps.append(r)
            hits.append(1)
    order = sorted(range(len(reps)), key=lambda j: (not reps[j].mostly_positive, reps[j].error))
    inv = np.empty(len(order), dtype=int)
    inv[order] = np.arange(len(order))
    minima = tuple(reps[j] for j in order)
    hits_arr = np.array([hits[j] for j in order], dtype=int)
    which = np.where(which >= 0, inv[np.maximum(which, 0)] if len(order) else -1, -1)
    best = minima[0] if minima and minima[0].mostly_positive else None
    n_ab = int(np.sum(status == -2))
    n_conv = int(np.sum(status >= 0))
    if best is not None:
        msg = (f"{len(minima)} distinct minima from {len(results)} starts; best positive "
               f"minimum error {best.error:.4g}")
    elif minima:
        most = max(minima, key=lambda m: m.n_positive)
        msg = (f"{len(minima)} distinct minima from {len(results)} starts, none positive: "
               f"at most {most.n_positive} of {most.n} pairs, positive_fraction "
               f"{opts.positive_fraction}")
    else:
        msg = f"no path from {len(results)} starts converged"
    return SearchResult(
        minima=minima, hits=hits_arr, best=best, path_status=status, path_minimum=which,
        n_starts=len(results), n_converged=n_conv, n_abandoned=n_ab,
        n_failed=len(results) - n_conv - n_ab, success=best is not None, message=msg,
        scheme=scheme, seed=seed,
    )


def global_search(rays, starts="icosahedral", *, baselines=None, scheme: str = "rev",
                  weights="ijcv", sigma=None, sigma_right=None, options=None,
                  rng=None) -> SearchResult:
    """Iterate from every start and collect the distinct minima (IJCV section 11; Rev section 2.3).

    Parameters
    ----------
    rays : RayPairs
        ``n >= 5`` ray pairs.
    starts : str, int or array_like of shape (k, 4), default "icosahedral"
        Starting rotations: a group name for :func:`relori.groups.rotation_group`,
        ``"hemisphere"`` (60 points of :func:`relori.groups.hemisphere`),
        ``"random"`` (30 random rotations, Rev section 2.3 "fewer than thirty
        or so"), an int ``k`` (``k`` random rotations), or an array.
    baselines : array_like, shape (k, 3), optional
        Starting baselines; by default the closed-form best baseline for each
        rotation (IJCV section 5, Rev section 2.4).
    scheme, weights, sigma, sigma_right, options
        As in :func:`refine`.
    rng : None, int, SeedSequence or numpy.random.Generator
        For random starts.

    Returns
    -------
    SearchResult
        For ``n = 5`` the minima are exact solutions (error ~ 0).

    Notes
    -----
    Conventions: all starts are iterated together, one numpy call per
    operation; two minima are identified if they are related by the 8-fold
    group of Rev section 1.2 (``same_solution``).

    References
    ----------
    IJCV sections 9.2, 11; Rev sections 2.2-2.4.

    Examples
    --------
    >>> from relori.rays import synthetic_scene
    >>> s = synthetic_scene(5, rng=3)
    >>> res = global_search(s.rays, "icosahedral", weights="unit")
    >>> # five pairs: an exact solution, each e_i at rounding level (<= exact_rms ~ 45 eps)
    >>> exact = res.best.error <= s.n * (64 * np.finfo(float).eps) ** 2
    >>> bool(exact), bool(quat.angle_between(res.best.q, s.q) < 1e-8)
    (True, True)
    """
    seed = int(rng) if isinstance(rng, numbers.Integral) and not isinstance(rng, bool) else None
    if isinstance(starts, str):
        if starts == "random":
            q0 = groups.random_rotations(30, rng=rng)
        elif starts == "hemisphere":
            q0 = groups.hemisphere(60)
        else:
            q0 = groups.rotation_group(starts)
    elif isinstance(starts, numbers.Integral) and not isinstance(starts, bool):
        if starts < 1:
            raise ValueError(f"starts as an int must be >= 1, got {starts}")
        q0 = groups.random_rotations(int(starts), rng=rng)
    else:
        q0 = quat._as_array(starts, "starts", 4, allow_complex=False)
        if q0.ndim != 2 or q0.shape[0] < 1:
            raise ValueError(f"starts must have shape (k, 4), got {q0.shape}")
    results = refine_many(rays, q0, baselines, scheme=scheme, weights=weights, sigma=sigma,
                          sigma_right=sigma_right, options=options)
    opts = results[0].options
    return _collect(results, opts, _scheme(scheme).name, seed)
