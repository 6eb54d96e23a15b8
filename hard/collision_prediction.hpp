// Collision prediction for the event-driven engine, as pure functions (shared/DESIGN.md,
// convention 6): each takes the state of one grain (and its partner) at a common time and
// returns the delay s >= 0 until the event, or kNever.  They know nothing of cells, queues or
// periodic images: the caller passes the nearest image of the partner and adds s to the time.
//
// Grains fly on parabolas: at delay s a grain that was at (x, y) with velocity (vx, vy) is at
// (x + vx s, y + vy s - g s^2 / 2).  The base moves rigidly as y_b(t) = A sin(omega t)
// (core::DriveMotion); a base point fixed at (px, py) in the base frame is at (px, py + y_b(t))
// in the lab frame.  Grain-base times are roots of transcendental functions; they are found
// by safe stepping from a lower bound on the second derivative over a window ahead within the
// search horizon (no root can lie closer than the first root of the quadratic lower bound, and
// the step never leaves the window), then polished with GSL's Brent solver on the bracket, so
// the earliest root is never missed; the returned delay is the lower end of the final bracket,
// where the pair is still apart (never inside an overlap).
//
// Details of the grain-base searches (hard/collision_prediction.cpp):
// - The final bracket is narrower than 1e-15 + 1e-13 s in delay.
// - A dip of the contact function below zero shallower than its rounding level (about 8 machine
//   epsilons times sigma^2 plus sigma times the magnitudes of the terms of the relative
//   position) is a graze, not a collision: that is what makes an exact graze no collision, and
//   what keeps the stepping from converging on a double root forever.
// - horizon must be finite and >= 0, and the state finite (std::invalid_argument otherwise).
//   The searches take at most 10^4 safe steps and throw std::runtime_error beyond (only absurd
//   horizons, thousands of times the motion's time scales, come near it); never a hang.
// - The base phase at t0 + s is taken by angle addition from sin, cos of omega t0, so the
//   delays resolve s far below ulp(t0).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#endif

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
// an approaching pair that already overlaps (c <= 0, rounding after a collision), unless its
// approach is tangential to rounding, b^2 <= 1e-24 |dv|^2 sigma^2, or slower than rounding,
// -b <= 1e-18 sigma (a graze: kNever).
// Defined inline here: the engine calls it for every grain of a 3 x 3 block of cells in every
// prediction, and a call per pair was 12 % of the gas benchmark.
namespace detail {
// cond ? a : b on the bit patterns, which the compiler keeps free of branches (it turns a
// floating-point ?: into a branch, and even skips the work of the discarded operand).
inline double select(bool cond, double a, double b) {
    std::uint64_t ua, ub;
    std::memcpy(&ua, &a, sizeof ua);
    std::memcpy(&ub, &b, sizeof ub);
    const std::uint64_t mask = std::uint64_t{0} - static_cast<std::uint64_t>(cond);
    const std::uint64_t r = (ua & mask) | (ub & ~mask);
    double out;
    std::memcpy(&out, &r, sizeof out);
    return out;
}
}  // namespace detail

// Written without branches: whether a pair approaches, and whether it meets, is a coin toss in a
// gas, and the mispredicted branches cost more than the square root and the division done for
// every pair.  For b < 0 the denominator is positive, so c <= 0 gives 0, as above.
inline double disk_disk_time(double dx, double dy, double dvx, double dvy, double sigma) {
    const double b = dx * dvx + dy * dvy;
    const double a = dvx * dvx + dvy * dvy;
    const double c = dx * dx + dy * dy - sigma * sigma;
    const double disc = b * b - a * c;
    const double s = detail::select(c > 0.0, c, 0.0) / (-b + std::sqrt(detail::select(disc < 0.0, 0.0, disc)));
    // A pair in contact whose approach is tangential to rounding (|b| <= 1e-12 |dv| sigma), or
    // slower than rounding (-b / sigma <= 1e-18, two grains moving together), grazes: the
    // collision rule, which finds g_n from the normalised normal, may see it separating (or
    // change nothing), and a delay of 0 would then come back for ever.
    const bool graze = (c <= 0.0) & ((b * b <= 1e-24 * a * sigma * sigma) | (b >= -1e-18 * sigma));
    return detail::select((b >= 0.0) | (disc < 0.0) | graze, kNever, s);   // | : no short-circuit branch
}

// disk_disk_time for two pairs at once, one per lane of an SSE2 register (every x86-64 CPU has
// SSE2): the same operations in the same order, each lane an IEEE operation as the scalar one
// is (no FMA in either), so each lane's result is disk_disk_time's bit for bit
// (test_hard_prediction checks it).  The engine's pair scan runs two candidates per pass: the
// scan was most of a prediction, and a prediction most of an event (bench_hard --gas).  Built
// without SSE2, kPairLanes is 1 and the engine calls disk_disk_time alone.
#if defined(__SSE2__)
inline constexpr int kPairLanes = 2;
namespace detail {
// cond ? a : b lane by lane, cond a comparison's all-ones / all-zeros mask.
inline __m128d select2(__m128d cond, __m128d a, __m128d b) { return _mm_or_pd(_mm_and_pd(cond, a), _mm_andnot_pd(cond, b)); }
}  // namespace detail

inline __m128d disk_disk_time2(__m128d dx, __m128d dy, __m128d dvx, __m128d dvy, __m128d sigma) {
    const __m128d zero = _mm_setzero_pd();
    const __m128d b = _mm_add_pd(_mm_mul_pd(dx, dvx), _mm_mul_pd(dy, dvy));
    const __m128d a = _mm_add_pd(_mm_mul_pd(dvx, dvx), _mm_mul_pd(dvy, dvy));
    const __m128d c = _mm_sub_pd(_mm_add_pd(_mm_mul_pd(dx, dx), _mm_mul_pd(dy, dy)), _mm_mul_pd(sigma, sigma));
    const __m128d bb = _mm_mul_pd(b, b);
    const __m128d disc = _mm_sub_pd(bb, _mm_mul_pd(a, c));
    // Fewer operations than the scalar code's, the same results bit for bit: maxpd(x, y) is
    // x > y ? x : y, so max(0, disc) is disc < 0 ? 0 : disc (a NaN or -0 disc passes, as there)
    // and max(c, 0) is c > 0 ? c : 0 (a NaN or -0 c gives +0, as there); and -b + root is
    // root - b, one IEEE operation either way.
    const __m128d root = _mm_sqrt_pd(_mm_max_pd(zero, disc));
    const __m128d s = _mm_div_pd(_mm_max_pd(c, zero), _mm_sub_pd(root, b));
    const __m128d tangential =
        _mm_cmple_pd(bb, _mm_mul_pd(_mm_mul_pd(_mm_mul_pd(_mm_set1_pd(1e-24), a), sigma), sigma));
    const __m128d slow = _mm_cmpge_pd(b, _mm_mul_pd(_mm_set1_pd(-1e-18), sigma));
    const __m128d graze = _mm_and_pd(_mm_cmple_pd(c, zero), _mm_or_pd(tangential, slow));
    const __m128d never = _mm_or_pd(_mm_or_pd(_mm_cmpge_pd(b, zero), _mm_cmplt_pd(disc, zero)), graze);
    return detail::select2(never, _mm_set1_pd(kNever), s);
}
#else
inline constexpr int kPairLanes = 1;
#endif

// disk_disk_time2 in four lanes of an AVX2 register, for the engine's scans on a CPU that has
// AVX2 (chosen at run time: the portable build stays SSE2-only, and this is compiled for AVX2
// alone, without FMA, so nothing is contracted): the same operations in the same order, each
// lane disk_disk_time's result bit for bit (test_hard_prediction, where the CPU has AVX2).
#if defined(__x86_64__) && defined(__GNUC__)
#define SAWFLOW_HARD_AVX2 1
__attribute__((target("avx2"))) inline __m256d disk_disk_time4(__m256d dx, __m256d dy, __m256d dvx, __m256d dvy,
                                                               __m256d sigma) {
    const __m256d zero = _mm256_setzero_pd();
    const __m256d b = _mm256_add_pd(_mm256_mul_pd(dx, dvx), _mm256_mul_pd(dy, dvy));
    const __m256d a = _mm256_add_pd(_mm256_mul_pd(dvx, dvx), _mm256_mul_pd(dvy, dvy));
    const __m256d c = _mm256_sub_pd(_mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy)), _mm256_mul_pd(sigma, sigma));
    const __m256d bb = _mm256_mul_pd(b, b);
    const __m256d disc = _mm256_sub_pd(bb, _mm256_mul_pd(a, c));
    const __m256d root = _mm256_sqrt_pd(_mm256_max_pd(zero, disc));
    const __m256d s = _mm256_div_pd(_mm256_max_pd(c, zero), _mm256_sub_pd(root, b));
    const __m256d tangential = _mm256_cmp_pd(
        bb, _mm256_mul_pd(_mm256_mul_pd(_mm256_mul_pd(_mm256_set1_pd(1e-24), a), sigma), sigma), _CMP_LE_OQ);
    const __m256d slow = _mm256_cmp_pd(b, _mm256_mul_pd(_mm256_set1_pd(-1e-18), sigma), _CMP_GE_OQ);
    const __m256d graze = _mm256_and_pd(_mm256_cmp_pd(c, zero, _CMP_LE_OQ), _mm256_or_pd(tangential, slow));
    const __m256d never =
        _mm256_or_pd(_mm256_or_pd(_mm256_cmp_pd(b, zero, _CMP_GE_OQ), _mm256_cmp_pd(disc, zero, _CMP_LT_OQ)), graze);
    return _mm256_blendv_pd(s, _mm256_set1_pd(kNever), never);
}
#endif

// Grain against a point fixed in the base frame at (px, py): a base disk (sigma = grain radius
// + base-disk radius) or a corner of the polyline (sigma = grain radius).  t0 is the absolute
// time of the state (it sets the base's phase), g >= 0 gravity, and only delays in
// [0, horizon] are searched.  Returns the earliest delay at which the distance reaches sigma
// while decreasing, or kNever.  A pair that starts within rounding of contact (|r| - sigma
// between -1e-9 sigma and 0) counts as in contact: it collides at delay 0 if approaching
// (d|r|^2/ds < 0) and is searched from there if separating, with the contact level taken as
// the starting one less its rounding level (|r|^2 = |r(0)|^2 - about 1e-15 sigma^2: a resting
// grain pushed in by gravity collides after about 1e-7, not at 0).  A deeper start is an
// overlap, a bug upstream: std::logic_error.
double disk_base_point_time(const Flight& grain, double t0, double g, const core::DriveMotion& drive,
                            double px, double py, double sigma, double horizon);

// Grain of radius `radius` against the segment from (ax, ay) to (bx, by) of the base polyline
// (base frame, ax < bx; grains are on the side of the normal with positive y component).
// Returns the earliest delay in [0, horizon] at which the grain's centre is `radius` from the
// segment's line, moving towards it, with the foot of the perpendicular inside the segment
// (contacts at the end points are corners: disk_base_point_time).  Roots with the foot outside
// are passed over and the search goes on.  With d = signed distance of the centre from the line
// minus radius: a start with the foot inside and d in [-1e-9 radius, 0] is in contact (delay 0
// if approaching, else searched from there with d(0) as the contact level, as for points); the
// foot inside and d in (-2 radius, -1e-9 radius) is a disk cutting the segment, an overlap:
// std::logic_error.  d <= -2 radius (the grain wholly behind the line) is legitimate: grains in a
// valley are behind the next cliff's line; such a grain only collides after coming round to the
// front.  The segment must have bx > ax (std::invalid_argument).
double disk_base_segment_time(const Flight& grain, double t0, double g, const core::DriveMotion& drive,
                              double ax, double ay, double bx, double by, double radius,
                              double horizon);

// The base's phase at the time t0 of a prediction, as the grain-base searches take it (sin and
// cos of omega t0, for the angle addition above), computed once when one grain is tested
// against many base elements at one time (the engine tests tens of base disks per prediction;
// sin and cos per call and the searches' first samples were a third of a base prediction).
struct BaseClock {
    double t0, amplitude, omega, sin0, cos0;
};
BaseClock base_clock(const core::DriveMotion& drive, double t0);

// The two searches above with the phase of base_clock(drive, t0): the same contracts and the
// same results, bit for bit.
double disk_base_point_time(const Flight& grain, const BaseClock& clock, double g, double px, double py,
                            double sigma, double horizon);
double disk_base_segment_time(const Flight& grain, const BaseClock& clock, double g, double ax, double ay,
                              double bx, double by, double radius, double horizon);

// Times at which the base reaches a height, for grains resting on it (hard_engine.hpp): the
// earliest t' > t at which y_b(t') = A sin(omega t') crosses `level` upwards (rising) or
// downwards, or kNever if it never does (|level| >= A: a touch at the turning point is no
// crossing).  Solved in closed form, sin(omega t') = level / A at omega t' = asin(level / A)
// (rising) or pi - asin(level / A) (falling) plus whole turns, written as (k + phase / 2 pi)
// periods so that every grain computes the same time for the same crossing, bit for bit.
double base_level_time(const core::DriveMotion& drive, double t, double level, bool rising);

// A grain moving with the base is pressed onto it by the force m (g + y_b''), which changes
// sign where y_b'' = -g; for y_b = A sin(omega t), y_b'' = -omega^2 y_b, so the base holds it
// while y_b < g / omega^2 and pulls away from it as y_b rises through g / omega^2, i.e. at
// sin(omega t') = g / (A omega^2) = 1 / Gamma with the sine increasing (Gamma = A omega^2 / g).
// lift_off_level is that height; lift_off_time the earliest lift-off after t (kNever for
// Gamma <= 1); base_holds whether the base holds a resting grain at t, with a margin of 1e-9 of
// the drive's scale on the safe side of the lift-off, so that a grain released at a lift-off
// (where the two agree to rounding) is never caught again at once.
double lift_off_level(const core::DriveMotion& drive, double g);
double lift_off_time(const core::DriveMotion& drive, double g, double t);
bool base_holds(const core::DriveMotion& drive, double g, double t);

// The first time the grain's centre leaves the cell [xlo, xhi) x [ylo, yhi): the earliest delay
// s > 0 at which x + vx s reaches xlo or xhi, or y + vy s - g s^2/2 reaches ylo or yhi, moving
// outwards.  face: 0 = -x, 1 = +x, 2 = -y, 3 = +y; kNever (face -1) if it never leaves (g = 0 and
// no velocity along an unbounded direction: pass -inf/+inf for a direction without walls).
// A grain on a face (or outside it by rounding) and moving outwards leaves at delay 0 (the
// infimum of the delays at which it is outside); on a face moving inwards it leaves at the later
// crossing (e.g. on the floor of the cell moving up: 2 vy / g).  Under gravity, vy = 0 on the
// lower face is moving outwards.  An apex that only touches the upper face does not leave.
// Faces reached at the same delay: the lowest face number.
struct CellExit {
    double time = kNever;
    int face = -1;
};
// Defined inline below (the engine computes one per prediction), without branches: the signs of
// vx and vy are coin tosses in a gas, and mispredicting them cost more than computing every
// candidate and choosing with selects (detail::select).  Its two square roots and four divisions
// in two-lane SSE2 operations (the same results bit for bit) measured no faster on
// bench_hard --gas (pairwise 1.002 and 1.006 over 10 and 8 alternating rounds: noise).
namespace detail {
// Earliest s >= 0 with y0 + vy s - g s^2 / 2 = y_target moving down (y0 >= y_target, g >= 0):
// the positive root of (g/2) s^2 - vy s - c = 0, c = y0 - y_target >= 0, whose roots have
// product -2c/g <= 0; written without cancellation for each sign of vy.
inline double fall_to(double c, double vy, double g) {
    const double q = std::sqrt(vy * vy + 2.0 * g * c);
    return select(vy < 0.0, 2.0 * c / (q - vy), select(g > 0.0, (vy + q) / g, kNever));
}

// Earliest s >= 0 with y0 + vy s - g s^2 / 2 = y_target moving up (y_target - y0 = c >= 0): the
// smaller root 2c / (vy + sqrt(vy^2 - 2 g c)) of (g/2) s^2 - vy s + c = 0, if the apex reaches
// it with speed to spare (a discriminant of 0 is a touch at the apex: not a crossing).  A
// negative discriminant gives a NaN, discarded by the select.
inline double rise_to(double c, double vy, double g) {
    const double disc = vy * vy - 2.0 * g * c;
    return select((vy > 0.0) & (disc > 0.0), 2.0 * c / (vy + std::sqrt(disc)), kNever);
}

}  // namespace detail

inline CellExit cell_exit_time(const Flight& grain, double g, double xlo, double xhi, double ylo, double yhi) {
    // At most one x face is ahead (by the sign of vx): -vx = |vx| for vx < 0.  A grain outside
    // the cell by rounding counts as on the face (the max with 0).
    const bool left = grain.vx < 0.0;
    const bool x_ahead = (left & std::isfinite(xlo)) | ((grain.vx > 0.0) & std::isfinite(xhi));
    const double x_time = std::max(detail::select(left, grain.x - xlo, xhi - grain.x), 0.0) / std::abs(grain.vx);
    CellExit exit{detail::select(x_ahead, x_time, kNever), x_ahead ? (left ? 0 : 1) : -1};
    // The y faces after the x faces, each taken only if strictly earlier: ties go to the lower face.
    const auto consider = [&exit](bool valid, double time, int face) {
        const bool earlier = valid & (time < exit.time);
        exit.time = detail::select(earlier, time, exit.time);
        exit.face = earlier ? face : exit.face;
    };
    consider(std::isfinite(ylo), detail::fall_to(std::max(grain.y - ylo, 0.0), grain.vy, g), 2);
    consider(std::isfinite(yhi), detail::rise_to(std::max(yhi - grain.y, 0.0), grain.vy, g), 3);
    return exit;
}

// Flat walls at fixed lab heights: the top wall (the grain's top, y + radius, reaches y_wall
// moving up) and the floor of a box without a base (y - radius reaches y_wall moving down).
// Returns the delay or kNever.  A grain already at or past the wall (rounding) counts as at it:
// moving into it, 0 (for the floor, under gravity, vy = 0 is moving into it); moving away from
// the top wall, kNever; moving up from the floor, it comes back at 2 vy / g.  An apex that only
// touches the top wall is no collision.
double top_wall_time(const Flight& grain, double g, double radius, double y_wall);
double floor_time(const Flight& grain, double g, double radius, double y_wall);

}  // namespace sawflow::hard
