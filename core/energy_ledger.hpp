// Energy ledger shared by both engines (shared/DESIGN.md "Measurements").
// kinetic and potential are values at one instant; work_base and dissipated are totals over an
// interval.  Closure: (K + U)(t2) - (K + U)(t1) = work_base - dissipated over [t1, t2].
#pragma once

namespace sawflow::core {

struct EnergyLedger {
    double kinetic_translational = 0.0;
    double kinetic_rotational = 0.0;
    double potential_gravity = 0.0;
    double potential_elastic = 0.0;
    double work_base = 0.0;    // work done by the base on the grains
    double dissipated = 0.0;   // energy removed by damping and friction (soft) or collisions (hard)

    double kinetic() const { return kinetic_translational + kinetic_rotational; }
    double potential() const { return potential_gravity + potential_elastic; }
    double total() const { return kinetic() + potential(); }
};

}  // namespace sawflow::core
