// Python bindings of the adaptive precision tracker and of the double-double kernels
// (registered from module.cpp; the door is homotopy/tracker.py).
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

#include <complex>
#include <cstdint>
#include <string>
#include <vector>

#include "amp.hpp"
#include "dd.hpp"

namespace nb = nanobind;
using namespace nb::literals;
using hc::cx;

namespace {

using cplx = std::complex<double>;
template <class T>
using In = nb::ndarray<const T, nb::c_contig, nb::device::cpu>;
template <class T>
using Buf = nb::ndarray<T, nb::c_contig, nb::device::cpu>;

void need(bool ok, const std::string& what) {
    if (!ok) throw nb::value_error(what.c_str());
}
const cx* cp(const In<cplx>& a) { return reinterpret_cast<const cx*>(a.data()); }
cx* cp(Buf<cplx>& a) { return reinterpret_cast<cx*>(a.data()); }

// rows (N or 1, T) of a coefficient array: the row of instance i
const cx* row(const In<cplx>& a, size_t i) { return cp(a) + (a.shape(0) == 1 ? 0 : i * a.shape(1)); }

void check_coefs(const In<cplx>& a, size_t N, const hc::Program& P, const char* name) {
    need(a.ndim() == 2 && a.shape(1) == static_cast<size_t>(P.n_terms) && (a.shape(0) == N || a.shape(0) == 1),
         std::string(name) + " must have shape (N or 1, n_terms)");
}

// Paths over instances x paths with adaptive precision; x and x_lo (N, P, n) in place,
// ints (N, P, A_N_INTS) and floats (N, P, A_N_FLOATS) written for the active paths.
void track_amp(const hc::Program& P, In<cplx> a_hi, In<cplx> a_lo, In<cplx> d_hi, In<cplx> d_lo, Buf<cplx> x,
               Buf<cplx> x_lo, In<cplx> waypoints, In<uint8_t> active, const hc::Settings& s,
               const hc::AmpSettings& amp, Buf<int32_t> ints, Buf<double> floats, int threads) {
    need(x.ndim() == 3 && x.shape(2) == static_cast<size_t>(P.n), "x must have shape (N, P, n)");
    const size_t N = x.shape(0), Pn = x.shape(1), n = P.n;
    need(x_lo.ndim() == 3 && x_lo.shape(0) == N && x_lo.shape(1) == Pn && x_lo.shape(2) == n,
         "x_lo must have the shape of x");
    check_coefs(a_hi, N, P, "a_hi");
    check_coefs(a_lo, N, P, "a_lo");
    check_coefs(d_hi, N, P, "d_hi");
    check_coefs(d_lo, N, P, "d_lo");
    need(waypoints.ndim() == 1 && waypoints.shape(0) >= 2, "waypoints must have shape (K + 1,), K >= 1");
    need(active.ndim() == 2 && active.shape(0) == N && active.shape(1) == Pn, "active must have shape (N, P)");
    need(ints.ndim() == 3 && ints.shape(0) == N && ints.shape(1) == Pn && ints.shape(2) == hc::A_N_INTS,
         "ints must have shape (N, P, 5)");
    need(floats.ndim() == 3 && floats.shape(0) == N && floats.shape(1) == Pn && floats.shape(2) == hc::A_N_FLOATS,
         "floats must have shape (N, P, 8)");
    std::vector<hc::AmpJob> jobs;
    for (size_t k = 0; k < N * Pn; ++k) {
        if (!active.data()[k]) continue;
        const size_t i = k / Pn;
        hc::AmpJob j;
        j.a_hi = row(a_hi, i);
        j.a_lo = row(a_lo, i);
        j.d_hi = row(d_hi, i);
        j.d_lo = row(d_lo, i);
        j.waypoints = cp(waypoints);
        j.n_segments = static_cast<int>(waypoints.shape(0) - 1);
        j.x = cp(x) + k * n;
        j.x_lo = cp(x_lo) + k * n;
        j.ints = ints.data() + k * hc::A_N_INTS;
        j.floats = floats.data() + k * hc::A_N_FLOATS;
        jobs.push_back(j);
    }
    nb::gil_scoped_release release;
    hc::run_amp(P, s, amp, jobs.data(), static_cast<int>(jobs.size()), threads);
}

// Elementwise double-double complex arithmetic on (hi, lo) arrays of one shape, for
// testing: op 0 a + b, 1 a - b, 2 a * b, 3 a / b, 4 sqrt(Re a) (real).
void dd_arith(int op, In<cplx> a_hi, In<cplx> a_lo, In<cplx> b_hi, In<cplx> b_lo, Buf<cplx> out_hi,
              Buf<cplx> out_lo) {
    const size_t m = a_hi.size();
    need(a_lo.size() == m && b_hi.size() == m && b_lo.size() == m && out_hi.size() == m && out_lo.size() == m,
         "dd_arith: every array must have the same size");
    need(op >= 0 && op <= 4, "dd_arith: op must be 0..4");
    nb::gil_scoped_release release;
    for (size_t k = 0; k < m; ++k) {
        const hc::cdd a(cp(a_hi)[k], cp(a_lo)[k]), b(cp(b_hi)[k], cp(b_lo)[k]);
        hc::cdd r;
        switch (op) {
            case 0: r = a + b; break;
            case 1: r = a - b; break;
            case 2: r = a * b; break;
            case 3: r = a / b; break;
            default: r = hc::cdd(sqrt(a.re), hc::dd()); break;
        }
        cp(out_hi)[k] = hc::hi(r);
        cp(out_lo)[k] = hc::lo(r);
    }
}

}  // namespace

namespace hc {

void register_amp(nb::module_& m) {
    nb::class_<AmpSettings>(m, "AmpSettings")
        .def(nb::init<>())
        .def_rw("sigma1", &AmpSettings::sigma1)
        .def_rw("sigma2", &AmpSettings::sigma2)
        .def_rw("final_tol", &AmpSettings::final_tol)
        .def_rw("start_high", &AmpSettings::start_high)
        .def_rw("mixed", &AmpSettings::mixed)
        .def_rw("track", &AmpSettings::track)
        .def_rw("refine_iterations", &AmpSettings::refine_iterations)
        .def_rw("refine_tol_high", &AmpSettings::refine_tol_high);
    m.def("track_amp", &track_amp, "program"_a, "a_hi"_a, "a_lo"_a, "d_hi"_a, "d_lo"_a, "x"_a, "x_lo"_a,
          "waypoints"_a, "active"_a, "settings"_a, "amp"_a, "ints"_a, "floats"_a, "threads"_a);
    m.def("dd_arith", &dd_arith, "op"_a, "a_hi"_a, "a_lo"_a, "b_hi"_a, "b_lo"_a, "out_hi"_a, "out_lo"_a);
}

}  // namespace hc
