#include "soft/thread_team.hpp"

#include <algorithm>
#include <chrono>
#include <climits>

#include <linux/futex.h>
#include <sys/syscall.h>
#include <unistd.h>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

namespace sawflow::soft {

namespace {

// How long a waiting thread spins before it sleeps, at most and at least (250 and 10 us).  A sleep costs the
// futex wake-up and the scheduler's latency on both sides, so the spin should outlast the usual
// imbalance between two threads' shares of a step (a wide layer's step takes 0.1-1 ms, and a
// virtual machine's neighbours stall a thread for tens of microseconds): 30 us slept at most
// meetings of a 10^4-grain layer here, and 2 threads ran 1.2-1.45x faster than one at N = 10800
// and 36000, against 1.3-1.8x with 250 us (bench_soft --threads 2, other processes stopped; 1 ms
// gained nothing more).  But a spin is wasted where the partner cannot run (more threads than
// free cores): there 250 us doubled the CPU time of the team tests.  So the budget adapts (as
// adaptive mutexes do): halved after a wait that ended in sleep, grown by a quarter after one
// that the spin served (SpinBarrier::kSpinMaxNs, kSpinMinNs).

inline void cpu_relax() {
#if defined(__x86_64__) || defined(__i386__)
    _mm_pause();
#endif
}

void futex_wait(std::atomic<std::uint32_t>* word, std::uint32_t expected) {
    syscall(SYS_futex, reinterpret_cast<std::uint32_t*>(word), FUTEX_WAIT_PRIVATE, expected, nullptr, nullptr, 0);
}

void futex_wake_all(std::atomic<std::uint32_t>* word) {
    syscall(SYS_futex, reinterpret_cast<std::uint32_t*>(word), FUTEX_WAKE_PRIVATE, INT_MAX, nullptr, nullptr, 0);
}

}  // namespace

void SpinBarrier::wait() {
    if (count_ == 1) return;
    const std::uint32_t gen = generation_.load(std::memory_order_acquire);
    if (arrived_.fetch_add(1, std::memory_order_acq_rel) == static_cast<std::uint32_t>(count_ - 1)) {
        arrived_.store(0, std::memory_order_relaxed);
        generation_.fetch_add(1, std::memory_order_seq_cst);   // releases the others
        if (sleepers_.load(std::memory_order_seq_cst) > 0) futex_wake_all(&generation_);
        return;
    }
    const std::int64_t budget = spin_budget_ns_.load(std::memory_order_relaxed);
    const auto t0 = std::chrono::steady_clock::now();
    for (int k = 1;; ++k) {
        if (generation_.load(std::memory_order_acquire) != gen) {
            if (budget < kSpinMaxNs)
                spin_budget_ns_.store(std::min(kSpinMaxNs, budget + budget / 4), std::memory_order_relaxed);
            return;
        }
        cpu_relax();
        if ((k & 63) == 0 &&
            std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - t0).count() > budget)
            break;
    }
    spin_budget_ns_.store(std::max(kSpinMinNs, budget / 2), std::memory_order_relaxed);
    // Sleep.  The waker bumps the generation before it reads sleepers_, and this thread counts
    // itself before it reads the generation (both sequentially consistent), so either the waker
    // sees the sleeper or the sleeper sees the new generation (and futex_wait returns at once).
    sleepers_.fetch_add(1, std::memory_order_seq_cst);
    while (generation_.load(std::memory_order_seq_cst) == gen) futex_wait(&generation_, gen);
    sleepers_.fetch_sub(1, std::memory_order_relaxed);
}

ThreadTeam::ThreadTeam(int size) : size_(size), start_(size), barrier_(size), errors_(static_cast<std::size_t>(size)) {
    workers_.reserve(static_cast<std::size_t>(size - 1));
    for (int t = 1; t < size; ++t) workers_.emplace_back([this, t] { work(t); });
}

ThreadTeam::~ThreadTeam() {
    quit_ = true;
    start_.wait();
    for (std::thread& w : workers_) w.join();
}

void ThreadTeam::work(int t) {
    for (;;) {
        start_.wait();   // a job, or the end
        if (quit_) return;
        try {
            (*job_)(t);
        } catch (...) {
            errors_[static_cast<std::size_t>(t)] = std::current_exception();
        }
        barrier_.wait();   // the job's end
    }
}

void ThreadTeam::run(const std::function<void(int)>& job) {
    job_ = &job;
    start_.wait();
    try {
        job(0);
    } catch (...) {
        errors_[0] = std::current_exception();
    }
    barrier_.wait();
    job_ = nullptr;
    for (std::exception_ptr& e : errors_)
        if (e) {
            std::exception_ptr first = e;
            for (std::exception_ptr& f : errors_) f = nullptr;
            std::rethrow_exception(first);
        }
}

}  // namespace sawflow::soft
