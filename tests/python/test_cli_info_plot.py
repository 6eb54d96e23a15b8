"""`sawflow info`, `sawflow plot A.h5 B.h5` (overlaid profiles), `--kind movie`, default
outputs (never over an existing file without --force), `sawflow run` without -o."""

import hashlib
import os
import shutil

import pytest

import sawflow
from conftest import TINY_HARD, cli

DATA = os.path.join(os.path.dirname(__file__), "data")
PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A fresh hard run with a frame per cycle (run by the CLI, without -o) and a copy of the
    layout-2 fixture, in one directory."""
    d = tmp_path_factory.mktemp("cli")
    (d / "thin.toml").write_text(sawflow.Scene().replace(**TINY_HARD).to_toml())
    p = cli("run", "thin.toml", "--engine", "hard", "--frames-every", "1", "--no-progress",
            cwd=d)
    assert p.returncode == 0, p.stderr
    assert "wrote thin.h5" in p.stdout
    shutil.copy(os.path.join(DATA, "layout2_hard.h5"), d / "old.h5")
    return d


def test_info(runs):
    path = runs / "thin.h5"
    r = sawflow.load(path)
    p = cli("info", path)
    assert p.returncode == 0, p.stderr
    out = p.stdout
    assert "layout 3" in out and f"sawflow {sawflow.__version__}" in out
    assert hashlib.sha256(r.scene.to_toml().encode()).hexdigest()[:16] in out
    assert "engine      hard, 20 grains" in out
    assert "4 measured after 0 of equilibration, 2 blocks; 4 frames" in out
    assert f"{r.flow:+.6g} ± {r.flow_err:.2g} d/tau" in out
    assert "thin.toml" in out and "--frames-every 1" in out    # the command line
    for line in r.profile.table().splitlines():
        assert line in out
    assert f"events               {r.statistics['events']}" in out
    old = cli("info", runs / "old.h5")
    assert old.returncode == 0 and "layout 2" in old.stdout and "(positions only)" in old.stdout


def test_info_bad_input(runs):
    p = cli("info", runs / "missing.h5")
    assert p.returncode == 2 and "missing.h5: no such run file" in p.stderr
    p = cli("info", runs / "thin.toml")
    assert p.returncode == 2 and "not a sawflow run file" in p.stderr


def test_overlaid_profiles(runs, tmp_path):
    a, b = tmp_path / "a.h5", tmp_path / "b.h5"
    shutil.copy(runs / "thin.h5", a)
    shutil.copy(runs / "old.h5", b)
    p = cli("plot", a, b)
    default = tmp_path / "a_vs_b_profile.png"
    assert p.returncode == 0, p.stderr
    assert f"wrote {default}" in p.stdout and default.read_bytes()[:8] == PNG
    again = cli("plot", a, b)
    assert again.returncode == 2 and "exists; refusing to write over it" in again.stderr
    assert cli("plot", a, b, "--force").returncode == 0
    p = cli("plot", a, b, "--kind", "snapshot")
    assert p.returncode == 2 and "--kind snapshot takes one run file, got 2" in p.stderr


def test_plot_profiles_legend():
    from sawflow import plots

    r = sawflow.load(os.path.join(DATA, "layout2_hard.h5"))
    fig = plots.plot_profiles([r, r], ["first", "second"])
    texts = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert len(texts) == 2 and texts[0].startswith("first: flow = ") and \
        texts[1].startswith("second")
    with pytest.raises(ValueError, match="1 labels for 2 runs"):
        plots.plot_profiles([r, r], ["x"])


def test_default_single_plot_output(runs, tmp_path):
    run = tmp_path / "one.h5"
    shutil.copy(runs / "thin.h5", run)
    p = cli("plot", run, "--kind", "energy")
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "one_energy.png").read_bytes()[:8] == PNG


def test_movie(runs, tmp_path):
    from PIL import Image

    run = tmp_path / "m.h5"
    shutil.copy(runs / "thin.h5", run)
    p = cli("plot", "--kind", "movie", run)
    assert p.returncode == 0, p.stderr
    gif = tmp_path / "m_movie.gif"
    assert f"wrote {gif} (4 frames)" in p.stdout
    with Image.open(gif) as im:
        assert im.format == "GIF" and im.n_frames == 4
        first = im.convert("RGB").tobytes()
        im.seek(3)
        assert im.convert("RGB").tobytes() != first     # the grains move
    assert sorted(x.name for x in tmp_path.iterdir()) == ["m.h5", "m_movie.gif"]
    p = cli("plot", "--kind", "movie", run, "-o", tmp_path / "m.avi")
    assert p.returncode == 2 and "m.avi: a movie is .gif or .mp4, not 'avi'" in p.stderr
    p = cli("plot", "--kind", "movie", run, "--fps", "0", "-o", tmp_path / "x.gif")
    assert p.returncode == 2 and "--fps 0.0" in p.stderr
    mp4 = tmp_path / "m.mp4"
    p = cli("plot", "--kind", "movie", run, "-o", mp4)
    if shutil.which("ffmpeg") is None:
        assert p.returncode == 2 and "needs the ffmpeg program" in p.stderr
        assert not mp4.exists()
    else:
        assert p.returncode == 0, p.stderr
        assert mp4.read_bytes()[4:8] == b"ftyp"


def test_run_without_output(tmp_path):
    p = cli("run", "--resume", cwd=tmp_path)
    assert p.returncode == 2 and "-o RUN.h5 is needed" in p.stderr
