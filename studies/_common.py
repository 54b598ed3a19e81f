"""Shared helpers of the studies: arguments, seeds, parallel tasks, progress, statistics, reports.

Every study is a module ``studies.<name>`` with a ``main(argv=None) -> dict``
that parses its arguments with :func:`make_parser`, runs, writes
``<out>/<name>.md`` (a table: claim or target, measurement, 95% interval,
verdict) and ``<out>/<name>.png``, and returns a summary dict (used by the
smoke tests).

Seeds
-----
Every random draw of a study comes from :func:`child_seed`\\ ``(seed, stream,
i)``, the ``i``-th child of the ``stream``-th child of
``numpy.random.SeedSequence(seed)`` (the same as
``SeedSequence(seed).spawn(stream + 1)[stream].spawn(i + 1)[i]``).  Tasks
are cut into chunks of a size that does not depend on ``--workers`` and
each chunk draws its own seeds, so the measured counts do not depend on the
number of worker processes (timings do, and are measured separately).
"""

from __future__ import annotations

import argparse
import cProfile
import datetime
import importlib
import math
import os
import platform
import pstats
import shlex
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

__all__ = ["RESULTS_DIR", "make_parser", "child_seed", "int_seed", "Progress", "run_tasks",
           "wilson", "fraction_cell", "median_ci", "machine_description", "markdown_table",
           "write_report", "save_figure", "profile_fractions", "parallel_note", "new_figure"]

RESULTS_DIR = Path(__file__).resolve().parent / "results"
Z95 = 1.959963984540054


# --------------------------------------------------------------------------- arguments
def make_parser(name: str, description: str, *, n_default: int, n_help: str,
                workers_default: int = 2) -> argparse.ArgumentParser:
    """The common command line: ``--n --seed --workers --no-plot --out --quiet``.

    Studies add their own options to the returned parser.
    """
    p = argparse.ArgumentParser(prog=f"python -m studies.{name}", description=description)
    p.add_argument("--n", type=_positive_int, default=n_default,
                   help=f"{n_help} (default {n_default})")
    p.add_argument("--seed", type=_nonnegative_int, default=0,
                   help="root seed of every random draw (default 0)")
    p.add_argument("--workers", type=_positive_int, default=workers_default,
                   help=f"worker processes for the parallel parts (default {workers_default})")
    p.add_argument("--no-plot", action="store_true", help="do not write the .png (no matplotlib)")
    p.add_argument("--out", type=Path, default=RESULTS_DIR,
                   help="output directory (default studies/results)")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    return p


def _positive_int(s):
    v = int(s)
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {s}")
    return v


def _nonnegative_int(s):
    v = int(s)
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {s}")
    return v


# --------------------------------------------------------------------------- seeds
def child_seed(seed: int, *key: int) -> np.random.SeedSequence:
    """``SeedSequence(seed)`` spawned along ``key`` (e.g. ``(stream, i)``)."""
    return np.random.SeedSequence(int(seed), spawn_key=tuple(int(k) for k in key))


def int_seed(ss: np.random.SeedSequence) -> int:
    """A 32-bit int drawn from a SeedSequence (for APIs that record int seeds)."""
    return int(ss.generate_state(1, np.uint32)[0])


# --------------------------------------------------------------------------- progress
class Progress:
    """A progress line on stderr at most every ``every`` seconds, and at the end.

    Parameters
    ----------
    label : str
    total : int
    every : float
        Seconds between lines. Default 10.
    enabled : bool
    """

    def __init__(self, label: str, total: int, *, every: float = 10.0, enabled: bool = True):
        self.label, self.total, self.every, self.enabled = label, int(total), every, enabled
        self.done = 0
        self.t0 = self.t_last = time.perf_counter()

    def update(self, k: int = 1):
        self.done += k
        now = time.perf_counter()
        if self.enabled and now - self.t_last >= self.every:
            self.t_last = now
            self._line(now)

    def close(self):
        if self.enabled:
            self._line(time.perf_counter(), final=True)

    def _line(self, now, final=False):
        el = now - self.t0
        frac = self.done / self.total if self.total else 1.0
        eta = "" if final or frac == 0 else f", eta {el * (1 - frac) / frac:.0f} s"
        print(f"[{self.label}] {self.done}/{self.total} ({100 * frac:.0f}%), "
              f"{el:.0f} s{eta}{' - done' if final else ''}", file=sys.stderr, flush=True)


# --------------------------------------------------------------------------- tasks
def _importable(fn):
    """Refer to a task function through its real module name when run as ``python -m``."""
    if getattr(fn, "__module__", None) == "__main__":
        spec = getattr(sys.modules["__main__"], "__spec__", None)
        if spec is not None and spec.name:
            return getattr(importlib.import_module(spec.name), fn.__name__)
    return fn


def run_tasks(fn, tasks, workers: int, progress: Progress = None) -> list:
    """``[fn(*t) for t in tasks]``, over ``workers`` processes when ``workers > 1``.

    Results come back in task order; ``progress`` is advanced per finished task.
    """
    tasks = list(tasks)
    if workers <= 1 or len(tasks) <= 1:
        out = []
        for t in tasks:
            out.append(fn(*t))
            if progress is not None:
                progress.update()
        return out
    fn = _importable(fn)
    out = [None] * len(tasks)
    with ProcessPoolExecutor(max_workers=min(workers, len(tasks))) as ex:
        futs = {ex.submit(fn, *t): i for i, t in enumerate(tasks)}
        for f in as_completed(futs):
            out[futs[f]] = f.result()
            if progress is not None:
                progress.update()
    return out


# --------------------------------------------------------------------------- statistics
def wilson(k: int, n: int, z: float = Z95):
    """Wilson score interval (95% by default) for a binomial proportion ``k / n``."""
    if n <= 0:
        return (float("nan"), float("nan"))
    p = k / n
    den = 1 + z * z / n
    c = (p + z * z / (2 * n)) / den
    w = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, c - w), min(1.0, c + w))


def fraction_cell(k: int, n: int):
    """``("k/n = 0.9990", "[0.9983, 0.9994]")`` for a table."""
    lo, hi = wilson(k, n)
    return f"{k}/{n} = {k / n:.4f}" if n else "0/0", f"[{lo:.4f}, {hi:.4f}]"


def median_ci(x, conf: float = 0.95):
    """Median and a distribution-free confidence interval from order statistics.

    The interval ``[x_(j), x_(k)]`` with ranks from the Binomial(n, 1/2)
    distribution covers the population median with probability >= ``conf``
    (for n >= 6; smaller samples give the sample range).
    """
    x = np.sort(np.asarray(x, dtype=float))
    n = len(x)
    if n == 0:
        return float("nan"), (float("nan"), float("nan"))
    med = float(np.median(x))
    if n < 6:
        return med, (float(x[0]), float(x[-1]))
    from scipy.stats import binom
    # 1-based ranks r and n - r + 1 with P(Binomial(n, 1/2) <= r - 1) < (1 - conf) / 2
    r = max(int(binom.ppf((1 - conf) / 2, n, 0.5)), 1)
    return med, (float(x[r - 1]), float(x[n - r]))


# --------------------------------------------------------------------------- machine
def machine_description() -> dict:
    """CPU, cores, load, Python/numpy/BLAS and the library commit, for the report."""
    d = {"platform": platform.platform(), "python": platform.python_version(),
         "numpy": np.__version__, "cpu_count": os.cpu_count()}
    try:
        d["usable_cpus"] = len(os.sched_getaffinity(0))
    except AttributeError:
        d["usable_cpus"] = os.cpu_count()
    cpu = platform.processor()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    d["cpu"] = cpu or "unknown"
    try:
        cfg = np.show_config(mode="dicts")
        blas = cfg["Build Dependencies"]["blas"]
        d["blas"] = f"{blas.get('name')} {blas.get('version', '')}".strip()
    except Exception:  # older numpy: no dict mode
        d["blas"] = "unknown"
    d["load_average"] = _loadavg()
    try:
        root = Path(__file__).resolve().parent.parent
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True,
                              text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "homotopy", "relori"], cwd=root,
                               capture_output=True, text=True, timeout=10).stdout.strip()
        d["library_commit"] = (head + (" + uncommitted library changes" if dirty else "")) or "unknown"
    except Exception:
        d["library_commit"] = "unknown"
    return d


def _loadavg() -> str:
    try:
        return "%.2f %.2f %.2f" % os.getloadavg()
    except (OSError, AttributeError):
        return "unknown"


def parallel_note(ratio: float, workers: int) -> str:
    """A sentence on a multi-process throughput ratio (empty when it scaled)."""
    if ratio >= 0.75 * workers:
        return ""
    return (f"{workers} processes at once gave {ratio:.2f}x the throughput of one, not about "
            f"{workers}x: other sessions share this machine (see the load averages above), and a "
            "large batch is memory-heavy (the dense per-instance coefficient matrices; see the "
            "stage-cost table of `engine_speed`), so two processes also compete for "
            "memory bandwidth. This run cannot separate the two causes.")


# --------------------------------------------------------------------------- reports
def markdown_table(header, rows) -> str:
    """A GitHub-flavoured markdown table; cells are converted with ``str``."""
    def esc(c):
        return str(c).replace("|", "\\|").replace("\n", " ")
    lines = ["| " + " | ".join(esc(h) for h in header) + " |",
             "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(esc(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


_REPO = Path(__file__).resolve().parents[1]


def shown_path(v):
    """``v`` as a report shows it: an absolute path relative to the repository when it lies
    inside it, else ``DIR`` (a scratch location of this machine, not part of the result)."""
    if not (isinstance(v, (str, os.PathLike)) and os.path.isabs(v)):
        return v
    try:
        return str(Path(v).resolve().relative_to(_REPO))
    except ValueError:
        return "DIR"


def write_report(name: str, out_dir, title: str, argv, args, sections, *, figure: bool,
                 machine: dict = None, elapsed: float = None) -> Path:
    """Write ``<out_dir>/<name>.md``: title, command, parameters, machine, sections, figure link."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    machine = machine or machine_description()
    shown = [shown_path(a) if not a.startswith("--") else
             "=".join([a.split("=", 1)[0]] + [shown_path(x) for x in a.split("=", 1)[1:]])
             for a in map(str, argv or ())]
    cmd = "python -m studies." + name + ("" if not shown else " " + shlex.join(shown))
    params = ", ".join(f"{k}={shown_path(v)}" for k, v in sorted(vars(args).items())
                       if k not in ("out", "quiet", "no_plot"))
    now = datetime.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z")
    head = [f"# {title}", "",
            f"Generated by `{cmd}` on {now}" + (f" in {elapsed:.0f} s." if elapsed else "."),
            f"Parameters: {params}.", "",
            "Machine: " + f"{machine['cpu']}, {machine['cpu_count']} CPUs "
            f"({machine['usable_cpus']} usable), {machine['platform']}, Python {machine['python']}, "
            f"numpy {machine['numpy']} ({machine['blas']}); load average at start "
            f"{machine['load_average']}, at the end {_loadavg()} (1, 5, 15 min; the machine is "
            "shared, so timings are upper bounds); "
            f"library commit {machine['library_commit']}.", ""]
    body = "\n\n".join(s.strip("\n") for s in sections)
    tail = f"![{name}]({name}.png)" if figure else "(figure not written: --no-plot)"
    path = out_dir / f"{name}.md"
    path.write_text("\n".join(head) + "\n" + body + "\n\n" + tail + "\n")
    return path


def save_figure(fig, name: str, out_dir) -> Path:
    """Save a matplotlib figure as ``<out_dir>/<name>.png`` and close it."""
    import matplotlib.pyplot as plt
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{name}.png"
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return path


def new_figure(ncols: int, width: float = 5.0, height: float = 4.0):
    """A headless (Agg) matplotlib figure with ``ncols`` axes."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, ncols, figsize=(width * ncols, height))
    return fig, np.atleast_1d(axes)


# --------------------------------------------------------------------------- profiling
def profile_fractions(fn, categories, info=()) -> dict:
    """Run ``fn()`` under cProfile; cumulative time of each category as a fraction of the total.

    Parameters
    ----------
    fn : callable
    categories : list of (label, predicate(filename, funcname) -> bool)
        Categories should not be nested in one another (the fractions are
        cumulative times, which would double count); what they leave is
        reported as ``"other"``.
    info : list of (label, predicate)
        Further functions whose cumulative fraction is reported separately
        (they may contain the categories).

    Returns
    -------
    dict
        ``{"total": wall seconds, "fractions": {label: fraction, ..., "other": f},
        "info": {label: fraction}, "calls": {label: number of calls}}``.
        cProfile adds overhead to every Python call, which inflates the
        Python-heavy categories a little.
    """
    pr = cProfile.Profile()
    t = time.perf_counter()
    pr.enable()
    fn()
    pr.disable()
    wall = time.perf_counter() - t
    st = pstats.Stats(pr)
    total = max(st.total_tt, 1e-12)

    def cum(pred):
        hits = [v for (fname, _line, func), v in st.stats.items() if pred(fname, func)]
        return sum(v[3] for v in hits) / total, sum(v[1] for v in hits)
    fr, calls, inf = {}, {}, {}
    for label, pred in categories:
        fr[label], calls[label] = cum(pred)
    fr["other"] = max(0.0, 1.0 - sum(fr.values()))
    for label, pred in info:
        inf[label], calls[label] = cum(pred)
    return {"total": wall, "fractions": fr, "info": inf, "calls": calls}
