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
    key_.assign(leaves_, to_key(std::numeric_limits<double>::infinity()));
    winner_.assign(2 * leaves_, 0);
    for (std::size_t s = 0; s < leaves_; ++s) winner_[leaves_ + s] = static_cast<std::uint32_t>(s);
    for (std::size_t node = leaves_ - 1; node >= 1; --node) winner_[node] = winner_[2 * node];
}

void EventCalendar::set(std::size_t slot, double time) {
    if (!(time >= 0.0))
        throw std::invalid_argument("EventCalendar: time " + std::to_string(time) + " is negative or NaN");
    // The winner on the way up is carried in registers and compared with the sibling of each
    // node, whose address depends on the slot alone, so the loads of a level do not wait for
    // the level below; the choice is branch-free (the sibling wins about half the time, at
    // random, which a branch would mispredict).
    const std::uint64_t k = to_key(time + 0.0);   // -0 + 0 = +0
    key_[slot] = k;
    const auto s32 = static_cast<std::uint32_t>(slot);
    std::uint32_t w = s32;
    std::uint64_t kw = k;
    for (std::size_t node = leaves_ + slot; node > 1; node >>= 1) {
        const std::uint32_t o = winner_[node ^ 1];
        const std::uint64_t ko = key_[o];
        // The left child holds the lower slots, so it keeps ties: the sibling wins if earlier,
        // or equal and on the left (node odd), i.e. if ko < kw + 1 there (+infinity + 1 is
        // still in range).
        const bool take = ko < kw + (node & 1);
        w = take ? o : w;
        kw = take ? ko : kw;
        std::uint32_t& here = winner_[node >> 1];
        if (here == w && w != s32) break;   // nothing above can change
        here = w;
    }
}

}  // namespace sawflow::hard
