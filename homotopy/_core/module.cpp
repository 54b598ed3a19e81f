// Python bindings of the tracking core (nanobind).  The only door is
// homotopy/tracker.py: it converts options, checks dtypes and shapes and
// hands over C-contiguous arrays; everything here runs without the GIL.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/complex.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <complex>
#include <cstdint>
#include <cstring>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "basis.hpp"
#include "certify.hpp"
#include "endgame.hpp"
#include "evaluate.hpp"
#include "fivepoint.hpp"
#include "parallel.hpp"
#include "program.hpp"
#include "start.hpp"
#include "track.hpp"

namespace nb = nanobind;
using namespace nb::literals;
using hc::cx;

namespace hc {
void register_amp(nb::module_& m);   // amp_module.cpp: adaptive precision and double-double
}

namespace {

using cplx = std::complex<double>;
template <class T>
using In = nb::ndarray<const T, nb::c_contig, nb::device::cpu>;
template <class T>
using Out = nb::ndarray<nb::numpy, T>;
template <class T>
using Buf = nb::ndarray<T, nb::c_contig, nb::device::cpu>;

static_assert(sizeof(cx) == sizeof(cplx), "cx must have the layout of std::complex<double>");

template <class T>
Out<T> new_array(std::vector<size_t> shape, T fill = T()) {
    size_t size = 1;
    for (size_t s : shape) size *= s;
    T* data = new T[size > 0 ? size : 1];
    std::fill(data, data + (size > 0 ? size : 1), fill);
    nb::capsule owner(data, [](void* p) noexcept { delete[] static_cast<T*>(p); });
    return Out<T>(data, shape.size(), shape.data(), owner);
}

const cx* cptr(const In<cplx>& a) { return reinterpret_cast<const cx*>(a.data()); }
cx* cptr(Out<cplx>& a) { return reinterpret_cast<cx*>(a.data()); }

void require(bool ok, const std::string& what) {
    if (!ok) throw nb::value_error(what.c_str());
}

// Coefficient arrays of shape (N or 1, n_terms): row of instance i.
struct Coefs {
    const cx* data = nullptr;
    size_t stride = 0;   // 0: shared by all instances
    const cx* row(size_t i) const { return data + stride * i; }
};

Coefs coefs(const In<cplx>& a, size_t N, const hc::Program& P, const char* name) {
    require(a.ndim() == 2 && a.shape(1) == static_cast<size_t>(P.n_terms),
            std::string(name) + " must have shape (N, n_terms)");
    require(a.shape(0) == N || a.shape(0) == 1, std::string(name) + ": first axis must be N or 1");
    return {cptr(a), a.shape(0) == 1 ? 0 : static_cast<size_t>(P.n_terms)};
}

// Coefficients for the quality report, when given (qarr keeps the array alive).
Coefs optional_coefs(const nb::object& quality, In<cplx>& qarr, size_t N, const hc::Program& P) {
    if (quality.is_none()) return Coefs{};
    qarr = nb::cast<In<cplx>>(quality);
    return coefs(qarr, N, P, "quality");
}

void check_points(const In<cplx>& x, const hc::Program& P, const char* name) {
    require(x.ndim() == 3 && x.shape(2) == static_cast<size_t>(P.n),
            std::string(name) + " must have shape (N, P, n) with n = " + std::to_string(P.n));
}

hc::Program make_program(In<int64_t> exps, In<int64_t> eq, int m, nb::object group_of) {
    require(exps.ndim() == 2, "exponents must be a 2-d array (terms, n)");
    require(eq.ndim() == 1 && eq.shape(0) == exps.shape(0), "term_equation must have one entry per term");
    In<int64_t> g;
    if (!group_of.is_none()) {
        g = nb::cast<In<int64_t>>(group_of);
        require(g.ndim() == 1 && g.shape(0) == exps.shape(1), "group_of must have one entry per variable");
    }
    try {
        return hc::Program::build(exps.data(), static_cast<int>(exps.shape(0)), static_cast<int>(exps.shape(1)),
                                  eq.data(), m, group_of.is_none() ? nullptr : g.data());
    } catch (const std::invalid_argument& e) {
        throw nb::value_error(e.what());
    }
}

// Values of the m polynomials of P at points x (N, P, n) with coefficients (N or 1, n_terms).
void evaluate_values(const hc::Program& P, In<cplx> c, In<cplx> x, Buf<cplx> out) {
    check_points(x, P, "x");
    const size_t N = x.shape(0), Pn = x.shape(1), n = P.n, m = P.m;
    Coefs C = coefs(c, N, P, "coefficients");
    require(out.ndim() == 3 && out.shape(0) == N && out.shape(1) == Pn && out.shape(2) == m,
            "out must have shape (N, P, m)");
    nb::gil_scoped_release release;
    std::vector<cx> mv(P.n_basis);
    const cx* X = cptr(x);
    cx* O = reinterpret_cast<cx*>(out.data());
    for (size_t i = 0; i < N; ++i)
        for (size_t p = 0; p < Pn; ++p) {
            const size_t k = i * Pn + p;
            hc::monomials(P, X + k * n, mv.data());
            hc::eval_rows(P, C.row(i), mv.data(), O + k * m);
        }
}

#ifndef HC_MODULE
#define HC_MODULE _core_ext
#define HC_ISA "baseline"
#endif
#if defined(__AVX2__)
#define HC_WIDE 1
#else
#define HC_WIDE 0
#endif

// Jobs handed out to the worker threads in order (each path's result depends on the path alone).
struct SharedJobs final : hc::JobSource {
    std::vector<hc::Job>& jobs;
    std::atomic<size_t>& counter;
    SharedJobs(std::vector<hc::Job>& j, std::atomic<size_t>& c) : jobs(j), counter(c) {}
    hc::Job* next() override {
        size_t k = counter.fetch_add(1);
        return k < jobs.size() ? &jobs[k] : nullptr;
    }
};

// The checkpoint of track(): each path first to t_K (waypoint K) keeping its points, then, on the
// worker that ended it, on to the last waypoint (the sequel job, the same as a second call from the
// point at t_K would be) when the homogenising coordinates show no sign of divergence: of the
// measures m_c = min over affine groups |x_h| / ||x_g|| at the waypoints c = K - 3 .. K, every
// ratio m_{c+1} / m_c above q_thr and m_K above floor_thr (homotopy.endgame.clearly_finite, path
// by path).  stage[k]: 0 inactive, 1 ended before t_K, 2 stopped at t_K, 3 went on.
struct Checkpoint {
    int K = 0;                                      // 0: no checkpoint
    double q_thr = 0.0, floor_thr = 0.0;
    std::vector<int64_t> h;                         // per affine group: its homogenising coordinate,
    std::vector<std::vector<int64_t>> idx;          // and its coordinates
    uint8_t* stage = nullptr;

    double measure(const cx* x) const {
        double m = std::numeric_limits<double>::infinity();
        for (size_t g = 0; g < h.size(); ++g) {
            double s2 = 0.0;
            for (int64_t i : idx[g]) s2 += hc::norm2(x[i]);
            m = std::min(m, hc::abs(x[h[g]]) / std::max(std::sqrt(s2), 1e-300));
        }
        return m;
    }
    bool clearly_finite(const cx* xw, size_t n) const {
        double prev = measure(xw + (K - 3) * n);
        for (int c = K - 2; c <= K; ++c) {
            const double m = measure(xw + c * n);
            if (!(m / prev > q_thr)) return false;  // (NaN fails)
            prev = m;
        }
        return prev > floor_thr;
    }
};

struct CheckpointJobs final : hc::JobSource {
    std::vector<hc::Job>& first;
    std::vector<hc::Job>& second;
    const std::vector<size_t>& path;
    const Checkpoint& cp;
    size_t n;
    std::atomic<size_t>& counter;
    std::vector<hc::Job*> pending;                  // this worker's sequels
    CheckpointJobs(std::vector<hc::Job>& f, std::vector<hc::Job>& s, const std::vector<size_t>& p,
                   const Checkpoint& c, size_t n_, std::atomic<size_t>& k)
        : first(f), second(s), path(p), cp(c), n(n_), counter(k) {}
    hc::Job* next() override {
        if (!pending.empty()) {
            hc::Job* j = pending.back();
            pending.pop_back();
            return j;
        }
        size_t k = counter.fetch_add(1);
        return k < first.size() ? &first[k] : nullptr;
    }
    void finished(hc::Job* job) override {
        if (!job->x_waypoints) return;              // a sequel (the first parts keep their points)
        const size_t j = static_cast<size_t>(job - first.data());
        const bool at_k = job->state->code == hc::REACHED;
        const bool on = at_k && cp.clearly_finite(job->x_waypoints, n);
        cp.stage[path[j]] = on ? 3 : (at_k ? 2 : 1);
        if (on) pending.push_back(&second[j]);
    }
    bool more_may_follow() const override { return true; }
};

// How many workers, and how many lanes each, for n_jobs paths on up to `threads` threads.
// Lanes as wide as the vectors, two (one 128-bit vector per complex component) or, with
// 256-bit vectors, four, when every lane gets four paths or more; two otherwise, since a
// path's lane-mates in a four-lane vector only pay while they have paths to run.  A worker
// per five paths at most: the ten paths of one five-point instance on two workers of two
// lanes took studies/performance.py's one-scene solve from 31.7x PoseLib's time to 28x (same
// run each), but on fewer paths the second thread's wake-up and the wait for its last path
// cost more than it saves.
struct Spread {
    int workers, lanes;
};
Spread spread(int n_jobs, int threads) {
    const int workers = std::max(1, std::min(threads, n_jobs / 5));
    const int wide = HC_WIDE ? 4 : 2;
    return {workers, n_jobs >= 4 * wide * workers ? wide : 2};
}

// (the caller has released the GIL)
void run_jobs_parallel(const hc::Program& P, const hc::Settings& s, std::vector<hc::Job>& jobs, int threads) {
    std::atomic<size_t> counter{0};
    const Spread w = spread(static_cast<int>(jobs.size()), threads);
    hc::Pool::run(w.workers, [&](int) {
        SharedJobs src(jobs, counter);
        hc::run_jobs(P, s, src, w.lanes);
    });
}

void run_parallel(const hc::Program& P, const hc::Settings& s, std::vector<hc::Job>& jobs, int threads) {
    nb::gil_scoped_release release;
    run_jobs_parallel(P, s, jobs, threads);
}


// Per-path integer outputs (code, segment, accepted, rejected) and real outputs
// (tau, step, Re t, Im t, residual, condition, newton_step), packed so that the
// caller allocates three arrays in all.
enum { I_CODE, I_SEGMENT, I_ACCEPTED, I_REJECTED, N_INTS };
enum { F_TAU, F_STEP, F_T_RE, F_T_IM, F_RESIDUAL, F_CONDITION, F_NEWTON, N_FLOATS };

// A finished path's state into its rows of the packed outputs.
void write_state(const hc::PathState& st, int32_t* ik, double* fk) {
    ik[I_CODE] = st.code;
    ik[I_SEGMENT] = st.segment;
    ik[I_ACCEPTED] = st.accepted;
    ik[I_REJECTED] = st.rejected;
    fk[F_TAU] = st.tau;
    fk[F_STEP] = st.step;
    fk[F_T_RE] = st.t.re;
    fk[F_T_IM] = st.t.im;
}

// Path tracking over instances x paths, with optional refinement and quality at the end.
// x holds the start points and receives the end points; outputs are written in place.
// The verdict on finished instances: a path is good when it reached the end at a refined
// non-singular root (residual <= verdict[0], condition <= verdict[1], last Newton step within
// max(1e-11, 64 eps cond)); an instance is clean when every path is good and no two endpoints,
// nor an endpoint and an image x[image] of one, coincide (distance below the larger of their
// max(verdict[2], 64 eps cond)).
// Most pairs are far apart, and a lower bound settles them without the distance's square
// roots: with a_j = |x_j|^2 / |x_g|^2 the squared moduli of a point's coordinates relative to
// its group's, min over phi of |y / |y| - e^(i phi) x / |x|| >= max_j |sqrt(a_j) - sqrt(b_j)|
// >= max_j |a_j - b_j| / 2 (both roots are at most 1).  A pair whose bound exceeds the
// tolerance by 1e-12 (far more than the rounding of either computation) is apart; the others
// get projective_distance, so the verdict is the one the distances alone give.
void relative_moduli(const hc::Program& P, const cx* x, double* a) {
    for (int g = 0; g < P.n_groups; ++g) {
        double s = 0.0;
        for (int q = P.group_ptr[g]; q < P.group_ptr[g + 1]; ++q) s += hc::norm2(x[P.group_idx[q]]);
        const double inv = s > 0.0 && std::isfinite(s) ? 1.0 / s : 0.0;
        for (int q = P.group_ptr[g]; q < P.group_ptr[g + 1]; ++q) {
            const int j = P.group_idx[q];
            a[j] = inv > 0.0 ? hc::norm2(x[j]) * inv : NAN;   // NaN: no bound (the distance decides)
        }
    }
}

bool surely_apart(const double* a, const double* b, size_t n, double tol) {
    double worst = 0.0;
    for (size_t j = 0; j < n; ++j) worst = std::max(worst, std::fabs(a[j] - b[j]));   // (NaN: not taken)
    return 0.5 * worst > tol + 1e-12;
}

void verdicts(const hc::Program& P, const cx* X, size_t N, size_t Pn, const int32_t* I, const double* F,
              const uint8_t* active, const double* v, const int64_t* image, uint8_t* good, uint8_t* clean) {
    const double eps = std::numeric_limits<double>::epsilon();
    const size_t n = P.n, P2 = image ? 2 * Pn : Pn;
    std::vector<cx> pts(P2 * n);
    std::vector<double> tol(P2), mod(P2 * n);
    for (size_t i = 0; i < N; ++i) {
        bool ok = true;
        for (size_t p = 0; p < Pn; ++p) {
            const size_t k = i * Pn + p;
            const double res = F[k * N_FLOATS + F_RESIDUAL], cond = F[k * N_FLOATS + F_CONDITION];
            const double step = F[k * N_FLOATS + F_NEWTON];
            const bool g = active[k] && I[k * N_INTS + I_CODE] == hc::REACHED && res <= v[0] && cond <= v[1] &&
                           step <= std::max(1e-11, 64 * eps * cond);
            good[k] = g;
            ok = ok && g;
            tol[p] = std::max(v[2], std::min(64 * eps * cond, 1.0));
            for (size_t j = 0; j < n; ++j) pts[p * n + j] = X[k * n + j];
            if (image) {
                tol[Pn + p] = tol[p];
                for (size_t j = 0; j < n; ++j) pts[(Pn + p) * n + j] = X[k * n + image[j]];
            }
        }
        if (ok)
            for (size_t p = 0; p < P2; ++p) relative_moduli(P, pts.data() + p * n, mod.data() + p * n);
        for (size_t p = 0; ok && p < P2; ++p)
            for (size_t q = 0; ok && q < p; ++q) {
                const double t = std::max(tol[p], tol[q]);
                if (!surely_apart(mod.data() + q * n, mod.data() + p * n, n, t) &&
                    hc::projective_distance(P, pts.data() + q * n, pts.data() + p * n) < t)
                    ok = false;
            }
        clean[i] = ok;
    }
}

void track_impl(const hc::Program& P, In<cplx> a, In<cplx> delta, Buf<cplx> x, In<cplx> waypoints,
                In<uint8_t> active, const hc::Settings& s, int refine_iterations, nb::object quality,
                Buf<cplx> x_waypoints, Buf<int32_t> ints, Buf<double> floats, In<double> verdict,
                In<int64_t> image, Buf<uint8_t> good, Buf<uint8_t> clean, int threads, const Checkpoint& cp) {
    require(x.ndim() == 3 && x.shape(2) == static_cast<size_t>(P.n),
            "x must have shape (N, P, n) with n = " + std::to_string(P.n));
    const size_t N = x.shape(0), Pn = x.shape(1), n = P.n;
    Coefs A = coefs(a, N, P, "a"), D = coefs(delta, N, P, "delta");
    In<cplx> qarr;
    Coefs Q = optional_coefs(quality, qarr, N, P);
    bool shared_wp = waypoints.ndim() == 1;
    require(shared_wp || (waypoints.ndim() == 3 && waypoints.shape(0) == N && waypoints.shape(1) == Pn),
            "waypoints must have shape (K + 1,) or (N, P, K + 1)");
    const size_t K1 = waypoints.shape(waypoints.ndim() - 1);
    require(K1 >= 2, "waypoints: need at least two (one segment)");
    const bool all_active = active.size() == 0;     // empty: every path
    require(all_active || (active.ndim() == 2 && active.shape(0) == N && active.shape(1) == Pn),
            "active must have shape (N, P)");
    const bool keep = x_waypoints.size() > 0;
    require(!keep || (x_waypoints.ndim() == 4 && x_waypoints.shape(0) == N && x_waypoints.shape(1) == Pn &&
                      x_waypoints.shape(2) == K1 && x_waypoints.shape(3) == n),
            "x_waypoints must be empty or have shape (N, P, K + 1, n)");
    require(ints.ndim() == 3 && ints.shape(0) == N && ints.shape(1) == Pn && ints.shape(2) == N_INTS,
            "ints must have shape (N, P, 4)");
    require(floats.ndim() == 3 && floats.shape(0) == N && floats.shape(1) == Pn && floats.shape(2) == N_FLOATS,
            "floats must have shape (N, P, 7)");

    std::vector<hc::PathState> states(N * Pn);
    std::vector<hc::Job> jobs;
    const cx* wp = cptr(waypoints);
    cx* X = reinterpret_cast<cx*>(x.data());
    cx* XW = keep ? reinterpret_cast<cx*>(x_waypoints.data()) : nullptr;
    double* F = floats.data();
    int32_t* I = ints.data();
    std::vector<uint8_t> every;
    if (all_active) every.assign(N * Pn, 1);
    const uint8_t* act = all_active ? every.data() : active.data();
    // every output entry is written: zeros, and no quality (inf) unless a refined end sets it
    std::fill(I, I + N * Pn * N_INTS, 0);
    for (size_t k = 0; k < N * Pn; ++k) {
        double* fk = F + k * N_FLOATS;
        std::fill(fk, fk + F_RESIDUAL, 0.0);
        std::fill(fk + F_RESIDUAL, fk + N_FLOATS, std::numeric_limits<double>::infinity());
    }
    const bool checkpoint = cp.K > 0;
    std::vector<hc::PathState> states1(checkpoint ? N * Pn : 0);
    std::vector<hc::Job> sequels;
    std::vector<size_t> path;
    for (size_t k = 0; k < N * Pn; ++k) {
        if (!act[k]) continue;
        const size_t i = k / Pn;
        hc::Job j;
        j.a = A.row(i);
        j.delta = D.row(i);
        j.quality = Q.data ? Q.row(i) : nullptr;
        j.waypoints = shared_wp ? wp : wp + k * K1;
        j.n_segments = static_cast<int>(K1 - 1);
        j.refine_iterations = refine_iterations;
        j.x = X + k * n;
        j.x_waypoints = keep ? XW + k * K1 * n : nullptr;
        j.state = &states[k];
        j.residual = F + k * N_FLOATS + F_RESIDUAL;
        j.condition = F + k * N_FLOATS + F_CONDITION;
        j.newton_step = F + k * N_FLOATS + F_NEWTON;
        if (checkpoint) {                            // to t_K, keeping the points; the rest is the sequel's
            hc::Job first = j;
            first.n_segments = cp.K;
            first.refine_iterations = -1;
            first.quality = nullptr;
            first.residual = first.condition = first.newton_step = nullptr;
            first.state = &states1[k];
            j.waypoints += cp.K;
            j.n_segments = static_cast<int>(K1 - 1) - cp.K;
            j.x_waypoints = nullptr;
            sequels.push_back(j);
            path.push_back(k);
            j = first;
        }
        jobs.push_back(j);
    }
    if (checkpoint) {
        nb::gil_scoped_release release;
        std::atomic<size_t> counter{0};
        const Spread w = spread(static_cast<int>(jobs.size()), threads);
        hc::Pool::run(w.workers, [&](int) {
            CheckpointJobs src(jobs, sequels, path, cp, n, counter);
            hc::run_jobs(P, s, src, w.lanes);
        });
    } else {
        run_parallel(P, s, jobs, threads);
    }
    for (size_t k = 0; k < N * Pn; ++k) {
        if (!act[k]) continue;
        if (!checkpoint) {
            write_state(states[k], I + k * N_INTS, F + k * N_FLOATS);
            continue;
        }
        const hc::PathState& s1 = states1[k];
        int32_t* ik = I + k * N_INTS;
        if (cp.stage[k] == 3) {                      // the sequel's state, its segments after the first's
            write_state(states[k], ik, F + k * N_FLOATS);
            ik[I_SEGMENT] += cp.K;
            ik[I_ACCEPTED] += s1.accepted;
            ik[I_REJECTED] += s1.rejected;
        } else {
            write_state(s1, ik, F + k * N_FLOATS);
        }
        if (keep)                                    // the last column: the point where the path is
            std::copy(X + k * n, X + (k + 1) * n, XW + (k * K1 + K1 - 1) * n);
    }
    if (verdict.size() > 0) {
        require(verdict.ndim() == 1 && verdict.shape(0) == 3, "verdict must hold 3 thresholds");
        require(refine_iterations >= 0, "verdict: needs the refinement and quality at the end");
        require(image.size() == 0 || (image.ndim() == 1 && image.shape(0) == n), "image must have shape (n,)");
        require(good.size() == N * Pn && clean.size() == N, "good (N, P) and clean (N,) outputs needed");
        nb::gil_scoped_release release;
        verdicts(P, X, N, Pn, ints.data(), F, act, verdict.data(),
                 image.size() ? image.data() : nullptr, good.data(), clean.data());
    }
}

void track(const hc::Program& P, In<cplx> a, In<cplx> delta, Buf<cplx> x, In<cplx> waypoints,
           In<uint8_t> active, const hc::Settings& s, int refine_iterations, nb::object quality,
           Buf<cplx> x_waypoints, Buf<int32_t> ints, Buf<double> floats, In<double> verdict,
           In<int64_t> image, Buf<uint8_t> good, Buf<uint8_t> clean, int threads) {
    track_impl(P, a, delta, x, waypoints, active, s, refine_iterations, quality, x_waypoints, ints, floats,
               verdict, image, good, clean, threads, Checkpoint{});
}

// track() with the checkpoint at waypoint K (see Checkpoint): groups holds, per affine group, its
// homogenising coordinate, its size and its coordinates; thresholds (q_thr, floor_thr); stage (N, P)
// receives each path's stage.  The points are kept (x_waypoints), the last column at the end point.
void track_checkpoint(const hc::Program& P, In<cplx> a, In<cplx> delta, Buf<cplx> x, In<cplx> waypoints,
                      In<uint8_t> active, const hc::Settings& s, int refine_iterations, nb::object quality,
                      Buf<cplx> x_waypoints, Buf<int32_t> ints, Buf<double> floats, In<double> verdict,
                      In<int64_t> image, Buf<uint8_t> good, Buf<uint8_t> clean, int threads, int K,
                      In<int64_t> groups, In<double> thresholds, Buf<uint8_t> stage) {
    const size_t K1 = waypoints.shape(waypoints.ndim() - 1);
    require(K >= 3 && static_cast<size_t>(K) + 1 < K1, "checkpoint: need 3 <= K < the last waypoint");
    require(x_waypoints.size() > 0, "checkpoint: the points at the waypoints are kept");
    require(x.ndim() == 3 && stage.ndim() == 2 && stage.shape(0) == x.shape(0) && stage.shape(1) == x.shape(1),
            "stage must have shape (N, P)");
    require(thresholds.ndim() == 1 && thresholds.shape(0) == 2, "thresholds: (q_thr, floor_thr)");
    Checkpoint cp;
    cp.K = K;
    cp.q_thr = thresholds.data()[0];
    cp.floor_thr = thresholds.data()[1];
    const int64_t* g = groups.data();
    for (size_t r = 0; r < groups.size();) {
        require(r + 2 <= groups.size() && r + 2 + static_cast<size_t>(g[r + 1]) <= groups.size(),
                "groups: (h, size, coordinates...) per affine group");
        cp.h.push_back(g[r]);
        cp.idx.emplace_back(g + r + 2, g + r + 2 + g[r + 1]);
        for (int64_t i : cp.idx.back()) require(i >= 0 && i < P.n, "groups: a coordinate out of range");
        require(g[r] >= 0 && g[r] < P.n, "groups: a homogenising coordinate out of range");
        r += 2 + static_cast<size_t>(g[r + 1]);
    }
    require(!cp.h.empty(), "checkpoint: needs an affine group");
    std::fill(stage.data(), stage.data() + stage.size(), 0);
    cp.stage = stage.data();
    track_impl(P, a, delta, x, waypoints, active, s, refine_iterations, quality, x_waypoints, ints, floats,
               verdict, image, good, clean, threads, cp);
}

// Scratch space of report_point (allocated once per thread, not per point).
struct ReportWork {
    int G;
    std::vector<cx> v, mv, s2, scale;
    std::vector<double> h2, r2, i2;
    ReportWork(size_t n, int groups, const hc::Program& obs)
        : G(groups), v(n), mv(obs.n_basis), s2(groups), scale(groups), h2(groups), r2(groups), i2(groups) {}
};

// The report of one point src (n) or, with img, of its image src[img]: see report() below.
// Writes realness, z (n) and the m observables; returns whether the point is real.
uint8_t report_point(const cx* src, const int64_t* img, const int64_t* gof, size_t n, double tol,
                     const hc::Program& obs, const cx* obs_c, ReportWork& w, double& realness, cx* zk, cx* vals) {
    const int G = w.G;
    cx* v = w.v.data();
    for (size_t j = 0; j < n; ++j) v[j] = img ? src[img[j]] : src[j];
    std::fill(w.s2.begin(), w.s2.end(), cx());
    std::fill(w.h2.begin(), w.h2.end(), 0.0);
    for (size_t j = 0; j < n; ++j) {
        w.s2[gof[j]] += v[j] * v[j];
        w.h2[gof[j]] += hc::norm2(v[j]);
    }
    for (int g = 0; g < G; ++g) {
        if (hc::abs(w.s2[g]) < 1e-8 * w.h2[g] || !(w.h2[g] > 0.0)) {
            w.scale[g] = cx(w.h2[g] > 0.0 ? 1.0 / std::sqrt(w.h2[g]) : 1.0);
        } else {   // 1 / sqrt(s2), principal branch
            const double r = hc::abs(w.s2[g]), phi = std::atan2(w.s2[g].im, w.s2[g].re) / 2.0;
            const double k = 1.0 / std::sqrt(r);
            w.scale[g] = cx(k * std::cos(phi), -k * std::sin(phi));
        }
    }
    double worst = 0.0;
    std::fill(w.r2.begin(), w.r2.end(), 0.0);
    std::fill(w.i2.begin(), w.i2.end(), 0.0);
    for (size_t j = 0; j < n; ++j) {
        v[j] = v[j] * w.scale[gof[j]];
        w.r2[gof[j]] += v[j].re * v[j].re;
        w.i2[gof[j]] += v[j].im * v[j].im;
    }
    for (int g = 0; g < G; ++g) {
        const double t = std::sqrt(w.i2[g] / (w.r2[g] + w.i2[g]));
        if (!(t <= worst)) worst = t;
    }
    realness = worst;
    const bool real = worst < tol;
    if (real)
        for (int g = 0; g < G; ++g) {
            const double s = 1.0 / std::sqrt(w.r2[g]);
            double sign = 0.0;
            for (size_t j = 0; j < n && sign == 0.0; ++j)
                if (gof[j] == g && std::fabs(v[j].re * s) > 1e-12) sign = v[j].re > 0 ? 1.0 : -1.0;
            if (sign == 0.0) sign = 1.0;
            for (size_t j = 0; j < n; ++j)
                if (gof[j] == g) v[j] = cx(sign * s * v[j].re, 0.0);
        }
    for (size_t j = 0; j < n; ++j) zk[j] = v[j];
    if (obs.m) {
        hc::monomials(obs, v, w.mv.data());
        hc::eval_rows(obs, obs_c, w.mv.data(), vals);
    }
    return real;
}

// The first pass of relori's five-point parameter homotopy (relori/fivepoint.py) for N
// instances in one call, so that the common case costs no Python between its stages.  The
// plan holds what every call shares: the homotopy's program, the map S (9 x m) from the
// parameters l_e r_e^T to an equation's coefficients, the start basis B0 (m x k) and start
// coefficients b (T), the tracked start roots x0 (P x n), the tracker settings, refinement and
// verdict thresholds, the swap image, the variable groups and the observables (R, b).  A run on
// unit rays left, right (N, k, 3) does, per instance, the set-up of fivepoint.cpp (the unit-norm
// equations and their aligned span, as normalized_span) with delta = b - a; tracks the paths
// along t = 1 -> 0 with refinement, quality (on the unit-norm equations) and the verdict of
// track(); and, for the instances found clean, the endpoint report of the points and their
// images (realness tolerance max(cond, 1e8) * real_tol * 1e-8) and the cheirality of all 2P.
// It returns (x, ints, floats, clean, z, is_real, values, E, positive, seconds) as track(),
// report() and cheirality() would (the last five written for the clean instances only: the
// caller takes the others the long way) and the wall time of the three stages.
struct FivePointPlan {
    hc::Program P, obs;
    std::vector<double> S;
    std::vector<cx> B0, b, x0, obs_c;
    std::vector<int64_t> image, group_of;
    size_t k = 0, m = 0, Pn = 0, n = 0;
    int G = 0, refine_iterations = 0;
    double tail = 0.0, real_tol = 0.0, verdict[3] = {0.0, 0.0, 0.0};
    hc::Settings s;

    nb::tuple run(In<double> left, In<double> right, int threads) const;
};

template <class T, class A>
std::vector<T> copy_of(const A& a) {
    return std::vector<T>(reinterpret_cast<const T*>(a.data()), reinterpret_cast<const T*>(a.data()) + a.size());
}

FivePointPlan* make_plan(const hc::Program& P, In<double> S, In<cplx> B0, double tail, In<cplx> b, In<cplx> x0,
                         const hc::Settings& s, int refine_iterations, In<double> verdict, In<int64_t> image,
                         In<int64_t> group_of, const hc::Program& obs, In<cplx> obs_c, double real_tol) {
    require(S.ndim() == 2 && S.shape(0) == 9, "S must have shape (9, m)");
    const size_t m = S.shape(1), width = static_cast<size_t>(P.n_terms);
    require(B0.ndim() == 2 && B0.shape(0) == m && B0.shape(1) * m <= width, "B0 must have shape (m, k)");
    coefs(b, 1, P, "b");
    require(x0.ndim() == 2 && x0.shape(1) == static_cast<size_t>(P.n), "x0 must have shape (P, n)");
    const size_t n = P.n;
    require(verdict.ndim() == 1 && verdict.shape(0) == 3 && refine_iterations >= 0, "verdict: 3 thresholds, refined ends");
    require(image.ndim() == 1 && image.shape(0) == n, "image must have shape (n,)");
    require(group_of.ndim() == 1 && group_of.shape(0) == n, "group_of must have shape (n,)");
    require(obs.n == static_cast<int>(n), "observables: the map must have n variables");
    require(n == hc::CHEIRALITY_VARIABLES && obs.m == hc::CHEIRALITY_OBSERVABLES,
            "the five-point plan needs 8 variables (q, d) and 12 observables (R, b)");
    for (size_t j = 0; j < n; ++j)
        require(image.data()[j] >= 0 && image.data()[j] < static_cast<int64_t>(n) && group_of.data()[j] >= 0 &&
                    group_of.data()[j] < static_cast<int64_t>(n),
                "image and group_of must hold indices below n");
    coefs(obs_c, 1, obs, "observable coefficients");
    auto* f = new FivePointPlan();
    f->P = P;
    f->obs = obs;
    f->S = copy_of<double>(S);
    f->B0 = copy_of<cx>(B0);
    f->b = copy_of<cx>(b);
    f->x0 = copy_of<cx>(x0);
    f->obs_c = copy_of<cx>(obs_c);
    f->image = copy_of<int64_t>(image);
    f->group_of = copy_of<int64_t>(group_of);
    f->k = B0.shape(1);
    f->m = m;
    f->Pn = x0.shape(0);
    f->n = n;
    for (size_t j = 0; j < n; ++j) f->G = std::max<int>(f->G, static_cast<int>(f->group_of[j]) + 1);
    f->refine_iterations = refine_iterations;
    f->tail = tail;
    f->real_tol = real_tol;
    std::copy(verdict.data(), verdict.data() + 3, f->verdict);
    f->s = s;
    return f;
}

nb::tuple FivePointPlan::run(In<double> left, In<double> right, int threads) const {
    require(left.ndim() == 3 && left.shape(1) == k && left.shape(2) == 3,
            "left must have shape (N, " + std::to_string(k) + ", 3)");
    require(right.ndim() == 3 && right.shape(0) == left.shape(0) && right.shape(1) == k && right.shape(2) == 3,
            "right must have the shape of left");
    const size_t N = left.shape(0), P2 = 2 * Pn, mo = obs.m, width = static_cast<size_t>(P.n_terms);
    auto x = new_array<cplx>({N, Pn, n});
    auto ints = new_array<int32_t>({N, Pn, N_INTS});
    auto floats = new_array<double>({N, Pn, N_FLOATS});
    auto clean = new_array<uint8_t>({N});
    auto z = new_array<cplx>({N, P2, n});
    auto is_real = new_array<uint8_t>({N, P2});
    auto values = new_array<cplx>({N, P2, mo});
    auto E = new_array<cplx>({N, P2, 3, 3});
    auto positive = new_array<uint8_t>({N, P2});
    auto seconds = new_array<double>({3});
    {
        nb::gil_scoped_release release;
        using clock = std::chrono::steady_clock;
        const auto t0 = clock::now();
        std::vector<cx> quality(N * width), a(N * width), delta(N * width);
        std::vector<hc::PathState> states(N * Pn);
        std::vector<hc::Job> jobs(N * Pn);
        std::vector<uint8_t> act(N * Pn, 1), good(N * Pn);
        cx* X = cptr(x);
        double* F = floats.data();
        int32_t* I = ints.data();
        const cx straight[2] = {cx(1.0), cx(0.0)};
        // blocks of instances for the set-up and the report: one block below 8 instances (for
        // fewer, waking a thread costs about what it saves), else one per thread, at most 64
        const size_t per_thread = (N + threads - 1) / std::max(threads, 1);
        const size_t block = std::max<size_t>(1, N < 8 ? N : std::min<size_t>(64, per_thread));
        const int n_blocks = static_cast<int>((N + block - 1) / block);
        const int spread = n_blocks > 1 ? threads : 1;
        hc::parallel_for(n_blocks, spread, [&](int blk, int) {
            hc::SpanWork w(k, m);
            std::vector<double> p(k * 9);
            for (size_t i = blk * block; i < std::min(N, size_t(blk + 1) * block); ++i) {
                const double* L = left.data() + i * k * 3;
                const double* R = right.data() + i * k * 3;
                for (size_t e = 0; e < k; ++e)
                    for (int u = 0; u < 3; ++u)
                        for (int v = 0; v < 3; ++v) p[e * 9 + u * 3 + v] = L[e * 3 + u] * R[e * 3 + v];
                cx* ai = a.data() + i * width;
                hc::span_instance(p.data(), S.data(), B0.data(), k, 9, m, tail, width, quality.data() + i * width,
                                  ai, w);
                for (size_t q = 0; q < width; ++q) delta[i * width + q] = b[q] - ai[q];
            }
        });
        for (size_t kk = 0; kk < N * Pn; ++kk) {
            const size_t i = kk / Pn;
            std::copy(x0.begin() + (kk % Pn) * n, x0.begin() + (kk % Pn + 1) * n, X + kk * n);
            double* fk = F + kk * N_FLOATS;
            std::fill(fk + F_RESIDUAL, fk + N_FLOATS, std::numeric_limits<double>::infinity());
            hc::Job& j = jobs[kk];
            j.a = a.data() + i * width;
            j.delta = delta.data() + i * width;
            j.quality = quality.data() + i * width;
            j.waypoints = straight;
            j.n_segments = 1;
            j.refine_iterations = refine_iterations;
            j.x = X + kk * n;
            j.state = &states[kk];
            j.residual = fk + F_RESIDUAL;
            j.condition = fk + F_CONDITION;
            j.newton_step = fk + F_NEWTON;
        }
        const auto t1 = clock::now();
        run_jobs_parallel(P, s, jobs, threads);
        const auto t2 = clock::now();
        const double rt = real_tol * 1e-8;
        hc::parallel_for(n_blocks, spread, [&](int blk, int) {
            const size_t i0 = blk * block, i1 = std::min(N, size_t(blk + 1) * block);
            for (size_t kk = i0 * Pn; kk < i1 * Pn; ++kk) write_state(states[kk], I + kk * N_INTS, F + kk * N_FLOATS);
            verdicts(P, X + i0 * Pn * n, i1 - i0, Pn, I + i0 * Pn * N_INTS, F + i0 * Pn * N_FLOATS, act.data() + i0 * Pn,
                     verdict, image.data(), good.data() + i0 * Pn, clean.data() + i0);
            ReportWork w(n, G, obs);
            for (size_t i = i0; i < i1; ++i) {
                if (!clean.data()[i]) continue;
                for (size_t p = 0; p < P2; ++p) {
                    const size_t kk = i * P2 + p, path = i * Pn + (p % Pn);
                    const double tol = std::max(F[path * N_FLOATS + F_CONDITION], 1e8) * rt;
                    double realness;
                    cx* zk = cptr(z) + kk * n;
                    cx* vk = cptr(values) + kk * mo;
                    const uint8_t real = report_point(X + path * n, p >= Pn ? image.data() : nullptr,
                                                      group_of.data(), n, tol, obs, obs_c.data(), w, realness, zk, vk);
                    is_real.data()[kk] = real;
                    positive.data()[kk] = hc::cheirality_point(vk, zk, cptr(E) + kk * 9, real != 0,
                                                               left.data() + i * k * 3, right.data() + i * k * 3,
                                                               static_cast<int>(k));
                }
            }
        });
        const auto t3 = clock::now();
        seconds.data()[0] = std::chrono::duration<double>(t1 - t0).count();
        seconds.data()[1] = std::chrono::duration<double>(t2 - t1).count();
        seconds.data()[2] = std::chrono::duration<double>(t3 - t2).count();
    }
    return nb::make_tuple(x, ints, floats, clean, z, is_real, values, E, positive, seconds);
}

// The Cauchy endgame (endgame.hpp) of the active paths x0 (N, P, n) at t = radius0 (N, P), the
// samples averaged in the chart of `patches` (N or 1, n_groups, n); outputs (N, P[, n]) written
// in full: x, winding, steps, converged, accuracy, radius.
void cauchy_endgame(const hc::Program& P, In<cplx> a, In<cplx> delta, In<cplx> patches, In<cplx> x0,
                    In<uint8_t> active, In<double> radius0, const hc::Settings& s, int samples, int max_winding,
                    int max_rounds, double ratio, double tol, Buf<cplx> x, Buf<int64_t> winding, Buf<int64_t> steps,
                    Buf<uint8_t> converged, Buf<double> accuracy, Buf<double> radius, Buf<double> principal,
                    int threads, bool adaptive) {
    check_points(x0, P, "x");
    const size_t N = x0.shape(0), Pn = x0.shape(1), n = P.n, G = P.n_groups;
    Coefs A = coefs(a, N, P, "a"), D = coefs(delta, N, P, "delta");
    require(patches.ndim() == 3 && (patches.shape(0) == N || patches.shape(0) == 1) && patches.shape(1) == G &&
                patches.shape(2) == n,
            "patches must have shape (N or 1, n_groups, n)");
    auto pn = [&](const auto& arr, const char* name) {
        require(arr.ndim() == 2 && arr.shape(0) == N && arr.shape(1) == Pn, std::string(name) + " must have shape (N, P)");
    };
    pn(active, "active");
    pn(radius0, "radius");
    pn(winding, "winding");
    pn(steps, "steps");
    pn(converged, "converged");
    pn(accuracy, "accuracy");
    pn(radius, "radius (out)");
    pn(principal, "principal");
    require(x.ndim() == 3 && x.shape(0) == N && x.shape(1) == Pn && x.shape(2) == n, "x (out) must have shape (N, P, n)");
    require(samples >= 1, "samples_per_loop must be >= 1");
    require(max_winding >= 0 && max_rounds >= 0, "max_winding and max_rounds must be >= 0");
    require(ratio > 0.0 && ratio < 1.0, "ratio must be in (0, 1)");
    hc::EndgameSettings e;
    e.samples = samples;
    e.max_winding = max_winding;
    e.max_rounds = max_rounds;
    e.ratio = ratio;
    e.tol = tol;
    e.adaptive = adaptive;
    hc::EndgameBatch b;
    b.n_instances = N;
    b.n_paths = Pn;
    b.a = A.data;
    b.a_stride = A.stride;
    b.delta = D.data;
    b.delta_stride = D.stride;
    b.patches = cptr(patches);
    b.patch_stride = patches.shape(0) == 1 ? 0 : G * n;
    b.x0 = cptr(x0);
    b.radius0 = radius0.data();
    b.active = active.data();
    b.x = reinterpret_cast<cx*>(x.data());
    b.winding = winding.data();
    b.steps = steps.data();
    b.converged = converged.data();
    b.accuracy = accuracy.data();
    b.radius = radius.data();
    b.principal = principal.data();
    nb::gil_scoped_release release;
    hc::cauchy_endgame(P, s, e, b, threads, HC_WIDE ? 4 : 2);
}

// Newton refinement and quality at fixed coefficients c (N or 1, n_terms); x in place,
// floats (N, P, 3): residual, condition, last Newton step.
void refine(const hc::Program& P, In<cplx> c, Buf<cplx> x, In<uint8_t> mask, int iterations,
            nb::object quality, double tol, double contraction, Buf<double> floats, int threads) {
    require(x.ndim() == 3 && x.shape(2) == static_cast<size_t>(P.n),
            "x must have shape (N, P, n) with n = " + std::to_string(P.n));
    const size_t N = x.shape(0), Pn = x.shape(1), n = P.n;
    Coefs C = coefs(c, N, P, "c");
    In<cplx> qarr;
    Coefs Q = optional_coefs(quality, qarr, N, P);
    require(mask.ndim() == 2 && mask.shape(0) == N && mask.shape(1) == Pn, "mask must have shape (N, P)");
    require(floats.ndim() == 3 && floats.shape(0) == N && floats.shape(1) == Pn && floats.shape(2) == 3,
            "floats must have shape (N, P, 3)");
    cx* X = reinterpret_cast<cx*>(x.data());
    double* F = floats.data();
    const cx zero_t;
    std::vector<hc::Job> jobs;
    for (size_t k = 0; k < N * Pn; ++k) {
        if (!mask.data()[k]) continue;
        bool finite = true;
        for (size_t j = 0; j < n; ++j) finite = finite && hc::is_finite(X[k * n + j]);
        if (!finite) continue;
        const size_t i = k / Pn;
        hc::Job j;
        j.a = C.row(i);
        j.quality = Q.data ? Q.row(i) : nullptr;
        j.waypoints = &zero_t;
        j.n_segments = 0;
        j.track = false;
        j.refine_iterations = std::max(iterations, 0);
        j.x = X + k * n;
        j.residual = F + k * 3;
        j.condition = F + k * 3 + 1;
        j.newton_step = F + k * 3 + 2;
        jobs.push_back(j);
    }
    hc::Settings s;
    s.refine_tol = tol;
    s.refine_contraction = contraction;
    run_parallel(P, s, jobs, threads);
}

// H, dH/dx and dH/dt at points x (N, P, n) and times t (N, P), with fixed patch
// coefficients v (N or 1, n): the patch row of group g is sum_{j in g} v_j x_j - 1.
nb::tuple evaluate(const hc::Program& P, In<cplx> a, In<cplx> delta, In<cplx> x, In<cplx> t, In<cplx> v) {
    check_points(x, P, "x");
    const size_t N = x.shape(0), Pn = x.shape(1), n = P.n;
    Coefs A = coefs(a, N, P, "a"), D = coefs(delta, N, P, "delta");
    require(t.ndim() == 2 && t.shape(0) == N && t.shape(1) == Pn, "t must have shape (N, P)");
    require(v.ndim() == 2 && (v.shape(0) == N || v.shape(0) == 1) && v.shape(1) == n, "patches must have shape (N or 1, n)");
    auto H = new_array<cplx>({N, Pn, n});
    auto J = new_array<cplx>({N, Pn, n, n});
    auto Ht = new_array<cplx>({N, Pn, n});
    {
        nb::gil_scoped_release release;
        std::vector<cx> c(P.n_terms), zero(n), mv(P.n_basis);
        for (size_t i = 0; i < N; ++i) {
            const cx* vi = cptr(v) + (v.shape(0) == 1 ? 0 : i * n);
            for (size_t p = 0; p < Pn; ++p) {
                const size_t k = i * Pn + p;
                const cx* xk = cptr(x) + k * n;
                const cx tk = cptr(t)[k];
                for (int q = 0; q < P.n_terms; ++q) c[q] = hc::fma(tk, D.row(i)[q], A.row(i)[q]);
                hc::eval_HJ(P, c.data(), xk, vi, mv.data(), cptr(H) + k * n, cptr(J) + k * n * n);
                hc::eval_H(P, D.row(i), xk, zero.data(), mv.data(), cptr(Ht) + k * n);
                for (int g = 0; g < P.n_groups; ++g) cptr(Ht)[k * n + P.m + g] = cx();
            }
        }
    }
    return nb::make_tuple(H, J, Ht);
}

// Clusters of coinciding points under the rounding-safe projective distance; labels (-1 or the
// smallest index of a point it coincides with) and the distance to the nearest other point.
void coincidences(const hc::Program& P, In<cplx> x, In<uint8_t> mask, In<double> tol, Buf<int64_t> labels,
                  Buf<double> nearest) {
    check_points(x, P, "points");
    const size_t N = x.shape(0), Pn = x.shape(1), n = P.n;
    require(mask.ndim() == 2 && mask.shape(0) == N && mask.shape(1) == Pn, "mask must have shape (N, P)");
    require(tol.ndim() == 2 && tol.shape(0) == N && tol.shape(1) == Pn, "tol must have shape (N, P)");
    require(labels.ndim() == 2 && labels.shape(0) == N && labels.shape(1) == Pn, "labels must have shape (N, P)");
    require(nearest.ndim() == 2 && nearest.shape(0) == N && nearest.shape(1) == Pn, "nearest must have shape (N, P)");
    nb::gil_scoped_release release;
    const cx* X = cptr(x);
    int64_t* lab = labels.data();
    double* near = nearest.data();
    std::fill(lab, lab + N * Pn, -1);
    std::fill(near, near + N * Pn, INFINITY);
    for (size_t i = 0; i < N; ++i)
        for (size_t p = 0; p < Pn; ++p) {
            const size_t kp = i * Pn + p;
            if (!mask.data()[kp]) continue;
            for (size_t q = 0; q < p; ++q) {
                const size_t kq = i * Pn + q;
                if (!mask.data()[kq]) continue;
                double d = hc::projective_distance(P, X + kq * n, X + kp * n);
                if (d < near[kp]) near[kp] = d;
                if (d < near[kq]) near[kq] = d;
                if (d < std::max(tol.data()[kp], tol.data()[kq])) {
                    if (lab[kp] < 0) lab[kp] = static_cast<int64_t>(q);
                    if (lab[kq] < 0) lab[kq] = static_cast<int64_t>(q);
                }
            }
        }
}

// Endpoint report.  For every point of x (N, P, n), and, when `image` (n,) is not empty,
// also for its image x[image] (appended as P more points): each variable group (group_of)
// is scaled so that v . v = 1 (bilinear; by the Hermitian norm where v . v ~ 0), the
// realness is the largest |Im v| / |v| over the groups, and a point whose realness is below
// its tolerance (tol (N, P'); negative: never) is replaced by its real part, each group of
// unit norm with its first coordinate above 1e-12 in magnitude positive.  The polynomial map
// `observables` (an evaluation program, coefficients (N or 1, T)) is evaluated at the point
// so chosen.  Outputs: z (N, P', n), realness (N, P'), is_real (N, P'), values (N, P', m).
void report(In<cplx> x, In<int64_t> image, In<int64_t> group_of, In<double> tol, const hc::Program& obs,
            In<cplx> obs_c, Buf<cplx> z, Buf<double> realness, Buf<uint8_t> is_real, Buf<cplx> values,
            int threads) {
    require(x.ndim() == 3, "x must have shape (N, P, n)");
    const size_t N = x.shape(0), P = x.shape(1), n = x.shape(2);
    const bool images = image.size() > 0;
    const size_t P2 = images ? 2 * P : P, m = obs.m;
    require(!images || (image.ndim() == 1 && image.shape(0) == n), "image must be empty or have shape (n,)");
    require(group_of.ndim() == 1 && group_of.shape(0) == n, "group_of must have shape (n,)");
    require(obs.n == static_cast<int>(n), "observables: the map must have n variables");
    require(tol.ndim() == 2 && tol.shape(0) == N && tol.shape(1) == P2, "tol must have shape (N, P')");
    require(z.ndim() == 3 && z.shape(0) == N && z.shape(1) == P2 && z.shape(2) == n, "z must have shape (N, P', n)");
    require(realness.ndim() == 2 && realness.shape(0) == N && realness.shape(1) == P2, "realness: shape (N, P')");
    require(is_real.ndim() == 2 && is_real.shape(0) == N && is_real.shape(1) == P2, "is_real: shape (N, P')");
    require(values.ndim() == 3 && values.shape(0) == N && values.shape(1) == P2 && values.shape(2) == m,
            "values must have shape (N, P', m)");
    Coefs C = coefs(obs_c, N, obs, "observable coefficients");
    const int64_t* img = image.data();
    const int64_t* gof = group_of.data();
    int G = 0;
    for (size_t j = 0; j < n; ++j) G = std::max<int>(G, static_cast<int>(gof[j]) + 1);
    nb::gil_scoped_release release;
    // blocks of instances spread over the threads (every point's report depends on it alone)
    const size_t block = std::max<size_t>(1, 256 / std::max<size_t>(1, P2));
    const int n_blocks = static_cast<int>((N + block - 1) / block);
    hc::parallel_for(n_blocks, threads, [&](int b, int) {
        ReportWork w(n, G, obs);
        for (size_t i = b * block; i < std::min(N, (b + 1) * block); ++i)
            for (size_t p = 0; p < P2; ++p) {
                const size_t k = i * P2 + p;
                const uint8_t real = report_point(cptr(x) + (i * P + (p % P)) * n, (images && p >= P) ? img : nullptr,
                                                  gof, n, tol.data()[k], obs, C.row(i), w,
                                                  realness.data()[k], reinterpret_cast<cx*>(z.data()) + k * n,
                                                  reinterpret_cast<cx*>(values.data()) + k * m);
                is_real.data()[k] = real;
            }
    });
}

// Orthonormal bases of the spans of V (N, k, m), rotated onto B0 (m, k); out (N, m, k),
// ok (N,) whether the vectors were independent and the rotation converged.
void aligned_basis(In<cplx> V, In<cplx> B0, Buf<cplx> out, Buf<uint8_t> ok) {
    require(V.ndim() == 3, "vectors must have shape (N, k, m)");
    const size_t N = V.shape(0), k = V.shape(1), m = V.shape(2);
    require(k >= 1 && m >= k, "vectors: need 1 <= k <= m");
    require(B0.ndim() == 2 && B0.shape(0) == m && B0.shape(1) == k, "reference must have shape (m, k)");
    require(out.ndim() == 3 && out.shape(0) == N && out.shape(1) == m && out.shape(2) == k, "out must have shape (N, m, k)");
    require(ok.ndim() == 1 && ok.shape(0) == N, "ok must have shape (N,)");
    nb::gil_scoped_release release;
    std::vector<cx> work(4 * m * k + 6 * k * k);
    for (size_t i = 0; i < N; ++i)
        ok.data()[i] = hc::aligned_basis(cptr(V) + i * k * m, cptr(B0), static_cast<int>(k), static_cast<int>(m),
                                         reinterpret_cast<cx*>(out.data()) + i * m * k, work.data());
}

// The Krawczyk test of points x (B, n) of [F; A x - 1] (certify.cpp), F an evaluation program.
void krawczyk(const hc::Program& P, In<cplx> c, In<cplx> A, In<cplx> X, bool real_system, int threads,
              Buf<uint8_t> certified, Buf<double> radius, Buf<int8_t> real) {
    require(threads >= 1, "threads must be >= 1");
    const size_t n = P.n;
    require(P.n_groups == 0, "krawczyk: the program must be an evaluation program (no groups)");
    require(c.ndim() == 1 && c.shape(0) == static_cast<size_t>(P.n_terms), "coefficients must have shape (n_terms,)");
    require(P.m <= P.n && A.ndim() == 2 && A.shape(0) == n - P.m && A.shape(1) == n,
            "patches must have shape (n - m, n)");
    require(X.ndim() == 2 && X.shape(1) == n, "x must have shape (B, n)");
    const size_t B = X.shape(0);
    require(certified.ndim() == 1 && certified.shape(0) == B && radius.ndim() == 1 && radius.shape(0) == B &&
                real.ndim() == 1 && real.shape(0) == B,
            "certified, radius and real must have shape (B,)");
    nb::gil_scoped_release release;
    hc::krawczyk_certify(P, cptr(c), cptr(A), cptr(X), B, real_system, threads, certified.data(), radius.data(),
                         real.data());
}

// sep (B, B): the boxes x_i +- radius_i of certified roots are disjoint (certify.cpp).
void box_separation(In<cplx> X, In<double> radius, Buf<uint8_t> sep) {
    require(X.ndim() == 2, "x must have shape (B, n)");
    const size_t B = X.shape(0);
    require(radius.ndim() == 1 && radius.shape(0) == B, "radius must have shape (B,)");
    require(sep.ndim() == 2 && sep.shape(0) == B && sep.shape(1) == B, "sep must have shape (B, B)");
    nb::gil_scoped_release release;
    hc::box_separation(cptr(X), radius.data(), B, static_cast<int>(X.shape(1)), sep.data());
}

// The outward rounding of interval.hpp, for its tests.
void outward(In<double> x, Buf<double> lo, Buf<double> hi) {
    require(lo.size() == x.size() && hi.size() == x.size(), "lo and hi must have the size of x");
    hc::outward(x.data(), x.size(), lo.data(), hi.data());
}

// The linear-product start of one structure (start.cpp; homotopy/start.py builds it once per
// working system): the index arrays copied and checked here.
hc::LinearProductStart* make_linear_product_start(int64_t n, int64_t m, int64_t n_draws, int64_t n_forms,
                                                  In<int64_t> draw, In<int64_t> patch_col, In<int64_t> group_start,
                                                  In<int64_t> combo, In<int64_t> combo_term, In<int64_t> term_eq,
                                                  In<int64_t> gather, int64_t n_roots, In<int64_t> target_index,
                                                  In<int64_t> target_eq, In<int64_t> start_index, int64_t n_merged) {
    require(draw.ndim() == 1 && draw.shape(0) % 2 == 0, "draw must have an even length");
    require(combo.ndim() == 2 && combo.shape(1) >= 1, "combo must have shape (C, d_max)");
    auto s = std::make_unique<hc::LinearProductStart>();
    s->n = n, s->m = m, s->n_draws = n_draws, s->n_forms = n_forms, s->n_roots = n_roots, s->n_merged = n_merged;
    s->n_values = static_cast<int64_t>(draw.shape(0) / 2);
    s->d_max = static_cast<int64_t>(combo.shape(1));
    s->draw = copy_of<int64_t>(draw);
    s->patch_col = copy_of<int64_t>(patch_col);
    s->group_start = copy_of<int64_t>(group_start);
    s->combo = copy_of<int64_t>(combo);
    s->combo_term = copy_of<int64_t>(combo_term);
    s->term_eq = copy_of<int64_t>(term_eq);
    s->gather = copy_of<int64_t>(gather);
    s->target_index = copy_of<int64_t>(target_index);
    s->target_eq = copy_of<int64_t>(target_eq);
    s->start_index = copy_of<int64_t>(start_index);
    try {
        s->check();
    } catch (const std::invalid_argument& e) {
        throw nb::value_error(e.what());
    }
    return s.release();
}

// One solve's start, patches and homotopy coefficients into out (see LinearProductStart::layout).
bool assemble_linear_product_start(const hc::LinearProductStart& s, In<double> draws, In<cplx> target, cplx gamma,
                                   Buf<cplx> out) {
    require(draws.ndim() == 1 && static_cast<int64_t>(draws.shape(0)) == s.n_draws,
            "draws must have shape (" + std::to_string(s.n_draws) + ",)");
    require(target.ndim() == 1 && target.shape(0) == s.target_index.size(),
            "target must have shape (" + std::to_string(s.target_index.size()) + ",)");
    const int64_t size = s.layout().back();
    require(out.ndim() == 1 && static_cast<int64_t>(out.shape(0)) == size,
            "out must have shape (" + std::to_string(size) + ",)");
    nb::gil_scoped_release release;
    return s.assemble(draws.data(), cptr(target), cx(gamma.real(), gamma.imag()), reinterpret_cast<cx*>(out.data()));
}

}  // namespace

void bind_fivepoint(nb::module_& m);   // fivepoint.cpp

bool cpu_supports_avx2() {
#if (defined(__x86_64__) || defined(__i386__)) && (defined(__GNUC__) || defined(__clang__))
    return __builtin_cpu_supports("avx2");
#else
    return false;
#endif
}

NB_MODULE(HC_MODULE, m) {
    m.doc() = "The compiled tracking core of homotopy (use homotopy.tracker, not this module).";
    m.attr("isa") = HC_ISA;
    m.def("cpu_supports_avx2", &cpu_supports_avx2);
    // compiled programs live in module-level caches until the interpreter exits
    nb::set_leak_warnings(false);

    nb::class_<hc::Program>(m, "Program")
        .def(nb::new_(&make_program), "exponents"_a, "term_equation"_a, "m"_a, "group_of"_a.none())
        .def_ro("n", &hc::Program::n)
        .def_ro("m", &hc::Program::m)
        .def_ro("n_groups", &hc::Program::n_groups)
        .def_ro("n_terms", &hc::Program::n_terms)
        .def_ro("n_monomials", &hc::Program::n_basis)
        .def_ro("n_jacobian_entries", &hc::Program::n_jac)
        .def_ro("max_degree", &hc::Program::max_degree)
        .def("__repr__", &hc::Program::describe);

    nb::class_<hc::Settings>(m, "Settings")
        .def(nb::init<>())
        .def_rw("initial_step", &hc::Settings::initial_step)
        .def_rw("max_step", &hc::Settings::max_step)
        .def_rw("min_step", &hc::Settings::min_step)
        .def_rw("max_steps", &hc::Settings::max_steps)
        .def_rw("target_correction", &hc::Settings::target_correction)
        .def_rw("max_correction", &hc::Settings::max_correction)
        .def_rw("contraction", &hc::Settings::contraction)
        .def_rw("newton_tol", &hc::Settings::newton_tol)
        .def_rw("growth", &hc::Settings::growth)
        .def_rw("shrink", &hc::Settings::shrink)
        .def_rw("min_shrink", &hc::Settings::min_shrink)
        .def_rw("safety", &hc::Settings::safety)
        .def_rw("predictor", &hc::Settings::predictor)
        .def_rw("refine_tol", &hc::Settings::refine_tol);

    m.def("track", &track, "program"_a, "a"_a, "delta"_a, "x"_a, "waypoints"_a, "active"_a, "settings"_a,
          "refine_iterations"_a, "quality"_a.none(), "x_waypoints"_a, "ints"_a, "floats"_a, "verdict"_a,
          "image"_a, "good"_a, "clean"_a, "threads"_a);
    m.def("track_checkpoint", &track_checkpoint, "program"_a, "a"_a, "delta"_a, "x"_a, "waypoints"_a, "active"_a,
          "settings"_a, "refine_iterations"_a, "quality"_a.none(), "x_waypoints"_a, "ints"_a, "floats"_a,
          "verdict"_a, "image"_a, "good"_a, "clean"_a, "threads"_a, "K"_a, "groups"_a, "thresholds"_a, "stage"_a);
    m.def("cauchy_endgame", &cauchy_endgame, "program"_a, "a"_a, "delta"_a, "patches"_a, "x0"_a, "active"_a,
          "radius0"_a, "settings"_a, "samples"_a, "max_winding"_a, "max_rounds"_a, "ratio"_a, "tol"_a, "x"_a,
          "winding"_a, "steps"_a, "converged"_a, "accuracy"_a, "radius"_a, "principal"_a, "threads"_a,
          "adaptive"_a = false);
    m.def("refine", &refine, "program"_a, "c"_a, "x"_a, "mask"_a, "iterations"_a, "quality"_a.none(), "tol"_a,
          "contraction"_a, "floats"_a, "threads"_a);
    m.def("evaluate_values", &evaluate_values, "program"_a, "coefficients"_a, "x"_a, "out"_a);
    m.def("evaluate", &evaluate, "program"_a, "a"_a, "delta"_a, "x"_a, "t"_a, "patches"_a);
    m.def("report", &report, "x"_a, "image"_a, "group_of"_a, "tol"_a, "observables"_a, "coefficients"_a, "z"_a,
          "realness"_a, "is_real"_a, "values"_a, "threads"_a);
    nb::class_<FivePointPlan>(m, "FivePointPlan")
        .def(nb::new_(&make_plan), "program"_a, "S"_a, "B0"_a, "tail"_a, "b"_a, "x0"_a, "settings"_a,
             "refine_iterations"_a, "verdict"_a, "image"_a, "group_of"_a, "observables"_a,
             "observable_coefficients"_a, "real_tol"_a)
        .def("run", &FivePointPlan::run, "left"_a, "right"_a, "threads"_a);
    m.def("aligned_basis", &aligned_basis, "vectors"_a, "reference"_a, "out"_a, "ok"_a);
    bind_fivepoint(m);
    nb::class_<hc::LinearProductStart>(m, "LinearProductStart")
        .def(nb::new_(&make_linear_product_start), "n"_a, "m"_a, "n_draws"_a, "n_forms"_a, "draw"_a, "patch_col"_a,
             "group_start"_a, "combo"_a, "combo_term"_a, "term_eq"_a, "gather"_a, "n_roots"_a, "target_index"_a,
             "target_eq"_a, "start_index"_a, "n_merged"_a)
        .def_prop_ro("layout", &hc::LinearProductStart::layout)
        .def("assemble", &assemble_linear_product_start, "draws"_a, "target"_a, "gamma"_a, "out"_a);
    m.def("coincidences", &coincidences, "program"_a, "points"_a, "mask"_a, "tol"_a, "labels"_a, "nearest"_a);
    m.attr("TRACKING") = static_cast<int>(hc::TRACKING);
    m.attr("REACHED") = static_cast<int>(hc::REACHED);
    m.attr("MIN_STEP_SIZE") = static_cast<int>(hc::MIN_STEP_SIZE);
    m.attr("MAX_STEPS") = static_cast<int>(hc::MAX_STEPS);
    m.attr("FAILED") = static_cast<int>(hc::FAILED);
    hc::register_amp(m);
    m.def("krawczyk", &krawczyk, "program"_a, "coefficients"_a, "patches"_a, "x"_a, "real_system"_a,
          "threads"_a, "certified"_a, "radius"_a, "real"_a);
    m.def("box_separation", &box_separation, "x"_a, "radius"_a, "sep"_a);
    m.def("outward", &outward, "x"_a, "lo"_a, "hi"_a);
}
