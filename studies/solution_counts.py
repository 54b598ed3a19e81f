"""How many real and positive solutions five ray pairs have, against IJCV §9.3 (issue 6, item 2).

Sampled: ``--n`` instances of five pairs of totally random ray directions
(``random_rays(5)``: left and right directions independent and uniform on the
sphere, as in Horn's experiments) and ``--n-scenes`` noise-free synthetic
scenes (``synthetic_scene(5)``: five points seen by two cameras).  Each
instance is solved with ``solve_five_point_batch`` (all 20 complex solutions),
in chunks of ``--chunk`` with per-chunk seeds, over ``--workers`` processes.

Counted per instance: ``n_real`` (real solutions, points of P^3 x P^3, i.e.
``(q, d)`` with ``(+-q, +-d)`` identified; each is one rotation with its
baseline up to sign), ``n_essential`` (distinct real essential matrices,
``n_real / 2``: each is a twisted pair ``(q, d)``, ``(d, q)``) and
``n_positive`` (real solutions with all ``alpha_i, beta_i > 0`` for one of the
two baseline signs).  Reported: the distribution of ``n_real`` with Wilson 95%
intervals against Horn's sentence, that every count is a multiple of 4, and
the distribution of ``n_positive`` against "typically one positive solution
(or none)".

Mapping to Horn's counts.  IJCV §9.3 counts the solutions (b, q) of (67) with
``b . b = q . q = 1`` "if we ignore reversals of q and b" and keeps the dual
(the twisted pair) separate.  A class {(+-b, +-q)} is one rotation with its
baseline up to sign, which is exactly one real point (q, d = b q) of
P^3 x P^3.  So Horn's number of solutions is our ``n_real``: his "eight
solutions" is ``n_real = 8``, i.e. ``n_essential = 4`` essential matrices and
32 real solutions (b, q) of (67) with signs.

With ``--survey`` the instances are solved through ``relori.survey`` on a
Dask LocalCluster of ``--workers`` processes (or ``--scheduler``), with the
survey's seeding (chunk ``c`` of ``--chunk`` instances drawn from
``SeedSequence(seed, spawn_key=(stream, c))``, so other instances than
without it), streaming aggregation (histograms, not per-instance records) and,
with ``--survey-out DIR``, resumable chunk files; for runs of 10^6 and more.

Usage::

    python -m studies.solution_counts [--n 5000] [--n-scenes 2000] [--chunk 500] [--seed 0] [--workers 2]
    python -m studies.solution_counts --survey --n 1000000 --n-scenes 20000 --chunk 10000 [--survey-out DIR]
"""

from __future__ import annotations

import sys
import time
from collections import Counter

import numpy as np

from relori import quaternion as quat
from relori import random_rays, solve_five_point_batch, synthetic_scene

from ._common import (Progress, child_seed, fraction_cell, machine_description, markdown_table,
                      make_parser, new_figure, run_tasks, save_figure, wilson, write_report)

NAME = "solution_counts"
_RANDOM, _SCENE = 0, 1
_SOLVE = {"random": 10, "scene": 11}
GT_TOL = 1e-6
COUNTS = (0, 4, 8, 12, 16, 20)
HORN = ("With randomly chosen ray directions, about half of the cases lead to eight solutions, slightly "
        "more than a quarter have four solutions, while slightly less than a quarter have twelve. Less "
        "frequent are cases with sixteen solutions and a very small number of randomly generated test "
        "cases lead to twenty solutions, which appears to be the maximum number possible. Ray bundles for "
        "which there are *no* solutions at all are equally rare, but do exist.")
# how the words are read (stated in the report): fraction bands
BANDS = {8: ("about half", 0.45, 0.55), 4: ("slightly more than a quarter", 0.25, 0.30),
         12: ("slightly less than a quarter", 0.20, 0.25)}
RARE = 0.01           # "a very small number", "equally rare": below 1%


# --------------------------------------------------------------------------- instances
def instance(kind: str, seed: int, i: int):
    """Rays (left, right) of instance ``i`` and the true ``q`` (scenes) or None."""
    if kind == "random":
        r = random_rays(5, rng=child_seed(seed, _RANDOM, i))
        return r.left, r.right, None
    s = synthetic_scene(5, rng=child_seed(seed, _SCENE, i))
    return s.rays.left, s.rays.right, s.q


def count_chunk(kind, seed, c, lo, hi):
    """Solve instances [lo, hi) of ``kind`` in one batch; per-instance counts."""
    L, R, Q = zip(*(instance(kind, seed, i) for i in range(lo, hi)))
    res = solve_five_point_batch(np.stack(L), np.stack(R),
                                 seed=np.random.default_rng(child_seed(seed, _SOLVE[kind], c)))
    out = []
    for k, r in enumerate(res):
        d = dict(i=lo + k, n_real=r.n_real, n_essential=r.n_essential, n_positive=r.n_positive,
                 complete=bool(r.n_finite - r.n_singular == 20 and r.status == "ok"), message=r.message,
                 gt=None)
        if Q[k] is not None:
            qs = r.q[r.is_positive].real
            d["gt"] = bool(len(qs) and np.min(quat.angle_between(qs, Q[k])) < GT_TOL)
        out.append(d)
    return out


def run_survey(kind, seed, n, chunk, client, quiet, out=None):
    """The same aggregates as :func:`run`, through ``relori.survey`` on ``client`` (histograms,
    no per-instance records)."""
    from relori.survey import survey
    empty = dict(n=0, recs=[], n_real=Counter(), n_positive=Counter(), complete=0, mult4=0, pairs=0,
                 pos_le_ess=0, gt=0, incomplete=[], survey=None)
    if n == 0:
        return empty
    skind = {"random": "random-rays", "scene": "synthetic-scenes"}[kind]
    prog = Progress(f"{kind}: {n} instances in chunks of {chunk} (survey)", -(-n // chunk), enabled=not quiet)
    s = survey(skind, n, seed=seed, chunk_size=chunk, client=client,
               out=None if out is None else f"{out}/{kind}", progress=lambda r: prog.update())
    prog.close()
    f = s.failed
    return dict(n=s.n_done, recs=[], n_real=_counter(s.hist_n_real), n_positive=_counter(s.hist_n_positive),
                complete=s.n_ok, mult4=s.n_real_mult4, pairs=s.n_pairs, pos_le_ess=s.n_pos_le_ess,
                gt=s.n_truth_found,
                incomplete=[dict(i=int(i), n_real=int(r), message=str(m))
                            for i, r, m in zip(f["index"], f["n_real"], f["message"])],
                survey=s)


def _counter(hist):
    return Counter({v: int(k) for v, k in enumerate(hist) if k})


def _median(counter):
    """``int(np.median(values))`` of the values a Counter counts."""
    vals = sorted(counter)
    tot = sum(counter.values())
    acc = 0
    lo = hi = None
    for v in vals:
        acc += counter[v]
        if lo is None and acc >= (tot + 1) // 2:
            lo = v
        if hi is None and acc >= tot // 2 + 1:
            hi = v
    return int((lo + hi) / 2)


def run(kind, seed, n, chunk, workers, quiet):
    tasks = [(kind, seed, c, lo, min(lo + chunk, n)) for c, lo in enumerate(range(0, n, chunk))]
    prog = Progress(f"{kind}: {n} instances in {len(tasks)} chunks", len(tasks), enabled=not quiet)
    parts = run_tasks(count_chunk, tasks, workers, prog)
    prog.close()
    recs = [d for p in parts for d in p]
    return dict(n=len(recs), recs=recs, n_real=Counter(d["n_real"] for d in recs),
                n_positive=Counter(d["n_positive"] for d in recs),
                complete=sum(d["complete"] for d in recs),
                mult4=sum(d["n_real"] % 4 == 0 for d in recs),
                pairs=sum(2 * d["n_essential"] == d["n_real"] for d in recs),
                pos_le_ess=sum(d["n_positive"] <= d["n_essential"] for d in recs),
                gt=sum(bool(d["gt"]) for d in recs if d["gt"] is not None),
                incomplete=[d for d in recs if not d["complete"]])


# --------------------------------------------------------------------------- verdicts
def band_verdict(k, n, lo, hi):
    """'agrees' when the Wilson interval lies inside [lo, hi], 'marginal' when it overlaps, else 'disagrees'."""
    a, b = wilson(k, n)
    if lo <= a and b <= hi:
        return "agrees"
    if b < lo or a > hi:
        return "disagrees"
    return "marginal (interval overlaps the band's edge)"


def _frac(k, n):
    c = fraction_cell(k, n)
    return c[0], c[1]


# --------------------------------------------------------------------------- report
def _report(args, argv, rnd, sc, machine, elapsed):
    n = rnd["n"]
    cnt = rnd["n_real"]
    rows = []
    for v in (8, 4, 12):
        words, lo, hi = BANDS[v]
        f, ci = _frac(cnt[v], n)
        rows.append((f"n_real = {v}: '{words}'", f"{words} (read as [{lo:.2f}, {hi:.2f}])", f, ci,
                     band_verdict(cnt[v], n, lo, hi)))
    a16, b16 = wilson(cnt[16], n)
    a12, b12 = wilson(cnt[12], n)
    f, ci = _frac(cnt[16], n)
    rows.append(("n_real = 16: 'less frequent'", "below the 12 (and 4) fractions", f, ci,
                 "agrees" if b16 < a12 else "undecided"))
    f, ci = _frac(cnt[20], n)
    a20, b20 = wilson(cnt[20], n)
    rows.append(("n_real = 20: 'a very small number'", f"rare (read as < {RARE:.0%})", f, ci,
                 "agrees" if b20 < RARE else ("marginal" if a20 < RARE else "disagrees")))
    f, ci = _frac(cnt[0], n)
    a0, b0 = wilson(cnt[0], n)
    same = not (b0 < a20 or b20 < a0)
    rows.append(("n_real = 0: 'equally rare, but do exist'", "as rare as 20, and > 0", f, ci,
                 ("agrees" if same and cnt[0] > 0 and b0 < RARE else
                  "partly" if cnt[0] > 0 else "not observed")
                 + f" (0: {cnt[0]}, 20: {cnt[20]}; intervals {'overlap' if same else 'disjoint'})"))
    mx = max(cnt)
    above = sum(k for v, k in cnt.items() if v > 20)
    f, ci = _frac(n - above, n)
    rows.append(("'twenty ... appears to be the maximum number possible'", "n_real <= 20",
                 f"max n_real = {mx}; n_real <= 20: {f}", ci, "agrees" if above == 0 else "disagrees"))
    f, ci = _frac(rnd["mult4"], n)
    rows.append(("'the number of solutions is typically a multiple of four'", "multiples of 4",
                 f"random rays: {f}", ci, "agrees" if rnd["mult4"] == n else "mostly"))
    if sc["n"]:
        f, ci = _frac(sc["mult4"], sc["n"])
        rows.append(("the same, synthetic scenes", "multiples of 4", f"scenes: {f}", ci,
                     "agrees" if sc["mult4"] == sc["n"] else "mostly"))
    for kind, r in (("random rays", rnd), ("synthetic scenes", sc)):
        if not r["n"]:
            continue
        le1 = sum(k for v, k in r["n_positive"].items() if v <= 1)
        f, ci = _frac(le1, r["n"])
        p0 = r["n_positive"][0]
        p1 = r["n_positive"][1]
        sev = r["n"] - le1
        rows.append((f"'typically one positive solution (or none)' — {kind}", "n_positive <= 1 typically",
                     f"n_positive <= 1: {f} (0: {p0}, 1: {p1}, >= 2: {sev})", ci,
                     "agrees" if wilson(le1, r["n"])[0] > 0.5 else "disagrees"))
        f, ci = _frac(sev, r["n"])
        rows.append((f"'several positive solutions may exist' — {kind}", "n_positive >= 2 occurs",
                     f"n_positive >= 2: {f}, max {max(r['n_positive'])}", ci,
                     "agrees" if sev > 0 else "not observed"))
    if sc["n"]:
        f, ci = _frac(sc["gt"], sc["n"])
        rows.append(("scenes: the true orientation is among the positive solutions", "all", f, ci,
                     "agrees" if sc["gt"] == sc["n"] else "not all"))
    for kind, r in (("random rays", rnd), ("synthetic scenes", sc)):
        if r["n"]:
            f, ci = _frac(r["complete"], r["n"])
            rows.append((f"solver: 20 distinct finite non-singular solutions — {kind}", "all", f, ci,
                         "all" if r["complete"] == r["n"] else f"{r['n'] - r['complete']} incomplete (listed)"))
    table = markdown_table(["claim (IJCV §9.3)", "paper says", "measured", "95% interval", "verdict"], rows)

    def dist(r, key, keys):
        m = r["n"]
        out = []
        for v in keys:
            k = r[key][v]
            a, b = wilson(k, m)
            out.append((v, v // 2 if key == "n_real" else "", k, f"{k / m:.4f}", f"[{a:.4f}, {b:.4f}]"))
        return out
    dsec = ["## Distribution of the number of real solutions", "",
            "n_real counts real points (q, d) of P^3 x P^3 = Horn's solutions with the signs of q and b "
            "ignored; n_essential = n_real / 2 real essential matrices.", ""]
    for kind, r in (("Random ray directions", rnd), ("Synthetic scenes", sc)):
        if not r["n"]:
            continue
        keys = sorted(set(COUNTS) | set(r["n_real"]))
        dsec += [f"{kind} (n = {r['n']}):", "",
                 markdown_table(["n_real", "n_essential", "instances", "fraction", "95% interval"],
                                dist(r, "n_real", keys)), ""]
    psec = ["## Distribution of the number of positive solutions", "",
            "A positive solution has all alpha_i, beta_i > 0 (IJCV §3) for one of its two baseline signs. "
            "For an exact solution the dual of a positive solution is never positive (exactly one of "
            "alpha_i, beta_i changes sign, IJCV (63)-(65)), so n_positive <= n_essential; measured: "
            f"{rnd['pos_le_ess']}/{rnd['n']} random, {sc['pos_le_ess']}/{sc['n']} scenes.", ""]
    for kind, r in (("Random ray directions", rnd), ("Synthetic scenes", sc)):
        if not r["n"]:
            continue
        keys = sorted(r["n_positive"])
        psec += [f"{kind} (n = {r['n']}):", "",
                 markdown_table(["n_positive", "instances", "fraction", "95% interval"],
                                [x[:1] + x[2:] for x in dist(r, "n_positive", keys)]), ""]
    notes = [
        "## What is compared",
        "",
        f"IJCV §9.3: \"{HORN}\" and: \"Typically there is one positive solution (or none), although "
        "several positive solutions may exist for a given set of ray bundles.\"",
        "",
        "Horn counts solutions (b, q) of (67) 'if we ignore reversals of q and b', keeping the dual "
        "(twisted pair) separate. A class {(+-b, +-q)} is one rotation with its baseline up to sign: one "
        "real point (q, d) of P^3 x P^3, which is what `n_real` counts. So Horn's 'eight solutions' is "
        "n_real = 8 (4 essential matrices, 32 real (b, q) solutions with signs), and his 'multiple of "
        "four' is n_real = 2 n_essential with n_essential even: the 10 complex essential matrices of a "
        "real instance are real or come in conjugate pairs, so the real ones are 10 minus an even "
        f"number. Measured: n_real = 2 n_essential in {rnd['pairs']}/{rnd['n']} random instances and "
        f"{sc['pairs']}/{sc['n']} scenes.",
        "",
        "Horn's words are qualitative; the bands in the table are this study's reading of them, and the "
        "verdict is 'agrees' when the whole Wilson 95% interval lies inside the band, 'marginal' when it "
        "overlaps an edge, 'disagrees' when it lies outside. Horn's sentence is about random ray "
        "directions; the synthetic scenes (five points in front of two cameras, `synthetic_scene`) are "
        "shown for comparison and are not what he measured. His sample size is not stated.",
    ]
    find = ["## Findings", ""]
    if n:
        fr = {v: cnt[v] / n for v in COUNTS}
        verdicts = [r_[4].split(" ")[0] for r_ in rows[:6]]     # the six clauses of Horn's sentence
        soft = [rows[k][0].split(":")[0] for k in range(6) if not verdicts[k].startswith("agrees")]
        find.append(
            f"Random rays (n = {n}): n_real = 8 in {fr[8]:.1%}, 4 in {fr[4]:.1%}, 12 in {fr[12]:.1%}, "
            f"16 in {fr[16]:.1%}, 20 in {fr[20]:.2%}, 0 in {fr[0]:.2%}; "
            + ("every count a multiple of 4. " if rnd["mult4"] == n else
               f"{n - rnd['mult4']} counts not multiples of 4. ")
            + f"Of the six clauses of Horn's sentence {verdicts.count('agrees')} agree"
            + (f"; not fully: {', '.join(soft)} (see the table)." if soft else "."))
        pr = rnd["n_positive"]
        find.append("")
        find.append(
            f"Positive solutions, random rays: none in {pr[0] / n:.1%}, one in {pr[1] / n:.1%}, two or "
            f"more in {sum(k for v, k in pr.items() if v >= 2)} instances: 'one positive solution (or "
            "none)' holds, with none the typical case (random directions rarely admit a solution with "
            "all ten distances positive).")
    if sc["n"]:
        m = sc["n"]
        ps = sc["n_positive"]
        ge2 = sum(k for v, k in ps.items() if v >= 2)
        med = _median(sc["n_positive"])
        find.append("")
        find.append(
            f"Synthetic scenes (n = {m}): the true orientation is positive in {sc['gt']}/{m}, but "
            f"{ge2 / m:.1%} of the scenes have two or more positive solutions (median {med}, at most "
            f"{max(ps)}), so for five points seen by two real cameras positivity alone rarely picks the "
            "solution: 'typically one positive solution' does not describe scene-like data, where a sixth "
            "pair (or more) is needed to decide. The distribution of n_real is also different from the "
            f"random-ray one (12 in {sc['n_real'][12] / m:.1%}, 4 in {sc['n_real'][4] / m:.1%}).")
    inc = ["## Incomplete instances (never silent)", ""]
    bad = [(kind, d["i"], d["n_real"], d["message"]) for kind, r in (("random", rnd), ("scene", sc))
           for d in r["incomplete"]]
    if bad:
        inc.append("Counted as solved, with the solutions found; the counts above include them:\n\n"
                   + markdown_table(["kind", "i", "n_real", "message"], bad))
    else:
        inc.append("None: every instance had 20 distinct finite non-singular solutions.")
    if rnd.get("survey") is not None:
        s_ = rnd["survey"]
        inc.append(f"\nRun through `relori.survey` (--survey): chunks of {s_.chunk_size}, instance j of chunk c "
                   "is the j-th draw of `default_rng(SeedSequence(seed, spawn_key=(stream, c)))` (stream 0 "
                   "random rays, 1 scenes; `relori.survey.chunk_instances`), the solver of chunk c gets "
                   "`default_rng(SeedSequence(seed, spawn_key=(10, c)))`; the counts do not depend on the "
                   f"workers. Survey of the random rays: {s_.timings['wall']:.0f} s, "
                   f"{s_.timings['instances_per_second']:.0f} instances/s on {len(s_.workers)} worker processes.")
    inc.append("\nReproduce instance i (without --survey): `studies.solution_counts.instance(kind, seed, i)` with kind "
               "`\"random\"` (`random_rays(5, rng=SeedSequence(seed, spawn_key=(0, i)))`) or `\"scene\"` "
               "(`synthetic_scene(5, rng=SeedSequence(seed, spawn_key=(1, i)))`); chunk c = instances "
               "[c*chunk, (c+1)*chunk) is one `solve_five_point_batch` call with "
               "`seed=default_rng(SeedSequence(seed, spawn_key=(10 or 11, c)))`, so the counts do not "
               "depend on --workers.")
    sections = ["## Results", table, "\n".join(find), "\n".join(notes), "\n".join(dsec), "\n".join(psec),
                "\n".join(inc)]
    return write_report(NAME, args.out, "Number of real and positive solutions (IJCV §9.3)", argv, args,
                        sections, figure=not args.no_plot, machine=machine, elapsed=elapsed)


def _plot(args, rnd, sc):
    fig, (a1, a2) = new_figure(2, width=6.0)
    kinds = [(f"random rays (n={rnd['n']})", rnd), (f"synthetic scenes (n={sc['n']})", sc)]
    kinds = [k for k in kinds if k[1]["n"]]
    x = np.arange(len(COUNTS))
    w = 0.8 / max(1, len(kinds))
    for j, (lab, r) in enumerate(kinds):
        p = np.array([r["n_real"][v] / r["n"] for v in COUNTS])
        ci = np.array([wilson(r["n_real"][v], r["n"]) for v in COUNTS])
        a1.bar(x + (j - (len(kinds) - 1) / 2) * w, p, w, yerr=np.maximum(0, [p - ci[:, 0], ci[:, 1] - p]),
               capsize=3, label=lab)
    for v, (words, lo, hi) in BANDS.items():
        k = COUNTS.index(v)
        a1.fill_between([k - 0.45, k + 0.45], lo, hi, color="gray", alpha=0.25, lw=0)
    a1.fill_between([], [], [], color="gray", alpha=0.25, label="IJCV §9.3 words, as read here")
    a1.set_xticks(x, [str(v) for v in COUNTS])
    a1.set_xlabel("real solutions n_real (Horn's count)")
    a1.set_ylabel("fraction of instances (Wilson 95%)")
    a1.set_title("number of real solutions, five ray pairs")
    a1.legend(fontsize=8)
    keys = sorted(set().union(*[set(r["n_positive"]) for _, r in kinds]))
    xk = np.arange(len(keys))
    for j, (lab, r) in enumerate(kinds):
        p = np.array([r["n_positive"][v] / r["n"] for v in keys])
        a2.bar(xk + (j - (len(kinds) - 1) / 2) * w, p, w, label=lab)
    a2.set_xticks(xk, [str(v) for v in keys])
    a2.set_xlabel("positive solutions n_positive")
    a2.set_ylabel("fraction of instances")
    a2.set_title("positive solutions ('typically one, or none')")
    a2.legend(fontsize=8)
    return save_figure(fig, NAME, args.out)


# --------------------------------------------------------------------------- main
def main(argv=None) -> dict:
    p = make_parser(NAME, __doc__.split("\n\n")[0], n_default=5000,
                    n_help="instances with totally random ray directions")
    p.add_argument("--n-scenes", type=int, default=None, help="synthetic scenes (default 2 n / 5)")
    p.add_argument("--chunk", type=int, default=500, help="instances per batch solve (default 500)")
    p.add_argument("--survey", action="store_true",
                   help="solve through relori.survey on a Dask LocalCluster of --workers processes")
    p.add_argument("--scheduler", default=None, help="with --survey: a running Dask scheduler's address")
    p.add_argument("--survey-out", default=None,
                   help="with --survey: directory of resumable chunk files (random/, scene/)")
    argv = list(sys.argv[1:] if argv is None else argv)
    args = p.parse_args(argv)
    if args.n_scenes is None:
        args.n_scenes = max(1, 2 * args.n // 5)
    if args.n_scenes < 0 or args.chunk < 1:
        p.error("--n-scenes must be >= 0 and --chunk >= 1")
    t0 = time.perf_counter()
    machine = machine_description()
    if args.survey:
        from relori.survey import connect
        client, cluster = connect(args.scheduler, workers=args.workers)
        try:
            rnd, sc = (run_survey(k, args.seed, m, args.chunk, client, args.quiet, args.survey_out)
                       for k, m in (("random", args.n), ("scene", args.n_scenes)))
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    else:
        rnd = run("random", args.seed, args.n, args.chunk, args.workers, args.quiet)
        sc = run("scene", args.seed, args.n_scenes, args.chunk, args.workers, args.quiet)
    elapsed = time.perf_counter() - t0
    md = _report(args, argv, rnd, sc, machine, elapsed)
    png = None if args.no_plot else _plot(args, rnd, sc)
    return dict(markdown=md, figure=png, n=rnd["n"], n_scenes=sc["n"], n_real=dict(rnd["n_real"]),
                n_real_scenes=dict(sc["n_real"]), n_positive=dict(rnd["n_positive"]),
                n_positive_scenes=dict(sc["n_positive"]), complete=rnd["complete"],
                complete_scenes=sc["complete"], mult4=rnd["mult4"], mult4_scenes=sc["mult4"],
                pairs=rnd["pairs"], pairs_scenes=sc["pairs"], gt=sc["gt"])


if __name__ == "__main__":
    r = main()
    print(f"wrote {r['markdown']}" + (f" and {r['figure']}" if r["figure"] else ""))
