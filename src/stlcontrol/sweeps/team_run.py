"""One run of a team scenario's sweep (what a worker executes for a team job).

The run's table is the scenario with the run's values applied
(:func:`~stlcontrol.sweeps.team_spec.apply_team_params`); it is loaded, run by the team
controller of the sweep's method and scored as ``stlcontrol run`` scores it
(:meth:`~stlcontrol.team.simulate.TeamResult.metrics`). Any exception, and a run past its
time limit, is a row with ``error`` set.
"""

from __future__ import annotations

import os
import time
from typing import Any

import numpy as np

from .run import TRACE_STRIDE, Job, RunTimeout, blank_row, error_cells
from .team_spec import apply_team_params

#: Prefix of the per-task robustness columns of a team row (``rho:agent r1``,
#: ``rho:point 3``, ``rho:pair (r1, r4)``): the task holds when the value is >= 0.
TASK_RHO_PREFIX = "rho:"


def run_team_job(job: Job) -> dict:
    """Run one team job and return its row (never raises for a failed run).

    The row has the columns of every sweep row (:func:`~stlcontrol.sweeps.run.blank_row`):
    ``satisfied`` (every task satisfied and no collision, as ``stlcontrol run`` says),
    ``robustness`` (the least task robustness), ``solver_failures``, ``total_time_s`` (the
    columns of single-agent metrics that a team run has no value for stay null), then
    :data:`~stlcontrol.sweeps.run.TEAM_COLUMNS` and one ``rho:<task>`` per task.
    ``trace_x`` and ``trace_y`` hold every agent's positions at every fifth sample, the
    agents one after the other with a NaN between them (a plot breaks the line there).
    """
    from ..team import build_team_controller, parse_team_scenario, simulate_team

    row = blank_row(job, os.getpid())
    t0 = time.perf_counter()
    try:
        table = apply_team_params(job.data, job.params, job.seed, job.adds)
        scen = parse_team_scenario(table, f"<sweep run {job.index}>")
        controller = build_team_controller(scen, centralised=job.method == "centralised")
        deadline = t0 + job.time_limit

        def progress(k, n):
            if time.perf_counter() > deadline:
                raise RunTimeout(f"run exceeded its time limit of {job.time_limit:g} s at step"
                                 f" {k} of {n}")

        result = simulate_team(scen, controller, progress=progress)
        row.update(team_cells(result, time.perf_counter() - t0))
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # a failed run is a row, never a missing one
        kind = "timeout" if isinstance(exc, RunTimeout) else type(exc).__name__
        row.update(error_cells(exc, kind), total_time_s=time.perf_counter() - t0)
    return row


def team_cells(result, total_time_s: float) -> dict[str, Any]:
    """The metric cells of a finished team run (``result`` a
    :class:`~stlcontrol.team.simulate.TeamResult`)."""
    m = result.metrics()
    cells: dict[str, Any] = {
        "satisfied": bool(m["satisfied"]),
        "robustness": float(m["min_robustness"]),
        "solver_failures": int(m["solver_failures"]),
        "total_time_s": float(total_time_s),
        "error": None,
        "agents": int(m["agents"]),
        "tasks": int(m["tasks"]),
        "tasks_satisfied": int(m["tasks_satisfied"]),
        "min_distance": float(m["min_distance"]),
        "min_distance_time": float(m["min_distance_time"]),
        "min_distance_pair": ",".join(m["min_distance_pair"]),
        "min_distance_samples": float(m["min_distance_samples"]),
        "collisions": int(result.collisions),
        "collisions_between_samples": int(m["collisions_between_samples"]),
        "collisions_at_samples": int(m["collisions_at_samples"]),
        "colliding_pairs": int(m["colliding_pairs"]),
        "relaxed_qps": int(m["relaxed_qps"]),
        "qp_solves": int(m["qp_solves"]),
        "step_ms_median": 1e3 * float(m["step_time_median_s"]),
        "step_ms_max": 1e3 * float(m["step_time_max_s"]),
    }
    for task in result.tasks:
        cells[TASK_RHO_PREFIX + task["task"]] = float(task["robustness"])
    xs, ys = team_trace(result)
    cells["trace_x"], cells["trace_y"] = xs, ys
    return cells


def team_trace(result) -> tuple[list[float], list[float]]:
    """Every agent's positions at every :data:`TRACE_STRIDE`-th sample, agent after agent
    with a NaN between two agents."""
    sys0 = result.scenario.team.agents[0].system
    ix, iy = (sys0.state_index(n) for n in sys0.position_names[:2])
    xs: list[float] = []
    ys: list[float] = []
    for i in range(result.states.shape[1]):
        if i:
            xs.append(float("nan"))
            ys.append(float("nan"))
        xs.extend(float(v) for v in result.states[::TRACE_STRIDE, i, ix])
        ys.extend(float(v) for v in result.states[::TRACE_STRIDE, i, iy])
    return xs, ys


def team_summary(rows: list[dict]) -> dict:
    """The team block of a team sweep's ``summary.json``: over the runs that ran, the runs
    with a collision, the least inter-agent distance, the solver failures, the tasks
    satisfied and the median of the runs' step-time medians."""
    ok = [r for r in rows if not r.get("error")]
    dist = [float(r["min_distance"]) for r in ok if r.get("min_distance") is not None]
    steps = [float(r["step_ms_median"]) for r in ok if r.get("step_ms_median") is not None]
    return {
        "runs_with_collisions": sum(int(r.get("collisions") or 0) > 0 for r in ok),
        "min_distance": min(dist) if dist else float("nan"),
        "solver_failures": sum(int(r.get("solver_failures") or 0) for r in ok),
        "tasks": sum(int(r.get("tasks") or 0) for r in ok),
        "tasks_satisfied": sum(int(r.get("tasks_satisfied") or 0) for r in ok),
        "step_ms_median": float(np.median(steps)) if steps else float("nan"),
    }
