"""Correspondences from images: disparity maps -> ray pairs, match labelling, the real pair.

The disparity -> rays logic is tested on small synthetic disparity arrays and
needs numpy only; the tests on the Middlebury Motorcycle pair (SIFT matches,
robust estimation) are skipped when scikit-image (the ``images`` extra) is not
installed.
"""

import sys

import numpy as np
import pytest

from relori import estimate as est
from relori import images
from relori import quaternion as quat
from relori.coplanarity import closest_approach, triple_products
from tests.conftest import EPS

F, CX, CY, DOFFS, B = 500.0, 20.3, 15.7, 7.5, 0.2
KL = np.array([[F, 0, CX], [0, F, CY], [0, 0, 1.0]])
KR = np.array([[F, 0, CX + DOFFS], [0, F, CY], [0, 0, 1.0]])
Q_TRUE = np.array([1.0, 0, 0, 0])
B_TRUE = np.array([1.0, 0, 0])


def _rectified_scene(rng, shape=(30, 40), holes=0.2):
    """Disparity map of a random scene seen by a rectified pair (right centre at +B x).

    Returns the map (inf where unknown) and the left-frame points of the valid pixels in
    row-major order.
    """
    gen = np.random.default_rng(rng)
    H, W = shape
    Z = gen.uniform(2.0, 6.0, shape)
    D = F * B / Z - DOFFS  # x_r = x - D with cx_r = cx + doffs
    D[gen.random(shape) < holes] = np.inf
    D[0, 0] = np.nan  # NaN counts as missing too
    ys, xs = np.nonzero(np.isfinite(D))
    z = Z[ys, xs]
    P = np.column_stack([(xs - CX) / F * z, (ys - CY) / F * z, z])
    return D, P


# ---------------------------------------------------------------------------
# disparity -> correspondences -> rays (numpy only)


def test_pixels_rays_and_order():
    D = np.array([[1.5, np.inf, 2.0], [np.nan, 2.5, -0.5]])
    c = images.disparity_correspondences(D, KL, KR)
    assert c.source == "disparity" and c.n == len(c) == 4 and c.seed is None
    assert c.left_px.tolist() == [[0, 0], [2, 0], [1, 1], [2, 1]]
    assert c.right_px.tolist() == [[-1.5, 0], [0, 0], [-1.5, 1], [2.5, 1]]
    assert c.score.tolist() == [1.5, 2.0, 2.5, -0.5]
    for px, ray, K in ((c.left_px, c.rays.left, KL), (c.right_px, c.rays.right, KR)):
        h = np.linalg.solve(K, np.column_stack([px, np.ones(4)]).T).T
        # unit vectors by two routes (K triangular: (x - c) / f, then a norm and a
        # division): a few roundings of unit-size numbers each
        assert np.allclose(ray, h / np.linalg.norm(h, axis=1, keepdims=True), rtol=0, atol=8 * EPS)
    assert not c.left_px.flags.writeable and not c.rays.left.flags.writeable
    # K_right defaults to K_left
    same = images.disparity_correspondences(D, KL)
    assert np.array_equal(same.K_right, KL)


def test_rectified_pairs_are_exactly_coplanar_with_the_identity_and_x_baseline():
    D, _ = _rectified_scene(0)
    c = images.disparity_correspondences(D, KL, KR)
    t = triple_products(c.rays, Q_TRUE, B_TRUE)
    # t_i = l_y r_z - l_z r_y, zero for rays in the same row up to the rounding of the
    # two normalised unit rays (a few eps each); a rotation about x by 1e-13 rad, or the
    # baseline tilted by 1e-12, already gives ~50 times this bound
    assert np.max(np.abs(t)) <= 8 * EPS
    # ... whatever the disparities (they only decide the depths)
    rnd = np.random.default_rng(1).uniform(-5, 50, D.shape)
    t = triple_products(images.disparity_correspondences(rnd, KL, KR).rays, Q_TRUE, B_TRUE)
    assert np.max(np.abs(t)) <= 8 * EPS


def test_sign_of_the_baseline_and_depths():
    """b points from the left centre to the right one (+x, in the right frame): with it,
    every point is in front of both cameras at its true distances (IJCV (68))."""
    D, P = _rectified_scene(2)
    c = images.disparity_correspondences(D, KL, KR)
    assert c.n == len(P)
    P_r = P - [B, 0, 0]  # P_r = R P_l - b with R = I, b = (B, 0, 0)
    assert np.allclose(c.rays.left, P / np.linalg.norm(P, axis=1, keepdims=True), atol=1e-12)
    assert np.allclose(c.rays.right, P_r / np.linalg.norm(P_r, axis=1, keepdims=True), atol=1e-12)
    ca = closest_approach(c.rays, Q_TRUE, B_TRUE)
    assert np.allclose(ca.alpha * B, np.linalg.norm(P, axis=1), rtol=1e-8)
    assert np.allclose(ca.beta * B, np.linalg.norm(P_r, axis=1), rtol=1e-8)
    wrong = closest_approach(c.rays, Q_TRUE, -B_TRUE)
    assert np.all(wrong.alpha < 0) and np.all(wrong.beta < 0)
    # the estimator finds the same sign, exactly
    res = est.relative_orientation(c.rays.subset(slice(0, 60)), seeds="group", seed=0,
                                   leave_one_out=False)
    assert res.success and res.is_positive
    assert quat.angle_between(res.q, Q_TRUE) < 1e-12 and np.linalg.norm(res.b - B_TRUE) < 1e-12


def test_sampling_mask_and_subset():
    D, _ = _rectified_scene(3)
    full = images.disparity_correspondences(D, KL, KR)
    a = images.disparity_correspondences(D, KL, KR, n=50, rng=7)
    b = images.disparity_correspondences(D, KL, KR, n=50, rng=7)
    c = images.disparity_correspondences(D, KL, KR, n=50, rng=8)
    assert a.n == 50 and a.seed == 7 and np.array_equal(a.left_px, b.left_px)
    assert not np.array_equal(a.left_px, c.left_px)
    # a sample of the valid pixels, in row-major order, without repetition
    key = a.left_px[:, 1] * 1000 + a.left_px[:, 0]
    assert np.all(np.diff(key) > 0)
    assert set(map(tuple, a.left_px)) <= set(map(tuple, full.left_px))
    mask = np.zeros(D.shape, dtype=bool)
    mask[:10] = True
    top = images.disparity_correspondences(D, KL, KR, mask=mask)
    assert np.all(top.left_px[:, 1] < 10) and top.n == np.isfinite(D[:10]).sum()
    sub = full.subset(full.score > 20)
    assert sub.n == int(np.sum(full.score > 20)) and np.all(sub.score > 20)
    assert np.array_equal(sub.rays.left, full.rays.left[full.score > 20])


def test_disparity_bad_input():
    D = np.ones((3, 4))
    with pytest.raises(ValueError, match=r"disparity must have shape \(H, W\)"):
        images.disparity_correspondences(np.ones(5), KL)
    with pytest.raises(ValueError, match="disparity must be a real"):
        images.disparity_correspondences(np.ones((2, 2)) * 1j, KL)
    with pytest.raises(ValueError, match="no finite value"):
        images.disparity_correspondences(np.full((2, 2), np.inf), KL)
    with pytest.raises(ValueError, match="n must be at most"):
        images.disparity_correspondences(D, KL, n=13)
    with pytest.raises(ValueError, match="n must be an int"):
        images.disparity_correspondences(D, KL, n=0)
    with pytest.raises(ValueError, match="mask must be a boolean array"):
        images.disparity_correspondences(D, KL, mask=np.ones((3, 3), dtype=bool))
    with pytest.raises(ValueError, match="K_right"):
        images.disparity_correspondences(D, KL, np.zeros((3, 3)))


def test_check_matches_labels():
    D = np.full((5, 6), 2.0)
    D[4, 5] = np.inf
    left = [[3, 2], [3.4, 2], [4, 2], [4, 1], [5, 4], [5, 4]]
    right = [[1, 2], [1.4, 2.3], [0.5, 2], [2, 3.5], [3, 4], [3, 6]]
    chk = images.check_matches(left, right, D, radius=0)
    assert chk.vertical_parallax.tolist() == pytest.approx([0, 0.3, 0, 2.5, 0, 2])
    assert chk.is_correct.tolist() == [True, True, False, False, False, False]
    assert chk.is_on_epipolar_wrong.tolist() == [False, False, True, False, False, False]
    assert chk.is_off_epipolar.tolist() == [False, False, False, True, False, True]
    assert chk.is_known.tolist() == [True, True, True, True, False, False]
    assert chk.counts() == dict(n=6, known=4, correct=2, off_epipolar=2, on_epipolar_wrong=1,
                                unknown_on_epipolar=1)
    # the neighbourhood finds the disparity next to a hole
    assert images.check_matches(left, right, D, radius=1).is_known[4]
    with pytest.raises(ValueError, match="same number"):
        images.check_matches(left, right[:3], D)
    with pytest.raises(ValueError, match="tol"):
        images.check_matches(left, right, D, tol=0)
    with pytest.raises(ValueError, match="radius"):
        images.check_matches(left, right, D, radius=-1)


def test_motorcycle_intrinsics():
    Kl, Kr = images.motorcycle_intrinsics()
    c = images.MOTORCYCLE_CALIBRATION
    assert Kl[0, 0] == Kl[1, 1] == Kr[0, 0] == c["focal_px"]
    assert (Kl[0, 2], Kl[1, 2], Kr[1, 2]) == (c["cx"], c["cy"], c["cy"])
    assert Kr[0, 2] - Kl[0, 2] == pytest.approx(c["doffs"])


def test_missing_scikit_image_names_the_extra(monkeypatch):
    for name in ("skimage", "skimage.feature", "skimage.data", "skimage.color"):
        monkeypatch.setitem(sys.modules, name, None)
    with pytest.raises(ImportError, match=r"'images' extra.*relori\[images\]"):
        images.load_motorcycle()
    img = np.zeros((8, 8))
    with pytest.raises(ImportError, match="'images' extra"):
        images.match_features(img, img, KL)
    # the numpy-only parts do not need it
    assert images.disparity_correspondences(np.ones((2, 2)), KL).n == 4


# ---------------------------------------------------------------------------
# the Middlebury Motorcycle pair (needs scikit-image)


@pytest.fixture(scope="module")
def pair():
    pytest.importorskip("skimage")
    return images.load_motorcycle()


@pytest.fixture(scope="module")
def matches(pair):
    return images.match_features(pair.left, pair.right, pair.K_left, pair.K_right, ratio=0.9,
                                 cross_check=False)


def test_motorcycle_pair_and_disparity_convention(pair):
    H, W = pair.disparity.shape
    assert pair.left.shape == pair.right.shape == (H, W, 3) == (500, 741, 3)
    assert pair.left.dtype == np.uint8
    known = np.isfinite(pair.disparity)
    assert 0.85 < known.mean() < 0.99 and not np.isnan(pair.disparity).any()
    assert np.all(pair.disparity[known] > 0)
    assert np.all(pair.depth()[known] > 0)
    # left (x, y) matches right (x - D, y): the images agree there, not at x + D
    g_l = pair.left.mean(axis=2)
    g_r = pair.right.mean(axis=2)
    ys, xs = np.nonzero(known)
    sel = slice(None, None, 50)
    ys, xs = ys[sel], xs[sel]
    diffs = []
    for sign in (-1, 1):
        xr = np.rint(xs + sign * pair.disparity[ys, xs]).astype(int)
        ok = (xr >= 0) & (xr < W)
        diffs.append(np.mean(np.abs(g_l[ys[ok], xs[ok]] - g_r[ys[ok], xr[ok]])))
    assert diffs[0] < 0.4 * diffs[1]


def test_motorcycle_disparity_pairs_are_the_exact_case(pair):
    c = images.disparity_correspondences(pair.disparity, pair.K_left, pair.K_right, n=200, rng=0)
    res = est.relative_orientation(c.rays, seed=0, leave_one_out=False)
    assert res.success and res.is_positive
    assert quat.angle_between(res.q, pair.q_true) < 1e-12
    assert np.arccos(np.clip(res.b @ pair.b_true, -1, 1)) < 1e-7  # arccos near 1: ~sqrt(eps)
    assert np.linalg.norm(res.b - pair.b_true) < 1e-12
    # exactly coplanar pairs: errors at rounding level (64 eps each, see test_estimate),
    # so E / (n - 5) <= n max(w) (64 eps)^2 / (n - 5)
    assert res.variance_factor <= res.n * np.max(res.weights) * (64 * EPS) ** 2 / (res.n - 5)


def test_motorcycle_sift_matches_robust_estimation(pair, matches):
    m = matches
    assert m.source == "sift" and m.n > 500 and m.index.shape == (m.n, 2)
    assert np.all((m.score > 0) & (m.score <= 0.9 + 1e-12))
    # sub-pixel positions (not SIFT's integer keypoints)
    assert np.mean(m.left_px != np.round(m.left_px)) > 0.9
    chk = images.check_matches(m.left_px, m.right_px, pair.disparity)
    counts = chk.counts()
    assert counts["off_epipolar"] > 0.1 * m.n  # a realistic share of wrong matches
    # inliers: about a tenth of a pixel of noise per image (MAD of the vertical parallax)
    vp = chk.vertical_parallax[chk.is_correct]
    mad = 1.4826 * np.median(np.abs(vp - np.median(vp)))
    assert 0.05 < mad / np.sqrt(2) < 0.2
    sigma = 0.15 / pair.K_left[0, 0]
    res = est.relative_orientation(m.rays, robust=True, seed=0, sigma=sigma)
    assert res.success, res.message
    rot = np.degrees(quat.angle_between(res.q, pair.q_true))
    base = np.degrees(np.arccos(np.clip(res.b @ pair.b_true, -1, 1)))
    assert rot < 0.05 and base < 1.0, (rot, base)
    inl = res.inliers
    assert np.mean(~inl[chk.is_off_epipolar]) > 0.98  # wrong matches rejected
    assert np.mean(inl[chk.is_correct]) > 0.85  # correct ones kept
    assert 0.5 < res.inlier_ratio < 0.9
    assert res.robust.stop_reason == "confidence"
