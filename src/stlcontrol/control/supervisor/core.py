"""The :class:`Supervisor`: the rules of this package run in one declared order."""

from __future__ import annotations

import numpy as np

from .. import geometry
from .choice_rule import choice_step, not_chosen
from .choices import ChoiceState
from .config import SupervisorConfig
from .context import Context
from .deepen import deepen_step
from .disjunct import choose_branches
from .events import Event
from .graph import TaskGraph
from .progress import progress_step
from .pull import pull_step
from .pursuit import pursue
from .reach import reach_step
from .records import CBFDesign, Decision, DecisionRecord, SupervisorState, TaskValues
from .stage import objective_mask, ramps_step, stage_data
from .stall import StallState, stall_step
from .tangent import barriers_on, follow_events, tangent_events, tangent_step
from .until import release_events

#: The rules of :meth:`Supervisor.step`, in the order they run; each reads the outputs of
#: the ones before it and none changes them afterwards (docs/supervisor.md).
RULES = ("choice", "progress", "reach", "deepen", "pursuit", "ramps", "stage", "disjunct", "stall",
         "objective", "until", "tangent", "pull")


class Supervisor:
    """Task bookkeeping for one method on one decomposition (see the package docstring).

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
    config : SupervisorConfig, optional
        The rules' thresholds (default: :class:`SupervisorConfig`'s defaults).
    dt : float, optional
        Control period (the spacing of a recurrence chain's visits); defaults to step_dt.
    exact_until : bool
        Release an Until's left operand once its right operand is met (default); False keeps
        the static rewrite ``G[0,b] left``.
    position_index : sequence of int, optional
        Position states (for the tour, the best points and the tangential term); None turns
        them off.
    eta : float
        Sharpness of the smooth minimum of the barrier composition (the program's eta2).
    target : float
        The program's target robustness (the tangential weight follows the pull's size).
    choice_terms : TermSet, optional
        The terms of every task of a choice's branches (both kinds), measured for the
        commitment rule; None: Eventually values from ``ev_terms``, Always values from the
        barrier terms (0, "holds", for an Always task with no barrier term).
    pull_max : float
        Cap of the growing pull (1: no growth).
    travel : (speed, acceleration)
        The system's scales at full input (nan: unknown), for the pull and reach rules.
    speed_of : callable, optional
        ``speed_of(x)``: the speed of the position states at state x (spec units), for the
        reach rule; None: unknown (the rule then only runs where the input sets the
        velocity).
    margin_goal : float
        The program's ``margin_goal`` (units of l): a met task is pulled on towards
        ``min(margin_goal, target)`` while no deadline presses (deepen rule; 0: off).
    """

    def __init__(self, method, decomposition, ev_terms, obj_terms, cbf_terms, horizon: int,
                 step_dt: float, cbf_design: CBFDesign, *,
                 config: SupervisorConfig | None = None, dt: float | None = None,
                 exact_until: bool = True, position_index=None, eta: float = 10.0,
                 target: float = 1.0, choice_terms=None, pull_max: float = 1.0,
                 travel: tuple[float, float] = (float("nan"), float("nan")),
                 route=None, length: float = 1.0, speed_of=None,
                 margin_goal: float = 0.0):
        self.method = method
        self.decomposition = decomposition
        self.config = config if config is not None else SupervisorConfig()
        self.ev_terms, self.obj_terms, self.cbf_terms = ev_terms, obj_terms, cbf_terms
        self.horizon, self.step_dt = int(horizon), float(step_dt)
        self.dt = float(dt) if dt is not None else float(step_dt)
        self.design = cbf_design
        self.exact_until = bool(exact_until)
        self.eta, self.target = float(eta), float(target)
        # the margin a met task is pulled on towards (deepen rule; 0: off), in units of l
        self.margin_goal = min(float(margin_goal), self.target)
        self.pull_max = float(pull_max)
        self.travel = (float(travel[0]), float(travel[1]))
        self.length = float(length)  # the length scale l: values are measured in it
        self._speed_of = speed_of
        # route(i, x, on): the direction along the route to Eventually task i (None: none)
        self._route = route if self.config.guidance == "geodesic" else None
        self.choice_terms = choice_terms
        self.choice_tasks = (tuple(choice_terms.tasks) if choice_terms is not None else
                             tuple(t for t in decomposition.tasks if t.choice is not None))
        ev = decomposition.eventually
        self.names = tuple(t.name for t in ev)
        self.graph = TaskGraph.build(ev, obj_terms.tasks, cbf_terms.tasks,
                                     cbf_terms.task_of_term, self.choice_tasks)
        self.context = Context(method, decomposition, self.graph, ev_terms, obj_terms, cbf_terms,
                               self.choice_tasks, cbf_design, self.config, self.horizon,
                               self.step_dt, self.dt, self.eta, self.exact_until)
        self._pos = list(position_index) if position_index is not None else None
        # the objective terms a followed route leaves on: those of no Eventually task
        self._kept_when_following = obj_terms.term_mask(np.array(
            [self.graph.obj_ev[i] is None and self.graph.obj_branch[i] is None
             for i in range(len(obj_terms.tasks))], dtype=bool))
        self._points = None
        self._grads = None
        if self._pos is not None:
            rows = [i for i in range(len(obj_terms.tasks))
                    if self.graph.obj_ev[i] is not None or self.graph.obj_branch[i] is not None]
            self._points = geometry.BestPoints(obj_terms, rows, self._pos, self.eta)
            if cbf_terms.n_terms and len(ev) and self.config.tangent_weight > 0:
                self._grads = geometry.gradient_functions(cbf_terms, ev_terms, self.eta,
                                                          self._pos)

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
        n_bar = len(self.cbf_terms.tasks)
        ramps, _ = ramps_step(self.context, (None,) * self.cbf_terms.n_terms, values, t0,
                              np.zeros(n_ev, dtype=bool), (None,) * n_ev, [False] * n_bar)
        return SupervisorState((None,) * n_ev, ramps, None,
                               tuple((t.a, t.b) for t in tasks_e), (None,) * n_ev,
                               ((),) * n_ev, None, (None,) * n_ev, StallState(),
                               tuple(ChoiceState(c.index)
                                     for c in self.decomposition.choices))

    def step(self, state: SupervisorState, values: TaskValues,
             t: float) -> tuple[Decision, SupervisorState]:
        """Decide the program data at time t from the measured values (the rules in the
        order of :data:`RULES`); a pure function of its arguments."""
        ctx, g, cfg = self.context, self.graph, self.config
        n_ev = len(self.names)
        windows = state.windows or tuple((tk.a, tk.b) for tk in self.decomposition.eventually)
        old_commitments = state.commitments or (None,) * n_ev
        visits = state.visits or ((),) * n_ev
        points = dict(state.best_points)
        events: list = []

        def best_point(i: int, x: np.ndarray) -> np.ndarray:
            return self._best_point(points, i, x, events)

        # choice: a branch per choice; the tasks of the others are off for every rule below
        choices, choice_events = choice_step(ctx, state, windows, visits, values, t)
        ev_off = not_chosen(choices, g.ev_choice)
        bar_off = not_chosen(choices, g.bar_choice)
        obj_off = not_chosen(choices, g.obj_choice)
        # progress: met, dwell committed (not for a branch not chosen), recurrence visits
        satisfied, windows, commitments, visits, progress_events = progress_step(
            ctx, state.satisfied_at, windows, old_commitments, visits, values, t, ev_off)
        events += choice_events + progress_events
        events += self._lost(state, satisfied, windows, values, t, ev_off)
        # reach: a task that can no longer be met in time, reported when that is certain
        speed_now = (self._speed_of(values.state) / self.length
                     if self._speed_of is not None and values.state is not None
                     else float("nan"))
        reported, reach_events = reach_step(self.names, windows, satisfied, ev_off,
                                            values.eventually, t, self.travel, speed_now,
                                            state.reported, self.length, cfg.time_tol)
        events += reach_events
        # deepen: a task just met pulled on towards the margin while no deadline presses
        deepening, deepen_events = deepen_step(
            cfg, self.decomposition.eventually, self.names, self.margin_goal,
            state.deepening, state.satisfied_at, satisfied, windows, ev_off,
            values.eventually, t, self.dt, self.travel,
            state.deepening is not None and state.pursued == state.deepening
            and state.stall.since is not None)
        events += deepen_events
        # pursuit and the tour among tied tasks; the branch a pursued choice-task pulls to
        if deepening is not None:
            active, pursued, preferred = np.zeros(n_ev, dtype=bool), deepening, {}
            active[deepening] = True
        else:
            active, pursued, preferred = pursue(g, self.names, satisfied, windows, values,
                                                t, state.pursued, commitments, ev_off,
                                                best_point, self._pos, events, cfg.time_tol)
        # ramps, then the barrier masks of this step
        ramps, switched = ramps_step(ctx, state.ramps, values, t, active, commitments, bar_off)
        gamma, barrier_mask = stage_data(ctx, ramps, t, active, commitments, satisfied,
                                         bar_off)
        route_distance = None
        if self._route is not None:
            routes, on = self._route, barriers_on(g, self.cbf_terms, barrier_mask)

            def route_distance(k, j, x):
                d = routes.distance(k, x, on, j)
                return None if d is None else d / self.length
        # a stall that outlasted a window after its restart with the pull blocked by a
        # barrier (the tangential term on): the branch is left. A stall in free space is
        # the pull rule's slow approach while time is plenty, not a dead end.
        stuck = (state.pursued if pursued is not None and pursued == state.pursued
                 and state.tangent_side is not None
                 and state.stall.stalled_for(t) >= cfg.stall_window - cfg.time_tol
                 else None)
        branch, abandoned = choose_branches(
            g, self.names, self.obj_terms, self.ev_terms, state.branch or (None,) * n_ev,
            active, satisfied, windows, values, events, best_point, preferred,
            route_distance, stuck, state.abandoned)
        old_stall = state.stall
        if stuck is not None and branch[stuck] != (state.branch or (None,) * n_ev)[stuck]:
            old_stall = StallState()  # a new branch: a new history
        progress, measure = self._progress(state, values, pursued, branch, barrier_mask)
        if measure != old_stall.measure:
            old_stall = StallState(measure=measure)  # another measure: a new history
        stall, restart = stall_step(cfg, old_stall, state.pursued, pursued, progress, t,
                                    self.names[pursued] if pursued is not None else "",
                                    events)
        obj_mask = objective_mask(ctx, active, t, branch, obj_off)
        events += release_events(g.bar_until, [tk.name for tk in self.cbf_terms.tasks],
                                 self.names, state.satisfied_at, satisfied, self.exact_until)
        route = None
        if self._route is not None and pursued is not None:
            route_fn, target = self._route, int(pursued)
            # to the branch the pursued task pulls to (the disjunct rule's pick)
            picked = branch[target]

            def route(x, on):
                return route_fn(target, x, on, picked)
        # a side is chosen for one target: a new pursued task chooses again
        same = pursued == state.pursued
        kept_side = state.tangent_side if same else None
        outcome = tangent_step(cfg, self._grads, g, self.cbf_terms, self.ev_terms, values,
                               gamma, barrier_mask, active, kept_side, self.target, route,
                               state.tangent_routed and same, state.following and same)
        tangent, side, routed = outcome.term, outcome.side, outcome.routed
        events += tangent_events(state.tangent_side, side)
        events += follow_events(state.following and same, outcome.follows)
        if outcome.follows:  # the route replaces the pursued tasks' potential
            obj_mask = obj_mask * self._kept_when_following
        pull = pull_step(cfg, values, windows, active, t, self.travel, self.pull_max)
        record = self._record(active, state.satisfied_at, satisfied, switched, barrier_mask,
                              events)
        decision = Decision(obj_mask, gamma, barrier_mask, record, tangent, restart, pull)
        return decision, SupervisorState(satisfied, ramps, pursued, windows, commitments,
                                         visits, side, branch, stall, choices,
                                         tuple(sorted(points.items())), routed, abandoned,
                                         reported, outcome.follows, deepening)

    def _progress(self, state, values, pursued, branch, barrier_mask) -> tuple[float, str]:
        """The stall rule's measure of the pursued task's progress, and its name: minus the
        geodesic distance to it (units of l) while its detour route is followed (going
        round a wall, the robustness falls while the robot gains ground), else its
        robustness."""
        if pursued is None:
            return 0.0, "robustness"
        if (state.following and pursued == state.pursued and self._route is not None
                and values.state is not None):
            on = barriers_on(self.graph, self.cbf_terms, barrier_mask)
            d = self._route.distance(int(pursued), values.state, on, branch[int(pursued)])
            if d is not None and np.isfinite(d):
                return -d / self.length, "route"
        return float(values.eventually[pursued]), "robustness"

    def _lost(self, state, satisfied, windows, values, t, ev_off) -> list:
        """A ``lost`` event at the first step after an Eventually task's window closed
        unmet (not for a branch not chosen), with its robustness then: reported when it
        happens, not only in the final verdict."""
        out = []
        tol = self.config.time_tol
        for i, (_, b) in enumerate(windows):
            if satisfied[i] is not None or ev_off[i] or not (t - self.dt < b + tol < t):
                continue
            rho = float(values.eventually[i]) * self.length
            out.append(Event("lost", self.names[i],
                             f"lost {self.names[i]}: its window closed at {b:g} s unmet"
                             f" (robustness {rho:.3g})"))
        return out

    def _record(self, active, old_satisfied, satisfied, switched, barrier_mask,
                events) -> DecisionRecord:
        cbf_tasks = self.cbf_terms.tasks
        return DecisionRecord(
            active=tuple(n for n, a in zip(self.names, active, strict=True) if a),
            met=tuple(n for n, old, new in zip(self.names, old_satisfied, satisfied,
                                               strict=True)
                      if old is None and new is not None),
            switched_on=tuple(dict.fromkeys(cbf_tasks[i].name for i in switched)),
            barrier_on=tuple(dict.fromkeys(
                cbf_tasks[i].name for j, i in enumerate(self.cbf_terms.task_of_term)
                if barrier_mask[j, 0] > 0)),
            events=tuple(events),
        )

    def _best_point(self, points: dict, i: int, x: np.ndarray, events: list) -> np.ndarray:
        """x with its positions moved to where objective task i's robustness is largest
        (x itself without position states). Solved once per run, from the state of the first
        step that needs it, and kept in ``points`` (the state's ``best_points``); a failed
        solve is recorded as a ``geometry`` event."""
        if self._pos is None or self._points is None:
            return x
        if i not in points:
            sol = self._points.solve(i, x[self._pos])
            points[i] = tuple(float(v) for v in sol.position)
            if not sol.success:
                name = self.obj_terms.tasks[i].name
                events.append(Event("geometry", name, f"best point of {name}: IPOPT ended"
                                    f" with {sol.status}; the point it ended at is used"))
        out = np.array(x, float)
        out[self._pos] = points[i]
        return out
