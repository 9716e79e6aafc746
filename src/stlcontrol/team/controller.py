"""The decentralised team controller: per agent, a nominal input that pursues its goals and a
safety filter (a small QP) that keeps it apart from its neighbours and out of obstacles.

Per step, for N double integrators (docs/teams.md, "Controller"):

1. **Targets** (per agent, O(1) each): the pending task with the earliest deadline (EDF)
   among its goals, parts of pair tasks, the cover point assigned to it and its
   recurrences; a branch is decided once, at the start, by least arrival time. Cover points
   are assigned by :func:`scipy.optimize.linear_sum_assignment` on estimated arrival times,
   revised every ``reassign`` time scales (an agent that fell behind loses its point).
2. **Nominal input**: a braking-aware velocity command towards the target (speed
   ``min(v_max, sqrt(a d_to_go), d_to_go / T)``), tracked with time constant ``T = 2 dt``.
   **Tie-break** (symmetric swaps deadlock otherwise): while another agent is ahead within
   the interaction range and the target is farther than ``3 D_s``, the commanded direction
   is turned by ``tie_break`` radians clockwise (a right-hand rule: invariant under rotations
   and translations of the whole scene).
3. **Safety filter**: min |u - u_nom|^2 over the input box subject to one row per neighbour
   within range R (found with :class:`scipy.spatial.cKDTree`, no O(N^2) step) and per
   obstacle: the braking-aware barrier of Wang, Ames and Egerstedt (2017),

       h_ij = sqrt(2 (a_i + a_j) (|dp| - D_s)) + dp' dv / |dp|  >= 0,

   (the pair can still stop before D_s with the braking a_i + a_j) with
   ``hdot >= -gamma h``, shared half and half: ``-dp' u_i <= b_ij / 2`` and
   ``dp' u_j <= b_ij / 2``. The QP (DAQP) is solved only for agents whose nominal input
   breaks a row; when it is infeasible, a relaxed QP (one slack, large weight) is solved and
   the step counts as relaxed.

Unicycles (docs/teams.md, "Unicycles"): the same rules on the look-ahead point
``q = p + l (cos theta, sin theta)``, a single integrator in ``w = M(theta) (v, omega)``;
barrier ``|q_i - q_j| - d_q`` with its own gain ``point_gamma`` (0.5), the filter solved
in w with the input box as rows, and backing off out of gridlocks (``patience``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree

from .model import Team, TeamError
from .program import TeamProgram
from .tasks import AgentPlan, Goal, Recurrence, TeamPlan, inside, region_center, region_size

#: Fraction of a goal region's inner size kept as margin when counting a visit.
VISIT_MARGIN = 0.3
#: Where an agent's input comes from (``TeamConfig.nominal``).
NOMINALS = ("filter", "program")
#: ``nominal = "program"``: a program's input that breaks one of the filter's rows by more
#: than this (times the input bound) is projected by the filter (the SQP's tolerance).
PROGRAM_ROW_TOL = 1e-5


@dataclass(frozen=True)
class TeamConfig:
    """Settings of the team controller, each relative to the problem's scales.

    Parameters
    ----------
    margin : float
        The filter keeps ``D_s = d (1 + margin)`` (d the separation): room for the sampled
        input between samples.
    speed : float
        Cruise speed ``v_max = speed * sqrt(a L)``: a the smallest input bound, L the
        separation (or the smallest goal size without one).
    brake : float
        Fraction of the input bound the barrier counts on for braking (``a_i``); below 1
        leaves authority for several neighbours at once.
    gamma : float
        Barrier gain times ``dt`` (``hdot >= -gamma/dt h``).
    tie_break : float
        Turn of the commanded direction (radians, clockwise) while another agent is ahead;
        0: off.
    reassign : float
        Period of the cover assignment's revision, in seconds over ``dt`` steps (0: once).
    relax_weight : float
        Weight of the relaxed QP's slack (relative to the input cost).
    share : {"half", "load"}
        How a pair's barrier row is shared: half each (Wang, Ames and Egerstedt), or by load
        (the agent with more binding rows takes less).
    make_way : {"target", "path"}
        Which parked agents (nothing left to do) move out of an active neighbour's way:
        those near its target, or (``"path"``) also those near the straight segment ahead
        of it to its target (they step aside, perpendicular to it).
    point_gamma : float
        Unicycles: gain of the look-ahead points' rows times ``dt`` (``hdot >=
        -point_gamma/dt h``), in (0, 1]: the rows are a lower bound of the next sample's
        gap (the norm is convex), so ``h_{k+1} >= (1 - point_gamma) h_k`` for a straight step
        of the points. Why not ``gamma``: the rows ignore the neighbour's motion, so an agent
        that follows another at speed v can close only ``point_gamma/dt h / 2``, and keeps a
        gap ``h = 2 v dt / point_gamma``; at 0.25 that is 0.7 d_q at cruise speed, and
        dense crowds of unicycles cannot flow.
    patience : float
        Unicycles: seconds an active agent may stay stopped by the filter, in contact with
        an agent of higher priority (earlier deadline), before it backs off for as long to
        ``d_q`` away from its contacts (breaks gridlocks of three or more); 0: never.
    nominal : {"filter", "program"}
        Where each agent's input comes from: the braking-aware attractive nominal and the
        safety filter (``"filter"``), or the method's per-agent step program on the SQP
        path with the pair rows as parameterised rows (``"program"``, double integrators
        only; :mod:`~stlcontrol.team.program`), the filter kept as a check of its rows.
    program_slots : int
        ``"program"``: neighbour and obstacle slots of every agent's program (the nearest
        within range; the filter holds the rows of any beyond).
    program_horizon : int
        ``"program"``: stages of the program (over a lookahead of 4 time scales).
    program_iterations : int
        ``"program"``: most QPs per agent and step (the SQP option ``max_iter``; 1: pure
        real-time iteration).
    program_tangent : float
        ``"program"``: weight of the tangential term that carries the tie-break.
    program_codegen : bool or "wait"
        ``"program"``: the SQP option ``codegen`` (compile the program's QP data).
    """

    margin: float = 0.3
    speed: float = 2.0
    brake: float = 0.8
    gamma: float = 0.25
    tie_break: float = 0.6
    reassign: float = 20.0
    relax_weight: float = 1e4
    share: str = "half"
    make_way: str = "path"
    point_gamma: float = 0.5
    patience: float = 2.0
    nominal: str = "filter"
    program_slots: int = 6
    program_horizon: int = 5
    program_iterations: int = 1
    program_tangent: float = 0.5
    program_codegen: bool | str = True

    def __post_init__(self) -> None:
        for name in ("margin", "tie_break", "reassign", "patience"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise TeamError(f"{name} = {v!r} must be a number >= 0")
        for name in ("speed", "gamma", "relax_weight"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise TeamError(f"{name} = {v!r} must be a positive number")
        v = self.point_gamma
        if isinstance(v, bool) or not (isinstance(v, int | float) and 0 < v <= 1):
            raise TeamError(f"point_gamma = {v!r} must be a number in (0, 1]")
        if self.share not in ("half", "load"):
            raise TeamError(f"share = {self.share!r} is not 'half' or 'load'")
        if self.make_way not in ("target", "path"):
            raise TeamError(f"make_way = {self.make_way!r} is not 'target' or 'path'")
        if not (isinstance(self.brake, int | float) and 0 < self.brake <= 1):
            raise TeamError(f"brake = {self.brake!r} must be a number in (0, 1]")
        if self.nominal not in NOMINALS:
            raise TeamError(f"nominal = {self.nominal!r} is not 'filter' or 'program'")
        for name in ("program_slots", "program_horizon", "program_iterations"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise TeamError(f"{name} = {v!r} must be a positive integer")
        v = self.program_tangent
        if isinstance(v, bool) or not (isinstance(v, int | float) and math.isfinite(v)
                                       and v >= 0):
            raise TeamError(f"program_tangent = {v!r} must be a number >= 0")
        if not (isinstance(self.program_codegen, bool) or self.program_codegen == "wait"):
            raise TeamError(f"program_codegen = {self.program_codegen!r} is not true, false or"
                            " 'wait'")


@dataclass
class _GoalState:
    goal: Goal
    since: float | None = None   # first sample of the current stay inside
    done: bool = False
    missed: bool = False


@dataclass
class _RecState:
    rec: Recurrence
    last: float | None = None    # last visit time (>= rec.a)


@dataclass
class StepStats:
    """Counters of one team step."""

    qp_solves: int = 0
    relaxed: int = 0
    failures: int = 0
    neighbour_pairs: int = 0
    time_s: float = 0.0
    failed_agents: tuple = ()
    program_solves: int = 0
    corrected: int = 0


@dataclass
class _AgentState:
    plan: AgentPlan
    goals: list[_GoalState]
    recs: list[_RecState]
    cover: _GoalState | None = None
    cover_k: int | None = None
    park: np.ndarray | None = None
    events: list = field(default_factory=list)


#: The models the team controller drives (one model per team).
MODELS = ("double_integrator", "unicycle")


def _model(team: Team) -> tuple[str, np.ndarray, np.ndarray]:
    """The team's model and its state indices: positions, then velocities (double
    integrator) or the heading (unicycle)."""
    a0 = team.agents[0].system
    for a in team.agents:
        s = a.system
        if s.name not in MODELS or s.state_names != a0.state_names or s.name != a0.name:
            raise TeamError(f"agent {a.name!r}: the team controller drives teams of one"
                            f" model, a double integrator or a unicycle (system {s.name!r}"
                            f" with states {list(s.state_names)}, the first agent's"
                            f" {a0.name!r})")
    pos = np.array([a0.state_index(n) for n in a0.position_names])
    if a0.name == "unicycle":
        return "unicycle", pos, np.array([a0.state_index("theta")])
    return "double_integrator", pos, np.array([a0.state_index("v" + n)
                                               for n in a0.position_names])


class TeamController:
    """Decentralised controller of a team of double integrators (module docstring).

    Parameters
    ----------
    team : Team
    plan : TeamPlan
        From :func:`~stlcontrol.team.tasks.plan_tasks`.
    dt : float
        The control (and sampling) period.
    config : TeamConfig, optional
    """

    name = "team-decentralised"

    def __init__(self, team: Team, plan: TeamPlan, dt: float, config: TeamConfig | None = None):
        import daqp

        self._daqp = daqp
        self.team, self.plan, self.dt = team, plan, float(dt)
        self.config = config or TeamConfig()
        self.kind, self.pos_idx, self.vel_idx = _model(team)
        sys0 = team.agents[0].system
        self.u_min = np.array(sys0.u_min, dtype=float)
        self.u_max = np.array(sys0.u_max, dtype=float)
        d = team.separation
        goals = [g for p in plan.agents for g in p.goals] + \
            [g for c in plan.cover for g in c.values()]
        size = min([region_size(g.region) for g in goals], default=1.0)
        self.length = d if d > 0 else size
        self.d_safe = d * (1 + self.config.margin)
        self.d_point = self.d_safe  # what the steered points keep (unicycles: d_q)
        if self.kind == "unicycle":
            self._init_unicycle(sys0, size)
        else:
            a = float(min(np.min(self.u_max), np.min(-self.u_min)))
            if not math.isfinite(a):
                raise TeamError(f"agent {team.agents[0].name!r}: the team controller needs a"
                                " finite input bound u_max (its braking barrier counts on"
                                " it)")
            self.a = a
            self.alpha = self.config.brake * a
            self.v_max = self.config.speed * math.sqrt(a * self.length)
        self.T = 2 * self.dt
        self.gamma = self.config.gamma / self.dt
        self._obstacles = any(p.obstacles for p in plan.agents)
        self.program: TeamProgram | None = None
        if self.config.nominal == "program":
            self._init_program(sys0, size)
            self.name = "team-decentralised-program"  # results.json's controller
        names = team.names
        dim = len(self.pos_idx)
        self._cover_c = np.array([[c[n].center for n in names] for c in plan.cover]
                                 ).reshape(len(plan.cover), len(names), dim)
        self._cover_a = np.array([[c[n].a for n in names] for c in plan.cover]
                                 ).reshape(len(plan.cover), len(names))
        self._cover_b = np.array([[c[n].b for n in names] for c in plan.cover]
                                 ).reshape(len(plan.cover), len(names))
        self.reset()

    def _init_unicycle(self, sys0, size: float) -> None:
        """Unicycles: the barrier and the nominal act on the point ``q = p + l (cos, sin)``
        ahead of the axle, whose velocity ``w = M(theta) (v, omega)`` is the input through
        an invertible matrix (l > 0): a single integrator, so ``w = 0`` stops it at once and
        every row ``-n' w <= c gamma h`` holds at w = 0 while ``h >= 0`` (the filter is
        feasible whenever no pair is already inside ``d_q``)."""
        v_hi, w_hi = float(self.u_max[0]), float(self.u_max[1])
        if not (math.isfinite(v_hi) and math.isfinite(w_hi)):
            raise TeamError(f"agent {self.team.agents[0].name!r}: the team controller needs"
                            " finite unicycle bounds v_max and omega_max")
        if self.u_min[0] > 0:
            raise TeamError(f"agent {self.team.agents[0].name!r}: v_min = {self.u_min[0]:g}"
                            " > 0: a unicycle that cannot stop cannot keep a barrier")
        self.ell = 0.25 * min(self.length, size)
        self.a = v_hi
        self.alpha = self.config.brake * v_hi
        self.v_max = self.config.brake * v_hi          # cruise speed of the point q
        self.d_q = self.d_safe + 2 * self.ell           # |q_i - q_j| >= d_q => |p_i - p_j| >= D_s
        self.d_point = self.d_q
        self.gamma_point = self.config.point_gamma / self.dt  # the rows' gain (point_gamma)
        v_abs = max(v_hi, -float(self.u_min[0]))
        self._w_max = math.hypot(v_abs, self.ell * w_hi)  # fastest a look-ahead point moves

    def _init_program(self, sys0, size: float) -> None:
        """``nominal = "program"``: one :class:`~.program.TeamProgram` for the whole team,
        its target task as large as the smallest region any agent is sent to."""
        if self.kind != "double_integrator" or len(self.pos_idx) != 2:
            raise TeamError(f"nominal = 'program' drives planar double integrators only"
                            f" (agent {self.team.agents[0].name!r} is a {self.kind!r} with"
                            f" {len(self.pos_idx)} position states)")
        c = self.config
        # the target task's radius: the smallest region the agents are sent to (goals,
        # cover points, branch options, recurrences)
        regions = [g.region for p in self.plan.agents for g in p.goals] + \
            [g.region for c_ in self.plan.cover for g in c_.values()] + \
            [g.region for p in self.plan.agents for b in p.branches for g in b.options] + \
            [r.region for p in self.plan.agents for r in p.recurrences]
        radius = min([region_size(r) for r in regions], default=size)
        self.program = TeamProgram(sys0, self.dt, self.length, radius, self.gamma,
                                   c.program_slots, c.program_horizon, c.program_codegen,
                                   c.program_iterations)

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget every task's progress (a new run)."""
        self.states = []
        for p in self.plan.agents:
            goals = [_GoalState(g) for g in p.goals]
            self.states.append(_AgentState(p, goals, [_RecState(r) for r in p.recurrences]))
        self._branches_decided = False
        self.cover_done = [False] * len(self.plan.cover)
        self.cover_owner: list[int | None] = [None] * len(self.plan.cover)
        self._next_assign = 0.0
        self.events: list[dict] = []
        self.stats: list[StepStats] = []
        N = len(self.plan.agents)
        self._blocked = np.zeros(N, dtype=int)         # steps in a row the filter stopped it
        self._backoff_until = np.full(N, -np.inf)
        self._backoff_tgt = np.zeros((N, 2))
        program = getattr(self, "program", None)
        if program is not None:
            program.reset()

    def _decide_branches(self, P: np.ndarray) -> None:
        for i, st in enumerate(self.states):
            for br in st.plan.branches:
                def eta(g: Goal, i=i) -> float:
                    return max(g.a, float(np.linalg.norm(g.center - P[i])) / self.v_max)
                feasible = [g for g in br.options if eta(g) <= g.b]
                pick = min(feasible or list(br.options), key=eta)
                st.goals.append(_GoalState(pick))
                self.events.append({"t": 0.0, "agent": self.team.agents[i].name,
                                    "event": "branch", "chose": pick.region.name})
        self._branches_decided = True

    def _assign(self, t: float, P: np.ndarray) -> None:
        """(Re)assign open cover points to agents by least estimated arrival time."""
        open_k = [k for k, done in enumerate(self.cover_done) if not done]
        if not open_k:
            return
        names = self.team.names
        free = [i for i, st in enumerate(self.states)
                if st.cover is None or (st.cover_k is not None and st.cover_k in open_k)]
        if not free:
            return
        fi, ok = np.array(free), np.array(open_k)
        C = self._cover_c[ok][:, fi]                                   # (points, agents, dim)
        eta = t + np.linalg.norm(C - P[fi][None], axis=2) / self.v_max + 2 * self.T
        b, a = self._cover_b[ok][:, fi], self._cover_a[ok][:, fi]
        busy = np.array([sum(1 for g in self.states[i].goals if not (g.done or g.missed))
                         for i in free])
        cost = (eta + 10 * np.maximum(0.0, eta - b) + busy[None] * (b - a + self.T)).T
        mine = np.array([self.states[i].cover_k for i in free], dtype=object)
        for r, k in enumerate(mine):  # hysteresis: keep a point unless another is much better
            if k is not None and k in open_k:
                cost[r, open_k.index(k)] *= 0.8
        rows, cols = linear_sum_assignment(cost)
        for i in free:
            st = self.states[i]
            st.cover, st.cover_k = None, None
        for r, c in zip(rows, cols, strict=True):
            i, k = free[r], open_k[c]
            st = self.states[i]
            prev = self.cover_owner[k]
            st.cover, st.cover_k = _GoalState(self.plan.cover[k][names[i]]), k
            if prev != i:
                self.events.append({"t": t, "agent": names[i], "event": "assigned",
                                    "point": k + 1})
            self.cover_owner[k] = i

    def _orphaned(self) -> bool:
        for k, done in enumerate(self.cover_done):
            if done:
                continue
            owner = self.cover_owner[k]
            if owner is None or self.states[owner].cover_k != k:
                return True
        return False

    # ------------------------------------------------------------------ targets
    def _advance(self, gs: _GoalState, t: float, p: np.ndarray) -> None:
        g = gs.goal
        if gs.done or gs.missed:
            return
        if t > g.b + 1e-9 and gs.since is None:
            gs.missed = True
            return
        if t >= g.a - 1e-9 and inside(g.region, p, VISIT_MARGIN):
            if gs.since is None:
                gs.since = t
            if t - gs.since >= g.hold - 1e-9 and t >= g.until - 1e-9:
                gs.done = True
        elif not inside(g.region, p, 0.0):
            gs.since = None

    def _targets(self, t: float, P: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per agent: the target point, the deadline of the task pursued (inf: none), and
        whether the agent is parked (nothing to do)."""
        N = len(self.states)
        tgt = P.copy()
        deadline = np.full(N, np.inf)
        parked = np.zeros(N, dtype=bool)
        for i, st in enumerate(self.states):
            p = P[i]
            best, best_dl = None, np.inf
            pending = [*st.goals, *([st.cover] if st.cover is not None else [])]
            for gs in pending:
                self._advance(gs, t, p)
                if gs.done or gs.missed:
                    continue
                dl = gs.goal.b
                if gs.since is not None:  # holding: keep it until done
                    dl = -np.inf
                if dl < best_dl:
                    best, best_dl = region_center(gs.goal.region), dl
            if st.cover is not None and st.cover.done:
                k = st.cover_k
                if k is not None:
                    self.cover_done[k] = True
                    self.events.append({"t": t, "agent": self.team.names[i],
                                        "event": "covered", "point": k + 1})
                st.cover, st.cover_k = None, None
            for rs in st.recs:
                r = rs.rec
                if t >= r.a - 1e-9 and inside(r.region, p, VISIT_MARGIN):
                    rs.last = t
                if rs.last is not None and rs.last >= r.b - 1e-9:
                    continue
                due = (rs.last if rs.last is not None else r.a) + r.c
                if rs.last is not None and rs.last >= t - 1e-9:
                    due = t + r.c  # just visited: its next visit is a full period away
                if due < best_dl:
                    best, best_dl = region_center(r.region), due
            if best is None:
                if st.park is None:
                    st.park = p.copy()
                tgt[i] = st.park
                parked[i] = True
            else:
                st.park = None
                tgt[i] = best
                deadline[i] = best_dl
        return tgt, deadline, parked

    # ------------------------------------------------------------------ the step
    def __call__(self, t: float, X: np.ndarray) -> np.ndarray:
        """The team's input (N, m) at time ``t`` for states ``X`` (N, n)."""
        t0 = time.perf_counter()
        if self.kind == "unicycle":
            return self._step_unicycle(t, X, t0)
        P = X[:, self.pos_idx]
        V = X[:, self.vel_idx]
        if not self._branches_decided:
            self._decide_branches(P)
        if self.plan.cover and t >= self._next_assign - 1e-9:
            self._assign(t, P)
            period = self.config.reassign * self.dt
            self._next_assign = t + period if period > 0 else np.inf
        tgt, deadline, parked = self._targets(t, P)
        if self._orphaned():  # a point whose owner dropped it: reassign at the next step
            self._next_assign = min(self._next_assign, t + self.dt)
        # neighbours: every pair within the range R in which a row can bind this step
        vr = 2 * float(np.max(np.linalg.norm(V, axis=1), initial=0.0))
        R = self.d_safe + vr * vr / (2 * 2 * self.alpha) + 2 * vr * self.dt + self.d_safe
        R_tb = 3 * self.d_safe + self.v_max ** 2 / (2 * self.alpha)
        R = max(R, R_tb)
        pairs, tgt, parked = self._neighbours(P, R, tgt, parked)
        E = tgt - P
        dist = np.linalg.norm(E, axis=1)
        if self.program is not None:
            U, stats = self._program_step(t, X, P, V, E, dist, tgt, deadline, parked, pairs,
                                          R_tb)
            stats.time_s = time.perf_counter() - t0
            self.stats.append(stats)
            return U
        need = self._needed_speed(dist, deadline, t)
        vcap = np.maximum(self.v_max, np.minimum(need, 3 * self.v_max))
        speed = np.minimum(np.minimum(vcap, np.sqrt(self.a * dist)), dist / (2 * self.T))
        direction = np.divide(E, dist[:, None], out=np.zeros_like(E), where=dist[:, None] > 0)
        Vdes = speed[:, None] * direction
        # An agent with nothing left to do only damps its speed (no pull back to where it
        # stopped): pushed by a neighbour's barrier share, it yields the spot.
        Vdes[parked] = 0.0
        if len(pairs):
            Vdes = self._yield(P, Vdes, pairs)
        if self.config.tie_break > 0 and P.shape[1] == 2 and (len(pairs) or self._obstacles):
            Vdes = self._tie_break(P, Vdes, direction, dist, pairs, R_tb, parked)
        U_nom = np.clip((Vdes - V) / self.T, self.u_min, self.u_max)
        U, stats = self._filter(P, V, U_nom, pairs)
        stats.time_s = time.perf_counter() - t0
        self.stats.append(stats)
        return U

    def _program_step(self, t, X, P, V, E, dist, tgt, deadline, parked, pairs, R_tb
                      ) -> tuple[np.ndarray, StepStats]:
        """``nominal = "program"``: every agent's input from its step program
        (:class:`~.program.TeamProgram`), its neighbours and obstacles in its slots; the
        tie-break as the program's tangential term. The filter's rows are then checked on
        the result: an agent whose input breaks one (a neighbour beyond its slots, or a
        relaxed row) is projected by the filter (``corrected``)."""
        assert self.program is not None
        direction = np.divide(E, dist[:, None], out=np.zeros_like(E), where=dist[:, None] > 0)
        tangent = np.zeros_like(direction)
        if self.config.tie_break > 0 and (len(pairs) or self._obstacles):
            turned = self._tie_break(P, direction, direction, dist, pairs, R_tb, parked)
            moved = np.any(turned != direction, axis=1)
            tangent[moved] = turned[moved]
        shares = np.zeros(0)
        if len(pairs):
            i, j = pairs[:, 0], pairs[:, 1]
            _G, g = self._barrier(P[i] - P[j], V[i] - V[j], 2 * self.alpha, self.d_safe)
            shares = self._shares(i, j, g, len(P))
        obstacles = [(k, ob.center, ob.radius * (1 + 0.5 * self.config.margin))
                     for k, st in enumerate(self.states) for ob in st.plan.obstacles]
        need = self._needed_speed(dist, deadline, t)
        vcap = np.maximum(self.v_max, np.minimum(need, 3 * self.v_max))
        ahead = self.program.carrot * vcap
        far = dist > ahead
        pulled = tgt.copy()
        pulled[far] = P[far] + direction[far] * ahead[far, None]
        table = self.program.slot_table(P, V, pulled, pairs, shares, self.d_safe,
                                        2 * self.alpha, obstacles, self.alpha)
        out = self.program.solve(X, pulled, ~parked, table, tangent,
                                 self.config.program_tangent)
        U = np.clip(out.U, self.u_min, self.u_max)
        for k in out.failed:  # a failed SQP step: the agent brakes at the bound
            nv = np.linalg.norm(V[k])
            U[k] = np.clip(-self.a * V[k] / nv if nv > 0 else 0.0, self.u_min, self.u_max)
        ag, G, g = self._rows(P, V, pairs)
        U, stats = self._solve_rows(ag, G, g, U, V, len(pairs), tol=PROGRAM_ROW_TOL)
        stats.program_solves = out.solves + len(out.retried)
        stats.corrected = stats.qp_solves
        stats.relaxed += len(out.slacked)
        stats.failures += len(out.failed)
        stats.failed_agents = tuple(sorted({*stats.failed_agents, *out.failed}))
        return U, stats

    def _plan_step(self, t: float, P: np.ndarray):
        """What both models share before the nominal: branches, cover assignment, targets."""
        if not self._branches_decided:
            self._decide_branches(P)
        if self.plan.cover and t >= self._next_assign - 1e-9:
            self._assign(t, P)
            period = self.config.reassign * self.dt
            self._next_assign = t + period if period > 0 else np.inf
        tgt, deadline, parked = self._targets(t, P)
        if self._orphaned():
            self._next_assign = min(self._next_assign, t + self.dt)
        return tgt, deadline, parked

    def _step_unicycle(self, t: float, X: np.ndarray, t0: float) -> np.ndarray:
        """One team step of unicycles (docs/teams.md, "Unicycles").

        The look-ahead point ``q = p + l (cos, sin)`` moves with ``w = M(theta) u``, M
        invertible: the nominal, the tie-break and the barrier rows are those of a single
        integrator in w, and the filter is solved in w too (``min |w - w_nom|^2`` with the
        input box as rows ``u_min <= M^-1 w <= u_max``). Why in w rather than in (v, omega):
        the rows' omega coefficients are ``l`` times smaller, so a projection in (v, omega)
        stops a unicycle that faces its neighbour (v = 0) instead of turning it (the w
        projection keeps the tangential part, which is a turn).
        """
        P = X[:, self.pos_idx]
        th = X[:, self.vel_idx[0]]
        c, sn = np.cos(th), np.sin(th)
        Q = P + self.ell * np.column_stack([c, sn])
        tgt, deadline, parked = self._plan_step(t, P)
        backing = t < self._backoff_until
        if backing.any():
            tgt[backing] = self._backoff_tgt[backing]
            parked = parked & ~backing
        R_tb = 3 * self.d_q + 4 * self.v_max * self.T
        # a row binds this step only within d_q + the most both points move in 2 dt
        R = max(self.d_q + 4 * self._w_max * self.dt, R_tb)
        pairs, tgt, parked = self._neighbours(Q, R, tgt, parked)
        E = tgt - Q
        dist = np.linalg.norm(E, axis=1)
        need = self._needed_speed(dist, deadline, t)
        vcap = np.minimum(np.maximum(self.v_max, need), self.a)
        speed = np.minimum(vcap, dist / (2 * self.T))
        direction = np.divide(E, dist[:, None], out=np.zeros_like(E), where=dist[:, None] > 0)
        W = speed[:, None] * direction
        W[parked] = 0.0
        if self.config.tie_break > 0 and (len(pairs) or self._obstacles):
            W = self._tie_break(Q, W, direction, dist, pairs, R_tb, parked)
        # M^-1 (rows: v = c wx + s wy, omega = (-s wx + c wy) / l), per agent (N, 2, 2)
        Minv = np.stack([np.column_stack([c, sn]),
                         np.column_stack([-sn, c]) / self.ell], axis=1)
        U_nom = np.clip(np.einsum("kij,kj->ki", Minv, W), self.u_min, self.u_max)
        W_nom = np.column_stack([c * U_nom[:, 0] - self.ell * sn * U_nom[:, 1],
                                 sn * U_nom[:, 0] + self.ell * c * U_nom[:, 1]])
        ag, G, g = self._rows_unicycle(Q, pairs)
        W_f, stats = self._solve_rows(ag, G, g, W_nom, None, len(pairs), box=Minv)
        if self.config.patience > 0 and len(pairs):
            self._back_off(t, Q, W_nom, W_f, deadline, parked | backing, pairs)
        U = np.clip(np.einsum("kij,kj->ki", Minv, W_f), self.u_min, self.u_max)
        stats.time_s = time.perf_counter() - t0
        self.stats.append(stats)
        return U

    def _back_off(self, t, Q, W_nom, W_f, deadline, idle, pairs) -> None:
        """Gridlock: an active agent that the filter has stopped for ``patience`` seconds
        and that is in contact with an agent of higher priority (earlier deadline; ties: the
        lower index) backs off, for ``patience`` seconds, to ``d_q`` straight away from its
        contacts. Why: three or more agents pressing on each other in a cycle are each held
        by two rows at once, and no right-hand turn frees any of them; the agent that gives
        way opens the cycle, and the order makes exactly one of two give way."""
        speed_nom = np.linalg.norm(W_nom, axis=1)
        stopped = (~idle) & (speed_nom > 0.25 * self.v_max) & \
            (np.linalg.norm(W_f, axis=1) < 0.2 * speed_nom)
        self._blocked = np.where(stopped, self._blocked + 1, 0)
        due = np.flatnonzero(self._blocked * self.dt >= self.config.patience - 1e-9)
        if not len(due):
            return
        i, j = pairs[:, 0], pairs[:, 1]
        gap = np.linalg.norm(Q[i] - Q[j], axis=1) - self.d_q
        contact = gap < 0.25 * self.d_q
        i, j = i[contact], j[contact]
        for k in due:
            others = np.concatenate([j[i == k], i[j == k]])
            if not len(others):
                continue
            dl = deadline[others]
            higher = (dl < deadline[k]) | ((dl == deadline[k]) & (others < k))
            if not higher.any():
                continue
            away = Q[k] - Q[others].mean(axis=0)
            nrm = float(np.linalg.norm(away))
            away = away / nrm if nrm > 0 else -W_nom[k] / max(speed_nom[k], 1e-300)
            self._backoff_tgt[k] = Q[k] + self.d_q * away
            self._backoff_until[k] = t + self.config.patience
            self._blocked[k] = 0
            self.events.append({"t": t, "agent": self.team.names[k], "event": "back off"})

    def _rows_unicycle(self, Q, pairs):
        """Rows ``G w_i <= g`` on the look-ahead points' velocities: for each pair
        ``h = |dq| - d_q`` and ``n' (w_i - w_j) >= -(point_gamma / dt) h``, shared as the double
        integrator's rows are; an obstacle's row is the agent's alone."""
        rows_a, rows_G, rows_g = [], [], []
        if len(pairs):
            i, j = pairs[:, 0], pairs[:, 1]
            D = Q[i] - Q[j]
            s = np.linalg.norm(D, axis=1)
            n = D / np.maximum(s, 1e-300)[:, None]
            g = self.gamma_point * (s - self.d_q)
            ci = self._shares(i, j, g, len(Q))
            rows_a += [i, j]
            rows_G += [-n, n]
            rows_g += [ci * g, (1.0 - ci) * g]
        for k, st in enumerate(self.states):
            for ob in st.plan.obstacles:
                D = Q[k:k + 1] - np.asarray(ob.center, dtype=float)
                s = np.linalg.norm(D, axis=1)
                n = D / np.maximum(s, 1e-300)[:, None]
                h = s - (ob.radius * (1 + 0.5 * self.config.margin) + self.ell)
                rows_a.append(np.array([k]))
                rows_G.append(-n)
                rows_g.append(self.gamma_point * h)
        if not rows_a:
            return np.zeros(0, dtype=int), np.zeros((0, 2)), np.zeros(0)
        return np.concatenate(rows_a), np.vstack(rows_G), np.concatenate(rows_g)

    def _neighbours(self, P, R, tgt, parked):
        """The pairs of points ``P`` within ``R`` of each other (cKDTree), and the targets
        and parked flags after parked agents made way for their neighbours."""
        pairs = (cKDTree(P).query_pairs(R, output_type="ndarray")
                 if self.d_safe > 0 and len(P) > 1 else np.zeros((0, 2), dtype=int))
        if len(pairs) and parked.any():
            tgt, parked = self._make_way(P, tgt, parked, pairs)
        return pairs, tgt, parked

    def _needed_speed(self, dist, deadline, t: float) -> np.ndarray:
        """1.5 times the mean speed that covers ``dist`` by the deadline (0 without one, or
        when it is within two control periods)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(np.isfinite(deadline) & (deadline > t + self.T),
                            1.5 * dist / np.maximum(deadline - t, self.T), 0.0)

    def _make_way(self, P, tgt, parked, pairs):
        """A parked agent within ``2 D_s`` of an active neighbour's target moves to
        ``2 D_s`` from it, straight away from it (else the neighbour's barrier stops it
        at ``D_s`` short of its goal for ever). With ``make_way = "path"`` the same holds
        for the nearest point of the segment ahead of the neighbour to its target (a
        parked agent beside the way steps aside): two parked agents less than ``2 D_s``
        either side of the way otherwise pinch the neighbour between their rows."""
        tgt = tgt.copy()
        parked = parked.copy()
        reach = 2 * self.d_point
        path = self.config.make_way == "path"
        for a, b in ((pairs[:, 0], pairs[:, 1]), (pairs[:, 1], pairs[:, 0])):
            sel = parked[a] & ~parked[b]
            if not sel.any():
                continue
            a, b = a[sel], b[sel]
            C = tgt[b]
            if path:  # nearest point of the segment P[b] -> tgt[b], if ahead of P[b]
                seg = tgt[b] - P[b]
                L2 = np.einsum("ij,ij->i", seg, seg)
                lam = np.einsum("ij,ij->i", P[a] - P[b], seg) / np.maximum(L2, 1e-300)
                ahead = lam > 0
                C = np.where(ahead[:, None], P[b] + np.minimum(lam, 1.0)[:, None] * seg, C)
            D = P[a] - C
            s = np.linalg.norm(D, axis=1)
            near = s < reach
            for i, c, dvec, dist in zip(a[near], C[near], D[near], s[near], strict=True):
                u = dvec / dist if dist > 0 else np.eye(P.shape[1])[0]
                tgt[i] = c + reach * u
                parked[i] = False
        return tgt, parked

    def _yield(self, P, Vdes, pairs):
        """Cap each agent's commanded speed towards a neighbour ahead at the speed from which
        it can stop, with half its braking, before ``D_s`` (the nominal slows down behind
        others instead of leaving it all to the filter)."""
        i, j = pairs[:, 0], pairs[:, 1]
        D = P[j] - P[i]
        s = np.linalg.norm(D, axis=1)
        n = D / np.maximum(s, 1e-300)[:, None]
        cap = np.sqrt(np.maximum(s - self.d_safe, 0.0) * self.alpha)
        out = Vdes.copy()
        for a, sgn in ((i, 1.0), (j, -1.0)):
            along = sgn * np.einsum("ij,ij->i", out[a], n)  # speed towards the other
            over = along - cap
            k = np.flatnonzero(over > 0)
            if len(k):
                # remove the excess along the normal (np.subtract.at: an agent may have several)
                np.subtract.at(out, a[k], (sgn * over[k])[:, None] * n[k])
        return out

    def _tie_break(self, P, Vdes, direction, dist, pairs, R_tb, parked):
        i, j = pairs[:, 0], pairs[:, 1]
        D = P[j] - P[i]
        s = np.linalg.norm(D, axis=1)
        near = s < R_tb
        cos60 = 0.5
        ahead_i = near & (np.einsum("ij,ij->i", D, direction[i]) > cos60 * s)
        ahead_j = near & (np.einsum("ij,ij->i", -D, direction[j]) > cos60 * s)
        turn = np.zeros(len(P), dtype=bool)
        turn[i[ahead_i]] = True
        turn[j[ahead_j]] = True
        # the nearest agent ahead of each agent (inf: none)
        blocker = np.full(len(P), np.inf)
        np.minimum.at(blocker, i[ahead_i], s[ahead_i])
        np.minimum.at(blocker, j[ahead_j], s[ahead_j])
        for k, st in enumerate(self.states):  # obstacles ahead turn the same way
            for ob in st.plan.obstacles:
                Dk = np.asarray(ob.center) - P[k]
                sk = float(np.linalg.norm(Dk))
                if sk - ob.radius < R_tb and Dk @ direction[k] > cos60 * sk:
                    turn[k] = True
        # near its target an agent goes straight (no circling round it), unless the agent
        # ahead is nearer than the target: two agents each heading for a point by the other
        # deadlock face to face otherwise
        turn &= ((dist > 3 * self.d_point) | (blocker < dist)) & ~parked
        if turn.any():
            c, sn = math.cos(self.config.tie_break), math.sin(self.config.tie_break)
            v = Vdes[turn]
            Vdes = Vdes.copy()
            Vdes[turn] = np.column_stack([c * v[:, 0] + sn * v[:, 1],
                                          -sn * v[:, 0] + c * v[:, 1]])
        return Vdes

    def _rows(self, P, V, pairs):
        """Barrier rows ``G u_i <= g`` of every agent: (agent, row (m,), g) arrays."""
        rows_a, rows_G, rows_g = [], [], []
        if len(pairs):
            i, j = pairs[:, 0], pairs[:, 1]
            dp, dv = P[i] - P[j], V[i] - V[j]
            G, g = self._barrier(dp, dv, 2 * self.alpha, self.d_safe)
            # -dp' u_i <= c_i b and dp' u_j <= c_j b (rows divided by |dp|), c_i + c_j = 1
            ci = self._shares(i, j, g, len(P))
            rows_a += [i, j]
            rows_G += [-G, G]
            rows_g += [ci * g, (1.0 - ci) * g]
        for k, st in enumerate(self.states):
            for ob in st.plan.obstacles:
                c = np.asarray(ob.center, dtype=float)
                dp, dv = P[k:k + 1] - c, V[k:k + 1]
                G, g = self._barrier(dp, dv, self.alpha, ob.radius * (1 + 0.5 * self.config.margin))
                rows_a.append(np.array([k]))
                rows_G.append(-G)
                rows_g.append(g)
        if not rows_a:
            m = P.shape[1]
            return np.zeros(0, dtype=int), np.zeros((0, m)), np.zeros(0)
        return np.concatenate(rows_a), np.vstack(rows_G), np.concatenate(rows_g)

    def _shares(self, i, j, g, N):
        """Agent i's share c_i of each pair's row (j's is 1 - c_i): one half each
        (``share = "half"``), or with ``share = "load"`` in inverse proportion to the number
        of rows each agent has that can bind (right-hand side below 1.5 a): an agent hemmed
        in by several neighbours leaves more of each pair to the other."""
        if self.config.share == "half":
            return np.full(len(i), 0.5)
        tight = g < 1.5 * self.a
        n = np.bincount(i[tight], minlength=N) + np.bincount(j[tight], minlength=N)
        wi, wj = 1.0 / np.maximum(n[i], 1), 1.0 / np.maximum(n[j], 1)
        return wi / (wi + wj)

    def _barrier(self, dp, dv, A, Ds):
        """Unit row dp/|dp| and right-hand side b/|dp| of ``-dp' du <= b`` (module doc)."""
        s = np.linalg.norm(dp, axis=1)
        s = np.maximum(s, 1e-12 * max(Ds, 1.0))
        q = np.einsum("ij,ij->i", dp, dv) / s
        gap = s - Ds
        # signed: inside D_s the barrier is negative (the row then pushes out); the
        # derivative's denominator sqrt(2 A |gap|) is kept away from 0
        root = np.sqrt(2 * A * np.maximum(np.abs(gap), 1e-3 * Ds))
        h = np.sign(gap) * np.sqrt(2 * A * np.abs(gap)) + q
        dv2 = np.einsum("ij,ij->i", dv, dv)
        b = self.gamma * h * s + dv2 - q * q + A * q * s / root
        return dp / s[:, None], b / s

    def _filter(self, P, V, U_nom, pairs) -> tuple[np.ndarray, StepStats]:
        ag, G, g = self._rows(P, V, pairs)
        return self._solve_rows(ag, G, g, U_nom, V, len(pairs))

    def _solve_rows(self, ag, G, g, U_nom, V, n_pairs, box=None, tol: float = 1e-9
                    ) -> tuple[np.ndarray, StepStats]:
        """Per agent with a broken row: min |x - x_nom|^2 over the box and its rows (DAQP);
        relaxed with one slack when infeasible; a failed relaxed QP brakes (V None: stops).

        x is the input, or with ``box`` (N, m, m) a variable with ``u = box[k] x``: the
        input box is then the rows ``u_min <= box[k] x <= u_max`` (unicycles: x = w, the
        look-ahead point's velocity). A row counts as broken beyond ``tol`` times the input
        bound."""
        stats = StepStats(neighbour_pairs=n_pairs)
        U = U_nom.copy()
        if not len(ag):
            return U, stats
        viol = np.einsum("ij,ij->i", G, U_nom[ag]) - g
        bad = np.unique(ag[viol > tol * self.a])
        if not len(bad):
            return U, stats
        order = np.argsort(ag, kind="stable")
        ag_s, G_s, g_s = ag[order], G[order], g[order]
        starts = np.searchsorted(ag_s, bad, side="left")
        ends = np.searchsorted(ag_s, bad, side="right")
        m = U.shape[1]
        H = np.eye(m)
        failed = []
        for k, lo, hi in zip(bad, starts, ends, strict=True):
            nr = hi - lo
            # DAQP reads the first len(bu) - len(A) bounds as simple bounds on x
            A = G_s[lo:hi] if box is None else np.vstack([box[k], G_s[lo:hi]])
            bu = np.concatenate([self.u_max, g_s[lo:hi]])
            bl = np.concatenate([self.u_min, np.full(nr, -1e30)])
            x, _f, flag, _info = self._daqp.solve(H, -U_nom[k], A, bu, bl)
            stats.qp_solves += 1
            if flag >= 1:
                U[k] = x
                continue
            # relaxed: one slack on every barrier row, weighted; the box stays hard
            w = self.config.relax_weight
            Hr = np.diag([*([1.0] * m), w])
            if box is None:
                Ar = np.hstack([G_s[lo:hi], -np.ones((nr, 1))])
                bur = np.concatenate([self.u_max, [1e30], g_s[lo:hi]])
                blr = np.concatenate([self.u_min, [0.0], np.full(nr, -1e30)])
            else:
                Ar = np.block([[box[k], np.zeros((m, 1))],
                               [np.zeros((1, m)), np.ones((1, 1))],
                               [G_s[lo:hi], -np.ones((nr, 1))]])
                bur = np.concatenate([self.u_max, [1e30], g_s[lo:hi]])
                blr = np.concatenate([self.u_min, [0.0], np.full(nr, -1e30)])
            x, _f, flag, _info = self._daqp.solve(Hr, np.concatenate([-U_nom[k], [0.0]]),
                                                  Ar, bur, blr)
            stats.relaxed += 1
            if flag >= 1:
                U[k] = x[:m]
            else:
                stats.failures += 1
                failed.append(int(k))
                if V is None:  # a single integrator (the look-ahead point) stops at once
                    U[k] = 0.0
                    continue
                vk = V[k]
                nv = np.linalg.norm(vk)
                U[k] = np.clip(-self.a * vk / nv if nv > 0 else 0.0, self.u_min, self.u_max)
        stats.failed_agents = tuple(failed)
        return U, stats


class CentralisedController(TeamController):
    """The centralised baseline: the same targets, nominal inputs, tie-break, barriers and
    neighbour range, but one QP over the stacked inputs of the whole team,

        min sum_i |u_i - u_nom_i|^2  s.t.  -dp_ij' (u_i - u_j) <= b_ij  (each pair, unsplit),
        -dp_io' u_i <= b_io (obstacles),  u_min <= u_i <= u_max,

    so that the responsibility of each pair is shared as the program finds best rather than
    half and half. Dense (DAQP): meant for small teams (N <= 32).
    """

    name = "team-centralised"

    def __init__(self, team: Team, plan: TeamPlan, dt: float, config: TeamConfig | None = None):
        super().__init__(team, plan, dt, config)
        if self.kind != "double_integrator":
            raise TeamError(f"agent {team.agents[0].name!r}: the centralised baseline drives"
                            f" double integrators only (system {self.kind!r})")

    def _filter(self, P, V, U_nom, pairs) -> tuple[np.ndarray, StepStats]:
        stats = StepStats(neighbour_pairs=len(pairs))
        N, m = U_nom.shape
        rows, rhs = [], []
        if len(pairs):
            i, j = pairs[:, 0], pairs[:, 1]
            G, g = self._barrier(P[i] - P[j], V[i] - V[j], 2 * self.alpha, self.d_safe)
            A = np.zeros((len(pairs), N * m))
            for c in range(m):
                A[np.arange(len(pairs)), i * m + c] = -G[:, c]
                A[np.arange(len(pairs)), j * m + c] = G[:, c]
            rows.append(A)
            rhs.append(g)
        for k, st in enumerate(self.states):
            for ob in st.plan.obstacles:
                oc = np.asarray(ob.center, dtype=float)
                G, g = self._barrier(P[k:k + 1] - oc, V[k:k + 1], self.alpha,
                                     ob.radius * (1 + 0.5 * self.config.margin))
                A = np.zeros((1, N * m))
                A[0, k * m:(k + 1) * m] = -G[0]
                rows.append(A)
                rhs.append(g)
        if not rows:
            return U_nom.copy(), stats
        A = np.vstack(rows)
        g = np.concatenate(rhs)
        u0 = U_nom.reshape(-1)
        if np.all(A @ u0 <= g + 1e-9 * self.a):
            return U_nom.copy(), stats
        lo, hi = np.tile(self.u_min, N), np.tile(self.u_max, N)
        x, _f, flag, _info = self._daqp.solve(np.eye(N * m), -u0, A,
                                              np.concatenate([hi, g]),
                                              np.concatenate([lo, np.full(len(g), -1e30)]))
        stats.qp_solves += 1
        if flag >= 1:
            return x.reshape(N, m), stats
        w = self.config.relax_weight
        Hr = np.diag([*([1.0] * (N * m)), w])
        Ar = np.hstack([A, -np.ones((len(g), 1))])
        x, _f, flag, _info = self._daqp.solve(
            Hr, np.concatenate([-u0, [0.0]]), Ar, np.concatenate([hi, [1e30], g]),
            np.concatenate([lo, [0.0], np.full(len(g), -1e30)]))
        stats.relaxed += 1
        if flag >= 1:
            return x[:N * m].reshape(N, m), stats
        stats.failures += 1
        stats.failed_agents = tuple(range(N))
        nv = np.linalg.norm(V, axis=1, keepdims=True)
        U = np.clip(-self.a * np.divide(V, nv, out=np.zeros_like(V), where=nv > 0),
                    self.u_min, self.u_max)
        return U, stats
