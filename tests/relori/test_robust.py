"""Robust relative pose (relori.robust): accuracy, inlier masks, honest statuses, bad input.

Errors are bounded by multiples of the first-order standard deviations the
result reports (``rotation_std``, ``translation_std``), which derive from the
pixel noise; noise-free residuals by machine epsilon times the size of the
terms.  Scenes are seeded, so every failure reproduces.
"""

import threading

import numpy as np
import pytest

from relori import quaternion as quat
from relori.critical import critical_scene
from relori.rays import camera_matrix, from_pixels, project, synthetic_scene
from relori.robust import (ROBUST_STATUS, default_max_iterations, estimate_relative_pose,
                           required_iterations, robust_orientation, sampson_errors)
from relori.solutions import skew
from tests.conftest import EPS

K = camera_matrix(800.0, (640, 480))


def _with_outliers(n, ratio, seed, noise=0.5):
    g = np.random.default_rng(seed)
    s = synthetic_scene(n, rng=g, noise_px=noise)
    p2 = np.array(s.right_px)
    k = int(round(ratio * n))
    idx = g.choice(n, k, replace=False)
    p2[idx] = np.column_stack([g.uniform(0, 640, k), g.uniform(0, 480, k)])
    inlier = np.ones(n, dtype=bool)
    inlier[idx] = False
    return s, np.array(s.left_px), p2, inlier


def _angle_deg(R1, R2):
    return float(np.degrees(np.arccos(np.clip((np.trace(R1.T @ R2) - 1) / 2, -1, 1))))


def _t_err(t, s):
    tt = -np.asarray(s.b) / np.linalg.norm(s.b)
    return float(np.arccos(np.clip(t @ tt, -1, 1)))


# --------------------------------------------------------------------------- accuracy
@pytest.mark.parametrize("ratio,seed", [(0.0, 1), (0.5, 2)])
def test_recovers_known_pose(ratio, seed):
    s, p1, p2, inlier = _with_outliers(120, ratio, seed)
    r = estimate_relative_pose(p1, p2, s.K, sigma_px=0.5, seed=0)
    assert r.success and r.status == 0 and r.confidence_reached
    # first-order standard deviations from the noise: a 6-sigma bound
    assert np.radians(_angle_deg(r.R, s.R)) <= 6 * r.rotation_std
    assert _t_err(r.t, s) <= 6 * r.translation_std
    # and those deviations are of the size the noise implies (0.5 px at f = 800)
    assert r.rotation_std < 20 * 0.5 / 800
    # the inlier mask: almost every true inlier, few outliers (chance consistency)
    assert np.mean(r.inliers[inlier]) >= 0.95
    if ratio:
        assert np.mean(r.inliers[~inlier]) <= 0.1
    assert r.inliers.dtype == bool and r.inliers.shape == (len(p1),)


def test_opencv_conventions_noise_free():
    s = synthetic_scene(40, rng=7)
    r = estimate_relative_pose(s.left_px, s.right_px, s.K, seed=1)
    assert r.success
    x1 = np.column_stack([s.left_px, np.ones(40)]) @ np.linalg.inv(s.K).T
    x2 = np.column_stack([s.right_px, np.ones(40)]) @ np.linalg.inv(s.K).T
    # x2^T E x1 = 0: rounding of products of O(|x1| |x2| |E|) terms, amplified by the
    # condition of the pose (the five-point roots and the refinement)
    scale = np.linalg.norm(x1, axis=1) * np.linalg.norm(x2, axis=1)
    res = np.abs(np.einsum("ij,jk,ik->i", x2, r.E, x1)) / scale
    assert np.max(res[r.inliers]) <= 1e3 * EPS * np.sqrt(r.condition)
    # R, t against the truth: x2 ~ R x1 + t with t = -b (unit)
    tt = -np.asarray(s.b) / np.linalg.norm(s.b)
    assert np.max(np.abs(r.R - s.R)) <= 1e3 * EPS * np.sqrt(r.condition)
    assert np.max(np.abs(r.t - tt)) <= 1e3 * EPS * np.sqrt(r.condition)
    E = np.array([[0, -tt[2], tt[1]], [tt[2], 0, -tt[0]], [-tt[1], tt[0], 0]]) @ s.R
    assert np.allclose(r.E, E / np.linalg.norm(E), atol=1e3 * EPS * np.sqrt(r.condition))
    assert np.allclose(quat.to_matrix(r.q), r.R)
    assert np.all(r.inliers)
    # the Sampson errors the result reports are those of sampson_errors
    z = sampson_errors(r.E, from_pixels(s.left_px, s.right_px, s.K).left,
                       from_pixels(s.left_px, s.right_px, s.K).right, r.sigma, r.sigma_right)
    assert np.allclose(z, r.residuals, rtol=1e-6, atol=1e-9)


def test_rays_api_and_estimated_noise_level():
    s, p1, p2, inlier = _with_outliers(100, 0.3, 3, noise=0.8)
    rays = from_pixels(p1, p2, s.K)
    r = robust_orientation(rays.left, rays.right, seed=0)          # sigma unknown
    assert r.success
    # the estimated ray noise: 0.8 px at f = 800 is 1e-3 rad (up to the image-centre factor)
    assert 0.6e-3 < np.median(r.sigma) < 1.3e-3
    assert np.radians(_angle_deg(r.R, s.R)) <= 6 * r.rotation_std
    assert np.mean(r.inliers[inlier]) >= 0.95


def test_quality_ordering_accepted():
    s, p1, p2, inlier = _with_outliers(100, 0.6, 4)
    quality = inlier + 0.1 * np.random.default_rng(0).random(100)   # good matches score higher
    r = estimate_relative_pose(p1, p2, s.K, sigma_px=0.5, quality=quality, seed=0)
    u = estimate_relative_pose(p1, p2, s.K, sigma_px=0.5, seed=0, max_iterations=40)
    assert r.success and np.radians(_angle_deg(r.R, s.R)) <= 6 * r.rotation_std
    # PROSAC draws the best-scored pairs first: a clean subset comes at once
    assert r.n_iterations <= 64 < required_iterations(0.4, 0.9999)
    assert not u.success                 # uniform sampling under the same small cap does not
    with pytest.raises(ValueError, match="quality"):
        estimate_relative_pose(p1, p2, s.K, quality=quality[:-1])


def test_sampson_jacobian_against_central_differences():
    """The analytic Jacobian of the normalised Sampson errors in (omega, tau) that the local
    optimisation and the refinement use, against central differences of the errors themselves
    (step h: truncation O(h^2 |z'''|), rounding O(eps |z| / h), both far below 1e-6 |J|)."""
    from relori import robust as rb
    s = synthetic_scene(80, rng=2, noise_px=0.7)
    g = np.random.default_rng(0)
    vl, vr = (g.uniform(0.5, 2, 80) * 1e-3) ** 2, (g.uniform(0.5, 2, 80) * 1e-3) ** 2
    R = rb._rodrigues(np.array([0.01, -0.02, 0.005])) @ s.R
    t = -np.asarray(s.b) / np.linalg.norm(s.b) + 0.05 * g.standard_normal(3)
    t /= np.linalg.norm(t)
    B = rb._tangent_basis(t)
    assert np.allclose(B.T @ B, np.eye(2), atol=4 * EPS) and np.max(np.abs(t @ B)) <= 4 * EPS
    z, J = rb._sampson_jacobian(R, t, B, s.rays.left, s.rays.right, vl, vr)
    ref = rb._sampson(rb._essential(R, t)[None], s.rays.left, s.rays.right, vl, vr)[0]
    assert np.allclose(z, ref, rtol=0, atol=1e3 * EPS * np.max(np.abs(ref)))
    h = 1e-6
    for k in range(5):
        step = np.zeros(5)
        step[k] = h
        zs = [rb._sampson(rb._essential(*rb._perturb(R, t, B, sgn * step))[None], s.rays.left,
                          s.rays.right, vl, vr)[0] for sgn in (1, -1)]
        fd = (zs[0] - zs[1]) / (2 * h)
        assert np.max(np.abs(fd - J[:, k])) <= 1e-6 * np.max(np.abs(J[:, k]))


def test_gauss_newton_returns_the_errors_and_cost_at_its_pose():
    """The refinement forms the Jacobian only where a step was taken (a trial step costs the errors
    alone, _sampson_state): the errors it returns are those of _sampson_jacobian at the returned
    pose bit for bit, the cost their weighted sum of squares, and the pose the least-squares one."""
    from relori import robust as rb
    s = synthetic_scene(60, rng=4, noise_px=0.7)
    vl = vr = np.full(60, (0.7 / 800) ** 2)
    L, Rr = s.rays.left, s.rays.right
    R0 = rb._rodrigues(np.array([0.02, -0.01, 0.01])) @ s.R
    t0 = -np.asarray(s.b) / np.linalg.norm(s.b) + np.array([0.03, -0.02, 0.01])
    t0 /= np.linalg.norm(t0)
    ones = lambda z: np.ones_like(z)  # noqa: E731
    R, t, c, z = rb._gauss_newton(R0, t0, L, Rr, vl, vr, ones, 20)
    z_ref, J = rb._sampson_jacobian(R, t, rb._tangent_basis(t), L, Rr, vl, vr)
    assert np.array_equal(z, z_ref) and c == float(np.sum(z * z))
    assert np.array_equal(rb._sampson_state(R, t, rb._tangent_basis(t), L, Rr, vl, vr)[0], z_ref)
    assert np.max(np.abs(J.T @ z)) <= 1e-6 * np.linalg.norm(J) * np.linalg.norm(z)   # stationary
    # one step from there changes nothing that matters; no step at all leaves the start as given
    R1, t1, c1, _ = rb._gauss_newton(R, t, L, Rr, vl, vr, ones, 1)
    assert c1 <= c and np.allclose(R1, R, atol=1e-9)
    R2, t2, c2, z2 = rb._gauss_newton(R0, t0, L, Rr, vl, vr, ones, 0)
    assert np.array_equal(R2, R0) and np.array_equal(t2, t0) and c2 == float(np.sum(z2 * z2))


def test_depths_solve_the_two_ray_equation():
    """_depths (three dot products per pair) against the least-squares solution of ``beta r =
    alpha R l + t`` pair by pair, on a scene and on the same scene behind the cameras (-t)."""
    from relori import robust as rb
    s = synthetic_scene(40, rng=5, noise_px=0.0)
    t = -np.asarray(s.b) / np.linalg.norm(s.b)
    L, Rr = s.rays.left, s.rays.right
    for sign in (1.0, -1.0):
        a, b = rb._depths(s.R, sign * t, L, Rr)
        for i in range(len(L)):
            A = np.column_stack([s.R @ L[i], -Rr[i]])
            ref = np.linalg.lstsq(A, -sign * t, rcond=None)[0]
            assert np.allclose([a[i], b[i]], ref, rtol=1e-9, atol=1e-12)
        assert np.all(sign * a > 0) and np.all(sign * b > 0)


def test_hypothesis_door_equals_the_batch_solver(monkeypatch):
    """The raw door to the compiled pass (relori.robust._hypotheses) gives, subset by subset and
    bit for bit, the R and t = -b of the positive solutions of solve_five_point_batch; a subset
    the pass does not find clean goes the long way and lands in its place (forced here on two
    subsets by marking them unclean: the long way, endgame and repair included, gives clean
    subsets the fused pass's numbers bit for bit, tests/relori/test_fivepoint_fused.py)."""
    from relori import fivepoint as fp
    from relori import robust as rb
    g = np.random.default_rng(5)
    s = synthetic_scene(40, rng=5, noise_px=0.7)
    S = np.array([g.choice(40, 5, replace=False) for _ in range(24)])
    S[3] = S[2]                                  # same rays as a clean subset: same solutions
    L, R = s.rays.left[S], s.rays.right[S]
    ref = rb._positive_solutions(fp.solve_five_point_batch(L, R, seed=7), range(len(S)))
    got = rb._hypotheses(L, R, 7)
    assert len(ref[0]) >= len(S) and all(np.array_equal(a, b) for a, b in zip(got, ref))
    plan = fp._plan(fp.OPTIONS, 1e-8)
    run = type(plan).run

    def unclean(self, *args):
        st = run(self, *args)
        st.clean[[3, 10]] = False
        return st
    long_way = fp._long_way
    taken = []
    monkeypatch.setattr(type(plan), "run", unclean)
    monkeypatch.setattr(fp, "_long_way", lambda *a: taken.append(len(a[1])) or long_way(*a))
    forced = rb._hypotheses(L, R, 7)
    assert taken == [2]                          # the two subsets went the long way, and only they
    assert all(np.array_equal(a, b) for a, b in zip(forced, ref))


def test_pose_is_put_in_front_of_the_cameras():
    """The Sampson errors cannot tell the four decompositions of E apart: a local optimisation
    from a far hypothesis once ended at the right E with t reversed (every inlier behind the
    cameras, a 180 deg translation error with status 0).  Each decomposition is brought back to
    the one with the pairs in front."""
    from relori import robust as rb
    s = synthetic_scene(30, rng=3, noise_px=0.5)
    tt = -np.asarray(s.b) / np.linalg.norm(s.b)
    mask = np.ones(30, dtype=bool)
    for R, t in rb._decompose(rb._essential(s.R, tt)):
        R1, t1 = rb._in_front(R, t, s.rays.left, s.rays.right, mask)
        assert np.max(np.abs(R1 - s.R)) <= 1e3 * EPS and np.max(np.abs(t1 - tt)) <= 1e3 * EPS


# --------------------------------------------------------------------------- budget and determinism
def test_matches_behind_the_cameras_are_not_inliers():
    # wrong matches placed exactly on their epipolar lines (z = 0), on the part that no
    # point in front of both cameras reaches: r ~ -alpha R l + t (negative depth)
    from relori.robust import _behind
    s = synthetic_scene(60, rng=7, noise_px=0.5)
    R, t = s.R, -s.b / np.linalg.norm(s.b)
    L = s.rays.left / np.linalg.norm(s.rays.left, axis=1, keepdims=True)
    Rr = np.array(s.rays.right / np.linalg.norm(s.rays.right, axis=1, keepdims=True))
    sigma = 0.5 / 800
    assert not _behind(R, t, L, Rr, 3 * np.sqrt(2) * sigma).any()   # true matches: in front
    bad = np.arange(0, 60, 6)
    m = L[bad] @ R.T
    Rr[bad] = -2.0 * m + t
    Rr[bad] /= np.linalg.norm(Rr[bad], axis=1, keepdims=True)
    # z is r^T E l (rounding ~ a few eps on unit rays) over sigma
    assert np.max(np.abs(sampson_errors(skew(t) @ R, L[bad], Rr[bad], sigma))) <= 64 * EPS / sigma
    assert _behind(R, t, L, Rr, 3 * np.sqrt(2) * sigma)[bad].all()
    res = robust_orientation(L, Rr, sigma=sigma, seed=0)
    assert res.success and not res.inliers[bad].any()
    assert res.inliers[np.setdiff1d(np.arange(60), bad)].mean() > 0.9
    # distant points (r = R l up to the noise): the sign of their depth is noise, and a
    # margin of three standard deviations keeps them (the sign alone would drop about half)
    g = np.random.default_rng(3)
    far = L @ R.T + sigma * g.normal(size=L.shape)
    far /= np.linalg.norm(far, axis=1, keepdims=True)
    assert _behind(R, t, L, far, 0.0).mean() > 0.25
    assert _behind(R, t, L, far, 3 * np.sqrt(2) * sigma).sum() <= 1


def test_mixture_refinement_weighs_down_matches_near_the_constraint():
    from relori.robust import _mixture_refinement, _products, _sampson, _essential
    s = synthetic_scene(80, rng=11, noise_px=0.2)
    R, t = s.R, -s.b / np.linalg.norm(s.b)
    L = s.rays.left / np.linalg.norm(s.rays.left, axis=1, keepdims=True)
    Rr = s.rays.right / np.linalg.norm(s.rays.right, axis=1, keepdims=True)
    sigma = np.full(80, 1.0 / 800)                  # the noise level given: 1 px (true: 0.2)
    v = sigma ** 2
    z0 = _sampson(_essential(R, t)[None], L, Rr, v, v)[0]
    # nothing in the band 2T < |z| < 20T (no wrong matches near the constraint): unchanged
    R1, t1, z1 = _mixture_refinement(R, t, z0, L, Rr, v, v, _products(L, Rr), 3.0, np.sqrt(2 * v))
    assert R1 is R and t1 is t and z1 is z0
    # wrong matches: 8 moved off their epipolar lines to |z| ~ 2.5 (inliers by the threshold),
    # 30 far off (the band); the mixture gives the 8 weights near 0, least squares weight 1
    g = np.random.default_rng(0)
    Rr2 = np.array(Rr)
    near_bad, far_bad = np.arange(0, 16, 2), np.arange(20, 80, 2)
    for i, k in [(i, 2.5) for i in near_bad] + [(i, g.uniform(10, 50)) for i in far_bad]:
        n_ep = np.cross(R @ L[i], t)
        n_ep /= np.linalg.norm(n_ep)               # normal of the epipolar plane
        Rr2[i] = Rr[i] + k * np.sqrt(2) * sigma[i] * n_ep
        Rr2[i] /= np.linalg.norm(Rr2[i])
    prod = _products(L, Rr2)
    z = _sampson(_essential(R, t)[None], L, Rr2, v, v, prod)[0]
    assert np.all(np.abs(z[near_bad]) <= 3.0) and np.all(np.abs(z[far_bad]) > 6.0)
    Rm, tm, zm = _mixture_refinement(R, t, z, L, Rr2, v, v, prod, 3.0, np.sqrt(2 * v))
    good = np.setdiff1d(np.arange(80), np.concatenate([near_bad, far_bad]))
    # at the mixture's pose the good pairs fit at their own (0.2 px) level, the 8 do not
    # (least squares on |z| <= 3: RMS 0.43, the 8 from 1.3, rotation 0.18 deg off)
    assert np.sqrt(np.mean(zm[good] ** 2)) < 0.3 and np.min(np.abs(zm[near_bad])) > 1.5
    assert np.degrees(quat.angle_between(quat.from_matrix(Rm), s.q)) < 0.1


def test_budget_rule():
    c = 0.9999
    k = default_max_iterations(c)
    assert 1 - (1 - 0.2 ** 5) ** k >= c > 1 - (1 - 0.2 ** 5) ** (k - 1)
    assert required_iterations(1.0, c) == 1


def test_confidence_cap_is_not_success():
    s, p1, p2, _ = _with_outliers(100, 0.7, 5)
    r = estimate_relative_pose(p1, p2, s.K, seed=0, max_iterations=20)
    assert not r.success and r.status == 1 and not r.confidence_reached
    assert r.n_iterations == 20 and r.required_iterations > 20
    assert "max_iterations" in r.message and np.all(np.isfinite(r.R))   # the pose is returned


def test_same_seed_same_result():
    s, p1, p2, _ = _with_outliers(80, 0.4, 6)
    a = estimate_relative_pose(p1, p2, s.K, seed=11)
    b = estimate_relative_pose(p1, p2, s.K, seed=11)
    assert np.array_equal(a.R, b.R) and np.array_equal(a.t, b.t)
    assert np.array_equal(a.inliers, b.inliers) and a.n_iterations == b.n_iterations


def test_threads_give_the_serial_results():
    s, p1, p2, _ = _with_outliers(60, 0.3, 8)
    state = np.random.get_state()[1].copy()
    serial = [estimate_relative_pose(p1, p2, s.K, seed=k) for k in range(3)]
    out = [None] * 3

    def work(k):
        out[k] = estimate_relative_pose(p1, p2, s.K, seed=k)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for a, b in zip(serial, out):
        assert np.array_equal(a.R, b.R) and np.array_equal(a.inliers, b.inliers)
    assert np.array_equal(np.random.get_state()[1], state)      # no global state used


# --------------------------------------------------------------------------- undetermined answers
def test_copies_and_few_distinct_pairs():
    s = synthetic_scene(20, rng=0, noise_px=0.5)
    L, R = s.rays.left, s.rays.right
    r = robust_orientation(np.repeat(L[:1], 20, 0), np.repeat(R[:1], 20, 0), sigma=1e-3, seed=0)
    assert not r.success and r.status == 3 and np.all(np.isnan(r.R))
    r = robust_orientation(np.tile(L[:4], (5, 1)), np.tile(R[:4], (5, 1)), sigma=1e-3, seed=0)
    assert not r.success and r.status == 3


def _pure_rotation(noise, seed=1):
    g = np.random.default_rng(seed)
    q = quat.from_axis_angle(g.standard_normal(3), 0.2)
    P = np.column_stack([g.uniform(-2, 2, 60), g.uniform(-1.5, 1.5, 60), g.uniform(4, 8, 60)])
    p1 = project(P, K) + noise * g.standard_normal((60, 2))
    p2 = project(P @ quat.to_matrix(q).T, K) + noise * g.standard_normal((60, 2))
    return q, p1, p2


def test_pure_rotation_noise_free():
    q, p1, p2 = _pure_rotation(0.0)
    r = estimate_relative_pose(p1, p2, K, seed=0)
    assert not r.success and r.status == 2
    assert np.all(np.isnan(r.t)) and np.all(np.isnan(r.E))         # the baseline is undetermined
    # the rotation is determined: rounding only (Kabsch on rays of O(1) size)
    assert np.max(np.abs(r.R - quat.to_matrix(q))) <= 1e3 * EPS


def test_pure_rotation_noisy_returns_the_rotation():
    q, p1, p2 = _pure_rotation(0.5)
    r = estimate_relative_pose(p1, p2, K, sigma_px=0.5, seed=0)
    assert not r.success and r.status == 2 and np.all(np.isnan(r.t))
    # well determined: 0.5 px noise over 60 pairs, far below a degree
    assert _angle_deg(r.R, quat.to_matrix(q)) < 0.1


def test_tiny_baseline_not_success():
    s = synthetic_scene(80, rng=3, noise_px=0.5, baseline_length=1e-3)
    r = estimate_relative_pose(s.left_px, s.right_px, s.K, sigma_px=0.5, seed=0)
    assert not r.success and r.status in (2, 4)


def test_critical_hyperboloid_not_success():
    c = critical_scene(60, rng=0)
    # eight subsets (all inliers: confidence reached); each solve on exactly critical data
    # is slow (singular endpoints re-tracked)
    r = estimate_relative_pose(c.left_px, c.right_px, c.K, sigma_px=0.5, seed=0, max_iterations=8)
    assert r.confidence_reached
    assert not r.success and r.status == 4
    assert ROBUST_STATUS[4] in r.message


# --------------------------------------------------------------------------- bad input
def test_sigma_units():
    s = synthetic_scene(10, rng=0)
    with pytest.raises(ValueError, match="radians"):
        robust_orientation(s.rays.left, s.rays.right, sigma=0.5)
    with pytest.raises(ValueError, match="radians"):
        robust_orientation(s.rays.left, s.rays.right, sigma=1e-3, sigma_right=1.0)
    for bad in (0.0, -1.0, np.nan, np.inf, True, "1"):
        with pytest.raises(ValueError, match="sigma_px"):
            estimate_relative_pose(s.left_px, s.right_px, s.K, sigma_px=bad)
    with pytest.raises(ValueError, match="sigma"):
        robust_orientation(s.rays.left, s.rays.right, sigma=-1e-3)


def test_bad_input():
    s = synthetic_scene(10, rng=0)
    Kneg = np.array(s.K)
    Kneg[0, 0] = -Kneg[0, 0]
    with pytest.raises(ValueError, match="K1"):
        estimate_relative_pose(s.left_px, s.right_px, Kneg)
    with pytest.raises(ValueError, match="K2"):
        estimate_relative_pose(s.left_px, s.right_px, s.K, Kneg)
    with pytest.raises(ValueError, match="rays_left"):
        robust_orientation(s.rays.left + 1j, s.rays.right, sigma=1e-3)
    with pytest.raises(ValueError, match="5 ray pairs"):
        robust_orientation(s.rays.left[:4], s.rays.right[:4], sigma=1e-3)
    with pytest.raises(ValueError, match="same number"):
        estimate_relative_pose(s.left_px, s.right_px[:9], s.K)
    with pytest.raises(ValueError, match="points1"):
        estimate_relative_pose(np.zeros((10, 3)), s.right_px, s.K)
    for name, value in (("confidence", 1.0), ("confidence", 0.0), ("max_iterations", 0),
                        ("max_iterations", 2.5), ("threshold", -1.0)):
        with pytest.raises(ValueError, match=name):
            estimate_relative_pose(s.left_px, s.right_px, s.K, **{name: value})


def test_estimated_scale_keeps_the_confidence_rule():
    """Without sigma the search first scores at a nominal 1e-3 rad; when the estimated noise
    level is much lower, fewer pairs are inliers than the search assumed when it stopped. A
    success must still have drawn the subsets its final inlier ratio needs (the search goes
    on at the estimated level), and the estimated level is reported against the nominal one."""
    s, p1, p2, inlier = _with_outliers(150, 0.35, 0, noise=0.05)
    rays = from_pixels(p1, p2, s.K)
    r = robust_orientation(rays.left, rays.right, seed=0)
    assert r.success and r.confidence_reached
    assert r.n_iterations >= r.required_iterations
    # 0.05 px at f = 800 is 6.25e-5 rad, far below the nominal 1e-3 rad: the estimate finds it
    true_sigma = 0.05 / s.K[0, 0]
    assert true_sigma / 3 < np.median(r.sigma) < 3 * true_sigma
    assert np.count_nonzero(r.inliers & ~inlier) <= 3


@pytest.mark.parametrize("scene_seed", range(10))
def test_noisy_critical_hyperboloid_no_false_success(scene_seed):
    """Points on a critical hyperboloid with 0.5 px noise: two interpretations fit the pairs
    alike (IJCV section 12), and which one the five-point scores favour is chance.  Formerly
    (up to commit e707027) success on scene seeds 4, 7 and 9 with poses 8.8-12.6 deg
    (rotation) and 9.5-52.6 deg (translation) off at standard deviations of 0.4-1.6 and
    0.6-1.6 deg (the other interpretation).  A success must
    hold the truth within the 95 % confidence region its standard deviations describe
    (sqrt(5 F(5, m - 5; 0.95)) of them); the others are status 4 and say why."""
    from scipy import stats
    c = critical_scene(60, "hyperboloid", rng=scene_seed, noise_px=0.5)
    for seed in (0, 1):
        r = estimate_relative_pose(c.left_px, c.right_px, c.K, sigma_px=0.5, seed=seed)
        assert r.confidence_reached and r.status in (0, 4)
        if r.success:
            k = np.sqrt(5 * stats.f.ppf(0.95, 5, r.n_inliers - 5))
            assert np.radians(_angle_deg(r.R, c.R)) <= k * r.rotation_std
            assert _t_err(r.t, c) <= k * r.translation_std
        else:
            assert ROBUST_STATUS[4] in r.message
            assert "critical" in r.message or "standard deviations" in r.message


def test_default_cap_reaches_the_confidence_below_30_percent_inliers():
    # 25 inliers in 100 pairs: the former default cap (3,786 subsets, 30 % inliers) stopped short
    # with status 1; the default (20 % inliers) lets the confidence rule stop the search
    s, p1, p2, inlier = _with_outliers(100, 0.75, 3)
    r = estimate_relative_pose(p1, p2, s.K, seed=0)
    assert r.max_iterations == default_max_iterations(0.9999) == required_iterations(0.2, 0.9999)
    assert r.success and r.status == 0 and r.confidence_reached
    assert required_iterations(0.3, 0.9999) < r.required_iterations <= r.n_iterations < r.max_iterations
    assert r.inliers[inlier].sum() >= 23
    assert _angle_deg(r.R, s.R) < 2.0


def test_count_distinct_known_where_the_whole_set_is_distinct():
    """_count_distinct gives count_distinct_pairs of the subset wherever it skips the count: on
    all-distinct sets below and above 64 pairs, subsets below and above 64, and with copies
    (not all distinct: always counted)."""
    from relori import robust as rb
    from relori.estimate import count_distinct_pairs
    g = np.random.default_rng(3)
    for n in (20, 63, 64, 200):
        s = synthetic_scene(n, rng=n, noise_px=0.5)
        L, Rr = s.rays.left, s.rays.right
        assert count_distinct_pairs(L, Rr) == n
        for m in (0, 1, 5, 6, 40, 63, 64, 100, n):
            if m > n:
                continue
            mask = np.zeros(n, dtype=bool)
            mask[g.choice(n, m, replace=False)] = True
            ref = count_distinct_pairs(L[mask], Rr[mask]) if m else 0
            assert rb._count_distinct(L, Rr, mask, True) == ref == m
        # with a near copy (within the tolerance) of a pair: not all distinct, counted
        L2, Rr2 = np.vstack([L, L[:1] * (1 + 1e-13)]), np.vstack([Rr, Rr[:1]])
        k = count_distinct_pairs(L2, Rr2)
        mask = np.ones(n + 1, dtype=bool)
        assert k == n and rb._count_distinct(L2, Rr2, mask, k == n + 1) == n
