"""End-to-end estimator: seeding, refinement, positive global minimum, leave-one-out (IJCV 10-11)."""

import importlib.util
import json
import sys
import types

import numpy as np
import pytest

from relori import estimate as est
from relori import groups
from relori import iterative as it
from relori import quaternion as quat
from relori import solutions as sol
from relori.rays import RayPairs, random_rays, synthetic_scene
from tests.conftest import EPS

NOISE_PX = 0.5
SIGMA = NOISE_PX / 800.0
KINDS = ("five_point", "group", "random")


def _have_five_point():
    return importlib.util.find_spec("relori.fivepoint") is not None


def _needs_five_point(kind):
    """Skip five-point seeding only while relori.fivepoint does not exist."""
    if kind == "five_point":
        pytest.importorskip("relori.fivepoint")


def _close_to_truth(res, s, tol_q=0.01, tol_b=0.05):
    b = s.b / np.linalg.norm(s.b)
    return quat.angle_between(res.q, s.q) < tol_q and np.linalg.norm(res.b - b) < tol_b


def _exhaustive_best(rays):
    """The least-error positive minimum over many systematic starts."""
    res = it.global_search(rays, groups.hemisphere(300), sigma=SIGMA)
    return res.best


# ---------------------------------------------------------------------------
# subsets


def test_spread_subsets_disjoint_spread_and_reproducible():
    rays = synthetic_scene(20, rng=1).rays
    sub = est.spread_subsets(rays, 4, rng=0)
    assert sub.shape == (4, 5)
    assert len(np.unique(sub)) == 20  # disjoint while n allows
    assert np.array_equal(sub, est.spread_subsets(rays, 4, rng=0))

    def spread(idx):
        a = rays.left[idx]
        g = np.arccos(np.clip(a @ a.T, -1, 1))
        return g[np.triu_indices(5, 1)].min()

    gen = np.random.default_rng(3)
    random_spread = np.mean([spread(gen.choice(20, 5, replace=False)) for _ in range(200)])
    assert np.mean([spread(i) for i in sub]) > 1.5 * random_spread
    # few pairs: overlapping but distinct subsets; five pairs: just one
    small = est.spread_subsets(synthetic_scene(8, rng=1).rays, 4, rng=0)
    assert len({tuple(r) for r in small}) == len(small) >= 2
    assert est.spread_subsets(synthetic_scene(5, rng=1).rays, 4, rng=0).shape == (1, 5)
    with pytest.raises(ValueError, match="k must"):
        est.spread_subsets(rays, 0)


# ---------------------------------------------------------------------------
# the estimator finds the truth


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("scene_seed", [11, 12])
def test_all_seed_kinds_find_the_truth(kind, scene_seed):
    _needs_five_point(kind)
    s = synthetic_scene(20, rng=scene_seed, noise_px=NOISE_PX)
    res = est.relative_orientation(s.rays, seeds=kind, seed=0, sigma=SIGMA)
    assert res.success and res.status == 0, res.message
    assert res.seeds == kind
    assert _close_to_truth(res, s)
    assert res.is_positive and res.chi2_passed
    assert res.best is res.search.best
    assert len(res.outliers) == 0
    if kind == "five_point":
        assert res.subsets.shape == (4, 5) and res.n_seed_solutions >= 4
        assert res.n_starts == res.n_seed_solutions
    else:
        assert res.subsets is None and res.n_seed_solutions == 0
        assert res.n_starts == (60 if kind == "group" else 30)


@pytest.mark.parametrize("scene_seed", [2, 34])
def test_positive_global_minimum_where_random_starts_get_stuck(scene_seed):
    """n = 8: several positive local minima; random starts fall into wrong ones."""
    s = synthetic_scene(8, rng=scene_seed, noise_px=NOISE_PX)
    best = _exhaustive_best(s.rays)
    paths = it.refine_many(s.rays, groups.random_rotations(30, rng=0), sigma=SIGMA)
    wrong = [p for p in paths if p.success and p.mostly_positive and p.error > 2 * best.error]
    assert len(wrong) >= 5  # a single random start would often give a wrong answer
    assert _close_to_truth(best, s)
    for kind in KINDS:
        if kind == "five_point" and not _have_five_point():
            continue  # only until relori.fivepoint exists
        res = est.relative_orientation(s.rays, seeds=kind, seed=0, sigma=SIGMA)
        assert res.error == pytest.approx(best.error, rel=1e-6), kind
        if not res.success:
            # 8 pairs: another positive minimum may fit within the noise (a second
            # interpretation, status -8); the global minimum is still the one kept.  The
            # region of the rule (sigma given): S' - S <= max(S p / (m - p) F, chi2(p))
            from scipy import stats
            assert res.status == est.TWO_INTERPRETATIONS, (kind, res.message)
            others = [m.error for m in res.search.minima if m is not res.best and m.mostly_positive]
            m, p = len(s.rays), 5
            rise = max(res.best.error * p / (m - p) * stats.f.ppf(0.95, p, m - p), stats.chi2.ppf(0.95, p))
            assert min(others) - res.best.error <= rise
        assert it.same_solution(res.q, res.d, best.q, best.d, atol=1e-5)
        assert res.search.n_positive_minima >= 1


def test_five_point_starts_are_not_abandoned():
    """Few starts: none is expendable.  In this scene (n = 8) half of the five-point
    starts are slow, and abandoning them (Rev 2.2) would lose the global minimum."""
    pytest.importorskip("relori.fivepoint")
    s = synthetic_scene(8, rng=1050, noise_px=NOISE_PX)
    best = _exhaustive_best(s.rays)
    res = est.relative_orientation(s.rays, seeds="five_point", seed=50, sigma=SIGMA,
                                   leave_one_out=False)
    assert res.search.n_abandoned == 0
    assert res.error == pytest.approx(best.error, rel=1e-6)


def test_five_pairs_exact_and_ambiguity_reported():
    s = synthetic_scene(5, rng=107)
    res = est.relative_orientation(s.rays, seeds="group", seed=0)
    # exact: every coplanarity error is rounding noise (below exact_rms = 1e-14 RMS,
    # ~45 eps for unit rays), so sum w_i e_i^2 <= n max(w) (64 eps)^2
    assert res.status == 0 and res.error <= s.n * np.max(res.weights) * (64 * EPS) ** 2
    assert _close_to_truth(res, s, 1e-9, 1e-9)
    assert res.leave_one_out is None  # no degrees of freedom
    # another scene has four positive exact solutions: reported as ambiguous
    s2 = synthetic_scene(5, rng=105)
    amb = est.relative_orientation(s2.rays, seeds="group", seed=0)
    assert amb.success and amb.status == 1 and "ambiguous" in amb.message
    assert amb.search.n_positive_minima > 1
    assert any(_close_to_truth(m, s2, 1e-9, 1e-9) for m in amb.search.minima)


# ---------------------------------------------------------------------------
# five-point seeding: the plumbing, with a stand-in solver


class _FakeResult:
    def __init__(self, q, d, is_real):
        self.q = np.asarray(q, dtype=complex)
        self.d = np.asarray(d, dtype=complex)
        self.is_real = np.asarray(is_real, dtype=bool)
        self.is_positive = self.is_real.copy()


def _install_fake(monkeypatch, solutions_for):
    calls = []

    def solve_five_point_batch(left, right, *, seed=None, mode="parameter"):
        calls.append((np.array(left), np.array(right), seed))
        return [solutions_for(L, R) for L, R in zip(left, right)]

    mod = types.ModuleType("relori.fivepoint")
    mod.solve_five_point_batch = solve_five_point_batch
    monkeypatch.setitem(sys.modules, "relori.fivepoint", mod)
    return calls


def test_five_point_plumbing_with_a_stand_in_solver(monkeypatch):
    s = synthetic_scene(20, rng=21, noise_px=NOISE_PX)
    b = s.b / np.linalg.norm(s.b)
    qs, ds = sol.sign_group(s.q, sol.d_from_qb(s.q, b))
    junk_q = quat.random(2, rng=1) * (1 + 0.5j)

    def solutions_for(L, R):
        # the true solution's twisted pair, a wrong real one, and complex junk
        q = np.vstack([qs[[0, 4]], quat.random(1, rng=2), junk_q])
        d = np.vstack([ds[[0, 4]], quat.random(1, rng=3), junk_q[::-1]])
        return _FakeResult(q, d, [True, True, True, False, False])

    calls = _install_fake(monkeypatch, solutions_for)
    res = est.relative_orientation(s.rays, seeds="five_point", seed=4, sigma=SIGMA, n_subsets=3)
    assert len(calls) == 1
    L, R, seed = calls[0]
    assert L.shape == (3, 5, 3) and R.shape == (3, 5, 3) and isinstance(seed, int)
    assert np.allclose(L, s.rays.left[res.subsets]) and np.allclose(R, s.rays.right[res.subsets])
    assert res.seeds == "five_point" and res.n_seed_solutions == 9 and res.n_starts == 9
    assert res.success and _close_to_truth(res, s)


def test_five_point_without_real_solutions_falls_back_to_group(monkeypatch):
    s = synthetic_scene(20, rng=22, noise_px=NOISE_PX)
    _install_fake(monkeypatch, lambda L, R: _FakeResult(np.ones((2, 4)) * 1j, np.ones((2, 4)) * 1j,
                                                       [False, False]))
    res = est.relative_orientation(s.rays, seeds="five_point", seed=0, sigma=SIGMA)
    assert res.seeds == "group" and res.n_seed_solutions == 0 and res.n_starts == 60
    assert "no real solution" in res.message
    assert res.success and _close_to_truth(res, s)


# ---------------------------------------------------------------------------
# leave-one-out


def _with_gross_error(s, i, angle):
    """Move right ray i perpendicular to its true epipolar plane by `angle` radians."""
    lp = quat.rotate(s.q, s.rays.left[i])
    r = s.rays.right[i]
    n = np.cross(lp, r)
    n /= np.linalg.norm(n)
    right = s.rays.right.copy()
    right[i] = np.cos(angle) * r + np.sin(angle) * n
    return RayPairs(s.rays.left, right)


@pytest.mark.parametrize("scene_seed", [500, 503])
def test_leave_one_out_flags_a_planted_gross_error(scene_seed):
    s = synthetic_scene(20, rng=scene_seed, noise_px=NOISE_PX)
    clean = est.relative_orientation(s.rays, seeds="group", seed=0, sigma=SIGMA)
    loo = clean.leave_one_out
    assert loo.statistic.shape == (20,) and len(clean.outliers) == 0
    assert np.all(loo.converged)
    assert np.max(loo.rotation_change) < 0.01 and np.max(loo.baseline_change) < 0.05
    assert np.all((loo.pvalue >= 0) & (loo.pvalue <= 1))
    bad = _with_gross_error(s, 7, np.radians(0.5))  # ~7 px, 14 sigma
    res = est.relative_orientation(bad, seeds="group", seed=0, sigma=SIGMA)
    assert res.success
    assert list(res.outliers) == [7]
    assert np.argmax(res.leave_one_out.statistic) == 7
    assert "leave-one-out flags pair(s) 7" in res.message
    assert res.chi2_passed is False  # the outlier spoils the fit ...
    # ... and the fit without it is fine, within its standard deviations of the truth
    keep = np.arange(20) != 7
    again = est.relative_orientation(bad.subset(keep), seeds="group", seed=0, sigma=SIGMA)
    assert again.chi2_passed and len(again.outliers) == 0
    assert quat.angle_between(again.q, s.q) < 4 * np.linalg.norm(again.std[3:])
    # the leave-one-out recomputation for pair 7 is that same solution
    change = quat.angle_between(res.q, again.q)
    assert res.leave_one_out.rotation_change[7] == pytest.approx(change, rel=1e-5, abs=1e-9)


def test_leave_one_out_can_be_switched_off():
    s = synthetic_scene(10, rng=23, noise_px=NOISE_PX)
    res = est.relative_orientation(s.rays, seeds="group", seed=0, leave_one_out=False)
    assert res.leave_one_out is None and res.outliers.size == 0
    six = synthetic_scene(6, rng=23, noise_px=NOISE_PX)
    assert est.relative_orientation(six.rays, seeds="group", seed=0).leave_one_out is None


# ---------------------------------------------------------------------------
# results, reproducibility, failure, bad input


def test_result_delegation_json_and_summary():
    s = synthetic_scene(12, rng=24, noise_px=NOISE_PX)
    res = est.relative_orientation(s.rays.left, s.rays.right, seeds="random", seed=3, sigma=SIGMA)
    for name in ("q", "d", "R", "b", "E", "error", "variance_factor", "covariance", "alpha"):
        assert getattr(res, name) is getattr(res.best, name)
    assert res.nit == res.best.iterations
    with pytest.raises(AttributeError):
        res.not_an_attribute
    d = res.to_dict()
    json.dumps(d)
    assert d["best"]["q"] == res.q.tolist() and d["seed"] == 3
    text = str(res)
    assert "EstimateResult" in text and "leave-one-out" in text
    assert set(res.timings) == {"seeding", "refinement", "checks", "leave_one_out", "total"}


def test_same_seed_same_result():
    s = synthetic_scene(15, rng=25, noise_px=NOISE_PX)
    a = est.relative_orientation(s.rays, seeds="random", seed=9, sigma=SIGMA)
    b = est.relative_orientation(s.rays, seeds="random", seed=9, sigma=SIGMA)
    assert np.array_equal(a.q, b.q) and np.array_equal(a.search.path_status, b.search.path_status)
    c = est.relative_orientation(s.rays, seeds="random", seed=10, sigma=SIGMA)
    assert not np.array_equal(a.search.path_status, c.search.path_status) or \
        not np.array_equal(a.best.start_q, c.best.start_q)


def test_no_positive_minimum_is_a_failure_not_an_answer():
    left = random_rays(8, rng=4).left
    res = est.relative_orientation(left, left.copy(), seeds="group", seed=0)  # no parallax
    # Identical rays are a pure rotation (the identity): formerly "no positive minimum"
    # (status -1/-2) without a rotation, now status -5 with the rotation and no baseline.
    assert not res.success and res.status == -5
    assert res.best is None and res.b is None and res.E is None
    assert quat.angle_between(res.q, [1.0, 0.0, 0.0, 0.0]) <= 16 * EPS  # eigenvector, gap ~ n
    assert res.leave_one_out is None
    assert "EstimateResult" in str(res)
    json.dumps(res.to_dict())


def test_bad_input_raises_value_error_naming_the_argument():
    s = synthetic_scene(10, rng=26)
    L, R = s.rays.left, s.rays.right
    with pytest.raises(ValueError, match="at least 5 ray pairs, got 4"):
        est.relative_orientation(L[:4], R[:4])
    bad = L.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="left contains NaN"):
        est.relative_orientation(bad, R)
    with pytest.raises(ValueError, match="right must have shape"):
        est.relative_orientation(L, R[:, :2])
    with pytest.raises(ValueError, match="same number"):
        est.relative_orientation(L, R[:8])
    with pytest.raises(ValueError, match="right is required"):
        est.relative_orientation(L)
    with pytest.raises(ValueError, match="right must be omitted"):
        est.relative_orientation(s.rays, R)
    with pytest.raises(ValueError, match="seeds"):
        est.relative_orientation(s.rays, seeds="genetic")
    with pytest.raises(ValueError, match="n_subsets"):
        est.relative_orientation(s.rays, n_subsets=0)
    with pytest.raises(ValueError, match="n_random"):
        est.relative_orientation(s.rays, seeds="random", n_random=2.5)
    with pytest.raises(ValueError, match="loo_level"):
        est.relative_orientation(s.rays, loo_level=1.5)
    with pytest.raises(ValueError, match="weights"):
        est.relative_orientation(s.rays, weights=np.ones(3))
    with pytest.raises(ValueError, match="sigma"):
        est.relative_orientation(s.rays, sigma=0.0)
    with pytest.raises(ValueError, match="scheme"):
        est.relative_orientation(s.rays, scheme="lm")
    with pytest.raises(ValueError, match="name"):
        est.relative_orientation(s.rays, seeds="group", group="sphere")
