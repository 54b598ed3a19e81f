"""The coplanarity condition: triple products, bilinear form, closest approach, weights.

For the true relative orientation each left ray (rotated into the right frame),
the corresponding right ray and the baseline lie in one plane, so the triple
product ``t_i = [b l'_i r_i]`` vanishes (IJCV (1)).  In quaternion form
(Rev (8)) the same number is bilinear in ``q`` and ``d = b q``::

    e_i = (r_i d) . (q l_i) = q^T M_i d,

with a real symmetric 4x4 matrix ``M_i`` per ray pair (symmetric by Rev (13):
``e_i`` is unchanged when ``q`` and ``d`` are swapped).  For ``d = b q``,
``e_i = t_i`` exactly.

Conventions
-----------
* ``q`` = ``[w, x, y, z]`` rotates left-camera vectors into the right frame,
  ``l' = q l q*`` (IJCV (53)).
* ``b`` is in the right frame, from the left projection centre to the right
  one; a scene point ``P`` (right frame) has ``beta r = P`` and
  ``alpha l' = b + P`` (IJCV (68)).
* ``d = b q``, ``q . d = 0``, ``b = d q*`` (Rev (8)-(10)).
* All functions broadcast over leading axes of ``q``, ``b``, ``d``: with ``q``
  of shape ``(..., 4)`` and ``n`` ray pairs, per-ray outputs have shape
  ``(..., n)``.  ``rays`` is a :class:`~relori.rays.RayPairs` (or a
  ``(left, right)`` pair of arrays, validated the same way).

References
----------
IJCV: B.K.P. Horn, "Relative Orientation", IJCV 4 (1990) 59-78, (1)-(11), (68).
Rev: B.K.P. Horn, "Relative Orientation Revisited" (1990), (1)-(17), (33).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from relori import quaternion as quat
from relori.rays import RayPairs, _finite_real

__all__ = [
    "ClosestApproach",
    "bilinear_matrices",
    "coplanarity_errors",
    "rotated_left",
    "triple_products",
    "closest_approach",
    "weights_ijcv",
    "weights_rev",
]


def _as_rays(rays) -> RayPairs:
    if isinstance(rays, RayPairs):
        return rays
    if isinstance(rays, (tuple, list)) and len(rays) == 2:
        return RayPairs(rays[0], rays[1])
    raise ValueError(
        f"rays must be a RayPairs or a (left, right) pair, got {type(rays).__name__}"
    )


def _as_real(x, name: str, last: int) -> np.ndarray:
    return quat._as_array(x, name, last, allow_complex=False)


def bilinear_matrices(rays) -> np.ndarray:
    """Symmetric matrices ``M_i`` with ``e_i = q^T M_i d`` (Rev (8), (13), (14)).

    Written out (Rev (14)), with ``l = l_i``, ``r = r_i``::

        M_i = [[ l . r,    (l x r)^T                 ],
               [ l x r,    l r^T + r l^T - (l . r) I ]]

    Parameters
    ----------
    rays : RayPairs
        ``n`` ray pairs.

    Returns
    -------
    ndarray, shape (n, 4, 4)
        Real symmetric matrices; use them with real or complex ``q``, ``d``
        (no conjugation anywhere).

    Notes
    -----
    Conventions: ``e_i = (r_i d) . (q l_i)`` with quaternion products of
    Rev (48) and pure quaternions ``l_i = (0, l_i)``, ``r_i = (0, r_i)``.
    ``M_i`` is symmetric, so ``q^T M_i d = d^T M_i q`` (Rev (13)).  It equals
    ``R(l_i)^T L(r_i)`` (right and left multiplication matrices), so for unit
    rays it is also orthogonal: an involution with eigenvalues ``+1, +1, -1, -1``.

    References
    ----------
    Rev (8), (13), (14), (33).

    Examples
    --------
    >>> from relori.rays import RayPairs
    >>> M = bilinear_matrices(RayPairs([[1.0, 0, 0]], [[0, 1.0, 0]]))
    >>> print(M[0])
    [[0. 0. 0. 1.]
     [0. 0. 1. 0.]
     [0. 1. 0. 0.]
     [1. 0. 0. 0.]]
    """
    rays = _as_rays(rays)
    l, r = rays.left, rays.right
    n = rays.n
    lr = np.einsum("ij,ij->i", l, r)
    c = quat.cross(l, r)
    M = np.empty((n, 4, 4))
    M[:, 0, 0] = lr
    M[:, 0, 1:] = c
    M[:, 1:, 0] = c
    M[:, 1:, 1:] = l[:, :, None] * r[:, None, :] + r[:, :, None] * l[:, None, :]
    M[:, 1:, 1:] -= lr[:, None, None] * np.eye(3)
    return M


def coplanarity_errors(rays, q, d) -> np.ndarray:
    """Coplanarity errors ``e_i = (r_i d) . (q l_i) = q^T M_i d`` (Rev (8), (15)).

    Parameters
    ----------
    rays : RayPairs
        ``n`` ray pairs.
    q : array_like, shape (..., 4)
        Rotation quaternions (real or complex, any scale).
    d : array_like, shape (..., 4)
        ``d = b q`` (real or complex, any scale); broadcast against ``q``.

    Returns
    -------
    ndarray, shape (..., n)
        Real if ``q`` and ``d`` are real, else complex.  Bilinear: scaling
        ``q`` or ``d`` scales ``e``.

    Notes
    -----
    Conventions: for ``d = b q`` and unit ``q``, ``e_i = t_i = [b l'_i r_i]``
    (:func:`triple_products`).  Symmetries (Rev section 1.2):
    ``e(q, d) = e(d, q)``, ``e(-q, d) = e(q, -d) = -e(q, d)``.

    References
    ----------
    Rev (8), (13), (15), (33).

    Examples
    --------
    >>> from relori.rays import synthetic_scene
    >>> s = synthetic_scene(6, rng=0)
    >>> e = coplanarity_errors(s.rays, s.q, s.d)
    >>> e.shape, bool(np.max(np.abs(e)) < 1e-12)
    ((6,), True)
    """
    rays = _as_rays(rays)
    q = quat._as_array(q, "q", 4)
    d = quat._as_array(d, "d", 4)
    M = bilinear_matrices(rays)
    return np.einsum("...a,nab,...b->...n", q, M, d)


def rotated_left(rays, q) -> np.ndarray:
    """Left rays rotated into the right frame, ``l'_i = q l_i q*`` (IJCV (42)).

    Parameters
    ----------
    rays : RayPairs
        ``n`` ray pairs.
    q : array_like, shape (..., 4)
        Rotations (any non-zero scale; real or complex).

    Returns
    -------
    ndarray, shape (..., n, 3)

    References
    ----------
    IJCV (42)-(43), (53).

    Examples
    --------
    >>> from relori.rays import RayPairs
    >>> rays = RayPairs([[1.0, 0, 0]], [[0, 1.0, 0]])
    >>> q = quat.from_axis_angle([0, 0, 1], np.pi / 2)
    >>> print(np.round(rotated_left(rays, q), 12) + 0.0)
    [[0. 1. 0.]]
    """
    rays = _as_rays(rays)
    q = quat._as_array(q, "q", 4)
    # l' = R(q) l with the matrix of IJCV (53): one product for all rays of each rotation
    return rays.left @ np.swapaxes(quat.to_matrix(q), -1, -2)


def triple_products(rays, q, b) -> np.ndarray:
    """Triple products ``t_i = [b l'_i r_i] = b . (l'_i x r_i)`` (IJCV (1), (26)).

    Parameters
    ----------
    rays : RayPairs
        ``n`` ray pairs.
    q : array_like, shape (..., 4)
        Rotations, left -> right frame (real or complex; any non-zero scale).
    b : array_like, shape (..., 3)
        Baselines in the right frame; broadcast against ``q``.

    Returns
    -------
    ndarray, shape (..., n)

    Notes
    -----
    Conventions: ``t_i = 0`` for all ``i`` at the true ``(q, b)`` without
    noise.  ``t`` changes sign with ``b -> -b`` and under the dual
    ``q -> b q`` (IJCV (56)-(62)).

    References
    ----------
    IJCV (1), (26), (56); Rev (1), (4).

    Examples
    --------
    >>> from relori.rays import synthetic_scene
    >>> s = synthetic_scene(5, rng=1)
    >>> bool(np.allclose(triple_products(s.rays, s.q, s.b), 0.0, atol=1e-12))
    True
    """
    rays = _as_rays(rays)
    b = quat._as_array(b, "b", 3)
    lp = rotated_left(rays, q)
    return np.einsum("...k,...nk->...n", b, quat.cross(lp, rays.right))


class ClosestApproach(NamedTuple):
    """Closest approach of each pair of rays (IJCV (2)-(5)); arrays of shape (..., n).

    Attributes
    ----------
    alpha : ndarray
        Distance along the left ray (from the left centre, unit rays) to its
        point closest to the right ray.
    beta : ndarray
        Distance along the right ray to its point closest to the left ray.
    gamma : ndarray
        Coefficient of ``l' x r`` in IJCV (2), ``t / |l' x r|^2``.
    distance : ndarray
        Signed perpendicular distance between the rays, ``t / |l' x r|``
        (IJCV (5)).
    """

    alpha: np.ndarray
    beta: np.ndarray
    gamma: np.ndarray
    distance: np.ndarray


def closest_approach(rays, q, b) -> ClosestApproach:
    """Points of closest approach of the rays: alpha, beta, gamma (IJCV (2)-(5)).

    Solves ``alpha l' + gamma (l' x r) = b + beta r`` (IJCV (2)) with
    ``c = l' x r``::

        alpha |c|^2 = (b x r) . c,   beta |c|^2 = (b x l') . c,
        gamma |c|^2 = [b l' r],      distance = [b l' r] / |c|.

    Parameters
    ----------
    rays : RayPairs
        ``n`` ray pairs (unit length, so alpha and beta are distances).
    q : array_like, shape (..., 4)
        Real rotations, left -> right frame (any non-zero scale).
    b : array_like, shape (..., 3)
        Real baselines in the right frame; broadcast against ``q``.

    Returns
    -------
    ClosestApproach
        Named tuple ``(alpha, beta, gamma, distance)`` of arrays of shape
        ``(..., n)``.  For parallel rays (``c = 0``) the entries are inf or
        NaN (no exception: it is legal, degenerate input).

    Notes
    -----
    Conventions: with the true ``(q, b)`` and no noise, ``gamma = 0`` and
    ``beta r = P``, ``alpha l' = b + P`` (IJCV (68)); a *positive* solution
    has all ``alpha_i, beta_i > 0`` (IJCV section 3).

    References
    ----------
    IJCV (2)-(5), (68).

    Examples
    --------
    >>> from relori.rays import synthetic_scene
    >>> s = synthetic_scene(4, rng=2)
    >>> ca = closest_approach(s.rays, s.q, s.b)
    >>> bool(np.allclose(ca.beta, np.linalg.norm(s.points_right, axis=1)))
    True
    >>> bool(np.allclose(ca.alpha, np.linalg.norm(s.points_left, axis=1)))
    True
    """
    rays = _as_rays(rays)
    q = _as_real(q, "q", 4)
    b = _as_real(b, "b", 3)[..., None, :]
    lp = rotated_left(rays, q)
    r = rays.right
    c = quat.cross(lp, r)
    c2 = np.einsum("...k,...k->...", c, c)
    t = np.einsum("...k,...k->...", b, c)
    with np.errstate(divide="ignore", invalid="ignore"):
        alpha = np.einsum("...k,...k->...", quat.cross(b, r), c) / c2
        beta = np.einsum("...k,...k->...", quat.cross(b, lp), c) / c2
        gamma = t / c2
        distance = t / np.sqrt(c2)
    return ClosestApproach(alpha, beta, gamma, distance)


def _weights(lp, r, b, sigma_l, sigma_r, sigma_0):
    c = quat.cross(lp, r)
    c2 = np.einsum("...k,...k->...", c, c)
    a = np.einsum("...k,...k->...", quat.cross(b, r), c)  # [c b r]
    g = np.einsum("...k,...k->...", quat.cross(b, lp), c)  # [c b l']
    lp2 = np.einsum("...k,...k->...", lp, lp)
    r2 = np.einsum("...k,...k->...", r, r)
    sl = np.asarray(sigma_l, dtype=float)
    sr = np.asarray(sigma_r, dtype=float)
    s0 = float(sigma_0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return c2 * s0**2 / (a**2 * lp2 * sl**2 + g**2 * r2 * sr**2)


def _check_sigmas(sigma_l, sigma_r, sigma_0, n):
    for name, s in (("sigma_l", sigma_l), ("sigma_r", sigma_r), ("sigma_0", sigma_0)):
        a = _finite_real(s, name)
        if not np.all(np.isfinite(a)) or np.any(a <= 0):
            raise ValueError(f"{name} must be finite and > 0")
        if name != "sigma_0" and a.ndim > 0 and a.shape[-1] not in (1, n):
            raise ValueError(
                f"{name} must be a scalar or have last axis of length n = {n}, "
                f"got shape {a.shape}"
            )
    if np.ndim(sigma_0) != 0:
        raise ValueError("sigma_0 must be a scalar")


def weights_ijcv(rays, q, b, sigma_l=1.0, sigma_r=1.0, sigma_0=1.0) -> np.ndarray:
    """Weights of the squared triple products from ray-direction variances, IJCV (11).

    With ``c = l' x r``::

        w = |c|^2 sigma_0^2 / ( [(b x r) . c]^2 |l'|^2 sigma_l^2
                                + [(b x l') . c]^2 |r|^2 sigma_r^2 )

    equal to ``sigma_0^2 / sigma_t^2`` with
    ``sigma_t^2 = |c|^2 (alpha^2 |l'|^2 sigma_l^2 + beta^2 |r|^2 sigma_r^2)``
    (IJCV (9)-(10)).

    Parameters
    ----------
    rays : RayPairs
        ``n`` ray pairs.
    q : array_like, shape (..., 4)
        Real rotations (current estimate).
    b : array_like, shape (..., 3)
        Real baselines (current estimate); the weights scale as ``1/|b|^2``.
    sigma_l, sigma_r : float or array_like, shape (n,)
        Standard deviations of the left and right ray directions (radians,
        vertical disparity); per ray or common.
    sigma_0 : float, default 1.0
        Arbitrary reference standard deviation.

    Returns
    -------
    ndarray, shape (..., n)
        Positive weights; NaN where ``l' x r = 0`` (parallel rays).

    Raises
    ------
    ValueError
        If a sigma is not positive and finite or has the wrong length.

    Notes
    -----
    Conventions: weights multiply ``t_i^2``; treat them as constant within an
    iteration step (IJCV section 4).

    References
    ----------
    IJCV (7)-(11).

    Examples
    --------
    >>> from relori.rays import synthetic_scene
    >>> s = synthetic_scene(3, rng=4)
    >>> w = weights_ijcv(s.rays, s.q, s.b, sigma_l=1e-3, sigma_r=1e-3)
    >>> w.shape, bool(np.all(w > 0))
    ((3,), True)
    """
    rays = _as_rays(rays)
    _check_sigmas(sigma_l, sigma_r, sigma_0, rays.n)
    q = _as_real(q, "q", 4)
    b = _as_real(b, "b", 3)[..., None, :]
    lp = rotated_left(rays, q)
    return _weights(lp, rays.right, b, sigma_l, sigma_r, sigma_0)


def weights_rev(rays, q, d, sigma_l=1.0, sigma_r=1.0, sigma_0=1.0) -> np.ndarray:
    """Weights of the squared coplanarity errors ``e_i^2`` in (q, d) form, Rev (17).

    With ``b = d q*``, ``c_i = l'_i x r_i``::

        w_i = |c_i|^2 sigma_0^2 / ( [c_i b r_i]^2 |l'_i|^2 sigma_l^2
                                    + [c_i b l'_i]^2 |r_i|^2 sigma_r^2 )

    This is the same function as IJCV (11) (:func:`weights_ijcv`) evaluated at
    ``b = d q*``.

    Parameters
    ----------
    rays : RayPairs
        ``n`` ray pairs.
    q, d : array_like, shape (..., 4)
        Real ``q`` and ``d = b q`` (current estimate); broadcast.
    sigma_l, sigma_r : float or array_like, shape (n,)
        Standard deviations of the left and right ray directions.
    sigma_0 : float, default 1.0
        Arbitrary reference standard deviation.

    Returns
    -------
    ndarray, shape (..., n)

    Notes
    -----
    Conventions: ``b`` is recovered as ``vec(d q*) / (q . q)`` (Rev (10));
    the scalar part ``q . d`` is ignored.

    References
    ----------
    Rev (10), (15), (17); IJCV (11).

    Examples
    --------
    >>> from relori.rays import synthetic_scene
    >>> s = synthetic_scene(3, rng=4)
    >>> bool(np.allclose(weights_rev(s.rays, s.q, s.d), weights_ijcv(s.rays, s.q, s.b)))
    True
    """
    rays = _as_rays(rays)
    _check_sigmas(sigma_l, sigma_r, sigma_0, rays.n)
    q = _as_real(q, "q", 4)
    d = _as_real(d, "d", 4)
    qq = np.sum(q * q, axis=-1, keepdims=True)
    b = quat.multiply(d, quat.conjugate(q))[..., 1:] / qq
    lp = rotated_left(rays, q)
    return _weights(lp, rays.right, b[..., None, :], sigma_l, sigma_r, sigma_0)
