"""Homogenisation, patches and the straight-line (gamma-trick) homotopy.

The tracker works in *working coordinates*: every group of variables is
projective.  An affine group ``x_g`` gets a homogenising coordinate ``h_g``
(a solution with ``h_g -> 0`` is at infinity); a projective group stays as it
is.  The compiled tracker adds one *moving orthogonal patch* per group
(``conj(x_g) . x_g = 1`` at the unit-norm predicted point of every step), so
that paths diverging in affine space stay bounded without a fixed chart;
random complex patches ``a_g . x_g = 1`` (Rev App. C: "m linear
non-homogeneous equations, one in each subset of the variables") fix the
scale of the start roots and of :meth:`StraightLineHomotopy.evaluate`.

The homotopy from a start system ``G`` with known roots to the target ``F`` is

``H(x, t) = (1 - t) F(x) + t gamma G(x)``,  t from 1 to 0,

with ``gamma`` random on the unit circle (the gamma trick: for all but
finitely many ``gamma`` no path meets a singularity for ``t`` in (0, 1]).
This is Rev App. C's ``lambda f + c (1 - lambda) g`` with ``t = 1 - lambda``.
Every coefficient is affine in ``t``: the terms of ``F`` and ``G`` are merged
into one list (:class:`HomotopyStructure`, compiled once per structure) with
coefficients ``c(t) = a + t delta`` per instance, ``delta = gamma b - a``.

A *parameter homotopy* (Morgan-Sommese coefficient-parameter continuation)
between two members ``F(x; p0)`` and ``F(x; p1)`` of a family whose
coefficients depend affinely on ``p`` is the same object with
``G = F(.; p0)``: since the coefficients are affine in ``p``,
``(1 - t) F(x; p1) + t gamma F(x; p0) = ((1 - t) + t gamma) F(x; p(s))``
with ``p(s) = (1 - s) p1 + s p0`` and ``s = t gamma / ((1 - t) + t gamma)``,
a complex path in parameter space that avoids the discriminant.

Everything here is batched over instances: coefficient arrays have a
leading axis ``N`` (or 1, shared) and points the shape ``(N, P, n)``.

References
----------
B.K.P. Horn, "Relative Orientation Revisited", 1990, App. C, eqs. (82)-(83).
A.P. Morgan and A.J. Sommese, "Coefficient-parameter polynomial continuation",
Appl. Math. Comput. 29 (1989).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from functools import cached_property

import numpy as np

from .system import PolynomialSystem, VariableGroup, structure_key

_EPS = float(np.finfo(float).eps)

__all__ = ["WorkingSystem", "homogenize", "random_patches", "random_gamma", "HomotopyStructure",
           "homotopy_structure", "StraightLineHomotopy"]


@dataclass
class WorkingSystem:
    """A system rewritten in homogeneous working coordinates.

    Attributes
    ----------
    system : PolynomialSystem
        Multihomogeneous in ``groups``; its variables are the original ones
        followed by the homogenising coordinates.
    groups : tuple of tuple of int
        Working groups (all projective).
    original : PolynomialSystem
        The system as the user gave it.
    homogenizer : tuple of int
        For each working group, the index of its homogenising coordinate, or
        -1 for a group that was projective from the start.
    original_groups : tuple of int
        For each working group, the original groups it holds.
    """

    system: PolynomialSystem
    groups: tuple
    original: PolynomialSystem
    homogenizer: tuple
    added_equations: int = 0

    @property
    def n(self) -> int:
        return self.system.n_variables

    @property
    def dimensions(self):
        return [len(g) - 1 for g in self.groups]

    @cached_property
    def degrees(self) -> np.ndarray:
        """Degree of each working equation in each working group."""
        return self.system.group_degrees([VariableGroup(g, True) for g in self.groups])

    @cached_property
    def max_degree(self) -> int:
        """Largest total degree of a working equation."""
        return int(self.system.degrees.max()) if self.system.n_equations else 0

    def to_original(self, X) -> np.ndarray:
        """Map working points (..., n) to original coordinates (..., n_original).

        Affine groups are divided by their homogenising coordinate (giving
        inf/nan-free huge values for points at infinity is avoided: the caller
        should check :meth:`infinity_measure` first); projective groups keep
        their patch-normalised homogeneous coordinates.
        """
        X = np.asarray(X)
        out = np.array(X[..., :self.original.n_variables], copy=True)
        if self._dehomogenized:
            with np.errstate(divide="ignore", invalid="ignore"):
                for orig, h in self._dehomogenized:
                    out[..., orig] = X[..., orig] / X[..., h, None]
        return out

    @cached_property
    def _dehomogenized(self):
        """(original variables, homogenising coordinate) of each affine working group."""
        n0 = self.original.n_variables
        return tuple((np.array([i for i in idx if i < n0], dtype=np.intp), self.homogenizer[g])
                     for g, idx in enumerate(self.groups) if self.homogenizer[g] >= 0)

    @property
    def infinity(self):
        """:meth:`infinity_measure` when the system has affine groups, else None: without a
        homogenising coordinate no path can diverge (the solve pipeline then tracks straight to
        ``t = 0``, without the valuation waypoints)."""
        return self.infinity_measure if any(g >= 0 for g in self.homogenizer) else None

    def infinity_measure(self, X) -> np.ndarray:
        """``min_g |h_g| / ||x_g||`` over affine groups (inf if there are none; NaN for the
        non-finite endpoints of failed paths, which no comparison counts as at infinity)."""
        X = np.asarray(X)
        out = None
        with np.errstate(invalid="ignore", over="ignore"):
            for idx, h in self._affine_groups:
                x = X[..., idx]
                nrm = np.sqrt(np.add.reduce((x.conj() * x).real, axis=-1))   # np.linalg.norm's own sums
                m = np.abs(X[..., h]) / np.maximum(nrm, 1e-300)
                out = m if out is None else np.minimum(out, m)     # (min(inf, m) is m, NaN too)
        return np.full(X.shape[:-1], np.inf) if out is None else out

    @cached_property
    def _affine_groups(self):
        """(indices, homogenising coordinate) of the working groups that were affine."""
        return tuple((np.array(idx), self.homogenizer[g]) for g, idx in enumerate(self.groups)
                     if self.homogenizer[g] >= 0)

    @cached_property
    def _affine_spec(self) -> np.ndarray:
        """:attr:`_affine_groups` for the compiled tracker's checkpoint: per group its homogenising
        coordinate, its size and its indices, in one int64 array."""
        return np.array([v for idx, h in self._affine_groups for v in (h, len(idx), *idx)], dtype=np.int64)

    def scaled_quality(self, X):
        """Residual and condition number of endpoints, free of the scale of the variables.

        The point is taken in the affine chart of its affine groups (each
        homogenising coordinate 1) and at unit norm in its projective groups.
        Each equation is divided by its *term scale* ``S_k = sum_t |c_t z^e_t|``
        (the size of the terms whose rounding makes up a computed residual)
        and the columns of each group are multiplied by the group's norm
        ``||z_g||``; projective groups add the row ``conj(z_g) / ||z_g||``
        (their tangent space).  Both numbers are unchanged when a group's
        variables are scaled, ``x = alpha y``: a root of the Wilkinson
        polynomial is as well conditioned here as after ``x = 10 y``, while
        the condition at the unit-norm homogeneous representative grows with
        ``max |x|`` to the degree.

        Parameters
        ----------
        X : ndarray (..., n)
            Working coordinates (any scaling per group).

        Returns
        -------
        relative_residual : ndarray (...)
            ``max_k |F_k(z)| / S_k`` (1 where every term vanishes; NaN for non-finite points).
        relative_condition : ndarray (...)
            ``||Js^-1||_2`` of the scaled Jacobian ``Js``: the relative error of
            the root per unit relative perturbation of the equations (inf if
            singular; ``||Js||_2`` is at most the degree times ``sqrt(n)``, so this
            is the condition number of ``Js`` up to that factor).

        References
        ----------
        N.J. Higham, *Accuracy and Stability of Numerical Algorithms*, 2nd ed., SIAM 2002,
        §7.2 (componentwise relative condition and residual of a nonlinear equation's linearisation).
        """
        X = np.asarray(X, dtype=np.complex128)
        lead = X.shape[:-1]
        with np.errstate(all="ignore"):
            Z, finite = self._chart_point(X.reshape(-1, X.shape[-1]))
            F, Js, S, _, ok = self._scaled_jacobian(Z)
            rel_res = (np.abs(F) / S).max(axis=-1, initial=0.0)
            smin = np.zeros(len(Z))
            if ok.any():
                smin[ok] = np.linalg.svd(Js[ok], compute_uv=False)[:, -1]
            cond = np.where(smin > 0, 1.0 / np.where(smin > 0, smin, 1.0), np.inf)
        rel_res = np.where(finite, rel_res, np.nan)
        cond = np.where(finite & np.isfinite(cond), cond, np.inf)
        return rel_res.reshape(lead), cond.reshape(lead)

    def root_excess(self, X, accuracy) -> np.ndarray:
        """How far endpoints are from being roots known to a relative ``accuracy``.

        If ``z`` (in the chart of :meth:`scaled_quality`) is within ``r`` of a
        root ``z*`` in every free coordinate (the homogenising ones are 1 in the chart), Taylor's formula about ``z`` gives for
        every equation ``F_k(z) = -J_k(z) (z* - z) - R_k`` with the remainder
        ``|R_k| <= B2_k(z, r) = sum_t |c_t| ((|z| + r)**e_t - |z|**e_t - sum_j e_tj |z|**(e_t - u_j) r)``
        (the terms of order two and more of ``(z + d)**e`` with ``|d_j| <= r``), so
        ``|F_k(z)| <= sum_j |J_kj(z)| r + B2_k``.  With ``r = accuracy (1 + ||z||)``
        and rounding allowances ``64 eps S_k`` for the evaluation of ``F`` (``S_k``
        the term scale) and ``64 eps B1_k`` for that of ``J`` (``B1_k`` the first-order
        terms' sizes), the returned ``max_k |F_k(z)| / (sum_j |J_kj| r + B2_k + 64 eps (B1_k + S_k))``
        is at most 1 for a point that is what it claims to be; a value above 1
        proves it is not within ``r`` of any root.  Unlike the relative residual,
        this holds at roots where every term vanishes (a root at the origin).

        The first-order part is the Jacobian's own, with the cancellations of its
        terms: at the midpoint of two simple roots ``d`` apart (the limit a Cauchy
        endgame gives for two paths whose loops still enclose the branch point where
        they meet) the derivative vanishes but the residual is of order ``d**2``,
        which the sum of the first-order terms' sizes, ``B1``, would hide
        (``(x - 1e6) (x - 1e6 - 10) (x + 1)``: residual 2.5e7 at the midpoint, ``B1 r``
        8e9 at the accuracy 1e-9, ``J r`` 0.025).

        Parameters
        ----------
        X : ndarray (k, n)
            Working coordinates.
        accuracy : ndarray (k,) or float
            Relative accuracy of each point (e.g. the agreement of the Cauchy
            endgame's last two estimates).

        Returns
        -------
        ndarray (k,)  (inf for non-finite points)
        """
        X = np.asarray(X, dtype=np.complex128)
        eps = np.finfo(float).eps
        with np.errstate(all="ignore"):
            Z, finite = self._chart_point(X)
            F, J, S, _ = self._chart_system(Z)
            r = np.broadcast_to(np.asarray(accuracy, dtype=float), (len(Z),)) * \
                (1.0 + np.linalg.norm(Z[:, self._free], axis=-1))
            s = self.system
            az = np.abs(Z)
            E = s.term_exponents
            free = np.asarray(self._free)
            rz = r[:, None] * free          # (the homogenising coordinates are 1 in the chart: exact)
            first = np.zeros((len(Z), E.shape[0]))          # sum_j |c_t| e_tj |z|**(e_t - u_j) r, per term
            for j in np.nonzero(E.any(axis=0) & free)[0]:
                Ej = E.copy()
                Ej[:, j] = np.maximum(Ej[:, j] - 1, 0)
                first += E[:, j] * self._term_sizes(az, Ej)
            first *= r[:, None]
            higher = np.maximum(self._term_sizes(az + rz) - self._term_sizes(az) - first, 0.0)
            B1, B2 = np.zeros_like(S), np.zeros_like(S)
            np.add.at(B1.T, s.term_equation, first.T)
            np.add.at(B2.T, s.term_equation, higher.T)
            m = s.n_equations
            Jr = np.abs(J[:, :m, :]).sum(axis=-1) * r[:, None]
            out = (np.abs(F) / (Jr + B2 + 64 * eps * (B1 + S))).max(axis=-1, initial=0.0)
        return np.where(finite & np.isfinite(out), out, np.inf)

    def chart_newton(self, X, iterations: int = 4) -> np.ndarray:
        """Newton's method on the target system in the chart of :meth:`scaled_quality`.

        The unit-norm homogeneous representative limits a computed root to
        ``eps`` times the condition number there, which grows with the
        scale of the variables; in the affine chart the limit is ``eps``
        times the scale-free condition number.  Iterations stop early when
        a correction is below ``4 eps`` relative to the point.

        Parameters
        ----------
        X : ndarray (k, n)
            Working coordinates of points near roots.
        iterations : int

        Returns
        -------
        ndarray (k, n)
            The refined points, every group of unit norm.
        """
        X = np.asarray(X, dtype=np.complex128)
        with np.errstate(all="ignore"):
            Z, finite = self._chart_point(X)
            keep = self._free
            live = finite.copy()
            for _ in range(iterations):
                if not live.any():
                    break
                F, Jc, _, _ = self._chart_system(Z[live], scales=False)
                rhs = np.zeros(Jc.shape[:2], dtype=np.complex128)
                rhs[:, :F.shape[1]] = -F
                try:
                    d = np.linalg.solve(Jc, rhs[..., None])[..., 0]
                except np.linalg.LinAlgError:       # a singular chart Jacobian: keep the points
                    break
                zl = Z[live]
                zl[:, keep] += d
                Z[live], _ = self._chart_point(zl)
                small = np.linalg.norm(d, axis=-1) <= 4 * np.finfo(float).eps * np.linalg.norm(zl[:, keep], axis=-1)
                live[np.nonzero(live)[0][small | ~np.isfinite(d).all(axis=-1)]] = False
            out = np.where(finite[:, None], Z, X)
            for idx in self.groups:
                idx = list(idx)
                out[:, idx] /= np.linalg.norm(out[:, idx], axis=-1, keepdims=True)
        return out

    def on_positive_dimensional(self, X, offset: float = 1e-2, iterations: int = 12) -> np.ndarray:
        """Which (singular) roots lie on a positive-dimensional solution component.

        A local dimension test by a moving slice.  At a root ``z`` let ``v`` be
        the right singular vector of the smallest singular value of the
        scaled chart Jacobian (see :meth:`scaled_quality`): the tangent of a
        component through ``z``.  Gauss-Newton on the system together with the
        hyperplane ``v^H (u - p) = 0`` through ``p = z + offset ||z|| v``, from
        ``p``, finds a solution on that hyperplane when a curve (or more) of solutions passes
        through ``z``; at an isolated root the least-squares point keeps a
        residual of the order of ``offset**c`` (``c`` the order of contact of
        the system with the line, 2 for a double root).  A root is on a
        component when Gauss-Newton ends at a relative residual below 1e-11,
        at least ``offset ||z|| / 2`` from ``z``.  With a single unknown
        nothing is positive-dimensional.  (An isolated root whose contact
        order exceeds about 5 leaves a residual below the threshold too and
        would be taken for a component point.)

        Parameters
        ----------
        X : ndarray (k, n)
            Working coordinates of roots.
        offset : float
            Relative distance of the hyperplane from the root. Default 1e-2.
        iterations : int
            Gauss-Newton iterations. Default 12.

        Returns
        -------
        ndarray of bool (k,)

        References
        ----------
        D.J. Bates, J.D. Hauenstein, C. Peterson, A.J. Sommese, "A numerical local
        dimension test for points on the solution set of a system of polynomial
        equations", SIAM J. Numer. Anal. 47 (2009) (local dimension by slicing);
        A.J. Sommese, C.W. Wampler, *The Numerical Solution of Systems of Polynomials*,
        World Scientific 2005, ch. 13 (slices through components).
        """
        X = np.asarray(X, dtype=np.complex128)
        keep = self._free
        out = np.zeros(len(X), dtype=bool)
        if keep.sum() - sum(1 for h in self.homogenizer if h < 0) < 2 or len(X) == 0:
            return out
        # the same points again (the solve pipeline asks about its singular ends twice): the answer
        # of the last call
        key = (X.shape, X.tobytes(), float(offset), int(iterations))
        last = self.__dict__.get("_positive_dimensional")
        if last is not None and last[0] == key:
            return last[1].copy()
        out = self._on_positive_dimensional(X, offset, iterations)
        self.__dict__["_positive_dimensional"] = (key, out.copy())
        return out

    def _on_positive_dimensional(self, X, offset, iterations):
        with np.errstate(all="ignore"):
            Z0, finite = self._chart_point(X)
            F, Js, S, cols, ok = self._scaled_jacobian(Z0)
            finite &= ok
            out = np.zeros(len(X), dtype=bool)
            if finite.any():
                out[finite] = self._slice_solves(Z0[finite], _null_direction(Js[finite], cols[finite]),
                                                 offset, iterations)
            # where a coordinate vanishes along the component (x = 0 on the line of x (x - 1),
            # x (y - 1), reached as x ~ 1e-28), the equations in their own scale make the point
            # look isolated and their flattest direction is not the tangent; the Jacobian rows
            # in their own norm give it
            rest = np.nonzero(finite & ~out)[0]
            if len(rest):
                _, Jc, _, _ = self._chart_system(Z0[rest], scales=False)
                Jr = Jc * cols[rest][:, None, :]
                Jr /= np.where((rn := np.linalg.norm(Jr, axis=-1, keepdims=True)) > 0, rn, 1.0)
                good = np.isfinite(Jr).all(axis=(1, 2))
                if good.any():
                    out[rest[good]] = self._slice_solves(Z0[rest[good]], _null_direction(Jr[good], cols[rest[good]]),
                                                         offset, iterations)
            # where components cross (x y = 0 twice, at 0) every direction is flat and the one
            # found bisects the lines: on its slice the start point is a critical point of the
            # equations, where Gauss-Newton stalls; a fixed generic direction (the random slice of
            # Bates et al.) meets each component at a regular point
            rest = np.nonzero(finite & ~out)[0]
            if len(rest):
                w = _generic_direction(int(self._free.sum()))
                out[rest] = self._slice_solves(Z0[rest], np.broadcast_to(w, (len(rest), len(w))), offset, iterations)
        return out

    def _slice_solves(self, Z0, v, offset, iterations):
        """Gauss-Newton on the system and the hyperplane through ``p = z + offset ||z|| v``
        normal to ``v``, from ``p`` (chart points Z0 (k, n), unit directions v (k, n')): whether it
        ends at a solution on that hyperplane (relative residual at its own scale, or, away
        from the origin of the chart, at the unit-norm representative, below 1e-11, the latter
        with a relative residual within ``sqrt(eps)`` where coordinates zero to rounding count
        at that level), at least ``offset ||z|| / 2`` from ``z``."""
        keep = self._free
        u0 = Z0[:, keep]
        size = np.linalg.norm(u0, axis=-1)
        # the unit-norm residual tells a solution only where the slice's offset is a fair part
        # of the unit-norm representative (near the origin of the chart every point has a tiny
        # one): near the origin the offset is taken relative to the representative's norm instead
        # (where x y = 0 twice meets at 0, the relative residual of a monomial is 1 on its lines)
        size = np.maximum(size, 0.1 * np.linalg.norm(Z0, axis=-1))
        p = u0 + offset * size[:, None] * v
        Z = Z0.copy()
        Z[:, keep] = p                                  # off the singular point itself
        Z, _ = self._chart_point(Z)
        m = self.system.n_equations
        live = np.ones(len(Z), dtype=bool)      # points whose Gauss-Newton has not converged
        for _ in range(iterations):
            if not live.any():
                break
            F, Jc, S, _ = self._chart_system(Z)
            u = Z[:, keep]
            A = np.concatenate([Jc, np.conj(v)[:, None, :]], axis=1)
            b = np.zeros(A.shape[:2], dtype=np.complex128)
            b[:, :m] = -F
            b[:, -1] = -np.einsum("ki,ki->k", np.conj(v), u - p)
            A[:, :m] /= S[..., None]                    # the equations in their own scale
            b[:, :m] /= S
            Ah = np.conj(np.swapaxes(A, 1, 2))
            try:
                d = np.linalg.solve(Ah @ A, (Ah @ b[..., None]))[..., 0]
            except np.linalg.LinAlgError:
                break
            # a converged point stays (a step at the rounding level of its coordinates, or one
            # that is not finite: on x y = 0 the step halves y's exponent each time, down to an
            # underflow of the term scales that would throw the point away)
            step = np.linalg.norm(d, axis=-1)
            ok = np.isfinite(step)
            go = live & ok
            Zn = Z.copy()
            Zn[np.ix_(go, keep)] = u[go] + d[go]
            Zn, _ = self._chart_point(Zn)
            Z = np.where(go[:, None], Zn, Z)
            live = go & (step > 4 * _EPS * np.linalg.norm(u, axis=-1))
        F, _, S, _ = self._chart_system(Z)
        rr = (np.abs(F) / S).max(axis=-1, initial=0.0)
        rh = self._unit_norm_residual(Z, F)
        # the unit-norm residual is not free of the variables' scale: a point far out in the chart
        # has a tiny one (the slice point 1e4 from the double root of (x - 1e6)**2, y = 1 has
        # 1e-16, and a relative residual of 2.5e-5); it counts only where the relative residual
        # with the coordinates that are zero to rounding counted at that level (floor) is within
        # half the digits too (on the lines of x y = 0 it is at the rounding level)
        rf = (np.abs(F) / self._chart_system(Z, floor=True)[2]).max(axis=-1, initial=0.0)
        moved = np.linalg.norm(Z[:, keep] - u0, axis=-1) >= 0.5 * offset * size
        return moved & (((rr <= 1e-11) & np.isfinite(rr))
                        | ((rh <= 1e-11) & np.isfinite(rh) & (rf <= np.sqrt(_EPS))))

    def _unit_norm_residual(self, Z, F):
        """``max_k |F_k| / ||c_k||`` at the unit-norm representative of chart points Z (k, n)
        whose values are F (k, m): each equation is homogeneous of a degree ``d_kg`` in each group
        ``g``, so dividing by ``prod_g ||z_g||^d_kg`` evaluates it there."""
        s = self.system
        deg = s.group_degrees()                                             # (m, groups)
        norms = np.stack([np.linalg.norm(Z[:, list(g)], axis=-1) for g in self.groups], axis=-1)
        cnorm = np.sqrt(np.bincount(s.term_equation, np.abs(s.term_coefficients) ** 2, minlength=len(deg)))
        with np.errstate(all="ignore"):
            return (np.abs(F) / (np.exp(np.log(norms) @ deg.T) * cnorm)).max(axis=-1, initial=0.0)

    @cached_property
    def _free(self) -> np.ndarray:
        """The working coordinates that are unknowns in the chart (all but the homogenisers)."""
        keep = np.ones(self.n, dtype=bool)
        keep[[h for h in self.homogenizer if h >= 0]] = False
        return keep

    def _scaled_jacobian(self, Z):
        """At chart points Z (k, n): F, the scaled chart Jacobian ``Js`` (equation rows divided by
        their term scales, columns times their groups' norms), S, the column scales, and which
        points have a finite ``Js`` (an SVD needs that)."""
        F, Jc, S, cols = self._chart_system(Z)
        Js = Jc * cols[:, None, :]
        Js[:, :S.shape[1]] /= S[..., None]
        return F, Js, S, cols, np.isfinite(Js).all(axis=(1, 2))

    def _term_sizes(self, A, exponents=None):
        """``|c_t| prod_j a_j**e_tj`` for magnitudes A (k, n): (k, T), by one product of logarithms
        (no (k, T, n) array; a zero magnitude is taken as 1e-300, so its powers vanish and its
        zeroth power is 1); ``exponents`` (T, n) in place of the terms' own."""
        s = self.system
        e = s.term_exponents if exponents is None else exponents
        with np.errstate(over="ignore"):
            return np.abs(s.term_coefficients) * np.exp(np.log(np.maximum(A, 1e-300)) @ e.T)

    def _chart_point(self, X):
        """Points (k, n) in the chart: homogenising coordinates 1, projective groups of unit
        norm; and which are finite (the others are set to 1)."""
        Z = np.array(X, dtype=np.complex128, copy=True)
        for g, idx in enumerate(self.groups):
            idx = list(idx)
            h = self.homogenizer[g]
            Z[:, idx] /= Z[:, [h]] if h >= 0 else np.linalg.norm(Z[:, idx], axis=-1, keepdims=True)
        finite = np.isfinite(Z).all(axis=-1)
        Z[~finite] = 1.0
        return Z, finite

    def _chart_system(self, Z, scales=True, floor=False):
        """At chart points Z (k, n): values F (k, m), the square chart Jacobian (k, m + p, n')
        with a row ``conj(z_g)`` per projective group, the term scales S (k, m) and the column
        scales (k, n') (the norm of each column's affine group, 1 for projective groups); S is
        None when ``scales`` is False.  ``floor``: every coordinate counts in S at least at eps
        times its group's norm (below that it is zero to rounding), not only those exactly 0."""
        s = self.system
        F, J = s.evaluate_and_jacobian(Z)
        cols = np.ones((len(Z), self.n))
        rows = [J]
        for g, idx in enumerate(self.groups):
            idx = list(idx)
            h = self.homogenizer[g]
            if h >= 0:
                rest = [i for i in idx if i != h]
                cols[:, rest] = np.linalg.norm(Z[:, rest], axis=-1, keepdims=True)
            else:
                row = np.zeros((len(Z), 1, self.n), dtype=np.complex128)
                row[:, 0, idx] = np.conj(Z[:, idx])
                rows.append(row)
        S = None
        if scales:
            # a coordinate that is exactly 0 is known to eps times its group's norm: its terms
            # count at that size (an equation all of whose terms vanish there, like x (x - 1)
            # at x = 0 on a solution curve, keeps a finite scale and Jacobian row)
            A = np.abs(Z)
            A = np.where(A > (np.finfo(float).eps * cols if floor else 0.0), A, np.finfo(float).eps * cols)
            S = np.zeros((len(Z), s.n_equations))
            np.add.at(S.T, s.term_equation, self._term_sizes(A).T)
            S = np.where(S > 0, S, 1.0)
        keep = self._free
        return F, np.concatenate(rows, axis=1)[:, :, keep], S, cols[:, keep]


def _generic_direction(n):
    """A fixed unit complex direction of C^n with no special relation to any system (the same in
    every call: drawn from a constant seed; no generator is kept)."""
    rng = np.random.default_rng(0x5EED)
    w = rng.standard_normal(n) + 1j * rng.standard_normal(n)
    return w / np.linalg.norm(w)


def _null_direction(J, cols):
    """The right singular vector of the smallest singular value of each J (k, r, n') in
    column-scaled coordinates (``cols`` (k, n'), the columns' scales), unscaled to unit length."""
    v = np.conj(np.linalg.svd(J)[2][:, -1, :]) * cols
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


#: The start systems (``mode`` of :func:`homogenize`, ``start_system`` of :func:`~homotopy.solve`).
MODES = ("multihomogeneous", "total_degree")


def _not_square(system) -> str:
    """Why ``system`` is not square, with a hint when its equations are homogeneous in an
    affine group (their solutions are then lines through 0, not isolated points)."""
    msg = (f"system must be square: {system.n_equations} equations for a solution space of dimension "
           f"{sum(g.dimension for g in system.groups)}")
    for j, g in enumerate(system.groups):
        if g.projective or len(g.indices) < 2:
            continue
        trial = list(system.groups)
        trial[j] = VariableGroup(g.indices, True)
        try:
            system.with_groups(trial)          # raises unless every equation is homogeneous in g
        except ValueError:
            continue
        names = ", ".join(system.variables[i] for i in g.indices)
        msg += (f"; the equations are homogeneous in the variables ({names}) of an affine group, "
                f"so their solutions are lines through 0: declare those variables a projective "
                f"group, VariableGroup({g.indices}, projective=True), to count them up to scale")
        break
    return msg


def homogenize(system: PolynomialSystem, mode: str = "multihomogeneous", rng=None) -> WorkingSystem:
    """Rewrite a system in homogeneous working coordinates.

    Parameters
    ----------
    system : PolynomialSystem
        Square: ``n_equations`` equals the sum of the group dimensions.
    mode : {"multihomogeneous", "total_degree"}
        ``"multihomogeneous"`` keeps the system's groups (affine groups get a
        homogenising coordinate each).  ``"total_degree"`` treats all
        variables as one affine group: each projective group is first
        dehomogenised by a random complex linear equation ``a_g . x_g = 1``
        added to the system (so ``P^3 x P^3`` becomes ``C^8`` with two extra
        linear equations and the total-degree bound ``2^6 = 64``).
    rng : numpy.random.Generator, optional
        Needed for ``"total_degree"`` with projective groups.

    Returns
    -------
    WorkingSystem

    Examples
    --------
    >>> from homotopy import parse_system
    >>> ws = homogenize(parse_system(["x^2 + y - 3", "x*y - 2"], "x, y"))
    >>> ws.n, [len(g) for g in ws.groups]          # x, y and the homogenising coordinate
    (3, [3])
    """
    if mode not in MODES:
        raise ValueError(f"mode must be 'multihomogeneous' or 'total_degree', got {mode!r}")
    if not system.is_square:
        raise ValueError(_not_square(system))
    plan = _working_plan(system, mode)
    coef = system.term_coefficients
    L = system.term_parameter_coefficients
    exact = system.exact_coefficients
    if plan.extra_groups:                  # total degree: dehomogenise projective groups at random
        if rng is None:
            raise ValueError("rng: needed to dehomogenise projective groups")
        extra = []
        for size in plan.extra_groups:
            a = rng.standard_normal(size) + 1j * rng.standard_normal(size)
            extra.append(np.concatenate([a, [-1.0]]))
        coef = np.concatenate([coef] + extra)
        L = np.concatenate([L, np.zeros((len(coef) - len(L), L.shape[1]), dtype=np.complex128)], axis=0)
        if exact is not None:              # the added rows are exactly their doubles
            exact = exact + tuple((Fraction(float(c.real)), Fraction(float(c.imag)))
                                  for c in coef[len(exact):])
    coef = coef[plan.order]
    L = L[plan.order]
    if exact is not None:
        exact = tuple(exact[i] for i in plan.order)
    ws = PolynomialSystem._from_terms(plan.exponents, plan.equation, coef, plan.n_equations,
                                      plan.vgroups, variables=list(system.variables) + plan.extra_names,
                                      term_parameter_coefficients=L, parameters=system.parameters,
                                      exact_coefficients=exact)
    out = WorkingSystem(system=ws, groups=plan.groups, original=system, homogenizer=plan.homogenizer,
                        added_equations=len(plan.extra_groups))
    out.__dict__["degrees"] = plan.degrees     # (the cached property, from the structure's plan)
    out.__dict__["_plan"] = plan               # (keys the caches of the start systems' set-up)
    ws.__dict__["_skey"] = plan.key
    return out


@dataclass(frozen=True)
class _WorkingPlan:
    """The coefficient-free part of :func:`homogenize` for one system structure (cached)."""

    exponents: np.ndarray      # (T', n) working exponents, terms grouped by equation
    equation: np.ndarray       # (T',)
    order: np.ndarray          # (T',) original (and added) term of each working term
    n_equations: int
    groups: tuple
    vgroups: tuple
    homogenizer: tuple
    extra_groups: tuple        # sizes of the projective groups dehomogenised at random
    extra_names: list
    degrees: np.ndarray        # (n_equations, n_groups) WorkingSystem.degrees, read-only
    key: tuple                 # the working system's structure key (PolynomialSystem._structure_key)


_WORKING_PLANS: dict = {}


def _working_plan(system, mode) -> _WorkingPlan:
    key = (mode,) + system._structure_key()
    plan = _WORKING_PLANS.get(key)
    if plan is not None:
        return plan
    E = system.term_exponents
    eq = system.term_equation
    n0 = system.n_variables
    extra_groups = []
    if mode == "total_degree":
        groups0 = [VariableGroup(tuple(range(n0)), False)]
        extra_e, extra_eq = [], []
        k = system.n_equations
        for g in system.groups:
            if g.projective:
                for j in g.indices:
                    e = np.zeros(n0, dtype=np.int64)
                    e[j] = 1
                    extra_e.append(e)
                    extra_eq.append(k)
                extra_e.append(np.zeros(n0, dtype=np.int64))
                extra_eq.append(k)
                extra_groups.append(len(g.indices))
                k += 1
        if extra_e:
            E = np.concatenate([E, np.array(extra_e)], axis=0)
            eq = np.concatenate([eq, np.array(extra_eq)])
    else:
        groups0 = list(system.groups)
    n_eq = system.n_equations + len(extra_groups)
    n_aff = sum(1 for g in groups0 if not g.projective)
    n = n0 + n_aff
    Ew = np.zeros((E.shape[0], n), dtype=np.int64)
    Ew[:, :n0] = E
    groups, homog = [], []
    h = n0
    for g in groups0:
        idx = list(g.indices)
        if g.projective:
            groups.append(tuple(idx))
            homog.append(-1)
            continue
        deg_t = E[:, idx].sum(axis=1)
        deg_eq = np.zeros(n_eq, dtype=np.int64)
        np.maximum.at(deg_eq, eq, deg_t)
        Ew[:, h] = deg_eq[eq] - deg_t
        groups.append(tuple(idx) + (h,))
        homog.append(h)
        h += 1
    order = np.argsort(eq, kind="stable")
    vgroups = tuple(VariableGroup(g, True) for g in groups)
    # the working system is multihomogeneous in its groups: check once, as the constructor would
    check = PolynomialSystem([Ew[eq == k] for k in range(n_eq)], [np.ones(int((eq == k).sum())) for k in range(n_eq)],
                             groups=vgroups)
    degrees = check.group_degrees()
    degrees.flags.writeable = False
    plan = _WorkingPlan(exponents=Ew[order], equation=eq[order], order=order, n_equations=n_eq,
                        groups=tuple(groups), vgroups=vgroups, homogenizer=tuple(homog),
                        extra_groups=tuple(extra_groups), extra_names=[f"h{j}" for j in range(n_aff)],
                        degrees=degrees, key=structure_key(Ew[order], eq[order], n_eq, vgroups))
    if len(_WORKING_PLANS) > 256:
        _WORKING_PLANS.clear()
    _WORKING_PLANS[key] = plan
    return plan


def random_patches(groups, n, rng) -> np.ndarray:
    """Random complex patch rows, shape (n_groups, n), unit norm per group.

    Examples
    --------
    >>> A = random_patches([(0, 1), (2, 3, 4)], 5, np.random.default_rng(0))
    >>> A.shape, np.allclose(np.linalg.norm(A, axis=1), 1.0), bool(A[0, 2:].any())
    ((2, 5), True, False)
    """
    A = np.zeros((len(groups), n), dtype=np.complex128)
    for g, idx in enumerate(groups):
        a = rng.standard_normal(len(idx)) + 1j * rng.standard_normal(len(idx))
        A[g, list(idx)] = a / np.sqrt(a.real.dot(a.real) + a.imag.dot(a.imag))     # a / np.linalg.norm(a)
    return A


def random_gamma(rng) -> complex:
    """A random point on the unit circle (the gamma trick).

    Examples
    --------
    >>> g = random_gamma(np.random.default_rng(0))
    >>> bool(abs(abs(g) - 1.0) < 1e-15), g == random_gamma(np.random.default_rng(0))
    (True, True)
    """
    return complex(np.exp(2j * np.pi * rng.random()))


@dataclass(frozen=True)
class HomotopyStructure:
    """The coefficient-free structure of ``(1 - t) F + t gamma G`` in working coordinates.

    The terms of ``F`` and ``G`` are merged: a term ``(equation, exponent)``
    that occurs in both is one term whose coefficient is affine in ``t``.

    Attributes
    ----------
    program : homotopy._core_ext.Program
        The compiled evaluator (monomial tree, terms, Jacobian entries).
    exponents : ndarray of int (U, n)
    equation : ndarray of int (U,)
    groups : tuple of tuple of int
        Working variable groups, all projective.
    group_of : ndarray of int (n,)
    target_index, start_index : ndarray of int
        Position in the merged term list of each term of ``F`` and of ``G``.
    """

    program: object
    exponents: np.ndarray
    equation: np.ndarray
    groups: tuple
    group_of: np.ndarray
    target_index: np.ndarray
    start_index: np.ndarray
    target_unique: bool
    start_unique: bool

    @property
    def n(self) -> int:
        return self.exponents.shape[1]

    @property
    def n_equations(self) -> int:
        return self.program.m

    @property
    def n_terms(self) -> int:
        return len(self.equation)

    @cached_property
    def _in_place(self):
        """Whether the target's and the start's terms are the merged ones, in order."""
        U = len(self.equation)
        return tuple(bool(len(i) == U and np.array_equal(i, np.arange(U))) for i in
                     (self.target_index, self.start_index))


_STRUCTURES: dict = {}


def homotopy_structure(target: PolynomialSystem, start: PolynomialSystem = None) -> HomotopyStructure:
    """The merged, compiled structure of a homotopy from ``start`` to ``target`` (cached).

    Parameters
    ----------
    target, start : PolynomialSystem
        Same variables and equations; every group projective (working
        coordinates).  ``start`` defaults to ``target`` (parameter homotopies).
    """
    start = target if start is None else start
    # (the keys hold the structures that the checks below read: a pair found has passed them)
    key = (target._structure_key(), start._structure_key(), start is target)   # (each cached per system)
    s = _STRUCTURES.get(key)
    if s is not None:
        return s
    if target.n_variables != start.n_variables or target.n_equations != start.n_equations:
        raise ValueError("start must have the same variables and number of equations as target")
    groups = tuple(tuple(g.indices) for g in target.groups)
    if not all(g.projective for g in target.groups):
        raise ValueError("target: every group must be projective (use homogenize first)")
    n, m = target.n_variables, target.n_equations
    tF = len(target.term_equation)
    if start is target:
        # a parameter homotopy: the same terms; only sort them by equation (stably)
        order = np.argsort(target.term_equation, kind="stable")
        uniq = np.concatenate([target.term_equation[order, None], target.term_exponents[order]], axis=1)
        inverse = np.empty(2 * tF, dtype=np.int64)
        inverse[order] = np.arange(tF)
        inverse[tF + order] = np.arange(tF)
    else:
        rows = np.concatenate([np.concatenate([target.term_equation[:, None], target.term_exponents], axis=1),
                               np.concatenate([start.term_equation[:, None], start.term_exponents], axis=1)])
        uniq, inverse = np.unique(rows, axis=0, return_inverse=True)
        inverse = inverse.ravel()
    group_of = np.zeros(n, dtype=np.int64)
    for g, idx in enumerate(groups):
        group_of[list(idx)] = g
    if len(groups) + m != n:
        raise ValueError(f"target: {m} equations in {n} variables need {n - m} projective groups, "
                         f"got {len(groups)}")
    from .tracker import compile_program
    program = compile_program(uniq[:, 1:], uniq[:, 0], m, group_of)
    iF, iG = inverse[:tF], inverse[tF:]
    s = HomotopyStructure(program=program, exponents=uniq[:, 1:], equation=uniq[:, 0], groups=groups,
                          group_of=group_of, target_index=iF, start_index=iG,
                          target_unique=bool(np.bincount(iF).max(initial=0) <= 1),
                          start_unique=bool(np.bincount(iG).max(initial=0) <= 1))
    if len(_STRUCTURES) > 128:
        _STRUCTURES.clear()
    _STRUCTURES[key] = s
    return s


def _scaled_norms(c, equation, m):
    """Per row of ``c`` (N, T) and equation, the norm of the coefficients ``equation`` assigns
    it, as ``M sqrt(sum (|c| / M)^2)`` with ``M`` the largest ``|c|`` (no overflow for
    coefficients up to the largest double, none lost below 1e-154)."""
    a = np.abs(c)
    M = np.zeros((len(c), m))
    np.maximum.at(M.T, equation, a.T)
    M = np.where(M > 0, M, 1.0)
    s2 = np.zeros((len(c), m))
    np.add.at(s2.T, equation, ((a / M[:, equation]) ** 2).T)
    return M * np.sqrt(s2)


def _scatter(index, unique, coef, width, identity=False):
    """The merged coefficients (rows of ``width``) of terms ``coef`` (2-D) at ``index``; a copy."""
    if identity:                                    # (every term in place: the same numbers)
        return np.array(coef, dtype=np.complex128, copy=True)
    out = np.zeros((coef.shape[0], width), dtype=np.complex128)
    if unique:
        out[:, index] = coef
    else:
        np.add.at(out, (slice(None), index), coef)
    return out


class StraightLineHomotopy:
    """``H(x, t) = (1 - t) F(x) + t gamma G(x)``, batched over instances.

    Every coefficient of ``H`` is affine in ``t``: ``c(t) = a + t delta``
    with ``a`` the coefficients of ``F`` and ``delta = gamma b - a``, ``b``
    those of ``G``.  The compiled tracker adds one moving orthogonal patch row
    per variable group; ``patches`` (fixed random rows) only define the
    chart of the start roots and of :meth:`evaluate`.

    Parameters
    ----------
    target, start : PolynomialSystem
        Same working variables and number of equations; all groups projective.
    target_coefficients : ndarray, shape (N, n_terms_target) or (n_terms_target,)
        Term coefficients of ``F`` per instance (``target.coefficients(p)``).
        Each equation is scaled to unit coefficient norm, per instance
        (``equation_scale``).
    start_coefficients : ndarray, shape (N, n_terms_start) or (n_terms_start,)
    gamma : complex or ndarray of shape (N,)
    patches : ndarray, shape (N, n_groups, n) or (n_groups, n), optional
        Fixed patch rows (``patches @ x = 1``).

    Notes
    -----
    A parameter homotopy (Morgan-Sommese) is the case ``G = F(.; p0)``, and
    :meth:`from_structure` builds one from coefficient arrays directly.
    """

    def __init__(self, target: PolynomialSystem, start: PolynomialSystem, target_coefficients,
                 start_coefficients, gamma=1.0, patches=None):
        structure = homotopy_structure(target, start)
        cF = np.atleast_2d(np.asarray(target_coefficients, dtype=np.complex128))
        cG = np.atleast_2d(np.asarray(start_coefficients, dtype=np.complex128))
        if cF.shape[1] != len(target.term_equation) or cG.shape[1] != len(start.term_equation):
            raise ValueError("target_coefficients and start_coefficients must have one entry per term")
        self._scale_and_set(structure, target.term_equation, cF, cG, gamma, patches)

    @classmethod
    def _from_arrays(cls, structure: HomotopyStructure, a, b, delta, gamma, patches, equation_scale):
        """The homotopy with these merged arrays, as :meth:`_set` would hold them (internal: for
        C-contiguous complex ``a``, ``b``, ``delta`` (N or 1, U), ``gamma`` (N,), ``patches``
        (N, groups, n) or None and ``equation_scale`` (N, m) or None, made consistent by the
        caller, e.g. by the compiled linear-product set-up)."""
        h = object.__new__(cls)
        h.structure, h.program = structure, structure.program
        h.n, h.n_equations = structure.n, structure.n_equations
        h.a, h.b, h.delta, h.gamma = a, b, delta, gamma
        h.patches = patches
        h._equation_scale = equation_scale
        h.n_instances = len(gamma)
        return h

    def _scale_and_set(self, structure, target_equation, cF, cG, gamma, patches):
        """Scale each target equation to unit coefficient norm, merge the terms, :meth:`_set`."""
        m = structure.n_equations
        N = cF.shape[0]
        ab = np.abs(cF)
        if ab.max(initial=0.0) < 1e150:               # |c|^2 cannot overflow (underflow is ignored)
            w = ab * ab
        else:
            with np.errstate(over="ignore"):           # (then _scaled_norms below)
                w = ab * ab
        # the sums term by term in order (bincount's), of every row in one call: row r's
        # equation e is bin r m + e
        bins = target_equation if N == 1 else (np.arange(0, N * m, m)[:, None] + target_equation).ravel()
        sF = np.bincount(bins, weights=w.ravel(), minlength=N * m).reshape(N, m)
        if 1e-280 < sF.min(initial=1.0) and sF.max(initial=1.0) < 1e280:
            sF = np.sqrt(sF)
        else:                                             # |c|^2 overflows or loses digits
            sF = np.maximum(_scaled_norms(cF, target_equation, m), 1e-150)
        cF = cF / sF[:, target_equation]
        U = structure.n_terms
        a = _scatter(structure.target_index, structure.target_unique, cF, U, structure._in_place[0])
        b = _scatter(structure.start_index, structure.start_unique, cG, U, structure._in_place[1])
        self._set(structure, a, b, gamma, patches, sF)

    @classmethod
    def from_structure(cls, structure: HomotopyStructure, a, b, gamma=1.0, patches=None,
                       equation_scale=None) -> "StraightLineHomotopy":
        """A homotopy from merged coefficient arrays ``a`` (target) and ``b`` (start), each (N or 1, U)."""
        h = object.__new__(cls)
        a = np.atleast_2d(np.asarray(a, dtype=np.complex128))
        b = np.atleast_2d(np.asarray(b, dtype=np.complex128))
        if a.shape[1] != structure.n_terms or b.shape[1] != structure.n_terms:
            raise ValueError(f"a and b must have {structure.n_terms} columns")
        h._set(structure, a, b, gamma, patches, equation_scale)
        return h

    @classmethod
    def _parameter(cls, structure: HomotopyStructure, a, b) -> "StraightLineHomotopy":
        """``(1 - t) F(a) + t F(b)`` without the gamma trick (b complex generic): internal, for
        C-contiguous complex ``a`` (N, U) and ``b`` (1, U)."""
        return cls._from_arrays(structure, a, b, b - a, np.ones(len(a), dtype=np.complex128), None, None)

    def _set(self, structure, a, b, gamma, patches, equation_scale):
        self.structure = structure
        self.program = structure.program
        self.n = structure.n
        self.n_equations = structure.n_equations
        scalar = isinstance(gamma, (int, float, complex, np.number)) or np.ndim(gamma) == 0
        N = max(a.shape[0], b.shape[0], 1 if scalar else np.size(gamma))
        self.a = np.ascontiguousarray(a)
        self.b = np.ascontiguousarray(b)
        if scalar:
            self.gamma = np.empty(N, dtype=np.complex128)
            self.gamma.fill(gamma)
        else:
            self.gamma = np.broadcast_to(np.asarray(gamma, dtype=np.complex128), (N,)).copy()
        g = complex(gamma) if scalar else self.gamma[:, None]
        self.delta = np.ascontiguousarray(g * self.b - self.a)
        if patches is not None:
            A = np.asarray(patches, dtype=np.complex128)
            A = A[None] if A.ndim == 2 else A
            if A.shape[1:] != (len(structure.groups), self.n):
                raise ValueError(f"patches must have shape (N, {len(structure.groups)}, {self.n})")
            self.patches = np.ascontiguousarray(A)
        else:
            self.patches = None
        self._equation_scale = equation_scale
        self.n_instances = N

    @property
    def equation_scale(self) -> np.ndarray:
        """Per instance and equation, the factor each target equation was divided by (N, m)."""
        if self._equation_scale is None:
            return np.ones((self.n_instances, self.n_equations))
        return np.broadcast_to(self._equation_scale, (self.n_instances, self.n_equations))

    @property
    def groups(self):
        return self.structure.groups

    @property
    def patch_vector(self) -> np.ndarray:
        """The fixed patch rows as one vector per instance (N or 1, n)."""
        if self.patches is None:
            raise ValueError("this homotopy has no fixed patches")
        return self.patches.sum(axis=1)

    def select(self, instances) -> "StraightLineHomotopy":
        """The homotopy restricted to some instances."""
        h = object.__new__(StraightLineHomotopy)
        h.__dict__.update(self.__dict__)
        pick = lambda v: v if len(v) == 1 else v[instances]
        h.a, h.b = np.ascontiguousarray(pick(self.a)), np.ascontiguousarray(pick(self.b))
        h.gamma = self.gamma[instances]
        h.delta = np.ascontiguousarray(pick(self.delta)) if len(self.delta) > 1 else self.delta
        h.patches = None if self.patches is None else np.ascontiguousarray(pick(self.patches))
        h._equation_scale = self.equation_scale[instances]
        h.n_instances = len(h.gamma)
        return h

    def with_gamma(self, gamma) -> "StraightLineHomotopy":
        """The same homotopy with another gamma (per instance)."""
        return StraightLineHomotopy.from_structure(self.structure, self.a, self.b, gamma, self.patches,
                                                   self.equation_scale)

    def evaluate(self, x, t):
        """Values, Jacobian and t-derivative, with the fixed patch rows.

        Parameters
        ----------
        x : ndarray of complex, shape (N, P, n)
        t : ndarray of complex, shape (N, P)

        Returns
        -------
        H : (N, P, n)
        J : (N, P, n, n)
        Ht : (N, P, n)
        """
        from .tracker import evaluate
        return evaluate(self, x, t)

    def target_residual(self, x):
        """``max |F_k(x)|`` (scaled equations) at t = 0, shape (N, P)."""
        H, _, _ = self.evaluate(x, np.zeros(np.shape(x)[:-1], dtype=np.complex128))
        return np.abs(H[..., :self.n_equations]).max(axis=-1)
