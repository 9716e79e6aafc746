"""The paper's method (Section III): Eventually tasks in a potential field, Always tasks as
time-varying CBFs, one NLP per step.

Choices the paper leaves open (see docs/method.md for the reasons):

* Eventually activity: the unsatisfied, unexpired tasks with the earliest deadline
  (:func:`~stlcontrol.control.base.active_eventually`); a task is satisfied the first time its
  conjunction has rho >= 0 at a sample inside its window, and then leaves the objective.
* Always tasks: one CBF term per predicate, ``h_j(x) - gamma_j(t)`` with the C^2 ramp of
  :mod:`~stlcontrol.control.gamma` (``h_j >= margin`` on [a, b]); a task leaves after b.
* Until: rewritten by :func:`~stlcontrol.spec.decompose.decompose` (sound for the chosen
  semantics).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..spec.ast import Formula
from ..spec.decompose import Decomposition, decompose
from .base import StepInfo, StepOutput, TaskProgress, active_eventually, update_satisfied
from .gamma import Ramp, design_ramp
from .program import ProgramConfig, StepProgram
from .terms import TermSet, build_terms


@dataclass(frozen=True)
class CBFDesign:
    """How gamma(t) is chosen for each Always predicate (see :func:`design_ramp`)."""

    margin: float = 0.05
    relax: float = 0.5
    min_ramp: float = 5.0


@dataclass(frozen=True)
class ControllerState:
    """Explicit state: Eventually progress, gamma ramps (fixed at init), warm start."""

    progress: TaskProgress
    ramps: tuple[Ramp, ...]
    warm: dict | None = field(default=None, compare=False)


def cbf_stage_data(tasks, term_owner: np.ndarray, ramps, t: float, N: int, step_dt: float):
    """gamma, gamma', gamma'' and activity of every CBF term at the N+1 stage times."""
    n_c = len(ramps)
    G = np.zeros((3, n_c, N + 1))
    M = np.zeros((n_c, N + 1))
    for k in range(N + 1):
        tk = t + k * step_dt
        for j, ramp in enumerate(ramps):
            G[:, j, k] = ramp.derivatives(tk)
            M[j, k] = 1.0 if tk <= tasks[term_owner[j]].b + 1e-9 else 0.0
    return G, M


class DecompositionController:
    """Potential field for the Eventually part plus time-varying CBFs for the Always part.

    Parameters
    ----------
    system : ControlAffineSystem
    spec : Formula, str or Decomposition
        A formula of the fragment (text is parsed; Until is rewritten soundly).
    dt : float
        Control period (the simulation step).
    config : ProgramConfig, optional
        Horizon, CBF variant, weights; ``step_dt`` defaults to ``dt``.
    cbf_design : CBFDesign, optional
    until : {"standard", "paper"}
        Semantics the Until rewriting must be sound for.
    """

    name = "decomposition"

    def __init__(self, system, spec: Formula | str | Decomposition, dt: float,
                 config: ProgramConfig | None = None, cbf_design: CBFDesign | None = None,
                 until: str = "standard"):
        from ..dynamics import discrete_step

        self.system = system
        self.dt = float(dt)
        self.decomposition = spec if isinstance(spec, Decomposition) else decompose(spec, until)
        config = config or ProgramConfig(step_dt=self.dt)
        self.config = config
        self.cbf_design = cbf_design or CBFDesign()
        self.ev_terms: TermSet = build_terms(self.decomposition.eventually, system, "h_ev")
        self.al_terms: TermSet = build_terms(self.decomposition.always, system, "h_al")
        self.program = StepProgram(
            system, self.ev_terms, self.al_terms, config,
            discrete_step(system, config.step_dt).F,
        )

    # -- explicit state -------------------------------------------------------------------
    def init(self, x0: np.ndarray, t0: float = 0.0) -> ControllerState:
        x0 = np.asarray(x0, float)
        h0 = np.asarray(self.al_terms.h(x0)).ravel() if self.al_terms.n_terms else np.zeros(0)
        d = self.cbf_design
        ramps = tuple(
            design_ramp(float(h0[j]), t0, self.decomposition.always[i].a, d.margin, d.relax,
                        d.min_ramp)
            for j, i in enumerate(self.al_terms.task_of_term)
        )
        progress = TaskProgress(tuple(None for _ in self.decomposition.eventually))
        return ControllerState(progress, ramps, None)

    def step(self, state: ControllerState, x: np.ndarray, t: float) -> StepOutput:
        x = np.asarray(x, float)
        tasks_e = self.decomposition.eventually
        rho_now = self.ev_terms.task_robustness(x) if tasks_e else np.zeros(0)
        satisfied = update_satisfied(tasks_e, state.progress.satisfied_at, rho_now, t)
        active = active_eventually(tasks_e, satisfied, t)
        emask = self.ev_terms.term_mask(active)
        cfg = self.config
        G, M = cbf_stage_data(self.decomposition.always, self.al_terms.task_of_term,
                              state.ramps, t, cfg.horizon, cfg.step_dt)
        res = self.program.solve(x, emask, G[0], G[1], G[2], M, state.warm)
        info = StepInfo(
            success=res["success"],
            status=res["status"],
            iterations=res["iterations"],
            slack=res["slack"],
            solve_time_s=res["solve_time_s"],
            cbf_value=self.program.cbf_value(x, G[0][:, 0], M[:, 0]),
            objective=res["objective"],
            active=tuple(t_.name for t_, a in zip(tasks_e, active, strict=True) if a),
        )
        new_state = replace(state, progress=TaskProgress(satisfied), warm=res["warm"])
        return StepOutput(u=res["U"][0].copy(), info=info, state=new_state)
