"""Comparison outputs: comparison.json, comparison.csv and the overlaid figures."""

from __future__ import annotations

import json
from pathlib import Path

from ..sim.result import _clean


def comparison_dict(results: dict) -> dict:
    """One object per method under its name, each with the keys of ``results.json``."""
    return {name: _clean(r.to_dict()) for name, r in results.items()}


def comparison_rows(results: dict) -> list[list[str]]:
    """The table as rows (metric, one value per method) for the CSV file."""
    names = list(results)
    rows = [["metric", *names]]
    first = next(iter(results.values()))
    for task in first.metrics.task_times:
        for key in ("satisfied_at", "first_entry"):
            vals = []
            for r in results.values():
                tt = r.metrics.task_times.get(task)
                v = None if tt is None else getattr(tt, key)
                vals.append("" if v is None else f"{v:g}")
            rows.append([f"{task}.{key}", *vals])
    for label, fn in (
        ("satisfied", lambda r: str(r.metrics.satisfied)),
        ("distance", lambda r: f"{r.metrics.distance:.6g}"),
        ("violating_samples", lambda r: str(r.metrics.violating_samples)),
        ("violating_time_s", lambda r: f"{r.metrics.violating_time_s:g}"),
        ("robustness.standard", lambda r: f"{r.metrics.robustness['standard']:.6g}"),
        ("robustness.paper", lambda r: f"{r.metrics.robustness['paper']:.6g}"),
        ("robustness.observable", lambda r: f"{r.metrics.robustness['observable']:.6g}"),
        ("solve_time_ms.median", lambda r: f"{r.metrics.solve_time_ms['median']:.4g}"),
        ("solve_time_ms.p99", lambda r: f"{r.metrics.solve_time_ms['p99']:.4g}"),
        ("total_time_s", lambda r: f"{r.wall_time_s + r.setup_time_s:.4g}"),
        ("solver_failures", lambda r: str(r.metrics.solver_failures)),
    ):
        rows.append([label, *[fn(r) for r in results.values()]])
    return rows


def save_comparison(results: dict, outdir: Path, regions=None, figures: bool = True) -> list:
    from .plots import save_comparison_figures

    outdir.mkdir(parents=True, exist_ok=True)
    paths = [outdir / "comparison.json", outdir / "comparison.csv"]
    paths[0].write_text(json.dumps(comparison_dict(results), indent=2) + "\n")
    paths[1].write_text("\n".join(",".join(r) for r in comparison_rows(results)) + "\n")
    if not figures:
        return paths
    return paths + save_comparison_figures(results, outdir, regions)
