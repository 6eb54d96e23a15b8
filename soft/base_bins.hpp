// Base disks binned in the base's own frame (the base moves rigidly, so this is built once).
//
// Coarse bins by x, at least one grain-base contact range wide, fix the order in which a grain
// meets its disks: the disks of its own bin's left neighbour, its own bin, its right neighbour,
// each in geometry order.  (The engine's sums follow that order, so it is kept exactly.)
//
// For the pair search a finer grid of cells covers the band [lowest disk - range, highest disk
// + range) in y and the whole width in x; each coarse bin is split into cells_per_bin columns.
// A cell's grains scan one range of the scan array: the disks of all bins in storage order with
// a copy of the last bin before them and of the first after them, so that the three bins a
// grain scans (periodic wrap included) are always consecutive there.  The range runs from the
// first to the last disk within the contact range of some point of the cell (a disk of a steep
// tooth face is then scanned only by grains beside it, not by every grain above the whole bin);
// the few disks inside the range but out of the cell's reach are out of its grains' reach too,
// so a grain that keeps the disks within its own contact range keeps exactly those a scan of its
// three coarse bins finds, in that order, with the same coordinates.  A range per cell (8 bytes)
// instead of a copied list of candidates (each disk listed in some 67 cells, 16 bytes each) keeps
// a base 100 paper widths wide in 5 MB instead of 95 MB.  Grains outside the band touch no disk.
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

    // The cell grid: cell (column, row) has index column + n_columns * row; column =
    // bin * cells_per_bin + sub-column.
    int cells_per_bin = 0, n_columns = 0, n_rows = 0;
    double cell_width = 0.0, cell_height = 0.0;
    double inv_cell_width = 0.0, inv_cell_height = 0.0;   // 1 / cell_width, 1 / cell_height
    double grid_bottom = 0.0, grid_top = 0.0;   // y band covered by the rows
    // The scan array (see above): scan_x/y[k] are the centre of disk scan_disk[k] (an index into
    // disk_x/y, for reports); cell c scans [cell_range[c].begin, cell_range[c].end).
    struct Range {
        std::int32_t begin, end;
    };
    std::vector<Range> cell_range;
    std::vector<double> scan_x, scan_y;
    std::vector<std::int32_t> scan_disk;

    BaseBins() = default;
    BaseBins(const core::BaseGeometry& g, double width, double contact_range);
    bool empty() const { return disk_x.empty(); }

    // The cell of a grain at (x, yrel) in the base frame, x in [0, width); -1 outside the band
    // (no disk within the contact range there; also for a NaN coordinate).  By multiplications
    // with the reciprocal sizes: divisions here were a chain of two on the way to each near
    // grain's first candidate load.  Rounding can put a grain within an ulp of a cell edge in the
    // neighbouring cell; the cells are widened by far more (base_bins.cpp), and two neighbouring
    // cells list the disks of the coarse bins around them in one order, so the grain keeps the
    // same disks in the same order either way.
    int cell_of(double x, double yrel) const {
        if (!(yrel >= grid_bottom && yrel < grid_top)) return -1;
        int col = static_cast<int>(x * inv_cell_width);
        col = col < 0 ? 0 : (col >= n_columns ? n_columns - 1 : col);
        int row = static_cast<int>((yrel - grid_bottom) * inv_cell_height);
        row = row >= n_rows ? n_rows - 1 : row;
        return col + n_columns * row;
    }
};

}  // namespace sawflow::soft
