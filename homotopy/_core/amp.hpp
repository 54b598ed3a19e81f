// Adaptive precision path tracking: double, switching to double-double where needed.
//
// One path at a time (scalar), with the algorithm of track.hpp written once as a
// template over the scalar type (cx or cdd): Taylor coefficients x_1..x_3 at the
// current point (with a fresh Jacobian), a Pade (2,1) prediction, a Newton and a
// chord correction with the same LU, step control on |d1| ~ h^4, moving orthogonal
// patches; at the end Newton refinement and the quality.
//
// The precision follows the criteria of Bertini's adaptive multiprecision (AMP)
// tracking, checked at every corrector point in the precision of the moment, with
// u its unit roundoff:
//   A (linear algebra):  n u ||J^-1|| (||J|| + Psi) 10^sigma1 < 1
//   B (corrector):       u ||J^-1|| Psi 10^sigma2 <= newton_tol
//   C (endpoint):        u (||J^-1|| Psi + ||x||) 10^sigma2 <= final_tol   (||x|| = 1 here)
// A and C are Bertini's with the growth factor of the LU taken as n; B is simplified: Bertini's
// B involves the Newton iterations left, while here every step has one Newton and one chord
// correction and is accepted on the chord correction, so B asks the rounding floor of a
// correction to lie below newton_tol, the smallest correction the acceptance test relies on.
// Psi bounds the rounding error of the evaluation of H relative to u:
// Psi = max_k (D + 2 + t_k) sum_{terms of k} |c| |x^e| (D the largest degree, t_k the
// terms of row k: the monomial products, the coefficient product and the sum).  A path
// runs in double while A and B hold and switches to double-double (for good: no
// switching back) when one fails, when the double step size falls below min_step or
// its LU fails; at the end, C decides whether the refinement runs in double-double.
// With `mixed`, a path leaving double goes first to a mixed stage: the point, the Jacobian,
// its LU and the Taylor predictor in double, the residuals H of the two corrections evaluated
// in double-double (coefficients c(t) included): iterative refinement with the residual in the
// higher precision (Moler 1967), so a correction is resolved down to the rounding of its
// residual in double-double (criterion B with u of double-double).  The linear algebra in
// double must be accurate on a finer scale than criterion A's: the Taylor coefficients carry
// the solves' relative error e = n u ||J^-1|| (||J|| + Psi) (A asks e 10^sigma1 < 1), and so
// does the predicted point, while Newton from it converges quadratically only within about
// 1 / cond of the path (cond = ||J^-1|| ||J||, ||x|| = 1); hence
//   M (mixed stage):     n u ||J^-1|| (||J|| + Psi) 10^sigma1 * ||J^-1|| ||J|| < 1.
// Where M (or A) fails, a step falls below min_step or an LU fails, the path goes to
// double-double for good; an end point of the mixed stage is refined in double-double.  With
// `mixed`, a stage that gives up on a step below min_step hands over the step size of its
// last accepted step (not the one below min_step, from which the next stage would have to
// grow back).  The stage is for loops
// near a singular root (Jacobian condition 1e6, say), where the double corrector stalls at eps
// times the condition, above newton_tol, but double linear algebra is accurate: a step costs a
// double step and two double-double evaluations of H instead of a double-double step.
// ||J^-1|| is estimated during tracking by one solve with a fixed unit vector (a lower
// bound, within a small factor of the 2-norm for all but contrived right-hand sides)
// and at the end by the Frobenius norm from n solves.
//
// References: D.J. Bates, J.D. Hauenstein, A.J. Sommese, C.W. Wampler, "Adaptive
// multiprecision path tracking", SIAM J. Numer. Anal. 46(2):722-746, 2008.
#pragma once

#include <cstdint>
#include <memory>

#include "cx.hpp"
#include "program.hpp"
#include "track.hpp"

namespace hc {

struct AmpSettings {
    double sigma1 = 1.0;       // safety digits of criterion A
    double sigma2 = 1.0;       // safety digits of criteria B and C
    double final_tol = 1e-11;  // accuracy wanted at the end (criterion C)
    bool start_high = false;   // track in double-double (with `mixed`: the mixed stage) from the start
    bool mixed = false;        // between double and double-double, the mixed stage (see above)
    bool track = true;         // false: only refinement and quality at the last waypoint
    int refine_iterations = 8;
    double refine_tol_high = 1e-28;   // Newton correction at rounding level in double-double
};

// Per-path outputs.
enum { A_CODE, A_ACCEPTED, A_REJECTED, A_HIGH_STEPS, A_BITS, A_N_INTS };
enum { A_SWITCH_RE, A_SWITCH_IM, A_TAU, A_RESIDUAL, A_CONDITION, A_NEWTON, A_EVAL_ERROR, A_INVERSE_NORM,
       A_N_FLOATS };

struct AmpJob {
    const cx *a_hi = nullptr, *a_lo = nullptr;   // c(t) = a + t delta, each (n_terms), high and low parts
    const cx *d_hi = nullptr, *d_lo = nullptr;
    const cx* waypoints = nullptr;              // n_segments + 1 values of t
    int n_segments = 1;
    cx* x = nullptr;                             // in: start point; out: end point (high parts), n
    cx* x_lo = nullptr;                          // in/out: low parts (n)
    cx* x_waypoints = nullptr;                   // optional out: (n_segments + 1) n, the point (high
                                                 // parts) where each segment ends, at k + 1 for segment k
    int32_t* ints = nullptr;                     // A_N_INTS
    double* floats = nullptr;                    // A_N_FLOATS
};

// Run the jobs [0, n_jobs) on up to `threads` worker threads (results independent of the thread).
void run_amp(const Program& P, const Settings& s, const AmpSettings& a, AmpJob* jobs, int n_jobs, int threads);

// One job at a time on the calling thread, with engines allocated once (the fallback of the
// Cauchy endgame for loops that double precision cannot track, endgame.hpp).
class AmpPathRunner {
   public:
    AmpPathRunner(const Program& P, const Settings& s, const AmpSettings& a);
    ~AmpPathRunner();
    void run(const AmpJob& job);

   private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace hc
