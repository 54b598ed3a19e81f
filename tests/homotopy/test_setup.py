"""The per-solve set-up of solve(): the fused linear-product start (homotopy.start.linear_product_homotopy,
its arithmetic compiled in homotopy/_core/start.cpp) against the step-by-step construction it replaces,
to rounding, and the per-structure caches."""

import numpy as np
import pytest

from homotopy import (PolynomialSystem, SolverOptions, StraightLineHomotopy, VariableGroup, homogenize,
                      linear_product_start_system, random_gamma, random_patches, solve)
from homotopy.start import linear_product_homotopy


def _bilinear(rng, real=True):
    ii, jj = np.meshgrid(range(4), range(4), indexing="ij")
    e = np.zeros((16, 8), dtype=np.int64)
    e[np.arange(16), ii.ravel()] = 1
    e[np.arange(16), 4 + jj.ravel()] = 1
    c = rng.standard_normal((6, 16)) + (0 if real else 1j * rng.standard_normal((6, 16)))
    return PolynomialSystem([e] * 6, list(c), groups=[VariableGroup((0, 1, 2, 3), True),
                                                      VariableGroup((4, 5, 6, 7), True)])


SYSTEMS = {
    "bilinear": _bilinear(np.random.default_rng(0)),
    "bilinear_complex": _bilinear(np.random.default_rng(1), real=False),
    "univariate": PolynomialSystem([[[3], [2], [0]]], [[1.0, -2.0 + 1j, 5.0]]),
    "double_root": PolynomialSystem([[[3], [2], [1], [0]]], [[1, 0, -3, 2]]),
    "dense": PolynomialSystem([[[2, 0], [0, 2], [0, 0]], [[1, 0], [0, 1], [0, 0]]], [[1, 1, -4], [1, -1, -1]]),
    # an affine group (x) and a projective one (y0 : y1 : y2): working groups of sizes 2 and 3
    "mixed": PolynomialSystem([np.array([[1, 1, 0, 0], [0, 0, 1, 0]]), np.array([[1, 2, 0, 0], [0, 0, 1, 1]]),
                               np.array([[0, 1, 0, 0], [0, 0, 0, 1], [1, 0, 1, 0]])],
                              [[1, 1], [1, 1], [1, -3, 1]],
                              groups=[VariableGroup((0,), False), VariableGroup((1, 2, 3), True)]),
}


def _step_by_step(ws, rng):
    st = linear_product_start_system(ws.degrees, ws.groups, ws.n, rng, variables=ws.system.variables)
    A = random_patches(ws.groups, ws.n, rng)
    X0 = st.roots(A)
    gamma = random_gamma(rng)
    h = StraightLineHomotopy(ws.system, st.system, ws.system.coefficients(), st.system.term_coefficients,
                             gamma, A)
    return h, X0, A, gamma


EPS = np.finfo(float).eps


@pytest.mark.parametrize("name", sorted(SYSTEMS))
@pytest.mark.parametrize("seed", [0, 1, 7])
def test_fused_linear_product_setup_agrees_with_the_step_by_step_one(name, seed):
    """The same random numbers, drawn in the same order, give the reference's homotopy and start
    roots to rounding: the coefficients (products of up to d forms of unit-order entries, summed
    and scaled to unit norm per equation) within a few d eps of the largest, each start root
    within eps times the condition number of the start system's Jacobian at it."""
    f = SYSTEMS[name]
    r1, r2 = np.random.default_rng(seed), np.random.default_rng(seed)
    ws = homogenize(f, "multihomogeneous", r1)
    h1, X1, A1, g1 = _step_by_step(ws, r1)
    h2, X2, A2, g2 = linear_product_homotopy(homogenize(f, "multihomogeneous", r2), r2)
    assert g1 == g2 and h1.structure is h2.structure and h1.n_instances == h2.n_instances == 1
    assert r1.random() == r2.random()               # the same numbers drawn from the generator
    d = int(np.asarray(ws.degrees).sum(axis=1).max())
    for u, v in [(h1.a, h2.a), (h1.b, h2.b), (h1.delta, h2.delta), (h1.gamma, h2.gamma), (h1.patches, h2.patches),
                 (h1.equation_scale, h2.equation_scale), (A1, A2)]:
        assert u.shape == v.shape and u.dtype == v.dtype
        assert np.abs(u - v).max() <= 8 * (d + 2) * EPS * np.abs(u).max()
    assert (h2.a[h1.a == 0] == 0).all() and (h2.b[h1.b == 0] == 0).all()    # the same terms
    assert X1.shape == X2.shape and np.isfinite(X2).all()
    _, J, _ = h1.evaluate(X1[None], np.ones((1, len(X1)), dtype=np.complex128))
    cond = np.linalg.cond(J[0])
    err = np.linalg.norm(X1 - X2, axis=1)
    assert (err <= 64 * EPS * cond * np.linalg.norm(X1, axis=1)).all()
    # the start roots lie on the patches and solve the start system
    assert np.allclose(X2 @ A2.T, 1.0, rtol=0, atol=64 * EPS * np.abs(A2).sum() * np.abs(X2).max())
    H, _, _ = h2.evaluate(X2[None], np.ones((1, len(X2)), dtype=np.complex128))
    assert np.abs(H).max() <= 64 * d * EPS * np.abs(X2).max() ** d * cond.max()


def test_compiled_setup_refuses_arrays_of_another_structure():
    """The compiled set-up checks its inputs: draws and target coefficients of another size are a
    ValueError naming the argument, not a read past the end."""
    from homotopy.start import _linear_product_setup
    ws = homogenize(SYSTEMS["bilinear"])
    s = _linear_product_setup(ws)
    cF = np.ascontiguousarray(ws.system.term_coefficients, dtype=np.complex128)
    out = np.empty(s.layout[-1], dtype=np.complex128)
    with pytest.raises(ValueError, match="draws"):
        s.kernel.assemble(np.zeros(s.n_draws - 1), cF, 1.0, out)
    with pytest.raises(ValueError, match="target"):
        s.kernel.assemble(np.zeros(s.n_draws), cF[:-1], 1.0, out)
    with pytest.raises(ValueError, match="out"):
        s.kernel.assemble(np.zeros(s.n_draws), cF, 1.0, out[:-1])
    s.kernel.assemble(np.ones(s.n_draws), cF, 0.6 + 0.8j, out)
    assert out[s.layout[5]] == 0.6 + 0.8j        # gamma, where the layout says


def test_structure_caches_do_not_mix_systems():
    """Two systems of one structure share the cached set-up but not their coefficients; a
    defective system is still refused when a well-formed one of the same structure was solved."""
    f = SYSTEMS["univariate"]
    g = PolynomialSystem([[[3], [2], [0]]], [[1.0, 0.0, -8.0]])      # x^3 - 8: the same terms
    r1, r2 = solve(f, seed=3), solve(g, seed=3)
    assert r1.n_success == r2.n_success == 3
    assert np.allclose(np.sort_complex(r2.solutions().ravel() ** 3), 8.0, rtol=1e-12)
    assert not np.allclose(np.sort_complex(r1.solutions().ravel()), np.sort_complex(r2.solutions().ravel()))
    with pytest.raises(ValueError, match="nonzero constant"):
        solve(PolynomialSystem([[[0], [0]]], [[1.0, 2.0]]), seed=0)
    # the same structure as f and g, every coefficient 0: not taken from the structure cache
    with pytest.raises(ValueError, match="identically zero"):
        solve(PolynomialSystem([[[3], [2], [0]]], [[0.0, 0.0, 0.0]]), seed=0)
    # equal options objects resolve to the same first-pass tracker as the default
    assert solve(f, seed=3, options=SolverOptions()).n_steps == r1.n_steps


@pytest.mark.parametrize("N", [2, 5, 8, 9])
def test_equation_scale_of_a_few_instances_is_np_add_at_s(N):
    """The target's equation norms of a few instances, row by row, are np.add.at's sums bit for bit
    (the constructor sums row by row up to 8 instances, with np.add.at above)."""
    f = SYSTEMS["mixed"]
    ws = homogenize(f)
    rng = np.random.default_rng(N)
    cF = (rng.standard_normal((N, len(ws.system.term_equation)))
          + 1j * rng.standard_normal((N, len(ws.system.term_equation)))) * 10.0 ** rng.integers(-6, 7, N)[:, None]
    st = linear_product_start_system(ws.degrees, ws.groups, ws.n, rng)
    h = StraightLineHomotopy(ws.system, st.system, cF, st.system.term_coefficients, 1.0)
    ref = np.zeros((N, ws.system.n_equations))
    np.add.at(ref.T, ws.system.term_equation, (np.abs(cF) ** 2).T)
    assert np.array_equal(h.equation_scale, np.sqrt(np.maximum(ref, 1e-300)))
