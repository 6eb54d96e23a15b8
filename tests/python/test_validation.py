"""The validation scripts run end to end (on tiny scenes; the real runs are behind -m slow)."""

import json
import math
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
    the density-weighted decomposition of the flow, and the s = 10 profile turns negative in
    the upper levels as the paper's Fig. 5 describes, by the report's rule (sawflow.report: a
    stratum above the profile's maximum negative at 2 s.e.).  Not the topmost stratum alone:
    it is sparsely visited, and its sign at 2 s.e. differs between realisations (-0.131 +-
    0.076 in the spatial order's, significantly negative in the user order's)."""
    from sawflow import figures, report

    script = _load("stratified_profiles")
    results = script.run_profiles(8, [10, 20], 0.5, 1000, str(tmp_path), progress=False)
    for r in results.values():
        per_cycle = (r.strata.velocity * r.strata.count).sum(axis=1) / r.strata.count.sum(axis=1)
        np.testing.assert_allclose(per_cycle, r.cycles["flow"], rtol=1e-10, atol=1e-12)
    v, e = results[10].profile.velocity, results[10].profile.error
    peak = report._peak(v, e)
    assert (figures.significant_sign(v[peak:], e[peak:], report.SIGMAS) < 0).any(), (v, e)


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


def test_contact_time_by_ode_matches_the_linear_formula_and_scales_with_lambda():
    common = _load("xval_common")
    for lam in (1.0, 100.0):
        tc, e_n = common.binary_collision("linear", 1.0, lam=lam)
        assert tc == pytest.approx(common.linear_contact_time(1000.0, 5.0, lam), rel=1e-6)
        assert e_n == pytest.approx(0.7023, abs=1e-3)   # exp(-eta pi / omega), same at every lambda
    # WCA: t_c(v) at lambda is t_c1(v / sqrt(lambda)) / sqrt(lambda) (core/contact_laws.hpp)
    t1, _ = common.binary_collision("wca", 0.1)
    t100, _ = common.binary_collision("wca", 1.0, lam=100.0)
    assert t100 == pytest.approx(t1 / 10.0, rel=1e-5)
    assert 0.15 < common.binary_collision("wca", 1.0)[0] / (1 / 0.6) < 0.2   # ~ T/5 at f = 0.6


def test_stiff_limit_script_writes_table_and_figure(tmp_path, capsys):
    script = _load("stiff_limit")
    assert script.main(["--preset", "tiny", "--columns", "20", "--lambdas", "1", "100",
                        "-o", str(tmp_path)]) == 0
    png, md = tmp_path / "stiff_limit.png", tmp_path / "stiff_limit.md"
    assert 0 < png.stat().st_size < 200_000
    text = md.read_text()
    assert capsys.readouterr().out.strip() == text.strip()
    soft = sawflow.load_sweep(tmp_path / "soft_linear")
    hard = sawflow.load_sweep(tmp_path / "hard_matched")
    run = sawflow.load(tmp_path / "hard_matched" / str(hard["run_file"].values.ravel()[0]))
    assert run.scene.hard.restitution == "soft" and run.scene.hard.tangential == "soft"
    assert run.scene.contact.repulsion == "linear"
    rows = {line.split("|")[4].strip(): [c.strip() for c in line.split("|")[1:-1]]
            for line in text[:text.index("## Fits")].splitlines() if line.startswith("| 1 | 10 |")}
    assert set(rows) == {"linear, lambda = 1", "linear, lambda = 100", "WCA (paper), lambda = 1",
                         "hard, matched"}
    stiff = soft.sel({"contact.stiffness_scale": 100.0}).squeeze()
    flow, err = (float(v) for v in rows["linear, lambda = 100"][6].split("±"))
    assert flow == pytest.approx(float(stiff["flow"]), abs=6e-4)
    assert err == pytest.approx(float(stiff["flow_err"]), abs=6e-4)
    assert float(rows["linear, lambda = 100"][4]) == pytest.approx(0.0070691, abs=1e-6)
    h = hard.squeeze()
    z = (float(stiff["flow"]) - float(h["flow"])) / np.hypot(float(stiff["flow_err"]),
                                                              float(h["flow_err"]))
    assert float(rows["linear, lambda = 100"][8]) == pytest.approx(z, abs=0.06)
    assert "## Verdict per scene" in text and "h = 1, s = 10, f = 0.6:" in text

    # the WCA series at fixed e_n(v* = 1): gamma_n solved per lambda, lambda = 1 the paper's
    common = _load("xval_common")
    target = common.binary_collision("wca", 1.0)[1]
    ws = sawflow.load_sweep(tmp_path / "soft_wca_matched")
    hw = sawflow.load_sweep(tmp_path / "hard_wca_matched")
    assert sorted(float(v) for v in ws["contact.stiffness_scale"].values) == [1.0, 100.0]
    for i, lam in enumerate(ws["contact.stiffness_scale"].values):
        g = float(ws["contact.gamma_n"].values[i])
        assert g == (5.0 if lam == 1.0 else pytest.approx(script.wca_matched_gamma(100.0)))
        assert common.binary_collision("wca", 1.0, lam=float(lam), gamma_n=g)[1] == \
            pytest.approx(target, rel=1e-8)
        run = sawflow.load(tmp_path / "hard_wca_matched" / str(hw["run_file"].values[i]))
        assert run.scene.contact.repulsion == "wca" and run.scene.hard.tangential == "soft"
        assert run.scene.contact.gamma_n == g and run.scene.contact.stiffness_scale == lam
    # at lambda = 100 e_n(v) is flatter than the paper's: nearer a constant e_n
    assert script.wca_matched_gamma(100.0) < 5.0
    assert "## The WCA series at fixed restitution e_n(v* = 1)" in text
    wrow = [c.strip() for c in next(line for line in text.splitlines()
                                    if line.startswith("| 1 | 10 | 0.6 | 100 |")).split("|")[1:-1]]
    stiff = ws.isel(point=[float(v) for v in ws["contact.stiffness_scale"].values].index(100.0))
    assert float(wrow[6].split("±")[0]) == pytest.approx(float(stiff["flow"]), abs=6e-4)
    assert "paper (lambda = 1, t_c = 0.266)" in text

    # the summary for sawflow report
    from sawflow import report
    out = report.build_report(tmp_path)
    rep = pathlib.Path(out).read_text()
    assert "## Cross-validation of the engines (issue 8)" in rep and "### The stiff limit" in rep
    assert "python validation/stiff_limit.py --preset tiny --columns 20" in rep
    assert "WCA series at fixed e_n(v*)" in rep and "| 1 | 10 | 0.6 | paper (lambda = 1" in rep


def test_thin_layers_script_writes_sign_table_figure_and_records_stopped_points(tmp_path, capsys):
    script = _load("thin_layers")
    assert script.main(["--preset", "tiny", "--columns", "20", "--teeth", "5", "-o",
                        str(tmp_path)]) == 0
    assert 0 < (tmp_path / "thin_layers.png").stat().st_size < 200_000
    text = (tmp_path / "thin_layers.md").read_text()
    assert capsys.readouterr().out.strip() == text.strip()
    datasets = {n: sawflow.load_sweep(tmp_path / n) for n in script.SWEEPS}
    recs = {n: {k: float(ds[k].values.ravel()[0]) for k in ("flow", "flow_err", "fluidization")}
            for n, ds in datasets.items()}
    row = [c.strip() for c in next(line for line in text.splitlines()
                                   if line.startswith("| 1 | 5 |")).split("|")[1:-1]]
    for col, name in enumerate(script.SWEEPS, start=3):
        r = recs[name]
        assert float(row[col].split("±")[0]) == pytest.approx(r["flow"], abs=6e-4)
        expected = "+" if r["flow"] > 2 * r["flow_err"] else "−" if r["flow"] < -2 * r["flow_err"] else "0"
        assert f"({expected}; T {r['fluidization']:.2f})" in row[col]
    stiff = sawflow.load(tmp_path / "hard_stiff" / str(datasets["hard_stiff"]["run_file"].values.ravel()[0]))
    assert stiff.scene.contact.repulsion == "linear" and stiff.scene.contact.stiffness_scale == 100.0
    assert stiff.scene.hard.tangential == "soft"
    # the agreement counts add up to the points run
    rate_rows = [line.split("|") for line in text.splitlines() if line.startswith("| paper |")
                 and line.split("|")[2].strip() in ("fluidized", "not fluidized")]
    assert len(rate_rows) == 2 and sum(int(r[3]) for r in rate_rows) == 1

    # a hard point stopped by a cost cap is recorded, reported, and counted as failed
    out2 = tmp_path / "capped"
    assert script.main(["--preset", "tiny", "--columns", "20", "--teeth", "5",
                        "--hard-max-event-rate", "1", "--pairs", "paper", "-o", str(out2)]) == 0
    text2 = (out2 / "thin_layers.md").read_text()
    assert "event storm" in text2 and "hard_paper:" in text2
    # --pairs paper: the stiff pair is neither run nor reported
    assert not (out2 / "soft_stiff").exists() and not (out2 / "hard_stiff").exists()
    assert "soft_stiff" not in text2 and "| stiff |" not in text2
    assert "| paper | not fluidized | 0 | 0 | no such points | 0 | 0 | 1 |" in text2
    # its summary for sawflow report holds the same agreement table
    summary = json.loads((out2 / "thin_layers.json").read_text())
    assert summary["sawflow_validation_summary"] == 1 and summary["study"] == "thin_layers"
    assert ["paper", "not fluidized", "0", "0", "no such points", "0", "0", "1"] in \
        summary["tables"][0]["rows"]
    assert "--hard-max-event-rate 1" in summary["command"]


def test_dissipation_trends_script_writes_tables_and_figure(tmp_path, capsys):
    script = _load("dissipation_trends")
    assert script.main(["--preset", "tiny", "--columns", "20", "-o", str(tmp_path)]) == 0
    assert 0 < (tmp_path / "dissipation_trends.png").stat().st_size < 200_000
    text = (tmp_path / "dissipation_trends.md").read_text()
    assert capsys.readouterr().out.strip() == text.strip()
    for engine in ("soft", "hard"):
        ds = sawflow.load_sweep(tmp_path / f"gamma_s_{engine}")
        smooth, rough = (ds.sel({"contact.gamma_s": g}) for g in (0.0, 5.0))
        # no tangential damping, no tangential dissipation; with it, some
        for ch in script.TANGENTIAL:
            assert float(smooth[ch]) == 0.0 and float(rough[ch]) > 0.0
        row = next(line for line in text.splitlines()
                   if line.startswith(f"| gamma_s | {engine} | contact.gamma_s = 5.0 |"))
        cells = [c.strip() for c in row.split("|")[1:-1]]
        assert float(cells[3].split("±")[0]) == pytest.approx(float(rough["dissipated"]), abs=6e-5)
        share = sum(float(rough[ch]) for ch in script.TANGENTIAL) / float(rough["dissipated"])
        assert float(cells[6]) == pytest.approx(share, abs=6e-3)
    words = {"up", "down", "flat", "non-monotonic"}
    direction_rows = [[c.strip() for c in line.split("|")[1:-1]] for line in text.splitlines()
                      if line.startswith("| gamma_s |")]
    direction_rows = [r for r in direction_rows if r[1] in words]
    assert len(direction_rows) == 1 and direction_rows[0][2] in words
    # the direction table reaches sawflow report's cross-validation section, row for row
    from sawflow import report
    rep = pathlib.Path(report.build_report(tmp_path, tmp_path / "r.md")).read_text()
    assert "### Energy-dissipation trends" in rep and "No figure sweep in this directory." in rep
    section = rep[rep.index("### Energy-dissipation trends"):]
    assert direction_rows[0] == [c.strip() for c in next(
        line for line in section.splitlines() if line.startswith("| gamma_s |")).split("|")[1:-1]]
    assert script.direction([1.0, 2.0, 3.0], [0.1] * 3) == "up"
    assert script.direction([3.0, 1.0, 2.0], [0.1] * 3) == "non-monotonic"
    assert script.direction([1.0, 1.1], [0.1, 0.1]) == "flat"
    # a noise-sized dip on the way up is not a reversal; a significant one is
    assert script.direction([1.0, 2.0, 1.95, 3.0], [0.1] * 4) == "up"
    assert script.direction([1.0, 2.0, 1.5, 3.0], [0.1] * 4) == "non-monotonic"
    assert script.direction([1.0, 2.0, 1.95, 3.0], [0.0] * 4) == "non-monotonic"


def test_soft_step_limit_script_writes_its_tables(tmp_path, capsys):
    script = _load("soft_step_limit")
    assert script.main(["--preset", "tiny", "-o", str(tmp_path)]) == 0
    text = (tmp_path / "soft_step_limit.md").read_text()
    assert capsys.readouterr().out.strip() == text.strip()
    assert "| paper (h = 4, f = 0.5) | 0.0074627 |" in text
    assert "blew up" not in text
    # The leapfrog's e_n at a quarter of the limit is within 3 % of the exact collision.
    quarter = [line for line in text.splitlines() if "| 0.25 x " in line]
    assert len(quarter) == 2
    for line in quarter:
        worst = float(line.rstrip(" |").split("|")[-1].strip().rstrip(" %"))
        assert worst < 3.0, line


def _rec(x, flow, err=0.01, key="drive.frequency"):
    return {key: x, "flow": flow, "flow_err": err, "fluidization": 0.5, "error": ""}


def test_thin_layer_reversal_definitions_on_constructed_series():
    script = _load("thin_layer_reversal")
    h = "grains.layers"
    # significant −, not significant, then significant +: reverses at the first + (h = 3)
    r = script.reversal([_rec(1, -0.1, key=h), _rec(2, 0.005, key=h), _rec(3, 0.1, key=h),
                         _rec(4, -0.1, key=h)], h)
    assert r["first"] == (1, -1) and r["at"] == 3 and r["signs"] == [-1, 0, 1, -1]
    assert script.reversal([_rec(1, 0.0, key=h), _rec(2, 0.1, key=h)], h)["at"] is None
    nan = float("nan")
    # onset: the lowest f from which every point has the same significant sign
    o = script.onset([_rec(0.3, nan), _rec(0.4, 0.001), _rec(0.5, -0.03), _rec(0.6, -0.2),
                      _rec(0.7, -0.1)])
    assert o["f_on"] == 0.5 and o["below"] == 0.4 and o["below_state"] == "not significant"
    assert o["fraction"] == pytest.approx(0.15) and o["kind"] == "gradual"
    o = script.onset([_rec(0.3, nan), _rec(0.4, -0.15), _rec(0.5, -0.2)])
    assert o["f_on"] == 0.4 and o["below_state"] == "stopped" and o["kind"] == "sudden"
    # a sign change at the top is no onset of the top sign below it
    o = script.onset([_rec(0.4, 0.1), _rec(0.5, -0.1)])
    assert o["f_on"] == 0.5 and o["below_state"] == "opposite sign"
    assert script.onset([_rec(0.4, -0.1), _rec(0.5, 0.001)])["f_on"] is None
    assert script.gamma(math.sqrt(5.0) / (2 * math.pi)) == pytest.approx(1.0)


def test_thin_layer_reversal_script_writes_tables_figure_and_stopped_points(tmp_path, capsys):
    script = _load("thin_layer_reversal")
    assert script.main(["--preset", "tiny", "--columns", "20", "-o", str(tmp_path)]) == 0
    assert 0 < (tmp_path / "thin_layer_reversal.png").stat().st_size < 200_000
    text = (tmp_path / "thin_layer_reversal.md").read_text()
    assert capsys.readouterr().out.strip() == text.strip()
    hard = sawflow.load_sweep(tmp_path / "thickness_hard")
    run = sawflow.load(tmp_path / "thickness_hard" / str(hard["run_file"].values.ravel()[0]))
    assert run.engine == "hard" and run.scene.hard.tangential == "soft"
    assert run.scene.hard.restitution == "soft" and run.scene.contact.repulsion == "wca"
    soft = sawflow.load_sweep(tmp_path / "thickness_soft")
    for h in (1, 2):
        row = [c.strip() for c in next(line for line in text.splitlines()
                                       if line.startswith(f"| 0.7 | 10 | {h} |")).split("|")[1:-1]]
        for col, ds in ((3, hard), (4, soft)):
            rec = ds.sel({"grains.layers": h}).squeeze()
            assert float(row[col].split("±")[0]) == pytest.approx(float(rec["flow"]), abs=6e-4)
    assert "- E1 (hard):" in text and "- E2 (soft):" in text
    # a hard point stopped by the cost cap is listed and its series reports no value there
    out2 = tmp_path / "capped"
    assert script.main(["--preset", "tiny", "--columns", "20", "--hard-max-event-rate", "1",
                        "-o", str(out2)]) == 0
    text2 = (out2 / "thin_layer_reversal.md").read_text()
    assert "event storm" in text2 and "onset, hard: h = 1, s = 10, f = 0.6" in text2
    assert "| 1 | 10 | 0.6 | 2.84 | stopped |" in text2
    rows = json.loads((tmp_path / "thin_layer_reversal.json").read_text())["tables"][0]["rows"]
    assert [r[:2] for r in rows] == [["E1", "hard"], ["E1", "soft"], ["E2", "hard"], ["E2", "soft"]]
    assert all(f"- {r[0]} ({r[1]}): {r[2]}" in text for r in rows)


def test_tangential_damping_script_compares_sign_patterns_and_dissipation(tmp_path, capsys):
    script = _load("tangential_damping")
    from sawflow import figures
    # the figure's own sweep first, as `sawflow figure fig2 -d DIR --preset tiny` runs it
    fig_dir = tmp_path / "figures"
    fig_ds = sawflow.sweep(figures.figure_sweep("fig2", "tiny"),
                           figures.figure_directory(fig_dir, "fig2"), progress=False)
    out = tmp_path / "out"
    assert script.main(["--preset", "tiny", "--engines", "soft", "-o", str(out),
                        "--reuse-figure", str(fig_dir)]) == 0
    assert not (out / "soft_gs5").exists()       # the figure's points were used as they are
    assert 0 < (out / "tangential_damping.png").stat().st_size < 300_000
    text = (out / "tangential_damping.md").read_text()
    assert capsys.readouterr().out.strip() == text.strip()
    smooth = sawflow.load_sweep(out / "soft_gs0")
    for ch in ("dissipated_tangential_grain", "dissipated_tangential_base"):
        assert np.all(smooth[ch].values == 0.0) and np.all(fig_ds[ch].values > 0.0)
    # the sign table, recounted from the two datasets
    signs = {}
    for name, ds in (("5", fig_ds), ("0", smooth)):
        flow, err = ds["flow"].values.ravel(), ds["flow_err"].values.ravel()
        signs[name] = [int(np.sign(f)) if abs(f) > 2 * e else 0 for f, e in zip(flow, err)]
    both = [(a, b) for a, b in zip(signs["5"], signs["0"]) if a and b]
    summary = json.loads((out / "tangential_damping.json").read_text())
    assert summary["study"] == "tangential_damping"
    sign_row = summary["tables"][0]["rows"][0]
    assert sign_row[0] == "soft" and sign_row[1] == f"{len(signs['5'])} (0)"
    assert int(sign_row[2]) == len(both) and int(sign_row[3]) == sum(a == b for a, b in both)
    one = sum(bool(a) != bool(b) for a, b in zip(signs["5"], signs["0"]))
    assert int(sign_row[5]) == one
    ratios = fig_ds["dissipated"].values.ravel() / smooth["dissipated"].values.ravel()
    d_row = summary["tables"][1]["rows"][0]
    assert d_row[1].startswith(f"{np.median(ratios):.3f} [{ratios.min():.3f}, {ratios.max():.3f}]")
    assert sum(int(d_row[k]) for k in (2, 3, 4)) == len(ratios)
    # the tables reach sawflow report's cross-validation section
    from sawflow import report
    rep = pathlib.Path(report.build_report(out, tmp_path / "r.md")).read_text()
    assert "### Removing the tangential damping (fig2's grid, tiny preset, soft)" in rep
    assert script.compare({(1,): {"flow": 1.0, "flow_err": 0.1, "dissipated": 2.0, "D_err": 0.1}},
                          {(1,): {"flow": -1.0, "flow_err": 0.1, "dissipated": 1.0, "D_err": 0.1}}
                          )["verdict"] == "strongly affected"


def test_spatial_order_script_compares_the_two_orders(tmp_path, capsys):
    """validation/spatial_order.py --preset tiny: both orders of one 4320-grain layer, a table row
    with finite flows, z-scores and closures, and the verdict line; the block statistics it uses
    on a constructed series."""
    mod = _load("spatial_order")
    mean, err = mod.block_mean(np.arange(10.0), 5)   # block means 0.5, 2.5, ..., 8.5
    assert mean == pytest.approx(4.5) and err == pytest.approx(np.std([0.5, 2.5, 4.5, 6.5, 8.5], ddof=1) / math.sqrt(5))
    assert mod.z_score((1.0, 0.3), (0.0, 0.4)) == pytest.approx(2.0)
    assert mod.main(["--preset", "tiny", "-o", str(tmp_path), "--threads", "1"]) == 0
    text = (tmp_path / "spatial_order.md").read_text()
    assert text == capsys.readouterr().out
    row = next(line for line in text.splitlines() if line.startswith("| h = 4, 12 widths"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[1] == "4320" and cells[2] == "6"
    assert all(math.isfinite(float(v)) for v in (cells[5], cells[7], cells[8]))
    assert "Largest |z| over every comparison" in text


def test_spatial_order_script_compares_two_figure_sets(tmp_path, capsys):
    """validation/spatial_order.py --figures: the points of a user-order and a spatial-order
    figure set matched by scene (the threshold aside), a point shared by two figures counted
    once, one CSV row per point with finite z, the summary table, the control's other seeds;
    sets given the wrong way round are refused."""
    import shutil

    from sawflow import figures

    mod = _load("spatial_order")
    base = figures.FIGURES["fig4"].scene("tiny")
    for order, threshold in (("user", 4096), ("spatial", 1)):
        points = tmp_path / order / "fig4" / "points"
        points.mkdir(parents=True)
        for h in (1, 4):
            scene = base.replace(**{"grains.layers": h, "base.teeth": 2, "soft.spatial_order_grains": threshold})
            sawflow.run(scene, output=str(points / f"h{h}.h5"), progress=False)
    (tmp_path / "spatial" / "fig2" / "points").mkdir(parents=True)
    shutil.copy(tmp_path / "spatial" / "fig4" / "points" / "h4.h5", tmp_path / "spatial" / "fig2" / "points")
    out = tmp_path / "out"
    assert mod.main(["--figures", str(tmp_path / "user"), str(tmp_path / "spatial"), "-o", str(out),
                     "--control", "1", "--control-dir", str(tmp_path / "control")]) == 0
    text = (out / "spatial_order_paper.md").read_text()
    assert text == capsys.readouterr().out
    # The control: the point of largest base-work |z| from seeds 1, 2, 3 in each order.
    control = [line for line in text.splitlines() if line.startswith("| h = ")]
    assert [c.split("|")[2].strip() for c in control] == ["user", "spatial"], text
    assert all(len(c.split("|")[4].split(",")) == 3 and math.isfinite(float(c.split("|")[5])) for c in control)
    assert any(line.startswith("| all | flow | 2 |") for line in text.splitlines())
    rows = (out / "spatial_order_paper.csv").read_text().splitlines()
    assert len(rows) == 3 and rows[0].startswith("figures,h,s,f")
    by_h = {int(r.split(",")[1]): r.split(",") for r in rows[1:]}
    assert by_h[4][0] == "fig2 fig4" and by_h[1][0] == "fig4"
    assert all(math.isfinite(float(r[10])) and float(r[11]) > 0 for r in by_h.values())
    with pytest.raises(ValueError, match="not a spatial-order set"):
        mod.main(["--figures", str(tmp_path / "spatial"), str(tmp_path / "user"), "-o", str(out)])


def test_seed_spread_statistics_and_script(tmp_path, capsys):
    """seed_spread's statistics on known numbers, and the script end to end: one sweep over
    grains.seed per scene, whose seeds are different samples (diameters drawn per seed)."""
    script = _load("seed_spread")
    st = script.spread(np.array([1.0, 2.0, 3.0, 4.0]), np.array([0.5, 1.0, 1.0, 2.0]))
    sd = float(np.std([1.0, 2.0, 3.0, 4.0], ddof=1))
    assert st["n"] == 4 and st["mean"] == 2.5 and st["median_se"] == 1.0
    assert math.isclose(st["spread"], sd) and math.isclose(st["ratio"], sd)
    assert math.isclose(st["mean_err"], sd / 2.0) and math.isclose(st["ratio_err"], sd / math.sqrt(6.0))
    assert math.isnan(script.spread(np.array([1.0]), np.array([0.1]))["ratio"])
    with pytest.raises(SystemExit):
        script.main(["--preset", "tiny", "--seeds", "1", "-o", str(tmp_path)])
    capsys.readouterr()
    assert script.main(["--preset", "tiny", "-o", str(tmp_path)]) == 0
    text = (tmp_path / "seed_spread.md").read_text()
    assert capsys.readouterr().out.strip() == text.strip()
    (row,) = [line for line in text.splitlines() if line.startswith("| 1 | 5 | 0.6 |")]
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[3] == "3" and cells[-1] == "0"
    assert float(cells[5]) > 0.0   # the seeds' flows differ: each is its own sample
    summary = json.loads((tmp_path / "seed_spread.json").read_text())
    assert summary["study"] == "seed_spread" and summary["tables"][0]["rows"][0][:4] == ["1", "5", "0.6", "3"]
    ds = sawflow.load_sweep(str(tmp_path / "h1_s5_f0.6"))
    assert list(ds["grains.seed"].values) == [1, 2, 3]
