"""The paths of one system spread over a Dask cluster in blocks.

:func:`homotopy.solve` (and :func:`~homotopy.solve.parameter_homotopy`,
:func:`~homotopy.solve.solve_homotopy`) take ``client=``: a
``distributed.Client`` or a :class:`PathBlocks`.  Everything random is drawn
where it is without a client, on the calling process, from the same seed:
the start system, the patches, the gamma of the first pass and the fresh
gammas of the repair rounds.  Only the two costly stages run on the cluster,
in blocks of paths: the compiled tracker (first pass and every re-tracking
round) and the Cauchy endgame.  The compiled tracker's result for a path
depends on that path alone (its lanes and threads are scheduling, not
arithmetic), and the endgame is per path too, so the blocks return exactly
the arrays of the one-machine call; the coincidence verdict ("clean"
instances), the classification, the jump test and the repair decisions are
then made here on the gathered arrays, as without a client.  The result is
the same :class:`~homotopy.result.SolveResult`, status for status and
endpoint for endpoint (bit for bit); the blocks carry no randomness of their
own, so their size and the number of workers cannot change it.

Needs the optional extra ``relori[distributed]`` (``dask[distributed]``);
importing this module does not.
"""

from __future__ import annotations

import numpy as np

from .homotopy import HomotopyStructure, StraightLineHomotopy
from .jumps import duplicate_tolerance
from .tracker import TrackState, coincidences, compile_program, track_waypoints

__all__ = ["PathBlocks"]

_PROGRAMS: dict = {}             # per worker process: compiled programs by structure


def _packed(h: StraightLineHomotopy) -> dict:
    """A picklable description of a homotopy (the compiled program is rebuilt on the worker)."""
    s = h.structure
    st = {k: getattr(s, k) for k in ("exponents", "equation", "groups", "group_of", "target_index",
                                     "start_index", "target_unique", "start_unique")}
    st["m"] = int(s.n_equations)
    d = {k: v for k, v in h.__dict__.items() if k not in ("structure", "program")}
    return {"structure": st, "attributes": d}


def _unpacked(p: dict) -> StraightLineHomotopy:
    st = dict(p["structure"])
    m = st.pop("m")
    key = (st["exponents"].tobytes(), st["equation"].tobytes(), st["group_of"].tobytes(), m)
    s = _PROGRAMS.get(key)
    if s is None:
        prog = compile_program(st["exponents"], st["equation"], m, st["group_of"])
        s = HomotopyStructure(program=prog, **st)
        if len(_PROGRAMS) > 32:
            _PROGRAMS.clear()
        _PROGRAMS[key] = s
    h = object.__new__(StraightLineHomotopy)
    h.__dict__.update(p["attributes"])
    h.structure, h.program = s, s.program
    return h


def _homotopy(ph):
    return ph if isinstance(ph, StraightLineHomotopy) else _unpacked(ph)


_FIELDS = ("x", "code", "segment", "tau", "t", "accepted", "rejected", "step", "x_waypoints",
           "residual", "condition", "newton_step", "good", "stage")


def _track_block(ph, x0, waypoints, options, active, refine_iterations, quality, keep_waypoints,
                 verdict, image, checkpoint=None):
    """One block of paths through the compiled tracker (on a worker, one thread)."""
    st = track_waypoints(_homotopy(ph), x0, waypoints, options, active=active,
                         refine_iterations=refine_iterations, quality=quality,
                         keep_waypoints=keep_waypoints, verdict=verdict, image=image, threads=1,
                         checkpoint=checkpoint)
    return {k: getattr(st, k) for k in _FIELDS}


def _endgame_block(ph, x_te, eg, endgame, tracker, radius=None):
    """The Cauchy endgame of one block of paths (on a worker, one thread)."""
    from .solve import _endgame_where_needed
    E = _endgame_where_needed(_homotopy(ph), x_te, eg, endgame, tracker, 1, radius)
    return {k: getattr(E, k) for k in ("x", "winding", "converged", "accuracy", "radius", "steps", "principal")}


class PathBlocks:
    """Where the solve pipeline sends its tracking and endgames: a Dask client, in blocks of paths.

    Parameters
    ----------
    client : distributed.Client
    block_size : int, optional
        Paths per task.  Default: the paths split into four blocks per
        thread of the cluster, at least 16 paths each.

    Examples
    --------
    ``solve(system, seed=0, client=PathBlocks(client, block_size=64))`` is
    ``solve(system, seed=0)`` computed on the cluster (see the module text).
    """

    def __init__(self, client, block_size: int = None):
        if block_size is not None and not (isinstance(block_size, (int, np.integer))
                                           and not isinstance(block_size, bool) and block_size >= 1):
            raise ValueError(f"block_size must be a positive integer or None, got {block_size!r}")
        if not all(hasattr(client, a) for a in ("submit", "gather", "scatter")):
            raise ValueError("client must be a distributed.Client (or a PathBlocks), got "
                             f"{type(client).__name__}")
        self.client = client
        self.block_size = None if block_size is None else int(block_size)

    @classmethod
    def of(cls, client) -> "PathBlocks":
        """``client`` itself when it is a PathBlocks, else a PathBlocks of it."""
        return client if isinstance(client, PathBlocks) else cls(client)

    def _blocks(self, P):
        b = self.block_size
        if b is None:
            try:
                threads = max(1, sum(self.client.nthreads().values()))
            except Exception:            # pragma: no cover - a client without workers' info
                threads = 1
            b = max(16, -(-P // (4 * threads)))
        return [slice(a, min(P, a + b)) for a in range(0, P, b)]

    def _run(self, fn, ph, blocks, args_of, local):
        """``fn(ph, *args_of(b))`` per block on the cluster; ``local(b)`` (not None: an idle block)
        here."""
        here = [local(b) for b in blocks]
        todo = [i for i, r in enumerate(here) if r is None]
        futs = {}
        if todo:
            [ph] = self.client.scatter([ph], broadcast=True, hash=False)
            futs = {i: self.client.submit(fn, ph, *args_of(blocks[i]), pure=False) for i in todo}
        got = dict(zip(futs, self.client.gather(list(futs.values()))))
        return [got.get(i, r) for i, r in enumerate(here)]

    def track_waypoints(self, h, x0, waypoints, options, *, active=None, refine_iterations=None,
                        quality=None, keep_waypoints=False, verdict=None, image=None, threads=None,
                        checkpoint=None):
        """:func:`homotopy.tracker.track_waypoints` over the cluster, in blocks of paths."""
        x0 = np.asarray(x0)
        N, P = x0.shape[:2]
        w = np.asarray(waypoints)
        img = None if image is None else np.asarray(image, dtype=np.int64)

        def args_of(b):
            return (x0[:, b], w[:, b] if w.ndim == 3 else w, options, None if active is None else active[:, b],
                    refine_iterations, quality, keep_waypoints, verdict, img, checkpoint)

        def local(b):               # nothing active: the tracker keeps the start points; no task
            if active is None or active[:, b].any():
                return None
            return _track_block(h, *args_of(b))

        parts = self._run(_track_block, _packed(h), self._blocks(P), args_of, local)
        d = {k: (None if parts[0][k] is None else np.concatenate([p[k] for p in parts], axis=1))
             for k in _FIELDS}
        clean = None
        if verdict is not None:
            clean = self._clean(h, d["x"], d["good"], d["condition"], verdict, img)
        return TrackState(clean=clean, **d)

    @staticmethod
    def _clean(h, x, good, cond, verdict, image):
        """The compiled verdict's 'clean' from the gathered blocks: every path good and no two
        endpoints (images included) closer than the larger of their ``max(tol, 64 eps cond)``."""
        clean = good.all(axis=1)
        if clean.any():
            i = np.nonzero(clean)[0]
            tol = duplicate_tolerance(cond[i], verdict[2])    # good paths: cond finite
            pts = x[i]
            if image is not None:
                pts = np.concatenate([pts, pts[..., image]], axis=1)
                tol = np.concatenate([tol, tol], axis=1)
            labels, _ = coincidences(pts, h.structure.group_of, np.ones(pts.shape[:2], dtype=bool), tol)
            clean[i] = (labels < 0).all(axis=1)
        return clean

    def endgame(self, h, x_te, eg, endgame, tracker, threads=None, radius=None):
        """The pipeline's Cauchy endgame (paths marked ``eg``, starting at ``radius``) over the
        cluster, in blocks."""
        from .endgame import EndgameResult
        N, P = eg.shape

        def args_of(b):
            return (x_te[:, b], eg[:, b], endgame, tracker, None if radius is None else radius[:, b])

        def local(b):               # no path of the block needs it: the untouched arrays
            if eg[:, b].any():
                return None
            k = b.stop - b.start
            return dict(x=np.array(x_te[:, b], copy=True), winding=np.zeros((N, k), dtype=np.int64),
                        converged=np.zeros((N, k), dtype=bool), accuracy=np.full((N, k), np.inf),
                        radius=np.full((N, k), endgame.start_radius) if radius is None else radius[:, b],
                        steps=np.zeros((N, k), dtype=np.int64), principal=np.full((N, k), np.inf))

        parts = self._run(_endgame_block, _packed(h), self._blocks(P), args_of, local)
        return EndgameResult(**{k: np.concatenate([p[k] for p in parts], axis=1) for k in parts[0]})
