// The base cells (soft/base_bins.hpp) against brute force: for random grains near a sawtooth and
// a flat base, the disks of a grain's cell range that lie within its contact range are exactly
// the disks within that range found by a scan of every base disk, each once, in the order of
// the coarse bins (left neighbour, own bin, right neighbour) that the force sums follow.
#include <gsl/gsl_rng.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/base_geometry.hpp"
#include "core/contact_laws.hpp"
#include "core/scene.hpp"
#include "soft/base_bins.hpp"

namespace {

using sawflow::soft::BaseBins;

struct Case {
    std::string kind;
    int teeth;
    double width;
};

class BaseBinsVsBruteForce : public ::testing::TestWithParam<Case> {};

TEST_P(BaseBinsVsBruteForce, CellListsFindExactlyTheContactsInScanOrder) {
    const Case cs = GetParam();
    sawflow::core::Base base;
    base.kind = cs.kind;
    base.teeth = cs.teeth;
    const sawflow::core::BaseGeometry g = sawflow::core::build_base_geometry(base, cs.width);
    const double dmin = 0.9, dmax = 1.0;
    const double factor = sawflow::core::WcaLaw::kRangeFactor;
    const double range = factor * 0.5 * (dmax + base.disk_diameter);
    const BaseBins b(g, cs.width, range);
    ASSERT_FALSE(b.empty());

    gsl_rng* rng = gsl_rng_alloc(gsl_rng_mt19937);
    gsl_rng_set(rng, 11);
    int touching = 0;
    for (int trial = 0; trial < 20000; ++trial) {
        // Grains anywhere from inside the base to well above the highest tooth, so that the band's
        // edges and the cell boundaries are all crossed; some exactly on cell and bin edges.
        double x = cs.width * gsl_rng_uniform(rng);
        double yrel = b.grid_bottom - 0.5 + (b.grid_top - b.grid_bottom + 1.0) * gsl_rng_uniform(rng);
        if (trial % 10 == 0) x = std::min(cs.width * (1.0 - 1e-16), b.bin_width * std::floor(x / b.bin_width));
        if (trial % 10 == 1) yrel = b.grid_bottom + b.cell_height * std::floor((yrel - b.grid_bottom) / b.cell_height);
        const double sigma = dmin + (dmax - dmin) * gsl_rng_uniform(rng);
        const double rc = factor * 0.5 * (sigma + base.disk_diameter);
        auto within = [&](double dx_raw, double dy) {
            double dx = dx_raw;
            if (dx > 0.5 * cs.width) dx -= cs.width;
            else if (dx < -0.5 * cs.width) dx += cs.width;
            return dx * dx + dy * dy < rc * rc;
        };

        // Brute force over every disk of the geometry (the bins hold the same disks, by bin).
        std::vector<std::pair<double, double>> expected;
        for (std::size_t d = 0; d < g.disk_x.size(); ++d)
            if (within(x - g.disk_x[d], yrel - g.disk_y[d])) expected.push_back({g.disk_x[d], g.disk_y[d]});

        // The scan order: bins bx - 1, bx, bx + 1 (each once), each in storage order.
        std::vector<int> order;
        {
            const int bx = std::clamp(static_cast<int>(x / b.bin_width), 0, b.n_bins - 1);
            for (int o = -1; o <= 1; ++o) {
                const int bb = (bx + o + b.n_bins) % b.n_bins;
                if (std::find(order.begin(), order.end(), bb) == order.end()) order.push_back(bb);
            }
        }
        std::vector<int> scan;
        for (int bb : order)
            for (int d = b.start[bb]; d < b.start[bb + 1]; ++d)
                if (within(x - b.disk_x[d], yrel - b.disk_y[d])) scan.push_back(d);

        std::vector<int> got;
        const int cell = b.cell_of(x, yrel);
        if (cell >= 0)
            for (int k = b.cell_range[cell].begin; k < b.cell_range[cell].end; ++k) {
                ASSERT_EQ(b.scan_x[k], b.disk_x[b.scan_disk[k]]);
                ASSERT_EQ(b.scan_y[k], b.disk_y[b.scan_disk[k]]);
                if (within(x - b.scan_x[k], yrel - b.scan_y[k])) got.push_back(b.scan_disk[k]);
            }

        ASSERT_EQ(got, scan) << "x = " << x << ", y = " << yrel << " (trial " << trial << ")";
        ASSERT_EQ(got.size(), expected.size()) << "x = " << x << ", y = " << yrel;
        std::vector<std::pair<double, double>> got_xy;
        for (int d : got) got_xy.push_back({b.disk_x[d], b.disk_y[d]});
        std::sort(got_xy.begin(), got_xy.end());
        std::sort(expected.begin(), expected.end());
        ASSERT_EQ(got_xy, expected) << "x = " << x << ", y = " << yrel;
        touching += !got.empty();
    }
    EXPECT_GT(touching, 1000) << "too few grains near the base to test anything";
    gsl_rng_free(rng);
}

INSTANTIATE_TEST_SUITE_P(Bases, BaseBinsVsBruteForce,
                         ::testing::Values(Case{"sawtooth", 20, 90.0},   // the paper's base
                                           Case{"sawtooth", 10, 90.0},
                                           Case{"sawtooth", 3, 7.0},     // 3 coarse bins only
                                           Case{"sawtooth", 2, 2.5},     // 2: a neighbour on both sides
                                           Case{"sawtooth", 1, 1.5},     // 1: its own neighbour
                                           Case{"flat", 1, 90.0}),
                         [](const ::testing::TestParamInfo<Case>& info) {
                             return info.param.kind + std::to_string(info.param.teeth) + "_w" +
                                    std::to_string(static_cast<int>(info.param.width));
                         });

}  // namespace
