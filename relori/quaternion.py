"""Batched quaternion algebra for rotations.

Every function works on arrays whose **last axis** holds quaternions
``[w, x, y, z]`` (scalar part first) and broadcasts over all leading axes with
one numpy call per operation.  Functions that are pure algebra (``multiply``,
``conjugate``, ``dot``, ``left_matrix``, ``right_matrix``, ``rotate``,
``to_matrix``) also accept complex arrays, because the five-point problem has
complex solutions.

Conventions
-----------
* The product is Hamilton's, Rev (48)::

      (a, a_vec)(b, b_vec) = (a b - a_vec . b_vec,  a b_vec + b a_vec + a_vec x b_vec)

* A unit quaternion ``q = (cos(theta/2), sin(theta/2) omega)`` (IJCV (41),
  Rev (70)) is a positive (right-handed) rotation by ``theta`` about the unit
  axis ``omega``; it acts on vectors by ``v' = q v q*`` (IJCV (42)-(43)), whose
  matrix is IJCV (53).  ``q`` and ``-q`` are the same rotation (IJCV (55)).
* In relori, ``q`` rotates left-camera vectors into the right camera frame:
  ``l' = q l q*``.
* Functions that produce a rotation from a quaternion (``rotate``,
  ``to_matrix``) divide by ``q . q`` (the *bilinear* dot product, no complex
  conjugation), so they depend only on the projective class of ``q``: any
  non-zero multiple ``lambda q`` gives the same result.  For real ``q`` this is
  the rotation of ``q / |q|``; for complex ``q`` with ``q . q != 0`` it is a
  complex orthogonal matrix (``R^T R = I``, ``det R = 1``).
* Every random choice takes ``rng``: a ``numpy.random.Generator``, an int seed,
  a ``numpy.random.SeedSequence`` or ``None`` (fresh OS entropy); see
  :func:`as_generator`.  The same seed gives the same output.

References
----------
IJCV: B.K.P. Horn, "Relative Orientation", Int. J. Comput. Vision 4 (1990)
59-78, equations (41)-(47), (53), (55), section 9.1.
Rev: B.K.P. Horn, "Relative Orientation Revisited" (1990), Appendix A,
equations (44)-(71).
Shepperd, S.W., "Quaternion from rotation matrix", J. Guidance and Control 1
(1978) 223-224 (the largest-pivot branch used by :func:`from_matrix`).
"""

from __future__ import annotations

import numbers

import numpy as np

__all__ = [
    "as_generator",
    "check_seed",
    "identity",
    "multiply",
    "conjugate",
    "dot",
    "norm",
    "normalize",
    "left_matrix",
    "right_matrix",
    "pure",
    "vector_part",
    "cross",
    "rotate",
    "to_matrix",
    "from_matrix",
    "canonical",
    "from_axis_angle",
    "to_axis_angle",
    "incremental",
    "update",
    "random",
    "angle_between",
]


# ---------------------------------------------------------------------------
# helpers


def as_generator(rng=None, name: str = "rng") -> np.random.Generator:
    """Turn a seed-like argument into a ``numpy.random.Generator``.

    Parameters
    ----------
    rng : None, int, numpy.random.SeedSequence or numpy.random.Generator
        ``None`` draws fresh entropy from the OS (not reproducible); an int
        (>= 0) or ``SeedSequence`` seeds a new PCG64 generator; a ``Generator``
        is returned unchanged (and is advanced by whoever uses it).
    name : str, default "rng"
        The caller's name of the argument, for the error message (e.g.
        ``"seed"``).

    Returns
    -------
    numpy.random.Generator

    Raises
    ------
    ValueError
        If ``rng`` is of another type (a bool too) or is a negative int; the
        message names ``name``.

    Examples
    --------
    >>> a = as_generator(7).standard_normal(3)
    >>> b = as_generator(7).standard_normal(3)
    >>> bool(np.array_equal(a, b))
    True
    """
    if isinstance(rng, np.random.Generator):
        return rng
    check_seed(rng, name)
    return np.random.default_rng(None if rng is None else rng if isinstance(rng, np.random.SeedSequence)
                                 else int(rng))


def check_seed(seed, name: str = "seed") -> None:
    """Raise unless ``seed`` is accepted by :func:`as_generator` (nothing is drawn).

    Parameters
    ----------
    seed : object
        The value to check: None, an int >= 0 (not a bool), a
        ``numpy.random.SeedSequence`` or a ``numpy.random.Generator``.
    name : str, default "seed"
        The caller's name of the argument, for the error message.

    Raises
    ------
    ValueError
        Naming ``name``: a negative int, or a value of another type.

    Examples
    --------
    >>> check_seed(3)
    >>> check_seed(-1)
    Traceback (most recent call last):
    ...
    ValueError: seed must be a non-negative int, got -1
    """
    if seed is None or isinstance(seed, (np.random.Generator, np.random.SeedSequence)):
        return
    if isinstance(seed, numbers.Integral) and not isinstance(seed, bool):
        if seed < 0:
            raise ValueError(f"{name} must be a non-negative int, got {seed}")
        return
    raise ValueError(
        f"{name} must be None, a non-negative int, a numpy.random.SeedSequence or a "
        f"numpy.random.Generator, got {type(seed).__name__} {seed!r:.40}"
    )


def _as_array(x, name: str, last: int, *, allow_complex: bool = True) -> np.ndarray:
    """Convert ``x`` to a float or complex array whose last axis has ``last`` entries."""
    try:
        a = np.asarray(x)
    except Exception as exc:  # pragma: no cover - exotic inputs
        raise ValueError(f"{name} must be array-like: {exc}") from None
    if a.dtype == object or not (
        np.issubdtype(a.dtype, np.number) or a.dtype == bool
    ):
        raise ValueError(f"{name} must be a numeric array, got dtype {a.dtype}")
    if np.iscomplexobj(a):
        if not allow_complex:
            raise ValueError(f"{name} must be real, got a complex array")
        a = a.astype(np.complex128, copy=False)
    else:
        a = a.astype(np.float64, copy=False)
    if a.ndim == 0 or a.shape[-1] != last:
        raise ValueError(
            f"{name} must have shape (..., {last}), got shape {a.shape}"
        )
    return a


def _check_nonzero(qq, name: str) -> None:
    """Refuse ``q . q == 0`` (a zero quaternion, or a complex one of zero square) before dividing by it."""
    if (qq != 0) if qq.ndim == 0 else qq.all():   # the common case, without a temporary array
        return                                       # (a scalar's .all() costs 4 us, != 0.1 us)
    zero = np.asarray(qq) == 0
    at = f" at index {tuple(int(i) for i in np.argwhere(zero)[0])}" if zero.ndim else ""
    raise ValueError(f"{name} must be non-zero: q . q = 0{at} defines no rotation")


def _vec(q: np.ndarray):
    return q[..., 0], q[..., 1], q[..., 2], q[..., 3]


# ---------------------------------------------------------------------------
# algebra


def identity(shape=()) -> np.ndarray:
    """The identity quaternion ``[1, 0, 0, 0]`` (Rev (49)), broadcast to ``shape``.

    Parameters
    ----------
    shape : tuple of int, optional
        Leading shape; the result has shape ``shape + (4,)``.

    Returns
    -------
    ndarray, shape ``shape + (4,)``

    Examples
    --------
    >>> print(identity())
    [1. 0. 0. 0.]
    """
    shape = (int(shape),) if isinstance(shape, numbers.Integral) else tuple(shape)
    out = np.zeros(shape + (4,))
    out[..., 0] = 1.0
    return out


def multiply(p, q) -> np.ndarray:
    """Quaternion product ``p q`` (Rev (48)), broadcast over leading axes.

    Parameters
    ----------
    p, q : array_like, shape (..., 4)
        Quaternions ``[w, x, y, z]``; real or complex.

    Returns
    -------
    ndarray, shape (..., 4)
        The Hamilton product; not commutative.

    References
    ----------
    Rev (48); composition of rotations, IJCV section 8.1.

    Examples
    --------
    >>> i, j = [0, 1, 0, 0], [0, 0, 1, 0]
    >>> print(multiply(i, j))  # i j = k
    [0. 0. 0. 1.]
    >>> print(multiply(j, i))  # j i = -k
    [ 0.  0.  0. -1.]
    """
    p = _as_array(p, "p", 4)
    q = _as_array(q, "q", 4)
    pw, px, py, pz = _vec(p)
    qw, qx, qy, qz = _vec(q)
    return np.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ],
        axis=-1,
    )


def conjugate(q) -> np.ndarray:
    """Conjugate ``q* = (w, -x, -y, -z)`` (Rev (45)); no complex conjugation.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Real or complex quaternions.

    Returns
    -------
    ndarray, shape (..., 4)

    References
    ----------
    Rev (45), (50)-(51): ``q q* = (q . q) e``.

    Examples
    --------
    >>> print(conjugate([1.0, 2.0, 3.0, 4.0]))
    [ 1. -2. -3. -4.]
    """
    q = _as_array(q, "q", 4)
    out = -q
    out[..., 0] = q[..., 0]
    return out


def dot(p, q) -> np.ndarray:
    """Bilinear dot product ``p . q = sum_k p_k q_k`` (Rev (46)), no conjugation.

    Parameters
    ----------
    p, q : array_like, shape (..., 4)
        Real or complex quaternions.

    Returns
    -------
    ndarray, shape (...)

    References
    ----------
    Rev (46), (52), (54).

    Examples
    --------
    >>> print(dot([1, 2, 3, 4], [1, 0, 0, 1]))
    5.0
    """
    p = _as_array(p, "p", 4)
    q = _as_array(q, "q", 4)
    return np.einsum("...k,...k->...", p, q)


def norm(q) -> np.ndarray:
    """Euclidean norm ``sqrt(sum |q_k|^2)`` (Rev (47); Hermitian for complex input).

    Parameters
    ----------
    q : array_like, shape (..., 4)

    Returns
    -------
    ndarray of float, shape (...)

    References
    ----------
    Rev (47).

    Examples
    --------
    >>> print(norm([1.0, 1.0, 1.0, 1.0]))
    2.0
    """
    q = _as_array(q, "q", 4)
    return np.linalg.norm(q, axis=-1)


def normalize(q) -> np.ndarray:
    """Scale quaternions to unit Euclidean norm.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Non-zero, finite quaternions (real or complex; complex input is divided
        by its Hermitian norm).

    Returns
    -------
    ndarray, shape (..., 4)

    Raises
    ------
    ValueError
        If any quaternion is zero or not finite.

    References
    ----------
    Rev (47); IJCV section 8.1 and footnote 15 (nearest unit quaternion).

    Examples
    --------
    >>> print(normalize([0.0, 0.0, 3.0, 4.0]))
    [0.  0.  0.6 0.8]
    """
    return _normalize(q, "q")


def _normalize(q, name: str) -> np.ndarray:
    """:func:`normalize`, the messages naming the caller's argument ``name``."""
    q = _as_array(q, name, 4)
    if not np.all(np.isfinite(q)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    # Scale by the largest component first so that tiny or huge inputs neither
    # underflow nor overflow in the sum of squares.
    scale = np.max(np.abs(q), axis=-1, keepdims=True)
    if np.any(scale == 0):
        raise ValueError(f"{name} must be non-zero to be normalised")
    s = q / scale
    return s / np.linalg.norm(s, axis=-1, keepdims=True)


def left_matrix(q) -> np.ndarray:
    """4x4 matrix ``L(q)`` of left multiplication: ``q p = L(q) @ p``.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Real or complex quaternions.

    Returns
    -------
    ndarray, shape (..., 4, 4)
        ``L(q*) = L(q)^T``; for unit real ``q`` it is orthogonal.

    References
    ----------
    Rev (48); Horn, J. Opt. Soc. Am. A 4 (1987) section 3.3.

    Examples
    --------
    >>> q, p = np.array([1.0, 2, 3, 4]), np.array([0.5, -1, 2, 0])
    >>> bool(np.allclose(left_matrix(q) @ p, multiply(q, p)))
    True
    """
    q = _as_array(q, "q", 4)
    w, x, y, z = _vec(q)
    rows = [
        [w, -x, -y, -z],
        [x, w, -z, y],
        [y, z, w, -x],
        [z, -y, x, w],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def right_matrix(q) -> np.ndarray:
    """4x4 matrix ``R(q)`` of right multiplication: ``p q = R(q) @ p``.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Real or complex quaternions.

    Returns
    -------
    ndarray, shape (..., 4, 4)
        ``R(q*) = R(q)^T``; left and right matrices commute.

    References
    ----------
    Rev (48); Horn, J. Opt. Soc. Am. A 4 (1987) section 3.3.

    Examples
    --------
    >>> q, p = np.array([1.0, 2, 3, 4]), np.array([0.5, -1, 2, 0])
    >>> bool(np.allclose(right_matrix(q) @ p, multiply(p, q)))
    True
    """
    q = _as_array(q, "q", 4)
    w, x, y, z = _vec(q)
    rows = [
        [w, -x, -y, -z],
        [x, w, z, -y],
        [y, -z, w, x],
        [z, y, -x, w],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def pure(v) -> np.ndarray:
    """Purely imaginary quaternion ``(0, v)`` from a 3-vector (Rev (3)).

    Parameters
    ----------
    v : array_like, shape (..., 3)
        Real or complex vectors.

    Returns
    -------
    ndarray, shape (..., 4)

    References
    ----------
    Rev (3); IJCV (42).

    Examples
    --------
    >>> print(pure([1.0, 2.0, 3.0]))
    [0. 1. 2. 3.]
    """
    v = _as_array(v, "v", 3)
    out = np.zeros(v.shape[:-1] + (4,), dtype=v.dtype)
    out[..., 1:] = v
    return out


def vector_part(q) -> np.ndarray:
    """Vector part ``(x, y, z)`` of quaternions.

    Parameters
    ----------
    q : array_like, shape (..., 4)

    Returns
    -------
    ndarray, shape (..., 3)

    References
    ----------
    Rev (44).

    Examples
    --------
    >>> print(vector_part([1.0, 2.0, 3.0, 4.0]))
    [2. 3. 4.]
    """
    q = _as_array(q, "q", 4)
    return q[..., 1:].copy()


def cross(a, b) -> np.ndarray:
    """Cross products of 3-vectors, broadcast over leading axes.

    The same formula as ``numpy.cross`` (``a1 b2 - a2 b1``, ...), so the
    same values to the last bit, without its axis handling: about 10x faster
    on the arrays of a few thousand rays that the iterative schemes use.

    Examples
    --------
    >>> print(cross([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]))
    [0. 0. 1.]
    """
    a = np.asarray(a)
    b = np.asarray(b)
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def rotate(q, v) -> np.ndarray:
    """Rotate vectors: ``v' = q v q* / (q . q)`` (IJCV (42)-(43), Rev (61)).

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Rotation quaternions (need not be unit; only the projective class of
        ``q`` matters).  Real or complex.
    v : array_like, shape (..., 3)
        Vectors; broadcast against ``q`` over leading axes.

    Returns
    -------
    ndarray, shape (..., 3)

    Raises
    ------
    ValueError
        If a ``q`` has ``q . q = 0`` (zero, or complex isotropic).

    Notes
    -----
    Conventions: In relori ``rotate(q, l)`` maps a left-camera vector ``l`` into the right
    camera frame, ``l' = q l q*``.  ``rotate(q, v) == rotate(-q, v)``.

    References
    ----------
    IJCV (42)-(43); Rev (59)-(61).

    Examples
    --------
    >>> q = from_axis_angle([0, 0, 1], np.pi / 2)   # 90 degrees about z
    >>> print(np.round(rotate(q, [1.0, 0.0, 0.0]), 12) + 0.0)
    [0. 1. 0.]
    """
    q = _as_array(q, "q", 4)
    v = _as_array(v, "v", 3)
    w = q[..., :1]
    u = q[..., 1:]
    qq = np.sum(q * q, axis=-1, keepdims=True)
    _check_nonzero(qq[..., 0], "q")
    # IJCV (43): (w^2 - u.u) v + 2 (u.v) u + 2 w (u x v)
    uv = np.sum(u * v, axis=-1, keepdims=True)
    uu = np.sum(u * u, axis=-1, keepdims=True)
    out = (w * w - uu) * v + 2.0 * uv * u + 2.0 * w * cross(u, v)
    return out / qq


def to_matrix(q, *, normalize: bool = True) -> np.ndarray:
    """Rotation matrix of IJCV (53) from quaternions.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Quaternions ``[w, x, y, z]``; real or complex.
    normalize : bool, default True
        Divide by ``q . q`` so that the result is the rotation of the
        projective class of ``q`` (orthonormal for real ``q``).  With ``False``
        the raw homogeneous quadratic form of IJCV (53) is returned, which
        equals ``(q . q) R``.

    Returns
    -------
    ndarray, shape (..., 3, 3)
        ``R`` with ``R @ v == rotate(q, v)``.

    Raises
    ------
    ValueError
        With ``normalize``, if a ``q`` has ``q . q = 0`` (zero, or complex
        isotropic): it defines no rotation.

    Notes
    -----
    Conventions: ``R(q) = R(-q)``; ``R(p q) = R(p) R(q)``; in relori ``l' = R(q) l`` maps
    left-camera vectors into the right frame.

    References
    ----------
    IJCV (53); Rev (61).

    Examples
    --------
    >>> R = to_matrix(from_axis_angle([0, 0, 1], np.pi / 2))
    >>> print(np.round(R, 12) + 0.0)
    [[ 0. -1.  0.]
     [ 1.  0.  0.]
     [ 0.  0.  1.]]
    """
    q = _as_array(q, "q", 4)
    w, x, y, z = _vec(q)
    ww, xx, yy, zz = w * w, x * x, y * y, z * z
    R = np.stack(
        [
            np.stack([ww + xx - yy - zz, 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (y * x + w * z), ww - xx + yy - zz, 2 * (y * z - w * x)], -1),
            np.stack([2 * (z * x - w * y), 2 * (z * y + w * x), ww - xx - yy + zz], -1),
        ],
        axis=-2,
    )
    if normalize:
        qq = ww + xx + yy + zz
        _check_nonzero(qq, "q")
        R = R / qq[..., None, None]
    return R


def from_matrix(R, *, atol: float = 1e-6) -> np.ndarray:
    """Unit quaternion of a rotation matrix, accurate for every rotation.

    Uses Shepperd's method: of the four expressions ``4 w^2 = 1 + tr R``,
    ``4 x^2 = 1 + R00 - R11 - R22`` (and cyclic), the largest is taken as the
    pivot and the other components follow from sums and differences of
    off-diagonal entries.  The pivot is at least 1/4 in magnitude, so there is no
    cancellation, including at and near 180 degrees.  Vectorised: all four
    branches are evaluated and selected per matrix.

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
        Real rotation matrices (orthonormal, ``det R = +1``).
    atol : float, default 1e-6
        Tolerance of the check ``|R^T R - I| <= atol`` and ``|det R - 1| <= atol``.
        Pass ``atol=np.inf`` to skip the check.

    Returns
    -------
    ndarray, shape (..., 4)
        Unit quaternions in :func:`canonical` sign, so ``to_matrix(q) == R``.

    Raises
    ------
    ValueError
        If ``R`` has the wrong shape, is complex, not finite, or not a rotation
        matrix within ``atol``.

    References
    ----------
    Shepperd (1978); Horn, J. Opt. Soc. Am. A 4 (1987) and Rev section 1.1 on
    numerically stable conversions; IJCV (53).

    Examples
    --------
    >>> q = from_axis_angle([1.0, 1.0, 0.0], np.pi)  # a half turn
    >>> print(np.round(from_matrix(to_matrix(q)), 12) + 0.0)
    [0.         0.70710678 0.70710678 0.        ]
    """
    R = np.asarray(R)
    if R.ndim < 2 or R.shape[-2:] != (3, 3):
        raise ValueError(f"R must have shape (..., 3, 3), got shape {R.shape}")
    if np.iscomplexobj(R):
        raise ValueError("R must be real, got a complex array")
    R = R.astype(np.float64, copy=False)
    if not np.all(np.isfinite(R)):
        raise ValueError("R must be finite (no NaN or inf)")
    if np.isfinite(atol):
        ortho = np.max(
            np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)), axis=(-2, -1), initial=0.0
        )
        det = np.linalg.det(R)
        if np.any(ortho > atol) or np.any(np.abs(det - 1.0) > atol):
            raise ValueError(
                "R must be a rotation matrix (orthonormal with det +1) within "
                f"atol={atol}; worst |R^T R - I| = {np.max(ortho):.3g}, "
                f"det range [{np.min(det):.6g}, {np.max(det):.6g}]"
            )
    r00, r01, r02 = R[..., 0, 0], R[..., 0, 1], R[..., 0, 2]
    r10, r11, r12 = R[..., 1, 0], R[..., 1, 1], R[..., 1, 2]
    r20, r21, r22 = R[..., 2, 0], R[..., 2, 1], R[..., 2, 2]
    # 4 * component^2 for each component; each row below is 4 * pivot * q.
    cand = np.stack(
        [
            np.stack([1 + r00 + r11 + r22, r21 - r12, r02 - r20, r10 - r01], -1),
            np.stack([r21 - r12, 1 + r00 - r11 - r22, r01 + r10, r02 + r20], -1),
            np.stack([r02 - r20, r01 + r10, 1 - r00 + r11 - r22, r12 + r21], -1),
            np.stack([r10 - r01, r02 + r20, r12 + r21, 1 - r00 - r11 + r22], -1),
        ],
        axis=-2,
    )  # (..., 4 branches, 4 components)
    diag = np.stack(
        [1 + r00 + r11 + r22, 1 + r00 - r11 - r22, 1 - r00 + r11 - r22, 1 - r00 - r11 + r22],
        -1,
    )
    k = np.argmax(diag, axis=-1)
    q = np.take_along_axis(cand, k[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return canonical(q)


def canonical(q, *, atol: float = 1e-12) -> np.ndarray:
    """Pick the sign of ``q`` or ``-q`` (same rotation) by a fixed rule.

    Rule (IJCV section 9.1, "the first non-zero component ... is positive"):
    the first component, in the order ``w, x, y, z``, whose magnitude exceeds
    ``atol * |q|`` is made positive.  In particular every rotation by less than
    180 degrees gets ``w > 0``.  The tolerance keeps half turns stable, where
    ``w`` is zero up to rounding and its sign is noise.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Real quaternions (need not be unit; the norm is unchanged).
    atol : float, default 1e-12
        Relative threshold below which a component counts as zero.

    Returns
    -------
    ndarray, shape (..., 4)

    Raises
    ------
    ValueError
        If ``q`` is complex (a complex projective class has no sign rule).

    Notes
    -----
    Conventions: ``canonical(q) == canonical(-q)`` except for quaternions with a component
    within ``atol * |q|`` of the threshold.

    References
    ----------
    IJCV (55) and section 9.1.

    Examples
    --------
    >>> print(canonical([-0.5, 0.5, -0.5, 0.5]))
    [ 0.5 -0.5  0.5 -0.5]
    >>> print(canonical([0.0, -1.0, 0.0, 0.0]))
    [0. 1. 0. 0.]
    """
    q = _as_array(q, "q", 4, allow_complex=False)
    thresh = atol * np.linalg.norm(q, axis=-1, keepdims=True)
    significant = np.abs(q) > thresh
    first = np.argmax(significant, axis=-1)
    lead = np.take_along_axis(q, first[..., None], axis=-1)
    sign = np.where(lead < 0, -1.0, 1.0)
    return q * sign + 0.0  # + 0.0 turns -0.0 into 0.0


def from_axis_angle(axis, angle) -> np.ndarray:
    """Unit quaternion ``(cos(angle/2), sin(angle/2) axis/|axis|)`` (IJCV (41)).

    Parameters
    ----------
    axis : array_like, shape (..., 3)
        Rotation axes, non-zero (normalised internally).
    angle : array_like, shape (...)
        Rotation angles in radians (right-hand rule); broadcast against the
        leading shape of ``axis``.

    Returns
    -------
    ndarray, shape (..., 4)

    Raises
    ------
    ValueError
        If an axis is zero or an input is not finite.

    References
    ----------
    IJCV (41); Rev (70).

    Examples
    --------
    >>> print(np.round(from_axis_angle([0, 0, 2.0], np.pi), 12) + 0.0)
    [0. 0. 0. 1.]
    """
    axis = _as_array(axis, "axis", 3, allow_complex=False)
    angle = np.asarray(angle, dtype=float)
    if not (np.all(np.isfinite(axis)) and np.all(np.isfinite(angle))):
        raise ValueError("axis and angle must be finite")
    scale = np.max(np.abs(axis), axis=-1, keepdims=True)
    if np.any(scale == 0):
        raise ValueError("axis must be non-zero")
    a = axis / scale
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    half = 0.5 * angle[..., None]
    v = np.sin(half) * a
    w = np.broadcast_to(np.cos(half), v.shape[:-1] + (1,))
    return np.concatenate([w, v], axis=-1)


def to_axis_angle(q):
    """Axis and angle of the rotation represented by ``q``.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Non-zero real quaternions (normalised internally; ``q`` and ``-q``
        give the same result).

    Returns
    -------
    axis : ndarray, shape (..., 3)
        Unit axes.  For the identity (angle 0) the axis is ``[1, 0, 0]`` by
        convention.
    angle : ndarray, shape (...)
        Angles in ``[0, pi]``, computed as ``2 atan2(|v|, |w|)`` (accurate at
        both ends of the range).

    References
    ----------
    IJCV (41); Rev (66)-(70).

    Examples
    --------
    >>> axis, angle = to_axis_angle(from_axis_angle([0, 1, 0], -0.5))
    >>> print(np.round(axis, 12) + 0.0, round(float(angle), 12))
    [ 0. -1.  0.] 0.5
    """
    q = normalize(_as_array(q, "q", 4, allow_complex=False))
    w = q[..., 0]
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1)
    angle = 2.0 * np.arctan2(s, np.abs(w))
    sign = np.where(w < 0, -1.0, 1.0)[..., None]
    safe = np.where(s > 0, s, 1.0)[..., None]
    axis = np.where(s[..., None] > 0, sign * v / safe, np.array([1.0, 0.0, 0.0]))
    return axis, angle


_FORMS = ("sqrt", "normalized", "exact")


def incremental(delta_omega, form: str = "normalized") -> np.ndarray:
    """Unit quaternion of a small rotation vector ``delta_omega`` (IJCV (44)-(47)).

    Parameters
    ----------
    delta_omega : array_like, shape (..., 3)
        Rotation vectors (axis times angle, radians).
    form : {"normalized", "sqrt", "exact"}, default "normalized"
        ``"sqrt"``: IJCV (46), ``(sqrt(1 - |dw|^2/4), dw/2)``, defined only for
        ``|dw| <= 2``.
        ``"normalized"``: IJCV (47), ``(1, dw/2) / sqrt(1 + |dw|^2/4)``,
        defined for every ``dw``.
        ``"exact"``: ``(cos(|dw|/2), sin(|dw|/2) dw/|dw|)``, the rotation by
        exactly ``|dw|``.
        All three agree with IJCV (44), ``1 + dw/2``, to first order.

    Returns
    -------
    ndarray, shape (..., 4)
        Unit quaternions with ``w >= 0``.

    Raises
    ------
    ValueError
        If ``form`` is unknown, ``delta_omega`` is not finite, or
        ``form="sqrt"`` and some ``|delta_omega| > 2``.

    References
    ----------
    IJCV (44)-(47).

    Examples
    --------
    >>> print(incremental([0.0, 0.0, 0.2], form="sqrt"))
    [0.99498744 0.         0.         0.1       ]
    """
    dw = _as_array(delta_omega, "delta_omega", 3, allow_complex=False)
    if form not in _FORMS:
        raise ValueError(f"form must be one of {_FORMS}, got {form!r}")
    if not np.all(np.isfinite(dw)):
        raise ValueError("delta_omega must be finite")
    n2 = np.sum(dw * dw, axis=-1, keepdims=True)
    if form == "sqrt":
        if np.any(n2 > 4.0):
            raise ValueError(
                'delta_omega must have norm <= 2 for form="sqrt" (IJCV (46)); '
                f"largest norm is {float(np.sqrt(np.max(n2))):.6g}"
            )
        return np.concatenate([np.sqrt(1.0 - 0.25 * n2), 0.5 * dw], axis=-1)
    if form == "normalized":
        return np.concatenate([np.ones_like(n2), 0.5 * dw], axis=-1) / np.sqrt(
            1.0 + 0.25 * n2
        )
    theta = np.sqrt(n2)
    # sin(theta/2)/theta, with its series near 0
    small = theta < 1e-4
    safe = np.where(small, 1.0, theta)
    sinc = np.where(small, 0.5 - n2 / 48.0, np.sin(0.5 * safe) / safe)
    return np.concatenate([np.cos(0.5 * theta), sinc * dw], axis=-1)


def update(q, delta_omega, form: str = "normalized") -> np.ndarray:
    """Apply an incremental rotation: ``q_new = dq q`` (IJCV (45)), renormalised.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Current rotations (real).
    delta_omega : array_like, shape (..., 3)
        Rotation vectors in the *right* (output) frame, as in IJCV (20):
        ``l'' = l' + dw x l'``.
    form : {"normalized", "sqrt", "exact"}, default "normalized"
        See :func:`incremental`.

    Returns
    -------
    ndarray, shape (..., 4)
        Unit quaternions (the sign follows ``q``; not canonicalised).

    References
    ----------
    IJCV (20), (44)-(47).

    Examples
    --------
    >>> q = update([1.0, 0, 0, 0], [0.0, 0.0, np.pi / 2], form="exact")
    >>> print(np.round(rotate(q, [1.0, 0.0, 0.0]), 12) + 0.0)
    [0. 1. 0.]
    """
    q = _as_array(q, "q", 4, allow_complex=False)
    return normalize(multiply(incremental(delta_omega, form=form), q))


def random(size=None, rng=None) -> np.ndarray:
    """Unit quaternions distributed uniformly on the 3-sphere (uniform rotations).

    Normalised standard-normal 4-vectors (the Gaussian is rotation invariant),
    so the rotations are uniform (Haar) in SO(3).  Both signs occur; apply
    :func:`canonical` for a fixed hemisphere.

    Parameters
    ----------
    size : None, int or tuple of int
        Leading shape: ``None`` gives shape (4,), ``n`` gives (n, 4), a tuple
        ``s`` gives ``s + (4,)``.
    rng : None, int, SeedSequence or numpy.random.Generator
        Source of randomness (see :func:`as_generator`).

    Returns
    -------
    ndarray, shape ``size + (4,)``

    References
    ----------
    IJCV section 9.2 and Rev section 2.3 (random starting rotations).

    Examples
    --------
    >>> q = random(5, rng=0)
    >>> q.shape, bool(np.allclose(norm(q), 1.0))
    ((5, 4), True)
    >>> bool(np.array_equal(q, random(5, rng=0)))
    True
    """
    gen = as_generator(rng)
    if size is None:
        shape: tuple = ()
    elif isinstance(size, numbers.Integral):
        shape = (int(size),)
    else:
        shape = tuple(int(s) for s in size)
    if any(s < 0 for s in shape):
        raise ValueError(f"size must be non-negative, got {size}")
    while True:
        g = gen.standard_normal(shape + (4,))
        n = np.linalg.norm(g, axis=-1, keepdims=True)
        if np.all(n > 1e-12):  # probability of failure ~ 1e-48
            return g / n


def angle_between(p, q) -> np.ndarray:
    """Angle of the rotation taking ``q`` to ``p``, in ``[0, pi]``; sign-invariant.

    Computed as ``2 atan2(|vec(p q*)|, |p . q|)``, accurate for small and large
    angles; ``angle_between(p, q) == angle_between(-p, q)``.

    Parameters
    ----------
    p, q : array_like, shape (..., 4)
        Non-zero real quaternions (normalised internally); broadcast.

    Returns
    -------
    ndarray, shape (...)
        Radians.

    References
    ----------
    Rev (66)-(70).

    Examples
    --------
    >>> p = from_axis_angle([1, 0, 0], 0.3)
    >>> q = from_axis_angle([1, 0, 0], -0.2)
    >>> print(round(float(angle_between(p, -q)), 12))
    0.5
    """
    p = _normalize(_as_array(p, "p", 4, allow_complex=False), "p")
    q = _normalize(_as_array(q, "q", 4, allow_complex=False), "q")
    rel = multiply(p, conjugate(q))
    return 2.0 * np.arctan2(np.linalg.norm(rel[..., 1:], axis=-1), np.abs(rel[..., 0]))
