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
    *(f"cycles/energy/{k}" for k in ("kinetic", "potential", "work_base", "dissipated",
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
