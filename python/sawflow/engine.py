"""Low-level engines for scripted experiments (shared/DESIGN.md, "Interfaces").

``SoftEngine(scene)`` wraps the C++ soft-disk engine (``soft/soft_engine.hpp``): advance it with
``advance_cycles(n)`` / ``advance_to(t)`` (the GIL is released while it runs), read the state as
numpy copies, change it with ``set_state``. The event-driven ``HardEngine`` is not built yet.
"""

from typing import Any

import numpy as np

from sawflow.scene import Scene

__all__ = ["SoftEngine", "HardEngine", "ledger_dict"]


def ledger_dict(ledger) -> dict[str, float]:
    """A ``_core.EnergyLedger`` as a dict: its six terms plus kinetic, potential and total."""
    return {
        "kinetic_translational": ledger.kinetic_translational,
        "kinetic_rotational": ledger.kinetic_rotational,
        "potential_gravity": ledger.potential_gravity,
        "potential_elastic": ledger.potential_elastic,
        "work_base": ledger.work_base,
        "dissipated": ledger.dissipated,
        "kinetic": ledger.kinetic(),
        "potential": ledger.potential(),
        "total": ledger.total(),
    }


class SoftEngine:
    """The soft-disk engine of Levanon & Rapaport (2001) for one scene.

    Time starts at the first lowest point of the base, t0 = 3T/4; ``advance_cycles(n)`` runs to
    the n-th next lowest point and returns one ``CycleRecord`` per completed cycle.
    """

    def __init__(self, scene: Scene):
        from sawflow import _core

        if not isinstance(scene, Scene):
            raise TypeError(f"SoftEngine needs a sawflow.Scene, got {type(scene).__name__}")
        self.scene = scene
        self._engine = _core.SoftEngine(scene.validate().to_core())

    # ---- advancing ----------------------------------------------------------------------

    def advance_cycles(self, n: int) -> list:
        """Advance by n whole cycles; returns their CycleRecords."""
        return self._engine.advance_cycles(int(n))

    def advance_to(self, t: float) -> list:
        """Advance to the last time step at or before t; returns the cycles completed."""
        return self._engine.advance_to(float(t))

    # ---- state --------------------------------------------------------------------------

    @property
    def time(self) -> float:
        return self._engine.time

    @property
    def dt(self) -> float:
        """The step in use: soft.dt adjusted down to a whole number of steps per period."""
        return self._engine.dt

    @property
    def period(self) -> float:
        return self._engine.period

    @property
    def step(self) -> int:
        return self._engine.step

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

    @property
    def neighbour_rebuilds(self) -> int:
        return self._engine.neighbour_rebuilds

    def set_state(self, positions=None, velocities=None, omegas=None, diameters=None) -> None:
        """Replace any subset of the state. New ``diameters`` may change the number of grains;
        then positions and velocities must be given too (masses follow the diameters)."""
        self._engine.set_state(positions=positions, velocities=velocities, omegas=omegas,
                               diameters=diameters)

    def energy(self) -> dict[str, float]:
        """The ledger so far: kinetic and potential now, work_base and dissipated since the
        engine was created (plus kinetic, potential and total)."""
        return ledger_dict(self._engine.energy())

    # ---- checkpoints --------------------------------------------------------------------

    def checkpoint(self) -> dict[str, Any]:
        """Everything needed to continue bit for bit (only at a cycle boundary)."""
        return self._engine.checkpoint()

    def restore(self, checkpoint: dict[str, Any]) -> None:
        self._engine.restore(dict(checkpoint))

    @staticmethod
    def max_stable_dt(scene: Scene) -> float:
        """The largest soft.dt the engine accepts for this scene."""
        from sawflow import _core

        return _core.SoftEngine.max_stable_dt(scene.to_core())

    def __repr__(self) -> str:
        return (f"<sawflow.SoftEngine N={self.size} t={self.time:.6g} cycle={self.cycle} "
                f"dt={self.dt:.6g}>")


class HardEngine:
    """The event-driven hard-disk engine (shared/DESIGN.md, "Event-driven engine")."""

    def __init__(self, scene: Scene):
        raise NotImplementedError("the event-driven engine is not built yet (issue 3)")
