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
