"""The soft engine's step limits and the state checks both engines make (issue 9).

- dt just below SoftEngine.max_stable_dt runs the paper scene with no blow-up and an energy
  ledger closed to 2 % of the base's work; just above, it is refused naming soft.dt, its value and
  the allowed range (core/soft_step_limit.hpp has the derivation and calibration).
- a tiny dt (more than 10^6 steps per cycle) is refused the same way.
- set_state refuses grains outside the box (under the base, above the lid, under the floor) and
  non-finite values, in both engines, naming the grain.
"""

import re

import numpy as np
import pytest

import sawflow
from sawflow import HardEngine, SoftEngine
from conftest import small_scene

PAPER = sawflow.Scene()


def ledger_closure(eng, cycles):
    """(E_end - E_start - (W - D)) / W over `cycles` cycles from the engine's present state."""
    a = eng.energy()
    eng.advance_cycles(cycles)
    b = eng.energy()
    work = b["work_base"] - a["work_base"]
    walls = b["work_walls"] - a["work_walls"]   # the lid's, if a grain reaches it
    residual = (b["total"] - a["total"]) - (work + walls - (b["dissipated"] - a["dissipated"]))
    return residual / work


def test_dt_just_below_the_limit_runs_the_paper_scene_with_a_closed_ledger():
    limit = SoftEngine.max_stable_dt(PAPER)
    assert 0.005 < limit < 0.012   # the paper's step accepted; 0.013 blew up in 3 cycles
    eng = SoftEngine(PAPER.replace(**{"soft.dt": 0.999 * limit}))
    closure = ledger_closure(eng, 40)
    assert np.isfinite(closure) and abs(closure) < 0.02
    assert np.isfinite(eng.positions).all() and np.isfinite(eng.velocities).all()


def test_dt_above_the_limit_is_refused_naming_soft_dt_its_value_and_range():
    limit = SoftEngine.max_stable_dt(PAPER)
    dt = 1.01 * limit
    with pytest.raises(ValueError) as err:
        SoftEngine(PAPER.replace(**{"soft.dt": dt}))
    msg = str(err.value)
    m = re.match(r"soft\.dt = (\S+) is out of range: must be in \(0, (\S+)\]", msg)
    assert m, msg
    assert float(m.group(1)) == pytest.approx(dt, rel=1e-5)
    assert float(m.group(2)) == limit
    # The limit itself is accepted.
    SoftEngine(PAPER.replace(**{"soft.dt": limit}))


def test_a_thicker_layer_has_a_smaller_limit_that_still_runs():
    scene = PAPER.replace(**{"grains.layers": 12})
    limit = SoftEngine.max_stable_dt(scene)
    assert 0.005 < limit < SoftEngine.max_stable_dt(PAPER)
    assert abs(ledger_closure(SoftEngine(scene.replace(**{"soft.dt": limit})), 20)) < 0.02


def test_tiny_dt_is_refused_with_the_steps_per_cycle_bound():
    with pytest.raises(ValueError, match=r"soft\.dt = 1e-09 is out of range: must be >= 2e-06 "
                                         r"\(at most 1000000 steps per drive period"):
        sawflow.run(PAPER.replace(**{"soft.dt": 1e-9}), progress=False)
    SoftEngine(PAPER.replace(**{"soft.dt": 2e-6}))   # exactly 10^6 steps: accepted


@pytest.mark.parametrize("engine", [SoftEngine, HardEngine])
@pytest.mark.parametrize("where, y_of", [
    ("below the base", lambda s, e: -s.drive.amplitude - 1.0),
    ("above the top wall", lambda s, e: s.box.height - 0.1),
])
def test_set_state_refuses_grains_outside_the_box(engine, where, y_of):
    scene = small_scene()
    eng = engine(scene)
    pos = eng.positions.copy()
    before = pos.copy()
    pos[3, 1] = y_of(scene, eng)
    with pytest.raises(ValueError, match=rf"set_state: grain 3 at \(x, y\) = \(\S+, \S+\) is {where}"
                                         r".*its y must be in \[\S+, \S+\]"):
        eng.set_state(positions=pos)
    np.testing.assert_array_equal(eng.positions, before)   # a refused state changes nothing


@pytest.mark.parametrize("engine", [SoftEngine, HardEngine])
def test_set_state_refuses_grains_under_the_floor_of_a_box_without_base(engine):
    scene = small_scene(**{"base.kind": "none"})
    eng = engine(scene)
    pos = eng.positions.copy()
    pos[0, 1] = 0.1
    with pytest.raises(ValueError, match=r"grain 0 .* is below the floor"):
        eng.set_state(positions=pos)


@pytest.mark.parametrize("engine", [SoftEngine, HardEngine])
@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("array", ["positions", "velocities", "omegas"])
def test_set_state_refuses_non_finite_values(engine, value, array):
    eng = engine(small_scene())
    a = getattr(eng, array).copy()
    a.flat[5] = value
    with pytest.raises(ValueError, match=r"is not finite"):
        eng.set_state(**{array: a})
