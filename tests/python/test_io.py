"""The HDF5 run file: layout (shared/DESIGN.md names), round trip, refusals."""

import dataclasses
import os

import h5py
import numpy as np
import pytest

import sawflow
from sawflow.io import write_result

DATASETS = [
    "cycles/time", "cycles/flow", "cycles/top_wall_hits",
    *(f"cycles/energy/{k}" for k in ("kinetic", "potential", "work_base", "work_walls", "dissipated",
                                     "kinetic_translational", "kinetic_rotational",
                                     "potential_gravity", "potential_elastic")),
    "strata/z", "strata/velocity", "strata/count",
    "summary/flow", "summary/flow_err", "summary/profile_z", "summary/profile_velocity",
    "summary/profile_error", "summary/profile_count",
    *(f"particles/grains/{e}/{k}" for e in ("position", "velocity", "omega", "box/edges")
      for k in ("step", "time", "value")),
    "particles/grains/diameter", "observables/base_offset/value",
    "base/vertex_x", "base/vertex_y", "base/disk_x", "base/disk_y",
]


def test_layout_has_every_design_name(run_file, scene):
    path, r = run_file
    with h5py.File(path, "r") as f:
        for a in ("sawflow_version", "engine", "scene_toml", "wall_seconds"):
            assert a in f.attrs, a
        assert f.attrs["engine"] == "soft"
        assert f.attrs["sawflow_version"] == sawflow.__version__
        assert sawflow.Scene.from_toml_string(f.attrs["scene_toml"]) == scene
        for name in DATASETS:
            assert name in f, name
        assert "checkpoint" in f and f["checkpoint"].attrs["measured_cycles"] == 20
        c, s = 20, len(r.strata.z)
        assert f["strata/velocity"].shape == f["strata/count"].shape == (c, s)
        assert f["particles/grains/position/value"].shape == (2, 180, 3)
        assert f["particles/grains/velocity/value"].shape == (2, 180, 3)
        assert f["particles/grains/omega/value"].shape == (2, 180)
        assert f["summary/flow"][()] == r.flow
        # the soft engine's counters over the whole run: 400 steps a cycle at dt = 0.005, T = 2
        assert {k: f[f"statistics/{k}"][()] for k in f["statistics"]} == r.statistics
        assert all(f[f"statistics/{k}"].dtype == np.int64 for k in f["statistics"])
        assert r.statistics["steps"] == 20 * 400 and r.statistics["neighbour_rebuilds"] >= 20


def test_load_round_trip(run_file):
    path, r = run_file
    loaded = sawflow.load(path)
    assert loaded == r
    assert loaded.checkpoint is not None and loaded.checkpoint.keys() == r.checkpoint.keys()
    for f in dataclasses.fields(r):
        if f.compare:
            assert sawflow.result.same_values(getattr(loaded, f.name), getattr(r, f.name)), f.name


def test_file_without_statistics_loads(tmp_path, run_file):
    """Run files written before /statistics existed still load, with no statistics."""
    _, r = run_file
    out = tmp_path / "old.h5"
    write_result(r, out)
    with h5py.File(out, "a") as f:
        del f["statistics"]
        del f.attrs["content_sha256"]   # nor had they a digest
    assert sawflow.load(out).statistics == {}


def test_checkpoint_in_run_file_continues_the_run(run_file, scene):
    path, r = run_file
    engine = sawflow.SoftEngine(scene)
    engine.restore(sawflow.load(path).checkpoint)
    np.testing.assert_array_equal(engine.positions, r.positions)


def test_refuses_nan(tmp_path, run_file):
    _, r = run_file
    bad = dataclasses.replace(r, energy={**r.energy, "kinetic": r.energy["kinetic"].copy()})
    bad.energy["kinetic"][3] = np.nan
    out = tmp_path / "bad.h5"
    with pytest.raises(RuntimeError, match="cycles/energy/kinetic"):
        write_result(bad, out)
    assert os.listdir(tmp_path) == []


def test_write_is_atomic(tmp_path, run_file):
    _, r = run_file
    out = tmp_path / "r.h5"
    write_result(r, out)
    write_result(r, out)   # overwrite in place
    assert os.listdir(tmp_path) == ["r.h5"]
    assert sawflow.load(out) == r


def test_not_a_run_file(tmp_path):
    txt = tmp_path / "x.h5"
    txt.write_text("hello")
    with pytest.raises(ValueError, match="not a sawflow run file"):
        sawflow.load(txt)
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["data"] = np.arange(3)
    with pytest.raises(ValueError, match="not a sawflow run file"):
        sawflow.load(other)
    with pytest.raises(FileNotFoundError):
        sawflow.load(tmp_path / "missing.h5")


# The values a run file's writer meets, each written by sawflow.io's low-level fast path and by
# h5py's high-level API: the two files must hold the same HDF5 types, shapes and values.
_PLAIN_VALUES = {
    "f64_array": np.linspace(0.0, 1.0, 7), "i64_array": np.arange(5, dtype=np.int64),
    "i32_array": np.array([1, 1], dtype=np.int32), "matrix": np.ones((3, 2, 3)),
    "empty": np.zeros(0), "empty_matrix": np.zeros((0, 4)), "f64_scalar": np.float64(2.5),
    "i64_scalar": np.int64(-3), "i32_scalar": np.int32(3), "py_float": 0.125, "py_int": 7,
    "text": "h = 4 \u00b5 layers", "empty_text": "", "flag": True, "np_flag": np.bool_(False),
    "strings": np.array(["periodic", "none"], dtype=object), "u8_array": np.arange(3, dtype=np.uint8),
}


def _describe(obj) -> tuple:
    """An attribute's (h5a.AttrID) or a dataset's HDF5 type class, size, string encoding and
    variable length, its shape and its numpy dtype."""
    tid = obj.get_type() if isinstance(obj, h5py.h5a.AttrID) else obj.id.get_type()
    cset = tid.get_cset() if isinstance(tid, h5py.h5t.TypeStringID) else None
    vlen = tid.is_variable_str() if isinstance(tid, h5py.h5t.TypeStringID) else None
    return type(tid).__name__, tid.get_size(), cset, vlen, obj.shape, obj.dtype


def test_fast_writer_makes_what_h5py_makes(tmp_path):
    from sawflow import io as sio

    fast, slow = tmp_path / "fast.h5", tmp_path / "slow.h5"
    with h5py.File(fast, "w") as f:
        for name, value in _PLAIN_VALUES.items():
            sio._set_attribute(f, name, value)
            if not isinstance(value, (str, bool, np.bool_)):
                sio._create_dataset(f, f"group/sub/{name}", value)
    with h5py.File(slow, "w") as f:
        for name, value in _PLAIN_VALUES.items():
            f.attrs[name] = value
            if not isinstance(value, (str, bool, np.bool_)):
                f.create_dataset(f"group/sub/{name}", data=value)
    with h5py.File(fast) as a, h5py.File(slow) as b:
        assert sorted(a.attrs) == sorted(b.attrs) == sorted(_PLAIN_VALUES)
        for name in _PLAIN_VALUES:
            assert _describe(a.attrs.get_id(name)) == _describe(b.attrs.get_id(name)), name
            np.testing.assert_array_equal(a.attrs[name], b.attrs[name])
            assert type(a.attrs[name]) is type(b.attrs[name]), name
        names = sorted(b["group/sub"])
        assert sorted(a["group/sub"]) == names and len(names) == 13
        for name in names:
            x, y = a[f"group/sub/{name}"], b[f"group/sub/{name}"]
            assert _describe(x) == _describe(y), name
            np.testing.assert_array_equal(x[()], y[()])
        assert sio.content_digest(a) == sio.content_digest(b)
