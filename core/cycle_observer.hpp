// What both engines measure over one cycle (a lowest point of the base to the next), as one
// accumulator that knows nothing of the engine (shared/DESIGN.md, convention 7): the strata
// assignment at the start (core::StrataFlow, from the heights z = y - y_b above the base), the
// base's work, the walls' work, the dissipation and the top-wall reflections the engine books during the cycle,
// and the cycle's record at the end.
#pragma once

#include <cstdint>
#include <vector>

#include "core/cycle_record.hpp"
#include "core/energy_ledger.hpp"
#include "core/scene.hpp"
#include "core/strata_flow.hpp"

namespace sawflow::core {

class CycleObserver {
public:
    // Strata of measure.stratum, enough of them to cover the box above the base's lowest point.
    explicit CycleObserver(const Scene& scene);

    // Starts a cycle: strata from z = y - base_offset, and the cycle's sums at zero.
    void begin(const std::vector<double>& y, double base_offset, const std::vector<double>& x_unwrapped);
    // After a new state in the middle of a cycle: strata assigned again, the sums so far kept.
    void reassign(const std::vector<double>& y, double base_offset, const std::vector<double>& x_unwrapped);
    // The record of the cycle that ends now; `state` supplies K and U at its end.
    CycleRecord end(std::int64_t cycle, double time_end, double period, const std::vector<double>& x_unwrapped,
                    const EnergyLedger& state) const;

    // Booked by the engine during the cycle.
    double work_base = 0.0;
    double work_walls = 0.0;
    double dissipated = 0.0;
    DissipationChannels channels;
    std::int64_t top_wall_hits = 0;

private:
    StrataFlow strata_;
};

}  // namespace sawflow::core
