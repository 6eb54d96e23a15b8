"""Extreme scenes through both engines (issue 9, "Stability at the extremes").

Each case either runs — with no NaN or inf in the engine's state, the records, the result or
the run file, a closed energy ledger and (hard engine) no overlap — or stops at once with a
message that names the parameter, its value and the allowed range. Quick cases run in the
default suite, the others under ``-m slow``. Cases that could run for very long (the hard
engine on a bed at rest, which all but hung before hard-rest's resting-bed fix, merged here, and
thick hard layers) run in a child process under a wall-clock guard, so they cannot hang the
suite.

``python tests/python/test_extremes.py [--slow]`` prints the table of outcomes (case, engine,
outcome, closure) as Markdown.
"""

import os
import re
import subprocess
import sys
import tempfile
import time

import h5py
import numpy as np
import pytest

import sawflow
from sawflow import HardEngine, SoftEngine

# A narrow small layer: 20 grains wide, 2 deep, 4 teeth, 4 cycles in 2 blocks.
SMALL = {"box.width": 20.0, "grains.columns": 20, "grains.layers": 2, "base.teeth": 4,
         "measure.cycles": 4, "measure.blocks": 2}
# The paper's width (90 grains) for the tooth counts.
WIDE = {"grains.layers": 2, "measure.cycles": 3, "measure.blocks": 3}

SOFT_CLOSURE = 0.02     # the soft ledger's closure, |sum of residuals| / the energy turned over
HARD_CLOSURE = 1e-9     # the hard engine's ledger closes to rounding
GUARD_SECONDS = 60      # the wall-clock guard of the guarded cases
# No overlap beyond rounding: a grain resting on the moving base (hard-rest's carried grains) sits
# at contact distance to ~1e-13; set_state refuses 1e-9 diameters.
OVERLAP = 1e-9


# The stop of a driven scene that dissipates nothing, naming the parameters and the remedy.
UNDAMPED = (r"Nothing in the scene dissipates energy \(contact\.gamma_n = 0, and no friction force: "
            r"contact\.gamma_s = \S+, contact\.mu = \S+\): every collision is elastic \(e_n = 1\).*heats the layer "
            r"without bound.*a driven scene needs contact\.gamma_n > 0, or contact\.gamma_s > 0 with contact\.mu > 0")


def _limit(changes):
    return SoftEngine.max_stable_dt(sawflow.Scene().replace(**changes))


# (case, engine, scene changes, expected: "run" or a regex the refusal must match, speed,
#  set_state: None | "speed1000" | "nan" | "inf", guarded)
def _cases():
    paper_limit = _limit({})
    f2 = {**SMALL, "drive.frequency": 2.0}
    h32 = {**SMALL, "grains.layers": 32, "box.height": 80.0}
    d05 = {**SMALL, "grains.diameter_min": 0.5}
    return [
        # the soft step: at, just below and just above the limit; tiny
        ("dt at the limit", "soft", {**SMALL, "soft.dt": paper_limit}, "run", "quick", None, False),
        ("dt just below the limit", "soft", {**SMALL, "soft.dt": 0.99 * paper_limit}, "run", "quick", None, False),
        ("dt just above the limit", "soft", {**SMALL, "soft.dt": 1.01 * paper_limit},
         r"soft\.dt = \S+ is out of range: must be in \(0, \S+\]", "quick", None, False),
        ("dt = 1e-9", "soft", {**SMALL, "soft.dt": 1e-9},
         r"soft\.dt = 1e-09 is out of range: must be >= 2e-06", "quick", None, False),
        ("dt = 1e-9 (unused by the hard engine)", "hard", {**SMALL, "soft.dt": 1e-9}, "run", "quick", None, False),
        # no dissipation
        # nothing dissipates under a drive (no normal damping, no friction force): every collision
        # is elastic, the energy grows without bound; the run warns before its first step and
        # stops with the reason when a contact gives way (cycle 5 here).  Friction alone bounds
        # it (test_no_normal_damping_with_friction_stays_bounded).
        ("gamma_n = gamma_s = 0", "soft", {**SMALL, "contact.gamma_n": 0.0, "contact.gamma_s": 0.0,
                                           "measure.cycles": 20}, UNDAMPED, "quick", None, False),
        ("gamma_n = 0, mu = 0 (no friction force)", "soft",
         {**SMALL, "contact.gamma_n": 0.0, "contact.mu": 0.0, "measure.cycles": 20}, UNDAMPED, "quick", None, False),
        ("gamma_n = 0 with friction (gamma_s = 5, mu = 0.5)", "soft", {**SMALL, "contact.gamma_n": 0.0}, "run",
         "quick", None, False),
        ("restitution 1 (no dissipation)", "hard", {**SMALL, "hard.restitution": 1.0}, "run", "quick", None, False),
        # friction
        ("mu = 0", "soft", {**SMALL, "contact.mu": 0.0}, "run", "quick", None, False),
        ("mu = 0", "hard", {**SMALL, "hard.mu": 0.0}, "run", "quick", None, False),
        ("mu = 10", "soft", {**SMALL, "contact.mu": 10.0}, "run", "quick", None, False),
        ("mu = 10", "hard", {**SMALL, "hard.mu": 10.0}, "run", "quick", None, False),
        # drive
        ("f = 0.1 (Gamma < 1, a bed at rest)", "soft", {**SMALL, "drive.frequency": 0.1}, "run", "quick", None, False),
        ("f = 0.1 (Gamma < 1, a bed at rest)", "hard", {**SMALL, "drive.frequency": 0.1}, "run", "slow", None, True),
        ("f = 2 at dt = 0.005", "soft", f2, r"soft\.dt = 0\.005 is out of range: must be in \(0, \S+\]", "quick",
         None, False),
        ("f = 2 at its limit", "soft", {**f2, "soft.dt": _limit(f2)}, "run", "quick", None, False),
        ("f = 2 (Gamma = 16)", "hard", f2, "run", "quick", None, False),
        ("amplitude 0", "soft", {**SMALL, "drive.amplitude": 0.0}, "run", "quick", None, False),
        ("amplitude 0", "hard", {**SMALL, "drive.amplitude": 0.0}, "run", "slow", None, True),
        ("amplitude 5", "soft", {**SMALL, "drive.amplitude": 5.0},
         r"drive\.amplitude = 5 is out of range for the soft engine: must be < \S+", "quick", None, False),
        ("amplitude 5", "hard", {**SMALL, "drive.amplitude": 5.0, "box.height": 200.0}, "run", "quick", None, False),
        # thick layers
        ("h = 16", "soft", {**SMALL, "grains.layers": 16}, "run", "quick", None, False),
        ("h = 16", "hard", {**SMALL, "grains.layers": 16}, "run", "slow", None, True),
        ("h = 32 at dt = 0.005", "soft", h32, r"soft\.dt = 0\.005 is out of range: must be in \(0, \S+\]", "quick",
         None, False),
        ("h = 32 at its limit", "soft", {**h32, "soft.dt": _limit(h32)}, "run", "slow", None, False),
        ("h = 32", "hard", h32, "run", "slow", None, True),
        # teeth
        ("s = 1", "soft", {**WIDE, "base.teeth": 1}, "run", "quick", None, False),
        ("s = 1", "hard", {**WIDE, "base.teeth": 1}, "run", "quick", None, False),
        ("s = 90 (gaps narrower than a grain)", "soft", {**WIDE, "base.teeth": 90}, "run", "quick", None, False),
        ("s = 90 (gaps narrower than a grain)", "hard", {**WIDE, "base.teeth": 90}, "run", "quick", None, False),
        # grains
        ("diameter_min = 0.5 at dt = 0.005", "soft", d05, r"soft\.dt = 0\.005 is out of range: must be in \(0, \S+\]",
         "quick", None, False),
        ("diameter_min = 0.5 at its limit", "soft", {**d05, "soft.dt": _limit(d05)}, "run", "quick", None, False),
        ("diameter_min = 0.5", "hard", d05, "run", "quick", None, False),
        ("gravity 0", "soft", {**SMALL, "gravity": 0.0}, "run", "quick", None, False),
        ("gravity 0", "hard", {**SMALL, "gravity": 0.0}, "run", "quick", None, False),
        # a bed on the floor of a box without a base: it settles onto the (elastic) floor, where the
        # hard engine's grains rest (2e4 events per grain per cycle before, hard-floor).  The soft
        # engine's reflections at the floor are booked as the walls' work (an O(dt) closure of
        # 0.29 here before, docs/validation/extremes.md).
        ("flat floor (base.kind = none)", "soft", {**SMALL, "base.kind": "none"}, "run", "quick", None, False),
        ("flat floor (base.kind = none)", "hard", {**SMALL, "base.kind": "none"}, "run", "quick", None, True),
        # the hard engine's collision model
        ("restitution 0.05", "hard", {**SMALL, "hard.restitution": 0.05}, "run", "quick", None, False),
        ("tc = 0, velocity_threshold = 0", "hard", {**SMALL, "hard.tc": 0.0, "hard.velocity_threshold": 0.0},
         ("either", r"raise hard\.tc \(now 0\) or hard\.velocity_threshold \(now 0\)"), "quick", None, False),
        ("tc = 0, velocity_threshold = 0, restitution 0.05", "hard",
         {**SMALL, "hard.tc": 0.0, "hard.velocity_threshold": 0.0, "hard.restitution": 0.05},
         r"inelastic collapse.*raise hard\.tc \(now 0\) or hard\.velocity_threshold \(now 0\)", "quick", None,
         False),
        # states
        ("grains at speed 1000", "soft", SMALL,
         r"set_state: grain \d+ moves at speed 1000\S*: out of range for soft\.dt = 0\.005: must be < \S+", "quick",
         "speed1000", False),
        ("grains at speed 1000", "hard", SMALL, "run", "quick", "speed1000", False),
        ("NaN in set_state", "soft", SMALL, r"set_state: y\[1\] = nan is not finite", "quick",
         "nan", False),
        ("NaN in set_state", "hard", SMALL, r"set_state: y\[1\] = nan is not finite", "quick", "nan", False),
        ("inf in set_state", "soft", SMALL, r"set_state: y\[1\] = inf is not finite", "quick", "inf", False),
        ("inf in set_state", "hard", SMALL, r"set_state: y\[1\] = inf is not finite", "quick", "inf", False),
        # the smallest box: one grain on one tooth, the box just above the initial grid
        ("smallest box", "soft", _smallest_box(SOFT_MIN_WIDTH), "run", "quick", None, False),
        ("smallest box", "hard", _smallest_box(3.0), "run", "quick", None, False),
        ("box narrower than the smallest", "soft", _smallest_box(0.999 * SOFT_MIN_WIDTH),
         rf"box\.width = {0.999 * SOFT_MIN_WIDTH:.6f} is too narrow: it must be at least twice the neighbour range",
         "quick", None, False),
        ("box narrower than the smallest", "hard", _smallest_box(2.99),
         r"box\.width = 2\.99 is out of range for the hard engine: must be >= 3", "quick", None, False),
        ("box lower than the smallest", "soft", {**_smallest_box(SOFT_MIN_WIDTH), "box.height": 3.7},
         r"box\.height = 3\.7 is too low for the initial grid.*box\.height must exceed", "quick", None, False),
        ("box lower than the smallest", "hard", {**_smallest_box(3.0), "box.height": 3.7},
         r"box\.height = 3\.7 is too low for the initial grid.*box\.height must exceed", "quick", None, False),
    ]


# The soft engine's narrowest box: twice its neighbour range (the WCA cut of the largest grain
# plus soft.skin), so that the cell list sees no pair twice; the hard engine's: 3 diameters.
SOFT_MIN_WIDTH = 2.0 * (2 ** (1 / 6) * 1.0 + sawflow.Scene().soft.skin) * (1 + 1e-12)


def _smallest_box(width):
    # One grain on one tooth, the box just over the initial grid's top (grid_first_row_y + d/2
    # for the paper's base: A + H + d_b/2 + 2^(1/6) d/2 + 0.05, plus d/2).
    top = 1.0 + 2.0 + 0.5 * 0.33 + 2 ** (1 / 6) * 0.5 + 0.05 + 0.5
    return {"grains.columns": 1, "grains.layers": 1, "box.width": width, "base.teeth": 1,
            "box.height": top + 1e-9, "measure.cycles": 2, "measure.blocks": 2}


CASES = _cases()
ENGINES = {"soft": SoftEngine, "hard": HardEngine}


def _finite_everywhere(result, path):
    for name, arr in [("flow", result.flow), ("flow_err", result.flow_err),
                      ("profile.velocity", result.profile.velocity), ("profile.error", result.profile.error),
                      ("strata.velocity", result.strata.velocity), ("frames.positions", result.frames.positions),
                      ("frames.velocities", result.frames.velocities), ("frames.omegas", result.frames.omegas)]:
        assert np.isfinite(np.asarray(arr, dtype=float)).all(), f"{name} is not finite"
    for key, arr in {**result.cycles, **result.energy}.items():
        assert np.isfinite(np.asarray(arr, dtype=float)).all(), f"record {key} is not finite"
    with h5py.File(path) as f:
        def visit(name, obj):
            if isinstance(obj, h5py.Dataset) and obj.dtype.kind == "f":
                assert np.isfinite(obj[()]).all(), f"run file {name} is not finite"
        f.visititems(visit)


def _closure(result):
    """|sum of per-cycle residuals| over the energy the run turned over (base work, dissipation,
    the kinetic energy): relative, with a floor for a bed that does nothing."""
    residual = abs(float(result.closure_residual().sum()))
    e = result.energy
    scale = max(float(np.sum(e["work_base"])), float(np.sum(e["dissipated"])),
                float(np.max(e["kinetic"])), 1e-12 * len(result.frames.diameters))
    return residual / scale


def _apply_state(eng, kind):
    if kind == "speed1000":
        v = eng.velocities.copy()
        v[:, 0] = 1000.0
        eng.set_state(velocities=v)
    elif kind in ("nan", "inf"):
        p = eng.positions.copy()
        p[1, 1] = np.nan if kind == "nan" else np.inf
        eng.set_state(positions=p)


def outcome(case):
    """Run one case: ("ran", closure, note) or ("refused", message)."""
    name, engine, changes, expected, speed, state, guarded = case
    try:
        scene = sawflow.Scene().replace(**changes)
        if state is not None:
            eng = ENGINES[engine](scene)
            _apply_state(eng, state)
            records = eng.advance_cycles(scene.measure.cycles)
            assert np.isfinite(eng.positions).all() and np.isfinite(eng.velocities).all()
            a = eng.energy()
            booked = a["work_base"] + a["work_walls"] - a["dissipated"]
            closure = abs(a["total"] - booked - _initial_total(scene, engine, state))
            closure /= max(abs(a["work_base"]), a["dissipated"], a["kinetic"], 1e-12)
            if engine == "hard":
                assert eng.max_overlap < OVERLAP, f"overlap {eng.max_overlap}"
            assert len(records) == scene.measure.cycles
            return "ran", closure, ""
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "run.h5")
            result = sawflow.run(scene, engine=engine, output=path, progress=False, frames_every=1)
            _finite_everywhere(result, path)
            closure = _closure(result)
        note = ""
        if engine == "hard":
            eng = HardEngine(scene)
            worst = 0.0
            for _ in range(scene.measure.cycles):
                eng.advance_cycles(1)
                worst = max(worst, eng.max_overlap)
            assert worst < OVERLAP, f"overlap {worst}"
        hits = int(result.cycles["top_wall_hits"].sum())
        if hits:
            note = f"{hits} top-wall hits"
        return "ran", closure, note
    except ValueError as exc:
        return "refused", str(exc)
    except RuntimeError as exc:
        return "stopped", str(exc)


def _initial_total(scene, engine, state):
    eng = ENGINES[engine](scene)
    _apply_state(eng, state)
    return eng.energy()["total"]


def _check(case):
    name, engine, changes, expected, speed, state, guarded = case
    got = outcome(case)
    if expected == "run":
        assert got[0] == "ran", f"{name} ({engine}) refused: {got[1]}"
        limit = SOFT_CLOSURE if engine == "soft" else HARD_CLOSURE
        assert got[1] < limit, f"{name} ({engine}): ledger closure {got[1]:.3g} above {limit:g}"
    else:
        either = isinstance(expected, tuple)
        pattern = expected[1] if either else expected
        if either and got[0] == "ran":
            assert got[1] < HARD_CLOSURE if engine == "hard" else SOFT_CLOSURE
            return got
        assert got[0] in ("refused", "stopped"), f"{name} ({engine}) ran, but should be refused"
        assert re.search(pattern, got[1]), f"{name} ({engine}): message {got[1]!r} does not match {pattern!r}"
    return got


def _guarded(case):
    """Run a case in a child process under GUARD_SECONDS of wall clock."""
    index = CASES.index(case)
    code = (f"import sys; sys.path.insert(0, {os.path.dirname(__file__)!r}); import test_extremes as t; "
            f"print(repr(t._check(t.CASES[{index}])))")
    try:
        p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=GUARD_SECONDS,
                           env={**os.environ, "PYTHONWARNINGS": "error"})
    except subprocess.TimeoutExpired:
        return None
    assert p.returncode == 0, p.stderr[-3000:]
    return p.stdout


def _param(case):
    name, engine, changes, expected, speed, state, guarded = case
    marks = [pytest.mark.slow] if speed == "slow" else []
    return pytest.param(case, id=f"{engine}: {name}", marks=marks)


@pytest.mark.parametrize("case", [_param(c) for c in CASES])
def test_extreme_scene(case):
    if case[6]:
        if _guarded(case) is None:
            pytest.fail(f"no result within {GUARD_SECONDS} s (the hard engine on a bed at rest "
                        "hung like this before hard-rest's resting-bed fix)")
        return
    _check(case)


def test_no_normal_damping_with_friction_stays_bounded():
    # gamma_n = 0 but friction (gamma_s = 5, mu = 0.5): the tangential force dissipates the base's
    # work, and the kinetic energy levels off (measured: quarter means 399, 437, 419, 438 over 400
    # cycles); without it (mu = 0) the same layer stops in cycle 5.
    base = sawflow.Scene().replace(**SMALL, **{"contact.gamma_n": 0.0})
    eng = SoftEngine(base)
    kinetic = []
    for _ in range(200):
        eng.advance_cycles(1)
        kinetic.append(eng.energy()["kinetic"])
    early, late = np.mean(kinetic[50:125]), np.mean(kinetic[125:])
    assert 0.7 < late / early < 1.3, (early, late)
    assert eng.energy()["dissipated"] > 0.9 * eng.energy()["work_base"]
    with pytest.raises(RuntimeError, match=UNDAMPED):
        SoftEngine(base.replace(**{"contact.mu": 0.0})).advance_cycles(20)


def test_undamped_drive_is_announced_before_the_first_step(caplog):
    # sawflow.run says why before any step (the stop itself comes only when a contact gives way);
    # a scene with friction, whose energy is bounded, gets no such warning.
    undamped = sawflow.Scene().replace(**{**SMALL, "contact.gamma_n": 0.0, "contact.gamma_s": 0.0,
                                          "measure.cycles": 20})
    with caplog.at_level("WARNING", logger="sawflow"), pytest.raises(RuntimeError, match=UNDAMPED):
        sawflow.run(undamped, engine="soft", progress=False)
    warned = [r for r in caplog.records if "nothing dissipates energy" in r.getMessage()]
    assert len(warned) == 1 and "contact.gamma_s = 0" in warned[0].getMessage()
    caplog.clear()
    with caplog.at_level("WARNING", logger="sawflow"):
        sawflow.run(undamped.replace(**{"contact.gamma_s": 5.0}), engine="soft", progress=False)
    assert not [r for r in caplog.records if "nothing dissipates energy" in r.getMessage()]


def test_the_table_has_at_least_30_cases_through_both_engines():
    assert len(CASES) >= 30
    assert {c[1] for c in CASES} == {"soft", "hard"}


if __name__ == "__main__":
    slow = "--slow" in sys.argv
    print("| case | engine | outcome | closure |")
    print("|---|---|---|---|")
    for case in CASES:
        name, engine = case[0], case[1]
        if case[4] == "slow" and not slow:
            print(f"| {name} | {engine} | (slow: not run) | |")
            continue
        started = time.perf_counter()
        if case[6]:
            out = _guarded(case)
            got = ("no result within the guard",) if out is None else eval(out)
        else:
            got = outcome(case)
        wall = time.perf_counter() - started
        if got[0] == "ran":
            print(f"| {name} | {engine} | ran ({wall:.1f} s){'; ' + got[2] if got[2] else ''} | {got[1]:.2e} |",
                  flush=True)
        elif got[0] in ("refused", "stopped"):
            print(f"| {name} | {engine} | {got[0]}: {got[1]} | |", flush=True)
        else:
            print(f"| {name} | {engine} | {got[0]} ({GUARD_SECONDS} s) | |", flush=True)
