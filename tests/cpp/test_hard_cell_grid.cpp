// The hard engine's cell grid (hard/cell_grid.hpp), base candidate lists
// (hard/base_candidates.hpp) and overlap check (hard/overlap_check.hpp) on their own, against
// hand-computed layouts: cell sizes and indices, the slot order that decides ties, capacities
// from Oler's bound, the base lists against brute force, and named overlaps.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "core/base_geometry.hpp"
#include "core/scene.hpp"
#include "hard/base_candidates.hpp"
#include "hard/cell_grid.hpp"
#include "hard/overlap_check.hpp"

namespace {

using sawflow::hard::BaseCandidates;
using sawflow::hard::BaseItem;
using sawflow::hard::CellGrid;

std::vector<std::uint32_t> slots(const CellGrid& g, std::size_t c) {
    const std::uint32_t* b = g.block(c);
    return std::vector<std::uint32_t>(b, b + g.count(c));
}

TEST(HardCellGrid, CellsAtLeastOneDiameterAndIndicesClamped) {
    // Open in y: 10 / 1 columns, (8 - (-2)) / 1 rows from y0 = -2.
    const CellGrid g(10.0, 8.0, false, -2.0, 1.0);
    EXPECT_EQ(g.nx(), 10);
    EXPECT_EQ(g.ny(), 10);
    EXPECT_DOUBLE_EQ(g.cell_width(), 1.0);
    EXPECT_DOUBLE_EQ(g.cell_height(), 1.0);
    EXPECT_EQ(g.total(), 100u);
    EXPECT_EQ(g.index(0.5, -1.5), 0u);
    EXPECT_EQ(g.index(9.5, 7.5), 99u);
    EXPECT_EQ(g.index(3.2, 0.1), 2u * 10u + 3u);
    EXPECT_EQ(g.index(-1e-12, -50.0), 0u);   // below the open bottom row, a rounding left of x = 0
    EXPECT_EQ(g.index(10.0, 1e3), 99u);      // above the open top row
    // Periodic in y: y0 = 0 whatever is passed, at least 3 rows and columns.
    const CellGrid p(2.5, 2.5, true, -7.0, 1.0);
    EXPECT_EQ(p.nx(), 3);
    EXPECT_EQ(p.ny(), 3);
    EXPECT_DOUBLE_EQ(p.y0(), 0.0);
    EXPECT_DOUBLE_EQ(p.cell_height(), 2.5 / 3);
    // rows_below: at least one row; a row counts if its bottom is below y (within 1e-9).
    EXPECT_EQ(g.rows_below(-5.0), 1);
    EXPECT_EQ(g.rows_below(0.0), 3);   // rows starting at -2, -1 and 0 (the last within 1e-9)
    EXPECT_EQ(g.rows_below(0.5), 3);
    EXPECT_EQ(g.rows_below(1e3), 10);
}

TEST(HardCellGrid, SlotsNewestFirstAndRemovalKeepsOrder) {
    CellGrid g(6.0, 6.0, true, 0.0, 2.0);
    g.size_for(100, 1.0);
    // A 2 x 2 cell of unit disks holds at most 9 (Oler: exact for a square of side 2).
    EXPECT_EQ(g.capacity(), 9u);
    EXPECT_EQ(g.chunks(), 3u);
    EXPECT_EQ(g.candidate_words(), 8u * 9u + 12u + 3u);   // and the padding copies
    for (std::uint32_t i : {4u, 7u, 1u}) EXPECT_TRUE(g.insert(i, 5));
    EXPECT_EQ(slots(g, 5), (std::vector<std::uint32_t>{1, 7, 4}));
    g.remove(7, 5);
    EXPECT_EQ(slots(g, 5), (std::vector<std::uint32_t>{1, 4}));
    std::vector<std::uint32_t> copied(g.chunks() * CellGrid::kChunk, 99);
    g.copy_slots(copied.data(), g.block(5));
    EXPECT_EQ(copied[0], 1u);
    EXPECT_EQ(copied[1], 4u);
    EXPECT_TRUE(slots(g, 4).empty());
    // Full: refused, unchanged.
    for (std::uint32_t i = 10; g.count(5) < g.capacity(); ++i) ASSERT_TRUE(g.insert(i, 5));
    EXPECT_FALSE(g.insert(50, 5));
    EXPECT_EQ(g.count(5), g.capacity());
    // Never more than the grains there are.
    g.size_for(2, 1.0);
    EXPECT_EQ(g.capacity(), 2u);
    EXPECT_EQ(g.count(5), 0u);
}

// Blocks of one chunk (capacity 4: unit cells of unit disks, the monodisperse gas's) are shifted
// whole in a register: random inserts and removals against a list kept by hand, the slot order
// (newest first, removal keeping the others' order) and slot_of, the neighbours' blocks untouched.
TEST(HardCellGrid, OneChunkBlocksMatchAListKeptByHand) {
    CellGrid g(5.0, 5.0, true, 0.0, 1.0);
    g.size_for(100, 1.0);
    ASSERT_EQ(g.capacity(), 4u);
    ASSERT_EQ(g.chunks(), 1u);
    std::vector<std::vector<std::uint32_t>> model(g.total());
    std::uint32_t next = 0, seed = 12345;
    const auto draw = [&seed](std::uint32_t n) {
        seed = seed * 1664525u + 1013904223u;
        return (seed >> 8) % n;
    };
    for (int step = 0; step < 20000; ++step) {
        const std::size_t c = draw(static_cast<std::uint32_t>(g.total()));
        auto& m = model[c];
        if (m.size() < 4 && (m.empty() || draw(2) == 0)) {
            ASSERT_TRUE(g.insert(next, c));
            m.insert(m.begin(), next++);
        } else if (!m.empty()) {
            const std::uint32_t i = m[draw(static_cast<std::uint32_t>(m.size()))];
            g.remove(i, c);
            m.erase(std::find(m.begin(), m.end(), i));
        } else {
            continue;
        }
        ASSERT_EQ(slots(g, c), m) << "step " << step;
        for (std::uint32_t k = 0; k < m.size(); ++k) ASSERT_EQ(g.slot_of(g.block(c), m[k]), k);
        if (step % 1000 == 0)
            for (std::size_t q = 0; q < g.total(); ++q) ASSERT_EQ(slots(g, q), model[q]) << "cell " << q;
    }
    // A full block refuses a fifth grain and stays as it was.
    while (model[0].size() < 4) {
        ASSERT_TRUE(g.insert(next, 0));
        model[0].insert(model[0].begin(), next++);
    }
    EXPECT_FALSE(g.insert(next, 0));
    EXPECT_EQ(slots(g, 0), model[0]);
    EXPECT_EQ(slots(g, 1), model[1]);
}

// Every base element within a contact distance of a column's x range, through the periodic
// images, is in that column's list, and nothing farther (brute force over all elements).
TEST(HardBaseCandidates, ColumnListsMatchBruteForce) {
    for (const char* surface : {"disks", "segments"}) {
        sawflow::core::Base b;
        b.teeth = 3;
        b.surface = surface;
        const double width = 9.0, d_max = 1.0;
        const auto geometry = sawflow::core::build_base_geometry(b, width);
        const CellGrid grid(width, 20.0, false, -2.0, d_max);
        const bool segments = std::string(surface) == "segments";
        const BaseCandidates base(geometry, segments, grid, width, d_max, 1.0);
        EXPECT_DOUBLE_EQ(base.point_radius(), segments ? 0.0 : 0.5 * b.disk_diameter);
        // Reach: amplitude + tooth height + disk radius + grain radius above y0 = -2.
        const double reach = 1.0 + geometry.max_height + 0.5 * geometry.disk_diameter + 0.5;
        EXPECT_EQ(base.rows(), grid.rows_below(reach));
        EXPECT_GT(base.rows(), 1);
        const double r = 0.5 * d_max + base.point_radius();
        std::vector<bool> seen(geometry.disk_x.size() + geometry.vertex_x.size(), false);
        for (int c = 0; c < grid.nx(); ++c) {
            const auto col = static_cast<std::size_t>(c);
            const double lo = c * grid.cell_width() - r, hi = (c + 1) * grid.cell_width() + r;
            // Points: each listed one lies in range, with its flat copies; for disks, exactly the
            // disk images in range are listed.
            const auto& list = base.column_points(col);
            for (std::size_t q = 0; q < list.size(); ++q) {
                const BaseItem& it = list[q];
                const double px = base.point_x(it.index) + it.shift;
                EXPECT_GE(px, lo - 1e-9);
                EXPECT_LE(px, hi + 1e-9);
                EXPECT_EQ(base.column_px(col)[q], px);
                EXPECT_EQ(base.column_py(col)[q], base.point_y(it.index));
                seen[it.index] = true;
            }
            if (!segments) {
                std::size_t want = 0;
                for (double dx : geometry.disk_x)
                    for (double shift : {-width, 0.0, width})
                        want += (dx + shift >= lo && dx + shift <= hi + 2e-9) ? 1 : 0;
                EXPECT_EQ(list.size(), want) << "column " << c;
                EXPECT_TRUE(base.column_segments(col).empty());
            } else {
                // Every segment image overlapping [lo, hi] is listed.
                std::size_t want = 0;
                for (std::size_t k = 0; k + 1 < geometry.vertex_x.size(); ++k)
                    for (double shift : {-width, 0.0, width})
                        want += (geometry.vertex_x[k + 1] + shift >= lo && geometry.vertex_x[k] + shift <= hi + 2e-9) ? 1 : 0;
                EXPECT_EQ(base.column_segments(col).size(), want) << "column " << c;
            }
        }
        // Every point is near some column; the polyline's points are its 3 convex corners (the
        // tooth tips, at the tooth height).
        std::size_t distinct = 0;
        for (const bool hit : seen) distinct += hit ? 1 : 0;
        EXPECT_EQ(distinct, segments ? 3u : geometry.disk_x.size());
        if (segments)
            for (std::size_t k = 0; k < 3; ++k) EXPECT_NEAR(base.point_y(k), b.height, 1e-12);
    }
    // No base: empty lists and no rows.
    const CellGrid grid(9.0, 20.0, false, 0.0, 1.0);
    const BaseCandidates none(sawflow::core::BaseGeometry{}, false, grid, 9.0, 1.0, 1.0);
    EXPECT_EQ(none.rows(), 0);
    EXPECT_TRUE(none.column_points(0).empty());
}

TEST(HardOverlapCheck, FindsAndNamesTheWorstOverlap) {
    const CellGrid grid(10.0, 10.0, true, 0.0, 1.0);
    // Grains 0 and 1 overlap by 0.2 across the periodic x boundary; grain 2 stands apart; grain
    // 1 moves so that at t = 1 it is 0.05 farther from 0.
    const std::vector<double> x{0.2, 9.4, 5.0}, y{5.0, 5.0, 5.0}, vx{0.0, -0.05, 0.0}, vy{0.0, 0.0, 0.0};
    const std::vector<double> tl{0.0, 0.0, 0.0}, radius{0.5, 0.5, 0.5};
    const sawflow::hard::GrainFlights grains{x, y, vx, vy, tl, radius, 0.0};
    const sawflow::hard::OverlapBounds bounds{10.0, 10.0, true, false, false, nullptr, false, 0.0};
    std::string where;
    EXPECT_NEAR(sawflow::hard::max_overlap(grains, 0.0, bounds, grid, &where), 0.2, 1e-12);
    EXPECT_EQ(where, "grains 0 and 1");
    EXPECT_NEAR(sawflow::hard::max_overlap(grains, 1.0, bounds, grid, nullptr), 0.15, 1e-12);
    // A closed box: the top wall at y = 10 and the floor at y = 0.
    const std::vector<double> y2{9.7, 5.0, 0.45};
    const std::vector<double> far_x{0.5, 3.0, 6.0};
    const sawflow::hard::GrainFlights walls{far_x, y2, vy, vy, tl, radius, 0.0};
    const CellGrid open(10.0, 10.0, false, 0.0, 1.0);
    const sawflow::hard::OverlapBounds box{10.0, 10.0, false, true, true, nullptr, false, 0.0};
    EXPECT_NEAR(sawflow::hard::max_overlap(walls, 0.0, box, open, &where), 0.2, 1e-12);
    EXPECT_EQ(where, "grain 0 and the top wall");
}

}  // namespace
