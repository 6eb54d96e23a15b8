#include "core/cycle_observer.hpp"

#include <cmath>

namespace sawflow::core {

CycleObserver::CycleObserver(const Scene& scene)
    : strata_(scene.measure.stratum,
              static_cast<std::int64_t>(std::ceil((scene.box.height + scene.drive.amplitude) / scene.measure.stratum)) +
                  1) {}

void CycleObserver::reassign(const std::vector<double>& y, double base_offset, const std::vector<double>& x_unwrapped) {
    std::vector<double> z(y.size());
    for (std::size_t i = 0; i < y.size(); ++i) z[i] = y[i] - base_offset;
    strata_.begin(z.data(), x_unwrapped.data(), z.size());
}

void CycleObserver::begin(const std::vector<double>& y, double base_offset, const std::vector<double>& x_unwrapped) {
    reassign(y, base_offset, x_unwrapped);
    work_base = work_walls = dissipated = 0.0;
    channels = DissipationChannels{};
    top_wall_hits = 0;
}

CycleRecord CycleObserver::end(std::int64_t cycle, double time_end, double period,
                               const std::vector<double>& x_unwrapped, const EnergyLedger& state) const {
    CycleRecord r;
    r.cycle = cycle;
    r.time_end = time_end;
    CycleFlow f = strata_.end(x_unwrapped.data(), x_unwrapped.size(), period);
    r.flow = f.flow;
    r.stratum_displacement = std::move(f.stratum_displacement);
    r.stratum_count = std::move(f.stratum_count);
    r.energy = state;
    r.energy.work_base = work_base;
    r.energy.work_walls = work_walls;
    r.energy.dissipated = dissipated;
    r.energy.channels = channels;
    r.top_wall_hits = top_wall_hits;
    return r;
}

}  // namespace sawflow::core
