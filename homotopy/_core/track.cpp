#include "track.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include "lanes.hpp"

namespace hc {

void normalize_groups(const Program& P, cx* x) {
    for (int g = 0; g < P.n_groups; ++g) {
        double s = 0.0;
        for (int p = P.group_ptr[g]; p < P.group_ptr[g + 1]; ++p) s += norm2(x[P.group_idx[p]]);
        s = std::sqrt(s);
        if (s > 0.0 && std::isfinite(s)) {
            double r = 1.0 / s;
            for (int p = P.group_ptr[g]; p < P.group_ptr[g + 1]; ++p) x[P.group_idx[p]] *= r;
        }
    }
}

double projective_distance(const Program& P, const cx* x, const cx* y) {
    double worst = 0.0;
    for (int g = 0; g < P.n_groups; ++g) {
        double nx = 0.0, ny = 0.0;
        cx ip;
        for (int p = P.group_ptr[g]; p < P.group_ptr[g + 1]; ++p) {
            int j = P.group_idx[p];
            nx += norm2(x[j]);
            ny += norm2(y[j]);
            ip += cmul_conj(x[j], y[j]);
        }
        nx = std::sqrt(nx);
        ny = std::sqrt(ny);
        if (!(nx > 0.0) || !(ny > 0.0)) return INFINITY;
        // |ip| (hypot, a library call, only where the square could underflow or overflow)
        const double a2 = norm2(ip), a = a2 > 1e-290 && a2 < 1e290 ? std::sqrt(a2) : abs(ip);
        cx ph = a > 0.0 ? cx(ip.re / a, ip.im / a) : cx(1.0);
        double s = 0.0;
        for (int p = P.group_ptr[g]; p < P.group_ptr[g + 1]; ++p) {
            int j = P.group_idx[p];
            s += norm2((1.0 / ny) * y[j] - (1.0 / nx) * (x[j] * ph));
        }
        if (!(s <= worst)) worst = s;
    }
    return std::sqrt(worst);
}

namespace {

constexpr int L = 4;   // Taylor coefficients 0..3 of the path

double error_exponent(int predictor) {
    switch (predictor) {
        case TAYLOR2: return 1.0 / 3.0;
        case TAYLOR1: return 0.5;
        default: return 0.25;
    }
}

template <int W>
class LaneEngine {
    using Vc = V<W>;
    enum Phase { IDLE, INIT, TRACK, REFINE };

    struct Lane {
        Job* job = nullptr;
        int phase = IDLE;
        int seg = 0;
        double tau = 0.0, h = 0.0, prev_len = 0.0, hh = 0.0;
        bool last = false;
        cx t0, dt;
        int steps = 0, accepted = 0, rejected = 0, iters = 0;
        int32_t code = TRACKING;
        double nstep = INFINITY;
    };

    // A path whose refinement or quality report is due: its lane's state, its point and its
    // coefficients c(t_end) (for a report, only if the job has no quality coefficients).  Both
    // are done W paths at a time, apart from the tracking lanes (refine_iterate, report_quality),
    // so that these do not carry the Newton steps' and the reports' work, nor they the Taylor
    // coefficients and chord steps of the tracking lanes.
    struct Report {
        Lane lane;
        std::vector<cx> x, c;
    };

   public:
    LaneEngine(const Program& P, const Settings& s)
        : P_(P), s_(s), n_(P.n), T_(P.n_terms), expo_(error_exponent(s.predictor)),
          x_(n_), X_(n_ * L), S_(P.n_basis * L), mv_(P.n_basis), ca_(T_), cd_(T_), c0_(T_), ct_(T_), c1_(T_),
          H_(n_), rhs_(n_), xp_(n_), xq_(n_), d1_(n_), d2_(n_), vt_(n_), LUc_(n_ * n_),
          LUt_(n_ * n_), invc_(n_), invt_(n_), work_(n_), perm_work_(n_), pivc_(n_ * W), pivt_(n_ * W) {
        // benign data in idle lanes: unit points, zero coefficients
        for (auto* arr : {&x_, &xp_, &xq_, &vt_})
            for (int j = 0; j < n_; ++j) vset((*arr)[j], 1.0 / std::sqrt(double(n_)));
        for (auto* arr : {&ca_, &cd_, &c0_, &ct_, &c1_})
            for (auto& z : *arr) vzero(z);
        for (int k = 0; k < n_ * n_; ++k) {
            vset(LUc_[k], (k % (n_ + 1)) == 0 ? 1.0 : 0.0);
            vcopy(LUt_[k], LUc_[k]);
        }
        for (int k = 0; k < n_; ++k) {
            vset(invc_[k], 1.0);
            vset(invt_[k], 1.0);
            for (int l = 0; l < W; ++l) pivc_[k * W + l] = pivt_[k * W + l] = k;
        }
        for (auto& z : X_) vzero(z);
        for (auto& z : S_) vzero(z);
        all_unit_ = std::all_of(P.jac_factor.begin(), P.jac_factor.end(), [](double f) { return f == 1.0; });
        for (auto* group : {reports_, queued_})
            for (int i = 0; i < 2 * W; ++i) {
                group[i].x.resize(n_);
                group[i].c.resize(T_);
            }
        for (int j = 0; j < n_; ++j) vset(rx_[j], 1.0 / std::sqrt(double(n_)));
        for (auto& z : rc_) vzero(z);
    }

    void run(JobSource& src) {
        src_ = &src;
        while (true) {
            // every idle lane takes a job (again if one ends as it is loaded: a non-finite start)
            bool busy = false;
            for (int l = 0; l < W; ++l) {
                while (lanes_[l].phase == IDLE && !exhausted_) {
                    Job* j = src.next();
                    if (!j) {
                        exhausted_ = !src.more_may_follow();
                        break;
                    }
                    load(l, j);
                    service(false);
                }
                busy = busy || lanes_[l].phase != IDLE;
            }
            if (!busy) {
                if (n_reports_ == 0 && n_refining_ == 0) break;
                service(true);   // (their jobs' sequels may follow)
                continue;
            }
            iterate();
            service(false);
        }
    }

   private:
    const Program& P_;
    const Settings& s_;
    const int n_, T_;
    const double expo_;
    bool all_unit_ = false, exhausted_ = false;
    JobSource* src_ = nullptr;
    std::vector<Vc> x_, X_, S_, mv_, ca_, cd_, c0_, ct_, c1_, H_, rhs_, xp_, xq_, d1_, d2_, vt_, LUc_, LUt_,
        invc_, invt_, work_, perm_work_;
    std::vector<int> pivc_, pivt_;
    Lane lanes_[W];
    Report reports_[2 * W];   // (up to W - 1 waiting, and W more from one iteration)
    int n_reports_ = 0;
    // the refining paths: W slots (points rx_, coefficients rc_) and those waiting for one
    std::vector<Vc> rx_ = std::vector<Vc>(n_), rc_ = std::vector<Vc>(T_);
    Lane refining_[W];
    bool rbusy_[W] = {};
    int n_refining_ = 0;      // busy slots and waiting paths
    Report queued_[2 * W];
    int n_queued_ = 0;

    // ---------------------------------------------------------------- per-lane data moves
    void lane_store(const std::vector<Vc>& src, int l, cx* out) const {
        for (int j = 0; j < n_; ++j) out[j] = lane(src[j], l);
    }
    void lane_coefficients(std::vector<Vc>& dst, int l, const cx* a, const cx* d, cx t) {
        if (d)
            for (int q = 0; q < T_; ++q) set_lane(dst[q], l, fma(t, d[q], a[q]));
        else
            for (int q = 0; q < T_; ++q) set_lane(dst[q], l, a[q]);
    }
    void lane_normalize(std::vector<Vc>& x, int l) {
        for (int g = 0; g < P_.n_groups; ++g) {
            double s = 0.0;
            for (int p = P_.group_ptr[g]; p < P_.group_ptr[g + 1]; ++p) s += norm2(lane(x[P_.group_idx[p]], l));
            s = std::sqrt(s);
            if (s > 0.0 && std::isfinite(s))
                for (int p = P_.group_ptr[g]; p < P_.group_ptr[g + 1]; ++p) {
                    Vc& z = x[P_.group_idx[p]];
                    z.re[l] /= s;
                    z.im[l] /= s;
                }
        }
    }

    // ---------------------------------------------------------------- vector kernels
    void normalize_all(std::vector<Vc>& x) {
        for (int g = 0; g < P_.n_groups; ++g) {
            double s[W];
            for (int l = 0; l < W; ++l) s[l] = 0.0;
            for (int p = P_.group_ptr[g]; p < P_.group_ptr[g + 1]; ++p) {
                const Vc& z = x[P_.group_idx[p]];
                HC_LANES s[l] += z.re[l] * z.re[l] + z.im[l] * z.im[l];
            }
            HC_LANES {
                double r = std::sqrt(s[l]);
                s[l] = (r > 0.0 && r < INFINITY) ? 1.0 / r : 1.0;
            }
            for (int p = P_.group_ptr[g]; p < P_.group_ptr[g + 1]; ++p) {
                Vc& z = x[P_.group_idx[p]];
                HC_LANES {
                    z.re[l] *= s[l];
                    z.im[l] *= s[l];
                }
            }
        }
    }

    void group_norm_max(const std::vector<Vc>& d, double* out) const {
        for (int l = 0; l < W; ++l) out[l] = 0.0;
        for (int g = 0; g < P_.n_groups; ++g) {
            double s[W];
            for (int l = 0; l < W; ++l) s[l] = 0.0;
            for (int p = P_.group_ptr[g]; p < P_.group_ptr[g + 1]; ++p) {
                const Vc& z = d[P_.group_idx[p]];
                HC_LANES s[l] += z.re[l] * z.re[l] + z.im[l] * z.im[l];
            }
            for (int l = 0; l < W; ++l)
                if (!(s[l] <= out[l])) out[l] = s[l];   // propagates NaN
        }
        for (int l = 0; l < W; ++l) out[l] = std::sqrt(out[l]);
    }

    void monomials(const std::vector<Vc>& x) {
        vset(mv_[0], 1.0);
        const int* par = P_.parent.data();
        const int* var = P_.var.data();
        for (int i = 1; i < P_.n_basis; ++i) vmul(mv_[i], mv_[par[i]], x[var[i]]);
    }

    void eval_rows(const std::vector<Vc>& c, std::vector<Vc>& H) {
        const int* ep = P_.eq_ptr.data();
        const int* tm = P_.term_mono.data();
        for (int k = 0; k < P_.m; ++k) {
            Vc s0, s1;
            vzero(s0);
            vzero(s1);
            int t = ep[k];
            const int end = ep[k + 1];
            for (; t + 1 < end; t += 2) {
                vfma(s0, c[t], mv_[tm[t]]);
                vfma(s1, c[t + 1], mv_[tm[t + 1]]);
            }
            if (t < end) vfma(s0, c[t], mv_[tm[t]]);
            vadd(H[k], s0, s1);
        }
    }

    void patch_rows(const std::vector<Vc>& x, const std::vector<Vc>& v, std::vector<Vc>& H, Vc* J) {
        for (int g = 0; g < P_.n_groups; ++g) {
            Vc s;
            vset(s, -1.0);
            Vc* row = J ? J + (P_.m + g) * n_ : nullptr;
            if (row)
                for (int j = 0; j < n_; ++j) vzero(row[j]);
            for (int p = P_.group_ptr[g]; p < P_.group_ptr[g + 1]; ++p) {
                const int j = P_.group_idx[p];
                vfma(s, v[j], x[j]);
                if (row) vcopy(row[j], v[j]);
            }
            vcopy(H[P_.m + g], s);
        }
    }

    void eval_HJ(const std::vector<Vc>& c, const std::vector<Vc>& x, const std::vector<Vc>& v, std::vector<Vc>& H,
                 std::vector<Vc>& J) {
        monomials(x);
        eval_rows(c, H);
        for (int k = 0; k < P_.m * n_; ++k) vzero(J[k]);
        const int* jptr = P_.jac_ptr.data();
        const int* jt = P_.jac_term.data();
        const int* jm = P_.jac_mono.data();
        const double* jf = P_.jac_factor.data();
        for (int p = 0; p < P_.n_jac_pos; ++p) {
            Vc s;
            vzero(s);
            if (all_unit_)
                for (int e = jptr[p]; e < jptr[p + 1]; ++e) vfma(s, c[jt[e]], mv_[jm[e]]);
            else
                for (int e = jptr[p]; e < jptr[p + 1]; ++e) vfma_scaled(s, jf[e], c[jt[e]], mv_[jm[e]]);
            vcopy(J[P_.jac_pos[p]], s);
        }
        patch_rows(x, v, H, J.data());
    }

    void eval_H(const std::vector<Vc>& c, const std::vector<Vc>& x, const std::vector<Vc>& v, std::vector<Vc>& H) {
        monomials(x);
        eval_rows(c, H);
        patch_rows(x, v, H, nullptr);
    }

    // LU with partial pivoting, per lane; ok[l] false for a zero or non-finite pivot.
    // perm[i * W + l]: the row of the original matrix that ends up as row i of lane l.
    // The pivot search runs on all lanes at once (the first largest |a_ik|^2 of each lane,
    // as a scalar search from the top would find it) and rows are exchanged by selecting
    // whole vectors in the lanes whose pivot row it is.
    void lu_factor(std::vector<Vc>& A, std::vector<int>& perm, std::vector<Vc>& inv, bool* ok) {
        const int n = n_;
        for (int l = 0; l < W; ++l) ok[l] = true;
        for (int i = 0; i < n; ++i)
            for (int l = 0; l < W; ++l) perm[i * W + l] = i;
        for (int k = 0; k < n; ++k) {
            R<W> best = vnorm2(A[k * n + k]), row = rset<W>(k);
            for (int i = k + 1; i < n; ++i) {
                const R<W> v = vnorm2(A[i * n + k]);
                const Mask<W> m = rgreater<W>(v, best);
                best = rselect<W>(m, v, best);
                row = rselect<W>(m, rset<W>(i), row);
            }
            int p[W], last = k;   // each lane's pivot row; the last of them
            for (int l = 0; l < W; ++l) {
                if (!(best[l] > 0.0) || !std::isfinite(best[l])) ok[l] = false;
                p[l] = static_cast<int>(row[l]);
                if (p[l] != k) std::swap(perm[k * W + l], perm[p[l] * W + l]);
                last = std::max(last, p[l]);
            }
            for (int i = k + 1; i <= last; ++i) {
                bool pivot_row = false;
                for (int l = 0; l < W; ++l) pivot_row = pivot_row || p[l] == i;
                if (!pivot_row) continue;
                const Mask<W> m = requal<W>(row, rset<W>(i));
                for (int j = 0; j < n; ++j) vswap(A[k * n + j], A[i * n + j], m);
            }
            vinverse_lanes(inv[k], A[k * n + k]);
            const Vc* rk = &A[k * n];
            for (int i = k + 1; i < n; ++i) {
                Vc* ri = &A[i * n];
                Vc li;
                vmul(li, ri[k], inv[k]);
                vcopy(ri[k], li);
                for (int j = k + 1; j < n; ++j) vfms(ri[j], li, rk[j]);
            }
        }
    }

    // Solve A x = b in place with the factors of lu_factor (the size known at compile time
    // for the common small systems, so that the loops unroll).
    void lu_solve(const std::vector<Vc>& LU, const std::vector<int>& perm, const std::vector<Vc>& inv,
                  std::vector<Vc>& b) {
        switch (n_) {
            case 2: solve_n<2>(LU.data(), perm.data(), inv.data(), b.data()); break;
            case 3: solve_n<3>(LU.data(), perm.data(), inv.data(), b.data()); break;
            case 4: solve_n<4>(LU.data(), perm.data(), inv.data(), b.data()); break;
            case 5: solve_n<5>(LU.data(), perm.data(), inv.data(), b.data()); break;
            case 6: solve_n<6>(LU.data(), perm.data(), inv.data(), b.data()); break;
            case 7: solve_n<7>(LU.data(), perm.data(), inv.data(), b.data()); break;
            case 8: solve_n<8>(LU.data(), perm.data(), inv.data(), b.data()); break;
            case 9: solve_n<9>(LU.data(), perm.data(), inv.data(), b.data()); break;
            case 10: solve_n<10>(LU.data(), perm.data(), inv.data(), b.data()); break;
            default: solve_n<0>(LU.data(), perm.data(), inv.data(), b.data()); break;
        }
    }

    template <int NC>   // NC = n, or 0 for a size known only at run time
    void solve_n(const Vc* LU, const int* perm, const Vc* inv, Vc* b) {
        const int n = NC ? NC : n_;
        Vc* y = perm_work_.data();
        for (int i = 0; i < n; ++i) vgather(y[i], b, perm + i * W);
        // (the sums in registers: y and LU could alias as far as the compiler knows, and a sum
        // kept in memory puts a store and a load into every link of its dependency chain)
        for (int i = 1; i < n; ++i) {
            const Vc* ri = LU + i * n;
            Vc acc = y[i];
            for (int j = 0; j < i; ++j) vfms(acc, ri[j], y[j]);
            y[i] = acc;
        }
        for (int i = n - 1; i >= 0; --i) {
            const Vc* ri = LU + i * n;
            Vc acc = y[i];
            for (int j = i + 1; j < n; ++j) vfms(acc, ri[j], y[j]);
            vmul(b[i], acc, inv[i]);
            vcopy(y[i], b[i]);
        }
    }

    // per-lane Frobenius norm of A^-1 from its factors
    void inverse_frobenius(const std::vector<Vc>& LU, const std::vector<int>& piv, const std::vector<Vc>& inv,
                           double* out) {
        for (int l = 0; l < W; ++l) out[l] = 0.0;
        for (int j = 0; j < n_; ++j) {
            for (int i = 0; i < n_; ++i) vset(work_[i], i == j ? 1.0 : 0.0);
            lu_solve(LU, piv, inv, work_);
            for (int i = 0; i < n_; ++i) HC_LANES out[l] += work_[i].re[l] * work_[i].re[l] + work_[i].im[l] * work_[i].im[l];
        }
        for (int l = 0; l < W; ++l) out[l] = std::sqrt(out[l]);
    }

    // Taylor coefficients X[j * L + k] of every lane's path at x (with LUc)
    void taylor() {
        monomials(x_);
        for (int i = 0; i < P_.n_basis; ++i) {
            vcopy(S_[i * L], mv_[i]);
            vzero(S_[i * L + 1]);
        }
        for (int j = 0; j < n_; ++j) vcopy(X_[j * L], x_[j]);
        const int* par = P_.parent.data();
        const int* var = P_.var.data();
        const int* ep = P_.eq_ptr.data();
        const int* tm = P_.term_mono.data();
        for (int k = 1; k < L; ++k) {
            if (k > 1) series_order(par, var, k, false);
            for (int q = 0; q < P_.m; ++q) {
                Vc s0, s1;
                vzero(s0);
                vzero(s1);
                for (int t = ep[q]; t < ep[q + 1]; ++t) {
                    const Vc* s = &S_[tm[t] * L];
                    vfma(s0, c0_[t], s[k]);
                    vfma(s1, c1_[t], s[k - 1]);
                }
                Vc r;
                vadd(r, s0, s1);
                vneg(rhs_[q], r);
            }
            for (int q = P_.m; q < n_; ++q) vzero(rhs_[q]);
            lu_solve(LUc_, pivc_, invc_, rhs_);
            for (int j = 0; j < n_; ++j) vcopy(X_[j * L + k], rhs_[j]);
            if (k + 1 < L) series_order(par, var, k, true);
        }
    }

    void series_order(const int* par, const int* var, int k, bool include_last) {
        vzero(S_[k]);
        const int l_hi = include_last ? k : k - 1;
        for (int i = 1; i < P_.n_basis; ++i) {
            const Vc* xj = &X_[var[i] * L];
            Vc s;
            if (par[i] == 0) {   // a variable: the series of the constant 1 has order 0 only
                if (include_last)
                    vcopy(s, xj[k]);
                else
                    vzero(s);
            } else {
                const Vc* sp = &S_[par[i] * L];
                vzero(s);
                for (int q = 0; q <= l_hi; ++q) vfma(s, sp[k - q], xj[q]);
            }
            vcopy(S_[i * L + k], s);
        }
    }

    void predict(const double* hh) {
        for (int j = 0; j < n_; ++j) {
            const Vc* c = &X_[j * L];
            Vc& out = xp_[j];
            HC_LANES {
                const double h = hh[l];
                const double c0r = c[0].re[l], c0i = c[0].im[l], c1r = c[1].re[l], c1i = c[1].im[l];
                const double c2r = c[2].re[l], c2i = c[2].im[l], c3r = c[3].re[l], c3i = c[3].im[l];
                // Taylor 3 (Horner)
                double tr = c2r + h * c3r, ti = c2i + h * c3i;
                tr = c1r + h * tr;
                ti = c1i + h * ti;
                const double taylor_r = c0r + h * tr, taylor_i = c0i + h * ti;
                // Pade (2,1): c0 + c1 h + h^2 c2^2 / (c2 - h c3), used when |2 h c3| < |c2|
                const double n2 = c2r * c2r + c2i * c2i, n3 = c3r * c3r + c3i * c3i;
                const double dr = c2r - h * c3r, di = c2i - h * c3i;
                const double sr = c2r * c2r - c2i * c2i, si = 2.0 * c2r * c2i;
                const double dd = dr * dr + di * di;
                const double qr = (sr * dr + si * di) / dd, qi = (si * dr - sr * di) / dd;
                const double pade_r = c0r + h * c1r + h * h * qr, pade_i = c0i + h * c1i + h * h * qi;
                const bool use_pade = 4.0 * h * h * n3 < n2;
                out.re[l] = use_pade ? pade_r : taylor_r;
                out.im[l] = use_pade ? pade_i : taylor_i;
            }
            if (s_.predictor != PADE21)
                for (int l = 0; l < W; ++l) {
                    const double h = hh[l];
                    cx z = lane(c[0], l), z1 = lane(c[1], l), z2 = lane(c[2], l), z3 = lane(c[3], l);
                    cx r = s_.predictor == TAYLOR3 ? z + h * (z1 + h * (z2 + h * z3))
                           : s_.predictor == TAYLOR2 ? z + h * (z1 + h * z2)
                                                     : z + h * z1;
                    set_lane(out, l, r);
                }
        }
    }

    // ---------------------------------------------------------------- lanes' lives
    void load(int l, Job* job) {
        Lane& ln = lanes_[l];
        ln = Lane{};
        ln.job = job;
        if (!job) return;
        for (int q = 0; q < T_; ++q) {
            set_lane(ca_[q], l, job->a[q]);
            set_lane(cd_[q], l, job->delta ? job->delta[q] : cx());
        }
        bool finite = true;
        for (int j = 0; j < n_; ++j) {
            set_lane(x_[j], l, job->x[j]);
            finite = finite && is_finite(job->x[j]);
        }
        lane_normalize(x_, l);
        if (job->x_waypoints) lane_store(x_, l, job->x_waypoints);
        ln.h = s_.initial_step;
        ln.t0 = job->waypoints[0];
        if (!finite) {
            ln.code = FAILED;
            finish(l);
            return;
        }
        if (job->track) {
            ln.phase = INIT;
            start_segment(l, 0);
        } else {
            lane_coefficients(c0_, l, job->a, job->delta, job->waypoints[job->n_segments]);
            end_of_path(l);
        }
    }

    void start_segment(int l, int seg) {
        Lane& ln = lanes_[l];
        Job* job = ln.job;
        const cx* wp = job->waypoints;
        while (seg < job->n_segments && wp[seg + 1] == wp[seg]) {
            if (job->x_waypoints) lane_store(x_, l, job->x_waypoints + (seg + 1) * n_);
            ++seg;
        }
        ln.seg = std::min(seg, job->n_segments - 1);
        if (seg == job->n_segments) {
            ln.code = REACHED;
            ln.tau = 1.0;
            lane_coefficients(c0_, l, job->a, job->delta, wp[job->n_segments]);
            end_of_path(l);
            return;
        }
        ln.t0 = wp[seg];
        ln.dt = wp[seg + 1] - wp[seg];
        ln.tau = 0.0;
        const double len = abs(ln.dt);
        if (ln.prev_len > 0.0) ln.h = std::min(s_.max_step, ln.h * ln.prev_len / len);
        ln.prev_len = len;
        lane_coefficients(c0_, l, job->a, job->delta, ln.t0);
        for (int q = 0; q < T_; ++q) set_lane(c1_[q], l, job->delta ? ln.dt * job->delta[q] : cx());
    }

    void end_of_path(int l) {
        Lane& ln = lanes_[l];
        const int it = ln.job->refine_iterations;
        if (it < 0) {
            finish(l);
            return;
        }
        ln.iters = 0;
        if (it > 0)
            enter_refinement(l);
        else
            enter_quality(l);
    }

    // the lane's path waits for refinement (in a free slot, or queued) and the lane is free
    void enter_refinement(int l) {
        Lane& ln = lanes_[l];
        ln.phase = REFINE;
        ++n_refining_;
        int r = 0;
        while (r < W && rbusy_[r]) ++r;
        if (r < W) {
            refining_[r] = ln;
            rbusy_[r] = true;
            for (int j = 0; j < n_; ++j) set_lane(rx_[j], r, lane(x_[j], l));
            for (int q = 0; q < T_; ++q) set_lane(rc_[q], r, lane(c0_[q], l));
        } else {
            Report& w = queued_[n_queued_++];
            w.lane = ln;
            for (int j = 0; j < n_; ++j) w.x[j] = lane(x_[j], l);
            for (int q = 0; q < T_; ++q) w.c[q] = lane(c0_[q], l);
        }
        ln.phase = IDLE;
        ln.job = nullptr;
    }

    // Refinement and reports while W paths are due for them (all of them: when no lane tracks).
    void service(bool all) {
        while (n_refining_ >= W || (all && n_refining_ > 0)) refine_iterate();
        while (n_reports_ >= W || (all && n_reports_ > 0)) report_quality();
    }

    // One Newton step with a fresh Jacobian for every refining path (as a tracking lane's
    // iteration would make it), then the ones done go to their reports and the queued take
    // their slots.
    void refine_iterate() {
        for (int j = 0; j < n_; ++j) vcopy(xp_[j], rx_[j]);
        normalize_all(xp_);
        for (int j = 0; j < n_; ++j) HC_LANES {
                vt_[j].re[l] = xp_[j].re[l];
                vt_[j].im[l] = -xp_[j].im[l];
            }
        eval_HJ(rc_, xp_, vt_, H_, LUt_);
        bool ok[W], newton[W], evaluated[W];
        lu_factor(LUt_, pivt_, invt_, ok);
        for (int j = 0; j < n_; ++j) vneg(d1_[j], H_[j]);
        lu_solve(LUt_, pivt_, invt_, d1_);
        double r1[W];
        group_norm_max(d1_, r1);
        for (int r = 0; r < W; ++r) {
            newton[r] = rbusy_[r] && ok[r] && std::isfinite(r1[r]);
            evaluated[r] = rbusy_[r] && !newton[r];
        }
        const Mask<W> mn = mask_of<W>(newton), me = mask_of<W>(evaluated);
        for (int j = 0; j < n_; ++j) {
            Vc x = rx_[j], t;
            vadd(t, xp_[j], d1_[j]);
            vselect(x, mn, t);
            vselect(x, me, xp_[j]);
            rx_[j] = x;
        }
        for (int r = 0; r < W; ++r) {
            if (!rbusy_[r]) continue;
            Lane& ln = refining_[r];
            bool end = !newton[r];
            if (newton[r]) {
                const double prev = ln.nstep;
                ln.nstep = r1[r];
                ++ln.iters;
                // converged to rounding level, no longer contracting quadratically (the rounding
                // floor, or a multiple root), or out of iterations
                end = r1[r] <= s_.refine_tol || (ln.iters >= 2 && r1[r] > s_.refine_contraction * prev) ||
                      ln.iters >= ln.job->refine_iterations;
            } else {
                ln.nstep = INFINITY;
            }
            if (!end) continue;
            Report& rep = reports_[n_reports_++];
            rep.lane = ln;
            for (int j = 0; j < n_; ++j) rep.x[j] = lane(rx_[j], r);
            if (!ln.job->quality)
                for (int q = 0; q < T_; ++q) rep.c[q] = lane(rc_[q], r);
            rbusy_[r] = false;
            --n_refining_;
            if (n_queued_ > 0) {   // the last queued takes the slot
                Report& w = queued_[--n_queued_];
                refining_[r] = w.lane;
                rbusy_[r] = true;
                for (int j = 0; j < n_; ++j) set_lane(rx_[j], r, w.x[j]);
                for (int q = 0; q < T_; ++q) set_lane(rc_[q], r, w.c[q]);
            }
        }
        while (n_reports_ >= W) report_quality();
    }

    // the quality report comes next: the lane's path waits for it in reports_ (with c0, the
    // coefficients at its end, unless the job has quality coefficients) and the lane is free
    void enter_quality(int l) {
        Lane& ln = lanes_[l];
        Report& r = reports_[n_reports_++];
        r.lane = ln;
        for (int j = 0; j < n_; ++j) r.x[j] = lane(x_[j], l);
        if (!ln.job->quality)
            for (int q = 0; q < T_; ++q) r.c[q] = lane(c0_[q], l);
        ln.phase = IDLE;
        ln.job = nullptr;
    }

    // The quality reports of the waiting paths, one in each lane: the residual max |H_k| and the
    // Frobenius condition number at the point normalised, with orthogonal patch rows.  Uses the
    // iteration's scratch (xp, ct, vt, H, the LUt factors), free between iterations.
    void report_quality() {
        const int k = std::min(n_reports_, W);
        const double unit = 1.0 / std::sqrt(double(n_));
        for (int l = 0; l < W; ++l) {
            const Report* r = l < k ? &reports_[l] : nullptr;
            const cx* c = r ? (r->lane.job->quality ? r->lane.job->quality : r->c.data()) : nullptr;
            for (int j = 0; j < n_; ++j) set_lane(xp_[j], l, r ? r->x[j] : cx(unit));
            for (int q = 0; q < T_; ++q) set_lane(ct_[q], l, c ? c[q] : cx());
        }
        normalize_all(xp_);
        for (int j = 0; j < n_; ++j) HC_LANES {
                vt_[j].re[l] = xp_[j].re[l];
                vt_[j].im[l] = -xp_[j].im[l];
            }
        eval_HJ(ct_, xp_, vt_, H_, LUt_);
        double fro[W], residual[W];
        for (int l = 0; l < k; ++l) {
            double f = 0.0, res = 0.0;
            for (int q = 0; q < n_ * n_; ++q) f += norm2(lane(LUt_[q], l));
            for (int q = 0; q < P_.m; ++q) {
                const double a = abs(lane(H_[q], l));
                if (!(a <= res)) res = a;
            }
            fro[l] = std::sqrt(f);
            residual[l] = res;
        }
        bool ok[W];
        lu_factor(LUt_, pivt_, invt_, ok);
        double ifro[W];
        inverse_frobenius(LUt_, pivt_, invt_, ifro);
        for (int l = 0; l < k; ++l) {
            const Lane& ln = reports_[l].lane;
            Job* job = ln.job;
            double cond = ok[l] ? fro[l] * ifro[l] : INFINITY;
            if (!std::isfinite(cond)) cond = INFINITY;
            if (job->residual) *job->residual = std::isfinite(residual[l]) ? residual[l] : INFINITY;
            if (job->condition) *job->condition = cond;
            if (job->newton_step) *job->newton_step = job->refine_iterations > 0 ? ln.nstep : 0.0;
            lane_store(xp_, l, job->x);
            done(ln, job);
        }
        for (int i = k; i < n_reports_; ++i) std::swap(reports_[i - k], reports_[i]);
        n_reports_ -= k;
    }

    void finish(int l) {
        Lane& ln = lanes_[l];
        Job* job = ln.job;
        lane_store(x_, l, job->x);
        ln.phase = IDLE;
        ln.job = nullptr;
        done(ln, job);
    }

    // a path's end: its point (in job->x) normalised, its state written, the source told
    void done(const Lane& ln, Job* job) {
        normalize_groups(P_, job->x);
        if (job->state) {
            PathState& st = *job->state;
            st.code = ln.code;
            st.segment = ln.seg;
            st.accepted = ln.accepted;
            st.rejected = ln.rejected;
            st.tau = ln.tau;
            st.step = ln.h;
            st.t = ln.code == REACHED ? job->waypoints[job->n_segments] : ln.t0 + ln.tau * ln.dt;
        }
        src_->finished(job);
    }

    // one lockstep iteration of every busy lane
    void iterate() {
        bool any_track = false, other[W];
        for (int l = 0; l < W; ++l) {
            any_track = any_track || lanes_[l].phase == TRACK;
            other[l] = lanes_[l].phase != TRACK;
        }
        if (any_track) taylor();
        double hh[W];
        Vc tn;
        for (int l = 0; l < W; ++l) {
            Lane& ln = lanes_[l];
            if (ln.phase == TRACK) {
                // a step that would leave a sliver of the segment below 2^-30 of itself takes the
                // rest (as the adaptive tracker does, amp.cpp): equal chords of an endgame's circle
                // differ in their last bits, and the sliver's own ~1e-16 step would set the next
                // step size to it
                ln.last = ln.h >= 1.0 - ln.tau || 1.0 - ln.tau - ln.h <= 0x1p-30 * ln.h;
                ln.hh = ln.last ? 1.0 - ln.tau : ln.h;
                set_lane(tn, l, ln.last ? ln.job->waypoints[ln.seg + 1] : ln.t0 + (ln.tau + ln.hh) * ln.dt);
            } else {
                ln.hh = 0.0;
                set_lane(tn, l, cx());
            }
            hh[l] = ln.hh;
        }
        if (any_track) {
            predict(hh);
            for (int q = 0; q < T_; ++q) vaxpy(ct_[q], tn, cd_[q], ca_[q]);
        }
        // the other lanes (starting paths) are evaluated at their point with c0
        const Mask<W> m_other = mask_of<W>(other);
        if (mask_any<W>(m_other)) {
            for (int j = 0; j < n_; ++j) vselect(xp_[j], m_other, x_[j]);
            for (int q = 0; q < T_; ++q) vselect(ct_[q], m_other, c0_[q]);
        }
        normalize_all(xp_);
        for (int j = 0; j < n_; ++j) HC_LANES {
                vt_[j].re[l] = xp_[j].re[l];
                vt_[j].im[l] = -xp_[j].im[l];
            }
        eval_HJ(ct_, xp_, vt_, H_, LUt_);
        bool ok[W];
        lu_factor(LUt_, pivt_, invt_, ok);
        for (int j = 0; j < n_; ++j) vneg(d1_[j], H_[j]);
        lu_solve(LUt_, pivt_, invt_, d1_);
        double r1[W], r2[W];
        group_norm_max(d1_, r1);
        if (any_track) {
            for (int j = 0; j < n_; ++j) vadd(xq_[j], xp_[j], d1_[j]);
            eval_H(ct_, xq_, vt_, H_);
            for (int j = 0; j < n_; ++j) vneg(d2_[j], H_[j]);
            lu_solve(LUt_, pivt_, invt_, d2_);
            group_norm_max(d2_, r2);
        }
        bool accept[W];
        for (int l = 0; l < W; ++l)
            accept[l] = lanes_[l].phase == TRACK && ok[l] && std::isfinite(r1[l]) && r1[l] <= s_.max_correction &&
                        std::isfinite(r2[l]) && (r2[l] <= s_.contraction * r1[l] || r2[l] <= s_.newton_tol);
        settle(accept, ok);
        for (int l = 0; l < W; ++l) {
            switch (lanes_[l].phase) {
                case TRACK: step_done(l, accept[l], r1[l]); break;
                case INIT: init_done(l, ok[l]); break;
                default: break;
            }
        }
    }

    // The iteration's data moves, for all lanes at once.  Accepted steps and started paths
    // take this iteration's LU, pivots and coefficients; when no lane keeps its old ones (no
    // rejection), the buffers are swapped whole.  The points: x + d1 + d2 after an accepted
    // step, the evaluated point (normalised) after a started path; the others keep theirs.
    void settle(const bool* accept, const bool* ok) {
        bool take[W], keep[W], evaluated[W];
        bool all_take = true;
        for (int l = 0; l < W; ++l) {
            const int ph = lanes_[l].phase;
            take[l] = accept[l] || (ph == INIT && ok[l]);
            keep[l] = ph == TRACK && !accept[l];
            all_take = all_take && !keep[l];
            evaluated[l] = ph == INIT && ok[l];
        }
        if (all_take) {
            std::swap(LUc_, LUt_);
            std::swap(invc_, invt_);
            std::swap(pivc_, pivt_);
            std::swap(c0_, ct_);
        } else {
            const Mask<W> m = mask_of<W>(take);
            if (mask_any<W>(m)) {
                for (int k = 0; k < n_ * n_; ++k) vselect(LUc_[k], m, LUt_[k]);
                for (int k = 0; k < n_; ++k) vselect(invc_[k], m, invt_[k]);
                for (int l = 0; l < W; ++l)
                    if (take[l])
                        for (int k = 0; k < n_; ++k) pivc_[k * W + l] = pivt_[k * W + l];
                for (int q = 0; q < T_; ++q) vselect(c0_[q], m, ct_[q]);
            }
        }
        const Mask<W> ms = mask_of<W>(accept), me = mask_of<W>(evaluated);
        const bool any_s = mask_any<W>(ms), any_e = mask_any<W>(me);
        if (!any_s && !any_e) return;
        for (int j = 0; j < n_; ++j) {
            Vc x = x_[j], t;
            if (any_s) {
                vadd(t, xq_[j], d2_[j]);
                vselect(x, ms, t);
            }
            if (any_e) vselect(x, me, xp_[j]);
            x_[j] = x;
        }
    }

    void step_done(int l, bool ok, double r1) {
        Lane& ln = lanes_[l];
        const Settings& s = s_;
        ++ln.steps;
        if (ok) {
            ln.tau = ln.last ? 1.0 : ln.tau + ln.hh;
            ++ln.accepted;
            const double ideal = s.safety * std::pow(s.target_correction / std::max(r1, 1e-300), expo_);
            if (ln.last)
                ln.h = std::min(ln.h, ln.hh * ideal);
            else
                ln.h = ln.hh * std::min(std::max(ideal, s.min_shrink), s.growth);
            ln.h = std::min(ln.h, s.max_step);
            if (ln.tau >= 1.0) {
                Job* job = ln.job;
                if (job->x_waypoints) lane_store(x_, l, job->x_waypoints + (ln.seg + 1) * n_);
                start_segment(l, ln.seg + 1);
                if (ln.phase != TRACK) return;
            }
        } else {
            ++ln.rejected;
            const double fac = std::isfinite(r1) ? s.safety * std::pow(s.target_correction / r1, expo_) : s.shrink;
            ln.h = ln.hh * std::min(std::max(fac, s.min_shrink), s.shrink);
            if (ln.h < s.min_step) {
                ln.code = MIN_STEP_SIZE;
                finish(l);
                return;
            }
        }
        if (ln.steps >= s.max_steps) {
            ln.code = MAX_STEPS;
            finish(l);
        }
    }

    void init_done(int l, bool lu_ok) {
        Lane& ln = lanes_[l];
        if (!lu_ok) {
            ln.code = FAILED;
            finish(l);
            return;
        }
        ln.phase = TRACK;
    }


};

}  // namespace

namespace {
template <int W>
void run_with(const Program& P, const Settings& s, JobSource& jobs) {
    LaneEngine<W> e(P, s);
    e.run(jobs);
}
}  // namespace

void run_jobs(const Program& P, const Settings& s, JobSource& jobs, int lanes) {
    if (lanes <= 2)
        run_with<2>(P, s, jobs);
    else
        run_with<4>(P, s, jobs);
}

}  // namespace hc
