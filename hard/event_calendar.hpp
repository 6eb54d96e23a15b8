// The event calendar: one slot per grain holding the time of that grain's next event, and a
// complete binary tournament tree over the slots whose root is the earliest (D. C. Rapaport,
// The Art of Molecular Dynamics Simulation, 2nd ed., ch. 14 uses a binary tree of events; a
// tournament tree over per-grain minima keeps every update O(log N) on two flat arrays, with no
// allocation and no stale entries).  Stale predictions are detected by the engine with
// collision counters, not here.  Ties go to the lower slot, so the order is deterministic.
#pragma once

#include <cstdint>
#include <cstring>
#include <vector>

namespace sawflow::hard {

class EventCalendar {
public:
    EventCalendar() = default;
    explicit EventCalendar(std::size_t slots) { resize(slots); }

    // Sets the number of slots; every slot starts at +infinity.
    void resize(std::size_t slots);
    std::size_t size() const { return slots_; }

    // time >= 0 or +infinity (std::invalid_argument otherwise; the engine's times are >= its
    // start t_0 > 0); -0 is stored as +0.
    void set(std::size_t slot, double time);
    double time(std::size_t slot) const { return from_key(key_[slot]); }
    // The slot with the earliest time (the lowest such slot on ties); size() == 0 is an error.
    std::size_t earliest() const { return winner_[1]; }
    double earliest_time() const { return from_key(key_[winner_[1]]); }

private:
    // Times are kept as the bit patterns of non-negative doubles, which order as the times do,
    // so a level of the tree is one integer comparison (ties included) and two selects: the
    // floating-point comparison with the tie rule took twice the instructions.
    static std::uint64_t to_key(double time) {
        std::uint64_t k;
        std::memcpy(&k, &time, sizeof k);
        return k;
    }
    static double from_key(std::uint64_t k) {
        double time;
        std::memcpy(&time, &k, sizeof time);
        return time;
    }

    std::size_t slots_ = 0;
    std::size_t leaves_ = 1;           // power of two >= slots_
    std::vector<std::uint64_t> key_;   // per slot (leaves_ entries; padding is +infinity)
    std::vector<std::uint32_t> winner_;  // winner_[node], node in [1, 2 leaves_): the slot of the
                                         // earliest time below it (leaf node leaves_ + s is slot s)
};

}  // namespace sawflow::hard
