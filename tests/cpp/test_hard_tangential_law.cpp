// The soft tangential rule of the event-driven engine (hard.tangential = "soft",
// hard/tangential_law.hpp, hard/collision_rules.hpp) against the exact binary soft collision
// (core/soft_collision.hpp) solved afresh, and the rule's conservation laws and energy sign.
// The interpolation errors and the construction time are printed (they are the numbers quoted in
// hard/tangential_law.hpp and the report of this change).
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/contact_laws.hpp"
#include "core/scene.hpp"
#include "core/soft_collision.hpp"
#include "hard/collision_rules.hpp"
#include "hard/restitution_law.hpp"
#include "hard/tangential_law.hpp"

namespace {

using sawflow::core::Scene;
using sawflow::core::SoftContactPair;
using sawflow::hard::GrainKinematics;
using sawflow::hard::RestitutionLaw;
using sawflow::hard::SlipTable;
using sawflow::hard::TangentialLaw;
using sawflow::hard::WaltonParams;

Scene soft_tangential_scene(const std::string& repulsion = "wca") {
    Scene s;
    s.contact.repulsion = repulsion;
    s.hard.restitution_law = "soft";
    s.hard.tangential = "soft";
    return s;
}

struct Tables {
    RestitutionLaw restitution;
    TangentialLaw tangential;
    explicit Tables(const Scene& s) : restitution(s), tangential(s, restitution) {}
};

// A grain of diameter d: m = d^2, I = m d^2 / 8 (shared/DESIGN.md, "The model").
GrainKinematics grain(double d, double vx, double vy, double omega) {
    const double m = d * d;
    return {vx, vy, omega, m, m * d * d / 8.0, 0.5 * d};
}

SoftContactPair pair_of(double di, double dj) {
    const GrainKinematics a = grain(di, 0, 0, 0), b = grain(dj, 0, 0, 0);
    return {a.mass * b.mass / (a.mass + b.mass),
            1.0 / a.mass + 1.0 / b.mass + a.radius * a.radius / a.inertia + b.radius * b.radius / b.inertia};
}

SoftContactPair base_pair_of(double d) {
    const GrainKinematics a = grain(d, 0, 0, 0);
    return {a.mass, 1.0 / a.mass + a.radius * a.radius / a.inertia};
}

// The slip after a fresh ODE solve of one collision.
double ode_slip_out(const Scene& s, double sigma, const SoftContactPair& p, double v_n, double slip) {
    const sawflow::core::ScaledContact c = sawflow::core::scaled_contact(s.contact);
    return sawflow::core::visit_contact_law(c, [&](const auto& law) {
        return sawflow::core::reference_collision_tangential(law, sigma, p, c.gamma_n, c.gamma_s, c.mu, v_n, {slip})
            .slip_out[0];
    });
}

// Random impacts over the table's range: the table's slip loss against a fresh ODE solve for the
// mean pair (the pair it was built for), as an error relative to the entry slip.
void check_against_ode(const std::string& repulsion, double tolerance) {
    const Scene s = soft_tangential_scene(repulsion);
    const auto t0 = std::chrono::steady_clock::now();
    const Tables t(s);
    const double build = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double d = 0.95, top = t.restitution.speeds().back();
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    double worst_gg = 0.0, worst_gb = 0.0;
    for (int trial = 0; trial < 40; ++trial) {
        const double v_n = 1e-2 * std::pow(std::min(top, 20.0) / 1e-2, u(rng));   // log-uniform
        const double slip = v_n * std::pow(10.0, -2.0 + 4.0 * u(rng));              // xi in [0.01, 100]
        const double gg = ode_slip_out(s, d, pair_of(d, d), v_n, slip);
        const double gb = ode_slip_out(s, 0.5 * (d + s.base.disk_diameter), base_pair_of(d), v_n, slip);
        const double tab_gg = slip - t.tangential.grain_grain().loss(v_n, slip);
        const double tab_gb = slip - t.tangential.grain_base().loss(v_n, slip);
        worst_gg = std::max(worst_gg, std::abs(tab_gg - gg) / slip);
        worst_gb = std::max(worst_gb, std::abs(tab_gb - gb) / slip);
        EXPECT_GE(gg, 0.0) << "the ODE reversed the slip";
        EXPECT_LE(gg, slip);
    }
    std::printf("%s: tangential tables built in %.2f s (%zu speeds x %d s points x 2 pairs); worst |slip_out "
                "table - ODE| / slip_in over 40 random impacts: grain-grain %.2e, grain-base %.2e\n",
                repulsion.c_str(), build, t.restitution.speeds().size(), TangentialLaw::kSPoints, worst_gg,
                worst_gb);
    EXPECT_LT(worst_gg, tolerance);
    EXPECT_LT(worst_gb, tolerance);
}

TEST(HardTangential, WcaTableAgreesWithTheOdeAtRandomImpacts) { check_against_ode("wca", 4e-3); }
TEST(HardTangential, LinearTableAgreesWithTheOdeAtRandomImpacts) { check_against_ode("linear", 3e-4); }

// The two limits of the ODE and the table: a slow slip decays on the viscous branch, by
// exp(-gamma_s t_c / m_t) (the Coulomb limit binds only where f_N is small, and can only weaken
// the force); a fast one slides throughout and loses the Coulomb integral mu Int |f_N| dt / m_t,
// which is at least mu |J_n| / m_t = mu (1 + e_n) m* v_n / m_t; the table reproduces it.
TEST(HardTangential, SlowSlipStopsAndFastSlipLosesTheCoulombImpulse) {
    const Scene s = soft_tangential_scene("linear");
    const Tables t(s);
    const double d = 0.95, v_n = 1.0;
    const SoftContactPair p = pair_of(d, d);
    const sawflow::core::ScaledContact c = sawflow::core::scaled_contact(s.contact);
    const auto r = sawflow::core::reference_collision_tangential(sawflow::core::LinearLaw{c.k}, d, p, c.gamma_n,
                                                                 c.gamma_s, c.mu, v_n, {1e-3, 1e3});
    // Viscous: the slip decays by exp(-gamma_s t_c / m_t) at most (the Coulomb limit, which binds
    // only where f_N is small, can only weaken the force), and for a slow slip nearly that.
    const double viscous = 1e-3 * std::exp(-c.gamma_s * r.normal.contact_time * p.inv_m_t);
    EXPECT_GE(r.slip_out[0], viscous * (1 - 1e-9));
    EXPECT_LT(r.slip_out[0], viscous * 1.001);
    // Sliding all the way: the loss is the Coulomb integral.
    EXPECT_NEAR(1e3 - r.slip_out[1], r.coulomb_loss, 1e-9 * 1e3);
    // Impulse-momentum: Int |f_N| dt >= |J_n| = m* (1 + e_n) v_n (f_N changes sign only near the exit,
    // where the damping pulls), so the Coulomb loss is at least mu (1 + e_n) v_n m* / m_t.
    EXPECT_GE(r.coulomb_loss, c.mu * (1.0 + r.normal.restitution) * v_n * p.m_red * p.inv_m_t * (1 - 1e-9));
    // The table's pure-sliding limit is for the mean pair (d = 0.95): the same pair here.
    EXPECT_NEAR(t.tangential.grain_grain().loss(v_n, 1e9), r.coulomb_loss, 1e-6 * r.coulomb_loss);
}

// Polydisperse pairs use the mean pair's table (hard/tangential_law.hpp): measured here for the
// extreme pairs of diameters 0.9 and 1.0, against the ODE of each pair itself.
TEST(HardTangential, PolydispersePairsUseTheMeanTableWithinAMeasuredError) {
    for (const std::string repulsion : {"wca", "linear"}) {
        const Scene s = soft_tangential_scene(repulsion);
        const Tables t(s);
        double worst = 0.0;
        for (const auto& [di, dj] : {std::pair{0.9, 0.9}, std::pair{0.9, 1.0}, std::pair{1.0, 1.0}})
            for (double v_n : {0.05, 0.5, 3.0})
                for (double xi : {0.05, 0.3, 1.0, 5.0}) {
                    const double slip = xi * v_n;
                    const double ode = ode_slip_out(s, 0.5 * (di + dj), pair_of(di, dj), v_n, slip);
                    worst = std::max(worst, std::abs(slip - t.tangential.grain_grain().loss(v_n, slip) - ode) / slip);
                }
        std::printf("%s: polydisperse pairs (0.9/0.9, 0.9/1.0, 1.0/1.0) with the mean pair's table: worst "
                    "|slip_out error| / slip_in = %.3e\n", repulsion.c_str(), worst);
        EXPECT_LT(worst, 0.05);
    }
}

// The rule itself on random polydisperse collisions: momentum and the angular momentum about the
// contact point conserved to rounding, the slip never reversed nor grown, the normal outcome
// -e_n g_n, and the kinetic energy never raised (friction only removes energy).
TEST(HardTangential, RuleConservesMomentaAndNeverRaisesEnergy) {
    const Scene s = soft_tangential_scene("wca");
    const Tables t(s);
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> u(-1.0, 1.0), dia(0.9, 1.0);
    WaltonParams rule;
    rule.soft = &t.tangential.grain_grain();
    double worst_p = 0.0, worst_l = 0.0;
    for (int trial = 0; trial < 2000; ++trial) {
        const double di = dia(rng), dj = dia(rng);
        GrainKinematics a = grain(di, 3 * u(rng), 3 * u(rng), 5 * u(rng));
        GrainKinematics b = grain(dj, 3 * u(rng), 3 * u(rng), 5 * u(rng));
        const double th = M_PI * u(rng), nx = std::cos(th), ny = std::sin(th);
        const double v_n = sawflow::hard::approach_speed(a, b, nx, ny);
        if (!(v_n > 0.0)) continue;
        const GrainKinematics a0 = a, b0 = b;
        const double e_n = t.restitution.grain_grain(v_n);
        const auto out = sawflow::hard::collide_grains(a, b, nx, ny, e_n, rule);
        const double scale = a.mass * 3 + b.mass * 3;
        const double px = a.mass * (a.vx - a0.vx) + b.mass * (b.vx - b0.vx);
        const double py = a.mass * (a.vy - a0.vy) + b.mass * (b.vy - b0.vy);
        worst_p = std::max(worst_p, std::hypot(px, py) / scale);
        // Angular momentum about the contact point c = r_j + R_j n (r_i = r_j + (R_i + R_j) n; take r_j = 0):
        // L = m_i (r_i - c) x v_i + I_i w_i + m_j (r_j - c) x v_j + I_j w_j.
        auto ang = [&](const GrainKinematics& p, const GrainKinematics& q) {
            const double rix = a.radius * nx, riy = a.radius * ny;       // r_i - c
            const double rjx = -b.radius * nx, rjy = -b.radius * ny;     // r_j - c
            return p.mass * (rix * p.vy - riy * p.vx) + p.inertia * p.omega + q.mass * (rjx * q.vy - rjy * q.vx) +
                   q.inertia * q.omega;
        };
        worst_l = std::max(worst_l, std::abs(ang(a, b) - ang(a0, b0)) / scale);
        const double tx = -ny, ty = nx;
        auto slip = [&](const GrainKinematics& p, const GrainKinematics& q) {
            return (p.vx - q.vx) * tx + (p.vy - q.vy) * ty - (p.radius * p.omega + q.radius * q.omega);
        };
        const double g0 = slip(a0, b0), g1 = slip(a, b);
        EXPECT_GE(g0 * g1, -1e-12 * g0 * g0) << "slip reversed";
        EXPECT_LE(std::abs(g1), std::abs(g0) * (1 + 1e-12) + 1e-14);
        EXPECT_NEAR(sawflow::hard::approach_speed(a, b, nx, ny), -e_n * v_n, 1e-12 * (1 + v_n));
        const double k0 = 0.5 * (a0.mass * (a0.vx * a0.vx + a0.vy * a0.vy) + a0.inertia * a0.omega * a0.omega +
                                 b0.mass * (b0.vx * b0.vx + b0.vy * b0.vy) + b0.inertia * b0.omega * b0.omega);
        EXPECT_GE(out.dissipated, -1e-13 * k0);
        EXPECT_GE(out.dissipated_tangential, -1e-13 * k0) << "friction created energy";
        EXPECT_GE(out.dissipated_normal, 0.0);
    }
    std::printf("soft tangential rule, 2000 random polydisperse collisions: worst momentum residual %.2e, "
                "angular momentum about the contact point %.2e (relative to m v)\n", worst_p, worst_l);
    EXPECT_LT(worst_p, 1e-14);
    EXPECT_LT(worst_l, 1e-14);
}

TEST(HardTangential, SceneRefusesSoftTangentialWithoutSoftRestitution) {
    Scene s;
    s.hard.tangential = "soft";
    EXPECT_THROW(s.hard.validate(), std::invalid_argument);
    s.hard.tangential = "stick";
    s.hard.restitution_law = "soft";
    EXPECT_THROW(s.hard.validate(), std::invalid_argument);
    s.hard.tangential = "soft";
    EXPECT_NO_THROW(s.hard.validate());
}

TEST(HardTangential, NoTransverseForceGivesSmoothCollisions) {
    Scene s = soft_tangential_scene("linear");
    s.contact.gamma_s = 0.0;
    const Tables t(s);
    EXPECT_TRUE(t.tangential.soft());
    EXPECT_TRUE(t.tangential.grain_grain().empty());
    EXPECT_EQ(t.tangential.grain_grain().loss(1.0, 1.0), 0.0);
}

}  // namespace
