"""Scenes on and near critical surfaces (IJCV section 12, Appendices B-C; issue 6 item 5).

For every form of the critical surface -- the hyperboloid of one sheet and
the degenerate forms of IJCV Appendix C (elliptic cone, circular cylinder,
hyperbolic paraboloid, two intersecting planes) -- and for the U-shaped
valley of IJCV section 12, scenes are generated with
``relori.critical.critical_scene`` / ``valley_scene`` (noise-free, points in
front of both cameras), with ``--points`` points each, and measured against
generic scenes (``relori.synthetic_scene``):

(a) the least-squares error ``E(t) = sum_i [b l' r]^2`` at ``(q, b)`` moved a
    step ``t`` along the critical direction ``(δb, δω)``
    (``relori.critical.error_along``: ``q`` rotated by ``t δω``,
    ``b <- b + t δb`` renormalised): the exponent ``p`` of ``E ~ t^p``
    fitted to log E against log t for ``t`` in [1e-4, 1e-2] -- on the
    surface along its critical direction, on the surface along a random
    direction, and for generic scenes;
(b) as the points move off the surface (relative distance ``δ``: every
    point displaced along the surface normal by ``+-δ`` times its distance
    from the right centre), the condition number of the normal matrix at
    the true solution -- ``relori.refine(..., weights="unit").condition``
    from ``relori.iterative``, cross-checked by
    ``relori.critical.fit_critical_surface`` (the Gauss-Newton normal matrix
    of the triple products in ``(δb, δω)`` on ``b . δb = 0``) -- its
    log-log slope against ``δ``, the dimension of its null space on the
    surface; the iterations ``relori.refine`` needs from a start rotated by
    0.05 rad (best baseline) and the rotation error it ends with; and the
    rotation error of the least-squares solution with ``--noise`` px of
    pixel noise.  For the valley also a sweep of the valley's width over
    the flying height (critical at 1);
(c) what ``relori.solve_five_point`` reports on five points of such scenes
    (``--n5-exact`` instances on the surface, ``--n5`` at each further
    offset, and generic ones): status and message, singular endpoints, the
    condition number at the root nearest the truth, the distance from that
    root to the nearest other one (near-coincident roots), whether the truth
    is found, and the number of distinct real solutions modulo 4 (IJCV
    section 9.3: "not a multiple of four" on a critical surface); off the surface
    also the wall time per instance against the 0.1 s of issue 12 and the answer
    against an mpmath polish of it (``digits=30``): every endpoint a root, the
    non-singular ones to their accuracy, and how many distinct roots they are.

Usage::

    python -m studies.critical_surfaces [--n 20] [--points 30] [--n5 4] [--n5-exact 2]
        [--noise 0.5] [--seed 0] [--workers 2]
"""

from __future__ import annotations

import sys
import time
from collections import Counter

import numpy as np

from relori import critical as cr
from relori import quaternion as quat
from relori import refine, solve_five_point, synthetic_scene
from homotopy.jumps import projective_distance
from relori.solutions import d_from_qb

from ._common import (Progress, child_seed, fraction_cell, int_seed, machine_description,
                      markdown_table, median_ci, make_parser, new_figure, run_tasks, save_figure,
                      write_report)

NAME = "critical_surfaces"
FORMS = cr.SCENE_FORMS + ("valley",)
KINDS = FORMS + ("generic",)
LABEL = {
    "hyperboloid": "hyperboloid of one sheet",
    "elliptic_cone": "elliptic cone",
    "circular_cylinder": "circular cylinder",
    "hyperbolic_paraboloid": "hyperbolic paraboloid",
    "intersecting_planes": "two intersecting planes",
    "valley": "U-shaped valley",
    "generic": "generic scene",
}
REF = {
    "hyperboloid": "(75), App. B", "elliptic_cone": "(98)-(99)", "circular_cylinder": "(100)-(102)",
    "hyperbolic_paraboloid": "(103)-(106)", "intersecting_planes": "(107)-(110)", "valley": "§12",
    "generic": "",
}
T_STEPS = np.logspace(-4, -2, 9)            # steps of the exponent fit (part a)
T_WIDE = np.logspace(-7, -0.5, 27)          # steps of the figure
OFFSETS = (0.0, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1)
SLOPE_LO, SLOPE_HI = 1e-7, 1e-4             # δ range of the condition-number slope (first order)
WRONG = 1e-3                                # rad: refine ended away from the truth
FIGURE_OFFSETS = (0.0, 1e-5, 1e-3)
RATIOS = (0.5, 0.7, 0.8, 0.9, 0.95, 0.99, 1.0, 1.01, 1.05, 1.1, 1.25, 1.5)
VALLEY_HEIGHT = 2.5
# (1e-8 last: the solver seeds of the other δ, keyed by the index, stay those of earlier reports)
OFFSETS5 = (0.0, 1e-6, 1e-4, 1e-2, 1e-8)
REF_DIGITS = 30                             # mpmath polish of the near-surface answers (the reference)
SAME_POLISHED = 1e-15                       # polished roots closer than this are one (half the digits)
NEAR_TIME = 0.1                             # s per instance near and on the surface (issue 12)
START_ANGLE = 0.05                          # rad, start of the iterations in part (b)
SINGULAR_FIT = 1e24                         # fit condition: s_min / s_max below 1e-12
NULL_REL = 1e-12                            # singular values below this (relative) count as zero
SAME_ROOT = 1e-6                            # distance of two solutions that are one
NEAR_REAL = 1e-5                            # imaginary part / merge distance of a multiple root
SOLVER_SINGULAR = 1e8                       # homotopy.SolverOptions.singular_condition
MULT_DOUBLE, MULT_TRIPLE = 1e-6, 1e-9       # relative quadratic coefficient of the reduced equation
# seed streams
_SCENE, _GENERIC, _DIR, _START, _FIVE, _SOLVE, _VALLEY = range(7)


# --------------------------------------------------------------------------- scenes
def make_scene(kind: str, n: int, ss, offset: float = 0.0, noise_px: float = 0.0):
    """Scene of ``kind`` (a form, ``"valley"`` or ``"generic"``) with seed sequence ``ss``."""
    if kind == "generic":
        return synthetic_scene(n, rng=ss, noise_px=noise_px)
    if kind == "valley":
        return cr.valley_scene(n, rng=ss, offset=offset, noise_px=noise_px, height=VALLEY_HEIGHT)
    return cr.critical_scene(n, kind, rng=ss, offset=offset, noise_px=noise_px)


def _random_direction(b, ss):
    """Random unit (δb, δω) with b . δb = 0 (unit-baseline coordinates)."""
    g = np.random.default_rng(ss)
    v = g.standard_normal(6)
    bh = b / np.linalg.norm(b)
    v[:3] -= (v[:3] @ bh) * bh
    v /= np.linalg.norm(v)
    return np.linalg.norm(b) * v[:3], v[3:]


def _slope(x, y):
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    if ok.sum() < 2:
        return np.nan
    return float(np.polyfit(np.log(x[ok]), np.log(y[ok]), 1)[0])


def _rot_err(q, q_true):
    return float(quat.angle_between(q, q_true))


def _base_err(b, b_true):
    c = np.clip(b @ b_true / (np.linalg.norm(b) * np.linalg.norm(b_true)), -1.0, 1.0)
    return float(np.arccos(c))


def _start(q, ss):
    ax = np.random.default_rng(ss).standard_normal(3)
    return quat.update(q, START_ANGLE * ax / np.linalg.norm(ax), form="exact")


# --------------------------------------------------------------------------- parts (a), (b)
def _measure(s, q_start, noisy):
    """Normal-matrix condition (library and fit), null space, iterations, accuracy at one scene."""
    r0 = refine(s.rays, s.q, s.b, weights="unit")
    fit = cr.fit_critical_surface(s.rays, s.q, s.b)
    sv = fit.singular_values
    r = refine(s.rays, q_start, weights="unit")
    rn = refine(noisy.rays, s.q, s.b, weights="unit")
    return dict(lib_cond=float(r0.condition), fit_cond=float(fit.condition),
                nullity=int(np.sum(sv <= NULL_REL * sv[0])), fit_form=fit.surface.classify(1e-6),
                nit=int(r.iterations), success=bool(r.success), status=int(r.status),
                error=float(r.error),
                rot_err=_rot_err(r.q, s.q), base_err=_base_err(r.b, s.b),
                noisy_rot=_rot_err(rn.q, s.q), noisy_base=_base_err(rn.b, s.b),
                noisy_ok=bool(rn.success))


def scene_task(seed, k, i, points, noise):
    """Parts (a) and (b) for scene i of kind KINDS[k]: exponents and the distance sweep."""
    kind = KINDS[k]
    ss = child_seed(seed, _GENERIC, i) if kind == "generic" else child_seed(seed, _SCENE, k, i)
    s0 = make_scene(kind, points, ss)
    q_start = _start(s0.q, child_seed(seed, _START, k, i))
    rdb, rdw = _random_direction(s0.b, child_seed(seed, _DIR, k, i))
    out = dict(kind=kind, i=i)
    if kind == "generic":
        # generic points: along a random direction (every direction is generic here)
        out["p_random"] = _slope(T_STEPS, cr.error_along(s0.rays, s0.q, s0.b, rdb, rdw, T_STEPS))
        out["p_critical"] = np.nan
        out["sweep"] = {None: _measure(s0, q_start, make_scene(kind, points, ss, noise_px=noise))}
        if i == 0:
            out["curves"] = {None: cr.error_along(s0.rays, s0.q, s0.b, rdb, rdw, T_WIDE)}
        return out
    db, dw = s0.surface.delta_b, s0.surface.delta_omega
    out["p_critical"] = _slope(T_STEPS, cr.error_along(s0.rays, s0.q, s0.b, db, dw, T_STEPS))
    out["p_random"] = _slope(T_STEPS, cr.error_along(s0.rays, s0.q, s0.b, rdb, rdw, T_STEPS))
    sweep, curves = {}, {}
    for off in OFFSETS:
        s = s0 if off == 0 else make_scene(kind, points, ss, offset=off)
        sweep[off] = _measure(s, q_start, make_scene(kind, points, ss, offset=off, noise_px=noise))
        sweep[off]["rel_dist"] = float(np.median(s.relative_distance))
        if i == 0 and off in FIGURE_OFFSETS:
            curves[off] = cr.error_along(s.rays, s.q, s.b, db, dw, T_WIDE)
    out["sweep"] = sweep
    if curves:
        out["curves"] = curves
    return out


def valley_task(seed, i, points, noise):
    """The valley's width over its flying height swept through 1 (critical) for scene i."""
    ss = child_seed(seed, _VALLEY, i)
    rows = {}
    for ratio in RATIOS:
        s = cr.valley_scene(points, rng=ss, height=VALLEY_HEIGHT, width=ratio * VALLEY_HEIGHT)
        sn = cr.valley_scene(points, rng=ss, height=VALLEY_HEIGHT, width=ratio * VALLEY_HEIGHT,
                             noise_px=noise)
        m = _measure(s, _start(s.q, child_seed(seed, _START, 99, i)), sn)
        db, dw = s.surface.delta_b, s.surface.delta_omega
        m["p_cyl"] = _slope(T_STEPS, cr.error_along(s.rays, s.q, s.b, db, dw, T_STEPS))
        m["rel_dist"] = float(np.median(s.relative_distance))
        rows[ratio] = m
    return dict(i=i, rows=rows)


# --------------------------------------------------------------------------- part (c)
def _sign_dist(q1, d1, q2, d2):
    """Distance between (q1, d1) and (q2, d2) in P^3 x P^3 modulo the signs of q and d."""
    dq = np.minimum(np.linalg.norm(q1 - q2, axis=-1), np.linalg.norm(q1 + q2, axis=-1))
    dd = np.minimum(np.linalg.norm(d1 - d2, axis=-1), np.linalg.norm(d1 + d2, axis=-1))
    return np.hypot(dq, dd)


def five_task(seed, k, o, off, i):
    """Part (c): solve five points of scene i of kind KINDS[k] at relative distance ``off`` (index o)."""
    kind = KINDS[k]
    off = None if kind == "generic" else float(off)
    ss = child_seed(seed, _GENERIC, 10 ** 6 + i) if kind == "generic" else child_seed(seed, _FIVE, k, i)
    s = make_scene(kind, 5, ss, offset=off or 0.0)
    solve_seed = int_seed(child_seed(seed, _SOLVE, k, o, i))
    t = time.perf_counter()
    res = solve_five_point(s.rays, seed=solve_seed)
    dt = time.perf_counter() - t
    qt = s.q
    dt_ = d_from_qb(s.q, s.b / np.linalg.norm(s.b))
    out = dict(kind=kind, offset=off, i=i, seed=solve_seed, time=dt, status=res.status,
               **(_reference(s.rays, solve_seed, res) if off else {}),
               message=res.message, n_finite=res.n_finite, n_singular=res.n_singular,
               n_real=res.n_real, n_positive=res.n_positive, n_failed=res.n_failed,
               n_at_infinity=res.n_at_infinity, first_pass=res.first_pass_distinct)
    if res.n_finite == 0:
        out.update(found=False, dist=np.inf, cond=np.nan, sep=np.nan, singular=False, distinct_real=0,
                   distinct_near_real=0, lost=True)
        return out
    dist = _sign_dist(res.q, res.d, qt, dt_)
    j = int(np.argmin(dist))
    others = np.delete(np.arange(res.n_finite), j)
    sep = float(np.min(_sign_dist(res.q[others], res.d[others], res.q[j], res.d[j]))) if others.size else np.inf
    # distinct real solutions (copies of a multiple root merged)
    Qr, Dr = res.q[res.is_real].real, res.d[res.is_real].real
    reps = []
    for a in range(len(Qr)):
        if not any(_sign_dist(Qr[a], Dr[a], Qr[r], Dr[r]) < SAME_ROOT for r in reps):
            reps.append(a)
    # the same with a looser test of realness: a double root is only accurate to ~sqrt(eps),
    # so its copies may carry imaginary parts above the solver's real_tol
    imag = np.linalg.norm(res.q.imag, axis=1) + np.linalg.norm(res.d.imag, axis=1)
    nr = imag < NEAR_REAL
    Qn, Dn = res.q[nr].real, res.d[nr].real
    Qn = Qn / np.linalg.norm(Qn, axis=1, keepdims=True)
    Dn = Dn / np.linalg.norm(Dn, axis=1, keepdims=True)
    reps2 = []
    for a in range(len(Qn)):
        if not any(_sign_dist(Qn[a], Dn[a], Qn[r], Dn[r]) < NEAR_REAL for r in reps2):
            reps2.append(a)
    out.update(found=bool(dist[j] < SAME_ROOT and res.is_real[j]), dist=float(dist[j]),
               cond=float(res.condition[j]), sep=sep, singular=bool(res.is_singular[j]),
               distinct_real=len(reps), distinct_near_real=len(reps2),
               lost=bool(dist[j] >= SAME_ROOT))
    return out


_GROUPS = [(0, 1, 2, 3), (4, 5, 6, 7)]


def _reference(rays, solve_seed, res):
    """The answer ``res`` against an mpmath polish of it (``digits=REF_DIGITS``, the same solve).

    Off the surface every root is simple.  A non-singular endpoint is right when the polish
    converges from it (quadratically: a simple root nearby) and it lies within ``64 eps cond``
    of its polished root (the attainable accuracy of a double-precision Newton fixed point);
    ``nonsingular_right``: all of them are, and the answer is the same as ``res``'s.  A singular
    endpoint is flagged; ``singular_roots`` counts those from which the polish converges (a
    near-singular root, not the mean of a cluster of them).  ``distinct`` counts the distinct
    polished roots (20: the answer is the whole solution set; fewer: a flagged cluster's mean
    returned in copies)."""
    ref = solve_five_point(rays, seed=solve_seed, digits=REF_DIGITS)
    same = ref.n_finite == res.n_finite and bool(np.array_equal(ref.is_singular, res.is_singular))
    if ref.n_finite == 0 or not same:
        return dict(nonsingular_right=False, singular_roots=0, distinct=0)
    P = ref.polished
    Z = np.concatenate([res.q, res.d], axis=1)
    ns = ~res.is_singular
    d = projective_distance(Z, P.x_complex, _GROUPS)
    ok = P.converged[ns] & (d[ns] <= 64 * np.finfo(float).eps * np.maximum(1.0, res.condition[ns]))
    X = P.x_complex[P.converged]
    D = projective_distance(X[:, None, :], X[None, :, :], _GROUPS)
    distinct = int(sum(not (D[a, :a] < SAME_POLISHED).any() for a in range(len(X))))
    return dict(nonsingular_right=bool(ok.all()), singular_roots=int(P.converged[~ns].sum()), distinct=distinct)


def multiplicity_task(seed, k, i):
    """Whether the true root of five points on the surface is a double or a higher root.

    Lyapunov-Schmidt: with ``v`` the kernel and ``u`` the cokernel of the 5x5
    Jacobian of the five triple products in ``(δb, δω)`` (on ``b . δb = 0``),
    the reduced equation is ``g(s) = u . F(x0 + s v + ...) = c2 s^2 + c3 s^3 + ...``;
    ``c2 = u . F''(v, v) / 2`` does not depend on the curve chosen, and the root
    is double when it is non-zero.  Returns ``|u . w| / |w|`` with
    ``w = F(perturb(t)) / t^2`` at a small ``t``.
    """
    kind = KINDS[k]
    s = make_scene(kind, 5, child_seed(seed, _FIVE, k, i))
    bh = s.b / np.linalg.norm(s.b)
    basis = np.linalg.svd(bh[None])[2][1:]            # two unit vectors perpendicular to b
    cols = [cr.triple_product_derivatives(s.rays, s.q, bh, e, np.zeros(3)) for e in basis]
    cols += [cr.triple_product_derivatives(s.rays, s.q, bh, np.zeros(3), e) for e in np.eye(3)]
    U, sv, Vt = np.linalg.svd(np.column_stack(cols))
    u, v = U[:, -1], Vt[-1]
    # F'' along the curve of relori.critical.perturb, exactly: with B = b, B' = δb,
    # B'' = -|δb|^2 b (unit b, δb ⊥ b), L' = δω x l', L'' = δω x (δω x l'):
    # d^2/dt^2 [B L r] = [B'' L r] + 2 [B' L' r] + [B L'' r]
    db, dw = v[:2] @ basis, v[2:]
    lp = s.rays.left @ s.R.T
    r = s.rays.right
    L1 = np.cross(dw, lp)
    L2 = np.cross(dw, L1)
    w = (-(db @ db) * np.cross(lp, r) @ bh + 2 * np.einsum("ij,j->i", np.cross(L1, r), db)
         + np.cross(L2, r) @ bh)
    return dict(kind=kind, i=i, c2=float(abs(u @ w) / np.linalg.norm(w)),
                corank=int(np.sum(sv <= 1e-10 * sv[0])))


# --------------------------------------------------------------------------- summaries
def _med(x):
    x = np.asarray([v for v in x if v is not None and not np.isnan(v)], float)
    return float(np.median(x)) if x.size else np.nan


def _rng(x):
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return (float(x.min()), float(x.max())) if x.size else (np.nan, np.nan)


def _e(v, p=1):
    if v is None or np.isnan(v):
        return "—"
    return "inf" if v == np.inf else f"{v:.{p}e}"


def _statuses(ms):
    return ", ".join(f"{a}×{b}" for a, b in sorted(Counter(m["status"] for m in ms).items(), reverse=True))


def _f(v, p=3):
    return "—" if v is None or not np.isfinite(v) else f"{v:.{p}f}"


def _cond_slope(sweep):
    """Log-log slope of the fit condition against δ on [SLOPE_LO, SLOPE_HI]."""
    offs = [o for o in OFFSETS if SLOPE_LO <= o <= SLOPE_HI]
    return _slope(offs, [sweep[o]["fit_cond"] for o in offs])


def summarise(scenes, valley, five, mult):
    by = {k: [r for r in scenes if r["kind"] == k] for k in KINDS}
    S = {}
    for k in KINDS:
        rs = by[k]
        d = dict(n=len(rs), p_critical=[r["p_critical"] for r in rs],
                 p_random=[r["p_random"] for r in rs])
        if k == "generic":
            d["sweep"] = {None: [r["sweep"][None] for r in rs]}
        else:
            d["sweep"] = {o: [r["sweep"][o] for r in rs] for o in OFFSETS}
            d["cond_slopes"] = [_cond_slope(r["sweep"]) for r in rs]
        S[k] = d
    V = {ratio: [v["rows"][ratio] for v in valley] for ratio in RATIOS}
    F = {}
    for r in five:
        F.setdefault((r["kind"], r["offset"]), []).append(r)
    M = {k: [m for m in mult if m["kind"] == k] for k in FORMS}
    return S, V, F, M


# --------------------------------------------------------------------------- report
def _verdict_range(vals, target, tol):
    v = np.asarray(vals, float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return "not measured"
    ok = np.abs(v - target) <= tol
    if ok.all():
        return f"confirmed (all {v.size} within {target} ± {tol})"
    return f"not confirmed ({int((~ok).sum())} of {v.size} outside {target} ± {tol})"


def _med_cell(vals, fmt=_f):
    v = np.asarray(vals, float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return "—", "—"
    med, (lo, hi) = median_ci(v)
    mn, mx = v.min(), v.max()
    return f"median {fmt(med)} (range {fmt(mn)} – {fmt(mx)}, n = {v.size})", f"[{fmt(lo)}, {fmt(hi)}]"


def _report(args, argv, S, V, F, M, offs5, machine, elapsed, library_notes):
    rows = []
    # (a) exponents
    for k in FORMS:
        m, ci = _med_cell(S[k]["p_critical"])
        rows.append((f"(a) {LABEL[k]} {REF[k]}: exponent of the error along the critical direction",
                     "4: \"the fourth ... power of this distance\" instead of the square (IJCV §12)",
                     m, ci, _verdict_range(S[k]["p_critical"], 4.0, 0.1)))
    pr = sum((S[k]["p_random"] for k in FORMS), [])
    m, ci = _med_cell(pr)
    rows.append(("(a) the same scenes along a random direction", "2 (only the critical direction is flat)",
                 m, ci, _verdict_range(pr, 2.0, 0.1)))
    m, ci = _med_cell(S["generic"]["p_random"])
    rows.append(("(a) generic scenes (`synthetic_scene`), random direction", "2: \"normally ... quadratically\"",
                 m, ci, _verdict_range(S["generic"]["p_random"], 2.0, 0.1)))
    # (b) conditioning
    on_fit = [s["fit_cond"] for k in FORMS for s in S[k]["sweep"][0.0]]
    k_sing = int(np.sum(np.asarray(on_fit) >= SINGULAR_FIT))
    c = fraction_cell(k_sing, len(on_fit))
    rows.append(("(b) on the surface: normal matrix numerically singular (s_min / s_max < 1e-12)",
                 "singular: the error does not change to first order along (δb, δω) (IJCV (72))",
                 c[0], c[1], "confirmed" if k_sing == len(on_fit) else "not confirmed"))
    slopes = sum((S[k]["cond_slopes"] for k in FORMS), [])
    m, ci = _med_cell(slopes)
    rows.append((f"(b) condition number vs relative distance δ: log-log slope, δ in [{SLOPE_LO:g}, {SLOPE_HI:g}]",
                 "\"ill conditioned near ... a critical surface\" (IJCV §12); first-order theory: "
                 "smallest eigenvalue ∝ δ², slope −2",
                 m, ci, _verdict_range(slopes, -2.0, 0.15)))
    gen_cond = [s["fit_cond"] for s in S["generic"]["sweep"][None]]
    m, ci = _med_cell(gen_cond, lambda v: f"{v:.2e}")
    rows.append(("(b) generic scenes: condition number", "well conditioned", m, ci, "measured"))
    nit_on = [s["nit"] for k in FORMS for s in S[k]["sweep"][0.0]]
    nit_gen = [s["nit"] for s in S["generic"]["sweep"][None]]
    m1, ci1 = _med_cell(nit_on, lambda v: f"{v:.0f}")
    m2, _ = _med_cell(nit_gen, lambda v: f"{v:.0f}")
    rows.append((f"(b) iterations of `refine` from a {START_ANGLE} rad start: on the surface / generic",
                 "\"iterative algorithms based on local linearization tend to require many steps\" (IJCV §12)",
                 f"{m1}; generic {m2}", ci1,
                 "confirmed" if np.median(nit_on) >= 2 * np.median(nit_gen) else "not confirmed"))
    er_on = [s["rot_err"] for k in FORMS for s in S[k]["sweep"][0.0]]
    er_gen = [s["rot_err"] for s in S["generic"]["sweep"][None]]
    m1, ci1 = _med_cell(er_on, lambda v: f"{v:.1e}")
    m2, _ = _med_cell(er_gen, lambda v: f"{v:.1e}")
    rows.append(("(b) noise-free data: rotation error (rad) where `refine` stops, on the surface / generic",
                 "\"the location of the true minimum is not well defined\" (IJCV §12)",
                 f"{m1}; generic {m2}", ci1,
                 "confirmed" if np.median(er_on) > 100 * np.median(er_gen) else "not confirmed"))
    st_on = Counter(s["status"] for k in FORMS for s in S[k]["sweep"][0.0])
    rows.append(("(b) status of those `refine` paths on the surface (noise-free)",
                 "— (the error there is ~1e-20: a flat minimum)",
                 ", ".join(f"status {a}: {b}" for a, b in sorted(st_on.items(), reverse=True)), "—",
                 "measured" if st_on.get(-2, 0) == 0 else
                 "status -2 (\"abandoned ... near a saddle point\") at a minimum: see the findings"))
    wrong = [(o, s["rot_err"] > WRONG) for k in FORMS for o in OFFSETS if o > 0 for s in S[k]["sweep"][o]]
    kw = sum(w for _, w in wrong)
    c = fraction_cell(kw, len(wrong))
    gw = sum(s["rot_err"] > WRONG for s in S["generic"]["sweep"][None])
    rows.append((f"(b) near the surface (δ > 0, noise-free): `refine` from {START_ANGLE} rad ends "
                 f"> {WRONG:g} rad from the truth", "\"difficulties ... when two local minima are near "
                 "one another\" (IJCV §12)", c[0] + f"; generic {gw}/{len(S['generic']['sweep'][None])}",
                 c[1], "measured (a second stationary point near the truth)" if kw else "measured"))
    nz_on = [s["noisy_rot"] for k in FORMS for s in S[k]["sweep"][0.0]]
    nz_gen = [s["noisy_rot"] for s in S["generic"]["sweep"][None]]
    m1, ci1 = _med_cell(nz_on, lambda v: f"{v:.1e}")
    m2, _ = _med_cell(nz_gen, lambda v: f"{v:.1e}")
    ratio = np.median(nz_on) / np.median(nz_gen)
    rows.append((f"(b) {args.noise} px noise: rotation error (rad) of the least-squares solution, on the surface / generic",
                 "\"the accuracy of the solution is reduced\" (IJCV §12)",
                 f"{m1}; generic {m2} ({ratio:.0f}x)", ci1,
                 "confirmed" if ratio > 3 else "not confirmed"))
    nul = Counter((k, s["nullity"]) for k in FORMS for s in S[k]["sweep"][0.0])
    rows.append(("(b) dimension of the flat subspace (null space of the Jacobian) on the surface",
                 "one critical direction per surface (IJCV §12 takes one (δb, δω))",
                 "; ".join(f"{LABEL[k]}: " + ", ".join(f"{d} ({nul[(k, d)]})" for d in sorted({dd for kk, dd in nul if kk == k}))
                           for k in FORMS), "—",
                 "two intersecting planes: 2 (a plane ⊥ b is critical for every δω ⊥ b)"
                 if any(d == 2 for (kk, d) in nul if kk == "intersecting_planes") else "measured"))
    # the valley
    vr = V[1.0]
    vp = [v["p_cyl"] for v in vr]
    m, ci = _med_cell(vp)
    rows.append(("(a) U-shaped valley with width = flying height: exponent along the cylinder's direction",
                 "close to a degenerate critical surface: \"a portion of a circular cylinder with the baseline lying on the cylinder\" (IJCV §12)",
                 m, ci, _verdict_range(vp, 4.0, 0.1)))
    cmed = {r: _med([v["fit_cond"] for v in V[r]]) for r in RATIOS}
    peak = max(RATIOS, key=lambda r: cmed[r])
    rows.append(("(b) valley: width / height at which the condition number peaks (sweep "
                 f"{RATIOS[0]}–{RATIOS[-1]})", "≈ 1 (\"approximately equal to the width\")",
                 f"{peak} (median condition {cmed[peak]:.1e}; at 0.9 / 1.1: {cmed[0.9]:.1e} / {cmed[1.1]:.1e}; "
                 f"at 0.5 / 1.5: {cmed[0.5]:.1e} / {cmed[1.5]:.1e})", "—",
                 "confirmed" if peak == 1.0 else "not confirmed"))
    for rlo, rhi in ((0.99, 1.01), (0.95, 1.05)):
        wl = sum(m["rot_err"] > WRONG for m in V[rlo])
        wh = sum(m["rot_err"] > WRONG for m in V[rhi])
        nv = len(V[rlo])
        c = fraction_cell(wl + wh, 2 * nv)
        rows.append((f"(b) valley, width / height {rlo} and {rhi} (noise-free): `refine` from "
                     f"{START_ANGLE} rad ends at another stationary point (> {WRONG:g} rad from the truth)",
                     "\"difficulties ... when two local minima are near one another\" (IJCV §12)",
                     f"{c[0]} ({wl}/{nv} at {rlo}, {wh}/{nv} at {rhi}); median error there "
                     f"{_e(_med([m['error'] for m in V[rlo] + V[rhi] if m['rot_err'] > WRONG]))} "
                     "(at the truth: 0)",
                     c[1], "measured"))
    # (c) five-point
    on5 = [r for (k, o), rs in F.items() if o == 0.0 for r in rs]
    if on5:
        kd = sum(r["status"] == "degenerate" for r in on5)
        c = fraction_cell(kd, len(on5))
        rows.append(("(c) five points on a critical surface: `solve_five_point` status \"degenerate\"",
                     "never a silent \"20 solutions, all fine\" (issue 4)", c[0], c[1],
                     "met" if kd == len(on5) else f"not met ({len(on5) - kd} reported ok)"))
        ks = sum(r["singular"] and r["dist"] < SAME_ROOT for r in on5)
        kl = sum(r["lost"] for r in on5)
        c = fraction_cell(ks, len(on5))
        rows.append(("(c) on the surface: the true root found as a singular endpoint",
                     "a multiple root at the true solution (the Jacobian is singular there)", c[0], c[1],
                     "confirmed" if ks == len(on5) else
                     f"partly: in {kl} of {len(on5)} the true root is missing (paths failed: flagged)"))
        times = np.array([r["time"] for r in on5])
        slow = int(np.sum(times > 0.1))
        rows.append(("(c) on the surface: wall time per instance",
                     "<= 0.1 s, flagged, the multiple true root returned (issue 12)",
                     f"median {np.median(times) * 1e3:.0f} ms, max {times.max() * 1e3:.0f} ms; {slow} of "
                     f"{len(on5)} over 0.1 s", "—",
                     "met" if slow == 0 and ks == len(on5) else
                     f"not met ({slow} over 0.1 s)" if slow else "not met (a true root missing)"))
    c1 = {k: [m for m in M[k] if m["corank"] == 1] for k in FORMS}
    dbl = {k: sum(m["c2"] > MULT_DOUBLE for m in c1[k]) for k in FORMS}
    trp = {k: sum(m["c2"] < MULT_TRIPLE for m in c1[k]) for k in FORMS}
    cr2 = {k: sum(m["corank"] >= 2 for m in M[k]) for k in FORMS}

    def mcell(k):
        parts = []
        if c1[k]:
            parts.append(f"double {dbl[k]}, triple or higher {trp[k]}")
        if cr2[k]:
            parts.append(f"corank 2 (two flat directions) {cr2[k]}")
        return f"{LABEL[k]}: " + ", ".join(parts) + f" of {len(M[k])}"
    expect = (all(dbl[k] == len(M[k]) for k in ("hyperboloid", "elliptic_cone", "hyperbolic_paraboloid"))
              and all(trp[k] == len(M[k]) for k in ("circular_cylinder", "valley"))
              and cr2["intersecting_planes"] == len(M["intersecting_planes"]))
    rows.append(("(c) five points on the surface (Jacobian of corank 1): the true root is a double "
                 "root (reduced equation c2 s² + …, |c2| relative > 1e-6) or a triple or higher one "
                 "(< 1e-9); c2 = u·F''(v, v)/2 computed exactly",
                 "IJCV §9.3: the number of solutions changes by two across the surface (a double root)",
                 "; ".join(mcell(k) for k in FORMS), "—",
                 "double for the hyperboloid, cone and paraboloid; triple for the circular cylinder "
                 "and the valley (c2 = 0); corank 2 for the planes" if expect else "measured"))
    if on5:
        full = [r for r in on5 if r["n_failed"] == 0 and not r["lost"]]
        for label, kinds, want in (("double-root forms", [k for k in FORMS if k not in ("circular_cylinder", "valley")], 2),
                                   ("circular cylinder and valley (triple root)", ["circular_cylinder", "valley"], 0)):
            fr = [r for r in full if r["kind"] in kinds]
            kk = sum(r["distinct_near_real"] % 4 == want for r in fr)
            c = fraction_cell(kk, len(fr)) if fr else ("no complete instance", "—")
            rows.append((f"(c) on the surface, {label}: distinct real solutions ≡ {want} (mod 4), copies "
                         f"merged (instances with no failed path and the truth found: {len(fr)} of "
                         f"{sum(r['kind'] in kinds for r in on5)})",
                         "\"not a multiple of four\" (IJCV §9.3)" if want == 2 else
                         "IJCV §9.3 says not a multiple of four; a triple root keeps it one",
                         c[0], c[1], "not measured" if not fr else "confirmed" if kk == len(fr) else
                         ("partly" if kk else "not confirmed")))
        ctrl = [r for (k, o), rs in F.items() if o is not None and o >= 1e-2 for r in rs
                if r["n_failed"] == 0 and not r["lost"]]
        if ctrl:
            k0 = sum(r["distinct_near_real"] % 4 == 0 for r in ctrl)
            c = fraction_cell(k0, len(ctrl))
            rows.append(("(c) control, δ ≥ 0.01: distinct real solutions ≡ 0 (mod 4)",
                         "a multiple of four (IJCV §9.3)", c[0], c[1],
                         "confirmed" if k0 == len(ctrl) else "not confirmed"))
    for off in sorted(o for o in offs5 if o > 0):
        near = [r for (k, o), rs in F.items() if o == off for r in rs]
        if not near:
            continue
        kf = sum(r["found"] for r in near)
        kd = sum(r["status"] == "degenerate" for r in near)
        c = fraction_cell(kf, len(near))
        cm = _med([r["cond"] for r in near])
        sm = _med([r["sep"] for r in near])
        rows.append((f"(c) five points at δ = {off:g}: true root found (real, within {SAME_ROOT:g})",
                     "the truth is still an exact, isolated root", c[0], c[1],
                     f"{'met' if kf == len(near) else 'not met'}; status degenerate {kd}/{len(near)}; "
                     f"median condition at the truth {cm:.1e}, nearest other root {sm:.1e} away"))
    rows += _near_rows(F)
    gen5 = F.get(("generic", None), [])
    if gen5:
        kd = sum(r["status"] == "ok" for r in gen5)
        c = fraction_cell(kd, len(gen5))
        rows.append(("(c) generic five-point scenes: status ok, truth found",
                     "20 non-singular solutions", c[0], c[1],
                     f"{'met' if kd == len(gen5) else 'not met'}; truth found {sum(r['found'] for r in gen5)}/{len(gen5)}"))
    cs, ss = {}, {}
    for k in FORMS:
        offs = [o for o in offs5 if 0 < o <= 1e-4 and (k, o) in F]
        if len(offs) >= 2:
            cs[k] = _slope(offs, [_med([r["cond"] for r in F[(k, o)] if r["found"]]) for o in offs])
            ss[k] = _slope(offs, [_med([r["sep"] for r in F[(k, o)] if r["found"]]) for o in offs])
    if cs:
        m, ci = _med_cell(list(cs.values()))
        rows.append(("(c) condition at the true root vs δ (δ ≤ 1e-4, instances with the truth found): "
                     "log-log slope of the medians, per form",
                     "— (a double root that splits: condition ∝ 1/δ, slope −1)",
                     m + "; " + ", ".join(f"{LABEL[k]} {v:.2f}" for k, v in cs.items()), ci,
                     _verdict_range(list(cs.values()), -1.0, 0.25)))
        rows.append(("(c) distance from the true root to the nearest other root vs δ: log-log slope, per form",
                     "— (a double root splitting transcritically: slope 1; a triple root (pitchfork): 1/2)",
                     ", ".join(f"{LABEL[k]} {v:.2f}" for k, v in ss.items()), "—", "measured"))
    table = markdown_table(["quantity", "claimed / target", "measured", "95% interval", "verdict"], rows)

    # detail: the distance sweep
    srows = []
    for k in KINDS:
        offs = [None] if k == "generic" else list(OFFSETS)
        for o in offs:
            ms = S[k]["sweep"][o]
            lib_low = sum(m["lib_cond"] < 1e12 for m in ms) if o == 0.0 else None
            srows.append((LABEL[k], "—" if o is None else f"{o:g}",
                          _e(_med([m.get("rel_dist", np.nan) for m in ms])) if o else ("0" if o == 0 else "—"),
                          _e(_med([m["fit_cond"] for m in ms])), _e(_med([m["lib_cond"] for m in ms])),
                          "—" if lib_low is None else f"{lib_low}/{len(ms)}",
                          ", ".join(f"{a}×{b}" for a, b in sorted(Counter(m["nullity"] for m in ms).items())),
                          f"{_med([m['nit'] for m in ms]):.0f}", _statuses(ms),
                          f"{sum(m['rot_err'] > WRONG for m in ms)}/{len(ms)}",
                          _e(_med([m["rot_err"] for m in ms])),
                          _e(_med([m["noisy_rot"] for m in ms])), _e(_med([m["noisy_base"] for m in ms]))))
    stable = markdown_table(
        ["scene", "δ (requested)", "median relative distance", "condition (fit)", "condition (`refine`)",
         "`refine` condition < 1e12 on the surface", "null space dim × scenes",
         f"iterations from {START_ANGLE} rad", "status × scenes", f"ended > {WRONG:g} rad from the truth",
         "rotation error there (rad)",
         f"rotation error, {args.noise} px noise (rad)", f"baseline error, {args.noise} px (rad)"], srows)

    vrows = []
    for r in RATIOS:
        ms = V[r]
        vrows.append((f"{r:g}", _e(_med([m["rel_dist"] for m in ms])), _f(_med([m["p_cyl"] for m in ms])),
                      _e(_med([m["fit_cond"] for m in ms])), f"{_med([m['nit'] for m in ms]):.0f}",
                      _statuses(ms), f"{sum(m['rot_err'] > WRONG for m in ms)}/{len(ms)}",
                      _e(_med([m["rot_err"] for m in ms])), _e(_med([m["noisy_rot"] for m in ms])),
                      ", ".join(f"{a}×{b}" for a, b in sorted(Counter(m["fit_form"] for m in ms).items()))))
    vtable = markdown_table(
        ["width / height", "median relative distance from the critical cylinder",
         "exponent along the cylinder's direction", "condition (fit)", f"iterations from {START_ANGLE} rad",
         "status × scenes", f"ended > {WRONG:g} rad from the truth", "rotation error there (rad)", f"rotation error, {args.noise} px noise (rad)",
         "form of the fitted flattest surface"], vrows)

    frows = []
    for k in KINDS:
        offs = [None] if k == "generic" else sorted(offs5)
        for o in offs:
            rs = F.get((k, o), [])
            if not rs:
                continue
            st = Counter(r["status"] for r in rs)
            frows.append((LABEL[k], "—" if o is None else f"{o:g}", len(rs),
                          ", ".join(f"{a} {b}" for a, b in sorted(st.items())),
                          f"{sum(r['found'] for r in rs)}/{len(rs)}",
                          f"{sum(r['singular'] for r in rs)}/{len(rs)}",
                          _e(_med([r["cond"] for r in rs])), _e(_med([r["sep"] for r in rs])),
                          f"{_med([r['n_singular'] for r in rs]):.0f}",
                          f"{sum(r['n_failed'] for r in rs)}",
                          ", ".join(f"{r['distinct_real']}/{r['distinct_near_real']}" for r in rs),
                          _near_cell(rs, "nonsingular_right"),
                          "—" if "singular_roots" not in rs[0] else
                          f"{sum(r['singular_roots'] for r in rs)}/{sum(r['n_singular'] for r in rs)}",
                          _near_cell(rs, "distinct", 20),
                          f"{_med([r['time'] for r in rs]) * 1e3:.0f} ms", f"{max(r['time'] for r in rs) * 1e3:.0f} ms"))
    ftable = markdown_table(
        ["scene", "δ", "instances", "status", "truth found (real)", "nearest root singular",
         "condition at the truth (median)", "distance to the nearest other root (median)",
         "singular endpoints (median)", "failed paths (total)",
         "distinct real solutions: solver's test / near-real, copies merged",
         f"non-singular endpoints right ({REF_DIGITS}-digit polish)", "singular endpoints that are roots (polished)",
         "20 distinct roots (polished)",
         "time per instance (median)", "time per instance (max)"], frows)
    msgs = Counter(r["message"] for rs in F.values() for r in rs if r["message"])
    mtable = markdown_table(["message", "instances"], [(m, c) for m, c in msgs.most_common(12)]) if msgs else "none"

    sections = [
        "## Results", table,
        "Scenes: noise-free unless stated, `--points` points each, generated by "
        "`relori.critical.critical_scene` (rig of `synthetic_scene` with a lateral baseline; "
        "a forward baseline for the intersecting planes, whose visible plane is perpendicular to "
        "the baseline) and `valley_scene` (aerial pair, 90° across the valley, height "
        f"{VALLEY_HEIGHT} baselines above its floor). The error is the unit-weight sum of squared "
        "triple products; exponents are least-squares slopes of log E against log t for t = "
        f"{T_STEPS[0]:g} … {T_STEPS[-1]:g} ({len(T_STEPS)} steps; directions are unit "
        "(δb/|b|, δω), t in radians). δ is the relative distance: each point moved along the "
        "surface normal by ±δ times its distance from the right centre. Conditions are of the "
        "Gauss-Newton normal matrix on b·δb = 0 in (δb, δω) coordinates, unit baseline and "
        "weights. \"95% interval\" is the order-statistic interval of the median.",
        "## (b) Normal matrix, iterations and accuracy against the distance from the surface", stable,
        "`condition (fit)` is `relori.critical.fit_critical_surface(...).condition`, "
        "`condition (refine)` is `relori.refine(rays, q_true, b_true, weights=\"unit\").condition` "
        "(`relori.iterative`); they agree off the surface. On it the normal matrix is singular to "
        "machine precision and any finite number there is rounding; the column \"`refine` condition "
        "< 1e12\" counts scenes where the library nevertheless reports a moderate condition (see "
        "the findings below). Iterations: `refine(rays, q0, weights=\"unit\")` from q0 = the "
        f"true rotation turned by {START_ANGLE} rad about a random axis, baseline by the closed "
        "form; it stops on the exact-solution test (RMS error < 1e-14) long before it reaches the "
        "truth along the flat direction.",
        "## The U-shaped valley: width over flying height", vtable,
        "The valley is the lower half of a circular cylinder of diameter `width` along the flight "
        f"line; the cameras fly {VALLEY_HEIGHT} baselines above its floor. At width = height the "
        "flight line lies on the cylinder, a critical circular cylinder (IJCV (100)-(102)); the "
        "reference direction is the one of the critical cylinder through the flight line tangent "
        "to the floor (a roll about the flight line traded against a sideways base shift).",
        "## (c) The five-point solver on five points of such scenes", ftable,
        "Messages reported (all instances):", mtable,
        "`distinct real solutions` merges copies of a multiple root (distance < 1e-6 in "
        "P^3 x P^3 modulo signs; the solver's own `n_real` counts each copy); the second number "
        f"also counts as real the solutions with imaginary parts below {NEAR_REAL:g} and merges "
        f"within {NEAR_REAL:g}: a double root is computed only to about sqrt(eps), so its copies can "
        "fail the solver's realness test. The condition is "
        "`FivePointResult.condition` of the finite solution nearest the truth; the solver calls "
        f"an endpoint singular above {SOLVER_SINGULAR:g}.",
        "## Findings for the library", "\n".join(f"- {x}" for x in library_notes) or "none",
        "## Reproduce",
        "Scene i of kind k (index into " + ", ".join(KINDS) + ") in parts (a)-(b): "
        "`studies.critical_surfaces.make_scene(kind, points, SeedSequence(seed, spawn_key=(0, k, i)), "
        "offset)` (generic: spawn_key (1, i)); valley sweep: spawn_key (6, i); five-point "
        "instances: spawn_key (4, k, i) (the same five points at every δ, moved), solver seed "
        "`int_seed(SeedSequence(seed, spawn_key=(5, k, o, i)))`. Tasks carry their own seeds, so "
        "the results do not depend on --workers (timings do).",
    ]
    return write_report(NAME, args.out, "Critical surfaces: the error, the normal matrix and the "
                        "five-point solver on and near them", argv, args, sections,
                        figure=not args.no_plot, machine=machine, elapsed=elapsed)


def _near_cell(rs, key, want=True):
    """``k/n`` instances whose reference check ``key`` (see :func:`_reference`) is ``want``; "—" on the surface."""
    if not rs or key not in rs[0]:
        return "—"
    return f"{sum(r[key] == want for r in rs)}/{len(rs)}"


def _near_rows(F):
    """Results rows of the five-point instances near the surface (δ > 0, every form)."""
    near = [r for (k, o), rs in F.items() if k != "generic" and o is not None and o > 0 for r in rs]
    if not near:
        return []
    offs = sorted({r["offset"] for r in near})
    times = np.array([r["time"] for r in near])
    slow = int(np.sum(times > NEAR_TIME))
    by = "; ".join(f"δ = {o:g}: median {np.median([r['time'] for r in near if r['offset'] == o]) * 1e3:.0f} ms, "
                   f"max {max(r['time'] for r in near if r['offset'] == o) * 1e3:.0f} ms" for o in offs)
    kr = sum(r["nonsingular_right"] for r in near)
    n_sing, n_root = sum(r["n_singular"] for r in near), sum(r["singular_roots"] for r in near)
    kd = sum(r["distinct"] == 20 for r in near)
    st = Counter(r["status"] for r in near)
    c1, c2 = fraction_cell(kr, len(near)), fraction_cell(kd, len(near))
    return [
        (f"(c) near the surface (δ = {', '.join(f'{o:g}' for o in offs)}, every form): wall time per instance",
         f"<= {NEAR_TIME:g} s, flagged as on the surface, the roots returned (issue 12)",
         f"median {np.median(times) * 1e3:.0f} ms, max {times.max() * 1e3:.0f} ms; {slow} of {len(near)} over "
         f"{NEAR_TIME:g} s ({by})", "—", "met" if slow == 0 else f"not met ({slow} over {NEAR_TIME:g} s)"),
        (f"(c) near the surface: every non-singular endpoint a root to its accuracy (an mpmath polish to "
         f"{REF_DIGITS} digits converges from it, within 64 eps cond), 20 finite endpoints",
         "the roots right: non-singular ones to their accuracy, near-singular ones flagged (status "
         + ", ".join(f"{a} {b}" for a, b in sorted(st.items())) + ")",
         f"{c1[0]}; singular endpoints from which the polish converges (a root, not a cluster's mean): "
         f"{n_root} of {n_sing}", c1[1], "met" if kr == len(near) else f"not met ({len(near) - kr})"),
        ("(c) near the surface: the polished endpoints are 20 distinct roots (the whole solution set)",
         "every root, each once; fewer: the mean of a flagged cluster returned in copies", c2[0], c2[1],
         "met" if kd == len(near) else f"partly ({len(near) - kd} with copies of a flagged cluster's mean)"),
    ]


def _library_notes(S, F):
    notes = []
    on = [(k, s) for k in FORMS for s in S[k]["sweep"][0.0]]
    low = [(k, s["lib_cond"]) for k, s in on if s["lib_cond"] < 1e12]
    if low:
        notes.append(
            f"`OrientationResult.condition` (relori.iterative) reported a moderate condition "
            f"number for {len(low)} of {len(on)} noise-free scenes exactly on a critical surface "
            f"(e.g. {low[0][1]:.1e}, {LABEL[low[0][0]]}) although the normal matrix is singular "
            "to machine precision there (fit condition > 1e24). Cause: the condition is taken from "
            "the eigenvalues of the cofactor (the inverse of the bordered normal matrix) after "
            "dropping the smallest one as \"the b direction\"; when the normal matrix is singular the "
            "huge eigenvalue of the inverse can come out negative by rounding, becomes the smallest, "
            "is dropped instead, and the ratio of the remaining five is reported. A fix: drop the "
            "eigenvalue whose eigenvector is along (b, 0), or compute the condition of the normal "
            "matrix on b·δb = 0 directly (as `relori.critical.fit_critical_surface` does), and "
            "report inf for a non-positive eigenvalue.")
    ab = [(k, s) for k, s in on if s["status"] == -2]
    if ab:
        notes.append(
            f"`relori.refine` (weights \"unit\", default options) from a {START_ANGLE} rad start "
            f"ended with status -2 (\"abandoned: ... near a saddle point\", `success` False) on "
            f"{len(ab)} of {len(on)} noise-free scenes exactly on a critical surface, although it was "
            f"at the minimum: median error {_med([s.get('error', np.nan) for _, s in ab]):.1e}, "
            f"median rotation error {_med([s['rot_err'] for _, s in ab]):.1e} rad (along the flat "
            "direction). Gauss-Newton converges only linearly there (E ~ t^4, the step halves the "
            "distance), so the slow-progress test of Rev §2.2 fires. The result is reported as a "
            "failure at a saddle point rather than as an ill-conditioned (critical) minimum; a test "
            "of the condition number before abandoning would tell the two apart.")
    on5 = [r for (k, o), rs in F.items() if o == 0.0 for r in rs]
    if on5:
        t5 = _med([r["time"] for r in on5])
        gen = F.get(("generic", None), [])
        tg = _med([r["time"] for r in gen]) if gen else np.nan
        slowest = max(on5, key=lambda r: r["time"])
        notes.append(
            f"`solve_five_point` on five points of a critical surface takes a median {t5 * 1e3:.0f} ms per "
            f"instance (generic instances here: {tg * 1e3:.1f} ms; the slowest, "
            f"{LABEL.get(slowest['kind'], slowest['kind'])} scene {slowest['i']}, {slowest['time'] * 1e3:.0f} ms): "
            "the compiled Cauchy endgame of the singular endpoints (double and triple roots) and their re-tracking "
            "with the tighter tracker, in double-double where double precision cannot resolve the loops. The "
            "answer is flagged (status \"degenerate\", singular endpoints), not wrong, but a caller solving many "
            "near-critical subsets (RANSAC-style) pays for it.")
    lost = [r for r in on5 if r["lost"]]
    if lost:
        notes.append(
            f"On five points exactly on a critical surface, `solve_five_point` did not return the "
            f"true root (a double or triple root) in {len(lost)} of {len(on5)} instances: the paths "
            f"heading for it failed ({sum(r['n_failed'] > 0 for r in lost)} of these results "
            "count failed paths in `n_failed`) instead of ending as singular endpoints. "
            f"{sum(r['status'] == 'degenerate' for r in lost)} of the {len(lost)} had status "
            "\"degenerate\" (flagged), but a caller that looks for the positive solution finds "
            "none or a wrong one; the endgame for multiple roots is what would have to improve.")
    bad = [r for (k, o), rs in F.items() if o is not None and o > 0 for r in rs if not r["found"]]
    if bad:
        by = Counter((r["kind"], r["offset"]) for r in bad)
        silent = [r for r in bad if r["status"] != "degenerate"]
        note = ("The true root (exact, isolated, real) was not among the real solutions in "
                + ", ".join(f"{c} {LABEL[k]} instance(s) at δ = {o:g}" for (k, o), c in sorted(by.items()))
                + ": near a double root the two roots are not resolved in double precision (they "
                "come back as a complex pair or as singular endpoints, or paths fail). ")
        if silent:
            note += (f"{len(silent)} of them were reported with status \"ok\" -- a silent miss "
                     "against issue 4: " + "; ".join(f"{LABEL[r['kind']]} δ = {r['offset']:g} "
                                                     f"instance {r['i']} (solver seed {r['seed']})"
                                                     for r in silent[:5]))
        else:
            note += "Every such instance was reported with status \"degenerate\" (not silent)."
        notes.append(note)
    return notes


def _plot(args, scenes, S, V, F, offs5):
    fig, axes = new_figure(4, width=4.8, height=4.0)
    a1, a2, a3, a4 = axes
    colors = dict(zip(KINDS, ["C0", "C1", "C2", "C3", "C4", "C5", "k"]))
    for r in scenes:
        if "curves" not in r:
            continue
        k = r["kind"]
        for off, E in r["curves"].items():
            if k == "generic":
                a1.loglog(T_WIDE, E, color="k", lw=2, label="generic scene")
            elif k == "hyperboloid":
                ls = {0.0: "-", 1e-5: "--", 1e-3: ":"}[off]
                a1.loglog(T_WIDE, E, color=colors[k], ls=ls, label=f"hyperboloid, δ = {off:g}")
            elif off == 0.0:
                a1.loglog(T_WIDE, E, color=colors[k], lw=0.8, alpha=0.7, label=LABEL[k])
    a1.set_xlabel("step t along the critical direction")
    a1.set_ylabel("sum of squared triple products")
    a1.set_title("(a) error along (δb, δω): t⁴ on, t² off")
    a1.legend(fontsize=6)
    x0 = 1e-9
    for k in FORMS:
        offs = [o for o in OFFSETS]
        xs = [o if o > 0 else x0 for o in offs]
        a2.loglog(xs, [_med([m["fit_cond"] for m in S[k]["sweep"][o]]) for o in offs], "o-",
                  color=colors[k], ms=3, label=LABEL[k])
    g = _med([m["fit_cond"] for m in S["generic"]["sweep"][None]])
    a2.axhline(g, color="k", lw=1, ls=":", label="generic (median)")
    d = np.array([1e-7, 1e-1])
    a2.loglog(d, 1e2 * (d / 1e-1) ** -2, "k--", lw=0.8, label="∝ δ⁻²")
    a2.set_xlabel(f"relative distance δ from the surface (δ = 0 plotted at {x0:g})")
    a2.set_ylabel("condition of the normal matrix")
    a2.set_title("(b) conditioning near the surface")
    a2.legend(fontsize=6)
    rs = list(RATIOS)
    a3.semilogy(rs, [_med([m["fit_cond"] for m in V[r]]) for r in rs], "o-", label="condition")
    a3.semilogy(rs, [_med([m["noisy_rot"] for m in V[r]]) * 1e6 for r in rs], "s--",
                label=f"rotation error ({args.noise} px) × 1e6 rad")
    a3.axvline(1.0, color="gray", lw=0.8)
    top = _med([m["fit_cond"] for m in V[1.0]])
    a3.set_ylim(top=1e12)
    a3.annotate(f"{top:.0e} at 1\n(singular)", xy=(1.0, 1e12), xytext=(1.08, 1e10), fontsize=7,
                arrowprops=dict(arrowstyle="->", lw=0.6))
    a3.set_xlabel("valley width / flying height")
    a3.set_title("U-shaped valley (critical at 1)")
    a3.legend(fontsize=7)
    for k in FORMS:
        offs = sorted(o for o in offs5 if o > 0 and (k, o) in F)
        if not offs:
            continue
        a4.loglog(offs, [_med([r["cond"] for r in F[(k, o)] if r["found"]]) for o in offs], "o-",
                  color=colors[k], ms=3, label=f"{LABEL[k]}: condition")
        a4.loglog(offs, [_med([r["sep"] for r in F[(k, o)] if r["found"]]) for o in offs], "x:",
                  color=colors[k], ms=4)
    a4.set_xlabel("relative distance δ (five points)")
    a4.set_title("(c) five-point (truth found): condition there (o),\ndistance to the nearest other root (x)")
    a4.legend(fontsize=6)
    return save_figure(fig, NAME, args.out)


# --------------------------------------------------------------------------- main
def _offsets(s):
    try:
        vals = tuple(float(v) for v in s.split(","))
    except ValueError:
        raise SystemExit(f"--offsets5 must be a comma-separated list of numbers, got {s!r}")
    if not all(np.isfinite(v) and v >= 0 for v in vals):
        raise SystemExit(f"--offsets5 must be finite and >= 0, got {s!r}")
    return vals


def main(argv=None) -> dict:
    p = make_parser(NAME, __doc__.split("\n\n")[0], n_default=20,
                    n_help="scenes per form (and generic) for parts (a) and (b)")
    p.add_argument("--points", type=int, default=30, help="points per scene in (a), (b) (default 30)")
    p.add_argument("--noise", type=float, default=0.5, help="pixel noise of the accuracy measurement (default 0.5)")
    p.add_argument("--n5", type=int, default=4, help="five-point instances per form at each δ > 0, "
                   "and generic ones (default 4)")
    p.add_argument("--n5-exact", type=int, default=2, help="five-point instances per form on the surface "
                   "(δ = 0; each takes 10-30 s) (default 2)")
    p.add_argument("--offsets5", default=",".join(f"{o:g}" for o in OFFSETS5),
                   help="relative distances δ of part (c) (default " + ",".join(f"{o:g}" for o in OFFSETS5) + ")")
    argv = list(sys.argv[1:] if argv is None else argv)
    args = p.parse_args(argv)
    if args.points < 5 or args.n5 < 0 or args.n5_exact < 0 or not args.noise > 0:
        p.error("--points must be >= 5, --n5 and --n5-exact >= 0, --noise > 0")
    offs5 = _offsets(args.offsets5)
    q = args.quiet
    t0 = time.perf_counter()
    machine = machine_description()
    # (c) first: its exact-surface instances are the slow ones
    tasks5 = []
    for k, kind in enumerate(KINDS):
        if kind == "generic":
            tasks5 += [(args.seed, k, 0, 0.0, i) for i in range(args.n5)]
            continue
        for o, off in enumerate(offs5):
            tasks5 += [(args.seed, k, o, off, i) for i in range(args.n5_exact if off == 0 else args.n5)]
    tasks5.sort(key=lambda t: (t[3] != 0 or KINDS[t[1]] == "generic", t))
    prog = Progress(f"five-point, {len(tasks5)} instances", len(tasks5), enabled=not q)
    five = run_tasks(five_task, tasks5, args.workers, prog)
    prog.close()
    tasks = [(args.seed, k, i, args.points, args.noise) for k in range(len(KINDS)) for i in range(args.n)]
    prog = Progress(f"scenes, {len(tasks)}", len(tasks), enabled=not q)
    scenes = run_tasks(scene_task, tasks, args.workers, prog)
    prog.close()
    prog = Progress(f"valley sweep, {args.n} scenes", args.n, enabled=not q)
    valley = run_tasks(valley_task, [(args.seed, i, args.points, args.noise) for i in range(args.n)],
                       args.workers, prog)
    prog.close()
    mult = run_tasks(multiplicity_task, [(args.seed, k, i) for k in range(len(FORMS)) for i in range(args.n)], 1)
    S, V, F, M = summarise(scenes, valley, five, mult)
    notes = _library_notes(S, F)
    elapsed = time.perf_counter() - t0
    md = _report(args, argv, S, V, F, M, offs5, machine, elapsed, notes)
    png = None if args.no_plot else _plot(args, scenes, S, V, F, offs5)
    return dict(markdown=md, figure=png,
                p_critical={k: S[k]["p_critical"] for k in FORMS},
                p_random={k: S[k]["p_random"] for k in KINDS},
                cond_slopes={k: S[k]["cond_slopes"] for k in FORMS},
                nullity={k: [s["nullity"] for s in S[k]["sweep"][0.0]] for k in FORMS},
                five=five, multiplicity=M, valley_peak=max(RATIOS, key=lambda r: _med([m["fit_cond"] for m in V[r]])),
                notes=notes)


if __name__ == "__main__":
    r = main()
    print(f"wrote {r['markdown']}" + (f" and {r['figure']}" if r["figure"] else ""))
