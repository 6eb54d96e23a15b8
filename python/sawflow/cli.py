"""The ``sawflow`` command line (also ``python -m sawflow``).

    sawflow run SCENE.toml [-o RUN.h5] [--engine soft|hard] [--preset fast|paper|accurate]
                [--set key=value ...] [--force]
                [--checkpoint-every N] [--frames-every N] [--no-progress]
                (default output: SCENE.h5 in the current directory)
    sawflow run -o RUN.h5 --resume          (continues RUN.h5.part with its own scene)
    sawflow info RUN.h5                     (what a run file holds)
    sawflow plot RUN.h5 [RUN2.h5 ...] [-o FIG.png] [--kind profile|snapshot|energy|movie]
                 [--fps F] [--force]
                (several runs: profiles overlaid; default output RUN_<kind>.png, for a movie
                 RUN_movie.gif, beside the (first) run file; .mp4 where ffmpeg is installed)
    sawflow demo [-o DIR] [--cycles N]
    sawflow scene [-o FILE] [--reference]   (the default scene, a comment per key)
    sawflow --version
    sawflow sweep SWEEP.toml -d DIR [--preset fast|paper|accurate] [--set key=value ...]
                  [--scheduler ADDRESS]
                  [--checkpoint-seconds S] [--no-progress]
    sawflow figure fig1..fig6 -d DIR [--preset paper|quick] [-o FIG.png] [--scheduler ADDRESS]
                   [--no-progress]
    sawflow figure all -d DIR [--preset paper|quick] [--scheduler ADDRESS] [--no-progress]
                   (the six figures' points as one pool, each shared point once)
    sawflow report -d DIR [-o REPORT.md] [--validation PATH ...]

``--preset NAME`` sets the keys of a named protocol (sawflow.scene.PRESETS: ``paper`` is Levanon
& Rapaport's, ``fast`` and ``accurate`` change dt, cycles, blocks and equilibration only) over the
scene file's values; ``--set`` overrides both. In a sweep a swept key keeps its axis values.

Messages of the library (logger "sawflow": a run's setup summary, warnings such as top-wall
hits) are printed on stderr as ``sawflow: <message>`` / ``sawflow: warning: <message>``;
``--quiet`` keeps the warnings only (so does a run's ``--no-progress`` for its summary),
``--verbose`` adds debugging detail.

Errors print ``sawflow: error: <message>`` and exit with status 2 for bad input (scene, options,
files) or 1 when a run fails (e.g. a numerical blow-up); nothing is written then. A sweep
whose points partly failed writes its dataset, lists the failures and exits with status 1.
"""

import argparse
import logging
import os
import sys
import time

__all__ = ["main"]

BAD_INPUT = 2
RUN_FAILED = 1
PLOT_KINDS = ("profile", "snapshot", "energy", "movie")


class _InputError(Exception):
    """Bad input detected before the run starts (exit status 2)."""


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="sawflow",
        description="Granular layers on a vertically vibrated sawtooth base "
                    "(Levanon & Rapaport, PRE 64, 011304 (2001)).")
    from sawflow import __version__

    p.add_argument("--version", action="version", version=f"sawflow {__version__}")
    p.add_argument("-q", "--quiet", action="store_true",
                   help="print warnings and errors only (no run summary)")
    p.add_argument("-v", "--verbose", action="store_true", help="print debugging messages too")
    sub = p.add_subparsers(dest="command", required=True,
                           metavar="{run,info,plot,demo,scene,sweep,figure,report}")

    c = sub.add_parser("scene", help="print (or write) the default scene, a comment per key")
    c.add_argument("-o", "--output", default=None, metavar="FILE",
                   help="write it to FILE (default: print it)")
    c.add_argument("--reference", action="store_true",
                   help="the whole reference (docs/reference.md) instead of the template")
    c.add_argument("--force", action="store_true", help="write over an existing FILE")

    r = sub.add_parser("run", help="run a scene and write its HDF5 run file")
    r.add_argument("scene", nargs="?", default=None,
                   help="scene TOML file (with --resume it may be left out: the checkpoint "
                        "holds the scene)")
    r.add_argument("-o", "--output", default=None,
                   help="run file to write (HDF5; default: the scene file's name with .h5, in "
                        "the current directory; needed with --resume alone)")
    r.add_argument("--engine", choices=["soft", "hard"], default=None,
                   help="soft (default) or hard; a resumed run takes the checkpoint's")
    _preset_option(r)
    r.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scene field, e.g. --set base.teeth=20 (repeatable; over "
                        "--preset too)")
    r.add_argument("--checkpoint-every", type=int, default=None, metavar="N",
                   help="write OUTPUT.part every N measured cycles")
    r.add_argument("--resume", action="store_true", help="continue from OUTPUT.part")
    r.add_argument("--frames-every", type=int, default=None, metavar="N",
                   help="store a configuration every N measured cycles (a resumed run keeps "
                        "the checkpoint's)")
    r.add_argument("--threads", type=int, default=None, metavar="N",
                   help="threads of the soft engine (default: the cores other processes leave idle; at most one per 2048 grains; the result is "
                        "the same bit for bit); the hard engine runs on 1")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.add_argument("--force", action="store_true",
                   help="write over an existing OUTPUT, or discard its unfinished checkpoint "
                        "OUTPUT.part (refused without it)")

    i = sub.add_parser("info", help="print what a run file holds")
    i.add_argument("run", help="run file (HDF5)")

    q = sub.add_parser("plot", help="plot run files (profiles overlaid), or animate one")
    q.add_argument("run", nargs="+", help="run file(s) (HDF5); several only with --kind profile")
    q.add_argument("-o", "--output", default=None,
                   help="figure file (png, pdf, svg; a movie .gif or .mp4); default "
                        "RUN_<kind>.png (RUN_movie.gif) beside the first run file")
    q.add_argument("--kind", choices=PLOT_KINDS, default="profile")
    q.add_argument("--fps", type=float, default=10.0,
                   help="movie frames per second (default 10; one movie frame per stored frame)")
    q.add_argument("--force", action="store_true", help="write over an existing figure file")

    d = sub.add_parser("demo", help="h = 8, s = 20, f = 0.5: run, plot and print the profile")
    d.add_argument("-o", "--output", default="sawflow-demo", metavar="DIR",
                   help="directory for demo.h5 and the figures (default ./sawflow-demo)")
    d.add_argument("--cycles", type=int, default=200, help="measured cycles (default 200)")
    d.add_argument("--no-progress", action="store_true", help="no progress bar")

    w = sub.add_parser("sweep", help="run a parameter sweep on Dask (one run file per point)")
    w.add_argument("spec", help="sweep TOML file ([sweep] with engine and [sweep.axes] or "
                                "[[sweep.points]], and the base scene)")
    w.add_argument("-d", "--directory", required=True, metavar="DIR",
                   help="sweep directory: run files of the points, sweep.toml, sweep.nc")
    _preset_option(w)
    w.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a field of the base scene, e.g. --set grains.layers=8 (over "
                        "--preset too)")
    w.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="a running Dask scheduler (e.g. tcp://host:8786); default: a local "
                        "cluster of one single-threaded worker per core")
    w.add_argument("--checkpoint-seconds", type=float, default=None, metavar="S",
                   help="each running point writes its checkpoint every S seconds of wall "
                        "time (default 60; 0: after every cycle)")
    w.add_argument("--no-progress", action="store_true",
                   help="no progress bar and no per-point lines")
    _figure_parsers(sub)
    return p


def _preset_option(parser) -> None:
    from sawflow.scene import PRESETS

    parser.add_argument("--preset", choices=list(PRESETS), default=None,
                        help="a named protocol over the scene's values: fast (soft.dt %(fast)s, "
                             "%(fast_c)s cycles), paper (the paper's: dt 0.005, 1000 cycles, 10 "
                             "blocks, WCA, gamma 5), accurate (soft.dt %(acc)s, %(acc_c)s "
                             "cycles); README, Presets" % {
                                 "fast": PRESETS["fast"]["soft.dt"],
                                 "fast_c": PRESETS["fast"]["measure.cycles"],
                                 "acc": PRESETS["accurate"]["soft.dt"],
                                 "acc_c": PRESETS["accurate"]["measure.cycles"]})


def _with_preset(args, changes: dict, swept=()) -> dict:
    """The --preset keys (those not swept) under the --set ``changes``: --set wins."""
    from sawflow.scene import preset_keys

    if getattr(args, "preset", None) is None:
        return changes
    keys = {k: v for k, v in preset_keys(args.preset).items() if k not in swept}
    return {**keys, **changes}


def _overrides(texts) -> dict:
    from sawflow.scene import parse_assignment

    changes = {}
    for text in texts:
        try:
            key, value = parse_assignment(text)
        except ValueError as exc:
            raise _InputError(str(exc)) from None
        changes[key] = value
    return changes


def _read_toml(loader, path: str, what: str):
    """``loader(path)`` (Scene.from_toml, Sweep.from_toml), its failures as bad input naming the
    file."""
    try:
        return loader(path)
    except FileNotFoundError:
        raise _InputError(f"{path}: no such {what} file") from None
    except OSError as exc:
        raise _InputError(f"{path}: {exc.strerror or exc}") from None
    except ValueError as exc:   # includes tomllib.TOMLDecodeError
        raise _InputError(f"{path}: {exc}") from None


def _scene_for_run(args):
    from sawflow.scene import Scene

    scene = _read_toml(Scene.from_toml, args.scene, "scene")
    try:
        return scene.replace(**_with_preset(args, _overrides(args.overrides))).validate()
    except ValueError as exc:
        raise _InputError(str(exc)) from None


def _resume_scene(args):
    """The scene of a resumed run without a scene file: the checkpoint's, with the --set
    overrides applied (a resume refuses them unless they leave it unchanged)."""
    from sawflow import io

    part = args.output + ".part"
    if not os.path.exists(part):
        return None    # sawflow.run says there is no checkpoint
    try:
        stored = io.read_partial(part)["scene"]
        return stored.replace(**_with_preset(args, _overrides(args.overrides))).validate()
    except ValueError as exc:
        raise _InputError(str(exc)) from None


def _cmd_run(args) -> int:
    if args.output is None:
        if args.scene is None:
            raise _InputError("-o RUN.h5 is needed when no scene file is given (--resume "
                              "continues RUN.h5.part)")
        args.output = os.path.splitext(os.path.basename(args.scene))[0] + ".h5"
    if args.scene is None:
        if not args.resume:
            raise _InputError("a scene file is needed (only --resume may leave it out)")
        scene = _resume_scene(args)
    else:
        scene = _scene_for_run(args)
    for name in ("checkpoint_every", "frames_every"):
        if getattr(args, name) is not None and getattr(args, name) < 0:
            raise _InputError(f"--{name.replace('_', '-')} = {getattr(args, name)}: "
                              "expected an integer >= 0")
    result = _guarded_run(scene, engine=args.engine, output=args.output,
                          progress=not args.no_progress, checkpoint_every=args.checkpoint_every,
                          resume=args.resume, frames_every=args.frames_every,
                          overwrite=args.force, threads=args.threads)
    print(f"flow = {result.flow:.6g} ± {result.flow_err:.2g} over "
          f"{len(result.cycles['flow'])} cycles ({result.engine} engine, "
          f"{result.wall_seconds:.1f} s); wrote {args.output}")
    return 0


def _guarded_run(scene, engine=None, output=None, progress=True, checkpoint_every=None,
                 resume=False, frames_every=None, overwrite=False, threads=None):
    """Run; errors found before the engine starts (sawflow.run._prepare: the scene, the
    options, the engine's own checks such as the time-step limit) are bad input, errors after
    that are run failures."""
    from sawflow.run import _execute, _prepare

    try:
        plan = _prepare(scene, engine, output, progress, checkpoint_every, resume,
                        frames_every, None, overwrite=overwrite, threads=threads)
    except ValueError as exc:
        raise _InputError(str(exc)) from None
    return _execute(plan)


def _load_run(path: str):
    from sawflow.io import load

    try:
        return load(path)
    except FileNotFoundError:
        raise _InputError(f"{path}: no such run file") from None
    except OSError as exc:
        raise _InputError(f"{path}: {exc.strerror or exc}") from None
    except ValueError as exc:
        raise _InputError(str(exc)) from None


def _default_plot_output(runs, kind: str) -> str:
    """RUN_<kind>.png beside the first run file (a movie: RUN_movie.gif); several runs:
    A_vs_B_profile.png."""
    stems = [os.path.splitext(os.path.basename(r))[0] for r in runs]
    ext = "gif" if kind == "movie" else "png"
    return os.path.join(os.path.dirname(runs[0]), f"{'_vs_'.join(stems)}_{kind}.{ext}")


def _cmd_plot(args) -> int:
    from sawflow import plots

    if len(args.run) > 1 and args.kind != "profile":
        raise _InputError(f"--kind {args.kind} takes one run file, got {len(args.run)} "
                          "(only profiles are overlaid)")
    output = args.output or _default_plot_output(args.run, args.kind)
    if args.kind == "movie":
        ext = os.path.splitext(output)[1].lstrip(".").lower()
        formats = plots.movie_formats()
        if ext not in formats:
            raise _InputError(f"-o {output}: a movie is .gif or .mp4, not "
                              f"{ext or 'no extension'!r}")
        if not formats[ext]:
            raise _InputError(f"-o {output}: .{ext} needs the ffmpeg program, which is not "
                              "installed here; write a .gif instead")
        if not (args.fps > 0 and args.fps < float("inf")):
            raise _InputError(f"--fps {args.fps}: expected a number of frames per second > 0")
    results = [_load_run(r) for r in args.run]
    _check_parent(output)
    _check_new(output, args.force)
    if args.kind == "movie":
        n = plots.save_movie(results[0], output, fps=args.fps)
        print(f"wrote {output} ({n} frames)")
        return 0
    if len(results) > 1:
        labels = [f"{os.path.basename(r)}: {plots._label(res)}"
                  for r, res in zip(args.run, results)]
        fig = plots.plot_profiles(results, labels)
    else:
        fig = {"profile": plots.plot_profile, "snapshot": plots.plot_snapshot,
               "energy": plots.plot_energy}[args.kind](results[0])
    plots.save_figure(fig, output)
    print(f"wrote {output}")
    return 0


def info_text(path: str) -> str:
    """What ``sawflow info`` prints: provenance, scene digest, engine, cycles, flow ± error,
    the profile table and the statistics of a run file."""
    import hashlib

    import numpy as np

    from sawflow.sweeps import point_digest

    r = _load_run(path)
    s = r.scene
    p = r.provenance
    n_cycles = len(r.cycles["flow"])
    n = len(r.frames.diameters)
    written = f"layout {p.get('layout_version', '?')}, sawflow {r.sawflow_version or '?'}"
    if "created" in p:
        written += f", written {p['created']} on {p.get('host', '?')}"
    lines = [
        f"{path}: sawflow run file ({written})",
        f"  command     {p['command_line']}" if "command_line" in p else None,
        f"  scene       sha256 {hashlib.sha256(s.to_toml().encode()).hexdigest()[:16]} "
        f"(sweep point {point_digest(s, r.engine)}); h = {s.grains.layers}, "
        + (f"s = {s.base.teeth}" if s.base.kind == "sawtooth" else f"base {s.base.kind}")
        + f", f = {s.drive.frequency:g}, A = {s.drive.amplitude:g}, "
          f"box {s.box.width:g} x {s.box.height:g}",
        f"  engine      {r.engine}, {n} grains",
        f"  cycles      {n_cycles} measured after {s.measure.equilibration} of equilibration, "
        f"{r.blocks_used} blocks; {len(r.frames.time)} frames"
        + ("" if r.frames.velocities is not None else " (positions only)")
        + f"; wall {r.wall_seconds:.1f} s",
        f"  flow        {r.flow:+.6g} ± {r.flow_err:.2g} d/tau",
        f"  top wall    {int(np.sum(r.cycles['top_wall_hits']))} hits",
        f"  checkpoint  {'final engine state stored' if r.checkpoint is not None else 'none'}",
        "  profile (z in d, v and err in d/tau, count: mean members per cycle):",
        *("    " + line for line in r.profile.table().splitlines()),
        "  statistics:" if r.statistics else "  statistics: none stored",
        *(f"    {k:<20} {v:.6g}" if isinstance(v, float) else f"    {k:<20} {v}"
          for k, v in r.statistics.items()),
    ]
    return "\n".join(line for line in lines if line is not None) + "\n"


def _cmd_info(args) -> int:
    sys.stdout.write(info_text(args.run))
    return 0


def _check_new(path: str, force: bool) -> None:
    if os.path.exists(path) and not force:
        raise _InputError(f"{path} exists; refusing to write over it (--force replaces it)")


def _check_parent(path: str) -> None:
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        raise _InputError(f"{path}: directory {parent} does not exist")


def _cmd_scene(args) -> int:
    from sawflow import docs
    from sawflow.io import replace_atomically

    text = docs.reference_markdown() if args.reference else docs.scene_template()
    if args.output is None:
        sys.stdout.write(text)
        return 0
    _check_parent(args.output)
    _check_new(args.output, args.force)
    replace_atomically(args.output, lambda tmp: _write_text(tmp, text))
    print(f"wrote {args.output}")
    return 0


def _write_text(path: str, text: str) -> None:
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(text)


def demo_scene(cycles: int = 200):
    """The demo: h = 8 layers, s = 20 teeth, f = 0.5, 10 blocks."""
    from sawflow.scene import Scene

    return Scene().replace(**{"grains.layers": 8, "base.teeth": 20, "drive.frequency": 0.5,
                              "measure.cycles": cycles, "measure.blocks": min(10, max(cycles, 1))})


def _cmd_demo(args) -> int:
    from sawflow import plots

    if args.cycles < 1:
        raise _InputError(f"--cycles = {args.cycles}: expected an integer >= 1")
    try:
        scene = demo_scene(args.cycles).validate()
    except ValueError as exc:
        raise _InputError(str(exc)) from None
    out = args.output
    if os.path.exists(out) and not os.path.isdir(out):
        raise _InputError(f"{out} exists and is not a directory")
    os.makedirs(out, exist_ok=True)
    h5 = os.path.join(out, "demo.h5")
    print(f"sawflow demo: h = 8, s = 20, f = 0.5, {args.cycles} cycles -> {out}")
    # The demo's directory is its own: a rerun rewrites demo.h5 and its figures.
    result = _guarded_run(scene, output=h5, progress=not args.no_progress, overwrite=True)
    plots.save_figure(plots.plot_profile(result), os.path.join(out, "demo_profile.png"))
    plots.save_figure(plots.plot_snapshot(result), os.path.join(out, "demo_snapshot.png"))
    print(f"flow = {result.flow:.5g} ± {result.flow_err:.2g}  "
          f"({result.blocks_used} blocks, {result.wall_seconds:.1f} s)")
    print(result.profile.table())
    print(f"wrote {h5}, demo_profile.png, demo_snapshot.png")
    return 0


def _cmd_sweep(args) -> int:
    from sawflow.sweeps import CHECKPOINT_SECONDS, Sweep, sweep

    spec = _read_toml(Sweep.from_toml, args.spec, "sweep")
    try:
        spec = spec.replace_scene(**_with_preset(args, _overrides(args.overrides), spec.keys))
    except ValueError as exc:
        raise _InputError(str(exc)) from None
    if os.path.exists(args.directory) and not os.path.isdir(args.directory):
        raise _InputError(f"{args.directory} exists and is not a directory")
    seconds = CHECKPOINT_SECONDS if args.checkpoint_seconds is None else args.checkpoint_seconds
    if not seconds >= 0:
        raise _InputError(f"--checkpoint-seconds = {seconds}: expected a number of seconds >= 0")
    started = time.perf_counter()
    ds = sweep(spec, args.directory, client=args.scheduler, progress=not args.no_progress,
               checkpoint_seconds=seconds)
    errors = ds["error"].values.ravel()
    failed = [i for i, e in enumerate(errors) if e]
    print(f"{len(errors)} points ({spec.engine} engine), {len(failed)} failed, "
          f"{time.perf_counter() - started:.1f} s; wrote "
          f"{os.path.join(args.directory, 'sweep.nc')}")
    if failed:
        points = spec.expand()
        for i in failed:
            print(f"  failed: {points[i].label()}: {errors[i]}", file=sys.stderr)
        return RUN_FAILED
    return 0


# -- sawflow figure / sawflow report (the paper's figures: sawflow.figures, sawflow.report) --

def _figure_parsers(sub) -> None:
    g = sub.add_parser(
        "figure", help="run (or reuse) a figure's sweep in DIR/NAME and draw it",
        description="Run (or reuse) a figure's sweep in DIR/NAME and draw it to DIR/NAME.png. "
                    "A point finished in a sibling figure's directory under DIR (figures share "
                    "points) is hard-linked or copied in, not run again, so the order of the "
                    "commands does not matter. NAME 'all' runs every figure's points as one "
                    "pool, each distinct point once and longest first, places each into every "
                    "figure directory that needs it (each as 'sawflow figure NAME' would leave "
                    "it) and draws all six.")
    g.add_argument("name", metavar="NAME",
                   help="fig1 ... fig6 (Levanon & Rapaport 2001), or all")
    g.add_argument("-d", "--directory", required=True, metavar="DIR",
                   help="figures directory: the sweep goes to DIR/NAME, the figure to DIR/NAME.png")
    g.add_argument("--preset", default="quick", metavar="PRESET",
                   help="paper (1000 cycles, 10 blocks, fine grids) or quick (coarse, a few "
                        "minutes for all six; default); tiny is for tests")
    g.add_argument("-o", "--output", default=None, metavar="FIG.png",
                   help="figure file (png, pdf, svg; default DIR/NAME.png); not with all")
    g.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="a running Dask scheduler; default: a local cluster, one worker per core")
    g.add_argument("--no-progress", action="store_true",
                   help="no progress bar and no per-point lines")

    t = sub.add_parser("report", help="the validation report of the figures' sweeps in DIR")
    t.add_argument("-d", "--directory", required=True, metavar="DIR", help="figures directory")
    t.add_argument("-o", "--output", default=None, metavar="REPORT.md",
                   help="Markdown report (default DIR/report.md); its PNGs are written beside it")
    t.add_argument("--validation", nargs="+", default=[], metavar="PATH",
                   help="cross-validation results to include besides those in DIR: a "
                        "directory holding validation/<study>.py output (OUT/<study>.json, "
                        "also looked for one level below) or such a file")


def _cmd_figure(args) -> int:
    from sawflow import figures

    if args.name not in figures.FIGURES and args.name != "all":
        raise _InputError(f"figure {args.name!r}: expected one of {', '.join(figures.FIGURES)} "
                          "or all")
    if args.preset not in figures.PRESETS:
        raise _InputError(f"--preset {args.preset!r}: expected one of "
                          f"{', '.join(figures.PRESETS)}")
    if os.path.exists(args.directory) and not os.path.isdir(args.directory):
        raise _InputError(f"{args.directory} exists and is not a directory")
    if args.name == "all":
        return _figure_all(args)
    if args.output is not None:
        _check_parent(args.output)
    started = time.perf_counter()
    output = figures.make_figure(args.name, args.directory, preset=args.preset,
                                 output=args.output, client=args.scheduler,
                                 progress=not args.no_progress)
    ds = figures.load_figure_sweep(args.name, args.directory)
    errors = [str(e) for e in ds["error"].values.ravel()]
    failed = [e for e in errors if e]
    print(f"{args.name}: {len(errors)} points ({ds.attrs.get('engine', '?')} engine, "
          f"{args.preset} preset), {len(failed)} failed, {time.perf_counter() - started:.1f} s; "
          f"wrote {output}")
    for e in failed:
        print(f"  failed point: {e}", file=sys.stderr)
    return RUN_FAILED if failed else 0


def _figure_all(args) -> int:
    from sawflow import figures

    if args.output is not None:
        raise _InputError(f"-o {args.output}: 'figure all' writes each figure to DIR/NAME.png; "
                          "-o names the file of one figure")
    done = figures.make_figures(None, args.directory, preset=args.preset, client=args.scheduler,
                                progress=not args.no_progress)
    for name, ds in done.datasets.items():
        errors = [str(e) for e in ds["error"].values.ravel()]
        failed = [e for e in errors if e]
        wrote = (f"wrote {done.outputs[name]}" if name in done.outputs
                 else f"not drawn: {done.draw_errors[name]}")
        print(f"{name}: {len(errors)} points, {len(failed)} failed; {wrote}")
        for e in failed:
            print(f"  {name}: failed point: {e}", file=sys.stderr)
    print(f"all ({args.preset} preset): {done.summary()}")
    return RUN_FAILED if done.failed or done.draw_errors else 0


def _cmd_report(args) -> int:
    from sawflow import report

    if not os.path.isdir(args.directory):
        raise _InputError(f"{args.directory}: no such directory")
    if args.output is not None:
        _check_parent(args.output)
    try:
        path = report.build_report(args.directory, args.output, args.validation)
    except ValueError as exc:
        raise _InputError(str(exc)) from None
    print(f"wrote {path}")
    return 0


class _Formatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        level = "" if record.levelno <= logging.INFO else f"{record.levelname.lower()}: "
        return f"sawflow: {level}{record.getMessage()}"


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    # A stderr handler on the "sawflow" logger for the duration of the command (main() may be
    # called in-process: the logger is left as it was found).
    logger = logging.getLogger("sawflow")
    level = logging.DEBUG if args.verbose else logging.WARNING if args.quiet else logging.INFO
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(_Formatter())
    handler.setLevel(level)
    old_level = logger.level
    logger.addHandler(handler)
    logger.setLevel(level)
    try:
        return _main(args)
    finally:
        logger.removeHandler(handler)
        logger.setLevel(old_level)


def _main(args) -> int:
    command = {"run": _cmd_run, "info": _cmd_info, "plot": _cmd_plot, "demo": _cmd_demo, "scene": _cmd_scene,
               "sweep": _cmd_sweep, "figure": _cmd_figure, "report": _cmd_report}[args.command]
    try:
        return command(args)
    except _InputError as exc:
        print(f"sawflow: error: {exc}", file=sys.stderr)
        return BAD_INPUT
    except (RuntimeError, ValueError, OSError) as exc:
        print(f"sawflow: error: {exc}", file=sys.stderr)
        return RUN_FAILED
    except KeyboardInterrupt:
        print("sawflow: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
