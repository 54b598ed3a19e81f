"""Tail probabilities and quantiles of the chi-square and F distributions.

The same functions ``scipy.stats.chi2`` and ``scipy.stats.f`` evaluate (the cephes
incomplete gamma and beta integrals of ``scipy.special``), without importing
``scipy.stats``, which costs about 0.6 s on first use in a process; ``scipy.special``
costs about 0.05 s and is imported on first use too. The conventions are those of ``scipy.stats`` for the arguments the
estimators pass: a statistic below zero has the whole mass above it, and degrees of
freedom that are not positive give NaN.
"""

from __future__ import annotations

import functools

import numpy as np


def chi2_sf(x, k):
    """``P(X >= x)`` for ``X`` chi-square with ``k`` degrees of freedom."""
    from scipy import special  # noqa: PLC0415 (on first use)

    x = np.maximum(x, 0.0)
    return special.chdtrc(k, x) if k > 0 else np.full(np.shape(x), np.nan)[()]


def chi2_cdf(x, k):
    """``P(X <= x)`` for ``X`` chi-square with ``k`` degrees of freedom."""
    from scipy import special  # noqa: PLC0415 (on first use)

    x = np.maximum(x, 0.0)
    return special.chdtr(k, x) if k > 0 else np.full(np.shape(x), np.nan)[()]


def f_sf(x, d1, d2):
    """``P(X >= x)`` for ``X`` with the F distribution of ``(d1, d2)`` degrees of freedom."""
    from scipy import special  # noqa: PLC0415 (on first use)

    x = np.maximum(x, 0.0)
    if d1 > 0 and d2 > 0:
        return special.fdtrc(d1, d2, x)
    return np.full(np.shape(x), np.nan)[()]


@functools.lru_cache(maxsize=4096)
def quantile(name, p, *dof):
    """The ``p`` quantile of ``"chi2"`` (``dof = (k,)``) or ``"f"`` (``dof = (d1, d2)``) as a
    float, remembered (the degrees of freedom repeat from estimate to estimate)."""
    from scipy import special  # noqa: PLC0415 (on first use)

    if name == "chi2":
        (k,) = dof
        return float(2.0 * special.gammaincinv(k / 2.0, p)) if k > 0 else float("nan")
    if name == "f":
        d1, d2 = dof
        return float(special.fdtri(d1, d2, p)) if d1 > 0 and d2 > 0 else float("nan")
    raise ValueError(f"name must be 'chi2' or 'f', got {name!r}")
