"""Tests of relori.rays: RayPairs validation, pixels <-> rays, synthetic generators."""

import dataclasses

import numpy as np
import pytest

from relori import quaternion as Q
from relori.rays import (
    RayPairs,
    Scene,
    camera_matrix,
    from_pixels,
    project,
    random_rays,
    synthetic_scene,
)
from tests.conftest import EPS

GOOD = np.array([[0.0, 0.0, 2.0], [1.0, 1.0, 1.0], [-3.0, 0.0, 4.0]])


# --- RayPairs ---------------------------------------------------------------------


def test_raypairs_normalises_and_is_read_only():
    rays = RayPairs(GOOD, 2 * GOOD)
    assert rays.n == len(rays) == 3
    assert rays.left.dtype == np.float64
    assert np.allclose(np.linalg.norm(rays.left, axis=1), 1.0)
    assert np.allclose(rays.left[2], [-0.6, 0.0, 0.8])
    assert np.allclose(rays.left, rays.right)
    with pytest.raises(ValueError):
        rays.left[0, 0] = 1.0
    assert repr(rays) == "RayPairs(n=3)"


def test_raypairs_validation_is_idempotent():
    rays = random_rays(50, rng=9)
    again = RayPairs(rays.left, rays.right)
    assert again == rays
    assert np.array_equal(RayPairs(again.left, again.right).left, rays.left)


def test_raypairs_does_not_alias_input():
    left = GOOD.copy()
    rays = RayPairs(left, GOOD)
    left[0] = [1.0, 0.0, 0.0]
    assert np.allclose(rays.left[0], [0.0, 0.0, 1.0])


def test_raypairs_extreme_magnitudes():
    rays = RayPairs(1e-200 * GOOD, 1e200 * GOOD)
    # the same unit directions, neither underflowed nor overflowed: a scaling, a norm and
    # a division each, a few roundings of unit-size numbers
    assert np.allclose(rays.left, rays.right, rtol=0, atol=4 * EPS)
    assert np.allclose(rays.left[1], np.ones(3) / np.sqrt(3))


def test_raypairs_accepts_lists_and_ints():
    rays = RayPairs([[0, 0, 1]], [[1, 0, 0]])
    assert rays.left.dtype == np.float64 and rays.n == 1


def _with(row, value):
    a = GOOD.copy()
    a[row] = value
    return a


@pytest.mark.parametrize("side", ["left", "right"])
@pytest.mark.parametrize(
    "bad, match",
    [
        (_with(1, [np.nan, 0, 1]), r"NaN or inf in row\(s\) 1"),
        (_with(2, [0, np.inf, 1]), r"NaN or inf in row\(s\) 2"),
        (_with(0, [0, 0, 0]), r"zero-length rays in row\(s\) 0"),
        (GOOD[:, :2], r"shape \(n, 3\), got shape \(3, 2\)"),
        (GOOD[0], r"shape \(n, 3\), got shape \(3,\)"),
        (GOOD[None], r"shape \(n, 3\)"),
        (np.zeros((0, 3)), "at least one ray"),
        (GOOD + 1j, "must be real"),
        ([["a", "b", "c"]] * 3, "numeric"),
    ],
)
def test_raypairs_bad_input_names_argument(side, bad, match):
    kwargs = {"left": GOOD, "right": GOOD}
    kwargs[side] = bad
    with pytest.raises(ValueError, match=f"^{side} .*{match}"):
        RayPairs(**kwargs)


def test_raypairs_mismatched_lengths():
    with pytest.raises(ValueError, match="left and right must have the same number .* 3 and 2"):
        RayPairs(GOOD, GOOD[:2])


def test_raypairs_many_bad_rows_are_summarised():
    bad = np.zeros((10, 3))
    with pytest.raises(ValueError, match=r"row\(s\) 0, 1, 2, 3, 4, \.\.\. \(10 in all\)"):
        RayPairs(bad, bad)


def test_subset():
    rays = random_rays(6, rng=0)
    sub = rays.subset([4, 0, 0])
    assert sub.n == 3
    assert np.array_equal(sub.left[0], rays.left[4])
    assert np.array_equal(sub.right[2], rays.right[0])
    mask = np.array([True, False, True, False, False, True])
    assert np.array_equal(rays.subset(mask).left, rays.left[mask])
    assert rays.subset(slice(1, 3)).n == 2
    assert rays.subset([-1]) == RayPairs(rays.left[-1:], rays.right[-1:])
    for bad, match in [
        ([6], "out of range"),
        ([-7], "out of range"),
        ([], "at least one"),
        (np.zeros(6, bool), "at least one"),
        (np.ones(5, bool), "boolean mask must have shape"),
        ([0.5], "integers"),
        (slice(3, 3), "at least one"),
    ]:
        with pytest.raises(ValueError, match=match):
            rays.subset(bad)


def test_dict_round_trip_and_equality():
    rays = random_rays(4, rng=1)
    d = rays.to_dict()
    assert set(d) == {"left", "right"} and isinstance(d["left"][0][0], float)
    back = RayPairs.from_dict(d)
    assert back == rays
    assert back != random_rays(4, rng=2)
    with pytest.raises(ValueError, match='keys "left" and "right"'):
        RayPairs.from_dict({"left": d["left"]})


# --- pixels ----------------------------------------------------------------------


def test_camera_matrix_and_errors():
    K = camera_matrix(500.0, (640, 480))
    assert np.array_equal(K, [[500, 0, 320], [0, 500, 240], [0, 0, 1]])
    with pytest.raises(ValueError, match="focal_px"):
        camera_matrix(0.0)
    with pytest.raises(ValueError, match="image_size"):
        camera_matrix(100.0, (640,))
    with pytest.raises(ValueError, match="image_size"):
        camera_matrix(100.0, (640, -1))


def test_from_pixels_inverts_projection(rng):
    K_l = np.array([[700.0, 0.5, 300.0], [0.0, 710.0, 250.0], [0.0, 0.0, 1.0]])
    K_r = camera_matrix(900.0, (800, 600))
    P_l = rng.uniform([-1, -1, 2], [1, 1, 5], (10, 3))
    P_r = rng.uniform([-1, -1, 2], [1, 1, 5], (10, 3))
    rays = from_pixels(project(P_l, K_l), project(P_r, K_r), K_l, K_r)
    assert np.allclose(rays.left, P_l / np.linalg.norm(P_l, axis=1, keepdims=True))
    assert np.allclose(rays.right, P_r / np.linalg.norm(P_r, axis=1, keepdims=True))
    # K_right defaults to K_left, and the classmethod is the same function
    same = RayPairs.from_pixels(project(P_l, K_l), project(P_r, K_l), K_l)
    assert np.allclose(same.right, rays.right)


PX = np.array([[10.0, 20.0], [30.0, 40.0]])
K = camera_matrix()


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"K_left": np.eye(2)}, r"^K_left must be a 3x3 intrinsic matrix, got shape \(2, 2\)"),
        ({"K_left": np.eye(3)[:, :2]}, r"^K_left must be a 3x3"),
        ({"K_right": np.ones((3, 3))}, r"^K_right must be upper triangular.*K_right\[1, 0\] = 1.0"),
        ({"K_right": np.diag([1.0, 1e-14, 1.0])}, "^K_right is singular"),
        ({"K_left": np.full((3, 3), np.nan)}, "^K_left must be finite"),
        ({"K_left": K + 1j}, "^K_left must be real"),
        ({"left_px": PX[:, :1]}, r"^left_px must have shape \(n, 2\)"),
        ({"right_px": np.hstack([PX, PX[:, :1]])}, r"^right_px must have shape \(n, 2\)"),
        ({"right_px": PX[:1]}, "^left_px and right_px must have the same number .* 2 and 1"),
        ({"left_px": [[np.nan, 1.0], [2, 3]]}, r"^left_px contains NaN or inf in row\(s\) 0"),
        ({"left_px": np.zeros((0, 2)), "right_px": np.zeros((0, 2))}, "^left_px must contain"),
    ],
)
def test_from_pixels_bad_input(kwargs, match):
    args = {"left_px": PX, "right_px": PX, "K_left": K, "K_right": K}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        from_pixels(**args)


def test_project_errors():
    with pytest.raises(ValueError, match=r"z > 0.*row\(s\) 1"):
        project([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]], K)
    with pytest.raises(ValueError, match="points must have shape"):
        project([[0.0, 1.0]], K)
    with pytest.raises(ValueError, match="^K must be a 3x3"):
        project([[0.0, 0.0, 1.0]], np.eye(2))


# --- synthetic scenes ----------------------------------------------------------------


def test_scene_ground_truth_is_consistent(scene):
    s = scene
    assert isinstance(s, Scene) and s.n == 20
    assert np.isclose(Q.norm(s.q), 1.0) and np.array_equal(Q.canonical(s.q), s.q)
    assert np.allclose(s.R, Q.to_matrix(s.q))
    assert np.isclose(np.linalg.norm(s.b), 1.0)
    assert np.allclose(s.d, Q.multiply(Q.pure(s.b), s.q))
    # P_r = R P_l - b, and IJCV (68): beta r = P, alpha l' = b + P
    assert np.allclose(s.points_right, s.points_left @ s.R.T - s.b)
    alpha = np.linalg.norm(s.points_left, axis=1)
    beta = np.linalg.norm(s.points_right, axis=1)
    assert np.allclose(beta[:, None] * s.rays.right, s.points_right)
    assert np.allclose(alpha[:, None] * (s.rays.left @ s.R.T), s.b + s.points_right)
    # in front of both cameras and inside both images
    assert np.all(s.points_left[:, 2] > 0) and np.all(s.points_right[:, 2] > 0)
    for px in (s.left_px, s.right_px):
        assert np.all((px >= 0) & (px <= [640, 480]))
    assert np.allclose(project(s.points_right, s.K), s.right_px)
    # depth range
    assert np.all((s.points_left[:, 2] >= 4.0) & (s.points_left[:, 2] <= 8.0))
    assert s.rays is s.rays_true and s.noise_px == 0.0 and s.seed is not None


def test_scene_is_frozen_and_read_only(scene):
    with pytest.raises(dataclasses.FrozenInstanceError):
        scene.q = np.zeros(4)
    with pytest.raises(ValueError):
        scene.b[0] = 2.0


def test_scene_reproducible():
    a = synthetic_scene(15, rng=7, noise_px=1.0)
    b = synthetic_scene(15, rng=7, noise_px=1.0)
    c = synthetic_scene(15, rng=np.random.default_rng(7), noise_px=1.0)
    for x in (b, c):
        assert np.array_equal(a.q, x.q) and np.array_equal(a.points_left, x.points_left)
        assert a.rays == x.rays
    assert a.seed == 7 and c.seed is None
    assert not np.array_equal(a.q, synthetic_scene(15, rng=8).q)


def test_scene_noise(noisy_scene):
    s = noisy_scene
    assert s.rays != s.rays_true
    # pixel residuals have the requested spread (both images, 2 coordinates each)
    res = np.concatenate(
        [s.left_px - project(s.points_left, s.K), s.right_px - project(s.points_right, s.K)]
    )
    assert 0.35 < res.std() < 0.65
    # rays from the noisy pixels
    assert from_pixels(s.left_px, s.right_px, s.K) == s.rays
    # angular error of rays ~ noise / focal length
    ang = np.arccos(np.clip(np.sum(s.rays.left * s.rays_true.left, axis=1), -1, 1))
    assert np.max(ang) < 5 * 0.5 / 800 * np.sqrt(2) * 2


def test_scene_parameters():
    s = synthetic_scene(30, rng=3, baseline_length=0.25, depth_range=(2.0, 3.0), focal_px=500.0,
                        image_size=(320, 240), max_roll=0.0, max_tilt=0.0)
    assert np.isclose(np.linalg.norm(s.b), 0.25)
    assert np.all((s.points_left[:, 2] >= 2.0) & (s.points_left[:, 2] <= 3.0))
    assert np.all((s.right_px >= 0) & (s.right_px <= [320, 240]))
    assert np.array_equal(s.K, camera_matrix(500.0, (320, 240)))


def test_scene_rotations_of_all_sizes():
    angles = np.array([Q.to_axis_angle(synthetic_scene(1, rng=k).q)[1] for k in range(60)])
    assert angles.max() > 2.5 and angles.min() < 0.8


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"n": 0}, "n must be an int >= 1"),
        ({"n": 2.5}, "n must be an int >= 1"),
        ({"noise_px": -1.0}, "noise_px"),
        ({"depth_range": (3.0, 1.0)}, "depth_range"),
        ({"depth_range": 3.0}, "depth_range"),
        ({"baseline_length": 0.0}, "baseline_length"),
        ({"focal_px": -5.0}, "focal_px"),
        ({"max_roll": np.nan}, "max_roll"),
        ({"rng": "abc"}, "rng"),
        ({"focal_px": 1e5, "max_tilt": 0.5, "max_batches": 3}, "could only place"),
    ],
)
def test_scene_bad_parameters(kwargs, match):
    args = {"n": 5, "rng": 0}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        synthetic_scene(**args)


def test_random_rays():
    rays = random_rays(5000, rng=4)
    assert rays.n == 5000
    assert rays == random_rays(5000, rng=4)
    assert rays != random_rays(5000, rng=5)
    # uniform on the sphere: mean ~ 0, second moment I/3
    for x in (rays.left, rays.right):
        assert np.max(np.abs(x.mean(axis=0))) < 0.05
        assert np.max(np.abs(x.T @ x / len(x) - np.eye(3) / 3)) < 0.03
    # left and right independent
    assert abs(np.mean(np.sum(rays.left * rays.right, axis=1))) < 0.05
    with pytest.raises(ValueError, match="n must be an int >= 1"):
        random_rays(0)


def test_surely_unit_is_a_sufficient_test_of_is_unit():
    """The five-point solver's one-instance test (plain floats, half the tolerance) never
    keeps a ray that :func:`_is_unit` would rescale; rays a few ulp off unit pass both."""
    from relori.rays import _UNIT_TOL, _is_unit, _surely_unit
    rng = np.random.default_rng(11)
    v = rng.normal(size=(20000, 3))
    unit = v / np.linalg.norm(v, axis=1, keepdims=True)
    # off unit length by up to twice the tolerance, so that both answers occur
    off = unit * (1.0 + rng.uniform(-2, 2, size=(20000, 1)) * _UNIT_TOL)
    for rays in (unit, off):
        surely = np.array([_surely_unit(r[None]) for r in rays])
        assert not (surely & ~_is_unit(rays)).any()
    assert np.mean([_surely_unit(r[None]) for r in unit]) > 0.99
    assert not _surely_unit(np.array([[np.nan, 0.0, 1.0]])) and not _surely_unit(np.zeros((1, 3)))
    assert not _surely_unit(unit[:4], 2 * unit[4:5])
