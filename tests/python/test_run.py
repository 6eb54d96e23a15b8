"""The run driver: summary statistics, determinism, checkpoints and resume."""

import os

import h5py
import numpy as np
import pytest

import sawflow
from sawflow import _core
from sawflow.io import DIGEST_ATTR, read_partial, write_result
from sawflow.result import ENERGY_KEYS, same_values
from conftest import small_scene


def datasets(path) -> dict:
    out = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda n, o: out.__setitem__(n, o[()]) if isinstance(o, h5py.Dataset) else None)
    return out


def test_short_run_is_finite(run_file, scene):
    _, r = run_file
    c = scene.measure.cycles
    assert np.isfinite(r.flow) and np.isfinite(r.flow_err) and r.flow_err > 0
    assert r.blocks_used == scene.measure.blocks
    assert r.engine == "soft" and r.scene == scene and r.wall_seconds > 0
    for k in ENERGY_KEYS:
        assert r.energy[k].shape == (c,) and np.all(np.isfinite(r.energy[k])), k
    assert r.cycles["time"].shape == r.cycles["flow"].shape == (c,)
    assert r.cycles["top_wall_hits"].dtype == np.int64
    assert np.all(np.diff(r.cycles["time"]) > 0)
    assert r.strata.velocity.shape == r.strata.count.shape == (c, len(r.strata.z))
    assert np.all(np.isfinite(r.strata.velocity))
    assert len(r.profile.z) > 1
    for a in (r.profile.velocity, r.profile.error, r.profile.count):
        assert a.shape == r.profile.z.shape and np.all(np.isfinite(a))
    assert np.all(r.profile.error > 0)
    assert r.positions.shape == (90 * 2, 2) and r.diameters.shape == (90 * 2,)
    assert r.base_offset == pytest.approx(-1.0)   # cycles end at lowest points
    assert r.time == pytest.approx(r.cycles["time"][-1])


def test_energy_ledger_closes(run_file):
    _, r = run_file
    res = r.closure_residual()
    work = np.abs(r.energy["work_base"]).max()
    assert np.all(np.abs(res) < 0.02 * work)   # O(dt^2) closure at dt = 0.005


def test_floor_reflections_are_booked_as_the_walls_work(tmp_path):
    """A bed on the floor of a box without a base: the soft engine's reflections there are
    booked as work_walls (tests/cpp/test_soft_engine_physics.cpp derives it), the run file keeps
    them, the closure counts them, and a file from before them loads without them."""
    scene = sawflow.Scene().replace(**{"base.kind": "none", "box.width": 20.0, "grains.columns": 20,
                                       "grains.layers": 2, "measure.cycles": 4, "measure.blocks": 2})
    out = tmp_path / "floor.h5"
    r = sawflow.run(scene, output=out, progress=False)
    walls, diss = r.energy["work_walls"], r.energy["dissipated"]
    assert np.all(walls != 0.0) and abs(walls.sum()) > 0.1 * diss.sum()   # 0.29 of D at dt = 0.005
    assert np.abs(r.closure_residual()).sum() < 2e-3 * diss.sum()
    unbooked = r.closure_residual() + walls   # the residual were the walls' work left out
    assert np.abs(unbooked.sum()) > 0.1 * diss.sum()
    loaded = sawflow.load(out)
    np.testing.assert_array_equal(loaded.energy["work_walls"], walls)
    hard = sawflow.run(scene, engine="hard", progress=False)
    assert np.all(hard.energy["work_walls"] == 0.0)   # its reflections are exact
    old = tmp_path / "old.h5"   # as test_models' files from before the channels
    write_result(r, old)
    with h5py.File(old, "a") as f:
        del f["cycles/energy/work_walls"]
        del f.attrs[DIGEST_ATTR]
    before = sawflow.load(old)
    assert "work_walls" not in before.energy
    np.testing.assert_allclose(before.closure_residual(), unbooked, rtol=0, atol=1e-12 * diss.sum())


def test_flow_summary_is_block_statistics(run_file, scene):
    _, r = run_file
    n = len(r.positions)
    flow, err, used = _core.block_statistics(r.cycles["flow"] * n, np.full(20, float(n)), 4)
    assert (r.flow, r.flow_err) == (flow, err)
    blocks = np.split(r.cycles["flow"], 4)
    assert r.flow == pytest.approx(np.mean([b.mean() for b in blocks]), rel=1e-12)


def test_strata_layout(run_file, scene):
    _, r = run_file
    st = r.strata
    np.testing.assert_array_equal(st.z, (np.arange(len(st.z)) + 0.5) * scene.measure.stratum)
    assert st.count[:, -1].sum() > 0                      # trimmed above the highest populated
    assert np.all(st.velocity[st.count == 0] == 0.0)       # empty strata stored as 0, never NaN
    assert np.all(st.count.sum(axis=1) == len(r.positions))


def test_profile_rule(run_file, scene):
    _, r = run_file
    k = len(r.profile.z)
    blocks = np.array_split(r.strata.count, scene.measure.blocks)   # [b C/B, (b+1) C/B)
    populated = np.array([b.sum(axis=0) > 0 for b in blocks]).all(axis=0)
    assert populated[k - 1]                                    # stratum k-1 in every block
    assert k - 1 == np.flatnonzero(populated)[-1]
    np.testing.assert_array_equal(r.profile.z, r.strata.z[:k])
    np.testing.assert_allclose(r.profile.count, r.strata.count[:, :k].mean(axis=0))


def test_density_weighted_mean_per_cycle(run_file):
    """Overall flow = density-weighted mean of the stratum velocities, cycle by cycle."""
    _, r = run_file
    n = len(r.positions)
    weighted = (r.strata.velocity * r.strata.count).sum(axis=1) / n
    np.testing.assert_allclose(weighted, r.cycles["flow"], rtol=1e-12, atol=1e-14)


def test_density_weighted_mean_of_profile():
    """Block by block the profile's count-weighted mean is the block's overall flow to rounding
    (the profile is a mean of per-block ratios, so the identity holds for each block, not for
    the means): checked on the per-cycle strata pooled over each block."""
    r = sawflow.run(small_scene(), progress=False)
    n = len(r.positions)
    blocks = r.scene.measure.blocks
    per = len(r.cycles["flow"]) // blocks
    for b in range(blocks):
        sl = slice(b * per, (b + 1) * per)
        count = r.strata.count[sl].sum(axis=0)
        disp = (r.strata.velocity[sl] * r.strata.count[sl]).sum(axis=0)
        velocity = np.divide(disp, count, out=np.zeros_like(disp), where=count > 0)
        assert (count * velocity).sum() / (n * per) == pytest.approx(
            r.cycles["flow"][sl].mean(), rel=1e-12, abs=1e-15)


def test_one_block_is_refused():
    """One block would print an error bar of 0: refused, naming the key, value and range."""
    with pytest.raises(ValueError, match=r"measure.blocks = 1 is out of range: must be an integer >= 2"):
        sawflow.run(small_scene(**{"measure.blocks": 1}), progress=False)


def test_same_scene_same_bits(scene):
    a = sawflow.run(scene, progress=False)
    b = sawflow.run(scene, progress=False)
    a.wall_seconds = b.wall_seconds
    assert a == b
    np.testing.assert_array_equal(a.positions, b.positions)


def test_equilibration_is_discarded():
    r = sawflow.run(small_scene(**{"measure.equilibration": 3, "measure.cycles": 4,
                                   "measure.blocks": 2}), progress=False)
    assert len(r.cycles["flow"]) == 4
    period = 1.0 / 0.5
    assert r.cycles["time"][0] == pytest.approx((0.75 + 4) * period)


def test_callback_and_progress_bar(capsys):
    seen = []
    sawflow.run(small_scene(**{"measure.cycles": 4, "measure.blocks": 2}), progress=True,
                callback=lambda i, rec: seen.append((i, rec.cycle)))
    assert seen == [(0, 0), (1, 1), (2, 2), (3, 3)]
    assert "4/4" in capsys.readouterr().err


def test_frames(run_file):
    _, r = run_file
    assert r.frames.positions.shape == (2, 90 * 2, 2)   # after cycles 10 and 20 (= final)
    np.testing.assert_allclose(r.frames.time, r.cycles["time"][[9, 19]])
    r2 = sawflow.run(small_scene(**{"measure.cycles": 5, "measure.blocks": 5}), progress=False,
                     frames_every=2)
    assert len(r2.frames.time) == 3                      # cycles 2, 4 and the final state


def test_interrupted_and_resumed_equals_uninterrupted(tmp_path, run_file, scene):
    """Stop after cycle 13 (checkpoints at 5 and 10), resume: every dataset bit-identical."""
    uninterrupted, _ = run_file
    out = tmp_path / "run.h5"

    class Stop(Exception):
        pass

    def stop(i, rec):
        if i == 12:
            raise Stop

    with pytest.raises(Stop):
        sawflow.run(scene, output=out, progress=False, checkpoint_every=5, frames_every=10,
                    callback=stop)
    assert not out.exists()
    part = tmp_path / "run.h5.part"
    with h5py.File(part, "r") as f:
        assert f["checkpoint"].attrs["measured_cycles"] == 10
        assert f["cycles/flow"].shape == (10,)
    r = sawflow.run(scene, output=out, progress=False, checkpoint_every=5, frames_every=10,
                    resume=True)
    assert not part.exists()
    a, b = datasets(uninterrupted), datasets(out)
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].dtype == b[k].dtype and np.array_equal(a[k], b[k]), k
    assert sorted(os.listdir(tmp_path)) == ["run.h5"]
    assert r.flow == run_file[1].flow


def test_checkpointing_does_not_change_the_run(run_file, scene):
    _, checkpointed = run_file
    plain = sawflow.run(scene, progress=False, frames_every=10)
    np.testing.assert_array_equal(plain.cycles["flow"], checkpointed.cycles["flow"])
    np.testing.assert_array_equal(plain.positions, checkpointed.positions)


def test_resume_checks(tmp_path, scene):
    out = tmp_path / "r.h5"
    with pytest.raises(ValueError, match="no checkpoint"):
        sawflow.run(scene, output=out, progress=False, resume=True)
    with pytest.raises(ValueError, match="output"):
        sawflow.run(scene, progress=False, checkpoint_every=5)

    def stop(i, rec):
        if i == 6:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        sawflow.run(scene, output=out, progress=False, checkpoint_every=5, callback=stop)
    with pytest.raises(ValueError, match="another scene; base.teeth = 10 in the checkpoint, "
                                         "11 in this run"):
        sawflow.run(scene.replace(**{"base.teeth": 11}), output=out, progress=False,
                    checkpoint_every=5, resume=True)
    with pytest.raises(ValueError, match="checkpoint of an unfinished run"):
        sawflow.load(str(out) + ".part")


def test_engine_failure_propagates_and_writes_nothing(tmp_path, monkeypatch, scene):
    calls = []
    original = sawflow.engine.SoftEngine.advance_cycles

    def failing(self, n):
        calls.append(n)
        if len(calls) > 7:
            raise RuntimeError("soft engine stopped in cycle 7: blow-up")
        return original(self, n)

    monkeypatch.setattr(sawflow.engine.SoftEngine, "advance_cycles", failing)
    out = tmp_path / "r.h5"
    with pytest.raises(RuntimeError, match="blow-up"):
        sawflow.run(scene, output=out, progress=False, checkpoint_every=5)
    assert not out.exists()
    assert sorted(os.listdir(tmp_path)) == ["r.h5.part"]   # the last good checkpoint stays


def test_real_blow_up_is_reported():
    """A scene whose impacts the contact cannot hold is refused before it runs (ValueError);
    a state that blows up anyway (two grains thrown at each other at 80, twice the fastest
    impact the WCA contact holds) stops the engine with its message (RuntimeError)."""
    with pytest.raises(ValueError, match="grains.initial_speed = 10000 is out of range"):
        sawflow.run(small_scene(**{"grains.initial_speed": 1e4}), progress=False)
    eng = sawflow.SoftEngine(small_scene())
    pos = eng.positions.copy()
    pos[1] = pos[0] + [1.2 * eng.diameters[0], 0.0]
    vel = np.zeros_like(pos)
    vel[0, 0], vel[1, 0] = 40.0, -40.0
    eng.set_state(positions=pos, velocities=vel)
    with pytest.raises(RuntimeError, match="soft engine stopped"):
        eng.advance_cycles(1)


def test_bad_arguments():
    with pytest.raises(ValueError, match="engine"):
        sawflow.run(small_scene(), engine="nope", progress=False)
    with pytest.raises(ValueError, match="frames_every"):
        sawflow.run(small_scene(), frames_every=-1, progress=False)
    with pytest.raises(ValueError, match="does not exist"):
        sawflow.run(small_scene(), output="/nonexistent-dir/r.h5", progress=False)


def test_run_from_toml_path(tmp_path, scene):
    p = tmp_path / "s.toml"
    p.write_text(scene.replace(**{"measure.cycles": 4, "measure.blocks": 2}).to_toml())
    r = sawflow.run(p, progress=False)
    assert len(r.cycles["flow"]) == 4


def test_time_based_checkpoints_leave_the_result_unchanged(tmp_path):
    scene = small_scene(**{"measure.cycles": 6, "measure.blocks": 3})
    plain = sawflow.run(scene, progress=False)
    seen = []
    part = tmp_path / "run.h5.part"
    # checkpoint_seconds = 0: a checkpoint after every cycle but the last
    r = sawflow.run(scene, output=tmp_path / "run.h5", progress=False, checkpoint_seconds=0,
                    callback=lambda i, rec: seen.append(read_partial(part)["measured_cycles"]))
    assert seen == [1, 2, 3, 4, 5, 5] and not part.exists()
    for name in ("flow", "flow_err", "profile", "energy", "cycles", "strata", "statistics"):
        assert same_values(getattr(r, name), getattr(plain, name)), name
    assert r.checkpoint is not None and plain.checkpoint is None
    for bad in (-1.0, float("nan"), "60", True):
        with pytest.raises(ValueError, match="checkpoint_seconds"):
            sawflow.run(scene, output=tmp_path / "x.h5", progress=False, checkpoint_seconds=bad)
    with pytest.raises(ValueError, match="need an output path"):
        sawflow.run(scene, progress=False, checkpoint_seconds=60)


def test_final_checkpoint_stored_on_request_only(tmp_path):
    scene = small_scene(**{"measure.cycles": 4, "measure.blocks": 2})
    plain = sawflow.run(scene, progress=False)
    bare = sawflow.run(scene, output=tmp_path / "bare.h5", progress=False, checkpoint_seconds=0,
                       final_checkpoint=False)
    assert bare.checkpoint is None and sawflow.load(tmp_path / "bare.h5").checkpoint is None
    assert same_values(bare.cycles, plain.cycles) and bare.flow == plain.flow
    kept = sawflow.run(scene, output=tmp_path / "kept.h5", progress=False, final_checkpoint=True)
    assert kept.checkpoint is not None
    assert sawflow.load(tmp_path / "kept.h5").checkpoint["cycle"] == kept.checkpoint["cycle"]
