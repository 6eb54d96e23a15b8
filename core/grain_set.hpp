// Initial grains (Levanon & Rapaport 2001; shared/DESIGN.md "The model"):
// diameters uniform in [diameter_min, diameter_max], mass m = sigma^2 (2D area scaling, a
// unit-diameter grain has unit mass), moment of inertia I = m sigma^2 / 8 (uniform disk),
// placed on a square grid (columns across the width, layers rows of unit spacing) above the
// highest reach of the base, with speed initial_speed in a random direction, no spin.
// Random numbers come from GSL's mt19937 seeded from grains.seed (portable across platforms);
// draws in order: all diameters, then one direction angle per grain.
#pragma once

#include <vector>

#include "core/base_geometry.hpp"
#include "core/scene.hpp"

namespace sawflow::core {

struct GrainSet {
    std::vector<double> x, y, vx, vy, omega, diameter, mass, inertia;
    std::vector<unsigned char> rng_state;   // gsl_rng state after generation (for checkpoints)
    std::size_t size() const { return diameter.size(); }
};

// Lowest y at which the first grid row is placed: above the base's highest reach A + H + d_b/2
// by more than the WCA cut, y = A + H + d_b/2 + 2^(1/6) d_max/2 + 0.05 (H = 0 for a flat base;
// the 0.05 widens to (2^(1/6) - 1) d_b/2 + 0.01 for base disks larger than about 0.65), and
// d_max/2 for base.kind = "none".  generate_grains validates the scene first.
double grid_first_row_y(const Scene& scene);

GrainSet generate_grains(const Scene& scene);

}  // namespace sawflow::core
