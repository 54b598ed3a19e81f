"""Result objects: the status of every path and the summary of a solve.

A failed path is data, not an exception: every path ends with a
:class:`PathStatus` and its counters, and :class:`SolveResult` counts them so
that ``n_paths == n_success + n_singular + n_positive_dimensional +
n_at_infinity + n_failed`` always holds.

Paths that end at the same root (the ``mu`` paths of a root of multiplicity
``mu``) are merged by :meth:`SolveResult.distinct_solutions`, which lists every
finite isolated solution once, with :meth:`SolveResult.multiplicities`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from .jumps import duplicate_clusters, duplicate_tolerance, relative_distance

__all__ = ["PathStatus", "PathResult", "SolveResult"]


class PathStatus(str, Enum):
    """Final status of a path."""

    SUCCESS = "success"              #: non-singular finite root
    SINGULAR = "singular"            #: finite root with singular Jacobian (endgame limit)
    AT_INFINITY = "at_infinity"      #: homogenising coordinate -> 0
    MIN_STEP_SIZE = "min_step_size"  #: step size underflow, endgame did not help
    MAX_STEPS = "max_steps"          #: step budget exhausted
    FAILED = "failed"                #: non-finite values or endgame failure
    POSITIVE_DIMENSIONAL = "positive_dimensional"   #: a point of a solution curve or surface
    TIME_LIMIT = "time_limit"        #: not tracked (or not finished) within the solve's time limit


STATUS_CODES = {s: i for i, s in enumerate(PathStatus)}
_STATUS_LIST = list(PathStatus)


def format_table(title, rows) -> str:
    """A title line and aligned ``name  value`` rows (the summaries of the result objects)."""
    w = max(len(k) for k, _ in rows)
    return "\n".join([title] + [f"  {k:<{w}}  {v}" for k, v in rows])


def complex_pairs(a) -> list:
    """A complex array as nested lists ending in ``[re, im]`` (JSON-ready)."""
    a = np.asarray(a)
    return np.stack([a.real, a.imag], axis=-1).tolist()


@dataclass(frozen=True)
class PathResult:
    """One path: where it started, where it ended, how, and how well.

    Attributes
    ----------
    status : PathStatus
    solution : ndarray (n,)
        Endpoint in the original variables (projective groups patch-scaled).
    x : ndarray (n_working,)
        Endpoint in working (homogeneous) coordinates.
    start : ndarray (n_working,)
        Start root.
    residual : float
        Max-norm of the (scaled) target equations at the endpoint.
    condition : float
        2-norm condition number of the Jacobian (with patch rows).
    winding_number : int
        Endgame cycle number (1 for paths that never needed the endgame, 0
        where no limit was computed: at infinity by the valuation, or no
        verdict).
    accepted_steps, rejected_steps : int
    retracked : bool
        Re-tracked after a suspected jump.
    """

    status: PathStatus
    solution: np.ndarray
    x: np.ndarray
    start: np.ndarray
    residual: float
    condition: float
    winding_number: int
    accepted_steps: int
    rejected_steps: int
    retracked: bool

    @property
    def is_success(self) -> bool:
        return self.status is PathStatus.SUCCESS


@dataclass
class SolveResult:
    """Every path of one solve, with counts, bounds and timings.

    Arrays have a leading axis over paths.  ``solutions(...)`` filters.

    Attributes
    ----------
    status : ndarray of int (P,)  index into ``list(PathStatus)``
    solutions_all : ndarray (P, n)  endpoints in original coordinates
    x : ndarray (P, n_working)
    start : ndarray (P, n_working)
    residual, condition : ndarray (P,)
    winding_number, accepted_steps, rejected_steps : ndarray of int (P,)
    retracked : ndarray of bool (P,)
    bounds : dict  {"total_degree": int, "multihomogeneous": int}
    start_system : str
    seed : object  the seed given (None if a Generator was given)
    gamma : complex
    jumps_detected, jumps_repaired : int
    n_steps : int  tracker steps over every pass (first, re-tracking, repair, endgames)
    certification : object or None  (see :mod:`homotopy.certify`)
    timings : dict of seconds
    working_groups : tuple of tuple of int
        The groups of the working coordinates ``x`` (for projective distances).
    cluster_tol : float
        Projective distance below which a singular endpoint and another finite
        endpoint are one solution (:meth:`solution_labels`). Default 1e-6: a
        singular endpoint is an endgame limit, known to about the endgame's
        tolerance (1e-9) times the conditioning of the cycle.
    duplicate_tol : float
        The solve's ``SolverOptions.duplicate_tol``: two non-singular endpoints
        are one solution only within ``duplicate_tolerance(condition,
        duplicate_tol)`` (:func:`homotopy.jumps.duplicate_tolerance`), the
        rule by which the solve looked for path jumps; farther apart, each is
        its own root, however close (``x^2 - 1e-14`` has two).
    expected : int or None
        The number of finite isolated solutions (with multiplicity) the user
        said to expect.
    """

    status: np.ndarray
    solutions_all: np.ndarray
    x: np.ndarray
    start: np.ndarray
    residual: np.ndarray
    condition: np.ndarray
    winding_number: np.ndarray
    accepted_steps: np.ndarray
    rejected_steps: np.ndarray
    retracked: np.ndarray
    bounds: dict
    start_system: str
    seed: object
    gamma: complex
    jumps_detected: int = 0
    jumps_repaired: int = 0
    certification: object = None
    timings: dict = field(default_factory=dict)
    real_tol: float = 1e-8
    n_steps: int = 0
    working_groups: tuple = ()
    cluster_tol: float = 1e-6
    expected: int = None
    duplicate_tol: float = 1e-8

    # ---------------------------------------------------------------- counts
    def _count(self, s: PathStatus) -> int:
        return int((self.status == STATUS_CODES[s]).sum())

    @property
    def n_paths(self) -> int:
        return len(self.status)

    @property
    def n_success(self) -> int:
        """Non-singular finite solutions."""
        return self._count(PathStatus.SUCCESS)

    @property
    def n_singular(self) -> int:
        return self._count(PathStatus.SINGULAR)

    @property
    def n_at_infinity(self) -> int:
        return self._count(PathStatus.AT_INFINITY)

    @property
    def n_positive_dimensional(self) -> int:
        """Paths that ended on a positive-dimensional solution component (not isolated roots)."""
        return self._count(PathStatus.POSITIVE_DIMENSIONAL)

    @property
    def n_time_limit(self) -> int:
        """Paths left unfinished by the time limit (counted in :attr:`n_failed`)."""
        return self._count(PathStatus.TIME_LIMIT)

    @property
    def n_failed(self) -> int:
        """Paths without a verdict (failed, step size underflow, step budget, time limit)."""
        return (self.n_paths - self.n_success - self.n_singular - self.n_at_infinity
                - self.n_positive_dimensional)

    # ---------------------------------------------------------------- distinct solutions
    @property
    def is_finite_root(self) -> np.ndarray:
        """Paths that ended at an isolated finite root (non-singular or singular)."""
        return self.is_success | (self.status == STATUS_CODES[PathStatus.SINGULAR])

    def solution_labels(self) -> np.ndarray:
        """Which distinct solution each path ended at: an int per path, -1 for paths that did not
        end at an isolated finite root.

        Two endpoints are one solution when their projective distance in the
        working coordinates (the largest over the groups) is below the larger
        of their tolerances: ``cluster_tol`` for a singular endpoint, and for a
        non-singular one the duplicate tolerance of the solve's jump test
        (``duplicate_tol``, widened by the condition number); every chain of
        such endpoints is one solution, unless the chain's ends are apart in
        the affine chart (:meth:`_split_in_the_chart`: roots of large modulus).  Labels count from 0 in the order of
        each solution's first path.
        """
        mask = self.is_finite_root
        labels = np.full(self.n_paths, -1, dtype=np.int64)
        if not mask.any():
            return labels
        groups = self.working_groups or (tuple(range(self.x.shape[-1])),)
        tol = np.where(self.is_success, duplicate_tolerance(self.condition, self.duplicate_tol), self.cluster_tol)
        near = duplicate_clusters(self.x[None], mask[None], groups, tol[None])[0]
        root = np.where(near >= 0, near, np.arange(self.n_paths))
        while True:                              # chains of coinciding endpoints: one solution
            nxt = root[root]
            if np.array_equal(nxt, root):
                break
            root = nxt
        root = self._split_in_the_chart(root, mask, tol)
        _, first, inverse = np.unique(root[mask], return_index=True, return_inverse=True)
        rank = np.argsort(np.argsort(first))     # number the solutions in order of their first path
        labels[mask] = rank[inverse]
        return labels

    def _split_in_the_chart(self, root, mask, tol):
        """The clusters ``root`` (a label per path) split where their ends are apart in the affine
        chart: far from the origin, points of one affine group close in projective space can be
        distinct roots (1e9 and 1e10 are 1e-9 apart in ``P^1``, ``1e6`` and ``1e6 + 10`` 1e-11).
        Two ends stay together where their :func:`~homotopy.jumps.relative_distance` over the
        affine variables is within twice the larger of their tolerances: near ``|z| = 1`` that is the
        projective test (the distance in ``P^1`` of ``(z : 1)`` and ``(w : 1)`` is about
        ``|z - w| / 2`` there), and it is looser nearer the origin, where that one decides."""
        proj = {j for g in self.projective_groups for j in g}
        affine = [j for j in range(self.solutions_all.shape[-1]) if j not in proj]
        labels, counts = np.unique(root[mask], return_counts=True)
        if not affine or not (counts > 1).any():
            return root
        Z = self.solutions_all[:, affine]
        out = root.copy()
        for c in labels[counts > 1]:
            idx = np.nonzero(mask & (root == c))[0]
            d = relative_distance(Z[idx][:, None], Z[idx][None])
            link = ~(d > 2 * np.maximum(tol[idx][:, None], tol[idx][None]))     # (NaN: kept together)
            lab = idx.copy()
            while True:                          # each end: the smallest path index it is linked to
                new = np.where(link, lab[None, :], np.iinfo(np.int64).max).min(axis=1)
                if np.array_equal(new, lab):
                    break
                lab = new
            out[idx] = lab
        return out

    def multiplicities(self) -> np.ndarray:
        """Number of paths ending at each distinct solution, in the order of
        :meth:`distinct_solutions`: for a generic start system (total degree,
        or linear products in the solution's own groups), the multiplicity of
        the root.  Each cycle of winding number ``c`` brings ``c`` paths, so a
        multiplicity is a sum of the winding numbers of its cycles
        (:meth:`multiplicities_consistent`).
        """
        labels = self.solution_labels()
        return np.bincount(labels[labels >= 0], minlength=labels.max() + 1).astype(np.int64)

    def multiplicities_consistent(self) -> np.ndarray:
        """Per distinct solution: the paths of each winding number ``c`` ending there come in whole
        cycles (their count is a multiple of ``c``), as they must for an isolated root all of
        whose paths were followed to it."""
        labels = self.solution_labels()
        out = np.ones(labels.max() + 1, dtype=bool)
        for k in range(len(out)):
            w = self.winding_number[labels == k]
            for c in np.unique(w):
                out[k] &= c >= 1 and (w == c).sum() % c == 0
        return out

    def distinct_solutions(self, *, only_real: bool = False, only_nonsingular: bool = False) -> np.ndarray:
        """Every isolated finite solution once, in original coordinates (clusters merged).

        A solution's representative is its endpoint of least residual.  The
        order is that of :meth:`multiplicities` (the first path of each).

        Parameters
        ----------
        only_real : bool
            Keep real solutions only (returned as real arrays, see :attr:`is_real`).
        only_nonsingular : bool
            Keep multiplicity-1 non-singular solutions only (then the rows are
            those of ``solutions()``, in path order).
        """
        labels = self.solution_labels()
        k = labels.max() + 1
        rep = np.zeros(k, dtype=np.int64)
        for j in range(k):
            members = np.nonzero(labels == j)[0]
            rep[j] = members[np.argmin(self.residual[members])]
        keep = np.ones(k, dtype=bool)
        if only_nonsingular:
            keep &= self.is_success[rep] & (self.multiplicities() == 1)
        Z = self.solutions_all[rep[keep]]
        if only_real:
            realness = np.linalg.norm(self._real_rep(Z).imag, axis=-1) / np.maximum(np.linalg.norm(Z, axis=-1), 1e-300)
            return self._real_rep(Z[realness < self.real_tol]).real
        return Z

    @property
    def n_distinct(self) -> int:
        """Number of distinct isolated finite solutions (clusters of endpoints merged)."""
        return int(self.solution_labels().max() + 1)

    @property
    def n_found(self) -> int:
        """Finite isolated solutions counted with multiplicity: the paths at singular roots, and
        each distinct non-singular root once (two paths at one non-singular root are a jump)."""
        labels = self.solution_labels()
        sing = self.status == STATUS_CODES[PathStatus.SINGULAR]
        nonsing = np.unique(labels[self.is_success & (labels >= 0)])
        return int(sing.sum() + len(np.setdiff1d(nonsing, labels[sing])))

    @property
    def shortfall(self) -> int:
        """How many solutions (with multiplicity, :attr:`n_found`) are missing against
        ``expected`` (0 without it)."""
        if self.expected is None:
            return 0
        return max(0, int(self.expected) - self.n_found)

    @property
    def is_success(self) -> np.ndarray:
        return self.status == STATUS_CODES[PathStatus.SUCCESS]

    @property
    def is_real(self) -> np.ndarray:
        """Successful endpoints whose original coordinates are real to ``real_tol``.

        Projective groups are compared after scaling to a real representative
        (their patch is complex): each group is divided by its entry of largest modulus first.
        """
        Z = self.solutions_all
        nrm = np.maximum(np.linalg.norm(Z, axis=-1), 1e-300)
        return self.is_success & (np.linalg.norm(self._real_rep(Z).imag, axis=-1) / nrm
                                  < self.real_tol)

    projective_groups: tuple = ()

    def _real_rep(self, Z):
        Z = np.array(Z, copy=True)
        for idx in self.projective_groups:
            idx = list(idx)
            zg = Z[..., idx]
            k = np.argmax(np.abs(zg), axis=-1)
            piv = np.take_along_axis(zg, k[..., None], axis=-1)
            Z[..., idx] = zg / np.where(np.abs(piv) > 0, piv, 1.0)
        return Z

    @property
    def n_real(self) -> int:
        return int(self.is_real.sum())

    def solutions(self, *, only_real: bool = False, only_nonsingular: bool = True) -> np.ndarray:
        """Finite endpoints in original coordinates.

        Parameters
        ----------
        only_real : bool
            Keep real solutions only (returned as real arrays).
        only_nonsingular : bool
            Drop singular endpoints (default True).
        """
        keep = self.is_success.copy()
        if not only_nonsingular:
            keep |= self.status == STATUS_CODES[PathStatus.SINGULAR]
        if only_real:
            keep &= self.is_real
            return self._real_rep(self.solutions_all[keep]).real
        return self.solutions_all[keep]

    def path(self, i: int) -> PathResult:
        """The :class:`PathResult` of path ``i``."""
        return PathResult(status=_STATUS_LIST[int(self.status[i])], solution=self.solutions_all[i],
                          x=self.x[i], start=self.start[i], residual=float(self.residual[i]),
                          condition=float(self.condition[i]),
                          winding_number=int(self.winding_number[i]),
                          accepted_steps=int(self.accepted_steps[i]),
                          rejected_steps=int(self.rejected_steps[i]),
                          retracked=bool(self.retracked[i]))

    @property
    def paths(self):
        return [self.path(i) for i in range(self.n_paths)]

    def status_names(self):
        return [_STATUS_LIST[int(s)].value for s in self.status]

    @property
    def is_complete(self) -> bool:
        """Certification proved that the finite solutions found are all of them."""
        c = self.certification
        return bool(c is not None and c.proves_complete(self.bounds.get("multihomogeneous",
                                                                         self.bounds.get("total_degree"))))

    # ---------------------------------------------------------------- output
    def summary_rows(self):
        rows = [("paths tracked", self.n_paths),
                ("non-singular finite", self.n_success),
                ("  of which real", self.n_real),
                ("singular", self.n_singular),
                ("distinct finite solutions", self.n_distinct),
                ("at infinity", self.n_at_infinity),
                ("positive-dimensional", self.n_positive_dimensional),
                ("failed", self.n_failed if not self.n_time_limit else
                 f"{self.n_failed} (time limit: {self.n_time_limit})"),
                ("jumps detected / repaired", f"{self.jumps_detected} / {self.jumps_repaired}"),
                ("tracker steps, all passes", self.n_steps)]
        for k, v in self.bounds.items():
            rows.append((f"bound ({k.replace('_', ' ')})", v))
        if self.expected is not None:
            rows.append(("expected (given)", f"{self.expected}, missing {self.shortfall}"))
        if self.certification is not None:
            rows.append(("certified (Krawczyk / alpha test)", f"{self.certification.n_certified} / {self.n_success}"))
            rows.append(("solution set proved complete", "yes" if self.is_complete else "no"))
        rows.append(("start system", self.start_system))
        rows.append(("seed", self.seed))
        if "total" in self.timings:
            rows.append(("time", f"{1e3 * self.timings['total']:.2f} ms"))
        return rows

    def __repr__(self) -> str:
        return format_table("SolveResult", self.summary_rows())

    def to_dict(self) -> dict:
        """Plain-Python summary and solutions (complex numbers as [re, im])."""
        c = complex_pairs
        return {
            "n_paths": self.n_paths, "n_success": self.n_success, "n_real": self.n_real,
            "n_singular": self.n_singular, "n_at_infinity": self.n_at_infinity,
            "n_positive_dimensional": self.n_positive_dimensional, "n_failed": self.n_failed,
            "n_time_limit": self.n_time_limit, "n_distinct": self.n_distinct,
            "multiplicities": self.multiplicities().tolist(),
            "expected": self.expected, "shortfall": self.shortfall, "bounds": dict(self.bounds),
            "jumps_detected": self.jumps_detected, "jumps_repaired": self.jumps_repaired,
            "n_steps": self.n_steps,
            "start_system": self.start_system, "seed": self.seed,
            "gamma": [self.gamma.real, self.gamma.imag],
            "status": self.status_names(), "solutions": c(self.solutions_all),
            "residual": self.residual.tolist(), "condition": self.condition.tolist(),
            "winding_number": self.winding_number.tolist(),
            "certified": None if self.certification is None else
            np.asarray(self.certification.certified).tolist(),
            "timings": dict(self.timings),
        }

    def to_json(self, **kw) -> str:
        return json.dumps(self.to_dict(), **kw)
