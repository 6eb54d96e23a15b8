// Throughput of the soft engine: ns per grain-step on the paper's scenes (base included).
//   bench_soft                 h = 4, s = 10 and h = 12, s = 20 at f = 0.5, 5 repeats, medians
//   bench_soft --scaling       h = 1, 2, 4, 8, 16, 32 at s = 20: cost per grain-step vs N
//                              (thicker layers also have more contacts per grain), then
//                              h = 4 in boxes 1/2 to 8 times as wide (same layer, N alone grows)
//   bench_soft --cycles C      cycles timed per repeat (after 5 untimed warm-up cycles)
//   bench_soft --skin S        Verlet skin (soft.skin, default 0.3)
// Each repeat times advance_cycles on a fresh engine; the median and the min-max spread are
// printed, and the ratio of the two scenes is taken within one process.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "soft/soft_engine.hpp"

using sawflow::core::Scene;
using sawflow::soft::SoftEngine;

namespace {

struct Timing {
    double median_ns, min_ns, max_ns;
    std::size_t grains;
    std::int64_t rebuilds;
};

double g_skin = 0.3;

Timing time_scene(int layers, int teeth, int cycles, int repeats, double width_factor = 1.0) {
    Scene s;
    s.soft.skin = g_skin;
    // Wider boxes keep the tooth width and the grain density: columns and teeth scale with width.
    s.box.width *= width_factor;
    s.grains.columns = static_cast<std::int64_t>(s.grains.columns * width_factor);
    teeth = static_cast<int>(teeth * width_factor);
    s.grains.layers = layers;
    s.base.teeth = teeth;
    s.drive.frequency = 0.5;
    std::vector<double> ns;
    std::size_t n = 0;
    std::int64_t rebuilds = 0;
    for (int r = 0; r < repeats; ++r) {
        SoftEngine e(s);
        e.advance_cycles(5);
        const std::int64_t steps0 = e.step(), builds0 = e.neighbour_rebuilds();
        const auto t0 = std::chrono::steady_clock::now();
        e.advance_cycles(cycles);
        const auto t1 = std::chrono::steady_clock::now();
        const double steps = static_cast<double>(e.step() - steps0);
        n = e.size();
        rebuilds = e.neighbour_rebuilds() - builds0;
        ns.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count() / (steps * n));
    }
    std::sort(ns.begin(), ns.end());
    return {ns[ns.size() / 2], ns.front(), ns.back(), n, rebuilds};
}

}  // namespace

int main(int argc, char** argv) {
    bool scaling = false;
    int cycles = 20, repeats = 5;
    for (int i = 1; i < argc; ++i) {
        if (!std::strcmp(argv[i], "--scaling")) scaling = true;
        else if (!std::strcmp(argv[i], "--cycles") && i + 1 < argc) cycles = std::stoi(argv[++i]);
        else if (!std::strcmp(argv[i], "--repeats") && i + 1 < argc) repeats = std::stoi(argv[++i]);
        else if (!std::strcmp(argv[i], "--skin") && i + 1 < argc) g_skin = std::stod(argv[++i]);
        else {
            std::fprintf(stderr, "usage: bench_soft [--scaling] [--cycles C] [--repeats R] [--skin S]\n");
            return 2;
        }
    }
    std::printf("soft engine, f = 0.5, dt = 0.005, %d cycles per repeat, %d repeats (median [min, max])\n", cycles,
                repeats);
    std::printf("%6s %6s %8s %14s %22s %10s\n", "h", "s", "N", "ns/grain-step", "spread", "rebuilds");
    if (scaling) {
        for (int h : {1, 2, 4, 8, 16, 32}) {
            const Timing t = time_scene(h, 20, cycles, repeats);
            std::printf("%6d %6d %8zu %14.1f   [%7.1f, %7.1f] %10lld\n", h, 20, t.grains, t.median_ns, t.min_ns,
                        t.max_ns, static_cast<long long>(t.rebuilds));
        }
        std::printf("h = 4, box width 90 x factor (teeth and columns scale with it):\n");
        std::printf("%6s %6s %8s %14s %22s %10s\n", "factor", "s", "N", "ns/grain-step", "spread", "rebuilds");
        for (double f : {0.5, 1.0, 2.0, 4.0, 8.0}) {
            const Timing t = time_scene(4, 20, cycles, repeats, f);
            std::printf("%6.1f %6d %8zu %14.1f   [%7.1f, %7.1f] %10lld\n", f, static_cast<int>(20 * f), t.grains,
                        t.median_ns, t.min_ns, t.max_ns, static_cast<long long>(t.rebuilds));
        }
        return 0;
    }
    const Timing a = time_scene(4, 10, cycles, repeats);
    const Timing b = time_scene(12, 20, cycles, repeats);
    std::printf("%6d %6d %8zu %14.1f   [%7.1f, %7.1f] %10lld\n", 4, 10, a.grains, a.median_ns, a.min_ns, a.max_ns,
                static_cast<long long>(a.rebuilds));
    std::printf("%6d %6d %8zu %14.1f   [%7.1f, %7.1f] %10lld\n", 12, 20, b.grains, b.median_ns, b.min_ns, b.max_ns,
                static_cast<long long>(b.rebuilds));
    std::printf("ratio (h=12,s=20) / (h=4,s=10) per grain-step: %.2f\n", b.median_ns / a.median_ns);
    return 0;
}
