"""Flow directions of fluidized thin layers in both engines (issue 8).

    python validation/thin_layers.py --preset quick -o runs/thin --workers 1

Over a grid of thin layers (h, s, f) it runs four sweeps (``sawflow.sweep`` on Dask, one
LocalCluster of ``--workers`` single-threaded workers; run files in ``OUT/<sweep>/points``,
finished points reused), as two pairs of soft engine and hard engine with the matched model
(hard.restitution = "soft", hard.tangential = "soft", same [contact]):

* ``paper``: the paper's parameters (WCA, gamma_n = gamma_s = 5, mu = 0.5, lambda = 1):
  ``soft_paper`` and ``hard_paper``;
* ``stiff``: the linear law at the stiffest contact.stiffness_scale of the stiff-limit study
  (lambda = 1000 by default, t_c = 0.0022; the linear law keeps e_n = 0.70 and the tangential
  outcome at every lambda): ``soft_stiff`` and ``hard_stiff``.

A flow is significant when |flow| > 2 standard errors; its sign is then +1 or -1, else 0.
For each pair: the agreement rate (same sign) among points where both flows are significant,
separately for fluidized and non-fluidized points. A point is fluidized when both engines'
``fluidization`` (granular temperature at the base's lowest point over m g d) is >= 0.1
(``--fluidized``): a layer the base never throws stays far below it (7e-4 soft, 2e-6 hard
measured at h = 2, s = 10, f = 0.3), a thrown one is of order 0.1-1; 0.1, a thermal speed
about 0.3 sqrt(g d), sits in that gap and the table lists every value so that another split
can be read off.

The hard engine is slow on beds that rest on the base (Gamma = A (2 pi f)^2 / g < 1, f < 0.36
here; measured 1-3.4 s per cycle at f = 0.4 for h = 1-3, s = 60 against 0.1 s at f = 0.7),
so the quick preset keeps f >= 0.5; ``--hard-max-event-rate`` lowers hard.max_event_rate, which
stops such a point with a recorded failure (reported, never retried as a success).

Writes ``OUT/thin_layers.md`` (every point: flow ± s.e., fluidization, sign per engine; the
agreement rates; failed points with their messages) and ``OUT/thin_layers.png`` (the sign map
per engine and h), and prints the Markdown. Nothing is tuned.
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
    "quick": dict(layers=[1, 2, 3], teeth=[5, 20, 60], frequencies=[0.5, 0.7], cycles=100,
                  equilibration=10, stiff_lambda=1000.0),
    "full": dict(layers=[1, 2, 3, 4], teeth=[5, 10, 20, 30, 40, 60],
                 frequencies=[0.4, 0.5, 0.6, 0.7], cycles=1000, equilibration=100,
                 stiff_lambda=1000.0),
    "tiny": dict(layers=[1], teeth=[5, 20], frequencies=[0.7], cycles=6, equilibration=0,
                 stiff_lambda=100.0),
}
PAIRS = {"paper": ("soft_paper", "hard_paper"), "stiff": ("soft_stiff", "hard_stiff")}
SWEEPS = ("soft_paper", "hard_paper", "soft_stiff", "hard_stiff")
# the order the sweeps run in: cheapest first (the stiff soft sweep costs about sqrt(lambda)
# times the paper's), so an interrupted run leaves the most sweeps finished for the next
RUN_ORDER = ("soft_paper", "hard_paper", "hard_stiff", "soft_stiff")


def sweep_names(pairs) -> list[str]:
    """The sweeps of the selected pairs, in SWEEPS order."""
    return [n for n in SWEEPS if any(n in PAIRS[p] for p in pairs)]
KEYS = ("grains.layers", "base.teeth", "drive.frequency")


def sweeps_for(p: dict, columns: int | None = None,
               hard_max_event_rate: float | None = None) -> dict[str, sawflow.Sweep]:
    scene = xc.protocol_scene(p, columns)
    axes = {"grains.layers": p["layers"], "base.teeth": p["teeth"],
            "drive.frequency": p["frequencies"]}
    matched = {"hard.restitution": "soft", "hard.tangential": "soft"}
    if hard_max_event_rate is not None:
        matched["hard.max_event_rate"] = hard_max_event_rate
    stiff = scene.replace(**{"contact.repulsion": "linear",
                             "contact.stiffness_scale": p["stiff_lambda"]})
    return {"soft_paper": sawflow.Sweep(scene, axes=axes, engine="soft"),
            "hard_paper": sawflow.Sweep(scene.replace(**matched), axes=axes, engine="hard"),
            "soft_stiff": sawflow.Sweep(stiff, axes=axes, engine="soft"),
            "hard_stiff": sawflow.Sweep(stiff.replace(**matched), axes=axes, engine="hard")}


sign = xc.significant_sign


def analyse(datasets: dict, threshold: float, pairs=tuple(PAIRS)) -> dict:
    by_point: dict[tuple, dict] = {}
    for name, ds in datasets.items():
        for rec in xc.records(ds):
            by_point.setdefault(tuple(rec[k] for k in KEYS), {})[name] = rec
    rates = {}
    for pair in pairs:
        soft, hard = PAIRS[pair]
        for label in ("fluidized", "not fluidized"):
            rates[(pair, label)] = {"both significant": 0, "agree": 0, "points": 0,
                                    "one significant": 0, "neither": 0, "failed": 0}
        for key, recs in by_point.items():
            a, b = recs[soft], recs[hard]
            fl = (min(a["fluidization"], b["fluidization"])
                  if math.isfinite(a["fluidization"] + b["fluidization"]) else math.nan)
            label = "fluidized" if fl >= threshold else "not fluidized"
            r = rates[(pair, label)]
            sa, sb = sign(a), sign(b)
            if sa is None or sb is None:
                # a failed point has no fluidization either: counted under "not fluidized"
                rates[(pair, "not fluidized")]["failed"] += 1
                continue
            r["points"] += 1
            if sa and sb:
                r["both significant"] += 1
                r["agree"] += sa == sb
            elif sa or sb:
                r["one significant"] += 1
            else:
                r["neither"] += 1
    return {"points": by_point, "rates": rates, "pairs": list(pairs)}


def _cell(rec: dict) -> str:
    if not math.isfinite(rec["flow"]):
        return "failed"
    s = sign(rec)
    mark = {1: "+", -1: "−", 0: "0"}[s]
    return f"{rec['flow']:+.3f} ± {rec['flow_err']:.3f} ({mark}; T {rec['fluidization']:.2f})"


RATE_HEADER = ["pair", "points", "run", "both significant", "same sign", "one significant",
               "neither", "failed"]
Z_HEADER = ["pair", "soft signs", "hard signs", "abs(z) < 2", "median abs(z)",
            "z per point (table order)"]


def rate_rows(res: dict) -> list[list]:
    """Per pair and fluidization class: the points, and the sign agreement where both flows
    are significant."""
    rrows = []
    for (pair, label), r in res["rates"].items():
        n = r["both significant"]
        rate = f"{r['agree']}/{n} = {r['agree'] / n:.0%}" if n else "no such points"
        rrows.append([pair, label, r["points"], n, rate, r["one significant"], r["neither"],
                      r["failed"]])
    return rrows


def z_rows(res: dict) -> list[list]:
    """Per pair: each engine's sign counts and the magnitudes' agreement, z = (hard - soft) /
    combined s.e."""
    srows = []
    for pair in res["pairs"]:
        soft, hard = PAIRS[pair]
        zs = []
        for _, recs in sorted(res["points"].items()):
            a, b = recs[soft], recs[hard]
            if math.isfinite(a["flow"] + b["flow"]):
                zs.append((b["flow"] - a["flow"]) / math.hypot(a["flow_err"], b["flow_err"]))
        counts = []
        for name in (soft, hard):
            ss = [sign(recs[name]) for recs in res["points"].values()]
            counts.append(f"{ss.count(1)} + / {ss.count(-1)} − / {ss.count(0)} n.s. / "
                          f"{ss.count(None)} failed")
        within = sum(abs(z) < 2 for z in zs)
        srows.append([pair, counts[0], counts[1], f"{within}/{len(zs)}",
                      f"{float(np.median(np.abs(zs))):.1f}" if zs else "-",
                      " ".join(f"{z:+.1f}" for z in zs)])
    return srows


def report(res: dict, p: dict, threshold: float) -> str:
    lines = ["# Flow directions of thin layers: soft and hard engines", "",
             f"{p['cycles']} measured cycles after {p['equilibration']}; s.e. from "
             f"{min(10, p['cycles'])} blocks. paper: WCA, gamma = 5, lambda = 1 (hard: matched "
             f"model). stiff: linear law at lambda = {p['stiff_lambda']:g} (hard: matched "
             "model). Each cell: flow ± s.e. (sign at 2 s.e.: +, −, or 0 when not "
             f"significant; T = fluidization). A point is fluidized when both engines of the "
             f"pair have T >= {threshold:g}.", ""]
    rows = []
    sweeps, pairs = sweep_names(res["pairs"]), res["pairs"]
    for key in sorted(res["points"]):
        recs = res["points"][key]
        row = [*key[:2], f"{key[2]:g}"]
        row += [_cell(recs[n]) for n in sweeps]
        for pair in pairs:
            sa, sb = sign(recs[PAIRS[pair][0]]), sign(recs[PAIRS[pair][1]])
            row.append("failed" if sa is None or sb is None else
                       ("yes" if sa == sb else "no") if sa and sb else "n.s.")
        walls = [recs[PAIRS[pair][1]]["wall_seconds"] for pair in pairs]
        row.append(" / ".join(f"{w:.0f}" for w in walls) if all(map(math.isfinite, walls))
                   else "-")
        rows.append(row)
    lines.append(xc.markdown_table(["h", "s", "f", *sweeps,
                                    *(f"same sign ({pair})" for pair in pairs),
                                    f"hard wall s ({' / '.join(pairs)})"], rows))
    lines += ["", "## Agreement of the signs (both flows significant at 2 s.e.)", ""]
    lines.append(xc.markdown_table(RATE_HEADER, rate_rows(res)))
    lines += ["", "## Signs per engine, and the magnitudes: z = (hard - soft) / combined s.e.",
              ""]
    lines.append(xc.markdown_table(Z_HEADER, z_rows(res)))
    failed = [(key, n, recs[n]["error"]) for key, recs in sorted(res["points"].items())
              for n in sweeps if recs[n]["error"]]
    lines += ["", "## Failed or stopped points", ""]
    lines += [f"- h = {k[0]}, s = {k[1]}, f = {k[2]:g}, {n}: {msg.strip()[:300]}"
              for k, n, msg in failed] or ["none"]
    return "\n".join(lines) + "\n"


def figure(res: dict, p: dict, threshold: float, path: str) -> None:
    layers = sorted({k[0] for k in res["points"]})
    teeth = sorted({k[1] for k in res["points"]})
    freqs = sorted({k[2] for k in res["points"]})
    sweeps = sweep_names(res["pairs"])
    fig = plots.new_figure(figsize=(2.6 * len(sweeps), 0.5 + 0.45 * len(freqs) * len(layers)
                                    + 0.6 * len(layers)), layout="constrained")
    style = {1: ("^", "C3"), -1: ("v", "C0"), 0: ("o", "0.6")}
    for i, h in enumerate(layers):
        for j, name in enumerate(sweeps):
            ax = fig.add_subplot(len(layers), len(sweeps), i * len(sweeps) + j + 1)
            for key, recs in res["points"].items():
                if key[0] != h:
                    continue
                rec = recs[name]
                x, y = teeth.index(key[1]), freqs.index(key[2])
                s = sign(rec)
                if s is None:
                    ax.plot(x, y, "kx", ms=8)
                    continue
                marker, colour = style[s]
                fluid = rec["fluidization"] >= threshold
                ax.plot(x, y, marker, ms=9, color=colour,
                        markerfacecolor=colour if fluid else "none")
            ax.set_xticks(range(len(teeth)), [str(t) for t in teeth])
            ax.set_yticks(range(len(freqs)), [f"{f:g}" for f in freqs])
            ax.set_xlim(-0.5, len(teeth) - 0.5)
            ax.set_ylim(-0.5, len(freqs) - 0.5)
            ax.set_title(f"{name}, h = {h}", fontsize=9)
            if i == len(layers) - 1:
                ax.set_xlabel("teeth s")
            if j == 0:
                ax.set_ylabel("f")
    fig.suptitle(f"sign of the flow at 2 s.e. (▲ +, ▼ −, ● n.s., × failed; filled: "
                 f"fluidization ≥ {threshold:g})", fontsize=9)
    plots.save_figure(fig, path, dpi=90)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    xc.add_run_options(ap, PRESETS, "validation-runs/thin-layers")
    ap.add_argument("--layers", type=int, nargs="+")
    ap.add_argument("--teeth", type=int, nargs="+")
    ap.add_argument("--frequencies", type=float, nargs="+")
    ap.add_argument("--cycles", type=int)
    ap.add_argument("--stiff-lambda", type=float, dest="stiff_lambda")
    ap.add_argument("--fluidized", type=float, default=0.1,
                    help="fluidization threshold of the split (default 0.1)")
    ap.add_argument("--pairs", nargs="+", choices=list(PAIRS), default=list(PAIRS),
                    help="which soft/hard pairs to run and report (default both)")
    xc.add_hard_cost_cap(ap)
    args = ap.parse_args(argv)
    p = dict(PRESETS[args.preset])
    for k in ("layers", "teeth", "frequencies", "cycles", "stiff_lambda"):
        if getattr(args, k) is not None:
            p[k] = getattr(args, k)
    os.makedirs(args.output, exist_ok=True)
    specs = sweeps_for(p, args.columns, args.hard_max_event_rate)
    wanted = sweep_names(args.pairs)
    with xc.dask_client(args.workers, args.scheduler) as client:
        datasets = {name: sawflow.sweep(specs[name], os.path.join(args.output, name),
                                        client=client, progress=args.progress)
                    for name in RUN_ORDER if name in wanted}
    res = analyse(datasets, args.fluidized, args.pairs)
    text = report(res, p, args.fluidized)
    xc.write_report(text, args.output, "thin_layers")
    grid = (f"h = {p['layers']}, s = {p['teeth']}, f = {p['frequencies']}; {p['cycles']} cycles; "
            f"fluidized: both engines' T >= {args.fluidized:g}")
    xc.write_summary(args.output, "thin_layers", "Flow directions of thin layers", argv,
                     args.preset,
                     [{"caption": "Sign agreement, soft against hard (matched model), where both "
                                  f"flows are significant at 2 s.e. ({grid})",
                       "header": RATE_HEADER, "rows": rate_rows(res)},
                      {"caption": "Magnitudes: z = (hard - soft) / combined s.e.",
                       "header": Z_HEADER[:5], "rows": [r[:5] for r in z_rows(res)]}])
    figure(res, p, args.fluidized, os.path.join(args.output, "thin_layers.png"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
