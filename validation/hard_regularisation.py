"""Does the hard engine's collapse regularisation bias the flow?

    python validation/hard_regularisation.py --layers 1 --teeth 10 --cycles 300

runs one thin layer with the hard engine (``hard.restitution = "soft"``, as the cross-engine
comparison uses it) at the defaults and with the TC time and the velocity threshold changed by
factors of 10 either way, plus the exact polyline base and smooth grains for scale, and prints
the flow ± its block error, the events per cycle and the share of collisions the TC model or the
threshold made elastic.  A flow that does not move with tc and the threshold (within the
errors) means the regularisation only absorbs the micro-bounces of resting grains.
"""

import argparse
import sys

import sawflow

VARIANTS = (
    ("defaults", {}),
    ("tc = 1e-5", {"hard.tc": 1e-5}),
    ("tc = 1e-6", {"hard.tc": 1e-6}),
    ("threshold = 1e-2", {"hard.velocity_threshold": 1e-2}),
    ("threshold = 1e-4", {"hard.velocity_threshold": 1e-4}),
    ("segments base", {"base.surface": "segments"}),
    ("smooth (mu = 0)", {"hard.mu": 0.0}),
)


def run_variants(layers: int, teeth: int, frequency: float, cycles: int) -> list[tuple[str, sawflow.Result]]:
    base = sawflow.Scene().replace(**{"grains.layers": layers, "base.teeth": teeth,
                                      "drive.frequency": frequency, "measure.cycles": cycles,
                                      "hard.restitution": "soft"})
    return [(name, sawflow.run(base.replace(**changes), engine="hard", progress=False))
            for name, changes in VARIANTS]


def table(results: list[tuple[str, sawflow.Result]]) -> str:
    lines = [f"{'variant':18s} | {'flow ± err':>19s} | events/cycle | elastic share | wall s"]
    lines.append("-" * len(lines[0]))
    for name, r in results:
        st = r.statistics
        collisions = st["grain_collisions"] + st["base_collisions"]
        elastic = (st["tc_elastic"] + st["threshold_elastic"]) / max(collisions, 1)
        cycles = r.scene.measure.cycles + r.scene.measure.equilibration
        lines.append(f"{name:18s} | {r.flow:+9.4f} ± {r.flow_err:.4f} | {st['events'] / cycles:12.0f} | "
                     f"{elastic:13.2f} | {r.wall_seconds:6.1f}")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--layers", type=int, default=1)
    p.add_argument("--teeth", type=int, default=10)
    p.add_argument("--frequency", type=float, default=0.6)
    p.add_argument("--cycles", type=int, default=300)
    args = p.parse_args(argv)
    results = run_variants(args.layers, args.teeth, args.frequency, args.cycles)
    print(f"h = {args.layers}, s = {args.teeth}, f = {args.frequency:g}, {args.cycles} cycles, "
          "hard engine with hard.restitution = 'soft'")
    print(table(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
