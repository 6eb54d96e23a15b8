"""HDF5 run files (shared/DESIGN.md, "HDF5 run file"); Python owns every file.

Layout 3 of a run file. Every dataset carries a ``units`` attribute in the reduced units of
the reference's Units section (length d, time tau = d sqrt(m/eps), energy eps, velocity d/tau,
spin 1/tau; "1" for counts and ratios); attributes' units are given here::

    /                      attrs: format = "sawflow run", layout_version = 3, sawflow_version,
                                  engine, scene_toml (the full scene), wall_seconds (s),
                                  created (UTC, ISO 8601), command_line (the writing process's
                                  sys.argv, shell-quoted), host, content_sha256
    /cycles/time           (cycles,)  time at the end of each measured cycle
    /cycles/flow           (cycles,)  total x displacement / (N period) over the cycle
    /cycles/top_wall_hits  (cycles,)  reflections at the top wall during the cycle
    /cycles/energy/{kinetic, potential, kinetic_translational, kinetic_rotational,
                    potential_gravity, potential_elastic}   values at the end of each cycle
    /cycles/energy/{work_base, dissipated}                  totals over each cycle
    /cycles/energy/work_walls   the flat walls' work over each cycle (the soft engine's
                   reflections; 0 for the hard engine; absent in older files)
    /cycles/energy/dissipated_{normal,tangential}_{grain,base}   dissipated by channel (absent in
                   files written before the channels; result.ENERGY_CHANNEL_KEYS)
    /cycles/energy/kinetic_fluctuation   kinetic energy relative to the centre-of-mass velocity at
                   the end of each cycle (Result.fluidization; absent in older files)
                   attrs initial_<term> (eps): the instantaneous terms at the start of cycle 0
    /strata/z              (strata,)  stratum centres (i + 1/2) * measure.stratum
    /strata/velocity       (cycles x strata) displacement / (count period), 0 when count = 0
    /strata/count          (cycles x strata) members at the start of each cycle
    /summary/{flow, flow_err}                      scalars (mean of block means ± std. error)
    /summary/{profile_z, profile_velocity, profile_error, profile_count}   attrs blocks_used
    /base/{vertex_x, vertex_y}   the base's profile (polyline over the box width) in the base's
                                 own frame: add a frame's base offset for its height
    /base/{disk_x, disk_y}       centres of the base disks (base.surface = "disks"), same frame
                           attrs kind, surface, disk_diameter (d); all empty for base.kind "none"
    /statistics/<name>     scalars: the engine's statistics over the whole run, equilibration
                           included; int64 counters (soft: steps, neighbour_rebuilds,
                           top_wall_hits; hard: grain_collisions, base_collisions,
                           wall_reflections, cell_crossings, horizon_events, lift_offs, events
                           (their sum), tc_elastic, threshold_elastic, stale_events, rest_entries,
                           rest_releases) and the hard engine's
                           float64 collision_virial (eps tau)
    /checkpoint            (only for checkpointed runs) the engine checkpoint of the final state,
                           one dataset per key (a dict-valued key, the hard engine's statistics,
                           is a subgroup of its own), attrs measured_cycles

The trajectory: frames at cycle boundaries (every frames_every measured cycles, and always
the final state) in the H5MD 1.1 layout (https://www.nongnu.org/h5md/h5md.html), so that H5MD
readers open the file::

    /h5md                  attrs version = [1, 1]; /h5md/author attrs name (the user who ran
                           it); /h5md/creator attrs name = "sawflow", version
    /particles/grains/box  attrs dimension = 3, boundary = ["periodic", "none", "none"]
                           (y "periodic" with box.periodic_y)
    /particles/grains/box/edges/{step, time, value}   value (frames x 3): width, height, 1
    /particles/grains/position/{step, time, value}    value (frames x N x 3), z = 0
    /particles/grains/velocity/{step, time, value}    value (frames x N x 3), z = 0
    /particles/grains/omega/{step, time, value}       value (frames x N): spin about z
    /particles/grains/diameter                        (N,), the same in every frame
    /observables/base_offset/{step, time, value}      value (frames,): the base's height

``step`` (int64) is the frame's cycle index counted from t0 (equilibration included) and
``time`` its time. The layer is 2-D, but it is written with dimension 3 (z = 0, a third box
edge of 1 d with boundary "none") because readers such as MDAnalysis's H5MDReader refuse a
box of any other dimension. The units are the ``units`` attributes; H5MD's optional ``unit``
attributes are left out, since readers translate them into their own units (MDAnalysis:
Angstrom, ps) and refuse "d". With MDAnalysis::

    u = MDAnalysis.Universe.empty(N, trajectory=True)
    u.load_new("RUN.h5", format="H5MD", convert_units=False)   # u.trajectory[i].positions

Files of layout 1 (no digest) and 2 (no layout_version, frames as /frames/{positions,
time, base_offset, diameters}, positions only) still load; their velocities and spins load
as None.

A checkpoint file ``RUN.h5.part`` (format = "sawflow checkpoint", layout_version = 3) holds
the same /cycles, the frames so far as /frames/{time, positions, velocities, omegas,
base_offset (frames,), diameters (N,)} (sawflow's own layout: only sawflow reads it), the raw
/strata/displacement and /strata/count (all strata, so that the final summary is computed
from exactly the same numbers) and /checkpoint with attrs measured_cycles and wall_seconds
(the engine's statistics continue from its checkpoint). A checkpoint of an older layout is
refused (it holds no frame velocities).

Every file is written to ``path + ".tmp-<pid>"`` and renamed over ``path`` with os.replace, so a
crash never leaves a half-written file under the final name; no dataset holds NaN or inf.
"""

import logging
import os
from contextlib import contextmanager
from typing import Any, Iterator, Mapping

import h5py
import numpy as np

from sawflow.result import (ENERGY_KEYS, ENERGY_OPTIONAL_KEYS, ENERGY_STATE_KEYS, Frames, Profile,
                            Result, Strata,
                            energy_from_group)
from sawflow.scene import Scene

__all__ = ["write_result", "load", "write_partial", "read_partial", "replace_atomically",
           "locked", "remove_stale_temporaries", "FileLockedError", "CheckpointError",
           "RUN_FORMAT", "CHECKPOINT_FORMAT", "LAYOUT_VERSION", "dataset_units", "read_base"]

log = logging.getLogger("sawflow")

RUN_FORMAT = "sawflow run"
CHECKPOINT_FORMAT = "sawflow checkpoint"
# 1: no digest; 2: content_sha256, frames as /frames (positions only); 3: units, provenance,
# /base, H5MD frames with velocities and spins (checkpoints: /frames with them).
LAYOUT_VERSION = 3


def _version() -> str:
    from sawflow import __version__

    return __version__


class FileLockedError(ValueError):
    """Another process holds the lock on a file (a live run writing the same output)."""


class CheckpointError(ValueError):
    """A checkpoint file that cannot be resumed from: damaged, incomplete, or inconsistent with
    the engine state it holds. The message names what is wrong."""


@contextmanager
def locked(lock_path: str | os.PathLike, *, wait: bool, what: str = "") -> Iterator[None]:
    """Hold an exclusive ``flock`` on ``lock_path`` (created if absent) for the block, and remove
    the lock file when the block ends (normally or not), while still holding the lock.

    ``wait=True`` blocks until the lock is free (a sweep point: the second runner waits, then
    finds the first one's finished file); ``wait=False`` raises :class:`FileLockedError` at
    once, naming ``what`` (or the lock file). A lock file that was unlinked by its previous
    holder between our open and our flock is not the lock any more: after taking the flock we
    check that the path still names the file we hold, and otherwise start again. The kernel
    drops the lock of a process that dies (SIGKILL); its lock file stays, and the next runner
    takes it.
    """
    import fcntl

    lock_path = os.fspath(lock_path)
    while True:
        fh = open(lock_path, "a")
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except BlockingIOError:
            fh.close()
            raise FileLockedError(
                f"{what or lock_path} is in use by another running process (it holds the lock "
                f"{lock_path}); wait for it to finish or choose another output") from None
        try:
            same = os.path.samestat(os.fstat(fh.fileno()), os.stat(lock_path))
        except FileNotFoundError:
            same = False
        if same:
            break
        fh.close()
    try:
        yield
    finally:
        try:
            os.unlink(lock_path)   # still ours (checked above); a waiter on it starts again
        except FileNotFoundError:
            pass
        fcntl.flock(fh, fcntl.LOCK_UN)
        fh.close()


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:   # alive, another user's
        return True
    return True


def remove_stale_temporaries(path: str | os.PathLike, *, all_of_them: bool = False) -> list[str]:
    """Remove ``path.tmp-PID`` files left by writes that were killed: those whose PID is not a
    live process on this machine, or every one when ``all_of_them`` (the caller holds the lock
    of ``path``, so no live writer can own one). Returns the removed paths."""
    path = os.fspath(path)
    prefix = os.path.basename(path) + ".tmp-"
    folder = os.path.dirname(os.path.abspath(path))
    removed = []
    try:
        names = os.listdir(folder)
    except OSError:
        return removed
    for name in names:
        if not name.startswith(prefix) or not name[len(prefix):].isdigit():
            continue
        if all_of_them or not _pid_alive(int(name[len(prefix):])):
            try:
                os.remove(os.path.join(folder, name))
                removed.append(os.path.join(folder, name))
            except FileNotFoundError:
                pass
    if removed:
        log.info("removed %d stale temporary file(s) of %s: %s", len(removed), path,
                 ", ".join(os.path.basename(r) for r in removed))
    return removed


def replace_atomically(path: str | os.PathLike, write) -> None:
    """Call ``write(tmp_path)``, then rename tmp_path over path; the temporary is removed if
    writing fails, and temporaries of ``path`` left by killed processes are removed first."""
    path = os.fspath(path)
    remove_stale_temporaries(path)
    tmp = f"{path}.tmp-{os.getpid()}"
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def _check_finite(datasets: Mapping[str, Any]) -> None:
    for name, value in datasets.items():
        a = np.asarray(value)
        if a.dtype.kind in "fc" and not np.all(np.isfinite(a)):
            raise RuntimeError(f"refusing to write {name}: it holds NaN or inf "
                               f"({int(np.size(a) - np.count_nonzero(np.isfinite(a)))} values)")


def _write(path: str, attrs: Mapping[str, Any], datasets: Mapping[str, Any],
           group_attrs: Mapping[str, Mapping[str, Any]]) -> None:
    _check_finite(datasets)
    _check_finite({f"{g}.attrs[{k}]": v for g, a in group_attrs.items() for k, v in a.items()
                   if not isinstance(v, str)})

    units = {name: dataset_units(name) for name in datasets}
    attrs = {**attrs, "layout_version": LAYOUT_VERSION, **_provenance()}

    def write(tmp: str) -> None:
        with h5py.File(tmp, "w") as f:
            for k, v in attrs.items():
                _set_attribute(f, k, v)
            for name, value in datasets.items():
                _set_attribute(_create_dataset(f, name, value), "units", units[name])
            for g, a in group_attrs.items():
                grp = f.require_group(g)
                for k, v in a.items():
                    _set_attribute(grp, k, v)
            _set_attribute(f, DIGEST_ATTR, _written_digest(
                attrs, datasets, {name: {"units": units[name]} for name in datasets}, group_attrs))

    replace_atomically(path, write)


DIGEST_ATTR = "content_sha256"


# h5py's high-level create_dataset and attrs[...] = cost about 0.2 ms per object in Python (type
# guessing, filter pipelines, an existence check per attribute); a run file has about 50 datasets
# and 75 attributes, which made its write a third of a 100-cycle sweep point's overhead. New
# objects of the plain kinds a run file holds -- numeric arrays and scalars, str scalars -- are
# made here through h5py's low-level API with the types the high-level one would choose (float64
# and int64 arrays as they are, str as a variable-length UTF-8 scalar), so the file reads back
# the same: content_digest, which every load verifies, covers every type, shape and value.
# Anything else (bool, string arrays, ...) takes the high-level path.
_UTF8 = h5py.string_dtype("utf-8")
_NUMERIC_KINDS = "iuf"


def _plain_array(value: Any) -> np.ndarray | None:
    if isinstance(value, str):
        return np.array(value, dtype=_UTF8)
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.ndarray,
                                                                     np.number)):
        return None
    a = np.asarray(value)
    return a if a.dtype.kind in _NUMERIC_KINDS and a.dtype.isnative else None


def _space(shape: tuple[int, ...]):
    return h5py.h5s.create(h5py.h5s.SCALAR) if shape == () else h5py.h5s.create_simple(shape)


def _set_attribute(obj: h5py.HLObject, name: str, value: Any) -> None:
    """obj.attrs[name] = value for a new attribute, through the low-level API where it is plain."""
    a = _plain_array(value)
    if a is None:
        obj.attrs[name] = value
        return
    mem = h5py.h5t.py_create(a.dtype)
    file_type = h5py.h5t.py_create(a.dtype, logical=True) if a.dtype.kind == "O" else mem
    attr = h5py.h5a.create(obj.id, name.encode(), file_type, _space(a.shape))
    attr.write(np.ascontiguousarray(a), mtype=mem)


def _create_dataset(f: h5py.File, name: str, value: Any) -> h5py.Dataset:
    """f.create_dataset(name, data=value) (intermediate groups made as needed), through the
    low-level API where the value is a plain numeric array or scalar."""
    a = _plain_array(value)
    if a is None or a.dtype.kind == "O":
        return f.create_dataset(name, data=value)
    lcpl = h5py.h5p.create(h5py.h5p.LINK_CREATE)
    lcpl.set_create_intermediate_group(True)
    tid = h5py.h5t.py_create(a.dtype)
    dsid = h5py.h5d.create(f.id, name.encode(), tid, _space(a.shape), lcpl=lcpl)
    if a.size:
        dsid.write(h5py.h5s.ALL, h5py.h5s.ALL, np.ascontiguousarray(a), mtype=tid)
    return h5py.Dataset(dsid)


def _provenance() -> dict[str, str]:
    """When, how and where a file is written: created (UTC, ISO 8601), command_line, host."""
    import datetime
    import shlex
    import socket
    import sys

    return {"created": datetime.datetime.now(datetime.timezone.utc).isoformat(
                timespec="seconds"),
            "command_line": shlex.join(sys.argv), "host": socket.gethostname()}


def _user() -> str:
    import getpass

    try:
        return getpass.getuser()
    except (KeyError, OSError):   # no passwd entry, no LOGNAME/USER (containers)
        return "unknown"


# The units of every dataset a file holds (reduced units; "1": a count or ratio), by name.
_UNITS = {
    "cycles/time": "tau", "cycles/flow": "d/tau", "cycles/top_wall_hits": "1",
    "strata/z": "d", "strata/velocity": "d/tau", "strata/count": "1", "strata/displacement": "d",
    "summary/flow": "d/tau", "summary/flow_err": "d/tau", "summary/profile_z": "d",
    "summary/profile_velocity": "d/tau", "summary/profile_error": "d/tau",
    "summary/profile_count": "1",
    "frames/time": "tau", "frames/positions": "d", "frames/velocities": "d/tau",
    "frames/omegas": "1/tau", "frames/diameters": "d", "frames/base_offset": "d",
    "base/vertex_x": "d", "base/vertex_y": "d", "base/disk_x": "d", "base/disk_y": "d",
    "particles/grains/diameter": "d",
}
# H5MD time-dependent elements: the units of their value (step: "1", time: "tau").
_H5MD_VALUE_UNITS = {"particles/grains/position": "d", "particles/grains/velocity": "d/tau",
                     "particles/grains/omega": "1/tau", "particles/grains/box/edges": "d",
                     "observables/base_offset": "d"}
# Engine checkpoint keys (both engines); the others are counters or raw bytes ("1").
_CHECKPOINT_UNITS = {
    "time": "tau", "x": "d", "y": "d", "x_unwrapped": "d", "diameter": "d", "vx": "d/tau",
    "vy": "d/tau", "omega": "1/tau", "fx": "eps/d", "fy": "eps/d", "fy_dissipative": "eps/d", "torque": "eps",
    "boundary_power": "eps/tau", "work_base_total": "eps", "work_walls_total": "eps", "dissipated_total": "eps",
    "dissipated_channels_total": "eps",
    "last_collision": "tau", "collision_virial": "eps tau",
    "step": "1", "cycle": "1", "top_wall_hits_total": "1", "neighbour_rebuilds": "1",
    "rng_state": "1", "grain_collisions": "1", "base_collisions": "1", "wall_reflections": "1",
    "cell_crossings": "1", "horizon_events": "1", "tc_elastic": "1", "threshold_elastic": "1",
    "stale_events": "1", "rest_entries": "1", "rest_releases": "1", "lift_offs": "1", "resting": "1",
}


def dataset_units(name: str) -> str:
    """The ``units`` attribute of the dataset ``name`` (a path without the leading slash).
    A dataset whose units are not known here is refused: every dataset states its units."""
    if name in _UNITS:
        return _UNITS[name]
    head, _, leaf = name.rpartition("/")
    if head in _H5MD_VALUE_UNITS:
        units = {"step": "1", "time": "tau", "value": _H5MD_VALUE_UNITS[head]}.get(leaf)
        if units is not None:
            return units
    if name.startswith("cycles/energy/"):
        return "eps"
    if name.startswith("statistics/"):
        return "eps tau" if leaf == "collision_virial" else "1"
    if name.startswith("checkpoint/") and leaf in _CHECKPOINT_UNITS:
        return _CHECKPOINT_UNITS[leaf]
    raise RuntimeError(f"no units known for dataset /{name} (add them to sawflow.io: every "
                       "dataset of a run file states its units)")


def _value_bytes(value: Any) -> bytes:
    if isinstance(value, bytes):
        return value
    if isinstance(value, str):
        return value.encode()
    a = np.asarray(value)
    if a.dtype.kind in "OSU":
        return "\x1f".join(v.decode() if isinstance(v, bytes) else str(v)
                            for v in a.ravel()).encode()
    return a.dtype.str.encode() + repr(a.shape).encode() + np.ascontiguousarray(a).tobytes()


def content_digest(f: h5py.File) -> str:
    """SHA-256 over everything in an open file: every object's name and attributes (but the
    digest attribute itself) and every dataset's dtype, shape and bytes, in name order. A
    flipped bit, a dataset cut short, a missing attribute all change it."""
    objects: list[tuple[str, Any]] = []
    f.visititems(lambda name, obj: objects.append((name, obj)))   # no second lookup by name
    entries = [("/", dict(f.attrs), None)]
    entries += [(name, dict(obj.attrs), obj[()] if isinstance(obj, h5py.Dataset) else None)
                for name, obj in sorted(objects, key=lambda item: item[0])]
    return _digest(entries)


def _written_digest(attrs: Mapping[str, Any], datasets: Mapping[str, Any],
                    dataset_attrs: Mapping[str, Mapping[str, Any]],
                    group_attrs: Mapping[str, Mapping[str, Any]]) -> str:
    """content_digest of the file that _write makes from these values, computed from them
    instead of reading the file back (h5py returns what it was given: the same dtypes, shapes
    and bytes, strings as str or bytes, which _value_bytes treats alike). Every load verifies
    the stored digest against content_digest of the file, so any difference would show."""
    groups: dict[str, Mapping[str, Any]] = {}
    for name in [*datasets, *group_attrs]:
        parts = name.split("/")
        for i in range(1, len(parts) if name in datasets else len(parts) + 1):
            groups.setdefault("/".join(parts[:i]), {})
    for g, a in group_attrs.items():
        groups[g] = a
    entries = [("/", dict(attrs), None)]
    items = [(g, dict(a), None) for g, a in groups.items()]
    items += [(name, dict(dataset_attrs.get(name, {})), value) for name, value in datasets.items()]
    entries += sorted(items, key=lambda item: item[0])
    return _digest(entries)


def _digest(entries) -> str:
    """SHA-256 of (name, attributes, data or None) entries: the root first, then by name."""
    import hashlib

    h = hashlib.sha256()
    for name, attrs, data in entries:
        h.update(b"\x00obj " + name.encode())
        for k, v in sorted(attrs.items()):
            if name == "/" and k == DIGEST_ATTR:
                continue
            h.update(b"\x00attr " + k.encode() + b"=" + _value_bytes(v))
        if data is not None:
            h.update(b"\x00data " + _value_bytes(data))
    return h.hexdigest()


def _cycles_datasets(cycles: Mapping[str, np.ndarray], energy: Mapping[str, np.ndarray]) -> dict:
    d = {f"cycles/{k}": np.asarray(cycles[k]) for k in ("time", "flow", "top_wall_hits")}
    d.update({f"cycles/energy/{k}": np.asarray(energy[k]) for k in ENERGY_KEYS if k in energy})
    return d


def _frames_datasets(frames: Frames) -> dict:
    """A checkpoint's frames (sawflow's own layout, velocities and spins included)."""
    return {"frames/positions": frames.positions, "frames/time": frames.time,
            "frames/diameters": frames.diameters, "frames/base_offset": frames.base_offset,
            "frames/velocities": frames.velocities, "frames/omegas": frames.omegas}


def _frame_steps(frames: Frames, scene: Scene) -> np.ndarray:
    """The cycle index of each frame: frames are taken at lowest points t0 + k T, t0 = 3T/4."""
    period = 1.0 / scene.drive.frequency
    return np.rint((np.asarray(frames.time) - 0.75 * period) / period).astype(np.int64)


def _z0(a: np.ndarray) -> np.ndarray:
    """(..., 2) -> (..., 3) with z = 0."""
    a = np.asarray(a, dtype=np.float64)
    return np.concatenate([a, np.zeros(a.shape[:-1] + (1,))], axis=-1)


def _h5md(frames: Frames, scene: Scene) -> tuple[dict, dict]:
    """The trajectory as H5MD 1.1 (module docstring): datasets and group attributes."""
    step, time = _frame_steps(frames, scene), np.asarray(frames.time, dtype=np.float64)
    n_frames = len(time)
    values = {
        "particles/grains/box/edges": np.tile(
            np.array([scene.box.width, scene.box.height, 1.0]), (n_frames, 1)),
        "particles/grains/position": _z0(frames.positions.reshape(n_frames, -1, 2)),
        "observables/base_offset": np.asarray(frames.base_offset, dtype=np.float64),
    }
    if frames.velocities is not None:
        values["particles/grains/velocity"] = _z0(frames.velocities.reshape(n_frames, -1, 2))
    if frames.omegas is not None:
        values["particles/grains/omega"] = np.asarray(frames.omegas, dtype=np.float64)
    datasets: dict[str, Any] = {"particles/grains/diameter": frames.diameters}
    for element, value in values.items():
        datasets.update({f"{element}/step": step, f"{element}/time": time,
                         f"{element}/value": value})
    strings = h5py.string_dtype()
    y = "periodic" if scene.box.periodic_y else "none"
    group_attrs = {
        "h5md": {"version": np.array([1, 1], dtype=np.int32)},
        "h5md/author": {"name": _user()},
        "h5md/creator": {"name": "sawflow", "version": _version()},
        "particles/grains/box": {"dimension": np.int32(3),
                                 "boundary": np.array(["periodic", y, "none"], dtype=strings)},
    }
    return datasets, group_attrs


def _base_datasets(scene: Scene) -> tuple[dict, dict]:
    """The base geometry in its own frame (``_core.build_base_geometry``)."""
    from sawflow import _core

    g = _core.build_base_geometry(scene.to_core().base, scene.box.width)
    datasets = {f"base/{k}": np.asarray(getattr(g, k), dtype=np.float64)
                for k in ("vertex_x", "vertex_y", "disk_x", "disk_y")}
    attrs = {"base": {"kind": scene.base.kind, "surface": scene.base.surface,
                      "disk_diameter": float(g.disk_diameter)}}
    return datasets, attrs


def read_base(path: str | os.PathLike) -> dict[str, Any] | None:
    """The base geometry stored in a run file (layout 3): vertex_x, vertex_y, disk_x, disk_y
    and the attributes kind, surface, disk_diameter; None for older files."""
    with h5py.File(os.fspath(path), "r") as f:
        if "base" not in f:
            return None
        g = f["base"]
        return {**{k: g[k][()] for k in g}, **{k: g.attrs[k] for k in g.attrs}}


def _checkpoint_datasets(checkpoint: Mapping[str, Any], group: str = "checkpoint") -> dict:
    d: dict[str, Any] = {}
    for k, v in checkpoint.items():
        if isinstance(v, Mapping):
            d.update(_checkpoint_datasets(v, f"{group}/{k}"))
        else:
            d[f"{group}/{k}"] = np.asarray(v)
    return d


def _statistics_datasets(statistics: Mapping[str, int | float]) -> dict:
    return {f"statistics/{k}": np.int64(v) if isinstance(v, int) else np.float64(v)
            for k, v in statistics.items()}


def _read_statistics(group: h5py.Group) -> dict[str, int | float]:
    return {k: ds[()].item() for k, ds in group.items()}


def write_result(result: Result, path: str | os.PathLike, *,
                 measured_cycles: int | None = None) -> None:
    """Write a run file (layout in the module docstring) atomically."""
    attrs = {"format": RUN_FORMAT, "sawflow_version": _version(), "engine": result.engine,
             "scene_toml": result.scene.to_toml(), "wall_seconds": float(result.wall_seconds)}
    datasets = _cycles_datasets(result.cycles, result.energy)
    datasets.update({
        "strata/z": result.strata.z, "strata/velocity": result.strata.velocity,
        "strata/count": result.strata.count,
        "summary/flow": np.float64(result.flow), "summary/flow_err": np.float64(result.flow_err),
        "summary/profile_z": result.profile.z, "summary/profile_velocity": result.profile.velocity,
        "summary/profile_error": result.profile.error,
        "summary/profile_count": result.profile.count,
    })
    trajectory, h5md_attrs = _h5md(result.frames, result.scene)
    base, base_attrs = _base_datasets(result.scene)
    datasets.update(trajectory)
    datasets.update(base)
    datasets.update(_statistics_datasets(result.statistics))
    group_attrs: dict[str, dict[str, Any]] = {
        "cycles/energy": {f"initial_{k}": float(result.energy_initial[k])
                          for k in ENERGY_STATE_KEYS},
        "summary": {"blocks_used": int(result.blocks_used)},
        **h5md_attrs, **base_attrs,
    }
    if result.checkpoint is not None:
        datasets.update(_checkpoint_datasets(result.checkpoint))
        n = len(result.cycles["flow"]) if measured_cycles is None else measured_cycles
        group_attrs["checkpoint"] = {"measured_cycles": int(n)}
    _write(os.fspath(path), attrs, datasets, group_attrs)


def _read_checkpoint(group: h5py.Group) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, obj in group.items():
        if isinstance(obj, h5py.Group):
            out[k] = _read_checkpoint(obj)
            continue
        v = obj[()]
        if np.ndim(v) == 0:
            v = int(v) if np.asarray(v).dtype.kind in "iu" else float(v)
        out[k] = v
    return out


def _read_frames(f: h5py.File, dataset, motion: bool = True) -> Frames:
    """The configurations stored as /frames (checkpoints; run files of layouts 1 and 2, which
    have no velocities: ``motion=False``); ``dataset(name)`` reads one dataset (and names it
    when it is missing)."""
    return Frames(time=dataset("frames/time"), positions=dataset("frames/positions"),
                  diameters=dataset("frames/diameters"), base_offset=dataset("frames/base_offset"),
                  velocities=dataset("frames/velocities") if motion else None,
                  omegas=dataset("frames/omegas") if motion else None)


def _read_h5md_frames(f: h5py.File) -> Frames:
    """The configurations of a layout-3 run file, from its H5MD trajectory."""
    g = f["particles/grains"]

    def optional(element: str, planar: bool):
        if element not in g:
            return None
        v = g[f"{element}/value"][()]
        return v[..., :2].copy() if planar else v

    return Frames(time=g["position/time"][()], positions=g["position/value"][()][..., :2].copy(),
                  diameters=g["diameter"][()], base_offset=f["observables/base_offset/value"][()],
                  velocities=optional("velocity", True), omegas=optional("omega", False))


def _open_checked(path: str | os.PathLike, expected: str) -> h5py.File:
    path = os.fspath(path)
    if not os.path.exists(path):
        raise FileNotFoundError(f"{path}: no such file")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise ValueError(f"{path} is not a sawflow run file (not an HDF5 file: {exc})") from None
    fmt = f.attrs.get("format")
    if fmt != expected:
        f.close()
        if fmt == CHECKPOINT_FORMAT:
            raise ValueError(f"{path} is the checkpoint of an unfinished run, not a run file; "
                             "finish it with `sawflow run ... --resume`")
        what = "run" if expected == RUN_FORMAT else "checkpoint"
        raise ValueError(f"{path} is not a sawflow {what} file (its root attribute 'format' is "
                         f"{fmt!r}, expected {expected!r})")
    return f


def load(path: str | os.PathLike) -> Result:
    """Read a run file written by ``sawflow.run`` back into a :class:`Result`."""
    with _open_checked(path, RUN_FORMAT) as f:
        stored = f.attrs.get(DIGEST_ATTR)   # files of layout 1 have none
        if stored is not None and stored != content_digest(f):
            raise ValueError(f"{os.fspath(path)} is a damaged run file: its contents do not match "
                             f"the digest stored when it was written ({DIGEST_ATTR})")
        layout = int(f.attrs.get("layout_version", 1 if stored is None else 2))
        if layout > LAYOUT_VERSION:
            raise ValueError(f"{os.fspath(path)} has run-file layout {layout}, newer than this "
                             f"sawflow {_version()} reads (layout {LAYOUT_VERSION}); update sawflow")
        provenance = {"layout_version": layout,
                      **{k: str(f.attrs[k]) for k in ("created", "command_line", "host")
                         if k in f.attrs}}
        try:
            scene = Scene.from_toml_string(f.attrs["scene_toml"])
            energy_grp = f["cycles/energy"]
            result = Result(
                scene=scene,
                engine=str(f.attrs["engine"]),
                flow=float(f["summary/flow"][()]),
                flow_err=float(f["summary/flow_err"][()]),
                profile=Profile(z=f["summary/profile_z"][()],
                                velocity=f["summary/profile_velocity"][()],
                                error=f["summary/profile_error"][()],
                                count=f["summary/profile_count"][()]),
                energy=energy_from_group(energy_grp),
                energy_initial={k: float(energy_grp.attrs[f"initial_{k}"])
                                for k in ENERGY_STATE_KEYS},
                cycles={k: f[f"cycles/{k}"][()] for k in ("time", "flow", "top_wall_hits")},
                strata=Strata(z=f["strata/z"][()], velocity=f["strata/velocity"][()],
                              count=f["strata/count"][()]),
                frames=(_read_h5md_frames(f) if layout >= 3 else
                        _read_frames(f, lambda name: f[name][()], motion=False)),
                wall_seconds=float(f.attrs["wall_seconds"]),
                blocks_used=int(f["summary"].attrs["blocks_used"]),
                checkpoint=_read_checkpoint(f["checkpoint"]) if "checkpoint" in f else None,
                # Files written before /statistics existed load with none.
                statistics=_read_statistics(f["statistics"]) if "statistics" in f else {},
                sawflow_version=str(f.attrs["sawflow_version"]),
                path=os.fspath(path),
                provenance=provenance,
            )
        except KeyError as exc:
            raise ValueError(f"{os.fspath(path)} is an incomplete sawflow run file: {exc}") from None
    return result


# ---- checkpoint files -------------------------------------------------------------------

def write_partial(path: str | os.PathLike, *, scene: Scene, engine: str,
                  state: Mapping[str, Any]) -> None:
    """Write a checkpoint file atomically. ``state`` holds the run driver's raw records:
    cycles, energy, energy_initial, displacement, count, frames, checkpoint, measured_cycles,
    wall_seconds (see sawflow.run)."""
    attrs = {"format": CHECKPOINT_FORMAT, "sawflow_version": _version(), "engine": engine,
             "scene_toml": scene.to_toml()}
    datasets = _cycles_datasets(state["cycles"], state["energy"])
    datasets["strata/displacement"] = state["displacement"]
    datasets["strata/count"] = state["count"]
    datasets.update(_frames_datasets(state["frames"]))
    datasets.update(_checkpoint_datasets(state["checkpoint"]))
    options = state.get("options", {})
    group_attrs = {
        "cycles/energy": {f"initial_{k}": float(v) for k, v in state["energy_initial"].items()},
        "checkpoint": {"measured_cycles": int(state["measured_cycles"]),
                       "wall_seconds": float(state["wall_seconds"]),
                       # How the run records and checkpoints (a resume continues with these).
                       **{k: v for k, v in options.items() if v is not None}},
    }
    _write(os.fspath(path), attrs, datasets, group_attrs)


RUN_OPTIONS = ("frames_every", "checkpoint_every", "checkpoint_seconds")


def read_partial(path: str | os.PathLike) -> dict[str, Any]:
    """Read a checkpoint file written by write_partial: the scene, engine, raw records and the
    run's options (``options``: frames_every, checkpoint_every, checkpoint_seconds). Anything
    damaged, missing or inconsistent raises :class:`CheckpointError` naming it: the content
    digest, every dataset and attribute the reader needs, and the record lengths against
    ``measured_cycles``."""
    path = os.fspath(path)
    try:
        f = _open_checked(path, CHECKPOINT_FORMAT)
    except FileNotFoundError:
        raise
    except ValueError as exc:
        raise CheckpointError(str(exc)) from None
    try:
        with f:
            return _read_partial(path, f)
    except CheckpointError:
        raise
    except (OSError, KeyError, ValueError, TypeError) as exc:
        raise CheckpointError(f"{path} is a damaged checkpoint ({type(exc).__name__}: {exc})") \
            from None


def _read_partial(path: str, f: h5py.File) -> dict[str, Any]:
    def bad(what: str) -> CheckpointError:
        return CheckpointError(f"{path} is a damaged checkpoint: {what}; it cannot be resumed "
                               "(run afresh with overwrite=True / --force to discard it)")

    def dataset(name: str) -> np.ndarray:
        if not isinstance(f.get(name), h5py.Dataset):
            raise bad(f"dataset /{name} is missing")
        return f[name][()]

    def attr(obj, where: str, name: str) -> Any:
        if name not in obj.attrs:
            raise bad(f"attribute {name!r} of {where} is missing")
        return obj.attrs[name]

    stored = f.attrs.get(DIGEST_ATTR)
    if stored is None:
        raise bad(f"it has no content digest (root attribute {DIGEST_ATTR!r}; checkpoints of "
                  "sawflow before layout 2 have none, so their contents cannot be verified)")
    actual = content_digest(f)
    if stored != actual:
        raise bad(f"its contents do not match the digest stored when it was written ("
                  f"{DIGEST_ATTR} {str(stored)[:12]}..., contents {actual[:12]}...): a dataset "
                  "or attribute was changed, cut short or removed after writing")
    layout = f.attrs.get("layout_version")
    if layout is None or int(layout) != LAYOUT_VERSION:
        raise CheckpointError(
            f"{path} is a checkpoint of run-file layout {2 if layout is None else int(layout)} "
            f"(written by sawflow {f.attrs.get('sawflow_version', '?')}); this sawflow "
            f"{_version()} resumes only layout {LAYOUT_VERSION} (its frames hold velocities and "
            "spins): finish it with the sawflow that wrote it, or run afresh with "
            "overwrite=True / --force")
    if not isinstance(f.get("checkpoint"), h5py.Group):
        raise bad("group /checkpoint is missing")
    if not isinstance(f.get("cycles/energy"), h5py.Group):
        raise bad("group /cycles/energy is missing")
    ck, energy_grp = f["checkpoint"], f["cycles/energy"]
    scene_toml = attr(f, "/", "scene_toml")
    try:
        scene = Scene.from_toml_string(str(scene_toml))
    except ValueError as exc:
        raise bad(f"its scene (attribute 'scene_toml') does not read: {exc}") from None
    measured = int(attr(ck, "/checkpoint", "measured_cycles"))
    out = {
        "scene": scene,
        "engine": str(attr(f, "/", "engine")),
        "cycles": {k: dataset(f"cycles/{k}") for k in ("time", "flow", "top_wall_hits")},
        "energy": {k: dataset(f"cycles/energy/{k}") for k in ENERGY_KEYS
                   if k in energy_grp or k not in ENERGY_OPTIONAL_KEYS},
        "energy_initial": {k: float(attr(energy_grp, "/cycles/energy", f"initial_{k}"))
                           for k in ENERGY_STATE_KEYS},
        "displacement": dataset("strata/displacement"),
        "count": dataset("strata/count"),
        "frames": _read_frames(f, dataset),
        "checkpoint": _read_checkpoint(ck),
        "measured_cycles": measured,
        "wall_seconds": float(attr(ck, "/checkpoint", "wall_seconds")),
        "options": {k: ck.attrs[k].item() for k in RUN_OPTIONS if k in ck.attrs},
    }
    lengths = {f"/cycles/{k}": len(v) for k, v in out["cycles"].items()}
    lengths.update({f"/cycles/energy/{k}": len(v) for k, v in out["energy"].items()})
    lengths["/strata/displacement"] = len(out["displacement"])
    lengths["/strata/count"] = len(out["count"])
    for name, n in lengths.items():
        if n != measured:
            raise bad(f"{name} holds {n} cycles, but the checkpoint is after {measured} "
                      "measured cycles (attribute measured_cycles of /checkpoint)")
    fr = out["frames"]
    if not (len(fr.time) == len(fr.positions) == len(fr.base_offset) == len(fr.velocities)
            == len(fr.omegas)):
        raise bad(f"the frames disagree in number (time {len(fr.time)}, positions "
                  f"{len(fr.positions)}, velocities {len(fr.velocities)}, spins "
                  f"{len(fr.omegas)}, base offsets {len(fr.base_offset)})")
    every = out["options"].get("frames_every")
    if every is not None and every > 0 and len(fr.time) != measured // every:
        raise bad(f"it holds {len(fr.time)} frames, but frames_every = {every} after "
                  f"{measured} cycles gives {measured // every}")
    return out
