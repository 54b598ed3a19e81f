"""Throughput of surveys on a Dask LocalCluster against a plain loop, by workers and chunk size (issue 14).

Part 1, many instances.  ``--n`` random-ray instances per measurement, cut
into chunks of each ``--chunks`` size, solved (a) by a plain loop in a fresh
Python process (warmed up by a tiny run): for each chunk, ``chunk_instances`` + ``solve_five_point_batch``
(one tracker thread, the survey's seeds), nothing else; (b) by
``relori.survey.survey`` on a LocalCluster of each ``--cluster-workers``
count (single-threaded worker processes; cluster start-up and a warm-up
chunk excluded and reported apart).  The survey does the same work plus its
own: aggregation (histograms, n_essential, the failed instances), shipping
the results and, without ``--no-files``, writing one ``.npz`` per chunk.
Measurements are interleaved (loop, survey 1 worker, survey 2 workers, ...)
``--reps`` times and the ratios are taken within a repetition, since the
machine is shared.  Overhead = time per instance of the survey on one worker
/ that of the loop - 1 (goal: <= 10% at chunks of 10^4), in wall time and in
CPU seconds (user + system of this process, which holds the client, the
scheduler and the nannies, and of the workers, against the loop's process
CPU: less sensitive to the other sessions' load than wall time).  Every survey's
histogram must equal the loop's (checked).

Part 2, one large system.  The (b, q) system of IJCV (67) of one random-ray
instance from its total-degree start (972 paths, most of them to infinity
through the endgame): ``homotopy.solve`` on this process (every core)
against ``solve(..., client=)`` on the same clusters; the results must be
identical (checked).

Usage::

    python -m studies.survey_scaling [--n 20000] [--chunks 1000,10000] [--cluster-workers 1,2] [--reps 3]
"""

from __future__ import annotations

import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from relori.survey import MAX_COUNT, chunk_instances, connect, survey

from ._common import machine_description, make_parser, markdown_table, new_figure, save_figure, write_report

NAME = "survey_scaling"
GOAL = 0.10


def _ints(s):
    v = [int(x) for x in s.split(",") if x.strip()]
    if not v or min(v) < 1:
        raise ValueError(f"expected a comma-separated list of positive integers, got {s!r}")
    return v


def plain_loop(n, chunk, seed):
    """The baseline: chunks solved one after another here; (seconds, n_real histogram)."""
    from relori import solve_five_point_batch
    t = time.perf_counter()
    hist = np.zeros(MAX_COUNT + 1, dtype=np.int64)
    for c, lo in enumerate(range(0, n, chunk)):
        L, R, _ = chunk_instances("random-rays", seed, c, min(chunk, n - lo))
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(10, c)))
        res = solve_five_point_batch(L, R, seed=rng, threads=1)
        hist += np.bincount([r.n_real for r in res], minlength=MAX_COUNT + 1)
    return time.perf_counter() - t, hist


def _loop_elsewhere(n, chunk, seed):
    """:func:`plain_loop` in a fresh Python process (not the one that holds the clusters'
    schedulers and nannies, whose threads would share its CPU and GIL): (wall s, CPU s, hist)."""
    import json
    import subprocess
    code = ("import json, sys, time\n"
            "from studies.survey_scaling import plain_loop\n"
            "plain_loop(20, 10, 1)\n"                             # imports and caches, as a warm worker
            "c = time.process_time()\n"
            f"wall, hist = plain_loop({int(n)}, {int(chunk)}, {int(seed)})\n"
            "print(json.dumps([wall, time.process_time() - c, hist.tolist()]))\n")
    root = str(Path(__file__).resolve().parent.parent)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=root, check=True)
    wall, cpu, hist = json.loads(out.stdout.strip().splitlines()[-1])
    return wall, cpu, np.array(hist)


def _cpu_seconds(pids):
    """User + system CPU seconds of processes (all their threads)."""
    import psutil
    tot = 0.0
    for pid in pids:
        c = psutil.Process(pid).cpu_times()
        tot += c.user + c.system
    return tot


def _cluster_pids(client):
    """This process (client, scheduler and, for a LocalCluster, the nannies), the workers and
    their parents (the nannies: this process again for a LocalCluster), each once."""
    import os

    import psutil
    w = list(client.run(os.getpid).values())
    return sorted({os.getpid(), *w, *(psutil.Process(p).parent().pid for p in w)})


def _survey_run(client, n, chunk, seed, files):
    """(wall seconds, CPU seconds of every process of the cluster, SurveyResult)."""
    out = tempfile.mkdtemp(prefix="survey_scaling_") if files else None
    pids = _cluster_pids(client)
    try:
        c0 = _cpu_seconds(pids)
        t = time.perf_counter()
        s = survey("random-rays", n, seed=seed, chunk_size=chunk, client=client, out=out)
        return time.perf_counter() - t, _cpu_seconds(pids) - c0, s
    finally:
        if out:
            shutil.rmtree(out, ignore_errors=True)


def _system_part(clients, reps, seed):
    from homotopy import solve
    from homotopy.tracker import default_threads
    from relori import bq_system, random_rays
    f = bq_system(random_rays(5, rng=seed))
    rows, same = [], True
    ref = None
    times = {"local": []}
    for k in clients:
        times[k] = []
    for _ in range(reps):
        t = time.perf_counter()
        ref = solve(f, start_system="total_degree", seed=seed)
        times["local"].append(time.perf_counter() - t)
        for k, cl in clients.items():
            t = time.perf_counter()
            r = solve(f, start_system="total_degree", seed=seed, client=cl)
            times[k].append(time.perf_counter() - t)
            same &= bool(np.array_equal(r.status, ref.status) and np.array_equal(r.x, ref.x)
                         and r.n_steps == ref.n_steps)
    loc = np.median(times["local"])
    rows.append((f"this process ({default_threads()} tracker threads)", f"{loc:.2f}", "1.00", "-"))
    for k in clients:
        m = np.median(times[k])
        rows.append((f"client: LocalCluster, {k} worker(s)", f"{m:.2f}", f"{loc / m:.2f}",
                     "identical" if same else "DIFFERENT"))
    return dict(rows=rows, same=same, n_paths=ref.n_paths, n_success=ref.n_success,
                n_infinity=ref.n_at_infinity, times={k: float(np.median(v)) for k, v in times.items()})


def main(argv=None) -> dict:
    p = make_parser(NAME, __doc__.split("\n\n")[0], n_default=20000,
                    n_help="random-ray instances per measurement")
    p.add_argument("--chunks", default="1000,10000", help="chunk sizes (default 1000,10000)")
    p.add_argument("--cluster-workers", default="1,2", help="LocalCluster sizes (default 1,2)")
    p.add_argument("--reps", type=int, default=3, help="interleaved repetitions (default 3)")
    p.add_argument("--system-reps", type=int, default=3, help="part 2 repetitions (default 3; 0 skips)")
    p.add_argument("--no-files", action="store_true", help="surveys without an output directory")
    argv = list(sys.argv[1:] if argv is None else argv)
    args = p.parse_args(argv)
    try:
        chunks, wks = _ints(args.chunks), _ints(args.cluster_workers)
    except ValueError as e:
        p.error(str(e))
    if args.reps < 1 or args.system_reps < 0:
        p.error("--reps must be >= 1 and --system-reps >= 0")
    t0 = time.perf_counter()
    machine = machine_description()
    clients, startup = {}, {}
    try:
        for k in wks:
            t = time.perf_counter()
            clients[k] = connect(workers=k)
            survey("random-rays", 2 * k, chunk_size=1, seed=args.seed + 1, client=clients[k][0])   # warm-up
            startup[k] = time.perf_counter() - t
        res = {(c, k): [] for c in chunks for k in ["loop"] + wks}
        cpu = {(c, k): [] for c in chunks for k in ["loop"] + wks}
        agg = {(c, k): [] for c in chunks for k in wks}
        same = True
        for rep in range(args.reps):
            for c in chunks:
                tl, tc, hist = _loop_elsewhere(args.n, c, args.seed)
                res[(c, "loop")].append(tl)
                cpu[(c, "loop")].append(tc)
                for k in wks:
                    ts, cs, s = _survey_run(clients[k][0], args.n, c, args.seed, not args.no_files)
                    res[(c, k)].append(ts)
                    cpu[(c, k)].append(cs)
                    agg[(c, k)].append(s.timings["aggregate"] / max(s.timings["chunk"], 1e-12))
                    same &= bool(np.array_equal(s.hist_n_real, hist))
                if not args.quiet:
                    print(f"[{NAME}] rep {rep + 1}/{args.reps}, chunk {c}: loop {tl:.1f} s, surveys "
                          + ", ".join(f"{k} w {res[(c, k)][-1]:.1f} s" for k in wks), file=sys.stderr, flush=True)
        system = _system_part({k: v[0] for k, v in clients.items()}, args.system_reps, args.seed) \
            if args.system_reps else None
    finally:
        for cl, cluster in clients.values():
            cl.close()
            cluster.close()
    elapsed = time.perf_counter() - t0
    rows, overhead, overhead_cpu = [], {}, {}
    for c in chunks:
        loop = np.array(res[(c, "loop")])
        lcpu = np.array(cpu[(c, "loop")])
        rows.append((c, "plain loop (1 thread)", f"{np.median(loop):.1f}", f"{args.n / np.median(loop):.0f}",
                     "1.00", "-", f"{np.median(lcpu):.1f}", "-", "-"))
        for k in wks:
            sv = np.array(res[(c, k)])
            ratio = loop / sv                       # per repetition: same-run ratios
            ov = 1 / ratio - 1
            ovc = np.array(cpu[(c, k)]) / lcpu - 1  # CPU seconds of every process against the loop's
            overhead_cpu[(c, k)] = float(np.median(ovc))
            if k == 1:
                overhead[c] = (float(np.median(ov)), float(ov.min()), float(ov.max()))
            rows.append((c, f"survey, {k} worker(s)", f"{np.median(sv):.1f}", f"{args.n / np.median(sv):.0f}",
                         f"{np.median(ratio):.2f} [{ratio.min():.2f}, {ratio.max():.2f}]",
                         f"{100 * np.median(ov):+.1f}%" if k == 1 else "-",
                         f"{np.median(cpu[(c, k)]):.1f}", f"{100 * np.median(ovc):+.1f}%",
                         f"{100 * np.median(agg[(c, k)]):.1f}%"))
    table = markdown_table(["chunk", "run", "wall s (median)", "instances/s", "speed vs loop [min, max]",
                            "wall overhead (1 worker)", "CPU s, all processes", "CPU overhead",
                            "aggregation share of task time"], rows)
    big = max(chunks)
    ov = overhead.get(big)
    ovc = overhead_cpu.get((big, 1))
    verdict = ("not measured (no 1-worker cluster)" if ov is None else
               f"in wall time {100 * ov[0]:+.1f}% (range {100 * ov[1]:+.1f}% to {100 * ov[2]:+.1f}% over "
               f"{args.reps} repetitions), in CPU seconds of all the cluster's processes {100 * ovc:+.1f}%, "
               f"at chunks of {big}: " + ("meets" if max(ov[0], ovc) <= GOAL else
                                          "meets in CPU time, misses in wall time" if ovc <= GOAL else
                                          "misses")
               + f" the goal <= {100 * GOAL:.0f}%" + ("" if big >= 10_000 else
                                                       " (the goal is stated for chunks of 10^4)"))
    sections = ["## Results",
                f"Part 1: {args.n} random-ray instances per run, {args.reps} interleaved repetitions; "
                f"surveys {'with' if not args.no_files else 'without'} chunk files. Every survey's "
                f"n_real histogram equals the plain loop's: {'yes' if same else 'NO'}.",
                table,
                f"Overhead of the distributed path at equal work: {verdict}.",
                "Cluster start-up (LocalCluster + a warm-up chunk per worker, excluded above): "
                + ", ".join(f"{k} worker(s) {startup[k]:.1f} s" for k in wks) + "."]
    if system:
        sections += ["## One large system: the (b, q) total-degree start, 972 paths",
                     f"{system['n_paths']} paths, {system['n_success']} finite, {system['n_infinity']} at "
                     f"infinity; median of {args.system_reps} runs. Results with a client identical to the "
                     f"local run (status, endpoints, steps): {'yes' if system['same'] else 'NO'}.",
                     markdown_table(["run", "wall s", "speed vs this process", "result"], system["rows"])]
    md = write_report(NAME, args.out, "Surveys on Dask: throughput by workers and chunk size (issue 14)",
                      argv, args, sections, figure=not args.no_plot, machine=machine, elapsed=elapsed)
    png = None
    if not args.no_plot:
        fig, (ax,) = new_figure(1)
        for k in ["loop"] + wks:
            ax.plot(chunks, [args.n / np.median(res[(c, k)]) for c in chunks], "o-",
                    label="plain loop, 1 thread" if k == "loop" else f"survey, {k} worker(s)")
        ax.set_xscale("log")
        ax.set_xlabel("chunk size (instances per task)")
        ax.set_ylabel("instances / s")
        ax.set_title("five-point survey throughput (shared 2-core machine)")
        ax.legend(fontsize=8)
        png = save_figure(fig, NAME, args.out)
    return dict(markdown=md, figure=png, same=same, overhead=overhead, overhead_cpu=overhead_cpu, startup=startup,
                times={f"{c}/{k}": v for (c, k), v in res.items()}, system=system)


if __name__ == "__main__":
    r = main()
    print(f"wrote {r['markdown']}" + (f" and {r['figure']}" if r["figure"] else ""))
