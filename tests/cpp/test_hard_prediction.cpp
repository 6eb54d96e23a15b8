// Collision prediction of the event-driven engine (hard/collision_prediction.hpp), against
// independent references: closed forms for known cases, and brute-force scans in long double
// that share no code with the predictor (direct sin(omega t) instead of angle addition,
// first-order conservative advancement and a fine grid instead of second-order safe steps,
// bisection instead of Brent, a point-to-segment distance by ternary search instead of the foot
// parameter).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <stdexcept>

#include "core/drive.hpp"
#include "core/scene.hpp"
#include "hard/collision_prediction.hpp"

namespace {

using sawflow::core::Drive;
using sawflow::core::DriveMotion;
using sawflow::hard::cell_exit_time;
using sawflow::hard::CellExit;
using sawflow::hard::disk_base_point_time;
using sawflow::hard::disk_base_segment_time;
using sawflow::hard::disk_disk_time;
using sawflow::hard::Flight;
using sawflow::hard::floor_time;
using sawflow::hard::kNever;
using sawflow::hard::top_wall_time;

using Real = long double;
constexpr Real kEpsilon = std::numeric_limits<double>::epsilon();

// Deterministic uniform doubles from the 53 high bits of mt19937_64 (whose output the standard
// fixes), not std::uniform_real_distribution, whose output differs between libraries
// (shared/DESIGN.md, convention 9).
class Uniform {
public:
    explicit Uniform(std::uint64_t seed) : rng_(seed) {}
    double operator()(double lo, double hi) {
        return lo + (hi - lo) * (static_cast<double>(rng_() >> 11) * 0x1.0p-53);
    }
    bool chance(double p) { return (*this)(0.0, 1.0) < p; }

private:
    std::mt19937_64 rng_;
};

DriveMotion make_drive(double amplitude, double frequency) {
    Drive d;
    d.amplitude = amplitude;
    d.frequency = frequency;
    return DriveMotion(d);
}

const DriveMotion kStill = make_drive(0.0, 0.5);
const DriveMotion kPaper = make_drive(1.0, 0.5);   // Levanon & Rapaport 2001: A = 1, f = 0.5

// Bisection of a sign change of fn on [lo, hi] (fn(lo) >= 0 > fn(hi) or the reverse), to the
// resolution of long double.
template <class Fn>
Real bisect(const Fn& fn, Real lo, Real hi) {
    const bool lo_positive = fn(lo) >= 0;
    for (int i = 0; i < 200 && hi - lo > 0; ++i) {
        const Real mid = 0.5L * (lo + hi);
        if (mid <= lo || mid >= hi) break;
        ((fn(mid) >= 0) == lo_positive ? lo : hi) = mid;
    }
    return lo;
}

// ---------------------------------------------------------------------------------------------
// Disk-disk

TEST(HardPredictionDiskDisk, AnalyticCases) {
    EXPECT_DOUBLE_EQ(disk_disk_time(3.0, 0.0, -2.0, 0.0, 1.0), 1.0);     // head-on: gap 2 at speed 2
    EXPECT_DOUBLE_EQ(disk_disk_time(0.0, -4.0, 0.0, 1.5, 1.0), 2.0);     // from below
    EXPECT_EQ(disk_disk_time(3.0, 0.0, 2.0, 0.0, 1.0), kNever);          // receding
    EXPECT_EQ(disk_disk_time(3.0, 0.0, 0.0, 1.0, 1.0), kNever);          // b = 0: tangential
    EXPECT_EQ(disk_disk_time(0.0, 0.0, 0.0, 0.0, 1.0), kNever);          // no relative motion
    EXPECT_EQ(disk_disk_time(-5.0, 1.5, 1.0, 0.0, 1.0), kNever);         // impact parameter 1.5 > 1
    // Impact parameter exactly sigma: a discriminant of 0 is still a (touching) time, as stated.
    EXPECT_DOUBLE_EQ(disk_disk_time(-5.0, 1.0, 1.0, 0.0, 1.0), 5.0);
    // Oblique: dr = (-3, 0.6), dv = (1, 0): contact at x = -sqrt(1 - 0.36) = -0.8, s = 2.2.
    EXPECT_NEAR(disk_disk_time(-3.0, 0.6, 1.0, 0.0, 1.0), 2.2, 1e-15);
    EXPECT_EQ(disk_disk_time(0.99, 0.0, -1.0, 0.0, 1.0), 0.0);           // overlapping, approaching
    EXPECT_EQ(disk_disk_time(0.99, 0.0, 1.0, 0.0, 1.0), kNever);         // overlapping, separating
}

// A gap of 1e-13 at unit speed: the cancellation-free form keeps full relative precision, where
// (-b - sqrt(b^2 - a c)) / a would lose about 3 of its 16 digits.
TEST(HardPredictionDiskDisk, TinyGapKeepsRelativePrecision) {
    const double gap = 1e-13;
    const double s = disk_disk_time(1.0 + gap, 0.0, -1.0, 0.0, 1.0);
    const Real exact = (static_cast<Real>(1.0 + gap) - 1.0L);   // the gap as represented
    EXPECT_NEAR(s, static_cast<double>(exact), 1e-9 * gap);
}

#if defined(__SSE2__)
// The raw bits of a double: the lane tests compare results bit for bit.
std::uint64_t bits_of(double v) {
    std::uint64_t b;
    std::memcpy(&b, &v, sizeof b);
    return b;
}

// One pair (dx, dy, dvx, dvy, sigma) of the lane tests, by kind: random (0, 4), at contact
// within rounding, approaching or grazing (1; tangential or moving together when `tangential`),
// at rest relative to each other (2), or drifting by ~1e-20 (3).
void lane_test_pair(Uniform& u, int kind, bool tangential, double (&p)[5]) {
    const double sigma = u(0.5, 1.0);
    double dx = u(-3.0, 3.0), dy = u(-3.0, 3.0), dvx = u(-2.0, 2.0), dvy = u(-2.0, 2.0);
    switch (kind) {
    case 1: {
        const double a = u(0.0, 2.0 * M_PI), r = sigma * (1.0 + u(-1e-15, 1e-15));
        dx = r * std::cos(a);
        dy = r * std::sin(a);
        if (tangential) {
            dvx = -dy * u(-1.0, 1.0);
            dvy = dx * u(-1.0, 1.0);
        }
        break;
    }
    case 2: dvx = dvy = 0.0; break;
    case 3: dvx = u(-1e-20, 1e-20); dvy = u(-1e-20, 1e-20); break;
    default: break;
    }
    p[0] = dx; p[1] = dy; p[2] = dvx; p[3] = dvy; p[4] = sigma;
}

// How many scalar results of a lane test fell in each branch of disk_disk_time.
struct BranchCounts {
    int finite = 0, never = 0, zero = 0;
    void add(double s) {
        finite += std::isfinite(s) && s > 0.0;
        never += s == kNever;
        zero += s == 0.0;
    }
    void expect_every_branch() const {
        EXPECT_GT(finite, 1000);
        EXPECT_GT(never, 1000);
        EXPECT_GT(zero, 100);
    }
};

// The two-lane version the engine's scans use must give the scalar one's result bit for bit in
// each lane (its trajectories are the scalar code's): random pairs, grazes at contact
// (overlapping by rounding, tangential, moving together), receding and missing pairs.
TEST(HardPredictionDiskDisk, TwoLanesEqualTheScalarBitForBit) {
    Uniform u(0x5eed0002);
    BranchCounts counts;
    for (int k = 0; k < 200000; ++k) {
        double in[2][5];
        for (auto& p : in) lane_test_pair(u, k % 5, k % 10 == 1, p);
        const __m128d s2 = sawflow::hard::disk_disk_time2(
            _mm_set_pd(in[1][0], in[0][0]), _mm_set_pd(in[1][1], in[0][1]), _mm_set_pd(in[1][2], in[0][2]),
            _mm_set_pd(in[1][3], in[0][3]), _mm_set_pd(in[1][4], in[0][4]));
        double lanes[2];
        _mm_storeu_pd(lanes, s2);
        for (int l = 0; l < 2; ++l) {
            const double s = disk_disk_time(in[l][0], in[l][1], in[l][2], in[l][3], in[l][4]);
            ASSERT_EQ(bits_of(lanes[l]), bits_of(s)) << "k = " << k << ", lane " << l << ": " << lanes[l] << " vs " << s;
            counts.add(s);
        }
    }
    counts.expect_every_branch();   // every branch of the function is exercised
}

#if SAWFLOW_HARD_AVX2
// disk_disk_time4 on four pairs (in[l] = dx, dy, dvx, dvy, sigma of lane l), compiled for AVX2.
__attribute__((target("avx2"))) void four_lanes(const double (&in)[4][5], double (&out)[4]) {
    __m256d v[5];
    for (int q = 0; q < 5; ++q) v[q] = _mm256_set_pd(in[3][q], in[2][q], in[1][q], in[0][q]);
    _mm256_storeu_pd(out, sawflow::hard::disk_disk_time4(v[0], v[1], v[2], v[3], v[4]));
}

// The four-lane version the engine's scans use on a CPU with AVX2: each lane the scalar result
// bit for bit, on the same kinds of pairs as the two-lane test.
TEST(HardPredictionDiskDisk, FourLanesEqualTheScalarBitForBit) {
    if (!__builtin_cpu_supports("avx2")) GTEST_SKIP() << "this CPU has no AVX2 (the engine uses SSE2 there)";
    Uniform u(0x5eed0003);
    BranchCounts counts;
    for (int k = 0; k < 100000; ++k) {
        double in[4][5];
        for (int l = 0; l < 4; ++l) lane_test_pair(u, (k + l) % 5, k % 2 == 1, in[l]);
        double lanes[4];
        four_lanes(in, lanes);
        for (int l = 0; l < 4; ++l) {
            const double s = disk_disk_time(in[l][0], in[l][1], in[l][2], in[l][3], in[l][4]);
            ASSERT_EQ(bits_of(lanes[l]), bits_of(s)) << "k = " << k << ", lane " << l << ": " << lanes[l] << " vs " << s;
            counts.add(s);
        }
    }
    counts.expect_every_branch();
}
#endif
#endif

TEST(HardPredictionDiskDisk, BruteForce) {
    Uniform u(0x5eed0001);
    const int n = 100000;
    int hits = 0, grazes = 0;
    for (int i = 0; i < n; ++i) {
        const double sigma = u(0.9, 1.0);
        double dx = u(-5.0, 5.0), dy = u(-5.0, 5.0), dvx = u(-4.0, 4.0), dvy = u(-4.0, 4.0);
        if (i % 4 == 0) {
            // Grazing: impact parameter within 1e-6 of sigma (the miss distance of the line).
            const double speed = u(0.1, 4.0), angle = u(0.0, 2.0 * M_PI);
            const double ex = std::cos(angle), ey = std::sin(angle);
            const double impact = sigma * (1.0 + u(-1e-6, 1e-6)), back = u(1.1, 5.0);
            dx = -back * ex - impact * ey;
            dy = -back * ey + impact * ex;
            dvx = speed * ex;
            dvy = speed * ey;
            ++grazes;
        }
        if (dx * dx + dy * dy <= sigma * sigma) continue;   // overlaps are the engine's bug
        const double s = disk_disk_time(dx, dy, dvx, dvy, sigma);
        // Reference: closest approach of the straight relative path, then bisection on the
        // distance in long double.
        const Real X = dx, Y = dy, VX = dvx, VY = dvy, S = sigma;
        const auto f = [&](Real t) { return (X + VX * t) * (X + VX * t) + (Y + VY * t) * (Y + VY * t) - S * S; };
        const Real a = VX * VX + VY * VY, b = X * VX + Y * VY;
        const Real closest = a > 0 ? -b / a : 0;
        const bool ref_hit = b < 0 && f(closest) < 0;
        // Tolerance from the slope of f at the root (rounding of c of a few 1e-16 sigma^2).
        const Real scale = 1e-13L * (X * X + Y * Y + S * S);
        if (ref_hit) {
            const Real t = bisect(f, 0, closest);
            const Real slope = std::abs(2 * (b + a * t));
            ASSERT_NEAR(s, static_cast<double>(t), 1e-9 * (1.0 + static_cast<double>(t)) +
                                                       static_cast<double>(std::sqrt(scale / a) + scale / slope))
                << "case " << i;
            ++hits;
        } else if (s != kNever) {
            // Only a touch within rounding may be reported where the reference sees none.
            ASSERT_LT(std::abs(f(closest)), scale) << "case " << i << ": s = " << s;
        }
    }
    EXPECT_GT(hits, n / 10);
    EXPECT_GT(grazes, n / 5);
}

// ---------------------------------------------------------------------------------------------
// Grain against a base point

TEST(HardPredictionPoint, StaticBaseClosedForms) {
    // Head-on without gravity: gap 2 at speed 2.
    EXPECT_NEAR(disk_base_point_time({0.0, 3.0, 0.0, -2.0}, 0.0, 0.0, kStill, 0.0, 0.0, 1.0, 5.0), 1.0, 1e-13);
    // Free fall from rest: 3.5 - 5 s^2 / 2 = 1 at s = 1.
    EXPECT_NEAR(disk_base_point_time({0.0, 3.5, 0.0, 0.0}, 0.0, 5.0, kStill, 0.0, 0.0, 1.0, 5.0), 1.0, 1e-13);
    // Oblique straight line, dr = (-3, 0.6), v = (1, 0): s = 2.2 (as for two disks).
    EXPECT_NEAR(disk_base_point_time({-3.0, 0.6, 1.0, 0.0}, 0.0, 0.0, kStill, 0.0, 0.0, 1.0, 5.0), 2.2, 1e-13);
    // The horizon cuts: the same collision is not seen within 2.1.
    EXPECT_EQ(disk_base_point_time({-3.0, 0.6, 1.0, 0.0}, 0.0, 0.0, kStill, 0.0, 0.0, 1.0, 2.1), kNever);
    // Receding, and a miss.
    EXPECT_EQ(disk_base_point_time({0.0, 3.0, 0.0, 2.0}, 0.0, 0.0, kStill, 0.0, 0.0, 1.0, 5.0), kNever);
    EXPECT_EQ(disk_base_point_time({-3.0, 1.5, 1.0, 0.0}, 0.0, 0.0, kStill, 0.0, 0.0, 1.0, 5.0), kNever);
    // Far away: rejected before any search.
    EXPECT_EQ(disk_base_point_time({50.0, 3.0, 0.0, 0.0}, 0.0, 5.0, kPaper, 0.0, 0.0, 1.0, 0.5), kNever);
}

// An exact graze (f = (s - 2)^2 exactly in floating point) is no collision; a penetration of
// 1e-7 is one, at 2 - sqrt(1 - (1 - 1e-7)^2).
TEST(HardPredictionPoint, ExactGrazeIsNoCollision) {
    EXPECT_EQ(disk_base_point_time({-2.0, 1.0, 1.0, 0.0}, 0.0, 0.0, kStill, 0.0, 0.0, 1.0, 5.0), kNever);
    const double y = 1.0 - 1e-7;
    const double expected = 2.0 - std::sqrt((1.0 - y) * (1.0 + y));
    EXPECT_NEAR(disk_base_point_time({-2.0, y, 1.0, 0.0}, 0.0, 0.0, kStill, 0.0, 0.0, 1.0, 5.0), expected, 1e-12);
}

// Apex under a point: thrown up from (0, -3) below a point at the origin with sigma = 1, the
// apex -3 + vy^2 / (2 g) is 1e-6 short of contact (no collision) or 1e-6 into it (collision
// where -3 + vy s - g s^2 / 2 = -1, the smaller root 4 / (vy + sqrt(vy^2 - 4 g))).
TEST(HardPredictionPoint, ParabolaApex) {
    const double g = 5.0;
    const double short_vy = std::sqrt(2.0 * g * (2.0 - 1e-6)), deep_vy = std::sqrt(2.0 * g * (2.0 + 1e-6));
    EXPECT_EQ(disk_base_point_time({0.0, -3.0, 0.0, short_vy}, 0.0, g, kStill, 0.0, 0.0, 1.0, 5.0), kNever);
    const double expected = 4.0 / (deep_vy + std::sqrt(deep_vy * deep_vy - 4.0 * g));
    EXPECT_NEAR(disk_base_point_time({0.0, -3.0, 0.0, deep_vy}, 0.0, g, kStill, 0.0, 0.0, 1.0, 5.0), expected, 1e-9);
}

// The base rising into a grain at rest without gravity: A sin(omega s) = 0.5 at
// s = asin(0.5) / omega = pi / (6 omega), omega = pi (f = 0.5): s = 1/6.  Late in a run
// (t0 = 2000 periods) the same collision is found to the same precision.
TEST(HardPredictionPoint, BaseRisesIntoGrain) {
    EXPECT_NEAR(disk_base_point_time({0.0, 1.5, 0.0, 0.0}, 0.0, 0.0, kPaper, 0.0, 0.0, 1.0, 1.0), 1.0 / 6.0, 1e-13);
    EXPECT_NEAR(disk_base_point_time({0.0, 1.5, 0.0, 0.0}, 4000.0, 0.0, kPaper, 0.0, 0.0, 1.0, 1.0), 1.0 / 6.0,
                1e-12);
}

// A grain falling onto a moving base point fast enough (vy < -A omega) that the gap decreases
// monotonically, placed so that contact is at a chosen s*: the root is unique and known.
TEST(HardPredictionPoint, FallOntoMovingBaseAtKnownTime) {
    const DriveMotion drive = make_drive(1.0, 0.6);
    const double g = 5.0, sigma = 0.66, t0 = 12.3, vy = -4.0;
    for (double s_star : {0.01, 0.1, 0.37, 0.5}) {
        const double y0 = sigma + drive.position(t0 + s_star) - vy * s_star + 0.5 * g * s_star * s_star;
        const double s = disk_base_point_time({2.0, y0, 0.0, vy}, t0, g, drive, 2.0, 0.0, sigma, 0.6);
        EXPECT_NEAR(s, s_star, 1e-12 * (1.0 + s_star)) << "s* = " << s_star;
    }
}

TEST(HardPredictionPoint, StartInContact) {
    const double sigma = 1.0, inside = 1.0 - 1e-12;
    // Approaching within the rounding band: collides now.
    EXPECT_EQ(disk_base_point_time({0.0, inside, 0.0, -1.0}, 0.0, 5.0, kStill, 0.0, 0.0, sigma, 1.0), 0.0);
    // Separating upwards from a still point: back at |r| = |r(0)| after 2 vy / g = 0.8.
    EXPECT_NEAR(disk_base_point_time({0.0, inside, 0.0, 2.0}, 0.0, 5.0, kStill, 0.0, 0.0, sigma, 1.0), 0.8, 1e-12);
    // Separating sideways without gravity: never back.
    EXPECT_EQ(disk_base_point_time({0.0, inside, 1.0, 0.0}, 0.0, 0.0, kStill, 0.0, 0.0, sigma, 1.0), kNever);
    // Resting exactly on a still point (f = 0, f' = 0): gravity pushes it in at once, i.e. as
    // soon as f has fallen by its rounding level f_n ~ 1e-14: s ~ sqrt(2 f_n / |f''|), f'' = -2 g.
    EXPECT_LT(disk_base_point_time({0.0, sigma, 0.0, 0.0}, 0.0, 5.0, kStill, 0.0, 0.0, sigma, 1.0), 1e-7);
    // Just outside contact and approaching: a (tiny) positive delay, never negative.
    const double s = disk_base_point_time({0.0, 1.0 + 1e-12, 0.0, -1.0}, 0.0, 5.0, kStill, 0.0, 0.0, sigma, 1.0);
    EXPECT_GE(s, 0.0);
    EXPECT_LT(s, 1e-11);
}

TEST(HardPredictionPoint, RejectsBadInput) {
    // An overlap deeper than the rounding band is a bug upstream.
    EXPECT_THROW(disk_base_point_time({0.0, 0.999, 0.0, 0.0}, 0.0, 5.0, kStill, 0.0, 0.0, 1.0, 1.0),
                 std::logic_error);
    EXPECT_THROW(disk_base_point_time({0.0, 3.0, 0.0, 0.0}, 0.0, 5.0, kStill, 0.0, 0.0, 1.0, -1.0),
                 std::invalid_argument);
    EXPECT_THROW(disk_base_point_time({0.0, 3.0, 0.0, 0.0}, 0.0, 5.0, kStill, 0.0, 0.0, 1.0, kNever),
                 std::invalid_argument);
    EXPECT_THROW(disk_base_point_time({0.0, std::nan(""), 0.0, 0.0}, 0.0, 5.0, kStill, 0.0, 0.0, 1.0, 1.0),
                 std::invalid_argument);
}

// A grain hovering without gravity 0.1 above the base's highest reach: the search has to pass
// the close approach once per period, and over a horizon of 10^5 periods it gives up with an
// exception after its step cap instead of hanging (the brute-force cases, horizons up to 20,
// need at most a few hundred steps).
TEST(HardPredictionPoint, AbsurdHorizonThrowsInsteadOfHanging) {
    EXPECT_EQ(disk_base_point_time({0.0, 2.1, 0.0, 0.0}, 0.0, 0.0, kPaper, 0.0, 0.0, 1.0, 20.0), kNever);
    EXPECT_THROW(disk_base_point_time({0.0, 2.1, 0.0, 0.0}, 0.0, 0.0, kPaper, 0.0, 0.0, 1.0, 2e5),
                 std::runtime_error);
}

// The reference for a grain against a base point, in long double with sin(omega t) taken
// directly.  Far from contact it advances conservatively by gap / V (V = |v| + g H + |A| omega
// bounds the relative speed, so the gap cannot close sooner); near contact it samples f and f'
// on a fine grid, whose step keeps the base's phase change below 0.01 rad and the relative
// displacement below 0.01 sigma (f then has no structure finer than the grid), and refines sign
// changes of f, and minima of f between samples (f' from - to +), by bisection.
struct PointCase {
    Flight grain;
    double t0, g;
    DriveMotion drive;
    double px, py, sigma, horizon;
};

// The model in long double (T = Real, for refinement and checks) or in double (T = double, for
// the grid scan: about 5 times cheaper, and sign decisions within rounding are refined anyway).
template <class T>
struct PointModel {
    T X0, Y0, vx, vy, g, A, w, t0, sigma;

    explicit PointModel(const PointCase& c)
        : X0(static_cast<T>(c.grain.x) - c.px), Y0(static_cast<T>(c.grain.y) - c.py), vx(c.grain.vx),
          vy(c.grain.vy), g(c.g), A(c.drive.amplitude), w(c.drive.omega), t0(c.t0), sigma(c.sigma) {}
    void eval(T s, T& f, T& df) const {
        const T phase = w * (t0 + s);
        const T X = X0 + vx * s;
        const T Y = Y0 + vy * s - g * s * s / 2 - A * std::sin(phase);
        const T dY = vy - g * s - A * w * std::cos(phase);
        f = X * X + Y * Y - sigma * sigma;
        df = 2 * (X * vx + Y * dY);
    }
    T f(T s) const {
        T v, d;
        eval(s, v, d);
        return v;
    }
    T df(T s) const {
        T v, d;
        eval(s, v, d);
        return d;
    }
    // Scale of the rounding of f in double near contact (sigma times the terms of r).
    T scale(T horizon) const {
        return sigma * (sigma + std::abs(X0) + std::abs(vx) * horizon + std::abs(Y0) + std::abs(vy) * horizon +
                        g * horizon * horizon / 2 + std::abs(A));
    }
};
using PointReference = PointModel<Real>;

struct ReferenceHit {
    bool hit = false;
    Real s = 0;
};

ReferenceHit reference_point_time(const PointCase& c) {
    const PointModel<double> r(c);
    const PointReference exact(c);
    const double horizon = c.horizon;
    const double speed = std::sqrt(r.vx * r.vx + r.vy * r.vy) + r.g * horizon + std::abs(r.A * r.w);
    double fine = horizon / 20000;
    if (r.w > 0) fine = std::min(fine, 0.01 / std::abs(r.w));
    if (speed > 0) fine = std::min(fine, 0.01 * r.sigma / speed);
    const auto f_of = [&](Real t) { return exact.f(t); };
    double s = 0, f, df;
    r.eval(s, f, df);
    while (s < horizon) {
        const double gap = std::sqrt(f + r.sigma * r.sigma) - r.sigma;
        const bool far = gap > speed * fine;
        const double next = std::min(horizon, s + (far ? gap / speed : fine));
        double f1, df1;
        r.eval(next, f1, df1);
        if (!far) {
            if (f1 < 0) return {true, bisect(f_of, s, next)};
            if (df < 0 && df1 > 0) {
                const Real m = bisect([&](Real t) { return -exact.df(t); }, s, next);
                if (exact.f(m) < 0) return {true, bisect(f_of, s, m)};
            }
        }
        s = next;
        f = f1;
        df = df1;
    }
    return {};
}

// Deepest f in the first dip after s (coarse, used only to classify a disagreement as a graze).
Real dip_depth(const PointReference& r, Real s, Real horizon) {
    Real deepest = r.f(s);
    const Real step = horizon / 20000;
    for (int i = 0; i < 20000 && s < horizon; ++i) {
        const Real next = std::min(horizon, s + step);
        if (r.df(s) < 0 && r.df(next) >= 0) {
            const Real m = bisect([&](Real t) { return -r.df(t); }, s, next);
            return std::min(deepest, r.f(m));
        }
        deepest = std::min(deepest, r.f(next));
        s = next;
    }
    return deepest;
}

enum class Kind { Paper, FastBase, ZeroGravity, LongHorizon, Grazing, JustOutside, Count };

PointCase random_point_case(Uniform& u, Kind kind) {
    double A = u(0.0, 1.5), f = u(0.05, 4.7), g = u(0.0, 10.0);
    double horizon = std::exp(u(std::log(0.01), std::log(2.0)));
    switch (kind) {
    case Kind::Paper:
        A = 1.0;
        f = u(0.5, 0.6);
        g = 5.0;
        horizon = u(0.05, 0.5);
        break;
    case Kind::FastBase: {
        const double w = u(10.0, 30.0);
        f = w / (2.0 * M_PI);
        A = u(5.0, 20.0) / w;
        break;
    }
    case Kind::ZeroGravity: g = 0.0; break;
    case Kind::LongHorizon: horizon = u(2.0, 20.0); break;
    default: break;
    }
    A = std::min(A, 20.0 / (2.0 * M_PI * f));   // A omega <= 20
    const DriveMotion drive = make_drive(A, f);
    const double t0 = u(0.0, 100.0), sigma = u(0.4, 1.0);
    const double px = u(-5.0, 5.0), py = u(-2.0, 2.0);
    const double angle = u(0.0, 2.0 * M_PI), cx = std::cos(angle), cy = std::sin(angle);
    const double yb = drive.position(t0);
    if (kind == Kind::Grazing) {
        // At s* the pair is sigma (1 + eps) apart, |eps| <= 1e-6, moving tangentially; the state
        // at 0 is the parabola run back from there.
        const double s_star = u(0.05, 0.9) * horizon, eps = u(-1e-6, 1e-6), speed = u(0.5, 5.0) * (u.chance(0.5) ? 1 : -1);
        const double rx = sigma * (1.0 + eps) * cx, ry = sigma * (1.0 + eps) * cy;
        const double vx = -speed * cy, vy_star = speed * cx + drive.velocity(t0 + s_star);
        const double x_star = px + rx, y_star = py + drive.position(t0 + s_star) + ry;
        const double vy0 = vy_star + g * s_star;
        return {{x_star - vx * s_star, y_star - vy0 * s_star + 0.5 * g * s_star * s_star, vx, vy0},
                t0, g, drive, px, py, sigma, horizon};
    }
    const double gap = kind == Kind::JustOutside ? sigma * std::pow(10.0, u(-12.0, -6.0)) : u(1e-3, 3.0);
    const double speed = u(0.0, 5.0), heading = u(0.0, 2.0 * M_PI);
    double vx = speed * std::cos(heading), vy = speed * std::sin(heading);
    if (u.chance(0.5) && vx * cx + vy * cy > 0) {   // half of them aimed at the point
        vx = -vx;
        vy = -vy;
    }
    return {{px + (sigma + gap) * cx, py + yb + (sigma + gap) * cy, vx, vy}, t0, g, drive, px, py, sigma, horizon};
}

TEST(HardPredictionPoint, BruteForce) {
    Uniform u(0x5eed0002);
    const int n = 100000;
    int hits = 0, ambiguous = 0, redrawn = 0;
    for (int i = 0; i < n; ++i) {
        const Kind kind = static_cast<Kind>(i % static_cast<int>(Kind::Count));
        PointCase c = random_point_case(u, kind);
        // A start in contact (a grazing path run back through the point) is drawn again: starts
        // in contact are StartInContact's.
        while (PointReference(c).f(0) <= 0) {
            c = random_point_case(u, kind);
            ++redrawn;
        }
        const PointReference r(c);
        const Real H = c.horizon;
        double s = 0.0;
        ASSERT_NO_THROW(s = disk_base_point_time(c.grain, c.t0, c.g, c.drive, c.px, c.py, c.sigma, c.horizon))
            << "case " << i;
        const ReferenceHit ref = reference_point_time(c);
        const Real noise = 1e-11L * r.scale(H);   // rounding of f in double, with margin
        // The base's phase omega t0 is a double, known to within an ulp: the base's position to
        // |A| ulp(omega t0), f to twice sigma times that (the engine's own base has the same).
        const Real phase_noise = 4 * kEpsilon * std::abs(r.w * r.t0 * r.A) * r.sigma;
        if (s != kNever) {
            ASSERT_GE(s, 0.0) << "case " << i;
            ASSERT_LE(s, c.horizon) << "case " << i;
            ASSERT_GE(r.f(s), -1e-2L * noise - phase_noise) << "case " << i << ": returned inside an overlap";
        }
        if (ref.hit && s != kNever) {
            const Real slope = std::abs(r.df(ref.s));
            const Real tol = 1e-9L * (1 + ref.s) + noise / std::max(slope, 1e-300L);
            if (std::abs(s - ref.s) > tol) {
                // Only a graze the reference scored differently may disagree: then the earlier
                // of the two is within rounding of contact.
                const Real early = std::min<Real>(s, ref.s);
                ASSERT_LT(std::abs(r.f(early)), noise)
                    << "case " << i << ": predicted " << s << ", reference " << static_cast<double>(ref.s);
                ++ambiguous;
            }
            ++hits;
        } else if (ref.hit) {
            ASSERT_GT(dip_depth(r, ref.s, H), -noise)
                << "case " << i << ": missed the collision at " << static_cast<double>(ref.s);
            ++ambiguous;
        } else if (s != kNever) {
            ASSERT_LT(r.f(s), noise) << "case " << i << ": predicted a collision at " << s << " that is not there";
            ++ambiguous;
        }
    }
    EXPECT_GT(hits, n / 5);
    EXPECT_LT(ambiguous, n / 1000);
    EXPECT_LT(redrawn, n / 5);
}

// ---------------------------------------------------------------------------------------------
// Grain against a base segment

TEST(HardPredictionSegment, ClosedForms) {
    // Horizontal segment (-1, 0)-(1, 0), grain of radius 0.5 falling from y = 2 at speed 1.
    EXPECT_NEAR(disk_base_segment_time({0.0, 2.0, 0.0, -1.0}, 0.0, 0.0, kStill, -1.0, 0.0, 1.0, 0.0, 0.5, 5.0), 1.5,
                1e-13);
    // Foot outside: a corner's business, not the segment's.
    EXPECT_EQ(disk_base_segment_time({1.5, 2.0, 0.0, -1.0}, 0.0, 0.0, kStill, -1.0, 0.0, 1.0, 0.0, 0.5, 5.0), kNever);
    // The foot leaves (x = 2 at contact), or stays in (x = 0.95).
    EXPECT_EQ(disk_base_segment_time({0.5, 2.0, 1.0, -1.0}, 0.0, 0.0, kStill, -1.0, 0.0, 1.0, 0.0, 0.5, 5.0), kNever);
    EXPECT_NEAR(disk_base_segment_time({0.5, 2.0, 0.3, -1.0}, 0.0, 0.0, kStill, -1.0, 0.0, 1.0, 0.0, 0.5, 5.0), 1.5,
                1e-13);
    // Tilted (0, 0)-(3, 1), n = (-1, 3) / sqrt(10), grain falling from (1.5, 3) at speed 1:
    // n.(p - a) = (-1.5 + 3 (3 - s)) / sqrt(10) = r at s = 3 - (r sqrt(10) + 1.5) / 3.
    const double r = 0.45;
    EXPECT_NEAR(disk_base_segment_time({1.5, 3.0, 0.0, -1.0}, 0.0, 0.0, kStill, 0.0, 0.0, 3.0, 1.0, r, 5.0),
                3.0 - (r * std::sqrt(10.0) + 1.5) / 3.0, 1e-13);
    // Under gravity from rest: 2 - 5 s^2 / 2 = 0.5 at s = sqrt(0.6).
    EXPECT_NEAR(disk_base_segment_time({0.0, 2.0, 0.0, 0.0}, 0.0, 5.0, kStill, -1.0, 0.0, 1.0, 0.0, 0.5, 5.0),
                std::sqrt(0.6), 1e-13);
    // The base rising into a grain at rest: sin(pi s) = 0.5 at s = 1/6 (as for a point).
    EXPECT_NEAR(disk_base_segment_time({0.0, 1.0, 0.0, 0.0}, 0.0, 0.0, kPaper, -1.0, 0.0, 1.0, 0.0, 0.5, 1.0),
                1.0 / 6.0, 1e-13);
    // Exact graze: travelling along the contact line.
    EXPECT_EQ(disk_base_segment_time({-3.0, 0.5, 1.0, 0.0}, 0.0, 0.0, kStill, -1.0, 0.0, 1.0, 0.0, 0.5, 5.0), kNever);
}

// A grain wholly behind the line (d(0) = -2.5 <= -2 radius) thrown up through it: the upward
// crossing, d from - to +, at (6 - sqrt(11)) / 5 is passed over; the fall back onto the front,
// at (6 + sqrt(11)) / 5, is the collision.
TEST(HardPredictionSegment, PassesOverCrossingsFromBehind) {
    const double s = disk_base_segment_time({0.0, -2.0, 0.0, 6.0}, 0.0, 5.0, kStill, -1.0, 0.0, 1.0, 0.0, 0.5, 5.0);
    EXPECT_NEAR(s, (6.0 + std::sqrt(11.0)) / 5.0, 1e-12);
}

// Foot at contact 1e-9 inside / outside the right end (x = 1 +- 1e-9).
TEST(HardPredictionSegment, FootAtTheEnd) {
    const double inside = 1.0 - 1e-9, outside = 1.0 + 1e-9;
    EXPECT_NEAR(disk_base_segment_time({inside - 1.5, 2.0, 1.0, -1.0}, 0.0, 0.0, kStill, -1.0, 0.0, 1.0, 0.0, 0.5, 5.0),
                1.5, 1e-13);
    EXPECT_EQ(disk_base_segment_time({outside - 1.5, 2.0, 1.0, -1.0}, 0.0, 0.0, kStill, -1.0, 0.0, 1.0, 0.0, 0.5, 5.0),
              kNever);
}

TEST(HardPredictionSegment, StartInContact) {
    const double in_band = 0.5 - 1e-12;
    EXPECT_EQ(disk_base_segment_time({0.0, in_band, 0.0, -1.0}, 0.0, 5.0, kStill, -1.0, 0.0, 1.0, 0.0, 0.5, 1.0), 0.0);
    // Separating: back at d = d(0) after 2 vy / g.
    EXPECT_NEAR(disk_base_segment_time({0.0, in_band, 0.0, 2.0}, 0.0, 5.0, kStill, -1.0, 0.0, 1.0, 0.0, 0.5, 1.0), 0.8,
                1e-12);
    // Resting exactly on a still segment: gravity pushes it in at once (as for a point).
    EXPECT_LT(disk_base_segment_time({0.0, 0.5, 0.0, 0.0}, 0.0, 5.0, kStill, -1.0, 0.0, 1.0, 0.0, 0.5, 1.0), 1e-7);
    // A disk cutting the segment is a bug upstream; the same depth beside the segment is not.
    EXPECT_THROW(disk_base_segment_time({0.0, 0.3, 0.0, 0.0}, 0.0, 5.0, kStill, -1.0, 0.0, 1.0, 0.0, 0.5, 1.0),
                 std::logic_error);
    EXPECT_EQ(disk_base_segment_time({2.0, 0.3, 0.0, 1.0}, 0.0, 0.0, kStill, -1.0, 0.0, 1.0, 0.0, 0.5, 1.0), kNever);
    EXPECT_THROW(disk_base_segment_time({0.0, 2.0, 0.0, 0.0}, 0.0, 5.0, kStill, 1.0, 0.0, -1.0, 0.0, 0.5, 1.0),
                 std::invalid_argument);
}

// Reference for a grain against a segment, in long double: d(s) by the direct formula, first-
// order conservative advancement by |d| / V_n far from the line, a fine grid near it with
// bisection of sign changes and of extrema between samples; a root counts if d falls through 0
// and the centre is then `radius` from the segment as a set of points, by a ternary search of
// the point-to-segment distance (so the foot is inside: beside the segment the nearest point is
// an end, farther than the line).
struct SegmentCase {
    Flight grain;
    double t0, g;
    DriveMotion drive;
    double ax, ay, bx, by, radius, horizon;
};

template <class T>
struct SegmentModel {
    T X0, Y0, vx, vy, g, A, w, t0, ex, ey, nx, ny, length, radius;

    explicit SegmentModel(const SegmentCase& c)
        : X0(static_cast<T>(c.grain.x) - c.ax), Y0(static_cast<T>(c.grain.y) - c.ay), vx(c.grain.vx),
          vy(c.grain.vy), g(c.g), A(c.drive.amplitude), w(c.drive.omega), t0(c.t0),
          ex(static_cast<T>(c.bx) - c.ax), ey(static_cast<T>(c.by) - c.ay), radius(c.radius) {
        length = std::sqrt(ex * ex + ey * ey);
        nx = -ey / length;
        ny = ex / length;
    }
    // Centre relative to the segment's start in the lab, and its velocity.
    void relative(T s, T& X, T& Y, T& dY) const {
        const T phase = w * (t0 + s);
        X = X0 + vx * s;
        Y = Y0 + vy * s - g * s * s / 2 - A * std::sin(phase);
        dY = vy - g * s - A * w * std::cos(phase);
    }
    void eval(T s, T& d, T& dd) const {
        T X, Y, dY;
        relative(s, X, Y, dY);
        d = nx * X + ny * Y - radius;
        dd = nx * vx + ny * dY;
    }
    T d(T s) const {
        T v, dv;
        eval(s, v, dv);
        return v;
    }
    T dd(T s) const {
        T v, dv;
        eval(s, v, dv);
        return dv;
    }
    // Distance of the centre from the segment (a set of points), by ternary search on the
    // convex |c - q(lambda)|^2, lambda in [0, 1].
    T distance_to_segment(T s) const {
        T X, Y, dY;
        relative(s, X, Y, dY);
        const auto dist2 = [&](T l) { return (X - l * ex) * (X - l * ex) + (Y - l * ey) * (Y - l * ey); };
        T lo = 0, hi = 1;
        for (int i = 0; i < 200; ++i) {
            const T m1 = lo + (hi - lo) / 3, m2 = hi - (hi - lo) / 3;
            (dist2(m1) < dist2(m2) ? hi : lo) = (dist2(m1) < dist2(m2) ? m2 : m1);
        }
        return std::sqrt(std::min({dist2(0), dist2(1), dist2((lo + hi) / 2)}));
    }
    // Foot parameter (only to recognise the ambiguous contacts right at an end).
    T foot(T s) const {
        T X, Y, dY;
        relative(s, X, Y, dY);
        return (X * ex + Y * ey) / (length * length);
    }
    T scale(T horizon) const {
        return radius + std::abs(X0) + std::abs(vx) * horizon + std::abs(Y0) + std::abs(vy) * horizon +
               g * horizon * horizon / 2 + std::abs(A);
    }
};

using SegmentReference = SegmentModel<Real>;

struct SegmentHit {
    bool hit = false;
    Real s = 0;
    bool at_end = false;   // the foot within 1e-7 of an end: inside/outside is a coin toss
};

SegmentHit reference_segment_time(const SegmentCase& c, int& end_contacts) {
    const SegmentModel<double> r(c);
    const SegmentReference exact(c);
    const double horizon = c.horizon;
    const double speed = std::abs(r.nx * r.vx + r.ny * r.vy) + r.ny * (r.g * horizon + std::abs(r.A * r.w));
    double fine = horizon / 20000;
    if (r.w > 0) fine = std::min(fine, 0.01 / std::abs(r.w));
    if (speed > 0) fine = std::min(fine, 0.01 * r.radius / speed);
    const auto d_of = [&](Real t) { return exact.d(t); };
    // A descending root at t: a line contact if the centre is then radius from the segment.
    const auto accept = [&](Real t, SegmentHit& out) {
        const Real u = exact.foot(t);
        const bool at_end = std::abs(u) < 1e-7L || std::abs(u - 1) < 1e-7L;
        const bool inside = exact.distance_to_segment(t) < exact.radius * (1 + 1e-12L);
        if (!at_end && inside != (u >= 0 && u <= 1)) ADD_FAILURE() << "foot logic disagrees at " << static_cast<double>(t);
        if (at_end) ++end_contacts;
        if (inside || at_end) out = {true, t, at_end};
        return inside || at_end;
    };
    SegmentHit out;
    double s = 0, d, dd;
    r.eval(s, d, dd);
    while (s < horizon) {
        const bool far = std::abs(d) > speed * fine;
        const double next = std::min(horizon, s + (far ? std::abs(d) / speed : fine));
        double d1, dd1;
        r.eval(next, d1, dd1);
        if (!far) {
            if (d >= 0 && d1 < 0) {
                if (accept(bisect(d_of, s, next), out)) return out;
            } else if (d >= 0 && dd < 0 && dd1 > 0) {
                const Real m = bisect([&](Real t) { return -exact.dd(t); }, s, next);
                if (exact.d(m) < 0 && accept(bisect(d_of, s, m), out)) return out;
            } else if (d < 0 && d1 < 0 && dd > 0 && dd1 < 0) {
                const Real m = bisect([&](Real t) { return exact.dd(t); }, s, next);
                if (exact.d(m) >= 0 && accept(bisect(d_of, m, next), out)) return out;
            }
        }
        s = next;
        d = d1;
        dd = dd1;
    }
    return out;
}

SegmentCase random_segment_case(Uniform& u, Kind kind) {
    PointCase p = random_point_case(u, kind == Kind::Grazing ? Kind::ZeroGravity : kind);
    const double ax = u(-3.0, 3.0), ay = u(-1.0, 1.0), angle = u(-1.4, 1.4), length = u(0.1, 4.0);
    const double tx = std::cos(angle), ty = std::sin(angle), nx = -ty, ny = tx;
    const double bx = ax + length * tx, by = ay + length * ty, radius = u(0.4, 0.55);
    const double along = u(-0.3, 1.3) * length;
    if (kind == Kind::Grazing) {
        // Sliding along the line at distance radius (1 + eps), |eps| <= 1e-6, at s*, where the
        // base accelerates down (no gravity) so that s* is a minimum of d: a true graze.
        const double w = p.drive.omega;
        const double s_star = u(0.05, 0.9) * p.horizon, eps = u(-1e-6, 1e-6), speed = u(-3.0, 3.0);
        const double t0 = (M_PI / 2.0 + u(-1.0, 1.0)) / w - s_star;   // phase at s* in (pi/2 - 1, pi/2 + 1)
        const double lift = radius * (1.0 + eps);
        const double x_star = ax + along * tx + lift * nx;
        const double y_star = ay + along * ty + lift * ny + p.drive.position(t0 + s_star);
        const double vx = speed * tx, vy = speed * ty + p.drive.velocity(t0 + s_star);
        return {{x_star - vx * s_star, y_star - vy * s_star, vx, vy}, t0, 0.0, p.drive, ax, ay, bx, by, radius,
                p.horizon};
    }
    // In front (d from 1e-12 radius up), wholly behind, or anywhere beside the segment.
    double offset;
    const double pick = u(0.0, 1.0);
    if (kind == Kind::JustOutside) offset = radius * (1.0 + std::pow(10.0, u(-12.0, -6.0)));
    else if (pick < 0.7) offset = radius + u(1e-3, 3.0);
    else if (pick < 0.85) offset = -2.0 * radius - u(1e-3, 2.0);
    else offset = u(-3.0, 3.0);
    const double yb = p.drive.position(p.t0);
    return {{ax + along * tx + offset * nx, ay + along * ty + offset * ny + yb, p.grain.vx, p.grain.vy},
            p.t0, p.g, p.drive, ax, ay, bx, by, radius, p.horizon};
}

TEST(HardPredictionSegment, BruteForce) {
    Uniform u(0x5eed0003);
    const int n = 100000;
    int hits = 0, ambiguous = 0, redrawn = 0, end_contacts = 0;
    for (int i = 0; i < n; ++i) {
        const Kind kind = static_cast<Kind>(i % static_cast<int>(Kind::Count));
        // Starts in contact or cutting the segment are drawn again: they are StartInContact's.
        const auto cuts = [](const SegmentReference& r) {
            const Real u0 = r.foot(0), d0 = r.d(0);
            return u0 >= 0 && u0 <= 1 && d0 <= 1e-9L * r.radius && d0 > -2 * r.radius;
        };
        SegmentCase c = random_segment_case(u, kind);
        while (cuts(SegmentReference(c))) {
            c = random_segment_case(u, kind);
            ++redrawn;
        }
        const SegmentReference r(c);
        const Real H = c.horizon;
        double s = 0.0;
        ASSERT_NO_THROW(s = disk_base_segment_time(c.grain, c.t0, c.g, c.drive, c.ax, c.ay, c.bx, c.by, c.radius,
                                                   c.horizon))
            << "case " << i;
        const SegmentHit ref = reference_segment_time(c, end_contacts);
        const Real noise = 1e-11L * r.scale(H);
        if (s != kNever) {
            ASSERT_GE(s, 0.0) << "case " << i;
            ASSERT_LE(s, c.horizon) << "case " << i;
            ASSERT_GE(r.d(s), -1e-2L * noise - 2 * kEpsilon * std::abs(r.w * r.t0 * r.A))
                << "case " << i << ": returned inside an overlap";
            // A line contact: the centre is radius from the segment as a set (the foot is not
            // outside by more than ~ sqrt(2 radius 1e-9)).
            ASSERT_LT(r.distance_to_segment(s) - r.radius, 1e-9L) << "case " << i << ": contact beside the segment";
        }
        if (ref.hit && s != kNever) {
            const Real tol = 1e-9L * (1 + ref.s) + noise / std::max(std::abs(r.dd(ref.s)), 1e-300L);
            if (std::abs(s - ref.s) > tol) {
                const Real early = std::min<Real>(s, ref.s);
                ASSERT_TRUE(std::abs(r.d(early)) < noise || ref.at_end)
                    << "case " << i << ": predicted " << s << ", reference " << static_cast<double>(ref.s);
                ++ambiguous;
            }
            ++hits;
        } else if (ref.hit) {
            // Missed: only a graze shallower than rounding, or a contact right at an end.
            Real deepest = r.d(ref.s);
            for (Real t = ref.s; t < std::min(H, ref.s + 1e-3L); t += 1e-6L) deepest = std::min(deepest, r.d(t));
            ASSERT_TRUE(deepest > -noise || ref.at_end)
                << "case " << i << ": missed the collision at " << static_cast<double>(ref.s);
            ++ambiguous;
        } else if (s != kNever) {
            const Real foot = r.foot(s);
            ASSERT_TRUE(std::abs(r.d(s)) < noise || std::abs(foot) < 1e-7L || std::abs(foot - 1) < 1e-7L)
                << "case " << i << ": predicted a collision at " << s << " that is not there";
            ++ambiguous;
        }
    }
    EXPECT_GT(hits, n / 10);
    EXPECT_LT(ambiguous, n / 1000);
    EXPECT_LT(redrawn, n / 5);
    EXPECT_LT(end_contacts, n / 1000);
}

// ---------------------------------------------------------------------------------------------
// Cell exits and flat walls

TEST(HardPredictionCell, ClosedForms) {
    const double inf = kNever;
    // Sideways without gravity.
    CellExit e = cell_exit_time({0.5, 0.5, 2.0, 0.0}, 0.0, 0.0, 1.0, 0.0, 1.0);
    EXPECT_DOUBLE_EQ(e.time, 0.25);
    EXPECT_EQ(e.face, 1);
    e = cell_exit_time({0.5, 0.5, -0.5, 0.0}, 0.0, 0.0, 1.0, 0.0, 1.0);
    EXPECT_DOUBLE_EQ(e.time, 1.0);
    EXPECT_EQ(e.face, 0);
    // Thrown up with the apex (0.5 + 1 / 10 = 0.6) inside: out through the floor at
    // (vy + sqrt(vy^2 + 2 g c)) / g = (1 + sqrt(6)) / 5.
    e = cell_exit_time({0.5, 0.5, 0.0, 1.0}, 5.0, 0.0, 1.0, 0.0, 1.0);
    EXPECT_NEAR(e.time, (1.0 + std::sqrt(6.0)) / 5.0, 1e-15);
    EXPECT_EQ(e.face, 2);
    // Apex above: through the top at the smaller root of 0.5 + 4 s - 2.5 s^2 = 1.
    e = cell_exit_time({0.5, 0.5, 0.0, 4.0}, 5.0, 0.0, 1.0, 0.0, 1.0);
    EXPECT_NEAR(e.time, (4.0 - std::sqrt(11.0)) / 5.0, 1e-15);
    EXPECT_EQ(e.face, 3);
    // Apex exactly at the top face (vy^2 = 2 g c = 4, exact): a touch, out through the floor.
    e = cell_exit_time({0.5, 0.5, 0.0, 2.0}, 4.0, 0.0, 1.0, 0.0, 1.0);
    EXPECT_EQ(e.face, 2);
    // At rest without gravity, or moving along an unbounded direction: never.
    e = cell_exit_time({0.5, 0.5, 0.0, 0.0}, 0.0, 0.0, 1.0, 0.0, 1.0);
    EXPECT_EQ(e.time, kNever);
    EXPECT_EQ(e.face, -1);
    e = cell_exit_time({0.5, 0.5, 3.0, 0.0}, 0.0, -inf, inf, 0.0, 1.0);
    EXPECT_EQ(e.time, kNever);
    e = cell_exit_time({0.5, 0.5, 0.0, 3.0}, 5.0, 0.0, 1.0, -inf, inf);
    EXPECT_EQ(e.time, kNever);   // up and down forever in an unbounded column
    e = cell_exit_time({0.5, 0.5, 0.0, -3.0}, 0.0, 0.0, 1.0, -inf, 1.0);
    EXPECT_EQ(e.time, kNever);
    // On a face moving outwards: 0.  On the floor moving up: back after 2 vy / g.
    e = cell_exit_time({0.0, 0.5, -1.0, 0.0}, 0.0, 0.0, 1.0, 0.0, 1.0);
    EXPECT_EQ(e.time, 0.0);
    EXPECT_EQ(e.face, 0);
    e = cell_exit_time({0.5, 0.0, 0.0, 0.0}, 5.0, 0.0, 1.0, 0.0, 1.0);
    EXPECT_EQ(e.time, 0.0);   // at rest on the floor under gravity
    EXPECT_EQ(e.face, 2);
    e = cell_exit_time({0.5, 0.0, 0.0, 1.0}, 5.0, 0.0, 1.0, 0.0, 1.0);
    EXPECT_DOUBLE_EQ(e.time, 0.4);
    // Outside by rounding and moving further out: 0.
    e = cell_exit_time({1.0 + 1e-15, 0.5, 1.0, 0.0}, 5.0, 0.0, 1.0, 0.0, 1.0);
    EXPECT_EQ(e.time, 0.0);
    EXPECT_EQ(e.face, 1);
    // A tie (the corner): the lower face number.
    e = cell_exit_time({0.5, 0.5, 1.0, 1.0}, 0.0, 0.0, 1.0, 0.0, 1.0);
    EXPECT_EQ(e.face, 1);
}

TEST(HardPredictionWalls, ClosedForms) {
    // Top wall at 10, radius 0.5: the top reaches it when 8 + 6 s - 2.5 s^2 = 9.5, smaller root.
    EXPECT_NEAR(top_wall_time({0.0, 8.0, 0.0, 6.0}, 5.0, 0.5, 10.0), (6.0 - std::sqrt(21.0)) / 5.0, 1e-15);
    EXPECT_EQ(top_wall_time({0.0, 8.0, 0.0, 2.0}, 5.0, 0.5, 10.0), kNever);   // apex 8.4
    EXPECT_EQ(top_wall_time({0.0, 8.0, 0.0, -6.0}, 5.0, 0.5, 10.0), kNever);
    EXPECT_DOUBLE_EQ(top_wall_time({0.0, 8.0, 0.0, 3.0}, 0.0, 0.5, 10.0), 0.5);
    EXPECT_EQ(top_wall_time({0.0, 9.5, 0.0, 1.0}, 5.0, 0.5, 10.0), 0.0);       // at it, moving in
    EXPECT_EQ(top_wall_time({0.0, 9.6, 0.0, 1.0}, 5.0, 0.5, 10.0), 0.0);       // past it
    EXPECT_EQ(top_wall_time({0.0, 9.5, 0.0, -1.0}, 5.0, 0.5, 10.0), kNever);   // at it, leaving
    // Floor at 0: 3 + 1 s - 2.5 s^2 = 0.5 at (1 + sqrt(26)) / 5.
    EXPECT_NEAR(floor_time({0.0, 3.0, 0.0, 1.0}, 5.0, 0.5, 0.0), (1.0 + std::sqrt(26.0)) / 5.0, 1e-15);
    EXPECT_NEAR(floor_time({0.0, 3.0, 0.0, -1.0}, 5.0, 0.5, 0.0), (-1.0 + std::sqrt(26.0)) / 5.0, 1e-15);
    EXPECT_DOUBLE_EQ(floor_time({0.0, 3.0, 0.0, -2.0}, 0.0, 0.5, 0.0), 1.25);
    EXPECT_EQ(floor_time({0.0, 3.0, 0.0, 2.0}, 0.0, 0.5, 0.0), kNever);
    EXPECT_EQ(floor_time({0.0, 0.5, 0.0, -1.0}, 5.0, 0.5, 0.0), 0.0);
    EXPECT_EQ(floor_time({0.0, 0.5, 0.0, 0.0}, 5.0, 0.5, 0.0), 0.0);      // resting on it
    EXPECT_EQ(floor_time({0.0, 0.5, 0.0, 0.0}, 0.0, 0.5, 0.0), kNever);   // floating at it
    EXPECT_DOUBLE_EQ(floor_time({0.0, 0.5, 0.0, 2.0}, 5.0, 0.5, 0.0), 0.8);
}

// Reference for a parabola y0 + vy s - g s^2 / 2 reaching a level: all real roots of the
// quadratic by the textbook formula in long double, the earliest s >= 0 crossed in the wanted
// direction.  Inputs start strictly on the inner side, so ties at 0 do not arise.
Real reference_crossing(Real y0, Real vy, Real g, Real level, bool upwards) {
    Real best = kNever;
    const auto take = [&](Real s) {
        const Real v = vy - g * s;
        if (s >= 0 && (upwards ? v > 0 : v < 0)) best = std::min(best, s);
    };
    if (g == 0) {
        if (vy != 0) take((level - y0) / vy);
        return best;
    }
    const Real disc = vy * vy - 2 * g * (level - y0);
    if (disc < 0) return best;
    take((vy - std::sqrt(disc)) / g);
    take((vy + std::sqrt(disc)) / g);
    return best;
}

TEST(HardPredictionCell, BruteForce) {
    Uniform u(0x5eed0004);
    const int n = 100000;
    for (int i = 0; i < n; ++i) {
        const double xlo = u(-5.0, 5.0), ylo = u(-5.0, 5.0), w = u(0.5, 3.0), h = u(0.5, 3.0);
        const double xhi = xlo + w, yhi = ylo + h;
        const Flight f{u(xlo + 1e-6, xhi - 1e-6), u(ylo + 1e-6, yhi - 1e-6), u(-5.0, 5.0), u(-5.0, 5.0)};
        const double g = i % 3 == 0 ? 0.0 : u(0.0, 10.0);
        const CellExit e = cell_exit_time(f, g, xlo, xhi, ylo, yhi);
        const Real times[4] = {f.vx < 0 ? (xlo - static_cast<Real>(f.x)) / f.vx : kNever,
                               f.vx > 0 ? (xhi - static_cast<Real>(f.x)) / f.vx : kNever,
                               reference_crossing(f.y, f.vy, g, ylo, false), reference_crossing(f.y, f.vy, g, yhi, true)};
        const Real* first = std::min_element(times, times + 4);
        if (*first == kNever) {
            ASSERT_EQ(e.time, kNever) << "case " << i;
            ASSERT_EQ(e.face, -1) << "case " << i;
            continue;
        }
        ASSERT_NEAR(e.time, static_cast<double>(*first), 1e-12 * (1.0 + static_cast<double>(*first))) << "case " << i;
        // The face, unless another is reached within rounding of the same delay.
        if (e.face != static_cast<int>(first - times)) {
            ASSERT_NEAR(static_cast<double>(times[e.face]), static_cast<double>(*first), 1e-12) << "case " << i;
        }
    }
}

TEST(HardPredictionWalls, BruteForce) {
    Uniform u(0x5eed0005);
    const int n = 100000;
    for (int i = 0; i < n; ++i) {
        const double radius = u(0.45, 0.5), g = i % 3 == 0 ? 0.0 : u(0.0, 10.0);
        const Flight f{0.0, u(-5.0, 5.0), 0.0, u(-8.0, 8.0)};
        const double top = f.y + radius + u(1e-9, 5.0), floor = f.y - radius - u(1e-9, 5.0);
        const Real t_top = reference_crossing(f.y + static_cast<Real>(radius), f.vy, g, top, true);
        const Real t_floor = reference_crossing(f.y - static_cast<Real>(radius), f.vy, g, floor, false);
        const double s_top = top_wall_time(f, g, radius, top), s_floor = floor_time(f, g, radius, floor);
        if (t_top == kNever) {
            ASSERT_EQ(s_top, kNever) << "case " << i;
        } else {
            ASSERT_NEAR(s_top, static_cast<double>(t_top), 1e-12 * (1.0 + static_cast<double>(t_top))) << "case " << i;
        }
        if (t_floor == kNever) {
            ASSERT_EQ(s_floor, kNever) << "case " << i;
        } else {
            ASSERT_NEAR(s_floor, static_cast<double>(t_floor), 1e-12 * (1.0 + static_cast<double>(t_floor)))
                << "case " << i;
        }
    }
}

}  // namespace
