"""How far one run's error bar covers the spread between seeds.

    python validation/seed_spread.py --preset quick -o runs/seeds --workers 2

A run's flow error is the standard error of its block means: the error of that run's time
average.  ``grains.seed`` also draws the grains' diameters (a quenched polydispersity) and their
initial velocities, so runs from different seeds are different samples of the model.  For each
scene this runs one sweep over ``grains.seed`` (``sawflow.sweep`` on Dask, one LocalCluster of
``--workers`` single-threaded workers; run files in ``OUT/<scene>/points``, finished points
reused) and compares the seeds' spread of flows with their error bars:

* ``spread``: the sample standard deviation of the seeds' flows;
* ``median s.e.``: the median of their block standard errors;
* ``ratio`` = spread / median s.e., with its approximate standard error ratio / sqrt(2 (n - 1))
  (the sample s.d. of n normal values); 1 when a run's error bar is the whole spread;
* the seeds' mean flow and its standard error spread / sqrt(n): the model's flow at the scene.

The ``paper`` preset is the paper's protocol (1000 cycles, 10 blocks, no equilibration) on
h = 4, 8 and 12 at s = 20, f = 0.5; ``quick`` the same over 300 cycles after 30.  Writes
``OUT/seed_spread.md`` and ``OUT/seed_spread.json`` (its table in the other studies' summary
format; ``sawflow report`` leaves it out, its section being the engines' comparison) and prints
the Markdown.  Nothing is tuned.
"""

import argparse
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import numpy as np  # noqa: E402

import sawflow  # noqa: E402
import xval_common as xc  # noqa: E402

PRESETS = {
    "paper": dict(scenes=[(4, 20, 0.5), (8, 20, 0.5), (12, 20, 0.5)], seeds=12, cycles=1000,
                  equilibration=0),
    "quick": dict(scenes=[(4, 20, 0.5), (12, 20, 0.5)], seeds=8, cycles=300, equilibration=30),
    "tiny": dict(scenes=[(1, 5, 0.6)], seeds=3, cycles=4, equilibration=0),
}
HEADER = ["h", "s", "f", "seeds", "mean flow ± s.e. (seeds)", "spread", "median s.e.",
          "ratio ± s.e.", "failed"]


def scene_name(h: int, s: int, f: float) -> str:
    return f"h{h}_s{s}_f{f:g}"


def sweeps_for(p: dict, columns: int | None = None) -> dict[str, sawflow.Sweep]:
    out = {}
    for h, s, f in p["scenes"]:
        scene = xc.protocol_scene(p, columns, **{"grains.layers": h, "base.teeth": s,
                                                  "drive.frequency": f})
        out[scene_name(h, s, f)] = sawflow.Sweep(
            scene, axes={"grains.seed": list(range(1, p["seeds"] + 1))}, engine="soft")
    return out


def spread(flows: np.ndarray, errors: np.ndarray) -> dict:
    """The seeds' statistics (flows and errors of the finished points)."""
    n = len(flows)
    sd = float(np.std(flows, ddof=1)) if n > 1 else math.nan
    med = float(np.median(errors)) if n else math.nan
    ratio = sd / med if n > 1 and med > 0 else math.nan
    return {"n": n, "mean": float(np.mean(flows)) if n else math.nan,
            "mean_err": sd / math.sqrt(n) if n > 1 else math.nan, "spread": sd,
            "median_se": med, "ratio": ratio,
            "ratio_err": ratio / math.sqrt(2 * (n - 1)) if n > 1 else math.nan}


def analyse(datasets: dict) -> dict:
    res = {}
    for name, ds in datasets.items():
        recs = xc.records(ds)
        ok = [r for r in recs if not r["error"] and math.isfinite(r["flow"])]
        stats = spread(np.array([r["flow"] for r in ok]), np.array([r["flow_err"] for r in ok]))
        stats["failed"] = len(recs) - len(ok)
        res[name] = stats
    return res


def rows(res: dict, p: dict) -> list[list]:
    out = []
    for h, s, f in p["scenes"]:
        r = res[scene_name(h, s, f)]
        out.append([h, s, f"{f:g}", r["n"], xc.pm(r["mean"], r["mean_err"], 4), f"{r['spread']:.4f}",
                    f"{r['median_se']:.4f}", f"{r['ratio']:.2f} ± {r['ratio_err']:.2f}", r["failed"]])
    return out


def report(res: dict, p: dict) -> str:
    lines = ["# The spread between seeds against one run's error bar", "",
             f"Soft engine, the paper's model; {p['cycles']} measured cycles after "
             f"{p['equilibration']}, {xc.protocol_blocks(p)} blocks; seeds 1-{p['seeds']} "
             "(grains.seed draws the diameters and the initial velocities). spread: the sample "
             "s.d. of the seeds' flows; ratio = spread / median block s.e. (1: a run's error "
             "bar is the whole spread), its s.e. ratio / sqrt(2 (n - 1)).", ""]
    lines.append(xc.markdown_table(HEADER, rows(res, p)))
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    xc.add_run_options(ap, PRESETS, "validation-runs/seed-spread")
    ap.add_argument("--seeds", type=int, help="seeds per scene (default: the preset's)")
    args = ap.parse_args(argv)
    p = dict(PRESETS[args.preset])
    if args.seeds is not None:
        if args.seeds < 2:
            ap.error(f"--seeds: {args.seeds} is too few: a spread needs at least 2 seeds")
        p["seeds"] = args.seeds
    os.makedirs(args.output, exist_ok=True)
    specs = sweeps_for(p, args.columns)
    with xc.dask_client(args.workers, args.scheduler) as client:
        datasets = {k: sawflow.sweep(spec, os.path.join(args.output, k), client=client,
                                     progress=args.progress)
                    for k, spec in specs.items()}
    res = analyse(datasets)
    xc.write_report(report(res, p), args.output, "seed_spread")
    xc.write_summary(args.output, "seed_spread", "The spread between seeds", argv, args.preset,
                     [{"caption": f"Seeds' spread of the flow against one run's error bar "
                                  f"({p['cycles']} cycles, {p['seeds']} seeds per scene)",
                       "header": HEADER, "rows": rows(res, p)}])
    return 0


if __name__ == "__main__":
    sys.exit(main())
