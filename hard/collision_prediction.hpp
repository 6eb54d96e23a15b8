// Collision prediction for the event-driven engine, as pure functions (shared/DESIGN.md,
// convention 6): each takes the state of one grain (and its partner) at a common time and
// returns the delay s >= 0 until the event, or kNever.  They know nothing of cells, queues or
// periodic images: the caller passes the nearest image of the partner and adds s to the time.
//
// Grains fly on parabolas: at delay s a grain that was at (x, y) with velocity (vx, vy) is at
// (x + vx s, y + vy s - g s^2 / 2).  The base moves rigidly as y_b(t) = A sin(omega t)
// (core::DriveMotion); a base point fixed at (px, py) in the base frame is at (px, py + y_b(t))
// in the lab frame.  Grain-base times are roots of transcendental functions; they are found
// by safe stepping from a bound on the second derivative over the search horizon (no root can
// lie closer than the first root of the quadratic lower bound), then polished with GSL's Brent
// solver on the bracket, so the earliest root is never missed; the returned delay is the lower
// end of the final bracket, where the pair is still apart (never inside an overlap).
#pragma once

#include <limits>

#include "core/drive.hpp"

namespace sawflow::hard {

inline constexpr double kNever = std::numeric_limits<double>::infinity();

// A grain's ballistic state at the common time t0 of a prediction.
struct Flight {
    double x, y, vx, vy;
};

// Disk-disk: dr = r_i - r_j and dv = v_i - v_j at the same time, contact distance sigma =
// (sigma_i + sigma_j) / 2.  Gravity cancels in the relative motion, so |dr + dv s| = sigma is a
// quadratic a s^2 + 2 b s + c = 0 with a = |dv|^2, b = dr.dv, c = |dr|^2 - sigma^2; its earlier
// root is evaluated in the cancellation-free form s = c / (-b + sqrt(b^2 - a c)).
// Returns kNever unless the pair approaches (b < 0) and the discriminant is >= 0; returns 0 for
// an approaching pair that already overlaps (c <= 0, rounding after a collision).
double disk_disk_time(double dx, double dy, double dvx, double dvy, double sigma);

// Grain against a point fixed in the base frame at (px, py): a base disk (sigma = grain radius
// + base-disk radius) or a corner of the polyline (sigma = grain radius).  t0 is the absolute
// time of the state (it sets the base's phase), g >= 0 gravity, and only delays in
// [0, horizon] are searched.  Returns the earliest delay at which the distance reaches sigma
// while decreasing, or kNever.  A pair that starts within rounding of contact (|r| - sigma
// between -1e-9 sigma and 0) counts as in contact: it collides at delay 0 if approaching and is
// searched from there if separating.
double disk_base_point_time(const Flight& grain, double t0, double g, const core::DriveMotion& drive,
                            double px, double py, double sigma, double horizon);

// Grain of radius `radius` against the segment from (ax, ay) to (bx, by) of the base polyline
// (base frame, ax < bx; grains are on the side of the normal with positive y component).
// Returns the earliest delay in [0, horizon] at which the grain's centre is `radius` from the
// segment's line, moving towards it, with the foot of the perpendicular inside the segment
// (contacts at the end points are corners: disk_base_point_time).  Roots with the foot outside
// are passed over and the search goes on.
double disk_base_segment_time(const Flight& grain, double t0, double g, const core::DriveMotion& drive,
                              double ax, double ay, double bx, double by, double radius,
                              double horizon);

// The first time the grain's centre leaves the cell [xlo, xhi) x [ylo, yhi): the earliest delay
// s > 0 at which x + vx s reaches xlo or xhi, or y + vy s - g s^2/2 reaches ylo or yhi, moving
// outwards.  face: 0 = -x, 1 = +x, 2 = -y, 3 = +y; kNever (face -1) if it never leaves (g = 0 and
// no velocity along an unbounded direction: pass -inf/+inf for a direction without walls).
struct CellExit {
    double time = kNever;
    int face = -1;
};
CellExit cell_exit_time(const Flight& grain, double g, double xlo, double xhi, double ylo, double yhi);

// Flat walls at fixed lab heights: the top wall (the grain's top, y + radius, reaches y_wall
// moving up) and the floor of a box without a base (y - radius reaches y_wall moving down).
// Returns the delay or kNever.  A grain already at or past the wall and moving into it: 0.
double top_wall_time(const Flight& grain, double g, double radius, double y_wall);
double floor_time(const Flight& grain, double g, double radius, double y_wall);

}  // namespace sawflow::hard
