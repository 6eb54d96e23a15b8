// The event calendar: one slot per grain holding the time of that grain's next event, and a
// complete binary tournament tree over the slots whose root is the earliest (D. C. Rapaport,
// The Art of Molecular Dynamics Simulation, 2nd ed., ch. 14 uses a binary tree of events; a
// tournament tree over per-grain minima keeps every update O(log N) on two flat arrays, with no
// allocation and no stale entries).  Stale predictions are detected by the engine with
// collision counters, not here.  Ties go to the lower slot, so the order is deterministic.
//
// Each node keeps its winner's key beside its slot (16 bytes, a node and its sibling in one
// cache line): an update then reads, at each level, the sibling node alone, at an address known
// from the slot, instead of the sibling's slot and then that slot's key (two dependent loads a
// level, which were most of the time of a set: bench_hard --gas).  The order is unchanged: the
// tree is a different one only in how it is stored.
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
    double time(std::size_t slot) const { return from_key(node_[leaves_ + slot].key); }
    // The slot with the earliest time (the lowest such slot on ties); size() == 0 is an error.
    std::size_t earliest() const { return node_[1].slot; }
    double earliest_time() const { return from_key(node_[1].key); }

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

    // node_[n], n in [1, 2 leaves_): the earliest time below node n and its slot (leaf node
    // leaves_ + s is slot s; the padding slots hold +infinity).
    struct alignas(16) Node {
        std::uint64_t key;
        std::uint32_t slot;
    };
    std::size_t slots_ = 0;
    std::size_t leaves_ = 1;   // power of two >= slots_
    std::vector<Node> node_;
};

}  // namespace sawflow::hard
