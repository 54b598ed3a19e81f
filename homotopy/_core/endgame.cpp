#include "endgame.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <vector>

#include "amp.hpp"
#include "parallel.hpp"

namespace hc {

namespace {

constexpr double kTwoPi = 6.283185307179586;   // 2 pi, rounded as numpy's 2 * np.pi

// a / b by Smith's algorithm (scaled by the larger part of b: no overflow for tiny or huge
// patch values; also numpy's complex division); b = 0 gives infinities or NaNs.  The chart
// keeps this rounding: a product by hc::inverse instead moves the samples by an ulp, which
// turns one borderline path of eco8 (two seeds) and of ku10 (one seed) from failed to at
// infinity in studies/engine_benchmarks.
cx quotient(cx a, cx b) {
    const double br = std::fabs(b.re), bi = std::fabs(b.im);
    if (br >= bi) {
        if (br == 0.0) return {a.re / br, a.im / br};
        const double rat = b.im / b.re, scl = 1.0 / (b.re + b.im * rat);
        return {(a.re + a.im * rat) * scl, (a.im - a.re * rat) * scl};
    }
    const double rat = b.re / b.im, scl = 1.0 / (b.im + b.re * rat);
    return {(a.re * rat + a.im) * scl, (a.im * rat - a.re) * scl};
}

// Every group of x scaled so that its patch value sum_j A[g * n + j] x_j (summed in the
// order of the group's variables) is 1.
void to_chart(const Program& P, const cx* A, cx* x) {
    for (int g = 0; g < P.n_groups; ++g) {
        cx s;
        for (int p = P.group_ptr[g]; p < P.group_ptr[g + 1]; ++p) {
            const int j = P.group_idx[p];
            s = s + x[j] * A[g * P.n + j];
        }
        for (int p = P.group_ptr[g]; p < P.group_ptr[g + 1]; ++p) x[P.group_idx[p]] = quotient(x[P.group_idx[p]], s);
    }
}

double norm(const cx* x, int n) {
    double s = 0.0;
    for (int j = 0; j < n; ++j) s += norm2(x[j]);
    return std::sqrt(s);
}

// ||a - b|| / (1 + ||b||)
double rel(const cx* a, const cx* b, int n) {
    double s = 0.0;
    for (int j = 0; j < n; ++j) s += norm2(a[j] - b[j]);
    return std::sqrt(s) / (1.0 + norm(b, n));
}

// x with its non-finite coordinates replaced by 0 (a start the tracker can take)
void finite_copy(const cx* x, cx* out, int n) {
    for (int j = 0; j < n; ++j) out[j] = is_finite(x[j]) ? x[j] : cx();
}

// The state of one path between its jobs.
struct Slot {
    size_t k = 0;           // the path (instance * Pn + p)
    bool moving = false;    // the job in flight: a move inward (else a loop)
    int round = 0, loops = 0;
    bool ok = true, closed = false, live = true, has_prev = false;
    double r = 0.0, spread = 0.0;
    Job job;
    PathState state;
    // n each: the job's point, the round's start, the sum of samples, the last sample, the
    // current estimate; (K + 1) n: the loop's samples; K + 1: the loop's waypoints
    cx *x = nullptr, *start = nullptr, *total = nullptr, *pos = nullptr, *est = nullptr, *xw = nullptr,
       *wp = nullptr;
    cx* all = nullptr;      // max_winding K n: the round's samples, loop after loop
};

// Hands out each path's loops and moves as the outcomes of the previous ones arrive.
class CauchySource final : public JobSource {
   public:
    CauchySource(const Program& P, const Settings& st, const EndgameSettings& e, const EndgameBatch& b,
                 const std::vector<size_t>& todo, std::atomic<size_t>& counter, int n_slots)
        : P_(P), st_(st), e_(e), b_(b), todo_(todo), counter_(counter), n_(P.n), K_(e.samples), slots_(n_slots),
          mem_(static_cast<size_t>(n_slots) * ((5 + K_ + 1 + static_cast<size_t>(e.max_winding) * K_) * n_ + K_ + 1)),
          circle_(K_ + 1), ready_(n_slots),
          free_(n_slots), newest_(n_), coef_(n_), zeros_(e.adaptive ? P.n_terms : 0), lo_(e.adaptive ? P.n : 0) {
        cx* m = mem_.data();
        for (int i = 0; i < n_slots; ++i) {
            Slot& s = slots_[i];
            for (cx** p : {&s.x, &s.start, &s.total, &s.pos, &s.est}) {
                *p = m;
                m += n_;
            }
            s.xw = m;
            m += (K_ + 1) * n_;
            s.wp = m;
            m += K_ + 1;
            s.all = m;
            m += static_cast<size_t>(e.max_winding) * K_ * n_;
            free_[i] = n_slots - 1 - i;
        }
        n_free_ = n_slots;
        for (int k = 0; k <= K_; ++k) {
            const double th = kTwoPi * k / K_;
            circle_[k] = cx(std::cos(th), std::sin(th));
        }
    }

    Job* next() override {
        while (n_ready_ == 0 && n_free_ > 0 && !drained_) {
            const size_t i = counter_.fetch_add(1);
            if (i >= todo_.size()) {
                drained_ = true;
                break;
            }
            const int sl = free_[--n_free_];
            begin(sl, todo_[i]);
        }
        if (n_ready_ == 0) return nullptr;
        const int sl = ready_[head_];
        head_ = (head_ + 1) % static_cast<int>(ready_.size());
        --n_ready_;
        return &slots_[sl].job;
    }

    void finished(Job* j) override {
        for (int sl = 0; sl < static_cast<int>(slots_.size()); ++sl)
            if (&slots_[sl].job == j) return slots_[sl].moving ? move_done(sl) : loop_done(sl);
    }

    bool more_may_follow() const override { return true; }

   private:
    const Program& P_;
    const Settings& st_;
    const EndgameSettings& e_;
    const EndgameBatch& b_;
    const std::vector<size_t>& todo_;
    std::atomic<size_t>& counter_;
    const int n_, K_;
    std::vector<Slot> slots_;
    std::vector<cx> mem_, circle_;
    std::vector<int> ready_, free_;   // a ring of slots with a job to run; a stack of free slots
    std::vector<cx> newest_, coef_;   // the round's estimate; a Laurent coefficient (principal)
    int head_ = 0, n_ready_ = 0, n_free_ = 0;
    bool drained_ = false;
    // the adaptive fallback: its engines (made at the first failure), zero low parts of the
    // coefficients, the low parts of the point, the job's outputs
    std::unique_ptr<AmpPathRunner> amp_;
    std::vector<cx> zeros_, lo_;
    int32_t ints_[A_N_INTS] = {};
    double floats_[A_N_FLOATS] = {};

    // x (n) tracked along `n_segments` segments of wp by the AMP tracker in double-double, in
    // place, from low parts 0 (the point is a double: a sample or a move's start)
    bool amp_track(Slot& s, const cx* wp, int n_segments, cx* x, cx* x_waypoints = nullptr) {
        if (!amp_) {
            AmpSettings a;
            a.start_high = true;          // double precision has just failed here
            a.mixed = true;               // residuals in double-double first (amp.hpp)
            a.refine_iterations = -1;     // no refinement: a loop's samples are points on the path
            amp_ = std::make_unique<AmpPathRunner>(P_, st_, a);
        }
        std::fill(lo_.begin(), lo_.end(), cx());
        const size_t i = s.k / b_.n_paths;
        AmpJob j;
        j.a_hi = b_.a + b_.a_stride * i;
        j.a_lo = zeros_.data();
        j.d_hi = b_.delta + b_.delta_stride * i;
        j.d_lo = zeros_.data();
        j.waypoints = wp;
        j.n_segments = n_segments;
        j.x = x;
        j.x_lo = lo_.data();
        j.x_waypoints = x_waypoints;
        j.ints = ints_;
        j.floats = floats_;
        amp_->run(j);
        b_.steps[s.k] += ints_[A_ACCEPTED] + ints_[A_REJECTED];
        return ints_[A_CODE] == REACHED;
    }

    // the loop of slot s again, from its start s.pos, every sample kept (in s.xw, as the lane
    // tracker keeps them)
    bool amp_loop(Slot& s) {
        finite_copy(s.pos, s.x, n_);
        std::copy(s.x, s.x + n_, s.xw);
        return amp_track(s, s.wp, K_, s.x, s.xw);
    }

    const cx* patches(const Slot& s) const { return b_.patches + b_.patch_stride * (s.k / b_.n_paths); }

    void push(int sl) {
        ready_[(head_ + n_ready_) % static_cast<int>(ready_.size())] = sl;
        ++n_ready_;
    }

    void set_job(Slot& s, int n_segments, bool keep) {
        const size_t i = s.k / b_.n_paths;
        Job& j = s.job;
        j = Job{};
        j.a = b_.a + b_.a_stride * i;
        j.delta = b_.delta + b_.delta_stride * i;
        j.waypoints = s.wp;
        j.n_segments = n_segments;
        j.x = s.x;
        j.x_waypoints = keep ? s.xw : nullptr;
        j.state = &s.state;
        s.state = PathState{};
    }

    void begin(int sl, size_t k) {
        Slot& s = slots_[sl];
        s.k = k;
        s.round = 0;
        s.live = true;
        s.has_prev = false;
        s.r = b_.radius0[k];
        // the estimate so far and the current point (at t = r): the chart of x0, which
        // cauchy_endgame has written to the output
        std::copy(b_.x + k * n_, b_.x + (k + 1) * n_, s.est);
        std::copy(s.est, s.est + n_, s.pos);
        b_.radius[k] = s.r;
        start_round(sl);
    }

    void start_round(int sl) {
        Slot& s = slots_[sl];
        if (!s.live || s.round >= e_.max_rounds) return complete(sl);
        std::copy(s.pos, s.pos + n_, s.start);
        std::fill(s.total, s.total + n_, cx());
        s.loops = 0;
        s.closed = false;
        s.ok = true;
        s.spread = 0.0;
        for (int k = 0; k <= K_; ++k) s.wp[k] = s.r * circle_[k];
        next_loop(sl);
    }

    void next_loop(int sl) {
        Slot& s = slots_[sl];
        if (!s.ok || s.closed || s.loops >= e_.max_winding) return end_round(sl);
        finite_copy(s.pos, s.x, n_);
        s.moving = false;
        set_job(s, K_, true);
        push(sl);
    }

    void loop_done(int sl) {
        Slot& s = slots_[sl];
        b_.steps[s.k] += s.state.accepted + s.state.rejected;
        if (s.state.code != REACHED && !(e_.adaptive && amp_loop(s))) {
            s.ok = false;
            return end_round(sl);
        }
        const double scale = 1.0 + norm(s.start, n_);
        double dist = 0.0;
        for (int k = 1; k <= K_; ++k) {
            cx* w = s.xw + k * n_;
            to_chart(P_, patches(s), w);
            for (int j = 0; j < n_; ++j) s.total[j] += w[j];
            std::copy(w, w + n_, s.all + (static_cast<size_t>(s.loops) * K_ + (k - 1)) * n_);   // loops < max_winding
            double d = 0.0;
            for (int j = 0; j < n_; ++j) d += norm2(w[j] - s.start[j]);
            d = std::sqrt(d) / scale;
            if (!std::isnan(dist) && !(d <= dist)) dist = d;     // a NaN sticks, as in numpy's max
        }
        std::copy(s.xw + K_ * n_, s.xw + (K_ + 1) * n_, s.pos);
        if (!std::isnan(s.spread) && !(dist <= s.spread)) s.spread = dist;
        ++s.loops;
        const double back = rel(s.pos, s.start, n_);
        s.closed = back < 1e-7 || back < 1e-3 * s.spread;
        next_loop(sl);
    }

    void end_round(int sl) {
        Slot& s = slots_[sl];
        const size_t k = s.k;
        const bool ce = s.closed && s.ok;
        if (ce) {
            const double w = 1.0 / std::max(s.loops * K_, 1);
            for (int j = 0; j < n_; ++j) newest_[j] = w * s.total[j];
            b_.winding[k] = s.loops;
            if (b_.principal) b_.principal[k] = principal(s);
            if (s.has_prev) {
                const double acc = rel(newest_.data(), s.est, n_);
                b_.accuracy[k] = acc;
                if (acc < e_.tol) b_.converged[k] = 1;
            }
            std::copy(newest_.begin(), newest_.end(), s.est);
            std::copy(s.est, s.est + n_, b_.x + k * n_);
        }
        b_.radius[k] = s.r;
        s.has_prev = true;
        s.live = ce && !b_.converged[k];
        if (!s.live || s.round == e_.max_rounds - 1) return complete(sl);
        // move inward along the real axis, from the round's start
        finite_copy(s.start, s.x, n_);
        s.wp[0] = cx(s.r);
        s.wp[1] = cx(s.r * e_.ratio);
        s.moving = true;
        set_job(s, 1, false);
        push(sl);
    }

    void move_done(int sl) {
        Slot& s = slots_[sl];
        b_.steps[s.k] += s.state.accepted + s.state.rejected;
        s.live = s.state.code == REACHED;
        if (!s.live && e_.adaptive) {
            finite_copy(s.start, s.x, n_);
            s.live = amp_track(s, s.wp, 1, s.x);
        }
        if (s.live) {
            std::copy(s.x, s.x + n_, s.pos);
            to_chart(P_, patches(s), s.pos);
        }
        s.r *= e_.ratio;
        ++s.round;
        start_round(sl);
    }

    void complete(int sl) { free_[n_free_++] = sl; }

    // The principal part of the round's c K samples as a Laurent series in s = t^(1/c) on the
    // circle |s| = r^(1/c): max over m = 1, 2 of ||(1 / (c K)) sum_j x_j e^(2 pi i m j / (c K))||
    // (the coefficient of s^-m times r^(-m/c), by the trapezoid rule; sample j at angle
    // 2 pi j / (c K) in s), relative to 1 + ||estimate|| (newest_).  The limit of a cycle is
    // analytic in s, so this is its samples' error; loops that enclose other branch points
    // (a cluster of roots) give the mean of the cluster and a principal part above that.
    // (The sums over the samples run per coordinate in the samples' order, each twiddle
    // factor computed once.)
    double principal(const Slot& s) {
        const int M = s.loops * K_;
        double best = 0.0;
        for (int m = 1; m <= 2; ++m) {
            std::fill(coef_.begin(), coef_.end(), cx());
            for (int q = 0; q < M; ++q) {
                const double th = kTwoPi * m * static_cast<double>(q + 1) / M;
                const cx w(std::cos(th), std::sin(th));
                const cx* xq = s.all + static_cast<size_t>(q) * n_;
                for (int j = 0; j < n_; ++j) coef_[j] = coef_[j] + xq[j] * w;
            }
            double sq = 0.0;
            for (int j = 0; j < n_; ++j) sq += norm2(coef_[j]);
            best = std::max(best, std::sqrt(sq) / M);
        }
        return best / (1.0 + norm(newest_.data(), n_));
    }
};

}  // namespace

void cauchy_endgame(const Program& P, const Settings& s, const EndgameSettings& e, const EndgameBatch& b,
                    int threads, int lanes) {
    const size_t total = b.n_instances * b.n_paths, n = P.n;
    std::vector<size_t> todo;
    for (size_t k = 0; k < total; ++k) {
        b.winding[k] = 0;
        b.steps[k] = 0;
        b.converged[k] = 0;
        b.accuracy[k] = std::numeric_limits<double>::infinity();
        b.radius[k] = b.radius0[k];
        if (b.principal) b.principal[k] = std::numeric_limits<double>::infinity();
        // the chart of the given point: the estimate of a path before its first round
        std::copy(b.x0 + k * n, b.x0 + (k + 1) * n, b.x + k * n);
        to_chart(P, b.patches + b.patch_stride * (k / b.n_paths), b.x + k * n);
        if (b.active[k]) todo.push_back(k);
    }
    if (todo.empty() || e.max_rounds < 1 || e.samples < 1) return;
    // a worker per `lanes` paths at most: each endgame is tens of tracker calls, so a second
    // thread pays off as soon as the first one's lanes are full
    const int n_todo = static_cast<int>(todo.size());
    const int workers = std::max(1, std::min(threads, (n_todo + lanes - 1) / lanes));
    std::atomic<size_t> counter{0};
    Pool::run(workers, [&](int) {
        CauchySource src(P, s, e, b, todo, counter, lanes);
        run_jobs(P, s, src, lanes);
    });
}

}  // namespace hc
