#include "hard/event_calendar.hpp"

#include <algorithm>
#include <limits>
#include <stdexcept>
#include <string>

namespace sawflow::hard {

void EventCalendar::resize(std::size_t slots) {
    if (slots > std::numeric_limits<std::uint32_t>::max() / 2)
        throw std::invalid_argument("EventCalendar: " + std::to_string(slots) + " slots is too many");
    slots_ = slots;
    leaves_ = 1;
    while (leaves_ < slots) leaves_ *= 2;
    node_.assign(2 * leaves_, Node{to_key(std::numeric_limits<double>::infinity()), 0});
    for (std::size_t s = 0; s < leaves_; ++s) node_[leaves_ + s].slot = static_cast<std::uint32_t>(s);
    for (std::size_t n = leaves_ - 1; n >= 1; --n) node_[n] = node_[2 * n];
}

void EventCalendar::set(std::size_t slot, double time) {
    if (!(time >= 0.0))
        throw std::invalid_argument("EventCalendar: time " + std::to_string(time) + " is negative or NaN");
    // The winner on the way up is carried in registers and compared with the sibling of each
    // node, whose address depends on the slot alone, so the loads of a level do not wait for
    // the level below; the choice is branch-free (the sibling wins about half the time, at
    // random, which a branch would mispredict).
    const std::uint64_t k = to_key(time + 0.0);   // -0 + 0 = +0
    std::size_t n = leaves_ + slot;
    node_[n].key = k;
    std::uint32_t w = static_cast<std::uint32_t>(slot);
    std::uint64_t kw = k;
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
