"""The general engine on the standard benchmark systems: found against published root counts (issue 12).

Every system of :mod:`homotopy.benchmarks` (the PHCpack database, the
multiplicity benchmarks of Dayton-Zeng and Hao-Sommese-Zeng, the endgame
tests of HomotopyContinuation.jl; sources per system in that module) is
solved with ``homotopy.solve(f, start_system=S, seed=s)`` for ``--n`` seeds
(default 3) and both start systems where they differ (``"total_degree"``
always, ``"multihomogeneous"`` when the system carries the source's variable
partition, whose Bezout number is smaller).  Each solve runs in a worker
process with a time limit (``--timeout``, default 60 s): a solve that does
not return in time is killed and reported as a timeout, and the other seeds
of that system and start are then not run (reported as such), so one slow
system cannot hang the study.

Per solve the endpoints are read as a user would read them:

* **statuses**: success (non-singular) / singular / at infinity / failed
  (every other status: min_step_size, max_steps, failed), as the result
  counts them;
* **false roots**: endpoints reported as success or singular that are not
  roots: a non-finite endpoint, a relative residual
  ``max_k |f_k(x)| / sum_t |c_t| max(1, |x^e_t|)``
  (:func:`homotopy.benchmarks.relative_residual`, the componentwise
  backward error) above ``sqrt(eps) = 1.5e-8`` (a root known to half the
  digits of double precision or better passes; the multiple-root endpoints
  of the current engine have values below 1e-11, the false ones above
  1e-7), or a coordinate above ``1e8`` in modulus (an endpoint on its way to
  infinity can have a small relative residual when the top-degree terms
  nearly cancel; no root of these benchmarks exceeds ``2e2``);
* **roots found**: the remaining endpoints grouped into clusters (two
  endpoints within ``1e-5 max(1, |x|)`` in the max-norm are one root); the
  number of paths ending in a cluster is the multiplicity found (for the
  total-degree and linear-product homotopies, as many paths end at an
  isolated root as its multiplicity), so the found structure
  ``{multiplicity: roots}`` is compared with the published one;
* **known roots**: where roots are known in closed form (Wilkinson, ``(x -
  10)^8``, the singular zeros of the multiplicity benchmarks, ...), how many
  of them a cluster matches;
* **verdict**: *right* when the found structure equals the published one
  and no endpoint is a false root; otherwise what is wrong (roots lost,
  multiplicities wrong, false roots, timeout).

The time is the wall time of ``solve`` in the worker (the system built
before); the published time is PHCpack's black-box solver on a
SPARCserver-1000, from the database's ``READ_ME`` (a 1990s machine: a
reference for the order of magnitude, not a comparison).  Bertini's and
HomotopyContinuation.jl's papers report times for other instances or
machines that could not be matched to these systems, so none is quoted.

Without ``--systems``, the study also solves ``(x - 1)^2 (x - 1.001) (x + 2)`` with 16 seeds
(:func:`cluster_pair`): a double root 1e-3 from a simple one, whose three branches near 1 the
endgame's loops can enclose and average into the false root 1.000333; right means the paths end
1, 2 and 1 at -2, 1 and 1.001 and no endpoint is anywhere else.

The study is meant to be re-run as the engine improves::

    python -m studies.engine_benchmarks [--quick] [--systems a,b] [--n 3] [--timeout 60]
                                        [--threads T] [--seed 0]

``--quick`` runs a subset of small systems (under a minute).
"""

from __future__ import annotations

import importlib
import multiprocessing as mp
import sys
import time

import numpy as np

from homotopy.benchmarks import relative_residual

from ._common import (child_seed, int_seed, machine_description, make_parser, markdown_table,
                      new_figure, save_figure, write_report)

NAME = "engine_benchmarks"
RESIDUAL_TOL = float(np.sqrt(np.finfo(float).eps))
HUGE = 1e8
CLUSTER_TOL = 1e-5
QUICK = ("katsura4", "noon3", "eco5", "redeco5", "lorentz", "conform1", "camera1s", "lumped",
         "geneig", "ku10", "griewank_osborne", "decker2", "ojika2", "ojika3", "cbms1", "winding4",
         "wilkinson10", "x_minus_10_pow8")
MODES = ("total_degree", "multihomogeneous")


# --------------------------------------------------------------------------- one solve
def cluster(points) -> list:
    """Groups of indices of points within ``CLUSTER_TOL max(1, |x|)`` (max-norm), transitively."""
    P = np.asarray(points)
    n = len(P)
    label = -np.ones(n, dtype=int)
    groups = []
    for i in range(n):
        if label[i] >= 0:
            continue
        label[i] = len(groups)
        members, stack = [i], [i]
        while stack:
            j = stack.pop()
            tol = CLUSTER_TOL * max(1.0, float(np.max(np.abs(P[j]))))
            near = np.nonzero((label < 0) & (np.max(np.abs(P - P[j]), axis=1) <= tol))[0]
            label[near] = len(groups)
            members.extend(near.tolist())
            stack.extend(near.tolist())
        groups.append(sorted(members))
    return groups


def analyse(bench, res) -> dict:
    """Statuses, false roots, found roots and their multiplicities, known roots matched."""
    from homotopy import PathStatus
    names = res.status_names()
    finite = [i for i, s in enumerate(names) if s in (PathStatus.SUCCESS.value, PathStatus.SINGULAR.value)]
    X = res.solutions_all
    false, true_idx = [], []
    for i in finite:
        x = X[i]
        if (not np.isfinite(x).all() or np.max(np.abs(x)) > HUGE
                or relative_residual(bench.system, x) > RESIDUAL_TOL):
            false.append(i)
        else:
            true_idx.append(i)
    groups = [[true_idx[k] for k in g] for g in cluster(X[true_idx])] if true_idx else []
    roots = [{"point": X[g].mean(axis=0), "m": len(g)} for g in groups]
    structure = {}
    for r in roots:
        structure[r["m"]] = structure.get(r["m"], 0) + 1
    matched = 0
    for p, m in bench.known_roots:
        tol = CLUSTER_TOL * max(1.0, float(np.max(np.abs(p))))
        if any(np.max(np.abs(r["point"] - p)) <= tol for r in roots):
            matched += 1
    count = {k: 0 for k in ("success", "singular", "at_infinity", "failed")}
    for s in names:
        count[s if s in count else "failed"] += 1
    return {"counts": count, "n_false": len(false),
            "false_max_residual": max((relative_residual(bench.system, X[i]) for i in false), default=0.0),
            "structure": dict(sorted(structure.items())), "n_roots": len(roots),
            "known_matched": matched, "n_known": len(bench.known_roots),
            "jumps": int(res.jumps_detected)}


def solve_one(name: str, start: str, seed: int, threads) -> dict:
    """Build benchmark ``name``, solve it once, analyse the endpoints (runs in the worker)."""
    import homotopy
    from homotopy.benchmarks import benchmark
    b = benchmark(name)
    opts = homotopy.SolverOptions(threads=threads)
    t = time.perf_counter()
    res = homotopy.solve(b.system, start_system=start, seed=seed, options=opts)
    elapsed = time.perf_counter() - t
    out = analyse(b, res)
    out.update(time=elapsed, n_paths=res.n_paths)
    return out


CLUSTER_SYSTEM = "(x-1)^2*(x-1.001)*(x+2) = 0"
CLUSTER_ROOTS = ((-2.0, 1), (1.0, 2), (1.001, 1))
CLUSTER_SEEDS = 16


def cluster_pair(seed: int, n: int) -> list:
    """``CLUSTER_SYSTEM`` (a double root 1e-3 from a simple one) solved with ``n`` seeds: per seed
    the roots and multiplicities reported, endpoints reported as roots within ``1e-6`` of none of
    ``CLUSTER_ROOTS`` (false: the mean 1.000333 of the cluster is one), paths without a root, time;
    what the result reports (``distinct_solutions``, ``multiplicities``), not its endpoints.

    Loops of the Cauchy endgame that enclose the three branches near 1 agree on their mean, a
    point of tiny residual (issue 12, part 2); the principal part of their samples tells it from a
    limit (``homotopy.solve._classify_limits``)."""
    from homotopy import PathStatus, parse_system, solve
    system = parse_system(CLUSTER_SYSTEM, "x")
    truth = np.array([r for r, _ in CLUSTER_ROOTS])
    out = []
    for k in range(n):
        s = int_seed(child_seed(seed, 7, k))
        t = time.perf_counter()
        res = solve(system, seed=s)
        elapsed = time.perf_counter() - t
        roots, mult = res.distinct_solutions()[:, 0], res.multiplicities()   # clusters merged
        near = np.abs(roots[:, None] - truth[None, :]) <= 1e-6
        false = int(mult[~near.any(axis=1)].sum())       # paths at a reported root that is none
        found = {r: int(mult[near[:, j]].sum()) for j, (r, _) in enumerate(CLUSTER_ROOTS)}
        right = false == 0 and all(found[r] == m for r, m in CLUSTER_ROOTS)
        out.append(dict(seed=s, time=elapsed, false=false, found=found, failed=res.n_paths - int(mult.sum()),
                        right=right, windings=sorted(p.winding_number for p in res.paths
                                                     if p.status == PathStatus.SINGULAR)))
    return out


def _cluster_section(runs) -> tuple:
    """(summary row, section) of :func:`cluster_pair`'s runs."""
    n_right = sum(r["right"] for r in runs)
    n_false = sum(r["false"] > 0 for r in runs)
    t = np.median([r["time"] for r in runs])
    row = [f"{CLUSTER_SYSTEM[:-4]}: roots -2, 1 (double), 1.001 on {len(runs)} seeds, no false root",
           "every seed (issue 12)", f"{n_right}/{len(runs)} right, {n_false} with a false root, "
           f"median {t * 1e3:.0f} ms", "—", "met" if n_right == len(runs) else "not met"]
    table = [[r["seed"], ", ".join(f"{r['found'][z]}" for z, _ in CLUSTER_ROOTS), r["false"], r["failed"],
              ", ".join(map(str, r["windings"])) or "—", f"{r['time'] * 1e3:.0f} ms",
              "right" if r["right"] else "wrong"] for r in runs]
    sec = ("## A double root next to a simple one\n\n`homotopy.solve(parse_system(\"" + CLUSTER_SYSTEM
           + "\", \"x\"), seed=s)` (`s = int_seed(child_seed(seed, 7, k))`); the Cauchy endgame's loops that "
           "enclose the three branches near 1 agree on their mean 1.000333, whose residual is tiny.\n\n"
           + markdown_table(["seed", "paths at -2, 1, 1.001", "false roots", "no root", "winding numbers of the "
                             "singular ends", "time", "verdict"], table))
    return row, sec


def _worker(conn):
    while True:
        task = conn.recv()
        if task is None:
            return
        try:
            conn.send(("ok", solve_one(*task)))
        except Exception as e:  # a crash of the engine is a result of the study, not its end
            conn.send(("error", f"{type(e).__name__}: {e}"))


class Worker:
    """One worker process at a time; a task over its time limit kills it (a fresh one follows)."""

    def __init__(self):
        self._ctx = mp.get_context("spawn")
        self._proc = self._conn = None

    def _start(self):
        self._conn, child = self._ctx.Pipe()
        # by its importable name: under ``python -m`` this module is __main__
        target = importlib.import_module("studies.engine_benchmarks")._worker
        self._proc = self._ctx.Process(target=target, args=(child,), daemon=True)
        self._proc.start()
        child.close()

    def run(self, task, timeout: float):
        """``("ok", result)``, ``("error", message)`` or ``("timeout", None)``."""
        if self._proc is None or not self._proc.is_alive():
            self._start()
        self._conn.send(task)
        if self._conn.poll(timeout):
            try:
                return self._conn.recv()
            except EOFError:
                self._proc = None
                return ("error", "worker process died")
        self._proc.kill()
        self._proc.join()
        self._proc = None
        return ("timeout", None)

    def close(self):
        if self._proc is not None and self._proc.is_alive():
            self._conn.send(None)
            self._proc.join(5)
            if self._proc.is_alive():
                self._proc.kill()
        self._proc = None


# --------------------------------------------------------------------------- the table
def verdict(bench, runs) -> str:
    """'right' or what is wrong, over the seeds of one system and start."""
    problems = []
    if any(r["kind"] == "timeout" for r in runs):
        problems.append("timeout")
    if any(r["kind"] == "error" for r in runs):
        problems.append("error")
    done = [r["result"] for r in runs if r["kind"] == "ok"]
    if any(d["n_false"] for d in done):
        problems.append("false roots")
    pub = bench.multiplicities
    if any(d["n_roots"] < bench.n_roots for d in done):
        problems.append("roots lost")
    if any(d["n_roots"] > bench.n_roots for d in done):
        problems.append("too many roots")
    if any(d["structure"] != pub and d["n_roots"] == bench.n_roots for d in done):
        problems.append("multiplicities wrong")
    if not done:
        problems.append("no result")
    return "right" if not problems else ", ".join(problems)


def _structure(s: dict) -> str:
    return " + ".join(f"{k}" if m == 1 else f"{k}x{m}" for m, k in sorted(s.items())) or "0"


def _run_cell(r) -> str:
    if r["kind"] == "timeout":
        return "timeout"
    if r["kind"] == "skipped":
        return "not run"
    if r["kind"] == "error":
        return "error"
    d = r["result"]
    c = d["counts"]
    cell = f"{c['success']}/{c['singular']}/{c['at_infinity']}/{c['failed']}"
    cell += f" → {_structure(d['structure'])}"
    if d["n_false"]:
        cell += f", {d['n_false']} false"
    return cell


def _time_cell(runs) -> str:
    t = [r["result"]["time"] for r in runs if r["kind"] == "ok"]
    if not t:
        return "—"
    return f"{np.median(t):.2f} s" if np.median(t) >= 0.1 else f"{1e3 * np.median(t):.0f} ms"


def run_all(names, n_seeds, seed, timeout, threads, quiet) -> list:
    from homotopy.benchmarks import benchmark
    seeds = [int_seed(child_seed(seed, 0, k)) for k in range(n_seeds)]
    worker = Worker()
    rows = []
    try:
        for name in names:
            b = benchmark(name)
            modes = ["total_degree"] + (["multihomogeneous"] if b.multihomogeneous is not None
                                        and b.multihomogeneous < b.total_degree else [])
            for mode in modes:
                runs, stop = [], False
                for s in seeds:
                    if stop:
                        runs.append({"kind": "skipped", "seed": s})
                        continue
                    t0 = time.perf_counter()
                    kind, res = worker.run((name, mode, s, threads), timeout)
                    runs.append({"kind": kind, "seed": s, "result": res if kind == "ok" else None,
                                 "message": res if kind == "error" else None,
                                 "wall": time.perf_counter() - t0})
                    stop = kind == "timeout"
                v = verdict(b, runs)
                rows.append({"name": name, "mode": mode, "bench": b, "runs": runs, "verdict": v})
                if not quiet:
                    cells = "; ".join(_run_cell(r) for r in runs)
                    print(f"[{NAME}] {name} {mode}: {cells} - {v} ({_time_cell(runs)})",
                          file=sys.stderr, flush=True)
    finally:
        worker.close()
    return rows


def _published(b) -> str:
    return _structure(b.multiplicities)


def _report(args, argv, rows, machine, elapsed, names, pair=None) -> str:
    seeds_hdr = [f"seed {k}" for k in range(args.n)]
    table = []
    for r in rows:
        b = r["bench"]
        t_pub = "—" if b.published_time is None else f"{b.published_time:.1f} s"
        known = [x["result"] for x in r["runs"] if x["kind"] == "ok" and b.known_roots]
        kn = "—" if not b.known_roots else (
            ", ".join(f"{d['known_matched']}/{d['n_known']}" for d in known) or "—")
        table.append([b.name, r["mode"].replace("multihomogeneous", "m-hom").replace("total_degree", "total degree"),
                      r["runs"][0]["result"]["n_paths"] if r["runs"][0]["kind"] == "ok" else b.n_paths[r["mode"]],
                      _published(b)] + [_run_cell(x) for x in r["runs"]]
                     + [kn, _time_cell(r["runs"]), t_pub, r["verdict"]])
    header = ["system", "start", "paths", "published"] + seeds_hdr + ["known roots", "time (median)",
                                                                       "PHCpack (1999)", "verdict"]
    by_system = {}
    for r in rows:
        by_system.setdefault(r["name"], []).append(r)
    right = [n for n, rs in by_system.items() if all(r["verdict"] == "right" for r in rs)]
    some = [n for n, rs in by_system.items() if any(r["verdict"] == "right" for r in rs) and n not in right]
    wrong = [n for n, rs in by_system.items() if not any(r["verdict"] == "right" for r in rs)]
    false_sys = sorted({r["name"] for r in rows if "false roots" in r["verdict"]})
    lost = sorted({r["name"] for r in rows if "roots lost" in r["verdict"]})
    mult = sorted({r["name"] for r in rows if "multiplicities wrong" in r["verdict"]})
    slow = sorted({r["name"] for r in rows if "timeout" in r["verdict"]})

    def cyc(n, target):
        rs = [r for r in rows if r["name"] == f"cyclic{n}" and r["mode"] == "total_degree"]
        if not rs:
            return [f"cyclic-{n} ({'924' if n == 7 else '156'} roots), total degree", f"<= {target} s (issue 12)",
                    "not run", "—", "—"]
        r = rs[0]
        t = [x["result"]["time"] for x in r["runs"] if x["kind"] == "ok"]
        ok = r["verdict"] == "right"
        meas = (f"{np.median(t):.2f} s median, {r['verdict']}" if t else f"timeout at {args.timeout:.0f} s")
        met = "met" if ok and t and max(t) <= target else "not met"
        return [f"cyclic-{n} ({r['bench'].n_roots} roots, {r['bench'].total_degree} paths), total degree",
                f"<= {target} s, all roots (issue 12)", meas, "—", met]

    def wil(n):
        rs = [r for r in rows if r["name"] == f"wilkinson{n}"]
        if not rs:
            return [f"Wilkinson-{n}: all {n} roots", "all (issue 12)", "not run", "—", "—"]
        d = [x["result"] for x in rs[0]["runs"] if x["kind"] == "ok"]
        found = ", ".join(str(x["known_matched"]) for x in d) or "no result"
        return [f"Wilkinson-{n}: roots 1..{n} found, per seed", "all (issue 12)", found, "—",
                "met" if rs[0]["verdict"] == "right" else "not met"]

    summary = markdown_table(
        ["quantity", "claimed / target", "measured", "95% interval", "verdict"],
        [["systems with the published count and multiplicities on every seed and start, no false root",
          f"all {len(by_system)} (issue 12)", f"{len(right)}/{len(by_system)}", "—",
          "met" if len(right) == len(by_system) else "not met"],
         ["systems right with one start system but not the other", "—", f"{len(some)}", "—", "measured"],
         ["systems with false roots reported (some seed or start)", "0 (issue 12)", f"{len(false_sys)}", "—",
          "met" if not false_sys else "not met"],
         ["systems with roots lost", "0", f"{len(lost)}", "—", "met" if not lost else "not met"],
         ["systems with the right number of roots but wrong multiplicities", "0", f"{len(mult)}", "—",
          "met" if not mult else "not met"],
         ["systems over the time limit", "0", f"{len(slow)} (limit {args.timeout:.0f} s per solve)", "—",
          "met" if not slow else "not met"],
         cyc(6, 2), cyc(7, 10), wil(10), wil(12), wil(20)]
        + ([] if pair is None else [_cluster_section(pair)[0]]))
    legend = (
        "Cells per seed: success/singular/at infinity/failed path counts, then → the roots found as "
        "*count*x*multiplicity* (plain numbers are simple roots; multiplicity = paths in the cluster), "
        "and `k false` for endpoints reported as roots that are not (see the module docstring: relative "
        f"residual above {RESIDUAL_TOL:g}, a coordinate above {HUGE:g}, or not finite). *known roots*: "
        "closed-form roots matched by a found root, per seed. *published*: the source's count and "
        "multiplicity structure (sources in `homotopy.benchmarks`). *PHCpack (1999)*: total time of "
        "PHCpack's black-box solver on a SPARCserver-1000 [Verschelde, ACM TOMS 25(2), 1999; PHCpack "
        "`Demo/READ_ME`]. `not run`: a previous seed of this system and start timed out.")
    wrong_lines = []
    for r in rows:
        if r["verdict"] != "right":
            msgs = [x["message"] for x in r["runs"] if x["kind"] == "error"]
            worst = max((x["result"]["false_max_residual"] for x in r["runs"] if x["kind"] == "ok"
                         and x["result"]["n_false"]), default=None)
            extra = (f"; largest relative residual of a false root {worst:.1e}" if worst is not None
                     and np.isfinite(worst) else "")
            wrong_lines.append(f"- **{r['name']}** ({r['mode']}): {r['verdict']}{extra}"
                               + (f"; error: {msgs[0]}" if msgs else ""))
    sections = [
        "## Results\n\n" + summary,
        "## Every system\n\n" + markdown_table(header, table) + "\n\n" + legend,
        "## Wrong today\n\nSystems and start systems on which the engine does not give the published "
        "roots and multiplicities on every seed, or reports endpoints that are not roots:\n\n"
        + ("\n".join(wrong_lines) if wrong_lines else "none") + "\n\n"
        + f"Right on every seed and start: {', '.join(right) or 'none'}.\n\n"
        + f"Right with one start system only: {', '.join(some) or 'none'}.\n\n"
        + f"Wrong with every start system run: {', '.join(wrong) or 'none'}.",
    ] + ([] if pair is None else [_cluster_section(pair)[1]]) + [
        "## Method\n\n" + __doc__.split("\n\n", 1)[1].split("The study is meant")[0].strip(),
    ]
    return write_report(NAME, args.out, "The general engine on the standard benchmark systems",
                        argv, args, sections, figure=not args.no_plot, machine=machine, elapsed=elapsed)


def _plot(args, rows):
    fig, (ax,) = new_figure(1, width=12, height=5)
    labels, times, colors = [], [], []
    for r in rows:
        t = [x["result"]["time"] for x in r["runs"] if x["kind"] == "ok"]
        labels.append(f"{r['name']} ({'TD' if r['mode'] == 'total_degree' else 'MH'})")
        times.append(np.median(t) if t else args.timeout)
        colors.append("tab:green" if r["verdict"] == "right" else
                      "tab:gray" if not t else "tab:red")
    ax.bar(range(len(times)), times, color=colors)
    ax.set_yscale("log")
    ax.set_xticks(range(len(times)))
    ax.set_xticklabels(labels, rotation=90, fontsize=6)
    ax.set_ylabel("median solve time (s); grey: timeout")
    ax.set_title("benchmark systems: green right, red wrong (published count, multiplicities, no false root)")
    return save_figure(fig, NAME, args.out)


def main(argv=None) -> dict:
    p = make_parser(NAME, __doc__.split("\n\n")[0], n_default=3, n_help="seeds per system and start",
                    workers_default=1)
    p.add_argument("--quick", action="store_true", help="a subset of small systems: " + ", ".join(QUICK))
    p.add_argument("--systems", default=None, help="comma-separated benchmark names (default: all)")
    p.add_argument("--timeout", type=float, default=60.0, help="seconds per solve (default 60)")
    p.add_argument("--threads", type=int, default=None,
                   help="threads of the compiled tracker (default: the library's, every core)")
    argv = list(sys.argv[1:] if argv is None else argv)
    args = p.parse_args(argv)
    from homotopy.benchmarks import NAMES
    if args.systems:
        names = [s.strip() for s in args.systems.split(",") if s.strip()]
        unknown = [s for s in names if s not in NAMES]
        if unknown:
            p.error(f"--systems: unknown {', '.join(unknown)}; known: {', '.join(NAMES)}")
    else:
        names = list(QUICK if args.quick else NAMES)
    machine = machine_description()
    t0 = time.perf_counter()
    rows = run_all(names, args.n, args.seed, args.timeout, args.threads, args.quiet)
    pair = None if args.systems else cluster_pair(args.seed, CLUSTER_SEEDS)
    md = _report(args, argv, rows, machine, time.perf_counter() - t0, names, pair)
    png = None if args.no_plot else _plot(args, rows)
    summary = {(r["name"], r["mode"]): {"verdict": r["verdict"],
                                         "runs": [{k: v for k, v in x.items()} for x in r["runs"]]}
               for r in rows}
    return dict(markdown=md, figure=png, rows=summary, cluster_pair=pair)


if __name__ == "__main__":
    r = main()
    print(f"wrote {r['markdown']}" + (f" and {r['figure']}" if r["figure"] else ""))
