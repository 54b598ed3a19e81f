"""Tests of relori.coplanarity: M_i, e_i = t_i, symmetries, closest approach, weights."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from relori import quaternion as Q
from relori.coplanarity import (
    bilinear_matrices,
    closest_approach,
    coplanarity_errors,
    rotated_left,
    triple_products,
    weights_ijcv,
    weights_rev,
)
from relori.rays import RayPairs, random_rays
from tests.conftest import EPS

seeds = st.integers(0, 2**32 - 1)


def random_qb(rng, shape=()):
    q = Q.random(shape, rng=rng)
    b = rng.standard_normal(shape + (3,))
    return q, b / np.linalg.norm(b, axis=-1, keepdims=True)


def e_by_definition(rays, q, d):
    """Rev (8) literally: (r_i d) . (q l_i) with quaternion products."""
    rd = Q.multiply(Q.pure(rays.right), d)
    ql = Q.multiply(q, Q.pure(rays.left))
    return np.sum(rd * ql, axis=-1)


# --- the bilinear matrices -----------------------------------------------------------


@given(seeds)
def test_M_matches_definition_and_is_symmetric_orthogonal(seed):
    rng = np.random.default_rng(seed)
    rays = random_rays(7, rng=rng)
    M = bilinear_matrices(rays)
    assert M.shape == (7, 4, 4)
    # exact: the (i, j) and (j, i) entries are the same products summed in swapped order
    assert np.array_equal(M, np.swapaxes(M, 1, 2))  # Rev (13)
    # entries of M are products of unit-ray components (rounded to ~eps); M M and the
    # trace are 4-term sums of them: a few eps, 16 eps with |l|^2 |r|^2 - 1 ~ 4 eps
    assert np.allclose(M @ M, np.eye(4), rtol=0, atol=16 * EPS)  # symmetric + orthogonal
    assert np.allclose(np.trace(M, axis1=1, axis2=2), 0.0, atol=8 * EPS)
    # M_i = R(l_i)^T L(r_i): 4-term sums of unit-size products, two ways
    lm = Q.right_matrix(Q.pure(rays.left))
    rm = Q.left_matrix(Q.pure(rays.right))
    assert np.allclose(M, np.swapaxes(lm, 1, 2) @ rm, rtol=0, atol=8 * EPS)
    q, d = rng.standard_normal((2, 4))
    # two evaluations of a 16-term bilinear form with terms of size ~|q| |d|
    tol = 16 * EPS * np.linalg.norm(q) * np.linalg.norm(d)
    assert np.allclose(coplanarity_errors(rays, q, d), e_by_definition(rays, q, d), rtol=0, atol=tol)


@given(seeds)
def test_e_equals_triple_product_for_d_equal_bq(seed):
    """e_i = t_i whenever d = b q with unit q (Rev (1)-(8)), not only at the truth."""
    rng = np.random.default_rng(seed)
    rays = random_rays(9, rng=rng)
    q, b = random_qb(rng, (3,))
    b = 2.5 * b  # any length
    d = Q.multiply(Q.pure(b), q)
    # e = q^T M d with |d| = |b| and t = b . (l' x r): two formulas, each to a dozen eps |b|
    tol = 32 * EPS * np.linalg.norm(b, axis=-1, keepdims=True)
    assert np.allclose(coplanarity_errors(rays, q, d), triple_products(rays, q, b), rtol=0, atol=tol)


def test_residuals_vanish_at_ground_truth(scene):
    e = coplanarity_errors(scene.rays, scene.q, scene.d)
    t = triple_products(scene.rays, scene.q, scene.b)
    # rounding noise only: unit rays (each rounded to ~eps), unit q, a dozen operations on
    # terms of size <= |b|.  Noise of 0.5 px (test below) gives ~1e-4.
    tol = 16 * EPS * np.linalg.norm(scene.b)
    assert np.max(np.abs(e)) <= tol
    assert np.max(np.abs(t)) <= tol
    assert np.allclose(e, t, rtol=0, atol=2 * tol)
    # sign of q is irrelevant for t
    assert np.max(np.abs(triple_products(scene.rays, -scene.q, scene.b))) <= tol


def test_residuals_do_not_vanish_elsewhere(scene, rng):
    q, b = random_qb(rng)
    assert np.max(np.abs(triple_products(scene.rays, q, b))) > 1e-2


def test_residuals_small_with_noise(noisy_scene):
    t = triple_products(noisy_scene.rays, noisy_scene.q, noisy_scene.b)
    # 0.5 px at f = 800 is ~6e-4 rad; |t| <~ |b| times that
    assert 1e-6 < np.sqrt(np.mean(t**2)) < 5e-3


def test_batched_errors_match_loop(random_bundle, rng):
    q = rng.standard_normal((5, 1, 4))
    d = rng.standard_normal((1, 3, 4))
    e = coplanarity_errors(random_bundle, q, d)
    assert e.shape == (5, 3, random_bundle.n)
    for i in range(5):
        for j in range(3):
            assert np.allclose(e[i, j], e_by_definition(random_bundle, q[i, 0], d[0, j]))
    qb, bb = random_qb(rng, (4,))
    t = triple_products(random_bundle, qb, bb)
    assert t.shape == (4, random_bundle.n)
    assert np.allclose(t[2], triple_products(random_bundle, qb[2], bb[2]))
    assert rotated_left(random_bundle, qb).shape == (4, random_bundle.n, 3)


def test_complex_errors_are_bilinear(random_bundle, rng):
    q1, q2, d = rng.standard_normal((3, 4)) + 1j * rng.standard_normal((3, 4))
    a, c = 0.3 - 2j, 1.5 + 0.5j
    e = coplanarity_errors(random_bundle, q1, d)
    assert e.dtype == np.complex128
    assert np.allclose(e, e_by_definition(random_bundle, q1, d))
    lhs = coplanarity_errors(random_bundle, a * q1 + c * q2, d)
    rhs = a * e + c * coplanarity_errors(random_bundle, q2, d)
    assert np.allclose(lhs, rhs)


# --- symmetries (Rev section 1.2, IJCV section 9.1) --------------------------------------


@given(seeds)
def test_swap_invariance_is_exact_for_any_q_d(seed):
    """e(q, d) = e(d, q) for all quaternions, real or complex (M_i symmetric)."""
    rng = np.random.default_rng(seed)
    rays = random_rays(6, rng=rng)
    q, d = rng.standard_normal((2, 4)) + 1j * rng.standard_normal((2, 4))
    # same 16 terms summed in another order: rounding of terms of size ~|q| |d|
    tol = 16 * EPS * np.linalg.norm(q) * np.linalg.norm(d)
    assert np.allclose(coplanarity_errors(rays, d, q), coplanarity_errors(rays, q, d), rtol=0, atol=tol)
    assert np.allclose(coplanarity_errors(rays, -q, d), -coplanarity_errors(rays, q, d))
    assert np.allclose(coplanarity_errors(rays, q, -d), -coplanarity_errors(rays, q, d))


def test_dual_flips_sign_not_magnitude(noisy_scene, rng):
    """IJCV (56)-(62): q -> b q (same b) negates every t_i, exactly, for any unit b."""
    s = noisy_scene
    for q, b in [(s.q, s.b), random_qb(rng)]:
        # "exactly" up to rounding: both sides are triple products (or bilinear forms)
        # of unit rays and |b| = |q_dual| = |d| = 1, each to within a few eps
        tol = 16 * EPS * np.linalg.norm(b)
        t = triple_products(s.rays, q, b)
        q_dual = Q.multiply(Q.pure(b), q)
        assert np.allclose(triple_products(s.rays, q_dual, b), -t, rtol=0, atol=tol)
        # in (q, d) form the dual is (d, -q): e changes sign
        d = Q.multiply(Q.pure(b), q)
        e = coplanarity_errors(s.rays, q, d)
        assert np.allclose(coplanarity_errors(s.rays, d, -q), -e, rtol=0, atol=tol)
        assert np.allclose(coplanarity_errors(s.rays, d, q), e, rtol=0, atol=tol)
        # and the swap is the dual with the baseline reversed
        assert np.allclose(triple_products(s.rays, q_dual, -b), t, rtol=0, atol=tol)


def test_left_right_interchange_symmetry(random_bundle, rng):
    """Rev section 1.2 says t is "symmetric in l and r".  Precisely: the swapped
    bundle has the same errors at the *conjugated* pair (q*, d*), which is the
    inverse orientation (rotation R^T, baseline -R^T b); M_i itself is not
    symmetric in l and r (its l x r entries change sign)."""
    q, d = rng.standard_normal((2, 4))
    swapped = RayPairs(random_bundle.right, random_bundle.left)
    e = coplanarity_errors(random_bundle, q, d)
    assert np.allclose(coplanarity_errors(swapped, Q.conjugate(q), Q.conjugate(d)), e)
    assert not np.allclose(coplanarity_errors(swapped, q, d), e)
    # physical reading for a unit q and d = b q
    q, b = random_qb(rng)
    d = Q.multiply(Q.pure(b), q)
    b_inv = Q.multiply(Q.conjugate(d), q)[1:]  # b of the pair (q*, d*)
    assert np.allclose(b_inv, -Q.to_matrix(q).T @ b)


# --- closest approach (IJCV (2)-(5)) ------------------------------------------------------


def test_closest_approach_at_ground_truth(scene):
    ca = closest_approach(scene.rays, scene.q, scene.b)
    assert np.allclose(ca.alpha, np.linalg.norm(scene.points_left, axis=1))
    assert np.allclose(ca.beta, np.linalg.norm(scene.points_right, axis=1))
    assert np.max(np.abs(ca.gamma)) < 1e-12 and np.max(np.abs(ca.distance)) < 1e-12
    alpha, beta, gamma, distance = ca  # a named tuple
    assert np.all(alpha > 0) and np.all(beta > 0)


def test_closest_approach_solves_ijcv_2(random_bundle, rng):
    q, b = random_qb(rng, (3,))
    ca = closest_approach(random_bundle, q, b)
    lp = rotated_left(random_bundle, q)
    r = random_bundle.right
    c = np.cross(lp, r)
    lhs = ca.alpha[..., None] * lp + ca.gamma[..., None] * c
    rhs = b[:, None, :] + ca.beta[..., None] * r
    assert np.allclose(lhs, rhs, atol=1e-12)
    # the connecting segment is perpendicular to both rays; its length is |distance|
    seg = ca.alpha[..., None] * lp - (b[:, None, :] + ca.beta[..., None] * r)
    assert np.allclose(np.sum(seg * lp, -1), 0.0, atol=1e-12)
    assert np.allclose(np.sum(seg * r, -1), 0.0, atol=1e-12)
    assert np.allclose(np.linalg.norm(seg, axis=-1), np.abs(ca.distance), atol=1e-12)
    t = triple_products(random_bundle, q, b)
    assert np.allclose(ca.distance, t / np.linalg.norm(c, axis=-1))  # IJCV (5)
    # reversing the baseline negates alpha, beta and gamma (IJCV section 5)
    rev = closest_approach(random_bundle, q, -b)
    for x, y in zip(rev, ca):
        assert np.allclose(x, -y)


def test_closest_approach_parallel_rays_is_not_an_error():
    rays = RayPairs([[0.0, 0, 1], [1.0, 0, 0]], [[0.0, 0, 1], [0, 1.0, 0]])
    ca = closest_approach(rays, [1.0, 0, 0, 0], [1.0, 0, 0])
    assert not np.isfinite(ca.alpha[0]) or np.isnan(ca.alpha[0])
    assert np.all(np.isfinite([ca.alpha[1], ca.beta[1]]))


def test_closest_approach_rejects_complex():
    rays = random_rays(3, rng=0)
    with pytest.raises(ValueError, match="q must be real"):
        closest_approach(rays, [1j, 0, 0, 0], [1.0, 0, 0])


# --- weights (IJCV (11), Rev (17)) ---------------------------------------------------------


def test_weights_match_ijcv_9_10(noisy_scene):
    s = noisy_scene
    sl, sr = 1e-3, 2e-3
    w = weights_ijcv(s.rays, s.q, s.b, sigma_l=sl, sigma_r=sr)
    ca = closest_approach(s.rays, s.q, s.b)
    c = np.cross(rotated_left(s.rays, s.q), s.rays.right)
    var_t = np.sum(c * c, -1) * (ca.alpha**2 * sl**2 + ca.beta**2 * sr**2)  # IJCV (9)
    assert np.allclose(w, 1.0 / var_t)  # IJCV (10), sigma_0 = 1
    assert np.allclose(weights_ijcv(s.rays, s.q, s.b, sl, sr, sigma_0=3.0), 9.0 * w)
    assert np.allclose(weights_ijcv(s.rays, s.q, -s.b, sl, sr), w)


def test_weights_rev_equals_ijcv(noisy_scene, rng):
    s = noisy_scene
    q, b = random_qb(rng, (2,))
    d = Q.multiply(Q.pure(b), q)
    sl = rng.uniform(0.5, 2.0, s.n)
    assert np.allclose(weights_rev(s.rays, q, d, sl, 1.0), weights_ijcv(s.rays, q, b, sl, 1.0))
    assert weights_rev(s.rays, q, d).shape == (2, s.n)


def test_weights_bad_sigmas():
    rays = random_rays(4, rng=0)
    q, b = [1.0, 0, 0, 0], [1.0, 0, 0]
    with pytest.raises(ValueError, match="sigma_l must be finite and > 0"):
        weights_ijcv(rays, q, b, sigma_l=0.0)
    with pytest.raises(ValueError, match="sigma_r must be a scalar or .* n = 4"):
        weights_ijcv(rays, q, b, sigma_r=np.ones(3))
    with pytest.raises(ValueError, match="sigma_0 must be a scalar"):
        weights_rev(rays, q, [0, 1.0, 0, 0], sigma_0=[1.0, 2.0])


def test_rays_argument_validation():
    rays = random_rays(3, rng=0)
    q, d = np.eye(4)[:2]
    as_tuple = coplanarity_errors((rays.left, rays.right), q, d)
    assert np.allclose(as_tuple, coplanarity_errors(rays, q, d))
    with pytest.raises(ValueError, match="rays must be a RayPairs"):
        coplanarity_errors(rays.left, q, d)
    with pytest.raises(ValueError, match="left contains NaN"):
        bilinear_matrices((np.full((2, 3), np.nan), np.ones((2, 3))))
    with pytest.raises(ValueError, match="d must have shape"):
        coplanarity_errors(rays, q, d[:3])
    with pytest.raises(ValueError, match="b must have shape"):
        triple_products(rays, q, d)
