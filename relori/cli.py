"""The ``relori`` command.

``relori demo``
    A random synthetic scene of five points: its ground truth, every solution
    of the five-pair problem, and where the truth is among them.
``relori fivepoint (--random | FILE)``
    All solutions for five ray pairs, as a table or ``--json``.
``relori solve (--random | FILE)``
    Least-squares relative orientation for n >= 5 pairs (Horn's iteration,
    seeded by five-point solutions); ``--leave-one-out {auto,on,off}``
    controls the gross-error check, whose cost grows as ``n**2``.

Input files (``-`` reads standard input)
----------------------------------------
* JSON: an object with ``left`` and ``right`` (arrays of 3-vectors), or with
  ``left_px``, ``right_px`` and ``K_left`` (and optionally ``K_right``) for
  pixel coordinates (``--K``/``--K-right`` stand in for missing matrices).
  Only numbers are accepted (no strings, booleans, ``NaN`` or ``Infinity``),
  nested at most ``32`` deep.
* CSV: six columns ``lx ly lz rx ry rz`` (rays) or four columns
  ``xl yl xr yr`` (pixels, with ``--K fx,fy,cx,cy``).  The delimiter is
  sniffed once per file from its data lines: ``;`` or ``,`` (whichever is on
  more lines; ``;`` on a tie), otherwise tabs and spaces.  Trailing
  delimiters, blank lines and ``#`` comments (whole lines or line ends) are
  ignored.  The first line is taken as a header only if none of its fields is
  a number, and is then reported on stderr (``relori: header: ...``); any
  other line that is not numbers is an error naming the line.

Output
------
``--json`` writes strict JSON (RFC 8259): ``NaN`` and ``+-Infinity`` become
``null`` (e.g. ``chi2`` without ``sigma``), numpy numbers and arrays become
plain numbers and lists, complex numbers ``[re, im]`` pairs.

Exit status
-----------
0 success; 1 ``demo`` did not find the truth; 2 bad input or usage, with a
single line ``relori: error: ...`` on stderr and no traceback; 3 the solver
reports failure (status in the output); 4 ``solve`` found a solution with a
caveat (``success`` but status > 0: status 1 "ambiguous", several positive
exact solutions of five pairs, of which the one printed is not determined by
the data; status 2, the robust search's budget ran out before its
confidence); 130 interrupted; 141 standard output
closed early (``relori ... | head``): the command stops quietly, with the
status of a program ended by SIGPIPE (128 + 13).  Set ``RELORI_DEBUG=1`` to
see the traceback of an unexpected internal error.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import re
import sys

import numpy as np

from .fivepoint import MAX_DIGITS, MODES
from .rays import _validate_K

__all__ = ["main", "load_ray_pairs"]

MAX_JSON_DEPTH = 32
"""Deepest nesting of ``[`` and ``{`` accepted in a JSON input file."""

_INPUT_HELP = """\
input: JSON {"left": [[x, y, z], ...], "right": ...} or {"left_px", "right_px", "K_left"[, "K_right"]};
  CSV with 6 columns (rays) or 4 (pixels, with --K), delimited by ';', ',' or tabs/spaces (sniffed
  per file); trailing delimiters, blank lines and '#' comments ignored; a first line with no number
  in it is a header (reported on stderr); FILE '-' reads standard input.
"""
_OUTPUT_HELP = """\
--json: strict JSON; NaN and +-Infinity are written as null, complex numbers as [re, im].
exit status: 0 ok; 1 demo missed the truth; 2 bad input or usage (one line "relori: error: ...");
  3 solver reports failure; 4 solve: a solution with a caveat (status > 0, e.g. "ambiguous": several
  positive exact solutions for 5 pairs, the one printed is not determined by the data); 130
  interrupted; 141 output closed early (e.g. '| head'), quietly."""
_EPILOG = _INPUT_HELP + _OUTPUT_HELP


class _UsageError(Exception):
    """A command-line usage error (reported on one line, exit status 2)."""


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line, raised instead of exiting."""

    def error(self, message):
        raise _UsageError(f"{message} (see '{self.prog} --help')")


# ---------------------------------------------------------------------------
# strict JSON output


def _strict(obj):
    """``obj`` as plain JSON values: non-finite floats as None, numpy as Python."""
    if isinstance(obj, dict):
        return {str(k): _strict(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_strict(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _strict(obj.tolist())
    if isinstance(obj, np.generic):
        return _strict(obj.item())
    if obj is None or isinstance(obj, (bool, int, str)):
        return obj
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, complex):
        return [_strict(obj.real), _strict(obj.imag)]
    if hasattr(obj, "to_dict"):
        return _strict(obj.to_dict())
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return _strict(dataclasses.asdict(obj))
    return str(obj)


def _print_json(obj):
    print(json.dumps(_strict(obj), indent=2, allow_nan=False))


# ---------------------------------------------------------------------------
# input files

_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|[+-]?(?:nan|inf|infinity)", re.I)
_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.)*"')


def _read_text(path):
    try:
        if path == "-":
            return sys.stdin.read(), "<stdin>"
        with open(path, encoding="utf-8-sig", newline="") as fh:
            return fh.read(), repr(path)
    except OSError as e:
        raise ValueError(f"FILE: cannot read {path!r}: {e.strerror or e}") from None
    except UnicodeDecodeError as e:
        raise ValueError(f"FILE: {path!r} is not UTF-8 text (byte {e.start})") from None


def _json_depth(text) -> int:
    """Deepest nesting of arrays and objects in ``text`` (brackets inside strings skipped)."""
    brackets = re.findall(r"[\[\]{}]", _JSON_STRING.sub("", text))
    if not brackets:
        return 0
    return int(np.cumsum([1 if c in "[{" else -1 for c in brackets]).max())


def _numbers(value, key, name):
    """JSON value ``value`` of ``key`` as a float array of finite numbers."""
    def numeric(v):
        if isinstance(v, list):
            return all(numeric(x) for x in v)
        return isinstance(v, (int, float)) and not isinstance(v, bool)
    if not isinstance(value, list) or not numeric(value):
        raise ValueError(f"FILE: {key!r} in {name} must be an array of numbers")
    try:
        a = np.array(value, dtype=float)
    except (ValueError, OverflowError):
        raise ValueError(f"FILE: {key!r} in {name} must be a rectangular array of numbers "
                         f"(rows of equal length, each number within the double range)") from None
    if not np.all(np.isfinite(a)):
        raise ValueError(f"FILE: {key!r} in {name} holds a number out of the double range")
    return a


def _reject_constant(token):
    raise ValueError(f"non-finite number {token}")


def _no_intrinsics_for_rays(K, K_right, name):
    if K is not None or K_right is not None:
        raise ValueError(f"FILE: {name} holds rays, not pixels; K/K_right (--K, --K-right) apply to pixel input")


def _load_json(text, name, K, K_right):
    from .rays import RayPairs, from_pixels
    depth = _json_depth(text)
    if depth > MAX_JSON_DEPTH:
        raise ValueError(f"FILE: {name} nests arrays/objects {depth} deep (at most {MAX_JSON_DEPTH})")
    try:
        data = json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as e:
        raise ValueError(f"FILE: {name} is not valid JSON ({e.msg} at line {e.lineno})") from None
    except ValueError as e:
        raise ValueError(f"FILE: {name} is not strict JSON ({e})") from None
    except RecursionError:  # pragma: no cover - excluded by the depth test above
        raise ValueError(f"FILE: {name} nests too deep") from None
    if not isinstance(data, dict):
        raise ValueError(f"FILE: JSON in {name} must be an object with 'left' and 'right' or pixel keys")
    if "left" in data and "right" in data:
        _no_intrinsics_for_rays(K, K_right, name)
        return RayPairs(_numbers(data["left"], "left", name), _numbers(data["right"], "right", name))
    if "left_px" in data and "right_px" in data:
        KL = _numbers(data["K_left"], "K_left", name) if "K_left" in data else K
        if KL is None:
            raise ValueError(f"FILE: pixel input in {name} needs 'K_left' (3x3) or --K")
        KR = _numbers(data["K_right"], "K_right", name) if "K_right" in data else K_right
        return from_pixels(_numbers(data["left_px"], "left_px", name),
                           _numbers(data["right_px"], "right_px", name), KL, KL if KR is None else KR)
    raise ValueError(f"FILE: JSON in {name} needs keys 'left' and 'right', "
                     "or 'left_px', 'right_px', 'K_left'")


def _is_number(token) -> bool:
    return _NUMBER.fullmatch(token) is not None


def _csv_table(text, name):
    """Numeric rows of a delimited text file and its header (or None); see the module docstring.

    Returns ``(A, header)``: ``A`` an ``(m, k)`` float array, ``header`` the
    text of the header line with its line number, or None.
    """
    lines = []                                  # (line number, content without comment)
    for no, raw in enumerate(text.splitlines(), start=1):
        content = raw.split("#", 1)[0].strip()
        if content:
            lines.append((no, content))
    header = None
    if lines and not any(_is_number(t) for t in re.split(r"[,;\s]+", lines[0][1]) if t):
        header = lines.pop(0)
    if not lines:
        raise ValueError(f"FILE: {name} holds no data rows"
                         + (f" (only a header on line {header[0]})" if header else ""))
    n_semi = sum(";" in c for _, c in lines)
    n_comma = sum("," in c for _, c in lines)
    delim = None if n_semi == n_comma == 0 else (";" if n_semi >= n_comma else ",")
    shown = {None: "tabs/spaces", ",": "','", ";": "';'"}[delim]
    rows, width = [], None
    for no, content in lines:
        fields = [f.strip() for f in (content.split(delim) if delim else content.split())]
        while fields and not fields[-1]:
            fields.pop()                        # trailing delimiters
        for j, f in enumerate(fields, start=1):
            if not f:
                raise ValueError(f"FILE: {name} line {no}: field {j} is empty (delimiter {shown})")
            if not _is_number(f):
                raise ValueError(f"FILE: {name} line {no}: {f[:40]!r} is not a number (delimiter {shown})")
        values = [float(f) for f in fields]
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"FILE: {name} line {no}: non-finite number")
        if width is None:
            width, first = len(values), no
        elif len(values) != width:
            raise ValueError(f"FILE: {name} line {no}: {len(values)} columns, "
                             f"but {width} on line {first} (delimiter {shown})")
        rows.append(values)
    return np.array(rows, dtype=float), header


def _load(path, K=None, K_right=None):
    """``(RayPairs, header)`` from ``path``; ``header`` as in :func:`_csv_table`."""
    from .rays import RayPairs, from_pixels
    text, name = _read_text(path)
    if path.lower().endswith(".json") or text.lstrip().startswith(("{", "[")):
        return _load_json(text, name, K, K_right), None
    A, header = _csv_table(text, name)
    if A.shape[1] == 6:
        _no_intrinsics_for_rays(K, K_right, name)
        return RayPairs(A[:, :3], A[:, 3:]), header
    if A.shape[1] == 4:
        if K is None:
            raise ValueError("FILE: CSV pixel input (4 columns) needs --K fx,fy,cx,cy")
        return from_pixels(A[:, :2], A[:, 2:], K, K if K_right is None else K_right), header
    raise ValueError(f"FILE: CSV needs 6 columns (rays) or 4 columns (pixels), got {A.shape[1]}")


def load_ray_pairs(path, K=None, K_right=None):
    """Read ray pairs from a JSON or CSV file (formats in the module docstring).

    Parameters
    ----------
    path : str
        File name; ``"-"`` reads standard input.
    K, K_right : ndarray (3, 3), optional
        Intrinsics for pixel input (``K_right`` defaults to ``K``); in JSON
        they stand in for missing ``K_left`` / ``K_right``.

    Returns
    -------
    RayPairs

    Raises
    ------
    ValueError
        The file cannot be read, is malformed (the message names the line or
        key), or its rays are invalid.  A CSV header line is skipped silently
        here; the ``relori`` command reports it.

    Examples
    --------
    >>> import os, tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = os.path.join(tmp, "rays.csv")
    ...     with open(path, "w") as fh:
    ...         _ = fh.write("lx;ly;lz;rx;ry;rz\\n" + "0;0;1;0;0;1;\\n" * 5)
    ...     load_ray_pairs(path).n
    5
    """
    return _load(path, K, K_right)[0]


def _intrinsics(spec, option):
    fields = spec.split(",")
    if len(fields) != 4 or not all(_is_number(f.strip()) for f in fields):
        raise ValueError(f"{option} must be 'fx,fy,cx,cy', got {spec!r}")
    fx, fy, cx, cy = (float(f) for f in fields)
    return _validate_K(np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]]), option)


def _file_rays(args):
    """Rays of ``args.file`` (with ``--K``/``--K-right``); reports a header on stderr."""
    K = _intrinsics(args.K, "--K") if args.K else None
    KR = _intrinsics(args.K_right, "--K-right") if args.K_right else None
    rays, header = _load(args.file, K, KR)
    if header is not None:
        no, content = header
        print(f"relori: header: {content[:80]!r} (line {no}) skipped", file=sys.stderr)
    return rays


def _check_random_only(args, options):
    """Error unless exactly one of FILE and ``--random``, each with its own options."""
    if args.random and args.file:
        raise ValueError("give either FILE or --random, not both")
    if args.random and (args.K or args.K_right):
        raise ValueError("--K and --K-right apply to FILE input, not to --random")
    if not args.random:
        given = [opt for opt, value in options if value]
        if given:
            raise ValueError(f"{given[0]} needs --random")
        if not args.file:
            raise ValueError("give FILE or --random")


# ---------------------------------------------------------------------------
# commands


def _cmd_demo(args):
    from . import quaternion as quat
    from .coplanarity import coplanarity_errors
    from .fivepoint import solve_five_point
    from .rays import synthetic_scene
    scene = synthetic_scene(5, rng=args.seed)
    res = solve_five_point(scene.rays, seed=args.seed, mode=args.mode, certify=args.certify)
    ax, ang = quat.to_axis_angle(scene.q)
    err_q = [quat.angle_between(q, scene.q) for q in res.q.real]
    found = [i for i in np.nonzero(res.is_real)[0] if err_q[i] < 1e-6]
    if args.json:
        _print_json({"scene": {"q": scene.q, "b": scene.b, "seed": args.seed},
                     "result": res.to_dict(), "truth_index": found})
        return 0 if found else 1
    print(f"Synthetic scene (seed {args.seed}): five points in front of both cameras")
    print(f"  true rotation  {np.degrees(ang):.4f} deg about ({ax[0]:+.4f} {ax[1]:+.4f} {ax[2]:+.4f})")
    b = scene.b / np.linalg.norm(scene.b)
    print(f"  true baseline  ({b[0]:+.4f} {b[1]:+.4f} {b[2]:+.4f})")
    e = coplanarity_errors(scene.rays, scene.q, scene.d)
    print(f"  coplanarity residuals at the truth: max |e_i| = {np.abs(e).max():.1e}")
    print()
    print(res)
    print()
    if found:
        i = found[0]
        print(f"The ground truth is solution [{i}] (rotation error {np.degrees(err_q[i]):.1e} deg, "
              f"{'positive' if res.is_positive[i] else 'not positive'}); "
              f"its twisted-pair dual is [{res.dual_index[i]}].")
        return 0
    print("The ground truth was NOT found among the real solutions.")
    return 1


def _cmd_fivepoint(args):
    from .fivepoint import solve_five_point
    from .rays import random_rays, synthetic_scene
    _check_random_only(args, [("--rays", args.rays), ("--scene", args.scene)])
    if args.random:
        rays = random_rays(5, rng=args.seed) if args.rays else synthetic_scene(5, rng=args.seed).rays
    else:
        rays = _file_rays(args)
    res = solve_five_point(rays, seed=args.seed, mode=args.mode, certify=args.certify,
                           digits=args.digits)
    if args.json:
        _print_json(res.to_dict())
    else:
        print(res)
    return 0 if res.status == "ok" else 3


_LEAVE_ONE_OUT = {"auto": None, "on": True, "off": False}


def _cmd_solve(args):
    from .estimate import relative_orientation
    from .rays import synthetic_scene
    _check_random_only(args, [("--n", args.n is not None), ("--noise", args.noise is not None)])
    if args.random:
        n = 20 if args.n is None else args.n
        rays = synthetic_scene(n, rng=args.seed, noise_px=0.5 if args.noise is None else args.noise).rays
    else:
        rays = _file_rays(args)
    loo = _LEAVE_ONE_OUT[args.leave_one_out]
    if loo and rays.n < 7:
        raise ValueError(f"--leave-one-out on needs at least 7 ray pairs, got {rays.n}")
    res = relative_orientation(rays.left, rays.right, seeds=args.seeds, seed=args.seed,
                               robust=args.robust, sigma=args.sigma, leave_one_out=loo)
    if loo and res.success and res.leave_one_out is None:
        print("relori: note: leave-one-out not run (fewer than 7 inliers)", file=sys.stderr)
    if args.json:
        _print_json(res.to_dict())
    else:
        print(res)
    return (4 if res.status > 0 else 0) if res.success else 3


# ---------------------------------------------------------------------------
# the parser: one registration function per subcommand


def _seed(text):
    """``--seed``: a non-negative integer (argparse type)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {text!r}")
    return value


def _digits(text):
    """``--digits``: an integer from 16 to :data:`relori.fivepoint.MAX_DIGITS` (argparse type)."""
    try:
        value = int(text)
    except ValueError:
        value = None
    if value is None or not 16 <= value <= MAX_DIGITS:
        raise argparse.ArgumentTypeError(f"must be an integer from 16 to {MAX_DIGITS}, got {text!r}")
    return value


_CERTIFY_HELP = ("prove the solutions (Krawczyk test in interval arithmetic, then Smale's alpha test "
                 "for any it cannot prove)")


def _add_json(p):
    p.add_argument("--json", action="store_true",
                   help="strict JSON output (NaN and +-Infinity as null)")


def _add_file_input(p):
    p.add_argument("file", nargs="?", help="JSON or CSV of ray pairs or pixels ('-': standard input)")
    p.add_argument("--random", action="store_true", help="a random instance instead of FILE")
    p.add_argument("--K", help="intrinsics fx,fy,cx,cy for pixel input")
    p.add_argument("--K-right", dest="K_right", help="right intrinsics (default: --K)")


def _add_demo(sub):
    d = sub.add_parser("demo", help="solve a random synthetic five-point scene and show the truth",
                       epilog=_OUTPUT_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    d.add_argument("--seed", type=_seed, default=0)
    d.add_argument("--mode", default="parameter", choices=list(MODES))
    d.add_argument("--certify", action="store_true", help=_CERTIFY_HELP)
    _add_json(d)
    d.set_defaults(func=_cmd_demo)


def _add_fivepoint(sub):
    f = sub.add_parser("fivepoint", help="all solutions for five ray pairs",
                       epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    _add_file_input(f)
    g = f.add_mutually_exclusive_group()
    g.add_argument("--scene", action="store_true", help="with --random: a synthetic scene (default)")
    g.add_argument("--rays", action="store_true", help="with --random: totally random ray directions")
    f.add_argument("--seed", type=_seed, default=0)
    f.add_argument("--mode", default="parameter", choices=list(MODES))
    f.add_argument("--certify", action="store_true", help=_CERTIFY_HELP)
    f.add_argument("--digits", type=_digits, default=None,
                   help=f"polish to this many digits (mpmath; 16 to {MAX_DIGITS}, seconds at the most)")
    _add_json(f)
    f.set_defaults(func=_cmd_fivepoint)


def _add_solve(sub):
    s = sub.add_parser("solve", help="least-squares relative orientation for n >= 5 pairs",
                       epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    _add_file_input(s)
    s.add_argument("--n", type=int, default=None, help="with --random: number of pairs (default 20)")
    s.add_argument("--noise", type=float, default=None,
                   help="with --random: image noise in pixels (default 0.5)")
    s.add_argument("--seeds", default="five_point", choices=["five_point", "group", "random"])
    s.add_argument("--robust", action="store_true",
                   help="random five-pair subsets with a robust cost, then refine on inliers (without "
                        "--sigma the noise level is estimated first)")
    s.add_argument("--sigma", type=float, default=None,
                   help="ray direction noise (radians; pixels / focal length) for weights and chi-square")
    s.add_argument("--leave-one-out", dest="leave_one_out", default="auto", choices=list(_LEAVE_ONE_OUT),
                   help="gross-error check refitting without each pair: n refinements of n pairs, "
                        "O(n^2) time; auto = on except with --robust (default auto)")
    s.add_argument("--seed", type=_seed, default=0)
    _add_json(s)
    s.set_defaults(func=_cmd_solve)


def _add_survey(sub):
    # defined in relori.survey (which imports dask only when a survey runs)
    from .survey import add_survey_parser
    add_survey_parser(sub)


_COMMANDS = [_add_demo, _add_fivepoint, _add_solve, _add_survey]
"""Registration functions, ``f(subparsers)``, one per subcommand, in ``--help`` order."""


def _parser():
    p = _Parser(prog="relori", description=__doc__.split("\n\n")[0], epilog=_EPILOG,
                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for register in _COMMANDS:
        register(sub)
    return p


# ---------------------------------------------------------------------------
# entry point


def _one_line(message) -> str:
    return " ".join(str(message).split())


def _quiet_stdout():
    """Point the standard output at the null device (after a broken pipe)."""
    try:
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, sys.stdout.fileno())
        os.close(fd)
    except (OSError, ValueError, AttributeError):
        pass  # not a real file descriptor (e.g. captured by a test): nothing to silence


def _fail(message, status=2) -> int:
    print(f"relori: error: {_one_line(message)}", file=sys.stderr)
    return status


def main(argv=None) -> int:
    """Entry point of the ``relori`` command; returns the exit status.

    Parameters
    ----------
    argv : list of str, optional
        Arguments without the program name (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status, see the module docstring: 0 success, 2 bad input or usage
        (after one line ``relori: error: ...`` on stderr), 3 solver failure,
        4 a ``solve`` result with a caveat (e.g. ambiguous), 141 standard
        output closed early.

    Examples
    --------
    >>> main(["solve", "--n", "8"])
    2
    """
    try:
        args = _parser().parse_args(argv)
        status = int(args.func(args) or 0)
        sys.stdout.flush()
        return status
    except BrokenPipeError:
        _quiet_stdout()
        return 141
    except (_UsageError, ValueError, OSError, RecursionError) as e:
        return _fail(e)
    except MemoryError as e:
        return _fail(f"out of memory{': ' + str(e) if str(e) else ''}")
    except KeyboardInterrupt:
        print("relori: interrupted", file=sys.stderr)
        return 130
    except Exception as e:
        if os.environ.get("RELORI_DEBUG"):
            raise
        return _fail(f"internal error ({type(e).__name__}: {e}); RELORI_DEBUG=1 shows the traceback")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
