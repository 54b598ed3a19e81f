"""Root bounds: total-degree and m-homogeneous Bezout numbers.

The m-homogeneous Bezout number of a square system whose equation ``k`` has
degree ``d[k, g]`` in variable group ``g`` (a space of dimension ``n_g``) is
the coefficient of ``prod_g a_g**n_g`` in ``prod_k sum_g d[k, g] a_g``.  When
every equation has the same degree ``l_g`` in each group this is the
multinomial of Rev (80) times the product of Rev (81).

References
----------
B.K.P. Horn, "Relative Orientation Revisited", 1990, App. B.2-B.3, eqs. (77),
(80), (81).

Examples
--------
Five bilinear coplanarity equations and ``q . d = 0`` on ``P^3 x P^3``:

>>> import numpy as np
>>> from homotopy import multihomogeneous_bezout_number
>>> multihomogeneous_bezout_number(np.ones((6, 2), int), [3, 3])
20
>>> total_degree_bezout_number([2] * 6)
64
"""

from __future__ import annotations

from functools import lru_cache
from itertools import combinations

import numpy as np

__all__ = ["total_degree_bezout_number", "multihomogeneous_bezout_number", "best_grouping",
           "group_assignments"]


def total_degree_bezout_number(degrees) -> int:
    """Product of the equation degrees (Bezout's theorem).

    Parameters
    ----------
    degrees : sequence of int

    Returns
    -------
    int

    Examples
    --------
    >>> total_degree_bezout_number([2, 2, 2, 2, 2, 1])    # the five-point system of Rev (16)
    32
    """
    out = 1
    for d in degrees:
        if int(d) < 0:
            raise ValueError(f"degrees must be non-negative, got {d}")
        out *= int(d)
    return out


def multihomogeneous_bezout_number(degrees, dimensions) -> int:
    """m-homogeneous Bezout number.

    Parameters
    ----------
    degrees : array_like of int, shape (n_equations, m)
        ``degrees[k, g]`` is the degree of equation ``k`` in group ``g``.
    dimensions : sequence of int, length m
        Dimension of each group's space (``P^n_g`` or ``C^n_g``); their sum
        must equal the number of equations.

    Returns
    -------
    int
        The number of solutions of a generic system with this structure
        (Rev (80)-(81) for uniform degrees).

    Examples
    --------
    The 2-homogeneous example of Rev B.1, two equations bilinear in
    ``(x, y)`` and ``(u, v)``:

    >>> multihomogeneous_bezout_number([[1, 1], [1, 1]], [1, 1])
    2
    """
    D = np.asarray(degrees, dtype=np.int64)
    dims = tuple(int(n) for n in dimensions)
    if D.ndim != 2 or D.shape[1] != len(dims):
        raise ValueError(f"degrees must have shape (n_equations, {len(dims)}), got {D.shape}")
    if sum(dims) != D.shape[0]:
        raise ValueError(
            f"dimensions must add up to the number of equations {D.shape[0]}, got {sum(dims)}")
    rows = tuple(tuple(int(v) for v in r) for r in D)

    @lru_cache(maxsize=None)
    def count(k, remaining):
        if k == len(rows):
            return 1
        total = 0
        for g, d in enumerate(rows[k]):
            if d and remaining[g]:
                rem = list(remaining)
                rem[g] -= 1
                total += d * count(k + 1, tuple(rem))
        return total

    return count(0, dims)


def group_assignments(degrees, dimensions):
    """Every assignment of equations to groups that contributes to the bound.

    Returns
    -------
    list of tuple of int
        Each tuple gives, for every equation, the group whose linear factor
        vanishes; group ``g`` receives exactly ``dimensions[g]`` equations and
        only groups in which the equation has positive degree.
    """
    D = np.asarray(degrees, dtype=np.int64)
    return list(_group_assignments(tuple(map(tuple, D.tolist())), tuple(int(n) for n in dimensions)))


@lru_cache(maxsize=256)
def _group_assignments(D, dimensions):
    D = np.array(D, dtype=np.int64).reshape(len(D), -1)
    out = []

    def rec(k, remaining, acc):
        if k == D.shape[0]:
            out.append(tuple(acc))
            return
        for g in range(D.shape[1]):
            if D[k, g] > 0 and remaining[g] > 0:
                remaining[g] -= 1
                acc.append(g)
                rec(k + 1, remaining, acc)
                acc.pop()
                remaining[g] += 1

    rec(0, list(dimensions), [])
    return tuple(out)


def _set_partitions(items):
    items = list(items)
    if not items:
        yield []
        return
    first, rest = items[0], items[1:]
    for part in _set_partitions(rest):
        for i in range(len(part)):
            yield part[:i] + [[first] + part[i]] + part[i + 1:]
        yield [[first]] + part


def best_grouping(system, max_variables: int = 9):
    """Search all partitions of an affine system's variables for the smallest bound.

    Parameters
    ----------
    system : PolynomialSystem
        An affine system (no projective groups) with as many equations as
        variables.
    max_variables : int
        Refuse larger systems (the number of partitions grows as the Bell
        numbers: 21,147 for nine variables).

    Returns
    -------
    groups : list of tuple of int
        The best partition (ties broken by fewer groups).
    bound : int
        Its m-homogeneous Bezout number.

    Examples
    --------
    >>> from homotopy import parse_system
    >>> f = parse_system(["x*y^2 - 1", "x*y^2 + x - 3"], "x, y")     # total degree: 3 * 3 = 9
    >>> best_grouping(f)                                           # x and y apart: 4
    ([(0,), (1,)], 4)
    """
    if any(g.projective for g in system.groups):
        raise ValueError("system: best_grouping searches affine systems only")
    n = system.n_variables
    if n != system.n_equations:
        raise ValueError(f"system must be square, got {system.n_equations} equations in {n} variables")
    if n > max_variables:
        raise ValueError(f"system has {n} variables, more than max_variables={max_variables}")
    E = system.term_exponents
    eq = system.term_equation
    best = None
    for part in _set_partitions(range(n)):
        deg = np.zeros((system.n_equations, len(part)), dtype=np.int64)
        for j, g in enumerate(part):
            np.maximum.at(deg[:, j], eq, E[:, g].sum(axis=1))
        b = multihomogeneous_bezout_number(deg, [len(g) for g in part])
        key = (b, len(part))
        if best is None or key < best[0]:
            best = (key, [tuple(sorted(g)) for g in part])
    return best[1], best[0][0]
