"""Tests of the relori command line."""

import json

import numpy as np
import pytest

from relori.cli import load_ray_pairs, main
from relori.rays import synthetic_scene


def test_demo_finds_the_truth(capsys):
    assert main(["demo", "--seed", "2"]) == 0
    out = capsys.readouterr().out
    assert "The ground truth is solution" in out and "paths tracked" in out


def test_fivepoint_random_json(capsys):
    assert main(["fivepoint", "--random", "--rays", "--seed", "4", "--json", "--mode", "symmetric"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["n_finite"] == 20 and d["mode"] == "symmetric" and d["n_real"] % 4 == 0


def test_fivepoint_from_json_and_csv_files(tmp_path, capsys):
    s = synthetic_scene(5, rng=5)
    pj = tmp_path / "pairs.json"
    pj.write_text(json.dumps({"left": s.rays.left.tolist(), "right": s.rays.right.tolist()}))
    assert main(["fivepoint", str(pj), "--json"]) == 0
    a = json.loads(capsys.readouterr().out)
    pc = tmp_path / "pairs.csv"
    pc.write_text("lx,ly,lz,rx,ry,rz\n" + "\n".join(
        ",".join(repr(float(v)) for v in np.concatenate([l, r])) for l, r in zip(s.rays.left, s.rays.right)))
    assert main(["fivepoint", str(pc), "--json"]) == 0
    b = json.loads(capsys.readouterr().out)
    assert a["n_real"] == b["n_real"] and a["n_positive"] == b["n_positive"] >= 1


def test_pixels_with_intrinsics(tmp_path):
    s = synthetic_scene(5, rng=6)
    K = s.K
    pj = tmp_path / "px.json"
    pj.write_text(json.dumps({"left_px": s.left_px.tolist(), "right_px": s.right_px.tolist(),
                              "K_left": K.tolist()}))
    rays = load_ray_pairs(str(pj))
    assert np.allclose(rays.left, s.rays.left, atol=1e-9)
    pc = tmp_path / "px.csv"
    pc.write_text("\n".join(",".join(repr(float(v)) for v in np.concatenate([a, b]))
                            for a, b in zip(s.left_px, s.right_px)))
    spec = ",".join(repr(float(v)) for v in (K[0, 0], K[1, 1], K[0, 2], K[1, 2]))
    rays2 = load_ray_pairs(str(pc), K=np.array(K))
    assert np.allclose(rays2.right, s.rays.right, atol=1e-9)
    assert main(["fivepoint", str(pc), "--K", spec]) == 0


@pytest.mark.parametrize("content, message", [
    ('{"left": [[0, 0, 1]], "right": [[0, 0, 1]]}', "exactly 5"),
    ('{"left": [[0, 0, 1]]}', "needs keys"),
    ("not json {", "JSON"),
    ("1,2,3\n4,5,6\n", "6 columns"),
    ("1,2,3,4\n", "--K"),
])
def test_bad_files_exit_2_with_one_line(tmp_path, capsys, content, message):
    p = tmp_path / ("bad.json" if content.lstrip().startswith(("{", "not")) else "bad.csv")
    p.write_text(content)
    assert main(["fivepoint", str(p)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("relori: error:") and message in err and "\n" not in err


def test_missing_file_and_no_input(capsys):
    assert main(["fivepoint", "does-not-exist.csv"]) == 2
    assert main(["fivepoint"]) == 2
    assert "FILE or --random" in capsys.readouterr().err


def test_solve_command_least_squares(tmp_path, capsys):
    s = synthetic_scene(20, rng=7)
    pj = tmp_path / "pairs.json"
    pj.write_text(json.dumps({"left": s.rays.left.tolist(), "right": s.rays.right.tolist()}))
    assert main(["solve", str(pj), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    b = np.asarray(d["best"]["b"], dtype=float)
    assert np.linalg.norm(b / np.linalg.norm(b) - s.b / np.linalg.norm(s.b)) < 1e-6
    assert main(["solve", "--random", "--n", "12", "--seed", "3"]) == 0
    assert "positive global minimum" in capsys.readouterr().out
    p4 = tmp_path / "four.json"
    p4.write_text(json.dumps({"left": s.rays.left[:4].tolist(), "right": s.rays.right[:4].tolist()}))
    assert main(["solve", str(p4)]) == 2


# ---------------------------------------------------------------------------
# issue 13 item 8: strict JSON, robust input, one-line errors, quiet broken pipes

import io
import math
import os
import subprocess
import sys

from relori import cli
from relori.estimate import relative_orientation
from relori.rays import RayPairs


def _strict_loads(text):
    """json.loads that refuses NaN and Infinity (RFC 8259 JSON only)."""
    def refuse(token):
        raise AssertionError(f"non-strict JSON constant {token}")
    return json.loads(text, parse_constant=refuse)


def _one_error_line(capsys, *needles):
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("relori: error: "), err
    assert "Traceback" not in err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


def test_strict_converts_nonfinite_and_numpy():
    obj = {"a": np.float64("nan"), 3: (np.inf, -math.inf, 1.5), "arr": np.array([[1.0, np.nan]]),
           "i": np.int64(7), "b": np.bool_(True), "z": 2 - 1j, "zarr": np.array([np.inf * 1j]),
           "none": None, "s": "x"}
    out = cli._strict(obj)
    assert out == {"a": None, "3": [None, None, 1.5], "arr": [[1.0, None]], "i": 7, "b": True,
                   "z": [2.0, -1.0], "zarr": [[None, None]], "none": None, "s": "x"}
    assert type(out["i"]) is int and type(out["b"]) is bool
    json.dumps(out, allow_nan=False)        # raises if anything non-finite survived


def test_solve_json_is_strict_with_null_for_nan(capsys):
    # Without sigma the chi-square is not tested: the library reports NaN, the JSON null.
    s = synthetic_scene(8, rng=11, noise_px=0.5)
    ref = relative_orientation(s.rays.left, s.rays.right, seed=11)
    assert not math.isfinite(ref.best.chi2)
    assert main(["solve", "--random", "--n", "8", "--seed", "11", "--json"]) == 0
    text = capsys.readouterr().out
    assert "NaN" not in text and "Infinity" not in text
    d = _strict_loads(text)
    assert d["best"]["chi2"] is None and d["success"] is True


def test_demo_and_fivepoint_json_are_strict(capsys):
    assert main(["demo", "--seed", "1", "--json"]) == 0
    d = _strict_loads(capsys.readouterr().out)
    assert d["truth_index"] and all(type(i) is int for i in d["truth_index"])
    assert main(["fivepoint", "--random", "--seed", "1", "--json"]) == 0
    assert _strict_loads(capsys.readouterr().out)["n_finite"] >= 1


def _scene_rows(n=6, seed=12):
    s = synthetic_scene(n, rng=seed)
    return s.rays, [[repr(float(v)) for v in np.concatenate([l, r])] for l, r in zip(s.rays.left, s.rays.right)]


@pytest.mark.parametrize("delim, trailing", [
    (",", ","), (", ", ", "), (";", ";"), ("\t", "\t"), (" ", " "), ("   ", ""), (" \t ", ""),
])
def test_csv_delimiters_trailing_blank_lines_comments(tmp_path, delim, trailing):
    rays, rows = _scene_rows()
    body = [delim.join(r) + trailing for r in rows]
    body.insert(2, "")
    body.insert(3, "   # a comment line")
    body[4] += "   # a comment after the numbers"
    p = tmp_path / "rays.txt"
    p.write_bytes(("# rays of a synthetic scene\n\n" + "\r\n".join(body) + "\n\n").encode())
    got = load_ray_pairs(str(p))
    want = RayPairs(rays.left, rays.right)
    assert np.array_equal(got.left, want.left) and np.array_equal(got.right, want.right)


def test_csv_decimal_comma_with_semicolons_is_an_error_naming_the_line(tmp_path, capsys):
    p = tmp_path / "eu.csv"
    p.write_text("1,5;2;3;4;5;6\n" * 5)
    assert main(["fivepoint", str(p)]) == 2
    _one_error_line(capsys, "line 1", "'1,5'", "';'")


def test_header_only_when_non_numeric_and_reported(tmp_path, capsys):
    rays, rows = _scene_rows(5)
    data = "\n".join(",".join(r) for r in rows) + "\n"
    p = tmp_path / "h.csv"
    p.write_text("# comment\nlx, ly, lz, rx, ry, rz\n" + data)
    assert main(["fivepoint", str(p), "--json"]) == 0
    cap = capsys.readouterr()
    assert cap.err.strip() == "relori: header: 'lx, ly, lz, rx, ry, rz' (line 2) skipped"
    with_header = _strict_loads(cap.out)
    p.write_text(data)
    assert main(["fivepoint", str(p), "--json"]) == 0
    cap = capsys.readouterr()
    assert cap.err == "" and _strict_loads(cap.out)["n_real"] == with_header["n_real"]
    # A first row with a number in it is data, not a header: an error, not silently dropped.
    p.write_text("a," + ",".join(rows[0][1:]) + "\n" + data)
    assert main(["fivepoint", str(p)]) == 2
    _one_error_line(capsys, "line 1", "'a'")
    # A non-numeric row after data names its line.
    lines = data.splitlines()
    p.write_text("\n".join(lines[:3] + ["x,y,z,u,v,w"] + lines[3:]) + "\n")
    assert main(["fivepoint", str(p)]) == 2
    _one_error_line(capsys, "line 4", "'x'")
    # A second header line is not accepted either.
    p.write_text("lx,ly,lz,rx,ry,rz\nleft,,,right,,\n" + data)
    assert main(["fivepoint", str(p)]) == 2
    _one_error_line(capsys, "line 2")
    p.write_text("lx ly lz rx ry rz\n")
    assert main(["fivepoint", str(p)]) == 2
    _one_error_line(capsys, "no data rows", "only a header on line 1")


def test_csv_column_count_and_values_errors(tmp_path, capsys):
    _, rows = _scene_rows(5)
    lines = [",".join(r) for r in rows]
    p = tmp_path / "c.csv"
    for bad, needles in [
        (lines[:2] + [",".join(rows[2][:5])] + lines[3:], ("line 3", "5 columns", "6 on line 1")),
        (lines[:1] + [lines[1].replace(",", ",,", 1)] + lines[2:], ("line 2", "field 2 is empty")),
        (lines[:4] + [lines[4].replace(rows[4][0], "nan")], ("line 5", "non-finite")),
        (lines[:4] + [lines[4].replace(rows[4][0], "1_0")], ("line 5", "'1_0'")),
        ([",".join(r[:3]) for r in rows], ("6 columns",)),
    ]:
        p.write_text("\n".join(bad) + "\n")
        assert main(["solve", str(p)]) == 2
        _one_error_line(capsys, *needles)


def test_deep_and_non_strict_json_inputs(tmp_path, capsys):
    p = tmp_path / "in.json"
    p.write_text('{"left": ' + "[" * 100_000 + "]" * 100_000 + ', "right": []}')
    assert main(["solve", str(p)]) == 2
    _one_error_line(capsys, "100001 deep", f"at most {cli.MAX_JSON_DEPTH}")
    # Brackets inside strings do not count; the string is then refused as not numbers.
    p.write_text(json.dumps({"left": "[" * 100, "right": [[0, 0, 1]] * 5}))
    assert main(["solve", str(p)]) == 2
    _one_error_line(capsys, "'left'", "array of numbers")
    s = synthetic_scene(5, rng=13)
    good = {"left": s.rays.left.tolist(), "right": s.rays.right.tolist()}
    for change, needles in [
        (lambda d: d["left"][0].__setitem__(0, float("nan")), ("not strict JSON", "NaN")),
        (lambda d: d["left"][0].__setitem__(0, "0.1"), ("'left'", "array of numbers")),
        (lambda d: d["right"][1].__setitem__(2, True), ("'right'", "array of numbers")),
        (lambda d: d["right"][1].append(1.0), ("'right'", "rectangular")),
        (lambda d: d["left"][0].__setitem__(0, 10 ** 400), ("'left'",)),
    ]:
        d = json.loads(json.dumps(good))
        change(d)
        p.write_text(json.dumps(d))
        assert main(["fivepoint", str(p)]) == 2
        _one_error_line(capsys, *needles)
    d = json.loads(json.dumps(good))
    d["left"][0][0] = 12345.5
    p.write_text(json.dumps(d).replace("12345.5", "1e999"))    # json reads 1e999 as inf
    assert main(["fivepoint", str(p)]) == 2
    _one_error_line(capsys, "'left'", "out of the double range")
    p.write_text("[1, 2]")
    assert main(["fivepoint", str(p)]) == 2
    _one_error_line(capsys, "must be an object")


def test_pixel_json_takes_K_from_the_command_line(tmp_path, capsys):
    s = synthetic_scene(5, rng=14)
    K = s.K
    p = tmp_path / "px.json"
    p.write_text(json.dumps({"left_px": s.left_px.tolist(), "right_px": s.right_px.tolist()}))
    assert main(["fivepoint", str(p)]) == 2
    _one_error_line(capsys, "K_left", "--K")
    spec = ",".join(repr(float(v)) for v in (K[0, 0], K[1, 1], K[0, 2], K[1, 2]))
    assert main(["fivepoint", str(p), "--K", spec, "--json"]) == 0
    assert _strict_loads(capsys.readouterr().out)["n_positive"] >= 1


def test_standard_input(monkeypatch, capsys):
    rays, rows = _scene_rows(5)
    monkeypatch.setattr(sys, "stdin", io.StringIO("\n".join(" ".join(r) for r in rows)))
    assert main(["fivepoint", "-", "--json"]) == 0
    assert _strict_loads(capsys.readouterr().out)["n_positive"] >= 1


def test_leave_one_out_option(capsys):
    args = ["solve", "--random", "--n", "8", "--seed", "15", "--json"]
    outs = {}
    for choice in ("auto", "on", "off"):
        assert main(args + ["--leave-one-out", choice]) == 0
        outs[choice] = _strict_loads(capsys.readouterr().out)
    assert outs["off"]["leave_one_out"] is None
    assert outs["on"]["leave_one_out"] is not None and outs["auto"]["leave_one_out"] == outs["on"]["leave_one_out"]
    assert outs["off"]["best"]["q"] == outs["on"]["best"]["q"]
    s = synthetic_scene(8, rng=15, noise_px=0.5)
    ref = relative_orientation(s.rays.left, s.rays.right, seed=15, leave_one_out=True)
    assert outs["on"]["leave_one_out"] == _strict_loads(json.dumps(cli._strict(ref.leave_one_out.to_dict())))
    assert main(["solve", "--random", "--n", "6", "--leave-one-out", "on"]) == 2
    _one_error_line(capsys, "--leave-one-out on", "at least 7", "got 6")


@pytest.mark.parametrize("argv, needles", [
    ([], ("required",)),
    (["frobnicate"], ("invalid choice",)),
    (["solve", "--random", "--bogus"], ("unrecognized", "--bogus")),
    (["solve", "--random", "--n", "x"], ("--n", "'x'")),
    (["solve", "--random", "--leave-one-out", "maybe"], ("--leave-one-out", "maybe")),
    (["solve"], ("FILE or --random",)),
    (["solve", "no-such-file.csv"], ("cannot read", "no-such-file.csv")),
    (["solve", "x.csv", "--random"], ("not both",)),
    (["solve", "x.csv", "--n", "9"], ("--n needs --random",)),
    (["fivepoint", "x.csv", "--rays"], ("--rays needs --random",)),
    (["fivepoint", "--random", "--K", "1,1,0,0"], ("--K",)),
    (["solve", "--random", "--n", "4"], ("at least 5",)),
    (["solve", "--random", "--seed", "-1"], ("non-negative",)),
    (["solve", "--random", "--sigma", "-1"], ("sigma",)),
    (["fivepoint", "--random", "--digits", "3"], ("digits",)),
    (["demo", "--seed", "-2"], ("non-negative",)),
])
def test_every_failure_is_one_line_and_exit_2(argv, needles, capsys):
    assert main(argv) == 2
    _one_error_line(capsys, *needles)


def test_bad_intrinsics_and_non_utf8(tmp_path, capsys):
    _, rows = _scene_rows(5)
    p = tmp_path / "px.csv"
    p.write_text("\n".join(",".join(r[:4]) for r in rows))
    for spec in ("1,2,3", "1,2,3,x", "800,800,320"):
        assert main(["fivepoint", str(p), "--K", spec]) == 2
        _one_error_line(capsys, "--K must be 'fx,fy,cx,cy'")
    p.write_bytes(b"\xff\xfe\x00garbage")
    assert main(["fivepoint", str(p)]) == 2
    _one_error_line(capsys, "not UTF-8")


def test_unexpected_errors_are_one_line_too(monkeypatch, capsys):
    def boom(args):
        raise TypeError("something\nbroke")
    monkeypatch.setattr(cli, "_cmd_demo", boom)
    monkeypatch.delenv("RELORI_DEBUG", raising=False)
    assert main(["demo"]) == 2
    _one_error_line(capsys, "internal error", "TypeError: something broke", "RELORI_DEBUG")
    monkeypatch.setenv("RELORI_DEBUG", "1")
    with pytest.raises(TypeError):
        main(["demo"])

    def oom(args):
        raise MemoryError("Unable to allocate 30 GiB")
    monkeypatch.setattr(cli, "_cmd_demo", oom)
    assert main(["demo"]) == 2
    _one_error_line(capsys, "out of memory", "30 GiB")


@pytest.mark.parametrize("argv", [["demo"], ["solve", "--random", "--n", "8", "--json"]])
def test_broken_pipe_is_quiet(argv):
    # The read end is closed before the command starts: its first write fails with EPIPE.
    r, w = os.pipe()
    os.close(r)
    code = f"import sys; from relori.cli import main; sys.exit(main({argv!r}))"
    try:
        proc = subprocess.run([sys.executable, "-c", code], stdout=w, stderr=subprocess.PIPE,
                              timeout=120)
    finally:
        os.close(w)
    err = proc.stderr.decode()
    assert proc.returncode == 141 and "Traceback" not in err and "Exception ignored" not in err
    assert err == ""


def test_intrinsics_with_ray_input_are_refused(tmp_path, capsys):
    _, rows = _scene_rows(5)
    p = tmp_path / "rays.csv"
    p.write_text("\n".join(",".join(r) for r in rows))
    assert main(["fivepoint", str(p), "--K", "800,800,320,240"]) == 2
    _one_error_line(capsys, "holds rays, not pixels")


def test_help_documents_strict_json_and_exit_status(capsys):
    for argv in (["--help"], ["solve", "--help"]):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 0
        out = " ".join(capsys.readouterr().out.split())
        assert "NaN and +-Infinity are written as null" in out and "141" in out
    assert "null" in cli.__doc__ and "141" in cli.__doc__


def test_interrupt_is_one_line(monkeypatch, capsys):
    def interrupted(args):
        raise KeyboardInterrupt
    monkeypatch.setattr(cli, "_cmd_demo", interrupted)
    assert main(["demo"]) == 130
    assert capsys.readouterr().err == "relori: interrupted\n"


def test_survey_is_a_subcommand(tmp_path, capsys):
    """`relori survey` is registered (from relori.survey) and fails in one line on bad input,
    before any cluster starts and without writing the output directory."""
    assert main(["survey", "--n", "0", "--out", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "n must be a positive integer" in err
    assert not (tmp_path / "s").exists()
    with pytest.raises(SystemExit) as e:
        main(["--help"])
    assert e.value.code == 0 and "survey" in capsys.readouterr().out


@pytest.mark.parametrize("spec", ["-800,800,320,240", "800,0,320,240", "800,800,nan,240"])
def test_bad_intrinsics_option_is_named(tmp_path, capsys, spec):
    f = tmp_path / "px.csv"
    f.write_text("\n".join("1,2,3,4" for _ in range(5)) + "\n")
    assert main(["fivepoint", str(f), f"--K={spec}"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--K" in err and ("focal length" in err or "finite" in err)


def test_robust_solve_without_sigma_estimates_it(capsys):
    """`relori solve --robust` needs no --sigma: the noise level is estimated (and reported)."""
    assert main(["solve", "--random", "--n", "40", "--robust", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["success"] and 0 < out["sigma_estimated"] < 0.05
    assert "sigma not given: estimated" in out["message"]
