// The base elements a grain can touch, listed per column of the cell grid (hard/cell_grid.hpp):
// the base disks (surface = "disks"), or the polyline's segments and its convex corners
// (surface = "segments"), in the base frame, each through the periodic image (-L, 0 or +L) that
// lies near the column.  A grain stays inside its cell over a base search, so a prediction tries
// only its column's list, and only from the rows the base can reach (rows()); the lists are
// built once, from the geometry alone, like DynamO's per-cell lists of fixed "local" objects.
// The point lists are also kept as flat x (with the image's shift) and y arrays per column for
// the engine's pre-filter.  Accessors are inline: they are read in every base prediction.
#pragma once

#include <cstdint>
#include <vector>

#include "core/base_geometry.hpp"
#include "hard/cell_grid.hpp"

namespace sawflow::hard {

// A base element in the base frame, seen from one column of cells through one periodic image.
struct BaseItem {
    std::uint32_t index;
    double shift;   // x offset of the image (-L, 0 or +L)
};

struct BaseSegment {
    double ax, ay, bx, by, nx, ny;   // end points (ax < bx) and the unit normal on the grains' side
};

class BaseCandidates {
public:
    BaseCandidates() = default;
    // The lists for a base geometry (empty for base.kind = "none": no elements, no rows) over the
    // grid's columns, for grains of diameter up to d_max on a base that rises at most `amplitude`
    // above its mean; segments selects the polyline over the disks.
    BaseCandidates(const core::BaseGeometry& geometry, bool segments, const CellGrid& grid, double width,
                   double d_max, double amplitude);

    // Rows, from the bottom, whose bottom lies below the highest point a grain touching the base
    // can have (0 without a base).
    int rows() const { return rows_; }
    // d_b / 2 for base disks, 0 for the polyline's corners.
    double point_radius() const { return point_radius_; }

    // The points (disks or corners) near column c, and their x (image shift included) and y.
    const std::vector<BaseItem>& column_points(std::size_t c) const { return column_points_[c]; }
    const double* column_px(std::size_t c) const { return column_px_[c].data(); }
    const double* column_py(std::size_t c) const { return column_py_[c].data(); }
    // The segments near column c.
    const std::vector<BaseItem>& column_segments(std::size_t c) const { return column_segments_[c]; }

    double point_x(std::size_t k) const { return point_x_[k]; }
    double point_y(std::size_t k) const { return point_y_[k]; }
    const BaseSegment& segment(std::size_t k) const { return segments_[k]; }

private:
    int rows_ = 0;
    double point_radius_ = 0.0;
    std::vector<double> point_x_, point_y_;
    std::vector<BaseSegment> segments_;
    std::vector<std::vector<BaseItem>> column_points_, column_segments_;
    std::vector<std::vector<double>> column_px_, column_py_;
};

}  // namespace sawflow::hard
