#include "soft/base_bins.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace sawflow::soft {

namespace {
// Distance from v to the interval [lo, hi] (0 inside).
double gap(double v, double lo, double hi) { return std::max({0.0, lo - v, v - hi}); }
}  // namespace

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
    const double bottom = *std::min_element(disk_y.begin(), disk_y.end());

    // Cells about a quarter of the contact range on a side: small enough that a cell's range
    // holds few disks beyond those a grain in it touches (a few thousand cells over the paper's
    // base, 8 bytes each).
    cells_per_bin = std::max(1, static_cast<int>(std::round(4.0 * bin_width / contact_range)));
    cell_width = bin_width / cells_per_bin;
    n_columns = n_bins * cells_per_bin;
    // The band reaches a little past the contact range, so that a grain the engine's quick test
    // (y against the band moved with the base) puts outside by rounding touches nothing.
    grid_bottom = bottom - 1.000001 * contact_range;
    grid_top = top + 1.000001 * contact_range;
    cell_height = 0.25 * contact_range;
    n_rows = std::max(1, static_cast<int>(std::ceil((grid_top - grid_bottom) / cell_height)));
    inv_cell_width = 1.0 / cell_width;
    inv_cell_height = 1.0 / cell_height;

    // The scan array: the last bin's copy, every bin, the first bin's copy.
    const std::int32_t last_bin_size = start[n_bins] - start[n_bins - 1];
    scan_disk.clear();
    for (std::int32_t d = start[n_bins - 1]; d < start[n_bins]; ++d) scan_disk.push_back(d);
    for (std::int32_t d = 0; d < start[n_bins]; ++d) scan_disk.push_back(d);
    for (std::int32_t d = 0; d < start[1]; ++d) scan_disk.push_back(d);
    scan_x.resize(scan_disk.size());
    scan_y.resize(scan_disk.size());
    for (std::size_t k = 0; k < scan_disk.size(); ++k) {
        scan_x[k] = disk_x[scan_disk[k]];
        scan_y[k] = disk_y[scan_disk[k]];
    }
    // Where bin bb's disks sit in the scan array when reached from bin b by the offset o: the
    // copies serve the wrap (bin 0's left neighbour, the last bin's right one).
    auto scan_position = [&](int b, int o, int bb) -> std::int32_t {
        if (b + o < 0) return 0;
        if (b + o >= n_bins) return last_bin_size + start[n_bins];
        return last_bin_size + start[bb];
    };

    // A cell's rectangle is widened by a hair so that a grain that rounding puts in the cell
    // from just outside it is still covered.
    const double eps = 1e-9 * std::max(width, grid_top - grid_bottom);
    const double range2 = contact_range * contact_range;
    cell_range.assign(static_cast<std::size_t>(n_columns) * n_rows, Range{0, 0});
    for (int row = 0; row < n_rows; ++row) {
        const double ylo = grid_bottom + row * cell_height - eps;
        const double yhi = (row + 1 == n_rows ? grid_top : grid_bottom + (row + 1) * cell_height) + eps;
        for (int col = 0; col < n_columns; ++col) {
            const int b = col / cells_per_bin, sub = col % cells_per_bin;
            const double xlo = b * bin_width + sub * cell_width - eps;
            const double xhi = (sub + 1 == cells_per_bin ? (b + 1) * bin_width : b * bin_width + (sub + 1) * cell_width) + eps;
            // The coarse bins this cell's grains scan, in scan order, each once; the first and the
            // last scan positions of the disks within reach of the cell.
            int bins[3], nb = 0;
            std::int32_t first = -1, last = -1, previous_end = -1;
            for (int o = -1; o <= 1; ++o) {
                const int bb = (b + o + n_bins) % n_bins;
                if (std::find(bins, bins + nb, bb) != bins + nb) continue;
                bins[nb++] = bb;
                const std::int32_t at = scan_position(b, o, bb);
                // The bins follow one another in the scan array (what makes one range enough).
                if (previous_end >= 0 && at != previous_end)
                    throw std::logic_error("BaseBins: a cell's coarse bins are not consecutive in the scan array");
                previous_end = at + (start[bb + 1] - start[bb]);
                for (std::int32_t d = start[bb]; d < start[bb + 1]; ++d) {
                    // Nearest periodic image of the disk to the cell.
                    double gx = gap(disk_x[d], xlo, xhi);
                    gx = std::min({gx, gap(disk_x[d] - width, xlo, xhi), gap(disk_x[d] + width, xlo, xhi)});
                    const double gy = gap(disk_y[d], ylo, yhi);
                    if (gx * gx + gy * gy >= range2) continue;
                    const std::int32_t k = at + (d - start[bb]);
                    if (first < 0) first = k;
                    last = k;
                }
            }
            if (first >= 0) cell_range[col + n_columns * row] = Range{first, last + 1};
        }
    }
}

}  // namespace sawflow::soft
