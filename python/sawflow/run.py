"""The run driver: scene in, Result (and optionally a run file) out.

A run is a pure function of its scene: ``measure.equilibration`` cycles are run and discarded,
then ``measure.cycles`` cycles are measured one at a time, by either engine (``engine="soft"``
or ``"hard"``). Checkpoints (``RUN.h5.part``) are taken only between cycles, where the engine
can take them; a resumed run continues from the last one and ends with the same bits as a run
that was never interrupted.
"""

import os
import time as _time
import warnings
from typing import Any, Callable

import numpy as np

from sawflow import io as _io
from sawflow.engine import HardEngine, SoftEngine, ledger_dict
from sawflow.result import ENERGY_KEYS, ENERGY_STATE_KEYS, Frames, Profile, Result, Strata
from sawflow.scene import Scene

__all__ = ["run", "summarize"]

ENGINES = {"soft": SoftEngine, "hard": HardEngine}


def _check_count(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f"{name} = {value!r}: expected an integer >= 0")
    return int(value)


class _Records:
    """The raw per-cycle records of a run, appended cycle by cycle (and saved in checkpoints)."""

    def __init__(self) -> None:
        self.time: list[float] = []
        self.flow: list[float] = []
        self.top_wall_hits: list[int] = []
        self.energy: dict[str, list[float]] = {k: [] for k in ENERGY_KEYS}
        self.energy_initial: dict[str, float] = {}
        self.displacement: list[np.ndarray] = []
        self.count: list[np.ndarray] = []
        self.frame_time: list[float] = []
        self.frame_positions: list[np.ndarray] = []
        self.frame_base_offset: list[float] = []
        self.diameters: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.flow)

    def add(self, rec) -> None:
        self.time.append(rec.time_end)
        self.flow.append(rec.flow)
        self.top_wall_hits.append(rec.top_wall_hits)
        e = ledger_dict(rec.energy)
        for k, values in self.energy.items():   # ENERGY_KEYS, less a resumed old file's absent channels
            values.append(e[k])
        self.displacement.append(np.asarray(rec.stratum_displacement, dtype=np.float64))
        self.count.append(np.asarray(rec.stratum_count, dtype=np.int64))

    def add_frame(self, engine) -> None:
        self.frame_time.append(engine.time)
        self.frame_positions.append(engine.positions)
        self.frame_base_offset.append(engine.base_offset)
        self.diameters = engine.diameters

    # -- arrays ---------------------------------------------------------------------------

    def cycles(self) -> dict[str, np.ndarray]:
        return {"time": np.array(self.time, dtype=np.float64),
                "flow": np.array(self.flow, dtype=np.float64),
                "top_wall_hits": np.array(self.top_wall_hits, dtype=np.int64)}

    def energies(self) -> dict[str, np.ndarray]:
        return {k: np.array(v, dtype=np.float64) for k, v in self.energy.items()}

    def strata_matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """(cycles x strata) displacement and count, padded with zeros to the widest record."""
        width = max((len(d) for d in self.displacement), default=0)
        disp = np.zeros((len(self.displacement), width), dtype=np.float64)
        count = np.zeros((len(self.count), width), dtype=np.int64)
        for i, (d, c) in enumerate(zip(self.displacement, self.count)):
            disp[i, :len(d)] = d
            count[i, :len(c)] = c
        return disp, count

    def frames(self, n_grains: int) -> Frames:
        positions = (np.stack(self.frame_positions) if self.frame_positions
                     else np.zeros((0, n_grains, 2)))
        diameters = self.diameters if self.diameters is not None else np.zeros(n_grains)
        return Frames(time=np.array(self.frame_time, dtype=np.float64),
                      positions=np.asarray(positions, dtype=np.float64),
                      diameters=np.asarray(diameters, dtype=np.float64),
                      base_offset=np.array(self.frame_base_offset, dtype=np.float64))

    # -- checkpoint files -----------------------------------------------------------------

    def state(self, n_grains: int) -> dict[str, Any]:
        disp, count = self.strata_matrices()
        return {"cycles": self.cycles(), "energy": self.energies(),
                "energy_initial": dict(self.energy_initial), "displacement": disp,
                "count": count, "frames": self.frames(n_grains)}

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> "_Records":
        r = cls()
        r.time = [float(v) for v in state["cycles"]["time"]]
        r.flow = [float(v) for v in state["cycles"]["flow"]]
        r.top_wall_hits = [int(v) for v in state["cycles"]["top_wall_hits"]]
        r.energy = {k: [float(v) for v in state["energy"][k]] for k in ENERGY_KEYS if k in state["energy"]}
        r.energy_initial = dict(state["energy_initial"])
        r.displacement = [np.array(row) for row in state["displacement"]]
        r.count = [np.array(row) for row in state["count"]]
        fr: Frames = state["frames"]
        r.frame_time = [float(v) for v in fr.time]
        r.frame_positions = [np.array(p) for p in fr.positions]
        r.frame_base_offset = [float(v) for v in fr.base_offset]
        r.diameters = np.array(fr.diameters) if len(fr.time) else None
        return r


def summarize(scene: Scene, engine: str, records: _Records, n_grains: int, period: float,
              wall_seconds: float, checkpoint: dict[str, Any] | None = None,
              statistics: dict[str, int | float] | None = None) -> Result:
    """Block statistics of the raw records (module docstring of sawflow.run for the rules)."""
    from sawflow import __version__, _core

    blocks = scene.measure.blocks
    cycles = records.cycles()
    n = len(cycles["flow"])

    # Overall flow: block means of total displacement / (N period) -- numerator flow N per
    # cycle, weight N (core/block_statistics.hpp).
    weight = np.full(n, float(n_grains))
    flow, flow_err, blocks_used = _core.block_statistics(cycles["flow"] * n_grains, weight, blocks)

    disp, count = records.strata_matrices()
    populated = np.flatnonzero(count.sum(axis=0) > 0)
    width = int(populated[-1]) + 1 if populated.size else 0
    disp, count = disp[:, :width], count[:, :width]
    thickness = scene.measure.stratum
    z = (np.arange(width) + 0.5) * thickness
    with np.errstate(divide="ignore", invalid="ignore"):
        velocity = np.where(count > 0, disp / (count * period), 0.0)

    # Profile: stratum i pools displacement / period over its members in each block; keep the
    # strata 0..k, k the highest one populated in every block.
    means, errors, used = [], [], []
    for i in range(width):
        m, e, b = _core.block_statistics(disp[:, i] / period, count[:, i].astype(np.float64),
                                         blocks)
        means.append(m)
        errors.append(e)
        used.append(b)
    full = [i for i in range(width) if used[i] == blocks]
    keep = full[-1] + 1 if full else 0
    profile = Profile(z=z[:keep].copy(),
                      velocity=np.array(means[:keep], dtype=np.float64),
                      error=np.array(errors[:keep], dtype=np.float64),
                      count=count[:, :keep].mean(axis=0) if n else np.zeros(keep))

    return Result(
        scene=scene, engine=engine, flow=float(flow), flow_err=float(flow_err), profile=profile,
        energy=records.energies(), energy_initial=dict(records.energy_initial), cycles=cycles,
        strata=Strata(z=z, velocity=velocity, count=count),
        frames=records.frames(n_grains), wall_seconds=float(wall_seconds),
        blocks_used=int(blocks_used), checkpoint=checkpoint, statistics=dict(statistics or {}),
        sawflow_version=__version__)


def run(scene: Scene | str | os.PathLike, engine: str = "soft", output: str | os.PathLike | None = None,
        progress: bool = True, checkpoint_every: int = 0, resume: bool = False,
        frames_every: int = 0, callback: Callable[[int, Any], None] | None = None,
        checkpoint_seconds: float | None = None) -> Result:
    """Run a scene and return its :class:`~sawflow.result.Result`.

    The scene is validated first: nothing is written for an invalid scene. The engine runs
    ``measure.equilibration`` cycles (discarded), then ``measure.cycles`` measured cycles one at
    a time, with a progress bar when ``progress`` is true. ``callback(i, record)`` is called
    after measured cycle i (0-based) with its ``CycleRecord``.

    Summary:

    - ``flow`` ± ``flow_err``: mean of the ``measure.blocks`` block means of total x
      displacement / (N period), and their standard error.
    - ``profile``: per stratum (thickness ``measure.stratum``, centre z = (i + 1/2) stratum
      above the base valleys) the block mean ± standard error of displacement / (members
      period), each block pooling its members over its cycles. The profile keeps the strata
      0..k, k the highest stratum that has members in EVERY block (higher ones are too sparsely
      visited for an error bar); ``profile.count`` is the mean number of members per cycle.
    - ``strata``: per-cycle stratum velocities (0 for an empty stratum) and counts for every
      stratum up to the highest ever populated.
    - ``statistics``: the engine's ``statistics`` at the end, so over the whole run,
      equilibration included (soft: steps, neighbour_rebuilds, top_wall_hits; hard: events by
      kind, their sum ``events``, the collisions made elastic by the TC model and the velocity
      threshold, stale_events, collision_virial).

    ``output``: write the run file there (sawflow.io). ``checkpoint_every = n`` writes
    ``output + ".part"`` every n measured cycles; ``resume=True`` continues from that file
    (its scene must equal this one) and ends with the same bits as an uninterrupted run.
    ``checkpoint_seconds = s`` (alone or with checkpoint_every) also writes one after the
    first cycle that ends s seconds of wall time or more after the last one (or the start),
    so long runs lose at most about s seconds when killed, whatever a cycle costs. Either
    option stores the final engine checkpoint in the run file.
    ``frames_every = n`` stores a configuration every n measured cycles; the final state is
    always stored. If the engine fails (a blow-up), its exception propagates and no run file
    is written.
    """
    return _execute(_prepare(scene, engine, output, progress, checkpoint_every, resume,
                             frames_every, callback, checkpoint_seconds))


class _Plan:
    """A validated run, its engine built and (for a resume) restored; nothing written yet."""


def _prepare(scene, engine, output, progress, checkpoint_every, resume, frames_every,
             callback, checkpoint_seconds=None) -> _Plan:
    """Every check that can fail on bad input, before anything runs or is written
    (ValueError); the CLI reports these as bad input and later failures as run failures."""
    plan = _Plan()
    plan.started = _time.perf_counter()
    if not isinstance(scene, Scene):
        scene = Scene.from_toml(scene)
    scene.validate()
    if engine not in ENGINES:
        raise ValueError(f"engine = {engine!r}: expected one of {', '.join(map(repr, ENGINES))}")
    checkpoint_every = _check_count("checkpoint_every", checkpoint_every)
    frames_every = _check_count("frames_every", frames_every)
    if checkpoint_seconds is not None:
        if isinstance(checkpoint_seconds, bool) or not isinstance(
                checkpoint_seconds, (int, float, np.integer, np.floating)) or \
                not checkpoint_seconds >= 0 or not np.isfinite(checkpoint_seconds):
            raise ValueError(f"checkpoint_seconds = {checkpoint_seconds!r}: expected a finite "
                             "number of seconds >= 0 (or None: no time-based checkpoints)")
        checkpoint_seconds = float(checkpoint_seconds)
    part = None
    if output is not None:
        output = os.fspath(output)
        parent = os.path.dirname(os.path.abspath(output))
        if not os.path.isdir(parent):
            raise ValueError(f"output {output}: directory {parent} does not exist")
        part = output + ".part"
    if (checkpoint_every or resume or checkpoint_seconds is not None) and output is None:
        raise ValueError("checkpoint_every, checkpoint_seconds and resume need an output path "
                         "(the checkpoint is "
                         "written next to it as OUTPUT.part)")
    saved = None
    if resume:
        if not os.path.exists(part):
            done = " (the run file exists: that run has finished)" if os.path.exists(output) else ""
            raise ValueError(f"cannot resume: there is no checkpoint {part}{done}")
        saved = _io.read_partial(part)
        if saved["scene"] != scene:
            raise ValueError(f"cannot resume from {part}: it was written for a different scene")
        if saved["engine"] != engine:
            raise ValueError(f"cannot resume from {part}: it was written by the "
                             f"{saved['engine']} engine, not {engine}")

    eng = ENGINES[engine](scene)
    if saved is not None:
        eng.restore(saved["checkpoint"])
        plan.records = _Records.from_state(saved)
        plan.wall_before = saved["wall_seconds"]
    else:
        plan.records = None
        plan.wall_before = 0.0
    plan.scene, plan.engine_name, plan.engine, plan.output, plan.part = (
        scene, engine, eng, output, part)
    plan.progress, plan.checkpoint_every, plan.frames_every, plan.callback = (
        progress, checkpoint_every, frames_every, callback)
    plan.checkpoint_seconds = checkpoint_seconds
    return plan


def _execute(plan: _Plan) -> Result:
    scene, engine, eng, output, part = (plan.scene, plan.engine_name, plan.engine, plan.output,
                                        plan.part)
    progress, checkpoint_every, frames_every, callback = (
        plan.progress, plan.checkpoint_every, plan.frames_every, plan.callback)
    checkpoint_seconds = plan.checkpoint_seconds
    started, wall_before = plan.started, plan.wall_before
    n_grains = eng.size
    total = scene.measure.cycles
    records = plan.records
    if records is None:
        records = _Records()
        with _progress(scene.measure.equilibration, 0, progress, "equilibrate") as bar:
            for _ in range(scene.measure.equilibration):
                eng.advance_cycles(1)
                bar.update(1)
        e0 = eng.energy()
        records.energy_initial = {k: e0[k] for k in ENERGY_STATE_KEYS}

    last_checkpoint = _time.perf_counter()
    with _progress(total, len(records), progress, "measure") as bar:
        while len(records) < total:
            i = len(records)
            (rec,) = eng.advance_cycles(1)
            records.add(rec)
            done = len(records)
            if frames_every and done % frames_every == 0:
                records.add_frame(eng)
            now = _time.perf_counter()
            due = (checkpoint_every and done % checkpoint_every == 0) or (
                checkpoint_seconds is not None and now - last_checkpoint >= checkpoint_seconds)
            if due and done < total:
                _write_checkpoint(part, scene, engine, eng, records, n_grains,
                                  wall_before + now - started)
                last_checkpoint = _time.perf_counter()
            bar.update(1)
            if progress:
                bar.set_postfix(flow=f"{np.mean(records.flow):+.4f}", refresh=False)
            if callback is not None:
                callback(i, rec)

    if not (frames_every and total % frames_every == 0):
        records.add_frame(eng)   # the final state is always the last frame
    checkpointed = checkpoint_every or checkpoint_seconds is not None
    final_checkpoint = eng.checkpoint() if checkpointed else None
    result = summarize(scene, engine, records, n_grains, eng.period,
                       wall_before + _time.perf_counter() - started, final_checkpoint,
                       eng.statistics)
    hits = int(result.cycles["top_wall_hits"].sum())
    if hits:
        warnings.warn(f"grains hit the top wall at box.height = {scene.box.height} {hits} times; "
                      "the layer is not held by gravity alone (raise box.height)",
                      RuntimeWarning, stacklevel=2)
    if output is not None:
        result.path = output
        _io.write_result(result, output, measured_cycles=total)
        if part is not None and os.path.exists(part):
            os.remove(part)
    return result


def _write_checkpoint(part: str, scene: Scene, engine: str, eng, records: _Records,
                      n_grains: int, wall_seconds: float) -> None:
    checkpoint = eng.checkpoint()
    state = records.state(n_grains)
    state.update(checkpoint=checkpoint, measured_cycles=len(records), wall_seconds=wall_seconds)
    _io.write_partial(part, scene=scene, engine=engine, state=state)
    # The engine goes on from where it is: checkpoint() changes nothing and restore() continues
    # bit for bit (tested), so the run stays a pure function of its scene whatever
    # checkpoint_every is, and a resumed run ends with the same bits as one never interrupted.


class _NoBar:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def update(self, n=1):
        pass

    def set_postfix(self, **kw):
        pass


def _progress(total: int, initial: int, enabled: bool, desc: str):
    if not enabled or total == 0:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=desc, unit="cycle", dynamic_ncols=True)

