// The per-solve arithmetic of a linear-product start (start.cpp): the structure of one
// working system's start, cached per structure, and the numbers of one solve from its draws.
#pragma once

#include <cstdint>
#include <vector>

#include "cx.hpp"

namespace hc {

// Where each random number goes and which numbers make each coefficient and each root's
// linear system (see homotopy/start.py, _linear_product_setup).  Values: n_forms random forms,
// then the patch values group by group, then (index n_values) the number 1.
struct LinearProductStart {
    int64_t n = 0, m = 0, n_draws = 0, n_forms = 0, n_values = 0, d_max = 1, n_roots = 0, n_merged = 0;
    std::vector<int64_t> draw;          // (2 n_values) the draw of the real, imaginary part of each value
    std::vector<int64_t> patch_col;     // the column of each patch value
    std::vector<int64_t> group_start;   // (groups + 1) offsets of each group's patch values
    std::vector<int64_t> combo;         // (C, d_max) values multiplied for each expanded product
    std::vector<int64_t> combo_term;    // (C) the start term each product adds to
    std::vector<int64_t> term_eq;       // (T) the equation of each start term
    std::vector<int64_t> gather;        // per group (R, m_g, m_g): the values of each root's matrix
    std::vector<int64_t> target_index, target_eq, start_index;   // into the merged terms (U)

    size_t groups() const { return group_start.size() - 1; }

    // Throws std::invalid_argument naming the first array that does not fit the sizes.
    void check() const;

    // Where assemble writes each output in its buffer of complex numbers: A (groups, n), X0
    // (R, n), a, b, delta (U each), gamma (1), the target's equation scale (m doubles, in
    // ceil(m / 2) complex slots); the last entry is the buffer's length.
    std::vector<int64_t> layout() const;

    // One solve's numbers from its n_draws standard normals, the target's term coefficients
    // (target_index.size()) and gamma, into out (layout().back()); returns whether every start
    // root is finite (a singular linear system gives non-finite ones).
    bool assemble(const double* draws, const cx* target, cx gamma, cx* out) const;
};

}  // namespace hc
