"""What a run returns and what a run file holds (``sawflow.run`` / ``sawflow.load``)."""

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sawflow.scene import Scene

__all__ = ["Result", "Profile", "Strata", "Frames", "ENERGY_KEYS", "ENERGY_STATE_KEYS",
           "ENERGY_CHANNEL_KEYS", "ENERGY_OPTIONAL_KEYS", "energy_from_group", "same_values"]

# The dissipation split by channel (core::DissipationChannels, core/energy_ledger.hpp): normal
# and tangential, grain-grain and grain-base, each summed over the cycle like ``dissipated``, to
# which the four add up to rounding (a few units in the last place of the cycle's total).
# Files written before the channels existed have none: they load without these keys (absent,
# never zeros that would not add up nor NaN), and a run resumed from such a checkpoint file
# carries none either.
ENERGY_CHANNEL_KEYS = ("dissipated_normal_grain", "dissipated_tangential_grain",
                       "dissipated_normal_base", "dissipated_tangential_base")
# Per-cycle energy ledger: kinetic* and potential* at the end of each cycle, work_base,
# work_walls (the box's flat walls: the soft engine's reflections, an O(dt) artefact of its
# drift booked so that the ledger closes; 0 in the hard engine), dissipated and its channels
# summed over it (core/cycle_record.hpp), and kinetic_fluctuation
# (the translational kinetic energy relative to the centre-of-mass velocity) at the end of each
# cycle, from which Result.fluidization is computed.
ENERGY_KEYS = ("kinetic", "potential", "work_base", "work_walls", "dissipated", "kinetic_translational",
               "kinetic_rotational", "potential_gravity", "potential_elastic") + \
    ENERGY_CHANNEL_KEYS + ("kinetic_fluctuation",)
# The keys that files written before them lack (they load absent).
ENERGY_OPTIONAL_KEYS = ENERGY_CHANNEL_KEYS + ("kinetic_fluctuation", "work_walls")
# The instantaneous terms, also recorded at the start of the first measured cycle.
ENERGY_STATE_KEYS = ("kinetic", "potential", "kinetic_translational", "kinetic_rotational",
                     "potential_gravity", "potential_elastic")


def energy_from_group(group: Any) -> dict[str, np.ndarray]:
    """The per-cycle energy datasets of a file's ``/cycles/energy`` group (or any mapping of
    arrays): every key of ENERGY_KEYS, those of ENERGY_OPTIONAL_KEYS only where present (a
    KeyError for a missing one of the others)."""
    return {k: group[k][()] for k in ENERGY_KEYS if k in group or k not in ENERGY_OPTIONAL_KEYS}


def same_values(a: Any, b: Any) -> bool:
    """Exact equality of nested results: arrays element by element with equal shape and dtype
    kind, dicts key by key, dataclasses field by field (fields marked compare=False skipped)."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        return a.shape == b.shape and a.dtype.kind == b.dtype.kind and bool(np.array_equal(a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same_values(a[k], b[k]) for k in a)
    if dataclasses.is_dataclass(a) and type(a) is type(b) and not isinstance(a, Scene):
        return all(same_values(getattr(a, f.name), getattr(b, f.name))
                   for f in dataclasses.fields(a) if f.compare)
    return bool(a == b)


class _ExactEq:
    """``==`` compares every array exactly (dataclass eq would fail on numpy arrays)."""

    def __eq__(self, other: Any) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return same_values(self, other)

    __hash__ = None  # type: ignore[assignment]


@dataclass(eq=False)
class Profile(_ExactEq):
    """Stratified flow v(z): block mean ± standard error per stratum (the paper's Fig. 5).
    ``z`` is the stratum centre above the valleys of the base, ``count`` the mean number of
    members per cycle."""
    z: np.ndarray
    velocity: np.ndarray
    error: np.ndarray
    count: np.ndarray

    def table(self) -> str:
        """The profile as a text table: z | v | err | count."""
        lines = [f"{'z':>6} | {'v':>10} | {'err':>9} | {'count':>7}",
                 f"{'-' * 6}-+-{'-' * 10}-+-{'-' * 9}-+-{'-' * 7}"]
        for z, v, e, c in zip(self.z, self.velocity, self.error, self.count):
            lines.append(f"{z:6.2f} | {v:+10.5f} | {e:9.5f} | {c:7.2f}")
        return "\n".join(lines)


@dataclass(eq=False)
class Strata(_ExactEq):
    """Per-cycle stratum data: ``velocity`` and ``count`` are (cycles x strata); the velocity of
    an empty stratum is stored as 0 (its count says it is empty)."""
    z: np.ndarray
    velocity: np.ndarray
    count: np.ndarray


@dataclass(eq=False)
class Frames(_ExactEq):
    """Stored configurations at cycle boundaries; the last one is the final state.
    ``positions`` and ``velocities`` are (frames x N x 2), ``omegas`` (the spins) (frames x N);
    ``diameters`` is (N,), the same for every frame; ``base_offset`` the base's height per
    frame. Run files written before layout 3 hold positions only: their ``velocities`` and
    ``omegas`` load as None."""
    time: np.ndarray
    positions: np.ndarray
    diameters: np.ndarray
    base_offset: np.ndarray
    velocities: np.ndarray | None = None
    omegas: np.ndarray | None = None


@dataclass(eq=False)
class Result(_ExactEq):
    """The outcome of ``sawflow.run`` (or ``sawflow.load``).

    flow, flow_err: overall horizontal flow velocity, mean of block means ± standard error.
    profile: stratified v(z) (:class:`Profile`).
    energy: per-cycle ledger, numpy arrays keyed by ENERGY_KEYS; ``energy_initial`` holds the
        instantaneous terms at the start of the first measured cycle, so that
        ``closure_residual()`` covers every cycle.
    cycles: per-cycle ``time`` (end of cycle), ``flow`` and ``top_wall_hits``.
    strata: per-cycle stratum velocities and counts (:class:`Strata`).
    frames: stored configurations (:class:`Frames`), the final state last.
    statistics: the engine's statistics over the whole run (``SoftEngine.statistics`` /
        ``HardEngine.statistics``: steps and neighbour-list builds, or events by kind).
    checkpoint: the engine checkpoint of the final state when the run was checkpointed.
    provenance: what a loaded run file says about its writing (``layout_version``, ``created``,
        ``command_line``, ``host``); empty for a run not loaded from a file, and not compared.
    """
    scene: Scene
    engine: str
    flow: float
    flow_err: float
    profile: Profile
    energy: dict[str, np.ndarray]
    energy_initial: dict[str, float]
    cycles: dict[str, np.ndarray]
    strata: Strata
    frames: Frames
    wall_seconds: float
    blocks_used: int = 0
    statistics: dict[str, int | float] = field(default_factory=dict)
    checkpoint: dict[str, Any] | None = None
    sawflow_version: str = ""
    path: str | None = field(default=None, compare=False)
    provenance: dict[str, Any] = field(default_factory=dict, compare=False)

    # The final state, for snapshot plots.
    @property
    def positions(self) -> np.ndarray:
        return self.frames.positions[-1]

    @property
    def diameters(self) -> np.ndarray:
        return self.frames.diameters

    @property
    def base_offset(self) -> float:
        return float(self.frames.base_offset[-1])

    @property
    def time(self) -> float:
        return float(self.frames.time[-1])

    @property
    def fluidization(self) -> float | None:
        """The fluidization measure: the granular temperature at the base's lowest point in
        units of the energy needed to lift a grain by its diameter,

            theta = < K_fluct / N >_cycles / (m g d),

        where K_fluct = sum_i m_i |v_i - V|^2 / 2 is the translational kinetic energy relative to
        the layer's centre-of-mass velocity V at the end of each measured cycle (the lowest point
        of the base, ``energy["kinetic_fluctuation"]``; K_fluct / N is the 2-D granular temperature
        with k_B = 1), averaged over the measured cycles, and m = <d_i^2> and d = <d_i> are the
        mean grain mass (m = d^2, shared/DESIGN.md) and diameter.  theta << 1: the layer moves
        with the base as a near-solid at the lowest point; theta of order 1 and above: the
        grains' random motion there carries them a diameter or more against gravity, a fluidized
        layer (no sharp threshold is claimed).  It costs one O(N) pass per cycle.  None for
        a scene without gravity (no scale g d) or a run file written before the measure existed.
        """
        k = self.energy.get("kinetic_fluctuation")
        if k is None or len(k) == 0 or not self.scene.gravity > 0.0:
            return None
        d = np.asarray(self.frames.diameters, dtype=np.float64)
        return float(np.mean(k) / len(d) / (np.mean(d * d) * self.scene.gravity * np.mean(d)))

    def closure_residual(self) -> np.ndarray:
        """Per cycle: change of kinetic + potential minus (work_base + work_walls - dissipated);
        O(dt^2) for the soft engine, rounding for the hard one. Files from before work_walls
        was booked lack it (taken as 0 here: their soft runs with reflections do not close)."""
        e_end = self.energy["kinetic"] + self.energy["potential"]
        e_start = np.concatenate(
            [[self.energy_initial["kinetic"] + self.energy_initial["potential"]], e_end[:-1]])
        walls = self.energy.get("work_walls", 0.0)
        return (e_end - e_start) - (self.energy["work_base"] + walls - self.energy["dissipated"])

    def __repr__(self) -> str:
        return (f"<sawflow.Result {self.engine}: flow = {self.flow:.6g} ± {self.flow_err:.2g} "
                f"over {len(self.cycles['flow'])} cycles, {len(self.profile.z)} strata>")
