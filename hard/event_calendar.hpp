// The event calendar: one slot per grain holding the time of that grain's next event, and a
// complete binary tournament tree over the slots whose root is the earliest (D. C. Rapaport,
// The Art of Molecular Dynamics Simulation, 2nd ed., ch. 14 uses a binary tree of events; a
// tournament tree over per-grain minima keeps every update O(log N) on two flat arrays, with no
// allocation and no stale entries).  Stale predictions are detected by the engine with
// collision counters, not here.  Ties go to the lower slot, so the order is deterministic.
//
// Storage, for a small footprint (the calendar is read at every event, and out of cache it cost
// more than its comparisons): the slots' times in groups of kGroup (one cache line), and the
// tree over the groups, each node keeping its winner's slot and key (16 bytes; a node and its
// sibling share a cache line).  A set finds its group's earliest by a branch-free scan of the
// line, then climbs reading at each level the sibling node alone, at an address known from the
// slot, so the loads of a climb do not wait for one another.  For 10^4 slots: 80 kB of times
// and 32 kB of nodes, 11 levels (a tree over the slots took 256 kB and 14 levels).  The order
// is the tournament tree's: the earliest time, the lowest slot on ties.
//
// Why not an O(1) calendar queue (R. Brown, Commun. ACM 31, 1220 (1988); the bounded-delay
// queue of G. Paul, J. Comput. Phys. 221, 615 (2007), DynamO's): one was measured, with the
// same order (this file's tests passed): buckets of width 2 (or 1, 1/2) times the measured time
// between events, a ring of B >= N buckets as circular doubly linked lists through sentinels
// (sets free of branches), an overflow list moved in once per turn, the earliest found again by
// a scan of its bucket (2.4 slots on average).  bench_hard --gas --cpu was 12-15 % slower in
// every alternating round (e.g. 253, 265, 246 against 291, 285, 285 ns/event): a set touches
// about five random lines (its old neighbours, the new bucket's head and first slot), the scan
// is a chain of dependent loads with a data-dependent exit, and the tree's upper levels stay in
// L1.  Nor with buckets of one cache line each (five (key, slot) pairs and the counts, a list
// for full buckets, a far list moved in once per turn; no chains): 12-18 % slower over ring sizes
// N/16 to N and widths 1/2 to 2 spacings, the inserts' random bucket lines and the removals'
// position lookups costing more than the tree's climb.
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
    std::size_t earliest() const { return node_[1].slot; }
    double earliest_time() const { return from_key(node_[1].key); }

private:
    static constexpr std::size_t kGroup = 8;   // times per group: 64 bytes
    // Times are kept as the bit patterns of non-negative doubles, which order as the times do,
    // so a comparison is one integer comparison (ties included) and two selects: the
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
    // leaves_ + q is group q; padding slots and groups hold +infinity).
    struct alignas(16) Node {
        std::uint64_t key;
        std::uint32_t slot;
    };
    std::size_t slots_ = 0;
    std::size_t leaves_ = 1;   // power of two >= the number of groups
    std::vector<std::uint64_t> key_;   // per slot, leaves_ kGroup entries
    std::vector<Node> node_;
};

}  // namespace sawflow::hard
