// Throughput of the soft engine: ns per grain-step on the paper's scenes (base included).
//   bench_soft                 h = 4, s = 10 and h = 12, s = 20 at f = 0.5, 5 repeats, medians
//   bench_soft --scene H,S     that scene only (repeatable: --scene 4,10 --scene 12,20)
//   bench_soft --scaling       h = 1, 2, 4, 8, 16, 32 at s = 20: cost per grain-step vs N
//                              (thicker layers also have more contacts per grain), then
//                              h = 4 in boxes 1/2 to 8 times as wide (same layer, N alone grows)
//   bench_soft --cycles C      cycles timed per repeat (after the untimed warm-up cycles; keep C
//                              even: a bed that doubles its period alternates cheap and dear cycles)
//   bench_soft --settle W      untimed warm-up cycles per repeat (default 5: a fresh layer, whose
//                              grains still sit near their starting neighbours; a few hundred
//                              give the mixed layer a long run spends most of its time in)
//   bench_soft --user-order    every layer in the user's order (soft.spatial_order_grains above
//                              its size; default: the engine's spatial order, soft_engine.cpp)
//   bench_soft --repeats R     fresh engines timed per scene (default 5)
//   bench_soft --skin S        Verlet skin (soft.skin; default the scene's)
//   bench_soft --simd P        the copy of the hot loops the engines run: portable | avx512
//                              (soft/simd_path.hpp; default the CPU's widest, printed in the
//                              header; the trajectories are the same bit for bit)
//   bench_soft --threads T     wide layers (h = 4, s = 10, box 3 to 300 times the paper's width,
//                              N ~ 10^3 to 10^5) on 1 and T threads: wall ns per grain-step and
//                              the speedup, each repeat timing the same engine on 1 thread then on
//                              T threads back to back (10^7 grain-steps each, after one warm-up
//                              cycle), so the ratio sees the same load; medians over the repeats,
//                              and the cores other processes kept busy meanwhile
//   bench_soft --threads T --factors F1,F2,...   those box widths (times the paper's) only
//   bench_soft --threads T --quiet L   the same, each pair started once other processes use
//                              fewer than L cores (waits up to 20 s)
//   bench_soft --physics       what each optional piece of physics costs on the paper's scenes:
//                              (1) the whole engine on the scene with the piece taken out (the
//                              dynamics change with it, so this mixes the code's cost with the
//                              changed contacts: the rebuild column shows how much); (2) the
//                              force kernel alone on one frozen state of the scene, each
//                              specialisation against the general kernel on the same contacts
//                              (the saving of the specialisation itself); (3) the observers
//                              (strata, record and ledger at every cycle end) per grain-step.
// Each repeat times advance_cycles on a fresh engine; the median and the min-max spread are
// printed.  The headline is the thread's CPU time per grain-step (CLOCK_THREAD_CPUTIME_ID):
// on a shared machine the wall time also counts the time other processes hold the core; the
// wall-time median is printed beside it.
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <limits>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "core/cycle_observer.hpp"
#include "core/drive.hpp"
#include "soft/frozen_evaluation.hpp"
#include "soft/soft_engine.hpp"

using sawflow::core::Scene;
using sawflow::soft::SoftEngine;

namespace {

struct Timing {
    double median_ns, min_ns, max_ns, wall_median_ns;
    std::size_t grains;
    std::int64_t rebuilds;
};

double g_skin = Scene{}.soft.skin;   // the scene default unless --skin
int g_settle = 5;                    // untimed cycles before each repeat's timing (--settle)
bool g_user_order = false;           // --user-order
sawflow::soft::SimdPath g_simd = sawflow::soft::native_simd_path();   // unless --simd
std::vector<double> g_factors{3.0, 10.0, 30.0, 100.0, 300.0};          // --threads box widths, unless --factors

double process_cpu_seconds() {   // all threads of the process
    timespec ts{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

double thread_cpu_seconds() {
    timespec ts{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

// The paper's scene (f = 0.5) with h layers and s teeth; wider boxes keep the tooth width and
// the grain density: columns and teeth scale with the width.
Scene paper_scene(int layers, int teeth, double width_factor = 1.0) {
    Scene s;
    s.soft.skin = g_skin;
    s.box.width *= width_factor;
    s.grains.columns = static_cast<std::int64_t>(s.grains.columns * width_factor);
    s.grains.layers = layers;
    s.base.teeth = static_cast<int>(teeth * width_factor);
    s.drive.frequency = 0.5;
    return s;
}

Timing time_scene(const Scene& s, int cycles, int repeats) {   // fresh engines, after g_settle warm-up cycles
    std::vector<double> cpu, wall;
    std::size_t n = 0;
    std::int64_t rebuilds = 0;
    for (int r = 0; r < repeats; ++r) {
        SoftEngine e(s);
        e.set_simd_path(g_simd);
        if (g_user_order) e.set_spatial_order_grains(std::numeric_limits<std::int64_t>::max());
        e.advance_cycles(g_settle);
        const std::int64_t steps0 = e.step(), builds0 = e.neighbour_rebuilds();
        const double c0 = thread_cpu_seconds();
        const auto t0 = std::chrono::steady_clock::now();
        e.advance_cycles(cycles);
        const auto t1 = std::chrono::steady_clock::now();
        const double c1 = thread_cpu_seconds();
        const double grain_steps = static_cast<double>(e.step() - steps0) * static_cast<double>(e.size());
        n = e.size();
        rebuilds = e.neighbour_rebuilds() - builds0;
        cpu.push_back(1e9 * (c1 - c0) / grain_steps);
        wall.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count() / grain_steps);
    }
    std::sort(cpu.begin(), cpu.end());
    return {cpu[cpu.size() / 2], cpu.front(), cpu.back(), median(wall), n, rebuilds};
}

// (2) of --physics: the force kernel with the given flags on one state, evaluated `evaluations`
// times (outputs zeroed in between, as the engine's loops do), CPU ns per grain and evaluation:
// median of 5 timings.
double time_kernel(const Scene& scene, const SoftEngine& e, bool damping, bool tangential, bool uniform, bool base,
                   int evaluations) {
    using namespace sawflow::soft;
    const sawflow::core::DriveMotion drive(scene.drive);
    FrozenEvaluation f(scene, {e.x(), e.y(), e.vx(), e.vy(), e.omega(), e.diameter()}, drive.position(e.time()),
                       drive.velocity(e.time()), base);
    const ForceKernel kernel = select_force_kernel(f.contact().law, damping, tangential, uniform, g_simd);
    const std::size_t n = f.fx.size();
    std::vector<double> ns;
    for (int r = 0; r < 5; ++r) {
        const double t0 = thread_cpu_seconds();
        for (int k = 0; k < evaluations; ++k) {
            f.reset();
            kernel(f.context);
        }
        ns.push_back(1e9 * (thread_cpu_seconds() - t0) / (static_cast<double>(evaluations) * static_cast<double>(n)));
    }
    return median(ns);
}

// (3) of --physics: the observers' work at a cycle end (the record's strata and ledger, and the
// next cycle's strata assignment), per grain-step of a cycle.
double time_observers(const Scene& scene, const SoftEngine& e) {
    sawflow::core::CycleObserver observer(scene);
    const std::vector<double> y = e.y(), xu = e.x_unwrapped();
    const int reps = 2000;
    const double steps_per_cycle = e.period() / e.dt();
    std::vector<double> ns;
    for (int r = 0; r < 5; ++r) {
        const double t0 = thread_cpu_seconds();
        double sink = 0.0;
        for (int k = 0; k < reps; ++k) {
            observer.begin(y, e.base_offset(), xu);
            sink += observer.end(k, e.time(), e.period(), xu, e.energy()).flow;
        }
        ns.push_back(1e9 * (thread_cpu_seconds() - t0) / (reps * steps_per_cycle * static_cast<double>(e.size())));
        if (sink == 12345.678) std::printf(" ");   // keeps the loop
    }
    return median(ns);
}

void physics_table(int cycles, int repeats) {
    struct Variant {
        const char* name;
        void (*apply)(Scene&);
    };
    const Variant variants[] = {
        {"paper (all of it)", [](Scene&) {}},
        {"mu = 0: no friction kernel", [](Scene& s) { s.contact.mu = 0.0; }},
        {"gamma_s = 0: same kernel", [](Scene& s) { s.contact.gamma_s = 0.0; }},
        {"gamma_n = 0: no damping term", [](Scene& s) { s.contact.gamma_n = 0.0; }},
        {"monodisperse d = 1", [](Scene& s) { s.grains.diameter_min = 1.0; }},
        {"gravity = 0", [](Scene& s) { s.gravity = 0.0; }},
        {"base.kind = none (floor)", [](Scene& s) { s.base.kind = "none"; }},
    };
    for (const auto& [h, teeth] : {std::pair{4, 10}, std::pair{12, 20}}) {
        std::printf("\n(1) whole engine, h = %d, s = %d: CPU ns per grain-step\n", h, teeth);
        std::printf("%-30s %8s %14s %22s %10s %10s\n", "scene", "N", "ns/grain-step", "spread", "vs paper", "rebuilds");
        double paper = 0.0;
        for (const Variant& v : variants) {
            Scene s = paper_scene(h, teeth);
            v.apply(s);
            const Timing t = time_scene(s, cycles, repeats);
            if (paper == 0.0) paper = t.median_ns;
            std::printf("%-30s %8zu %14.1f   [%7.1f, %7.1f] %9.0f%% %10lld\n", v.name, t.grains, t.median_ns, t.min_ns,
                        t.max_ns, 100.0 * (t.median_ns / paper - 1.0), static_cast<long long>(t.rebuilds));
        }
        // (2) the kernels on a frozen state after the warm-up (the paper scene, and its
        // monodisperse twin for the uniform kernel).
        Scene s = paper_scene(h, teeth);
        SoftEngine e(s);
        e.advance_cycles(5);
        e.advance_to(e.time() + 0.3 * e.period());
        Scene m = s;
        m.grains.diameter_min = 1.0;
        SoftEngine em(m);
        em.advance_cycles(5);
        em.advance_to(em.time() + 0.3 * em.period());
        const int evals = 2000;
        const double general = time_kernel(s, e, true, true, false, true, evals);
        const double general_mono = time_kernel(m, em, true, true, false, true, evals);
        std::printf("(2) force kernel alone on one state, h = %d, s = %d: CPU ns per grain and evaluation\n", h, teeth);
        std::printf("%-44s %10s %10s\n", "kernel", "ns", "saving");
        auto row = [](const char* name, double t, double ref) {
            std::printf("%-44s %10.2f %9.0f%%\n", name, t, 100.0 * (1.0 - t / ref));
        };
        row("general (damping, friction, diameters, base)", general, general);
        row("no tangential force (mu = 0 or gamma_s = 0)", time_kernel(s, e, true, false, false, true, evals), general);
        row("no normal damping (gamma_n = 0)", time_kernel(s, e, false, true, false, true, evals), general);
        row("no base loop (base.kind = none)", time_kernel(s, e, true, true, false, false, evals), general);
        row("general, monodisperse state", general_mono, general_mono);
        row("uniform diameter, same state", time_kernel(m, em, true, true, true, true, evals), general_mono);
        std::printf("(3) observers (strata, record, ledger at each cycle end), h = %d: %.3f ns per grain-step\n", h,
                    time_observers(s, e));
    }
}

// The machine's busy CPU time in seconds (from /proc/stat; niced processes -- the lead's nice-19
// runs, which yield to this one -- left out), for the load other processes put on the machine
// while a timing runs; -1 where it cannot be read.
double machine_busy_seconds() {
    std::FILE* f = std::fopen("/proc/stat", "r");
    if (!f) return -1.0;
    unsigned long long user = 0, nice = 0, system = 0, idle = 0, iowait = 0, irq = 0, softirq = 0, steal = 0;
    const int got = std::fscanf(f, "cpu %llu %llu %llu %llu %llu %llu %llu %llu", &user, &nice, &system, &idle, &iowait,
                                &irq, &softirq, &steal);
    std::fclose(f);
    if (got < 4) return -1.0;
    return static_cast<double>(user + system + irq + softirq + steal) / static_cast<double>(sysconf(_SC_CLK_TCK));
}

// Cores that other processes kept busy over a probe of `seconds` (idle now: about 0).
double others_cores_now(double seconds) {
    const double b0 = machine_busy_seconds(), c0 = process_cpu_seconds();
    const auto t0 = std::chrono::steady_clock::now();
    std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return b0 < 0.0 ? -1.0 : (machine_busy_seconds() - b0 - (process_cpu_seconds() - c0)) / wall;
}

// --threads: one engine per width, timed on 1 and on `threads` threads back to back (wall time),
// `repeats` such pairs.  Each pair records the cores other (not niced) processes kept busy
// meanwhile, and with --quiet L waits (up to 20 s) until they use
// fewer than L cores before it starts: on a shared machine a thread that others hold up stalls
// its partner at every meeting, so a speedup means something only beside that load.
void threads_table(int threads, int repeats, double quiet) {
    std::printf("h = 4, s = 10 per paper width, 1 vs %d threads; wall ns per grain-step (medians of %d pairs, each "
                "timing 1 thread then %d on the same engine), speedup = median of the pairs' ratios [min, max]\n",
                threads, repeats, threads);
    std::printf("(others: cores that other processes, niced ones aside, kept busy during the pairs, median [max]; "
                "cpu ratio: CPU time of all threads on %d threads over that on 1, spinning at the meetings included)\n",
                threads);
    std::printf("(best: the fastest repeat of 1 thread over the fastest of %d, since noise only adds time)\n", threads);
    std::printf("%8s %8s %8s %12s %12s %10s %20s %16s %10s %8s\n", "factor", "N", "steps", "1 thread", "threads",
                "speedup", "spread", "others", "cpu ratio", "best");
    for (double f : g_factors) {
        const Scene s = paper_scene(4, 10, f);
        SoftEngine e(s, threads);
        e.set_simd_path(g_simd);
        e.set_grains_per_thread(500);   // threads from N = 1000 on, to show where they start to pay
        e.advance_cycles(1);
        const std::int64_t steps = std::max<std::int64_t>(40, static_cast<std::int64_t>(1e7 / static_cast<double>(e.size())));
        double cpu_one = 0.0, cpu_many = 0.0;
        auto wall_ns = [&](int t) {
            e.set_threads(t);
            const double c0 = process_cpu_seconds();
            const auto t0 = std::chrono::steady_clock::now();
            e.advance_to(e.time() + (static_cast<double>(steps) + 0.5) * e.dt());
            const auto t1 = std::chrono::steady_clock::now();
            (t == 1 ? cpu_one : cpu_many) += process_cpu_seconds() - c0;
            return std::chrono::duration<double, std::nano>(t1 - t0).count() /
                   (static_cast<double>(steps) * static_cast<double>(e.size()));
        };
        std::vector<double> one, many, ratio, others;
        for (int r = 0; r < repeats; ++r) {
            if (quiet > 0.0)
                for (int k = 0; k < 40 && others_cores_now(0.5) >= quiet; ++k) {
                }
            const double b0 = machine_busy_seconds(), c0 = process_cpu_seconds();
            const auto t0 = std::chrono::steady_clock::now();
            one.push_back(wall_ns(1));
            many.push_back(wall_ns(threads));
            const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            others.push_back(b0 < 0.0 ? -1.0 : (machine_busy_seconds() - b0 - (process_cpu_seconds() - c0)) / wall);
            ratio.push_back(one.back() / many.back());
        }
        std::sort(ratio.begin(), ratio.end());
        std::printf("%8.0f %8zu %8lld %12.1f %12.1f %10.2f   [%6.2f, %6.2f] %8.2f [%5.2f] %10.2f %8.2f\n", f, e.size(),
                    static_cast<long long>(steps), median(one), median(many), median(ratio), ratio.front(),
                    ratio.back(), median(others), *std::max_element(others.begin(), others.end()), cpu_many / cpu_one,
                    *std::min_element(one.begin(), one.end()) / *std::min_element(many.begin(), many.end()));
        std::fflush(stdout);
    }
}

void print_header(const char* first) {
    std::printf("%6s %6s %8s %14s %22s %10s %10s\n", first, "s", "N", "ns/grain-step", "spread", "wall", "rebuilds");
}

void print_row(const std::string& first, int teeth, const Timing& t) {
    std::printf("%6s %6d %8zu %14.1f   [%7.1f, %7.1f] %10.1f %10lld\n", first.c_str(), teeth, t.grains, t.median_ns,
                t.min_ns, t.max_ns, t.wall_median_ns, static_cast<long long>(t.rebuilds));
}

}  // namespace

int main(int argc, char** argv) {
    bool scaling = false, physics = false;
    int cycles = 20, repeats = 5, threads = 0;
    double quiet = 0.0;
    std::vector<std::pair<int, int>> scenes;
    for (int i = 1; i < argc; ++i) {
        if (!std::strcmp(argv[i], "--scaling")) scaling = true;
        else if (!std::strcmp(argv[i], "--physics")) physics = true;
        else if (!std::strcmp(argv[i], "--threads") && i + 1 < argc) {
            threads = std::stoi(argv[++i]);
            if (threads < 2 || threads > SoftEngine::max_threads) {
                std::fprintf(stderr, "bench_soft: --threads must be 2 to %d, got %d\n", SoftEngine::max_threads, threads);
                return 2;
            }
        }
        else if (!std::strcmp(argv[i], "--quiet") && i + 1 < argc) quiet = std::stod(argv[++i]);
        else if (!std::strcmp(argv[i], "--factors") && i + 1 < argc) {
            g_factors.clear();
            for (const char* p = argv[++i]; *p;) {
                char* end = nullptr;
                const double f = std::strtod(p, &end);
                if (end == p || !(f >= 1.0 / 90.0)) {
                    std::fprintf(stderr, "bench_soft: --factors wants widths (times the paper's 90) >= 1/90, separated by commas\n");
                    return 2;
                }
                g_factors.push_back(f);
                p = *end == ',' ? end + 1 : end;
            }
        }
        else if (!std::strcmp(argv[i], "--cycles") && i + 1 < argc) cycles = std::stoi(argv[++i]);
        else if (!std::strcmp(argv[i], "--repeats") && i + 1 < argc) repeats = std::stoi(argv[++i]);
        else if (!std::strcmp(argv[i], "--skin") && i + 1 < argc) g_skin = std::stod(argv[++i]);
        else if (!std::strcmp(argv[i], "--settle") && i + 1 < argc) g_settle = std::stoi(argv[++i]);
        else if (!std::strcmp(argv[i], "--user-order")) g_user_order = true;
        else if (!std::strcmp(argv[i], "--simd") && i + 1 < argc) {
            const std::string path = argv[++i];
            if (path != "portable" && path != "avx512") {
                std::fprintf(stderr, "bench_soft: --simd must be portable or avx512, got '%s'\n", path.c_str());
                return 2;
            }
            g_simd = path == "portable" ? sawflow::soft::SimdPath::portable : sawflow::soft::SimdPath::avx512;
            if (!sawflow::soft::simd_path_available(g_simd)) {
                std::fprintf(stderr, "bench_soft: --simd avx512 is not available on this CPU or build\n");
                return 2;
            }
        }
        else if (!std::strcmp(argv[i], "--scene") && i + 1 < argc) {
            int h = 0, s = 0;
            if (std::sscanf(argv[++i], "%d,%d", &h, &s) != 2 || h < 1 || s < 1) {
                std::fprintf(stderr, "bench_soft: --scene wants H,S (layers, teeth), got '%s'\n", argv[i]);
                return 2;
            }
            scenes.emplace_back(h, s);
        } else {
            std::fprintf(stderr,
                         "usage: bench_soft [--scaling | --physics | --threads T [--quiet L]] [--scene H,S]... [--cycles C] [--repeats R] "
                         "[--skin S] [--settle W] [--user-order] [--simd portable|avx512]\n");
            return 2;
        }
    }
    if (cycles < 1 || repeats < 1 || g_settle < 0) {
        std::fprintf(stderr, "bench_soft: --cycles and --repeats must be >= 1, --settle >= 0\n");
        return 2;
    }
    std::printf("soft engine, f = 0.5, dt = 0.005, %d cycles per repeat after %d untimed, %d repeats, %s loops, %s "
                "order; CPU ns per grain-step: median [min, max], wall-time median\n",
                cycles, g_settle, repeats, sawflow::soft::simd_path_name(g_simd), g_user_order ? "user's" : "spatial");
    if (threads) {
        threads_table(threads, repeats, quiet);
        return 0;
    }
    if (physics) {
        physics_table(cycles, repeats);
        return 0;
    }
    if (scaling) {
        print_header("h");
        for (int h : {1, 2, 4, 8, 16, 32}) print_row(std::to_string(h), 20, time_scene(paper_scene(h, 20), cycles, repeats));
        std::printf("h = 4, box width 90 x factor (teeth and columns scale with it):\n");
        print_header("factor");
        for (double f : {0.5, 1.0, 2.0, 4.0, 8.0}) {
            char label[16];
            std::snprintf(label, sizeof label, "%.1f", f);
            print_row(label, static_cast<int>(20 * f), time_scene(paper_scene(4, 20, f), cycles, repeats));
        }
        return 0;
    }
    if (scenes.empty()) scenes = {{4, 10}, {12, 20}};
    print_header("h");
    for (const auto& [h, s] : scenes) print_row(std::to_string(h), s, time_scene(paper_scene(h, s), cycles, repeats));
    return 0;
}
