// Lane-parallel arithmetic: W paths advance in lockstep, one complex number
// per lane in structure-of-arrays form, so that every operation of the step
// is a short loop over lanes that the compiler turns into SIMD instructions,
// and the dependency chains of one path (accumulations, triangular solves)
// overlap with those of the other lanes.
#pragma once

#include <algorithm>
#include <cmath>

#include "cx.hpp"

namespace hc {

#define HC_LANES _Pragma("GCC ivdep") for (int l = 0; l < W; ++l)

// GCC and Clang: the lanes as vector types, so that every complex operation below is a handful
// of SIMD instructions (auto-vectorising the lane loops fails where the compiler cannot rule out
// aliasing); elsewhere, or with HC_NO_VECTOR_LANES defined (a check that both give the same
// bits), arrays of W numbers.
#if defined(__GNUC__) && !defined(HC_NO_VECTOR_LANES)
template <int W>
struct LaneVector;
template <>
struct LaneVector<2> {
    typedef double type __attribute__((vector_size(2 * sizeof(double))));
};
template <>
struct LaneVector<4> {
    typedef double type __attribute__((vector_size(4 * sizeof(double))));
};

template <int W>
struct V {
    typename LaneVector<W>::type re;
    typename LaneVector<W>::type im;
};
#define HC_VECTOR_LANES 1
#else
template <int W>
struct V {
    double re[W];
    double im[W];
};
#define HC_VECTOR_LANES 0
#endif

template <int W>
inline void vzero(V<W>& a) {
    HC_LANES {
        a.re[l] = 0.0;
        a.im[l] = 0.0;
    }
}
template <int W>
inline void vset(V<W>& a, double re, double im = 0.0) {
    HC_LANES {
        a.re[l] = re;
        a.im[l] = im;
    }
}
template <int W>
inline void vcopy(V<W>& a, const V<W>& b) {
#if HC_VECTOR_LANES
    a.re = b.re;
    a.im = b.im;
#else
    HC_LANES {
        a.re[l] = b.re[l];
        a.im[l] = b.im[l];
    }
#endif
}
// acc += a * b
template <int W>
inline void vfma(V<W>& acc, const V<W>& a, const V<W>& b) {
#if HC_VECTOR_LANES
    const auto ar = a.re, ai = a.im, br = b.re, bi = b.im;
    acc.re += ar * br - ai * bi;
    acc.im += ar * bi + ai * br;
#else
    HC_LANES {
        const double ar = a.re[l], ai = a.im[l], br = b.re[l], bi = b.im[l];
        acc.re[l] += ar * br - ai * bi;
        acc.im[l] += ar * bi + ai * br;
    }
#endif
}
// acc += s * a * b  (s real, shared by the lanes)
template <int W>
inline void vfma_scaled(V<W>& acc, double s, const V<W>& a, const V<W>& b) {
#if HC_VECTOR_LANES
    const auto ar = s * a.re, ai = s * a.im, br = b.re, bi = b.im;
    acc.re += ar * br - ai * bi;
    acc.im += ar * bi + ai * br;
#else
    HC_LANES {
        const double ar = s * a.re[l], ai = s * a.im[l], br = b.re[l], bi = b.im[l];
        acc.re[l] += ar * br - ai * bi;
        acc.im[l] += ar * bi + ai * br;
    }
#endif
}
// acc -= a * b
template <int W>
inline void vfms(V<W>& acc, const V<W>& a, const V<W>& b) {
#if HC_VECTOR_LANES
    const auto ar = a.re, ai = a.im, br = b.re, bi = b.im;
    acc.re -= ar * br - ai * bi;
    acc.im -= ar * bi + ai * br;
#else
    HC_LANES {
        const double ar = a.re[l], ai = a.im[l], br = b.re[l], bi = b.im[l];
        acc.re[l] -= ar * br - ai * bi;
        acc.im[l] -= ar * bi + ai * br;
    }
#endif
}
// r = a * b
template <int W>
inline void vmul(V<W>& r, const V<W>& a, const V<W>& b) {
#if HC_VECTOR_LANES
    const auto ar = a.re, ai = a.im, br = b.re, bi = b.im;
    r.re = ar * br - ai * bi;
    r.im = ar * bi + ai * br;
#else
    HC_LANES {
        const double ar = a.re[l], ai = a.im[l], br = b.re[l], bi = b.im[l];
        r.re[l] = ar * br - ai * bi;
        r.im[l] = ar * bi + ai * br;
    }
#endif
}
// r = a + b
template <int W>
inline void vadd(V<W>& r, const V<W>& a, const V<W>& b) {
#if HC_VECTOR_LANES
    r.re = a.re + b.re;
    r.im = a.im + b.im;
#else
    HC_LANES {
        r.re[l] = a.re[l] + b.re[l];
        r.im[l] = a.im[l] + b.im[l];
    }
#endif
}
// r = c + t * d, per-lane t
template <int W>
inline void vaxpy(V<W>& r, const V<W>& t, const V<W>& d, const V<W>& c) {
#if HC_VECTOR_LANES
    const auto tr = t.re, ti = t.im, dr = d.re, di = d.im;
    r.re = c.re + tr * dr - ti * di;
    r.im = c.im + tr * di + ti * dr;
#else
    HC_LANES {
        const double tr = t.re[l], ti = t.im[l], dr = d.re[l], di = d.im[l];
        r.re[l] = c.re[l] + tr * dr - ti * di;
        r.im[l] = c.im[l] + tr * di + ti * dr;
    }
#endif
}
// r = -a
template <int W>
inline void vneg(V<W>& r, const V<W>& a) {
#if HC_VECTOR_LANES
    r.re = -a.re;
    r.im = -a.im;
#else
    HC_LANES {
        r.re[l] = -a.re[l];
        r.im[l] = -a.im[l];
    }
#endif
}
// per-lane 1 / a, scaled against overflow (inf where a == 0)
template <int W>
inline void vinverse(V<W>& r, const V<W>& a) {
    HC_LANES {
        const double ar = a.re[l], ai = a.im[l];
        const double s = std::max(std::fabs(ar), std::fabs(ai));
        const double xr = ar / s, xi = ai / s;
        const double d = (xr * xr + xi * xi) * s;
        r.re[l] = xr / d;
        r.im[l] = -xi / d;
    }
}

// ---------------------------------------------------------------- real lanes and lane masks
// R<W>: one real number per lane; Mask<W>: all bits set in the lanes where a condition holds.
// Writing single lanes of a vector in memory and reading it back whole stalls the load
// (the store cannot be forwarded), so the kernels move data between lanes' vectors by
// selecting whole vectors under a mask instead.
#if HC_VECTOR_LANES
template <int W>
struct LaneMaskVector;
template <>
struct LaneMaskVector<2> {
    typedef long long type __attribute__((vector_size(2 * sizeof(long long))));
};
template <>
struct LaneMaskVector<4> {
    typedef long long type __attribute__((vector_size(4 * sizeof(long long))));
};
template <int W>
using R = typename LaneVector<W>::type;
template <int W>
using Mask = typename LaneMaskVector<W>::type;

template <int W>
inline R<W> rset(double v) {
    return R<W>{} + v;
}
template <int W>
inline Mask<W> mask_none() {
    return Mask<W>{};
}
// a > b per lane (false where either is NaN)
template <int W>
inline Mask<W> rgreater(R<W> a, R<W> b) {
    return a > b;
}
template <int W>
inline Mask<W> requal(R<W> a, R<W> b) {
    return a == b;
}
// m ? a : b per lane, bit for bit
template <int W>
inline R<W> rselect(Mask<W> m, R<W> a, R<W> b) {
    return (R<W>)(((Mask<W>)a & m) | ((Mask<W>)b & ~m));
}
template <int W>
inline R<W> rabs(R<W> a) {
    return (R<W>)((Mask<W>)a & (Mask<W>{} + 0x7fffffffffffffffLL));
}
template <int W>
inline R<W> vnorm2(const V<W>& a) {
    return a.re * a.re + a.im * a.im;
}
#else
template <int W>
struct R {
    double v[W];
    double& operator[](int l) { return v[l]; }
    double operator[](int l) const { return v[l]; }
};
template <int W>
struct Mask {
    long long v[W];
    long long& operator[](int l) { return v[l]; }
    long long operator[](int l) const { return v[l]; }
};
template <int W>
inline R<W> rset(double v) {
    R<W> r;
    for (int l = 0; l < W; ++l) r[l] = v;
    return r;
}
template <int W>
inline Mask<W> mask_none() {
    Mask<W> m;
    for (int l = 0; l < W; ++l) m[l] = 0;
    return m;
}
template <int W>
inline Mask<W> rgreater(R<W> a, R<W> b) {
    Mask<W> m;
    for (int l = 0; l < W; ++l) m[l] = a[l] > b[l] ? -1 : 0;
    return m;
}
template <int W>
inline Mask<W> requal(R<W> a, R<W> b) {
    Mask<W> m;
    for (int l = 0; l < W; ++l) m[l] = a[l] == b[l] ? -1 : 0;
    return m;
}
template <int W>
inline R<W> rselect(Mask<W> m, R<W> a, R<W> b) {
    R<W> r;
    for (int l = 0; l < W; ++l) r[l] = m[l] ? a[l] : b[l];
    return r;
}
template <int W>
inline R<W> rabs(R<W> a) {
    R<W> r;
    for (int l = 0; l < W; ++l) r[l] = std::fabs(a[l]);
    return r;
}
template <int W>
inline R<W> vnorm2(const V<W>& a) {
    R<W> r;
    for (int l = 0; l < W; ++l) r[l] = a.re[l] * a.re[l] + a.im[l] * a.im[l];
    return r;
}
#endif

template <int W>
inline Mask<W> mask_of(const bool* b) {
    Mask<W> m = mask_none<W>();
    for (int l = 0; l < W; ++l) m[l] = b[l] ? -1 : 0;
    return m;
}
template <int W>
inline bool mask_any(const Mask<W>& m) {
    bool any = false;
    for (int l = 0; l < W; ++l) any = any || m[l] != 0;
    return any;
}
// a = m ? b : a per lane
template <int W>
inline void vselect(V<W>& a, const Mask<W>& m, const V<W>& b) {
#if HC_VECTOR_LANES
    a.re = rselect<W>(m, b.re, a.re);
    a.im = rselect<W>(m, b.im, a.im);
#else
    for (int l = 0; l < W; ++l)
        if (m[l]) {
            a.re[l] = b.re[l];
            a.im[l] = b.im[l];
        }
#endif
}
// swap a and b in the lanes of m
template <int W>
inline void vswap(V<W>& a, V<W>& b, const Mask<W>& m) {
    const V<W> t = a;
    vselect(a, m, b);
    vselect(b, m, t);
}
// r[l] = src[idx[l]][l]: every lane from its own element (built in registers, stored whole)
template <int W>
inline void vgather(V<W>& r, const V<W>* src, const int* idx) {
#if HC_VECTOR_LANES
    R<W> re, im;
    for (int l = 0; l < W; ++l) {
        re[l] = src[idx[l]].re[l];
        im[l] = src[idx[l]].im[l];
    }
    r.re = re;
    r.im = im;
#else
    for (int l = 0; l < W; ++l) {
        r.re[l] = src[idx[l]].re[l];
        r.im[l] = src[idx[l]].im[l];
    }
#endif
}
// per-lane 1 / a as vinverse, vectorised (the same operations: max(|re|, |im|) as std::max)
template <int W>
inline void vinverse_lanes(V<W>& r, const V<W>& a) {
#if HC_VECTOR_LANES
    const R<W> ar = a.re, ai = a.im;
    const R<W> fa = rabs<W>(ar), fi = rabs<W>(ai);
    const R<W> s = rselect<W>(fa < fi, fi, fa);
    const R<W> xr = ar / s, xi = ai / s;
    const R<W> d = (xr * xr + xi * xi) * s;
    r.re = xr / d;
    r.im = -xi / d;
#else
    vinverse(r, a);
#endif
}

template <int W>
inline cx lane(const V<W>& a, int l) {
    return {a.re[l], a.im[l]};
}
template <int W>
inline void set_lane(V<W>& a, int l, cx z) {
    a.re[l] = z.re;
    a.im[l] = z.im;
}

}  // namespace hc
