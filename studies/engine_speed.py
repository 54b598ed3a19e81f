"""Speed of the homotopy engine with the compiled tracking core, against the engine before it (issue 3).

Issue 3's targets for the general engine, measured with baselines from the
same run:

(1) "the random bilinear systems of engine_speed <= 1 ms each": the wall
    time of ``homotopy.solve(system, seed=k)`` one system at a time over
    ``--n`` random real systems of six bilinear equations on P^3 x P^3
    (all 16 monomials ``q_i d_j``, standard normal coefficients; 20 roots,
    the 2-homogeneous Bezout number C(6, 3), Rev App. B.3): median with a
    distribution-free 95% interval, p90 with one, and the fraction with 20
    distinct non-singular solutions; also with ``SolverOptions(threads=1)``.
(2) "every system in the engine's tests at least 20x faster than today, with
    the same results": *today* is the pure-numpy engine at git revision
    ``b82907b``, the last one before the compiled core.  The study writes
    that revision's ``homotopy/`` (from git, at run time) to a temporary
    directory and runs, in a subprocess whose import path puts it first,
    every system that ``tests/homotopy/test_engine.py`` solves, with the
    test's seeds and options (:data:`CASES`), and the same systems with the
    current engine in the main process, in rounds alternating between the
    two engines (one after the other, never two at once).  Per system: old
    and new wall time (median of repeats), their ratio, and whether the
    results agree (same status counts; the same non-singular roots within
    ``max(1e-10, 1e3 eps cond)`` and the same singular roots within 1e-6,
    compared as points of a product of projective spaces).  Skipped, with a
    note, when the revision is not available (no git checkout).
(3) throughput: ``--batch`` random bilinear systems tracked in one batch
    sharing one start system, built step by step with the numbers
    ``homotopy.solve`` draws (homogenize -> linear_product_start_system ->
    random patches -> StraightLineHomotopy with per-instance target
    coefficients -> solve_homotopy; solve itself uses the fused
    ``homotopy.start.linear_product_homotopy``, whose per-solve arithmetic is one compiled call:
    the same random numbers, the same start system, roots and homotopy to rounding), with
    ``threads=1`` and with every core; the baseline
    for the batching speed-up is the same pipeline called one instance at a
    time in a Python loop (``--n-loop`` systems, extrapolated); with
    ``--workers W > 1`` also W processes of one thread each.
(4) kernel figures: tracker steps per path (mean, p95), microseconds per
    path-step by batch size, and the split of one ``solve`` between the
    compiled calls (timing wrappers around ``track_waypoints``, ``refine``
    and ``coincidences`` where the pipeline calls them) and Python, and a
    cProfile split of ``solve`` by category (also for a small test system).

Every timing runs in the main process (or the one old-engine subprocess
while the main process waits), one after the other; only the
multi-process row runs several processes at once.

Usage::

    python -m studies.engine_speed [--n 1000] [--batch N] [--n-loop 200] [--n-split 200] [--seed 0]
                                   [--workers 2] [--no-baseline] [--cases KEY,KEY] [--old-budget 4]
                                   [--old-reps 5] [--new-budget 0.5] [--new-reps 3]
"""

from __future__ import annotations

import ast
import os
import pickle
import site
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

# The engine is referred to as ``homotopy.<name>`` at call time only: the
# old-engine subprocess imports this module with revision b82907b's package
# first on its path, and the case builders below then use that engine.
import homotopy

from ._common import (Progress, child_seed, fraction_cell, int_seed, machine_description,
                      markdown_table, median_ci, make_parser, new_figure, profile_fractions, run_tasks,
                      save_figure, write_report)

NAME = "engine_speed"
OLD_REVISION = "b82907b"
TEST_FILE = "tests/homotopy/test_engine.py"
GROUPS = ((0, 1, 2, 3), (4, 5, 6, 7))
N_ROOTS = 20
TARGET_MS = 1.0
TARGET_RATIO = 20.0
EPS = np.finfo(float).eps
# seed streams
_SINGLE, _SINGLE_SOLVE, _BATCH, _SETUP, _LOOP, _WARMUP = range(6)


# --------------------------------------------------------------------------- systems
# The builders of tests/homotopy/test_engine.py (copied; studies do not import tests).
def univariate(coeffs):
    """PolynomialSystem for sum c_k x^(deg - k) (numpy.roots order)."""
    deg = len(coeffs) - 1
    return homotopy.PolynomialSystem([[[deg - k] for k in range(deg + 1)]], [coeffs])


def random_bilinear(rng, real=True):
    """Six random bilinear equations on P^3 x P^3 (all 16 monomials q_i d_j)."""
    ii, jj = np.meshgrid(range(4), range(4), indexing="ij")
    e = np.zeros((16, 8), dtype=np.int64)
    e[np.arange(16), ii.ravel()] = 1
    e[np.arange(16), 4 + jj.ravel()] = 1
    coefs = []
    for _ in range(6):
        c = rng.standard_normal(16)
        if not real:
            c = c + 1j * rng.standard_normal(16)
        coefs.append(c)
    return homotopy.PolynomialSystem([e] * 6, coefs, groups=[homotopy.VariableGroup(GROUPS[0], True),
                                                             homotopy.VariableGroup(GROUPS[1], True)])


def cyclic(n):
    """The cyclic-n system (Björck-Fröberg)."""
    exps, coefs = [], []
    for k in range(1, n):
        rows = []
        for i in range(n):
            e = np.zeros(n, dtype=np.int64)
            e[[(i + j) % n for j in range(k)]] = 1
            rows.append(e)
        exps.append(np.array(rows))
        coefs.append(np.ones(n))
    e = np.ones((2, n), dtype=np.int64)
    e[1] = 0
    exps.append(e)
    coefs.append(np.array([1.0, -1.0]))
    return homotopy.PolynomialSystem(exps, coefs)


def _clustered():
    """x^12 + 0.05 x^6 - 1e-3: twelve roots close together."""
    c = np.zeros(13)
    c[0], c[6], c[12] = 1.0, 0.05, -1e-3
    return c


#: The loose tracker settings of ``test_loose_settings_provoke_jumps_that_are_detected_and_repaired``,
#: per revision of the test (each engine runs with its own revision's test settings). Both
#: revisions of the test pass the same keyword values, but the two trackers read them
#: differently (the old one: corrections relative to 1 + |x|, error model h^5, up to
#: ``max_newton = 3`` Newton iterations; the new one: projective norms, h^4, one Newton and
#: one chord correction per step).
LOOSE = {
    "old": dict(initial_step=0.5, max_step=1.0, target_correction=0.3, max_correction=5.0,
                max_contraction=0.9, newton_tol=1e-6, growth=4),
    "new": dict(initial_step=0.5, max_step=1.0, target_correction=0.3, max_correction=5.0,
                max_contraction=0.9, newton_tol=1e-6, growth=4),
}


def _engine() -> str:
    """"new" for the compiled core, "old" for the pure-numpy engine."""
    return "new" if hasattr(homotopy, "track_waypoints") else "old"


def _options(threads=None, **kw):
    if threads is not None:
        kw["threads"] = threads            # the old SolverOptions has no threads field
    return homotopy.SolverOptions(**kw)


def _univariate_case(seed):
    def run(threads=None):
        rng = np.random.default_rng(seed)
        c = rng.standard_normal(7) + 1j * rng.standard_normal(7)
        return [homotopy.solve(univariate(c), seed=seed, options=_options(threads))]
    return run


def _dense(threads=None):
    f = homotopy.PolynomialSystem([[[2, 0], [0, 2], [0, 0]], [[1, 0], [0, 1], [0, 0]]],
                                  [[1, 1, -4], [1, -1, -1]])
    return [homotopy.solve(f, seed=1, options=_options(threads))]


def _bilinear(certify):
    def run(threads=None):
        f = random_bilinear(np.random.default_rng(6))
        return [homotopy.solve(f, seed=6, certify=certify, options=_options(threads))]
    return run


def _bilinear_complex(threads=None):
    f = random_bilinear(np.random.default_rng(7), real=False)
    return [homotopy.solve(f, seed=7, options=_options(threads))]


def _bilinear_total_degree(threads=None):
    f = random_bilinear(np.random.default_rng(7), real=False)
    return [homotopy.solve(f, seed=8, start_system="total_degree", options=_options(threads))]


def _determinism(threads=None):
    f = random_bilinear(np.random.default_rng(9))
    return [homotopy.solve(f, seed=s, options=_options(threads)) for s in (11, 11, 12)]


def _double_root(threads=None):
    return [homotopy.solve(univariate([1, 0, -3, 2]), seed=2, options=_options(threads))]


def _cyclic_case(n, seed):
    def run(threads=None):
        return [homotopy.solve(cyclic(n), seed=seed, start_system="total_degree",
                               options=_options(threads))]
    return run


def _parameter(threads=None):
    f = homotopy.PolynomialSystem([[[3], [1], [0]]], [[1.0, 0.0, 0.0]],
                                  parameter_coefficients=[[[0, 0], [1, 0], [0, 1]]])
    rng = np.random.default_rng(3)
    p0 = rng.standard_normal(2) + 1j * rng.standard_normal(2)
    S0 = np.roots([1, 0, p0[0], p0[1]])[:, None]
    targets = np.array([[-2.0, 1.0], [3.0, -5.0]])
    return list(homotopy.parameter_homotopy(f, p0, S0, targets, seed=4, options=_options(threads)))


def _clustered_case(mode):
    def run(threads=None):
        c = _clustered()
        if mode == "default":
            kw = {}
        else:
            loose = homotopy.TrackerOptions(**LOOSE[_engine()])
            kw = dict(tracker=loose) if mode == "loose" else dict(tracker=loose, retrack=loose,
                                                                   max_repair_rounds=0)
        return [homotopy.solve(univariate(c), seed=s, options=_options(threads, **kw)) for s in range(12)]
    return run


#: key -> (description, test in tests/homotopy/test_engine.py, runner(threads) -> [SolveResult]).
#: Each runner makes the test's solve calls, with its systems, seeds and options.
CASES = {
    "univariate_s0": ("univariate degree 6, complex coefficients, seed 0", "test_univariate_against_numpy_roots[0]",
                      _univariate_case(0)),
    "univariate_s1": ("univariate degree 6, seed 1", "test_univariate_against_numpy_roots[1]",
                      _univariate_case(1)),
    "univariate_s2": ("univariate degree 6, seed 2", "test_univariate_against_numpy_roots[2]",
                      _univariate_case(2)),
    "dense": ("small dense system x^2 + y^2 = 4, x - y = 1", "test_small_dense_system", _dense),
    "bilinear": ("random bilinear (rng 6), seed 6, certify=False", "(the system of the next row)",
                 _bilinear(False)),
    "bilinear_certify": ("random bilinear (rng 6), seed 6, certify=True",
                         "test_random_bilinear_all_twenty_certified", _bilinear(True)),
    "bilinear_complex": ("complex random bilinear (rng 7), seed 7, multihomogeneous (20 paths)",
                         "test_total_degree_start_finds_same_twenty_and_44_at_infinity",
                         _bilinear_complex),
    "bilinear_total_degree": ("complex random bilinear (rng 7), seed 8, total degree (64 paths)",
                              "test_total_degree_start_finds_same_twenty_and_44_at_infinity",
                              _bilinear_total_degree),
    "determinism": ("random bilinear (rng 9), seeds 11, 11, 12 (3 solves)", "test_determinism_under_seed",
                    _determinism),
    "double_root": ("double root (x - 1)^2 (x + 2), seed 2", "test_double_root_winding_number_two",
                    _double_root),
    "cyclic4": ("cyclic-4, total degree (24 paths, positive-dimensional), seed 0",
                "test_every_path_has_a_status_and_counters", _cyclic_case(4, 0)),
    "cyclic5": ("cyclic-5, total degree (120 paths), seed 3", "test_cyclic5_root_count", _cyclic_case(5, 3)),
    "parameter": ("parameter homotopy x^3 + p0 x + p1 to 2 targets, seed 4",
                  "test_parameter_homotopy_tracks_to_new_instance", _parameter),
    "clustered_default": ("x^12 + 0.05 x^6 - 1e-3, default settings, seeds 0-11 (12 solves)",
                          "(the system of test_loose_settings_..., default settings)",
                          _clustered_case("default")),
    "clustered_loose": ("x^12 + 0.05 x^6 - 1e-3, loose tracker, with repair, seeds 0-11",
                        "test_loose_settings_provoke_jumps_that_are_detected_and_repaired (1st loop)",
                        _clustered_case("loose")),
    "clustered_loose_norepair": ("x^12 + 0.05 x^6 - 1e-3, loose tracker and re-tracker, no repair "
                                 "rounds, seeds 0-11",
                                 "test_loose_settings_provoke_jumps_that_are_detected_and_repaired (2nd loop)",
                                 _clustered_case("norepair")),
}
#: Cases whose results are artefacts of a deliberately reckless tracker without repair: the
#: test asserts only that roots are lost; the two engines are compared on that assertion.
NO_REPAIR = ("clustered_loose_norepair",)


def _system(seed, stream, k):
    return random_bilinear(np.random.default_rng(child_seed(seed, stream, k)))


def n_distinct(X, tol=1e-6) -> int:
    """Number of distinct points of P^3 x P^3 among the rows of X (..., 8)."""
    X = np.asarray(X, dtype=np.complex128).reshape(-1, 8)
    if len(X) == 0:
        return 0
    Z = np.empty_like(X)
    for g in GROUPS:
        v = X[:, list(g)]
        piv = np.take_along_axis(v, np.argmax(np.abs(v), axis=1)[:, None], axis=1)
        v = v / piv
        Z[:, list(g)] = v / np.linalg.norm(v, axis=1, keepdims=True)
    D = np.linalg.norm(Z[:, None, :] - Z[None, :, :], axis=-1)
    close = D < tol
    seen = np.zeros(len(X), dtype=bool)
    count = 0
    for i in range(len(X)):
        if not seen[i]:
            count += 1
            seen |= close[i]
    return count


# --------------------------------------------------------------------------- results of a case
def _summary(r) -> dict:
    """What is compared between the engines, from one SolveResult (plain arrays, picklable)."""
    names = r.status_names()
    statuses = {}
    for s in names:
        statuses[s] = statuses.get(s, 0) + 1
    steps = int(np.sum(r.accepted_steps) + np.sum(r.rejected_steps))
    cert = getattr(r, "certification", None)
    return dict(counts=(r.n_success, r.n_singular, r.n_at_infinity, r.n_failed), statuses=statuses,
                n_paths=r.n_paths, groups=tuple(tuple(int(i) for i in g) for g in r.projective_groups),
                Z=np.asarray(r.solutions_all), success=np.array([s == "success" for s in names]),
                singular=np.array([s == "singular" for s in names]),
                condition=np.asarray(r.condition, dtype=float), winding=np.asarray(r.winding_number),
                residual=np.asarray(r.residual, dtype=float),
                jumps=(int(r.jumps_detected), int(r.jumps_repaired)), retracked=int(np.sum(r.retracked)),
                gamma=complex(getattr(r, "gamma", np.nan)), start=np.asarray(r.start),
                steps=steps, n_steps=getattr(r, "n_steps", None),
                n_distinct=int(len(np.unique(np.round(r.solutions().ravel(), 6)))),
                certified=None if cert is None else int(cert.n_certified))


def run_case(key, threads=None, summary=False):
    """Wall time of a case's solve calls (as its test makes them) and, if asked, their summaries."""
    t = time.perf_counter()
    res = CASES[key][2](threads)
    dt = time.perf_counter() - t
    return dt, ([_summary(r) for r in res] if summary else None)


def _warm_up():
    homotopy.solve(univariate([1.0, 0.0, -8.0]), seed=0)
    homotopy.solve(random_bilinear(np.random.default_rng(0)), seed=0)


def _old_worker(old_dir):
    """The old-engine subprocess: answers ``(key, summary)`` requests on stdin with ``(seconds, summaries)``.

    Requests and answers are pickles on stdin/stdout (stdout is moved to
    stderr for anything else that prints); ``None`` ends the loop.
    """
    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    inp = sys.stdin.buffer
    where = Path(homotopy.__file__).resolve()
    try:
        if Path(old_dir).resolve() not in where.parents or _engine() != "old":
            raise RuntimeError(f"the old-engine subprocess imported the wrong homotopy: {where}")
        _warm_up()
        pickle.dump(("ready", str(where)), out)
    except Exception as e:          # reported to the parent, which skips part (2)
        pickle.dump(("error", repr(e)), out)
        out.flush()
        return
    out.flush()
    while True:
        req = pickle.load(inp)
        if req is None:
            return
        try:
            pickle.dump(("ok", run_case(*req)), out)
        except Exception as e:
            pickle.dump(("error", f"{req[0]}: {e!r}"), out)
        out.flush()


def _repo_root() -> Path:
    return Path(__file__).resolve().parent.parent


def _git(*cmd, text=True):
    return subprocess.run(["git", *cmd], cwd=_repo_root(), capture_output=True, text=text, timeout=60)


def _old_test_loose():
    """The loose TrackerOptions keywords of the old revision's test (None if not found)."""
    r = _git("show", f"{OLD_REVISION}:{TEST_FILE}")
    if r.returncode != 0:
        return None
    return _loose_from_source(r.stdout)


def _loose_from_source(src):
    try:
        tree = ast.parse(src)
    except SyntaxError:
        return None
    for node in ast.walk(tree):
        if (isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "loose" for t in node.targets)
                and isinstance(node.value, ast.Call)):
            try:
                return {k.arg: ast.literal_eval(k.value) for k in node.value.keywords}
            except ValueError:
                return None
    return None


class _Unavailable(Exception):
    pass


class OldEngine:
    """Revision b82907b's ``homotopy`` written from git to a temporary directory, in a subprocess.

    The subprocess runs ``python -S`` (no site initialisation, so no
    editable-install finder imports the current ``homotopy`` ahead of the
    path) with the old package first on PYTHONPATH, then the repository (for
    ``studies``) and the directories of numpy and mpmath; its working
    directory is the temporary one. It imports this module and answers one
    case at a time (:meth:`run`), while the main process waits.
    """

    def __init__(self, quiet=True):
        try:
            ok = _git("rev-parse", "--verify", "--quiet", f"{OLD_REVISION}^{{commit}}")
        except (OSError, subprocess.SubprocessError) as e:
            raise _Unavailable(f"git is not available ({e})")
        if ok.returncode != 0:
            raise _Unavailable(f"revision {OLD_REVISION} is not available (the study was not run from a git "
                               "checkout of the project with its history)")
        self.files = _git("ls-tree", "-r", "--name-only", OLD_REVISION, "--", "homotopy").stdout.split()
        if "homotopy/__init__.py" not in self.files:
            raise _Unavailable(f"revision {OLD_REVISION} has no homotopy/ package")
        self._tmp = tempfile.TemporaryDirectory(prefix="engine_speed_b82907b_")
        d = self._tmp.name
        try:
            for name in self.files:
                blob = _git("show", f"{OLD_REVISION}:{name}", text=False)
                if blob.returncode != 0:
                    raise _Unavailable(f"git show {OLD_REVISION}:{name} failed")
                p = Path(d) / name
                p.parent.mkdir(parents=True, exist_ok=True)
                p.write_bytes(blob.stdout)
            import mpmath
            deps = [str(Path(np.__file__).resolve().parent.parent),
                    str(Path(mpmath.__file__).resolve().parent.parent)]
            deps += [q for q in site.getsitepackages() if q not in deps]
            env = dict(os.environ, PYTHONPATH=os.pathsep.join([d, str(_repo_root())] + deps))
            flags = ["-S"] + (["-P"] if sys.version_info >= (3, 11) else [])
            code = f"from studies.engine_speed import _old_worker; _old_worker({d!r})"
            self.proc = subprocess.Popen([sys.executable, *flags, "-c", code], env=env, cwd=d,
                                         stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                         stderr=subprocess.DEVNULL if quiet else None)
            kind, self.homotopy_file = self._answer()
            if kind != "ready":
                raise _Unavailable(f"the old-engine subprocess failed: {self.homotopy_file}")
        except BaseException:
            self.close()
            raise

    def _answer(self):
        try:
            return pickle.load(self.proc.stdout)
        except EOFError:
            raise _Unavailable(f"the old-engine subprocess ended (exit {self.proc.wait()})")

    def run(self, key, summary=False):
        pickle.dump((key, None, summary), self.proc.stdin)
        self.proc.stdin.flush()
        kind, val = self._answer()
        if kind != "ok":
            raise _Unavailable(f"the old engine failed on {val}")
        return val

    def close(self):
        proc = getattr(self, "proc", None)
        if proc is not None and proc.poll() is None:
            try:
                pickle.dump(None, proc.stdin)
                proc.stdin.close()
                proc.wait(timeout=30)
            except (OSError, subprocess.TimeoutExpired):
                proc.kill()
                proc.wait()
        self._tmp.cleanup()


def part_compare(keys, args, progress):
    """(2) Each case with the old engine (subprocess) and the current one, in alternating rounds.

    Per case, rounds of: the old engine once (while the main process
    waits), then the current engine with the default threads and with
    ``threads=1``, each repeated within its share of ``--new-budget``; the
    old engine runs at least once and at most ``--old-reps`` times, while
    its total is under ``--old-budget``. Alternating keeps a drifting
    machine load from favouring one engine. Returns (old or None, note,
    new).
    """
    old, note, eng = None, None, None
    if args.no_baseline:
        note = "--no-baseline given"
    else:
        try:
            eng = OldEngine(quiet=args.quiet)
        except _Unavailable as e:
            note = str(e)
    _warm_up()
    new, old_cases = {}, {}
    t0 = time.perf_counter()
    try:
        for key in keys:
            ot, ores, nt, n1, nres, n1res = [], None, [], [], None, None
            rounds = 1
            while True:
                if eng is not None:
                    try:
                        dt, summ = eng.run(key, summary=ores is None)
                    except _Unavailable as e:
                        eng.close()
                        eng, note, old_cases = None, str(e), {}
                    else:
                        ot.append(dt)
                        ores = ores if ores is not None else summ
                        if len(ot) == 1:
                            rounds = int(np.clip(args.old_budget // max(dt, 1e-9), 1, args.old_reps))
                per_round = args.new_budget / rounds
                min_per_round = -(-args.new_reps // rounds)
                for times, threads in ((nt, None), (n1, 1)):
                    spent, k = 0.0, 0
                    while k < min_per_round or spent < per_round:
                        dt, summ = run_case(key, threads, summary=(threads is None and nres is None)
                                            or (threads == 1 and n1res is None))
                        if summ is not None:
                            if threads is None:
                                nres = summ
                            else:
                                n1res = summ
                        times.append(dt)
                        spent += dt
                        k += 1
                        if len(times) >= 50 * max(1, args.new_reps):
                            break
                if eng is None or len(ot) >= rounds or sum(ot) >= args.old_budget:
                    break
            new[key] = dict(default=dict(times=nt, median=float(np.median(nt)), results=nres),
                            one_thread=dict(times=n1, median=float(np.median(n1)), results=n1res))
            if eng is not None:
                old_cases[key] = dict(times=ot, median=float(np.median(ot)), results=ores)
            progress.update()
    finally:
        progress.close()
        if eng is not None:
            old = dict(cases=old_cases, files=eng.files, homotopy_file=eng.homotopy_file,
                       wall=time.perf_counter() - t0)
            eng.close()
    return old, note, new


# --------------------------------------------------------------------------- comparing results
def _canonical(Z, groups):
    """Points as rows of a product of projective spaces: affine variables get a leading 1."""
    Z = np.asarray(Z, dtype=np.complex128)
    Z = Z[:, None] if Z.ndim == 1 else Z
    n = Z.shape[1]
    proj = [list(g) for g in groups]
    aff = [i for i in range(n) if not any(i in g for g in proj)]
    cols, out_groups, k = [], [], 0
    if aff:
        cols.append(np.ones((len(Z), 1), dtype=np.complex128))
        cols.append(Z[:, aff])
        out_groups.append(tuple(range(0, len(aff) + 1)))
        k = len(aff) + 1
    for g in proj:
        cols.append(Z[:, g])
        out_groups.append(tuple(range(k, k + len(g))))
        k += len(g)
    return np.concatenate(cols, axis=1), out_groups


def _match(A, B, tol):
    """One-to-one matching of the rows of A to the rows of B within ``tol`` ((n_a, n_b) or a scalar).

    An optimal assignment of the distances relative to the tolerance (so that
    coinciding points, e.g. the endpoints of a double root, are matched as a
    multiset). Returns (ok, worst ratio distance / tolerance, worst distance).
    """
    from scipy.optimize import linear_sum_assignment
    from homotopy.jumps import projective_distance
    (Ya, g), (Yb, _) = A, B
    if len(Ya) != len(Yb):
        return False, np.inf, np.inf
    if len(Ya) == 0:
        return True, 0.0, 0.0
    D = projective_distance(Ya[:, None, :], Yb[None, :, :], g)
    R = D / np.broadcast_to(tol, D.shape)
    i, j = linear_sum_assignment(np.minimum(R, 1e300))
    worst = float(R[i, j].max())
    return bool(worst <= 1.0), worst, float(D[i, j].max())


def compare_solve(o, n):
    """Old and new summary of one solve: dict(agree, counts, ratio, dist, detail)."""
    same_counts = o["counts"] == n["counts"]
    go = o["groups"]
    # non-singular roots: rounding times the condition number of either engine
    so, sn = o["success"], n["success"]
    Co, Cn = o["condition"][so], n["condition"][sn]
    tol = np.maximum(1e-10, 1e3 * EPS * np.maximum(Co[:, None], Cn[None, :]))
    tol = np.where(np.isfinite(tol), tol, 1e-6)
    ok_s, ratio_s, dist_s = _match(_canonical(o["Z"][so], go), _canonical(n["Z"][sn], go), tol)
    # singular roots (endgame limits): 1e-6, the accuracy the double-root test asks for
    gi, ni = o["singular"], n["singular"]
    ok_g, ratio_g, dist_g = _match(_canonical(o["Z"][gi], go), _canonical(n["Z"][ni], go), 1e-6)
    return dict(agree=bool(same_counts and ok_s and ok_g), same_counts=same_counts, roots=ok_s,
                singular=ok_g, ratio=ratio_s, dist=dist_s, ratio_singular=ratio_g, dist_singular=dist_g,
                same_start=(o["start"].shape == n["start"].shape
                            and bool(np.allclose(o["start"], n["start"], rtol=1e-12, atol=1e-12))),
                same_gamma=bool(abs(o["gamma"] - n["gamma"]) < 1e-14))


def compare_case(key, old, new):
    """Old and new results of a case (all its solves)."""
    per = [compare_solve(o, n) for o, n in zip(old, new)]
    if len(old) != len(new):
        return dict(agree=False, per=per, lost=None)
    if key in NO_REPAIR:
        # the test's measure: roots lost to jumps over the 12 seeds (12 - distinct rounded roots)
        lost_o = sum(12 - o["n_distinct"] for o in old)
        lost_n = sum(12 - n["n_distinct"] for n in new)
        return dict(agree=None, per=per, lost=(lost_o, lost_n))
    return dict(agree=all(p["agree"] for p in per), per=per, lost=None)


def same_results(a, b):
    """Two runs of the current engine (default threads and threads=1) give the same endpoints."""
    return len(a) == len(b) and all(x["counts"] == y["counts"] and np.array_equal(x["Z"], y["Z"])
                                    for x, y in zip(a, b))


# --------------------------------------------------------------------------- (1) single solves
def _quantile_ci(x, q, conf=0.95):
    """Sample quantile and a distribution-free interval [x_(l), x_(u)] from order statistics."""
    from scipy.stats import binom
    x = np.sort(np.asarray(x, dtype=float))
    n = len(x)
    v = float(np.quantile(x, q))
    a = (1 - conf) / 2
    lo = int(binom.ppf(a, n, q))            # P(B < lo) < a
    hi = int(binom.ppf(1 - a, n, q)) + 1    # P(B <= hi - 1) >= 1 - a
    if lo < 1 or hi > n:
        return v, (float(x[max(lo, 1) - 1]) if lo >= 1 else float("nan"),
                   float(x[hi - 1]) if hi <= n else float("nan"))
    return v, (float(x[lo - 1]), float(x[hi - 1]))


def part_single(seed, n, threads, progress):
    """(1) ``solve`` one system at a time (``threads`` None: the default, every core)."""
    opts = homotopy.SolverOptions(threads=threads)
    homotopy.solve(_system(seed, _WARMUP, 0), seed=0, options=opts)    # warm-up
    times, ok, jumps, bad, steps, setup, track = [], 0, 0, [], [], [], []
    for k in range(n):
        f = _system(seed, _SINGLE, k)
        s = int_seed(child_seed(seed, _SINGLE_SOLVE, k))
        t = time.perf_counter()
        r = homotopy.solve(f, seed=s, options=opts)
        times.append(time.perf_counter() - t)
        good = r.n_success == N_ROOTS and n_distinct(r.solutions()) == N_ROOTS
        ok += good
        jumps += r.jumps_detected
        steps.append(r.n_steps)
        setup.append(r.timings["setup"])
        track.append(r.timings["track"])
        if not good:
            bad.append((k, s, r.n_success, r.n_singular, r.n_at_infinity, r.n_failed))
        if progress is not None:
            progress.update()
    if progress is not None:
        progress.close()
    return dict(times=np.array(times), ok=ok, n=n, jumps=jumps, bad=bad, steps=np.array(steps),
                setup=np.array(setup), track=np.array(track))


class _Timed:
    """A timing wrapper: accumulates the wall time and calls of ``fn``."""

    def __init__(self, fn):
        self.fn, self.seconds, self.calls = fn, 0.0, 0

    def __call__(self, *a, **kw):
        t = time.perf_counter()
        try:
            return self.fn(*a, **kw)
        finally:
            self.seconds += time.perf_counter() - t
            self.calls += 1


def part_split(seed, n, threads=None):
    """(4) Where one ``solve`` spends its time: compiled calls against the Python pipeline.

    Timing wrappers replace, for this part only, the names through which the
    pipeline calls the compiled core (``track_waypoints`` and ``refine`` in
    ``homotopy.solve``, ``cauchy_endgame_paths`` (the whole compiled endgame) in ``homotopy.endgame``,
    ``coincidences`` in ``homotopy.jumps``); they are restored afterwards.
    """
    mods = {m: sys.modules[m] for m in ("homotopy.solve", "homotopy.endgame", "homotopy.jumps")}
    targets = [("homotopy.solve", "track_waypoints", "track"), ("homotopy.endgame", "cauchy_endgame_paths", "track"),
               ("homotopy.solve", "refine", "other"), ("homotopy.jumps", "coincidences", "other")]
    saved = [(m, name, getattr(mods[m], name)) for m, name, _ in targets]
    rows = []
    try:
        wrappers = {}
        for (m, name, kind), (_, _, fn) in zip(targets, saved):
            w = wrappers.setdefault((kind, fn), _Timed(fn))
            setattr(mods[m], name, w)
        opts = homotopy.SolverOptions(threads=threads)
        homotopy.solve(_system(seed, _WARMUP, 0), seed=0, options=opts)
        for k in range(n):
            f = _system(seed, _SINGLE, k)
            s = int_seed(child_seed(seed, _SINGLE_SOLVE, k))
            before = {kw: (w.seconds, w.calls) for kw, w in wrappers.items()}
            t = time.perf_counter()
            homotopy.solve(f, seed=s, options=opts)
            total = time.perf_counter() - t
            d = {"track": 0.0, "other": 0.0, "track_calls": 0}
            for (kind, _), w in wrappers.items():
                d[kind] += w.seconds - before[(kind, w.fn)][0]
                if kind == "track":
                    d["track_calls"] += w.calls - before[(kind, w.fn)][1]
            d["total"] = total
            rows.append(d)
    finally:
        for m, name, fn in saved:
            setattr(mods[m], name, fn)
    return {k: np.array([r[k] for r in rows]) for k in ("track", "other", "total", "track_calls")}


def _in(module, *funcs):
    return lambda fname, func: fname.replace("\\", "/").endswith(f"homotopy/{module}.py") and func in funcs


#: Non-nested categories of one ``solve`` for the cProfile split (label, predicate(filename, funcname)).
PROFILE_CATEGORIES = [
    ("compiled tracker (`track_waypoints`)", _in("tracker", "track_waypoints")),
    ("other compiled calls (`refine`, `coincidences`)", _in("tracker", "refine", "coincidences")),
    ("`homogenize`", _in("homotopy", "homogenize")),
    ("linear-product set-up (`linear_product_homotopy`: start system, patches, roots, gamma, homotopy)",
     _in("start", "linear_product_homotopy")),
    ("other start systems (`StartSystem.roots`)", _in("start", "roots")),
    ("`StraightLineHomotopy(...)`", _in("homotopy", "__init__")),
    ("`as_generator` (numpy.random.default_rng)", _in("solve", "as_generator")),
    ("`system_bounds`", _in("solve", "system_bounds")),
    ("result (`_result_from`)", _in("solve", "_result_from")),
]


#: The small test system whose solve is profiled next to the random bilinear ones.
SMALL_CASE = "univariate_s1"


def part_profile(seed, n):
    """(4) cProfile split into non-nested categories: ``n`` solves of part 1's systems, and ``n``
    runs of the small test system :data:`SMALL_CASE` (one solve each)."""
    systems = [(_system(seed, _SINGLE, k), int_seed(child_seed(seed, _SINGLE_SOLVE, k))) for k in range(n)]

    def run():
        for f, s in systems:
            homotopy.solve(f, seed=s)

    small = CASES[SMALL_CASE][2]

    def run_small():
        for _ in range(n):
            small()
    homotopy.solve(_system(seed, _WARMUP, 0), seed=0)
    small()
    info = [("`solve_homotopy` (tracker, classification, jump test)", _in("solve", "solve_homotopy"))]
    return dict(bilinear=profile_fractions(run, PROFILE_CATEGORIES, info=info),
                small=profile_fractions(run_small, PROFILE_CATEGORIES, info=info), n=n)


# --------------------------------------------------------------------------- (3) batches
class _Batch:
    """A shared start system, patches and gamma, and the target coefficients of many systems."""

    def __init__(self, seed, lo, hi):
        rng = np.random.default_rng(child_seed(seed, _SETUP))
        systems = [_system(seed, _BATCH, k) for k in range(lo, hi)]
        t = time.perf_counter()
        ws = homotopy.homogenize(systems[0], "multihomogeneous", rng)
        self.start = homotopy.linear_product_start_system(ws.degrees, ws.groups, ws.n, rng,
                                                          variables=ws.system.variables)
        self.patches = homotopy.random_patches(ws.groups, ws.n, rng)
        self.X0 = self.start.roots(self.patches)
        self.gamma = homotopy.random_gamma(rng)
        self.rng = rng
        self.ws = ws
        coefs = []
        for s in systems:
            w = homotopy.homogenize(s, "multihomogeneous")
            if not np.array_equal(w.system.term_exponents, ws.system.term_exponents):
                raise RuntimeError("random systems do not share a term structure")
            coefs.append(w.system.coefficients())
        self.C = np.stack(coefs)                               # (N, T)
        self.t_coefficients = time.perf_counter() - t

    def homotopy(self, rows=slice(None)):
        return homotopy.StraightLineHomotopy(self.ws.system, self.start.system, self.C[rows],
                                             self.start.system.term_coefficients, self.gamma, self.patches)

    def run(self, rows=slice(None), rng=None, threads=None):
        h = self.homotopy(rows)
        return homotopy.solve_homotopy(h, self.X0[None], options=homotopy.SolverOptions(threads=threads),
                                       rng=self.rng if rng is None else rng,
                                       infinity=self.ws.infinity)


def _complete(out, i) -> bool:
    s = out["status"][i] == _success_code()
    return bool(s.sum() == N_ROOTS and n_distinct(out["x"][i][s]) == N_ROOTS)


def _success_code():
    return list(homotopy.PathStatus).index(homotopy.PathStatus.SUCCESS)


def _timed_run(b, rows, threads, min_time=0.0, max_reps=1):
    """Times of ``b.run(rows)`` over repeats (at least one; more while under ``min_time``) and the output."""
    times, out = [], None
    while True:
        t = time.perf_counter()
        out = b.run(rows, threads=threads)
        times.append(time.perf_counter() - t)
        if len(times) >= max_reps or sum(times) >= min_time:
            break
    return np.array(times), out


def part_batch(b, B, all_threads):
    """(3) one batch of B systems, one thread and every core (median of 3 runs each)."""
    b.run(slice(0, 1), threads=1)                      # warm-up
    T1, out = _timed_run(b, slice(None), 1, min_time=np.inf, max_reps=3)
    TA, outA = _timed_run(b, slice(None), all_threads, min_time=np.inf, max_reps=3)
    t1, tA = float(np.median(T1)), float(np.median(TA))
    ok = np.array([_complete(out, i) for i in range(B)])
    steps = (out["accepted"] + out["rejected"]).ravel()
    same = bool(np.array_equal(out["x"], outA["x"]) and np.array_equal(out["status"], outA["status"]))
    return out, dict(t1=t1, tA=tA, best1=float(T1.min()), bestA=float(TA.min()), threads=all_threads, t_coefficients=b.t_coefficients, ok=int(ok.sum()), B=B,
                     bad=[int(i) for i in np.nonzero(~ok)[0]], steps_mean=float(steps.mean()),
                     steps_p95=float(np.percentile(steps, 95)), steps_max=int(steps.max()),
                     work=int(out["work"].sum()), retracked=int(out["retracked"].sum()),
                     jumps=int(out["jumps_detected"].sum()), repaired=int(out["jumps_repaired"].sum()),
                     same_threads=same)


def _share(seed, lo, hi):
    """A worker's share [lo, hi) of the batch (same systems and start system), one thread; its time."""
    b = _Batch(seed, lo, hi)
    b.run(slice(0, 1), threads=1)                      # warm-up in this process
    t = time.perf_counter()
    out = b.run(threads=1)
    dt = time.perf_counter() - t
    return dt, sum(_complete(out, i) for i in range(hi - lo))


def part_parallel(seed, B, workers):
    """W processes of one thread each, each tracking B / W systems, started together."""
    edges = np.linspace(0, B, workers + 1).astype(int)
    tasks = [(seed, int(edges[w]), int(edges[w + 1])) for w in range(workers) if edges[w + 1] > edges[w]]
    res = run_tasks(_share, tasks, workers)
    return dict(t_max=max(r[0] for r in res), ok=sum(r[1] for r in res), workers=len(tasks))


def part_loop(b, out_batch, n_loop, seed, threads, progress):
    """The same pipeline, one instance per call, over the first n_loop systems of the batch."""
    times, ok, agree = [], 0, 0
    succ = _success_code()
    for k in range(n_loop):
        rng = np.random.default_rng(child_seed(seed, _LOOP, k))
        t = time.perf_counter()
        out = b.run(slice(k, k + 1), rng=rng, threads=threads)
        times.append(time.perf_counter() - t)
        ok += _complete(out, 0)
        sb = out_batch["status"][k] == succ
        s1 = out["status"][0] == succ
        Xb, X1 = out_batch["x"][k][sb], out["x"][0][s1]
        agree += bool(len(Xb) == len(X1) and n_distinct(np.concatenate([Xb, X1])) == n_distinct(Xb))
        if progress is not None:
            progress.update()
    if progress is not None:
        progress.close()
    return dict(times=np.array(times), ok=ok, n=n_loop, agree=agree, threads=threads)


def part_sizes(b, sizes, all_threads, batch):
    """Time per path-step by batch size, one thread and every core: median and best of repeats.

    At N = B the batch's own three runs are used.
    """
    res = []
    for N in sizes:
        row = dict(N=N)
        if N == batch["B"]:
            res.append(dict(N=N, one=batch["t1"], all=batch["tA"], one_best=batch["best1"],
                            all_best=batch["bestA"], work=batch["work"]))
            continue
        for label, th in (("one", 1), ("all", all_threads)):
            T, out = _timed_run(b, slice(0, N), th, min_time=0.3, max_reps=max(3, 2000 // N))
            row[label] = float(np.median(T))
            row[label + "_best"] = float(T.min())
            row["work"] = int(out["work"].sum())
        res.append(row)
    return res


def _sizes(B):
    return sorted({s for s in (1, 10, 100, 1000, B) if s <= B})


# --------------------------------------------------------------------------- report
def _ms(s):
    return f"{1e3 * s:.2f} ms"


def _us(s):
    return f"{1e6 * s:.1f} µs"


def _t(s):
    return f"{s:.2f} s" if s >= 1 else (f"{1e3 * s:.1f} ms" if s >= 1e-3 else f"{1e6 * s:.0f} µs")


def _verdict_le(lo, hi, target):
    if hi <= target:
        return "met"
    if lo > target:
        return "not met"
    return "undecided (interval straddles the target)"


def _counts(c):
    return "/".join(str(v) for v in c)


def _case_rows(old, new, comps):
    rows, short = [], []
    for key, (desc, test, _) in CASES.items():
        if key not in new:
            continue
        nd, n1 = new[key]["default"], new[key]["one_thread"]
        res_n = nd["results"]
        paths = sum(r["n_paths"] for r in res_n)
        if old is not None and key in old:
            od = old[key]
            ratio = od["median"] / nd["median"]
            ratio1 = od["median"] / n1["median"]
            cmp_ = comps[key]
            if cmp_["agree"] is None:
                lo, ln = cmp_["lost"]
                agree = f"n/a: roots lost to jumps old {lo}, new {ln} (test asks >= 1)"
            else:
                agree = "yes" if cmp_["agree"] else "NO"
            c_old = "; ".join(_counts(r["counts"]) for r in od["results"][:1])
            c_new = "; ".join(_counts(r["counts"]) for r in res_n[:1])
            if len(res_n) > 1:
                c_old += f" (+{len(res_n) - 1})"
                c_new += f" (+{len(res_n) - 1})"
            jo = sum(r["jumps"][0] for r in od["results"])
            jn = sum(r["jumps"][0] for r in res_n)
            rows.append((desc, paths, f"{_t(od['median'])} ({len(od['times'])}x)",
                         f"{_t(nd['median'])} ({len(nd['times'])}x)", f"{ratio:.1f}x",
                         "met" if ratio >= TARGET_RATIO else "not met",
                         f"{_t(n1['median'])} ({ratio1:.1f}x)", agree, f"{c_old} / {c_new}", f"{jo} / {jn}"))
            if ratio < TARGET_RATIO:
                short.append((key, ratio))
        else:
            rows.append((desc, paths, "—", f"{_t(nd['median'])} ({len(nd['times'])}x)", "—", "—",
                         _t(n1["median"]), "—", _counts(res_n[0]["counts"]), "—"))
    return rows, short


def _disagreements(old, new, comps):
    lines = []
    for key, cmp_ in comps.items():
        if cmp_["agree"] is None or cmp_["agree"]:
            continue
        for i, (p, o, n) in enumerate(zip(cmp_["per"], old[key]["results"], new[key]["default"]["results"])):
            if p["agree"]:
                continue
            what = []
            if not p["same_counts"]:
                what.append(f"statuses old {o['statuses']} vs new {n['statuses']}")
            if not p["roots"]:
                what.append(f"non-singular roots differ (worst distance {p['dist']:.2e}, "
                            f"{p['ratio']:.2g}x the tolerance)")
            if not p["singular"]:
                what.append(f"singular endpoints differ (worst distance {p['dist_singular']:.2e})")
            lines.append(f"- `{key}` solve {i}: " + "; ".join(what)
                         + f"; same start roots: {p['same_start']}, same final gamma: {p['same_gamma']}.")
    return lines


def _report(args, argv, single, single1, split, prof, batch, loop1, loopA, sizes, par, old, old_note, new,
            loose,
            comps, loose_check, machine, elapsed):
    B, P = batch["B"], N_ROOTS
    med, (lo, hi) = median_ci(single["times"])
    p90, (plo, phi) = _quantile_ci(single["times"], 0.9)
    med1, (lo1, hi1) = median_ci(single1["times"])
    p901, _ = _quantile_ci(single1["times"], 0.9)
    f_single = fraction_cell(single["ok"], single["n"])
    f_batch = fraction_cell(batch["ok"], B)
    th = batch["threads"]
    i1, iA = B / batch["t1"], B / batch["tA"]
    per_loop = float(loop1["times"].mean())
    loop_total = per_loop * B
    speedup = loop_total / batch["t1"]
    speedup_med = float(np.median(loop1["times"])) * B / batch["t1"]
    extrap = loop1["n"] < B
    rows = [
        (f"median wall time of `solve(system, seed=k)`, random bilinear (20 paths), default threads ({th})",
         "<= 1 ms (issue 3)", f"{_ms(med)} over {single['n']} systems", f"[{_ms(lo)}, {_ms(hi)}]",
         _verdict_le(lo, hi, TARGET_MS / 1e3)),
        ("p90 of the same", "(<= 1 ms each)", _ms(p90),
         f"[{_ms(plo)}, {_ms(phi)}]" if np.isfinite(plo) and np.isfinite(phi) else "— (too few systems)",
         _verdict_le(plo, phi, TARGET_MS / 1e3) if np.isfinite(plo) and np.isfinite(phi) else
         ("met (point estimate)" if p90 <= TARGET_MS / 1e3 else "not met (point estimate)")),
        ("median / p90 with `SolverOptions(threads=1)`", "<= 1 ms", f"{_ms(med1)} / {_ms(p901)}",
         f"[{_ms(lo1)}, {_ms(hi1)}] (median)", _verdict_le(lo1, hi1, TARGET_MS / 1e3)),
        ("single solves with 20 distinct non-singular solutions", "20 (C(6,3))", f_single[0], f_single[1],
         "met" if single["ok"] == single["n"] else f"not met ({single['n'] - single['ok']} short)"),
    ]
    if old is not None:
        ratios = {k: old["cases"][k]["median"] / new[k]["default"]["median"] for k in old["cases"] if k in new}
        judged = [k for k in comps if comps[k]["agree"] is not None]
        n_agree = sum(bool(comps[k]["agree"]) for k in judged)
        n_fast = sum(r >= TARGET_RATIO for r in ratios.values())
        rows += [
            (f"test systems at least 20x faster than b82907b (table below)", ">= 20x each (issue 3)",
             f"{n_fast}/{len(ratios)} systems; ratios {min(ratios.values()):.1f}x to {max(ratios.values()):.1f}x",
             "—", "met" if n_fast == len(ratios) else f"not met ({len(ratios) - n_fast} systems)"),
            ("... with the same results (counts and roots)", "same results (issue 3)",
             f"{n_agree}/{len(judged)} systems" + (f" (+{len(comps) - len(judged)} not comparable, see notes)"
                                                   if len(judged) < len(comps) else ""),
             "—", "met" if n_agree == len(judged) else f"not met ({len(judged) - n_agree} systems)"),
        ]
    else:
        rows.append(("test systems at least 20x faster than b82907b, same results", ">= 20x (issue 3)",
                     f"skipped: {old_note}", "—", "not measured"))
    rows += [
        (f"batch of {B} systems in one call, 1 thread", "figure requested",
         f"{_t(batch['t1'])} = {i1:.0f} instances/s = {i1 * P:.0f} paths/s", "—", "measured"),
        (f"batch of {B}, {th} threads", "figure requested",
         f"{_t(batch['tA'])} = {iA:.0f} instances/s = {iA * P:.0f} paths/s ({batch['t1'] / batch['tA']:.2f}x "
         "1 thread)", "—", "measured"),
    ]
    if par is not None:
        pi = B / par["t_max"]
        rows.append((f"batch of {B} over {par['workers']} processes of 1 thread at once (aggregate)",
                     "figure requested",
                     f"{_t(par['t_max'])} = {pi:.0f} instances/s = {pi * P:.0f} paths/s "
                     f"({pi / i1:.2f}x 1 process; {par['ok']}/{B} complete)", "—", "measured"))
    rows += [
        (f"batch systems with 20 distinct non-singular solutions", "20 each", f_batch[0], f_batch[1],
         "met" if batch["ok"] == B else f"not met ({B - batch['ok']} short)"),
        ("baseline (same run): same pipeline and start system, one instance per call, Python loop, 1 thread",
         "—", f"{_ms(per_loop)} mean per instance over {loop1['n']} systems"
         + (f" (extrapolated to {B}: {_t(loop_total)})" if extrap else f" ({_t(loop_total)})"),
         "median {} [{}, {}]".format(_ms(median_ci(loop1["times"])[0]), *map(_ms, median_ci(loop1["times"])[1])),
         f"{fraction_cell(loop1['ok'], loop1['n'])[0]} complete"),
        (f"the same loop with {th} threads", "—", f"{_ms(float(loopA['times'].mean()))} mean per instance",
         "—", "measured"),
        ("batching speed-up, 1 thread (loop time / batch time)", "> 1 (DESIGN: batched tracker)",
         f"{speedup:.2f}x from the loop's mean" + (" (extrapolated)" if extrap else "")
         + f"; {speedup_med:.2f}x from its median", "—",
         "met" if min(speedup, speedup_med) > 1 else ("not met" if max(speedup, speedup_med) <= 1
                                                      else "undecided (mean and median disagree)")),
        ("loop endpoints equal to the batch's (same start, patches, gamma)", "all",
         f"{loop1['agree']}/{loop1['n']}", "—", "met" if loop1["agree"] == loop1["n"] else "not met"),
        (f"tracker steps per path in the batch (first pass)", "—",
         f"mean {batch['steps_mean']:.1f}, p95 {batch['steps_p95']:.0f}, max {batch['steps_max']}", "—",
         "measured"),
        ("time per path-step in the batch (all passes)", "—",
         f"{_us(batch['t1'] / batch['work'])} (1 thread), {_us(batch['tA'] / batch['work'])} ({th} threads)",
         "—", "measured"),
    ]
    table = markdown_table(["quantity", "claimed / target", "measured", "95% interval", "verdict"], rows)
    sections = ["## Results", table]

    # (2) per system
    if old is not None:
        crow, short = _case_rows(old["cases"], new, comps)
        sec = ["## Every system of the engine's tests: b82907b (today) against the compiled core", "",
               f"Old: revision {OLD_REVISION}'s `homotopy/` ({len(old['files'])} files written from git to a "
               "temporary directory at run time), in one subprocess (`python -S`, the old package first on "
               "PYTHONPATH; it imported `" + old["homotopy_file"].replace(str(Path(tempfile.gettempdir())), "$TMP")
               + "`), warmed up by two solves. New: the current engine in the main process, warmed up the "
               "same way, with the default threads "
               f"({th}) and with `threads=1`. Per system, rounds of: the old engine once (the main process "
               "waits), then the new engine repeated within its share of "
               f"{args.new_budget:g} s (at least {args.new_reps} runs in all) with each thread setting; the old "
               f"engine runs at most {args.old_reps} times, while its total is under {args.old_budget:g} s. "
               "Alternating the engines keeps a drifting machine load from favouring either; nothing is "
               f"timed while anything else of this study runs. The comparison took {old['wall']:.0f} s. "
               "A time is the median over the runs (their number in brackets) of the wall time of all "
               "of the case's solve calls, made as its test makes them. Counts are success/singular/at "
               "infinity/failed of the first solve (+ the number of further solves of the case); jumps are "
               "those detected over all of the case's solves.", "",
               markdown_table(["system", "paths", "b82907b", "now", "ratio", ">= 20x",
                               "now, 1 thread (ratio)", "same results", "counts old / new",
                               "jumps old / new"], crow), ""]
        lc = loose_check
        sec.append("Loose settings: each engine runs its own revision's test settings; both revisions' "
                   f"`{TEST_FILE}` pass `TrackerOptions({', '.join(f'{k}={v}' for k, v in LOOSE['new'].items())})`"
                   + (" (checked in the old revision's test at run time: "
                      + ("the same" if lc == LOOSE["old"] else f"DIFFERENT: {lc}") + ")" if lc is not None
                      else " (the old revision's test could not be read)")
                   + ". The fields mean different things in the two trackers (old: corrections relative to "
                   "1 + |x|, an h^5 error model and up to 3 Newton iterations per step; new: projective norms, "
                   "h^4, one Newton and one chord correction), so the same values make a differently reckless "
                   "tracker.")
        sec.append("")
        sec.append("Agreement: the same status counts, every non-singular root matched one-to-one within "
                   "max(1e-10, 1e3 eps cond) (cond: the larger of the two engines' condition numbers) and every "
                   "singular endpoint within 1e-6, as points of a product of projective spaces (affine "
                   "variables get a leading 1; `homotopy.jumps.projective_distance`). The no-repair case is "
                   "compared on what its test asserts (roots lost to jumps), since a reckless tracker without "
                   "repair loses different roots in different trackers. Whether the current engine gives the "
                   "same endpoints with 1 thread as with the default: "
                   + ("yes for every case." if all(same_results(new[k]["default"]["results"],
                                                                 new[k]["one_thread"]["results"]) for k in new)
                      else "NO for " + ", ".join(k for k in new if not same_results(
                          new[k]["default"]["results"], new[k]["one_thread"]["results"])) + "."))
        worst = [(k, max((p["ratio"] for p in c["per"]), default=0)) for k, c in comps.items()
                 if c["per"] and c["agree"] is not None]
        if worst:
            k, w = max(worst, key=lambda kw: kw[1])
            sec.append("")
            sec.append(f"Largest distance of matched non-singular roots relative to its tolerance: {w:.2g} "
                       f"(`{k}`; over the compared systems).")
        sec += ["", _start_note(comps)]
        dis = _disagreements(old["cases"], new, comps)
        if dis:
            sec += ["", "Differences between the engines:", ""] + dis
        if any(k in comps for k in NO_REPAIR):
            sec += ["", _norepair_note(old["cases"], new)]
            if loose is not None:
                sec += ["", _loose_note(loose, old["cases"], new)]
        sec += ["", _notes_cases(old["cases"], new, comps, short)]
        sections.append("\n".join(sec))
    else:
        sections.append("## Every system of the engine's tests against b82907b\n\nSkipped: " + old_note + ".")

    # (4) kernel
    split_rows = []
    for label, sp in ((f"{th} (default)", split[0]), ("1", split[1])):
        py = sp["total"] - sp["track"] - sp["other"]
        split_rows.append((label, _t(float(np.median(sp["total"]))), _t(float(np.median(sp["track"]))),
                           _t(float(np.median(sp["other"]))), _t(float(np.median(py))),
                           f"{float(sp['track_calls'].mean()):.2f}"))
    split = split[0]
    size_rows = [(s["N"], s["N"] * P, _t(s["one"]), f"{_us(s['one'] / s['work'])} ({_us(s['one_best'] / s['work'])})",
                  _t(s["all"]), f"{_us(s['all'] / s['work'])} ({_us(s['all_best'] / s['work'])})",
                  f"{s['work'] / (s['N'] * P):.1f}") for s in sizes]
    notes = [
        "## Kernel figures and what limits the speed", "",
        f"One `solve` of a random bilinear system, split by timing wrappers around the compiled calls "
        f"(the first {len(split['total'])} systems of part 1 again; medians per solve, which the load "
        "disturbs less than means):", "",
        markdown_table(["threads", "`solve`", "in `track_waypoints`", "in `refine`, `coincidences`",
                        "Python (the rest)", "`track_waypoints` calls per solve"], split_rows), "",
        f"Python is homogenising, the start system, its roots, the patches and the homotopy (one "
        f"function over a per-structure cache, `homotopy.start.linear_product_homotopy`, whose "
        f"arithmetic is one compiled call), classification "
        f"and the result. `solve`'s own timings over part 1 (medians): setup "
        f"(homogenise, start system, roots, patches, homotopy) "
        f"{_t(float(np.median(single['setup'])))}, `solve_homotopy` {_t(float(np.median(single['track'])))}; "
        f"one instance per call of part 3's loop (building its homotopy, then `solve_homotopy`) "
        f"{_t(float(np.median(loop1['times'])))}. Tracker steps over all passes: "
        f"{float(single['steps'].mean()) / P:.1f} per path (mean; `SolveResult.n_steps` / 20). Jumps "
        f"detected in part 1: {single['jumps']}." + _drift_note(single, split), "",
        f"The same {prof['n']} solves under cProfile, and {prof['n']} solves of the small test system "
        f"`{SMALL_CASE}` ({CASES[SMALL_CASE][0]}), by non-nested category (the profiler's overhead on "
        "every Python call inflates the Python parts):", "",
        markdown_table(["part of `solve`", "random bilinear (20 paths)", f"`{SMALL_CASE}` (6 paths)"],
                       [(k, f"{100 * v:.1f}%", f"{100 * prof['small']['fractions'][k]:.1f}%")
                        for k, v in prof["bilinear"]["fractions"].items()]
                       + [(k + " (contains the two compiled rows)", f"{100 * v:.1f}%",
                           f"{100 * prof['small']['info'][k]:.1f}%") for k, v in prof["bilinear"]["info"].items()]
                       + [("time per solve under the profiler", _t(prof["bilinear"]["total"] / prof["n"]),
                           _t(prof["small"]["total"] / prof["n"]))]), "",
        "Time per path-step by batch size (the batch's first N systems, `solve_homotopy`; median of "
        "repeats, per path-step also the best repeat in brackets, the least disturbed by other load; "
        "steps over all passes):", "",
        markdown_table(["instances N", "paths", "1 thread", "per path-step", f"{th} threads", "per path-step",
                        "steps per path"], size_rows), "",
        _threads_note(sizes, th), "",
        f"Building the {B} coefficient rows (homogenize per system) took {batch['t_coefficients']:.2f} s "
        f"and is not included in the tracking time. Batch: {batch['jumps']} jumps detected, "
        f"{batch['repaired']} repaired, {batch['retracked']} paths re-tracked; the same endpoints with 1 and "
        f"{th} threads: {'yes' if batch['same_threads'] else 'NO'}.",
    ]
    if par is not None:
        pr = B / par["t_max"] / i1
        notes += ["", f"{par['workers']} processes of one thread gave {pr:.2f}x the throughput of one, and "
                  f"{th} threads in one process {batch['t1'] / batch['tA']:.2f}x; other sessions share this "
                  "machine (see the load averages above), so neither need reach "
                  f"{par['workers']}x."]
    sections.append("\n".join(notes))
    bad = []
    if single["bad"]:
        bad.append("Single solves short of 20 (index k, solve seed, success, singular, at infinity, failed): "
                   + "; ".join(str(b) for b in single["bad"]))
    if single1["bad"]:
        bad.append("Single solves with threads=1 short of 20: " + "; ".join(str(b) for b in single1["bad"]))
    if batch["bad"]:
        bad.append(f"Batch instances short of 20 (indices): {batch['bad']}")
    sections.append("## Incomplete instances\n\n" + ("\n\n".join(bad) if bad else "None: every single solve "
                                                     "and every batch instance found 20 distinct non-singular "
                                                     "solutions."))
    sections.append("Reproduce a system: `random_bilinear(default_rng(SeedSequence(seed, spawn_key=(stream, "
                    "k))))` from `studies.engine_speed`, stream 0 for the single solves (solved with "
                    "`seed=int_seed(SeedSequence(seed, spawn_key=(1, k)))`) and stream 2 for the batch; the "
                    "test systems are `studies.engine_speed.CASES[key][2](threads)`. Timings run one after the "
                    "other (the old engine in its subprocess while the main process waits); only the "
                    "multi-process row runs processes at once.")
    return write_report(NAME, args.out, "Engine speed: the compiled core on random bilinear systems and "
                        "the engine's test systems", argv, args, sections, figure=not args.no_plot,
                        machine=machine, elapsed=elapsed)


def _drift_note(single, split):
    """A warning when the same solves took very different times in two parts of the run."""
    a = float(np.median(single["times"][:len(split["total"])]))
    b = float(np.median(split["total"]))
    r = max(a, b) / min(a, b)
    if r < 1.5:
        return ""
    return (f" The same {len(split['total'])} solves took a median {_t(a)} in part 1 and {_t(b)} here: the "
            f"machine's load changed the timings by {r:.1f}x within this run, so read single figures with "
            "that margin (ratios measured close together in time, as in the comparison table, less so).")


def _threads_note(sizes, th):
    """How threads change the time of one small call against a batch."""
    s1, sB = sizes[0], sizes[-1]
    r1, rB = s1["all"] / s1["one"], sB["one"] / sB["all"]
    out = (f"With {th} threads instead of 1, one instance ({s1['N'] * N_ROOTS} paths) took {r1:.2f}x the time "
           f"and the batch of {sB['N']} {1 / rB:.2f}x the time (medians).")
    if r1 > 1.2:
        out += (" Starting the other threads costs a small call more than they save, and on a loaded "
                "machine a call waits until every thread got a core; `solve` uses every core by default "
                "(`SolverOptions.threads=None`), so a single small solve pays this.")
    return out


def _start_note(comps):
    """Whether both engines started from the same homotopy (same seed, same draws)."""
    per = [(k, i, p) for k, c in comps.items() for i, p in enumerate(c["per"])]
    start = [f"`{k}` {i}" for k, i, p in per if not p["same_start"]]
    gam = [f"`{k}` {i}" for k, i, p in per if not p["same_gamma"]]
    s = ("Both engines draw the start system, patches and gamma from the seed in the same order: the start "
         "roots are the same in " + ("every solve" if not start else f"all solves but {', '.join(start)}")
         + ", and the reported gamma (the last one used: a repair round draws a fresh one) in "
         + ("every solve" if not gam else f"all but {', '.join(gam)}") + ".")
    return s + (" So where nothing was repaired both engines tracked the same homotopy, and their endpoints "
                "are the same paths' limits.")


def _norepair_note(old, new):
    """The loose, no-repair case in detail: statuses and lost roots per engine."""
    key = NO_REPAIR[0]
    parts = []
    for label, res in (("b82907b", old[key]["results"]), ("now", new[key]["default"]["results"])):
        st = {}
        for r in res:
            for k, v in r["statuses"].items():
                st[k] = st.get(k, 0) + v
        dup = sum(r["counts"][0] - r["n_distinct"] for r in res)
        bad = np.concatenate([r["residual"][~r["success"] & ~r["singular"]] for r in res])
        bad = bad[np.isfinite(bad)]
        lost = sum(12 - r["n_distinct"] for r in res)
        parts.append(f"{label}: statuses over the 12 seeds {dict(sorted(st.items()))}, {dup} of the successes "
                     f"duplicate another (a jump), {lost} roots lost in all"
                     + (f"; the unfinished endpoints are not roots (scaled residual {bad.min():.1e} to "
                        f"{bad.max():.1e})" if len(bad) else ""))
    return (f"`{key}` (the test's second loop: the loose tracker also re-tracks, no repair rounds): "
            + "; ".join(parts) + ". The test asserts only that roots are lost (>= 1), which holds for both. "
            "The difference is the trackers': with these settings the compiled tracker takes a few huge "
            "steps per path (its step control and contraction test read the same numbers differently), "
            "so many paths end between roots, where the final Newton refinement does not converge, and "
            "are reported as failed or as a step-size underflow instead of as duplicate roots.")


def part_loose():
    """Why the loose settings make many jumps in the current engine: one tracker call per seed of
    ``clustered_loose`` (12 seeds, the solve's own start system, patches and gamma) from t = 1 to 0
    along the pipeline's waypoints, with the loose settings and with DEFAULT.  Per setting: accepted
    and rejected steps per path, accepted steps on the first segment (from t = 1 to the endgame
    radius), step-size underflows, and the first-pass ends that another path's end already took
    (the nearest of the 12 roots)."""
    from homotopy.endgame import EndgameOptions, valuation_waypoints
    from homotopy.start import linear_product_homotopy
    c = _clustered()
    f, roots = univariate(c), np.roots(c)
    wps = valuation_waypoints(EndgameOptions())
    out = {}
    for label, tr in (("loose", homotopy.TrackerOptions(**LOOSE["new"])), ("DEFAULT", homotopy.tracker.DEFAULT)):
        acc, rej, under, taken, first = [], [], 0, 0, []
        for seed in range(12):
            rng = np.random.default_rng(seed)
            ws = homotopy.homogenize(f, "multihomogeneous", rng)
            h, X0, _, _ = linear_product_homotopy(ws, rng)
            first += homotopy.track_waypoints(h, X0[None], wps[:2], tr).accepted[0].tolist()
            st = homotopy.track_waypoints(h, X0[None], wps, tr, refine_iterations=6)
            reached = st.code[0] == homotopy.TrackCode.REACHED
            x = ws.to_original(st.x[0][reached])[:, 0]
            near = np.argmin(np.abs(x[:, None] - roots[None]), axis=1)
            taken += len(near) - len(set(near.tolist()))
            under += int((st.code[0] == homotopy.TrackCode.MIN_STEP_SIZE).sum())
            acc += st.accepted[0].tolist()
            rej += st.rejected[0].tolist()
        out[label] = dict(accepted=float(np.mean(acc)), rejected=float(np.mean(rej)),
                          rejected_median=float(np.median(rej)), under=under, taken=taken, paths=len(acc),
                          segments=len(wps) - 1, first_median=float(np.median(first)),
                          first_le2=int((np.array(first) <= 2).sum()), t1=float(wps[1].real))
    return out


def _loose_note(loose, old, new):
    """The diagnosis of the loose cases' jumps (from :func:`part_loose` and the cases' counts)."""
    lo, de = loose["loose"], loose["DEFAULT"]
    key, rkey = NO_REPAIR[0], "clustered_loose"
    res = new[key]["default"]["results"]
    dup = sum(r["counts"][0] - r["n_distinct"] for r in res)
    det = sum(r["jumps"][0] for r in res)
    lost_rep = sum(12 - r["n_distinct"] for r in new[rkey]["default"]["results"]) if rkey in new else None
    return (f"Why the loose settings give {det} detected jumps now and "
            f"{sum(r['jumps'][0] for r in old[key]['results'])} in b82907b (one tracker call per seed along "
            f"the pipeline's {lo['segments']} segments, the solve's start system, patches and gamma, "
            f"{lo['paths']} paths; `part_loose`): with the loose settings the compiled tracker takes "
            f"{lo['accepted']:.1f} accepted steps per path (DEFAULT {de['accepted']:.1f}), about one per "
            f"segment: from t = 1 to {lo['t1']:g} a median of {lo['first_median']:.0f} steps "
            f"(DEFAULT {de['first_median']:.0f}; {lo['first_le2']} of {lo['paths']} paths in at most two); "
            f"rejections "
            f"mean {lo['rejected']:.1f} (median {lo['rejected_median']:.0f}); {lo['under']} paths end in a "
            f"step-size underflow (DEFAULT {de['under']}), and {lo['taken']} ends reached t = 0 at a root "
            f"another path had already reached (DEFAULT {de['taken']}). The new tracker measures corrections "
            "in the norm of a unit-norm representative: a first correction up to max_correction = 5 is "
            "accepted (no rejection short of a wild Newton step), the step control aims at corrections of "
            "0.3 (about 17 degrees per step), and max_contraction = 0.9 accepts a corrector that barely "
            "contracts, so with these values nothing holds a path to its branch. The old tracker kept a "
            "safeguard these values do not loosen: up to 3 Newton iterations per step that had to reach "
            "newton_tol = 1e-6. So the jumps are the fair outcome of these settings in this tracker (the "
            "test asks for a reckless tracker), not a weakness of the jump handling: without repair "
            f"rounds every duplicated root was detected ({det} jumps detected, {dup} successes duplicating "
            "another), and with repair "
            + (f"{lost_rep} roots were lost over the 12 seeds" if lost_rep is not None else "(case not run)")
            + ". The price is the repair's: every jump sends its cluster to the CONSERVATIVE re-tracker and "
            "fresh-gamma rounds, which is why these two cases are only a few times faster than b82907b, "
            "whose tracker made few jumps to repair.")


def _notes_cases(old, new, comps, short):
    """Why some systems are short of 20x: where the new engine spends the time."""
    if not short:
        return "Every system is at least 20x faster."
    parts = []
    for key, ratio in sorted(short, key=lambda kr: kr[1]):
        nd = new[key]["default"]
        res = nd["results"]
        steps = sum(r["n_steps"] or 0 for r in res)
        paths = sum(r["n_paths"] for r in res)
        jumps = sum(r["jumps"][0] for r in res)
        retr = sum(r["retracked"] for r in res)
        s = (f"`{key}` ({ratio:.1f}x): {steps / paths:.0f} tracker steps per path over all passes, "
             f"{jumps} jumps detected, {retr} paths re-tracked")
        if key == "bilinear_certify" and "bilinear" in new:
            base = new["bilinear"]["default"]["median"]
            s += (f"; without certification the same solve takes {_t(base)}, so certification (the compiled "
                  f"Krawczyk test, the alpha test in mpmath for any point it leaves) takes {_t(nd['median'] - base)} of "
                  f"{_t(nd['median'])}")
        parts.append(s)
    small = [k for k, _ in short if sum(r["n_paths"] for r in new[k]["default"]["results"]) <= 60
             and k not in NO_REPAIR and k != "bilinear_certify"]
    tail = ""
    if small:
        tail = (f" The small systems short of 20x ({', '.join(f'`{k}`' for k in small)}) spend most of their "
                "time outside the compiled tracker, in the per-solve Python pipeline (setup, classification, "
                f"the result), which the core does not speed up; see the profile of `{SMALL_CASE}` and of a "
                "random bilinear solve below.")
    return "Systems short of 20x: " + "; ".join(parts) + "." + tail


def _plot(args, single, batch, loop1, par, sizes, old, new):
    fig, axes = new_figure(4, width=5.0)
    a1, a2, a3, a4 = axes
    ms = 1e3 * single["times"]
    top = float(np.percentile(ms, 99.5))
    a1.hist(ms[ms <= top], bins=40, color="tab:blue")
    a1.set_xlim(0, max(1.1 * top, 1.5 * TARGET_MS))
    a1.axvline(np.median(ms), color="k", ls="--", label=f"median {np.median(ms):.2f} ms")
    a1.axvline(TARGET_MS, color="tab:red", ls=":", label="target 1 ms")
    a1.set_xlabel("wall time of solve() [ms]")
    a1.set_ylabel("systems")
    a1.set_title(f"solve(), {single['n']} random bilinear systems\n(up to the 99.5th percentile)", fontsize=10)
    a1.legend(fontsize=8)
    B, th = batch["B"], batch["threads"]
    labels = ["solve()\none at a time", "loop, 1 inst.\n1 thread", f"batch {B}\n1 thread",
              f"batch {B}\n{th} threads"]
    vals = [20 / np.median(single["times"]), 20 / loop1["times"].mean(), 20 * B / batch["t1"], 20 * B / batch["tA"]]
    if par is not None:
        labels.append(f"{par['workers']} processes\n1 thread each")
        vals.append(20 * B / par["t_max"])
    a2.bar(range(len(vals)), vals, color=["tab:gray", "tab:gray", "tab:green", "tab:green", "tab:olive"][:len(vals)])
    a2.set_xticks(range(len(vals)), labels, fontsize=7)
    a2.set_ylabel("paths per second")
    a2.set_title("throughput (20 paths per system)")
    for i, v in enumerate(vals):
        a2.text(i, v, f"{v:.0f}", ha="center", va="bottom", fontsize=8)
    N = [s["N"] for s in sizes]
    a3.plot(N, [1e6 * s["one"] / s["work"] for s in sizes], "o-", label="1 thread")
    a3.plot(N, [1e6 * s["all"] / s["work"] for s in sizes], "s-", label=f"{th} threads")
    a3.set_xscale("log")
    a3.set_ylim(0, None)
    a3.set_xlabel("instances in the batch (20 paths each)")
    a3.set_ylabel("µs per path-step")
    a3.set_title("solve_homotopy: time per path-step")
    a3.legend(fontsize=8)
    if old is not None:
        keys = [k for k in CASES if k in old and k in new]
        r = [old[k]["median"] / new[k]["default"]["median"] for k in keys]
        y = np.arange(len(keys))
        r = np.asarray(r)
        a4.barh(y, r - 1, left=1, color=["tab:green" if v >= TARGET_RATIO else "tab:red" for v in r])
        a4.axvline(TARGET_RATIO, color="k", ls=":", label="target 20x")
        for yi, v in zip(y, r):
            a4.text(v, yi, f" {v:.0f}x", va="center", fontsize=7)
        a4.set_yticks(y, keys, fontsize=7)
        a4.invert_yaxis()
        a4.set_xscale("log")
        a4.set_xlim(1, 3 * max(r.max(), TARGET_RATIO))
        from matplotlib.ticker import ScalarFormatter
        a4.xaxis.set_major_formatter(ScalarFormatter())
        a4.set_xlabel("b82907b time / current time")
        a4.set_title("test systems: speed-up over b82907b")
        a4.legend(fontsize=8)
    else:
        a4.text(0.5, 0.5, "b82907b comparison skipped", ha="center", va="center")
        a4.set_axis_off()
    return save_figure(fig, NAME, args.out)


# --------------------------------------------------------------------------- main
def main(argv=None) -> dict:
    p = make_parser(NAME, __doc__.split("\n\n")[0], n_default=1000,
                    n_help="random bilinear systems solved one at a time with solve()")
    p.add_argument("--batch", type=int, default=None, help="systems tracked in one batch (default n)")
    p.add_argument("--n-loop", type=int, default=None,
                   help="systems of the batch re-run one instance per call for the batching baseline "
                        "(default min(200, n, batch); extrapolated to the batch)")
    p.add_argument("--n-split", type=int, default=None,
                   help="systems of part 1 re-solved with timing wrappers and under cProfile "
                        "(default min(200, n))")
    p.add_argument("--no-baseline", action="store_true",
                   help=f"skip the comparison with revision {OLD_REVISION} (the engine before the compiled core)")
    p.add_argument("--cases", default=None,
                   help="comma-separated keys of CASES for the comparison (default: all)")
    p.add_argument("--old-budget", type=float, default=4.0,
                   help="seconds per case with the old engine: repeats while under it (default 4)")
    p.add_argument("--old-reps", type=int, default=5, help="largest number of repeats per old case (default 5)")
    p.add_argument("--new-budget", type=float, default=0.5,
                   help="seconds per case with the current engine: repeats while under it (default 0.5)")
    p.add_argument("--new-reps", type=int, default=3,
                   help="smallest number of repeats per case with the current engine (default 3)")
    argv = list(sys.argv[1:] if argv is None else argv)
    args = p.parse_args(argv)
    args.batch = args.batch or args.n
    args.n_loop = min(args.n_loop or min(200, args.n), args.batch)
    args.n_split = min(args.n_split or 200, args.n)
    keys = list(CASES) if args.cases is None else [k.strip() for k in args.cases.split(",") if k.strip()]
    unknown = [k for k in keys if k not in CASES]
    if unknown:
        p.error(f"unknown cases {unknown}; known: {', '.join(CASES)}")
    quiet = args.quiet
    t0 = time.perf_counter()
    machine = machine_description()
    all_threads = homotopy.tracker.default_threads()

    if not quiet and not args.no_baseline:
        print(f"[comparison] {len(keys)} test systems, revision {OLD_REVISION} in a subprocess and the "
              "current engine, alternating", file=sys.stderr, flush=True)
    old, old_note, new = part_compare(keys, args, Progress("test systems, old and new engine", len(keys),
                                                           enabled=not quiet))
    loose_check = _old_test_loose() if old is not None else None
    comps = {k: compare_case(k, old["cases"][k]["results"], new[k]["default"]["results"])
             for k in keys} if old is not None else {}

    single = part_single(args.seed, args.n, None, Progress("solve one at a time", args.n, enabled=not quiet))
    single1 = part_single(args.seed, args.n, 1, Progress("solve one at a time, 1 thread", args.n,
                                                         enabled=not quiet))
    split = part_split(args.seed, args.n_split)
    split1 = part_split(args.seed, args.n_split, threads=1)
    prof = part_profile(args.seed, args.n_split)
    if not quiet:
        print(f"[batch] {args.batch} systems in one batch", file=sys.stderr, flush=True)
    b = _Batch(args.seed, 0, args.batch)
    out, batch = part_batch(b, args.batch, all_threads)
    loop1 = part_loop(b, out, args.n_loop, args.seed, 1, Progress("loop, 1 thread", args.n_loop,
                                                                  enabled=not quiet))
    loopA = part_loop(b, out, args.n_loop, args.seed, all_threads, None)
    sizes = part_sizes(b, _sizes(args.batch), all_threads, batch)
    par = None
    if args.workers > 1 and args.batch >= args.workers:
        if not quiet:
            print(f"[parallel] batch over {args.workers} processes", file=sys.stderr, flush=True)
        par = part_parallel(args.seed, args.batch, args.workers)
    elapsed = time.perf_counter() - t0
    loose = part_loose() if old is not None and all(k in keys for k in NO_REPAIR) else None
    md = _report(args, argv, single, single1, (split, split1), prof, batch, loop1, loopA, sizes, par, old, old_note, new,
                 loose,
                 comps, loose_check, machine, elapsed)
    png = None if args.no_plot else _plot(args, single, batch, loop1, par, sizes,
                                          None if old is None else old["cases"], new)
    ratios = {} if old is None else {k: old["cases"][k]["median"] / new[k]["default"]["median"] for k in keys}
    return dict(markdown=md, figure=png, single_ok=single["ok"], single_n=single["n"],
                single_median=float(np.median(single["times"])),
                single_p90=float(np.quantile(single["times"], 0.9)), batch_ok=batch["ok"],
                batch_n=batch["B"], batch_time=batch["t1"], batch_time_all=batch["tA"], loop_ok=loop1["ok"],
                loop_agree=loop1["agree"], loop_n=loop1["n"],
                speedup=float(loop1["times"].mean()) * batch["B"] / batch["t1"],
                old_ran=old is not None, old_note=old_note, ratios=ratios,
                agree={k: c["agree"] for k, c in comps.items()},
                new_counts={k: [r["counts"] for r in new[k]["default"]["results"]] for k in keys},
                old_counts={} if old is None else {k: [r["counts"] for r in old["cases"][k]["results"]]
                                                   for k in keys})


if __name__ == "__main__":
    r = main()
    print(f"wrote {r['markdown']}" + (f" and {r['figure']}" if r["figure"] else ""))
