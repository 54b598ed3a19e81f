"""Noise-free points of a plane: two interpretations fit them exactly (Longuet-Higgins 1984).

Neither estimator may call such data determined: relative_orientation returns status -8 (two
interpretations), the robust estimator status 4, whatever the noise level stated.
"""

import numpy as np
import pytest

from relori import estimate as est
from relori.rays import synthetic_scene
from relori.robust import estimate_relative_pose

K = np.array([[800.0, 0.0, 320.0], [0.0, 800.0, 240.0], [0.0, 0.0, 1.0]])


def _plane(n):
    s = synthetic_scene(5, rng=1)                      # a pose, nothing else of the scene
    rng = np.random.default_rng(0)
    P = np.c_[rng.uniform(-1, 1, (n, 2)), np.full(n, 5.0)]   # the plane z = 5 of the left frame
    return s, P, P @ s.R.T - s.b


def test_relative_orientation_reports_both_exact_interpretations():
    s, P, Q = _plane(20)
    L, R = P / np.linalg.norm(P, axis=1, keepdims=True), Q / np.linalg.norm(Q, axis=1, keepdims=True)
    res = est.relative_orientation(L, R, seed=0)
    exact = [m for m in res.search.minima if m.mostly_positive and m.status == 2]
    assert len(exact) >= 2                  # the search finds both exact fits
    assert res.status == est.TWO_INTERPRETATIONS and not res.success
    assert "both exactly" in res.message


@pytest.mark.parametrize("sigma_px", [1.0, 0.3, 0.01])
def test_robust_estimate_is_not_a_success_on_a_plane(sigma_px):
    s, P, Q = _plane(30)

    def project(X):
        x = X @ K.T
        return x[:, :2] / x[:, 2:]
    res = estimate_relative_pose(project(P), project(Q), K, seed=0, sigma_px=sigma_px)
    assert not res.success and res.status == 4, res.message
