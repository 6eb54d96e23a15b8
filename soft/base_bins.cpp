#include "soft/base_bins.hpp"

#include <algorithm>
#include <cmath>

namespace sawflow::soft {

BaseBins::BaseBins(const core::BaseGeometry& g, double width_, double contact_range) : width(width_) {
    if (g.disk_x.empty()) return;
    n_bins = std::max(1, static_cast<int>(std::floor(width / contact_range)));
    bin_width = width / n_bins;
    const std::size_t n = g.disk_x.size();
    std::vector<int> bin(n);
    start.assign(n_bins + 1, 0);
    for (std::size_t k = 0; k < n; ++k) {
        bin[k] = std::clamp(static_cast<int>(g.disk_x[k] / bin_width), 0, n_bins - 1);
        ++start[bin[k] + 1];
    }
    for (int b = 0; b < n_bins; ++b) start[b + 1] += start[b];
    disk_x.resize(n);
    disk_y.resize(n);
    bin_top.assign(n_bins, -1e300);
    std::vector<std::int32_t> fill(start.begin(), start.end() - 1);
    for (std::size_t k = 0; k < n; ++k) {
        const int slot = fill[bin[k]]++;
        disk_x[slot] = g.disk_x[k];
        disk_y[slot] = g.disk_y[k];
        bin_top[bin[k]] = std::max(bin_top[bin[k]], g.disk_y[k]);
    }
    top = *std::max_element(disk_y.begin(), disk_y.end());
}

}  // namespace sawflow::soft
