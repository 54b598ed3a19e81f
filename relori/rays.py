"""Ray pairs: validation, rays from pixels, synthetic scenes.

A *ray pair* is the direction ``l`` of a scene point seen from the left
projection centre (in left-camera coordinates) and the direction ``r`` of the
same point seen from the right centre (in right-camera coordinates).
:class:`RayPairs` holds ``n`` such pairs as validated, unit-length float arrays.

Conventions
-----------
* ``q`` rotates left-camera vectors into the right frame, ``l' = q l q*``,
  with matrix ``R = R(q)`` of IJCV (53).
* The baseline ``b`` is expressed in the right frame and points from the left
  projection centre to the right one.  A scene point at ``P`` (right frame,
  measured from the right centre) satisfies IJCV (68)::

      beta r = P,        alpha l' = b + P,        alpha, beta > 0,

  so the left centre sits at ``-b`` in the right frame, and a point with
  left-frame coordinates ``P_l`` has right-frame coordinates
  ``P_r = R P_l - b`` (OpenCV's ``x2 = R x1 + t`` with ``t = -b``).
* Cameras are pinholes looking along their ``+z`` axis; a pixel ``(u, v)`` has
  ray ``K^-1 (u, v, 1)``; "in front of a camera" means ``z > 0``.
* Every random choice takes ``rng`` (Generator, int seed, SeedSequence or
  ``None``); same seed, same output.

References
----------
IJCV: B.K.P. Horn, "Relative Orientation", IJCV 4 (1990) 59-78, section 1,
section 3 (coplanarity), (68); section 9.3 and footnote 17 (totally random
rays).  Rev: B.K.P. Horn, "Relative Orientation Revisited" (1990), section 1.
"""

from __future__ import annotations

import dataclasses
import numbers

import numpy as np

from relori import quaternion as quat

__all__ = [
    "RayPairs",
    "Scene",
    "camera_matrix",
    "from_pixels",
    "project",
    "random_rays",
    "synthetic_scene",
]


# ---------------------------------------------------------------------------
# validation helpers


def _finite_real(x, name: str) -> np.ndarray:
    if type(x) is np.ndarray and x.dtype == np.float64:       # the common case, no questions
        return x.copy()
    try:
        a = np.asarray(x)
    except Exception as exc:  # pragma: no cover - exotic inputs
        raise ValueError(f"{name} must be array-like: {exc}") from None
    if np.iscomplexobj(a):
        raise ValueError(f"{name} must be real, got a complex array")
    if a.dtype == bool:            # True/False are no coordinates: a mask passed by mistake
        raise ValueError(f"{name} must be a real numeric array, got a boolean array")
    if not np.issubdtype(a.dtype, np.number):
        raise ValueError(f"{name} must be a numeric array, got dtype {a.dtype}")
    a = a.astype(np.float64)
    return a


def _rows(mask: np.ndarray, limit: int = 5) -> str:
    idx = np.flatnonzero(mask)
    shown = ", ".join(str(i) for i in idx[:limit])
    more = f", ... ({idx.size} in all)" if idx.size > limit else ""
    return f"row(s) {shown}{more}"


_UNIT_TOL = 8 * np.finfo(float).eps     # |r . r - 1| of a ray kept as it is


def _is_unit(a: np.ndarray) -> np.ndarray:
    """Per ray (last axis), ``|r . r - 1| <= _UNIT_TOL`` (False for NaN, inf and zero rays)."""
    with np.errstate(over="ignore", invalid="ignore"):
        return np.abs(np.einsum("...i,...i->...", a, a) - 1.0) <= _UNIT_TOL


def _surely_unit(*rays: np.ndarray) -> bool:
    """Whether every ray (rows of the (k, 3) arrays) is unit to half of :data:`_UNIT_TOL`,
    in plain floating point: a sufficient test for :func:`_is_unit` without its numpy calls
    (two orders of summing three squares differ by a few ulp, far less than the margin), for
    the five-point solver's one-instance path.  NaN fails it."""
    tol = 0.5 * _UNIT_TOL
    for a in rays:
        for x, y, z in a.tolist():
            if not abs(x * x + y * y + z * z - 1.0) <= tol:
                return False
    return True


def _unit_rays(a: np.ndarray, unit: np.ndarray = None) -> np.ndarray:
    """Finite non-zero rays (last axis, any leading shape) scaled to unit length.

    Rays already unit to a few ulp (``unit``, default :func:`_is_unit`) are kept
    bit for bit, so that re-validating stored rays (subset, from_dict) is exact
    and idempotent.  The others are divided by their largest component before
    the norm is taken, so that lengths from about ``1e-300`` to ``1e300`` neither
    underflow nor overflow: a ray and any positive multiple of it give the same
    unit ray to a few ulp.  Used by :class:`RayPairs` and the batched five-point
    solver alike, so a batch sees exactly the rays the single solver sees.
    """
    if unit is None:
        unit = _is_unit(a)
    if unit.all():
        return a
    s = a / np.max(np.abs(a), axis=-1, keepdims=True)  # no under/overflow in the norm
    s = s / np.linalg.norm(s, axis=-1, keepdims=True)
    return np.where(unit[..., None], a, s)


def _validate_rays(x, name: str) -> np.ndarray:
    """Return a read-only (n, 3) float64 array of unit vectors, or raise."""
    a = _finite_real(x, name)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{name} must have shape (n, 3), got shape {a.shape}")
    if a.shape[0] < 1:
        raise ValueError(f"{name} must contain at least one ray, got n = 0")
    # the common case, rays already unit to a few ulp (NaN, inf and zero rays fail this test
    # and get the checks below): kept bit for bit
    unit = _is_unit(a)
    if unit.all():
        a.setflags(write=False)
        return a
    bad = ~np.all(np.isfinite(a), axis=1)
    if np.any(bad):
        raise ValueError(f"{name} contains NaN or inf in {_rows(bad)}")
    zero = ~np.any(a != 0, axis=1)
    if np.any(zero):
        raise ValueError(f"{name} contains zero-length rays in {_rows(zero)}")
    a = _unit_rays(a, unit)
    a.setflags(write=False)
    return a


#: Largest relative rounding error accepted in ``K[2, 2] = 1`` (a few roundings of a matrix
#: divided by its own ``K[2, 2]``, or read from a text file).
_K22_TOL = 16 * np.finfo(float).eps

#: Largest condition number of ``diag(1/f, 1/f, 1) K``, ``f = sqrt(fx fy)``, accepted by
#: :func:`_validate_K`: the pixel unit divided out, ``1e12`` leaves 4 digits of a ray.
_K_COND_MAX = 1e12


def _validate_K(K, name: str) -> np.ndarray:
    """A pinhole intrinsic matrix ``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]``, ``fx, fy > 0``.

    The focal lengths (principal distances) must be positive: a negative one
    mirrors the image, so the rays would belong to a camera looking along
    ``-z`` and every solution would be that of another scene.  A matrix with
    non-zero entries below the diagonal (e.g. a transposed ``K``) is refused,
    and so is ``K[2, 2] != 1`` beyond rounding (``16 eps``): a homogeneous
    ``K`` scaled by ``w`` would be read as the focal lengths ``fx / w``.  The
    conditioning test is of ``diag(1/f, 1/f, 1) K`` with ``f = sqrt(fx fy)``,
    so it does not depend on the pixel unit (pixels and ``K`` scaled
    together give the same rays and the same verdict); it refuses
    anisotropic or near-degenerate matrices (condition above ``1e12``).
    """
    a = _finite_real(K, name)
    if a.shape != (3, 3):
        raise ValueError(f"{name} must be a 3x3 intrinsic matrix, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    low = [(i, j) for i, j in ((1, 0), (2, 0), (2, 1)) if a[i, j] != 0]
    if low:
        i, j = low[0]
        raise ValueError(
            f"{name} must be upper triangular, [[fx, s, cx], [0, fy, cy], [0, 0, 1]], "
            f"got {name}[{i}, {j}] = {float(a[i, j])!r} (a transposed K?)"
        )
    for (i, what) in ((0, "focal length fx"), (1, "focal length fy")):
        if not a[i, i] > 0:
            raise ValueError(f"{name}: the {what} {name}[{i}, {i}] must be positive, "
                             f"got {float(a[i, i])!r}")
    if not abs(a[2, 2] - 1.0) <= _K22_TOL:
        raise ValueError(f"{name} must have the third row [0, 0, 1], got {name}[2, 2] = {float(a[2, 2])!r} "
                         f"(divide {name} by {name}[2, 2] if it is a homogeneous scaling)")
    f = np.sqrt(a[0, 0]) * np.sqrt(a[1, 1])
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        cond = np.linalg.cond(a * np.array([[1 / f], [1 / f], [1.0]]))
    if not np.isfinite(cond) or cond > _K_COND_MAX:
        raise ValueError(
            f"{name} is singular or numerically singular (condition number {cond:.3g} "
            f"with the focal length sqrt(fx fy) = {f:.3g} divided out)"
        )
    return a


#: ``sigma`` (radians) above this is taken for a pixel value and refused: 0.05 rad (2.9 deg)
#: per ray is 40 px at a focal length of 800 px, far beyond any feature matcher's noise.
MAX_SIGMA_RADIANS = 0.05


def _check_radians(a, name):
    """Refuse an angular standard deviation ``a`` (radians) above :data:`MAX_SIGMA_RADIANS`."""
    if np.any(np.asarray(a) > MAX_SIGMA_RADIANS):
        raise ValueError(
            f"{name} is in radians (the angular standard deviation of a ray direction); "
            f"{float(np.max(a)):g} > {MAX_SIGMA_RADIANS} cannot be one -- a pixel value? "
            f"Divide by the focal length, or use estimate_relative_pose(..., sigma_px=...)")


def _max_sigma_px(K) -> float:
    """Largest pixel noise whose angular standard deviation stays within :data:`MAX_SIGMA_RADIANS`.

    A pixel's ray moves by ``sigma_px`` times the RMS singular value of the
    Jacobian of the unit ray ``v / |v|``, ``v = K^-1 (x, y, 1)``
    (:func:`relori.robust.estimate_relative_pose`): ``(I - u u^T) K^-1[:, :2] /
    |v|``, whose Frobenius norm is at most that of ``K^-1[:2, :2]`` (``|v| >=
    1``, the projector shrinks), reached at the principal point.  The bound
    is ``MAX_SIGMA_RADIANS / sqrt(|K^-1[:2, :2]|_F^2 / 2)``, about
    ``0.05 f`` (40 px at ``f = 800``).
    """
    Kinv = np.linalg.inv(K)[:2, :2]
    return MAX_SIGMA_RADIANS / float(np.sqrt(0.5 * np.sum(Kinv * Kinv)))


def _validate_pixels(x, name: str) -> np.ndarray:
    a = _finite_real(x, name)
    if a.ndim != 2 or a.shape[1] != 2:
        raise ValueError(f"{name} must have shape (n, 2), got shape {a.shape}")
    if a.shape[0] < 1:
        raise ValueError(f"{name} must contain at least one point, got n = 0")
    bad = ~np.all(np.isfinite(a), axis=1)
    if np.any(bad):
        raise ValueError(f"{name} contains NaN or inf in {_rows(bad)}")
    return a


# ---------------------------------------------------------------------------
# RayPairs


class RayPairs:
    """Validated bundle of ``n`` corresponding left and right ray directions.

    Parameters
    ----------
    left : array_like, shape (n, 3)
        Ray directions from the left projection centre, in left-camera
        coordinates.  Any non-zero length; stored normalised to unit length.
    right : array_like, shape (n, 3)
        Corresponding ray directions from the right projection centre, in
        right-camera coordinates.

    Attributes
    ----------
    left, right : ndarray, shape (n, 3)
        Read-only unit vectors (float64).
    n : int
        Number of ray pairs (``len(rays)``).

    Raises
    ------
    ValueError
        Naming the offending argument (``'left'`` or ``'right'``) if it is not
        real, not of shape (n, 3) with n >= 1, contains NaN/inf or a zero
        vector, or if the two have different n.

    Notes
    -----
    Conventions: the ray pair ``(l_i, r_i)`` satisfies
    ``beta_i r_i = P_i`` and ``alpha_i R l_i = b + P_i`` for the true rotation
    ``R`` and baseline ``b`` (IJCV (68)); see the module docstring.

    References
    ----------
    IJCV section 3; Rev section 1.1.

    Examples
    --------
    >>> rays = RayPairs([[0, 0, 2.0], [1, 0, 1]], [[0, 0, 1.0], [0, 1, 1]])
    >>> len(rays), rays.n
    (2, 2)
    >>> print(np.round(rays.left[1], 6))
    [0.707107 0.       0.707107]
    >>> RayPairs([[0, 0, 0]], [[0, 0, 1]])
    Traceback (most recent call last):
        ...
    ValueError: left contains zero-length rays in row(s) 0
    """

    __slots__ = ("_left", "_right")

    def __init__(self, left, right):
        left = _validate_rays(left, "left")
        right = _validate_rays(right, "right")
        if left.shape[0] != right.shape[0]:
            raise ValueError(
                "left and right must have the same number of rays, got "
                f"{left.shape[0]} and {right.shape[0]}"
            )
        self._left = left
        self._right = right

    @property
    def left(self) -> np.ndarray:
        """Unit left rays, shape (n, 3), read-only."""
        return self._left

    @property
    def right(self) -> np.ndarray:
        """Unit right rays, shape (n, 3), read-only."""
        return self._right

    @property
    def n(self) -> int:
        """Number of ray pairs."""
        return self._left.shape[0]

    def __len__(self) -> int:
        return self.n

    def __repr__(self) -> str:
        return f"RayPairs(n={self.n})"

    def __eq__(self, other) -> bool:
        if not isinstance(other, RayPairs):
            return NotImplemented
        return bool(
            np.array_equal(self._left, other._left)
            and np.array_equal(self._right, other._right)
        )

    __hash__ = None  # defines __eq__ by value; not hashable

    def subset(self, indices) -> "RayPairs":
        """Ray pairs selected by integer indices, a slice or a boolean mask.

        Parameters
        ----------
        indices : array_like of int or bool, or slice
            Which pairs to keep (order and repetitions are honoured).

        Returns
        -------
        RayPairs

        Raises
        ------
        ValueError
            If an index is out of range, the mask has the wrong length, or
            the selection is empty.

        Examples
        --------
        >>> rays = random_rays(6, rng=1)
        >>> len(rays.subset([0, 2, 4])), len(rays.subset(slice(0, 5)))
        (3, 5)
        """
        if not isinstance(indices, slice):
            idx = np.asarray(indices)
            if idx.size == 0:
                raise ValueError("indices must select at least one ray pair")
            if idx.dtype == bool:
                if idx.shape != (self.n,):
                    raise ValueError(
                        f"indices as a boolean mask must have shape ({self.n},), "
                        f"got {idx.shape}"
                    )
            elif not np.issubdtype(idx.dtype, np.integer):
                raise ValueError(
                    f"indices must be integers, a boolean mask or a slice, got dtype {idx.dtype}"
                )
            elif idx.size and (idx.max() >= self.n or idx.min() < -self.n):
                raise ValueError(
                    f"indices out of range for {self.n} ray pairs: {idx.min()}..{idx.max()}"
                )
            indices = idx
        left = self._left[indices]
        if left.ndim != 2 or left.shape[0] == 0:
            raise ValueError("indices must select at least one ray pair")
        return RayPairs(left, self._right[indices])

    def to_dict(self) -> dict:
        """Plain-Python form ``{"left": [[x, y, z], ...], "right": [...]}`` (JSON-ready).

        Returns
        -------
        dict
            Lists of floats; the stored unit rays, so :meth:`from_dict` gives
            back an equal ``RayPairs`` bit for bit.

        Examples
        --------
        >>> d = RayPairs([[0, 0, 1.0]], [[0, 1.0, 0]]).to_dict()
        >>> d
        {'left': [[0.0, 0.0, 1.0]], 'right': [[0.0, 1.0, 0.0]]}
        >>> RayPairs.from_dict(d) == RayPairs([[0, 0, 1.0]], [[0, 1.0, 0]])
        True
        """
        return {"left": self._left.tolist(), "right": self._right.tolist()}

    @classmethod
    def from_dict(cls, data) -> "RayPairs":
        """Inverse of :meth:`to_dict` (validated like the constructor).

        Parameters
        ----------
        data : mapping
            With keys ``"left"`` and ``"right"``, each an (n, 3) array-like.

        Returns
        -------
        RayPairs

        Raises
        ------
        ValueError
            If ``data`` lacks the keys ``"left"`` and ``"right"``, or the rays
            are invalid.

        Examples
        --------
        >>> RayPairs.from_dict({"left": [[0, 0, 2]], "right": [[0, 3, 0]]}).left
        array([[0., 0., 1.]])
        """
        try:
            left, right = data["left"], data["right"]
        except (KeyError, TypeError):
            raise ValueError('data must be a mapping with keys "left" and "right"') from None
        return cls(left, right)

    @classmethod
    def from_pixels(cls, left_px, right_px, K_left, K_right=None) -> "RayPairs":
        """Same as :func:`from_pixels` (module function).

        Returns
        -------
        RayPairs

        Examples
        --------
        >>> RayPairs.from_pixels([[320, 240]], [[320, 240]], camera_matrix()).n
        1
        """
        return from_pixels(left_px, right_px, K_left, K_right)


# ---------------------------------------------------------------------------
# pixels <-> rays


def camera_matrix(focal_px: float = 800.0, image_size=(640, 480)) -> np.ndarray:
    """Pinhole intrinsic matrix with square pixels and the principal point centred.

    Parameters
    ----------
    focal_px : float, default 800.0
        Principal distance in pixels (> 0).
    image_size : (int, int), default (640, 480)
        ``(width, height)`` in pixels; the principal point is its centre.

    Returns
    -------
    ndarray, shape (3, 3)
        ``[[f, 0, w/2], [0, f, h/2], [0, 0, 1]]``.

    References
    ----------
    IJCV section 1 (principal distance and principal point); Hartley &
    Zisserman, *Multiple View Geometry*, 2nd ed. (2003) section 6.1.

    Examples
    --------
    >>> print(camera_matrix(500.0, (200, 100)))
    [[500.   0. 100.]
     [  0. 500.  50.]
     [  0.   0.   1.]]
    """
    f = float(focal_px)
    if not np.isfinite(f) or f <= 0:
        raise ValueError(f"focal_px must be a positive finite number, got {focal_px!r}")
    try:
        w, h = (float(s) for s in image_size)
    except (TypeError, ValueError):
        raise ValueError(
            f"image_size must be a pair (width, height), got {image_size!r}"
        ) from None
    if not (np.isfinite(w) and np.isfinite(h) and w > 0 and h > 0):
        raise ValueError(f"image_size must be positive, got {image_size!r}")
    return np.array([[f, 0.0, w / 2], [0.0, f, h / 2], [0.0, 0.0, 1.0]])


def from_pixels(left_px, right_px, K_left, K_right=None) -> RayPairs:
    """Ray pairs from corresponding pixel coordinates and intrinsic matrices.

    Parameters
    ----------
    left_px, right_px : array_like, shape (n, 2)
        Pixel coordinates ``(u, v)`` in the left and right image.
    K_left : array_like, shape (3, 3)
        Intrinsic matrix of the left camera (invertible).
    K_right : array_like, shape (3, 3), optional
        Intrinsic matrix of the right camera; defaults to ``K_left``.

    Returns
    -------
    RayPairs
        Rays ``K^-1 (u, v, 1)``, normalised (they have ``z > 0`` for the usual
        ``K`` with positive focal length).

    Raises
    ------
    ValueError
        Naming the argument: pixels not of shape (n, 2), complex or not
        finite, the two pixel arrays of different n, ``K`` not 3x3, complex,
        not finite, not upper triangular, with a focal length (``K[0, 0]``,
        ``K[1, 1]``) that is not positive, ``K[2, 2]`` other than 1 (beyond
        ``16 eps``), or singular (condition number of ``K`` with its focal
        length ``sqrt(fx fy)`` divided out above 1e12: independent of the
        pixel unit).

    Notes
    -----
    Conventions: pinhole cameras looking along ``+z``; no lens distortion.

    References
    ----------
    IJCV section 1 (rays from image points and the interior orientation);
    Hartley & Zisserman (2003) section 6.1.

    Examples
    --------
    >>> K = camera_matrix(800.0, (640, 480))
    >>> rays = from_pixels([[320, 240]], [[1120, 240]], K)
    >>> print(np.round(rays.left, 6) + 0.0, np.round(rays.right, 6))
    [[0. 0. 1.]] [[0.707107 0.       0.707107]]
    """
    lp = _validate_pixels(left_px, "left_px")
    rp = _validate_pixels(right_px, "right_px")
    if lp.shape[0] != rp.shape[0]:
        raise ValueError(
            "left_px and right_px must have the same number of points, got "
            f"{lp.shape[0]} and {rp.shape[0]}"
        )
    Kl = _validate_K(K_left, "K_left")
    Kr = Kl if K_right is None else _validate_K(K_right, "K_right")
    hl = np.column_stack([lp, np.ones(lp.shape[0])])
    hr = np.column_stack([rp, np.ones(rp.shape[0])])
    left = np.linalg.solve(Kl, hl.T).T
    right = np.linalg.solve(Kr, hr.T).T
    return RayPairs(left, right)


def project(points, K) -> np.ndarray:
    """Pinhole projection of camera-frame points to pixels, ``K P / P_z``.

    Parameters
    ----------
    points : array_like, shape (n, 3)
        Points in the camera frame; must be in front of the camera (``z > 0``).
    K : array_like, shape (3, 3)
        Intrinsic matrix.

    Returns
    -------
    ndarray, shape (n, 2)
        Pixel coordinates ``(u, v)``.

    Raises
    ------
    ValueError
        If ``points`` is not (n, 3), not finite, or has a point with
        ``z <= 0``; if ``K`` is not a valid intrinsic matrix.

    References
    ----------
    Hartley & Zisserman (2003) section 6.1.

    Examples
    --------
    >>> print(project([[0.0, 0.0, 2.0], [1.0, 0.0, 1.0]], camera_matrix(800.0, (640, 480))))
    [[ 320.  240.]
     [1120.  240.]]
    """
    P = _finite_real(points, "points")
    if P.ndim != 2 or P.shape[1] != 3:
        raise ValueError(f"points must have shape (n, 3), got shape {P.shape}")
    if not np.all(np.isfinite(P)):
        raise ValueError("points must be finite (no NaN or inf)")
    behind = P[:, 2] <= 0
    if np.any(behind):
        raise ValueError(
            f"points must have z > 0 (in front of the camera); not so in {_rows(behind)}"
        )
    K = _validate_K(K, "K")
    h = P @ K.T
    return h[:, :2] / h[:, 2:3]


# ---------------------------------------------------------------------------
# synthetic data


@dataclasses.dataclass(frozen=True, eq=False)
class Scene:
    """Synthetic two-camera scene with its ground truth.

    Attributes
    ----------
    rays : RayPairs
        Observed rays (from noisy pixels when ``noise_px > 0``).
    rays_true : RayPairs
        Noise-free rays, exactly consistent with ``(q, b)``.
    q : ndarray, shape (4,)
        True rotation, left frame -> right frame, canonical sign.
    b : ndarray, shape (3,)
        True baseline in the right frame, left centre -> right centre, length
        ``baseline_length``.
    R : ndarray, shape (3, 3)
        ``to_matrix(q)``.
    d : ndarray, shape (4,)
        ``b q`` (Rev (8)); ``q . d = 0`` and ``|d| = |b|``.
    points_left : ndarray, shape (n, 3)
        Scene points in the left-camera frame (origin at the left centre).
    points_right : ndarray, shape (n, 3)
        The same points in the right-camera frame: ``R P_l - b``.
    left_px, right_px : ndarray, shape (n, 2)
        Pixel coordinates actually used for ``rays`` (with noise, if any).
    K : ndarray, shape (3, 3)
        Intrinsic matrix of both cameras.
    noise_px : float
        Standard deviation of the Gaussian pixel noise.
    seed : int or None
        The int seed if one was given as ``rng``, else None.

    Notes
    -----
    Conventions: IJCV (68) with ``P = points_right``, ``beta = |P|``,
    ``alpha = |points_left|``; all arrays are read-only.

    References
    ----------
    IJCV section 1 and (68).

    Examples
    --------
    >>> s = synthetic_scene(4, rng=0)
    >>> bool(np.allclose(s.points_right, s.points_left @ s.R.T - s.b))
    True
    """

    rays: RayPairs
    rays_true: RayPairs
    q: np.ndarray
    b: np.ndarray
    R: np.ndarray
    d: np.ndarray
    points_left: np.ndarray
    points_right: np.ndarray
    left_px: np.ndarray
    right_px: np.ndarray
    K: np.ndarray
    noise_px: float
    seed: int | None

    @property
    def n(self) -> int:
        """Number of points."""
        return self.rays.n


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def _rotation_taking(a: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Unit quaternion of the smallest rotation taking unit vector a to unit vector c."""
    w = 1.0 + float(a @ c)
    v = np.cross(a, c)
    if w < 1e-12:  # antiparallel: any perpendicular axis
        perp = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(perp) < 1e-6:
            perp = np.cross(a, [0.0, 1.0, 0.0])
        return quat.from_axis_angle(perp, np.pi)
    return quat.normalize(np.concatenate([[w], v]))


def _check_depth_range(depth_range):
    """``(near, far)`` as floats with ``0 < near <= far``; ValueError naming ``depth_range``."""
    try:
        z_lo, z_hi = (float(z) for z in depth_range)
    except (TypeError, ValueError):
        raise ValueError(f"depth_range must be a pair (near, far), got {depth_range!r}") from None
    if not (np.isfinite(z_lo) and np.isfinite(z_hi) and 0 < z_lo <= z_hi):
        raise ValueError(f"depth_range must satisfy 0 < near <= far, got {depth_range!r}")
    return z_lo, z_hi


def _observe(P_l, P_r, K, noise_px, gen):
    """Project points seen by both cameras, add pixel noise, and form the rays.

    Returns ``left_px, right_px, rays_true, rays`` (the noisy rays through the
    noisy pixels, or the true rays when ``noise_px == 0``).
    """
    left_px = project(P_l, K)
    right_px = project(P_r, K)
    rays_true = RayPairs(P_l, P_r)
    if noise_px > 0:
        left_px = left_px + noise_px * gen.standard_normal(left_px.shape)
        right_px = right_px + noise_px * gen.standard_normal(right_px.shape)
        return left_px, right_px, rays_true, from_pixels(left_px, right_px, K)
    return left_px, right_px, rays_true, rays_true


def synthetic_scene(
    n: int,
    *,
    rng=None,
    noise_px: float = 0.0,
    focal_px: float = 800.0,
    image_size=(640, 480),
    depth_range=(4.0, 8.0),
    baseline_length: float = 1.0,
    max_roll: float = np.pi,
    max_tilt: float = np.deg2rad(5.0),
    max_batches: int = 200,
) -> Scene:
    """Random two-camera scene with points visible in both images.

    Construction (all draws from ``rng``):

    1. The right projection centre is at ``baseline_length * u`` in the left
       frame, ``u`` uniform on the sphere.
    2. The right camera looks at the middle of the depth range on the left
       optical axis, tilted by a random angle up to ``max_tilt`` and rolled
       about its optical axis by a uniform angle in ``[-max_roll, max_roll]``;
       this gives the rotation ``q`` (any angle up to 180 degrees can occur with
       the default ``max_roll = pi``).
    3. Points: a uniform pixel in the left image at a depth (left ``z``)
       uniform in ``depth_range``; kept if in front of the right camera
       (``z > 0``) and inside the right image.  Drawn in vectorised batches
       until ``n`` are kept.
    4. Pixels in both images get independent Gaussian noise of standard
       deviation ``noise_px``; ``rays`` come from the noisy pixels,
       ``rays_true`` from the exact points.

    Parameters
    ----------
    n : int
        Number of points (>= 1).
    rng : None, int, SeedSequence or numpy.random.Generator
        Source of randomness; same seed, same scene.
    noise_px : float, default 0.0
        Pixel noise standard deviation (>= 0).
    focal_px : float, default 800.0
        Principal distance of both cameras, pixels.
    image_size : (int, int), default (640, 480)
        ``(width, height)`` of both images.
    depth_range : (float, float), default (4.0, 8.0)
        Range of depths (left-camera ``z``), in the same units as
        ``baseline_length``.
    baseline_length : float, default 1.0
        Length of ``b`` (> 0).
    max_roll, max_tilt : float
        Radians; see step 2.
    max_batches : int, default 200
        Give up (``ValueError``) after this many rejection-sampling batches.

    Returns
    -------
    Scene
        Rays and ground truth; see :class:`Scene`.

    Raises
    ------
    ValueError
        For invalid parameters, or if the geometry leaves (almost) no common
        field of view.

    Notes
    -----
    Conventions: ``P_r = R P_l - b`` with ``b`` in the right frame from the
    left centre to the right one, ``beta r = P_r``, ``alpha R l = b + P_r``
    (IJCV (68)).  All points have ``alpha, beta > 0`` and ``z > 0`` in both
    cameras.

    References
    ----------
    IJCV section 1 and (68).

    Examples
    --------
    >>> from relori.coplanarity import triple_products
    >>> s = synthetic_scene(8, rng=42)
    >>> s.rays.n, s.q.shape, s.b.shape, s.points_left.shape
    (8, (4,), (3,), (8, 3))
    >>> bool(np.max(np.abs(triple_products(s.rays, s.q, s.b))) < 1e-12)
    True
    """
    if not isinstance(n, numbers.Integral) or isinstance(n, bool) or n < 1:
        raise ValueError(f"n must be an int >= 1, got {n!r}")
    n = int(n)
    noise_px = float(noise_px)
    if not np.isfinite(noise_px) or noise_px < 0:
        raise ValueError(f"noise_px must be finite and >= 0, got {noise_px!r}")
    K = camera_matrix(focal_px, image_size)
    width, height = float(image_size[0]), float(image_size[1])
    z_lo, z_hi = _check_depth_range(depth_range)
    baseline_length = float(baseline_length)
    if not np.isfinite(baseline_length) or baseline_length <= 0:
        raise ValueError(f"baseline_length must be > 0, got {baseline_length!r}")
    for name, val in (("max_roll", max_roll), ("max_tilt", max_tilt)):
        if not np.isfinite(val) or val < 0:
            raise ValueError(f"{name} must be finite and >= 0, got {val!r}")

    seed = int(rng) if isinstance(rng, numbers.Integral) and not isinstance(rng, bool) else None
    gen = quat.as_generator(rng)

    # 1. right centre in the left frame
    u = gen.standard_normal(3)
    u /= np.linalg.norm(u)
    c_r = baseline_length * u
    # 2. right camera orientation: optical axis towards the scene centre, tilted, rolled
    target = np.array([0.0, 0.0, 0.5 * (z_lo + z_hi)])
    axis_l = target - c_r
    axis_l /= np.linalg.norm(axis_l)
    tilt_dir = np.cross(axis_l, gen.standard_normal(3))
    tilt = gen.uniform(0.0, max_tilt)
    axis_l = quat.rotate(quat.from_axis_angle(tilt_dir, tilt), axis_l)
    # q0 maps the right camera's optical axis (expressed in the left frame) to +z
    q0 = _rotation_taking(axis_l, np.array([0.0, 0.0, 1.0]))
    roll = gen.uniform(-max_roll, max_roll)
    q = quat.multiply(quat.from_axis_angle([0.0, 0.0, 1.0], roll), q0)
    q = quat.canonical(quat.normalize(q))
    R = quat.to_matrix(q)
    b = R @ c_r  # P_r = R (P_l - c_r) = R P_l - b

    # 3. rejection sampling of points
    kept = []
    n_kept = 0
    batch = max(4 * n, 256)
    for _ in range(max_batches):
        pix = np.column_stack(
            [gen.uniform(0.0, width, batch), gen.uniform(0.0, height, batch)]
        )
        z = gen.uniform(z_lo, z_hi, batch)
        P_l = np.column_stack([(pix - K[:2, 2]) / K[0, 0] * z[:, None], z])
        P_r = P_l @ R.T - b
        ok = P_r[:, 2] > 1e-9 * baseline_length
        h = P_r @ K.T
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = h[:, :2] / h[:, 2:3]
        ok &= (uv[:, 0] >= 0) & (uv[:, 0] <= width) & (uv[:, 1] >= 0) & (uv[:, 1] <= height)
        if np.any(ok):
            kept.append(P_l[ok])
            n_kept += int(np.count_nonzero(ok))
        if n_kept >= n:
            break
    else:
        raise ValueError(
            f"could only place {n_kept} of {n} points in both fields of view after "
            f"{max_batches} batches; reduce baseline_length or widen depth_range"
        )
    P_l = np.concatenate(kept)[:n]
    P_r = P_l @ R.T - b

    # 4. pixels, noise, rays
    left_px, right_px, rays_true, rays = _observe(P_l, P_r, K, noise_px, gen)

    d = quat.multiply(quat.pure(b), q)
    return Scene(
        rays=rays,
        rays_true=rays_true,
        q=_readonly(q),
        b=_readonly(b),
        R=_readonly(R),
        d=_readonly(d),
        points_left=_readonly(P_l),
        points_right=_readonly(P_r),
        left_px=_readonly(left_px),
        right_px=_readonly(right_px),
        K=_readonly(K),
        noise_px=noise_px,
        seed=seed,
    )


def random_rays(n: int, *, rng=None) -> RayPairs:
    """Totally random ray pairs: left and right directions independent, uniform on the sphere.

    These are the "totally random ray directions" of Horn's Monte Carlo
    experiments (IJCV footnote 17, section 9.3); they need not come from any
    real scene, and for ``n = 5`` the coplanarity equations still have up to
    20 (complex) solutions.

    Parameters
    ----------
    n : int
        Number of pairs (>= 1).
    rng : None, int, SeedSequence or numpy.random.Generator
        Source of randomness; same seed, same rays.

    Returns
    -------
    RayPairs

    References
    ----------
    IJCV section 9.1 footnote 17 and section 9.3.

    Examples
    --------
    >>> rays = random_rays(5, rng=3)
    >>> rays.n, rays == random_rays(5, rng=3)
    (5, True)
    """
    if not isinstance(n, numbers.Integral) or isinstance(n, bool) or n < 1:
        raise ValueError(f"n must be an int >= 1, got {n!r}")
    gen = quat.as_generator(rng)
    g = gen.standard_normal((2, int(n), 3))
    # a zero Gaussian 3-vector has probability 0; validation would catch it anyway
    return RayPairs(g[0], g[1])
