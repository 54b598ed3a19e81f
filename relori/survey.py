"""Surveys: :func:`~relori.fivepoint.solve_five_point_batch` over very many instances on Dask.

A *survey* solves ``n`` five-pair instances, drawn from a seed (random rays,
synthetic scenes, scenes on critical surfaces) or read from files, in chunks
of ``chunk_size`` instances, one chunk per task on a ``dask.distributed``
cluster (a :class:`~distributed.LocalCluster` on this machine by default, or
any scheduler address).  It keeps only aggregates in memory: histograms of
``n_real``, ``n_positive`` and ``n_essential``, status counts, timings, and
every instance that was not ``"ok"`` in full (its rays and counts), so a
survey of 10^8 instances never holds 10^8 results.

Seeds.  Chunk ``c`` draws its instances from
``default_rng(SeedSequence(seed, spawn_key=(stream, c)))`` (``stream`` 0 for
random rays, 1 for synthetic scenes, 2 for critical scenes) and gives the
solver ``default_rng(SeedSequence(seed, spawn_key=(10, c)))`` (fresh gammas
when a repair needs them), so a chunk's result depends on ``(seed, c,
chunk_size)`` alone: not on the number of workers, the order in which chunks
finish, or a worker that died and had its chunk recomputed.  Instance ``j``
of chunk ``c`` is the ``j``-th draw of the chunk's generator
(:func:`chunk_instances` regenerates a chunk).

Output directory.  ``manifest.json`` (the arguments that define the survey)
and one ``chunk-<c>.npz`` per finished chunk, written by the client when the
chunk's result arrives, under a temporary name and then ``os.replace``-d (a
file either is complete or does not exist).  ``.npz`` because it needs only
numpy (``np.load(path)``, no pickle: strings are fixed-width unicode arrays),
holds arrays of different shapes in one file (histograms, per-instance
``uint8`` counts, the failed instances' ``(k, 5, 3)`` rays), and every array
is a ready pandas column (``pandas.DataFrame({k: z[k] for k in z.files if
k.startswith("failed_") and z[k].ndim == 1})``).  A re-run with the same
arguments and directory skips the chunks on disk; a directory holding
another survey is refused.

The module needs the optional extra ``relori[distributed]``
(``dask[distributed]``) only when a survey runs; importing it does not.

Conventions
-----------
``n_real``, ``n_positive``, ``n_essential`` and ``status`` are those of
:class:`~relori.fivepoint.FivePointResult` (real points of P^3 x P^3, Horn's
count with the signs of q and b ignored, IJCV §9.3; the twisted pair gives
``n_real = 2 n_essential``, Rev §1.2).

Examples
--------
Without a cluster, one chunk on this process (``client="local-process"``;
the default starts a LocalCluster):

>>> from relori.survey import survey
>>> s = survey("random-rays", 6, seed=0, chunk_size=3, client="local-process")
>>> s.n_done, int(s.hist_n_real.sum()), s.n_real_mult4 == s.n_done
(6, 6, True)
"""

from __future__ import annotations

import hashlib
import inspect
import json
import math
import os
import signal
import socket
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from homotopy.tracker import default_threads

from . import quaternion as quat
from .fivepoint import MODES, solve_five_point_batch

__all__ = ["KINDS", "survey", "load_survey", "chunk_instances", "connect", "SurveyResult",
           "add_survey_parser", "run_survey_cli"]

KINDS = ("random-rays", "synthetic-scenes", "critical-scenes", "files")
_STREAM = {"random-rays": 0, "synthetic-scenes": 1, "critical-scenes": 2}
_SOLVER_STREAM = 10
MAX_COUNT = 20            #: histograms have bins 0..20 (20 paths, at most 20 solutions)
TRUTH_TOL = 1e-6          #: scenes: the true q is found when a positive solution is this close (rad)
_FORMAT = "relori-survey-1"
_EXTRA = "pip install 'relori[distributed]'"


def _dask():
    """``distributed``, or an ImportError naming the extra."""
    try:
        import distributed
    except ImportError as e:          # pragma: no cover - exercised without dask only
        raise ImportError("relori.survey needs dask.distributed, the optional extra "
                          f"'relori[distributed]': {_EXTRA}") from e
    return distributed


# --------------------------------------------------------------------------- instances
def chunk_instances(kind: str, seed: int, chunk: int, size: int, *, critical_form: str = "hyperboloid"):
    """The instances of chunk ``chunk`` of a survey drawn from a seed.

    Parameters
    ----------
    kind : {"random-rays", "synthetic-scenes", "critical-scenes"}
    seed : int
    chunk : int
        Chunk index; its generator is ``default_rng(SeedSequence(seed,
        spawn_key=(stream, chunk)))``.
    size : int
        Instances in the chunk.
    critical_form : str
        Surface of the critical scenes (:data:`relori.critical.SCENE_FORMS`).

    Returns
    -------
    left, right : ndarray (size, 5, 3)
    truth : ndarray (size, 4) or None
        The true rotation quaternion of scenes.

    Examples
    --------
    The chunk of random rays is ``random_rays(5, rng=g)`` drawn ``size``
    times in a row from the chunk's generator ``g``:

    >>> import numpy as np
    >>> from relori.rays import random_rays
    >>> L, R, _ = chunk_instances("random-rays", 0, 3, 2)
    >>> g = np.random.default_rng(np.random.SeedSequence(0, spawn_key=(0, 3)))
    >>> r = [random_rays(5, rng=g) for _ in range(2)]
    >>> bool(np.allclose(L, [x.left for x in r], atol=1e-15, rtol=0))
    True
    """
    if kind not in _STREAM:
        raise ValueError(f"kind must be one of {tuple(_STREAM)} to draw instances, got {kind!r}")
    g = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(_STREAM[kind], int(chunk))))
    if kind == "random-rays":
        # the same stream as random_rays(5, rng=g) called `size` times (standard normals, C order)
        x = g.standard_normal((int(size), 2, 5, 3))
        x /= np.linalg.norm(x, axis=-1, keepdims=True)
        return x[:, 0], x[:, 1], None
    if kind == "synthetic-scenes":
        from .rays import synthetic_scene
        sc = [synthetic_scene(5, rng=g) for _ in range(int(size))]
    else:
        from .critical import critical_scene
        sc = [critical_scene(5, critical_form, rng=g) for _ in range(int(size))]
    return (np.stack([s.rays.left for s in sc]), np.stack([s.rays.right for s in sc]),
            np.stack([s.q for s in sc]))


def _n_essential(E_real, k):
    """Distinct real essential matrices per instance, as :attr:`FivePointResult.n_essential`
    (greedy in solution order, up to sign, within 1e-6), vectorised over the instances that
    have the same number of real solutions.

    E_real : (sum k, 9), the real solutions' essential matrices, instance after instance;
    k : (m,) their number per instance.
    """
    out = np.zeros(len(k), dtype=np.int64)
    start = np.concatenate([[0], np.cumsum(k)[:-1]]).astype(np.int64)
    for r in np.unique(k[k > 0]):
        idx = np.nonzero(k == r)[0]
        Ep = E_real[start[idx][:, None] + np.arange(r)]                 # (g, r, 9)
        close = np.minimum(np.linalg.norm(Ep[:, :, None] - Ep[:, None], axis=-1),
                           np.linalg.norm(Ep[:, :, None] + Ep[:, None], axis=-1)) < 1e-6
        kept = np.zeros((len(idx), r), dtype=bool)
        for a in range(r):
            kept[:, a] = ~(close[:, a, :a] & kept[:, :a]).any(axis=1)
        out[idx] = kept.sum(axis=1)
    return out


def _per_instance(mask, owner, m):
    return np.bincount(owner[mask], minlength=m).astype(np.int64)


def _summarize(res, left, right, truth, lo):
    """Aggregates of one chunk's results (plain numpy arrays; the content of a chunk file)."""
    m = len(res)
    length = np.fromiter((len(r.q) for r in res), dtype=np.int64, count=m)
    owner = np.repeat(np.arange(m), length)                     # instance of each solution
    cat = (lambda name: np.concatenate([getattr(r, name) for r in res]) if length.sum()
           else np.zeros(0, dtype=bool))
    real, positive = cat("is_real"), cat("is_positive")
    n_real = _per_instance(real, owner, m)
    n_pos = _per_instance(positive, owner, m)
    steps = np.fromiter((r.n_steps for r in res), dtype=np.int64, count=m)
    status = np.array([r.status for r in res], dtype=str)     # the result's own rule
    found = 0
    if truth is not None:
        for i, r in enumerate(res):
            qs = r.q[r.is_positive].real
            found += bool(len(qs) and np.min(quat.angle_between(qs, truth[i])) < TRUTH_TOL)
    E = cat("E")[real].real.reshape(-1, 9) if real.any() else np.zeros((0, 9))
    n_ess = _n_essential(E, n_real)
    steps = int(steps.sum())
    bad = np.nonzero(status != "ok")[0]
    names, counts = np.unique(status, return_counts=True)
    bins = MAX_COUNT + 1
    out = dict(
        lo=np.int64(lo), hi=np.int64(lo + m),
        hist_n_real=np.bincount(n_real, minlength=bins)[:bins],
        hist_n_positive=np.bincount(n_pos, minlength=bins)[:bins],
        hist_n_essential=np.bincount(n_ess, minlength=bins)[:bins],
        instance_n_real=n_real.astype(np.uint8), instance_n_positive=n_pos.astype(np.uint8),
        instance_n_essential=n_ess.astype(np.uint8),
        status_names=names.astype(str), status_counts=counts.astype(np.int64),
        n_pairs=np.int64((n_real == 2 * n_ess).sum()), n_pos_le_ess=np.int64((n_pos <= n_ess).sum()),
        n_truth_checked=np.int64(0 if truth is None else m), n_truth_found=np.int64(found),
        n_steps=np.int64(steps),
        failed_index=(lo + bad).astype(np.int64), failed_left=np.asarray(left)[bad],
        failed_right=np.asarray(right)[bad],
        failed_status=status[bad],
        failed_message=np.array([res[i].message for i in bad], dtype=str).reshape(-1),
        failed_n_real=n_real[bad], failed_n_positive=n_pos[bad],
        failed_n_finite=np.array([res[i].n_finite for i in bad], dtype=np.int64),
        failed_n_singular=np.array([res[i].n_singular for i in bad], dtype=np.int64),
        failed_n_failed=np.array([res[i].n_failed for i in bad], dtype=np.int64),
        failed_n_at_infinity=np.array([res[i].n_at_infinity for i in bad], dtype=np.int64))
    return out


def _solve_chunk(spec):
    """One task: draw (or take) the chunk's instances, solve them, aggregate.  Runs on a worker."""
    t0 = time.perf_counter()
    c = spec["chunk"]
    if spec["kind"] == "files":
        L, R, truth = spec["left"], spec["right"], None
    else:
        L, R, truth = chunk_instances(spec["kind"], spec["seed"], c, spec["hi"] - spec["lo"],
                                      critical_form=spec["critical_form"])
    fault = spec.get("fault")
    if fault is not None and c == fault[1]:
        _die_once(fault[0])
    t1 = time.perf_counter()
    rng = np.random.default_rng(np.random.SeedSequence(spec["seed"], spawn_key=(_SOLVER_STREAM, c)))
    res = solve_five_point_batch(L, R, seed=rng, mode=spec["mode"], threads=spec["threads"])
    t2 = time.perf_counter()
    out = _summarize(res, L, R, truth, spec["lo"])
    t3 = time.perf_counter()
    out.update(chunk=np.int64(c), key=np.array(spec["key"]), t_generate=np.float64(t1 - t0),
               t_solve=np.float64(t2 - t1), t_aggregate=np.float64(t3 - t2), t_total=np.float64(t3 - t0),
               worker=np.array(f"{socket.gethostname()}:{os.getpid()}"))
    return out


def _die_once(marker):
    """Test hook (``_survey(..., fault=(marker, chunk))``): the first worker to reach the chunk
    creates ``marker`` and kills its own process, mid-chunk."""
    try:
        fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        return
    os.close(fd)
    os.kill(os.getpid(), getattr(signal, "SIGKILL", signal.SIGTERM))
    time.sleep(60)                    # pragma: no cover - the signal ends the process first


# --------------------------------------------------------------------------- result
def _wilson(k, n, z=1.959963984540054):
    """Wilson score 95% interval of ``k / n``."""
    if n <= 0:
        return (math.nan, math.nan)
    p = k / n
    den = 1 + z * z / n
    c = (p + z * z / (2 * n)) / den
    w = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, c - w), min(1.0, c + w))


def _empty_failed():
    return dict(index=np.zeros(0, np.int64), left=np.zeros((0, 5, 3)), right=np.zeros((0, 5, 3)),
                status=np.zeros(0, dtype="<U1"), message=np.zeros(0, dtype="<U1"),
                n_real=np.zeros(0, np.int64), n_positive=np.zeros(0, np.int64),
                n_finite=np.zeros(0, np.int64), n_singular=np.zeros(0, np.int64),
                n_failed=np.zeros(0, np.int64), n_at_infinity=np.zeros(0, np.int64))


@dataclass
class SurveyResult:
    """Aggregates of a survey (finished chunks only).

    Attributes
    ----------
    kind, n, seed, chunk_size, mode : as passed to :func:`survey`
    n_chunks, chunks_done : int
        Chunks of the survey; chunks finished (computed now or found on disk).
    chunks_computed, chunks_resumed : int
    n_done, n_resumed : int
        Instances in the finished chunks; of them, in chunks found on disk.
    status_counts : dict
        ``{"ok": k, "degenerate": k'}``.
    hist_n_real, hist_n_positive, hist_n_essential : ndarray of int (21,)
        Instances with 0..20 real / positive solutions, real essential matrices.
    n_pairs, n_pos_le_ess : int
        Instances with ``n_real = 2 n_essential`` and with ``n_positive <= n_essential``.
    n_truth_checked, n_truth_found : int
        Scenes: instances whose true rotation was among the positive solutions.
    n_steps : int
        Tracker steps over all instances.
    failed : dict of arrays
        Every instance not ``"ok"``: ``index`` (survey-wide), ``left``,
        ``right`` (k, 5, 3), ``status``, ``message``, ``n_real``, ``n_positive``,
        ``n_finite``, ``n_singular``, ``n_failed``, ``n_at_infinity``.
    timings : dict
        ``wall`` (seconds of this run, after ``startup``: the seconds to start
        a LocalCluster or connect, when this call did), ``instances_per_second``
        (instances computed in this run / wall), and the sums over the
        computed chunks of ``generate``, ``solve``, ``aggregate``, ``chunk``
        (task) seconds.
    workers : dict
        Chunks computed per worker (``host:pid``).
    out : str or None
    """

    kind: str
    n: int
    seed: int
    chunk_size: int
    mode: str
    n_chunks: int
    chunks_done: int = 0
    chunks_computed: int = 0
    chunks_resumed: int = 0
    n_done: int = 0
    n_resumed: int = 0
    status_counts: dict = field(default_factory=dict)
    hist_n_real: np.ndarray = field(default_factory=lambda: np.zeros(MAX_COUNT + 1, np.int64))
    hist_n_positive: np.ndarray = field(default_factory=lambda: np.zeros(MAX_COUNT + 1, np.int64))
    hist_n_essential: np.ndarray = field(default_factory=lambda: np.zeros(MAX_COUNT + 1, np.int64))
    n_pairs: int = 0
    n_pos_le_ess: int = 0
    n_truth_checked: int = 0
    n_truth_found: int = 0
    n_steps: int = 0
    failed: dict = field(default_factory=_empty_failed)
    timings: dict = field(default_factory=dict)
    workers: dict = field(default_factory=dict)
    out: str = None

    @property
    def complete(self) -> bool:
        """Every chunk finished."""
        return self.chunks_done == self.n_chunks

    @property
    def n_ok(self) -> int:
        return int(self.status_counts.get("ok", 0))

    @property
    def n_real_mult4(self) -> int:
        """Instances whose ``n_real`` is a multiple of 4 (IJCV §9.3)."""
        return int(self.hist_n_real[::4].sum())

    def _add(self, z):
        """Fold one chunk's aggregates in (z: mapping of arrays, a chunk file's content)."""
        self.chunks_done += 1
        self.n_done += int(z["hi"] - z["lo"])
        for name, k in zip(z["status_names"].tolist(), z["status_counts"].tolist()):
            self.status_counts[name] = self.status_counts.get(name, 0) + int(k)
        for h in ("hist_n_real", "hist_n_positive", "hist_n_essential"):
            setattr(self, h, getattr(self, h) + z[h])
        for a in ("n_pairs", "n_pos_le_ess", "n_truth_checked", "n_truth_found", "n_steps"):
            setattr(self, a, getattr(self, a) + int(z[a]))
        if len(z["failed_index"]):
            for k in self.failed:
                self.failed[k] = np.concatenate([self.failed[k], z["failed_" + k]])

    def _sort_failed(self):
        """Failed instances in survey order (chunks finish in any order)."""
        o = np.argsort(self.failed["index"], kind="stable")
        self.failed = {k: v[o] for k, v in self.failed.items()}

    def distribution(self, key: str = "n_real"):
        """Rows ``(value, instances, fraction, (lo, hi))`` with Wilson 95% intervals.

        ``key`` is ``"n_real"``, ``"n_positive"`` or ``"n_essential"``; every
        value 0..20 (0..10 for ``n_essential``).
        """
        if key not in ("n_real", "n_positive", "n_essential"):
            raise ValueError(f"key must be 'n_real', 'n_positive' or 'n_essential', got {key!r}")
        h = getattr(self, "hist_" + key)
        top = MAX_COUNT // 2 if key == "n_essential" else MAX_COUNT
        n = self.n_done
        return [(v, int(h[v]), h[v] / n if n else math.nan, _wilson(int(h[v]), n)) for v in range(top + 1)]

    def summary_rows(self):
        t = self.timings
        rows = [("kind / seed / mode", f"{self.kind} / {self.seed} / {self.mode}"),
                ("instances done / asked", f"{self.n_done} / {self.n}"),
                ("chunks done / all (computed, resumed)",
                 f"{self.chunks_done} / {self.n_chunks} ({self.chunks_computed}, {self.chunks_resumed})"),
                ("status", ", ".join(f"{k} {v}" for k, v in sorted(self.status_counts.items())) or "-")]
        for v, k, f, (lo, hi) in self.distribution("n_real"):
            if k or v % 4 == 0:
                rows.append((f"  n_real = {v:2d}", f"{k:>10}  {f:.6f}  [{lo:.6f}, {hi:.6f}]"))
        pos = [(v, k) for v, k, _, _ in self.distribution("n_positive") if k]
        rows.append(("n_positive histogram", ", ".join(f"{v}: {k}" for v, k in pos) or "-"))
        rows.append(("n_real multiple of 4", f"{self.n_real_mult4} / {self.n_done}"))
        if self.n_truth_checked:
            rows.append(("truth among positive solutions", f"{self.n_truth_found} / {self.n_truth_checked}"))
        rows.append(("not ok (kept in full)", str(len(self.failed["index"]))))
        if "wall" in t:
            rate = t["instances_per_second"]
            rate = f"{rate:.0f}" if math.isfinite(rate) else "- (none computed: all resumed)"
            rows.append(("wall time / instances per s", f"{t['wall']:.1f} s / {rate}"
                         + (f" (+ {t['startup']:.1f} s cluster start-up)" if "startup" in t else "")))
        if t.get("chunk"):
            rows.append(("task time: generate / solve / aggregate",
                         f"{t['generate']:.1f} / {t['solve']:.1f} / {t['aggregate']:.1f} s"))
        if self.workers:
            rows.append(("workers", str(len(self.workers))))
        if self.out:
            rows.append(("output", self.out))
        return rows

    def __repr__(self) -> str:
        from homotopy.result import format_table
        return format_table("SurveyResult", self.summary_rows())

    def to_dict(self) -> dict:
        """Plain Python, strict-JSON-ready (non-finite numbers as None); failed rays as lists."""
        def fin(x):
            return float(x) if math.isfinite(x) else None
        d = {"kind": self.kind, "n": self.n, "seed": self.seed, "chunk_size": self.chunk_size,
             "mode": self.mode, "n_chunks": self.n_chunks, "chunks_done": self.chunks_done,
             "chunks_computed": self.chunks_computed, "chunks_resumed": self.chunks_resumed,
             "complete": self.complete, "n_done": self.n_done, "status_counts": dict(self.status_counts),
             "n_pairs": self.n_pairs, "n_pos_le_ess": self.n_pos_le_ess, "n_real_mult4": self.n_real_mult4,
             "n_truth_checked": self.n_truth_checked, "n_truth_found": self.n_truth_found,
             "n_steps": self.n_steps, "out": self.out, "workers": dict(self.workers),
             "timings": {k: fin(v) for k, v in self.timings.items()}}
        for key in ("n_real", "n_positive", "n_essential"):
            d["hist_" + key] = getattr(self, "hist_" + key).tolist()
            d["distribution_" + key] = [{"value": v, "instances": k, "fraction": fin(f), "ci95": [fin(lo), fin(hi)]}
                                        for v, k, f, (lo, hi) in self.distribution(key)]
        d["failed"] = [{k: (self.failed[k][i].tolist() if self.failed[k].ndim > 1 else self.failed[k][i].item())
                        for k in self.failed} for i in range(len(self.failed["index"]))]
        return d


# --------------------------------------------------------------------------- files
def _manifest(kind, n, seed, chunk_size, mode, critical_form, inputs):
    m = {"format": _FORMAT, "kind": kind, "n": int(n), "seed": int(seed), "chunk_size": int(chunk_size),
         "mode": mode}
    if kind == "critical-scenes":
        m["critical_form"] = critical_form
    if inputs is not None:
        m["inputs"] = [[str(Path(p).resolve()), int(k)] for p, k in inputs]
    m["key"] = hashlib.sha256(json.dumps(m, sort_keys=True).encode()).hexdigest()[:16]
    return m


def _chunk_path(out, c):
    return Path(out) / f"chunk-{c:06d}.npz"


def _write_chunk(out, c, z):
    path = _chunk_path(out, c)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as f:
        np.savez(f, **z)
    os.replace(tmp, path)


def _read_chunk(out, c, key, size):
    """A finished chunk's arrays, or None when the file is missing or not this survey's."""
    path = _chunk_path(out, c)
    if not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as f:
            z = {k: f[k] for k in f.files}
    except (OSError, ValueError, EOFError):
        return None
    if str(z.get("key", "")) != key or int(z["chunk"]) != c or int(z["hi"] - z["lo"]) != size:
        return None
    return z


def _prepare_out(out, manifest):
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    mpath = out / "manifest.json"
    if mpath.exists():
        try:
            old = json.loads(mpath.read_text())
        except (OSError, ValueError):
            old = None
        if not isinstance(old, dict) or old.get("key") != manifest["key"]:
            raise ValueError(f"out: {out} holds another survey (manifest.json differs: "
                             f"{old if isinstance(old, dict) else 'unreadable'}); use a new directory")
        return
    tmp = out / f".manifest.json.{os.getpid()}.tmp"
    tmp.write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    os.replace(tmp, mpath)


def load_survey(out) -> SurveyResult:
    """The aggregates of the chunks on disk in a survey directory (finished or not).

    Parameters
    ----------
    out : path
        A directory written by :func:`survey`.

    Returns
    -------
    SurveyResult

    Raises
    ------
    ValueError
        When ``out`` has no readable ``manifest.json``.
    """
    mpath = Path(out) / "manifest.json"
    try:
        m = json.loads(mpath.read_text())
    except (OSError, ValueError):
        raise ValueError(f"out: no readable survey manifest at {mpath}") from None
    n, cs = m["n"], m["chunk_size"]
    nc = -(-n // cs)
    s = SurveyResult(kind=m["kind"], n=n, seed=m["seed"], chunk_size=cs, mode=m["mode"], n_chunks=nc,
                     out=str(out))
    _resume(s, out, m["key"])
    s._sort_failed()
    return s


def _resume(res, out, key):
    """Fold the finished chunks on disk into ``res``; the indices of the others."""
    todo = []
    for c in range(res.n_chunks):
        z = _read_chunk(out, c, key, min(res.chunk_size, res.n - c * res.chunk_size))
        if z is None:
            todo.append(c)
        else:
            res._add(z)
            res.chunks_resumed += 1
    res.n_resumed = res.n_done
    return todo


def _inputs(files):
    """[(path, count)] of input .npz files with arrays ``left``, ``right`` (N, 5, 3)."""
    if files is None or isinstance(files, (str, os.PathLike)) or not len(files):
        raise ValueError("inputs: kind 'files' needs a list of .npz files with arrays 'left' and 'right' "
                         f"of shape (N, 5, 3), got {files!r}")
    out = []
    for p in files:
        try:
            with np.load(p, allow_pickle=False) as z:
                L, R = z["left"], z["right"]
        except (OSError, ValueError, KeyError) as e:
            raise ValueError(f"inputs: cannot read arrays 'left' and 'right' from {p}: {e}") from None
        if L.ndim != 3 or L.shape[1:] != (5, 3) or R.shape != L.shape:
            raise ValueError(f"inputs: {p}: 'left' and 'right' must have the same shape (N, 5, 3), "
                             f"got {L.shape} and {R.shape}")
        out.append((p, len(L)))
    return out


class _FileSlices:
    """Instances [lo, hi) of the concatenated input files (one file cached at a time)."""

    def __init__(self, inputs):
        self.inputs = inputs
        self.starts = np.cumsum([0] + [k for _, k in inputs])
        self._cached = (None, None)

    def _file(self, j):
        if self._cached[0] != j:
            with np.load(self.inputs[j][0], allow_pickle=False) as z:
                self._cached = (j, (np.asarray(z["left"], float), np.asarray(z["right"], float)))
        return self._cached[1]

    def __call__(self, lo, hi):
        Ls, Rs = [], []
        j = int(np.searchsorted(self.starts, lo, side="right") - 1)
        while lo < hi:
            L, R = self._file(j)
            a, b = lo - self.starts[j], min(hi, self.starts[j + 1]) - self.starts[j]
            Ls.append(L[a:b])
            Rs.append(R[a:b])
            lo += b - a
            j += 1
        return np.concatenate(Ls), np.concatenate(Rs)


# --------------------------------------------------------------------------- cluster
def _probe(scheduler, timeout):
    """ConnectionError unless something accepts TCP connections at a ``tcp://host:port``
    address within ``timeout``: the Client's own connection timeout is not always kept when
    nothing listens (seen once as a hang in CI), while a plain socket's is."""
    if not scheduler.startswith("tcp://"):
        return
    host, _, port = scheduler[len("tcp://"):].rpartition(":")
    try:
        with socket.create_connection((host.strip("[]") or "127.0.0.1", int(port)), timeout=timeout):
            pass
    except ValueError:
        return                                   # no port given: leave it to dask
    except OSError as e:
        raise ConnectionError(f"scheduler: no Dask scheduler answered at {scheduler} within "
                              f"{timeout:g} s ({type(e).__name__}: {e})") from None


def connect(scheduler=None, *, workers=None, timeout: float = 10.0):
    """A ``distributed.Client``: to ``scheduler``, or to a new LocalCluster of ``workers`` processes.

    Parameters
    ----------
    scheduler : str or None
        Scheduler address (``"tcp://host:8786"``); None starts a LocalCluster
        with ``workers`` single-threaded worker processes (default: the
        usable cores).
    workers : int or None
        With a scheduler: wait (up to ``timeout``) for this many workers.
    timeout : float
        Seconds to wait for the scheduler (and workers).

    Returns
    -------
    (client, cluster)
        ``cluster`` is the LocalCluster started here, else None; the caller
        closes both.

    Raises
    ------
    ConnectionError
        When no scheduler answers at ``scheduler`` within ``timeout`` seconds
        (or fewer than ``workers`` workers joined).
    ImportError
        Without ``dask.distributed`` (the extra ``relori[distributed]``).
    """
    if workers is not None and not (isinstance(workers, (int, np.integer)) and not isinstance(workers, bool)
                                    and workers >= 1):
        raise ValueError(f"workers must be a positive integer or None, got {workers!r}")
    if not (isinstance(timeout, (int, float)) and timeout > 0):
        raise ValueError(f"timeout must be a positive number of seconds, got {timeout!r}")
    distributed = _dask()
    if scheduler is None:
        import logging
        k = int(workers) if workers is not None else default_threads()
        import dask
        with dask.config.set(_QUIET_CLUSTER):
            # no dashboard; the scheduler's HTTP endpoints on a free port (not 8787, which
            # another cluster of this machine may hold)
            cluster = distributed.LocalCluster(n_workers=k, threads_per_worker=1, processes=True,
                                               dashboard_address=None, silence_logs=logging.ERROR,
                                               scheduler_kwargs={"dashboard_address": ":0"})
        return distributed.Client(cluster), cluster
    if not isinstance(scheduler, str) or not scheduler:
        raise ValueError(f"scheduler must be an address string such as 'tcp://host:8786', got {scheduler!r}")
    _probe(scheduler, timeout)
    try:
        client = distributed.Client(scheduler, timeout=timeout)
    except (OSError, TimeoutError) as e:
        raise ConnectionError(f"scheduler: no Dask scheduler answered at {scheduler} within "
                              f"{timeout:g} s ({type(e).__name__}: {e})") from None
    if workers is not None:
        try:
            client.wait_for_workers(int(workers), timeout=timeout)
        except (OSError, TimeoutError):
            have = len(client.scheduler_info().get("workers", {}))
            client.close()
            raise ConnectionError(f"workers: {have} of {workers} workers joined the scheduler at "
                                  f"{scheduler} within {timeout:g} s") from None
    return client, None


#: Settings of the LocalCluster started by :func:`connect`.  The workers' statistical profiler
#: samples every thread's stack 100 times a second and the event loops' tick monitor wakes
#: 50 times a second, each taking the GIL from the computing thread; the nanny polls its
#: worker's memory 10 times a second; and MALLOC_TRIM_THRESHOLD_ in the workers' environment
#: turns off glibc's dynamic mmap threshold (every large numpy temporary a fresh mmap, with
#: its page faults).  Together about a tenth more time per chunk on this machine.
_QUIET_CLUSTER = {"distributed.worker.profile.enabled": False,
                  "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
                  "distributed.admin.tick.interval": "500ms", "distributed.admin.tick.limit": "30s",
                  "distributed.worker.memory.monitor-interval": "1s",
                  "distributed.admin.system-monitor.interval": "2s",
                  "distributed.admin.system-monitor.gil.enabled": False}


# --------------------------------------------------------------------------- survey
def _check(kind, n, seed, chunk_size, mode, max_in_flight, threads):
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    if n is not None and not (isinstance(n, (int, np.integer)) and not isinstance(n, bool) and n >= 1):
        raise ValueError(f"n must be a positive integer, got {n!r}")
    if not (isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) and seed >= 0):
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    if not (isinstance(chunk_size, (int, np.integer)) and not isinstance(chunk_size, bool) and chunk_size >= 1):
        raise ValueError(f"chunk_size must be a positive integer, got {chunk_size!r}")
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    if max_in_flight is not None and not (isinstance(max_in_flight, (int, np.integer)) and max_in_flight >= 1):
        raise ValueError(f"max_in_flight must be a positive integer or None, got {max_in_flight!r}")
    if not (isinstance(threads, (int, np.integer)) and threads >= 1):
        raise ValueError(f"threads must be a positive integer, got {threads!r}")


def survey(kind: str = "random-rays", n: int = None, *, seed: int = 0, out=None, chunk_size: int = 10_000,
           client=None, scheduler: str = None, workers: int = None, mode: str = "parameter",
           inputs=None, critical_form: str = "hyperboloid", timeout: float = 10.0,
           max_in_flight: int = None, threads: int = 1, progress=None) -> SurveyResult:
    """Solve ``n`` five-pair instances in chunks over a Dask cluster; aggregate; resume from ``out``.

    Parameters
    ----------
    kind : {"random-rays", "synthetic-scenes", "critical-scenes", "files"}
        Instances drawn from ``seed`` (:func:`chunk_instances`), or read from
        ``inputs``.
    n : int
        Instances (for ``"files"``: default all of them, else the first ``n``).
    seed : int
        Root seed of the instances and of the solver's fresh gammas.
    out : path, optional
        Output directory (``manifest.json`` and one ``chunk-<c>.npz`` per
        finished chunk); a re-run with the same arguments skips the finished
        chunks.  None keeps nothing on disk.
    chunk_size : int
        Instances per task (one ``solve_five_point_batch`` call). Default 10^4.
    client : distributed.Client, "local-process" or None
        An existing client (not closed here); ``"local-process"`` runs the
        chunks one after another in this process, without Dask; None
        connects to ``scheduler`` or starts a LocalCluster (closed at the end).
    scheduler : str, optional
        Address of a running scheduler (when ``client`` is None).
    workers : int, optional
        Worker processes of the LocalCluster (default: usable cores); with a
        scheduler, the workers to wait for.
    mode : str
        Five-point mode (:data:`relori.fivepoint.MODES`).
    inputs : list of paths, optional
        ``kind="files"``: ``.npz`` files with arrays ``left``, ``right`` (N, 5, 3).
    critical_form : str
        ``kind="critical-scenes"``: the surface form.
    timeout : float
        Seconds to wait for a scheduler to answer. Default 10.
    max_in_flight : int, optional
        Chunks submitted at once (default twice the cluster's threads, at
        least 2): bounds the memory of pending results.
    threads : int
        Tracker threads per chunk (default 1: the cluster's workers are the
        parallelism).
    progress : callable, optional
        ``progress(result)`` after every finished chunk (the CLI draws a bar).

    Returns
    -------
    SurveyResult

    Raises
    ------
    ValueError
        For bad arguments, and an ``out`` directory that holds another survey.
    ConnectionError
        When the scheduler does not answer within ``timeout``.
    RuntimeError
        When a chunk raised (the chunks finished before are on disk).
    ImportError
        Without ``dask.distributed`` (``relori[distributed]``), unless
        ``client="local-process"``.

    Notes
    -----
    The LocalCluster's workers are new processes that import the calling
    script's main module (multiprocessing's spawn), so a script that starts
    one needs the ``if __name__ == "__main__":`` guard.

    Examples
    --------
    Forty random-ray instances in four chunks, in this process (no Dask):

    >>> res = survey("random-rays", 40, seed=0, chunk_size=10, client="local-process")
    >>> res.complete, res.n_done, res.chunks_done
    (True, 40, 4)
    >>> all(v % 4 == 0 for v, k, _, _ in res.distribution("n_real") if k)
    True
    """
    return _run_survey(fault=None, **locals())


def _survey(fault, *args, **kwargs):
    """:func:`survey` (same arguments) with the test hook ``fault = (marker_path, chunk)``: the
    first worker to reach that chunk kills its own process mid-chunk (once: it leaves the marker)."""
    call = inspect.signature(survey).bind(*args, **kwargs)
    call.apply_defaults()
    return _run_survey(fault=fault, **call.arguments)


def _run_survey(kind, n, seed, out, chunk_size, client, scheduler, workers, mode, inputs, critical_form,
                timeout, max_in_flight, threads, progress, fault):
    """The body of :func:`survey`; ``fault`` as in :func:`_survey`."""
    _check(kind, n, seed, chunk_size, mode, max_in_flight, threads)
    if kind == "critical-scenes":
        from .critical import SCENE_FORMS
        if critical_form not in SCENE_FORMS:
            raise ValueError(f"critical_form must be one of {SCENE_FORMS}, got {critical_form!r}")
    files = None
    if kind == "files":
        inputs = _inputs(inputs)
        total = sum(k for _, k in inputs)
        n = total if n is None else int(n)
        if n > total:
            raise ValueError(f"n: the inputs hold {total} instances, asked for {n}")
        files = _FileSlices(inputs)
    else:
        if n is None:
            raise ValueError("n must be a positive integer, got None")
        inputs = None
    n, seed, chunk_size = int(n), int(seed), int(chunk_size)
    man = _manifest(kind, n, seed, chunk_size, mode, critical_form, inputs)
    nc = -(-n // chunk_size)
    res = SurveyResult(kind=kind, n=n, seed=seed, chunk_size=chunk_size, mode=mode, n_chunks=nc,
                       out=None if out is None else str(out))
    todo = list(range(nc))
    if out is not None:
        _prepare_out(out, man)
        todo = _resume(res, out, man["key"])
    sums = dict(generate=0.0, solve=0.0, aggregate=0.0, chunk=0.0)
    t0 = [time.perf_counter()]        # start of the work (reset after a cluster start-up)

    def spec(c):
        lo, hi = c * chunk_size, min(n, (c + 1) * chunk_size)
        s = dict(kind=kind, seed=seed, chunk=c, lo=lo, hi=hi, mode=mode, threads=int(threads),
                 critical_form=critical_form, key=man["key"], fault=fault)
        if files is not None:
            s["left"], s["right"] = files(lo, hi)
        return s

    def finish(z):
        if out is not None:
            _write_chunk(out, int(z["chunk"]), z)
        res._add(z)
        res.chunks_computed += 1
        for k in sums:
            sums[k] += float(z["t_" + ("total" if k == "chunk" else k)])
        w = str(z["worker"])
        res.workers[w] = res.workers.get(w, 0) + 1
        _timings(res, sums, t0)
        if progress is not None:
            progress(res)

    own = None
    if isinstance(client, str) and client == "local-process":
        for c in todo:
            finish(_solve_chunk(spec(c)))
    elif todo:
        if client is None:
            client, cluster = connect(scheduler, workers=workers, timeout=timeout)
            own = (client, cluster)
            res.timings["startup"] = time.perf_counter() - t0[0]
            t0[0] = time.perf_counter()
        try:
            _run_on(client, todo, spec, finish, max_in_flight)
        finally:
            _timings(res, sums, t0)       # before the cluster's shutdown
            if own is not None:
                own[0].close()
                if own[1] is not None:
                    own[1].close()
    if "wall" not in res.timings:
        _timings(res, sums, t0)
    res._sort_failed()
    return res


def _timings(res, sums, t0):
    wall = time.perf_counter() - t0[0]
    computed = res.n_done - res.n_resumed
    res.timings = dict(wall=wall, **sums, **({"startup": res.timings["startup"]}
                                            if "startup" in res.timings else {}))
    res.timings["instances_per_second"] = computed / wall if wall > 0 and computed else math.nan


def _run_on(client, todo, spec, finish, max_in_flight):
    """Submit the chunks, at most ``max_in_flight`` at a time; fold each in as it finishes.

    A worker that dies takes its running chunks with it; the scheduler gives
    them to another worker, and only finished results are ever folded in.
    """
    distributed = _dask()
    if max_in_flight is None:
        max_in_flight = max(2, 2 * sum(client.nthreads().values()))
    queue = list(reversed(todo))
    pending = {}
    tag = os.urandom(4).hex()

    def submit():
        c = queue.pop()
        f = client.submit(_solve_chunk, spec(c), pure=False, key=f"relori-survey-{tag}-chunk-{c}")
        pending[f.key] = (f, c)
        return f

    ac = distributed.as_completed([submit() for _ in range(min(max_in_flight, len(queue)))])
    for f in ac:
        _, c = pending.pop(f.key)
        try:
            z = f.result()
        except Exception as e:
            client.cancel([g for g, _ in pending.values()])
            raise RuntimeError(f"survey chunk {c} failed: {type(e).__name__}: {e} "
                               "(finished chunks are kept; a re-run resumes)") from e
        f.release()
        finish(z)
        if queue:
            ac.add(submit())


# --------------------------------------------------------------------------- command line
class _Bar:
    """A progress bar on a stream: chunks done, instances/s, ETA (redrawn in place on a terminal,
    else a line every ``every`` seconds and at the end)."""

    def __init__(self, stream=None, every: float = 10.0, width: int = 28):
        self.stream = sys.stderr if stream is None else stream
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.every, self.width = every, width
        self.t_last = -math.inf
        self.drawn = False

    def line(self, r) -> str:
        frac = r.chunks_done / r.n_chunks if r.n_chunks else 1.0
        rate = r.timings.get("instances_per_second", math.nan)
        left = r.n - r.n_done
        eta = left / rate if rate and math.isfinite(rate) and rate > 0 else math.nan
        fill = int(round(self.width * frac))
        eta_s = "-" if not math.isfinite(eta) else time.strftime("%H:%M:%S", time.gmtime(eta))
        rate_s = "-" if not math.isfinite(rate) else f"{rate:,.0f}"
        return (f"[{'#' * fill}{'.' * (self.width - fill)}] {r.chunks_done}/{r.n_chunks} chunks, "
                f"{r.n_done:,}/{r.n:,} instances, {rate_s} inst/s, ETA {eta_s}")

    def __call__(self, r):
        now = time.perf_counter()
        last = r.chunks_done == r.n_chunks
        if self.tty:
            self.stream.write("\r" + self.line(r))
            self.drawn = True
        elif last or now - self.t_last >= self.every:
            self.stream.write(self.line(r) + "\n")
            self.t_last = now
        self.stream.flush()

    def close(self):
        if self.tty and self.drawn:
            self.stream.write("\n")
            self.stream.flush()


def add_survey_parser(subparsers):
    """Add the ``survey`` subcommand to an ``argparse`` subparsers object.

    ``relori survey --kind random-rays --n 1000000 --seed 0 --out DIR
    [--scheduler ADDRESS] [--workers K] [--chunk-size C] [--json]``; the
    handler is :func:`run_survey_cli` (``args.func``).

    Returns
    -------
    argparse.ArgumentParser
        The subcommand's parser.
    """
    p = subparsers.add_parser(
        "survey", help="solve very many five-point instances on a Dask cluster (resumable)",
        description="Solve many five-pair instances in chunks on a Dask cluster (a LocalCluster by "
                    "default), aggregate counts and histograms, keep every instance that was not ok, "
                    "and write each finished chunk to --out so that a re-run resumes. Needs the "
                    "extra relori[distributed].")
    p.add_argument("--kind", default="random-rays", choices=list(KINDS), help="instances (default random-rays)")
    p.add_argument("--n", type=int, default=None, help="number of instances (kind files: default all)")
    from .cli import _seed
    p.add_argument("--seed", type=_seed, default=0, help="root seed (default 0)")
    p.add_argument("--out", required=True, help="output directory (manifest.json, chunk-*.npz)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="address of a running Dask scheduler (default: start a LocalCluster)")
    p.add_argument("--workers", type=int, default=None, metavar="K",
                   help="LocalCluster worker processes (default: usable cores); with --scheduler, "
                        "wait for K workers")
    p.add_argument("--chunk-size", type=int, default=10_000, help="instances per task (default 10000)")
    p.add_argument("--mode", default="parameter", choices=list(MODES), help="five-point mode")
    p.add_argument("--input", action="append", default=None, metavar="FILE",
                   help="kind files: an .npz with arrays left, right (N, 5, 3); repeat for more")
    p.add_argument("--critical-form", default="hyperboloid", help="kind critical-scenes: surface form")
    p.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for the scheduler (default 10)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON (null for non-finite)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=run_survey_cli)
    return p


def run_survey_cli(args, *, stdout=None, stderr=None) -> int:
    """Run the ``survey`` subcommand from parsed arguments; print the summary table or JSON.

    Returns
    -------
    int
        0 when every chunk finished, 2 when some did not.

    Raises
    ------
    ValueError, ConnectionError
        Bad arguments, a missing extra or a failed task (as ValueError), an
        unreachable scheduler; :func:`relori.cli.main` turns them into its one
        line ``relori: error: ...`` and exit status 2.
    """
    stdout = sys.stdout if stdout is None else stdout
    stderr = sys.stderr if stderr is None else stderr
    bar = None if args.no_progress else _Bar(stderr)
    try:
        res = survey(args.kind, args.n, seed=args.seed, out=args.out, chunk_size=args.chunk_size,
                     scheduler=args.scheduler, workers=args.workers, mode=args.mode, inputs=args.input,
                     critical_form=args.critical_form, timeout=args.timeout, progress=bar)
    except (ImportError, RuntimeError) as e:
        raise ValueError(str(e)) from None
    finally:
        if bar is not None:
            bar.close()
    if args.json:
        stdout.write(json.dumps(res.to_dict(), allow_nan=False) + "\n")
    else:
        stdout.write(repr(res) + "\n")
    return 0 if res.complete else 2
