// Initial grains: diameters, masses, grid positions and random velocities (Levanon & Rapaport
// 2001: "grains positioned on a rectangular grid with unit spacing", sizes uniform in [0.9, 1];
// shared/DESIGN.md "The model" and convention 9 on portable randomness).
#include "core/grain_set.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <stdexcept>

#include <gsl/gsl_rng.h>

#include "core/contact_laws.hpp"

namespace sawflow::core {

double grid_first_row_y(const Scene& scene) {
    const double d_max = scene.grains.diameter_max;
    // No base: the bottom row touches y = 0, the bottom of a periodic or walled box.
    const BaseKind kind = base_kind(scene.base);
    if (kind == BaseKind::none) return 0.5 * d_max;

    // Highest reach of the base (lab frame): the drive lifts the tooth tips (height H, 0 for a
    // flat base) by the amplitude A.  A grain is out of reach of a base disk of diameter d_b when
    // their centres are farther apart than the WCA cut 2^(1/6) (d_b + d) / 2 (Levanon & Rapaport
    // 2001, f^r); the largest grain cut is taken, and the disk's half-diameter plus a 0.05 margin
    // stands in for its share of it (d_b/2 + 0.05 >= 2^(1/6) d_b/2 holds for the paper's
    // d_b = 0.33).  For disks larger than about 0.65 the margin is widened so that the grid
    // still clears the true cut by 0.01; for the paper's base the result is
    // A + H + d_b/2 + 2^(1/6) d_max/2 + 0.05.
    constexpr double kWcaRange = WcaLaw::kRangeFactor;   // 2^(1/6)
    const double height = kind == BaseKind::sawtooth ? scene.base.height : 0.0;
    const double d_b = scene.base.disk_diameter;
    const double margin = std::max(0.05, (kWcaRange - 1.0) * 0.5 * d_b + 0.01);
    return scene.drive.amplitude + height + 0.5 * d_b + kWcaRange * 0.5 * d_max + margin;
}

GrainSet generate_grains(const Scene& scene) {
    scene.validate();
    const Grains& gp = scene.grains;
    const auto n = static_cast<std::size_t>(gp.count());

    std::unique_ptr<gsl_rng, void (*)(gsl_rng*)> rng(gsl_rng_alloc(gsl_rng_mt19937), gsl_rng_free);
    if (!rng) throw std::runtime_error("generate_grains: could not allocate the GSL generator");
    // Validation keeps the seed within mt19937's 32 bits.  GSL maps seed 0 to its default 4357.
    gsl_rng_set(rng.get(), static_cast<unsigned long>(gp.seed));

    GrainSet g;
    g.diameter.resize(n);
    g.mass.resize(n);
    g.inertia.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
        const double d = gp.diameter_min + (gp.diameter_max - gp.diameter_min) * gsl_rng_uniform(rng.get());
        g.diameter[i] = d;
        g.mass[i] = d * d;                  // 2D area scaling: a unit-diameter grain has unit mass
        g.inertia[i] = g.mass[i] * d * d / 8.0;   // uniform disk, I = m (d/2)^2 / 2
    }

    g.vx.resize(n);
    g.vy.resize(n);
    g.omega.assign(n, 0.0);
    for (std::size_t i = 0; i < n; ++i) {
        const double angle = 2.0 * M_PI * gsl_rng_uniform(rng.get());
        g.vx[i] = gp.initial_speed * std::cos(angle);
        g.vy[i] = gp.initial_speed * std::sin(angle);
    }

    // Square grid: column spacing width / columns (>= d_max by validation, also across the
    // periodic boundary), rows at unit spacing; grain index = row * columns + column.
    g.x.resize(n);
    g.y.resize(n);
    const double spacing = scene.box.width / static_cast<double>(gp.columns);
    const double y0 = grid_first_row_y(scene);
    const auto columns = static_cast<std::size_t>(gp.columns);
    for (std::size_t i = 0; i < n; ++i) {
        const std::size_t row = i / columns, col = i % columns;
        g.x[i] = (static_cast<double>(col) + 0.5) * spacing;
        g.y[i] = y0 + static_cast<double>(row);
    }

    const auto* state = static_cast<const unsigned char*>(gsl_rng_state(rng.get()));
    g.rng_state.assign(state, state + gsl_rng_size(rng.get()));
    return g;
}

}  // namespace sawflow::core
