"""The compiled verdict's coincidence test (``verdicts`` in homotopy/_core/module.cpp).

Most pairs of endpoints are settled there by a lower bound on their projective distance
taken from the coordinates' moduli, without square roots; these tests check that the bound
never settles a pair that the distance itself calls coinciding: endpoints equal up to a
phase and a scale, and endpoints just inside and just outside the tolerance (the five-point
plan's swap images are covered by tests/relori/test_fivepoint_fused.py).
"""
import numpy as np
import pytest

from homotopy import parse_system
from homotopy.jumps import projective_distance
from homotopy.start import total_degree_homotopy
from homotopy.tracker import track_waypoints

TOL = 1e-8                      # duplicate_tol of the verdict (residual_tol, singular_condition, duplicate_tol)


def _setup():
    ws, h, X0 = total_degree_homotopy(parse_system(["x^2 - 2", "y^2 - 3"], "x y"), np.random.default_rng(0))
    ends = track_waypoints(h, X0, [1.0, 0.0], refine_iterations=3).x
    return ws, h, X0, ends


def test_distinct_roots_are_clean():
    _, h, X0, _ = _setup()
    st = track_waypoints(h, X0, [1.0, 0.0], refine_iterations=3, verdict=(1e-9, 1e8, TOL))
    assert st.good.all() and st.clean.tolist() == [True]


@pytest.mark.parametrize("factor", [1.0, 1j, -0.5, 3.0 * np.exp(0.7j)])
def test_two_paths_from_one_projective_point_make_the_instance_not_clean(factor):
    """Paths from the same projective point (any nonzero factor, a phase and a scale) end
    at the same root: every path is good, the instance is not clean."""
    _, h, X0, _ = _setup()
    X1 = X0.copy()
    X1[0, 1] = X1[0, 0] * factor
    st = track_waypoints(h, X1, [1.0, 0.0], refine_iterations=3, verdict=(1e-9, 1e8, TOL))
    assert st.good.all()
    assert st.clean.tolist() == [False]


@pytest.mark.parametrize("rel", [0.5, 1 - 1e-4, 1 + 1e-4, 2.0])
@pytest.mark.parametrize("direction", range(3))
def test_the_bound_keeps_the_distances_verdict_at_the_tolerance(rel, direction):
    """A root and a point at projective distance ``rel * TOL`` from it (moved along a random
    direction orthogonal to it, then multiplied by a phase and a scale), judged where they are
    (a segment of zero length, no refinement; the residual threshold set aside): clean
    exactly when the distance is at least the tolerance."""
    ws, h, _, ends = _setup()
    rng = np.random.default_rng(direction)
    p = ends[0, 0] / np.linalg.norm(ends[0, 0])
    u = rng.standard_normal(3) + 1j * rng.standard_normal(3)
    u -= (p.conj() @ u) * p
    u /= np.linalg.norm(u)
    theta = 2 * np.arcsin(rel * TOL / 2)          # |cos(theta) p + sin(theta) u - p| = 2 sin(theta / 2)
    X = ends.copy()
    X[0, 1] = (np.cos(theta) * p + np.sin(theta) * u) * 2.0 * np.exp(0.3j)
    d = projective_distance(X[0, 0], X[0, 1], ws.groups)
    assert abs(d / TOL - rel) < 1e-6                # the construction (up to rounding of ~1e-8 relative)
    st = track_waypoints(h, X, [0.0, 0.0], refine_iterations=0, verdict=(1.0, 1e8, TOL))
    assert st.good.all()
    assert st.clean.tolist() == [bool(rel > 1)]


@pytest.mark.parametrize("rel", [1 - 1e-4, 1 + 1e-4])
def test_the_bound_is_sharp_where_a_modulus_moves_most(rel):
    """The direction in which the bound is tightest: ``p = (1/sqrt(2), 1/2, 1/2)`` moved along
    ``u = (1/sqrt(2), -1/2, -1/2)`` changes ``|p_0|^2`` by the distance itself, so the bound
    (half of it) must not be taken for more; the points are not roots (every threshold but the
    duplicate tolerance set aside)."""
    ws, h, _, ends = _setup()
    p = np.array([2 ** -0.5, 0.5, 0.5], dtype=complex)
    u = np.array([2 ** -0.5, -0.5, -0.5], dtype=complex)
    theta = 2 * np.arcsin(rel * TOL / 2)
    X = ends.copy()
    X[0, 0], X[0, 1] = p, np.cos(theta) * p + np.sin(theta) * u
    moved = abs(abs(X[0, 1, 0]) ** 2 - 0.5)
    assert abs(moved / (rel * TOL) - 1) < 1e-3      # |p_0|^2 moved by the distance
    st = track_waypoints(h, X, [0.0, 0.0], refine_iterations=0, verdict=(1e3, 1e8, TOL))
    assert st.good.all()
    assert st.clean.tolist() == [bool(rel > 1)]
