"""Figures of a run (matplotlib, Agg canvas; no pyplot state, nothing is shown).

plot_profile   stratified v(z) with error bars (Levanon & Rapaport 2001, Fig. 5)
plot_profiles  several runs' profiles overlaid, with a legend
plot_snapshot  grains, the base at its stored offset and one arrow per stratum (their Fig. 1)
plot_energy    the per-cycle energy ledger and its closure residual
save_figure    write a figure atomically (temporary name, then os.replace)
save_movie     the stored frames animated, base and stratum arrows (their Fig. 1, moving): GIF by
               matplotlib's PillowWriter, MP4 by its FFMpegWriter where ffmpeg is installed
"""

import os

import numpy as np
from matplotlib.animation import FFMpegWriter, PillowWriter
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import EllipseCollection
from matplotlib.figure import Figure

from sawflow.io import replace_atomically
from sawflow.result import Result

__all__ = ["plot_profile", "plot_profiles", "plot_snapshot", "plot_energy", "save_figure",
           "save_movie", "movie_formats", "new_figure"]


def new_figure(**kw) -> Figure:
    """A matplotlib Figure on an Agg canvas (no pyplot state)."""
    fig = Figure(**kw)
    FigureCanvasAgg(fig)
    return fig


def _label(result: Result) -> str:
    s = result.scene
    base = (f"s = {s.base.teeth}" if s.base.kind == "sawtooth" else f"base {s.base.kind}")
    return f"h = {s.grains.layers}, {base}, f = {s.drive.frequency:g}"


def plot_profile(result: Result, ax=None):
    """Stratum flow velocity v against height z above the base, with standard errors, a zero
    line and the overall flow in the title. Returns the figure."""
    if ax is None:
        fig = new_figure(figsize=(6.0, 4.2), layout="constrained")
        ax = fig.add_subplot()
    else:
        fig = ax.figure
    p = result.profile
    ax.axhline(0.0, color="0.6", lw=0.8, zorder=0)
    ax.errorbar(p.z, p.velocity, yerr=p.error, marker="o", ms=4, capsize=3, lw=1.2,
                label=_label(result))
    ax.set_xlabel("z (height above the base valleys)")
    ax.set_ylabel("v (stratum flow velocity)")
    ax.set_title(f"{_label(result)}: flow = {result.flow:.4g} ± {result.flow_err:.2g}")
    if len(p.z):
        ax.set_xlim(0.0, (len(p.z)) * result.scene.measure.stratum)
    return fig


def plot_profiles(results, labels=None):
    """Several runs' profiles v(z) on one axes, each with its error bars and a legend entry
    (``labels``, default each run's scene label); the title lists nothing run-specific."""
    results = list(results)
    labels = [None] * len(results) if labels is None else list(labels)
    if len(labels) != len(results):
        raise ValueError(f"{len(labels)} labels for {len(results)} runs")
    fig = new_figure(figsize=(6.4, 4.4), layout="constrained")
    ax = fig.add_subplot()
    ax.axhline(0.0, color="0.6", lw=0.8, zorder=0)
    top = 0.0
    for r, label in zip(results, labels):
        p = r.profile
        text = label or _label(r)
        ax.errorbar(p.z, p.velocity, yerr=p.error, marker="o", ms=4, capsize=3, lw=1.2,
                    label=f"{text}: flow = {r.flow:.3g} ± {r.flow_err:.2g}")
        top = max(top, len(p.z) * r.scene.measure.stratum)
    ax.set_xlabel("z (height above the base valleys)")
    ax.set_ylabel("v (stratum flow velocity)")
    ax.set_title("stratified flow profiles")
    if top > 0:
        ax.set_xlim(0.0, top)
    ax.legend(fontsize=8)
    return fig


def _circles(ax, x, y, d, clip_path=None, **kw) -> None:
    c = ax.add_collection(EllipseCollection(d, d, np.zeros_like(d), units="xy",
                                            offsets=np.column_stack([x, y]),
                                            offset_transform=ax.transData, **kw))
    if clip_path is not None:   # after add_collection, which sets the axes' patch otherwise
        c.set_clip_path(clip_path)
        c.set_in_layout(False)
    return c


def plot_snapshot(result: Result, ax=None, portion: tuple[float, float] | None = None):
    """The final configuration: grains as circles of their diameters (x wrapped into the
    periodic width), the base disks (or the exact profile) at the stored base offset, and one
    arrow per profile stratum at its height, its length and direction showing the stratum's
    mean flow. ``portion = (x0, x1)`` draws only that horizontal part of the system (grains
    and base clipped at its edges; the paper's Fig. 1 shows a portion); the arrows are the
    whole system's strata either way. Returns the figure."""
    from matplotlib.patches import Rectangle

    from sawflow import _core

    s = result.scene
    width = s.box.width
    left, right = (0.0, width) if portion is None else (float(portion[0]), float(portion[1]))
    if not 0.0 <= left < right <= width:
        raise ValueError(f"portion = {portion!r}: expected 0 <= x0 < x1 <= box.width = {width:g}")
    pos = result.positions
    d = result.diameters
    offset = result.base_offset
    x = np.mod(pos[:, 0], width)
    y = pos[:, 1]
    top = float(np.max(y + 0.5 * d)) if len(d) else offset + 1.0
    bottom = offset - 1.0
    span = right - left
    margin = 0.16 * span    # room for the arrows on the right
    aspect = (top + 1.0 - bottom) / (span + margin)
    if ax is None:
        fig = new_figure(figsize=(12.0, max(2.5, 12.0 * aspect + 1.0)), layout="constrained")
        ax = fig.add_subplot()
    else:
        fig = ax.figure

    # Everything drawn inside the system is clipped to [left, right] (the arrows' margin stays
    # clear); a grain straddling the periodic edge is drawn on both sides when the portion
    # reaches that edge.
    clip = None
    if portion is not None:
        clip = Rectangle((left, bottom - 10.0), span, top - bottom + 20.0,
                         transform=ax.transData, facecolor="none", edgecolor="none")
        shown = np.concatenate([x, x - width, x + width])
        keep = (shown + 0.5 * np.tile(d, 3) > left) & (shown - 0.5 * np.tile(d, 3) < right)
        x, y, d = shown[keep], np.tile(y, 3)[keep], np.tile(d, 3)[keep]
    _circles(ax, x, y, d, facecolors="tab:orange", edgecolors="0.3", linewidths=0.3,
             clip_path=clip)
    if s.base.kind != "none":
        g = _core.build_base_geometry(s.to_core().base, width)
        if s.base.surface == "disks" and len(g.disk_x):
            dd = np.full(len(g.disk_x), g.disk_diameter)
            _circles(ax, g.disk_x, g.disk_y + offset, dd, facecolors="0.35", edgecolors="none",
                     clip_path=clip)
        else:
            (line,) = ax.plot(g.vertex_x, g.vertex_y + offset, color="0.25", lw=1.5)
            if clip is not None:
                line.set_clip_path(clip)
                line.set_in_layout(False)

    p = result.profile
    populated = p.count > 0
    if np.any(populated):
        v = p.velocity[populated]
        zs = p.z[populated] + offset
        vmax = float(np.max(np.abs(v))) or 1.0
        length = 0.4 * margin * v / vmax          # the largest |v| spans 40 % of the margin
        x0 = right + 0.5 * margin
        ax.quiver(np.full(len(v), x0) - 0.5 * length, zs, length, np.zeros_like(length),
                  angles="xy", scale_units="xy", scale=1.0, width=0.003,
                  color=np.where(v >= 0, "tab:blue", "tab:red"))
        ax.text(x0, top + 0.3, f"|v| max {vmax:.3g}", ha="center", va="bottom", fontsize=8)
    ax.axvline(right, color="0.8", lw=0.8)
    ax.set_xlim(left, right + margin)
    ax.set_ylim(bottom, top + 1.0)
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_title(f"{_label(result)}, t = {result.time:.4g} "
                 f"(arrows: stratum flow, flow = {result.flow:.4g} ± {result.flow_err:.2g})")
    return fig


def plot_energy(result: Result):
    """Per cycle: kinetic and potential energy at the end of the cycle, work done by the base
    and energy dissipated over it (and the flat walls' work where there is any), and the closure
    residual d(K + U) - (W_base + W_walls - D) relative
    to the cycle's base work. Points, not lines: vibrated beds often alternate between two
    states from cycle to cycle (period doubling), which lines would turn into a solid band."""
    e = result.energy
    c = np.arange(len(e["kinetic"]))
    fig = new_figure(figsize=(7.0, 7.5), layout="constrained")
    ax_k, ax_u, ax_w, ax_r = fig.subplots(4, 1, sharex=True)
    dots = dict(ls="none", marker=".", ms=2.5)
    ax_k.plot(c, e["kinetic"], label="kinetic", **dots)
    ax_k.plot(c, e["kinetic_rotational"], label="  rotational", **dots)
    ax_k.set_ylabel("K (end of cycle)")
    ax_k.legend(fontsize=8, markerscale=4)
    ax_u.plot(c, e["potential"], label="potential", **dots)
    ax_u.plot(c, e["potential_elastic"], label="  elastic", **dots)
    ax_u.set_ylabel("U (end of cycle)")
    ax_u.legend(fontsize=8, markerscale=4)
    ax_w.plot(c, e["work_base"], label="work by base", **dots)
    ax_w.plot(c, e["dissipated"], label="dissipated", **dots)
    walls = e.get("work_walls")
    if walls is not None and np.any(np.asarray(walls) != 0.0):
        ax_w.plot(c, walls, label="work by walls", **dots)
    ax_w.set_ylabel("per cycle")
    ax_w.legend(fontsize=8, markerscale=4)
    residual = result.closure_residual()
    work = np.asarray(e["work_base"], dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        relative = np.where(work != 0.0, residual / np.abs(work), 0.0)
    total_work = float(np.abs(work).sum())
    overall = float(residual.sum()) / total_work if total_work > 0 else 0.0
    ax_r.axhline(0.0, color="0.6", lw=0.8)
    ax_r.plot(c, relative, color="k", **dots)
    ax_r.set_ylabel("closure / W_base")
    ax_r.set_xlabel("measured cycle")
    ax_r.set_title(f"Δ(K+U) − (W + W_walls − D) over the run: {overall:.2e} of the base work", fontsize=9)
    ax_k.set_title(f"energy ledger: {_label(result)}")
    return fig


def save_figure(fig, path: str | os.PathLike, dpi: int = 150) -> None:
    """Save a figure atomically; the format follows the file's extension (png by default)."""
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lstrip(".").lower() or "png"
    replace_atomically(path, lambda tmp: fig.savefig(tmp, format=ext, dpi=dpi))


class _GifWriter(PillowWriter):
    """PillowWriter that names the format: Pillow takes it from the file name's extension
    otherwise, and the temporary name of an atomic write (``RUN.gif.tmp-PID``) has none."""

    def finish(self):
        self._frames[0].save(self.outfile, format="GIF", save_all=True,
                             append_images=self._frames[1:], duration=int(1000 / self.fps),
                             loop=0)


def movie_formats() -> dict[str, bool]:
    """The movie formats by extension, and whether this machine can write them (mp4 needs the
    ffmpeg program, which matplotlib's FFMpegWriter runs)."""
    return {"gif": True, "mp4": FFMpegWriter.isAvailable()}


def save_movie(result: Result, path: str | os.PathLike, *, fps: float = 10.0,
               dpi: int = 100) -> int:
    """Animate the stored frames of a run (one movie frame per stored frame, ``fps`` a
    second): the grains (x wrapped into the box), the base at each frame's offset, and the
    run's stratum arrows (the profile, as in :func:`plot_snapshot`) riding on the base. The
    format follows the extension: .gif (PillowWriter) or .mp4 (FFMpegWriter, needs ffmpeg).
    Written atomically; returns the number of frames."""
    from sawflow import _core

    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lstrip(".").lower()
    formats = movie_formats()
    if ext not in formats:
        raise ValueError(f"{path}: a movie is .gif or .mp4, not {ext or 'no extension'!r}")
    if not formats[ext]:
        raise ValueError(f"{path}: writing .{ext} needs the ffmpeg program, which is not "
                         "installed here; write a .gif instead")
    if not np.isfinite(fps) or fps <= 0:
        raise ValueError(f"fps = {fps!r}: expected a number of frames per second > 0")
    fr = result.frames
    n = len(fr.time)
    if n == 0:
        raise ValueError(f"{result.path or 'the run'} holds no frames to animate")
    s = result.scene
    width = s.box.width
    d = np.asarray(fr.diameters)
    tops = fr.positions[..., 1] + 0.5 * d
    top = float(tops.max()) if tops.size else float(np.max(fr.base_offset)) + 1.0
    bottom = float(np.min(fr.base_offset)) - 1.0
    margin = 0.16 * width
    aspect = (top + 1.0 - bottom) / (width + margin)
    fig = new_figure(figsize=(10.0, max(2.5, 10.0 * aspect + 1.0)), layout="constrained")
    ax = fig.add_subplot()
    ax.set_xlim(0.0, width + margin)
    ax.set_ylim(bottom, top + 1.0)
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.axvline(width, color="0.8", lw=0.8)

    def grain_offsets(i):
        return np.column_stack([np.mod(fr.positions[i, :, 0], width), fr.positions[i, :, 1]])

    grains = _circles(ax, *grain_offsets(0).T, d, facecolors="tab:orange", edgecolors="0.3",
                      linewidths=0.3)
    base_disks = base_line = None
    g = _core.build_base_geometry(s.to_core().base, width) if s.base.kind != "none" else None
    if g is not None and s.base.surface == "disks" and len(g.disk_x):
        base_disks = _circles(ax, g.disk_x, g.disk_y + fr.base_offset[0],
                              np.full(len(g.disk_x), g.disk_diameter), facecolors="0.35",
                              edgecolors="none")
    elif g is not None:
        (base_line,) = ax.plot(g.vertex_x, g.vertex_y + fr.base_offset[0], color="0.25", lw=1.5)
    p = result.profile
    populated = p.count > 0
    arrows = None
    if np.any(populated):
        v, zs = p.velocity[populated], p.z[populated]
        vmax = float(np.max(np.abs(v))) or 1.0
        length = 0.4 * margin * v / vmax
        x0 = width + 0.5 * margin
        arrows = ax.quiver(np.full(len(v), x0) - 0.5 * length, zs + fr.base_offset[0], length,
                           np.zeros_like(length), angles="xy", scale_units="xy", scale=1.0,
                           width=0.003, color=np.where(v >= 0, "tab:blue", "tab:red"))
        ax.text(x0, top + 0.3, f"|v| max {vmax:.3g}", ha="center", va="bottom", fontsize=8)
    title = ax.set_title("")

    def draw(i):
        offset = float(fr.base_offset[i])
        grains.set_offsets(grain_offsets(i))
        if base_disks is not None:
            base_disks.set_offsets(np.column_stack([g.disk_x, np.asarray(g.disk_y) + offset]))
        if base_line is not None:
            base_line.set_ydata(np.asarray(g.vertex_y) + offset)
        if arrows is not None:
            xy = arrows.get_offsets()
            xy[:, 1] = zs + offset
            arrows.set_offsets(xy)
        title.set_text(f"{_label(result)}: frame {i + 1}/{n}, t = {fr.time[i]:.4g} "
                       f"(arrows: stratum flow, flow = {result.flow:.4g} ± {result.flow_err:.2g})")

    if ext == "gif":
        writer = _GifWriter(fps=fps)
    else:
        # -f mp4: the temporary name's extension does not say the format
        writer = FFMpegWriter(fps=fps, extra_args=["-vcodec", "h264", "-pix_fmt", "yuv420p",
                                                   "-f", "mp4"])

    def write(tmp: str) -> None:
        with writer.saving(fig, tmp, dpi):
            for i in range(n):
                draw(i)
                writer.grab_frame()

    replace_atomically(path, write)
    return n
