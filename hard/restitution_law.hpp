// Normal restitution e_n(v_n) of the event-driven engine, for grain-grain and grain-base
// collisions, from the scene's [hard] table (core::HardParams):
//   constant: e_n = hard.restitution for every collision;
//   table:    linear interpolation in v_n through the user's points, constant beyond the ends;
//   soft:     tabulated at construction from binary head-on collisions of the scene's soft
//             contact law ([contact] repulsion, gamma_n, k) integrated with GSL's adaptive ODE
//             solver (hard/soft_collision.hpp), on a grid of speeds uniform in log v_n, and
//             interpolated linearly in log v_n (constant beyond the ends).  Grain-grain: two
//             grains of the mean diameter (diameter_min + diameter_max) / 2, m_red = m / 2;
//             grain-base: a mean grain against an infinitely massive base disk of
//             base.disk_diameter (also for surface = "segments"), m_red = m.
#pragma once

#include <string>
#include <vector>

#include "core/scene.hpp"

namespace sawflow::hard {

class RestitutionLaw {
public:
    explicit RestitutionLaw(const core::Scene& scene);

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
