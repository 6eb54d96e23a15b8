// The tangential collision rule hard.tangential = "soft": the counterpart of hard.restitution =
// "soft" for the tangential impulse.  At construction the exact binary soft collision
// (core/soft_collision.hpp, reference_collision_tangential: the soft law's transverse force,
// viscous gamma_s with the Coulomb limit mu |f_r + f_n|, no tangential spring) is integrated for
// a grid of impact speeds v_n (the restitution law's own grid, uniform in log v_n up to the
// speed where the soft model ends, hard/restitution_law.hpp) and of entry slips g_t.  Per speed
// the table holds, as ratios to v_n,
//   C(v_n)   = mu Int |f_N| dt / (m_t v_n): the slip a contact that slides throughout loses;
//   xi*(v_n) = the smallest slip ratio |g_t| / v_n that slides throughout (the exact boundary:
//              core::TangentialCollisionResult::sliding_threshold);
//   rho(v_n, s) = g_t,out / g_t,in at xi = s xi* for s on a uniform grid in [0, 1].
// For xi >= xi* the outcome is exactly |g_t,out| = |g_t| - C v_n (no table in xi needed); below,
// rho interpolated bilinearly in (log v_n, s).  The slip-ratio coordinate s = xi / xi* puts the
// kink of the outcome (where the contact starts to stick on the viscous branch) on the grid at
// s = 1 for every speed, and rho is nearly constant at small s (the viscous decay
// exp(-gamma_s t_c / m_t)), so linear interpolation is accurate where a grid in xi is not.
// C and xi* are interpolated linearly in log v_n, all constant beyond the speed grid's ends; the
// slip loss is clamped to [0, |g_t|], so the slip never grows and never changes sign.  The
// measured interpolation error against fresh ODE solves is in
// tests/cpp/test_hard_tangential_law.cpp.
//
// Pairs: as for the soft restitution, one table for two grains of the mean diameter
// sigma = (diameter_min + diameter_max) / 2 (m = sigma^2, I = m sigma^2 / 8, R = sigma / 2;
// m_red = m / 2, 1/m_t = 2/m + 2 R^2/I = 6/m) and one for a mean grain against a base disk
// (m_red = m, 1/m_t = 3/m).  A polydisperse pair uses the table of its kind, in these reduced
// variables (slip loss per normal speed at a given slip ratio), with its own m_t in the impulse
// J_t = m_t (g_t,out - g_t,in): conservation and the sign of the energy change hold for every pair
// exactly; the outcome is the ODE's exactly for the mean pair and within the error measured in
// the test for the extreme pairs (0.9 against 0.9, 1.0 against 1.0).
// The contact is the scaled one (contact.stiffness_scale, core::scaled_contact).
#pragma once

#include <vector>

#include "core/scene.hpp"

namespace sawflow::hard {

class RestitutionLaw;

// One pair kind's table; empty (a smooth contact: gamma_s = 0 or mu = 0) gives 0.
class SlipTable {
public:
    SlipTable() = default;
    // Per speed: coulomb[n] = C, threshold[n] = xi*, rho[n * s_points + k] at s = k / (s_points - 1).
    SlipTable(std::vector<double> speeds, std::vector<double> coulomb, std::vector<double> threshold, int s_points,
              std::vector<double> rho);
    // The slip magnitude lost, in [0, slip], for normal approach speed v_n > 0 and |g_t| = slip.
    double loss(double normal_speed, double slip) const;
    bool empty() const { return rho_.empty(); }
    const std::vector<double>& speeds() const { return speeds_; }
    const std::vector<double>& coulomb() const { return coulomb_; }
    const std::vector<double>& threshold() const { return threshold_; }

private:
    std::vector<double> speeds_, coulomb_, threshold_;
    int s_points_ = 0;
    std::vector<double> rho_;
};

class TangentialLaw {
public:
    // Needs scene.hard.tangential = "soft" (then restitution.law() is "soft" too, as
    // HardParams::validate() requires) for the tables; for "walton" the tables stay empty.
    TangentialLaw(const core::Scene& scene, const RestitutionLaw& restitution);

    static constexpr int kSPoints = 33;
    static constexpr double kTolerance = 1e-11;   // of each reference_collision_tangential call

    bool soft() const { return soft_; }
    const SlipTable& grain_grain() const { return grain_grain_; }
    const SlipTable& grain_base() const { return grain_base_; }

private:
    bool soft_ = false;
    SlipTable grain_grain_, grain_base_;
};

}  // namespace sawflow::hard
