#include "hard/tangential_law.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "core/contact_laws.hpp"
#include "core/soft_collision.hpp"
#include "hard/restitution_law.hpp"

namespace sawflow::hard {

SlipTable::SlipTable(std::vector<double> speeds, std::vector<double> coulomb, std::vector<double> threshold,
                     int s_points, std::vector<double> rho)
    : speeds_(std::move(speeds)), coulomb_(std::move(coulomb)), threshold_(std::move(threshold)),
      s_points_(s_points), rho_(std::move(rho)) {
    if (speeds_.empty() || s_points_ < 2 || coulomb_.size() != speeds_.size() || threshold_.size() != speeds_.size() ||
        rho_.size() != speeds_.size() * static_cast<std::size_t>(s_points_))
        throw std::logic_error("SlipTable: inconsistent grid");
}

double SlipTable::loss(double normal_speed, double slip) const {
    if (rho_.empty() || !(slip > 0.0) || !(normal_speed > 0.0)) return 0.0;
    // Speed: linear in log v_n, constant beyond the ends (as hard/restitution_law.cpp).
    std::size_t n = 0;
    double wv = 0.0;
    if (speeds_.size() > 1) {
        if (!(normal_speed > speeds_.front())) {
            n = 0;
        } else if (normal_speed >= speeds_.back()) {
            n = speeds_.size() - 2;
            wv = 1.0;
        } else {
            n = static_cast<std::size_t>(std::upper_bound(speeds_.begin(), speeds_.end(), normal_speed) -
                                         speeds_.begin()) - 1;
            wv = std::log(normal_speed / speeds_[n]) / std::log(speeds_[n + 1] / speeds_[n]);
        }
    }
    const std::size_t n1 = speeds_.size() > 1 ? n + 1 : n;
    auto lerp = [wv](double a, double b) { return a + wv * (b - a); };
    const double c = lerp(coulomb_[n], coulomb_[n1]);
    const double xi_star = lerp(threshold_[n], threshold_[n1]);
    const double xi = slip / normal_speed;
    double lost;
    if (!(xi < xi_star)) {
        lost = c * normal_speed;   // slides throughout (also for an infinite xi)
    } else {
        const double fs = (xi / xi_star) * (s_points_ - 1);
        const int k = std::min(static_cast<int>(fs), s_points_ - 2);
        const double ws = fs - k;
        auto at = [&](std::size_t m) {
            return (1.0 - ws) * rho_[m * s_points_ + k] + ws * rho_[m * s_points_ + k + 1];
        };
        lost = (1.0 - lerp(at(n), at(n1))) * slip;
    }
    return std::clamp(lost, 0.0, slip);
}

namespace {

struct Pair {
    double sigma;   // contact diameter
    core::SoftContactPair p;
};

template <class Law>
SlipTable tabulate(const Law& law, const Pair& pair, const core::ScaledContact& c, const std::vector<double>& speeds) {
    const int ns = TangentialLaw::kSPoints;
    std::vector<double> coulomb(speeds.size()), threshold(speeds.size()), rho(speeds.size() * ns);
    std::vector<double> slips(ns);
    for (std::size_t n = 0; n < speeds.size(); ++n) {
        const double v = speeds[n];
        // First the normal collision alone, for C and xi* (no slips: the adaptive steps follow
        // the normal motion only), then the slips on the grid s = xi / xi* in one solve.
        const core::TangentialCollisionResult first = core::reference_collision_tangential(
            law, pair.sigma, pair.p, c.gamma_n, c.gamma_s, c.mu, v, {}, TangentialLaw::kTolerance);
        coulomb[n] = first.coulomb_loss / v;
        threshold[n] = first.sliding_threshold / v;
        for (int k = 0; k < ns; ++k) slips[k] = first.sliding_threshold * k / (ns - 1);
        const core::TangentialCollisionResult r = core::reference_collision_tangential(
            law, pair.sigma, pair.p, c.gamma_n, c.gamma_s, c.mu, v, slips, TangentialLaw::kTolerance);
        // rho at s = 0 is the limit of a vanishing slip: the viscous branch holds throughout (the
        // Coulomb limit mu |f_N| exceeds gamma_s |g_t| except where f_N passes through 0), so
        // g_t' = -gamma_s g_t / m_t and rho = exp(-gamma_s t_c / m_t) exactly.
        rho[n * ns] = std::exp(-c.gamma_s * pair.p.inv_m_t * first.normal.contact_time);
        for (int k = 1; k < ns; ++k) rho[n * ns + k] = std::clamp(r.slip_out[k] / slips[k], 0.0, 1.0);
    }
    return SlipTable(speeds, std::move(coulomb), std::move(threshold), ns, std::move(rho));
}

}  // namespace

TangentialLaw::TangentialLaw(const core::Scene& scene, const RestitutionLaw& restitution) {
    scene.hard.validate();
    if (scene.hard.tangential != "soft") return;
    soft_ = true;
    if (restitution.law() != "soft")
        throw std::logic_error("TangentialLaw: hard.tangential = \"soft\" with a non-soft restitution law");
    const core::ScaledContact c = core::scaled_contact(scene.contact);
    if (c.gamma_s == 0.0 || c.mu == 0.0) return;   // no transverse force: smooth collisions
    const double sigma = 0.5 * (scene.grains.diameter_min + scene.grains.diameter_max);
    const double m = sigma * sigma, inertia = m * sigma * sigma / 8.0, rr = 0.25 * sigma * sigma;
    const Pair gg{sigma, {0.5 * m, 2.0 / m + 2.0 * rr / inertia}};
    const Pair gb{0.5 * (sigma + scene.base.disk_diameter), {m, 1.0 / m + rr / inertia}};
    const bool has_base = core::base_kind(scene.base) != core::BaseKind::none;
    core::visit_contact_law(c, [&](const auto& law) {
        grain_grain_ = tabulate(law, gg, c, restitution.speeds());
        if (has_base) grain_base_ = tabulate(law, gb, c, restitution.speeds());
    });
}

}  // namespace sawflow::hard
