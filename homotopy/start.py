"""Start systems with known roots: total degree and linear products.

Both work in *homogeneous working coordinates*: every variable group is
projective (affine groups have been homogenised, see
:mod:`homotopy.homotopy`), and one random complex affine patch
``a_g . x_g = 1`` per group fixes the scale.

* Total degree: ``g_k = x_k**d_k - h**d_k`` for a single group
  ``(x_1, ..., x_n, h)``; its roots are ``x_k = omega_k h`` with
  ``omega_k`` running over the ``d_k``-th roots of unity, ``prod d_k`` in all.
* Linear product (Rev App. C, eqs. (75)-(77) and B.3): equation ``k`` is the
  product, over the groups, of ``d[k, g]`` random complex linear forms in
  that group's coordinates.  A root picks one vanishing factor per equation
  so that group ``g`` gets exactly ``dim_g`` vanishing forms; each group's
  coordinates then solve a ``(dim_g + 1)``-square linear system made of the
  chosen forms and the patch row.  The number of roots is the m-homogeneous
  Bezout number.

References
----------
B.K.P. Horn, "Relative Orientation Revisited", 1990, App. B.2 (75)-(77),
B.3 (80)-(81) and App. C.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from itertools import product

import numpy as np

from .bezout import group_assignments
from .system import PolynomialSystem

__all__ = ["StartSystem", "linear_product_start_system", "total_degree_start_system", "total_degree_homotopy",
           "linear_product_homotopy"]


@dataclass(frozen=True)
class StartSystem:
    """A start system in working coordinates with a way to compute its roots.

    Attributes
    ----------
    system : PolynomialSystem
        The start equations (no patch rows).
    kind : str
        ``"linear_product"``, ``"total_degree"`` or ``"custom"``.
    forms : ndarray or None
        For linear products: ``forms[k][g]`` is an array (d[k,g], n_g) of
        linear forms (coefficients on the group's coordinates).
    groups : tuple of tuple of int
        Working variable groups (all projective).
    degrees : ndarray of int
        For the total-degree start, the degrees ``d_k``.
    """

    system: PolynomialSystem
    kind: str
    groups: tuple
    forms: tuple = None
    degrees: tuple = None
    custom_roots: np.ndarray = None

    def roots(self, patches) -> np.ndarray:
        """All roots, normalised to the patches.

        Parameters
        ----------
        patches : ndarray of complex, shape (n_groups, n)
            Row ``g`` holds the patch coefficients of group ``g`` (zero
            outside the group); the patch equation is ``patches[g] @ x = 1``.

        Returns
        -------
        ndarray of complex, shape (n_roots, n)
        """
        if self.kind == "total_degree":
            return _total_degree_roots(self.degrees, patches[0])
        if self.kind == "linear_product":
            return _linear_product_roots(self, patches)
        x = np.asarray(self.custom_roots, dtype=np.complex128)
        return normalize_to_patches(x, self.groups, patches)

    def residual(self, x) -> np.ndarray:
        """Max-norm of the start equations at points ``x`` (..., n)."""
        return np.abs(self.system.evaluate(x)).max(axis=-1)


def normalize_to_patches(x, groups, patches):
    """Scale each group of ``x`` (..., n) so that its patch value is 1."""
    x = np.array(x, dtype=np.complex128, copy=True)
    for g, idx in enumerate(groups):
        idx = list(idx)
        s = x[..., idx] @ patches[g, idx]
        x[..., idx] /= s[..., None]
    return x


def _random_complex(rng, shape):
    z = rng.standard_normal(shape) + 1j * rng.standard_normal(shape)
    return z / np.sqrt(2.0)


def _expand_products(factor_lists, n):
    """Expand a product of linear forms (each (n,) over all working variables)."""
    poly = {tuple([0] * n): 1.0 + 0j}
    for f in factor_lists:
        new = {}
        nz = np.nonzero(f)[0]
        for e, c in poly.items():
            for j in nz:
                e2 = list(e)
                e2[j] += 1
                e2 = tuple(e2)
                new[e2] = new.get(e2, 0.0) + c * f[j]
        poly = new
    exps = np.array(list(poly.keys()), dtype=np.int64).reshape(-1, n)
    coefs = np.array(list(poly.values()), dtype=np.complex128)
    return exps, coefs


def linear_product_start_system(degrees, groups, n, rng, variables=None) -> StartSystem:
    """Random linear-product start system (Rev App. C).

    Parameters
    ----------
    degrees : array_like of int, shape (n_equations, m)
        Degree of each target equation in each working group.
    groups : sequence of sequence of int
        The m working groups (homogeneous coordinates).
    n : int
        Number of working variables.
    rng : numpy.random.Generator
    variables : sequence of str, optional

    Returns
    -------
    StartSystem

    Notes
    -----
    Everything that depends only on the degrees and groups (the expanded
    monomials, which factors make each coefficient, which forms each root
    solves) is computed once per structure and cached; a call draws the
    random forms and does array arithmetic.
    """
    D = np.asarray(degrees, dtype=np.int64)
    groups = tuple(tuple(int(i) for i in g) for g in groups)
    plan = _linear_product_plan(tuple(map(tuple, D.tolist())), groups, int(n))
    forms_g = [_random_complex(rng, (plan.n_factors[g], len(idx))) for g, idx in enumerate(groups)]
    # one row per factor over all working variables, plus a row of ones for padding
    rows = np.zeros(plan.n_rows * n, dtype=np.complex128)
    for g in range(len(groups)):
        rows[plan.factor_flat[g]] = forms_g[g].ravel()
    rows[-n:] = 1.0
    vals = rows[plan.combo_flat].prod(axis=1)                           # (combos,)
    coef = np.zeros(plan.n_terms, dtype=np.complex128)
    np.add.at(coef, plan.combo_term, vals)
    norm = np.sqrt(np.bincount(plan.term_eq, weights=np.abs(coef) ** 2, minlength=D.shape[0]))
    coef /= norm[plan.term_eq]
    system = PolynomialSystem._from_terms(plan.exponents, plan.term_eq, coef, D.shape[0],
                                          plan.vgroups, variables=variables)
    forms = tuple(tuple(forms_g[g][plan.eq_factor_slice[k][g]] for g in range(len(groups)))
                  for k in range(D.shape[0]))
    return StartSystem(system=system, kind="linear_product", groups=groups, forms=forms,
                       degrees=tuple(map(tuple, D.tolist())))


@dataclass(frozen=True)
class _LinearProductPlan:
    """The coefficient-free structure of a linear-product start system (cached per structure)."""

    n_factors: tuple          # per group, the number of linear factors over all equations
    factor_row: tuple         # per group, the row of each factor in the factor table
    eq_factor_slice: tuple    # per equation and group, the slice of that group's factors
    n_rows: int               # factors + 1 (the padding row of ones)
    exponents: np.ndarray     # (T, n) expanded monomials
    term_eq: np.ndarray       # (T,)
    combo_row: np.ndarray     # (C, d_max) factor rows of each product of one variable per factor
    combo_var: np.ndarray     # (C, d_max) the variable taken from each factor
    combo_term: np.ndarray    # (C,) the term each product contributes to
    combo_flat: np.ndarray    # (C, d_max) the same as flat indices into the (rows x n) factor table
    factor_flat: tuple        # per group, flat indices of its factors' entries in that table
    vgroups: tuple            # the groups as projective VariableGroups

    @property
    def n_terms(self) -> int:
        return len(self.term_eq)


@lru_cache(maxsize=128)
def _linear_product_plan(degrees, groups, n) -> _LinearProductPlan:
    D = np.array(degrees, dtype=np.int64).reshape(len(degrees), -1)
    m = len(groups)
    n_factors = [int(D[:, g].sum()) for g in range(m)]
    offsets = np.concatenate([[0], np.cumsum(n_factors)])
    factor_row = tuple(np.arange(offsets[g], offsets[g + 1]) for g in range(m))
    pad = int(offsets[-1])
    eq_factor_slice, first = [], [0] * m
    for k in range(D.shape[0]):
        eq_factor_slice.append(tuple(slice(first[g], first[g] + int(D[k, g])) for g in range(m)))
        for g in range(m):
            first[g] += int(D[k, g])
    d_max = max(1, int(D.sum(axis=1).max()))
    exps, term_eq, c_row, c_var, c_term = [], [], [], [], []
    for k in range(D.shape[0]):
        facs = [(int(offsets[g]) + eq_factor_slice[k][g].start + j, g)
                for g in range(m) for j in range(int(D[k, g]))]
        index = {}
        for choice in product(*[groups[g] for _, g in facs]):
            e = np.zeros(n, dtype=np.int64)
            for v in choice:
                e[v] += 1
            key = e.tobytes()
            if key not in index:
                index[key] = len(exps)
                exps.append(e)
                term_eq.append(k)
            c_row.append([r for r, _ in facs] + [pad] * (d_max - len(facs)))
            c_var.append(list(choice) + [0] * (d_max - len(facs)))
            c_term.append(index[key])
    c_row = np.array(c_row, dtype=np.int64)
    c_var = np.array(c_var, dtype=np.int64)
    return _LinearProductPlan(
        n_factors=tuple(n_factors), factor_row=factor_row, eq_factor_slice=tuple(eq_factor_slice),
        n_rows=pad + 1, exponents=np.array(exps, dtype=np.int64).reshape(-1, n),
        term_eq=np.array(term_eq, dtype=np.int64), combo_row=c_row, combo_var=c_var,
        combo_term=np.array(c_term, dtype=np.int64), combo_flat=c_row * n + c_var,
        factor_flat=tuple((factor_row[g][:, None] * n + np.array(groups[g])[None, :]).ravel()
                          for g in range(m)),
        vgroups=tuple(_proj(g) for g in groups))


def _proj(idx):
    from .system import VariableGroup
    return VariableGroup(tuple(idx), True)


@lru_cache(maxsize=128)
def _root_choices(degrees, groups):
    """Per root (assignment x factor choice) and group, the (equation, factor) pairs that vanish."""
    D = np.array(degrees, dtype=np.int64).reshape(len(degrees), -1)
    dims = [len(g) - 1 for g in groups]
    out = []
    for a in group_assignments(D, dims):
        for pick in product(*[range(int(D[k, a[k]])) for k in range(len(a))]):
            out.append(tuple(tuple((k, pick[k]) for k in range(len(a)) if a[k] == g)
                             for g in range(len(groups))))
    return tuple(out)


def _linear_product_roots(start: StartSystem, patches) -> np.ndarray:
    D = np.asarray(start.degrees, dtype=np.int64)
    groups = start.groups
    n = patches.shape[1]
    selection = _root_selection(start.degrees, groups)
    if selection is None:
        return np.zeros((0, n), dtype=np.complex128)
    R = len(selection[0])
    X = np.zeros((R, n), dtype=np.complex128)
    # one batched solve per group size (LAPACK solves each matrix of a batch on its own, so
    # stacking the groups' systems changes no result)
    for size in sorted({len(idx) for idx in groups}):
        gs = [g for g, idx in enumerate(groups) if len(idx) == size]
        m = size
        A = np.empty((len(gs), R, m, m), dtype=np.complex128)
        for j, g in enumerate(gs):
            table = np.concatenate([start.forms[k][g] for k in range(D.shape[0])], axis=0)   # (F_g, m)
            A[j, :, :m - 1, :] = table[selection[g]]
            A[j, :, m - 1, :] = patches[g, list(groups[g])]
        rhs = np.zeros((len(gs), R, m, 1), dtype=np.complex128)
        rhs[..., m - 1, 0] = 1.0
        sol = np.linalg.solve(A, rhs)[..., 0]
        for j, g in enumerate(gs):
            X[:, list(groups[g])] = sol[j]
    return X


@lru_cache(maxsize=128)
def _root_selection(degrees, groups):
    """Per group, (roots, dim) indices into the concatenated forms of that group: the factors
    that vanish at each root (None when there are no roots)."""
    choices = _root_choices(degrees, groups)
    if not choices:
        return None
    D = np.array(degrees, dtype=np.int64).reshape(len(degrees), -1)
    out = []
    for g, idx in enumerate(groups):
        base = np.concatenate([[0], np.cumsum(D[:, g])])
        out.append(np.array([[base[k] + j for k, j in c[g]] for c in choices],
                            dtype=np.int64).reshape(len(choices), len(idx) - 1))
    return tuple(out)


def total_degree_start_system(degrees, n, variables=None) -> StartSystem:
    """Total-degree start system ``x_k**d_k - h**d_k`` on one group.

    Parameters
    ----------
    degrees : sequence of int, length n - 1
        Degrees of the target equations.
    n : int
        Number of working variables (the affine variables and ``h``, last).

    Returns
    -------
    StartSystem
    """
    degrees = tuple(int(d) for d in degrees)
    if len(degrees) != n - 1:
        raise ValueError(f"degrees: expected {n - 1} degrees for {n} working variables")
    exps, eq, coef = _total_degree_terms(degrees, n)
    system = PolynomialSystem._from_terms(exps, eq, coef.copy(), len(degrees), [_proj(range(n))],
                                          variables=variables)
    return StartSystem(system=system, kind="total_degree", groups=(tuple(range(n)),),
                       degrees=degrees)


@lru_cache(maxsize=128)
def _total_degree_terms(degrees, n):
    k = len(degrees)
    exps = np.zeros((2 * k, n), dtype=np.int64)
    exps[2 * np.arange(k), np.arange(k)] = degrees
    exps[2 * np.arange(k) + 1, n - 1] = degrees
    eq = np.repeat(np.arange(k), 2)
    coef = np.tile(np.array([1.0, -1.0], dtype=np.complex128) / np.sqrt(2.0), k)
    return exps, eq, coef


def _total_degree_roots(degrees, patch) -> np.ndarray:
    X = _roots_of_unity(tuple(int(d) for d in degrees))
    s = X @ patch
    return X / s[:, None]


@lru_cache(maxsize=64)
def _roots_of_unity(degrees):
    """(B, n) the points (omega_1, ..., omega_{n-1}, 1) over all tuples of d_k-th roots of unity
    (read-only; cached per degrees)."""
    grids = np.meshgrid(*[np.arange(d) for d in degrees], indexing="ij")
    k = np.stack([g.ravel() for g in grids], axis=-1)  # (B, n-1)
    omega = np.exp(2j * np.pi * k / np.asarray(degrees))
    X = np.concatenate([omega, np.ones((len(k), 1))], axis=1)
    X.flags.writeable = False
    return X


def total_degree_homotopy(system: PolynomialSystem, rng):
    """A system, its total-degree start system and the gamma-trick homotopy between them.

    Parameters
    ----------
    system : PolynomialSystem
        Square.
    rng : numpy.random.Generator
        Draws (in this order) the dehomogenising rows of projective groups,
        the fixed patches and gamma.

    Returns
    -------
    ws : WorkingSystem
        ``homogenize(system, "total_degree", rng)``.
    h : StraightLineHomotopy
        From the start system ``x_j^d_j - h^d_j`` (scaled to the patches) to ``ws.system``.
    X0 : ndarray (1, P, n)
        The start roots, one instance.
    """
    from .homotopy import StraightLineHomotopy, homogenize, random_gamma, random_patches
    ws = homogenize(system, "total_degree", rng)
    st = total_degree_start_system(ws.system.degrees, ws.n, variables=ws.system.variables)
    A = random_patches(ws.groups, ws.n, rng)
    h = StraightLineHomotopy(ws.system, st.system, ws.system.coefficients(), st.system.term_coefficients,
                             random_gamma(rng), A)
    return ws, h, st.roots(A)[None]


@dataclass(frozen=True)
class _LinearProductSetup:
    """Everything of :func:`linear_product_homotopy` that depends on the working system's
    structure alone (cached per structure): the merged homotopy structure and the compiled
    arithmetic (:func:`~homotopy.tracker.compile_linear_product_start`) that knows where each
    random number goes, which of them make each coefficient and each root's linear system."""

    structure: object          # HomotopyStructure of the working system from the start system
    n_draws: int               # standard normals drawn per solve (forms, then patches)
    kernel: object             # the compiled LinearProductStart (homotopy/_core/start.cpp)
    layout: tuple              # where it writes A, X0, a, b, delta, gamma, the equation scale (kernel.layout)


_SETUPS: dict = {}


def _linear_product_setup(ws) -> _LinearProductSetup:
    """The cached :class:`_LinearProductSetup` of a :class:`~homotopy.homotopy.WorkingSystem`
    from :func:`~homotopy.homotopy.homogenize` (keyed by its working plan, checked by identity)."""
    wplan = ws.__dict__.get("_plan")
    hit = _SETUPS.get(id(wplan)) if wplan is not None else None
    if hit is not None and hit[0] is wplan:
        return hit[1]
    from .homotopy import homotopy_structure
    from .tracker import compile_linear_product_start
    degrees = tuple(map(tuple, np.asarray(ws.degrees, dtype=np.int64).tolist()))
    groups = tuple(tuple(int(i) for i in g) for g in ws.groups)
    n = ws.n
    plan = _linear_product_plan(degrees, groups, n)
    sizes = [plan.n_factors[g] * len(idx) for g, idx in enumerate(groups)]
    # the draws, in the order of linear_product_start_system then random_patches: per group the
    # real then the imaginary parts of its forms (row-major), then per group those of its patch
    # row; the complex values are [forms..., patch rows...] and value V (one past them) is 1
    re, im, o = [], [], 0
    for k in sizes + [len(idx) for idx in groups]:
        re.append(np.arange(o, o + k))
        im.append(np.arange(o + k, o + 2 * k))
        o += 2 * k
    n_forms = sum(sizes)
    group_start = np.concatenate([[0], np.cumsum([len(idx) for idx in groups])])
    # the flat factor table of linear_product_start_system as positions among the forms
    pos = np.full(plan.n_rows * n, -1, dtype=np.int64)
    f0 = np.concatenate([[0], np.cumsum(sizes)])
    for g in range(len(groups)):
        pos[plan.factor_flat[g]] = np.arange(f0[g], f0[g + 1])
    pos[(plan.n_rows - 1) * n:] = o // 2                      # the padding row of ones (value V)
    combo = pos[plan.combo_flat]
    if (combo < 0).any():
        raise RuntimeError("internal error: a product takes an entry outside its factor")
    start = PolynomialSystem._from_terms(plan.exponents, plan.term_eq, np.ones(plan.n_terms, dtype=np.complex128),
                                         len(degrees), plan.vgroups)
    structure = homotopy_structure(ws.system, start)
    selection = _root_selection(degrees, groups)
    R = 0 if selection is None else len(selection[0])
    gathers = [np.zeros(0, dtype=np.int64)]
    for g, idx in enumerate(groups if R else ()):   # per group and root: the chosen forms, the patch row
        size = len(idx)
        gather = np.empty((R, size, size), dtype=np.int64)
        # row-major forms of group g: factor i, coordinate c at f0[g] + i * size + c
        gather[:, :size - 1, :] = f0[g] + selection[g][:, :, None] * size + np.arange(size)
        gather[:, size - 1, :] = n_forms + group_start[g] + np.arange(size)
        gathers.append(gather.ravel())
    draw = np.empty(o, dtype=np.int64)
    draw[0::2], draw[1::2] = np.concatenate(re), np.concatenate(im)
    kernel = compile_linear_product_start(
        n, len(degrees), o, n_forms, draw, np.concatenate([np.array(idx, dtype=np.int64) for idx in groups]),
        group_start, combo, plan.combo_term, plan.term_eq, np.concatenate(gathers), R, structure.target_index,
        ws.system.term_equation, structure.start_index, structure.n_terms)
    s = _LinearProductSetup(structure=structure, n_draws=o, kernel=kernel, layout=tuple(kernel.layout))
    if wplan is not None:
        if len(_SETUPS) > 128:
            _SETUPS.clear()
        _SETUPS[id(wplan)] = (wplan, s)
    return s


def linear_product_homotopy(ws, rng):
    """A random linear-product start system for a working system, random patches, gamma and the
    gamma-trick homotopy between them, with the start roots.

    The same numbers, to rounding, as ``linear_product_start_system(ws.degrees, ws.groups, ws.n,
    rng)``, then ``random_patches(ws.groups, ws.n, rng)``, the start system's roots at those
    patches, ``random_gamma(rng)`` and ``StraightLineHomotopy(ws.system, start.system,
    ws.system.coefficients(), start.system.term_coefficients, gamma, patches)``, which stay the
    readable reference: the random numbers are drawn in the same order (all normal ones in one
    call, then gamma), everything that depends on the structure alone (which forms make each
    coefficient and each root's linear system, the merged homotopy structure) is computed once
    per structure, and the arithmetic of one solve -- the forms, the unit patch rows, the
    expanded coefficients, the roots' small linear systems (LU with partial pivoting) and the
    homotopy's merged coefficients -- is one compiled call (``homotopy/_core/start.cpp``).  The
    numbers differ from the reference's in the last bits only (numpy's complex products and
    LAPACK's elimination round otherwise); ``tests/homotopy/test_setup.py`` bounds the difference.

    Parameters
    ----------
    ws : WorkingSystem
        From :func:`~homotopy.homotopy.homogenize`.
    rng : numpy.random.Generator

    Returns
    -------
    h : StraightLineHomotopy
    X0 : ndarray (R, n)
        The start roots (R, the m-homogeneous Bezout number), normalised to the patches.
    patches : ndarray (n_groups, n)
    gamma : complex

    Raises
    ------
    RuntimeError
        When a start root is not finite (a singular linear system of the random forms: an
        internal error, of probability zero).

    References
    ----------
    B.K.P. Horn, "Relative Orientation Revisited", 1990, App. C (the linear-product start
    system and its roots, eqs. (75)-(77)).

    Examples
    --------
    >>> import numpy as np
    >>> from homotopy import PolynomialSystem, homogenize
    >>> from homotopy.start import linear_product_homotopy
    >>> ws = homogenize(PolynomialSystem([[[2], [0]]], [[1, -4]]))      # x^2 - 4
    >>> h, X0, A, gamma = linear_product_homotopy(ws, np.random.default_rng(0))
    >>> X0.shape, np.allclose(X0 @ A[0], 1.0)
    ((2, 2), True)
    """
    from .homotopy import StraightLineHomotopy, random_gamma
    s = _linear_product_setup(ws)
    draws = rng.standard_normal(s.n_draws)
    gamma = random_gamma(rng)
    cF = ws.system.term_coefficients
    if cF.dtype != np.complex128 or not cF.flags.c_contiguous:
        cF = np.ascontiguousarray(cF, dtype=np.complex128)
    at = s.layout
    out = np.empty(at[-1], dtype=np.complex128)      # one buffer: A, X0, a, b, delta, gamma, scale
    if not s.kernel.assemble(draws, cF, gamma, out):
        # the roots solve their linear systems exactly up to rounding (the start systems' tests
        # check their residuals); a singular linear solve gives non-finite roots
        raise RuntimeError("internal error: start roots are not finite")
    n, m = ws.n, s.structure.n_equations
    A = out[at[0]:at[1]].reshape(-1, n)
    X0 = out[at[1]:at[2]].reshape(-1, n)
    h = StraightLineHomotopy._from_arrays(s.structure, out[None, at[2]:at[3]], out[None, at[3]:at[4]],
                                          out[None, at[4]:at[5]], out[at[5]:at[6]], A[None],
                                          out.view(np.float64)[None, 2 * at[6]:2 * at[6] + m])
    return h, X0, A, gamma
