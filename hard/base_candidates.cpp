#include "hard/base_candidates.hpp"

#include <cmath>

namespace sawflow::hard {

BaseCandidates::BaseCandidates(const core::BaseGeometry& geometry, bool segments, const CellGrid& grid,
                               double width, double d_max, double amplitude) {
    const auto nx = static_cast<std::size_t>(grid.nx());
    column_points_.assign(nx, {});
    column_segments_.assign(nx, {});
    column_px_.assign(nx, {});
    column_py_.assign(nx, {});
    if (geometry.empty()) return;
    rows_ = grid.rows_below(amplitude + geometry.max_height + 0.5 * geometry.disk_diameter + d_max / 2.0);
    const std::size_t nv = geometry.vertex_x.size();
    if (segments) {
        point_radius_ = 0.0;
        for (std::size_t k = 0; k + 1 < nv; ++k) {
            BaseSegment sg{geometry.vertex_x[k], geometry.vertex_y[k], geometry.vertex_x[k + 1], geometry.vertex_y[k + 1],
                           0.0, 0.0};
            const double dx = sg.bx - sg.ax, dy = sg.by - sg.ay, len = std::hypot(dx, dy);
            sg.nx = -dy / len;   // z x (d / len): the left normal, which points up for ax < bx
            sg.ny = dx / len;
            segments_.push_back(sg);
        }
        // Convex corners (tooth tips) only: a grain reaches a concave corner or a straight joint
        // through the segments beside it first.  The polyline is periodic: the first and the
        // last vertex are the same point.
        const std::size_t ns = segments_.size();
        for (std::size_t k = 0; k < ns; ++k) {
            const BaseSegment& in = segments_[(k + ns - 1) % ns];
            const BaseSegment& out = segments_[k];
            const double cross = (in.bx - in.ax) * (out.by - out.ay) - (in.by - in.ay) * (out.bx - out.ax);
            if (cross < 0.0) {
                point_x_.push_back(geometry.vertex_x[k]);
                point_y_.push_back(geometry.vertex_y[k]);
            }
        }
    } else {
        point_radius_ = 0.5 * geometry.disk_diameter;
        point_x_ = geometry.disk_x;
        point_y_ = geometry.disk_y;
    }
    // A grain stays inside its cell over a base search, so its column sees the elements within
    // a contact distance of the column's x range, through the periodic images.
    const double reach = 0.5 * d_max + point_radius_ + 1e-9;
    const double cw = grid.cell_width();
    const double shifts[3] = {-width, 0.0, width};
    for (int c = 0; c < grid.nx(); ++c) {
        const double lo = c * cw - reach, hi = (c + 1) * cw + reach;
        const auto col = static_cast<std::size_t>(c);
        auto& pts = column_points_[col];
        auto& segs = column_segments_[col];
        for (double shift : shifts) {
            for (std::size_t k = 0; k < point_x_.size(); ++k) {
                const double px = point_x_[k] + shift;
                if (px >= lo && px <= hi) {
                    pts.push_back({static_cast<std::uint32_t>(k), shift});
                    column_px_[col].push_back(px);
                    column_py_[col].push_back(point_y_[k]);
                }
            }
            for (std::size_t k = 0; k < segments_.size(); ++k) {
                const double a = segments_[k].ax + shift, b = segments_[k].bx + shift;
                if (b >= lo && a <= hi) segs.push_back({static_cast<std::uint32_t>(k), shift});
            }
        }
    }
}

}  // namespace sawflow::hard
