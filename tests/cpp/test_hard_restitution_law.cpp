// Normal restitution laws of the event-driven engine (hard/restitution_law.hpp), each against an
// independent reference: hand-computed interpolation for the constant and table laws; direct
// calls of the ODE reference (core/soft_collision.hpp), the analytic spring-dashpot restitution
// and the WCA numbers quoted for the soft model for the "soft" law; and the refusals of input the
// law cannot serve.  The soft table's construction time and interpolation error are printed.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/contact_laws.hpp"
#include "core/scene.hpp"
#include "core/soft_collision.hpp"
#include "hard/restitution_law.hpp"

namespace {

using sawflow::core::LinearLaw;
using sawflow::core::Scene;
using sawflow::core::WcaLaw;
using sawflow::core::linear_spring_dashpot;
using sawflow::core::reference_collision;
using sawflow::hard::RestitutionLaw;

Scene soft_scene() {
    Scene s;
    s.hard.restitution_law = "soft";
    return s;
}

// The message of the std::invalid_argument that constructing a law from s throws ("" if none).
std::string refusal(const Scene& s) {
    try {
        RestitutionLaw law(s);
    } catch (const std::invalid_argument& e) {
        return e.what();
    }
    return "";
}

TEST(HardRestitution, ConstantLawIsTheSameForEverySpeed) {
    Scene s;
    s.hard.restitution = 0.7;
    const RestitutionLaw law(s);
    EXPECT_EQ(law.law(), "constant");
    EXPECT_TRUE(law.speeds().empty());
    for (double v : {0.0, 1e-6, 0.3, 5.0, 1e4}) {
        EXPECT_EQ(law.grain_grain(v), 0.7);
        EXPECT_EQ(law.grain_base(v), 0.7);
    }
}

// Points (0.5, 0.9), (2, 0.6), (4, 0.5): by hand, e(1.25) = 0.9 - 0.3 * 0.75 / 1.5 = 0.75,
// e(3) = 0.55, e(1) = 0.8; constant beyond the ends; the same table for both kinds of pair.
TEST(HardRestitution, TableIsLinearInSpeedAndConstantBeyondTheEnds) {
    Scene s;
    s.hard.restitution_law = "table";
    s.hard.restitution_speed = {0.5, 2.0, 4.0};
    s.hard.restitution_value = {0.9, 0.6, 0.5};
    const RestitutionLaw law(s);
    EXPECT_EQ(law.law(), "table");
    EXPECT_EQ(law.speeds(), s.hard.restitution_speed);
    const double cases[][2] = {{0.0, 0.9}, {0.25, 0.9}, {0.5, 0.9}, {1.0, 0.8},  {1.25, 0.75},
                               {2.0, 0.6}, {3.0, 0.55}, {4.0, 0.5}, {10.0, 0.5}, {1e9, 0.5}};
    for (const auto& c : cases) {
        EXPECT_NEAR(law.grain_grain(c[0]), c[1], 1e-15) << "v = " << c[0];
        EXPECT_NEAR(law.grain_base(c[0]), c[1], 1e-15) << "v = " << c[0];
    }
    // One point is a constant.
    s.hard.restitution_speed = {1.0};
    s.hard.restitution_value = {0.8};
    const RestitutionLaw one(s);
    for (double v : {0.0, 1.0, 7.0}) EXPECT_EQ(one.grain_grain(v), 0.8);
}

TEST(HardRestitution, RefusesBadTables) {
    Scene s;
    s.hard.restitution_law = "table";
    s.hard.restitution_speed = {1.0, 2.0};
    s.hard.restitution_value = {0.8};
    EXPECT_NE(refusal(s).find("hard.restitution"), std::string::npos) << refusal(s);
    s.hard.restitution_speed = {2.0, 1.0};
    s.hard.restitution_value = {0.8, 0.9};
    EXPECT_NE(refusal(s).find("speeds must increase"), std::string::npos) << refusal(s);
    s.hard.restitution_speed = {1.0, 2.0};
    s.hard.restitution_value = {0.8, 1.5};
    EXPECT_NE(refusal(s).find("hard.restitution[1] value"), std::string::npos) << refusal(s);
    s.hard.restitution_law = "magic";
    EXPECT_NE(refusal(s).find("hard.restitution_law"), std::string::npos) << refusal(s);
}

// The default scene's soft table (WCA, gamma_n = 5, mean diameter 0.95, base disks 0.33):
// at the grid points it is the reference itself; between them (log midpoints, the worst place
// for linear interpolation) it stays within 1e-3 of direct reference calls.
TEST(HardRestitution, SoftTableMatchesDirectReferenceCalls) {
    const Scene s = soft_scene();
    const auto t0 = std::chrono::steady_clock::now();
    const RestitutionLaw law(s);
    const double build_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double sigma = 0.95, m = sigma * sigma, sigma_b = 0.5 * (0.95 + 0.33);
    const auto& v = law.speeds();
    ASSERT_GE(v.size(), 2u);
    EXPECT_EQ(v.front(), RestitutionLaw::kSoftSpeedMin);
    // The grid stops where an undamped collision reaches the WCA min_distance 0.7 sigma_ij
    // (the soft engine's blow-up limit), here for the base pair: m v^2 / 2 = U(0.7 sigma_b).
    const double u_min = 4.0 * (std::pow(0.7, -12) - std::pow(0.7, -6)) + 1.0;
    EXPECT_NEAR(v.back(), std::sqrt(2.0 * u_min / m), 1e-12);
    std::printf("soft table: %zu speeds in [%g, %g], built in %.3f s\n", v.size(), v.front(),
                v.back(), build_s);
    for (std::size_t k = 0; k < v.size(); ++k) {
        EXPECT_NEAR(law.grain_grain(v[k]), reference_collision(WcaLaw{}, sigma, m / 2, 5.0, v[k]).restitution, 1e-13);
        EXPECT_NEAR(law.grain_base(v[k]), reference_collision(WcaLaw{}, sigma_b, m, 5.0, v[k]).restitution, 1e-13);
    }
    double worst_gg = 0.0, worst_gb = 0.0;
    for (std::size_t k = 0; k + 1 < v.size(); ++k) {
        const double mid = std::sqrt(v[k] * v[k + 1]);
        worst_gg = std::max(worst_gg, std::abs(law.grain_grain(mid) -
                                               reference_collision(WcaLaw{}, sigma, m / 2, 5.0, mid).restitution));
        worst_gb = std::max(worst_gb, std::abs(law.grain_base(mid) -
                                               reference_collision(WcaLaw{}, sigma_b, m, 5.0, mid).restitution));
    }
    std::printf("largest interpolation error at log midpoints: grain-grain %.2e, grain-base %.2e\n",
                worst_gg, worst_gb);
    EXPECT_LT(worst_gg, 1e-3);
    EXPECT_LT(worst_gb, 1e-3);
    // Constant beyond the ends.
    EXPECT_EQ(law.grain_grain(0.0), law.grain_grain_values().front());
    EXPECT_EQ(law.grain_grain(1e-9), law.grain_grain_values().front());
    EXPECT_EQ(law.grain_base(1e3), law.grain_base_values().back());
    EXPECT_EQ(law.grain_grain(v.back() * 2.0), law.grain_grain_values().back());
    // WCA stiffens with speed (shared/DESIGN.md, "References"): e_n rises monotonically, and the
    // heavier base pair (eta halves) always rebounds better.
    for (std::size_t k = 0; k < v.size(); ++k) {
        if (k > 0) { EXPECT_GT(law.grain_grain_values()[k], law.grain_grain_values()[k - 1]); }
        EXPECT_GT(law.grain_base_values()[k], law.grain_grain_values()[k]);
    }
}

// The WCA, gamma_n = 5 numbers quoted for unit grains (m_red = 1/2; base disk 0.33, m_red = 1),
// to their last digit, through the reference; and the engine's table at its mean diameter 0.95
// against the same reference there (the WCA restitution depends on sigma: epsilon is fixed).
TEST(HardRestitution, SoftLawReproducesQuotedWcaNumbers) {
    const double speeds[] = {0.01, 0.1, 1.0, 10.0};
    const double grain[] = {0.1902, 0.1948, 0.2407, 0.5461};
    const double base[] = {0.493, 0.502, 0.571, 0.811};
    const RestitutionLaw law(soft_scene());
    const double sigma = 0.95, m = sigma * sigma, sigma_b = 0.5 * (0.95 + 0.33);
    std::printf("%6s %10s %10s | mean grain 0.95: %10s %10s\n", "v_n", "e unit", "e_base unit", "table", "table_base");
    for (int k = 0; k < 4; ++k) {
        const double e = reference_collision(WcaLaw{}, 1.0, 0.5, 5.0, speeds[k]).restitution;
        const double eb = reference_collision(WcaLaw{}, 0.5 * (1.0 + 0.33), 1.0, 5.0, speeds[k]).restitution;
        std::printf("%6g %10.6f %10.6f | %27.6f %10.6f\n", speeds[k], e, eb, law.grain_grain(speeds[k]),
                    law.grain_base(speeds[k]));
        EXPECT_NEAR(e, grain[k], 0.5e-4) << "v = " << speeds[k];
        EXPECT_NEAR(eb, base[k], 0.5e-3) << "v = " << speeds[k];
        EXPECT_NEAR(law.grain_grain(speeds[k]),
                    reference_collision(WcaLaw{}, sigma, m / 2, 5.0, speeds[k]).restitution, 1e-3);
        EXPECT_NEAR(law.grain_base(speeds[k]),
                    reference_collision(WcaLaw{}, sigma_b, m, 5.0, speeds[k]).restitution, 1e-3);
    }
}

// The linear contact law is a linear ODE: e_n is the analytic spring-dashpot value at every
// speed (shared/DESIGN.md, "References"), and the grid stops where an undamped collision
// reaches half a diameter, (sigma_ij / 2) sqrt(k / m_red), for the base pair.
TEST(HardRestitution, SoftLinearLawIsTheAnalyticSpringDashpot) {
    Scene s = soft_scene();
    s.contact.repulsion = "linear";
    s.contact.k = 1000.0;
    s.contact.gamma_n = 5.0;
    const RestitutionLaw law(s);
    const double m = 0.95 * 0.95, sigma_b = 0.5 * (0.95 + 0.33);
    const double e_gg = linear_spring_dashpot(1000.0, m / 2, 5.0, 1.0).restitution;
    const double e_gb = linear_spring_dashpot(1000.0, m, 5.0, 1.0).restitution;
    EXPECT_NEAR(law.speeds().back(), 0.5 * sigma_b * std::sqrt(1000.0 / m), 1e-12);
    for (double v : law.speeds()) {
        EXPECT_NEAR(law.grain_grain(v), e_gg, 1e-8) << "v = " << v;
        EXPECT_NEAR(law.grain_base(v), e_gb, 1e-8) << "v = " << v;
    }
    EXPECT_NEAR(law.grain_grain(50.0), e_gg, 1e-8);
}

// gamma_n = 0: the soft contact is elastic; the table holds 1 up to the ODE tolerance and never
// more (e_n > 1 would create energy).
TEST(HardRestitution, ElasticSoftLawIsOneAndNeverMore) {
    Scene s = soft_scene();
    s.contact.gamma_n = 0.0;
    const RestitutionLaw law(s);
    for (std::size_t k = 0; k < law.speeds().size(); ++k) {
        EXPECT_LE(law.grain_grain_values()[k], 1.0);
        EXPECT_LE(law.grain_base_values()[k], 1.0);
        EXPECT_NEAR(law.grain_grain_values()[k], 1.0, 1e-9);
        EXPECT_NEAR(law.grain_base_values()[k], 1.0, 1e-9);
    }
}

TEST(HardRestitution, SoftLawWithoutBaseHasNoBaseValues) {
    Scene s = soft_scene();
    s.base.kind = "none";
    const RestitutionLaw law(s);
    EXPECT_TRUE(law.grain_base_values().empty());
    EXPECT_EQ(law.grain_grain_values().size(), law.speeds().size());
    EXPECT_THROW(law.grain_base(1.0), std::logic_error);
}

// A contact that (nearly) does not rebound is refused at once, naming contact.gamma_n, instead
// of marching the ODE to its time limit.  Critical damping of the grain-grain pair at low speed:
// 2 sqrt(k m_red) with k = 57.146 / 0.95^2 and m_red = 0.95^2 / 2, i.e. 2 sqrt(28.573) = 10.69.
TEST(HardRestitution, SoftLawRefusesOverdampedContacts) {
    Scene s = soft_scene();
    const double critical = 2.0 * std::sqrt(WcaLaw{}.stiffness(0.95) * 0.95 * 0.95 / 2);
    for (double gamma : {1e4, 2.0 * critical, critical, 0.99 * critical}) {
        s.contact.gamma_n = gamma;
        const std::string msg = refusal(s);
        EXPECT_NE(msg.find("contact.gamma_n"), std::string::npos) << "gamma_n = " << gamma << ": " << msg;
        EXPECT_NE(msg.find("critical damping"), std::string::npos) << msg;
    }
    std::printf("refusal: %s\n", refusal(s).c_str());
    // Below the refusal the table is built: at the slowest speed it is the linear limit
    // (zeta = 0.9: e = exp(-pi 0.9 / sqrt(0.19)) = 1.5e-3), WCA's stiffening raising it slightly.
    s.contact.gamma_n = 0.9 * critical;
    const RestitutionLaw law(s);
    const double e_lin = linear_spring_dashpot(WcaLaw{}.stiffness(0.95), 0.95 * 0.95 / 2, s.contact.gamma_n, 1.0).restitution;
    EXPECT_NEAR(e_lin, 1.5e-3, 0.05e-3);
    EXPECT_GT(law.grain_grain(1e-3), e_lin);
    EXPECT_LT(law.grain_grain(1e-3), 1.01 * e_lin);
    // A linear contact so soft that even the slowest collision goes past half a diameter.
    Scene soft = soft_scene();
    soft.contact.repulsion = "linear";
    soft.contact.k = 1e-6;
    soft.contact.gamma_n = 0.0;
    EXPECT_NE(refusal(soft).find("contact.k"), std::string::npos) << refusal(soft);
}

}  // namespace
