"""The figure set as one pool (``sawflow figure all`` / ``figures.make_figures``): shared points
run once and are placed into every figure directory that needs them, each directory ends as a
per-figure run leaves it, a plain ``figure figN`` reuses its siblings' points, points run
longest first; and the walls' work in sweep datasets."""

import math
import os

import h5py
import numpy as np
import pytest

import sawflow
from conftest import cli, tiny_hard_scene
from sawflow import figures, sweeps
from sawflow.figures import F, H, S
from sawflow.io import DIGEST_ATTR, locked, write_result
from sawflow.sweeps import POINTS_DIR, Sweep, place_finished, point_cost

# A cluster address nothing listens on: a call that finds nothing to run never contacts it.
NOWHERE = "tcp://127.0.0.1:9"


def same_dataset(a, b) -> bool:
    """Equal in every variable, coordinate and attribute but the measured wall time."""
    return a.drop_vars("wall_seconds").identical(b.drop_vars("wall_seconds"))


def run_files(directory, name):
    return {p.name: p for p in (directory / name / POINTS_DIR).iterdir()}


def shared_digests(preset="tiny"):
    """digest -> the figures whose sweeps hold that point."""
    holders = {}
    for name in figures.FIGURES:
        for pt in figures.figure_sweep(name, preset).expand():
            holders.setdefault(pt.digest, []).append(name)
    return {d: names for d, names in holders.items() if len(names) > 1}


@pytest.fixture(scope="module")
def together(tmp_path_factory, client):
    """The tiny figure set made in one call: (directory, FigureSet)."""
    directory = tmp_path_factory.mktemp("together")
    return directory, figures.make_figures(None, directory, "tiny", client=client,
                                           progress=False)


@pytest.fixture(scope="module")
def apart(tmp_path_factory, client):
    """Each tiny figure made alone, in a directory of its own (no siblings to reuse): name ->
    its DIR."""
    out = {}
    for name in figures.FIGURES:
        out[name] = tmp_path_factory.mktemp(f"apart-{name}")
        figures.make_figure(name, out[name], "tiny", client=client, progress=False)
    return out


def test_the_tiny_preset_shares_points_like_the_paper_preset():
    tiny, paper = shared_digests("tiny"), shared_digests("paper")
    assert sorted(map(sorted, tiny.values())) == [["fig1", "fig5"], ["fig2", "fig4"],
                                                   ["fig2", "fig4"]]
    for pair in (("fig1", "fig4"), ("fig2", "fig4"), ("fig3", "fig4"), ("fig4", "fig5"),
                 ("fig4", "fig6"), ("fig1", "fig5")):
        assert any(set(pair) <= set(names) for names in paper.values()), pair
    # the repeats' share of the paper set's grain-steps (the issue's 7 %)
    whole = sum(figures.estimated_cpu_seconds(n, "paper") for n in figures.FIGURES)
    once = figures.estimated_set_cpu_seconds(None, "paper")
    assert 0.06 < 1 - once / whole < 0.08


def test_shared_points_run_once_and_are_placed_in_every_figure(together):
    directory, done = together
    shared = shared_digests()
    points = sum(len(figures.figure_sweep(n, "tiny")) for n in figures.FIGURES)
    assert (done.points, done.distinct) == (points, points - 3)
    assert (done.ran, done.reused, done.present, done.failed) == (points - 3, 3, 0, 0)
    assert done.draw_errors == {} and set(done.outputs) == set(figures.FIGURES)
    # one inode per distinct point: a point run twice would have two files
    inodes = {}
    for name in figures.FIGURES:
        for file, path in run_files(directory, name).items():
            inodes.setdefault(file, set()).add(path.stat().st_ino)
    assert all(len(v) == 1 for v in inodes.values())
    assert len(inodes) == done.distinct
    for digest, names in shared.items():
        for name in names:
            assert (directory / name / POINTS_DIR / f"{digest}.h5").exists()
    assert f"{done.ran} run now, 3 reused from another figure" in done.summary()


def test_each_figure_directory_is_what_a_figure_run_alone_leaves(together, apart):
    directory, done = together
    for name in figures.FIGURES:
        alone = apart[name]
        assert sorted(os.listdir(directory / name)) == sorted(os.listdir(alone / name)) == \
            ["points", "sweep.nc", "sweep.toml"]
        assert sorted(run_files(directory, name)) == sorted(run_files(alone, name))
        assert all(f.endswith(".h5") for f in run_files(directory, name))
        assert (directory / name / "sweep.toml").read_text() == \
            (alone / name / "sweep.toml").read_text()
        ds = figures.load_figure_sweep(name, directory)
        assert same_dataset(ds, done.datasets[name])
        assert same_dataset(ds, figures.load_figure_sweep(name, alone))
        assert (directory / f"{name}.png").stat().st_size > 0


def test_after_the_set_nothing_runs_again(together):
    directory, _ = together
    files = sorted((directory).rglob("*.h5"))
    stamps = [f.stat().st_mtime_ns for f in files]
    again = figures.make_figures(None, directory, "tiny", client=NOWHERE, progress=False)
    assert (again.ran, again.reused, again.present) == (0, 0, again.points)
    for name in ("fig1", "fig4"):   # nor does a plain figure command (these got placements)
        figures.make_figure(name, directory, "tiny", client=NOWHERE, progress=False)
        assert same_dataset(figures.load_figure_sweep(name, directory), again.datasets[name])
    assert [f.stat().st_mtime_ns for f in files] == stamps
    assert sorted(directory.rglob("*.h5")) == files


def test_a_plain_figure_reuses_its_siblings_points_in_either_order(tmp_path, client, together):
    _, set_done = together
    shared = [d for d, names in shared_digests().items() if sorted(names) == ["fig2", "fig4"]]
    figures.make_figure("fig2", tmp_path, "tiny", client=client, progress=False)
    before = {d: (tmp_path / "fig2" / POINTS_DIR / f"{d}.h5").stat().st_ino for d in shared}
    figures.make_figure("fig4", tmp_path, "tiny", client=client, progress=False)
    for d in shared:   # the same file: placed, not run again
        assert (tmp_path / "fig4" / POINTS_DIR / f"{d}.h5").stat().st_ino == before[d]
    assert same_dataset(figures.load_figure_sweep("fig4", tmp_path), set_done.datasets["fig4"])
    # the set afterwards runs only what the two lack, and counts fig4's points as there
    done = figures.make_figures(None, tmp_path, "tiny", client=client, progress=False)
    four = len(figures.figure_sweep("fig4", "tiny"))
    two = len(figures.figure_sweep("fig2", "tiny"))
    assert done.present == two + four
    assert done.ran == done.distinct - (two + four - len(shared))
    assert done.reused == 1   # fig1's point, from fig5's run


def test_a_failed_point_counts_as_done_for_every_figure_sharing_it(tmp_path):
    digest = next(d for d, names in shared_digests().items() if sorted(names) == ["fig2", "fig4"])
    source = tmp_path / "fig2" / POINTS_DIR
    source.mkdir(parents=True)
    (source / f"{digest}.error").write_text("RuntimeError: blow-up at step 3")
    (tmp_path / "fig4" / POINTS_DIR).mkdir(parents=True)
    assert place_finished(str(source), str(tmp_path / "fig4" / POINTS_DIR), digest) is True
    placed = tmp_path / "fig4" / POINTS_DIR / f"{digest}.error"
    assert placed.read_text() == "RuntimeError: blow-up at step 3"
    assert placed.stat().st_ino == (source / f"{digest}.error").stat().st_ino
    # the figure's sweep then records the message at that point and runs the rest
    spec = figures.figure_sweep("fig4", "tiny")
    pt = next(p for p in spec.expand() if p.digest == digest)
    ds = sawflow.sweep(spec, tmp_path / "fig4", client=None, progress=False,
                       reuse_from=[tmp_path / "fig2"])
    assert str(ds["error"].sel(pt.assignment).values) == "RuntimeError: blow-up at step 3"
    assert int((ds["error"].values != "").sum()) == 1


def test_placement_copies_where_it_cannot_link_and_leaves_a_running_point_alone(tmp_path,
                                                                              monkeypatch):
    source, target = tmp_path / "a", tmp_path / "b"
    source.mkdir()
    target.mkdir()
    (source / "d1.h5").write_bytes(b"\x89HDF run file")
    (target / "d1.h5.part").write_bytes(b"stale checkpoint")

    def no_link(src, dst):
        raise OSError(18, "Invalid cross-device link")

    monkeypatch.setattr(os, "link", no_link)
    assert place_finished(str(source), str(target), "d1")
    assert (target / "d1.h5").read_bytes() == b"\x89HDF run file"
    assert (target / "d1.h5").stat().st_ino != (source / "d1.h5").stat().st_ino
    assert sorted(os.listdir(target)) == ["d1.h5"]   # no temporary, no lock, no checkpoint
    assert not place_finished(str(source), str(target), "d1")   # already there
    (source / "d2.h5").write_bytes(b"another")
    with locked(str(target / "d2.lock"), wait=True):   # a process is running d2 there
        assert not place_finished(str(source), str(target), "d2")
    assert not (target / "d2.h5").exists()
    assert not place_finished(str(source), str(target), "d3")   # nothing to place


# -- longest first -------------------------------------------------------------------------

def test_point_cost_is_grains_times_steps_times_cycles():
    sc = tiny_hard_scene()   # 10 x 2 grains, f = 0.5 (default), dt = 0.005, 4 + eq cycles
    cycles = sc.measure.cycles + sc.measure.equilibration
    assert point_cost(sc, "soft") == 20 * 400 * cycles
    assert point_cost(sc.replace(**{"drive.frequency": 0.35}), "soft") == 20 * 572 * cycles
    assert point_cost(sc.replace(**{"contact.stiffness_scale": 4.0}), "soft") == \
        20 * 800 * cycles
    assert point_cost(sc.replace(**{H: 4}), "soft") == 40 * 400 * cycles
    assert point_cost(sc, "hard") == pytest.approx(20 * 2.0 * cycles)
    assert point_cost(sc.replace(**{F: 0.25}), "hard") == pytest.approx(20 * 4.0 * cycles)


class RecordingClient:
    """A distributed.Client that records what is submitted to it."""

    def __init__(self, client):
        self._client = client
        self.submitted = []

    def submit(self, *args, **kwargs):
        self.submitted.append((kwargs["key"], kwargs.get("priority")))
        return self._client.submit(*args, **kwargs)

    def cancel(self, futures):
        self._client.cancel(futures)


def test_a_sweep_submits_its_points_longest_first_with_their_cost_as_priority(tmp_path, client):
    spec = Sweep(tiny_hard_scene(), axes={H: [1, 3, 2], F: [0.6, 0.4]}, engine="soft")
    recording = RecordingClient(client)
    ds = sawflow.sweep(spec, tmp_path, client=recording, progress=False)
    assert (ds["error"].values == "").all()
    cost = {f"sawflow-point-soft-{pt.digest}": point_cost(pt.scene, "soft")
            for pt in spec.expand()}
    assert len(recording.submitted) == len(cost)
    assert [p for _, p in recording.submitted] == [int(cost[k]) for k, _ in recording.submitted]
    costs = [cost[k] for k, _ in recording.submitted]
    assert costs == sorted(costs, reverse=True) and len(set(costs)) == len(costs)


def test_one_worker_runs_the_pool_largest_first(tmp_path):
    from distributed import Client, LocalCluster

    spec = Sweep(tiny_hard_scene(), axes={H: [1, 4, 2, 3]}, engine="soft")
    directory, points_dir = sweeps._prepare(spec, tmp_path)
    jobs = [sweeps.PointJob(pt, "soft", points_dir, pt.label()) for pt in spec.expand()]
    order = []
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=40) as cluster, Client(cluster) as c:
        sweeps.run_jobs(c, jobs, 60.0, sweeps._NoBar(), False, {}, {},
                        lambda job, status: order.append((job.point.assignment[H], status)))
    assert order == [(4, "ran"), (3, "ran"), (2, "ran"), (1, "ran")]


# -- the walls' work in sweep datasets -----------------------------------------------------

FLOOR = {"base.kind": "none", "box.width": 20.0, "grains.columns": 20, "grains.layers": 2,
         "measure.cycles": 4, "measure.blocks": 2}


def test_the_walls_work_is_in_the_dataset_and_nan_for_files_without_it(tmp_path, client):
    scene = sawflow.Scene().replace(**FLOOR)
    spec = Sweep(scene, axes={F: [0.5, 0.6]}, engine="soft")
    ds = sawflow.sweep(spec, tmp_path, client=client, progress=False)
    assert ds["work_walls"].attrs["units"] == "eps"
    assert "NaN for run files older" in ds["work_walls"].attrs["long_name"]
    for pt in spec.expand():
        plain = sawflow.run(pt.scene, progress=False)
        n = len(plain.diameters)
        value = float(ds["work_walls"].sel(pt.assignment))
        assert value == float(np.mean(plain.energy["work_walls"])) / n
        assert value != 0.0 and math.isfinite(value)
    # a run file from before the walls' work: NaN there, the other point keeps its value
    first = spec.expand()[0]
    path = tmp_path / POINTS_DIR / f"{first.digest}.h5"
    old = sawflow.load(path)
    os.remove(path)
    write_result(old, path)
    with h5py.File(path, "a") as f:
        del f["cycles/energy/work_walls"]
        del f.attrs[DIGEST_ATTR]
    again = sawflow.sweep(spec, tmp_path, client=NOWHERE, progress=False)
    assert math.isnan(float(again["work_walls"].sel(first.assignment)))
    assert float(again["flow"].sel(first.assignment)) == float(ds["flow"].sel(first.assignment))
    second = spec.expand()[1]
    assert float(again["work_walls"].sel(second.assignment)) == \
        float(ds["work_walls"].sel(second.assignment))


def test_hard_engine_points_have_no_walls_work(tmp_path, client):
    spec = Sweep(sawflow.Scene().replace(**FLOOR), axes={F: [0.5]}, engine="hard")
    ds = sawflow.sweep(spec, tmp_path, client=client, progress=False)
    assert float(ds["work_walls"].values[0]) == 0.0


# -- the command line ----------------------------------------------------------------------

def test_cli_figure_all(together, tmp_path):
    directory, done = together
    run = cli("figure", "all", "-d", directory, "--preset", "tiny", "--no-progress",
              "--scheduler", NOWHERE)
    assert run.returncode == 0, run.stderr
    for name in figures.FIGURES:
        assert f"{name}: {len(figures.figure_sweep(name, 'tiny'))} points, 0 failed; wrote " \
               f"{directory / name}.png" in run.stdout
    assert (f"all (tiny preset): 6 figures, {done.points} figure points = {done.distinct} "
            f"distinct: 0 run now, 0 reused from another figure, {done.points} already there; "
            "0 failed;") in run.stdout
    refused = cli("figure", "all", "-d", tmp_path, "-o", tmp_path / "x.png")
    assert refused.returncode == 2 and "-o names the file of one figure" in refused.stderr
    assert not list(tmp_path.iterdir())
    assert "or all" in cli("figure", "fig9", "-d", tmp_path).stderr
    assert "sibling figure" in cli("figure", "--help").stdout
