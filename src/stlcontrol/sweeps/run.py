"""One run of a sweep, as a pure function of a :class:`Job` (what a Dask worker executes).

A job carries the scenario's raw table (as read from TOML), the run's parameter values and
its seed; :func:`run_job` applies the values, simulates, and returns one row (a flat dict).
Any exception, and a run past its time limit, becomes a row with ``error`` set: a run is never
a missing row. Controllers are cached per worker process by their resolved recipe
(``runner.controller_recipe``): runs that differ only in x0 or noise, and whose program
settings as chosen from that x0 agree, reuse one built program.
"""

from __future__ import annotations

import copy
import hashlib
import json
import os
import re
import time
import traceback
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..errors import ScenarioError
from ..sim.uncertainty import Uncertainty
from .spec import mask_comments

#: Positions kept per row for the overlay figure: every n-th sample.
TRACE_STRIDE = 5


class RunTimeout(Exception):
    """A run exceeded its per-run time limit."""


@dataclass(frozen=True)
class Job:
    """Everything one run needs; picklable."""

    index: int
    key: str
    data: dict
    params: dict
    seed: int
    method: str
    time_limit: float
    fixed_uncertainty: tuple = ()
    adds: tuple[str, ...] = ()
    #: Stop a run once its spec is certainly violated (``simulate(stop_when_decided=True)``).
    stop_when_decided: bool = True
    #: A team scenario's run (:func:`~stlcontrol.sweeps.team_run.run_team_job`).
    team: bool = False


def run_key(data: dict, params: dict, seed: int, method: str, fixed: tuple = (),
            adds: tuple = (), stop_when_decided: bool = True) -> str:
    """A stable key of a run: everything that shapes its outcome (the scenario without its
    [sweep] table, the run's values and which of them add, its seed, the method, the fixed
    uncertainty, whether it stops at a certain violation: its robustness and distance are
    then of the prefix). The time limit is not part of it: a run that timed out is an error
    row, and error rows are run again on a rerun."""
    base = {k: v for k, v in data.items() if k != "sweep"}
    blob = json.dumps({"scenario": base, "params": params, "seed": seed, "method": method,
                       "fixed_uncertainty": [list(kv) for kv in fixed],
                       "adds": sorted(adds),
                       **({"stop_when_decided": True} if stop_when_decided else {})},
                      sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


def run_seed(sweep_seed: int, index: int) -> int:
    """The noise seed of run ``index`` (independent streams per run): 63 bits of
    ``SeedSequence([sweep_seed, index])``, so that it fits Parquet's int64. 32 bits (the
    first version) gave two runs of a 100 000-run sweep the same noise; with 63 bits the
    chance of any repeat among a million runs is about 5e-8."""
    return int(np.random.SeedSequence([sweep_seed, index]).generate_state(1, np.uint64)[0]
               >> np.uint64(1))


def _format_value(v) -> str:
    if isinstance(v, tuple | list):
        return "[" + ", ".join(repr(float(x)) for x in v) + "]"
    return repr(float(v))


def apply_params(data: dict, params: dict, seed: int, fixed: tuple = (),
                 adds: tuple[str, ...] = ()):
    """The scenario table with the run's values applied, and the run's Uncertainty.

    Parameters named in ``adds`` are added to the scenario's own value instead of replacing
    it (x0 entries and controller keys).
    """
    data = copy.deepcopy(data)
    data.pop("sweep", None)
    unc: dict[str, Any] = dict(fixed)
    unc["drag"] = dict(unc.get("drag", {}))
    state_names = None
    for name, value in params.items():
        head, _, rest = name.partition(".")
        add = name in adds
        if head == "x0" or name.startswith("x0["):
            m = re.fullmatch(r"x0\[(\d+)\]", name)
            if m is None and state_names is None:
                from ..dynamics import make_system

                params_ = {k: v for k, v in data["system"].items() if k != "kind"}
                state_names = list(make_system(data["system"]["kind"], **params_).state_names)
            i = int(m.group(1)) if m else list(state_names or ()).index(rest)
            x0 = list(data["simulation"]["x0"])
            x0[i] = (x0[i] + float(value)) if add else float(value)
            data["simulation"]["x0"] = x0
        elif head == "spec":
            text = data["spec"]["text"]
            pattern = re.compile(rf"\blet\s+{re.escape(rest)}\s*=\s*([^;]*);")
            # searched in the text without its comments, at the same offsets
            found = pattern.search(mask_comments(text))
            if found is None:
                raise ScenarioError(f"sweep parameter {name!r}: no `let {rest} = ...;` in the"
                                    " spec text")
            a, b = found.span(1)
            data["spec"]["text"] = text[:a] + _format_value(value) + text[b:]
        elif head in ("controller", "cbf_design"):
            table = data.setdefault(head, {})
            table[rest] = (_own_value(head, rest, table) + value) if add else value
        elif head == "uncertainty":
            if rest.startswith("drag."):
                unc["drag"][rest[5:]] = float(value)
            else:
                unc[rest] = value
        else:  # checked when the [sweep] table was parsed
            raise ScenarioError(f"sweep parameter {name!r} names nothing that can vary")
    unc["seed"] = seed
    for k in ("process_noise", "input_noise", "measurement_noise"):
        if isinstance(unc.get(k), list):
            unc[k] = tuple(unc[k])
    return data, Uncertainty(**unc)


def _own_value(section: str, key: str, table: dict):
    """The scenario's value of ``[section] key``, or the library's default when unset."""
    if key in table:
        return table[key]
    if section == "controller":
        from ..control.program import ProgramConfig as cls
    else:
        from ..control.supervisor import CBFDesign as cls  # type: ignore[assignment]
    default = cls.__dataclass_fields__[key].default
    if not isinstance(default, int | float) or isinstance(default, bool):
        raise ScenarioError(f"sweep: add = true on {section}.{key}, which has no numeric"
                            " default; set it in the scenario")
    return default


#: Columns of every row, so that the table has one schema whatever the outcomes.
METRIC_COLUMNS = ("satisfied", "robustness", "violating_samples", "distance",
                  "solve_ms_median", "solve_ms_p99", "solver_failures", "solver_retries",
                  "total_time_s", "decided_at",
                  "error", "error_traceback", "trace_x", "trace_y")
#: The team metrics of a team run's row (:mod:`.team_run`), after the columns above; their
#: Arrow types are :data:`stlcontrol.sweeps.store.TEAM_TYPES`.
TEAM_COLUMNS = ("agents", "tasks", "tasks_satisfied", "min_distance", "min_distance_time",
                "min_distance_pair", "min_distance_samples", "collisions",
                "collisions_between_samples", "collisions_at_samples", "colliding_pairs",
                "relaxed_qps", "qp_solves", "step_ms_median", "step_ms_max")


def blank_row(job: Job, worker_pid: int | None) -> dict[str, Any]:
    """A run's row before its outcome: who it is, its values (arrays as JSON text) and every
    metric column, None. Every row starts from this, so every row has the same cells."""
    row: dict[str, Any] = {"key": job.key, "index": job.index, "seed": job.seed,
                           "method": job.method, "worker_pid": worker_pid}
    row.update({f"param:{k}": _cell(v) for k, v in job.params.items()})
    row.update(dict.fromkeys(METRIC_COLUMNS))
    if job.team:
        row.update(dict.fromkeys(TEAM_COLUMNS))
    return row


def error_cells(exc: BaseException, kind: str | None = None) -> dict[str, Any]:
    """The cells of a failed run: not satisfied, the error (``kind``, default the exception's
    class name) and the end of its traceback."""
    return {"satisfied": False, "error": f"{kind or type(exc).__name__}: {exc}",
            "error_traceback": "".join(traceback.format_exception(exc))[-2000:]}


_CACHE: dict[str, Any] = {}


def _controller(scenario, method: str):
    """The run's controller, built once per process for every distinct recipe.

    The key is the resolved recipe (``runner.controller_recipe``: the program settings as
    ``default_config`` chooses them from this run's x0, the ``[methods.*]`` tables, the CBF
    design, ...), not the raw tables: a run's outcome must not depend on which runs its
    worker did before. Runs whose recipes agree (``paper``'s jittered starts all give one
    program) share the build.
    """
    from ..runner import build_from_recipe, controller_recipe

    recipe = controller_recipe(scenario, method)
    shape = repr(recipe)
    if shape not in _CACHE:
        if len(_CACHE) > 8:
            _CACHE.clear()
        _CACHE[shape] = build_from_recipe(scenario, recipe)
    return _CACHE[shape]


def run_job(job: Job) -> dict:
    """Run one job and return its row (never raises for a failed run)."""
    if job.team:  # a team run: team_run.run_team_job (the engine calls execute_job)
        raise ScenarioError(f"run {job.index}: a team scenario's job goes to"
                            " stlcontrol.sweeps.team_run.run_team_job")
    from ..scenario import parse_scenario
    from ..sim.simulate import simulate

    row = blank_row(job, os.getpid())
    t0 = time.perf_counter()
    try:
        data, unc = apply_params(job.data, job.params, job.seed, job.fixed_uncertainty,
                                 job.adds)
        scen = parse_scenario(data, f"<sweep run {job.index}>")
        t_setup = time.perf_counter()
        ctrl = _controller(scen, job.method)
        setup = time.perf_counter() - t_setup
        deadline = t0 + job.time_limit

        def progress(k, n):
            if time.perf_counter() > deadline:
                raise RunTimeout(f"run exceeded its time limit of {job.time_limit:g} s at step"
                                 f" {k} of {n}")

        res = simulate(ctrl.system, ctrl, np.asarray(scen.x0), scen.t_final, scen.dt,
                       spec=scen.formula(), until=scen.until, progress=progress,
                       uncertainty=unc, stop_when_decided=job.stop_when_decided)
        res = replace(res, setup_time_s=setup)
        m = res.metrics
        row.update({
            "satisfied": bool(m.satisfied),
            "robustness": float(m.robustness["standard"]),
            "violating_samples": int(m.violating_samples),
            "distance": float(m.distance),
            "solve_ms_median": float(m.solve_time_ms["median"]),
            "solve_ms_p99": float(m.solve_time_ms["p99"]),
            "solver_failures": int(m.solver_failures),
            "solver_retries": int(m.solver_retries),
            "total_time_s": float(res.wall_time_s + setup),
            "decided_at": None,
            "error": None,
        })
        if res.early_verdict is not None:
            # stopped at a certain violation: the robustness of every continuation is at
            # most the monitor's upper bound then (the prefix's own value is not the run's)
            row["decided_at"] = float(res.early_verdict["time"])
            row["robustness"] = float(res.early_verdict["upper"])
        for task, tt in m.task_times.items():
            row[f"t_satisfied:{task}"] = (None if tt.satisfied_at is None
                                          else float(tt.satisfied_at))
        pos = res.positions()
        if pos is not None:
            row["trace_x"] = [float(v) for v in pos[::TRACE_STRIDE, 0]]
            if pos.shape[1] > 1:
                row["trace_y"] = [float(v) for v in pos[::TRACE_STRIDE, 1]]
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # a failed run is a row, never a missing one
        kind = "timeout" if isinstance(exc, RunTimeout) else type(exc).__name__
        row.update(error_cells(exc, kind), total_time_s=time.perf_counter() - t0)
    return row


def _cell(v):
    if isinstance(v, tuple | list):
        return json.dumps([float(x) for x in v])
    return v
