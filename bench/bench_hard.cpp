// Throughput of the hard (event-driven) engine.
//   bench_hard                 (a) elastic periodic gas of 10^4 monodisperse disks at area
//                              fraction 0.4: events per second, ns per event and grain
//                              collisions per second; (b) the
//                              vibrated bed h = 2, s = 10, f = 0.6 on the paper's box with the
//                              base of disks and with the exact polyline (segments): events per
//                              second and wall time per cycle of the hard engine, and of the soft
//                              engine on the same scene and cycles, with the ratio hard / soft;
//                              the hard engine with hard.restitution = 0.9 (the default) and, on
//                              the disks, with "soft" (matched to the soft law, as the
//                              cross-engine comparison runs it)
//                              (the gas also prints its cost per unit of simulated time, which a
//                              change of what counts as an event, e.g. the cell size, leaves fair)
//   bench_hard --gas | --bed   only (a) or only (b)
//   bench_hard --grains N      gas size (default 10000; a square lattice of ceil(sqrt N)^2 sites)
//   bench_hard --eta ETA       gas area fraction (default 0.4)
//   bench_hard --events E      gas events timed per repeat (default 2e6), after 20 collisions
//                              per grain of untimed equilibration
//   bench_hard --cycles C      bed cycles timed per repeat (default 50, after 5 untimed warm-up
//                              cycles)
//   bench_hard --repeats R     repeats (default 5); medians and min-max spreads are printed
//   bench_hard --cpu           time with the thread's CPU clock instead of the wall clock
//   bench_hard --beds          (d) which engine is cheaper for which layer: the paper's thin
//                              layers h = 1, 2, 3, 4 (s = 10, f = 0.5 and 0.7, the disk base),
//                              hard with e_n = 0.9 and with "soft" against the soft engine on the
//                              same scene and cycles: events per grain per cycle, hard events/s,
//                              ms per cycle of each and the ratio hard / soft (< 1: hard cheaper)
//   bench_hard --smooth        (c) what a frictionless engine saves by skipping the rotational
//                              bookkeeping (hard/collision_rules.hpp, smooth()): the gas and the
//                              bed (h = 2, f = 0.6, e = 0.9) with hard.mu = 0 (the smooth path)
//                              against hard.mu = 1e-300 (the general path: slip, tangential
//                              mass, spins, tangential channel, with a vanishing impulse),
//                              interleaved repeats, and the ratio of the medians
//   bench_hard --physics       (e) what each optional piece of physics costs the hard engine on the
//                              bed (h = 2, s = 10, f = 0.6, e_n = 0.9, the disk base): the
//                              scene with the piece removed (friction, polydispersity, gravity,
//                              the base, the "soft" restitution table instead of a constant),
//                              ns per event and events per grain per cycle, interleaved repeats.
//                              Removing a piece changes the dynamics too (a floor instead of the
//                              sawtooth, no gravity: other events), so both columns are printed
// Each repeat times a fresh engine (the same seed, so the same work: the spread is the
// machine's noise).  The soft engine's base is always the paper's disks (it has no segment
// base), so the segments row compares the cheaper hard base with the soft reference.
#include <gsl/gsl_randist.h>
#include <gsl/gsl_rng.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <string>
#include <utility>
#include <vector>

#include "hard/hard_engine.hpp"
#include "soft/soft_engine.hpp"

using sawflow::core::Scene;
using sawflow::hard::HardEngine;
using sawflow::soft::SoftEngine;

namespace {

// Wall time by default; with --cpu the thread's CPU time, which leaves out the time the thread
// waits for a core (on a loaded machine the more repeatable one for before/after comparisons).
bool g_cpu = false;

double now() {
    if (g_cpu) {
        timespec ts;
        clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
        return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
    }
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

struct Spread {
    double median, min, max;
};

Spread spread(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return {v[v.size() / 2], v.front(), v.back()};
}

// ---- (a) the elastic gas ----------------------------------------------------------------------

struct GasTiming {
    Spread events_per_s, ns_per_event;
    Spread cost_per_time;   // seconds of (wall or CPU) time per unit of simulated time
    double events, grain_fraction, cell_fraction, stale_per_event;
    std::size_t grains;
    double side;
};

GasTiming time_gas(std::size_t n_target, double eta, double events, int repeats, double mu = 0.0) {
    const std::size_t m = static_cast<std::size_t>(std::ceil(std::sqrt(static_cast<double>(n_target))));
    const std::size_t n = m * m;
    const double side = std::sqrt(static_cast<double>(n) * M_PI / 4.0 / eta);   // unit diameters
    Scene s;
    s.gravity = 0.0;
    s.base.kind = "none";
    s.box.periodic_y = true;
    s.box.width = side;
    s.box.height = side;
    s.grains.diameter_min = s.grains.diameter_max = 1.0;
    s.grains.columns = 1;
    s.grains.layers = 1;
    s.hard.restitution = 1.0;
    s.hard.mu = mu;
    // The square lattice scaled to the density, Maxwellian velocities (unit temperature) with the
    // mean removed: zero total momentum.
    std::vector<double> x(n), y(n), vx(n), vy(n), w(n, 0.0), d(n, 1.0);
    gsl_rng* rng = gsl_rng_alloc(gsl_rng_mt19937);
    gsl_rng_set(rng, 12345);
    const double a = side / static_cast<double>(m);
    double mx = 0.0, my = 0.0;
    for (std::size_t k = 0; k < n; ++k) {
        x[k] = (static_cast<double>(k % m) + 0.5) * a;
        y[k] = (static_cast<double>(k / m) + 0.5) * a;
        vx[k] = gsl_ran_gaussian(rng, 1.0);
        vy[k] = gsl_ran_gaussian(rng, 1.0);
        mx += vx[k];
        my += vy[k];
    }
    gsl_rng_free(rng);
    for (std::size_t k = 0; k < n; ++k) {
        vx[k] -= mx / static_cast<double>(n);
        vy[k] -= my / static_cast<double>(n);
    }
    std::vector<double> rate, ns, cost;
    GasTiming out{};
    out.grains = n;
    out.side = side;
    for (int r = 0; r < repeats; ++r) {
        HardEngine e(s);
        e.set_state(x, y, vx, vy, w, d);
        // Equilibrate for about 20 collisions per grain (10 N pair collisions), in two steps: the
        // first measures the collision rate, the second the rate of the equilibrated gas.
        double t = e.time();
        const double probe = 0.5;
        e.advance_to(t + probe);
        double per_time = static_cast<double>(e.statistics().grain_collisions) / probe;
        e.advance_to(e.time() + 10.0 * static_cast<double>(n) / per_time);
        // The fixed number of events' worth of time, from the equilibrated rate of all events.
        const auto st0 = e.statistics();
        const double t_eq = e.time();
        e.advance_to(t_eq + 0.5);
        const double ev_rate = static_cast<double>(e.statistics().events() - st0.events()) / 0.5;
        const double span = events / ev_rate;
        const auto st1 = e.statistics();
        const double c0 = now();
        e.advance_to(e.time() + span);
        const double c1 = now();
        const auto& st2 = e.statistics();
        const double ev = static_cast<double>(st2.events() - st1.events());
        const double wall = c1 - c0;
        rate.push_back(ev / wall);
        ns.push_back(1e9 * wall / ev);
        cost.push_back(wall / span);
        out.events = ev;
        out.grain_fraction = static_cast<double>(st2.grain_collisions - st1.grain_collisions) / ev;
        out.cell_fraction = static_cast<double>(st2.cell_crossings - st1.cell_crossings) / ev;
        out.stale_per_event = static_cast<double>(st2.stale_events - st1.stale_events) / ev;
    }
    out.events_per_s = spread(rate);
    out.ns_per_event = spread(ns);
    out.cost_per_time = spread(cost);
    return out;
}

// ---- (b) the vibrated bed ---------------------------------------------------------------------

struct BedTiming {
    Spread hard_ms, soft_ms, hard_events_per_s, ratio;
    double events_per_cycle, base_fraction, horizon_fraction, elastic_fraction;
};

// restitution_law "constant" (hard.restitution = 0.9) or "soft" (e_n tabulated from the soft law,
// about 0.2 grain-grain: far more collisions per cycle, many made elastic by the TC model).
Scene bed_scene(const std::string& surface, const std::string& restitution_law, int layers = 2,
                double frequency = 0.6) {
    Scene s;
    s.hard.restitution_law = restitution_law;
    s.box.width = 90.0;
    s.grains.columns = 90;
    s.grains.layers = layers;
    s.base.teeth = 10;
    s.base.surface = surface;
    s.drive.frequency = frequency;
    return s;
}

BedTiming time_bed(const std::string& surface, const std::string& restitution_law, int cycles, int repeats,
                   int layers = 2, double frequency = 0.6) {
    const Scene hs = bed_scene(surface, restitution_law, layers, frequency);
    const Scene ss = bed_scene("disks", "constant", layers, frequency);   // the soft engine has only the disk base
    std::vector<double> hard_ms, soft_ms, rate, ratio;
    BedTiming out{};
    for (int r = 0; r < repeats; ++r) {
        // Interleaved, so that both engines see the same machine load.
        HardEngine h(hs);
        h.advance_cycles(5);
        const auto st0 = h.statistics();
        const double c0 = now();
        h.advance_cycles(cycles);
        const double c1 = now();
        const auto& st1 = h.statistics();
        const double ev = static_cast<double>(st1.events() - st0.events());
        SoftEngine so(ss);
        so.advance_cycles(5);
        const double c2 = now();
        so.advance_cycles(cycles);
        const double c3 = now();
        const double hw = c1 - c0, sw = c3 - c2;
        hard_ms.push_back(1e3 * hw / cycles);
        soft_ms.push_back(1e3 * sw / cycles);
        rate.push_back(ev / hw);
        ratio.push_back(hw / sw);
        out.events_per_cycle = ev / cycles;
        out.base_fraction = static_cast<double>(st1.base_collisions - st0.base_collisions) / ev;
        out.horizon_fraction = static_cast<double>(st1.horizon_events - st0.horizon_events) / ev;
        const auto collisions = (st1.grain_collisions - st0.grain_collisions) + (st1.base_collisions - st0.base_collisions);
        out.elastic_fraction = static_cast<double>((st1.tc_elastic - st0.tc_elastic) +
                                                   (st1.threshold_elastic - st0.threshold_elastic)) /
                               static_cast<double>(collisions);
    }
    out.hard_ms = spread(hard_ms);
    out.soft_ms = spread(soft_ms);
    out.hard_events_per_s = spread(rate);
    out.ratio = spread(ratio);
    return out;
}



// ---- (e) the cost of each optional piece of physics --------------------------------------------

void physics_table(int cycles, int repeats) {
    struct Variant {
        const char* name;
        void (*apply)(Scene&);
    };
    const Variant variants[] = {
        {"bed (all of it)", [](Scene&) {}},
        {"mu = 0: smooth collisions", [](Scene& s) { s.hard.mu = 0.0; }},
        // d = 0.99, not 1: at d = 1 the lattice's neighbours (spacing 1) touch, which the hard
        // engine refuses (a periodic row of touching inelastic disks collides endlessly in zero
        // time).
        {"monodisperse d = 0.99", [](Scene& s) { s.grains.diameter_min = s.grains.diameter_max = 0.99; }},
        {"restitution \"soft\" (a table)", [](Scene& s) { s.hard.restitution_law = "soft"; }},
        {"gravity = 0", [](Scene& s) { s.gravity = 0.0; }},
        {"base.kind = none (floor)", [](Scene& s) { s.base.kind = "none"; }},
    };
    const std::size_t nv = sizeof(variants) / sizeof(variants[0]);
    std::vector<std::vector<double>> ns(nv), per_grain(nv);
    for (int r = 0; r < repeats; ++r)   // interleaved, so that every variant sees the same load
        for (std::size_t v = 0; v < nv; ++v) {
            Scene s = bed_scene("disks", "constant");
            variants[v].apply(s);
            HardEngine h(s);
            h.advance_cycles(5);
            const auto ev0 = h.statistics().events();
            const double c0 = now();
            h.advance_cycles(cycles);
            const double events = static_cast<double>(h.statistics().events() - ev0);
            ns[v].push_back(1e9 * (now() - c0) / events);
            per_grain[v].push_back(events / (static_cast<double>(cycles) * static_cast<double>(h.size())));
        }
    std::printf("(e) the hard engine's optional physics on the bed h = 2, s = 10, f = 0.6, e_n = 0.9: %d cycles "
                "after 5, %d repeats (median [min, max])\n", cycles, repeats);
    std::printf("%-32s %24s %10s %18s\n", "scene", "ns per event", "vs bed", "events/grain/cycle");
    const double bed = spread(ns[0]).median;
    for (std::size_t v = 0; v < nv; ++v) {
        const Spread t = spread(ns[v]);
        std::printf("%-32s %8.1f [%6.1f, %6.1f] %9.0f%% %18.1f\n", variants[v].name, t.median, t.min, t.max,
                    100.0 * (t.median / bed - 1.0), spread(per_grain[v]).median);
    }
}

}  // namespace

int main(int argc, char** argv) {
    bool gas = true, bed = true, smooth = false, beds = false, physics = false;
    int cycles = 50, repeats = 5;
    double events = 2e6, eta = 0.4;
    std::size_t grains = 10000;
    for (int i = 1; i < argc; ++i) {
        if (!std::strcmp(argv[i], "--gas")) bed = false;
        else if (!std::strcmp(argv[i], "--cpu")) g_cpu = true;
        else if (!std::strcmp(argv[i], "--bed")) gas = false;
        else if (!std::strcmp(argv[i], "--smooth")) smooth = true, gas = bed = false;
        else if (!std::strcmp(argv[i], "--beds")) beds = true, gas = bed = false;
        else if (!std::strcmp(argv[i], "--physics")) physics = true, gas = bed = false;
        else if (!std::strcmp(argv[i], "--cycles") && i + 1 < argc) cycles = std::stoi(argv[++i]);
        else if (!std::strcmp(argv[i], "--repeats") && i + 1 < argc) repeats = std::stoi(argv[++i]);
        else if (!std::strcmp(argv[i], "--events") && i + 1 < argc) events = std::stod(argv[++i]);
        else if (!std::strcmp(argv[i], "--eta") && i + 1 < argc) eta = std::stod(argv[++i]);
        else if (!std::strcmp(argv[i], "--grains") && i + 1 < argc) grains = std::stoul(argv[++i]);
        else {
            std::fprintf(stderr,
                         "usage: bench_hard [--gas | --bed | --beds | --smooth | --physics] [--cpu] [--grains N] [--eta ETA] [--events E] [--cycles C] "
                         "[--repeats R]\n");
            return 2;
        }
    }
    std::printf("timing: %s\n", g_cpu ? "thread CPU time (--cpu)" : "wall clock");
    if (beds) {
        std::printf("(d) thin layers on the paper's box (width 90, 90 columns, s = 10, disk base), %d cycles per repeat "
                    "after 5 warm-up, %d repeats, medians [min, max]\n", cycles, repeats);
        std::printf("%3s %5s %-5s %12s %12s %26s %26s %26s\n", "h", "f", "e_n", "ev/grain/cyc", "hard ev/s",
                    "hard ms/cycle", "soft ms/cycle", "hard/soft");
        for (const double f : {0.5, 0.7})
            for (int h = 1; h <= 4; ++h)
                for (const char* law : {"constant", "soft"}) {
                    const BedTiming b = time_bed("disks", law, cycles, repeats, h, f);
                    std::printf("%3d %5.2f %-5s %12.1f %12.3e %8.3f [%6.3f, %6.3f] %8.3f [%6.3f, %6.3f] %8.3f [%6.3f, %6.3f]\n",
                                h, f, std::string(law) == "soft" ? "soft" : "0.9", b.events_per_cycle / (90.0 * h),
                                b.hard_events_per_s.median, b.hard_ms.median, b.hard_ms.min, b.hard_ms.max,
                                b.soft_ms.median, b.soft_ms.min, b.soft_ms.max, b.ratio.median, b.ratio.min, b.ratio.max);
                    std::fflush(stdout);
                }
    }
    if (physics) physics_table(cycles, repeats);
    if (smooth) {
        // Interleaved one repeat at a time, so that both paths see the same machine load.
        std::vector<double> gas_smooth, gas_general, bed_smooth, bed_general;
        for (int r = 0; r < repeats; ++r) {
            gas_smooth.push_back(time_gas(grains, eta, events, 1, 0.0).ns_per_event.median);
            gas_general.push_back(time_gas(grains, eta, events, 1, 1e-300).ns_per_event.median);
            for (const double mu : {0.0, 1e-300}) {
                Scene b = bed_scene("disks", "constant");
                b.hard.mu = mu;
                HardEngine h(b);
                h.advance_cycles(5);
                const auto ev0 = h.statistics().events();
                const double c0 = now();
                h.advance_cycles(cycles);
                const double ns = 1e9 * (now() - c0) / static_cast<double>(h.statistics().events() - ev0);
                (mu == 0.0 ? bed_smooth : bed_general).push_back(ns);
            }
        }
        const Spread gs = spread(gas_smooth), gg = spread(gas_general), bs = spread(bed_smooth), bg = spread(bed_general);
        std::printf("(c) frictionless: ns per event, mu = 0 (smooth path) vs mu = 1e-300 (general path), %d repeats "
                    "(median [min, max])\n", repeats);
        std::printf("    gas N = %zu, eta %.2f:  smooth %7.1f [%7.1f, %7.1f]  general %7.1f [%7.1f, %7.1f]  saving %.1f %%\n",
                    grains, eta, gs.median, gs.min, gs.max, gg.median, gg.min, gg.max, 100.0 * (1.0 - gs.median / gg.median));
        std::printf("    bed h = 2, f = 0.6:     smooth %7.1f [%7.1f, %7.1f]  general %7.1f [%7.1f, %7.1f]  saving %.1f %%\n",
                    bs.median, bs.min, bs.max, bg.median, bg.min, bg.max, 100.0 * (1.0 - bs.median / bg.median));
    }
    if (gas) {
        const GasTiming g = time_gas(grains, eta, events, repeats);
        std::printf("(a) elastic periodic gas: N = %zu, area fraction %.3f (box %.2f x %.2f), %.3g events per repeat, "
                    "%d repeats (median [min, max])\n",
                    g.grains, eta, g.side, g.side, g.events, repeats);
        std::printf("    events/s %12.4g   [%10.4g, %10.4g]\n", g.events_per_s.median, g.events_per_s.min,
                    g.events_per_s.max);
        std::printf("    ns/event %12.1f   [%10.1f, %10.1f]\n", g.ns_per_event.median, g.ns_per_event.min,
                    g.ns_per_event.max);
        std::printf("    events: %.1f %% grain collisions, %.1f %% cell crossings; %.3f stale entries per event\n",
                    100.0 * g.grain_fraction, 100.0 * g.cell_fraction, g.stale_per_event);
        // The physics done per second, whatever the share of cell crossings (which a change of the
        // cell size would move): the collisions at the median rate.
        std::printf("    grain collisions/s %.4g (at the median events/s)\n", g.events_per_s.median * g.grain_fraction);
        // The cost of the physics itself, whatever counts as an event (a cell size that added
        // cheap crossings would raise events/s, not lower this): time per unit of simulated time.
        std::printf("    cost per unit simulated time %.4g s [%.4g, %.4g] = %.1f ns per grain\n", g.cost_per_time.median,
                    g.cost_per_time.min, g.cost_per_time.max, 1e9 * g.cost_per_time.median / static_cast<double>(g.grains));
    }
    if (bed) {
        std::printf("(b) vibrated bed h = 2, s = 10, f = 0.6 (width 90, 90 columns), %d cycles per repeat after 5 "
                    "warm-up, %d repeats (median [min, max]); soft engine on the disk base\n",
                    cycles, repeats);
        std::printf("%-15s %10s %28s %24s %24s %24s\n", "surface, e_n", "events/cyc", "hard events/s",
                    "hard ms/cycle", "soft ms/cycle", "hard/soft per cycle");
        const std::pair<const char*, const char*> rows[] = {
            {"disks", "constant"}, {"segments", "constant"}, {"disks", "soft"}};
        for (const auto& [surface, law] : rows) {
            const BedTiming b = time_bed(surface, law, cycles, repeats);
            const std::string label = std::string(surface) + ", " + (std::string(law) == "soft" ? "soft" : "0.9");
            std::printf("%-15s %10.0f %10.3e [%7.2e, %7.2e] %7.3f [%6.3f, %6.3f] %7.3f [%6.3f, %6.3f] %7.3f [%6.3f, %6.3f]\n",
                        label.c_str(), b.events_per_cycle, b.hard_events_per_s.median, b.hard_events_per_s.min,
                        b.hard_events_per_s.max, b.hard_ms.median, b.hard_ms.min, b.hard_ms.max, b.soft_ms.median,
                        b.soft_ms.min, b.soft_ms.max, b.ratio.median, b.ratio.min, b.ratio.max);
            std::printf("%15s base collisions %.1f %% of events, horizon events %.1f %%, TC or threshold elastic "
                        "%.1f %% of collisions\n", "", 100.0 * b.base_fraction, 100.0 * b.horizon_fraction,
                        100.0 * b.elastic_fraction);
        }
    }
    return 0;
}
