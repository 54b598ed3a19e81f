"""Bad input: refused with a ValueError naming the argument, never cast or accepted silently.

Covers intrinsic matrices with a non-positive focal length (a mirrored
camera, whose rays give the solutions of another scene), complex rays (no
cast to real with a ComplexWarning), ray batches of extreme lengths (scaled
as the single solver scales them, so they give the solutions of unit rays)
and empty batches (an empty list of results).
"""

import warnings

import numpy as np
import pytest

from relori import coplanarity, relative_orientation
from relori.fivepoint import solve_five_point, solve_five_point_batch
from relori.images import disparity_correspondences
from relori.rays import RayPairs, camera_matrix, from_pixels, random_rays, synthetic_scene
from tests.conftest import EPS

K = camera_matrix(800.0, (640, 480))
PX = np.array([[10.0, 20.0], [300.0, 40.0], [330.0, 250.0]])


@pytest.fixture(autouse=True)
def _warnings_are_errors():
    """A ComplexWarning (or any other) instead of the ValueError fails the test."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yield


def _with(K0, i, j, v):
    K1 = np.array(K0, dtype=float)
    K1[i, j] = v
    return K1


# ----------------------------------------------------------------------------- focal lengths
@pytest.mark.parametrize("name", ["K_left", "K_right"])
@pytest.mark.parametrize("Kbad, match", [
    (_with(K, 0, 0, -800.0), r"{name}: the focal length fx {name}\[0, 0\] must be positive, got -800.0"),
    (_with(K, 1, 1, -800.0), r"{name}: the focal length fy {name}\[1, 1\] must be positive, got -800.0"),
    (_with(K, 0, 0, 0.0), r"{name}: the focal length fx {name}\[0, 0\] must be positive, got 0.0"),
    (-K, r"{name}: the focal length fx {name}\[0, 0\] must be positive"),
    (_with(K, 2, 2, -1.0), r"{name} must have the third row \[0, 0, 1\], got {name}\[2, 2\] = -1.0"),
    (_with(K, 2, 2, 2.0), r"{name} must have the third row \[0, 0, 1\], got {name}\[2, 2\] = 2.0"),
    (2.0 * K, r"{name} must have the third row \[0, 0, 1\], got {name}\[2, 2\] = 2.0"),
    (_with(K, 2, 2, 1.0 + 1e-9), r"{name} must have the third row \[0, 0, 1\]"),
    (K.T, r"{name} must be upper triangular.*{name}\[2, 0\] = 320.0 \(a transposed K\?\)"),
], ids=["fx<0", "fy<0", "fx=0", "-K", "K22<0", "K22=2", "2K", "K22=1+1e-9", "transposed"])
def test_from_pixels_refuses_a_bad_intrinsic_matrix(name, Kbad, match):
    args = {"K_left": K, "K_right": K, name: Kbad}
    with pytest.raises(ValueError, match="^" + match.format(name=name)):
        from_pixels(PX, PX, **args)
    with pytest.raises(ValueError, match="^" + match.format(name=name)):
        RayPairs.from_pixels(PX, PX, **args)


def test_negative_focal_length_elsewhere():
    for f in (-800.0, 0.0):
        with pytest.raises(ValueError, match="^focal_px must be a positive finite number"):
            camera_matrix(f)
        with pytest.raises(ValueError, match="^focal_px must be a positive"):
            synthetic_scene(5, rng=0, focal_px=f)
    D = np.full((2, 3), 2.0)
    with pytest.raises(ValueError, match=r"^K_left: the focal length fx K_left\[0, 0\]"):
        disparity_correspondences(D, _with(K, 0, 0, -100.0))
    with pytest.raises(ValueError, match=r"^K_right: the focal length fy K_right\[1, 1\]"):
        disparity_correspondences(D, K, _with(K, 1, 1, -100.0))


def test_valid_intrinsics_still_accepted():
    """Skew, unequal focal lengths, K[2, 2] = 1 up to rounding, and any pixel unit are accepted."""
    Ks = np.array([[800.0, 2.0, 300.0], [0.0, 780.0, 250.0], [0.0, 0.0, 1.0]])
    a = from_pixels(PX, PX, Ks)
    assert (a.left[:, 2] > 0).all()
    # K[2, 2] off 1 by a few roundings (K divided by its own K[2, 2]): accepted, the same rays
    b = from_pixels(PX, PX, _with(Ks, 2, 2, 1.0 + 4 * EPS))
    assert np.abs(a.left - b.left).max() <= 16 * EPS
    # the pixel unit does not matter: pixels and the first two rows of K scaled by 1e12 or 1e-12
    # give the same rays (to rounding) and are not called numerically singular
    for u in (1e12, 1e-12):
        Ku = Ks * np.array([[u], [u], [1.0]])
        c = from_pixels(PX * u, PX * u, Ku)
        assert np.abs(a.left - c.left).max() <= 16 * EPS


def test_conditioning_of_K_ignores_the_pixel_unit():
    """The test is of K with sqrt(fx fy) divided out: an anisotropic K is refused in any unit."""
    for u in (1.0, 1e12):
        bad = np.array([[800.0 * u, 0.0, 0.0], [0.0, 800e-13 * u, 0.0], [0.0, 0.0, 1.0]])
        with pytest.raises(ValueError, match=r"^K_left is singular or numerically singular \(condition "
                                             r"number 1e\+13 with the focal length"):
            from_pixels(PX, PX, bad)


# ----------------------------------------------------------------------------- complex rays
RAYS = random_rays(5, rng=7)
L5, R5 = np.array(RAYS.left), np.array(RAYS.right)


@pytest.mark.parametrize("which", ["left", "right"])
@pytest.mark.parametrize("imag", [0.0, 1e-3], ids=["zero-imag", "imag"])
def test_complex_rays_are_refused(which, imag):
    """Complex dtype is refused even with a zero imaginary part: no silent cast."""
    args = {"left": L5, "right": R5}
    args[which] = args[which] + 1j * imag
    match = f"^{which} must be real, got a complex array"
    with pytest.raises(ValueError, match=match):
        solve_five_point(args["left"], args["right"])
    with pytest.raises(ValueError, match=match):
        solve_five_point_batch(args["left"][None], args["right"][None])
    with pytest.raises(ValueError, match=match):
        solve_five_point_batch(args["left"], args["right"])
    with pytest.raises(ValueError, match=match):
        RayPairs(args["left"], args["right"])
    with pytest.raises(ValueError, match=match):
        relative_orientation(np.vstack([args["left"]] * 2), np.vstack([args["right"]] * 2))


def test_complex_sigmas_are_refused():
    s = synthetic_scene(6, rng=3)
    with pytest.raises(ValueError, match="^sigma_l must be real"):
        coplanarity.weights_ijcv(s.rays, s.q, s.b, sigma_l=np.full(6, 1.0 + 0j))
    with pytest.raises(ValueError, match="^sigma_0 must be real"):
        coplanarity.weights_rev(s.rays, s.q, s.d, sigma_0=1.0 + 0j)
    with pytest.raises(ValueError, match="^sigma_r must be a numeric array"):
        coplanarity.weights_ijcv(s.rays, s.q, s.b, sigma_r="one")


def test_other_non_numeric_rays():
    with pytest.raises(ValueError, match="^left must be a numeric array"):
        solve_five_point_batch(np.full((1, 5, 3), "x"), R5[None])
    with pytest.raises(ValueError, match="^right: required unless left is a RayPairs"):
        solve_five_point_batch(L5[None])


# ----------------------------------------------------------------------------- batch checks
@pytest.mark.parametrize("which", ["left", "right"])
def test_batch_messages_name_the_argument_and_the_ray(which):
    L, R = np.stack([L5, L5]), np.stack([R5, R5])
    for bad, what in ((np.nan, "contains NaN or inf"), (np.inf, "contains NaN or inf"),
                      (0.0, "is a zero ray")):
        args = {"left": L.copy(), "right": R.copy()}
        args[which][1, 3] = bad
        with pytest.raises(ValueError, match=rf"^{which}\[1, 3\] {what}$"):
            solve_five_point_batch(args["left"], args["right"])
    args = {"left": L, "right": R}
    args[which] = args[which][:, :4]
    with pytest.raises(ValueError, match=rf"^{which} must have shape \(5, 3\) or \(N, 5, 3\)"):
        solve_five_point_batch(args["left"], args["right"])
    args = {"left": L, "right": R}
    args[which] = args[which][:1]
    with pytest.raises(ValueError, match="^left and right must have the same shape"):
        solve_five_point_batch(args["left"], args["right"])


# ----------------------------------------------------------------------------- scaled batches
SCALED_RAYS = [random_rays(5, rng=400 + k) for k in range(3)] + [synthetic_scene(5, rng=410).rays]
UNIT_L = np.stack([r.left for r in SCALED_RAYS])
UNIT_R = np.stack([r.right for r in SCALED_RAYS])


def _mixed_scales():
    s = 10.0 ** np.random.default_rng(1).uniform(-300, 300, size=UNIT_L.shape[:2] + (1,))
    return UNIT_L * s, UNIT_R * s[::-1]


@pytest.fixture(scope="module")
def unit_batch():
    return solve_five_point_batch(UNIT_L, UNIT_R, seed=0)


@pytest.mark.parametrize("scale", [1e200, 1e-170, 1e300, 1e-300, "mixed"])
def test_scaled_batch_equals_unit_batch(unit_batch, scale):
    """Rays of length 1e+-300 give the unit rays' solutions, in the batch as in the single solver.

    Rescaling (divide by the largest component, then by the norm) moves each
    unit ray by a few ulp, ``<= 4 EPS`` relative; a non-singular root moves
    by at most its condition number times that (first order), and the
    solver's own refined roots are accurate to about ``condition * EPS``:
    hence ``64 EPS condition`` per solution (quaternions of unit size).
    """
    L, R = _mixed_scales() if scale == "mixed" else (UNIT_L * scale, UNIT_R * scale)
    scaled = solve_five_point_batch(L, R, seed=0)
    for k, (u, s) in enumerate(zip(unit_batch, scaled)):
        assert s.status == u.status == "ok", s.message
        assert (s.n_finite, s.n_real, s.n_positive) == (u.n_finite, u.n_real, u.n_positive)
        Xu = np.concatenate([u.q, u.d], axis=1)
        Xs = np.concatenate([s.q, s.d], axis=1)
        diff = np.minimum(np.abs(Xu - Xs).max(axis=1), np.abs(Xu + Xs).max(axis=1))   # sign free
        assert (diff <= 64 * EPS * u.condition).all()
        assert np.array_equal(s.is_real, u.is_real) and np.array_equal(s.is_positive, u.is_positive)
        # the batch solves exactly what the single solver solves from the same rays
        single = solve_five_point(L[k], R[k], seed=0)
        assert np.array_equal(single.q, s.q) and np.array_equal(single.d, s.d)


# ----------------------------------------------------------------------------- empty batch
def test_empty_batch_is_an_empty_list():
    e = np.zeros((0, 5, 3))
    assert solve_five_point_batch(e, e) == []
    assert solve_five_point_batch([], []) == []
    assert solve_five_point_batch(e, e, certify=True, digits=30, mode="linear_product") == []
    # the options are still checked
    with pytest.raises(ValueError, match="^mode must be one of"):
        solve_five_point_batch(e, e, mode="nope")
    with pytest.raises(ValueError, match="^digits must be an integer from 16 to MAX_DIGITS"):
        solve_five_point_batch(e, e, digits=3)
    with pytest.raises(ValueError, match="^left and right must have the same shape"):
        solve_five_point_batch(e, UNIT_R)


def test_refine_refuses_complex_baseline_and_d():
    """A complex b or d is refused with its name (it was cast to real with a ComplexWarning)."""
    from relori import refine
    s = synthetic_scene(20, rng=1)
    with pytest.raises(ValueError, match="b must be real"):
        refine(s.rays, s.q, s.b + 0j)
    with pytest.raises(ValueError, match="d must be real"):
        refine(s.rays, s.q, d=np.r_[0.0, s.b] + 0j)
    with pytest.raises(ValueError, match=r"^b must have shape \(\.\.\., 3\)"):
        refine(s.rays, s.q, np.ones(4))
