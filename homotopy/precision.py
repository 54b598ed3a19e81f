"""Adaptive precision: paths that double precision cannot resolve, in double-double.

Double precision (unit roundoff ``u = 2^-53``) fails a path in two ways:
the tracker cannot follow it (the step size collapses where the Newton
corrections drown in rounding error), or its end point is a root of the
rounded system but not, to the wanted accuracy, of the exact one (Wilkinson's
polynomials: the roots near 15 of ``prod_{k=1..20} (x - k)`` move by about
1e-3 when its coefficients are rounded to doubles).  Bertini's adaptive
multiprecision (AMP) tracking decides the precision step by step from three
inequalities; the compiled tracker (:func:`homotopy.tracker.track_adaptive`)
checks them at every corrector point and at the end, with ``u`` the unit
roundoff of the precision of the moment, ``Psi`` a bound on the evaluation
error of ``H`` relative to ``u`` (``max_k (D + 2 + t_k) sum |c| |x^e|`` over
the ``t_k`` terms of row ``k``, ``D`` the largest degree) and ``||J^-1||``:

* A: ``n u ||J^-1|| (||J|| + Psi) 10^sigma1 < 1``: the linear solves keep digits;
* B: ``u ||J^-1|| Psi 10^sigma2 <= newton_tol``: Newton corrections are resolved
  down to the size the step control relies on;
* C: ``u (||J^-1||_F Psi + ||x||) 10^sigma2 <= final_tol``: the end point is
  as accurate as wanted (the forward error of a Newton fixed point is about
  ``||J^-1||`` times the evaluation error, plus the rounding of the point
  itself, ``||x|| = 1``).

A and C are Bertini's criteria with the growth factor of the LU taken as
``n``; B is simplified: Bertini's B involves the Newton iterations left in a
step, while here every step makes one Newton and one chord correction and is
accepted on the chord correction, so B asks that the rounding floor of a
correction lie below the smallest correction the acceptance test relies on.

A path runs in double while A and B hold, and in double-double (``u =
2^-104``, :data:`~homotopy.tracker.DD_UNIT_ROUNDOFF`) from the first point
where one fails, or where the double step size underflows; its refinement
runs in double-double when C fails in double.  Only one switch, upwards: the
paths that need it are few and short stretches of them.  Quad-double is not
implemented; a path that fails the criteria in double-double too keeps the
result of double precision.

:func:`escalate` applies this to the output of the solve pipeline: paths that
ended without a verdict (failed, step size, step budget), singular ones, and
non-singular ones whose end point fails criterion C in double, are tracked
again from their start points with :func:`~homotopy.tracker.track_adaptive`
over waypoints that approach ``t = 0`` geometrically (``1, 0.1, ..., 10^-24,
0``: relative steps in ``t``, since a badly scaled target is reached only
for tiny ``t``), with the exact coefficients of the target in double-double
when the system has them (:attr:`PolynomialSystem.exact_coefficients`, kept
by :func:`~homotopy.parse.parse_system` and by the constructor for Python
ints, Fractions and Decimals that are not doubles), as Bertini keeps
rational coefficients exact.

References
----------
D.J. Bates, J.D. Hauenstein, A.J. Sommese and C.W. Wampler, "Adaptive
multiprecision path tracking", SIAM J. Numer. Anal. 46(2):722-746, 2008.
Y. Hida, X.S. Li and D.H. Bailey, "Algorithms for quad-double precision
floating point arithmetic", Proc. 15th IEEE Symposium on Computer Arithmetic
(ARITH-15), 2001.
J.H. Wilkinson, "The evaluation of the zeros of ill-conditioned
polynomials", Numer. Math. 1:150-166, 1959.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from .result import STATUS_CODES, PathStatus
from .simple_roots import chart_simple
from .tracker import DD_UNIT_ROUNDOFF, DEFAULT, TrackCode, TrackerOptions, coincidences, track_adaptive

__all__ = ["PrecisionOptions", "escalate", "homotopy_coefficients", "geometric_waypoints"]

_SUCCESS = STATUS_CODES[PathStatus.SUCCESS]
# a last Newton correction below this is converged whatever the accuracy bound: the
# pipeline's 1e-11 in double, scaled by the ratio of the unit roundoffs in double-double
_DD_SCALE = DD_UNIT_ROUNDOFF / 2.0 ** -53
_NEWTON_FLOOR = 1e-11
_NEWTON_FLOOR_DD = _NEWTON_FLOOR * _DD_SCALE
# the outcomes more precision may change: no verdict, or a singular end point (which may be
# an ill-conditioned simple root); every other status (at infinity, and any the pipeline adds,
# such as a time limit) is left alone
_UNRESOLVED = np.array([STATUS_CODES[s] for s in (PathStatus.SINGULAR, PathStatus.MIN_STEP_SIZE,
                                                   PathStatus.MAX_STEPS, PathStatus.FAILED)])
_NEEDED = ("x", "status", "residual", "condition", "winding", "accepted", "rejected", "start")


@dataclass(frozen=True)
class PrecisionOptions:
    """Settings of :func:`escalate`.

    Parameters
    ----------
    tracker : TrackerOptions
        Step control of the adaptive tracker. Default
        :data:`~homotopy.tracker.DEFAULT`.
    final_tol : float
        Criterion C: the largest forward error ``||J^-1||_F u Psi`` of an
        accepted end point (unit-norm coordinates). Default 1e-11.
    sigma1, sigma2 : float
        Safety digits of criteria A and B/C. Default 1 and 1.
    refine_iterations : int
        Newton iterations at the end. Default 8.
    decades : int
        Waypoints ``1, 10^-1, ..., 10^-decades, 0``. Default 24.
    residual_tol : float
        An end point is accepted when its residual is within
        ``max(residual_tol, 64 u Psi)``. Default 1e-9 (the solver's).
    duplicate_tol : float
        An accepted end point that coincides with another non-singular end
        point is a path jump: it is not accepted.  Two points coincide when
        their projective distance is below the larger of their tolerances:
        ``max(duplicate_tol, 64 accuracy)`` for a point in double,
        ``max(duplicate_tol u_dd / u, 64 accuracy)`` for one in double-double
        (so that roots too close for double precision are told apart).
        Default 1e-8.
    at_infinity_tol : float
        With ``infinity``: unfinished paths whose end point has a measure
        below this are not tracked again. Default 1e-7 (the solver's).
    check_successes : bool
        Also check the non-singular end points against criterion C (one
        compiled quality evaluation per point) and track again those that
        fail it.  Default True; :func:`~homotopy.solve.solve` passes it only
        for systems with exact coefficients, whose successes in double were
        judged with rounded coefficients (for the others the double verdict
        stands, and the check would be paid by every solve).
    threads : int or None
        Worker threads (default: every core of the process).
    """

    tracker: TrackerOptions = DEFAULT
    final_tol: float = 1e-11
    sigma1: float = 1.0
    sigma2: float = 1.0
    refine_iterations: int = 8
    decades: int = 24
    residual_tol: float = 1e-9
    duplicate_tol: float = 1e-8
    at_infinity_tol: float = 1e-7
    check_successes: bool = True
    threads: int = None

    def __post_init__(self):
        for name in ("final_tol", "residual_tol", "duplicate_tol", "at_infinity_tol"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number, got {v!r}")
        for name in ("sigma1", "sigma2"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a non-negative number, got {v!r}")
        if not (isinstance(self.decades, (int, np.integer)) and 1 <= self.decades <= 300):
            raise ValueError(f"decades must be an integer in [1, 300], got {self.decades!r}")

    def _amp(self) -> dict:
        return dict(final_tol=self.final_tol, sigma1=self.sigma1, sigma2=self.sigma2, threads=self.threads)


def geometric_waypoints(decades: int) -> np.ndarray:
    """``t = 1, 10^-1, ..., 10^-decades, 0``: straight segments with steps relative to ``|t|``."""
    return np.concatenate([[1.0], 10.0 ** -np.arange(1, decades + 1), [0.0]]).astype(np.complex128)


# double-double arithmetic on numpy arrays of real parts (Knuth's two_sum, Dekker's
# two_prod; the algorithms of the compiled core, for the coefficients only)
def _two_sum(a, b):
    s = a + b
    bb = s - a
    return s, (a - (s - bb)) + (b - bb)


def _quick_two_sum(a, b):
    s = a + b
    return s, b - (s - a)


def _split(a):
    t = 134217729.0 * a                  # 2^27 + 1
    hi = t - (t - a)
    return hi, a - hi


def _two_prod(a, b):
    p = a * b
    ah, al = _split(a)
    bh, bl = _split(b)
    return p, ((ah * bh - p) + ah * bl + al * bh) + al * bl


def _dd_add(a, b):
    s, e = _two_sum(a[0], b[0])
    t, f = _two_sum(a[1], b[1])
    s, e = _quick_two_sum(s, e + t)
    return _quick_two_sum(s, e + f)


def _dd_div(a, d):
    """A double-double divided by a double."""
    q1 = a[0] / d
    p, e = _two_prod(q1, d)
    return _quick_two_sum(q1, (((a[0] - p) - e) + a[1]) / d)


def _dd_neg(a):
    return -a[0], -a[1]


def _complex(re_, im_):
    """(hi, lo) complex arrays from double-double real and imaginary parts."""
    return re_[0] + 1j * im_[0], re_[1] + 1j * im_[1]


def homotopy_coefficients(h, target=None):
    """The coefficients ``a`` and ``delta`` of a homotopy as double-doubles, exact where known.

    ``h`` has ``c(t) = a + t delta`` with ``a`` the target's coefficients
    divided by the per-equation scale (``h.equation_scale``) and ``delta =
    gamma b - a``.  With a ``target``, ``a`` is computed from its exact
    coefficients (``target.exact_coefficients``, or its doubles, which are
    then exact), each rounded once to a double-double, and divided by the
    scale in double-double arithmetic, and ``delta = gamma b - a`` likewise
    (``gamma`` and the start coefficients ``b`` are doubles): the division by
    the equation scale is not rounded to a double, which would move the
    roots of an ill-conditioned target by ``eps`` times their condition.
    Without a target, ``a`` and ``delta`` are the homotopy's doubles (exact
    as double-doubles).

    Parameters
    ----------
    h : StraightLineHomotopy
    target : PolynomialSystem, optional
        The homotopy's target in working coordinates (``homogenize(...).system``).

    Returns
    -------
    ((a_hi, a_lo), (d_hi, d_lo)) : complex ndarrays (N or 1, T)
        The form :func:`~homotopy.tracker.track_adaptive` takes.

    Raises
    ------
    ValueError
        When ``target`` does not have the homotopy's target terms, or its
        coefficients do not round to the homotopy's.
    """
    if target is None:
        return (h.a, np.zeros_like(h.a)), (h.delta, np.zeros_like(h.delta))
    idx = h.structure.target_index
    T = len(target.term_equation)
    if T != len(idx):
        raise ValueError(f"target: {T} terms, the homotopy's target has {len(idx)}")
    c = target.term_coefficients
    if target.exact_coefficients is None:        # the doubles are the exact values
        parts = [c.real, np.zeros(T), c.imag, np.zeros(T)]
    else:
        parts = [np.empty(T) for _ in range(4)]
        for t, (re_, im_) in enumerate(target.exact_coefficients):
            for k, q in ((0, re_), (2, im_)):
                parts[k][t] = float(q)
                parts[k + 1][t] = float(q - Fraction(parts[k][t]))
    N, U = h.n_instances, h.structure.n_terms
    scale = h.equation_scale[:, target.term_equation]                   # (N, T)
    re_ = _dd_div((parts[0][None], parts[1][None]), scale)
    im_ = _dd_div((parts[2][None], parts[3][None]), scale)
    a = [np.zeros((N, U)) for _ in range(4)]                            # re hi, re lo, im hi, im lo
    if h.structure.target_unique:
        for k, v in enumerate((*re_, *im_)):
            a[k][:, idx] = v
    else:                                                               # merged terms: summed
        for t in range(T):
            u = idx[t]
            a[0][:, u], a[1][:, u] = _dd_add((a[0][:, u], a[1][:, u]), (re_[0][:, t], re_[1][:, t]))
            a[2][:, u], a[3][:, u] = _dd_add((a[2][:, u], a[3][:, u]), (im_[0][:, t], im_[1][:, t]))
    if not np.allclose(a[0] + 1j * a[2], np.broadcast_to(h.a, (N, U)), rtol=1e-12, atol=0):
        raise ValueError("target: its coefficients do not match the homotopy's target")
    # delta = gamma b - a, with gamma b exact as a sum of two exact products per part
    b = np.broadcast_to(h.b, (N, U))
    g = h.gamma[:, None]
    rr, ii = _two_prod(g.real, b.real), _two_prod(g.imag, b.imag)
    ri, ir = _two_prod(g.real, b.imag), _two_prod(g.imag, b.real)
    d_re = _dd_add(_dd_add(rr, _dd_neg(ii)), _dd_neg((a[0], a[1])))
    d_im = _dd_add(_dd_add(ri, ir), _dd_neg((a[2], a[3])))
    return _complex((a[0], a[1]), (a[2], a[3])), _complex(d_re, d_im)


def _needs_precision(h, out, options, infinity):
    """Paths that double precision did not resolve: no verdict or singular (but not ending
    near infinity), or (``options.check_successes``) non-singular with an end point that fails
    criterion C in double.

    Criterion C is checked with the homotopy's double coefficients: their rounding errors
    are within ``u Psi`` too, so the exact ones would change the verdict by a small factor.
    """
    status = out["status"]
    need = (status[..., None] == _UNRESOLVED).any(axis=-1)    # (np.isin costs more on a few paths)
    if infinity is not None and need.any():
        with np.errstate(invalid="ignore"):
            need &= ~(infinity(out["x"]) < options.at_infinity_tol)
    succ = status == _SUCCESS
    if options.check_successes and succ.any():
        q = track_adaptive(h, out["x"], (0.0, 0.0), options.tracker, active=succ,
                           track=False, refine_iterations=0, **options._amp())
        need |= succ & (q.bits > 53)        # criterion C asked for double-double
    return need


def escalate(h, out: dict, target=None, options: PrecisionOptions = PrecisionOptions(), *,
             infinity=None, chart=None) -> dict:
    """Track again, with adaptive precision, the paths double precision did not resolve.

    The paths taken are those whose status is singular, min_step_size,
    max_steps or failed (and not near infinity, with ``infinity``), and the
    successes whose end point fails AMP criterion C in double; any other
    status is left as it is.

    Parameters
    ----------
    h : StraightLineHomotopy
        The homotopy the pipeline tracked.
    out : dict
        The pipeline's arrays (:func:`~homotopy.solve.solve_homotopy`): ``x``,
        ``status``, ``residual``, ``condition``, ``winding``, ``accepted``,
        ``rejected``, ``start`` (N, P[, n]) and ``work`` (N,).
    target : PolynomialSystem, optional
        The target in working coordinates (``homogenize(system).system``); its
        exact coefficients, when it has them, are the ones evaluated in
        double-double.
    options : PrecisionOptions
    infinity : callable, optional
        ``infinity(x) -> (N, P)``, the pipeline's measure (``ws.infinity_measure``):
        unfinished paths whose end point is below ``options.at_infinity_tol``
        are left alone (diverging paths gain nothing from more precision).
    chart : WorkingSystem, optional
        The system's :class:`~homotopy.homotopy.WorkingSystem`: an end point is
        then accepted only if its relative residual in the variables' own scale
        (:meth:`~homotopy.homotopy.WorkingSystem.scaled_quality`) is within
        ``options.residual_tol`` too.  A point of a solution curve on which a
        coordinate vanishes (``x = 1e-40`` on the line ``x = 0`` of ``x (x - 1),
        x (y - 1)``) has a tiny absolute residual and error bound, but is no root
        at its own scale (relative residual 1); a root's rounded end point has a
        relative residual of a few eps times the degree.  An end point that stays in
        double precision must moreover be a simple root by the chart's own evidence
        (:func:`~homotopy.simple_roots.chart_simple`: a scale-free condition within
        :data:`~homotopy.simple_roots.SIMPLE_CONDITION`, Newton settled in the chart),
        since the unit-norm accuracy and Newton floor above pass a point near a
        multiple root of large modulus.

    Returns
    -------
    dict
        A new dict with the same keys (arrays copied where they change) and
        ``precision`` (N, P): the bits of the precision at each path's end (53
        or 106); ``x_lo`` (N, P, n): the low parts of double-double end points
        (0 elsewhere); ``accuracy`` (N, P): the forward error bound
        ``||J^-1||_F u Psi`` of re-tracked end points (NaN elsewhere);
        ``t_switch`` (N, P): where a path switched to double-double (NaN where
        none did); ``escalated`` (N, P): the paths tracked again; and
        ``precision_jumps`` (N,): re-tracked end points refused because they
        coincide with another non-singular one.

    Notes
    -----
    A re-tracked path replaces the pipeline's outcome only when its end point
    is accepted: it reached ``t = 0``, its forward error bound passes
    criterion C, the last Newton correction is within ``max(64 accuracy,
    floor)`` with the floor 1e-11 in double and 1e-11 u_dd / u in
    double-double (Newton converged: at a singular root it converges
    linearly, the refinement stops when a correction shrinks by less than
    4x, and the last one is far above both), its residual is within ``max(residual_tol, 64 u Psi)``, and it
    coincides with no other non-singular end point.  It is then non-singular
    (winding number 1); otherwise the pipeline's status stands.

    To run it in :func:`~homotopy.solve.solve`, after ``out = solve_homotopy(...)``::

        out = escalate(h, out, ws.system, options.precision, infinity=ws.infinity)

    (``options.precision`` a :class:`PrecisionOptions` field of the solver's
    options, or ``PrecisionOptions()``.)

    Examples
    --------
    >>> import numpy as np
    >>> from homotopy import PolynomialSystem
    >>> from homotopy.start import total_degree_homotopy
    >>> from homotopy.solve import solve_homotopy
    >>> c = [1]
    >>> for k in range(1, 21):                       # prod (x - k), exact ints
    ...     c = [p - k * q for p, q in zip(c + [0], [0] + c)]
    >>> f = PolynomialSystem([[[20 - j] for j in range(21)]], [c])
    >>> ws, h, X0 = total_degree_homotopy(f, np.random.default_rng(0))
    >>> out = solve_homotopy(h, X0, infinity=ws.infinity_measure)
    >>> out = escalate(h, out, ws.system, infinity=ws.infinity_measure)
    >>> x = ws.to_original(out["x"][0])[:, 0]
    >>> int((out["status"][0] == 0).sum()), bool(np.allclose(np.sort(x.real), np.arange(1, 21), atol=1e-9))
    (20, True)
    """
    missing = [k for k in _NEEDED if k not in out]
    if missing:
        raise ValueError(f"out: the pipeline's arrays lack {missing} (expected solve_homotopy's dict)")
    N, P = out["status"].shape
    if out["x"].shape[:2] != (N, P) or out["start"].shape != out["x"].shape or out["x"].shape[-1] != h.n:
        raise ValueError(f"out: x and start must have shape ({N}, {P}, {h.n}), got {out['x'].shape} "
                         f"and {out['start'].shape}")
    new = dict(out)
    n = out["x"].shape[-1]
    new["precision"] = np.full((N, P), 53, dtype=np.int64)
    new["x_lo"] = np.zeros((N, P, n), dtype=np.complex128)
    new["accuracy"] = np.full((N, P), np.nan)
    new["t_switch"] = np.full((N, P), np.nan, dtype=np.complex128)
    new["escalated"] = np.zeros((N, P), dtype=bool)
    new["precision_jumps"] = np.zeros(N, dtype=np.int64)
    need = _needs_precision(h, out, options, infinity)
    if not need.any():
        return new
    coefficients = homotopy_coefficients(h, target)
    r = track_adaptive(h, out["start"], geometric_waypoints(options.decades), options.tracker,
                       coefficients=coefficients, active=need, refine_iterations=options.refine_iterations,
                       **options._amp())
    accuracy = r.accuracy
    with np.errstate(invalid="ignore"):
        ok = (need & (r.code == TrackCode.REACHED) & (accuracy <= options.final_tol)
              & (r.newton_step <= np.maximum(64 * accuracy, np.where(r.bits > 53, _NEWTON_FLOOR_DD, _NEWTON_FLOOR)))
              & (r.residual <= np.maximum(options.residual_tol, 64 * r.eval_error)))
    condition = np.array(r.condition, copy=True)
    if chart is not None and ok.any():
        # the residual and condition at the root's own scale, as for the chart's other successes:
        # the unit-norm representative's condition grows with the scale of the variables, and the
        # results widen a success's duplicate tolerance by it (3e13 for the roots of cyclic-5 in
        # x = 1e-3 v merged 62 distinct roots into 13)
        rr, rc = chart.scaled_quality(r.x[ok])
        condition[ok] = rc
        ok[ok] = rr <= options.residual_tol
        # an end in double is a simple root only by the chart's own evidence (the Newton floor and
        # the accuracy above are unit-norm figures, which a root of large modulus shrinks and
        # inflates): (x - 1e5)**2 (x + 1) had an end 4e-8 from its double root, condition 8e7,
        # taken for a simple one
        dbl = ok & (r.bits <= 53)
        if dbl.any():
            ok[dbl] = chart_simple(chart, r.x[dbl], options.residual_tol)[0]
    # a re-tracked end point on top of another non-singular one is a path jump: refused
    others = (out["status"] == _SUCCESS) & ~need
    pts = np.where(ok[..., None], r.x, out["x"])
    # double-double end points are told apart down to their accuracy (the floor scaled like
    # the Newton floor); a double one keeps duplicate_tol
    tol = np.where(ok & (r.bits > 53), np.maximum(options.duplicate_tol * _DD_SCALE, 64 * accuracy),
                   np.maximum(options.duplicate_tol, 64 * np.where(ok, accuracy, 0.0)))
    labels, _ = coincidences(pts, h.structure.group_of, ok | others, tol)
    jumped = ok & (labels >= 0)
    ok &= ~jumped
    new["precision_jumps"] = jumped.sum(axis=1)
    for k in ("x", "status", "residual", "condition", "winding", "accepted", "rejected"):
        new[k] = np.array(out[k], copy=True)
    new["x"][ok] = r.x[ok]
    new["x_lo"][ok] = r.x_lo[ok]
    new["status"][ok] = _SUCCESS
    new["residual"][ok] = r.residual[ok]
    new["condition"][ok] = condition[ok]
    new["winding"][ok] = 1
    new["accepted"][ok] = r.accepted[ok]
    new["rejected"][ok] = r.rejected[ok]
    new["precision"][ok] = r.bits[ok]
    new["accuracy"][need] = accuracy[need]
    new["t_switch"][need] = r.t_switch[need]
    new["escalated"] = need
    if "work" in out:
        new["work"] = out["work"] + np.where(need, r.accepted + r.rejected, 0).sum(axis=1)
    return new
