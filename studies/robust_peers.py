"""Robust relative pose against PoseLib and OpenCV on pinhole scenes with outliers (issue 13).

For every cell (number of correspondences n, outlier ratio) the study draws
``--n`` seeded scenes with :func:`relori.synthetic_scene` (f = 800 px, 640 x
480, Gaussian pixel noise of a standard deviation uniform in [0.5, 1] px per
scene) and replaces the right pixel of a random ``round(ratio * n)`` of the
pairs by a uniform pixel of the image.  On each scene, one after another
(interleaved, so that load changes hit all three alike):

* relori: :func:`relori.robust.estimate_relative_pose` with its defaults
  (``sigma_px=1.0``, confidence 0.9999), seeded;
* PoseLib: ``poselib.estimate_relative_pose`` with its defaults;
* OpenCV: ``cv2.findEssentialMat`` (RANSAC, 1 px, prob 0.999) + ``cv2.recoverPose``.

Reported per cell and method: median and 90th percentile of the rotation
error (the angle of ``R_est^T R_true``) and of the translation direction
error (degrees; a method that returns no pose counts as 180 degrees), the
numbers of *bad* (rotation > 1 deg or translation > 5 deg) and *gross*
(rotation > 5 deg or translation > 20 deg) results, and the median wall time.
For relori also the results it flagged (``success=False``) and the gross ones
it did not flag.  The goal of the issue: in every cell with ``n >= 50``,
relori's median errors and gross count no worse than PoseLib's and its median
time within 3x of PoseLib's.

An ablation (``--ablation-n`` scenes per setting, n = 200 at 50 % and 70 %
outliers) measures the design choices on the same scenes: the round size
(subsets per five-point batch call), the SPRT and the local optimisation.

The budget at 80 % outliers (``--budget-n`` scenes per size, n = 200 and 500,
PoseLib in the same run): the default ``max_iterations`` reaches the
confidence at 20 % inliers (28,778 subsets for 0.9999; the confidence rule
stops earlier when the best hypothesis has more inliers); the section runs
relori also with the former default, 3,786 subsets (enough at 30 % inliers),
on the same scenes, to show what the confidence rule costs there and that the
shorter search says it stopped short (status 1).
"""

from __future__ import annotations

import time

import numpy as np

from relori import quaternion as quat
from relori.rays import synthetic_scene
from relori.robust import default_max_iterations, estimate_relative_pose, required_iterations
from studies._common import (child_seed, int_seed, machine_description, make_parser, markdown_table,
                             new_figure, Progress, save_figure, write_report)

NAME = "robust_peers"
FOCAL, WIDTH, HEIGHT = 800.0, 640, 480
METHODS = ("relori", "poselib", "opencv")


def scene(n: int, ratio: float, ss):
    """A seeded scene with outliers: ``(scene, left_px, right_px, outlier indices)``."""
    g = np.random.default_rng(ss)
    s = synthetic_scene(n, rng=g, noise_px=float(g.uniform(0.5, 1.0)), focal_px=FOCAL,
                        image_size=(WIDTH, HEIGHT))
    p2 = np.array(s.right_px)
    k = int(round(ratio * n))
    idx = g.choice(n, k, replace=False)
    p2[idx] = np.column_stack([g.uniform(0, WIDTH, k), g.uniform(0, HEIGHT, k)])
    return s, np.array(s.left_px), p2, idx


def errors(R, t, s):
    """Rotation and translation-direction errors in degrees (180 when there is no pose)."""
    if R is None or not (np.all(np.isfinite(R)) and np.all(np.isfinite(t))):
        return 180.0, 180.0
    c = np.clip((np.trace(np.asarray(R).T @ s.R) - 1) / 2, -1.0, 1.0)
    tt = -np.asarray(s.b) / np.linalg.norm(s.b)
    t = np.ravel(t)
    ct = np.clip(t @ tt / np.linalg.norm(t), -1.0, 1.0)
    return float(np.degrees(np.arccos(c))), float(np.degrees(np.arccos(ct)))


def peers():
    out = {}
    try:
        import poselib
        out["poselib"] = poselib
    except ImportError:
        pass
    try:
        import cv2
        out["opencv"] = cv2
    except ImportError:
        pass
    return out


def run_relori(p1, p2, K, seed, **kw):
    t0 = time.perf_counter()
    r = estimate_relative_pose(p1, p2, K, seed=seed, **kw)
    dt = time.perf_counter() - t0
    return r.R, r.t, dt, r


def run_poselib(poselib, p1, p2):
    cam = {"model": "PINHOLE", "width": WIDTH, "height": HEIGHT,
           "params": [FOCAL, FOCAL, WIDTH / 2, HEIGHT / 2]}
    t0 = time.perf_counter()
    pose, info = poselib.estimate_relative_pose(p1, p2, cam, cam)
    dt = time.perf_counter() - t0
    return np.asarray(pose.R), np.asarray(pose.t), dt, info


def run_opencv(cv2, p1, p2, K):
    t0 = time.perf_counter()
    E, mask = cv2.findEssentialMat(p1, p2, K, method=cv2.RANSAC, prob=0.999, threshold=1.0)
    if E is None or E.shape[0] < 3:
        return None, None, time.perf_counter() - t0, None
    _, R, t, mask = cv2.recoverPose(E[:3], p1, p2, K, mask=mask)
    return R, t.ravel(), time.perf_counter() - t0, mask


def summarise(rows):
    """Per method: median/p90 errors, bad, gross, median time."""
    rot = np.array([r[0] for r in rows])
    tr = np.array([r[1] for r in rows])
    tm = np.array([r[2] for r in rows])
    bad = int(np.sum((rot > 1) | (tr > 5)))
    gross = int(np.sum((rot > 5) | (tr > 20)))
    return {"med_rot": float(np.median(rot)), "p90_rot": float(np.percentile(rot, 90)),
            "med_t": float(np.median(tr)), "p90_t": float(np.percentile(tr, 90)),
            "bad": bad, "gross": gross, "med_time": float(np.median(tm)), "count": len(rows)}


def paired(a, b):
    """Per error (rotation, translation), scene by scene: the scenes where ``a``'s error is below
    ``b``'s, the ties, and the two-sided sign-test p-value of "neither is better" (ties dropped;
    the medians of two methods on the same scenes can differ by chance)."""
    from scipy.stats import binomtest  # noqa: PLC0415
    out = {}
    for j, key in ((0, "rot"), (1, "t")):
        x, y = np.array([r[j] for r in a]), np.array([r[j] for r in b])
        wins, ties = int(np.sum(x < y)), int(np.sum(x == y))
        m = len(x) - ties
        out[key] = (wins, ties, m, float(binomtest(wins, m, 0.5).pvalue) if m else 1.0)
    return out


def main(argv=None) -> dict:
    p = make_parser(NAME, __doc__.splitlines()[0], n_default=50, n_help="scenes per cell")
    p.add_argument("--sizes", default="20,50,200,500", help="numbers of correspondences")
    p.add_argument("--outliers", default="0,0.3,0.5,0.7,0.8", help="outlier ratios")
    p.add_argument("--no-peers", action="store_true", help="relori only")
    p.add_argument("--ablation-n", type=int, default=10,
                   help="scenes per ablation setting (0: no ablation; default 10)")
    p.add_argument("--budget-n", type=int, default=0,
                   help="scenes per size for the 80 %% outliers budget section (default 0: none; "
                        "each scene takes a few seconds)")
    args = p.parse_args(argv)
    t_start = time.perf_counter()
    machine = machine_description()
    sizes = [int(x) for x in args.sizes.split(",")]
    ratios = [float(x) for x in args.outliers.split(",")]
    avail = {} if args.no_peers else peers()
    methods = ["relori"] + [m for m in ("poselib", "opencv") if m in avail]

    # warm-up (imports, caches) outside the timings
    s0, a0, b0, _ = scene(50, 0.0, child_seed(args.seed, 99, 0))
    estimate_relative_pose(a0, b0, s0.K, seed=0)
    if "poselib" in avail:
        run_poselib(avail["poselib"], a0, b0)
    if "opencv" in avail:
        run_opencv(avail["opencv"], a0, b0, s0.K)

    cells = {}
    flags = {}
    pairs = {}                    # relori against PoseLib scene by scene (paired)
    prog = Progress(NAME, len(sizes) * len(ratios) * args.n, enabled=not args.quiet)
    for ci, ratio in enumerate(ratios):
        for si, n in enumerate(sizes):
            rows = {m: [] for m in methods}
            fl = {"flagged": 0, "gross_unflagged": 0, "status": {}}
            for k in range(args.n):
                ss = child_seed(args.seed, ci, si, k)
                s, p1, p2, _ = scene(n, ratio, ss)
                seed = int_seed(child_seed(args.seed, 50 + ci, si, k))
                R, t, dt, res = run_relori(p1, p2, s.K, seed)
                er, et = errors(R, t, s)
                rows["relori"].append((er, et, dt))
                fl["flagged"] += int(not res.success)
                fl["status"][res.status] = fl["status"].get(res.status, 0) + 1
                if res.success and (er > 5 or et > 20):
                    fl["gross_unflagged"] += 1
                if "poselib" in avail:
                    R, t, dt, _ = run_poselib(avail["poselib"], p1, p2)
                    rows["poselib"].append(errors(R, t, s) + (dt,))
                if "opencv" in avail:
                    R, t, dt, _ = run_opencv(avail["opencv"], p1, p2, s.K)
                    rows["opencv"].append(errors(R, t, s) + (dt,))
                prog.update()
            cells[(ratio, n)] = {m: summarise(rows[m]) for m in methods}
            if "poselib" in avail:
                pairs[(ratio, n)] = paired(rows["relori"], rows["poselib"])
            flags[(ratio, n)] = fl
    prog.close()

    # the comparison is written before the ablation runs (a long run keeps its main result)
    summary = _report(args, argv, machine, sizes, ratios, methods, cells, pairs, flags, None, None,
                      time.perf_counter() - t_start)
    ablation = _ablation(args) if args.ablation_n > 0 else None
    if ablation:
        summary = _report(args, argv, machine, sizes, ratios, methods, cells, pairs, flags, ablation,
                          None, time.perf_counter() - t_start)
    if args.budget_n > 0:
        summary = _report(args, argv, machine, sizes, ratios, methods, cells, pairs, flags, ablation,
                          _budget(args, avail), time.perf_counter() - t_start)
    return summary


#: The default cap (confidence 0.9999 at 20 % inliers) and the former one (at 30 % inliers).
BUDGET_80 = default_max_iterations(0.9999)
BUDGET_30 = required_iterations(0.3, 0.9999)


def _budget(args, avail):
    """80 % outliers, n = 200 and 500: relori's defaults and the former cap, PoseLib."""
    out = {}
    for n in (200, 500):
        rows = {f"relori (default, max_iterations {BUDGET_80})": [],
                f"relori (max_iterations={BUDGET_30}, the former default)": [], "poselib": []}
        for k in range(args.budget_n):
            s, p1, p2, _ = scene(n, 0.8, child_seed(args.seed, 88, n, k))
            seed = int_seed(child_seed(args.seed, 89, n, k))
            for label, kw in ((f"relori (default, max_iterations {BUDGET_80})", {}),
                              (f"relori (max_iterations={BUDGET_30}, the former default)",
                               {"max_iterations": BUDGET_30})):
                R, t, dt, res = run_relori(p1, p2, s.K, seed, **kw)
                rows[label].append(errors(R, t, s) + (dt, res.success, res.status))
            if "poselib" in avail:
                R, t, dt, _ = run_poselib(avail["poselib"], p1, p2)
                rows["poselib"].append(errors(R, t, s) + (dt, True, 0))
        for label, r in rows.items():
            if r:
                a = np.array(r, dtype=float)
                out[(n, label)] = {"med_rot": float(np.median(a[:, 0])),
                                   "med_t": float(np.median(a[:, 1])),
                                   "gross": int(np.sum((a[:, 0] > 5) | (a[:, 1] > 20))),
                                   "med_time": float(np.median(a[:, 2])),
                                   "success": int(np.sum(a[:, 3])),
                                   "gross_success": int(np.sum(((a[:, 0] > 5) | (a[:, 1] > 20))
                                                               & (a[:, 3] > 0))),
                                   "count": len(r)}
    return out


ABLATION = (("defaults (round 256, SPRT, LO)", {}),
            ("round 64", {"batch_size": 64}),
            ("round 512", {"batch_size": 512}),
            ("no SPRT", {"sprt": False}),
            ("no LO", {"local_optimization": False}))


def _ablation(args):
    out = {}
    for ratio in (0.5, 0.7):
        scenes = [scene(200, ratio, child_seed(args.seed, 77, int(100 * ratio), k))
                  for k in range(args.ablation_n)]
        for label, kw in ABLATION:
            rows = []
            for k, (s, p1, p2, _) in enumerate(scenes):
                R, t, dt, res = run_relori(p1, p2, s.K, k, **kw)
                rows.append(errors(R, t, s) + (dt, res.n_iterations, res.n_rejected, res.n_hypotheses))
            a = np.array(rows)
            out[(ratio, label)] = {"med_rot": float(np.median(a[:, 0])), "med_t": float(np.median(a[:, 1])),
                                   "gross": int(np.sum((a[:, 0] > 5) | (a[:, 1] > 20))),
                                   "med_time": float(np.median(a[:, 2])),
                                   "subsets": float(np.median(a[:, 3])),
                                   "rejected": float(np.sum(a[:, 4]) / max(np.sum(a[:, 5]), 1))}
    return out


def _f(x, d=2):
    return f"{x:.{d}f}"


def _report(args, argv, machine, sizes, ratios, methods, cells, pairs, flags, ablation, budget, elapsed):
    rows = []
    for ratio in ratios:
        for n in sizes:
            for m in methods:
                c = cells[(ratio, n)][m]
                extra = ""
                if m == "relori":
                    fl = flags[(ratio, n)]
                    extra = (f"{fl['flagged']} flagged, {fl['gross_unflagged']} gross unflagged; "
                             "status " + ", ".join(f"{k}: {v}" for k, v in sorted(fl["status"].items())))
                rows.append([f"{int(100 * ratio)} %", n, m, _f(c["med_rot"], 3), _f(c["p90_rot"]),
                             _f(c["med_t"], 3), _f(c["p90_t"]), c["bad"], c["gross"],
                             f"{1e3 * c['med_time']:.1f}", extra])
    table = markdown_table(["outliers", "n", "method", "median rot (deg)", "p90 rot", "median t (deg)",
                            "p90 t", "bad", "gross", "median time (ms)", "relori statuses"], rows)
    goal_rows = []
    met_all = True
    verdicts = {}
    if "poselib" in methods:
        for ratio in ratios:
            for n in sizes:
                if n < 50:
                    continue
                a, b = cells[(ratio, n)]["relori"], cells[(ratio, n)]["poselib"]
                ok_err = a["med_rot"] <= b["med_rot"] and a["med_t"] <= b["med_t"]
                ok_gross = a["gross"] <= b["gross"]
                ratio_t = a["med_time"] / b["med_time"]
                ok_time = ratio_t <= 3.0
                met = ok_err and ok_gross and ok_time
                met_all &= met
                verdicts[(ratio, n)] = {"errors": ok_err, "gross": ok_gross, "time_ratio": ratio_t}
                goal_rows.append([f"{int(100 * ratio)} %", n,
                                  f"{_f(a['med_rot'], 3)} / {_f(b['med_rot'], 3)}",
                                  f"{_f(a['med_t'], 3)} / {_f(b['med_t'], 3)}",
                                  f"{a['gross']} / {b['gross']}", f"{ratio_t:.2f}x",
                                  *(f"{w}/{m} (p {pv:.2g})" for w, _, m, pv in
                                    (pairs[(ratio, n)][k] for k in ("rot", "t"))),
                                  "met" if met else "NOT met (" + ", ".join(
                                      x for x, ok in (("errors", ok_err), ("gross", ok_gross),
                                                      ("time", ok_time)) if not ok) + ")"])
        goal = markdown_table(["outliers", "n", "median rot relori / PoseLib", "median t relori / PoseLib",
                               "gross relori / PoseLib", "time relori / PoseLib",
                               "relori's rot below PoseLib's (scenes; sign test)", "same, t",
                               "verdict (goal)"], goal_rows)
    else:
        goal = "PoseLib not installed: the goal cannot be checked."
        met_all = False
    sections = [
        "## Goal (cells with n >= 50): relori's median errors and gross count no worse than "
        "PoseLib's, median time within 3x\n\n" + goal + "\n\nThe verdict is the goal's rule on the "
        "medians. The two paired columns count, on the same scenes, those where relori's error is "
        "below PoseLib's (ties dropped), with the two-sided sign-test p-value of no difference: a "
        "median a little above PoseLib's with p well above 0.05 is within what chance gives on "
        f"{args.n} scenes, and the verdict still says not met.",
        f"## Every cell ({args.n} scenes each)\n\nbad: rotation > 1 deg or translation > 5 deg; "
        "gross: rotation > 5 deg or translation > 20 deg; a method without a pose counts 180 deg. "
        "'flagged': relori returned success=False (status 1: confidence not reached; 2: pure "
        "rotation, baseline undetermined; 3: too few distinct inliers; 4: the inliers do not "
        "determine the pose (standard deviation too large, or near a critical surface: a second "
        "interpretation or a flat error); 5: inliers not more than chance gives; -1: no "
        "hypothesis); 'gross unflagged': gross and success=True.\n\n" + table]
    if ablation:
        ab = [[f"{int(100 * r)} %", label, _f(v["med_rot"], 3), _f(v["med_t"], 3), v["gross"],
               f"{1e3 * v['med_time']:.0f}", f"{v['subsets']:.0f}", f"{100 * v['rejected']:.1f} %"]
              for (r, label), v in ablation.items()]
        sections.append(f"## Ablation (n = 200, {args.ablation_n} scenes per setting, same scenes)\n\n"
                        + markdown_table(["outliers", "setting", "median rot (deg)", "median t (deg)",
                                          "gross", "median time (ms)", "median subsets",
                                          "SPRT-rejected hypotheses"], ab))
    if budget:
        bt = [[n, label, _f(v["med_rot"], 3), _f(v["med_t"], 3), v["gross"],
               f"{1e3 * v['med_time']:.0f}",
               "" if label == "poselib" else f"{v['success']} / {v['gross_success']}"]
              for (n, label), v in budget.items()]
        sections.append(
            f"## 80 % outliers: the budget the confidence rule asks for ({args.budget_n} scenes per "
            f"size, the same for every row)\n\nAt 20 % inliers confidence 0.9999 needs "
            f"{BUDGET_80:,} subsets, the default cap (the confidence rule stops earlier when "
            f"there are more inliers); the former cap ({BUDGET_30:,}, enough at 30 % inliers) "
            "stops short and says so (status 1).\n\n"
            + markdown_table(["n", "method", "median rot (deg)", "median t (deg)", "gross",
                              "median time (ms)", "success / gross among them"], bt))
    fig = not args.no_plot
    if fig:
        f, axes = new_figure(3, 5.0, 4.0)
        colour = {"relori": "C0", "poselib": "C1", "opencv": "C2"}
        lines = {50: "o:", 200: "s--", 500: "^-"}
        for n in sizes:
            if n < 50:
                continue
            for m in methods:
                kw = dict(color=colour[m], alpha=0.8)
                fmt = lines.get(n, "x-")
                axes[0].plot([100 * r for r in ratios], [cells[(r, n)][m]["med_rot"] for r in ratios],
                             fmt, label=f"{m} n={n}", **kw)
                axes[1].plot([100 * r for r in ratios], [cells[(r, n)][m]["med_t"] for r in ratios],
                             fmt, **kw)
                axes[2].plot([100 * r for r in ratios], [1e3 * cells[(r, n)][m]["med_time"] for r in ratios],
                             fmt, **kw)
        for ax, lab in zip(axes, ("median rotation error (deg)", "median translation error (deg)",
                                  "median time (ms)")):
            ax.set_xlabel("outliers (%)")
            ax.set_ylabel(lab)
            ax.set_yscale("log")
        axes[0].legend(fontsize=6)
        save_figure(f, NAME, args.out)
    write_report(NAME, args.out, "Robust relative pose: relori against PoseLib and OpenCV (issue 13)",
                 argv, args, sections, figure=fig, machine=machine, elapsed=elapsed)
    return {"cells": {f"{r}/{n}": v for (r, n), v in cells.items()},
            "flags": {f"{r}/{n}": v for (r, n), v in flags.items()},
            "paired": {f"{r}/{n}": v for (r, n), v in pairs.items()},
            "verdicts": {f"{r}/{n}": v for (r, n), v in verdicts.items()},
            "goal_met": bool(met_all), "methods": methods,
            "ablation": None if ablation is None else {f"{r}/{k}": v for (r, k), v in ablation.items()},
            "budget": None if budget is None else {f"{n}/{k}": v for (n, k), v in budget.items()}}


if __name__ == "__main__":
    main()
