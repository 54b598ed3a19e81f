"""Tracker settings for one start-system kind: linear-product starts on projective groups only.

A system whose variable groups are all projective, solved from the linear-product start system
(``solve(..., start_system="multihomogeneous")``, the default), has no homogenising coordinate:
no path can diverge, the pipeline tracks straight from ``t = 1`` to ``t = 0`` and judges the
endpoints in the compiled tracker (residual, condition, coincidences), and a jump shows as two
coinciding endpoints, which are re-tracked with ``CONSERVATIVE``.  The tuning of
``studies/tracker_tuning.py`` chose ``DEFAULT`` over families that include clustered roots of an
affine univariate polynomial (``max_contraction=0.01``, ``growth=2``); this study asks whether this
kind of system can be tracked with fewer steps without losing a root.

Families (``--n`` systems each, random standard normal coefficients on every monomial of the
given multidegree, so that every system has its multihomogeneous Bezout number of non-singular
roots): six bilinear equations on P^3 x P^3 (real and complex; 20 roots, the systems of
``engine_speed``), four bilinear equations on P^2 x P^2 (complex; 6 roots), three trilinear
equations on P^1 x P^1 x P^1 (real; 6 roots), and three equations of bidegree (2, 1) on
P^2 x P^1 (complex; 12 roots).

Every candidate setting solves every system with the same seed (``solve(f, seed=k,
options=SolverOptions(tracker=T))``: the same start system, patches and gamma), in a rotating
order per system, so that a drifting load favours none; a reference solve with
``SolverOptions(tracker=CONSERVATIVE)`` and an independent seed gives the roots each solve must
find.  Per candidate and family: tracker steps per path over the whole pipeline
(``SolveResult.n_steps``), instances not complete (fewer non-singular distinct solutions than the
Bezout number), reference roots lacking (projective distance 1e-6), jumps detected and repaired,
and the wall time relative to ``DEFAULT``'s on the same system (median of per-system ratios).

The rule: the candidate of least steps per path (geometric mean over the families of the ratio
to ``DEFAULT``) among those with no incomplete instance, no lacking reference root and no jump
detected (a first-pass error, even where the repair mends it), on every family; ties within 2%
go to an existing preset, then to ``DEFAULT``.  (The first run's rule allowed repaired jumps;
its pick, ``target 0.03, max_correction 0.15``, 2% fewer steps than ``FAST``, had two jumps on
``bidegree21``, ``FAST`` none: the rule was tightened after that run, and the report says so.)
"""

from __future__ import annotations

import itertools
import sys
import time

import numpy as np

import homotopy
from homotopy import CONSERVATIVE, DEFAULT, FAST, SolverOptions, TrackerOptions
from homotopy.solve import first_pass_tracker, system_bounds

from .tracker_tuning import match
from ._common import (Progress, child_seed, fraction_cell, int_seed, machine_description, make_parser,
                      markdown_table, median_ci, new_figure, save_figure, write_report)

NAME = "projective_presets"

#: The candidates: the library's presets, the pre-tuning DEFAULT (max_contraction 0.1, growth 3),
#: FAST with tracker_tuning's proposed max_correction, and FAST with a larger target.
CANDIDATES = {
    "DEFAULT": DEFAULT,
    "FAST": FAST,
    "pre-tuning DEFAULT": TrackerOptions(max_contraction=0.1, growth=3.0),
    "FAST, max_correction 0.05": TrackerOptions(target_correction=1e-2, max_correction=0.05,
                                                max_contraction=0.1, growth=3.0),
    "target 0.03, max_correction 0.15": TrackerOptions(target_correction=3e-2, max_correction=0.15,
                                                       max_contraction=0.1, growth=3.0),
}
#: The existing presets (the tie-break prefers them).
PRESETS = ("DEFAULT", "FAST")

#: key -> (description, group dimensions, per-equation degrees in each group, real coefficients)
FAMILIES = {
    "bilinear_real": ("6 bilinear equations on P^3 x P^3, real", (3, 3), [(1, 1)] * 6, True),
    "bilinear_complex": ("6 bilinear equations on P^3 x P^3, complex", (3, 3), [(1, 1)] * 6, False),
    "bilinear_p2p2": ("4 bilinear equations on P^2 x P^2, complex", (2, 2), [(1, 1)] * 4, False),
    "trilinear_p1": ("3 trilinear equations on P^1 x P^1 x P^1, real", (1, 1, 1), [(1, 1, 1)] * 3, True),
    "bidegree21": ("3 equations of bidegree (2, 1) on P^2 x P^1, complex", (2, 1), [(2, 1)] * 3, False),
}


def _monomials(dim, degree):
    """Exponent vectors of all monomials of ``degree`` in ``dim + 1`` variables."""
    return [e for e in itertools.product(range(degree + 1), repeat=dim + 1) if sum(e) == degree]


def random_multihomogeneous(rng, dims, degrees, real):
    """Equations with random coefficients on every monomial of their multidegree."""
    sizes = [d + 1 for d in dims]
    offsets = np.concatenate([[0], np.cumsum(sizes)])
    groups = [homotopy.VariableGroup(tuple(range(offsets[g], offsets[g + 1])), True) for g in range(len(dims))]
    exps, coefs = [], []
    for degs in degrees:
        rows = [np.concatenate(parts) for parts in itertools.product(*[_monomials(d, k) for d, k in zip(dims, degs)])]
        c = rng.standard_normal(len(rows))
        if not real:
            c = c + 1j * rng.standard_normal(len(rows))
        exps.append(np.array(rows, dtype=np.int64))
        coefs.append(c)
    return homotopy.PolynomialSystem(exps, coefs, groups=groups)


def run_family(key, n, seed, progress=None):
    """Every candidate and the reference on ``n`` systems of a family: per-candidate arrays."""
    _, dims, degrees, real = FAMILIES[key]
    stream = list(FAMILIES).index(key)
    names = list(CANDIDATES)
    rec = {c: dict(time=[], steps=[], incomplete=0, lacking=0, jumps=0, unrepaired=0) for c in names}
    bezout = None
    for k in range(n):
        f = random_multihomogeneous(np.random.default_rng(child_seed(seed, stream, 0, k)), dims, degrees, real)
        groups = [g.indices for g in f.groups]
        if bezout is None:
            bezout = int(system_bounds(f)["multihomogeneous"])
        s = int_seed(child_seed(seed, stream, 1, k))
        ref = homotopy.solve(f, seed=int_seed(child_seed(seed, stream, 2, k)),
                             options=SolverOptions(tracker=CONSERVATIVE)).solutions()
        order = names[k % len(names):] + names[:k % len(names)]
        for c in order:
            o = SolverOptions(tracker=CANDIDATES[c])
            t = time.perf_counter()
            r = homotopy.solve(f, seed=s, options=o)
            dt = time.perf_counter() - t
            q = rec[c]
            q["time"].append(dt)
            q["steps"].append(r.n_steps / r.n_paths)
            sols = r.solutions()
            found, distinct, _ = match(ref, sols, groups)   # projective distances, MATCH_TOL
            q["incomplete"] += not (r.n_success == bezout and distinct == bezout)
            q["lacking"] += len(ref) - found
            q["jumps"] += r.jumps_detected
            q["unrepaired"] += r.jumps_detected - r.jumps_repaired
        if progress is not None:
            progress.update()
    for q in rec.values():
        q["time"], q["steps"] = np.array(q["time"]), np.array(q["steps"])
    return dict(bezout=bezout, n=n, rec=rec)


def choose(results):
    """The rule of the module docstring: (pick, admissible names, geometric-mean step ratios)."""
    names = list(CANDIDATES)
    ratio = {c: float(np.exp(np.mean([np.log(res["rec"][c]["steps"].mean() / res["rec"]["DEFAULT"]["steps"].mean())
                                      for res in results.values()]))) for c in names}
    ok = [c for c in names if all(res["rec"][c]["incomplete"] == 0 and res["rec"][c]["lacking"] == 0
                                  and res["rec"][c]["jumps"] == 0 for res in results.values())]
    if not ok:
        return None, ok, ratio
    best = min(ratio[c] for c in ok)
    tied = [c for c in ok if ratio[c] <= 1.02 * best]
    presets = [c for c in tied if c in PRESETS]
    pick = ("DEFAULT" if "DEFAULT" in presets else presets[0]) if presets else min(tied, key=ratio.get)
    return pick, ok, ratio


def library_choice() -> str:
    """The candidate that ``solve`` with ``SolverOptions()`` uses for this kind of system."""
    chosen = first_pass_tracker(SolverOptions(), "multihomogeneous", projective_only=True)
    for c, T in CANDIDATES.items():
        if T == chosen:
            return c
    return "none of the candidates"


def main(argv=None) -> dict:
    p = make_parser(NAME, __doc__.splitlines()[0], n_default=300, n_help="systems per family")
    p.add_argument("--families", default=None, help="comma-separated keys of FAMILIES (default: all)")
    args = p.parse_args(argv)
    keys = list(FAMILIES) if args.families is None else args.families.split(",")
    for k in keys:
        if k not in FAMILIES:
            p.error(f"--families: unknown family {k!r} (known: {', '.join(FAMILIES)})")
    machine = machine_description()
    t0 = time.perf_counter()
    homotopy.solve(random_multihomogeneous(np.random.default_rng(0), (1, 1), [(1, 1)] * 2, True), seed=0)
    results = {}
    for key in keys:
        prog = Progress(key, args.n, enabled=not args.quiet)
        results[key] = run_family(key, args.n, args.seed, prog)
        prog.close()
    pick, ok, ratio = choose(results)
    lib = library_choice()
    names = list(CANDIDATES)
    rows = []
    for key, res in results.items():
        for c in names:
            q = res["rec"][c]
            rel = q["time"] / res["rec"]["DEFAULT"]["time"]
            med, (lo, hi) = median_ci(rel)
            inc, inc_ci = fraction_cell(q["incomplete"], res["n"])
            rows.append([key, c, f"{q['steps'].mean():.1f}", f"{q['steps'].mean() / res['rec']['DEFAULT']['steps'].mean():.3f}",
                         f"{inc} {inc_ci}", q["lacking"], f"{q['jumps']} / {q['jumps'] - q['unrepaired']}",
                         f"{med:.3f} [{lo:.3f}, {hi:.3f}]", f"{1e3 * np.median(q['time']):.2f} ms"])
    summary = [["candidate", "settings", "steps per path vs DEFAULT (geometric mean over families)", "admissible"]]
    srows = [[c, repr(CANDIDATES[c]).replace("TrackerOptions", ""), f"{ratio[c]:.3f}", "yes" if c in ok else "no"]
             for c in names]
    verdict = [
        "| quantity | target | measured | verdict |", "|---|---|---|---|",
        f"| the pick of the rule | fewest steps, no root lost, no jump | {pick} ({ratio.get(pick, float('nan')):.3f}x DEFAULT's steps) | {'measured' if pick else 'no admissible candidate'} |",
        f"| the library's tracker for this kind (`SolverOptions()`) | the pick | {lib} | {'met' if lib == pick else 'not met'} |",
    ]
    sections = [
        "## Results\n\n" + "\n".join(verdict),
        "## Candidates\n\n" + markdown_table(summary[0], srows),
        "## Per family\n\nSteps: tracker steps (accepted + rejected) per path over the whole pipeline. "
        "Incomplete: fewer distinct non-singular solutions than the Bezout number (Wilson 95% interval). "
        "Lacking: reference roots (CONSERVATIVE, independent seed) with no solution within 1e-6. "
        "Time: median over the systems of the wall-time ratio to DEFAULT on the same system "
        "(distribution-free 95% interval), default threads; the candidates run in a rotating "
        "order per system.\n\n" + markdown_table(
            ["family", "candidate", "steps/path", "vs DEFAULT", "incomplete", "lacking", "jumps detected / repaired",
             "time vs DEFAULT", "median time"], rows),
        "## Families\n\n" + "\n".join(f"- `{k}`: {FAMILIES[k][0]}; {results[k]['bezout']} roots, n = {results[k]['n']}."
                                      for k in results),
        "## Notes\n\n" + (__doc__.split("\n\n", 1)[1]),
    ]
    figure = not args.no_plot
    if figure:
        fig, ax = new_figure(1, 7.0, 4.0)
        for i, c in enumerate(names):
            ax[0].bar(np.arange(len(results)) + 0.15 * i, [res["rec"][c]["steps"].mean() for res in results.values()],
                      width=0.15, label=c)
        ax[0].set_xticks(np.arange(len(results)) + 0.3, list(results), rotation=20, fontsize=8)
        ax[0].set_ylabel("tracker steps per path")
        ax[0].legend(fontsize=7)
        save_figure(fig, NAME, args.out)
    path = write_report(NAME, args.out, "Tracker settings for linear-product starts on projective groups", argv
                        if argv is not None else sys.argv[1:], args, sections, figure=figure, machine=machine,
                        elapsed=time.perf_counter() - t0)
    if not args.quiet:
        print(path, file=sys.stderr)
    return dict(pick=pick, admissible=ok, ratio=ratio, library=lib,
                results={k: dict(bezout=v["bezout"], n=v["n"],
                                 rec={c: dict(incomplete=q["incomplete"], lacking=q["lacking"],
                                              steps=float(q["steps"].mean()), jumps=q["jumps"],
                                              unrepaired=q["unrepaired"]) for c, q in v["rec"].items()})
                         for k, v in results.items()})


if __name__ == "__main__":
    main()
