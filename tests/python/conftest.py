"""Shared fixtures: small scenes (a few hundred grains, tens of cycles) so the suite stays fast."""

import os
import subprocess
import sys

import pytest

import sawflow

SMALL = {"grains.layers": 2, "base.teeth": 10, "measure.cycles": 20, "measure.blocks": 4}


def small_scene(**changes) -> sawflow.Scene:
    return sawflow.Scene().replace(**{**SMALL, **changes})


@pytest.fixture(scope="session")
def scene() -> sawflow.Scene:
    return small_scene()


@pytest.fixture(scope="session")
def run_file(tmp_path_factory, scene):
    """One short checkpointed run with extra frames, written to disk: (path, Result)."""
    path = tmp_path_factory.mktemp("run") / "run.h5"
    result = sawflow.run(scene, output=path, progress=False, checkpoint_every=5, frames_every=10)
    return path, result


def cli(*args, cwd=None) -> subprocess.CompletedProcess:
    """``python -m sawflow ARGS`` in a subprocess."""
    env = dict(os.environ, PYTHONWARNINGS="error")
    return subprocess.run([sys.executable, "-m", "sawflow", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, env=env, timeout=300)
