// Base disks binned by x, in the base's own frame (the base moves rigidly, so this is built
// once).  Bins are at least one grain-base contact range wide, so a grain meets only disks in
// its own bin and the two beside it; a bin's highest disk lets grains well above it skip it.
#pragma once

#include <cstdint>
#include <vector>

#include "core/base_geometry.hpp"

namespace sawflow::soft {

struct BaseBins {
    double width = 0.0;
    double bin_width = 0.0;
    int n_bins = 0;
    std::vector<std::int32_t> start;     // disks of bin b: disk_x/y[start[b] .. start[b+1])
    std::vector<double> disk_x, disk_y;  // sorted by bin
    std::vector<double> bin_top;         // highest disk centre in the bin
    double top = 0.0;                    // highest disk centre overall

    BaseBins() = default;
    BaseBins(const core::BaseGeometry& g, double width, double contact_range);
    bool empty() const { return disk_x.empty(); }
};

}  // namespace sawflow::soft
