// The hard engine's no-overlap invariant, checked from outside the event loop: the largest
// overlap (contact distance minus centre distance) over grain pairs, grains and the base, and
// grains and the walls, with every grain at time t on its own flight from its local time.  It
// assigns cells afresh (the engine's own assignment may lag a rounding behind at a cell face),
// so it trusts nothing the event loop maintains.  Used to refuse bad initial and set states,
// for max_overlap() in tests, and after every event in the debug mode (set_check_overlaps):
// O(N), never on the event path.
#pragma once

#include <string>
#include <vector>

#include "hard/base_candidates.hpp"
#include "hard/cell_grid.hpp"

namespace sawflow::hard {

// The grains as the engine stores them: positions and velocities at local times tl.
struct GrainFlights {
    const std::vector<double>& x;
    const std::vector<double>& y;
    const std::vector<double>& vx;
    const std::vector<double>& vy;
    const std::vector<double>& tl;
    const std::vector<double>& radius;
    double g;   // gravity along -y
};

// What bounds the grains besides each other.
struct OverlapBounds {
    double width, height;
    bool periodic_y, top_wall, floor_wall;   // the floor is y = 0 (a closed box without base)
    const BaseCandidates* base;              // nullptr without a base
    bool base_segments;                      // the base's points are polyline corners (for names)
    double base_y;                           // y_b(t)
};

// The worst overlap at t, 0 if none; `where` (if not null, and if there is an overlap) names the
// worst pair ("grains 3 and 7", "grain 2 and base disk 40", ...).
double max_overlap(const GrainFlights& grains, double t, const OverlapBounds& bounds, const CellGrid& grid,
                   std::string* where);

}  // namespace sawflow::hard
