"""Correspondences from real images: ground-truth disparities and SIFT feature matches.

Two sources of pixel correspondences between a left and a right image,
turned into :class:`~relori.rays.RayPairs` through the intrinsic matrices of
the two cameras:

* :func:`disparity_correspondences` -- from a ground-truth disparity map of
  a rectified pair: the left pixel ``(x, y)`` with finite disparity ``D``
  matches the right pixel ``(x - D, y)``.  Rows are shared, so these pairs
  have no vertical parallax at all: they are exactly consistent with
  ``R = I`` and ``b`` along ``+x`` (the exact case).
* :func:`match_features` -- SIFT keypoints (sub-pixel positions) matched by
  nearest descriptor with Lowe's ratio test; real measurement noise and a
  share of wrong matches, for :func:`relori.estimate.relative_orientation`
  with ``robust=True``.

:func:`load_motorcycle` loads the Middlebury 2014 "Motorcycle" pair that
scikit-image ships (``skimage.data.stereo_motorcycle()``, 4x down-sampled)
with its calibration, and :func:`check_matches` labels matches against a
ground-truth disparity map.

scikit-image is an optional dependency (the ``images`` extra: ``pip install
'relori[images]'``), imported only by the functions that need it
(:func:`load_motorcycle`, :func:`match_features`);
:func:`disparity_correspondences` and :func:`check_matches` need numpy only.

Conventions
-----------
* Pixel coordinates are ``(x, y) = (column, row)``, with the centre of the
  top-left pixel at ``(0, 0)`` (array index ``[y, x]``), as in the
  disparity maps; a pixel's ray is ``K^-1 (x, y, 1)``
  (:func:`relori.rays.from_pixels`).
* A disparity map ``D`` belongs to the left image: left pixel ``(x, y)``
  corresponds to right pixel ``(x - D[y, x], y)``; missing values are
  ``inf`` (Middlebury's convention; NaN is treated the same).
* For the rectified pair the right camera sits at ``+baseline`` along the
  left camera's ``x`` axis with the same orientation, so the true relative
  orientation in relori's conventions (``b`` in the right frame, from the
  left projection centre to the right one; ``P_r = R P_l - b``) is
  ``q = [1, 0, 0, 0]`` and ``b = [1, 0, 0]`` (unit): a point at ``X`` in the
  left frame is at ``X - baseline`` in the right frame.  With principal
  points ``cx_l``, ``cx_r = cx_l + doffs`` and focal length ``f``, the depth
  is ``Z = f * baseline / (D + doffs)``.

References
----------
D. Scharstein, H. Hirschmüller, Y. Kitajima, G. Krathwohl, N. Nesic, X.
Wang and P. Westling, "High-resolution stereo datasets with
subpixel-accurate ground truth", GCPR 2014 (the Middlebury 2014 data).
D.G. Lowe, "Distinctive image features from scale-invariant keypoints",
IJCV 60 (2004) 91-110 (SIFT, the ratio test).
IJCV: B.K.P. Horn, "Relative Orientation", IJCV 4 (1990) 59-78, section 1
(rays from image points and the interior orientation).
"""

from __future__ import annotations

import dataclasses
import importlib
import numbers

import numpy as np

from relori import quaternion as quat
from relori.rays import RayPairs, _validate_K, _validate_pixels, from_pixels

__all__ = [
    "MOTORCYCLE_CALIBRATION",
    "Correspondences",
    "MatchCheck",
    "StereoPair",
    "check_matches",
    "disparity_correspondences",
    "load_motorcycle",
    "match_features",
    "motorcycle_intrinsics",
]

#: Calibration of the 4x down-sampled Middlebury 2014 "Motorcycle" pair shipped by
#: scikit-image (from the docstring of ``skimage.data.stereo_motorcycle``): focal
#: length and left principal point in pixels, the right principal point's shift
#: ``doffs`` in x (pixels), and the baseline in millimetres.
MOTORCYCLE_CALIBRATION = {
    "focal_px": 994.978,
    "cx": 311.193,
    "cy": 254.877,
    "doffs": 31.086,
    "baseline_mm": 193.001,
}

_EXTRA_HINT = ("relori.images needs scikit-image for this: install the 'images' extra, "
               "pip install 'relori[images]' (or pip install scikit-image)")


def _skimage(module: str):
    """Import a scikit-image module lazily, with an ImportError naming the extra."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise ImportError(f"{_EXTRA_HINT}; importing {module} failed: {exc}") from exc


# ---------------------------------------------------------------------------
# containers


@dataclasses.dataclass(frozen=True, eq=False)
class Correspondences:
    """Pixel correspondences between two images and their ray pairs.

    Attributes
    ----------
    left_px, right_px : ndarray, shape (n, 2)
        Pixel coordinates ``(x, y)`` in the left and right image.
    rays : RayPairs
        ``K_left^-1 (x, y, 1)`` and ``K_right^-1 (x', y', 1)``, normalised.
    K_left, K_right : ndarray, shape (3, 3)
        The intrinsic matrices used.
    source : str
        ``"disparity"`` or ``"sift"``.
    score : ndarray, shape (n,)
        Per match: the disparity (``"disparity"``) or the ratio of the
        nearest to the second-nearest descriptor distance (``"sift"``;
        smaller is more distinctive).
    index : ndarray of int, shape (n, 2) or None
        ``"sift"``: indices of the matched left and right keypoints.
    seed : int or None
        The int seed of a random subsample, if any.

    Notes
    -----
    Conventions: see the module docstring; all arrays are read-only.
    """

    left_px: np.ndarray
    right_px: np.ndarray
    rays: RayPairs
    K_left: np.ndarray
    K_right: np.ndarray
    source: str
    score: np.ndarray
    index: np.ndarray | None = None
    seed: int | None = None

    @property
    def n(self) -> int:
        """Number of correspondences."""
        return self.rays.n

    def __len__(self) -> int:
        return self.n

    def __repr__(self) -> str:
        return f"Correspondences(n={self.n}, source={self.source!r})"

    def subset(self, indices) -> "Correspondences":
        """The correspondences selected by integer indices or a boolean mask.

        Examples
        --------
        >>> K = np.array([[100.0, 0, 5], [0, 100, 5], [0, 0, 1]])
        >>> c = disparity_correspondences(np.full((2, 3), 2.0), K)
        >>> len(c.subset([0, 5])), len(c.subset(c.left_px[:, 1] == 0))
        (2, 3)
        """
        idx = np.asarray(indices)
        if idx.dtype == bool and idx.shape != (self.n,):
            raise ValueError(f"indices as a boolean mask must have shape ({self.n},), got {idx.shape}")
        rays = self.rays.subset(idx)
        return dataclasses.replace(
            self, left_px=_readonly(self.left_px[idx]), right_px=_readonly(self.right_px[idx]),
            rays=rays, score=_readonly(self.score[idx]),
            index=None if self.index is None else _readonly(self.index[idx]))


@dataclasses.dataclass(frozen=True, eq=False)
class StereoPair:
    """A calibrated, rectified stereo pair with ground-truth disparities.

    Attributes
    ----------
    left, right : ndarray, shape (H, W, 3), uint8
        The images.
    disparity : ndarray, shape (H, W), float
        Ground-truth disparity of the left image; ``inf`` where unknown.
    K_left, K_right : ndarray, shape (3, 3)
        Intrinsic matrices (pixels).
    baseline : float
        Distance between the projection centres (millimetres).
    q_true : ndarray, shape (4,)
        True rotation, left frame -> right frame: the identity (rectified).
    b_true : ndarray, shape (3,)
        True unit baseline in the right frame, left centre -> right centre:
        ``[1, 0, 0]``.
    name : str

    Notes
    -----
    Conventions: see the module docstring.
    """

    left: np.ndarray
    right: np.ndarray
    disparity: np.ndarray
    K_left: np.ndarray
    K_right: np.ndarray
    baseline: float
    q_true: np.ndarray
    b_true: np.ndarray
    name: str

    def depth(self) -> np.ndarray:
        """Depth ``Z = f * baseline / (D + doffs)`` of every left pixel (inf where unknown).

        ``doffs = K_right[0, 2] - K_left[0, 2]``; same unit as ``baseline``.
        """
        doffs = self.K_right[0, 2] - self.K_left[0, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            z = self.K_left[0, 0] * self.baseline / (self.disparity + doffs)
        return np.where(np.isfinite(self.disparity), z, np.inf)


@dataclasses.dataclass(frozen=True, eq=False)
class MatchCheck:
    """Matches labelled against a ground-truth disparity map (:func:`check_matches`).

    Attributes
    ----------
    vertical_parallax : ndarray, shape (n,)
        ``y_right - y_left`` (pixels): the distance from the true epipolar
        line of a rectified pair.
    disparity_error : ndarray, shape (n,)
        Smallest ``|x_left - D - x_right|`` over the ground-truth disparities
        ``D`` of the left pixels within ``radius`` of the left point (pixels);
        inf where none is known.
    is_known : ndarray of bool, shape (n,)
        A ground-truth disparity was available.
    is_correct : ndarray of bool, shape (n,)
        Known, ``|vertical_parallax| <= tol`` and ``disparity_error <= tol``.
    is_off_epipolar : ndarray of bool, shape (n,)
        ``|vertical_parallax| > tol``: wrong, and detectable by relative
        orientation (whatever the ground-truth disparity says).
    is_on_epipolar_wrong : ndarray of bool, shape (n,)
        Known, on the epipolar line (``|vertical_parallax| <= tol``) but at
        the wrong disparity: wrong, and undetectable by relative orientation
        (any point on the epipolar line satisfies the coplanarity condition).
    tol : float
    radius : int
    """

    vertical_parallax: np.ndarray
    disparity_error: np.ndarray
    is_known: np.ndarray
    is_correct: np.ndarray
    is_off_epipolar: np.ndarray
    is_on_epipolar_wrong: np.ndarray
    tol: float
    radius: int

    def counts(self) -> dict:
        """Numbers of matches in each class."""
        return {"n": int(self.is_known.size), "known": int(self.is_known.sum()),
                "correct": int(self.is_correct.sum()),
                "off_epipolar": int(self.is_off_epipolar.sum()),
                "on_epipolar_wrong": int(self.is_on_epipolar_wrong.sum()),
                "unknown_on_epipolar": int((~self.is_known & ~self.is_off_epipolar).sum())}


def _readonly(a) -> np.ndarray:
    a = np.array(a)
    a.setflags(write=False)
    return a


# ---------------------------------------------------------------------------
# the Motorcycle pair


def motorcycle_intrinsics():
    """Intrinsic matrices ``(K_left, K_right)`` of scikit-image's Motorcycle pair.

    Returns
    -------
    K_left, K_right : ndarray, shape (3, 3)
        ``[[f, 0, cx], [0, f, cy], [0, 0, 1]]`` with the values of
        :data:`MOTORCYCLE_CALIBRATION`; the right principal point is at
        ``cx + doffs``.

    Examples
    --------
    >>> Kl, Kr = motorcycle_intrinsics()
    >>> round(float(Kr[0, 2] - Kl[0, 2]), 6), float(Kl[0, 0]), float(Kl[1, 2])
    (31.086, 994.978, 254.877)
    """
    c = MOTORCYCLE_CALIBRATION
    f, cx, cy = c["focal_px"], c["cx"], c["cy"]
    K_left = np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])
    K_right = K_left.copy()
    K_right[0, 2] = cx + c["doffs"]
    return K_left, K_right


def load_motorcycle() -> StereoPair:
    """The Middlebury 2014 "Motorcycle" pair shipped by scikit-image, with its calibration.

    Reads ``skimage.data.stereo_motorcycle()`` (files inside the scikit-image
    wheel; no download) -- left and right images (500 x 741, 4x
    down-sampled) and the left ground-truth disparity map (``inf`` where
    unknown) -- and attaches :func:`motorcycle_intrinsics`, the baseline and
    the true orientation (``R = I``, ``b = [1, 0, 0]``).

    Returns
    -------
    StereoPair

    Raises
    ------
    ImportError
        Without scikit-image (the ``images`` extra).

    Notes
    -----
    Conventions: see the module docstring.  The disparities are those of
    the left image: left ``(x, y)`` matches right ``(x - D, y)`` (checked
    against the images in ``tests/relori/test_images.py``).

    References
    ----------
    Scharstein et al., GCPR 2014.
    """
    data = _skimage("skimage.data")
    left, right, disp = data.stereo_motorcycle()
    disp = np.asarray(disp, dtype=float)
    disp = np.where(np.isfinite(disp), disp, np.inf)
    K_left, K_right = motorcycle_intrinsics()
    return StereoPair(
        left=_readonly(left), right=_readonly(right), disparity=_readonly(disp),
        K_left=_readonly(K_left), K_right=_readonly(K_right),
        baseline=MOTORCYCLE_CALIBRATION["baseline_mm"],
        q_true=_readonly(np.array([1.0, 0.0, 0.0, 0.0])), b_true=_readonly(np.array([1.0, 0.0, 0.0])),
        name="Middlebury 2014 Motorcycle (scikit-image, 4x down-sampled)",
    )


# ---------------------------------------------------------------------------
# correspondences from a disparity map


def _validate_disparity(disparity) -> np.ndarray:
    a = np.asarray(disparity)
    if a.dtype == object or not np.issubdtype(a.dtype, np.number) or np.iscomplexobj(a):
        raise ValueError("disparity must be a real numeric array of shape (H, W)")
    a = a.astype(float)
    if a.ndim != 2 or a.size == 0:
        raise ValueError(f"disparity must have shape (H, W), got shape {a.shape}")
    return a


def disparity_correspondences(disparity, K_left, K_right=None, *, n=None, rng=None,
                              mask=None) -> Correspondences:
    """Correspondences of every pixel with a finite ground-truth disparity.

    Left pixel ``(x, y)`` with finite disparity ``D = disparity[y, x]``
    corresponds to right pixel ``(x - D, y)``; both become rays through the
    intrinsic matrices (:func:`relori.rays.from_pixels`).

    Parameters
    ----------
    disparity : array_like, shape (H, W)
        Disparity of the left image, in pixels; ``inf`` (or NaN) where
        unknown.
    K_left : array_like, shape (3, 3)
        Intrinsic matrix of the left camera, ``[[fx, s, cx], [0, fy, cy],
        [0, 0, 1]]`` with positive focal lengths ``fx, fy``.
    K_right : array_like, shape (3, 3), optional
        Of the right camera (default ``K_left``).
    n : int, optional
        Keep a random sample of ``n`` of the valid pixels (without
        replacement, drawn from ``rng``); all of them, in row-major order,
        by default.
    rng : None, int, SeedSequence or numpy.random.Generator
        Source of the sample; same seed, same sample.
    mask : array_like of bool, shape (H, W), optional
        Use only these pixels (and only where the disparity is finite).

    Returns
    -------
    Correspondences
        ``source = "disparity"``, ``score`` = the disparities.

    Raises
    ------
    ValueError
        Naming the argument: ``disparity`` not a real (H, W) array, ``mask``
        of another shape, ``n`` not a positive int or larger than the number
        of valid pixels, no valid pixel, bad ``K`` (not a finite real
        upper-triangular 3x3 matrix, a focal length that is not positive,
        singular).

    Notes
    -----
    Conventions: see the module docstring.  For a rectified pair (equal
    rotation, ``K`` with the same ``f`` and ``cy``) the rays of every pair
    satisfy the coplanarity condition with ``q = 1`` and ``b = [1, 0, 0]``
    exactly, whatever the disparity: ``l`` and ``r`` have the same
    ``y / z``, so ``[b l r] = l_y r_z - l_z r_y = 0``.

    References
    ----------
    IJCV section 1 and (1) (coplanarity); Scharstein et al., GCPR 2014.

    Examples
    --------
    >>> from relori.coplanarity import triple_products
    >>> D = np.array([[1.5, np.inf, 2.0], [3.0, 2.5, np.inf]])
    >>> K = np.array([[100.0, 0, 1], [0, 100, 1], [0, 0, 1]])
    >>> c = disparity_correspondences(D, K)
    >>> print(c.left_px)
    [[0. 0.]
     [2. 0.]
     [0. 1.]
     [1. 1.]]
    >>> print(c.right_px)
    [[-1.5  0. ]
     [ 0.   0. ]
     [-3.   1. ]
     [-1.5  1. ]]
    >>> t = triple_products(c.rays, [1.0, 0, 0, 0], [1.0, 0, 0])   # coplanar up to rounding
    >>> bool(np.max(np.abs(t)) <= 8 * np.finfo(float).eps)
    True
    """
    D = _validate_disparity(disparity)
    Kl = _validate_K(K_left, "K_left")
    Kr = Kl if K_right is None else _validate_K(K_right, "K_right")
    valid = np.isfinite(D)
    if mask is not None:
        m = np.asarray(mask)
        if m.dtype != bool or m.shape != D.shape:
            raise ValueError(f"mask must be a boolean array of shape {D.shape}, got "
                             f"{m.dtype} of shape {m.shape}")
        valid &= m
    ys, xs = np.nonzero(valid)
    if ys.size == 0:
        raise ValueError("disparity has no finite value (inside mask)")
    seed = int(rng) if isinstance(rng, numbers.Integral) and not isinstance(rng, bool) else None
    if n is not None:
        if not isinstance(n, numbers.Integral) or isinstance(n, bool) or n < 1:
            raise ValueError(f"n must be an int >= 1, got {n!r}")
        if n > ys.size:
            raise ValueError(f"n must be at most the number of valid pixels, {ys.size}, got {n}")
        pick = np.sort(quat.as_generator(rng).choice(ys.size, size=int(n), replace=False))
        ys, xs = ys[pick], xs[pick]
    d = D[ys, xs]
    left_px = np.column_stack([xs, ys]).astype(float)
    right_px = np.column_stack([xs - d, ys]).astype(float)
    rays = from_pixels(left_px, right_px, Kl, Kr)
    return Correspondences(left_px=_readonly(left_px), right_px=_readonly(right_px), rays=rays,
                           K_left=_readonly(Kl), K_right=_readonly(Kr), source="disparity",
                           score=_readonly(d), seed=seed)


# ---------------------------------------------------------------------------
# feature matches


def _gray(image, name):
    a = np.asarray(image)
    if a.ndim == 3 and a.shape[2] in (3, 4):
        color = _skimage("skimage.color")
        a = color.rgb2gray(a[..., :3])
    elif a.ndim != 2:
        raise ValueError(f"{name} must be an (H, W) grey or (H, W, 3) colour image, got shape {a.shape}")
    a = a.astype(float)
    if a.size == 0 or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be a non-empty finite image")
    if a.max() > 1.0:
        a = a / 255.0
    return a


def _distance_ratios(desc_l, desc_r, pairs):
    """Nearest / second-nearest Euclidean descriptor distance of each matched left keypoint."""
    A = np.asarray(desc_l, dtype=float)[pairs[:, 0]]
    B = np.asarray(desc_r, dtype=float)
    out = np.empty(len(A))
    bb = np.einsum("ij,ij->i", B, B)
    for lo in range(0, len(A), 512):
        a = A[lo:lo + 512]
        d2 = np.einsum("ij,ij->i", a, a)[:, None] + bb[None] - 2.0 * a @ B.T
        d2 = np.sqrt(np.maximum(d2, 0.0))
        two = np.partition(d2, 1, axis=1)[:, :2] if B.shape[0] > 1 else np.c_[d2, np.full(len(a), np.inf)]
        with np.errstate(divide="ignore", invalid="ignore"):
            out[lo:lo + 512] = np.where(two[:, 1] > 0, two[:, 0] / two[:, 1], 1.0)
    return out


def match_features(left_image, right_image, K_left, K_right=None, *, ratio: float = 0.8,
                   cross_check: bool = True, sift_options: dict | None = None) -> Correspondences:
    """SIFT feature matches between two images at sub-pixel positions, with the ratio test.

    Keypoints and descriptors come from ``skimage.feature.SIFT`` (its
    ``positions``, refined to sub-pixel accuracy, not the integer
    ``keypoints``); descriptors are matched by
    ``skimage.feature.match_descriptors`` (nearest neighbour, Euclidean)
    with Lowe's ratio test and, optionally, a cross check.

    Parameters
    ----------
    left_image, right_image : array_like, shape (H, W) or (H, W, 3)
        Grey or colour images (uint8 or float in [0, 1]).
    K_left : array_like, shape (3, 3)
        Intrinsic matrix of the left camera, ``[[fx, s, cx], [0, fy, cy],
        [0, 0, 1]]`` with positive focal lengths ``fx, fy``.
    K_right : array_like, shape (3, 3), optional
        Of the right camera (default ``K_left``).
    ratio : float, default 0.8
        Keep a match when the nearest descriptor distance is below
        ``ratio`` times the second nearest (Lowe 2004); 1 disables the test.
    cross_check : bool, default True
        Keep only mutual nearest neighbours.
    sift_options : dict, optional
        Keyword arguments of ``skimage.feature.SIFT``.

    Returns
    -------
    Correspondences
        ``source = "sift"``; ``score`` = the distance ratio of each match;
        ``index`` = the matched keypoint indices.  Deterministic (no random
        choice).

    Raises
    ------
    ImportError
        Without scikit-image (the ``images`` extra).
    ValueError
        Naming the argument: images not 2-D grey or RGB, ``ratio`` not in
        ``(0, 1]``, fewer than one match, bad ``K`` (as in
        :func:`disparity_correspondences`).

    Notes
    -----
    Conventions: see the module docstring; scikit-image's ``(row, col)``
    positions are returned as ``(x, y) = (col, row)``.

    References
    ----------
    Lowe, IJCV 60 (2004), sections 3-7.
    """
    if not isinstance(ratio, numbers.Real) or not 0 < ratio <= 1:
        raise ValueError(f"ratio must be in (0, 1], got {ratio!r}")
    Kl = _validate_K(K_left, "K_left")
    Kr = Kl if K_right is None else _validate_K(K_right, "K_right")
    feature = _skimage("skimage.feature")
    L = _gray(left_image, "left_image")
    R = _gray(right_image, "right_image")
    opts = dict(sift_options or {})
    dets = []
    for img in (L, R):
        sift = feature.SIFT(**opts)
        sift.detect_and_extract(img)
        dets.append(sift)
    sl, sr = dets
    pairs = feature.match_descriptors(sl.descriptors, sr.descriptors, max_ratio=float(ratio),
                                      cross_check=bool(cross_check))
    pairs = np.asarray(pairs, dtype=int).reshape(-1, 2)
    if pairs.shape[0] == 0:
        raise ValueError("no feature matches between left_image and right_image")
    left_px = np.asarray(sl.positions, dtype=float)[pairs[:, 0]][:, ::-1]
    right_px = np.asarray(sr.positions, dtype=float)[pairs[:, 1]][:, ::-1]
    score = _distance_ratios(sl.descriptors, sr.descriptors, pairs)
    rays = from_pixels(left_px, right_px, Kl, Kr)
    return Correspondences(left_px=_readonly(left_px), right_px=_readonly(right_px), rays=rays,
                           K_left=_readonly(Kl), K_right=_readonly(Kr), source="sift",
                           score=_readonly(score), index=_readonly(pairs))


def check_matches(left_px, right_px, disparity, *, tol: float = 1.0, radius: int = 1) -> MatchCheck:
    """Label matches of a rectified pair against its ground-truth disparity map.

    Parameters
    ----------
    left_px, right_px : array_like, shape (n, 2)
        Matched pixel positions ``(x, y)``.
    disparity : array_like, shape (H, W)
        Ground-truth disparity of the left image (``inf`` where unknown).
    tol : float, default 1.0
        Pixels: a match is correct when its vertical parallax and its
        disparity error are both at most ``tol``.
    radius : int, default 1
        The disparity error is the smallest over the left pixels within
        ``radius`` (Chebyshev) of the rounded left position, which allows for
        a keypoint's sub-pixel position and for disparity edges.

    Returns
    -------
    MatchCheck

    Raises
    ------
    ValueError
        Naming the argument: pixels not (n, 2) or of different n, bad
        ``disparity``, ``tol`` not positive, ``radius`` not an int >= 0.

    Notes
    -----
    Conventions: see the module docstring.  For a rectified pair the true
    epipolar lines are the rows, so the vertical parallax of a match is its
    distance from the true epipolar line.

    Examples
    --------
    >>> D = np.full((3, 4), 2.0)
    >>> chk = check_matches([[2, 1], [3.5, 1], [3, 2]], [[0, 1], [0, 1], [1, 0]], D)
    >>> chk.is_correct.tolist(), chk.is_on_epipolar_wrong.tolist(), chk.is_off_epipolar.tolist()
    ([True, False, False], [False, True, False], [False, False, True])
    """
    lp = _validate_pixels(left_px, "left_px")
    rp = _validate_pixels(right_px, "right_px")
    if lp.shape[0] != rp.shape[0]:
        raise ValueError(f"left_px and right_px must have the same number of points, got "
                         f"{lp.shape[0]} and {rp.shape[0]}")
    D = _validate_disparity(disparity)
    if not isinstance(tol, numbers.Real) or not np.isfinite(tol) or tol <= 0:
        raise ValueError(f"tol must be a positive number, got {tol!r}")
    if not isinstance(radius, numbers.Integral) or isinstance(radius, bool) or radius < 0:
        raise ValueError(f"radius must be an int >= 0, got {radius!r}")
    H, W = D.shape
    vp = rp[:, 1] - lp[:, 1]
    xi = np.rint(lp[:, 0]).astype(int)
    yi = np.rint(lp[:, 1]).astype(int)
    err = np.full(lp.shape[0], np.inf)
    for dy in range(-radius, radius + 1):
        for dx in range(-radius, radius + 1):
            y, x = yi + dy, xi + dx
            inside = (y >= 0) & (y < H) & (x >= 0) & (x < W)
            d = np.full(lp.shape[0], np.inf)
            d[inside] = D[y[inside], x[inside]]
            with np.errstate(invalid="ignore"):
                e = np.abs(lp[:, 0] - d - rp[:, 0])
            err = np.fmin(err, np.where(np.isfinite(e), e, np.inf))
    known = np.isfinite(err)
    on = np.abs(vp) <= tol
    return MatchCheck(
        vertical_parallax=_readonly(vp), disparity_error=_readonly(err), is_known=_readonly(known),
        is_correct=_readonly(known & on & (err <= tol)), is_off_epipolar=_readonly(~on),
        is_on_epipolar_wrong=_readonly(known & on & (err > tol)), tol=float(tol), radius=int(radius))
