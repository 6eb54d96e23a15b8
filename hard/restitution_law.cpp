#include "hard/restitution_law.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "core/contact_laws.hpp"
#include "core/soft_collision.hpp"

namespace sawflow::hard {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::string fmt(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.4g", v);
    return buf;
}

// One kind of binary collision the soft table covers.
struct SoftPair {
    const char* name;   // for messages
    double sigma;       // contact diameter sigma_ij
    double m_red;
};

// Refuses a contact whose low-speed limit barely rebounds.  At low speed every contact law is
// the linear spring k = U''(range) (core::*Law::stiffness); the spring-dashpot restitution is
// e = exp(-pi eta / omega), eta = gamma_n / (2 m_red), omega = sqrt(k / m_red - eta^2)
// (shared/DESIGN.md, "References"), and WCA only stiffens (rebounds better) at higher speed.
void require_rebound(const SoftPair& pair, double k, double gamma_n) {
    const double eta = gamma_n / (2.0 * pair.m_red);
    const double w2 = k / pair.m_red - eta * eta;
    const double e_low = w2 > 0.0 ? std::exp(-kPi * eta / std::sqrt(w2)) : 0.0;
    if (e_low >= RestitutionLaw::kSoftMinRestitution) return;
    const double critical = 2.0 * std::sqrt(k * pair.m_red);
    throw std::invalid_argument(
        "contact.gamma_n = " + fmt(gamma_n) + " damps the soft contact of " + pair.name +
        " (sigma_ij = " + fmt(pair.sigma) + ", m_red = " + fmt(pair.m_red) + ", stiffness " +
        fmt(k) + ") so strongly that slow collisions " +
        (w2 > 0.0 ? "rebound with e_n = " + fmt(e_low) : std::string("do not rebound at all")) +
        " (critical damping 2 sqrt(k m_red) = " + fmt(critical) +
        "): hard.restitution_law = \"soft\" needs e_n >= " + fmt(RestitutionLaw::kSoftMinRestitution) +
        "; lower contact.gamma_n well below " + fmt(critical) +
        " or give hard.restitution a constant or a table");
}

// The impact speed at which an undamped pair reaches the law's min_distance: m_red v^2 / 2 =
// U(min_distance).  Damping only makes the contact shallower, so below it the collision stays
// where the soft model holds.
template <class Law>
double deepest_speed(const Law& law, const SoftPair& pair) {
    double energy = 0.0;
    law.magnitude(law.min_distance(pair.sigma), pair.sigma, energy);
    return std::sqrt(2.0 * energy / pair.m_red);
}

template <class Law>
std::vector<double> tabulate(const Law& law, const SoftPair& pair, double gamma_n,
                             const std::vector<double>& speeds) {
    std::vector<double> e(speeds.size());
    for (std::size_t n = 0; n < speeds.size(); ++n) {
        try {
            const core::CollisionResult r = core::reference_collision(law, pair.sigma, pair.m_red, gamma_n,
                                                          speeds[n], RestitutionLaw::kSoftTolerance);
            e[n] = std::min(r.restitution, 1.0);
        } catch (const std::runtime_error& err) {
            throw std::invalid_argument("contact.gamma_n = " + fmt(gamma_n) +
                                        ": the soft collision of " + pair.name + " at v_n = " +
                                        fmt(speeds[n]) + " has no restitution (" + err.what() + ")");
        }
    }
    return e;
}

}  // namespace

RestitutionLaw::RestitutionLaw(const core::Scene& scene) : law_(scene.hard.restitution_law) {
    // Cheap, and it keeps interpolate() from ever seeing an empty or unsorted table.
    scene.hard.validate();
    const core::HardParams& hard = scene.hard;
    if (law_ == "constant") {
        constant_ = hard.restitution;
        return;
    }
    if (law_ == "table") {
        speeds_ = hard.restitution_speed;
        grain_grain_ = hard.restitution_value;
        grain_base_ = hard.restitution_value;
        return;
    }
    // "soft" (validate() admits nothing else).
    scene.grains.validate();
    scene.contact.validate();
    log_speed_ = true;
    const double sigma = 0.5 * (scene.grains.diameter_min + scene.grains.diameter_max);
    const double m = sigma * sigma;
    std::vector<SoftPair> pairs{{"two grains of the mean diameter", sigma, 0.5 * m}};
    const bool has_base = core::base_kind(scene.base) != core::BaseKind::none;
    if (has_base) {
        scene.base.validate();
        pairs.push_back({"a grain of the mean diameter and a base disk",
                         0.5 * (sigma + scene.base.disk_diameter), m});
    }
    // contact.stiffness_scale applied (core::scaled_contact): the law below is scaled too.
    const double gamma_n = core::scaled_contact(scene.contact).gamma_n;

    auto build = [&](const auto& law) {
        double top = kSoftSpeedMax;
        for (const SoftPair& p : pairs) {
            require_rebound(p, law.stiffness(p.sigma), gamma_n);
            top = std::min(top, deepest_speed(law, p));
        }
        if (!(top > kSoftSpeedMin))
            throw std::invalid_argument(
                "contact.k = " + fmt(scene.contact.k) +
                " is so soft that a collision at v_n = " + fmt(kSoftSpeedMin) +
                " already drives the grains deeper than the law allows; hard.restitution_law = "
                "\"soft\" cannot be tabulated");
        // Uniform in log v_n; each speed is computed from its index (no accumulated rounding).
        const double step = std::log(kSoftSpeedMax / kSoftSpeedMin) / (kSoftPoints - 1);
        for (int n = 0; n < kSoftPoints; ++n) {
            const double v = n == kSoftPoints - 1 ? kSoftSpeedMax : kSoftSpeedMin * std::exp(n * step);
            if (v >= top) break;
            speeds_.push_back(v);
        }
        speeds_.push_back(top);
        grain_grain_ = tabulate(law, pairs[0], gamma_n, speeds_);
        if (has_base) grain_base_ = tabulate(law, pairs[1], gamma_n, speeds_);
    };
    core::visit_contact_law(scene.contact, build);
}

double RestitutionLaw::grain_grain(double normal_speed) const {
    return speeds_.empty() ? constant_ : interpolate(grain_grain_, normal_speed);
}

double RestitutionLaw::grain_base(double normal_speed) const {
    if (speeds_.empty()) return constant_;
    if (grain_base_.empty())
        throw std::logic_error("RestitutionLaw::grain_base: this scene has no base (base.kind = \"none\")");
    return interpolate(grain_base_, normal_speed);
}

double RestitutionLaw::interpolate(const std::vector<double>& values, double normal_speed) const {
    // Constant beyond the ends; !(v > front) also sends a NaN speed to the first value.
    if (!(normal_speed > speeds_.front())) return values.front();
    if (normal_speed >= speeds_.back()) return values.back();
    const std::size_t k =
        static_cast<std::size_t>(std::upper_bound(speeds_.begin(), speeds_.end(), normal_speed) -
                                 speeds_.begin()) - 1;
    const double v0 = speeds_[k], v1 = speeds_[k + 1];
    const double w = log_speed_ ? std::log(normal_speed / v0) / std::log(v1 / v0)
                                : (normal_speed - v0) / (v1 - v0);
    return values[k] + w * (values[k + 1] - values[k]);
}

}  // namespace sawflow::hard
