"""Finite roots of large modulus are roots, not points at infinity (issue 12).

The target equations are scaled to unit coefficient norm, so the path to a root of modulus R of
an equation of degree d turns towards it only at t ~ R^-d, below the valuation waypoints (down to
t = 1e-11): there it looks like a path to infinity.  Each case here was reported at infinity
(every path, or some of them for some seeds) before the pipeline judged such ends in the affine
chart (homotopy.solve._finite_beyond_waypoints); the paths that do go to infinity stay there.
"""

import numpy as np
import pytest

from homotopy import PolynomialSystem, parse_system, solve
from homotopy.benchmarks import katsura
from homotopy.tracker import refine
from tests.homotopy.test_tracker import gamma_homotopy

EPS = np.finfo(float).eps


def _matched(Z, roots, tol):
    """One row of Z within ``tol`` (relative, max-norm) of each root, a different row for each."""
    d = np.abs(Z[:, None, :] - roots[None]).max(axis=-1) / np.abs(roots).max(axis=-1)[None]
    nearest = d.argmin(axis=0)
    return len(Z) == len(roots) and bool((d.min(axis=0) <= tol).all()) and len(set(nearest.tolist())) == len(roots)


@pytest.mark.parametrize("d, c", [(1, 1e15), (2, 1e10), (2, 1e16), (3, 1e12), (3, 1e18)])
@pytest.mark.parametrize("start", ["multihomogeneous", "total_degree"])
def test_roots_of_x_to_the_d_minus_c(d, c, start):
    # x^d = c: roots c^(1/d) times the d-th roots of unity, of relative condition
    # sum_i |a_i| |z|^i / (|z| |p'(z)|) = 2 c / (d c) = 2 / d; the endpoints are refined in the chart,
    # where Newton's fixed point is within a few eps times that of the root
    f = parse_system([f"x^{d} - {c!r}"], "x")
    roots = (c ** (1.0 / d) * np.exp(2j * np.pi * np.arange(d) / d))[:, None]
    for seed in (0, 1, 2):
        r = solve(f, seed=seed, start_system=start)
        assert r.n_success == d and r.n_at_infinity == 0, (seed, r.status)
        Z = r.solutions_all[r.is_success]
        assert _matched(Z, roots, 64 * EPS * 2 / d)


CASES = {
    # one large root pair, every path finite: x = y = +-1e5
    "product": (["x*y - 1e10", "x - y"], "x, y", np.array([[1e5, 1e5], [-1e5, -1e5]]), 0),
    # x = y = +-1e6 on a circle of radius sqrt(2) 1e6 (reported at infinity by every seed before)
    "circle": (["x^2 + y^2 - 2e12", "x - y"], "x, y", np.array([[1e6, 1e6], [-1e6, -1e6]]), 0),
    # one coordinate large, one small: (+-1e5, +-1e-5); the other two of the Bezout number's
    # four paths go to infinity and must stay there
    "mixed_scales": (["x*y - 1", "1e10*y^2 - 1"], "x, y", np.array([[1e5, 1e-5], [-1e5, -1e-5]]), 2),
    # a cube root of 2e15 in one coordinate, a linear equation tying in another
    "cubic": (["x^3 - 1e15*z", "z - 2", "y - 1e-5*x + 1"], "x, y, z",
              np.array([[w, 1e-5 * w - 1, 2] for w in (2e15) ** (1 / 3) * np.exp(2j * np.pi * np.arange(3) / 3)]),
              0),
}


@pytest.mark.parametrize("name", list(CASES))
def test_large_roots_of_systems(name):
    eqs, names, roots, n_inf = CASES[name]
    f = parse_system(eqs, names)
    for start in ("multihomogeneous", "total_degree"):
        for seed in (0, 1, 2):
            r = solve(f, seed=seed, start_system=start)
            assert r.n_success == len(roots) and r.n_at_infinity == n_inf, (start, seed, r.status)
            assert r.n_singular == 0 and r.n_failed == 0
            ok = r.is_success
            # the relative error of a refined root is eps times its (scale-free) condition
            assert _matched(r.solutions_all[ok], roots, 64 * EPS * max(1.0, r.condition[ok].max()))


def _scaled(f, s):
    """f(y / s): the system whose roots are s times those of f."""
    E, c, q = f.term_exponents, f.term_coefficients, f.term_equation
    c = c * float(s) ** (-E.sum(axis=1))
    return PolynomialSystem([E[q == k] for k in range(f.n_equations)], [c[q == k] for k in range(f.n_equations)],
                            variables=f.variables, groups=f.groups)


def test_scaled_katsura_keeps_every_root():
    # katsura-3 (8 roots, Katsura 1990) in y = 1e6 x: roots of modulus up to 1e6, of which main
    # reported one at infinity for some seeds; every root is s times one of katsura-3's
    f = katsura(3).system
    ref = solve(f, seed=0)
    assert ref.n_success == 8
    s = 1e6
    for start in ("multihomogeneous", "total_degree"):
        for seed in (0, 1, 2):
            r = solve(_scaled(f, s), seed=seed, start_system=start)
            assert r.n_success == 8 and r.n_at_infinity == 0, (start, seed, r.status)
            ok = r.is_success
            tol = 64 * EPS * max(1.0, r.condition[ok].max(), ref.condition.max())
            assert _matched(r.solutions_all[ok] / s, ref.solutions_all, max(tol, 1e-12))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_paths_to_infinity_of_a_system_with_large_coefficients_stay_at_infinity(seed):
    # x^2 y = 1e9, x y^2 = 1: x = 1e9 y, so y^3 = 1e-9: three finite roots (1e6 w, 1e-3 w), w^3 = 1
    # (main reported all nine paths at infinity), of the Bezout number's nine paths; the six others
    # go to infinity, where none of them may be taken for a root of large modulus
    f = parse_system(["x^2*y - 1e9", "x*y^2 - 1"], "x, y")
    w = np.exp(2j * np.pi * np.arange(3) / 3)
    roots = np.stack([1e6 * w, 1e-3 * w], axis=-1)
    for start in ("multihomogeneous", "total_degree"):
        r = solve(f, seed=seed, start_system=start)
        assert r.n_success == 3 and r.n_at_infinity == 6 and r.n_singular == 0, (start, r.status)
        ok = r.is_success
        assert _matched(r.solutions_all[ok], roots, 64 * EPS * max(1.0, r.condition[ok].max()))


def test_refine_follows_linear_convergence_with_contraction_inf():
    # Newton on the triple root of x^3 shrinks the point by 2/3 per step: the default stops at
    # the second step (not quadratic), contraction=inf goes on for every iteration asked
    f = PolynomialSystem([[[3]]], [[1.0]])
    h, X0 = gamma_homotopy(f, "total_degree", 0)
    x0 = np.full_like(X0, 1.0)
    _, _, _, s_default = refine(h, x0, 0.0, iterations=20)
    _, _, _, s_inf = refine(h, x0, 0.0, iterations=20, contraction=np.inf)
    assert (s_inf < 1e-3 * s_default).all()          # 18 more steps of ratio 2/3: (2/3)^18 = 7e-4
    with pytest.raises(ValueError, match="contraction"):
        refine(h, x0, 0.0, contraction=0.0)


@pytest.mark.parametrize("seed", [2, 3])
def test_no_simple_root_reported_next_to_a_large_double_root(seed):
    # (x - 1e6)^2 (x + 1): the first pass's chart check took an end 3.3e-7 (relative) from the
    # double root, residual 4e-14, scale-free condition 4.8e6, for a simple root (seeds 2 and 3 of
    # the multihomogeneous start).  Newton there converges only linearly: the next step moves it by
    # 1.6e-7, more than the 64 eps cond a settled simple root of that condition can move, so the end
    # is not a success.  (Seed 5 still reports one, 1.6e-8 from the double root with condition
    # 3e13, from the adaptive-precision re-track: an open defect.)
    f = parse_system(["(x-1e6)^2*(x+1)"], "x")
    r = solve(f, seed=seed, start_system="multihomogeneous")
    ok = r.is_success
    assert ok.any()
    z = r.solutions_all[ok][:, 0]
    assert np.all(np.abs(z + 1) <= 64 * EPS * np.maximum(1.0, r.condition[ok])), (z, r.condition[ok])


def test_roots_refound_in_adaptive_precision_keep_their_scale_free_condition():
    # cyclic-5 (70 roots) in y = 1e3 x: some roots, of scale-free condition about 2, are reached
    # only by the adaptive-precision re-track; it reported the unit-norm representative's
    # condition (3e13, from the homogenising coordinate's 3e-4), which widened the results'
    # duplicate tolerance to 0.4 and merged 62 distinct roots into 13
    v = [f"v{i}" for i in range(5)]
    eqs = [" + ".join(f"{1e-3 ** k!r}*" + "*".join(v[(i + j) % 5] for j in range(k)) for i in range(5))
           for k in range(1, 5)] + [f"{1e-3 ** 5!r}*" + "*".join(v) + " - 1"]
    f = parse_system(eqs, ", ".join(v))          # (as text: exact coefficients, checked in adaptive precision)
    r = solve(f, seed=1, start_system="multihomogeneous")
    ok = r.is_success
    assert r.n_success >= 60
    assert r.n_distinct == r.n_success and np.all(r.multiplicities() == 1)
    assert r.condition[ok].max() < 1e3          # cyclic-5's roots are well conditioned at their scale
