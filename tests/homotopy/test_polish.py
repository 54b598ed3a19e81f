"""Tests of homotopy.polish: batched double-precision Newton and mpmath polishing."""

import itertools

import mpmath
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from homotopy import PolynomialSystem
from homotopy.polish import PolishResult, Refinement, polish, refine
from tests.conftest import EPS


# ----------------------------------------------------------------------------- systems
def sqrt2_system():
    """x^2 - 2 = 0."""
    return PolynomialSystem([[[2], [0]]], [[1, -2]])


def circle_hyperbola():
    """x^2 + y^2 - 5 = 0, x y - 2 = 0: roots (1, 2), (2, 1), (-1, -2), (-2, -1)."""
    return PolynomialSystem([[[2, 0], [0, 2], [0, 0]], [[1, 1], [0, 0]]],
                            [[1, 1, -5], [1, -2]])


CH_ROOTS = np.array([[1, 2], [2, 1], [-1, -2], [-2, -1]], dtype=complex)


def term_scale(f, x, patches=None):
    """max_k sum_t |c_t| |x^e_t| over the equations of G = [F; A x - 1] at x: the size of the
    terms whose rounding makes up a double-precision residual (a few EPS of it)."""
    ax = np.abs(np.asarray(x))
    terms = np.abs(f.term_coefficients) * np.prod(ax[..., None, :] ** f.term_exponents, axis=-1)
    S = [terms[..., f.term_equation == k].sum(axis=-1) for k in range(f.n_equations)]
    if patches is not None:
        S += list(np.moveaxis(ax @ np.abs(patches).T + 1, -1, 0))
    return np.max(S, axis=0)


def newton_tol(r):
    """Rounding bound of a double-precision Newton fixed point: a few EPS cond |x| (the
    forward error of a residual at rounding level), per point."""
    return 8 * EPS * r.condition * np.abs(r.x).max(axis=-1)


def structured_bilinear(seed=0):
    """Six bilinear equations q^T M_k d on P^3 x P^3 (working coordinates, 8 variables)
    with two real patch rows and 20 roots known from 4x4 linear solves.

    M_k are real mixtures (random real 6x6 matrix R) of four rank-one products
    a_k b_k^T and the real and imaginary parts of a complex one, so the system
    has the roots of the linear-product system (a_k . q)(b_k . d) = 0.
    """
    rng = np.random.default_rng(seed)
    a = rng.standard_normal((5, 4)) + 0j
    b = rng.standard_normal((5, 4)) + 0j
    a[4] += 1j * rng.standard_normal(4)
    b[4] += 1j * rng.standard_normal(4)
    P = [np.outer(a[k], b[k]).real for k in range(4)]
    P += [np.outer(a[4], b[4]).real, np.outer(a[4], b[4]).imag]
    R = rng.standard_normal((6, 6))
    M = np.einsum("kl,lij->kij", R, np.array(P))
    A = np.zeros((2, 8))
    A[0, :4] = rng.standard_normal(4)
    A[1, 4:] = rng.standard_normal(4)
    f = bilinear_system(M)
    # linear-product forms: the 4 real ones, a_4 and its conjugate
    af = np.vstack([a[:4], a[4], a[4].conj()])
    bf = np.vstack([b[:4], b[4], b[4].conj()])
    roots = []
    e4 = np.array([0, 0, 0, 1.0])
    for S in itertools.combinations(range(6), 3):
        T = [k for k in range(6) if k not in S]
        q = np.linalg.solve(np.vstack([af[list(S)], A[0, :4]]), e4)
        d = np.linalg.solve(np.vstack([bf[T], A[1, 4:]]), e4)
        roots.append(np.concatenate([q, d]))
    return f, A, np.array(roots)


def bilinear_system(M):
    exps, coefs = [], []
    for k in range(len(M)):
        e, c = [], []
        for i in range(4):
            for j in range(4):
                row = [0] * 8
                row[i] = 1
                row[4 + j] = 1
                e.append(row)
                c.append(M[k, i, j])
        exps.append(e)
        coefs.append(c)
    return PolynomialSystem(exps, coefs)


# ----------------------------------------------------------------------------- refine
def test_refine_converges_and_reports_condition():
    f = circle_hyperbola()
    rng = np.random.default_rng(0)
    x0 = CH_ROOTS + 1e-4 * rng.standard_normal(CH_ROOTS.shape)
    r = refine(f, x0)
    assert isinstance(r, Refinement)
    # at rounding level (from 1e-4 away: 1e-8, then rounding); after a single step the
    # error is still ~1e4 times this bound
    assert (np.abs(r.x - CH_ROOTS).max(axis=1) <= newton_tol(r)).all()
    assert (r.residual <= 8 * EPS * term_scale(f, r.x)).all()
    J = np.array([[[2 * x, 2 * y], [y, x]] for x, y in CH_ROOTS])
    np.testing.assert_allclose(r.condition, np.linalg.cond(J), rtol=1e-10)


def test_refine_single_point_and_patches():
    f, A, roots = structured_bilinear(1)
    x0 = roots[3] * (1 + 1e-6)
    r = refine(f, x0, patches=A, iterations=4)
    assert r.x.shape == (8,)
    assert np.abs(r.x - roots[3]).max() < 1e-12
    assert r.residual <= 8 * EPS * term_scale(f, r.x, A) and np.isfinite(r.condition)


def test_refine_instance_axes_match_loop():
    f = circle_hyperbola()
    rng = np.random.default_rng(1)
    N, B = 3, 4
    coef = np.tile(f.term_coefficients, (N, 1))
    coef[:, 2] = -5 * (1 + 0.1 * np.arange(N))          # x^2 + y^2 = 5 (1 + 0.1 i)
    x0 = np.broadcast_to(CH_ROOTS, (N, B, 2)) + 1e-3 * rng.standard_normal((N, B, 2))
    r = refine(f, x0, coefficients=coef, iterations=8)
    assert r.x.shape == (N, B, 2) and r.residual.shape == (N, B)
    for i in range(N):
        ri = refine(f, x0[i], coefficients=coef[i], iterations=8)
        # both at rounding level of the same roots (in practice bit-identical)
        np.testing.assert_allclose(r.x[i], ri.x, rtol=0, atol=newton_tol(ri).max())
        np.testing.assert_allclose(r.condition[i], ri.condition, rtol=1e-12)
    assert (r.residual < 1e-12).all()


def test_refine_singular_and_nonfinite_points_do_not_raise():
    f = circle_hyperbola()
    x0 = np.array([[0, 0], [np.nan, 1], [1.0001, 2]], dtype=complex)   # J(0, 0) = 0
    r = refine(f, x0)
    assert np.isinf(r.condition[0]) and np.isinf(r.condition[1])
    np.testing.assert_array_equal(r.x[0], [0, 0])
    assert r.residual[2] <= 8 * EPS * term_scale(f, r.x[2])


def test_refine_never_increases_residual():
    f = circle_hyperbola()
    x0 = np.random.default_rng(2).standard_normal((50, 2)) * 3 + 0j
    G0 = np.abs(f.evaluate(x0)).max(axis=1)
    r = refine(f, x0, iterations=2)
    assert (r.residual <= G0 + 1e-300).all()


def test_refine_bad_input():
    f = circle_hyperbola()
    with pytest.raises(ValueError, match="x"):
        refine(f, np.zeros((3, 3)))
    with pytest.raises(ValueError, match="patches"):
        refine(f, np.zeros((3, 2)), patches=np.ones((1, 2)))
    with pytest.raises(ValueError, match="coefficients"):
        refine(f, np.zeros((3, 2)), coefficients=np.ones(4))
    with pytest.raises(ValueError, match="iterations"):
        refine(f, np.zeros((3, 2)), iterations=-1)


# ----------------------------------------------------------------------------- polish
def test_polish_sqrt2_to_50_digits():
    r = polish(sqrt2_system(), np.array([[1.4], [-1.5]]), digits=50)
    assert isinstance(r, PolishResult)
    assert r.converged.all()
    with mpmath.workdps(80):
        s = mpmath.sqrt(2)
        assert abs(r.x[0][0] - s) < mpmath.mpf(10) ** -50
        assert abs(r.x[1][0] + s) < mpmath.mpf(10) ** -50
    # quadratic convergence: from 0.014 / 0.086 away, a handful of steps, not ~170
    assert (r.iterations <= 7).all()
    assert (r.residual < 1e-50).all() and (r.error_estimate < 1e-50).all()
    # both correctly rounded values of sqrt(2) (mpmath -> double, IEEE sqrt): one ulp at most
    np.testing.assert_allclose(r.x_complex[:, 0], [np.sqrt(2), -np.sqrt(2)], rtol=EPS, atol=0)


def test_polish_2x2_exact_roots_quadratic():
    f = circle_hyperbola()
    x0 = CH_ROOTS + 1e-3 * np.array([1, -1])
    r = polish(f, x0, digits=40)
    assert r.converged.all()
    # error 1e-3 -> 1e-6 -> 1e-12 -> 1e-24 -> 1e-48: five steps
    assert (r.iterations <= 6).all(), r.iterations
    with mpmath.workdps(60):
        for xb, root in zip(r.x, CH_ROOTS):
            err = max(abs(v - int(t.real)) for v, t in zip(xb, root))
            assert err < mpmath.mpf(10) ** -40


def test_polish_does_not_change_global_precision():
    before = mpmath.mp.dps
    polish(sqrt2_system(), [1.4], digits=80)
    assert mpmath.mp.dps == before


def test_polish_repolish_mp_points_at_higher_precision():
    f = circle_hyperbola()
    r1 = polish(f, CH_ROOTS + 1e-8, digits=30)
    r2 = polish(f, r1, digits=90)
    assert r2.converged.all() and (r2.iterations <= 3).all()
    assert (r2.error_estimate < 1e-90 * 3).all()
    with mpmath.workdps(100):
        assert abs(r2.x[0][0] - 1) < mpmath.mpf(10) ** -90


def test_polish_bad_points_report_not_converged():
    f = circle_hyperbola()
    x0 = np.array([[0, 0], [np.nan, 1], [1 + 1e-9, 2]], dtype=complex)
    r = polish(f, x0, digits=30)
    assert r.converged.tolist() == [False, False, True]
    # no real root: Newton from a real point wanders and never converges
    g = PolynomialSystem([[[2], [0]]], [[1, 1]])         # x^2 + 1
    r = polish(g, [[0.3]], digits=30, max_iterations=30)
    assert not r.converged[0]
    assert r.iterations[0] == 30


def test_polish_singular_root_is_not_quadratic():
    g = PolynomialSystem([[[2], [1], [0]]], [[1, -2, 1]])   # (x - 1)^2: a double root
    r = polish(g, [[1.001]], digits=30)
    assert not r.converged[0]
    # Newton halves the error each step: it got closer but only linearly
    assert abs(r.x_complex[0, 0] - 1) < 1e-3


def test_polish_bilinear_with_patches():
    f, A, roots = structured_bilinear(2)
    x0 = roots * (1 + 1e-9)
    r = polish(f, x0, patches=A, digits=30)
    assert r.converged.all()
    assert (r.residual < 1e-35).all()
    # x_complex is the true root rounded; the reference roots come from double-precision
    # 4x4 solves, within a few eps cond |x| of it (cond 66 to 5e6 here, |x| 0.7 to 380);
    # the unpolished x0 (relative error 1e-9) fails this for most roots
    tol = newton_tol(refine(f, roots, patches=A, iterations=0))
    assert (np.abs(r.x_complex - roots).max(axis=1) <= tol).all()
    assert len(r.x) == 20 and len(r.x[0]) == 8


def test_polish_bad_input():
    f = circle_hyperbola()
    with pytest.raises(ValueError, match="digits"):
        polish(f, CH_ROOTS, digits=0)
    with pytest.raises(ValueError, match="max_iterations"):
        polish(f, CH_ROOTS, max_iterations=0)
    with pytest.raises(ValueError, match="x"):
        polish(f, np.zeros((2, 3)))
    p = PolynomialSystem([[[1], [0]]], [[1, 0]], parameter_coefficients=[[[0], [1]]])
    with pytest.raises(ValueError, match="coefficients"):
        polish(p, [[1.0]])


@settings(max_examples=15, deadline=None, derandomize=True)
@given(st.integers(0, 2**32 - 1))
def test_polish_random_quadratic_systems_from_known_roots(seed):
    """Random dense 2x2 quadratic systems vanishing at a chosen point."""
    rng = np.random.default_rng(seed)
    root = rng.standard_normal(2) + 1j * rng.standard_normal(2)
    E = [[2, 0], [1, 1], [0, 2], [1, 0], [0, 1], [0, 0]]
    coefs = []
    for _ in range(2):
        c = rng.standard_normal(6) + 1j * rng.standard_normal(6)
        mono = np.array([root[0] ** e[0] * root[1] ** e[1] for e in E[:-1]])
        c[-1] = -(c[:-1] @ mono)
        coefs.append(c)
    f = PolynomialSystem([E, E], coefs)
    J = f.jacobian(root)
    if np.linalg.cond(J) > 1e4:
        return
    r = polish(f, root + 1e-7, digits=35)
    assert r.converged[0]
    assert r.residual[0] < 1e-30 * (1 + np.abs(np.array(coefs)).max())
