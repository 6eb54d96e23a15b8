// The scene: every physical and measurement parameter of a run, as plain value structs.
// Field names and defaults are those of the scene TOML in shared/DESIGN.md ("Interfaces");
// defaults are the values of Levanon & Rapaport, PRE 64, 011304 (2001).
// Each struct's validate() throws std::invalid_argument naming the dotted field
// ("grains.diameter_min"), its value and the allowed range.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace sawflow::core {

struct Box {
    double width = 90.0;       // periodic width L
    double height = 80.0;      // reflecting top wall (lab frame, above the base's mean valley level)
    bool periodic_y = false;   // bulk periodic box (only with base.kind = "none")
    void validate() const;
};

struct Grains {
    std::int64_t columns = 90;
    std::int64_t layers = 4;   // the paper's nominal layer thickness h
    double diameter_min = 0.9;
    double diameter_max = 1.0;
    double initial_speed = 0.1;
    std::int64_t seed = 1;     // in [0, 2^32 - 1]: GSL's mt19937 uses 32 bits (and maps 0 to 4357)
    void validate() const;
    std::int64_t count() const { return columns * layers; }
};

// base.kind and base.surface as enums: the scene keeps the TOML/Python strings, the code that
// acts on them parses them once (base_kind, base_surface) and compares enums.
enum class BaseKind : std::uint8_t { sawtooth, flat, none };
enum class BaseSurface : std::uint8_t { disks, segments };

struct Base {
    std::string kind = "sawtooth";   // sawtooth | flat | none
    std::int64_t teeth = 10;         // s
    double height = 2.0;             // tooth height
    double asymmetry = 0.99;         // fraction of a tooth's width taken by the gentle (rising) face
    std::string surface = "disks";   // disks | segments
    double disk_diameter = 0.33;
    double disk_spacing = 0.165;     // largest distance between neighbouring disk centres along the profile
    void validate() const;
};

// base.kind / base.surface parsed, or std::invalid_argument naming the field, its value and the
// choices (Base::validate() refuses through these, so the strings are compared here only).
BaseKind base_kind(const Base& base);
BaseSurface base_surface(const Base& base);

struct Drive {
    double amplitude = 1.0;   // A in y_b(t) = A sin(2 pi f t)
    double frequency = 0.5;   // f
    void validate() const;
    double period() const { return 1.0 / frequency; }
};

struct Contact {
    std::string repulsion = "wca";  // wca | linear
    double gamma_n = 5.0;
    double gamma_s = 5.0;
    double mu = 0.5;
    double k = 1000.0;              // linear-overlap stiffness (repulsion = "linear" only)
    // lambda: a stiffer (lambda > 1) contact at the same restitution.  The law's stiffness is
    // multiplied by lambda (linear: k -> lambda k; WCA: the energy scale epsilon -> lambda),
    // gamma_n and gamma_s by sqrt(lambda), and the soft engine's step soft.dt by 1/sqrt(lambda).
    // For the linear law this is a change of time unit inside the contact, t -> t / sqrt(lambda):
    // e_n, the tangential outcome and the overlap/speed ratios stay those of lambda = 1 and the
    // contact time shrinks by sqrt(lambda) (derivation: core/contact_laws.hpp, ScaledContact).
    // For WCA the same holds with the impact speed divided by sqrt(lambda): e_n(v) at lambda
    // equals e_n(v / sqrt(lambda)) at 1 (the WCA force is nonlinear in the overlap).  1 is the
    // paper's contact, bit for bit.  Both engines apply it (the hard engine's "soft" tables too).
    double stiffness_scale = 1.0;
    void validate() const;
};

struct SoftParams {
    double dt = 0.005;
    double skin = 0.6;   // Verlet-list skin; affects cost only, never the trajectory (bit for bit: soft/neighbour_list.hpp)
    // A layer of at least this many grains is kept inside the engine in a spatial order
    // (soft/soft_engine.cpp, `order`): faster, and its trajectory differs from the user's order's
    // in rounding only.  Default 1: every layer (a flowing layer in the user's order scatters its
    // neighbours over memory as it mixes, 5-16 % dearer per step after 1000 cycles of the paper's
    // scenes).  4096 gives the bits of the versions up to 5367ab1, 2026-12-17 (layers below it in the
    // user's order); a value above the layer's size keeps any layer in the user's order.
    std::int64_t spatial_order_grains = 1;
    void validate() const;
};

// The event-driven engine's collision model (shared/DESIGN.md, "Event-driven engine").
// restitution_law: "constant" (e_n = restitution for every collision), "table" (e_n(v_n)
// interpolated linearly in the normal approach speed v_n through the points
// (restitution_speed[k], restitution_value[k]), constant beyond the ends) or "soft" (the table
// tabulated at construction from binary collisions of the [contact] soft law, one for grain-grain
// and one for grain-base pairs).  TOML: restitution = 0.9 | "soft" | [[v, e], ...].
// Inelastic collapse is regularised twice: the TC model (Luding & McNamara, Granular Matter 1,
// 113 (1998)): a collision is elastic and smooth if either partner collided less than tc
// before; and a collision with v_n < velocity_threshold is elastic and smooth.  An event rate
// above max_event_rate events per grain per unit time stops the run with a message.
struct HardParams {
    std::string restitution_law = "constant";   // constant | table | soft
    double restitution = 0.9;
    std::vector<double> restitution_speed, restitution_value;
    double mu = 0.5;
    double beta0 = 0.3;
    // "walton": Walton's rule with mu and beta0 above.  "soft": the tangential impulse tabulated
    // from the exact binary soft collision with the [contact] table's gamma_s and mu (viscous with
    // a Coulomb limit, no tangential spring: the slip slows, never reverses), hard.mu and beta0
    // unused; needs restitution_law = "soft" so that the normal and tangential impulses come from
    // the same soft contact (hard/tangential_law.hpp).
    std::string tangential = "walton";
    double tc = 1e-4;
    double velocity_threshold = 1e-3;
    double max_event_rate = 1e6;
    void validate() const;
};

struct Measure {
    std::int64_t cycles = 1000;
    std::int64_t blocks = 10;
    double stratum = 1.2;
    std::int64_t equilibration = 0;
    void validate() const;
};

struct Scene {
    double gravity = 5.0;
    Box box;
    Grains grains;
    Base base;
    Drive drive;
    Contact contact;
    SoftParams soft;
    HardParams hard;
    Measure measure;
    // Validates every table and the constraints between tables: periodic_y needs base.kind =
    // "none" and gravity = 0; the grid fits (columns * diameter_max <= box.width,
    // diameter_max <= 1 for the unit row spacing, top row below box.height).
    void validate() const;
};

}  // namespace sawflow::core
