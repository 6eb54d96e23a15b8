"""Checkpoints that cannot resume into a wrong answer: every damaged checkpoint is refused with
a message naming what is wrong (content digest, missing datasets and attributes, records cut
short, states that set_state refuses, records that disagree with the state); and resume as
documented: ``--resume`` alone continues with the checkpoint's scene, a different scene or
frame spacing is refused naming the field."""

import os

import h5py
import numpy as np
import pytest

import sawflow
from sawflow import io as sio

from conftest import cli, small_scene, tiny_hard_scene

SCENES = {
    "soft": lambda: small_scene(**{"measure.cycles": 8, "measure.blocks": 2}),
    "hard": lambda: tiny_hard_scene(**{"measure.cycles": 8, "measure.blocks": 2}),
}


def _interrupted(tmp_path, engine, frames_every=2):
    """A run stopped in cycle 5 with checkpoints every 2 cycles: RUN.h5.part after 4 cycles."""
    scene = SCENES[engine]()
    out = tmp_path / f"{engine}.h5"

    def stop(i, rec):
        if i == 4:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        sawflow.run(scene, engine=engine, output=out, progress=False, checkpoint_every=2,
                    frames_every=frames_every, callback=stop)
    return scene, out, tmp_path / f"{engine}.h5.part"


def _flip_bit(f, name, index, bit):
    a = f[name][()]
    raw = a.view(np.uint64) if a.dtype == np.float64 else a.view(np.int64)
    raw.flat[index] ^= np.uint64(1) << np.uint64(bit) if raw.dtype == np.uint64 else 1 << bit
    f[name][...] = a


def _redigest(f):
    """What a writer with a bug (or a hand edit that also rewrites the digest) leaves."""
    f.attrs[sio.DIGEST_ATTR] = sio.content_digest(f)


def _cut_records(f, n):
    for name in ["cycles/time", "cycles/flow", "cycles/top_wall_hits", "strata/displacement",
                 "strata/count"] + [f"cycles/energy/{k}" for k in sawflow.result.ENERGY_KEYS]:
        data = f[name][()][:n]
        del f[name]
        f.create_dataset(name, data=data)


def _cut_frames(f, n):
    for name in ("frames/time", "frames/positions", "frames/velocities", "frames/omegas",
                 "frames/base_offset"):
        data = f[name][()][:n]
        del f[name]
        f.create_dataset(name, data=data)


def _set_x(f, i, value):
    x = f["checkpoint/x"][()]
    x[i] = value
    f["checkpoint/x"][...] = x


def _overlap(f):
    x, y = f["checkpoint/x"][()], f["checkpoint/y"][()]
    x[1], y[1] = x[0] + 0.33, y[0]     # grain 1 two thirds inside grain 0
    f["checkpoint/x"][...] = x
    f["checkpoint/y"][...] = y


# (label, damage, message), each damage an edit of the open checkpoint file.
DAMAGES = [
    ("bit in checkpoint/x", lambda f: _flip_bit(f, "checkpoint/x", 3, 20),
     "contents do not match the digest"),
    ("bit in cycles/flow", lambda f: _flip_bit(f, "cycles/flow", 1, 0),
     "contents do not match the digest"),
    ("records cut short", lambda f: _cut_records(f, 3), "contents do not match the digest"),
    ("dataset removed", lambda f: f.__delitem__("checkpoint/vx"),
     "contents do not match the digest"),
    ("attribute removed", lambda f: f["checkpoint"].attrs.__delitem__("measured_cycles"),
     "contents do not match the digest"),
    ("no digest", lambda f: f.attrs.__delitem__(sio.DIGEST_ATTR), "has no content digest"),
    # The same damage with the digest rewritten: the other checks still name it.
    ("records cut short, redigested", lambda f: (_cut_records(f, 3), _redigest(f)),
     r"/cycles/time holds 3 cycles, but the checkpoint is after 4 measured cycles"),
    ("records and state disagree, redigested",
     lambda f: (_cut_records(f, 2), _cut_frames(f, 1),
                f["checkpoint"].attrs.__setitem__("measured_cycles", 2), _redigest(f)),
     r"engine state is at cycle 4, but the records hold 2 measured cycles"),
    ("energy record off, redigested",
     lambda f: (_flip_bit(f, "cycles/energy/kinetic", 3, 30), _redigest(f)),
     r"last record's kinetic energy .* is not the engine state's"),
    ("dataset removed, redigested", lambda f: (f.__delitem__("cycles/flow"), _redigest(f)),
     r"dataset /cycles/flow is missing"),
    ("state dataset removed, redigested",
     lambda f: (f.__delitem__("checkpoint/vx"), _redigest(f)), r"engine state is refused.*vx"),
    ("attribute removed, redigested",
     lambda f: (f["checkpoint"].attrs.__delitem__("measured_cycles"), _redigest(f)),
     r"attribute 'measured_cycles' of /checkpoint is missing"),
    ("initial energy removed, redigested",
     lambda f: (f["cycles/energy"].attrs.__delitem__("initial_kinetic"), _redigest(f)),
     r"attribute 'initial_kinetic' of /cycles/energy is missing"),
    ("NaN x, redigested", lambda f: (_set_x(f, 3, np.nan), _redigest(f)),
     r"restore: x\[3\] = nan is not finite"),
    ("frames cut, redigested",
     lambda f: (f.__delitem__("frames/base_offset"),
                f.create_dataset("frames/base_offset", data=[0.0]), _redigest(f)),
     r"the frames disagree in number"),
]


@pytest.mark.parametrize("engine", ["soft", "hard"])
@pytest.mark.parametrize("label,damage,message", DAMAGES, ids=[d[0] for d in DAMAGES])
def test_damaged_checkpoint_is_refused_naming_the_damage(tmp_path, engine, label, damage,
                                                         message):
    scene, out, part = _interrupted(tmp_path, engine)
    with h5py.File(part, "a") as f:
        damage(f)
    with pytest.raises(sio.CheckpointError, match=message) as info:
        sawflow.run(scene, engine=engine, output=out, progress=False, checkpoint_every=2,
                    frames_every=2, resume=True)
    assert str(part) in str(info.value)
    assert not out.exists() and part.exists()


def test_hard_checkpoint_with_an_overlap_is_refused(tmp_path):
    scene, out, part = _interrupted(tmp_path, "hard")
    with h5py.File(part, "a") as f:
        _overlap(f)
        _redigest(f)
    with pytest.raises(sio.CheckpointError, match=r"restore: the checkpoint's state has an "
                                                  r"overlap of 0\.6\d* between grains 0 and 1"):
        sawflow.run(scene, engine="hard", output=out, progress=False, resume=True)


def test_truncated_file_is_refused(tmp_path):
    scene, out, part = _interrupted(tmp_path, "soft")
    data = part.read_bytes()
    part.write_bytes(data[:len(data) // 2])
    with pytest.raises(sio.CheckpointError, match=f"{part}"):
        sawflow.run(scene, output=out, progress=False, resume=True)
    p = cli("run", "-o", out, "--resume", "--no-progress")
    assert p.returncode == 2 and str(part) in p.stderr and "Traceback" not in p.stderr


def test_cli_damaged_checkpoint_exit_2_without_traceback(tmp_path):
    _, out, part = _interrupted(tmp_path, "soft")
    with h5py.File(part, "a") as f:
        f["checkpoint"].attrs.__delitem__("measured_cycles")
        _redigest(f)
    p = cli("run", "-o", out, "--resume", "--no-progress")
    assert p.returncode == 2, p.stderr
    assert "attribute 'measured_cycles' of /checkpoint is missing" in p.stderr
    assert "Traceback" not in p.stderr


def test_sweep_point_with_a_damaged_checkpoint_starts_afresh(tmp_path):
    from sawflow.sweeps import _paths, point_digest, run_point

    scene = SCENES["soft"]()
    points = tmp_path / "points"
    points.mkdir()
    p = _paths(str(points), point_digest(scene, "soft"))
    _, _, part = _interrupted(tmp_path, "soft", frames_every=0)
    os.replace(part, p["part"])
    with h5py.File(p["part"], "a") as f:
        _flip_bit(f, "checkpoint/x", 3, 20)
    status, values = run_point(scene.to_toml(), "soft", str(points), checkpoint_seconds=1e9)
    plain = sawflow.run(scene, progress=False)
    assert status == "ran" and values["flow"] == plain.flow
    assert sawflow.load(p["run"]).cycles["flow"].tolist() == plain.cycles["flow"].tolist()
    assert not os.path.exists(p["part"])


def test_damaged_run_file_is_refused(tmp_path):
    out = tmp_path / "r.h5"
    sawflow.run(small_scene(**{"measure.cycles": 4, "measure.blocks": 2}), output=out,
                progress=False)
    with h5py.File(out, "a") as f:
        _flip_bit(f, "cycles/flow", 0, 0)
    with pytest.raises(ValueError, match="damaged run file.*digest"):
        sawflow.load(out)


# ---- resume as documented ---------------------------------------------------------------

@pytest.mark.parametrize("engine", ["soft", "hard"])
def test_resume_alone_continues_with_the_checkpoints_scene(tmp_path, engine):
    scene, out, part = _interrupted(tmp_path, engine)
    assert scene != sawflow.Scene()
    p = cli("run", "-o", out, "--resume", "--no-progress")      # no scene, engine, options
    assert p.returncode == 0, p.stderr
    assert not part.exists()
    resumed = sawflow.load(out)
    reference = sawflow.run(scene, engine=engine, output=tmp_path / "ref.h5", progress=False,
                            checkpoint_every=2, frames_every=2)
    assert resumed.scene == scene and resumed.engine == engine
    for k in ("time", "flow"):
        np.testing.assert_array_equal(resumed.cycles[k], reference.cycles[k])
    np.testing.assert_array_equal(resumed.frames.positions, reference.frames.positions)
    assert resumed.checkpoint is not None     # checkpoint_every came from the checkpoint


def test_resume_with_another_scene_or_frame_spacing_is_refused(tmp_path):
    scene, out, part = _interrupted(tmp_path, "soft")
    scene_file = tmp_path / "s.toml"
    scene_file.write_text(scene.replace(**{"base.teeth": 11, "drive.frequency": 0.4}).to_toml())
    p = cli("run", scene_file, "-o", out, "--resume", "--no-progress")
    assert p.returncode == 2
    assert "base.teeth = 10 in the checkpoint, 11 in this run" in p.stderr
    assert "drive.frequency = 0.5 in the checkpoint, 0.4 in this run" in p.stderr
    p = cli("run", "-o", out, "--resume", "--no-progress", "--set", "grains.seed=3")
    assert p.returncode == 2 and "grains.seed = 1 in the checkpoint, 3 in this run" in p.stderr
    p = cli("run", "-o", out, "--resume", "--no-progress", "--frames-every", "3")
    assert p.returncode == 2
    assert "frames_every = 3 differs from the checkpoint's frames_every = 2" in p.stderr
    p = cli("run", "-o", out, "--resume", "--no-progress", "--engine", "hard")
    assert p.returncode == 2 and "soft engine, not hard" in p.stderr
    # The same --set as stored is no change: accepted.
    p = cli("run", "-o", out, "--resume", "--no-progress", "--set", "base.teeth=10")
    assert p.returncode == 0, p.stderr
    assert sawflow.load(out).scene == scene
