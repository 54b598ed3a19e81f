"""Tests of homotopy.parse_system: text (and sympy) expressions to PolynomialSystem."""

import subprocess
import sys

import mpmath
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from homotopy import PolynomialSystem, VariableGroup, parameter_homotopy, parse_system, solve
from tests.conftest import EPS


# ----------------------------------------------------------------------------- helpers
def evaluation_bound(f, x, p=None):
    """Rounding bound for ``f.evaluate(x, p)`` of the expanded system.

    Each term's value carries a relative error of about (D + 1) EPS (the coefficient's
    one rounding, D complex multiplications for a monomial of degree D) and the sum of
    T terms adds T EPS times the sum of the terms' magnitudes; 4 covers the complex
    multiplications' constants.  Returns (n_equations,).
    """
    c = np.abs(f.coefficients(p))
    mags = c * np.prod(np.abs(x)[None, :] ** f.term_exponents, axis=1)
    scale = np.bincount(f.term_equation, weights=mags, minlength=f.n_equations)
    terms = np.bincount(f.term_equation, minlength=f.n_equations)
    return 4 * (f.degrees.max() + terms + 1) * EPS * scale


def reference(fn, x, p=()):
    """``fn`` evaluated at 40 digits in a private mpmath context, as complex."""
    ctx = mpmath.MPContext()
    ctx.dps = 40
    args = [ctx.mpc(complex(v)) for v in list(x) + list(p)]
    return complex(fn(*args))


def system_arrays(f):
    """Everything a PolynomialSystem holds, with coefficients as raw bytes (bitwise)."""
    return (f.variables, f.parameters, f.groups, f.n_equations, f.term_equation.tolist(),
            f.term_exponents.tolist(), f.term_coefficients.tobytes(),
            f.term_parameter_coefficients.tobytes())


# ----------------------------------------------------------------------------- evaluation
EVALUATION_CASES = [
    ("x^2 + 3*x*y - 1", "x y", "", lambda x, y: x**2 + 3 * x * y - 1),
    ("(x + 2*y - I)^3*(x - y/3) + a*x*y - 0.25", "x, y", "a",
     lambda x, y, a: (x + 2 * y - 1j) ** 3 * (x - y / 3) + a * x * y - 0.25),
    ("-(x - 1.5e-1*y)**2 * (2 + i) / (3 - 4*I) + y^4 = x*y/7 - 2", "x y", "",
     lambda x, y: -(x - 0.15 * y) ** 2 * (2 + 1j) / (3 - 4j) + y**4 - (x * y / 7 - 2)),
    ("((x + y)^2 - (x - y)^2)^2 - 16*x^2*y^2 + x", "x y", "",
     lambda x, y: ((x + y) ** 2 - (x - y) ** 2) ** 2 - 16 * x**2 * y**2 + x),
    ("--x + +y - -3*z^0 + 2^3*y^2^2", "x y z", "", lambda x, y, z: x + y + 3 + 8 * y**4),
    ("(a - 2*b)*x*z + b*(y + 1)^2 + (1 + 2*I)*a", "x y z", "a b",
     lambda x, y, z, a, b: (a - 2 * b) * x * z + b * (y + 1) ** 2 + (1 + 2j) * a),
]


@pytest.mark.parametrize("text, variables, parameters, fn", EVALUATION_CASES)
def test_evaluation_matches_direct_python(text, variables, parameters, fn, rng):
    f = parse_system([text], variables, parameters=parameters)
    n, m = f.n_variables, f.n_parameters
    for _ in range(5):
        x = rng.standard_normal(n) + 1j * rng.standard_normal(n)
        p = rng.standard_normal(m) + 1j * rng.standard_normal(m) if m else None
        got = f.evaluate(x, p)[0]
        want = reference(fn, x, () if p is None else p)
        assert abs(got - want) <= evaluation_bound(f, x, p)[0], (text, got, want)


def test_cancellation_is_exact():
    # ((x+y)^2 - (x-y)^2)^2 = 16 x^2 y^2: only the x term is left, coefficient exactly 1
    f = parse_system(EVALUATION_CASES[3][0], "x y")
    assert f.term_exponents.tolist() == [[1, 0]]
    assert f.term_coefficients.tolist() == [1]


# ----------------------------------------------------------------------------- structure
def test_canonical_term_order_is_graded_lex():
    f = parse_system("1 + y + x + x*y + y^2 + x^2", "x y")
    assert f.term_exponents.tolist() == [[2, 0], [1, 1], [0, 2], [1, 0], [0, 1], [0, 0]]


def test_spellings_of_the_same_system_agree():
    ref = system_arrays(parse_system(["x^2 - 2*x*y", "x - y - 1"], ["x", "y"]))
    for eqs, names in [("x**2 = 2*x*y; x = y + 1", "x, y"),
                       ("\n  x^2 - 2*x*y\n\n  x - y - 1;\n", "x y"),
                       (["x*x - 2*(x*y)", "(x - y) - 1 = 0"], "x,y")]:
        assert system_arrays(parse_system(eqs, names)) == ref


def test_numbers_are_exact_until_one_rounding():
    f = parse_system(["(2^60 + 1)*x - 2^60*x + y", "(x/3 + 1)^2 + 0.1*y",
                      "12345678901234567891*x + 1e400*y*1e-400 + 3/4"], "x y")
    c = [f.equations_terms(k)[1].tolist() for k in range(3)]
    assert c[0] == [1, 1]                 # in doubles 2^60 + 1 would round to 2^60
    assert c[1] == [1 / 9, 2 / 3, 0.1, 1]  # each the correctly rounded exact value
    assert c[2] == [float(12345678901234567891), 1, 0.75]


def test_imaginary_unit_and_declared_names():
    f = parse_system(["I*x + i*y - 2*I^2"], "x y")
    assert f.term_coefficients.tolist() == [1j, 1j, 2]
    g = parse_system(["i^2 + x"], "x, i")      # a declared name is the variable
    assert g.term_exponents.tolist() == [[0, 2], [1, 0]]
    assert g.term_coefficients.tolist() == [1, 1]


def test_parameters_enter_affinely():
    f = parse_system(["x - a*y + b/2 + 1", "(2*a + 3)*x*y"], "x y", parameters="a, b")
    assert f.parameters == ("a", "b")
    assert f.term_exponents.tolist() == [[1, 0], [0, 1], [0, 0], [1, 1]]
    assert f.term_coefficients.tolist() == [1, 0, 1, 3]
    assert f.term_parameter_coefficients.tolist() == [[0, 0], [-1, 0], [0, 0.5], [2, 0]]


def test_groups():
    f = parse_system("x^2 + y^2 - z^2; x - 2*y + z; u*x + u*y - z", "x y z u",
                     groups=[("x, y, z", True), ["u"]])
    assert f.groups == (VariableGroup((0, 1, 2), True), VariableGroup((3,), False))
    g = parse_system("x*y - 1; x + y", "x y", groups=["x", "y"])
    assert g.groups == (VariableGroup((0,), False), VariableGroup((1,), False))
    h = parse_system("x*y - 1; x + y", "x y", groups=[VariableGroup((1,)), VariableGroup((0,))])
    assert h.groups == (VariableGroup((1,), False), VariableGroup((0,), False))


def test_sympy_is_not_imported_for_text():
    code = ("import sys, homotopy; homotopy.parse_system('x^2 - 1', 'x'); "
            "print('sympy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# ----------------------------------------------------------------------------- errors
ERROR_CASES = [
    (["x^2 + )y"], {}, r"equations\[0\].*column 7.*found '\)'"),
    (["x + 1", "x^2 + (y"], {}, r"equations\[1\].*column 7.*'\(' is never closed"),
    (["2x + y"], {}, r"column 2.*missing operator before name 'x'.*'\*'"),
    (["x $ y"], {}, r"column 3.*unexpected character '\$'"),
    (["x + )"], {}, r"column 5"),
    (["x + y)"], {}, r"column 6.*'\)' without a matching '\('"),
    (["x = y = 1"], {}, r"more than one '='"),
    (["x + z"], {}, r"unknown name 'z'.*variables: x, y"),
    (["sqrt(x)"], {}, r"unknown name 'sqrt'"),
    (["x + q*y"], {"parameters": "a"}, r"unknown name 'q'.*parameters: a"),
    (["x^2.5 + y"], {}, r"column 3.*exponent 2.5 is not a non-negative integer"),
    (["x^-1 + y"], {}, r"exponent -1 is not a non-negative integer"),
    (["x^(1/3) + y"], {}, r"exponent 1/3 is not a non-negative integer"),
    (["x^y"], {}, r"exponent depends on y"),
    (["x^100000"], {}, r"exponent 100000 is too large"),
    (["((((x^10000)^10000)^10000)^10000)^10000 + y"], {}, r"power has degree 100000000 in one"),
    (["(x*y^2)^6000"], {}, r"power has degree 12000"),
    (["x/y + 1"], {}, r"column 3.*division by an expression in y"),
    (["x/(2 - 2)"], {}, r"division by zero"),
    (["x/a"], {"parameters": "a"}, r"division by an expression in a"),
    (["a^2*x + y"], {"parameters": "a"}, r"parameter 'a' enters non-linearly.*affine"),
    (["a*b*x + y"], {"parameters": "a b"}, r"parameters 'a' and 'b' enter non-linearly"),
    (["x - x = 0", "y"], {}, r"equations\[0\].*identically zero.*no condition"),
    (["x + y", "1 = 0"], {}, r"equations\[1\].*nonzero constant.*inconsistent"),
    (["x + y", "a = 1"], {"parameters": "a"}, r"equations\[1\].*nonzero constant"),
    (["1e400*x"], {}, r"coefficient of x is too large"),
    (["1e-400*x"], {}, r"coefficient of x underflows"),
    (["(x + y + 1)^3000"], {}, r"expansion is too large"),
    (["(" * 3000 + "x" + ")" * 3000], {}, r"nested too deeply"),
    ([], {}, r"equations: a system needs at least one equation"),
    (" ; \n", {}, r"equations: the string holds no equation"),
    ([3], {}, r"equations\[0\] must be a string"),
]


@pytest.mark.parametrize("equations, kwargs, words", ERROR_CASES)
def test_errors_name_the_problem(equations, kwargs, words):
    with pytest.raises(ValueError, match=words):
        parse_system(equations, "x y", **kwargs)


@pytest.mark.parametrize("variables, kwargs, words", [
    ("x 2y", {}, r"variables: '2y' is not a name"),
    ("x y x", {}, r"variables: the name 'x' appears twice"),
    ("", {}, r"variables: a system needs at least one variable"),
    ("x y", {"parameters": "y"}, r"parameters: 'y' is also a variable"),
    ("x y", {"groups": [["x"], ["z"]]}, r"groups\[1\]: 'z' is not a variable"),
    ("x y", {"groups": [["x", "y"], ["y"]]}, r"'y' is in groups\[0\] and groups\[1\]"),
    ("x y", {"groups": [["x"]]}, r"variable\(s\) y in no group"),
    ("x y", {"groups": [("x y", True)]}, r"not homogeneous in the projective group \(x, y\)"),
])
def test_argument_errors(variables, kwargs, words):
    with pytest.raises(ValueError, match=words):
        parse_system(["x*y - 1", "x + y"], variables, **kwargs)


@pytest.mark.parametrize("text, exponent, coefficient, words", [
    ("x - x", [1, 0], 0, "identically zero"), ("2 - 1", [0, 0], 1, "nonzero constant")])
def test_zero_equation_message_matches_solve(text, exponent, coefficient, words):
    # the parser and solve's system check use the same words for 0 = 0 and 1 = 0
    with pytest.raises(ValueError, match=words):
        parse_system(["x + y", text], "x y")
    f = PolynomialSystem([[[1, 0], [0, 1]], [exponent]], [[1, 1], [coefficient]])
    with pytest.raises(ValueError, match=words):
        solve(f, seed=0)


# ----------------------------------------------------------------------------- solving
def test_solve_circle_and_line():
    f = parse_system("x^2 + y^2 = 1; x = y", "x, y")
    r = solve(f, seed=3)
    assert r.n_success == 2
    X = r.solutions()
    for x, y in X:
        scale = abs(x) ** 2 + abs(y) ** 2 + 1
        assert abs(x * x + y * y - 1) <= 16 * EPS * scale
        assert abs(x - y) <= 16 * EPS * (abs(x) + abs(y))
    assert abs(X[0, 0] + X[1, 0]) <= 16 * EPS          # the two roots are opposite


def test_solve_projective_group():
    # two conics' worth: a conic and a line in P^2 meet in 2 points
    f = parse_system("x^2 + y^2 - z^2; x - 2*y + z", "x y z", groups=[("x y z", True)])
    r = solve(f, seed=1)
    assert r.n_success == 2
    for x, y, z in r.solutions():
        s = max(abs(x), abs(y), abs(z))
        assert abs(x * x + y * y - z * z) <= 64 * EPS * s * s
        assert abs(x - 2 * y + z) <= 64 * EPS * s


def test_parameter_homotopy_on_a_parsed_family(rng):
    f = parse_system(["x^2 - a*y", "y - 1"], "x y", parameters="a")
    a0 = complex(rng.standard_normal(), rng.standard_normal())
    s = np.sqrt(a0)
    r = parameter_homotopy(f, [a0], [[s, 1], [-s, 1]], [4.0], seed=0)
    assert r.n_success == 2
    x = np.sort(r.solutions()[:, 0].real)
    assert np.all(np.abs(x - [-2, 2]) <= 64 * EPS * 2)


# ----------------------------------------------------------------------------- round trip
def _float():
    return st.floats(allow_nan=False, allow_infinity=False, width=64)


@st.composite
def sparse_polynomials(draw):
    n = draw(st.integers(1, 3))
    exps = draw(st.lists(st.tuples(*[st.integers(0, 4)] * n), min_size=1, max_size=8, unique=True))
    exps = [e for e in exps if any(e)] or [(1,) + (0,) * (n - 1)]
    coefs = [complex(draw(_float()), draw(_float())) for _ in exps]
    coefs = [c if c != 0 else 1.0 for c in coefs]
    return n, dict(zip(exps, coefs))


def _as_text(terms):
    out = []
    for e, c in terms.items():
        mono = "*".join(f"x{j}^{v}" for j, v in enumerate(e))
        out.append(f"({c.real!r} + {c.imag!r}*I)*{mono}")
    return " + ".join(out)


@given(sparse_polynomials())
def test_round_trip_text(poly):
    n, terms = poly
    f = parse_system([_as_text(terms)], [f"x{j}" for j in range(n)])
    got = {tuple(e): c for e, c in zip(f.term_exponents.tolist(), f.term_coefficients.tolist())}
    assert got == terms                                  # exact: one rounding of a repr
    keys = [(-sum(e), [-v for v in e]) for e in f.term_exponents.tolist()]
    assert keys == sorted(keys)                          # canonical order


# ----------------------------------------------------------------------------- sympy
def test_sympy_gives_identical_systems():
    sp = pytest.importorskip("sympy")
    x, y, z, a = sp.symbols("x y z a")
    xr = sp.Symbol("x", real=True)                        # matched by name
    text = ["(x/3 + 2*I*y - 1)^3 - a*x*y + 12345678901234567891",
            "x^2 + y^2 = 1/7",
            "(a - 3/5)*z + (x - y)*(x + y)^2",
            "y*z - 2"]
    symbolic = [(x / 3 + 2 * sp.I * y - 1) ** 3 - a * x * y + 12345678901234567891,
                sp.Eq(xr**2 + y**2, sp.Rational(1, 7)),
                sp.Poly((a - sp.Rational(3, 5)) * z + (x - y) * (x + y) ** 2, x, y, z, a),
                "y*z - 2"]                                  # text and sympy may be mixed
    groups = [["x", "y"], ["z"]]
    f = parse_system(text, "x y z", parameters="a", groups=groups)
    g = parse_system(symbolic, [x, y, z], parameters=[a], groups=groups)
    assert system_arrays(f) == system_arrays(g)

    class Convertible:                                    # like a symengine expression
        def _sympy_(self):
            return y * z - 2
    h = parse_system(symbolic[:3] + [Convertible()], [x, y, z], parameters=[a], groups=groups)
    assert system_arrays(h) == system_arrays(f)


@pytest.mark.parametrize("make, words", [
    (lambda sp, x, y, a: [x + sp.Symbol("w"), y], r"unknown name 'w'"),
    (lambda sp, x, y, a: [1 / x + y, y], r"not a polynomial"),
    (lambda sp, x, y, a: [x ** sp.Rational(5, 2), y], r"not a polynomial"),
    (lambda sp, x, y, a: [a**2 * x, y], r"parameter 'a' enters non-linearly"),
    (lambda sp, x, y, a: [x - x, y], r"identically zero"),
])
def test_sympy_errors(make, words):
    sp = pytest.importorskip("sympy")
    x, y, a = sp.symbols("x y a")
    with pytest.raises(ValueError, match=words):
        parse_system(make(sp, x, y, a), [x, y], parameters=[a])
