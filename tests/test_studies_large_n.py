"""Smoke test of the large-n study (issue 13, item 7) at tiny sizes.

The study runs end to end in child processes and writes its tables; the
properties asserted are ones a broken estimator would change: every scene is
solved with status 0 near the truth, leave-one-out switches to the downdate
above 200 pairs, the downdate flags the same planted gross error as the exact
re-solves, and two stages land on the one-stage minimum.
"""

from studies import large_n


def test_large_n_smoke(tmp_path):
    r = large_n.main(["--n", "1", "--sizes", "100,250", "--loo-sizes", "20", "--compare-n", "800",
                      "--compare-sample", "200", "--seed", "0", "--no-plot", "--quiet",
                      "--out", str(tmp_path)])
    md = (tmp_path / "large_n.md").read_text()
    assert "| target (issue 13, item 7) | measured (worst of the scenes) | verdict |" in md
    assert [row["n"] for row in r["scaling"]] == [100, 250]
    for row in r["scaling"]:
        assert row["status"] == 0 and row["success"] and row["warnings"] == []
        assert 0 < row["rss_before_kb"] and row["rss_peak_kb"] < 4 * 1024 ** 2   # < 4 GB
        assert row["rot_err"] <= 5 * row["rot_std"]        # ~chi(3): beyond 5 std ~1e-6
    assert [row["loo"] for row in r["scaling"]] == ["exact", "downdate"]
    (loo,) = r["loo"]
    assert loo["exact"]["flagged"] == loo["downdate"]["flagged"] == [3]
    st = r["stages"]
    assert st["sample_size"] == 200 and st["one_success"] and st["two_success"]
    assert st["rot_diff_std"] <= 1e-3 and st["base_diff_std"] <= 1e-3
    assert not (tmp_path / "large_n.png").exists()
