#include "amp.hpp"

#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

#include "dd.hpp"
#include "evaluate.hpp"
#include "parallel.hpp"

namespace hc {

namespace {

constexpr int L = 4;   // Taylor coefficients 0..3 of the path

// ------------------------------------------------------------------ scalar helpers per type
inline cx from_parts(cx h, cx, cx*) { return h; }
inline cdd from_parts(cx h, cx l, cdd*) { return cdd(h, l); }
template <class C>
C make(cx h, cx l) { return from_parts(h, l, static_cast<C*>(nullptr)); }

inline double real_norm2(cx a) { return norm2(a); }
inline dd real_norm2(cdd a) { return norm2_dd(a); }
inline double reciprocal(double a) { return 1.0 / a; }
inline dd reciprocal(dd a) { return dd(1.0) / a; }
inline double real_sqrt(double a) { return std::sqrt(a); }
inline dd real_sqrt(dd a) { return sqrt(a); }
inline double approx(double a) { return a; }
inline double approx(dd a) { return a.hi; }

// the state of a path that outlives a change of precision
struct PathRun {
    int seg = 0, accepted = 0, rejected = 0, high_steps = 0;
    double tau = 0.0, h = 0.0, prev_len = 0.0;
    double h_ok = 0.0;  // the step proposed after the last accepted one
    int32_t code = TRACKING;
    int stage = 0;      // DOUBLE, MIXED or HIGH (never back)
    cx t_switch{NAN, NAN};
    cdd* x = nullptr;   // the current point (n), storage of the worker
};

enum Outcome { DONE, SWITCH, STOP };
enum Stage { DOUBLE, MIXED, HIGH };

template <class C>
class Engine {
   public:
    // mixed (double engines only): the residuals of the corrections in double-double
    Engine(const Program& P, const Settings& s, const AmpSettings& a, bool mixed = false)
        : P_(P), s_(s), a_(a), n_(P.n), T_(P.n_terms), mixed_(mixed && !high()), x_(n_), X_(n_ * L),
          S_(P.n_basis * L), mv_(P.n_basis), c0_(T_), c1_(T_), ct_(T_), H_(n_), rhs_(n_), xp_(n_), xq_(n_), d1_(n_),
          d2_(n_), v_(n_), J_(n_ * n_), inv_(n_), y_(n_), perm_(n_), probe_(n_), cd_(mixed_ ? T_ : 0),
          xd_(mixed_ ? n_ : 0), vd_(mixed_ ? n_ : 0), mvd_(mixed_ ? P.n_basis : 0), Hd_(mixed_ ? n_ : 0) {
        // a fixed unit vector for the estimate of ||J^-1|| (no special direction)
        for (int j = 0; j < n_; ++j)
            probe_[j] = cx(std::cos(2.4 * j + 0.3), std::sin(1.7 * j + 0.9)) * (1.0 / std::sqrt(double(n_)));
        psi_factor_.resize(P.m);
        for (int k = 0; k < P.m; ++k) psi_factor_[k] = P.max_degree + 2 + (P.eq_ptr[k + 1] - P.eq_ptr[k]);
    }

    // Track from r's state until the last waypoint (DONE), a needed switch of precision
    // (SWITCH: the state is that of the last accepted point) or a failure (STOP, r.code).
    Outcome track(const AmpJob& job, PathRun& r) {
        load(r);
        const cx* wp = job.waypoints;
        while (true) {
            while (r.seg < job.n_segments && wp[r.seg + 1] == wp[r.seg]) ++r.seg;
            if (r.seg >= job.n_segments) {
                r.seg = job.n_segments - 1;
                r.tau = 1.0;
                save(r);
                return DONE;
            }
            if (r.accepted + r.rejected >= s_.max_steps) {
                r.code = MAX_STEPS;
                save(r);
                return STOP;
            }
            const C t0 = C(wp[r.seg]), dt = C(wp[r.seg + 1]) - C(wp[r.seg]);
            const double len = abs(wp[r.seg + 1] - wp[r.seg]);
            if (r.tau == 0.0 && r.prev_len != len) {
                if (r.prev_len > 0.0) r.h = r.h_ok = std::min(s_.max_step, r.h * r.prev_len / len);
                r.prev_len = len;
            }
            // Taylor coefficients at the current point (fresh Jacobian, orthogonal patches)
            normalize(x_.data());
            for (int j = 0; j < n_; ++j) v_[j] = conj(x_[j]);
            coefficients(job, t0 + C(r.tau) * dt, c0_.data());
            for (int q = 0; q < T_; ++q) c1_[q] = dt * make<C>(job.d_hi[q], job.d_lo[q]);
            eval_HJ(P_, c0_.data(), x_.data(), v_.data(), mv_.data(), H_.data(), J_.data());
            if (!lu_factor()) return give_up(r, FAILED);
            taylor();
            // prediction
            // a step that would leave a sliver of the segment (below 2^-30 of the step: the rescaling
            // by the lengths of equal chords, which differ in their last bits, leaves 1e-16) takes
            // the rest: the sliver's own step would set the next step size to its ~1e-16
            const bool last = r.h >= 1.0 - r.tau || 1.0 - r.tau - r.h <= 0x1p-30 * r.h;
            const double hh = last ? 1.0 - r.tau : r.h;
            const C tn = last ? C(wp[r.seg + 1]) : t0 + C(r.tau + hh) * dt;
            predict(hh);
            normalize(xp_.data());
            for (int j = 0; j < n_; ++j) v_[j] = conj(xp_[j]);
            coefficients(job, tn, ct_.data());
            if (mixed_) coefficients_dd(job, r, hh, last);
            // correction: Newton, then a chord step with the same LU
            eval_HJ(P_, ct_.data(), xp_.data(), v_.data(), mv_.data(), H_.data(), J_.data());
            if (mixed_) residual_dd(xp_.data());
            const double psi = eval_bound(ct_.data());
            const double fro = frobenius();
            const bool ok = lu_factor();
            for (int j = 0; j < n_; ++j) d1_[j] = -H_[j];
            lu_solve(d1_.data());
            const double r1 = group_norm_max(d1_.data());
            for (int j = 0; j < n_; ++j) xq_[j] = xp_[j] + d1_[j];
            if (mixed_)
                residual_dd(xq_.data());
            else
                eval_H(P_, ct_.data(), xq_.data(), v_.data(), mv_.data(), H_.data());
            for (int j = 0; j < n_; ++j) d2_[j] = -H_[j];
            lu_solve(d2_.data());
            const double r2 = group_norm_max(d2_.data());
            // AMP criteria A and B at the corrector point
            if (!high() && ok) {
                const double inv = inverse_estimate(), u = unit_roundoff<C>();
                const double a_lhs = n_ * u * inv * (fro + psi) * std::pow(10.0, a_.sigma1);
                // mixed: criterion M (amp.hpp) for the double linear algebra; the rounding of the
                // residuals, and so criterion B's u, is that of double-double
                const bool crit_a = a_lhs < 1.0 && (!mixed_ || a_lhs * inv * fro < 1.0);
                const double ur = mixed_ ? unit_roundoff<cdd>() : u;
                const bool crit_b = ur * inv * psi * std::pow(10.0, a_.sigma2) <= s_.newton_tol;
                if (!(crit_a && crit_b)) return switch_up(r);
            }
            const bool accept = ok && std::isfinite(r1) && r1 <= s_.max_correction && std::isfinite(r2) &&
                                (r2 <= s_.contraction * r1 || r2 <= s_.newton_tol);
            if (high()) ++r.high_steps;
            const double ideal = s_.safety * std::pow(s_.target_correction / std::max(r1, 1e-300), 0.25);
            if (accept) {
                for (int j = 0; j < n_; ++j) x_[j] = xq_[j] + d2_[j];
                ++r.accepted;
                r.tau = last ? 1.0 : r.tau + hh;
                r.h = last ? std::min(r.h, hh * ideal) : hh * std::min(std::max(ideal, s_.min_shrink), s_.growth);
                r.h = std::min(r.h, s_.max_step);
                r.h_ok = r.h;
                if (r.tau >= 1.0) {
                    if (job.x_waypoints)
                        for (int j = 0; j < n_; ++j) job.x_waypoints[(r.seg + 1) * n_ + j] = hi(x_[j]);
                    ++r.seg;
                    r.tau = 0.0;
                }
            } else {
                ++r.rejected;
                const double fac = std::isfinite(r1) ? ideal : s_.shrink;
                r.h = hh * std::min(std::max(fac, s_.min_shrink), s_.shrink);
                if (r.h < s_.min_step) {
                    if (a_.mixed) r.h = r.h_ok;    // the next stage takes over with the last good step
                    if (!high()) return switch_up(r);
                    r.code = MIN_STEP_SIZE;
                    save(r);
                    return STOP;
                }
            }
        }
    }

    // Newton refinement at the last waypoint and the quality; false when criterion C asks
    // for more precision than this type has (the state is left for the caller to refine again).
    bool refine_and_report(const AmpJob& job, PathRun& r, bool may_switch) {
        load(r);
        const cx te = job.waypoints[job.n_segments];
        coefficients(job, C(te), ct_.data());
        const double u = unit_roundoff<C>();
        const double tol = high() ? a_.refine_tol_high : s_.refine_tol;
        double nstep = INFINITY, prev = INFINITY;
        for (int it = 0; it < a_.refine_iterations; ++it) {
            normalize(x_.data());
            for (int j = 0; j < n_; ++j) v_[j] = conj(x_[j]);
            eval_HJ(P_, ct_.data(), x_.data(), v_.data(), mv_.data(), H_.data(), J_.data());
            if (!lu_factor()) {
                nstep = INFINITY;
                break;
            }
            for (int j = 0; j < n_; ++j) d1_[j] = -H_[j];
            lu_solve(d1_.data());
            const double step = group_norm_max(d1_.data());
            if (!std::isfinite(step)) {
                nstep = INFINITY;
                break;
            }
            for (int j = 0; j < n_; ++j) x_[j] = x_[j] + d1_[j];
            prev = nstep;
            nstep = step;
            if (step <= tol || (it >= 1 && step > 0.25 * prev)) break;
        }
        // quality at the refined point
        normalize(x_.data());
        for (int j = 0; j < n_; ++j) v_[j] = conj(x_[j]);
        eval_HJ(P_, ct_.data(), x_.data(), v_.data(), mv_.data(), H_.data(), J_.data());
        const double psi = eval_bound(ct_.data());
        const double fro = frobenius();
        double residual = 0.0;
        for (int k = 0; k < P_.m; ++k) residual = std::max(residual, abs(H_[k]));
        const bool ok = lu_factor();
        const double ifro = ok ? inverse_frobenius() : INFINITY;
        const double err = u * psi;
        // criterion C: the accuracy this precision can give at this root
        if (may_switch && !high() && !((ifro * err + u) * std::pow(10.0, a_.sigma2) <= a_.final_tol)) return false;
        save(r);
        double* f = job.floats;
        f[A_RESIDUAL] = std::isfinite(residual) ? residual : INFINITY;
        const double cond = fro * ifro;
        f[A_CONDITION] = std::isfinite(cond) ? cond : INFINITY;
        f[A_NEWTON] = a_.refine_iterations > 0 ? nstep : 0.0;
        f[A_EVAL_ERROR] = std::isfinite(err) ? err : INFINITY;
        f[A_INVERSE_NORM] = std::isfinite(ifro) ? ifro : INFINITY;
        return true;
    }

   private:
    const Program& P_;
    const Settings& s_;
    const AmpSettings& a_;
    const int n_, T_;
    const bool mixed_;
    std::vector<C> x_, X_, S_, mv_, c0_, c1_, ct_, H_, rhs_, xp_, xq_, d1_, d2_, v_, J_, inv_, y_;
    std::vector<int> perm_;
    std::vector<cx> probe_;
    std::vector<double> psi_factor_;
    std::vector<cdd> cd_, xd_, vd_, mvd_, Hd_;   // the mixed stage's coefficients, point, patch, monomials, H

    // the coefficients at the step's end point t in double-double (cd_), t computed as the
    // double-double engine computes it
    void coefficients_dd(const AmpJob& job, const PathRun& r, double hh, bool last) {
        const cx* wp = job.waypoints;
        const cdd t0(wp[r.seg]), t1(wp[r.seg + 1]);
        const cdd t = last ? t1 : t0 + cdd(r.tau + hh) * (t1 - t0);
        for (int q = 0; q < T_; ++q) cd_[q] = cdd(job.a_hi[q], job.a_lo[q]) + t * cdd(job.d_hi[q], job.d_lo[q]);
    }

    // H at the point x (its patch v_ = conj(x)) evaluated in double-double, rounded into H_
    void residual_dd(const C* x) {
        for (int j = 0; j < n_; ++j) {
            xd_[j] = cdd(hi(x[j]), lo(x[j]));
            vd_[j] = cdd(hi(v_[j]), lo(v_[j]));
        }
        eval_H(P_, cd_.data(), xd_.data(), vd_.data(), mvd_.data(), Hd_.data());
        for (int j = 0; j < n_; ++j) H_[j] = hi(Hd_[j]);
    }

    static constexpr bool high() { return sizeof(C) > sizeof(cx); }

    void load(const PathRun& r) {
        for (int j = 0; j < n_; ++j) x_[j] = make<C>(hi(r.x[j]), lo(r.x[j]));
    }
    void save(PathRun& r) const {
        for (int j = 0; j < n_; ++j) r.x[j] = cdd(hi(x_[j]), lo(x_[j]));
    }
    Outcome switch_up(PathRun& r) {
        save(r);
        return SWITCH;
    }
    Outcome give_up(PathRun& r, int32_t code) {
        if (!high()) return switch_up(r);
        r.code = code;
        save(r);
        return STOP;
    }

    void coefficients(const AmpJob& job, C t, C* c) const {
        for (int q = 0; q < T_; ++q) c[q] = make<C>(job.a_hi[q], job.a_lo[q]) + t * make<C>(job.d_hi[q], job.d_lo[q]);
    }

    void normalize(C* x) const {
        for (int g = 0; g < P_.n_groups; ++g) {
            auto s = real_norm2(x[P_.group_idx[P_.group_ptr[g]]]);
            for (int p = P_.group_ptr[g] + 1; p < P_.group_ptr[g + 1]; ++p) s = s + real_norm2(x[P_.group_idx[p]]);
            if (!(approx(s) > 0.0) || !std::isfinite(approx(s))) continue;
            const auto r = reciprocal(real_sqrt(s));
            for (int p = P_.group_ptr[g]; p < P_.group_ptr[g + 1]; ++p) x[P_.group_idx[p]] = r * x[P_.group_idx[p]];
        }
    }

    double group_norm_max(const C* d) const {
        double worst = 0.0;
        for (int g = 0; g < P_.n_groups; ++g) {
            double s = 0.0;
            for (int p = P_.group_ptr[g]; p < P_.group_ptr[g + 1]; ++p) s += norm2(d[P_.group_idx[p]]);
            if (!(s <= worst)) worst = s;   // propagates NaN
        }
        return std::sqrt(worst);
    }

    // Psi: the bound on the evaluation error of the polynomial rows of H, relative to u
    double eval_bound(const C* c) const {
        double worst = 0.0;
        for (int k = 0; k < P_.m; ++k) {
            double s = 0.0;
            for (int t = P_.eq_ptr[k]; t < P_.eq_ptr[k + 1]; ++t) s += abs(c[t]) * abs(mv_[P_.term_mono[t]]);
            worst = std::max(worst, psi_factor_[k] * s);
        }
        return worst;
    }

    double frobenius() const {
        double f = 0.0;
        for (int k = 0; k < n_ * n_; ++k) f += norm2(J_[k]);
        return std::sqrt(f);
    }

    // LU of J_ with partial pivoting in place; false for a zero or non-finite pivot
    bool lu_factor() {
        const int n = n_;
        bool ok = true;
        for (int i = 0; i < n; ++i) perm_[i] = i;
        for (int k = 0; k < n; ++k) {
            int p = k;
            double best = norm2(J_[k * n + k]);
            for (int i = k + 1; i < n; ++i) {
                const double v = norm2(J_[i * n + k]);
                if (v > best) {
                    best = v;
                    p = i;
                }
            }
            if (!(best > 0.0) || !std::isfinite(best)) ok = false;
            if (p != k) {
                std::swap(perm_[k], perm_[p]);
                for (int j = 0; j < n; ++j) std::swap(J_[k * n + j], J_[p * n + j]);
            }
            inv_[k] = inverse(J_[k * n + k]);
            for (int i = k + 1; i < n; ++i) {
                const C li = J_[i * n + k] * inv_[k];
                J_[i * n + k] = li;
                for (int j = k + 1; j < n; ++j) J_[i * n + j] -= li * J_[k * n + j];
            }
        }
        return ok;
    }

    void lu_solve(C* b) {
        const int n = n_;
        for (int i = 0; i < n; ++i) y_[i] = b[perm_[i]];
        for (int i = 1; i < n; ++i)
            for (int j = 0; j < i; ++j) y_[i] -= J_[i * n + j] * y_[j];
        for (int i = n - 1; i >= 0; --i) {
            for (int j = i + 1; j < n; ++j) y_[i] -= J_[i * n + j] * y_[j];
            y_[i] = y_[i] * inv_[i];
        }
        for (int i = 0; i < n; ++i) b[i] = y_[i];
    }

    double inverse_estimate() {
        for (int j = 0; j < n_; ++j) rhs_[j] = C(probe_[j]);
        lu_solve(rhs_.data());
        double s = 0.0;
        for (int j = 0; j < n_; ++j) s += norm2(rhs_[j]);
        return std::sqrt(s);
    }

    double inverse_frobenius() {
        double s = 0.0;
        for (int j = 0; j < n_; ++j) {
            for (int i = 0; i < n_; ++i) rhs_[i] = C(i == j ? 1.0 : 0.0);
            lu_solve(rhs_.data());
            for (int i = 0; i < n_; ++i) s += norm2(rhs_[i]);
        }
        return std::sqrt(s);
    }

    // Taylor coefficients X[j * L + k] of the path at x_ (with the LU of J at x_)
    void taylor() {
        monomials(P_, x_.data(), mv_.data());
        for (int i = 0; i < P_.n_basis; ++i) {
            S_[i * L] = mv_[i];
            S_[i * L + 1] = C();
        }
        for (int j = 0; j < n_; ++j) X_[j * L] = x_[j];
        for (int k = 1; k < L; ++k) {
            if (k > 1) series_order(P_, S_.data(), X_.data(), L, k, false);
            series_rhs(P_, c0_.data(), c1_.data(), S_.data(), L, k, rhs_.data());
            for (int j = 0; j < n_; ++j) rhs_[j] = -rhs_[j];
            lu_solve(rhs_.data());
            for (int j = 0; j < n_; ++j) X_[j * L + k] = rhs_[j];
            if (k + 1 < L) series_order(P_, S_.data(), X_.data(), L, k, true);
        }
    }

    // Pade (2,1), or Taylor 3 where |2 h x_3| >= |x_2| (a pole near) or the predictor asks
    void predict(double h) {
        const C hs(h);
        for (int j = 0; j < n_; ++j) {
            const C* c = &X_[j * L];
            const bool pade = s_.predictor == PADE21 && 4.0 * h * h * norm2(c[3]) < norm2(c[2]);
            if (pade)
                xp_[j] = c[0] + hs * c[1] + (hs * hs) * (c[2] * c[2]) / (c[2] - hs * c[3]);
            else if (s_.predictor == TAYLOR2)
                xp_[j] = c[0] + hs * (c[1] + hs * c[2]);
            else if (s_.predictor == TAYLOR1)
                xp_[j] = c[0] + hs * c[1];
            else
                xp_[j] = c[0] + hs * (c[1] + hs * (c[2] + hs * c[3]));
        }
    }
};

void write_state(const AmpJob& job, const PathRun& r, const Program& P) {
    for (int j = 0; j < P.n; ++j) {
        job.x[j] = hi(r.x[j]);
        job.x_lo[j] = lo(r.x[j]);
    }
    int32_t* I = job.ints;
    I[A_CODE] = r.code;
    I[A_ACCEPTED] = r.accepted;
    I[A_REJECTED] = r.rejected;
    I[A_HIGH_STEPS] = r.high_steps;
    I[A_BITS] = r.stage == HIGH ? 106 : 53;
    job.floats[A_SWITCH_RE] = r.t_switch.re;
    job.floats[A_SWITCH_IM] = r.t_switch.im;
    job.floats[A_TAU] = r.tau;
}

}  // namespace

// A path's engines, each allocated once: double, the mixed stage (AmpSettings::mixed), double-double.
struct AmpPathRunner::Impl {
    const Program& P;
    const Settings s;
    const AmpSettings a;
    Engine<cx> lo, mid;
    Engine<cdd> hi;
    std::vector<cdd> x;
    Impl(const Program& P0, const Settings& s0, const AmpSettings& a0)
        : P(P0), s(s0), a(a0), lo(P0, s, a), mid(P0, s, a, a.mixed), hi(P0, s, a), x(P0.n) {}

    // One path's life: double while the criteria allow; then, with a.mixed, double with the
    // residuals in double-double while criterion M holds; then double-double.
    void run(const AmpJob& job) {
        PathRun r;
        r.x = x.data();
        r.h = r.h_ok = s.initial_step;
        bool finite = true;
        for (int j = 0; j < P.n; ++j) {
            r.x[j] = cdd(job.x[j], job.x_lo[j]);
            finite = finite && is_finite(job.x[j]) && is_finite(job.x_lo[j]);
        }
        double* f = job.floats;
        std::fill(f, f + A_N_FLOATS, INFINITY);
        auto raise = [&](int stage, cx t) {   // t_switch: where the path left double
            if (r.stage == DOUBLE) r.t_switch = t;
            r.stage = std::max(r.stage, stage);
        };
        const int up = a.mixed ? MIXED : HIGH;   // the stage after double
        const cx* wp = job.waypoints;
        if (!finite) {
            r.code = FAILED;
        } else {
            if (a.start_high) raise(up, wp[0]);
            if (a.track) {
                auto here = [&] { return wp[r.seg] + r.tau * (wp[std::min(r.seg + 1, job.n_segments)] - wp[r.seg]); };
                Outcome o = r.stage == DOUBLE ? lo.track(job, r) : SWITCH;
                if (o == SWITCH && r.stage <= MIXED && a.mixed) {
                    raise(MIXED, here());
                    o = mid.track(job, r);
                }
                if (o == SWITCH) {
                    raise(HIGH, here());
                    o = hi.track(job, r);
                }
                if (o == DONE) r.code = REACHED;
            } else {
                r.code = REACHED;
                r.seg = job.n_segments - 1;
                r.tau = 1.0;
            }
            // the mixed stage's point is a double: refined in double-double
            if (r.code == REACHED && a.refine_iterations >= 0) {
                if (r.stage != DOUBLE || !lo.refine_and_report(job, r, true)) {
                    raise(HIGH, wp[job.n_segments]);
                    hi.refine_and_report(job, r, false);
                }
            }
        }
        write_state(job, r, P);
    }
};

AmpPathRunner::AmpPathRunner(const Program& P, const Settings& s, const AmpSettings& a)
    : impl_(std::make_unique<Impl>(P, s, a)) {}

AmpPathRunner::~AmpPathRunner() = default;

void AmpPathRunner::run(const AmpJob& job) { impl_->run(job); }

void run_amp(const Program& P, const Settings& s, const AmpSettings& a, AmpJob* jobs, int n_jobs, int threads) {
    const int workers = std::max(1, std::min(threads, n_jobs));
    std::vector<std::unique_ptr<AmpPathRunner>> runners(workers);   // per worker, made at its first job
    parallel_for(n_jobs, workers, [&](int k, int w) {
        if (!runners[w]) runners[w] = std::make_unique<AmpPathRunner>(P, s, a);
        runners[w]->run(jobs[k]);
    });
}

}  // namespace hc
