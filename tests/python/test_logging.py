"""Messages through the logger "sawflow": the run's setup summary (INFO, DEBUG when
progress=False), top-wall hits (WARNING); the CLI's handler prints them on stderr."""

import logging
import re
import warnings

import sawflow
from conftest import TINY_HARD, cli, small_scene, tiny_hard_scene

# The tiny hard layer under a drive that throws it against a low lid (4 cycles).
HITTING = {"box.height": 8.0, "drive.amplitude": 2.0, "drive.frequency": 0.8}


def _sawflow_records(caplog):
    return [r for r in caplog.records if r.name == "sawflow"]


def test_setup_summary_at_info(caplog, tmp_path):
    caplog.set_level(logging.DEBUG, logger="sawflow")
    sawflow.run(tiny_hard_scene(), engine="hard", output=tmp_path / "r.h5", progress=True,
                checkpoint_every=2, frames_every=1)
    (summary,) = [r for r in _sawflow_records(caplog) if r.getMessage().startswith("run: ")]
    assert summary.levelno == logging.INFO
    text = summary.getMessage()
    assert "hard engine, N = 20 grains, h = 2, s = 2, f = 0.5" in text
    assert "0 equilibration + 4 measured cycles in 2 blocks" in text
    assert f"output {tmp_path / 'r.h5'}" in text and "checkpoints every 2 cycles" in text


def test_quiet_without_progress(caplog):
    caplog.set_level(logging.DEBUG, logger="sawflow")
    sawflow.run(tiny_hard_scene(), engine="hard", progress=False)
    records = _sawflow_records(caplog)
    assert [r.levelno for r in records] == [logging.DEBUG]
    assert records[0].getMessage().startswith("run: hard engine")


def test_top_wall_hits_are_a_logged_warning(caplog):
    caplog.set_level(logging.WARNING, logger="sawflow")
    with warnings.catch_warnings():
        warnings.simplefilter("error")        # no RuntimeWarning any more
        r = sawflow.run(tiny_hard_scene(**HITTING), engine="hard", progress=False)
    hits = int(r.cycles["top_wall_hits"].sum())
    assert hits > 0
    (warning,) = _sawflow_records(caplog)
    assert warning.levelno == logging.WARNING
    assert (f"grains hit the top wall at box.height = 8 {hits} times in 4 measured cycles"
            in warning.getMessage())


def test_cli_prints_the_messages(tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text(sawflow.Scene().replace(**{**TINY_HARD, **HITTING}).to_toml())
    p = cli("run", scene, "-o", tmp_path / "a.h5", "--engine", "hard")
    assert p.returncode == 0, p.stderr
    assert "sawflow: run: hard engine, N = 20 grains" in p.stderr
    assert "sawflow: warning: grains hit the top wall at box.height = 8" in p.stderr
    p = cli("run", scene, "-o", tmp_path / "b.h5", "--engine", "hard", "--no-progress")
    assert p.returncode == 0, p.stderr
    assert "run: hard engine" not in p.stderr and "warning: grains hit the top wall" in p.stderr
    p = cli("-q", "run", scene, "-o", tmp_path / "c.h5", "--engine", "hard")
    assert p.returncode == 0 and "run: hard engine" not in p.stderr
    assert "warning: grains hit the top wall" in p.stderr
    p = cli("-v", "run", scene, "-o", tmp_path / "d.h5", "--engine", "hard", "--no-progress")
    assert p.returncode == 0 and "sawflow: run: hard engine" in p.stderr   # DEBUG shown


def test_setup_summary_says_what_is_modelled_the_step_and_an_estimate(caplog):
    """`sawflow run` starts with what the scene models and skips, N, the dt used, the steps per
    cycle and an estimate of the run's duration (issue 9)."""
    caplog.set_level(logging.DEBUG, logger="sawflow")
    scene = small_scene(**{"contact.gamma_s": 0.0, "grains.diameter_min": 1.0,
                           "measure.cycles": 4, "measure.blocks": 2, "soft.dt": 0.0049})
    sawflow.run(scene, progress=True)
    (summary,) = [r for r in _sawflow_records(caplog) if r.getMessage().startswith("run: ")]
    text = summary.getMessage()
    assert "soft engine, N = 180 grains" in text
    # dt is adjusted down to whole steps per period: 2 / 0.0049 -> 409 steps, dt = 2/409.
    assert f"dt = {2 / 409:.6g} (409 steps per cycle), 1 thread;" in text   # 180 grains: serial
    assert "models normal damping (gamma_n = 5), a sawtooth base, disks driven at A = 1" in text
    assert "gravity 5" in text
    assert ("skips tangential forces and rotation (gamma_s or mu = 0), "
            "polydispersity (every d = 1)") in text
    m = re.search(r"estimated (\S+) (s|min|h) for 4 cycles \(from a warm-up\)", text)
    assert m and float(m.group(1)) > 0, text


def test_a_long_run_is_announced_after_its_first_cycle(caplog, monkeypatch):
    """A run projected past LONG_RUN_SECONDS warns once, right after its first cycle (before the
    second is run), with the projection and, for the hard engine, the event rate behind it."""
    import importlib
    run_module = importlib.import_module("sawflow.run")
    # Lower the bar so that the tiny run's 4 cycles count as long: the projection is the latest
    # cycle's wall time times the cycles left.
    monkeypatch.setattr(run_module, "LONG_RUN_SECONDS", 1e-9)
    caplog.set_level(logging.WARNING, logger="sawflow")
    seen_at_callback = []
    for engine in ("hard", "soft"):
        caplog.clear()
        seen_at_callback.clear()
        sawflow.run(tiny_hard_scene(), engine=engine, progress=False,
                    callback=lambda i, rec: seen_at_callback.append(len(_sawflow_records(caplog))))
        (warning,) = _sawflow_records(caplog)
        assert warning.levelno == logging.WARNING
        text = warning.getMessage()
        assert "this run is on course to take about" in text and "cycle 1 took" in text, text
        assert "3 cycles are left" in text and f"the {engine} engine" in text, text
        assert ("events per grain per cycle" in text) == (engine == "hard"), text
        assert seen_at_callback[0] == 1     # already said when the first cycle was recorded


def test_long_run_projection_units():
    import importlib
    run_module = importlib.import_module("sawflow.run")
    assert run_module._duration(600.0) == "10 minutes"
    assert run_module._duration(2.5 * 3600.0) == "2.5 hours"
    assert run_module._duration(3 * 86400.0) == "3.0 days"
