// Energy ledger shared by both engines (shared/DESIGN.md "Measurements").
// kinetic and potential are values at one instant; work_base, work_walls and dissipated are
// totals over an interval.  Closure: (K + U)(t2) - (K + U)(t1) = work_base + work_walls -
// dissipated over [t1, t2].
#pragma once

#include <cstddef>
#include <vector>

namespace sawflow::core {

// The dissipation split by channel: the normal (damping along the line of centres, or the
// restitution loss) and the tangential (friction: viscous and Coulomb, or the collision's
// tangential loss) parts, each for grain-grain and grain-base contacts.  They add up to
// EnergyLedger::dissipated to rounding (the engines compute the total by its own formula, so its
// bits are those it always had; soft/soft_engine.hpp and hard/collision_rules.hpp say how).
struct DissipationChannels {
    double normal_grain = 0.0;
    double tangential_grain = 0.0;
    double normal_base = 0.0;
    double tangential_base = 0.0;

    double sum() const { return (normal_grain + tangential_grain) + (normal_base + tangential_base); }
    DissipationChannels& operator+=(const DissipationChannels& o) {
        normal_grain += o.normal_grain;
        tangential_grain += o.tangential_grain;
        normal_base += o.normal_base;
        tangential_base += o.tangential_base;
        return *this;
    }
};

struct EnergyLedger {
    double kinetic_translational = 0.0;
    double kinetic_rotational = 0.0;
    double potential_gravity = 0.0;
    double potential_elastic = 0.0;
    double work_base = 0.0;    // work done by the base on the grains
    // Work done by the box's flat walls (the lid, and the floor of a box without a base).  The
    // hard engine's reflections are exact and do none.  The soft engine's reflection at the end
    // of a drift keeps |v| but moves the grain by up to dt |v_y| against gravity and its contacts:
    // an error of the discrete dynamics of order dt per reflection, booked here so that the
    // ledger closes and the error is seen (soft/soft_engine.hpp).
    double work_walls = 0.0;
    double dissipated = 0.0;   // energy removed by damping and friction (soft) or collisions (hard)
    DissipationChannels channels;   // dissipated by channel (same interval)
    // The translational kinetic energy relative to the centre-of-mass velocity,
    // sum_i m_i |v_i - V|^2 / 2 with V = sum_i m_i v_i / sum_i m_i (an instantaneous value, like
    // kinetic_*): N times the 2-D granular temperature.  At the end of a cycle (the base's lowest
    // point) it is the fluidization measure's numerator (python/sawflow/result.py,
    // Result.fluidization).
    double kinetic_fluctuation = 0.0;

    double kinetic() const { return kinetic_translational + kinetic_rotational; }
    double potential() const { return potential_gravity + potential_elastic; }
    double total() const { return kinetic() + potential(); }
};

// kinetic_fluctuation of grains with masses m and velocities (vx, vy): two passes (the mean
// velocity first), free of the cancellation of K - M V^2 / 2.
inline double fluctuation_kinetic_energy(const std::vector<double>& m, const std::vector<double>& vx,
                                         const std::vector<double>& vy) {
    double mass = 0.0, px = 0.0, py = 0.0;
    for (std::size_t i = 0; i < m.size(); ++i) {
        mass += m[i];
        px += m[i] * vx[i];
        py += m[i] * vy[i];
    }
    if (!(mass > 0.0)) return 0.0;
    const double ux = px / mass, uy = py / mass;
    double k = 0.0;
    for (std::size_t i = 0; i < m.size(); ++i) {
        const double dx = vx[i] - ux, dy = vy[i] - uy;
        k += 0.5 * m[i] * (dx * dx + dy * dy);
    }
    return k;
}

}  // namespace sawflow::core
