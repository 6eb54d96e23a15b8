"""No silent loss: existing outputs and checkpoints are refused unless forced, a live run locks
its output, killed writes' temporaries are cleaned up, ``replace(table={...})`` merges."""

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

import sawflow
from sawflow import io as sio
from sawflow.scene import Grains

from conftest import cli, small_scene

QUICK = {"measure.cycles": 4, "measure.blocks": 2}


@pytest.fixture()
def quick():
    return small_scene(**QUICK)


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_existing_output_is_refused_unless_overwrite(tmp_path, quick):
    out = tmp_path / "run.h5"
    first = sawflow.run(quick, output=out, progress=False)
    other = quick.replace(**{"base.teeth": 9})
    with pytest.raises(ValueError, match=f"output {out} exists.*overwrite=True"):
        sawflow.run(other, output=out, progress=False)
    assert sawflow.load(out) == first                      # untouched
    second = sawflow.run(other, output=out, progress=False, overwrite=True)
    assert sawflow.load(out) == second and second.scene.base.teeth == 9
    assert sorted(os.listdir(tmp_path)) == ["run.h5"]    # no lock file left behind


def test_cli_refuses_existing_files_and_force_writes(tmp_path, quick):
    scene_file = tmp_path / "scene.toml"
    scene_file.write_text(quick.to_toml())
    text = scene_file.read_text()
    p = cli("run", scene_file, "-o", scene_file, "--no-progress")   # the scene file itself
    assert p.returncode == 2 and f"output {scene_file} exists" in p.stderr and "--force" in p.stderr
    assert scene_file.read_text() == text
    out = tmp_path / "run.h5"
    assert cli("run", scene_file, "-o", out, "--no-progress").returncode == 0
    before = out.read_bytes()
    p = cli("run", scene_file, "-o", out, "--no-progress", "--set", "base.teeth=9")
    assert p.returncode == 2 and str(out) in p.stderr
    assert out.read_bytes() == before
    p = cli("run", scene_file, "-o", out, "--no-progress", "--set", "base.teeth=9", "--force")
    assert p.returncode == 0, p.stderr
    assert sawflow.load(out).scene.base.teeth == 9
    png = tmp_path / "p.png"
    assert cli("plot", out, "-o", png).returncode == 0
    p = cli("plot", out, "-o", out)                               # a plot over the run file
    assert p.returncode == 2 and "exists" in p.stderr
    assert sawflow.load(out).scene.base.teeth == 9
    assert cli("plot", out, "-o", png, "--force").returncode == 0


def test_fresh_run_refuses_to_discard_a_checkpoint(tmp_path, quick):
    scene = quick.replace(**{"measure.cycles": 8})
    out = tmp_path / "run.h5"
    part = tmp_path / "run.h5.part"

    def stop(i, rec):
        if i == 5:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        sawflow.run(scene, output=out, progress=False, checkpoint_every=2, callback=stop)
    assert part.exists()
    before = part.read_bytes()
    with pytest.raises(ValueError, match=r"run.h5.part is the checkpoint of an unfinished run.*"
                                         r"resume=True.*--resume.*overwrite=True"):
        sawflow.run(scene, output=out, progress=False)
    assert part.read_bytes() == before
    resumed = sawflow.run(scene, output=out, progress=False, checkpoint_every=2, resume=True)
    reference = sawflow.run(scene, progress=False)
    assert (resumed.cycles["flow"] == reference.cycles["flow"]).all()
    assert (resumed.positions == reference.positions).all()
    assert not part.exists()
    # Forced: the checkpoint is discarded and the run starts afresh.
    with pytest.raises(KeyboardInterrupt):
        sawflow.run(scene, output=tmp_path / "b.h5", progress=False, checkpoint_every=2,
                    callback=stop)
    sawflow.run(scene, output=tmp_path / "b.h5", progress=False, overwrite=True)
    assert not (tmp_path / "b.h5.part").exists()


def test_cli_names_resume_for_a_leftover_checkpoint(tmp_path, quick):
    scene_file = tmp_path / "scene.toml"
    scene_file.write_text(quick.to_toml())
    out = tmp_path / "run.h5"
    (tmp_path / "run.h5.part").write_bytes(b"a checkpoint")
    p = cli("run", scene_file, "-o", out, "--no-progress")
    assert p.returncode == 2 and "--resume" in p.stderr and "--force" in p.stderr
    assert (tmp_path / "run.h5.part").read_bytes() == b"a checkpoint"


HOLDER = textwrap.dedent("""
    import os, sys, time
    import sawflow
    scene = sawflow.Scene.from_toml(sys.argv[1])
    started, release = sys.argv[3], sys.argv[4]

    def hold(i, rec):
        if i == 0:
            open(started, "w").close()
            deadline = time.monotonic() + 120
            while not os.path.exists(release) and time.monotonic() < deadline:
                time.sleep(0.05)

    sawflow.run(scene, output=sys.argv[2], progress=False, callback=hold)
""")


def test_two_concurrent_runs_on_one_output(tmp_path, quick):
    """Run A holds the output (paused inside its first cycle); run B, another scene on the same
    output, refuses at once naming the path, even with --force; A then writes its file."""
    scene_a = tmp_path / "a.toml"
    scene_a.write_text(quick.to_toml())
    scene_b = tmp_path / "b.toml"
    scene_b.write_text(quick.replace(**{"base.teeth": 9}).to_toml())
    out, started, release = tmp_path / "run.h5", tmp_path / "started", tmp_path / "release"
    script = tmp_path / "holder.py"
    script.write_text(HOLDER)
    env = dict(os.environ, PYTHONWARNINGS="error")
    a = subprocess.Popen([sys.executable, str(script), str(scene_a), str(out), str(started),
                          str(release)], env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not started.exists():
            assert a.poll() is None, a.communicate()
            assert time.monotonic() < deadline
            time.sleep(0.05)
        for extra in ([], ["--force"]):
            t0 = time.monotonic()
            b = cli("run", scene_b, "-o", out, "--no-progress", *extra)
            assert b.returncode == 2, b.stderr
            assert f"output {out} is in use by another running process" in b.stderr
            assert time.monotonic() - t0 < 60       # refused, not waiting for A
        with pytest.raises(sio.FileLockedError, match=str(out)):
            sawflow.run(quick, output=out, progress=False, overwrite=True)
        assert not out.exists()
    finally:
        release.touch()
        _, err = a.communicate(timeout=300)
    assert a.returncode == 0, err
    assert sawflow.load(out).scene == quick          # A's scene, not B's
    assert sorted(os.listdir(tmp_path)) == ["a.toml", "b.toml", "holder.py", "release",
                                            "run.h5", "started"]


def test_stale_temporaries_are_removed(tmp_path, quick):
    out = tmp_path / "run.h5"
    dead = _dead_pid()
    for name in (f"run.h5.tmp-{dead}", f"run.h5.part.tmp-{dead}", "run.h5.tmp-1"):
        (tmp_path / name).write_bytes(b"half a file")
    (tmp_path / "other.h5.tmp-1").write_bytes(b"not ours")
    sawflow.run(quick, output=out, progress=False)
    # Under the output's lock every temporary of run.h5 and run.h5.part is a killed write's.
    assert sorted(os.listdir(tmp_path)) == ["other.h5.tmp-1", "run.h5"]


def test_replace_atomically_keeps_live_writers_temporaries(tmp_path):
    path = tmp_path / "x.txt"
    dead, live = _dead_pid(), os.getppid()
    (tmp_path / f"x.txt.tmp-{dead}").write_text("killed")
    (tmp_path / f"x.txt.tmp-{live}").write_text("still writing")
    sio.replace_atomically(path, lambda tmp: Path(tmp).write_text("done"))
    assert path.read_text() == "done"
    assert sorted(os.listdir(tmp_path)) == ["x.txt", f"x.txt.tmp-{live}"]


def test_lock_is_exclusive_and_removed(tmp_path):
    lock = tmp_path / "x.lock"
    with sio.locked(lock, wait=False, what="thing x"):
        assert lock.exists()
        with pytest.raises(sio.FileLockedError, match="thing x is in use"):
            with sio.locked(lock, wait=False, what="thing x"):
                pass
    assert not lock.exists()
    with sio.locked(lock, wait=True):
        pass
    assert not lock.exists()


def test_replace_with_a_table_mapping_merges():
    s = sawflow.Scene().replace(**{"grains.seed": 7, "grains.diameter_min": 0.8})
    t = s.replace(grains={"layers": 8})
    assert t.grains.layers == 8
    assert t.grains.seed == 7 and t.grains.diameter_min == 0.8        # kept, not defaults
    assert t == s.replace(**{"grains.layers": 8})
    u = s.replace(grains=Grains(layers=8))                             # an object replaces
    assert u.grains == Grains(layers=8) and u.grains.seed == 1
    with pytest.raises(ValueError, match="unknown key 'grains.layer'"):
        s.replace(grains={"layer": 8})
    with pytest.raises(ValueError, match="grains.layers is given twice"):
        s.replace(**{"grains": {"layers": 8}, "grains.layers": 9})
    with pytest.raises(ValueError, match="grains.layers"):
        s.replace(grains={"layers": 8.5})
