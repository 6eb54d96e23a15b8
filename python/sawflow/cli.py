"""The ``sawflow`` command line (also ``python -m sawflow``).

    sawflow run SCENE.toml -o RUN.h5 [--engine soft|hard] [--set key=value ...] [--force]
                [--checkpoint-every N] [--frames-every N] [--no-progress]
    sawflow run -o RUN.h5 --resume          (continues RUN.h5.part with its own scene)
    sawflow plot RUN.h5 -o FIG.png [--kind profile|snapshot|energy] [--force]
    sawflow demo [-o DIR] [--cycles N]
    sawflow scene [-o FILE] [--reference]   (the default scene, a comment per key)
    sawflow --version
    sawflow sweep SWEEP.toml -d DIR [--set key=value ...] [--scheduler ADDRESS]
                  [--checkpoint-seconds S] [--no-progress]
    sawflow figure fig1..fig6 -d DIR [--preset paper|quick] [-o FIG.png] [--scheduler ADDRESS]
                   [--no-progress]
    sawflow report -d DIR [-o REPORT.md]

Errors print ``sawflow: error: <message>`` and exit with status 2 for bad input (scene, options,
files) or 1 when a run fails (e.g. a numerical blow-up); nothing is written then. A sweep
whose points partly failed writes its dataset, lists the failures and exits with status 1.
"""

import argparse
import os
import sys
import time

__all__ = ["main"]

BAD_INPUT = 2
RUN_FAILED = 1


class _InputError(Exception):
    """Bad input detected before the run starts (exit status 2)."""


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="sawflow",
        description="Granular layers on a vertically vibrated sawtooth base "
                    "(Levanon & Rapaport, PRE 64, 011304 (2001)).")
    from sawflow import __version__

    p.add_argument("--version", action="version", version=f"sawflow {__version__}")
    sub = p.add_subparsers(dest="command", required=True,
                           metavar="{run,plot,demo,scene,sweep,figure,report}")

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
    r.add_argument("-o", "--output", required=True, help="run file to write (HDF5)")
    r.add_argument("--engine", choices=["soft", "hard"], default=None,
                   help="soft (default) or hard; a resumed run takes the checkpoint's")
    r.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scene field, e.g. --set base.teeth=20 (repeatable)")
    r.add_argument("--checkpoint-every", type=int, default=None, metavar="N",
                   help="write OUTPUT.part every N measured cycles")
    r.add_argument("--resume", action="store_true", help="continue from OUTPUT.part")
    r.add_argument("--frames-every", type=int, default=None, metavar="N",
                   help="store a configuration every N measured cycles (a resumed run keeps "
                        "the checkpoint's)")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.add_argument("--force", action="store_true",
                   help="write over an existing OUTPUT, or discard its unfinished checkpoint "
                        "OUTPUT.part (refused without it)")

    q = sub.add_parser("plot", help="plot a run file")
    q.add_argument("run", help="run file (HDF5)")
    q.add_argument("-o", "--output", required=True, help="figure file (png, pdf, svg)")
    q.add_argument("--kind", choices=["profile", "snapshot", "energy"], default="profile")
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
    w.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a field of the base scene, e.g. --set grains.layers=8")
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
        return scene.replace(**_overrides(args.overrides)).validate()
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
        return stored.replace(**_overrides(args.overrides)).validate()
    except ValueError as exc:
        raise _InputError(str(exc)) from None


def _cmd_run(args) -> int:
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
                          overwrite=args.force)
    print(f"flow = {result.flow:.6g} ± {result.flow_err:.2g} over "
          f"{len(result.cycles['flow'])} cycles ({result.engine} engine, "
          f"{result.wall_seconds:.1f} s); wrote {args.output}")
    return 0


def _guarded_run(scene, engine=None, output=None, progress=True, checkpoint_every=None,
                 resume=False, frames_every=None, overwrite=False):
    """Run; errors found before the engine starts (sawflow.run._prepare: the scene, the
    options, the engine's own checks such as the time-step limit) are bad input, errors after
    that are run failures."""
    from sawflow.run import _execute, _prepare

    try:
        plan = _prepare(scene, engine, output, progress, checkpoint_every, resume,
                        frames_every, None, overwrite=overwrite)
    except ValueError as exc:
        raise _InputError(str(exc)) from None
    return _execute(plan)


def _cmd_plot(args) -> int:
    from sawflow import plots
    from sawflow.io import load

    try:
        result = load(args.run)
    except FileNotFoundError:
        raise _InputError(f"{args.run}: no such run file") from None
    except ValueError as exc:
        raise _InputError(str(exc)) from None
    _check_parent(args.output)
    _check_new(args.output, args.force)
    fig = {"profile": plots.plot_profile, "snapshot": plots.plot_snapshot,
           "energy": plots.plot_energy}[args.kind](result)
    plots.save_figure(fig, args.output)
    print(f"wrote {args.output}")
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
        spec = spec.replace_scene(**_overrides(args.overrides))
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
    g = sub.add_parser("figure", help="run (or reuse) a figure's sweep in DIR/NAME and draw it")
    g.add_argument("name", metavar="NAME", help="fig1 ... fig6 (Levanon & Rapaport 2001)")
    g.add_argument("-d", "--directory", required=True, metavar="DIR",
                   help="figures directory: the sweep goes to DIR/NAME, the figure to DIR/NAME.png")
    g.add_argument("--preset", default="quick", metavar="PRESET",
                   help="paper (1000 cycles, 10 blocks, fine grids) or quick (coarse, a few "
                        "minutes for all six; default); tiny is for tests")
    g.add_argument("-o", "--output", default=None, metavar="FIG.png",
                   help="figure file (png, pdf, svg; default DIR/NAME.png)")
    g.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="a running Dask scheduler; default: a local cluster, one worker per core")
    g.add_argument("--no-progress", action="store_true",
                   help="no progress bar and no per-point lines")

    t = sub.add_parser("report", help="the validation report of the figures' sweeps in DIR")
    t.add_argument("-d", "--directory", required=True, metavar="DIR", help="figures directory")
    t.add_argument("-o", "--output", default=None, metavar="REPORT.md",
                   help="Markdown report (default DIR/report.md); its PNGs are written beside it")


def _cmd_figure(args) -> int:
    from sawflow import figures

    if args.name not in figures.FIGURES:
        raise _InputError(f"figure {args.name!r}: expected one of {', '.join(figures.FIGURES)}")
    if args.preset not in figures.PRESETS:
        raise _InputError(f"--preset {args.preset!r}: expected one of "
                          f"{', '.join(figures.PRESETS)}")
    if os.path.exists(args.directory) and not os.path.isdir(args.directory):
        raise _InputError(f"{args.directory} exists and is not a directory")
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


def _cmd_report(args) -> int:
    from sawflow import report

    if not os.path.isdir(args.directory):
        raise _InputError(f"{args.directory}: no such directory")
    if args.output is not None:
        _check_parent(args.output)
    try:
        path = report.build_report(args.directory, args.output)
    except ValueError as exc:
        raise _InputError(str(exc)) from None
    print(f"wrote {path}")
    return 0


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    command = {"run": _cmd_run, "plot": _cmd_plot, "demo": _cmd_demo, "scene": _cmd_scene,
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
