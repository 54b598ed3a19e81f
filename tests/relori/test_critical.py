"""Tests of relori.critical: the critical-surface equation, its forms, and scenes on or near it.

Checked against the algebra of IJCV section 12 and Appendices B-C:
generated points satisfy (75); the first-order change of every triple
product (71)-(72) vanishes along the critical direction for points on the
surface and not for generic points; the classifier's names agree with the
quadric's own invariants and with the properties the paper derives for each
form; bad input raises ValueError naming the argument.
"""

import numpy as np
import pytest

from relori import critical as cr
from relori import quaternion as quat
from relori.coplanarity import closest_approach, triple_products
from relori.rays import Scene, synthetic_scene
from relori.solutions import is_positive
from tests.conftest import EPS

SEEDS = (0, 1, 2)
T = np.logspace(-4, -2, 9)


def _slope(E, t=T):
    return float(np.polyfit(np.log(t), np.log(E), 1)[0])


def _scene(form, seed, **kw):
    if form == "valley":
        return cr.valley_scene(25, rng=seed, **kw)
    return cr.critical_scene(25, form, rng=seed, **kw)


ALL = cr.SCENE_FORMS + ("valley",)


# ---------------------------------------------------------------------------
# scenes on the surface


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("form", ALL)
def test_points_lie_on_the_surface_in_front_of_both_cameras(form, seed):
    s = _scene(form, seed)
    assert isinstance(s, Scene) and isinstance(s, cr.CriticalScene)
    assert s.n == 25 and s.surface.form == (form if form != "valley" else "circular_cylinder")
    P = s.points_right
    # the equation (75), scale-free: first-order distance over the distance from the centre
    assert np.max(s.relative_distance) < 1e-12
    assert np.max(np.abs(s.surface.evaluate(P))) < 1e-12 * np.max(np.sum(P * P, axis=1))
    # IJCV (68) and positivity; consistent rays
    assert np.all(P[:, 2] > 0) and np.all(s.points_left[:, 2] > 0)
    assert bool(is_positive(s.rays, s.q, s.b))
    ca = closest_approach(s.rays, s.q, s.b)
    assert np.allclose(ca.beta, np.linalg.norm(P, axis=1))
    assert np.allclose(ca.alpha, np.linalg.norm(s.points_left, axis=1))
    assert np.max(np.abs(triple_products(s.rays, s.q, s.b))) < 1e-12
    assert np.allclose(s.points_right, s.points_left @ s.R.T - s.b)
    # the surface passes through both centres and contains the baseline
    assert np.allclose(s.surface.evaluate(np.outer([0.0, -1.0, 2.0, -3.5], s.b)), 0, atol=1e-12)
    assert np.all(s.offsets == 0) and s.offset == 0.0
    # pixels inside both images
    w, h = s.parameters["image_size"]
    for px in (s.left_px, s.right_px):
        assert np.all((px >= 0) & (px <= [w, h]))


@pytest.mark.parametrize("form", ALL)
def test_same_seed_same_scene_and_offset_moves_the_same_points(form):
    a, b = _scene(form, 5), _scene(form, 5)
    assert np.array_equal(a.points_right, b.points_right) and np.array_equal(a.q, b.q)
    near = _scene(form, 5, offset=1e-4)
    assert np.array_equal(near.q, a.q) and np.array_equal(near.b, a.b)
    assert np.array_equal(near.surface.delta_omega, a.surface.delta_omega)
    # the same candidate pixels, moved by offset * |P| along the normal
    moved = np.linalg.norm(near.points_right - a.points_right, axis=1)
    assert np.allclose(moved, 1e-4 * np.linalg.norm(a.points_right, axis=1), rtol=1e-3)
    assert np.allclose(near.relative_distance, 1e-4, rtol=2e-3)
    assert set(np.unique(near.offsets)) <= {-1e-4, 1e-4}
    assert np.max(np.abs(triple_products(near.rays, near.q, near.b))) < 1e-12


def test_noise_is_added_to_the_pixels_only():
    s = cr.critical_scene(15, rng=3, noise_px=0.5)
    s0 = cr.critical_scene(15, rng=3)
    assert np.array_equal(s.points_right, s0.points_right)
    assert s.rays != s.rays_true and s.rays_true == s0.rays
    assert np.max(np.abs(triple_products(s.rays_true, s.q, s.b))) < 1e-12


@pytest.mark.parametrize("baseline", ["lateral", "forward", "random", [1.0, 0.5, 0.2]])
def test_rigs(baseline):
    s = cr.critical_scene(12, "hyperboloid", rng=7, baseline=baseline, baseline_length=0.5)
    assert np.isclose(np.linalg.norm(s.b), 0.5)
    assert np.max(s.relative_distance) < 1e-12 and bool(is_positive(s.rays, s.q, s.b))
    if baseline == "forward":
        assert abs(quat.rotate(quat.conjugate(s.q), s.b / 0.5)[2]) > 0.999


def test_valley_geometry():
    s = cr.valley_scene(40, rng=1, height=3.0)
    x, z = s.points_right[:, 0], s.points_right[:, 2]
    rho, c = 1.5, 1.5
    assert np.allclose(x**2 + (z - c) ** 2, rho**2) and np.all(z >= c - 1e-12)
    assert np.max(z) <= 3.0 + 1e-12                      # the floor is 3 below the cameras
    assert np.allclose(s.b, [0.0, 1.0, 0.0])              # flight line along y
    # the critical cylinder: axis along the flight line, tangent to the floor
    assert s.surface.form == "circular_cylinder"
    assert np.isclose(s.surface.evaluate([0.0, 0.3, 3.0]), 0.0)
    # a valley wider or narrower than the height is off the critical cylinder
    for width in (2.0, 4.0):
        v = cr.valley_scene(40, rng=1, height=3.0, width=width)
        assert np.median(v.relative_distance) > 1e-3    # (tangent along the floor line)
        g = cr.triple_product_derivatives(v.rays, v.q, v.b, v.surface.delta_b, v.surface.delta_omega)
        assert np.max(np.abs(g)) > 1e-3


# ---------------------------------------------------------------------------
# the first-order change of the triple products (IJCV (71)-(72))


def _random_direction(b, rng):
    dw = rng.standard_normal(3)
    db = rng.standard_normal(3)
    db -= (db @ b) / (b @ b) * b
    return db, dw


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("form", ALL)
def test_first_order_change_vanishes_along_the_critical_direction_only(form, seed):
    s = _scene(form, seed)
    db, dw = s.surface.delta_b, s.surface.delta_omega
    g = cr.triple_product_derivatives(s.rays, s.q, s.b, db, dw)
    # g_i = c_i . db + d_i . dw with |c_i| <= 1, |d_i| <= |b| (unit rays): zero on the
    # surface up to the rounding of terms of size |db| + |b| |dw|, and of the points' rays
    scale = np.linalg.norm(db) + np.linalg.norm(s.b) * np.linalg.norm(dw)
    assert g.shape == (s.n,) and np.max(np.abs(g)) <= 16 * EPS * scale
    # ... not for generic points along the same direction
    gen = synthetic_scene(25, rng=100 + seed)
    dbg = db - (db @ gen.b) * gen.b
    gg = cr.triple_product_derivatives(gen.rays, gen.q, gen.b, dbg, dw)
    assert np.median(np.abs(gg)) > 1e-4
    # ... nor for the same points along another direction
    rdb, rdw = _random_direction(s.b, np.random.default_rng(seed))
    gr = cr.triple_product_derivatives(s.rays, s.q, s.b, rdb, rdw)
    assert np.median(np.abs(gr)) > 1e-4


def test_first_order_change_matches_finite_differences_and_ijcv_73(scene, rng):
    db, dw = _random_direction(scene.b, rng)
    g = cr.triple_product_derivatives(scene.rays, scene.q, scene.b, db, dw)
    h = 1e-6
    qt, bt = cr.perturb(scene.q, scene.b, db, dw, [h, -h])
    t = triple_products(scene.rays, qt, bt)
    assert np.allclose(g, (t[0] - t[1]) / (2 * h), atol=1e-8)
    # (73): the derivative is f(R) / (alpha beta) for unit rays
    surf = cr.CriticalSurface(scene.b, dw, db)
    P = scene.points_right
    ab = np.linalg.norm(P, axis=1) * np.linalg.norm(scene.points_left, axis=1)
    assert np.allclose(g, surf.evaluate(P) / ab, atol=1e-12)


def test_broadcasting_of_the_derivatives(scene, rng):
    db, dw = _random_direction(scene.b, rng)
    q2 = np.stack([scene.q, quat.update(scene.q, [0.01, 0, 0])])
    g = cr.triple_product_derivatives(scene.rays, q2, scene.b, db, dw)
    assert g.shape == (2, scene.n)
    assert np.allclose(g[0], cr.triple_product_derivatives(scene.rays, scene.q, scene.b, db, dw))


@pytest.mark.parametrize("form", ALL)
def test_error_grows_as_fourth_power_on_the_surface_and_square_off_it(form):
    s = _scene(form, 0)
    db, dw = s.surface.delta_b, s.surface.delta_omega
    assert abs(_slope(cr.error_along(s.rays, s.q, s.b, db, dw, T)) - 4) < 0.05
    gen = synthetic_scene(25, rng=11)
    E = cr.error_along(gen.rays, gen.q, gen.b, db - (db @ gen.b) * gen.b, dw, T)
    assert abs(_slope(E) - 2) < 0.05
    rdb, rdw = _random_direction(s.b, np.random.default_rng(1))
    assert abs(_slope(cr.error_along(s.rays, s.q, s.b, rdb, rdw, T)) - 2) < 0.05
    # near the surface: square for steps below the offset, fourth power above
    near = _scene(form, 0, offset=1e-5)
    tiny, big = np.logspace(-8, -7, 5), np.logspace(-2.5, -1.5, 5)
    assert abs(_slope(cr.error_along(near.rays, near.q, near.b, db, dw, tiny), tiny) - 2) < 0.1
    assert abs(_slope(cr.error_along(near.rays, near.q, near.b, db, dw, big), big) - 4) < 0.3


def test_perturb_and_error_along_conventions():
    q, b = quat.from_axis_angle([0, 1.0, 0], 0.3), np.array([0.0, 2.0, 0.0])
    qt, bt = cr.perturb(q, b, [1.0, 0, 0], [0, 0, 0.5], 0.2)
    assert qt.shape == (4,) and np.isclose(np.linalg.norm(bt), 2.0)
    assert np.isclose(quat.angle_between(qt, q), 0.1)     # rotation by t |δω|
    # δω in the right frame: q_t = exp(t δω/2) q (IJCV (45))
    assert np.allclose(qt, quat.update(q, [0, 0, 0.1], form="exact"))
    s = synthetic_scene(10, rng=2)
    # t = 0: the error at the truth, a sum of n squared rounding-level triple products
    # (each within 16 eps |b|)
    e0 = cr.error_along(s.rays, s.q, s.b, [0, 0, 1.0], [0, 0, 0], [0.0])[0]
    assert e0 <= s.n * (16 * EPS * np.linalg.norm(s.b)) ** 2
    w = np.arange(1.0, 11.0)
    e = triple_products(s.rays, *cr.perturb(s.q, s.b, [0.0, 0, 0], [0.1, 0, 0], 1.0))
    assert np.isclose(cr.error_along(s.rays, s.q, s.b, [0.0, 0, 0], [0.1, 0, 0], [1.0], weights=w)[0],
                      np.sum(w * e * e))


# ---------------------------------------------------------------------------
# the fitted critical direction and the normal matrix


@pytest.mark.parametrize("form", ALL)
def test_fit_recovers_the_critical_direction(form):
    s = _scene(form, 1)
    fit = cr.fit_critical_surface(s.rays, s.q, s.b)
    # singular up to rounding: s_min is at most the rounding of J (a few eps per entry of
    # rows of size <= s_max), so rms = s_min / sqrt(n) <= 16 eps s_max and the condition
    # (s_max / s_min)^2 >= 1 / (16 eps sqrt(n))^2 ~ 3e27.  At a relative distance 1e-6
    # from the surface the condition is only ~5e13 (and grows as its inverse square).
    s_max = fit.singular_values[0]
    assert fit.condition >= 1 / (16 * EPS * np.sqrt(s.n)) ** 2 and fit.singular_values.shape == (5,)
    assert fit.rms_derivative <= 16 * EPS * s_max
    assert np.isclose(np.linalg.norm(fit.direction), 1.0)
    assert abs(fit.direction[:3] @ s.b) < 1e-12                      # b . δb = 0
    if form == "intersecting_planes":
        # a plane perpendicular to the baseline: a two-dimensional family of critical
        # directions, every δω ⊥ b with δb = -(P.b^ + |b|) b^ x δω (IJCV (107)-(110))
        assert fit.singular_values[-2] < 1e-12 * fit.singular_values[0]
        g = cr.triple_product_derivatives(s.rays, s.q, s.b, fit.surface.delta_b,
                                          fit.surface.delta_omega)
        assert np.max(np.abs(g)) < 1e-12
    else:
        assert fit.singular_values[-2] > 1e-6 * fit.singular_values[0]
        assert abs(abs(fit.direction @ s.direction) - 1) < 1e-8
        assert fit.surface.form == s.surface.form
        assert np.max(fit.surface.distance(s.points_right)) < 1e-10


def test_condition_grows_as_inverse_square_of_the_distance():
    conds = [cr.fit_critical_surface(*(lambda s: (s.rays, s.q, s.b))(
        cr.critical_scene(30, rng=4, offset=d))).condition for d in (1e-6, 1e-4, 1e-2)]
    slopes = np.diff(np.log10(conds)) / 2
    assert np.all(np.abs(slopes + 2) < 0.3)
    gen = synthetic_scene(30, rng=4)
    assert cr.fit_critical_surface(gen.rays, gen.q, gen.b).condition < 1e7


def test_fit_weights():
    s = cr.critical_scene(20, rng=8, offset=1e-3)
    a = cr.fit_critical_surface(s.rays, s.q, s.b)
    b = cr.fit_critical_surface(s.rays, s.q, s.b, weights=np.full(20, 4.0))
    assert np.isclose(a.condition, b.condition) and np.allclose(b.singular_values, 2 * a.singular_values)


# ---------------------------------------------------------------------------
# classification (IJCV Appendix C) against the quadric's invariants


def _invariant_form(surface, tol=1e-9):
    """Type of the quadric f(R) = R^T A R + L . R from its invariants alone."""
    A, g = surface.A, surface.L
    Q = np.zeros((4, 4))
    Q[:3, :3], Q[:3, 3], Q[3, :3] = A, g / 2, g / 2
    scale = max(np.max(np.abs(np.linalg.eigvalsh(A))), np.linalg.norm(g), 1e-300)
    ev = np.linalg.eigvalsh(A)
    nz = ev[np.abs(ev) > tol * scale]
    rQ = np.linalg.matrix_rank(Q, tol * scale)
    if len(nz) == 3:
        if rQ < 4:
            return "elliptic_cone"
        assert np.linalg.det(Q) > 0          # ruled: one sheet, not two
        return "hyperboloid"
    if len(nz) == 2:
        if np.all(nz > 0) or np.all(nz < 0):
            assert np.isclose(nz[0], nz[1])   # circular, not just elliptic
            return "circular_cylinder" if rQ == 3 else "line"
        if rQ == 4:
            return "hyperbolic_paraboloid"
        return "intersecting_planes" if rQ == 2 else "hyperbolic_cylinder"
    if len(nz) == 0:
        return "epipolar_plane" if np.linalg.norm(g) > 0 else "nothing"
    return "other"


def _direction_of(form, rng):
    b = rng.standard_normal(3) * rng.uniform(0.5, 2.0)
    bh = b / np.linalg.norm(b)
    e1 = np.cross(bh, rng.standard_normal(3))
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(bh, e1)
    perp = lambda: rng.standard_normal() * e1 + rng.standard_normal() * e2  # noqa: E731
    along = rng.standard_normal() * b                                       # irrelevant part
    if form == "hyperboloid":
        dw, db = rng.standard_normal(3), perp() + along
    elif form == "elliptic_cone":
        dw = rng.standard_normal(3)
        db = rng.standard_normal() * np.cross(b, dw) + along
    elif form == "circular_cylinder":
        dw, db = rng.standard_normal() * b, perp() + along
    elif form == "hyperbolic_paraboloid":
        dw, db = perp(), perp() + along
    elif form == "intersecting_planes":
        dw = perp()
        db = rng.standard_normal() * np.cross(b, dw) + along
    elif form == "line":
        dw, db = rng.standard_normal() * b, along
    else:  # epipolar_plane
        dw, db = np.zeros(3), perp() + along
    return b, dw, db


@pytest.mark.parametrize("form", cr.CRITICAL_FORMS)
def test_classifier_agrees_with_the_quadric_invariants(form):
    rng = np.random.default_rng(1000 + cr.CRITICAL_FORMS.index(form))
    for _ in range(25):
        b, dw, db = _direction_of(form, rng)
        s = cr.CriticalSurface(b, dw, db)
        assert s.form == form == cr.classify_critical(b, dw, db)
        assert _invariant_form(s) == form
        # scale-free, sign-free, and blind to the part of δb along b
        assert cr.classify_critical(-3.0 * b, 2.5 * dw, -7.5 * db) == form
        assert cr.classify_critical(b, dw, db + 4.0 * b) == form
        # every critical surface contains the baseline
        assert np.allclose(s.evaluate(np.outer([-1.0, 0.5, 3.0], b)), 0, atol=1e-9)


def test_classifier_examples_and_tolerance():
    b = [0.0, 0.0, 2.0]
    assert cr.classify_critical(b, [0, 0, 1.0], [1.0, 0, 0]) == "circular_cylinder"
    assert cr.classify_critical(b, [0, 0, 1.0], [0, 0, 1.0]) == "line"
    assert cr.classify_critical(b, [0, 0, 0.0], [1.0, 0, 0]) == "epipolar_plane"
    assert cr.classify_critical(b, [1.0, 0, 0], [0, 1.0, 0]) == "intersecting_planes"
    assert cr.classify_critical(b, [1.0, 0, 0], [1.0, 1.0, 0]) == "hyperbolic_paraboloid"
    assert cr.classify_critical(b, [1.0, 0, 1.0], [0, 1.0, 0]) == "elliptic_cone"
    assert cr.classify_critical(b, [1.0, 0, 1.0], [1.0, 1.0, 0]) == "hyperboloid"
    near = [1.0, 0, 1e-6]
    assert cr.classify_critical(b, near, [1.0, 1.0, 0]) == "hyperboloid"
    assert cr.classify_critical(b, near, [1.0, 1.0, 0], tol=1e-4) == "hyperbolic_paraboloid"


# ---------------------------------------------------------------------------
# properties derived in Appendices B and C


def test_appendix_b_general_hyperboloid(rng):
    b = np.array([0.0, 0.0, 1.0])             # |b| = 1 as in the paper
    dw = np.array([0.3, -0.4, 0.6])
    db = np.array([0.5, 0.2, 0.0])
    s = cr.CriticalSurface(b, dw, db)
    ell, L = s.ell, s.L
    assert np.isclose(ell @ b, 0) and np.isclose(ell @ dw, db @ dw)               # B, after (83)
    assert np.allclose(np.cross(ell, db), -(db @ dw) * b)
    assert np.allclose(L, dw - (b @ dw) * b + np.cross(db, b))                    # (84)
    assert np.isclose(L @ b, 0) and np.isclose(L @ db, dw @ db)
    assert np.allclose(np.cross(L, b), -ell)                                       # (85)
    assert np.allclose(np.cross(L, dw), (db @ dw) * b - (b @ dw) * ell)
    S = s.S
    assert np.allclose(S, (L @ L) * dw - (L @ dw) * L)                            # (87)
    assert np.allclose(S, (dw @ db) * ell + (b @ dw) * (ell @ ell) * b)            # (88)
    assert np.allclose(s.evaluate(np.outer([-2.0, 0.5, 1.0, 3.0], S)), 0, atol=1e-12)   # (89)-(91)
    assert np.allclose(np.cross(S, b), (dw @ db) * L)                             # (90)
    # the tangent plane at the right centre has normal L and contains b and S (97)
    assert np.allclose(s.gradient(np.zeros(3)), L) and np.isclose(L @ S, 0)
    # gradient = derivative of f (finite differences)
    R = rng.standard_normal(3)
    h = 1e-6
    fd = [(s.evaluate(R + h * e) - s.evaluate(R - h * e)) / (2 * h) for e in np.eye(3)]
    assert np.allclose(s.gradient(R), fd, atol=1e-7)
    # circular sections: planes R . b = k and R . δω = k cut the surface in circles (92)-(95)
    pts = s.project(rng.standard_normal((4000, 3)))
    for normal in (b, dw):
        k = np.median(pts @ normal)
        sel = pts[np.abs(pts @ normal - k) < 1e-3 * np.linalg.norm(normal)]
        # project onto the plane and fit a circle: the points are concyclic
        nh = normal / np.linalg.norm(normal)
        X = sel - np.outer(sel @ nh - k / np.linalg.norm(normal), nh)
        M = np.column_stack([2 * X, np.ones(len(X))])
        c, *_ = np.linalg.lstsq(M[:, [0, 1, 2, 3]], np.sum(X * X, axis=1), rcond=None)
        r = np.linalg.norm(X - c[:3], axis=1)
        assert len(sel) > 5 and np.ptp(r) < 1e-2 * np.mean(r)


def test_appendix_c_cone_vertex_and_axis():
    b = np.array([1.0, 0.0, 0.0])
    dw = np.array([0.6, 0.8, 0.0])
    for k in (-0.5, 0.0, 2.0):
        db = k * np.cross(b, dw)                                                   # (99)
        s = cr.CriticalSurface(b, dw, db)
        assert s.form == "elliptic_cone"
        assert np.allclose(s.ell, (k + 1) * np.cross(b, dw))
        V = -(k + 1) * b                                                           # the vertex
        assert np.isclose(s.evaluate(V), 0) and np.allclose(s.gradient(V), 0, atol=1e-12)
        assert np.allclose(s.S, 0, atol=1e-12) or np.linalg.norm(np.cross(s.S, b)) < 1e-12
        # main axis along b^ + δω^ (the eigenvector of A whose eigenvalue has the odd sign);
        # not a right circular cone: the other two eigenvalues differ
        ev, V3 = np.linalg.eigh(s.A)
        signs = np.sign(ev)
        odd = [i for i in range(3) if np.sum(signs == signs[i]) == 1][0]
        axis = (b + dw / np.linalg.norm(dw))
        assert abs(abs(V3[:, odd] @ axis) / np.linalg.norm(axis) - 1) < 1e-12
        others = np.delete(ev, odd)
        assert not np.isclose(others[0], others[1])


def test_appendix_c_cylinder_radius_axis_and_sign_of_102():
    b = np.array([0.0, 2.0, 0.0])
    kk, db = 0.7, np.array([0.3, 0.0, -0.4])
    s = cr.CriticalSurface(b, kk * b, db)
    assert s.form == "circular_cylinder"
    # k |R x b|^2 - (δb x b) . R = 0: (102) with the sign of the linear term corrected
    R = s.project(np.random.default_rng(0).standard_normal((50, 3)))
    R = R[np.all(np.isfinite(R), axis=1)]
    lhs = kk * np.sum(np.cross(R, b) ** 2, axis=1) - R @ np.cross(db, b)
    assert np.allclose(lhs, 0, atol=1e-10)
    assert np.allclose(s.evaluate(R), -lhs, atol=1e-10)
    # axis parallel to b through (δb x b) / (2 k |b|^2), radius |δb| / (2 |k| |b|)
    centre = np.cross(db, b) / (2 * kk * (b @ b))
    radius = np.linalg.norm(db) / (2 * kk * np.linalg.norm(b))
    perp = R - np.outer(R @ b / (b @ b), b)
    assert np.allclose(np.linalg.norm(perp - centre, axis=1), radius)


def test_appendix_c_two_planes_and_paraboloid():
    b = np.array([1.0, 0.0, 0.0])
    db = np.array([0.0, 0.5, 0.0])
    k = 1.5
    dw = k * np.cross(db, b)                                                       # (107)
    s = cr.CriticalSurface(b, dw, db)
    assert s.form == "intersecting_planes"
    assert np.allclose(s.ell, (k + 1) * db) and np.allclose(s.L, (k + 1) * np.cross(db, b))
    rng = np.random.default_rng(1)
    # (110): the plane through b and δb, and the plane R . b = -(k + 1) / k
    p1 = rng.standard_normal((10, 2)) @ np.array([b, db])
    p2 = np.column_stack([np.full(10, -(k + 1) / k), rng.standard_normal((10, 2))])
    assert np.allclose(s.evaluate(p1), 0) and np.allclose(s.evaluate(p2), 0)
    # hyperbolic paraboloid: planes perpendicular to b cut it in straight lines (104)-(105)
    s2 = cr.CriticalSurface(b, dw, db + np.array([0.0, 0.0, 0.3]))
    assert s2.form == "hyperbolic_paraboloid"
    kk = 0.8
    n2 = kk * s2.delta_omega + s2.L
    line_dir = np.cross(b, n2)
    p0 = np.linalg.lstsq(np.array([b, n2]), np.array([kk, 0.0]), rcond=None)[0]
    pts = p0 + np.outer(np.linspace(-3, 3, 7), line_dir)
    assert np.allclose(s2.evaluate(pts), 0, atol=1e-12)


def test_project_and_distance():
    s = cr.CriticalSurface([1.0, 0, 0], [0.2, 0.5, -0.1], [0.0, 0.3, 0.4])
    u = np.random.default_rng(3).standard_normal((100, 3))
    P = s.project(u)
    ok = np.all(np.isfinite(P), axis=1)
    assert ok.sum() > 90
    assert np.allclose(s.evaluate(P[ok]), 0, atol=1e-9)
    assert np.allclose(np.cross(P[ok], u[ok]), 0, atol=1e-9)      # on the ray
    # the first-order distance of a point moved along the unit normal by eps
    R = P[ok][0]
    n = s.gradient(R) / np.linalg.norm(s.gradient(R))
    assert np.isclose(s.distance(R + 1e-5 * n), 1e-5, rtol=1e-3)
    assert s.distance(R) < 1e-12


# ---------------------------------------------------------------------------
# bad input: ValueError naming the argument


@pytest.mark.parametrize("call, name", [
    (lambda: cr.CriticalSurface([0, 0, 0], [1, 0, 0], [0, 1, 0]), "b must be a non-zero"),
    (lambda: cr.CriticalSurface([1, 0], [1, 0, 0], [0, 1, 0]), "b must have shape"),
    (lambda: cr.CriticalSurface([1, 0, 0], [1, 0], [0, 1, 0]), "delta_omega must have shape"),
    (lambda: cr.CriticalSurface([1, 0, 0], [1, 0, 0], [0, np.nan, 0]), "delta_b must be finite"),
    (lambda: cr.CriticalSurface([1, 0, 0], [0, 0, 0], [3, 0, 0]), "delta_omega and delta_b"),
    (lambda: cr.CriticalSurface([1, 0, 0], [1j, 0, 0], [0, 1, 0]), "delta_omega must be real"),
    (lambda: cr.CriticalSurface("abc", [1, 0, 0], [0, 1, 0]), "b must be a numeric"),
    (lambda: cr.classify_critical([1, 0, 0], [1, 0, 0], [0, 1, 0], tol=2.0), "tol"),
    (lambda: cr.CriticalSurface([1, 0, 0], [1, 1, 0], [0, 1, 0]).evaluate([1, 2]), "points"),
    (lambda: cr.CriticalSurface([1, 0, 0], [1, 1, 0], [0, 1, 0]).project([[np.inf, 0, 1]]),
     "directions"),
    (lambda: cr.critical_scene(0), "n must be an int"),
    (lambda: cr.critical_scene(5, "line"), "form must be one of"),
    (lambda: cr.critical_scene(5, "sphere"), "form must be one of"),
    (lambda: cr.critical_scene(5, offset=-1e-3), "offset"),
    (lambda: cr.critical_scene(5, noise_px=np.nan), "noise_px"),
    (lambda: cr.critical_scene(5, baseline="sideways"), "baseline"),
    (lambda: cr.critical_scene(5, baseline=[0, 0, 0]), "baseline"),
    (lambda: cr.critical_scene(5, depth_range=(3.0, 1.0)), "depth_range"),
    (lambda: cr.critical_scene(5, baseline_length=0), "baseline_length"),
    (lambda: cr.critical_scene(5, focal_px=-1), "focal_px"),
    (lambda: cr.critical_scene(5, max_surfaces=0), "max_surfaces"),
    (lambda: cr.critical_scene(5, rng=-1), "rng"),
    (lambda: cr.valley_scene(5, height=0), "height"),
    (lambda: cr.valley_scene(5, width=-2.0), "width"),
    (lambda: cr.valley_scene(5, offset="x"), "offset"),
    (lambda: cr.valley_scene(2.5), "n must be an int"),
    (lambda: cr.perturb([1, 0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [[0.1]]), "t must be"),
    (lambda: cr.perturb([1, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], 0.1), "q must have shape"),
    (lambda: cr.perturb([1, 0, 0, 0], [0, 0, 0], [0, 1, 0], [0, 0, 1], 0.1), "b must be a non-zero"),
])
def test_bad_input_raises_value_error_naming_the_argument(call, name):
    with pytest.raises(ValueError, match=name):
        call()


def test_bad_input_of_the_ray_functions():
    s = synthetic_scene(6, rng=0)
    with pytest.raises(ValueError, match="rays must contain at least 5"):
        cr.fit_critical_surface(s.rays.subset([0, 1, 2, 3]), s.q, s.b)
    with pytest.raises(ValueError, match="weights"):
        cr.fit_critical_surface(s.rays, s.q, s.b, weights=np.ones(5))
    with pytest.raises(ValueError, match="weights"):
        cr.error_along(s.rays, s.q, s.b, [0, 1.0, 0], [0, 0, 1.0], [0.1], weights=-np.ones(6))
    with pytest.raises(ValueError, match="b must be a non-zero"):
        cr.fit_critical_surface(s.rays, s.q, [0, 0, 0])
    with pytest.raises(ValueError, match="delta_b must have shape"):
        cr.triple_product_derivatives(s.rays, s.q, s.b, [0, 1.0], [0, 0, 1.0])
    with pytest.raises(ValueError, match="rays must be a RayPairs"):
        cr.triple_product_derivatives("rays", s.q, s.b, [0, 1.0, 0], [0, 0, 1.0])
