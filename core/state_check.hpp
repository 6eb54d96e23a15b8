// The argument checks of an engine's set_state, shared by both engines: any subset of the state
// may be given (an empty vector keeps that part); new diameters may change the grain count,
// and then positions and velocities must come with them.  Diameters are positive, finite and
// at most grains.diameter_max (each engine's contact search is sized for it); every value is
// finite.  Throws std::invalid_argument naming the array, the index and the value, after
// `caller` ("set_state", or "restore" when an engine checks a checkpoint's state).
#pragma once

#include <cstddef>
#include <vector>

namespace sawflow::core {

// Returns the grain count of the state after the update.
std::size_t checked_state_size(std::size_t current, const std::vector<double>& x, const std::vector<double>& y,
                               const std::vector<double>& vx, const std::vector<double>& vy,
                               const std::vector<double>& omega, const std::vector<double>& diameter,
                               double diameter_max, const char* caller = "set_state");

}  // namespace sawflow::core
