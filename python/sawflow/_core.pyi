"""
sawflow C++ core: scene structs, observers, the soft-disk and the event-driven engines
"""
from __future__ import annotations
import collections.abc
import numpy
import numpy.typing
import typing
__all__: list[str] = ['Base', 'BaseGeometry', 'Box', 'CollisionResult', 'Contact', 'CycleRecord', 'Drive', 'EnergyLedger', 'Grains', 'HardEngine', 'HardParams', 'Measure', 'Scene', 'SoftEngine', 'SoftParams', 'binary_collision', 'block_statistics', 'build_base_geometry', 'grain_base_impact_speed', 'grain_grain_impact_speed', 'profile_height']
class Box:
    periodic_y: bool
    def __init__(self) -> None:
        ...
    def validate(self) -> None:
        ...
    @property
    def height(self) -> float:
        ...
    @height.setter
    def height(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def width(self) -> float:
        ...
    @width.setter
    def width(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
class Grains:
    def __init__(self) -> None:
        ...
    def count(self) -> int:
        ...
    def validate(self) -> None:
        ...
    @property
    def columns(self) -> int:
        ...
    @columns.setter
    def columns(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def diameter_max(self) -> float:
        ...
    @diameter_max.setter
    def diameter_max(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def diameter_min(self) -> float:
        ...
    @diameter_min.setter
    def diameter_min(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def initial_speed(self) -> float:
        ...
    @initial_speed.setter
    def initial_speed(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def layers(self) -> int:
        ...
    @layers.setter
    def layers(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def seed(self) -> int:
        ...
    @seed.setter
    def seed(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
class Base:
    kind: str
    surface: str
    def __init__(self) -> None:
        ...
    def validate(self) -> None:
        ...
    @property
    def asymmetry(self) -> float:
        ...
    @asymmetry.setter
    def asymmetry(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def disk_diameter(self) -> float:
        ...
    @disk_diameter.setter
    def disk_diameter(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def disk_spacing(self) -> float:
        ...
    @disk_spacing.setter
    def disk_spacing(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def height(self) -> float:
        ...
    @height.setter
    def height(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def teeth(self) -> int:
        ...
    @teeth.setter
    def teeth(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
class Drive:
    def __init__(self) -> None:
        ...
    def period(self) -> float:
        ...
    def validate(self) -> None:
        ...
    @property
    def amplitude(self) -> float:
        ...
    @amplitude.setter
    def amplitude(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def frequency(self) -> float:
        ...
    @frequency.setter
    def frequency(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
class Contact:
    repulsion: str
    def __init__(self) -> None:
        ...
    def validate(self) -> None:
        ...
    @property
    def gamma_n(self) -> float:
        ...
    @gamma_n.setter
    def gamma_n(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def gamma_s(self) -> float:
        ...
    @gamma_s.setter
    def gamma_s(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def k(self) -> float:
        ...
    @k.setter
    def k(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def mu(self) -> float:
        ...
    @mu.setter
    def mu(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def stiffness_scale(self) -> float:
        ...
    @stiffness_scale.setter
    def stiffness_scale(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
class SoftParams:
    def __init__(self) -> None:
        ...
    def validate(self) -> None:
        ...
    @property
    def dt(self) -> float:
        ...
    @dt.setter
    def dt(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def skin(self) -> float:
        ...
    @skin.setter
    def skin(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def spatial_order_grains(self) -> int:
        ...
    @spatial_order_grains.setter
    def spatial_order_grains(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
class HardParams:
    restitution_law: str
    tangential: str
    def __init__(self) -> None:
        ...
    def validate(self) -> None:
        ...
    @property
    def beta0(self) -> float:
        ...
    @beta0.setter
    def beta0(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def max_event_rate(self) -> float:
        ...
    @max_event_rate.setter
    def max_event_rate(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def mu(self) -> float:
        ...
    @mu.setter
    def mu(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def restitution(self) -> float:
        ...
    @restitution.setter
    def restitution(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def restitution_speed(self) -> list[float]:
        ...
    @restitution_speed.setter
    def restitution_speed(self, arg0: collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex]) -> None:
        ...
    @property
    def restitution_value(self) -> list[float]:
        ...
    @restitution_value.setter
    def restitution_value(self, arg0: collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex]) -> None:
        ...
    @property
    def tc(self) -> float:
        ...
    @tc.setter
    def tc(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def velocity_threshold(self) -> float:
        ...
    @velocity_threshold.setter
    def velocity_threshold(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
class Measure:
    def __init__(self) -> None:
        ...
    def validate(self) -> None:
        ...
    @property
    def blocks(self) -> int:
        ...
    @blocks.setter
    def blocks(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def cycles(self) -> int:
        ...
    @cycles.setter
    def cycles(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def equilibration(self) -> int:
        ...
    @equilibration.setter
    def equilibration(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def stratum(self) -> float:
        ...
    @stratum.setter
    def stratum(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
class Scene:
    base: Base
    box: Box
    contact: Contact
    drive: Drive
    grains: Grains
    hard: HardParams
    measure: Measure
    soft: SoftParams
    def __init__(self) -> None:
        ...
    def validate(self) -> None:
        ...
    @property
    def gravity(self) -> float:
        ...
    @gravity.setter
    def gravity(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
class EnergyLedger:
    def kinetic(self) -> float:
        ...
    def potential(self) -> float:
        ...
    def total(self) -> float:
        ...
    @property
    def dissipated(self) -> float:
        ...
    @property
    def dissipated_normal_base(self) -> float:
        ...
    @property
    def dissipated_normal_grain(self) -> float:
        ...
    @property
    def dissipated_tangential_base(self) -> float:
        ...
    @property
    def dissipated_tangential_grain(self) -> float:
        ...
    @property
    def kinetic_fluctuation(self) -> float:
        ...
    @property
    def kinetic_rotational(self) -> float:
        ...
    @property
    def kinetic_translational(self) -> float:
        ...
    @property
    def potential_elastic(self) -> float:
        ...
    @property
    def potential_gravity(self) -> float:
        ...
    @property
    def work_base(self) -> float:
        ...
    @property
    def work_walls(self) -> float:
        ...
class CycleRecord:
    @property
    def cycle(self) -> int:
        ...
    @property
    def energy(self) -> EnergyLedger:
        ...
    @property
    def flow(self) -> float:
        ...
    @property
    def stratum_count(self) -> numpy.typing.NDArray[numpy.int64]:
        ...
    @property
    def stratum_displacement(self) -> numpy.typing.NDArray[numpy.float64]:
        ...
    @property
    def time_end(self) -> float:
        ...
    @property
    def top_wall_hits(self) -> int:
        ...
class BaseGeometry:
    def empty(self) -> bool:
        ...
    @property
    def disk_diameter(self) -> float:
        ...
    @property
    def disk_x(self) -> numpy.typing.NDArray[numpy.float64]:
        ...
    @property
    def disk_y(self) -> numpy.typing.NDArray[numpy.float64]:
        ...
    @property
    def max_height(self) -> float:
        ...
    @property
    def vertex_x(self) -> numpy.typing.NDArray[numpy.float64]:
        ...
    @property
    def vertex_y(self) -> numpy.typing.NDArray[numpy.float64]:
        ...
class SoftEngine:
    default_grains_per_thread: typing.ClassVar[int] = 2048
    default_spatial_order_grains: typing.ClassVar[int] = 1
    max_threads: typing.ClassVar[int] = 1024
    @staticmethod
    def default_threads() -> int:
        """
        Every core this process may run on (its CPU affinity).
        """
    @staticmethod
    def max_stable_dt(scene: Scene) -> float:
        ...
    @typing.overload
    def __init__(self, scene: Scene) -> None:
        ...
    @typing.overload
    def __init__(self, scene: Scene, threads: typing.SupportsInt | typing.SupportsIndex) -> None:
        """
        threads: how many threads a step uses (any count gives the same trajectory bit for bit)
        """
    def advance_cycles(self, n: typing.SupportsInt | typing.SupportsIndex) -> list[CycleRecord]:
        """
        Advance by n whole cycles; returns their CycleRecords.
        """
    def advance_to(self, t: typing.SupportsFloat | typing.SupportsIndex) -> list[CycleRecord]:
        """
        Advance to the last step at or before t; returns the cycles completed on the way.
        """
    def checkpoint(self) -> dict:
        ...
    def energy(self) -> EnergyLedger:
        ...
    def restore(self, checkpoint: dict) -> None:
        ...
    def set_state(self, positions: typing.Any = None, velocities: typing.Any = None, omegas: typing.Any = None, diameters: typing.Any = None) -> None:
        """
        Replace any subset of the state (None = keep).
        """
    @property
    def base_offset(self) -> float:
        ...
    @property
    def cycle(self) -> int:
        ...
    @property
    def diameters(self) -> numpy.typing.NDArray[numpy.float64]:
        ...
    @property
    def dt(self) -> float:
        ...
    @property
    def grains_per_thread(self) -> int:
        """
        A step uses at most one thread per this many grains (default 2048; small layers run serially).
        """
    @grains_per_thread.setter
    def grains_per_thread(self, arg1: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def masses(self) -> numpy.typing.NDArray[numpy.float64]:
        ...
    @property
    def neighbour_rebuilds(self) -> int:
        ...
    @property
    def omegas(self) -> numpy.typing.NDArray[numpy.float64]:
        ...
    @property
    def period(self) -> float:
        ...
    @property
    def positions(self) -> numpy.typing.NDArray[numpy.float64]:
        ...
    @property
    def size(self) -> int:
        ...
    @property
    def spatial_order_grains(self) -> int:
        """
        Layers of at least this many grains (default 1: every layer) are kept internally in a spatial order, renumbered at every cycle boundary and set_state: faster, the same trajectory for any thread count, different from the user's order's in rounding only (4096: the bits of the versions up to 5367ab1, 2026-12-17). The interface is always in the user's order. A change renumbers the layer at once.
        """
    @spatial_order_grains.setter
    def spatial_order_grains(self, arg1: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def step(self) -> int:
        ...
    @property
    def threads(self) -> int:
        """
        Threads a step uses, 1 to max_threads (the trajectory does not depend on it).
        """
    @threads.setter
    def threads(self, arg1: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def threads_used(self) -> int:
        """
        The threads a step of this layer uses: threads, at most one per grains_per_thread grains.
        """
    @property
    def time(self) -> float:
        ...
    @property
    def top_wall_hits(self) -> int:
        ...
    @property
    def velocities(self) -> numpy.typing.NDArray[numpy.float64]:
        ...
    @property
    def x_unwrapped(self) -> numpy.typing.NDArray[numpy.float64]:
        ...
class HardEngine:
    def __init__(self, scene: Scene) -> None:
        ...
    def advance_cycles(self, n: typing.SupportsInt | typing.SupportsIndex) -> list[CycleRecord]:
        """
        Advance by n whole cycles; returns their CycleRecords.
        """
    def advance_to(self, t: typing.SupportsFloat | typing.SupportsIndex) -> list[CycleRecord]:
        """
        Process every event up to t and synchronise all grains at t; returns the cycles completed on the way.
        """
    def checkpoint(self) -> dict:
        ...
    def energy(self) -> EnergyLedger:
        ...
    def restore(self, checkpoint: dict) -> None:
        ...
    def set_check_overlaps(self, on: bool) -> None:
        ...
    def set_state(self, positions: typing.Any = None, velocities: typing.Any = None, omegas: typing.Any = None, diameters: typing.Any = None) -> None:
        """
        Replace any subset of the state (None = keep).
        """
    @property
    def base_offset(self) -> float:
        ...
    @property
    def cycle(self) -> int:
        ...
    @property
    def diameters(self) -> numpy.typing.NDArray[numpy.float64]:
        ...
    @property
    def masses(self) -> numpy.typing.NDArray[numpy.float64]:
        ...
    @property
    def max_overlap(self) -> float:
        ...
    @property
    def omegas(self) -> numpy.typing.NDArray[numpy.float64]:
        ...
    @property
    def period(self) -> float:
        ...
    @property
    def positions(self) -> numpy.typing.NDArray[numpy.float64]:
        ...
    @property
    def size(self) -> int:
        ...
    @property
    def statistics(self) -> dict:
        ...
    @property
    def time(self) -> float:
        ...
    @property
    def top_wall_hits(self) -> int:
        ...
    @property
    def velocities(self) -> numpy.typing.NDArray[numpy.float64]:
        ...
    @property
    def x_unwrapped(self) -> numpy.typing.NDArray[numpy.float64]:
        ...
class CollisionResult:
    @property
    def contact_time(self) -> float:
        ...
    @property
    def max_overlap(self) -> float:
        ...
    @property
    def restitution(self) -> float:
        ...
    @property
    def v_out(self) -> float:
        ...
def binary_collision(contact: Contact, v_in: typing.SupportsFloat | typing.SupportsIndex, sigma: typing.SupportsFloat | typing.SupportsIndex = 1.0, m_red: typing.SupportsFloat | typing.SupportsIndex = 0.5) -> CollisionResult:
    """
    The exact head-on collision (GSL rk8pd) of the [contact] law, stiffness_scale applied: normal restitution, contact time, exit speed and largest overlap at impact speed v_in, for pair diameter sigma and reduced mass m_red (1/2: two unit grains; a grain's mass against the infinitely massive base).
    """
def block_statistics(numerator: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], weight: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], blocks: typing.SupportsInt | typing.SupportsIndex) -> tuple[float, float, int]:
    """
    Mean of block means of sum(numerator)/sum(weight) and its standard error: (mean, error, blocks_used).
    """
def build_base_geometry(base: Base, width: typing.SupportsFloat | typing.SupportsIndex) -> BaseGeometry:
    """
    The base profile and its covering disks in the base frame (valleys at y = 0).
    """
def grain_base_impact_speed(scene: Scene) -> float:
    """
    The grain-base impact-speed scale of the soft step limit: A 2 pi f + sqrt(2 g (y_first + A)) + v0 (0 without a base).
    """
def grain_grain_impact_speed(scene: Scene) -> float:
    """
    The grain-grain impact-speed scale of the soft step limit: A 2 pi f + sqrt(2 g (y_top + A)) + 2 v0.
    """
def profile_height(geometry: BaseGeometry, width: typing.SupportsFloat | typing.SupportsIndex, x: typing.SupportsFloat | typing.SupportsIndex) -> float:
    """
    Height of the base polyline at x (base frame).
    """
