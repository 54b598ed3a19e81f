"""Rotation groups of the regular polyhedra (IJCV App. A), hemisphere sampling (Rev 2.3), random starts."""

import numpy as np
import pytest

from relori import groups
from relori import quaternion as quat
from tests.conftest import EPS

TABLES = {
    "tetrahedral": groups.tetrahedral,
    "octahedral": groups.octahedral,
    "icosahedral": groups.icosahedral,
}


def _min_angle_to(samples, q):
    """Smallest rotation angle from each q (m, 4) to the set of samples (k, 4), mod sign."""
    c = np.max(np.abs(q @ samples.T), axis=1)
    return 2.0 * np.arccos(np.clip(c, -1.0, 1.0))


@pytest.mark.parametrize("name", sorted(TABLES))
def test_group_order_unit_and_distinct(name):
    g = TABLES[name]()
    assert g.shape == (groups.GROUP_ORDERS[name], 4)
    # table entries are correctly rounded constants; a 4-term norm adds a few roundings
    assert np.allclose(np.linalg.norm(g, axis=1), 1.0, rtol=0, atol=4 * EPS)
    # distinct rotations: no two elements equal up to sign
    gram = np.abs(g @ g.T) - np.eye(len(g))
    assert np.max(gram) < 1 - 1e-9


@pytest.mark.parametrize("name", sorted(TABLES))
def test_group_closed_under_multiplication(name):
    g = TABLES[name]()
    assert groups.is_closed(g)
    # explicit: every product is +- an element, and every element has its inverse
    prods = quat.multiply(g[:, None], g[None, :]).reshape(-1, 4)
    assert np.allclose(np.max(np.abs(prods @ g.T), axis=1), 1.0, atol=1e-12)
    assert np.all(groups.contains(g, quat.conjugate(g)))
    assert np.all(groups.contains(g, [1.0, 0.0, 0.0, 0.0]))


@pytest.mark.parametrize("name", sorted(TABLES))
def test_closure_check_detects_a_missing_element(name):
    g = TABLES[name]()
    assert not groups.is_closed(g[1:])  # identity removed
    assert not groups.is_closed(np.delete(g, len(g) // 2, axis=0))
    wrong = g.copy()
    wrong[-1] = quat.normalize(wrong[-1] + [0.0, 0.01, 0.0, 0.0])
    assert not groups.is_closed(wrong)


def test_subgroups_of_the_paper_tables():
    tet = groups.tetrahedral()
    assert np.all(groups.contains(groups.octahedral(), tet))
    assert np.all(groups.contains(groups.icosahedral(), tet))
    # the octahedral and icosahedral groups share exactly the tetrahedral group
    shared = groups.contains(groups.icosahedral(), groups.octahedral())
    assert shared.sum() == 12


def test_group_elements_are_symmetries_of_the_polyhedron():
    # the 6 vertices of the octahedron (+-e_k) are permuted by the octahedral group
    verts = np.vstack([np.eye(3), -np.eye(3)])
    for g in groups.octahedral():
        moved = quat.rotate(g, verts)
        assert np.allclose(np.sort(np.round(moved, 12), axis=0), np.sort(verts, axis=0))
    # the 12 vertices of the icosahedron in the paper's attitude: (0, +-phi, +-1)
    # and cyclic permutations (the element (d, 0, b, a) is a fifth of a turn
    # about (0, b, a) ~ (0, phi, 1))
    phi = (1 + 5**0.5) / 2
    base = np.array([[0, s1 * phi, s2] for s1 in (1, -1) for s2 in (1, -1)], dtype=float)
    ico = np.vstack([np.roll(base, k, axis=1) for k in range(3)])
    for g in groups.icosahedral():
        moved = quat.rotate(g, ico)
        d = np.linalg.norm(moved[:, None] - ico[None], axis=-1)
        assert np.allclose(d.min(axis=1), 0.0, atol=1e-12)


def test_rotation_group_aliases_and_errors():
    assert groups.rotation_group("cube").shape == (24, 4)
    assert groups.rotation_group("Dodecahedron").shape == (60, 4)
    assert groups.rotation_group(12).shape == (12, 4)
    with pytest.raises(ValueError, match="name"):
        groups.rotation_group("cylinder")
    with pytest.raises(ValueError, match="name"):
        groups.rotation_group(True)
    # returned arrays are copies: editing one leaves the table intact
    g = groups.rotation_group("tetrahedral")
    g[0] = 0.0
    assert groups.is_closed(groups.tetrahedral())


def test_reorient_gives_another_group(rng):
    p = quat.random(rng=rng)
    g = groups.reorient(groups.icosahedral(), p)
    assert groups.is_closed(g)
    assert not np.all(groups.contains(groups.icosahedral(), g))
    # union of a few re-oriented copies covers the rotations more finely
    test = quat.random(4000, rng=rng)
    r1 = _min_angle_to(groups.icosahedral(), test).max()
    ps = quat.random(4, rng=rng)
    union = np.concatenate([groups.icosahedral(), *groups.reorient(groups.icosahedral(), ps)])
    assert _min_angle_to(union, test).max() < r1


def test_finer_groups_cover_better(rng):
    test = quat.random(4000, rng=rng)
    radius = [_min_angle_to(TABLES[n](), test).max() for n in ("tetrahedral", "octahedral", "icosahedral")]
    assert radius[0] > radius[1] > radius[2]
    # the icosahedral group leaves no rotation farther than ~45 degrees from a start
    assert radius[2] < np.radians(46)


@pytest.mark.parametrize("n", [30, 100, 400])
def test_hemisphere_count_norm_and_half(n):
    q = groups.hemisphere(n)
    assert 0.6 * n < len(q) < 1.5 * n
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0)
    assert np.all(q[:, 3] >= 0)


def test_hemisphere_sampling_is_roughly_even(rng):
    """Covering radius close to the spacing, and much more even than a naive grid."""
    spacing = 0.3
    q = groups.hemisphere(spacing=spacing)
    test = quat.random(5000, rng=rng)
    gaps = _min_angle_to(q, test)
    # rotation angle is twice the distance on the 3-sphere
    assert gaps.max() < 2 * spacing * 1.2
    # nearest-neighbour distances among the samples are fairly uniform
    g = np.abs(q @ q.T)
    np.fill_diagonal(g, 0)
    nn = np.arccos(np.clip(g.max(axis=1), -1, 1))
    assert nn.max() / nn.min() < 3.0
    # a naive grid with evenly divided ranges is very uneven (oversampled poles)
    a, b, c = np.meshgrid(np.linspace(0.05, np.pi / 2, 8), np.linspace(-np.pi / 2, np.pi / 2, 10),
                          np.linspace(-np.pi, np.pi, 20, endpoint=False), indexing="ij")
    naive = np.stack([np.cos(a) * np.cos(b) * np.cos(c), np.cos(a) * np.cos(b) * np.sin(c),
                      np.cos(a) * np.sin(b), np.sin(a)], -1).reshape(-1, 4)
    gn = np.abs(naive @ naive.T)
    np.fill_diagonal(gn, 0)
    nn_naive = np.arccos(np.clip(gn.max(axis=1), -1, 1))
    assert nn_naive.max() / max(nn_naive.min(), 1e-12) > 10 * (nn.max() / nn.min())


def test_hemisphere_errors():
    with pytest.raises(ValueError, match="exactly one"):
        groups.hemisphere()
    with pytest.raises(ValueError, match="exactly one"):
        groups.hemisphere(10, spacing=0.2)
    with pytest.raises(ValueError, match="spacing"):
        groups.hemisphere(spacing=0.0)
    with pytest.raises(ValueError, match="n must"):
        groups.hemisphere(0)


def test_random_rotations_reproducible_canonical_uniform():
    q = groups.random_rotations(20000, rng=5)
    assert np.array_equal(q, groups.random_rotations(20000, rng=5))
    assert not np.array_equal(q, groups.random_rotations(20000, rng=6))
    assert np.all(q[:, 0] >= 0)
    # uniform on the 3-sphere: E|w| = 4 / (3 pi)
    assert abs(np.mean(np.abs(q[:, 0])) - 4 / (3 * np.pi)) < 0.01
    # rotation axes isotropic
    assert np.allclose(np.mean(q[:, 1:], axis=0), 0.0, atol=0.02)
    with pytest.raises(ValueError, match="n must"):
        groups.random_rotations(0)
