"""Stratified flow profiles v(z) for one layer thickness and several tooth counts: the
measurement of Levanon & Rapaport, PRE 64, 011304 (2001), Figs. 5 (h = 8) and 6 (h = 12).

    python validation/stratified_profiles.py --layers 8 --teeth 10 20 --cycles 1000 -o runs/fig5

writes one run file per tooth count (``h8_s10.h5``, ...), a figure with every profile on one
axis (``profiles.png``) and prints the overall flows and a table of v ± err by stratum.  The
model is not tuned: whatever it gives is reported.
"""

import argparse
import os
import sys


import sawflow
from sawflow import plots


def run_profiles(layers: int, teeth: list[int], frequency: float, cycles: int, out: str,
                 progress: bool = True) -> dict[int, sawflow.Result]:
    os.makedirs(out, exist_ok=True)
    results = {}
    for s in teeth:
        scene = sawflow.Scene().replace(**{"grains.layers": layers, "base.teeth": s,
                                           "drive.frequency": frequency,
                                           "measure.cycles": cycles})
        results[s] = sawflow.run(scene, output=os.path.join(out, f"h{layers}_s{s}.h5"),
                                 progress=progress)
    return results


def comparison_table(results: dict[int, sawflow.Result]) -> str:
    """Rows: strata; columns: tooth counts, each 'v ± err' (blank above a profile's top)."""
    teeth = sorted(results)
    depth = max(len(r.profile.z) for r in results.values())
    thickness = next(iter(results.values())).scene.measure.stratum
    head = "     z | " + " | ".join(f"{'s = ' + str(s):^17}" for s in teeth)
    lines = [head, "-" * len(head)]
    for i in range(depth):
        cells = []
        for s in teeth:
            p = results[s].profile
            cells.append(f"{p.velocity[i]:+8.4f} ± {p.error[i]:.4f}" if i < len(p.z) else " " * 17)
        lines.append(f"{(i + 0.5) * thickness:6.2f} | " + " | ".join(cells))
    lines.append("  flow | " + " | ".join(f"{results[s].flow:+8.4f} ± {results[s].flow_err:.4f}"
                                          for s in teeth))
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--layers", type=int, default=8, help="nominal thickness h (default 8)")
    p.add_argument("--teeth", type=int, nargs="+", default=[10, 20], help="tooth counts s")
    p.add_argument("--frequency", type=float, default=0.5)
    p.add_argument("--cycles", type=int, default=1000)
    p.add_argument("-o", "--output", default="validation-runs/profiles")
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    results = run_profiles(args.layers, args.teeth, args.frequency, args.cycles, args.output,
                           progress=not args.no_progress)
    fig = plots.new_figure(figsize=(6.5, 4.5), layout="constrained")
    ax = fig.add_subplot()
    for s in sorted(results):
        plots.plot_profile(results[s], ax=ax)
    ax.set_title(f"h = {args.layers}, f = {args.frequency:g}, {args.cycles} cycles")
    ax.legend(fontsize=8)
    plots.save_figure(fig, os.path.join(args.output, "profiles.png"))
    print(comparison_table(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
