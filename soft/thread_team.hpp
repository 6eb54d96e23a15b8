// A fixed team of threads for one soft-engine run (the caller is thread 0, the others are
// started once and kept), and a barrier that spins briefly and then sleeps.
//
// Why not OpenMP's parallel regions: a step needs two or three meeting points, and with
// OMP_WAIT_POLICY=PASSIVE (which a shared machine needs: spinning threads made a busy machine
// 20-50 times slower) every region start and barrier is a futex wake-up of a sleeping thread, so
// a step paid several scheduler round trips.  Here the workers stay inside one job for a whole
// advance (many steps), and a waiting thread spins first -- up to a quarter of a millisecond,
// less where recent spins were in vain -- since the usual wait at a barrier is for the other
// thread busy on its share of the same step, and only then sleeps on a futex, so an idle or
// descheduled partner costs no spinning core.
#pragma once

#include <atomic>
#include <cstdint>
#include <exception>
#include <functional>
#include <thread>
#include <vector>

namespace sawflow::soft {

// Sense-counting barrier for a fixed number of threads: spin (with a pause) for up to a budget
// that adapts to how the latest waits ended (thread_team.cpp), then sleep on a futex until the
// last thread arrives.
class SpinBarrier {
public:
    explicit SpinBarrier(int count) : count_(count) {}
    void wait();

private:
    const int count_;
    std::atomic<std::uint32_t> arrived_{0};
    std::atomic<std::uint32_t> generation_{0};
    std::atomic<int> sleepers_{0};
    // The spin's budget and its bounds (thread_team.cpp says why); a heuristic, so races between
    // the threads that update it are harmless.
    static constexpr std::int64_t kSpinMaxNs = 250000, kSpinMinNs = 10000;
    std::atomic<std::int64_t> spin_budget_ns_{kSpinMaxNs};
};

class ThreadTeam {
public:
    explicit ThreadTeam(int size);
    ~ThreadTeam();
    ThreadTeam(const ThreadTeam&) = delete;
    ThreadTeam& operator=(const ThreadTeam&) = delete;

    int size() const { return size_; }
    // job(t) on every thread t of the team (t = 0 the caller); returns when all have finished.
    // A job must reach every barrier() on every thread (the barrier counts them all); an
    // exception thrown by a job is rethrown here, after the team has finished.
    void run(const std::function<void(int)>& job);
    void barrier() { barrier_.wait(); }

private:
    void work(int t);
    const int size_;
    SpinBarrier start_, barrier_;
    const std::function<void(int)>* job_ = nullptr;
    bool quit_ = false;
    std::vector<std::exception_ptr> errors_;
    std::vector<std::thread> workers_;
};

}  // namespace sawflow::soft
