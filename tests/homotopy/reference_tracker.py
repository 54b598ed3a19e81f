"""A numpy reference implementation of the compiled path tracker (a test helper).

The library has one tracker, the C++ one in ``homotopy/_core/track.cpp``; this
module re-implements its algorithm one path at a time in plain numpy so that
the tests can hold the compiled tracker to it (same accepted and rejected
steps, same end points up to rounding).  Clarity over speed: nothing here is
vectorised over paths, and nothing is shared with the C++ code except the
term list of the homotopy (``exponents``, ``equation``, ``groups``) and its
coefficients ``c(t) = a + t delta``.

``H(x, t)`` has ``m`` polynomial rows ``sum_t c_t(t) x^e_t`` followed by one
patch row ``v_g . x_g - 1`` per variable group (``v`` the conjugate of a unit
point: moving orthogonal patches).

How the Taylor coefficients are computed
----------------------------------------
The C++ core propagates Taylor coefficients through its monomial tree
(every monomial one product away from its parent).  Here they come from a
truncated power series class, :class:`Series`: the path ``x(h) = x_0 + x_1 h
+ ... + x_{k-1} h^{k-1}`` is a vector of series, each monomial ``x^e`` is the
product of integer powers of those series (truncated Cauchy products), the
coefficients ``c0 + c1 h`` are a series too, and the right-hand side of the
order-``k`` equation ``J x_k = -[h^k] H(x(h), tau + h)`` is the ``h^k``
coefficient of the result.  The patch rows contribute ``v . x_k`` (the
unknown) and nothing else, so their right-hand side is 0.  The Jacobian is
evaluated from the exponents directly (``e_tj c_t x^(e_t - e_j)``) and
factorised by LAPACK (``scipy.linalg.lu_factor``), so no arithmetic kernel is
shared with the C++ code.

Differences from the compiled tracker
-------------------------------------
Only in rounding: the order of the sums, LAPACK's pivots (largest
``|re| + |im|`` rather than largest ``|z|``), a division by the group norm
instead of a multiplication by its reciprocal.  Every decision (accept or
reject, Pade or Taylor, last step or not) is the C++ one, so for generic data
both take the same steps and end within rounding of each other.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

__all__ = ["Series", "ReferenceSystem", "PathResult", "track_path", "track_batch",
           "REFINE_TOL", "CODES"]

#: Return codes, as homotopy.tracker.TrackCode.
CODES = {"TRACKING": 0, "REACHED": 1, "MIN_STEP_SIZE": 2, "MAX_STEPS": 3, "FAILED": 4}
#: The final Newton iterations stop once a correction is below this (Settings::refine_tol).
REFINE_TOL = 1e-13
#: Exponent of the step-size formula: the predictor error is ~ h^(order + 1).
EXPONENTS = {"pade": 1 / 4, "taylor3": 1 / 4, "taylor2": 1 / 3, "euler": 1 / 2}


# ----------------------------------------------------------------------------- series
class Series:
    """Truncated power series in ``h``: ``c[..., 0] + c[..., 1] h + ... + c[..., K-1] h^(K-1)``.

    Arithmetic is elementwise over the leading axes and drops every power of
    ``h`` from ``K`` on.
    """

    def __init__(self, coefficients):
        self.c = np.asarray(coefficients, dtype=np.complex128)

    @property
    def order(self) -> int:
        return self.c.shape[-1]

    @classmethod
    def one(cls, shape, order):
        c = np.zeros(tuple(shape) + (order,), dtype=np.complex128)
        c[..., 0] = 1.0
        return cls(c)

    def __add__(self, other):
        return Series(self.c + other.c)

    def __mul__(self, other):
        """Truncated Cauchy product ``[h^k] (a b) = sum_(i + j = k) a_i b_j``.

        All products ``a_i b_j`` (an outer product per element), then the sum
        over each anti-diagonal ``i + j = k < K`` (a 0/1 matrix).
        """
        K = self.order
        outer = self.c[..., :, None] * other.c[..., None, :]
        return Series(outer.reshape(outer.shape[:-2] + (K * K,)) @ _antidiagonals(K))

    def powers(self, d: int):
        """``[self^0, ..., self^d]`` stacked on a new axis before the last."""
        out = [Series.one(self.c.shape[:-1], self.order)]
        for _ in range(d):
            out.append(out[-1] * self)
        return Series(np.stack([p.c for p in out], axis=-2))


_ANTIDIAGONALS = {}


def _antidiagonals(K):
    """The (K * K, K) matrix that sums entry (i, j) of a K x K array into position i + j (if < K)."""
    if K not in _ANTIDIAGONALS:
        i, j = np.divmod(np.arange(K * K), K)
        _ANTIDIAGONALS[K] = (i + j == np.arange(K)[:, None]).T.astype(np.complex128)
    return _ANTIDIAGONALS[K]


# ----------------------------------------------------------------------------- the system
class ReferenceSystem:
    """``H``, ``J`` and the Taylor right-hand sides of one instance, from its term list.

    Parameters
    ----------
    exponents : ndarray of int (T, n)
    equation : ndarray of int (T,)
        Polynomial equation of each term, in ``0 .. m - 1``.
    groups : sequence of sequence of int
        The projective variable groups (``n - m`` of them).
    """

    def __init__(self, exponents, equation, groups):
        self.E = np.asarray(exponents, dtype=np.int64)
        self.eq = np.asarray(equation, dtype=np.int64)
        self.groups = [list(g) for g in groups]
        self.T, self.n = self.E.shape
        self.m = self.n - len(self.groups)
        # rows of the polynomial equations as a (m, T) 0/1 matrix: H = S @ (c * x^E)
        self.S = np.zeros((self.m, self.T))
        self.S[self.eq, np.arange(self.T)] = 1.0

    # --- points
    def normalize(self, x):
        """Every group scaled to unit 2-norm (groups of zero or non-finite norm are left alone)."""
        x = np.array(x, dtype=np.complex128, copy=True)
        for g in self.groups:
            s = np.sqrt(np.sum(np.abs(x[g]) ** 2))
            if s > 0 and np.isfinite(s):
                x[g] = x[g] / s
        return x

    def group_norm(self, d) -> np.float64:
        """The largest 2-norm over the groups (NaN if any entry is NaN)."""
        return np.max([np.sqrt(np.sum(np.abs(d[g]) ** 2)) for g in self.groups])

    # --- values
    def powers(self, x):
        """``P[j, p] = x_j^p`` for ``p = 0 .. max degree`` (repeated multiplication)."""
        P = np.ones((self.n, int(self.E.max()) + 1), dtype=np.complex128)
        for p in range(1, P.shape[1]):
            P[:, p] = P[:, p - 1] * x
        return P

    def evaluate(self, c, x, v, jacobian=True):
        """``H`` (n,) and, if asked, ``J`` (n, n) at ``x`` with coefficients ``c`` and patch vector ``v``."""
        P = self.powers(x)
        cols = np.arange(self.n)
        H = np.empty(self.n, dtype=np.complex128)
        H[:self.m] = self.S @ (c * np.prod(P[cols, self.E], axis=-1))      # sum_t c_t x^e_t
        for g, idx in enumerate(self.groups):
            H[self.m + g] = v[idx] @ x[idx] - 1.0
        if not jacobian:
            return H
        # d/dx_j x^e = e_j x^(e - e_j): the exponents with e_j lowered by one (clipped at 0,
        # where the factor e_j is 0 anyway), for every j at once: (n, T, n)
        lowered = np.maximum(self.E[None, :, :] - np.eye(self.n, dtype=np.int64)[:, None, :], 0)
        D = self.E.T * np.prod(P[cols, lowered], axis=-1)                  # (n, T): d x^e_t / dx_j
        J = np.zeros((self.n, self.n), dtype=np.complex128)
        J[:self.m] = self.S @ (c[:, None] * D.T)
        for g, idx in enumerate(self.groups):
            J[self.m + g, idx] = v[idx]
        return H, J

    def series_rhs(self, c0, c1, X, k):
        """``-[h^k] H(X_0 + X_1 h + ... + X_(k-1) h^(k-1), tau + h)`` for the polynomial rows, 0 for patches.

        ``c0 + c1 h`` are the coefficients along the segment (``c1 = dt delta``);
        ``X`` is (n, >= k) with the known Taylor coefficients of the path.
        """
        K = k + 1
        xs = np.zeros((self.n, K), dtype=np.complex128)
        xs[:, :k] = X[:, :k]
        table = Series(xs).powers(int(self.E.max())).c               # (n, d + 1, K): x_j(h)^p
        mono = Series.one((self.T,), K)
        for j in range(self.n):                                      # x^e = prod_j x_j(h)^e_j
            if self.E[:, j].any():
                mono = mono * Series(table[j, self.E[:, j]])         # (T, K)
        coef = np.zeros((self.T, K), dtype=np.complex128)
        coef[:, 0], coef[:, 1] = c0, c1
        values = (Series(coef) * mono).c[:, k]                       # [h^k] of every term
        rhs = np.zeros(self.n, dtype=np.complex128)
        rhs[:self.m] = -(self.S @ values)
        return rhs


# ----------------------------------------------------------------------------- linear algebra
def lu(J):
    """LU with partial pivoting, and whether every pivot is finite and non-zero."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")          # exactly singular: reported through ok
        f = sla.lu_factor(J, check_finite=False)
    d = np.diag(f[0])
    return f, bool(np.all(np.isfinite(d)) and np.all(d != 0))


def solve(f, b):
    with np.errstate(all="ignore"):
        return sla.lu_solve(f, b, check_finite=False)


# ----------------------------------------------------------------------------- predictor
def predict(X, hh, predictor="pade"):
    """The predicted point at ``tau + hh`` from the Taylor coefficients ``X`` (n, 4).

    Pade (2, 1) per coordinate ``x0 + x1 h + h^2 x2^2 / (x2 - h x3)`` where its
    pole ``x2 / x3`` is farther than ``2 h`` (``4 h^2 |x3|^2 < |x2|^2``), else
    Taylor 3 (Horner); or the plain Taylor polynomials of orders 3, 2, 1.
    """
    x0, x1, x2, x3 = X.T
    if predictor == "taylor3":
        return x0 + hh * (x1 + hh * (x2 + hh * x3))
    if predictor == "taylor2":
        return x0 + hh * (x1 + hh * x2)
    if predictor == "euler":
        return x0 + hh * x1
    taylor = x0 + hh * (x1 + hh * (x2 + hh * x3))
    use = 4.0 * hh * hh * np.abs(x3) ** 2 < np.abs(x2) ** 2
    with np.errstate(all="ignore"):
        pade = x0 + hh * x1 + hh * hh * (x2 * x2 / (x2 - hh * x3))
    return np.where(use, pade, taylor)


# ----------------------------------------------------------------------------- one path
@dataclass
class PathResult:
    """What the tracker reports for one path (see homotopy.tracker.TrackState)."""

    x: np.ndarray
    code: int
    segment: int
    tau: float
    t: complex
    accepted: int
    rejected: int
    step: float
    x_waypoints: list
    residual: float = np.inf
    condition: float = np.inf
    newton_step: float = np.inf


def track_path(system: ReferenceSystem, a, delta, x0, waypoints, options, refine_iterations=None,
               quality=None) -> PathResult:
    """Track one path of ``H(x, a + t delta) = 0`` along the segments between ``waypoints``.

    Parameters
    ----------
    system : ReferenceSystem
    a, delta : ndarray (T,)
        Coefficients ``c(t) = a + t delta``.
    x0 : ndarray (n,)
        Start point at ``waypoints[0]`` (any scaling).
    waypoints : sequence of complex (K + 1,)
    options : homotopy.tracker.TrackerOptions
    refine_iterations : int, optional
        Newton iterations at the end (``0``: the quality alone, ``None``: neither).
    quality : ndarray (T,), optional
        Coefficients for the quality report instead of ``c(t_K)``.
    """
    o = options
    sy = system
    wp = [complex(w) for w in waypoints]
    K = len(wp) - 1
    expo = EXPONENTS[o.predictor]
    coef = lambda t: a + t * delta
    x = sy.normalize(x0)
    xw = [x.copy()]
    st = dict(code=CODES["TRACKING"], segment=0, tau=0.0, accepted=0, rejected=0, h=o.initial_step,
              t0=wp[0], dt=0j)

    def result(x, **quality_report):
        t = wp[K] if st["code"] == CODES["REACHED"] else st["t0"] + st["tau"] * st["dt"]
        return PathResult(x=sy.normalize(x), code=st["code"], segment=st["segment"], tau=st["tau"], t=t,
                          accepted=st["accepted"], rejected=st["rejected"], step=st["h"],
                          x_waypoints=xw, **quality_report)

    if not np.all(np.isfinite(np.asarray(x0, dtype=np.complex128))):
        st["code"] = CODES["FAILED"]
        return result(x)

    prev_len = 0.0

    def start_segment(seg, x):
        """Skip zero-length segments; set up segment ``seg`` (False: the path reached the end)."""
        nonlocal prev_len
        while seg < K and wp[seg + 1] == wp[seg]:
            xw.append(x.copy())
            seg += 1
        st["segment"] = min(seg, K - 1)
        if seg == K:
            st["code"], st["tau"] = CODES["REACHED"], 1.0
            return False
        st["t0"], st["dt"], st["tau"] = wp[seg], wp[seg + 1] - wp[seg], 0.0
        st["c"] = coef(st["t0"])               # coefficients at the current point
        length = abs(st["dt"])
        if prev_len > 0:                       # the step is a fraction of the segment: rescale it
            st["h"] = min(o.max_step, st["h"] * prev_len / length)
        prev_len = length
        return True

    tracking = start_segment(0, x)
    if tracking:
        # init: the Jacobian at the (normalised) start point, with its orthogonal patch
        x = sy.normalize(x)
        _, J = sy.evaluate(st["c"], x, np.conj(x))
        LU, ok = lu(J)
        if not ok:
            st["code"] = CODES["FAILED"]
            return result(x)
    steps = 0
    while tracking:
        seg, tau, h = st["segment"], st["tau"], st["h"]
        t0, dt = st["t0"], st["dt"]
        # 1. Taylor coefficients of the path at (x, tau), with the LU of the previous prediction
        c0, c1 = st["c"], dt * delta
        X = np.zeros((sy.n, 4), dtype=np.complex128)
        X[:, 0] = x
        for k in (1, 2, 3):
            X[:, k] = solve(LU, sy.series_rhs(c0, c1, X, k))
        # 2. prediction (to the segment end on the last step), 3. moving orthogonal patch
        last = h >= 1.0 - tau
        hh = 1.0 - tau if last else h
        tn = wp[seg + 1] if last else t0 + (tau + hh) * dt
        xp = sy.normalize(predict(X, hh, o.predictor))
        vt = np.conj(xp)
        ct = coef(tn)
        # 4. one LU at the prediction: Newton correction d1 and chord correction d2
        H, J = sy.evaluate(ct, xp, vt)
        LUt, lu_ok = lu(J)
        d1 = -solve(LUt, H)
        r1 = sy.group_norm(d1)
        xq = xp + d1
        d2 = -solve(LUt, sy.evaluate(ct, xq, vt, jacobian=False))
        r2 = sy.group_norm(d2)
        ok = (lu_ok and np.isfinite(r1) and r1 <= o.max_correction and np.isfinite(r2)
              and (r2 <= o.max_contraction * r1 or r2 <= o.newton_tol))
        steps += 1
        # 5. step control
        if ok:
            x, LU, st["c"] = xq + d2, LUt, ct
            st["tau"] = tau = 1.0 if last else tau + hh
            st["accepted"] += 1
            ideal = o.safety * (o.target_correction / max(r1, 1e-300)) ** expo
            h = min(h, hh * ideal) if last else hh * min(max(ideal, o.min_shrink), o.growth)
            st["h"] = min(h, o.max_step)
            if tau >= 1.0:
                xw.append(x.copy())
                tracking = start_segment(seg + 1, x)
                if not tracking:
                    break
        else:
            st["rejected"] += 1
            with np.errstate(divide="ignore"):
                fac = o.safety * (o.target_correction / r1) ** expo if np.isfinite(r1) else o.shrink
            st["h"] = hh * min(max(fac, o.min_shrink), o.shrink)
            if st["h"] < o.min_step:
                st["code"] = CODES["MIN_STEP_SIZE"]
                return result(x)
        if steps >= o.max_steps:
            st["code"] = CODES["MAX_STEPS"]
            return result(x)

    if st["code"] != CODES["REACHED"] or refine_iterations is None:
        return result(x)
    # 6. Newton refinement at t_K (a fresh Jacobian each, at most refine_iterations), then the
    # quality report.  The iteration stops once a correction is at rounding level (REFINE_TOL)
    # or, from the second on, shrinks by less than 4x (no longer quadratic: the rounding floor,
    # or a multiple root).
    c_end = coef(wp[K])
    newton = np.inf
    for it in range(1, refine_iterations + 1):
        xp = sy.normalize(x)
        H, J = sy.evaluate(c_end, xp, np.conj(xp))
        f, lu_ok = lu(J)
        d = -solve(f, H)
        r = sy.group_norm(d)
        if not (lu_ok and np.isfinite(r)):
            x, newton = xp, np.inf
            break
        x, previous, newton = xp + d, newton, r
        if r <= REFINE_TOL or (it >= 2 and r > 0.25 * previous):
            break
    x, residual, condition = quality_report(sy, c_end if quality is None else quality, x)
    return result(x, residual=residual, condition=condition,
                  newton_step=newton if refine_iterations > 0 else 0.0)


def quality_report(system: ReferenceSystem, c, x):
    """The unit-norm ``x``, and there the residual ``max |H_k|`` (polynomial rows) and the
    Frobenius condition number ``||J||_F ||J^-1||_F`` with the patch rows ``conj(x)``."""
    xp = system.normalize(x)
    H, J = system.evaluate(c, xp, np.conj(xp))
    residual = float(np.max(np.abs(H[:system.m])))
    f, ok = lu(J)
    inv = solve(f, np.eye(system.n))
    condition = float(np.linalg.norm(J) * np.linalg.norm(inv)) if ok else np.inf
    return (xp, residual if np.isfinite(residual) else np.inf,
            condition if np.isfinite(condition) else np.inf)


# ----------------------------------------------------------------------------- batches
def track_batch(homotopy, X0, waypoints, options, refine_iterations=None, quality=None, paths=None):
    """:func:`track_path` over instances x paths of a StraightLineHomotopy.

    Parameters
    ----------
    homotopy : StraightLineHomotopy
    X0 : ndarray (N, P, n)
    waypoints : sequence of complex (K + 1,), shared by all paths
    options : TrackerOptions
    refine_iterations, quality
        As in :func:`track_path` (``quality`` of shape (N or 1, T)).
    paths : iterable of (i, p), optional
        Only these paths (default: all).

    Returns
    -------
    dict of (i, p) -> PathResult
    """
    h = homotopy
    s = h.structure
    system = ReferenceSystem(s.exponents, s.equation, s.groups)
    N, P, _ = X0.shape
    row = lambda arr, i: arr[0] if len(arr) == 1 else arr[i]
    out = {}
    for i, p in (paths if paths is not None else [(i, p) for i in range(N) for p in range(P)]):
        out[i, p] = track_path(system, row(h.a, i), row(h.delta, i), X0[i, p], waypoints, options,
                               refine_iterations, None if quality is None else row(quality, i))
    return out
