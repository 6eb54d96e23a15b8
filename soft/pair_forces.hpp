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

// Force on i from j for a pair already known to be within range; returns it in out.
template <class Law, bool Damping, bool Tangential>
inline void pair_force(const Law& law, const ForceContext& c, double dx, double dy, double r,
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

// Grain-grain contacts, in blocks of list entries and three passes per block, so that the
// arithmetic runs without data-dependent branches and the compiler can vectorise it:
//   1. every list entry (i, j) is written to the block, and the block's end index advances only
//      if the pair is within range (about 60 % are: as a branch in a fused loop it is often
//      mispredicted); only i, j and the separation are stored (the stores bound this pass: the
//      diameters are gathered again in pass 2, for the kept entries only);
//   2. the pair forces of the kept contacts, one independent evaluation each (vectorised; this
//      needs -fno-math-errno, see CMakeLists.txt);
//   3. the sums, in exactly the order of a loop over i and its partners: i's share accumulates
//      in registers and is added to grain i after its last contact, j's share is subtracted at
//      once; the overlap check and the energy sum go the same way.  The forces are therefore the
//      same, bit for bit, as those of the plain double loop.
template <class Law, bool Damping, bool Tangential, bool Uniform, bool PeriodicY>
void grain_contacts(const Law& law, ForceContext& c, double& u, double& worst) {
    constexpr std::int32_t kBlock = 128;
    // Contacts of one block, structure of arrays (about 13 KB: stays in L1).
    std::int32_t ci[kBlock], cj[kBlock];
    double bdx[kBlock], bdy[kBlock], bsi[kBlock], bsj[kBlock];
    PairForceBlock<kBlock> pf_block;

    const double range_factor = law.range(1.0);
    const std::int32_t total = c.start[c.n];
    std::int32_t row = -1;   // grain whose share is being accumulated
    double fxi = 0.0, fyi = 0.0, fdxi = 0.0, fdyi = 0.0, ti = 0.0, txi = 0.0, tyi = 0.0;
    auto flush_row = [&] {
        if (row < 0) return;
        c.fx[row] += fxi;
        c.fy[row] += fyi;
        c.fdx[row] += fdxi;
        c.fdy[row] += fdyi;
        if constexpr (Tangential) {
            c.torque[row] += ti;
            c.fgtx[row] += txi;
            c.fgty[row] += tyi;
        }
    };

    for (std::int32_t k0 = 0; k0 < total; k0 += kBlock) {
        const std::int32_t k1 = std::min(total, k0 + kBlock);
        std::int32_t m = 0;
        for (std::int32_t k = k0; k < k1; ++k) {   // pass 1
            const std::int32_t i = c.owners[k], j = c.partners[k];
            double dx, dy;
            const bool kept = entry_in_range<Uniform, PeriodicY>(c, range_factor, i, j, dx, dy);
            ci[m] = i;
            cj[m] = j;
            bdx[m] = dx;
            bdy[m] = dy;
            m += kept;
        }
        for (std::int32_t q = 0; q < m; ++q) {   // pass 2 (velocities and diameters gathered here: contacts only)
            const std::int32_t i = ci[q], j = cj[q];
            PairForce pf;
            const double si = diameter_of<Uniform>(c, i), sj = diameter_of<Uniform>(c, j);
            const double r = std::sqrt(bdx[q] * bdx[q] + bdy[q] * bdy[q]);   // the same rr as pass 1's
            if constexpr (!Uniform) {
                bsi[q] = si;
                bsj[q] = sj;
            }
            pair_force<Law, Damping, Tangential>(law, c, bdx[q], bdy[q], r, si, sj, c.vx[i] - c.vx[j],
                                                 c.vy[i] - c.vy[j], Tangential ? c.w[i] : 0.0,
                                                 Tangential ? c.w[j] : 0.0, pf);
            pf_block.store(q, r, pf);
        }
        for (std::int32_t q = 0; q < m; ++q) {   // pass 3
            const std::int32_t i = ci[q], j = cj[q];
            if (i != row) {
                flush_row();
                row = i;
                fxi = fyi = fdxi = fdyi = ti = txi = tyi = 0.0;
            }
            const PairForceBlock<kBlock>& f = pf_block;
            const double sij = Uniform ? 0.5 * (c.sigma_uniform + c.sigma_uniform) : 0.5 * (bsi[q] + bsj[q]);
            if (f.r[q] < worst * sij) {
                worst = f.r[q] / sij;
                c.overlap_i = i;
                c.overlap_j = j;
            }
            u += f.energy[q];
            fxi += f.fx[q];
            fyi += f.fy[q];
            c.fx[j] -= f.fx[q];
            c.fy[j] -= f.fy[q];
            fdxi += f.fdx[q];
            fdyi += f.fdy[q];
            c.fdx[j] -= f.fdx[q];
            c.fdy[j] -= f.fdy[q];
            if constexpr (Tangential) {
                ti += f.tau_i[q];
                c.torque[j] += f.tau_j[q];
                txi += f.tx[q];
                tyi += f.ty[q];
                c.fgtx[j] -= f.tx[q];
                c.fgty[j] -= f.ty[q];
            }
        }
    }
    flush_row();
}

// Grain-base contacts, blocked like the grain pairs: pass 1 (base_contacts) writes every
// candidate disk of the grain's base cell (soft/base_bins.hpp) to the block and keeps those
// within range without a branch; only the grain, the candidate and the separation are stored (a
// grain's diameter, velocity and spin are gathered into the block at its flush, for the kept
// contacts only: the stores bound pass 1); pass 2 evaluates the kept contacts independently
// (vectorised: it reads only the block's arrays); pass 3 adds them up in exactly the order of a loop over the
// grains and their disks, so the sums are those of the plain loop.
template <class Law, bool Damping, bool Tangential, bool Uniform>
struct BaseBlock {
    static constexpr std::int32_t kSize = 128;
    std::int32_t m = 0;
    std::int32_t grain[kSize], cand[kSize];
    double dx[kSize], dy[kSize], rr[kSize], si[kSize], vx[kSize], vy[kSize], w[kSize];

    // Out of line: inlined, it would crowd pass 1's loop out of registers.
    [[gnu::noinline]] void flush(const Law& law, ForceContext& c, double& u, double& worst, double& base_fy,
                                 double& base_fdy, double& base_fty) {
        PairForceBlock<kSize> f;
        const double sb = c.base_sigma, base_v = c.base_v;
        for (std::int32_t q = 0; q < m; ++q) {   // the kept contacts' grain data, gathered
            const std::int32_t i = grain[q];
            si[q] = diameter_of<Uniform>(c, i);
            vx[q] = c.vx[i];
            vy[q] = c.vy[i] - base_v;
            w[q] = Tangential ? c.w[i] : 0.0;
        }
        for (std::int32_t q = 0; q < m; ++q) {   // pass 2 (reads only the block: it vectorises)
            PairForce pf;
            const double r = std::sqrt(rr[q]);
            pair_force<Law, Damping, Tangential>(law, c, dx[q], dy[q], r, si[q], sb, vx[q], vy[q], w[q], 0.0, pf);
            f.store(q, r, pf);
        }
        // Room for this block's records, checked once per block rather than per contact.
        std::vector<BaseContactDissipation>& records = *c.base_dissipation;
        if (c.base_dissipation_count + static_cast<std::size_t>(m) > records.size())
            records.resize(std::max(2 * records.size(), c.base_dissipation_count + kSize));
        BaseContactDissipation* rec = records.data() + c.base_dissipation_count;
        if (c.base_terms) {   // the per-contact terms of the base's force, for the ledger
            std::vector<BaseContactTerms>& terms = *c.base_terms;
            if (terms.size() < records.size()) terms.resize(records.size());
            BaseContactTerms* term = terms.data() + c.base_dissipation_count;
            for (std::int32_t q = 0; q < m; ++q) term[q] = {f.fy[q], f.fdy[q], f.ty[q], f.energy[q]};
        }
        c.base_dissipation_count += static_cast<std::size_t>(m);
        for (std::int32_t q = 0; q < m; ++q) {   // pass 3
            const std::int32_t i = grain[q];
            const double sij = 0.5 * (si[q] + sb);
            if (f.r[q] < worst * sij) {
                worst = f.r[q] / sij;
                c.overlap_i = i;
                c.overlap_j = -1 - static_cast<std::int64_t>(c.base->cand_disk[cand[q]]);
            }
            u += f.energy[q];
            c.fx[i] += f.fx[q];
            c.fy[i] += f.fy[q];
            c.fdx[i] += f.fdx[q];
            c.fdy[i] += f.fdy[q];
            if constexpr (Tangential) c.torque[i] += f.tau_i[q];
            base_fy += f.fy[q];
            base_fdy += f.fdy[q];
            // Channels: fd = normal damping + t (pair_force adds t last, so fd - t is the normal
            // part to rounding; recovered here to keep PairForce small).
            rec[q] = {i, f.fdx[q] - f.tx[q], f.fdy[q] - f.ty[q], f.tx[q], f.ty[q], Tangential ? f.tau_i[q] : 0.0};
            if constexpr (Tangential) base_fty += f.ty[q];
        }
        m = 0;
    }
};

// Grains grain_begin .. grain_end - 1, or, given a list of ascending grain indices, the listed
// grains grains[grain_begin] .. grains[grain_end - 1] (the threaded kernel's own grains).
template <class Law, bool Damping, bool Tangential, bool Uniform>
void base_contacts(const Law& law, ForceContext& c, double& u, double& worst, double& base_fy, double& base_fdy,
                   double& base_fty, std::int32_t grain_begin, std::int32_t grain_end,
                   const std::int32_t* grains = nullptr) {
    BaseBlock<Law, Damping, Tangential, Uniform> blk;
    const BaseBins& b = *c.base;
    const double sb = c.base_sigma, width = c.width, half_w = 0.5 * c.width;
    const double range_factor = law.range(1.0);
    const std::int32_t* cell_start = b.cell_start.data();
    const double *cand_x = b.cand_x.data(), *cand_y = b.cand_y.data();
    // Only about one grain in eight is within the band of the base's reach, in no order the
    // branch predictor could learn: those are picked out first without a branch, a chunk at a
    // time, and only they take the cell lookup and the candidate scan.
    constexpr std::int32_t kChunk = 256;
    std::int32_t near[kChunk];
    const double lo = b.grid_bottom + c.base_y, hi = b.grid_top + c.base_y;
    for (std::int32_t i0 = grain_begin; i0 < grain_end; i0 += kChunk) {
        const std::int32_t i1 = std::min(grain_end, i0 + kChunk);
        std::int32_t nn = 0;
        if (grains)
            for (std::int32_t q = i0; q < i1; ++q) {
                const std::int32_t i = grains[q];
                near[nn] = i;
                nn += (c.y[i] >= lo) & (c.y[i] < hi);
            }
        else
            for (std::int32_t i = i0; i < i1; ++i) {
                near[nn] = i;
                nn += (c.y[i] >= lo) & (c.y[i] < hi);
            }
        for (std::int32_t q = 0; q < nn; ++q) {   // pass 1
            const std::int32_t i = near[q];
            const double xi = c.x[i], yrel = c.y[i] - c.base_y;
            const int cell = b.cell_of(xi, yrel);
            if (cell < 0) continue;   // a grain at the band's edge that rounding put just outside
            const double rc = range_factor * 0.5 * (diameter_of<Uniform>(c, i) + sb);
            const double rc2 = rc * rc;
            for (std::int32_t k = cell_start[cell]; k < cell_start[cell + 1]; ++k) {
                double dx = xi - cand_x[k];
                if (dx > half_w) dx -= width;
                else if (dx < -half_w) dx += width;
                const double dy = yrel - cand_y[k];
                const double rr = dx * dx + dy * dy;
                const std::int32_t m = blk.m;
                blk.grain[m] = i;
                blk.cand[m] = k;
                blk.dx[m] = dx;
                blk.dy[m] = dy;
                blk.rr[m] = rr;
                blk.m = m + (rr < rc2);
                if (blk.m == blk.kSize) blk.flush(law, c, u, worst, base_fy, base_fdy, base_fty);
            }
        }
    }
    blk.flush(law, c, u, worst, base_fy, base_fdy, base_fty);
}

template <class Law, bool Damping, bool Tangential, bool Uniform>
void compute_contact_forces(ForceContext& c) {
    const Law law = make_law<Law>(c);
    double u = 0.0;
    double worst = law.min_distance(1.0);   // smallest r/sigma below the limit seen so far

    if (c.periodic_y) grain_contacts<Law, Damping, Tangential, Uniform, true>(law, c, u, worst);
    else grain_contacts<Law, Damping, Tangential, Uniform, false>(law, c, u, worst);

    double base_fy = 0.0, base_fdy = 0.0, base_fty = 0.0;
    if (c.base && !c.base->empty())
        base_contacts<Law, Damping, Tangential, Uniform>(law, c, u, worst, base_fy, base_fdy, base_fty, 0,
                                                         static_cast<std::int32_t>(c.n));
    c.potential_elastic = u;
    c.base_force_y = base_fy;
    c.base_dissipative_y = base_fdy;
    c.base_tangential_y = base_fty;
    c.overlap_ratio = worst;
}

using ForceKernel = void (*)(ForceContext&);

// The kernel for a contact law (parsed once from contact.repulsion) and the three flags
// (uniform: ForceContext::sigma_uniform is every grain's diameter).
ForceKernel select_force_kernel(core::ContactLawKind law, bool damping, bool tangential, bool uniform);

}  // namespace sawflow::soft
