"""The soft engine's threads from Python: any count gives the serial trajectory and ledger bit
for bit (tests/cpp/test_soft_threads.cpp covers the kernels in depth); bad counts are refused by
name, on both engines, in sawflow.run and on the command line."""

import numpy as np
import pytest

import sawflow
from sawflow import HardEngine, Scene, SoftEngine, _core
from sawflow.engine import DEFAULT_THREADS


def _scene(**changes) -> Scene:
    return Scene().replace(**{"grains.layers": 4, "base.teeth": 10, "drive.frequency": 0.5, **changes})


def _state(e) -> list[np.ndarray]:
    led = e.energy()
    return [e.positions, e.velocities, e.omegas, e.x_unwrapped,
            np.array([led[k] for k in sorted(led)])]


# The base with polydisperse grains (the default), the linear law, and the monodisperse kernel.
@pytest.mark.parametrize("changes", [{}, {"contact.repulsion": "linear"},
                                     {"grains.diameter_min": 1.0, "grains.diameter_max": 1.0}],
                         ids=["wca-polydisperse", "linear", "monodisperse"])
def test_any_thread_count_gives_the_serial_trajectory(changes):
    scene = _scene(**changes)
    runs = []
    for threads in (1, 2, 3, 4):
        e = SoftEngine(scene, threads=threads)
        e._engine.grains_per_thread = 1   # threads on this small layer too
        e.advance_cycles(1)
        e.advance_to(e.time + 0.4 * e.period)   # inside a cycle, after some list rebuilds
        assert e.threads == threads
        runs.append(_state(e))
    for other in runs[1:]:
        for a, b in zip(runs[0], other):
            assert a.tobytes() == b.tobytes()


def test_default_is_the_idle_cores_for_a_layer_the_engine_splits(monkeypatch):
    from sawflow import _core, engine

    assert DEFAULT_THREADS is None
    # A paper-sized layer steps serially and the load is not even looked at.
    def no_probe(cores, window=0.1):
        raise AssertionError("idle_cores probed for a layer that stays serial")
    monkeypatch.setattr(engine, "idle_cores", no_probe)
    e = SoftEngine(_scene())
    assert e.threads == 1 and e._engine.grains_per_thread == _core.SoftEngine.default_grains_per_thread == 2048
    e.threads = 2
    assert e.threads == 2
    HardEngine(_scene())   # the hard engine keeps its one thread
    # A layer of 11 520 grains (two threads' worth, 32 paper widths): as many threads as cores are idle.
    wide = _scene(**{"box.width": 2880.0, "grains.columns": 2880, "base.teeth": 320})
    cores = _core.SoftEngine.default_threads()
    for idle in (1, 2):
        monkeypatch.setattr(engine, "idle_cores", lambda c, window=0.1, idle=idle: min(c, idle))
        w = SoftEngine(wide)
        assert w.size == 11520 and w.threads == min(cores, idle)
    # An explicit count is taken as given; DEFAULT_THREADS = 1 restores the serial default.
    assert SoftEngine(wide, threads=1).threads == 1
    monkeypatch.setattr(engine, "DEFAULT_THREADS", 1)
    assert SoftEngine(wide).threads == 1


def test_idle_cores_counts_whole_cores_left_by_others():
    from sawflow.engine import cores_left_idle, idle_cores, other_processes_busy

    assert [cores_left_idle(2, b) for b in (0.0, 0.4, 0.6, 1.0, 1.9, 5.0)] == [2, 2, 1, 1, 1, 1]
    assert cores_left_idle(16, 3.2) == 13 and cores_left_idle(4, None) == 4
    busy = other_processes_busy(0.05)
    assert busy is None or busy >= 0.0
    assert 1 <= idle_cores(3, 0.05) <= 3


def test_a_sweep_point_runs_on_one_thread(tmp_path, monkeypatch):
    # Whatever the single-run default, a sweep's point runs single-threaded: one worker
    # process per core.
    import sys

    from sawflow import sweeps

    run_module = sys.modules["sawflow.run"]

    seen = []
    real = run_module.run

    def spy(*args, **kwargs):
        seen.append(kwargs.get("threads"))
        return real(*args, **kwargs)

    monkeypatch.setattr(run_module, "run", spy)
    scene = _scene(**{"measure.equilibration": 0, "measure.cycles": 2, "measure.blocks": 2})
    status, _ = sweeps.run_point(scene.to_toml(), "soft", str(tmp_path))
    assert status == "ran"
    assert seen == [1]


@pytest.mark.parametrize("bad", [0, -2, 1.5, True, "2"])
def test_bad_thread_counts_are_refused_by_name(bad):
    with pytest.raises(ValueError, match="threads = "):
        SoftEngine(_scene(), threads=bad)


def test_hard_engine_accepts_one_thread_only():
    HardEngine(_scene(), threads=1)
    HardEngine(_scene(), threads=None)
    with pytest.raises(ValueError, match=r"threads = 2: the hard engine runs on one thread; the "
                                         r"allowed value is 1"):
        HardEngine(_scene(), threads=2)


def test_run_and_cli_take_threads(tmp_path):
    scene = _scene(**{"measure.equilibration": 0, "measure.cycles": 2, "measure.blocks": 2})
    one = sawflow.run(scene, progress=False, threads=1)
    two = sawflow.run(scene, progress=False, threads=2)
    assert np.array_equal(one.cycles["flow"], two.cycles["flow"])
    with pytest.raises(ValueError, match="threads = 0"):
        sawflow.run(scene, progress=False, threads=0)
    with pytest.raises(ValueError, match="threads = 3: the hard engine"):
        sawflow.run(scene, engine="hard", progress=False, threads=3)
    from sawflow.cli import main

    path = tmp_path / "scene.toml"
    path.write_text(scene.to_toml())
    assert main(["run", str(path), "-o", str(tmp_path / "r.h5"), "--threads", "2",
                 "--no-progress"]) == 0
    assert main(["run", str(path), "-o", str(tmp_path / "h.h5"), "--engine", "hard",
                 "--threads", "2", "--no-progress"]) != 0


def test_the_setup_summary_says_how_many_threads_step(caplog):
    # The team a step really uses: the count asked for, at most one per 2048 grains.
    import logging

    caplog.set_level(logging.DEBUG, logger="sawflow")
    wide = _scene(**{"box.width": 2880.0, "grains.columns": 2880, "base.teeth": 320,
                     "measure.cycles": 2, "measure.blocks": 2})
    for threads, expected in ((2, "2 threads;"), (1, "1 thread;")):
        caplog.clear()
        sawflow.run(wide, threads=threads, progress=True)
        (summary,) = [r.getMessage() for r in caplog.records if r.getMessage().startswith("run: ")]
        assert "(400 steps per cycle), " + expected in summary, summary
    caplog.clear()
    sawflow.run(_scene(**{"measure.cycles": 2, "measure.blocks": 2}), threads=2, progress=True)
    (summary,) = [r.getMessage() for r in caplog.records if r.getMessage().startswith("run: ")]
    assert "1 thread;" in summary   # 360 grains: one 2048-grain share


def test_bench_threads_reports_both_counts_and_the_orders(capsys):
    """bench/bench_threads.py on a small wide layer (12 paper widths: 4320 grains, in the spatial
    order): a line per layer with both thread counts' costs and the speedup, and the --order line."""
    import importlib.util
    import pathlib
    import re

    path = pathlib.Path(__file__).resolve().parents[2] / "bench" / "bench_threads.py"
    spec = importlib.util.spec_from_file_location("bench_threads", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    assert bench.wide_scene(12).grains.columns * 4 >= _core.SoftEngine.default_spatial_order_grains
    assert bench.main(["--factors", "12", "--mix", "1", "--cycles", "1", "--repeats", "1", "--order"]) == 0
    out = capsys.readouterr().out
    m = re.search(r"N = 4320: 1 thread ([\d.]+) .*2 threads ([\d.]+) .*speedup ([\d.]+)", out)
    assert m and all(float(v) > 0 for v in m.groups()), out
    m = re.search(r"user's order ([\d.]+), spatial order ([\d.]+) ns .*ratio ([\d.]+)", out)
    assert m and all(float(v) > 0 for v in m.groups()), out
    # --paper: the orders alone, on a paper-width layer (h = 2, s = 10: 180 grains, one thread).
    assert bench.main(["--paper", "2,10,0.6", "--mix", "1", "--repeats", "1"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("h = 2, s = 10, f = 0.6 (N = 180, after 1 cycles)"), out
    m = re.search(r"user's order ([\d.]+), spatial order ([\d.]+) ns .*ratio ([\d.]+)", out)
    assert m and all(float(v) > 0 for v in m.groups()) and "N = 4320" not in out, out


def test_a_wide_layer_in_the_spatial_order_resumes_bit_for_bit_on_any_thread_count(tmp_path):
    """4320 grains (12 paper widths: the engine's spatial order) through sawflow.run: run on two
    threads, stopped after a checkpoint and resumed on one, every dataset of the run file equals
    the uninterrupted two-thread run's, and its frames hold the user's grains (the diameters,
    fixed per grain, in the order the scene's grid made them)."""
    import h5py

    wide = _scene(**{"box.width": 1080.0, "grains.columns": 1080, "base.teeth": 120,
                     "measure.cycles": 6, "measure.blocks": 2})
    assert SoftEngine(wide).size >= _core.SoftEngine.default_spatial_order_grains
    whole = tmp_path / "whole.h5"
    sawflow.run(wide, output=whole, threads=2, progress=False, checkpoint_every=2, frames_every=3)

    class Stop(Exception):
        pass

    def stop(i, rec):
        if i == 3:
            raise Stop

    out = tmp_path / "resumed.h5"
    with pytest.raises(Stop):
        sawflow.run(wide, output=out, threads=2, progress=False, checkpoint_every=2, frames_every=3,
                    callback=stop)
    sawflow.run(wide, output=out, threads=1, progress=False, checkpoint_every=2, frames_every=3,
                resume=True)

    def datasets(path):
        found = {}
        with h5py.File(path, "r") as f:
            f.visititems(lambda n, o: found.__setitem__(n, o[()]) if isinstance(o, h5py.Dataset) else None)
        return found

    a, b = datasets(whole), datasets(out)
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k], b[k]), k
    assert np.array_equal(sawflow.load(whole).diameters, SoftEngine(wide).diameters)
