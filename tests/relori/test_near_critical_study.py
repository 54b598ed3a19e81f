"""Smoke test of studies/near_critical.py at tiny sizes (a few seconds)."""

from studies import near_critical


def test_near_critical_study_smoke(tmp_path):
    r = near_critical.main(["--n", "1", "--sizes", "50", "--noise", "0.5", "--peers-n", "1",
                            "--kinds", "generic,critical planes", "--ro-n", "0", "--no-plot", "--quiet",
                            "--out", str(tmp_path)])
    md = (tmp_path / "near_critical.md").read_text()
    assert "## Successes and the truth" in md and "## False alarms" in md
    assert not (tmp_path / "near_critical.png").exists()
    assert set(r["cells"]) == {"generic/50/0.5", "critical planes/50/0.5"}
    for c in r["cells"].values():
        b, a = c["before"], c["after"]
        # the reach check only ever turns a success into status 4, on the same scene and seed
        assert a["success"] <= b["success"] <= 1 and a["success"] + a["flagged"] <= 1
        assert b["flagged"] == 0 and len(a["times"]) == len(b["times"]) == 1
    assert set(r["false_alarms"]) == {"50/0.0", "50/0.5"}
