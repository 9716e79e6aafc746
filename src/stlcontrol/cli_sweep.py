"""``stlcontrol sweep``: a Monte Carlo study / parameter sweep with a progress bar over runs."""

from __future__ import annotations

import sys
from pathlib import Path

import click
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from . import interrupt

out_console = Console(soft_wrap=True)
err_console = Console(soft_wrap=True, stderr=True)


def team_line(team: dict) -> str:
    """The team line of a team sweep's report (``summary.json``'s ``team`` block)."""
    dist = team["min_distance"]
    step = team["step_ms_median"]
    return (f"team: {team['tasks_satisfied']} of {team['tasks']} tasks satisfied,"
            f" {team['runs_with_collisions']} runs with collisions, least inter-agent"
            f" distance {'-' if dist is None else f'{dist:.4g}'},"
            f" {team['solver_failures']} solver failures, median team step"
            f" {'-' if step is None else f'{step:.3g}'} ms")


def _positive_int(ctx, param, value):
    if value is not None and value < 1:
        raise click.BadParameter(f"{value!r} must be a positive integer")
    return value


@click.command("sweep")
@click.argument("scenario")
@click.option("--samples", type=int, default=None, callback=_positive_int,
              help="Number of runs (default: the [sweep] table's samples).")
@click.option("--seed", type=click.IntRange(min=0), default=None,
              help="Seed of the draws and the noise (default: the table's seed).")
@click.option("--workers", type=click.IntRange(min=0), default=None,
              help="Dask LocalCluster worker processes (0: run in this process; default 2).")
@click.option("--scheduler", default=None, help="Address of a running Dask scheduler.")
@click.option("--out", "out", type=click.Path(file_okay=False), default="out/sweep",
              show_default=True, help="Directory for runs.parquet, summary.json, figures;"
              " rerunning with the same directory resumes.")
@click.option("--time-limit", type=click.FloatRange(min=0, min_open=True), default=None,
              help="Seconds per run (default: the table's time_limit).")
@click.option("--no-figures", is_flag=True,
              help="Skip the PNG figures (and delete an older sweep's figures in --out).")
@click.option("--no-early-stop", is_flag=True,
              help="Run every run to its end (default: stop a run once its spec is certainly"
                   " violated, recording when).")
def sweep_command(scenario, samples, seed, workers, scheduler, out, time_limit, no_figures,
                  no_early_stop):
    """Run the [sweep] table of SCENARIO: one row per run in OUT/runs.parquet, the success
    rate with its 95% Wilson interval in OUT/summary.json."""
    from .errors import STLError
    from .sweeps.api import sweep

    if workers is not None and scheduler is not None:
        err_console.print("[bold red]error:[/] give --workers or --scheduler, not both")
        sys.exit(2)
    progress = Progress(TextColumn("{task.description}"), BarColumn(),
                        TextColumn("{task.completed}/{task.total} runs"),
                        TextColumn("{task.fields[failed_text]}"),
                        TimeElapsedColumn(), console=out_console)
    state: dict = {"task": None, "failed": 0, "resumed": 0}

    def failed_text() -> str:
        # The bar sees only the rows made by this call; resumed rows are counted in the
        # summary line printed at the end.
        if state["resumed"]:
            return f"{state['resumed']} resumed, {state['failed']} of the new not satisfied"
        return f"{state['failed']} not satisfied"

    def on_start(done, total):
        state["resumed"] = done
        # the file name, not the path: the line must fit a narrow terminal
        state["task"] = progress.add_task(f"sweep {Path(scenario).name}", total=total,
                                          completed=done,
                                          failed_text=failed_text())

    def on_row(row, finished, total):
        state["failed"] += not row.get("satisfied")
        progress.update(state["task"], completed=finished, failed_text=failed_text())

    from .sweeps.api import sweep_figure_names

    older = set(sweep_figure_names(out))
    try:
        with progress:
            sweep(scenario, samples=samples, seed=seed, out=out, workers=workers,
                  scheduler=scheduler, time_limit=time_limit, figures=not no_figures,
                  on_row=on_row, on_start=on_start, stop_when_decided=not no_early_stop)
    except KeyboardInterrupt:
        err_console.print(f"interrupted: sweep {escape(scenario)}; the finished runs are in "
                          f"{escape(out)}/runs.parquet (rerun the same command to resume)",
                          highlight=False)
        interrupt.exit_interrupted()
    except (STLError, OSError) as exc:
        err_console.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False)
        sys.exit(2)
    except ImportError as exc:  # pyarrow, pandas or dask missing
        err_console.print(f"[bold red]error:[/] stlcontrol sweep needs the 'sweep' extra"
                          f" ({escape(str(exc))}): pip install 'stlcontrol[sweep]'",
                          highlight=False)
        sys.exit(2)
    import json

    s = json.loads((Path(out) / "summary.json").read_text())
    lo, hi = s["success_rate_wilson95"]
    made = s["timing"]["runs_executed"]
    out_console.print(
        f"{s['runs']} runs: success rate {s['success_rate']:.3f} (95% Wilson interval "
        f"{lo:.3f}-{hi:.3f}), {s['errors']} errors"
        # a team run has no violating-sample count (its collisions are on the team line)
        + ("; " if "team" in s else
           f", {s['violations']['runs_with_violations']} runs with violating samples; ")
        + (f"{s['timing']['runs_per_s']:.3g} runs/s over the {made} runs made now"
           if made else "no runs made now") + f" ({s['resumed_runs']} resumed)", highlight=False)
    if "team" in s:
        out_console.print(team_line(s["team"]), highlight=False)
    gone = sorted(older - set(sweep_figure_names(out)))
    if gone:
        out_console.print(f"removed {escape(', '.join(gone))} of an older sweep (not drawn by"
                          " this one)", highlight=False)
    kept = ["other_runs.parquet"] if (Path(out) / "other_runs.parquet").exists() else []
    written = ", ".join(["runs.parquet", *kept, "summary.json", *s.get("figures", [])])
    out_console.print(f"wrote {escape(written)} to {escape(out)}/", highlight=False)
