#include "program.hpp"

#include <algorithm>
#include <map>
#include <numeric>
#include <stdexcept>

namespace hc {

Program Program::build(const int64_t* exps, int n_terms, int n, const int64_t* eq, int m,
                       const int64_t* group_of) {
    if (n <= 0 || m < 0) throw std::invalid_argument("program: need m >= 0 and n > 0");
    if (group_of && m > n) throw std::invalid_argument("program: need m <= n (one patch row per group)");
    Program P;
    P.n = n;
    P.m = m;
    P.n_groups = group_of ? n - m : 0;      // no groups: a program for evaluation only
    P.n_terms = n_terms;

    // groups
    if (group_of)
        P.group_of.assign(group_of, group_of + n);
    else
        P.group_of.assign(n, 0);
    for (int j = 0; group_of && j < n; ++j)
        if (P.group_of[j] < 0 || P.group_of[j] >= P.n_groups)
            throw std::invalid_argument("program: every variable needs a group in [0, n - m)");
    P.group_ptr.assign(P.n_groups + 1, 0);
    for (int j = 0; group_of && j < n; ++j) ++P.group_ptr[P.group_of[j] + 1];
    for (int g = 0; g < P.n_groups; ++g) {
        if (P.group_ptr[g + 1] == 0) throw std::invalid_argument("program: empty variable group");
        P.group_ptr[g + 1] += P.group_ptr[g];
    }
    P.group_idx.resize(group_of ? n : 0);
    std::vector<int> fill(P.group_ptr.begin(), P.group_ptr.end() - 1);
    for (int j = 0; group_of && j < n; ++j) P.group_idx[fill[P.group_of[j]]++] = j;

    // monomial basis: term monomials and their partial derivatives, closed under parents
    using Key = std::vector<int>;
    std::map<Key, int> index;
    std::vector<Key> basis;
    auto add = [&](const Key& e) {
        auto it = index.find(e);
        if (it != index.end()) return it->second;
        int k = static_cast<int>(basis.size());
        index.emplace(e, k);
        basis.push_back(e);
        return k;
    };
    add(Key(n, 0));
    for (int t = 0; t < n_terms; ++t) {
        if (eq[t] < 0 || eq[t] >= m) throw std::invalid_argument("program: term equation out of range");
        Key e(exps + static_cast<size_t>(t) * n, exps + static_cast<size_t>(t + 1) * n);
        for (int v : e)
            if (v < 0) throw std::invalid_argument("program: negative exponent");
        add(e);
        for (int j = 0; j < n; ++j)
            if (e[j] > 0) {
                Key f = e;
                --f[j];
                add(f);
            }
    }
    for (size_t k = 0; k < basis.size(); ++k) {
        Key e = basis[k];
        for (int j = 0; j < n; ++j)
            if (e[j] > 0) {
                --e[j];
                add(e);
                break;
            }
    }
    // order by degree (stable), so that parents precede children
    std::vector<int> deg(basis.size());
    for (size_t k = 0; k < basis.size(); ++k) deg[k] = std::accumulate(basis[k].begin(), basis[k].end(), 0);
    std::vector<int> order(basis.size());
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return deg[a] < deg[b]; });
    std::vector<int> rank(basis.size());
    for (size_t r = 0; r < order.size(); ++r) rank[order[r]] = static_cast<int>(r);
    P.n_basis = static_cast<int>(basis.size());
    P.parent.assign(P.n_basis, 0);
    P.var.assign(P.n_basis, 0);
    for (int r = 1; r < P.n_basis; ++r) {
        Key e = basis[order[r]];
        int j = 0;
        while (e[j] == 0) ++j;
        --e[j];
        P.parent[r] = rank[index.at(e)];
        P.var[r] = j;
        P.max_degree = std::max(P.max_degree, deg[order[r]]);
    }
    // terms (sorted by equation) and Jacobian contributions
    P.term_eq.resize(n_terms);
    P.term_mono.resize(n_terms);
    P.eq_ptr.assign(m + 1, 0);
    struct Contribution { int pos, term, mono; double factor; };
    std::vector<Contribution> jac;
    for (int t = 0; t < n_terms; ++t) {
        if (t > 0 && eq[t] < eq[t - 1]) throw std::invalid_argument("program: terms must be sorted by equation");
        Key e(exps + static_cast<size_t>(t) * n, exps + static_cast<size_t>(t + 1) * n);
        P.term_eq[t] = static_cast<int>(eq[t]);
        P.term_mono[t] = rank[index.at(e)];
        ++P.eq_ptr[eq[t] + 1];
        for (int j = 0; j < n; ++j)
            if (e[j] > 0) {
                Key f = e;
                --f[j];
                jac.push_back({static_cast<int>(eq[t]) * n + j, t, rank[index.at(f)], static_cast<double>(e[j])});
            }
    }
    for (int k = 0; k < m; ++k) P.eq_ptr[k + 1] += P.eq_ptr[k];
    std::stable_sort(jac.begin(), jac.end(), [](const Contribution& x, const Contribution& y) { return x.pos < y.pos; });
    for (size_t e = 0; e < jac.size(); ++e) {
        if (e == 0 || jac[e].pos != jac[e - 1].pos) {
            P.jac_pos.push_back(jac[e].pos);
            P.jac_ptr.push_back(static_cast<int>(e));
        }
        P.jac_term.push_back(jac[e].term);
        P.jac_mono.push_back(jac[e].mono);
        P.jac_factor.push_back(jac[e].factor);
    }
    P.jac_ptr.push_back(static_cast<int>(jac.size()));
    P.n_jac_pos = static_cast<int>(P.jac_pos.size());
    P.n_jac = static_cast<int>(P.jac_term.size());
    return P;
}

std::string Program::describe() const {
    return "Program(n=" + std::to_string(n) + ", m=" + std::to_string(m) + ", groups=" +
           std::to_string(n_groups) + ", terms=" + std::to_string(n_terms) + ", monomials=" +
           std::to_string(n_basis) + ", jacobian_entries=" + std::to_string(n_jac) +
           ", max_degree=" + std::to_string(max_degree) + ")";
}

}  // namespace hc
