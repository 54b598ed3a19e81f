"""Robust relative pose from correspondences with gross errors (wrong matches).

:func:`estimate_relative_pose` takes pixel correspondences and intrinsic
matrices (OpenCV / PoseLib style); :func:`robust_orientation` is the same
estimator on ray pairs with angular noise levels.  The pipeline:

1. **Hypotheses.**  Rounds of random minimal subsets of five pairs (uniform,
   or PROSAC-ordered by ``quality``; Chum & Matas 2005) are solved together by
   the compiled first pass of :func:`relori.fivepoint.solve_five_point_batch`
   (homotopy continuation; read straight from its endpoint report, the rare
   subset it does not find clean the long way: every real solution with all
   ten distances positive is a hypothesis).
2. **Scoring.**  The Sampson error of each pair in the angular domain,
   normalised by its own noise level, ``z_i = r^T E l / sqrt(s_l^2 |P_l E^T
   r|^2 + s_r^2 |P_r E l|^2)`` (``P`` the projector onto the tangent plane of
   the unit ray): the first-order distance of the pair to the epipolar
   constraint in standard deviations, the same normalisation as Horn's
   weights IJCV (11).  The quality of a hypothesis is the MSAC cost
   marginalised over an unknown noise scale uniform on ``(0, s_max]`` (the
   idea of MAGSAC++, Barath et al. 2020, eqs. (3)-(6)), which has the closed
   form ``rho(x) = 1 - (1 - x)^2`` for ``x = |z| / T < 1`` and 1 beyond, with
   the cut-off ``T = threshold * max_scale``: a redescending cost without a
   hard inlier/outlier decision.  Hypotheses are scored block by block of
   points and rejected early by Wald's sequential probability ratio test
   (SPRT; Chum & Matas 2008, section 3, eq. (2) and the threshold A of eq. (5)).
3. **Local optimisation** (LO-RANSAC, Chum et al. 2003): every new best
   hypothesis is improved by iteratively reweighted least squares: a weighted
   linear (eight-point) estimate on its inliers and Gauss-Newton steps on the
   manifold of essential matrices ``(R, t) in SO(3) x S^2`` with the Sampson
   denominators fixed per step; the better of the two is kept.
4. **Budget.**  Rounds stop when ``k >= log(1 - c) / log(1 - eps^5)``
   subsets were drawn, ``eps`` the inlier ratio of the best hypothesis so far
   and ``c`` the confidence, or at ``max_iterations`` (default: the number that
   reaches ``c`` at ``eps = 0.2``, 80 % outliers).  When the cap stops the run first, the
   result says so (``success=False``, status 1); the pose is still returned.
5. **Final refinement** on the inliers (Gauss-Newton, inliers re-classified
   at the refined pose, up to three times; a pair whose right ray lies
   outside the arc from ``R l`` to ``t`` by more than the noise allows, i.e.
   behind a camera, is not an inlier), then the checks that make the
   status honest: enough distinct inlier pairs (status 3), a baseline that
   the inliers determine (a pure rotation explains them as well: status 2),
   an inlier set that wrong models would not reach by chance (a contrario,
   status 5), a small first-order standard deviation (status 4), and near a
   critical surface (status 4 too): no second interpretation -- a runner-up
   of the search, or a start along the flattest direction, refined -- within
   the 95 % likelihood confidence region, and, when the relative curvature
   along the flattest direction says the linear approximation fails there,
   that region's extent along it within ``max_std``.

Conventions
-----------
OpenCV's: ``x2^T E x1 = 0`` for the normalised image points (rays) ``x1``
of the first (left) and ``x2`` of the second (right) camera, ``x2 ~ R x1 + t``,
``E = [t]_x R`` with unit ``t`` and unit Frobenius norm.  In relori's terms
(:mod:`relori`): ``R = R(q)`` with ``q`` rotating left into right, ``t = -b``
with ``b`` the unit baseline in the right frame.  Every random choice derives
from ``seed``; no global state is read or changed.

References
----------
M.A. Fischler and R.C. Bolles, "Random sample consensus", CACM 24 (1981).
P.H.S. Torr and A. Zisserman, "MLESAC: a new robust estimator with
application to estimating image geometry", CVIU 78 (2000), section 3 (the
Gaussian-uniform mixture of the final refinement).
L. Moisan and B. Stival, "A probabilistic criterion to detect rigid point
matches between two images and estimate the fundamental matrix", IJCV 57
(2004) (number of false alarms).
O. Chum, J. Matas and J. Kittler, "Locally optimized RANSAC", DAGM (2003).
O. Chum and J. Matas, "Matching with PROSAC -- progressive sample
consensus", CVPR (2005).
O. Chum and J. Matas, "Optimal randomized RANSAC", PAMI 30 (2008), eqs. (2), (5).
D. Barath, J. Noskova, M. Ivashechkin and J. Matas, "MAGSAC++, a fast,
reliable and accurate robust estimator", CVPR (2020).
R. Hartley and A. Zisserman, *Multiple View Geometry*, 2nd ed. (2003),
sections 9.6 (E decomposition), 11.4.3 (Sampson error).
IJCV: B.K.P. Horn, "Relative Orientation", IJCV 4 (1990), (11) (weights),
section 12 (critical surfaces, two interpretations).
D.M. Bates and D.G. Watts, "Relative curvature measures of nonlinearity",
J. R. Statist. Soc. B 42 (1980) 1-25, section 2.5 (the curvature test);
*Nonlinear Regression Analysis and Its Applications*, Wiley (1988), section
2.3 (likelihood confidence regions ``S <= S_min (1 + p / (n - p) F)``).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import time

import numpy as np

from relori import quaternion as quat
from relori import solutions as _sol
from relori.estimate import _curvature_fails, _likelihood_rise, _quantile, count_distinct_pairs
from relori.iterative import _check_sigma as _check_sigma_iterative
from relori.rays import MAX_SIGMA_RADIANS, _check_radians, _max_sigma_px, _validate_K, _validate_pixels, _validate_rays

__all__ = ["ROBUST_STATUS", "RobustPoseResult", "estimate_relative_pose", "robust_orientation",
           "required_iterations", "default_max_iterations", "sampson_errors"]

#: Status codes of :class:`RobustPoseResult` (``success`` is ``status == 0``).
ROBUST_STATUS = {
    0: "pose found: the confidence was reached and the inliers determine the pose",
    1: "max_iterations ran out before the requested confidence was reached (the best pose "
       "found is returned)",
    2: "the inliers are explained by a pure rotation: the baseline direction is undetermined "
       "(the rotation is returned, t and E are NaN)",
    3: "too few distinct inlier pairs to determine the pose",
    4: "the inliers do not determine the pose: its standard deviation is too large (few "
       "inliers, or near a critical configuration)",
    5: "the inliers are not significant: wrong models reach as many on these data by chance",
    -1: "no real positive five-point solution in any subset drawn",
}

_SAMPLE = 5
_MIN_ROUND = 8         # first round: few subsets suffice without outliers
_LO_PASSES = 3         # local optimisation: IRLS passes, Gauss-Newton steps per pass
_POOL = 8              # hypotheses of least cost kept for the near-critical check
_LO_STEPS = 5
_GN_REL = 1e-10        # Gauss-Newton stops when a step lowers the cost by less than this, relatively
                       # (then it moves the pose by ~ sqrt(1e-10 m) standard deviations, m pairs)


# --------------------------------------------------------------------------- budget
def required_iterations(inlier_ratio: float, confidence: float, sample_size: int = _SAMPLE) -> int:
    """Subsets needed to draw an all-inlier one with probability ``confidence``.

    ``ceil(log(1 - c) / log(1 - eps^m))`` (Fischler & Bolles 1981), at least 1.

    Parameters
    ----------
    inlier_ratio : float
        ``eps`` in [0, 1].
    confidence : float
        ``c`` in (0, 1).
    sample_size : int, default 5

    Returns
    -------
    int
        A huge number (``2**62``) when ``eps^m`` underflows to 0.

    Examples
    --------
    >>> required_iterations(0.3, 0.9999), required_iterations(0.5, 0.99), required_iterations(1.0, 0.99)
    (3786, 146, 1)
    """
    p = float(inlier_ratio) ** sample_size
    if p >= 1.0:
        return 1
    if p <= 0.0:
        return 2**62
    return max(1, int(math.ceil(math.log1p(-confidence) / math.log1p(-p))))


def default_max_iterations(confidence: float) -> int:
    """The default cap: the subsets that reach ``confidence`` at 20 % inliers (80 % outliers).

    The adaptive rule stops the search earlier whenever the best hypothesis
    has more inliers; the cap binds only below 20 % inliers, and then the
    result says that the confidence was not reached (status 1).  Without any
    five inliers the search runs to the cap.

    Examples
    --------
    >>> default_max_iterations(0.9999), default_max_iterations(0.99)
    (28778, 14389)
    """
    return required_iterations(0.2, confidence)


# --------------------------------------------------------------------------- geometry


def _essential(R, t):
    """``[t]_x R`` normalised to unit Frobenius norm (broadcast over leading axes).

    Row by row, ``([t]_x R)_i = t_j R_k - t_k R_j`` for ``(i, j, k)`` cyclic:
    the products of ``skew(t) @ R`` without its zero terms or the assembly of
    ``skew(t)``, which cost more than the products themselves on the single
    matrices of the local optimisation.
    """
    R = np.asarray(R, dtype=float)
    t = np.asarray(t, dtype=float)
    if R.ndim == 2 and t.ndim == 1:                  # one matrix: the same products, as rows
        E = np.array([t[1] * R[2] - t[2] * R[1], t[2] * R[0] - t[0] * R[2], t[0] * R[1] - t[1] * R[0]])
        return E / math.sqrt(float(np.sum(E * E)))
    t = t[..., None]
    E = np.empty(np.broadcast_shapes(R.shape, t.shape[:-2] + (3, 3)))
    E[..., 0, :] = t[..., 1, :] * R[..., 2, :] - t[..., 2, :] * R[..., 1, :]
    E[..., 1, :] = t[..., 2, :] * R[..., 0, :] - t[..., 0, :] * R[..., 2, :]
    E[..., 2, :] = t[..., 0, :] * R[..., 1, :] - t[..., 1, :] * R[..., 0, :]
    return E / np.sqrt(np.sum(E * E, axis=(-2, -1), keepdims=True))


def _products(L, Rr):
    """Per-pair products ``(r l^T, r r^T, l l^T)``, each flattened to (9, m), for :func:`_sampson`."""
    return (np.einsum("mi,mj->ijm", Rr, L).reshape(9, -1),
            np.einsum("mi,mj->ijm", Rr, Rr).reshape(9, -1),
            np.einsum("mi,mj->ijm", L, L).reshape(9, -1))


def _quadratic_forms(E):
    """``E``, ``E E^T`` and ``E^T E`` flattened to (H, 9) for :func:`_sampson`."""
    H = len(E)
    return (E.reshape(H, 9), (E @ E.transpose(0, 2, 1)).reshape(H, 9),
            (E.transpose(0, 2, 1) @ E).reshape(H, 9))


def _sampson_parts(E, L, Rr, vl, vr, prod=None, forms=None):
    """``e = r^T E l`` and the variance ``s^2`` of :func:`_sampson` (``z = e / s``), each (H, m)."""
    A, Qr, Ql = _products(L, Rr) if prod is None else prod
    E9, G9, F9 = _quadratic_forms(E) if forms is None else forms
    num = E9 @ A
    num2 = num * num
    return num, vl * np.maximum(G9 @ Qr - num2, 0.0) + vr * np.maximum(F9 @ Ql - num2, 0.0)


def _sampson(E, L, Rr, vl, vr, prod=None, forms=None):
    """Normalised angular Sampson errors, shape (H, m), for E (H, 3, 3), unit rays (m, 3).

    ``vl, vr`` are the variances (m,) of the left and right ray directions.
    With ``e = r^T E l``: ``|P_l E^T r|^2 = r^T E E^T r - e^2`` and ``|P_r E l|^2
    = l^T E^T E l - e^2``, each a product of the flattened ``E E^T`` (``E^T E``)
    with the pair's ``r r^T`` (``l l^T``): three matrix products over the pairs
    (``prod`` from :func:`_products`, ``forms`` from :func:`_quadratic_forms`
    when already at hand).
    """
    num, den = _sampson_parts(E, L, Rr, vl, vr, prod, forms)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = num / np.sqrt(den)
    return np.where(np.isfinite(z), z, np.where(num == 0, 0.0, np.inf))


def sampson_errors(E, rays_left, rays_right, sigma, sigma_right=None) -> np.ndarray:
    """Angular Sampson errors of ray pairs under essential matrices, in standard deviations.

    Parameters
    ----------
    E : array_like (3, 3) or (H, 3, 3)
        Essential matrices (OpenCV convention, any scale).
    rays_left, rays_right : array_like (n, 3)
        Ray directions (normalised internally).
    sigma : float or array_like (n,)
        Standard deviation (radians) of the left ray directions.
    sigma_right : float or array_like (n,), optional
        The same for the right rays (default ``sigma``).

    Returns
    -------
    ndarray (n,) or (H, n)
        ``z_i = r^T E l / sqrt(s_l^2 |P_l E^T r|^2 + s_r^2 |P_r E l|^2)``:
        the first-order (Sampson) distance of the pair to the constraint
        ``r^T E l = 0`` in units of its standard deviation, ``P_v = I - v v^T``.

    References
    ----------
    Hartley & Zisserman (2003) section 11.4.3; IJCV (11).

    Examples
    --------
    >>> from relori.rays import synthetic_scene
    >>> s = synthetic_scene(6, rng=0)
    >>> E = _essential(s.R, -s.b)
    >>> bool(np.max(np.abs(sampson_errors(E, s.rays.left, s.rays.right, 1e-3))) < 1e-9)
    True
    """
    L = _validate_rays(rays_left, "rays_left")
    Rr = _validate_rays(rays_right, "rays_right")
    L = L / np.linalg.norm(L, axis=1, keepdims=True)
    Rr = Rr / np.linalg.norm(Rr, axis=1, keepdims=True)
    sl = _check_sigma(sigma, "sigma", L.shape[0])
    sr = sl if sigma_right is None else _check_sigma(sigma_right, "sigma_right", L.shape[0])
    E = np.asarray(E, dtype=float)
    single = E.ndim == 2
    z = _sampson(E.reshape(-1, 3, 3), L, Rr, sl ** 2, sr ** 2)
    return z[0] if single else z


def _depths(R, t, L, Rr):
    """Distances ``alpha`` (left) and ``beta`` (right) with ``beta r = alpha R l + t``, unit rays.

    With ``m = R l`` and ``c = m x r``: ``alpha = -(t x r) . c / |c|^2`` and
    ``beta = -(t x m) . c / |c|^2``; by ``(a x b) . (c x d) = (a . c)(b . d) -
    (a . d)(b . c)`` and ``|m| = |r| = 1`` the numerators are ``(t . r)(m .
    r) - t . m`` and ``t . r - (t . m)(m . r)``: three dot products per pair
    (:func:`_depth_numerators`).
    """
    num_a, num_b, m = _depth_numerators(R, t, L, Rr)
    c = quat.cross(m, Rr)
    cc = np.einsum("ij,ij->i", c, c)
    with np.errstate(divide="ignore", invalid="ignore"):
        return num_a / cc, num_b / cc


def _depth_numerators(R, t, L, Rr):
    """The numerators of :func:`_depths` (and ``m = R l``): the depths' signs, ``|c|^2 >= 0``.

    ``sign * alpha > 0`` exactly when ``sign * numerator > 0``, also where
    ``|c|^2 = 0`` (an infinite depth of the numerator's sign, or NaN with a
    zero numerator): a count of pairs in front needs no cross product.
    """
    m = L @ R.T
    mr = np.einsum("ij,ij->i", m, Rr)
    tm, tr = m @ t, Rr @ t
    return tr * mr - tm, tr - tm * mr, m


def _decompose(E):
    """The four ``(R, t)`` of an essential matrix (Hartley & Zisserman (2003) result 9.19)."""
    U, _, Vt = np.linalg.svd(E)
    if np.linalg.det(U) < 0:
        U = -U
    if np.linalg.det(Vt) < 0:
        Vt = -Vt
    W = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    out = []
    for Rc in (U @ W @ Vt, U @ W.T @ Vt):
        for s in (1.0, -1.0):
            out.append((Rc, s * U[:, 2]))
    return out


def _tangent_basis(t):
    """An orthonormal basis (3, 2) of the plane orthogonal to the unit vector ``t``."""
    t0, t1, t2 = (float(x) for x in t)
    if abs(t0) < 0.9:                       # u = t x e_0
        u0, u1, u2 = 0.0, t2, -t1
    else:                                   # u = t x e_1
        u0, u1, u2 = -t2, 0.0, t0
    k = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
    u0, u1, u2 = u0 / k, u1 / k, u2 / k
    return np.array([[u0, t1 * u2 - t2 * u1], [u1, t2 * u0 - t0 * u2], [u2, t0 * u1 - t1 * u0]])


def _rodrigues(w):
    """``exp([w]_x) = cos th I + sin th [k]_x + (1 - cos th) k k^T``, ``th = |w|``, ``k = w / th``."""
    x, y, z = (float(v) for v in w)
    th = math.sqrt(x * x + y * y + z * z)
    if th < 1e-300:
        return np.eye(3)
    x, y, z = x / th, y / th, z / th
    c, s = math.cos(th), math.sin(th)
    d = 1.0 - c
    return np.array([[c + d * x * x, d * x * y - s * z, d * x * z + s * y],
                     [d * x * y + s * z, c + d * y * y, d * y * z - s * x],
                     [d * x * z - s * y, d * y * z + s * x, c + d * z * z]])


# --------------------------------------------------------------------------- costs
def _rho(z, T):
    """MSAC marginalised over a uniform scale: ``1 - (1 - x)^2``, ``x = min(|z| / T, 1)``."""
    x = np.minimum(np.abs(z) / T, 1.0)
    return 1.0 - (1.0 - x) ** 2


def _irls_weights(z, T):
    """Smooth weights vanishing at the cut-off (MAGSAC++-like), Tukey's biweight ``(1 - x^2)^2``."""
    x = np.minimum(np.abs(z) / T, 1.0)
    return (1.0 - x * x) ** 2


# --------------------------------------------------------------------------- local optimisation
def _sampson_state(R, t, B, L, Rr, vl, vr):
    """``z`` of :func:`_sampson_jacobian` and what its Jacobian needs (:func:`_state_jacobian`).

    All in the right-handed orthonormal frame ``(t, B_0, B_1)`` of
    :func:`_tangent_basis` (``Tb``): the components ``P = r^T Tb`` and ``Q =
    m^T Tb`` (``m = R l``) in two matrix products, ``e = r . (t x m) = P_2 Q_1
    - P_1 Q_2`` from them.  A trial step of :func:`_gauss_newton` needs only
    ``z`` at the trial pose; the Jacobian is formed from the returned state
    when the step is taken.  Broadcast over leading axes of ``R`` (K, 3, 3),
    ``t`` (K, 3) and ``B`` (K, 3, 2): then ``z`` is (K, m), for the profiles
    of :func:`_profile_reach` followed together.
    """
    Tb = np.empty(np.shape(t)[:-1] + (3, 3))
    Tb[..., 0], Tb[..., 1:] = t, B
    P, Q = Rr @ Tb, L @ (np.swapaxes(R, -1, -2) @ Tb)
    rt, mt = P[..., 0], Q[..., 0]
    e = P[..., 2] * Q[..., 1] - P[..., 1] * Q[..., 2]
    ee = (vl + vr) * e * e
    s2 = np.maximum(vl * (1.0 - rt * rt) + vr * (1.0 - mt * mt) - ee, 1e-300)
    s = np.sqrt(s2)
    z = e / s
    return z, (Tb, vl, vr, P, Q, ee, s2, s, z)


def _state_jacobian(state):
    """The Jacobian (m, 5) of :func:`_sampson_jacobian` from a :func:`_sampson_state`.

    With ``dz = de / s - e ds / s^2`` and ``2 s ds = -2 (v_l + v_r) e de - 2
    v_l (r . t) d(r . t) - 2 v_r (m . t) d(m . t)``: ``dz = a de + (z / s^2)
    (v_l (r . t) d(r . t) + v_r (m . t) d(m . t))``, ``a = (s^2 + (v_l + v_r)
    e^2) / s^3``.  The rotation part in the frame ``Tb`` (``t x B_0 = B_1``,
    ``t x B_1 = -B_0``), turned back by ``Tb^T``.  (K, m, 5) for a broadcast
    state.
    """
    Tb, vl, vr, P, Q, ee, s2, s, z = state
    rt, mt = P[..., 0], Q[..., 0]
    a = (s2 + ee) / (s2 * s)
    c = z / s2
    cl, cr = c * vl * rt, c * vr * mt
    amt = a * mt
    J = np.empty(P.shape[:-1] + (5,))
    J[..., 0] = amt * rt - a * np.einsum("...ij,...ij->...i", Q, P)  # (m . t) r - (m . r) t, - cr (t x m)
    J[..., 1] = amt * P[..., 1] + cr * Q[..., 2]
    J[..., 2] = amt * P[..., 2] - cr * Q[..., 1]
    J[..., :3] = J[..., :3] @ np.swapaxes(Tb, -1, -2)
    J[..., 3] = a * (Q[..., 2] * rt - mt * P[..., 2]) + cl * P[..., 1] + cr * Q[..., 1]     # (m x r) . B_0
    J[..., 4] = a * (mt * P[..., 1] - Q[..., 1] * rt) + cl * P[..., 2] + cr * Q[..., 2]
    return J


def _sampson_jacobian(R, t, B, L, Rr, vl, vr):
    """``z`` and its exact Jacobian (m, 5) in ``(omega, tau)`` for ``E = [t]_x R``, unit rays.

    In the right frame, with ``m = R l`` and ``w = t x m = E l``: ``e = r^T E l
    = r . w``, ``g_l = |E^T r|^2 - e^2 = 1 - (r . t)^2 - e^2``, ``g_r = |w|^2 -
    e^2 = 1 - (m . t)^2 - e^2`` and ``s^2 = v_l g_l + v_r g_r``.  The
    perturbation ``m <- m + omega x m``, ``t <- t + B tau`` (``B^T t = 0``)
    gives ``de = omega . ((m . t) r - (m . r) t) + tau . B^T (m x r)``,
    ``d(r . t)^2 = 2 (r . t) tau . B^T r``, ``d(m . t)^2 = -2 (m . t) omega
    . w + 2 (m . t) tau . B^T m``, and ``dz = de / s - e ds / s^2``.
    (:func:`_sampson_state`, then :func:`_state_jacobian`.)
    """
    z, state = _sampson_state(R, t, B, L, Rr, vl, vr)
    return z, _state_jacobian(state)


def _perturb(R, t, B, step):
    t1 = t + B @ step[3:]
    return _rodrigues(step[:3]) @ R, t1 / math.sqrt(float(t1 @ t1))     # np.linalg.norm's value


def _gauss_newton(R, t, L, Rr, vl, vr, weight_fn, iterations):
    """IRLS Levenberg-Marquardt on ``SO(3) x S^2`` for the weighted Sampson cost.

    Parameters ``(omega, tau)``: ``R <- exp([omega]_x) R``, ``t <- (t + B tau)
    / |..|`` with ``B`` an orthonormal basis of the tangent plane at ``t``;
    the exact Jacobian of ``z`` (:func:`_sampson_jacobian`).  Weights
    ``weight_fn(z)`` are held fixed within a step.  A trial step costs only
    the errors ``z`` at the trial pose; the Jacobian is formed where a step
    was taken and another follows.  Returns ``R, t``, the cost ``sum w z^2``
    and the errors ``z`` there.  (The steps of :func:`_gauss_newton_steps`,
    one pose evaluated at a time.)
    """
    def evaluate(pose):
        z, state = _sampson_state(*pose, L, Rr, vl, vr)
        return z, lambda: _state_jacobian(state)

    return _lockstep([_gauss_newton_steps(R, t, weight_fn, iterations)],
                     lambda poses: [evaluate(pose) for pose in poses])[0]


def _gauss_newton_steps(R, t, weight_fn, iterations):
    """The iterations of :func:`_gauss_newton` as a generator, for :func:`_lockstep`.

    Yields a pose ``(R, t, B)`` to evaluate and receives its errors ``z``
    and a callable that forms their Jacobian (called only where a step
    starts); returns as :func:`_gauss_newton`.
    """
    B = _tangent_basis(t)
    z, jacobian = yield R, t, B
    J = jacobian()
    w = weight_fn(z)
    c0 = float(np.sum(w * z * z))
    lam = 1e-4
    Jw = (J * w[:, None]).T
    H = Jw @ J
    for k in range(iterations):
        g = Jw @ z
        D = np.diag(np.diag(H) + 1e-300)          # the damping's scale, fixed with H
        improved = False
        for _ in range(8):
            try:
                step = -np.linalg.solve(H + lam * D, g)
            except np.linalg.LinAlgError:
                break
            R1, t1 = _perturb(R, t, B, step)
            B1 = _tangent_basis(t1)
            z1, jacobian = yield R1, t1, B1
            c1 = float(np.sum(w * z1 * z1))
            if c1 <= c0:
                improved = True
                rel = (c0 - c1) / max(c0, 1e-300)
                R, t, B, z = R1, t1, B1, z1
                w = weight_fn(z)
                c0 = float(np.sum(w * z * z))
                lam = max(lam / 10, 1e-12)
                break
            lam *= 10
        if not improved or rel < _GN_REL or k == iterations - 1:
            break
        J = jacobian()
        Jw = (J * w[:, None]).T
        H = Jw @ J
    return R, t, c0, z


def _evaluate_together(poses, L, Rr, vl, vr):
    """The answers of :func:`_gauss_newton_steps`'s requests for several poses, in one batch.

    The Jacobians are formed together when the first of them is asked for
    (a batched call costs about as much as a single one on these few poses).
    """
    R = np.array([pose[0] for pose in poses])
    t = np.array([pose[1] for pose in poses])
    B = np.array([pose[2] for pose in poses])
    z, state = _sampson_state(R, t, B, L, Rr, vl, vr)
    J = []

    def jacobian(i):
        if not J:                     # the first pose that takes a step forms them all
            J.append(_state_jacobian(state))
        return J[0][i]

    return [(z[i], lambda i=i: jacobian(i)) for i in range(len(poses))]


def _weighted_linear(L, Rr, weights, vl, vr, E_ref):
    """Weighted linear (eight-point-like) estimate of E, projected to an essential matrix."""
    A = np.einsum("mi,mj->mij", Rr, L).reshape(-1, 9)
    if E_ref is not None:
        zs = _sampson(E_ref[None], L, Rr, vl, vr)[0]
        s = np.abs(A @ E_ref.ravel()) / np.maximum(np.abs(zs), 1e-300)
        s = np.where(np.abs(zs) > 1e-12, s, np.median(s[np.abs(zs) > 1e-12]) if np.any(np.abs(zs) > 1e-12) else 1.0)
        A = A / np.maximum(s, 1e-300)[:, None]
    A = A * np.sqrt(weights)[:, None]
    _, _, Vt = np.linalg.svd(A, full_matrices=False)
    E = Vt[-1].reshape(3, 3)
    U, _, Vt = np.linalg.svd(E)
    return U @ np.diag([1.0, 1.0, 0.0]) @ Vt


def _best_decomposition(E, L, Rr):
    """The ``(R, t)`` of :func:`_decompose` with the most pairs in front of both cameras.

    ``t`` and ``-t`` share a rotation and have opposite depths, so each
    rotation's depths are computed once (their signs: :func:`_depth_numerators`).
    """
    best, n_best = None, -1
    for R, t in _decompose(E)[::2]:
        a, b, _ = _depth_numerators(R, t, L, Rr)
        for sign in (1.0, -1.0):
            k = int(np.count_nonzero((sign * a > 0) & (sign * b > 0)))
            if k > n_best:
                best, n_best = (R, sign * t), k
    return best


def _local_optimization(R, t, c, L, Rr, vl, vr, prod, T):
    """LO step (Chum et al. 2003): IRLS from a hypothesis on the pairs near it.

    Up to ``_LO_PASSES`` passes of ``_LO_STEPS`` :func:`_gauss_newton` steps
    with the weights :func:`_irls_weights` on the pairs within ``2 T`` of the
    current pose (the weights vanish beyond ``T``; a step can bring those
    within ``2 T`` below it).  The first pass starts from the better of the
    hypothesis and the weighted linear estimate (:func:`_weighted_linear`).
    The marginalised MSAC cost (:func:`_rho`) is taken over all pairs; a pass
    that does not lower it, or after which the same pairs are near, ends the
    loop, so the cost never rises.  Returns ``R, t`` (with the pairs below
    ``T`` in front of the cameras, :func:`_in_front`), the cost and the errors
    ``z`` at the pose.
    """
    Rb, tb, cb = R, t, c
    z = _sampson(_essential(Rb, tb)[None], L, Rr, vl, vr, prod)[0]
    near = np.abs(z) < 2 * T
    for k in range(_LO_PASSES):
        Ln, Rn, vln, vrn = L[near], Rr[near], vl[near], vr[near]
        start = (Rb, tb)
        w = _irls_weights(z[near], T)
        if k == 0 and np.count_nonzero(w > 0) >= 8:
            El = _weighted_linear(Ln, Rn, w, vln, vrn, _essential(Rb, tb))
            Rl, tl = _best_decomposition(El, Ln[w > 0], Rn[w > 0])
            zl = _sampson(_essential(Rl, tl)[None], Ln, Rn, vln, vrn)[0]
            if np.sum(_rho(zl, T)) < np.sum(_rho(z[near], T)):
                start = (Rl, tl)
        R1, t1, _, _ = _gauss_newton(*start, Ln, Rn, vln, vrn, lambda z: _irls_weights(z, T),
                                     _LO_STEPS)
        z1 = _sampson(_essential(R1, t1)[None], L, Rr, vl, vr, prod)[0]
        c1 = float(np.sum(_rho(z1, T)))
        if not c1 < cb - 1e-12:
            break
        Rb, tb, cb, z = R1, t1, c1, z1
        near1 = np.abs(z) < 2 * T
        if np.array_equal(near1, near):
            break
        near = near1
    return (*_in_front(Rb, tb, L, Rr, np.abs(z) < T), cb, z)


def _in_front(R, t, L, Rr, mask):
    """``(R, t)`` as the decomposition of its ``E`` with the ``mask`` pairs in front of both cameras.

    The Sampson errors do not tell ``t`` from ``-t`` (nor the twisted pair): a
    long local optimisation or refinement from a far hypothesis can end at
    the right ``E`` with the pairs behind the cameras.
    """
    if np.count_nonzero(mask) < _SAMPLE:
        return R, t
    a, b, _ = _depth_numerators(R, t, L[mask], Rr[mask])
    if np.count_nonzero((a > 0) & (b > 0)) * 2 > np.count_nonzero(mask):
        return R, t
    return _best_decomposition(_essential(R, t), L[mask], Rr[mask])


def _behind(R, t, L, Rr, margin):
    """Pairs whose right ray lies outside the arc from ``R l`` to ``t`` by more than ``margin``.

    A scene point in front of both cameras has ``r ~ alpha R l + t`` with
    ``alpha, beta > 0``: ``r`` is a positive combination of ``m = R l`` and
    ``t``, so in the plane of ``m`` and ``t`` its angle from ``m`` towards
    ``t``, ``theta_r``, lies in ``(0, theta_t)``, ``theta_t`` the angle of
    ``t``.  The violation ``max(-theta_r, theta_r - theta_t)`` (radians) is
    compared with ``margin`` (per pair: the angular noise allowed), so that a
    distant point, whose ``theta_r`` is 0 up to the noise, is not called
    behind by the noise; a pair whose ``m`` is along ``t`` (at the epipole)
    is never behind.  Returns a boolean mask.
    """
    m = L @ R.T
    tm = m @ t
    e2 = t[None, :] - tm[:, None] * m
    k = np.linalg.norm(e2, axis=1)
    ok = k > 64 * np.finfo(float).eps
    e2 = e2 / np.where(ok, k, 1.0)[:, None]
    theta_t = np.arctan2(k, tm)
    theta_r = np.arctan2(np.einsum("ij,ij->i", Rr, e2), np.einsum("ij,ij->i", Rr, m))
    return ok & (np.maximum(-theta_r, theta_r - theta_t) > margin)


def _inliers(R, t, L, Rr, z, bound, margin):
    """``|z| <= bound`` and not behind the cameras (:func:`_behind` with ``margin``)."""
    return (np.abs(z) <= bound) & ~_behind(R, t, L, Rr, margin)


# --------------------------------------------------------------------------- result
@dataclasses.dataclass(frozen=True, eq=False)
class RobustPoseResult:
    """Result of :func:`estimate_relative_pose` / :func:`robust_orientation`.

    Attributes
    ----------
    R : ndarray (3, 3)
        Rotation, ``x2 ~ R x1 + t`` (OpenCV); NaN when no hypothesis was found.
    t : ndarray (3,)
        Unit translation (OpenCV), ``t = -b``.
    E : ndarray (3, 3)
        ``[t]_x R``, unit Frobenius norm: ``x2^T E x1 = 0``.
    q : ndarray (4,)
        ``R`` as relori's quaternion (left into right frame, canonical sign).
    b : ndarray (3,)
        relori's unit baseline in the right frame, ``-t``.
    inliers : ndarray of bool (n,)
        Pairs with ``|z_i| <= threshold`` at the final pose that are not
        behind the cameras by more than ``threshold`` standard deviations
        (like OpenCV's mask after ``recoverPose``).
    residuals : ndarray (n,)
        Normalised Sampson errors ``z_i`` at the final pose (units of ``sigma``).
    n_inliers : int
    inlier_ratio : float
    success : bool
        ``status == 0``.
    status : int
        Key of :data:`ROBUST_STATUS`.
    message : str
    confidence : float
    confidence_reached : bool
    n_iterations : int
        Minimal subsets drawn (and solved).
    required_iterations : int
        Subsets the confidence rule asked for at the final inlier ratio.
    max_iterations : int
    n_hypotheses : int
        Real positive five-point solutions scored.
    n_rejected : int
        Hypotheses rejected early by the SPRT.
    n_rounds : int
        Calls of the five-point batch solver.
    n_local_optimizations : int
    sigma : ndarray (n,)
        Standard deviation (radians) of each left ray used (after scale
        estimation when none was given).
    sigma_right : ndarray (n,)
    scale : float
        Robust estimate ``1.4826 median |z|`` over the inliers, in units of
        the ``sigma`` given (about 1 when the noise level was right); the
        noise factor applied when ``sigma`` was not given.
    rotation_std, translation_std : float
        Standard deviations (radians) of the rotation angle and of the
        translation direction at the final pose, from the inverse of the
        Gauss-Newton normal matrix on the inliers (first order; the noise
        level ``sigma``, or the estimated one); NaN without a pose, inf when
        the matrix is singular.
    condition : float
        2-norm condition number of that normal matrix (5 x 5: rotation and
        translation direction).
    seed : object
    timings : dict
        Seconds: ``"solve"`` (five-point), ``"score"``, ``"local"``, ``"total"``.
    subsets : ndarray of int (n_iterations, 5)
        Every subset drawn, in order (indices of pairs).
    n_empty_subsets : int
        Subsets without a real positive five-point solution (degenerate ones
        not solved included).
    hypothesis_R, hypothesis_t : ndarray (3, 3), (3,)
        The five-point solution that became the best hypothesis (before the
        local optimisation and the refinement); NaN without one.
    hypothesis_subset : int
        Its subset's row in ``subsets`` (-1 without one).
    """

    R: np.ndarray
    t: np.ndarray
    E: np.ndarray
    q: np.ndarray
    b: np.ndarray
    inliers: np.ndarray
    residuals: np.ndarray
    n_inliers: int
    inlier_ratio: float
    success: bool
    status: int
    message: str
    confidence: float
    confidence_reached: bool
    n_iterations: int
    required_iterations: int
    max_iterations: int
    n_hypotheses: int
    n_rejected: int
    n_rounds: int
    n_local_optimizations: int
    sigma: np.ndarray
    sigma_right: np.ndarray
    scale: float
    rotation_std: float
    translation_std: float
    condition: float
    seed: object
    timings: dict
    subsets: np.ndarray
    n_empty_subsets: int
    hypothesis_R: np.ndarray
    hypothesis_t: np.ndarray
    hypothesis_subset: int

    def __str__(self) -> str:
        ang = float(np.degrees(quat.to_axis_angle(self.q)[1])) if np.all(np.isfinite(self.q)) else float("nan")
        return (f"RobustPoseResult: {'success' if self.success else 'FAILED'} (status {self.status}: "
                f"{self.message})\n  inliers {self.n_inliers} / {len(self.inliers)} "
                f"({100 * self.inlier_ratio:.1f} %), subsets {self.n_iterations} "
                f"(required {self.required_iterations}, cap {self.max_iterations}), "
                f"rotation {ang:.4f} deg, t {np.array2string(self.t, precision=4)}, "
                f"scale {self.scale:.3g}, condition {self.condition:.3g}")

    __repr__ = __str__

    def to_dict(self) -> dict:
        """Plain Python (JSON-ready)."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray):
                v = v.tolist()
            elif isinstance(v, (np.floating, np.integer, np.bool_)):
                v = v.item()
            out[f.name] = v
        return out


# --------------------------------------------------------------------------- validation
def _check_sigma(s, name, n):
    """Positive finite scalar or (n,) array, as an (n,) array (the rule of relori.iterative)."""
    return np.broadcast_to(_check_sigma_iterative(s, name, n), (n,)).astype(float)


def _check_unit_interval(x, name):
    if not isinstance(x, numbers.Real) or isinstance(x, bool) or not (0.0 < float(x) < 1.0):
        raise ValueError(f"{name} must be a number in (0, 1), got {x!r}")
    return float(x)


def _check_positive(x, name, integer=False):
    ok = isinstance(x, numbers.Integral) if integer else isinstance(x, numbers.Real)
    if not ok or isinstance(x, bool) or not np.isfinite(float(x)) or x <= 0:
        kind = "a positive integer" if integer else "a positive finite number"
        raise ValueError(f"{name} must be {kind}, got {x!r}")
    return int(x) if integer else float(x)


# --------------------------------------------------------------------------- sampling
def _draw_uniform(gen, n, k):
    """``k`` subsets of five distinct indices of ``range(n)`` (rows redrawn on repeats)."""
    S = gen.integers(0, n, size=(k, _SAMPLE))
    while True:
        Ss = np.sort(S, axis=1)
        bad = np.any(Ss[:, 1:] == Ss[:, :-1], axis=1)
        if not bad.any():
            return S
        S[bad] = gen.integers(0, n, size=(int(bad.sum()), _SAMPLE))


class _Prosac:
    """PROSAC's growth schedule (Chum & Matas 2005, section 2.2) over points sorted by quality."""

    def __init__(self, order, T_N):
        self.order = order
        self.N = len(order)
        self.n = _SAMPLE
        self.t = 0
        self.Tn = float(T_N)
        for i in range(_SAMPLE):
            self.Tn *= (self.n - i) / (self.N - i)
        self.Tn_prime = 1

    def draw(self, gen, k):
        out = np.empty((k, _SAMPLE), dtype=int)
        for j in range(k):
            self.t += 1
            if self.t >= self.Tn_prime and self.n < self.N:
                Tn1 = self.Tn * (self.n + 1) / (self.n + 1 - _SAMPLE)
                self.Tn_prime += int(math.ceil(Tn1 - self.Tn))
                self.Tn = Tn1
                self.n += 1
            if self.Tn_prime < self.t or self.n >= self.N:
                idx = gen.choice(self.n, _SAMPLE, replace=False)
            else:
                idx = np.append(gen.choice(self.n - 1, _SAMPLE - 1, replace=False), self.n - 1)
            out[j] = self.order[idx]
        return out


_PAIRS = tuple(np.triu_indices(_SAMPLE, 1))      # the ten pairs of a subset's five rows


def _distinct_rays(L, Rr, S, cos_max=1 - 1e-15):
    """Rows of S whose five left rays and five right rays are pairwise distinct."""
    Ls, Rs = L[S], Rr[S]
    cl = np.einsum("kai,kbi->kab", Ls, Ls)[:, _PAIRS[0], _PAIRS[1]]
    cr = np.einsum("kai,kbi->kab", Rs, Rs)[:, _PAIRS[0], _PAIRS[1]]
    return (cl.max(axis=1) < cos_max) & (cr.max(axis=1) < cos_max)


def _count_distinct(L, Rr, mask, all_distinct):
    """``count_distinct_pairs(L[mask], Rr[mask])``, without the count where its answer is known.

    ``all_distinct``: every pair of ``L, Rr`` is distinct by that count.  For
    fewer than 64 pairs it clustered them and found no two cells near, so
    none are near in a subset either: its count is its size.  For 64 or more
    every pair had a cell of its own, and a subset of 64 or more is counted
    by its cells alone: its size again.  Only a subset of fewer than 64 of
    64 or more pairs is counted (its cells are clustered, and two pairs on
    either side of a cell boundary may be near).
    """
    m = int(np.count_nonzero(mask))
    if m == 0 or (all_distinct and (len(L) < 64 or m >= 64)):
        return m
    return count_distinct_pairs(L[mask], Rr[mask])


# --------------------------------------------------------------------------- SPRT
def _sprt_threshold(eps, delta, t_m=1e4, m_s=3.4):
    """Wald's decision threshold A (Chum & Matas 2008, eq. (5)), by fixed-point iteration.

    ``t_m``: time of one five-point solve in units of one Sampson error (about
    0.5 ms against 50 ns); ``m_s``: hypotheses per subset (about 3.4 measured).
    """
    if not (0 < delta < eps < 1):
        return np.inf
    C = (1 - delta) * math.log((1 - delta) / (1 - eps)) + delta * math.log(delta / eps)
    A = 1.0 + t_m * C / m_s
    for _ in range(20):
        A = t_m * C / m_s + 1 + math.log(A)
    return A


# --------------------------------------------------------------------------- core
def robust_orientation(rays_left, rays_right, *, sigma=None, sigma_right=None,
                       confidence: float = 0.9999, max_iterations: int = None, quality=None,
                       seed=None, refine: bool = True, threshold: float = 3.0,
                       max_scale: float = 1.5, batch_size: int = 256, sprt: bool = True,
                       local_optimization: bool = True, max_std: float = 0.1,
                       min_iterations: int = 0) -> RobustPoseResult:
    """Robust relative orientation of ray pairs with gross errors (MAGSAC++-style, LO, SPRT, PROSAC).

    Parameters
    ----------
    rays_left, rays_right : array_like (n, 3)
        Ray directions (any non-zero length), ``n >= 5``.
    sigma : float or array_like (n,), optional
        Standard deviation, in **radians**, of each left ray direction (the
        angular noise; about ``sigma_px / focal_px``).  Values above 0.05 are
        refused as pixel values.  When None the noise level is estimated:
        hypotheses are scored with a nominal 1e-3 rad and the final inliers
        re-classified at ``threshold`` times the robust scale of the residuals.
    sigma_right : float or array_like (n,), optional
        The same for the right rays (default ``sigma``).
    confidence : float, default 0.9999
        Stop when an all-inlier subset has been drawn with this probability.
    max_iterations : int, optional
        Cap on the subsets drawn; default :func:`default_max_iterations`
        (``confidence`` reached at 20 % inliers: 28,778 for 0.9999; the
        confidence rule stops earlier when there are more inliers).
    quality : array_like (n,), optional
        Match scores (higher is better): PROSAC sampling, best pairs first.
    seed : None, int, SeedSequence or Generator
        Source of every random choice; same seed, same result.
    refine : bool, default True
        Final Gauss-Newton refinement on all inliers (re-classified).
    threshold : float, default 3.0
        Inlier bound on ``|z_i|`` (standard deviations).
    max_scale : float, default 1.5
        Largest noise scale considered by the quality, in units of ``sigma``:
        the cut-off of the cost is ``threshold * max_scale``.
    batch_size : int, default 256
        Largest number of subsets solved per call of the five-point batch
        solver (rounds start at 8 subsets and double).
    sprt : bool, default True
        Early rejection of hypotheses by the SPRT, in blocks of points.
    local_optimization : bool, default True
        LO step on every new best hypothesis.
    max_std : float, default 0.1
        Radians: when the first-order standard deviation of the rotation
        or of the translation direction (per tangent component) exceeds this,
        the inliers do not determine the pose (status 4; about 5.7 degrees).
    min_iterations : int, default 0
        Draw at least this many subsets (at most ``max_iterations``), even
        when the confidence rule asks for fewer.

    Returns
    -------
    RobustPoseResult
        ``success`` only when the confidence was reached and the inliers
        determine the pose; otherwise the status says why (the best pose is
        still returned).

    Raises
    ------
    ValueError
        Naming the argument: rays not (n, 3) finite non-zero, n < 5, ``sigma``
        not positive or > 0.05 (units), confidence outside (0, 1), etc.

    Notes
    -----
    Conventions: OpenCV's (module docstring); ``q, b`` in relori's.

    References
    ----------
    See the module docstring: Chum et al. 2003 (LO), Chum & Matas 2005
    (PROSAC) and 2008 (SPRT, eqs. (2), (5)), Barath et al. 2020 (MAGSAC++).

    Examples
    --------
    >>> from relori.rays import synthetic_scene
    >>> s = synthetic_scene(60, rng=3, noise_px=0.5)
    >>> res = robust_orientation(s.rays.left, s.rays.right, sigma=0.5 / 800, seed=0)
    >>> res.success, res.n_inliers > 55
    (True, True)
    >>> bool(np.degrees(quat.angle_between(res.q, s.q)) < 1.0)
    True
    """
    t_start = time.perf_counter()
    quat.check_seed(seed, "seed")
    L = _validate_rays(rays_left, "rays_left")
    Rr = _validate_rays(rays_right, "rays_right")
    if L.shape[0] != Rr.shape[0]:
        raise ValueError(f"rays_left and rays_right must have the same number of rays, got "
                         f"{L.shape[0]} and {Rr.shape[0]}")
    n = L.shape[0]
    if n < _SAMPLE:
        raise ValueError(f"at least 5 ray pairs are needed, got {n}")
    given = sigma is not None
    if given:
        sl = _check_sigma(sigma, "sigma", n)
        _check_radians(sl, "sigma")
    else:
        if sigma_right is not None:
            raise ValueError("sigma_right needs sigma")
        sl = np.full(n, 1e-3)
    sr = sl.copy() if sigma_right is None else _check_sigma(sigma_right, "sigma_right", n)
    _check_radians(sr, "sigma_right")
    confidence = _check_unit_interval(confidence, "confidence")
    cap = default_max_iterations(confidence) if max_iterations is None else \
        _check_positive(max_iterations, "max_iterations", integer=True)
    threshold = _check_positive(threshold, "threshold")
    max_scale = _check_positive(max_scale, "max_scale")
    max_std = _check_positive(max_std, "max_std")
    batch_size = _check_positive(batch_size, "batch_size", integer=True)
    if not isinstance(min_iterations, numbers.Integral) or isinstance(min_iterations, bool) \
            or min_iterations < 0:
        raise ValueError(f"min_iterations must be a non-negative integer, got {min_iterations!r}")
    min_iterations = min(int(min_iterations), cap)
    order = None
    if quality is not None:
        qa = np.asarray(quality)
        if qa.dtype == object or not np.issubdtype(qa.dtype, np.number) or np.iscomplexobj(qa) \
                or qa.shape != (n,) or not np.all(np.isfinite(qa)):
            raise ValueError(f"quality must be a finite real array of shape ({n},)")
        order = np.argsort(-qa.astype(float), kind="stable")
    seed_rec = seed if isinstance(seed, (numbers.Integral, type(None))) else None
    gen = quat.as_generator(seed, "seed")

    vl, vr = sl ** 2, sr ** 2
    T = threshold * max_scale
    n_distinct = count_distinct_pairs(L, Rr)
    if n_distinct < _SAMPLE + 1:
        return _failure(3, f": {n_distinct} distinct pairs in {n} rows (at least 6 needed)", n,
                        confidence, cap, sl, sr, seed_rec, t_start)
    perm = gen.permutation(n)                     # SPRT evaluation order
    block = 64 if n > 128 else n
    prod = _products(L, Rr)
    blocks = [(_products(L[i], Rr[i]), vl[i], vr[i], len(i))
              for i in (perm[a:a + block] for a in range(0, n, block))]
    prosac = _Prosac(order, cap) if order is not None else None
    t_solve = t_score = t_lo = 0.0
    drawn = 0
    n_hyp = n_rej = n_rounds = n_lo = 0
    best = None                                   # (cost, R, t, n_inliers, inlier mask)
    pool = []                                     # the _POOL hypotheses of least cost
    drawn_subsets = []                            # every subset drawn, in order
    n_empty = 0                                   # ... without a real positive solution
    hypothesis = None                             # the best's five-point solution, its subset
    required = 2**62
    delta = 0.05                                  # P(outlier consistent with a bad model)
    reached = False


    # pairs explained by the best rotation-only model: subsets made only of them are
    # degenerate for the essential matrix (any baseline fits) and are not solved
    rot = _rotation_ransac(L, Rr, sl, sr, threshold, gen, k=64, A=prod[0],
                           all_distinct=n_distinct == n)
    rot_consistent = None if rot is None else rot[1]
    given_scale = given              # after an estimate of the noise level: as if given
    fac_total = 1.0                  # the estimated noise level in units of the nominal one
    while True:
        while drawn < cap:
            # rounds double from _MIN_ROUND up to batch_size (a hypothesis found early, with its
            # lower requirement, is not followed by a full round drawn for a poorer one), and
            # stop at the requirement of the best so far
            k = min(batch_size, cap - drawn, max(_MIN_ROUND, drawn),
                    max(_MIN_ROUND, max(required, min_iterations) - drawn))
            S = prosac.draw(gen, k) if prosac is not None else _draw_uniform(gen, n, k)
            drawn_subsets.append(S)
            ok = _distinct_rays(L, Rr, S)
            if rot_consistent is not None:          # all five explained by one rotation: no E
                ok &= ~np.all(rot_consistent[S], axis=1)
            rows = drawn + np.nonzero(ok)[0]        # their indices among all subsets drawn
            S = S[ok]
            n_empty += k - len(S)
            drawn += k
            n_rounds += 1
            if not len(S):
                continue
            ts = time.perf_counter()
            Rh, th, owner = _hypotheses(L[S], Rr[S], int(gen.integers(2**31)))
            t_solve += time.perf_counter() - ts
            ts = time.perf_counter()
            n_empty += len(S) - len(np.unique(owner))
            if len(Rh):
                th /= np.linalg.norm(th, axis=1, keepdims=True)
                good = np.all(np.isfinite(Rh), axis=(1, 2)) & np.all(np.isfinite(th), axis=1)
                Rh, th, of = Rh[good], th[good], rows[owner[good]]
                Eh = _essential(Rh, th)
                H = len(Eh)
                n_hyp += H
                cost = np.zeros(H)
                ninl = np.zeros(H, dtype=int)
                nscored = np.zeros(H, dtype=int)
                alive = np.ones(H, dtype=bool)
                loglam = np.zeros(H)
                eps_b = best[3] / n if best is not None else 0.0
                A = _sprt_threshold(eps_b, delta) if (sprt and best is not None) else np.inf
                la, lr = (math.log(delta / eps_b), math.log((1 - delta) / (1 - eps_b))) \
                    if np.isfinite(A) else (0.0, 0.0)
                forms = _quadratic_forms(Eh)
                for pb, vlb, vrb, nb in blocks:
                    ia = np.nonzero(alive)[0]
                    if not len(ia):
                        break
                    z = _sampson(None, None, None, vlb, vrb, pb, tuple(f[ia] for f in forms))
                    cost[ia] += _rho(z, T).sum(axis=1)
                    ni = np.count_nonzero(np.abs(z) <= threshold, axis=1)
                    ninl[ia] += ni
                    nscored[ia] += nb
                    if np.isfinite(A):
                        loglam[ia] += ni * la + (nb - ni) * lr
                        dead = loglam[ia] > math.log(A)
                        alive[ia[dead]] = False
                n_rej += int((~alive).sum())
                if alive.any():
                    cand = np.nonzero(alive)[0]
                    i = int(cand[np.argmin(cost[cand])])
                    # the runners-up, for a second basin near a critical configuration
                    top = cand[np.argsort(cost[cand], kind="stable")[:_POOL]]
                    pool = sorted(pool + [(float(cost[j]), Rh[j], th[j]) for j in top],
                                  key=lambda h: h[0])[:_POOL]
                    # delta: the fraction of pairs consistent with a model, over the models of
                    # the round other than its best (almost all of them wrong)
                    if H > 1:
                        others = np.arange(H) != i
                        delta = float(np.clip(np.median(ninl[others] / nscored[others]), 1e-3, 0.5))
                    t_score += time.perf_counter() - ts
                    if best is None or cost[i] < best[0]:
                        R1, t1, c1 = Rh[i], th[i], float(cost[i])
                        hypothesis = (R1, t1, int(of[i]))
                        if local_optimization:
                            tl = time.perf_counter()
                            R1, t1, c1, z = _local_optimization(R1, t1, c1, L, Rr, vl, vr, prod, T)
                            n_lo += 1
                            t_lo += time.perf_counter() - tl
                        else:
                            z = _sampson(_essential(R1, t1)[None], L, Rr, vl, vr, prod)[0]
                        m1 = int(np.count_nonzero(np.abs(z) <= threshold))
                        best = (c1, R1, t1, m1, np.abs(z) <= threshold)   # lo never raises c1
                        required = required_iterations(m1 / n, confidence)
                else:
                    t_score += time.perf_counter() - ts
            else:
                t_score += time.perf_counter() - ts
            if best is not None and prosac is not None:
                # PROSAC's maximality rule (Chum & Matas 2005, section 2.3): the samples came
                # from the top-ranked prefix, so its inlier ratio sets the subsets needed
                top = prosac.order[:prosac.n]
                required = min(required, required_iterations(
                    np.count_nonzero(best[4][top]) / prosac.n, confidence))
            if best is not None and drawn >= max(required, min_iterations):
                reached = True
                break

        if best is None:
            timings = {"solve": t_solve, "score": t_score, "local": t_lo}
            rot = _rotation_ransac(L, Rr, sl, sr, threshold, gen, A=prod[0],
                                   all_distinct=n_distinct == n)
            if rot is None:
                return _failure(-1, "", n, confidence, cap, sl, sr, seed_rec, t_start,
                                n_iterations=drawn, n_hypotheses=n_hyp, n_rounds=n_rounds,
                                timings=timings, subsets=_stack_subsets(drawn_subsets),
                                n_empty_subsets=n_empty)
            best_rot, inl = rot
            return _result(best_rot, None, inl, np.full(n, np.nan), 2,
                           " (no five-point solution; a rotation fits the inliers)", locals(),
                           t_start, timings)

        # ------------------------------------------------------------ final refinement and checks
        tl = time.perf_counter()
        R, t, z, fac = _final_refinement(best[1], best[2], L, Rr, vl, vr, prod, threshold,
                                         given_scale, refine)
        if not given_scale:
            sl, sr, vl, vr = sl * fac, sr * fac, vl * fac ** 2, vr * fac ** 2
            fac_total *= fac
        zf = z / fac
        inl = _inliers(R, t, L, Rr, zf, threshold, threshold * np.sqrt(vl + vr))
        m = int(inl.sum())
        t_lo += time.perf_counter() - tl
        if given_scale or prosac is not None or drawn >= cap or \
                required_iterations(m / n, confidence) <= drawn:
            break
        # the estimated noise level is below the nominal one, so fewer pairs are inliers than
        # the search assumed when it stopped: go on sampling at the estimated level (now as if
        # given), with the refined pose as the best so far, until its own confidence is reached
        given_scale = True
        best = (float(np.sum(_rho(zf, T))), R, t, m, inl)      # zf: z at the estimated level
        required = required_iterations(m / n, confidence)
        reached = False
    tl = time.perf_counter()
    std, cond = _precision(R, t, L[inl], Rr[inl], vl[inl], vr[inl])
    t_lo += time.perf_counter() - tl
    if prosac is None:
        required = required_iterations(m / n, confidence)
        reached = reached or drawn >= required
    timings = {"solve": t_solve, "score": t_score, "local": t_lo}

    # status: the confidence, then what the inliers can determine
    distinct = _count_distinct(L, Rr, inl, n_distinct == n)
    status, extra = 0, ""
    if not reached:
        status = 1
        extra = (f": {drawn} subsets drawn, {required} needed at the inlier ratio "
                 f"{m / n:.3f} for confidence {confidence}")
    if distinct < _SAMPLE + 1:
        status, extra = 3, f": {distinct} distinct inlier pairs (at least 6 needed)"
    else:
        Rrot = _pure_rotation(L[inl], Rr[inl], sl[inl], sr[inl], zf[inl])
        if Rrot is not None:
            return _result(Rrot, None, inl, zf, 2, extra, locals(), t_start, timings)
        nfa, delta_c = _false_alarms(R, t, L, Rr, vl, vr, zf[inl], gen)
        if nfa >= 1.0:
            why = (f"{m} inliers of {n}, number of false alarms {nfa:.2g} (chance "
                   f"consistency of an unrelated pair {delta_c:.3f})")
            if status == 1:                      # both: the search was short, and it shows
                extra += f"; and {ROBUST_STATUS[5]}: {why}"
            else:
                status, extra = 5, ": " + why
        elif status == 0 and (not np.all(np.isfinite(std)) or np.max(std) > max_std):
            status = 4
            extra = (f": standard deviations (rad) of the rotation "
                     f"{np.array2string(std[:3], precision=2)} and of the translation direction "
                     f"{np.array2string(std[3:], precision=2)}, max_std {max_std}; condition {cond:.2e}")
        elif status == 0:
            status, extra, R, t, zf, inl, m, std, cond = _critical_checks(
                R, t, zf, inl, std, cond, pool, L, Rr, vl, vr, prod, threshold, max_std, given)
    return _result(R, t, inl, zf, status, extra, locals(), t_start, timings)


def _final_refinement(R, t, L, Rr, vl, vr, prod, threshold, given_scale, refine):
    """Gauss-Newton on the inliers of the search's pose, re-classified up to three times.

    Inliers: ``|z| <= threshold * fac`` and not behind the cameras by more
    than ``threshold * fac`` standard deviations of the angle between the
    two rays (:func:`_inliers`): a wrong match that happens to lie near its
    epipolar line is consistent with the constraint, but half of such lie on
    the part of the line no point in front of both cameras can reach.
    With the noise level given, then :func:`_mixture_refinement`, which
    weighs down the wrong matches that remain near the constraint
    (``studies/robust_peers.py`` measures the errors that result).  Returns ``R,
    t``, the errors ``z`` at them (at the noise level given) and the
    estimated noise factor ``fac`` (1 when ``given_scale``).
    """
    fac = 1.0
    s_pair = np.sqrt(vl + vr)
    z = _sampson(_essential(R, t)[None], L, Rr, vl, vr, prod)[0]
    mask = _inliers(R, t, L, Rr, z, threshold, threshold * s_pair)
    for _ in range(3 if refine else 0):
        if mask.sum() < _SAMPLE + 1:
            break
        R, t, _, _ = _gauss_newton(R, t, L[mask], Rr[mask], vl[mask] * fac ** 2,
                                   vr[mask] * fac ** 2, lambda z: np.ones_like(z), 20)
        R, t = _in_front(R, t, L, Rr, mask)
        z = _sampson(_essential(R, t)[None], L, Rr, vl, vr, prod)[0]
        if not given_scale:                           # estimated noise level
            fac = max(1.4826 * float(np.median(np.abs(z[mask]))), 1e-6)
        new = _inliers(R, t, L, Rr, z, threshold * fac, threshold * fac * s_pair)
        if np.array_equal(new, mask):
            break
        mask = new
    if refine and given_scale:
        R, t, z = _mixture_refinement(R, t, z, L, Rr, vl, vr, prod, threshold, s_pair)
    return R, t, z, fac


def _mixture_weights(z, m_in, s, lam):
    """Posterior inlier probabilities under ``m_in N(0, s^2) + lam`` (pairs per unit of ``z``)."""
    g = m_in * np.exp(-0.5 * (z / s) ** 2) / (s * math.sqrt(2 * math.pi))
    return g / (g + lam)


def _mixture_refinement(R, t, z, L, Rr, vl, vr, prod, threshold, s_pair, max_scale=1.5, passes=3):
    """Weighted least squares with the posterior inlier probabilities of a Gaussian-uniform mixture.

    MLESAC's model (Torr & Zisserman 2000, section 3): near the epipolar
    constraint the errors ``z`` are ``m_in`` inliers ``N(0, s^2)`` plus
    wrong matches of a locally uniform density ``lam`` per unit of ``z``,
    measured on the pairs in front with ``2 T < |z| < 20 T`` (``T =
    threshold``).  ``m_in`` and ``s`` (at most ``max_scale``) by EM, then
    Gauss-Newton with the posterior weights on the pairs in front with
    ``|z| < max_scale T``; ``passes`` times.  With no pair in the band
    (no wrong matches near the constraint) nothing changes.
    """
    front = ~_behind(R, t, L, Rr, threshold * s_pair)
    for _ in range(passes):
        az = np.abs(z)
        n_band = int(np.count_nonzero(front & (az > 2 * threshold) & (az < 20 * threshold)))
        near = front & (az < max_scale * threshold)
        if n_band == 0 or np.count_nonzero(near) < _SAMPLE + 1:
            break
        lam = n_band / (36.0 * threshold)
        zn = z[near]
        inl = np.abs(zn) <= threshold
        m_in = float(np.count_nonzero(inl))
        s = min(max(math.sqrt(float(np.mean(zn[inl] ** 2))), 1e-6), max_scale)
        for _ in range(50):
            w = _mixture_weights(zn, m_in, s, lam)
            m1 = float(np.sum(w))
            s1 = min(max(math.sqrt(float(np.sum(w * zn * zn)) / max(m1, 1e-300)), 1e-6), max_scale)
            done = abs(s1 - s) <= 1e-9 * s and abs(m1 - m_in) <= 1e-9 * m_in
            m_in, s = m1, s1
            if done:
                break
        R, t, _, _ = _gauss_newton(R, t, L[near], Rr[near], vl[near], vr[near],
                                   lambda zz: _mixture_weights(zz, m_in, s, lam), 10)
        z = _sampson(_essential(R, t)[None], L, Rr, vl, vr, prod)[0]
        front = ~_behind(R, t, L, Rr, threshold * s_pair)
        if np.array_equal(front & (np.abs(z) < max_scale * threshold), near):
            break
    return R, t, z


def _critical_checks(R, t, z, inl, std, cond, pool, L, Rr, vl, vr, prod, threshold, max_std, known_scale=False):
    """Near a critical surface: a second interpretation, or an error flatter than its linear model.

    1. The best other pose of the search (:func:`_second_interpretation`)
       is a second interpretation when its squared errors on the inliers,
       ``S'``, lie within the ``95 %`` likelihood confidence region of the
       pose, ``S' <= S (1 + 5 / (m - 5) F(5, m - 5; 0.95))`` (Bates & Watts
       1988, section 2.3 / Draper & Smith), or, with the noise level given
       (``known_scale``: ``z`` in its units), ``S' - S <= chi2(5; 0.95)`` when
       that is larger (noise-free pairs of a plane: both of its two
       interpretations fit exactly, ``S`` and ``S'`` at rounding level): the
       inliers do not tell the two apart.  When ``S' < S`` the search picked the worse interpretation:
       ``S'``'s pose replaces it and the checks are made again from there.
    2. Otherwise, when the relative curvature along the flattest direction
       fails the test ``kappa sqrt(F(5, m - 5; 0.95)) > 1/2``
       (:func:`_relative_curvature`), the extent of that region along the
       flattest direction (:func:`_flat_extent`, a second valley included),
       divided by ``sqrt(S 5 F / (m - 5))`` (what a quadratic error gives per
       standard deviation), replaces the linear standard deviations in the
       ``max_std`` test.
    3. Otherwise the profile of the error along the two weakest directions
       out to and beyond the region's edge (:func:`_profile_check`): flat to
       fourth order there (the critical intersecting planes, where the
       relative curvature of step 2 stays small) or bent out of the
       covariance's ellipsoid (a hyperboloid), the region reaches far beyond
       what the standard deviations say.

    Each gives status 4.  Returns ``(status, extra, R, t, z, inl, m, std, cond)``.
    """
    starts = [(R1, t1) for _, R1, t1 in pool]
    note = ""
    for attempt in range(2):
        m = int(inl.sum())
        S = float(np.sum(z[inl] ** 2))
        rise = _likelihood_rise(S, m)
        if known_scale:               # z in units of the sigma given: the region is chi2's at least
            rise = max(rise, _quantile("chi2", 0.95, _SAMPLE))
        region = S + rise
        alt = _second_interpretation(R, t, inl, starts, L, Rr, vl, vr, max_std)
        kappa = direction = ext = None
        if alt is None or alt[2] > region:
            kappa, direction = _relative_curvature(R, t, L[inl], Rr[inl], vl[inl], vr[inl])
            if _curvature_fails(kappa, m):     # the linear approximation fails in the region
                ext, valleys = _flat_extent(R, t, L[inl], Rr[inl], vl[inl], vr[inl], direction,
                                            region - S)
                ext = np.array(ext) / math.sqrt(region - S)   # per standard deviation
                alt2 = _second_interpretation(R, t, inl, valleys, L, Rr, vl, vr, max_std,
                                              n_alt=len(valleys))
                if alt2 is not None and (alt is None or alt2[2] < alt[2]):
                    alt = alt2
        if alt is not None and alt[2] < S and attempt == 0:
            # another basin fits better: the search's choice was the wrong interpretation;
            # the checks are made again from the better one (with the old one as a start)
            starts = [(R, t)] + starts
            R, t = alt[0], alt[1]
            z = _sampson(_essential(R, t)[None], L, Rr, vl, vr, prod)[0]
            inl = _inliers(R, t, L, Rr, z, threshold, threshold * np.sqrt(vl + vr))
            std, cond = _precision(R, t, L[inl], Rr[inl], vl[inl], vr[inl])
            note = (f" (another minimum, of squared errors {alt[2]:.4g} against {S:.4g}, "
                    "replaced the search's choice)")
            continue
        break
    if alt is not None and alt[2] <= region:
        R1, t1, S1 = alt
        dr = np.degrees(np.arccos(np.clip((np.trace(R1.T @ R) - 1) / 2, -1.0, 1.0)))
        dt = np.degrees(np.arccos(np.clip(t1 @ t, -1.0, 1.0)))
        extra = (f": two interpretations {dr:.3g} deg (rotation) and {dt:.3g} deg (translation "
                 f"direction) apart fit the {m} inliers alike (squared errors {S:.4g} and {S1:.4g}, "
                 f"95 % region up to {region:.4g}): near a critical surface" + note)
        return 4, extra, R, t, z, inl, m, std, cond
    if ext is not None and np.max(ext) > max_std:
        from relori.critical import fit_critical_surface  # noqa: PLC0415
        from relori.rays import RayPairs  # noqa: PLC0415
        num, den = _sampson_parts(_essential(R, t)[None], L[inl], Rr[inl], vl[inl], vr[inl])
        fit = fit_critical_surface(RayPairs(L[inl], Rr[inl]), quat.from_matrix(R), -t,
                                   weights=np.where(den[0] > 0, 1.0 / np.maximum(den[0], 1e-300), 0.0))
        extra = (f": near a critical {fit.surface.form.replace('_', ' ')} at the noise level "
                 f"(relative curvature {kappa:.3g} along the flattest direction): there the "
                 f"95 % confidence region reaches as far as standard deviations of "
                 f"{np.degrees(ext[0]):.3g} deg (rotation) / {np.degrees(ext[1]):.3g} deg "
                 f"(baseline) would, where the linear ones say "
                 f"{np.degrees(np.sqrt(np.sum(std[:3] ** 2))):.3g} / "
                 f"{np.degrees(np.sqrt(np.sum(std[3:] ** 2))):.3g} deg; max_std {max_std}" + note)
        return 4, extra, R, t, z, inl, m, std, cond
    return _profile_check(R, t, z, inl, std, cond, L, Rr, vl, vr, prod, threshold, known_scale, note)


def _profile_check(R, t, z, inl, std, cond, L, Rr, vl, vr, prod, threshold, known_scale, note):
    """Step 3 of :func:`_critical_checks`: the likelihood region's reach along the weakest directions.

    :func:`_profile_reach` at the ``95 %`` region of :func:`_critical_checks`
    (``rise`` as there).  A profile point below the pose by more than half a
    unit of squared error is a lower minimum the search missed: refined
    there (Gauss-Newton on the inliers), it replaces the pose and the
    profile is taken again from it (once).  A reach of ``_REACH`` or more
    -- poses ``_REACH`` times farther by the covariance's measure than the
    region's edge fit as well -- gives status 4, and the standard deviations
    are scaled up by the reach (at least), the rotation's and the
    translation's to the region's extent in each.  ``_REACH = 2.5``: on
    scenes of every kind tried (generic, two random planes, critical planes
    and hyperboloids; 50 and 200 pairs, 0.5 and 1 px) the truth lay outside
    the covariance's 95 % ellipsoid in about 10 % of those below it and in
    77 % or more of those above; ``studies/near_critical.py`` measures what
    it flags (generic scenes: 0 of 120, and 3 of the 400 of
    ``studies/robust_peers.py``, at 50 % outliers).  Returns as
    :func:`_critical_checks`.
    """
    for attempt in range(2):
        m = int(inl.sum())
        S = float(np.sum(z[inl] ** 2))
        rise = _likelihood_rise(S, m)
        if known_scale:
            rise = max(rise, _quantile("chi2", 0.95, _SAMPLE))
        reach, ext, (r_low, R1, t1) = _profile_reach(R, t, L[inl], Rr[inl], vl[inl], vr[inl], rise)
        if r_low < -0.5 and attempt == 0:
            R1, t1, S1, _ = _gauss_newton(R1, t1, L[inl], Rr[inl], vl[inl], vr[inl],
                                          lambda zz: np.ones_like(zz), 10)
            if S1 < S:
                R, t = R1, t1
                z = _sampson(_essential(R, t)[None], L, Rr, vl, vr, prod)[0]
                inl = _inliers(R, t, L, Rr, z, threshold, threshold * np.sqrt(vl + vr))
                std, cond = _precision(R, t, L[inl], Rr[inl], vl[inl], vr[inl])
                note += (f" (a lower minimum along the weakest directions, of squared errors {S1:.4g} "
                         f"against {S:.4g}, replaced the search's choice)")
                continue
        break
    m = int(inl.sum())
    if not reach >= _REACH:
        return 0, note, R, t, z, inl, m, std, cond
    lin = np.array([np.linalg.norm(std[:3]), np.linalg.norm(std[3:])])
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.maximum(reach, np.nan_to_num(np.array(ext) / (math.sqrt(rise) * lin)))
    wide = np.concatenate([std[:3] * scale[0], std[3:] * scale[1]])
    extra = (f": near a critical configuration: along the weakest directions the 95 % likelihood "
             f"region of the {m} inliers reaches {reach:.3g} times as far as the covariance says "
             f"(poses {reach:.3g} times its radius away fit as well), so its standard deviations "
             f"{np.degrees(lin[0]):.3g} deg (rotation) / {np.degrees(lin[1]):.3g} deg (translation "
             f"direction) understate the uncertainty; scaled to the region: "
             f"{np.degrees(lin[0] * scale[0]):.3g} / {np.degrees(lin[1] * scale[1]):.3g} deg" + note)
    return 4, extra, R, t, z, inl, m, wide, cond


def _result(R, t, inl, z, status, extra, v, t_start, timings):
    """The result from the rotation, the translation (None: undetermined) and the run's variables."""
    timings = dict(timings)
    timings["total"] = time.perf_counter() - t_start
    n = len(inl)
    m = int(inl.sum())
    if t is None:
        t = np.full(3, np.nan)
        E = np.full((3, 3), np.nan)
    else:
        E = _essential(R, t)
    std = v.get("std", np.full(5, np.nan))
    hyp = v["hypothesis"] or (np.full((3, 3), np.nan), np.full(3, np.nan), -1)
    return RobustPoseResult(
        R=R, t=t, E=E, q=quat.canonical(quat.from_matrix(R)), b=-t, inliers=inl, residuals=z,
        n_inliers=m, inlier_ratio=m / n, success=status == 0, status=status,
        message=ROBUST_STATUS[status] + extra, confidence=v["confidence"],
        confidence_reached=bool(v["reached"]), n_iterations=v["drawn"],
        required_iterations=int(v["required"]),
        max_iterations=v["cap"], n_hypotheses=v["n_hyp"], n_rejected=v["n_rej"],
        n_rounds=v["n_rounds"], n_local_optimizations=v["n_lo"], sigma=v["sl"],
        sigma_right=v["sr"], scale=float(v.get("fac_total", 1.0)) if not v["given"] else
        (1.4826 * float(np.median(np.abs(z[inl]))) if m else float("nan")),
        rotation_std=float(np.sqrt(np.sum(std[:3] ** 2))),
        translation_std=float(np.sqrt(np.sum(std[3:] ** 2))),
        condition=float(v.get("cond", np.inf)), seed=v["seed_rec"], timings=timings,
        subsets=_stack_subsets(v["drawn_subsets"]), n_empty_subsets=v["n_empty"],
        hypothesis_R=hyp[0], hypothesis_t=hyp[1], hypothesis_subset=hyp[2])


def _false_alarms(R, t, L, Rr, vl, vr, z_inl, gen, n_perm=8, n_out=10):
    """ORSA's number of false alarms of the inlier set (Moisan & Stival 2004, section 3).

    The chance ``delta(e)`` that an unrelated pair has ``|z| <= e`` under the
    model is measured on the data themselves: left rays paired with the right
    rays of random permutations.  With the inliers' ``|z|`` sorted, ``e_k``
    the ``k``-th, ``NFA = min_k n_out (n - 5) C(n, k) C(k, 5) delta(e_k)^(k - 5)``,
    ``n_out = 10`` real essential matrices per sample at most; the inliers
    are meaningful when ``NFA < 1`` (every subset counted, not just those drawn:
    conservative, and it also covers the local optimisation).  Returns
    ``(NFA, delta(e_m))``.
    """
    from scipy.special import gammaln  # noqa: PLC0415

    n = len(L)
    m = len(z_inl)
    if m <= _SAMPLE:
        return float("inf"), float("nan")
    idx = np.concatenate([gen.permutation(n) for _ in range(n_perm)])
    left = np.tile(np.arange(n), n_perm)
    keep = idx != left
    zs = np.sort(np.abs(_sampson(_essential(R, t)[None], L[left[keep]], Rr[idx[keep]],
                                 vl[left[keep]], vr[idx[keep]])[0]))
    e = np.sort(np.abs(z_inl))
    k = np.arange(1, m + 1)
    delta = (np.searchsorted(zs, e, side="right") + 1) / (len(zs) + 2)
    lc = lambda a, b: gammaln(a + 1) - gammaln(b + 1) - gammaln(a - b + 1)  # noqa: E731
    log_nfa = (np.log(n_out * (n - _SAMPLE)) + lc(n, k) + lc(k, _SAMPLE)
               + (k - _SAMPLE) * np.log(delta))[_SAMPLE:]
    return float(np.exp(min(np.min(log_nfa), 700.0))), float(delta[-1])


def _precision(R, t, L, Rr, vl, vr):
    """Standard deviations (rad) of ``(omega, tau)`` from the inverse normal matrix, its condition."""
    if len(L) < _SAMPLE:
        return np.full(5, np.inf), float("inf")
    _, J = _sampson_jacobian(R, t, _tangent_basis(t), L, Rr, vl, vr)
    H = J.T @ J
    with np.errstate(all="ignore"):
        cond = float(np.linalg.cond(H))
        if not np.isfinite(cond) or cond > 1.0 / np.finfo(float).eps:
            return np.full(5, np.inf), cond
        return np.sqrt(np.clip(np.diag(np.linalg.inv(H)), 0.0, None)), cond


def _relative_curvature(R, t, L, Rr, vl, vr, h=1e-3):
    """Bates & Watts relative curvature of the whitened errors along the flattest direction.

    The flattest direction is the right singular vector of the smallest
    singular value of the Jacobian of the Sampson errors in ``(omega, tau)``
    (:func:`_sampson_jacobian`; the direction of
    :func:`relori.critical.fit_critical_surface` with the weights ``1 /
    s_i^2`` of IJCV (11)), as the unit ``(delta b, delta omega)`` of
    :func:`relori.critical.perturb` (``b = -t``).  Along it, ``e_i(u) =
    r_i^T E(u) l_i / s_i`` (``s_i`` held at the pose) and ``kappa = s
    |e''(0)| / |e'(0)|^2`` by central differences of step ``h``, ``s^2 =
    |e(0)|^2 / (m - 5)`` the variance factor.  ``kappa sqrt(F(5, m - 5;
    0.95)) > 1/2`` means the linear approximation behind the standard
    deviations fails within the confidence region (Bates & Watts 1980,
    section 2.5): near a critical surface at the noise level.  Returns
    ``(kappa, direction)``.
    """
    from relori.critical import perturb  # noqa: PLC0415

    m = len(L)
    B = _tangent_basis(t)
    J = _sampson_jacobian(R, t, B, L, Rr, vl, vr)[1]
    v = np.linalg.svd(J, full_matrices=False)[2][-1]
    direction = np.concatenate([-B @ v[3:], v[:3]])
    direction /= np.linalg.norm(direction)
    prod = _products(L, Rr)                   # the pairs' products, for both evaluations
    num, den = _sampson_parts(_essential(R, t)[None], L, Rr, vl, vr, prod)
    with np.errstate(divide="ignore"):
        sw = np.where(den[0] > 0, 1.0 / np.sqrt(den[0]), 0.0)
    # R is the estimator's own rotation (orthonormal by construction): no check of it
    qs, bs = perturb(quat.from_matrix(R, atol=np.inf), -t, direction[:3], direction[3:],
                     [-h, 0.0, h])
    e = _sampson_parts(_essential(quat.to_matrix(qs), -bs), L, Rr, vl, vr, prod)[0] * sw
    s2 = float(np.sum(e[1] ** 2)) / max(m - _SAMPLE, 1)
    d1 = np.linalg.norm(e[2] - e[0]) / (2 * h)
    d2 = np.linalg.norm(e[2] - 2 * e[1] + e[0]) / (h * h)
    with np.errstate(all="ignore"):
        return float(np.sqrt(s2) * d2 / (d1 * d1)), direction


def _flat_extent(R, t, L, Rr, vl, vr, direction, rise, u_max=1.0):
    """How far along the flattest direction the squared errors stay within ``rise`` of the pose's.

    The squared whitened errors ``S(u) = sum_i w_i (r_i^T E(u) l_i)^2`` of
    :func:`_relative_curvature` along ``direction`` (both signs) on the
    grid ``u = 2^(k/2) / |e'(0)|`` (the linear one-standard-deviation
    distance times ``sqrt 2^k``) up to ``u_max``: the largest ``u`` with
    ``S(u) - S(0) <= rise`` (a second valley along the line counts).
    Returns it as the rotation and baseline angles ``(u |delta omega|, u
    |delta b|)`` (rad) -- for a quadratic ``S`` this is ``sqrt(rise)`` times
    the linear standard deviations along the direction -- and the poses
    ``(R, t)`` at ``u = +-0.1, 0.2, 0.4, 0.8 u_max`` (starts for a search of
    another valley: the valley bends away from the straight line).
    """
    from relori.critical import perturb  # noqa: PLC0415

    prod = _products(L, Rr)                   # the pairs' products, for every evaluation
    num, den = _sampson_parts(_essential(R, t)[None], L, Rr, vl, vr, prod)
    with np.errstate(divide="ignore"):
        sw = np.where(den[0] > 0, 1.0 / np.sqrt(den[0]), 0.0)
    q, b, v = quat.from_matrix(R, atol=np.inf), -t, direction     # R: as in _relative_curvature
    S0 = float(np.sum((num[0] * sw) ** 2))

    def errors_at(u):
        qs, bs = perturb(q, b, v[:3], v[3:], u)
        return _sampson_parts(_essential(quat.to_matrix(qs), -bs), L, Rr, vl, vr, prod)[0] * sw

    h = 1e-6
    e = errors_at(np.array([-h, h]))
    u1 = 1.0 / max(float(np.linalg.norm(e[1] - e[0])) / (2 * h), 1e-300)
    u = u1 * 2.0 ** (np.arange(0, 120) / 2)
    u = np.concatenate([u[u <= u_max], [u_max]])
    e = errors_at(np.concatenate([u, -u]))
    S = np.sum(e * e, axis=1)
    ext = float(np.max(np.concatenate([u, u])[S - S0 <= rise], initial=0.0))
    qs, bs = perturb(q, b, v[:3], v[3:], u_max * np.array([0.1, -0.1, 0.2, -0.2, 0.4, -0.4, 0.8, -0.8]))
    return (ext * float(np.linalg.norm(v[3:])), ext * float(np.linalg.norm(v[:3]))), \
        list(zip(quat.to_matrix(qs), -bs))


_REACH = 2.5           # near-critical when the likelihood region reaches this many times farther
_REACH_MAX = 8.0       # profiles stop this many times _REACH linear radii out
_INNER = 0.8           # and start this many linear radii out along the weakest direction


def _left_jacobian(w):
    """``J(w)`` with ``exp([w + d]_x) = exp([J(w) d]_x) exp([w]_x)`` to first order in ``d``."""
    th = math.sqrt(float(w @ w))
    K = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    if th < 1e-6:
        return np.eye(3) + 0.5 * K + K @ K / 6.0
    return np.eye(3) + (1.0 - math.cos(th)) / th ** 2 * K + (th - math.sin(th)) / th ** 3 * (K @ K)


def _profile_reach(R, t, L, Rr, vl, vr, rise):
    """How far the likelihood region reaches, by the covariance's measure, along the weakest directions.

    In the whitened coordinates ``x`` of the linearised problem at ``(R, t)``
    (``p = V diag(1/s) x`` for the singular values ``s`` and right singular
    vectors ``V`` of the Jacobian of the Sampson errors ``z`` in ``(omega,
    tau)``, :func:`_sampson_jacobian`; ``R(p) = exp([omega]_x) R``, ``t(p) =
    (t + B tau) / |..|``) the covariance says ``S(x) - S = |x|^2``: a pose's
    Mahalanobis distance is ``|x|``.  The profile of ``S`` along a unit
    ``e``, ``r(rho) = min_y S(rho e + y) - S`` over ``y`` orthogonal to ``e``
    (Gauss-Newton, warm-started outwards: it follows a valley that bends away
    from the straight line, or runs obliquely; the profile trace of Bates &
    Watts 1988, section 6.1), is taken for ``e`` = plus and minus the two
    weakest whitened directions, at ``rho = _REACH sqrt(rise) 2^(k/2)``,
    ``k = 0, 1, ...`` up to ``_REACH _REACH_MAX sqrt(rise)`` until ``r > 4
    rise`` (and first at ``_INNER sqrt(rise)`` along the weakest direction,
    where a bent valley leaves the ellipsoid inside the region).  The reach
    at a level ``c`` is the largest ``|x| / sqrt(c)`` over the profile points
    with ``r <= c``: at most about 1 for a quadratic ``S`` (then returned as
    1); a reach of ``_REACH`` or more is seen on these radii.
    At a critical surface the error grows as the fourth power along the
    flattest direction (IJCV section 12), and the region reaches farther or
    bends out of the thin ellipsoid.  Taken at ``c = rise`` and ``c = 4
    rise`` (the quartic shows beyond the region's edge when the noise has
    made a double well of it).  Returns ``(reach, (rot, trans), lowest)``:
    the larger reach, the largest rotation and translation-direction angles
    (rad) of the profile points within ``rise``, and ``(r, R', t')`` of the
    lowest profile point (``r < 0``: a lower minimum nearby).

    The four profiles (:func:`_profile`) are followed together
    (:func:`_lockstep`): their evaluations of the errors and Jacobians and
    their Gauss-Newton solves are batched, the rest is each profile's own,
    as if taken one after another (the same numbers, bit for bit).
    """
    B0 = _tangent_basis(t)
    z0, J = _sampson_jacobian(R, t, B0, L, Rr, vl, vr)
    S0 = float(z0 @ z0)
    _, s, Vt = np.linalg.svd(J, full_matrices=False)
    if not s[-1] > 0:
        return float("inf"), (float("inf"), float("inf")), (0.0, R, t)
    W = Vt.T / s

    def at(requests):
        """At whitened points ``x``: the squared sums of the errors, the Gauss-Newton steps, the poses.

        The step in the offsets ``others`` (``g = J_y^T z`` and ``dy = -(J_y^T
        J_y)^-1 g``, None where that matrix is singular) is formed with the
        errors: a profile takes a step from almost every point it evaluates.
        """
        K = len(requests)
        M = np.zeros((K, 5, 5))
        R1, t1, B1 = np.empty((K, 3, 3)), np.empty((K, 3)), np.empty((K, 3, 2))
        for i, (x, _) in enumerate(requests):
            p = W @ x
            R1[i] = _rodrigues(p[:3]) @ R
            u = t + B0 @ p[3:]
            nu = math.sqrt(float(u @ u))
            t1[i] = u / nu
            B1[i] = _tangent_basis(t1[i])
            M[i, :3, :3] = _left_jacobian(p[:3])
            M[i, 3:, 3:] = B1[i].T @ B0 / nu
        z, state = _sampson_state(R1, t1, B1, L, Rr, vl, vr)
        Jx = _state_jacobian(state) @ (M @ W)
        # each point's products on its own copy (a view into a stack can round differently:
        # BLAS kernels follow the alignment); the solves batched
        Jy = [Jx[i][:, others] for i, (_, others) in enumerate(requests)]
        g = [Jy[i].T @ z[i] for i in range(K)]
        H = np.array([Jy[i].T @ Jy[i] for i in range(K)])
        try:
            dy = list(-np.linalg.solve(H, np.array(g)[..., None])[..., 0])
        except np.linalg.LinAlgError:             # one of them singular: each on its own
            dy = [_solve_or_none(Hi, gi) for Hi, gi in zip(H, g)]
        return [(float(z[i] @ z[i]), g[i], dy[i], R1[i], t1[i]) for i in range(K)]

    outer = _REACH * math.sqrt(rise) * 2.0 ** (np.arange(0, 2 * math.log2(_REACH_MAX) + 1) / 2)
    # along the weakest direction also inside the region, where a bent valley leaves the
    # ellipsoid before the error reaches the region's edge
    inner = np.concatenate([[_INNER * math.sqrt(rise)], outer])
    profiles = _lockstep([_profile(j, sign, inner if j == 4 else outer, rise, S0)
                          for j in (4, 3) for sign in (1.0, -1.0)], at)
    reach, ext, lowest = 0.0, [0.0, 0.0], (0.0, R, t)
    for r, x, R1, t1 in (point for points in profiles for point in points):
        if r < lowest[0]:
            lowest = (r, R1, t1)
        x2n = float(x @ x)
        for c in (rise, 4 * rise):
            if r <= c:
                reach = max(reach, math.sqrt(x2n / c))
        if r <= rise:
            p = W @ x
            ext = [max(ext[0], float(np.linalg.norm(p[:3]))),
                   max(ext[1], float(np.linalg.norm(p[3:])))]
    return max(reach, 1.0), tuple(ext), lowest


def _profile(j, sign, radii, rise, S0):
    """One profile of :func:`_profile_reach`, along ``sign e_j``, as a generator for :func:`_lockstep`.

    Yields a whitened point ``x`` and the offsets ``others`` and receives
    the squared sum of the errors there, the Gauss-Newton step in the
    offsets (:func:`_profile_reach`'s ``at``) and the pose; returns the
    profile points ``(r, x, R', t')``, ``r = S - S0``, out to the first with
    ``r > 4 rise``.
    """
    others = [i for i in range(5) if i != j]       # the complement of e = +-e_j
    y, rho0, points = np.zeros(4), radii[0], []
    for rho in radii:
        x = np.zeros(5)
        x[j], x[others] = sign * rho, y * (rho / rho0)     # the last point's offset,
        rho0 = rho                                          # scaled out: closer to a valley
        S1, g, dy, R1, t1 = yield x, others
        for _ in range(6):        # Gauss-Newton in y, halving a step that does not lower S
            if dy is None:                            # a singular normal matrix
                break
            if -float(g @ dy) < 0.01 * rise:     # the step would lower S by less: done
                break
            for _ in range(4):
                x2 = x.copy()
                x2[others] += dy
                S2, g2, dy2, R2, t2 = yield x2, others
                if S2 < S1:
                    break
                dy = dy / 2
            if not S2 < S1:
                break
            x, S1, g, dy, R1, t1 = x2, S2, g2, dy2, R2, t2
        y = x[others]
        points.append((S1 - S0, x, R1, t1))
        if S1 - S0 > 4 * rise:
            break
    return points


def _solve_or_none(H, g):
    """``-H^-1 g``, or None for a singular ``H``."""
    try:
        return -np.linalg.solve(H, g)
    except np.linalg.LinAlgError:
        return None


def _lockstep(gens, batched):
    """Run generators together, answering the requests of all of them in one batched call a round.

    Each generator yields an argument and receives its answer; ``batched``
    maps a list of arguments to the list of answers.  The Python overhead of
    the numpy calls on small arrays is paid once a round rather than once
    per generator.  Returns the generators' return values, in order.
    """
    out = [None] * len(gens)
    pending = {}
    for i, g in enumerate(gens):
        try:
            pending[i] = next(g)
        except StopIteration as stop:
            out[i] = stop.value
    while pending:
        for i, answer in zip(list(pending), batched(list(pending.values()))):
            try:
                pending[i] = gens[i].send(answer)
            except StopIteration as stop:
                out[i] = stop.value
                del pending[i]
    return out


def _second_interpretation(R, t, inl, starts, L, Rr, vl, vr, separation, n_alt=1):
    """The best other pose among the search's runners-up, refined, and its error on the inliers.

    The first ``n_alt`` poses ``(R', t')`` of ``starts`` whose rotation or
    translation direction is more than ``separation`` (rad) from ``(R, t)``
    are refined on the inliers ``inl`` of ``(R, t)`` (Gauss-Newton, the
    squared errors) and decomposed again (:func:`_best_decomposition`: ``t``
    and ``-t``, and the twisted pair, have the same errors); of those still
    that far from ``(R, t)`` (another basin), returns ``(R',
    t', S')`` of the one of least ``S' = sum z^2`` over the inliers ``inl``
    of ``(R, t)``, or None.  Near a critical surface two
    interpretations fit the same pairs (IJCV section 12), and which one the
    scores at the five-point solutions favour is a matter of chance.
    """
    def near(R1, t1):
        # the clipping of np.clip on scalars, without its cost (called for every start)
        ang = np.arccos(min(max((np.trace(R1.T @ R) - 1) / 2, -1.0), 1.0))
        return ang <= separation and np.arccos(min(max(t1 @ t, -1.0), 1.0)) <= separation

    chosen = []
    for R1, t1 in starts:
        if len(chosen) == n_alt:
            break
        if not near(R1, t1):
            chosen.append((R1, t1))
    Li, Ri, vli, vri = L[inl], Rr[inl], vl[inl], vr[inl]
    if len(chosen) == 1:              # the usual case: nothing to batch
        refined = [_gauss_newton(*chosen[0], Li, Ri, vli, vri, np.ones_like, 3)]
    else:                             # the starts refined together: one evaluation a round
        refined = _lockstep([_gauss_newton_steps(R1, t1, np.ones_like, 3) for R1, t1 in chosen],
                            lambda poses: _evaluate_together(poses, Li, Ri, vli, vri))
    out = None
    for R1, t1, _, _ in refined:
        # E fixes (R, t) up to the four decompositions: the one with the pairs in front
        R1, t1 = _best_decomposition(_essential(R1, t1), Li, Ri)
        if near(R1, t1):                  # back in the basin of (R, t): not another one
            continue
        S1 = float(np.sum(_sampson(_essential(R1, t1)[None], Li, Ri, vli, vri)[0] ** 2))
        if out is None or S1 < out[2]:
            out = (R1, t1, S1)
    return out


def _kabsch(L, Rr, w):
    """Rotations ``R`` minimising ``sum w |r - R l|^2`` (batched over leading axes)."""
    U, _, Vt = np.linalg.svd(np.einsum("...m,...mi,...mj->...ij", w, Rr, L))
    d = np.sign(np.linalg.det(U @ Vt))
    D = np.ones(U.shape[:-2] + (3,))
    D[..., 2] = np.where(d == 0, 1.0, d)
    return (U * D[..., None, :]) @ Vt


def _rotation_ransac(L, Rr, sl, sr, threshold, gen, k=256, A=None, all_distinct=False):
    """A rotation explaining at least 6 distinct pairs (two-pair Kabsch hypotheses), or None.

    ``A``: the products ``r l^T`` of :func:`_products` when already at hand;
    ``all_distinct``: every pair of ``L, Rr`` is distinct (:func:`_count_distinct`).
    """
    n = len(L)
    w = 1.0 / (sl ** 2 + sr ** 2)
    S = gen.integers(0, n, size=(k, 2))
    S = S[S[:, 0] != S[:, 1]]
    if not len(S):
        return None
    Rh = _kabsch(L[S], Rr[S], w[S])
    c = Rh.reshape(-1, 9) @ (_products(L, Rr)[0] if A is None else A)   # r . R l, (k, n)
                                                   # |R l x r|^2 = 1 - c^2
    ok = (np.maximum(1.0 - c * c, 0.0) * w <= 2.0 * threshold ** 2) & (c > 0)
    i = int(np.argmax(ok.sum(axis=1)))
    inl = ok[i]
    for _ in range(3):
        if inl.sum() < 3:
            return None
        R = _kabsch(L[inl], Rr[inl], w[inl])
        mm = L @ R.T
        new = (np.sum(quat.cross(mm, Rr) ** 2, axis=1) * w <= 2.0 * threshold ** 2) & \
            (np.einsum("mi,mi->m", mm, Rr) > 0)
        if np.array_equal(new, inl):
            break
        inl = new
    if _count_distinct(L, Rr, inl, all_distinct) < _SAMPLE + 1:
        return None
    return R, inl


def _hypotheses(L, Rr, seed):
    """Every real five-point solution with the ten distances positive, per subset, as ``(R, t)``.

    The raw door to the compiled first pass of
    :func:`relori.fivepoint.solve_five_point_batch` (:class:`homotopy.tracker.FivePointPlan`):
    its endpoint report already holds, per solution, ``R``, ``b`` and the
    cheirality verdict (IJCV (2)-(5)); only those of the positive solutions
    are taken, without a :class:`~relori.fivepoint.FivePointResult` per
    subset.  Subsets the pass does not find clean go the long way (endgame, repair) with
    ``seed``, as they do in ``solve_five_point_batch``.  ``L, Rr``
    are unit rays (N, 5, 3).  Returns ``R`` (H, 3, 3), ``t = -b`` (H, 3) and
    the index (H,) of each solution's subset, in subset order.
    """
    from relori import fivepoint as fp  # noqa: PLC0415 (heavy import)

    real_tol = 1e-8                      # solve_five_point_batch's default
    st = fp._plan(fp.OPTIONS, real_tol).run(L, Rr, fp.OPTIONS.threads)
    ii, jj = np.nonzero(st.positive & st.clean[:, None])
    obs = st.observables[ii, jj].real
    Rh, th, owner = obs[:, :9].reshape(-1, 3, 3), -obs[:, 9:12], ii
    bad = np.nonzero(~st.clean)[0]
    if len(bad):
        long_way = fp._long_way("parameter", L[bad], Rr[bad], fp._parameters(L[bad], Rr[bad]), seed, fp.OPTIONS,
                                None if isinstance(seed, np.random.Generator) else seed, False, None, real_tol)
        R2, t2, o2 = _positive_solutions(long_way, bad)
        order = np.argsort(np.concatenate([owner, o2]), kind="stable")
        Rh, th, owner = (np.concatenate(a)[order] for a in ((Rh, R2), (th, t2), (owner, o2)))
    return Rh, th, owner


def _positive_solutions(results, rows):
    """``(R, t, row)`` of the positive solutions of FivePointResults, ``rows[i]`` for the ``i``-th."""
    out = [(res.R[res.is_positive].real, -res.b[res.is_positive].real,
            np.full(int(np.count_nonzero(res.is_positive)), i)) for i, res in zip(rows, results)]
    return (np.concatenate([o[0] for o in out]).reshape(-1, 3, 3), np.concatenate([o[1] for o in out]).reshape(-1, 3),
            np.concatenate([o[2] for o in out]).astype(np.int64))


def _stack_subsets(drawn):
    """The subsets drawn, (k, 5) int."""
    return np.concatenate(drawn) if drawn else np.zeros((0, _SAMPLE), dtype=int)


def _failure(status, extra, n, confidence, cap, sl, sr, seed, t_start, n_iterations=0,
             n_hypotheses=0, n_rounds=0, timings=None, subsets=None, n_empty_subsets=0):
    """A result without a pose (NaN arrays) and its status."""
    timings = dict(timings or {"solve": 0.0, "score": 0.0, "local": 0.0})
    timings["total"] = time.perf_counter() - t_start
    nan = np.full(3, np.nan)
    return RobustPoseResult(
        R=np.full((3, 3), np.nan), t=nan, E=np.full((3, 3), np.nan), q=np.full(4, np.nan),
        b=nan.copy(), inliers=np.zeros(n, dtype=bool), residuals=np.full(n, np.inf),
        n_inliers=0, inlier_ratio=0.0, success=False, status=status,
        message=ROBUST_STATUS[status] + extra, confidence=confidence, confidence_reached=False,
        n_iterations=n_iterations, required_iterations=2**62, max_iterations=cap,
        n_hypotheses=n_hypotheses, n_rejected=0, n_rounds=n_rounds, n_local_optimizations=0,
        sigma=sl, sigma_right=sr, scale=float("nan"), rotation_std=float("nan"),
        translation_std=float("nan"), condition=float("inf"), seed=seed,
        timings=timings, subsets=_stack_subsets([]) if subsets is None else subsets,
        n_empty_subsets=n_empty_subsets, hypothesis_R=np.full((3, 3), np.nan),
        hypothesis_t=nan.copy(), hypothesis_subset=-1)


def _pure_rotation(L, Rr, sl, sr, z, level=1e-3):
    """The rotation ``r ~ R l`` (Kabsch) when it explains the pairs as well as ``E`` does, else None.

    A likelihood-ratio test of the pure rotation against the general pose:
    the rotation's angular residuals ``u_i^2 = |R l x r|^2 / (s_l^2 + s_r^2)``
    have two degrees of freedom each (``2m - 3`` in all), the Sampson errors
    ``z`` one (``m - 5``), so ``(sum u^2 - sum z^2) / s^2`` is chi-square with
    ``m + 2`` degrees of freedom under a pure rotation, ``s^2 = sum z^2 /
    (m - 5)`` the variance factor of the general fit (floored at 1e-4, so
    that noise-free data are judged on the residuals' size).  The pure rotation is kept
    when the test does not reject it at ``level``.
    """
    m = len(L)
    w = 1.0 / (sl ** 2 + sr ** 2)
    R = _kabsch(L, Rr, w)
    mm = L @ R.T
    u2 = float(np.sum(np.sum(quat.cross(mm, Rr) ** 2, axis=1) * w))
    z2 = float(np.sum(z * z))
    s2 = max(z2 / max(m - 5, 1), 1e-4)
    if (u2 - z2) / s2 <= _quantile("chi2", 1 - level, m + 2) and np.all(np.einsum("ij,ij->i", mm, Rr) > 0):
        return R
    return None


# --------------------------------------------------------------------------- pixels
#: The keyword options :func:`estimate_relative_pose` passes on to :func:`robust_orientation`.
_ORIENTATION_OPTIONS = ("threshold", "max_scale", "batch_size", "sprt", "local_optimization", "max_std",
                        "min_iterations")


def estimate_relative_pose(points1, points2, K1, K2=None, *, sigma_px: float = 1.0,
                           confidence: float = 0.9999, max_iterations: int = None, quality=None,
                           seed=None, refine: bool = True, **options) -> RobustPoseResult:
    """Robust relative pose from pixel correspondences (a drop-in for OpenCV / PoseLib).

    Parameters
    ----------
    points1, points2 : array_like (n, 2)
        Pixel coordinates in the first (left) and second (right) image.
    K1 : array_like (3, 3)
        Intrinsic matrix of the first camera (upper triangular, positive
        focal lengths and the third row ``[0, 0, 1]``).
    K2 : array_like (3, 3), optional
        Of the second camera; default ``K1``.
    sigma_px : float, default 1.0
        Standard deviation of the pixel noise (> 0, finite); converted per
        ray into radians through ``K`` (the RMS of the two singular values of
        the Jacobian of the unit ray with respect to the pixel).
    confidence, max_iterations, quality, seed, refine
        As in :func:`robust_orientation`.
    **options
        ``threshold``, ``max_scale``, ``batch_size``, ``sprt``,
        ``local_optimization``, ``max_std``, ``min_iterations`` of :func:`robust_orientation`.

    Returns
    -------
    RobustPoseResult
        ``R, t`` with ``x2 ~ R x1 + t``, ``E``, the inlier mask.

    Raises
    ------
    ValueError
        Naming the argument: pixels not (n, 2) finite, ``K`` not a pinhole
        intrinsic matrix with positive focal lengths, ``sigma_px`` not positive
        and finite or above ``0.05`` focal lengths (``MAX_SIGMA_RADIANS`` per
        ray at the principal point: 40 px at ``f = 800``, a wrong unit rather
        than a noise level), and as :func:`robust_orientation`.
    TypeError
        For a keyword that is neither a parameter nor one of ``**options``
        (the message lists them).

    Notes
    -----
    Conventions: OpenCV's.  The one-line equivalents:

    * ``E, mask = cv2.findEssentialMat(p1, p2, K, cv2.RANSAC, 0.999, 1.0)`` then
      ``_, R, t, mask = cv2.recoverPose(E, p1, p2, K, mask=mask)`` is
      ``res = estimate_relative_pose(p1, p2, K)`` with ``res.E, res.R,
      res.t[:, None], res.inliers`` (OpenCV's ``t`` has shape (3, 1), its mask
      is uint8).
    * ``pose, info = poselib.estimate_relative_pose(p1, p2, cam1, cam2)`` is
      ``res = estimate_relative_pose(p1, p2, K1, K2)`` with ``pose.R = res.R``,
      ``pose.t = res.t``, ``info["inliers"] = res.inliers``.

    References
    ----------
    Hartley & Zisserman (2003) section 6.1 (rays from pixels); see
    :func:`robust_orientation`.

    Examples
    --------
    >>> from relori.rays import synthetic_scene
    >>> s = synthetic_scene(50, rng=1, noise_px=0.7)
    >>> res = estimate_relative_pose(s.left_px, s.right_px, s.K, seed=0)
    >>> res.success, bool(np.degrees(quat.angle_between(res.q, s.q)) < 0.5)
    (True, True)
    >>> bool(np.allclose(res.t, -s.b / np.linalg.norm(s.b), atol=0.05))
    True
    """
    unknown = sorted(set(options) - set(_ORIENTATION_OPTIONS))
    if unknown:
        raise TypeError(f"estimate_relative_pose() got an unexpected keyword argument {unknown[0]!r}; "
                        f"the options of robust_orientation it accepts are {', '.join(_ORIENTATION_OPTIONS)}")
    quat.check_seed(seed, "seed")
    p1 = _validate_pixels(points1, "points1")
    p2 = _validate_pixels(points2, "points2")
    if p1.shape[0] != p2.shape[0]:
        raise ValueError(f"points1 and points2 must have the same number of points, got "
                         f"{p1.shape[0]} and {p2.shape[0]}")
    Ka = _validate_K(K1, "K1")
    Kb = Ka if K2 is None else _validate_K(K2, "K2")
    if not isinstance(sigma_px, numbers.Real) or isinstance(sigma_px, bool) \
            or not np.isfinite(sigma_px) or sigma_px <= 0:
        raise ValueError(f"sigma_px must be a positive finite number (pixels), got {sigma_px!r}")
    for name, K in (("K1", Ka), ("K2", Kb)):
        top = _max_sigma_px(K)
        if sigma_px > top:
            raise ValueError(
                f"sigma_px is the pixel noise; {float(sigma_px):g} px is more than {top:.4g} px, "
                f"{MAX_SIGMA_RADIANS} rad per ray at the focal length of {name} "
                f"(fx = {K[0, 0]:g}, fy = {K[1, 1]:g}): no matcher's noise, a wrong unit?")
    L, sl = _rays_and_sigma(p1, Ka, float(sigma_px))
    Rr, sr = _rays_and_sigma(p2, Kb, float(sigma_px))
    return robust_orientation(L, Rr, sigma=sl, sigma_right=sr, confidence=confidence,
                              max_iterations=max_iterations, quality=quality, seed=seed,
                              refine=refine, **options)


def _rays_and_sigma(px, K, sigma_px):
    """Unit rays through pixels and their angular standard deviations (radians)."""
    h = np.column_stack([px, np.ones(len(px))])
    v = np.linalg.solve(K, h.T).T
    nv = np.linalg.norm(v, axis=1)
    u = v / nv[:, None]
    Kinv2 = np.linalg.inv(K)[:, :2]                           # d v / d pixel
    J = (Kinv2[None] - u[:, :, None] * (u @ Kinv2)[:, None, :]) / nv[:, None, None]
    s = sigma_px * np.sqrt(0.5 * np.einsum("nij,nij->n", J, J))
    return u, s
