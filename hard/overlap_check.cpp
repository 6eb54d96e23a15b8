#include "hard/overlap_check.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace sawflow::hard {

double max_overlap(const GrainFlights& grains, double t, const OverlapBounds& bounds, const CellGrid& grid,
                   std::string* where) {
    const std::vector<double>& radius = grains.radius;
    const double width = bounds.width, height = bounds.height, g = grains.g;
    const bool periodic_y = bounds.periodic_y;
    const int nx = grid.nx(), ny = grid.ny();
    const std::size_t n = grains.x.size();
    std::vector<double> px(n), py(n);
    for (std::size_t i = 0; i < n; ++i) {
        const double s = t - grains.tl[i];
        px[i] = grains.x[i] + grains.vx[i] * s;
        py[i] = grains.y[i] + (grains.vy[i] - 0.5 * g * s) * s;
    }
    // The worst contact, named only at the end (building names per pair would dominate).
    double worst = 0.0;
    int worst_kind = -1;
    std::size_t worst_a = 0, worst_b = 0;
    auto note = [&](double ov, int kind, std::size_t a, std::size_t b) {
        if (ov > worst) {
            worst = ov;
            worst_kind = kind;
            worst_a = a;
            worst_b = b;
        }
    };
    // Grain pairs through a fresh cell assignment, sorted into one flat array by counting.
    const std::size_t ncell = grid.total();
    std::vector<std::uint32_t> start(ncell + 1, 0), order(n), cell_of(n);
    for (std::size_t i = 0; i < n; ++i) {
        const double xi = px[i] - width * std::floor(px[i] / width);
        const double yi = periodic_y ? py[i] - height * std::floor(py[i] / height) : py[i];
        cell_of[i] = static_cast<std::uint32_t>(grid.index(xi, yi));
        ++start[cell_of[i] + 1];
    }
    for (std::size_t c = 0; c < ncell; ++c) start[c + 1] += start[c];
    {
        std::vector<std::uint32_t> fill(start.begin(), start.end() - 1);
        for (std::size_t i = 0; i < n; ++i) order[fill[cell_of[i]]++] = static_cast<std::uint32_t>(i);
    }
    for (std::size_t i = 0; i < n; ++i) {
        const int cx = static_cast<int>(cell_of[i] % static_cast<std::uint32_t>(nx));
        const int cy = static_cast<int>(cell_of[i] / static_cast<std::uint32_t>(nx));
        for (int oy = -1; oy <= 1; ++oy) {
            int ry = cy + oy;
            if (periodic_y) ry = (ry + ny) % ny;
            else if (ry < 0 || ry >= ny) continue;
            for (int ox = -1; ox <= 1; ++ox) {
                const std::size_t c = static_cast<std::size_t>(ry) * nx + (cx + ox + nx) % nx;
                for (std::uint32_t k = start[c]; k < start[c + 1]; ++k) {
                    const std::size_t j = order[k];
                    if (j <= i) continue;
                    double dx = px[i] - px[j], dy = py[i] - py[j];
                    dx -= width * std::round(dx / width);
                    if (periodic_y) dy -= height * std::round(dy / height);
                    note(radius[i] + radius[j] - std::hypot(dx, dy), 0, i, j);
                }
            }
        }
    }
    if (bounds.base) {
        // Through the column lists: they hold every base element within a contact distance of
        // a column, for grains up to diameter_max.
        const BaseCandidates& base = *bounds.base;
        const double yb = bounds.base_y;
        const double cw = grid.cell_width();
        for (std::size_t i = 0; i < n; ++i) {
            const double xi = px[i] - width * std::floor(px[i] / width);
            const auto c = static_cast<std::size_t>(std::clamp(static_cast<int>(std::floor(xi / cw)), 0, nx - 1));
            for (const BaseItem& it : base.column_points(c)) {
                const double dx = xi - (base.point_x(it.index) + it.shift);
                note(radius[i] + base.point_radius() - std::hypot(dx, py[i] - base.point_y(it.index) - yb), 1, i,
                     it.index);
            }
            for (const BaseItem& it : base.column_segments(c)) {
                const BaseSegment& sg = base.segment(it.index);
                const double dx = xi - (sg.ax + it.shift);
                const double ex = sg.bx - sg.ax, ey = sg.by - sg.ay;
                const double qy = py[i] - yb - sg.ay;
                const double u = std::clamp((dx * ex + qy * ey) / (ex * ex + ey * ey), 0.0, 1.0);
                note(radius[i] - std::hypot(dx - u * ex, qy - u * ey), 2, i, it.index);
            }
        }
    }
    if (bounds.top_wall)
        for (std::size_t i = 0; i < n; ++i)
            note(py[i] + radius[i] - height, 3, i, 0);
    if (bounds.floor_wall)
        for (std::size_t i = 0; i < n; ++i)
            note(radius[i] - py[i], 4, i, 0);
    if (where && worst_kind >= 0) {
        const std::string a = "grain " + std::to_string(worst_a), b = std::to_string(worst_b);
        switch (worst_kind) {
        case 0: *where = "grains " + std::to_string(worst_a) + " and " + b; break;
        case 1: *where = a + " and base " + (bounds.base_segments ? "corner " : "disk ") + b; break;
        case 2: *where = a + " and base segment " + b; break;
        case 3: *where = a + " and the top wall"; break;
        default: *where = a + " and the floor"; break;
        }
    }
    return worst;
}

}  // namespace sawflow::hard
