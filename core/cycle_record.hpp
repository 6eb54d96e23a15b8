// What an engine reports for each completed cycle (lowest point to lowest point of the base).
#pragma once

#include <cstdint>
#include <vector>

#include "core/energy_ledger.hpp"

namespace sawflow::core {

struct CycleRecord {
    std::int64_t cycle = 0;    // 0-based index of the cycle since the engine was created
    double time_end = 0.0;
    double flow = 0.0;         // total unwrapped x displacement / (N * period)
    std::vector<double> stratum_displacement;
    std::vector<std::int64_t> stratum_count;
    // kinetic_* and potential_* at the end of the cycle; work_base, work_walls and dissipated over
    // the cycle.
    EnergyLedger energy;
    std::int64_t top_wall_hits = 0;   // reflections at the top wall during the cycle
};

}  // namespace sawflow::core
