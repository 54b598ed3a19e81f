"""Tests of relori.solutions: conversions, essential matrix, 8-fold group, dual, positivity."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from relori import quaternion as Q
from relori.coplanarity import closest_approach, coplanarity_errors, triple_products
from relori.rays import synthetic_scene
from relori.solutions import (
    b_from_qd,
    d_from_qb,
    decompose_essential,
    dual,
    essential_from_qd,
    essential_from_rb,
    half_turn,
    is_positive,
    normalize_essential,
    qd_from_rb,
    rb_from_qd,
    sign_counts,
    sign_group,
    skew,
    swap,
)
from tests.conftest import EPS

seeds = st.integers(0, 2**32 - 1)


def random_qb(rng, shape=()):
    q = Q.random(shape, rng=rng)
    b = rng.standard_normal(shape + (3,))
    return q, b / np.linalg.norm(b, axis=-1, keepdims=True)


def epipolar(E, rays):
    return np.einsum("ni,...ij,nj->...n", rays.right, E, rays.left)


# --- (q, d) <-> (R, b) ---------------------------------------------------------------


@given(seeds)
def test_qd_conversions_round_trip(seed):
    rng = np.random.default_rng(seed)
    q, b = random_qb(rng, (5,))
    b = b * rng.uniform(0.1, 10.0, (5, 1))
    d = d_from_qb(q, b)
    # Rev (9): d = b q is a 16-term product and q . d a 4-term sum, terms of size ~|b|
    assert np.allclose(Q.dot(q, d), 0.0, atol=16 * EPS * np.linalg.norm(b, axis=-1))
    assert np.allclose(Q.norm(d), np.linalg.norm(b, axis=-1))
    assert np.allclose(b_from_qd(q, d), b)  # Rev (10)
    assert np.allclose(b_from_qd(3.0 * q, 3.0 * d), b)  # scale of (q, d) together
    R, b2 = rb_from_qd(q, d)
    assert np.allclose(R, Q.to_matrix(q)) and np.allclose(b2, b)
    q3, d3 = qd_from_rb(R, b)
    # same (R, b): (q, d) up to a common sign
    s = np.sign(np.sum(q3 * q, axis=-1))[:, None]
    assert np.allclose(q3, s * q) and np.allclose(d3, s * d)


def test_conversions_complex(rng):
    q = rng.standard_normal(4) + 1j * rng.standard_normal(4)
    b = rng.standard_normal(3) + 1j * rng.standard_normal(3)
    d = d_from_qb(q, b)
    assert np.isclose(Q.dot(q, d), 0.0)
    assert np.allclose(b_from_qd(q, d), b)
    R, b2 = rb_from_qd(q, d)
    assert np.allclose(R.T @ R, np.eye(3)) and np.allclose(b2, b)


def test_qd_from_rb_broadcasts():
    q, d = qd_from_rb(np.eye(3), np.eye(3))
    assert q.shape == (3, 4) and d.shape == (3, 4)
    assert np.allclose(d[:, 1:], np.eye(3))


# --- essential matrix ----------------------------------------------------------------------


def test_essential_satisfies_epipolar_constraint(scene):
    E = essential_from_rb(scene.R, scene.b)
    # |E|_F = 1 and unit rays: r^T E l is a 9-term sum of unit-size products, and E and
    # the rays are themselves rounded; 16 eps
    assert np.max(np.abs(epipolar(E, scene.rays))) <= 16 * EPS
    assert np.isclose(np.linalg.norm(E), 1.0)
    # entries of a unit-norm matrix by two formulas: a few roundings each
    assert np.allclose(essential_from_qd(scene.q, scene.d), E, rtol=0, atol=8 * EPS)
    # rank 2 with equal non-zero singular values; the SVD is backward stable:
    # |sigma - sigma_exact| <= a few eps ||E||_2
    sv = np.linalg.svd(E, compute_uv=False)
    assert np.allclose(sv, [1 / np.sqrt(2), 1 / np.sqrt(2), 0.0], rtol=0, atol=8 * EPS)


def test_essential_raw_convention(noisy_scene, rng):
    """OpenCV: E = [t]_x R with t = -b, and r^T E l = -t_i (IJCV (1))."""
    s = noisy_scene
    q, b = random_qb(rng)
    R = Q.to_matrix(q)
    E = essential_from_rb(R, b, normalize=False)
    assert np.allclose(E, skew(-b) @ R)
    assert np.allclose(epipolar(E, s.rays), -triple_products(s.rays, q, b))
    # OpenCV's x2 = R x1 + t maps left-frame points to right-frame points
    assert np.allclose(s.points_left @ s.R.T + (-s.b), s.points_right)


def test_normalize_essential_sign_rule(rng):
    E = rng.standard_normal((50, 3, 3))
    N = normalize_essential(E)
    flat = N.reshape(50, 9)
    assert np.allclose(np.linalg.norm(flat, axis=1), 1.0)
    mag = np.abs(flat)
    lead = np.argmax(mag >= 0.5 * mag.max(axis=1, keepdims=True), axis=1)
    assert np.all(flat[np.arange(50), lead] > 0)
    assert np.allclose(normalize_essential(-3.0 * E), N)  # scale and sign invariant
    # idempotent up to the rounding of a norm and a division of unit-norm entries
    assert np.allclose(normalize_essential(N), N, rtol=0, atol=8 * EPS)
    # entries tied in magnitude up to rounding (R = I, t along z): the entry
    # (0, 1) is the first above half the maximum, whichever of the two is larger
    # (factors 1 +- EPS: a rounding-level difference either way)
    for eps in (EPS, -EPS):
        tie = skew([0.0, 0.0, 1.0]) * (1 + np.array([[0, eps, 0], [-eps, 0, 0], [0, 0, 0]]))
        assert normalize_essential(tie)[0, 1] > 0 and normalize_essential(-tie)[0, 1] > 0


def test_normalize_essential_complex(rng):
    E = rng.standard_normal((3, 3)) + 1j * rng.standard_normal((3, 3))
    N = normalize_essential(E)
    assert np.isclose(np.linalg.norm(N), 1.0)
    assert np.allclose(normalize_essential((0.3 - 2j) * E), N)
    lead = np.flatnonzero(np.abs(N.ravel()) >= 0.5 * np.abs(N).max())[0]
    assert np.isclose(N.ravel()[lead].imag, 0.0) and N.ravel()[lead].real > 0


def test_complex_essential_matches_bilinear_errors(rng):
    """For complex (q, d = b q): e_i = -(q . q) r_i^T E_raw l_i."""
    from relori.rays import random_rays

    rays = random_rays(6, rng=rng)
    q = rng.standard_normal(4) + 1j * rng.standard_normal(4)
    b = rng.standard_normal(3) + 1j * rng.standard_normal(3)
    d = d_from_qb(q, b)
    E = essential_from_qd(q, d, normalize=False)
    assert np.allclose(coplanarity_errors(rays, q, d), -Q.dot(q, q) * epipolar(E, rays))


@pytest.mark.parametrize(
    "E, match",
    [
        (np.zeros((3, 3)), "non-zero"),
        (np.full((3, 3), np.nan), "finite"),
        (np.eye(2), "shape"),
    ],
)
def test_essential_bad_input(E, match):
    with pytest.raises(ValueError, match=f"^E .*{match}|^E must"):
        normalize_essential(E)
    with pytest.raises(ValueError, match="^E "):
        decompose_essential(E)


def test_decompose_rejects_complex():
    with pytest.raises(ValueError, match="E must be real"):
        decompose_essential(np.eye(3) * 1j)


def _contains(R, b, R0, b0, atol=1e-10):
    return [
        bool(np.allclose(Ri, R0, atol=atol) and np.allclose(bi, b0, atol=atol))
        for Ri, bi in zip(R, b)
    ]


def test_decompose_contains_truth_and_exactly_one_positive(scene):
    s = scene
    R, b = decompose_essential(essential_from_rb(s.R, s.b))
    assert R.shape == (4, 3, 3) and b.shape == (4, 3)
    assert np.allclose(np.linalg.norm(b, axis=-1), 1.0)
    assert np.allclose(np.swapaxes(R, -1, -2) @ R, np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(R), 1.0)
    hits = _contains(R, b, s.R, s.b / np.linalg.norm(s.b))
    assert sum(hits) == 1
    q = Q.from_matrix(R)
    positive = is_positive(s.rays, q, b)
    assert positive.tolist() == hits  # the positive candidate is the truth


@given(seeds)
def test_decompose_structure(seed):
    rng = np.random.default_rng(seed)
    q, b = random_qb(rng)
    E = essential_from_rb(Q.to_matrix(q), b, normalize=False)
    R, bs = decompose_essential(E)
    raw = essential_from_rb(R, bs, normalize=False)
    # candidates 0, 1 reproduce +E, candidates 2, 3 reproduce -E (up to a positive factor)
    for k, sign in enumerate([1, 1, -1, -1]):
        assert np.allclose(raw[k], sign * E, atol=1e-12)
    # Rb = R_b(pi) Ra: a swap pair (0, 1), duals (0, 3), baseline reversal (0, 2)
    assert np.allclose(R[1], half_turn(bs[0]) @ R[0], atol=1e-12)
    assert np.allclose(bs[1], -bs[0]) and np.allclose(bs[3], bs[0]) and np.allclose(bs[2], -bs[0])
    # the truth is among them
    assert sum(_contains(R, bs, Q.to_matrix(q), b)) == 1


def test_decompose_batched_and_noisy(rng):
    q, b = random_qb(rng, (2, 3))
    E = essential_from_rb(Q.to_matrix(q), b) + 1e-3 * rng.standard_normal((2, 3, 3, 3))
    R, bs = decompose_essential(E)
    assert R.shape == (2, 3, 4, 3, 3) and bs.shape == (2, 3, 4, 3)
    assert np.allclose(np.swapaxes(R, -1, -2) @ R, np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(R), 1.0)
    err = np.min(
        np.linalg.norm(R - Q.to_matrix(q)[..., None, :, :], axis=(-2, -1))
        + np.linalg.norm(bs - b[..., None, :], axis=-1),
        axis=-1,
    )
    assert np.all(err < 1e-2)


# --- the 8-fold group, the dual, the swap ----------------------------------------------------


def test_sign_group_errors_and_essential(noisy_scene):
    s = noisy_scene
    qs, ds = sign_group(s.q, s.d)
    assert qs.shape == (8, 4) and ds.shape == (8, 4)
    e = coplanarity_errors(s.rays, s.q, s.d)
    eg = coplanarity_errors(s.rays, qs, ds)
    # sign changes are exact; the swapped members sum the same 16 terms (size ~|q| |d|)
    # in another order
    signs = np.array([1, 1, -1, -1, 1, 1, -1, -1])[:, None]
    assert np.allclose(eg, signs * e, rtol=0, atol=16 * EPS * np.linalg.norm(s.d))
    # one normalised E for all eight: unit-norm entries by different formulas
    E = essential_from_qd(qs, ds)
    assert np.allclose(E, E[0], rtol=0, atol=8 * EPS)
    # pairs (0,1), (2,3), (4,5), (6,7) are physically identical; four distinct (R, b)
    R, b = rb_from_qd(qs, ds)
    for k in range(0, 8, 2):
        assert np.allclose(R[k], R[k + 1]) and np.allclose(b[k], b[k + 1])
    Rc, bc = decompose_essential(E[0])
    for k in range(0, 8, 2):
        assert sum(_contains(Rc, bc, R[k], b[k])) == 1


def test_sign_group_batched(rng):
    q, b = random_qb(rng, (3,))
    qs, ds = sign_group(q, d_from_qb(q, b))
    assert qs.shape == (3, 8, 4)


def test_dual_is_half_turn_about_baseline(scene):
    """IJCV section 9.1: the dual keeps b and turns the left bundle by pi about b."""
    s = scene
    qd, dd = dual(s.q, s.d)
    R, b = rb_from_qd(qd, dd)
    assert np.allclose(b, s.b)
    assert np.allclose(R, half_turn(s.b) @ s.R)
    assert np.allclose(qd, Q.multiply(Q.pure(s.b), s.q))  # q' = b q
    assert np.allclose(Q.dot(qd, dd), 0.0) and np.isclose(Q.norm(dd), 1.0)
    # un-normalised E changes sign; normalised E is the same
    E = essential_from_qd(s.q, s.d, normalize=False)
    assert np.allclose(essential_from_qd(qd, dd, normalize=False), -E)
    assert np.allclose(essential_from_qd(qd, dd), essential_from_qd(s.q, s.d))
    # and R' = R_b(pi) R gives the same E up to sign directly
    assert np.allclose(essential_from_rb(half_turn(s.b) @ s.R, s.b, normalize=False), -E)
    # applying the dual twice gives (-q, -d): the same physical solution
    q2, d2 = dual(qd, dd)
    assert np.allclose(q2, -s.q) and np.allclose(d2, -s.d)


def test_swap_is_dual_with_reversed_baseline(scene):
    s = scene
    qs, ds = swap(s.q, s.d)
    R, b = rb_from_qd(qs, ds)
    assert np.allclose(b, -s.b)
    assert np.allclose(R, half_turn(s.b) @ s.R)
    E = essential_from_qd(s.q, s.d, normalize=False)
    assert np.allclose(essential_from_qd(qs, ds, normalize=False), E)
    assert np.allclose(coplanarity_errors(s.rays, qs, ds), coplanarity_errors(s.rays, s.q, s.d))


def test_dual_flips_exactly_one_of_alpha_beta(scene):
    """IJCV (63)-(65): noise-free, each ray pair has exactly one of alpha', beta' negative."""
    s = scene
    for pair in (dual(s.q, s.d), swap(s.q, s.d)):
        q, d = pair
        b = b_from_qd(q, d)
        c = sign_counts(s.rays, q, b)
        assert c.n_alpha_negative + c.n_beta_negative == s.n
        assert c.n_positive == 0 and c.n_both_negative == 0 and c.n_undetermined == 0
        ca = closest_approach(s.rays, q, b)
        negative = np.count_nonzero(ca.alpha < 0) + np.count_nonzero(ca.beta < 0)
        assert negative == s.n  # exactly half of the 2n distances
        assert not is_positive(s.rays, q, b)


def test_dual_roughly_half_negative_with_noise(noisy_scene):
    s = noisy_scene
    q, d = dual(s.q, s.d)
    ca = closest_approach(s.rays, q, b_from_qd(q, d))
    frac = (np.count_nonzero(ca.alpha < 0) + np.count_nonzero(ca.beta < 0)) / (2 * s.n)
    assert 0.4 <= frac <= 0.6
    assert is_positive(s.rays, s.q, s.b)  # the truth stays positive under small noise


def test_positivity_of_the_four_solutions(scene):
    s = scene
    assert is_positive(s.rays, s.q, s.b)
    c = sign_counts(s.rays, s.q, s.b)
    assert c.n_positive == s.n
    c = sign_counts(s.rays, s.q, -s.b)  # baseline reversal flips both signs (IJCV section 5)
    assert c.n_both_negative == s.n and not is_positive(s.rays, s.q, -s.b)
    qs, ds = sign_group(s.q, s.d)
    pos = is_positive(s.rays, qs, b_from_qd(qs, ds))
    assert pos.tolist() == [True, True] + [False] * 6


def test_sign_counts_batched(scene, rng):
    q, b = random_qb(rng, (7,))
    c = sign_counts(scene.rays, q, b)
    total = sum(c)  # the five counts
    assert np.all(total == scene.n) and c.n_positive.shape == (7,)
    rev = sign_counts(scene.rays, q, -b)
    assert np.array_equal(rev.n_positive, c.n_both_negative)
    assert np.array_equal(rev.n_alpha_negative, c.n_beta_negative)
    assert np.array_equal(is_positive(scene.rays, q, b), c.n_positive == scene.n)


def test_half_turn():
    H = half_turn([1.0, 2.0, 2.0])
    assert np.allclose(H @ H, np.eye(3)) and np.isclose(np.linalg.det(H), 1.0)
    assert np.allclose(H, Q.to_matrix(Q.from_axis_angle([1.0, 2.0, 2.0], np.pi)))
    with pytest.raises(ValueError, match="axis must be non-zero"):
        half_turn([0.0, 0.0, 0.0])


def test_wide_baseline_scene_positive_solution_unique():
    s = synthetic_scene(40, rng=77, baseline_length=3.0, depth_range=(5.0, 20.0), noise_px=0.2)
    R, b = decompose_essential(essential_from_rb(s.R, s.b))
    assert np.count_nonzero(is_positive(s.rays, Q.from_matrix(R), b)) == 1
