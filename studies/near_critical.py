"""Overconfident poses near critical configurations, before and after the reach check (issue 13, item 4).

For every cell (scene kind, number of pairs n, pixel noise) the study draws
``--n`` seeded scenes (f = 800 px, 640 x 480) and runs
:func:`relori.robust.estimate_relative_pose` with ``sigma_px`` the true noise
twice on each, in alternating order: *before*, with the profile check of
:func:`relori.robust._critical_checks` (step 3, :func:`relori.robust._profile_check`)
switched off, and *after*, as shipped.  Kinds:

* ``generic``: :func:`relori.rays.synthetic_scene` (points spread in depth);
* ``random planes``: :func:`relori.critical.plane_pair_scene` with
  ``critical=False`` (two random planes through a common line: a degenerate
  quadric, not critical);
* ``critical planes``: :func:`relori.critical.plane_pair_scene` (the critical
  pair, IJCV (107)-(110), half of the points on each plane);
* ``critical plane``: :func:`relori.critical.critical_scene` with
  ``"intersecting_planes"`` (all points on the plane perpendicular to the
  baseline);
* ``hyperboloid``: :func:`relori.critical.critical_scene` (a critical
  hyperboloid of one sheet).

Reported per cell and arm: the successes, and among them those whose true
pose lies outside the 95 % ellipsoid of the covariance the estimate reports
(Mahalanobis^2 of the truth > chi2(5; 0.95) = 11.07 under the inverse normal
matrix at the returned pose; > 30: far outside); the scenes the reach check
flags (status 4, "near a critical configuration"); the median time.

:func:`relori.estimate.relative_orientation` (``--ro-n`` scenes per kind, n = 100,
0.5 px, ``sigma`` per ray from the pixels): its ``near_critical`` warning
before (the reach check of ``relori.estimate._profile_reach`` off) and after,
and the successes without that warning whose truth lies outside the 95 %
ellipsoid of its covariance (Mahalanobis^2 under its pseudo-inverse).

False alarms (``--peers-n`` scenes per cell): the generic scenes of
``studies/robust_peers.py`` (noise uniform in [0.5, 1] px, ``sigma_px = 1``,
0 % and 50 % outliers, n = 50 and 200), statuses before and after and the
median times of both arms in the same run.
"""

from __future__ import annotations

import contextlib
import time
from unittest import mock

import numpy as np

from relori import estimate as es
from relori import quaternion as quat
from relori import robust as rb
from relori.critical import critical_scene, plane_pair_scene
from relori.rays import camera_matrix, synthetic_scene
from relori.robust import estimate_relative_pose
from studies._common import (child_seed, int_seed, machine_description, make_parser, markdown_table,
                             new_figure, save_figure, write_report)
from studies.robust_peers import scene as peers_scene

NAME = "near_critical"
KINDS = ("generic", "random planes", "critical planes", "critical plane", "hyperboloid")
CHI2_5 = 11.0705                       # chi2(5; 0.95)
MARK = "near a critical configuration: along"


def make_scene(kind, n, noise, ss):
    g = np.random.default_rng(ss)
    if kind == "generic":
        return synthetic_scene(n, rng=g, noise_px=noise)
    if kind in ("random planes", "critical planes"):
        return plane_pair_scene(n, rng=g, noise_px=noise, critical=kind == "critical planes")
    return critical_scene(n, "intersecting_planes" if kind == "critical plane" else "hyperboloid",
                          rng=g, noise_px=noise)


@contextlib.contextmanager
def before():
    """The estimator without the reach check (step 3 of ``_critical_checks`` passes everything)."""
    shipped = rb._profile_check

    def off(R, t, z, inl, std, cond, L, Rr, vl, vr, prod, threshold, known_scale, note):
        return 0, note, R, t, z, inl, int(inl.sum()), std, cond

    rb._profile_check = off
    try:
        yield
    finally:
        rb._profile_check = shipped


def truth_mahalanobis(res, s, p1, p2, sigma_px):
    """Mahalanobis^2 of the true pose under the linear covariance at the returned pose."""
    L, sl = rb._rays_and_sigma(p1, s.K, sigma_px)
    Rr, sr = rb._rays_and_sigma(p2, s.K, sigma_px)
    i = res.inliers
    B = rb._tangent_basis(res.t)
    _, J = rb._sampson_jacobian(res.R, res.t, B, L[i], Rr[i], sl[i] ** 2, sr[i] ** 2)
    dq = quat.canonical(quat.multiply(s.q, quat.conjugate(res.q)))
    axis, angle = quat.to_axis_angle(dq)
    t_true = -np.asarray(s.b) / np.linalg.norm(s.b)
    t_true = t_true if t_true @ res.t > 0 else -t_true
    d = np.concatenate([np.asarray(axis, dtype=float) * float(angle), B.T @ t_true / (t_true @ res.t)])
    Jd = J @ d
    return float(Jd @ Jd)


def run(p1, p2, K, sigma_px, seed, arm):
    t0 = time.perf_counter()
    if arm == "before":
        with before():
            r = estimate_relative_pose(p1, p2, K, sigma_px=sigma_px, seed=seed)
    else:
        r = estimate_relative_pose(p1, p2, K, sigma_px=sigma_px, seed=seed)
    return r, time.perf_counter() - t0


def cell(kind, n, noise, args):
    out = {a: dict(success=0, outside=0, far=0, flagged=0, times=[]) for a in ("before", "after")}
    for i in range(args.n):
        k = KINDS.index(kind)
        s = make_scene(kind, n, noise, child_seed(args.seed, 1, k, n, int(100 * noise), i))
        seed = int_seed(child_seed(args.seed, 2, k, n, int(100 * noise), i))
        for arm in (("before", "after") if i % 2 == 0 else ("after", "before")):
            r, dt = run(s.left_px, s.right_px, s.K, noise, seed, arm)
            c = out[arm]
            c["times"].append(dt)
            c["flagged"] += MARK in r.message
            if r.success:
                M = truth_mahalanobis(r, s, s.left_px, s.right_px, noise)
                c["success"] += 1
                c["outside"] += M > CHI2_5
                c["far"] += M > 30
    return out


def ro_cell(kind, args, n=100, noise=0.5):
    """relative_orientation before and after its reach check on ``--ro-n`` scenes of a kind."""
    out = {a: dict(success=0, warned=0, unwarned_outside=0, times=[]) for a in ("before", "after")}
    k = KINDS.index(kind)
    for i in range(args.ro_n):
        s = make_scene(kind, n, noise, child_seed(args.seed, 5, k, i))
        L, sl = rb._rays_and_sigma(s.left_px, s.K, noise)
        Rr, sr = rb._rays_and_sigma(s.right_px, s.K, noise)
        seed = int_seed(child_seed(args.seed, 6, k, i))
        for arm in (("before", "after") if i % 2 == 0 else ("after", "before")):
            t0 = time.perf_counter()
            with (mock.patch.object(es, "_profile_reach", lambda *a, **kw: None) if arm == "before"
                  else contextlib.nullcontext()):
                r = es.relative_orientation(L, Rr, sigma=sl, sigma_right=sr, seed=seed)
            c = out[arm]
            c["times"].append(time.perf_counter() - t0)
            warned = "near_critical" in r.warnings
            c["warned"] += warned
            if r.success and r.best is not None:
                c["success"] += 1
                best = r.best
                dq = quat.canonical(quat.multiply(s.q, quat.conjugate(best.q)))
                axis, angle = quat.to_axis_angle(dq)
                b = np.asarray(best.b) / np.linalg.norm(best.b)
                bt = np.asarray(s.b) / np.linalg.norm(s.b)
                bt = bt if bt @ b > 0 else -bt
                d = np.concatenate([bt - b, np.asarray(axis, dtype=float) * float(angle)])
                C = np.linalg.pinv(0.5 * (best.covariance + best.covariance.T), hermitian=True)
                c["unwarned_outside"] += (not warned) and float(d @ C @ d) > CHI2_5
    return out


def peers(n, ratio, args):
    K = camera_matrix(800.0, (640, 480))
    out = {a: dict(status={}, flagged=0, times=[]) for a in ("before", "after")}
    for i in range(args.peers_n):
        s, p1, p2, _ = peers_scene(n, ratio, child_seed(args.seed, 3, n, int(100 * ratio), i))
        seed = int_seed(child_seed(args.seed, 4, n, int(100 * ratio), i))
        for arm in (("before", "after") if i % 2 == 0 else ("after", "before")):
            r, dt = run(p1, p2, K, 1.0, seed, arm)
            c = out[arm]
            c["times"].append(dt)
            c["status"][r.status] = c["status"].get(r.status, 0) + 1
            c["flagged"] += MARK in r.message
    return out


def _add(rows, row, args):
    """Append a table row, and print it unless ``--quiet``."""
    rows.append(row)
    if not args.quiet:
        print(*row, sep=" | ", flush=True)


def main(argv=None) -> dict:
    p = make_parser(NAME, __doc__.splitlines()[0], n_default=30, n_help="scenes per cell")
    p.add_argument("--sizes", default="50,200", help="numbers of pairs")
    p.add_argument("--noise", default="0.5,1.0", help="pixel noise levels")
    p.add_argument("--kinds", default=",".join(KINDS), help="scene kinds (default: all)")
    p.add_argument("--ro-n", type=int, default=10,
                   help="relative_orientation scenes per kind (0: none; default 10, 1-3 s each)")
    p.add_argument("--peers-n", type=int, default=100,
                   help="robust_peers scenes per false-alarm cell (0: none; default 100)")
    args = p.parse_args(argv)
    t_start = time.perf_counter()
    machine = machine_description()
    sizes = [int(x) for x in args.sizes.split(",")]
    noises = [float(x) for x in args.noise.split(",")]
    kinds = [k.strip() for k in args.kinds.split(",")]
    if not set(kinds) <= set(KINDS):
        p.error(f"--kinds: each of {', '.join(KINDS)}")
    s0 = synthetic_scene(50, rng=0, noise_px=0.5)            # warm-up outside the timings
    estimate_relative_pose(s0.left_px, s0.right_px, s0.K, sigma_px=0.5, seed=0)

    rows, cells = [], {}
    for kind in kinds:
        for n in sizes:
            for noise in noises:
                c = cell(kind, n, noise, args)
                cells[f"{kind}/{n}/{noise}"] = c
                b, a = c["before"], c["after"]
                _add(rows, [kind, n, noise, f"{b['success']} ({b['outside']}, {b['far']})",
                            f"{a['success']} ({a['outside']}, {a['far']})", a["flagged"],
                            f"{1e3 * np.median(b['times']):.0f} / {1e3 * np.median(a['times']):.0f}"],
                     args)
    sections = [
        f"## Successes and the truth against the reported covariance ({args.n} scenes per cell)\n\n"
        "Successes (of them: the truth outside the reported covariance's 95 % ellipsoid, "
        "Mahalanobis^2 > 11.07; far outside, > 30), before and after the reach check, on the same "
        "scenes with the same seeds; flagged: status 4 from the reach check.\n\n"
        + markdown_table(["kind", "n", "noise (px)", "before: successes (outside, far)",
                          "after: successes (outside, far)", "flagged", "median time before / after (ms)"],
                         rows)]
    ro = {}
    if args.ro_n:
        rrow = []
        for kind in kinds:
            c = ro_cell(kind, args)
            ro[kind] = c
            bb, aa = c["before"], c["after"]
            _add(rrow, [kind, f"{bb['success']} / {bb['warned']} / {bb['unwarned_outside']}",
                        f"{aa['success']} / {aa['warned']} / {aa['unwarned_outside']}",
                        f"{np.median(bb['times']):.2f} / {np.median(aa['times']):.2f}"], args)
        sections.append(
            f"## relative_orientation ({args.ro_n} scenes per kind, n = 100, 0.5 px)\n\n"
            "Successes / near_critical warnings / successes without the warning whose truth lies "
            "outside the 95 % ellipsoid of the reported covariance, before and after the reach "
            "check, same scenes and seeds.\n\n"
            + markdown_table(["kind", "before", "after", "median time before / after (s)"], rrow))
    fa = {}
    if args.peers_n:
        prow = []
        for n in sizes:
            for ratio in (0.0, 0.5):
                c = peers(n, ratio, args)
                fa[f"{n}/{ratio}"] = c
                fmt = lambda d: ", ".join(f"{k}: {v}" for k, v in sorted(d.items()))  # noqa: E731
                _add(prow, [n, f"{int(100 * ratio)} %", fmt(c["before"]["status"]),
                            fmt(c["after"]["status"]), c["after"]["flagged"],
                            f"{1e3 * np.median(c['before']['times']):.1f} / "
                            f"{1e3 * np.median(c['after']['times']):.1f}"], args)
        sections.append(
            f"## False alarms on the robust_peers scenes ({args.peers_n} per cell)\n\n"
            "Statuses before and after (0 is success), the scenes the reach check flags, and the "
            "median times of both arms (interleaved in one process; the machine's load drifts, so "
            "only the ratio means anything).\n\n"
            + markdown_table(["n", "outliers", "statuses before", "statuses after", "flagged",
                              "median time before / after (ms)"], prow))
    if not args.no_plot:
        f, (ax,) = new_figure(1, width=7.0)
        x = np.arange(len(kinds))
        for k, (arm, dx) in enumerate((("before", -0.2), ("after", 0.2))):
            tot = [sum(c[arm]["outside"] for key, c in cells.items() if key.startswith(kind + "/"))
                   for kind in kinds]
            ax.bar(x + dx, tot, width=0.4, label=arm)
        ax.set_xticks(x, kinds, fontsize=7)
        ax.set_ylabel("successes with the truth outside the 95 % ellipsoid")
        ax.legend()
        save_figure(f, NAME, args.out)
    elapsed = time.perf_counter() - t_start
    write_report(NAME, args.out, "Overconfident poses near critical configurations (issue 13, item 4)",
                 argv, args, sections, figure=not args.no_plot, machine=machine, elapsed=elapsed)
    return {"cells": cells, "relative_orientation": ro, "false_alarms": fa}


if __name__ == "__main__":
    main()
