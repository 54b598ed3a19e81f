"""Endpoints near t = 0: the Cauchy endgame, winding numbers, limits.

A path ``x(t)`` of a homotopy has a Puiseux expansion in ``s = t**(1/c)``
near ``t = 0``; ``c`` is its *winding number* (cycle number).  Tracking
around the circle ``|t| = r`` returns to the starting point after exactly
``c`` loops, and the limit ``x(0)`` is the mean of ``x`` over those loops
(Cauchy's integral formula in ``s``; the trapezoid rule on equispaced samples
converges geometrically).  Repeating at radii ``r, r * ratio, ...`` until two
estimates agree gives the endpoint of a singular path, whose Jacobian at
``t = 0`` is singular so that plain tracking cannot reach it.

Each loop is one call of the compiled tracker through the
``samples_per_loop + 1`` points of the circle (chords between them), for all
endgame paths at once.  The samples are averaged in the fixed affine chart of
the homotopy's patches (the tracker's own unit-norm representatives carry a
phase that need not return after a loop).

References
----------
A.P. Morgan, A.J. Sommese, C.W. Wampler, "Computing singular solutions to
nonlinear analytic systems", Numer. Math. 58 (1991).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .tracker import DEFAULT, TrackCode, TrackerOptions, track, track_waypoints

__all__ = ["EndgameOptions", "EndgameResult", "cauchy_endgame", "to_chart"]


@dataclass(frozen=True)
class EndgameOptions:
    """Settings of the Cauchy endgame.

    Parameters
    ----------
    start_radius : float
        ``t`` at which the endgame begins. Default 0.1.
    ratio : float
        Radius reduction between estimates. Default 0.25.
    samples_per_loop : int
        Chords per loop around the circle. Default 12.
    max_winding : int
        Largest winding number looked for. Default 8.
    max_rounds : int
        Number of radii tried. Default 10.
    tol : float
        Relative agreement of successive estimates that ends the endgame.
        Default 1e-9.
    """

    start_radius: float = 0.1
    ratio: float = 0.25
    samples_per_loop: int = 12
    max_winding: int = 8
    max_rounds: int = 10
    tol: float = 1e-9


@dataclass
class EndgameResult:
    """Per-path endgame outcome (arrays of shape (N, P) unless noted).

    Attributes
    ----------
    x : (N, P, n)  limit estimate (in the chart of the homotopy's patches)
    winding : int winding number (0 where the loops did not close)
    converged : bool  two successive estimates agreed to ``tol``
    accuracy : relative difference of the last two estimates
    radius : last radius used
    steps : int  tracker steps (accepted + rejected) spent on the loops and moves
    """

    x: np.ndarray
    winding: np.ndarray
    converged: np.ndarray
    accuracy: np.ndarray
    radius: np.ndarray
    steps: np.ndarray = None


def to_chart(X, groups, patches) -> np.ndarray:
    """Scale every group of ``X`` (N, ..., n) so that its patch value is 1.

    ``patches`` has shape (N or 1, n_groups, n).
    """
    X = np.array(X, dtype=np.complex128, copy=True)
    A = np.asarray(patches)
    lead = (A.shape[0],) + (1,) * (X.ndim - 2)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):   # inactive paths' rows
        for g, idx in enumerate(groups):
            idx = list(idx)
            a = A[:, g, idx].reshape(lead + (len(idx),))
            s = (X[..., idx] * a).sum(axis=-1, keepdims=True)
            X[..., idx] /= s
    return X


def _rel(a, b):
    return np.linalg.norm(a - b, axis=-1) / (1.0 + np.linalg.norm(b, axis=-1))


def _chart_patches(homotopy):
    if homotopy.patches is not None:
        return homotopy.patches
    rng = np.random.default_rng(0)       # a fixed generic chart; any generic one will do
    A = np.zeros((1, len(homotopy.groups), homotopy.n), dtype=np.complex128)
    for g, idx in enumerate(homotopy.groups):
        v = rng.standard_normal(len(idx)) + 1j * rng.standard_normal(len(idx))
        A[0, g, list(idx)] = v / np.linalg.norm(v)
    return A


def cauchy_endgame(homotopy, x, active, options: EndgameOptions = EndgameOptions(),
                   tracker_options: TrackerOptions = DEFAULT, threads=None) -> EndgameResult:
    """Run the Cauchy endgame on the paths marked ``active``.

    Parameters
    ----------
    homotopy : StraightLineHomotopy
    x : ndarray (N, P, n)
        Points on the paths at ``t = options.start_radius`` (real).
    active : ndarray of bool (N, P)
    options : EndgameOptions
    tracker_options : TrackerOptions
    threads : int, optional

    Returns
    -------
    EndgameResult
    """
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):   # inactive paths' rows
        return _cauchy(homotopy, x, active, options, tracker_options, threads)


def _cauchy(homotopy, x, active, options, tracker_options, threads):
    o = options
    N, P, n = x.shape
    groups = homotopy.groups
    A = _chart_patches(homotopy)
    cur = to_chart(x, groups, A)
    est = cur.copy()
    winding = np.zeros((N, P), dtype=np.int64)
    converged = np.zeros((N, P), dtype=bool)
    accuracy = np.full((N, P), np.inf)
    radius = np.full((N, P), o.start_radius)
    live = np.asarray(active, dtype=bool).copy()
    prev = None
    steps = np.zeros((N, P), dtype=np.int64)
    r = o.start_radius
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
        circle = r * np.exp(2j * np.pi * np.arange(K + 1) / K)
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
            W = to_chart(st.x_waypoints[:, :, 1:], groups, A)
            t4 = todo[..., None]
            pos = np.where(t4, W[:, :, -1], pos)
            total = np.where(t4, total + W.sum(axis=2), total)
            dist = np.linalg.norm(W - start[:, :, None], axis=-1) / (1 + np.linalg.norm(start, axis=-1))[..., None]
            spread = np.where(todo, np.maximum(spread, dist.max(axis=-1)), spread)
            loops += todo
            back = _rel(pos, start)
            closed |= todo & ((back < 1e-7) | (back < 1e-3 * spread))
        ce = (closed & ok)[..., None]
        newest = np.where(ce, total / np.maximum(loops * K, 1)[..., None], est)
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
        cur = np.where(live[..., None], to_chart(st.x, groups, A), start)
        r = r_new
    return EndgameResult(x=est, winding=winding, converged=converged, accuracy=accuracy, radius=radius,
                         steps=steps)
