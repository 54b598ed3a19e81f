"""Bad input to PolynomialSystem, solve and parameter_homotopy gets an error naming the problem."""

import numpy as np
import pytest

from homotopy import PolynomialSystem, VariableGroup, parameter_homotopy, solve
from tests.conftest import EPS

XY = ["x", "y"]


# ----------------------------------------------------------------------------- exponents
@pytest.mark.parametrize("bad, words", [
    (2.5, r"exponents\[1\] must hold integers, got the value 2\.5"),
    (np.nan, r"exponents\[1\] must hold integers, got the value nan"),
    (np.inf, r"exponents\[1\] must hold integers, got the value inf"),
])
def test_non_integer_exponent_is_refused(bad, words):
    # before: 2.5 was silently truncated to 2
    with pytest.raises(ValueError, match=words):
        PolynomialSystem([[[1, 0]], [[bad, 0], [0, 1]]], [[1], [1, 1]])


def test_non_numeric_exponent_dtype_is_refused():
    with pytest.raises(ValueError, match=r"exponents\[0\] must hold integers, got dtype"):
        PolynomialSystem([np.array([["2", "0"]])], [[1]])


def test_integral_float_exponents_are_accepted():
    f = PolynomialSystem([np.array([[2.0, 0.0], [0.0, 1.0]])], [[1, -1]])
    assert f.term_exponents.dtype == np.int64
    assert f.term_exponents.tolist() == [[2, 0], [0, 1]]


# ----------------------------------------------------------------------------- equations
def circle_and(second_exponents, second_coefficients, **kw):
    """x^2 + y^2 - 1 = 0 and a second equation given by its terms."""
    return PolynomialSystem([[[2, 0], [0, 2], [0, 0]], second_exponents],
                            [[1, 1, -1], second_coefficients], variables=XY, **kw)


def test_solve_refuses_a_nonzero_constant_equation():
    # "1 = 0": before, a cryptic numpy error
    with pytest.raises(ValueError, match=r"equation 1 is a nonzero constant.*inconsistent"):
        solve(circle_and([[0, 0]], [1]), seed=0)


def test_solve_refuses_an_identically_zero_equation():
    # "0 = 0": before, accepted
    with pytest.raises(ValueError, match=r"equation 1 is identically zero.*no condition"):
        solve(circle_and([[1, 0], [0, 1]], [0, 0]), seed=0)


def test_solve_hints_at_a_projective_group():
    # two homogeneous equations in three affine variables: lines through 0, not points
    f = PolynomialSystem([[[2, 0, 0], [0, 2, 0], [0, 0, 2]], [[1, 0, 0], [0, 1, 0]]],
                         [[1, 1, -1], [1, -2]], variables=["x", "y", "z"])
    with pytest.raises(ValueError, match=r"must be square.*homogeneous in the variables "
                                         r"\(x, y, z\).*projective"):
        solve(f, seed=0)
    # the hint's remedy works: as a projective group the system is square, with 2 roots
    g = f.with_groups([VariableGroup((0, 1, 2), projective=True)])
    assert solve(g, seed=0).n_success == 2


def test_non_square_without_homogeneity_has_no_projective_hint():
    f = PolynomialSystem([[[2, 0, 0], [0, 1, 0], [0, 0, 0]], [[1, 0, 0], [0, 0, 1]]],
                         [[1, 1, -1], [1, -2]], variables=["x", "y", "z"])
    with pytest.raises(ValueError, match=r"must be square") as info:
        solve(f, seed=0)
    assert "projective" not in str(info.value)


@pytest.mark.parametrize("start", ["mode", "total", "linear_product", None])
def test_solve_names_start_system(start):
    # before: reported as "mode must be ..."
    f = circle_and([[1, 0], [0, 1]], [1, -1])
    with pytest.raises(ValueError, match=r"start_system must be 'multihomogeneous' or "
                                         r"'total_degree'"):
        solve(f, start_system=start, seed=0)


def test_solve_sends_families_to_parameter_homotopy():
    f = circle_and([[1, 0], [0, 1]], [1, -1], parameter_coefficients=[np.zeros((3, 1)),
                                                                      [[0], [1]]])
    with pytest.raises(ValueError, match=r"parameter_homotopy"):
        solve(f, seed=0)


# ----------------------------------------------------------------------------- parameter homotopy
def family(second_exponents, second_c0, second_L):
    """x^2 + y^2 - 1 = 0 with a parameter a in the second equation, c0 + L a."""
    return PolynomialSystem([[[2, 0], [0, 2], [0, 0]], second_exponents],
                            [[1, 1, -1], second_c0], variables=XY, parameters=["a"],
                            parameter_coefficients=[np.zeros((3, 1)), np.reshape(second_L, (-1, 1))])


def run(f):
    return parameter_homotopy(f, [0.3 + 0.2j], [[1, 0], [-1, 0]], [0.5], seed=0)


def test_parameter_homotopy_refuses_a_parameter_only_equation():
    # "a = 0": the second equation depends on no variable
    with pytest.raises(ValueError, match=r"equation 1 is a nonzero constant"):
        run(family([[0, 0]], [0], [1]))


def test_parameter_homotopy_refuses_an_identically_zero_equation():
    with pytest.raises(ValueError, match=r"equation 1 is identically zero"):
        run(family([[1, 0], [0, 1]], [0, 0], [0, 0]))


def test_parameter_homotopy_hints_at_a_projective_group():
    f = PolynomialSystem([[[2, 0, 0], [0, 2, 0], [0, 0, 2]], [[1, 0, 0], [0, 1, 0]]],
                         [[1, 1, -1], [1, 0]], variables=["x", "y", "z"], parameters=["a"],
                         parameter_coefficients=[np.zeros((3, 1)), [[0], [1]]])
    with pytest.raises(ValueError, match=r"must be square.*\(x, y, z\).*projective"):
        parameter_homotopy(f, [1.0], [[1, 1, 1]], [2.0], seed=0)


def test_parameter_homotopy_accepts_terms_live_through_the_parameter():
    # a*(x - y) = 0: every coefficient is 0 at a = 0 (c0 = 0), yet for a != 0 the equation is
    # the line x = y; the roots (±s, ±s), s = 1/sqrt(2), stay put from a0 to a = 0.5
    f = family([[1, 0], [0, 1]], [0, 0], [1, -1])
    s = np.sqrt(0.5)
    r = parameter_homotopy(f, [0.3 + 0.2j], [[s, s], [-s, -s]], [0.5], seed=0)
    assert r.n_success == 2
    X = r.solutions()
    X = X[np.argsort(X[:, 0].real)]
    assert np.all(np.abs(X - [[-s, -s], [s, s]]) <= 64 * EPS)


def test_solve_names_a_system_that_is_not_one_and_an_impossible_expected():
    from homotopy import parse_system, solve
    with pytest.raises(TypeError, match="system must be a PolynomialSystem.*parse_system"):
        solve("x - 1")
    with pytest.raises(TypeError, match="got NoneType"):
        solve(None)
    from homotopy import parameter_homotopy
    with pytest.raises(TypeError, match="system must be a PolynomialSystem"):
        parameter_homotopy("x^2 + p", [1.0], [[1j]], [2.0])
    with pytest.raises(ValueError, match="expected: 5 solutions exceed the 3 paths"):
        solve(parse_system("x^3 - 1", "x"), expected=5)
    assert solve(parse_system("x^3 - 1", "x"), expected=3, seed=0).n_success == 3


@pytest.mark.parametrize("scale", ["1e154", "1e300", "1e-200"])
@pytest.mark.parametrize("start", ["multihomogeneous", "total_degree"])
def test_coefficients_near_the_ends_of_the_double_range(scale, start):
    """Each equation is scaled to unit coefficient norm: a norm by sum of squares overflowed
    above 1.3e154 (ValueError: 'its coefficients do not match the homotopy's target')."""
    import warnings
    from homotopy import parse_system, solve
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        r = solve(parse_system(f"{scale}*x^2 - 4*{scale}", "x"), seed=0, start_system=start)
    assert r.n_success == 2
    assert np.allclose(np.sort(r.solutions().ravel().real), [-2.0, 2.0], rtol=64 * np.finfo(float).eps)


def test_solve_homotopy_names_x0_of_the_wrong_shape():
    from homotopy import parse_system
    from homotopy.solve import solve_homotopy
    from homotopy.start import total_degree_homotopy
    ws, h, X0 = total_degree_homotopy(parse_system("x^3 - 8", "x"), np.random.default_rng(0))
    with pytest.raises(ValueError, match=r"X0 must have shape \(N, P, 2\)"):
        solve_homotopy(h, X0[None])
