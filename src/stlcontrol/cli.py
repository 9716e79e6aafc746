"""The ``stlcontrol`` command: ``check`` a formula, ``monitor`` one online, ``run`` a scenario,
list ``scenarios``.

Every command is wrapped by :func:`_command`: bad input (an :class:`STLError`, an
:class:`OSError` or a :class:`UnicodeError`) prints ``error: ...`` on stderr and exits with
status 2, and Ctrl-C prints what was interrupted and exits with status 130. Any other
exception is a bug and keeps its traceback. A warning of stlcontrol's own
(:class:`~stlcontrol.errors.STLWarning`, e.g. a run shorter than its spec's horizon) is
printed as one ``warning: ...`` line on stderr.

Size: about 600 lines: one function per command (``run``, ``compare``, ``check``,
``monitor``, ``scenarios``, ``schema``) with the output writing and the Ctrl-C handling they
share; the sweep command is in :mod:`stlcontrol.cli_sweep`, the monitor's stdin loop in
:mod:`stlcontrol.cli_monitor`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re
import sys
import time
import warnings
from pathlib import Path

import click
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from . import interrupt
from .errors import STLError, STLWarning

# soft_wrap: never break a formula or a caret line in the middle (the caret must line up).
console = Console(soft_wrap=True)
# Errors and interrupt notes go to stderr, so that stdout holds only the command's report.
err_console = Console(stderr=True, soft_wrap=True)

#: Files ``run`` writes (results.json is moved into place last) and its figures.
RUN_FIGURES = ("trajectory.png", "cbf.png", "robustness.png", "trajectory.gif",
               "trajectory.mp4")
RUN_FILES = ("results.json", "trajectory.csv", *RUN_FIGURES)
#: Files ``compare`` writes.
COMPARE_FIGURES = ("trajectories.png", "panels.png")
COMPARE_FILES = ("comparison.json", "comparison.csv", *COMPARE_FIGURES)


@dataclasses.dataclass
class _Activity:
    """What the command is doing now, for the message printed on Ctrl-C (CLI-only state)."""

    doing: str = "starting"
    scenario: str | None = None
    method: str | None = None
    step: int = 0
    n_steps: int = 0
    dt: float = 0.0
    note: str = "nothing was written"

    def describe(self) -> str:
        if self.method is None:
            return f"interrupted while {self.doing}; {self.note}"
        return (f"interrupted: scenario {self.scenario}, method {self.method}, during step"
                f" {self.step + 1} of {self.n_steps} (t = {self.step * self.dt:g} s);"
                f" {self.note}")


_activity = _Activity()


def _fail(exc: BaseException) -> None:
    err_console.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False)
    sys.exit(2)


def _show_warning(fallback):
    """A ``warnings.showwarning`` that prints an :class:`STLWarning` as one ``warning: ...``
    line on stderr (no file name, no source line) and leaves other warnings to
    ``fallback``."""

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, STLWarning):
            err_console.print(f"[yellow]warning:[/] {escape(str(message))}", highlight=False)
        else:
            fallback(message, category, filename, lineno, file, line)

    return show


def _command(fn):
    """Run a command with the error and interrupt handling described in the module."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        global _activity
        _activity = _Activity()
        try:
            with warnings.catch_warnings():  # restores showwarning on the way out
                warnings.showwarning = _show_warning(warnings.showwarning)
                return fn(*args, **kwargs)
        except KeyboardInterrupt:
            err_console.print(escape(_activity.describe()), highlight=False)
            # Every output was already committed or discarded by its context manager.
            interrupt.exit_interrupted()
        except (STLError, OSError, UnicodeError) as exc:
            _fail(exc)
        finally:
            # A Ctrl-C that stopped this command must not stop the next simulate() in the
            # same process (CliRunner, a notebook).
            interrupt.clear()

    return wrapper


def _doing(what: str) -> None:
    _activity.doing = what
    _activity.method = None


@click.group()
@click.version_option(package_name="stlcontrol")
def main() -> None:
    """Signal Temporal Logic specifications to controllers."""


# A formula argument that looks like a file name (and has no operator a formula needs).
_PATH_LIKE = re.compile(r"\.(stl|txt)\s*\Z")
_FORMULA_CHARS = set("<>=&|()[]!~")


def _formula_text(arg: str) -> str:
    """The formula text of the ``check`` argument: the file's text if it names a file."""
    from .traceio import read_text

    p = Path(arg)
    try:
        is_dir, is_file = p.is_dir(), p.is_file()
    except OSError:  # e.g. a formula longer than a file name may be
        is_dir = is_file = False
    if is_dir:
        raise STLError(f"formula file {arg!r} is a directory")
    if is_file:
        return read_text(p, STLError)
    looks_like_path = _PATH_LIKE.search(arg) or (
        ("/" in arg or "\\" in arg) and not _FORMULA_CHARS & set(arg))
    if looks_like_path:
        raise STLError(f"formula file {arg!r} does not exist (pass the formula text itself,"
                       " or the path of an existing file)")
    return arg


def _positive_flag(value: float | None, flag: str) -> float | None:
    if value is not None and not (math.isfinite(value) and value > 0):
        raise STLError(f"{flag} {value!r} must be a positive finite number")
    return value


def _trace_dt(trace, dt: float | None) -> float:
    """The sample time: ``--dt``, or the step of the trace's time column; both must agree."""
    col = trace.time_column
    if dt is None:
        if trace.dt is None:
            why = (f"its {col!r} column has a single sample" if col else
                   "it has no 't' or 'time' column")
            raise STLError(f"{trace.source}: give --dt (the sample time): {why}")
        return trace.dt
    if trace.dt is not None and abs(trace.dt - dt) > 1e-6 * dt:
        raise STLError(f"--dt {dt:g} disagrees with the {col!r} column of {trace.source},"
                       f" whose step is {trace.dt:g}")
    return dt


@main.command()
@click.argument("formula")
@click.option("--trace", type=click.Path(exists=True, dir_okay=False),
              help="CSV file: a header of signal names, one row per sample; a 't' or 'time'"
                   " column holds the sample times.")
@click.option("--dt", type=float, default=None,
              help="Trace sample time [s] (default: the step of the trace's t/time column).")
@click.option("--until", type=click.Choice(["standard", "paper"]), default="standard",
              show_default=True, help="Until semantics.")
@click.option("--per-sample", "per_sample", type=click.Path(dir_okay=False), default=None,
              help="Write the robustness signal of the trace to this CSV file (time,"
                   " robustness, satisfied; one row per sample).")
@_command
def check(formula: str, trace: str | None, dt: float | None, until: str,
          per_sample: str | None = None) -> None:
    """Parse FORMULA (text or a file), show its fragment and decomposition, and evaluate it
    on a trace if one is given."""
    from .stl.decompose import decompose
    from .stl.parser import parse
    from .stl.semantics import robustness, satisfaction, satisfied
    from .traceio import read_trace

    _doing("checking the formula")
    _positive_flag(dt, "--dt")
    if per_sample and not trace:
        raise STLError("--per-sample needs --trace (the trace whose robustness to write)")
    text = _formula_text(formula)
    try:
        phi = parse(text)
    except STLError as exc:
        if text is formula:  # the formula text itself: the caret already shows where
            raise
        # A file: name it, as scenario errors name theirs ("bad.stl line 1, column 18: ...").
        sep = " " if str(exc).startswith("line ") else ": "
        raise STLError(f"{formula}{sep}{exc}") from exc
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
        tr = read_trace(trace, used=phi.signals())  # other columns may have gaps
        step = _trace_dt(tr, dt)
        length = (tr.n_samples - 1) * step
        if phi.horizon > length + 1e-9 * max(1.0, phi.horizon):
            # Empty windows would make G vacuously true: the verdict would mean nothing.
            raise STLError(
                f"{trace}: the trace lasts {length:g} s ({tr.n_samples} sample"
                f"{'s' * (tr.n_samples != 1)} of {step:g} s) but the formula's horizon is"
                f" {phi.horizon:g} s: its value at t = 0 is not decided by this trace"
            )
        t0 = 0.0 if tr.times is None else float(tr.times[0])
        rho = robustness(phi, tr.signals, step, until=until)
        console.print(f"robustness at t={t0:g}: {rho[0]:.6g}; satisfied: "
                      f"{satisfied(phi, tr.signals, step, until=until)}")
        if per_sample:
            import numpy as np

            from .cli_monitor import write_per_sample

            times = tr.times if tr.times is not None else t0 + step * np.arange(rho.shape[0])
            sat = satisfaction(phi, tr.signals, step, until=until)
            write_per_sample(per_sample, times, rho, sat)
            console.print(f"wrote the robustness at each of the {rho.shape[0]} samples to"
                          f" {escape(per_sample)} (windows past the end of the trace are"
                          " truncated)", highlight=False)


@main.command("monitor")
@click.argument("formula")
@click.option("--dt", type=float, required=True, help="Sample time [s] of the rows.")
@click.option("--bounds", "bounds", multiple=True, metavar="NAME=LO:HI",
              help="Declared range of a signal's future samples (repeatable; default"
                   " -inf:inf).")
@click.option("--stop-on-violation", is_flag=True,
              help="Exit with status 1 at the first sample that makes a violation certain.")
@_command
def monitor(formula: str, dt: float, bounds: tuple[str, ...], stop_on_violation: bool) -> None:
    """Monitor FORMULA (text or a file) online: read CSV rows (a header of signal names, an
    optional t/time column) from stdin, write time,lower,upper,delayed,verdict per sample."""
    from .cli_monitor import parse_bounds, run_monitor

    _doing("monitoring stdin")
    _positive_flag(dt, "--dt")
    text = _formula_text(formula)
    status = run_monitor(text, dt, parse_bounds(bounds), stop_on_violation,
                         sys.stdin, sys.stdout)
    if status:
        sys.exit(status)


@main.command("scenarios")
@_command
def list_scenarios() -> None:
    """List the shipped scenarios."""
    from .scenario import load_scenario, shipped_scenarios
    from .team.scenario import load_team_scenario, shipped_team_scenarios

    _doing("listing the scenarios")
    for name in shipped_scenarios():
        desc = " ".join(load_scenario(name).description.split())
        console.print(f"[bold]{name}[/]: {escape(desc)}", highlight=False)
    for name in shipped_team_scenarios():
        desc = " ".join(load_team_scenario(name).description.split())
        console.print(f"[bold]{name}[/] (team): {escape(desc)}", highlight=False)


@main.command("schema")
@_command
def schema() -> None:
    """Print the JSON Schema (draft 2020-12) of the scenario file format, for TOML editors
    (taplo, Even Better TOML): save it and name it in a file's first line, `#:schema PATH`."""
    import json

    from .scenario_schema import scenario_schema

    _doing("writing the schema")
    click.echo(json.dumps(scenario_schema(), indent=2))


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


def _progress(auto_refresh: bool = True) -> Progress:
    # `run` passes auto_refresh=False: rich's refresh thread takes the GIL in the middle of a
    # control step and shows up in that step's solve time (p99 ~10 ms instead of ~0.2 ms with
    # the SQP fast path); _ticker redraws from the loop instead, between steps.
    return Progress(TextColumn("{task.description}"), BarColumn(),
                    TextColumn("{task.completed}/{task.total} steps"), TimeElapsedColumn(),
                    console=console, transient=False, auto_refresh=auto_refresh)


def _ticker(bar: Progress, task, period_s: float = 0.1):
    """A ``progress(k, n)`` callback that redraws ``bar`` at most every ``period_s``."""
    last = [0.0]

    def tick(k: int, n: int) -> None:
        now = time.perf_counter()
        redraw = k == n or now - last[0] >= period_s
        if redraw:
            last[0] = now
        bar.update(task, completed=k, refresh=redraw)

    return tick


def _run_method(scen, method: str, bar: Progress, preset: str = "shared",
                label: str | None = None, strict: bool = False):
    """One closed-loop run. Ctrl-C only sets a flag while it runs (a solver would swallow
    the KeyboardInterrupt and record a failed solve); the loop raises it after the step."""
    from .runner import run_scenario

    steps = int(round(scen.t_final / scen.dt))
    label = label or method
    task = bar.add_task(f"{scen.name}: {label}", total=steps)
    _activity.scenario, _activity.method = scen.name, label
    _activity.step, _activity.n_steps, _activity.dt = 0, steps, scen.dt

    tick = _ticker(bar, task)

    def progress(k, n):
        _activity.step = k
        tick(k, n)

    with interrupt.deferred_sigint():
        result = run_scenario(scen, method, progress=progress, preset=preset, strict=strict)
        interrupt.check()
    interrupt.check()  # a Ctrl-C between the check above and the handler's removal
    _doing(f"reporting the run of scenario {scen.name} with method {method}")
    return result


def _load(scenario: str, overrides: tuple = ()):
    """Load the scenario and apply (flag, section, key, value) overrides, each validated as
    the same key in the file would be."""
    from .scenario import load_scenario, override

    _doing(f"loading scenario {scenario}")
    scen = load_scenario(scenario)
    for flag, section, key, value in overrides:
        if value is not None:
            scen = override(scen, flag, section, key, value)
    return scen


def _write_outputs(outdir: Path, write, last: str, candidates: tuple) -> list[Path]:
    """Write through a staging directory (``write(dir)`` returns the staged paths in display
    order), move everything into ``outdir`` at once with ``last`` last, and delete the files
    among ``candidates`` that an older run left and this one did not write."""
    from .outputs import StagedOutputs, remove_stale

    _doing(f"writing the outputs to {outdir}/")
    _activity.note = "no file of this run was written"
    with StagedOutputs(outdir) as stage:
        names = [p.name for p in write(stage.dir)]
        stage.commit(last=[last], before=interrupt.check)
    stale = remove_stale(outdir, candidates, names)
    if stale:
        console.print(f"removed {', '.join(p.name for p in stale)} of an older run (not"
                      " written by this one)", highlight=False)
    return [outdir / n for n in names]


@main.command()
@click.argument("scenario")
@click.option("--out", "out", type=click.Path(file_okay=False), default="out",
              show_default=True, help="Directory for results.json, trajectory.csv, figures.")
@click.option("--cbf", type=click.Choice(["hocbf", "dcbf"]), default=None,
              help="CBF variant (default: the scenario's).")
@click.option("--horizon", type=int, default=None, help="Prediction horizon in steps.")
@click.option("--solver", type=click.Choice(["ipopt", "sqp"]), default=None,
              help="Per-step solver: IPOPT or the SQP fast path (default: the scenario's).")
@click.option("--no-figures", is_flag=True,
              help="Skip the PNG figures (and delete an older run's figures in --out).")
@click.option("--method", default="decomposition", show_default=True,
              help="The controller: decomposition, cbf_only, robustness or milp (one method"
                   " of `compare`, alone; its settings as `compare` runs it with --preset"
                   " shared).")
@click.option("--strict", is_flag=True,
              help="Make the up-front checks errors (a start inside an obstacle, a deadline"
                   " out of reach at the bounds): exit 2 before the run.")
@click.option("--animate", is_flag=True,
              help="Also write trajectory.gif (and trajectory.mp4 where ffmpeg exists).")
@_command
def run(scenario: str, out: str, cbf: str | None, horizon: int | None, solver: str | None,
        no_figures: bool, method: str, strict: bool, animate: bool) -> None:
    """Simulate SCENARIO (a shipped name or a TOML path) with the decomposition controller,
    or with the one method given by --method."""
    from .cli_team import team_source

    if team_source(scenario) is not None:  # a [team] / [[agents]] scenario (docs/teams.md)
        from .cli_team import run_team

        if method != "decomposition" or cbf or horizon or solver:
            raise STLError("team scenarios run the decentralised team controller: --method,"
                           " --cbf, --horizon and --solver do not apply")
        _doing(f"running team scenario {scenario}")
        run_team(scenario, out, no_figures, console, animate=animate)
        return
    from .outputs import check_output_dir
    from .report.plots import save_run_figures
    from .runner import METHODS

    if method not in METHODS:
        raise STLError(f"--method {method!r} is not a method; choose from"
                       f" {', '.join(METHODS)}")
    scen = _load(scenario, (("--cbf", "controller", "cbf", cbf),
                            ("--horizon", "controller", "horizon", horizon),
                            ("--solver", "controller", "solver", solver)))
    if method == "milp" and scen.system().linear is None:
        raise STLError(f"--method milp: system {scen.system().name!r} is not linear (the MILP"
                       " baseline needs linear dynamics)")
    outdir = Path(out)
    check_output_dir(outdir, RUN_FILES)
    _activity.note = "no results.json was written"
    with _progress(auto_refresh=False) as bar:
        result = _run_method(scen, method, bar, strict=strict)
    console.print(metrics_table({method: result}, f"scenario {scen.name}"))

    def write(d: Path) -> list[Path]:
        result.to_json(d / "results.json")
        result.to_csv(d / "trajectory.csv")
        paths = [d / "results.json", d / "trajectory.csv"]
        if not no_figures:
            paths += save_run_figures(result, d, scen.regions)
        if animate:
            from .report.animate import save_animation

            paths += save_animation(result, d, scen.regions)
        return paths

    written = _write_outputs(outdir, write, "results.json", RUN_FIGURES)
    console.print(f"wrote {', '.join(p.name for p in written)} to {outdir}/", highlight=False)
    for line in run_warnings(result):
        console.print(f"[yellow]{escape(line)}[/]", highlight=False)


def run_warnings(result, shown: int = 5) -> list[str]:
    """Summary lines after the table: the first solver failures (time, status) and stalls."""
    lines = []
    fails = result.solver_failures_detail()
    if fails:
        lines.append(f"{len(fails)} solver failures (all in results.json):")
        lines += [f"  t={f['t']:g} s: {f['status']} ({f['iterations']} iterations)"
                  for f in fails[:shown]]
        if len(fails) > shown:
            lines.append(f"  ... {len(fails) - shown} more")
    retries = result.solver_retries_detail()
    if retries:
        rescued = sum(r["rescued"] for r in retries)
        lines.append(f"{len(retries)} steps retried from a cold start, {rescued} of them a"
                     " success only by the retry (solver_retries_detail in results.json)")
    for s in result.diagnostics.stalls:
        lines.append(f"stall: task {s.task} made no progress from t={s.t_start:g} s to"
                     f" t={s.t_end:g} s (rho {s.rho:.3g}) as its deadline neared")
    return lines


def _save_interrupted(results: dict, outdir: Path, pending: list[str]) -> str:
    """On Ctrl-C during ``compare``: keep the methods that finished in comparison.json, each
    marked ``"interrupted": true`` (the comparison they belong to is incomplete); write no
    CSV or figures, and delete an older comparison's, which would look like this one's.
    Returns the note for the interrupt message."""
    import json

    from .report.compare import comparison_dict

    data = {name: {**entry, "interrupted": True}
            for name, entry in comparison_dict(results).items()}

    def write(d: Path) -> list[Path]:
        (d / "comparison.json").write_text(json.dumps(data, indent=2) + "\n")
        return [d / "comparison.json"]

    _write_outputs(outdir, write, "comparison.json", COMPARE_FILES)
    return (f"kept {', '.join(results)} in {outdir}/comparison.json (marked"
                      f' "interrupted": true); not finished: {", ".join(pending)}')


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
@click.option("--no-figures", is_flag=True,
              help="Skip the PNG figures (and delete an older comparison's in --out).")
@_command
def compare(scenario: str, methods: str, out: str, milp_time_limit: float | None,
            preset: str, no_figures: bool) -> None:
    """Run every method on SCENARIO and print the paper's Table I, one column per method,
    and under it every setting in which a method differs from the decomposition."""
    from .outputs import check_output_dir
    from .report.compare import save_comparison
    from .report.tables import settings_differences
    from .runner import METHODS, method_label

    chosen = [m.strip() for m in methods.split(",") if m.strip()]
    if not chosen:
        raise STLError(f"--methods {methods!r} names no method; choose from"
                       f" {', '.join(METHODS)}")
    bad = [m for m in chosen if m not in METHODS]
    if bad:
        raise STLError(f"--methods: unknown method(s) {', '.join(map(repr, bad))}; choose from"
                       f" {', '.join(METHODS)}")
    scen = _load(scenario, (("--milp-time-limit", "milp", "time_limit", milp_time_limit),))
    outdir = Path(out)
    check_output_dir(outdir, COMPARE_FILES)
    asked, skipped = list(chosen), {}
    if "milp" in chosen and scen.system().linear is None:
        # Checked before the other methods run, so no work is thrown away.
        skipped["milp"] = (f"system {scen.system().name!r} is not linear (the MILP baseline"
                           " needs linear dynamics)")
        console.print(f"skipping milp: {skipped['milp']}", highlight=False)
        chosen = [m for m in chosen if m != "milp"]
    if not chosen:
        why = "; ".join(f"{m}: {reason}" for m, reason in skipped.items())
        raise STLError(f"nothing to compare: --methods {','.join(asked)} asked for"
                       f" {', '.join(asked)}, and every one was skipped ({why})")
    results = {}
    try:
        with _progress() as bar:
            for method in chosen:
                label = method_label(method, preset)
                results[label] = _run_method(scen, method, bar, preset=preset, label=label)
    except KeyboardInterrupt:
        if results:
            where = dataclasses.replace(_activity)  # what was interrupted, for the message
            interrupt.clear()  # that Ctrl-C is handled; a new one stops the saving too
            where.note = _save_interrupted(
                results, outdir,
                [method_label(m, preset) for m in chosen
                 if method_label(m, preset) not in results])
            vars(_activity).update(vars(where))
        raise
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

    def write(d: Path) -> list[Path]:
        return save_comparison(results, d, scen.regions, figures=not no_figures)

    written = _write_outputs(outdir, write, "comparison.json", COMPARE_FIGURES)
    console.print(f"wrote {', '.join(p.name for p in written)} to {out}/", highlight=False)


def _register_sweep() -> None:
    from .cli_sweep import sweep_command

    main.add_command(sweep_command)


_register_sweep()


def program() -> None:
    """The ``stlcontrol`` console entry point: :func:`main` as a process of its own."""
    interrupt.in_program = True
    main()


if __name__ == "__main__":  # pragma: no cover
    program()
