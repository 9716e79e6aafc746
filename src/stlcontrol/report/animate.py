"""An animation of a run in the plane: the robot, its trail, the regions coloured by the
state of their task, the time, and the supervisor's latest decisions as a caption. A system
with three or more position coordinates is animated in the plane of its first two, said so
in the title.

A region takes the state of the task whose predicate it was read from (matched by the
predicate's text, else by name):

* ``pending``: before the task's window opens (outline only);
* ``active``: inside the window, not yet met (an Eventually task) or kept so far (an Always
  task): the region's own colour, green or red;
* ``met``: an Eventually task from the time it is met (``satisfied_at`` of
  :func:`~stlcontrol.sim.metrics.task_times`), an Always task from its window's last sample
  on when it was never violated;
* ``violated``: an Eventually task from its window's last sample on when it was not met, an
  Always task from its first violated sample on
  (:func:`stlcontrol.report.plots.violation_masks`).

Frames are subsampled to at most :data:`MAX_FRAMES` (``stride``), so that a long run gives a
GIF of a few megabytes written in seconds. A GIF is written with Pillow (a dependency of
matplotlib), an MP4 with matplotlib's ``FFMpegWriter`` where an ffmpeg is found (a system one,
else imageio-ffmpeg's: :mod:`stlcontrol.report.video`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Patch, Polygon, Rectangle

from ..errors import ConfigError
from .plots import (
    OBSTACLE_COLOR,
    OBSTACLE_HATCH,
    TANGENT_KINDS,
    TARGET_COLOR,
    _in_plane,
    _projection_note,
    _regions_of,
    _shape,
    clip_halfplane,
    decision_marks,
    pad_short_axis,
    violation_masks,
)

#: Most frames of an animation when no stride is given.
MAX_FRAMES = 300
#: Task states, in the order of the legend.
STATES = ("pending", "active", "met", "violated")
#: Fill colour of a region in each state (``active`` takes the region's own colour).
STATE_COLORS = {"pending": "#BBBBBB", "met": "#0072B2", "violated": "#D55E00"}
#: How many of the latest decisions the caption shows.
CAPTION_LINES = 2


def frame_indices(n_samples: int, stride: int | None = None,
                  max_frames: int = MAX_FRAMES) -> np.ndarray:
    """Sample indices of the frames: every ``stride``-th sample (by default the smallest
    stride giving at most ``max_frames`` frames), and always the last sample."""
    if stride is None:
        stride = max(1, math.ceil(n_samples / max_frames))
    if stride < 1:
        raise ConfigError(f"stride must be a positive integer, got {stride!r}")
    idx = np.arange(0, n_samples, int(stride))
    if idx[-1] != n_samples - 1:
        idx = np.append(idx, n_samples - 1)
    return idx


def task_states(result) -> dict[str, list[str]]:
    """Per task of the decomposition: its state (one of :data:`STATES`) at every sample."""
    from ..errors import FragmentError
    from ..stl.decompose import decompose

    try:
        tasks = decompose(result.spec, result.until).tasks
    except FragmentError:
        return {}
    t = np.asarray(result.times)
    times = result.metrics.task_times
    masks = violation_masks(result)
    out: dict[str, list[str]] = {}
    for task in tasks:
        state = np.where(t < task.a - 1e-9, "pending", "active").astype(object)
        tt = times.get(task.name)
        # from the window's last sample on, the outcome is known
        if tt is not None:  # an Eventually task
            if tt.satisfied_at is not None:
                state[t >= tt.satisfied_at - 1e-9] = "met"
            else:
                state[t >= task.b - 1e-9] = "violated"
        else:
            mask = np.asarray(masks.get(task.name, np.zeros(t.size, bool)), bool)
            hit = np.flatnonzero(mask)
            state[t >= task.b - 1e-9] = "met"
            if hit.size:
                state[hit[0]:] = "violated"
        out[task.name] = [str(s) for s in state]
    return out


def region_tasks(result, regions) -> dict[str, str]:
    """Region name -> the name of the task whose predicate the region was read from."""
    from ..errors import FragmentError
    from ..stl.decompose import decompose

    try:
        tasks = decompose(result.spec, result.until).tasks
    except FragmentError:
        return {}
    out = {}
    for r in regions or ():
        source = getattr(r, "source", "")
        match = next((t.name for t in tasks if source
                      and any(source in str(p) or str(p) in source for p in t.predicates)),
                     None)
        if match is None:
            match = next((t.name for t in tasks if t.name == r.name
                          or r.name.startswith(f"{t.name}_")), None)
        if match is not None:
            out[r.name] = match
    return out


def _patch(region, box):
    """A patch for a region in the plane (None for a region of another dimension)."""
    if not _in_plane(region):
        return None
    shape = _shape(region)
    if shape == "box":
        x0, x1, y0, y1 = region.bounds[:4]
        return Rectangle((x0, y0), x1 - x0, y1 - y0)
    if shape == "halfplane":
        return Polygon(clip_halfplane(region.a[:2], region.b, box))
    return Circle(tuple(region.center[:2]), region.radius)


def _style(patch, region, state: str | None) -> None:
    own = OBSTACLE_COLOR if region.kind == "obstacle" else TARGET_COLOR
    if region.kind == "safe":
        patch.set(facecolor="none", edgecolor="#555555", ls="--", lw=1.0, alpha=0.8)
        if state == "violated":
            patch.set(edgecolor=STATE_COLORS["violated"], lw=2.0)
        return
    face = own if state in (None, "active") else STATE_COLORS[state]
    patch.set(facecolor=face, edgecolor=face if state != "violated" else "#000000",
              alpha=0.15 if state == "pending" else 0.4, lw=2.0 if state == "violated" else 1.0,
              hatch=OBSTACLE_HATCH if region.kind == "obstacle" else None)


@dataclass(frozen=True)
class _Scene:
    """A figure ready to animate: ``update(k)`` sets the artists to sample k and returns a
    key that changes whenever one of the ``slow`` artists (the regions, the caption) does;
    ``fast`` are the artists that change every frame (trail, robot, time); ``frames`` the
    sample indices."""

    fig: Any
    update: Callable[[int], tuple]
    slow: tuple
    fast: tuple
    frames: np.ndarray


def _scene(result, regions, stride, figsize, fig) -> _Scene:
    pos = result.positions()
    if pos is None or pos.shape[1] < 2:
        raise ConfigError("animate draws a run in the plane: the system "
                          f"{getattr(result.system, 'name', '?')!r} has fewer than two"
                          " position coordinates")
    regions = _regions_of(result, regions)
    frames = frame_indices(len(result.times), stride)
    # a fixed layout (no layout engine): the caption changes every frame, the axes must not
    # move; room on the right for the legend and below for the caption
    ax = fig.add_axes((0.1, 0.2, 0.62, 0.72))
    # the view: the whole path (a faint line) and the bounded regions
    ax.plot(pos[:, 0], pos[:, 1], color="0.85", lw=0.8, zorder=1)
    states = task_states(result)
    owner = region_tasks(result, regions)
    drawn = []
    for r in regions or ():
        if _in_plane(r) and _shape(r) != "halfplane":
            p = _patch(r, None)
            (ax.add_artist if r.kind == "safe" else ax.add_patch)(p)
            drawn.append((r, p))
            cx, cy = (r.center[:2] if _shape(r) == "ball" else
                      (0.5 * (r.bounds[0] + r.bounds[1]), r.bounds[3]))
            top = cy + (r.radius if _shape(r) == "ball" else 0.0)
            ax.annotate(r.name, (cx, top), xytext=(0, 2), textcoords="offset points",
                        ha="center", va="bottom", fontsize=7)
    ax.set_aspect("equal")
    ax.margins(0.08)
    ax.autoscale_view()
    pad_short_axis(ax)
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    for r in regions or ():
        if _in_plane(r) and _shape(r) == "halfplane":
            p = _patch(r, (x0, x1, y0, y1))
            if len(p.get_xy()) >= 3:
                ax.add_artist(p)
                drawn.append((r, p))
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    names = result.system.position_names
    ax.set_xlabel(f"{names[0]} [m]")
    ax.set_ylabel(f"{names[1]} [m]")
    ax.grid(alpha=0.3)
    (trail,) = ax.plot([], [], color="#0072B2", lw=1.5, zorder=3)
    (robot,) = ax.plot([], [], "o", color="k", ms=6, zorder=5)
    title = ax.text(0.5, 1.02, "", transform=ax.transAxes, ha="center", va="bottom",
                    fontsize=10)
    caption = fig.text(0.01, 0.01, "", ha="left", va="bottom", fontsize=7, color="0.2")
    keys = [Patch(facecolor=STATE_COLORS["pending"], alpha=0.15, label="pending"),
            Patch(facecolor=TARGET_COLOR, alpha=0.4, label="active target"),
            Patch(facecolor=OBSTACLE_COLOR, alpha=0.4, hatch=OBSTACLE_HATCH,
                  label="active obstacle (kept so far)"),
            Patch(facecolor=STATE_COLORS["met"], alpha=0.4, label="met"),
            Patch(facecolor=STATE_COLORS["violated"], edgecolor="#000000", lw=2.0, alpha=0.4,
                  label="violated")]
    ax.legend(handles=keys, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=7,
              frameon=False, title="task state", title_fontsize=7)
    marks = [m for m in decision_marks(result) if m.kind not in TANGENT_KINDS]
    times = np.asarray(result.times)
    proj = f" ({_projection_note(result)})" if len(names) > 2 else ""

    def update(k: int) -> tuple:
        t = float(times[k])
        trail.set_data(pos[:k + 1, 0], pos[:k + 1, 1])
        robot.set_data([pos[k, 0]], [pos[k, 1]])
        now = []
        for r, p in drawn:
            task = owner.get(r.name)
            now.append(states[task][k] if task in states else None)
            _style(p, r, now[-1])
        title.set_text(f"{result.controller_name}: t = {t:.1f} s{proj}")
        latest = [m for m in marks if m.t <= t + 1e-9][-CAPTION_LINES:]
        caption.set_text("\n".join(f"t = {m.t:g} s: {m.text}" for m in latest))
        return (*now, caption.get_text())

    update(int(frames[0]))
    return _Scene(fig, update, (*(p for _, p in drawn), caption), (trail, robot, title),
                  frames)


def write_animation(result, path, fps: int = 20, stride: int | None = None, regions=None,
                    dpi: int = 72, figsize=(6.0, 4.6)) -> Path:
    """Write the animation of a run to ``path``: a ``.gif`` (Pillow) or an ``.mp4``
    (matplotlib's ``FFMpegWriter``; needs an ffmpeg, :mod:`stlcontrol.report.video`).

    The frames are drawn by blitting: the axes, ticks, grid and legend are rendered once;
    the regions and the caption are drawn over them again only when a task's state or the
    caption changes; each frame draws the trail, the robot and the time on a copy of that
    (a full redraw per frame costs several times more, mostly text). The GIF has one
    palette of 64 colours, taken from the first and last frames.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from PIL import Image

    from .video import ffmpeg_writer

    _check_fps(fps)
    path = Path(path)
    if path.suffix.lower() not in (".gif", ".mp4"):
        raise ConfigError(f"an animation is written as .gif or .mp4, got {str(path)!r}")
    fig = Figure(figsize=figsize, dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    scene = _scene(result, regions, stride, figsize, fig)
    for a in (*scene.slow, *scene.fast):
        a.set_animated(True)  # left out of the background
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    size = canvas.get_width_height()

    def frames():
        key, layer = None, None
        for k in scene.frames:
            now = scene.update(int(k))
            if now != key:  # a task changed state or a decision was made: a new layer
                canvas.restore_region(background)
                for a in scene.slow:
                    fig.draw_artist(a)
                key, layer = now, canvas.copy_from_bbox(fig.bbox)
            canvas.restore_region(layer)
            for a in scene.fast:
                fig.draw_artist(a)
            yield Image.frombuffer("RGBA", size, bytes(canvas.buffer_rgba()), "raw", "RGBA",
                                   0, 1).convert("RGB")

    if path.suffix.lower() == ".mp4":
        # FFMpegWriter grabs a frame by saving its figure: a figure holding only the blitted
        # frame as an image (no text, no axes) saves in a fraction of a full redraw
        film = Figure(figsize=figsize, dpi=dpi)
        FigureCanvasAgg(film)
        image = film.figimage(np.zeros((size[1], size[0], 3), np.uint8), origin="upper")
        with ffmpeg_writer(fps) as writer, writer.saving(film, str(path), dpi):
            for img in frames():
                image.set_data(np.asarray(img))
                writer.grab_frame()
        return path
    images = list(frames())
    # one palette for every frame: quantizing each frame on its own is the slow part
    both = Image.new("RGB", (size[0], 2 * size[1]))
    both.paste(images[0], (0, 0))
    both.paste(images[-1], (0, size[1]))
    palette = both.quantize(colors=64)
    images = [img.quantize(palette=palette, dither=Image.Dither.NONE) for img in images]
    images[0].save(path, save_all=True, append_images=images[1:],
                   duration=int(round(1000.0 / fps)), loop=0, optimize=False)
    return path


def _check_fps(fps) -> None:
    if not (isinstance(fps, int | float) and fps > 0):
        raise ConfigError(f"fps must be a positive number of frames per second, got {fps!r}")


def animate(result, path=None, fps: int = 20, stride: int | None = None, regions=None,
            dpi: int = 72, figsize=(6.0, 4.6), pyplot: bool = True):
    """Animate a run in the plane; write it to ``path`` (``.gif`` or ``.mp4``) if given.

    Parameters
    ----------
    result : SimulationResult
        A run of a system with at least two position coordinates.
    path : str or Path, optional
        Where to write the animation (:func:`write_animation`): a ``.gif`` or an ``.mp4``.
    fps : int
        Frames per second (of the file, and the animation's interval).
    stride : int, optional
        Draw every ``stride``-th sample; by default the smallest stride that gives at most
        :data:`MAX_FRAMES` frames.
    regions : sequence of Region, optional
        The regions to draw; by default those of the run's spec.
    dpi : int
        Resolution of the written file.
    pyplot : bool
        Make the returned animation's figure with pyplot (the user's backend, for showing
        it); False draws it on a bare :class:`~matplotlib.figure.Figure` (no backend).

    Returns
    -------
    matplotlib.animation.FuncAnimation
    """
    from matplotlib.animation import FuncAnimation

    _check_fps(fps)
    if pyplot:
        import matplotlib.pyplot as plt

        fig = plt.figure(figsize=figsize)
    else:
        fig = Figure(figsize=figsize)
    scene = _scene(result, regions, stride, figsize, fig)
    out = FuncAnimation(fig, scene.update, frames=[int(k) for k in scene.frames],
                        interval=1000.0 / fps, blit=False, repeat=False)
    if path is not None:
        write_animation(result, path, fps=fps, stride=stride, regions=regions, dpi=dpi,
                        figsize=figsize)
        # written: matplotlib's warning about an animation deleted unrendered would be noise
        out._draw_was_started = True  # type: ignore[attr-defined]
    return out


def save_animation(result, outdir, regions=None, fps: int = 20) -> list[Path]:
    """Write ``trajectory.gif`` to ``outdir``, and ``trajectory.mp4`` where an ffmpeg is
    found (:func:`stlcontrol.report.video.mp4_available`); return the paths written (none
    for a run not in the plane)."""
    from .video import mp4_available

    pos = result.positions()
    if pos is None or pos.shape[1] < 2:
        return []
    outdir = Path(outdir)
    paths = [outdir / "trajectory.gif"]
    if mp4_available():
        paths.append(outdir / "trajectory.mp4")
    for p in paths:
        write_animation(result, p, fps=fps, regions=regions)
    return paths
