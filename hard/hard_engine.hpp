// The event-driven hard-disk engine (shared/DESIGN.md, "Event-driven engine"): the same scene
// as the soft engine, with grains as hard disks of the same diameters, masses and moments of
// inertia, colliding instantaneously with Walton's rule or, with hard.tangential = "soft", the
// tangential impulse tabulated from the soft collision (hard/collision_rules.hpp,
// hard/tangential_law.hpp), and flying
// on exact parabolas under gravity between collisions.  The base (disks, or the polyline's
// segments and corners) moves as y_b(t) = A sin(2 pi f t) with infinite mass.
//
// Time starts at the first lowest point t_0 = 3T/4, as in the soft engine, and cycle k runs over
// [t_0 + kT, t_0 + (k+1)T].  Grains are advanced lazily (each has a local time); at every cycle
// boundary all grains are synchronised to the boundary time, the observers sample, and the
// event calendar is rebuilt from that state alone.  A checkpoint taken there therefore restarts
// bit for bit.
//
// Energy ledger: free flight conserves K + U_gravity exactly, so the ledger changes only at
// events: a grain-grain collision books its kinetic-energy loss as dissipation; a base collision
// books the work u_b J_y of the base's impulse J (u_b: the base's velocity) and the dissipation
// W - dK.  The closure is exact up to rounding.  Each collision's loss is also booked by channel
// (normal or tangential, grain-grain or grain-base; core::DissipationChannels), the normal part
// from its formula and the tangential as the rest, so the channels add up to it to rounding.
//
// Grains at rest.  Below Gamma = A omega^2 / g = 1 (or on a fixed base) a grain's bounces on the
// base die out in a finite time: infinitely many events, which the TC model and the velocity
// threshold only slow to some 10^4 per grain per unit time.  So a grain that meets its support
// (the base, or a grain at rest) with its whole velocity relative to the base and the speed of
// its rim below hard.velocity_threshold, from above, while the base holds it (y_b'' > -g, i.e.
// y_b < g / omega^2 for the sinusoidal drive), comes to rest: it takes the base's velocity and no
// spin (booked as a collision: base work u_b J_y, the rest of its kinetic energy relative to the
// base dissipated) and moves with the base, at no event cost, while the base's contact force
// does the work that changes its K + U (booked as base work, so the ledger still closes to
// rounding).  It flies off again, with the base's velocity, at the lift-off, where the base's
// downward acceleration reaches g (sin(omega t) = 1 / Gamma, rising: hard/collision_prediction.hpp
// lift_off_time; every resting grain at once), or when a flying grain hits it faster than the
// threshold from below (then with every resting grain it carries), unless that grain met what
// the base carries within tc before: cornered between two of its parts (a steep face and a
// resting grain), it bounces off the resting grain as off the base, since releasing it into its
// own support at zero gap made the corner an inelastic collapse at one instant (an event
// storm; hard_engine.cpp, collide_with_resting).  A slow flying grain that lands on a
// resting grain comes to rest on it, so a bed at rest costs a few events per grain and cycle
// (its cell crossings as the base carries it) instead of the collapse's 10^4 per unit time.
// Which grains rest is part of the state (checkpoints carry it).
//
// The floor of a box without a base (base.kind = "none" under gravity) is such a support too: it
// stays elastic and specular, but a bed's lowest grains, trapped between it and the grains above,
// collapse onto it all the same (2e4 events per grain per cycle).  A grain meeting it slower than
// the threshold, moving along it slower than the threshold (it has no friction), rests on it
// (the last of its kinetic energy booked as grain-base dissipation), and the bed above settles
// onto those grains as above; the floor never moves and does no work, so nothing lifts off.  (The
// lid is no support: gravity pulls grains away from it.)
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/cycle_record.hpp"
#include "core/energy_ledger.hpp"
#include "core/scene.hpp"

namespace sawflow::hard {

// Counters since the engine was created (events by kind, and the collapse interventions).
struct HardStatistics {
    std::int64_t grain_collisions = 0;
    std::int64_t base_collisions = 0;
    std::int64_t wall_reflections = 0;     // top wall (and the floor of a base.kind = "none" box)
    std::int64_t cell_crossings = 0;
    std::int64_t horizon_events = 0;       // re-predictions at the end of a search horizon
    std::int64_t tc_elastic = 0;           // collisions made elastic by the TC model
    std::int64_t threshold_elastic = 0;    // collisions made elastic by hard.velocity_threshold
    std::int64_t stale_events = 0;         // calendar entries found invalid when they came up
    std::int64_t rest_entries = 0;         // grains brought to rest on the base or a resting grain
    std::int64_t rest_releases = 0;        // resting grains released by a grain hitting them
    std::int64_t lift_offs = 0;            // lift-off events (each releases every resting grain)
    // Sum over grain-grain collisions of r_ij . J_i (centre separation times the impulse on i):
    // the collisional virial, from which a hard-disk gas's pressure follows,
    // P A = N k T + virial / (2 t) in 2D (Allen & Tildesley, Computer Simulation of Liquids,
    // 2nd ed., sec. 2.4; Alder & Wainwright, J. Chem. Phys. 33, 1439 (1960)).
    double collision_virial = 0.0;
    std::int64_t events() const {
        return grain_collisions + base_collisions + wall_reflections + cell_crossings + horizon_events + lift_offs;
    }
};

// Everything needed to continue a run bit for bit; taken at a cycle boundary, where every grain
// is synchronised and the calendar is rebuilt from this state.
struct HardCheckpoint {
    std::int64_t cycle = 0;
    double time = 0.0;
    std::vector<double> x, y, vx, vy, omega, x_unwrapped, diameter, last_collision;
    std::vector<unsigned char> resting;   // 1 for a grain at rest on the base (empty: none)
    double work_base_total = 0.0, dissipated_total = 0.0;
    core::DissipationChannels dissipated_channels_total;
    std::int64_t top_wall_hits_total = 0;
    HardStatistics statistics;
    std::vector<unsigned char> rng_state;
};

class HardEngineImpl;

class HardEngine {
public:
    explicit HardEngine(const core::Scene& scene);
    ~HardEngine();
    HardEngine(HardEngine&&) noexcept;
    HardEngine& operator=(HardEngine&&) noexcept;

    // Advance by whole cycles (from the current time to the n-th next lowest point).
    std::vector<core::CycleRecord> advance_cycles(std::int64_t n);
    // Process every event up to t, then synchronise all grains at t; returns the cycles
    // completed on the way.
    std::vector<core::CycleRecord> advance_to(double t);

    double time() const;
    double period() const;
    std::int64_t cycle() const;    // index of the cycle in progress
    std::size_t size() const;

    // Copies, grain by grain, at time() (grains are synchronised first).
    std::vector<double> x() const, y() const, vx() const, vy() const, omega() const;
    std::vector<double> diameter() const, mass() const;
    std::vector<double> x_unwrapped() const;
    double base_offset() const;    // y_b(t) now

    // Replace any subset of the state (empty vector = keep), as SoftEngine::set_state.  A state
    // with overlapping grains, or a grain overlapping the base or outside the box, is refused
    // with std::invalid_argument naming the grains.
    void set_state(const std::vector<double>& x, const std::vector<double>& y,
                   const std::vector<double>& vx, const std::vector<double>& vy,
                   const std::vector<double>& omega, const std::vector<double>& diameter);

    // Ledger so far: K and U now, work and dissipation since the engine was created.
    core::EnergyLedger energy() const;
    std::int64_t top_wall_hits() const;
    const HardStatistics& statistics() const;

    // Largest overlap (contact distance minus centre distance, over grain pairs and grain-base
    // pairs) in the current state, 0 if none: the no-overlap invariant, for tests.
    double max_overlap() const;
    // Debug aid: check the no-overlap invariant (within 1e-9 of a diameter) after every event and
    // throw std::logic_error naming the event when it fails.  Slow (O(N) per event).
    void set_check_overlaps(bool on);

    // Only at a cycle boundary (after advance_cycles, or at construction).
    HardCheckpoint checkpoint() const;
    void restore(const HardCheckpoint& c);

private:
    std::unique_ptr<HardEngineImpl> impl_;
};

}  // namespace sawflow::hard
