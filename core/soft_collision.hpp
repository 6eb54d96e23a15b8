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

// Analytic linear spring-dashpot collision (contact while overlap > 0, damping during contact):
// eta = gamma / (2 m_red), omega = sqrt(k / m_red - eta^2), e = exp(-pi eta / omega),
// contact time pi / omega.  Valid for the under-damped case k / m_red > eta^2.
CollisionResult linear_spring_dashpot(double k, double m_red, double gamma_n, double v_in);

}  // namespace sawflow::core
