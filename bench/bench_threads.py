#!/usr/bin/env python3
"""The soft engine's threads as a user meets them: whole cycles driven from Python on a wide layer
that has mixed, 1 thread against 2 on the same engine, and the spatial order's gain on one thread.

    python3 bench/bench_threads.py [--factors 30,100] [--mix 100] [--cycles 3] [--repeats 5]

For each factor F (the paper's box, columns and teeth times F; h = 4, s = 10, f = 0.5: N = 360 F
grains) the layer first runs --mix cycles on 2 threads, so that grains have left their starting
neighbours (bench_soft --threads times fresh layers); then --repeats pairs of --cycles cycles, one
thread then two, each timed by wall clock.  Printed per F: ns per grain-step of each (minimum and
median), and the speedup as the median of the pairs' ratios (a pair sees the machine in one
state).  With --order, also one thread in the user's order against the spatial order
(soft/soft_engine.cpp, `order`) in the same process, alternating two cycles each: the spatial
order's own gain on one core.  --paper H,S[,F] ... does only that, on the paper's own box (90
grains a layer, h layers, s teeth, frequency F, 0.5 unless given; one thread), after --mix cycles:
the layers the figures run, which mix as they flow (a sweep point runs 1000 cycles).
"""

import argparse
import sys
import time

import numpy as np

import sawflow
from sawflow import _core


def wide_scene(factor: float) -> sawflow.Scene:
    s = sawflow.Scene()
    return s.replace(**{"box.width": s.box.width * factor, "grains.columns": int(s.grains.columns * factor),
                        "grains.layers": 4, "base.teeth": int(s.base.teeth * factor), "drive.frequency": 0.5})


def ns_per_grain_step(engine: sawflow.SoftEngine, cycles: int) -> float:
    steps = round(engine.period / engine.dt) * cycles
    start = time.perf_counter()
    engine.advance_cycles(cycles)
    return (time.perf_counter() - start) / steps / engine.size * 1e9


def order_ratio(engine: sawflow.SoftEngine, repeats: int) -> str:
    """One thread, two cycles in the user's order then two in the spatial order, `repeats` times.
    Two, not one: a bed that doubles its period (the paper's at f = 0.6 from h = 4 on, at
    f = 0.5 from about h = 12; measured per cycle, s = 20-40) alternates a cheap cycle and a dear
    one (27 and 36 ns per grain-step at h = 8, s = 40, f = 0.6), and one cycle each would time
    one order on the cheap cycles only."""
    engine.threads = 1
    user, spatial = [], []
    for _ in range(repeats):
        engine._engine.spatial_order_grains = 1 << 40   # the user's order, renumbered at once
        user.append(ns_per_grain_step(engine, 2))
        engine._engine.spatial_order_grains = _core.SoftEngine.default_spatial_order_grains
        spatial.append(ns_per_grain_step(engine, 2))
    user, spatial = np.array(user), np.array(spatial)
    return (f"1 thread, user's order {np.median(user):.1f}, spatial order {np.median(spatial):.1f} ns "
            f"(medians); ratio {np.median(spatial / user):.3f} [{(spatial / user).min():.3f}, "
            f"{(spatial / user).max():.3f}]")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--factors", default="30,100", help="widths in paper widths, comma-separated")
    ap.add_argument("--mix", type=int, default=100, help="cycles run first, on 2 threads")
    ap.add_argument("--cycles", type=int, default=3, help="cycles per timed run")
    ap.add_argument("--repeats", type=int, default=5, help="pairs of timed runs")
    ap.add_argument("--order", action="store_true", help="also the spatial order against the user's, 1 thread")
    ap.add_argument("--paper", nargs="+", metavar="H,S[,F]",
                    help="only the orders' comparison, on paper-width layers of h layers and s teeth")
    args = ap.parse_args(argv)
    for spec in args.paper or []:
        h, s, *f = spec.split(",")
        scene = sawflow.Scene().replace(**{"grains.layers": int(h), "base.teeth": int(s),
                                          "drive.frequency": float(f[0]) if f else 0.5})
        engine = sawflow.SoftEngine(scene, threads=1)
        engine.advance_cycles(args.mix)
        print(f"h = {h}, s = {s}, f = {scene.drive.frequency} (N = {engine.size}, after {args.mix} cycles): "
              f"{order_ratio(engine, args.repeats)}", flush=True)
    if args.paper:
        return 0
    for factor in (float(f) for f in args.factors.split(",")):
        engine = sawflow.SoftEngine(wide_scene(factor), threads=2)
        engine.advance_cycles(args.mix)
        one, two = [], []
        for _ in range(args.repeats):
            engine.threads = 1
            one.append(ns_per_grain_step(engine, args.cycles))
            engine.threads = 2
            two.append(ns_per_grain_step(engine, args.cycles))
        one, two = np.array(one), np.array(two)
        print(f"N = {engine.size}: 1 thread {one.min():.1f} [median {np.median(one):.1f}], 2 threads "
              f"{two.min():.1f} [median {np.median(two):.1f}] ns per grain-step; speedup {np.median(one / two):.2f} "
              f"[{(one / two).min():.2f}, {(one / two).max():.2f}]", flush=True)
        if args.order:
            print(f"  {order_ratio(engine, args.repeats)}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
