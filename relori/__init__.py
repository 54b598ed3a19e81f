"""relori: relative orientation of two cameras.

Every exact solution of the five-pair problem by polynomial homotopy
continuation (:func:`solve_five_point`), classified and certified, and Horn's
iterative least-squares solution for n >= 5 pairs seeded by them
(:func:`relative_orientation`); robust estimation from matches with wrong ones
among them (:func:`estimate_relative_pose`, :func:`robust_orientation`), and
surveys of very many instances on a Dask cluster (:mod:`relori.survey`).

Conventions
-----------
Quaternions are arrays ``[w, x, y, z]`` (last axis). ``q`` rotates
left-camera vectors into the right camera frame, ``l' = q l q*``; the rotation
matrix is IJCV (53).  The baseline ``b`` is expressed in the right frame and
points from the left projection centre to the right one.  ``d = b q``
(Rev (8)-(10)), so ``q . d = 0`` and ``b = d q*``.  The coplanarity error is
``e_i = (r_i d) . (q l_i) = q^T M_i d``.  Essential matrices follow OpenCV:
``x_r^T E x_l = 0`` with ``E ~ [t]_x R``, ``R = R(q)``, ``t = -b``, unit
Frobenius norm and a canonical sign.

Modules, in pipeline order: :mod:`relori.quaternion`, :mod:`relori.rays`,
:mod:`relori.coplanarity`, :mod:`relori.solutions`, :mod:`relori.fivepoint`,
:mod:`relori.groups`, :mod:`relori.iterative`, :mod:`relori.critical`,
:mod:`relori.estimate`, :mod:`relori.robust`, :mod:`relori.images`,
:mod:`relori.survey`, :mod:`relori.cli`.
"""

from . import coplanarity, quaternion, solutions
from .rays import RayPairs, Scene, from_pixels, random_rays, synthetic_scene
from .fivepoint import FivePointResult, bq_system, five_point_system, solve_five_point, solve_five_point_batch

#: Names of the later stages, imported on first use (PEP 562): a five-point solve needs none
#: of their modules, whose import costs about a sixth of a fresh process's first solve.
_LATER = {"IterationOptions": "iterative", "OrientationResult": "iterative", "global_search": "iterative",
          "refine": "iterative", "EstimateResult": "estimate", "relative_orientation": "estimate",
          "estimate_relative_pose": "robust", "robust_orientation": "robust"}


def __getattr__(name):
    if name in _LATER:
        import importlib  # noqa: PLC0415

        value = getattr(importlib.import_module(f".{_LATER[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LATER))


__all__ = [
    "quaternion", "coplanarity", "solutions",
    "RayPairs", "Scene", "from_pixels", "random_rays", "synthetic_scene",
    "FivePointResult", "solve_five_point", "solve_five_point_batch", "five_point_system", "bq_system",
    "IterationOptions", "OrientationResult", "refine", "global_search",
    "EstimateResult", "relative_orientation",
    "estimate_relative_pose", "robust_orientation",
]
__version__ = "0.1.0"
