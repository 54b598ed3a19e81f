// Minimal complex arithmetic for the tracking core.
//
// std::complex<double> multiplication is specified with full C99 Annex G
// semantics (NaN/inf recovery), which compilers implement as a library call
// unless -fcx-limited-range is given.  The kernels only need the textbook
// formulas, so they use this plain aggregate, which has the same memory
// layout as std::complex<double> and numpy's complex128.
#pragma once

#include <cmath>

namespace hc {

struct cx {
    double re = 0.0;
    double im = 0.0;
    constexpr cx() = default;
    constexpr cx(double r, double i = 0.0) : re(r), im(i) {}
};

inline cx operator+(cx a, cx b) { return {a.re + b.re, a.im + b.im}; }
inline cx operator-(cx a, cx b) { return {a.re - b.re, a.im - b.im}; }
inline cx operator-(cx a) { return {-a.re, -a.im}; }
inline cx operator*(cx a, cx b) { return {a.re * b.re - a.im * b.im, a.re * b.im + a.im * b.re}; }
inline cx operator*(double s, cx a) { return {s * a.re, s * a.im}; }
inline cx operator*(cx a, double s) { return {s * a.re, s * a.im}; }
inline cx& operator+=(cx& a, cx b) { a.re += b.re; a.im += b.im; return a; }
inline cx& operator-=(cx& a, cx b) { a.re -= b.re; a.im -= b.im; return a; }
inline cx& operator*=(cx& a, double s) { a.re *= s; a.im *= s; return a; }
inline bool operator==(cx a, cx b) { return a.re == b.re && a.im == b.im; }

inline cx conj(cx a) { return {a.re, -a.im}; }
inline double norm2(cx a) { return a.re * a.re + a.im * a.im; }
inline double abs(cx a) { return std::hypot(a.re, a.im); }
inline bool is_finite(cx a) { return std::isfinite(a.re) && std::isfinite(a.im); }

// a * b + c
inline cx fma(cx a, cx b, cx c) {
    return {c.re + a.re * b.re - a.im * b.im, c.im + a.re * b.im + a.im * b.re};
}
// conj(a) * b
inline cx cmul_conj(cx a, cx b) { return {a.re * b.re + a.im * b.im, a.re * b.im - a.im * b.re}; }

// 1 / a, scaled so that neither huge nor tiny |a| overflows.
inline cx inverse(cx a) {
    double s = std::fabs(a.re) > std::fabs(a.im) ? std::fabs(a.re) : std::fabs(a.im);
    if (s == 0.0) return {INFINITY, INFINITY};
    double r = a.re / s, i = a.im / s;
    double d = (r * r + i * i) * s;
    return {r / d, -i / d};
}
inline cx operator/(cx a, cx b) { return a * inverse(b); }

}  // namespace hc
