// Stratified flow accumulator (core/strata_flow.hpp) on constructed data.
#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>

#include "core/strata_flow.hpp"

namespace sawflow::core {
namespace {

TEST(CoreStrataFlow, AssignmentDisplacementAndFlow) {
    StrataFlow sf(1.2, 4);   // strata [0,1.2), [1.2,2.4), [2.4,3.6), [3.6, inf)
    const double inf = std::numeric_limits<double>::infinity();
    //                        s0    s0    s1   s1   s2   s3   s3     s0 (z<0)  s0    s3
    const std::vector<double> z = {0.0, 1.19, 1.2, 2.0, 3.0, 3.6, 100.0, -0.5, -inf, inf};
    const std::vector<double> x0 = {0.0, 10.0, -3.0, 5.0, 1.0, 2.0, 3.0, 4.0, 7.0, 8.0};
    const std::vector<double> dx = {0.5, -0.25, 1.0, 2.0, -4.0, 0.125, 0.375, 1.5, 0.0, 3.0};
    std::vector<double> x1(z.size());
    for (std::size_t i = 0; i < z.size(); ++i) x1[i] = x0[i] + dx[i];

    EXPECT_FALSE(sf.started());
    sf.begin(z.data(), x0.data(), z.size());
    EXPECT_TRUE(sf.started());
    const double period = 2.0;
    const CycleFlow f = sf.end(x1.data(), x1.size(), period);

    ASSERT_EQ(f.stratum_count.size(), 4u);
    ASSERT_EQ(f.stratum_displacement.size(), 4u);
    EXPECT_EQ(f.stratum_count[0], 4);   // z = 0, 1.19, -0.5, -inf
    EXPECT_EQ(f.stratum_count[1], 2);   // z = 1.2, 2.0
    EXPECT_EQ(f.stratum_count[2], 1);   // z = 3.0
    EXPECT_EQ(f.stratum_count[3], 3);   // z = 3.6, 100, inf (clamped to the top)
    EXPECT_DOUBLE_EQ(f.stratum_displacement[0], 0.5 - 0.25 + 1.5 + 0.0);
    EXPECT_DOUBLE_EQ(f.stratum_displacement[1], 1.0 + 2.0);
    EXPECT_DOUBLE_EQ(f.stratum_displacement[2], -4.0);
    EXPECT_DOUBLE_EQ(f.stratum_displacement[3], 0.125 + 0.375 + 3.0);
    double total = 0.0;
    for (double d : dx) total += d;
    EXPECT_DOUBLE_EQ(f.flow, total / (10.0 * period));
    // Overall flow = density-weighted mean of the stratum velocities (the paper).
    double weighted = 0.0;
    for (std::size_t k = 0; k < 4; ++k) {
        const double v = f.stratum_displacement[k] / (static_cast<double>(f.stratum_count[k]) * period);
        weighted += v * static_cast<double>(f.stratum_count[k]) / 10.0;
    }
    EXPECT_NEAR(f.flow, weighted, 1e-15);
}

TEST(CoreStrataFlow, AssignmentIsFixedAtBegin) {
    // A grain that climbs during the cycle stays credited to its starting stratum; the z at the
    // end is not even passed.
    StrataFlow sf(1.0, 3);
    const std::vector<double> z = {0.5, 2.5};
    const std::vector<double> x0 = {0.0, 0.0}, x1 = {1.0, -2.0};
    sf.begin(z.data(), x0.data(), 2);
    auto f = sf.end(x1.data(), 2, 1.0);
    EXPECT_EQ(f.stratum_count, (std::vector<std::int64_t>{1, 0, 1}));
    EXPECT_EQ(f.stratum_displacement, (std::vector<double>{1.0, 0.0, -2.0}));
    EXPECT_DOUBLE_EQ(f.flow, -0.5);
    // end() can be read again; a new begin() reassigns.
    EXPECT_EQ(sf.end(x1.data(), 2, 1.0).stratum_count, f.stratum_count);
    const std::vector<double> z2 = {1.5, 1.7};
    sf.begin(z2.data(), x1.data(), 2);
    f = sf.end(x0.data(), 2, 1.0);
    EXPECT_EQ(f.stratum_count, (std::vector<std::int64_t>{0, 2, 0}));
    EXPECT_DOUBLE_EQ(f.stratum_displacement[1], -1.0 + 2.0);
}

TEST(CoreStrataFlow, ResetAndErrors) {
    EXPECT_THROW(StrataFlow(0.0, 3), std::invalid_argument);
    EXPECT_THROW(StrataFlow(-1.2, 3), std::invalid_argument);
    EXPECT_THROW(StrataFlow(std::nan(""), 3), std::invalid_argument);
    EXPECT_THROW(StrataFlow(1.2, 0), std::invalid_argument);

    StrataFlow sf(1.2, 2);
    EXPECT_EQ(sf.n_strata(), 2);
    EXPECT_EQ(sf.thickness(), 1.2);
    const std::vector<double> z = {0.1, 2.0}, x = {0.0, 1.0};
    EXPECT_THROW(sf.end(x.data(), 2, 1.0), std::logic_error);
    EXPECT_THROW(sf.begin(z.data(), x.data(), 0), std::invalid_argument);
    const std::vector<double> bad = {0.1, std::nan("")};
    EXPECT_THROW(sf.begin(bad.data(), x.data(), 2), std::invalid_argument);
    sf.begin(z.data(), x.data(), 2);
    EXPECT_THROW(sf.end(x.data(), 1, 1.0), std::invalid_argument);
    EXPECT_THROW(sf.end(x.data(), 2, 0.0), std::invalid_argument);
    EXPECT_NO_THROW(sf.end(x.data(), 2, 1.0));
    sf.reset();
    EXPECT_FALSE(sf.started());
    EXPECT_THROW(sf.end(x.data(), 2, 1.0), std::logic_error);
}

}  // namespace
}  // namespace sawflow::core
