#!/usr/bin/env python3
"""The soft engine's spatial order (soft/soft_engine.cpp, `order`) leaves the observables as they
were: the same layer run in the spatial order (the default: soft.spatial_order_grains = 1, every
layer) and in the user's order (soft.spatial_order_grains above the layer's size, the trajectory of
the versions before the order), compared within their errors.

    python3 validation/spatial_order.py [--preset quick|full|tiny] [-o DIR] [--threads T]
    python3 validation/spatial_order.py --figures USER_DIR SPATIAL_DIR [-o DIR]

The two runs differ in rounding from the first renumbering on, which the layer's chaos grows to
independent realisations within a few tens of cycles (equilibration covers it). Compared, per
scene: the overall flow (mean of block means ± s.e.), the stratified profile v(z) stratum by
stratum (chi^2 per stratum with both errors, and the largest |z|), the base's work and the
dissipation per cycle (means ± block s.e.), the ledger's closure (largest |residual| over the
mean work per cycle) and the wall time. A difference is significant at |z| > 3. Writes
DIR/spatial_order.md (a table) and prints it.

``--figures`` compares two runs of the paper's figure set (``sawflow figure all -d DIR``), one
made in the user's order (a version up to 5367ab1, or ``soft.spatial_order_grains = 4096``)
and one in the spatial order: every point both hold (matched by scene, the threshold aside;
a point shared by two figures counted once), the same comparisons point by point, summarised as
distributions of z per figure and over the set (for independent realisations z is about
N(0, 1): 10 block means give a slightly wider t-like law), with the wall time each set's points
took. Writes DIR/spatial_order_paper.md and DIR/spatial_order_paper.csv (one row per point).
``--control K`` runs the K points whose base work differs most (largest |z|) again from two other
seeds in each order (a sweep in --control-dir, one worker per core), so that the spread between
realisations of one order stands beside the difference between the orders: a layer with several
long-lived states has realisations that differ far beyond one run's block errors, whatever the
order (the paper's thick beds at f >= 0.6, Gamma = A (2 pi f)^2 / g >= 2.8, where vibrated beds
begin to double their period, show it in the base work: a few distinct values, 1000 cycles each).
"""

import argparse
import math
import os
import sys
import time

import numpy as np

import sawflow
from sawflow.sweeps import in_spatial_order

# Scenes: (label, paper widths, layers h, sawtooth teeth per paper width s); f = 0.5.
PRESETS = {
    "tiny": {"scenes": [("h = 4, 12 widths", 12, 4, 10)], "cycles": 6, "blocks": 2, "equilibration": 2},
    "quick": {"scenes": [("h = 4, s = 10, 30 widths", 30, 4, 10)], "cycles": 200, "blocks": 10,
              "equilibration": 20},
    "full": {"scenes": [("h = 4, s = 10, 30 widths", 30, 4, 10), ("h = 12, s = 20, 10 widths", 10, 12, 20)],
             "cycles": 1000, "blocks": 10, "equilibration": 50},
}
USER_ORDER = 1 << 40   # soft.spatial_order_grains no layer reaches


def wide_scene(widths: float, h: int, s: int, cycles: int, blocks: int, equilibration: int) -> sawflow.Scene:
    base = sawflow.Scene()
    return base.replace(**{"box.width": base.box.width * widths, "grains.columns": int(base.grains.columns * widths),
                           "grains.layers": h, "base.teeth": int(s * widths), "drive.frequency": 0.5,
                           "measure.cycles": cycles, "measure.blocks": blocks,
                           "measure.equilibration": equilibration})


def block_mean(values: np.ndarray, blocks: int) -> tuple[float, float]:
    """Mean of block means and its standard error."""
    means = np.array([b.mean() for b in np.array_split(np.asarray(values, float), blocks)])
    return float(means.mean()), float(means.std(ddof=1) / math.sqrt(blocks))


def z_score(a: tuple[float, float], b: tuple[float, float]) -> float:
    err = math.hypot(a[1], b[1])
    return (a[0] - b[0]) / err if err > 0 else 0.0


def compare_results(a, b, blocks: int) -> dict:
    """The comparisons of two results of one scene (a: spatial order, b: user's order)."""
    out = {"flow": ((a.flow, a.flow_err), (b.flow, b.flow_err))}
    out["flow_z"] = z_score(*out["flow"])
    # The strata both runs populated (a profile reaches the highest stratum its run ever did).
    k = min(len(a.profile.velocity), len(b.profile.velocity))
    pa, pb = a.profile, b.profile
    both = (pa.count[:k] > 0) & (pb.count[:k] > 0) & (pa.error[:k] > 0) & (pb.error[:k] > 0)
    zs = (pa.velocity[:k][both] - pb.velocity[:k][both]) / np.hypot(pa.error[:k][both], pb.error[:k][both])
    out["profile"] = (int(both.sum()), float(np.mean(zs ** 2)) if zs.size else 0.0,
                      float(np.max(np.abs(zs))) if zs.size else 0.0)
    for key in ("work_base", "dissipated"):
        pair = (block_mean(a.energy[key], blocks), block_mean(b.energy[key], blocks))
        out[key] = pair
        out[key + "_z"] = z_score(*pair)
    out["closure"] = tuple(float(np.max(np.abs(r.closure_residual())) / np.mean(r.energy["work_base"]))
                           for r in (a, b))
    return out


def compare(label: str, scene: sawflow.Scene, threads: int) -> dict:
    runs = {}
    for name, threshold in (("spatial", scene.soft.spatial_order_grains), ("user", USER_ORDER)):
        start = time.perf_counter()
        r = sawflow.run(scene.replace(**{"soft.spatial_order_grains": threshold}), threads=threads, progress=False)
        runs[name] = (r, time.perf_counter() - start)
    (a, wall_a), (b, wall_b) = runs["spatial"], runs["user"]
    out = {"label": label, "grains": scene.grains.columns * scene.grains.layers, "cycles": scene.measure.cycles,
           "wall": (wall_a, wall_b)}
    out.update(compare_results(a, b, scene.measure.blocks))
    return out


def markdown(rows: list[dict], preset: str, threads: int) -> str:
    lines = [f"# The spatial order against the user's order (preset {preset}, {threads} thread(s))", "",
             "Each scene run twice from the same start: in the soft engine's spatial order (the default) and "
             "in the user's order (`soft.spatial_order_grains` above the layer's size). z: the difference "
             "over the combined standard error; profile: strata compared, mean z^2 (chi^2 per stratum) and "
             "the largest |z|; closure: the largest |ledger residual| per cycle over the mean base work per "
             "cycle.", "",
             "| scene | N | cycles | flow, spatial | flow, user | z | profile: strata, chi^2/n, max z | "
             "work per cycle z | dissipation per cycle z | closure spatial, user | wall s spatial, user |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        (fa, ea), (fb, eb) = r["flow"]
        n, chi, zmax = r["profile"]
        lines.append(f"| {r['label']} | {r['grains']} | {r['cycles']} | {fa:+.4f} ± {ea:.4f} | {fb:+.4f} ± {eb:.4f} | "
                     f"{r['flow_z']:+.2f} | {n}, {chi:.2f}, {zmax:.2f} | {r['work_base_z']:+.2f} | "
                     f"{r['dissipated_z']:+.2f} | {r['closure'][0]:.1e}, {r['closure'][1]:.1e} | "
                     f"{r['wall'][0]:.0f}, {r['wall'][1]:.0f} |")
    worst = max(max(abs(r["flow_z"]), abs(r["work_base_z"]), abs(r["dissipated_z"]), r["profile"][2]) for r in rows)
    lines += ["", f"Largest |z| over every comparison: {worst:.2f} "
                  f"({'no significant difference' if worst <= 3 else 'SIGNIFICANT: |z| > 3'})."]
    return "\n".join(lines) + "\n"


# ---- two runs of the paper's figure set -----------------------------------------------------

def figure_points(directory: str) -> dict[str, dict[str, str]]:
    """The run files of a figure-set directory (``sawflow figure all -d``), keyed by their scene
    without soft.spatial_order_grains: {key: {"path": run file, "figures": "fig2 fig4"}}."""
    import glob
    import tomllib

    import h5py
    import tomli_w

    points: dict[str, dict[str, str]] = {}
    for path in sorted(glob.glob(os.path.join(directory, "fig*", "points", "*.h5"))):
        with h5py.File(path, "r") as f:
            scene = tomllib.loads(str(f.attrs["scene_toml"]))
        scene.get("soft", {}).pop("spatial_order_grains", None)
        key = tomli_w.dumps(scene)
        figure = os.path.basename(os.path.dirname(os.path.dirname(path)))
        entry = points.setdefault(key, {"path": path, "figures": ""})
        entry["figures"] = (entry["figures"] + " " + figure).strip()
    return points


def compare_figure_sets(user_dir: str, spatial_dir: str) -> list[dict]:
    user, spatial = figure_points(user_dir), figure_points(spatial_dir)
    rows = []
    for key in sorted(set(user) & set(spatial), key=lambda k: spatial[k]["path"]):
        b, a = sawflow.load(user[key]["path"]), sawflow.load(spatial[key]["path"])
        if not in_spatial_order(a.scene):
            raise ValueError(f"{spatial[key]['path']} ran in the user's order: {spatial_dir} is not a spatial-order set")
        if in_spatial_order(b.scene):
            raise ValueError(f"{user[key]['path']} ran in the spatial order: {user_dir} is not a user-order set")
        row = {"scene": a.scene, "figures": spatial[key]["figures"], "h": a.scene.grains.layers, "s": a.scene.base.teeth,
               "f": a.scene.drive.frequency, "grains": a.scene.grains.columns * a.scene.grains.layers,
               "cycles": a.scene.measure.cycles, "wall": (a.wall_seconds, b.wall_seconds)}
        row.update(compare_results(a, b, a.scene.measure.blocks))
        rows.append(row)
    return rows


def z_summary(z: np.ndarray) -> str:
    z = np.asarray(z, float)
    return (f"{z.size} | {z.mean():+.2f} | {z.std(ddof=1) if z.size > 1 else 0.0:.2f} | "
            f"{int((np.abs(z) > 2).sum())} | {int((np.abs(z) > 3).sum())} | {np.abs(z).max():.2f}")


def figures_markdown(rows: list[dict], user_dir: str, spatial_dir: str) -> str:
    figures = sorted({f for r in rows for f in r["figures"].split()})
    lines = ["# The spatial order against the user's order: the paper's figure set", "",
             f"Every point of two runs of `sawflow figure all --preset paper`: `{user_dir}` in the user's "
             f"order and `{spatial_dir}` in the spatial order (the points matched by scene; a point shared "
             "by two figures counted once, under the first). z: the difference over the combined standard "
             "error of 10 block means; for independent realisations of one state z is about N(0, 1), a "
             "little wider (the block errors are estimated from 10 blocks). Profile: mean z^2 per stratum "
             "over every stratum both runs populated. Closure: the largest |ledger residual| per cycle "
             "over the mean base work per cycle.", "",
             "| figure | observable | points | mean z | std z | abs z > 2 | abs z > 3 | max abs z |",
             "|---|---|---|---|---|---|---|---|"]
    groups = [(f, [r for r in rows if r["figures"].split()[0] == f]) for f in figures] + [("all", rows)]
    for name, group in groups:
        if not group:
            continue
        for obs, key in (("flow", "flow_z"), ("base work per cycle", "work_base_z"),
                         ("dissipation per cycle", "dissipated_z")):
            lines.append(f"| {name} | {obs} | {z_summary([r[key] for r in group])} |")
    strata = sum(r["profile"][0] for r in rows)
    chi = sum(r["profile"][0] * r["profile"][1] for r in rows) / max(strata, 1)
    zmax = max(r["profile"][2] for r in rows)
    worst = max(rows, key=lambda r: abs(r["flow_z"]))
    closure = np.array([r["closure"] for r in rows])
    wall = np.array([r["wall"] for r in rows])
    lines += ["", f"Profiles: {strata} strata in {len(rows)} points, chi^2 per stratum {chi:.2f}, largest |z| "
                  f"{zmax:.2f}. Closure: median {np.median(closure[:, 0]):.1e} (spatial) and "
                  f"{np.median(closure[:, 1]):.1e} (user), largest {closure[:, 0].max():.1e} and "
                  f"{closure[:, 1].max():.1e}. Largest flow |z|: {worst['flow_z']:+.2f} at h = {worst['h']}, "
                  f"s = {worst['s']}, f = {worst['f']} ({worst['figures']}).",
              "", f"Wall time of the points (each as its run file records it, one worker per core): "
                  f"{wall[:, 0].sum():.0f} s in the spatial order, {wall[:, 1].sum():.0f} s in the user's order "
                  f"(ratio {wall[:, 0].sum() / wall[:, 1].sum():.3f}; per point, median ratio "
                  f"{np.median(wall[:, 0] / wall[:, 1]):.3f}). The two sets ran hours apart on a shared host: "
                  "the ratio is of the two runs, not an A/B measurement."]
    return "\n".join(lines) + "\n"


CONTROL_SEEDS = (2, 3)   # the figure sets ran grains.seed = 1


def control_runs(rows: list[dict], k: int, directory: str) -> list[dict]:
    """The k rows of largest |base work z| run again from CONTROL_SEEDS in both orders (one
    sweep); per point, every realisation's flow and base work per cycle (block mean ± s.e.),
    the figure sets' own first."""
    worst = sorted(rows, key=lambda r: -abs(r["work_base_z"]))[:k]
    base = worst[0]["scene"]
    for r in worst:   # one sweep: the points' scenes differ in h, s and f alone
        if r["scene"].replace(**{"grains.layers": base.grains.layers, "base.teeth": base.base.teeth,
                                 "drive.frequency": base.drive.frequency}) != base:
            raise ValueError(f"the point h = {r['h']}, s = {r['s']}, f = {r['f']} differs from the others "
                             "beyond h, s and f: no control sweep")
    points = [{"grains.layers": r["h"], "base.teeth": r["s"], "drive.frequency": r["f"], "grains.seed": seed,
               "soft.spatial_order_grains": threshold}
              for r in worst for seed in CONTROL_SEEDS for threshold in (USER_ORDER, 1)]
    ds = sawflow.sweep(sawflow.Sweep(base, points=points), directory, progress=False)
    out = []
    for r in worst:
        (fa, ea), (fb, eb) = r["flow"]
        real = {"user": [(1, fb, eb, *r["work_base"][1])], "spatial": [(1, fa, ea, *r["work_base"][0])]}
        for q, point in enumerate(points):
            if (point["grains.layers"], point["base.teeth"], point["drive.frequency"]) != (r["h"], r["s"], r["f"]):
                continue
            res = sawflow.load(os.path.join(directory, str(ds["run_file"].values.flat[q])))
            order = "user" if point["soft.spatial_order_grains"] == USER_ORDER else "spatial"
            real[order].append((point["grains.seed"], res.flow, res.flow_err,
                                *block_mean(res.energy["work_base"], res.scene.measure.blocks)))
        out.append({"row": r, "realisations": real})
    return out


def control_markdown(control: list[dict]) -> str:
    lines = ["", "## Control: other realisations of the points that differ most",
             "", "The points of largest |base work z| above, run again from grains.seed = "
                 f"{', '.join(map(str, CONTROL_SEEDS))} in each order (seed 1: the figure sets' runs). "
                 "Base work per cycle: block mean ± s.e. of 10 blocks. Spread: the largest difference "
                 "between two realisations of one order over their combined s.e.", "",
             "| point | order | flow, seeds 1 2 3 | base work per cycle, seeds 1 2 3 | spread z |",
             "|---|---|---|---|---|"]
    for c in control:
        r = c["row"]
        for order in ("user", "spatial"):
            real = c["realisations"][order]
            spread = max(abs(z_score((a[3], a[4]), (b[3], b[4]))) for a in real for b in real)
            lines.append(f"| h = {r['h']}, s = {r['s']}, f = {r['f']} (z = {r['work_base_z']:+.1f}) | {order} | "
                         + ", ".join(f"{q[1]:+.4f} ± {q[2]:.4f}" for q in real) + " | "
                         + ", ".join(f"{q[3]:.0f} ± {q[4]:.0f}" for q in real) + f" | {spread:.1f} |")
    return "\n".join(lines) + "\n"


def figures_csv(rows: list[dict]) -> str:
    head = ("figures,h,s,f,grains,cycles,flow_spatial,err_spatial,flow_user,err_user,flow_z,profile_strata,"
            "profile_chi2,profile_max_z,work_base_z,dissipated_z,closure_spatial,closure_user,wall_spatial,wall_user")
    out = [head]
    for r in rows:
        (fa, ea), (fb, eb) = r["flow"]
        n, chi, zmax = r["profile"]
        out.append(f"{r['figures']},{r['h']},{r['s']},{r['f']},{r['grains']},{r['cycles']},{fa:.6g},{ea:.6g},"
                   f"{fb:.6g},{eb:.6g},{r['flow_z']:.4f},{n},{chi:.4f},{zmax:.4f},{r['work_base_z']:.4f},"
                   f"{r['dissipated_z']:.4f},{r['closure'][0]:.3e},{r['closure'][1]:.3e},{r['wall'][0]:.3f},"
                   f"{r['wall'][1]:.3f}")
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", choices=sorted(PRESETS), default="quick")
    ap.add_argument("-o", "--output", default="runs/spatial_order", help="directory for spatial_order.md")
    ap.add_argument("--threads", type=int, default=2, help="threads of each run (the bits do not depend on it)")
    ap.add_argument("--figures", nargs=2, metavar=("USER_DIR", "SPATIAL_DIR"),
                    help="compare two runs of the paper's figure set instead of running scenes")
    ap.add_argument("--control", type=int, default=0, metavar="K",
                    help="with --figures: the K points of largest base-work |z| again from two other seeds")
    ap.add_argument("--control-dir", default="runs/spatial_order_control",
                    help="the control's sweep directory (its run files)")
    args = ap.parse_args(argv)
    os.makedirs(args.output, exist_ok=True)
    if args.figures:
        rows = compare_figure_sets(*args.figures)
        if not rows:
            ap.error(f"no point of {args.figures[0]} is in {args.figures[1]}")
        text = figures_markdown(rows, *args.figures)
        if args.control:
            text += control_markdown(control_runs(rows, args.control, args.control_dir))
        with open(os.path.join(args.output, "spatial_order_paper.csv"), "w") as fh:
            fh.write(figures_csv(rows))
        with open(os.path.join(args.output, "spatial_order_paper.md"), "w") as fh:
            fh.write(text)
        print(text, end="")
        return 0
    p = PRESETS[args.preset]
    rows = [compare(label, wide_scene(widths, h, s, p["cycles"], p["blocks"], p["equilibration"]), args.threads)
            for label, widths, h, s in p["scenes"]]
    text = markdown(rows, args.preset, args.threads)
    with open(os.path.join(args.output, "spatial_order.md"), "w") as fh:
        fh.write(text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
