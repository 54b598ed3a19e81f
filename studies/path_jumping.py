"""Path jumping: how often the tracker jumps, whether repair catches it, and what it costs (issue 7 item 2).

Horn (Rev §3): continuation "suffers path jumping unless the path is followed
with impractically tight tolerances".  Measured, all in one run, over ``--n``
five-point instances of totally random rays (``random_rays(5)``), solved by
``solve_five_point_batch`` in its default mode (``--mode``, default
``"parameter"``: 10 tracked paths and their swaps):

(a) for the tracker presets (``DEFAULT``, ``FAST``, ``CONSERVATIVE``, read
    from ``homotopy.tracker``), a tighter setting, looser ones (one knob at a
    time from ``DEFAULT``: ``target_correction`` with ``max_correction``,
    ``max_correction`` alone, ``max_contraction`` 0.5 and 0.9), the other
    predictors (``taylor3``, ``taylor2``, and ``euler`` both with step
    settings suited to its first-order error -- ``target_correction`` 3e-2
    and ``max_correction`` 0.2, for about DEFAULT's steps -- and with
    DEFAULT's), and a "loosest" combination chosen to provoke jumps (so that
    the repair is exercised), each instance solved with
    ``options=SolverOptions(tracker=T)``: the first pass with ``T``, suspected
    jumps and unfinished paths re-tracked with ``CONSERVATIVE``, then up to
    two rounds with a fresh gamma (``homotopy/solve.py``).  Counted: the
    instances with a jump detected on the first pass (``jumps_detected >
    0``), with fewer than 20 distinct non-singular solutions on the first pass
    (``first_pass_distinct < 20``: jumps or paths that ended without a
    verdict), the instances the repair re-tracked, those the ``CONSERVATIVE``
    re-track alone completed (the rest needed the fresh-gamma rounds), every
    detected jump repaired, and the solutions missed with and without repair
    -- fewer than 20 distinct non-singular solutions, counted from the
    solutions themselves, and cross-checked against a reference solve of the
    same instance (``CONSERVATIVE`` + repair in ``"linear_product"`` mode: 20
    paths from an independent random start system and gamma): how many of its
    20 solutions, and of its real ones, the result lacks; a result that
    reports ``status == "ok"`` but lacks one is a *silent* miss (after repair:
    the repair failed unnoticed; without repair: the jump test missed an
    error, which no repair could then catch);
(b) the cost of repair, in tracker steps (``FivePointResult.n_steps``:
    accepted + rejected steps over every pass -- first pass, re-tracking,
    fresh-gamma rounds and endgames -- and every tracked path; deterministic)
    and process CPU time, against the first pass alone: with repair as
    above; without repair the first pass is run with
    ``SolverOptions(tracker=T, retrack=replace(T, max_steps=1),
    max_repair_rounds=0)``, which re-tracks every suspected path for exactly
    one step (marking it ``max_steps``), so its steps minus the marked paths
    are the first pass's exactly, and its CPU time is the first pass's plus
    that one-step call; the first-pass *results* of the suspected instances
    come from ``SolverOptions(tracker=T, retrack=T, max_repair_rounds=0)``
    on them alone (its re-track repeats the first pass exactly), and
    ``SolverOptions(tracker=T, max_repair_rounds=0)`` on them gives the
    result of the ``CONSERVATIVE`` re-track alone;
(c) "impractically tight tolerances": the cost of tracking with
    ``CONSERVATIVE`` (and the tighter setting) on the first pass against
    ``DEFAULT`` + repair, set beside the reliability each reaches.

Every solve runs the compiled tracker on one thread (``threads=1``; the
parallelism is ``--workers`` processes).  Times are ratios of CPU seconds
measured in the same chunk of instances by the same process, one setting
after the other (paired); every chunk is one batch of ``--chunk`` instances
with its own seeds, so the counts do not depend on ``--workers``.

Usage::

    python -m studies.path_jumping [--n 3000] [--chunk 50] [--seed 0] [--workers 2]
        [--settings DEFAULT,loosest,...] [--mode parameter]
"""

from __future__ import annotations

import sys
import time
from dataclasses import fields, replace

import numpy as np

from homotopy import CONSERVATIVE, DEFAULT, FAST, SolverOptions, TrackerOptions
from relori import random_rays, solve_five_point_batch

from ._common import (Progress, child_seed, fraction_cell, int_seed, machine_description,
                      markdown_table, median_ci, make_parser, new_figure, run_tasks, save_figure,
                      wilson, write_report)

NAME = "path_jumping"
N_ROOTS = 20
MATCH_TOL = 1e-6      # relative distance of two solutions (canonical q d^T) that coincide
MODES = ("parameter", "symmetric", "linear_product")
TRACKED = {"parameter": 10, "symmetric": 10, "linear_product": 20}   # paths tracked per instance
REFERENCE_MODE = "linear_product"
THREADS = 1
# seed streams: instance rays, solver seeds (shared by all settings), reference solver seeds
_RAYS, _SOLVE, _REFERENCE = range(3)


def _fmt(v):
    return v if isinstance(v, str) else f"{v:g}"


def describe(tracker, base=DEFAULT) -> str:
    """The fields of ``tracker`` that differ from ``base``, as ``"name value, ..."``."""
    d = [f"{f.name} {_fmt(getattr(tracker, f.name))}" for f in fields(TrackerOptions)
         if getattr(tracker, f.name) != getattr(base, f.name)]
    return ", ".join(d) if d else "as DEFAULT"


def _setting(key, family, tracker, note=""):
    if key == "DEFAULT":
        label = "DEFAULT (" + ", ".join(f"{k} {_fmt(getattr(DEFAULT, k))}" for k in (
            "target_correction", "max_correction", "max_contraction", "predictor")) + ")"
    elif family == "preset":
        label = f"{key} ({describe(tracker)})"
    else:
        label = f"{key}: {describe(tracker)}" + (f" ({note})" if note else "")
    return dict(key=key, label=label, family=family, tracker=tracker)


#: The tracker settings compared: the presets, one tighter, looser ones one knob at a time,
#: the other predictors, and a combination loose enough to jump often (so that repair works).
SETTINGS = [
    _setting("DEFAULT", "preset", DEFAULT),
    _setting("FAST", "preset", FAST),
    _setting("CONSERVATIVE", "preset", CONSERVATIVE),
    _setting("tight", "tighter", replace(DEFAULT, target_correction=3e-4, max_correction=1e-2)),
    _setting("target1e-2", "looser", replace(DEFAULT, target_correction=1e-2, max_correction=0.1)),
    _setting("target1e-1", "looser", replace(DEFAULT, target_correction=0.1, max_correction=0.5)),
    _setting("maxcorr0.5", "looser", replace(DEFAULT, max_correction=0.5)),
    _setting("contr0.5", "looser", replace(DEFAULT, max_contraction=0.5)),
    _setting("contr0.9", "looser", replace(DEFAULT, max_contraction=0.9)),
    _setting("taylor3", "predictor", replace(DEFAULT, predictor="taylor3")),
    _setting("taylor2", "predictor", replace(DEFAULT, predictor="taylor2")),
    _setting("euler", "predictor",
             replace(DEFAULT, predictor="euler", target_correction=3e-2, max_correction=0.2),
             "its step settings: larger corrections for an O(h^2) predictor error"),
    _setting("euler-default", "predictor", replace(DEFAULT, predictor="euler"),
             "DEFAULT's step settings"),
    _setting("loosest", "looser", replace(DEFAULT, target_correction=0.1, max_correction=0.5,
                                          max_contraction=0.9, growth=4.0)),
]
KEYS = [s["key"] for s in SETTINGS]


def with_repair(tracker) -> SolverOptions:
    """The solver's own policy: first pass with ``tracker``, repair with CONSERVATIVE + 2 rounds."""
    return SolverOptions(tracker=tracker)


def without_repair(tracker) -> SolverOptions:
    """No effective repair: suspected paths re-tracked with the same settings, no fresh-gamma rounds.

    The re-track repeats the first pass exactly, so the result is the first pass's.
    """
    return SolverOptions(tracker=tracker, retrack=tracker, max_repair_rounds=0)


def first_pass_only(tracker) -> SolverOptions:
    """The first pass, then one step per suspected path (marking it ``max_steps``), no rounds.

    Its ``n_steps`` minus the paths marked ``max_steps`` is the first pass's step count.
    """
    return SolverOptions(tracker=tracker, retrack=replace(tracker, max_steps=1), max_repair_rounds=0)


def retrack_only(tracker) -> SolverOptions:
    """The first pass and the CONSERVATIVE re-track of the suspected paths, no fresh-gamma rounds."""
    return SolverOptions(tracker=tracker, max_repair_rounds=0)


def reference_options() -> SolverOptions:
    return SolverOptions(tracker=CONSERVATIVE)


# --------------------------------------------------------------------------- instances
def instance(seed: int, i: int):
    """Rays (left, right), each (5, 3), of instance ``i``."""
    r = random_rays(5, rng=child_seed(seed, _RAYS, i))
    return r.left, r.right


def _rays(seed, lo, hi):
    L, R = zip(*(instance(seed, i) for i in range(lo, hi)))
    return np.stack(L), np.stack(R)


# --------------------------------------------------------------------------- solutions
def canonical_solutions(res, only_nonsingular=True):
    """Finite solutions of a FivePointResult as scale- and phase-free points (k, 16).

    The point of P^3 x P^3 is represented by the outer product ``q d^T``
    (invariant under the scales of both groups up to one factor), divided by
    its largest entry and then normalised.
    """
    m = ~res.is_singular if only_nonsingular else np.ones(res.n_finite, dtype=bool)
    M = np.einsum("ki,kj->kij", res.q[m], res.d[m]).reshape(-1, 16)
    if not len(M):
        return M, res.is_real[m]
    piv = M[np.arange(len(M)), np.argmax(np.abs(M), axis=1)]
    M = M / piv[:, None]
    return M / np.linalg.norm(M, axis=1, keepdims=True), res.is_real[m]


def n_distinct(M, tol=MATCH_TOL) -> int:
    """Number of distinct rows of M (greedy clustering at relative distance ``tol``)."""
    keep = []
    for z in M:
        if not any(np.linalg.norm(z - k) < tol for k in keep):
            keep.append(z)
    return len(keep)


def n_found(M_ref, M, tol=MATCH_TOL):
    """Which rows of ``M_ref`` have a row of ``M`` within ``tol`` (bool array)."""
    if not len(M_ref) or not len(M):
        return np.zeros(len(M_ref), dtype=bool)
    D = np.linalg.norm(M_ref[:, None, :] - M[None, :, :], axis=-1)
    return D.min(axis=1) < tol


def marked_paths(res, mode) -> int:
    """Tracked paths of a :func:`first_pass_only` result marked ``max_steps`` (the suspected ones)."""
    return sum(s == "max_steps" for s in res.path_status[:TRACKED[mode]])


def _check(res, ref_pts):
    """Distinct non-singular solutions, reference solutions lacking (all, real), status ok."""
    M, _ = canonical_solutions(res)
    Mr, isr = ref_pts
    hit = n_found(Mr, M)
    return (n_distinct(M), int(len(Mr) - np.sum(hit)), int(np.sum(isr & ~hit)) if len(Mr) else 0,
            res.status == "ok")


def _complete(check) -> bool:
    """20 distinct non-singular solutions, none of the reference's lacking, status ok."""
    distinct, missed, _, ok = check
    return distinct >= N_ROOTS and missed == 0 and ok


def _solve(L, R, seed, options, mode):
    c = time.process_time()
    res = solve_five_point_batch(L, R, seed=seed, mode=mode, options=options, threads=THREADS)
    return res, time.process_time() - c


_WARM = set()


def _warm_up(mode):
    """One untimed solve per process and mode (lazy imports, cached start data, compiled structure)."""
    for m in {mode, REFERENCE_MODE} - _WARM:
        L, R = instance(0, 0)
        solve_five_point_batch(L[None], R[None], seed=0, mode=m, threads=THREADS)
        _WARM.add(m)


# --------------------------------------------------------------------------- a chunk
def chunk(seed, c, lo, hi, keys=None, mode="parameter"):
    """Solve instances [lo, hi) per setting with and without repair, and the reference.

    Returns per-setting arrays over the chunk's instances and the chunk's CPU
    seconds with repair and of the first pass alone.
    """
    keys = KEYS if keys is None else list(keys)
    settings = [s for s in SETTINGS if s["key"] in keys]
    L, R = _rays(seed, lo, hi)
    n = hi - lo
    s_solve = int_seed(child_seed(seed, _SOLVE, c))          # same start system and gamma for all settings
    s_ref = int_seed(child_seed(seed, _REFERENCE, c))        # an independent one for the reference
    out = dict(n=n, lo=lo, chunk=c, settings={})
    _warm_up(mode)
    ref, rc = _solve(L, R, s_ref, reference_options(), REFERENCE_MODE)
    ref_pts = [canonical_solutions(r) for r in ref]
    out["reference"] = dict(cpu=rc, steps=np.array([r.n_steps for r in ref]),
                            distinct=np.array([n_distinct(M) for M, _ in ref_pts]),
                            n_real=np.array([int(isr.sum()) for _, isr in ref_pts]),
                            ok=np.array([r.status == "ok" for r in ref]))
    for s in settings:
        T = s["tracker"]
        d = {}
        first, d["cpu_norep"] = _solve(L, R, s_solve, first_pass_only(T), mode)
        rep, d["cpu_rep"] = _solve(L, R, s_solve, with_repair(T), mode)
        marked = np.array([marked_paths(r, mode) for r in first])
        d["redo_paths"] = marked
        d["steps_norep"] = np.array([r.n_steps for r in first]) - marked
        d["steps_rep"] = np.array([r.n_steps for r in rep])
        # first-pass results: the one-step marking run where nothing was suspected, else the
        # suspected instances again with a re-track that repeats the first pass
        norep = list(first)
        retracked = [None] * n
        sus = np.nonzero(marked > 0)[0]
        if len(sus):
            again, _ = _solve(L[sus], R[sus], s_solve, without_repair(T), mode)
            alone, _ = _solve(L[sus], R[sus], s_solve, retrack_only(T), mode)
            for j, a, b in zip(sus, again, alone):
                norep[j], retracked[j] = a, b
        for tag, res in (("norep", norep), ("rep", rep)):
            dist, miss, rmiss, ok = zip(*(_check(r, ref_pts[k]) for k, r in enumerate(res)))
            d[f"distinct_{tag}"], d[f"missed_{tag}"] = np.array(dist), np.array(miss)
            d[f"real_missed_{tag}"], d[f"ok_{tag}"] = np.array(rmiss), np.array(ok)
        # complete after the CONSERVATIVE re-track alone (suspected instances; True elsewhere)
        d["retrack_complete"] = np.array([r is None or _complete(_check(r, ref_pts[k]))
                                          for k, r in enumerate(retracked)])
        d["first_pass"] = np.array([r.first_pass_distinct for r in rep])
        d["jd"] = np.array([r.jumps_detected for r in rep])
        d["jr"] = np.array([r.jumps_repaired for r in rep])
        d["messages"] = [r.message for r in rep]
        out["settings"][s["key"]] = d
    return out


# --------------------------------------------------------------------------- aggregate
def run(seed, n, chunk_size, workers, quiet, keys=None, mode="parameter"):
    tasks = [(seed, c, lo, min(lo + chunk_size, n), keys, mode)
             for c, lo in enumerate(range(0, n, chunk_size))]
    prog = Progress(f"path jumping: {len(tasks)} chunks of {chunk_size} instances x "
                    f"{len(keys or KEYS)} settings x (with, without repair) + reference",
                    len(tasks), enabled=not quiet)
    parts = run_tasks(chunk, tasks, workers, prog)
    prog.close()
    return parts


def _cat(parts, key, field):
    return np.concatenate([p["settings"][key][field] for p in parts])


def summarise(parts, keys=None):
    keys = KEYS if keys is None else list(keys)
    n = sum(p["n"] for p in parts)
    ref = dict(distinct=np.concatenate([p["reference"]["distinct"] for p in parts]),
               n_real=np.concatenate([p["reference"]["n_real"] for p in parts]),
               ok=np.concatenate([p["reference"]["ok"] for p in parts]),
               cpu=sum(p["reference"]["cpu"] for p in parts),
               steps=int(sum(p["reference"]["steps"].sum() for p in parts)))
    S = {}
    for k in keys:
        fp = _cat(parts, k, "first_pass")
        jd = _cat(parts, k, "jd")
        jr = _cat(parts, k, "jr")
        redo = _cat(parts, k, "redo_paths")
        sus = redo > 0
        st_rep, st_no = _cat(parts, k, "steps_rep"), _cat(parts, k, "steps_norep")
        s = dict(n=n, jump=int(np.sum(jd > 0)), first_incomplete=int(np.sum(fp < N_ROOTS)),
                 jumps=int(jd.sum()), repaired_jumps=int(jr.sum()),
                 jump_repaired=int(np.sum((jd > 0) & (jr == jd))),
                 suspect=int(sus.sum()), redo_paths=int(redo.sum()),
                 retrack_sufficed=int(np.sum(sus & _cat(parts, k, "retrack_complete"))),
                 # extra steps of the repair on the instances it re-tracked
                 repair_steps=int((st_rep - st_no)[sus].sum()), suspect_first_steps=int(st_no[sus].sum()))
        for tag in ("rep", "norep"):
            dist = _cat(parts, k, f"distinct_{tag}")
            miss = _cat(parts, k, f"missed_{tag}")
            rmiss = _cat(parts, k, f"real_missed_{tag}")
            ok = _cat(parts, k, f"ok_{tag}")
            s[f"short_{tag}"] = int(np.sum(dist < N_ROOTS))          # fewer than 20 distinct non-singular
            s[f"miss_{tag}"] = int(np.sum(miss > 0))                 # lacks a reference solution
            s[f"missed_solutions_{tag}"] = int(miss.sum())
            s[f"real_miss_{tag}"] = int(np.sum(rmiss > 0))
            s[f"real_missed_solutions_{tag}"] = int(rmiss.sum())
            s[f"silent_{tag}"] = int(np.sum(ok & (miss > 0)))        # reported ok, yet lacks one
            s[f"not_ok_{tag}"] = int(np.sum(~ok))
            s[f"cpu_{tag}"] = sum(p["settings"][k][f"cpu_{tag}"] for p in parts)
            s[f"steps_{tag}"] = int(sum(p["settings"][k][f"steps_{tag}"].sum() for p in parts))
            s[f"chunk_cpu_{tag}"] = np.array([p["settings"][k][f"cpu_{tag}"] for p in parts])
            s[f"chunk_steps_{tag}"] = np.array([p["settings"][k][f"steps_{tag}"].sum() for p in parts])
        # the instances missing solutions after repair, for the report (never silent)
        s["incomplete"] = []
        for p in parts:
            d = p["settings"][k]
            for j in np.nonzero((d["missed_rep"] > 0) | (d["distinct_rep"] < N_ROOTS))[0]:
                s["incomplete"].append(dict(i=p["lo"] + int(j), chunk=p["chunk"],
                                            distinct=int(d["distinct_rep"][j]),
                                            missed=int(d["missed_rep"][j]),
                                            real_missed=int(d["real_missed_rep"][j]),
                                            first=int(d["first_pass"][j]), jd=int(d["jd"][j]),
                                            jr=int(d["jr"][j]), ok=bool(d["ok_rep"][j]),
                                            message=d["messages"][j] or "ok"))
        S[k] = s
    return dict(n=n, ref=ref, settings=S, n_chunks=len(parts))


def paired_ratio(a, b):
    """Ratio of totals sum(a)/sum(b) and the median of per-chunk ratios with its 95% interval."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    tot = float(a.sum() / b.sum())
    med, (lo, hi) = median_ci(a / b)
    return tot, med, lo, hi


# --------------------------------------------------------------------------- report
def _ms(s):
    return f"{1e3 * s:.2f} ms"


def _frac(k, n):
    a, b = fraction_cell(k, n)
    return f"{a} {b}"


def _verdict_zero(k, n):
    return "met" if k == 0 else f"not met ({k} of {n})"


def _report(args, argv, S, machine, elapsed):
    n = S["n"]
    st = S["settings"]
    ref = S["ref"]
    base = st["DEFAULT"]
    label = {s["key"]: s["label"] for s in SETTINGS}
    B = lambda k, tag: st[k][f"chunk_cpu_{tag}"]          # noqa: E731
    tracked = TRACKED[args.mode]
    rows = []
    # claims and targets
    d = base
    c = fraction_cell(d["jump"], n)
    rows.append(("DEFAULT: instances with a path jump detected on the first pass",
                 "rare (Horn: continuation 'suffers path jumping')", c[0], c[1], "measured"))
    c = fraction_cell(d["first_incomplete"], n)
    rows.append(("DEFAULT: instances with < 20 distinct non-singular solutions on the first pass",
                 "—", c[0], c[1], "measured"))
    c = fraction_cell(d["suspect"], n)
    rows.append(("DEFAULT: instances re-tracked by the repair (a jump or an unfinished path)",
                 "—", c[0], c[1], "measured"))
    c = fraction_cell(d["jump_repaired"], d["jump"]) if d["jump"] else ("no jumps", "—")
    rows.append(("DEFAULT: of those with a jump, every jump repaired", "all", c[0], c[1],
                 ("met" if d["jump_repaired"] == d["jump"] else "not met") if d["jump"] else "nothing to repair"))
    c = fraction_cell(d["short_rep"], n)
    rows.append(("DEFAULT + repair: instances with < 20 distinct non-singular solutions",
                 "0 (issue 7)", c[0], c[1], _verdict_zero(d["short_rep"], n)))
    c = fraction_cell(d["miss_rep"], n)
    rows.append((f"DEFAULT + repair: instances lacking a solution of the reference ({REFERENCE_MODE}, "
                 "CONSERVATIVE)", "0", c[0], c[1], _verdict_zero(d["miss_rep"], n)))
    c = fraction_cell(d["silent_rep"], n)
    rows.append(("DEFAULT + repair: silent misses (status 'ok' yet a reference solution lacking)",
                 "0 (never silent)", c[0], c[1], _verdict_zero(d["silent_rep"], n)))
    # every setting
    m = n * len(st)
    tot_sus = sum(st[k]["suspect"] for k in st)
    tot_jump = sum(st[k]["jump"] for k in st)
    tot_suff = sum(st[k]["retrack_sufficed"] for k in st)
    rows.append((f"all {len(st)} settings: instance-runs the repair re-tracked (with a jump detected)",
                 "> 0 (loose settings provoke jumps, so that repair is exercised)",
                 f"{tot_sus} of {m} ({tot_jump})",
                 f"CONSERVATIVE re-track alone completed {tot_suff}, fresh-gamma rounds needed for "
                 f"{tot_sus - tot_suff}", "exercised" if tot_sus else "not exercised"))
    for fld, what, target in (("short_rep", "instance-runs with < 20 distinct solutions", "0"),
                              ("miss_rep", "instance-runs lacking a reference solution", "0"),
                              ("silent_rep", "silent misses", "0")):
        tot = sum(st[k][fld] for k in st)
        rows.append((f"all {len(st)} settings + repair: {what}", target, f"{tot} of {m}", "—",
                     _verdict_zero(tot, m)))
    tot = sum(st[k]["silent_norep"] for k in st)
    rows.append((f"all {len(st)} settings, first pass: silent errors (status 'ok' without repair yet a "
                 "reference solution lacking: a jump the test missed, which no repair would catch)",
                 "0", f"{tot} of {m}", "—", _verdict_zero(tot, m)))
    # cost of repair
    tr, med, lo, hi = paired_ratio(B("DEFAULT", "rep"), B("DEFAULT", "norep"))
    rows.append(("DEFAULT: tracker steps and CPU time with repair / first pass alone",
                 "small (repair touches few instances)",
                 f"steps {d['steps_rep'] / d['steps_norep']:.4f}x, CPU {tr:.3f}x",
                 f"CPU per-chunk median {med:.3f}x [{lo:.3f}, {hi:.3f}]", "measured"))
    busiest = max(st, key=lambda k: (st[k]["suspect"], k == "loosest"))
    if st[busiest]["suspect"]:
        b = st[busiest]
        tr, med, lo, hi = paired_ratio(B(busiest, "rep"), B(busiest, "norep"))
        rows.append((f"{busiest} (the most repairs: {b['suspect']} instances re-tracked): steps and CPU "
                     "with repair / first pass alone", "—",
                     f"steps {b['steps_rep'] / b['steps_norep']:.3f}x, CPU {tr:.3f}x; "
                     f"{b['repair_steps'] / b['suspect']:.0f} extra steps per re-tracked instance "
                     f"({b['repair_steps'] / max(b['suspect_first_steps'], 1):.2f}x its first pass)",
                     f"CPU per-chunk median {med:.3f}x [{lo:.3f}, {hi:.3f}]", "measured"))
    # tight tolerances
    if "CONSERVATIVE" in st:
        cs = st["CONSERVATIVE"]
        tr, med, lo, hi = paired_ratio(B("CONSERVATIVE", "norep"), B("DEFAULT", "rep"))
        rows.append(("'impractically tight tolerances': CONSERVATIVE first pass alone / DEFAULT + repair",
                     "tight tracking is costly (Rev §3)",
                     f"steps {cs['steps_norep'] / d['steps_rep']:.2f}x, CPU {tr:.2f}x",
                     f"CPU per-chunk median {med:.2f}x [{lo:.2f}, {hi:.2f}]", "measured"))
        c1 = fraction_cell(n - cs["short_norep"], n)
        c2 = fraction_cell(n - d["short_rep"], n)
        better = ("same reliability at the sampled size" if cs["short_norep"] == d["short_rep"] else
                  ("CONSERVATIVE alone less reliable" if cs["short_norep"] > d["short_rep"]
                   else "CONSERVATIVE alone more reliable"))
        rows.append(("complete (20 distinct): CONSERVATIVE alone vs DEFAULT + repair",
                     "DEFAULT + repair as reliable, cheaper", f"{c1[0]} vs {c2[0]}", f"{c1[1]} vs {c2[1]}",
                     better))
    table = markdown_table(["quantity", "claimed / target", "measured", "95% interval", "verdict"], rows)

    # the sweep
    srows = []
    for k in st:
        s = st[k]
        tr_rep, _, _, _ = paired_ratio(B(k, "rep"), B("DEFAULT", "rep"))
        tr_no, _, _, _ = paired_ratio(B(k, "norep"), B("DEFAULT", "rep"))
        rr, med, lo, hi = paired_ratio(B(k, "rep"), B(k, "norep"))
        srows.append((label[k], _frac(s["jump"], n), _frac(s["first_incomplete"], n),
                      f"{s['suspect']} ({s['redo_paths']} paths) / {s['retrack_sufficed']}",
                      f"{s['jump_repaired']}/{s['jump']}" if s["jump"] else "—",
                      f"{s['short_norep']} ({s['missed_solutions_norep']} sol., "
                      f"{s['real_missed_solutions_norep']} real) / {s['silent_norep']}",
                      f"{s['short_rep']} / {s['miss_rep']} ({s['missed_solutions_rep']} sol., "
                      f"{s['real_missed_solutions_rep']} real) / {s['silent_rep']}",
                      f"{s['steps_norep'] / n:.0f} / {s['steps_rep'] / n:.0f}",
                      f"{_ms(s['cpu_norep'] / n)} / {_ms(s['cpu_rep'] / n)}",
                      f"{tr_no:.2f}x / {tr_rep:.2f}x",
                      f"steps {s['steps_rep'] / s['steps_norep']:.3f}x; CPU {rr:.3f}x [{lo:.3f}, {hi:.3f}]"))
    stable = markdown_table(
        ["tracker (first pass)", "jump detected, first pass [95%]", "< 20 distinct, first pass [95%]",
         "re-tracked by the repair: instances (paths) / completed by the CONSERVATIVE re-track alone",
         "jumps repaired (instances)",
         "without repair: instances < 20 (solutions lacking, real) / silent",
         "with repair: < 20 distinct / lacking a reference solution (solutions, real) / silent",
         "tracker steps per instance: first pass / with repair",
         "CPU per instance: first pass / with repair", "CPU vs DEFAULT + repair: first pass / with",
         "repair cost, with / first pass: steps; CPU (per-chunk median 95%)"], srows)

    ref_short = int(np.sum(ref["distinct"] < N_ROOTS))
    notes = [
        "## How to read the sweep",
        "",
        f"Every setting solved the same {n} instances in mode `{args.mode}` ({tracked} tracked paths per "
        f"instance) with the same seed per chunk ({S['n_chunks']} chunks of {args.chunk}), so the rows "
        "differ only in the tracker of the first pass. *Jump detected*: two non-singular endpoints of "
        "the first pass (or one and the swap image of another) coincide (`jumps_detected > 0`). "
        "*< 20 distinct, first pass*: `first_pass_distinct < 20` (a jump, or a path that ended without "
        "a verdict). *Re-tracked by the repair*: the instances with a suspected path (a member of a "
        "jump cluster, or failed, min-step or max-steps), found by `SolverOptions(tracker=T, "
        "retrack=replace(T, max_steps=1), max_repair_rounds=0)`, which re-tracks exactly those paths "
        "for one step and marks them `max_steps`; *completed by the CONSERVATIVE re-track alone*: of "
        "those, the ones that `SolverOptions(tracker=T, max_repair_rounds=0)` already leaves with 20 "
        "distinct solutions, status ok and every reference solution (the others needed the "
        "fresh-gamma rounds). *Without repair* is the first pass: its result (for the re-tracked "
        "instances from `SolverOptions(tracker=T, retrack=T, max_repair_rounds=0)`, whose re-track "
        "repeats the first pass exactly), its tracker steps (the marking run's `n_steps` less one per "
        "marked path: exactly the first pass's) and its CPU time (the marking run, whose one-step "
        "re-track adds little). *With repair* is the solver's default policy `SolverOptions(tracker=T)` "
        "(CONSERVATIVE re-track of the suspected paths, then up to 2 rounds of every path with a fresh "
        "gamma). *< 20 distinct* counts distinct non-singular solutions in the result (canonical "
        f"`q d^T`, relative distance {MATCH_TOL:g}); *lacking a reference solution* counts the "
        "instances where one of the 20 solutions of the reference solve (CONSERVATIVE + repair in "
        f"`{REFERENCE_MODE}` mode: 20 paths from an independent random start system and gamma) is not "
        "among the result's non-singular solutions; *real* counts the real ones among those; *silent* "
        "are the instances reported as `status == \"ok\"` although a reference solution was lacking.",
        "",
        f"Reference: {n - ref_short}/{n} instances with 20 distinct non-singular solutions "
        f"({int(ref['ok'].sum())} with status ok); CPU {_ms(ref['cpu'] / n)} and "
        f"{ref['steps'] / n:.0f} tracker steps per instance (20 paths).",
        "",
        "Tracker steps are `FivePointResult.n_steps`: accepted plus rejected steps of the compiled "
        "tracker over every pass (first pass, re-tracking, fresh-gamma rounds, Cauchy endgames) and "
        f"every tracked path ({tracked} here), per instance: the deterministic measure of work (each "
        "step is one Taylor predictor, one LU, a Newton and a chord correction). CPU times are process "
        f"CPU seconds with the tracker on {THREADS} thread (robust to the other sessions' load, not to "
        "shared caches); all time ratios are paired: both times come from the same chunk in the same "
        "process, one after the other; the interval is the distribution-free 95% interval of the "
        "median per-chunk ratio. CPU is not proportional to steps: the pipeline's Python work (the "
        "Cauchy endgame, jump tests, classification) is a larger share for the cheap settings and "
        "grows with the paths that need an endgame.",
    ]
    inc = []
    for k in st:
        lst = st[k]["incomplete"]
        if lst:
            inc.append(f"{label[k]} + repair: {len(lst)} instances lacking solutions (index i, "
                       "chunk, distinct non-singular, reference solutions lacking (real), first-pass "
                       "distinct, jumps detected / repaired, status ok?, message):\n\n" + markdown_table(
                           ["i", "chunk", "distinct", "lacking (real)", "first pass", "jumps det./rep.",
                            "status ok", "message"],
                           [(m_["i"], m_["chunk"], m_["distinct"], f"{m_['missed']} ({m_['real_missed']})",
                             m_["first"], f"{m_['jd']}/{m_['jr']}", m_["ok"], m_["message"])
                            for m_ in lst[:30]]) + ("" if len(lst) <= 30 else f"\n\n({len(lst) - 30} more)"))
    if not inc:
        inc.append("None: after repair every instance of every setting has all 20 solutions of the reference.")
    limits = _why_missed(st)
    sections = ["## Results", table, "## Tracker sweep", stable, "\n".join(notes)]
    if limits:
        sections.append(limits)
    sections += ["## Instances lacking solutions after repair (never silent)", "\n\n".join(inc),
                 "Reproduce instance i: `studies.path_jumping.instance(seed, i)` (rays "
                 "`random_rays(5, rng=SeedSequence(seed, spawn_key=(0, i)))`); chunk c is one batch "
                 f"`solve_five_point_batch(L, R, seed=int_seed(SeedSequence(seed, spawn_key=(1, c))), "
                 f"mode=\"{args.mode}\", options=..., threads=1)` of instances [c*chunk, (c+1)*chunk); "
                 f"the reference uses spawn key (2, c) and mode \"{REFERENCE_MODE}\"; the settings are "
                 "`studies.path_jumping.SETTINGS`."]
    return write_report(NAME, args.out, "Path jumping: rate, repair and the cost of tight tolerances",
                        argv, args, sections, figure=not args.no_plot, machine=machine, elapsed=elapsed)


def _why_missed(st):
    """A paragraph on the settings that still lack solutions after repair, from their messages."""
    bad = {k: v["incomplete"] for k, v in st.items() if v["incomplete"]}
    if not bad:
        return ""
    lines = ["## Why solutions are still missing after repair", ""]
    for k, lst in bad.items():
        sing = sum("singular" in m["message"] for m in lst)
        unrep = sum("not repaired" in m["message"] for m in lst)
        fail = sum("failed" in m["message"] for m in lst)
        silent = sum(m["ok"] for m in lst)
        lines.append(f"- {k}: {len(lst)} instances; messages mention singular endpoints in {sing}, "
                     f"unrepaired jumps in {unrep}, failed paths in {fail}; status ok (silent) in {silent}.")
    lines += ["", "Repair re-tracks only jump clusters and paths that ended without a verdict "
              "(failed, min step, max steps); singular endpoints (a converged Cauchy endgame limit "
              "whose residual is below `singular_residual_tol`) are never re-tracked. The messages "
              "above say which of these an instance met."]
    return "\n".join(lines)


def _plot(args, S):
    fig, (a1, a2) = new_figure(2, width=6.5, height=5.2)
    st = S["settings"]
    n = S["n"]
    keys = list(st)
    y = np.arange(len(keys))
    for off, field, lab, col in ((-0.27, "jump", "jump detected, first pass", "C0"),
                                 (-0.09, "first_incomplete", "< 20 distinct, first pass", "C1"),
                                 (0.09, "suspect", "re-tracked by the repair", "C2"),
                                 (0.27, "short_rep", "< 20 distinct after repair", "C3")):
        p = np.array([st[k][field] / n for k in keys])
        ci = np.array([wilson(st[k][field], n) for k in keys])
        a1.errorbar(p, y + off, xerr=np.maximum(0.0, [p - ci[:, 0], ci[:, 1] - p]), fmt="o", ms=3.5,
                    capsize=2, color=col, label=lab)
    a1.set_yticks(y, keys)
    a1.invert_yaxis()
    a1.set_xscale("symlog", linthresh=1e-3)
    a1.set_xlim(-1e-4, 1)
    a1.set_xlabel(f"fraction of {n} instances (Wilson 95%)")
    a1.set_title("path jumps, repairs and misses by tracker setting")
    a1.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2)
    base = st["DEFAULT"]["steps_rep"]
    for k in keys:
        s = st[k]
        x0, x1 = s["steps_norep"] / base, s["steps_rep"] / base
        y0, y1 = (s["short_norep"] + 0.5) / n, (s["short_rep"] + 0.5) / n
        a2.annotate("", (x1, y1), (x0, y0), arrowprops=dict(arrowstyle="->", color="gray", lw=0.8))
        a2.plot([x0], [y0], "o", color="C1", ms=4)
        a2.plot([x1], [y1], "s", color="C3", ms=4)
        if s["short_norep"] or s["short_rep"] or k in ("DEFAULT", "CONSERVATIVE", "FAST"):
            a2.annotate(k, (x0, y0), fontsize=7, xytext=(3, 3), textcoords="offset points")
    a2.plot([], [], "o", color="C1", label="first pass (no repair)")
    a2.plot([], [], "s", color="C3", label="with repair")
    a2.set_xscale("log")
    a2.set_yscale("log")
    from matplotlib.ticker import FormatStrFormatter
    a2.xaxis.set_major_formatter(FormatStrFormatter("%g"))
    a2.xaxis.set_minor_formatter(FormatStrFormatter("%g"))
    a2.tick_params(axis="x", which="minor", labelsize=7)
    a2.set_xlabel("tracker steps relative to DEFAULT + repair")
    a2.set_ylabel(f"(instances with < 20 distinct + 0.5) / {n}")
    a2.set_title("cost against reliability")
    a2.legend(fontsize=7)
    return save_figure(fig, NAME, args.out)


# --------------------------------------------------------------------------- main
def main(argv=None) -> dict:
    p = make_parser(NAME, __doc__.split("\n\n")[0], n_default=3000,
                    n_help="random-ray five-point instances")
    p.add_argument("--chunk", type=int, default=50,
                   help="instances per batch (one task; default 50)")
    p.add_argument("--settings", default=None,
                   help="comma-separated subset of the settings (default all: " + ",".join(KEYS) + ")")
    p.add_argument("--mode", default="parameter", choices=MODES,
                   help="solve_five_point_batch mode of the settings' solves (default parameter)")
    argv = list(sys.argv[1:] if argv is None else argv)
    args = p.parse_args(argv)
    keys = None
    if args.settings:
        keys = [k.strip() for k in args.settings.split(",") if k.strip()]
        unknown = [k for k in keys if k not in KEYS]
        if unknown:
            p.error(f"--settings: unknown {unknown}; choose from {KEYS}")
        if "DEFAULT" not in keys:
            keys = ["DEFAULT"] + keys
    t0 = time.perf_counter()
    machine = machine_description()
    parts = run(args.seed, args.n, args.chunk, args.workers, args.quiet, keys, args.mode)
    S = summarise(parts, keys)
    elapsed = time.perf_counter() - t0
    md = _report(args, argv, S, machine, elapsed)
    png = None if args.no_plot else _plot(args, S)
    st = S["settings"]
    return dict(markdown=md, figure=png, n=S["n"], settings=list(st),
                ref_distinct=S["ref"]["distinct"].tolist(),
                jump={k: v["jump"] for k, v in st.items()},
                suspect={k: v["suspect"] for k, v in st.items()},
                short_rep={k: v["short_rep"] for k, v in st.items()},
                miss_rep={k: v["miss_rep"] for k, v in st.items()},
                silent_rep={k: v["silent_rep"] for k, v in st.items()},
                silent_norep={k: v["silent_norep"] for k, v in st.items()},
                steps_rep={k: v["steps_rep"] for k, v in st.items()},
                steps_norep={k: v["steps_norep"] for k, v in st.items()},
                cpu_rep={k: v["cpu_rep"] for k, v in st.items()},
                cpu_norep={k: v["cpu_norep"] for k, v in st.items()})


if __name__ == "__main__":
    r = main()
    print(f"wrote {r['markdown']}" + (f" and {r['figure']}" if r["figure"] else ""))
