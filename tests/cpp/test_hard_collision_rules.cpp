// Walton's collision rule (hard/collision_rules.hpp), each property against an independent
// reference: conservation laws (linear momentum; angular momentum about any fixed point for the
// pair, and about the contact point for each grain, since the impulse acts there), the
// effective tangential restitution of Luding, Huthmann, McNamara & Zippelius, PRE 58, 3416
// (1998): g_t' = -beta g_t with beta = min(beta0, -1 + mu (1 + e_n) (m*/m_t) |g_n| / |g_t|),
// the analytic energy loss, the booking identity of base collisions, and the closed-form fixed
// point of repeated collisions of a disk with a flat base (rolling without slip).
#include <gtest/gtest.h>
#include <gsl/gsl_rng.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <memory>

#include "hard/collision_rules.hpp"

namespace {

using sawflow::hard::approach_speed;
using sawflow::hard::approach_speed_base;
using sawflow::hard::collide_grains;
using sawflow::hard::collide_with_base;
using sawflow::hard::CollisionOutcome;
using sawflow::hard::GrainKinematics;
using sawflow::hard::WaltonParams;

constexpr double kPi = 3.14159265358979323846;

struct Rng {
    std::unique_ptr<gsl_rng, decltype(&gsl_rng_free)> r{gsl_rng_alloc(gsl_rng_mt19937), gsl_rng_free};
    explicit Rng(unsigned long seed) { gsl_rng_set(r.get(), seed); }
    double uniform(double lo, double hi) { return lo + (hi - lo) * gsl_rng_uniform(r.get()); }
};

// A grain of the scenes: m = sigma^2 in [0.81, 1], I = m sigma^2 / 8 (shared/DESIGN.md).
GrainKinematics random_grain(Rng& rng) {
    const double m = rng.uniform(0.81, 1.0), sigma = std::sqrt(m);
    return {rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-6, 6), m, m * sigma * sigma / 8, sigma / 2};
}

double kinetic(const GrainKinematics& g) {
    return 0.5 * g.mass * (g.vx * g.vx + g.vy * g.vy) + 0.5 * g.inertia * g.omega * g.omega;
}

// Relative contact velocity (g_n, g_t) as the header defines it, t = z x n = (-ny, nx).
struct Slip {
    double n, t;
};
Slip slip(const GrainKinematics& i, const GrainKinematics& j, double nx, double ny) {
    const double gx = i.vx - j.vx, gy = i.vy - j.vy;
    return {gx * nx + gy * ny, -gx * ny + gy * nx - (i.radius * i.omega + j.radius * j.omega)};
}
Slip slip_base(const GrainKinematics& g, double nx, double ny, double ub) {
    const double gx = g.vx, gy = g.vy - ub;
    return {gx * nx + gy * ny, -gx * ny + gy * nx - g.radius * g.omega};
}

// Luding et al. (1998): the tangential restitution a collision actually achieves.
double effective_beta(double beta0, double mu, double e, double m_star, double m_t, Slip g) {
    if (g.t == 0.0) return beta0;
    return std::min(beta0, -1.0 + mu * (1.0 + e) * (m_star / m_t) * std::abs(g.n) / std::abs(g.t));
}

// Angular momentum about the fixed point (px, py) of a grain at (x, y).
double angular_momentum(const GrainKinematics& g, double x, double y, double px, double py) {
    return g.mass * ((x - px) * g.vy - (y - py) * g.vx) + g.inertia * g.omega;
}

struct Pair {
    GrainKinematics i, j;
    double nx, ny, e;
    WaltonParams walton;
};

// A random approaching pair; mu in [0, 1], beta0 in [-1, 1], e in [0, 1].
Pair random_pair(Rng& rng) {
    while (true) {
        Pair p{random_grain(rng), random_grain(rng), 0, 0, rng.uniform(0, 1), {rng.uniform(0, 1), rng.uniform(-1, 1)}};
        const double a = rng.uniform(0, 2 * kPi);
        p.nx = std::cos(a);
        p.ny = std::sin(a);
        if (slip(p.i, p.j, p.nx, p.ny).n < 0.0) return p;
    }
}

// >= 10^5 random collisions: momentum, angular momentum, g_n' = -e g_n, g_t' = -beta g_t with
// Luding's beta, dissipation >= 0 and equal to the analytic loss
//   (1/2) m* (1 - e^2) g_n^2 + (1/2) m_t (g_t^2 - g_t'^2),
// which follows from dK = J_n (g_n + g_n')/2 + J_t (g_t + g_t')/2 (the normal and tangential
// parts decouple: n.t = 0).
TEST(HardRules, RandomGrainCollisionsConserveMomentumAndOnlyDissipate) {
    Rng rng(12345);
    const int n = 100000;
    int sliding = 0;
    double worst_p = 0, worst_l = 0, worst_lc = 0, worst_gn = 0, worst_gt = 0, worst_d = 0, min_d = 0;
    for (int k = 0; k < n; ++k) {
        Pair p = random_pair(rng);
        const GrainKinematics i0 = p.i, j0 = p.j;
        // Geometry: contact point c, centres c + R_i n and c - R_j n; a fixed reference point q.
        const double cx = rng.uniform(-5, 5), cy = rng.uniform(-5, 5);
        const double qx = rng.uniform(-5, 5), qy = rng.uniform(-5, 5);
        const double xi = cx + p.i.radius * p.nx, yi = cy + p.i.radius * p.ny;
        const double xj = cx - p.j.radius * p.nx, yj = cy - p.j.radius * p.ny;
        const Slip g0 = slip(p.i, p.j, p.nx, p.ny);
        const double k0 = kinetic(p.i) + kinetic(p.j);
        const double l0 = angular_momentum(p.i, xi, yi, qx, qy) + angular_momentum(p.j, xj, yj, qx, qy);
        const double lci = angular_momentum(p.i, xi, yi, cx, cy), lcj = angular_momentum(p.j, xj, yj, cx, cy);

        const CollisionOutcome out = collide_grains(p.i, p.j, p.nx, p.ny, p.e, p.walton);
        sliding += out.sliding;
        const Slip g1 = slip(p.i, p.j, p.nx, p.ny);
        const double k1 = kinetic(p.i) + kinetic(p.j);
        const double m_star = 1.0 / (1.0 / i0.mass + 1.0 / j0.mass);
        const double m_t = 1.0 / (1.0 / m_star + i0.radius * i0.radius / i0.inertia + j0.radius * j0.radius / j0.inertia);
        const double gscale = std::abs(g0.n) + std::abs(g0.t);
        const double pscale = i0.mass * std::hypot(i0.vx, i0.vy) + j0.mass * std::hypot(j0.vx, j0.vy);

        EXPECT_DOUBLE_EQ(out.normal_speed, -g0.n);
        EXPECT_EQ(out.normal_speed, approach_speed(i0, j0, p.nx, p.ny));
        EXPECT_EQ(out.work_base, 0.0);
        worst_p = std::max({worst_p, std::abs(p.i.mass * p.i.vx + p.j.mass * p.j.vx - i0.mass * i0.vx - j0.mass * j0.vx) / pscale,
                            std::abs(p.i.mass * p.i.vy + p.j.mass * p.j.vy - i0.mass * i0.vy - j0.mass * j0.vy) / pscale});
        const double lscale = 10.0 * pscale + i0.inertia * std::abs(i0.omega) + j0.inertia * std::abs(j0.omega);
        worst_l = std::max(worst_l, std::abs(angular_momentum(p.i, xi, yi, qx, qy) + angular_momentum(p.j, xj, yj, qx, qy) - l0) / lscale);
        worst_lc = std::max({worst_lc, std::abs(angular_momentum(p.i, xi, yi, cx, cy) - lci) / lscale,
                             std::abs(angular_momentum(p.j, xj, yj, cx, cy) - lcj) / lscale});
        worst_gn = std::max(worst_gn, std::abs(g1.n + p.e * g0.n) / gscale);
        const double beta = effective_beta(p.walton.beta0, p.walton.mu, p.e, m_star, m_t, g0);
        worst_gt = std::max(worst_gt, std::abs(g1.t + beta * g0.t) / gscale);
        const double analytic = 0.5 * m_star * (1 - p.e * p.e) * g0.n * g0.n + 0.5 * m_t * (g0.t * g0.t - g1.t * g1.t);
        const double kscale = k0 + k1;
        worst_d = std::max({worst_d, std::abs(out.dissipated - analytic) / kscale,
                            std::abs(out.dissipated - (k0 - k1)) / kscale});
        min_d = std::min(min_d, out.dissipated / kscale);
    }
    std::printf("%d random collisions (%d sliding): worst relative |dP| %.1e, |dL_q| %.1e, |dL_c| %.1e, "
                "g_n' %.1e, g_t' %.1e, |D - analytic| %.1e, min D/K %.1e\n",
                n, sliding, worst_p, worst_l, worst_lc, worst_gn, worst_gt, worst_d, min_d);
    EXPECT_GT(sliding, n / 10);       // both regimes are exercised
    EXPECT_LT(sliding, n - n / 10);
    EXPECT_LT(worst_p, 1e-14);
    EXPECT_LT(worst_l, 1e-14);
    EXPECT_LT(worst_lc, 1e-14);
    EXPECT_LT(worst_gn, 1e-13);
    EXPECT_LT(worst_gt, 1e-13);
    EXPECT_LT(worst_d, 1e-13);
    EXPECT_GE(min_d, -1e-12);
}

// Sticking (mu so large the Coulomb limit is never reached): g_t' = -beta0 g_t exactly as the
// rule states, and the impulse is J_t = -(1 + beta0) m_t g_t.
TEST(HardRules, StickingReversesTangentialSlipByBeta0) {
    Rng rng(7);
    for (int k = 0; k < 1000; ++k) {
        Pair p = random_pair(rng);
        p.walton.mu = 1e6;
        const Slip g0 = slip(p.i, p.j, p.nx, p.ny);
        const CollisionOutcome out = collide_grains(p.i, p.j, p.nx, p.ny, p.e, p.walton);
        const Slip g1 = slip(p.i, p.j, p.nx, p.ny);
        EXPECT_FALSE(out.sliding);
        EXPECT_NEAR(g1.t, -p.walton.beta0 * g0.t, 1e-13 * (std::abs(g0.n) + std::abs(g0.t)));
    }
}

// Sliding (mu small): |J_t| = mu J_n, measured from grain i's momentum and spin changes, and
// g_t' = -beta g_t with beta in [-1, beta0): for beta0 <= 0 the slip keeps its sign or stops;
// for beta0 > 0 it may reverse, but by less than the sticking value beta0 |g_t|.
TEST(HardRules, SlidingAppliesTheCoulombLimit) {
    Rng rng(8);
    int checked = 0;
    for (int k = 0; k < 2000; ++k) {
        Pair p = random_pair(rng);
        p.walton.mu = rng.uniform(0.0, 0.05);
        const GrainKinematics i0 = p.i;
        const Slip g0 = slip(p.i, p.j, p.nx, p.ny);
        const CollisionOutcome out = collide_grains(p.i, p.j, p.nx, p.ny, p.e, p.walton);
        if (!out.sliding) continue;
        ++checked;
        const Slip g1 = slip(p.i, p.j, p.nx, p.ny);
        const double jx = i0.mass * (p.i.vx - i0.vx), jy = i0.mass * (p.i.vy - i0.vy);
        const double j_n = jx * p.nx + jy * p.ny, j_t = -jx * p.ny + jy * p.nx;
        const double scale = i0.mass * (std::abs(g0.n) + std::abs(g0.t));
        EXPECT_NEAR(j_n, (1 + p.e) * -g0.n / (1 / i0.mass + 1 / p.j.mass), 1e-13 * scale);
        EXPECT_NEAR(std::abs(j_t), p.walton.mu * j_n, 1e-13 * scale);
        EXPECT_LE(j_t * g0.t, 0.0);   // opposes the slip
        // The spin change carries the same impulse: w_i' - w_i = -R_i J_t / I_i.
        EXPECT_NEAR(p.i.omega - i0.omega, -i0.radius * j_t / i0.inertia, 1e-12 * (1 + std::abs(i0.omega)));
        const double ratio = g1.t / g0.t;   // = -beta
        EXPECT_LE(ratio, 1.0 + 1e-12);
        EXPECT_GT(ratio, -p.walton.beta0 - 1e-12);
        if (p.walton.beta0 <= 0.0) { EXPECT_GE(ratio, -1e-12); }
    }
    EXPECT_GT(checked, 500);
}

// mu = 0 or beta0 = -1: a smooth collision; spins bit for bit, g_t to rounding.
TEST(HardRules, SmoothLimitsLeaveSpinAndTangentialSlip) {
    Rng rng(9);
    for (const WaltonParams w : {WaltonParams{0.0, 0.3}, WaltonParams{0.7, -1.0}, WaltonParams{}}) {
        for (int k = 0; k < 1000; ++k) {
            Pair p = random_pair(rng);
            p.walton = w;
            const GrainKinematics i0 = p.i, j0 = p.j;
            const Slip g0 = slip(p.i, p.j, p.nx, p.ny);
            collide_grains(p.i, p.j, p.nx, p.ny, p.e, p.walton);
            EXPECT_EQ(p.i.omega, i0.omega);
            EXPECT_EQ(p.j.omega, j0.omega);
            EXPECT_NEAR(slip(p.i, p.j, p.nx, p.ny).t, g0.t, 1e-14 * (std::abs(g0.n) + std::abs(g0.t)));
        }
    }
}

TEST(HardRules, NonApproachingPairsAreLeftAlone) {
    Rng rng(10);
    for (int k = 0; k < 100; ++k) {
        Pair p = random_pair(rng);
        // Reverse the normal: the pair now separates (g_n > 0); then make g_n exactly 0.
        for (int variant = 0; variant < 2; ++variant) {
            GrainKinematics i = p.i, j = p.j;
            if (variant == 1) {
                i.vx = j.vx = 0.3;
                i.vy = j.vy = -0.2;
            }
            const GrainKinematics i0 = i, j0 = j;
            const CollisionOutcome out = collide_grains(i, j, -p.nx, -p.ny, p.e, p.walton);
            EXPECT_EQ(out.dissipated, 0.0);
            EXPECT_EQ(out.work_base, 0.0);
            EXPECT_EQ(out.normal_speed, 0.0);
            EXPECT_FALSE(out.sliding);
            EXPECT_EQ(i.vx, i0.vx); EXPECT_EQ(i.vy, i0.vy); EXPECT_EQ(i.omega, i0.omega);
            EXPECT_EQ(j.vx, j0.vx); EXPECT_EQ(j.vy, j0.vy); EXPECT_EQ(j.omega, j0.omega);
            EXPECT_LE(approach_speed(i0, j0, -p.nx, -p.ny), 0.0);
        }
        // A grain moving away from the base (or with it) is not hit.
        GrainKinematics g = p.i;
        g.vx = 0.4;
        g.vy = 1.0;
        const GrainKinematics g0 = g;
        for (double ub : {1.0, 0.5}) {
            const CollisionOutcome out = collide_with_base(g, 0.0, 1.0, ub, p.e, p.walton);
            EXPECT_EQ(out.dissipated, 0.0);
            EXPECT_EQ(out.work_base, 0.0);
            EXPECT_EQ(out.normal_speed, 0.0);
            EXPECT_EQ(g.vx, g0.vx); EXPECT_EQ(g.vy, g0.vy); EXPECT_EQ(g.omega, g0.omega);
        }
    }
}

// Base collisions (m_j = infinity, no base spin, base contact point moving with (0, u_b)): the
// same rule in the base frame (m* = m, 1/m_t = 1/m + R^2/I), the grain's angular momentum about
// the contact point conserved, the work u_b J_y with J_y = m (v_y' - v_y), and the booking
// identity K_after - K_before = work - dissipated with K evaluated here.
TEST(HardRules, RandomBaseCollisionsFollowTheRuleInTheBaseFrame) {
    Rng rng(54321);
    const int n = 100000;
    double worst_lc = 0, worst_gn = 0, worst_gt = 0, worst_d = 0, worst_w = 0, worst_book = 0, min_d = 0;
    for (int k = 0; k < n; ++k) {
        GrainKinematics g = random_grain(rng);
        const double a = rng.uniform(0, 2 * kPi), nx = std::cos(a), ny = std::sin(a);
        const double ub = rng.uniform(-3, 3), e = rng.uniform(0, 1);
        const WaltonParams w{rng.uniform(0, 1), rng.uniform(-1, 1)};
        const Slip g0 = slip_base(g, nx, ny, ub);
        if (!(g0.n < 0.0)) {
            --k;
            continue;
        }
        const GrainKinematics b = g;
        const double cx = rng.uniform(-5, 5), cy = rng.uniform(-5, 5);
        const double x = cx + g.radius * nx, y = cy + g.radius * ny;
        const double lc = angular_momentum(g, x, y, cx, cy);
        const CollisionOutcome out = collide_with_base(g, nx, ny, ub, e, w);
        const Slip g1 = slip_base(g, nx, ny, ub);
        const double m_t = 1.0 / (1.0 / b.mass + b.radius * b.radius / b.inertia);
        const double gscale = std::abs(g0.n) + std::abs(g0.t);
        const double kscale = kinetic(b) + kinetic(g) + b.mass * ub * ub;

        EXPECT_EQ(out.normal_speed, -g0.n);
        EXPECT_EQ(out.normal_speed, approach_speed_base(b, nx, ny, ub));
        worst_lc = std::max(worst_lc, std::abs(angular_momentum(g, x, y, cx, cy) - lc) /
                                          (b.mass * b.radius * (std::hypot(b.vx, b.vy) + std::abs(ub)) + b.inertia * std::abs(b.omega)));
        worst_gn = std::max(worst_gn, std::abs(g1.n + e * g0.n) / gscale);
        worst_gt = std::max(worst_gt, std::abs(g1.t + effective_beta(w.beta0, w.mu, e, b.mass, m_t, g0) * g0.t) / gscale);
        const double analytic = 0.5 * b.mass * (1 - e * e) * g0.n * g0.n + 0.5 * m_t * (g0.t * g0.t - g1.t * g1.t);
        worst_d = std::max(worst_d, std::abs(out.dissipated - analytic) / kscale);
        worst_w = std::max(worst_w, std::abs(out.work_base - ub * b.mass * (g.vy - b.vy)) / kscale);
        worst_book = std::max(worst_book, std::abs(kinetic(g) - kinetic(b) - (out.work_base - out.dissipated)) / kscale);
        min_d = std::min(min_d, out.dissipated / kscale);
    }
    std::printf("%d random base collisions: worst relative |dL_c| %.1e, g_n' %.1e, g_t' %.1e, "
                "|D - analytic| %.1e, |W - u_b m dv_y| %.1e, booking %.1e, min D/K %.1e\n",
                n, worst_lc, worst_gn, worst_gt, worst_d, worst_w, worst_book, min_d);
    EXPECT_LT(worst_lc, 1e-14);
    EXPECT_LT(worst_gn, 1e-13);
    EXPECT_LT(worst_gt, 1e-13);
    EXPECT_LT(worst_d, 1e-13);
    EXPECT_LT(worst_w, 1e-13);
    EXPECT_LT(worst_book, 1e-13);
    EXPECT_GE(min_d, -1e-12);
}

// e = 1, smooth, moving base: the relative normal velocity reverses in the base frame, the
// tangential velocity and the spin stay, nothing is dissipated, and all of the base's work goes
// into the grain's kinetic energy (a paddle stroke).
TEST(HardRules, ElasticSmoothBaseCollisionReflectsInTheBaseFrame) {
    Rng rng(11);
    for (int k = 0; k < 1000; ++k) {
        GrainKinematics g = random_grain(rng);
        const double a = rng.uniform(0.1 * kPi, 0.9 * kPi), nx = std::cos(a), ny = std::sin(a);
        const double ub = rng.uniform(-3, 3);
        if (!(slip_base(g, nx, ny, ub).n < 0.0)) continue;
        const GrainKinematics b = g;
        const CollisionOutcome out = collide_with_base(g, nx, ny, ub, 1.0, WaltonParams{0.0, 0.3});
        const double un0 = b.vx * nx + (b.vy - ub) * ny, un1 = g.vx * nx + (g.vy - ub) * ny;
        const double ut0 = -b.vx * ny + b.vy * nx, ut1 = -g.vx * ny + g.vy * nx;
        const double scale = std::hypot(b.vx, b.vy) + std::abs(ub);
        EXPECT_NEAR(un1, -un0, 1e-14 * scale);
        EXPECT_NEAR(ut1, ut0, 1e-14 * scale);
        EXPECT_EQ(g.omega, b.omega);
        const double kscale = kinetic(b) + kinetic(g);
        EXPECT_NEAR(out.dissipated, 0.0, 1e-14 * kscale);
        EXPECT_NEAR(out.work_base, kinetic(g) - kinetic(b), 1e-14 * kscale);
    }
}

// A disk (sigma = 1, m = 1, I = 1/8, R = 1/2) dropped again and again on a fixed flat base
// (n = (0, 1), t = (-1, 0), u_b = 0): before each collision v_y is reset to -v0.  With
// g_t = v.t - R w = -v_x - R w and J_n = (1 + e) m v0 each collision maps, by the rule,
//   sticking, (1 + beta0) m_t |g_t| <= mu J_n:  g_t -> -beta0 g_t,
//   sliding otherwise:                          g_t -> g_t - sgn(g_t) mu J_n / m_t,
// with m_t = 1 / (1/m + R^2/I) = m/3.  The impulse acts at the contact point, so the angular
// momentum about it, L = -m R v_x + I w, is the same after every collision (resetting v_y does
// not change it); with g_t this fixes v_x = -(L R + I g_t) / (m R^2 + I).  For |beta0| < 1 the
// slip decays geometrically to 0, rolling without slip v_x = -R w, at
// v_x = -L R / (m R^2 + I) (2/3 of v_x0 when w0 = 0: the billiard-ball result).
TEST(HardRules, RepeatedBaseCollisionsConvergeToRolling) {
    const double m = 1.0, R = 0.5, I = m * 4 * R * R / 8, e = 0.1, v0 = 1.0, mu = 0.5;
    const double m_t = 1.0 / (1.0 / m + R * R / I), j_n = (1 + e) * m * v0;
    for (double beta0 : {-0.5, 0.0, 0.3, 0.9, 1.0, -1.0}) {
        // (v_x0, w0): a slide then sticking, and a start that sticks at once for most beta0.
        for (const auto& start : {std::array<double, 2>{2.0, 0.0}, std::array<double, 2>{-0.4, 3.0}}) {
            GrainKinematics g{start[0], -v0, start[1], m, I, R};
            const double L = -m * R * g.vx + I * g.omega;
            double g_t = -g.vx - R * g.omega;
            const double g_t0 = g_t;
            bool stuck_once = false;
            for (int k = 0; k < 400; ++k) {
                g.vy = -v0;
                const CollisionOutcome out = collide_with_base(g, 0.0, 1.0, 0.0, e, WaltonParams{mu, beta0});
                const bool sticks = (1 + beta0) * m_t * std::abs(g_t) <= mu * j_n;
                EXPECT_EQ(out.sliding, !sticks) << "beta0 " << beta0 << " collision " << k;
                g_t = sticks ? -beta0 * g_t : g_t - std::copysign(mu * j_n / m_t, g_t);
                stuck_once |= sticks;
                const double tol = 1e-13 * (std::abs(start[0]) + std::abs(start[1]));
                ASSERT_NEAR(-g.vx - R * g.omega, g_t, tol) << "beta0 " << beta0 << " collision " << k;
                ASSERT_NEAR(g.vx, -(L * R + I * g_t) / (m * R * R + I), tol) << "beta0 " << beta0 << " collision " << k;
                ASSERT_NEAR(-m * R * g.vx + I * g.omega, L, tol);
                EXPECT_NEAR(g.vy, e * v0, 1e-15);
            }
            EXPECT_TRUE(stuck_once);
            const double tol = 1e-12 * (std::abs(start[0]) + std::abs(start[1]));
            if (std::abs(beta0) < 1.0) {
                EXPECT_NEAR(g.vx, -R * g.omega, tol) << "beta0 " << beta0 << ": rolling without slip";
                EXPECT_NEAR(g.vx, -L * R / (m * R * R + I), tol);
                if (start[1] == 0.0) { EXPECT_NEAR(g.vx, 2.0 / 3.0 * start[0], tol); }
            } else if (beta0 == 1.0) {
                EXPECT_GT(std::abs(g_t), 0.1);   // perfectly rough: the slip never decays
            } else {
                EXPECT_EQ(g_t, g_t0);             // smooth: nothing changes tangentially
                EXPECT_EQ(g.omega, start[1]);
                EXPECT_EQ(g.vx, start[0]);
            }
        }
    }
}

}  // namespace
