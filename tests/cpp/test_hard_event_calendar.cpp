// The hard engine's event calendar (hard/event_calendar.hpp) against brute force: after every
// update, the earliest slot and time must be those of a linear scan over all slots (the lowest
// slot on ties), for sizes that are and are not powers of two, with many exact ties (times drawn
// from a few values), +infinity, -0 and slots set again to the same or a later time.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

#include "hard/event_calendar.hpp"

namespace {

using sawflow::hard::EventCalendar;

constexpr double kInf = std::numeric_limits<double>::infinity();

// The earliest time and the lowest slot holding it, by a scan.
std::size_t brute_earliest(const std::vector<double>& t) {
    std::size_t best = 0;
    for (std::size_t s = 1; s < t.size(); ++s)
        if (t[s] < t[best]) best = s;
    return best;
}

TEST(HardEventCalendar, EarliestMatchesALinearScanUnderRandomUpdates) {
    std::mt19937_64 rng(7);
    for (const std::size_t n : {1u, 2u, 3u, 5u, 8u, 13u, 64u, 100u, 1000u}) {
        EventCalendar cal(n);
        ASSERT_EQ(cal.size(), n);
        std::vector<double> t(n, kInf);
        EXPECT_EQ(cal.earliest(), 0u);
        EXPECT_EQ(cal.earliest_time(), kInf);
        std::uniform_int_distribution<std::size_t> slot(0, n - 1);
        std::uniform_int_distribution<int> kind(0, 9);
        std::uniform_real_distribution<double> u(0.0, 10.0);
        for (int step = 0; step < 20000; ++step) {
            const std::size_t s = kind(rng) < 5 ? cal.earliest() : slot(rng);   // the engine's pattern
            double v;
            switch (kind(rng)) {
            case 0: v = kInf; break;
            case 1: v = t[s]; break;                                   // the same time again
            case 2: v = static_cast<double>(slot(rng) % 4); break;     // exact ties
            case 3: v = -0.0; break;
            default: v = (t[s] < kInf ? t[s] : 0.0) + u(rng); break;   // later, as events are
            }
            cal.set(s, v);
            t[s] = v + 0.0;
            const std::size_t e = brute_earliest(t);
            ASSERT_EQ(cal.earliest(), e) << "n = " << n << ", step " << step;
            ASSERT_EQ(cal.earliest_time(), t[e]);
            ASSERT_EQ(cal.time(s), t[s]);
            ASSERT_FALSE(std::signbit(cal.time(s)));   // -0 is stored as +0
        }
        for (std::size_t s = 0; s < n; ++s) ASSERT_EQ(cal.time(s), t[s]);
    }
}

TEST(HardEventCalendar, CopiesAndMovesKeepTheOrder) {
    // The engine is copied (set_state's trial): a copy must go on exactly as the original.
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    std::uniform_int_distribution<std::size_t> slot(0, 299);
    EventCalendar a(300);
    std::vector<double> t(300, kInf);
    for (int k = 0; k < 2000; ++k) {
        const std::size_t s = slot(rng);
        t[s] = u(rng);
        a.set(s, t[s]);
    }
    std::vector<EventCalendar> copies;
    for (int c = 0; c < 8; ++c) copies.push_back(a);   // different heap addresses, alignments
    EventCalendar assigned;
    assigned = a;
    copies.push_back(assigned);
    EventCalendar moved(std::move(assigned));
    copies.push_back(std::move(moved));
    for (int k = 0; k < 2000; ++k) {
        const std::size_t s = k % 2 ? copies[0].earliest() : slot(rng);
        t[s] = t[s] + u(rng);
        for (EventCalendar& c : copies) c.set(s, t[s]);
        const std::size_t e = brute_earliest(t);
        for (const EventCalendar& c : copies) {
            ASSERT_EQ(c.earliest(), e);
            ASSERT_EQ(c.earliest_time(), t[e]);
        }
    }
}

TEST(HardEventCalendar, ResizeEmptiesAndBadTimesAreRefused) {
    EventCalendar cal(5);
    cal.set(3, 1.0);
    cal.set(1, 1.0);
    EXPECT_EQ(cal.earliest(), 1u);   // the tie goes to the lower slot
    cal.resize(9);
    EXPECT_EQ(cal.earliest_time(), kInf);
    for (std::size_t s = 0; s < 9; ++s) EXPECT_EQ(cal.time(s), kInf);
    EXPECT_THROW(cal.set(2, -1.0), std::invalid_argument);
    EXPECT_THROW(cal.set(2, std::nan("")), std::invalid_argument);
}

}  // namespace
