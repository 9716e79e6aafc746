"""The team figure: every agent's trajectory in its own colour, with its tasks' regions
(goal regions and pair parts in the agent's colour, cover points in grey, obstacles
hatched) and the place of the least inter-agent distance."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .tasks import plan_tasks


def agent_colours(n: int):
    """``n`` distinct colours (tab10/tab20 for up to 20 agents, then a hue wheel)."""
    import matplotlib

    if n <= 10:
        cmap = matplotlib.colormaps["tab10"]
        return [cmap(i) for i in range(n)]
    if n <= 20:
        cmap = matplotlib.colormaps["tab20"]
        return [cmap(i) for i in range(n)]
    cmap = matplotlib.colormaps["hsv"]
    return [cmap(i / n) for i in range(n)]


def _draw_region(ax, r, colour, **kw):
    """Draw region ``r`` (a ball or a box) unfilled; return its patch (None: other shape)."""
    from matplotlib.patches import Circle, Rectangle

    kw.setdefault("fill", False)
    if r.shape == "ball":
        return ax.add_patch(Circle((r.center[0], r.center[1]), r.radius, ec=colour, **kw))
    if r.shape == "box":
        b = r.bounds
        return ax.add_patch(Rectangle((b[0], b[2]), b[1] - b[0], b[3] - b[2], ec=colour,
                                      **kw))
    return None


#: Colours of a task's state in the animation (colour-blind-safe, ColorBrewer Dark2).
STATE_COLOURS = {1: "#1b9e77", -1: "#d95f02"}


def save_team_figure(result, path: str | Path, controller=None) -> Path:
    """Draw ``result`` (a :class:`~stlcontrol.team.simulate.TeamResult`) to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    scen = result.scenario
    team = scen.team
    plan = controller.plan if controller is not None else plan_tasks(scen)
    pos = [team.agents[0].system.state_index(n) for n in team.agents[0].system.position_names]
    P = result.states[:, :, pos]
    N = len(team)
    colours = agent_colours(N)
    fig, ax = plt.subplots(figsize=(7.5, 7.5))
    for i, ap in enumerate(plan.agents):
        for g in ap.goals:
            _draw_region(ax, g.region, colours[i], lw=1.2, ls="--", alpha=0.8)
        for br in ap.branches:
            for g in br.options:
                _draw_region(ax, g.region, colours[i], lw=0.8, ls=":", alpha=0.6)
        for rc in ap.recurrences:
            _draw_region(ax, rc.region, colours[i], lw=1.2, ls="-.", alpha=0.8)
        for ob in ap.obstacles:
            ax.add_patch(Circle((ob.center[0], ob.center[1]), ob.radius, fc="0.85", ec="0.4",
                                hatch="//", lw=0.8))
    for k, per in enumerate(plan.cover):
        g = next(iter(per.values()))
        _draw_region(ax, g.region, "0.35", lw=1.4)
        ax.annotate(f"{k + 1}", g.center, ha="center", va="center", fontsize=7, color="0.3")
    for i in range(N):
        ax.plot(P[:, i, 0], P[:, i, 1], color=colours[i], lw=1.1)
        ax.plot(*P[0, i], "o", color=colours[i], ms=4)
        ax.plot(*P[-1, i], "s", color=colours[i], ms=4, mec="k", mew=0.4)
    if N <= 20:
        for i, name in enumerate(team.names):
            ax.annotate(name, P[0, i], xytext=(3, 3), textcoords="offset points", fontsize=6,
                        color=colours[i])
    sep = result.sep
    if np.isfinite(sep.min_between) and sep.pair[0]:
        k = min(int(round(sep.time / scen.dt)), len(result.times) - 1)
        a, b = team.index(sep.pair[0]), team.index(sep.pair[1])
        mid = 0.5 * (P[k, a] + P[k, b])
        ax.plot(*mid, marker="x", color="k", ms=8)
        ax.annotate(f"min distance {sep.min_between:.3g} at t = {sep.time:.3g} s"
                    f" ({sep.pair[0]}, {sep.pair[1]})", mid, xytext=(6, -12),
                    textcoords="offset points", fontsize=7)
    m = result.metrics()
    ax.set_title(f"{scen.name}: {m['tasks_satisfied']}/{m['tasks']} tasks satisfied,"
                 f" {result.collisions} collisions, d = {scen.separation:g}", fontsize=9)
    ax.set_aspect("equal")
    ax.set_xlabel(team.agents[0].system.position_names[0])
    ax.set_ylabel(team.agents[0].system.position_names[1])
    ax.grid(alpha=0.3)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=130)
    plt.close(fig)
    return out


def save_team_animation(result, path: str | Path, controller=None, fps: int = 10,
                        max_frames: int = 120) -> Path:
    """The run animated, as a ``.gif`` (Pillow) or an ``.mp4`` (ffmpeg, found as
    :mod:`stlcontrol.report.video` says): every agent a dot in its colour with a short
    trail, over its tasks' regions, and what is known of every task at the frame's time (at
    most ``max_frames`` frames, always the last sample).

    Task states are those of :func:`~stlcontrol.team.task_states.task_states` (the online
    monitor over the simulated trajectory): an agent whose tasks (its own and its pair
    tasks) are all satisfied gets a green ring and its goal regions a green fill, one of
    them violated orange; a cover point's region
    fills green once some agent has satisfied it (orange once its window closed unvisited);
    the corner text counts the satisfied, violated and open tasks of the whole team (pair
    tasks and ``spec.text`` included).

    Raises
    ------
    ConfigError
        For another suffix, or an ``.mp4`` without an ffmpeg.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    from ..errors import ConfigError
    from ..report.video import ffmpeg_writer

    out = Path(path)
    suffix = out.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ConfigError(f"a team animation is written as .gif or .mp4, got {str(out)!r}")
    anim_ = animation_frames(result, controller, max_frames)
    anim = FuncAnimation(anim_.fig, anim_.update, frames=list(anim_.frames), blit=False)
    try:
        if suffix == ".mp4":
            with ffmpeg_writer(fps) as writer:
                anim.save(out, writer=writer)
        else:
            anim.save(out, writer=PillowWriter(fps=fps))
    finally:
        plt.close(anim_.fig)
    return out


@dataclass(frozen=True, eq=False)
class TeamFrames:
    """The team animation's figure and what each frame changes.

    Attributes
    ----------
    fig : matplotlib Figure
    update : callable
        ``update(k)`` draws sample ``k``.
    frames : tuple of int
        The samples drawn.
    counts : matplotlib Text
        The corner text (task counts).
    dots : matplotlib PathCollection
        The agents (edge colour: the state of their tasks).
    points : dict
        Cover task label (``point k``) -> its region's patch.
    goals : list of lists
        Each agent's goal region patches.
    """

    fig: Any
    update: Callable[[int], tuple]
    frames: tuple[int, ...]
    counts: Any
    dots: Any
    points: dict
    goals: list


def animation_frames(result, controller=None, max_frames: int = 120) -> TeamFrames:
    """Build the team animation (see :func:`save_team_animation`) without writing it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..report.animate import frame_indices
    from .task_states import task_states

    scen = result.scenario
    team = scen.team
    plan = controller.plan if controller is not None else plan_tasks(scen)
    sys0 = team.agents[0].system
    pos = [sys0.state_index(n) for n in sys0.position_names]
    P = result.states[:, :, pos]
    N = len(team)
    colours = agent_colours(N)
    states = task_states(result)
    fig, ax = plt.subplots(figsize=(6, 6))
    goal_patches: list[list] = [[] for _ in range(N)]
    for i, ap in enumerate(plan.agents):
        for g in ap.goals:
            # the edge's alpha in its colour, not the patch's: a patch alpha would override
            # the fill's, and the transparent fill of an open task would show dark grey
            patch = _draw_region(ax, g.region, matplotlib.colors.to_rgba(colours[i], 0.7),
                                 lw=1.0, ls="--", fill=True, fc="none")
            if patch is not None:
                goal_patches[i].append(patch)
    from matplotlib.patches import Circle

    discs = {(float(ob.center[0]), float(ob.center[1]), float(ob.radius))
             for ap in plan.agents for ob in ap.obstacles}  # one patch per obstacle
    for x, y, radius in sorted(discs):
        ax.add_patch(Circle((x, y), radius, fc="0.85", ec="0.4", hatch="//", lw=0.8))
    # cover point k (1-based in its task label "point k") -> its region's patch
    point_patch = {}
    for k, per in enumerate(plan.cover):
        patch = _draw_region(ax, next(iter(per.values())).region, "0.35", lw=1.2, fill=True,
                             fc="none")
        point_patch[f"point {k + 1}"] = patch
    point_cols = [(t, point_patch[label]) for t, label in enumerate(states.tasks)
                  if point_patch.get(label) is not None]
    lo, hi = P.reshape(-1, 2).min(axis=0), P.reshape(-1, 2).max(axis=0)
    pad = 0.05 * float(np.max(hi - lo)) + scen.separation
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    dots = ax.scatter(P[0, :, 0], P[0, :, 1], c=colours, s=28, zorder=3)
    trails = [ax.plot([], [], color=colours[i], lw=0.8)[0] for i in range(N)]
    title = ax.set_title("", fontsize=9)
    counts = ax.text(0.02, 0.98, "", transform=ax.transAxes, ha="left", va="top", fontsize=8,
                     bbox={"boxstyle": "round", "fc": "white", "ec": "0.6", "alpha": 0.85},
                     zorder=4)
    frames = frame_indices(len(result.times), max_frames=max_frames)
    tail = max(1, int(round(2.0 / scen.dt)))

    def fill(state: int, alpha: float):
        return (matplotlib.colors.to_rgba(STATE_COLOURS[state], alpha) if state
                else (0.0, 0.0, 0.0, 0.0))

    def update(k):
        dots.set_offsets(P[k])
        own = states.agent_states(k, N)
        dots.set_edgecolors([STATE_COLOURS.get(int(v), "none") for v in own])
        dots.set_linewidths([1.3 if v else 0.0 for v in own])
        for i, patches in enumerate(goal_patches):
            for patch in patches:
                patch.set_facecolor(fill(int(own[i]), 0.25))
        for t, patch in point_cols:
            patch.set_facecolor(fill(int(states.states[k, t]), 0.35))
        for i, line in enumerate(trails):
            line.set_data(P[max(0, k - tail):k + 1, i, 0], P[max(0, k - tail):k + 1, i, 1])
        sat, viol, open_ = states.counts(k)
        counts.set_text(f"tasks: {sat} satisfied, {viol} violated, {open_} open")
        title.set_text(f"{scen.name}  t = {result.times[k]:.1f} s")
        return (dots, *trails, title, counts)

    return TeamFrames(fig, update, tuple(int(k) for k in frames), counts, dots,
                      {label: patch for label, patch in point_patch.items()
                       if patch is not None}, goal_patches)
