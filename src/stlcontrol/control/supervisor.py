"""Every run-time decision about tasks, with explicit immutable state.

The per-step program (:class:`~stlcontrol.control.program.StepProgram`) knows nothing of the
formula: it takes an objective mask and CBF stage data. The supervisor turns the task list of
a decomposition and a :class:`~stlcontrol.control.methods.Method` into that data, step by
step::

    sup = Supervisor(method, decomposition, ev_terms, obj_terms, cbf_terms, horizon, step_dt)
    state = sup.init(sup.measure(x0), t0)
    decision, state = sup.step(state, sup.measure(x), t)
    program.solve(x, decision.objective_mask, *decision.gamma, decision.barrier_mask, warm)

It decides (the paper is silent on all of these; docs/method.md gives the reasons):

* when an Eventually task is met: the first sample inside its window [a, b] at which its
  conjunction has rho >= 0 (:func:`update_satisfied`);
* which Eventually tasks are pursued: the unmet, unexpired ones with the earliest deadline
  (:func:`active_eventually`);
* when each barrier (CBF) term is switched on and its gamma ramp: an Always task
  ``G[a, b]`` at ``a - lead`` (ramp from :func:`~stlcontrol.control.gamma.design_ramp`), an
  Eventually task given to the barrier rows (CBF-only) when it becomes active (ramp from the
  method's :class:`~stlcontrol.control.methods.EventuallyRamp`); a term is switched off after
  b, and an Eventually term also once its task is met or no longer pursued;
* which objective terms are on: pursued Eventually tasks, and Always tasks given to the
  objective (the robustness method) while t is in [a, b].

:meth:`Supervisor.step` is a pure function of (state, measured values, t): the measurements
come in as numbers (:class:`TaskValues`), so the rules can be tested without a solver.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ControllerError
from .gamma import Ramp, design_ramp

#: Tolerance on times (task windows are compared with sample times built by multiplication).
TIME_TOL = 1e-9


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
                raise ControllerError(f"{name} must be {what}, got {getattr(self, name)!r}")


def active_eventually(tasks, satisfied_at, t: float, tol: float = TIME_TOL) -> np.ndarray:
    """Which Eventually tasks are pursued at time t.

    Rule (the paper is silent): among the tasks not yet satisfied whose deadline b has not
    passed, those with the earliest deadline. Sequential tasks (R1 by 60 s, then R2 by 100 s,
    then R3 by 150 s) are pursued one after the other; tasks with equal deadlines are pursued
    together through the smooth minimum. A task whose deadline passed unsatisfied is dropped
    (the specification is already violated; chasing it would only delay the others).
    """
    n = len(tasks)
    live = [satisfied_at[i] is None and t <= tasks[i].b + tol for i in range(n)]
    if not any(live):
        return np.zeros(n, dtype=bool)
    first = min(tasks[i].b for i in range(n) if live[i])
    return np.array([live[i] and tasks[i].b <= first + tol for i in range(n)])


def update_satisfied(tasks, satisfied_at, rho_now: np.ndarray, t: float,
                     tol: float = TIME_TOL) -> tuple:
    """Mark tasks whose conjunction holds (rho >= 0) now, with t inside their window."""
    out = list(satisfied_at)
    for i, task in enumerate(tasks):
        if out[i] is None and task.a - tol <= t <= task.b + tol and rho_now[i] >= 0:
            out[i] = float(t)
    return tuple(out)


@dataclass(frozen=True)
class TaskValues:
    """What the supervisor measures at one state.

    Attributes
    ----------
    eventually : array
        Robustness of each Eventually task's conjunction (order of ``decomposition.eventually``).
    barrier : array
        Value h_j(x) of each barrier term (order of the barrier TermSet).
    """

    eventually: np.ndarray
    barrier: np.ndarray


@dataclass(frozen=True)
class SupervisorState:
    """Explicit supervisor state.

    Attributes
    ----------
    satisfied_at : tuple of (float or None)
        Per Eventually task: the time it was first met inside its window, or None.
    ramps : tuple of (Ramp or None)
        Per barrier term: its gamma ramp, None until the term is switched on.
    """

    satisfied_at: tuple[float | None, ...]
    ramps: tuple[Ramp | None, ...]


@dataclass(frozen=True)
class DecisionRecord:
    """What was decided at one step (names of tasks), for reports and figures.

    Attributes
    ----------
    active : tuple of str
        Eventually tasks pursued at this step (in the objective, or with live barrier rows).
    met : tuple of str
        Eventually tasks first met at this step.
    switched_on : tuple of str
        Barrier tasks whose gamma ramps were designed at this step.
    barrier_on : tuple of str
        Barrier tasks with at least one row switched on at this step (stage 0).
    """

    active: tuple[str, ...] = ()
    met: tuple[str, ...] = ()
    switched_on: tuple[str, ...] = ()
    barrier_on: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False)
class Decision:
    """The data the program needs at one step, and the record of how it was decided.

    Attributes
    ----------
    objective_mask : (n_objective_terms,) array of 0/1
    gamma : (3, n_barrier_terms, N + 1) array
        gamma, gamma' and gamma'' of every barrier term at every stage time.
    barrier_mask : (n_barrier_terms, N + 1) array of 0/1
    record : DecisionRecord
    """

    objective_mask: np.ndarray
    gamma: np.ndarray
    barrier_mask: np.ndarray
    record: DecisionRecord


class Supervisor:
    """Task bookkeeping for one method on one decomposition (see the module docstring).

    Parameters
    ----------
    method : Method
        Which task kinds go to the objective and to barrier rows; how Eventually barrier
        ramps are made.
    decomposition : Decomposition
    ev_terms, obj_terms, cbf_terms : TermSet
        The terms of every Eventually task, of the objective tasks and of the barrier tasks.
    horizon : int
        Stages N of the program (stage data has N + 1 columns).
    step_dt : float
        Length of a stage in seconds.
    cbf_design : CBFDesign
    """

    def __init__(self, method, decomposition, ev_terms, obj_terms, cbf_terms, horizon: int,
                 step_dt: float, cbf_design: CBFDesign):
        self.method = method
        self.decomposition = decomposition
        self.ev_terms, self.obj_terms, self.cbf_terms = ev_terms, obj_terms, cbf_terms
        self.horizon, self.step_dt = int(horizon), float(step_dt)
        self.design = cbf_design
        ev = decomposition.eventually
        # Index of each objective / barrier task in decomposition.eventually (-1: Always).
        self._obj_ev = tuple(_index_in(t, ev) for t in obj_terms.tasks)
        self._bar_ev = tuple(_index_in(t, ev) for t in cbf_terms.tasks)

    # -- measurements -------------------------------------------------------------------
    def measure(self, x: np.ndarray) -> TaskValues:
        """The task robustness and barrier-term values at state x."""
        ev = (self.ev_terms.task_robustness(x) if self.decomposition.eventually
              else np.zeros(0))
        bar = (self.cbf_terms.h(x).full().ravel() if self.cbf_terms.n_terms
               else np.zeros(0))
        return TaskValues(ev, bar)

    # -- the two calls ------------------------------------------------------------------
    def init(self, values: TaskValues, t0: float = 0.0) -> SupervisorState:
        """State at the start: nothing met; Always terms due at t0 switched on."""
        n_ev = len(self.decomposition.eventually)
        ramps, _ = self._always_ramps((None,) * self.cbf_terms.n_terms, values, t0)
        return SupervisorState((None,) * n_ev, ramps)

    def step(self, state: SupervisorState, values: TaskValues,
             t: float) -> tuple[Decision, SupervisorState]:
        """Decide the program data at time t from the measured values."""
        tasks_e = self.decomposition.eventually
        satisfied = update_satisfied(tasks_e, state.satisfied_at, values.eventually, t)
        active = active_eventually(tasks_e, satisfied, t)
        ramps, on_a = self._always_ramps(state.ramps, values, t)
        ramps, on_e = self._eventually_ramps(ramps, values, t, active)
        objective_mask = self._objective_mask(active, t)
        gamma, barrier_mask = self._stage_data(ramps, t, active)
        cbf_tasks = self.cbf_terms.tasks
        record = DecisionRecord(
            active=tuple(task.name for task, a in zip(tasks_e, active, strict=True) if a),
            met=tuple(task.name for task, old, new in
                      zip(tasks_e, state.satisfied_at, satisfied, strict=True)
                      if old is None and new is not None),
            switched_on=tuple(dict.fromkeys(cbf_tasks[i].name for i in on_a + on_e)),
            barrier_on=tuple(dict.fromkeys(
                cbf_tasks[i].name for j, i in enumerate(self.cbf_terms.task_of_term)
                if barrier_mask[j, 0] > 0)),
        )
        decision = Decision(objective_mask, gamma, barrier_mask, record)
        return decision, SupervisorState(satisfied, ramps)

    # -- rules --------------------------------------------------------------------------
    def _always_ramps(self, ramps, values: TaskValues, t: float):
        """Design the ramp of every Always barrier term due to be switched on at time t."""
        d = self.design
        out = list(ramps)
        switched = []
        for j, i in enumerate(self.cbf_terms.task_of_term):
            task = self.cbf_terms.tasks[i]
            if task.kind != "always" or out[j] is not None or t < task.a - d.lead - TIME_TOL:
                continue
            out[j] = design_ramp(float(values.barrier[j]), t, task.a, d.margin, d.relax,
                                 d.min_ramp)
            switched.append(int(i))
        return tuple(out), switched

    def _eventually_ramps(self, ramps, values: TaskValues, t: float, active):
        """Ramps of Eventually barrier terms (CBF-only) whose task became active at t."""
        rule = self.method.eventually_ramp
        out = list(ramps)
        switched = []
        for j, i in enumerate(self.cbf_terms.task_of_term):
            k = self._bar_ev[i]
            if k < 0 or out[j] is not None or not active[k]:
                continue
            if rule is None:  # Method validates this; kept as a guard for hand-made methods
                raise ControllerError(f"method {self.method.name!r} puts Eventually tasks in"
                                      " barrier rows but has no eventually_ramp rule")
            out[j] = rule.ramp(float(values.barrier[j]), t, self.cbf_terms.tasks[i],
                               self.design)
            switched.append(int(i))
        return tuple(out), switched

    def _objective_mask(self, active, t: float) -> np.ndarray:
        flags = []
        for task, k in zip(self.obj_terms.tasks, self._obj_ev, strict=True):
            if k >= 0:
                flags.append(bool(active[k]))
            else:  # an Always task in the objective counts while t is in its window
                flags.append(task.a - TIME_TOL <= t <= task.b + TIME_TOL)
        return self.obj_terms.term_mask(np.array(flags, dtype=bool))

    def _stage_data(self, ramps, t: float, active):
        N, n_c = self.horizon, self.cbf_terms.n_terms
        G = np.zeros((3, n_c, N + 1))
        M = np.zeros((n_c, N + 1))
        for j, i in enumerate(self.cbf_terms.task_of_term):
            task = self.cbf_terms.tasks[i]
            k_ev = self._bar_ev[i]
            on_now = k_ev < 0 or bool(active[k_ev])
            if not on_now or ramps[j] is None:  # not switched on (yet), or no longer pursued
                continue
            for k in range(N + 1):
                tk = t + k * self.step_dt
                G[:, j, k] = ramps[j].derivatives(tk)
                M[j, k] = 1.0 if tk <= task.b + TIME_TOL else 0.0
        return G, M


def _index_in(task, tasks) -> int:
    """Position of ``task`` (by identity) in ``tasks``, or -1."""
    for k, other in enumerate(tasks):
        if other is task:
            return k
    return -1
