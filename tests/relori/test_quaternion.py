"""Tests of relori.quaternion: algebra, rotation matrices, sampling, increments."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from relori import quaternion as Q
from tests.conftest import EPS, TINY

coord = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
any_quat = st.tuples(coord, coord, coord, coord).map(np.array)
nonzero_quat = any_quat.filter(lambda q: np.linalg.norm(q) > 1e-3)
unit_quat = nonzero_quat.map(lambda q: q / np.linalg.norm(q))
vector = st.tuples(coord, coord, coord).map(np.array)
axis = vector.filter(lambda v: np.linalg.norm(v) > 1e-3)
# angles within 1e-12 .. 1e-1 of a half turn, and exact half turns
near_pi = st.floats(0.0, 12.0).map(lambda k: np.pi - 10.0 ** (-k)) | st.just(np.pi)


def same_rotation(p, q, atol=1e-12):
    """p and q equal up to sign (unit quaternions: an absolute tolerance only)."""
    return np.allclose(p, q, rtol=0, atol=atol) or np.allclose(p, -q, rtol=0, atol=atol)


def product_tol(*factors, k=8):
    """Rounding bound for products of quaternions: k EPS |p| |q| ..., plus TINY.

    An entry of p q is a 4-term sum of products p_i q_j; it is at most |p| |q| and is
    rounded to within ~4 EPS |p| |q|.  Two ways of computing it differ by at most twice
    that (k = 8).  TINY covers subnormal inputs, where rounding is absolute.
    """
    return k * EPS * np.prod([np.hypot.reduce(f) for f in factors]) + TINY  # |f|, no underflow


# --- algebra -----------------------------------------------------------------


def test_basis_products():
    one, i, j, k = np.eye(4)
    assert np.array_equal(Q.multiply(i, j), k)
    assert np.array_equal(Q.multiply(j, k), i)
    assert np.array_equal(Q.multiply(k, i), j)
    for u in (i, j, k):
        assert np.array_equal(Q.multiply(u, u), -one)
    assert np.array_equal(Q.multiply(Q.multiply(i, j), k), -one)  # ijk = -1


@given(any_quat, any_quat, any_quat)
def test_multiply_associative_and_matrices(p, q, r):
    pq = Q.multiply(p, q)
    assert np.allclose(Q.multiply(pq, r), Q.multiply(p, Q.multiply(q, r)), atol=1e-12)
    assert np.allclose(Q.left_matrix(p) @ q, pq, rtol=0, atol=product_tol(p, q))
    assert np.allclose(Q.right_matrix(q) @ p, pq, rtol=0, atol=product_tol(p, q))
    # left and right multiplications commute (associativity)
    assert np.allclose(
        Q.left_matrix(p) @ Q.right_matrix(r), Q.right_matrix(r) @ Q.left_matrix(p),
        rtol=0, atol=product_tol(p, r),
    )


@given(any_quat, any_quat)
def test_conjugate_and_norm_identities(p, q):
    # (p q)* = q* p*, |p q| = |p| |q| (Rev (53)), q q* = (q.q) e (Rev (50))
    tol = product_tol(p, q)
    assert np.allclose(
        Q.conjugate(Q.multiply(p, q)), Q.multiply(Q.conjugate(q), Q.conjugate(p)), rtol=0, atol=tol
    )
    # the norm sums unscaled squares, which underflow for norms below sqrt(TINY)
    assert np.isclose(Q.norm(Q.multiply(p, q)), Q.norm(p) * Q.norm(q), rtol=0,
                      atol=tol + np.sqrt(TINY))
    assert np.allclose(Q.multiply(q, Q.conjugate(q)), Q.dot(q, q) * np.eye(4)[0], rtol=0,
                       atol=product_tol(q, q))
    assert np.allclose(Q.left_matrix(Q.conjugate(q)), Q.left_matrix(q).T)
    assert np.allclose(Q.right_matrix(Q.conjugate(q)), Q.right_matrix(q).T)


@given(any_quat, any_quat, unit_quat)
def test_dot_identities(a, b, q):
    # Rev (52) and (54); |q| = 1: two products and a dot, three rounded 4-term sums
    tol = product_tol(a, b, k=16)
    assert np.isclose(Q.dot(Q.multiply(a, q), Q.multiply(b, q)), Q.dot(a, b), rtol=0, atol=tol)
    rhs = Q.dot(a, Q.multiply(b, Q.conjugate(q)))
    assert np.isclose(Q.dot(Q.multiply(a, q), b), rhs, rtol=0, atol=tol)


def test_batched_broadcasting(rng):
    p = rng.standard_normal((5, 1, 4))
    q = rng.standard_normal((1, 3, 4))
    pq = Q.multiply(p, q)
    assert pq.shape == (5, 3, 4)
    for i in range(5):
        for j in range(3):
            assert np.allclose(pq[i, j], Q.left_matrix(p[i, 0]) @ q[0, j])
    assert Q.left_matrix(p).shape == (5, 1, 4, 4)
    assert Q.to_matrix(q).shape == (1, 3, 3, 3)
    assert Q.rotate(p, rng.standard_normal((3, 3))).shape == (5, 3, 3)


def test_complex_algebra(rng):
    p = rng.standard_normal((6, 4)) + 1j * rng.standard_normal((6, 4))
    q = rng.standard_normal((6, 4)) + 1j * rng.standard_normal((6, 4))
    pq = Q.multiply(p, q)
    assert pq.dtype == np.complex128
    assert np.allclose(np.einsum("nij,nj->ni", Q.left_matrix(p), q), pq)
    assert np.allclose(np.einsum("nij,nj->ni", Q.right_matrix(q), p), pq)
    # conjugation is quaternionic, not complex
    assert np.allclose(Q.conjugate(q)[:, 0], q[:, 0])
    # R(q) of a complex q is complex orthogonal with det 1, and multiplicative
    R = Q.to_matrix(q)
    assert np.allclose(np.swapaxes(R, -1, -2) @ R, np.eye(3), atol=1e-10)
    assert np.allclose(np.linalg.det(R), 1.0)
    assert np.allclose(Q.to_matrix(pq), Q.to_matrix(p) @ R, atol=1e-10)
    v = rng.standard_normal((6, 3))
    assert np.allclose(Q.rotate(q, v), np.einsum("nij,nj->ni", R, v))


def test_shape_errors_name_argument():
    with pytest.raises(ValueError, match="p must have shape"):
        Q.multiply([1, 2, 3], [1, 0, 0, 0])
    with pytest.raises(ValueError, match="q must have shape"):
        Q.to_matrix(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="v must have shape"):
        Q.rotate([1, 0, 0, 0], [1, 2])
    with pytest.raises(ValueError, match="q must be non-zero"):
        Q.normalize([[1, 0, 0, 0], [0, 0, 0, 0]])
    with pytest.raises(ValueError, match="q must be finite"):
        Q.normalize([np.nan, 0, 0, 1])
    with pytest.raises(ValueError, match="numeric"):
        Q.multiply(["a", "b", "c", "d"], [1, 0, 0, 0])


def test_normalize_extreme_scales():
    for s in (1e-200, 1e200):
        q = Q.normalize(s * np.array([1.0, 2.0, 2.0, 4.0]))
        # no overflow or underflow: a scaling, a norm and a division, a few roundings
        assert np.allclose(q, np.array([1.0, 2.0, 2.0, 4.0]) / 5.0, rtol=4 * EPS, atol=0)


# --- rotations -----------------------------------------------------------------


@given(nonzero_quat)
def test_rotation_matrix_orthonormal_det_one(q):
    R = Q.to_matrix(q)
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.isclose(np.linalg.det(R), 1.0, atol=1e-12)
    # scale invariance, sign invariance (IJCV (55))
    assert np.allclose(Q.to_matrix(-3.0 * q), R, atol=1e-12)
    assert np.allclose(Q.to_matrix(q, normalize=False), Q.dot(q, q) * R, atol=1e-12)


@given(unit_quat, vector)
def test_rotate_matches_sandwich_matrix_and_sign(q, v):
    sandwich = Q.multiply(Q.multiply(q, Q.pure(v)), Q.conjugate(q))  # IJCV (42)
    assert abs(sandwich[0]) < 1e-12
    assert np.allclose(Q.rotate(q, v), sandwich[1:], atol=1e-12)
    assert np.allclose(Q.rotate(q, v), Q.to_matrix(q) @ v, atol=1e-12)
    assert np.allclose(Q.rotate(-q, v), Q.rotate(q, v), atol=1e-12)
    assert np.isclose(np.linalg.norm(Q.rotate(q, v)), np.linalg.norm(v), atol=1e-12)


@given(axis, st.floats(-np.pi, np.pi), vector)
def test_axis_angle_matches_rodrigues(w, theta, v):
    # IJCV (21): cos t r + sin t (w x r) + (1 - cos t)(w . r) w
    u = w / np.linalg.norm(w)
    rod = np.cos(theta) * v + np.sin(theta) * np.cross(u, v) + (1 - np.cos(theta)) * (u @ v) * u
    assert np.allclose(Q.rotate(Q.from_axis_angle(w, theta), v), rod, atol=1e-12)


@given(unit_quat, unit_quat)
def test_composition(p, q):
    assert np.allclose(Q.to_matrix(Q.multiply(p, q)), Q.to_matrix(p) @ Q.to_matrix(q), atol=1e-12)


@given(unit_quat)
def test_from_matrix_round_trip(q):
    R = Q.to_matrix(q)
    q2 = Q.from_matrix(R)
    assert np.isclose(np.linalg.norm(q2), 1.0)
    assert same_rotation(q2, q, atol=1e-10)
    # R entries are 4-term sums of products of unit-quaternion components: each pass
    # (q -> R, R -> q2 -> R) costs a few eps
    assert np.allclose(Q.to_matrix(q2), R, rtol=0, atol=16 * EPS)


@given(axis, near_pi)
def test_from_matrix_near_half_turn(w, theta):
    q = Q.from_axis_angle(w, theta)
    R = Q.to_matrix(q)
    q2 = Q.from_matrix(R)
    # the well-conditioned branch (largest component first) near a half turn: a few eps
    assert same_rotation(q2, q, atol=8 * EPS)
    assert np.allclose(Q.to_matrix(q2), R, rtol=0, atol=16 * EPS)


def test_from_matrix_exact_half_turns_and_identity():
    for k in range(3):
        R = -np.eye(3)
        R[k, k] = 1.0
        q = Q.from_matrix(R)
        assert np.array_equal(q, np.eye(4)[k + 1])
    assert np.array_equal(Q.from_matrix(np.eye(3)), [1.0, 0.0, 0.0, 0.0])


def test_from_matrix_batched(rng):
    q = Q.random((3, 5), rng=rng)
    q2 = Q.from_matrix(Q.to_matrix(q))
    assert q2.shape == (3, 5, 4)
    assert np.allclose(np.abs(np.sum(q * q2, axis=-1)), 1.0, rtol=0, atol=8 * EPS)
    assert np.all(Q.canonical(q2) == q2)


@pytest.mark.parametrize(
    "R, match",
    [
        (np.diag([1.0, 1.0, -1.0]), "rotation matrix"),  # reflection
        (2.0 * np.eye(3), "rotation matrix"),
        (np.full((3, 3), np.nan), "finite"),
        (np.eye(4), "shape"),
        (np.eye(3) + 0j, "real"),
    ],
)
def test_from_matrix_rejects(R, match):
    with pytest.raises(ValueError, match=match):
        Q.from_matrix(R)


# --- signs, axis-angle -----------------------------------------------------------


@given(nonzero_quat)
def test_canonical_rule(q):
    c = Q.canonical(q)
    assert np.allclose(np.abs(c), np.abs(q))
    first = np.flatnonzero(np.abs(q) > 1e-12 * np.linalg.norm(q))[0]
    assert c[first] > 0
    assert np.array_equal(Q.canonical(-q), c)
    assert np.array_equal(Q.canonical(c), c)


def test_canonical_half_turn_stable():
    # w is +-1e-17 (noise) for a half turn: the rule must look past it
    for w in (1e-17, -1e-17, 0.0):
        q = np.array([w, -0.6, 0.8, 0.0])
        c = Q.canonical(q)
        assert np.array_equal(c, -q + 0.0)  # decided by x, not by the noise in w
        assert c[1] > 0


def test_canonical_rejects_complex():
    with pytest.raises(ValueError, match="q must be real"):
        Q.canonical([1j, 0, 0, 0])


@given(axis, st.floats(0.0, np.pi))
def test_axis_angle_round_trip(w, theta):
    q = Q.from_axis_angle(w, theta)
    assert np.isclose(Q.norm(q), 1.0)
    u, t = Q.to_axis_angle(q)
    assert np.isclose(t, theta, atol=1e-12)
    if theta > 1e-6 and np.pi - theta > 1e-6:
        assert np.allclose(u, w / np.linalg.norm(w), atol=1e-9)
    # either sign of q gives the same axis and angle
    u2, t2 = Q.to_axis_angle(-q)
    assert np.isclose(t2, t) and np.allclose(u2, u)


def test_axis_angle_edge_cases():
    u, t = Q.to_axis_angle([1.0, 0, 0, 0])
    assert t == 0.0 and np.array_equal(u, [1.0, 0.0, 0.0])
    u, t = Q.to_axis_angle([[0.0, 0, 0, 2.0]] * 2)
    assert u.shape == (2, 3) and np.allclose(t, np.pi)
    q = Q.from_axis_angle([[1.0, 0, 0], [0, 1.0, 0]], [0.1, 0.2])
    assert q.shape == (2, 4)
    assert Q.from_axis_angle([0, 0, 1.0], np.zeros((4, 1))).shape == (4, 1, 4)
    with pytest.raises(ValueError, match="axis must be non-zero"):
        Q.from_axis_angle([0, 0, 0], 1.0)


@given(unit_quat, unit_quat)
def test_angle_between(p, q):
    a = Q.angle_between(p, q)
    assert 0.0 <= a <= np.pi + 1e-12
    assert np.isclose(Q.angle_between(-p, q), a)
    assert np.isclose(Q.angle_between(q, p), a)
    # equals the angle of the relative rotation
    _, t = Q.to_axis_angle(Q.multiply(p, Q.conjugate(q)))
    assert np.isclose(a, t, atol=1e-9)
    assert Q.angle_between(p, p) < 1e-7


def test_angle_between_small_angles_accurate():
    p = Q.from_axis_angle([0.3, -0.2, 0.9], 1e-9)
    assert np.isclose(Q.angle_between(p, [1.0, 0, 0, 0]), 1e-9, rtol=1e-6)


# --- increments (IJCV (44)-(47)) -----------------------------------------------


@pytest.mark.parametrize("form", ["sqrt", "normalized", "exact"])
def test_incremental_forms(form, rng):
    dw = rng.uniform(-1, 1, (50, 3))
    dq = Q.incremental(dw, form=form)
    # unit up to the rounding of a square root or a normalisation: a few eps
    assert np.allclose(Q.norm(dq), 1.0, rtol=0, atol=8 * EPS)
    assert np.all(dq[:, 0] > 0)
    # axis is along dw: dq[1:] = c dw up to a rounding per component, |dq[1:]| <= 1
    tol = 8 * EPS * np.linalg.norm(dw, axis=1, keepdims=True)
    assert np.allclose(np.cross(dq[:, 1:], dw), 0.0, atol=tol)
    # first order agreement with IJCV (44): 1 + dw/2
    small = 1e-4 * dw
    err = Q.incremental(small, form=form) - np.column_stack([np.ones(50), small / 2])
    assert np.max(np.abs(err)) < 1e-8


def test_incremental_exact_angle_and_sqrt_limit():
    dw = np.array([[0.0, 0.0, 0.5], [1.0, 2.0, 2.0], [0.0, 0.0, 0.0]])
    dq = Q.incremental(dw, form="exact")
    assert np.allclose(Q.angle_between(dq, [1.0, 0, 0, 0]), [0.5, 3.0, 0.0])
    assert np.allclose(Q.incremental([0.0, 0.0, 2.0], form="sqrt"), [0, 0, 0, 1.0])
    with pytest.raises(ValueError, match="delta_omega must have norm <= 2"):
        Q.incremental([0.0, 0.0, 2.1], form="sqrt")
    with pytest.raises(ValueError, match="form must be one of"):
        Q.incremental([0.0, 0.0, 0.1], form="euler")
    with pytest.raises(ValueError, match="delta_omega must have shape"):
        Q.incremental([0.0, 0.1])


@pytest.mark.parametrize("form", ["sqrt", "normalized", "exact"])
def test_update_is_ijcv_20_to_first_order(form, rng):
    q = Q.random(20, rng=rng)
    l = rng.standard_normal((20, 3))
    dw = 1e-5 * rng.standard_normal((20, 3))
    lp = Q.rotate(q, l)
    new = Q.rotate(Q.update(q, dw, form=form), l)
    # IJCV (20): l'' = l' + dw x l', error second order in dw
    assert np.max(np.abs(new - (lp + np.cross(dw, lp)))) < 1e-8
    assert np.allclose(Q.norm(Q.update(q, 10 * rng.standard_normal((20, 3)))), 1.0)


# --- sampling -------------------------------------------------------------------


def test_random_shapes_and_determinism():
    assert Q.random(rng=0).shape == (4,)
    assert Q.random(7, rng=0).shape == (7, 4)
    assert Q.random((2, 3), rng=0).shape == (2, 3, 4)
    assert np.array_equal(Q.random(9, rng=5), Q.random(9, rng=5))
    assert np.array_equal(Q.random(9, rng=5), Q.random(9, rng=np.random.default_rng(5)))
    assert not np.array_equal(Q.random(9, rng=5), Q.random(9, rng=6))
    g = np.random.default_rng(3)
    first, second = Q.random(4, rng=g), Q.random(4, rng=g)
    assert not np.array_equal(first, second)  # a Generator is advanced


def test_random_is_uniform_on_sphere():
    q = Q.random(40000, rng=11)
    assert np.allclose(Q.norm(q), 1.0)
    # uniform on S^3: mean 0, second moment I/4 (sampling error ~ 1/sqrt(n))
    assert np.max(np.abs(q.mean(axis=0))) < 0.02
    assert np.max(np.abs(q.T @ q / len(q) - np.eye(4) / 4)) < 0.01
    # rotation angle theta has density (1 - cos theta)/pi on [0, pi]: mean pi/2 + 2/pi
    _, t = Q.to_axis_angle(q)
    assert abs(t.mean() - (np.pi / 2 + 2 / np.pi)) < 0.02


@pytest.mark.parametrize("bad", [-1, 1.5, "seed", True])
def test_as_generator_rejects(bad):
    with pytest.raises(ValueError, match="rng"):
        Q.as_generator(bad)


def test_as_generator_accepts():
    g = np.random.default_rng(1)
    assert Q.as_generator(g) is g
    assert isinstance(Q.as_generator(None), np.random.Generator)
    assert isinstance(Q.as_generator(np.random.SeedSequence(4)), np.random.Generator)
    assert Q.as_generator(np.int64(3)).integers(1000) == np.random.default_rng(3).integers(1000)
