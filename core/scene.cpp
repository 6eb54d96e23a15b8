// Validation of the scene tables (shared/DESIGN.md, "Conventions" 2 and 10): every check throws
// std::invalid_argument with one sentence that names the dotted TOML field, its value and what
// is allowed, so that a physicist can fix the input without reading this file.
#include "core/scene.hpp"

#include <cmath>
#include <initializer_list>
#include <limits>
#include <stdexcept>
#include <string>

#include "core/contact_laws.hpp"
#include "core/format.hpp"
#include "core/grain_set.hpp"

namespace sawflow::core {
namespace {

using core::fmt;   // the double overload, beside this one
std::string fmt(std::int64_t v) { return std::to_string(v); }

[[noreturn]] void fail(const std::string& sentence) { throw std::invalid_argument(sentence); }

void require_finite(const std::string& field, double v) {
    if (!std::isfinite(v)) fail(field + " = " + fmt(v) + " is not a finite number");
}

[[noreturn]] void out_of_range(const std::string& field, const std::string& value,
                               const std::string& allowed) {
    fail(field + " = " + value + " is out of range: must be " + allowed);
}

void require_positive(const char* field, double v, const char* why = nullptr) {
    require_finite(field, v);
    if (!(v > 0.0)) out_of_range(field, fmt(v), std::string("> 0") + (why ? std::string(" (") + why + ")" : ""));
}

void require_non_negative(const char* field, double v, const char* why = nullptr) {
    require_finite(field, v);
    if (!(v >= 0.0)) out_of_range(field, fmt(v), std::string(">= 0") + (why ? std::string(" (") + why + ")" : ""));
}

void require_int_at_least(const char* field, std::int64_t v, std::int64_t lo) {
    if (v < lo) out_of_range(field, fmt(v), "an integer >= " + fmt(lo));
}

void require_choice(const char* field, const std::string& v,
                    std::initializer_list<const char*> choices) {
    std::string list;
    for (const char* c : choices) {
        if (v == c) return;
        if (!list.empty()) list += ", ";
        list += std::string("\"") + c + "\"";
    }
    fail(std::string(field) + " = \"" + v + "\" is not one of " + list);
}

}  // namespace

void Box::validate() const {
    require_positive("box.width", width);
    require_positive("box.height", height);
}

void Grains::validate() const {
    require_int_at_least("grains.columns", columns, 1);
    require_int_at_least("grains.layers", layers, 1);
    require_positive("grains.diameter_min", diameter_min);
    require_positive("grains.diameter_max", diameter_max);
    if (diameter_min > diameter_max)
        fail("grains.diameter_min = " + fmt(diameter_min) + " must not exceed grains.diameter_max = " +
             fmt(diameter_max));
    require_non_negative("grains.initial_speed", initial_speed);
    // GSL's mt19937 keeps only the low 32 bits of the seed (gsl/rng/mt.c, mt_set), so larger
    // seeds would silently alias smaller ones; reject them instead.
    constexpr std::int64_t kMaxSeed = 4294967295LL;
    if (seed < 0 || seed > kMaxSeed)
        out_of_range("grains.seed", fmt(seed),
                     "an integer in [0, 4294967295] (GSL's mt19937 uses 32 bits of the seed)");
}

BaseKind base_kind(const Base& base) {
    require_choice("base.kind", base.kind, {"sawtooth", "flat", "none"});
    return base.kind == "sawtooth" ? BaseKind::sawtooth : base.kind == "flat" ? BaseKind::flat : BaseKind::none;
}

BaseSurface base_surface(const Base& base) {
    require_choice("base.surface", base.surface, {"disks", "segments"});
    return base.surface == "disks" ? BaseSurface::disks : BaseSurface::segments;
}

void Base::validate() const {
    const BaseKind shape = base_kind(*this);
    base_surface(*this);
    require_int_at_least("base.teeth", teeth, 1);
    // The tooth height only shapes a sawtooth; for flat and none it is ignored, but a non-finite
    // value is still a typo worth reporting.
    if (shape == BaseKind::sawtooth)
        require_positive("base.height", height, "the tooth height of a sawtooth base");
    else
        require_finite("base.height", height);
    require_finite("base.asymmetry", asymmetry);
    if (!(asymmetry > 0.0 && asymmetry < 1.0))
        out_of_range("base.asymmetry", fmt(asymmetry),
                     "strictly between 0 and 1 (the fraction of a tooth's width taken by its rising "
                     "face; the paper uses 0.99)");
    require_positive("base.disk_diameter", disk_diameter);
    require_positive("base.disk_spacing", disk_spacing);
    if (disk_spacing > disk_diameter)
        fail("base.disk_spacing = " + fmt(disk_spacing) + " exceeds base.disk_diameter = " +
             fmt(disk_diameter) +
             ": neighbouring base disks would not touch, and grains could slip between them; "
             "choose disk_spacing <= disk_diameter (the paper uses half the diameter)");
}

void Drive::validate() const {
    require_non_negative("drive.amplitude", amplitude);
    require_positive("drive.frequency", frequency, "the drive period is 1 / frequency");
}

void Contact::validate() const {
    contact_law_kind(repulsion);   // the one parser of the law names (core/contact_laws.hpp)
    require_non_negative("contact.gamma_n", gamma_n);
    require_non_negative("contact.gamma_s", gamma_s);
    require_non_negative("contact.mu", mu);
    require_positive("contact.k", k, "the linear-overlap stiffness");
    require_positive("contact.stiffness_scale", stiffness_scale,
                     "the factor on the contact stiffness, with gamma_n, gamma_s times its square root "
                     "and soft.dt over its square root");
}

void SoftParams::validate() const {
    require_positive("soft.dt", dt);
    require_positive("soft.skin", skin, "the Verlet-list skin");
    require_int_at_least("soft.spatial_order_grains", spatial_order_grains, 1);
}

void HardParams::validate() const {
    if (restitution_law == "constant") {
        require_finite("hard.restitution", restitution);
        if (!(restitution > 0.0 && restitution <= 1.0))
            out_of_range("hard.restitution", fmt(restitution),
                         "in (0, 1] (1 is an elastic collision), \"soft\" or a table [[v, e], ...]");
    } else if (restitution_law == "table") {
        if (restitution_speed.empty() || restitution_speed.size() != restitution_value.size())
            fail("hard.restitution: a table needs at least one [v, e] point, got " +
                 fmt(static_cast<std::int64_t>(restitution_speed.size())) + " speeds and " +
                 fmt(static_cast<std::int64_t>(restitution_value.size())) + " values");
        for (std::size_t k = 0; k < restitution_speed.size(); ++k) {
            const std::string at = "hard.restitution[" + std::to_string(k) + "]";
            require_finite(at + " speed", restitution_speed[k]);
            if (!(restitution_speed[k] >= 0.0))
                out_of_range(at + " speed", fmt(restitution_speed[k]), ">= 0");
            if (k > 0 && !(restitution_speed[k] > restitution_speed[k - 1]))
                out_of_range(at + " speed", fmt(restitution_speed[k]),
                             "> the previous point's speed " + fmt(restitution_speed[k - 1]) +
                                 " (speeds must increase)");
            require_finite(at + " value", restitution_value[k]);
            if (!(restitution_value[k] > 0.0 && restitution_value[k] <= 1.0))
                out_of_range(at + " value", fmt(restitution_value[k]), "in (0, 1]");
        }
    } else if (restitution_law != "soft") {
        fail("hard.restitution_law = \"" + restitution_law +
             "\" is not one of \"constant\", \"table\", \"soft\"");
    }
    if (tangential != "walton" && tangential != "soft")
        fail("hard.tangential = \"" + tangential + "\" is not one of \"walton\", \"soft\"");
    if (tangential == "soft" && restitution_law != "soft")
        fail("hard.tangential = \"soft\" needs hard.restitution = \"soft\" (got the \"" + restitution_law +
             "\" law): the soft tangential impulse is tabulated from the same soft collision as the normal one");
    require_non_negative("hard.mu", mu);
    require_finite("hard.beta0", beta0);
    if (!(beta0 >= -1.0 && beta0 <= 1.0))
        out_of_range("hard.beta0", fmt(beta0),
                     "in [-1, 1] (Walton's tangential restitution: -1 smooth, 1 perfectly rough)");
    require_non_negative("hard.tc", tc, "the TC-model time");
    require_non_negative("hard.velocity_threshold", velocity_threshold,
                         "collisions slower than this are elastic");
    require_positive("hard.max_event_rate", max_event_rate,
                     "events per grain per unit time before the run is stopped as an event storm");
}

void Measure::validate() const {
    require_int_at_least("measure.cycles", cycles, 2);
    // One block has no spread: its "standard error" would be 0, an error bar that says nothing.
    if (blocks < 2)
        out_of_range("measure.blocks", fmt(blocks),
                     "an integer >= 2 (the standard error of the flow and the profile needs at least two block means)");
    if (blocks > cycles)
        fail("measure.blocks = " + fmt(blocks) + " exceeds measure.cycles = " + fmt(cycles) +
             ": each block needs at least one cycle");
    require_positive("measure.stratum", stratum, "the thickness of a stratum; the paper uses 1.2");
    require_int_at_least("measure.equilibration", equilibration, 0);
}

void Scene::validate() const {
    require_non_negative("gravity", gravity, "it acts along -y");
    box.validate();
    grains.validate();
    base.validate();
    drive.validate();
    contact.validate();
    soft.validate();
    hard.validate();
    measure.validate();

    if (box.periodic_y && base_kind(base) != BaseKind::none)
        fail("box.periodic_y = true requires base.kind = \"none\" (a bulk periodic box has no base), "
             "but base.kind = \"" + base.kind + "\"");
    if (box.periodic_y && gravity != 0.0)
        fail("box.periodic_y = true requires gravity = 0 (grains would fall through a periodic box "
             "for ever), but gravity = " + fmt(gravity));

    // The initial grid (core/grain_set.hpp): columns evenly across the width (periodic in x, so
    // the spacing across the boundary is the same) and rows at unit spacing.
    const double columns_width = static_cast<double>(grains.columns) * grains.diameter_max;
    if (columns_width > box.width)
        fail("grains.columns = " + fmt(grains.columns) + " grains of grains.diameter_max = " +
             fmt(grains.diameter_max) + " need a width of " + fmt(columns_width) +
             ", more than box.width = " + fmt(box.width) +
             ": neighbouring grains of the initial grid would overlap; reduce grains.columns or "
             "widen the box");
    if (grains.diameter_max > 1.0)
        fail("grains.diameter_max = " + fmt(grains.diameter_max) +
             " exceeds the unit row spacing of the initial grid: grains in neighbouring rows would "
             "overlap (lengths are in units of the largest diameter, so diameter_max <= 1)");
    const double top = grid_first_row_y(*this) + static_cast<double>(grains.layers - 1) +
                       0.5 * grains.diameter_max;
    if (!(top < box.height))
        fail("box.height = " + fmt(box.height) + " is too low for the initial grid: it starts above the "
             "base's highest reach and its grains.layers = " + fmt(grains.layers) +
             " rows reach up to y = " + fmt(top) + ", so box.height must exceed " + fmt(top));
}

}  // namespace sawflow::core
