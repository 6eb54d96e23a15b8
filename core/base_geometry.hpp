// The base profile in the base's own frame (valleys at y = 0, periodic in x over the box width),
// and the disks that cover it.
//
// sawtooth: s teeth over the width L; each tooth of width w = L/s rises gently from (x0, 0) to
// (x0 + a w, H) and drops back to (x0 + w, 0), a = asymmetry (0.99 in the paper: the 99:1 ratio).
// Grains that climb the gentle faces move in +x.  flat: the line y = 0.  none: no base.
// Disk centres lie on the polyline, one at every vertex and evenly spaced along each segment
// with a spacing len / ceil(len / disk_spacing) <= disk_spacing (paper: diameter 0.33, centres
// 0.165 apart), so the covering is exactly periodic and every corner is covered.
// surface = "segments" (the exact polyline): the vertices are filled but the disk list is left
// empty and disk_diameter = 0, so an engine cannot simulate the disk base by mistake.
// Throws std::invalid_argument for an invalid Base (Base::validate) or a width that is not > 0.
#pragma once

#include <vector>

#include "core/scene.hpp"

namespace sawflow::core {

struct BaseGeometry {
    std::vector<double> vertex_x, vertex_y;   // the polyline over one period, first vertex at x = 0
                                              // and last at x = width (same height: periodic)
    std::vector<double> disk_x, disk_y;       // disk centres, x in [0, width)
    double disk_diameter = 0.0;
    double max_height = 0.0;                  // highest disk centre (tooth tip)
    bool empty() const { return disk_x.empty() && vertex_x.empty(); }
};

BaseGeometry build_base_geometry(const Base& base, double width);

// Height of the polyline at x (base frame); x is wrapped into [0, width).  0 for an empty
// geometry (base.kind = "none": the reference level y = 0).
double profile_height(const BaseGeometry& g, double width, double x);

}  // namespace sawflow::core
