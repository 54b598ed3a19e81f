"""Simple roots told from multiple ones in the affine chart, free of the variables' scale.

A point ``d`` (relative) from a root of multiplicity ``k >= 2`` has a small residual and, at
``d`` near the attainable accuracy ``eps**(1/k)``, a moderate condition number (about
``1 / d**(k - 1)``): in one precision and at one point it looks like a simple root of that
condition.  Two things tell them apart.  Newton's method converges quadratically to a simple root
and its last correction reaches the attainable accuracy ``eps cond``, while near a multiple root it
converges linearly, by ``(k - 1) / k`` a step, so the correction stays at about ``d / k``
(:func:`settled`); and that test decides only below a condition (:data:`SIMPLE_CONDITION`) that no
point near a multiple root can both have and pass.  Above it only the number of paths that end
at the point, the winding number of their endgame (Morgan, Sommese and Wampler) or more
precision can decide: an end there is not taken for a simple root on its own evidence.

Everything here is measured at the root's own scale
(:meth:`~homotopy.homotopy.WorkingSystem.scaled_quality`,
:meth:`~homotopy.homotopy.WorkingSystem.chart_newton`): at the unit-norm homogeneous
representative a root of modulus ``R`` has a condition inflated by a power of ``R`` and Newton
corrections shrunk by ``|h| / ||x||``, so that thresholds there pass a point near a far multiple
root for a simple root.

References
----------
A.P. Morgan, A.J. Sommese, C.W. Wampler, "Computing singular solutions to nonlinear analytic
systems", Numer. Math. 58 (1991) (the cycle number decides multiplicity).
D.J. Bates, J.D. Hauenstein, A.J. Sommese, C.W. Wampler, *Numerically Solving Polynomial
Systems with Bertini*, SIAM 2013, ch. 3 and 5 (condition numbers, endgames, Newton's
convergence at singular endpoints).
"""

from __future__ import annotations

import numpy as np

__all__ = ["SIMPLE_CONDITION", "settled", "chart_simple"]

_EPS = np.finfo(float).eps

#: Largest scale-free condition of an end taken for a simple root without a winding number.
#: A point ``d`` from a root of multiplicity ``k >= 2`` has a condition of at least about
#: ``1 / d**(k - 1)`` and a Newton step of about ``d / k``, so it passes both this cap and
#: :func:`settled` (a step of at most ``64 eps cond``) only where ``d / 2 <= 64 eps / d`` and
#: ``1 / d <= 1e6``, which no ``d`` satisfies (a double root passes :func:`settled` from a
#: condition of about ``1 / sqrt(128 eps) = 6e6`` on; the computed ends near the double root of
#: ``(x - 1e5)**2 (x + 1)`` have conditions 4e7 to 1e8, below ``singular_condition``).  Above the
#: cap a chart-accepted end is a simple root only where no other path shares it
#: (:func:`homotopy.solve._in_a_cluster`), or where the endgame's loops closed after one turn.
#: The unit-norm step test alone (that Newton step is smaller by about ``|h| / ||x||`` at a root
#: of large modulus) took an end 3.5e-7 (relative) from the double root of ``(x - 1e6)**2``,
#: condition 5.7e6, for a simple root.
SIMPLE_CONDITION = 1e6


def settled(chart, x, rc):
    """Whether one more Newton step in the chart moves chart-refined points (k, n) of scale-free
    condition ``rc`` by at most ``64 eps rc`` (relative, in the variables): the attainable accuracy
    of a simple root, which Newton has reached there.  Near a multiple root Newton converges only
    linearly and its step stays at about the distance to the root over the multiplicity: an end
    3.3e-7 (relative) from the double root of ``(x - 1e6)**2 (x + 1)``, scale-free condition
    4.8e6, residual 4e-14, moves by 1.6e-7 where a simple root of that condition would move by at
    most 6.8e-8."""
    z = chart.to_original(x)
    moved = chart.to_original(chart.chart_newton(x, iterations=1)) - z
    with np.errstate(invalid="ignore", divide="ignore"):
        change = np.abs(moved).max(axis=-1) / np.abs(z).max(axis=-1)
    return change <= 64 * _EPS * np.maximum(rc, 1.0)


def chart_simple(chart, x, residual_tol, cap=SIMPLE_CONDITION):
    """Which points (k, n) are simple roots by the chart's evidence alone: after Newton in the
    chart, a relative residual within ``residual_tol`` and a scale-free condition within ``cap``
    at their own scale, where Newton has settled (:func:`settled`).

    Parameters
    ----------
    chart : WorkingSystem
    x : ndarray (k, n)
        Working coordinates.
    residual_tol : float
    cap : float
        Largest scale-free condition accepted: :data:`SIMPLE_CONDITION` where nothing else
        vouches for the end (above it a point near a double root passes :func:`settled`), larger
        for the limit of an endgame whose loops closed after one turn.

    Returns
    -------
    ok : ndarray of bool (k,)
    xr : ndarray (k, n)
        The chart-refined points (unit norm per group).
    rr, rc : ndarray (k,)
        Their relative residuals and scale-free condition numbers.
    """
    xr = chart.chart_newton(x)
    rr, rc = chart.scaled_quality(xr)
    ok = (rr <= residual_tol) & (rc <= cap)
    if ok.any():                        # (a point near a multiple root passes the tests above)
        ok[ok] = settled(chart, xr[ok], rc[ok])
    return ok, xr, rr, rc
