// The life of a path: predictor, corrector, step control, refinement, quality.
//
// One step from (x, tau) with the LU of the Jacobian J at the previous
// predicted point:
//   1. Taylor coefficients x_1, x_2, x_3 of the path at x (one pair of
//      triangular solves each, with that LU);
//   2. a Pade (2,1) prediction to tau + h (Taylor 3 where x_2 ~ 0 or a pole
//      is nearer than 2h), rescaled to unit norm per group; the patch rows of
//      the step are the conjugates of the predicted point (moving orthogonal
//      patches);
//   3. H and J at the prediction, one LU; Newton correction d1 = -J^-1 H and
//      a chord correction d2 = -J^-1 H(x + d1) with the same LU;
//   4. accept when |d1| <= max_correction and |d2| <= contraction |d1|
//      (or |d2| <= newton_tol); the step size follows the predictor error
//      |d1| ~ h^4 towards target_correction.
// Norms are the largest 2-norm over the groups of a unit-norm point.
//
// At the end of a path: optional Newton iterations with a fresh Jacobian each, until the
// correction is at rounding level (refine_tol) or stops contracting quadratically (it
// shrinks by less than 1 / refine_contraction, 4x by default: the rounding floor, or a
// multiple root), then the quality: residual max |H_k| (polynomial rows) and the Frobenius
// condition number ||J||_F ||J^-1||_F at the unit-norm point with orthogonal
// patch rows.
//
// Paths run LANES at a time in lockstep (lanes.hpp); each lane has its own
// step size, pivots and phase and takes the next job when its path ends, so
// the result of a path does not depend on which lane, thread or batch ran it.
// A path's refinement and its quality report wait until LANES of them are due
// and are made together, apart from the tracking lanes: these do not carry the
// Newton steps nor the inverse's n solves, and the refinement not their Taylor
// coefficients and chord steps.
#pragma once

#include <cstdint>

#include "cx.hpp"
#include "program.hpp"

namespace hc {

enum Code : int32_t { TRACKING = 0, REACHED = 1, MIN_STEP_SIZE = 2, MAX_STEPS = 3, FAILED = 4 };
enum Predictor : int32_t { PADE21 = 0, TAYLOR3 = 1, TAYLOR2 = 2, TAYLOR1 = 3 };

struct Settings {
    double initial_step = 0.1;
    double max_step = 1.0;
    double min_step = 1e-12;
    int max_steps = 2000;
    double target_correction = 3e-3;
    double max_correction = 5e-2;
    double contraction = 0.1;
    double newton_tol = 1e-11;
    double growth = 3.0;
    double shrink = 0.5;
    double min_shrink = 0.3;
    double safety = 0.9;
    int32_t predictor = PADE21;
    double refine_tol = 1e-13;
    double refine_contraction = 0.25;   // refinement ends when a correction exceeds this x the last
};

struct PathState {
    int32_t code = TRACKING;
    int32_t segment = 0;
    int32_t accepted = 0;
    int32_t rejected = 0;
    double tau = 0.0;
    double step = 0.0;
    cx t;
};

// One path: its coefficients, segments and outputs.
struct Job {
    const cx* a = nullptr;          // coefficients c(t) = a + t delta (n_terms)
    const cx* delta = nullptr;      // null: zero
    const cx* quality = nullptr;    // coefficients for the quality report (null: c(t_end))
    const cx* waypoints = nullptr;  // n_segments + 1 values of t
    int n_segments = 1;
    bool track = true;              // false: only refinement and quality at t_end
    int refine_iterations = -1;     // -1: neither; 0: quality only; k > 0: up to k Newton steps, then quality
    cx* x = nullptr;                // in: start point (n); out: last point, unit norm per group
    cx* x_waypoints = nullptr;      // out, optional: the point at every waypoint ((n_segments + 1) * n)
    PathState* state = nullptr;
    double* residual = nullptr;
    double* condition = nullptr;
    double* newton_step = nullptr;
};

// Hands out jobs to the workers; returns nullptr when there are none left (or, for a source
// whose jobs follow from the outcomes of others, none for now: see `more_may_follow`).
struct JobSource {
    virtual Job* next() = 0;
    // Called on the worker's thread when a job has ended (its outputs written, its lane free),
    // before that lane asks for another: a source may hand out the job's sequel from here on.
    virtual void finished(Job*) {}
    // false (default): a nullptr from next() ends the handing out; true: the engine asks again
    // after every iteration while some lane is busy (it stops when all are idle and none comes).
    virtual bool more_may_follow() const { return false; }
    virtual ~JobSource() = default;
};

// Run every job of the source on this thread, `lanes` (2 or 4) paths in lockstep.
void run_jobs(const Program& P, const Settings& s, JobSource& jobs, int lanes = 4);

// Rescale every group of x to unit 2-norm.
void normalize_groups(const Program& P, cx* x);

// Rounding-safe projective distance: max over groups of min_phi |y_g / |y_g| - e^{i phi} x_g / |x_g||.
double projective_distance(const Program& P, const cx* x, const cx* y);

}  // namespace hc
