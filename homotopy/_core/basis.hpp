// Orthonormal bases of spans, rotated onto a reference basis (orthogonal Procrustes).
//
// For a parameter homotopy of a family whose equations can be replaced by any
// basis of their span (the roots are the same), the best target equations are
// an orthonormal basis of the span rotated as close as possible to the start
// system's orthonormal basis: Q W with W the unitary minimiser of ||Q W - B0||_F,
// the unitary polar factor of Q^H B0.
#pragma once

#include "cx.hpp"

namespace hc {

// I = A^-1 for a small k x k matrix (row-major) by Gauss-Jordan with partial pivoting; A is
// overwritten.  Returns false when a pivot is zero or not finite (I is then unspecified).
bool invert(cx* A, cx* I, int k);

// V: k vectors of length m (row-major k x m); B0: reference, m x k row-major with
// orthonormal columns.  out: m x k row-major, orthonormal columns spanning span(V),
// rotated onto B0.  work needs 4 * m * k + 6 * k * k entries.  Returns false if the
// vectors are (numerically) dependent or the polar iteration did not converge; the
// output is then the unrotated orthonormal basis.
bool aligned_basis(const cx* V, const cx* B0, int k, int m, cx* out, cx* work);

}  // namespace hc
