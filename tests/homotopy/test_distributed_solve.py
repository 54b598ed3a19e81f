"""solve(..., client=) on a two-worker LocalCluster: the same SolveResult as on one machine."""

import numpy as np
import pytest

from homotopy import PolynomialSystem, parameter_homotopy, solve
from homotopy.distributed import PathBlocks

distributed = pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=None, scheduler_kwargs={"dashboard_address": ":0"})
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


def _identical(a, b):
    """Status for status, endpoint for endpoint (bit for bit), and every counter."""
    np.testing.assert_array_equal(a.status, b.status)
    for k in ("x", "solutions_all", "start", "residual", "condition"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)
    for k in ("winding_number", "accepted_steps", "rejected_steps", "retracked"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)
    assert (a.gamma, a.jumps_detected, a.jumps_repaired, a.n_steps) == \
        (b.gamma, b.jumps_detected, b.jumps_repaired, b.n_steps)


def _double_root_and_infinity():
    # (x - 1)^2 = 0, x y - 2 = 0: a double root at (1, 2) and two paths to infinity (total degree 4)
    return PolynomialSystem([[[2, 0], [1, 0], [0, 0]], [[1, 1], [0, 0]]], [[1, -2, 1], [1, -2]])


def test_singular_and_infinite_paths_in_blocks_of_one(client):
    f = _double_root_and_infinity()
    ref = solve(f, start_system="total_degree", seed=1)
    got = solve(f, start_system="total_degree", seed=1, client=PathBlocks(client, block_size=1))
    _identical(got, ref)
    # the system exercises the endgame and the infinity test, not only the first pass
    assert ref.n_singular == 2 and ref.n_at_infinity == 2


def test_bq_system_many_paths(client):
    from relori.fivepoint import bq_system
    from relori.rays import random_rays
    f = bq_system(random_rays(5, rng=2))
    ref = solve(f, seed=0)                                   # 320 paths, 80 finite
    got = solve(f, seed=0, client=client)
    _identical(got, ref)
    odd = solve(f, seed=0, client=PathBlocks(client, block_size=37))    # blocks do not matter
    _identical(odd, ref)
    assert ref.n_paths == 320 and ref.n_success == 80
    # the blocks did run on the workers (each compiled the program there)
    built = client.run(lambda: len(__import__("homotopy.distributed").distributed._PROGRAMS))
    assert len(built) == 2 and sum(built.values()) >= 1


def test_parameter_homotopy_several_targets(client):
    f = PolynomialSystem([[[3], [1], [0]]], [[1.0, 0.0, 0.0]],
                         parameter_coefficients=[[[0, 0], [1, 0], [0, 1]]])   # x^3 + p0 x + p1
    rng = np.random.default_rng(3)
    p0 = rng.standard_normal(2) + 1j * rng.standard_normal(2)
    S0 = np.roots([1, 0, p0[0], p0[1]])[:, None]
    targets = np.array([[-2.0, 1.0], [3.0, -5.0], [0.0, 0.0]])      # the last one: a triple root
    ref = parameter_homotopy(f, p0, S0, targets, seed=4)
    got = parameter_homotopy(f, p0, S0, targets, seed=4, client=PathBlocks(client, block_size=2))
    for a, b in zip(got, ref):
        _identical(a, b)
    assert ref[2].n_singular == 3


def test_bad_client():
    with pytest.raises(ValueError, match="client must be a distributed.Client"):
        solve(_double_root_and_infinity(), seed=0, client=object())
    with pytest.raises(ValueError, match="block_size must be"):
        PathBlocks(object(), block_size=0)
