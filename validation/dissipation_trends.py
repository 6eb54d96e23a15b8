"""Energy-dissipation trends in both engines (issue 8).

    python validation/dissipation_trends.py --preset quick -o runs/dissipation --workers 1

From one thin-layer base scene (the paper's parameters: WCA, gamma_n = gamma_s = 5, mu = 0.5)
it varies one parameter at a time and runs each one-axis sweep with the soft engine and with
the hard engine under the matched model (hard.restitution = "soft", hard.tangential = "soft",
same [contact]; ``sawflow.sweep`` on Dask, one LocalCluster of ``--workers`` workers):

* ``gamma_s``: contact.gamma_s from 0 to the paper's 5 (the paper: "the main effect of rotation
  and the associated damping is to increase energy dissipation");
* ``gamma_n``: contact.gamma_n (e_n of a gentle WCA contact falls as it grows);
* ``frequency``: drive.frequency;
* ``layers``: grains.layers;
* ``repulsion``: WCA against the linear law (k = 1000) ("similar results").

Measured per point: the dissipation per grain and per cycle D (the run's ``dissipated``), the
kinetic energy per grain at the base's lowest point K, the rate D / K (per cycle), the share of
the tangential channels, and the flow. Errors of D are standard errors of 10 block means of the
per-cycle values in the run file. A trend's direction is "up" or "down" when the two ends differ
by more than 2 combined standard errors and no step between neighbouring values goes the other
way by more than 2 of its combined standard errors (monotonic within the errors), "flat" when
the ends are within that, else "non-monotonic".

Writes ``OUT/dissipation_trends.md`` (every point, and a table of each trend's direction per
engine for D and for D/K) and ``OUT/dissipation_trends.png``, and prints the Markdown.
Nothing is tuned.
"""

import argparse
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import numpy as np  # noqa: E402

import sawflow  # noqa: E402
from sawflow import plots  # noqa: E402
import xval_common as xc  # noqa: E402

PRESETS = {
    "quick": dict(base={"grains.layers": 2, "base.teeth": 20, "drive.frequency": 0.6},
                  trends={"gamma_s": ("contact.gamma_s", [0.0, 1.0, 2.5, 5.0]),
                          "gamma_n": ("contact.gamma_n", [1.0, 2.5, 5.0, 10.0]),
                          "frequency": ("drive.frequency", [0.5, 0.6, 0.7]),
                          "layers": ("grains.layers", [1, 2, 3]),
                          "repulsion": ("contact.repulsion", ["wca", "linear"])},
                  cycles=80, equilibration=10),
    "full": dict(base={"grains.layers": 2, "base.teeth": 20, "drive.frequency": 0.6},
                 trends={"gamma_s": ("contact.gamma_s", [0.0, 0.5, 1.0, 2.0, 3.0, 4.0, 5.0]),
                         "gamma_n": ("contact.gamma_n", [1.0, 2.0, 3.5, 5.0, 7.5, 10.0]),
                         "frequency": ("drive.frequency", [0.4, 0.5, 0.6, 0.7]),
                         "layers": ("grains.layers", [1, 2, 3, 4]),
                         "repulsion": ("contact.repulsion", ["wca", "linear"])},
                 cycles=1000, equilibration=100),
    "tiny": dict(base={"grains.layers": 1, "base.teeth": 10, "drive.frequency": 0.7},
                 trends={"gamma_s": ("contact.gamma_s", [0.0, 5.0]),
                         "repulsion": ("contact.repulsion", ["wca", "linear"])},
                 cycles=6, equilibration=0),
}
ENGINES = ("soft", "hard")
TANGENTIAL = ("dissipated_tangential_grain", "dissipated_tangential_base")


def sweeps_for(p: dict, columns: int | None = None) -> dict[tuple[str, str], sawflow.Sweep]:
    scene = xc.protocol_scene(p, columns, **p["base"])
    hard = scene.replace(**{"hard.restitution": "soft", "hard.tangential": "soft"})
    out = {}
    for trend, (key, values) in p["trends"].items():
        out[(trend, "soft")] = sawflow.Sweep(scene, axes={key: values}, engine="soft")
        out[(trend, "hard")] = sawflow.Sweep(hard, axes={key: values}, engine="hard")
    return out


def point_values(ds, directory: str) -> list[dict]:
    """Per point of a one-axis sweep: its value, D, D's error, K, D/K, tangential share, flow."""
    key = ds["flow"].dims[0]
    out = []
    for rec in xc.records(ds):
        v = {"value": rec[key], "error": rec["error"], "flow": rec["flow"],
             "flow_err": rec["flow_err"], "D": rec["dissipated"], "K": rec["kinetic_lowest"]}
        v["D_err"] = math.nan
        i = list(ds[key].values).index(rec[key])
        run_file = str(ds["run_file"].values[i])
        if run_file and math.isfinite(v["D"]):
            r = sawflow.load(os.path.join(directory, run_file))
            n = len(r.diameters)
            v["D_err"] = xc.block_error(np.asarray(r.energy["dissipated"]) / n,
                                      r.scene.measure.blocks)
        v["DK"] = v["D"] / v["K"] if v["K"] > 0 else math.nan
        tang = sum(rec[k] for k in TANGENTIAL)
        v["tangential_share"] = tang / v["D"] if v["D"] > 0 else math.nan
        out.append(v)
    return out


def direction(vals: list[float], errs: list[float]) -> str:
    """"up" or "down" when the ends differ by more than 2 combined s.e. and no step between
    neighbours goes the other way by more than 2 of its combined s.e. (monotonic within the
    errors: a noise-sized dip on a plateau is not a reversal); "flat" when the ends are within
    2 s.e.; else "non-monotonic". Without errors (all zero) every step counts."""
    if len(vals) < 2 or not all(math.isfinite(x) for x in vals):
        return "failed point"
    errs = [x if math.isfinite(x) else 0.0 for x in errs]
    if abs(vals[-1] - vals[0]) <= 2 * math.hypot(errs[0], errs[-1]):
        return "flat"
    rising = vals[-1] > vals[0]
    for a, b, ea, eb in zip(vals, vals[1:], errs, errs[1:]):
        step = b - a if rising else a - b
        if step < 0 and (-step > 2 * math.hypot(ea, eb) or ea == eb == 0.0):
            return "non-monotonic"
    return "up" if rising else "down"


def analyse(datasets: dict, out_dir: str) -> dict:
    res = {}
    for (trend, engine), ds in datasets.items():
        res[(trend, engine)] = point_values(ds, os.path.join(out_dir, f"{trend}_{engine}"))
    return res


DIRECTION_HEADER = ["trend", "D soft", "D hard", "D/K soft", "D/K hard", "flow signs soft",
                    "flow signs hard", "D: engines"]


def direction_rows(res: dict, p: dict) -> list[list[str]]:
    """One row per trend: the direction of D and of D/K in each engine, the flow signs, and
    whether the engines' D directions are the same."""
    drows = []
    for trend in p["trends"]:
        row = [trend]
        for engine in ENGINES:
            pts = res[(trend, engine)]
            row.append(direction([v["D"] for v in pts], [v["D_err"] for v in pts]))
        for engine in ENGINES:
            pts = res[(trend, engine)]
            row.append(direction([v["DK"] for v in pts], [0.0] * len(pts)))
        for engine in ENGINES:
            signs = ["+" if v["flow"] > 2 * v["flow_err"] else "−" if v["flow"] < -2 * v["flow_err"]
                     else "0" if math.isfinite(v["flow"]) else "x" for v in res[(trend, engine)]]
            row.append(" ".join(signs))
        row.append("same" if row[1] == row[2] else "differ")
        drows.append(row)
    return drows


def report(res: dict, p: dict) -> str:
    b = p["base"]
    lines = ["# Energy-dissipation trends in both engines", "",
             f"Base scene h = {b['grains.layers']}, s = {b['base.teeth']}, "
             f"f = {b['drive.frequency']:g}, WCA, gamma_n = gamma_s = 5, mu = 0.5; "
             f"{p['cycles']} measured cycles after {p['equilibration']}. Hard engine: matched "
             "model (restitution and tangential tables of the same soft contact). D: dissipation "
             "per grain and cycle (± s.e. of block means); K: kinetic energy per grain at the "
             "base's lowest point; D/K per cycle; tangential share of D. "
             "Direction: up/down when the ends differ by > 2 combined s.e. and no step goes "
             "back by more than 2 of its combined s.e.", ""]
    rows = []
    for (trend, engine), pts in res.items():
        key = p["trends"][trend][0]
        for v in pts:
            if v["error"]:
                rows.append([trend, engine, f"{key} = {v['value']}", "failed: "
                             + v["error"].strip()[:80], "", "", "", ""])
                continue
            rows.append([trend, engine, f"{key} = {v['value']}", xc.pm(v["D"], v["D_err"], 4),
                         f"{v['K']:.4f}", f"{v['DK']:.3f}", f"{v['tangential_share']:.2f}",
                         xc.pm(v["flow"], v["flow_err"])])
    lines.append(xc.markdown_table(["trend", "engine", "point", "D", "K", "D/K",
                                    "tangential share", "flow ± s.e."], rows))
    lines += ["", "## Direction of each trend (as the parameter grows)", ""]
    lines.append(xc.markdown_table(DIRECTION_HEADER, direction_rows(res, p)))
    lines += ["", "(D/K has no error estimate here: its direction is that of the values, "
              "'flat' only when the ends are equal. For repulsion, 'up' and 'down' go from the "
              "first value listed to the second. Flow signs at 2 s.e., one per point in the "
              "order of the parameter values.)"]
    return "\n".join(lines) + "\n"


def figure(res: dict, p: dict, path: str) -> None:
    trends = list(p["trends"])
    fig = plots.new_figure(figsize=(3.0 * len(trends), 5.2), layout="constrained")
    for j, trend in enumerate(trends):
        key, values = p["trends"][trend]
        x = list(range(len(values))) if isinstance(values[0], str) else values
        for row, (q, qerr, label) in enumerate((("D", "D_err", "D per grain and cycle  (ε)"),
                                                 ("DK", None, "D / K_lowest per cycle"))):
            ax = fig.add_subplot(2, len(trends), row * len(trends) + j + 1)
            for n, engine in enumerate(ENGINES):
                pts = res[(trend, engine)]
                ax.errorbar(x, [v[q] for v in pts],
                            yerr=[v[qerr] for v in pts] if qerr else None,
                            fmt="o-" if engine == "soft" else "s--", color=f"C{n}", capsize=3,
                            label=engine)
            if isinstance(values[0], str):
                ax.set_xticks(x, values)
            # D / K spans two decades where a bed barely moves (K_lowest small): a log axis keeps
            # the other points readable.
            shown = [v[q] for engine in ENGINES for v in res[(trend, engine)]]
            if row == 1 and min(shown) > 0.0 and max(shown) > 20.0 * min(shown):
                ax.set_yscale("log")
            ax.set_xlabel(key, fontsize=8)
            if j == 0:
                ax.set_ylabel(label, fontsize=8)
            if row == 0 and j == 0:
                ax.legend(fontsize=7)
    plots.save_figure(fig, path, dpi=80)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    xc.add_run_options(ap, PRESETS, "validation-runs/dissipation-trends")
    ap.add_argument("--cycles", type=int)
    args = ap.parse_args(argv)
    p = dict(PRESETS[args.preset])
    if args.cycles is not None:
        p["cycles"] = args.cycles
    os.makedirs(args.output, exist_ok=True)
    specs = sweeps_for(p, args.columns)
    with xc.dask_client(args.workers, args.scheduler) as client:
        datasets = {k: sawflow.sweep(spec, os.path.join(args.output, f"{k[0]}_{k[1]}"),
                                     client=client, progress=args.progress)
                    for k, spec in specs.items()}
    res = analyse(datasets, args.output)
    text = report(res, p)
    xc.write_report(text, args.output, "dissipation_trends")
    b = p["base"]
    xc.write_summary(args.output, "dissipation_trends", "Energy-dissipation trends", argv,
                     args.preset, [{"caption": f"Direction of each trend as the parameter grows "
                                    f"(base h = {b['grains.layers']}, s = {b['base.teeth']}, "
                                    f"f = {b['drive.frequency']:g}; {p['cycles']} cycles; D per "
                                    "grain and cycle, up/down beyond 2 combined s.e.)",
                                    "header": DIRECTION_HEADER,
                                    "rows": direction_rows(res, p)}])
    figure(res, p, os.path.join(args.output, "dissipation_trends.png"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
