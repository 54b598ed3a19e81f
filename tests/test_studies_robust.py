"""Smoke test of the robust-peers study at tiny sizes (a few seconds).

Asserts what a broken estimator or a broken comparison would change: on
outlier-free scenes relori's errors are small and never gross, every method
of the run is reported in the same cells, and the goal table is written.
"""

from studies import robust_peers


def test_robust_peers_smoke(tmp_path):
    r = robust_peers.main(["--n", "2", "--sizes", "50", "--outliers", "0,0.3", "--ablation-n", "0",
                           "--seed", "0", "--no-plot", "--quiet", "--out", str(tmp_path)])
    md = (tmp_path / "robust_peers.md").read_text()
    assert "## Goal" in md and "## Every cell" in md
    assert not (tmp_path / "robust_peers.png").exists()
    assert r["methods"][0] == "relori"
    for key in ("0.0/50", "0.3/50"):
        cell = r["cells"][key]
        assert set(cell) == set(r["methods"])
        assert cell["relori"]["count"] == 2 and cell["relori"]["gross"] == 0
        assert cell["relori"]["med_rot"] < 2.0 and cell["relori"]["med_t"] < 10.0
    if "poselib" in r["methods"]:
        assert set(r["verdicts"]) == {"0.0/50", "0.3/50"}
        for key in ("0.0/50", "0.3/50"):
            for wins, ties, m, p in r["paired"][key].values():
                assert 0 <= wins <= m and m + ties == 2 and 0 < p <= 1


def test_paired_counts_wins_and_drops_ties():
    a = [(0.1 * k, 1.0, 0.0) for k in range(10)]          # rotation below b's on 9 scenes
    b = [(0.1 * k + (k > 0), 1.0, 0.0) for k in range(10)]
    out = robust_peers.paired(a, b)
    assert out["rot"][:3] == (9, 1, 9)
    assert abs(out["rot"][3] - 2 / 2 ** 9) < 1e-12        # two-sided sign test, all 9 wins
    assert out["t"] == (0, 10, 0, 1.0)                      # all ties: no evidence either way


def test_scene_generator_is_seeded():
    from studies._common import child_seed
    a = robust_peers.scene(30, 0.5, child_seed(0, 1, 2))
    b = robust_peers.scene(30, 0.5, child_seed(0, 1, 2))
    assert (a[2] == b[2]).all() and (a[3] == b[3]).all() and len(a[3]) == 15
    # the outliers replaced the right pixels, inside the image
    assert ((a[2][a[3]] >= 0) & (a[2][a[3]] <= [640, 480])).all()
