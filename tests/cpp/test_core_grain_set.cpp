// Initial grains (core/grain_set.hpp): sizes, masses, the grid above the base's reach, and
// portable seeded randomness (GSL mt19937, draws: all diameters, then one angle per grain).
#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>

#include <gsl/gsl_rng.h>
#include <gtest/gtest.h>

#include "core/base_geometry.hpp"
#include "core/drive.hpp"
#include "core/grain_set.hpp"

namespace sawflow::core {
namespace {

constexpr double kWcaRange = 1.122462048309373;   // 2^(1/6)

using Rng = std::unique_ptr<gsl_rng, void (*)(gsl_rng*)>;
Rng make_rng(unsigned long seed) {
    Rng r(gsl_rng_alloc(gsl_rng_mt19937), gsl_rng_free);
    gsl_rng_set(r.get(), seed);
    return r;
}

TEST(CoreGrainSet, CountAndSizes) {
    const Scene s;
    const auto g = generate_grains(s);
    ASSERT_EQ(g.size(), 360u);   // 90 columns x 4 layers
    for (auto* v : {&g.x, &g.y, &g.vx, &g.vy, &g.omega, &g.mass, &g.inertia}) EXPECT_EQ(v->size(), 360u);
    for (std::size_t i = 0; i < g.size(); ++i) {
        const double d = g.diameter[i];
        EXPECT_GE(d, 0.9);
        EXPECT_LE(d, 1.0);
        EXPECT_DOUBLE_EQ(g.mass[i], d * d);
        EXPECT_DOUBLE_EQ(g.inertia[i], 0.5 * g.mass[i] * (0.5 * d) * (0.5 * d));   // m r^2 / 2
        EXPECT_EQ(g.omega[i], 0.0);
        EXPECT_NEAR(std::hypot(g.vx[i], g.vy[i]), 0.1, 1e-15);
    }
    // Sizes are spread over the range, not stuck at one end.
    const auto [lo, hi] = std::minmax_element(g.diameter.begin(), g.diameter.end());
    EXPECT_LT(*lo, 0.91);
    EXPECT_GT(*hi, 0.99);
}

TEST(CoreGrainSet, DrawOrderDiametersThenAngles) {
    Scene s;
    s.grains.seed = 12345;
    s.grains.initial_speed = 0.7;
    const auto g = generate_grains(s);
    auto ref = make_rng(12345);
    for (std::size_t i = 0; i < g.size(); ++i)
        EXPECT_EQ(g.diameter[i], 0.9 + (1.0 - 0.9) * gsl_rng_uniform(ref.get())) << i;
    for (std::size_t i = 0; i < g.size(); ++i) {
        const double a = 2.0 * M_PI * gsl_rng_uniform(ref.get());
        EXPECT_EQ(g.vx[i], 0.7 * std::cos(a)) << i;
        EXPECT_EQ(g.vy[i], 0.7 * std::sin(a)) << i;
    }
    // The saved state continues the stream where generation stopped.
    ASSERT_EQ(g.rng_state.size(), gsl_rng_size(ref.get()));
    auto restored = make_rng(1);
    std::memcpy(gsl_rng_state(restored.get()), g.rng_state.data(), g.rng_state.size());
    for (int k = 0; k < 5; ++k) EXPECT_EQ(gsl_rng_get(restored.get()), gsl_rng_get(ref.get()));
}

TEST(CoreGrainSet, GridSpacingAndIndexOrder) {
    Scene s;
    s.grains.columns = 60;
    s.grains.layers = 3;
    const auto g = generate_grains(s);
    const double y0 = grid_first_row_y(s);
    for (std::size_t row = 0; row < 3; ++row) {
        for (std::size_t col = 0; col < 60; ++col) {
            const std::size_t i = row * 60 + col;
            EXPECT_DOUBLE_EQ(g.x[i], (static_cast<double>(col) + 0.5) * 1.5);   // 90 / 60
            EXPECT_DOUBLE_EQ(g.y[i], y0 + static_cast<double>(row));
        }
    }
}

TEST(CoreGrainSet, FirstRowHeight) {
    Scene s;   // sawtooth: A + H + d_b/2 + 2^(1/6) d_max/2 + 0.05
    EXPECT_DOUBLE_EQ(grid_first_row_y(s), 1.0 + 2.0 + 0.165 + 0.5 * kWcaRange + 0.05);
    s.base.kind = "flat";
    EXPECT_DOUBLE_EQ(grid_first_row_y(s), 1.0 + 0.165 + 0.5 * kWcaRange + 0.05);
    s.base.kind = "none";
    EXPECT_DOUBLE_EQ(grid_first_row_y(s), 0.5);
    s.grains.diameter_max = 0.8;
    EXPECT_DOUBLE_EQ(grid_first_row_y(s), 0.4);
}

// Every grain is beyond the WCA cut of every base disk even with the base at its highest.
void expect_above_base_reach(const Scene& s) {
    const auto g = generate_grains(s);
    const auto base = build_base_geometry(s.base, s.box.width);
    const double lift = s.drive.amplitude;   // y_b at its maximum
    const double L = s.box.width;
    for (std::size_t i = 0; i < g.size(); ++i) {
        const double cut = kWcaRange * 0.5 * (g.diameter[i] + base.disk_diameter);
        EXPECT_GT(g.y[i] - 0.5 * g.diameter[i], lift + base.max_height) << i;
        for (std::size_t k = 0; k < base.disk_x.size(); ++k) {
            double dx = std::fabs(g.x[i] - base.disk_x[k]);
            dx = std::min(dx, L - dx);
            const double dy = g.y[i] - (base.disk_y[k] + lift);
            ASSERT_GT(std::hypot(dx, dy), cut) << "grain " << i << " disk " << k;
        }
    }
}

TEST(CoreGrainSet, AboveTheBaseReach) {
    Scene s;
    expect_above_base_reach(s);
    s.base.teeth = 40;
    s.drive.amplitude = 2.5;
    expect_above_base_reach(s);
    s.base.kind = "flat";
    expect_above_base_reach(s);
    // Large base disks: the margin widens so the WCA cut is still cleared.
    s.base.kind = "sawtooth";
    s.base.disk_diameter = 2.0;
    s.base.disk_spacing = 1.0;
    expect_above_base_reach(s);
}

TEST(CoreGrainSet, SameSeedSameBits) {
    Scene s;
    s.grains.seed = 7;
    const auto a = generate_grains(s), b = generate_grains(s);
    EXPECT_EQ(a.x, b.x);
    EXPECT_EQ(a.y, b.y);
    EXPECT_EQ(a.vx, b.vx);
    EXPECT_EQ(a.vy, b.vy);
    EXPECT_EQ(a.diameter, b.diameter);
    EXPECT_EQ(a.rng_state, b.rng_state);
    EXPECT_EQ(0, std::memcmp(a.diameter.data(), b.diameter.data(), a.diameter.size() * sizeof(double)));
}

TEST(CoreGrainSet, DifferentSeedDifferentGrains) {
    Scene s;
    s.grains.seed = 7;
    const auto a = generate_grains(s);
    s.grains.seed = 8;
    const auto b = generate_grains(s);
    EXPECT_NE(a.diameter, b.diameter);
    EXPECT_NE(a.vx, b.vx);
    EXPECT_NE(a.rng_state, b.rng_state);
    EXPECT_EQ(a.x, b.x);   // the grid does not depend on the seed
}

TEST(CoreGrainSet, RejectsInvalidScene) {
    Scene s;
    s.grains.columns = 0;
    EXPECT_THROW(generate_grains(s), std::invalid_argument);
}

TEST(CoreGrainSet, EqualDiametersAndZeroSpeed) {
    Scene s;
    s.grains.diameter_min = 1.0;
    s.grains.initial_speed = 0.0;
    const auto g = generate_grains(s);
    for (std::size_t i = 0; i < g.size(); ++i) {
        EXPECT_EQ(g.diameter[i], 1.0);
        EXPECT_EQ(g.inertia[i], 0.125);
        EXPECT_EQ(std::hypot(g.vx[i], g.vy[i]), 0.0);
    }
}

}  // namespace
}  // namespace sawflow::core
