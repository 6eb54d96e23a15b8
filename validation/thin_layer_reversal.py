"""The earlier thin-layer work against both engines (issue 8): the reversal of the flow with
layer thickness and the onset of flow with frequency.

    python validation/thin_layer_reversal.py --preset quick -o runs/reversal --workers 2

The sawtooth simulations before the paper used step potentials (event-driven hard disks) and
thin layers: Derényi, Tegzes & Vicsek, Chaos 8, 657 (1998) and Farkas, Tegzes, Vukics &
Vicsek, PRE 60, 7022 (1999), the paper's refs. [2, 3]. What they report, and what this script
measures (the statements as their abstracts and the issue give them):

* E1, "under certain conditions, increasing the layer thickness leads to a reversal of the
  current": for each (f, s) of the preset, the flow against h (``thickness_*`` sweeps);
* E2, "the onset of transport as a function of frequency can occur either gradually or
  suddenly": for each (h, s), the flow against f (``onset_*`` sweeps).

The paper's sawtooth has the opposite asymmetry to theirs (its gentle slope on the left, and
its Fig. 2-4 signs "reversed because of the opposite sawtooth asymmetry"), so a flow sign here
is minus theirs; neither statement depends on the sign, only on its change.

Each sweep runs twice (``sawflow.sweep`` on Dask, one LocalCluster of ``--workers``
single-threaded workers; run files in ``OUT/<sweep>/points``, finished points reused): with the
hard engine under the matched model (hard.restitution = "soft", hard.tangential = "soft": the
outcome of the exact binary collision of the paper's WCA contact, tabulated), the model class
of the earlier work, and with the soft engine at the paper's parameters beside it.

Definitions (fixed before any run; nothing is tuned):

* a flow's sign is +1 / -1 when |flow| > 2 s.e., else 0 (not significant);
* the flow *reverses with thickness* in a series when a significant sign at some h is followed,
  at a larger h, by the opposite significant sign; the reversal thickness is the first such h;
* the *onset frequency* of a series is the lowest f from which every point (to the highest f)
  has the same significant sign; the onset is *sudden* when the flow at the onset frequency
  already reaches at least half of the largest |flow| of the series, else *gradual*. This is
  resolved only to the grid's frequency step, which the table states.

The hard engine is slow on a bed that rests on the base (Gamma = A (2 pi f)^2 / g < 1, f < 0.356
here; 2 s per cycle at f = 0.4, h = 2, against 0.2 at f = 0.5): the presets start the onset
series at f = 0.35 with hard.max_event_rate capped (``--hard-max-event-rate``, the option
thin_layers.py has), which stops a resting bed's point as an event storm; such a point is
listed as stopped and counts as unknown, never as zero flow.

Writes ``OUT/thin_layer_reversal.md`` (every point, the reversal and onset per series and
engine, the verdict on E1 and E2, stopped points) and ``OUT/thin_layer_reversal.png``, and
prints the Markdown.
"""

import argparse
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import numpy as np  # noqa: E402

import sawflow  # noqa: E402
from sawflow import plots  # noqa: E402
from sawflow.figures import FLOW_LABEL  # noqa: E402
import xval_common as xc  # noqa: E402

_ONSET_F = [0.35, 0.4, 0.425, 0.45, 0.475, 0.5, 0.55, 0.6, 0.7]
PRESETS = {
    # about 25 min of two workers on the project's shared 2-core machine
    "quick": dict(thickness=dict(layers=[1, 2, 3, 4, 5, 6], teeth=[10, 20, 40],
                                 frequencies=[0.5, 0.6]),
                  onset=dict(layers=[1, 3], teeth=[20], frequencies=_ONSET_F),
                  cycles=100, equilibration=10, hard_max_event_rate=2e4),
    "full": dict(thickness=dict(layers=[1, 2, 3, 4, 5, 6, 7, 8], teeth=[5, 10, 20, 30, 40, 60],
                                frequencies=[0.4, 0.5, 0.6, 0.7]),
                 onset=dict(layers=[1, 2, 3, 4], teeth=[10, 20, 40],
                            frequencies=[0.3, 0.325] + _ONSET_F + [0.65]),
                 cycles=1000, equilibration=100, hard_max_event_rate=2e4),
    # for the tests: measures nothing
    "tiny": dict(thickness=dict(layers=[1, 2], teeth=[10], frequencies=[0.7]),
                 onset=dict(layers=[1], teeth=[10], frequencies=[0.6, 0.7]),
                 cycles=6, equilibration=0, hard_max_event_rate=None),
}
STUDIES = ("thickness", "onset")
ENGINES = ("hard", "soft")
KEYS = ("grains.layers", "base.teeth", "drive.frequency")
GRAVITY_AMPLITUDE = (5.0, 1.0)   # g and the drive amplitude of the paper's scene, for Gamma


def gamma(f: float) -> float:
    g, a = GRAVITY_AMPLITUDE
    return a * (2.0 * math.pi * f) ** 2 / g


def sweeps_for(p: dict, columns: int | None = None,
               hard_max_event_rate: float | None = None) -> dict[tuple[str, str], sawflow.Sweep]:
    scene = xc.protocol_scene(p, columns)
    matched = {"hard.restitution": "soft", "hard.tangential": "soft"}
    if hard_max_event_rate is not None:
        matched["hard.max_event_rate"] = hard_max_event_rate
    out = {}
    for study in STUDIES:
        g = p[study]
        axes = {"grains.layers": g["layers"], "base.teeth": g["teeth"],
                "drive.frequency": g["frequencies"]}
        out[(study, "hard")] = sawflow.Sweep(scene.replace(**matched), axes=axes, engine="hard")
        out[(study, "soft")] = sawflow.Sweep(scene, axes=axes, engine="soft")
    return out


def series(datasets: dict, study: str, along: str) -> dict:
    """{fixed key (the two KEYS other than ``along``): {engine: [records sorted by along]}}."""
    fixed = [k for k in KEYS if k != along]
    out: dict[tuple, dict] = {}
    for engine in ENGINES:
        for rec in xc.records(datasets[(study, engine)]):
            out.setdefault(tuple(rec[k] for k in fixed), {e: [] for e in ENGINES})[engine].append(rec)
    for sers in out.values():
        for recs in sers.values():
            recs.sort(key=lambda r: r[along])
    return out


def reversal(recs: list[dict], along: str) -> dict:
    """The first significant sign and the first later point of the opposite significant sign."""
    signs = [xc.significant_sign(r) for r in recs]
    first = next(((r[along], s) for r, s in zip(recs, signs) if s), None)
    if first is None:
        return {"signs": signs, "first": None, "at": None}
    at = next((r[along] for r, s in zip(recs, signs) if s == -first[1] and r[along] > first[0]),
              None)
    return {"signs": signs, "first": first, "at": at}


def onset(recs: list[dict], along: str = "drive.frequency") -> dict:
    """Onset frequency (the lowest f from which every point has the same significant sign),
    the frequency below it, and the flow there as a fraction of the series' largest |flow|."""
    signs = [xc.significant_sign(r) for r in recs]
    i = len(recs)
    while i > 0 and signs[i - 1] and signs[i - 1] == signs[-1]:
        i -= 1
    if i == len(recs):
        return {"signs": signs, "f_on": None}
    flows = [abs(r["flow"]) for r in recs[i:]]
    frac = flows[0] / max(flows)
    below = recs[i - 1] if i > 0 else None
    return {"signs": signs, "f_on": recs[i][along], "sign": signs[i],
            "below": below[along] if below else None,
            "below_state": ("stopped" if below and signs[i - 1] is None else
                            "not significant" if below and signs[i - 1] == 0 else
                            "opposite sign" if below else "none measured below"),
            "fraction": frac, "kind": "sudden" if frac >= 0.5 else "gradual",
            "fluidization": recs[i]["fluidization"],
            "fluidization_below": below["fluidization"] if below else math.nan}


def analyse(datasets: dict) -> dict:
    thick = series(datasets, "thickness", "grains.layers")
    ons = series(datasets, "onset", "drive.frequency")
    return {"thickness": {k: {e: dict(reversal(v[e], "grains.layers"), recs=v[e]) for e in ENGINES}
                          for k, v in thick.items()},
            "onset": {k: {e: dict(onset(v[e]), recs=v[e]) for e in ENGINES}
                      for k, v in ons.items()}}


def _cell(rec: dict) -> str:
    if not math.isfinite(rec["flow"]):
        return "stopped" if rec["error"] else "failed"
    mark = {1: "+", -1: "−", 0: "0"}[xc.significant_sign(rec)]
    return f"{rec['flow']:+.3f} ± {rec['flow_err']:.3f} ({mark}; T {rec['fluidization']:.2f})"


def _z(a: dict, b: dict) -> str:
    if not math.isfinite(a["flow"] + b["flow"]):
        return "-"
    return f"{(a['flow'] - b['flow']) / math.hypot(a['flow_err'], b['flow_err']):+.1f}"


def _signs(signs: list) -> str:
    return " ".join({1: "+", -1: "−", 0: "0", None: "x"}[s] for s in signs)


def _reversal_text(r: dict) -> str:
    if r["first"] is None:
        return "no significant flow"
    h0, s0 = r["first"]
    word = "+" if s0 > 0 else "−"
    if r["at"] is None:
        return f"{word} from h = {h0}, no reversal"
    return f"{word} from h = {h0}, reverses at h = {r['at']}"


def _onset_text(o: dict, step: float) -> str:
    if o["f_on"] is None:
        return "no onset (the highest f is not significant)"
    word = "+" if o["sign"] > 0 else "−"
    below = (f"; below it (f = {o['below']:g}) {o['below_state']}, T {o['fluidization_below']:.2f}"
             if o["below"] is not None else "; significant over the whole series")
    return (f"{word} from f = {o['f_on']:g} (Gamma {gamma(o['f_on']):.2f}, T "
            f"{o['fluidization']:.2f}){below}; |flow| there {o['fraction']:.0%} of the series' "
            f"largest: {o['kind']} at a step of {step:g}")


def verdicts(res: dict, p: dict) -> list[tuple[str, str, str]]:
    """(statement, engine, what was measured) for E1 and E2 in each engine."""
    out = []
    nt = len(res["thickness"])
    layers = p["thickness"]["layers"]
    for e in ENGINES:
        at = [(k, sers[e]["at"]) for k, sers in sorted(res["thickness"].items())
              if sers[e]["at"] is not None]
        where = ", ".join(f"f = {k[1]:g}, s = {k[0]} at h = {h}" for k, h in at)
        out.append(("E1", e, f"the flow reverses with thickness in {len(at)} of {nt} (f, s) "
                    f"series over h = {min(layers)}…{max(layers)}"
                    + (f" ({where}): agrees with the earlier work's statement ('under certain "
                       "conditions')" if at else ": no reversal found, disagrees with it on "
                       "this grid")))
    for e in ENGINES:
        k = [o[e]["kind"] for o in res["onset"].values()
             if o[e]["f_on"] is not None and o[e]["below"] is not None]
        out.append(("E2", e, f"onsets resolved in {len(k)} of {len(res['onset'])} series: "
                    f"{k.count('sudden')} sudden, {k.count('gradual')} gradual: "
                    + ("both kinds, as the earlier work reports" if "sudden" in k and
                       "gradual" in k else
                       f"only {k[0]} onsets on this grid (the earlier work reports both kinds)"
                       if k else "no onset resolved")))
    return out


def report(res: dict, p: dict) -> str:
    lines = ["# The earlier thin-layer work: reversal with thickness and onset with frequency",
             "",
             f"{p['cycles']} measured cycles after {p['equilibration']}; s.e. from "
             f"{min(10, p['cycles'])} blocks. hard: the event-driven engine with the matched model "
             "(hard.restitution = \"soft\", hard.tangential = \"soft\" of the paper's WCA "
             "contact, gamma = 5, mu = 0.5), the model class of the earlier work; soft: the paper's "
             "parameters. Each cell: flow ± s.e. (sign at 2 s.e.: +, −, or 0; T = fluidization, "
             "the granular temperature at the lowest point over m g d); z = (hard - soft) / "
             "combined s.e. Signs are this paper's: the earlier work's sawtooth is the mirror "
             "image, so its signs are the opposite; the statements tested depend only on a "
             "change of sign."
             + (f" hard.max_event_rate = {p['hard_max_event_rate']:g} caps the hard points' cost."
                if p.get("hard_max_event_rate") else ""), "",
             "## E1: flow against layer thickness h", ""]
    rows = []
    for key in sorted(res["thickness"]):
        s, f = key
        sers = res["thickness"][key]
        for a, b in zip(sers["hard"]["recs"], sers["soft"]["recs"]):
            rows.append([f"{f:g}", s, a["grains.layers"], _cell(a), _cell(b), _z(a, b)])
    lines.append(xc.markdown_table(["f", "s", "h", "hard", "soft", "z"], rows))
    lines += ["", "Reversal with thickness per series (signs in order of h):", ""]
    rrows = []
    for key in sorted(res["thickness"]):
        s, f = key
        sers = res["thickness"][key]
        row = [f"{f:g}", s]
        for e in ENGINES:
            row += [_signs(sers[e]["signs"]), _reversal_text(sers[e])]
        same = sers["hard"]["at"] == sers["soft"]["at"] and \
            (sers["hard"]["first"] or (0, 0))[1] == (sers["soft"]["first"] or (0, 0))[1]
        row.append("yes" if same else "no")
        rrows.append(row)
    lines.append(xc.markdown_table(["f", "s", "hard signs", "hard", "soft signs", "soft",
                                    "same reversal"], rrows))

    lines += ["", "## E2: flow against frequency f", ""]
    rows = []
    for key in sorted(res["onset"]):
        h, s = key
        sers = res["onset"][key]
        for a, b in zip(sers["hard"]["recs"], sers["soft"]["recs"]):
            f = a["drive.frequency"]
            rows.append([h, s, f"{f:g}", f"{gamma(f):.2f}", _cell(a), _cell(b), _z(a, b),
                         f"{a['wall_seconds']:.0f}" if math.isfinite(a["wall_seconds"]) else "-"])
    lines.append(xc.markdown_table(["h", "s", "f", "Gamma", "hard", "soft", "z", "hard wall s"],
                                   rows))
    lines += ["", "Onset per series:", ""]
    orows = []
    for key in sorted(res["onset"]):
        h, s = key
        sers = res["onset"][key]
        fs = [r["drive.frequency"] for r in sers["hard"]["recs"]]
        row = [h, s]
        for e in ENGINES:
            o = sers[e]
            step = (min(np.diff(fs[fs.index(o["f_on"]) - 1:fs.index(o["f_on"]) + 1]))
                    if o["f_on"] is not None and fs.index(o["f_on"]) > 0 else math.nan)
            row += [_signs(o["signs"]), _onset_text(o, step)]
        orows.append(row)
    lines.append(xc.markdown_table(["h", "s", "hard signs", "hard onset", "soft signs",
                                    "soft onset"], orows))

    lines += ["", "## Verdicts, as measured", ""]
    lines += [f"- {st} ({e}): {text}" for st, e, text in verdicts(res, p)]
    stopped = [(study, key, e, r) for study in STUDIES for key, sers in sorted(res[study].items())
               for e in ENGINES for r in sers[e]["recs"] if r["error"]]
    lines += ["", "## Stopped or failed points", ""]
    lines += [f"- {study}, {e}: h = {r['grains.layers']}, s = {r['base.teeth']}, "
              f"f = {r['drive.frequency']:g}: {r['error'].strip()[:240]}"
              for study, key, e, r in stopped] or ["none"]
    return "\n".join(lines) + "\n"


def figure(res: dict, path: str) -> None:
    tk, ok = sorted(res["thickness"]), sorted(res["onset"])
    ncols = max(len(tk), len(ok))
    fig = plots.new_figure(figsize=(3.0 * ncols, 5.6), layout="constrained")
    for row, (study, keys, along, title) in enumerate(
            (("thickness", tk, "grains.layers", lambda k: f"f = {k[1]:g}, s = {k[0]}"),
             ("onset", ok, "drive.frequency", lambda k: f"h = {k[0]}, s = {k[1]}"))):
        for j, key in enumerate(keys):
            ax = fig.add_subplot(2, ncols, row * ncols + j + 1)
            for n, e in enumerate(ENGINES):
                recs = [r for r in res[study][key][e]["recs"] if math.isfinite(r["flow"])]
                ax.errorbar([r[along] for r in recs], [r["flow"] for r in recs],
                            yerr=[r["flow_err"] for r in recs], fmt="s-" if e == "hard" else "o--",
                            color=f"C{n}", capsize=2, ms=4, label=e)
                stopped = [r[along] for r in res[study][key][e]["recs"]
                           if not math.isfinite(r["flow"])]
                if stopped:
                    ax.plot(stopped, [0.0] * len(stopped), "x", color=f"C{n}", ms=7)
            ax.axhline(0.0, color="0.5", lw=0.6)
            ax.set_title(title(key), fontsize=8)
            ax.set_xlabel("h" if study == "thickness" else "f", fontsize=8)
            if j == 0:
                ax.set_ylabel(FLOW_LABEL, fontsize=8)
                if row == 0:
                    ax.legend(fontsize=7)
    fig.suptitle("flow against thickness (top) and frequency (bottom); × stopped points",
                 fontsize=9)
    plots.save_figure(fig, path, dpi=80)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    xc.add_run_options(ap, PRESETS, "validation-runs/thin-layer-reversal")
    ap.add_argument("--cycles", type=int)
    xc.add_hard_cost_cap(ap)
    args = ap.parse_args(argv)
    p = dict(PRESETS[args.preset])
    if args.cycles is not None:
        p["cycles"] = args.cycles
    if args.hard_max_event_rate is not None:
        p["hard_max_event_rate"] = args.hard_max_event_rate
    os.makedirs(args.output, exist_ok=True)
    specs = sweeps_for(p, args.columns, p["hard_max_event_rate"])
    with xc.dask_client(args.workers, args.scheduler) as client:
        datasets = {k: sawflow.sweep(spec, os.path.join(args.output, f"{k[0]}_{k[1]}"),
                                     client=client, progress=args.progress)
                    for k, spec in specs.items()}
    res = analyse(datasets)
    text = report(res, p)
    xc.write_report(text, args.output, "thin_layer_reversal")
    xc.write_summary(args.output, "thin_layer_reversal",
                     "The earlier thin-layer work: reversal with thickness, onset with frequency",
                     argv, args.preset,
                     [{"caption": "E1: 'increasing the layer thickness leads to a reversal of the "
                                  "current'; E2: 'the onset of transport as a function of frequency "
                                  "can occur either gradually or suddenly' (Derényi, Tegzes & "
                                  "Vicsek 1998; Farkas et al. 1999); hard: matched model, soft: "
                                  f"paper's parameters; {p['cycles']} cycles",
                       "header": ["statement", "engine", "measured"],
                       "rows": [list(v) for v in verdicts(res, p)]}])
    figure(res, os.path.join(args.output, "thin_layer_reversal.png"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
