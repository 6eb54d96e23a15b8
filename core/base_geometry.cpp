// The sawtooth (or flat) base profile and its covering disks (Levanon & Rapaport 2001: disks of
// diameter 0.33 with centres 0.165 apart along a 99:1 sawtooth; shared/DESIGN.md "The model").
#include "core/base_geometry.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace sawflow::core {
namespace {

// x wrapped into [0, width): fmod-style wrapping can round a tiny negative x up to exactly
// width, which is the periodic image of 0.
double wrap(double x, double width) {
    double w = x - width * std::floor(x / width);
    if (w >= width || w < 0.0) w = 0.0;
    return w;
}

// Disks along the segment (x0, y0) -> (x1, y1): the first exactly on the start vertex, then
// evenly spaced with spacing len / ceil(len / spacing) <= spacing; the end vertex is left to the
// next segment (or, for the last one, is the periodic image of the first vertex).
void cover_segment(double x0, double y0, double x1, double y1, double spacing, double width,
                   BaseGeometry& g) {
    const double len = std::hypot(x1 - x0, y1 - y0);
    const auto n = static_cast<long long>(std::max(1.0, std::ceil(len / spacing)));
    g.disk_x.push_back(wrap(x0, width));
    g.disk_y.push_back(y0);
    for (long long j = 1; j < n; ++j) {
        const double t = static_cast<double>(j) / static_cast<double>(n);
        g.disk_x.push_back(wrap(x0 + t * (x1 - x0), width));
        g.disk_y.push_back(y0 + t * (y1 - y0));
    }
}

}  // namespace

BaseGeometry build_base_geometry(const Base& base, double width) {
    if (!(std::isfinite(width) && width > 0.0))
        throw std::invalid_argument("build_base_geometry: the box width must be a finite number > 0");
    base.validate();
    const BaseKind kind = base_kind(base);
    BaseGeometry g;
    if (kind == BaseKind::none) return g;

    if (kind == BaseKind::flat) {
        g.vertex_x = {0.0, width};
        g.vertex_y = {0.0, 0.0};
        g.max_height = 0.0;
    } else {  // sawtooth: s teeth, each rising over a w and dropping over (1 - a) w
        const auto s = base.teeth;
        g.vertex_x.reserve(2 * s + 1);
        g.vertex_y.reserve(2 * s + 1);
        for (std::int64_t k = 0; k < s; ++k) {
            // k L / s rather than k w, so the last valley lands on x = L without accumulated error.
            const double x0 = width * static_cast<double>(k) / static_cast<double>(s);
            const double w = width / static_cast<double>(s);
            g.vertex_x.push_back(x0);
            g.vertex_y.push_back(0.0);
            g.vertex_x.push_back(x0 + base.asymmetry * w);
            g.vertex_y.push_back(base.height);
        }
        g.vertex_x.push_back(width);
        g.vertex_y.push_back(0.0);
        g.max_height = base.height;
    }

    // surface = "segments" is the exact polyline: no disks (an engine must not simulate the disk
    // base by mistake), and the surface has no thickness, so disk_diameter is 0.
    if (base_surface(base) == BaseSurface::segments) return g;

    g.disk_diameter = base.disk_diameter;
    for (std::size_t i = 0; i + 1 < g.vertex_x.size(); ++i)
        cover_segment(g.vertex_x[i], g.vertex_y[i], g.vertex_x[i + 1], g.vertex_y[i + 1],
                      base.disk_spacing, width, g);
    return g;
}

double profile_height(const BaseGeometry& g, double width, double x) {
    if (g.vertex_x.empty()) return 0.0;   // no base: the reference level y = 0
    const double xw = wrap(x, width);
    // First vertex strictly to the right of xw; the segment is [it - 1, it].
    auto it = std::upper_bound(g.vertex_x.begin(), g.vertex_x.end(), xw);
    if (it == g.vertex_x.end()) return g.vertex_y.back();
    if (it == g.vertex_x.begin()) return g.vertex_y.front();
    const std::size_t i1 = static_cast<std::size_t>(it - g.vertex_x.begin());
    const std::size_t i0 = i1 - 1;
    const double dx = g.vertex_x[i1] - g.vertex_x[i0];
    if (dx <= 0.0) return std::max(g.vertex_y[i0], g.vertex_y[i1]);
    const double t = (xw - g.vertex_x[i0]) / dx;
    return g.vertex_y[i0] + t * (g.vertex_y[i1] - g.vertex_y[i0]);
}

}  // namespace sawflow::core
