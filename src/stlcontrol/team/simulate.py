"""Closed-loop simulation of a team and its result.

The plant is exact under the zero-order hold (each agent's linear model sampled by
:func:`~stlcontrol.dynamics.exact_zoh`), stepped for all agents at once.
"""

from __future__ import annotations

import csv
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..dynamics import exact_zoh
from ..jsonsafe import json_safe
from .metrics import Separation, separation, separation_sampled, verdicts
from .model import TeamError


@dataclass(frozen=True, eq=False)
class TeamResult:
    """States, inputs, step records and metrics of one team run.

    Attributes
    ----------
    times : (K+1,) array
    states : (K+1, N, n) array
    inputs : (K, N, m) array, held over [times[k], times[k+1])
    step_times_s : (K,) array
        Wall time of each whole-team controller step.
    stats : list
        :class:`~stlcontrol.team.controller.StepStats` per step.
    tasks : list of dict
        Every task's verdict (:func:`~stlcontrol.team.metrics.verdicts`).
    sep : Separation
    events : list of dict
        Branch choices, cover assignments and visits.
    """

    scenario: Any
    times: np.ndarray
    states: np.ndarray
    inputs: np.ndarray
    step_times_s: np.ndarray
    stats: list
    tasks: list
    sep: Separation
    events: list = field(default_factory=list)
    wall_time_s: float = 0.0
    controller_name: str = ""

    @property
    def satisfied(self) -> bool:
        """Every task satisfied and no collision (samples and between them)."""
        return all(t["satisfied"] for t in self.tasks) and self.collisions == 0

    @property
    def collisions(self) -> int:
        return self.sep.collision_steps + self.sep.collisions_at_samples

    @property
    def solver_failures(self) -> int:
        return sum(s.failures for s in self.stats)

    def metrics(self) -> dict:
        """The team metrics (one flat dict)."""
        st = self.step_times_s
        sep = self.sep
        return {
            "agents": len(self.scenario.team),
            "tasks": len(self.tasks),
            "tasks_satisfied": sum(t["satisfied"] for t in self.tasks),
            "satisfied": self.satisfied,
            "min_robustness": min((t["robustness"] for t in self.tasks), default=np.inf),
            "separation": self.scenario.separation,
            "min_distance_samples": sep.min_samples,
            "min_distance": sep.min_between,
            "min_distance_time": sep.time,
            "min_distance_pair": list(sep.pair),
            "collisions_between_samples": sep.collision_steps,
            "collisions_at_samples": sep.collisions_at_samples,
            "colliding_pairs": sep.collision_pairs,
            "solver_failures": self.solver_failures,
            "relaxed_qps": sum(s.relaxed for s in self.stats),
            "qp_solves": sum(s.qp_solves for s in self.stats),
            "step_time_median_s": float(np.median(st)) if len(st) else 0.0,
            "step_time_max_s": float(np.max(st)) if len(st) else 0.0,
            "wall_time_s": self.wall_time_s,
        }

    def to_json(self, path: str | Path) -> None:
        data = {"scenario": self.scenario.name, "controller": self.controller_name,
                "metrics": self.metrics(), "tasks": self.tasks, "events": self.events,
                "dt": self.scenario.dt, "agents": list(self.scenario.team.names)}
        Path(path).write_text(json.dumps(json_safe(data), indent=2) + "\n")

    def to_csv(self, path: str | Path) -> None:
        """One row per sample: t, then ``name.state`` for every agent and state, then the
        inputs ``name.input`` (empty on the last row)."""
        team = self.scenario.team
        cols = [f"{a.name}.{s}" for a in team.agents for s in a.system.state_names]
        ins = [f"{a.name}.{s}" for a in team.agents for s in a.system.input_names]
        K1 = len(self.times)
        X = self.states.reshape(K1, -1)
        U = self.inputs.reshape(K1 - 1, -1)
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["t", *cols, *ins])
            for k in range(K1):
                u = [repr(float(v)) for v in U[k]] if k < K1 - 1 else [""] * len(ins)
                w.writerow([repr(float(self.times[k])), *(repr(float(v)) for v in X[k]), *u])


def simulate_team(scen, controller, progress=None) -> TeamResult:
    """Run ``controller`` (a :class:`~stlcontrol.team.controller.TeamController`) on the
    team of ``scen`` from its starts to ``scen.t_final``; score the run."""
    team = scen.team
    sys0 = team.agents[0].system
    if sys0.name == "unicycle":
        step = _unicycle_step
    elif sys0.linear is not None:
        A, B = sys0.linear
        Ad, Bd = exact_zoh(A, B, scen.dt)

        def step(X, U, dt):
            return X @ Ad.T + U @ Bd.T
    else:
        raise TeamError(f"agent {team.agents[0].name!r}: the team simulator steps linear"
                        f" models and unicycles (system {sys0.name!r} is neither)")
    K = int(round(scen.t_final / scen.dt))
    N, n, m = len(team), sys0.n, sys0.m
    X = np.zeros((K + 1, N, n))
    U = np.zeros((K, N, m))
    X[0] = np.array([a.x0 for a in team.agents])
    step_times = np.zeros(K)
    controller.reset()
    t_run = time.perf_counter()
    for k in range(K):
        t0 = time.perf_counter()
        U[k] = controller(k * scen.dt, X[k])
        step_times[k] = time.perf_counter() - t0
        X[k + 1] = step(X[k], U[k], scen.dt)
        if progress is not None:
            progress(k + 1, K)
    wall = time.perf_counter() - t_run
    times = scen.dt * np.arange(K + 1)
    if sys0.name == "unicycle":
        sep = separation_sampled(team.names, X, U, scen.dt, team.separation, _unicycle_step)
    else:
        P = X[:, :, controller.pos_idx]
        V = X[:, :, controller.vel_idx]
        sep = separation(team.names, P, V, U, scen.dt, team.separation)
    return TeamResult(scen, times, X, U, step_times, list(controller.stats),
                      verdicts(scen, X, scen.dt), sep, list(controller.events), wall,
                      controller.name)


def _unicycle_step(X: np.ndarray, U: np.ndarray, dt) -> np.ndarray:
    """Exact unicycle motion under a held (v, omega): arcs (straight where omega ~ 0).
    ``dt`` may be an array (sub-steps), broadcast against the agents."""
    x, y, th = X[..., 0], X[..., 1], X[..., 2]
    v, w = U[..., 0], U[..., 1]
    dt = np.asarray(dt, dtype=float)
    th1 = th + w * dt
    small = np.abs(w * dt) < 1e-9
    ws = np.where(small, 1.0, w)
    dx = np.where(small, v * dt * np.cos(th + 0.5 * w * dt), v / ws * (np.sin(th1) - np.sin(th)))
    dy = np.where(small, v * dt * np.sin(th + 0.5 * w * dt), v / ws * (np.cos(th) - np.cos(th1)))
    return np.stack([x + dx, y + dy, th1], axis=-1)


def build_team_controller(scen, centralised: bool = False, **overrides):
    """The decentralised :class:`~stlcontrol.team.controller.TeamController` of ``scen``
    (its ``[controller]`` settings, then ``overrides``), or with ``centralised`` the
    baseline :class:`~stlcontrol.team.controller.CentralisedController` with the same
    settings."""
    from dataclasses import replace

    from .controller import CentralisedController, TeamController
    from .tasks import plan_tasks

    config = scen.config()
    if overrides:
        try:
            config = replace(config, **overrides)
        except (TypeError, ValueError) as exc:
            raise TeamError(f"team controller settings: {exc}") from exc
    plan = plan_tasks(scen, team_d_safe(scen, config))
    cls = CentralisedController if centralised else TeamController
    return cls(scen.team, plan, scen.dt, config)


def team_d_safe(scen, config) -> float:
    return scen.team.separation * (1 + config.margin)
