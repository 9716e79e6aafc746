"""The team figure: every agent's trajectory in its own colour, with its tasks' regions
(goal regions and pair parts in the agent's colour, cover points in grey, obstacles
hatched) and the place of the least inter-agent distance."""

from __future__ import annotations

from pathlib import Path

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
    from matplotlib.patches import Circle, Rectangle

    if r.shape == "ball":
        ax.add_patch(Circle((r.center[0], r.center[1]), r.radius, fill=False, ec=colour, **kw))
    elif r.shape == "box":
        b = r.bounds
        ax.add_patch(Rectangle((b[0], b[2]), b[1] - b[0], b[3] - b[2], fill=False, ec=colour,
                               **kw))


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
    """A GIF of the run: every agent a dot in its colour with a short trail, over its
    tasks' regions (at most ``max_frames`` frames, always the last sample)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    from ..report.animate import frame_indices

    scen = result.scenario
    team = scen.team
    plan = controller.plan if controller is not None else plan_tasks(scen)
    sys0 = team.agents[0].system
    pos = [sys0.state_index(n) for n in sys0.position_names]
    P = result.states[:, :, pos]
    N = len(team)
    colours = agent_colours(N)
    fig, ax = plt.subplots(figsize=(6, 6))
    for i, ap in enumerate(plan.agents):
        for g in ap.goals:
            _draw_region(ax, g.region, colours[i], lw=1.0, ls="--", alpha=0.7)
    for per in plan.cover:
        _draw_region(ax, next(iter(per.values())).region, "0.35", lw=1.2)
    lo, hi = P.reshape(-1, 2).min(axis=0), P.reshape(-1, 2).max(axis=0)
    pad = 0.05 * float(np.max(hi - lo)) + scen.separation
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    dots = ax.scatter(P[0, :, 0], P[0, :, 1], c=colours, s=18, zorder=3)
    trails = [ax.plot([], [], color=colours[i], lw=0.8)[0] for i in range(N)]
    title = ax.set_title("", fontsize=9)
    frames = frame_indices(len(result.times), max_frames=max_frames)
    tail = max(1, int(round(2.0 / scen.dt)))

    def update(k):
        dots.set_offsets(P[k])
        for i, line in enumerate(trails):
            line.set_data(P[max(0, k - tail):k + 1, i, 0], P[max(0, k - tail):k + 1, i, 1])
        title.set_text(f"{scen.name}  t = {result.times[k]:.1f} s")
        return (dots, *trails, title)

    anim = FuncAnimation(fig, update, frames=[int(k) for k in frames], blit=False)
    out = Path(path)
    anim.save(out, writer=PillowWriter(fps=fps))
    plt.close(fig)
    return out
