#include "basis.hpp"

#include <algorithm>
#include <cmath>

namespace hc {

bool invert(cx* A, cx* I, int k) {
    for (int i = 0; i < k * k; ++i) I[i] = cx((i % (k + 1)) == 0 ? 1.0 : 0.0);
    for (int c = 0; c < k; ++c) {
        int p = c;
        for (int r = c + 1; r < k; ++r)
            if (norm2(A[r * k + c]) > norm2(A[p * k + c])) p = r;
        if (!(norm2(A[p * k + c]) > 0.0)) return false;
        for (int j = 0; j < k; ++j) {
            std::swap(A[c * k + j], A[p * k + j]);
            std::swap(I[c * k + j], I[p * k + j]);
        }
        const cx inv = inverse(A[c * k + c]);
        for (int j = 0; j < k; ++j) {
            A[c * k + j] = A[c * k + j] * inv;
            I[c * k + j] = I[c * k + j] * inv;
        }
        for (int r = 0; r < k; ++r) {
            if (r == c) continue;
            const cx f = A[r * k + c];
            if (f == cx()) continue;
            for (int j = 0; j < k; ++j) {
                A[r * k + j] -= f * A[c * k + j];
                I[r * k + j] -= f * I[c * k + j];
            }
        }
    }
    return true;
}

namespace {

double frobenius(const cx* A, int n) {
    double s = 0.0;
    for (int i = 0; i < n; ++i) s += norm2(A[i]);
    return std::sqrt(s);
}

}  // namespace

bool aligned_basis(const cx* V, const cx* B0, int k, int m, cx* out, cx* work) {
    cx* Q = work;                 // k x m, rows orthonormal
    cx* X = Q + k * m;            // k x k
    cx* Xi = X + k * k;
    cx* T = Xi + k * k;
    cx* Xn = T + k * k;
    // modified Gram-Schmidt, twice ("twice is enough"), on the rows of V
    bool ok = true;
    for (int i = 0; i < k; ++i) {
        cx* qi = Q + i * m;
        for (int j = 0; j < m; ++j) qi[j] = V[i * m + j];
        const double n0 = frobenius(qi, m);
        for (int pass = 0; pass < 2; ++pass)
            for (int r = 0; r < i; ++r) {
                const cx* qr = Q + r * m;
                cx ip;
                for (int j = 0; j < m; ++j) ip += cmul_conj(qr[j], qi[j]);
                for (int j = 0; j < m; ++j) qi[j] -= ip * qr[j];
            }
        const double nrm = frobenius(qi, m);
        if (!(nrm > 1e-14 * n0) || !std::isfinite(nrm)) ok = false;
        const double s = nrm > 0.0 ? 1.0 / nrm : 0.0;
        for (int j = 0; j < m; ++j) qi[j] *= s;
    }
    // C = Q^H B0 ... as rows: C[i][c] = sum_j conj(Q[i][j]) B0[j][c]
    for (int i = 0; i < k; ++i)
        for (int c = 0; c < k; ++c) {
            cx s;
            for (int j = 0; j < m; ++j) s += cmul_conj(Q[i * m + j], B0[j * k + c]);
            X[i * k + c] = s;
        }
    // unitary polar factor of C by the scaled Newton iteration X <- (z X + X^-H / z) / 2
    bool converged = false;
    for (int it = 0; ok && it < 60; ++it) {
        std::copy(X, X + k * k, T);
        if (!invert(T, Xi, k)) {
            ok = false;
            break;
        }
        const double nx = frobenius(X, k * k), ni = frobenius(Xi, k * k);
        const double z = std::sqrt(ni / nx);
        double diff = 0.0;
        for (int i = 0; i < k; ++i)
            for (int c = 0; c < k; ++c) {
                const cx v = 0.5 * (z * X[i * k + c] + (1.0 / z) * conj(Xi[c * k + i]));
                diff += norm2(v - X[i * k + c]);
                Xn[i * k + c] = v;
            }
        std::copy(Xn, Xn + k * k, X);
        if (std::sqrt(diff) <= 1e-15 * std::sqrt(double(k))) {
            converged = true;
            break;
        }
    }
    if (!(ok && converged))
        for (int i = 0; i < k * k; ++i) X[i] = cx((i % (k + 1)) == 0 ? 1.0 : 0.0);
    // out = Q^T W  (m x k): out[j][c] = sum_i Q[i][j] W[i][c]
    for (int j = 0; j < m; ++j)
        for (int c = 0; c < k; ++c) {
            cx s;
            for (int i = 0; i < k; ++i) s += Q[i * m + j] * X[i * k + c];
            out[j * k + c] = s;
        }
    return ok && converged;
}

}  // namespace hc
