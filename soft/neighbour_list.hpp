// Verlet neighbour list with a skin, built from a cell list (Allen & Tildesley, "Computer
// Simulation of Liquids", 2nd ed., sec. 5.3): O(N) build and O(N) pair loop.
// The list holds each pair once (j > i) within list_range = contact range + skin.  It stays
// valid while no two grains have closed in by more than the skin, which the engine guarantees
// by rebuilding once the summed largest displacement since the last build exceeds skin / 2.
// x is periodic over width; y is periodic over height when periodic_y, otherwise the cell grid
// spans the grains' current extent in y.
#pragma once

#include <cstdint>
#include <vector>

namespace sawflow::soft {

class NeighbourList {
public:
    NeighbourList(double width, double height, bool periodic_y, double list_range);

    void build(const std::vector<double>& x, const std::vector<double>& y);

    // Pairs of grain i are partners[start[i]] .. partners[start[i+1]-1].
    const std::vector<std::int32_t>& start() const { return start_; }
    const std::vector<std::int32_t>& partners() const { return partners_; }
    std::int64_t builds() const { return builds_; }
    double list_range() const { return range_; }

private:
    double width_, height_, range_;
    bool periodic_y_;
    std::vector<std::int32_t> start_, partners_;
    std::vector<std::int32_t> cell_start_, cell_grains_, grain_cell_, stencil_start_, stencil_;
    std::int64_t builds_ = 0;
};

}  // namespace sawflow::soft
