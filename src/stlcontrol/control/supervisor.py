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

Rules beyond the paper's fragment (the pure rules are in
:mod:`~stlcontrol.control.task_rules`, whose tests check their soundness):

* ties: among Eventually tasks with the same earliest deadline, one at a time, the closest
  (largest robustness now), kept until met (:func:`~.task_rules.pick_tied`);
* reach and stay ``F[a,b] G[c,d] p`` (and a choice of such): committed when the branch's
  composed barrier value reaches ``COMMIT_MARGIN`` inside the window; the branch's "stay"
  barrier terms are then on over ``[t*, t* + d - c]`` with gamma = ``STAY_MARGIN``;
* recurrence ``G[a,b] F[c,d] p``: a chain of windows, moved on at each visit;
* exact Until (``exact_until``, default): the left operand's barrier terms are switched off
  after the right operand is met (the static rewrite keeps them on to b);
* deadlock: when the pull of the pursued task points into a barrier that is nearly active, a
  tangential term along the barrier's level set (side kept until the barrier is left);
* choices between tasks (``F[0,10] A | G[0,20] B``): one branch per choice is chosen and
  committed by :func:`~.choices.decide`; the tasks of the other branches are neither pursued
  nor enforced (:meth:`Supervisor._choose`).

:meth:`Supervisor.step` is a pure function of (state, measured values, t): the measurements
come in as numbers (:class:`TaskValues`), so the rules can be tested without a solver.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ControllerError
from .choices import ChoiceState, TaskStatus, decide
from .gamma import Ramp, design_ramp
from .task_rules import (
    COMMIT_MARGIN,
    STAY_MARGIN,
    StallState,
    best_tour,
    commit_dwell,
    next_recurrence_window,
    pick_tied,
    update_stall,
)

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
    then R3 by 150 s) are pursued one after the other; this function returns every task tied
    for the earliest deadline, and :class:`Supervisor` pursues one of them at a time
    (:func:`~.task_rules.pick_tied`). A task whose deadline passed unsatisfied is dropped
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


class Event(str):
    """One supervisor decision: its readable text (what ``StepInfo.events`` and the results
    file's ``decisions`` carry, so it compares and serialises as a string) with what the
    figures need as attributes.

    ``kind``: ``"branch"`` (a choice pulled towards a branch), ``"choice"`` (a choice between
    tasks: a branch chosen, committed or failed; ``task`` is ``"choice <i>"``), ``"tour"`` (the
    next tied task picked by the shortest tour), ``"stall"`` (more starting guesses for a
    stalled task), ``"commit"`` (reach-and-stay
    committed: the dwell starts; ``end`` is when it ends), ``"visit"`` (a recurrence visit),
    ``"chain"`` (a recurrence chain complete), ``"release"`` (an Until's barrier released),
    ``"tangent_on"`` / ``"tangent_off"``. ``task``: the task the decision is about.
    """

    kind: str
    task: str
    end: float | None

    def __new__(cls, kind: str, task: str, text: str, end: float | None = None):
        self = super().__new__(cls, text)
        self.kind, self.task, self.end = kind, task, end
        return self

    def __reduce__(self):  # pickles with its attributes (str's own would drop them)
        return (Event, (self.kind, self.task, str(self), self.end))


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
    state: np.ndarray | None = None
    barrier_smooth: np.ndarray | None = None
    #: robustness of each task of a choice's branches (order of the supervisor's
    #: ``choice_terms.tasks``); None: taken from ``eventually`` / ``barrier``
    choice: np.ndarray | None = None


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
    pursued: int | None = None
    windows: tuple[tuple[float, float], ...] | None = None
    commitments: tuple = ()
    visits: tuple[tuple[float, ...], ...] = ()
    tangent_side: float | None = None
    branch: tuple[int | None, ...] = ()
    stall: StallState = StallState()
    #: one :class:`~.choices.ChoiceState` per choice between tasks (decomposition order)
    choices: tuple[ChoiceState, ...] = ()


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
    events: tuple[str, ...] = ()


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
    tangent: tuple | None = None
    #: the pursued task has made no progress for a while: solve this step from more
    #: starting guesses than the warm start (the controller's multi-start)
    restart: bool = False
    pull: float = 1.0  # multiplier w of the potential (:func:`pull_weight`)


def stay_tasks(decomposition) -> tuple:
    """The "stay" barrier tasks of the reach-and-stay tasks: one per branch, named
    ``<task>.stay<j>``, kind ``always`` with origin ``stay``; off until the supervisor commits
    to the branch (their window is the latest the dwell can end)."""
    from ..stl.decompose import Task

    out = []
    for task in decomposition.eventually:
        if task.dwell <= 0:
            continue
        branches = task.branches or (task.predicates,)
        for j, preds in enumerate(branches):
            out.append(Task("always", task.a, task.b + task.dwell, tuple(preds),
                            f"{task.name}.stay{j}", "stay", task.source,
                            choice=task.choice, branch_of=task.branch_of))
    return tuple(out)


def branch_tasks(task) -> tuple:
    """The objective pseudo-tasks of a choice: one per branch, named ``<task>.branch<j>``
    (origin ``branch``); empty for any other task.

    A choice is a reach-and-stay choice (``task.branches``) or an Eventually task with one
    disjunction among its conjuncts, ``F[a,b] ((p | q) & r)``: its branches are ``p & r``
    and ``q & r``. The potential then pulls towards one branch at a time (a smooth maximum
    over both pulls towards whichever is nearer, which need not be the one the tour wants,
    and between two equally near ones it pulls towards neither).
    """
    from ..stl.ast import And, Or
    from ..stl.decompose import Task

    if task.kind != "eventually":
        return ()
    branches = task.branches
    if not branches and task.dwell <= 0 and task.recur is None:
        ors = [c for c in task.predicates if isinstance(c, Or)]
        if len(ors) == 1:
            rest = tuple(c for c in task.predicates if c is not ors[0])
            branches = tuple(
                rest + (tuple(d.operands) if isinstance(d, And) else (d,))
                for d in ors[0].operands)
    if not branches:
        return ()
    return tuple(Task("eventually", task.a, task.b, tuple(preds), f"{task.name}.branch{j}",
                      "branch", task.source, choice=task.choice, branch_of=task.branch_of)
                 for j, preds in enumerate(branches))


class Supervisor:
    """Task bookkeeping for one method on one decomposition (see the module docstring).

    Parameters
    ----------
    method : Method
        Which task kinds go to the objective and to barrier rows; how Eventually barrier
        ramps are made.
    decomposition : Decomposition
    ev_terms, obj_terms, cbf_terms : TermSet
        The terms of every Eventually task, of the objective tasks and of the barrier tasks
        (the latter with the :func:`stay_tasks` appended when there are reach-and-stay tasks).
    horizon : int
        Stages N of the program (stage data has N + 1 columns).
    step_dt : float
        Length of a stage in seconds.
    cbf_design : CBFDesign
    dt : float, optional
        Control period (the spacing of a recurrence chain's visits); defaults to step_dt.
    exact_until : bool
        Release an Until's left operand once its right operand is met (default); False keeps
        the static rewrite ``G[0,b] left``.
    position_index : sequence of int, optional
        Position states (for the tangential term); None turns the tangential term off.
    eta : float
        Sharpness of the smooth minimum of the barrier composition (the program's eta2).
    target : float
        The program's target robustness (the tangential weight follows the pull's size).
    tangent_weight : float
        Weight of the tangential term relative to the potential (0 turns it off).
    choice_terms : TermSet, optional
        The terms of every task of a choice's branches (both kinds), measured for the
        commitment rule; None: Eventually values from ``ev_terms``, Always values from the
        barrier terms (0, "holds", for an Always task with no barrier term).
    """

    #: the tangential term switches on below this composed barrier value, off above +0.3
    #: (0.5 let stlpy's DoorPuzzle robot brake against each box before turning; docs/method.md)
    TANGENT_ON = 1.5

    def __init__(self, method, decomposition, ev_terms, obj_terms, cbf_terms, horizon: int,
                 step_dt: float, cbf_design: CBFDesign, *, dt: float | None = None,
                 exact_until: bool = True, position_index=None, eta: float = 10.0,
                 target: float = 1.0, tangent_weight: float = 0.5, choice_terms=None,
                 pull_max: float = 1.0,
                 travel: tuple[float, float] = (float("nan"), float("nan"))):
        self.method = method
        self.decomposition = decomposition
        self.ev_terms, self.obj_terms, self.cbf_terms = ev_terms, obj_terms, cbf_terms
        self.horizon, self.step_dt = int(horizon), float(step_dt)
        self.dt = float(dt) if dt is not None else float(step_dt)
        self.design = cbf_design
        self.exact_until = bool(exact_until)
        ev = decomposition.eventually
        # Index of each objective / barrier task in decomposition.eventually (-1: Always).
        self._obj_ev = tuple(_index_in(t, ev) for t in obj_terms.tasks)
        ev_names = {t.name: k for k, t in enumerate(ev)}
        # Branch pseudo-tasks of the objective: objective task index -> (Eventually index, j).
        self._branch = _derived_tasks(obj_terms.tasks, "branch", ev_names)
        # Eventually index -> its branch rows in the objective, in branch order.
        self._branch_rows: dict[int, list[int]] = {}
        for i, (k, _) in sorted(self._branch.items(), key=lambda kv: kv[1]):
            self._branch_rows.setdefault(k, []).append(i)
        self._bar_ev = tuple(_index_in(t, ev) for t in cbf_terms.tasks)
        # Stay tasks: barrier task index -> (Eventually index, branch).
        self._stay = _derived_tasks(cbf_terms.tasks, "stay", ev_names)
        # Until: barrier task index (left half) -> Eventually index (right half).
        self._until = {}
        for i, t in enumerate(cbf_terms.tasks):
            if t.origin == "until" and t.kind == "always":
                for k, e in enumerate(ev):
                    if e.origin == "until" and e.source is t.source:
                        self._until[i] = k
        self.eta, self.target = float(eta), float(target)
        self.tangent_weight = float(tangent_weight)
        # the growing pull: its cap, and the system's (speed, acceleration) at full input
        self.pull_max = float(pull_max)
        self.travel = (float(travel[0]), float(travel[1]))
        self._pos = list(position_index) if position_index is not None else None
        self._grads = None
        if position_index is not None and cbf_terms.n_terms and len(ev) and tangent_weight > 0:
            self._grads = self._gradient_functions(list(position_index))
        self.choice_terms = choice_terms
        self._choice_tasks = (tuple(choice_terms.tasks) if choice_terms is not None else
                              tuple(t for t in decomposition.tasks if t.choice is not None))

    def _gradient_functions(self, pos):
        import casadi as ca

        from .terms import OFF, smooth_min_sx

        n = self.cbf_terms.h.size_in(0)[0]
        x = ca.SX.sym("x", n)
        gam = ca.SX.sym("gam", self.cbf_terms.n_terms)
        mask = ca.SX.sym("mask", self.cbf_terms.n_terms)
        b = smooth_min_sx(self.cbf_terms.h(x) - gam + (1 - mask) * OFF, self.eta)
        em = ca.SX.sym("em", self.ev_terms.n_terms)
        r = smooth_min_sx(self.ev_terms.h(x) + (1 - em) * OFF, self.eta)
        return (ca.Function("b_grad", [x, gam, mask], [b, ca.jacobian(b, x)[pos]]),
                ca.Function("rho_grad", [x, em], [r, ca.jacobian(r, x)[pos]]))

    # -- measurements -------------------------------------------------------------------
    def measure(self, x: np.ndarray) -> TaskValues:
        """The task robustness and barrier-term values at state x."""
        ev = (self.ev_terms.task_robustness(x) if self.decomposition.eventually
              else np.zeros(0))
        bar = (self.cbf_terms.values(x) if self.cbf_terms.n_terms
               else np.zeros(0))
        choice = (self.choice_terms.task_robustness(x) if self.choice_terms is not None
                  and self.choice_terms.n_terms else None)
        return TaskValues(ev, bar, np.asarray(x, float), choice=choice)

    # -- the two calls ------------------------------------------------------------------
    def init(self, values: TaskValues, t0: float = 0.0) -> SupervisorState:
        """State at the start: nothing met; Always terms due at t0 switched on."""
        tasks_e = self.decomposition.eventually
        n_ev = len(tasks_e)
        ramps, _ = self._always_ramps((None,) * self.cbf_terms.n_terms, values, t0)
        return SupervisorState((None,) * n_ev, ramps, None,
                               tuple((t.a, t.b) for t in tasks_e), (None,) * n_ev,
                               ((),) * n_ev, None, (None,) * n_ev, StallState(),
                               tuple(ChoiceState(c.index)
                                     for c in self.decomposition.choices))

    def step(self, state: SupervisorState, values: TaskValues,
             t: float) -> tuple[Decision, SupervisorState]:
        """Decide the program data at time t from the measured values."""
        tasks_e = self.decomposition.eventually
        n_ev = len(tasks_e)
        windows = state.windows or tuple((tk.a, tk.b) for tk in tasks_e)
        commitments = state.commitments or (None,) * n_ev
        visits = state.visits or ((),) * n_ev
        choices, choice_events = self._choose(state, windows, visits, values, t)
        satisfied, windows, commitments, visits, events = self._update_tasks(
            state.satisfied_at, windows, commitments, visits, values, t)
        events = choice_events + events
        off = self._not_chosen(choices)
        ev_off = [off(tk) for tk in tasks_e] if choices else None
        # a reach-and-stay task of a branch not chosen does not commit its dwell
        for k, task in enumerate(tasks_e):
            if ev_off and ev_off[k] and task.dwell > 0 and commitments[k] is not None and (
                    (state.commitments or (None,) * n_ev)[k] is None):
                satisfied = satisfied[:k] + (None,) + satisfied[k + 1:]
                commitments = commitments[:k] + (None,) + commitments[k + 1:]
                events = [e for e in events if not e.startswith(f"{task.name} committed")]
        active, pursued, preferred = self._pursue(satisfied, windows, values, t,
                                                  state.pursued, commitments, events,
                                                  excluded=ev_off)
        branch = self._choose_branches(state.branch or (None,) * n_ev, active, satisfied,
                                       windows, values, events, preferred)
        stall, restart = self._stall(state.stall, state.pursued, pursued, values, t, events)
        ramps, on_a = self._always_ramps(state.ramps, values, t)
        bar_off = ([off(self.cbf_terms.tasks[i]) for i in self.cbf_terms.task_of_term]
                   if choices else [])
        if any(bar_off):
            # a barrier of a branch not chosen stays off; its ramp is designed when chosen
            ramps = tuple(None if o else r for o, r in zip(bar_off, ramps, strict=True))
            on_a = [i for i in on_a if not off(self.cbf_terms.tasks[i])]
        ramps, on_e = self._eventually_ramps(ramps, values, t, active)
        ramps = self._stay_ramps(ramps, commitments, state.commitments or (None,) * n_ev, t)
        objective_mask = self._objective_mask(active, t, branch)
        if choices and self.obj_terms.n_terms:
            objective_mask = objective_mask * np.array(
                [0.0 if off(self.obj_terms.tasks[i]) else 1.0
                 for i in self.obj_terms.task_of_term])
        gamma, barrier_mask = self._stage_data(ramps, t, active, commitments, satisfied)
        if any(bar_off):
            barrier_mask[np.array(bar_off, dtype=bool), :] = 0.0
        for i, k in self._until.items():
            if self.exact_until and satisfied[k] is not None and (
                    state.satisfied_at[k] is None):
                name = self.cbf_terms.tasks[i].name
                events.append(Event("release", name, f"{name} released ("
                                    f"{tasks_e[k].name} met at {satisfied[k]:g} s)"))
        tangent, side = self._tangent(values, gamma, barrier_mask, active, state.tangent_side)
        if side != state.tangent_side:
            events.append(Event("tangent_off" if side is None else "tangent_on", "",
                                "tangential term " + ("off" if side is None else
                                                      f"on, side {side:+g}")))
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
            events=tuple(events),
        )
        pull = max((pull_weight(-float(values.eventually[k]), windows[k][1] - t, *self.travel,
                                self.pull_max) for k in np.flatnonzero(active)), default=1.0)
        decision = Decision(objective_mask, gamma, barrier_mask, record, tangent, restart, pull)
        return decision, SupervisorState(satisfied, ramps, pursued, windows, commitments,
                                         visits, side, branch, stall, choices)

    # -- choices between tasks ------------------------------------------------------------
    def _choose(self, state: SupervisorState, windows, visits, values: TaskValues, t: float):
        """Every choice's branch at t (:func:`~.choices.decide`), from the tasks' values now.

        An Eventually task counts as met when it was met before or is met now (inside its
        window with rho >= 0); a recurrence once visited; a reach-and-stay task once its dwell
        is committed. An Until's left half ends where its right half was met (exact Until).
        """
        dec = self.decomposition
        if not dec.choices:
            return (), []
        old = state.choices or tuple(ChoiceState(c.index) for c in dec.choices)
        ev = dec.eventually
        sat = state.satisfied_at
        rho = self._choice_values(values)
        statuses: dict[tuple[int, int], list[TaskStatus]] = {}
        for i, task in enumerate(self._choice_tasks):
            if task.kind == "eventually":
                k = _index_in(task, ev)
                a, b = windows[k]
                now = (task.dwell <= 0 and a - TIME_TOL <= t <= b + TIME_TOL
                       and values.eventually[k] >= 0)
                met = sat[k] is not None or bool(visits[k]) or now
                st = TaskStatus("eventually", a, b, float(rho[i]), met)
            else:
                b = task.b
                half = next((k for k, e in enumerate(ev) if task.origin == "until"
                             and e.origin == "until" and e.source is task.source), None)
                if self.exact_until and half is not None and sat[half] is not None:
                    b = min(b, sat[half])
                st = TaskStatus("always", task.a, b, float(rho[i]))
            statuses.setdefault((task.choice, task.branch_of), []).append(st)
        out: list[ChoiceState] = []
        events: list[str] = []
        for c, cs in zip(dec.choices, old, strict=True):
            branches = [statuses.get((c.index, j), []) for j in range(c.n_branches)]
            new, ev_c = decide(cs, branches, t, self.dt)
            out.append(new)
            events.extend(Event("choice", f"choice {c.index}", e) for e in ev_c)
        return tuple(out), events

    def _choice_values(self, values: TaskValues) -> np.ndarray:
        """Robustness of every choice task now (see ``choice_terms``)."""
        if values.choice is not None:
            return np.asarray(values.choice, float)
        ev = self.decomposition.eventually
        out = np.zeros(len(self._choice_tasks))
        for i, task in enumerate(self._choice_tasks):
            k = _index_in(task, ev)
            if k >= 0:
                out[i] = values.eventually[k]
                continue
            rows = [j for j, ii in enumerate(self.cbf_terms.task_of_term)
                    if self.cbf_terms.tasks[ii] is task]
            out[i] = float(np.min(np.asarray(values.barrier)[rows])) if rows else 0.0
        return out

    def _not_chosen(self, choices):
        """``task -> True`` when the task belongs to a branch not chosen."""
        chosen = {c.index: c.chosen for c in choices}

        def off(task) -> bool:
            return (task.choice is not None and task.choice in chosen
                    and chosen[task.choice] != task.branch_of)

        return off

    # -- rules --------------------------------------------------------------------------
    def _update_tasks(self, satisfied_at, windows, commitments, visits, values, t):
        """Met / committed / visited Eventually tasks at t (see the module docstring)."""
        tasks_e = self.decomposition.eventually
        sat, win, com, vis = list(satisfied_at), list(windows), list(commitments), list(visits)
        events: list[Event] = []
        for k, task in enumerate(tasks_e):
            if sat[k] is not None:
                continue
            a, b = win[k]
            inside = a - TIME_TOL <= t <= b + TIME_TOL
            if task.dwell > 0:
                if not inside:
                    continue
                vals = [self._branch_value(k, j, values)
                        for j in range(max(1, len(task.branches)))]
                c = commit_dwell(task, t, vals, COMMIT_MARGIN)
                if c is not None:
                    sat[k], com[k] = float(t), c
                    events.append(Event("commit", task.name, f"{task.name} committed to"
                                        f" branch {c.branch}: G[{c.start:g}, {c.end:g}]", c.end))
            elif task.recur is not None:
                if inside and values.eventually[k] >= 0:
                    vis[k] = vis[k] + (float(t),)
                    nxt = next_recurrence_window(task, t, self.dt)
                    if nxt is None:
                        sat[k] = float(t)
                        events.append(Event("chain", task.name,
                                            f"{task.name} chain complete at {t:g} s"))
                    else:
                        win[k] = nxt
                        events.append(Event("visit", task.name, f"{task.name} visit"
                                            f" {len(vis[k])} at {t:g} s, next window"
                                            f" [{nxt[0]:g}, {nxt[1]:g}]"))
            elif inside and values.eventually[k] >= 0:
                sat[k] = float(t)
        return tuple(sat), tuple(win), tuple(com), tuple(vis), events

    def _choose_branches(self, branch, active, satisfied, windows, values, events,
                         preferred=None):
        """Pick the branch a pursued choice is pulled towards, once (kept until the task is
        met): the branch the tour chose (``preferred``), else the branch with the least
        predicted distance, from here to the branch plus from the branch's best point to
        the next pending Eventually task."""
        out = list(branch)
        tasks_e = self.decomposition.eventually
        for k, task in enumerate(tasks_e):
            if k not in self._branch_rows or out[k] is not None or not active[k]:
                continue
            rows = self._branch_rows[k]
            if preferred and k in preferred:
                out[k] = int(preferred[k])
                events.append(Event("branch", task.name,
                                    f"{task.name} pursues branch {out[k]} (first task of the"
                                    " shortest tour)"))
                continue
            if values.state is None:
                out[k] = 0
                continue
            x = values.state
            rho = self.obj_terms.task_robustness(x)
            pending = [i for i in range(len(tasks_e)) if i != k and satisfied[i] is None
                       and windows[i][1] >= windows[k][1]]
            nxt = min(pending, key=lambda i: windows[i][1]) if pending else None
            costs = []
            for i in rows:
                cost = max(0.0, -float(rho[i]))
                if nxt is not None:
                    point = self._best_point(i, x)
                    cost += max(0.0, -float(self.ev_terms.task_robustness(point)[nxt]))
                costs.append(cost)
            out[k] = int(np.argmin(costs))
            events.append(Event("branch", task.name, f"{task.name} pursues branch {out[k]}"
                                " (predicted distances " + ", ".join(f"{c:.2f}" for c in costs)
                                + ")"))
        return tuple(out)

    def _best_point(self, i: int, x: np.ndarray) -> np.ndarray:
        """x with its positions moved to where objective task i's robustness is largest
        (a small NLP over the positions; x itself without position states)."""
        if self._pos is None:
            return x
        cache = self.__dict__.setdefault("_points", {})
        if i not in cache:
            import casadi as ca

            pos = self._pos
            p = ca.SX.sym("p", len(pos))
            base = ca.DM(np.zeros_like(x))
            xs = ca.vertcat(*[p[pos.index(r)] if r in pos else base[r]
                              for r in range(x.size)])
            vals = self.obj_terms.h(xs)
            rows = [jj for jj, ii in enumerate(self.obj_terms.task_of_term) if ii == i]
            v = vals[rows]
            m = ca.mmin(v)
            r = m - ca.log(ca.sum1(ca.exp(-self.eta * (v - m)))) / self.eta
            nlp = ca.nlpsol("best_point", "ipopt", {"x": p, "f": -r},
                            {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"})
            cache[i] = np.asarray(nlp(x0=x[pos])["x"]).ravel()
        out = np.array(x, float)
        out[self._pos] = cache[i]
        return out

    def _branch_value(self, k: int, j: int, values: TaskValues) -> float:
        """Composed barrier value (smooth min, gamma = 0) of branch j's stay terms."""
        idx = [jj for jj, i in enumerate(self.cbf_terms.task_of_term)
               if self._stay.get(int(i)) == (k, j)]
        if not idx:  # the method has no stay barrier (CBF terms off): exact robustness
            return float(values.eventually[k])
        v = np.asarray(values.barrier, float)[idx]
        m = v.min()
        return float(m - np.log(np.exp(-self.eta * (v - m)).sum()) / self.eta)

    def _pursue(self, satisfied, windows, values, t, pursued, commitments=(), events=None,
                excluded=None):
        """Earliest-deadline rule on the current windows; one task among ties (the first of
        the shortest tour through them, :func:`~.task_rules.best_tour`, when positions are
        known; else the closest). While a dwell is running, only tasks due before it ends
        are pursued: a later task's pull would press the robot against the stay barrier for
        nothing. ``excluded`` tasks (of a branch not chosen) are not pursued. Returns
        (active mask, pursued index, {task: branch the tour chose})."""
        n = len(satisfied)
        live = np.array([satisfied[i] is None and t <= windows[i][1] + TIME_TOL
                         and not (excluded is not None and excluded[i])
                         for i in range(n)], dtype=bool)
        dwell_end = max((c.end for c in commitments if c is not None
                         and c.start - TIME_TOL <= t <= c.end + TIME_TOL), default=None)
        if dwell_end is not None:
            live &= np.array([w[1] <= dwell_end + TIME_TOL for w in windows], dtype=bool)
        active = np.zeros(n, dtype=bool)
        if not live.any():
            return active, None, {}
        deadlines = np.array([w[1] for w in windows])
        earliest = deadlines[live].min()
        tied = [int(i) for i in np.flatnonzero(live & (deadlines <= earliest + TIME_TOL))]
        preferred: dict[int, int] = {}
        tour = None
        if (len(tied) > 1 and pursued not in tied and self._pos is not None
                and values.state is not None):
            tour = self._tour_first(tied, values.state, events)
        if tour is not None:
            k, preferred = tour
        else:
            k = pick_tied(deadlines, values.eventually, live, pursued)
        if k is None:
            return active, None, {}
        active[k] = True
        return active, k, preferred

    def _tour_first(self, tied, x, events):
        """The first task of the shortest tour through the tied tasks and its branch, or
        None when a tied task is not in the objective (CBF-only: no best point to go to)."""
        nodes = []
        for k in tied:
            rows = self._branch_rows.get(k) or [i for i, kk in enumerate(self._obj_ev)
                                                if kk == k]
            if not rows:
                return None
            nodes.append(np.array([self._best_point(i, x)[self._pos] for i in rows]))
        order, length = best_tour(x[self._pos], nodes)
        first, node = order[0]
        k = tied[first]
        names = self.decomposition.eventually
        if events is not None:
            events.append(Event("tour", names[k].name, "tour " + " -> ".join(
                names[tied[i]].name for i, _ in order) + f" ({length:.2f} m straight-line)"))
        return k, ({k: node} if k in self._branch_rows else {})

    #: stall: the pursued task's robustness rose by less than STALL_GAIN over STALL_WINDOW s
    STALL_WINDOW = 1.5
    STALL_GAIN = 0.05

    def _stall(self, stall: StallState, old, pursued, values: TaskValues, t: float, events):
        """Progress of the pursued task; ``restart`` once per window while it is stalled."""
        if pursued is None:
            return StallState(), False
        if pursued != old:
            stall = StallState()
        stall, stalled = update_stall(stall, t, float(values.eventually[pursued]),
                                      self.STALL_WINDOW, self.STALL_GAIN)
        restart = stalled and t - stall.restarted_at >= self.STALL_WINDOW - TIME_TOL
        if restart:
            stall = StallState(stall.history, stall.detour_until, stall.waypoint, float(t))
            name = self.decomposition.eventually[pursued].name
            events.append(Event("stall", name, f"stall: {name} gained < {self.STALL_GAIN:g}"
                                f" in {self.STALL_WINDOW:g} s; more starting guesses"))
        return stall, restart

    def _always_ramps(self, ramps, values: TaskValues, t: float):
        """Design the ramp of every Always barrier term due to be switched on at time t."""
        d = self.design
        out = list(ramps)
        switched = []
        for j, i in enumerate(self.cbf_terms.task_of_term):
            task = self.cbf_terms.tasks[i]
            if (task.kind != "always" or task.origin == "stay" or out[j] is not None
                    or t < task.a - d.lead - TIME_TOL):
                continue
            out[j] = design_ramp(float(values.barrier[j]), t, task.a, d.margin, d.relax,
                                 d.min_ramp)
            switched.append(int(i))
        return tuple(out), switched

    def _stay_ramps(self, ramps, commitments, old, t: float):
        """gamma = 0 from the commitment on, for the committed branch's stay terms."""
        out = list(ramps)
        for j, i in enumerate(self.cbf_terms.task_of_term):
            key = self._stay.get(int(i))
            if key is None or out[j] is not None:
                continue
            c = commitments[key[0]]
            if c is not None and c.branch == key[1]:
                # constant gamma below the value the branch had at t* (COMMIT_MARGIN)
                out[j] = Ramp(STAY_MARGIN, STAY_MARGIN, float(t), float(t))
        return tuple(out)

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

    def _objective_mask(self, active, t: float, branch=None) -> np.ndarray:
        flags = []
        for i, (task, k) in enumerate(zip(self.obj_terms.tasks, self._obj_ev, strict=True)):
            if i in self._branch:  # only the chosen branch of a pursued choice pulls
                kk, j = self._branch[i]
                flags.append(bool(active[kk]) and branch is not None and branch[kk] == j)
            elif k >= 0:
                flags.append(bool(active[k]))
            else:  # an Always task in the objective counts while t is in its window
                flags.append(task.a - TIME_TOL <= t <= task.b + TIME_TOL)
        return self.obj_terms.term_mask(np.array(flags, dtype=bool))

    def _stage_data(self, ramps, t: float, active, commitments=None, satisfied=None):
        N, n_c = self.horizon, self.cbf_terms.n_terms
        G = np.zeros((3, n_c, N + 1))
        M = np.zeros((n_c, N + 1))
        for j, i in enumerate(self.cbf_terms.task_of_term):
            task = self.cbf_terms.tasks[i]
            k_ev = self._bar_ev[i]
            on_now = k_ev < 0 or bool(active[k_ev])
            if not on_now or ramps[j] is None:  # not switched on (yet), or no longer pursued
                continue
            start, end = -np.inf, task.b
            stay = self._stay.get(int(i))
            if stay is not None:
                c = commitments[stay[0]] if commitments else None
                if c is None or c.branch != stay[1]:
                    continue
                start, end = c.start, c.end
            k_until = self._until.get(int(i))
            if (self.exact_until and k_until is not None and satisfied is not None
                    and satisfied[k_until] is not None):
                end = min(end, satisfied[k_until])
            for k in range(N + 1):
                tk = t + k * self.step_dt
                G[:, j, k] = ramps[j].derivatives(tk)
                M[j, k] = 1.0 if start - TIME_TOL <= tk <= end + TIME_TOL else 0.0
        return G, M

    def _tangent(self, values: TaskValues, gamma, mask, active, side):
        """The tangential term (direction, weight) and the side kept (None: off)."""
        if self._grads is None or values.state is None or not active.any():
            return None, None
        b_fn, r_fn = self._grads
        x = values.state
        # obstacles only: a stay barrier holds the robot inside a region, where sliding
        # along the boundary would only add sampling error
        m0 = np.array([0.0 if int(i) in self._stay else float(mask[j, 0])
                       for j, i in enumerate(self.cbf_terms.task_of_term)])
        if not np.any(m0):
            return None, None
        b, nb = b_fn(x, gamma[0][:, 0], m0)
        em = self.ev_terms.term_mask(active)
        r, g = r_fn(x, em)
        b, r = float(b), float(r)
        n, g = np.asarray(nb).ravel(), np.asarray(g).ravel()
        if b > self.TANGENT_ON + 0.3:
            return None, None
        nn, gn = np.linalg.norm(n), np.linalg.norm(g)
        if b > self.TANGENT_ON or nn < 1e-9 or gn < 1e-9 or n @ g >= 0 or n.size != 2:
            return None, side
        n = n / nn
        direction = np.array([-n[1], n[0]])
        if side is None:  # the side the pull leans to; counter-clockwise when head-on
            side = 1.0 if direction @ g / gn >= -0.05 else -1.0
        weight = self.tangent_weight * max(1.0, self.target - r)
        return (side * direction, weight), side


#: The pull starts to grow once less than this many times the full-speed travel time is
#: left before the pursued task's deadline (docs/method.md "Defaults").
PULL_SLACK = 2.0


def pull_weight(distance: float, time_left: float, speed: float, accel: float,
                pull_max: float, slack: float = PULL_SLACK) -> float:
    """Multiplier w of the potential: ``clip(slack * T_need / T_left, 1, pull_max)``.

    ``T_need`` is the time to cover ``distance`` (the pursued task's -rho, 0 once it holds) at
    full input in a straight line: ``distance / speed`` when the input sets the velocity, else
    ``2 sqrt(distance / accel)`` (rest to rest, bang-bang); a lower bound of the time the task
    needs. ``T_left`` is the time to its deadline. 1 when ``pull_max`` is 1, when the task
    holds, or when the scales are unknown (nan) or infinite.
    """
    if pull_max <= 1 or not distance > 0:
        return 1.0
    if np.isfinite(speed) and speed > 0:
        t_need = distance / speed
    elif np.isfinite(accel) and accel > 0:
        t_need = 2.0 * float(np.sqrt(distance / accel))
    else:
        return 1.0
    return float(np.clip(slack * t_need / max(time_left, 1e-6), 1.0, pull_max))


def _derived_tasks(tasks, origin: str, ev_names: dict) -> dict[int, tuple[int, int]]:
    """Tasks made from an Eventually task's branch ``j`` (named ``<task>.<origin><j>``):
    their index in ``tasks`` -> (index of the Eventually task, j)."""
    out = {}
    for i, t in enumerate(tasks):
        if t.origin == origin:
            base, _, j = t.name.rpartition(f".{origin}")
            out[i] = (ev_names[base], int(j))
    return out


def _index_in(task, tasks) -> int:
    """Position of ``task`` (by identity) in ``tasks``, or -1."""
    for k, other in enumerate(tasks):
        if other is task:
            return k
    return -1
