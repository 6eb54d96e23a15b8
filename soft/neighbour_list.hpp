// Verlet neighbour list with a skin, built from a cell list (Allen & Tildesley, "Computer
// Simulation of Liquids", 2nd ed., sec. 5.3): O(N) build and O(N) pair loop.
// The list holds each pair once, as (i, j) with j > i, within list_range = contact range + skin,
// in rows of i ascending and each row by j ascending: an order set by the indices alone, so the
// force sums do not depend on the skin or on when the list was built.  It stays
// valid while no two grains have closed in by more than the skin, which the engine guarantees
// by rebuilding once the summed largest displacement since the last build exceeds skin / 2.
// x is periodic over width; y is periodic over height when periodic_y, otherwise the cell grid
// spans the grains' current extent in y.
#pragma once

#include <cstdint>
#include <vector>

#include "soft/simd_path.hpp"

namespace sawflow::soft {

// The cell grid of a list build and its pair search, shared by NeighbourList and the thread
// team's build (soft/threaded_forces.cpp), so that both find the same pairs in the same way.
// Grains are binned into cells (cell_start, cell_grains: cell order; cell_x, cell_y their
// positions there; grain_cell, grain_slot each grain's cell and place in cell order).  The
// stencil of cell c is the runs stencil[2 s], stencil[2 s + 1] (cells [first, end)) for s in
// [stencil_start[c], stencil_start[c + 1]): with `half`, the four "forward" neighbours, so that
// each pair of cells is visited once (own cell: its later grains); otherwise the 3 x 3 cells
// around c, each once, keeping partners above the grain.
struct PairSearchGrid {
    const std::int32_t *cell_start = nullptr, *cell_grains = nullptr, *stencil_start = nullptr, *stencil = nullptr;
    const std::int32_t *grain_cell = nullptr, *grain_slot = nullptr;
    const double *cell_x = nullptr, *cell_y = nullptr;
    double width = 0.0, height = 0.0, rr_max = 0.0;
    bool periodic_y = false, half = true;
};

// Whether the half stencil applies: at least 3 cells along every periodic direction (smaller
// grids would fold its entries onto each other).
inline bool half_stencil_fits(int ncx, int ncy, bool periodic_y) { return ncx >= 3 && (!periodic_y || ncy >= 3); }

// The stencil runs of an ncx x ncy grid (see PairSearchGrid): it depends on nothing else.
void build_stencil_runs(int ncx, int ncy, bool periodic_y, bool half, std::vector<std::int32_t>& stencil_start,
                        std::vector<std::int32_t>& stencil);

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
    std::vector<std::int32_t> stencil_start_, stencil_;   // PairSearchGrid's
    std::vector<double> cell_x_, cell_y_;   // positions in cell order (contiguous in the pair search)
    int stencil_ncx_ = -1, stencil_ncy_ = -1;   // grid the stencil was built for (it depends on nothing else)
    std::int64_t builds_ = 0;
    SimdPath simd_path_ = native_simd_path();
};

}  // namespace sawflow::soft
