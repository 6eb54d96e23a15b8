"""Parameter sweeps: many runs of one base scene over a grid of parameter values, on Dask.

A :class:`Sweep` is a base scene, axes (dotted scene keys, each with a list of values; the
points are their cartesian product in the order given) or an explicit list of points, and an
engine. As TOML::

    [sweep]
    engine = "soft"                 # soft | hard
    scene = "base.toml"             # optional: the base scene from a file (relative to this one)
    [sweep.axes]                    # or [[sweep.points]] tables, each a {key = value} point
    "drive.frequency" = [0.3, 0.4, 0.5]
    "base.teeth" = [10, 20]

    [grains]                        # the base scene's tables beside [sweep] (when no scene = ...)
    layers = 4

:func:`sweep` runs every point as an ordinary ``sawflow.run`` with its own run file in
``DIR/points/``, named by a digest of what determines its result (the point's full scene, the
engine and :data:`POINT_FORMAT`; only the keys that differ from their defaults count, so a
scene key added in a later version leaves finished points valid), through ``dask.distributed``: a ``LocalCluster`` of one
single-threaded worker process per core unless a ``client`` (or a scheduler address) is
given. Points are submitted longest first: each with a Dask priority from its estimated cost
(:func:`point_cost`), so that the largest start first and a sweep's tail, where one worker
idles while another finishes, is as short as the points allow. Directory layout::

    DIR/sweep.toml                the spec (written when the sweep starts)
    DIR/sweep.nc                  the dataset (netCDF4/HDF5 via h5netcdf), written at the end
    DIR/points/<digest>.h5        one finished run file per point (sawflow.load reads it)
    DIR/points/<digest>.h5.part   the checkpoint of a running or interrupted point (written
                                  every CHECKPOINT_SECONDS of wall time; resumed bit for bit)
    DIR/points/<digest>.error     the message of a point whose run failed (not run again)
    DIR/points/<digest>.lock      held while a process runs the point

A finished point is never run again; an interrupted one resumes from its checkpoint, so killing
a sweep at any moment (SIGKILL included) and running it again gives the dataset of an
uninterrupted sweep (``wall_seconds`` aside, which is time as measured). The dataset is built
from the run files alone, whether a point ran now or before, so a point's numbers are those of
a plain ``sawflow.run`` of its scene, bit for bit. Points of a changed sweep (a finer grid, one
more axis value) that an earlier sweep in the same directory already ran are reused, and so are
points finished in the other sweep directories named by ``reuse_from`` (the paper's figures:
their sibling sweeps): such a point's file (run file or error file) is placed into this
sweep's ``points/`` by :func:`place_finished` (a hard link where possible, else a copy, under
the point's lock and atomically), which leaves the directory exactly as running it here would.

A point whose scene is out of range, or whose run fails (a blow-up, an inelastic collapse), is
recorded with its message in the dataset's ``error`` variable (NaN values) and does not stop
the others; deterministic failures are remembered in ``<digest>.error``. A worker lost under a
point (killed, out of memory) is recorded too but not remembered: the next sweep retries it.
A spec with an unknown key, a value of the wrong type, an empty or repeated axis, or points
with different keys is refused before anything runs.
"""

import hashlib
import itertools
import json
import logging
import math
import os
import sys
import tomllib
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Iterator, Mapping, Sequence

import numpy as np

from sawflow import io as _io
from sawflow.result import ENERGY_CHANNEL_KEYS
from sawflow.scene import Scene, _check_value, field_type

_log = logging.getLogger("sawflow")

__all__ = ["Sweep", "sweep", "load_sweep", "SweepPoint", "POINT_FORMAT", "DATASET_NAME",
           "SPEC_NAME", "POINTS_DIR", "point_cost", "place_finished"]

# Bumped when what a point's run file holds, how a point is run, the default of any scene key,
# or the engines' trajectories change (the point must equal a plain run bit for bit): points of
# another format are then run anew (their files have other names). The digest covers the
# scene's keys that differ from their defaults, so a new key whose default keeps the old
# behaviour leaves every finished point valid. (4: in the hard engine a grain cornered
# against what the base carries bounces off a resting grain instead of releasing it, and grains
# rest on the floor of a box without a base, which change the trajectories of beds with resting
# grains; 3: soft.skin's default 0.3 -> 0.6 and the
# neighbour list in canonical pair order, which change every soft trajectory, and the hard
# engine's grains at rest on the base, which change its beds' trajectories; 2: the digest of
# the non-default keys; 1 was of the full scene text.) Run-file layout 3 (H5MD frames with
# velocities, units, /base) needed no bump: the dataset reads nothing that changed, and points
# of layout 2 still load; their checkpoints are refused by read_partial and run afresh.
# The soft engine's spatial order changed trajectories in rounding without a bump: first of wide
# layers (soft.spatial_order_grains = 4096, 2026-12-17), then of every layer (its default 1,
# 38e1bff). The digests of the points it applies to carry a line of their own
# (_spatial_order_line) and not the threshold's value, so exactly those points run anew: hard
# points keep theirs, and so do soft points in the user's order (a threshold above the layer's
# size, e.g. the old default 4096 for the paper's layers).
POINT_FORMAT = 4
SPEC_NAME = "sweep.toml"
DATASET_NAME = "sweep.nc"
POINTS_DIR = "points"
ENGINE_NAMES = ("soft", "hard")
# Reduced units of Levanon & Rapaport (2001): length d (largest grain diameter), mass m of a
# unit grain, energy eps; the time unit tau = d sqrt(m / eps) (g = 5 in these units).
UNITS = {"length": "d", "velocity": "d/tau", "energy": "eps"}


def _is_plain_coordinate(values: Sequence[Any]) -> bool:
    return all(isinstance(v, (bool, int, float, str)) for v in values) and \
        len({type(v) for v in values}) == 1


def _coordinate_label(value: Any) -> Any:
    """A coordinate value: the value itself for numbers, flags and strings, else its TOML text
    (a hard.restitution table)."""
    if isinstance(value, (bool, int, float, str)):
        return value
    return json.dumps(value)


@dataclass(frozen=True)
class SweepPoint:
    """One point: its position in the grid (``index``), its assignment of the swept keys, its
    full scene and the digest that names its files."""
    index: tuple[int, ...]
    assignment: dict[str, Any]
    scene: Scene
    digest: str
    scene_error: str = ""   # why the scene fails its range checks; the point is not run then

    @property
    def runnable(self) -> bool:
        return not self.scene_error

    def label(self) -> str:
        return " ".join(f"{k}={_coordinate_label(v)}" for k, v in self.assignment.items())


class Sweep:
    """A base scene, axes (or explicit points) and an engine; see the module docstring.

    ``Sweep(scene, axes={"base.teeth": [10, 20], "drive.frequency": [0.5, 0.6]},
    engine="soft")`` or ``Sweep(scene, points=[{"base.teeth": 10}, ...])``. Keys and value
    types are checked here (ValueError naming the key); the ranges of a point's scene are
    checked when it is expanded, and an out-of-range point is a failed point.
    """

    def __init__(self, scene: Scene | None = None, axes: Mapping[str, Sequence[Any]] | None = None,
                 engine: str = "soft", points: Sequence[Mapping[str, Any]] | None = None):
        scene = Scene() if scene is None else scene
        if not isinstance(scene, Scene):
            raise ValueError(f"sweep scene: expected a sawflow.Scene, got {type(scene).__name__}")
        if engine not in ENGINE_NAMES:
            raise ValueError(f"sweep.engine = {engine!r}: expected one of "
                             f"{', '.join(map(repr, ENGINE_NAMES))}")
        if (axes is None) == (points is None):
            raise ValueError("a sweep needs either axes (sweep.axes) or an explicit list of "
                             "points (sweep.points), not both and not neither")
        self._scene, self._engine = scene, engine
        self._axes: dict[str, tuple] | None = None
        self._points: tuple[dict[str, Any], ...] | None = None
        if axes is not None:
            if not isinstance(axes, Mapping) or not axes:
                raise ValueError("sweep.axes is empty: give at least one key with a list of "
                                 "values, e.g. {'base.teeth': [10, 20]}")
            self._axes = {key: self._check_axis(key, values) for key, values in axes.items()}
        else:
            self._points = self._check_points(points)

    # ---- checks -------------------------------------------------------------------------

    def _check_value(self, key: str, value: Any) -> Any:
        kind = field_type(key)   # ValueError naming an unknown key
        value = _check_value(key, kind, value)
        self._scene.replace(**{key: value})   # the table's own type checks
        return value

    def _check_axis(self, key: str, values: Any) -> tuple:
        if isinstance(values, (str, bytes)) or not isinstance(values, (Sequence, np.ndarray)):
            raise ValueError(f"sweep axis '{key}' = {values!r}: expected a list of values")
        if len(values) == 0:
            raise ValueError(f"sweep axis '{key}' is empty: give it at least one value")
        checked = tuple(self._check_value(key, v) for v in values)
        labels = [json.dumps(_coordinate_label(v)) for v in checked]
        repeated = sorted({lab for lab in labels if labels.count(lab) > 1})
        if repeated:
            raise ValueError(f"sweep axis '{key}' repeats the value {repeated[0]}: each value "
                             "of an axis must appear once")
        return checked

    def _check_points(self, points: Any) -> tuple[dict[str, Any], ...]:
        if isinstance(points, (str, bytes, Mapping)) or not isinstance(points, Sequence):
            raise ValueError(f"sweep.points = {points!r}: expected a list of tables "
                             "{key = value, ...}")
        if len(points) == 0:
            raise ValueError("sweep.points is empty: give at least one point")
        out = []
        keys = None
        for i, point in enumerate(points):
            if not isinstance(point, Mapping) or not point:
                raise ValueError(f"sweep point {i} = {point!r}: expected a non-empty table "
                                 "{key = value, ...}")
            checked = {k: self._check_value(k, v) for k, v in point.items()}
            if keys is None:
                keys = list(checked)
            elif set(checked) != set(keys):
                raise ValueError(f"sweep point {i} sets {sorted(checked)}, point 0 sets "
                                 f"{sorted(keys)}: every point must set the same keys")
            out.append({k: checked[k] for k in keys})
        labels = [json.dumps({k: _coordinate_label(v) for k, v in p.items()}) for p in out]
        for i, lab in enumerate(labels):
            if labels.index(lab) != i:
                raise ValueError(f"sweep point {i} repeats point {labels.index(lab)} ({lab})")
        return tuple(out)

    # ---- contents -----------------------------------------------------------------------

    @property
    def scene(self) -> Scene:
        return self._scene

    @property
    def engine(self) -> str:
        return self._engine

    @property
    def axes(self) -> dict[str, tuple] | None:
        return None if self._axes is None else dict(self._axes)

    @property
    def points(self) -> tuple[dict[str, Any], ...] | None:
        return None if self._points is None else tuple(dict(p) for p in self._points)

    @property
    def keys(self) -> list[str]:
        return list(self._axes) if self._axes is not None else list(self._points[0])

    @property
    def shape(self) -> tuple[int, ...]:
        if self._axes is not None:
            return tuple(len(v) for v in self._axes.values())
        return (len(self._points),)

    def __len__(self) -> int:
        return math.prod(self.shape)

    def __eq__(self, other: Any) -> bool:
        if not isinstance(other, Sweep):
            return NotImplemented
        return self.to_toml() == other.to_toml()

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        what = (", ".join(f"{k}: {len(v)}" for k, v in self._axes.items())
                if self._axes is not None else f"{len(self._points)} points")
        return f"<sawflow.Sweep {self._engine}: {len(self)} points ({what})>"

    def replace_scene(self, **changes: Any) -> "Sweep":
        """The same sweep over a base scene with some fields changed (``Scene.replace``); a
        swept key cannot be changed this way (ValueError naming it)."""
        swept = [k for k in changes if k in self.keys]
        if swept:
            raise ValueError(f"'{swept[0]}' is an axis of this sweep; change its values in the "
                             "sweep, not in the base scene")
        return Sweep(self._scene.replace(**changes), axes=self._axes, engine=self._engine,
                     points=self._points)

    def expand(self) -> list[SweepPoint]:
        """Every point, in grid order (C order over the axes), with its scene and digest. A
        point whose scene fails the range checks has its message in
        ``scene_error`` (and is not run)."""
        if self._axes is not None:
            keys = list(self._axes)
            grid = zip(itertools.product(*(range(len(v)) for v in self._axes.values())),
                       itertools.product(*self._axes.values()))
            assignments = [(idx, dict(zip(keys, values))) for idx, values in grid]
        else:
            assignments = [((i,), dict(p)) for i, p in enumerate(self._points)]
        out = []
        for idx, assignment in assignments:
            scene = self._scene.replace(**assignment)
            digest = point_digest(scene, self._engine)
            try:
                scene.validate()
            except ValueError as exc:
                out.append(SweepPoint(idx, assignment, scene, digest, str(exc)))
                continue
            out.append(SweepPoint(idx, assignment, scene, digest))
        return out

    # ---- TOML ---------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        table: dict[str, Any] = {"engine": self._engine}
        if self._axes is not None:
            table["axes"] = {k: list(v) for k, v in self._axes.items()}
        else:
            table["points"] = [dict(p) for p in self._points]
        return {"sweep": table, **self._scene.to_dict()}

    def to_toml(self) -> str:
        """The sweep as TOML, the full base scene inline; ``Sweep.from_toml_string(s.to_toml())
        == s``."""
        import tomli_w

        return tomli_w.dumps(self.to_dict())

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], base_dir: str | os.PathLike | None = None) -> "Sweep":
        if not isinstance(d, Mapping) or "sweep" not in d:
            raise ValueError("a sweep file needs a [sweep] table (engine, and [sweep.axes] or "
                             "[[sweep.points]])")
        table = d["sweep"]
        if not isinstance(table, Mapping):
            raise ValueError(f"[sweep] = {table!r}: expected a table")
        allowed = ("engine", "scene", "axes", "points")
        unknown = [k for k in table if k not in allowed]
        if unknown:
            raise ValueError(f"unknown key 'sweep.{unknown[0]}' in the sweep file; valid keys of "
                             f"[sweep]: {', '.join(allowed)}")
        rest = {k: v for k, v in d.items() if k != "sweep"}
        if "scene" in table:
            if rest:
                raise ValueError(f"the sweep file names a scene file (sweep.scene = "
                                 f"{table['scene']!r}) and also has scene tables "
                                 f"({', '.join(rest)}); keep one of them")
            path = table["scene"]
            if not isinstance(path, str):
                raise ValueError(f"sweep.scene = {path!r}: expected the path of a scene file")
            full = os.path.join(os.fspath(base_dir or "."), path)
            if not os.path.exists(full):
                raise ValueError(f"sweep.scene = {path!r}: no such scene file ({full})")
            scene = Scene.from_toml(full)
        else:
            scene = Scene.from_dict(rest)
        axes = table.get("axes")
        if axes is not None and not isinstance(axes, Mapping):
            raise ValueError(f"sweep.axes = {axes!r}: expected a table of key = [values]")
        return cls(scene, axes=axes, engine=table.get("engine", "soft"),
                   points=table.get("points"))

    @classmethod
    def from_toml_string(cls, text: str, base_dir: str | os.PathLike | None = None) -> "Sweep":
        return cls.from_dict(tomllib.loads(text), base_dir)

    @classmethod
    def from_toml(cls, path: str | os.PathLike) -> "Sweep":
        """A sweep from its TOML file (a relative ``sweep.scene`` path is relative to it)."""
        path = os.fspath(path)
        with open(path, "rb") as fh:
            return cls.from_dict(tomllib.load(fh), os.path.dirname(os.path.abspath(path)))


def point_digest(scene: Scene, engine: str) -> str:
    """The name of a point's files: sha256 of the point format, the engine and the scene's keys
    that differ from their defaults (a key added later, at a default that keeps the old
    behaviour, changes no digest; a changed default bumps POINT_FORMAT)."""
    import tomli_w

    keys = non_default_keys(scene)
    # soft.spatial_order_grains decides only whether the layer runs in the spatial order, which
    # the line below says: its value itself names nothing (every threshold that puts a layer in
    # the same order gives the same bits).
    soft = keys.get("soft", {})
    soft.pop("spatial_order_grains", None)
    if "soft" in keys and not soft:
        del keys["soft"]
    text = (f"sawflow sweep point format {POINT_FORMAT}\nengine = {engine}\n"
            f"{_spatial_order_line(scene, engine)}{tomli_w.dumps(keys)}")
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def _spatial_order_line(scene: Scene, engine: str) -> str:
    """A line of the digest for the soft engine's layers of at least ``soft.spatial_order_grains``
    grains, which run in its internal spatial order (soft/soft_engine.cpp): their trajectories
    differ (in rounding) from the user's order's that every soft point had before the spatial
    order came (wide layers, 2026-12-17; every layer by default, 38e1bff), so their points run
    anew, while a layer kept in the user's order (``soft.spatial_order_grains`` above its size:
    4096 for the paper's) keeps its earlier points."""
    return "soft spatial order 1\n" if engine == "soft" and in_spatial_order(scene) else ""


def in_spatial_order(scene: Scene) -> bool:
    """Whether the soft engine runs the scene's layer in its internal spatial order: at least
    ``soft.spatial_order_grains`` grains (the scene's grid, columns x layers)."""
    return scene.grains.columns * scene.grains.layers >= scene.soft.spatial_order_grains


def non_default_keys(scene: Scene) -> dict[str, Any]:
    """The scene's values that differ from ``Scene()``'s, as a nested dict (tables in order)."""
    default, values = Scene().to_dict(), scene.to_dict()
    out: dict[str, Any] = {}
    for name, value in values.items():
        if isinstance(value, dict):
            changed = {k: v for k, v in value.items() if v != default[name][k]}
            if changed:
                out[name] = changed
        elif value != default[name]:
            out[name] = value
    return out


# ---- one point (runs on a Dask worker) --------------------------------------------------

def _held(lock_path: str):
    """An exclusive flock on lock_path (sawflow.io.locked, waiting): a second process running
    the same point (a worker orphaned by a killed sweep, another sweep sharing the directory)
    waits for the first and then finds its finished file. The kernel drops the lock when its
    holder dies (the lock file then stays, and the next runner takes it)."""
    return _io.locked(lock_path, wait=True)


def _paths(points_dir: str, digest: str) -> dict[str, str]:
    stem = os.path.join(points_dir, digest)
    return {"run": stem + ".h5", "part": stem + ".h5.part", "error": stem + ".error",
            "lock": stem + ".lock"}


# A point writes a checkpoint after the first cycle that ends this long after the last one: a
# killed sweep loses at most about a minute of each running point, and checkpoints cost
# nothing measurable (one HDF5 write a minute).
CHECKPOINT_SECONDS = 60.0


def run_point(scene_toml: str, engine: str, points_dir: str,
              checkpoint_seconds: float = CHECKPOINT_SECONDS) -> tuple[str, dict | None]:
    """Run one point unless its file exists (resuming its checkpoint if there is one); returns
    ("done", None), ("failed", None) or ("ran", the dataset's values of the point, taken from
    the Result that was just written, which loads back from the file bit for bit, so that the
    client need not read the file again). A run that fails (ValueError or RuntimeError from
    sawflow.run) leaves its message in ``<digest>.error``. Module-level, so Dask can ship it to
    workers."""
    from sawflow.run import run

    scene = Scene.from_toml_string(scene_toml)
    p = _paths(points_dir, point_digest(scene, engine))
    with _held(p["lock"]):
        if os.path.exists(p["run"]):
            return "done", None
        if os.path.exists(p["error"]):
            return "failed", None
        resume = os.path.exists(p["part"])
        if resume:
            try:
                _io.read_partial(p["part"])
            except (OSError, ValueError, KeyError):
                os.remove(p["part"])   # unreadable (written by another format): start afresh
                resume = False
        try:
            try:
                result = run(scene, engine=engine, output=p["run"], progress=False,
                             checkpoint_seconds=checkpoint_seconds, resume=resume,
                             final_checkpoint=False, threads=1)   # one process per core
            except _io.CheckpointError:
                if not resume:
                    raise
                os.remove(p["part"])   # damaged or inconsistent: the point starts afresh
                result = run(scene, engine=engine, output=p["run"], progress=False,
                             checkpoint_seconds=checkpoint_seconds, final_checkpoint=False,
                             threads=1)
        except (ValueError, RuntimeError) as exc:
            message = f"{type(exc).__name__}: {exc}"
            _io.replace_atomically(p["error"], lambda tmp: _write_text(tmp, message))
            if os.path.exists(p["part"]):
                os.remove(p["part"])
            return "failed", None
        return "ran", _result_values(result)


def _write_text(path: str, text: str) -> None:
    with open(path, "w") as fh:
        fh.write(text)


# ---- the sweep ---------------------------------------------------------------------------

def _worker_count() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


@contextmanager
def _dask_client(client: Any) -> Iterator[Any]:
    """The client to submit to: the one given, one connected to a scheduler address, or a
    LocalCluster of one single-threaded worker process per core (closed afterwards)."""
    from distributed import Client, LocalCluster

    if client is not None and not isinstance(client, str):
        yield client
        return
    if isinstance(client, str):
        with Client(client) as c:
            yield c
        return
    with LocalCluster(n_workers=_worker_count(), threads_per_worker=1, processes=True,
                      dashboard_address=":0", silence_logs=logging.ERROR) as cluster, \
            Client(cluster) as c:
        yield c


def point_cost(scene: Scene, engine: str) -> float:
    """A point's estimated cost, for the order of submission (largest first); only its order
    among points of one engine matters. Soft engine: grains x steps per cycle x (cycles +
    equilibration), the steps per cycle ceil(period / dt) with dt = soft.dt / sqrt(lambda) (the
    engine rounds dt down to a whole number of steps per period; contact.stiffness_scale
    divides it). Hard engine: grains x simulated time (cycles + equilibration periods), i.e.
    the same event rate per grain and unit time assumed for every point: the rate itself is
    known only after a run (it grows with f and with a fluidized layer). Grains: columns x
    layers, the initial grid."""
    grains = scene.grains.columns * scene.grains.layers
    cycles = scene.measure.cycles + scene.measure.equilibration
    period = 1.0 / scene.drive.frequency
    if engine == "soft":
        dt = scene.soft.dt / math.sqrt(scene.contact.stiffness_scale)
        steps = math.ceil(period / dt * (1.0 - 1e-12))   # 400.00000000000006 is 400 steps
        return float(grains * steps * cycles)
    return float(grains * period * cycles)


def _finished(points_dir: str, digest: str) -> bool:
    p = _paths(points_dir, digest)
    return os.path.exists(p["run"]) or os.path.exists(p["error"])


def place_finished(source_points_dir: str, points_dir: str, digest: str) -> bool:
    """Put the finished point ``digest`` of one sweep's ``points/`` directory (its run file or
    its error file) into another's, as running it there would have left it: a hard link where
    the file system allows one, else a copy, written under a temporary name and renamed (no
    half-written file), under the point's lock in the destination (a process running the point
    there keeps it; nothing is placed then) and with a stale checkpoint of it removed. Returns
    whether a file was placed (False: the source has none, or the destination has one)."""
    src = _paths(source_points_dir, digest)
    kind = next((k for k in ("run", "error") if os.path.exists(src[k])), None)
    if kind is None or _finished(points_dir, digest):
        return False
    dst = _paths(points_dir, digest)
    try:
        with _io.locked(dst["lock"], wait=False):
            if _finished(points_dir, digest):
                return False
            _io.replace_atomically(dst[kind], lambda tmp: _link_or_copy(src[kind], tmp))
            if os.path.exists(dst["part"]):
                os.remove(dst["part"])   # what the finished run would have removed
    except _io.FileLockedError:
        return False
    return True


def _link_or_copy(source: str, target: str) -> None:
    import shutil

    try:
        os.link(source, target)
    except OSError:   # another file system, or one without hard links
        shutil.copyfile(source, target)


def _prepare(spec: Sweep, directory: str | os.PathLike) -> tuple[str, str]:
    """The sweep's absolute directory and points directory, created, with its spec written."""
    directory = os.path.abspath(os.fspath(directory))
    if os.path.exists(directory) and not os.path.isdir(directory):
        raise ValueError(f"sweep directory {directory} exists and is not a directory")
    points_dir = os.path.join(directory, POINTS_DIR)
    os.makedirs(points_dir, exist_ok=True)
    _io.replace_atomically(os.path.join(directory, SPEC_NAME),
                           lambda tmp: _write_text(tmp, spec.to_toml()))
    return directory, points_dir


def _reuse(points: Sequence[SweepPoint], points_dir: str,
           reuse_from: Sequence[str | os.PathLike]) -> int:
    """Place the points finished in the sweep directories ``reuse_from`` that this one lacks;
    returns how many were placed."""
    sources = [os.path.join(os.path.abspath(os.fspath(d)), POINTS_DIR) for d in reuse_from]
    sources = [d for d in sources if os.path.isdir(d) and not os.path.samefile(d, points_dir)]
    placed = 0
    for pt in points:
        if not pt.runnable or _finished(points_dir, pt.digest):
            continue
        for source in sources:
            if place_finished(source, points_dir, pt.digest):
                placed += 1
                break
    return placed


def _write_dataset(spec: Sweep, points: list[SweepPoint], directory: str, points_dir: str,
                   lost: Mapping[str, str], fresh: Mapping[str, dict]) -> "xarray.Dataset":  # noqa: F821
    ds = _assemble(spec, points, points_dir, lost, fresh)
    path = os.path.join(directory, DATASET_NAME)
    _io.replace_atomically(path, lambda tmp: ds.to_netcdf(tmp, engine="h5netcdf"))
    return ds


def sweep(spec: Sweep | str | os.PathLike, directory: str | os.PathLike, client: Any = None,
          progress: bool = True, checkpoint_seconds: float = CHECKPOINT_SECONDS,
          reuse_from: Sequence[str | os.PathLike] = ()) -> "xarray.Dataset":  # noqa: F821
    """Run (or finish) a sweep in ``directory`` and return its dataset (also written there as
    ``sweep.nc``; :func:`load_sweep` reads it back). ``client``: a ``distributed.Client``, a
    scheduler address, or None for a LocalCluster of one single-threaded worker per core.
    ``progress``: a progress bar over points (stderr) and one summary line per finished point
    (stdout). ``checkpoint_seconds``: each running point writes its checkpoint this often (wall
    time; 0: after every cycle). ``reuse_from``: other sweep directories whose finished points
    of the same digest are placed here instead of being run. The points run longest first
    (:func:`point_cost`). The module docstring has the contract."""
    if not isinstance(spec, Sweep):
        spec = Sweep.from_toml(spec)
    directory, points_dir = _prepare(spec, directory)
    points = spec.expand()
    reused = _reuse(points, points_dir, reuse_from)
    if reused:
        _log.info("sweep %s: %d finished points placed from %s", directory, reused,
                  ", ".join(map(os.fspath, reuse_from)))
    lost: dict[str, str] = {}   # digest -> message, for workers lost under a point
    fresh: dict[str, dict] = {}   # digest -> dataset values of the points run now
    todo = [PointJob(pt, spec.engine, points_dir, pt.label()) for pt in points
            if pt.runnable and not _finished(points_dir, pt.digest)]
    bar = _bar(len(points), len(points) - len(todo), progress)
    try:
        if todo:
            with _dask_client(client) as c:
                run_jobs(c, todo, checkpoint_seconds, bar, progress, lost, fresh)
    finally:
        bar.close()
    # identical to load_sweep(directory) (tested), without reading the file back
    return _write_dataset(spec, points, directory, points_dir, lost, fresh)


@dataclass(frozen=True)
class PointJob:
    """One point to run: the point, its engine, the ``points/`` directory it runs in, and the
    label of its summary line."""
    point: SweepPoint
    engine: str
    points_dir: str
    label: str

    @property
    def cost(self) -> float:
        return point_cost(self.point.scene, self.engine)


def run_jobs(client, jobs: Sequence[PointJob], checkpoint_seconds: float, bar, progress: bool,
             lost: dict[str, str], fresh: dict[str, dict], finished=None) -> None:
    """Run the jobs on ``client`` as one pool, longest first: submitted in the order of their
    estimated cost with that cost as their Dask priority (the scheduler's queue then hands
    the largest waiting point to the next free worker; submitting in that order too keeps the
    first few, which the scheduler places before it queues, in order). Fills ``fresh``
    (digest -> the dataset's values of a point run now) and ``lost`` (digest -> the message
    of a worker lost under it); calls ``finished(job, status)`` as each point ends (status
    "ran", "failed" or "done": found finished by another process; not called for a lost
    one), before its summary line. On an interrupt the pool's futures are cancelled."""
    from distributed import as_completed

    ordered = sorted(jobs, key=lambda job: job.cost, reverse=True)   # stable: ties in grid order
    by_key = {}
    futures = []
    for job in ordered:
        fut = client.submit(run_point, job.point.scene.to_toml(), job.engine, job.points_dir,
                            checkpoint_seconds, key=f"sawflow-point-{job.engine}-{job.point.digest}",
                            pure=False, retries=0, priority=int(job.cost))
        by_key[fut.key] = job
        futures.append(fut)
    try:
        for fut in as_completed(futures):
            job = by_key[fut.key]
            digest = job.point.digest
            try:
                status, values = fut.result()
                if values is not None:
                    fresh[digest] = values
            except Exception as exc:  # a worker lost (KilledWorker), a pickling failure, ...
                lost[digest] = f"{type(exc).__name__}: {exc}"
            else:
                if finished is not None:
                    finished(job, status)
            bar.update(1)
            if progress:
                bar.write(_summary_line(job, lost, fresh), file=sys.stdout)
    except BaseException:
        client.cancel(futures)
        raise


def _summary_line(job: PointJob, lost: Mapping[str, str], fresh: Mapping[str, dict]) -> str:
    digest = job.point.digest
    p = _paths(job.points_dir, digest)
    if digest in lost:
        return f"{job.label}: lost ({lost[digest]})"
    if os.path.exists(p["error"]):
        with open(p["error"]) as fh:
            return f"{job.label}: failed: {fh.read()}"
    v = fresh.get(digest) or _point_values(p["run"])
    return (f"{job.label}: flow = {v['flow']:+.5f} ± {v['flow_err']:.5f} "
            f"({v['wall_seconds']:.1f} s)")


class _NoBar:
    def update(self, n: int = 1) -> None:
        pass

    def write(self, text: str, file: Any = None) -> None:
        pass

    def close(self) -> None:
        pass


def _bar(total: int, done: int, enabled: bool, desc: str = "sweep"):
    if not enabled:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, initial=done, desc=desc, unit="point", dynamic_ncols=True,
                file=sys.stderr)


# ---- the dataset ------------------------------------------------------------------------

_VARIABLES = {
    "flow": ("d/tau", "overall horizontal flow velocity: mean of the block means of total x "
                      "displacement / (N period)"),
    "flow_err": ("d/tau", "standard error of the block means of the overall flow"),
    "wall_seconds": ("s", "wall-clock time of the point's run (resumed runs: summed over "
                          "their parts)"),
    "blocks_used": ("1", "blocks behind flow_err"),
    "cycles": ("1", "measured cycles of the point"),
    "grains": ("1", "number of grains N"),
    "top_wall_hits": ("1", "reflections at the top wall over the measured cycles"),
    "work_base": ("eps", "work done by the base per grain and cycle (mean over measured cycles)"),
    "work_walls": ("eps", "work done by the box's flat walls per grain and cycle (mean over "
                          "measured cycles): the soft engine's reflections at the lid and at the "
                          "floor of a box without a base, 0 in the hard engine (NaN for run "
                          "files older than the walls' work)"),
    "dissipated": ("eps", "energy dissipated per grain and cycle (mean over measured cycles)"),
    "kinetic_lowest": ("eps", "kinetic energy per grain at the base's lowest point (mean over "
                              "measured cycles)"),
    "fluidization": ("1", "granular temperature at the base's lowest point over m g d "
                          "(Result.fluidization; NaN without gravity or for older run files)"),
    **{k: ("eps", f"energy dissipated per grain and cycle, channel {k[len('dissipated_'):]} "
                  "(NaN for run files older than the channels)") for k in ENERGY_CHANNEL_KEYS},
    "profile_velocity": ("d/tau", "stratum flow velocity: block mean of member displacement / "
                                  "(members period); NaN above the point's top stratum"),
    "profile_error": ("d/tau", "standard error of the stratum's block means"),
    "profile_count": ("1", "mean number of grains in the stratum at the lowest point"),
    "error": ("", "why the point has no result (empty when it has one)"),
    "run_file": ("", "the point's run file, relative to the sweep directory"),
}


def _point_values(path: str) -> dict[str, Any]:
    """The dataset's values of a point, from its run file."""
    from sawflow.io import load

    return _result_values(load(path))


def _result_values(r) -> dict[str, Any]:
    """The dataset's values of a point, from its Result (run or loaded: the same bits)."""
    n = len(r.frames.diameters)
    cycles = len(r.cycles["flow"])
    mean = (lambda a: float(np.mean(a)) / n) if cycles else (lambda a: math.nan)
    return {
        "flow": r.flow, "flow_err": r.flow_err, "wall_seconds": r.wall_seconds,
        "blocks_used": float(r.blocks_used), "cycles": float(cycles), "grains": float(n),
        "top_wall_hits": float(np.sum(r.cycles["top_wall_hits"])),
        "work_base": mean(r.energy["work_base"]),
        "work_walls": mean(r.energy["work_walls"]) if "work_walls" in r.energy else math.nan,
        "dissipated": mean(r.energy["dissipated"]),
        "kinetic_lowest": mean(r.energy["kinetic"]),
        "fluidization": math.nan if r.fluidization is None else float(r.fluidization),
        **{k: mean(r.energy[k]) if k in r.energy else math.nan for k in ENERGY_CHANNEL_KEYS},
        "profile": r.profile, "stratum": r.scene.measure.stratum, "statistics": r.statistics,
    }


def _assemble(spec: Sweep, points: list[SweepPoint], points_dir: str,
              lost: Mapping[str, str],
              fresh: Mapping[str, dict] | None = None) -> "xarray.Dataset":  # noqa: F821
    """The dataset, from the values of the points run now (``fresh``) and the run files of the
    others."""
    fresh = fresh or {}
    import xarray as xr

    from sawflow import __version__

    shape = spec.shape
    scalars = [k for k in _VARIABLES if k not in ("profile_velocity", "profile_error",
                                                  "profile_count", "error", "run_file")]
    values = {k: np.full(shape, np.nan) for k in scalars}
    error = np.full(shape, "", dtype=object)
    run_file = np.full(shape, "", dtype=object)
    profiles: dict[tuple, Any] = {}
    strata: set[float] = set()
    statistics: dict[tuple, dict] = {}
    for pt in points:
        p = _paths(points_dir, pt.digest)
        run_file[pt.index] = os.path.join(POINTS_DIR, os.path.basename(p["run"]))
        strata.add(pt.scene.measure.stratum)
        if not pt.runnable:
            error[pt.index] = f"ValueError: {pt.scene_error}"
        elif os.path.exists(p["run"]):
            v = fresh.get(pt.digest) or _point_values(p["run"])
            for k in scalars:
                values[k][pt.index] = v[k]
            profiles[pt.index] = v["profile"]
            statistics[pt.index] = v["statistics"]
            continue
        elif os.path.exists(p["error"]):
            with open(p["error"]) as fh:
                error[pt.index] = fh.read()
        else:
            error[pt.index] = lost.get(pt.digest, "not run")
        run_file[pt.index] = ""

    depth = max((len(pr.z) for pr in profiles.values()), default=0)
    prof = {k: np.full(shape + (depth,), np.nan) for k in ("velocity", "error", "count")}
    for idx, pr in profiles.items():
        m = len(pr.z)
        prof["velocity"][idx + (slice(0, m),)] = pr.velocity
        prof["error"][idx + (slice(0, m),)] = pr.error
        prof["count"][idx + (slice(0, m),)] = pr.count
    if len(strata) == 1:
        z = (np.arange(depth) + 0.5) * strata.pop()
        z_attrs = {"units": UNITS["length"],
                   "long_name": "stratum centre height above the base valleys"}
    else:   # measure.stratum is swept: strata differ in height from point to point
        z = np.arange(depth) + 0.5
        z_attrs = {"units": "measure.stratum",
                   "long_name": "stratum centre in units of each point's measure.stratum"}

    if spec.axes is not None:
        dims = tuple(spec.keys)
        coords: dict[str, Any] = {k: _coordinate(v) for k, v in spec.axes.items()}
    else:
        dims = ("point",)
        coords = {"point": np.arange(len(points))}
        coords.update({k: ("point", _coordinate([p[k] for p in spec.points]))
                       for k in spec.keys})
    coords["z"] = ("z", z, z_attrs)
    data: dict[str, Any] = {k: (dims, values[k]) for k in scalars}
    data["profile_velocity"] = (dims + ("z",), prof["velocity"])
    data["profile_error"] = (dims + ("z",), prof["error"])
    data["profile_count"] = (dims + ("z",), prof["count"])
    data["error"] = (dims, error.astype(str))
    data["run_file"] = (dims, run_file.astype(str))
    stat_names = sorted({k for s in statistics.values() for k in s})
    for name in stat_names:
        a = np.full(shape, np.nan)
        for idx, s in statistics.items():
            if name in s:
                a[idx] = float(s[name])
        data[f"statistics_{name}"] = (dims, a)
    ds = xr.Dataset(data, coords=coords)
    for k, (units, long_name) in _VARIABLES.items():
        ds[k].attrs.update(units=units, long_name=long_name)
    for name in stat_names:
        ds[f"statistics_{name}"].attrs.update(
            units="1", long_name=f"engine statistic {name} over the whole run (equilibration "
                                 "included), as in the run file's /statistics")
    for k in spec.keys:
        ds[k].attrs.update(long_name=f"scene key {k}")
    ds.attrs.update(format="sawflow sweep", engine=spec.engine, sawflow_version=__version__,
                    sweep_toml=spec.to_toml(), point_format=POINT_FORMAT,
                    units_note="reduced units of Levanon & Rapaport (2001): length d (largest "
                               "grain diameter), mass of a unit grain, energy eps, time "
                               "tau = d sqrt(m/eps); g = 5")
    return ds


def _coordinate(values: Sequence[Any]) -> np.ndarray:
    if _is_plain_coordinate(values):
        return np.array(list(values))
    return np.array([json.dumps(_coordinate_label(v)) if not isinstance(v, str) else v
                     for v in values])


def load_sweep(directory: str | os.PathLike) -> "xarray.Dataset":  # noqa: F821
    """The dataset of a finished sweep in ``directory`` (its ``sweep.nc``), loaded into
    memory."""
    import xarray as xr

    path = os.path.join(os.fspath(directory), DATASET_NAME)
    if not os.path.exists(path):
        spec = os.path.join(os.fspath(directory), SPEC_NAME)
        hint = (f"; the sweep in it has not finished: run `sawflow sweep {spec} -d {directory}` "
                "again to finish it" if os.path.exists(spec) else "")
        raise FileNotFoundError(f"{directory} holds no sweep dataset ({DATASET_NAME}){hint}")
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        return ds.load()
