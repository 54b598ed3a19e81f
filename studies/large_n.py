"""Large n: time and peak memory of ``relative_orientation`` in its default mode up to 10^6 pairs (issue 13, item 7).

The issue: five-point seeding built an ``n x n`` matrix of angular distances
(10^6 pairs: MemoryError for 7.28 TiB) and leave-one-out refined ``n`` paths
of ``n`` pairs (3,000 pairs: 153 s, 19.4 GB); the goal is 10^6 pairs in the
default mode in at most 60 s and 3 GB.  Now seeding computes only the
distances to the chosen pairs (O(n) memory), the refinement has two stages
above 5,000 pairs (every start on a random sample of 2,000 pairs, then the
best minima on all pairs, the weights differentiated in closed form), and
leave-one-out downdates the normal equations by one rank-one term per pair
above 200 pairs (O(n)).

Parts:

1. **Scaling.**  For each size of ``--sizes``, ``--n`` scenes: a synthetic scene
   (``synthetic_scene(n, noise_px=0.5)``, 800 px focal length, so ``sigma =
   0.5/800`` rad) is generated in one child process and written to a
   temporary directory; a *fresh* child process (started from this small
   parent, so that its peak RSS, ``resource.getrusage(...).ru_maxrss``, is
   its own) loads the rays and runs ``relative_orientation(rays, seed=...,
   sigma=...)`` with every other argument at its default.  Reported: wall
   time and the library's own timings per stage, the peak RSS of the child
   and its RSS before the call, status, warnings, the leave-one-out method,
   the rotation error against the truth in units of its standard deviation.
2. **Leave-one-out: downdate against exact re-solves** on scenes of
   ``--loo-sizes`` pairs with one planted gross error (a right ray turned by
   0.02 rad): the flagged pairs of both, the largest difference of the
   error drops ``E - E_(i)`` relative to the largest drop, and the time of
   each in the same process (ratio).
3. **Two stages against one** on ``--compare-n`` pairs: the angle between
   the two rotations and between the two baselines in units of the largest
   standard deviation, and the time ratio.

Usage::

    python -m studies.large_n [--n 2] [--sizes 1000,10000,100000,1000000] [--loo-sizes 100,200,400]
                              [--compare-n 20000] [--compare-sample N] [--seed 0]
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from studies._common import (child_seed, int_seed, machine_description, make_parser,
                             markdown_table, new_figure, save_figure, write_report)

NAME = "large_n"
NOISE_PX = 0.5
SIGMA = NOISE_PX / 800
GOAL_SECONDS, GOAL_GB = 60.0, 3.0

_MAKE = """
import sys, numpy as np
from relori.rays import synthetic_scene
n, seed, out = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
s = synthetic_scene(n, rng=seed, noise_px=float(sys.argv[4]))
np.savez(out, left=s.rays.left, right=s.rays.right, q=s.q, b=s.b)
"""

_SOLVE = """
import json, resource, sys, time
import numpy as np
import scipy.special  # imported before the clock starts (the library imports it lazily)
from relori import quaternion as quat
from relori.estimate import relative_orientation
from relori.rays import RayPairs
path, seed, sigma = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
z = np.load(path)
rays = RayPairs(z["left"], z["right"])
q, b = z["q"], z["b"] / np.linalg.norm(z["b"])
del z
rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t = time.perf_counter()
res = relative_orientation(rays, seed=seed, sigma=sigma)
dt = time.perf_counter() - t
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
out = dict(seconds=dt, rss_before_kb=rss0, rss_peak_kb=rss, timings=res.timings, status=res.status,
           success=bool(res.success), warnings=list(res.warnings),
           loo=None if res.leave_one_out is None else res.leave_one_out.method,
           flagged=None if res.leave_one_out is None else int(res.leave_one_out.flagged.sum()),
           sample_size=res.sample_size, n_starts=res.n_starts)
if res.best is not None:
    std = float(np.sqrt(np.sum(np.diag(res.best.covariance)[3:])))
    out.update(rot_err=float(quat.angle_between(res.q, q)), rot_std=std,
               base_err=float(np.arccos(min(1.0, float(res.b @ b)))),
               base_std=float(res.baseline_std))
print(json.dumps(out))
"""


def _child(code, *args) -> str:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    r = subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True,
                       text=True, env=env, cwd=Path(__file__).resolve().parent.parent)
    if r.returncode != 0:
        raise RuntimeError(f"child process failed:\n{r.stderr[-3000:]}")
    return r.stdout


def scaling(sizes, scenes, seed, quiet):
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, n in enumerate(sizes):
            for j in range(scenes):
                path = Path(tmp) / f"scene{n}_{j}.npz"
                _child(_MAKE, n, int_seed(child_seed(seed, 0, i, j)), path, NOISE_PX)
                r = json.loads(_child(_SOLVE, path, int_seed(child_seed(seed, 1, i, j)), SIGMA))
                r["n"], r["scene"] = n, j
                rows.append(r)
                path.unlink()
                if not quiet:
                    print(f"[{NAME}] n = {n}, scene {j}: {r['seconds']:.1f} s, peak RSS "
                          f"{r['rss_peak_kb'] / 2**20:.2f} GB", file=sys.stderr, flush=True)
    return rows


def loo_comparison(sizes, seed):
    from relori import estimate as est
    from relori import quaternion as quat
    from relori.rays import RayPairs, synthetic_scene

    rows = []
    for i, n in enumerate(sizes):
        s = synthetic_scene(n, rng=child_seed(seed, 2, i), noise_px=NOISE_PX)
        right = s.rays.right.copy()
        right[3] = quat.rotate(quat.from_axis_angle([0.0, 1.0, 0.0], 0.02), right[3])
        rays = RayPairs(s.rays.left, right)
        out = {"n": n}
        for method in ("downdate", "exact"):
            r = est.relative_orientation(rays, seed=0, sigma=SIGMA, leave_one_out=method)
            out[method] = dict(seconds=r.timings["leave_one_out"], flagged=r.outliers.tolist(),
                               drop=(r.error - r.leave_one_out.error).tolist())
        da, dd = np.array(out["exact"]["drop"]), np.array(out["downdate"]["drop"])
        out["max_rel_drop_diff"] = float(np.max(np.abs(da - dd)) / np.max(np.abs(da)))
        out["ratio"] = out["exact"]["seconds"] / out["downdate"]["seconds"]
        rows.append(out)
    return rows


def stage_comparison(n, seed, sample_size=None):
    from relori import estimate as est
    from relori import quaternion as quat
    from relori.rays import synthetic_scene

    s = synthetic_scene(n, rng=child_seed(seed, 3, 0), noise_px=NOISE_PX)
    kw = dict(seed=0, sigma=SIGMA, leave_one_out="off")
    t = time.perf_counter()
    two = est.relative_orientation(s.rays, sample_size=sample_size, **kw)
    t_two = time.perf_counter() - t
    t = time.perf_counter()
    one = est.relative_orientation(s.rays, sample_size=n, **kw)
    t_one = time.perf_counter() - t
    std = float(np.max(one.best.std))
    return dict(n=n, sample_size=two.sample_size, one_success=bool(one.success),
                two_success=bool(two.success),
                rot_diff_std=float(quat.angle_between(one.q, two.q)) / std,
                base_diff_std=float(np.arccos(min(1.0, float(one.b @ two.b)))) / std,
                t_one=t_one, t_two=t_two, ratio=t_one / t_two)


def _report(args, argv, scale, loo, stage, machine, elapsed):
    gb = 2.0 ** 20  # ru_maxrss is in KiB on Linux
    rows = []
    for r in scale:
        tm = r["timings"]
        rows.append([f"{r['n']:,}", r["scene"], f"{r['seconds']:.1f}", f"{tm['seeding']:.1f}",
                     f"{tm['refinement']:.1f}", f"{tm['checks']:.1f}",
                     f"{tm['leave_one_out']:.1f}", f"{r['rss_before_kb'] / gb:.2f}",
                     f"{r['rss_peak_kb'] / gb:.2f}", r["status"], ", ".join(r["warnings"]) or "-",
                     r["loo"], r["sample_size"] or "-",
                     "-" if "rot_err" not in r else f"{r['rot_err'] / r['rot_std']:.2f}"])
    t1 = markdown_table(["n", "scene", "time (s)", "seeding", "refinement", "checks", "leave-one-out",
                         "RSS before (GB)", "peak RSS (GB)", "status", "warnings", "LOO",
                         "sample", "rotation error / std"], rows)
    n_big = max(r["n"] for r in scale)
    big = [r for r in scale if r["n"] == n_big]
    t_max = max(r["seconds"] for r in big)
    m_max = max(r["rss_peak_kb"] for r in big) / gb
    verdict = markdown_table(
        ["target (issue 13, item 7)", "measured (worst of the scenes)", "verdict"],
        [[f"{n_big:,} pairs, default mode, <= {GOAL_SECONDS:.0f} s",
          f"{t_max:.1f} s ({len(big)} scene(s))", "met" if t_max <= GOAL_SECONDS else "NOT met"],
         [f"{n_big:,} pairs, default mode, <= {GOAL_GB:.0f} GB peak RSS",
          f"{m_max:.2f} GB", "met" if m_max <= GOAL_GB else "NOT met"]])
    lrows = [[r["n"], ", ".join(map(str, r["exact"]["flagged"])) or "-",
              ", ".join(map(str, r["downdate"]["flagged"])) or "-",
              f"{r['max_rel_drop_diff']:.2e}", f"{r['exact']['seconds']:.2f}",
              f"{r['downdate']['seconds']:.4f}", f"{r['ratio']:.0f}x"] for r in loo]
    t2 = markdown_table(["n", "flagged (exact)", "flagged (downdate)",
                         "max |drop diff| / max drop", "exact (s)", "downdate (s)",
                         "exact / downdate"], lrows)
    t3 = markdown_table(
        ["n", "sample", "rotation difference / std", "baseline difference / std",
         "one stage (s)", "two stages (s)", "ratio"],
        [[f"{stage['n']:,}", stage["sample_size"], f"{stage['rot_diff_std']:.2e}",
          f"{stage['base_diff_std']:.2e}", f"{stage['t_one']:.1f}", f"{stage['t_two']:.1f}",
          f"{stage['ratio']:.1f}x"]])
    sections = [
        "## Targets\n\n" + verdict,
        "## 1. Scaling (default mode, one fresh process per size)\n\n" + t1 + "\n\n"
        "Seconds of the call (the library's stage timings beside it); RSS before the call "
        "includes the interpreter, numpy/scipy and the rays; the scene is generated in another "
        "process. Rotation error in units of its standard deviation from the covariance.",
        "## 2. Leave-one-out: rank-one downdate against exact re-solves (pair 3 a gross "
        "error)\n\n" + t2,
        "## 3. Two-stage refinement against one stage\n\n" + t3,
    ]
    return write_report(NAME, args.out, "Large n: relative_orientation up to 10^6 pairs",
                        argv, args, sections, figure=not args.no_plot, machine=machine,
                        elapsed=elapsed)


def _plot(args, scale):
    fig, ax = new_figure(2)
    n = [r["n"] for r in scale]
    ax[0].loglog(n, [r["seconds"] for r in scale], "o")
    ax[0].axhline(GOAL_SECONDS, ls="--", c="gray")
    ax[0].set(xlabel="ray pairs n", ylabel="seconds", title="time, default mode")
    ax[1].loglog(n, [r["rss_peak_kb"] / 2**20 for r in scale], "o", label="peak")
    ax[1].loglog(n, [r["rss_before_kb"] / 2**20 for r in scale], "s", label="before the call")
    ax[1].axhline(GOAL_GB, ls="--", c="gray")
    ax[1].set(xlabel="ray pairs n", ylabel="GB (RSS)", title="peak memory")
    ax[1].legend()
    return save_figure(fig, NAME, args.out)


def _sizes(s):
    v = [int(x) for x in s.split(",") if x]
    if not v or min(v) < 7:
        raise ValueError(f"sizes must be integers >= 7, got {s!r}")
    return v


def main(argv=None) -> dict:
    p = make_parser(NAME, __doc__.split("\n\n")[0], n_default=2,
                    n_help="scenes per size of part 1")
    p.add_argument("--sizes", default="1000,10000,100000,1000000",
                   help="pair counts of part 1 (default 1000,10000,100000,1000000)")
    p.add_argument("--loo-sizes", default="100,200,400",
                   help="pair counts of part 2 (default 100,200,400)")
    p.add_argument("--compare-n", type=int, default=20000,
                   help="pairs of part 3 (default 20000)")
    p.add_argument("--compare-sample", type=int, default=None,
                   help="sample_size of the two-stage run of part 3 (default: the library's)")
    argv = list(sys.argv[1:] if argv is None else argv)
    args = p.parse_args(argv)
    sizes, loo_sizes = _sizes(args.sizes), _sizes(args.loo_sizes)
    t0 = time.perf_counter()
    machine = machine_description()
    scale = scaling(sizes, args.n, args.seed, args.quiet)
    loo = loo_comparison(loo_sizes, args.seed)
    stage = stage_comparison(args.compare_n, args.seed, args.compare_sample)
    md = _report(args, argv, scale, loo, stage, machine, time.perf_counter() - t0)
    png = None if args.no_plot else _plot(args, scale)
    return dict(markdown=md, figure=png, scaling=scale, loo=loo, stages=stage)


if __name__ == "__main__":
    r = main()
    print(f"wrote {r['markdown']}" + (f" and {r['figure']}" if r["figure"] else ""))
