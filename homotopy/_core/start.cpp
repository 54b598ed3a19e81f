// The per-solve arithmetic of a linear-product start (homotopy.start.linear_product_homotopy),
// here because done in numpy it is some twenty-five calls on arrays of a few dozen numbers, a
// sixth of the time of one solve of a small system.
//
// From the standard normal draws of one solve (Python draws them, in the order of
// linear_product_start_system and then random_patches) and the structure cached per working
// system: the random linear forms (re + i im) / sqrt(2), the unit patch rows, the start
// coefficients (the expanded products of the forms, each equation scaled to unit norm), the
// start roots (per root and group one small linear system of the chosen forms and the patch
// row, Horn, Relative Orientation Revisited, App. C (75)-(77); LU with partial pivoting), and the
// merged coefficients of (1 - t) F + t gamma G (StraightLineHomotopy: the target's equations
// scaled to unit norm, delta = gamma b - a).  Plain formulas, each rounded on its own
// (-ffp-contract=off), a division by a real number taken as a product with its reciprocal as
// numpy does: the numbers agree with numpy's to rounding, not bit for bit (numpy's complex
// products and norms take other roundings, LAPACK another elimination order).
#include "start.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace {

using hc::cx;

// 1 / a by one division (the conjugate over |a|^2): the matrices' entries are of unit order (forms
// of standard normal entries, unit patch rows), so |a|^2 neither overflows nor underflows unless
// a is zero, which gives a non-finite inverse.  Division is the slow operation here.
cx reciprocal(cx a) {
    const double w = 1.0 / (a.re * a.re + a.im * a.im);
    return {a.re * w, -a.im * w};
}

// The norm of equation k's coefficients c[t] (those with eq[t] == k) as M sqrt(sum (|c| / M)^2),
// M the largest |c|: no overflow up to the largest double, no digits lost below 1e-154.
double scaled_norm(const cx* c, const std::vector<int64_t>& eq, int64_t k) {
    double big = 0.0, s2 = 0.0;
    for (size_t t = 0; t < eq.size(); ++t)
        if (eq[t] == k) big = std::max(big, std::hypot(c[t].re, c[t].im));
    if (!(big > 0.0)) return 0.0;
    for (size_t t = 0; t < eq.size(); ++t)
        if (eq[t] == k) {
            const double q = std::hypot(c[t].re, c[t].im) / big;
            s2 += q * q;
        }
    return big * std::sqrt(s2);
}

// Solves M x = e_{m-1} (M row-major, m x m, overwritten) by LU with partial pivoting (the
// largest |re| + |im| in the column, as LAPACK's zgetrf); a zero pivot gives non-finite x.
void solve_last_unit(cx* M, cx* x, cx* inv, int m) {
    for (int i = 0; i < m; ++i) x[i] = cx(i == m - 1 ? 1.0 : 0.0);
    for (int k = 0; k < m; ++k) {
        int p = k;
        double best = -1.0;
        for (int i = k; i < m; ++i) {
            double v = std::fabs(M[i * m + k].re) + std::fabs(M[i * m + k].im);
            if (v > best) best = v, p = i;
        }
        if (p != k) {
            for (int j = 0; j < m; ++j) std::swap(M[k * m + j], M[p * m + j]);
            std::swap(x[k], x[p]);
        }
        inv[k] = reciprocal(M[k * m + k]);
        for (int i = k + 1; i < m; ++i) {
            cx l = M[i * m + k] * inv[k];
            for (int j = k + 1; j < m; ++j) M[i * m + j] -= l * M[k * m + j];
            x[i] -= l * x[k];
        }
    }
    for (int k = m - 1; k >= 0; --k) {
        cx s = x[k];
        for (int j = k + 1; j < m; ++j) s -= M[k * m + j] * x[j];
        x[k] = s * inv[k];
    }
}

}  // namespace

namespace hc {

void LinearProductStart::check() const {
    auto fail = [](const std::string& what) { throw std::invalid_argument(what); };
    auto in_range = [&](const std::vector<int64_t>& v, int64_t bound, const char* name) {
        for (int64_t i : v)
            if (i < 0 || i >= bound) fail(std::string(name) + ": index out of range");
    };
    if (n < 1 || m < 0 || n_draws < 0 || n_forms < 0 || n_roots < 0 || n_merged < 0 || d_max < 1)
        fail("sizes must be non-negative");
    if (static_cast<int64_t>(draw.size()) != 2 * n_values) fail("draw must have two entries per value");
    in_range(draw, n_draws, "draw");
    if (static_cast<int64_t>(patch_col.size()) != n_values - n_forms)
        fail("patch_col must have one column per patch value");
    in_range(patch_col, n, "patch_col");
    if (group_start.size() < 2 || group_start.front() != 0 || group_start.back() != n_values - n_forms ||
        !std::is_sorted(group_start.begin(), group_start.end()))
        fail("group_start must run from 0 to the number of patch values");
    if (static_cast<int64_t>(combo.size()) != static_cast<int64_t>(combo_term.size()) * d_max)
        fail("combo must have shape (C, d_max) with C = len(combo_term)");
    in_range(combo, n_values + 1, "combo");
    in_range(term_eq, std::max<int64_t>(m, 1), "term_eq");
    in_range(combo_term, static_cast<int64_t>(term_eq.size()), "combo_term");
    int64_t need = 0;
    for (size_t k = 0; k < groups(); ++k) {
        const int64_t mg = group_start[k + 1] - group_start[k];
        need += n_roots * mg * mg;
    }
    if (static_cast<int64_t>(gather.size()) != need) fail("gather must hold R m_g^2 entries per group");
    in_range(gather, n_values, "gather");
    in_range(target_index, n_merged, "target_index");
    if (target_eq.size() != target_index.size()) fail("target_eq must match target_index");
    in_range(target_eq, std::max<int64_t>(m, 1), "target_eq");
    if (start_index.size() != term_eq.size()) fail("start_index must have one entry per start term");
    in_range(start_index, n_merged, "start_index");
}

std::vector<int64_t> LinearProductStart::layout() const {
    std::vector<int64_t> at{0};
    for (int64_t size : {static_cast<int64_t>(groups()) * n, n_roots * n, n_merged, n_merged, n_merged,
                         int64_t(1), (m + 1) / 2})
        at.push_back(at.back() + size);
    return at;
}

bool LinearProductStart::assemble(const double* d, const cx* cF, cx gamma, cx* out) const {
    const std::vector<int64_t> at = layout();
    const size_t G = groups(), T = term_eq.size(), C = combo_term.size();
    std::fill(out, out + at.back(), cx());
    cx *A = out + at[0], *X = out + at[1], *a = out + at[2], *b = out + at[3], *delta = out + at[4];
    double* scale = reinterpret_cast<double*>(out + at[6]);
    out[at[5]] = gamma;
    std::vector<cx> values(n_values + 1), coef(T);
    std::vector<double> norm(m);
    int64_t m_max = 1;
    for (size_t k = 0; k < G; ++k) m_max = std::max(m_max, group_start[k + 1] - group_start[k]);
    std::vector<cx> M(m_max * m_max), x(m_max), inv(m_max);

    const double r2 = 1.0 / std::sqrt(2.0);      // the forms
    for (int64_t i = 0; i < n_forms; ++i) values[i] = cx(d[draw[2 * i]] * r2, d[draw[2 * i + 1]] * r2);
    for (size_t k = 0; k < G; ++k) {               // the unit patch rows
        const int64_t lo = n_forms + group_start[k], hi = n_forms + group_start[k + 1];
        double sr = 0.0, si = 0.0;
        for (int64_t i = lo; i < hi; ++i) sr += d[draw[2 * i]] * d[draw[2 * i]];
        for (int64_t i = lo; i < hi; ++i) si += d[draw[2 * i + 1]] * d[draw[2 * i + 1]];
        const double s = 1.0 / std::sqrt(sr + si);
        for (int64_t i = lo; i < hi; ++i) {
            values[i] = cx(d[draw[2 * i]] * s, d[draw[2 * i + 1]] * s);
            A[k * n + patch_col[i - n_forms]] = values[i];
        }
    }
    values[n_values] = cx(1.0);
    for (size_t c = 0; c < C; ++c) {               // the expanded products, summed per term
        const int64_t* f = &combo[c * d_max];
        cx p = values[f[0]];
        for (int64_t j = 1; j < d_max; ++j)
            if (f[j] != n_values) p = p * values[f[j]];
        coef[combo_term[c]] += p;
    }
    for (size_t t = 0; t < T; ++t) norm[term_eq[t]] += norm2(coef[t]);     // each equation to unit norm
    for (auto& v : norm) v = 1.0 / std::sqrt(v);
    for (size_t t = 0; t < T; ++t) coef[t] *= norm[term_eq[t]];

    bool finite = true;
    const int64_t* q = gather.data();             // the start roots, group by group
    for (size_t k = 0; k < G; ++k) {
        const int64_t lo = group_start[k], mg = group_start[k + 1] - lo;
        for (int64_t r = 0; r < n_roots; ++r, q += mg * mg) {
            for (int64_t e = 0; e < mg * mg; ++e) M[e] = values[q[e]];
            solve_last_unit(M.data(), x.data(), inv.data(), static_cast<int>(mg));
            for (int64_t j = 0; j < mg; ++j) {
                X[r * n + patch_col[lo + j]] = x[j];
                finite = finite && hc::is_finite(x[j]);
            }
        }
    }

    std::fill(norm.begin(), norm.end(), 0.0);     // the homotopy: the target's equations to unit norm
    for (size_t t = 0; t < target_eq.size(); ++t) norm[target_eq[t]] += norm2(cF[t]);
    for (int64_t k = 0; k < m; ++k) {
        // where |c|^2 overflows or loses digits, the norm as homotopy._scaled_norms takes it
        scale[k] = norm[k] > 1e-280 && norm[k] < 1e280 ? std::sqrt(norm[k])
                                                       : std::max(scaled_norm(cF, target_eq, k), 1e-150);
        norm[k] = 1.0 / scale[k];
    }
    for (size_t t = 0; t < target_eq.size(); ++t) a[target_index[t]] += cF[t] * norm[target_eq[t]];
    for (size_t t = 0; t < T; ++t) b[start_index[t]] += coef[t];
    for (int64_t u = 0; u < n_merged; ++u) delta[u] = gamma * b[u] - a[u];
    return finite;
}

}  // namespace hc
