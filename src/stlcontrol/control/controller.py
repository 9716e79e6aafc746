"""One step controller for every NLP method: supervisor decisions, then one program solve.

``StepController(system, spec, dt, method=DECOMPOSITION)`` runs the paper's method;
``method=CBF_ONLY`` or ``method=ROBUSTNESS`` the baselines (see
:mod:`~stlcontrol.control.methods`). Per step::

    values = supervisor.measure(x)                   # task robustness, barrier-term values
    decision, sup_state = supervisor.step(sup_state, values, t)
    step = attempts.run(solve, warm, decision.restart, guesses)   # warm, cold, multi-start
    u = step.result.U[0]

The controller owns no rule about tasks (those are in
:class:`~stlcontrol.control.supervisor.Supervisor`), the program knows nothing of the
formula, and which solves a step makes is the :class:`~.attempts.AttemptPolicy`'s rule.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace
from typing import cast

import numpy as np

from ..errors import ConfigError, ControllerError, check_time_step
from ..stl.ast import Formula
from ..stl.decompose import Decomposition, UntilSemantics, decompose
from .attempts import AttemptPolicy, StepSolve, constant_input_guesses
from .base import StepInfo, StepOutput
from .methods import DECOMPOSITION, Method, method_value
from .precheck import drift_speed
from .problem import StepParameters, WarmStart
from .program import ProgramConfig, StepProgram
from .routes import RouteGuides
from .scales import ProblemScales, travel_scales
from .supervisor import (
    CBFDesign,
    Supervisor,
    SupervisorConfig,
    SupervisorState,
    branch_tasks,
    stay_tasks,
)
from .terms import POLYTOPE_BARRIERS, TermSet, build_terms


@dataclass(frozen=True)
class ControllerState:
    """Explicit state: the supervisor's task state and the solver's warm start."""

    supervisor: SupervisorState
    warm: WarmStart | None = field(default=None, compare=False)

    @property
    def ramps(self):
        """The barrier terms' gamma ramps (None until switched on)."""
        return self.supervisor.ramps

    @property
    def satisfied_at(self):
        return self.supervisor.satisfied_at


class StepController:
    """A controller that solves one :class:`StepProgram` per step, for any :class:`Method`.

    Parameters
    ----------
    system : ControlAffineSystem
    spec : Formula, str or Decomposition
        A formula of the fragment (text is parsed; Until is rewritten soundly).
    dt : float
        Control period (the simulation step).
    method : Method or str, optional
        Which tasks go to the objective and which to barrier rows (default: the paper's
        decomposition). A name (``"cbf_only"``) is looked up in
        :data:`~stlcontrol.control.methods.NLP_METHODS`.
    config : ProgramConfig, optional
        Horizon, CBF variant, weights; ``step_dt`` defaults to ``dt``. The method's own
        ``overrides`` are applied over it.
    cbf_design : CBFDesign, optional
    until : {"standard", "paper"}
        Semantics the Until rewriting must be sound for.
    exact_until : bool
        Release an Until's left barrier once its right operand is met (default); False keeps
        the static rewrite ``G[0,b] left & F[a,b] right``.
    tangent_weight : float, optional
        Weight of the supervisor's tangential term that leaves a deadlock in front of an
        obstacle (0: off); replaces ``supervisor.tangent_weight`` when given.
    supervisor : SupervisorConfig, optional
        Every threshold of the supervisor's rules (the scenario's ``[supervisor]`` table;
        default ``SupervisorConfig()``).
    multi_start : bool
        Solve a step from more starting guesses when the supervisor sees the pursued task
        stall; False keeps the warm (and cold retry) attempts only. Ignored when
        ``attempts`` is given.
    attempts : AttemptPolicy, optional
        Which solves a step makes and which it keeps (:mod:`~.attempts`); default
        ``AttemptPolicy(multi_start=multi_start)``.

    Raises
    ------
    ControllerError
        When the method puts tasks in barrier rows but ``config.cbf`` is ``"none"`` (the
        tasks would be dropped without a word); the message names them.
    """

    def __init__(self, system, spec: Formula | str | Decomposition, dt: float,
                 method: Method | str = DECOMPOSITION, config: ProgramConfig | None = None,
                 cbf_design: CBFDesign | None = None, until: str = "standard",
                 exact_until: bool = True, tangent_weight: float | None = None,
                 supervisor: SupervisorConfig | None = None,
                 multi_start: bool = True, attempts: AttemptPolicy | None = None):
        from ..dynamics import discrete_step

        self.method = method_value(method)
        supervisor_config = supervisor or SupervisorConfig()
        if tangent_weight is not None:
            supervisor_config = replace(supervisor_config, tangent_weight=float(tangent_weight))
        self.attempts = attempts or AttemptPolicy(multi_start=bool(multi_start))
        self.name = self.method.name
        self.system = system
        self.dt = check_time_step(dt, "dt", ConfigError, "StepController")
        # decompose checks the value; the cast only tells the type checker
        self.decomposition = (spec if isinstance(spec, Decomposition)
                              else decompose(spec, cast(UntilSemantics, until)))
        config = config or ProgramConfig()
        if config.step_dt is None:
            config = replace(config, step_dt=self.dt)
        config = self.method.apply(config)
        self.config = config
        step_dt = float(config.step_dt or self.dt)
        self.cbf_design = cbf_design or CBFDesign()
        dec = self.decomposition
        runtime = [t for t in dec.eventually if t.dwell > 0 or t.recur is not None]
        if runtime and (tuple(self.method.objective_kinds) != ("eventually",)
                        or tuple(self.method.barrier_kinds) != ("always",)):
            raise ControllerError(
                f"method {self.method.name!r} cannot run task {runtime[0].name!r}"
                f" (`{runtime[0].formula}`): reach-and-stay and recurrence tasks are decided"
                " by the supervisor with the potential for Eventually tasks and barriers for"
                " Always tasks; use the decomposition method, or the MILP baseline")
        self.obj_tasks = tuple(t for t in dec.tasks if t.kind in self.method.objective_kinds)
        # a reach-and-stay choice is pulled towards one branch at a time (supervisor's pick)
        self.obj_tasks = sum((branch_tasks(t) or (t,) for t in self.obj_tasks), ())
        self.cbf_tasks = tuple(t for t in dec.tasks if t.kind in self.method.barrier_kinds)
        if "always" in self.method.barrier_kinds:
            # reach-and-stay commitments are barriers, off until the supervisor commits
            self.cbf_tasks += stay_tasks(dec)
        if self.cbf_tasks and config.cbf == "none":
            names = ", ".join(f"{t.kind} task {t.name!r}" for t in self.cbf_tasks)
            raise ControllerError(
                f"method {self.method.name!r} enforces {names} by CBF rows, but cbf = 'none'"
                " builds no rows: these tasks would be ignored. Use cbf = 'hocbf' or 'dcbf'")
        # every value the supervisor and the program see is in the problem's scales
        # (control/scales.py): robustness in units of l, times in units of tau
        self.scales = scales = config.scales if config.scales is not None else ProblemScales()
        length, tau = scales.length, scales.time
        self.ev_terms: TermSet = build_terms(dec.eventually, system, "h_ev", length=length)
        self.obj_terms: TermSet = build_terms(self.obj_tasks, system, "h_obj", length=length)
        self.cbf_terms: TermSet = build_terms(self.cbf_tasks, system, "h_cbf", length=length,
                                              polytope=POLYTOPE_BARRIERS)
        # every task of a choice's branches, measured for the commitment rule (either kind)
        self.choice_terms: TermSet | None = (
            build_terms(tuple(t for t in dec.tasks if t.choice is not None), system, "h_choice",
                        length=length)
            if dec.choices else None)
        self.program = StepProgram(
            system, self.obj_terms, self.cbf_terms, config,
            discrete_step(system, step_dt).F,
            # stages of the previous plan used up by one control step (0 when a stage
            # outlasts two control steps: the old plan is then the better guess)
            warm_shift=int(round(self.dt / step_dt)),
        )
        pos = [list(system.state_names).index(n) for n in
               (tuple(getattr(system, "position_names", ()) or ()))]
        self.supervisor_config = supervisor_config
        speed, accel = travel_scales(system, np.zeros(system.n))
        # the geodesic routes the tangential term's side is read from (planar positions)
        ev_index = {t.name: k for k, t in enumerate(dec.eventually)}
        branch_targets = {(ev_index[t.parent], int(t.part)): t for t in self.obj_tasks
                          if t.origin == "branch" and t.parent in ev_index
                          and t.part is not None}
        self.routes = (RouteGuides(system, dec.eventually, self.cbf_terms.tasks, pos, length,
                                   supervisor_config.guide_lookahead,
                                   branch_targets=branch_targets)
                       if len(pos) == 2 and supervisor_config.guidance == "geodesic"
                       else None)
        self.supervisor = Supervisor(self.method, dec, self.ev_terms, self.obj_terms,
                                     self.cbf_terms, config.horizon, step_dt,
                                     # the rules compare times in seconds
                                     self.cbf_design.in_seconds(tau),
                                     config=supervisor_config.in_seconds(tau),
                                     dt=self.dt, exact_until=exact_until,
                                     position_index=pos if len(pos) == 2 else None,
                                     eta=config.eta2, target=config.target,
                                     margin_goal=config.margin_goal,
                                     choice_terms=self.choice_terms,
                                     pull_max=config.pull_max,
                                     # distances are in units of l
                                     travel=(speed / length, accel / length),
                                     route=self.routes, length=length,
                                     speed_of=lambda x: drift_speed(system, x))

    @property
    def settings(self) -> dict:
        """Every setting this controller runs with, under the scenario's key names
        (``[controller]`` and ``[cbf_design]`` keys, then the task assignment)."""
        out = {}
        for f in fields(ProgramConfig):
            if f.name == "ipopt":
                continue
            v = getattr(self.config, f.name)
            out[f.name] = list(v) if isinstance(v, tuple) else v
        if out.get("motion_states") is None:
            out["motion_states"] = list(self.program.motion_states)
        for f in fields(CBFDesign):
            out[f.name] = getattr(self.cbf_design, f.name)
        out["attempts"] = asdict(self.attempts)
        out.update(self.method.assignment())
        out["supervisor"] = self.supervisor_config.to_dict()
        out["scales"] = self.scales.to_dict()
        return out

    # -- explicit state -------------------------------------------------------------------
    def init(self, x0: np.ndarray, t0: float = 0.0) -> ControllerState:
        x0 = np.asarray(x0, float)
        if x0.shape != (self.system.n,) or not np.all(np.isfinite(x0)):
            raise ControllerError(f"x0 must be {self.system.n} finite numbers, got"
                                  f" {x0.tolist()}")
        return ControllerState(self.supervisor.init(self.supervisor.measure(x0), t0), None)

    def _solve(self, x: np.ndarray, decision, start: WarmStart | None):
        """The step's program with the supervisor's data, from ``start`` (None: cold)."""
        G = decision.gamma
        params = StepParameters(x, decision.objective_mask, G, decision.barrier_mask,
                                decision.tangent, decision.pull)
        return self.program.solve(params, start)

    def _guesses(self) -> list[WarmStart]:
        lo = np.broadcast_to(np.asarray(self.system.u_min, float), (self.system.m,))
        hi = np.broadcast_to(np.asarray(self.system.u_max, float), (self.system.m,))
        return constant_input_guesses(self.program.problem, lo, hi)

    def solve_step(self, x: np.ndarray, decision, warm: WarmStart | None) -> StepSolve:
        """Every attempt of one step (:class:`~.attempts.AttemptPolicy`), and the one kept."""
        return self.attempts.run(lambda start: self._solve(x, decision, start), warm,
                                 bool(decision.restart), self._guesses)

    def step(self, state: ControllerState, x: np.ndarray, t: float) -> StepOutput:
        x = np.asarray(x, float)
        decision, sup_state = self.supervisor.step(state.supervisor,
                                                   self.supervisor.measure(x), t)
        G, M = decision.gamma, decision.barrier_mask
        solved = self.solve_step(x, decision, state.warm)
        res = solved.result
        rec = decision.record
        info = StepInfo(
            success=res.success,
            status=res.status,
            iterations=res.iterations,
            slack=res.slack,
            solve_time_s=solved.solve_time_s,
            cbf_value=self.program.cbf_value(x, G[0][:, 0], M[:, 0]),
            objective=res.objective,
            active=rec.active,
            met=rec.met,
            switched_on=rec.switched_on,
            barrier_on=rec.barrier_on,
            events=rec.events,
            pull=float(decision.pull),
            attempts=solved.attempts,
            kept=solved.kept,
            retry_reason=solved.retry_reason,
        )
        new_state = ControllerState(sup_state, res.warm)
        return StepOutput(u=res.U[0].copy(), info=info, state=new_state)
