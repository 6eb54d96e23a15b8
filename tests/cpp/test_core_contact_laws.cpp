// The shared contact model: the laws (core/contact_laws.hpp), the parsing of contact.repulsion
// and the dispatch on it, and the exact collision reference (core/soft_collision.hpp), tested
// against independent references: finite differences of the
// stated energies, the analytic spring-dashpot collision, and the restitution values quoted in
// shared/DESIGN.md ("References to test against").
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#include "core/contact_laws.hpp"
#include "core/scene.hpp"
#include "core/soft_collision.hpp"

namespace {

using sawflow::core::ContactLawKind;
using sawflow::core::LinearLaw;
using sawflow::core::WcaLaw;
using sawflow::core::linear_spring_dashpot;
using sawflow::core::reference_collision;

template <class Law>
double energy_at(const Law& law, double r, double sigma) {
    double u = 0.0;
    law.magnitude(r, sigma, u);
    return u;
}

template <class Law>
double force_at(const Law& law, double r, double sigma) {
    double u = 0.0;
    return law.magnitude(r, sigma, u);
}

// Effective diameters met in the scenes: grain-grain pairs of diameters in [0.9, 1] and
// grain-base pairs (base disks of diameter 0.33).
const std::vector<double> kSigmas = {1.0, 0.95, 0.9, (1.0 + 0.33) / 2, (0.9 + 0.33) / 2};

// f = -dU/dr by a central difference at many r in (min_distance, range).  Truncation error is
// h^2 U'''/6 and rounding eps U / h; with h = 1e-6 sigma both stay below 1e-7 relative to the
// force scale |f| + |U|/sigma + 1 over the whole interval (U <= 250 at r = 0.7 sigma).
template <class Law>
void check_force_is_minus_gradient(const Law& law) {
    for (double sigma : kSigmas) {
        const double r0 = law.min_distance(sigma), r1 = law.range(sigma);
        const int n = 400;
        for (int i = 1; i < n; ++i) {
            const double r = r0 + (r1 - r0) * i / n;
            const double h = 1e-6 * sigma;
            const double fd = -(energy_at(law, r + h, sigma) - energy_at(law, r - h, sigma)) / (2 * h);
            const double f = force_at(law, r, sigma);
            const double scale = std::abs(f) + std::abs(energy_at(law, r, sigma)) / sigma + 1.0;
            ASSERT_NEAR(f, fd, 1e-7 * scale) << "sigma = " << sigma << ", r = " << r;
            ASSERT_GT(f, 0.0) << "repulsive inside the range: sigma = " << sigma << ", r = " << r;
        }
    }
}

// At the cut both force and energy vanish, and they go to zero continuously: just inside the
// cut (r = range (1 - d)) the force is ~ k * range * d and the energy ~ k * (range d)^2 / 2,
// k = U''(range), so both fall linearly resp. quadratically with d.  k is passed in (computed
// independently of Law::stiffness, which is tested on its own below).  The energy is evaluated
// as 4 (s^12 - s^6) + 1, which cancels to ~1e-16 absolute, hence the rounding term.
template <class Law>
void check_vanishes_at_cut(const Law& law, double (*exact_k)(double)) {
    for (double sigma : kSigmas) {
        const double rc = law.range(sigma);
        const double k = exact_k(sigma);
        EXPECT_NEAR(force_at(law, rc, sigma), 0.0, 1e-12 * k * rc) << "sigma = " << sigma;
        EXPECT_NEAR(energy_at(law, rc, sigma), 0.0, 1e-12) << "sigma = " << sigma;
        for (double d : {1e-3, 1e-5, 1e-7}) {
            const double x = rc * d;
            const double f = force_at(law, rc - x, sigma);
            const double u = energy_at(law, rc - x, sigma);
            EXPECT_NEAR(f / (k * x), 1.0, 20 * d + 1e-7) << "sigma = " << sigma << ", d = " << d;
            EXPECT_NEAR(u / (0.5 * k * x * x), 1.0, 20 * d + 1e-14 / (0.5 * k * x * x))
                << "sigma = " << sigma << ", d = " << d;
        }
    }
}

TEST(ContactLaws, WcaForceIsMinusEnergyGradient) { check_force_is_minus_gradient(WcaLaw{}); }
TEST(ContactLaws, LinearForceIsMinusEnergyGradient) {
    check_force_is_minus_gradient(LinearLaw{});
    check_force_is_minus_gradient(LinearLaw{57.0});
}
// U''(2^(1/6) sigma) = 72 2^(-1/3) / sigma^2 for the WCA potential (epsilon = 1).
double wca_exact_stiffness(double sigma) { return 72.0 / std::cbrt(2.0) / (sigma * sigma); }
double linear_1000_stiffness(double) { return 1000.0; }

TEST(ContactLaws, WcaVanishesContinuouslyAtCut) {
    check_vanishes_at_cut(WcaLaw{}, wca_exact_stiffness);
}
TEST(ContactLaws, LinearVanishesContinuouslyAtCut) {
    check_vanishes_at_cut(LinearLaw{}, linear_1000_stiffness);
}

TEST(ContactLaws, RangesAndMinimumDistances) {
    const WcaLaw w;
    const LinearLaw l;
    for (double sigma : kSigmas) {
        EXPECT_NEAR(w.range(sigma), std::pow(2.0, 1.0 / 6.0) * sigma, 1e-15);
        EXPECT_DOUBLE_EQ(l.range(sigma), sigma);
        EXPECT_LT(w.min_distance(sigma), w.range(sigma));
        EXPECT_LT(l.min_distance(sigma), l.range(sigma));
        // The header's claim: deeper than 0.7 sigma the WCA pair energy exceeds 250.
        EXPECT_GT(energy_at(w, w.min_distance(sigma), sigma), 250.0);
    }
}

// contact.repulsion is parsed in one place: the two names map to their kinds and back, anything
// else (case and spelling included) is refused naming the field, and Contact::validate() refuses
// through the same parser.
TEST(ContactLaws, RepulsionNamesParseToKinds) {
    using sawflow::core::contact_law_kind;
    using sawflow::core::contact_law_name;
    EXPECT_EQ(contact_law_kind("wca"), ContactLawKind::wca);
    EXPECT_EQ(contact_law_kind("linear"), ContactLawKind::linear);
    EXPECT_STREQ(contact_law_name(ContactLawKind::wca), "wca");
    EXPECT_STREQ(contact_law_name(ContactLawKind::linear), "linear");
    for (const char* bad : {"", "WCA", "Linear", "hertz", "wca "}) {
        try {
            contact_law_kind(bad);
            ADD_FAILURE() << "'" << bad << "' was accepted";
        } catch (const std::invalid_argument& e) {
            EXPECT_EQ(std::string(e.what()),
                      "contact.repulsion = \"" + std::string(bad) + "\" is not one of \"wca\", \"linear\"");
        }
        sawflow::core::Contact c;
        c.repulsion = bad;
        EXPECT_THROW(c.validate(), std::invalid_argument) << bad;
    }
}

// visit_contact_law hands f the evaluator of the chosen law, with the scene's k for the linear one.
TEST(ContactLaws, VisitHandsTheChosenEvaluator) {
    using sawflow::core::visit_contact_law;
    auto name_of = [](const auto& law) {
        return std::is_same_v<std::decay_t<decltype(law)>, WcaLaw> ? std::string("wca") : std::string("linear");
    };
    EXPECT_EQ(visit_contact_law(ContactLawKind::wca, 123.0, name_of), "wca");
    EXPECT_EQ(visit_contact_law(ContactLawKind::linear, 123.0, name_of), "linear");
    auto stiffness = [](const auto& law) { return law.stiffness(1.0); };
    EXPECT_EQ(visit_contact_law(ContactLawKind::linear, 123.0, stiffness), 123.0);
    EXPECT_EQ(visit_contact_law(ContactLawKind::wca, 123.0, stiffness), WcaLaw{}.stiffness(1.0));
    sawflow::core::Contact c;
    EXPECT_EQ(visit_contact_law(c, name_of), "wca");   // the default
    c.repulsion = "linear";
    c.k = 250.0;
    EXPECT_EQ(visit_contact_law(c, stiffness), 250.0);
    c.repulsion = "hertz";
    EXPECT_THROW(visit_contact_law(c, stiffness), std::invalid_argument);
}

// WcaLaw::stiffness is U''(range).  The WCA formula is analytic across the cut, so the central
// second difference of the (uncut) formula at the cut and -df/dr by a central difference both
// measure it; h = 1e-4 sigma gives truncation h^2 U''''/12 ~ 1e-6 relative and rounding
// eps / h^2 ~ 1e-8 (U ~ 0 there).
TEST(ContactLaws, WcaStiffnessIsSecondDerivativeAtCut) {
    const WcaLaw law;
    for (double sigma : kSigmas) {
        const double rc = law.range(sigma), h = 1e-4 * sigma;
        const double d2u = (energy_at(law, rc + h, sigma) - 2 * energy_at(law, rc, sigma) +
                            energy_at(law, rc - h, sigma)) / (h * h);
        const double dfdr = -(force_at(law, rc + h, sigma) - force_at(law, rc - h, sigma)) / (2 * h);
        // Analytic: U''(r) = 4 [156 sigma^12 / r^14 - 42 sigma^6 / r^8] = 72 2^(-1/3) / sigma^2
        // at the cut.  The header's constant must carry its stated precision (10 digits).
        const double exact = 4.0 * (156.0 * std::pow(sigma / rc, 12) - 42.0 * std::pow(sigma / rc, 6)) / (rc * rc);
        EXPECT_NEAR(exact / wca_exact_stiffness(sigma), 1.0, 1e-12);
        EXPECT_NEAR(law.stiffness(sigma) / exact, 1.0, 1e-9)
            << "sigma = " << sigma << ": WcaLaw::stiffness = " << law.stiffness(sigma)
            << ", U''(cut) = " << exact;
        EXPECT_NEAR(law.stiffness(sigma) / d2u, 1.0, 1e-5) << "sigma = " << sigma;
        EXPECT_NEAR(law.stiffness(sigma) / dfdr, 1.0, 1e-5) << "sigma = " << sigma;
    }
    // shared/DESIGN.md: k ~ 57.15 for unit grains.
    EXPECT_NEAR(law.stiffness(1.0), 57.15, 0.005);
    EXPECT_NEAR(LinearLaw{}.stiffness(1.0), 1000.0, 0.0);
}

// The reference integrator reproduces the analytic linear spring-dashpot collision
// (e = exp(-pi eta / omega), t_c = pi / omega, eta = gamma / (2 m_red),
// omega = sqrt(k / m_red - eta^2)) to 1e-8: this validates the reference itself.
TEST(SoftCollisionReference, ReproducesAnalyticSpringDashpot) {
    std::printf("%8s %6s %6s %8s %14s %12s %12s\n", "k", "m_red", "gamma", "v_in", "e_analytic",
                "|de|", "|dt_c|/t_c");
    for (double k : {57.14623677, 1000.0, 1e5}) {
        for (double m_red : {0.5, 0.81 / 2, 1.0}) {
            for (double gamma : {0.0, 1.0, 5.0, 20.0}) {
                if (k / m_red <= std::pow(gamma / (2 * m_red), 2)) continue;   // over-damped
                for (double v : {0.01, 1.0, 10.0}) {
                    // Only physical contacts: overlap below the law's min_distance (0.5 sigma).
                    if (linear_spring_dashpot(k, m_red, gamma, v).max_overlap > 0.4) continue;
                    const auto ref = reference_collision(LinearLaw{k}, 1.0, m_red, gamma, v);
                    const auto an = linear_spring_dashpot(k, m_red, gamma, v);
                    const double de = std::abs(ref.restitution - an.restitution);
                    const double dtc = std::abs(ref.contact_time / an.contact_time - 1.0);
                    if (v == 1.0)
                        std::printf("%8.2f %6.3f %6.1f %8.2f %14.10f %12.2e %12.2e\n", k, m_red,
                                    gamma, v, an.restitution, de, dtc);
                    EXPECT_LT(de, 1e-8) << "k=" << k << " m_red=" << m_red << " gamma=" << gamma << " v=" << v;
                    EXPECT_LT(dtc, 1e-8) << "k=" << k << " m_red=" << m_red << " gamma=" << gamma << " v=" << v;
                    EXPECT_NEAR(ref.max_overlap / an.max_overlap, 1.0, 1e-8);
                }
            }
        }
    }
}

// WCA + gamma_n = 5 (shared/DESIGN.md "References"): two unit grains, m_red = 1/2.
// At low speed the contact is the linear spring k = U''(cut) = 57.146 (limit e_lin = 0.18970);
// the anharmonic correction grows linearly with the overlap amplitude, i.e. with v, and stiffens
// the contact (shorter, less damped collision): e_lin < e(v) < e_lin + 0.06 v for v <= 0.1
// (the slope measured here is 0.051).  DESIGN.md quotes two significant figures (0.19, 0.24,
// 0.55), so those are asserted to the rounding of the last quoted digit, +-0.005.
TEST(SoftCollisionReference, WcaRestitutionMatchesDesignValues) {
    const WcaLaw law;
    const double m_red = 0.5, gamma = 5.0;
    const auto lin = linear_spring_dashpot(law.stiffness(1.0), m_red, gamma, 1.0);
    std::printf("WCA, gamma_n = 5: linear limit e = %.6f, t_c = %.6f\n", lin.restitution,
                lin.contact_time);
    std::printf("%8s %10s %10s %10s | %10s %10s (grain on base disk, m_red = 1)\n", "v_in",
                "e", "t_c", "overlap", "e_base", "t_c_base");
    for (double v : {0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0}) {
        const auto r = reference_collision(law, 1.0, m_red, gamma, v);
        const auto b = reference_collision(law, (1.0 + 0.33) / 2, 1.0, gamma, v);
        std::printf("%8.3f %10.6f %10.6f %10.6f | %10.6f %10.6f\n", v, r.restitution,
                    r.contact_time, r.max_overlap, b.restitution, b.contact_time);
        if (v <= 0.1) {
            EXPECT_GT(r.restitution, lin.restitution) << "v = " << v;
            EXPECT_LT(r.restitution, lin.restitution + 0.06 * v) << "v = " << v;
            EXPECT_NEAR(r.restitution, 0.19, 0.005) << "v = " << v;
        }
        if (v == 1.0) {
            EXPECT_NEAR(r.restitution, 0.24, 0.005);
        }
        if (v == 10.0) {
            EXPECT_NEAR(r.restitution, 0.55, 0.005);
        }
        // Restitution with an infinitely massive base disk exceeds the grain-grain one (heavier
        // effective mass, eta halves).
        EXPECT_GT(b.restitution, r.restitution) << "v = " << v;
    }
    EXPECT_NEAR(lin.restitution, 0.19, 0.005);
    // Monotone rise with impact speed.
    double prev = 0.0;
    for (double v = 0.01; v < 20.0; v *= 1.5) {
        const double e = reference_collision(law, 1.0, m_red, gamma, v).restitution;
        EXPECT_GT(e, prev) << "v = " << v;
        prev = e;
    }
}

// Elastic WCA (gamma = 0): restitution exactly 1 and the contact time equals the classical
// time integral 2 * int_{r_min}^{range} dr / sqrt(v^2 - 2 U(r) / m_red), evaluated here by the
// substitution r = r_min + (range - r_min) s^2 (removes the turning-point singularity) and a
// composite Gauss-Legendre rule.  An independent check of the event location.
TEST(SoftCollisionReference, ElasticWcaTimeMatchesQuadrature) {
    const WcaLaw law;
    const double sigma = 1.0, m_red = 0.5;
    for (double v : {0.1, 1.0, 10.0}) {
        const auto ref = reference_collision(law, sigma, m_red, 0.0, v);
        EXPECT_NEAR(ref.restitution, 1.0, 1e-10);
        // Turning point U(r_min) = m_red v^2 / 2 by bisection.
        double lo = law.min_distance(sigma) * 0.5, hi = law.range(sigma);
        for (int i = 0; i < 200; ++i) {
            const double mid = 0.5 * (lo + hi);
            (energy_at(law, mid, sigma) > 0.5 * m_red * v * v ? lo : hi) = mid;
        }
        const double rmin = 0.5 * (lo + hi), L = law.range(sigma) - rmin;
        const double gx[5] = {-0.9061798459386640, -0.5384693101056831, 0.0, 0.5384693101056831, 0.9061798459386640};
        const double gw[5] = {0.2369268850561891, 0.4786286704993665, 0.5688888888888889, 0.4786286704993665, 0.2369268850561891};
        const int cells = 2000;
        double sum = 0.0;
        for (int c = 0; c < cells; ++c) {
            for (int q = 0; q < 5; ++q) {
                const double s = (c + 0.5 + 0.5 * gx[q]) / cells;
                const double r = rmin + L * s * s;
                const double kin = v * v - 2.0 * energy_at(law, r, sigma) / m_red;
                sum += 0.5 * gw[q] / cells * 2.0 * L * s / std::sqrt(std::max(kin, 1e-300));
            }
        }
        EXPECT_NEAR(ref.contact_time / (2.0 * sum), 1.0, 1e-7) << "v = " << v;
    }
}

}  // namespace
