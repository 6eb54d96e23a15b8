// Rigid vertical motion of the base: y_b(t) = A sin(2 pi f t) (Levanon & Rapaport 2001).
// Lowest points, where cycles begin and end, are at t_k = (k + 3/4) / f.
#pragma once

#include <cmath>

#include "core/scene.hpp"

namespace sawflow::core {

struct DriveMotion {
    double amplitude;
    double omega;   // 2 pi f
    double period;

    explicit DriveMotion(const Drive& d)
        : amplitude(d.amplitude), omega(2.0 * M_PI * d.frequency), period(1.0 / d.frequency) {}
    double position(double t) const { return amplitude * std::sin(omega * t); }
    double velocity(double t) const { return amplitude * omega * std::cos(omega * t); }
    // Time of the k-th lowest point (k = 0 is the first one after t = 0).
    double lowest_time(long long k) const { return (static_cast<double>(k) + 0.75) * period; }
};

}  // namespace sawflow::core
