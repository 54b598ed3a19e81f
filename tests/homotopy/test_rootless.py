"""A system without solutions near one with a curve of them is reported without roots (issue 12).

``x^2 y^2 - 1e-10 x - 1 = 0, x y - 1 = 0`` has no solution: with ``x y = 1`` the first equation
is ``-1e-10 x = 0``, so ``x = 0``, which contradicts ``x y = 1``.  On the curve ``x y = 1`` its
residual is ``1e-10 |x|``, small next to the terms, and its paths stay near that curve down to
``t ~ 1e-10`` before they go off to infinity.  Before the fix the endgame's limits there, which
solve the system to the accuracy of their estimates (1e-11) but not to the rounding level, were
reported as singular roots and points of a positive-dimensional component.  Without the term
``1e-10 x`` the curve is a component, and it must still be reported as one.
"""

import pytest

from homotopy import parse_system, solve

ROOTLESS = (["x^2*y^2 - 1e-10*x - 1", "x*y - 1"], "x y")
STARTS = ["total_degree", "multihomogeneous"]


@pytest.mark.parametrize("start", STARTS)
@pytest.mark.parametrize("seed", [0, 5, 8])
def test_no_root_is_reported_where_there_is_none(seed, start):
    r = solve(parse_system(*ROOTLESS), seed=seed, start_system=start)
    assert r.n_singular == 0 and r.n_positive_dimensional == 0 and r.n_success == 0, r.status_names()
    assert r.n_distinct == 0
    assert r.n_at_infinity + r.n_failed == r.n_paths == 8


@pytest.mark.parametrize("start", STARTS)
def test_the_curve_without_the_small_term_is_still_a_component(start):
    r = solve(parse_system("x^2*y^2 - 1; x*y - 1", "x, y"), seed=0, start_system=start)
    assert r.n_positive_dimensional >= 6 and r.n_singular == 0 and r.n_success == 0, r.status_names()
    assert r.n_positive_dimensional + r.n_at_infinity == r.n_paths


@pytest.mark.parametrize("start", STARTS)
def test_a_double_root_is_still_singular(start):
    r = solve(parse_system("(x - 1)^2*(x + 2); y - 1", "x, y"), seed=0, start_system=start)
    assert r.n_singular == 2 and r.n_success == 1 and r.n_failed == 0
    assert sorted(r.multiplicities().tolist()) == [1, 2]
