"""Low-level engines for scripted experiments (shared/DESIGN.md, "Interfaces").

``SoftEngine(scene)`` wraps the C++ soft-disk engine (``soft/soft_engine.hpp``) and
``HardEngine(scene)`` the event-driven hard-disk engine (``hard/hard_engine.hpp``). Both have the
same API (DESIGN.md, convention 5): advance them with ``advance_cycles(n)`` / ``advance_to(t)``
(the GIL is released while they run), read the state as numpy copies, change it with
``set_state``, read the ledger with ``energy()``, the engine's counters with ``statistics``, and
continue bit for bit from ``checkpoint()`` with ``restore()``.
"""

import math
import os
import time
from typing import Any

import numpy as np

from sawflow.scene import Scene

__all__ = ["SoftEngine", "HardEngine", "ledger_dict"]


def ledger_dict(ledger) -> dict[str, float]:
    """A ``_core.EnergyLedger`` as a dict: its seven terms (work_walls: the box's flat walls,
    soft engine only), the four dissipation channels
    (result.ENERGY_CHANNEL_KEYS), the kinetic energy of the velocity fluctuations, plus kinetic,
    potential and total."""
    return {
        "kinetic_translational": ledger.kinetic_translational,
        "kinetic_rotational": ledger.kinetic_rotational,
        "potential_gravity": ledger.potential_gravity,
        "potential_elastic": ledger.potential_elastic,
        "work_base": ledger.work_base,
        "work_walls": ledger.work_walls,
        "dissipated": ledger.dissipated,
        "dissipated_normal_grain": ledger.dissipated_normal_grain,
        "dissipated_tangential_grain": ledger.dissipated_tangential_grain,
        "dissipated_normal_base": ledger.dissipated_normal_base,
        "dissipated_tangential_base": ledger.dissipated_tangential_base,
        "kinetic_fluctuation": ledger.kinetic_fluctuation,
        "kinetic": ledger.kinetic(),
        "potential": ledger.potential(),
        "total": ledger.total(),
    }


# The soft engine's thread count when none is given (issue 10: a single run uses the machine):
# None is every core this process may run on that other processes leave idle (idle_cores), for a
# layer the engine would split (at least two of its grains_per_thread = 2048 grains per thread;
# the paper's layers stay serial); an int fixes the count. Idle cores only, because a team that
# shares its cores loses: two threads ran 1.3-1.8x faster than one for N = 10^4 - 10^5 on the two
# free cores of the project's machine, and 0.64-1.2x with one of them busy (README "Threads"). A
# sweep passes threads=1 either way: one single-threaded process per core.
DEFAULT_THREADS: int | None = None


def other_processes_busy(window: float = 0.1) -> float | None:
    """How many cores other processes kept busy over ``window`` seconds: the machine's busy time
    (/proc/stat) less this process's own CPU time, over the wall time; None where /proc/stat
    cannot be read."""
    def busy_seconds() -> float | None:
        try:
            with open("/proc/stat") as fh:
                fields = fh.readline().split()
        except OSError:
            return None
        if len(fields) < 5 or fields[0] != "cpu":
            return None
        ticks = [int(v) for v in fields[1:9]]
        idle = ticks[3] + ticks[4]   # idle and iowait
        return (sum(ticks) - idle) / os.sysconf("SC_CLK_TCK")

    b0, c0, t0 = busy_seconds(), time.process_time(), time.perf_counter()
    if b0 is None:
        return None
    time.sleep(window)
    b1, c1, t1 = busy_seconds(), time.process_time(), time.perf_counter()
    if b1 is None:
        return None
    return max(0.0, (b1 - b0 - (c1 - c0)) / max(t1 - t0, 1e-9))


def cores_left_idle(cores: int, others_busy: float | None) -> int:
    """Of ``cores``, those ``others_busy`` cores of other processes' work leave, to the nearest
    whole core and at least 1 (all of them when the load is unknown)."""
    if others_busy is None:
        return cores
    return max(1, min(cores, int(math.floor(cores - others_busy + 0.5))))


def idle_cores(cores: int, window: float = 0.1) -> int:
    """The cores of ``cores`` that other processes leave idle, measured over ``window`` seconds."""
    return cores_left_idle(cores, other_processes_busy(window))


def check_threads(threads, allowed_max: int, engine: str = "hard") -> int:
    """threads as an int in [1, allowed_max] (None: DEFAULT_THREADS, where None is every idle core
    up to allowed_max), or a ValueError naming it."""
    if threads is None:
        if DEFAULT_THREADS is not None or allowed_max == 1:
            return min(DEFAULT_THREADS or 1, allowed_max)
        from sawflow import _core

        return min(idle_cores(_core.SoftEngine.default_threads()), allowed_max)
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or \
            not 1 <= threads <= allowed_max:
        if allowed_max == 1:
            raise ValueError(f"threads = {threads!r}: the {engine} engine runs on one thread; "
                             "the allowed value is 1 (or None)")
        raise ValueError(f"threads = {threads!r}: expected an integer from 1 to {allowed_max} "
                         f"(or None: the default, {DEFAULT_THREADS or 'every idle core'})")
    return int(threads)


class _Engine:
    """The API both engines share, over the ``sawflow._core`` class named ``_core_class``; each
    engine adds its ``statistics`` (a dict of its counters) and what is its own.

    Time starts at the first lowest point of the base, t0 = 3T/4; ``advance_cycles(n)`` runs to
    the n-th next lowest point and returns one ``CycleRecord`` per completed cycle.
    """

    _core_class = ""

    def __init__(self, scene: Scene, threads: int | None = None):
        from sawflow import _core

        if not isinstance(scene, Scene):
            raise TypeError(f"{type(self).__name__} needs a sawflow.Scene, got "
                            f"{type(scene).__name__}")
        self.scene = scene
        self._engine = self._make(_core, scene.validate().to_core(), threads)

    def _make(self, core, scene, threads):
        check_threads(threads, 1)
        return getattr(core, self._core_class)(scene)

    # ---- advancing ----------------------------------------------------------------------

    def advance_cycles(self, n: int) -> list:
        """Advance by n whole cycles; returns their CycleRecords."""
        return self._engine.advance_cycles(int(n))

    def advance_to(self, t: float) -> list:
        """Advance to time t (the soft engine stops at the last time step at or before t, the
        hard engine at t itself); returns the cycles completed on the way."""
        return self._engine.advance_to(float(t))

    # ---- state --------------------------------------------------------------------------

    @property
    def time(self) -> float:
        return self._engine.time

    @property
    def period(self) -> float:
        return self._engine.period

    @property
    def cycle(self) -> int:
        """Index of the cycle in progress."""
        return self._engine.cycle

    @property
    def size(self) -> int:
        return self._engine.size

    def __len__(self) -> int:
        return self._engine.size

    @property
    def positions(self) -> np.ndarray:
        """(N, 2) positions, x wrapped into the periodic width."""
        return self._engine.positions

    @property
    def velocities(self) -> np.ndarray:
        return self._engine.velocities

    @property
    def omegas(self) -> np.ndarray:
        return self._engine.omegas

    @property
    def diameters(self) -> np.ndarray:
        return self._engine.diameters

    @property
    def masses(self) -> np.ndarray:
        return self._engine.masses

    @property
    def x_unwrapped(self) -> np.ndarray:
        return self._engine.x_unwrapped

    @property
    def base_offset(self) -> float:
        """Base height y_b(t) now."""
        return self._engine.base_offset

    @property
    def top_wall_hits(self) -> int:
        return self._engine.top_wall_hits

    def set_state(self, positions=None, velocities=None, omegas=None, diameters=None) -> None:
        """Replace any subset of the state. New ``diameters`` may change the number of grains;
        then positions and velocities must be given too (masses follow the diameters)."""
        self._engine.set_state(positions=positions, velocities=velocities, omegas=omegas,
                               diameters=diameters)

    def energy(self) -> dict[str, float]:
        """The ledger so far: kinetic and potential now, work_base, work_walls and dissipated
        since the engine was created (plus kinetic, potential and total): total changes by
        work_base + work_walls - dissipated."""
        return ledger_dict(self._engine.energy())

    # ---- checkpoints --------------------------------------------------------------------

    def checkpoint(self) -> dict[str, Any]:
        """Everything needed to continue bit for bit (only at a cycle boundary)."""
        return self._engine.checkpoint()

    def restore(self, checkpoint: dict[str, Any]) -> None:
        self._engine.restore(dict(checkpoint))

    def _repr_details(self) -> str:
        return ""

    def __repr__(self) -> str:
        return (f"<sawflow.{type(self).__name__} N={self.size} t={self.time:.6g} "
                f"cycle={self.cycle}{self._repr_details()}>")


class SoftEngine(_Engine):
    """The soft-disk engine of Levanon & Rapaport (2001) for one scene, integrated with a fixed
    time step ``dt``."""

    _core_class = "SoftEngine"

    def _make(self, core, scene, threads):
        # Any count gives the same trajectory bit for bit.  The default (DEFAULT_THREADS = None):
        # the idle cores, looked at only for a layer the engine would split.
        if threads is None and DEFAULT_THREADS is None:
            # Whether it would split the layer is the engine's own rule: its threads_used on two
            # (asked before any step, so no team starts for the question).
            e = core.SoftEngine(scene, 1)
            e.threads = 2
            e.threads = check_threads(None, core.SoftEngine.max_threads, "soft") if e.threads_used > 1 else 1
            return e
        return core.SoftEngine(scene, check_threads(threads, core.SoftEngine.max_threads, "soft"))

    @property
    def threads(self) -> int:
        """Threads a step uses (settable; the trajectory does not depend on it)."""
        return self._engine.threads

    @threads.setter
    def threads(self, n: int) -> None:
        from sawflow import _core

        self._engine.threads = check_threads(n, _core.SoftEngine.max_threads, "soft")

    @property
    def dt(self) -> float:
        """The step in use: soft.dt adjusted down to a whole number of steps per period."""
        return self._engine.dt

    @property
    def step(self) -> int:
        return self._engine.step

    @property
    def neighbour_rebuilds(self) -> int:
        """Neighbour-list builds since the engine was created (continued across restore)."""
        return self._engine.neighbour_rebuilds

    @property
    def statistics(self) -> dict[str, int]:
        """Time steps, neighbour-list builds and top-wall reflections so far."""
        return {"steps": self.step, "neighbour_rebuilds": self.neighbour_rebuilds,
                "top_wall_hits": self.top_wall_hits}

    @staticmethod
    def max_stable_dt(scene: Scene) -> float:
        """The largest soft.dt the engine accepts for this scene."""
        from sawflow import _core

        return _core.SoftEngine.max_stable_dt(scene.to_core())

    def _repr_details(self) -> str:
        return f" dt={self.dt:.6g}"


class HardEngine(_Engine):
    """The event-driven hard-disk engine (shared/DESIGN.md, "Event-driven engine") for one
    scene: grains fly on exact parabolas between instantaneous collisions, so there is no time
    step; grains are synchronised at every cycle boundary and at the end of ``advance_to``."""

    _core_class = "HardEngine"   # serial: threads may be 1 or None only (_Engine._make)

    @property
    def statistics(self) -> dict[str, int | float]:
        """Counters since the engine was created: the processed events by kind
        (grain_collisions, base_collisions, wall_reflections, cell_crossings, horizon_events,
        lift_offs) and their sum ``events``; the collisions made elastic by the TC model
        (tc_elastic) and by hard.velocity_threshold (threshold_elastic); the calendar entries
        found invalid when they came up (stale_events); the grains brought to rest on the base
        (rest_entries) and those released from it by a hit (rest_releases); and the collisional virial, the sum over grain-grain
        collisions of r_ij . J_i (collision_virial, a float), for the pressure of a gas."""
        return self._engine.statistics

    @property
    def max_overlap(self) -> float:
        """The largest overlap of two grains or of a grain and the base now (0 if none): the
        engine's no-overlap invariant."""
        return self._engine.max_overlap

    def set_check_overlaps(self, on: bool) -> None:
        """Check the no-overlap invariant after every event (slow: O(N) per event), raising
        RuntimeError naming the event where it fails."""
        self._engine.set_check_overlaps(bool(on))

    def _repr_details(self) -> str:
        return f" events={self.statistics['events']}"
