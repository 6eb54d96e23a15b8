// The soft engine's internal spatial order (soft_engine.cpp, `order`): a layer of at least
// spatial_order_grains grains is renumbered by cells at every cycle boundary and set_state.
// Everything the engine shows -- state, diameters, masses, checkpoints, failures -- stays in the
// user's order; the trajectory differs from the unrenumbered one in rounding only; a checkpoint
// continues bit for bit; a layer below the threshold keeps its bits.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/scene.hpp"
#include "soft/soft_engine.hpp"
#include "test_support.hpp"

namespace {

using sawflow::core::Scene;
using sawflow::soft::SoftEngine;

constexpr std::int64_t kNever = std::int64_t{1} << 40;   // a threshold no layer reaches

// The paper's scene, four times as wide, 4 layers (1440 grains).
Scene wide_scene() {
    Scene s;
    s.grains.layers = 4;
    s.base.teeth = 40;
    s.box.width *= 4.0;
    s.grains.columns *= 4;
    s.drive.frequency = 0.5;
    return s;
}

SoftEngine engine(const Scene& s, std::int64_t order_grains) {
    SoftEngine e(s);
    e.set_spatial_order_grains(order_grains);
    return e;
}

double max_difference(const std::vector<double>& a, const std::vector<double>& b) {
    double d = 0.0;
    for (std::size_t i = 0; i < a.size(); ++i) d = std::max(d, std::abs(a[i] - b[i]));
    return d;
}

// The state is shown grain by grain in the user's order (renumbering moves no value; the
// diameters, fixed per grain, are the same vector), and the trajectory is the user-order one to
// rounding: a few cycles amplify the rounding to far below a grain's size.
TEST(SoftSpatialOrder, InterfaceIsInTheUsersOrderAndOnlyRoundingDiffers) {
    const Scene s = wide_scene();
    SoftEngine ordered = engine(s, 1), plain = engine(s, kNever);
    EXPECT_EQ(ordered.x(), plain.x());
    EXPECT_EQ(ordered.vy(), plain.vy());
    const auto ro = ordered.advance_cycles(3), rp = plain.advance_cycles(3);
    EXPECT_EQ(ordered.diameter(), plain.diameter());
    EXPECT_EQ(ordered.mass(), plain.mass());
    EXPECT_NE(ordered.x(), plain.x()) << "the spatial order should change the sums' rounding";
    EXPECT_LT(max_difference(ordered.x_unwrapped(), plain.x_unwrapped()), 1e-4);
    EXPECT_LT(max_difference(ordered.y(), plain.y()), 1e-4);
    EXPECT_LT(max_difference(ordered.vy(), plain.vy()), 1e-3);
    ASSERT_EQ(ro.size(), rp.size());
    for (std::size_t k = 0; k < ro.size(); ++k) {
        EXPECT_NEAR(ro[k].flow, rp[k].flow, 1e-6);
        EXPECT_NEAR(ro[k].energy.dissipated, rp[k].energy.dissipated, 1e-6 * std::abs(rp[k].energy.dissipated));
    }
}

// Below the threshold nothing changes: the bits of an engine that never renumbers.
TEST(SoftSpatialOrder, LayerBelowTheThresholdKeepsItsBits) {
    const Scene s = wide_scene();
    SoftEngine below = engine(s, 1441), plain = engine(s, kNever);
    ASSERT_EQ(below.size(), 1440u);
    below.advance_cycles(3);
    plain.advance_cycles(3);
    EXPECT_EQ(below.x(), plain.x());
    EXPECT_EQ(below.omega(), plain.omega());
    EXPECT_EQ(below.energy().dissipated, plain.energy().dissipated);
}

// A checkpoint holds the user's order; the restored engine derives the same internal order from
// the state and continues bit for bit.
TEST(SoftSpatialOrder, CheckpointContinuesBitForBit) {
    const Scene s = wide_scene();
    SoftEngine a = engine(s, 1);
    a.advance_cycles(2);
    const auto ck = a.checkpoint();
    EXPECT_EQ(ck.x, a.x());
    EXPECT_EQ(ck.diameter, a.diameter());
    const auto ra = a.advance_cycles(2);
    SoftEngine c = engine(s, 1);
    c.restore(ck);
    const auto rc = c.advance_cycles(2);
    EXPECT_EQ(a.x(), c.x());
    EXPECT_EQ(a.vx(), c.vx());
    EXPECT_EQ(a.omega(), c.omega());
    ASSERT_EQ(ra.size(), rc.size());
    for (std::size_t k = 0; k < ra.size(); ++k) {
        EXPECT_EQ(ra[k].flow, rc[k].flow);
        EXPECT_EQ(ra[k].energy.total(), rc[k].energy.total());
    }
    EXPECT_EQ(a.neighbour_rebuilds(), c.neighbour_rebuilds());
}

// set_state takes the user's order (whole or in part) and gives it back.
TEST(SoftSpatialOrder, SetStateTakesAndGivesTheUsersOrder) {
    SoftEngine e = engine(wide_scene(), 1);
    e.advance_cycles(1);
    e.advance_to(e.time() + 0.3 * e.period());   // inside a cycle
    const std::vector<double> x = e.x(), y = e.y(), vx = e.vx(), d = e.diameter();
    std::vector<double> vy = e.vy();
    for (double& v : vy) v *= 0.5;
    e.set_state({}, {}, {}, vy, {}, {});   // velocities alone: the positions stay with their grains
    EXPECT_EQ(e.x(), x);
    EXPECT_EQ(e.y(), y);
    EXPECT_EQ(e.vx(), vx);
    EXPECT_EQ(e.vy(), vy);
    EXPECT_EQ(e.diameter(), d);
    e.advance_cycles(1);
    EXPECT_EQ(e.diameter(), d);
}

// A new grain count through set_state after a threaded step, whose elastic energy is taken only
// when asked: the layer, in the user's order before, is renumbered, and the energy and the run
// are the serial engine's.  (The energy pending from the old list must not be taken then: its
// arrays are freed by the resize; set_state drops it, which this test cannot see without a
// memory checker.)
TEST(SoftSpatialOrder, SetStateWithANewCountAfterAThreadedStep) {
    auto grown = [](SoftEngine& e) {
        std::vector<double> x = e.x(), y = e.y(), vx = e.vx(), vy = e.vy(), w = e.omega(), d = e.diameter();
        const double top = *std::max_element(y.begin(), y.end()) + 2.0;
        for (int k = 0; k < 300; ++k) {   // a row of unit grains above the layer, at rest
            x.push_back(0.5 + 1.2 * k);
            y.push_back(top);
            vx.push_back(0.0);
            vy.push_back(0.0);
            w.push_back(0.0);
            d.push_back(1.0);
        }
        e.set_state(x, y, vx, vy, w, d);
        return x;
    };
    SoftEngine e(wide_scene(), 2), serial(wide_scene(), 1);
    e.set_grains_per_thread(1);
    for (SoftEngine* p : {&e, &serial}) {
        p->set_spatial_order_grains(1441);   // the 1440 grains in the user's order, 1740 not
        p->advance_to(p->time() + 0.3 * p->period());
    }
    const std::vector<double> x = grown(e);
    grown(serial);
    ASSERT_EQ(e.size(), 1740u);
    EXPECT_EQ(e.x(), x);
    EXPECT_TRUE(std::isfinite(e.energy().potential_elastic));
    EXPECT_EQ(e.energy().potential_elastic, serial.energy().potential_elastic);
    e.advance_cycles(1);
    serial.advance_cycles(1);
    EXPECT_EQ(e.x(), serial.x());
    EXPECT_EQ(e.energy().dissipated, serial.energy().dissipated);
}

// A failure names the user's grains: two grains set up so that the renumbering swaps them.
TEST(SoftSpatialOrder, FailuresNameTheUsersGrains) {
    std::string messages[2];
    for (int k = 0; k < 2; ++k) {
        SoftEngine e(sawflow::test::bulk_box(100.0, 10.0, 2, 1));
        e.set_spatial_order_grains(k == 0 ? kNever : 1);
        const double v = 0.9 * 0.5 / e.dt();
        e.set_state({60.0, 57.5}, {5.0, 5.0}, {0.0, v}, {0.0, 0.0}, {0.0, 0.0}, {1.0, 1.0});
        try {
            e.advance_to(e.time() + 20 * e.dt());
        } catch (const std::runtime_error& err) {
            messages[k] = err.what();
        }
    }
    EXPECT_FALSE(messages[0].empty());
    EXPECT_EQ(messages[1], messages[0]);
}

// The scene's soft.spatial_order_grains is the engine's threshold: the same run as setting it
// on the engine at construction.
TEST(SoftSpatialOrder, SceneKeySetsTheThreshold) {
    Scene s = wide_scene();
    s.soft.spatial_order_grains = 1;
    SoftEngine keyed(s), set = engine(wide_scene(), 1);
    EXPECT_EQ(keyed.spatial_order_grains(), 1);
    keyed.advance_cycles(2);
    set.advance_cycles(2);
    EXPECT_EQ(keyed.x(), set.x());
    EXPECT_EQ(keyed.energy().dissipated, set.energy().dissipated);
    s.soft.spatial_order_grains = 0;
    EXPECT_THROW(SoftEngine bad(s), std::invalid_argument);
}

TEST(SoftSpatialOrder, RefusesABadThresholdByName) {
    SoftEngine e(wide_scene());
    EXPECT_EQ(e.spatial_order_grains(), SoftEngine::default_spatial_order_grains);
    try {
        e.set_spatial_order_grains(0);
        FAIL() << "spatial_order_grains = 0 was accepted";
    } catch (const std::invalid_argument& err) {
        EXPECT_NE(std::string(err.what()).find("spatial_order_grains = 0"), std::string::npos) << err.what();
    }
}

}  // namespace
