// Spread independent jobs over threads (dynamic scheduling, deterministic results).
#pragma once

#include <algorithm>
#include <atomic>
#include <exception>
#include <thread>
#include <vector>

namespace hc {

// Calls body(job, worker) for job in [0, n_jobs) on up to `threads` workers
// (the calling thread is worker 0).  Each job's result must depend on the
// job alone, so the outcome does not depend on the number of threads.
template <class Body>
void parallel_for(int n_jobs, int threads, Body&& body) {
    int workers = std::max(1, std::min(threads, n_jobs));
    if (workers == 1) {
        for (int j = 0; j < n_jobs; ++j) body(j, 0);
        return;
    }
    std::atomic<int> next{0};
    std::exception_ptr error;
    std::atomic<bool> failed{false};
    auto run = [&](int worker) {
        try {
            for (int j = next.fetch_add(1); j < n_jobs && !failed.load(); j = next.fetch_add(1)) body(j, worker);
        } catch (...) {
            if (!failed.exchange(true)) error = std::current_exception();
        }
    };
    std::vector<std::thread> pool;
    pool.reserve(workers - 1);
    for (int k = 1; k < workers; ++k) pool.emplace_back(run, k);
    run(0);
    for (auto& t : pool) t.join();
    if (error) std::rethrow_exception(error);
}

}  // namespace hc
