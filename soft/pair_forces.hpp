// The contact force loop of the soft engine, written once as a template over the repulsive law
// (core/contact_laws.hpp) and three flags: Damping (gamma_n > 0), Tangential (gamma_s > 0 and
// mu > 0: transverse force, torques and rotation) and Uniform (every grain of one diameter,
// ForceContext::sigma_uniform: no per-pair diameters are gathered).  A scene pays only for what
// it uses; a flag that is off removes arithmetic whose result would be an exact zero (or, for
// Uniform, gathers of equal values), so every kernel gives the forces of the general one
// (tests/cpp/test_soft_force_kernels.cpp).  Instantiations are in force_kernels.cpp.
//
// Forces on grain i from partner j (Levanon & Rapaport 2001; shared/DESIGN.md "The model"),
// with r_ij = r_i - r_j, n = r_ij / r (pointing from j to i), s = z x n = (-n_y, n_x):
//   repulsion   f_r = law(r) n
//   normal      f_n = -gamma_n (v_ij . n) n                       while in contact
//   transverse  f_t = -sgn(v_s) min(mu |f_r + f_n|, gamma_s |v_s|) s
// The contact point divides r in the ratio of the diameters (lever arms a_i = r s_i/(s_i+s_j)
// from i, a_j = r s_j/(s_i+s_j) from j).  The material of i there moves with v_i - w_i a_i s and
// that of j with v_j + w_j a_j s (w counter-clockwise), so the slip velocity is
//   v_s = v_ij . s - r (s_i w_i + s_j w_j) / (s_i + s_j).
// The paper prints "+ r(...)": the same law with w measured clockwise.  The torques are
// tau_i = (-a_i n) x (f_t s) = -a_i f_t and tau_j = (a_j n) x (-f_t s) = -a_j f_t, so the power
// of the transverse force, f_t (v_ij . s) + tau_i w_i + tau_j w_j = f_t v_s, is never positive:
// friction only removes energy.  Base disks are partners of infinite mass that do not rotate and
// move with velocity (0, v_b).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "core/contact_laws.hpp"
#include "soft/base_bins.hpp"
#include "soft/neighbour_list.hpp"
#include "soft/simd_path.hpp"

namespace sawflow::soft {

// One grain-base contact's dissipative force split by channel, for the ledger (the base
// contacts are few, about one grain in eight touches the base, so they are listed rather than
// summed into per-grain arrays).
struct BaseContactDissipation {
    std::int32_t grain;
    double nx, ny;   // normal damping force
    double tx, ty;   // tangential (friction) force
    double torque;   // its torque on the grain
};

// One grain-base contact's terms of the serial sums (the base's force and the elastic energy),
// listed when base_terms is set: the engine sums them per block of grains for the ledger.
struct BaseContactTerms {
    double fy, fdy, fty, energy;
};

struct ForceContext {
    // Grains (velocities are the predicted ones the velocity-dependent forces see).
    std::size_t n = 0;
    const double *x = nullptr, *y = nullptr, *vx = nullptr, *vy = nullptr, *w = nullptr;
    const double* sigma = nullptr;
    double sigma_uniform = 0.0;   // the one diameter, for the Uniform kernels
    const std::int32_t *start = nullptr, *partners = nullptr, *owners = nullptr;   // NeighbourList
    double width = 0.0, height = 0.0;
    bool periodic_y = false;
    // Base, in its own frame, displaced by base_y and moving with base_v.
    const BaseBins* base = nullptr;
    double base_y = 0.0, base_v = 0.0, base_sigma = 0.0;
    // Contact parameters.
    // (contact.stiffness_scale applied: core::scaled_contact; epsilon is WCA's energy scale.)
    double gamma_n = 0.0, gamma_s = 0.0, mu = 0.0, k = 0.0, epsilon = 1.0;
    // Outputs, accumulated into arrays the caller has zeroed (the engine zeroes them in the
    // integration loops that last read them): contact force, its dissipative part, torque
    // (Tangential only).
    double *fx = nullptr, *fy = nullptr, *fdx = nullptr, *fdy = nullptr, *torque = nullptr;
    // The same split by dissipation channel, for the ledger's channels (soft_engine.cpp,
    // second_kick_and_ledger): the tangential force of grain-grain contacts per grain
    // (Tangential only), and every grain-base contact's parts, written to base_dissipation from
    // base_dissipation_count on (the caller sets the count to 0; the vector only grows, so its
    // size is a capacity: the records are the first base_dissipation_count).  The grain-grain
    // normal part is the rest.
    double *fgtx = nullptr, *fgty = nullptr;
    std::vector<BaseContactDissipation>* base_dissipation = nullptr;
    std::size_t base_dissipation_count = 0;
    std::vector<BaseContactTerms>* base_terms = nullptr;   // parallel to base_dissipation when set
    double potential_elastic = 0.0;
    double base_force_y = 0.0;        // total y force of the base on the grains
    double base_dissipative_y = 0.0;  // its damping and friction part
    double base_tangential_y = 0.0;   // the friction part of that
    // Deepest overlap beyond the law's limit (j < 0: base disk -1 - j), for the blow-up report.
    std::int64_t overlap_i = -1, overlap_j = 0;
    double overlap_ratio = 1.0;       // r / sigma of that contact

    // The list's pairs, and the scene's contact parameters: what every caller (the engine, the
    // kernel tests, the bench) sets the same way.
    void set_neighbours(const NeighbourList& list) {
        start = list.start().data();
        partners = list.partners().data();
        owners = list.owners().data();
    }
    // The output arrays, in ForceContext's order: force, its dissipative part, torque, and the
    // grain-grain tangential force.
    void set_outputs(double* fx_, double* fy_, double* fdx_, double* fdy_, double* torque_, double* fgtx_,
                     double* fgty_) {
        fx = fx_;
        fy = fy_;
        fdx = fdx_;
        fdy = fdy_;
        torque = torque_;
        fgtx = fgtx_;
        fgty = fgty_;
    }
    void set_contact(const core::ScaledContact& contact) {
        gamma_n = contact.gamma_n;
        gamma_s = contact.gamma_s;
        mu = contact.mu;
        k = contact.k;
        epsilon = contact.epsilon;
    }
};

struct PairForce {
    double fx, fy, fdx, fdy, tau_i, tau_j, energy;
    double tx, ty;   // the tangential (friction) part of fd; fd = f_n^damping + t exactly
};

// The pair forces of one block of contacts, structure of arrays (pass 2 of the blocked loops
// below writes them, pass 3 reads them in order).
template <std::int32_t N>
struct PairForceBlock {
    double r[N], fx[N], fy[N], fdx[N], fdy[N], tau_i[N], tau_j[N], energy[N], tx[N], ty[N];
    void store(std::int32_t q, double distance, const PairForce& pf) {
        tx[q] = pf.tx;
        ty[q] = pf.ty;
        r[q] = distance;
        fx[q] = pf.fx;
        fy[q] = pf.fy;
        fdx[q] = pf.fdx;
        fdy[q] = pf.fdy;
        tau_i[q] = pf.tau_i;
        tau_j[q] = pf.tau_j;
        energy[q] = pf.energy;
    }
};

// Grain i's diameter: the array's, or the one diameter of a Uniform kernel.
template <bool Uniform>
inline double diameter_of(const ForceContext& c, std::int32_t i) {
    if constexpr (Uniform) return c.sigma_uniform;
    else return c.sigma[i];
}

template <class Law>
inline Law make_law(const ForceContext& c);
template <>
inline core::WcaLaw make_law<core::WcaLaw>(const ForceContext& c) { return core::WcaLaw{c.epsilon}; }
template <>
inline core::LinearLaw make_law<core::LinearLaw>(const ForceContext& c) { return core::LinearLaw{c.k}; }

// Pass 1 of the grain-grain loops (the serial one below and threaded_forces.hpp's): the
// separation r_i - r_j of a list entry's pair, to the nearest periodic image, and whether it is
// within the law's range. Branch-free in the caller, which keeps every entry and advances its
// count by the result.
template <bool Uniform, bool PeriodicY>
[[gnu::always_inline]] inline bool entry_in_range(const ForceContext& c, double range_factor, std::int32_t i,
                                                  std::int32_t j, double& dx, double& dy) {
    const double half_w = 0.5 * c.width, half_h = 0.5 * c.height;
    dx = c.x[i] - c.x[j];
    if (dx > half_w) dx -= c.width;
    else if (dx < -half_w) dx += c.width;
    dy = c.y[i] - c.y[j];
    if constexpr (PeriodicY) {
        if (dy > half_h) dy -= c.height;
        else if (dy < -half_h) dy += c.height;
    }
    const double si = diameter_of<Uniform>(c, i), sj = diameter_of<Uniform>(c, j);
    const double rc = range_factor * (0.5 * (si + sj));
    return dx * dx + dy * dy < rc * rc;
}

// Force on i from j for a pair already known to be within range; returns it in out.  Always
// inlined: the loops' pass 2 vectorises only with it inside (the AVX-512 copy of the loops too).
template <class Law, bool Damping, bool Tangential>
[[gnu::always_inline]] inline void pair_force(const Law& law, const ForceContext& c, double dx, double dy, double r,
                       double si, double sj, double dvx, double dvy, double wi, double wj,
                       PairForce& out) {
    const double sij = 0.5 * (si + sj);
    const double inv_r = 1.0 / r;
    const double nx = dx * inv_r, ny = dy * inv_r;
    double fn = law.magnitude(r, inv_r, sij, out.energy);
    double fdn = 0.0;
    if constexpr (Damping) {
        fdn = -c.gamma_n * (dvx * nx + dvy * ny);
        fn += fdn;
    }
    out.fx = fn * nx;
    out.fy = fn * ny;
    out.fdx = fdn * nx;
    out.fdy = fdn * ny;
    out.tau_i = out.tau_j = 0.0;
    out.tx = out.ty = 0.0;
    if constexpr (Tangential) {
        const double sx = -ny, sy = nx;
        const double inv_sum = 1.0 / (si + sj);
        const double vs = dvx * sx + dvy * sy - r * (si * wi + sj * wj) * inv_sum;
        const double mag = std::min(c.mu * std::fabs(fn), c.gamma_s * std::fabs(vs));
        const double ft = vs > 0.0 ? -mag : mag;
        out.fx += ft * sx;
        out.fy += ft * sy;
        out.tx = ft * sx;
        out.ty = ft * sy;
        out.fdx += out.tx;
        out.fdy += out.ty;
        out.tau_i = -r * si * inv_sum * ft;
        out.tau_j = -r * sj * inv_sum * ft;
    }
}

#include "soft/contact_loops.inc"

using ForceKernel = void (*)(ForceContext&);

// The kernel for a contact law (parsed once from contact.repulsion) and the three flags
// (uniform: ForceContext::sigma_uniform is every grain's diameter), from the copy of the loops
// that path names (soft/simd_path.hpp: the same forces bit for bit); a path this build or CPU
// lacks is refused by name.
ForceKernel select_force_kernel(core::ContactLawKind law, bool damping, bool tangential, bool uniform,
                                SimdPath path = native_simd_path());

}  // namespace sawflow::soft
