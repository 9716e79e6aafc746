"""The paper's figures: trajectory with regions (Figs. 2-3), CBF value (Fig. 4a) and task
robustness over time (Fig. 4b-c). Regions are any objects with ``name``, ``center``,
``radius`` and ``kind`` ("target" or "obstacle").

No backend is chosen here: ``result.plot()`` in a notebook uses the notebook's. The files
written by :func:`save_run_figures` (and the comparison's) are drawn on
:class:`matplotlib.figure.Figure` objects made without pyplot, which need no backend and open
no window.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle

COLORS = {"target": "#2ca02c", "obstacle": "#d62728"}


def _axes(ax, figsize=(6, 5)):
    if ax is None:
        import matplotlib.pyplot as plt  # interactive use only: the user's backend

        _, ax = plt.subplots(figsize=figsize)
    return ax


def file_axes(figsize, rows: int = 1, cols: int = 1):
    """A figure for a file (no pyplot, no backend) and its axes, as ``plt.subplots`` gives
    with ``squeeze=False``."""
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(rows, cols, squeeze=False)


def draw_regions(ax, regions) -> None:
    for r in regions or ():
        c = COLORS.get(r.kind, "#7f7f7f")
        ax.add_patch(Circle(tuple(r.center[:2]), r.radius, color=c, alpha=0.3, lw=0))
        ax.add_patch(Circle(tuple(r.center[:2]), r.radius, color=c, fill=False, lw=1))
        ax.annotate(r.name, tuple(r.center[:2]), ha="center", va="center", fontsize=8)


def plot_trajectory(result, ax=None, regions=None, label=None, color=None, marks=True):
    """Path in the plane with the regions and the times each Eventually task was met."""
    ax = _axes(ax)
    pos = result.positions()
    if pos is None or pos.shape[1] < 2:
        raise ValueError(f"system {result.system.name!r} has no 2-D position to plot")
    draw_regions(ax, regions)
    ax.plot(pos[:, 0], pos[:, 1], lw=1.5, label=label or result.controller_name, color=color)
    ax.plot(pos[0, 0], pos[0, 1], "ko", ms=4)
    if marks:
        for i, (name, tt) in enumerate(result.metrics.task_times.items(), 1):
            if tt.satisfied_at is None:
                continue
            k = int(round(tt.satisfied_at / result.dt))
            ax.plot(pos[k, 0], pos[k, 1], "k*", ms=8)
            ax.annotate(f"t{i}={tt.satisfied_at:g}s ({name})", (pos[k, 0], pos[k, 1]),
                        textcoords="offset points", xytext=(5, 5), fontsize=7)
    ax.set_aspect("equal")
    ax.set_xlabel(result.system.position_names[0])
    ax.set_ylabel(result.system.position_names[1])
    ax.grid(alpha=0.3)
    return ax


def plot_cbf(result, ax=None, regions=None):
    """Composed CBF b(x, t) along the run (nan where no Always task is active)."""
    ax = _axes(ax, (7, 3))
    ax.plot(result.times[:-1], result.cbf_values(), lw=1.2)
    ax.axhline(0, color="k", lw=0.8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("b(x, t)")
    ax.set_title(f"composed CBF ({result.controller_name})")
    ax.grid(alpha=0.3)
    return ax


def plot_robustness(result, ax=None, regions=None):
    """rho(psi)(t) of every task, with each task's window shaded."""
    from ..stl.decompose import decompose

    ax = _axes(ax, (7, 3.5))
    dec = decompose(result.spec, result.until)
    for (name, rho), task in zip(result.task_robustness().items(), dec.tasks, strict=True):
        (line,) = ax.plot(result.times, rho, lw=1.2, label=name)
        ax.axvspan(task.a, task.b, color=line.get_color(), alpha=0.06)
    ax.axhline(0, color="k", lw=0.8)
    lo = min(-3.0, float(np.nanmin([np.nanmin(r) for r in result.task_robustness().values()])))
    ax.set_ylim(max(lo, -20), None)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("rho(psi, t)")
    ax.set_title(f"task robustness ({result.controller_name})")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    return ax


def save_run_figures(result, outdir, regions=None) -> list:
    """Write trajectory.png, cbf.png and robustness.png to ``outdir``; return the paths."""
    from pathlib import Path

    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    paths = []
    for kind, fn, size in (("trajectory", plot_trajectory, (6, 5)), ("cbf", plot_cbf, (7, 3)),
                           ("robustness", plot_robustness, (7, 3.5))):
        fig, axes = file_axes(size)
        ax = fn(result, ax=axes[0][0], regions=regions)
        if kind == "trajectory":
            ax.legend(fontsize=8)
        fig.tight_layout()
        p = outdir / f"{kind}.png"
        fig.savefig(p, dpi=110)
        paths.append(p)
    return paths
