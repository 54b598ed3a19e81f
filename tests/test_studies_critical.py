"""Smoke test of studies.critical_surfaces: runs end to end at tiny sizes and writes its table.

The numbers asserted are the paper's claims that a broken generator, error
function or normal matrix would change: the error along the critical
direction grows as the fourth power on the surface and as the square off
it, the condition number grows as the inverse square of the distance, and
the U-shaped valley is worst at width = height.
"""

import numpy as np

from studies import critical_surfaces

HEADER = "| quantity | claimed / target | measured | 95% interval | verdict |"


def test_critical_surfaces_smoke(tmp_path):
    r = critical_surfaces.main(["--n", "2", "--points", "20", "--n5", "1", "--n5-exact", "0",
                                "--offsets5", "0.01", "--seed", "0", "--workers", "1", "--no-plot",
                                "--quiet", "--out", str(tmp_path)])
    md = (tmp_path / "critical_surfaces.md").read_text()
    assert HEADER in md and "## Findings for the library" in md
    assert not (tmp_path / "critical_surfaces.png").exists()
    for form, p in r["p_critical"].items():
        assert len(p) == 2 and np.all(np.abs(np.array(p) - 4) < 0.1), (form, p)
    for kind, p in r["p_random"].items():
        assert np.all(np.abs(np.array(p) - 2) < 0.1), (kind, p)
    assert "generic" in r["p_random"]
    assert abs(np.median(sum(r["cond_slopes"].values(), [])) + 2) < 0.1
    assert r["nullity"]["intersecting_planes"] == [2, 2]
    assert all(v == [1, 1] for k, v in r["nullity"].items() if k != "intersecting_planes")
    assert r["valley_peak"] == 1.0
    assert len(r["five"]) == 7 and all(f["found"] for f in r["five"])
    assert "confirmed (all 2 within 4.0 ± 0.1)" in md
    assert "triple for the circular cylinder and the valley" in md


def test_tasks_are_deterministic():
    a = critical_surfaces.scene_task(3, 1, 0, 12, 0.5)
    b = critical_surfaces.scene_task(3, 1, 0, 12, 0.5)
    assert a["p_critical"] == b["p_critical"] and a["sweep"][1e-4] == b["sweep"][1e-4]
    f1 = critical_surfaces.five_task(3, 0, 1, 1e-2, 0)
    f2 = critical_surfaces.five_task(3, 0, 1, 1e-2, 0)
    assert {k: v for k, v in f1.items() if k != "time"} == {k: v for k, v in f2.items() if k != "time"}


def test_critical_five_point_instance_returns_the_multiple_root(monkeypatch):
    # five points exactly on an elliptic cone (scene 1 of part (c)): the true root is a double
    # root; its paths' Cauchy estimates from t = 1e-4 agree on a point that is not a root (a
    # cycle of winding number 3 closes around a branch point near t = 0 as well), so the
    # endgame runs again from deeper inside, where the cycle has winding number 2 and the limit
    # is the root.  The answer stays flagged.
    import importlib

    solve_module = importlib.import_module("homotopy.solve")
    deeper = solve_module._deeper_endgames
    used = []

    def spy(*a, **kw):
        got, steps, where = deeper(*a, **kw)
        used.append(int(got.sum()))
        return got, steps, where

    monkeypatch.setattr(solve_module, "_deeper_endgames", spy)
    k = critical_surfaces.KINDS.index("elliptic_cone")
    r = critical_surfaces.five_task(0, k, 0, 0.0, 1)
    assert r["status"] == "degenerate" and r["n_failed"] == 0 and r["n_singular"] >= 2
    assert r["found"] and r["singular"]
    # the root to the accuracy a double root allows in double precision (about sqrt(eps))
    assert r["dist"] <= 64 * np.sqrt(np.finfo(float).eps)
    assert sum(used) >= 2          # the two paths of the double root got their verdict from deeper inside


def test_a_whole_cycle_settles_a_multiple_root_without_fresh_gammas(monkeypatch):
    # five points exactly on a hyperboloid (scene 0 of part (c)): the true root is a double root.
    # After the re-tracking with the tighter tracker both paths of its cycle end there with
    # winding number 2, which settles it: no fresh-gamma round runs (2 pipeline passes, not 4),
    # and the answer is the same: flagged, the double root returned, no failed path.
    import importlib

    solve_module = importlib.import_module("homotopy.solve")
    passes = []
    pipeline = solve_module._pipeline

    def spy(*a, **kw):
        passes.append(1)
        return pipeline(*a, **kw)

    monkeypatch.setattr(solve_module, "_pipeline", spy)
    k = critical_surfaces.KINDS.index("hyperboloid")
    r = critical_surfaces.five_task(0, k, 0, 0.0, 0)
    assert r["status"] == "degenerate" and r["n_failed"] == 0 and r["found"] and r["singular"]
    assert r["dist"] <= 64 * np.sqrt(np.finfo(float).eps)
    assert len(passes) == 2


def test_whole_cycles_need_every_path_of_the_cycle():
    from homotopy.solve import _FAILED, _SINGULAR, _SUCCESS, _whole_cycles

    groups = ((0, 1),)
    a, b = np.array([1.0, 2.0]), np.array([1.0, 2.0 + 1e-3])      # b: a distinct point nearby
    def out(points, windings, status):
        x = np.array([points], dtype=np.complex128)
        x /= np.linalg.norm(x, axis=-1, keepdims=True)
        return dict(x=x, winding=np.array([windings]), status=np.array([status]))
    inst, redo = np.array([0]), np.ones((1, 3), dtype=bool)
    S = _SINGULAR
    # two ends of winding 2 at one point: the whole cycle; the third, alone, is not
    got = _whole_cycles(out([a, a, b], [2, 2, 2], [S, S, S]), inst, redo, groups, 1e-8, None)
    assert got.tolist() == [[True, True, False]]
    # the same two ends with different windings: neither cycle is whole
    assert not _whole_cycles(out([a, a, b], [2, 3, 1], [S, S, S]), inst, redo, groups, 1e-8, None).any()
    # a non-singular end at the limit is a member (a multiple root can look regular in double
    # precision), as homotopy.cycles counts them; a path without a verdict is not
    got = _whole_cycles(out([a, a, b], [2, 2, 1], [S, _SUCCESS, S]), inst, redo, groups, 1e-8, None)
    assert got.tolist() == [[True, False, False]]
    got = _whole_cycles(out([a, a, b], [2, 2, 1], [S, _FAILED, S]), inst, redo, groups, 1e-8, None)
    assert not got.any()
    # an image under the symmetry completes the cycle of a path that is alone among the tracked
    swap = lambda X: X[..., ::-1]
    c = np.array([2.0, 1.0])                                      # the swap of a
    got = _whole_cycles(out([a, c, b], [2, 1, 1], [S, _FAILED, _SUCCESS]), inst, redo, groups, 1e-8, swap)
    assert got.tolist() == [[False, False, False]]                 # c failed: a is alone
    got = _whole_cycles(out([a, c, b], [2, 2, 1], [S, S, _SUCCESS]), inst, redo, groups, 1e-8, swap)
    assert got.tolist() == [[True, True, False]]                  # a with the image of c (= a)


def test_critical_instance_whose_double_root_needs_double_double_loops():
    # intersecting planes, scene 1 of part (c): the deep loops around its double root stall in
    # double precision (MIN_STEP_SIZE from r ~ 1e-8); the re-tracking pass tracks them again in
    # double-double and the endgame converges to the true relative pose, 5e-12 away
    from studies.critical_surfaces import KINDS, SAME_ROOT, five_task
    o = five_task(0, KINDS.index("intersecting_planes"), 0, 0.0, 1)
    assert o["status"] == "degenerate"
    assert o["n_failed"] == 0
    assert o["found"] and o["singular"] and o["dist"] < SAME_ROOT
