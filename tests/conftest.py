"""Shared, seeded fixtures: synthetic scenes and random ray bundles.

Every fixture is deterministic (fixed seeds), so a failure reproduces exactly.
Scenes are parametrised over a few seeds so that each geometric property is
checked on several independent configurations (with rotations of all sizes:
``synthetic_scene`` rolls the right camera by up to 180 degrees).
"""

import numpy as np
import pytest
from hypothesis import settings

from relori.rays import random_rays, synthetic_scene

# Hypothesis: derandomized, so every run (and CI) draws the same examples and a
# failure reproduces; no wall-clock deadline (first calls pay numpy warm-up).
settings.register_profile("relori", deadline=None, derandomize=True)
settings.load_profile("relori")

SCENE_SEEDS = (0, 1, 2, 3)

# Floating-point tolerances.  A bound in a test is a multiple of EPS times the size of
# the terms that were rounded (|q| |d|, |b|, the condition number, ...) and, for a sum
# of squares, EPS**2 times the squared sizes; the factor and the scale are stated where
# the bound is used.  Never a value that one machine happened to print: another BLAS,
# FMA or SIMD path rounds differently, within the same bounds.
EPS = np.finfo(float).eps  # 2**-52: the spacing of doubles at 1 (twice the unit roundoff)
# Below the smallest normal double rounding errors are absolute (gradual underflow), so
# bounds for inputs of any magnitude (hypothesis draws subnormals) add TINY.
TINY = np.finfo(float).tiny


@pytest.fixture(params=SCENE_SEEDS, ids=lambda s: f"scene{s}")
def scene(request):
    """Noise-free synthetic scene with 20 points."""
    return synthetic_scene(20, rng=request.param)


@pytest.fixture(params=SCENE_SEEDS, ids=lambda s: f"noisy{s}")
def noisy_scene(request):
    """Synthetic scene with 60 points and 0.5 px Gaussian pixel noise."""
    return synthetic_scene(60, rng=1000 + request.param, noise_px=0.5)


@pytest.fixture(params=SCENE_SEEDS, ids=lambda s: f"random{s}")
def random_bundle(request):
    """Totally random ray directions (Horn's experiments), 12 pairs."""
    return random_rays(12, rng=2000 + request.param)


@pytest.fixture
def rng():
    """A fresh generator with a fixed seed, for tests that draw their own data."""
    return np.random.default_rng(20240601)
