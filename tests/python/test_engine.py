"""The low-level engine API (shared/DESIGN.md "Interfaces": SoftEngine / HardEngine)."""

import numpy as np
import pytest

import sawflow
from conftest import small_scene


@pytest.fixture
def engine():
    return sawflow.SoftEngine(small_scene())


def test_state_arrays(engine):
    n = engine.size
    assert n == 90 * 2 == len(engine)
    assert engine.positions.shape == (n, 2) and engine.positions.dtype == np.float64
    assert engine.velocities.shape == (n, 2)
    for name in ("omegas", "diameters", "masses", "x_unwrapped"):
        a = getattr(engine, name)
        assert a.shape == (n,) and a.dtype == np.float64, name
    d = engine.diameters
    assert np.all((d >= 0.9) & (d <= 1.0))
    np.testing.assert_allclose(engine.masses, d ** 2)   # 2-D mass, unit diameter = unit mass
    assert engine.time == pytest.approx(0.75 * engine.period)   # first lowest point
    assert engine.base_offset == pytest.approx(-1.0)


def test_advance_cycles_returns_records(engine):
    recs = engine.advance_cycles(3)
    assert [r.cycle for r in recs] == [0, 1, 2]
    assert engine.cycle == 3
    assert recs[-1].time_end == pytest.approx(engine.time)
    assert engine.time == pytest.approx((0.75 + 3) * engine.period)
    r = recs[0]
    assert isinstance(r.stratum_displacement, np.ndarray)
    assert r.stratum_count.dtype == np.int64 and r.stratum_count.sum() == engine.size
    # flow is the count-weighted mean of the strata (every grain belongs to one stratum)
    assert r.flow == pytest.approx(r.stratum_displacement.sum() / (engine.size * engine.period),
                                   rel=1e-12, abs=1e-15)
    assert np.isfinite(r.energy.total())


def test_advance_to(engine):
    t = engine.time + 1.5 * engine.period
    recs = engine.advance_to(t)
    assert len(recs) == 1
    assert t - engine.dt < engine.time <= t + 1e-12


def test_energy_dict(engine):
    engine.advance_cycles(1)
    e = engine.energy()
    for k in ("kinetic_translational", "kinetic_rotational", "potential_gravity",
              "potential_elastic", "work_base", "dissipated", "kinetic", "potential", "total"):
        assert np.isfinite(e[k]), k
    assert e["kinetic"] == e["kinetic_translational"] + e["kinetic_rotational"]
    assert e["total"] == pytest.approx(e["kinetic"] + e["potential"])


def test_set_state_subset(engine):
    pos = engine.positions
    pos[:, 1] += 0.25
    vel = np.zeros_like(pos)
    engine.set_state(positions=pos, velocities=vel)
    np.testing.assert_array_equal(engine.positions[:, 1], pos[:, 1])
    np.testing.assert_array_equal(engine.velocities, vel)
    engine.set_state(omegas=np.full(engine.size, 0.5))
    np.testing.assert_array_equal(engine.omegas, 0.5)
    engine.advance_cycles(1)


def test_set_state_changes_n(engine):
    n = 10
    pos = np.column_stack([np.linspace(1.0, 80.0, n), np.full(n, 10.0)])
    engine.set_state(positions=pos, velocities=np.zeros((n, 2)), omegas=np.zeros(n),
                     diameters=np.full(n, 0.95))
    assert engine.size == n and engine.positions.shape == (n, 2)
    np.testing.assert_allclose(engine.masses, 0.95 ** 2)
    engine.advance_cycles(1)


def test_set_state_rejects_bad_shapes(engine):
    with pytest.raises(ValueError):
        engine.set_state(positions=np.zeros((engine.size, 3)))
    with pytest.raises(ValueError):
        engine.set_state(omegas=np.zeros(engine.size + 1))


def test_checkpoint_restore_bit_for_bit():
    a = sawflow.SoftEngine(small_scene())
    a.advance_cycles(2)
    ck = a.checkpoint()
    assert ck["rng_state"].dtype == np.uint8
    later = [r.flow for r in a.advance_cycles(2)]
    b = sawflow.SoftEngine(small_scene())
    b.restore(ck)
    assert [r.flow for r in b.advance_cycles(2)] == later
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.velocities, b.velocities)
    # the checkpoint carries the neighbour-list build count, so the statistics continue too
    assert b.statistics == a.statistics
    # an older checkpoint without the count still resumes the same trajectory; the count restarts
    del ck["neighbour_rebuilds"]
    c = sawflow.SoftEngine(small_scene())
    c.restore(ck)
    assert [r.flow for r in c.advance_cycles(2)] == later
    np.testing.assert_array_equal(a.positions, c.positions)
    assert c.statistics["neighbour_rebuilds"] < a.statistics["neighbour_rebuilds"]


def test_same_scene_same_bits():
    a, b = sawflow.SoftEngine(small_scene()), sawflow.SoftEngine(small_scene())
    a.advance_cycles(2)
    b.advance_cycles(2)
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.omegas, b.omegas)


def test_statistics(engine):
    assert engine.statistics == {"steps": 0, "neighbour_rebuilds": engine.neighbour_rebuilds,
                                 "top_wall_hits": 0}
    engine.advance_cycles(1)
    stats = engine.statistics
    assert stats["steps"] == engine.step == round(engine.period / engine.dt)
    assert stats["neighbour_rebuilds"] == engine.neighbour_rebuilds >= 1
    assert stats["top_wall_hits"] == engine.top_wall_hits


def test_invalid_scene_rejected_by_engine():
    with pytest.raises(ValueError, match="base.teeth"):
        sawflow.SoftEngine(small_scene(**{"base.teeth": 0}))


def test_core_bindings():
    from sawflow import _core
    mean, err, used = _core.block_statistics(np.arange(8.0), np.ones(8), 4)
    assert (mean, used) == (3.5, 4) and err > 0
    g = _core.build_base_geometry(sawflow.Scene().to_core().base, 90.0)
    assert g.disk_diameter == 0.33 and g.max_height == pytest.approx(2.0)
    assert g.disk_x.shape == g.disk_y.shape and len(g.disk_x) > 500
    assert g.vertex_x[0] == 0.0 and g.vertex_x[-1] == 90.0
    with pytest.raises(ValueError):
        _core.block_statistics(np.ones(3), np.ones(4), 2)
