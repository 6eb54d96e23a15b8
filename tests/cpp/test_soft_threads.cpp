// The soft engine's threads (soft/threaded_forces.hpp, soft/thread_team.hpp): any thread count
// gives the serial engine's trajectory and ledger bit for bit, through neighbour-list rebuilds,
// base contacts, both contact laws, polydisperse and monodisperse layers; the team's parallel
// list build gives NeighbourList's list entry for entry; and a bad count is refused by name.
#include <atomic>
#include <cstdint>
#include <cstring>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/scene.hpp"
#include "soft/neighbour_list.hpp"
#include "soft/soft_engine.hpp"
#include "soft/thread_team.hpp"
#include "soft/threaded_forces.hpp"
#include "test_support.hpp"

namespace {

using sawflow::core::Scene;
using sawflow::soft::SoftEngine;

// Every bit of the state and ledger after each cycle.
// order_grains: the engine's spatial_order_grains (1: every layer in the spatial order).
std::vector<std::uint64_t> trajectory_bits(const Scene& s, int threads, int cycles,
                                           std::int64_t order_grains = SoftEngine::default_spatial_order_grains) {
    SoftEngine e(s, threads);
    e.set_grains_per_thread(1);   // threads on small scenes too
    e.set_spatial_order_grains(order_grains);
    std::vector<std::uint64_t> bits;
    auto add = [&](double v) {
        std::uint64_t b;
        std::memcpy(&b, &v, sizeof b);
        bits.push_back(b);
    };
    auto add_ledger = [&](const sawflow::core::EnergyLedger& l) {
        for (double v : {l.kinetic_translational, l.kinetic_rotational, l.potential_gravity, l.potential_elastic,
                         l.work_base, l.work_walls, l.dissipated, l.channels.normal_grain, l.channels.tangential_grain,
                         l.channels.normal_base, l.channels.tangential_base})
            add(v);
    };
    // An advance that ends inside a cycle, then whole cycles.
    e.advance_to(e.time() + 0.37 * e.period());
    add_ledger(e.energy());
    for (const auto& v : {e.x(), e.vy()})
        for (double d : v) add(d);
    e.advance_cycles(1);
    for (int c = 0; c < cycles; ++c) {
        for (const auto& rec : e.advance_cycles(1)) {
            add(rec.flow);
            add_ledger(rec.energy);
            bits.push_back(static_cast<std::uint64_t>(rec.top_wall_hits));
        }
        for (const auto& v : {e.x(), e.y(), e.vx(), e.vy(), e.omega(), e.x_unwrapped()})
            for (double d : v) add(d);
    }
    const auto l = e.energy();
    for (double v : {l.potential_elastic, l.work_base, l.work_walls, l.dissipated}) add(v);
    bits.push_back(static_cast<std::uint64_t>(e.neighbour_rebuilds()));
    return bits;
}

Scene paper_scene(const char* law) {
    Scene s;
    s.grains.layers = 4;
    s.base.teeth = 10;
    s.drive.frequency = 0.5;
    s.contact.repulsion = law;
    return s;
}

// Five times the paper's width (the box, its columns and its teeth).
Scene wide_scene(const char* law) {
    Scene s = paper_scene(law);
    s.box.width *= 5.0;
    s.grains.columns *= 5;
    s.base.teeth *= 5;
    return s;
}

void expect_thread_independent(const Scene& s, int cycles,
                               std::int64_t order_grains = SoftEngine::default_spatial_order_grains) {
    const auto serial = trajectory_bits(s, 1, cycles, order_grains);
    for (int threads : {2, 3, 4}) {
        const auto threaded = trajectory_bits(s, threads, cycles, order_grains);
        ASSERT_EQ(threaded.size(), serial.size());
        std::size_t first = serial.size();
        for (std::size_t k = 0; k < serial.size() && first == serial.size(); ++k)
            if (threaded[k] != serial[k]) first = k;
        EXPECT_EQ(first, serial.size()) << threads << " threads differ from the serial engine at word " << first;
    }
}

TEST(SoftThreads, PaperSceneWcaIsBitIdenticalForAnyThreadCount) { expect_thread_independent(paper_scene("wca"), 2); }

TEST(SoftThreads, PaperSceneLinearIsBitIdenticalForAnyThreadCount) {
    expect_thread_independent(paper_scene("linear"), 3);
}

TEST(SoftThreads, WideLayerIsBitIdenticalForAnyThreadCount) { expect_thread_independent(wide_scene("wca"), 1); }

TEST(SoftThreads, WideLinearLayerIsBitIdenticalForAnyThreadCount) {
    expect_thread_independent(wide_scene("linear"), 2);
}

TEST(SoftThreads, MonodisperseAndFrictionlessAreBitIdentical) {
    Scene s = paper_scene("wca");
    s.grains.diameter_min = s.grains.diameter_max;   // the Uniform kernels
    expect_thread_independent(s, 1);
    Scene f = paper_scene("linear");
    f.contact.mu = 0.0;   // no tangential kernel
    expect_thread_independent(f, 1);
}

// A bed on the floor of a box without a base: reflections at the floor every few steps, whose
// walls' work is summed by block in grain order.
TEST(SoftThreads, FloorBedIsBitIdenticalWithTheWallsWork) {
    Scene s = paper_scene("wca");
    s.base.kind = "none";
    expect_thread_independent(s, 2);
}

TEST(SoftThreads, PeriodicBulkIsBitIdentical) {
    Scene s = sawflow::test::bulk_box(30.0, 30.0, 25, 20);
    s.grains.initial_speed = 1.0;
    expect_thread_independent(s, 2);
}

// In the spatial order (soft_engine.cpp, renumbered at every cycle boundary; the threads' strips
// then contiguous ranges of grains) the trajectory is again the same for any thread count.
TEST(SoftThreads, SpatiallyOrderedLayersAreBitIdenticalForAnyThreadCount) {
    expect_thread_independent(wide_scene("wca"), 2, 1);
    expect_thread_independent(paper_scene("linear"), 2, 1);
    Scene floor = paper_scene("wca");
    floor.base.kind = "none";
    expect_thread_independent(floor, 1, 1);
    Scene bulk = sawflow::test::bulk_box(30.0, 30.0, 25, 20);
    bulk.grains.initial_speed = 1.0;
    expect_thread_independent(bulk, 1, 1);
}

// Changing the count mid-run keeps the trajectory too.
TEST(SoftThreads, SetThreadsMidRunKeepsTheTrajectory) {
    const Scene s = paper_scene("wca");
    SoftEngine serial(s, 1), switched(s, 1);
    switched.set_grains_per_thread(1);
    serial.advance_cycles(2);
    switched.advance_to(switched.time() + 0.37 * switched.period());   // inside a cycle, the list built
    switched.set_threads(3);
    switched.advance_cycles(1);
    switched.set_threads(1);
    switched.advance_cycles(1);
    EXPECT_EQ(switched.threads(), 1);
    EXPECT_TRUE(serial.x() == switched.x() && serial.vy() == switched.vy() && serial.omega() == switched.omega());
    EXPECT_EQ(serial.energy().dissipated, switched.energy().dissipated);
}

// The team's list against NeighbourList on random states: dense and dilute, walled and periodic
// in y, wide boxes and grids too narrow for the half stencil (ncx < 3), 1 to 4 threads, the
// search of each simd path this CPU has; each thread's entries in list order.
TEST(SoftThreads, TeamListIsNeighbourListEntryForEntry) {
    std::mt19937_64 rng(7);
    struct Box {
        double width, height, range;
        bool periodic_y;
        std::size_t n;
    };
    for (const Box& b : {Box{60.0, 20.0, 1.4, false, 700}, Box{60.0, 20.0, 1.4, true, 900}, Box{3.5, 40.0, 1.4, false, 90},
                         Box{2.9, 3.0, 1.4, true, 6}, Box{25.0, 4.3, 1.4, true, 80}, Box{200.0, 6.0, 1.2, false, 2500}}) {
        std::uniform_real_distribution<double> ux(0.0, b.width), uy(0.0, b.height);
        std::vector<double> x(b.n), y(b.n);
        for (std::size_t i = 0; i < b.n; ++i) {
            x[i] = ux(rng);
            y[i] = uy(rng);
        }
        sawflow::soft::NeighbourList serial(b.width, b.height, b.periodic_y, b.range);
        serial.build(x, y);
        for (int T = 1; T <= 4; ++T)
            for (const sawflow::soft::SimdPath path : {sawflow::soft::SimdPath::portable, sawflow::soft::SimdPath::avx512})
            for (const int strips : {0, 1, 2}) {   // the strips of either kind of layer; slices moved
                if (!sawflow::soft::simd_path_available(path)) continue;
                const bool at_slices = strips > 0;
                const std::int64_t block = at_slices ? sawflow::soft::kSpatialLedgerBlock : sawflow::soft::kLedgerBlock;
                sawflow::soft::ThreadTeam team(T);
                sawflow::soft::ThreadedForces tf;
                tf.configure(T, b.n, b.width, b.height, b.periodic_y, b.range, block, at_slices);
                if (strips == 2) {   // as a rebalance may leave them: every slice but the last one block
                    std::vector<std::size_t> bounds(static_cast<std::size_t>(T) + 1, b.n);
                    for (int u = 0; u < T; ++u)
                        bounds[static_cast<std::size_t>(u)] =
                            std::min<std::size_t>(b.n, static_cast<std::size_t>(u * block));
                    tf.set_bounds(bounds);
                }
                team.run([&](int t) { tf.build(t, team, x.data(), y.data(), b.n, path); });
                const std::vector<std::int32_t> partners(tf.partners.begin(), tf.partners.begin() + tf.start[b.n]);
                EXPECT_EQ(tf.start, serial.start()) << "box " << b.width << " x " << b.height << ", " << T << " threads";
                EXPECT_EQ(partners, serial.partners()) << "box " << b.width << " x " << b.height << ", " << T << " threads";
                const std::vector<std::int32_t> owners(tf.owners.begin(), tf.owners.begin() + tf.start[b.n]);
                EXPECT_EQ(owners, serial.owners());
                // Every grain owned by one thread; every entry evaluated by its row's owner, and by
                // its partner's owner too when they differ (a pair across a strip boundary).
                std::vector<int> evaluations(partners.size(), 0);
                for (int t = 0; t < T; ++t) {
                    std::int64_t previous = -1;
                    for (std::uint32_t e : tf.parts[static_cast<std::size_t>(t)].entries) {
                        const std::size_t k = e >> 2;
                        EXPECT_LT(previous, static_cast<std::int64_t>(k));   // the serial kernel's order
                        previous = static_cast<std::int64_t>(k);
                        const bool own_row = (e & 2u) != 0, own_partner = (e & 1u) != 0;
                        EXPECT_EQ(own_row, tf.owner[static_cast<std::size_t>(tf.owners[k])] == t);
                        EXPECT_EQ(own_partner, tf.owner[static_cast<std::size_t>(tf.partners[k])] == t);
                        ++evaluations[k];
                    }
                }
                for (std::size_t k = 0; k < partners.size(); ++k)
                    EXPECT_EQ(evaluations[k], tf.owner[static_cast<std::size_t>(owners[k])] ==
                                                      tf.owner[static_cast<std::size_t>(partners[k])]
                                                  ? 1
                                                  : 2);
            }
    }
}

// The team's barrier holds every thread until the last arrives, many times over, with a job's
// exception rethrown in the caller.
TEST(SoftThreads, TeamBarrierSeparatesPhases) {
    for (int T : {2, 3, 4}) {
        sawflow::soft::ThreadTeam team(T);
        std::vector<int> phase(static_cast<std::size_t>(T), 0);
        std::atomic<int> wrong{0};
        team.run([&](int t) {
            for (int k = 1; k <= 2000; ++k) {
                phase[static_cast<std::size_t>(t)] = k;
                team.barrier();
                for (int u = 0; u < T; ++u)
                    if (phase[static_cast<std::size_t>(u)] != k) ++wrong;
                team.barrier();
            }
        });
        EXPECT_EQ(wrong.load(), 0) << T << " threads";
        EXPECT_THROW(team.run([&](int t) {
            if (t == T - 1) throw std::runtime_error("job failed");
        }),
                     std::runtime_error);
        int ran = 0;
        team.run([&](int t) {
            if (t == 0) ran = 1;   // the team still works after a failed job
        });
        EXPECT_EQ(ran, 1);
    }
}

// A blow-up stops a threaded run at the same step with the serial run's message (the overlap
// report and the runaway limit), whatever the count.
TEST(SoftThreads, FailuresAreReportedAsOnOneThread) {
    for (int j = 0; j < 10; ++j) {
        std::string messages[4];
        for (int T = 1; T <= 4; ++T) {
            SoftEngine e(sawflow::test::bulk_box(100.0, 10.0, 2, 1), T);
            e.set_grains_per_thread(1);
            const double d0 = 2.0 + 5.0 * j / 10.0, v = 0.9 * 0.5 / e.dt();
            e.set_state({10.0, 10.0 + d0}, {5.0, 5.0}, {v, 0.0}, {0.0, 0.0}, {0.0, 0.0}, {1.0, 1.0});
            try {
                e.advance_to(e.time() + 20 * e.dt());
            } catch (const std::runtime_error& err) {
                messages[T - 1] = err.what();
            }
        }
        EXPECT_FALSE(messages[0].empty()) << "d0 index " << j;
        for (int T = 2; T <= 4; ++T) EXPECT_EQ(messages[T - 1], messages[0]) << T << " threads";
    }
}

TEST(SoftThreads, RefusesABadThreadCountByName) {
    const Scene s = paper_scene("wca");
    for (int bad : {0, -1, SoftEngine::max_threads + 1}) {
        try {
            SoftEngine e(s, bad);
            FAIL() << "threads = " << bad << " was accepted";
        } catch (const std::invalid_argument& err) {
            EXPECT_NE(std::string(err.what()).find("threads = " + std::to_string(bad)), std::string::npos) << err.what();
        }
    }
    SoftEngine e(s);
    EXPECT_THROW(e.set_threads(0), std::invalid_argument);
    EXPECT_EQ(e.threads(), 1);
    EXPECT_GE(SoftEngine::default_threads(), 1);
    EXPECT_THROW(e.set_grains_per_thread(0), std::invalid_argument);
}

}  // namespace
