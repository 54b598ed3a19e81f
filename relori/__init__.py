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
from .iterative import IterationOptions, OrientationResult, global_search, refine
from .estimate import EstimateResult, relative_orientation
from .robust import estimate_relative_pose, robust_orientation

__all__ = [
    "quaternion", "coplanarity", "solutions",
    "RayPairs", "Scene", "from_pixels", "random_rays", "synthetic_scene",
    "FivePointResult", "solve_five_point", "solve_five_point_batch", "five_point_system", "bq_system",
    "IterationOptions", "OrientationResult", "refine", "global_search",
    "EstimateResult", "relative_orientation",
    "estimate_relative_pose", "robust_orientation",
]
__version__ = "0.1.0"
