"""Smoke test of the Motorcycle study's five-point part at a tiny size (a few seconds).

The whole study needs SIFT on the image pair (minutes); this runs part 1a, the
five-point solver on random 5-subsets of the exact disparity pairs, in the
study's default mode: it catches a default the solver no longer accepts, and
checks what part 1a reports against the known truth (R = I, b = +x).
"""

import pytest

pytest.importorskip("skimage")

from studies import motorcycle  # noqa: E402


def test_part_five_point_default_mode_finds_the_truth():
    args = motorcycle.parser().parse_args([])
    r = motorcycle.part_five_point(0, 3, 3, 1, args.mode, True)
    assert r["n"] == 3 and len(r["rows"]) == 3
    for row in r["rows"]:
        assert row["ok"], row["message"]
        assert row["n_real"] % 4 == 0
        assert row["truth_real"]          # exact pairs: the truth is among the real solutions
