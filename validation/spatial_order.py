#!/usr/bin/env python3
"""The soft engine's spatial order (soft/soft_engine.cpp, `order`) leaves the observables as they
were: the same wide layer run in the spatial order (the default from soft.spatial_order_grains =
4096 grains) and in the user's order (soft.spatial_order_grains above the layer's size, the
trajectory of the versions before the order), compared within their errors.

    python3 validation/spatial_order.py [--preset quick|full|tiny] [-o DIR] [--threads T]

The two runs differ in rounding from the first renumbering on, which the layer's chaos grows to
independent realisations within a few tens of cycles (equilibration covers it). Compared, per
scene: the overall flow (mean of block means ± s.e.), the stratified profile v(z) stratum by
stratum (chi^2 per stratum with both errors, and the largest |z|), the base's work and the
dissipation per cycle (means ± block s.e.), the ledger's closure (largest |residual| over the
mean work per cycle) and the wall time. A difference is significant at |z| > 3. Writes
DIR/spatial_order.md (a table) and prints it.
"""

import argparse
import math
import os
import sys
import time

import numpy as np

import sawflow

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


def compare(label: str, scene: sawflow.Scene, threads: int) -> dict:
    runs = {}
    for name, threshold in (("spatial", scene.soft.spatial_order_grains), ("user", USER_ORDER)):
        start = time.perf_counter()
        r = sawflow.run(scene.replace(**{"soft.spatial_order_grains": threshold}), threads=threads, progress=False)
        runs[name] = (r, time.perf_counter() - start)
    (a, wall_a), (b, wall_b) = runs["spatial"], runs["user"]
    blocks = scene.measure.blocks
    out = {"label": label, "grains": scene.grains.columns * scene.grains.layers, "cycles": scene.measure.cycles,
           "flow": ((a.flow, a.flow_err), (b.flow, b.flow_err)), "wall": (wall_a, wall_b)}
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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", choices=sorted(PRESETS), default="quick")
    ap.add_argument("-o", "--output", default="runs/spatial_order", help="directory for spatial_order.md")
    ap.add_argument("--threads", type=int, default=2, help="threads of each run (the bits do not depend on it)")
    args = ap.parse_args(argv)
    p = PRESETS[args.preset]
    rows = [compare(label, wide_scene(widths, h, s, p["cycles"], p["blocks"], p["equilibration"]), args.threads)
            for label, widths, h, s in p["scenes"]]
    text = markdown(rows, args.preset, args.threads)
    os.makedirs(args.output, exist_ok=True)
    with open(os.path.join(args.output, "spatial_order.md"), "w") as fh:
        fh.write(text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
