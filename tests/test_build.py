"""The compiled core is the one the install built, and the test run sees it.

pytest puts the repository root on ``sys.path``, so ``homotopy`` is imported
from the source tree; the extension must still resolve to the build of the
editable install (scikit-build-core's redirecting finder), and the doctests
must run.
"""

import importlib.machinery
import pathlib

import homotopy._core_ext as ext
import homotopy.tracker as tracker


def test_the_tracker_uses_the_built_extension():
    assert tracker._core_ext is ext
    assert ext.__file__.endswith(tuple(importlib.machinery.EXTENSION_SUFFIXES))
    assert {"track", "refine", "coincidences", "aligned_basis", "Program", "Settings"} <= set(dir(ext))


def test_doctests_are_part_of_the_test_run():
    cfg = (pathlib.Path(__file__).parents[1] / "pyproject.toml").read_text()
    assert "--doctest-modules" in cfg and '"homotopy"' in cfg and '"relori"' in cfg
