"""Near-critical scenes: two intersecting planes, and the likelihood region's reach (issue 13, item 4).

On the critical pair of planes (IJCV (107)-(110)) the error is flat to fourth
order along a direction, so the least-squares pose with pixel noise sits in a
flat, bent valley and the covariance at it understates the uncertainty; the
relative curvature at the pose stays small there, so only a profile of the
error out to the region's edge sees it (:func:`relori.robust._profile_reach`).
"""

import numpy as np
import pytest

from relori import quaternion as quat
from relori import robust as rb
from relori.critical import fit_critical_surface, plane_pair_scene
from relori.estimate import relative_orientation
from relori.estimate import _quantile
from relori.rays import synthetic_scene
from relori.robust import estimate_relative_pose

EPS = np.finfo(float).eps
CHI2_5 = _quantile("chi2", 0.95, 5)


def _rays(s, noise_px):
    L, sl = rb._rays_and_sigma(s.left_px, s.K, noise_px)
    Rr, sr = rb._rays_and_sigma(s.right_px, s.K, noise_px)
    return L, Rr, sl, sr


def _translation_error(t, s):
    return float(np.arccos(min(1.0, abs(float(t @ (-s.b / np.linalg.norm(s.b)))))))


# ------------------------------------------------------------------ the generator
@pytest.mark.parametrize("seed", [0, 3])
def test_critical_plane_pair_lies_on_a_critical_surface(seed):
    s = plane_pair_scene(40, rng=seed, fraction=0.25)
    assert s.kind == "plane_pair" and s.surface.form == "intersecting_planes" and s.n == 40
    assert np.bincount(s.parameters["plane"]).tolist() == [30, 10]
    P = s.points_right
    scale = (np.linalg.norm(s.surface.A, 2) * np.sum(P * P, axis=1)
             + np.linalg.norm(s.surface.L) * np.linalg.norm(P, axis=1))
    assert np.max(np.abs(s.surface.evaluate(P)) / scale) < 64 * EPS
    # every point on its plane, in front of both cameras
    normals, offsets = np.array(s.parameters["normals"]), np.array(s.parameters["offsets"])
    k = np.array(s.parameters["plane"])
    assert np.allclose(np.einsum("ij,ij->i", P, normals[k]), offsets[k],
                       atol=64 * EPS * np.max(np.linalg.norm(P, axis=1)))
    assert np.all(P[:, 2] > 0) and np.all(s.points_left[:, 2] > 0)
    # noise-free: the normal matrix is singular (the critical direction), to rounding
    assert fit_critical_surface(s.rays, s.q, s.b).condition > 1 / EPS


def test_random_plane_pair_is_not_critical_and_seeded():
    g = plane_pair_scene(40, rng=1, critical=False)
    fit = fit_critical_surface(g.rays, g.q, g.b)
    assert fit.condition < 1 / np.sqrt(EPS)             # a generic pair of planes determines the pose
    assert np.median(np.abs(g.relative_distance)) > 1e-3
    assert np.allclose(g.offsets, g.relative_distance, rtol=1e-12, atol=0)
    again = plane_pair_scene(40, rng=1, critical=False)
    assert np.array_equal(g.left_px, again.left_px) and np.array_equal(g.right_px, again.right_px)
    assert not np.array_equal(g.left_px, plane_pair_scene(40, rng=2, critical=False).left_px)


@pytest.mark.parametrize("kw, name", [
    (dict(n=4), "n"), (dict(n=20, fraction=1.5), "fraction"), (dict(n=20, critical="yes"), "critical"),
    (dict(n=20, min_angle=2.0), "min_angle"), (dict(n=20, noise_px=-1.0), "noise_px"),
    (dict(n=20, baseline="up"), "baseline"), (dict(n=20, max_batches=0), "max_batches"),
])
def test_plane_pair_bad_input_names_the_argument(kw, name):
    n = kw.pop("n")
    with pytest.raises(ValueError, match=name):
        plane_pair_scene(n, rng=0, **kw)


# ------------------------------------------------------------------ the reach
def test_reach_is_one_where_the_error_is_quadratic():
    # at 0.01 px the region is ~50x smaller than at 0.5 px: the error is quadratic across it, and the
    # profile's points reach no farther than the covariance's ellipsoid (up to the region's curvature,
    # of the order of its size in radians)
    s = synthetic_scene(60, rng=5, noise_px=0.01)
    res = estimate_relative_pose(s.left_px, s.right_px, s.K, sigma_px=0.01, seed=0)
    assert res.success
    L, Rr, sl, sr = _rays(s, 0.01)
    i = res.inliers
    reach, (rot, trans), (r_low, _, _) = rb._profile_reach(res.R, res.t, L[i], Rr[i], sl[i] ** 2,
                                                           sr[i] ** 2, CHI2_5)
    assert abs(reach - 1.0) < 0.05
    assert r_low > -1e-6 * CHI2_5                          # nothing lower: the pose is the minimum
    # the inner profile point sits at 0.8 of the region's radius, well inside the linear extent
    assert 0 < rot < np.sqrt(CHI2_5) * res.rotation_std * 1.05


def test_reach_is_large_on_the_critical_planes():
    s = plane_pair_scene(60, rng=0, noise_px=0.5)
    L, Rr, sl, sr = _rays(s, 0.5)
    tt = -s.b / np.linalg.norm(s.b)
    R, t, S, _ = rb._gauss_newton(s.R, tt, L, Rr, sl ** 2, sr ** 2, lambda z: np.ones_like(z), 20)
    reach = rb._profile_reach(R, t, L, Rr, sl ** 2, sr ** 2, CHI2_5)[0]
    assert reach >= rb._REACH


# ------------------------------------------------------------------ the estimators
def test_robust_estimate_flags_the_critical_planes_and_widens_its_standard_deviations():
    s = plane_pair_scene(60, rng=0, noise_px=0.5)
    res = estimate_relative_pose(s.left_px, s.right_px, s.K, sigma_px=0.5, seed=0)
    assert not res.success and res.status == 4
    assert "near a critical configuration" in res.message
    # the standard deviations now cover the errors (those of the covariance did not: the message
    # quotes them, several times smaller)
    assert _translation_error(res.t, s) < 3 * res.translation_std
    assert quat.angle_between(res.q, s.q) < 3 * res.rotation_std


def test_robust_estimate_does_not_flag_a_generic_scene():
    s = synthetic_scene(60, rng=2, noise_px=0.5)
    res = estimate_relative_pose(s.left_px, s.right_px, s.K, sigma_px=0.5, seed=0)
    assert res.success, res.message
    L, Rr, sl, sr = _rays(s, 0.5)
    i = res.inliers
    assert rb._profile_reach(res.R, res.t, L[i], Rr[i], sl[i] ** 2, sr[i] ** 2, CHI2_5)[0] < 1.5


def test_relative_orientation_warns_near_critical_on_the_planes_only():
    s = plane_pair_scene(60, rng=0, noise_px=0.5)
    L, Rr, sl, sr = _rays(s, 0.5)
    res = relative_orientation(L, Rr, sigma=sl, sigma_right=sr, seed=0)
    assert "near_critical" in res.warnings and "likelihood region reaches" in res.message
    g = synthetic_scene(60, rng=2, noise_px=0.5)
    L, Rr, sl, sr = _rays(g, 0.5)
    gen = relative_orientation(L, Rr, sigma=sl, sigma_right=sr, seed=0)
    assert gen.success and "near_critical" not in gen.warnings
