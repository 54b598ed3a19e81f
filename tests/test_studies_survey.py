"""Smoke tests of the survey studies at tiny sizes: survey_scaling, and solution_counts --survey."""

import numpy as np
import pytest

pytest.importorskip("distributed")

from relori.survey import survey  # noqa: E402
from studies import solution_counts, survey_scaling  # noqa: E402


def _common(tmp_path):
    return ["--seed", "0", "--no-plot", "--quiet", "--out", str(tmp_path)]


def test_survey_scaling_smoke(tmp_path):
    r = survey_scaling.main(["--n", "6", "--chunks", "3", "--cluster-workers", "1", "--reps", "1",
                             "--system-reps", "0"] + _common(tmp_path))
    md = (tmp_path / "survey_scaling.md").read_text()
    assert r["same"] is True                 # the survey's histogram equals the plain loop's
    assert set(r["overhead"]) == {3} and np.isfinite(r["overhead"][3][0])
    assert np.isfinite(r["overhead_cpu"][(3, 1)])
    assert "| chunk | run | wall s (median) |" in md and "survey, 1 worker(s)" in md
    assert "(the goal is stated for chunks of 10^4)" in md


def test_survey_scaling_rejects_bad_lists(tmp_path):
    with pytest.raises(SystemExit):
        survey_scaling.main(["--chunks", "0,5"] + _common(tmp_path))


def test_solution_counts_through_the_survey(tmp_path):
    r = solution_counts.main(["--n", "8", "--n-scenes", "4", "--chunk", "4", "--survey", "--workers", "1",
                              "--survey-out", str(tmp_path / "sv")] + _common(tmp_path))
    ref = survey("random-rays", 8, seed=0, chunk_size=4, client="local-process")
    scenes = survey("synthetic-scenes", 4, seed=0, chunk_size=4, client="local-process")
    assert r["n"] == 8 and r["n_scenes"] == 4
    assert r["n_real"] == {v: int(k) for v, k in enumerate(ref.hist_n_real) if k}
    assert r["n_positive_scenes"] == {v: int(k) for v, k in enumerate(scenes.hist_n_positive) if k}
    assert r["gt"] == scenes.n_truth_found == 4            # noise-free scenes: the truth is positive
    assert r["mult4"] == 8 and r["pairs"] == 8
    md = (tmp_path / "solution_counts.md").read_text()
    assert "Run through `relori.survey` (--survey): chunks of 4" in md
    assert (tmp_path / "sv" / "random" / "manifest.json").exists()


def test_median_of_counts():
    from collections import Counter
    for vals in ([1], [0, 2], [1, 1, 2, 5], [0, 0, 3], [2, 3, 3, 4, 9, 9]):
        assert solution_counts._median(Counter(vals)) == int(np.median(vals))
