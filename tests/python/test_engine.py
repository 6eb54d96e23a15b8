"""The low-level engine API (shared/DESIGN.md "Interfaces": SoftEngine / HardEngine).

The API both engines share is tested by one body per behaviour, run on each engine (the Python
side of the C++ conformance suite): the soft engine on a small scene (180 grains), the hard
engine on a tiny one (20 grains, conftest.TINY_HARD). What only one engine has is tested below
the shared bodies (soft) and in test_hard.py (hard).
"""

import numpy as np
import pytest

import sawflow
from conftest import small_scene, tiny_hard_scene

# Each engine with the scene its tests run on.
ENGINES = {"soft": (sawflow.SoftEngine, small_scene), "hard": (sawflow.HardEngine, tiny_hard_scene)}
both_engines = pytest.mark.parametrize("engine", list(ENGINES), indirect=True)


def make(name: str, **changes):
    cls, scene = ENGINES[name]
    return cls(scene(**changes))


@pytest.fixture
def engine(request):
    """A fresh engine: the parametrised one ("soft" | "hard"), else the soft engine."""
    return make(getattr(request, "param", "soft"))


def fresh(engine):
    """Another engine of the same kind on the same scene."""
    return type(engine)(engine.scene)


# ---- the API both engines share -------------------------------------------------------------

@both_engines
def test_state_arrays(engine):
    n = engine.size
    assert n == engine.scene.grains.columns * engine.scene.grains.layers == len(engine)
    assert engine.positions.shape == (n, 2) and engine.positions.dtype == np.float64
    assert engine.velocities.shape == (n, 2) and engine.velocities.dtype == np.float64
    for name in ("omegas", "diameters", "masses", "x_unwrapped"):
        a = getattr(engine, name)
        assert a.shape == (n,) and a.dtype == np.float64, name
    d = engine.diameters
    assert np.all((d >= 0.9) & (d <= 1.0))
    np.testing.assert_allclose(engine.masses, d ** 2)   # 2-D mass, unit diameter = unit mass
    assert engine.time == pytest.approx(0.75 * engine.period)   # first lowest point
    assert engine.cycle == 0
    assert engine.base_offset == pytest.approx(-1.0)
    assert engine.top_wall_hits == 0
    assert f"{type(engine).__name__} N={n}" in repr(engine)


@both_engines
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


@both_engines
def test_advance_to(engine):
    t = engine.time + 1.5 * engine.period
    recs = engine.advance_to(t)
    assert len(recs) == 1 and engine.cycle == 1
    if isinstance(engine, sawflow.HardEngine):
        assert engine.time == t   # no time step: it stops at t itself
    else:
        assert t - engine.dt < engine.time <= t + 1e-12   # the last step at or before t


@both_engines
def test_energy_dict(engine):
    engine.advance_cycles(1)
    e = engine.energy()
    for k in ("kinetic_translational", "kinetic_rotational", "potential_gravity",
              "potential_elastic", "work_base", "work_walls", "dissipated", "kinetic", "potential",
              "total"):
        assert np.isfinite(e[k]), k
    assert e["kinetic"] == e["kinetic_translational"] + e["kinetic_rotational"]
    assert e["total"] == pytest.approx(e["kinetic"] + e["potential"])


@both_engines
def test_set_state_subset(engine):
    pos = engine.positions
    pos[:, 1] += 0.5
    vel = np.zeros_like(pos)
    engine.set_state(positions=pos, velocities=vel)
    np.testing.assert_array_equal(engine.positions, pos)
    np.testing.assert_array_equal(engine.velocities, vel)
    engine.set_state(omegas=np.full(engine.size, 0.5))
    np.testing.assert_array_equal(engine.omegas, 0.5)
    np.testing.assert_array_equal(engine.positions, pos)   # the rest is kept
    engine.advance_cycles(1)


@both_engines
def test_set_state_changes_n(engine):
    n = 4   # fewer grains, by new diameters
    pos = np.column_stack([np.linspace(1.0, engine.scene.box.width - 2.0, n), np.full(n, 6.0)])
    engine.set_state(positions=pos, velocities=np.zeros((n, 2)), omegas=np.zeros(n),
                     diameters=np.full(n, 0.95))
    assert engine.size == n and engine.positions.shape == (n, 2)
    np.testing.assert_allclose(engine.masses, 0.95 ** 2)
    engine.advance_cycles(1)


@both_engines
def test_set_state_rejects_bad_shapes(engine):
    with pytest.raises(ValueError):
        engine.set_state(positions=np.zeros((engine.size, 3)))
    with pytest.raises(ValueError):
        engine.set_state(velocities=np.zeros((engine.size, 3)))
    with pytest.raises(ValueError):
        engine.set_state(omegas=np.zeros(engine.size + 1))


@both_engines
def test_checkpoint_restore_bit_for_bit(engine):
    engine.advance_cycles(2)
    ck = engine.checkpoint()
    assert ck["rng_state"].dtype == np.uint8 and ck["cycle"] == 2
    later = [r.flow for r in engine.advance_cycles(2)]
    again = fresh(engine)
    again.restore(ck)
    assert [r.flow for r in again.advance_cycles(2)] == later
    for name in ("positions", "velocities", "omegas", "x_unwrapped"):
        np.testing.assert_array_equal(getattr(again, name), getattr(engine, name), name)
    # the checkpoint carries the engine's counters and ledger, so they continue too
    assert again.statistics == engine.statistics and again.energy() == engine.energy()


@both_engines
def test_same_scene_same_bits(engine):
    other = fresh(engine)
    engine.advance_cycles(2)
    other.advance_cycles(2)
    for name in ("positions", "velocities", "omegas"):
        np.testing.assert_array_equal(getattr(engine, name), getattr(other, name), name)
    assert engine.statistics == other.statistics


@pytest.mark.parametrize("name", list(ENGINES))
def test_invalid_scene_rejected_by_engine(name):
    with pytest.raises(ValueError, match="base.teeth"):
        make(name, **{"base.teeth": 0})
    with pytest.raises(TypeError, match="sawflow.Scene"):
        ENGINES[name][0]({"grains": {"layers": 2}})


# ---- the soft engine's own ------------------------------------------------------------------

def test_soft_checkpoint_without_rebuild_count_resumes():
    # an older checkpoint without the neighbour-list build count still resumes the same
    # trajectory; the count restarts
    a = sawflow.SoftEngine(small_scene())
    a.advance_cycles(2)
    ck = a.checkpoint()
    later = [r.flow for r in a.advance_cycles(2)]
    del ck["neighbour_rebuilds"]
    c = sawflow.SoftEngine(small_scene())
    c.restore(ck)
    assert [r.flow for r in c.advance_cycles(2)] == later
    np.testing.assert_array_equal(a.positions, c.positions)
    assert c.statistics["neighbour_rebuilds"] < a.statistics["neighbour_rebuilds"]


def test_soft_statistics(engine):
    assert engine.statistics == {"steps": 0, "neighbour_rebuilds": engine.neighbour_rebuilds,
                                 "top_wall_hits": 0}
    engine.advance_cycles(1)
    stats = engine.statistics
    assert stats["steps"] == engine.step == round(engine.period / engine.dt)
    assert stats["neighbour_rebuilds"] == engine.neighbour_rebuilds >= 1
    assert stats["top_wall_hits"] == engine.top_wall_hits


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
