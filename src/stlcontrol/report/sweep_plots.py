"""Figures of a sweep: every trajectory on the layout, and success rate per swept parameter.

Drawn on :class:`matplotlib.figure.Figure` objects (no pyplot, no backend chosen at import),
so they work in scripts, notebooks and on machines without a screen.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..stats import wilson_interval
from .plots import draw_regions, fit_halfplanes, label_halfplanes

SUCCESS, FAILURE = "#1b9e77", "#d95f02"  # colour-blind-safe pair (ColorBrewer Dark2)


def plot_overlay(rows: list[dict], regions=(), ax=None):
    """Every run's path on the layout, coloured by whether it met the spec."""
    if ax is None:
        ax = Figure(figsize=(7, 6)).add_subplot()
    # the run figures' own drawing: balls, boxes and half-planes alike
    draw_regions(ax, regions)
    n_ok = n_bad = 0
    for r in rows:
        xs, ys = r.get("trace_x"), r.get("trace_y")
        if not xs or not ys:
            continue
        ok = bool(r.get("satisfied"))
        n_ok, n_bad = n_ok + ok, n_bad + (not ok)
        ax.plot(xs, ys, color=SUCCESS if ok else FAILURE, lw=0.6, alpha=0.35 if ok else 0.8,
                zorder=2 if ok else 3)
    ax.plot([], [], color=SUCCESS, label=f"satisfied ({n_ok})")
    ax.plot([], [], color=FAILURE, label=f"not satisfied or failed ({n_bad})")
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    fit_halfplanes(ax, regions)
    label_halfplanes(ax, regions)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{len(rows)} runs")
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, frameon=False)
    return ax


def _param_values(rows: list[dict], col: str):
    vals = []
    for r in rows:
        v = r.get(col)
        if isinstance(v, str):
            try:
                v = json.loads(v)
            except ValueError:
                pass
        vals.append(v)
    return vals


def param_unit(name: str, position_names=("x", "y", "z")) -> str:
    """Unit of a swept parameter (a ``[sweep.vary]`` name), for the axis label: metres for a
    start position, seconds for times, steps for horizons; a noise level is in the units of
    the states it is added to; anything else is in the scenario's own units."""
    last = name.rsplit(".", 1)[-1]
    if name.startswith("x0.") and last in tuple(position_names):
        return "m"
    if name.startswith("x0"):
        return "state units"
    if name.startswith("uncertainty.") and last.endswith("noise"):
        return "std, state units" if last != "input_noise" else "std, input units"
    if last in ("step_dt", "dt", "t_final", "lead", "min_ramp"):
        return "s"
    if last == "horizon":
        return "steps"
    if last == "input_gain":
        return "factor"
    return "scenario units"


def _count(ax, x: float, n: int) -> None:
    """Write ``n = <runs>`` above a point at the top of the axes."""
    ax.annotate(f"n = {n}", (x, 1.0), xycoords=("data", "axes fraction"), xytext=(0, -2),
                textcoords="offset points", ha="center", va="top", fontsize=7, color="0.3")


def plot_success_vs(rows: list[dict], col: str, ax=None, bins: int = 6,
                    position_names=("x", "y", "z")):
    """Success rate with 95% Wilson intervals against one swept parameter (binned when the
    parameter takes more than ``bins`` distinct values), the number of runs of each point
    (``n = ...``) written at the top, the parameter's unit (:func:`param_unit`) on the
    x-axis."""
    if ax is None:
        ax = Figure(figsize=(6, 4)).add_subplot()
    vals = _param_values(rows, col)
    sat = np.array([bool(r.get("satisfied")) for r in rows])
    numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in vals)
    if numeric:
        x = np.asarray(vals, float)
        distinct = np.unique(x)
        if distinct.size <= bins:
            groups = [(float(d), x == d) for d in distinct]
        else:
            edges = np.linspace(x.min(), x.max(), bins + 1)
            idx = np.clip(np.digitize(x, edges[1:-1]), 0, bins - 1)
            groups = [(0.5 * (edges[i] + edges[i + 1]), idx == i) for i in range(bins)]
        centres, rates, lo, hi = [], [], [], []
        for c, mask in groups:
            n = int(mask.sum())
            if n == 0:
                continue
            k = int(sat[mask].sum())
            a, b = wilson_interval(k, n)
            centres.append(c)
            rates.append(k / n)
            lo.append(k / n - a)
            hi.append(b - k / n)
        ax.errorbar(centres, rates, yerr=[lo, hi], fmt="o-", color="#7570b3", capsize=3)
        for c, mask in groups:
            if mask.sum():
                _count(ax, c, int(mask.sum()))
    else:
        labels = sorted({str(v) for v in vals})
        for i, lab in enumerate(labels):
            mask = np.array([str(v) == lab for v in vals])
            k, n = int(sat[mask].sum()), int(mask.sum())
            a, b = wilson_interval(k, n)
            ax.errorbar([i], [k / n], yerr=[[k / n - a], [b - k / n]], fmt="o", capsize=3,
                        color="#7570b3")
            _count(ax, i, n)
        ax.set_xticks(range(len(labels)), labels, rotation=30, fontsize=7)
    ax.set_ylim(-0.05, 1.12)  # room for the counts above a rate of 1
    name = col.removeprefix("param:")
    ax.set_xlabel(f"{name} [{param_unit(name, position_names)}]")
    ax.set_ylabel("success rate [fraction of runs] (95% Wilson interval)")
    ax.set_title(f"success rate against {col.removeprefix('param:')}")
    ax.grid(alpha=0.3)
    return ax


def save_sweep_figures(rows: list[dict], scenario, outdir: str | Path) -> list[Path]:
    """Write ``sweep_trajectories.png`` and one ``sweep_success_<param>.png`` per parameter."""
    outdir = Path(outdir)
    written = []
    ax = plot_overlay(rows, getattr(scenario, "regions", ()))
    ax.set_title(f"{scenario.name}: {len(rows)} runs")
    path = outdir / "sweep_trajectories.png"
    ax.figure.savefig(path, dpi=120, bbox_inches="tight")
    written.append(path)
    cols = sorted({k for r in rows for k in r if k.startswith("param:")})
    for col in cols:
        ax = plot_success_vs(rows, col)
        safe = "".join(ch if ch.isalnum() else "_" for ch in col.removeprefix("param:"))
        path = outdir / f"sweep_success_{safe}.png"
        ax.figure.savefig(path, dpi=120, bbox_inches="tight")
        written.append(path)
    return written
