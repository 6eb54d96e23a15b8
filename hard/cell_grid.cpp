#include "hard/cell_grid.hpp"

namespace sawflow::hard {
namespace {

// The most disks of diameter >= d whose centres lie in a w x h rectangle without overlapping.
// By Oler's inequality, points at mutual distances >= 1 in a convex region of area A and
// perimeter P number at most 2 A / sqrt(3) + P / 2 + 1 (N. Oler, Acta Math. 105, 19 (1961));
// exact for a square of side 1 (4) or 2 (9).  The margins cover centres a rounding outside their
// cell (a crossing lands on the face) and the 1e-9 overlap the engine tolerates.
std::uint32_t max_disks_in_cell(double w, double h, double d) {
    const double a = (w + 1e-6 * d) / (d * (1.0 - 1e-6)), b = (h + 1e-6 * d) / (d * (1.0 - 1e-6));
    return static_cast<std::uint32_t>(std::floor(2.0 * a * b / std::sqrt(3.0) + (a + b) + 1.0));
}

}  // namespace

CellGrid::CellGrid(double width, double height, bool periodic_y, double y0, double d_max) {
    nx_ = std::max(3, static_cast<int>(std::floor(width / d_max)));
    cw_ = width / nx_;
    if (periodic_y) {
        y0_ = 0.0;
        ny_ = std::max(3, static_cast<int>(std::floor(height / d_max)));
        ch_ = height / ny_;
    } else {
        y0_ = y0;
        ny_ = std::max(1, static_cast<int>(std::floor((height - y0_) / d_max)));
        ch_ = (height - y0_) / ny_;
    }
    total_ = static_cast<std::size_t>(nx_) * static_cast<std::size_t>(ny_);
}

int CellGrid::rows_below(double y) const {
    int rows = 0;
    while (rows < ny_ && (rows == 0 || y0_ + rows * ch_ < y + 1e-9)) ++rows;
    return rows;
}

// Every cell lies inside the box (the open bottom row's grains stand on the base or the floor,
// the open top row's under the top wall), so its capacity bounds how many grains it can hold,
// and no more than all of them.
void CellGrid::size_for(std::size_t n, double d_min) {
    const std::uint32_t grains = static_cast<std::uint32_t>(std::max<std::size_t>(n, 1));
    capacity_ = std::min(grains, max_disks_in_cell(cw_, ch_, d_min));
    chunks_ = (capacity_ + kChunk - 1) / kChunk;
    stride_ = static_cast<std::size_t>(capacity_) + 1;
    blocks_.assign(total_ * stride_ + chunks_ * kChunk, 0);
}

}  // namespace sawflow::hard
