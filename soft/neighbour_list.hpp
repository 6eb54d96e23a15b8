// Verlet neighbour list with a skin, built from a cell list (Allen & Tildesley, "Computer
// Simulation of Liquids", 2nd ed., sec. 5.3): O(N) build and O(N) pair loop.
// The list holds each pair once, as (i, j) with j > i, within list_range = contact range + skin,
// in rows of i ascending and each row by j ascending: an order set by the indices alone, so the
// force sums do not depend on the skin or on when the list was built.  It stays
// valid while no two grains have closed in by more than the skin, which the engine guarantees
// by rebuilding once some grain's displacement since the build exceeds skin / 2 both as it is
// and less the mean displacement (SoftEngineImpl::within_skin_of_mean; bench/rebuild_criteria.py
// prices other rules).
// x is periodic over width; y is periodic over height when periodic_y, otherwise the cell grid
// spans the grains' current extent in y.
#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

#include "soft/simd_path.hpp"

namespace sawflow::soft {

// The cell grid of a list build: columns at least `range` wide across the width; rows `range`
// high over the grains' extent [ylo, yhi] in y, or at least `range` high over the periodic
// height.  Shared by NeighbourList and the thread team's build (soft/threaded_forces.cpp).
struct CellGridShape {
    int ncx = 1, ncy = 1;
    double cwx = 1.0, cwy = 1.0, ymin = 0.0;   // cell sizes, and the grid's bottom
    CellGridShape(double width, double height, double range, bool periodic_y, double ylo, double yhi);
    int column_of(double x) const { return std::clamp(static_cast<int>(x / cwx), 0, ncx - 1); }
    int row_of(double y) const { return std::clamp(static_cast<int>((y - ymin) / cwy), 0, ncy - 1); }
    int cell_of(double x, double y) const { return column_of(x) + ncx * row_of(y); }   // row-major
};

// The stencil of each cell of an ncx x ncy grid as runs of consecutive cells: cell c's are
// runs[2 s], runs[2 s + 1] (cells [first, end)) for s in [start[c], start[c + 1]).  With `half`,
// the four "forward" neighbours (+1,0), (-1,+1), (0,+1), (+1,+1), so that each pair of cells is
// visited once (the own cell: its later grains); otherwise, on grids with fewer than 3 cells
// along a periodic direction, where the half stencil would fold onto itself, the 3 x 3 cells
// around c, each once, keeping partners above the grain.  It depends on the grid's shape alone,
// so fit() rebuilds it only when that changes.
struct StencilRuns {
    std::vector<std::int32_t> start, runs;
    int ncx = -1, ncy = -1;
    bool half = true;
    void fit(int ncx, int ncy, bool periodic_y);
};

// A pair search's view of a grid: the grains binned into cells (cell_start, cell_grains: cell
// order; cell_x, cell_y their positions there; for the search by index, grain_cell and
// grain_slot: each grain's cell and place in cell order), the stencil, the box and the range.
struct PairSearchGrid {
    const std::int32_t *cell_start = nullptr, *cell_grains = nullptr, *stencil_start = nullptr, *stencil = nullptr;
    const std::int32_t *grain_cell = nullptr, *grain_slot = nullptr;
    const double *cell_x = nullptr, *cell_y = nullptr;
    double width = 0.0, height = 0.0, rr_max = 0.0;
    bool periodic_y = false, half = true;
    PairSearchGrid(const std::vector<std::int32_t>& cell_start_, const std::vector<std::int32_t>& cell_grains_,
                   const std::vector<double>& cell_x_, const std::vector<double>& cell_y_, const StencilRuns& stencil_,
                   double width_, double height_, double range, bool periodic_y_)
        : cell_start(cell_start_.data()), cell_grains(cell_grains_.data()), stencil_start(stencil_.start.data()),
          stencil(stencil_.runs.data()), cell_x(cell_x_.data()), cell_y(cell_y_.data()), width(width_),
          height(height_), rr_max(range * range), periodic_y(periodic_y_), half(stencil_.half) {}
};

// The pair search of grains [i0, i1): grain i's partners within the range (r^2 < rr_max, to the
// nearest periodic image) are written from out[start[i - i0]] on, in the order of its stencil
// (later grains of its own cell first with `half`), each cell in index order; start[i1 - i0] is
// the total, which is returned.  out needs room for the grains' candidates + 8 entries
// (search_cells_bound over their cells).  The pairs are those of
// either orientation (i, j) that the stencil finds from i's cell.
std::int32_t search_pairs(const PairSearchGrid& g, std::size_t i0, std::size_t i1, SimdPath path, std::int32_t* out,
                          std::int32_t* start);

// The same search over the grains of cells [c0, c1) in cell order, for the thread team (which
// searches the cells of its strip): each grain i's partners j are written as pairs, lo[k] =
// min(i, j) and hi[k] = max(i, j), from k = m on; returns the advanced count.  lo and hi need
// search_cells_bound + 8 entries past m.
std::int32_t search_cells(const PairSearchGrid& g, int c0, int c1, SimdPath path, std::int32_t* lo, std::int32_t* hi,
                          std::int32_t m);
std::size_t search_cells_bound(const PairSearchGrid& g, int c0, int c1);

class NeighbourList {
public:
    NeighbourList(double width, double height, bool periodic_y, double list_range);

    void build(const std::vector<double>& x, const std::vector<double>& y);

    // Pairs of grain i are partners[start[i]] .. partners[start[i+1]-1].
    const std::vector<std::int32_t>& start() const { return start_; }
    const std::vector<std::int32_t>& partners() const { return partners_; }
    // owners()[k] is the grain i whose pair partners()[k] is: the pair loop runs over k alone.
    const std::vector<std::int32_t>& owners() const { return owners_; }
    std::int64_t builds() const { return builds_; }
    // The count carried over from a checkpoint (the list itself is rebuilt from the state).
    void set_builds(std::int64_t n) { builds_ = n; }
    double list_range() const { return range_; }
    // The copy of the pair search that builds the list (soft/simd_path.hpp): the same list either
    // way.  native_simd_path() unless set; a path this build or CPU lacks is refused.
    SimdPath simd_path() const { return simd_path_; }
    void set_simd_path(SimdPath path);

private:
    void canonical_order(std::size_t n, std::size_t m);

    double width_, height_, range_;
    bool periodic_y_;
    std::vector<std::int32_t> start_, partners_, owners_;
    std::vector<std::int32_t> lo_, hi_, by_hi_lo_, by_hi_hi_, count_lo_, count_hi_;   // canonical_order's scratch
    std::vector<std::int32_t> cell_start_, cell_grains_, grain_cell_, grain_slot_;
    StencilRuns stencil_;
    std::vector<double> cell_x_, cell_y_;   // positions in cell order (contiguous in the pair search)
    std::int64_t builds_ = 0;
    SimdPath simd_path_ = native_simd_path();
};

}  // namespace sawflow::soft
