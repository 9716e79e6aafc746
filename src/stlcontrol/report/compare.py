"""Comparison outputs: comparison.json, comparison.csv and the overlaid figures."""

from __future__ import annotations

import json
from pathlib import Path

from ..jsonsafe import json_safe
from .tables import table_rows


def comparison_dict(results: dict) -> dict:
    """One object per method under its name, each with the keys of ``results.json`` and
    ``settings`` (the settings it ran with, under the scenario's key names)."""
    return {name: json_safe(r.to_dict()) for name, r in results.items()}


def comparison_rows(results: dict) -> list[list[str]]:
    """The table as rows (metric, one value per method) for the CSV file."""
    rows = [["metric", *results]]
    rows += [[row.key, *row.exact] for row in table_rows(results)]
    return rows


def save_comparison(results: dict, outdir: Path, regions=None, figures: bool = True) -> list:
    from .plots import draw_regions, file_axes, plot_cbf, plot_robustness, plot_trajectory

    outdir.mkdir(parents=True, exist_ok=True)
    paths = [outdir / "comparison.json", outdir / "comparison.csv"]
    paths[0].write_text(json.dumps(comparison_dict(results), indent=2) + "\n")
    paths[1].write_text("\n".join(",".join(r) for r in comparison_rows(results)) + "\n")
    if not figures:
        return paths
    # Fig. 2: all trajectories overlaid.
    fig, axs = file_axes((6, 6))
    ax = axs[0][0]
    draw_regions(ax, regions)
    for r in results.values():
        plot_trajectory(r, ax=ax, marks=False)
    ax.legend(fontsize=8)
    ax.set_title("trajectories")
    fig.tight_layout()
    fig.savefig(outdir / "trajectories.png", dpi=110)
    paths.append(outdir / "trajectories.png")
    # Figs. 3-4: one column per method (trajectory, CBF value, task robustness).
    n = len(results)
    fig, axes = file_axes((4.2 * n, 11), 3, n)
    for col, r in enumerate(results.values()):
        plot_trajectory(r, ax=axes[0][col], regions=regions)
        axes[0][col].set_title(r.controller_name)
        plot_cbf(r, ax=axes[1][col])
        plot_robustness(r, ax=axes[2][col])
    fig.tight_layout()
    fig.savefig(outdir / "panels.png", dpi=100)
    paths.append(outdir / "panels.png")
    return paths
