"""Path-jump detection.

Distinct paths of a generic homotopy never meet for ``t`` in (0, 1] (the
gamma trick), and a non-singular root at ``t = 0`` is the end of exactly one
path.  Two paths whose endpoints are the *same non-singular root* therefore
prove that at least one of them jumped onto another path.  The solver
re-tracks every path of such a cluster from its start point with tighter
settings (:data:`homotopy.tracker.CONSERVATIVE`) and, if the clusters persist,
the whole instance with a fresh gamma (:func:`homotopy.solve.solve_homotopy`).

Singular endpoints may legitimately coincide (a root of multiplicity ``k``
ends ``k`` paths), so only endpoints flagged non-singular take part.

Points are compared in the product of projective spaces of the working
variable groups with a rounding-safe distance: per group, the minimum over
phases ``phi`` of ``|y / |y| - e^{i phi} x / |x||``, the largest over the
groups.  The textbook ``sqrt(1 - |<x, y>|^2)`` cancels and cannot resolve
distances below about 1.5e-8, so two copies of one root could pass as
distinct; this one resolves down to rounding level.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .tracker import coincidences

__all__ = ["projective_distance", "duplicate_clusters", "find_jumps"]

EPS = np.finfo(float).eps


def projective_distance(X, Y, groups) -> np.ndarray:
    """Rounding-safe distance of points of a product of projective spaces.

    Parameters
    ----------
    X, Y : ndarray of complex (..., n)
        Broadcastable point arrays (any scaling per group).
    groups : sequence of sequence of int

    Returns
    -------
    ndarray (...)
        The largest over the groups of ``min_phi |y_g/|y_g| - e^{i phi} x_g/|x_g||``.

    Examples
    --------
    >>> import numpy as np
    >>> x = np.array([1.0, 2.0j, 0.5, 1.0])
    >>> float(projective_distance(x, (3 - 4j) * x, [(0, 1), (2, 3)]))   # the same point
    0.0
    """
    X, Y = np.broadcast_arrays(np.asarray(X, dtype=np.complex128), np.asarray(Y, dtype=np.complex128))
    out = np.zeros(X.shape[:-1])
    for idx in groups:
        idx = list(idx)
        x, y = X[..., idx], Y[..., idx]
        x = x / np.linalg.norm(x, axis=-1, keepdims=True)
        y = y / np.linalg.norm(y, axis=-1, keepdims=True)
        ip = np.einsum("...i,...i->...", np.conj(x), y)
        a = np.abs(ip)
        ph = np.where(a > 0, ip / np.where(a > 0, a, 1.0), 1.0)
        out = np.maximum(out, np.linalg.norm(y - x * ph[..., None], axis=-1))
    return out


def relative_distance(Z, W) -> np.ndarray:
    """Distance of points in affine coordinates relative to their size.

    ``max_j |z_j - w_j| / max(1, ||z||_inf, ||w||_inf)`` over the last axis (broadcast over
    the others; NaN where a point is not finite).  Far from the origin it tells apart points
    that :func:`projective_distance` finds close: 1e9 and 1e10 are 1e-9 apart in ``P^1`` and 0.9
    apart here; near ``|z| = 1`` it is about twice the projective distance of ``(z : 1)``
    and ``(w : 1)``.

    Examples
    --------
    >>> import numpy as np
    >>> f"{float(relative_distance(np.array([1e6]), np.array([1e6 + 10]))):.1e}"
    '1.0e-05'
    """
    Z, W = np.asarray(Z), np.asarray(W)
    with np.errstate(invalid="ignore", over="ignore"):
        size = np.maximum(np.maximum(np.abs(Z).max(axis=-1), np.abs(W).max(axis=-1)), 1.0)
        return np.abs(Z - W).max(axis=-1) / size


@lru_cache(maxsize=256)
def _group_of(groups, n):
    g = np.zeros(n, dtype=np.int64)
    for k, idx in enumerate(groups):
        g[list(idx)] = k
    return g


def duplicate_tolerance(condition, tol):
    """Distance below which two endpoints coincide: ``tol``, or rounding times the condition number."""
    with np.errstate(invalid="ignore"):
        return np.fmax(tol, np.fmin(64.0 * EPS * condition, 1.0))    # NaN-safe: inf/NaN cond -> 1


def duplicate_clusters(points, mask, groups, tol=1e-8) -> np.ndarray:
    """Label clusters of coinciding points.

    Parameters
    ----------
    points : ndarray (N, P, n)
        Endpoints in working coordinates (any scaling per group).
    mask : ndarray of bool (N, P)
        Points that take part (non-singular endpoints).
    groups : sequence of sequence of int
        The working variable groups (all projective).
    tol : float or ndarray (N, P)
        Distance below which two points coincide (the larger of the two
        points' tolerances applies).

    Returns
    -------
    ndarray of int (N, P)
        ``-1`` for points in no cluster, else a cluster label (per instance,
        the smallest index of a point of the cluster).
    """
    X = np.asarray(points)
    labels, _ = coincidences(X, _group_of(tuple(tuple(g) for g in groups), X.shape[-1]), mask, tol)
    return labels


def find_jumps(points, nonsingular, groups, tol=1e-8):
    """Paths involved in a suspected jump.

    Returns
    -------
    involved : ndarray of bool (N, P)
        Every member of a cluster of coinciding non-singular endpoints.
    n_jumps : ndarray of int (N,)
        Per instance, the number of surplus paths (cluster size minus one,
        summed over clusters): a lower bound on the number of jumps.

    Examples
    --------
    >>> import numpy as np
    >>> X = np.array([[[1.0, 1.0], [2.0, 2.0 + 1e-12], [1.0, 3.0]]])   # paths 0 and 1 coincide in P^1
    >>> involved, n = find_jumps(X, np.ones((1, 3), dtype=bool), [(0, 1)])
    >>> involved.tolist(), n.tolist()
    ([[True, True, False]], [1])
    """
    labels = duplicate_clusters(points, nonsingular, groups, tol)
    involved = labels >= 0
    if not involved.any():
        return involved, np.zeros(len(labels), dtype=np.int64)
    P = labels.shape[1]
    n_clusters = (labels == np.arange(P)[None, :]).sum(axis=1)
    return involved, involved.sum(axis=1) - n_clusters
