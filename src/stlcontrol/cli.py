"""The ``stlcontrol`` command: ``check`` a formula, ``run`` a scenario, list ``scenarios``."""

from __future__ import annotations

import sys
from pathlib import Path

import click
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from .errors import STLError

# soft_wrap: never break a formula or a caret line in the middle (the caret must line up).
console = Console(soft_wrap=True)


def _fail(exc: Exception) -> None:
    console.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False)
    sys.exit(2)


@click.group()
@click.version_option(package_name="stlcontrol")
def main() -> None:
    """Signal Temporal Logic specifications to controllers."""


@main.command()
@click.argument("formula")
@click.option("--trace", type=click.Path(exists=True, dir_okay=False),
              help="CSV file with a header of signal names (one column per signal).")
@click.option("--dt", type=float, default=1.0, show_default=True, help="Trace sample time.")
@click.option("--until", type=click.Choice(["standard", "paper"]), default="standard",
              show_default=True, help="Until semantics.")
def check(formula: str, trace: str | None, dt: float, until: str) -> None:
    """Parse FORMULA (text or a file), show its fragment and decomposition, and evaluate it
    on a trace if one is given."""
    import numpy as np

    from .stl.decompose import decompose
    from .stl.parser import parse
    from .stl.semantics import robustness, satisfied

    text = Path(formula).read_text() if Path(formula).is_file() else formula
    try:
        phi = parse(text)
        console.print(f"[bold]formula:[/] {escape(str(phi))}", highlight=False)
        console.print(f"horizon: {phi.horizon:g} s; signals: {', '.join(sorted(phi.signals()))}")
        try:
            dec = decompose(text, until=until)
            console.print("fragment: inside the supported fragment (Problem 1)")
            console.print(escape(str(dec)), highlight=False)
        except STLError as exc:
            console.print(f"fragment: outside the supported fragment\n{escape(str(exc))}",
                          highlight=False)
        if trace:
            data = np.genfromtxt(trace, delimiter=",", names=True)
            tr = {n: np.atleast_1d(data[n]).astype(float) for n in data.dtype.names}
            rho = robustness(phi, tr, dt, until=until)
            console.print(f"robustness at t=0: {rho[0]:.6g}; satisfied: "
                          f"{satisfied(phi, tr, dt, until=until)}")
    except ValueError as exc:  # every stlcontrol error is a ValueError with a clear message
        _fail(exc)


@main.command("scenarios")
def list_scenarios() -> None:
    """List the shipped scenarios."""
    from .scenario import load_scenario, shipped_scenarios

    for name in shipped_scenarios():
        desc = " ".join(load_scenario(name).description.split())
        console.print(f"[bold]{name}[/]: {escape(desc)}", highlight=False)


def metrics_table(results: dict, title: str) -> Table:
    """Table I: one column per method (rows from :func:`stlcontrol.report.tables.table_rows`)."""
    from .report.tables import table_rows

    table = Table(title=title)
    table.add_column("metric")
    for name in results:
        table.add_column(escape(name), justify="right")
    for row in table_rows(results):
        table.add_row(escape(row.label), *row.shown)
    return table


def _progress() -> Progress:
    return Progress(TextColumn("{task.description}"), BarColumn(),
                    TextColumn("{task.completed}/{task.total} steps"), TimeElapsedColumn(),
                    console=console, transient=False)


@main.command()
@click.argument("scenario")
@click.option("--out", "out", type=click.Path(file_okay=False), default="out",
              show_default=True, help="Directory for results.json, trajectory.csv, figures.")
@click.option("--cbf", type=click.Choice(["hocbf", "dcbf"]), default=None,
              help="CBF variant (default: the scenario's).")
@click.option("--horizon", type=int, default=None, help="Prediction horizon in steps.")
@click.option("--no-figures", is_flag=True, help="Skip the PNG figures.")
def run(scenario: str, out: str, cbf: str | None, horizon: int | None,
        no_figures: bool) -> None:
    """Simulate SCENARIO (a shipped name or a TOML path) with the decomposition controller."""
    from .report.plots import save_run_figures
    from .runner import run_scenario
    from .scenario import load_scenario

    overrides = {k: v for k, v in (("cbf", cbf), ("horizon", horizon)) if v is not None}
    try:
        scen = load_scenario(scenario)
        steps = int(round(scen.t_final / scen.dt))
        with _progress() as bar:
            task = bar.add_task(f"{scen.name}: decomposition", total=steps)
            result = run_scenario(scen, progress=lambda k, n: bar.update(task, completed=k),
                                  **overrides)
    except ValueError as exc:  # every stlcontrol error is a ValueError with a clear message
        _fail(exc)
    outdir = Path(out)
    outdir.mkdir(parents=True, exist_ok=True)
    console.print(metrics_table({"decomposition": result}, f"scenario {scen.name}"))
    (outdir / "results.json").write_text(result.to_json() + "\n")
    result.to_csv(outdir / "trajectory.csv")
    written = ["results.json", "trajectory.csv"]
    if not no_figures:
        written += [p.name for p in save_run_figures(result, outdir, scen.regions)]
    console.print(f"wrote {', '.join(written)} to {outdir}/", highlight=False)
    failures = result.metrics.solver_failures
    if failures:
        console.print(f"[yellow]{failures} solver failures: see results.json[/]")


@main.command()
@click.argument("scenario")
@click.option("--methods", default=",".join(("decomposition", "cbf_only", "robustness", "milp")),
              show_default=True, help="Comma-separated methods to run.")
@click.option("--out", "out", type=click.Path(file_okay=False), default="out/compare",
              show_default=True, help="Directory for comparison.json/.csv and figures.")
@click.option("--milp-time-limit", type=float, default=None,
              help="Override the scenario's MILP time limit [s].")
@click.option("--preset", type=click.Choice(["shared", "paper-pure"]), default="shared",
              show_default=True,
              help="shared: every NLP method with the scenario's shared settings; paper-pure:"
                   " the paper's forms, without the motion cost (K_v = 0).")
@click.option("--no-figures", is_flag=True, help="Skip the PNG figures.")
def compare(scenario: str, methods: str, out: str, milp_time_limit: float | None,
            preset: str, no_figures: bool) -> None:
    """Run every method on SCENARIO and print the paper's Table I, one column per method,
    and under it every setting in which a method differs from the decomposition."""
    from .report.compare import save_comparison
    from .report.tables import settings_differences
    from .runner import METHODS, method_label, run_scenario
    from .scenario import load_scenario

    chosen = [m.strip() for m in methods.split(",") if m.strip()]
    bad = [m for m in chosen if m not in METHODS]
    if bad or not chosen:
        _fail(ValueError(f"unknown method(s) {bad}; choose from {', '.join(METHODS)}"))
    try:
        scen = load_scenario(scenario)
        steps = int(round(scen.t_final / scen.dt))
        results = {}
        if "milp" in chosen and scen.system().linear is None:
            # Checked before the other methods run, so no work is thrown away.
            console.print(f"skipping milp: system {scen.system().name!r} is not linear (the"
                          " MILP baseline needs linear dynamics)", highlight=False)
            chosen = [m for m in chosen if m != "milp"]
        with _progress() as bar:
            for method in chosen:
                label = method_label(method, preset)
                task = bar.add_task(f"{scen.name}: {label}", total=steps)
                overrides = {}
                if method == "milp" and milp_time_limit is not None:
                    overrides["time_limit"] = milp_time_limit
                results[label] = run_scenario(
                    scen, method, progress=lambda k, n, task=task: bar.update(task, completed=k),
                    preset=preset, **overrides)
    except ValueError as exc:  # every stlcontrol error is a ValueError with a clear message
        _fail(exc)
    title = f"scenario {scen.name}: comparison (Table I), preset {preset}"
    console.print(metrics_table(results, title))
    console.print("[bold]settings[/] (every setting in which a method differs from the"
                  " reference):")
    for line in settings_differences(results):
        console.print(f"  {escape(line)}", highlight=False)
    for name, r in results.items():
        i = r.solver_info
        if "status" in i:
            first = i.get("time_to_first_plan_s")
            first_text = ("" if first is None else
                          f", time to first satisfying plan {first:.1f} s")
            console.print(f"{name}: {escape(str(i['status']))}, solution found:"
                          f" {i.get('has_solution')}, gap {i.get('gap', float('nan')):.3g},"
                          f" {i.get('n_binaries')} binaries, {i.get('n_constraints')} rows,"
                          f" solve {i.get('solve_time_s', float('nan')):.1f} s{first_text}",
                          highlight=False)
    written = save_comparison(results, Path(out), scen.regions, figures=not no_figures)
    console.print(f"wrote {', '.join(p.name for p in written)} to {out}/", highlight=False)


def _register_sweep() -> None:
    from .cli_sweep import sweep_command

    main.add_command(sweep_command)


_register_sweep()


if __name__ == "__main__":  # pragma: no cover
    main()
