"""Comparison outputs: comparison.json, comparison.csv and the overlaid figures."""

from __future__ import annotations

import json
from pathlib import Path

from ..jsonsafe import json_safe
from ..outputs import write_text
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
    from .plots import save_comparison_figures

    outdir.mkdir(parents=True, exist_ok=True)
    paths = [outdir / "comparison.json", outdir / "comparison.csv"]
    write_text(paths[0], json.dumps(comparison_dict(results), indent=2) + "\n")
    write_text(paths[1], "\n".join(",".join(r) for r in comparison_rows(results)) + "\n")
    if not figures:
        return paths
    return paths + save_comparison_figures(results, outdir, regions)
