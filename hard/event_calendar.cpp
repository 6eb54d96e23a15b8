#include "hard/event_calendar.hpp"

#include <algorithm>
#include <limits>
#include <stdexcept>
#include <string>

namespace sawflow::hard {

namespace {
// (key, slot) = (k, s) if cond, by masks.
inline void take_if(bool cond, std::uint64_t k, std::uint64_t s, std::uint64_t& key, std::uint64_t& slot) {
    const std::uint64_t m = std::uint64_t{0} - static_cast<std::uint64_t>(cond);
    key = (k & m) | (key & ~m);
    slot = (s & m) | (slot & ~m);
}
}  // namespace

void EventCalendar::resize(std::size_t slots) {
    if (slots > std::numeric_limits<std::uint32_t>::max() / 2)
        throw std::invalid_argument("EventCalendar: " + std::to_string(slots) + " slots is too many");
    slots_ = slots;
    leaves_ = 1;
    while (leaves_ * kGroup < slots) leaves_ *= 2;
    const std::uint64_t never = to_key(std::numeric_limits<double>::infinity());
    key_.assign(leaves_ * kGroup, never);
    node_.assign(2 * leaves_, Node{never, 0});
    for (std::size_t q = 0; q < leaves_; ++q) node_[leaves_ + q].slot = static_cast<std::uint32_t>(q * kGroup);
    for (std::size_t n = leaves_ - 1; n >= 1; --n) node_[n] = node_[2 * n];
}

void EventCalendar::set(std::size_t slot, double time) {
    if (!(time >= 0.0))
        throw std::invalid_argument("EventCalendar: time " + std::to_string(time) + " is negative or NaN");
    key_[slot] = to_key(time + 0.0);   // -0 + 0 = +0
    // The group's earliest, lowest slot on ties, by a tournament over its line (pairs, then pairs
    // of pairs): the later of two wins only if strictly earlier.  Each choice is a mask
    // (take_if), not a ?: that the compiler made a branch of: which of two wins is a coin toss.
    const std::size_t first = slot & ~(kGroup - 1);
    const std::uint64_t* k = key_.data() + first;
    std::uint64_t k4[4], s4[4];
    for (std::size_t q = 0; q < 4; ++q) {
        k4[q] = k[2 * q];
        s4[q] = 2 * q;
        take_if(k[2 * q + 1] < k[2 * q], k[2 * q + 1], 2 * q + 1, k4[q], s4[q]);
    }
    for (std::size_t q = 0; q < 2; ++q) {
        const std::uint64_t kr = k4[2 * q + 1], sr = s4[2 * q + 1];
        k4[q] = k4[2 * q];
        s4[q] = s4[2 * q];
        take_if(kr < k4[q], kr, sr, k4[q], s4[q]);
    }
    std::uint64_t kw = k4[0], ws = s4[0];
    take_if(k4[1] < kw, k4[1], s4[1], kw, ws);
    std::uint32_t w = static_cast<std::uint32_t>(first + ws);
    std::size_t n = leaves_ + first / kGroup;
    Node& leaf = node_[n];
    if (leaf.slot == w && leaf.key == kw) return;   // nothing above can change
    leaf.slot = w;
    leaf.key = kw;
    // The winner on the way up is carried in registers and compared with the sibling of each
    // node (a ?: here, which the compiler makes a branch of, measured as fast as masks: the
    // climb's early exit mispredicts anyway).
    for (; n > 1; n >>= 1) {
        const Node& other = node_[n ^ 1];
        const std::uint32_t o = other.slot;
        const std::uint64_t ko = other.key;
        // The left child holds the lower slots, so it keeps ties: the sibling wins if earlier,
        // or equal and on the left (n odd), i.e. if ko < kw + 1 there (+infinity + 1 is still
        // in range).
        const bool take = ko < kw + (n & 1);
        w = take ? o : w;
        kw = take ? ko : kw;
        Node& parent = node_[n >> 1];
        if (parent.slot == w && parent.key == kw) break;   // nothing above can change
        parent.slot = w;
        parent.key = kw;
    }
}

}  // namespace sawflow::hard
