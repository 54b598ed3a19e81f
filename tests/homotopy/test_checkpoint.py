"""The compiled tracker's checkpoint (``track_waypoints(..., checkpoint=...)``): a path that the
measure at the valuation waypoints shows clearly finite goes on to ``t = 0`` in the same call,
exactly as a second call from its point at ``t_K`` would track it; the others wait at ``t_K``."""

import numpy as np
import pytest

from homotopy import SolverOptions
from homotopy.endgame import EndgameOptions, clearly_finite, clearly_finite_thresholds, valuation_waypoints
from homotopy.homotopy import homogenize
from homotopy.start import total_degree_homotopy
from homotopy.system import PolynomialSystem
from homotopy.tracker import DEFAULT, TrackCode, track_waypoints
from homotopy.benchmarks import winding_family


def _two_calls(h, X0, wps, opts, verdict):
    st1 = track_waypoints(h, X0, wps[:-1], DEFAULT, keep_waypoints=True)
    st2 = track_waypoints(h, st1.x, wps[-2:], DEFAULT, refine_iterations=opts.refine_iterations,
                          verdict=verdict)
    return st1, st2


@pytest.mark.parametrize("case", ["sextic", "winding"])
def test_a_path_that_goes_on_is_tracked_as_a_second_call_would_track_it(case):
    f = {"sextic": PolynomialSystem([[[6 - k] for k in range(7)]], [np.arange(1.0, 8.0)]),
         "winding": winding_family(4).system}[case]
    ws, h, X0 = total_degree_homotopy(f, np.random.default_rng(5))
    eg, opts = EndgameOptions(), SolverOptions()
    wps = valuation_waypoints(eg)
    K = len(wps) - 2
    verdict = (opts.residual_tol, opts.singular_condition, opts.duplicate_tol)
    st = track_waypoints(h, X0, wps, DEFAULT, keep_waypoints=True, refine_iterations=opts.refine_iterations,
                         verdict=verdict, checkpoint=(K, ws._affine_spec, clearly_finite_thresholds(eg)))
    st1, st2 = _two_calls(h, X0, wps, opts, verdict)
    mw = ws.infinity_measure(st1.x_waypoints)
    at_k = st1.code == TrackCode.REACHED
    # the stage is clearly_finite's verdict path by path
    finite = np.array([[at_k[i, p] and clearly_finite(mw[i, p], eg) for p in range(mw.shape[1])]
                       for i in range(mw.shape[0])])
    assert np.array_equal(st.stage == 3, finite)
    assert np.array_equal(st.stage == 2, at_k & ~finite)
    on = st.stage == 3
    assert on.any()
    # a path that went on: the two calls' result to the last bit
    assert np.array_equal(st.x[on], st2.x[on])
    assert np.array_equal(st.code[on], st2.code[on]) and np.array_equal(st.segment[on], K + st2.segment[on])
    assert np.array_equal(st.accepted[on], st1.accepted[on] + st2.accepted[on])
    assert np.array_equal(st.residual[on], st2.residual[on]) and np.array_equal(st.good[on], st2.good[on])
    assert np.array_equal(st.x_waypoints[..., :K + 1, :][on], st1.x_waypoints[on])
    assert np.array_equal(st.x_waypoints[:, :, -1], st.x)
    # a path that waits: the first call's state at t_K, not refined, not good
    w = st.stage == 2
    if case == "winding":
        assert w.any()                                # the diverging paths wait for the valuation
    assert np.array_equal(st.x[w], st1.x[w]) and np.array_equal(st.code[w], st1.code[w])
    assert np.isinf(st.residual[w]).all() and not st.good[w].any()


def test_checkpoint_arguments_are_checked():
    ws, h, X0 = total_degree_homotopy(PolynomialSystem([[[2], [0]]], [[1.0, -2.0]]), np.random.default_rng(0))
    wps = valuation_waypoints(EndgameOptions())
    cp = (len(wps) - 2, ws._affine_spec, (0.5, 1e-6))
    with pytest.raises(ValueError, match="keep_waypoints"):
        track_waypoints(h, X0, wps, DEFAULT, checkpoint=cp)
    with pytest.raises(ValueError, match="checkpoint"):
        track_waypoints(h, X0, wps, DEFAULT, keep_waypoints=True, checkpoint=(len(wps) - 1,) + cp[1:])
    with pytest.raises(ValueError, match="groups"):
        track_waypoints(h, X0, wps, DEFAULT, keep_waypoints=True, checkpoint=(cp[0], np.array([0, 5, 1]), cp[2]))
