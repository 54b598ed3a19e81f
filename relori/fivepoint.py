"""All solutions of the five-pair relative orientation problem by homotopy continuation.

Given five ray pairs, the unknowns are the rotation quaternion ``q`` and
``d = b q`` in ``P^3 x P^3`` (signs and scales do not matter), and the
equations are six bilinear forms (Rev (8), (33), (16)):

``q^T M_i d = 0`` for i = 1..5  and  ``q^T d = 0``.

Their 2-homogeneous Bezout number is C(6, 3) = 20 (Rev (77)); the total
degree is 2^6 = 64.  :func:`solve_five_point` tracks paths of a homotopy to
these equations with the compiled tracker of :mod:`homotopy`, checks that the
20 endpoints are distinct non-singular roots (residual after refinement, a
rounding-safe projective distance, the condition number), re-tracks failed
and coinciding paths, classifies the solutions and, on request, certifies
them (the Krawczyk test in interval arithmetic, Smale's alpha test in exact
arithmetic for any point it leaves: :func:`homotopy.certify.certify`), which
together with the bound of 20 proves the solution set complete.

Modes
-----
``"parameter"`` (the default)
    A parameter homotopy (Morgan-Sommese) from a stored generic complex
    instance with its 20 roots (``relori/_fivepoint_start.py``).  Any basis
    of span(M_1, ..., M_5) has the same roots, so the target equations are an
    orthonormal basis of that span, rotated by an orthogonal Procrustes
    rotation to the stored instance's orthonormal basis: the paths are short
    and well conditioned.  The homotopy commutes with the swap
    ``(q, d) -> (d, q)`` (the twisted-pair dual, Rev §1.2), so 10 paths are
    tracked and the other 10 endpoints are their swaps.  Residuals and
    condition numbers are always reported for the equations ``M_i /
    ||M_i||_F`` themselves, so a nearly dependent set of rays shows as
    ill-conditioned whatever basis was tracked.  The first pass -- set-up,
    the ten paths with refinement and verdict, the endpoint report and the
    cheirality -- is one compiled call per batch
    (:class:`homotopy.tracker.FivePointPlan`); an instance it does not find
    clean (a path failed or ended singular or ill-conditioned, or two ends
    coincide) is solved again the long way, through the whole pipeline of
    :func:`homotopy.solve.solve_homotopy` (endgame, re-tracking, repair), which
    gives the clean ones the same numbers.
``"symmetric"``
    A swap-symmetric linear-product start ``(a_k . q)(a_k . d)`` with the
    gamma trick (Rev §3: "one only needs to track 10 roots, not 20").
``"linear_product"``
    The 20 paths of the random linear-product start system
    ``(a_k . q)(b_k . d)`` of Rev (75)-(76), App. C, with the gamma trick.

All modes return the same solution set (the tests hold them to it).

Conventions
-----------
Quaternions ``[w, x, y, z]``; ``q`` rotates left-camera vectors into the
right frame (``l' = q l q*``); ``d = b q`` with the baseline ``b`` in the
right frame, from the left projection centre to the right one; ``E`` in the
OpenCV convention ``x_r^T E x_l = 0``, ``E ~ [t]_x R`` with ``t = -b``.

References
----------
B.K.P. Horn, "Relative Orientation Revisited", 1990: (8), (13)-(16), §3, App.
B.2 (75)-(79), App. C.  B.K.P. Horn, "Relative Orientation", IJCV 4 (1990):
(67) for the (b, q) formulation, §9 for the sign and dual ambiguities.
A.P. Morgan and A.J. Sommese, "Coefficient-parameter polynomial
continuation", Appl. Math. Comput. 29 (1989).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np

from homotopy import PolynomialSystem, VariableGroup
from homotopy.homotopy import StraightLineHomotopy, homotopy_structure, random_gamma, random_patches
from homotopy.jumps import projective_distance
from homotopy.result import STATUS_CODES, PathStatus, _STATUS_LIST, complex_pairs, format_table
from homotopy.solve import SolverOptions, as_generator, first_pass_tracker, solve_homotopy
from homotopy.endgame import EndgameOptions
from homotopy.tracker import FAST, FivePointPlan, cheirality, endpoint_report, normalized_span
from homotopy.start import StartSystem, linear_product_start_system, normalize_to_patches, _expand_products

from . import coplanarity, quaternion as quat, solutions as sol
from .rays import RayPairs, _finite_real, _is_unit, _surely_unit, _unit_rays, synthetic_scene

__all__ = ["five_point_system", "bq_system", "solve_five_point", "solve_five_point_batch",
           "FivePointResult", "MODES", "MAX_DIGITS"]

MODES = ("parameter", "symmetric", "linear_product")

#: Most digits ``solve_five_point(..., digits=...)`` polishes to.  The mpmath polish of the 20
#: roots took, ad hoc on a shared 2-core machine (``synthetic_scene(5, rng=1)``, one call each):
#: 0.1 s at 16 digits, 1.1 s at 400, 3.5 s at 1600, 7.9 s at 3200 and 30 s at 6400 -- growing
#: faster than the digits -- so 2000 digits (3.3 s, measured the same way) bounds a call to seconds, where
#: ``digits=100000`` ran for many minutes.
MAX_DIGITS = 2000
_GROUPS = (tuple(range(4)), tuple(range(4, 8)))
_SWAP = np.array([4, 5, 6, 7, 0, 1, 2, 3])
_GROUP_OF = np.array([0, 0, 0, 0, 1, 1, 1, 1])
TOTAL_DEGREE_BOUND = 64
MULTIHOMOGENEOUS_BOUND = 20


# --------------------------------------------------------------------------- system
@lru_cache(maxsize=None)
def five_point_system() -> PolynomialSystem:
    """The parameterised five-pair system on ``P^3 x P^3``.

    Variables ``q0..q3, d0..d3`` in two projective groups.  Parameters: the
    45 products ``l_i[a] r_i[b]`` (pair-major, then ``a``, then ``b``); the
    coefficients of equation ``i`` are the entries of ``M_i``, which are
    linear in ``l_i r_i^T`` (Rev (14)).  The sixth equation is ``q . d``.

    Returns
    -------
    PolynomialSystem
        6 equations, 8 variables, 45 parameters.

    Examples
    --------
    >>> f = five_point_system()
    >>> f.n_equations, f.n_variables, f.n_parameters, f.is_square
    (6, 8, 45, True)
    """
    B = _basis_matrices()   # M(l, r) is bilinear: M = sum_ab l_a r_b B[a, b]
    exps, coefs, pcs = [], [], []
    ii, jj = np.meshgrid(range(4), range(4), indexing="ij")
    ii, jj = ii.ravel(), jj.ravel()
    e = np.zeros((16, 8), dtype=np.int64)
    e[np.arange(16), ii] = 1
    e[np.arange(16), 4 + jj] = 1
    for k in range(5):
        L = np.zeros((16, 45))
        L[:, 9 * k:9 * k + 9] = B[:, :, ii, jj].reshape(9, 16).T
        exps.append(e)
        coefs.append(np.zeros(16))
        pcs.append(L)
    ed = np.zeros((4, 8), dtype=np.int64)
    ed[np.arange(4), np.arange(4)] = 1
    ed[np.arange(4), 4 + np.arange(4)] = 1
    exps.append(ed)
    coefs.append(np.ones(4))
    pcs.append(np.zeros((4, 45)))
    names = ["q0", "q1", "q2", "q3", "d0", "d1", "d2", "d3"]
    pnames = [f"l{i}{'xyz'[a]}r{i}{'xyz'[b]}" for i in range(5) for a in range(3) for b in range(3)]
    return PolynomialSystem(exps, coefs, variables=names,
                            groups=[VariableGroup(_GROUPS[0], True), VariableGroup(_GROUPS[1], True)],
                            parameter_coefficients=pcs, parameters=pnames)


def _parameters(left, right):
    """(N, 45) parameters ``l_i r_i^T`` from (N, 5, 3) ray arrays."""
    return (left[:, :, :, None] * right[:, :, None, :]).reshape(left.shape[0], 45)


def bq_system(rays) -> PolynomialSystem:
    """The (b, q) formulation of IJCV (67) with ``b . b = 1`` and ``q . q = 1``.

    Unknowns ``b`` (3, affine) and ``q`` (4, affine); equations: the five
    triple products ``[b l'_i r_i] = (r_i x b) . R(q) l_i`` with the
    unnormalised rotation matrix of IJCV (53) (degree 1 in b, 2 in q), and
    ``b . b - 1``, ``q . q - 1``.  Total degree 3^5 * 2 * 2 = 972; with the
    groups {b}, {q} the 2-homogeneous bound is 320; every (q, d) solution
    gives 4 solutions (signs of b and q), 80 in all.

    Parameters
    ----------
    rays : RayPairs
        Exactly five ray pairs.

    Returns
    -------
    PolynomialSystem
        Affine groups ``(b0, b1, b2)``, ``(q0, q1, q2, q3)``.

    Raises
    ------
    ValueError
        If ``rays`` is not a :class:`~relori.rays.RayPairs` of five pairs.

    Examples
    --------
    The true unit baseline and rotation of a noise-free scene are a root:

    >>> from relori.rays import synthetic_scene
    >>> s = synthetic_scene(5, rng=1)
    >>> f = bq_system(s.rays)
    >>> f.degrees.tolist()
    [3, 3, 3, 3, 3, 2, 2]
    >>> x = np.concatenate([s.b / np.linalg.norm(s.b), s.q])
    >>> bool(np.abs(f.evaluate(x)).max() < 1e-12)
    True
    """
    rays = _check_rays(rays)
    # R(q)_ac = q^T Q[a, c] q from IJCV (53), extracted numerically
    I4 = np.eye(4)
    Rq = lambda v: quat.to_matrix(v, normalize=False)
    Q = np.zeros((3, 3, 4, 4))
    for i in range(4):
        Q[:, :, i, i] = Rq(I4[i])
        for j in range(i + 1, 4):
            Q[:, :, i, j] = Q[:, :, j, i] = 0.5 * (Rq(I4[i] + I4[j]) - Rq(I4[i]) - Rq(I4[j]))
    exps, coefs = [], []
    for k in range(5):
        l, r = rays.left[k], rays.right[k]
        S = sol.skew(r)  # r x b = S b
        T = np.einsum("ae,c,acij->eij", S, l, Q)  # coefficient of b_e q_i q_j
        e_list, c_list = [], []
        for ei in range(3):
            for i in range(4):
                for j in range(i, 4):
                    c = T[ei, i, j] + (T[ei, j, i] if j != i else 0.0)
                    row = np.zeros(7, dtype=np.int64)
                    row[ei] += 1
                    row[3 + i] += 1
                    row[3 + j] += 1
                    e_list.append(row)
                    c_list.append(c)
        exps.append(np.array(e_list))
        coefs.append(np.array(c_list))
    eb = np.zeros((4, 7), dtype=np.int64)
    eb[np.arange(3), np.arange(3)] = 2
    exps.append(eb)
    coefs.append(np.array([1.0, 1.0, 1.0, -1.0]))
    eq = np.zeros((5, 7), dtype=np.int64)
    eq[np.arange(4), 3 + np.arange(4)] = 2
    exps.append(eq)
    coefs.append(np.array([1.0, 1.0, 1.0, 1.0, -1.0]))
    return PolynomialSystem(exps, coefs, variables=["b0", "b1", "b2", "q0", "q1", "q2", "q3"],
                            groups=[(0, 1, 2), (3, 4, 5, 6)])


# --------------------------------------------------------------------------- input
def _check_rays(rays) -> RayPairs:
    if not isinstance(rays, RayPairs):
        raise ValueError(f"rays must be a RayPairs, got {type(rays).__name__}")
    if rays.n != 5:
        raise ValueError(
            f"rays: the five-point solver needs exactly 5 ray pairs, got {rays.n}"
            + (" (for n > 5 use relori.estimate.relative_orientation)" if rays.n > 5 else ""))
    return rays


def _as_ray_arrays(left, right):
    """Validate (5, 3) or (N, 5, 3) ray arrays; returns unit rays (N, 5, 3) and batch flag.

    Batched rays are checked like :class:`~relori.rays.RayPairs` (real,
    finite, non-zero; messages name ``left`` or ``right`` and the ray) and
    scaled to unit length by the same function, so an instance of a batch
    is solved from exactly the rays :func:`solve_five_point` would use, for
    any lengths from about 1e-300 to 1e300.  ``N = 0`` is allowed (an empty
    batch; an empty list counts as one).
    """
    if (type(left) is np.ndarray and type(right) is np.ndarray and left.shape == right.shape == (5, 3)
            and left.dtype == right.dtype == np.float64):
        if _surely_unit(left, right):       # the common case, kept bit for bit as RayPairs keeps them
            X = np.array((left, right))     # a copy: the caller's arrays are not aliased
            return X[:1], X[1:], False
    if isinstance(left, RayPairs) and right is None:
        rays = _check_rays(left)
        return rays.left[None], rays.right[None], False
    if right is None:
        raise ValueError("right: required unless left is a RayPairs")
    L = left.left if isinstance(left, RayPairs) else _finite_real(left, "left")
    R = right.right if isinstance(right, RayPairs) else _finite_real(right, "right")
    if L.ndim == 2:
        rays = _check_rays(RayPairs(L, R))
        return rays.left[None], rays.right[None], False
    for name, X in (("left", L), ("right", R)):
        if X.shape == (0,):                                  # [] : an empty batch
            X = X.reshape(0, 5, 3)
        if X.ndim != 3 or X.shape[1:] != (5, 3):
            raise ValueError(f"{name} must have shape (5, 3) or (N, 5, 3), got {X.shape}")
        if name == "left":
            L = X
        else:
            R = X
    if L.shape != R.shape:
        raise ValueError(f"left and right must have the same shape, got {L.shape} and {R.shape}")
    out = []
    for name, X in (("left", L), ("right", R)):
        unit = _is_unit(X)
        if not unit.all():                                   # NaN, inf, zero or not unit
            bad = ~np.isfinite(X).all(axis=-1)
            if bad.any():
                i = np.argwhere(bad)[0]
                raise ValueError(f"{name}[{i[0]}, {i[1]}] contains NaN or inf")
            zero = ~(X != 0).any(axis=-1)
            if zero.any():
                i = np.argwhere(zero)[0]
                raise ValueError(f"{name}[{i[0]}, {i[1]}] is a zero ray")
        out.append(_unit_rays(X, unit))
    return out[0], out[1], True


# --------------------------------------------------------------------------- setup
@dataclass(frozen=True)
class _Setup:
    """A prepared homotopy for a chunk of instances."""

    homotopy: StraightLineHomotopy
    roots: np.ndarray          # (P, 8) tracked start roots
    symmetric: bool            # only one path of each swap pair is tracked
    quality: np.ndarray = None # coefficients of the equations M_i / |M_i|, q.d / 2 (N, 84)


def _frozen(*arrays):
    """Mark arrays read-only (the values of module-level caches, shared by every thread)."""
    for a in arrays:
        a.flags.writeable = False
    return arrays[0] if len(arrays) == 1 else arrays


def _swap(X):
    """``(q, d) -> (d, q)`` on arrays (..., 8)."""
    return X[..., _SWAP]


@lru_cache(maxsize=None)
def _structure():
    f = five_point_system()
    return homotopy_structure(f, f)


@lru_cache(maxsize=None)
def _span_map():
    """``S`` (9, 16): the row-major entries of the symmetric ``M(l, r)`` from the 9 products
    ``l_a r_b`` (Rev (14)); entries ``(u, v)`` and ``(v, u)`` have equal columns, so that every
    ``M`` is exactly symmetric."""
    B = _basis_matrices().reshape(9, 4, 4)
    return _frozen(np.ascontiguousarray((0.5 * (B + np.swapaxes(B, 1, 2))).reshape(9, 16)))


def _linear_product_setup(coefficients, rng) -> _Setup:
    """The 20 paths of ``(a_k . q)(b_k . d)`` to target coefficients (N, 84) (Rev (75)-(76))."""
    f = five_point_system()
    st = linear_product_start_system(np.ones((6, 2), dtype=np.int64), _GROUPS, 8, rng)
    A = random_patches(_GROUPS, 8, rng)
    X0 = st.roots(A)
    h = StraightLineHomotopy(f, st.system, coefficients, st.system.term_coefficients,
                             random_gamma(rng), A)
    return _Setup(h, X0, False)


def _symmetric_setup(coefficients, rng) -> _Setup:
    """Swap-symmetric start ``(a_k . q)(a_k . d)``; the 10 roots with equation 0 in the q-group."""
    a = rng.standard_normal((6, 4)) + 1j * rng.standard_normal((6, 4))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    exps, coefs, forms = [], [], []
    for k in range(6):
        fq = np.zeros(8, dtype=np.complex128)
        fd = np.zeros(8, dtype=np.complex128)
        fq[:4] = a[k]
        fd[4:] = a[k]
        e, c = _expand_products([fq, fd], 8)
        exps.append(e)
        coefs.append(c)
        forms.append((a[k][None], a[k][None]))
    system = PolynomialSystem(exps, coefs, groups=[VariableGroup(_GROUPS[0], True),
                                                   VariableGroup(_GROUPS[1], True)])
    st = StartSystem(system=system, kind="linear_product", groups=_GROUPS, forms=tuple(forms),
                     degrees=tuple([(1, 1)] * 6))
    c = rng.standard_normal(4) + 1j * rng.standard_normal(4)
    c /= np.linalg.norm(c)
    A = np.zeros((2, 8), dtype=np.complex128)
    A[0, :4] = c
    A[1, 4:] = c
    X = st.roots(A)                                   # 20, in group_assignments order
    from homotopy.bezout import group_assignments
    assign = group_assignments(np.ones((6, 2), dtype=np.int64), [3, 3])
    keep = np.array([a_[0] == 0 for a_ in assign])
    f = five_point_system()
    h = StraightLineHomotopy(f, system, coefficients, system.term_coefficients, random_gamma(rng), A)
    return _Setup(h, X[keep], True)


# The stored generic instance: an orthonormal basis B0 (16 x 5, column k the
# row-major entries of a complex symmetric 4 x 4 matrix) of five generic
# complex symmetric matrices, and its 20 solutions (unit norm per group).  Drawn
# near a noise-free scene (any generic instance is a correct start; this one is the
# candidate of fewest tracker steps of studies/start_instance.py: 0.80x the steps of
# the first, random, instance on held-out scenes, 0.93x on random rays).
START_SEED = 4138874339
#: The scene it is drawn near (None: drawn at random) and how far (see :func:`_start_matrices`).
START_SCENE = 972619620
START_SPREAD = 0.5


@lru_cache(maxsize=None)
def _start_instance():
    """``(B0 (16, 5), roots (20, 8), representatives (10,))`` of the stored generic instance."""
    from . import _fivepoint_start as s
    B0 = (np.array([float.fromhex(v) for v in s.BASIS_RE]) + 1j * np.array(
        [float.fromhex(v) for v in s.BASIS_IM])).reshape(16, 5)
    X = (np.array([float.fromhex(v) for v in s.ROOTS_RE]) + 1j * np.array(
        [float.fromhex(v) for v in s.ROOTS_IM])).reshape(20, 8)
    return _frozen(B0, X, np.array(s.REPRESENTATIVES))


def _symmetrize(B):
    """Make the 4 x 4 matrices held as columns of (..., 16, k) exactly symmetric."""
    S = B.reshape(B.shape[:-2] + (4, 4, B.shape[-1]))
    return (0.5 * (S + np.swapaxes(S, -3, -2))).reshape(B.shape)


def _instance_coefficients(B0):
    """(1, 84) coefficients of an instance with basis ``B0`` (16, 5): the five matrices' entries,
    then ``q . d / 2``."""
    return np.concatenate([B0.T.reshape(80), np.full(4, 0.5)])[None]


@lru_cache(maxsize=None)
def _start_coefficients():
    return _frozen(_instance_coefficients(_start_instance()[0]))


def _parameter_setup(p) -> _Setup:
    """The parameter homotopy from the stored instance to the instances ``p`` (N, 45).

    The target equations are an orthonormal basis of span(M_1..M_5), rotated
    onto the start instance's basis (Procrustes; the roots are those of the
    M_i), and the quality equations, by which every endpoint is judged, the
    ``M_i / ||M_i||_F`` themselves (with ``q . d / 2``): where the five
    matrices are numerically dependent the basis is whatever Gram-Schmidt
    made of them, and such an instance is reported as degenerate, not solved.
    Both come from the compiled :func:`homotopy.tracker.normalized_span`.
    """
    B0, _, _ = _start_instance()
    quality, a, _ = normalized_span(p, _span_map(), B0, 0.5, 4)
    h = StraightLineHomotopy._parameter(_structure(), a, _start_coefficients())
    return _Setup(h, _start_roots(), True, quality)


@lru_cache(maxsize=None)
def _start_roots():
    """The tracked start roots (one of each swap pair; read-only)."""
    _, X, rep = _start_instance()
    X = np.ascontiguousarray(X[rep])
    X.flags.writeable = False
    return X


def _start_matrices(rng, scene=None, spread=1.0):
    """The five complex symmetric 4 x 4 matrices of a start instance, as rows (5, 16).

    Independent standard complex normal entries (symmetrised) when ``scene`` is None; else the
    unit-norm ``M_i`` of the noise-free scene :func:`~relori.rays.synthetic_scene` ``(5,
    rng=scene)`` plus ``spread`` times such random matrices of unit norm: a generic complex
    instance near the real instances that camera geometry produces.
    """
    A = (rng.standard_normal((5, 4, 4)) + 1j * rng.standard_normal((5, 4, 4))) / np.sqrt(2)
    A = ((A + np.swapaxes(A, 1, 2)) / 2).reshape(5, 16)
    if scene is None:
        return A
    rays = synthetic_scene(5, rng=scene).rays
    M = _parameters(rays.left[None], rays.right[None])[0].reshape(5, 9) @ _span_map()
    unit = lambda X: X / np.linalg.norm(X, axis=1, keepdims=True)
    return unit(M) + spread * unit(A)


def _generate_start_instance(seed: int = START_SEED, scene=START_SCENE, spread: float = START_SPREAD):
    """Draw a generic complex instance and solve it, every root certified (to regenerate the store).

    Five complex symmetric matrices (:func:`_start_matrices`: random, or near a noise-free
    scene when ``scene`` is given), an orthonormal basis of their span (QR), and its 20 roots by
    the linear-product homotopy, polished in mpmath and certified by the alpha test (20
    certified distinct roots of a system with Bezout number 20 are all of them).  Returns
    ``(B0, X, representatives)`` as :func:`_start_instance` does; raises ``RuntimeError`` if
    anything fails.
    """
    from homotopy.certify import certify
    from homotopy.polish import polish
    rng = np.random.default_rng(seed)
    M0 = _start_matrices(rng, scene, spread)
    B0 = _symmetrize(np.linalg.qr(M0.T)[0])
    coef = _instance_coefficients(B0)
    su = _linear_product_setup(coef, rng)
    out = solve_homotopy(su.homotopy, su.roots[None], rng=rng)
    if not ((out["status"][0] == STATUS_CODES[PathStatus.SUCCESS]).all()
            and out["jumps_detected"][0] == out["jumps_repaired"][0]):
        raise RuntimeError("the generic start instance did not solve cleanly; try another seed")
    f = five_point_system()
    P = random_patches(_GROUPS, 8, rng)
    X = normalize_to_patches(out["x"][0], _GROUPS, P)
    pol = polish(f, X, coefficients=coef[0], patches=P, digits=40)
    Xp = pol.x_complex
    cert = certify(f, Xp, coefficients=coef[0], patches=P)
    if not (cert.proves_complete(MULTIHOMOGENEOUS_BOUND)):
        raise RuntimeError("the generic start instance could not be certified complete")
    X = Xp.copy()
    for g in _GROUPS:
        X[:, list(g)] /= np.linalg.norm(X[:, list(g)], axis=1, keepdims=True)
    D = projective_distance(X[:, None, :], _swap(X)[None, :, :], _GROUPS)
    partner = np.argmin(D, axis=1)
    if not (np.sort(partner) == np.arange(20)).all() or (partner == np.arange(20)).any() \
            or (partner[partner] != np.arange(20)).any():
        raise RuntimeError("the generic start instance's roots are not in swap pairs")
    rep = np.array(sorted({min(i, int(j)) for i, j in enumerate(partner)}))
    return B0, X, rep


def _write_start_instance(path=None, seed: int = START_SEED, scene=START_SCENE, spread: float = START_SPREAD):
    """Regenerate ``relori/_fivepoint_start.py`` (exact hexadecimal floats)."""
    import os
    B0, X, rep = _generate_start_instance(seed, scene, spread)
    path = path or os.path.join(os.path.dirname(__file__), "_fivepoint_start.py")
    hx = lambda a: "[" + ", ".join(f"'{float(v).hex()}'" for v in a.ravel()) + "]"
    with open(path, "w") as fh:
        fh.write(f'''"""The stored generic instance of the five-point parameter homotopy (generated, do not edit).

Made by ``relori.fivepoint._write_start_instance(seed={seed}, scene={scene}, spread={spread})``: an
orthonormal basis of five generic complex symmetric 4 x 4 matrices (16 x 5, row-major entries,
exact hexadecimal floats) and its 20 roots in P^3 x P^3 (unit norm per group), certified
complete by the alpha test, with one representative of each swap pair (q, d) <-> (d, q).
"""

SEED = {seed}
SCENE = {scene}
SPREAD = {spread}
BASIS_RE = {hx(B0.real)}
BASIS_IM = {hx(B0.imag)}
ROOTS_RE = {hx(X.real)}
ROOTS_IM = {hx(X.imag)}
REPRESENTATIVES = {rep.tolist()}
''')
    return path


# --------------------------------------------------------------------------- result
@dataclass
class FivePointResult:
    """All solutions of one five-pair instance, classified.

    Arrays over the ``k`` finite solutions (non-singular and singular), in
    path order; the first 20 paths' statuses are in ``path_status``.

    Attributes
    ----------
    q, d : ndarray (k, 4) complex
        Real solutions: unit quaternions (``q`` sign-canonical, ``d`` signed so
        that as many distances as possible are positive).  Complex ones:
        scaled so that ``q . q = d . d = 1`` (bilinear, no conjugation).
    R : ndarray (k, 3, 3);  b : ndarray (k, 3);  E : ndarray (k, 3, 3)
        Rotation, unit baseline and essential matrix (OpenCV convention,
        unit Frobenius norm, canonical sign) of each solution.
    is_real, is_positive, is_singular : ndarray of bool (k,)
    dual_index : ndarray of int (k,)
        Index of the twisted-pair partner ``(d, q)``, -1 if not found.
    residual : ndarray (k,)
        ``max_i |q^T M_i d| / ||M_i||_F`` (and ``|q . d| / 2``) at the refined
        endpoint scaled to ``|q| = |d| = 1``.
    condition : ndarray (k,)
        Frobenius condition number ``||J||_F ||J^-1||_F`` of the Jacobian of
        the equations ``M_i / ||M_i||_F``, ``q . d / 2`` with the orthogonal
        patch rows, at that point (an upper bound on the 2-norm condition
        number, at most 8 times it), whatever basis of the span was tracked.
    certified, certified_real : ndarray of bool (k,) or None
    path_status : list of str (n_paths,)
    n_paths, n_finite, n_singular, n_at_infinity, n_failed, n_real, n_positive, n_essential
    bounds : dict
    jumps_detected, jumps_repaired : int
    n_steps : int
        Tracker steps over every pass (first pass, re-tracking, repair,
        endgames) and every tracked path: the work the instance took.
    first_pass_distinct : int
        Distinct non-singular solutions after the first tracking pass, before
        any re-tracking.
    complete : bool or None
        True when certification proved 20 distinct roots (the whole
        solution set); None without certification.
    status, message : str
        ``"ok"`` when 20 distinct non-singular solutions were found (and,
        with ``digits``, every one polished to that many digits);
        ``"degenerate"`` otherwise, with the reason in ``message``.
    mode, seed, timings
    """

    q: np.ndarray
    d: np.ndarray
    R: np.ndarray
    b: np.ndarray
    E: np.ndarray
    is_real: np.ndarray
    is_positive: np.ndarray
    is_singular: np.ndarray
    dual_index: np.ndarray
    residual: np.ndarray
    condition: np.ndarray
    path_status: list
    n_paths: int
    n_at_infinity: int
    n_failed: int
    jumps_detected: int
    jumps_repaired: int
    mode: str
    seed: object
    timings: dict = field(default_factory=dict)
    certified: np.ndarray = None
    certified_real: np.ndarray = None
    complete: object = None
    first_pass_distinct: int = None
    n_steps: int = 0
    digits: int = None
    polished: list = None
    bounds: dict = field(default_factory=lambda: {"total_degree": TOTAL_DEGREE_BOUND,
                                                  "multihomogeneous": MULTIHOMOGENEOUS_BOUND})

    @property
    def n_finite(self) -> int:
        return len(self.q)

    @property
    def n_singular(self) -> int:
        return int(self.is_singular.sum())

    @property
    def n_real(self) -> int:
        return int(self.is_real.sum())

    @property
    def n_positive(self) -> int:
        return int(self.is_positive.sum())

    @property
    def n_essential(self) -> int:
        """Number of distinct real essential matrices (each is a twisted pair of solutions)."""
        if self.n_real == 0:
            return 0
        E = self.E[self.is_real].real.reshape(-1, 9)
        keep = []
        for e in E:
            if not any(min(np.linalg.norm(e - k), np.linalg.norm(e + k)) < 1e-6 for k in keep):
                keep.append(e)
        return len(keep)

    @property
    def status(self) -> str:
        return "ok" if not self.message else "degenerate"

    @property
    def message(self) -> str:
        why = []
        nons = self.n_finite - self.n_singular
        if nons < MULTIHOMOGENEOUS_BOUND:
            why.append(f"{nons} of 20 non-singular solutions found")
        if self.n_singular:
            why.append(f"{self.n_singular} singular endpoints (max condition "
                       f"{np.max(self.condition[self.is_singular]):.1e})")
        if self.jumps_detected > self.jumps_repaired:
            why.append(f"{self.jumps_detected - self.jumps_repaired} path jumps not repaired")
        if self.n_failed:
            why.append(f"{self.n_failed} paths failed")
        if self.polished is not None and not self.polished.all_converged:
            why.append(f"{self.polished.n_points - self.polished.n_converged} solutions not "
                       f"polished to {self.digits} digits")
        return "; ".join(why)

    def real_solutions(self):
        """Real ``(q, d)`` pairs as real arrays (m, 4), (m, 4)."""
        m = self.is_real
        return self.q[m].real, self.d[m].real

    def positive_solutions(self):
        """Real positive ``(R, b)`` pairs: arrays (m, 3, 3), (m, 3)."""
        m = self.is_positive
        return self.R[m].real, self.b[m].real

    def summary_rows(self):
        rows = [("paths tracked", self.n_paths),
                ("finite solutions", self.n_finite),
                ("  non-singular", self.n_finite - self.n_singular),
                ("  real", self.n_real),
                ("  real essential matrices", self.n_essential),
                ("  positive (all alpha, beta > 0)", self.n_positive),
                ("singular", self.n_singular),
                ("at infinity / failed", f"{self.n_at_infinity} / {self.n_failed}"),
                ("jumps detected / repaired", f"{self.jumps_detected} / {self.jumps_repaired}"),
                ("bounds: total degree / 2-homogeneous",
                 f"{self.bounds['total_degree']} / {self.bounds['multihomogeneous']}")]
        if self.certified is not None:
            rows.append(("certified (Krawczyk or alpha test)", f"{int(self.certified.sum())} / {self.n_finite}"))
            rows.append(("solution set proved complete", "yes" if self.complete else "no"))
        if self.n_finite:
            rows.append(("max residual / max condition",
                         f"{self.residual.max():.1e} / {self.condition.max():.1e}"))
        rows.append(("status", self.status + (f" ({self.message})" if self.message else "")))
        rows.append(("mode / seed", f"{self.mode} / {self.seed}"))
        if "total" in self.timings:
            rows.append(("time", f"{1e3 * self.timings['total']:.2f} ms"))
        return rows

    def __repr__(self) -> str:
        out = [format_table("FivePointResult", self.summary_rows())]
        if self.n_real:
            out.append("  real solutions (rotation angle deg, axis, unit baseline, positive):")
            for i in np.nonzero(self.is_real)[0]:
                ax, ang = quat.to_axis_angle(self.q[i].real)
                out.append(f"   [{i:2d}] {np.degrees(ang):8.3f}  "
                           f"({ax[0]:+.4f} {ax[1]:+.4f} {ax[2]:+.4f})  "
                           f"({self.b[i].real[0]:+.4f} {self.b[i].real[1]:+.4f} {self.b[i].real[2]:+.4f})  "
                           f"{'yes' if self.is_positive[i] else 'no'}")
        return "\n".join(out)

    def to_dict(self) -> dict:
        """Plain Python (JSON-ready); complex arrays as [re, im] pairs."""
        c = complex_pairs
        return {
            "status": self.status, "message": self.message, "mode": self.mode, "seed": self.seed,
            "n_paths": self.n_paths, "n_finite": self.n_finite, "n_singular": self.n_singular,
            "n_at_infinity": self.n_at_infinity, "n_failed": self.n_failed,
            "n_real": self.n_real, "n_positive": self.n_positive, "n_essential": self.n_essential,
            "bounds": dict(self.bounds), "jumps_detected": self.jumps_detected,
            "jumps_repaired": self.jumps_repaired, "complete": self.complete, "n_steps": self.n_steps,
            "first_pass_distinct": self.first_pass_distinct,
            "path_status": list(self.path_status),
            "solutions": [
                {"q": c(self.q[i]), "d": c(self.d[i]), "R": c(self.R[i]), "b": c(self.b[i]),
                 "E": c(self.E[i]), "is_real": bool(self.is_real[i]),
                 "is_positive": bool(self.is_positive[i]), "is_singular": bool(self.is_singular[i]),
                 "dual_index": int(self.dual_index[i]), "residual": float(self.residual[i]),
                 "condition": float(self.condition[i]),
                 "certified": None if self.certified is None else bool(self.certified[i]),
                 "certified_real": None if self.certified_real is None else bool(self.certified_real[i])}
                for i in range(self.n_finite)],
            "timings": dict(self.timings),
        }


# --------------------------------------------------------------------------- solve
#: The solver's default settings: the :data:`~homotopy.tracker.FAST` tracker, the fewest
#: tracker steps including repair among the settings that never lacked a root after repair in
#: ``studies/tracker_tuning.py`` (five-point rays 13.1 and scenes 17.2 steps per path against
#: DEFAULT's 18.2 and 24.7).  Nothing is taken on trust: every instance must end at 20
#: distinct non-singular roots confirmed by residual, or it is repaired (re-tracked with
#: CONSERVATIVE, then fresh gammas) and otherwise reported as incomplete; singular endpoints
#: count as suspect (``expect_nonsingular``: generic instances have none, and two close roots
#: can pass for a double one at FAST's steps).  The Cauchy endgame of the rare singular endpoints
#: starts at ``t = 1e-4``: on a critical surface (a double or triple root at the truth) the
#: loops at the engine's default 0.1 enclose other branch points and do not close, and the
#: true root was lost in 10 of 30 instances (``studies/critical_surfaces.py``, 5 per form);
#: from 1e-4 in 7 of 30, a median 0.1 s per instance instead of 0.4 s.
OPTIONS = SolverOptions(tracker=FAST, expect_nonsingular=True, endgame=EndgameOptions(start_radius=1e-4))


def _setup(mode, p, rng) -> _Setup:
    if mode == "parameter":
        return _parameter_setup(p)
    f = five_point_system()
    if mode == "symmetric":
        return _symmetric_setup(f.coefficients(p), rng)
    return _linear_product_setup(f.coefficients(p), rng)


class _LastCall:
    """An ``lru_cache`` of ``f(options, value)`` in front of which the last call is kept by the
    identity of ``options``: hashing the nested option dataclasses costs more than a small
    solve's classification.  Thread-safe: the last call is one tuple, replaced whole."""

    def __init__(self, f):
        self._f = lru_cache(maxsize=16)(f)
        self._last = (None, None, None)
        self.__doc__ = f.__doc__

    def __call__(self, options, value):
        last = self._last
        if last[0] is options and last[1] == value:
            return last[2]
        out = self._f(options, value)
        self._last = (options, value, out)
        return out


@_LastCall
def _with_threads(options, threads):
    return replace(options, threads=threads)


def _check_options(mode, digits, chunk_size, threads):
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    if digits is not None and (not isinstance(digits, (int, np.integer)) or isinstance(digits, bool)
                               or not 16 <= digits <= MAX_DIGITS):
        raise ValueError(f"digits must be an integer from 16 to MAX_DIGITS = {MAX_DIGITS}, got {digits!r}")
    if not (isinstance(chunk_size, (int, np.integer)) and chunk_size >= 1):
        raise ValueError(f"chunk_size must be a positive integer, got {chunk_size!r}")
    if threads is not None and not (isinstance(threads, (int, np.integer)) and threads >= 1):
        raise ValueError(f"threads must be a positive integer or None, got {threads!r}")


def _check_call(seed, certify, real_tol):
    """The arguments of every mode: ``seed`` (checked, not drawn from), ``certify``, ``real_tol``."""
    quat.check_seed(seed, "seed")
    if not isinstance(certify, (bool, np.bool_)):
        raise ValueError(f"certify must be True or False, got {type(certify).__name__} {certify!r:.40}")
    if not isinstance(real_tol, (float, int, np.floating, np.integer)) or isinstance(real_tol, (bool, np.bool_)) \
            or not 0 < real_tol < 1:
        raise ValueError(f"real_tol must be a number in (0, 1) (a relative imaginary part), got {real_tol!r:.40}")


def solve_five_point_batch(left, right=None, *, seed=None, mode: str = "parameter",
                           certify: bool = False, digits: int = None,
                           options: SolverOptions = None, real_tol: float = 1e-8,
                           chunk_size: int = 4096, threads: int = None):
    """Solve many five-pair instances, tracking all their paths together.

    Parameters
    ----------
    left, right : array_like (N, 5, 3)
        Real ray directions per instance, of any non-zero finite length
        (each is scaled to unit length as :class:`~relori.rays.RayPairs`
        does, so lengths from about 1e-300 to 1e300 give the solutions of
        the unit rays); a single (5, 3) pair or a :class:`~relori.rays.RayPairs`
        is accepted too.  ``N = 0`` (or empty lists) is an empty batch.
    seed, mode, certify, digits, options, real_tol, threads
        As in :func:`solve_five_point`.
    chunk_size : int
        Instances prepared and tracked per call of the tracker (default
        4096; bounds the memory of the intermediate arrays).

    Returns
    -------
    list of FivePointResult
        One per instance (a single result for unbatched input; an empty list
        for an empty batch).

    Raises
    ------
    ValueError
        Naming the argument: rays that are complex, not of shape (N, 5, 3)
        (or (5, 3)), of different shapes, not finite or zero (with the
        index of the first such ray), boolean; a bad ``seed`` (in every
        mode, also where nothing is drawn from it), ``mode``, ``certify``
        (not a bool), ``real_tol`` (not in (0, 1)), ``digits`` (not in 16 ..
        :data:`MAX_DIGITS`), ``chunk_size``, ``threads`` or ``options``.

    Examples
    --------
    >>> import numpy as np
    >>> from relori.rays import random_rays
    >>> rays = [random_rays(5, rng=k) for k in range(3)]
    >>> res = solve_five_point_batch(np.stack([r.left for r in rays]), np.stack([r.right for r in rays]))
    >>> [r.status for r in res], [r.n_finite for r in res]
    (['ok', 'ok', 'ok'], [20, 20, 20])
    """
    t0 = time.perf_counter()
    L, Rr, batched = _as_ray_arrays(left, right)
    _check_options(mode, digits, chunk_size, threads)
    _check_call(seed, certify, real_tol)
    # the parameter mode draws nothing unless a repair needs fresh gammas
    rng = as_generator(seed) if mode != "parameter" or isinstance(seed, np.random.Generator) else seed
    if mode == "parameter" and chunk_size < len(L):
        rng = as_generator(seed)
    if options is None:
        options = OPTIONS
    elif not isinstance(options, SolverOptions):
        raise ValueError(f"options must be a homotopy.SolverOptions, got {type(options).__name__}")
    if threads is not None and threads != options.threads:
        options = _with_threads(options, int(threads))
    if len(L) == 0:
        return []
    seed_rec = seed if not isinstance(seed, np.random.Generator) else None
    fused = mode == "parameter" and options.time_limit is None
    # the parameters l_e r_e^T: computed in the compiled pass, here only for whatever else needs them
    p = _parameters(L, Rr) if not fused or certify or digits is not None else None
    results = []
    for a in range(0, len(L), chunk_size):
        c = slice(a, a + chunk_size)
        if fused:
            results += _parameter_chunk(L[c], Rr[c], None if p is None else p[c], rng, options, seed_rec, certify,
                                        digits, real_tol)
        else:
            results += _long_way(mode, L[c], Rr[c], p[c], rng, options, seed_rec, certify, digits, real_tol)
    t1 = time.perf_counter()
    for r in results:
        r.timings["total"] = (t1 - t0) / len(results)
    return results if batched else results[0]


def _long_way(mode, L, Rr, p, rng, options, seed, certify, digits, real_tol):
    """Set-up, the whole pipeline of :func:`homotopy.solve.solve_homotopy` (endgame, jump
    detection, repair) and the classification of a chunk of instances."""
    t0 = time.perf_counter()
    su = _setup(mode, p, rng)
    t1 = time.perf_counter()
    out = solve_homotopy(su.homotopy, su.roots[None], options=options, rng=rng,
                         symmetry=_SWAP if su.symmetric else None, quality=su.quality)
    t2 = time.perf_counter()
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):   # failed paths' rows
        results = _classify(out, L, Rr, mode, seed, certify, digits, real_tol, p, su.symmetric)
    t3 = time.perf_counter()
    n = len(results)
    for r in results:
        r.timings.update({"setup": (t1 - t0) / n, "track": (t2 - t1) / n, "classify": (t3 - t2) / n})
    return results


@_LastCall
def _plan(options, real_tol):
    """The compiled first pass of the default mode for these options (:class:`~homotopy.tracker.FivePointPlan`)."""
    return _make_plan(_start_instance(), options, real_tol)


def _make_plan(instance, options, real_tol):
    """:class:`~homotopy.tracker.FivePointPlan` from a start instance ``(B0, roots, representatives)``
    (:func:`_start_instance`, or a candidate of ``studies/start_instance.py``)."""
    B0, X, rep = instance
    return FivePointPlan(_structure().program, _span_map(), B0, 0.5, _instance_coefficients(B0),
                         np.ascontiguousarray(X[rep]),
                         first_pass_tracker(options, "parameter"), options.refine_iterations,
                         (options.residual_tol, options.singular_condition, options.duplicate_tol), _SWAP,
                         _GROUP_OF, _observables(), real_tol)


def _parameter_chunk(L, Rr, p, rng, options, seed, certify, digits, real_tol):
    """The default mode on a chunk: the first pass, set-up to classification, in one compiled
    call (:class:`homotopy.tracker.FivePointPlan`); the instances it does not find clean (a path
    failed or ended singular or ill-conditioned, or two ends coincide) go the long way
    (:func:`_long_way`), which gives the clean ones the same results: its pipeline stops after
    the same first pass and verdict."""
    t0 = time.perf_counter()
    st = _plan(options, real_tol).run(L, Rr, options.threads)
    t1 = time.perf_counter()
    clean = st.clean
    N, P = st.code.shape
    every = np.count_nonzero(clean) == N
    idx = None if every else np.nonzero(clean)[0]

    def pick(a):        # the clean instances' rows (no indexing when every one is clean)
        return a if every else a[idx]

    k = N if every else len(idx)
    results = []
    if k:
        zero = np.zeros(k, dtype=np.int64)
        out = dict(x=pick(st.x), status=None, residual=pick(st.residual), condition=pick(st.condition),
                   jumps_detected=zero, jumps_repaired=zero, first_pass_distinct=zero + P,
                   work=pick(st.accepted + st.rejected).sum(axis=1, dtype=np.int64))
        report = (pick(st.z), pick(st.is_real), pick(st.observables), pick(st.E), pick(st.positive))
        results = _classify(out, pick(L), pick(Rr), "parameter", seed, certify, digits, real_tol,
                            None if p is None else pick(p), True, report)
        t2 = time.perf_counter()
        set_up, _, rest = (v / N for v in st.seconds.tolist())   # the compiled call's own split; its glue counts as tracking
        for r in results:
            r.timings.update({"setup": set_up, "track": (t1 - t0) / N - set_up - rest,
                              "classify": rest + (t2 - t1) / k})
    if k == N:
        return results
    bad = np.nonzero(~clean)[0]
    others = _long_way("parameter", L[bad], Rr[bad], _parameters(L[bad], Rr[bad]) if p is None else p[bad], rng,
                       options, seed, certify, digits, real_tol)
    merged = [None] * N
    for i, r in zip(np.nonzero(clean)[0], results):
        merged[i] = r
    for i, r in zip(bad, others):
        merged[i] = r
    return merged


def solve_five_point(left, right=None, *, seed=None, mode: str = "parameter", certify: bool = False,
                     digits: int = None, options: SolverOptions = None,
                     real_tol: float = 1e-8, threads: int = None) -> FivePointResult:
    """Every solution of the relative orientation problem for five ray pairs.

    Parameters
    ----------
    left, right : array_like (5, 3)
        Left and right ray directions (non-zero, finite; normalised here), or
        a :class:`~relori.rays.RayPairs` of five pairs as ``left`` alone.
    seed : int, numpy.random.Generator or None
        Start system, patches and gamma (and the fresh gammas of a repair);
        same seed, same result.
    mode : {"parameter", "symmetric", "linear_product"}
        See the module docstring; all return the same solution set.
    certify : bool
        True or False (other truthy values are refused).  Prove each solution (the compiled Krawczyk test in outward-rounded
        interval arithmetic; Smale's alpha test in exact rational arithmetic
        for any point it cannot certify), their distinctness and the realness
        of the real ones; 20 certified distinct roots prove the set complete
        (``complete``).
    digits : int, optional
        Polish every solution in mpmath to this many digits (16 to
        :data:`MAX_DIGITS` = 2000, about 3 s; the time grows faster than the
        digits); the mpmath points are in ``polished``.
    options : homotopy.SolverOptions, optional
        Tracker, endgame and repair settings; default :data:`OPTIONS` (the
        :data:`~homotopy.tracker.FAST` tracker).
    real_tol : float
        Relative imaginary part below which a solution counts as real, in
        (0, 1).
    threads : int, optional
        Threads of the compiled tracker (default: every core of the process).

    Returns
    -------
    FivePointResult

    Raises
    ------
    ValueError
        Naming the argument if the input is not five real, finite, non-zero
        ray pairs (complex and boolean rays are refused, not cast), or an
        option is bad (``seed`` is checked in every mode).

    Notes
    -----
    Thread-safe: no global state is read or changed (the mpmath polishing
    of ``digits`` works in a private mpmath context), so calls from several
    threads give the results of serial calls.

    Conventions
    -----------
    See the module docstring.

    References
    ----------
    Rev (8), (16), (33), (77), App. C; IJCV §9.

    Examples
    --------
    >>> from relori.rays import synthetic_scene
    >>> from relori import quaternion as quat
    >>> s = synthetic_scene(5, rng=1)
    >>> res = solve_five_point(s.rays, seed=0)
    >>> res.n_finite, res.n_real % 4
    (20, 0)
    >>> err = [quat.angle_between(q, s.q) for q in res.q[res.is_positive].real]
    >>> bool(min(err) < 1e-8)
    True
    """
    if not (isinstance(left, RayPairs) or (type(left) is np.ndarray and left.ndim == 2)):
        L = _finite_real(left, "left")     # a batch is refused here; the rest checks _as_ray_arrays
        if L.ndim != 2:
            raise ValueError(f"left must have shape (5, 3), got {L.shape}; "
                             "use solve_five_point_batch for batches")
    return solve_five_point_batch(left, right, seed=seed, mode=mode, certify=certify,
                                  digits=digits, options=options, real_tol=real_tol, threads=threads)


_NAMES = [s.value for s in _STATUS_LIST]
_SUCC, _SING, _INF = (STATUS_CODES[PathStatus.SUCCESS], STATUS_CODES[PathStatus.SINGULAR],
                      STATUS_CODES[PathStatus.AT_INFINITY])


@lru_cache(maxsize=None)
def _quadratic_forms():
    """Constant tensors, flattened to (16, 9) and (16, 3): ``R(q)_kl = q_i q_j C[i, j, k, l] / (q.q)``
    (IJCV (53)) and ``b_k = d_i q_j D[i, j, k] / (q.q)`` (``b = d q*``, Rev (10))."""
    I4 = np.eye(4)
    C = np.empty((4, 4, 3, 3))
    D = np.empty((4, 4, 3))
    Rq = lambda v: quat.to_matrix(v, normalize=False)
    for i in range(4):
        for j in range(4):
            C[i, j] = 0.5 * (Rq(I4[i] + I4[j]) - Rq(I4[i]) - Rq(I4[j])) if i != j else Rq(I4[i])
            D[i, j] = quat.multiply(I4[i], quat.conjugate(I4[j]))[1:]
    return _frozen(C.reshape(16, 9), D.reshape(16, 3))


@lru_cache(maxsize=None)
def _observables():
    """R(q) (9 entries) and b = d q* (3) as one polynomial map.

    With ``q . q = d . d = 1`` these are the rotation matrix of IJCV (53) and
    the baseline of Rev (10) (``R R^T = I``, ``b . b = 1``); evaluated by the
    compiled core at every endpoint (:func:`homotopy.tracker.endpoint_report`),
    which then forms ``E = -[b]x R / sqrt(2)`` (:func:`homotopy.tracker.cheirality`).
    """
    from homotopy.tracker import PolynomialMap
    C, D = _quadratic_forms()
    C = C.reshape(4, 4, 3, 3)
    D = D.reshape(4, 4, 3)
    polys = [dict() for _ in range(12)]
    unit = np.eye(8, dtype=np.int64)
    for i in range(4):
        for j in range(4):
            for r in range(9):                                   # R_kl = q_i q_j C[i, j, k, l]
                e, c = tuple(unit[i] + unit[j]), C[i, j].ravel()[r]
                if c != 0.0:
                    polys[r][e] = polys[r].get(e, 0.0) + c
            for k in range(3):                                   # b_k = d_i q_j D[i, j, k]
                e, c = tuple(unit[4 + i] + unit[j]), D[i, j, k]
                if c != 0.0:
                    polys[9 + k][e] = polys[9 + k].get(e, 0.0) + c
    exps = [np.array(list(pk.keys()), dtype=np.int64).reshape(-1, 8) for pk in polys]
    coefs = [np.array(list(pk.values())) for pk in polys]
    return PolynomialMap(PolynomialSystem(exps, coefs))


def _classify(out, L, Rr, mode, seed, certify, digits, real_tol, p, symmetric, report=None):
    """Classify the endpoints of all instances at once; one FivePointResult each.

    The compiled endpoint report gives, per solution (the tracked ones and, in
    the symmetric modes, their swaps ``(q, d) -> (d, q)``), the bilinear-unit or
    canonical real representative (``q . q = d . d = 1``; real ones unit with
    the first non-negligible component positive, IJCV §9.1), its realness and
    R, b, E; the compiled :func:`homotopy.tracker.cheirality` decides
    positivity (IJCV (2)-(5), both baseline signs) and the sign conventions,
    numpy the twisted-pair partners, on whole arrays.
    """
    status, cond, resid = out["status"], out["condition"], out["residual"]
    # the common case: every path at a non-singular root (always so with the fused pass's report)
    all_ok = report is not None or not (status != _SUCC).any()
    if symmetric:
        cond, resid = np.concatenate((cond, cond), axis=1), np.concatenate((resid, resid), axis=1)
        status = status if all_ok else np.concatenate((status, status), axis=1)
    N, P = cond.shape
    # a solution is real when its bilinear-unit groups have a negligible imaginary part (a real
    # direction times any complex factor becomes real, up to sign, under this scaling)
    if report is not None:
        singular = finite = tol = None
    elif all_ok:
        singular = finite = None
        tol = np.maximum(cond, 1e8) * (real_tol * 1e-8)
    else:
        singular = status == _SING
        finite = (status == _SUCC) | singular
        tol = np.where(finite, np.where(singular, real_tol, real_tol * np.maximum(1.0, cond * 1e-8)), -1.0)
    if report is not None:     # from the fused first pass (every path good): the same computation
        Z, is_real, obs, E, is_pos = report
    else:
        Z, _, is_real, obs = endpoint_report(out["x"], _GROUP_OF, tol, _observables(),
                                             image=_SWAP if symmetric else None)
        # positivity (IJCV (2)-(5), both baseline signs), the better baseline sign and E's canonical
        # sign (relori.solutions.normalize_essential), in place, compiled: homotopy.tracker.cheirality
        E, is_pos = cheirality(obs, Z, is_real, L, Rr)
    q, d = Z[:, :, :4], Z[:, :, 4:]
    Rm, bv = obs[..., :9].reshape(N, P, 3, 3), obs[..., 9:12]
    if mode == "linear_product":
        X = out["x"]
        Dm = projective_distance(X[:, :, None, :], _swap(X)[:, None, :, :], _GROUPS)   # (N, P, P)
        if not all_ok:
            Dm = np.where(finite[:, None, :], Dm, np.inf)
        jmin = np.argmin(Dm, axis=-1)
        partner = np.where(np.take_along_axis(Dm, jmin[..., None], -1)[..., 0] < 1e-6, jmin, -1)
        factor = 1
    else:   # the second half of the paths are the swaps of the first
        partner = _half_turn_partners(N, P)
        factor = 2
    if all_ok:
        n_inf = n_failed = [0] * N
        all_finite = [True] * N
        names = [_NAMES[_SUCC]] * P
    else:
        inf = (status == _INF).sum(axis=1)
        n_inf, n_failed = inf.tolist(), ((~finite).sum(axis=1) - inf).tolist()
        all_finite = finite.all(axis=1).tolist()
    jd, jr, fp = out["jumps_detected"].tolist(), out["jumps_repaired"].tolist(), out["first_pass_distinct"].tolist()
    work = out["work"].tolist()
    no_singular = np.zeros(P, dtype=bool)
    Xfull = None
    results = []
    for i in range(N):
        if all_finite[i]:
            sel = slice(None)
            dual = partner[i]
        else:
            sel = finite[i]
            idx = np.cumsum(sel) - 1                      # path index -> solution index
            pf = partner[i][sel]
            dual = np.where((pf >= 0) & finite[i][np.maximum(pf, 0)], idx[np.maximum(pf, 0)], -1)
        res = FivePointResult(
            q=q[i, sel], d=d[i, sel], R=Rm[i, sel], b=bv[i, sel], E=E[i, sel], is_real=is_real[i, sel],
            is_positive=is_pos[i, sel], is_singular=no_singular.copy() if all_ok else singular[i, sel],
            dual_index=dual, residual=resid[i, sel], condition=cond[i, sel],
            path_status=list(names) if all_ok else [_NAMES[v] for v in status[i].tolist()],
            n_paths=P, n_at_infinity=n_inf[i], n_failed=n_failed[i],
            jumps_detected=jd[i] * factor, jumps_repaired=jr[i] * factor, mode=mode, seed=seed,
            first_pass_distinct=fp[i] * factor, n_steps=work[i])
        if certify or digits is not None:
            if Xfull is None:
                Xfull = np.concatenate([out["x"], _swap(out["x"])], axis=1) if symmetric else out["x"]
            if certify:
                _certify(res, Xfull[i, sel], p[i])
            if digits is not None:
                _polish(res, Xfull[i, sel], p[i], digits)
        results.append(res)
    return results


@lru_cache(maxsize=64)
def _half_turn_partners(N, P):
    """Path p's twisted-pair partner when the second half of the paths are the swaps of the first."""
    return np.broadcast_to((np.arange(P) + P // 2) % P, (N, P))


@lru_cache(maxsize=None)
def _basis_matrices() -> np.ndarray:
    """``B[a, b]`` with ``M(l, r) = sum_ab l_a r_b B[a, b]`` (Rev (14)); shape (3, 3, 4, 4)."""
    E3 = np.eye(3)
    B = np.empty((3, 3, 4, 4))
    for a in range(3):
        for b in range(3):
            B[a, b] = coplanarity.bilinear_matrices(RayPairs(E3[a][None], E3[b][None]))[0]
    return _frozen(B)


def _real_patches(X, n_candidates: int = 64):
    """Real unit patches (one per group) under which every root is well scaled.

    The certified system must be real, so its patches are real.  A root whose
    ``q`` (or ``d``) is nearly orthogonal to the patch gets huge coordinates
    in that chart and a needlessly large alpha; of ``n_candidates`` fixed
    random real unit vectors, each group takes the one that maximises the
    smallest ``|a . x_g| / |x_g|`` over the roots ``X`` (k, 8).
    """
    A = np.zeros((2, 8))
    cand = np.random.default_rng(0).standard_normal((n_candidates, 4))
    cand /= np.linalg.norm(cand, axis=1, keepdims=True)
    for g, idx in enumerate(_GROUPS):
        v = X[:, list(idx)]
        v = v / np.linalg.norm(v, axis=1, keepdims=True)
        score = np.abs(v @ cand.T).min(axis=0) if len(v) else np.ones(n_candidates)
        A[g, list(idx)] = cand[int(np.argmax(score))]
    return A


def _certify(res, X, p):
    from homotopy.certify import certify as _cert
    f = five_point_system()
    coef = f.coefficients(p).real if np.isrealobj(p) or np.allclose(np.imag(p), 0) else f.coefficients(p)
    A = _real_patches(X)
    Xn = normalize_to_patches(X, _GROUPS, A)
    c = _cert(f, Xn, coefficients=np.asarray(coef, dtype=np.complex128), patches=A + 0j, real=True)
    res.certified = np.asarray(c.certified, dtype=bool)
    isr = np.asarray(c.is_real)
    res.certified_real = (isr == 1) if isr.dtype != object else np.array([v is True for v in isr])
    res.complete = bool(c.proves_complete(MULTIHOMOGENEOUS_BOUND))
    res.certification = c


def _polish(res, X, p, digits):
    from homotopy.polish import polish as _pol
    f = five_point_system()
    A = _real_patches(X)
    Xn = normalize_to_patches(X, _GROUPS, A)
    pr = _pol(f, Xn, coefficients=f.coefficients(p), patches=A + 0j, digits=digits)
    res.polished = pr
    res.digits = digits
