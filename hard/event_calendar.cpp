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
    time_.assign(leaves_, std::numeric_limits<double>::infinity());
    winner_.assign(2 * leaves_, 0);
    for (std::size_t s = 0; s < leaves_; ++s) winner_[leaves_ + s] = static_cast<std::uint32_t>(s);
    for (std::size_t node = leaves_ - 1; node >= 1; --node) winner_[node] = winner_[2 * node];
}

void EventCalendar::set(std::size_t slot, double time) {
    // The winner on the way up is carried in registers and compared with the sibling of each
    // node, whose address depends on the slot alone, so the loads of a level do not wait for
    // the level below; the choice is branch-free (the sibling wins about half the time, at
    // random, which a branch would mispredict).
    time_[slot] = time;
    const auto s32 = static_cast<std::uint32_t>(slot);
    std::uint32_t w = s32;
    double tw = time;
    for (std::size_t node = leaves_ + slot; node > 1; node >>= 1) {
        const std::uint32_t o = winner_[node ^ 1];
        const double to = time_[o];
        // The left child holds the lower slots, so it keeps ties: the sibling wins if earlier,
        // or equal and on the left.
        const std::uint32_t right = static_cast<std::uint32_t>(node & 1);
        const std::uint32_t take = static_cast<std::uint32_t>(to < tw) | (right & static_cast<std::uint32_t>(to == tw));
        const std::uint32_t mask = 0u - take;
        w = (o & mask) | (w & ~mask);
        tw = std::min(to, tw);   // = to when the sibling wins, else tw (or an equal to)
        std::uint32_t& here = winner_[node >> 1];
        if (here == w && w != s32) break;   // nothing above can change
        here = w;
    }
}

}  // namespace sawflow::hard
