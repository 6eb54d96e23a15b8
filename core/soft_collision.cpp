#include "core/soft_collision.hpp"

#include <gsl/gsl_errno.h>
#include <gsl/gsl_odeiv2.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace sawflow::core {
namespace {

constexpr double kPi = 3.14159265358979323846;

struct Params {
    const std::function<double(double)>* force;
    double range, m_red, gamma_n;
};

// y[0] = r, y[1] = r'.  The contact equation of motion, used without the cut: the march stops at
// the first output point past the exit and the crossing is polished from the last point inside,
// so the solver only ever sees the smooth contact formula (continued analytically a little
// beyond r = range where a Newton iterate overshoots) and never a discontinuity inside a step.
int rhs_inside(double /*t*/, const double y[], double dydt[], void* p) {
    const auto* q = static_cast<const Params*>(p);
    dydt[0] = y[1];
    dydt[1] = ((*q->force)(y[0]) - q->gamma_n * y[1]) / q->m_red;
    return GSL_SUCCESS;
}

void integrate(gsl_odeiv2_system* sys, double tol, double t0, const double y0[2], double t1,
               double y1[2]) {
    y1[0] = y0[0];
    y1[1] = y0[1];
    if (t1 == t0) return;
    gsl_odeiv2_driver* d = gsl_odeiv2_driver_alloc_y_new(sys, gsl_odeiv2_step_rk8pd,
                                                         (t1 > t0 ? 1 : -1) * 1e-6, tol, tol);
    double t = t0;
    const int status = gsl_odeiv2_driver_apply(d, &t, t1, y1);
    gsl_odeiv2_driver_free(d);
    if (status != GSL_SUCCESS)
        throw std::runtime_error("reference_collision: GSL driver failed, status " +
                                 std::to_string(status));
}

}  // namespace

CollisionResult reference_collision_force(const std::function<double(double)>& force, double range,
                                    double m_red, double gamma_n, double v_in, double tolerance) {
    if (!(v_in > 0.0) || !(m_red > 0.0) || !(range > 0.0))
        throw std::invalid_argument("reference_collision: need v_in, m_red, range > 0");
    Params p{&force, range, m_red, gamma_n};
    gsl_odeiv2_system sys_inside{rhs_inside, nullptr, 2, &p};

    // Output interval: a small fraction of the time to cross the whole range at v_in or of the
    // linearised period (whichever is shorter), so the polish starts close to the crossing.
    const double h_out = 1e-3 * std::min(range / v_in, 1.0);
    double t = 0.0;
    double y[2] = {range, -v_in};
    double y_prev[2];
    double t_prev = 0.0;
    double r_min = range;
    const double t_max = 1e4;
    // March inside the contact with the smooth (uncut) right-hand side; the first output point
    // with r >= range after the turning point brackets the exit.
    bool turned = false;
    while (true) {
        y_prev[0] = y[0];
        y_prev[1] = y[1];
        t_prev = t;
        integrate(&sys_inside, tolerance, t_prev, y_prev, t_prev + h_out, y);
        t = t_prev + h_out;
        if (!turned && y[1] > 0.0) {
            turned = true;
            // Closest approach: Newton on r'(t) = 0 (r'' > 0 there) from the state before.
            double tm = t_prev + h_out * (-y_prev[1]) / (y[1] - y_prev[1]);
            double ym[2], dy[2];
            for (int it = 0; it < 50; ++it) {
                integrate(&sys_inside, tolerance, t_prev, y_prev, tm, ym);
                rhs_inside(tm, ym, dy, &p);
                const double step = -ym[1] / dy[1];
                tm += step;
                if (std::abs(step) < 1e-15 * std::max(1.0, tm)) break;
            }
            integrate(&sys_inside, tolerance, t_prev, y_prev, tm, ym);
            r_min = ym[0];
        }
        if (turned && y[0] >= range) break;
        if (t > t_max)
            throw std::runtime_error(
                "reference_collision: the pair has not separated after t = 1e4 in contact "
                "(an over-damped contact: gamma_n too large for the stiffness and reduced mass)");
        if (y[0] <= 0.0) throw std::runtime_error("reference_collision: grains passed through");
    }
    // Newton on g(t) = r(t) - range, g'(t) = r'(t) > 0 at the exit, re-integrating from the
    // bracketing state (inside the contact) each time.
    double tc = t_prev + h_out * (range - y_prev[0]) / (y[0] - y_prev[0]);
    double yc[2];
    for (int it = 0; it < 50; ++it) {
        integrate(&sys_inside, tolerance, t_prev, y_prev, tc, yc);
        const double dt = -(yc[0] - range) / yc[1];
        tc += dt;
        if (std::abs(dt) < 1e-15 * std::max(1.0, tc)) break;
    }
    integrate(&sys_inside, tolerance, t_prev, y_prev, tc, yc);
    CollisionResult res;
    res.contact_time = tc;
    res.v_out = yc[1];
    res.restitution = yc[1] / v_in;
    res.max_overlap = range - r_min;
    return res;
}

CollisionResult linear_spring_dashpot(double k, double m_red, double gamma_n, double v_in) {
    const double eta = gamma_n / (2.0 * m_red);
    const double w2 = k / m_red - eta * eta;
    if (!(w2 > 0.0)) throw std::invalid_argument("linear_spring_dashpot: over-damped");
    const double omega = std::sqrt(w2);
    CollisionResult res;
    res.restitution = std::exp(-kPi * eta / omega);
    res.contact_time = kPi / omega;
    res.v_out = res.restitution * v_in;
    // x(t) = (v_in / omega) exp(-eta t) sin(omega t) is the overlap; its maximum is at
    // tan(omega t) = omega / eta.
    const double tm = std::atan2(omega, eta) / omega;
    res.max_overlap = (v_in / omega) * std::exp(-eta * tm) * std::sin(omega * tm);
    return res;
}

}  // namespace sawflow::core
