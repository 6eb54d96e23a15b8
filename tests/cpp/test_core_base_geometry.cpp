// Base profile and disk covering (core/base_geometry.hpp; Levanon & Rapaport 2001: disks of
// diameter 0.33, centres 0.165 apart, 99:1 teeth of height 2 across the width 90).
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <gtest/gtest.h>

#include "core/base_geometry.hpp"

namespace sawflow::core {
namespace {

constexpr double kWidth = 90.0;

Base sawtooth(std::int64_t teeth) {
    Base b;
    b.teeth = teeth;
    return b;
}

// Disks a segment of length len gets with the header's rule (one at its start vertex, spacing
// len / ceil(len / 0.165)).
long long disks_on(double len) { return static_cast<long long>(std::ceil(len / 0.165)); }

// Distance between consecutive disks, the last one paired with the first across x = width.
std::vector<double> neighbour_gaps(const BaseGeometry& g, double width) {
    std::vector<double> gaps;
    for (std::size_t i = 0; i < g.disk_x.size(); ++i) {
        const std::size_t j = (i + 1) % g.disk_x.size();
        const double dx = g.disk_x[j] + (j == 0 ? width : 0.0) - g.disk_x[i];
        gaps.push_back(std::hypot(dx, g.disk_y[j] - g.disk_y[i]));
    }
    return gaps;
}

class CoreBaseGeometryTeeth : public ::testing::TestWithParam<std::int64_t> {};

TEST_P(CoreBaseGeometryTeeth, DiskCountFromSegmentLengths) {
    const std::int64_t s = GetParam();
    const double w = kWidth / static_cast<double>(s);
    const double rise = std::hypot(0.99 * w, 2.0), drop = std::hypot(0.01 * w, 2.0);
    const auto g = build_base_geometry(sawtooth(s), kWidth);
    EXPECT_EQ(static_cast<long long>(g.disk_x.size()), s * (disks_on(rise) + disks_on(drop)));
    EXPECT_EQ(g.disk_x.size(), g.disk_y.size());
    EXPECT_EQ(g.vertex_x.size(), static_cast<std::size_t>(2 * s + 1));
    EXPECT_EQ(g.disk_diameter, 0.33);
    EXPECT_EQ(g.max_height, 2.0);
}

TEST_P(CoreBaseGeometryTeeth, SpacingAtMostNominalAndNotMuchLess) {
    const auto g = build_base_geometry(sawtooth(GetParam()), kWidth);
    const auto gaps = neighbour_gaps(g, kWidth);
    const double max_gap = *std::max_element(gaps.begin(), gaps.end());
    EXPECT_LE(max_gap, 0.165 + 1e-12);
    EXPECT_GT(max_gap, 0.16);
    // Consecutive disks never coincide (no duplicate at a vertex or at the periodic boundary).
    EXPECT_GT(*std::min_element(gaps.begin(), gaps.end()), 0.15);
}

TEST_P(CoreBaseGeometryTeeth, HeightsAndPositionsInRange) {
    const auto g = build_base_geometry(sawtooth(GetParam()), kWidth);
    for (std::size_t i = 0; i < g.disk_x.size(); ++i) {
        EXPECT_GE(g.disk_y[i], 0.0);
        EXPECT_LE(g.disk_y[i], 2.0);
        EXPECT_GE(g.disk_x[i], 0.0);
        EXPECT_LT(g.disk_x[i], kWidth);
        // Every disk lies on the profile.
        EXPECT_NEAR(g.disk_y[i], profile_height(g, kWidth, g.disk_x[i]), 1e-12);
    }
    EXPECT_EQ(*std::max_element(g.disk_y.begin(), g.disk_y.end()), 2.0);
}

TEST_P(CoreBaseGeometryTeeth, TipAndVertexDisksExact) {
    const std::int64_t s = GetParam();
    const double w = kWidth / static_cast<double>(s);
    const auto g = build_base_geometry(sawtooth(s), kWidth);
    EXPECT_NEAR(g.vertex_x[1], 0.99 * w, 1e-12);
    EXPECT_EQ(g.vertex_y[1], 2.0);
    EXPECT_EQ(g.vertex_x.front(), 0.0);
    EXPECT_EQ(g.vertex_x.back(), kWidth);
    EXPECT_EQ(g.vertex_y.back(), 0.0);
    // A disk sits exactly on every vertex but the last (the image of the first).
    for (std::size_t v = 0; v + 1 < g.vertex_x.size(); ++v) {
        bool found = false;
        for (std::size_t i = 0; i < g.disk_x.size(); ++i)
            found = found || (g.disk_x[i] == g.vertex_x[v] && g.disk_y[i] == g.vertex_y[v]);
        EXPECT_TRUE(found) << "no disk on vertex " << v;
    }
    // The first tooth's tip disk.
    std::size_t tips = 0;
    for (std::size_t i = 0; i < g.disk_x.size(); ++i) {
        if (g.disk_y[i] == 2.0) {
            ++tips;
            if (g.disk_x[i] < w) {
                EXPECT_NEAR(g.disk_x[i], 0.99 * w, 1e-12);
            }
        }
    }
    EXPECT_EQ(tips, static_cast<std::size_t>(s));
}

TEST_P(CoreBaseGeometryTeeth, PeriodicBoundary) {
    const std::int64_t s = GetParam();
    const double w = kWidth / static_cast<double>(s);
    const auto g = build_base_geometry(sawtooth(s), kWidth);
    // One disk at x = 0 and none at (or numerically near) x = width.
    std::size_t at_zero = 0;
    for (std::size_t i = 0; i < g.disk_x.size(); ++i) {
        if (g.disk_x[i] == 0.0) ++at_zero;
        EXPECT_LT(g.disk_x[i], kWidth - 1e-6);
    }
    EXPECT_EQ(at_zero, 1u);
    // The gap from the last disk (on the last drop face) across x = width to the first equals
    // the drop face's own spacing.
    const double drop = std::hypot(0.01 * w, 2.0);
    const double drop_spacing = drop / static_cast<double>(disks_on(drop));
    const auto gaps = neighbour_gaps(g, kWidth);
    EXPECT_NEAR(gaps.back(), drop_spacing, 1e-12);
    EXPECT_NEAR(gaps[gaps.size() - 2], drop_spacing, 1e-12);
}

TEST_P(CoreBaseGeometryTeeth, Asymmetry) {
    const std::int64_t s = GetParam();
    const auto g = build_base_geometry(sawtooth(s), kWidth);
    for (std::int64_t k = 0; k < s; ++k) {
        const std::size_t v = static_cast<std::size_t>(2 * k);
        const double rise_x = g.vertex_x[v + 1] - g.vertex_x[v];
        const double drop_x = g.vertex_x[v + 2] - g.vertex_x[v + 1];
        EXPECT_NEAR(rise_x / drop_x, 99.0, 1e-8);   // projected lengths 99:1 (the paper)
        EXPECT_NEAR(rise_x + drop_x, kWidth / static_cast<double>(s), 1e-12);
    }
}

INSTANTIATE_TEST_SUITE_P(PaperTeeth, CoreBaseGeometryTeeth, ::testing::Values(10, 20));

TEST(CoreBaseGeometry, HandCountedDisks) {
    // s = 10: rise hypot(8.91, 2) = 9.1317 -> 56 disks, drop hypot(0.09, 2) = 2.0020 -> 13.
    EXPECT_EQ(build_base_geometry(sawtooth(10), kWidth).disk_x.size(), 690u);
    // s = 20: rise hypot(4.455, 2) = 4.8833 -> 30 disks, drop hypot(0.045, 2) = 2.0005 -> 13.
    EXPECT_EQ(build_base_geometry(sawtooth(20), kWidth).disk_x.size(), 860u);
}

TEST(CoreBaseGeometry, OtherAsymmetry) {
    Base b = sawtooth(3);
    b.asymmetry = 0.75;
    b.height = 1.0;
    const auto g = build_base_geometry(b, 30.0);
    const double rise = std::hypot(g.vertex_x[1] - g.vertex_x[0], 1.0);
    const double drop = std::hypot(g.vertex_x[2] - g.vertex_x[1], 1.0);
    EXPECT_NEAR(rise, std::hypot(7.5, 1.0), 1e-12);
    EXPECT_NEAR(drop, std::hypot(2.5, 1.0), 1e-12);
    EXPECT_EQ(g.max_height, 1.0);
}

TEST(CoreBaseGeometry, FlatBase) {
    Base b;
    b.kind = "flat";
    const auto g = build_base_geometry(b, kWidth);
    ASSERT_EQ(g.vertex_x.size(), 2u);
    EXPECT_EQ(g.vertex_x[0], 0.0);
    EXPECT_EQ(g.vertex_x[1], kWidth);
    EXPECT_EQ(g.vertex_y[0], 0.0);
    EXPECT_EQ(g.vertex_y[1], 0.0);
    EXPECT_EQ(g.max_height, 0.0);
    // 90 / 0.165 = 545.45 -> 546 disks, 90/546 = 0.164835 apart, including across x = 90.
    ASSERT_EQ(g.disk_x.size(), 546u);
    for (double y : g.disk_y) EXPECT_EQ(y, 0.0);
    for (double gap : neighbour_gaps(g, kWidth)) EXPECT_NEAR(gap, kWidth / 546.0, 1e-12);
    EXPECT_EQ(g.disk_x.front(), 0.0);
}

TEST(CoreBaseGeometry, NoneIsEmpty) {
    Base b;
    b.kind = "none";
    const auto g = build_base_geometry(b, kWidth);
    EXPECT_TRUE(g.empty());
    EXPECT_TRUE(g.vertex_x.empty());
    EXPECT_TRUE(g.disk_x.empty());
    EXPECT_EQ(profile_height(g, kWidth, 3.0), 0.0);
}

TEST(CoreBaseGeometry, SegmentsHaveVerticesOnly) {
    Base b = sawtooth(10);
    b.surface = "segments";
    const auto g = build_base_geometry(b, kWidth);
    EXPECT_FALSE(g.empty());
    EXPECT_EQ(g.vertex_x.size(), 21u);
    EXPECT_TRUE(g.disk_x.empty());
    EXPECT_EQ(g.disk_diameter, 0.0);
    EXPECT_EQ(g.max_height, 2.0);
    EXPECT_NEAR(profile_height(g, kWidth, 4.455), 1.0, 1e-12);
}

TEST(CoreBaseGeometry, ProfileHeightAtKnownPoints) {
    const auto g = build_base_geometry(sawtooth(10), kWidth);   // w = 9, tip at 8.91
    EXPECT_EQ(profile_height(g, kWidth, 0.0), 0.0);
    EXPECT_NEAR(profile_height(g, kWidth, 4.455), 1.0, 1e-12);   // halfway up the rising face
    EXPECT_NEAR(profile_height(g, kWidth, 8.91), 2.0, 1e-12);    // tip
    EXPECT_NEAR(profile_height(g, kWidth, 8.955), 1.0, 1e-9);    // halfway down the drop
    EXPECT_NEAR(profile_height(g, kWidth, 9.0), 0.0, 1e-12);     // next valley
    EXPECT_NEAR(profile_height(g, kWidth, 13.455), 1.0, 1e-12);  // second tooth
    // Wrapping: x = -4.5 is x = 85.5, 4.5 into the last tooth (81 .. 90): 2 * 4.5 / 8.91.
    EXPECT_NEAR(profile_height(g, kWidth, -4.5), 2.0 * 4.5 / 8.91, 1e-12);
    EXPECT_NEAR(profile_height(g, kWidth, kWidth + 4.455), 1.0, 1e-12);
    EXPECT_NEAR(profile_height(g, kWidth, kWidth), 0.0, 1e-12);
    EXPECT_NEAR(profile_height(g, kWidth, 3.0 * kWidth + 8.91), 2.0, 1e-9);

    Base flat;
    flat.kind = "flat";
    const auto gf = build_base_geometry(flat, kWidth);
    EXPECT_EQ(profile_height(gf, kWidth, 17.3), 0.0);
}

TEST(CoreBaseGeometry, RejectsBadInput) {
    EXPECT_THROW(build_base_geometry(sawtooth(0), kWidth), std::invalid_argument);
    EXPECT_THROW(build_base_geometry(sawtooth(10), 0.0), std::invalid_argument);
    EXPECT_THROW(build_base_geometry(sawtooth(10), std::nan("")), std::invalid_argument);
}

}  // namespace
}  // namespace sawflow::core
