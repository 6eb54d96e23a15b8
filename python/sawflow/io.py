"""HDF5 run files (shared/DESIGN.md, "HDF5 run file"); Python owns every file.

Layout of a run file::

    /                      attrs: format = "sawflow run", sawflow_version, engine,
                                  scene_toml (the full scene), wall_seconds
    /cycles/time           (cycles,)  time at the end of each measured cycle
    /cycles/flow           (cycles,)  total x displacement / (N period) over the cycle
    /cycles/top_wall_hits  (cycles,)  reflections at the top wall during the cycle
    /cycles/energy/{kinetic, potential, kinetic_translational, kinetic_rotational,
                    potential_gravity, potential_elastic}   values at the end of each cycle
    /cycles/energy/{work_base, dissipated}                  totals over each cycle
    /cycles/energy/dissipated_{normal,tangential}_{grain,base}   dissipated by channel (absent in
                   files written before the channels; result.ENERGY_CHANNEL_KEYS)
    /cycles/energy/kinetic_fluctuation   kinetic energy relative to the centre-of-mass velocity at
                   the end of each cycle (Result.fluidization; absent in older files)
                   attrs initial_<term>: the instantaneous terms at the start of cycle 0
    /strata/z              (strata,)  stratum centres (i + 1/2) * measure.stratum
    /strata/velocity       (cycles x strata) displacement / (count period), 0 when count = 0
    /strata/count          (cycles x strata) members at the start of each cycle
    /summary/{flow, flow_err}                      scalars (mean of block means ± std. error)
    /summary/{profile_z, profile_velocity, profile_error, profile_count}   attrs blocks_used
    /frames/{positions (frames x N x 2), time, base_offset (frames,), diameters (N,)}
    /statistics/<name>     scalars: the engine's statistics over the whole run, equilibration
                           included; int64 counters (soft: steps, neighbour_rebuilds,
                           top_wall_hits; hard: grain_collisions, base_collisions,
                           wall_reflections, cell_crossings, horizon_events, events (their sum),
                           tc_elastic, threshold_elastic, stale_events) and the hard engine's
                           float64 collision_virial
    /checkpoint            (only for checkpointed runs) the engine checkpoint of the final state,
                           one dataset per key (a dict-valued key, the hard engine's statistics,
                           is a subgroup of its own), attrs measured_cycles

A checkpoint file ``RUN.h5.part`` (format = "sawflow checkpoint") holds the same /cycles,
/frames so far, the raw /strata/displacement and /strata/count (all strata, so that the final
summary is computed from exactly the same numbers) and /checkpoint with attrs measured_cycles
and wall_seconds (the engine's statistics continue from its checkpoint).

Every file is written to ``path + ".tmp-<pid>"`` and renamed over ``path`` with os.replace, so a
crash never leaves a half-written file under the final name; no dataset holds NaN or inf.
"""

import os
from typing import Any, Mapping

import h5py
import numpy as np

from sawflow.result import (ENERGY_KEYS, ENERGY_STATE_KEYS, Frames, Profile, Result, Strata,
                            energy_from_group)
from sawflow.scene import Scene

__all__ = ["write_result", "load", "write_partial", "read_partial", "replace_atomically",
           "RUN_FORMAT", "CHECKPOINT_FORMAT"]

RUN_FORMAT = "sawflow run"
CHECKPOINT_FORMAT = "sawflow checkpoint"


def _version() -> str:
    from sawflow import __version__

    return __version__


def replace_atomically(path: str | os.PathLike, write) -> None:
    """Call ``write(tmp_path)``, then rename tmp_path over path; the temporary is removed if
    writing fails."""
    path = os.fspath(path)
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

    def write(tmp: str) -> None:
        with h5py.File(tmp, "w") as f:
            for k, v in attrs.items():
                f.attrs[k] = v
            for name, value in datasets.items():
                f.create_dataset(name, data=value)
            for g, a in group_attrs.items():
                grp = f.require_group(g)
                for k, v in a.items():
                    grp.attrs[k] = v

    replace_atomically(path, write)


def _cycles_datasets(cycles: Mapping[str, np.ndarray], energy: Mapping[str, np.ndarray]) -> dict:
    d = {f"cycles/{k}": np.asarray(cycles[k]) for k in ("time", "flow", "top_wall_hits")}
    d.update({f"cycles/energy/{k}": np.asarray(energy[k]) for k in ENERGY_KEYS if k in energy})
    return d


def _frames_datasets(frames: Frames) -> dict:
    return {"frames/positions": frames.positions, "frames/time": frames.time,
            "frames/diameters": frames.diameters, "frames/base_offset": frames.base_offset}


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
    datasets.update(_frames_datasets(result.frames))
    datasets.update(_statistics_datasets(result.statistics))
    group_attrs: dict[str, dict[str, Any]] = {
        "cycles/energy": {f"initial_{k}": float(result.energy_initial[k])
                          for k in ENERGY_STATE_KEYS},
        "summary": {"blocks_used": int(result.blocks_used)},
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
                frames=Frames(time=f["frames/time"][()], positions=f["frames/positions"][()],
                              diameters=f["frames/diameters"][()],
                              base_offset=f["frames/base_offset"][()]),
                wall_seconds=float(f.attrs["wall_seconds"]),
                blocks_used=int(f["summary"].attrs["blocks_used"]),
                checkpoint=_read_checkpoint(f["checkpoint"]) if "checkpoint" in f else None,
                # Files written before /statistics existed load with none.
                statistics=_read_statistics(f["statistics"]) if "statistics" in f else {},
                sawflow_version=str(f.attrs["sawflow_version"]),
                path=os.fspath(path),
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
    group_attrs = {
        "cycles/energy": {f"initial_{k}": float(v) for k, v in state["energy_initial"].items()},
        "checkpoint": {"measured_cycles": int(state["measured_cycles"]),
                       "wall_seconds": float(state["wall_seconds"])},
    }
    _write(os.fspath(path), attrs, datasets, group_attrs)


def read_partial(path: str | os.PathLike) -> dict[str, Any]:
    """Read a checkpoint file written by write_partial: the scene, engine and raw records."""
    with _open_checked(path, CHECKPOINT_FORMAT) as f:
        energy_grp = f["cycles/energy"]
        ck = f["checkpoint"]
        return {
            "scene": Scene.from_toml_string(f.attrs["scene_toml"]),
            "engine": str(f.attrs["engine"]),
            "cycles": {k: f[f"cycles/{k}"][()] for k in ("time", "flow", "top_wall_hits")},
            "energy": energy_from_group(energy_grp),
            "energy_initial": {k[len("initial_"):]: float(v) for k, v in energy_grp.attrs.items()},
            "displacement": f["strata/displacement"][()],
            "count": f["strata/count"][()],
            "frames": Frames(time=f["frames/time"][()], positions=f["frames/positions"][()],
                             diameters=f["frames/diameters"][()],
                             base_offset=f["frames/base_offset"][()]),
            "checkpoint": _read_checkpoint(ck),
            "measured_cycles": int(ck.attrs["measured_cycles"]),
            "wall_seconds": float(ck.attrs["wall_seconds"]),
        }

