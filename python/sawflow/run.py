"""The run driver: scene in, Result (and optionally a run file) out.

A run is a pure function of its scene: ``measure.equilibration`` cycles are run and discarded,
then ``measure.cycles`` cycles are measured one at a time, by either engine (``engine="soft"``
or ``"hard"``). Checkpoints (``RUN.h5.part``) are taken only between cycles, where the engine
can take them; a resumed run continues from the last one and ends with the same bits as a run
that was never interrupted.

Messages go to the ``logging`` logger "sawflow": the run's setup summary at INFO (DEBUG when
``progress=False``, so quiet runs say nothing), top-wall hits at WARNING, and, after the first
cycle, a WARNING when the run is on course to last longer than ``LONG_RUN_SECONDS`` (an hour). Without any logging
configuration Python prints WARNING and above on stderr; the CLI installs a handler.
"""

import contextlib
import logging
import os
import time as _time
from typing import Any, Callable

import numpy as np

from sawflow import io as _io
from sawflow.engine import HardEngine, SoftEngine, ledger_dict
from sawflow.result import ENERGY_KEYS, ENERGY_STATE_KEYS, Frames, Profile, Result, Strata
from sawflow.scene import Scene

__all__ = ["run", "summarize"]

ENGINES = {"soft": SoftEngine, "hard": HardEngine}

log = logging.getLogger("sawflow")

# A run projected to last longer than this (seconds of wall time) is announced after its first
# cycle (DurationWatch).
LONG_RUN_SECONDS = 3600.0


class DurationWatch:
    """Projects a run's wall time from the cost of its first cycles and warns, once and at once,
    when it is on course to last longer than LONG_RUN_SECONDS: after each of the first
    ``cycles_watched`` cycles, the remaining cycles are priced at the latest cycle's wall time
    (a run's first cycle is often its dearest, the settling, so a later one may still warn).
    For the hard engine the message gives the event rate behind it (events per grain per cycle,
    events per second): a layer at rest or collapsing shows as many events per grain."""

    cycles_watched = 3

    def __init__(self, engine_name: str, eng, cycles_to_run: int) -> None:
        self.engine_name, self.eng, self.left = engine_name, eng, cycles_to_run
        self.seen, self.warned = 0, False
        self.start = _time.perf_counter()
        self.events = self._events()

    def _events(self) -> int | None:
        return int(self.eng.statistics["events"]) if self.engine_name == "hard" else None

    def cycle_done(self) -> None:
        """Call after each cycle the run advances (equilibration included)."""
        self.left -= 1
        if self.warned or self.seen >= self.cycles_watched:
            return
        self.seen += 1
        now, events = _time.perf_counter(), self._events()
        wall = now - self.start
        projected = wall * self.left
        if projected > LONG_RUN_SECONDS:
            self.warned = True
            rate = ""
            if events is not None:
                per_cycle = events - self.events
                rate = (f"; {per_cycle / self.eng.size:.3g} events per grain per cycle at "
                        f"{per_cycle / max(wall, 1e-9):.3g} events/s")
            log.warning("this run is on course to take about %s more: cycle %d took %.3g s of wall "
                        "time%s, and %d cycles are left (the %s engine)", _duration(projected),
                        self.seen, wall, rate, self.left, self.engine_name)
        self.start, self.events = now, events


def _duration(seconds: float) -> str:
    if seconds >= 86400.0:
        return f"{seconds / 86400.0:.1f} days"
    if seconds >= 3600.0:
        return f"{seconds / 3600.0:.1f} hours"
    return f"{seconds / 60.0:.0f} minutes"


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
        self.frame_velocities: list[np.ndarray] = []
        self.frame_omegas: list[np.ndarray] = []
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
        self.frame_velocities.append(engine.velocities)
        self.frame_omegas.append(engine.omegas)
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
        def stacked(frames: list[np.ndarray], shape: tuple[int, ...]) -> np.ndarray:
            return np.asarray(np.stack(frames) if frames else np.zeros((0, *shape)),
                              dtype=np.float64)

        diameters = self.diameters if self.diameters is not None else np.zeros(n_grains)
        return Frames(time=np.array(self.frame_time, dtype=np.float64),
                      positions=stacked(self.frame_positions, (n_grains, 2)),
                      diameters=np.asarray(diameters, dtype=np.float64),
                      base_offset=np.array(self.frame_base_offset, dtype=np.float64),
                      velocities=stacked(self.frame_velocities, (n_grains, 2)),
                      omegas=stacked(self.frame_omegas, (n_grains,)))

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
        r.frame_velocities = [np.array(v) for v in fr.velocities]
        r.frame_omegas = [np.array(w) for w in fr.omegas]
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


def run(scene: Scene | str | os.PathLike | None, engine: str | None = None,
        output: str | os.PathLike | None = None,
        progress: bool = True, checkpoint_every: int | None = None, resume: bool = False,
        frames_every: int | None = None, callback: Callable[[int, Any], None] | None = None,
        checkpoint_seconds: float | None = None, overwrite: bool = False,
        final_checkpoint: bool | None = None, threads: int | None = None) -> Result:
    """Run a scene and return its :class:`~sawflow.result.Result`.

    The scene is validated first: nothing is written for an invalid scene. The engine runs
    ``measure.equilibration`` cycles (discarded), then ``measure.cycles`` measured cycles one at
    a time, with a progress bar when ``progress`` is true. ``callback(i, record)`` is called
    after measured cycle i (0-based) with its ``CycleRecord``. The run's setup summary is
    logged (logger "sawflow") at INFO, at DEBUG when ``progress`` is false; grains hitting the
    top wall at WARNING, and so is a run on course to take longer than ``LONG_RUN_SECONDS`` (an
    hour), as soon as one of its first cycles shows it (:class:`DurationWatch`). The hard
    engine's event-storm stop (hard.max_event_rate) still ends a collapsing run.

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

    ``engine``: "soft" (the default) or "hard". ``threads``: how many threads the soft engine
    uses (None: engine.DEFAULT_THREADS, every core that other processes leave idle -- a team
    sharing its cores with other work loses; README "Threads"), at most one per 2048 grains; the
    trajectory is the same bit for bit for any count; the hard engine runs on one (threads must be
    1 or None). A sweep runs each point on one.
    ``output``: write the run file there (sawflow.io). ``checkpoint_every = n`` writes
    ``output + ".part"`` every n measured cycles; ``resume=True`` continues from that file
    and ends with the same bits as an uninterrupted run. A resumed run takes its scene, engine,
    frames_every, checkpoint_every and checkpoint_seconds from the checkpoint where they are
    left out (``scene=None``, None); a scene, engine or frames_every given that differs is
    refused (ValueError naming the keys that differ). A damaged checkpoint (digest, missing
    dataset or attribute, records cut short, an engine state that set_state would refuse,
    records that disagree with the state) is refused with :class:`sawflow.io.CheckpointError`
    naming what is wrong.
    ``checkpoint_seconds = s`` (alone or with checkpoint_every) also writes one after the
    first cycle that ends s seconds of wall time or more after the last one (or the start),
    so long runs lose at most about s seconds when killed, whatever a cycle costs. Either
    option stores the final engine checkpoint in the run file (to continue a finished run),
    unless ``final_checkpoint=False``; ``final_checkpoint=True`` stores it without them.
    ``overwrite``: an existing ``output`` (or a checkpoint ``output.part`` of an unfinished
    run, when not resuming) is refused with ValueError unless this is true. While the run is
    live it holds an exclusive lock (``output.lock``, flock), so a second run on the same
    output refuses at once (:class:`sawflow.io.FileLockedError`, a ValueError).
    ``frames_every = n`` stores a configuration every n measured cycles; the final state is
    always stored. If the engine fails (a blow-up), its exception propagates and no run file
    is written.
    """
    plan = _prepare(scene, engine, output, progress, checkpoint_every, resume,
                    frames_every, callback, checkpoint_seconds, overwrite, threads)
    plan.final_checkpoint = final_checkpoint
    return _execute(plan)


class _Plan:
    """A validated run, its engine built and (for a resume) restored; nothing written yet."""

    final_checkpoint: bool | None = None   # None: stored when checkpointing (run's docstring)


def _prepare(scene, engine, output, progress, checkpoint_every, resume, frames_every,
             callback, checkpoint_seconds=None, overwrite=False, threads=None) -> _Plan:
    """Every check that can fail on bad input, before anything runs or is written
    (ValueError); the CLI reports these as bad input and later failures as run failures."""
    plan = _Plan()
    plan.started = _time.perf_counter()
    if scene is not None and not isinstance(scene, Scene):
        scene = Scene.from_toml(scene)
    if scene is not None:
        scene.validate()
    if engine is not None and engine not in ENGINES:
        raise ValueError(f"engine = {engine!r}: expected one of {', '.join(map(repr, ENGINES))}")
    if checkpoint_every is not None:
        checkpoint_every = _check_count("checkpoint_every", checkpoint_every)
    if frames_every is not None:
        frames_every = _check_count("frames_every", frames_every)
    if checkpoint_seconds is not None:
        if isinstance(checkpoint_seconds, bool) or not isinstance(
                checkpoint_seconds, (int, float, np.integer, np.floating)) or \
                not checkpoint_seconds >= 0 or not np.isfinite(checkpoint_seconds):
            raise ValueError(f"checkpoint_seconds = {checkpoint_seconds!r}: expected a finite "
                             "number of seconds >= 0 (or None: no time-based checkpoints)")
        checkpoint_seconds = float(checkpoint_seconds)
    if (checkpoint_every or resume or checkpoint_seconds is not None) and output is None:
        raise ValueError("checkpoint_every, checkpoint_seconds and resume need an output path "
                         "(the checkpoint is "
                         "written next to it as OUTPUT.part)")
    plan.lock = contextlib.ExitStack()
    try:
        return _prepare_locked(plan, scene, engine, output, progress, checkpoint_every, resume,
                               frames_every, callback, checkpoint_seconds, overwrite, threads)
    except BaseException:
        plan.lock.close()
        raise


def _prepare_locked(plan, scene, engine, output, progress, checkpoint_every, resume,
                    frames_every, callback, checkpoint_seconds, overwrite, threads=None) -> _Plan:
    part = None
    if output is not None:
        output = os.fspath(output)
        parent = os.path.dirname(os.path.abspath(output))
        if not os.path.isdir(parent):
            raise ValueError(f"output {output}: directory {parent} does not exist")
        part = output + ".part"
        # Held until the run file is written (or the run fails): a second run on the same
        # output refuses at once instead of racing this one.
        plan.lock.enter_context(_io.locked(output + ".lock", wait=False,
                                           what=f"output {output}"))
        # Under the lock no live process writes these names: any temporary is a killed write's.
        _io.remove_stale_temporaries(output, all_of_them=True)
        _io.remove_stale_temporaries(part, all_of_them=True)
        if os.path.isdir(output):
            raise ValueError(f"output {output} is a directory")
        if not resume and os.path.exists(part) and not overwrite:
            raise ValueError(
                f"{part} is the checkpoint of an unfinished run on this output; continue it "
                f"with resume=True (`sawflow run ... -o {output} --resume`), or discard it with "
                "overwrite=True (--force)")
        if os.path.exists(output) and not overwrite and not (resume and not os.path.exists(part)):
            raise ValueError(f"output {output} exists; refusing to write over it (pass "
                             "overwrite=True, or --force on the command line, to replace it)")
    saved = None
    if resume:
        if not os.path.exists(part):
            done = " (the run file exists: that run has finished)" if os.path.exists(output) else ""
            raise ValueError(f"cannot resume: there is no checkpoint {part}{done}")
        saved = _io.read_partial(part)
        if scene is None:
            scene = saved["scene"]
        elif saved["scene"] != scene:
            raise ValueError(f"cannot resume from {part}: it was written for another scene; "
                             f"{scene_differences(saved['scene'], scene)} (resume without a "
                             "scene or --set continues with the checkpoint's own scene)")
        if engine is None:
            engine = saved["engine"]
        elif saved["engine"] != engine:
            raise ValueError(f"cannot resume from {part}: it was written by the "
                             f"{saved['engine']} engine, not {engine}")
        given = {"frames_every": frames_every, "checkpoint_every": checkpoint_every,
                 "checkpoint_seconds": checkpoint_seconds}
        stored = saved["options"]
        if "frames_every" not in stored:
            raise _io.CheckpointError(f"{part} does not say its frame spacing (attribute "
                                      "frames_every of /checkpoint is missing)")
        for name, value in given.items():
            if value is None:
                given[name] = stored.get(name)
            elif name == "frames_every" and value != stored["frames_every"]:
                raise ValueError(f"cannot resume from {part}: frames_every = {value} differs "
                                 f"from the checkpoint's frames_every = {stored['frames_every']} "
                                 "(leave it out to continue with the checkpoint's)")
        frames_every, checkpoint_every, checkpoint_seconds = (
            given["frames_every"], given["checkpoint_every"], given["checkpoint_seconds"])
    if scene is None:
        raise ValueError("no scene: give a scene (a sawflow.Scene or a TOML path); only a "
                         "resumed run may leave it out (its checkpoint holds the scene)")
    engine = "soft" if engine is None else engine
    if engine not in ENGINES:
        raise ValueError(f"engine = {engine!r}: expected one of {', '.join(map(repr, ENGINES))}")
    checkpoint_every = _check_count("checkpoint_every", checkpoint_every or 0)
    frames_every = _check_count("frames_every", frames_every or 0)

    eng = ENGINES[engine](scene, threads=threads)
    if saved is not None:
        try:
            eng.restore(saved["checkpoint"])
        except (ValueError, TypeError, KeyError) as exc:
            raise _io.CheckpointError(f"{part}: its engine state is refused: {exc}") from None
        _check_records_against_engine(part, scene, saved, eng)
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
    plan.options = {"frames_every": frames_every, "checkpoint_every": checkpoint_every,
                    "checkpoint_seconds": checkpoint_seconds}
    return plan


def scene_differences(stored: Scene, given: Scene) -> str:
    """The scene keys whose values differ, as ``key: stored (checkpoint) vs given (this run)``."""
    a, b = stored.to_dict(), given.to_dict()
    diffs = []
    for name in a:
        if isinstance(a[name], dict):
            diffs += [(f"{name}.{k}", a[name][k], b[name][k]) for k in a[name]
                      if a[name][k] != b[name][k]]
        elif a[name] != b[name]:
            diffs.append((name, a[name], b[name]))
    return "; ".join(f"{k} = {x!r} in the checkpoint, {y!r} in this run" for k, x, y in diffs)


def _check_records_against_engine(part: str, scene: Scene, saved: dict, eng) -> None:
    """The records of a checkpoint must end where its engine state is: the engine's cycle is
    equilibration + measured cycles, the last record ends at the engine's time and holds its
    kinetic and potential energy (both computed from the same state, so equal to rounding)."""
    measured = saved["measured_cycles"]
    expected = scene.measure.equilibration + measured
    if eng.cycle != expected:
        raise _io.CheckpointError(
            f"{part}: the engine state is at cycle {eng.cycle}, but the records hold "
            f"{measured} measured cycles after {scene.measure.equilibration} of equilibration "
            f"(cycle {expected}): records and state disagree")
    if measured > scene.measure.cycles:
        raise _io.CheckpointError(f"{part}: it holds {measured} measured cycles, more than "
                                  f"measure.cycles = {scene.measure.cycles}")
    if measured == 0:
        return
    t = float(saved["cycles"]["time"][-1])
    if t != eng.time:
        raise _io.CheckpointError(f"{part}: the last record ends at t = {t!r}, the engine "
                                  f"state is at t = {eng.time!r}: records and state disagree")
    now = eng.energy()
    for key in ("kinetic", "potential"):
        rec = float(saved["energy"][key][-1])
        if not np.isclose(rec, now[key], rtol=1e-12, atol=1e-12 * max(1.0, abs(now["kinetic"]))):
            raise _io.CheckpointError(
                f"{part}: the last record's {key} energy {rec!r} is not the engine state's "
                f"{now[key]!r}: records and state disagree")


def _execute(plan: _Plan) -> Result:
    with plan.lock:
        return _execute_locked(plan)


def _execute_locked(plan: _Plan) -> Result:
    scene, engine, eng, output, part = (plan.scene, plan.engine_name, plan.engine, plan.output,
                                        plan.part)
    progress, checkpoint_every, frames_every, callback = (
        plan.progress, plan.checkpoint_every, plan.frames_every, plan.callback)
    checkpoint_seconds = plan.checkpoint_seconds
    started, wall_before = plan.started, plan.wall_before
    n_grains = eng.size
    total = scene.measure.cycles
    records = plan.records
    level = logging.INFO if progress else logging.DEBUG
    if log.isEnabledFor(level):   # the estimate's warm-up runs only when someone will read it
        log.log(level, "%s", _setup_summary(plan))
    c = scene.contact
    if engine == "soft" and c.gamma_n == 0 and (c.gamma_s == 0 or c.mu == 0) and \
            scene.base.kind != "none" and scene.drive.amplitude > 0:
        # Said before the first step: the stop comes only when a contact gives way (cycle 5 on
        # a 40-grain layer). Friction alone bounds the energy (docs/validation/extremes.md).
        log.warning("contact.gamma_n = 0 with no friction force (contact.gamma_s = %g, contact.mu = %g) "
                    "under a driven base: nothing dissipates energy (every collision is elastic, e_n = 1), "
                    "so the base's work heats the layer without bound and the run will stop when a contact "
                    "gives way, within a few cycles; a driven scene needs contact.gamma_n > 0, or "
                    "contact.gamma_s > 0 with contact.mu > 0", c.gamma_s, c.mu)
    watch = DurationWatch(engine, eng, (total - len(records)) if records is not None
                          else total + scene.measure.equilibration)
    if records is None:
        records = _Records()
        with _progress(scene.measure.equilibration, 0, progress, "equilibrate") as bar:
            for _ in range(scene.measure.equilibration):
                eng.advance_cycles(1)
                watch.cycle_done()
                bar.update(1)
        e0 = eng.energy()
        records.energy_initial = {k: e0[k] for k in ENERGY_STATE_KEYS}

    last_checkpoint = _time.perf_counter()
    with _progress(total, len(records), progress, "measure") as bar:
        while len(records) < total:
            i = len(records)
            (rec,) = eng.advance_cycles(1)
            watch.cycle_done()
            records.add(rec)
            done = len(records)
            if frames_every and done % frames_every == 0:
                records.add_frame(eng)
            now = _time.perf_counter()
            due = (checkpoint_every and done % checkpoint_every == 0) or (
                checkpoint_seconds is not None and now - last_checkpoint >= checkpoint_seconds)
            if due and done < total:
                _write_checkpoint(part, scene, engine, eng, records, n_grains,
                                  wall_before + now - started, plan.options)
                last_checkpoint = _time.perf_counter()
            bar.update(1)
            if progress:
                bar.set_postfix(flow=f"{np.mean(records.flow):+.4f}", refresh=False)
            if callback is not None:
                callback(i, rec)

    if not (frames_every and total % frames_every == 0):
        records.add_frame(eng)   # the final state is always the last frame
    checkpointed = (checkpoint_every or checkpoint_seconds is not None
                    if plan.final_checkpoint is None else plan.final_checkpoint)
    final_checkpoint = eng.checkpoint() if checkpointed else None
    result = summarize(scene, engine, records, n_grains, eng.period,
                       wall_before + _time.perf_counter() - started, final_checkpoint,
                       eng.statistics)
    hits = int(result.cycles["top_wall_hits"].sum())
    if hits:
        log.warning("grains hit the top wall at box.height = %g %d times in %d measured cycles; "
                    "the layer is not held by gravity alone (raise box.height)",
                    scene.box.height, hits, total)
    if output is not None:
        result.path = output
        _io.write_result(result, output, measured_cycles=total)
        if part is not None and os.path.exists(part):
            os.remove(part)
    return result


def physics_summary(scene: Scene, engine: str) -> tuple[list[str], list[str]]:
    """What a scene makes the engine model, and what it leaves out, as two lists of phrases:
    rotation and tangential forces, damping, the base, gravity, polydispersity."""
    s, models, skips = scene, [], []

    def put(on: bool, yes: str, no: str) -> None:
        (models if on else skips).append(yes if on else no)

    if engine == "soft":
        put(s.contact.gamma_s > 0 and s.contact.mu > 0,
            f"tangential friction and rotation (gamma_s = {s.contact.gamma_s:g}, mu = {s.contact.mu:g})",
            "tangential forces and rotation (gamma_s or mu = 0)")
        put(s.contact.gamma_n > 0, f"normal damping (gamma_n = {s.contact.gamma_n:g})",
            "normal damping (gamma_n = 0)")
    else:
        rough = s.hard.tangential == "soft" or s.hard.mu > 0
        put(rough, f"tangential impulses and rotation ({s.hard.tangential})",
            "tangential impulses and rotation (hard.mu = 0)")
        e = s.hard.restitution
        constant = isinstance(e, (int, float))
        put(not constant or e < 1,
            f"inelastic collisions (restitution {e:g})" if constant else
            f"inelastic collisions (restitution {'soft' if e == 'soft' else 'table'})",
            "dissipation (hard.restitution = 1)")
    if s.base.kind == "none":
        skips.append("the base (base.kind = none)")
    else:
        surface = "" if s.base.kind == "flat" and engine == "soft" else f", {s.base.surface}"
        put(True, f"a {s.base.kind} base{surface} driven at A = {s.drive.amplitude:g}, "
            f"f = {s.drive.frequency:g}", "")
    put(s.gravity > 0, f"gravity {s.gravity:g}", "gravity (gravity = 0)")
    put(s.grains.diameter_min < s.grains.diameter_max,
        f"polydisperse grains (d in [{s.grains.diameter_min:g}, {s.grains.diameter_max:g}])",
        f"polydispersity (every d = {s.grains.diameter_max:g})")
    return models, skips


def estimate_seconds(scene: Scene, engine: str, cycles: int, budget: float = 0.05) -> float:
    """The wall time of `cycles` cycles, from a warm-up of about `budget` seconds on a fresh
    engine of the same scene (so the run's own engine is untouched): its wall time per unit of
    simulated time, times the run's simulated time. The warm-up starts at the first lowest point
    (the settling layer): an estimate, not a promise."""
    eng = ENGINES[engine](scene)
    t0 = eng.time
    span = eng.period / 64
    started = _time.perf_counter()
    while True:
        eng.advance_to(eng.time + span)
        elapsed = _time.perf_counter() - started
        if elapsed >= budget or eng.time - t0 >= eng.period * cycles:
            break
        span *= 2
    simulated = max(eng.time - t0, 1e-300)
    return elapsed / simulated * eng.period * cycles


def _estimate_text(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.2g} s"
    if seconds < 7200:
        return f"{seconds / 60:.3g} min"
    return f"{seconds / 3600:.3g} h"


def _setup_summary(plan: _Plan) -> str:
    s, eng = plan.scene, plan.engine
    base = f"s = {s.base.teeth}" if s.base.kind == "sawtooth" else f"base {s.base.kind}"
    if plan.engine_name == "soft":
        steps = int(round(eng.period / eng.dt))
        team = eng._engine.threads_used
        step = (f", dt = {eng.dt:.6g} ({steps} steps per cycle), "
                f"{team} thread{'s' if team > 1 else ''}")
    else:
        step = ""
    models, skips = physics_summary(s, plan.engine_name)
    remaining = s.measure.equilibration + s.measure.cycles - (
        0 if plan.records is None else s.measure.equilibration + len(plan.records))
    estimate = estimate_seconds(s, plan.engine_name, max(remaining, 0))
    text = (f"run: {plan.engine_name} engine, N = {eng.size} grains, h = {s.grains.layers}, {base}, "
            f"f = {s.drive.frequency:g}, A = {s.drive.amplitude:g}, box {s.box.width:g} x "
            f"{s.box.height:g}{step}; {s.measure.equilibration} equilibration + "
            f"{s.measure.cycles} measured cycles in {s.measure.blocks} blocks; "
            f"models {', '.join(models) or 'nothing optional'}; "
            f"skips {', '.join(skips) or 'nothing'}; "
            f"estimated {_estimate_text(estimate)} for {remaining} cycles (from a warm-up)")
    if plan.output is not None:
        text += f"; output {plan.output}"
    if plan.records is not None:
        text += f"; resumed from {plan.part} after {len(plan.records)} measured cycles"
    if plan.checkpoint_every or plan.checkpoint_seconds is not None:
        every = [f"every {plan.checkpoint_every} cycles"] if plan.checkpoint_every else []
        if plan.checkpoint_seconds is not None:
            every.append(f"every {plan.checkpoint_seconds:g} s")
        text += f"; checkpoints {' and '.join(every)}"
    if plan.frames_every:
        text += f"; a frame every {plan.frames_every} cycles"
    return text


def _write_checkpoint(part: str, scene: Scene, engine: str, eng, records: _Records,
                      n_grains: int, wall_seconds: float, options: dict) -> None:
    checkpoint = eng.checkpoint()
    state = records.state(n_grains)
    state.update(checkpoint=checkpoint, measured_cycles=len(records), wall_seconds=wall_seconds,
                 options=options)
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

