// core::CycleObserver: strata from heights above the base, the booked sums, and the record.
#include <gtest/gtest.h>

#include "core/cycle_observer.hpp"
#include "core/scene.hpp"

namespace {

using sawflow::core::CycleObserver;
using sawflow::core::EnergyLedger;
using sawflow::core::Scene;

TEST(CoreCycleObserver, RecordsStrataFromHeightsAboveTheBaseAndTheBookedSums) {
    Scene s;   // stratum 1.2
    CycleObserver obs(s);
    // Base at -1 (its lowest point): z = 0.5, 1.9 and 3.0 fall in strata 0, 1 and 2.
    obs.begin({-0.5, 0.9, 2.0}, -1.0, {0.0, 10.0, 20.0});
    obs.work_base += 7.0;
    obs.dissipated += 3.0;
    ++obs.top_wall_hits;
    EnergyLedger state;
    state.kinetic_translational = 5.0;
    const auto r = obs.end(4, 12.5, 2.0, {1.0, 12.0, 17.0}, state);
    EXPECT_EQ(r.cycle, 4);
    EXPECT_EQ(r.time_end, 12.5);
    EXPECT_DOUBLE_EQ(r.flow, (1.0 + 2.0 - 3.0) / (3 * 2.0));
    ASSERT_GE(r.stratum_count.size(), 3u);
    EXPECT_EQ(r.stratum_count[0], 1);
    EXPECT_EQ(r.stratum_count[1], 1);
    EXPECT_EQ(r.stratum_count[2], 1);
    EXPECT_DOUBLE_EQ(r.stratum_displacement[1], 2.0);
    EXPECT_DOUBLE_EQ(r.stratum_displacement[2], -3.0);
    EXPECT_EQ(r.energy.kinetic_translational, 5.0);
    EXPECT_EQ(r.energy.work_base, 7.0);
    EXPECT_EQ(r.energy.dissipated, 3.0);
    EXPECT_EQ(r.top_wall_hits, 1);

    // A new state mid-cycle: strata assigned again from it, the sums so far kept.
    obs.reassign({3.0}, -1.0, {0.0});
    EXPECT_EQ(obs.work_base, 7.0);
    const auto r2 = obs.end(4, 13.0, 2.0, {0.5}, state);
    EXPECT_EQ(r2.stratum_count[3], 1);
    EXPECT_EQ(r2.energy.work_base, 7.0);
    // And a new cycle starts its sums at zero.
    obs.begin({3.0}, -1.0, {0.5});
    EXPECT_EQ(obs.work_base, 0.0);
    EXPECT_EQ(obs.dissipated, 0.0);
    EXPECT_EQ(obs.top_wall_hits, 0);
}

}  // namespace
