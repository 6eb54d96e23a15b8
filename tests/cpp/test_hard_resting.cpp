// Grains at rest on the moving base (hard/hard_engine.hpp, "Grains at rest"): the closed-form
// base times against brute force, the lift-off phase of a ball on a plate against
// sin(omega t) = 1 / Gamma, and beds at rest (f = 0.1, and a fixed base) against the static
// state: every grain carried with the base's velocity, at a fixed height in the base frame,
// touching what carries it, few events per cycle, the ledger closed, checkpoints bit for bit.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "core/drive.hpp"
#include "core/scene.hpp"
#include "hard/collision_prediction.hpp"
#include "hard/hard_engine.hpp"
#include "test_support.hpp"

namespace {

using sawflow::core::DriveMotion;
using sawflow::core::Scene;
using sawflow::hard::HardEngine;

DriveMotion drive(double amplitude, double frequency) {
    sawflow::core::Drive d;
    d.amplitude = amplitude;
    d.frequency = frequency;
    return DriveMotion(d);
}

// base_level_time against a fine scan of y_b(t) = A sin(omega t) for its first crossing.
TEST(HardResting, BaseLevelTimeIsTheFirstCrossing) {
    const DriveMotion d = drive(1.3, 0.37);
    for (const double t : {0.0, 1.0, 7.25, 123.4, 2027.0})
        for (const double level : {-1.2, -0.5, 0.0, 0.3, 1.29})
            for (const bool rising : {true, false}) {
                const double tc = sawflow::hard::base_level_time(d, t, level, rising);
                ASSERT_GT(tc, t);
                ASSERT_LT(tc - t, d.period * (1.0 + 1e-12));
                EXPECT_NEAR(d.position(tc), level, 1e-9) << "t " << t << " level " << level;
                EXPECT_EQ(d.velocity(tc) > 0.0, rising);
                // No earlier crossing in that direction: scan [t, tc) in 10^5 steps.
                const int n = 100000;
                const double h = (tc - t) / n;
                for (int k = 0; k + 1 < n; ++k) {
                    const double a = d.position(t + k * h) - level, b = d.position(t + (k + 1) * h) - level;
                    const bool crosses = rising ? (a < 0.0 && b >= 0.0) : (a > 0.0 && b <= 0.0);
                    ASSERT_FALSE(crosses && t + (k + 1) * h < tc - 1e-9) << "earlier crossing at " << t + k * h;
                }
            }
    // |level| >= A: never (a touch at the turning point is no crossing); A = 0: never.
    EXPECT_EQ(sawflow::hard::base_level_time(d, 0.0, 1.3, true), sawflow::hard::kNever);
    EXPECT_EQ(sawflow::hard::base_level_time(drive(0.0, 0.5), 0.0, 0.0, true), sawflow::hard::kNever);
}

// The lift-off: y_b'' = -omega^2 y_b reaches -g as y_b rises through g / omega^2, i.e. at
// sin(omega t) = 1 / Gamma with the sine increasing; never for Gamma <= 1.
TEST(HardResting, LiftOffPhaseIsAnalytic) {
    const double g = 5.0;
    for (const double gamma : {1.02, 1.5, 4.0}) {
        const double f = std::sqrt(gamma * g / 1.0) / (2.0 * M_PI);
        const DriveMotion d = drive(1.0, f);
        for (const double t : {0.0, 3.3, 77.7}) {
            const double tl = sawflow::hard::lift_off_time(d, g, t);
            EXPECT_NEAR(std::sin(d.omega * tl), 1.0 / gamma, 1e-12);
            EXPECT_GT(std::cos(d.omega * tl), 0.0);
            // The base's acceleration equals -g there, and the base holds a grain just before.
            EXPECT_NEAR(-d.omega * d.omega * d.position(tl), -g, 1e-10);
            EXPECT_TRUE(sawflow::hard::base_holds(d, g, tl - 1e-6 * d.period));
            EXPECT_FALSE(sawflow::hard::base_holds(d, g, tl));
            EXPECT_FALSE(sawflow::hard::base_holds(d, g, tl + 1e-6 * d.period));
        }
    }
    const DriveMotion below = drive(1.0, std::sqrt(0.9 * g) / (2.0 * M_PI));
    EXPECT_EQ(sawflow::hard::lift_off_time(below, g, 0.0), sawflow::hard::kNever);
    for (int k = 0; k < 100; ++k) EXPECT_TRUE(sawflow::hard::base_holds(below, g, 0.01 * k * below.period));
}

// A ball (e = 0.3) dropped onto a plate at Gamma = 1.02: it settles in every cycle, rests, and lifts off
// where the plate's downward acceleration reaches g.  Just after the lift-off it flies freely
// from the plate's position and velocity at the analytic lift-off time t_L:
//     v_y(t) = u_b(t_L) - g (t - t_L),   y(t) = y_rest + y_b(t_L) + u_b(t_L) (t - t_L) - g (t - t_L)^2 / 2.
TEST(HardResting, BallLiftsOffAtTheAnalyticPhase) {
    const double g = 5.0, gamma = 1.02;
    Scene s = sawflow::test::one_disk_on_flat_plate(3.0, 20.0);
    s.gravity = g;
    s.drive.amplitude = 1.0;
    s.drive.frequency = std::sqrt(gamma * g) / (2.0 * M_PI);
    s.hard.restitution = 0.3;
    HardEngine e(s);
    // Dropped without horizontal motion or spin (a ball rolling on the plate rolls on).
    e.set_state({}, {}, {0.0}, {0.0}, {0.0}, {});
    const DriveMotion d(s.drive);
    e.advance_cycles(3);
    ASSERT_GT(e.statistics().rest_entries, 0);
    for (int cycle = 0; cycle < 3; ++cycle) {
        const double tl = sawflow::hard::lift_off_time(d, g, e.time());
        ASSERT_LT(tl, e.time() + d.period);
        // Resting just before: the plate's velocity, a fixed gap (contact) in the plate's frame.
        e.advance_to(tl - 1e-3 * d.period);
        ASSERT_EQ(e.vy()[0], d.velocity(e.time())) << "the ball must rest on the plate before the lift-off";
        EXPECT_EQ(e.vx()[0], 0.0);
        const double rest_y = e.y()[0] - d.position(e.time());
        EXPECT_NEAR(rest_y, 0.5, 1e-9);
        const std::int64_t lifts = e.statistics().lift_offs;
        const double dt = 1e-3 * d.period;
        e.advance_to(tl + dt);
        EXPECT_EQ(e.statistics().lift_offs, lifts + 1);
        const double ub = d.velocity(tl);
        std::printf("cycle %d: lift-off at phase %.12f (analytic asin(1/Gamma) = %.12f); v_y %.15f vs %.15f\n", cycle,
                    std::fmod(d.omega * tl, 2.0 * M_PI), std::asin(1.0 / gamma), e.vy()[0], ub - g * dt);
        EXPECT_NEAR(e.vy()[0], ub - g * dt, 1e-12);
        EXPECT_NEAR(e.y()[0], rest_y + d.position(tl) + ub * dt - 0.5 * g * dt * dt, 1e-11);
        e.advance_cycles(1);
    }
}

Scene resting_bed(int layers, double frequency, double amplitude) {
    Scene s;
    s.grains.layers = layers;
    s.drive.frequency = frequency;
    s.drive.amplitude = amplitude;
    return s;
}

// The static state: every grain resting, with the base's velocity and no spin, at a height in the
// base frame that the base's motion does not change, touching the base or a grain below it, and
// never overlapping.  Checked at several phases of a cycle.
void expect_static_bed(HardEngine& e, const DriveMotion& d, const char* what) {
    const auto c0 = e.checkpoint();
    const std::size_t n = e.size();
    ASSERT_EQ(c0.resting.size(), n);
    EXPECT_EQ(std::count(c0.resting.begin(), c0.resting.end(), 1), static_cast<long>(n)) << what;
    const double t0 = e.time();
    std::vector<double> rest_y(n);
    const auto y0 = e.y();
    for (std::size_t i = 0; i < n; ++i) rest_y[i] = y0[i] - d.position(t0);
    const std::int64_t events0 = e.statistics().events();
    double worst_height = 0.0;
    for (int k = 1; k <= 8; ++k) {
        e.advance_to(t0 + k * d.period / 8.0);
        const auto y = e.y(), vx = e.vx(), vy = e.vy(), w = e.omega();
        for (std::size_t i = 0; i < n; ++i) {
            ASSERT_EQ(vx[i], 0.0) << what << " grain " << i;
            ASSERT_EQ(vy[i], d.velocity(e.time())) << what << " grain " << i;
            ASSERT_EQ(w[i], 0.0) << what << " grain " << i;
            worst_height = std::max(worst_height, std::abs(y[i] - d.position(e.time()) - rest_y[i]));
        }
        EXPECT_LE(e.max_overlap(), 1e-9) << what;
    }
    std::printf("%s: %zu grains at rest; over a cycle their heights in the base frame move by <= %.2e, %.2f events "
                "per grain\n", what, n, worst_height, static_cast<double>(e.statistics().events() - events0) / n);
    EXPECT_LT(worst_height, 1e-12) << what;
    // Supported: each grain touches the base or a grain whose centre is lower.
    const auto x = e.x(), y = e.y(), dia = e.diameter();
    const double width = 90.0;
    int unsupported = 0;
    for (std::size_t i = 0; i < n; ++i) {
        bool on_grain = false;
        for (std::size_t j = 0; j < n && !on_grain; ++j) {
            if (j == i || !(y[j] < y[i])) continue;
            double dx = std::abs(x[i] - x[j]);
            dx = std::min(dx, width - dx);
            const double sigma = 0.5 * (dia[i] + dia[j]);
            on_grain = std::hypot(dx, y[i] - y[j]) < sigma * (1.0 + 1e-9);
        }
        // Near the base (within its tooth height 2 plus a grain): the base may carry it.
        const bool near_base = y[i] - d.position(e.time()) < 2.0 + 0.5 * dia[i] + 0.2;
        if (!on_grain && !near_base) ++unsupported;
    }
    EXPECT_EQ(unsupported, 0) << what;
}

// The beds of issue 9 that all but hung (h = 2, f = 0.1 and amplitude 0; and h = 4): they come to
// rest, after which a cycle costs a few events per grain (the cell crossings as the base carries
// the bed up and down, none on a fixed base), and the ledger closes: while at rest the base's
// work is the bed's change of K + U, with no dissipation.
TEST(HardResting, BedsBelowGammaOneComeToRest) {
    struct Case {
        int layers;
        double frequency, amplitude;
        const char* name;
    };
    for (const Case c : {Case{2, 0.1, 1.0, "h = 2, f = 0.1"}, Case{2, 0.5, 0.0, "h = 2, amplitude 0"},
                         Case{4, 0.1, 1.0, "h = 4, f = 0.1"}}) {
        const Scene s = resting_bed(c.layers, c.frequency, c.amplitude);
        const DriveMotion d(s.drive);
        HardEngine e(s);
        const auto e0 = e.energy();
        e.advance_cycles(10);
        const std::int64_t ev10 = e.statistics().events();
        const auto e10 = e.energy();
        e.advance_cycles(10);
        const auto e20 = e.energy();
        const double per_grain_cycle = static_cast<double>(e.statistics().events() - ev10) / (10.0 * e.size());
        std::printf("%s: %.2f events per grain per cycle in cycles 10-20 (%lld rests, %lld releases)\n", c.name,
                    per_grain_cycle, static_cast<long long>(e.statistics().rest_entries),
                    static_cast<long long>(e.statistics().rest_releases));
        EXPECT_LT(per_grain_cycle, 10.0) << c.name;
        const double closure =
            (e20.total() - e0.total()) - ((e20.work_base - e0.work_base) - (e20.dissipated - e0.dissipated));
        EXPECT_LT(std::abs(closure), 1e-13 * e0.total()) << c.name;
        // At rest: nothing dissipated, and whatever the base did went into K + U.
        EXPECT_EQ(e20.dissipated, e10.dissipated) << c.name;
        EXPECT_NEAR(e20.work_base - e10.work_base, e20.total() - e10.total(), 1e-12 * e0.total()) << c.name;
        expect_static_bed(e, d, c.name);
    }
}

// A checkpoint taken with grains at rest continues bit for bit: a bed at rest (f = 0.1), and a
// layer at Gamma = 1.02 whose grains rest and lift off in every cycle.
TEST(HardResting, CheckpointWithRestingGrainsContinuesBitForBit) {
    for (const double f : {0.1, std::sqrt(1.02 * 5.0) / (2.0 * M_PI)}) {
        const Scene s = resting_bed(2, f, 1.0);
        HardEngine a(s);
        a.advance_cycles(4);
        const auto c = a.checkpoint();
        EXPECT_GT(std::count(c.resting.begin(), c.resting.end(), 1), 0) << "f = " << f;
        a.advance_cycles(3);
        HardEngine b(s);
        b.restore(c);
        b.advance_cycles(3);
        EXPECT_EQ(a.x(), b.x());
        EXPECT_EQ(a.y(), b.y());
        EXPECT_EQ(a.vx(), b.vx());
        EXPECT_EQ(a.vy(), b.vy());
        EXPECT_EQ(a.omega(), b.omega());
        EXPECT_EQ(a.energy().work_base, b.energy().work_base);
        EXPECT_EQ(a.energy().dissipated, b.energy().dissipated);
        EXPECT_EQ(a.statistics().events(), b.statistics().events());
        EXPECT_EQ(a.statistics().lift_offs, b.statistics().lift_offs);
    }
}

// ---- the floor of a box without a base (base.kind = "none", gravity) -----------------------------

// Two disks of diameter 0.99 (the lattice's two rows are 1 apart: they must not touch at the
// start) in a box without a base, 3 wide.
Scene floor_pair(double restitution) {
    Scene s = sawflow::test::one_disk_on_flat_plate(3.0, 20.0);
    s.base.kind = "none";
    s.grains.layers = 2;
    s.grains.diameter_min = s.grains.diameter_max = 0.99;
    s.hard.restitution = restitution;
    return s;
}

// A ball bouncing with restitution e on a grain at rest on the floor (which the ball's impulses
// press onto the fixed floor: it acts as a fixed support, as the base does).  Dropped from a
// height h above contact it arrives at v_0 = sqrt(2 g h) after v_0 / g; each bounce leaves with
// e times its arrival speed, so the k-th impact (k = 0, 1, ...) is at speed v_k = e^k v_0, and
// the flight before it lasts 2 v_k / g (k >= 1).  The first impact slower than
// hard.velocity_threshold, the K-th with K = ceil(log(v_thr / v_0) / log e), brings it to rest, at
//     t_rest = v_0 / g + sum_{k=1}^{K} 2 e^k v_0 / g = v_0 / g + (2 v_0 / g) e (1 - e^K) / (1 - e),
// the threshold's truncation of the collapse's finite total (v_0 / g) (1 + e) / (1 - e) (the
// infinite sum; for a ball leaving the support at v_0, the familiar 2 v_0 / (g (1 - e))).  Then
// it costs nothing.  Every impact is booked as dissipation: (1 - e^2) m v_k^2 / 2 per bounce and
// the rest m v_K^2 / 2 at rest, which telescopes to m v_0^2 / 2 = m g h: the ledger's
// dissipation is exactly the potential energy lost, the support doing no work.
TEST(HardResting, BallOnAGrainOnTheFloorRestsAtTheAnalyticTime) {
    const double g = 5.0, h = 0.8;
    for (const double e_n : {0.5, 0.8}) {
        Scene s = floor_pair(e_n);
        s.gravity = g;
        s.hard.tc = 0.0;   // no TC model: every impact has the law's e (the last flights are ~1e-4 long)
        HardEngine e(s);
        // Grain 0 on the floor (it rests there at once), the ball h above contact with it.
        const double d = 0.99, m = d * d, contact = 0.5 * d + d;
        e.set_state({1.5, 1.5}, {0.5 * d, contact + h}, {0.0, 0.0}, {0.0, 0.0}, {0.0, 0.0}, {});
        const auto e0 = e.energy();
        const double v0 = std::sqrt(2.0 * g * h), vt = s.hard.velocity_threshold;
        const int K = static_cast<int>(std::ceil(std::log(vt / v0) / std::log(e_n)));
        ASSERT_LT(std::pow(e_n, K) * v0, vt);
        ASSERT_GE(std::pow(e_n, K - 1) * v0, vt);
        const double t_rest = v0 / g + (2.0 * v0 / g) * e_n * (1.0 - std::pow(e_n, K)) / (1.0 - e_n);
        const double t_start = e.time();
        // Just before the analytic rest the ball is still flying (above contact or moving); just
        // after it rests on grain 0 at contact, with no velocity.
        e.advance_to(t_start + t_rest - 1e-7);
        ASSERT_EQ(e.statistics().rest_entries, 1) << "e " << e_n << ": only grain 0, on the floor, rests before";
        e.advance_to(t_start + t_rest + 1e-7);
        EXPECT_EQ(e.statistics().rest_entries, 2) << "e " << e_n;
        EXPECT_EQ(e.statistics().grain_collisions, K + 1) << "e " << e_n << ": K bounces and the rest entry";
        const auto v = e.vy();
        EXPECT_EQ(v[1], 0.0);
        EXPECT_EQ(e.vx()[1], 0.0);
        EXPECT_NEAR(e.y()[1], contact, 1e-12);
        std::printf("e = %.1f: at rest after %d bounces by t = %.12f (analytic %.12f; untruncated %.12f)\n", e_n, K,
                    e.time(), t_start + t_rest, t_start + (v0 / g) * (1.0 + e_n) / (1.0 - e_n));
        // The ledger: no work, the potential energy m g h dissipated, to rounding.
        const auto e1 = e.energy();
        EXPECT_EQ(e1.work_base, 0.0);
        EXPECT_NEAR(e1.dissipated - e0.dissipated, m * g * h, 1e-12);
        EXPECT_NEAR(e1.total(), e0.total() - m * g * h, 1e-12);
        EXPECT_NEAR(e1.channels.tangential_grain, 0.0, 1e-15);   // the rest of each loss, to rounding
        // At rest it costs nothing: no event in 5 cycles.
        const std::int64_t events = e.statistics().events();
        e.advance_cycles(5);
        EXPECT_EQ(e.statistics().events(), events);
        EXPECT_EQ(e.energy().total(), e1.total());
        EXPECT_LE(e.max_overlap(), 1e-12);
    }
}

// The floor itself stays elastic and specular (as in the soft engine): a grain arriving faster
// than the threshold bounces back up to its height, for ever; one arriving slower rests on it
// (its last m v^2 / 2 booked as grain-base dissipation); one sliding along the floor faster than
// the threshold does not (the floor has no friction to stop it) and keeps bouncing.
TEST(HardResting, FloorRestsOnlyWhatArrivesSlowerThanTheThreshold) {
    Scene s = sawflow::test::one_disk_on_flat_plate(3.0, 20.0);
    s.base.kind = "none";
    {
        HardEngine e(s);
        e.set_state({1.5}, {2.5}, {0.0}, {0.0}, {0.0}, {});
        const double e0 = e.energy().total();
        e.advance_cycles(10);
        EXPECT_EQ(e.statistics().rest_entries, 0);
        EXPECT_GT(e.statistics().wall_reflections, 10);
        EXPECT_NEAR(e.energy().total(), e0, 1e-12);
        EXPECT_EQ(e.energy().dissipated, 0.0);
    }
    {
        HardEngine e(s);
        const double vt = s.hard.velocity_threshold;
        e.set_state({1.5}, {0.5 + 1e-9}, {0.5 * vt}, {-0.5 * vt}, {0.0}, {});
        const auto e0 = e.energy();
        e.advance_cycles(1);
        EXPECT_EQ(e.statistics().rest_entries, 1);
        const auto e1 = e.energy();
        EXPECT_EQ(e.vx()[0], 0.0);
        EXPECT_EQ(e.vy()[0], 0.0);
        EXPECT_NEAR(e1.dissipated, e0.kinetic_translational + 1.0 * 5.0 * 1e-9, 1e-15);
        EXPECT_EQ(e1.dissipated, e1.channels.normal_base) << "frictionless floor: all normal, grain-base";
        EXPECT_NEAR(e1.total() - e0.total(), -e1.dissipated, 1e-15);
    }
    {
        HardEngine e(s);
        const double vt = s.hard.velocity_threshold;
        e.set_state({1.5}, {0.5 + 1e-9}, {2.0 * vt}, {-0.5 * vt}, {0.0}, {});
        e.advance_cycles(1);
        EXPECT_EQ(e.statistics().rest_entries, 0);
        EXPECT_EQ(e.vx()[0], 2.0 * vt);
        EXPECT_EQ(e.energy().dissipated, 0.0);
    }
}

// The bed of bench_hard --physics's "flat floor" row (h = 2, 90 grains wide, e_n = 0.9, the
// default friction; base.kind = "none") and a thicker one (h = 4, the "soft" restitution): they
// settle onto the floor, and a settled cycle costs a few events per grain, against ~2e4 when
// grains could not rest on the floor.  The ledger closes to rounding, nothing overlaps, and
// each resting grain is still, touching the floor or a lower grain.
TEST(HardResting, BedOnTheFloorComesToRest) {
    struct Case {
        int layers;
        const char* law;
        const char* name;
    };
    for (const Case c : {Case{2, "constant", "floor, h = 2, e = 0.9"}, Case{4, "soft", "floor, h = 4, soft"}}) {
        Scene s;
        s.base.kind = "none";
        s.grains.layers = c.layers;
        s.drive.frequency = 0.6;
        s.hard.restitution_law = c.law;
        HardEngine e(s);
        const auto e0 = e.energy();
        e.advance_cycles(10);
        e.set_check_overlaps(true);   // after every event of the settled cycles
        const std::int64_t ev10 = e.statistics().events();
        e.advance_cycles(10);
        const auto e20 = e.energy();
        const double per_grain_cycle = static_cast<double>(e.statistics().events() - ev10) / (10.0 * e.size());
        e.set_check_overlaps(false);
        const auto ck = e.checkpoint();
        const auto resting = std::count(ck.resting.begin(), ck.resting.end(), 1);
        std::printf("%s: %.2f events per grain per cycle in cycles 10-20, %ld of %zu grains resting\n", c.name,
                    per_grain_cycle, static_cast<long>(resting), e.size());
        EXPECT_LT(per_grain_cycle, 100.0) << c.name;
        EXPECT_GT(resting, static_cast<long>(9 * e.size() / 10)) << c.name;
        const double closure =
            (e20.total() - e0.total()) - ((e20.work_base - e0.work_base) - (e20.dissipated - e0.dissipated));
        EXPECT_LT(std::abs(closure), 1e-13 * e0.total()) << c.name;
        EXPECT_EQ(e20.work_base, 0.0) << c.name << ": the floor does no work";
        EXPECT_LE(e.max_overlap(), 1e-9) << c.name;
        const auto x = e.x(), y = e.y(), vx = e.vx(), vy = e.vy(), dia = e.diameter();
        int unsupported = 0;
        for (std::size_t i = 0; i < e.size(); ++i) {
            if (!ck.resting[i]) continue;
            ASSERT_EQ(vx[i], 0.0) << c.name << " grain " << i;
            ASSERT_EQ(vy[i], 0.0) << c.name << " grain " << i;
            bool supported = std::abs(y[i] - 0.5 * dia[i]) < 1e-9;
            for (std::size_t j = 0; j < e.size() && !supported; ++j) {
                if (j == i || !(y[j] < y[i])) continue;
                double dx = std::abs(x[i] - x[j]);
                dx = std::min(dx, s.box.width - dx);
                supported = std::hypot(dx, y[i] - y[j]) < 0.5 * (dia[i] + dia[j]) * (1.0 + 1e-9);
            }
            if (!supported) ++unsupported;
        }
        EXPECT_EQ(unsupported, 0) << c.name;
        // Checkpointed with grains at rest on the floor, it continues bit for bit.
        e.advance_cycles(2);
        HardEngine b(s);
        b.restore(ck);
        b.advance_cycles(2);
        EXPECT_EQ(e.x(), b.x()) << c.name;
        EXPECT_EQ(e.y(), b.y()) << c.name;
        EXPECT_EQ(e.vy(), b.vy()) << c.name;
        EXPECT_EQ(e.energy().dissipated, b.energy().dissipated) << c.name;
        EXPECT_EQ(e.statistics().events(), b.statistics().events()) << c.name;
    }
}

}  // namespace

// A grain cornered between a tooth's steep face and a resting grain (the event storm of
// validation/thin_layers.py at h = 1, s = 5, f = 0.6 and h = 2, s = 5, f = 0.7, "soft" laws: 5760
// and 11520 events at one time).  The three grains as they were at the storm, shifted into the
// base frame of the first lowest point: grain 0 flying, touching a base disk of the steep face
// (normal (1.0, -0.011)) and grain 1 (normal (-0.988, -0.154) from 1 to 0: grain 0 below it);
// grain 1 resting on grain 2 through a near-horizontal contact (normal (-0.997, 0.083)), grain 2
// resting.  Grain 0 moves up into that wedge (about 9.5 degrees), at 0.2.  It hit grain 1 from
// below, which released it; pushed into grain 2 at zero gap, grain 1 was trapped and rested
// again at once, its new velocity dissipated, and grain 0, bounced back by the face, hit it
// again: the corner absorbed energy at every round, an inelastic collapse at one instant (82
// releases and 281 events here, the storm's thousands there).  A cornered grain (within tc of
// its last collision with what the base carries) leaves a resting grain resting: it bounces off
// the rigid corner, elastically by the TC model, a few reflections (about pi / 9.5 degrees at
// most), and falls out of it; only its first hit, not yet cornered, may release grain 1.
TEST(HardResting, CorneredGrainDoesNotReleaseTheRestingGrain) {
    Scene s;
    s.grains.layers = 1;
    s.base.teeth = 5;
    s.drive.frequency = 0.6;
    HardEngine e(s);
    sawflow::hard::HardCheckpoint c = e.checkpoint();
    const double shift = -1.0 - 0.2745880505736442;   // y_b at the first lowest point minus y_b at the storm
    c.x = {72.50496881270743, 73.45671033095812, 74.378696308204};
    c.y = {1.9597317460004755 + shift, 2.108349819671533 + shift, 2.031155358447193 + shift};
    c.diameter = {0.9846310918219388, 0.9419194519054145, 0.9085044207051397};
    c.vx = {0.0, 0.0, 0.0};
    c.vy = {0.2, 0.0, 0.0};   // the base's velocity is 0 at its lowest point
    c.omega = {0.0, 0.0, 0.0};
    c.x_unwrapped = c.x;
    c.last_collision.assign(3, -1e300);
    c.resting = {0, 1, 1};
    e.restore(c);
    const DriveMotion d(s.drive);
    const double t0 = e.time(), rest1 = c.y[1] - d.position(t0), rest2 = c.y[2] - d.position(t0);
    const auto e0 = e.energy();
    e.advance_to(t0 + 0.01);
    const auto& st = e.statistics();
    std::printf("cornered grain: %lld grain and %lld base collisions, %lld releases, %lld rest entries\n",
                static_cast<long long>(st.grain_collisions), static_cast<long long>(st.base_collisions),
                static_cast<long long>(st.rest_releases), static_cast<long long>(st.rest_entries));
    EXPECT_LE(st.rest_releases, 1);
    EXPECT_LE(st.rest_entries, 1);
    EXPECT_LE(st.grain_collisions + st.base_collisions, 40);
    // Grains 1 and 2 still rest where they did; grain 0 has left the corner, falling in the base
    // frame; nothing overlaps and the ledger closes to rounding.
    const double t = e.time();
    for (const auto& [k, h] : {std::pair<int, double>{1, rest1}, std::pair<int, double>{2, rest2}}) {
        EXPECT_EQ(e.vx()[k], 0.0) << "grain " << k;
        EXPECT_NEAR(e.vy()[k], d.velocity(t), 1e-12) << "grain " << k;
        EXPECT_NEAR(e.y()[k] - d.position(t), h, 1e-12) << "grain " << k;
    }
    EXPECT_LT(e.vy()[0] - d.velocity(t), 0.0);
    EXPECT_LE(e.max_overlap(), 1e-9);
    const auto e1 = e.energy();
    EXPECT_NEAR(e1.total() - e0.total(), (e1.work_base - e0.work_base) - (e1.dissipated - e0.dissipated),
                1e-12 * (1.0 + std::abs(e0.total())));
    // The whole cycle runs (the lift-off releases both) without a storm.
    EXPECT_NO_THROW(e.advance_cycles(1));
    EXPECT_LE(e.max_overlap(), 1e-9);
}

// The thin layer whose run stopped with the storm: h = 1, s = 5, f = 0.6, "soft" restitution and
// tangential rule, stopped in cycle 697 (5760 events at t = 1163.4071178989866) before the fix.
// The cycle at which a corner forms depends on the trajectory's rounding, so this is the
// regression on this tool chain; the test above is the mechanism itself.
TEST(HardResting, ThinLayerWithWideTeethRunsWithoutStorm) {
    Scene s;
    s.grains.layers = 1;
    s.base.teeth = 5;
    s.drive.frequency = 0.6;
    s.hard.restitution_law = "soft";
    s.hard.tangential = "soft";
    HardEngine e(s);
    const auto e0 = e.energy();
    EXPECT_NO_THROW(e.advance_cycles(800));
    EXPECT_LE(e.max_overlap(), 1e-9);
    const auto e1 = e.energy();
    EXPECT_NEAR(e1.total() - e0.total(), (e1.work_base - e0.work_base) - (e1.dissipated - e0.dissipated),
                1e-9 * e1.dissipated);
}
