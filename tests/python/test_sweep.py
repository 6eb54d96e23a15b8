"""Sweeps: the spec (Python and TOML), running on Dask, reuse, kill and resume, failed points."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import sawflow
from sawflow.result import ENERGY_CHANNEL_KEYS, same_values
from sawflow.sweeps import DATASET_NAME, POINTS_DIR, SPEC_NAME, Sweep, point_digest
from conftest import cli, tiny_hard_scene

AXES = {"base.teeth": [2, 5], "drive.frequency": [0.5, 0.6]}


def tiny_sweep(engine="soft", **changes) -> Sweep:
    return Sweep(tiny_hard_scene(**changes), axes=AXES, engine=engine)


def same_dataset(a, b) -> bool:
    """Equal in every variable, coordinate and attribute but the measured wall time."""
    return a.drop_vars("wall_seconds").identical(b.drop_vars("wall_seconds"))


@pytest.fixture(scope="module")
def finished(tmp_path_factory, client):
    """The tiny soft sweep, run once on the module's cluster: (spec, directory, dataset)."""
    spec = tiny_sweep()
    directory = tmp_path_factory.mktemp("sweep")
    return spec, directory, sawflow.sweep(spec, directory, client=client, progress=False)


# ---- the spec ---------------------------------------------------------------------------

def test_spec_round_trips_through_toml(tmp_path):
    spec = tiny_sweep("hard")
    assert Sweep.from_toml_string(spec.to_toml()) == spec
    path = tmp_path / "sweep.toml"
    path.write_text(spec.to_toml())
    again = Sweep.from_toml(path)
    assert again == spec and again.engine == "hard" and again.axes == {
        "base.teeth": (2, 5), "drive.frequency": (0.5, 0.6)}
    assert len(again) == 4 and again.shape == (2, 2)
    points = Sweep(spec.scene, points=[{"base.teeth": 2, "hard.restitution": "soft"},
                                       {"base.teeth": 3, "hard.restitution": 0.8}])
    assert Sweep.from_toml_string(points.to_toml()) == points and points.shape == (2,)


def test_spec_from_toml_with_a_scene_file(tmp_path):
    (tmp_path / "base.toml").write_text(tiny_hard_scene().to_toml())
    (tmp_path / "s.toml").write_text('[sweep]\nengine = "hard"\nscene = "base.toml"\n'
                                     '[sweep.axes]\n"base.teeth" = [2, 5]\n')
    spec = Sweep.from_toml(tmp_path / "s.toml")
    assert spec.scene == tiny_hard_scene() and spec.engine == "hard"
    (tmp_path / "both.toml").write_text('[sweep]\nscene = "base.toml"\n[sweep.axes]\n'
                                        '"base.teeth" = [2]\n[grains]\nlayers = 3\n')
    with pytest.raises(ValueError, match="keep one of them"):
        Sweep.from_toml(tmp_path / "both.toml")


def test_expansion_is_the_cartesian_product_in_order():
    points = tiny_sweep().expand()
    assert [p.assignment for p in points] == [
        {"base.teeth": 2, "drive.frequency": 0.5}, {"base.teeth": 2, "drive.frequency": 0.6},
        {"base.teeth": 5, "drive.frequency": 0.5}, {"base.teeth": 5, "drive.frequency": 0.6}]
    assert [p.index for p in points] == [(0, 0), (0, 1), (1, 0), (1, 1)]
    assert points[3].scene == tiny_hard_scene(**{"base.teeth": 5, "drive.frequency": 0.6})
    assert len({p.digest for p in points}) == 4
    # The digest is of the point's full scene and the engine, however the point was reached.
    assert points[3].digest == point_digest(points[3].scene, "soft")
    assert points[3].digest != point_digest(points[3].scene, "hard")


@pytest.mark.parametrize("kwargs, message", [
    ({"axes": {"base.tooth": [1, 2]}}, "unknown key 'base.tooth'"),
    ({"axes": {"base.teeth": []}}, "sweep axis 'base.teeth' is empty"),
    ({"axes": {}}, "sweep.axes is empty"),
    ({"axes": {"base.teeth": [2, 2]}}, "repeats the value 2"),
    ({"axes": {"base.teeth": [2.5]}}, "base.teeth = 2.5"),
    ({"axes": {"base.teeth": 2}}, "expected a list of values"),
    ({"axes": {"base.teeth": [2]}, "engine": "lammps"}, "sweep.engine = 'lammps'"),
    ({"axes": {"base.teeth": [2]}, "points": [{"base.teeth": 2}]}, "not both"),
    ({}, "not both and not neither"),
    ({"points": []}, "sweep.points is empty"),
    ({"points": [{"base.teeth": 2}, {"drive.frequency": 0.5}]}, "every point must set the same"),
    ({"points": [{"base.teeth": 2}, {"base.teeth": 2}]}, "repeats point 0"),
])
def test_bad_spec_is_refused_naming_the_key(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Sweep(tiny_hard_scene(), **kwargs)


def test_bad_spec_refused_before_anything_is_written(tmp_path):
    (tmp_path / "s.toml").write_text('[sweep]\nengines = "soft"\n[sweep.axes]\n"base.teeth" = [2]\n')
    with pytest.raises(ValueError, match="unknown key 'sweep.engines'"):
        sawflow.sweep(tmp_path / "s.toml", tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists()


def test_a_swept_key_cannot_be_set_in_the_base_scene():
    spec = tiny_sweep()
    assert spec.replace_scene(**{"grains.layers": 3}).scene.grains.layers == 3
    with pytest.raises(ValueError, match="'base.teeth' is an axis of this sweep"):
        spec.replace_scene(**{"base.teeth": 3})


# ---- running ----------------------------------------------------------------------------

def test_dataset_layout(finished):
    spec, directory, ds = finished
    assert dict(ds.sizes) == {"base.teeth": 2, "drive.frequency": 2, "z": ds.sizes["z"]}
    assert list(ds["base.teeth"].values) == [2, 5]
    assert list(ds["drive.frequency"].values) == [0.5, 0.6]
    np.testing.assert_allclose(ds["z"].values, (np.arange(ds.sizes["z"]) + 0.5) * 1.2)
    for name in ("flow", "flow_err", "wall_seconds", "profile_velocity", "profile_error",
                 "profile_count", "error", "run_file", "dissipated", "statistics_steps",
                 "fluidization", *ENERGY_CHANNEL_KEYS):
        assert name in ds, name
        assert "long_name" in ds[name].attrs and "units" in ds[name].attrs, name
    assert ds["flow"].attrs["units"] == "d/tau"
    assert ds.attrs["engine"] == "soft" and ds.attrs["sawflow_version"] == sawflow.__version__
    assert Sweep.from_toml_string(ds.attrs["sweep_toml"]) == spec
    assert np.all(ds["error"].values == "")
    assert np.all(np.isfinite(ds["flow"].values)) and np.all(ds["flow_err"].values > 0)
    assert (directory / SPEC_NAME).exists() and (directory / DATASET_NAME).exists()
    assert not list((directory / POINTS_DIR).glob("*.lock"))
    assert not list((directory / POINTS_DIR).glob("*.part"))
    assert same_dataset(sawflow.load_sweep(directory), ds)


def test_each_point_equals_a_plain_run(finished):
    spec, directory, ds = finished
    for pt in spec.expand():
        sel = {k: v for k, v in pt.assignment.items()}
        point = sawflow.load(directory / str(ds["run_file"].sel(sel).values))
        plain = sawflow.run(pt.scene, engine="soft", progress=False)
        for name in ("flow", "flow_err", "profile", "energy", "energy_initial", "cycles",
                     "strata", "statistics", "blocks_used", "scene", "engine"):
            assert same_values(getattr(point, name), getattr(plain, name)), (pt.label(), name)
        # The dataset holds the run file's numbers, bit for bit.
        assert float(ds["flow"].sel(sel)) == plain.flow
        assert float(ds["flow_err"].sel(sel)) == plain.flow_err
        assert float(ds["fluidization"].sel(sel)) == plain.fluidization
        n = len(plain.diameters)
        channels = [float(ds[k].sel(sel)) for k in ENERGY_CHANNEL_KEYS]
        assert channels == [float(np.mean(plain.energy[k])) / n for k in ENERGY_CHANNEL_KEYS]
        assert sum(channels) == pytest.approx(float(ds["dissipated"].sel(sel)), rel=1e-12)
        m = len(plain.profile.z)
        np.testing.assert_array_equal(ds["profile_velocity"].sel(sel).values[:m],
                                      plain.profile.velocity)
        assert np.all(np.isnan(ds["profile_velocity"].sel(sel).values[m:]))


def test_second_run_recomputes_nothing(finished):
    spec, directory, ds = finished
    files = sorted((directory / POINTS_DIR).glob("*.h5"))
    stamps = [f.stat().st_mtime_ns for f in files]
    # No point is left to run, so no cluster is needed: this address is never contacted.
    again = sawflow.sweep(spec, directory, client="tcp://127.0.0.1:9", progress=False)
    assert same_dataset(again, ds)
    assert [f.stat().st_mtime_ns for f in files] == stamps


def test_default_local_cluster_gives_the_same_dataset(finished, tmp_path):
    spec, _, ds = finished
    assert same_dataset(sawflow.sweep(spec, tmp_path, progress=False), ds)


def test_a_grown_sweep_reuses_the_points_it_has(finished, tmp_path, client):
    spec, directory, ds = finished
    import shutil

    shutil.copytree(directory, tmp_path / "grown")
    grown = Sweep(spec.scene, axes={"base.teeth": [2, 5, 3], "drive.frequency": [0.5, 0.6]})
    files = {f.name: f.stat().st_mtime_ns for f in (tmp_path / "grown" / POINTS_DIR).glob("*.h5")}
    big = sawflow.sweep(grown, tmp_path / "grown", client=client, progress=False)
    assert big.sizes["base.teeth"] == 3
    old = big.sel({"base.teeth": [2, 5]})
    for name in ("flow", "flow_err", "error", "run_file", "statistics_steps"):
        np.testing.assert_array_equal(old[name].values, ds[name].values)
    depth = ds.sizes["z"]
    np.testing.assert_array_equal(old["profile_velocity"].values[..., :depth],
                                  ds["profile_velocity"].values)
    assert np.all(np.isnan(old["profile_velocity"].values[..., depth:]))
    for name, stamp in files.items():
        assert (tmp_path / "grown" / POINTS_DIR / name).stat().st_mtime_ns == stamp


def test_explicit_points_have_a_point_dimension(tmp_path, client):
    spec = Sweep(tiny_hard_scene(), points=[{"base.teeth": 2, "drive.frequency": 0.5},
                                            {"base.teeth": 5, "drive.frequency": 0.6}])
    ds = sawflow.sweep(spec, tmp_path, client=client, progress=False)
    assert ds.sizes["point"] == 2
    assert list(ds["base.teeth"].values) == [2, 5] and ds["base.teeth"].dims == ("point",)
    plain = sawflow.run(spec.expand()[1].scene, progress=False)
    assert float(ds["flow"][1]) == plain.flow


def test_failed_points_are_recorded_and_the_rest_finish(tmp_path, client):
    # teeth = 0 fails the scene's range check (never run); dt = 0.5 is refused by the soft
    # engine when it is built (a run failure, remembered in the point's .error file).
    spec = Sweep(tiny_hard_scene(), axes={"base.teeth": [0, 2], "soft.dt": [0.005, 0.5]})
    ds = sawflow.sweep(spec, tmp_path, client=client, progress=False)
    err = ds["error"]
    assert "base.teeth" in str(err.sel({"base.teeth": 0, "soft.dt": 0.005}).values)
    assert "soft.dt" in str(err.sel({"base.teeth": 2, "soft.dt": 0.5}).values) or \
        "dt" in str(err.sel({"base.teeth": 2, "soft.dt": 0.5}).values)
    good = {"base.teeth": 2, "soft.dt": 0.005}
    assert str(err.sel(good).values) == ""
    assert np.isfinite(float(ds["flow"].sel(good)))
    bad = ds["flow"].values[ds["error"].values != ""]
    assert bad.size == 3 and np.all(np.isnan(bad))
    assert len(list((tmp_path / POINTS_DIR).glob("*.error"))) == 1
    # Remembered: a rerun neither retries nor needs a cluster.
    again = sawflow.sweep(spec, tmp_path, client="tcp://127.0.0.1:9", progress=False)
    assert same_dataset(again, ds)


def test_hard_engine_sweep(tmp_path, client):
    spec = Sweep(tiny_hard_scene(), axes={"hard.restitution": [0.9, "soft"]}, engine="hard")
    ds = sawflow.sweep(spec, tmp_path, client=client, progress=False)
    assert list(ds["hard.restitution"].values) == ["0.9", "soft"]
    assert np.all(ds["statistics_base_collisions"].values > 0)
    plain = sawflow.run(spec.expand()[1].scene, engine="hard", progress=False)
    assert float(ds["flow"].sel({"hard.restitution": "soft"})) == plain.flow


def test_load_sweep_of_an_unfinished_directory_says_how_to_finish(tmp_path):
    (tmp_path / SPEC_NAME).write_text(tiny_sweep().to_toml())
    with pytest.raises(FileNotFoundError, match="run `sawflow sweep"):
        sawflow.load_sweep(tmp_path)


# ---- the command line, and a sweep killed with SIGKILL ---------------------------------

def test_cli_sweep_with_set_and_summary_lines(tmp_path):
    (tmp_path / "s.toml").write_text(tiny_sweep().to_toml())
    done = cli("sweep", tmp_path / "s.toml", "-d", tmp_path / "out", "--set", "grains.layers=3")
    assert done.returncode == 0, done.stderr
    assert "4 points (soft engine), 0 failed" in done.stdout
    assert done.stdout.count("flow = ") == 4 and "base.teeth=5 drive.frequency=0.6" in done.stdout
    ds = sawflow.load_sweep(tmp_path / "out")
    assert Sweep.from_toml_string(ds.attrs["sweep_toml"]).scene.grains.layers == 3


@pytest.mark.parametrize("args, message", [
    (["sweep", "missing.toml", "-d", "out"], "missing.toml: no such sweep file"),
    (["sweep", "s.toml", "-d", "out", "--set", "base.teeth=3"], "is an axis of this sweep"),
    (["sweep", "s.toml", "-d", "out", "--set", "base.tooth=3"], "unknown key 'base.tooth'"),
])
def test_cli_sweep_bad_input(tmp_path, args, message):
    (tmp_path / "s.toml").write_text(tiny_sweep().to_toml())
    done = cli(*args, cwd=tmp_path)
    assert done.returncode == 2 and message in done.stderr, done.stderr
    assert not (tmp_path / "out").exists()


def test_cli_sweep_with_a_failed_point_exits_1_after_writing(tmp_path):
    spec = Sweep(tiny_hard_scene(), axes={"base.teeth": [0, 2]})
    (tmp_path / "s.toml").write_text(spec.to_toml())
    done = cli("sweep", tmp_path / "s.toml", "-d", tmp_path / "out", "--no-progress")
    assert done.returncode == 1
    assert "1 failed" in done.stdout and "failed: base.teeth=0" in done.stderr
    assert (tmp_path / "out" / DATASET_NAME).exists()


def test_sweep_killed_and_run_again_gives_the_uninterrupted_dataset(tmp_path, client):
    # Points of 40 cycles, checkpointed after every cycle: the sweep is killed (the whole process group,
    # workers included, as a crash would) once some point has a checkpoint, then run again.
    spec = Sweep(tiny_hard_scene(**{"measure.cycles": 40, "measure.blocks": 4}),
                 axes={"base.teeth": [2, 3, 5], "drive.frequency": [0.5, 0.6]})
    reference = sawflow.sweep(spec, tmp_path / "reference", client=client, progress=False)
    (tmp_path / "s.toml").write_text(spec.to_toml())
    points = tmp_path / "killed" / POINTS_DIR
    proc = subprocess.Popen([sys.executable, "-m", "sawflow", "sweep", str(tmp_path / "s.toml"),
                             "-d", str(tmp_path / "killed"), "--checkpoint-seconds", "0",
                             "--no-progress"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    deadline = time.monotonic() + 120
    try:
        while not list(points.glob("*.h5.part")) and time.monotonic() < deadline:
            assert proc.poll() is None, "the sweep finished before any checkpoint was seen"
            time.sleep(0.01)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    assert list(points.glob("*.h5.part")), "no checkpoint appeared"
    assert not (tmp_path / "killed" / DATASET_NAME).exists()
    finished_before = {f.name for f in points.glob("*.h5")}
    again = sawflow.sweep(spec, tmp_path / "killed", client=client, progress=False)
    assert same_dataset(again, reference)
    assert finished_before <= {f.name for f in points.glob("*.h5")}
    assert not list(points.glob("*.h5.part"))


def test_digest_depends_only_on_the_keys_that_differ_from_their_defaults():
    from sawflow.sweeps import non_default_keys

    scene = tiny_hard_scene(**{"drive.frequency": 0.6})
    assert non_default_keys(scene) == {
        "box": {"width": 10.0}, "grains": {"columns": 10, "layers": 2}, "base": {"teeth": 2},
        "drive": {"frequency": 0.6}, "measure": {"cycles": 4, "blocks": 2}}
    # A key set to its default is no key at all; a changed value changes the digest.
    same = scene.replace(**{"contact.gamma_s": 5.0, "hard.tangential": "walton"})
    assert point_digest(same, "soft") == point_digest(scene, "soft")
    assert point_digest(scene.replace(**{"contact.gamma_s": 4.0}), "soft") != \
        point_digest(scene, "soft")


def test_soft_layers_in_the_spatial_order_have_digests_of_their_own():
    """Every soft layer runs in the engine's spatial order by default (soft/soft_engine.cpp) and
    ran other trajectories before it, so its points get other names; a layer kept in the user's
    order keeps its earlier name, and the hard engine's points keep theirs."""
    from sawflow import _core
    from sawflow.sweeps import _spatial_order_line, in_spatial_order

    assert _core.SoftEngine.default_spatial_order_grains == sawflow.Scene().soft.spatial_order_grains == 1
    paper = sawflow.Scene().replace(**{"grains.layers": 12, "base.teeth": 20})
    user = paper.replace(**{"soft.spatial_order_grains": 4096})   # the default up to 5367ab1
    assert _spatial_order_line(paper, "soft") and not _spatial_order_line(paper, "hard")
    assert not _spatial_order_line(user, "soft")
    assert in_spatial_order(paper) and not in_spatial_order(user)
    # In the user's order, the name the point had before: the paper figure set's fig4 point at
    # h = 12, s = 20, as run on 2026-12-17 (its sweep.toml holds the old default 4096).
    assert point_digest(user, "soft") == "48407d2ac5c407565864159b"
    assert point_digest(paper, "soft") != point_digest(user, "soft")
    # The threshold's value names nothing but the order it picks.
    assert point_digest(paper.replace(**{"soft.spatial_order_grains": 1000}), "soft") == \
        point_digest(paper, "soft")
    assert point_digest(user, "hard") == point_digest(paper, "hard")
    wide = paper.replace(**{"box.width": 500.0, "grains.columns": 500, "base.teeth": 500,
                            "grains.layers": 9})
    assert point_digest(wide.replace(**{"soft.spatial_order_grains": 4096}), "soft") == \
        point_digest(wide, "soft")
    assert not _spatial_order_line(wide.replace(**{"soft.spatial_order_grains": 10**6}), "soft")
    # The engine applies the scene's threshold.
    assert sawflow.SoftEngine(paper)._engine.spatial_order_grains == 1
    assert sawflow.SoftEngine(user)._engine.spatial_order_grains == 4096
