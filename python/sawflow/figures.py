"""The figures of Levanon & Rapaport, PRE 64, 011304 (2001), each from the sweep it needs.

    sawflow figure fig2 -d DIR [--preset paper|quick] [-o FIG.png]
    sawflow figure all -d DIR [--preset paper|quick]        (the whole set, one pool of points)

runs (or reuses: a finished point is never run again) the figure's sweep in ``DIR/<name>/`` and
draws it (default ``DIR/<name>.png``). Figures share points (fig4's f = 0.5 column holds fig2's
h = 4 and fig3's h = 10 points, fig5 and fig6 share their f = 0.5 points with fig4, fig1 is a
point of fig4 and fig5): a point finished in a sibling figure's directory under the same DIR is
placed into this figure's (a hard link, else a copy; ``sawflow.sweeps.place_finished``) instead
of being run again, so the order of the commands does not matter. ``figure all`` runs every
figure's points as one pool on one Dask client, each distinct point once and longest first
(one tail instead of six), places each finished point into every figure directory that needs
it, and leaves each ``DIR/<name>/`` exactly as ``sawflow figure <name>`` would (which then
reruns nothing). In Python: ``make_figure(name, directory, preset)``,
``make_figures(names, directory, preset)`` (None: all six), ``figure_sweep(name, preset)``
(the :class:`sawflow.Sweep`), ``draw(name, dataset, directory)``.

fig1  snapshot of part of an s = 40 system (h = 8, f = 0.5) at the base's lowest point (the
      final frame of a run: cycles end at lowest points), one arrow per stratum
fig2  contour map of the overall flow over f and s, h = 4
fig3  the same, h = 10
fig4  contour map over h and s, f = 0.5
fig5  stratified profiles v(z), h = 8, for several (f, s)
fig6  the same, h = 12

Maps: solid contours for v > 0, dashed for v < 0, a thick zero contour, interval 0.013 (the
paper's), the sampled points drawn (filled where |v| > 2 standard errors), failed points
marked with a red cross and masked (never contoured over). Profiles: error bars are the
standard errors of the block means. Every title names the engine, the scene, the cycles and
blocks per point. Nothing is tuned: the model's defaults are the paper's values.

Presets (the scene is the paper's apart from the keys below; L = 90, 90 grains a layer):

========  ==========================================================  ==========================
figure    paper (1000 cycles, 10 blocks: the paper's protocol)         quick (200 cycles, 10 blocks)
========  ==========================================================  ==========================
fig1      h = 8, f = 0.5, s = 40                       (1 point)        the same      (1 point)
fig2      h = 4, f = 0.30 ... 0.70 step 0.05 x s = 5 ... 60 step 5     f = 0.3 ... 0.7 step 0.1 x
          (9 x 12 = 108 points)                                        s = 5 10 20 30 40 60 (30)
fig3      h = 10, the same grid                        (108 points)     the same          (30)
fig4      f = 0.5, h = 1 ... 16 step 1 x s = 5 ... 60 step 5 (192)     h = 1 2 4 8 12 16 x
                                                                       s = 5 10 20 30 40 60 (36)
fig5      h = 8, f = 0.4 0.5 0.6 x s = 10 20 30 40      (12 points)     f = 0.4 0.6 x
                                                                       s = 10 25 40 (6 points)
fig6      h = 12, the same                              (12 points)     the same       (6 points)
========  ==========================================================  ==========================

Estimated cost (``estimated_cpu_seconds``: grains x steps x 50 ns, a soft-engine grain-step
with the base's disks; a cycle holds ceil(1/(f dt)) steps, 400 at f = 0.5) in CPU seconds, wall
time about half of it on two cores; ``estimated_set_cpu_seconds`` counts a point shared by
several figures once, as ``figure all`` runs it (the paper set's repeats are 7 % of its
grain-steps: 433 figure points, 400 distinct; quick: 109 and 102, 4 %):

==============  =======  ======
figure          paper    quick
==============  =======  ======
fig1               14       3
fig2              840      47
fig3             2090     118
fig4             2940      93
fig5              180      18
fig6              270      27
six commands     6330     306   (paper: about 53 min on two cores; quick: about 2.6 min)
figure all       5870     295   (each distinct point once)
==============  =======  ======

Measured on this project's two-core machine (``sawflow figure figN -d DIR --preset quick``
for N = 1 ... 6 one after the other, LocalCluster with two workers, the cores shared with a
test run): 394 s of wall time in all (fig1 9, fig2 35, fig3 169, fig4 94, fig5 29, fig6 57 s).
Quick preset again, 2026-12-17, the cores shared with builds and C++ tests (so each point's
own time varied up to 3 times between runs): ``figure all`` 176-308 s (median of 4: 196 s),
the six commands 169-234 s (median of 3: 207 s); the workers' time inside points was 95-97 %
of their wall time for ``figure all`` and 84-87 % for the six commands (six tails and six
cluster starts). The paper preset with ``figure all`` (2026-12-17, nothing else running, on a
day the host ran the benchmarks 40-50 % slower than the day before): 3040 s of wall time, 400
points run and 33 placed from a sibling figure, the workers inside points 99.6 % of the time;
the points averaged 51.6 ns per grain-step (their own times summed to 6057 s), which is about
the 50 ns the estimate above assumes. Again later that day: 2794 s (47.6 ns per grain-step in
points), with datasets identical to the first run's to the last bit, and after the base loop's
vector parts, 2468 s (41.8 ns), the datasets again identical. With every layer in the soft
engine's spatial order (soft.spatial_order_grains = 1, the default since 38e1bff, 2026-12-17; other
trajectories, in rounding): 2192.5 s (the points' own times 0.884 of the previous run's;
validation/spatial_order.py --figures compares the two sets point by point).

The ``tiny`` preset (10 grains a layer in a box 10 wide, 4 cycles, 2 blocks, 2 x 2 grids) is
for tests only: it exercises every drawing path in seconds and measures nothing. Its grids
share points between figures as the paper's do (fig2 with fig4 at h = 4, f = 0.5; fig1 with
fig5).
"""

import os
import tomllib
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sawflow.plots import new_figure, plot_snapshot, save_figure
from sawflow.scene import Scene

__all__ = ["FIGURES", "PRESETS", "CONTOUR_INTERVAL", "FigureDef", "FigureSet", "figure_sweep",
           "figure_directory", "make_figure", "make_figures", "draw", "load_figure_sweep",
           "preset_of", "estimated_cpu_seconds", "estimated_set_cpu_seconds", "axis_label",
           "significant_sign"]

PRESETS = ("paper", "quick", "tiny")
CONTOUR_INTERVAL = 0.013        # the paper's contour interval (Fig. 2 caption), in sigma/tau
NS_PER_GRAIN_STEP = 50.0        # soft engine, sawtooth base of disks (bench/bench_soft)

# measure.cycles, measure.blocks per preset; tiny also shrinks the box (10 grains a layer).
_PROTOCOL = {"paper": {"measure.cycles": 1000, "measure.blocks": 10},
             "quick": {"measure.cycles": 200, "measure.blocks": 10},
             "tiny": {"measure.cycles": 4, "measure.blocks": 2,
                      "box.width": 10.0, "grains.columns": 10}}

F = "drive.frequency"
S = "base.teeth"
H = "grains.layers"

# Axis labels in the paper's reduced units: length sigma (the largest grain diameter), time
# tau = sqrt(m sigma^2 / epsilon) with m the mass of a unit-diameter grain.
_LABELS = {F: "f  (base frequency, 1/τ)",
           S: "s  (number of teeth across the width)",
           H: "h  (nominal layer thickness, grain layers)",
           "z": "z  (height above the tooth valleys, σ)"}
FLOW_LABEL = "overall flow v  (σ/τ)"
PROFILE_LABEL = "stratum flow v  (σ/τ)"


def axis_label(key: str) -> str:
    return _LABELS.get(key, key)


def _steps(values, lo, hi, step):
    n = int(round((hi - lo) / step)) + 1
    return [round(lo + i * step, 10) for i in range(n)] if values is None else values


@dataclass(frozen=True)
class FigureDef:
    """One figure: its kind, the scene keys it fixes, and its sweep axes per preset (for maps
    the first axis is the horizontal one, the second the vertical one)."""
    name: str
    kind: str                       # "map" | "profiles" | "snapshot"
    subject: str                    # what it shows, for titles and the report
    fixed: dict[str, Any]
    grids: dict[str, dict[str, list]]
    portion: float = 1.0 / 3.0      # snapshot: the share of the width shown
    tiny_fixed: dict[str, Any] = field(default_factory=dict)

    @property
    def number(self) -> int:
        return int(self.name[3:])

    def scene(self, preset: str) -> Scene:
        _check_preset(preset)
        fixed = {**self.fixed, **(self.tiny_fixed if preset == "tiny" else {})}
        return Scene().replace(**{**_PROTOCOL[preset], **fixed})

    def axes(self, preset: str) -> dict[str, list]:
        _check_preset(preset)
        return {k: list(v) for k, v in self.grids[preset].items()}


def _check_preset(preset: str) -> None:
    if preset not in PRESETS:
        raise ValueError(f"preset {preset!r}: expected one of {', '.join(PRESETS)}")


_PAPER_F = _steps(None, 0.30, 0.70, 0.05)
_PAPER_S = list(range(5, 61, 5))
_QUICK_F = [0.3, 0.4, 0.5, 0.6, 0.7]
_QUICK_S = [5, 10, 20, 30, 40, 60]
_TINY_F = [0.5, 0.6]    # f = 0.5: fig2 shares points with fig4, fig1 with fig5
_TINY_S = [2, 5]        # in a box 10 wide: teeth 5 and 2 grains wide

FIGURES: dict[str, FigureDef] = {
    "fig1": FigureDef("fig1", "snapshot", "snapshot at the base's lowest point",
                      {H: 8, F: 0.5},
                      {"paper": {S: [40]}, "quick": {S: [40]}, "tiny": {S: [5]}}),
    "fig2": FigureDef("fig2", "map", "overall flow over f and s", {H: 4},
                      {"paper": {F: _PAPER_F, S: _PAPER_S}, "quick": {F: _QUICK_F, S: _QUICK_S},
                       "tiny": {F: _TINY_F, S: _TINY_S}}),
    "fig3": FigureDef("fig3", "map", "overall flow over f and s", {H: 10},
                      {"paper": {F: _PAPER_F, S: _PAPER_S}, "quick": {F: _QUICK_F, S: _QUICK_S},
                       "tiny": {F: _TINY_F, S: _TINY_S}}),
    "fig4": FigureDef("fig4", "map", "overall flow over h and s", {F: 0.5},
                      {"paper": {H: list(range(1, 17)), S: _PAPER_S},
                       "quick": {H: [1, 2, 4, 8, 12, 16], S: _QUICK_S},
                       "tiny": {H: [1, 4], S: _TINY_S}}),
    "fig5": FigureDef("fig5", "profiles", "stratified flow profiles", {H: 8},
                      {"paper": {F: [0.4, 0.5, 0.6], S: [10, 20, 30, 40]},
                       "quick": {F: [0.4, 0.6], S: [10, 25, 40]},
                       "tiny": {F: _TINY_F, S: [2, 3, 5]}}),
    "fig6": FigureDef("fig6", "profiles", "stratified flow profiles", {H: 12},
                      {"paper": {F: [0.4, 0.5, 0.6], S: [10, 20, 30, 40]},
                       "quick": {F: [0.4, 0.6], S: [10, 25, 40]},
                       "tiny": {F: _TINY_F, S: [2, 3, 5]}}),
}


def _definition(name: str) -> FigureDef:
    if name not in FIGURES:
        raise ValueError(f"figure {name!r}: expected one of {', '.join(FIGURES)}")
    return FIGURES[name]


def figure_sweep(name: str, preset: str = "quick"):
    """The :class:`sawflow.Sweep` that figure ``name`` draws, for ``preset``."""
    import sawflow

    d = _definition(name)
    return sawflow.Sweep(d.scene(preset), axes=d.axes(preset), engine="soft")


def figure_directory(directory: str | os.PathLike, name: str) -> str:
    """Where figure ``name``'s sweep lives: ``DIR/<name>``, one sweep per figure."""
    _definition(name)
    return os.path.join(os.fspath(directory), name)


def estimated_cpu_seconds(name: str, preset: str,
                          ns_per_grain_step: float = NS_PER_GRAIN_STEP) -> float:
    """Grains x steps x cost of a grain-step, summed over the figure's points (equilibration
    included; ``sawflow.sweeps.point_cost``: a cycle at frequency f holds ceil(1/(f dt))
    steps). Points it shares with other figures count here too; ``estimated_set_cpu_seconds``
    counts each once."""
    return _cpu_seconds(figure_sweep(name, preset).expand(), ns_per_grain_step)


def estimated_set_cpu_seconds(names=None, preset: str = "quick",
                              ns_per_grain_step: float = NS_PER_GRAIN_STEP) -> float:
    """The same for figures ``names`` (None: all) run together: each distinct point once."""
    distinct = {}
    for name in _names(names):
        distinct.update((pt.digest, pt) for pt in figure_sweep(name, preset).expand())
    return _cpu_seconds(distinct.values(), ns_per_grain_step)


def _cpu_seconds(points, ns_per_grain_step: float) -> float:
    from sawflow.sweeps import point_cost

    return sum(point_cost(pt.scene, "soft") for pt in points) * ns_per_grain_step * 1e-9


def _names(names) -> list[str]:
    if names is None:
        return list(FIGURES)
    if isinstance(names, str):
        names = [names]
    out = []
    for name in names:
        if _definition(name).name not in out:
            out.append(name)
    if not out:
        raise ValueError("names: give at least one figure (or None for all of them)")
    return out


def load_figure_sweep(name: str, directory: str | os.PathLike):
    """The dataset of figure ``name``'s sweep in ``DIR/<name>`` (``sawflow.load_sweep``)."""
    import sawflow

    return sawflow.load_sweep(figure_directory(directory, name))


def preset_of(name: str, ds) -> str:
    """Which preset produced this dataset ("custom" when its sweep is none of them)."""
    import sawflow

    try:   # read back, so that a sweep written before a scene key existed still matches
        spec = sawflow.Sweep.from_toml_string(ds.attrs.get("sweep_toml", ""))
    except ValueError:
        return "custom"
    for preset in PRESETS:
        if figure_sweep(name, preset) == spec:
            return preset
    return "custom"


def _siblings(directory: str, name: str) -> list[str]:
    """The other figures' sweep directories under DIR that exist."""
    return [figure_directory(directory, other) for other in FIGURES
            if other != name and os.path.isdir(figure_directory(directory, other))]


def make_figure(name: str, directory: str | os.PathLike, preset: str = "quick",
                output: str | os.PathLike | None = None, client=None,
                progress: bool = True) -> str:
    """Run (or reuse) figure ``name``'s sweep in ``DIR/<name>`` and draw it to ``output``
    (default ``DIR/<name>.png``). A point finished in a sibling figure's directory under DIR
    is placed here, not run again. Returns the path written."""
    import sawflow

    spec = figure_sweep(name, preset)
    directory = os.fspath(directory)
    where = figure_directory(directory, name)
    ds = sawflow.sweep(spec, where, client=client, progress=progress,
                       reuse_from=_siblings(directory, name))
    output = os.fspath(output) if output is not None else os.path.join(directory, f"{name}.png")
    save_figure(draw(name, ds, where), output)
    return output


@dataclass
class FigureSet:
    """What :func:`make_figures` did. Counts of figure points (a point shared by two figures
    counts twice) unless said otherwise."""
    outputs: dict[str, str]         # figure -> the drawing written
    datasets: dict[str, Any]        # figure -> its sweep's dataset
    draw_errors: dict[str, str]     # figure -> why it could not be drawn (its points failed)
    points: int = 0                 # figure points in all
    distinct: int = 0               # distinct points (by digest) among them
    ran: int = 0                    # distinct points run now
    reused: int = 0                 # figure points placed from another figure's directory
    present: int = 0                # figure points already finished in their own directory
    failed: int = 0                 # figure points without a result (their error message)
    wall_seconds: float = 0.0

    def summary(self) -> str:
        return (f"{len(self.datasets)} figures, {self.points} figure points = {self.distinct} "
                f"distinct: {self.ran} run now, {self.reused} reused from another figure, "
                f"{self.present} already there; {self.failed} failed; "
                f"{self.wall_seconds:.1f} s wall time")


def make_figures(names=None, directory: str | os.PathLike = ".", preset: str = "quick",
                 client=None, progress: bool = True, checkpoint_seconds: float | None = None
                 ) -> FigureSet:
    """Figures ``names`` (None: all six) with every figure's points as ONE pool on one Dask
    client (``client`` as for ``sawflow.sweep``): each distinct point (by digest) runs once,
    longest first, in the first of its figures' directories, and is placed into every other
    one as it finishes (``sawflow.sweeps.place_finished``; points finished earlier in any
    figure directory under DIR are placed first). Then each figure's dataset is written as
    ``sawflow.sweep`` writes it and each figure is drawn to ``DIR/<name>.png``: every
    ``DIR/<name>/`` is exactly what ``make_figure(name, ...)`` leaves, so that one reruns
    nothing afterwards. A failed point (an error file) counts as done for every figure sharing
    it. A figure that cannot be drawn (fig1 of a failed run) is named in ``draw_errors``; the
    others are drawn."""
    import time

    from sawflow import sweeps

    started = time.perf_counter()
    names = _names(names)
    _check_preset(preset)
    directory = os.path.abspath(os.fspath(directory))
    if checkpoint_seconds is None:
        checkpoint_seconds = sweeps.CHECKPOINT_SECONDS
    result = FigureSet({}, {}, {})
    plans = {}
    for name in names:
        spec = figure_sweep(name, preset)
        where, points_dir = sweeps._prepare(spec, figure_directory(directory, name))
        points = spec.expand()
        plans[name] = (spec, where, points_dir, points)
        result.points += len(points)
        result.present += sum(pt.runnable and sweeps._finished(points_dir, pt.digest)
                              for pt in points)
    for name, (spec, where, points_dir, points) in plans.items():
        result.reused += sweeps._reuse(points, points_dir, _siblings(directory, name))

    # digest -> [(figure, points dir, point)] of the figures that still need it, in order
    needs: dict[str, list] = {}
    digests = set()
    for name, (spec, where, points_dir, points) in plans.items():
        for pt in points:
            digests.add(pt.digest)
            if pt.runnable and not sweeps._finished(points_dir, pt.digest):
                needs.setdefault(pt.digest, []).append((name, points_dir, pt))
    result.distinct = len(digests)
    jobs = []
    for digest, holders in needs.items():
        home, home_dir, pt = holders[0]
        also = [h[0] for h in holders[1:]]
        label = f"{home} {pt.label()}" + (f" (also {', '.join(also)})" if also else "")
        jobs.append(sweeps.PointJob(pt, "soft", home_dir, label))

    def finished(job, status):
        if status in ("ran", "failed"):
            result.ran += 1
        for _, points_dir, _ in needs[job.point.digest][1:]:
            result.reused += sweeps.place_finished(job.points_dir, points_dir, job.point.digest)

    lost: dict[str, str] = {}
    fresh: dict[str, dict] = {}
    bar = sweeps._bar(len(digests), len(digests) - len(jobs), progress, desc="figures")
    try:
        if jobs:
            with sweeps._dask_client(client) as c:
                sweeps.run_jobs(c, jobs, checkpoint_seconds, bar, progress, lost, fresh,
                                finished)
    finally:
        bar.close()

    for name, (spec, where, points_dir, points) in plans.items():
        ds = sweeps._write_dataset(spec, points, where, points_dir, lost, fresh)
        result.datasets[name] = ds
        result.failed += int(np.count_nonzero(np.asarray(ds["error"].values).astype(str) != ""))
        output = os.path.join(directory, f"{name}.png")
        try:
            save_figure(draw(name, ds, where), output)
        except (RuntimeError, ValueError) as exc:
            result.draw_errors[name] = f"{type(exc).__name__}: {exc}"
            continue
        result.outputs[name] = output
    result.wall_seconds = time.perf_counter() - started
    return result


# -- what the drawings and the report share -----------------------------------------------

def significant_sign(flow, err, k: float = 2.0):
    """+1 where flow - k err > 0, -1 where flow + k err < 0, 0 otherwise (and for NaN)."""
    flow = np.asarray(flow, dtype=np.float64)
    err = np.asarray(err, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        out = np.where(flow - k * err > 0, 1, np.where(flow + k * err < 0, -1, 0))
    return np.where(np.isfinite(flow) & np.isfinite(err), out, 0)


def failed_mask(ds) -> np.ndarray:
    """True where a point failed (its error message is not empty, or its flow is not finite);
    shaped like ``ds["flow"]``."""
    err = np.asarray(ds["error"].values).astype(str)
    return (err != "") | ~np.isfinite(np.asarray(ds["flow"].values, dtype=np.float64))


def point_scene(ds, directory: str | os.PathLike | None) -> Scene | None:
    """The full scene of the first successful point (from its run file), or None."""
    if directory is None or "run_file" not in ds:
        return None
    failed = failed_mask(ds).ravel()
    files = np.asarray(ds["run_file"].values).astype(str).ravel()
    from sawflow.io import load

    for rel, bad in zip(files, failed):
        path = os.path.join(os.fspath(directory), rel)
        if not bad and rel and os.path.exists(path):
            return load(path).scene
    return None


def _toml_value(ds, key: str):
    """A scene key's value from the dataset's sweep TOML (its base scene), if present."""
    try:
        doc = tomllib.loads(ds.attrs.get("sweep_toml", ""))
    except tomllib.TOMLDecodeError:
        return None
    for table in (doc, doc.get("sweep", {}).get("scene", {}), doc.get("scene", {})):
        node = table
        for part in key.split("."):
            node = node.get(part) if isinstance(node, dict) else None
        if node is not None and not isinstance(node, dict):
            return node
    return None


def scene_value(ds, key: str, scene: Scene | None):
    """A fixed scene key of a sweep: from a point's scene, else the sweep TOML, else the
    paper's default."""
    if scene is not None:
        node = scene
    else:
        found = _toml_value(ds, key)
        if found is not None:
            return found
        node = Scene()
    for part in key.split("."):
        node = getattr(node, part)
    return node


def protocol_text(ds, scene: Scene | None) -> str:
    """'soft engine, 200 cycles per point in 10 blocks' from the data."""
    engine = ds.attrs.get("engine", "?")
    ok = ~failed_mask(ds)
    cycles = _uniform(ds["cycles"].values[ok]) if "cycles" in ds and ok.any() else None
    if cycles is None:
        cycles = scene_value(ds, "measure.cycles", scene)
    blocks = _uniform(ds["blocks_used"].values[ok]) if "blocks_used" in ds and ok.any() else None
    if blocks is None:
        blocks = scene_value(ds, "measure.blocks", scene)
    return f"{engine} engine, {cycles} cycles per point in {blocks} blocks"


def _uniform(values):
    """The common value of an array (as an int where integral), or a 'a-b' range string."""
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if not len(v):
        return None
    lo, hi = float(v.min()), float(v.max())
    fmt = (lambda x: f"{int(x)}") if np.all(v == np.round(v)) else (lambda x: f"{x:g}")
    return fmt(lo) if lo == hi else f"{fmt(lo)}-{fmt(hi)}"


def _fmt(key: str, value) -> str:
    short = {F: "f", S: "s", H: "h"}.get(key, key)
    return f"{short} = {value:g}" if isinstance(value, (int, float, np.number)) else \
        f"{short} = {value}"


def draw(name: str, ds, directory: str | os.PathLike | None = None):
    """Figure ``name`` from its sweep's dataset. ``directory`` is the sweep's directory (its
    ``run_file`` paths are relative to it): fig1 needs it, the others read the exact scene
    from a point's run file when it is given.
    Returns a matplotlib Figure (Agg canvas)."""
    d = _definition(name)
    return {"map": _draw_map, "profiles": _draw_profiles, "snapshot": _draw_snapshot}[d.kind](
        d, ds, directory)


# -- maps (Figs. 2-4) ---------------------------------------------------------------------

def map_arrays(ds, xkey: str, ykey: str):
    """x, y coordinates and (y, x) arrays flow, err, failed of a two-axis sweep."""
    for key in (xkey, ykey):
        if key not in ds["flow"].dims:
            raise ValueError(f"the sweep has no axis {key!r} (its axes: "
                             f"{', '.join(map(str, ds['flow'].dims))})")
    if len(ds["flow"].dims) != 2:
        raise ValueError(f"a map needs a sweep over exactly two axes, not {ds['flow'].dims}")
    sub = ds[["flow", "flow_err", "error"]].transpose(ykey, xkey)
    x = np.asarray(ds[xkey].values, dtype=np.float64)
    y = np.asarray(ds[ykey].values, dtype=np.float64)
    flow = np.asarray(sub["flow"].values, dtype=np.float64)
    err = np.asarray(sub["flow_err"].values, dtype=np.float64)
    failed = failed_mask(sub)
    # the axes sorted (a sweep's axis may be given in any order)
    ix, iy = np.argsort(x), np.argsort(y)
    return x[ix], y[iy], flow[np.ix_(iy, ix)], err[np.ix_(iy, ix)], failed[np.ix_(iy, ix)]


def contour_levels(lo: float, hi: float, interval: float = CONTOUR_INTERVAL) -> np.ndarray:
    """Multiples of the interval strictly inside (lo, hi) (zero included when inside)."""
    k = np.arange(np.floor(lo / interval), np.ceil(hi / interval) + 1)
    levels = k * interval
    return levels[(levels > lo) & (levels < hi)]


def _draw_map(d: FigureDef, ds, directory):
    from matplotlib.lines import Line2D

    xkey, ykey = list(d.grids["paper"])
    x, y, flow, err, failed = map_arrays(ds, xkey, ykey)
    scene = point_scene(ds, directory)
    fixed = ", ".join(_fmt(k, scene_value(ds, k, scene)) for k in d.fixed)
    z = np.ma.masked_array(flow, mask=failed)

    fig = new_figure(figsize=(7.2, 6.4), layout="constrained")
    ax = fig.add_subplot()
    notes = []
    ok = ~failed
    can_contour = (len(x) >= 2 and len(y) >= 2 and ok.sum() >= 4
                   and np.ptp(flow[ok]) > 0)
    if can_contour:
        lo, hi = float(flow[ok].min()), float(flow[ok].max())
        X, Y = np.meshgrid(x, y)
        top = CONTOUR_INTERVAL * max(np.ceil(abs(lo) / CONTOUR_INTERVAL),
                                     np.ceil(abs(hi) / CONTOUR_INTERVAL), 1.0)
        bands = np.arange(np.floor(lo / CONTOUR_INTERVAL),
                          np.ceil(hi / CONTOUR_INTERVAL) + 1) * CONTOUR_INTERVAL
        if len(bands) >= 2:
            filled = ax.contourf(X, Y, z, levels=bands, cmap="RdBu_r", vmin=-top, vmax=top,
                                 alpha=0.55)
            cb = fig.colorbar(filled, ax=ax, shrink=0.85)
            cb.set_label(FLOW_LABEL)
        levels = contour_levels(lo, hi)
        neg, pos = levels[levels < 0], levels[levels > 0]
        if len(neg):
            ax.contour(X, Y, z, levels=neg, colors="k", linewidths=0.9, linestyles="dashed")
        if len(pos):
            ax.contour(X, Y, z, levels=pos, colors="k", linewidths=0.9, linestyles="solid")
        if lo < 0.0 < hi:
            ax.contour(X, Y, z, levels=[0.0], colors="k", linewidths=2.4, linestyles="solid")
        else:
            notes.append("no zero contour: every measured flow has the same sign")
    else:
        notes.append("too few successful points to draw contours")

    sign = significant_sign(flow, err)
    X, Y = np.meshgrid(x, y)
    sig = ok & (sign != 0)
    weak = ok & (sign == 0)
    ax.plot(X[sig], Y[sig], ls="none", marker="o", ms=4.5, color="k")
    ax.plot(X[weak], Y[weak], ls="none", marker="o", ms=4.5, mfc="white", mec="k", mew=0.9)
    if failed.any():
        ax.plot(X[failed], Y[failed], ls="none", marker="x", ms=9, mew=2.2, color="tab:red")
    ax.set_xlabel(axis_label(xkey))
    ax.set_ylabel(axis_label(ykey))
    pad_x = 0.03 * (np.ptp(x) or 1.0)
    pad_y = 0.03 * (np.ptp(y) or 1.0)
    ax.set_xlim(x.min() - pad_x, x.max() + pad_x)
    ax.set_ylim(y.min() - pad_y, y.max() + pad_y)

    proxies = [Line2D([], [], color="k", lw=0.9, ls="solid", label="v > 0"),
               Line2D([], [], color="k", lw=0.9, ls="dashed", label="v < 0"),
               Line2D([], [], color="k", lw=2.4, label="v = 0"),
               Line2D([], [], color="k", ls="none", marker="o", ms=4.5,
                      label="point, |v| > 2 s.e."),
               Line2D([], [], ls="none", marker="o", ms=4.5, mfc="white", mec="k",
                      label="point, |v| ≤ 2 s.e.")]
    if failed.any():
        proxies.append(Line2D([], [], ls="none", marker="x", ms=8, mew=2, color="tab:red",
                              label=f"failed ({int(failed.sum())}, masked)"))
    ax.legend(handles=proxies, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=3,
              fontsize=8, frameon=False)
    title = (f"Fig. {d.number}: {d.subject}, {fixed}\n{protocol_text(ds, scene)}\n"
             f"contour interval {CONTOUR_INTERVAL:g} σ/τ; s.e. = standard error of the block means")
    if notes:
        title += "\n(" + "; ".join(notes) + ")"
    ax.set_title(title, fontsize=9)
    return fig


# -- profiles (Figs. 5, 6) ----------------------------------------------------------------

def profile_points(ds):
    """[(f, s, z, v, err, flow, flow_err, error message)] for every point of a profile sweep,
    z cut at the point's top stratum."""
    out = []
    zc = np.asarray(ds["z"].values, dtype=np.float64)
    for f in sorted(np.asarray(ds[F].values)):
        for s in sorted(np.asarray(ds[S].values)):
            point = ds.sel({F: f, S: s})
            bad = bool(failed_mask(point))
            v = np.asarray(point["profile_velocity"].values, dtype=np.float64)
            e = np.asarray(point["profile_error"].values, dtype=np.float64)
            keep = np.isfinite(v) & (not bad)
            msg = (str(point["error"].values) or "no result") if bad else ""
            out.append((float(f), int(s), zc[keep], v[keep], e[keep],
                        float(point["flow"]), float(point["flow_err"]), msg))
    return out


def _draw_profiles(d: FigureDef, ds, directory):
    import matplotlib

    points = profile_points(ds)
    freqs = sorted({p[0] for p in points})
    teeth = sorted({p[1] for p in points})
    scene = point_scene(ds, directory)
    fixed = ", ".join(_fmt(k, scene_value(ds, k, scene)) for k in d.fixed)
    stratum = scene_value(ds, "measure.stratum", scene)
    cmap = matplotlib.colormaps["viridis"]
    colours = {s: cmap(0.9 * i / max(len(teeth) - 1, 1)) for i, s in enumerate(teeth)}
    markers = "osD^v<>p"

    fig = new_figure(figsize=(4.2 * len(freqs) + 0.6, 5.0), layout="constrained")
    axes = fig.subplots(1, len(freqs), sharey=True, squeeze=False)[0]
    zmax = 0.0
    for ax, f in zip(axes, freqs):
        ax.axhline(0.0, color="0.6", lw=0.8, zorder=0)
        for i, (pf, s, zc, v, e, flow, flow_err, msg) in enumerate(
                [p for p in points if p[0] == f]):
            if msg:
                ax.plot([], [], ls="none", marker="x", color="tab:red", mew=2,
                        label=f"s = {s}: FAILED ({msg[:40]})")
                continue
            zmax = max(zmax, float(zc.max()) if len(zc) else 0.0)
            ax.errorbar(zc, v, yerr=e, marker=markers[teeth.index(s) % len(markers)], ms=4,
                        capsize=2.5, lw=1.3, color=colours[s],
                        label=f"s = {s}  (flow {flow:+.3f} ± {flow_err:.3f})")
        ax.set_title(f"f = {f:g}", fontsize=10)
        ax.set_xlabel(axis_label("z"))
        ax.legend(fontsize=7.5, loc="best")
    for ax in axes:
        ax.set_xlim(0.0, zmax + 0.5 * stratum)
    axes[0].set_ylabel(PROFILE_LABEL)
    fig.suptitle(f"Fig. {d.number}: {d.subject} v(z), {fixed}; strata {stratum:g} thick\n"
                 f"{protocol_text(ds, scene)}; error bars: standard error of the block means",
                 fontsize=9.5)
    return fig


# -- snapshot (Fig. 1) --------------------------------------------------------------------

def _draw_snapshot(d: FigureDef, ds, directory):
    from sawflow.io import load

    if directory is None:
        raise ValueError("fig1 draws a run file: give the figures' directory")
    failed = failed_mask(ds).ravel()
    files = np.asarray(ds["run_file"].values).astype(str).ravel()
    if failed[0]:
        raise RuntimeError(f"fig1: its run failed ({np.asarray(ds['error'].values).ravel()[0]})")
    result = load(os.path.join(os.fspath(directory), files[0]))
    sc = result.scene
    width = sc.box.width
    fig = plot_snapshot(result, portion=(0.0, d.portion * width))
    ax = fig.axes[0]
    ax.set_title("")
    # a figure as tall as the equal-aspect axes need (constrained layout leaves wide bands)
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    fig.set_layout_engine(None)
    inches, left, right = 12.0, 0.7, 0.15          # figure width and margins
    height = (inches - left - right) * (y1 - y0) / (x1 - x0) + 1.35
    fig.set_size_inches(inches, height)
    fig.subplots_adjust(left=left / inches, right=1 - right / inches, bottom=0.55 / height,
                        top=1 - 0.8 / height)
    ax.set_xlabel("x  (σ)")
    ax.set_ylabel("y  (σ)")
    lowest = abs(result.base_offset + sc.drive.amplitude) <= 1e-9 * max(sc.drive.amplitude, 1.0)
    where = ("the base at its lowest point" if lowest else "the base NOT at its lowest point")
    fig.suptitle(
        f"Fig. 1: part (x < {d.portion * width:g} of the width {width:g}) of an s = "
        f"{sc.base.teeth} system, h = {sc.grains.layers}, f = {sc.drive.frequency:g}; final "
        f"frame, t = {result.time:.5g}, {where} (y_b = {result.base_offset:+.3f}, A = "
        f"{sc.drive.amplitude:g})\narrows: stratum flow v over the run, one per stratum "
        f"{sc.measure.stratum:g} thick (blue > 0, red < 0)\n{result.engine} engine, "
        f"{len(result.cycles['flow'])} cycles in {result.blocks_used} blocks; overall flow "
        f"{result.flow:+.4f} ± {result.flow_err:.4f} σ/τ (standard error of the block means)",
        fontsize=9, y=0.995, va="top")
    return fig


def snapshot_result(ds, directory):
    """fig1's run (a :class:`sawflow.Result`), for the report."""
    from sawflow.io import load

    files = np.asarray(ds["run_file"].values).astype(str).ravel()
    return load(os.path.join(os.fspath(directory), files[0]))
