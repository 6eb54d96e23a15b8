"""First cross-engine look: the overall flow of thin layers with both engines.

    python validation/cross_engine.py --layers 1 2 3 --teeth 10 20 30 --cycles 300 -o runs/cross

runs every (h, s) at one frequency (f = 0.6 by default) with the soft engine (the paper's model)
and the hard engine with ``hard.restitution = "soft"`` (e_n(v_n) tabulated from the same soft
contact law, so both dissipate alike in head-on collisions), writes one run file per run
(``h2_s10_soft.h5``, ...), a figure of flow against s per h (``flows.png``), and prints a table
of the two flows ± their block errors, their difference in units of the combined error, and
the wall time of each run.  Runs go to a local process pool (``--jobs``); nothing is tuned and
the agreement or disagreement is reported as it is.
"""

import argparse
import concurrent.futures
import math
import os
import sys
import time

import sawflow
from sawflow import plots

ENGINES = ("soft", "hard")


def scene_for(layers: int, teeth: int, frequency: float, cycles: int, engine: str) -> sawflow.Scene:
    changes = {"grains.layers": layers, "base.teeth": teeth, "drive.frequency": frequency,
               "measure.cycles": cycles}
    if engine == "hard":
        changes["hard.restitution"] = "soft"
    return sawflow.Scene().replace(**changes)


def _one(args) -> tuple[tuple[int, int, str], str, float]:
    layers, teeth, frequency, cycles, engine, out = args
    path = os.path.join(out, f"h{layers}_s{teeth}_{engine}.h5")
    start = time.perf_counter()
    sawflow.run(scene_for(layers, teeth, frequency, cycles, engine), engine=engine, output=path,
                progress=False)
    return (layers, teeth, engine), path, time.perf_counter() - start


def run_all(layers: list[int], teeth: list[int], frequency: float, cycles: int, out: str,
            jobs: int = 1) -> tuple[dict, dict]:
    """Runs every (h, s, engine); returns {(h, s, engine): Result} and {(h, s, engine): seconds}."""
    os.makedirs(out, exist_ok=True)
    tasks = [(h, s, frequency, cycles, e, out) for h in layers for s in teeth for e in ENGINES]
    results, seconds = {}, {}
    if jobs <= 1:
        done = map(_one, tasks)
    else:
        pool = concurrent.futures.ProcessPoolExecutor(max_workers=jobs)
        done = pool.map(_one, tasks)
    for key, path, wall in done:
        results[key] = sawflow.load(path)
        seconds[key] = wall
    if jobs > 1:
        pool.shutdown()
    return results, seconds


def comparison_table(results: dict, seconds: dict) -> str:
    head = ("  h |  s |   soft flow ± err    |   hard flow ± err    | (hard-soft)/err | same sign"
            " | soft s | hard s")
    lines = [head, "-" * len(head)]
    for h, s in sorted({(k[0], k[1]) for k in results}):
        a, b = results[(h, s, "soft")], results[(h, s, "hard")]
        err = math.hypot(a.flow_err, b.flow_err)
        z = (b.flow - a.flow) / err if err > 0 else float("inf")
        same = "yes" if (a.flow > 0) == (b.flow > 0) else "no"
        lines.append(f"{h:3d} | {s:2d} | {a.flow:+9.4f} ± {a.flow_err:.4f} | {b.flow:+9.4f} ± "
                     f"{b.flow_err:.4f} | {z:+15.1f} | {same:>9} | {seconds[(h, s, 'soft')]:6.1f} | "
                     f"{seconds[(h, s, 'hard')]:6.1f}")
    return "\n".join(lines)


def flow_figure(results: dict, path: str) -> None:
    fig = plots.new_figure(figsize=(6.5, 4.5), layout="constrained")
    ax = fig.add_subplot()
    # One colour per thickness; solid circles the soft engine, dashed squares the hard one.
    for n, h in enumerate(sorted({k[0] for k in results})):
        teeth = sorted({k[1] for k in results if k[0] == h})
        for engine, style in (("soft", "o-"), ("hard", "s--")):
            rs = [results[(h, s, engine)] for s in teeth]
            ax.errorbar(teeth, [r.flow for r in rs], yerr=[r.flow_err for r in rs], fmt=style,
                        color=f"C{n}", capsize=3, label=f"h = {h}, {engine}")
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xlabel("teeth s")
    ax.set_ylabel("overall flow")
    ax.legend(fontsize=8, ncol=2)
    plots.save_figure(fig, path)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--layers", type=int, nargs="+", default=[1, 2, 3])
    p.add_argument("--teeth", type=int, nargs="+", default=[10, 20, 30])
    p.add_argument("--frequency", type=float, default=0.6)
    p.add_argument("--cycles", type=int, default=300)
    p.add_argument("--jobs", type=int, default=1, help="runs at once (a local process pool)")
    p.add_argument("-o", "--output", default="validation-runs/cross-engine")
    p.add_argument("--replot", action="store_true",
                   help="only redraw the figure and the table from the run files in --output")
    args = p.parse_args(argv)
    if args.replot:
        results = {(h, s, e): sawflow.load(os.path.join(args.output, f"h{h}_s{s}_{e}.h5"))
                   for h in args.layers for s in args.teeth for e in ENGINES}
        seconds = {k: r.wall_seconds for k, r in results.items()}
        flow_figure(results, os.path.join(args.output, "flows.png"))
        print(comparison_table(results, seconds))
        return 0
    results, seconds = run_all(args.layers, args.teeth, args.frequency, args.cycles, args.output,
                               args.jobs)
    flow_figure(results, os.path.join(args.output, "flows.png"))
    print(f"f = {args.frequency:g}, {args.cycles} cycles; hard engine with hard.restitution = 'soft'")
    print(comparison_table(results, seconds))
    return 0


if __name__ == "__main__":
    sys.exit(main())
