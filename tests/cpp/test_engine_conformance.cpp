// The conformance suite: one test body, run on both engines (shared/DESIGN.md, convention 5;
// OpenMM's platform tests).  What every engine must do the same way: conserve momentum in a
// periodic box, feed the observers consistently (the cycle record's flow is the density-weighted
// mean of its strata, the ledger closes within the engine's own accuracy), give the same bits
// for the same scene and after a checkpoint, and refuse bad input with a message that names it.
#include <cmath>
#include <cstdio>
#include <numeric>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/scene.hpp"
#include "hard/hard_engine.hpp"
#include "soft/soft_engine.hpp"
#include "test_support.hpp"

namespace {

using sawflow::core::CycleRecord;
using sawflow::core::Scene;

// A thin vibrated layer on the paper's sawtooth, small enough for a unit test: h = 2 in a box a
// third of the paper's width, 3 teeth 10 wide (the paper's are 9 wide at s = 10), f = 0.6.
Scene thin_layer() {
    Scene s;
    s.box.width = 30.0;
    s.box.height = 40.0;
    s.grains.columns = 30;
    s.grains.layers = 2;
    s.base.teeth = 3;   // tooth width 10, close to the paper's 9 at s = 10
    s.drive.frequency = 0.6;
    s.measure.cycles = 10;
    s.measure.blocks = 2;
    return s;
}

// A periodic box without gravity or base (a bulk gas), grains at a moderate density.
Scene bulk_box() {
    Scene s = sawflow::test::bulk_box(12.0, 12.0, 12, 8);
    s.grains.initial_speed = 1.0;
    return s;
}

// Per-engine differences the bodies need: how closely the ledger closes over a cycle (the soft
// engine's O(dt^2) quadrature error at the paper's step against the hard engine's rounding), and
// the names: name() in messages, type_name() in the test names.
template <class Engine>
struct Traits;

template <>
struct Traits<sawflow::soft::SoftEngine> {
    static constexpr double kLedgerClosure = 3e-2;   // relative to the cycle's base work
    static const char* name() { return "soft"; }
    static const char* type_name() { return "SoftEngine"; }
};

template <>
struct Traits<sawflow::hard::HardEngine> {
    static constexpr double kLedgerClosure = 1e-10;
    static const char* name() { return "hard"; }
    static const char* type_name() { return "HardEngine"; }
};

template <class Engine>
class Conformance : public ::testing::Test {};

// Test names say which engine runs, Conformance/SoftEngine.MomentumConservedInPeriodicBox,
// instead of googletest's type index (/0, /1).
struct EngineName {
    template <class Engine>
    static std::string GetName(int) {
        return Traits<Engine>::type_name();
    }
};

using Engines = ::testing::Types<sawflow::soft::SoftEngine, sawflow::hard::HardEngine>;
TYPED_TEST_SUITE(Conformance, Engines, EngineName);

template <class Engine>
void expect_same_state(const Engine& a, const Engine& b) {
    EXPECT_EQ(a.time(), b.time());
    EXPECT_EQ(a.x(), b.x());
    EXPECT_EQ(a.y(), b.y());
    EXPECT_EQ(a.vx(), b.vx());
    EXPECT_EQ(a.vy(), b.vy());
    EXPECT_EQ(a.omega(), b.omega());
    EXPECT_EQ(a.x_unwrapped(), b.x_unwrapped());
}

void expect_same_records(const std::vector<CycleRecord>& a, const std::vector<CycleRecord>& b) {
    ASSERT_EQ(a.size(), b.size());
    for (std::size_t k = 0; k < a.size(); ++k) {
        EXPECT_EQ(a[k].cycle, b[k].cycle);
        EXPECT_EQ(a[k].time_end, b[k].time_end);
        EXPECT_EQ(a[k].flow, b[k].flow);
        EXPECT_EQ(a[k].stratum_displacement, b[k].stratum_displacement);
        EXPECT_EQ(a[k].stratum_count, b[k].stratum_count);
        EXPECT_EQ(a[k].energy.work_base, b[k].energy.work_base);
        EXPECT_EQ(a[k].energy.work_walls, b[k].energy.work_walls);
        EXPECT_EQ(a[k].energy.dissipated, b[k].energy.dissipated);
        EXPECT_EQ(a[k].energy.total(), b[k].energy.total());
    }
}

TYPED_TEST(Conformance, MomentumConservedInPeriodicBox) {
    Scene s = bulk_box();
    s.contact.mu = 0.5;
    s.hard.restitution = 0.8;
    s.hard.mu = 0.5;
    TypeParam e(s);
    const auto p0 = sawflow::test::total_momentum(e);
    double worst = 0.0;
    for (int k = 1; k <= 10; ++k) {
        e.advance_to(e.time() + 0.5);
        const auto p = sawflow::test::total_momentum(e);
        worst = std::max(worst, std::hypot(p.px - p0.px, p.py - p0.py) / p0.scale);
    }
    const auto led = e.energy();
    std::printf("%s: max |P - P0| / sum m|v| = %.2e; dissipated %.3f of %.3f\n", Traits<TypeParam>::name(), worst,
                led.dissipated, led.total() + led.dissipated);
    EXPECT_LT(worst, 1e-12);
    EXPECT_GT(led.dissipated, 0.0) << "inelastic, frictional collisions must have dissipated energy";
}

TYPED_TEST(Conformance, CycleRecordsFeedTheObserversConsistently) {
    const Scene s = thin_layer();
    TypeParam e(s);
    const double period = 1.0 / s.drive.frequency;
    const auto start = e.energy();
    const auto recs = e.advance_cycles(6);
    ASSERT_EQ(recs.size(), 6u);
    double e_prev = start.total();
    const auto n = static_cast<std::int64_t>(e.size());
    for (std::size_t k = 0; k < recs.size(); ++k) {
        const CycleRecord& r = recs[k];
        EXPECT_EQ(r.cycle, static_cast<std::int64_t>(k));
        EXPECT_NEAR(r.time_end, 0.75 * period + (k + 1) * period, 1e-9);
        // Every grain is in exactly one stratum, and the flow is the strata's total displacement.
        EXPECT_EQ(std::accumulate(r.stratum_count.begin(), r.stratum_count.end(), std::int64_t{0}), n);
        const double total = std::accumulate(r.stratum_displacement.begin(), r.stratum_displacement.end(), 0.0);
        EXPECT_NEAR(r.flow, total / (static_cast<double>(n) * period), 1e-12 * (1.0 + std::abs(r.flow)));
        // The ledger: K + U changes by the base's work minus the dissipation.
        EXPECT_GT(r.energy.work_base, 0.0) << "cycle " << k;
        EXPECT_GT(r.energy.dissipated, 0.0) << "cycle " << k;
        const double closure =
            (r.energy.total() - e_prev) - (r.energy.work_base + r.energy.work_walls - r.energy.dissipated);
        EXPECT_LT(std::abs(closure), Traits<TypeParam>::kLedgerClosure * r.energy.work_base)
            << Traits<TypeParam>::name() << " cycle " << k << ": closure " << closure << " of W = "
            << r.energy.work_base;
        e_prev = r.energy.total();
    }
    EXPECT_EQ(e.cycle(), 6);
    EXPECT_NEAR(e.time(), 0.75 * period + 6 * period, 1e-9);
}

TYPED_TEST(Conformance, SameSceneSameBitsAndCheckpointContinues) {
    const Scene s = thin_layer();
    TypeParam a(s), b(s);
    a.advance_cycles(3);
    const auto ck = a.checkpoint();
    const auto ra = a.advance_cycles(4);
    const auto rb_first = b.advance_cycles(3);
    const auto rb = b.advance_cycles(4);
    expect_same_state(a, b);
    expect_same_records(ra, rb);

    TypeParam c(s);
    c.restore(ck);
    EXPECT_EQ(c.cycle(), 3);
    const auto rc = c.advance_cycles(4);
    expect_same_state(a, c);
    expect_same_records(ra, rc);

    Scene other = s;
    other.grains.seed = 2;
    TypeParam d(other);
    d.advance_cycles(1);
    TypeParam a1(s);
    a1.advance_cycles(1);
    EXPECT_NE(d.x(), a1.x()) << "a different seed should give a different run";
}

TYPED_TEST(Conformance, BadInputRefusedWithTheParameterNamed) {
    Scene s = thin_layer();
    s.drive.frequency = -1.0;
    try {
        TypeParam e(s);
        FAIL() << "a negative frequency was accepted";
    } catch (const std::invalid_argument& err) {
        EXPECT_NE(std::string(err.what()).find("drive.frequency"), std::string::npos) << err.what();
    }
    TypeParam e(thin_layer());
    EXPECT_THROW(e.advance_cycles(-1), std::invalid_argument);
    EXPECT_THROW(e.advance_to(std::nan("")), std::invalid_argument);
    EXPECT_THROW(e.advance_to(e.time() - 1.0), std::invalid_argument);
    EXPECT_THROW(e.set_state({1.0, 2.0}, {}, {}, {}, {}, {}), std::invalid_argument);   // wrong length
    std::vector<double> vx = e.vx();
    vx[3] = std::nan("");
    EXPECT_THROW(e.set_state({}, {}, vx, {}, {}, {}), std::invalid_argument);
    EXPECT_EQ(e.size(), 60u);
    e.advance_to(e.time() + 0.1);
    EXPECT_THROW(e.checkpoint(), std::runtime_error) << "a checkpoint inside a cycle must be refused";
}

}  // namespace
