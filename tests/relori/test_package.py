"""The package's public names: every one resolves, and the later stages load on first use."""

import subprocess
import sys

import relori


def test_every_public_name_resolves_to_its_module():
    for name in relori.__all__:
        value = getattr(relori, name)
        assert value is not None
        assert name in dir(relori)
    assert relori.relative_orientation.__module__ == "relori.estimate"
    assert relori.estimate_relative_pose is relori.robust.estimate_relative_pose
    try:
        relori.no_such_name
    except AttributeError as e:
        assert "no_such_name" in str(e)
    else:
        raise AssertionError("an unknown name resolved")


def test_a_five_point_solve_does_not_load_the_later_stages():
    code = ("import sys, relori\n"
            "r = relori.solve_five_point(relori.random_rays(5, rng=1), seed=1)\n"
            "later = [m for m in ('relori.iterative', 'relori.estimate', 'relori.robust') if m in sys.modules]\n"
            "from relori import *\n"
            "print(r.status, ','.join(later) or '-', relative_orientation.__module__)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["ok", "-", "relori.estimate"]
