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
    void build_stencil(int ncx, int ncy, bool half);
    template <bool PeriodicY, bool Half>
    void collect_pairs(std::size_t n);
    void canonical_order(std::size_t n, std::size_t m);

    double width_, height_, range_;
    bool periodic_y_;
    std::vector<std::int32_t> start_, partners_, owners_;
    std::vector<std::int32_t> lo_, hi_, by_hi_lo_, by_hi_hi_, count_lo_, count_hi_;   // canonical_order's scratch
    std::vector<std::int32_t> cell_start_, cell_grains_, grain_cell_, grain_slot_;
    // Stencil of cell c: runs stencil_[2 s], stencil_[2 s + 1] (cells [first, end)) for s in
    // [stencil_start_[c], stencil_start_[c + 1]).
    std::vector<std::int32_t> stencil_start_, stencil_;
    std::vector<double> cell_x_, cell_y_;   // positions in cell order (contiguous in the pair search)
    int stencil_ncx_ = -1, stencil_ncy_ = -1;   // grid the stencil was built for (it depends on nothing else)
    std::int64_t builds_ = 0;
    SimdPath simd_path_ = native_simd_path();
};

}  // namespace sawflow::soft
