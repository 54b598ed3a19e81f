// The structure of a polynomial homotopy: monomials, terms, Jacobian entries.
//
// A Program holds everything about H(x, t) that does not depend on the
// coefficients: m polynomial equations in n working variables split into
// n - m projective groups (one moving patch row per group), the terms
// (equation, monomial), a monomial basis closed under "drop the first
// variable" so that every monomial is one product away from its parent, and
// for the Jacobian the pairs (term, variable) with the monomial x^(e - e_j).
// Coefficients come separately, per instance: term k has c_k(t) = a_k + t d_k.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace hc {

struct Program {
    int n = 0;            // working variables
    int m = 0;            // polynomial equations (rows 0..m-1); rows m..n-1 are patches
    int n_groups = 0;     // projective groups, n - m of them
    int n_terms = 0;
    int n_basis = 0;      // monomials in the basis, basis[0] = 1
    int n_jac = 0;        // Jacobian contributions (term, variable)
    int n_jac_pos = 0;    // distinct Jacobian positions
    int max_degree = 0;

    std::vector<int> group_ptr;   // CSR: members of group g are group_idx[group_ptr[g]..group_ptr[g+1])
    std::vector<int> group_idx;
    std::vector<int> group_of;    // group of each variable

    std::vector<int> parent, var; // basis[i] = basis[parent[i]] * x[var[i]] for i >= 1
    std::vector<int> term_eq, term_mono;
    std::vector<int> eq_ptr;      // terms of equation k: eq_ptr[k]..eq_ptr[k+1] (terms sorted by equation)
    // Jacobian entries grouped by position: entry p (row * n + column jac_pos[p]) sums
    // jac_factor[e] * c[jac_term[e]] * basis[jac_mono[e]] over e in jac_ptr[p]..jac_ptr[p+1]
    std::vector<int> jac_pos, jac_ptr;
    std::vector<int> jac_term, jac_mono;
    std::vector<double> jac_factor;

    // exps: (n_terms, n) row-major; eq: (n_terms,), non-decreasing; group_of: (n,), or null
    // for a program that is only evaluated (any number m of equations, no patch rows).
    // Throws std::invalid_argument on inconsistent input.
    static Program build(const int64_t* exps, int n_terms, int n, const int64_t* eq, int m,
                         const int64_t* group_of);
    std::string describe() const;
};

}  // namespace hc
