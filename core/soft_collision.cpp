#include "core/soft_collision.hpp"

#include <gsl/gsl_errno.h>
#include <gsl/gsl_odeiv2.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <limits>
#include <string>
#include <vector>

namespace sawflow::core {
namespace {

constexpr double kPi = 3.14159265358979323846;

struct Params {
    const std::function<double(double)>* force;
    double range, m_red, gamma_n;
    // Tangential part (only read when the system has more than 2 components): y[2] is the
    // Coulomb-limit slip loss, y[3...] the slips.
    double inv_m_t = 0.0, gamma_s = 0.0, mu = 0.0;
    std::size_t dim = 2;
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

// The same with the tangential components (reference_collision_tangential_force): the normal
// force f_N = f_law(r) - gamma_n r' sets the Coulomb limit mu |f_N| (Levanon & Rapaport 2001;
// shared/DESIGN.md: the limit is on f_r + f_n), and each slip v obeys
//     v' = -sgn(v) min(mu |f_N|, gamma_s |v|) / m_t.
// Near v = 0 the right-hand side is -gamma_s v / m_t (smooth, v decays and never crosses 0);
// the only kink is where the two branches meet.
int rhs_tangential(double t, const double y[], double dydt[], void* p) {
    const auto* q = static_cast<const Params*>(p);
    rhs_inside(t, y, dydt, p);
    const double coulomb = q->mu * std::abs((*q->force)(y[0]) - q->gamma_n * y[1]);
    dydt[2] = coulomb * q->inv_m_t;
    const std::size_t dim = q->dim;
    for (std::size_t k = 3; k < dim; ++k) {
        const double v = y[k];
        const double mag = std::min(coulomb, q->gamma_s * std::abs(v));
        dydt[k] = (v > 0.0 ? -mag : (v < 0.0 ? mag : 0.0)) * q->inv_m_t;
    }
    return GSL_SUCCESS;
}

void integrate(gsl_odeiv2_system* sys, double tol, double t0, const double y0[], double t1,
               double y1[]) {
    for (std::size_t k = 0; k < sys->dimension; ++k) y1[k] = y0[k];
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

// The march shared by the normal-only and the tangential collision: y holds the initial state
// (r = range, r' = -v_in, then any tangential components) and returns the state at the exit.
CollisionResult collide(gsl_odeiv2_system* sys, Params& p, double v_in, double tolerance,
                        std::vector<double>& y, const std::function<void(const double*)>& sample = nullptr) {
    const double range = p.range;
    const std::size_t dim = sys->dimension;
    // Output interval: a small fraction of the time to cross the whole range at v_in or of the
    // linearised period (whichever is shorter), so the polish starts close to the crossing.
    const double h_out = 1e-3 * std::min(range / v_in, 1.0);
    double t = 0.0;
    std::vector<double> y_prev(dim), ym(dim), dy(dim), yc(dim);
    double t_prev = 0.0;
    double r_min = range;
    const double t_max = 1e4;
    // March inside the contact with the smooth (uncut) right-hand side; the first output point
    // with r >= range after the turning point brackets the exit.
    bool turned = false;
    if (sample) sample(y.data());
    while (true) {
        y_prev = y;
        t_prev = t;
        integrate(sys, tolerance, t_prev, y_prev.data(), t_prev + h_out, y.data());
        t = t_prev + h_out;
        if (sample && y[0] < range) sample(y.data());
        if (!turned && y[1] > 0.0) {
            turned = true;
            // Closest approach: Newton on r'(t) = 0 (r'' > 0 there) from the state before.
            double tm = t_prev + h_out * (-y_prev[1]) / (y[1] - y_prev[1]);
            for (int it = 0; it < 50; ++it) {
                integrate(sys, tolerance, t_prev, y_prev.data(), tm, ym.data());
                sys->function(tm, ym.data(), dy.data(), &p);
                const double step = -ym[1] / dy[1];
                tm += step;
                if (std::abs(step) < 1e-15 * std::max(1.0, tm)) break;
            }
            integrate(sys, tolerance, t_prev, y_prev.data(), tm, ym.data());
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
    for (int it = 0; it < 50; ++it) {
        integrate(sys, tolerance, t_prev, y_prev.data(), tc, yc.data());
        const double dt = -(yc[0] - range) / yc[1];
        tc += dt;
        if (std::abs(dt) < 1e-15 * std::max(1.0, tc)) break;
    }
    integrate(sys, tolerance, t_prev, y_prev.data(), tc, yc.data());
    CollisionResult res;
    res.contact_time = tc;
    res.v_out = yc[1];
    res.restitution = yc[1] / v_in;
    res.max_overlap = range - r_min;
    y = yc;
    if (sample) sample(y.data());
    return res;
}

}  // namespace

CollisionResult reference_collision_force(const std::function<double(double)>& force, double range,
                                    double m_red, double gamma_n, double v_in, double tolerance) {
    if (!(v_in > 0.0) || !(m_red > 0.0) || !(range > 0.0))
        throw std::invalid_argument("reference_collision: need v_in, m_red, range > 0");
    Params p{&force, range, m_red, gamma_n};
    gsl_odeiv2_system sys_inside{rhs_inside, nullptr, 2, &p};
    std::vector<double> y{range, -v_in};
    return collide(&sys_inside, p, v_in, tolerance, y);
}

TangentialCollisionResult reference_collision_tangential_force(
    const std::function<double(double)>& force, double range, const SoftContactPair& pair, double gamma_n,
    double gamma_s, double mu, double v_in, const std::vector<double>& slips, double tolerance) {
    if (!(v_in > 0.0) || !(pair.m_red > 0.0) || !(range > 0.0) || !(pair.inv_m_t > 0.0))
        throw std::invalid_argument("reference_collision_tangential: need v_in, m_red, inv_m_t, range > 0");
    Params p{&force, range, pair.m_red, gamma_n, pair.inv_m_t, gamma_s, mu, 3 + slips.size()};
    gsl_odeiv2_system sys{rhs_tangential, nullptr, p.dim, &p};
    std::vector<double> y(p.dim);
    y[0] = range;
    y[1] = -v_in;
    y[2] = 0.0;
    std::copy(slips.begin(), slips.end(), y.begin() + 3);
    TangentialCollisionResult res;
    // The sliding threshold max_t [L(t) + mu |f_N(t)| / gamma_s] on the output points (every
    // 1e-3 of the crossing time) and the ends, L(t) = y[2] the Coulomb loss so far.
    double threshold = 0.0;
    const auto sample = [&](const double* z) {
        const double coulomb = mu * std::abs(force(z[0]) - gamma_n * z[1]);
        threshold = std::max(threshold, z[2] + coulomb / gamma_s);
    };
    res.normal = collide(&sys, p, v_in, tolerance, y, gamma_s > 0.0 ? std::function<void(const double*)>(sample) : nullptr);
    res.sliding_threshold = gamma_s > 0.0 ? threshold : std::numeric_limits<double>::infinity();
    res.coulomb_loss = y[2];
    res.slip_out.assign(y.begin() + 3, y.end());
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
