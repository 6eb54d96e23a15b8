// Energy ledger shared by both engines (shared/DESIGN.md "Measurements").
// kinetic and potential are values at one instant; work_base and dissipated are totals over an
// interval.  Closure: (K + U)(t2) - (K + U)(t1) = work_base - dissipated over [t1, t2].
#pragma once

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
    double dissipated = 0.0;   // energy removed by damping and friction (soft) or collisions (hard)
    DissipationChannels channels;   // dissipated by channel (same interval)

    double kinetic() const { return kinetic_translational + kinetic_rotational; }
    double potential() const { return potential_gravity + potential_elastic; }
    double total() const { return kinetic() + potential(); }
};

}  // namespace sawflow::core
