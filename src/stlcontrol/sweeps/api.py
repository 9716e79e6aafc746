"""``stlcontrol.sweep(scenario, ...)``: a Monte Carlo study or parameter sweep, resumable."""

from __future__ import annotations

import json
import math
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..errors import ScenarioError, STLError
from ..outputs import remove_stale
from ..stats import wilson_interval
from .run import Job, apply_params, run_key, run_seed
from .spec import SweepSpec, candidates, parse_sweep
from .store import RunStore
from .team_run import team_summary


def load_sweep(scenario: str | Path | dict) -> tuple[dict, str, SweepSpec]:
    """The scenario's raw table, its source name and its validated ``[sweep]`` table.

    ``scenario`` is a shipped name (a team scenario's too), a TOML path, or a table as
    :mod:`tomllib` reads one. A team scenario (a ``[team]`` or ``[[agents]]`` table) has a
    team sweep (:mod:`.team_spec`; ``spec.team`` is true).
    """
    from ..scenario import _SCHEMA, parse_scenario, read_scenario_table
    from ..team.scenario import is_team_table

    if isinstance(scenario, dict):
        data, source = scenario, str(scenario.get("name", "<table>"))
    else:
        data, source = read_scenario_table(_team_path(scenario) or scenario)
    if is_team_table(data):
        return _load_team_sweep(data, source)
    scen = parse_scenario(data, source)  # the scenario itself must be valid
    if "sweep" not in data:
        raise ScenarioError(f"{source}: no [sweep] table: add one to say what varies (see "
                            "docs/sweeps.md)")
    spec = parse_sweep(data["sweep"], source, tuple(scen.system().state_names),
                       tuple(_SCHEMA["controller"]), tuple(_SCHEMA["cbf_design"]),
                       scen.spec_text)
    check_values(data, source, spec)
    return data, source, spec


def _team_path(scenario: str | Path) -> Path | None:
    """The file of a shipped team scenario named ``scenario`` (not a path), or None."""
    from ..team.scenario import team_scenario_path

    if Path(scenario).is_file():
        return None
    return team_scenario_path(str(scenario))


def _load_team_sweep(data: dict, source: str) -> tuple[dict, str, SweepSpec]:
    from ..team import parse_team_scenario
    from .team_spec import check_team_values, parse_team_sweep

    parse_team_scenario(data, source)  # the scenario itself must be valid
    if "sweep" not in data:
        raise ScenarioError(f"{source}: no [sweep] table: add one to say what varies (see "
                            "docs/sweeps.md, 'Team scenarios')")
    spec = parse_team_sweep(data["sweep"], source, data)
    check_team_values(data, source, spec)
    return data, source, spec


def check_values(data: dict, source: str, spec: SweepSpec) -> None:
    """Before any run: apply every swept value (one parameter at a time, the others at their
    first value) and the fixed uncertainty to the scenario, and build what a run builds from
    them, so that a bad value is an error naming ``sweep.vary.<name>`` instead of a column of
    error rows."""
    from ..scenario import parse_scenario
    from ..sim.uncertainty import Plant

    adds = tuple(p.name for p in spec.parameters if p.add)
    # each value alone (the others keep the scenario's own values), so that an error names
    # the value that causes it; then the fixed uncertainty with no value applied
    # the fixed uncertainty first, with no value applied, so that its error names it
    checks: list[tuple[str, dict]] = [("sweep.uncertainty", {})]
    checks += [(f"sweep.vary.{p.name!r} = {v!r}{note}", {p.name: v})
               for p in spec.parameters for v, note in candidates(p)]
    for where, params in checks:
        try:
            table, unc = apply_params(data, params, 0, spec.uncertainty, adds)
            scen = parse_scenario(table, where)
            scen.program_config()
            Plant(scen.system(), scen.dt, unc)
        except ScenarioError as exc:
            raise ScenarioError(f"{source}: {exc}") from exc
        except (STLError, TypeError, ValueError) as exc:
            raise ScenarioError(f"{source}: {where}: {exc}") from exc


def plan_jobs(data: dict, spec: SweepSpec, samples: int | None = None,
              seed: int | None = None, time_limit: float | None = None,
              stop_when_decided: bool = True) -> list[Job]:
    """Every run of the sweep, in order, with its key."""
    seed = spec.seed if seed is None else seed
    adds = tuple(p.name for p in spec.parameters if p.add)
    stop = stop_when_decided and not spec.team  # a team run always runs to its end
    jobs = []
    for i, params in enumerate(spec.draws(samples, seed)):
        s = run_seed(seed, i)
        key = run_key(data, params, s, spec.method, spec.uncertainty, adds, stop)
        jobs.append(Job(i, key, data, params, s, spec.method,
                        spec.time_limit if time_limit is None else time_limit,
                        spec.uncertainty, adds, stop, spec.team))
    return jobs


def summarise(rows: list[dict], spec: SweepSpec, wall_s: float, workers: Any,
              executed: int | None = None) -> dict:
    """The numbers of ``summary.json`` (``executed``: runs made by this call, for the
    throughput; resumed rows took no time now)."""
    n = len(rows)
    ok = [r for r in rows if not r.get("error")]
    sat = sum(bool(r.get("satisfied")) for r in rows)
    lo, hi = wilson_interval(sat, n)
    viol = [int(r.get("violating_samples") or 0) for r in ok]
    times = [float(r["total_time_s"]) for r in ok if r.get("total_time_s") is not None]
    med = statistics.median(times) if times else float("nan")
    made = n if executed is None else executed
    return {
        "runs": n,
        "satisfied": sat,
        "success_rate": sat / n if n else float("nan"),
        "success_rate_wilson95": [lo, hi],
        "errors": n - len(ok),
        "error_kinds": sorted({str(r["error"]).split(":")[0] for r in rows if r.get("error")}),
        "violations": {
            "runs_with_violations": sum(v > 0 for v in viol),
            "mean_violating_samples": (sum(viol) / len(viol)) if viol else float("nan"),
            "max_violating_samples": max(viol) if viol else 0,
        },
        "timing": {"wall_s": wall_s, "runs_executed": made,
                   # no throughput when nothing ran (a sweep wholly resumed): null, not 0
                   "runs_per_s": made / wall_s if made and wall_s > 0 else float("nan"),
                   "run_total_s_median": med, "workers": workers},
        "design": spec.design,
        "parameters": [p.name for p in spec.parameters],
        **({"team": team_summary(rows)} if spec.team else {}),
    }


def sweep(scenario: str | Path | dict, *, samples: int | None = None, seed: int | None = None,
          out: str | Path | None = None, workers: int | None = None,
          scheduler: str | None = None, client=None, time_limit: float | None = None,
          figures: bool = True, on_row: Callable[[dict, int, int], None] | None = None,
          on_start: Callable[[int, int], None] | None = None,
          stop_when_decided: bool = True):
    """Run the ``[sweep]`` of ``scenario`` and return one row per run (a pandas DataFrame).

    Parameters
    ----------
    scenario : str, path or dict
        A shipped scenario name, a TOML file with a ``[sweep]`` table, or such a table as
        :func:`tomllib.loads` returns it.
    samples, seed, time_limit : optional
        Override the table's values.
    out : path, optional
        Directory for ``runs.parquet``, ``summary.json`` and the figures. Rerunning with the
        same directory skips the runs already there. Default: a temporary directory.
    workers : int, optional
        ``0`` runs in this process; ``K >= 1`` starts a Dask ``LocalCluster`` of K worker
        processes (default 2 when no ``scheduler``/``client`` is given).
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``).
    client : dask.distributed.Client, optional
        Use this client (a user's own cluster, e.g. from dask-jobqueue).
    on_row : callable, optional
        ``on_row(row, finished, total)`` after every finished run (progress bars).
    on_start : callable, optional
        ``on_start(already_done, total)`` before the first run.
    stop_when_decided : bool
        Stop each run once its spec is certainly violated (an online monitor on the true
        trajectory; ``simulate(stop_when_decided=True)``): its row then has ``decided_at``
        (the time of the verdict), ``robustness`` the monitor's upper bound then, and the
        distance of the prefix. False runs every run to its end.

    Rows with an error (a failed run, a timeout) are run again by a rerun into the same
    ``out``; their new row replaces the old one. Sweep figures in ``out`` that this call did
    not draw (all of them with ``figures=False``) are deleted, as ``stlcontrol run`` does.
    """
    from .. import interrupt
    from .engine import execute_dask, execute_serial

    data, source, spec = load_sweep(scenario)
    if samples is not None and (isinstance(samples, bool) or not isinstance(samples, int)
                                or samples < 1):
        raise ScenarioError(f"samples = {samples!r} must be a positive integer")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 0):
        raise ScenarioError(f"workers = {workers!r} must be an integer >= 0")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise ScenarioError(f"seed = {seed!r} must be an integer >= 0")
    if time_limit is not None and (isinstance(time_limit, bool)
                                   or not isinstance(time_limit, int | float)
                                   or not math.isfinite(time_limit) or time_limit <= 0):
        raise ScenarioError(f"time_limit = {time_limit!r} must be a positive number of seconds")
    jobs = plan_jobs(data, spec, samples, seed, time_limit, stop_when_decided)
    outdir = Path(out) if out is not None else Path(tempfile.mkdtemp(prefix="stlsweep-"))
    store = RunStore(outdir)
    done = store.done_keys()
    todo = [j for j in jobs if j.key not in done]
    finished = len(jobs) - len(todo)
    total = len(jobs)
    if on_start is not None:
        on_start(finished, total)

    def record(row: dict) -> None:
        nonlocal finished
        store.append(row)
        finished += 1
        if on_row is not None:
            on_row(row, finished, total)

    serial = workers == 0 and client is None and scheduler is None
    mode: Any = ("serial" if serial else "client" if client is not None
                 else scheduler or (workers or 2))
    t0 = time.perf_counter()
    try:
        with interrupt.deferred_sigint():
            if not todo:
                pass
            elif serial:
                execute_serial(todo, record)
            else:
                execute_dask(todo, record, workers=workers or 2, scheduler=scheduler,
                             client=client)
    finally:
        table = store.consolidate({j.key for j in jobs})  # valid also on Ctrl-C
    wall = time.perf_counter() - t0
    keys = {j.key for j in jobs}
    rows = [r for r in table.to_pylist() if r.get("key") in keys]
    summary = summarise(rows, spec, wall, mode, executed=finished - (len(jobs) - len(todo)))
    summary.update({"scenario": source, "resumed_runs": len(jobs) - len(todo),
                    "method": spec.method})
    _write_json(outdir / "summary.json", summary)
    drawn: list[str] = []
    if figures and rows:
        from ..report.sweep_plots import save_sweep_figures

        drawn = [p.name for p in save_sweep_figures(rows, _figure_scenario(data, source, spec),
                                                    outdir)]
        summary["figures"] = drawn
        _write_json(outdir / "summary.json", summary)
    # An older sweep's figures beside these rows would look like this sweep's.
    remove_stale(outdir, sweep_figure_names(outdir), drawn)
    import pandas as pd

    return pd.DataFrame(rows)


def _figure_scenario(data: dict, source: str, spec):
    """What the sweep figures draw the runs over: the scenario (its name and regions). For a
    team, the regions of its tasks as the file writes them; where the sweep varies the team's
    layout (``team.*``) each run's goals may lie elsewhere, and the name says so."""
    if spec.team:
        from types import SimpleNamespace

        from ..team import parse_team_scenario

        scen = parse_team_scenario(data, source)
        varied = sorted(p.name for p in spec.parameters if p.name.startswith("team."))
        name = scen.name + (f" (regions as written; {', '.join(varied)} varied)"
                            if varied else "")
        return SimpleNamespace(name=name, regions=scen.regions)
    from ..scenario import parse_scenario

    return parse_scenario(data, source)


def sweep_figure_names(outdir: str | Path) -> list[str]:
    """The names of the sweep figures in ``outdir`` (``sweep_trajectories.png``,
    ``sweep_success_<param>.png``), whichever sweep drew them."""
    d = Path(outdir)
    return sorted(p.name for p in [d / "sweep_trajectories.png",
                                   *d.glob("sweep_success_*.png")] if p.is_file())


def _write_json(path: Path, obj: dict) -> None:
    import os

    text = json.dumps(_jsonable(obj), indent=2) + "\n"
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj
