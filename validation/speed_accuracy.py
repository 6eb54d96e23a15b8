"""The speed/accuracy trade (issue 9): wall time against the error of the flow, the stratified
profile, the binary collision's restitution and the energy ledger, knob by knob, on the paper's
scenes; and the block standard error checked by reblocking.

    python validation/speed_accuracy.py --preset quick -o runs/speed-accuracy --workers 2

For every scene (h, s, f) of the preset it runs, as two sweeps on Dask (``sawflow.sweep``, one
LocalCluster of ``--workers`` single-threaded workers; a run file per point in
``OUT/<sweep>/points``, finished points reused):

* ``soft``: the soft engine at the paper's model (WCA, gamma_n = gamma_s = 5, mu = 0.5)
  - the **reference**: soft.dt = the preset's ``ref_dt`` (a quarter of the paper's 0.005),
    ``ref_cycles`` measured cycles after ``equilibration``. It is checked for convergence by the
    run at twice its dt: flow and profile must agree within their combined error (the table's
    first line says by how much);
  - the **dt** knob: soft.dt over the preset's values up to and past the stability limit the
    engine states today (``SoftEngine.max_stable_dt``); points that blow up are recorded as
    such, with the engine's message;
  - the **law** knob: contact.repulsion and contact.stiffness_scale (linear at lambda = 1,
    WCA at lambda = 10, ...) at the paper's dt (the engine divides it by sqrt(lambda));
  - the **long run**: the paper's protocol (dt = 0.005, no equilibration) over ``long_cycles``.
    Its cycles [equilibration, equilibration + cycles) are the dt = 0.005 point of the dt knob
    (the same cycles a run with that equilibration would measure: a run is deterministic); its
    first n cycles are the **cycles** knob (statistical error and start-up bias against cost);
    its per-cycle flow series is reblocked (Flyvbjerg & Petersen, J. Chem. Phys. 91, 461
    (1989), by ``pyblock``) to check the 10-block standard error;
* ``hard``: the event-driven engine with the matched model (hard.restitution = "soft",
  hard.tangential = "soft": the exact binary collision of the same WCA law, tabulated) on the
  two base surfaces, ``base.surface`` = disks and segments (the soft engine has disks only).

Errors, per knob value, against the reference: the **systematic** error of the flow is the
difference of the means, quoted with its combined standard error sqrt(se^2 + se_ref^2) and z;
the **statistical** error is the point's own block standard error (also scaled to 1000
cycles, so knobs run for different lengths compare). The profile: the count-weighted RMS of
v(z) - v_ref(z) over the strata both have, and chi^2/dof of those differences in units of their
combined errors (about 1 when the profiles agree). The restitution: two grains collide head on
in a periodic box without gravity or base (the C++ test's set-up), at impact speeds 0.3, 1 and
3 and 8 positions of the contact's start within a time step (the leapfrog error is first order
and depends on that phase, see tests/cpp/test_soft_engine_physics.cpp), against the exact ODE
(``sawflow._core.binary_collision``); quoted: the largest |e_n - e_exact| and the largest
phase-averaged error. The ledger: mean |d(K+U) - (W - D)| per cycle over the mean |W| per cycle.
Wall time is the run's own (``wall_seconds``), also per 1000 cycles; the machine is shared, so
ratios are rough.

Writes ``OUT/speed_accuracy.md`` (tables, the reblocking check, the verdicts) and
``OUT/speed_accuracy.png``, and prints the Markdown.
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

PAPER_DT = 0.005
BLOCKS = 10
SPEEDS = (0.3, 1.0, 3.0)   # impact speeds of the binary collision
PHASES = 8                 # contact starts per time step


def _scenes(layers, teeth, frequencies, **per):
    return [dict(h=h, s=s, f=f, **{k: v[h] if isinstance(v, dict) else v for k, v in per.items()})
            for h in layers for s in teeth for f in frequencies]


PRESETS = {
    # about 13 min of 2 workers on the project's shared 2-core machine (measured: see
    # docs/validation/speed_accuracy.md)
    "quick": dict(scenes=_scenes([4, 12], [20], [0.5], cycles={4: 400, 12: 300},
                                 ref_cycles={4: 400, 12: 300}, long_cycles={4: 2000, 12: 1200},
                                 equilibration={4: 50, 12: 30}, hard_cycles={4: 150, 12: 40},
                                 hard_equilibration={4: 10, 12: 4})
                  + _scenes([4], [20], [0.7], cycles=400, ref_cycles=400, long_cycles=2000,
                            equilibration=50, hard_cycles=60, hard_equilibration=10),
                  ref_dt=0.00125, dts=[0.0025, 0.0075, 0.01, 0.0125, 0.015, 0.02],
                  laws=[("linear", 1.0), ("wca", 10.0)], windows=[50, 100, 200, 500, 1000, 2000]),
    # the grid: h = 4, 12; s = 10, 40; f = 0.5, 0.7 (cost: see the report)
    "full": dict(scenes=_scenes([4, 12], [10, 40], [0.5, 0.7], cycles=1000,
                                ref_cycles={4: 2000, 12: 1000}, long_cycles={4: 5000, 12: 3000},
                                equilibration=100, hard_cycles={4: 300, 12: 100},
                                hard_equilibration={4: 20, 12: 10}),
                 ref_dt=0.00125, dts=[0.0025, 0.00375, 0.0075, 0.01, 0.011, 0.0125, 0.015, 0.02],
                 laws=[("linear", 1.0), ("linear", 10.0), ("wca", 10.0), ("wca", 100.0)],
                 windows=[50, 100, 200, 500, 1000, 2000, 5000]),
    # for the tests: measures nothing
    "tiny": dict(scenes=_scenes([1], [10], [0.5], cycles=10, ref_cycles=10, long_cycles=40,
                                equilibration=2, hard_cycles=10, hard_equilibration=0),
                 ref_dt=0.0025, dts=[0.01, 0.05], laws=[("linear", 1.0)], windows=[10, 20, 40]),
}
SOFT_KEYS = ("grains.layers", "base.teeth", "drive.frequency", "soft.dt", "measure.cycles",
             "measure.equilibration", "contact.repulsion", "contact.stiffness_scale")
HARD_KEYS = ("grains.layers", "base.teeth", "drive.frequency", "base.surface", "measure.cycles",
             "measure.equilibration")


# ---- the sweeps -------------------------------------------------------------------------------

def plan(p: dict) -> dict:
    """The points of the two sweeps and what each is: {"soft": [(role, scene, point)], "hard":
    [...]}; role is ("reference",), ("dt", dt), ("law", repulsion, lambda), ("long",) or
    ("hard", surface); scene is (h, s, f)."""
    soft, hard = [], []
    for sc in p["scenes"]:
        key = (sc["h"], sc["s"], sc["f"])
        common = {"grains.layers": sc["h"], "base.teeth": sc["s"], "drive.frequency": sc["f"]}

        def point(dt, cycles, equilibration, repulsion="wca", lam=1.0):
            return {**common, "soft.dt": dt, "measure.cycles": cycles,
                    "measure.equilibration": equilibration, "contact.repulsion": repulsion,
                    "contact.stiffness_scale": lam}

        soft.append((("reference",), key, point(p["ref_dt"], sc["ref_cycles"],
                                                sc["equilibration"])))
        for dt in p["dts"]:
            soft.append((("dt", dt), key, point(dt, sc["cycles"], sc["equilibration"])))
        for repulsion, lam in p["laws"]:
            soft.append((("law", repulsion, lam), key,
                         point(PAPER_DT, sc["cycles"], sc["equilibration"], repulsion, lam)))
        soft.append((("long",), key, point(PAPER_DT, sc["long_cycles"], 0)))
        for surface in ("disks", "segments"):
            hard.append((("hard", surface), key,
                         {**common, "base.surface": surface, "measure.cycles": sc["hard_cycles"],
                          "measure.equilibration": sc["hard_equilibration"]}))
    return {"soft": soft, "hard": hard}


def sweeps_for(p: dict, columns: int | None = None) -> dict[str, sawflow.Sweep]:
    scene = sawflow.Scene().replace(**{"measure.blocks": BLOCKS, **xc.columns_box(columns)})
    pts = plan(p)
    return {
        "soft": sawflow.Sweep(scene, points=[pt for *_, pt in pts["soft"]], engine="soft"),
        "hard": sawflow.Sweep(scene.replace(**{"hard.restitution": "soft",
                                               "hard.tangential": "soft"}),
                              points=[pt for *_, pt in pts["hard"]], engine="hard"),
    }


def run_all(p: dict, out: str, client=None, progress: bool = False,
            columns: int | None = None) -> dict:
    """Run (or reuse) both sweeps; {"soft"/"hard": [(role, scene, Result or error text)]}."""
    specs = sweeps_for(p, columns)
    pts = plan(p)
    done = {}
    for name in ("hard", "soft"):   # the hard points are the longest: start them first
        ds = sawflow.sweep(specs[name], os.path.join(out, name), client=client, progress=progress)
        results = []
        for i, (role, key, _) in enumerate(pts[name]):
            err = str(ds["error"].values[i])
            run_file = str(ds["run_file"].values[i])
            results.append((role, key, sawflow.load(os.path.join(out, name, run_file))
                            if not err else err))
        done[name] = results
    return done


# ---- statistics of a run, or of a window of its cycles ---------------------------------------

def window_stats(r, start: int = 0, n: int | None = None, blocks: int = BLOCKS) -> dict:
    """Flow ± block standard error, the profile and the ledger closure of cycles
    [start, start + n) of a run, by the rules of sawflow.run.summarize (the same
    core::block_statistics): over all of a run's cycles they are the run's own numbers."""
    from sawflow import _core

    total = len(r.cycles["flow"])
    n = total - start if n is None else n
    if start < 0 or n <= 0 or start + n > total:
        raise ValueError(f"window [{start}, {start + n}) outside the run's {total} cycles")
    sl = slice(start, start + n)
    grains = len(r.frames.diameters)
    period = 1.0 / r.scene.drive.frequency
    flow, err, _ = _core.block_statistics(r.cycles["flow"][sl] * grains, np.full(n, float(grains)),
                                          blocks)
    count = r.strata.count[sl].astype(np.float64)
    disp = r.strata.velocity[sl] * count * period
    v, e, full = [], [], []
    for i in range(count.shape[1]):
        m, s, used = _core.block_statistics(disp[:, i] / period, count[:, i], blocks)
        v.append(m)
        e.append(s)
        full.append(used == blocks)
    keep = max((i + 1 for i, ok in enumerate(full) if ok), default=0)
    residual = r.closure_residual()[sl]
    work = np.abs(r.energy["work_base"][sl])
    return {"flow": float(flow), "flow_err": float(err), "cycles": n, "grains": grains,
            "z": r.strata.z[:keep], "v": np.array(v[:keep]), "v_err": np.array(e[:keep]),
            "count": count[:, :keep].mean(axis=0),
            "closure": float(np.mean(np.abs(residual)) / np.mean(work)) if work.sum() > 0
            else math.nan}


def compare(point: dict, ref: dict) -> dict:
    """Systematic errors of a point against the reference: flow difference with its combined
    error and z, the profile's count-weighted RMS difference and chi^2/dof."""
    d = point["flow"] - ref["flow"]
    comb = math.hypot(point["flow_err"], ref["flow_err"])
    m = min(len(point["v"]), len(ref["v"]))
    dv = point["v"][:m] - ref["v"][:m]
    ce = np.hypot(point["v_err"][:m], ref["v_err"][:m])
    w = ref["count"][:m]
    ok = ce > 0
    return {"d_flow": d, "d_flow_err": comb, "z": d / comb if comb > 0 else math.nan,
            "profile_rms": float(np.sqrt(np.sum(w * dv ** 2) / np.sum(w))) if m else math.nan,
            "profile_chi2": float(np.mean((dv[ok] / ce[ok]) ** 2)) if ok.any() else math.nan,
            "profile_stat": float(np.sqrt(np.sum(w * point["v_err"][:m] ** 2) / np.sum(w)))
            if m else math.nan, "strata": m}


# ---- the binary collision ---------------------------------------------------------------------

def _pair_scene(repulsion: str, lam: float, dt: float) -> sawflow.Scene:
    """Two unit grains in a periodic 12 x 6 box without base or gravity (the C++ test's)."""
    return sawflow.Scene().replace(**{
        "gravity": 0.0, "base.kind": "none", "box.periodic_y": True, "box.width": 12.0,
        "box.height": 6.0, "grains.columns": 2, "grains.layers": 1, "grains.diameter_min": 1.0,
        "contact.repulsion": repulsion, "contact.stiffness_scale": lam, "contact.gamma_s": 0.0,
        "soft.dt": dt, "hard.restitution": "soft"})


def collision_error(repulsion: str, lam: float, dt: float | None, engine: str = "soft") -> dict:
    """The normal restitution of a head-on collision in a two-grain run against the exact ODE:
    {"max": largest |e - e_exact|, "mean": largest |phase average of e - e_exact|, "exact":
    {v: e_exact}} over SPEEDS (and PHASES contact starts per step, soft), or {"error": msg}
    where the engine refuses the scene (a dt above its limit)."""
    from sawflow import _core
    from sawflow.engine import HardEngine, SoftEngine

    scene = _pair_scene(repulsion, lam, PAPER_DT if dt is None else dt)
    try:
        probe = (SoftEngine if engine == "soft" else HardEngine)(scene)
    except ValueError as exc:
        return {"error": str(exc)}
    # the law's range for unit grains (the hard engine's grains touch at 1)
    rc = 2.0 ** (1.0 / 6.0) if repulsion == "wca" and engine == "soft" else 1.0
    worst, worst_mean, exact = 0.0, 0.0, {}
    for v in SPEEDS:
        ref = _core.binary_collision(scene.to_core().contact, v)
        exact[v] = ref.restitution
        errs = []
        step = probe.dt if engine == "soft" else 0.01
        for j in range(PHASES if engine == "soft" else 1):
            r0 = rc + v * step * (3.0 + (j + 0.5) / PHASES)
            e = (SoftEngine if engine == "soft" else HardEngine)(scene)
            e.set_state(positions=np.array([[6.0 - 0.5 * r0, 3.0], [6.0 + 0.5 * r0, 3.0]]),
                        velocities=np.array([[0.5 * v, 0.0], [-0.5 * v, 0.0]]),
                        omegas=np.zeros(2))
            e.advance_to(e.time + (r0 - rc) / v + ref.contact_time + 1.0)
            x, vx = e.positions[:, 0], e.velocities[:, 0]
            if not x[1] - x[0] > rc:
                raise RuntimeError(f"{repulsion} lambda = {lam:g} dt = {dt}: the pair has not "
                                   "separated")
            errs.append((vx[1] - vx[0]) / v - ref.restitution)
        worst = max(worst, max(abs(x) for x in errs))
        worst_mean = max(worst_mean, abs(float(np.mean(errs))))
    return {"max": worst, "mean": worst_mean, "exact": exact}


# ---- reblocking -------------------------------------------------------------------------------

def reblock(series) -> dict:
    """Flyvbjerg-Petersen reblocking of a per-cycle series (pyblock): the naive and the
    optimal standard error of its mean, the statistical inefficiency g = (se_opt / se_naive)^2
    (cycles per independent sample; the integrated correlation time is (g - 1) / 2), the
    optimal block length, and the standard error at every level (block length 2^k)."""
    import pyblock

    x = np.asarray(series, dtype=np.float64)
    levels = pyblock.blocking.reblock(x)
    opt = pyblock.blocking.find_optimal_block(len(x), levels)[0]
    se = [float(b.std_err) for b in levels]
    se_err = [float(b.std_err_err) for b in levels]
    found = isinstance(opt, (int, np.integer))
    k = int(opt) if found else len(levels) - 1
    return {"n": len(x), "se_naive": se[0], "se_opt": se[k], "se_opt_err": se_err[k],
            "optimal_found": found, "block": 2 ** k, "g": (se[k] / se[0]) ** 2 if se[0] > 0
            else math.nan, "levels": [(2 ** i, se[i], se_err[i]) for i in range(len(se))]}


BLOCK_LENGTHS = (2, 5, 10, 20, 50, 100)   # cycles per block checked
C4_10 = 0.9727   # E[s] / sigma for 10 normal samples (the c4 constant): an unbiased ratio's mean


def blocking_check(long_run, start: int) -> dict:
    """The 10-block standard error against the reblocked one, on the long run's cycles from
    ``start`` (after its start-up transient): for each block length b of BLOCK_LENGTHS, the long
    run cut into windows of 10 b cycles, and per window the ratio of its 10-block s.e. to the
    reblocked s.e. of the whole series scaled to the window's length. With independent blocks
    the ratios average C4_10 ~ 0.97 and scatter by about 24 %; blocks too short for the
    correlation time give ratios below that."""
    series = long_run.cycles["flow"][start:]
    rb = reblock(series)
    n = len(series)
    checks = []
    for b in BLOCK_LENGTHS:
        length = b * BLOCKS
        ratios = [window_stats(long_run, start + k * length, length)["flow_err"]
                  / (rb["se_opt"] * math.sqrt(n / length)) for k in range(n // length)]
        if ratios:
            # the spread over the windows and the reblocked s.e.'s own error (common to all b)
            mean = float(np.mean(ratios))
            spread = (np.std(ratios, ddof=1) / math.sqrt(len(ratios)) if len(ratios) > 1
                      else math.nan)
            common = mean * rb["se_opt_err"] / rb["se_opt"]
            checks.append({"b": b, "windows": len(ratios), "mean": mean,
                           "sem": float(math.hypot(spread, common))})
    rb["checks"] = checks
    return rb


# ---- analysis ---------------------------------------------------------------------------------

def analyse(done: dict, p: dict) -> dict:
    """Per scene: the reference, the rows (one per knob value: label, stats, comparison, cost,
    collision error), the cycles knob, the convergence check of the reference and the
    reblocking; plus the collision errors by (law, lambda, dt)."""
    coll_cache: dict = {}

    def coll(repulsion, lam, dt, engine="soft"):
        k = (repulsion, lam, dt, engine)
        if k not in coll_cache:
            coll_cache[k] = collision_error(repulsion, lam, dt, engine)
        return coll_cache[k]

    by_scene: dict = {}
    for name in ("soft", "hard"):
        for role, key, res in done[name]:
            by_scene.setdefault(key, {})[role] = res
    sc_params = {(s["h"], s["s"], s["f"]): s for s in p["scenes"]}
    scenes = {}
    for key, runs in sorted(by_scene.items()):
        sp = sc_params[key]
        ref_run = runs[("reference",)]
        out = {"rows": [], "failed_reference": None}
        if isinstance(ref_run, str):
            out["failed_reference"] = ref_run
            scenes[key] = out
            continue
        ref = window_stats(ref_run)
        out["reference"] = ref
        out["ref_cost"] = _per_kilocycle(ref_run)
        out["max_stable_dt"] = sawflow.SoftEngine.max_stable_dt(ref_run.scene)
        long_run = runs[("long",)]
        rows = []

        def add(knob, label, res, stats=None, cost=None, collision=None, wall=None):
            if isinstance(res, str):
                rows.append({"knob": knob, "label": label, "failed": res})
                return
            st = stats or window_stats(res)
            rows.append({"knob": knob, "label": label, "stats": st, "cmp": compare(st, ref),
                         "cost": cost if cost is not None else _per_kilocycle(res),
                         "wall": wall if wall is not None else res.wall_seconds,
                         "collision": collision})

        add("dt", f"dt = {p['ref_dt']:g} (reference)", ref_run,
            collision=coll("wca", 1.0, p["ref_dt"]))
        dts = sorted(p["dts"] + [PAPER_DT])
        for dt in dts:
            if dt == PAPER_DT:
                if isinstance(long_run, str):
                    add("dt", f"dt = {dt:g} (paper)", long_run)
                else:
                    e, c = sp["equilibration"], sp["cycles"]
                    cost = _per_kilocycle(long_run)
                    add("dt", f"dt = {dt:g} (paper)", long_run, window_stats(long_run, e, c),
                        cost, coll("wca", 1.0, dt), wall=cost * (e + c) / 1000.0)
            else:
                add("dt", f"dt = {dt:g}", runs[("dt", dt)], collision=coll("wca", 1.0, dt))
        for repulsion, lam in p["laws"]:
            add("law", f"{'WCA' if repulsion == 'wca' else 'linear'}, lambda = {lam:g}",
                runs[("law", repulsion, lam)], collision=coll(repulsion, lam, PAPER_DT))
        for surface in ("disks", "segments"):
            add("hard", f"hard, matched, base {surface}", runs[("hard", surface)],
                collision=coll("wca", 1.0, None, "hard"))
        out["rows"] = rows
        # the reference's convergence: the run at twice its dt
        twice = next((r for r in rows if r["knob"] == "dt" and "failed" not in r
                      and math.isclose(_dt_of(r["label"]), 2 * p["ref_dt"])), None)
        out["convergence"] = twice
        # hard: segments against disks
        hd = {r["label"]: r for r in rows if r["knob"] == "hard" and "failed" not in r}
        if len(hd) == 2:
            a, b = hd["hard, matched, base segments"], hd["hard, matched, base disks"]
            out["surface"] = compare(a["stats"], b["stats"])
        # the cycles knob and the reblocking, on the long run
        if not isinstance(long_run, str):
            total = len(long_run.cycles["flow"])
            cost = _per_kilocycle(long_run)
            out["cycles"] = []
            for n in p["windows"]:
                if n > total or n < BLOCKS:
                    continue
                st = window_stats(long_run, 0, n)
                out["cycles"].append({"n": n, "stats": st, "cmp": compare(st, ref),
                                      "cost": cost * n / 1000.0})
            out["blocking"] = blocking_check(long_run, min(sp["equilibration"], total // 2))
            out["transient"] = _transient(long_run, ref)
            out["long_cycles"] = total
            out["paper_cost"] = cost
        scenes[key] = out
    return {"scenes": scenes, "collision": coll_cache}


def _dt_of(label: str) -> float:
    return float(label.split("=")[1].split()[0])


def _per_kilocycle(r) -> float:
    """Wall seconds per 1000 cycles, equilibration included."""
    return r.wall_seconds / (len(r.cycles["flow"]) + r.scene.measure.equilibration) * 1000.0


def _transient(long_run, ref) -> list:
    """Mean flow of the long run's first cycles, in windows of 10, 20, 50, 100, against the
    reference (which discards its equilibration): the start-up bias of a run without one."""
    out = []
    for n in (10, 20, 50, 100):
        if n <= len(long_run.cycles["flow"]):
            m = float(np.mean(long_run.cycles["flow"][:n]))
            out.append((n, m - ref["flow"]))
    return out


# ---- cost: this run's, and an estimate for another preset -------------------------------------

def cost_model(done: dict) -> dict:
    """From the finished points: the soft engine's median wall seconds per grain-step, the hard
    engine's per grain and unit of simulated time (by h), and the sum of all points' wall
    seconds."""
    soft, hard, total = [], {}, 0.0
    for name in ("soft", "hard"):
        for role, key, r in done[name]:
            if isinstance(r, str):
                continue
            total += r.wall_seconds
            grains = len(r.frames.diameters)
            cycles = len(r.cycles["flow"]) + r.scene.measure.equilibration
            if name == "soft":
                soft.append(r.wall_seconds / (grains * r.statistics["steps"]))
            else:
                hard.setdefault(key[0], []).append(
                    r.wall_seconds / (grains * cycles / r.scene.drive.frequency))
    return {"soft": float(np.median(soft)) if soft else math.nan,
            "hard": {h: float(np.median(v)) for h, v in hard.items()}, "total": total}


def estimate_cost(p: dict, model: dict, columns: int = 90) -> float:
    """Wall seconds the points of preset ``p`` would take at ``model``'s costs: the soft engine
    by grain-steps (steps = cycles x period / (dt / sqrt(lambda))), the hard one by grain-time
    at the nearest measured h. Blown-up points are counted whole (an upper bound)."""
    total = 0.0
    for role, key, pt in plan(p)["soft"]:
        period = 1.0 / pt["drive.frequency"]
        dt = pt["soft.dt"] / math.sqrt(pt["contact.stiffness_scale"])
        steps = (pt["measure.cycles"] + pt["measure.equilibration"]) * math.ceil(period / dt)
        total += model["soft"] * columns * pt["grains.layers"] * steps
    for role, key, pt in plan(p)["hard"]:
        if not model["hard"]:
            return math.nan
        h = min(model["hard"], key=lambda x: abs(x - pt["grains.layers"]))
        time = (pt["measure.cycles"] + pt["measure.equilibration"]) / pt["drive.frequency"]
        total += model["hard"][h] * columns * pt["grains.layers"] * time
    return total


# ---- the report -------------------------------------------------------------------------------

def _fmt(x, digits=3, sign=True):
    if x is None or not math.isfinite(x):
        return "-"
    return f"{x:+.{digits}f}" if sign else f"{x:.{digits}f}"


def _coll_text(c) -> str:
    if not c:
        return "-"
    if "error" in c:
        return "refused"
    return f"{c['max']:.4f} / {c['mean']:.4f}"


def report(res: dict, p: dict, columns: int | None = None) -> str:
    lines = ["# The speed/accuracy trade, measured", "",
             "Every number is against the scene's **reference**: the soft engine at the paper's "
             f"model with soft.dt = {p['ref_dt']:g}. "
             "Systematic: flow - flow_ref ± sqrt(se^2 + se_ref^2) and z; statistical: the "
             "point's block standard error (10 blocks), and that error scaled to 1000 cycles "
             "(se x sqrt(cycles / 1000)). Profile: count-weighted RMS of v(z) - v_ref(z) and "
             "chi^2/dof of the differences in combined errors (~1 when they agree), over the "
             "strata both have. e_n: head-on collision of two unit grains in a two-grain run, "
             "largest |e - e_exact| over impact speeds 0.3, 1, 3 and 8 contact phases / largest "
             "|phase-averaged error| (exact: the ODE, sawflow._core.binary_collision). Closure: "
             "mean |d(K+U) - (W - D)| per cycle over the mean |W_base| per cycle. Cost: the "
             "run's wall seconds per 1000 cycles (equilibration included) on a shared machine.",
             ""]
    if columns is not None:
        lines += [f"(A narrow box of {columns} grains per layer: a test run, not the paper's "
                  "scenes.)", ""]
    for key, sc in res["scenes"].items():
        h, s, f = key
        sp = next(x for x in p["scenes"] if (x["h"], x["s"], x["f"]) == key)
        lines += [f"## h = {h}, s = {s}, f = {f:g}", ""]
        if sc.get("failed_reference"):
            lines += [f"The reference failed: {sc['failed_reference']}", ""]
            continue
        ref = sc["reference"]
        conv = sc["convergence"]
        text = (f"Reference: {sp['ref_cycles']} cycles after {sp['equilibration']}, flow "
                f"{xc.pm(ref['flow'], ref['flow_err'], 4)}, {len(ref['v'])} strata, "
                f"{sc['ref_cost']:.0f} s per 1000 cycles. ")
        if conv is not None:
            c = conv["cmp"]
            text += (f"Converged in dt: halving dt from {2 * p['ref_dt']:g} to {p['ref_dt']:g} "
                     f"changes the flow by {_fmt(-c['d_flow'], 4)} ± {c['d_flow_err']:.4f} "
                     f"(z = {-c['z']:+.1f}) and the profile by RMS {c['profile_rms']:.4f} "
                     f"(chi^2/dof = {c['profile_chi2']:.2f}): "
                     + ("within the statistical error." if abs(c["z"]) < 2 and
                        c["profile_chi2"] < 2 else "NOT within the statistical error."))
        else:
            text += "No run at twice its dt to check its convergence."
        text += (f" The engine's stated dt limit for this scene: {sc['max_stable_dt']:.5g}.")
        lines += [text, ""]
        rows = []
        for r in sc["rows"]:
            if "failed" in r:
                # a refused scene (ValueError: out of range, above the stated dt limit) or a run
                # stopped by the engine (RuntimeError: a blow-up, an event storm)
                what = ("refused" if r["failed"].startswith("ValueError") else
                        "blew up" if r["knob"] == "dt" else "failed")
                rows.append([r["knob"], r["label"], what,
                             r["failed"].replace("|", "/")[:90], *["-"] * 7])
                continue
            st, c = r["stats"], r["cmp"]
            prof = (f"{c['profile_rms']:.4f} / {c['profile_chi2']:.2f}" if c["strata"] else "-")
            rows.append([r["knob"], r["label"], f"{r['wall']:.0f} ({r['cost']:.0f})",
                         xc.pm(st["flow"], st["flow_err"], 4),
                         f"{_fmt(c['d_flow'], 4)} ± {c['d_flow_err']:.4f} ({c['z']:+.1f})",
                         f"{st['flow_err'] * math.sqrt(st['cycles'] / 1000):.4f}",
                         prof, _fmt(c["profile_stat"], 4, sign=False), _coll_text(r["collision"]),
                         f"{st['closure']:.2e}", str(st["cycles"])])
        lines.append(xc.markdown_table(
            ["knob", "value", "wall s (per 1000 cycles)", "flow ± s.e.",
             "systematic: flow - ref ± comb. (z)", "s.e. at 1000 cycles",
             "profile RMS diff / chi2", "profile s.e. (RMS)", "e_n max / mean err", "closure",
             "cycles"], rows))
        if "surface" in sc:
            c = sc["surface"]
            lines += ["", f"Hard engine, segments against disks: flow {_fmt(c['d_flow'], 4)} ± "
                      f"{c['d_flow_err']:.4f} (z = {c['z']:+.1f}), profile RMS "
                      f"{c['profile_rms']:.4f} (chi^2/dof = {c['profile_chi2']:.2f})."]
        if sc.get("cycles"):
            lines += ["", f"### Cycles (the paper's protocol, no equilibration: the first n "
                      f"cycles of a {sc['long_cycles']}-cycle run at dt = 0.005, 10 blocks)", ""]
            rb = sc["blocking"]
            crow = []
            for c in sc["cycles"]:
                st, cm = c["stats"], c["cmp"]
                expected = rb["se_opt"] * math.sqrt(rb["n"] / c["n"])
                crow.append([c["n"], f"{c['cost']:.0f}", xc.pm(st["flow"], st["flow_err"], 4),
                             f"{expected:.4f}",
                             f"{_fmt(cm['d_flow'], 4)} ± {cm['d_flow_err']:.4f} ({cm['z']:+.1f})",
                             f"{cm['profile_rms']:.4f} / {cm['profile_chi2']:.2f}"])
            lines.append(xc.markdown_table(
                ["cycles n", "wall s", "flow ± 10-block s.e.", "s.e. expected (reblocked)",
                 "flow - ref ± comb. (z)", "profile RMS diff / chi2"], crow))
            tr = ", ".join(f"first {n}: {_fmt(d, 4)}" for n, d in sc["transient"])
            lines += ["", f"Start-up bias (mean flow of the first cycles of the run without "
                      f"equilibration, minus the reference): {tr}."]
            lines += ["", _blocking_text(rb, sp)]
        lines.append("")
    lines += ["## Verdicts", ""] + verdicts(res, p) + [""]
    return "\n".join(lines)


def preset_text(res: dict, model: dict) -> str:
    """The presets of sawflow.scene.PRESETS on each scene, from this run's measurements: the
    cost (the dt row's wall seconds per 1000 cycles times cycles + equilibration), the
    statistical error of the flow (the reblocked s.e. of the long run scaled to the preset's
    cycles: the correlation time is taken as dt's), the systematic error of its dt against the
    reference (the dt row), its ledger closure and e_n error."""
    from sawflow.scene import PRESETS as SCENE_PRESETS

    rows = []
    for key, sc in res["scenes"].items():
        if sc.get("failed_reference") or "blocking" not in sc:
            continue
        rb = sc["blocking"]
        by_dt = {_dt_of(r["label"]): r for r in sc["rows"]
                 if r["knob"] == "dt" and "failed" not in r}
        for name, keys in SCENE_PRESETS.items():
            dt, n = keys["soft.dt"], keys["measure.cycles"]
            eq, blocks = keys["measure.equilibration"], keys["measure.blocks"]
            r = next((v for d, v in by_dt.items() if math.isclose(d, dt)), None)
            if r is None:
                rows.append([*key[:2], f"{key[2]:g}", name, f"dt = {dt:g} not measured",
                             *["-"] * 5])
                continue
            steps = (n + eq) * math.ceil(1.0 / key[2] / dt)
            cost = model["soft"] * r["stats"]["grains"] * steps
            stat = rb["se_opt"] * math.sqrt(rb["n"] / n)
            c = r["cmp"]
            sysv = ("0 (the reference's dt)" if "reference" in r["label"] else
                    f"{_fmt(c['d_flow'], 4)} ± {c['d_flow_err']:.4f} ({c['z']:+.1f})")
            rows.append([*key[:2], f"{key[2]:g}", name, f"{cost:.0f}", f"{stat:.4f}", sysv,
                         f"{r['stats']['closure']:.1e}", _coll_text(r["collision"]),
                         f"{n // blocks} ({n / blocks / rb['g']:.0f} g)"])
    return ("## The presets on these scenes (sawflow.scene.PRESETS)\n\nCost: its grain-steps "
            "(cycles + equilibration) at the median wall time per grain-step of this run's soft "
            "points (the rows' own times scatter by 2x on the shared machine); statistical error: "
            "the reblocked s.e. of the long run scaled to its cycles; systematic: its dt's row "
            "against the reference; block length in cycles and in units of the statistical "
            "inefficiency g.\n\n" + xc.markdown_table(
                ["h", "s", "f", "preset", "wall s", "flow s.e.", "systematic (dt): flow - ref (z)",
                 "closure", "e_n max / mean err", "block length"], rows) + "\n")


def _cost_text(args, model: dict) -> str:
    lines = ["## Cost", "",
             f"`python validation/speed_accuracy.py --preset {args.preset} --workers "
             f"{args.workers}`: the points' wall times add up to {model['total']:.0f} s "
             f"({model['total'] / max(args.workers, 1) / 60:.1f} min on {args.workers} "
             f"worker(s) if evenly shared). Measured: the soft engine "
             f"{model['soft'] * 1e9:.0f} ns per grain-step (median), the hard engine "
             + ", ".join(f"{v * 1e6:.1f} µs per grain and time unit at h = {h}"
                         for h, v in sorted(model["hard"].items())) + "."]
    columns = args.columns or 90
    for name in PRESETS:
        if name != args.preset and name != "tiny":
            est = estimate_cost(PRESETS[name], model, columns)
            lines.append(f"At these costs the {name} preset would take about {est / 3600:.1f} "
                         f"h of one core ({est / 3600 / max(args.workers, 1):.1f} h on "
                         f"{args.workers} worker(s)).")
    return "\n".join(lines) + "\n"


def _blocking_text(rb: dict, sp: dict) -> str:
    tau = (rb["g"] - 1.0) / 2.0
    text = (f"Reblocking (Flyvbjerg-Petersen, pyblock) of the per-cycle flow, cycles "
            f"{sp['equilibration']}..{sp['equilibration'] + rb['n']}: naive s.e. "
            f"{rb['se_naive']:.5f}, reblocked {rb['se_opt']:.5f} ± {rb['se_opt_err']:.5f} at "
            f"block length {rb['block']}" + ("" if rb["optimal_found"] else
                                               " (no plateau found: the largest level)")
            + f"; statistical inefficiency g = {rb['g']:.2f} cycles, integrated correlation time "
            f"{tau:.2f} cycles. ")
    ok = rb["g"] * 10 <= 100
    text += (f"Blocks of 100 cycles are {'' if ok else 'not '}long against the correlation time "
             f"(100 / g = {100 / rb['g']:.0f}; adjacent block means then correlate by about "
             f"tau / b = {max(rb['g'] - 1, 0) / 2 / 100:.1%}). The 10-block s.e. of windows of "
             f"10 b cycles over the reblocked s.e. for that length (mean over the windows ± "
             f"its s.e., which includes the reblocked s.e.'s own error, common to all rows; "
             f"independent blocks give {C4_10:.2f}, one window scatters by "
             f"±{1 / math.sqrt(2 * (BLOCKS - 1)):.0%}):")
    # the shortest b from which no checked ratio is below C4_10 by more than 2 s.e. (an error
    # bar too small is the danger); ratios above it say the reblocked s.e. is low
    unbiased = None
    for i, c in enumerate(rb["checks"]):
        rest = [x for x in rb["checks"][i:] if math.isfinite(x["sem"])]
        if rest and all(x["mean"] >= C4_10 - 2 * x["sem"] for x in rest):
            unbiased = c["b"]
            break
    high = [c["b"] for c in rb["checks"] if math.isfinite(c["sem"])
            and c["mean"] > C4_10 + 2 * c["sem"]]
    rows = [[c["b"], c["b"] * BLOCKS, c["windows"],
             f"{c['mean']:.2f}" + (f" ± {c['sem']:.2f}" if math.isfinite(c["sem"]) else "")]
            for c in rb["checks"]]
    return text + "\n\n" + xc.markdown_table(
        ["block length b (cycles)", "window (cycles)", "windows", "10-block s.e. / reblocked"],
        rows) + "\n\n" + (f"Not too small (no ratio below {C4_10:.2f} by 2 s.e.) from blocks "
                          f"of {unbiased} cycles ({unbiased / rb['g']:.1f} g) on: 10 blocks of "
                          "100 cycles are enough here, with a factor "
                          f"{100 / unbiased:.0f} to spare in block length."
                          if unbiased is not None else
                          "No block length checked gives a 10-block error bar that is not too "
                          "small.") + (
        f" Ratios above {C4_10:.2f} by more than 2 s.e. (b = "
        + ", ".join(str(b) for b in high) + "): the 10-block error bar is the larger there, so "
        "the reblocked s.e. may be low (correlations longer than its plateau)." if high else "")


def verdicts(res: dict, p: dict) -> list[str]:
    out = []
    for key, sc in res["scenes"].items():
        if sc.get("failed_reference"):
            continue
        h, s, f = key
        ok_dt = [r for r in sc["rows"] if r["knob"] == "dt" and "failed" not in r]
        bad_dt = [r for r in sc["rows"] if r["knob"] == "dt" and "failed" in r]
        sig = [r for r in ok_dt if abs(r["cmp"]["z"]) >= 2 or r["cmp"]["profile_chi2"] >= 2]
        largest = max((_dt_of(r["label"]) for r in ok_dt), default=math.nan)
        txt = (f"- h = {h}, s = {s}, f = {f:g}: dt runs up to {largest:g}"
               + (f"; {', '.join(r['label'] for r in bad_dt)} blew up or were refused"
                  if bad_dt else "")
               + "; systematic flow or profile error at 2 s.e. for "
               + (", ".join(r["label"] for r in sig) if sig else "no dt") + ". ")
        for r in sc["rows"]:
            if r["knob"] in ("law", "hard") and "failed" not in r:
                txt += (f"{r['label']}: flow {_fmt(r['cmp']['d_flow'], 4)} (z = "
                        f"{r['cmp']['z']:+.1f})"
                        + (f" at {r['cost'] / sc['paper_cost']:.1f}x the paper's cost per cycle"
                           if sc.get("paper_cost") else "") + "; ")
        if "blocking" in sc:
            txt += f"g = {sc['blocking']['g']:.1f} cycles."
        out.append(txt)
    return out


# ---- the figure -------------------------------------------------------------------------------

def _short(key: tuple) -> str:
    return f"h = {key[0]}, s = {key[1]}, f = {key[2]:g}"


def _dt_axis(ax, p: dict) -> None:
    """A log dt axis with the preset's values as its ticks."""
    from matplotlib.ticker import NullFormatter

    ax.set_xscale("log")
    ticks = sorted(set(p["dts"]) | {p["ref_dt"], PAPER_DT})
    ax.set_xticks(ticks, [f"{t:g}" for t in ticks], fontsize=6, rotation=45)
    ax.xaxis.set_minor_formatter(NullFormatter())


def figure(res: dict, p: dict, path: str) -> None:
    fig = plots.new_figure(figsize=(13.0, 7.5), layout="constrained")
    axes = [fig.add_subplot(2, 3, i + 1) for i in range(6)]
    keys = [k for k, sc in res["scenes"].items() if not sc.get("failed_reference")]
    markers = {"dt": "o", "law": "s", "hard": "^"}
    ax = axes[0]
    for i, key in enumerate(keys):
        sc = res["scenes"][key]
        for r in sc["rows"]:
            if "failed" in r:
                continue
            c = r["cmp"]
            ax.errorbar([abs(c["d_flow"])], [r["cost"]], xerr=[c["d_flow_err"]],
                        fmt=markers[r["knob"]], color=f"C{i}", ms=5, capsize=2, alpha=0.8)
            label = (r["label"].replace(" (reference)", "")
                     .replace("hard, matched, base ", "hard ").replace("lambda", "λ"))
            ax.annotate(label, (abs(c["d_flow"]), r["cost"]), fontsize=5,
                        xytext=(3, 2), textcoords="offset points")
    ax.set_yscale("log")
    ax.set_xlabel("|flow − flow_ref| (bar: combined s.e.)")
    ax.set_ylabel("wall s per 1000 cycles")
    ax.set_title("cost against systematic flow error\n(o dt, □ law, △ hard; colour: scene)",
                 fontsize=8)

    ax = axes[1]
    for i, key in enumerate(keys):
        sc = res["scenes"][key]
        ref = sc["reference"]
        pts = [(_dt_of(r["label"]), r["stats"]) for r in sc["rows"]
               if r["knob"] == "dt" and "failed" not in r]
        bad = [_dt_of(r["label"]) for r in sc["rows"] if r["knob"] == "dt" and "failed" in r]
        ax.axhspan(ref["flow"] - ref["flow_err"], ref["flow"] + ref["flow_err"], color=f"C{i}",
                   alpha=0.15, lw=0)
        ax.errorbar([d for d, _ in pts], [s["flow"] for _, s in pts],
                    yerr=[s["flow_err"] for _, s in pts], fmt="o-", color=f"C{i}", capsize=2,
                    label=f"h = {key[0]}, s = {key[1]}, f = {key[2]:g}")
        if bad:
            ax.plot(bad, [ref["flow"]] * len(bad), "x", color=f"C{i}", ms=9, mew=2)
        ax.axvline(sc["max_stable_dt"], color=f"C{i}", ls=":", lw=0.8)
    ax.axvline(PAPER_DT, color="0.5", ls="--", lw=0.8)
    _dt_axis(ax, p)
    ax.set_xlabel("soft.dt (x: blew up or refused; dotted: stated limit; dashed: paper)")
    ax.set_ylabel(FLOW_LABEL)
    ax.set_title("flow against dt (band: reference ± s.e.)", fontsize=8)
    ax.legend(fontsize=6)

    ax = axes[2]
    for i, key in enumerate(keys):
        sc = res["scenes"][key]
        pts = [(_dt_of(r["label"]), r["stats"]["closure"]) for r in sc["rows"]
               if r["knob"] == "dt" and "failed" not in r]
        ax.plot([d for d, _ in pts], [c for _, c in pts], "o-", color=f"C{i}", ms=4,
                label=f"closure, {_short(key)}")
    cl = sorted((k[2], v) for k, v in res["collision"].items()
                if k[0] == "wca" and k[1] == 1.0 and k[3] == "soft" and "max" in v)
    if cl:
        ax.plot([d for d, _ in cl], [v["max"] for _, v in cl], "k^--", ms=4,
                label="e_n: max |error|")
        ax.plot([d for d, _ in cl], [max(v["mean"], 1e-6) for _, v in cl], "kv:", ms=4,
                label="e_n: |phase mean error|")
    _dt_axis(ax, p)
    ax.set_yscale("log")
    ax.set_xlabel("soft.dt")
    ax.set_title("ledger closure and e_n error (WCA)", fontsize=8)
    ax.legend(fontsize=6)

    ax = axes[3]
    for i, key in enumerate(keys):
        sc = res["scenes"][key]
        if not sc.get("cycles"):
            continue
        rb = sc["blocking"]
        ns = np.array([c["n"] for c in sc["cycles"]], dtype=float)
        ax.plot(ns, [c["stats"]["flow_err"] for c in sc["cycles"]], "o", color=f"C{i}",
                label=f"10-block s.e., {_short(key)}")
        ax.plot(ns, rb["se_opt"] * np.sqrt(rb["n"] / ns), "-", color=f"C{i}", lw=0.8,
                label="reblocked, ∝ 1/√n")
        ax.plot(ns, [abs(c["cmp"]["d_flow"]) for c in sc["cycles"]], "+", color=f"C{i}", ms=8,
                label="|flow − ref|")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("measured cycles (paper's protocol, no equilibration)")
    ax.set_ylabel("flow error")
    ax.set_title("statistical error against cycles (cost ∝ cycles)", fontsize=8)
    ax.legend(fontsize=6)

    ax = axes[4]
    for i, key in enumerate(keys):
        sc = res["scenes"][key]
        if "blocking" not in sc:
            continue
        lv = sc["blocking"]["levels"]
        ax.errorbar([b for b, _, _ in lv], [s for _, s, _ in lv], yerr=[e for *_, e in lv],
                    fmt="o-", color=f"C{i}", ms=3, capsize=2, label=_short(key))
        ax.axvline(sc["blocking"]["block"], color=f"C{i}", ls=":", lw=0.8)
    ax.axvline(100, color="0.5", ls="--", lw=0.8)
    ax.set_xscale("log", base=2)
    ax.set_xlabel("block length (cycles; dashed: the paper's 100, dotted: optimal)")
    ax.set_ylabel("s.e. of the mean flow")
    ax.set_title("reblocking of the per-cycle flow (long run)", fontsize=8)
    ax.legend(fontsize=6)

    ax = axes[5]
    if keys:
        key = max(keys, key=lambda k: len(res["scenes"][k]["reference"]["v"]))
        sc = res["scenes"][key]
        ref = sc["reference"]
        ax.errorbar(ref["z"], ref["v"], yerr=ref["v_err"], fmt="k-", capsize=2,
                    label="reference")
        ok = [r for r in sc["rows"] if "failed" not in r and r["knob"] in ("dt", "law", "hard")
              and "reference" not in r["label"]]
        dts = [r for r in ok if r["knob"] == "dt"]
        show = [r for r in dts if "paper" in r["label"]] + dts[-1:] + \
            [r for r in ok if r["knob"] != "dt"]
        for j, r in enumerate(show):
            st = r["stats"]
            ax.errorbar(st["z"] + 0.05 * (j + 1), st["v"], yerr=st["v_err"], fmt=".-",
                        color=f"C{j}", capsize=1, lw=0.8, label=r["label"].replace("lambda", "λ"))
        ax.axhline(0, color="0.6", lw=0.6)
        ax.set_xlabel("z (height above the valleys)")
        ax.set_ylabel("v(z)")
        ax.set_title(f"profiles, h = {key[0]}, s = {key[1]}, f = {key[2]:g}", fontsize=8)
        ax.legend(fontsize=5)
    plots.save_figure(fig, path, dpi=90)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    xc.add_run_options(ap, PRESETS, "validation-runs/speed-accuracy")
    args = ap.parse_args(argv)
    p = PRESETS[args.preset]
    os.makedirs(args.output, exist_ok=True)
    with xc.dask_client(args.workers, args.scheduler) as client:
        done = run_all(p, args.output, client, args.progress, args.columns)
    res = analyse(done, p)
    model = cost_model(done)
    text = report(res, p, args.columns)
    text += "\n" + preset_text(res, model) + "\n" + _cost_text(args, model)
    xc.write_report(text, args.output, "speed_accuracy")
    figure(res, p, os.path.join(args.output, "speed_accuracy.png"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
