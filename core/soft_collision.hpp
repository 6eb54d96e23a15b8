// Exact binary head-on collision of two soft disks (or of a disk with an infinitely massive
// base/wall disk: pass m_red = m_grain).  It is the reference that validates the soft engine's
// integrator (shared/DESIGN.md, "References to test against"), and the event-driven engine
// tabulates its restitution law e_n(v_n) from it (hard/restitution_law.hpp, law "soft"): shared
// by both engines, so it lives in core/ beside the contact laws it integrates.
//
// Model (Levanon & Rapaport 2001, normal part only; a head-on collision has no tangential
// motion): in the relative coordinate r = |r_i - r_j|, with reduced mass
// m_red = m_i m_j / (m_i + m_j),
//     m_red r'' = f_law(r) - gamma_n r'      while r < range,
//     m_red r'' = 0                          otherwise,
// starting at r = range with r' = -v_in.  The ODE is integrated with GSL's adaptive
// Runge-Kutta-Prince-Dormand (8,9) (gsl_odeiv2, rk8pd) at tight tolerances until r returns to
// range; the exit time is located by Newton iteration on the dense solution re-integrated from
// the last accepted point before the crossing.  Restitution e = v_out / v_in.
#pragma once

#include <functional>
#include <vector>

#include "core/contact_laws.hpp"

namespace sawflow::core {

struct CollisionResult {
    double restitution = 0.0;    // v_out / v_in
    double contact_time = 0.0;   // time spent with r < range
    double v_out = 0.0;          // relative separation speed at exit
    double max_overlap = 0.0;    // range - closest approach
};

// force(r): repulsive force along r_hat (positive pushes apart), valid for r < range.
CollisionResult reference_collision_force(const std::function<double(double)>& force, double range,
                                    double m_red, double gamma_n, double v_in,
                                    double tolerance = 1e-12);

template <class Law>
CollisionResult reference_collision(const Law& law, double sigma, double m_red, double gamma_n,
                                    double v_in, double tolerance = 1e-12) {
    return reference_collision_force(
        [law, sigma](double r) {
            double energy = 0.0;
            return law.magnitude(r, sigma, energy);
        },
        law.range(sigma), m_red, gamma_n, v_in, tolerance);
}

// The binary soft collision with its tangential outcome (hard.tangential = "soft",
// hard/tangential_law.hpp).  Model: the normal motion as above (it does not depend on the
// tangential one), and along the fixed tangent the soft law's transverse force
//     f_t = -sgn(v_s) min(mu |f_N|, gamma_s |v_s|),   f_N = f_law(r) - gamma_n r'
// (Levanon & Rapaport 2001; the Coulomb limit on the normal force f_r + f_n, shared/DESIGN.md),
// no tangential spring, acting at the contact point with the hard disks' lever arms R_i = sigma_i/2:
// with g_t = (v_i - v_j).t - (R_i w_i + R_j w_j) the slip,
//     m_t g_t' = f_t,   1/m_t = 1/m_i + 1/m_j + R_i^2/I_i + R_j^2/I_j
// (the hard rule's tangential mass, hard/collision_rules.hpp), and the tangential impulse
// J_t = m_t (g_t,out - g_t,in) changes the spins by -R J_t / I: the collision the hard rule
// applies, so momentum and angular momentum about the contact point are conserved by
// construction.  f_t opposes v_s and vanishes with it (its viscous branch is -gamma_s v_s), so the
// slip slows but never reverses.  Approximations, stated: the line of centres does not turn
// during the contact and the lever arms are R_i, where the soft engine's turn with the pair and
// are r sigma_i / (sigma_i + sigma_j) (up to 1.12 R_i for WCA at first touch, soft/pair_forces.hpp).
struct SoftContactPair {
    double m_red = 0.0;     // m_i m_j / (m_i + m_j) (m_i for the base)
    double inv_m_t = 0.0;   // 1/m_t above
};

struct TangentialCollisionResult {
    CollisionResult normal;
    std::vector<double> slip_out;   // g_t at the exit, one per given entry slip
    double coulomb_loss = 0.0;      // mu Int |f_N| dt / m_t: the slip lost by a purely sliding contact
    // The smallest entry slip that slides (Coulomb branch) through the whole contact:
    // max over t of [L(t) + mu |f_N(t)| / gamma_s], L(t) = mu Int_0^t |f_N| dt / m_t (the slip
    // stays on the Coulomb branch while gamma_s (g_t,in - L) >= mu |f_N|), sampled on the march's
    // output points (1e-3 of the crossing time apart) and the ends; infinite for gamma_s = 0.  An
    // entry slip at or above it leaves with g_t,in - coulomb_loss exactly.
    double sliding_threshold = 0.0;
};

// The entry slips are integrated together with one normal collision (each its own component of
// the ODE; the adaptive steps follow all of them, so they are not bitwise those of separate
// calls).
TangentialCollisionResult reference_collision_tangential_force(
    const std::function<double(double)>& force, double range, const SoftContactPair& pair, double gamma_n,
    double gamma_s, double mu, double v_in, const std::vector<double>& slips, double tolerance = 1e-12);

template <class Law>
TangentialCollisionResult reference_collision_tangential(const Law& law, double sigma, const SoftContactPair& pair,
                                                         double gamma_n, double gamma_s, double mu, double v_in,
                                                         const std::vector<double>& slips,
                                                         double tolerance = 1e-12) {
    return reference_collision_tangential_force(
        [law, sigma](double r) {
            double energy = 0.0;
            return law.magnitude(r, sigma, energy);
        },
        law.range(sigma), pair, gamma_n, gamma_s, mu, v_in, slips, tolerance);
}

// Analytic linear spring-dashpot collision (contact while overlap > 0, damping during contact):
// eta = gamma / (2 m_red), omega = sqrt(k / m_red - eta^2), e = exp(-pi eta / omega),
// contact time pi / omega.  Valid for the under-damped case k / m_red > eta^2.
CollisionResult linear_spring_dashpot(double k, double m_red, double gamma_n, double v_in);

}  // namespace sawflow::core
