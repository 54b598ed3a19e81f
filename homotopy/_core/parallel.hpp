// Spread work over threads: a persistent pool of workers (deterministic results: each
// job's outcome depends on the job alone, never on which thread ran it).
//
// Starting a thread costs tens of microseconds, a sizeable share of solving one small
// instance, so the workers are created once and wait on a condition variable between
// calls.  One caller uses the pool at a time; a second, concurrent caller (another
// Python thread, the GIL being released) gets fresh threads instead of waiting.  After
// fork() the child has none of the parent's threads: it starts a new pool.
#pragma once

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

#if defined(__unix__) || defined(__APPLE__)
#include <pthread.h>
#endif

namespace hc {

class Pool {
   public:
    // Calls body(w) for w in [0, workers) on distinct threads (w = 0 on the caller) and
    // returns when all have returned; rethrows the first exception.
    static void run(int workers, const std::function<void(int)>& body) {
        if (workers <= 1) {
            body(0);
            return;
        }
        Pool& p = instance();
        std::unique_lock<std::mutex> use(p.use_, std::try_to_lock);
        if (!use.owns_lock()) {
            fresh_threads(workers, body);
            return;
        }
        p.dispatch(workers, body);
    }

   private:
    std::mutex use_;                  // one caller at a time
    std::mutex m_;
    std::condition_variable work_, done_;
    std::vector<std::thread> threads_;
    const std::function<void(int)>* task_ = nullptr;
    uint64_t generation_ = 0;
    int active_ = 0, remaining_ = 0;
    std::exception_ptr error_;

    static Pool*& slot() {
        static Pool* p = nullptr;
        return p;
    }
    static Pool& instance() {
        static std::once_flag once;
        std::call_once(once, [] {
            slot() = new Pool();      // never destroyed: its threads wait until the process ends
#if defined(__unix__) || defined(__APPLE__)
            pthread_atfork(nullptr, nullptr, [] { slot() = new Pool(); });   // the child's own pool
#endif
        });
        return *slot();
    }

    static void fresh_threads(int workers, const std::function<void(int)>& body) {
        std::exception_ptr error;
        std::mutex m;
        std::vector<std::thread> pool;
        auto guarded = [&](int w) {
            try {
                body(w);
            } catch (...) {
                std::lock_guard<std::mutex> lk(m);
                if (!error) error = std::current_exception();
            }
        };
        for (int w = 1; w < workers; ++w) pool.emplace_back(guarded, w);
        guarded(0);
        for (auto& t : pool) t.join();
        if (error) std::rethrow_exception(error);
    }

    void dispatch(int workers, const std::function<void(int)>& body) {
        {
            std::lock_guard<std::mutex> lk(m_);
            while (static_cast<int>(threads_.size()) < workers - 1) {
                const int id = static_cast<int>(threads_.size()) + 1;
                threads_.emplace_back([this, id] { loop(id); });
            }
            task_ = &body;
            active_ = workers;
            remaining_ = workers - 1;
            error_ = nullptr;
            ++generation_;
        }
        work_.notify_all();
        try {
            body(0);
        } catch (...) {
            std::lock_guard<std::mutex> lk(m_);
            if (!error_) error_ = std::current_exception();
        }
        std::unique_lock<std::mutex> lk(m_);
        done_.wait(lk, [this] { return remaining_ == 0; });
        task_ = nullptr;
        if (error_) {
            std::exception_ptr e = error_;
            error_ = nullptr;
            std::rethrow_exception(e);
        }
    }

    void loop(int id) {
        uint64_t seen = 0;
        std::unique_lock<std::mutex> lk(m_);
        for (;;) {
            work_.wait(lk, [&] { return generation_ != seen; });
            seen = generation_;
            if (id >= active_) continue;
            const std::function<void(int)>* task = task_;
            lk.unlock();
            try {
                (*task)(id);
            } catch (...) {
                lk.lock();
                if (!error_) error_ = std::current_exception();
                lk.unlock();
            }
            lk.lock();
            if (--remaining_ == 0) done_.notify_one();
        }
    }
};

// Calls body(job, worker) for job in [0, n_jobs) on up to `threads` workers, handing
// out jobs in order as workers become free.
template <class Body>
void parallel_for(int n_jobs, int threads, Body&& body) {
    const int workers = std::max(1, std::min(threads, n_jobs));
    std::atomic<int> next{0};
    std::function<void(int)> run = [&](int worker) {
        for (int j = next.fetch_add(1); j < n_jobs; j = next.fetch_add(1)) body(j, worker);
    };
    Pool::run(workers, run);
}

}  // namespace hc
