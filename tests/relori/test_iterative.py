"""Horn's iterative schemes (IJCV sections 5-11, Rev section 2): convergence, statistics, search."""

import json

import numpy as np
import pytest

from relori import groups
from relori import iterative as it
from relori import quaternion as quat
from relori import solutions as sol
from relori.coplanarity import coplanarity_errors, triple_products, weights_ijcv
from relori.rays import RayPairs, from_pixels, project, random_rays, synthetic_scene
from tests.conftest import EPS

SCHEMES = ("rev", "ijcv")
NOISE_PX = 0.5
FOCAL = 800.0
# An "exact" solution (status 2) stops once the RMS coplanarity error is below
# IterationOptions.exact_rms = 1e-14 (~45 eps for unit rays and quaternions): its errors
# are rounding noise of at most ~64 eps each, so sum w_i e_i^2 <= n max(w) (64 eps)^2.
# A solution off by 1e-8 rad already has errors ~1e-9: ~5e9 times this bound.
EXACT_E = 64 * EPS


def _exact_error_bound(res):
    """Largest weighted error sum of an exact solution: n max(w) (64 eps)^2."""
    return res.n * np.max(res.weights) * EXACT_E**2


def _trace_C(rays, q):
    """trace of C = sum c_i c_i^T, c_i = l'_i x r_i (IJCV (14)): the scale of its eigenvalues."""
    c = np.cross(quat.rotate(np.asarray(q)[..., None, :], rays.left), rays.right)
    return np.sum(c * c, axis=(-2, -1))


def _perturbed(s, rng, angle=0.1, db=0.1):
    """A start near the truth: rotation off by `angle` radians, baseline by ~`db`."""
    axis = rng.standard_normal(3)
    q0 = quat.update(s.q, angle * axis / np.linalg.norm(axis))
    b0 = s.b + db * rng.standard_normal(3) / np.sqrt(3)
    return q0, b0 / np.linalg.norm(b0)


def _dist_to_truth(res, s):
    """Rotation angle and baseline distance of a result from the ground truth (unit b)."""
    b = s.b / np.linalg.norm(s.b)
    return float(quat.angle_between(res.q, s.q)), float(np.linalg.norm(res.b - b))


def _vertical_sigmas(s, sigma_px):
    """Per-ray standard deviations (radians) of the ray directions perpendicular to the
    true epipolar plane, from isotropic pixel noise of sigma_px (both images)."""
    f = s.K[0, 0]
    lp = quat.rotate(s.q, s.rays_true.left)
    c = np.cross(lp, s.rays_true.right)
    n_r = c / np.linalg.norm(c, axis=1, keepdims=True)
    n_l = n_r @ s.R  # R^T n, in the left frame
    out = []
    for px, n in ((s.left_px, n_l), (s.right_px, n_r)):
        h = np.column_stack([(px - s.K[:2, 2]) / f, np.ones(len(px))])
        out.append(sigma_px * np.linalg.norm(n[:, :2], axis=1) / (f * np.linalg.norm(h, axis=1)))
    return out


# ---------------------------------------------------------------------------
# the linearisations behind the normal equations


def test_ijcv_linearisation_of_the_triple_product(rng):
    """t(b + δb, rot(δω) l') = t + c . δb + d . δω + O(eps^2), IJCV (22)-(26)."""
    s = synthetic_scene(10, rng=3, noise_px=1.0)
    prob = it._problem(s.rays, "unit", None, None, None)
    q, b = s.q[None], (s.b / np.linalg.norm(s.b))[None]
    t, J = it._IJCV.linearise(prob, q, b)
    assert np.allclose(t, triple_products(s.rays, q, b))
    for eps in (1e-4, 1e-5):
        db = eps * rng.standard_normal(3)
        dw = eps * rng.standard_normal(3)
        t1 = triple_products(s.rays, quat.update(q[0], dw, form="exact"), b[0] + db)
        lin = t[0] + J[0, :, :3] @ db + J[0, :, 3:] @ dw
        assert np.max(np.abs(t1 - lin)) < 10 * eps**2


def test_rev_linearisation_of_the_bilinear_error(rng):
    """e(q + δq, d + δd) = e + (M d) . δq + (M q) . δd + δq^T M δd, Rev (20)-(33)."""
    s = synthetic_scene(10, rng=4, noise_px=1.0)
    prob = it._problem(s.rays, "unit", None, None, None)
    q, d = s.q[None], s.d[None] / np.linalg.norm(s.d)
    e, J = it._Rev.linearise(prob, q, d)
    assert np.allclose(e, coplanarity_errors(s.rays, q, d))
    dq, dd = 1e-3 * rng.standard_normal(4), 1e-3 * rng.standard_normal(4)
    exact = coplanarity_errors(s.rays, q[0] + dq, d[0] + dd)
    second = np.einsum("a,nab,b->n", dq, prob.M, dd)
    # e is bilinear, so the expansion is exact; each side is a 16-term bilinear form with
    # terms of size <= |q + dq| |d + dd| ~ 1 (|M_i| entries <= 1): a few eps per evaluation.
    # (Dropping the second-order term, ~1e-6, would fail by 8 orders of magnitude.)
    lin = e[0] + J[0, :, :4] @ dq + J[0, :, 4:] @ dd + second
    assert np.allclose(exact, lin, rtol=0, atol=16 * EPS)


def test_rev_to_ijcv_tangent_map(rng):
    """The (δq, δd) -> (δb, δω) map used for the Rev covariance is the true derivative."""
    q = quat.random(rng=rng)
    b = rng.standard_normal(3)
    b /= np.linalg.norm(b)
    T = it._Rev.to_bw(q[None], b[None])[0]
    d = sol.d_from_qb(q, b)
    dq, dd = 1e-6 * rng.standard_normal(4), 1e-6 * rng.standard_normal(4)
    q2, d2 = q + dq, d + dd
    b2 = sol.b_from_qd(q2, d2) * np.linalg.norm(q2) ** 2  # vec(d q*) without 1/|q|^2
    w = 2 * quat.multiply(q2, quat.conjugate(q))[1:]
    assert np.allclose(T @ np.concatenate([dq, dd]), np.concatenate([b2 - b, w]), atol=1e-11)


# ---------------------------------------------------------------------------
# convergence without noise


@pytest.mark.parametrize("scheme", SCHEMES)
@pytest.mark.parametrize("n", [5, 8, 20, 50])
def test_noise_free_converges_to_truth_in_few_steps(scheme, n, rng):
    s = synthetic_scene(n, rng=100 + n)
    # with five pairs other exact solutions can be near (here one 0.1 rad away)
    step = 0.01 if n == 5 else 0.1
    q0, b0 = _perturbed(s, rng, angle=step, db=step)
    res = it.refine(s.rays, q0, b0, scheme=scheme)
    assert res.success and res.status == 2, res.message
    assert res.iterations <= 8
    dq, db = _dist_to_truth(res, s)
    assert dq < 1e-11 and db < 1e-11
    assert res.error <= _exact_error_bound(res)
    assert res.is_positive and res.sign_action == "none"
    assert np.allclose(res.d, sol.d_from_qb(res.q, res.b))


@pytest.mark.parametrize("scheme", SCHEMES)
def test_noise_free_from_best_baseline_only(scheme, scene):
    """Start from a rotation alone; the baseline comes from IJCV section 5."""
    q0 = quat.update(scene.q, [0.05, -0.08, 0.04])
    res = it.refine(scene.rays, q0, scheme=scheme, weights="unit")
    assert res.success
    assert _dist_to_truth(res, scene)[0] < 1e-11


def test_history_decreases_within_a_phase():
    s = synthetic_scene(20, rng=8, noise_px=NOISE_PX)
    for r in it.refine_many(s.rays, groups.octahedral(), weights="unit"):
        h = r.history
        # every accepted step lowers the error (Rev 2.2), up to the rounding of
        # evaluating the same error h = sum e_i^2 by two formulas: each e_i (unit rays,
        # unit q and d) to a few eps, so |dh| <= 2 sum |e_i| 8 eps <= 16 eps sqrt(n h)
        # (Cauchy-Schwarz), twice.  A genuine increase is a fraction of h itself.
        assert np.all(np.diff(h) <= 32 * EPS * np.sqrt(s.n * h[:-1])), h


# ---------------------------------------------------------------------------
# noise: optimality, agreement of the schemes, statistics


@pytest.mark.parametrize("scheme", SCHEMES)
def test_noisy_result_is_at_least_as_good_as_the_truth(scheme, noisy_scene, rng):
    s = noisy_scene
    q0, b0 = _perturbed(s, rng, angle=0.05, db=0.05)
    b_true = s.b / np.linalg.norm(s.b)
    # unit weights: a true minimiser of sum e_i^2
    res = it.refine(s.rays, q0, b0, scheme=scheme, weights="unit")
    assert res.success and res.status in (0, 1, 3)
    e_true = triple_products(s.rays, s.q, b_true)
    assert res.error <= np.sum(e_true**2) * (1 + 1e-12)
    # estimated weights: the fixed point minimises sum w_i e_i^2 with its own weights
    res_w = it.refine(s.rays, q0, b0, scheme=scheme, sigma=NOISE_PX / FOCAL)
    assert res_w.success
    assert res_w.error <= np.sum(res_w.weights * e_true**2)
    # and it is close to the truth (0.5 px at f = 800 over a 40 degree field)
    dq, db = _dist_to_truth(res_w, s)
    assert dq < 0.01 and db < 0.05
    assert res_w.is_positive


@pytest.mark.parametrize("scheme", SCHEMES)
def test_weighted_result_minimises_the_weighted_error(scheme, rng):
    """The estimate minimises f = sum w_i(q, b) t_i(q, b)^2 with the weights of IJCV (11)
    evaluated at the point itself (IJCV section 11), not merely the reweighting fixed point."""
    s = synthetic_scene(40, rng=71, noise_px=NOISE_PX)
    sig = NOISE_PX / FOCAL
    res = it.refine(s.rays, s.q, s.b, scheme=scheme, sigma=sig)

    def f(q, b):
        return np.sum(weights_ijcv(s.rays, q, b, sig, sig) * triple_products(s.rays, q, b) ** 2)

    f0 = f(res.q, res.b)
    assert f0 == pytest.approx(res.error, rel=1e-12)
    # f is evaluated to within 2 sum w_i |t_i| |dt_i| <= 8 eps sqrt(f sum w) (each t_i of
    # unit rays and unit b to ~4 eps, Cauchy-Schwarz); two evaluations are compared.  At
    # the step eps = 1e-7 the curvature raises f by ~10 times this bound; from a mere fixed
    # point of the reweighting (0.3 mrad away) f drops by ~10^4 times it.
    rounding = 16 * EPS * np.sqrt(f0 * np.sum(weights_ijcv(s.rays, res.q, res.b, sig, sig)))
    eps = 1e-7
    for _ in range(20):
        u = rng.standard_normal(3)
        v = np.cross(res.b, rng.standard_normal(3))
        for sign in (1, -1):
            qq = quat.update(res.q, sign * eps * u / np.linalg.norm(u), form="exact")
            bb = res.b + sign * eps * v / np.linalg.norm(v)
            assert f(qq, bb / np.linalg.norm(bb)) >= f0 - rounding


def test_the_two_schemes_agree(noisy_scene):
    s = noisy_scene
    kw = dict(sigma=NOISE_PX / FOCAL)
    a = it.refine(s.rays, s.q, s.b, scheme="rev", **kw)
    b = it.refine(s.rays, s.q, s.b, scheme="ijcv", **kw)
    # same minimum, to the precision the stopping rules (ftol) ask for
    assert quat.angle_between(a.q, b.q) < 1e-7
    assert np.linalg.norm(a.b - b.b) < 1e-7
    # with estimated weights the fixed point is only as sharp as xtol: the
    # weights change the error to first order
    assert a.error == pytest.approx(b.error, rel=1e-7)
    assert np.allclose(a.covariance, b.covariance, rtol=1e-5, atol=1e-6 * np.abs(a.covariance).max())
    assert a.condition == pytest.approx(b.condition, rel=1e-5)


def test_variance_factor_matches_the_injected_noise():
    """E/(n-5) ~ 1 with the weights of IJCV (11) built from the true ray sigmas; chi2 passes."""
    vf, pv = [], []
    for k in range(8):
        s = synthetic_scene(60, rng=300 + k, noise_px=NOISE_PX)
        sl, sr = _vertical_sigmas(s, NOISE_PX)
        res = it.refine(s.rays, s.q, s.b, sigma=sl, sigma_right=sr)
        assert res.success and res.chi2_dof == 55
        assert res.chi2 == pytest.approx(res.error)
        vf.append(res.variance_factor)
        pv.append(res.chi2_pvalue)
    assert abs(np.mean(vf) - 1.0) < 0.25, vf
    assert min(pv) > 0.01, pv  # each test passes at the 1% level (seeded)
    # a scalar sigma = sigma_px / f is a fair approximation too
    s = synthetic_scene(60, rng=300, noise_px=NOISE_PX)
    assert it.refine(s.rays, s.q, s.b, sigma=NOISE_PX / FOCAL).chi2_passed


def test_chi_square_rejects_a_wrong_sigma():
    s = synthetic_scene(60, rng=301, noise_px=NOISE_PX)
    res = it.refine(s.rays, s.q, s.b, sigma=NOISE_PX / FOCAL / 3)  # claims 3x less noise
    assert res.chi2_passed is False and res.variance_factor > 4
    res = it.refine(s.rays, s.q, s.b, sigma=NOISE_PX / FOCAL * 3)
    assert res.chi2_passed is False and res.variance_factor < 0.25
    # unit weights with a sigma: the statistic still uses the IJCV (11) weights
    res_u = it.refine(s.rays, s.q, s.b, weights="unit", sigma=NOISE_PX / FOCAL)
    assert res_u.chi2_passed and res_u.chi2 != pytest.approx(res_u.error)
    # no sigma: no test
    res0 = it.refine(s.rays, s.q, s.b)
    assert res0.chi2_passed is None and np.isnan(res0.chi2_pvalue)


def test_covariance_matches_monte_carlo():
    """Covariance from the inverse normal matrix (IJCV section 7) vs repeated noisy measurements."""
    s = synthetic_scene(30, rng=0)
    gen = np.random.default_rng(77)
    est = []
    for _ in range(80):
        lp = project(s.points_left, s.K) + NOISE_PX * gen.standard_normal((30, 2))
        rp = project(s.points_right, s.K) + NOISE_PX * gen.standard_normal((30, 2))
        r = it.refine(from_pixels(lp, rp, s.K), s.q, s.b, sigma=NOISE_PX / FOCAL)
        rel = quat.multiply(r.q, quat.conjugate(s.q))
        est.append(np.concatenate([r.b - s.b / np.linalg.norm(s.b), 2 * np.sign(rel[0]) * rel[1:]]))
    mc = np.std(est, axis=0)
    ref = it.refine(s.rays_true, s.q, s.b, sigma=NOISE_PX / FOCAL)
    predicted = np.sqrt(np.diag(ref.cofactor))  # a-priori sigma_0 = 1
    assert np.all(np.abs(mc / predicted - 1) < 0.3), (mc, predicted)
    # a-posteriori covariance of a noisy solve is of the same size
    noisy = it.refine(synthetic_scene(30, rng=0, noise_px=NOISE_PX).rays, s.q, s.b,
                      sigma=NOISE_PX / FOCAL)
    assert np.all(np.abs(noisy.std / predicted - 1) < 0.6)
    # the baseline direction has no variance (b . δb = 0)
    bb = np.concatenate([noisy.b, np.zeros(3)])
    assert abs(bb @ noisy.covariance @ bb) < 1e-12 * np.trace(noisy.covariance)


def test_n_equals_five_has_no_variance_estimate():
    s = synthetic_scene(5, rng=9, noise_px=NOISE_PX)
    res = it.refine(s.rays, s.q, s.b, sigma=NOISE_PX / FOCAL)
    assert res.status == 2 and res.error <= _exact_error_bound(res)  # five pairs: exact
    assert np.isnan(res.variance_factor) and res.chi2_passed is None
    assert np.all(np.isnan(res.covariance))


# ---------------------------------------------------------------------------
# sign checks, step limit, abandoning


@pytest.mark.parametrize("scheme", SCHEMES)
def test_sign_check_reverses_the_baseline_or_takes_the_dual(scheme, scene):
    s = scene
    b = s.b / np.linalg.norm(s.b)
    q_dual = sol.d_from_qb(s.q, b)  # q' = b q, IJCV 9.1
    cases = {"reversed": (s.q, -b), "dual": (q_dual, b), "dual_reversed": (q_dual, -b)}
    for action, (q0, b0) in cases.items():
        res = it.refine(s.rays, q0, b0, scheme=scheme, weights="unit")
        assert res.sign_action == action
        assert res.is_positive
        assert _dist_to_truth(res, s)[0] < 1e-10
        off = it.refine(s.rays, q0, b0, scheme=scheme, weights="unit",
                        options=it.IterationOptions(fix_signs=False))
        assert off.sign_action == "none" and off.n_positive < s.n


@pytest.mark.parametrize("scheme", SCHEMES)
def test_step_limit(scheme):
    s = synthetic_scene(20, rng=12, noise_px=NOISE_PX)
    q0 = quat.multiply(quat.from_axis_angle([1, 1, 0], 2.0), s.q)  # far away
    opts = it.IterationOptions(max_iterations=1, max_step=0.05, fix_signs=False)
    res = it.refine(s.rays, q0, s.b, scheme=scheme, weights="unit", options=opts)
    assert res.status == -1 and res.iterations == 1
    b0 = s.b / np.linalg.norm(s.b)
    # IJCV footnote 14: the combined magnitude of the increments is limited
    if scheme == "ijcv":
        moved = np.hypot(quat.angle_between(res.q, q0), np.linalg.norm(res.b - b0))
        assert 0.04 < moved <= 0.05 * (1 + 1e-9)
    else:
        sign = np.sign(res.q @ q0)
        dq = sign * res.q - q0
        dd = sign * res.d - sol.d_from_qb(q0, b0)
        moved = np.hypot(np.linalg.norm(dq), np.linalg.norm(dd))
        # (35)-(36) and renormalising change the step only to second order
        assert 0.04 < moved <= 0.05 * (1 + 0.05)


def test_slow_paths_are_abandoned_and_other_starts_succeed():
    rays = random_rays(7, rng=3)
    starts = groups.icosahedral()
    res = it.global_search(rays, starts, weights="unit")
    assert res.n_abandoned > 0
    assert res.n_minima >= 1
    patient = it.global_search(rays, starts, weights="unit", options="patient")
    assert patient.n_abandoned == 0
    # nothing is lost: the abandoning search found the best minimum of the patient one
    best = min(m.error for m in patient.minima)
    assert min(m.error for m in res.minima) == pytest.approx(best, rel=1e-6)


# ---------------------------------------------------------------------------
# closed-form baseline


def test_best_baseline_noise_free_and_optimal(rng):
    s = synthetic_scene(15, rng=21)
    fit = it.best_baseline(s.rays, s.q)
    assert np.allclose(fit.b, s.b / np.linalg.norm(s.b), atol=1e-12)
    # error = smallest eigenvalue of C (noise-free: zero), computed by eigh to a few eps
    # times ||C|| <= trace C (C is positive semi-definite); 16 eps covers forming C too.
    # (A rotation off by 1e-6 rad gives ~70 times this bound: an eigenvalue resolves the
    # rotation only to ~sqrt(eps); the baseline above is the sharper check.)
    assert fit.n_positive == 15 and fit.error <= 16 * EPS * _trace_C(s.rays, s.q)
    assert np.allclose(fit.d, sol.d_from_qb(s.q, fit.b))
    noisy = synthetic_scene(15, rng=21, noise_px=2.0)
    qs = quat.random(7, rng=rng)
    fits = it.best_baseline(noisy.rays, qs)
    assert fits.b.shape == (7, 3) and fits.error.shape == (7,)
    for q, b, err in zip(qs, fits.b, fits.error):
        # the eigenvalue is accurate to a few eps trace C (above); the direct sum of the
        # t_i^2 = (b . c_i)^2 <= |c_i|^2 agrees to within that
        tol = 16 * EPS * _trace_C(noisy.rays, q)
        assert np.sum(triple_products(noisy.rays, q, b) ** 2) == pytest.approx(err, rel=0, abs=tol)
        other = rng.standard_normal((200, 3))
        other /= np.linalg.norm(other, axis=1, keepdims=True)
        assert np.all(np.sum(triple_products(noisy.rays, q, other) ** 2, axis=1) >= err - tol)
    with pytest.raises(ValueError, match="weights"):
        it.best_baseline(s.rays, s.q, weights=np.ones(3))


# ---------------------------------------------------------------------------
# global search


def test_global_search_finds_the_truth(noisy_scene):
    s = noisy_scene
    res = it.global_search(s.rays, "icosahedral", sigma=NOISE_PX / FOCAL)
    assert res.success and res.best is res.minima[0]
    dq, db = _dist_to_truth(res.best, s)
    assert dq < 0.01 and db < 0.05
    assert res.n_starts == 60 and res.hits.sum() == res.n_converged
    assert np.all(res.path_minimum[res.path_status >= 0] >= 0)
    assert np.all(res.path_minimum[res.path_status < 0] == -1)
    errors = [m.error for m in res.minima if m.mostly_positive]
    assert errors == sorted(errors)


def test_eightfold_symmetric_starts_give_one_minimum():
    s = synthetic_scene(20, rng=31, noise_px=NOISE_PX)
    b = s.b / np.linalg.norm(s.b)
    qs, ds = sol.sign_group(s.q, sol.d_from_qb(s.q, b))
    results = it.refine_many(s.rays, qs, d=ds, weights="unit")
    col = it._collect(results, results[0].options, "rev")
    assert col.n_minima == 1 and col.hits[0] == 8
    assert col.best.is_positive


def test_global_search_for_five_pairs_finds_exact_solutions():
    s = synthetic_scene(5, rng=3)
    res = it.global_search(s.rays, groups.hemisphere(100), weights="unit")
    assert all(m.status == 2 and m.error <= _exact_error_bound(m) for m in res.minima)
    assert 1 <= res.n_minima <= 10  # at most 10 essential matrices (20 solutions mod twisted pair)
    assert res.best is not None and _dist_to_truth(res.best, s)[0] < 1e-9
    Es = np.array([m.E for m in res.minima])
    assert len(np.unique(np.round(Es.reshape(len(Es), -1), 6), axis=0)) == res.n_minima


def test_global_search_minima_are_five_point_solutions():
    fp = pytest.importorskip("relori.fivepoint")
    s = synthetic_scene(5, rng=17)
    five = fp.solve_five_point(s.rays, seed=0)
    E_real = five.E[five.is_real].real
    res = it.global_search(s.rays, groups.hemisphere(100), weights="unit")
    for m in res.minima:
        dist = np.min(np.linalg.norm((E_real - m.E).reshape(len(E_real), -1), axis=1))
        assert dist < 1e-6


def test_same_solution_and_reproducible_random_starts():
    q, d = quat.random(rng=1), quat.random(rng=2)
    qs, ds = sol.sign_group(q, d)
    assert np.all(it.same_solution(q, d, qs, ds))
    assert not it.same_solution(q, d, q, quat.random(rng=3))
    s = synthetic_scene(10, rng=40, noise_px=NOISE_PX)
    a = it.global_search(s.rays, 12, rng=5, weights="unit")
    b = it.global_search(s.rays, 12, rng=5, weights="unit")
    assert a.seed == 5 and np.array_equal(a.path_status, b.path_status)
    assert np.array_equal(a.minima[0].q, b.minima[0].q)


# ---------------------------------------------------------------------------
# masks, results, options, errors


def test_keep_mask_equals_solving_the_subset():
    s = synthetic_scene(12, rng=50, noise_px=NOISE_PX)
    keep = np.ones(12, dtype=bool)
    keep[[2, 7]] = False
    masked = it.refine_many(s.rays, s.q[None], s.b[None], keep=keep, sigma=NOISE_PX / FOCAL)[0]
    sub = it.refine(s.rays.subset(keep), s.q, s.b, sigma=NOISE_PX / FOCAL)
    assert masked.n == 10 and masked.chi2_dof == 5
    assert masked.weights[2] == 0 and masked.weights[7] == 0
    assert quat.angle_between(masked.q, sub.q) < 1e-9
    assert masked.error == pytest.approx(sub.error, rel=1e-7)


def test_result_object_and_json(scene):
    res = it.refine(scene.rays, scene.q, scene.b)
    d = res.to_dict()
    json.dumps(d)
    assert d["success"] is True and len(d["q"]) == 4
    assert res.nit == res.iterations
    assert "OrientationResult" in str(res) and "positive pairs" in str(res)
    assert np.allclose(res.R, quat.to_matrix(res.q))
    assert np.allclose(res.E, sol.essential_from_rb(res.R, res.b))
    assert np.allclose(res.alpha, np.linalg.norm(scene.points_left, axis=1) / np.linalg.norm(scene.b))
    with pytest.raises(dataclasses_error()):
        res.q = None


def dataclasses_error():
    import dataclasses

    return dataclasses.FrozenInstanceError


def test_options_and_presets():
    assert it.IterationOptions().xtol == 1e-10
    assert it.PRESETS["double"].xtol < it.PRESETS["single"].xtol
    with pytest.raises(ValueError, match="slow_fraction"):
        it.IterationOptions(slow_fraction=2.0)
    with pytest.raises(ValueError, match="rotation_form"):
        it.IterationOptions(rotation_form="euler")
    with pytest.raises(ValueError, match="max_iterations"):
        it.IterationOptions(max_iterations=-1)
    with pytest.raises(ValueError, match="name"):
        it.IterationOptions.preset("fastest")
    s = synthetic_scene(20, rng=60, noise_px=NOISE_PX)
    single = it.refine(s.rays, s.q, s.b, weights="unit", options="single")
    double = it.refine(s.rays, s.q, s.b, weights="unit", options="double")
    assert single.iterations < double.iterations
    assert quat.angle_between(single.q, double.q) < 1e-5
    # estimated weights from the first step on: the same minimum as after unit weights
    w1 = it.refine(s.rays, s.q, s.b, sigma=NOISE_PX / FOCAL)
    w2 = it.refine(s.rays, s.q, s.b, sigma=NOISE_PX / FOCAL,
                   options=it.IterationOptions(unit_weights_first=False))
    assert w2.success and quat.angle_between(w1.q, w2.q) < 1e-7
    # the rotation forms of IJCV (46), (47) and the exact one reach the same minimum
    for form in ("sqrt", "exact"):
        r = it.refine(s.rays, s.q, s.b, scheme="ijcv", weights="unit",
                      options=it.IterationOptions(rotation_form=form))
        assert quat.angle_between(r.q, double.q) < 1e-8


def test_fixed_weights():
    s = synthetic_scene(20, rng=61, noise_px=NOISE_PX)
    w = np.linspace(0.5, 2.0, 20)
    res = it.refine(s.rays, s.q, s.b, weights=w)
    assert np.allclose(res.weights, w)
    e = triple_products(s.rays, s.q, s.b / np.linalg.norm(s.b))
    assert res.error <= np.sum(w * e**2)


def test_bad_input_raises_value_error_naming_the_argument():
    s = synthetic_scene(8, rng=70)
    with pytest.raises(ValueError, match="at least 5"):
        it.refine(s.rays.subset([0, 1, 2, 3]), s.q)
    with pytest.raises(ValueError, match="scheme"):
        it.refine(s.rays, s.q, scheme="newton")
    with pytest.raises(ValueError, match="weights"):
        it.refine(s.rays, s.q, weights="huber")
    with pytest.raises(ValueError, match="weights"):
        it.refine(s.rays, s.q, weights=np.ones(3))
    with pytest.raises(ValueError, match="weights"):
        it.refine(s.rays, s.q, weights=-np.ones(8))
    with pytest.raises(ValueError, match="sigma"):
        it.refine(s.rays, s.q, sigma=-1.0)
    with pytest.raises(ValueError, match="sigma"):
        it.refine(s.rays, s.q, sigma=np.ones(3))
    with pytest.raises(ValueError, match="sigma_right"):
        it.refine(s.rays, s.q, sigma_right=1.0)
    with pytest.raises(ValueError, match="q"):
        it.refine(s.rays, [1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="q"):
        it.refine(s.rays, [np.nan, 0.0, 0.0, 1.0])
    with pytest.raises(ValueError, match="b"):
        it.refine(s.rays, s.q, [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="options"):
        it.refine(s.rays, s.q, options=3)
    with pytest.raises(ValueError, match="keep"):
        it.refine_many(s.rays, s.q[None], keep=np.ones(8))
    with pytest.raises(ValueError, match="starts"):
        it.global_search(s.rays, np.ones((3, 3)))
    with pytest.raises(ValueError, match="rays"):
        it.refine(np.ones((8, 3)), s.q)
    with pytest.raises(ValueError, match="left"):
        it.refine((np.full((8, 3), np.nan), s.rays.right), s.q)


def test_degenerate_input_is_reported_not_raised():
    """Identical left and right bundles (no parallax): a legal but degenerate input."""
    left = random_rays(6, rng=9).left
    rays = RayPairs(left, left.copy())  # zero baseline: no parallax at all
    res = it.refine(rays, [0.9, 0.1, 0.0, 0.0], [1.0, 0.0, 0.0])
    assert isinstance(res, it.OrientationResult)
    assert res.message == it.STATUS_MESSAGES[res.status]
    # zero parallax: every baseline fits, which the condition number reports,
    # and no distance is positive, so a search would never pick it
    assert res.condition > 1e10
    assert not res.mostly_positive
    search = it.global_search(rays, "tetrahedral", weights="unit")
    assert not search.success and search.best is None and "none positive" in search.message


def test_weights_are_those_of_ijcv_eleven(noisy_scene):
    s = noisy_scene
    res = it.refine(s.rays, s.q, s.b, sigma=NOISE_PX / FOCAL)
    w = weights_ijcv(s.rays, res.q, res.b, NOISE_PX / FOCAL, NOISE_PX / FOCAL)
    assert np.allclose(res.weights, w)
    assert res.error == pytest.approx(np.sum(w * res.residuals**2))


@pytest.mark.parametrize("scheme", ["rev", "ijcv"])
def test_analytic_weight_gradient_matches_central_differences(scheme):
    s = synthetic_scene(40, rng=31, noise_px=0.5)
    prob = it._problem(s.rays, "ijcv", 0.5 / 800, 0.7 / 800, None)
    S = it._scheme(scheme)
    b0 = s.b + np.array([0.01, 0.0, -0.02])
    q, x = S.state(quat.update(s.q, [0.01, -0.02, 0.005])[None], (b0 / np.linalg.norm(b0))[None])
    mask = np.ones((1, s.n))

    def wf(qa, xa, ma):
        return it._estimated_weights(prob, *S.qb(qa, xa), ma)

    an = it._sqrt_weight_gradient(S, prob, q, x, wf(q, x, mask), mask)[0]
    h, p = 1e-6, S.n_params
    fd = np.empty_like(an)
    for k in range(p):
        st = h * np.eye(p)[k][None]
        fd[:, k] = (np.sqrt(wf(*S.apply(q, x, st, prob.opts), mask))
                    - np.sqrt(wf(*S.apply(q, x, -st, prob.opts), mask)))[0] / (2 * h)
    # on the constraint surface (the directions the bordered system uses); the central
    # differences carry rounding errors of relative size eps / h (~2e-10, truncation
    # h^2 is smaller): a margin of 1e4 over that
    G = S.constraints(q, x)[0]
    tangent = np.linalg.svd(G)[2][G.shape[0]:].T
    scale = np.max(np.abs(fd @ tangent))
    assert np.max(np.abs((an - fd) @ tangent)) <= 1e4 * EPS / h * scale
    # and the iteration reaches the same minimum either way
    a = it.refine(s.rays, s.q, s.b, scheme=scheme, sigma=0.5 / 800)
    o = it.IterationOptions(weight_gradient="analytic")
    c = it.refine(s.rays, s.q, s.b, scheme=scheme, sigma=0.5 / 800, options=o)
    assert a.success and c.success
    assert quat.angle_between(a.q, c.q) <= 1e-4 * np.max(a.std)
    with pytest.raises(ValueError, match="weight_gradient"):
        it.IterationOptions(weight_gradient="exact")
