"""A multiple root far from the origin is reported as a multiple root (issue 12).

The target equations are scaled to unit coefficient norm, so the paths to a root of modulus R
turn towards it only at small t.  The paths to the double root of (x - 1e6)^2 (x + 1) have
|h| / ||x|| decaying like t^(1/2) on every valuation waypoint, as a path to infinity does, and
Newton at t = 0 leaves a point near such a root with a condition of about 1 / sqrt(eps), where
no local test in double precision tells it from a simple root.  Before the fix these roots were
reported at infinity (every path, or one of the two), or as one or two simple roots (success) by
the chart's rescue, the escalation and the jump repair.  A root of multiplicity k is determined to
about eps^(1/k) (relative) by coefficients known to eps; the Cauchy endgame's limit is better,
but the tolerances below follow from the multiplicity only.
"""

import numpy as np
import pytest

from homotopy import parse_system, solve
from homotopy.result import PathStatus

EPS = np.finfo(float).eps


def _expanded(roots):
    """The monic polynomial with these integer roots (with repetition), as text with exact
    integer coefficients."""
    c = [1]
    for r in roots:                         # times (x - r); c[j] is the coefficient of x^j
        c = [(c[j - 1] if j >= 1 else 0) - r * (c[j] if j < len(c) else 0) for j in range(len(c) + 1)]
    return " + ".join(f"({c[j]})*x^{j}" for j in range(len(c)))


def _univariate(s, k):
    """(x - s)^k (x + 1), with its roots and multiplicities."""
    return dict(equations=[_expanded([s] * k + [-1])], variables="x"), [([s], k), ([-1], 1)]


CASES = {
    "double-1e5": _univariate(10 ** 5, 2),
    "double-1e6": _univariate(10 ** 6, 2),
    "double-1e7": _univariate(10 ** 7, 2),
    "triple-1e6": _univariate(10 ** 6, 3),
    # two variables in one affine group, and in two
    "plane-1e6": (dict(equations=["x^2 - 2000000*x + 1000000000000", "y - 1"], variables="x, y"),
                  [([1e6, 1.0], 2)]),
    "groups-1e6": (dict(equations=[_expanded([10 ** 6] * 2 + [-1]), "y - x"], variables="x, y", groups=["x", "y"]),
                   [([1e6, 1e6], 2), ([-1.0, -1.0], 1)]),
    # the large root in a projective group of three coordinates: (1e6 : 1e6 : 1)
    "projective-1e6": (dict(equations=["x^3 - 1999999*x^2*z + 999998000000*x*z^2 + 1000000000000*z^3", "y - x"],
                            variables="x, y, z", groups=[("x y z", True)]),
                       [([1e6, 1e6, 1.0], 2), ([-1.0, -1.0, 1.0], 1)]),
}

SUCCESS, SINGULAR = PathStatus.SUCCESS, PathStatus.SINGULAR


def _check(r, roots):
    """Every path at a finite root, each root with as many paths as its multiplicity, simple roots
    as successes and multiple ones as singular, within ``64 eps**(1/k)`` (relative) of the root."""
    status = [p.status for p in r.paths]
    assert r.n_at_infinity == 0 and r.n_failed == 0 and r.n_positive_dimensional == 0, status
    assert r.n_paths == sum(k for _, k in roots)
    Z = r.solutions_all
    proj = [list(g) for g in r.projective_groups]
    taken = np.zeros(r.n_paths, dtype=bool)
    for root, k in roots:
        w = np.array(root, dtype=complex)
        d = np.empty(r.n_paths)
        for i, z in enumerate(Z):
            z = z.astype(complex)
            for g in proj:                  # the representative of z closest to w
                z[g] *= np.vdot(z[g], w[g]) / np.vdot(z[g], z[g])
            d[i] = np.abs(z - w).max() / np.abs(w).max()
        at = ~taken & (d <= 64 * EPS ** (1.0 / k))
        assert at.sum() == k, (root, k, d, status)
        assert all(status[i] is (SUCCESS if k == 1 else SINGULAR) for i in np.nonzero(at)[0]), (root, status)
        taken |= at
    labels = r.solution_labels()
    assert sorted(r.multiplicities().tolist()) == sorted(k for _, k in roots), labels


@pytest.mark.parametrize("start", ["total_degree", "multihomogeneous"])
@pytest.mark.parametrize("name", list(CASES))
def test_far_multiple_root_is_singular_with_its_multiplicity(name, start):
    kw, roots = CASES[name]
    f = parse_system(**kw)
    for seed in (0, 5, 11):         # (x - 1e6)^2 (x + 1), multihomogeneous, seed 5: a false success before
        _check(solve(f, seed=seed, start_system=start), roots)


def test_the_probe_case_on_its_seeds():
    # the adversarial probe's case: m-homogeneous, seed 5 (a success via the escalation, scale-free
    # condition 9.7e7) and seeds 7 and 18 (likewise); total degree, every seed at infinity
    kw, roots = CASES["double-1e6"]
    f = parse_system(**kw)
    for start, seeds in (("multihomogeneous", (5, 7, 18)), ("total_degree", (1, 2))):
        for seed in seeds:
            _check(solve(f, seed=seed, start_system=start), roots)


@pytest.mark.parametrize("start", ["multihomogeneous", "total_degree"])
def test_two_close_simple_roots_far_out_are_never_one_double_root(start):
    """Roots 1e6 and 1e6 + 10 (and -1): relative gap 1e-5, scale-free condition 4e5, well apart
    in double precision.  The Cauchy endgame of their two paths, whose loops still enclose the
    branch point where the paths meet, converges to the midpoint with winding number 2; the
    midpoint's residual (2.5e7 against terms of 4e18) is of the order of the gap squared, which
    the sizes of the first-order terms (8e9 at the accuracy 1e-9) hid and the Jacobian's own
    first-order term does not (root_excess): a false double root on 9 of these 20 solves before.
    Each reported root is one of the three; a pair that cannot be resolved may stay at infinity
    (README, the limitations)."""
    f = parse_system([_expanded([10 ** 6, 10 ** 6 + 10, -1])], "x")
    roots = np.array([1e6, 1e6 + 10, -1.0])
    for seed in (0, 2, 3, 4, 5, 7, 8, 9):
        r = solve(f, seed=seed, start_system=start)
        st = np.array([PathStatus(p.status) for p in r.paths])
        assert not (st == PathStatus.SINGULAR).any(), (seed, st)
        for p in r.paths:
            if p.status == PathStatus.SUCCESS:
                z = p.solution[0]
                err = np.abs(roots - z).min() / max(abs(z), 1.0)
                assert err <= 64 * EPS * max(p.condition, 1.0), (seed, z, p.condition)
        # each success its own solution (1e6 and 1e6 + 10 are 1e-11 apart in P^1)
        assert r.multiplicities().tolist() == [1] * r.n_success, (seed, r.multiplicities())


def test_far_distinct_roots_are_counted_apart():
    """1e9, 1e10 and -1: three successes, and three distinct solutions of multiplicity one,
    although the first two are 1e-9 apart in projective space (SolveResult._split_in_the_chart;
    multiplicities [2, 1] before)."""
    f = parse_system([_expanded([10 ** 9, 10 ** 10, -1])], "x")
    r = solve(f, seed=0, start_system="total_degree")
    assert r.n_success == 3
    assert r.n_distinct == 3 and r.multiplicities().tolist() == [1, 1, 1], r.multiplicities()
    Z = np.sort(r.distinct_solutions()[:, 0].real)
    assert np.allclose(Z, [-1.0, 1e9, 1e10], rtol=64 * EPS * 10, atol=0)
    for seed in range(1, 6):                # whatever else a seed finds, no two successes are one
        r = solve(f, seed=seed, start_system="total_degree")
        labels = r.solution_labels()[r.is_success]
        assert len(set(labels.tolist())) == len(labels), (seed, labels)


def test_a_newton_limit_no_other_path_comes_near_gets_no_endgame():
    """The endgame beyond the waypoints is for a multiple root, the limit of several paths: a
    candidate whose Newton limit has another path's Newton limit or end within _SHARED_LIMIT
    (relative, in the chart) keeps it, a lone one does not (the (b, q) five-point form's paths to
    near-solutions at infinity, each given an endgame that found no limit, tripled its solve
    time); the distance is relative, so the same holds at any scale."""
    from homotopy.homotopy import homogenize
    from homotopy.solve import _SHARED_LIMIT, _shared_limits
    ws = homogenize(parse_system(["x^2 - 2000000*x + 1000000000000", "y - 1"], "x, y"))
    n = len(ws.homogenizer) + 2
    for scale in (1.0, 1e6, 1e12):
        z = np.array([1.0, 2.0]) * scale
        near = z * (1 + 0.5 * _SHARED_LIMIT)
        far = z * (1 + 2 * _SHARED_LIMIT)
        pts = np.zeros((1, 3, n), dtype=complex)
        for k, w in enumerate((z, near, far)):
            pts[0, k] = _working(ws, w)
        assert np.allclose(ws.to_original(pts[0]), [z, near, far])
        cand = np.array([[True, False, False]])
        conv = np.array([[True, True, False]])
        fin = np.array([[False, False, True]])
        assert _shared_limits(ws, pts, cand, conv, pts, fin).tolist() == [[True, False, False]]
        conv = np.array([[True, False, False]])          # the near point is no limit nor end
        assert _shared_limits(ws, pts, cand, conv, pts, fin).tolist() == [[False, False, False]]


def _working(ws, z):
    """A working point of ``ws`` for the original point ``z`` (one homogenising coordinate 1
    per affine group)."""
    x = np.ones(len(ws.homogenizer) + len(z), dtype=complex)
    x[: len(z)] = z
    return x
