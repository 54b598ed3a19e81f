"""Thread safety: every public solver run from several threads at once equals its serial run.

Each solver is called on ``N_THREADS`` different inputs, first one after the
other (the reference), then from ``N_THREADS`` threads released together by a
barrier, ``REPEATS`` times; every result must equal the serial one exactly
(bit for bit, timings aside), and the global mpmath precision must be
unchanged afterwards.  Different inputs per thread make any cross-talk
through shared state (a global precision, a cache filled by one thread and
read by another, a shared random generator) show as a wrong result.

Before mpmath precision was made local, ``solve_five_point(..., digits=200)``
from several threads returned points good to 16 digits with status "ok" and
left ``mpmath.mp.dps`` changed: :func:`test_digits_200_from_threads` is that
check.
"""

import dataclasses
import threading
from concurrent.futures import ThreadPoolExecutor
from enum import Enum
from fractions import Fraction

import mpmath
import numpy as np
import pytest

import homotopy
import relori
from homotopy.polish import polish
from relori.fivepoint import (_GROUPS, _parameters, _real_patches, five_point_system,
                              solve_five_point, solve_five_point_batch)
from relori.rays import random_rays, synthetic_scene

N_THREADS = 4
REPEATS = 2
_SKIP = {"timings"}                     # wall-clock times differ between runs by nature


# ----------------------------------------------------------------------------- helpers
def _differences(a, b, where="result", depth=0):
    """Where ``a`` and ``b`` differ (a list of paths; empty when equal exactly)."""
    if depth > 12:
        return []
    if type(a) is not type(b):
        return [f"{where}: type {type(a).__name__} != {type(b).__name__}"]
    if hasattr(a, "_mpc_") or hasattr(a, "_mpf_"):           # mpmath numbers: exact tuples
        ta = getattr(a, "_mpc_", None) or a._mpf_
        tb = getattr(b, "_mpc_", None) or b._mpf_
        return [] if ta == tb else [f"{where}: {a} != {b}"]
    if isinstance(a, np.ndarray):
        if a.shape != b.shape or a.dtype != b.dtype:
            return [f"{where}: array {a.shape} {a.dtype} != {b.shape} {b.dtype}"]
        if a.dtype == object:
            out = []
            for i, (u, v) in enumerate(zip(a.ravel(), b.ravel())):
                out += _differences(u, v, f"{where}.flat[{i}]", depth + 1)
            return out
        return [] if np.array_equal(a, b, equal_nan=a.dtype.kind in "fc") else [f"{where}: arrays differ"]
    if isinstance(a, float):
        return [] if (a == b or (a != a and b != b)) else [f"{where}: {a!r} != {b!r}"]
    if isinstance(a, (str, bytes, int, bool, complex, Fraction, Enum, type(None), np.generic)):
        return [] if a == b or (a != a and b != b) else [f"{where}: {a!r} != {b!r}"]
    if isinstance(a, dict):
        if a.keys() != b.keys():
            return [f"{where}: keys {sorted(a)} != {sorted(b)}"]
        out = []
        for k in a:
            if k not in _SKIP:
                out += _differences(a[k], b[k], f"{where}[{k!r}]", depth + 1)
        return out
    if isinstance(a, (list, tuple)):
        if len(a) != len(b):
            return [f"{where}: length {len(a)} != {len(b)}"]
        out = []
        for i, (u, v) in enumerate(zip(a, b)):
            out += _differences(u, v, f"{where}[{i}]", depth + 1)
        return out
    if isinstance(a, np.random.Generator):
        return []
    if dataclasses.is_dataclass(a) or hasattr(a, "__dict__"):
        da = vars(a) if hasattr(a, "__dict__") else {f.name: getattr(a, f.name)
                                                     for f in dataclasses.fields(a)}
        db = vars(b) if hasattr(b, "__dict__") else {f.name: getattr(b, f.name)
                                                     for f in dataclasses.fields(b)}
        return _differences(da, db, where, depth + 1)
    if hasattr(a, "__slots__"):
        return _differences({s: getattr(a, s) for s in a.__slots__},
                            {s: getattr(b, s) for s in b.__slots__}, where, depth + 1)
    return [] if a == b else [f"{where}: {a!r} != {b!r}"]


def _concurrently(solver, repeats):
    """``[[solver(k) for each repetition] for k < N_THREADS]``, thread k calling ``solver(k)``.

    A barrier releases the threads together at every repetition.
    """
    barrier = threading.Barrier(N_THREADS, timeout=120)

    def worker(k):
        out = []
        for _ in range(repeats):
            barrier.wait()
            out.append(solver(k))
        return out

    with ThreadPoolExecutor(N_THREADS) as ex:
        return list(ex.map(worker, range(N_THREADS)))


def _check_concurrent(solver, repeats=REPEATS):
    """``solver(k)`` for k < N_THREADS serially, then from N_THREADS threads at once: equal.

    Also checks that the global mpmath precision is what it was.  Returns the
    serial results.
    """
    dps, prec = mpmath.mp.dps, mpmath.mp.prec
    serial = [solver(k) for k in range(N_THREADS)]
    concurrent = _concurrently(solver, repeats)
    diffs = []
    for k in range(N_THREADS):
        for rep, res in enumerate(concurrent[k]):
            diffs += [f"thread {k} repetition {rep}: {d}" for d in _differences(res, serial[k])]
    assert not diffs, "\n".join(diffs[:20])
    assert (mpmath.mp.dps, mpmath.mp.prec) == (dps, prec)
    return serial


# ----------------------------------------------------------------------------- inputs
RAYS5 = [random_rays(5, rng=300 + k) for k in range(N_THREADS)]
SCENES = [synthetic_scene(10, rng=seed, noise_px=0.5) for seed in (310, 311, 316, 317)]


def _circle_line(k):
    """``x^2 + y^2 = 4 + k``, ``x - y = 1``."""
    return homotopy.PolynomialSystem([[[2, 0], [0, 2], [0, 0]], [[1, 0], [0, 1], [0, 0]]],
                                     [[1, 1, -(4 + k)], [1, -1, -1]])


# ----------------------------------------------------------------------------- tests
# the slower calls (polishing every solution, iterative solvers) run once per thread
@pytest.mark.parametrize("kwargs, repeats", [({}, REPEATS), ({"digits": 60}, 1),
                                             ({"certify": True}, REPEATS)],
                         ids=["plain", "digits60", "certify"])
def test_solve_five_point_from_threads(kwargs, repeats):
    serial = _check_concurrent(lambda k: solve_five_point(RAYS5[k], seed=k, **kwargs), repeats)
    assert all(r.status == "ok" for r in serial)


def test_solve_five_point_batch_from_threads():
    L = np.stack([r.left for r in RAYS5])
    R = np.stack([r.right for r in RAYS5])
    # each thread a different batch (the instances rolled), tracked on one core and on two
    _check_concurrent(lambda k: solve_five_point_batch(np.roll(L, k, axis=0), np.roll(R, k, axis=0),
                                                       seed=k, threads=1 + k % 2))


def _start(s):
    """A rotation near the true one of scene ``s`` (a start the iteration converges from)."""
    return relori.quaternion.normalize(s.q + 0.05 * np.array([0.0, 1.0, -1.0, 0.5]))


def test_relative_orientation_from_threads():
    _check_concurrent(lambda k: relori.relative_orientation(SCENES[k].rays, seed=k, n_subsets=1,
                                                            leave_one_out=False), 1)


def test_refine_from_threads():
    _check_concurrent(lambda k: relori.refine(SCENES[k].rays, _start(SCENES[k])))


def test_global_search_from_threads():
    _check_concurrent(lambda k: relori.global_search(
        SCENES[k].rays, starts=np.stack([_start(SCENES[k]), [1.0, 0, 0, 0]])), 1)


def test_homotopy_solve_from_threads():
    _check_concurrent(lambda k: homotopy.solve(_circle_line(k), seed=k, certify=True))


def _five_point_polish_input(rays):
    """A five-point system's roots in real patches, as :func:`solve_five_point` polishes them."""
    from homotopy.start import normalize_to_patches
    r = solve_five_point(rays, seed=0)
    X = np.concatenate([r.q, r.d], axis=1)
    A = _real_patches(X)
    f = five_point_system()
    p = _parameters(rays.left[None], rays.right[None])[0]
    return f, normalize_to_patches(X, _GROUPS, A), f.coefficients(p), A + 0j


def test_homotopy_polish_from_threads():
    inputs = [_five_point_polish_input(RAYS5[k]) for k in range(N_THREADS)]

    def run(k):
        f, X, coef, A = inputs[k]
        return polish(f, X[:4], coefficients=coef, patches=A, digits=50 + 20 * k)
    serial = _check_concurrent(run)
    assert all(r.all_converged for r in serial)


def test_polish_ignores_the_global_precision():
    """The caller's mpmath precision neither enters nor is changed by polish."""
    f, X, coef, A = _five_point_polish_input(RAYS5[0])
    ref = polish(f, X[:3], coefficients=coef, patches=A, digits=40)
    for dps in (5, 300):
        with mpmath.workdps(dps):
            r = polish(f, X[:3], coefficients=coef, patches=A, digits=40)
            assert mpmath.mp.dps == dps
        assert not _differences(r, ref)
    assert all(type(v) is mpmath.mpc for row in ref.x for v in row)   # global-context numbers


def test_digits_200_from_threads():
    """The check that failed with a shared global precision: 200 digits in every thread.

    Run once from every thread at the same time (polishing 20 solutions to 200
    digits is the slowest call here); the serial equality of the polished
    points is checked at 60 digits above.
    """
    digits = 200
    dps, prec = mpmath.mp.dps, mpmath.mp.prec
    runs = _concurrently(lambda k: solve_five_point(RAYS5[k], seed=0, digits=digits), 1)
    assert (mpmath.mp.dps, mpmath.mp.prec) == (dps, prec)
    for (r,) in runs:
        pr = r.polished
        assert r.status == "ok" and pr.all_converged, r.message
        assert (pr.precision >= digits).all()
        # the last Newton step (which bounds the error of the point before it once Newton
        # converges quadratically) is below 10^-digits relative to max(1, |x|); the exact
        # residual of the polished point is at that level too (coefficients and coordinates
        # are of order 1 in the real patches: the terms are a small multiple of 1)
        scale = np.maximum(1.0, np.abs(pr.x_complex).max(axis=1))
        assert (pr.error_estimate <= 10.0 ** -digits * scale).all()
        assert (pr.residual <= 1e3 * 10.0 ** -digits * scale).all()
