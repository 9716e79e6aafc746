"""The result of a closed-loop simulation: time-response data as one object."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from ..control.base import StepInfo
from ..errors import ConfigError
from ..jsonsafe import json_safe
from ..outputs import write_text
from ..stl.ast import Formula


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Times, states, inputs and per-step solver diagnostics of one run.

    Attributes
    ----------
    times : (K+1,) array
    states : (K+1, n) array
    inputs : (K, m) array; ``inputs[k]`` is held on [times[k], times[k+1])
    steps : tuple of StepInfo, one per control step
    wall_time_s : float
        Wall time of the whole closed loop (controller set-up excluded; see ``setup_time_s``).
    solver_info : dict
        Method-specific solver facts (for the MILP: status, gap, model size).
    uncertainty : dict
        The run's noise, disturbances and model mismatch (empty for the nominal plant).
    settings : dict
        The settings the controller ran with, under the scenario's key names (filled by
        :func:`stlcontrol.runner.run_scenario`; empty for a bare :func:`simulate`).
    """

    system: Any
    spec: Formula
    controller_name: str
    dt: float
    times: np.ndarray
    states: np.ndarray
    inputs: np.ndarray
    steps: tuple[StepInfo, ...]
    wall_time_s: float
    final_state: Any = field(default=None, repr=False)
    setup_time_s: float = 0.0
    until: str = "standard"
    solver_info: dict = field(default_factory=dict)
    uncertainty: dict = field(default_factory=dict)
    settings: dict = field(default_factory=dict)
    #: ``simulate(stop_when_decided=True)`` stopped the run: ``{"time", "lower", "upper"}``,
    #: the robustness interval when the violation became certain; None: ran to t_final.
    early_verdict: dict | None = None

    def trace(self) -> dict[str, np.ndarray]:
        """The state trajectory as a trace (state name -> samples) for the semantics."""
        return {name: self.states[:, i] for i, name in enumerate(self.system.state_names)}

    def positions(self) -> np.ndarray | None:
        names = tuple(getattr(self.system, "position_names", ()) or ())
        if not names:
            return None
        idx = [self.system.state_names.index(n) for n in names]
        return self.states[:, idx]

    @cached_property
    def metrics(self):
        """Table I numbers, measured on the trajectory (:func:`compute_metrics`)."""
        from .metrics import compute_metrics

        return compute_metrics(self)

    def task_robustness(self) -> dict[str, np.ndarray]:
        """rho(psi)(t) of every task's predicate conjunction (the paper's Fig. 4 curves)."""
        from ..stl.decompose import decompose
        from ..stl.semantics import robustness

        dec = decompose(self.spec, self.until)
        tr = self.trace()
        return {f"{t.kind[0].upper()}:{t.name}": robustness(t.psi, tr, self.dt)
                for t in dec.tasks}

    def cbf_values(self) -> np.ndarray:
        return np.array([s.cbf_value for s in self.steps])

    def pulls(self) -> np.ndarray:
        """The potential's multiplier w at every control step (nan without a potential)."""
        return np.array([s.pull for s in self.steps])

    def solver_failures_detail(self) -> list[dict]:
        """Every failed control step: its time [s], the solver's status string, iterations
        and largest CBF slack, in time order."""
        return [{"t": float(self.times[k]), "status": s.status, "iterations": int(s.iterations),
                 "slack": float(s.slack)}
                for k, s in enumerate(self.steps) if not s.success]

    def solver_retries_detail(self) -> list[dict]:
        """Every control step whose first solve was retried (it failed, or used more slack
        than the attempt policy allows), in time order: its time [s], why, the first
        attempt's status, the kept attempt's start and status, whether the kept attempt
        succeeded only by the retry (``rescued``), and every attempt."""
        out = []
        for k, s in enumerate(self.steps):
            if not getattr(s, "retry_reason", None):
                continue
            kept = s.attempts[s.kept] if s.attempts else None
            out.append({"t": float(self.times[k]), "reason": s.retry_reason,
                        "first_status": s.first_status, "kept_status": s.status,
                        "kept_start": kept.start if kept else None,
                        "rescued": bool(s.rescued),
                        "attempts": [a.to_dict() for a in s.attempts]})
        return out

    def retried_mask(self) -> np.ndarray:
        """Per control step: was its first solve retried?"""
        return np.array([bool(getattr(s, "retry_reason", None)) for s in self.steps])

    @cached_property
    def diagnostics(self):
        """Facts found on the finished trajectory (:func:`stlcontrol.sim.diagnostics.diagnose`):
        ``stalls``, Eventually tasks that stopped progressing while their deadline neared."""
        from .diagnostics import diagnose

        return diagnose(self)

    def to_dict(self, include_trajectory: bool = False) -> dict:
        out = {"controller": self.controller_name, "dt": self.dt,
               "spec": str(self.spec), **self.metrics.to_dict(),
               "solver_failures_detail": self.solver_failures_detail(),
               "solver_retries_detail": self.solver_retries_detail(),
               "diagnostics": self.diagnostics.to_dict()}
        if self.solver_info:
            out["solver_info"] = dict(self.solver_info)
        if self.uncertainty:
            out["uncertainty"] = dict(self.uncertainty)
        if self.settings:
            out["settings"] = dict(self.settings)
        if self.early_verdict is not None:
            out["early_verdict"] = dict(self.early_verdict)
        # the supervisor's decisions (branch taken, commitments, Until releases, ...) and when
        decisions = [{"t": float(t), "event": e}
                     for t, s in zip(self.times, self.steps, strict=False)
                     for e in getattr(s, "events", ())]
        if decisions:
            out["decisions"] = decisions
        if include_trajectory:
            out["times"] = self.times.tolist()
            out["states"] = self.states.tolist()
            out["inputs"] = self.inputs.tolist()
        return out

    def to_json(self, path: str | Path | None = None, include_trajectory: bool = False) -> str:
        """JSON text of the metrics (and optionally the trajectory); written if ``path``."""
        text = json.dumps(json_safe(self.to_dict(include_trajectory)), indent=2)
        if path is not None:
            write_text(path, text + "\n")
        return text

    def to_csv(self, path: str | Path) -> None:
        """Trajectory as CSV: t, states, inputs and per-step diagnostics."""
        names = list(self.system.state_names)
        inputs = list(self.system.input_names)
        header = ["t", *names, *inputs, "success", "iterations", "slack", "solve_time_ms",
                  "cbf_value", "pull", "attempts", "retried"]
        rows = [",".join(header)]
        for k, t in enumerate(self.times):
            xs = [f"{v:.9g}" for v in self.states[k]]
            if k < len(self.steps):
                s = self.steps[k]
                us = [f"{v:.9g}" for v in self.inputs[k]]
                extra = [str(int(s.success)), str(s.iterations), f"{s.slack:.3g}",
                         f"{s.solve_time_s * 1e3:.4g}", f"{s.cbf_value:.6g}",
                         f"{s.pull:.4g}", str(len(getattr(s, "attempts", ()))),
                         str(int(bool(getattr(s, "retry_reason", None))))]
            else:
                us = [""] * len(inputs)
                extra = [""] * 8
            rows.append(",".join([f"{t:.6g}", *xs, *us, *extra]))
        write_text(path, "\n".join(rows) + "\n")

    def plot(self, kind: str = "trajectory", ax=None, regions=None):
        """Draw one of the paper's figures: ``trajectory`` (Fig. 2/3), ``cbf`` (Fig. 4a) or
        ``robustness`` (Fig. 4b/c). Returns the matplotlib Axes.

        A convenience entry to :mod:`stlcontrol.report.plots` (imported here, at call time:
        the simulation layer does not depend on the report layer at import).
        """
        from ..report import plots

        kinds: dict[str, Any] = {"trajectory": plots.plot_trajectory, "cbf": plots.plot_cbf,
                 "robustness": plots.plot_robustness}
        if kind not in kinds:
            raise ConfigError(f"unknown plot kind {kind!r}; use one of {sorted(kinds)}")
        return kinds[kind](self, ax=ax, regions=regions)

    def animate(self, path: str | Path | None = None, fps: int = 20, stride: int | None = None,
                regions=None):
        """Animate the run in the plane (:func:`stlcontrol.report.animate.animate`): the
        robot, its trail, the regions coloured by their task's state, the time and the latest
        decisions. Writes a ``.gif`` (or ``.mp4`` where ffmpeg exists) to ``path`` if given;
        ``stride`` draws every stride-th sample (by default at most 300 frames). Returns the
        matplotlib ``FuncAnimation``."""
        from ..report.animate import animate

        return animate(self, path, fps=fps, stride=stride, regions=regions)
