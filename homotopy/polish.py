"""Newton refinement of approximate roots, in double precision and in mpmath.

The systems refined here are the square affine systems the solver works
with: a polynomial system ``F`` (a :class:`~homotopy.system.PolynomialSystem`
with ``n - m`` equations in ``n`` variables) stacked with ``m`` linear patch
rows,

``G(x) = [F(x);  A x - 1]``,

where ``A`` is the ``(m, n)`` complex patch matrix (absent when ``F`` is
square by itself) and the term coefficients of ``F`` are given explicitly
(``system.coefficients(p)``; they are taken as the exact binary rationals
their doubles represent).

Two refiners:

* :func:`refine` -- a few Newton steps in complex128, batched over any number
  of points (and instances): one numpy call per operation, no Python loop
  over points.  The solver calls it on every endpoint; it returns the refined
  points, their residuals and the Jacobian condition numbers.
* :func:`polish` -- Newton's method in mpmath to a requested number of
  correct digits.  The working precision belongs to the call: it is set in
  a private ``mpmath.MPContext`` (see :func:`_mp_context`), never in the
  global ``mpmath.mp``, so calls from several threads do not disturb each
  other or the caller's precision.  The iterates are mpmath numbers rounded
  to the working precision; ``G`` (and
  ``J`` when needed) is evaluated *exactly* at them with Python integers
  (an mpmath number is a binary rational), so residuals carry no rounding
  error.  Each step solves ``J dx = -G`` by iterative refinement
  preconditioned with the double-precision inverse of ``J``; the exact
  Jacobian enters only when the double-precision solve is not accurate
  enough for the step at hand.  A step is therefore a Newton step to the
  working tolerance at the price of a few dot products, and convergence is
  quadratic.

Conventions
-----------
Residuals and step norms are max-norms ``||v||_inf = max_i |v_i|``.  "Correct
digits" are relative to ``max(1, ||x||_inf)``: ``polish(..., digits=d)``
succeeds when the last Newton step is at most ``10**-d * max(1, ||x||_inf)``
and the steps contracted quadratically.

References
----------
S. Smale, "Newton's method estimates from data at one point", in *The Merging
of Disciplines: New Directions in Pure, Applied and Computational
Mathematics*, Springer, 1986, 185-196.
L. Blum, F. Cucker, M. Shub and S. Smale, *Complexity and Real Computation*,
Springer, 1998, Ch. 8 (Newton's method, approximate zeros).
D.J. Bates, J.D. Hauenstein, A.J. Sommese and C.W. Wampler, "Adaptive
multiprecision path tracking", SIAM J. Numer. Anal. 46 (2008) (precision
needed by a Newton step).
"""

from __future__ import annotations

import math
import queue
from contextlib import contextmanager
from dataclasses import dataclass
from typing import NamedTuple

import mpmath
import numpy as np
from mpmath.libmp import finf, fnan, fninf, from_float

from .system import PolynomialSystem

__all__ = ["Refinement", "PolishResult", "refine", "polish"]

#: unit roundoff of complex128 arithmetic
_EPS = 2.0 ** -53


# ----------------------------------------------------------------------------- input checks
def _check_system(system, coefficients, patches, *, instance_axes=False):
    """Validated term coefficients and patch matrix of ``G = [F; A x - 1]``.

    Returns ``coef`` of shape (T,) (or (N, T) when ``instance_axes``) and ``A``
    of shape (m, n) (or (N, m, n)); ``m`` may be 0.
    """
    if not isinstance(system, PolynomialSystem):
        raise ValueError(f"system: expected a PolynomialSystem, got {type(system).__name__}")
    n, T = system.n_variables, len(system.term_coefficients)
    if coefficients is None:
        if system.n_parameters:
            raise ValueError("coefficients: required for a system with parameters "
                             "(pass system.coefficients(p))")
        coef = system.term_coefficients.copy()
    else:
        coef = np.asarray(coefficients, dtype=np.complex128)
        ok_ndim = coef.ndim in ((1, 2) if instance_axes else (1,))
        if not ok_ndim or coef.shape[-1] != T:
            want = f"({T},) or (N, {T})" if instance_axes else f"({T},)"
            raise ValueError(f"coefficients: expected shape {want}, got {coef.shape}")
        if not np.isfinite(coef).all():
            raise ValueError("coefficients: must be finite")
    if patches is None:
        A = np.zeros((0, n), dtype=np.complex128)
    else:
        A = np.asarray(patches, dtype=np.complex128)
        if A.ndim == 1:
            A = A[None, :]
        ok_ndim = A.ndim in ((2, 3) if instance_axes else (2,))
        if not ok_ndim or A.shape[-1] != n:
            raise ValueError(f"patches: expected shape (m, {n}), got {A.shape}")
        if not np.isfinite(A).all():
            raise ValueError("patches: must be finite")
    m = A.shape[-2]
    if system.n_equations + m != n:
        raise ValueError(f"patches: need {n - system.n_equations} patch rows for "
                         f"{system.n_equations} equations in {n} variables, got {m}")
    return coef, A


# ----------------------------------------------------------------------------- mpmath contexts
# mpmath's module-level functions and ``mpmath.mpf``/``mpmath.mpc`` work in the one
# global context ``mpmath.mp``; ``mpmath.workdps`` changes its precision for everyone
# (other threads included) while it is active.  Here every computation runs in a
# private context, taken from a pool (creating one costs about 2 ms) for the duration
# of a call and returned afterwards; the numbers handed back to the caller are
# re-wrapped, bit for bit, as numbers of the global context, so nothing that leaves
# this module refers to a pooled context whose precision a later call changes.
_CONTEXTS = queue.SimpleQueue()         # idle private contexts (thread-safe, unbounded)


@contextmanager
def _mp_context(dps: int):
    """A private ``mpmath.MPContext`` at ``dps`` decimal digits, for one caller at a time.

    The context is exclusive to the ``with`` block (taken from the pool or
    created, and put back on exit), so concurrent callers never share one.
    ``ctx.dps = dps`` gives the same binary precision as ``mpmath.workdps(dps)``.
    """
    try:
        ctx = _CONTEXTS.get_nowait()
    except queue.Empty:
        ctx = mpmath.MPContext()
    try:
        ctx.dps = dps
        yield ctx
    finally:
        _CONTEXTS.put(ctx)


def _is_mp(v) -> bool:
    """An mpmath real or complex number of any context (the global one or a private one)."""
    return hasattr(v, "_mpf_") or hasattr(v, "_mpc_")


def _mp_parts(v):
    """The exact raw ``(re, im)`` mpf tuples of an mpmath number (any context) or a Python number."""
    if hasattr(v, "_mpc_"):
        return v._mpc_
    if hasattr(v, "_mpf_"):
        return v._mpf_, from_float(0.0)
    z = complex(v)
    return from_float(z.real), from_float(z.imag)


_NON_FINITE = (finf, fninf, fnan)


def _mp_isfinite(v) -> bool:
    """Finite real and imaginary part (exact, independent of any precision)."""
    return not any(t in _NON_FINITE for t in _mp_parts(v))


def _to_global(v):
    """``v`` (an mpc of any context) as a ``mpmath.mpc`` of the global context, bit for bit."""
    return mpmath.mp.make_mpc(_mp_parts(v))


def _as_points(x, n):
    """Points as (list of lists of exact numbers, complex128 array (B, n), single)."""
    if isinstance(x, PolishResult):
        x = x.x
    if isinstance(x, (list, tuple)) and len(x) and (
            _is_mp(x[0]) or (isinstance(x[0], (list, tuple)) and len(x[0]) and _is_mp(x[0][0]))):
        rows = [list(x)] if _is_mp(x[0]) else [list(r) for r in x]
        for r in rows:
            if len(r) != n:
                raise ValueError(f"x: each point needs {n} coordinates, got {len(r)}")
        xc = np.array([[complex(v) for v in r] for r in rows], dtype=np.complex128)
        return rows, xc, _is_mp(x[0])
    xa = np.asarray(x, dtype=np.complex128)
    if xa.ndim not in (1, 2) or xa.shape[-1] != n:
        raise ValueError(f"x: expected shape ({n},) or (B, {n}), got {xa.shape}")
    single = xa.ndim == 1
    xa = np.atleast_2d(xa)
    return [list(r) for r in xa], xa, single


# ----------------------------------------------------------------------------- complex128
class _Evaluator:
    """``G(x)`` and its Jacobian in complex128, batched over points (and instances)."""

    def __init__(self, system: PolynomialSystem, coef, A):
        self.compiled = c = system.compiled()
        self.m = system.n_equations
        self.n = system.n_variables
        self.K = np.concatenate([c.value_matrix(coef), c.jacobian_matrix(coef)], axis=-1)
        self.A = A

    def __call__(self, x):
        """Values (..., n) and Jacobians (..., n, n) at ``x`` of shape (..., n), ndim >= 2."""
        m, n = self.m, self.n
        V = self.compiled.monomials(x)
        Y = V @ self.K if self.K.ndim == 2 else np.matmul(V, self.K)
        lead = x.shape[:-1]
        G = np.empty(lead + (n,), dtype=np.complex128)
        J = np.empty(lead + (n, n), dtype=np.complex128)
        G[..., :m] = Y[..., :m]
        J[..., :m, :] = Y[..., m:].reshape(lead + (m, n))
        if m < n:
            G[..., m:] = np.matmul(x, np.swapaxes(self.A, -1, -2)) - 1.0
            J[..., m:, :] = self.A[..., None, :, :] if self.A.ndim == 3 else self.A
        return G, J


def _max_norm(v):
    with np.errstate(invalid="ignore"):
        r = np.abs(v).max(axis=-1) if v.shape[-1] else np.zeros(v.shape[:-1])
    return np.where(np.isfinite(r), r, np.inf)


def _newton_steps(J, G):
    """Batched solutions of ``J dx = -G``; NaN rows where J or G is not finite."""
    ok = np.isfinite(J).all(axis=(-1, -2)) & np.isfinite(G).all(axis=-1)
    n = J.shape[-1]
    Js = np.where(ok[..., None, None], J, np.eye(n))
    b = np.where(ok[..., None], -G, 0.0)[..., None]
    try:
        dx = np.linalg.solve(Js, b)[..., 0]
    except np.linalg.LinAlgError:      # some Jacobian is exactly singular: least squares
        dx = np.matmul(np.linalg.pinv(Js), b)[..., 0]
    dx[~ok] = np.nan
    return dx


def _condition(J):
    """2-norm condition numbers of a batch of square matrices (inf when singular)."""
    ok = np.isfinite(J).all(axis=(-1, -2))
    n = J.shape[-1]
    if n == 0:
        return np.ones(J.shape[:-2])
    Js = np.where(ok[..., None, None], J, np.eye(n))
    s = np.linalg.svd(Js, compute_uv=False)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = s[..., 0] / s[..., -1]
    return np.where(ok & np.isfinite(c), c, np.inf)


class Refinement(NamedTuple):
    """Output of :func:`refine`.

    Attributes
    ----------
    x : ndarray of complex, shape (..., n)
        Refined points.
    residual : ndarray of float, shape (...)
        ``||G(x)||_inf`` at the refined points.
    condition : ndarray of float, shape (...)
        2-norm condition number of the Jacobian of ``G`` there (inf if singular).
    """

    x: np.ndarray
    residual: np.ndarray
    condition: np.ndarray


def refine(system: PolynomialSystem, x, *, coefficients=None, patches=None,
           iterations: int = 3) -> Refinement:
    """A few batched Newton steps in double precision.

    Parameters
    ----------
    system : PolynomialSystem
        ``F``, with ``n_equations = n - m``.
    x : array_like of complex, shape (n,), (B, n) or (N, B, n)
        Points; a leading instance axis ``N`` pairs with per-instance
        ``coefficients`` (N, T) and ``patches`` (N, m, n).
    coefficients : array_like of complex, shape (T,) or (N, T), optional
        Term coefficients of ``F``; default ``system.coefficients()``.
    patches : array_like of complex, shape (m, n) or (N, m, n), optional
        Patch rows ``A`` (equations ``A x = 1``); omit when ``F`` is square.
    iterations : int, default 3
        Number of Newton steps.  A step is kept only where it lowers the
        residual, so points already at rounding level are not disturbed.

    Returns
    -------
    Refinement
        Named tuple ``(x, residual, condition)``; see :class:`Refinement`.

    Examples
    --------
    >>> import numpy as np
    >>> from homotopy import PolynomialSystem
    >>> from homotopy.polish import refine
    >>> f = PolynomialSystem([[[2], [0]]], [[1, -2]])          # x^2 - 2
    >>> r = refine(f, np.array([[1.4], [-1.42]]))
    >>> eps = np.finfo(float).eps         # residual: rounding of x^2 - 2, terms of size 2
    >>> np.allclose(r.x[:, 0], [np.sqrt(2), -np.sqrt(2)]), bool((r.residual <= 8 * eps * 4).all())
    (True, True)
    >>> np.round(r.condition, 6)
    array([1., 1.])
    """
    coef, A = _check_system(system, coefficients, patches, instance_axes=True)
    if int(iterations) != iterations or iterations < 0:
        raise ValueError(f"iterations: expected a non-negative integer, got {iterations!r}")
    n = system.n_variables
    xa = np.array(x, dtype=np.complex128)
    if xa.ndim < 1 or xa.shape[-1] != n:
        raise ValueError(f"x: expected shape (..., {n}), got {xa.shape}")
    single = xa.ndim == 1
    if single:
        xa = xa[None]
    if coef.ndim == 2 or A.ndim == 3:
        N = coef.shape[0] if coef.ndim == 2 else A.shape[0]
        if xa.ndim != 3 or xa.shape[0] != N:
            raise ValueError(f"x: per-instance coefficients/patches need shape ({N}, B, {n}), "
                             f"got {xa.shape}")
        if A.ndim == 2:
            A = np.broadcast_to(A, (N,) + A.shape)
    ev = _Evaluator(system, coef, A)
    G, J = ev(xa)
    res = _max_norm(G)
    for _ in range(int(iterations)):
        xn = xa + _newton_steps(J, G)
        fin = np.isfinite(xn).all(axis=-1)
        xn[~fin] = xa[~fin]
        Gn, Jn = ev(xn)
        rn = _max_norm(Gn)
        better = fin & (rn < res)
        if not better.any():
            break
        xa[better] = xn[better]
        G[better] = Gn[better]
        J[better] = Jn[better]
        res[better] = rn[better]
    cond = _condition(J)
    if single:
        return Refinement(xa[0], res[0], cond[0])
    return Refinement(xa, res, cond)


# ----------------------------------------------------------------------------- exact dyadic
# A Gaussian dyadic vector or matrix is a triple ``(re, im, s)`` of numpy object
# arrays of Python ints and a shift ``s >= 0``: its value is ``(re + i im) / 2**s``.
# Doubles and mpmath numbers are dyadic rationals, so polynomials in them are
# evaluated exactly this way.

def _dyadic_from_floats(a):
    """Exact ``(ints, s)`` with ``a == ints / 2**s`` for a finite float64 array."""
    a = np.asarray(a, dtype=np.float64)
    m, e = np.frexp(a)
    M = np.ldexp(m, 53).astype(np.int64)                  # exact, |M| < 2**53
    ex = e.astype(np.int64) - 53
    nz = M != 0
    low = np.where(nz, M & -M, 1)                          # strip trailing zero bits
    tz = np.frexp(low.astype(np.float64))[1].astype(np.int64) - 1
    M = M >> tz
    ex = ex + tz
    s = max(0, int(-ex[nz].min())) if nz.any() else 0
    sh = np.where(nz, ex + s, 0)
    return M.astype(object) << sh.astype(object), s


def _gaussian_from_complex(z):
    """Exact Gaussian dyadic ``(re, im, s)`` of a finite complex128 array."""
    z = np.asarray(z, dtype=np.complex128)
    both, s = _dyadic_from_floats(np.concatenate([z.real.ravel(), z.imag.ravel()]))
    k = z.size
    return both[:k].reshape(z.shape), both[k:].reshape(z.shape), s


def _gaussian_from_mp(x):
    """Exact Gaussian dyadic ``(re, im, s)`` of a sequence of finite mpmath (or Python) numbers."""
    parts = []
    for v in x:
        parts.extend(_mp_parts(v))
    exps = [e for sign, man, e, bc in parts if man]
    s = max(0, -min(exps)) if exps else 0
    ints = [(-man if sign else man) << (e + s) if man else 0 for sign, man, e, bc in parts]
    arr = np.empty(len(ints), dtype=object)
    arr[:] = ints
    return arr[0::2], arr[1::2], s


def _gaussian_to_mp(ctx, re, im, s):
    """List of ``ctx.mpc`` (rounded to the precision of ``ctx``) from a Gaussian dyadic vector."""
    mpf = ctx.mpf
    return [ctx.mpc(mpf((int(a), -s)), mpf((int(b), -s))) for a, b in zip(re, im)]


def _gaussian_to_complex(re, im, s):
    """complex128 rounding of a Gaussian dyadic array (int / int is correctly rounded)."""
    d = 1 << s
    out = np.empty(re.shape, dtype=np.complex128)
    flat = out.reshape(-1)
    for i, (a, b) in enumerate(zip(re.reshape(-1), im.reshape(-1))):
        try:
            flat[i] = complex(int(a) / d, int(b) / d)
        except OverflowError:
            flat[i] = complex(np.inf, np.inf)
    return out


def _shift(v, k):
    return v if k == 0 else v << k


def _gaussian_matmul(A, B):
    """Exact product of Gaussian dyadic arrays (object matmul)."""
    ar, ai, sa = A
    br, bi, sb = B
    return ar @ br - ai @ bi, ar @ bi + ai @ br, sa + sb


def _gaussian_sub(A, B):
    """Exact ``A - B`` of Gaussian dyadic arrays."""
    ar, ai, sa = A
    br, bi, sb = B
    s = max(sa, sb)
    return (_shift(ar, s - sa) - _shift(br, s - sb), _shift(ai, s - sa) - _shift(bi, s - sb), s)


def _squared_norm(re, im):
    """Exact ``sum |v|^2`` (a Python int) of a Gaussian integer array."""
    return int((re * re + im * im).sum()) if re.size else 0


class _Scatter:
    """``out[dest[i]] += vals[i]`` for object arrays, by a precomputed sort."""

    def __init__(self, dest, size):
        dest = np.asarray(dest, dtype=np.int64)
        self.order = np.argsort(dest, kind="stable")
        self.unique, self.start = np.unique(dest[self.order], return_index=True)
        self.size = size

    def __call__(self, vals):
        out = np.zeros(self.size, dtype=object)
        if len(self.order):
            out[self.unique] = np.add.reduceat(vals[self.order], self.start)
        return out


class _ExactEvaluator:
    """``G = [F; A x - 1]`` and its Jacobian evaluated exactly at dyadic points.

    Term coefficients and patch entries are the binary rationals of their
    doubles; monomials are built along the system's monomial tree with
    Python integers, so the values are exact (no rounding at all).
    ``values`` and ``jacobian`` return Gaussian dyadic triples.
    """

    def __init__(self, system: PolynomialSystem, coef, A):
        c = system.compiled()
        self.n = n = system.n_variables
        self.m = m = system.n_equations
        self.levels = c.levels
        self.n_monomials = c.n_monomials
        deg = c.basis.sum(axis=1)
        self.degree = D = int(deg.max()) if len(deg) else 0
        self.pad = D - deg                          # align every monomial to degree D
        cr, ci, self.sc = _gaussian_from_complex(np.asarray(coef))
        self.real_coefficients = not np.any(np.asarray(coef).imag)
        self.term_monomial = c.term_monomial
        self.cr, self.ci = cr, ci
        self.value_scatter = _Scatter(c.term_equation, m)
        fac = c.jac_factor.astype(np.int64).astype(object)
        self.jac_monomial = c.jac_monomial
        self.jcr, self.jci = cr[c.jac_term] * fac, ci[c.jac_term] * fac
        self.jac_scatter = _Scatter(c.jac_column, m * n)
        A = np.asarray(A, dtype=np.complex128).reshape(-1, n)
        self.ar, self.ai, self.sa = _gaussian_from_complex(A)
        self.real_patches = not np.any(A.imag)

    def monomials(self, X):
        """All basis monomials at ``X``, every one scaled to ``2**(D * sx)`` (D = degree)."""
        xr, xi, sx = X
        Vr = np.empty(self.n_monomials, dtype=object)
        Vi = np.empty(self.n_monomials, dtype=object)
        Vr[0], Vi[0] = 1, 0
        for idx, par, var in self.levels:
            pr, pi, qr, qi = Vr[par], Vi[par], xr[var], xi[var]
            Vr[idx] = pr * qr - pi * qi
            Vi[idx] = pr * qi + pi * qr
        if sx and self.degree:
            sh = (self.pad * sx).astype(object)
            Vr, Vi = Vr << sh, Vi << sh
        return Vr, Vi, self.degree * sx

    def values(self, X, V=None):
        xr, xi, sx = X
        Vr, Vi, sv = self.monomials(X) if V is None else V
        mr, mi = Vr[self.term_monomial], Vi[self.term_monomial]
        if self.real_coefficients:
            tr, ti = self.cr * mr, self.cr * mi
        else:
            tr, ti = self.cr * mr - self.ci * mi, self.cr * mi + self.ci * mr
        Fr, Fi, sf = self.value_scatter(tr), self.value_scatter(ti), self.sc + sv
        if self.m == self.n:
            return Fr, Fi, sf
        Pr, Pi, sp = _gaussian_matmul((self.ar, self.ai, self.sa), X)
        Pr = Pr - (1 << sp)
        s = max(sf, sp)
        return (np.concatenate([_shift(Fr, s - sf), _shift(Pr, s - sp)]),
                np.concatenate([_shift(Fi, s - sf), _shift(Pi, s - sp)]), s)

    def jacobian(self, X, V=None):
        Vr, Vi, sv = self.monomials(X) if V is None else V
        mr, mi = Vr[self.jac_monomial], Vi[self.jac_monomial]
        if self.real_coefficients:
            tr, ti = self.jcr * mr, self.jcr * mi
        else:
            tr, ti = self.jcr * mr - self.jci * mi, self.jcr * mi + self.jci * mr
        m, n = self.m, self.n
        Jr = self.jac_scatter(tr).reshape(m, n)
        Ji = self.jac_scatter(ti).reshape(m, n)
        sf = self.sc + sv
        if m == n:
            return Jr, Ji, sf
        s = max(sf, self.sa)
        return (np.concatenate([_shift(Jr, s - sf), _shift(self.ar, s - self.sa)]),
                np.concatenate([_shift(Ji, s - sf), _shift(self.ai, s - self.sa)]), s)


def _mp_norm(ctx, v):
    return max((abs(t) for t in v), default=ctx.mpf(0))


@dataclass
class PolishResult:
    """Output of :func:`polish`, one entry per point.

    Attributes
    ----------
    x : list of tuple of mpmath.mpc
        Refined points at the working precision (``x[b][j]``), numbers of
        the global context ``mpmath.mp`` (arithmetic on them follows the
        caller's precision, as for any ``mpmath.mpc``).
    x_complex : ndarray of complex, shape (B, n)
        The same rounded to complex128.
    residual : ndarray of float, shape (B,)
        ``||G(x)||_inf`` at the refined points, evaluated in mpmath.
    error_estimate : ndarray of float, shape (B,)
        Max-norm of the last Newton step.  Once Newton converges
        quadratically this bounds the error of the point *before* that
        step; the returned point is more accurate still.
    iterations : ndarray of int, shape (B,)
        Newton steps taken.
    converged : ndarray of bool, shape (B,)
        The last step was below ``10**-digits * max(1, ||x||_inf)`` and the
        steps contracted quadratically (the last step at most 1/100 of the
        one before, or at the rounding level of the working precision).
        Singular roots (linear convergence), non-roots and points where
        the Jacobian is singular report False.
    digits : int
        Requested correct digits.
    precision : ndarray of int, shape (B,)
        Working precision (decimal digits) used for each point.
    """

    x: list
    x_complex: np.ndarray
    residual: np.ndarray
    error_estimate: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray
    digits: int
    precision: np.ndarray

    @property
    def n_points(self) -> int:
        return len(self.x)

    @property
    def n_converged(self) -> int:
        return int(np.count_nonzero(self.converged))

    @property
    def all_converged(self) -> bool:
        return bool(np.all(self.converged))

    def __repr__(self) -> str:
        fin = self.residual[np.isfinite(self.residual)]
        r = f", max residual {fin.max():.1e}" if fin.size else ""
        return (f"PolishResult({self.n_points} points, {self.n_converged} converged to "
                f"{self.digits} digits{r})")


def polish(system: PolynomialSystem, x, *, coefficients=None, patches=None,
           digits: int = 30, max_iterations: int = 30) -> PolishResult:
    """Newton refinement in mpmath to a requested number of correct digits.

    Parameters
    ----------
    system : PolynomialSystem
        ``F``, with ``n_equations = n - m``.
    x : array_like of complex, shape (n,) or (B, n); or list of mpmath vectors; or PolishResult
        Starting points.  mpmath inputs (e.g. the ``x`` of an earlier
        :class:`PolishResult`) are used at their full precision.
    coefficients : array_like of complex, shape (T,), optional
        Term coefficients of ``F``; default ``system.coefficients()``.
    patches : array_like of complex, shape (m, n), optional
        Patch rows ``A`` (equations ``A x = 1``); omit when ``F`` is square.
    digits : int, default 30
        Correct digits wanted, relative to ``max(1, ||x||_inf)``.
    max_iterations : int, default 30
        Newton steps allowed per point.

    Returns
    -------
    PolishResult
        Always batched (``B = 1`` for a single point).  Points that do not
        converge (not near a root, singular root, singular Jacobian) are
        reported with ``converged=False``; nothing raises for them.

    Notes
    -----
    The working precision is ``digits + 10 + log10(cond J)`` decimal digits
    (``cond J`` at the starting point, the extra capped at 40), set in a
    private mpmath context for each point's iteration: the global
    ``mpmath.mp`` is neither read nor changed, so concurrent calls from
    several threads are independent (and give the results of serial calls,
    bit for bit).  ``G`` is evaluated
    exactly at the iterate.  ``J dx = -G`` is solved by iterative refinement
    with the double-precision inverse ``Y`` of ``J`` as preconditioner: the
    first guess ``dx = -Y G`` is accurate to about ``cond(J) * 2^-53``
    relative to ``||dx||``; only when that is not below the tolerance is
    ``J`` evaluated exactly and the exact residual ``-G - J dx`` corrected
    (mpmath's ``lu_solve`` takes over if the correction does not contract, or
    if ``J`` is numerically singular in double precision).

    Examples
    --------
    >>> import mpmath
    >>> from homotopy import PolynomialSystem
    >>> from homotopy.polish import polish
    >>> f = PolynomialSystem([[[2], [0]]], [[1, -2]])          # x^2 - 2
    >>> r = polish(f, [1.41421356], digits=50)
    >>> bool(r.converged[0]), int(r.iterations[0])
    (True, 4)
    >>> with mpmath.workdps(60):
    ...     bool(abs(r.x[0][0] - mpmath.sqrt(2)) < mpmath.mpf(10) ** -50)
    True
    >>> polish(f, [0.0]).converged                             # J singular at 0
    array([False])
    """
    coef, A = _check_system(system, coefficients, patches)
    if int(digits) != digits or digits < 1:
        raise ValueError(f"digits: expected a positive integer, got {digits!r}")
    if int(max_iterations) != max_iterations or max_iterations < 1:
        raise ValueError(f"max_iterations: expected a positive integer, got {max_iterations!r}")
    digits, max_iterations = int(digits), int(max_iterations)
    n = system.n_variables
    rows, xc, _ = _as_points(x, n)
    B = len(rows)
    ev = _Evaluator(system, coef, A)
    ex = _ExactEvaluator(system, coef, A)
    with np.errstate(all="ignore"):
        cond0 = _condition(ev(np.where(np.isfinite(xc), xc, 0))[1]) if B else np.zeros(0)

    out_x, out_c = [], np.full((B, n), np.nan + 0j)
    residual = np.full(B, np.inf)
    error = np.full(B, np.inf)
    iters = np.zeros(B, dtype=np.int64)
    conv = np.zeros(B, dtype=bool)
    prec = np.zeros(B, dtype=np.int64)
    for b in range(B):
        c = cond0[b]
        guard = 10 + (int(min(max(math.ceil(math.log10(c)), 0), 40)) if np.isfinite(c) else 40)
        wp = digits + guard
        prec[b] = wp
        with _mp_context(wp) as ctx:
            xb, s, k, ok = _newton_mp(ctx, ev, ex, rows[b], digits, wp, max_iterations)
        if all(_mp_isfinite(v) for v in xb):
            Gr, Gi, sg = ex.values(_gaussian_from_mp(xb))
            residual[b] = float(np.abs(_gaussian_to_complex(Gr, Gi, sg)).max())
        out_x.append(tuple(_to_global(v) for v in xb))
        out_c[b] = [complex(v) for v in xb]
        error[b] = float(s) if s is not None and _mp_isfinite(s) else np.inf
        iters[b] = k
        conv[b] = ok
    return PolishResult(x=out_x, x_complex=out_c, residual=residual, error_estimate=error,
                        iterations=iters, converged=conv, digits=digits, precision=prec)


def _float_inverse(ev, xc):
    """Double-precision inverse of J at the complex128 point ``xc`` (n,), and cond(J)."""
    if not np.isfinite(xc).all():
        return None, np.inf
    J = ev(xc[None])[1][0]
    cond = _condition(J[None])[0]
    if not np.isfinite(cond) or cond * _EPS > 0.25:
        return None, cond
    return np.linalg.inv(J), cond


def _newton_mp(ctx, ev, ex, x0, digits, wp, max_iterations):
    """Newton's method in the mpmath context ``ctx`` (precision ``wp`` digits) for one point.

    ``G`` (and, when needed, ``J``) are evaluated exactly at the mpmath
    iterate; the update ``x + dx`` is rounded to the working precision.
    Returns ``(x, last_step_norm, iterations, converged)`` (``ctx`` numbers).
    """
    mpf = ctx.mpf
    x = [ctx.mpc(v) for v in x0]
    if not all(_mp_isfinite(v) for v in x):
        return x, None, 0, False
    ten = mpf(10)
    scale = max(mpf(1), _mp_norm(ctx, x))
    tol = ten ** (-digits) * scale
    Y, cond, last = None, np.inf, None
    steps = []
    for k in range(1, max_iterations + 1):
        X = _gaussian_from_mp(x)
        V = ex.monomials(X)
        G = ex.values(X, V)
        xc = np.array([complex(v) for v in x])
        if Y is None or last is None or last > 1e-10 * scale:
            Y, cond = _float_inverse(ev, xc)
        if Y is None:                                   # J numerically singular in double
            dx = _lu_step(ctx, ex.jacobian(X, V), G)
        else:
            dxc = -(Y @ _gaussian_to_complex(*G))
            if not np.isfinite(dxc).all():
                dx = None
            elif np.abs(dxc).max() * cond * 8 * _EPS > tol * mpf("1e-3"):
                # the double-precision solve is not accurate enough: refine with exact J
                dx = _refine_step(ctx, ex.jacobian(X, V), Y, G, dxc, tol)
            else:
                dx = [ctx.mpc(v) for v in dxc]
        if dx is None:
            return x, (steps[-1] if steps else None), k, False
        s = _mp_norm(ctx, dx)
        if not _mp_isfinite(s):
            return x, (steps[-1] if steps else None), k, False
        x = [a + d for a, d in zip(x, dx)]
        steps.append(s)
        last = s
        floor = ten ** (-wp) * scale * 100 * (cond if np.isfinite(cond) else 1e16)
        if s <= tol and (s <= floor or (k >= 2 and s <= steps[-2] / 100)):
            return x, s, k, True
        scale = max(mpf(1), _mp_norm(ctx, x))
        tol = ten ** (-digits) * scale
    return x, steps[-1], max_iterations, False


def _lu_step(ctx, J, G):
    """``dx = -J^{-1} G`` by ``ctx.lu_solve`` (None if J is singular)."""
    Jr, Ji, sj = J
    Gr, Gi, sg = G
    n = len(Gr)
    Jm = ctx.matrix(n, n)
    for i in range(n):
        Jm[i, :] = ctx.matrix([_gaussian_to_mp(ctx, Jr[i], Ji[i], sj)])
    negG = ctx.matrix([-v for v in _gaussian_to_mp(ctx, Gr, Gi, sg)])
    try:
        dx = ctx.lu_solve(Jm, negG)
    except ZeroDivisionError:
        return None
    return [dx[i] for i in range(n)]


def _refine_step(ctx, J, Y, G, dxc, tol):
    """Iterative refinement of ``J dx = -G`` (exact residuals, approximate inverse ``Y``)."""
    dx = [ctx.mpc(v) for v in dxc]
    last = None
    for _ in range(12):
        Jdx = _gaussian_matmul(J, _gaussian_from_mp(dx))
        Rr, Ri, sr = _gaussian_sub((-G[0], -G[1], G[2]), Jdx)      # -G - J dx, exact
        corr = Y @ _gaussian_to_complex(Rr, Ri, sr)
        if not np.isfinite(corr).all():
            return None
        dx = [a + ctx.mpc(v) for a, v in zip(dx, corr)]
        c = float(np.abs(corr).max())
        if c <= tol * 1e-3 or c <= ctx.eps * _mp_norm(ctx, dx):
            return dx
        if last is not None and c > last / 4:            # not contracting: direct solve
            return _lu_step(ctx, J, G)
        last = c
    return dx
