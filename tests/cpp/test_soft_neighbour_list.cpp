// The Verlet list against brute force: every pair within the list range appears exactly once,
// and no pair beyond it, for periodic and walled boxes, including grids too small for the half
// stencil (fewer than 3 cells along a periodic direction); in the canonical order (rows by the
// lower index, each by the higher), which makes the engine's trajectory independent of the skin.
#include <gsl/gsl_rng.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "test_support.hpp"

#include "core/scene.hpp"
#include "soft/neighbour_list.hpp"
#include "soft/soft_engine.hpp"

namespace {

using Pairs = std::set<std::pair<int, int>>;

Pairs brute_force(const std::vector<double>& x, const std::vector<double>& y, double w, double h, bool py,
                  double range) {
    Pairs p;
    for (std::size_t i = 0; i < x.size(); ++i)
        for (std::size_t j = i + 1; j < x.size(); ++j) {
            double dx = x[i] - x[j];
            dx -= w * std::round(dx / w);
            double dy = y[i] - y[j];
            if (py) dy -= h * std::round(dy / h);
            if (dx * dx + dy * dy < range * range) p.insert({static_cast<int>(i), static_cast<int>(j)});
        }
    return p;
}

struct Case {
    double width, height;
    bool periodic_y;
    double range;
    int n;
};

class NeighbourListVsBruteForce : public ::testing::TestWithParam<Case> {};

TEST_P(NeighbourListVsBruteForce, EveryPairOnceAndNoneBeyondRange) {
    const Case c = GetParam();
    gsl_rng* rng = gsl_rng_alloc(gsl_rng_mt19937);
    gsl_rng_set(rng, 7);
    for (int trial = 0; trial < 20; ++trial) {
        std::vector<double> x(c.n), y(c.n);
        for (int i = 0; i < c.n; ++i) {
            x[i] = c.width * gsl_rng_uniform(rng);
            // Walled boxes: grains anywhere in [-2, height) (the grid follows their extent).
            y[i] = c.periodic_y ? c.height * gsl_rng_uniform(rng) : -2.0 + (c.height + 2.0) * gsl_rng_uniform(rng);
        }
        sawflow::soft::NeighbourList list(c.width, c.height, c.periodic_y, c.range);
        list.build(x, y);
        Pairs got;
        std::size_t entries = 0;
        for (int i = 0; i < c.n; ++i)
            for (int k = list.start()[i]; k < list.start()[i + 1]; ++k) {
                const int j = list.partners()[k];
                got.insert({std::min(i, j), std::max(i, j)});
                ++entries;
                // Canonical order: the row of the lower index, ascending, and its owner recorded.
                ASSERT_GT(j, i) << "trial " << trial;
                if (k > list.start()[i]) ASSERT_GT(j, list.partners()[k - 1]) << "trial " << trial;
                ASSERT_EQ(list.owners()[k], i) << "trial " << trial;
            }
        EXPECT_EQ(entries, got.size()) << "a pair is listed twice (trial " << trial << ")";
        EXPECT_EQ(got, brute_force(x, y, c.width, c.height, c.periodic_y, c.range)) << "trial " << trial;
    }
    gsl_rng_free(rng);
}

INSTANTIATE_TEST_SUITE_P(
    Boxes, NeighbourListVsBruteForce,
    ::testing::Values(Case{90.0, 20.0, false, 1.42, 600},   // the paper's width, walled
                      Case{20.0, 20.0, true, 1.42, 300},    // periodic bulk box
                      Case{4.0, 30.0, false, 1.42, 80},     // 2 cells across: full stencil
                      Case{3.0, 3.0, true, 1.42, 12},       // 2 x 2 periodic cells: full stencil
                      Case{4.5, 4.5, true, 1.42, 20},       // exactly 3 x 3 periodic cells
                      Case{30.0, 5.0, false, 2.5, 200}),    // long range, few rows
    [](const ::testing::TestParamInfo<Case>& info) {
        const Case& c = info.param;
        return std::to_string(static_cast<int>(c.width)) + "x" + std::to_string(static_cast<int>(c.height)) +
               (c.periodic_y ? "_periodic_" : "_walled_") + std::to_string(c.n);
    });

// The force sums follow the list's canonical order, which the set of contacts alone decides: the
// trajectory is the same, bit for bit, whatever the skin and however often the list is rebuilt
// (a paper scene, and a bulk periodic box), in the engine's spatial order (renumbered at every
// cycle boundary by cells that do not depend on the skin either) and in the user's order.
TEST(NeighbourListOrder, TrajectoryDoesNotDependOnTheSkin) {
    sawflow::core::Scene paper;
    paper.grains.layers = 4;
    paper.drive.frequency = 0.5;
    sawflow::core::Scene bulk = sawflow::test::bulk_box(12.0, 12.0, 10, 8);
    bulk.grains.initial_speed = 1.0;
    sawflow::core::Scene paper_user = paper, bulk_user = bulk;
    paper_user.soft.spatial_order_grains = bulk_user.soft.spatial_order_grains = 1 << 30;
    for (sawflow::core::Scene s : {paper, bulk, paper_user, bulk_user}) {
        s.soft.skin = 0.2;
        sawflow::soft::SoftEngine thin(s);
        s.soft.skin = 0.7;
        sawflow::soft::SoftEngine thick(s);
        thin.advance_cycles(3);
        thick.advance_cycles(3);
        ASSERT_GT(thin.neighbour_rebuilds(), thick.neighbour_rebuilds() + 10);   // the schedules differ
        EXPECT_EQ(thin.x(), thick.x());
        EXPECT_EQ(thin.y(), thick.y());
        EXPECT_EQ(thin.vx(), thick.vx());
        EXPECT_EQ(thin.vy(), thick.vy());
        EXPECT_EQ(thin.omega(), thick.omega());
        EXPECT_EQ(thin.energy().potential_elastic, thick.energy().potential_elastic);
        EXPECT_EQ(thin.energy().dissipated, thick.energy().dissipated);
    }
}

}  // namespace
