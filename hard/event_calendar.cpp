#include "hard/event_calendar.hpp"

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
    time_[slot] = time;
    std::size_t node = (leaves_ + slot) >> 1;
    while (node >= 1) {
        const std::uint32_t a = winner_[2 * node], b = winner_[2 * node + 1];
        // a < b always (left subtree holds lower slots), so <= keeps the lower slot on ties.
        const std::uint32_t w = time_[a] <= time_[b] ? a : b;
        if (winner_[node] == w && w != slot) break;   // nothing above can change
        winner_[node] = w;
        node >>= 1;
    }
}

}  // namespace sawflow::hard
