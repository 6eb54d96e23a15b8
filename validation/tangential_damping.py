"""Removing the tangential damping, on a figure's grid (issue 8).

    python validation/tangential_damping.py --preset quick --figure fig2 -o runs/tangential \
        --workers 2 [--engines soft hard] [--reuse-figure DIR]

The paper (after Fig. 4): "A particularly drastic change is to set the tangential damping to
zero, thereby removing the rotational component of the dynamics. Once again the quantitative
details change, but the overall behavior is not strongly affected; the main effect of rotation
and the associated damping is to increase energy dissipation." This script measures both
halves of that sentence over the grid of one of the paper's flow maps (``sawflow figure``'s
sweep of that figure and preset: fig2 is h = 4 over f and s, fig3 h = 10, fig4 f = 0.5 over h
and s), for each engine of ``--engines``:

* ``ENGINE_gs5``: the figure's sweep as it stands (the paper's gamma_s = 5; for the hard engine
  the matched model, hard.restitution = hard.tangential = "soft", the exact binary collision of
  the same contact law, tabulated);
* ``ENGINE_gs0``: the same with contact.gamma_s = 0 (no tangential force: the grains' spins
  never change; in the hard engine the tabulated tangential outcome is then no impulse).

``--reuse-figure DIR`` takes the soft gamma_s = 5 sweep from ``DIR/<figure>`` (what
``sawflow figure NAME -d DIR --preset P`` ran: the same sweep, so its finished points are used
as they are) instead of running it again under ``OUT``.

Per point: the flow's sign at 2 standard errors (+, -, or 0 when not significant) at both
gamma_s, and the dissipation per grain and cycle D with the standard error of its 10 block
means (from the run files). Per engine:

* **sign pattern**: among points where both flows are significant, the share with the same
  sign; how many points are significant at one gamma_s only; the correlation of the two flows
  over all points and the RMS of their difference against the RMS flow. The verdict "not
  strongly affected" is read as: at least 80 % of the points significant at both keep their
  sign (the threshold is fixed here, before any run, and printed with the result);
* **dissipation**: D(gamma_s = 5) / D(gamma_s = 0) per point (median [min, max]) and the
  number of points where D(5) - D(0) exceeds 2 combined s.e. in either direction. The paper's
  "increase" holds where D(5) > D(0) at most points.

Writes ``OUT/tangential_damping.md`` (every point and the two tables), ``OUT/
tangential_damping.json`` (the tables, for ``sawflow report``) and ``OUT/tangential_damping.png``
(sign maps at both gamma_s and the map of the D ratio, one row per engine), and prints the
Markdown. Nothing is tuned.
"""

import argparse
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import numpy as np  # noqa: E402

import sawflow  # noqa: E402
from sawflow import figures, plots  # noqa: E402
import xval_common as xc  # noqa: E402

ENGINES = ("soft", "hard")
GAMMA_S = (5.0, 0.0)          # the paper's value, and none
KEEPS_SIGN = 0.8              # "not strongly affected": this share of significant signs kept
MAPS = ("fig2", "fig3", "fig4")
PRESETS = {p: p for p in figures.PRESETS}   # the figure presets: paper, quick, tiny
sign = xc.significant_sign


def sweeps_for(figure: str, preset: str, engines) -> dict[tuple[str, float], sawflow.Sweep]:
    """The sweeps (engine, gamma_s) over the figure's grid: the figure's own sweep at the
    paper's gamma_s, and its twin at gamma_s = 0."""
    fig_sweep = figures.figure_sweep(figure, preset)
    if fig_sweep.scene.contact.gamma_s != GAMMA_S[0]:
        raise ValueError(f"{figure}'s scene has contact.gamma_s = "
                         f"{fig_sweep.scene.contact.gamma_s}, expected the paper's {GAMMA_S[0]}")
    out = {}
    for engine in engines:
        scene = fig_sweep.scene
        if engine == "hard":
            scene = scene.replace(**{"hard.restitution": "soft", "hard.tangential": "soft"})
        for gs in GAMMA_S:
            out[(engine, gs)] = sawflow.Sweep(scene.replace(**{"contact.gamma_s": gs}),
                                              axes={k: list(v) for k, v in fig_sweep.axes.items()},
                                              engine=engine)
    return out


def sweep_directory(output: str, engine: str, gamma_s: float, figure: str,
                    reuse_figure: str | None) -> str:
    if reuse_figure and engine == "soft" and gamma_s == GAMMA_S[0]:
        return figures.figure_directory(reuse_figure, figure)
    return os.path.join(output, f"{engine}_gs{gamma_s:g}")


def point_records(ds, directory: str) -> dict[tuple, dict]:
    """Per grid point (the axis values, in the sweep's axis order): the record of
    xval_common.records with D's block standard error ``D_err`` added."""
    keys = list(ds["flow"].dims)
    out = {}
    for rec, run_file in zip(xc.records(ds), np.asarray(ds["run_file"].values).ravel()):
        rec["D_err"] = math.nan
        if str(run_file) and math.isfinite(rec["dissipated"]):
            r = sawflow.load(os.path.join(directory, str(run_file)))
            rec["D_err"] = xc.block_error(np.asarray(r.energy["dissipated"]) / len(r.diameters),
                                        r.scene.measure.blocks)
        out[tuple(rec[k] for k in keys)] = rec
    return out


def compare(with_damping: dict, without: dict) -> dict:
    """The sign and dissipation comparison of one engine's two sweeps (points by key)."""
    c = {"points": 0, "failed": 0, "both significant": 0, "same sign": 0, "one significant": 0,
         "neither": 0, "D up": 0, "D down": 0, "D within": 0, "ratios": [], "pairs": []}
    for key, a in with_damping.items():
        b = without[key]
        sa, sb = sign(a), sign(b)
        if sa is None or sb is None:
            c["failed"] += 1
            continue
        c["points"] += 1
        c["pairs"].append((a["flow"], b["flow"]))
        if sa and sb:
            c["both significant"] += 1
            c["same sign"] += sa == sb
        elif sa or sb:
            c["one significant"] += 1
        else:
            c["neither"] += 1
        if b["dissipated"] > 0:
            c["ratios"].append(a["dissipated"] / b["dissipated"])
        diff, err = a["dissipated"] - b["dissipated"], math.hypot(a["D_err"], b["D_err"])
        if not math.isfinite(err):
            err = 0.0
        c["D up" if diff > 2 * err else "D down" if diff < -2 * err else "D within"] += 1
    flows = np.array(c["pairs"], dtype=float).reshape(-1, 2)
    c["correlation"] = (float(np.corrcoef(flows[:, 0], flows[:, 1])[0, 1])
                        if len(flows) > 2 and flows.std(axis=0).min() > 0 else math.nan)
    c["rms flow"] = float(np.sqrt(np.mean(flows[:, 0] ** 2))) if len(flows) else math.nan
    c["rms difference"] = (float(np.sqrt(np.mean((flows[:, 0] - flows[:, 1]) ** 2)))
                           if len(flows) else math.nan)
    n = c["both significant"]
    c["keeps sign"] = c["same sign"] / n if n else math.nan
    c["verdict"] = ("not measurable (no point significant at both)" if not n else
                    "not strongly affected" if c["keeps sign"] >= KEEPS_SIGN else
                    "strongly affected")
    return c


SIGN_HEADER = ["engine", "points (failed)", "both significant", "same sign", "share kept",
               "one significant", "neither", "corr(flow5, flow0)", "RMS flow5 / RMS diff",
               f"verdict (>= {KEEPS_SIGN:.0%} kept)"]
DISSIPATION_HEADER = ["engine", "D5 / D0 median [min, max]", "D5 > D0 (2 s.e.)",
                      "D5 < D0 (2 s.e.)", "within 2 s.e.", "verdict"]


def sign_rows(res: dict) -> list[list[str]]:
    rows = []
    for engine, c in res["compare"].items():
        rows.append([engine, f"{c['points']} ({c['failed']})", c["both significant"],
                     c["same sign"], f"{c['keeps sign']:.0%}" if c["both significant"] else "-",
                     c["one significant"], c["neither"], f"{c['correlation']:+.2f}",
                     f"{c['rms flow']:.4f} / {c['rms difference']:.4f}", c["verdict"]])
    return rows


def dissipation_rows(res: dict) -> list[list[str]]:
    rows = []
    for engine, c in res["compare"].items():
        r = np.array(c["ratios"])
        span = (f"{np.median(r):.3f} [{r.min():.3f}, {r.max():.3f}]" if len(r) else "-")
        n = c["D up"] + c["D down"] + c["D within"]
        verdict = ("no point" if not n else
                   "damping increases dissipation" if c["D up"] > n / 2 else
                   "damping decreases dissipation" if c["D down"] > n / 2 else "no majority")
        rows.append([engine, span, c["D up"], c["D down"], c["D within"], verdict])
    return rows


def _cell(rec: dict) -> str:
    if not math.isfinite(rec["flow"]):
        return "failed"
    s = sign(rec)
    return f"{xc.pm(rec['flow'], rec['flow_err'], 4)} ({'+' if s > 0 else '−' if s < 0 else '0'})"


def report(res: dict, figure: str, preset: str) -> str:
    d = figures.FIGURES[figure]
    keys = list(d.axes(preset))
    lines = [f"# Removing the tangential damping: {figure}'s grid ({preset} preset)", "",
             f"The grid of {figure} ({d.subject}; fixed: "
             + ", ".join(f"{k} = {v}" for k, v in d.fixed.items())
             + f"), the figure's protocol ({figures.protocol_text(res['any'], None)}). "
             "gamma_s = 5 is the paper's model, gamma_s = 0 the same without tangential force; "
             "hard: the matched model. Flow ± s.e. (sign at 2 s.e.); D: energy dissipated per "
             "grain and cycle ± s.e. of the block means.", ""]
    header = [*keys]
    for engine in res["compare"]:
        header += [f"{engine} flow (gamma_s = 5)", f"{engine} flow (gamma_s = 0)",
                   f"{engine} D5 / D0"]
    rows = []
    for key in sorted(next(iter(res["points"].values()))):
        row = [f"{v:g}" for v in key]
        for engine in res["compare"]:
            a, b = res["points"][(engine, GAMMA_S[0])][key], res["points"][(engine, GAMMA_S[1])][key]
            row += [_cell(a), _cell(b),
                    f"{a['dissipated'] / b['dissipated']:.3f}"
                    if math.isfinite(a["dissipated"] + b["dissipated"]) and b["dissipated"] > 0
                    else "-"]
        rows.append(row)
    lines.append(xc.markdown_table(header, rows))
    lines += ["", "## The sign pattern", "", xc.markdown_table(SIGN_HEADER, sign_rows(res)),
              "", "## The dissipation", "",
              xc.markdown_table(DISSIPATION_HEADER, dissipation_rows(res)), ""]
    return "\n".join(lines)


def draw(res: dict, figure: str, preset: str, path: str) -> None:
    d = figures.FIGURES[figure]
    xkey, ykey = list(d.axes(preset))
    engines = list(res["compare"])
    fig = plots.new_figure(figsize=(11.0, 3.2 * len(engines)), layout="constrained")
    style = {1: ("^", "C3"), -1: ("v", "C0"), 0: ("o", "0.6")}
    for i, engine in enumerate(engines):
        pts = {gs: res["points"][(engine, gs)] for gs in GAMMA_S}
        xs = sorted({k[0] for k in pts[GAMMA_S[0]]})
        ys = sorted({k[1] for k in pts[GAMMA_S[0]]})
        for j, gs in enumerate(GAMMA_S):
            ax = fig.add_subplot(len(engines), 3, 3 * i + j + 1)
            for (x, y), rec in pts[gs].items():
                s = sign(rec)
                if s is None:
                    ax.plot(x, y, "kx", ms=7)
                else:
                    ax.plot(x, y, style[s][0], color=style[s][1], ms=7)
            ax.set_title(f"{engine}, gamma_s = {gs:g}: sign of the flow", fontsize=9)
            ax.set_xlabel(figures.axis_label(xkey), fontsize=8)
            ax.set_ylabel(figures.axis_label(ykey), fontsize=8)
        ax = fig.add_subplot(len(engines), 3, 3 * i + 3)
        ratio = np.full((len(ys), len(xs)), np.nan)
        for (x, y), a in pts[GAMMA_S[0]].items():
            b = pts[GAMMA_S[1]][(x, y)]
            if math.isfinite(a["dissipated"] + b["dissipated"]) and b["dissipated"] > 0:
                ratio[ys.index(y), xs.index(x)] = a["dissipated"] / b["dissipated"]
        im = ax.pcolormesh(_edges(xs), _edges(ys), ratio, cmap="viridis", shading="flat")
        fig.colorbar(im, ax=ax, fraction=0.05)
        ax.set_title(f"{engine}: D(gamma_s = 5) / D(gamma_s = 0)", fontsize=9)
        ax.set_xlabel(figures.axis_label(xkey), fontsize=8)
        ax.set_ylabel(figures.axis_label(ykey), fontsize=8)
    fig.suptitle(f"{figure} grid, {preset} preset: ▲ +, ▼ −, ● not significant (2 s.e.), "
                 "× failed", fontsize=9)
    plots.save_figure(fig, path, dpi=90)


def _edges(values) -> np.ndarray:
    """Cell edges around sorted centres (half a spacing beyond the ends)."""
    v = np.asarray(values, dtype=float)
    if len(v) == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = (v[1:] + v[:-1]) / 2
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    xc.add_run_options(ap, PRESETS, "validation-runs/tangential-damping")
    ap.add_argument("--figure", choices=MAPS, default="fig2",
                    help="whose grid and protocol (default fig2: h = 4 over f and s)")
    ap.add_argument("--engines", nargs="+", choices=ENGINES, default=list(ENGINES))
    ap.add_argument("--reuse-figure", metavar="DIR", default=None,
                    help="take the soft gamma_s = 5 sweep from DIR/<figure> (sawflow figure's)")
    args = ap.parse_args(argv)
    if args.columns is not None:
        ap.error("--columns: the grid is the figure's (its preset fixes the width)")
    os.makedirs(args.output, exist_ok=True)
    specs = sweeps_for(args.figure, args.preset, args.engines)
    dirs = {k: sweep_directory(args.output, *k, args.figure, args.reuse_figure) for k in specs}
    with xc.dask_client(args.workers, args.scheduler) as client:
        datasets = {k: sawflow.sweep(spec, dirs[k], client=client, progress=args.progress)
                    for k, spec in specs.items()}
    res = {"points": {k: point_records(ds, dirs[k]) for k, ds in datasets.items()},
           "any": next(iter(datasets.values()))}
    res["compare"] = {e: compare(res["points"][(e, GAMMA_S[0])], res["points"][(e, GAMMA_S[1])])
                      for e in args.engines}
    xc.write_report(report(res, args.figure, args.preset), args.output, "tangential_damping")
    xc.write_summary(args.output, "tangential_damping",
                     f"Removing the tangential damping ({args.figure}'s grid, {args.preset} "
                     f"preset, {' and '.join(args.engines)})", argv, args.preset,
                     [{"caption": f"The sign pattern at gamma_s = 5 and 0 ({args.figure}'s grid, "
                                  "signs at 2 s.e.)", "header": SIGN_HEADER,
                       "rows": sign_rows(res)},
                      {"caption": "Dissipation per grain and cycle, gamma_s = 5 against 0",
                       "header": DISSIPATION_HEADER, "rows": dissipation_rows(res)}])
    draw(res, args.figure, args.preset, os.path.join(args.output, "tangential_damping.png"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
