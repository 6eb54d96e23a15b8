// Block averages (core/block_statistics.hpp) against hand computations.
#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>

#include "core/block_statistics.hpp"

namespace sawflow::core {
namespace {

TEST(CoreBlockStatistics, EqualBlocksUnitWeights) {
    // 6 cycles, 3 blocks of 2: block means 2, 4, 9 -> mean 5,
    // s^2 = (9 + 1 + 16) / 2 = 13, error = sqrt(13 / 3).
    const std::vector<double> num = {1, 3, 4, 4, 8, 10}, w(6, 1.0);
    const auto r = block_statistics(num, w, 3);
    EXPECT_EQ(r.blocks_used, 3);
    EXPECT_DOUBLE_EQ(r.mean, 5.0);
    EXPECT_DOUBLE_EQ(r.error, std::sqrt(13.0 / 3.0));
}

TEST(CoreBlockStatistics, UnevenBlocksPoolTheirWeights) {
    // 10 cycles in 3 blocks: [0,3), [3,6), [6,10) (b C / B with integer division).
    const std::vector<double> num = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10};
    const std::vector<double> w = {1, 1, 2, 1, 0, 1, 2, 2, 1, 1};
    // Block means pool numerator and weight: 6/4, 15/2, 34/6.
    const double m0 = 6.0 / 4.0, m1 = 15.0 / 2.0, m2 = 34.0 / 6.0;
    const double mean = (m0 + m1 + m2) / 3.0;
    const double s2 = ((m0 - mean) * (m0 - mean) + (m1 - mean) * (m1 - mean) + (m2 - mean) * (m2 - mean)) / 2.0;
    const auto r = block_statistics(num, w, 3);
    EXPECT_EQ(r.blocks_used, 3);
    EXPECT_NEAR(r.mean, mean, 1e-14);
    EXPECT_NEAR(r.error, std::sqrt(s2 / 3.0), 1e-14);
    // Not the unweighted mean of the cycles, nor cut into blocks of 3, 3, 3, 1.
    EXPECT_GT(std::fabs(r.mean - 5.5), 0.1);
}

TEST(CoreBlockStatistics, BlockBoundariesAreBCOverB) {
    // 10 cycles in 4 blocks: boundaries 0, 2, 5, 7, 10 (sizes 2, 3, 2, 3), not 2, 2, 2, 4.
    // A single nonzero cycle at index 4 lands in block 1 = [2, 5).
    std::vector<double> num(10, 0.0);
    const std::vector<double> w(10, 1.0);
    num[4] = 3.0;
    const auto r = block_statistics(num, w, 4);
    // Block means 0, 1, 0, 0.
    EXPECT_EQ(r.blocks_used, 4);
    EXPECT_DOUBLE_EQ(r.mean, 0.25);
    EXPECT_DOUBLE_EQ(r.error, std::sqrt((3 * 0.0625 + 0.5625) / 3.0) / 2.0);
}

TEST(CoreBlockStatistics, ZeroWeightBlocksSkipped) {
    // 8 cycles, 4 blocks of 2; block 1 has no members (an empty stratum) and is skipped, so the
    // mean is over blocks 0, 2, 3 with n = 3.
    const std::vector<double> num = {2, 2, 0, 0, 3, 3, 10, 2};
    const std::vector<double> w = {1, 1, 0, 0, 2, 1, 2, 2};
    const double m0 = 4.0 / 2.0, m2 = 6.0 / 3.0, m3 = 12.0 / 4.0;
    const double mean = (m0 + m2 + m3) / 3.0;
    const double s2 = ((m0 - mean) * (m0 - mean) + (m2 - mean) * (m2 - mean) + (m3 - mean) * (m3 - mean)) / 2.0;
    const auto r = block_statistics(num, w, 4);
    EXPECT_EQ(r.blocks_used, 3);
    EXPECT_DOUBLE_EQ(r.mean, mean);
    EXPECT_DOUBLE_EQ(r.error, std::sqrt(s2) / std::sqrt(3.0));
}

TEST(CoreBlockStatistics, OneBlockHasNoError) {
    const std::vector<double> num = {1, 2, 6}, w = {1, 1, 1};
    const auto r = block_statistics(num, w, 1);
    EXPECT_EQ(r.blocks_used, 1);
    EXPECT_DOUBLE_EQ(r.mean, 3.0);
    EXPECT_EQ(r.error, 0.0);
    // Two blocks of which one is empty: also a single block used.
    const auto r2 = block_statistics({1, 0}, {2, 0}, 2);
    EXPECT_EQ(r2.blocks_used, 1);
    EXPECT_DOUBLE_EQ(r2.mean, 0.5);
    EXPECT_EQ(r2.error, 0.0);
}

TEST(CoreBlockStatistics, AllEmptyGivesZerosNotNan) {
    const auto r = block_statistics({0, 0, 0, 0}, {0, 0, 0, 0}, 2);
    EXPECT_EQ(r.blocks_used, 0);
    EXPECT_EQ(r.mean, 0.0);
    EXPECT_EQ(r.error, 0.0);
}

TEST(CoreBlockStatistics, ConstantSeriesHasZeroError) {
    const std::vector<double> num(1000, 0.25), w(1000, 1.0);
    const auto r = block_statistics(num, w, 10);
    EXPECT_EQ(r.blocks_used, 10);
    EXPECT_DOUBLE_EQ(r.mean, 0.25);
    EXPECT_NEAR(r.error, 0.0, 1e-16);
}

TEST(CoreBlockStatistics, RejectsBadInput) {
    const std::vector<double> v = {1, 2, 3};
    EXPECT_THROW(block_statistics(v, v, 0), std::invalid_argument);
    EXPECT_THROW(block_statistics(v, v, -1), std::invalid_argument);
    EXPECT_THROW(block_statistics(v, v, 4), std::invalid_argument);
    EXPECT_THROW(block_statistics(v, {1, 2}, 1), std::invalid_argument);
    EXPECT_THROW(block_statistics({}, {}, 1), std::invalid_argument);
    EXPECT_THROW(block_statistics({1, std::nan("")}, {1, 1}, 1), std::invalid_argument);
    EXPECT_THROW(block_statistics({1, 1}, {1, -1}, 1), std::invalid_argument);
    EXPECT_NO_THROW(block_statistics(v, v, 3));
}

}  // namespace
}  // namespace sawflow::core
