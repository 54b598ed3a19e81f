"""The Middlebury Motorcycle pair end to end: exact disparity pairs, SIFT matches with outliers.

Measured on the rectified, calibrated pair that scikit-image ships
(``relori.images.load_motorcycle``; true orientation ``R = I``, ``b = [1, 0, 0]``):

(1a) the five-point solver (``solve_five_point_batch``, ``--mode``) on ``--n``
     random 5-subsets of the ground-truth disparity correspondences
     (``disparity_correspondences``: left ``(x, y)`` <-> right ``(x - D, y)``,
     no vertical parallax at all): how often the truth is among the real
     and among the positive solutions, how many positive solutions there
     are, the spread of the recovered rotations, and every incomplete or
     missed instance;
(1b) ``relative_orientation`` on ``--sizes`` (20, 100, 1,000) random
     disparity correspondences: rotation error from the identity,
     baseline-direction error from the x axis, the variance factor and the
     chi-square test against the pixel quantisation (sigma = 1/sqrt(12) px);
     with two controls: right pixels rounded to whole pixels (horizontal
     quantisation, no effect on coplanarity), and both rows jittered by
     uniform +-0.5 px (vertical quantisation, which the test should accept);
(2)  SIFT matches at sub-pixel positions with the ratio test
     (``match_features``, ``--ratio``), labelled with the ground truth
     (``check_matches``), then ``relative_orientation(..., robust=True)``
     with ``--n-seeds`` seeds (and the first seed again, for
     reproducibility): errors, inlier ratio, subsets drawn, wrong matches
     rejected, correct ones kept, time; references: least squares on the
     ground-truth-correct matches only, and on all matches without the
     robust mode.

Writes ``motorcycle.md`` and ``motorcycle.png`` (matches on the image pair,
inliers and outliers in different colours, the epipolar lines of a few
points, the normalised residuals).

Usage::

    python -m studies.motorcycle [--n 200] [--sizes 20,100,1000] [--ratio 0.9]
        [--sigma-px 0.15] [--n-seeds 3] [--seed 0] [--workers 1]
"""

from __future__ import annotations

import functools
import sys
import time
from collections import Counter

import numpy as np

from relori import quaternion as quat
from relori import relative_orientation, solve_five_point_batch
from relori.fivepoint import MODES
from relori.coplanarity import triple_products, weights_ijcv
from relori.images import check_matches, disparity_correspondences, load_motorcycle, match_features
from relori.rays import from_pixels
from relori.robust import robust_orientation

from ._common import (Progress, child_seed, fraction_cell, int_seed, machine_description,
                      make_parser, markdown_table, median_ci, run_tasks, save_figure, write_report)

NAME = "motorcycle"
GT_TOL = 1e-8                      # rad: "the truth is among the solutions"
EXACT_TOL = 1e-12                  # rad: "near machine precision"
QUANT_PX = 1.0 / np.sqrt(12.0)     # std of a uniform +-0.5 px rounding error
TEST_ROT_DEG, TEST_BASE_DEG = 0.05, 1.0   # what tests/relori/test_images.py asserts
SENSITIVITY_PX = 0.10              # the issue's "about a tenth of a pixel", for a sensitivity run
# seed streams
_SUB, _SOLVE, _SAMPLE, _EST, _JITTER, _ROBUST = range(6)


def _angle(u, v):
    """Angle between vectors, accurate for small angles (atan2 of |u x v| and u . v)."""
    return float(np.arctan2(np.linalg.norm(np.cross(u, v)), np.dot(u, v)))


def _errors(res, pair):
    return (float(quat.angle_between(res.q, pair.q_true)), _angle(res.b, pair.b_true))


# --------------------------------------------------------------------------- part 1a
@functools.lru_cache(maxsize=1)
def _all_disparity_pairs():
    pair = load_motorcycle()
    return pair, disparity_correspondences(pair.disparity, pair.K_left, pair.K_right)


def _five_point_chunk(seed, c, lo, hi, mode):
    """Solve subsets [lo, hi) of the disparity correspondences in one batch."""
    pair, allc = _all_disparity_pairs()
    idx = np.stack([np.random.default_rng(child_seed(seed, _SUB, i)).choice(allc.n, 5, replace=False)
                    for i in range(lo, hi)])
    L, R = allc.rays.left[idx], allc.rays.right[idx]
    t = time.perf_counter()
    res = solve_five_point_batch(L, R, seed=np.random.default_rng(child_seed(seed, _SOLVE, c)), mode=mode)
    dt = time.perf_counter() - t
    out = []
    for k, r in enumerate(res):
        real = np.asarray(r.is_real, bool)
        pos = real & np.asarray(r.is_positive, bool)
        qr, br = r.q[real].real, r.b[real].real
        rot = quat.angle_between(qr, pair.q_true) if real.any() else np.array([np.inf])
        base = np.array([_angle(b, pair.b_true) for b in br]) if real.any() else np.array([np.inf])
        err = np.maximum(rot, base)
        j = int(np.argmin(err))
        pos_in_real = pos[real]
        qp = r.q[pos].real
        out.append(dict(
            i=lo + k, n_real=r.n_real, n_positive=r.n_positive, ok=r.status == "ok", message=r.message,
            rot=float(rot[j]), base=float(base[j]), truth_real=bool(err[j] < GT_TOL),
            truth_positive=bool(err[j] < GT_TOL and pos_in_real[j]),
            pos_angles=[float(a) for a in (2 * np.arccos(np.clip(np.abs(qp[:, 0]), 0, 1)))],
            left_px=allc.left_px[idx[k]].tolist()))
    return out, dt


def part_five_point(seed, n, chunk, workers, mode, quiet):
    tasks = [(seed, c, lo, min(lo + chunk, n), mode) for c, lo in enumerate(range(0, n, chunk))]
    prog = Progress(f"1a: five-point on {n} subsets, {len(tasks)} chunks", len(tasks), enabled=not quiet)
    t = time.perf_counter()
    parts = run_tasks(_five_point_chunk, tasks, workers, prog)
    prog.close()
    rows = sum((p[0] for p in parts), [])
    return dict(rows=rows, wall=time.perf_counter() - t, solve=sum(p[1] for p in parts), n=n, mode=mode)


# --------------------------------------------------------------------------- part 1b
def _fit(rays, sigma, seed, sigma_right=None):
    t = time.perf_counter()
    res = relative_orientation(rays, seed=seed, sigma=sigma, sigma_right=sigma_right,
                               leave_one_out=False)
    return res, time.perf_counter() - t


def _row_sigma(px, K, sigma_px):
    """Std (radians) of the ray direction perpendicular to the epipolar plane of a rectified
    pair for a row error of ``sigma_px``: ``sigma_px / (f sqrt(1 + y'^2) sqrt(1 + x'^2 + y'^2))``.

    With ``r = (x', y', 1)`` and the plane normal ``n ~ x^ x r = (0, -1, y')``, a row shift
    ``dy`` moves the unit ray by ``n . (0, dy / f, 0) / |r|`` along ``n``: less than ``dy / f``
    away from the principal point.
    """
    h = np.linalg.solve(K, np.column_stack([px, np.ones(len(px))]).T).T
    y = h[:, 1] / h[:, 2]
    return sigma_px / (K[1, 1] * np.sqrt(1 + y ** 2) * np.linalg.norm(h / h[:, 2:3], axis=1))


def part_sizes(seed, sizes, pair, quiet):
    f = pair.K_left[0, 0]
    sq = QUANT_PX / f
    out = []
    for k, n in enumerate(sizes):
        c = disparity_correspondences(pair.disparity, pair.K_left, pair.K_right, n=n,
                                      rng=child_seed(seed, _SAMPLE, k))
        s = int_seed(child_seed(seed, _EST, k))
        gen = np.random.default_rng(child_seed(seed, _JITTER, k))
        rounded = from_pixels(c.left_px, np.round(c.right_px), pair.K_left, pair.K_right)
        lj = c.left_px + np.c_[np.zeros(n), gen.uniform(-0.5, 0.5, n)]
        rj = c.right_px + np.c_[np.zeros(n), gen.uniform(-0.5, 0.5, n)]
        jittered = from_pixels(lj, rj, pair.K_left, pair.K_right)
        sj = (_row_sigma(lj, pair.K_left, QUANT_PX), _row_sigma(rj, pair.K_right, QUANT_PX))
        for case, rays, (sl, sr) in (("exact (ground-truth disparity)", c.rays, (sq, None)),
                                     ("control: right x rounded to whole pixels", rounded, (sq, None)),
                                     ("control: both rows jittered by U(-0.5, 0.5) px", jittered, sj)):
            if not quiet:
                print(f"[1b] n = {n}: {case}", file=sys.stderr, flush=True)
            res, dt = _fit(rays, sl, s, sr)
            rot, base = _errors(res, pair) if res.success else (np.nan, np.nan)
            out.append(dict(n=n, case=case, res=res, time=dt, rot=rot, base=base))
    return out


# --------------------------------------------------------------------------- part 2
def _robust(rays, sigma, seed):
    t = time.perf_counter()
    res = relative_orientation(rays, robust=True, seed=seed, sigma=sigma)
    return res, time.perf_counter() - t


def part_features(seed, pair, ratio, cross_check, sigma_px, n_seeds, quiet):
    f = pair.K_left[0, 0]
    sigma = sigma_px / f
    if not quiet:
        print("[2] SIFT features and matching", file=sys.stderr, flush=True)
    t = time.perf_counter()
    m = match_features(pair.left, pair.right, pair.K_left, pair.K_right, ratio=ratio,
                       cross_check=cross_check)
    t_match = time.perf_counter() - t
    chk = check_matches(m.left_px, m.right_px, pair.disparity)
    # the usual setting, for comparison: ratio 0.8 with the cross check
    if not quiet:
        print("[2] SIFT matching at ratio 0.8 with the cross check, for comparison", file=sys.stderr,
              flush=True)
    m08 = match_features(pair.left, pair.right, pair.K_left, pair.K_right, ratio=0.8, cross_check=True)
    usual = check_matches(m08.left_px, m08.right_px, pair.disparity).counts()
    vp = chk.vertical_parallax[chk.is_correct]
    noise = dict(mad=1.4826 * float(np.median(np.abs(vp - np.median(vp)))),
                 rms=float(np.sqrt(np.mean(vp ** 2))), mean=float(np.mean(vp)),
                 se=float(np.std(vp, ddof=1) / np.sqrt(len(vp))), median=float(np.median(vp)),
                 n=int(len(vp)))
    runs = []
    seeds = [int_seed(child_seed(seed, _ROBUST, k)) for k in range(n_seeds)]
    for k, s in enumerate(seeds + seeds[:1]):
        if not quiet:
            print(f"[2] robust estimation, seed {s}" + (" (again)" if k == n_seeds else ""),
                  file=sys.stderr, flush=True)
        res, dt = _robust(m.rays, sigma, s)
        runs.append(dict(seed=s, res=res, time=dt, repeat=k == n_seeds, sigma_px=sigma_px))
    if not quiet:
        print(f"[2] robust estimation, seed {seeds[0]}, sigma {SENSITIVITY_PX} px", file=sys.stderr,
              flush=True)
    res, dt = _robust(m.rays, SENSITIVITY_PX / f, seeds[0])
    runs.append(dict(seed=seeds[0], res=res, time=dt, repeat=True, sigma_px=SENSITIVITY_PX))
    if not quiet:
        print(f"[2] robust estimation, seed {seeds[0]}, no sigma (estimated)", file=sys.stderr, flush=True)
    res, dt = _robust(m.rays, None, seeds[0])
    runs.append(dict(seed=seeds[0], res=res, time=dt, repeat=True, sigma_px=None))
    first, again = runs[0]["res"], runs[n_seeds]["res"]
    same = bool(np.array_equal(first.q, again.q) and np.array_equal(first.inliers, again.inliers)
                and np.array_equal(first.subsets, again.subsets))
    if not quiet:
        print("[2] references: least squares on the correct matches / on all matches",
              file=sys.stderr, flush=True)
    ref_ok, t_ok = _fit(m.rays.subset(chk.is_correct), sigma, seeds[0])
    ref_all, t_all = _fit(m.rays, sigma, seeds[0])
    # (2b) relori.robust's estimator on the same matches, given sigma and given none (the
    # noise scale estimated from the data)
    new = []
    for label, sg in ((f"sigma = {sigma_px} px / f given", sigma), ("no sigma (scale estimated)", None)):
        if not quiet:
            print(f"[2b] relori.robust.robust_orientation, {label}", file=sys.stderr, flush=True)
        t = time.perf_counter()
        r = robust_orientation(m.rays.left, m.rays.right, sigma=sg, seed=seeds[0])
        new.append(dict(label=label, res=r, time=time.perf_counter() - t))
    return dict(m=m, chk=chk, noise=noise, usual=usual, runs=runs, same=same, t_match=t_match, sigma=sigma,
                ref_ok=(ref_ok, t_ok), ref_all=(ref_all, t_all), ratio=ratio, cross_check=cross_check,
                new=new)


# --------------------------------------------------------------------------- report
def _e(x):
    return "—" if x is None or not np.isfinite(x) else f"{x:.2e}"


def _sec(t):
    """A duration in s or ms."""
    return f"{t:.2f} s" if t >= 1 else f"{1e3 * t:.0f} ms"


def _deg(x):
    return "—" if x is None or not np.isfinite(x) else f"{np.degrees(x):.4f}°"


def _chi(res):
    if res is None or res.best is None or res.chi2_passed is None:
        return "—"
    return (f"T = {res.chi2:.3g}, dof {res.chi2_dof}, p = {res.chi2_pvalue:.2g} "
            f"({'passed' if res.chi2_passed else 'rejected'})")


def _stability(rep):
    return "stable" if rep.converged else f"not stable after {rep.reestimations} re-estimations"


def _classes(chk, inl):
    c = {}
    for key, mask in (("off", chk.is_off_epipolar), ("correct", chk.is_correct),
                      ("onwrong", chk.is_on_epipolar_wrong)):
        c[key] = (int(np.sum(inl & mask)), int(mask.sum()))
    return c


def _report(args, argv, fp, sizes, feat, pair, machine, elapsed):
    f = pair.K_left[0, 0]
    rows = fp["rows"]
    n1 = len(rows)
    k_real = sum(r["truth_real"] for r in rows)
    k_pos = sum(r["truth_positive"] for r in rows)
    k_ok = sum(r["ok"] for r in rows)
    hit = [r for r in rows if r["truth_real"]]
    rot = np.array([r["rot"] for r in hit]) if hit else np.array([np.nan])
    base = np.array([r["base"] for r in hit]) if hit else np.array([np.nan])
    med_r, (lo_r, hi_r) = median_ci(rot)
    med_b, (lo_b, hi_b) = median_ci(base)
    summary = []
    c = fraction_cell(k_real, n1)
    summary.append(("1a: truth among the real five-point solutions (angle < 1e-8)",
                    "all (exact data)", c[0], c[1], "met" if k_real == n1 else
                    f"not met ({n1 - k_real} missed, listed below)"))
    c = fraction_cell(k_pos, n1)
    summary.append(("1a: truth among the positive solutions", "all", c[0], c[1],
                    "met" if k_pos == n1 else f"not met ({n1 - k_pos} missed)"))
    c = fraction_cell(k_ok, n1)
    summary.append(("1a: 20 distinct non-singular solutions (status ok)", "all", c[0], c[1],
                    "met" if k_ok == n1 else f"not met ({n1 - k_ok} incomplete, listed below)"))
    summary.append(("1a: rotation error of the recovered (nearest) solution, median",
                    "near machine precision", f"{_e(med_r)} rad (max {_e(np.max(rot))})",
                    f"[{_e(lo_r)}, {_e(hi_r)}]", "met" if hi_r < EXACT_TOL else "not met"))
    summary.append(("1a: baseline-direction error of that solution, median", "near machine precision",
                    f"{_e(med_b)} rad (max {_e(np.max(base))})", f"[{_e(lo_b)}, {_e(hi_b)}]",
                    "met" if hi_b < EXACT_TOL else "not met"))
    for s in sizes:
        if not s["case"].startswith("exact"):
            continue
        worst = max(s["rot"], s["base"])
        summary.append((f"1b: n = {s['n']}: rotation / baseline error", f"near machine precision "
                        f"(< {EXACT_TOL:g} rad)", f"{_e(s['rot'])} / {_e(s['base'])} rad", "—",
                        "met" if worst < EXACT_TOL else "not met"))
    for s in sizes:
        if s["case"].startswith("exact"):
            r = s["res"]
            summary.append((f"1b: n = {s['n']}: chi-square against the quantisation "
                            f"(sigma = 1/sqrt(12) px)", "rejected on the low side: errors far "
                            "below the quantisation", _chi(r), "—",
                            "met" if (r.chi2_passed is False and r.chi2 < r.chi2_dof) else "not met"))
    for s in sizes:
        if s["case"].startswith("control: both rows"):
            r = s["res"]
            summary.append((f"1b: n = {s['n']}: control with rows jittered by U(-0.5, 0.5) px",
                            "chi-square accepted", _chi(r), "—",
                            "met" if r.chi2_passed else "not met"))
    m, chk, runs = feat["m"], feat["chk"], feat["runs"]
    cnt = chk.counts()
    c = fraction_cell(cnt["off_epipolar"], m.n)
    summary.append(("2: SIFT matches off the epipolar line (|vertical parallax| > 1 px): wrong",
                    "a realistic share", c[0], c[1], "measured"))
    nz = feat["noise"]
    summary.append(("2: noise of the correct matches per image (MAD of the vertical parallax / sqrt 2)",
                    "about 0.1 px (issue 8)", f"{nz['mad'] / np.sqrt(2):.3f} px (RMS "
                    f"{nz['rms'] / np.sqrt(2):.3f} px)", "—", "measured"))
    main = [r for r in runs if not r["repeat"]]
    sens = next(r["res"] for r in runs if r["sigma_px"] == SENSITIVITY_PX)   # (not the no-sigma run)
    rmax = max(_errors(r["res"], pair)[0] if r["res"].success else np.inf for r in main)
    bmax = max(_errors(r["res"], pair)[1] if r["res"].success else np.inf for r in main)
    summary.append((f"2: robust: rotation error from the identity (worst of {len(main)} seeds)",
                    f"a small angle (test: < {TEST_ROT_DEG}°)", _deg(rmax), "—",
                    "met" if np.degrees(rmax) < TEST_ROT_DEG else "not met"))
    summary.append((f"2: robust: baseline-direction error from the x axis (worst of {len(main)} seeds)",
                    f"a small angle (test: < {TEST_BASE_DEG}°)", _deg(bmax), "—",
                    "met" if np.degrees(bmax) < TEST_BASE_DEG else "not met"))
    cl = _classes(chk, main[0]["res"].inliers)
    rej = cl["off"][1] - cl["off"][0]
    c = fraction_cell(rej, cl["off"][1])
    summary.append(("2: robust: wrong matches off the epipolar line rejected (first seed)",
                    "most (test: > 98%)", c[0], c[1], "met" if cl["off"][1] and rej / cl["off"][1] > 0.98
                    else "not met"))
    c = fraction_cell(*cl["correct"])
    summary.append(("2: robust: correct matches kept (first seed)", "most (test: > 85%)", c[0], c[1],
                    "met" if cl["correct"][1] and cl["correct"][0] / cl["correct"][1] > 0.85 else "not met"))
    summary.append(("2: robust: same seed, same result (q, inliers, subsets)", "yes",
                    "yes" if feat["same"] else "no", "—", "met" if feat["same"] else "not met"))
    times = [r["time"] for r in main]
    summary.append(("2: robust: time per estimate (median over seeds)", "<= 0.5 s (issue 11)",
                    _sec(float(np.median(times))), "—", "met" if np.median(times) <= 0.5 else "not met"))
    table = markdown_table(["quantity", "claimed / target", "measured", "95% interval", "verdict"], summary)

    # ---- 1a details
    npos = Counter(r["n_positive"] for r in rows)
    nreal = Counter(r["n_real"] for r in rows)
    pos_ang = np.concatenate([r["pos_angles"] for r in rows]) if rows else np.zeros(0)
    wrong_pos = np.array([a for r in rows for a in r["pos_angles"] if a > GT_TOL])
    t1a = markdown_table(
        ["", *[str(k) for k in sorted(nreal)]],
        [["real solutions per subset: subsets", *[nreal[k] for k in sorted(nreal)]]])
    t1a_pos = markdown_table(
        ["", *[str(k) for k in sorted(npos)]],
        [["positive solutions per subset: subsets", *[npos[k] for k in sorted(npos)]]])
    spread = (f"Rotation angles of all {len(pos_ang)} positive solutions (angle of R from the identity): "
              f"{int(np.sum(pos_ang <= GT_TOL))} at the truth (< 1e-8 rad), the other "
              f"{len(wrong_pos)} spread over "
              + (f"{np.degrees(wrong_pos.min()):.2f}°–{np.degrees(wrong_pos.max()):.2f}° (median "
                 f"{np.degrees(np.median(wrong_pos)):.2f}°)" if len(wrong_pos) else "nothing")
              + ": a five-point subset has several positive exact solutions, so the truth cannot "
              "be singled out from five pairs alone; the spread of the recovered (nearest) "
              f"rotation is median {_e(med_r)} rad, 95% of subsets below "
              f"{_e(float(np.quantile(rot, 0.95)))} rad, worst {_e(float(np.max(rot)))} rad.")
    miss = [r for r in rows if not (r["truth_real"] and r["ok"])]
    if miss:
        missed = ("Subsets that missed the truth or were incomplete (never silent): index i "
                  "(reproduce with `studies.motorcycle._five_point_chunk`), left pixels, status, "
                  "nearest real solution:\n\n" + markdown_table(
                      ["i", "left pixels (x, y)", "n_real", "n_positive", "status", "rotation error",
                       "baseline error", "truth among real"],
                      [(r["i"], "; ".join(f"({x:.0f}, {y:.0f})" for x, y in r["left_px"]), r["n_real"],
                        r["n_positive"], "ok" if r["ok"] else r["message"], _e(r["rot"]), _e(r["base"]),
                        "yes" if r["truth_real"] else "no") for r in miss]))
    else:
        missed = "Every subset was complete and had the truth among its positive solutions."

    # ---- 1b details
    r1b = []
    for s in sizes:
        r = s["res"]
        if r.best is None:
            r1b.append((s["n"], s["case"], r.message, "—", "—", "—", "—", "—", f"{s['time']:.1f} s"))
            continue
        vf = r.variance_factor
        rms_px = np.sqrt(vf) * QUANT_PX if np.isfinite(vf) else np.nan
        std_rot = float(np.linalg.norm(r.std[3:]))
        r1b.append((s["n"], s["case"], _e(s["rot"]), _e(s["base"]), f"{std_rot:.1e}", f"{vf:.3g}",
                    f"{rms_px:.2g}", _chi(r), f"{s['time']:.1f} s"))
    t1b = markdown_table(["n", "pairs", "rotation error (rad)", "baseline error (rad)",
                          "formal std of rotation (rad)", "variance factor (units of sigma^2)",
                          "RMS error (px per image equivalent)", "chi-square test", "time"], r1b)

    # ---- 2 details
    t2m = markdown_table(
        ["SIFT matches", "count", "share"],
        [("all (ratio test " + f"{feat['ratio']}, cross check {'on' if feat['cross_check'] else 'off'})",
          m.n, "1.000"),
         ("correct (|vertical parallax| <= 1 px and disparity error <= 1 px)", cnt["correct"],
          f"{cnt['correct'] / m.n:.3f}"),
         ("wrong, off the epipolar line (|vertical parallax| > 1 px): detectable",
          cnt["off_epipolar"], f"{cnt['off_epipolar'] / m.n:.3f}"),
         ("wrong, on the epipolar line (disparity error > 1 px): undetectable by relative orientation",
          cnt["on_epipolar_wrong"], f"{cnt['on_epipolar_wrong'] / m.n:.3f}"),
         ("on the epipolar line, no ground truth there", cnt["unknown_on_epipolar"],
          f"{cnt['unknown_on_epipolar'] / m.n:.3f}")])
    r2 = []
    for r in runs:
        res = r["res"]
        rep = res.robust
        ro, bo = _errors(res, pair) if res.success else (np.nan, np.nan)
        cl = _classes(chk, res.inliers)
        label = str(r["seed"])
        if r["sigma_px"] is None:
            sg = res.sigma_estimated
            label += (f" (no sigma: estimated {sg * pair.K_left[0, 0]:.3f} px)" if sg is not None
                      else " (no sigma)")
        elif r["sigma_px"] != args.sigma_px:
            label += f" (sigma {r['sigma_px']} px)"
        elif r["repeat"]:
            label += " (again)"
        r2.append((label, res.status,
                   f"{rep.n_subsets} / {rep.n_batches} / {rep.n_hypotheses}",
                   f"{rep.required_subsets}", f"{rep.n_inliers} ({100 * rep.inlier_ratio:.1f}%)",
                   "yes" if rep.converged else f"no ({rep.reestimations})",
                   _deg(ro), _deg(bo), f"{res.variance_factor:.3f}", _chi(res),
                   f"{cl['off'][1] - cl['off'][0]}/{cl['off'][1]}", f"{cl['correct'][0]}/{cl['correct'][1]}",
                   f"{cl['onwrong'][0]}/{cl['onwrong'][1]}", f"{_sec(r['time'])} "
                   f"({_sec(res.timings['five_point'])} five-point)"))
    for label, (res, dt) in (("least squares on the correct matches only (reference)", feat["ref_ok"]),
                             ("least squares on all matches, not robust", feat["ref_all"])):
        ro, bo = _errors(res, pair) if res.success else (np.nan, np.nan)
        used = f"{res.best.n} (all used)" if res.best else f"none: {res.message}"
        r2.append((label, res.status, "—", "—", used, "—", _deg(ro), _deg(bo),
                   f"{res.variance_factor:.3f}" if res.best else "—", _chi(res), "—", "—", "—",
                   f"{dt:.1f} s"))
    r3 = []
    for r in feat["new"]:
        res = r["res"]
        ro, bo = _errors(res, pair)
        cl = _classes(chk, res.inliers)
        r3.append((r["label"], f"{res.status} ({'success' if res.success else 'not a success'})",
                   f"{res.n_iterations} (needed {res.required_iterations})",
                   f"{res.n_inliers} ({100 * res.inlier_ratio:.1f}%)", _deg(ro), _deg(bo),
                   f"{res.scale:.3g}", f"{cl['off'][1] - cl['off'][0]}/{cl['off'][1]}",
                   f"{cl['correct'][0]}/{cl['correct'][1]}", f"{cl['onwrong'][0]}/{cl['onwrong'][1]}",
                   _sec(r["time"])))
    t3 = markdown_table(["relori.robust.robust_orientation", "status", "subsets", "inliers",
                         "rotation error", "baseline error", "noise scale (units of sigma)",
                         "off-epipolar rejected", "correct kept", "on-epipolar wrong kept", "time"], r3)
    t2 = markdown_table(["seed", "status", "subsets / batches / hypotheses", "subsets needed",
                         "inliers", "inlier set stable (re-estimations)", "rotation error",
                         "baseline error", "variance factor", "chi-square (inliers)",
                         "off-epipolar rejected", "correct kept", "on-epipolar wrong kept", "time"], r2)
    res0 = main[0]["res"]
    std_b = np.degrees(np.linalg.norm(res0.std[:3]))
    std_bz = np.degrees(res0.std[2])
    std_w = np.degrees(np.linalg.norm(res0.std[3:]))
    ro0, bo0 = _errors(res0, pair)
    inl = res0.inliers
    z_true = _normalised_truth(m.rays, pair, feat["sigma"])
    dchi = float(np.sum(z_true[inl] ** 2) - res0.error)
    notes = [
        "## Notes",
        "",
        f"- **Truth.** The pair is rectified: the right camera has the left one's orientation and "
        f"sits {pair.baseline:g} mm along the left camera's +x axis, so in relori's conventions "
        "(`P_r = R P_l - b`, `b` in the right frame from the left centre to the right one) "
        "`R = I` and `b = [1, 0, 0]`. `tests/relori/test_images.py` checks the sign on a "
        "synthetic rectified scene (with `b = +x` every point has positive distances along both "
        "rays, with `-x` negative ones) and the disparity convention on the images (left `(x, y)` "
        "matches right `(x - D, y)`; missing disparities are `inf`, not NaN as the scikit-image "
        "docstring says).",
        "- **Why the disparity pairs are exact.** Both pixels of a pair are on the same integer "
        "row and both cameras have the same `f` and `cy`, so `l` and `r` have the same `y/z` and "
        "`[b l r] = l_y r_z - l_z r_y = 0` for `b = x`, `R = I`, whatever the disparity (which "
        "only sets the depth). The rounding of right x to whole pixels changes nothing "
        "(first control); vertical quantisation does (second control), and the chi-square test "
        "should then accept the fit.",
        f"- **Why the chi-square test rejects the exact pairs.** With sigma = 1/sqrt(12) px = "
        f"{QUANT_PX / f:.2e} rad the statistic is some 25 orders of magnitude below its degrees "
        "of freedom: the two-sided test rejects on the low side, which is its correct verdict — "
        "the residuals are rounding errors of double precision, not pixel quantisation.",
        f"- **The SIFT estimate and the calibration.** First seed: rotation error {_deg(ro0)} "
        f"(formal std {std_w:.4f}°), baseline-direction error {_deg(bo0)} (formal std "
        f"{std_b:.3f}°). The correct matches have a mean vertical parallax of "
        f"{nz['mean']:+.3f} ± {nz['se']:.3f} px (median {nz['median']:+.3f} px): a systematic "
        "vertical offset between the two images of a few hundredths of a pixel (a quarter of a "
        "pixel at the full resolution), which the estimate absorbs as a small rotation about x. "
        "On the inliers, the truth fits worse than the estimate by Δχ² = "
        f"{dchi:.0f} (5 degrees of freedom: 11 at the 5% level), so the data themselves reject "
        "the exact truth at this precision: a systematic error of the images as SIFT locates "
        "features in them (the published rectification, or the feature positions; this run "
        "cannot tell which), not of the estimator — least squares on the ground-truth-correct "
        "matches alone gives errors of the same size (table above). Errors common to both "
        "cameras' intrinsics (f, cx, cy, e.g. the down-sampled principal point) cannot cause "
        "it: they leave corresponding rows equal. The baseline error is mostly along z "
        f"(b = {np.array2string(res0.b, precision=5)}), its least well-determined component "
        f"(formal std {std_bz:.3f}°).",
        f"- **Matches.** SIFT (scikit-image, sub-pixel `positions`) found {m.n} matches in "
        f"{feat['t_match']:.1f} s with the ratio test at {feat['ratio']} "
        f"and{' ' if feat['cross_check'] else ' no '}cross check, chosen to leave a realistic share of "
        f"wrong matches: the usual ratio 0.8 with the cross check gives {feat['usual']['n']} matches "
        f"of which only {feat['usual']['off_epipolar']} "
        f"({100 * feat['usual']['off_epipolar'] / feat['usual']['n']:.1f}%) are off the epipolar line. "
        "Wrong matches on the epipolar line (repeated texture along a row) satisfy the "
        "coplanarity condition exactly: no relative-orientation method can reject them, and "
        "they are counted separately.",
        f"- **Robust mode settings.** msac cost, threshold 3 sigma with sigma = {args.sigma_px} px "
        f"per image, between the MAD ({nz['mad'] / np.sqrt(2):.3f} px) and the RMS "
        f"({nz['rms'] / np.sqrt(2):.3f} px) of the correct matches' vertical parallax per image: "
        "their distribution has heavier tails than a Gaussian. With sigma = "
        f"{SENSITIVITY_PX} px (its row in the table) the run "
        + (f"drew {sens.robust.n_subsets} subsets, kept {100 * sens.inlier_ratio:.1f}% of the "
           f"matches, its inlier set was {_stability(sens.robust)} "
           f"and the chi-square test {'passed' if sens.chi2_passed else 'failed'}."
           if sens.success else f"failed: {sens.message}.")
        + " Confidence 0.99, batches of 16 subsets, the five-point solver's default mode "
        "(parameter: 10 paths per subset).",
        f"- **Time.** Of the first seed's robust estimate ({_sec(main[0]['time'])}), five-point solving "
        f"took {_sec(main[0]['res'].timings['five_point'])} (column 'time'); 1a solved "
        f"{n1} subsets in {_sec(fp['solve'])} of solver time ({n1 / max(fp['solve'], 1e-9):.0f} "
        f"subsets/s, mode {fp['mode']}, chunks of {args.chunk}). The machine is shared (load "
        "averages above), so times are upper bounds.",
    ]
    sections = ["## Results", table,
                "## 1(a) The five-point solver on random 5-subsets of the disparity correspondences",
                f"{n1} subsets, each five distinct pixels with ground-truth disparity drawn at random "
                "from the whole map; truth = `R = I`, `b = [1, 0, 0]`.", t1a, t1a_pos, spread, missed,
                "## 1(b) `relative_orientation` on disparity correspondences",
                "Seeds five-point (default), IJCV weights with sigma = 1/sqrt(12) px / f for both "
                "rays (for the jittered rows: the exact per-ray standard deviation perpendicular to "
                "the epipolar plane of a 1/sqrt(12) px row error, up to 12% less than "
                "1/sqrt(12) px / f away from the principal point), no leave-one-out. The variance "
                "factor is in units of sigma² (1 for quantisation-sized errors); its square root "
                "times 1/sqrt(12) px is the RMS error in pixels per image. The jittered rows' "
                "errors are uniform, not Gaussian, so their statistic varies less than a "
                "chi-square variable (variance 0.8 instead of 2 per degree of freedom for "
                "uniform errors in one image): the two-sided test is conservative for them.",
                t1b,
                "## 2. SIFT matches with outliers, robust estimation", t2m,
                f"Robust mode: `relative_orientation(rays, robust=True, seed=s, sigma={args.sigma_px} px / f)`.",
                t2,
                "## 2(b) `relori.robust.robust_orientation` with and without sigma",
                "The same matches and the first seed, through the robust estimator of issue 13 "
                "(MSAC marginalised over the noise scale, SPRT, local optimisation): once given "
                f"sigma = {args.sigma_px} px / f, once given no sigma, so that the noise scale is "
                "estimated from the data.", t3,
                "\n".join(notes)]
    return write_report(NAME, args.out, "The Middlebury Motorcycle pair: exact disparities, "
                        "SIFT matches, robust estimation", argv, args, sections,
                        figure=not args.no_plot, machine=machine, elapsed=elapsed)


def _normalised_truth(rays, pair, sigma):
    t = triple_products(rays, pair.q_true, pair.b_true)
    w = weights_ijcv(rays, pair.q_true, pair.b_true, sigma, sigma)
    return np.sqrt(w) * t


# --------------------------------------------------------------------------- figure
def _plot(args, pair, feat):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.gridspec import GridSpec

    m, chk = feat["m"], feat["chk"]
    res = feat["runs"][0]["res"]
    inl = res.inliers
    H, W = pair.disparity.shape
    both = np.concatenate([pair.left, pair.right], axis=1)
    fig = plt.figure(figsize=(15, 10))
    gs = GridSpec(2, 3, figure=fig, height_ratios=[1, 0.75], width_ratios=[1, 1, 0.8],
                  hspace=0.12, wspace=0.25)
    ax1 = fig.add_subplot(gs[0, :])
    ax1.imshow(both)
    gen = np.random.default_rng(0)
    shown = {}
    for label, mask, color, cap in (("inliers", inl, "lime", 150), ("outliers", ~inl, "magenta", 150)):
        idx = np.flatnonzero(mask)
        if len(idx) > cap:
            idx = np.sort(gen.choice(idx, cap, replace=False))
        shown[label] = (len(idx), int(mask.sum()))
        for i in idx:
            ax1.plot([m.left_px[i, 0], m.right_px[i, 0] + W], [m.left_px[i, 1], m.right_px[i, 1]],
                     "-", color=color, lw=0.7, alpha=0.8)
    ax1.plot([], [], "-", color="lime", label=f"inliers ({shown['inliers'][0]} of {shown['inliers'][1]} drawn)")
    ax1.plot([], [], "-", color="magenta", label=f"outliers ({shown['outliers'][0]} of {shown['outliers'][1]} drawn)")
    ax1.legend(loc="lower right", fontsize=8)
    ax1.set_axis_off()
    ro, bo = _errors(res, pair)
    ax1.set_title(f"SIFT matches (ratio {feat['ratio']}), robust estimate: {res.robust.n_inliers}/{m.n} "
                  f"inliers; rotation error {np.degrees(ro):.4f}°, baseline error {np.degrees(bo):.3f}°",
                  fontsize=10)
    # epipolar lines of a few inliers, in both images, from the estimated E
    ax2 = fig.add_subplot(gs[1, :2])
    ax2.imshow(both)
    Fm = np.linalg.inv(pair.K_right).T @ res.E @ np.linalg.inv(pair.K_left)
    cand = np.flatnonzero(inl)
    order = cand[np.argsort(m.left_px[cand, 1])]
    pick = order[np.linspace(0, len(order) - 1, 8).astype(int)]
    colors = plt.cm.tab10(np.arange(len(pick)))
    xs = np.array([0.0, W - 1.0])
    for c, i in zip(colors, pick):
        xl = np.array([*m.left_px[i], 1.0])
        xr = np.array([*m.right_px[i], 1.0])
        lr = Fm @ xl           # line in the right image: lr . (x, y, 1) = 0
        ll = Fm.T @ xr         # line in the left image
        ax2.plot(xs + W, -(lr[0] * xs + lr[2]) / lr[1], "-", color=c, lw=1)
        ax2.plot(xs, -(ll[0] * xs + ll[2]) / ll[1], "-", color=c, lw=1)
        ax2.plot(m.left_px[i, 0], m.left_px[i, 1], "o", mfc="none", mec=c, ms=9, mew=1.5)
        ax2.plot(m.right_px[i, 0] + W, m.right_px[i, 1], "o", mfc="none", mec=c, ms=9, mew=1.5)
    ax2.set_xlim(0, 2 * W)
    ax2.set_ylim(H, 0)
    ax2.set_axis_off()
    ax2.set_title("epipolar lines of 8 matched points from the estimated E (left: F^T x_r, "
                  "right: F x_l); rectified, so nearly horizontal", fontsize=10)
    ax3 = fig.add_subplot(gs[1, 2])
    z = res.robust.residuals
    zc = np.clip(np.where(np.isfinite(z), z, 20), -20, 20)
    bins = np.linspace(-20, 20, 81)
    for label, mask, color in (("correct (ground truth)", chk.is_correct, "tab:green"),
                               ("wrong, off the epipolar line", chk.is_off_epipolar, "tab:red"),
                               ("wrong, on the epipolar line", chk.is_on_epipolar_wrong, "tab:orange")):
        ax3.hist(zc[mask], bins=bins, color=color, alpha=0.6, label=f"{label} ({int(mask.sum())})")
    thr = res.robust.options.threshold
    ax3.axvspan(-thr, thr, color="gray", alpha=0.25, label=f"inlier band |z| <= {thr:g}")
    ax3.set_yscale("log")
    ax3.set_xlabel("normalised coplanarity error z = sqrt(w) e at the estimate\n"
                   "(clipped at ±20; behind a camera: +20)")
    ax3.set_ylabel("matches")
    ax3.legend(fontsize=7)
    ax3.set_title("residuals by ground-truth class", fontsize=10)
    return save_figure(fig, NAME, args.out)


# --------------------------------------------------------------------------- main
def _sizes(s):
    vals = [int(v) for v in s.split(",") if v.strip()]
    if not vals or min(vals) < 5:
        raise ValueError("--sizes must be a comma-separated list of integers >= 5")
    return vals


def parser():
    """The command-line options."""
    p = make_parser(NAME, __doc__.split("\n\n")[0], n_default=200,
                    n_help="random 5-subsets of the disparity correspondences for part 1a",
                    workers_default=1)
    p.add_argument("--sizes", type=_sizes, default=[20, 100, 1000],
                   help="numbers of disparity correspondences for part 1b (default 20,100,1000)")
    p.add_argument("--chunk", type=int, default=50, help="subsets per batch in part 1a (default 50)")
    p.add_argument("--mode", default="parameter", choices=MODES,
                   help="five-point mode in part 1a (default 'parameter', the solver's default)")
    p.add_argument("--ratio", type=float, default=0.9, help="SIFT ratio test (default 0.9)")
    p.add_argument("--cross-check", action="store_true", help="mutual nearest neighbours only")
    p.add_argument("--sigma-px", type=float, default=0.15,
                   help="ray-direction standard deviation per image for the robust mode, px (default 0.15)")
    p.add_argument("--n-seeds", type=int, default=3, help="robust runs with different seeds (default 3)")
    return p


def main(argv=None) -> dict:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser().parse_args(argv)
    t0 = time.perf_counter()
    machine = machine_description()
    pair = load_motorcycle()
    fp = part_five_point(args.seed, args.n, args.chunk, args.workers, args.mode, args.quiet)
    sizes = part_sizes(args.seed, args.sizes, pair, args.quiet)
    feat = part_features(args.seed, pair, args.ratio, args.cross_check, args.sigma_px,
                         max(1, args.n_seeds), args.quiet)
    elapsed = time.perf_counter() - t0
    md = _report(args, argv, fp, sizes, feat, pair, machine, elapsed)
    png = None if args.no_plot else _plot(args, pair, feat)
    rows = fp["rows"]
    main_runs = [r for r in feat["runs"] if not r["repeat"]]
    r0 = main_runs[0]["res"]
    ro, bo = _errors(r0, pair) if r0.success else (np.nan, np.nan)
    cl = _classes(feat["chk"], r0.inliers)
    return dict(
        markdown=md, figure=png, n=len(rows), truth_real=sum(r["truth_real"] for r in rows),
        truth_positive=sum(r["truth_positive"] for r in rows), complete=sum(r["ok"] for r in rows),
        sizes={(s["n"], s["case"]): (s["rot"], s["base"]) for s in sizes},
        robust_success=r0.success, rotation_error=ro, baseline_error=bo,
        inlier_ratio=r0.inlier_ratio, n_subsets=r0.robust.n_subsets, same_seed_same_result=feat["same"],
        off_epipolar_rejected=(cl["off"][1] - cl["off"][0], cl["off"][1]),
        correct_kept=cl["correct"], n_matches=feat["m"].n, robust_time=main_runs[0]["time"],
        no_sigma={r["label"]: dict(success=r["res"].success, errors=_errors(r["res"], pair),
                                   off_epipolar_rejected=int(np.sum(~r["res"].inliers & feat["chk"].is_off_epipolar)),
                                   time=r["time"]) for r in feat["new"]})


if __name__ == "__main__":
    r = main()
    print(f"wrote {r['markdown']}" + (f" and {r['figure']}" if r["figure"] else ""))
