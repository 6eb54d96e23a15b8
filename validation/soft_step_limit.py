"""The soft engine's step limit, measured (issue 9): what core/soft_step_limit.hpp derives.

    python validation/soft_step_limit.py --preset quick -o runs/step_limit

Three tables, written to ``OUT/soft_step_limit.md`` and printed:

1. **Scenes at their limit.** For each scene of the preset (the paper's h and f, both laws):
   ``SoftEngine.max_stable_dt`` and what sets it, then runs at 0.5 and 1.0 times the limit for
   the preset's cycles: whether they blow up, and the energy ledger's closure
   |E_end - E_start - (W - D)| / W (the tolerance the limit is meant to keep: 2 %).
2. **Binary collisions.** Two smallest grains head on in the engine (no gravity, no base), at
   the paper scene's impact-speed scale v_gg and at the base's top speed A 2 pi f, for dt = 1/4,
   1/2 and 1 times the paper scene's limit: the relative error of the leapfrog's e_n against the
   exact collision (``_core.binary_collision``), its mean and worst over 10 entry phases.
3. **Impact speeds** (not in the tiny preset). The largest normal approach speed of any
   grain-grain and grain-base pair in contact, sampled at every step of the first cycles, against
   the scales v_gg and v_gb the limit uses: the ratio is the margin the limit must cover.

Where the integration blows up cannot be measured through the engine any more (it refuses a
step above the limit). Measured before the limit changed (commit 005d670, limit 0.02025, 60
cycles; the first dt that blew up, then the largest that ran): paper scene h = 4, f = 0.5:
0.013 / 0.012; h = 12: 0.008 / 0.007; h = 16: 0.008 / 0.007; f = 0.7: 0.010 / 0.009;
f = 0.7, h = 16: 0.008 / 0.007; f = 0.9, h = 8: 0.009 / 0.008. In terms of the grain-grain
stability function S = (omega dt)^2/4 + gamma_n dt / m_red at v_gg: blow-ups at S >= 0.57, runs
at S <= 0.45, hence the margin S <= 1/3.
"""

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import sawflow  # noqa: E402
from sawflow import SoftEngine, _core  # noqa: E402
import xval_common as xc  # noqa: E402

PRESETS = {
    # about 3 min of one core
    "quick": dict(scenes=[{}, {"grains.layers": 12}, {"grains.layers": 16},
                          {"drive.frequency": 0.7, "grains.layers": 10},
                          {"drive.frequency": 0.9, "grains.layers": 8},
                          {"contact.repulsion": "linear"},
                          {"contact.repulsion": "linear", "grains.layers": 12}],
                  cycles=60, impact_cycles=6, impact_scenes=[{}, {"grains.layers": 12}, {"drive.frequency": 0.7}]),
    # for the tests: measures nothing
    "tiny": dict(scenes=[{}], cycles=2, impact_cycles=0, impact_scenes=[]),
}


def closure_run(scene, cycles):
    """(blew up at cycle or None, ledger closure over the run)."""
    eng = SoftEngine(scene)
    a = eng.energy()
    try:
        for c in range(cycles):
            eng.advance_cycles(1)
    except RuntimeError:
        return c, float("nan")
    b = eng.energy()
    work = b["work_base"] - a["work_base"]
    walls = b["work_walls"] - a["work_walls"]   # the lid's, if a grain reaches it
    residual = (b["total"] - a["total"]) - (work + walls - (b["dissipated"] - a["dissipated"]))
    return None, residual / work


def collision_errors(dt, v, d=0.9, phases=10):
    """The leapfrog's e_n relative error against the exact collision over entry phases."""
    scene = sawflow.Scene().replace(**{
        "gravity": 0.0, "base.kind": "none", "box.periodic_y": True, "box.width": 12.0,
        "box.height": 6.0, "grains.columns": 2, "grains.layers": 1, "contact.gamma_s": 0.0,
        "soft.dt": dt})
    exact = _core.binary_collision(scene.to_core().contact, v, d, 0.5 * d * d).restitution
    errors = []
    for k in range(phases):
        eng = SoftEngine(scene)
        r0 = 2 ** (1 / 6) * d + (3.05 + k / phases) * v * eng.dt
        eng.set_state(positions=np.array([[6 - 0.5 * r0, 3.0], [6 + 0.5 * r0, 3.0]]),
                      velocities=np.array([[0.5 * v, 0.0], [-0.5 * v, 0.0]]), diameters=np.array([d, d]))
        eng.advance_to(eng.time + 1.0)
        vx = eng.velocities[:, 0]
        errors.append(((vx[1] - vx[0]) / v - exact) / exact)
    return exact, float(np.mean(errors)), float(np.max(np.abs(errors)))


def impact_speeds(scene, cycles):
    """The largest normal approach speeds of grain-grain and grain-base contacts, every step."""
    eng = SoftEngine(scene)
    width = scene.box.width
    geometry = _core.build_base_geometry(scene.to_core().base, width)
    bx, by, dd = np.array(geometry.disk_x), np.array(geometry.disk_y), geometry.disk_diameter
    omega = 2 * np.pi * scene.drive.frequency
    rc = 2 ** (1 / 6)
    gg = gb = 0.0
    steps = int(round(eng.period / eng.dt))
    for _ in range(cycles):
        start = eng.time
        for k in range(1, steps + 1):
            eng.advance_to(start + (k * eng.dt if k < steps else eng.period) + 1e-9 * eng.dt)
            p, v, d = eng.positions, eng.velocities, eng.diameters
            dx = p[:, None, 0] - p[None, :, 0]
            dx -= width * np.round(dx / width)
            dy = p[:, None, 1] - p[None, :, 1]
            r = np.hypot(dx, dy)
            touch = (r < rc * 0.5 * (d[:, None] + d[None, :])) & (r > 0)
            if touch.any():
                vn = ((v[:, None, 0] - v[None, :, 0]) * dx + (v[:, None, 1] - v[None, :, 1]) * dy) / np.where(r > 0, r, 1)
                gg = max(gg, float(-vn[touch].min()))
            off = eng.base_offset
            vb = scene.drive.amplitude * omega * np.cos(omega * eng.time)
            low = np.where(p[:, 1] < geometry.max_height + off + 1.5)[0]
            if len(low):
                dx = p[low, None, 0] - bx[None, :]
                dx -= width * np.round(dx / width)
                dy = p[low, None, 1] - (by[None, :] + off)
                r = np.hypot(dx, dy)
                touch = r < rc * 0.5 * (d[low, None] + dd)
                if touch.any():
                    vn = (v[low, None, 0] * dx + (v[low, None, 1] - vb) * dy) / r
                    gb = max(gb, float(-vn[touch].min()))
    return gg, gb


def _label(changes):
    return ", ".join(f"{k.split('.')[-1]} = {v}" for k, v in changes.items()) or "paper (h = 4, f = 0.5)"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--preset", choices=sorted(PRESETS), default="quick")
    ap.add_argument("-o", "--output", default="runs/step_limit")
    args = ap.parse_args(argv)
    p = PRESETS[args.preset]
    os.makedirs(args.output, exist_ok=True)
    started = time.perf_counter()
    out = [f"# The soft engine's step limit (preset {args.preset})", "",
           f"## Scenes at their limit ({p['cycles']} cycles)", ""]
    rows = []
    for changes in p["scenes"]:
        scene = sawflow.Scene().replace(**changes)
        limit = SoftEngine.max_stable_dt(scene)
        cells = [_label(changes), f"{limit:.5g}"]
        for factor in (0.5, 1.0):
            blew, closure = closure_run(scene.replace(**{"soft.dt": factor * limit}), p["cycles"])
            cells.append(f"blew up at cycle {blew}" if blew is not None else f"{100 * closure:+.2f} %")
        rows.append(cells)
    out += [xc.markdown_table(["scene", "limit", "closure at 0.5 limit", "closure at the limit"], rows), ""]

    paper = sawflow.Scene()
    limit = SoftEngine.max_stable_dt(paper)
    v_gg = _core.grain_grain_impact_speed(paper.to_core())
    speeds = [paper.drive.amplitude * 2 * np.pi * paper.drive.frequency, v_gg]
    rows = []
    for v in speeds:
        for factor in (0.25, 0.5, 1.0):
            exact, mean, worst = collision_errors(factor * limit, v)
            rows.append([f"{v:.4g}", f"{factor:g} x {limit:.4g}", f"{exact:.4f}", f"{100 * mean:+.1f} %",
                         f"{100 * worst:.1f} %"])
    out += ["## Binary collisions (two grains of d = 0.9, the paper's contact)", "",
            xc.markdown_table(["impact speed", "dt", "exact e_n", "leapfrog error, mean", "worst of 10 phases"],
                              rows), ""]

    if p["impact_scenes"]:
        rows = []
        for changes in p["impact_scenes"]:
            scene = sawflow.Scene().replace(**changes)
            core = scene.to_core()
            vg, vb = _core.grain_grain_impact_speed(core), _core.grain_base_impact_speed(core)
            gg, gb = impact_speeds(scene, p["impact_cycles"])
            rows.append([_label(changes), f"{gg:.3g} / {vg:.3g} = {gg / vg:.2f}", f"{gb:.3g} / {vb:.3g} = {gb / vb:.2f}"])
        out += [f"## Largest normal impact speeds over {p['impact_cycles']} cycles at dt = 0.005, "
                "against the limit's scales", "",
                xc.markdown_table(["scene", "grain-grain: measured / v_gg", "grain-base: measured / v_gb"], rows), ""]
    out += [f"Wall time {time.perf_counter() - started:.0f} s."]
    xc.write_report("\n".join(out) + "\n", args.output, "soft_step_limit")
    return 0


if __name__ == "__main__":
    sys.exit(main())
