"""Argument checks at the public entry points: each refused input is named as the user passed it.

One test (or parametrised set) per defect of a black-box probe: seeds checked in
every mode and named ``seed``/``--seed``; ``real_tol``, ``certify`` and boolean
rays of the five-point solver; ``sigma`` in radians and ``sigma_px`` in pixels;
a bound on ``digits``; unknown options of :func:`estimate_relative_pose`; the
third row of ``K`` and the pixel unit; zero quaternions; the exit status of an
ambiguous ``relori solve``; the CLI help and the survey's summary.
"""

import inspect
import json
import math
import warnings

import numpy as np
import pytest

from relori import quaternion as quat
from relori.cli import main
from relori.estimate import relative_orientation
from relori.fivepoint import MAX_DIGITS, solve_five_point, solve_five_point_batch
from relori.rays import MAX_SIGMA_RADIANS, synthetic_scene
from relori.robust import estimate_relative_pose, robust_orientation

S5 = synthetic_scene(5, rng=1)
S20 = synthetic_scene(20, rng=1, noise_px=0.5)


@pytest.fixture(autouse=True)
def _warnings_are_errors():
    """A RuntimeWarning (e.g. of a division by zero) instead of the ValueError fails the test."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yield


# ----------------------------------------------------------------------------- 8: seeds
@pytest.mark.parametrize("mode", ["parameter", "symmetric", "linear_product"])
@pytest.mark.parametrize("seed, match", [
    ("x", r"^seed must be None, a non-negative int, .* got str 'x'"),
    (-1, r"^seed must be a non-negative int, got -1"),
    (True, r"^seed must be None, a non-negative int"),
    (1.5, r"^seed must be None, a non-negative int"),
])
def test_five_point_seed_is_checked_in_every_mode(mode, seed, match):
    with pytest.raises(ValueError, match=match):
        solve_five_point(S5.rays, seed=seed, mode=mode)
    with pytest.raises(ValueError, match=match):
        solve_five_point_batch(S5.rays.left[None], S5.rays.right[None], seed=seed, mode=mode)


@pytest.mark.parametrize("call", [
    lambda seed: relative_orientation(S20.rays, seed=seed),
    lambda seed: relative_orientation(S20.rays, seed=seed, robust=True, sigma=0.5 / 800),
    lambda seed: robust_orientation(S20.rays.left, S20.rays.right, seed=seed),
    lambda seed: estimate_relative_pose(S20.left_px, S20.right_px, S20.K, seed=seed),
], ids=["relative_orientation", "robust", "robust_orientation", "estimate_relative_pose"])
def test_seed_errors_name_seed(call):
    for bad, match in ((-1, r"^seed must be a non-negative int, got -1"), ("x", r"^seed must be None")):
        with pytest.raises(ValueError, match=match):
            call(bad)


def test_rng_errors_name_rng():
    with pytest.raises(ValueError, match=r"^rng must be a non-negative int, got -1"):
        synthetic_scene(5, rng=-1)
    assert quat.check_seed(np.random.default_rng(0)) is None
    assert quat.check_seed(np.random.SeedSequence(3)) is None


@pytest.mark.parametrize("command", [["demo"], ["fivepoint", "--random"], ["solve", "--random"],
                                     ["survey", "--n", "4", "--out", "never-written"]])
@pytest.mark.parametrize("mode", [[], ["--mode", "symmetric"]])
def test_cli_seed_is_checked_in_every_mode(command, mode, capsys):
    if command[0] == "solve" and mode:
        return                                        # solve has no --mode
    assert main(command + mode + ["--seed", "-1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("relori: error: argument --seed: must be a non-negative integer, got '-1'")
    assert "rng" not in err and len(err.splitlines()) == 1


# ----------------------------------------------------------------------------- 9: real_tol, certify, bool rays
@pytest.mark.parametrize("real_tol", [-1.0, 0.0, float("nan"), float("inf"), 1.0, "1e-8", True, None])
def test_real_tol_must_be_in_the_open_unit_interval(real_tol):
    for solve in (lambda: solve_five_point(S5.rays, real_tol=real_tol),
                  lambda: solve_five_point_batch(S5.rays.left[None], S5.rays.right[None], real_tol=real_tol)):
        with pytest.raises(ValueError, match=r"^real_tol must be a number in \(0, 1\)"):
            solve()


@pytest.mark.parametrize("certify", ["no", 1, 0, None, np.array([True])])
def test_certify_must_be_a_bool(certify):
    for solve in (lambda: solve_five_point(S5.rays, certify=certify),
                  lambda: solve_five_point_batch(S5.rays.left[None], S5.rays.right[None], certify=certify)):
        with pytest.raises(ValueError, match=r"^certify must be True or False"):
            solve()


def test_valid_real_tol_and_numpy_bool_are_accepted():
    res = solve_five_point(S5.rays, seed=0, real_tol=np.float64(1e-6), certify=np.False_)
    assert res.status == "ok" and res.n_real >= 2


def test_boolean_rays_are_refused():
    Lb = np.abs(S5.rays.left) > 0.1
    Rb = np.abs(S5.rays.right) > 0.1
    with pytest.raises(ValueError, match=r"^left must be a real numeric array, got a boolean array"):
        solve_five_point(Lb, S5.rays.right)
    with pytest.raises(ValueError, match=r"^right must be a real numeric array, got a boolean array"):
        solve_five_point(S5.rays.left, Rb)
    with pytest.raises(ValueError, match=r"^left must be a real numeric array, got a boolean array"):
        solve_five_point_batch(Lb[None], Rb[None])


# ----------------------------------------------------------------------------- 10: sigma units
def test_relative_orientation_refuses_a_pixel_sigma_like_robust_orientation():
    for call in (lambda **k: relative_orientation(S20.rays, seed=0, **k),
                 lambda **k: relative_orientation(S20.rays, seed=0, robust=True, **k),
                 lambda **k: robust_orientation(S20.rays.left, S20.rays.right, seed=0, **k)):
        with pytest.raises(ValueError, match=r"^sigma is in radians .* 0.5 > 0.05 .* a pixel value\?"):
            call(sigma=0.5)
        with pytest.raises(ValueError, match=r"^sigma_right is in radians .* 2 > 0.05"):
            call(sigma=1e-3, sigma_right=np.full(20, 2.0))
    # the boundary itself is a (large) angular noise: accepted (the fit is judged, not refused)
    res = relative_orientation(S20.rays, seed=0, sigma=MAX_SIGMA_RADIANS, leave_one_out="off")
    assert res.n == 20 and res.best is not None


@pytest.mark.parametrize("sigma_px", [1e6, 41.0])
def test_sigma_px_is_checked_in_pixels(sigma_px):
    # f = 800: 0.05 rad per ray at the principal point is 40 px
    with pytest.raises(ValueError, match=r"^sigma_px is the pixel noise; .* px is more than 40 px, 0.05 rad "
                                         r"per ray at the focal length of K1 \(fx = 800, fy = 800\)"):
        estimate_relative_pose(S20.left_px, S20.right_px, S20.K, sigma_px=sigma_px, seed=0)
    K2 = S20.K * np.array([[0.5], [0.5], [1.0]])   # the second camera: 400 px, 20 px at most
    with pytest.raises(ValueError, match=r"^sigma_px .* more than 20 px, .* of K2"):
        estimate_relative_pose(S20.left_px, S20.right_px, S20.K, K2, sigma_px=30.0, seed=0)


def test_sigma_px_bound_keeps_the_converted_sigma_in_radians():
    """Just under the pixel bound, the angular sigma of every ray is within MAX_SIGMA_RADIANS."""
    res = estimate_relative_pose(S20.left_px, S20.right_px, S20.K, sigma_px=39.9, seed=0, max_iterations=16)
    assert res.sigma.max() <= MAX_SIGMA_RADIANS and res.sigma_right.max() <= MAX_SIGMA_RADIANS


# ----------------------------------------------------------------------------- 12: digits bound
@pytest.mark.parametrize("digits", [MAX_DIGITS + 1, 100000, 15, True, 30.0])
def test_digits_has_a_documented_bound(digits):
    with pytest.raises(ValueError, match=rf"^digits must be an integer from 16 to MAX_DIGITS = {MAX_DIGITS}"):
        solve_five_point(S5.rays, digits=digits)
    assert str(MAX_DIGITS) in inspect.getdoc(solve_five_point)


def test_cli_digits_bound_exits_2(tmp_path, capsys):
    p = tmp_path / "pairs.json"
    p.write_text(json.dumps({"left": S5.rays.left.tolist(), "right": S5.rays.right.tolist()}))
    assert main(["fivepoint", str(p), "--digits", "100000"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"relori: error: argument --digits: must be an integer from 16 to {MAX_DIGITS}, "
                   f"got '100000' (see 'relori fivepoint --help')")


# ----------------------------------------------------------------------------- 13: unknown options
def test_estimate_relative_pose_names_itself_for_an_unknown_option():
    with pytest.raises(TypeError, match=r"^estimate_relative_pose\(\) got an unexpected keyword argument "
                                        r"'bogus'; .* threshold, max_scale, batch_size, sprt, "
                                        r"local_optimization, max_std, min_iterations$"):
        estimate_relative_pose(S20.left_px, S20.right_px, S20.K, bogus=3)


def test_the_listed_options_are_those_of_robust_orientation():
    from relori.robust import _ORIENTATION_OPTIONS
    params = inspect.signature(robust_orientation).parameters
    own = inspect.signature(estimate_relative_pose).parameters
    passed = {p for p in params if p not in ("rays_left", "rays_right", "sigma", "sigma_right") and p not in own}
    assert set(_ORIENTATION_OPTIONS) == passed


# ----------------------------------------------------------------------------- 14: K
def test_a_K_with_a_third_row_other_than_001_is_refused():
    K = S20.K.copy()
    K[2, 2] = 2.0
    with pytest.raises(ValueError, match=r"^K1 must have the third row \[0, 0, 1\], got K1\[2, 2\] = 2.0"):
        estimate_relative_pose(S20.left_px, S20.right_px, K, seed=0)


def test_the_pixel_unit_does_not_change_the_pose():
    u = 1e12
    Ku = S20.K * np.array([[u], [u], [1.0]])
    a = estimate_relative_pose(S20.left_px, S20.right_px, S20.K, seed=0)
    b = estimate_relative_pose(S20.left_px * u, S20.right_px * u, Ku, sigma_px=u, seed=0)
    assert a.success and b.success
    assert np.array_equal(a.inliers, b.inliers)
    assert quat.angle_between(a.q, b.q) < 1e-8


# ----------------------------------------------------------------------------- 15: zero quaternions
@pytest.mark.parametrize("call", [
    lambda q: quat.to_matrix(q),
    lambda q: quat.rotate(q, [1.0, 0.0, 0.0]),
    lambda q: quat.normalize(q),
    lambda q: quat.to_axis_angle(q),
    lambda q: quat.update(q, [0.0, 0.0, 0.0]),
    lambda q: quat.angle_between([1.0, 0.0, 0.0, 0.0], q),
], ids=["to_matrix", "rotate", "normalize", "to_axis_angle", "update", "angle_between"])
def test_zero_quaternions_are_refused(call):
    with pytest.raises(ValueError, match=r"^q must be non-zero"):
        call(np.zeros(4))
    with pytest.raises(ValueError, match=r"^q must be non-zero"):
        call(np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]]))


def test_zero_quaternion_messages_name_the_argument():
    with pytest.raises(ValueError, match=r"^p must be non-zero"):
        quat.angle_between(np.zeros(4), [1.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"^q must be non-zero: q \. q = 0 at index \(1,\)"):
        quat.to_matrix(np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]]))
    with pytest.raises(ValueError, match=r"^q must be non-zero: q \. q = 0"):  # complex, q.q = 0
        quat.to_matrix(np.array([1.0, 1j, 0.0, 0.0]))
    assert np.array_equal(quat.to_matrix(np.zeros(4), normalize=False), np.zeros((3, 3)))


# ----------------------------------------------------------------------------- 17: exit status of solve
def test_ambiguous_solve_exits_4_as_documented(tmp_path, capsys):
    from relori.cli import __doc__ as doc, _EPILOG
    p = tmp_path / "five.json"
    p.write_text(json.dumps({"left": S5.rays.left.tolist(), "right": S5.rays.right.tolist()}))
    res = relative_orientation(S5.rays, seed=0)
    assert res.success and res.status == 1                  # several positive exact solutions
    assert main(["solve", str(p)]) == 4
    assert "ambiguous" in capsys.readouterr().out
    assert "4 ``solve`` found a solution with a" in doc and "4 solve: a solution with a caveat" in _EPILOG
    assert main(["solve", "--random", "--n", "12", "--seed", "3"]) == 0


# ----------------------------------------------------------------------------- 18: help and survey
def test_cli_help_texts(capsys):
    for cmd in ("demo", "fivepoint"):
        with pytest.raises(SystemExit):
            main([cmd, "--help"])
        out = capsys.readouterr().out
        assert "Krawczyk test" in " ".join(out.split()) and "(alpha test)" not in out
        assert ("input: JSON" in out) == (cmd != "demo")       # demo reads no file
        assert "exit status" in out


def test_survey_hides_its_test_hook_and_reports_a_resumed_rate(tmp_path):
    from relori.survey import survey
    assert not any(p.startswith("_") for p in inspect.signature(survey).parameters)
    first = survey("random-rays", 4, seed=0, chunk_size=2, client="local-process", out=tmp_path / "o")
    again = survey("random-rays", 4, seed=0, chunk_size=2, client="local-process", out=tmp_path / "o")
    assert first.chunks_computed == 2 and again.chunks_resumed == 2 and again.chunks_computed == 0
    assert math.isnan(again.timings["instances_per_second"])
    rows = dict(again.summary_rows())
    rate = rows["wall time / instances per s"]
    assert "nan" not in rate and "none computed: all resumed" in rate
    assert "nan" not in dict(first.summary_rows())["wall time / instances per s"]


def test_public_docstrings_have_examples():
    from relori import bq_system
    from relori.survey import survey
    for f in (bq_system, survey):
        assert "Examples\n--------\n" in inspect.getdoc(f)
