"""A numpy reference implementation of the compiled Cauchy endgame (a test helper).

The library's endgame runs whole in C++ (``homotopy/_core/endgame.cpp``); this
module is the readable version of the same algorithm, vectorised over paths
in numpy, with one call of the compiled tracker per loop and per move, so that
the tests can hold the compiled endgame to it (the same winding numbers; the
same limits to the accuracy the endgame claims).

Per round at radius ``r``: loops around ``|t| = r`` through ``K + 1`` points
``r exp(2 pi i k / K)`` until the loop closes (the end within 1e-7, or within
1e-3 of the largest distance of a sample from the start, relative to
``1 + |start|``) or ``max_winding`` loops; the estimate is the mean of the
samples in the chart of the patches (the trapezoid rule for Cauchy's integral
in ``s = t**(1/c)``); converged when two successive estimates agree to
``tol``; else a move along the real axis to ``r * ratio``.

The arithmetic is written out in the order of the compiled code (sums over a
group's variables and over the samples one term at a time, products by
their real formulas, numpy's complex division, which the core's chart copies), so that on one platform both see
the same points and the tracker takes the same steps; the tests allow for
other rounding all the same.

References
----------
A.P. Morgan, A.J. Sommese, C.W. Wampler, "Computing singular solutions to
nonlinear analytic systems", Numer. Math. 58 (1991).
"""

import numpy as np

from homotopy.endgame import EndgameResult, _chart_patches
from homotopy.tracker import DEFAULT, TrackCode, track, track_waypoints


def _norm(X):
    """The 2-norm over the last axis, summed in order."""
    s = np.zeros(X.shape[:-1])
    for j in range(X.shape[-1]):
        s = s + (X[..., j].real ** 2 + X[..., j].imag ** 2)
    return np.sqrt(s)


def _rel(a, b):
    return _norm(a - b) / (1.0 + _norm(b))


def _chart(X, groups, patches):
    """Every group of ``X`` (N, P, ..., n) scaled so that its patch value is 1 (``patches`` (N or 1, G, n))."""
    X = np.array(X, dtype=np.complex128, copy=True)
    A = np.asarray(patches)
    lead = (A.shape[0],) + (1,) * (X.ndim - 2)
    for g, idx in enumerate(groups):
        idx = sorted(idx)
        s = np.zeros(X.shape[:-1], dtype=np.complex128)
        for j in idx:
            x, a = X[..., j], A[:, g, j].reshape(lead)
            # the product by its real formula (numpy's complex product may fuse multiply-adds)
            s = s + (x.real * a.real - x.imag * a.imag) + 1j * (x.real * a.imag + x.imag * a.real)
        for j in idx:
            X[..., j] = X[..., j] / s
    return X


def reference_cauchy(homotopy, x, active, options, tracker_options=DEFAULT, threads=None, radius=None):
    """The Cauchy endgame of the paths ``active`` from ``x`` at ``t = radius`` (an :class:`EndgameResult`)."""
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):   # inactive paths' rows
        return _cauchy(homotopy, np.asarray(x, dtype=np.complex128), active, options, tracker_options, threads,
                       radius)


def _cauchy(homotopy, x, active, options, tracker_options, threads, radius0=None):
    o = options
    N, P, n = x.shape
    groups = homotopy.groups
    A = _chart_patches(homotopy)
    cur = _chart(x, groups, A)
    est = cur.copy()
    winding = np.zeros((N, P), dtype=np.int64)
    converged = np.zeros((N, P), dtype=bool)
    accuracy = np.full((N, P), np.inf)
    r = np.array(np.broadcast_to(o.start_radius if radius0 is None else radius0, (N, P)), dtype=float)
    radius = r.copy()
    live = np.asarray(active, dtype=bool).copy()
    prev = None
    steps = np.zeros((N, P), dtype=np.int64)
    K = o.samples_per_loop
    for rnd in range(o.max_rounds):
        if not live.any():
            break
        start = cur.copy()
        total = np.zeros_like(cur)
        loops = np.zeros((N, P), dtype=np.int64)
        closed = np.zeros((N, P), dtype=bool)
        ok = live.copy()
        pos = cur.copy()
        spread = np.zeros((N, P))
        th = 2 * np.pi * np.arange(K + 1) / K
        circle = r[..., None] * np.cos(th) + 1j * (r[..., None] * np.sin(th))
        for loop in range(o.max_winding):
            todo = ok & ~closed
            if not todo.any():
                break
            st = track_waypoints(homotopy, np.where(np.isfinite(pos), pos, 0), circle, tracker_options,
                                 active=todo, keep_waypoints=True, threads=threads)
            steps += st.accepted + st.rejected
            good = st.code == TrackCode.REACHED
            ok &= ~todo | good
            todo &= good
            W = _chart(st.x_waypoints[:, :, 1:], groups, A)
            t4 = todo[..., None]
            pos = np.where(t4, W[:, :, -1], pos)
            acc_total = total
            for k in range(K):
                acc_total = acc_total + W[:, :, k]
            total = np.where(t4, acc_total, total)
            dist = _norm(W - start[:, :, None]) / (1 + _norm(start))[..., None]
            spread = np.where(todo, np.maximum(spread, dist.max(axis=-1)), spread)
            loops += todo
            back = _rel(pos, start)
            closed |= todo & ((back < 1e-7) | (back < 1e-3 * spread))
        ce = (closed & ok)[..., None]
        w = (1.0 / np.maximum(loops * K, 1))[..., None]
        newest = np.where(ce, total.real * w + 1j * (total.imag * w), est)
        winding = np.where(closed & ok, loops, winding)
        if prev is not None:
            acc = _rel(newest, prev)
            accuracy = np.where(closed & ok, acc, accuracy)
            converged |= closed & ok & (acc < o.tol) & live
        est = np.where((closed & ok & live)[..., None], newest, est)
        radius = np.where(live, r, radius)
        live &= ok & closed & ~converged
        prev = np.where(ce, newest, est)
        if not live.any() or rnd == o.max_rounds - 1:
            break
        # move inward along the real axis
        r_new = r * o.ratio
        st = track(homotopy, np.where(np.isfinite(start), start, 0), r, r_new, tracker_options,
                   active=live, threads=threads)
        steps += st.accepted + st.rejected
        live &= st.code == TrackCode.REACHED
        cur = np.where(live[..., None], _chart(st.x, groups, A), start)
        r = r_new
    return EndgameResult(x=est, winding=winding, converged=converged, accuracy=accuracy, radius=radius,
                         steps=steps)
