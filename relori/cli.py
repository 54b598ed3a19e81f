"""The ``relori`` command.

``relori demo``
    A random synthetic scene of five points: its ground truth, every solution
    of the five-pair problem, and where the truth is among them.
``relori fivepoint (--random | FILE)``
    All solutions for five ray pairs, as a table or ``--json``.
``relori solve FILE``
    Least-squares relative orientation for n >= 5 pairs (Horn's iteration,
    seeded by five-point solutions).

Input files: JSON with ``left`` and ``right`` (lists of 3-vectors), or with
``left_px``, ``right_px`` and ``K_left`` (and optionally ``K_right``) for
pixel coordinates; or CSV with six columns ``lx, ly, lz, rx, ry, rz`` (rays)
or four columns ``xl, yl, xr, yr`` (pixels, with ``--K fx,fy,cx,cy``).
Bad input prints a one-line message and exits with status 2.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys

import numpy as np

from .fivepoint import MODES

__all__ = ["main", "load_ray_pairs"]


def _intrinsics(spec):
    try:
        fx, fy, cx, cy = (float(v) for v in spec.split(","))
    except Exception:
        raise ValueError(f"--K must be 'fx,fy,cx,cy', got {spec!r}") from None
    return np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]])


def load_ray_pairs(path, K=None, K_right=None):
    """Read ray pairs from a JSON or CSV file (see the module docstring).

    Parameters
    ----------
    path : str
    K, K_right : ndarray (3, 3), optional
        Intrinsics for CSV pixel input (``K_right`` defaults to ``K``).

    Returns
    -------
    RayPairs
    """
    from .rays import RayPairs, from_pixels
    try:
        with open(path, newline="") as fh:
            text = fh.read()
    except OSError as e:
        raise ValueError(f"FILE: cannot read {path!r}: {e.strerror}") from None
    if path.lower().endswith(".json") or text.lstrip().startswith("{"):
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise ValueError(f"FILE: {path!r} is not valid JSON ({e.msg} at line {e.lineno})") from None
        if not isinstance(data, dict):
            raise ValueError("FILE: JSON must be an object with 'left' and 'right' or pixel keys")
        if "left" in data and "right" in data:
            return RayPairs(data["left"], data["right"])
        if "left_px" in data and "right_px" in data:
            if "K_left" not in data and K is None:
                raise ValueError("FILE: pixel input needs 'K_left' (3x3) or --K")
            KL = np.asarray(data.get("K_left", K), dtype=float)
            KR = np.asarray(data.get("K_right", data.get("K_left", K_right if K_right is not None else K)),
                            dtype=float)
            return from_pixels(data["left_px"], data["right_px"], KL, KR)
        raise ValueError("FILE: JSON needs keys 'left' and 'right', or 'left_px', 'right_px', 'K_left'")
    rows = []
    for row in csv.reader(text.splitlines()):
        if not row or row[0].strip().startswith("#"):
            continue
        try:
            rows.append([float(v) for v in row])
        except ValueError:
            if rows:
                raise ValueError(f"FILE: non-numeric CSV row {row!r}") from None
            continue  # header
    if not rows:
        raise ValueError(f"FILE: {path!r} holds no data rows")
    A = np.array(rows, dtype=float) if len({len(r) for r in rows}) == 1 else None
    if A is None:
        raise ValueError("FILE: CSV rows have different numbers of columns")
    if A.shape[1] == 6:
        return RayPairs(A[:, :3], A[:, 3:])
    if A.shape[1] == 4:
        if K is None:
            raise ValueError("FILE: CSV pixel input (4 columns) needs --K fx,fy,cx,cy")
        return from_pixels(A[:, :2], A[:, 2:], K, K if K_right is None else K_right)
    raise ValueError(f"FILE: CSV needs 6 columns (rays) or 4 columns (pixels), got {A.shape[1]}")


def _print_json(obj):
    print(json.dumps(obj, indent=2, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)))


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
        return 0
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


def _load_input(args):
    from .rays import random_rays, synthetic_scene
    if args.random:
        if args.rays:
            return random_rays(5, rng=args.seed), None
        s = synthetic_scene(5, rng=args.seed)
        return s.rays, s
    if not args.file:
        raise ValueError("give FILE or --random")
    K = _intrinsics(args.K) if args.K else None
    KR = _intrinsics(args.K_right) if args.K_right else None
    return load_ray_pairs(args.file, K, KR), None


def _cmd_fivepoint(args):
    from .fivepoint import solve_five_point
    rays, scene = _load_input(args)
    res = solve_five_point(rays, seed=args.seed, mode=args.mode, certify=args.certify,
                           digits=args.digits)
    if args.json:
        _print_json(res.to_dict())
    else:
        print(res)
    return 0 if res.status == "ok" else 3


def _cmd_solve(args):
    from .estimate import relative_orientation
    if args.random:
        from .rays import synthetic_scene
        rays = synthetic_scene(args.n, rng=args.seed, noise_px=args.noise).rays
    else:
        if not args.file:
            raise ValueError("give FILE or --random")
        K = _intrinsics(args.K) if args.K else None
        KR = _intrinsics(args.K_right) if args.K_right else None
        rays = load_ray_pairs(args.file, K, KR)
    res = relative_orientation(rays.left, rays.right, seeds=args.seeds, seed=args.seed,
                               robust=args.robust, sigma=args.sigma)
    if args.json:
        _print_json(res.to_dict() if hasattr(res, "to_dict") else dict(res))
    else:
        print(res)
    return 0 if getattr(res, "success", True) else 3


def _parser():
    p = argparse.ArgumentParser(prog="relori", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)

    d = sub.add_parser("demo", help="solve a random synthetic five-point scene and show the truth")
    d.add_argument("--seed", type=int, default=0)
    d.add_argument("--mode", default="parameter", choices=list(MODES))
    d.add_argument("--certify", action="store_true", help="prove the solutions (alpha test)")
    d.add_argument("--json", action="store_true")
    d.set_defaults(func=_cmd_demo)

    f = sub.add_parser("fivepoint", help="all solutions for five ray pairs")
    f.add_argument("file", nargs="?", help="JSON or CSV of ray pairs or pixels")
    f.add_argument("--random", action="store_true", help="a random instance instead of FILE")
    g = f.add_mutually_exclusive_group()
    g.add_argument("--scene", action="store_true", help="with --random: a synthetic scene (default)")
    g.add_argument("--rays", action="store_true", help="with --random: totally random ray directions")
    f.add_argument("--seed", type=int, default=0)
    f.add_argument("--mode", default="parameter", choices=list(MODES))
    f.add_argument("--certify", action="store_true", help="prove the solutions (alpha test)")
    f.add_argument("--digits", type=int, default=None, help="polish to this many digits (mpmath)")
    f.add_argument("--K", help="intrinsics fx,fy,cx,cy for CSV pixel input")
    f.add_argument("--K-right", dest="K_right", help="right intrinsics (default: --K)")
    f.add_argument("--json", action="store_true")
    f.set_defaults(func=_cmd_fivepoint)

    s = sub.add_parser("solve", help="least-squares relative orientation for n >= 5 pairs")
    s.add_argument("file", nargs="?", help="JSON or CSV of ray pairs or pixels")
    s.add_argument("--random", action="store_true", help="a random noisy synthetic scene")
    s.add_argument("--n", type=int, default=20, help="with --random: number of pairs")
    s.add_argument("--noise", type=float, default=0.5, help="with --random: image noise (px)")
    s.add_argument("--seeds", default="five_point", choices=["five_point", "group", "random"])
    s.add_argument("--robust", action="store_true",
                   help="random five-pair subsets with a robust cost (needs --sigma), then refine on inliers")
    s.add_argument("--sigma", type=float, default=None,
                   help="ray direction noise (radians; pixels / focal length) for weights and chi-square")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--K", help="intrinsics fx,fy,cx,cy for CSV pixel input")
    s.add_argument("--K-right", dest="K_right", help="right intrinsics (default: --K)")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=_cmd_solve)
    return p


def main(argv=None) -> int:
    """Entry point of the ``relori`` command; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ValueError as e:
        print(f"relori: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
