// The Cauchy endgame of a path, whole, in the compiled core.
//
// Near t = 0 a path x(t) has a Puiseux expansion in s = t^(1/c), c its winding number.
// Per path, at radius r (real, starting where the caller says):
//   1. loops around the circle |t| = r through the K + 1 points r e^(2 pi i k / K) (K chords,
//      one waypoint job of the lane tracker per loop), each sample taken in the fixed affine
//      chart of the patches A (every group g scaled so that sum_j A[g, j] x_j = 1), until the
//      loop closes: ||x_end - x_start|| / (1 + ||x_start||) below 1e-7, or below 1e-3 times the
//      largest such distance of a sample from the start seen in this round; at most
//      max_winding loops; the winding number is the number of loops;
//   2. the estimate of x(0): the mean of the c K samples (the trapezoid rule for Cauchy's
//      integral in s, which converges geometrically in K);
//   3. converged when it agrees with the previous round's estimate to `tol` (relative, as
//      above); otherwise the path is tracked along the real axis from r to r * ratio and the
//      next round starts there, up to max_rounds rounds.
// A path whose loop or move fails (the tracker did not reach the end) stops with what it has;
// with `adaptive`, such a loop (chord by chord) or move is first tracked again by the adaptive
// precision tracker (amp.hpp): near a cluster of branches the double-precision corrector stalls
// at its rounding floor (eps times the condition number) above newton_tol; the AMP tracker runs
// its mixed stage (residuals in double-double, linear algebra in double) while the condition
// allows, and double-double beyond.
// The outputs per path are those of homotopy.endgame.EndgameResult.
//
// Every worker thread runs one lane engine (track.hpp) fed by a source that keeps up to
// `lanes` paths in flight: when a path's job ends, the source turns its outcome into the
// path's next job (a loop, a move) or finishes the path and takes a new one.  A path's
// outcome depends on the path alone (jobs are independent of lanes and threads); all the
// buffers are allocated per call and thread, none per path or job.
//
// References: A.P. Morgan, A.J. Sommese, C.W. Wampler, "Computing singular solutions to
// nonlinear analytic systems", Numer. Math. 58 (1991) 669-684 (the Cauchy integral endgame).
#pragma once

#include <cstddef>
#include <cstdint>

#include "cx.hpp"
#include "program.hpp"
#include "track.hpp"

namespace hc {

struct EndgameSettings {
    int samples = 12;        // K: chords per loop
    int max_winding = 16;    // largest number of loops per round
    int max_rounds = 10;     // radii tried
    double ratio = 0.25;     // radius reduction between rounds
    double tol = 1e-9;       // agreement of successive estimates that ends the endgame
    bool adaptive = false;   // a loop or move the lane tracker fails again with the AMP tracker
};

// A batch of N instances x Pn paths; per-instance arrays have a stride (0: shared by all).
struct EndgameBatch {
    size_t n_instances = 0, n_paths = 0;
    const cx* a = nullptr;        // coefficients c(t) = a + t delta
    size_t a_stride = 0;
    const cx* delta = nullptr;
    size_t delta_stride = 0;
    const cx* patches = nullptr;  // chart: (n_groups, n) row-major per instance
    size_t patch_stride = 0;
    const cx* x0 = nullptr;       // (N * Pn, n): points at t = radius0
    const double* radius0 = nullptr;   // (N * Pn)
    const uint8_t* active = nullptr;   // (N * Pn)
    // outputs, every entry written: x (N * Pn, n) the limit estimate in the chart (the chart of
    // x0 for paths not active), winding (0: no loop closed), steps (tracker steps, accepted and
    // rejected), converged, accuracy (relative difference of the last two estimates, inf
    // without two), radius (last radius used)
    cx* x = nullptr;
    int64_t* winding = nullptr;
    int64_t* steps = nullptr;
    uint8_t* converged = nullptr;
    double* accuracy = nullptr;
    double* radius = nullptr;
    // optional (may be null): the principal part of the last round whose loops closed, relative
    // (see CauchySource::principal in endgame.cpp; inf where no loop closed)
    double* principal = nullptr;
};

// Runs the endgame of every active path of the batch, on up to `threads` workers with
// `lanes` (2 or 4) paths in lockstep each.
void cauchy_endgame(const Program& P, const Settings& s, const EndgameSettings& e, const EndgameBatch& b,
                    int threads, int lanes);

}  // namespace hc
