// Normal restitution e_n(v_n) of the event-driven engine, for grain-grain and grain-base
// collisions, from the scene's [hard] table (core::HardParams):
//   constant: e_n = hard.restitution for every collision;
//   table:    linear interpolation in v_n through the user's points, constant beyond the ends;
//   soft:     tabulated at construction from binary head-on collisions of the scene's soft
//             contact law ([contact] repulsion, gamma_n, k) integrated with GSL's adaptive ODE
//             solver (core/soft_collision.hpp), on a grid of speeds uniform in log v_n, and
//             interpolated linearly in log v_n (constant beyond the ends).  Grain-grain: two
//             grains of the mean diameter (diameter_min + diameter_max) / 2, m_red = m / 2;
//             grain-base: a mean grain against an infinitely massive base disk of
//             base.disk_diameter (also for surface = "segments"), m_red = m.  Masses are
//             m = sigma^2 (shared/DESIGN.md, "The model").  A scene without a base
//             (base.kind = "none") tabulates no grain-base values: grain_base() then throws
//             std::logic_error.
//             The grid spans [kSoftSpeedMin, kSoftSpeedMax] but stops at the speed where a
//             collision would drive the pair deeper than the law's min_distance (the soft
//             engine's own blow-up limit; for an undamped pair, m_red v^2 / 2 = U(min_distance),
//             an underestimate since damping only shallows the contact), which is then the last
//             point: beyond it the soft model has no physical e_n, so e_n is held constant.
//             The linear contact law has an exactly speed-independent e_n; WCA's grid stops
//             near v_n = 24 for the default grains.  Values are capped at 1 (an elastic law,
//             gamma_n = 0, gives 1 up to the ODE's tolerance; e_n > 1 would create energy).
//             A contact damped so strongly that the grains barely rebound (low-speed linear
//             limit e = exp(-pi eta / omega) below kSoftMinRestitution, or over-damped: no
//             rebound at all) is refused with std::invalid_argument naming contact.gamma_n:
//             the event-driven engine needs e_n > 0, and the contact times of a nearly
//             critically damped pair would make the tabulation slow.
#pragma once

#include <string>
#include <vector>

#include "core/scene.hpp"

namespace sawflow::hard {

class RestitutionLaw {
public:
    explicit RestitutionLaw(const core::Scene& scene);

    // The soft law's grid and accuracy: linear interpolation in log v_n on kSoftPoints speeds
    // reproduces the ODE reference to better than 1e-3 in e_n between the points
    // (tests/cpp/test_hard_restitution_law.cpp measures it).
    static constexpr double kSoftSpeedMin = 1e-3;
    static constexpr double kSoftSpeedMax = 1e2;
    static constexpr int kSoftPoints = 61;
    static constexpr double kSoftTolerance = 1e-12;     // of each reference_collision call
    static constexpr double kSoftMinRestitution = 1e-6;

    double grain_grain(double normal_speed) const;
    double grain_base(double normal_speed) const;

    const std::string& law() const { return law_; }
    // The table in use (law "table" or "soft"; empty for "constant"): speeds and the values for
    // grain-grain and grain-base pairs.
    const std::vector<double>& speeds() const { return speeds_; }
    const std::vector<double>& grain_grain_values() const { return grain_grain_; }
    const std::vector<double>& grain_base_values() const { return grain_base_; }

private:
    double interpolate(const std::vector<double>& values, double normal_speed) const;

    std::string law_;
    double constant_ = 1.0;
    bool log_speed_ = false;   // interpolate in log v (soft) or in v (table)
    std::vector<double> speeds_, grain_grain_, grain_base_;
};

}  // namespace sawflow::hard
