// Certification of approximate roots by the Krawczyk test in interval arithmetic.
//
// The system is G = [F; A x - 1]: the m polynomial rows of a Program (any
// sparse-term system the engine evaluates, evaluated by evaluate.hpp over
// complex rectangles) and n - m linear patch rows with a dense matrix A.  For
// an approximate root x (double), Y ~ J(x)^-1 (any matrix: it only affects
// whether the test succeeds), a centre c (one Newton step from x) and the box
// X = c + [-r, r]^(2n) (real and imaginary parts), the Krawczyk operator is
//
//     K(X) = c - Y G(c) + (I - Y J(X)) (X - c)
//
// evaluated in interval arithmetic (interval.hpp), J(X) an enclosure of the
// Jacobian over the box.  Theorem (Krawczyk 1969; Moore 1977; Rump 2010;
// for C^n as R^2n, since G is analytic: in the mean value form
// G(y) - G(c) = int_0^1 J(c + s (y - c)) ds (y - c) the integral lies
// entrywise in the convex rectangles of J(X)): if K(X) lies in the interior of
// X, then Y and every matrix in J(X) are non-singular, X contains exactly
// one root xi of G, and xi lies in K(X).
//
// Consequences drawn here, all from comparisons of doubles:
//  * certified: K(X) in int X, every endpoint finite;
//  * radius: an upper bound of max_j max(|Re(xi_j - x_j)|, |Im(xi_j - x_j)|),
//    from the enclosure K(X) of xi, rounded up, relative to the input x;
//  * real (real G: real coefficients and patches, G(conj z) = conj G(z)): the
//    root is real when conj K(X) lies in X (conj xi is a root in X, and X
//    holds one root only), non-real when some Im K(X)_j excludes 0.  For a
//    point that looks real the box is first centred on the real space (c
//    real), where conj K(X) in X holds whenever the test passes.
//
// Distinct roots: two certified points whose boxes x_i +- radius_i and
// x_k +- radius_k are disjoint in some real or imaginary coordinate have
// distinct roots (box_separation).
//
// References: R. Krawczyk, "Newton-Algorithmen zur Bestimmung von Nullstellen
// mit Fehlerschranken", Computing 4 (1969) 187-201; R.E. Moore, "A test for
// existence of solutions to nonlinear systems", SIAM J. Numer. Anal. 14
// (1977) 611-615; S.M. Rump, Acta Numerica 19 (2010) 287-449; P. Breiding,
// K. Rose, S. Timme, "Certifying zeros of polynomial systems using interval
// arithmetic", ACM Trans. Math. Softw. 49(1) (2023), arXiv:2011.05000 (2020).
#include "certify.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "basis.hpp"
#include "evaluate.hpp"
#include "interval.hpp"
#include "parallel.hpp"

namespace hc {

namespace {

constexpr int8_t REAL = 1, NON_REAL = 0, UNKNOWN = -1;
constexpr int N_RADII = 4;           // radii 2 rho, 16 rho, 128 rho, 1024 rho (epsilon-inflation)

// Work space of one certification run, allocated once for all points.
struct Work {
    int n = 0, m = 0;
    std::vector<cx> mv, H, J, Y, LU, cen, rcen;
    std::vector<ci> mvI, xI, GI, JI, d, M, D, K;
    const cx* c = nullptr;   // term coefficients (points), program order
    Work(const Program& P, const cx* coefficients) : n(P.n), m(P.m), c(coefficients) {
        const size_t nn = static_cast<size_t>(n) * n;
        mv.resize(P.n_basis);
        H.resize(n);
        J.resize(nn);
        Y.resize(nn);
        LU.resize(nn);
        cen.resize(n);
        rcen.resize(n);
        mvI.resize(P.n_basis);
        xI.resize(n);
        GI.resize(n);
        JI.resize(nn);
        d.resize(n);
        M.resize(nn);
        D.resize(n);
        K.resize(n);
    }
};

// Y = J^-1 in double (hc::invert on a copy; only an aid: the test is rigorous for any Y).
bool inverse_of(int n, const cx* J, cx* scratch, cx* Y) {
    std::copy(J, J + n * n, scratch);
    if (!invert(scratch, Y, n)) return false;
    for (int i = 0; i < n * n; ++i)
        if (!is_finite(Y[i])) return false;
    return true;
}

// Values and Jacobian of G = [F; A x - 1] in double at x.
void eval_double(const Program& P, const cx* c, const cx* A, const cx* x, Work& w) {
    eval_HJ(P, c, x, static_cast<const cx*>(nullptr), w.mv.data(), w.H.data(), w.J.data());
    const int n = w.n;
    for (int i = w.m; i < n; ++i) {
        const cx* a = A + static_cast<size_t>(i - w.m) * n;
        cx s(-1.0);
        for (int j = 0; j < n; ++j) s = fma(a[j], x[j], s);
        w.H[i] = s;
        std::copy(a, a + n, w.J.begin() + static_cast<size_t>(i) * n);
    }
}

// Enclosure of the patch rows A x - 1 over the rectangles x (rows m..n-1 of out).
void patch_rows_interval(const cx* A, const ci* x, Work& w, ci* out) {
    const int n = w.n;
    for (int i = w.m; i < n; ++i) {
        const cx* a = A + static_cast<size_t>(i - w.m) * n;
        ci s(-1.0);
        for (int j = 0; j < n; ++j) s = a[j] * x[j] + s;
        out[i] = s;
    }
}

// One Krawczyk test around the centre c; true with w.K = K(X) and w.xI = X on success.
bool krawczyk_at(const Program& P, const cx* A, const cx* c, Work& w) {
    const int n = w.n, m = w.m;
    // G(c) enclosed (c is a point, its value is rounded)
    for (int j = 0; j < n; ++j) w.xI[j] = ci(c[j]);
    monomials(P, w.xI.data(), w.mvI.data());
    const int* ep = P.eq_ptr.data();
    const int* tm = P.term_mono.data();
    for (int k = 0; k < m; ++k) {                 // point coefficients times enclosed monomials
        ci s;
        for (int t = ep[k]; t < ep[k + 1]; ++t) s = w.c[t] * w.mvI[tm[t]] + s;
        w.GI[k] = s;
    }
    patch_rows_interval(A, w.xI.data(), w, w.GI.data());
    // d = Y G(c) and its size rho
    double rho = 0.0;
    for (int i = 0; i < n; ++i) {
        ci s;
        for (int k = 0; k < n; ++k) s = w.Y[static_cast<size_t>(i) * n + k] * w.GI[k] + s;
        w.d[i] = s;
        if (!bounded(s)) return false;
        rho = std::max({rho, mag(s.re), mag(s.im)});
    }
    if (!(rho > 0.0)) rho = std::numeric_limits<double>::denorm_min();
    double r = 2.0 * rho;                       // products by powers of two are exact (or overflow to inf)
    for (int attempt = 0; attempt < N_RADII; ++attempt, r *= 8.0) {
        if (!std::isfinite(r)) return false;
        for (int j = 0; j < n; ++j)
            w.xI[j] = ci(iv(ia::down(c[j].re - r), ia::up(c[j].re + r)),
                         iv(ia::down(c[j].im - r), ia::up(c[j].im + r)));
        // J(X) enclosed: polynomial rows over the box, patch rows exact
        monomials(P, w.xI.data(), w.mvI.data());
        std::fill(w.JI.begin(), w.JI.begin() + static_cast<size_t>(m) * n, ci());
        const int* jptr = P.jac_ptr.data();
        for (int p = 0; p < P.n_jac_pos; ++p) {
            ci s;
            for (int e = jptr[p]; e < jptr[p + 1]; ++e) {
                const double f = P.jac_factor[e];     // the exponent: c_t (f x^(e - e_j))
                const ci& mono = w.mvI[P.jac_mono[e]];
                s = w.c[P.jac_term[e]] * (f == 1.0 ? mono : f * mono) + s;
            }
            w.JI[P.jac_pos[p]] = s;
        }
        for (int i = m; i < n; ++i)
            for (int j = 0; j < n; ++j) w.JI[static_cast<size_t>(i) * n + j] = ci(w.J[static_cast<size_t>(i) * n + j]);
        // M = I - Y J(X)
        for (int i = 0; i < n; ++i)
            for (int j = 0; j < n; ++j) {
                ci s(i == j ? 1.0 : 0.0);
                for (int k = 0; k < n; ++k)
                    s = s - w.Y[static_cast<size_t>(i) * n + k] * w.JI[static_cast<size_t>(k) * n + j];
                w.M[static_cast<size_t>(i) * n + j] = s;
            }
        for (int j = 0; j < n; ++j) w.D[j] = w.xI[j] - ci(c[j]);
        // K = c - d + M (X - c), and the test K in int X
        bool inside = true;
        for (int i = 0; i < n && inside; ++i) {
            ci s = ci(c[i]) - w.d[i];
            for (int j = 0; j < n; ++j) s = w.M[static_cast<size_t>(i) * n + j] * w.D[j] + s;
            w.K[i] = s;
            inside = bounded(s) && interior(s, w.xI[i]);
        }
        if (inside) return true;
    }
    return false;
}

double max_abs(const cx* v, int n, bool imag_only) {
    double s = 0.0;
    for (int j = 0; j < n; ++j) s = std::max({s, std::fabs(v[j].im), imag_only ? 0.0 : std::fabs(v[j].re)});
    return s;
}

// The realness code of the root enclosed by K in the box X of a real system.
int8_t realness(const Work& w) {
    bool conj_inside = true, nonreal = false;
    for (int j = 0; j < w.n; ++j) {
        const ci& k = w.K[j];
        conj_inside = conj_inside && within(ci(k.re, -k.im), w.xI[j]);
        nonreal = nonreal || k.im.lo > 0.0 || k.im.hi < 0.0;
    }
    return conj_inside ? REAL : nonreal ? NON_REAL : UNKNOWN;
}

// The test of point b, its results in certified[b], radius[b], real[b].
void certify_point(const Program& P, const cx* A, const cx* x, bool real_system, bool sound, Work& w,
                   uint8_t& certified, double& radius, int8_t& real) {
    const int n = w.n;
    const double sqrt_eps = std::sqrt(std::numeric_limits<double>::epsilon());
    certified = 0;
    radius = ia::INF;
    real = UNKNOWN;
    bool finite = true;
    for (int j = 0; j < n; ++j) finite = finite && is_finite(x[j]);
    if (!finite || !sound) return;
    eval_double(P, w.c, A, x, w);
    if (!inverse_of(n, w.J.data(), w.LU.data(), w.Y.data())) return;
    for (int i = 0; i < n; ++i) {              // one Newton step: the centre of the box
        cx s;
        for (int k = 0; k < n; ++k) s = fma(w.Y[static_cast<size_t>(i) * n + k], w.H[k], s);
        w.cen[i] = x[i] - s;
    }
    bool ok = false;
    // a point that looks real: first the box centred on the real space (realness follows)
    if (real_system && max_abs(w.cen.data(), n, true) <= sqrt_eps * (1.0 + max_abs(w.cen.data(), n, false))) {
        for (int j = 0; j < n; ++j) w.rcen[j] = cx(w.cen[j].re, 0.0);
        ok = krawczyk_at(P, A, w.rcen.data(), w);
    }
    if (!ok) ok = krawczyk_at(P, A, w.cen.data(), w);
    if (!ok) return;
    // radius around x: xi lies in K, so |Re(xi - x)| <= max(x - K.lo, K.hi - x), rounded up
    double rad = 0.0;
    for (int j = 0; j < n; ++j) {
        const ci& k = w.K[j];
        rad = std::max({rad, ia::up(x[j].re - k.re.lo), ia::up(k.re.hi - x[j].re),
                        ia::up(x[j].im - k.im.lo), ia::up(k.im.hi - x[j].im)});
    }
    certified = 1;
    radius = rad;
    if (real_system) real = realness(w);
}

}  // namespace

void krawczyk_certify(const Program& P, const cx* c, const cx* A, const cx* X, size_t B, bool real_system,
                      int threads, uint8_t* certified, double* radius, int8_t* real) {
    const bool sound = ia::subnormals_work();      // else no point is certified here
    const int workers = std::max(1, std::min<int>(threads, static_cast<int>(B)));
    std::vector<Work> work;
    work.reserve(workers);
    for (int k = 0; k < workers; ++k) work.emplace_back(P, c);
    // each point's outcome depends on the point alone, not on the worker that tested it
    parallel_for(static_cast<int>(B), workers, [&](int b, int worker) {
        certify_point(P, A, X + static_cast<size_t>(b) * P.n, real_system, sound, work[worker], certified[b],
                      radius[b], real[b]);
    });
}

void outward(const double* x, size_t N, double* lo, double* hi) {
    for (size_t i = 0; i < N; ++i) {
        lo[i] = ia::down(x[i]);
        hi[i] = ia::up(x[i]);
    }
}

// sep[i, k] = 1 when the boxes x_i +- radius_i and x_k +- radius_k (real and imaginary parts
// of every coordinate) are disjoint: |Re or Im (x_i - x_k)_j| > radius_i + radius_k for some j,
// with the difference rounded down and the sum rounded up.
void box_separation(const cx* X, const double* radius, size_t B, int n, uint8_t* sep) {
    for (size_t i = 0; i < B; ++i) {
        sep[i * B + i] = 0;
        for (size_t k = i + 1; k < B; ++k) {
            const double s = ia::up(radius[i] + radius[k]);
            bool apart = false;
            for (int j = 0; j < n && !apart; ++j) {
                const cx a = X[i * n + j], b = X[k * n + j];
                apart = ia::down(std::fabs(a.re - b.re)) > s || ia::down(std::fabs(a.im - b.im)) > s;
            }
            sep[i * B + k] = sep[k * B + i] = apart ? 1 : 0;
        }
    }
}

}  // namespace hc
