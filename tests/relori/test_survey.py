"""Surveys on a two-worker LocalCluster: same result as serial, resume, a killed worker, bad input."""

import argparse
import io
import json
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from relori import solve_five_point_batch
from relori.survey import (MAX_COUNT, _n_essential, _survey, add_survey_parser, chunk_instances, connect,
                           load_survey, run_survey_cli, survey)

pytest.importorskip("distributed")

N, CHUNK = 14, 4            # four chunks, the last one short


@pytest.fixture(scope="module")
def client():
    c, cluster = connect(workers=2)
    yield c
    c.close()
    cluster.close()


def _serial(kind, n, seed, chunk):
    """Per-instance counts by a plain loop over the chunks (the survey's seeding, no Dask)."""
    out = []
    for c, lo in enumerate(range(0, n, chunk)):
        L, R, _ = chunk_instances(kind, seed, c, min(chunk, n - lo))
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(10, c)))
        out += solve_five_point_batch(L, R, seed=rng)
    return out


def _same(a, b):
    for h in ("hist_n_real", "hist_n_positive", "hist_n_essential"):
        np.testing.assert_array_equal(getattr(a, h), getattr(b, h))
    assert a.status_counts == b.status_counts and a.n_done == b.n_done
    assert (a.n_pairs, a.n_pos_le_ess, a.n_steps) == (b.n_pairs, b.n_pos_le_ess, b.n_steps)
    np.testing.assert_array_equal(a.failed["index"], b.failed["index"])


def test_same_as_serial_loop(client, tmp_path):
    s = survey("random-rays", N, seed=3, chunk_size=CHUNK, client=client, out=tmp_path)
    ref = _serial("random-rays", N, 3, CHUNK)
    assert s.complete and s.chunks_computed == 4 and s.n_done == N
    for key in ("n_real", "n_positive", "n_essential"):
        want = np.bincount([getattr(r, key) for r in ref], minlength=MAX_COUNT + 1)
        np.testing.assert_array_equal(getattr(s, "hist_" + key), want)
    assert s.status_counts == {st: sum(r.status == st for r in ref) for st in {r.status for r in ref}}
    assert s.n_steps == sum(r.n_steps for r in ref)
    # the chunk files hold the per-instance counts in instance order, readable by numpy alone
    z = np.load(tmp_path / "chunk-000001.npz", allow_pickle=False)
    np.testing.assert_array_equal(z["instance_n_real"], [r.n_real for r in ref[CHUNK:2 * CHUNK]])
    # one process instead of two workers: the same survey
    _same(s, survey("random-rays", N, seed=3, chunk_size=CHUNK, client="local-process"))
    _same(s, load_survey(tmp_path))


def test_n_essential_as_the_result_property():
    L, R, _ = chunk_instances("random-rays", 1, 0, 40)
    res = solve_five_point_batch(L, R)
    got = _n_essential(np.concatenate([r.E[r.is_real].real.reshape(-1, 9) for r in res]),
                       np.array([r.n_real for r in res]))
    np.testing.assert_array_equal(got, [r.n_essential for r in res])
    assert sum(r.n_essential for r in res) > 0


def test_resume_after_a_partial_run(client, tmp_path):
    full = survey("random-rays", N, seed=5, chunk_size=CHUNK, client=client, out=tmp_path)
    for c in (0, 2):
        (tmp_path / f"chunk-{c:06d}.npz").unlink()
    part = load_survey(tmp_path)
    assert (part.chunks_done, part.complete) == (2, False)
    again = survey("random-rays", N, seed=5, chunk_size=CHUNK, client=client, out=tmp_path)
    assert (again.chunks_resumed, again.chunks_computed) == (2, 2)
    _same(again, full)
    # nothing left to do: no task is sent
    done = survey("random-rays", N, seed=5, chunk_size=CHUNK, client=None, out=tmp_path, scheduler="tcp://x:1")
    assert (done.chunks_resumed, done.chunks_computed) == (4, 0)
    # a corrupt chunk file is recomputed, not trusted
    (tmp_path / "chunk-000003.npz").write_bytes(b"not a zip")
    fixed = survey("random-rays", N, seed=5, chunk_size=CHUNK, client=client, out=tmp_path)
    assert fixed.chunks_computed == 1
    _same(fixed, full)
    with pytest.raises(ValueError, match="out: .* another survey"):
        survey("random-rays", N, seed=6, chunk_size=CHUNK, client=client, out=tmp_path)


def test_failed_instances_kept_in_full(client, tmp_path):
    L, R, _ = chunk_instances("random-rays", 0, 0, 6)
    L[1, 1], R[1, 1] = L[1, 0], R[1, 0]             # a repeated ray pair: degenerate
    L[4] = L[4, 0]                                   # five equal left rays: degenerate
    np.savez(tmp_path / "a.npz", left=L[:4], right=R[:4])
    np.savez(tmp_path / "b.npz", left=L[4:], right=R[4:])
    s = survey("files", inputs=[tmp_path / "a.npz", tmp_path / "b.npz"], chunk_size=4, client=client)
    direct = solve_five_point_batch(L, R, seed=np.random.default_rng(np.random.SeedSequence(0, spawn_key=(10, 0))))
    bad = [i for i, r in enumerate(direct) if r.status != "ok"]
    assert bad == [1, 4] and s.n_done == 6
    np.testing.assert_array_equal(s.failed["index"], bad)
    np.testing.assert_array_equal(s.failed["left"], L[bad])
    np.testing.assert_array_equal(s.failed["right"], R[bad])
    assert list(s.failed["message"]) == [direct[i].message for i in bad]
    assert s.status_counts == {"ok": 4, "degenerate": 2}
    assert any(k == "not ok (kept in full)" and v == "2" for k, v in s.summary_rows())


def test_a_killed_worker_loses_nothing(client, tmp_path):
    ref = survey("random-rays", N, seed=7, chunk_size=CHUNK, client="local-process")
    marker = tmp_path / "killed"
    s = _survey((str(marker), 1), "random-rays", N, seed=7, chunk_size=CHUNK, client=client,
                out=tmp_path / "out")
    assert marker.exists()          # a worker process did die in chunk 1
    assert s.complete and s.chunks_computed == 4
    _same(s, ref)
    _same(load_survey(tmp_path / "out"), ref)


def _unused_port():
    with socket.socket() as sk:
        sk.bind(("127.0.0.1", 0))
        return sk.getsockname()[1]


def test_unanswered_scheduler_is_a_clear_error_within_the_timeout():
    t = time.perf_counter()
    with pytest.raises(ConnectionError, match="no Dask scheduler answered at tcp://127.0.0.1:.* within 1.5 s"):
        survey("random-rays", 4, scheduler=f"tcp://127.0.0.1:{_unused_port()}", timeout=1.5)
    assert time.perf_counter() - t < 10


@pytest.mark.parametrize("kw, match", [
    (dict(kind="rays"), "kind must be one of"), (dict(n=0), "n must be"), (dict(n=2.5), "n must be"),
    (dict(chunk_size=0), "chunk_size must be"), (dict(seed=-1), "seed must be"),
    (dict(mode="fast"), "mode must be one of"), (dict(threads=0), "threads must be"),
    (dict(kind="critical-scenes", critical_form="sphere"), "critical_form must be one of"),
    (dict(kind="files", inputs=None), "inputs: kind 'files' needs"),
    (dict(kind="files", inputs=["/nonexistent.npz"]), "inputs: cannot read"),
    (dict(workers=0, client=None), "workers must be"), (dict(timeout=0, client=None), "timeout must be"),
    (dict(scheduler=5, client=None), "scheduler must be")])
def test_bad_arguments(kw, match):
    args = dict(kind="random-rays", n=4, client="local-process")
    args.update(kw)
    with pytest.raises(ValueError, match=match):
        survey(args.pop("kind"), args.pop("n"), **args)


def _parser():
    p = argparse.ArgumentParser(prog="relori")
    add_survey_parser(p.add_subparsers(dest="command", required=True))
    return p


def test_cli_json_and_table(client, tmp_path):
    addr = client.scheduler.address
    args = _parser().parse_args(["survey", "--kind", "random-rays", "--n", "6", "--chunk-size", "3",
                                 "--seed", "2", "--out", str(tmp_path), "--scheduler", addr, "--json"])
    out, err = io.StringIO(), io.StringIO()
    assert args.func(args, stdout=out, stderr=err) == 0
    d = json.loads(out.getvalue(), parse_constant=lambda c: pytest.fail(f"non-strict JSON {c}"))
    ref = survey("random-rays", 6, seed=2, chunk_size=3, client="local-process")
    assert d["hist_n_real"] == ref.hist_n_real.tolist() and d["complete"] and d["n_done"] == 6
    assert "2/2 chunks" in err.getvalue() and "inst/s" in err.getvalue() and "ETA" in err.getvalue()
    # again: resumed from disk, a table on stdout
    args = _parser().parse_args(["survey", "--n", "6", "--chunk-size", "3", "--seed", "2",
                                 "--out", str(tmp_path), "--scheduler", addr, "--no-progress"])
    out, err = io.StringIO(), io.StringIO()
    assert run_survey_cli(args, stdout=out, stderr=err) == 0
    assert "SurveyResult" in out.getvalue() and "(0, 2)" in out.getvalue() and err.getvalue() == ""
    bad = _parser().parse_args(["survey", "--n", "6", "--out", str(tmp_path / "x"), "--no-progress",
                                "--scheduler", f"tcp://127.0.0.1:{_unused_port()}", "--timeout", "1"])
    with pytest.raises(ConnectionError, match="no Dask scheduler answered"):
        run_survey_cli(bad, stdout=io.StringIO(), stderr=io.StringIO())


def test_importable_without_dask_and_the_error_names_the_extra():
    code = ("import sys; sys.modules['distributed'] = None; sys.modules['dask'] = None\n"
            "import relori, homotopy, relori.survey as s, homotopy.distributed\n"
            "r = s.survey('random-rays', 2, chunk_size=2, client='local-process'); assert r.n_done == 2\n"
            "try:\n    s.survey('random-rays', 2)\nexcept ImportError as e:\n    print(e)\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "relori[distributed]" in p.stdout


def test_scene_kinds_check_the_truth():
    s = survey("synthetic-scenes", 3, seed=1, chunk_size=2, client="local-process")
    assert (s.n_truth_checked, s.n_truth_found, s.n_ok) == (3, 3, 3)       # noise-free: the truth is found
    c = survey("critical-scenes", 2, seed=1, chunk_size=2, client="local-process")
    assert c.n_truth_checked == 2 and sum(c.status_counts.values()) == 2
    assert len(c.failed["index"]) == 2 - c.n_ok                            # every non-ok one kept


def test_scheduler_address_and_waiting_for_workers(client, tmp_path):
    addr = client.scheduler.address
    s = survey("random-rays", 4, seed=4, chunk_size=2, scheduler=addr, workers=2, timeout=5)
    _same(s, survey("random-rays", 4, seed=4, chunk_size=2, client="local-process"))
    with pytest.raises(ConnectionError, match="workers: 2 of 3 workers joined"):
        survey("random-rays", 4, chunk_size=2, scheduler=addr, workers=3, timeout=1)
    # files from the command line
    L, R, _ = chunk_instances("random-rays", 4, 0, 2)
    np.savez(tmp_path / "in.npz", left=L, right=R)
    args = _parser().parse_args(["survey", "--kind", "files", "--input", str(tmp_path / "in.npz"),
                                 "--chunk-size", "2", "--seed", "4", "--out", str(tmp_path / "o"),
                                 "--scheduler", addr, "--json", "--no-progress"])
    out = io.StringIO()
    assert run_survey_cli(args, stdout=out, stderr=io.StringIO()) == 0
    d = json.loads(out.getvalue())
    assert d["n_done"] == 2 and d["kind"] == "files"
    assert d["hist_n_real"] == np.bincount([r.n_real for r in _serial("random-rays", 2, 4, 2)],
                                           minlength=MAX_COUNT + 1).tolist()
