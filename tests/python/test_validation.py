"""The validation scripts run end to end (on tiny scenes; the real runs are behind -m slow)."""

import importlib.util
import pathlib

import numpy as np
import sawflow
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def _load(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "validation" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_stratified_profiles_script_writes_runs_figure_and_table(tmp_path, capsys):
    script = _load("stratified_profiles")
    assert script.main(["--layers", "2", "--teeth", "10", "20", "--cycles", "10",
                        "-o", str(tmp_path), "--no-progress"]) == 0
    for name in ("h2_s10.h5", "h2_s20.h5", "profiles.png"):
        assert (tmp_path / name).stat().st_size > 0
    out = capsys.readouterr().out
    assert "s = 10" in out and "s = 20" in out and "flow" in out


@pytest.mark.slow
def test_paper_fig5_profiles_h8(tmp_path):
    """h = 8, f = 0.5, s = 10 and 20 over the paper's 1000 cycles (about 40 s): the profile is
    the density-weighted decomposition of the flow, and the s = 10 profile turns negative at
    the top as the paper's Fig. 5 describes."""
    script = _load("stratified_profiles")
    results = script.run_profiles(8, [10, 20], 0.5, 1000, str(tmp_path), progress=False)
    for r in results.values():
        per_cycle = (r.strata.velocity * r.strata.count).sum(axis=1) / r.strata.count.sum(axis=1)
        np.testing.assert_allclose(per_cycle, r.cycles["flow"], rtol=1e-10, atol=1e-12)
    top = results[10].profile
    assert top.velocity[-1] + 2 * top.error[-1] < 0.0


def test_cross_engine_script_writes_runs_figure_and_table(tmp_path, capsys):
    script = _load("cross_engine")
    assert script.main(["--layers", "1", "--teeth", "10", "--cycles", "10", "-o", str(tmp_path)]) == 0
    assert (tmp_path / "flows.png").stat().st_size > 0
    soft, hard = (sawflow.load_sweep(tmp_path / e) for e in ("soft", "hard"))
    assert soft.attrs["engine"] == "soft" and hard.attrs["engine"] == "hard"
    run = sawflow.load(tmp_path / "hard" / str(hard["run_file"].values.ravel()[0]))
    assert run.engine == "hard" and run.scene.hard.restitution == "soft"
    assert run.statistics["base_collisions"] > 0
    out = capsys.readouterr().out
    assert "soft flow" in out and "hard flow" in out and "  1 | 10 |" in out
    row = out.splitlines()[-1].split("|")
    for column, ds in ((2, soft), (3, hard)):   # the table prints 4 decimals
        assert float(row[column].split("±")[0]) == pytest.approx(float(ds["flow"].values.ravel()[0]),
                                                                 abs=5e-5)
    # --replot redraws from the sweeps alone, with the same table
    (tmp_path / "flows.png").unlink()
    assert script.main(["--layers", "1", "--teeth", "10", "-o", str(tmp_path), "--replot"]) == 0
    assert (tmp_path / "flows.png").stat().st_size > 0
    replotted = capsys.readouterr().out
    assert replotted.splitlines()[-1].split("|")[:4] == out.splitlines()[-1].split("|")[:4]


def test_hard_regularisation_script_prints_every_variant(capsys):
    script = _load("hard_regularisation")
    assert script.main(["--layers", "1", "--teeth", "10", "--cycles", "10"]) == 0
    out = capsys.readouterr().out
    for name, _ in script.VARIANTS:
        assert name in out
    assert "elastic share" in out
