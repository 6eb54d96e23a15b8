"""Shared fixtures: small scenes (a few hundred grains, tens of cycles) so the suite stays fast."""

import os
import subprocess
import sys

import pytest

import sawflow

SMALL = {"grains.layers": 2, "base.teeth": 10, "measure.cycles": 20, "measure.blocks": 4}
# For the event-driven engine: 20 grains over two teeth, a few cycles.
TINY_HARD = {"box.width": 10.0, "grains.columns": 10, "grains.layers": 2, "base.teeth": 2,
             "measure.cycles": 4, "measure.blocks": 2}


def small_scene(**changes) -> sawflow.Scene:
    return sawflow.Scene().replace(**{**SMALL, **changes})


def tiny_hard_scene(**changes) -> sawflow.Scene:
    return sawflow.Scene().replace(**{**TINY_HARD, **changes})


def processed_events(statistics) -> int:
    """The five kinds of event that HardStatistics::events() adds up."""
    return sum(statistics[k] for k in ("grain_collisions", "base_collisions", "wall_reflections",
                                       "cell_crossings", "horizon_events"))


@pytest.fixture(scope="session")
def scene() -> sawflow.Scene:
    return small_scene()


@pytest.fixture(scope="session")
def run_file(tmp_path_factory, scene):
    """One short checkpointed run with extra frames, written to disk: (path, Result)."""
    path = tmp_path_factory.mktemp("run") / "run.h5"
    result = sawflow.run(scene, output=path, progress=False, checkpoint_every=5, frames_every=10)
    return path, result


@pytest.fixture(scope="module")
def client():
    """One explicitly started LocalCluster with two single-threaded workers for the module."""
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=40) as cluster, Client(cluster) as c:
        yield c


def cli(*args, cwd=None) -> subprocess.CompletedProcess:
    """``python -m sawflow ARGS`` in a subprocess."""
    env = dict(os.environ, PYTHONWARNINGS="error")
    return subprocess.run([sys.executable, "-m", "sawflow", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, env=env, timeout=300)
