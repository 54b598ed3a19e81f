"""Smoke tests of the path-jumping and performance studies at tiny sizes (< 30 s together).

The numbers asserted are the ones a broken solver or a broken comparison
would change: the reference finds all 20 solutions, DEFAULT + repair misses
none and is never silently wrong, repair costs no fewer tracker steps than the
first pass alone, and the peers (when installed) return our real essential
matrices.
"""

import numpy as np
import pytest

from studies import path_jumping, performance

HEADER = "| quantity | claimed / target | measured | 95% interval | verdict |"


def _common_args(tmp_path):
    return ["--seed", "0", "--workers", "1", "--no-plot", "--quiet", "--out", str(tmp_path)]


def test_path_jumping_smoke(tmp_path):
    r = path_jumping.main(["--n", "2", "--chunk", "2", "--settings", "DEFAULT,loosest"]
                          + _common_args(tmp_path))
    md = (tmp_path / "path_jumping.md").read_text()
    assert HEADER in md and "## Tracker sweep" in md
    assert r["n"] == 2 and r["settings"] == ["DEFAULT", "loosest"]
    assert r["ref_distinct"] == [20, 20]
    assert r["short_rep"]["DEFAULT"] == r["miss_rep"]["DEFAULT"] == 0
    assert all(v == 0 for v in r["silent_rep"].values())
    assert all(v == 0 for v in r["silent_norep"].values())
    for k in r["settings"]:
        assert r["steps_rep"][k] >= r["steps_norep"][k] > 0
        assert r["cpu_rep"][k] > 0 and r["cpu_norep"][k] > 0
    assert not (tmp_path / "path_jumping.png").exists()


def test_path_jumping_helpers():
    from relori import solve_five_point
    L, R = path_jumping.instance(0, 0)
    res = solve_five_point(L, R, seed=1)
    M, is_real = path_jumping.canonical_solutions(res)
    assert M.shape == (20, 16) and path_jumping.n_distinct(M) == 20
    assert path_jumping.n_found(M, M[::-1]).all()
    assert path_jumping.n_distinct(np.concatenate([M, M[:3]])) == 20
    assert path_jumping.n_found(M, M[:5]).sum() == 5
    assert set(path_jumping.KEYS) >= {"DEFAULT", "CONSERVATIVE", "FAST", "loosest"}
    assert path_jumping.marked_paths(res, "parameter") == 0 and res.n_steps > 0
    # the first-pass run re-tracks the suspected paths for one step (which marks them)
    assert path_jumping.first_pass_only(path_jumping.DEFAULT).retrack.max_steps == 1
    assert path_jumping.describe(path_jumping.DEFAULT) == "as DEFAULT"
    assert "predictor euler" in dict((s["key"], s["label"]) for s in path_jumping.SETTINGS)["euler"]


def test_performance_smoke(tmp_path):
    r = performance.main(["--n", "3", "--chunk", "3", "--n-single", "2", "--batch", "2", "--reps", "1",
                          "--fresh", "1"] + _common_args(tmp_path))
    md = (tmp_path / "performance.md").read_text()
    assert HEADER in md and "## Agreement of the real essential matrices" in md
    assert r["ours_truth"] == r["n_agree"] == 3
    assert all(v == 2 for v in r["single_ok"].values()) and all(v == 2 for v in r["batch_ok"].values())
    ours = {m + s for m in ("parameter", "symmetric", "linear_product") for s in ("", "_t1")}
    assert set(r["single_ok"]) == set(r["batch_ok"]) == ours
    assert ours | {"refine", "global_search"} <= set(r["single_median"])
    assert all(0 < v < 10 for v in r["single_median"].values())
    assert all(r["single_median"][k] <= r["single_p90"][k] for k in r["single_median"])
    assert "<= 500.0 µs on 2 cores" in md and "<= 800.0 µs on 2 cores" in md
    assert 0 < r["fresh_median"] < 60 and "a fresh process: `import relori` plus the first solve" in md
    assert all(v == 0 for kind in r["missed"].values() for v in kind.values())
    if "opencv" in r["peers"]:
        a = r["agreement"]["scene"]["cv_ransac"]
        assert a["truth"] == 3 and a["theirs_in_ours"] == a["n_theirs"] > 0
    else:
        assert "not installed" in md.lower() or "skipped" in md
    if "poselib" in r["peers"]:
        assert r["agreement"]["scene"]["pl_essential"]["truth"] >= 2
        assert r["poselib_ratio"] > 0 and "<= 40x" in md


def test_performance_conventions():
    """The true E of a scene solves each convention mapping and is among our real solutions."""
    from relori import solve_five_point
    L, R, scene = performance.scene_instance(0, 4, 0)
    Et = performance.true_essential(scene)
    assert performance.solution_residual(Et[None], L, R)[0] < 1e-12
    for mode in performance.MODES:
        for threads in (None, 1):
            res = solve_five_point(L, R, seed=0, mode=mode, threads=threads)
            assert performance.e_distance(Et[None], performance.ours_real_E(res)).min() < 1e-9
    avail = performance.peers()
    if "poselib" in avail:
        Rs, ts = performance._pl_poses(avail["poselib"][0], L, R)
        assert len(Rs) and min(np.linalg.norm(Ri - scene.R) for Ri in Rs) < 1e-6
        t = ts / np.linalg.norm(ts, axis=1, keepdims=True)
        assert min(np.linalg.norm(ti + scene.b / np.linalg.norm(scene.b)) for ti in t) < 1e-6
    if "opencv" in avail:
        cv2 = avail["opencv"][0]
        Ec = performance._cv_essentials(cv2, L, R, cv2.RANSAC)
        assert performance.e_distance(Et[None], Ec).min() < 1e-6


def test_peers_missing_are_skipped(monkeypatch, tmp_path):
    monkeypatch.setattr(performance, "peers", lambda: {})
    r = performance.main(["--n", "1", "--chunk", "1", "--n-single", "1", "--batch", "1", "--reps", "1"]
                         + _common_args(tmp_path))
    md = (tmp_path / "performance.md").read_text()
    assert r["peers"] == [] and "not installed" in md
    assert all(m not in r["single_median"] for m in ("cv_ransac", "pl_essential"))
    assert r["poselib_ratio"] is None and "not judged (skipped)" in md and r["missed"] == {"scene": {}, "random": {}}
