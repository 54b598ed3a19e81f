"""Sparse polynomial systems with variable groups and batched evaluation.

A :class:`PolynomialSystem` is a list of equations, each a sum of terms
``c * x**e`` with an integer exponent row ``e`` and a complex coefficient ``c``.
Coefficients may depend affinely on parameters, ``c(p) = c0 + L @ p``, which
is how a family ``F(x; p)`` (the five-pair system with the ray directions as
parameters, or a parameter homotopy) is described.

Variables may be partitioned into groups (Rev App. B.3): a group is either
*affine* (ordinary coordinates) or *projective* (homogeneous coordinates; every
equation must then be homogeneous in that group).

Evaluation is compiled once into a monomial tree and dense coefficient
matrices, so that values and Jacobians at an array of points of shape
``(..., n)`` cost one multiplication per monomial degree and one ``matmul``:
there is no Python loop over points, equations or terms.

References
----------
B.K.P. Horn, "Relative Orientation Revisited", 1990, App. B (Bezout numbers,
m-homogeneous systems) -- cited as Rev (80)-(81).
"""

from __future__ import annotations

from dataclasses import dataclass
from decimal import Decimal
from fractions import Fraction
from typing import Sequence

import numpy as np

__all__ = ["VariableGroup", "PolynomialSystem"]


@dataclass(frozen=True)
class VariableGroup:
    """A group of variables of a polynomial system.

    Parameters
    ----------
    indices : tuple of int
        Positions of the group's variables in the system's variable list.
    projective : bool
        If True the variables are homogeneous coordinates of a projective
        space ``P^(k-1)`` (``k = len(indices)``) and every equation must be
        homogeneous in them; otherwise they are affine coordinates of ``C^k``.
    """

    indices: tuple
    projective: bool = False

    @property
    def dimension(self) -> int:
        """Dimension of the space the group's variables live in."""
        return len(self.indices) - (1 if self.projective else 0)


class PolynomialSystem:
    """A square or non-square system of sparse polynomial equations.

    Parameters
    ----------
    exponents : sequence of array_like of int, each of shape (t_k, n)
        Exponent rows of the terms of equation ``k``.
    coefficients : sequence of array_like of complex, each of shape (t_k,)
        Coefficients ``c0`` of the terms (the values at parameter ``p = 0``).
    variables : sequence of str, optional
        Variable names; default ``x0, x1, ...``.
    groups : sequence of VariableGroup or of index sequences, optional
        A partition of the variables.  Plain index sequences make affine
        groups.  Default: one affine group holding every variable.
    parameter_coefficients : sequence of array_like, each (t_k, n_params), optional
        Linear dependence of the coefficients on parameters:
        ``c(p) = c0 + L @ p``.
    parameters : sequence of str, optional
        Parameter names; default ``p0, p1, ...``.
    exact_coefficients : sequence of sequences of exact numbers, optional
        The coefficients ``c0`` exactly (``int``, ``fractions.Fraction``,
        ``decimal.Decimal``, ``float``, ``complex`` or ``(re, im)`` pairs of
        those), one sequence per equation like ``coefficients``, whose
        entries must be their nearest doubles.  Kept for evaluations at
        higher precision (the double-double tracker of
        :mod:`homotopy.precision`, :meth:`evaluate_mp`), where coefficients
        that are not doubles (integers beyond 2^53, 1/3, 0.1) matter.  When
        ``coefficients`` itself holds Python ints, Fractions or Decimals
        that are not all doubles, they are kept exactly without this
        argument.

    Attributes
    ----------
    exact_coefficients : tuple of (Fraction, Fraction) or None
        Real and imaginary parts of every term's exact coefficient, in the
        order of ``term_coefficients``; None when the coefficients are the
        doubles.

    See Also
    --------
    homotopy.parse.parse_system : the same system from equations written as
        text (``"x^2 + y^2 = 1"``) or as sympy expressions.

    Examples
    --------
    The circle and a line, ``x^2 + y^2 - 1 = 0``, ``x - y = 0``:

    >>> import numpy as np
    >>> from homotopy import PolynomialSystem
    >>> f = PolynomialSystem([[[2, 0], [0, 2], [0, 0]], [[1, 0], [0, 1]]],
    ...                      [[1, 1, -1], [1, -1]], variables=["x", "y"])
    >>> s = np.sqrt(0.5)
    >>> np.allclose(f.evaluate(np.array([s, s])), 0)
    True
    >>> f.jacobian(np.array([1.0, 2.0])).real
    array([[ 2.,  4.],
           [ 1., -1.]])
    """

    def __init__(self, exponents, coefficients, *, variables=None, groups=None,
                 parameter_coefficients=None, parameters=None, exact_coefficients=None):
        if len(exponents) != len(coefficients):
            raise ValueError(
                f"exponents and coefficients must list the same number of equations, "
                f"got {len(exponents)} and {len(coefficients)}")
        if len(exponents) == 0:
            raise ValueError("exponents: a system needs at least one equation")
        exps = [np.atleast_2d(_integer_exponents(e, k)) for k, e in enumerate(exponents)]
        n = exps[0].shape[1]
        for k, e in enumerate(exps):
            if e.ndim != 2 or e.shape[1] != n:
                raise ValueError(f"exponents[{k}] must have shape (terms, {n}), got {e.shape}")
            if (e < 0).any():
                raise ValueError(f"exponents[{k}] has a negative exponent")
        coefs = [np.atleast_1d(np.asarray(c, dtype=np.complex128)) for c in coefficients]
        for k, (e, c) in enumerate(zip(exps, coefs)):
            if c.shape != (e.shape[0],):
                raise ValueError(f"coefficients[{k}] must have shape ({e.shape[0]},), got {c.shape}")
            if not np.isfinite(c).all():
                raise ValueError(f"coefficients[{k}] is not finite")
        self.n_variables = n
        self.variables = tuple(variables) if variables is not None else tuple(f"x{i}" for i in range(n))
        if len(self.variables) != n:
            raise ValueError(f"variables: expected {n} names, got {len(self.variables)}")
        if parameter_coefficients is None:
            n_par = len(parameters) if parameters is not None else 0
            pcs = [np.zeros((e.shape[0], n_par), dtype=np.complex128) for e in exps]
        else:
            pcs = [np.atleast_2d(np.asarray(L, dtype=np.complex128)) for L in parameter_coefficients]
            if len(pcs) != len(exps):
                raise ValueError("parameter_coefficients must list one array per equation")
            n_par = pcs[0].shape[1]
            for k, (e, L) in enumerate(zip(exps, pcs)):
                if L.shape != (e.shape[0], n_par):
                    raise ValueError(
                        f"parameter_coefficients[{k}] must have shape ({e.shape[0]}, {n_par}), got {L.shape}")
        self.n_parameters = n_par
        self.parameters = tuple(parameters) if parameters is not None else tuple(f"p{i}" for i in range(n_par))
        if len(self.parameters) != n_par:
            raise ValueError(f"parameters: expected {n_par} names, got {len(self.parameters)}")

        self.n_equations = len(exps)
        self.term_equation = np.concatenate([np.full(e.shape[0], k) for k, e in enumerate(exps)])
        self.term_exponents = np.concatenate(exps, axis=0)
        self.term_coefficients = np.concatenate(coefs)
        self.term_parameter_coefficients = np.concatenate(pcs, axis=0)
        self.groups = self._check_groups(groups)
        self.exact_coefficients = _exact_terms(coefficients, exact_coefficients, coefs)
        self._compiled = None

    @classmethod
    def _from_terms(cls, term_exponents, term_equation, term_coefficients, n_equations, groups,
                    variables=None, term_parameter_coefficients=None, parameters=(), exact_coefficients=None):
        """A system from already-checked term arrays (internal: no validation, no copies)."""
        s = object.__new__(cls)
        n = term_exponents.shape[1]
        s.n_variables = n
        s.variables = tuple(variables) if variables is not None else tuple(f"x{i}" for i in range(n))
        s.n_equations = int(n_equations)
        s.term_equation = term_equation
        s.term_exponents = term_exponents
        s.term_coefficients = term_coefficients
        s.parameters = tuple(parameters)
        s.n_parameters = len(s.parameters)
        s.term_parameter_coefficients = (np.zeros((len(term_equation), 0), dtype=np.complex128)
                                         if term_parameter_coefficients is None else term_parameter_coefficients)
        s.groups = tuple(groups)
        s.exact_coefficients = exact_coefficients
        s._compiled = None
        return s

    # ------------------------------------------------------------------ structure
    def _check_groups(self, groups):
        n = self.n_variables
        if groups is None:
            return (VariableGroup(tuple(range(n)), False),)
        out = []
        for g in groups:
            if not isinstance(g, VariableGroup):
                g = VariableGroup(tuple(int(i) for i in g), False)
            out.append(VariableGroup(tuple(int(i) for i in g.indices), bool(g.projective)))
        seen = sorted(i for g in out for i in g.indices)
        if seen != list(range(n)):
            raise ValueError(f"groups must partition the {n} variables exactly once each, got {seen}")
        proj = [g for g in out if g.projective]
        if proj and len(self.term_equation):
            deg = self._degrees_in(proj)                                 # (T, G)
            hi = np.full((self.n_equations, len(proj)), np.iinfo(np.int64).min)
            lo = np.full((self.n_equations, len(proj)), np.iinfo(np.int64).max)
            np.maximum.at(hi, self.term_equation, deg)
            np.minimum.at(lo, self.term_equation, deg)
            bad = np.argwhere((hi != lo) & (hi >= lo))                   # equations with terms only
            if len(bad):
                k, j = bad[0]
                raise ValueError(f"groups: equation {k} is not homogeneous in projective group {proj[j].indices}")
        return tuple(out)

    def _degrees_in(self, groups) -> np.ndarray:
        """Degree of every term in every group, shape (n_terms, len(groups))."""
        member = np.zeros((self.n_variables, len(groups)), dtype=np.int64)
        for j, g in enumerate(groups):
            member[list(g.indices), j] = 1
        return self.term_exponents @ member

    def with_groups(self, groups) -> "PolynomialSystem":
        """Return the same equations with another variable grouping."""
        s = self._copy()
        s.groups = s._check_groups(groups)
        return s

    def _copy(self) -> "PolynomialSystem":
        s = object.__new__(PolynomialSystem)
        s.__dict__.update(self.__dict__)
        s._compiled = None
        return s

    @property
    def degrees(self) -> np.ndarray:
        """Total degree of each equation, shape (n_equations,)."""
        d = np.zeros(self.n_equations, dtype=np.int64)
        np.maximum.at(d, self.term_equation, self.term_exponents.sum(axis=1))
        return d

    def group_degrees(self, groups=None) -> np.ndarray:
        """Degree of each equation in each group, shape (n_equations, n_groups)."""
        groups = self.groups if groups is None else self._check_groups(groups)
        out = np.zeros((self.n_equations, len(groups)), dtype=np.int64)
        if len(self.term_equation):
            np.maximum.at(out, self.term_equation, self._degrees_in(groups))
        return out

    @property
    def is_square(self) -> bool:
        """True when the number of equations equals the dimension of the solution space."""
        return self.n_equations == sum(g.dimension for g in self.groups)

    def equations_terms(self, k: int):
        """Exponents (t, n) and base coefficients (t,) of equation ``k``."""
        m = self.term_equation == k
        return self.term_exponents[m], self.term_coefficients[m]

    # ------------------------------------------------------------------ coefficients
    def coefficients(self, p=None) -> np.ndarray:
        """Term coefficients at parameters ``p``.

        Parameters
        ----------
        p : array_like, shape (..., n_parameters), optional
            Parameter values; required when the system has parameters.

        Returns
        -------
        ndarray of complex, shape (..., n_terms)
        """
        if self.n_parameters == 0:
            if p is not None and np.size(p) > 0:
                raise ValueError("p: this system has no parameters")
            return self.term_coefficients.copy()
        if p is None:
            raise ValueError(f"p: this system needs {self.n_parameters} parameter values")
        p = np.asarray(p, dtype=np.complex128)
        if p.shape[-1:] != (self.n_parameters,):
            raise ValueError(f"p must have shape (..., {self.n_parameters}), got {p.shape}")
        return self.term_coefficients + p @ self.term_parameter_coefficients.T

    def _structure_key(self) -> tuple:
        """The coefficient-free structure (exponents, equations, groups) as a hashable key of the
        per-structure caches (homogenisation plans, Bezout bounds), computed once per system."""
        key = self.__dict__.get("_skey")
        if key is None:
            key = structure_key(self.term_exponents, self.term_equation, self.n_equations, self.groups)
            self.__dict__["_skey"] = key
        return key

    # ------------------------------------------------------------------ evaluation
    def compiled(self) -> "_Compiled":
        """The compiled evaluator (monomial tree and coefficient maps), cached."""
        if self._compiled is None:      # (one per structure: its tree does not depend on coefficients)
            key = (self.term_exponents.shape, self.term_exponents.tobytes(), self.term_equation.tobytes(),
                   self.n_equations)
            c = _COMPILED.get(key)
            if c is None:
                c = _Compiled(self.term_exponents, self.term_equation, self.n_equations)
                if len(_COMPILED) > 256:
                    _COMPILED.clear()
                _COMPILED[key] = c
            self._compiled = c
        return self._compiled

    def evaluate(self, x, p=None) -> np.ndarray:
        """Values at points ``x`` of shape (..., n); returns (..., n_equations)."""
        x = self._check_x(x)
        c = self.compiled()
        K = c.value_matrix(self.coefficients(p))
        return _apply(c.monomials(x), K)

    def jacobian(self, x, p=None) -> np.ndarray:
        """Jacobian at points ``x`` of shape (..., n); returns (..., n_equations, n)."""
        return self.evaluate_and_jacobian(x, p)[1]

    def evaluate_and_jacobian(self, x, p=None):
        """Values (..., n_equations) and Jacobian (..., n_equations, n) in one pass."""
        x = self._check_x(x)
        c = self.compiled()
        K = self._value_jacobian_matrix(c, p)
        Y = _apply(c.monomials(x), K)
        m, n = self.n_equations, self.n_variables
        return Y[..., :m], Y[..., m:].reshape(Y.shape[:-1] + (m, n))

    def _value_jacobian_matrix(self, c, p):
        """The dense matrix of values and Jacobian at parameters ``p``; without parameters the
        same matrix every call, kept with the coefficients it was made from (and made again if
        they have changed)."""
        if self.n_parameters or (p is not None and np.size(p) > 0):
            coef = self.coefficients(p)
            return np.concatenate([c.value_matrix(coef), c.jacobian_matrix(coef)], axis=-1)
        key = self.term_coefficients.tobytes()
        hit = self.__dict__.get("_vj")
        if hit is not None and hit[0] == key:
            return hit[1]
        coef = self.coefficients()
        K = np.concatenate([c.value_matrix(coef), c.jacobian_matrix(coef)], axis=-1)
        K.flags.writeable = False
        self.__dict__["_vj"] = (key, K)
        return K

    def _check_x(self, x):
        x = np.asarray(x, dtype=np.complex128)
        if x.shape[-1:] != (self.n_variables,):
            raise ValueError(f"x must have shape (..., {self.n_variables}), got {x.shape}")
        return x

    # ------------------------------------------------------------------ mpmath
    def evaluate_mp(self, x, p=None, coefficients=None):
        """Values in mpmath at the working precision of the caller.

        Parameters
        ----------
        x : sequence of n numbers (mpmath or Python complex)
        p : sequence of n_parameters numbers, optional
        coefficients : sequence of n_terms mpmath numbers, optional
            Pre-computed term coefficients (overrides ``p``).

        Returns
        -------
        mpmath.matrix, shape (n_equations, 1)
        """
        return self.evaluate_and_jacobian_mp(x, p, coefficients)[0]

    def evaluate_and_jacobian_mp(self, x, p=None, coefficients=None):
        """Values and Jacobian as mpmath matrices at the caller's precision.

        The caller sets the precision locally, e.g. ``with mpmath.workdps(50):``.
        Coefficients are the exact ones (``exact_coefficients``) rounded to that
        precision when the system has them, else taken exactly from their
        double-precision values.
        """
        import mpmath
        x = [mpmath.mpc(v) for v in x]
        if len(x) != self.n_variables:
            raise ValueError(f"x must have {self.n_variables} entries, got {len(x)}")
        coef = self._coefficients_mp(p) if coefficients is None else list(coefficients)
        n = self.n_variables
        F = mpmath.matrix(self.n_equations, 1)
        J = mpmath.matrix(self.n_equations, n)
        for t in range(len(coef)):
            e = self.term_exponents[t]
            k = int(self.term_equation[t])
            nz = np.nonzero(e)[0]
            pw = {int(j): x[j] ** int(e[j]) for j in nz}
            val = coef[t]
            for j in nz:
                val = val * pw[int(j)]
            F[k] += val
            for j in nz:
                j = int(j)
                d = coef[t] * int(e[j]) * (x[j] ** (int(e[j]) - 1))
                for i in nz:
                    i = int(i)
                    if i != j:
                        d = d * pw[i]
                J[k, j] += d
        return F, J

    def _coefficients_mp(self, p=None):
        import mpmath
        if self.exact_coefficients is None:
            c0 = [mpmath.mpc(complex(c)) for c in self.term_coefficients]
        else:       # rounded once, to the caller's precision
            c0 = [mpmath.mpc(mpmath.mpf(r.numerator) / r.denominator, mpmath.mpf(i.numerator) / i.denominator)
                  for r, i in self.exact_coefficients]
        if self.n_parameters == 0:
            return c0
        if p is None:
            raise ValueError(f"p: this system needs {self.n_parameters} parameter values")
        p = [mpmath.mpc(complex(v)) for v in np.asarray(p).ravel()]
        L = self.term_parameter_coefficients
        out = []
        for t in range(len(c0)):
            v = c0[t]
            for j in np.nonzero(L[t])[0]:
                v += mpmath.mpc(complex(L[t, j])) * p[int(j)]
            out.append(v)
        return out

    def __repr__(self) -> str:
        g = ", ".join(("P" if g.projective else "C") + f"^{g.dimension}" for g in self.groups)
        return (f"PolynomialSystem({self.n_equations} equations, {self.n_variables} variables "
                f"[{g}], {len(self.term_coefficients)} terms, degrees {self.degrees.tolist()}"
                + (f", {self.n_parameters} parameters" if self.n_parameters else "") + ")")


_EXACT_TYPES = (int, Fraction, Decimal)


def _exact_number(v, where):
    """``(re, im)`` Fractions of an exact number, a float, a complex or a pair of those."""
    if isinstance(v, tuple) and len(v) == 2:
        return _exact_number(v[0], where)[0], _exact_number(v[1], where)[0]
    if isinstance(v, (complex, np.complexfloating)):
        return Fraction(float(v.real)), Fraction(float(v.imag))
    if isinstance(v, bool) or not isinstance(v, _EXACT_TYPES + (float, np.floating, np.integer)):
        raise ValueError(f"{where} must be an int, Fraction, Decimal, float, complex or (re, im) pair, "
                         f"got {type(v).__name__}")
    f = Fraction(int(v)) if isinstance(v, np.integer) else Fraction(v)
    return f, Fraction(0)


def _exact_terms(coefficients, exact, coefs):
    """The exact coefficients per term ((re, im) Fractions), or None when the doubles are exact.

    ``exact`` (per equation) is checked against the doubles ``coefs``; without it, Python
    ints, Fractions and Decimals among ``coefficients`` are kept when one of them is not a double.
    """
    name = "exact_coefficients"
    if exact is None:
        found = [v for c in coefficients if not isinstance(c, np.ndarray)
                 for v in (c if isinstance(c, (list, tuple)) else [c])]
        if not any(isinstance(v, _EXACT_TYPES) and not isinstance(v, bool) and Fraction(v) != Fraction(float(v))
                   for v in found):
            return None
        exact, name = coefficients, "coefficients"
    if len(exact) != len(coefs):
        raise ValueError(f"{name} must list {len(coefs)} equations, got {len(exact)}")
    out = []
    for k, (e, c) in enumerate(zip(exact, coefs)):
        e = list(e) if isinstance(e, (list, tuple, np.ndarray)) else [e]
        if len(e) != len(c):
            raise ValueError(f"{name}[{k}] must have {len(c)} entries, got {len(e)}")
        for t, v in enumerate(e):
            re_, im_ = _exact_number(v, f"{name}[{k}][{t}]")
            if complex(float(re_), float(im_)) != c[t]:
                raise ValueError(f"{name}[{k}][{t}] = {v!r} does not round to coefficients[{k}][{t}] = {c[t]!r}")
            out.append((re_, im_))
    return tuple(out)


def _integer_exponents(e, k) -> np.ndarray:
    """Exponents of equation ``k`` as int64, refusing values that are not integers (2.5)."""
    a = np.asarray(e)
    if a.dtype.kind in "iub":
        return a.astype(np.int64, copy=False)
    bad = None
    if a.dtype.kind == "f":
        wrong = ~np.isfinite(a) | (a != np.round(a))
        if not wrong.any():
            return a.astype(np.int64)
        bad = float(a[wrong].flat[0])
    what = f"the value {bad!r}" if bad is not None else f"dtype {a.dtype}"
    raise ValueError(f"exponents[{k}] must hold integers, got {what}")


_COMPILED: dict = {}     # _Compiled per structure (exponents, term equations, number of equations)


def _apply(V, K):
    """``V @ K`` with broadcasting of leading axes (K may carry instance axes)."""
    if K.ndim == 2:
        return V @ K
    return np.matmul(V, K)


class _Compiled:
    """Monomial tree plus maps from term coefficients to dense matrices.

    ``monomials(x)`` returns the values of every monomial of the basis, built
    level by level: each monomial of degree ``D`` is a monomial of degree
    ``D - 1`` times one variable, so a degree-``D`` system costs ``D``
    vectorised multiplications.  Values are ``V @ value_matrix(c)`` and the
    Jacobian is ``V @ jacobian_matrix(c)`` reshaped; the basis contains every
    monomial ``m - e_j`` needed for the Jacobian.
    """

    def __init__(self, term_exponents, term_equation, n_equations, extra_exponents=None):
        E = np.asarray(term_exponents, dtype=np.int64)
        self.n = n = E.shape[1]
        self.n_equations = n_equations
        rows = [E]
        if extra_exponents is not None:
            rows.append(np.asarray(extra_exponents, dtype=np.int64).reshape(-1, n))
        # derivative monomials
        for j in range(n):
            Ej = E[E[:, j] > 0].copy()
            Ej[:, j] -= 1
            rows.append(Ej)
        allrows = np.concatenate(rows, axis=0)
        index = {}
        basis = []

        def add(e):
            key = e.tobytes()
            if key not in index:
                index[key] = len(basis)
                basis.append(e.copy())
            return index[key]

        add(np.zeros(n, dtype=np.int64))
        for e in allrows:
            add(e)
        # close under the parent chain (drop the first variable with exponent > 0)
        k = 0
        while k < len(basis):
            e = basis[k]
            if e.sum() > 0:
                j = int(np.nonzero(e)[0][0])
                f = e.copy()
                f[j] -= 1
                add(f)
            k += 1
        B = np.array(basis)
        deg = B.sum(axis=1)
        order = np.argsort(deg, kind="stable")
        B = B[order]
        deg = deg[order]
        self.basis = B
        self.n_monomials = len(B)
        self._index = {e.tobytes(): i for i, e in enumerate(B)}
        self.levels = []
        for D in range(1, int(deg.max()) + 1 if len(deg) else 1):
            idx = np.nonzero(deg == D)[0]
            par, var = [], []
            for i in idx:
                j = int(np.nonzero(B[i])[0][0])
                f = B[i].copy()
                f[j] -= 1
                par.append(self._index[f.tobytes()])
                var.append(j)
            self.levels.append((idx, np.array(par, dtype=np.int64), np.array(var, dtype=np.int64)))
        self.term_monomial = self.lookup(E)
        self.term_equation = np.asarray(term_equation, dtype=np.int64)
        # Jacobian contributions: term t, variable j -> monomial E_t - e_j, factor E_tj
        jt, jj = np.nonzero(E > 0)
        Ed = E[jt].copy()
        Ed[np.arange(len(jt)), jj] -= 1
        self.jac_term = jt
        self.jac_column = self.term_equation[jt] * n + jj
        self.jac_monomial = self.lookup(Ed)
        self.jac_factor = E[jt, jj].astype(np.float64)

    def lookup(self, exps) -> np.ndarray:
        exps = np.asarray(exps, dtype=np.int64).reshape(-1, self.n)
        return np.array([self._index[e.tobytes()] for e in exps], dtype=np.int64)

    def monomials(self, x) -> np.ndarray:
        """Values of all basis monomials at ``x`` (..., n) -> (..., n_monomials)."""
        V = np.empty(x.shape[:-1] + (self.n_monomials,), dtype=np.complex128)
        V[..., 0] = 1.0
        for idx, par, var in self.levels:
            V[..., idx] = V[..., par] * x[..., var]
        return V

    def value_matrix(self, coef) -> np.ndarray:
        """Dense (..., n_monomials, n_equations) matrix from term coefficients (..., n_terms)."""
        coef = np.asarray(coef, dtype=np.complex128)
        K = np.zeros(coef.shape[:-1] + (self.n_monomials * self.n_equations,), dtype=np.complex128)
        flat = self.term_monomial * self.n_equations + self.term_equation
        _scatter_add(K, flat, coef)
        return K.reshape(coef.shape[:-1] + (self.n_monomials, self.n_equations))

    def jacobian_matrix(self, coef) -> np.ndarray:
        """Dense (..., n_monomials, n_equations * n) matrix of the Jacobian."""
        coef = np.asarray(coef, dtype=np.complex128)
        width = self.n_equations * self.n
        K = np.zeros(coef.shape[:-1] + (self.n_monomials * width,), dtype=np.complex128)
        flat = self.jac_monomial * width + self.jac_column
        _scatter_add(K, flat, coef[..., self.jac_term] * self.jac_factor)
        return K.reshape(coef.shape[:-1] + (self.n_monomials, width))


def _scatter_add(K, flat, values):
    """``K[..., flat] += values`` with repeated indices summed, vectorised over leading axes."""
    lead = K.shape[:-1]
    K2 = K.reshape(-1, K.shape[-1])
    V2 = np.broadcast_to(values, lead + values.shape[-1:]).reshape(-1, values.shape[-1])
    order = np.argsort(flat, kind="stable")
    f = flat[order]
    uniq, start = np.unique(f, return_index=True)
    sums = np.add.reduceat(V2[:, order], start, axis=1) if len(f) else V2[:, :0]
    K2[:, uniq] += sums
    K[...] = K2.reshape(K.shape)


def structure_key(term_exponents, term_equation, n_equations, groups) -> tuple:
    """:meth:`PolynomialSystem._structure_key` of a system with these term arrays and groups."""
    return (term_exponents.shape, term_exponents.tobytes(), term_equation.tobytes(), int(n_equations),
            tuple((g.indices, g.projective) for g in groups))
