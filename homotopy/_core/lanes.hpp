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

#if defined(__GNUC__)   // GCC and Clang: the lanes as vector types, so that every complex
                        // operation below is a handful of SIMD instructions (auto-vectorising
                        // the lane loops fails where the compiler cannot rule out aliasing)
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
