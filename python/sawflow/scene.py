"""The scene: every physical and measurement parameter of a run (shared/DESIGN.md, "Interfaces").

A :class:`Scene` is a tree of frozen dataclasses whose tables and field names are those of the
scene TOML; a missing key takes the value of Levanon & Rapaport, PRE 64, 011304 (2001)::

    gravity = 5.0
    [box]     width = 90.0  height = 80.0  periodic_y = false
    [grains]  columns = 90  layers = 4  diameter_min = 0.9  diameter_max = 1.0
              initial_speed = 0.1  seed = 1
    [base]    kind = "sawtooth"  teeth = 10  height = 2.0  asymmetry = 0.99
              surface = "disks"  disk_diameter = 0.33  disk_spacing = 0.165
    [drive]   amplitude = 1.0  frequency = 0.5
    [contact] repulsion = "wca"  gamma_n = 5.0  gamma_s = 5.0  mu = 0.5  k = 1000.0
    [soft]    dt = 0.005  skin = 0.6  spatial_order_grains = 1
    [hard]    restitution = 0.9  mu = 0.5  beta0 = 0.3  tc = 1e-4
              velocity_threshold = 1e-3  max_event_rate = 1e6
    [measure] cycles = 1000  blocks = 10  stratum = 1.2  equilibration = 0

``hard.restitution`` takes three forms: a constant coefficient (``0.9``), ``"soft"`` (tabulated
from binary collisions of the [contact] law) or a table ``[[v, e], ...]`` of normal approach
speeds and coefficients, interpolated linearly in v (stored as a tuple of (v, e) tuples, so that
a scene stays hashable).

Python checks only the shape of the input: unknown tables and keys, and types (a string where a
number is expected, a float for an integer count, a number for a flag, a malformed restitution
table). Every range check lives in one place, the C++ ``validate()`` of ``core/scene.hpp``,
which :meth:`Scene.validate` calls. Integers are accepted for float fields and stored as floats.

A new key must default to the behaviour of the code before it (sweeps name their points by the
keys that differ from the defaults, so finished points stay valid); changing an existing default
changes the result of every scene that relies on it, so it bumps ``sawflow.sweeps.POINT_FORMAT``.
"""


import dataclasses
import numbers
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import tomli_w

__all__ = [
    "Box", "Grains", "Base", "Drive", "Contact", "Soft", "Hard", "Measure", "Scene", "Restitution",
    "parse_assignment", "key_metadata", "PRESETS", "preset_keys",
]

# Named protocols (``Scene.preset``, ``sawflow run/sweep --preset``): the keys each one sets.
# ``paper`` is Levanon & Rapaport's protocol and model exactly (leapfrog dt = 0.005, 1000 cycles
# in 10 blocks, no equilibration stated; WCA with gamma_n = gamma_s = 5, mu = 0.5), the values
# of the default scene. ``fast`` and ``accurate`` change the numerical protocol only (dt, cycles,
# blocks, equilibration) and leave the model as it is; their costs and errors on the paper's
# scenes were measured by validation/speed_accuracy.py (docs/validation/speed_accuracy.md, the
# README's "Presets"), which says why these values.
PRESETS: dict[str, dict[str, Any]] = {
    "fast": {"soft.dt": 0.005, "measure.cycles": 200, "measure.blocks": 10,
             "measure.equilibration": 20},
    "paper": {"soft.dt": 0.005, "measure.cycles": 1000, "measure.blocks": 10,
              "measure.equilibration": 0, "contact.repulsion": "wca", "contact.gamma_n": 5.0,
              "contact.gamma_s": 5.0, "contact.mu": 0.5, "contact.stiffness_scale": 1.0},
    "accurate": {"soft.dt": 0.0025, "measure.cycles": 4000, "measure.blocks": 40,
                 "measure.equilibration": 100},
}


def preset_keys(name: str) -> dict[str, Any]:
    """The dotted scene keys and values of preset ``name`` (a copy); ValueError naming the
    allowed presets for another name."""
    if name not in PRESETS:
        raise ValueError(f"preset {name!r}: expected one of {', '.join(PRESETS)}")
    return dict(PRESETS[name])


def _describe(value: Any) -> str:
    return f"{value!r} ({type(value).__name__})"


def _is_number(value: Any) -> bool:
    """A real number, but not a flag (bool is an Integral in Python)."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


class Restitution:
    """The field type of ``hard.restitution``: its value is a float (a constant coefficient),
    the string ``"soft"`` or a tuple of (v, e) float pairs (a table). The C++ struct spells the
    three forms out as ``restitution_law`` and its parameters (core/scene.hpp, HardParams)."""

    FORMS = ('a number in (0, 1], "soft" (tabulated from the [contact] soft law) or a table '
             '[[v, e], ...] of normal approach speeds v and restitution coefficients e')

    @classmethod
    def check(cls, key: str, value: Any) -> float | str | tuple[tuple[float, float], ...]:
        """The value in its stored form, or ValueError naming key, value and the forms."""
        if isinstance(value, str) and value == "soft":
            return value
        if _is_number(value):
            return float(value)
        if isinstance(value, (list, tuple, np.ndarray)):
            table = []
            for k, point in enumerate(value):
                if not (isinstance(point, (list, tuple, np.ndarray)) and len(point) == 2
                        and all(_is_number(x) for x in point)):
                    raise ValueError(f"{key} = {_describe(value)}: point {k} is {point!r}, not a "
                                     f"pair [v, e] of numbers; expected {cls.FORMS}")
                table.append((float(point[0]), float(point[1])))
            return tuple(table)   # an empty table is a range error, reported by C++
        raise ValueError(f"{key} = {_describe(value)}: expected {cls.FORMS}")

    @classmethod
    def parse(cls, key: str, text: str) -> float | str | tuple[tuple[float, float], ...]:
        """A command-line value: TOML syntax (``0.5``, ``[[0, 0.9], [1, 0.6]]``, ``"soft"``) or
        the bare word ``soft``."""
        try:
            value = tomllib.loads(f"value = {text}")["value"]
        except tomllib.TOMLDecodeError:
            value = text
        return cls.check(key, value)

    @staticmethod
    def core_fields(value: float | str | tuple) -> dict[str, Any]:
        """The C++ HardParams fields that spell out one value."""
        if value == "soft":
            return {"restitution_law": "soft"}
        if isinstance(value, tuple):
            return {"restitution_law": "table", "restitution_speed": [v for v, _ in value],
                    "restitution_value": [e for _, e in value]}
        return {"restitution_law": "constant", "restitution": value}


def _check_value(key: str, kind: type, value: Any) -> Any:
    """The value converted to the field's type, or ValueError naming key, value and type."""
    if kind is Restitution:
        return Restitution.check(key, value)
    if kind is bool:
        if isinstance(value, (bool, np.bool_)):
            return bool(value)
        raise ValueError(f"{key} = {_describe(value)}: expected true or false")
    if kind is int:
        if isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_)):
            return int(value)
        raise ValueError(f"{key} = {_describe(value)}: expected an integer")
    if kind is float:
        if _is_number(value):
            return float(value)
        raise ValueError(f"{key} = {_describe(value)}: expected a number")
    if kind is str:
        if isinstance(value, str):
            return value
        raise ValueError(f"{key} = {_describe(value)}: expected a string")
    raise TypeError(f"unsupported field type {kind!r} for {key}")   # pragma: no cover


class _Table:
    """Mixin for the tables: type checking on construction, dict conversion."""

    _table: str = ""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            key = f"{self._table}.{f.name}" if self._table else f.name
            object.__setattr__(self, f.name, _check_value(key, f.type, getattr(self, f.name)))

    @classmethod
    def keys(cls) -> list[str]:
        return [f.name for f in dataclasses.fields(cls)]

    @classmethod
    def field_type(cls, name: str) -> type:
        return {f.name: f.type for f in dataclasses.fields(cls)}[name]

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]):
        if not isinstance(d, Mapping):
            raise ValueError(f"[{cls._table}] = {_describe(d)}: expected a table of "
                             f"keys {', '.join(cls.keys())}")
        unknown = [k for k in d if k not in cls.keys()]
        if unknown:
            raise ValueError(f"unknown key '{cls._table}.{unknown[0]}' in the scene; valid keys "
                             f"of [{cls._table}]: {', '.join(cls.keys())}")
        return cls(**d)

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def core_fields(self) -> dict[str, Any]:
        """The fields of the C++ struct, by name; the same as to_dict() unless a table says
        otherwise."""
        return self.to_dict()


def _key(default: Any, unit: str, allowed: str, doc: str):
    """A scene key: its default and, as dataclass field metadata, its unit (reduced units, see
    docs/reference.md: d, tau, eps, m; "1" dimensionless, "" none), the allowed range as the C++
    ``validate()`` enforces it for this key alone (``> 0``, ``>= 1``, ``(0, 1]``, ``[-1, 1]``,
    ``a | b`` for choices, "" for a flag) and a one-line meaning. The reference (sawflow.docs)
    and the commented template (``sawflow scene``) are generated from these, and a test probes
    ``validate()`` just inside and just outside every stated bound."""
    return field(default=default, metadata={"unit": unit, "allowed": allowed, "doc": doc})


def key_metadata() -> dict[str, dict[str, Any]]:
    """Every scene key by dotted name: type, default, unit, allowed range and meaning."""
    out: dict[str, dict[str, Any]] = {}
    for name, kind in _SCALARS.items():
        f = {x.name: x for x in dataclasses.fields(Scene)}[name]
        out[name] = {"type": kind, "default": f.default, **f.metadata}
    for table, cls in _TABLES.items():
        for f in dataclasses.fields(cls):
            out[f"{table}.{f.name}"] = {"type": f.type, "default": f.default, **f.metadata}
    return out


# Field annotations are the real types (not strings), so that _Table can check against them.

@dataclass(frozen=True)
class Box(_Table):
    """Periodic width L and a reflecting top wall (or a periodic bulk box)."""
    _table = "box"
    width: float = _key(90.0, 'd', '> 0',
        "periodic width L of the system (x direction); at least grains.columns x "
        "grains.diameter_max")
    height: float = _key(80.0, 'd', '> 0',
        "height of the reflecting top wall (y); must clear the initial grid, and should be well "
        "above the layer (top-wall hits are counted and reported)")
    periodic_y: bool = _key(False, '', '',
        "periodic in y too (a bulk box): needs base.kind = \"none\" and gravity = 0")


@dataclass(frozen=True)
class Grains(_Table):
    """The initial grid: columns x layers grains, diameters uniform in [min, max]."""
    _table = "grains"
    columns: int = _key(90, '1', '>= 1',
        "grains per row of the initial square grid (unit spacing, evenly across box.width)")
    layers: int = _key(4, '1', '>= 1',
        "rows of the initial grid: the nominal layer thickness h of the paper")
    diameter_min: float = _key(0.9, 'd', '> 0',
        "smallest grain diameter; diameters are uniform in [diameter_min, diameter_max]; must not"
        " exceed diameter_max")
    diameter_max: float = _key(1.0, 'd', '(0, 1]',
        "largest grain diameter: the unit of length, so at most 1 (the grid spacing)")
    initial_speed: float = _key(0.1, 'd/tau', '>= 0',
        "magnitude of the small random initial velocities")
    seed: int = _key(1, '1', '[0, 4294967295]',
        "seed of GSL's mt19937 (32 bits) for diameters and initial velocities")


@dataclass(frozen=True)
class Base(_Table):
    """The vibrating base: sawtooth | flat | none, covered by disks or exact segments."""
    _table = "base"
    kind: str = _key("sawtooth", '', 'sawtooth | flat | none',
        "shape of the vibrated base: the sawtooth of the paper, a straight plate, or no base "
        "(bulk box)")
    teeth: int = _key(10, '1', '>= 1',
        "number of teeth s across the periodic width")
    height: float = _key(2.0, 'd', '> 0',
        "tooth height (sawtooth only; any finite value for flat and none)")
    asymmetry: float = _key(0.99, '1', '(0, 1)',
        "fraction of a tooth's width taken by its gently rising face (the paper's 99:1 is 0.99); "
        "grains climb in +x")
    surface: str = _key("disks", '', 'disks | segments',
        "the base as the paper's small disks along the profile, or as the exact polyline")
    disk_diameter: float = _key(0.33, 'd', '> 0',
        "diameter of the base disks")
    disk_spacing: float = _key(0.165, 'd', '> 0',
        "distance between neighbouring base disk centres along the profile; at most disk_diameter")


@dataclass(frozen=True)
class Drive(_Table):
    """Base motion y_b(t) = amplitude sin(2 pi frequency t)."""
    _table = "drive"
    amplitude: float = _key(1.0, 'd', '>= 0',
        "amplitude A of the base motion y_b(t) = A sin(2 pi f t)")
    frequency: float = _key(0.5, '1/tau', '> 0',
        "frequency f of the base motion; the period is 1/f")


@dataclass(frozen=True)
class Contact(_Table):
    """Contact law: wca | linear repulsion, normal/transverse damping, Coulomb mu, linear k.

    ``stiffness_scale`` (lambda, default 1): a stiffer contact at the same restitution. The law's
    stiffness is multiplied by lambda (linear: k; WCA: its energy scale epsilon), gamma_n and
    gamma_s by sqrt(lambda), and the soft engine's step ``soft.dt`` is divided by sqrt(lambda).
    For the linear law e_n and the tangential outcome stay exactly those of lambda = 1 while the
    contact time shrinks by sqrt(lambda); for WCA the outcome at impact speed v is that of
    lambda = 1 at v / sqrt(lambda) (the same low-speed limit, e.g. e_n -> 0.19 grain-grain). The
    hard engine's "soft" restitution and tangential tables use the scaled contact too.
    """
    _table = "contact"
    repulsion: str = _key("wca", '', 'wca | linear',
        "repulsive contact law: WCA-cut Lennard-Jones (the paper) or linear overlap k (sigma - r)")
    gamma_n: float = _key(5.0, 'm/tau', '>= 0',
        "normal viscous damping coefficient gamma_n")
    gamma_s: float = _key(5.0, 'm/tau', '>= 0',
        "transverse (tangential) viscous damping coefficient gamma_s; 0 removes rotation")
    mu: float = _key(0.5, '1', '>= 0',
        "Coulomb limit of the transverse force, mu |f_r + f_n|")
    k: float = _key(1000.0, 'eps/d^2', '> 0',
        "stiffness of the linear-overlap law (used when repulsion = \"linear\")")
    stiffness_scale: float = _key(1.0, '1', '> 0',
        "lambda: the law's stiffness (k, or the WCA energy scale) times lambda, gamma_n and gamma_s "
        "times sqrt(lambda), soft.dt over sqrt(lambda): contact time / sqrt(lambda), the same "
        "restitution (exactly for the linear law)")


@dataclass(frozen=True)
class Soft(_Table):
    """Soft-engine numerics: time step, Verlet-list skin and the spatial order's threshold."""
    _table = "soft"
    dt: float = _key(0.005, 'tau', '> 0',
        "leapfrog time step (soft engine), adjusted down to a whole number of steps per period; "
        "refused above the scene's stability limit (SoftEngine.max_stable_dt: the KDK bound "
        "at the stiffness of the scene's fastest expected impacts, with margins, "
        "core/soft_step_limit.hpp) and below a millionth of the drive period")
    skin: float = _key(0.6, 'd', '> 0',
        "Verlet neighbour-list skin (soft engine); changes speed only, never the trajectory")
    spatial_order_grains: int = _key(1, '1', '>= 1',
        "a layer of at least this many grains runs in the soft engine's internal spatial order "
        "(faster: 5-16 % on the paper's flowing layers, and on two threads much faster; the "
        "trajectory differs from the user's order's in rounding only); 4096 gives the bits of "
        "the versions up to 5367ab1 (2026-12-17), a value above the layer's size the user's order")


@dataclass(frozen=True)
class Hard(_Table):
    """Event-driven engine: normal restitution (a constant, "soft" or a (v, e) table), Walton's
    mu and beta0, and the two guards against inelastic collapse (the TC-model time and the
    elastic velocity threshold) plus the event-storm bound (events per grain per unit time).

    ``tangential``: "walton" (Walton's rule with ``mu`` and ``beta0``) or "soft" (the tangential
    impulse tabulated from the exact binary soft collision with ``contact.gamma_s`` and
    ``contact.mu``: viscous with a Coulomb limit, the slip slows but never reverses; needs
    ``restitution = "soft"``; ``mu`` and ``beta0`` are then unused)."""
    _table = "hard"
    restitution: Restitution = _key(0.9, '1', '(0, 1]',
        "normal restitution e_n (hard engine): a number, \"soft\" (tabulated from binary collisions"
        " of the [contact] law) or a table [[v, e], ...] interpolated in the normal approach "
        "speed v (speeds increasing, >= 0; each e in (0, 1])")
    mu: float = _key(0.5, '1', '>= 0',
        "Coulomb friction of Walton's collision rule (hard engine)")
    beta0: float = _key(0.3, '1', '[-1, 1]',
        "tangential restitution of Walton's rule: -1 smooth, 1 perfectly rough")
    tangential: str = _key("walton", '', 'walton | soft',
        "tangential collision rule (hard engine): Walton's (mu, beta0) or \"soft\", tabulated from "
        "the exact binary soft collision (needs restitution = \"soft\")")
    tc: float = _key(1e-4, 'tau', '>= 0',
        "TC model: a collision within tc of a partner's previous one is elastic (guards against "
        "inelastic collapse)")
    velocity_threshold: float = _key(1e-3, 'd/tau', '>= 0',
        "collisions with a normal approach speed below this are elastic")
    max_event_rate: float = _key(1e6, '1/tau', '> 0',
        "events per grain per unit time past which the run stops as an event storm (a collapse)")

    def core_fields(self) -> dict[str, Any]:
        fields = self.to_dict()
        fields.update(Restitution.core_fields(fields.pop("restitution")))
        return fields


@dataclass(frozen=True)
class Measure(_Table):
    """Measured cycles, blocks for the error estimate, stratum thickness, equilibration cycles."""
    _table = "measure"
    cycles: int = _key(1000, '1', '>= 2',
        "measured base cycles (each from one lowest point of the base to the next)")
    blocks: int = _key(10, '1', '>= 2',
        "blocks for the error estimate (mean of block means +- standard error; one block has "
        "no spread, so at least 2); at most measure.cycles")
    stratum: float = _key(1.2, 'd', '> 0',
        "thickness of a stratum of height above the base valleys")
    equilibration: int = _key(0, '1', '>= 0',
        "cycles run and discarded before measuring")


_TABLES: dict[str, type] = {
    "box": Box, "grains": Grains, "base": Base, "drive": Drive, "contact": Contact,
    "soft": Soft, "hard": Hard, "measure": Measure,
}
_SCALARS: dict[str, type] = {"gravity": float}
# The C++ struct attribute of each table (core/scene.hpp names soft/hard SoftParams/HardParams,
# the Scene members are soft/hard).
_CORE_CLASSES = {"box": "Box", "grains": "Grains", "base": "Base", "drive": "Drive",
                 "contact": "Contact", "soft": "SoftParams", "hard": "HardParams",
                 "measure": "Measure"}


@dataclass(frozen=True)
class Scene:
    """A complete scene. Build it with defaults, ``Scene.from_toml(path)``,
    ``Scene.from_dict(d)`` or ``scene.replace(**{"base.teeth": 20})``."""
    gravity: float = _key(5.0, "d/tau^2", ">= 0", "gravitational acceleration g along -y "
                          "(the paper's 5 sets the time unit, see Units)")
    box: Box = field(default_factory=Box)
    grains: Grains = field(default_factory=Grains)
    base: Base = field(default_factory=Base)
    drive: Drive = field(default_factory=Drive)
    contact: Contact = field(default_factory=Contact)
    soft: Soft = field(default_factory=Soft)
    hard: Hard = field(default_factory=Hard)
    measure: Measure = field(default_factory=Measure)

    def __post_init__(self) -> None:
        for name, kind in _SCALARS.items():
            object.__setattr__(self, name, _check_value(name, kind, getattr(self, name)))
        for name, cls in _TABLES.items():
            value = getattr(self, name)
            if isinstance(value, Mapping):
                value = cls.from_dict(value)
                object.__setattr__(self, name, value)
            if not isinstance(value, cls):
                raise ValueError(f"[{name}] = {_describe(value)}: expected a sawflow.scene."
                                 f"{cls.__name__} or a table")

    # ---- construction -------------------------------------------------------------------

    @classmethod
    def keys(cls) -> list[str]:
        """Top-level names: the scalars and the tables."""
        return list(_SCALARS) + list(_TABLES)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Scene":
        """A scene from a nested mapping (as read from TOML); every table and key is optional."""
        if not isinstance(d, Mapping):
            raise ValueError(f"a scene must be a table, got {_describe(d)}")
        unknown = [k for k in d if k not in cls.keys()]
        if unknown:
            k = unknown[0]
            what = "table" if isinstance(d[k], Mapping) else "key"
            raise ValueError(f"unknown {what} '{k}' in the scene; valid top-level keys: gravity; "
                             f"valid tables: {', '.join(_TABLES)}")
        kwargs: dict[str, Any] = {}
        for name in _SCALARS:
            if name in d:
                kwargs[name] = d[name]
        for name, table in _TABLES.items():
            if name in d:
                kwargs[name] = table.from_dict(d[name])
        return cls(**kwargs)

    @classmethod
    def from_toml_string(cls, text: str) -> "Scene":
        """A scene from TOML text (tomllib.TOMLDecodeError, a ValueError, for bad syntax)."""
        return cls.from_dict(tomllib.loads(text))

    @classmethod
    def from_toml(cls, path: str | Path) -> "Scene":
        """A scene from a TOML file."""
        with open(path, "rb") as fh:
            return cls.from_dict(tomllib.load(fh))

    @classmethod
    def preset(cls, name: str) -> "Scene":
        """The default scene under a named protocol (``fast``, ``paper``, ``accurate``: the keys
        of :data:`PRESETS`); ``Scene.preset("paper") == Scene()``. To apply one to a scene of
        your own, use :meth:`with_preset`."""
        return cls().with_preset(name)

    def with_preset(self, name: str) -> "Scene":
        """This scene with the keys of preset ``name`` set (:data:`PRESETS`); the others are
        left as they are."""
        return self.replace(**preset_keys(name))

    # ---- conversion ---------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """The full scene as a nested dict of plain Python values (every key present)."""
        out: dict[str, Any] = {name: getattr(self, name) for name in _SCALARS}
        for name in _TABLES:
            out[name] = getattr(self, name).to_dict()
        return out

    def to_toml(self) -> str:
        """The full scene as TOML text; ``Scene.from_toml_string(s.to_toml()) == s``."""
        return tomli_w.dumps(self.to_dict())

    def replace(self, **changes: Any) -> "Scene":
        """A copy with some fields changed, by dotted key: ``replace(**{"base.teeth": 20,
        "gravity": 4.0})``. A table name with a mapping merges into that table:
        ``replace(grains={"layers": 8})`` changes grains.layers and keeps the table's other
        keys as they are in this scene (like ``"grains.layers": 8``); a table name with a table
        object (``grains=Grains(layers=8)``) replaces the whole table by that object. Unknown
        keys raise ValueError listing the valid keys of that table."""
        tables: dict[str, dict[str, Any]] = {}
        top: dict[str, Any] = {}
        for key, value in changes.items():
            table, dot, name = key.partition(".")
            if not dot:
                if key in _SCALARS:
                    top[key] = value
                elif key in _TABLES and isinstance(value, Mapping):
                    table_cls = _TABLES[key]
                    table_cls.from_dict(value)   # unknown keys and types, named as in TOML
                    for name, v in value.items():
                        if f"{key}.{name}" in changes:
                            raise ValueError(f"replace: {key}.{name} is given twice (as "
                                             f"'{key}.{name}' and in {key}={{...}})")
                        tables.setdefault(key, {})[name] = v
                elif key in _TABLES:
                    top[key] = value
                else:
                    raise ValueError(f"unknown key '{key}' in the scene; valid top-level keys: "
                                     f"gravity; valid tables: {', '.join(_TABLES)}")
                continue
            if table not in _TABLES:
                raise ValueError(f"unknown table '{table}' in '{key}'; valid tables: "
                                 f"{', '.join(_TABLES)}")
            cls = _TABLES[table]
            if name not in cls.keys():
                raise ValueError(f"unknown key '{key}' in the scene; valid keys of [{table}]: "
                                 f"{', '.join(cls.keys())}")
            tables.setdefault(table, {})[name] = value
        new = dataclasses.replace(self, **top)   # type-checked in __post_init__
        updates = {t: dataclasses.replace(getattr(new, t), **kv) for t, kv in tables.items()}
        return dataclasses.replace(new, **updates) if updates else new

    def to_core(self):
        """The C++ ``sawflow._core.Scene`` struct, field by field (not validated)."""
        from sawflow import _core

        core = _core.Scene()
        for name in _SCALARS:
            setattr(core, name, getattr(self, name))
        for name in _TABLES:
            struct = getattr(_core, _CORE_CLASSES[name])()
            for key, value in getattr(self, name).core_fields().items():
                setattr(struct, key, value)
            setattr(core, name, struct)
        return core

    def validate(self) -> "Scene":
        """Run the C++ range checks (ValueError naming the field, its value and the allowed
        range); returns the scene, so ``Scene.from_toml(p).validate()`` chains."""
        self.to_core().validate()
        return self


def field_type(key: str) -> type:
    """The type (float, int, bool, str or Restitution) of a dotted scene key; ValueError if
    unknown."""
    table, dot, name = key.partition(".")
    if not dot:
        if key in _SCALARS:
            return _SCALARS[key]
        raise ValueError(f"unknown key '{key}' in the scene; valid top-level keys: gravity; "
                         f"valid tables: {', '.join(_TABLES)}")
    if table not in _TABLES:
        raise ValueError(f"unknown table '{table}' in '{key}'; valid tables: {', '.join(_TABLES)}")
    cls = _TABLES[table]
    if name not in cls.keys():
        raise ValueError(f"unknown key '{key}' in the scene; valid keys of [{table}]: "
                         f"{', '.join(cls.keys())}")
    return cls.field_type(name)


def parse_assignment(text: str) -> tuple[str, Any]:
    """Parse a command-line override ``"base.teeth=20"`` into ``("base.teeth", 20)``, reading
    the value with the type of the target field: integers for counts, numbers for floats,
    ``true``/``false`` for flags, the bare text (optionally quoted) for strings, and for
    ``hard.restitution`` a number, ``soft`` or a TOML table ``[[v, e], ...]``."""
    key, eq, raw = text.partition("=")
    key, raw = key.strip(), raw.strip()
    if not eq or not key:
        raise ValueError(f"--set {text!r}: expected key=value, e.g. base.teeth=20")
    kind = field_type(key)
    if kind is Restitution:
        return key, Restitution.parse(key, raw)
    if kind is bool:
        low = raw.lower()
        if low in ("true", "false"):
            return key, low == "true"
        raise ValueError(f"{key} = {raw!r}: expected true or false")
    if kind is int:
        try:
            return key, int(raw.replace("_", ""), 10)
        except ValueError:
            raise ValueError(f"{key} = {raw!r}: expected an integer") from None
    if kind is float:
        try:
            return key, float(raw.replace("_", ""))
        except ValueError:
            raise ValueError(f"{key} = {raw!r}: expected a number") from None
    if len(raw) >= 2 and raw[0] == raw[-1] and raw[0] in "\"'":
        raw = raw[1:-1]
    return key, raw
