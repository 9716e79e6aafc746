"""Per-agent step programs of the method for a team of double integrators, on the SQP path
(``[controller] nominal = "program"``; docs/teams.md, "Per-agent step programs").

Each agent's input is the first input of the method's per-step program
(:class:`~stlcontrol.control.problem.StepProblem`, solved by
:class:`~stlcontrol.control.sqp.SQPBackend`): the potential of the Eventually task "reach
the target", the input and motion costs of :func:`~stlcontrol.control.defaults.default_config`,
and, as extra parameterised rows (:class:`~stlcontrol.control.problem.ExtraRows`), one
braking-aware collision row per neighbour slot and stage: agent i's share of the pair's row
of the safety filter (:mod:`~stlcontrol.team.controller`),

    c_ij b_ij / s + dp' u_i / s >= 0,   dp = p_i - p_j(t_k),  s = |dp|,

with the neighbour's position predicted at constant velocity, ``p_j(t_k) = p_j + v_j t_k``.
At stage 0 the row is the filter's row exactly (except within ``1e-3 D`` of the boundary,
where ``h`` is linear in ``s - D`` so that its gradient stays finite); at later stages it
reads the predicted state.

**One program for every agent.** The program is written in the agent's frame centred on its
current target: the state is ``x - (c, 0)`` (a double integrator's dynamics do not read the
position), so the target task is always ``F norm(p) <= r`` at the origin, and the
neighbours' and obstacles' positions enter as parameters. ``r`` is the smallest goal size of
the team (a larger goal is pulled into its centre's disc of that size, which is inside it).
The pulled point is the target, or a point on the straight line to it at most
``CARROT_TAU tau v_cap`` ahead (``v_cap`` the team's cruise speed, raised for a deadline as
the filter's nominal does): the potential's pull grows with the distance, and from 20 m a
double integrator flies at three times the filter's cruise speed into the crowd, which the
pair rows cannot keep apart. An agent with nothing to do has its pull off
(``objective_mask = 0``): the motion cost brakes it. The tie-break is the program's
tangential term along the direction the filter's nominal would turn to. So one compiled
program (one CasADi function, one compiled library when codegen works) serves the whole
team; each agent keeps only its own warm start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..control.problem import WarmStart

#: Parameters of one slot: neighbour position (2), velocity (2), share, D, braking, on.
SLOT_PARAMS = 8
#: Lookahead of the program in units of the time scale tau (the upper end of the
#: single-agent default rule, control/defaults.py ``LOOKAHEAD_TAU``).
LOOKAHEAD_TAU = 4.0
#: The pulled point is at most ``CARROT_TAU * tau * v_cap`` ahead of the agent (v_cap the
#: team's cruise or needed speed): the potential's pull grows with the distance, and in free
#: flight the program's speed is about that distance over 2.5 tau (measured: 1.15 / 1.68 /
#: 2.55 m/s at 2 / 3 / 5 m, tau = 0.71 s; 4.5 m/s from 20 m without the cap).
CARROT_TAU = 2.5


def pair_row_function(n: int, m: int, pos: np.ndarray, vel: np.ndarray, gamma: float,
                      a: float) -> ca.Function:
    """``(x, u, q, t) -> row``: agent i's share of a braking-aware pair row (module doc),
    divided by the input scale ``a`` (unit-free), for slot parameters ``q`` = neighbour
    position (2), velocity (2), share c, distance D, braking A and on (0/1). An off slot's
    row is the constant 1."""
    x, u, q, t = ca.SX.sym("x", n), ca.SX.sym("u", m), ca.SX.sym("q", SLOT_PARAMS), ca.SX.sym("t")
    p, v = x[[int(i) for i in pos]], x[[int(i) for i in vel]]
    pj, vj, c, D, A, on = q[0:2], q[2:4], q[4], q[5], q[6], q[7]
    dp = p - (pj + vj * t)
    dv = v - vj
    s = ca.sqrt(ca.dot(dp, dp) + (1e-9 * D) ** 2)
    qv = ca.dot(dp, dv) / s
    gap = s - D
    # |gap|, at least 1e-3 D (as the filter's derivative; h then is the filter's h except
    # within 1e-3 D of the boundary, where it is linear in gap and keeps a finite gradient)
    mag = ca.fmax(ca.fabs(gap), 1e-3 * D)
    h = gap / ca.sqrt(mag) * ca.sqrt(2 * A) + qv  # sgn(gap) sqrt(2 A |gap|) + dp' dv / s
    root = ca.sqrt(2 * A * mag)
    b = gamma * h * s + ca.dot(dv, dv) - qv * qv + A * qv * s / root
    row = on * (c * b / s + ca.dot(dp, u) / s) / a + (1 - on)
    return ca.Function("team_pair_row", [x, u, q, t], [row])


@dataclass(frozen=True)
class ProgramStep:
    """What the team's programs gave at one step."""

    U: np.ndarray          # (N, m) the first inputs
    solves: int            # programs solved
    slacked: tuple         # agents whose plan used slack (a row relaxed)
    failed: tuple          # agents whose SQP step failed, warm and cold (they brake)
    retried: tuple = ()    # agents whose warm step failed and were solved again cold


class TeamProgram:
    """One step program shared by every agent of a team of double integrators.

    Parameters
    ----------
    system : ControlAffineSystem
        The agents' model (every agent the same).
    dt : float
        Control period.
    length : float
        The team's length scale (the separation, or the smallest goal size).
    radius : float
        The target task's radius (the smallest goal size).
    gamma : float
        Barrier gain (1/s) of the pair rows.
    slots : int
        Neighbour (and obstacle) slots per agent.
    horizon : int
        Stages of the program.
    codegen : bool or "wait"
        The SQP option ``codegen``.
    iterations : int
        The SQP option ``max_iter`` (QPs per warm-started step).
    """

    def __init__(self, system, dt: float, length: float, radius: float, gamma: float,
                 slots: int, horizon: int, codegen, iterations: int = 1):
        from ..control.defaults import default_config
        from ..control.problem import ExtraRows, StepProblem
        from ..control.scales import ProblemScales
        from ..control.sqp import SQPBackend
        from ..control.terms import build_terms
        from ..dynamics import discrete_step
        from ..stl.decompose import decompose

        self.system, self.dt, self.slots = system, float(dt), int(slots)
        self.pos = np.array([system.state_index(n) for n in system.position_names])
        self.vel = np.array([system.state_index("v" + n) for n in system.position_names])
        a = float(min(np.min(np.asarray(system.u_max, float)),
                      np.min(-np.asarray(system.u_min, float))))
        tau = math.sqrt(length / a)
        self.scales = scales = ProblemScales(length, tau, (a,) * system.m, "team")
        step_dt = max(1, round(LOOKAHEAD_TAU * tau / horizon / dt)) * self.dt
        dec = decompose(f"F[0, 1] norm(p) <= {float(radius)!r}")
        x_far = np.zeros(system.n)
        x_far[self.pos[0]] = 10 * radius  # a start away from the target: the rule's
        config = default_config(system, dec, x_far, dt, horizon=int(horizon),  # dist > 0
                                step_dt=step_dt, scales=scales, solver="sqp",
                                sqp={"codegen": codegen, "max_iter": int(iterations)})
        self.config = config
        obj = build_terms(dec.eventually, system, "h_team_obj", length=length)
        none = build_terms((), system, "h_team_cbf", length=length)
        rows = ExtraRows(pair_row_function(system.n, system.m, self.pos, self.vel, gamma, a),
                         self.slots)
        self.problem = StepProblem(system, obj, none, config,
                                   discrete_step(system, step_dt).F,
                                   warm_shift=int(round(self.dt / step_dt)), scales=scales,
                                   extra_rows=rows)
        self.backend = SQPBackend(self.problem, config.sqp)
        #: seconds: the pulled point is at most ``carrot * v_cap`` ahead (CARROT_TAU)
        self.carrot = CARROT_TAU * tau
        self._gamma = np.zeros((3, 0, self.problem.N + 1))
        self._mask = np.zeros((0, self.problem.N + 1))
        self.reset()

    def reset(self) -> None:
        """Forget every agent's warm start (a new run)."""
        self.warm: dict[int, WarmStart] = {}

    @property
    def codegen_note(self) -> str:
        return self.backend.codegen_note

    def slot_table(self, P, V, tgt, pairs, shares, d_safe: float, A_pair: float,
                   obstacles, alpha: float) -> np.ndarray:
        """The slot parameters of every agent, (N, SLOT_PARAMS, slots), in each agent's
        target frame: its neighbours within range (``pairs``, agent i's share ``shares``)
        and its obstacles ((agent, centre, D) triples), the nearest first (by the gap
        ``|dp| - D``); beyond ``slots`` the farthest are left out (the caller's filter
        still holds their rows)."""
        N, K = len(P), self.slots
        ag, ot_p, ot_v, c, D, A = [], [], [], [], [], []
        if len(pairs):
            i, j = pairs[:, 0], pairs[:, 1]
            ag += [i, j]
            ot_p += [P[j], P[i]]
            ot_v += [V[j], V[i]]
            c += [shares, 1.0 - shares]
            D += [np.full(2 * len(i), d_safe)]
            A += [np.full(2 * len(i), A_pair)]
        if obstacles:
            k = np.array([o[0] for o in obstacles], dtype=int)
            ag.append(k)
            ot_p.append(np.array([o[1] for o in obstacles], float).reshape(-1, 2))
            ot_v.append(np.zeros((len(k), 2)))
            c.append(np.ones(len(k)))
            D.append(np.array([o[2] for o in obstacles], float))
            A.append(np.full(len(k), alpha))
        table = np.zeros((N, SLOT_PARAMS, K))
        # an off slot: a far point, D = A = 1 (any finite row; the row is then 1)
        table[:, 0, :] = 1e3
        table[:, 5:7, :] = 1.0
        if not ag:
            return table
        agc = np.concatenate(ag)
        Pj, Vj = np.vstack(ot_p), np.vstack(ot_v)
        cc, Dc, Ac = np.concatenate(c), np.concatenate(D), np.concatenate(A)
        gap = np.linalg.norm(P[agc] - Pj, axis=1) - Dc
        order = np.lexsort((gap, agc))
        agc, Pj, Vj, cc, Dc, Ac = agc[order], Pj[order], Vj[order], cc[order], Dc[order], Ac[order]
        first = np.searchsorted(agc, agc, side="left")
        rank = np.arange(len(agc)) - first
        keep = rank < K
        a_, r_ = agc[keep], rank[keep]
        table[a_, 0:2, r_] = Pj[keep] - tgt[a_]
        table[a_, 2:4, r_] = Vj[keep]
        table[a_, 4, r_] = cc[keep]
        table[a_, 5, r_] = Dc[keep]
        table[a_, 6, r_] = Ac[keep]
        table[a_, 7, r_] = 1.0
        return table

    def params(self, X, tgt, active, table, tangent, tangent_weight: float):
        """Every agent's :class:`~stlcontrol.control.problem.StepParameters` (module doc;
        what :meth:`pack_all` packs)."""
        from ..control.problem import StepParameters

        Xr = X.copy()
        Xr[:, self.pos] -= tgt
        out = []
        for k in range(len(X)):
            td = tangent[k]
            on = bool(active[k]) and bool(np.any(td))
            out.append(StepParameters(Xr[k], np.array([1.0 if active[k] else 0.0]),
                                      self._gamma, self._mask,
                                      (td, tangent_weight) if on else None, 1.0, table[k]))
        return out

    def pack_all(self, X, tgt, active, table, tangent, tangent_weight: float) -> np.ndarray:
        """The parameter vectors of every agent, (N, n_p): ``problem.pack`` of
        :meth:`params`, filled for the whole team at once (one array operation per
        parameter instead of one pack per agent; tests/test_team_program.py checks that
        they are equal)."""
        lay = self.problem.layout
        N, n = X.shape
        Pm = np.zeros((N, self.problem.n_p))
        o = lay["x0"][0]
        Pm[:, o:o + n] = X
        Pm[:, o + self.pos] -= tgt
        Pm[:, lay["objective_mask"][0]] = np.where(active, 1.0, 0.0)
        on = np.asarray(active, bool) & np.any(tangent != 0, axis=1)
        o = lay["tangent_direction"][0]
        Pm[on, o:o + tangent.shape[1]] = tangent[on]
        Pm[on, lay["tangent_weight"][0]] = float(tangent_weight)
        Pm[:, lay["pull"][0]] = 1.0
        o = lay["extra"][0]
        Pm[:, o:o + table[0].size] = table.transpose(0, 2, 1).reshape(N, -1)
        return Pm

    def solve(self, X, tgt, active, table, tangent, tangent_weight: float) -> ProgramStep:
        """Every agent's program: state ``X`` (N, n) in its target's frame (``tgt`` (N, 2)),
        the pull on where ``active``, slot parameters ``table``, tangential directions
        ``tangent`` (N, 2; a zero row: off)."""
        Pm = self.pack_all(X, tgt, active, table, tangent, tangent_weight)
        N = len(X)
        U = np.zeros((N, self.system.m))
        slacked, failed = [], []
        tol = 1e-6
        n_u = self.problem.m * self.problem.N
        g0 = n_u + self.problem.n_groups  # stage 0: its CBF groups (none here), then slots
        s0 = slice(g0, g0 + self.slots)
        solve, warm = self.backend.solve, self.warm
        retried = []
        for k in range(N):
            start = warm.get(k)
            res = solve(Pm[k], start)
            if not res.success and start is not None:
                # the single-agent attempt policy's retry (control/attempts.py): a failed
                # warm step is solved again from zero inputs
                retried.append(k)
                res = solve(Pm[k], None)
            warm[k] = res.warm
            U[k] = res.U[0]
            if not res.success:
                failed.append(k)
            elif res.w[s0].max() > tol:
                slacked.append(k)  # a stage-0 row relaxed (later stages are predictions)
        return ProgramStep(U, N, tuple(slacked), tuple(failed), tuple(retried))
