"""The paper's method (Section III): Eventually tasks in a potential field, Always tasks as
time-varying CBFs, one NLP per step.

Choices the paper leaves open (see docs/method.md for the reasons):

* Eventually activity: the unsatisfied, unexpired tasks with the earliest deadline
  (:func:`~stlcontrol.control.base.active_eventually`); a task is satisfied the first time its
  conjunction has rho >= 0 at a sample inside its window, and then leaves the objective.
* Always tasks: one CBF term per predicate, ``h_j(x) - gamma_j(t)`` with the C^2 ramp of
  :mod:`~stlcontrol.control.gamma` (``h_j >= margin`` on [a, b]); a task leaves after b.
* Until: rewritten by :func:`~stlcontrol.stl.decompose.decompose` (sound for the chosen
  semantics).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import ConfigError, check_time_step
from ..stl.ast import Formula
from ..stl.decompose import Decomposition, decompose
from .base import StepInfo, StepOutput, TaskProgress, active_eventually, update_satisfied
from .gamma import Ramp, design_ramp
from .program import ProgramConfig, StepProgram
from .terms import TermSet, build_terms


@dataclass(frozen=True)
class CBFDesign:
    """How gamma(t) is chosen for each Always predicate (see :func:`design_ramp`).

    Attributes
    ----------
    margin : float
        Required margin r: the CBF keeps h >= r on the task's interval.
    relax : float
        How far below min(h, r) gamma starts when a term is switched on.
    min_ramp : float
        Ramp length when the predicate does not hold (or lacks the margin) at switch-on and
        the interval has already started.
    lead : float
        A task G[a, b] with a later than ``t0 + lead`` is switched on at ``a - lead``, with
        its ramp designed from the state then; before that it constrains nothing (the
        predicate need not hold before a).
    """

    margin: float = 0.05
    relax: float = 0.5
    min_ramp: float = 5.0
    lead: float = 10.0

    def __post_init__(self):
        checks = (("margin", self.margin >= 0, "a number >= 0"),
                  ("relax", self.relax > 0, "a positive number"),
                  ("min_ramp", self.min_ramp > 0, "a positive number"),
                  ("lead", self.lead > 0, "a positive number"))
        for name, ok, what in checks:
            if not (ok and np.isfinite(getattr(self, name))):
                raise ConfigError(f"{name} must be {what}, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class ControllerState:
    """Explicit state: Eventually progress, gamma ramps (None until a term is switched on),
    warm start."""

    progress: TaskProgress
    ramps: tuple[Ramp | None, ...]
    warm: dict | None = field(default=None, compare=False)


class StepController:
    """A controller that solves one :class:`StepProgram` per step.

    Subclasses choose which tasks go into the objective (potential field) and which into CBF
    rows, through the class attributes ``objective_kinds`` and ``cbf_kinds``.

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

    name = "step"
    objective_kinds: tuple[str, ...] = ("eventually",)
    cbf_kinds: tuple[str, ...] = ("always",)

    def __init__(self, system, spec: Formula | str | Decomposition, dt: float,
                 config: ProgramConfig | None = None, cbf_design: CBFDesign | None = None,
                 until: str = "standard"):
        from ..dynamics import discrete_step

        self.system = system
        self.dt = check_time_step(dt, "dt", ConfigError, type(self).__name__)
        self.decomposition = spec if isinstance(spec, Decomposition) else decompose(spec, until)
        config = config or ProgramConfig()
        if config.step_dt is None:
            config = replace(config, step_dt=self.dt)
        config = self._adjust_config(config)
        self.config = config
        self.cbf_design = cbf_design or CBFDesign()
        dec = self.decomposition
        self.obj_tasks = tuple(t for t in dec.tasks if t.kind in self.objective_kinds)
        self.cbf_tasks = tuple(t for t in dec.tasks if t.kind in self.cbf_kinds)
        self.ev_terms: TermSet = build_terms(dec.eventually, system, "h_ev")
        self.obj_terms: TermSet = build_terms(self.obj_tasks, system, "h_obj")
        self.cbf_terms: TermSet = build_terms(self.cbf_tasks, system, "h_cbf")
        assert config.step_dt is not None  # defaulted to dt above
        self.program = StepProgram(
            system, self.obj_terms, self.cbf_terms, config,
            discrete_step(system, config.step_dt).F,
            # stages of the previous plan used up by one control step (0 when a stage
            # outlasts two control steps: the old plan is then the better guess)
            warm_shift=int(round(self.dt / config.step_dt)),
        )

    def _adjust_config(self, config: ProgramConfig) -> ProgramConfig:
        return config

    # -- explicit state -------------------------------------------------------------------
    def init(self, x0: np.ndarray, t0: float = 0.0) -> ControllerState:
        x0 = np.asarray(x0, float)
        if x0.shape != (self.system.n,) or not np.all(np.isfinite(x0)):
            raise ConfigError(f"x0 must be {self.system.n} finite numbers, got {x0.tolist()}")
        progress = TaskProgress(tuple(None for _ in self.decomposition.eventually))
        ramps = (None,) * self.cbf_terms.n_terms
        ramps = self._always_ramps(ramps, x0, t0)
        return ControllerState(progress, ramps, None)

    def _always_ramps(self, ramps, x, t: float) -> tuple:
        """Design the ramp of every Always term due to be switched on at time t."""
        d = self.cbf_design
        out = list(ramps)
        h = None
        for j, i in enumerate(self.cbf_terms.task_of_term):
            task = self.cbf_tasks[i]
            if task.kind != "always" or out[j] is not None or t < task.a - d.lead - 1e-9:
                continue
            if h is None:
                h = self.cbf_terms.h(x).full().ravel()
            out[j] = design_ramp(float(h[j]), t, task.a, d.margin, d.relax, d.min_ramp)
        return tuple(out)

    def _objective_mask(self, active_ev: dict[int, bool], t: float) -> np.ndarray:
        flags = []
        for task in self.obj_tasks:
            if task.kind == "eventually":
                flags.append(active_ev[id(task)])
            else:
                flags.append(task.a - 1e-9 <= t <= task.b + 1e-9)
        return self.obj_terms.term_mask(np.array(flags, dtype=bool))

    def _eventually_ramps(self, ramps, x, t, active_ev) -> tuple:
        return ramps

    def _cbf_stage_data(self, ramps, t: float, active_ev):
        cfg = self.config
        N, n_c = cfg.horizon, self.cbf_terms.n_terms
        assert cfg.step_dt is not None  # defaulted to dt in __init__
        G = np.zeros((3, n_c, N + 1))
        M = np.zeros((n_c, N + 1))
        for j, i in enumerate(self.cbf_terms.task_of_term):
            task = self.cbf_tasks[i]
            on_now = task.kind == "always" or active_ev[id(task)]
            if not on_now or ramps[j] is None:  # not switched on yet
                continue
            for k in range(N + 1):
                tk = t + k * cfg.step_dt
                G[:, j, k] = ramps[j].derivatives(tk)
                M[j, k] = 1.0 if tk <= task.b + 1e-9 else 0.0
        return G, M

    def step(self, state: ControllerState, x: np.ndarray, t: float) -> StepOutput:
        x = np.asarray(x, float)
        tasks_e = self.decomposition.eventually
        rho_now = self.ev_terms.task_robustness(x) if tasks_e else np.zeros(0)
        satisfied = update_satisfied(tasks_e, state.progress.satisfied_at, rho_now, t)
        active = active_eventually(tasks_e, satisfied, t)
        active_ev = {id(task): bool(a) for task, a in zip(tasks_e, active, strict=True)}
        emask = self._objective_mask(active_ev, t)
        ramps = self._always_ramps(state.ramps, x, t)
        ramps = self._eventually_ramps(ramps, x, t, active_ev)
        G, M = self._cbf_stage_data(ramps, t, active_ev)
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
        new_state = ControllerState(TaskProgress(satisfied), ramps, res["warm"])
        return StepOutput(u=res["U"][0].copy(), info=info, state=new_state)


class DecompositionController(StepController):
    """The paper's method: potential field for the Eventually part (objective), time-varying
    CBFs for the Always part (constraints). Parameters as :class:`StepController`."""

    name = "decomposition"
    objective_kinds = ("eventually",)
    cbf_kinds = ("always",)
