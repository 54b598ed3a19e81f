"""Critical surfaces: their equation, classification, and scenes on or near them.

When the scene points lie on a *critical surface* (*gefährliche Fläche*),
there is a direction ``(δb, δω)`` in parameter space along which no
coplanarity error changes to first order (IJCV (72)); the sum of squared
errors then grows as the fourth power of the distance from the solution in
that direction instead of the square, the normal matrix of the least-squares
problem is singular, and a five-point problem on such points has a double
root (IJCV section 12, section 9.3).  Taking the direction as given, the
points ``R`` (right frame) for which (72) holds form the quadric of IJCV
(75) = (82)::

    f(R) = (R . b)(δω . R) - (b . δω)(R . R) + L . R = 0,
    L = l x b,   l = b x δω + δb                       (76) = (83)

which passes through both projection centres (``R = 0`` and ``R = -b``) and
contains the whole baseline: a hyperboloid of one sheet or one of its
degenerate forms (IJCV Appendices B and C).

Contents
--------
:class:`CriticalSurface`
    The surface of a direction ``(b, δω, δb)``: ``evaluate`` (75), ``gradient``
    (97), first-order ``distance``, ``L``, ``ell``, the second ruling ``S``
    (86)-(88), the quadric coefficients and the ``form``.
:func:`classify_critical`
    The degenerate forms of Appendix C.
:func:`triple_product_derivatives`, :func:`perturb`, :func:`error_along`
    The first-order change of every triple product (IJCV (71)-(72)), a move
    of ``(q, b)`` along a direction, and the least-squares error along it.
:func:`fit_critical_surface`
    The flattest direction of the linearised problem at a solution (the
    smallest singular vector of the Jacobian of the triple products) and its
    critical surface, with the condition number of the normal matrix.
:func:`critical_scene`, :func:`valley_scene`, :func:`plane_pair_scene`
    Synthetic scenes (:class:`CriticalScene`, a :class:`~relori.rays.Scene`
    with the surface attached) whose points lie on, or at a chosen relative
    distance from, a critical surface of each form, in front of both cameras;
    the U-shaped valley of IJCV section 12; and points on two planes through
    a common line (the critical pair of (107)-(110), or a random pair).

Conventions
-----------
* As everywhere in relori: ``q`` rotates left-camera vectors into the right
  frame, ``l' = q l q*``; the baseline ``b`` is in the right frame, from the
  left projection centre to the right one; a scene point at ``R`` (right
  frame) has ``beta r = R`` and ``alpha l' = b + R`` (IJCV (68)), so the
  left centre is at ``-b``.
* ``δω`` is a small rotation in the right frame, ``l' -> l' + δω x l'``
  (IJCV (20), (70)), applied as ``q <- δω^ q`` (:func:`relori.quaternion.update`);
  ``δb`` is a change of the baseline.  Only the component of ``δb``
  perpendicular to ``b`` matters: the parallel one drops out of ``L`` exactly
  (and only rescales the triple products, which vanish at a solution).
* ``f`` is homogeneous of degree one in ``(δb, δω)``: the direction, not its
  length, defines the surface.  Directions are reported as unit 6-vectors
  ``(δb / |b|, δω)`` -- the coordinates of the IJCV scheme with a unit
  baseline (:mod:`relori.iterative`).
* Cameras of the generated scenes are pinholes looking along ``+z``
  (:mod:`relori.rays`); "in front of a camera" means ``z > 0``.

Two remarks on the paper's text (the code follows the algebra): expanding
IJCV (101), ``k (R . b)^2 - k (b . b)(R . R) = -k |R x b|^2``, so the cylinder
is ``k |R x b|^2 - (δb x b) . R = 0``; (102) as printed has the opposite sign
of the linear term.  (84) and the cone's vertex ``-(k + 1) b`` assume
``|b| = 1``; the main axis of the cone is along ``b^ + δω^`` (unit vectors,
``δω`` signed so that ``b . δω > 0``).

References
----------
IJCV: B.K.P. Horn, "Relative Orientation", IJCV 4 (1990) 59-78: section 12,
(68)-(76); Appendix B, (81)-(97); Appendix C, (98)-(110); section 9.3 (the
number of solutions for points on a critical surface).
Rev: B.K.P. Horn, "Relative Orientation Revisited" (1990).
"""

from __future__ import annotations

import dataclasses
import numbers
from typing import NamedTuple

import numpy as np

from relori import quaternion as quat
from relori.coplanarity import _as_rays, rotated_left, triple_products
from relori.rays import RayPairs, Scene, _check_depth_range, _observe, _rotation_taking, camera_matrix, from_pixels, project

__all__ = [
    "CRITICAL_FORMS",
    "SCENE_FORMS",
    "CriticalSurface",
    "CriticalFit",
    "CriticalScene",
    "classify_critical",
    "triple_product_derivatives",
    "perturb",
    "error_along",
    "fit_critical_surface",
    "critical_scene",
    "valley_scene",
    "plane_pair_scene",
]

#: Every form :func:`classify_critical` can return, generic first.
CRITICAL_FORMS = (
    "hyperboloid",            # hyperboloid of one sheet (section 12, Appendix B)
    "elliptic_cone",          # δω . δb = 0 (99)
    "circular_cylinder",      # δω || b (100)-(102)
    "hyperbolic_paraboloid",  # δω . b = 0 (103)
    "intersecting_planes",    # δω . b = 0 and δω . δb = 0 (107)-(110)
    "line",                   # δω || b and δb || b: only the baseline itself
    "epipolar_plane",         # δω = 0: the plane through the baseline and δb
)

#: The forms :func:`critical_scene` can place points on.
SCENE_FORMS = CRITICAL_FORMS[:5]

_DEFAULT_TOL = 1e-8


# ---------------------------------------------------------------------------
# validation


def _vector(x, name: str) -> np.ndarray:
    a = quat._as_array(x, name, 3, allow_complex=False)
    if a.shape != (3,):
        raise ValueError(f"{name} must have shape (3,), got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return a.copy()


def _points(x, name: str = "points") -> np.ndarray:
    a = quat._as_array(x, name, 3, allow_complex=False)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return a


def _readonly(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def _check_direction(b, delta_omega, delta_b):
    """Validated (b, dw, db, db_perp); raises ValueError naming the argument."""
    b = _vector(b, "b")
    dw = _vector(delta_omega, "delta_omega")
    db = _vector(delta_b, "delta_b")
    nb = np.linalg.norm(b)
    if nb == 0:
        raise ValueError("b must be a non-zero vector (the baseline)")
    bh = b / nb
    dbp = db - (db @ bh) * bh
    scale = np.sqrt(dw @ dw + (dbp @ dbp) / nb**2)
    if scale == 0:
        raise ValueError(
            "delta_omega and delta_b must not both vanish (delta_b parallel to b does not "
            "count: it only rescales the baseline); got no direction in parameter space"
        )
    return b, dw, db, dbp


def _tol(tol) -> float:
    if not isinstance(tol, numbers.Real) or isinstance(tol, bool) or not 0 <= tol < 1:
        raise ValueError(f"tol must be a real number in [0, 1), got {tol!r}")
    return float(tol)


# ---------------------------------------------------------------------------
# classification


def _cosines(b, dw, dbp):
    """|sin(b, dw)|, |cos(b, dw)|, |cos(db_perp, dw)| and the relative sizes of dw, db_perp."""
    nb = np.linalg.norm(b)
    ndw = np.linalg.norm(dw)
    ndb = np.linalg.norm(dbp) / nb
    s = np.hypot(ndw, ndb)
    out = dict(dw_size=ndw / s, db_size=ndb / s, sin_b=np.nan, cos_b=np.nan, cos_db=np.nan)
    if ndw > 0:
        u = dw / ndw
        bh = b / nb
        out["cos_b"] = abs(float(bh @ u))
        out["sin_b"] = float(np.linalg.norm(np.cross(bh, u)))
        if ndb > 0:
            out["cos_db"] = abs(float(dbp @ u)) / (ndb * nb)
    return out


def _classify(b, dw, dbp, tol) -> str:
    c = _cosines(b, dw, dbp)
    if c["dw_size"] <= tol:
        return "epipolar_plane"
    db_zero = c["db_size"] <= tol
    if c["sin_b"] <= tol:
        return "line" if db_zero else "circular_cylinder"
    if c["cos_b"] <= tol:
        return "intersecting_planes" if db_zero or c["cos_db"] <= tol else "hyperbolic_paraboloid"
    if db_zero or c["cos_db"] <= tol:
        return "elliptic_cone"
    return "hyperboloid"


def classify_critical(b, delta_omega, delta_b, *, tol: float = _DEFAULT_TOL) -> str:
    """Which form of the hyperboloid of one sheet the critical surface takes (IJCV App. C).

    With ``δb_perp`` the component of ``δb`` perpendicular to ``b`` (the only
    part that matters) and angles between unit vectors compared with ``tol``:

    ========================  ==========================================  ===========
    form                      condition                                   IJCV
    ========================  ==========================================  ===========
    ``"epipolar_plane"``      ``δω = 0``: the plane ``(δb x b) . R = 0``  (75)
    ``"line"``                ``δω || b`` and ``δb_perp = 0``             (102)
    ``"circular_cylinder"``   ``δω || b``; axis parallel to ``b``          (100)-(102)
    ``"intersecting_planes"`` ``δω ⊥ b`` and ``δω ⊥ δb_perp``             (107)-(110)
    ``"hyperbolic_paraboloid"`` ``δω ⊥ b``                                (103)-(106)
    ``"elliptic_cone"``       ``δω ⊥ δb_perp`` (with ``δb . b = 0``)       (98)-(99)
    ``"hyperboloid"``         none of these: hyperboloid of one sheet     (75), App. B
    ========================  ==========================================  ===========

    Tested in this order, so each special case of a special case (cylinder
    within cones, planes within paraboloids) gets its own name.  An
    ``"epipolar_plane"`` is imaged as a single line in each image, a ``"line"``
    contains no points off the baseline: neither can carry a scene.

    Parameters
    ----------
    b : array_like, shape (3,)
        Baseline (right frame, any non-zero length).
    delta_omega : array_like, shape (3,)
        Change of rotation ``δω`` (right frame).
    delta_b : array_like, shape (3,)
        Change of baseline ``δb``.
    tol : float, default 1e-8
        A sine or cosine of an angle between the unit vectors below ``tol``
        counts as zero, as does a part of the direction of relative size
        below ``tol`` (``|δω|`` or ``|δb_perp| / |b|`` against the norm of
        the 6-vector ``(δb_perp / |b|, δω)``).

    Returns
    -------
    str
        One of :data:`CRITICAL_FORMS`.

    Raises
    ------
    ValueError
        Naming the argument: not a finite real 3-vector, ``b = 0``, both
        ``δω`` and ``δb_perp`` zero, or ``tol`` outside ``[0, 1)``.

    Notes
    -----
    Conventions: see the module docstring.  The quadric's own invariants (the
    signs and rank of its quadratic part ``sym(b δω^T) - (b . δω) I`` and
    its 4x4 matrix) agree with these conditions; the tests check that.

    References
    ----------
    IJCV Appendix C, (98)-(110), and its summary; Appendix B.

    Examples
    --------
    >>> b = [1.0, 0.0, 0.0]
    >>> classify_critical(b, [0.3, 0.5, 0.2], [0.0, 0.4, -0.1])
    'hyperboloid'
    >>> classify_critical(b, [0.0, 0.0, 1.0], [0.0, 0.0, 0.0])
    'intersecting_planes'
    >>> classify_critical(b, [2.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    'circular_cylinder'
    >>> classify_critical(b, [0.0, 0.0, 1.0], [5.0, 1.0, 1.0])
    'hyperbolic_paraboloid'
    >>> classify_critical(b, [1.0, 1.0, 0.0], [0.0, 0.0, 1.0])
    'elliptic_cone'
    >>> classify_critical(b, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0])
    Traceback (most recent call last):
        ...
    ValueError: delta_omega and delta_b must not both vanish (delta_b parallel to b does not count: it only rescales the baseline); got no direction in parameter space
    """
    b, dw, _db, dbp = _check_direction(b, delta_omega, delta_b)
    return _classify(b, dw, dbp, _tol(tol))


# ---------------------------------------------------------------------------
# the surface


@dataclasses.dataclass(frozen=True, eq=False, init=False)
class CriticalSurface:
    """The critical surface of a direction ``(δb, δω)`` at baseline ``b`` (IJCV (75)).

    Parameters
    ----------
    b : array_like, shape (3,)
        Baseline in the right frame (any non-zero length).
    delta_omega : array_like, shape (3,)
        Change of rotation ``δω``, right frame.
    delta_b : array_like, shape (3,)
        Change of baseline ``δb``; its component along ``b`` is irrelevant.

    Attributes
    ----------
    b, delta_omega, delta_b : ndarray, shape (3,)
        As given (read-only).
    ell : ndarray, shape (3,)
        ``l = b x δω + δb`` (IJCV (76)).
    L : ndarray, shape (3,)
        ``L = l x b`` (IJCV (76)); the normal of the tangent plane at the
        right projection centre (IJCV (97) at ``R = 0``).
    S : ndarray, shape (3,)
        ``(L x δω) x L`` (IJCV (86)): the second ruling through the right
        centre is ``R = k S`` (zero for the degenerate forms with one family
        of rulings or a singular point at the origin).
    A : ndarray, shape (3, 3)
        Symmetric quadratic part, ``f(R) = R^T A R + L . R``:
        ``A = (b δω^T + δω b^T) / 2 - (b . δω) I``.
    form : str
        :func:`classify_critical` with the default tolerance.

    Raises
    ------
    ValueError
        Naming the argument, as :func:`classify_critical`.

    Notes
    -----
    Conventions: ``R`` in the right frame, measured from the right centre;
    the left centre is at ``-b`` (IJCV (68)); ``f`` is linear in
    ``(δb, δω)``, so scaling the direction scales ``f`` and leaves the
    surface unchanged.  ``R = k b`` (the baseline and its extensions) lies on
    every critical surface.

    References
    ----------
    IJCV (75)-(76), (81)-(97); Appendix C.

    Examples
    --------
    >>> s = CriticalSurface([1.0, 0, 0], [0.3, 0.5, 0.2], [0.0, 0.4, -0.1])
    >>> s.form
    'hyperboloid'
    >>> print(np.round(s.evaluate([[0, 0, 0], [-1, 0, 0], [2.5, 0, 0]]), 12) + 0.0)
    [0. 0. 0.]
    >>> bool(abs(s.evaluate(3.0 * s.S)) < 1e-12)     # the second ruling (86)
    True
    """

    b: np.ndarray
    delta_omega: np.ndarray
    delta_b: np.ndarray

    def __init__(self, b, delta_omega, delta_b):
        b, dw, db, _ = _check_direction(b, delta_omega, delta_b)
        object.__setattr__(self, "b", _readonly(b))
        object.__setattr__(self, "delta_omega", _readonly(dw))
        object.__setattr__(self, "delta_b", _readonly(db))

    # -- derived vectors ----------------------------------------------------
    @property
    def ell(self) -> np.ndarray:
        """``l = b x δω + δb`` (IJCV (76))."""
        return np.cross(self.b, self.delta_omega) + self.delta_b

    @property
    def L(self) -> np.ndarray:
        """``L = l x b`` (IJCV (76)); also the linear coefficients of ``f``."""
        return np.cross(self.ell, self.b)

    @property
    def S(self) -> np.ndarray:
        """``S = (L x δω) x L`` (IJCV (86)), direction of the second ruling through ``R = 0``."""
        L = self.L
        return np.cross(np.cross(L, self.delta_omega), L)

    @property
    def A(self) -> np.ndarray:
        """Symmetric quadratic part ``(b δω^T + δω b^T) / 2 - (b . δω) I``."""
        b, w = self.b, self.delta_omega
        return 0.5 * (np.outer(b, w) + np.outer(w, b)) - (b @ w) * np.eye(3)

    @property
    def form(self) -> str:
        """The form (:func:`classify_critical` with the default tolerance)."""
        return self.classify()

    @property
    def direction(self) -> np.ndarray:
        """Unit 6-vector ``(δb_perp / |b|, δω)`` normalised: the critical direction, unit baseline."""
        nb = np.linalg.norm(self.b)
        bh = self.b / nb
        dbp = self.delta_b - (self.delta_b @ bh) * bh
        v = np.concatenate([dbp / nb, self.delta_omega])
        return v / np.linalg.norm(v)

    def classify(self, tol: float = _DEFAULT_TOL) -> str:
        """:func:`classify_critical` of this surface with tolerance ``tol``."""
        return classify_critical(self.b, self.delta_omega, self.delta_b, tol=tol)

    # -- evaluation ---------------------------------------------------------
    def evaluate(self, points) -> np.ndarray:
        """``f(R) = (R . b)(δω . R) - (b . δω)(R . R) + L . R`` (IJCV (75) = (82)).

        Parameters
        ----------
        points : array_like, shape (..., 3)
            Points ``R`` in the right frame.

        Returns
        -------
        ndarray, shape (...)
            Zero on the surface.  Equals ``alpha beta`` times the first-order
            change of the triple product of the point's ray pair
            (:func:`triple_product_derivatives`, IJCV (73)) for unit rays.

        Examples
        --------
        >>> s = CriticalSurface([1.0, 0, 0], [0, 0, 1.0], [0, 0.5, 0])
        >>> float(s.evaluate([0.0, 1.0, 1.0]))
        0.5
        """
        R = _points(points)
        b, w = self.b, self.delta_omega
        return ((R @ b) * (R @ w) - (b @ w) * np.einsum("...k,...k->...", R, R)
                + R @ self.L)

    def gradient(self, points) -> np.ndarray:
        """Surface normal ``N = (R . b) δω + (R . δω) b - 2 (b . δω) R + L`` (IJCV (97)).

        Parameters
        ----------
        points : array_like, shape (..., 3)

        Returns
        -------
        ndarray, shape (..., 3)
            The gradient of :meth:`evaluate`; ``L`` at the right centre.

        Examples
        --------
        >>> s = CriticalSurface([1.0, 0, 0], [0, 0, 1.0], [0, 0.5, 0])
        >>> print(s.gradient([0.0, 0.0, 0.0]) + 0.0, s.L + 0.0)
        [0.  0.  0.5] [0.  0.  0.5]
        """
        R = _points(points)
        b, w = self.b, self.delta_omega
        return ((R @ b)[..., None] * w + (R @ w)[..., None] * b
                - 2.0 * (b @ w) * R + self.L)

    def distance(self, points) -> np.ndarray:
        """First-order (Sampson) distance ``|f(R)| / |grad f(R)|`` from the surface.

        Exact to first order in the distance for points near the surface;
        infinite at a singular point (cone vertex, line of two planes) that
        is not on the surface, zero on it.

        Parameters
        ----------
        points : array_like, shape (..., 3)

        Returns
        -------
        ndarray, shape (...)
            Same length units as ``points``.

        Examples
        --------
        >>> s = CriticalSurface([1.0, 0, 0], [0, 0, 1.0], [0, 0, 0])   # planes z = 0, x = -1
        >>> print(np.round(s.distance([[3.0, 2.0, 0.001], [-1.002, 5.0, 3.0]]), 6))
        [0.001 0.002]
        """
        R = _points(points)
        f = np.abs(self.evaluate(R))
        g = np.linalg.norm(self.gradient(R), axis=-1)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(f == 0, 0.0, f / g)

    def project(self, directions) -> np.ndarray:
        """The other intersection of the surface with the ray ``t u`` from the right centre.

        The right centre lies on the surface, so a ray from it meets the
        quadric in exactly one more point, ``t = -(L . u) / (u^T A u)``: the
        surface seen from the right camera has no self-occlusion.

        Parameters
        ----------
        directions : array_like, shape (..., 3)
            Ray directions ``u`` (any non-zero length).

        Returns
        -------
        ndarray, shape (..., 3)
            ``t u`` (``t`` may be negative: behind the camera); NaN where the
            ray lies in the surface or touches it only at the centre.

        Examples
        --------
        >>> s = CriticalSurface([1.0, 0, 0], [0, 0, 1.0], [0, 0, 0])
        >>> print(s.project([1.0, 0.0, 1.0]) + 0.0)       # meets the plane x = -1 behind
        [-1.  0. -1.]
        """
        u = _points(directions, "directions")
        den = np.einsum("...i,ij,...j->...", u, self.A, u)
        num = -(u @ self.L)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(np.abs(den) > 1e-300, num / den, np.nan)
        t = np.where(np.isfinite(t) & (t != 0), t, np.nan)
        return t[..., None] * u

    def __repr__(self) -> str:
        f = lambda v: np.array2string(np.asarray(v), precision=4, suppress_small=True)  # noqa: E731
        return (f"CriticalSurface(form={self.form!r}, b={f(self.b)}, "
                f"delta_omega={f(self.delta_omega)}, delta_b={f(self.delta_b)})")


# ---------------------------------------------------------------------------
# the error along a direction


def triple_product_derivatives(rays, q, b, delta_b, delta_omega) -> np.ndarray:
    """First-order change of every triple product along ``(δb, δω)`` (IJCV (71)-(72)).

    ``d/dt [ (b + t δb) (l'_i + t δω x l'_i) r_i ]`` at ``t = 0``::

        (l'_i x r_i) . δb + (r_i x b) . (δω x l'_i)

    It vanishes for every ray pair exactly when every point lies on the
    critical surface of ``(δb, δω)`` (IJCV (72)-(75)); for a noise-free ray
    pair with unit rays it equals ``f(R_i) / (alpha_i beta_i)`` (IJCV (73)).

    Parameters
    ----------
    rays : RayPairs
        ``n`` ray pairs.
    q : array_like, shape (..., 4)
        Rotation (left -> right frame).
    b : array_like, shape (..., 3)
        Baseline (right frame).
    delta_b, delta_omega : array_like, shape (..., 3)
        The direction; all arguments broadcast.

    Returns
    -------
    ndarray, shape (..., n)

    Notes
    -----
    Conventions: ``δω`` in the right frame (IJCV (20)); the two terms are the
    IJCV vectors ``c_i . δb + d_i . δω`` with ``c_i = l'_i x r_i`` and
    ``d_i = l'_i x (r_i x b)`` of (26), the rows of the Jacobian of the
    iterative scheme.

    References
    ----------
    IJCV (26), (70)-(73).

    Examples
    --------
    >>> s = critical_scene(8, rng=1)
    >>> g = triple_product_derivatives(s.rays, s.q, s.b, s.surface.delta_b, s.surface.delta_omega)
    >>> bool(np.max(np.abs(g)) < 1e-12)
    True
    """
    rays = _as_rays(rays)
    b = quat._as_array(b, "b", 3, allow_complex=False)
    db = quat._as_array(delta_b, "delta_b", 3, allow_complex=False)
    dw = quat._as_array(delta_omega, "delta_omega", 3, allow_complex=False)
    lp = rotated_left(rays, quat._as_array(q, "q", 4, allow_complex=False))
    r = rays.right
    c = np.cross(lp, r)
    d = np.cross(lp, np.cross(r, b[..., None, :]))
    return np.sum(c * db[..., None, :], axis=-1) + np.sum(d * dw[..., None, :], axis=-1)


def perturb(q, b, delta_b, delta_omega, t):
    """Move ``(q, b)`` a distance ``t`` along ``(δb, δω)``: rotation by ``t δω``, baseline renormalised.

    ``q_t = exp(t δω / 2) q`` (the exact rotation by ``t |δω|`` about
    ``δω``, IJCV (45) with the exact incremental quaternion) and
    ``b_t = |b| (b + t δb) / |b + t δb|`` (IJCV (40)), so ``|b_t| = |b|``.

    Parameters
    ----------
    q : array_like, shape (4,)
        Rotation.
    b : array_like, shape (3,)
        Baseline.
    delta_b, delta_omega : array_like, shape (3,)
        Direction.
    t : float or array_like, shape (k,)
        Step lengths (any sign).

    Returns
    -------
    q_t : ndarray, shape (4,) or (k, 4)
    b_t : ndarray, shape (3,) or (k, 3)

    Raises
    ------
    ValueError
        Naming the argument for malformed input.

    References
    ----------
    IJCV (20), (40), (45), (70).

    Examples
    --------
    >>> qt, bt = perturb([1.0, 0, 0, 0], [1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [0.0, 0.1])
    >>> qt.shape, bt.shape, bool(np.allclose(np.linalg.norm(bt, axis=1), 1.0))
    ((2, 4), (2, 3), True)
    """
    q = quat._as_array(q, "q", 4, allow_complex=False)
    if q.shape != (4,):
        raise ValueError(f"q must have shape (4,), got shape {q.shape}")
    b = _vector(b, "b")
    if not np.any(b):
        raise ValueError("b must be a non-zero vector (the baseline)")
    db = _vector(delta_b, "delta_b")
    dw = _vector(delta_omega, "delta_omega")
    ta = np.asarray(t, dtype=float)
    if ta.ndim > 1 or not np.all(np.isfinite(ta)):
        raise ValueError(f"t must be a finite number or 1-d array, got shape {ta.shape}")
    tt = np.atleast_1d(ta)
    qt = quat.update(np.broadcast_to(quat.normalize(q), (tt.size, 4)), tt[:, None] * dw,
                     form="exact")
    bt = b + tt[:, None] * db
    bt = bt * (np.linalg.norm(b) / np.linalg.norm(bt, axis=1, keepdims=True))
    if ta.ndim == 0:
        return qt[0], bt[0]
    return qt, bt


def error_along(rays, q, b, delta_b, delta_omega, t, *, weights=None) -> np.ndarray:
    """Least-squares error ``E(t) = sum_i w_i [b_t l'_i(t) r_i]^2`` along a direction.

    Parameters
    ----------
    rays : RayPairs
        ``n`` ray pairs.
    q, b : array_like
        Starting rotation (4,) and baseline (3,), typically the solution.
    delta_b, delta_omega : array_like, shape (3,)
        Direction (moved along with :func:`perturb`).
    t : array_like, shape (k,)
        Step lengths.
    weights : array_like, shape (n,), optional
        Weights ``w_i`` (default 1).

    Returns
    -------
    ndarray, shape (k,)

    Notes
    -----
    Conventions: the triple products of :func:`relori.coplanarity.triple_products`
    (IJCV (12) with the weights held fixed).  At a noise-free solution
    ``E(t) ~ t^2`` for a generic direction and ``E(t) ~ t^4`` along the
    critical direction of a scene on its critical surface (IJCV section 12).

    References
    ----------
    IJCV (12), (70)-(72), section 12.

    Examples
    --------
    >>> s = critical_scene(20, rng=3)
    >>> t = np.array([1e-3, 2e-3])
    >>> E = error_along(s.rays, s.q, s.b, s.surface.delta_b, s.surface.delta_omega, t)
    >>> round(float(np.log2(E[1] / E[0])), 1)      # doubling t multiplies E by 2^4
    4.0
    """
    rays = _as_rays(rays)
    qt, bt = perturb(q, b, delta_b, delta_omega, np.atleast_1d(np.asarray(t, dtype=float)))
    e = triple_products(rays, qt, bt)
    if weights is None:
        w = np.ones(rays.n)
    else:
        w = np.asarray(weights, dtype=float)
        if w.shape != (rays.n,) or not np.all(np.isfinite(w)) or np.any(w < 0):
            raise ValueError(f"weights must be finite, >= 0 and of shape ({rays.n},)")
    return np.einsum("n,kn->k", w, e * e)


class CriticalFit(NamedTuple):
    """Flattest direction of the linearised problem at a solution, and its critical surface.

    Attributes
    ----------
    surface : CriticalSurface
        The critical surface of ``direction`` (through both centres); the
        scene points lie on it when ``singular_values[-1]`` is zero.
    direction : ndarray, shape (6,)
        Unit ``(δb / |b|, δω)`` (with ``b . δb = 0``) of the smallest
        singular value.
    singular_values : ndarray, shape (5,)
        Of the weighted Jacobian of the triple products with respect to the
        five independent directions, decreasing.
    condition : float
        ``(s_max / s_min)^2``: the condition number of the normal matrix
        ``J^T W J`` on the constraint ``b . δb = 0`` (inf when singular).
    rms_derivative : float
        RMS over the ray pairs of the first-order change of the weighted
        triple products along ``direction`` (``s_min / sqrt(n)``).
    """

    surface: CriticalSurface
    direction: np.ndarray
    singular_values: np.ndarray
    condition: float
    rms_derivative: float


def fit_critical_surface(rays, q, b, *, weights=None) -> CriticalFit:
    """The direction in which the error is flattest at ``(q, b)``, and its critical surface.

    The Jacobian of the triple products with respect to ``(δb, δω)`` has the
    rows ``(c_i, d_i)`` of IJCV (26); on the constraint ``b . δb = 0``
    (IJCV (32)) it has five columns.  Its smallest right singular vector is
    the direction along which the (weighted) triple products change least to
    first order; the critical surface of that direction is the one that the
    scene points are closest to in the least-squares sense of
    ``sum_i w_i (f(R_i) / (alpha_i beta_i))^2`` (IJCV (73)).  A scene lies on
    a critical surface exactly when the smallest singular value is zero.

    Parameters
    ----------
    rays : RayPairs
        ``n >= 5`` ray pairs.
    q : array_like, shape (4,)
        Rotation at the solution.
    b : array_like, shape (3,)
        Baseline at the solution (any non-zero length; directions are
        reported for unit length).
    weights : array_like, shape (n,), optional
        Weights ``w_i`` of the squared triple products (default 1).

    Returns
    -------
    CriticalFit

    Raises
    ------
    ValueError
        For fewer than 5 ray pairs or malformed arguments (named).

    Notes
    -----
    Conventions: unit-baseline coordinates ``(δb / |b|, δω)``, as the
    covariance of :mod:`relori.iterative`; with unit weights and a unit
    baseline, :attr:`CriticalFit.condition` is the condition number of the
    normal matrix of the IJCV scheme (34) on the constraint surface.  The
    sign of the direction is arbitrary.

    References
    ----------
    IJCV (26), (32)-(34), (72)-(75), section 12.

    Examples
    --------
    >>> s = critical_scene(30, "circular_cylinder", rng=2)
    >>> fit = fit_critical_surface(s.rays, s.q, s.b)
    >>> fit.surface.form, bool(fit.condition > 1e20)
    ('circular_cylinder', True)
    >>> bool(abs(abs(fit.direction @ s.direction) - 1) < 1e-8)
    True
    """
    rays = _as_rays(rays)
    if rays.n < 5:
        raise ValueError(f"rays must contain at least 5 ray pairs, got {rays.n}")
    q = quat._as_array(q, "q", 4, allow_complex=False)
    if q.shape != (4,):
        raise ValueError(f"q must have shape (4,), got shape {q.shape}")
    b = _vector(b, "b")
    nb = np.linalg.norm(b)
    if nb == 0:
        raise ValueError("b must be a non-zero vector (the baseline)")
    bh = b / nb
    if weights is None:
        sw = np.ones(rays.n)
    else:
        w = np.asarray(weights, dtype=float)
        if w.shape != (rays.n,) or not np.all(np.isfinite(w)) or np.any(w < 0):
            raise ValueError(f"weights must be finite, >= 0 and of shape ({rays.n},)")
        sw = np.sqrt(w)
    lp = rotated_left(rays, quat.normalize(q))
    r = rays.right
    c = np.cross(lp, r)                  # d t_i / d(δb), unit-baseline scale: |b| δb^
    d = np.cross(lp, np.cross(r, bh))    # d t_i / d(δω) for the unit baseline
    e1, e2 = _perp_basis(bh)
    J = sw[:, None] * np.column_stack([c @ e1, c @ e2, d])   # (n, 5), t_i for unit b
    _, s, Vt = np.linalg.svd(J, full_matrices=False)
    v = Vt[-1]
    direction = np.concatenate([v[0] * e1 + v[1] * e2, v[2:]])
    direction = direction / np.linalg.norm(direction)
    with np.errstate(divide="ignore"):
        cond = float((s[0] / s[-1]) ** 2) if s[-1] > 0 else np.inf
    surface = CriticalSurface(b, direction[3:], nb * direction[:3])
    return CriticalFit(surface, _readonly(direction), _readonly(s), cond,
                       float(s[-1] / np.sqrt(rays.n)))


def _perp_basis(bh):
    """Two orthonormal vectors perpendicular to the unit vector ``bh``."""
    a = np.eye(3)[int(np.argmin(np.abs(bh)))]
    e1 = np.cross(bh, a)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(bh, e1)


# ---------------------------------------------------------------------------
# scenes


@dataclasses.dataclass(frozen=True, eq=False)
class CriticalScene(Scene):
    """A :class:`~relori.rays.Scene` whose points lie on or near a critical surface.

    All attributes of :class:`~relori.rays.Scene` (``rays``, ``rays_true``,
    ``q``, ``b``, ``R``, ``d``, ``points_left``, ``points_right``,
    ``left_px``, ``right_px``, ``K``, ``noise_px``, ``seed``), and:

    Attributes
    ----------
    surface : CriticalSurface
        The critical surface (``b`` equal to the scene's baseline).
    kind : str
        ``"critical"`` (:func:`critical_scene`), ``"valley"``
        (:func:`valley_scene`) or ``"plane_pair"`` (:func:`plane_pair_scene`).
    offset : float
        The requested relative distance from the surface (``"plane_pair"``:
        the largest ``|offsets|``).
    offsets : ndarray, shape (n,)
        Signed relative displacement of each point along the surface normal
        (``+offset`` or ``-offset``, random signs); zero for points on it
        (``"plane_pair"``: the first-order relative distances).
    parameters : dict
        The generator's geometric settings (form, rig, valley width and
        height ...), for the record.

    Notes
    -----
    Conventions: as :class:`~relori.rays.Scene`; the surface is in the right
    frame.  ``relative_distance`` and ``direction`` are computed properties.

    References
    ----------
    IJCV (68), (75), section 12.

    Examples
    --------
    >>> s = critical_scene(6, "elliptic_cone", rng=0)
    >>> s.surface.form, s.n, bool(np.max(s.relative_distance) < 1e-12)
    ('elliptic_cone', 6, True)
    """

    surface: CriticalSurface
    kind: str
    offset: float
    offsets: np.ndarray
    parameters: dict

    @property
    def direction(self) -> np.ndarray:
        """Unit critical direction ``(δb / |b|, δω)`` of :attr:`surface` (sign arbitrary)."""
        return self.surface.direction

    @property
    def relative_distance(self) -> np.ndarray:
        """First-order distance of each true point from the surface over its distance from the right centre."""
        P = self.points_right
        return self.surface.distance(P) / np.linalg.norm(P, axis=1)


def _check_n(n):
    if not isinstance(n, numbers.Integral) or isinstance(n, bool) or n < 1:
        raise ValueError(f"n must be an int >= 1, got {n!r}")
    return int(n)


def _nonneg(x, name):
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number >= 0, got {x!r}") from None
    if not np.isfinite(v) or v < 0:
        raise ValueError(f"{name} must be finite and >= 0, got {x!r}")
    return v


def _positive(x, name):
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive number, got {x!r}") from None
    if not np.isfinite(v) or v <= 0:
        raise ValueError(f"{name} must be finite and > 0, got {x!r}")
    return v


def _seed_of(rng):
    return int(rng) if isinstance(rng, numbers.Integral) and not isinstance(rng, bool) else None


def _baseline_direction(baseline, gen) -> np.ndarray:
    if isinstance(baseline, str):
        if baseline == "lateral":
            phi = gen.uniform(0.0, 2 * np.pi)
            return np.array([np.cos(phi), np.sin(phi), 0.0])
        if baseline == "forward":
            return np.array([0.0, 0.0, 1.0])
        if baseline == "random":
            u = gen.standard_normal(3)
            return u / np.linalg.norm(u)
        raise ValueError(
            f"baseline must be 'lateral', 'forward', 'random' or a 3-vector, got {baseline!r}")
    u = _vector(baseline, "baseline")
    nu = np.linalg.norm(u)
    if nu == 0:
        raise ValueError("baseline must be a non-zero 3-vector")
    return u / nu


def _rig(baseline, B, z_lo, z_hi, max_tilt, max_roll, gen):
    """``(q, R, b)`` of the rig of :func:`relori.rays.synthetic_scene` with the baseline direction given."""
    u = _baseline_direction(baseline, gen)
    c_r = B * u
    target = np.array([0.0, 0.0, 0.5 * (z_lo + z_hi)])
    axis_l = target - c_r
    if np.linalg.norm(axis_l) == 0:
        raise ValueError("baseline puts the right centre at the aim point; shorten baseline_length")
    axis_l /= np.linalg.norm(axis_l)
    tilt_dir = np.cross(axis_l, gen.standard_normal(3))
    axis_l = quat.rotate(quat.from_axis_angle(tilt_dir, gen.uniform(0.0, max_tilt)), axis_l)
    q0 = _rotation_taking(axis_l, np.array([0.0, 0.0, 1.0]))
    q = quat.multiply(quat.from_axis_angle([0.0, 0.0, 1.0], gen.uniform(-max_roll, max_roll)), q0)
    q = quat.canonical(quat.normalize(q))
    R = quat.to_matrix(q)
    return q, R, R @ c_r


def _anchor(R, b, Kinv, width, height, z_lo, z_hi, gen):
    """Mid-depth point (right frame) on the ray of a uniform pixel of the central half of the
    left image, or None when it is within 2 degrees of the baseline line seen from the right centre."""
    pc = np.array([gen.uniform(0.25, 0.75) * width, gen.uniform(0.25, 0.75) * height, 1.0])
    P0 = R @ (0.5 * (z_lo + z_hi) * (Kinv @ pc)) - b
    if np.linalg.norm(np.cross(P0, b)) < np.sin(np.deg2rad(2.0)) * np.linalg.norm(P0) * np.linalg.norm(b):
        return None
    return P0


def _surface_through(form, b, P0, gen):
    """Random (δω, δb) of the given form whose critical surface passes through P0 (or None).

    ``f(P0) = F1 . δω + F2 . δb`` with ``F1 = (P0 . b) P0 - |P0|^2 b + |b|^2 P0
    - (b . P0) b`` and ``F2 = b x P0`` (IJCV (75)); ``δω`` is drawn first, then
    ``δb`` (perpendicular to ``b``) on the line of solutions of ``f(P0) = 0``
    in that plane -- or, for the cone and the planes, where ``δb`` must be
    parallel to ``b x δω``, its length is solved for.
    """
    nb = np.linalg.norm(b)
    bh = b / nb
    e1, e2 = _perp_basis(bh)
    if form in ("hyperboloid", "elliptic_cone"):
        dw = gen.standard_normal(3)
        dw /= np.linalg.norm(dw)
        if not 0.15 < abs(bh @ dw) < 0.85:
            return None
    elif form == "circular_cylinder":
        dw = bh * (1.0 if gen.uniform() < 0.5 else -1.0)
    else:  # hyperbolic_paraboloid, intersecting_planes: δω ⊥ b
        a = gen.uniform(0, 2 * np.pi)
        dw = np.cos(a) * e1 + np.sin(a) * e2
    F1 = (P0 @ b) * P0 - (P0 @ P0) * b + (b @ b) * P0 - (b @ P0) * b
    F2 = np.cross(b, P0)                       # perpendicular to b
    nF2 = np.linalg.norm(F2)
    if nF2 < 1e-9 * nb * np.linalg.norm(P0):
        return None                            # P0 on the baseline line
    rhs = -(F1 @ dw)
    if form == "intersecting_planes":
        # f = (δω^ . R) [ |δω| (R . b + |b|^2) + m |b| ] for δb = m b^ x δω^ (IJCV (109)):
        # the second plane R . b^ = -|b| - m / |δω| goes through P0
        e = np.cross(bh, dw)
        e /= np.linalg.norm(e)
        db = -np.linalg.norm(dw) * (P0 @ bh + nb) * e
    elif form == "elliptic_cone":
        e = np.cross(bh, dw)
        e /= np.linalg.norm(e)
        den = F2 @ e
        if abs(den) < 1e-3 * nF2:
            return None
        db = (rhs / den) * e
    else:
        x0 = rhs * F2 / nF2**2                 # particular solution, in the plane ⊥ b
        w = np.cross(bh, F2) / nF2             # F2 . w = 0
        db = x0 + nb * gen.standard_normal() * w
    scale = np.hypot(np.linalg.norm(dw), np.linalg.norm(db) / nb)
    dw, db = dw / scale, db / scale
    if _classify(b, dw, db, 1e-6) != form:
        return None
    if form in ("hyperboloid", "hyperbolic_paraboloid"):
        ndb = np.linalg.norm(db)
        if ndb < 0.05 * nb * np.linalg.norm(dw) or abs(db @ dw) < 0.15 * ndb * np.linalg.norm(dw):
            return None                        # too close to a cone / to two planes
    return CriticalSurface(b, dw, db)


def _visible(P_r, R, b, K, width, height, z_lo, z_hi):
    """Mask of right-frame points in front of and inside both images, left depth in range."""
    P_l = (P_r + b) @ R  # R^T (P_r + b)
    ok = np.all(np.isfinite(P_r), axis=1) & (P_r[:, 2] > 1e-9) & (P_l[:, 2] > 1e-9)
    ok &= (P_l[:, 2] >= z_lo) & (P_l[:, 2] <= z_hi)
    for P in (P_l, P_r):
        with np.errstate(divide="ignore", invalid="ignore"):
            h = P @ K.T
            uv = h[:, :2] / h[:, 2:3]
        ok &= (uv[:, 0] >= 0) & (uv[:, 0] <= width) & (uv[:, 1] >= 0) & (uv[:, 1] <= height)
    return ok


def _finish(kind, surface, P_r, signs, offset, q, b, K, noise_px, gen, seed, parameters):
    R = quat.to_matrix(q)
    P_l = (P_r + b) @ R
    left_px, right_px, rays_true, rays = _observe(P_l, P_r, K, noise_px, gen)
    return CriticalScene(
        rays=rays, rays_true=rays_true, q=_readonly(q), b=_readonly(b), R=_readonly(R),
        d=_readonly(quat.multiply(quat.pure(b), q)), points_left=_readonly(P_l),
        points_right=_readonly(P_r), left_px=_readonly(left_px), right_px=_readonly(right_px),
        K=_readonly(K), noise_px=noise_px, seed=seed, surface=surface, kind=kind,
        offset=offset, offsets=_readonly(signs * offset), parameters=dict(parameters),
    )


def _displace(P, normal, signs, offset):
    """``P + s offset |P| n^`` with the unit normal (rows); unchanged where the normal vanishes."""
    if offset == 0:
        return P
    nn = np.linalg.norm(normal, axis=1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        nh = np.where(nn > 0, normal / nn, 0.0)
    return P + (signs * offset * np.linalg.norm(P, axis=1))[:, None] * nh


def critical_scene(
    n: int,
    form: str = "hyperboloid",
    *,
    rng=None,
    offset: float = 0.0,
    noise_px: float = 0.0,
    focal_px: float = 800.0,
    image_size=(640, 480),
    depth_range=(4.0, 8.0),
    baseline_length: float = 1.0,
    baseline=None,
    max_roll: float = np.pi,
    max_tilt: float = np.deg2rad(5.0),
    max_surfaces: int = 200,
    max_batches: int = 200,
) -> CriticalScene:
    """Random two-camera scene whose points lie on (or near) a critical surface of a given form.

    Construction (all draws from ``rng``):

    1. The rig of :func:`relori.rays.synthetic_scene`: the left camera at
       the origin of its frame looking along ``+z``; the right centre at
       ``baseline_length * u`` with ``u`` per ``baseline``; the right camera
       aimed at the middle of the depth range on the left optical axis,
       tilted up to ``max_tilt`` and rolled up to ``max_roll``.
    2. An anchor point ``P0``: at the middle of the depth range on the ray
       of a uniform pixel of the central half of the left image (at least 2
       degrees off the baseline line, as seen from the right centre).  A
       random critical direction ``(δb, δω)`` of the requested ``form`` (the
       conditions of :func:`classify_critical`, all free angles random and
       kept away from further degeneracy) whose surface passes through
       ``P0``: ``f(P0) = 0`` is linear in the direction, so it fixes ``δb``
       on a line (or its length); scaled to a unit ``(δb / |b|, δω)``.
    3. Points: a uniform pixel of the right image defines a ray from the
       right centre, which meets the surface in exactly one more point
       (:meth:`CriticalSurface.project`); with ``offset > 0`` that point is
       moved along the surface normal by ``+-offset`` times its distance from
       the right centre (random sign).  Kept if it is in front of both
       cameras, inside both images and at a left-camera depth within
       ``depth_range``.  If fewer than 1% of the candidate rays give a
       point, a new surface is drawn (up to ``max_surfaces``).
    4. Pixel noise of standard deviation ``noise_px`` as in
       :func:`relori.rays.synthetic_scene`.

    The same ``rng`` with a different ``offset`` gives the same rig and
    surface and (for small offsets) the same points, only moved.

    Parameters
    ----------
    n : int
        Number of points (>= 1).
    form : str, default "hyperboloid"
        One of :data:`SCENE_FORMS`: ``"hyperboloid"``, ``"elliptic_cone"``,
        ``"circular_cylinder"``, ``"hyperbolic_paraboloid"``,
        ``"intersecting_planes"`` (the points are on the plane perpendicular
        to the baseline; the other plane passes through both centres).
    rng : None, int, SeedSequence or numpy.random.Generator
        Source of randomness; same seed, same scene.
    offset : float, default 0.0
        Relative distance from the surface (>= 0).
    noise_px : float, default 0.0
        Pixel noise standard deviation (>= 0).
    focal_px : float, default 800.0
        Principal distance of both cameras, pixels.
    image_size : (int, int), default (640, 480)
        ``(width, height)`` of both images.
    depth_range : (float, float), default (4.0, 8.0)
        Left-camera depths allowed; the aim point is at their mean.
    baseline_length : float, default 1.0
        ``|b|`` (> 0).
    baseline : {"lateral", "forward", "random"} or array_like (3,), optional
        Direction of the right centre in the left frame: uniform in the left
        image plane (stereo, aerial strips), along the left optical axis, uniform
        on the sphere (as ``synthetic_scene``), or the given vector.  Default
        ``"lateral"``, except ``"forward"`` for ``"intersecting_planes"``: the
        visible plane is perpendicular to the baseline, so with a lateral
        baseline it is seen very obliquely (or edge-on, when it passes near
        the left centre); with a forward baseline it is a frontal wall ahead
        of both cameras.
    max_roll, max_tilt : float
        Radians, as in :func:`relori.rays.synthetic_scene`.
    max_surfaces : int, default 200
        Surfaces tried before giving up.
    max_batches : int, default 200
        Rejection-sampling batches per surface before giving up.

    Returns
    -------
    CriticalScene
        Rays, ground truth, the surface and the offsets.

    Raises
    ------
    ValueError
        Naming the argument for invalid input, or if no surface of this
        form through an anchor point is visible in both images.

    Notes
    -----
    Conventions: IJCV (68) with ``P = points_right``; all points have
    ``alpha, beta > 0`` and ``z > 0`` in both cameras.  Occlusion is not
    modelled (the surface never occludes itself as seen from the right
    centre).

    References
    ----------
    IJCV (68), (75)-(76), section 12, Appendices B-C.

    Examples
    --------
    >>> s = critical_scene(10, "hyperbolic_paraboloid", rng=4)
    >>> s.surface.form, s.rays.n
    ('hyperbolic_paraboloid', 10)
    >>> bool(np.max(np.abs(s.surface.evaluate(s.points_right))) < 1e-12)
    True
    >>> near = critical_scene(10, "hyperbolic_paraboloid", rng=4, offset=1e-3)
    >>> bool(np.allclose(near.relative_distance, 1e-3, rtol=0.01))
    True
    """
    n = _check_n(n)
    if not isinstance(form, str) or form not in SCENE_FORMS:
        extra = (" (no scene can lie on an epipolar plane or only on the baseline)"
                 if form in CRITICAL_FORMS else "")
        raise ValueError(f"form must be one of {SCENE_FORMS}, got {form!r}{extra}")
    offset = _nonneg(offset, "offset")
    noise_px = _nonneg(noise_px, "noise_px")
    K = camera_matrix(focal_px, image_size)
    width, height = float(image_size[0]), float(image_size[1])
    z_lo, z_hi = _check_depth_range(depth_range)
    B = _positive(baseline_length, "baseline_length")
    max_roll = _nonneg(max_roll, "max_roll")
    max_tilt = _nonneg(max_tilt, "max_tilt")
    for name, v in (("max_surfaces", max_surfaces), ("max_batches", max_batches)):
        if not isinstance(v, numbers.Integral) or isinstance(v, bool) or v < 1:
            raise ValueError(f"{name} must be an int >= 1, got {v!r}")
    if baseline is None:
        baseline = "forward" if form == "intersecting_planes" else "lateral"
    seed = _seed_of(rng)
    gen = quat.as_generator(rng)

    # 1. the rig (as synthetic_scene)
    q, R, b = _rig(baseline, B, z_lo, z_hi, max_tilt, max_roll, gen)

    Kinv = np.linalg.inv(K)
    batch = max(4 * n, 512)
    for _ in range(max_surfaces):
        # 2. a surface of this form through an anchor point: mid-depth on the ray of a
        # random pixel of the central half of the left image (kept off the baseline line)
        P0 = _anchor(R, b, Kinv, width, height, z_lo, z_hi, gen)
        if P0 is None:
            continue
        surface = _surface_through(form, b, P0, gen)
        if surface is None:
            continue
        # 3. rejection sampling along right rays
        kept, signs_kept, n_kept, tried = [], [], 0, 0
        for _b in range(max_batches):
            pix = np.column_stack([gen.uniform(0.0, width, batch), gen.uniform(0.0, height, batch)])
            sg = np.where(gen.uniform(size=batch) < 0.5, -1.0, 1.0)
            dirs = np.column_stack([pix, np.ones(batch)]) @ Kinv.T
            P = surface.project(dirs)
            P = _displace(P, surface.gradient(np.nan_to_num(P)), sg, offset)
            ok = _visible(P, R, b, K, width, height, z_lo, z_hi)
            tried += batch
            if np.any(ok):
                kept.append(P[ok])
                signs_kept.append(sg[ok])
                n_kept += int(np.count_nonzero(ok))
            if n_kept >= n:
                break
            if n_kept < 0.01 * tried:  # this surface is hardly visible: draw another
                break
        if n_kept >= n:
            P_r = np.concatenate(kept)[:n]
            signs = np.concatenate(signs_kept)[:n]
            params = dict(form=form, baseline=baseline if isinstance(baseline, str) else "given",
                          focal_px=float(focal_px), image_size=(width, height),
                          depth_range=(z_lo, z_hi), baseline_length=B, anchor=P0.tolist())
            return _finish("critical", surface, P_r, signs, offset, q, b, K, noise_px, gen, seed,
                           params)
    raise ValueError(
        f"could not place {n} points on a visible {form} through an anchor point after "
        f"{max_surfaces} surfaces; try another baseline direction or depth_range")


def valley_scene(
    n: int,
    *,
    rng=None,
    height: float = 2.5,
    width: float | None = None,
    offset: float = 0.0,
    noise_px: float = 0.0,
    focal_px: float = 320.0,
    image_size=(640, 480),
    baseline_length: float = 1.0,
    max_tilt: float = np.deg2rad(1.0),
    max_batches: int = 200,
) -> CriticalScene:
    """Aerial stereo pair over a U-shaped valley, the textbook near-critical case (IJCV section 12).

    "Aerial photography of a roughly U-shaped valley taken along a flight
    line parallel to the axis of the valley from a height above the valley
    floor approximately equal to the width of the valley": the valley is
    modelled as the lower half of a circular cylinder of diameter ``width``
    whose axis is parallel to the flight line; the cameras fly at ``height``
    above its floor, looking straight down (up to ``max_tilt``).  When
    ``width == height`` the flight line -- the baseline -- lies on the
    cylinder, which is then exactly a critical circular cylinder
    (IJCV (100)-(102)); otherwise the valley is that far from it.

    Frame (the right camera's, which is also the "world"): ``x`` across the
    valley (image ``u``, the wider side), ``y`` along the flight line (image
    ``v``), ``z`` down.  The right exposure is taken ``baseline_length``
    after the left one, so the left centre is at ``-b = (0, -B, 0)`` and the
    valley is ``x^2 + (z - c)^2 = (width/2)^2``, ``z >= c``, with
    ``c = height - width/2`` (the depth of its rim and axis).

    Points: uniform pixels of the right image, each ray meeting the valley
    once (its far, lower-half intersection); with ``offset > 0`` moved along
    the cylinder's radial normal by ``+-offset`` times the distance from the
    right centre (terrain roughness); kept if visible in both images.

    Parameters
    ----------
    n : int
        Number of points (>= 1).
    rng : None, int, SeedSequence or numpy.random.Generator
        Source of randomness (left camera attitude, points, signs, noise).
    height : float, default 2.5
        Flying height above the valley floor (> 0), baseline units.
    width : float, optional
        Width of the valley at its rim (> 0); default ``height`` (critical).
    offset : float, default 0.0
        Relative roughness (>= 0), see above.
    noise_px : float, default 0.0
        Pixel noise standard deviation (>= 0).
    focal_px : float, default 320.0
        Principal distance in pixels: a wide-angle survey camera, 90 degrees
        across the valley on the 640-pixel side, so the rims are in view.
    image_size : (int, int), default (640, 480)
        ``(width, height)`` of the images.
    baseline_length : float, default 1.0
        Air base ``B`` (> 0); at the default height, with this camera, about
        60% forward overlap on the valley floor.
    max_tilt : float, default 1 degree
        Largest attitude difference of the left camera (random axis), radians.
    max_batches : int, default 200
        Rejection-sampling batches before giving up.

    Returns
    -------
    CriticalScene
        ``surface`` is the critical cylinder through the flight line and
        tangent to the valley floor (diameter ``height``): ``δω`` along the
        flight line and ``δb = height`` across it, normalised -- a roll about
        the flight line traded against a sideways shift of the base.  The
        points lie on it when ``width == height``; ``relative_distance``
        shows how far they are from it otherwise.  ``surface.form`` is
        ``"circular_cylinder"``.

    Raises
    ------
    ValueError
        Naming the argument for invalid input, or if too few points are
        visible in both images.

    Notes
    -----
    Conventions: IJCV (68); ``q`` rotates left-camera vectors into the right
    (world) frame.  Critical-ness does not depend on ``q`` (IJCV (72) involves
    only the rotated left rays), so the small attitude difference only makes
    the instance less special.

    References
    ----------
    IJCV section 12 (the U-shaped valley), (100)-(102), Appendix C.

    Examples
    --------
    >>> s = valley_scene(12, rng=0)
    >>> s.surface.form, bool(np.max(s.relative_distance) < 1e-12)
    ('circular_cylinder', True)
    >>> wide = valley_scene(12, rng=0, width=3.5)
    >>> bool(np.median(wide.relative_distance) > 1e-3)
    True
    """
    n = _check_n(n)
    H = _positive(height, "height")
    W = H if width is None else _positive(width, "width")
    offset = _nonneg(offset, "offset")
    noise_px = _nonneg(noise_px, "noise_px")
    K = camera_matrix(focal_px, image_size)
    wpx, hpx = float(image_size[0]), float(image_size[1])
    B = _positive(baseline_length, "baseline_length")
    max_tilt = _nonneg(max_tilt, "max_tilt")
    if not isinstance(max_batches, numbers.Integral) or isinstance(max_batches, bool) or max_batches < 1:
        raise ValueError(f"max_batches must be an int >= 1, got {max_batches!r}")
    seed = _seed_of(rng)
    gen = quat.as_generator(rng)

    axis = gen.standard_normal(3)
    q = quat.canonical(quat.from_axis_angle(axis, gen.uniform(0.0, max_tilt)))
    R = quat.to_matrix(q)
    b = np.array([0.0, B, 0.0])
    rho = 0.5 * W
    c = H - rho
    # the critical cylinder through the flight line, tangent to the floor: δω = y^, δb = H x^
    dw = np.array([0.0, 1.0, 0.0])
    db = np.array([H, 0.0, 0.0])
    s = np.hypot(1.0, H / B)
    surface = CriticalSurface(b, dw / s, db / s)

    Kinv = np.linalg.inv(K)
    batch = max(4 * n, 512)
    kept, signs_kept, n_kept = [], [], 0
    for _ in range(max_batches):
        pix = np.column_stack([gen.uniform(0.0, wpx, batch), gen.uniform(0.0, hpx, batch)])
        sg = np.where(gen.uniform(size=batch) < 0.5, -1.0, 1.0)
        u = np.column_stack([pix, np.ones(batch)]) @ Kinv.T
        a2 = u[:, 0] ** 2 + u[:, 2] ** 2
        disc = (c * u[:, 2]) ** 2 - a2 * (c * c - rho * rho)
        with np.errstate(invalid="ignore"):
            t = (c * u[:, 2] + np.sqrt(disc)) / a2        # the far intersection
        P = t[:, None] * u
        with np.errstate(invalid="ignore"):
            ok0 = (disc >= 0) & (t > 0) & (P[:, 2] >= c)
        P = np.where(ok0[:, None], P, np.nan)
        normal = np.column_stack([P[:, 0], np.zeros(batch), P[:, 2] - c])
        P = _displace(P, np.nan_to_num(normal), sg, offset)
        ok = ok0 & _visible(P, R, b, K, wpx, hpx, 1e-9, np.inf)
        if np.any(ok):
            kept.append(P[ok])
            signs_kept.append(sg[ok])
            n_kept += int(np.count_nonzero(ok))
        if n_kept >= n:
            break
    else:
        raise ValueError(
            f"could only place {n_kept} of {n} valley points in both images after {max_batches} "
            "batches; reduce baseline_length or widen the field of view (focal_px)")
    P_r = np.concatenate(kept)[:n]
    signs = np.concatenate(signs_kept)[:n]
    params = dict(height=H, width=W, rim_depth=c, focal_px=float(focal_px),
                  image_size=(wpx, hpx), baseline_length=B, max_tilt=max_tilt)
    return _finish("valley", surface, P_r, signs, offset, q, b, K, noise_px, gen, seed, params)


def plane_pair_scene(
    n: int,
    *,
    rng=None,
    critical: bool = True,
    fraction: float = 0.5,
    noise_px: float = 0.0,
    focal_px: float = 800.0,
    image_size=(640, 480),
    depth_range=(4.0, 8.0),
    baseline_length: float = 1.0,
    baseline=None,
    min_angle: float = np.deg2rad(30.0),
    max_roll: float = np.pi,
    max_tilt: float = np.deg2rad(5.0),
    max_batches: int = 200,
) -> CriticalScene:
    """Random two-camera scene whose points lie on two planes through a common line.

    Construction (all draws from ``rng``):

    1. The rig and the anchor point ``P0`` of :func:`critical_scene`.
    2. Two planes through ``P0``:

       * ``critical=True``: the degenerate critical surface of IJCV
         (107)-(110), the plane through ``P0`` perpendicular to the baseline
         and the plane through both projection centres and ``P0`` (``δω`` along
         ``b x P0``, ``δb`` along ``b x δω``, :func:`classify_critical` gives
         ``"intersecting_planes"``): the points lie on a critical surface.
       * ``critical=False``: a uniform direction of the common line through
         ``P0``, and the two planes through it at a uniform angle in
         ``[min_angle, pi - min_angle]`` and a uniform orientation about it: the
         generic union of two planes, a degenerate quadric that in general
         misses the projection centres and so is not critical (the planes'
         homographies determine the pose).  ``surface`` is then the critical
         surface of the flattest direction at the true pose
         (:func:`fit_critical_surface` on the noise-free rays), and ``offsets``
         the points' relative distances from it.

    3. Points: ``round(fraction * n)`` on the second plane and the rest on the
       first.  A plane not through the right centre: the ray of a uniform
       pixel of the right image meets it once.  The plane through both
       centres (``critical=True``): a uniform direction in it from the right
       centre and a uniform left-camera depth in ``depth_range``.  Kept if in
       front of and inside both images at a left-camera depth within
       ``depth_range``.
    4. Pixel noise of standard deviation ``noise_px`` as in
       :func:`relori.rays.synthetic_scene`.

    Parameters
    ----------
    n : int
        Number of points (>= 5).
    rng : None, int, SeedSequence or numpy.random.Generator
        Source of randomness; same seed, same scene.
    critical : bool, default True
        The critical pair of planes, or a random pair (see above).
    fraction : float, default 0.5
        Share of the points on the second plane, in ``[0, 1]``.
    noise_px : float, default 0.0
        Pixel noise standard deviation (>= 0).
    focal_px, image_size, depth_range, baseline_length, max_roll, max_tilt
        As in :func:`critical_scene`.
    baseline : {"lateral", "forward", "random"} or array_like (3,), optional
        As in :func:`critical_scene`; default ``"forward"`` when ``critical``
        (the plane perpendicular to the baseline is then a frontal wall, and
        the plane through both centres is seen edge-on: its points lie on one
        line through the epipole in each image), ``"random"`` otherwise.
    min_angle : float, default 30 degrees
        Smallest angle between the planes when ``critical=False`` (radians,
        in ``(0, pi/2]``).
    max_batches : int, default 200
        Rejection-sampling batches per plane before giving up.

    Returns
    -------
    CriticalScene
        ``kind`` is ``"plane_pair"``; ``parameters`` holds the planes' unit
        normals and offsets (``normal . P = offset``, right frame) and which
        plane each point is on (``plane``: 0 or 1).

    Raises
    ------
    ValueError
        Naming the argument for invalid input, or if too few points of a
        plane are visible in both images.

    Notes
    -----
    Conventions: as :func:`critical_scene` (right frame, IJCV (68)).  With
    ``critical=True`` and no noise the Jacobian of the coplanarity errors at
    the true pose is singular (the fourth-order flatness of IJCV section 12);
    with noise the least-squares pose sits in a flat, bent valley and its
    covariance understates the uncertainty (``tests/relori/test_near_critical_planes.py``).

    References
    ----------
    IJCV (68), (75), section 12, Appendix C (107)-(110).

    Examples
    --------
    >>> s = plane_pair_scene(40, rng=1)
    >>> s.surface.form, s.n, bool(np.max(np.abs(s.relative_distance)) < 1e-9)
    ('intersecting_planes', 40, True)
    >>> g = plane_pair_scene(40, rng=1, critical=False)
    >>> bool(np.median(np.abs(g.relative_distance)) > 1e-3)
    True
    """
    if not isinstance(n, numbers.Integral) or isinstance(n, bool) or n < 5:
        raise ValueError(f"n must be an int >= 5, got {n!r}")
    n = int(n)
    if not isinstance(critical, (bool, np.bool_)):
        raise ValueError(f"critical must be True or False, got {critical!r}")
    fraction = _nonneg(fraction, "fraction")
    if fraction > 1:
        raise ValueError(f"fraction must be in [0, 1], got {fraction!r}")
    noise_px = _nonneg(noise_px, "noise_px")
    K = camera_matrix(focal_px, image_size)
    width, height = float(image_size[0]), float(image_size[1])
    z_lo, z_hi = _check_depth_range(depth_range)
    B = _positive(baseline_length, "baseline_length")
    min_angle = _positive(min_angle, "min_angle")
    if min_angle > np.pi / 2:
        raise ValueError(f"min_angle must be in (0, pi/2], got {min_angle!r}")
    max_roll = _nonneg(max_roll, "max_roll")
    max_tilt = _nonneg(max_tilt, "max_tilt")
    if not isinstance(max_batches, numbers.Integral) or isinstance(max_batches, bool) or max_batches < 1:
        raise ValueError(f"max_batches must be an int >= 1, got {max_batches!r}")
    if baseline is None:
        baseline = "forward" if critical else "random"
    seed = _seed_of(rng)
    gen = quat.as_generator(rng)

    q, R, b = _rig(baseline, B, z_lo, z_hi, max_tilt, max_roll, gen)
    Kinv = np.linalg.inv(K)
    for _ in range(max_batches):
        P0 = _anchor(R, b, Kinv, width, height, z_lo, z_hi, gen)
        if P0 is not None:
            break
    else:
        raise ValueError("no anchor point off the baseline line; try another baseline direction")
    bh = b / B
    if critical:
        dw = np.cross(bh, P0)
        dw /= np.linalg.norm(dw)
        e = np.cross(bh, dw)
        db = -(P0 @ bh + B) * e
        scale = np.hypot(1.0, np.linalg.norm(db) / B)
        surface = CriticalSurface(b, dw / scale, db / scale)
        normals = np.array([bh, dw])                 # the second plane passes through R = 0
    else:
        d = gen.standard_normal(3)
        d /= np.linalg.norm(d)
        a, c = _perp_basis(d)
        th = gen.uniform(0.0, np.pi)
        phi = gen.uniform(min_angle, np.pi - min_angle)
        normals = np.array([np.cos(th) * a + np.sin(th) * c,
                            np.cos(th + phi) * a + np.sin(th + phi) * c])
    offsets = normals @ P0
    counts = (n - int(round(fraction * n)), int(round(fraction * n)))
    batch = max(4 * n, 512)
    ez = R[:, 2]                                      # the left optical axis, right frame
    kept = []
    for k, (nk, ok_n) in enumerate(zip(normals, counts)):
        got, m = [], 0
        for _b in range(max_batches):
            if m >= ok_n:
                break
            if critical and k == 1:                   # in the plane through both centres
                al = gen.uniform(0.0, 2 * np.pi, batch)
                u2 = np.cross(dw, bh)
                dirs = np.cos(al)[:, None] * bh + np.sin(al)[:, None] * u2
                zl = gen.uniform(z_lo, z_hi, batch)
                with np.errstate(divide="ignore", invalid="ignore"):
                    lam = (zl - ez @ b) / (dirs @ ez)
            else:
                pix = np.column_stack([gen.uniform(0.0, width, batch), gen.uniform(0.0, height, batch)])
                dirs = np.column_stack([pix, np.ones(batch)]) @ Kinv.T
                with np.errstate(divide="ignore", invalid="ignore"):
                    lam = offsets[k] / (dirs @ nk)
            P = np.where(np.isfinite(lam) & (lam > 0), lam, np.nan)[:, None] * dirs
            ok = _visible(P, R, b, K, width, height, z_lo, z_hi)
            got.append(P[ok])
            m += int(np.count_nonzero(ok))
        if m < ok_n:
            raise ValueError(
                f"could only place {m} of {ok_n} points on plane {k} in both images after "
                f"{max_batches} batches; try another baseline direction or depth_range")
        kept.append(np.concatenate(got)[:ok_n])
    P_r = np.concatenate(kept)
    plane = np.repeat([0, 1], counts)
    if critical:
        signs, offset = np.zeros(n), 0.0
    else:
        surface = fit_critical_surface(RayPairs((P_r + b) @ R, P_r), q, b).surface
        rel = surface.distance(P_r) / np.linalg.norm(P_r, axis=1)
        offset = float(np.max(np.abs(rel)))
        signs = rel / offset if offset > 0 else np.zeros(n)
    params = dict(critical=bool(critical), fraction=fraction,
                  baseline=baseline if isinstance(baseline, str) else "given", focal_px=float(focal_px),
                  image_size=(width, height), depth_range=(z_lo, z_hi), baseline_length=B,
                  anchor=P0.tolist(), normals=normals.tolist(), offsets=offsets.tolist(),
                  plane=plane.tolist())
    return _finish("plane_pair", surface, P_r, signs, offset, q, b, K, noise_px, gen, seed, params)
