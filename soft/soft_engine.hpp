// The soft-disk engine: the model of Levanon & Rapaport, PRE 64, 011304 (2001), in reduced units.
//
// Integrator: leapfrog in kick-drift-kick form (velocity Verlet), fixed step.  The damping and
// friction forces depend on velocity; at step n they see the predicted velocity
// v~_n = v_{n-1/2} + (dt/2) a_{n-1}, which is second-order accurate, so the scheme stays second
// order.  The step is adjusted down so that a base period holds an integer number of steps and
// every cycle starts exactly at a lowest point: dt = T / ceil(T / soft.dt).
//
// Time starts at the first lowest point t_0 = 3T/4 (the base at rest at its bottom), so that
// cycle k runs over [t_0 + kT, t_0 + (k+1)T].
//
// Energy ledger (exact discrete identity): with v_n = (v_{n-1/2} + v_{n+1/2})/2 the kinetic
// energy changes over a step by dt (F_n . v_n + tau_n w_n), so the work of the base at step n is
// dt v_b(t_n) F^base_y and the dissipation dt times minus the power of the damping and friction
// forces in the contacts' relative velocities; both are summed over a cycle with half weight at
// its two ends (trapezoid in the step index), which leaves only the O(dt^2) quadrature error of
// the conservative forces in the closure.  The sums over grains and base contacts are taken per
// block of 1024 grains (256 in a layer kept in the spatial order, below) and the blocks' sums
// added in order, so they are the same for any number of threads (one block, the plain sum, up
// to 1024 grains).
//
// Walls: a grain past the lid (or the floor of a box without a base) at the end of a drift is
// reflected, y -> 2 y_wall - y and v_y -> -v_y.  That keeps the kinetic identity above (the
// reflection comes after v_{n+1/2} is formed), but the force terms of the step's two ledger
// entries then see v_{n+1/2} and -v_{n+1/2} and book no work in y, while the grain moved by
// y_{n+1} - y_n against the total force F_n on it (gravity and contacts).  The ledger books
// (m g - F^contact_y)(y_{n+1} - y_n) of each reflection as work_walls, so the closure keeps
// (to O(dt^2)) the quadrature error it has without walls; work_walls itself is the size of the
// reflections' error of the dynamics, O(dt |v_y|) per reflection (docs/validation/extremes.md).
// The drift stores those terms only while a wall is within one step's reach of some grain (no
// grain slower than the runaway limit moves more than dt v_limit): a layer far below its lid
// pays two reductions per grain, not two stores.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "core/cycle_record.hpp"
#include "core/energy_ledger.hpp"
#include "core/scene.hpp"
#include "soft/simd_path.hpp"

namespace sawflow::soft {

// Everything needed to continue a run bit for bit; taken at a cycle boundary.
struct SoftCheckpoint {
    std::int64_t step = 0;
    std::int64_t cycle = 0;
    std::vector<double> x, y, vx, vy, omega, fx, fy, torque, x_unwrapped, diameter;
    // The damping and friction part of fy at the boundary, which the next drift's walls' work
    // reads; empty in checkpoints from before it was kept (restore then uses fy's part at the
    // restored state's velocities: the trajectory is the same, a reflection in the first step
    // books a slightly different walls' work).
    std::vector<double> fy_dissipative;
    // {work_base, dissipated, its 4 channels} of the boundary step (full weight); 2 values in
    // checkpoints from before the channels (their boundary channels then count as 0).
    std::vector<double> boundary_power;
    double work_base_total = 0.0, dissipated_total = 0.0;
    double work_walls_total = 0.0;   // 0 in checkpoints from before the walls' work was booked
    core::DissipationChannels dissipated_channels_total;
    std::int64_t top_wall_hits_total = 0;
    std::int64_t neighbour_rebuilds = 0;   // builds so far, so a resumed run reports the same count
    std::vector<unsigned char> rng_state;
};

class SoftEngineImpl;

class SoftEngine {
public:
    // threads: how many threads one step uses (1: the serial kernels; any count gives the same
    // trajectory and ledger bit for bit, soft/threaded_forces.hpp); default_threads() is every
    // core this process may run on.  The threads are started when a step first uses them and
    // kept until the engine is destroyed.
    explicit SoftEngine(const core::Scene& scene, int threads = 1);
    ~SoftEngine();
    SoftEngine(SoftEngine&&) noexcept;
    SoftEngine& operator=(SoftEngine&&) noexcept;

    // Advance by whole cycles (from the current time to the n-th next lowest point).
    std::vector<core::CycleRecord> advance_cycles(std::int64_t n);
    // Advance to the last step at or before t; returns the cycles completed on the way.
    std::vector<core::CycleRecord> advance_to(double t);

    double time() const;
    double dt() const;
    double period() const;
    std::int64_t step() const;
    std::int64_t cycle() const;    // index of the cycle in progress
    std::size_t size() const;

    // Copies, grain by grain.
    std::vector<double> x() const, y() const, vx() const, vy() const, omega() const;
    std::vector<double> diameter() const, mass() const;
    std::vector<double> x_unwrapped() const;
    double base_offset() const;    // y_b(t) now

    // Replace any subset of the state (empty vector = keep).  A new diameter vector may change
    // the number of grains (diameters at most grains.diameter_max); then every other given vector
    // must have that length and positions and velocities must be given.  Forces are recomputed; the cycle in progress restarts its
    // strata assignment from the new state.
    void set_state(const std::vector<double>& x, const std::vector<double>& y,
                   const std::vector<double>& vx, const std::vector<double>& vy,
                   const std::vector<double>& omega, const std::vector<double>& diameter);

    // Ledger so far: K and U now, work and dissipation since the engine was created.
    core::EnergyLedger energy() const;
    std::int64_t top_wall_hits() const;
    std::int64_t neighbour_rebuilds() const;
    // The most threads a step uses, 1 to max_threads; a step uses at most one per
    // grains_per_thread() grains (default_grains_per_thread: a smaller layer runs serially, where
    // the threads' barriers would cost more than they save -- at 1800 grains two threads gave
    // 1.17x, at 3600 1.5x; every layer it splits by default is in the spatial order, which the
    // team needs to run well; tests lower it to run small scenes threaded).
    int threads() const;
    void set_threads(int threads);
    // The threads a step of this layer uses: threads(), at most one per grains_per_thread().
    int threads_used() const;
    std::int64_t grains_per_thread() const;
    void set_grains_per_thread(std::int64_t n);
    // Layers of at least spatial_order_grains() grains (soft.spatial_order_grains, default 1:
    // every layer) are kept internally in a spatial order, renumbered at every cycle boundary and
    // set_state (soft_engine.cpp, `order`): every thread count gives the same trajectory, which
    // differs from the user's order's in rounding only; the interface is always in the user's
    // order.  Smaller layers keep the user's order (4096: the trajectories of the versions up to
    // 5367ab1, 2026-12-17).  A change renumbers the layer at once.
    std::int64_t spatial_order_grains() const;
    void set_spatial_order_grains(std::int64_t n);
    // soft.spatial_order_grains's default (core::SoftParams).
    static constexpr std::int64_t default_spatial_order_grains = core::SoftParams{}.spatial_order_grains;
    static constexpr std::int64_t default_grains_per_thread = 2048;
    static int default_threads();
    static constexpr int max_threads = 1024;

    // The copy of the hot loops a step runs (soft/simd_path.hpp): native_simd_path() unless set;
    // every path gives the same trajectory bit for bit.  A path this build or CPU lacks is refused.
    SimdPath simd_path() const;
    void set_simd_path(SimdPath path);

    // Only at a cycle boundary (after advance_cycles, or at construction).
    SoftCheckpoint checkpoint() const;
    void restore(const SoftCheckpoint& c);

    // The largest soft.dt the engine accepts for this scene (the step it uses is soft.dt /
    // sqrt(contact.stiffness_scale), see core::ScaledContact), for messages and tests.
    static double max_stable_dt(const core::Scene& scene);

private:
    std::unique_ptr<SoftEngineImpl> impl_;
};

}  // namespace sawflow::soft
