"""Five points near a critical surface: clusters of simple roots resolved, honestly flagged.

Five points of a circular cylinder (IJCV (100)-(102)) moved off it by a relative 1e-8: the
surface's triple root splits into three simple roots about 1e-4 apart (condition ~1e9, above
the solver's singular_condition of 1e8), whose paths' Cauchy estimates agree on the mean of
the three down to |t| ~ 1e-12.  The answer must stay flagged (status "degenerate", six
singular endpoints: the three and their twisted-pair images) and return the three roots
themselves, not three copies of their mean; every endpoint is checked against an mpmath
polish (30 digits) of it.
"""

import importlib
from unittest import mock

import numpy as np

from homotopy.jumps import projective_distance
from relori import solve_five_point
from relori.solutions import d_from_qb
from studies import critical_surfaces as cs
from studies._common import child_seed, int_seed

GROUPS = [(0, 1, 2, 3), (4, 5, 6, 7)]


def _instance(kind, offset, i, o):
    """Scene i of part (c) of studies.critical_surfaces at relative distance ``offset`` (index o
    of its offsets) and its solver seed."""
    k = cs.KINDS.index(kind)
    s = cs.make_scene(kind, 5, child_seed(0, cs._FIVE, k, i), offset=offset)
    return s, int_seed(child_seed(0, cs._SOLVE, k, o, i))


def test_near_cylinder_triple_root_comes_back_as_three_roots():
    solve_module = importlib.import_module("homotopy.solve")
    s, seed = _instance("circular_cylinder", 1e-8, 2, 0)
    with mock.patch.object(solve_module, "_pipeline", wraps=solve_module._pipeline) as spy:
        r = solve_five_point(s.rays, seed=seed, digits=30)
    assert r.status == "degenerate" and r.n_finite == 20 and r.n_failed == 0 and r.n_singular == 6
    assert spy.call_count == 2             # settled by the re-tracking pass: no fresh-gamma rounds
    Z = np.concatenate([r.q, r.d], axis=1)
    P = r.polished
    # every endpoint is a simple root (mpmath Newton converges quadratically from it) ...
    assert P.converged.all()
    eps = np.finfo(float).eps
    dist = projective_distance(Z, P.x_complex, GROUPS)
    # ... to the accuracy of its end: a non-singular one to 64 eps cond, a singular one (polished
    # in double-double, reported in double) to 64 eps cond as well
    assert np.all(dist <= np.maximum(1e-12, 64 * eps * r.condition)), dist
    # 20 distinct roots: the singular endpoints are the three roots (and images), no copies
    D = projective_distance(P.x_complex[:, None, :], P.x_complex[None, :, :], GROUPS)
    np.fill_diagonal(D, np.inf)
    assert D.min() > 1e-6
    S = Z[r.is_singular]
    Ds = projective_distance(S[:, None, :], S[None, :, :], GROUPS)
    np.fill_diagonal(Ds, np.inf)
    assert Ds.min() > 1e-5
    # the true root is among the real solutions, to the accuracy its condition allows
    d_true = d_from_qb(s.q, s.b / np.linalg.norm(s.b))
    near = cs._sign_dist(r.q.real, r.d.real, s.q, d_true)
    j = int(np.argmin(near))
    assert r.is_real[j] and r.is_singular[j] and near[j] < 1e-6


def test_two_simple_ill_conditioned_roots_need_no_fresh_gamma():
    # five points 1e-4 off two intersecting planes (scene 2 of part (c)): two simple roots of
    # condition ~1e8 (just above singular_condition), found as winding-1 limits by the
    # re-tracking pass; Newton in double-double shows each a simple root alone at its limit, so
    # no fresh-gamma round is spent (it found the same two roots, twice, before)
    solve_module = importlib.import_module("homotopy.solve")
    s, seed = _instance("intersecting_planes", 1e-4, 2, 2)
    with mock.patch.object(solve_module, "_pipeline", wraps=solve_module._pipeline) as spy:
        r = solve_five_point(s.rays, seed=seed)
    assert r.status == "degenerate" and r.n_finite == 20 and r.n_failed == 0 and r.n_singular == 4
    assert spy.call_count == 2
    S = np.concatenate([r.q, r.d], axis=1)[r.is_singular]
    Ds = projective_distance(S[:, None, :], S[None, :, :], GROUPS)
    np.fill_diagonal(Ds, np.inf)
    assert Ds.min() > 1e-6                 # two roots and their images, not one root twice
    d_true = d_from_qb(s.q, s.b / np.linalg.norm(s.b))
    near = cs._sign_dist(r.q.real, r.d.real, s.q, d_true)
    assert near.min() < 1e-6


def test_found_again_counts_whole_cycles_not_paths():
    from homotopy.solve import _FAILED, _SINGULAR, _SUCCESS, _found_again
    a, b, c = (np.array([1, 0, 0, 0, 1, 0, 0, 0]), np.array([0, 1, 0, 0, 0, 1, 0, 0]),
               np.array([1, 1, 0, 0, 0, 0, 1, 0]))
    S = _SINGULAR

    def ends(points, winding, status):
        return dict(x=np.array([points], dtype=complex), winding=np.array([winding]), status=np.array([status]))

    old = ends([a, a, b], [2, 2, 1], [S, S, _SUCCESS])
    # the fresh run reaches the double root from other start points: found again
    assert _found_again(old, ends([b, a, a], [1, 2, 2], [_SUCCESS, S, S]), GROUPS, 1e-8, None).tolist() == \
        [[True, True, False]]
    # one path of its cycle only, or another winding number: not found again
    assert not _found_again(old, ends([a, c, b], [2, 1, 1], [S, _FAILED, _SUCCESS]), GROUPS, 1e-8, None).any()
    assert not _found_again(old, ends([a, a, b], [3, 3, 1], [S, S, _SUCCESS]), GROUPS, 1e-8, None).any()
