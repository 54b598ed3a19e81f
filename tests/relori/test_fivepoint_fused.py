"""The default mode's fused first pass (homotopy.tracker.FivePointPlan) against the long way.

The fused pass computes, in one compiled call, what the set-up, the pipeline's first pass
and verdict, the endpoint report and the cheirality compute one after another; on the
instances it calls clean the results must be the same numbers, and the others must come out
of the long way (endgame, repair) exactly as if the fused pass did not exist.
"""

import numpy as np
import pytest

import relori.fivepoint as fp
from homotopy.tracker import FivePointPlan
from relori.fivepoint import solve_five_point, solve_five_point_batch
from relori.rays import random_rays, synthetic_scene

FIELDS = ("q", "d", "R", "b", "E", "is_real", "is_positive", "is_singular", "dual_index", "residual",
          "condition")


def _arrays(rays_list):
    """Unit rays (N, 5, 3) as the solver makes them."""
    L, R, _ = fp._as_ray_arrays(np.stack([r.left for r in rays_list]), np.stack([r.right for r in rays_list]))
    return L, R


def _same(a, b):
    for f in FIELDS:
        assert np.array_equal(getattr(a, f), getattr(b, f)), f
    assert a.path_status == b.path_status
    assert (a.status, a.n_steps, a.jumps_detected, a.first_pass_distinct) == \
        (b.status, b.n_steps, b.jumps_detected, b.first_pass_distinct)


def _degenerate():
    s = synthetic_scene(5, rng=3)
    L, R = s.rays.left.copy(), s.rays.right.copy()
    L[4], R[4] = L[3], R[3]          # a repeated pair: the fused pass cannot call it clean
    return L, R


def test_fused_pass_equals_the_long_way_on_clean_instances():
    rays = [random_rays(5, rng=k) for k in range(12)] + [synthetic_scene(5, rng=k).rays for k in range(12)]
    L, R = _arrays(rays)
    p = fp._parameters(L, R)
    opts = fp.OPTIONS
    fused = fp._parameter_chunk(L, R, None, None, opts, None, False, None, 1e-8)
    long = fp._long_way("parameter", L, R, p, None, opts, None, False, None, 1e-8)
    st = fp._plan(opts, 1e-8).run(L, R)
    assert st.clean.sum() >= 20                  # generic instances are clean on the first pass
    for a, b in zip(fused, long):
        _same(a, b)


def test_instances_not_clean_take_the_long_way_in_order():
    good = [random_rays(5, rng=40 + k) for k in range(3)]
    Ld, Rd = _degenerate()
    L = np.stack([good[0].left, Ld, good[1].left, good[2].left])
    R = np.stack([good[0].right, Rd, good[1].right, good[2].right])
    batch = solve_five_point_batch(L, R, seed=2)
    Lu, Ru, _ = fp._as_ray_arrays(L, R)
    clean = fp._plan(fp.OPTIONS, 1e-8).run(Lu, Ru).clean
    assert clean.tolist() == [True, False, True, True]
    assert batch[1].status == "degenerate"
    for k in range(4):
        _same(batch[k], solve_five_point(L[k], R[k], seed=2))
    # the same through the pipeline alone: the fused pass changes nothing
    long = fp._long_way("parameter", Lu, Ru, fp._parameters(Lu, Ru), 2, fp.OPTIONS, 2, False, None, 1e-8)
    for a, b in zip(batch, long):
        _same(a, b)


def test_fused_pass_reports_its_split_and_counts_its_steps():
    res = solve_five_point(random_rays(5, rng=5), seed=0)
    t = res.timings
    assert set(t) >= {"setup", "track", "classify", "total"}
    assert all(v >= 0 for v in t.values()) and t["total"] >= t["track"]
    # every tracked path takes at least one step: the work counts the ten tracked paths
    assert res.n_steps >= 10 and res.first_pass_distinct == 20 and res.status == "ok"


def test_plan_checks_its_input():
    plan = fp._plan(fp.OPTIONS, 1e-8)
    with pytest.raises(ValueError, match="left"):
        plan.run(np.zeros((1, 4, 3)), np.zeros((1, 4, 3)))
    with pytest.raises(ValueError, match="right"):
        plan.run(np.zeros((1, 5, 3)), np.zeros((2, 5, 3)))
    with pytest.raises(ValueError, match="x0"):
        FivePointPlan(fp._structure().program, fp._span_map(), fp._start_instance()[0], 0.5,
                      fp._start_coefficients(), np.zeros((10, 7)), fp.OPTIONS.tracker, 3, (1e-8, 1e8, 1e-8),
                      fp._SWAP, fp._GROUP_OF, fp._observables(), 1e-8)
    args = (fp._structure().program, fp._span_map(), fp._start_instance()[0], 0.5, fp._start_coefficients(),
            fp._start_roots(), fp.OPTIONS.tracker, 3, (1e-8, 1e8, 1e-8))
    from homotopy import PolynomialSystem
    from homotopy.tracker import PolynomialMap
    three = PolynomialMap(PolynomialSystem([np.eye(8, dtype=np.int64)[:1]] * 3, [[1.0]] * 3))
    with pytest.raises(ValueError, match="12 observables"):     # the cheirality reads 12 of them
        FivePointPlan(*args, fp._SWAP, fp._GROUP_OF, three, 1e-8)
    with pytest.raises(ValueError, match="indices below n"):
        FivePointPlan(*args, fp._SWAP + 1, fp._GROUP_OF, fp._observables(), 1e-8)
    empty = plan.run(np.zeros((0, 5, 3)), np.zeros((0, 5, 3)))
    assert empty.x.shape == (0, 10, 8) and empty.clean.shape == (0,)


def test_one_instance_gives_the_same_numbers_on_one_or_two_workers():
    """A single instance's ten paths go to two workers of two lanes when two threads are
    allowed, a batch's to four-lane workers: every path's result is its own (lane, thread
    and batch independent), so the numbers are the same bits."""
    rays = [random_rays(5, rng=70 + k) for k in range(6)]
    L = np.stack([r.left for r in rays])
    R = np.stack([r.right for r in rays])
    batch = solve_five_point_batch(L, R, seed=4, threads=2)
    for k, r in enumerate(rays):
        one = solve_five_point(r, seed=4, threads=1)
        _same(one, solve_five_point(r, seed=4, threads=2))
        _same(one, batch[k])


def test_unit_rays_are_solved_as_given():
    """The one-instance fast path keeps unit rays bit for bit, as RayPairs does, and copies them."""
    s = synthetic_scene(5, rng=8)
    L, R = s.rays.left.copy(), s.rays.right.copy()
    Lu, Ru, batched = fp._as_ray_arrays(L, R)
    assert not batched and np.array_equal(Lu[0], L) and np.array_equal(Ru[0], R)
    assert not np.shares_memory(Lu, L) and not np.shares_memory(Ru, R)
    _same(solve_five_point(L, R, seed=1), solve_five_point(s.rays, seed=1))
