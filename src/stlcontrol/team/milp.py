"""The stacked MILP baseline of a team (issue 18): every agent in one big-M program.

The team's double integrators are stacked into one linear system (states ``r1.x``, ...,
block-diagonal A and B), the team's formula is the conjunction of every task (each agent's
own formula, qualified; each pair task; each cover point's disjunction; ``spec.text``) and
the separation, and :func:`~stlcontrol.control.milp.solve_milp` plans the whole horizon on
its grid (held inputs, ``grid_dt`` apart), as stlpy's encoding does for a stacked system.

The separation ``|p_i - p_j| >= d`` of every pair is encoded as ``G[0, T]`` of the outside
of the circumscribed polygon of the disc of radius d: for some edge normal n,
``n' (p_i - p_j) >= d``, which implies ``|p_i - p_j| >= d`` (the polygon contains the disc);
between grid points it is imposed on the Bernstein control points of each step
(``between = "hull"``), so the plan keeps it at every instant. Pair tasks
(``norm(a.p - b.p) <= r`` or ``>= r``) are polygons on ``p_a - p_b`` the same way (inscribed
for "within r"), so every encoded predicate implies the round one.

:func:`solve_stacked_milp` returns the plan replayed by :func:`simulate_team` at the
scenario's ``dt`` (exact ZOH of the plan's held inputs), so that its verdicts, separation
and collisions are scored exactly as the team controller's are.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..errors import SolverError
from ..stl.ast import And, Formula, Or, Predicate, TrueF
from ..stl.expr import BinOp, Call, Const, Expr, Vector
from .model import Team, TeamError
from .spec import parse_team, qualify, rename_signals

#: Default MILP grid step (s) and polygon sides of the stacked baseline.
GRID_DT = 1.0
SIDES = 8


def system_name(signal: str) -> str:
    """The stacked system's name of a qualified signal: ``r1.x`` -> ``r1__x`` (a system's
    state names have no dots; agent names have no double underscore at a dot's place)."""
    return signal.replace(".", "__")


def stacked_system(team: Team):
    """The team's agents as one linear system: states ``name__state`` and inputs
    ``name__input`` agent after agent (:func:`system_name`), block-diagonal A and B."""
    from scipy.linalg import block_diag

    from ..dynamics.models import linear_system

    mats = []
    for a in team.agents:
        if a.system.linear is None:
            raise TeamError(f"agent {a.name!r}: the stacked MILP needs linear models (system"
                            f" {a.system.name!r} is not)")
        mats.append(a.system.linear)
    A = block_diag(*[np.asarray(m[0], dtype=float) for m in mats])
    B = block_diag(*[np.asarray(m[1], dtype=float) for m in mats])
    states = [f"{a.name}__{s}" for a in team.agents for s in a.system.state_names]
    inputs = [f"{a.name}__{s}" for a in team.agents for s in a.system.input_names]
    u_max = [v for a in team.agents for v in a.system.u_max]
    u_min = [v for a in team.agents for v in a.system.u_min]
    pos = [f"{a.name}__{s}" for a in team.agents for s in a.system.position_names]
    sys_ = linear_system(A.tolist(), B.tolist(), states, inputs, position=pos, u_max=u_max,
                         u_min=u_min, name="team")
    # no alias p over every position (the formula is over the states, renamed)
    return replace(sys_, aliases={})


def separation_text(team: Team, T: float) -> str:
    """``G[0, T]`` of ``norm(a.p - b.p) >= d`` for every pair ``(a, b)``."""
    d = team.separation
    parts = [f"norm({a.name}.p - {b.name}.p) >= {d:g}"
             for i, a in enumerate(team.agents) for b in team.agents[i + 1:]]
    return f"G[0, {T:g}] ({' & '.join(parts)})"


def _sum_expr(terms: list[Expr]) -> Expr:
    out = terms[0]
    for t in terms[1:]:
        out = BinOp("+", out, t)
    return out


def _difference_polygon(pred: Predicate, sides: int) -> Formula | None:
    """``norm(a - b) op r`` (a, b vectors of signals) as polygon half-planes on ``a - b``:
    inside, the inscribed polygon (every ``n' (a - b) <= r cos(pi / sides)``); outside,
    beyond an edge of the circumscribed one (some ``n' (a - b) >= r``). Either implies the
    round predicate. None: not of that form."""
    e = pred.lhs
    if not (isinstance(e, Call) and e.fn == "norm" and isinstance(pred.rhs, Const)
            and isinstance(e.arg, BinOp) and e.arg.op == "-"
            and isinstance(e.arg.left, Vector) and isinstance(e.arg.right, Vector)
            and len(e.arg.left.items) == 2 == len(e.arg.right.items)):
        return None
    diff = [BinOp("-", x, y) for x, y in zip(e.arg.left.items, e.arg.right.items,
                                             strict=True)]
    r = float(pred.rhs.value)
    inside = pred.op in ("<=", "<")
    ang = 2 * math.pi * np.arange(sides) / sides
    bound = r * math.cos(math.pi / sides) if inside else r
    rows = []
    for phi in ang:
        nx, ny = math.cos(phi), math.sin(phi)
        lhs = _sum_expr([BinOp("*", Const(c), t) for c, t in zip((nx, ny), diff, strict=True)
                         if abs(c) > 1e-12])
        rows.append(Predicate(lhs, "<=" if inside else ">=", Const(bound)))
    return And(tuple(rows)) if inside else Or(tuple(rows))


def _map_predicates(node, fn):
    """A copy of a formula with every predicate ``p`` replaced by ``fn(p)`` (None: kept)."""
    if isinstance(node, Predicate):
        out = fn(node)
        return node if out is None else out
    if not isinstance(node, Formula) or not dataclasses.is_dataclass(node):
        return node
    changes = {}
    for f in dataclasses.fields(node):
        v = getattr(node, f.name)
        if isinstance(v, Formula):
            changes[f.name] = _map_predicates(v, fn)
        elif isinstance(v, tuple) and v and all(isinstance(x, Formula) for x in v):
            changes[f.name] = tuple(_map_predicates(x, fn) for x in v)
    return dataclasses.replace(node, **changes) if changes else node


def team_formula(scen, T: float, sides: int = SIDES) -> Formula:
    """The conjunction of every task of ``scen`` (qualified) and, with a separation,
    ``G[0, T]`` of every pair's; inter-agent distances as polygons
    (:func:`_difference_polygon`); signals named as the stacked system's
    (:func:`system_name`)."""
    team = scen.team
    parts: list[Formula] = []
    for a in team.agents:
        phi = scen.agent_specs[a.name]
        if not isinstance(phi, TrueF):
            parts.append(qualify(phi, a, team))
    parts += [p.formula for p in scen.pair_tasks]
    parts += [c.formula for c in scen.cover_tasks]
    if scen.extra is not None:
        parts.append(scen.extra)
    if team.separation > 0 and len(team) > 1:
        parts.append(parse_team(separation_text(team, T), team, "separation"))
    if not parts:
        return TrueF()
    phi = parts[0] if len(parts) == 1 else And(tuple(parts))
    phi = _map_predicates(phi, lambda p: _difference_polygon(p, sides))
    return rename_signals(phi, system_name)


class PlanReplay:
    """A controller that applies a plan's held inputs (grid step ``grid_dt``) to the team:
    what :func:`simulate_team` replays. Without a plan it applies zero input."""

    name = "team-milp"

    def __init__(self, team: Team, inputs: np.ndarray | None, grid_dt: float):
        self.team, self.grid_dt = team, float(grid_dt)
        sys0 = team.agents[0].system
        self.m = sys0.m
        self.inputs = None if inputs is None else np.asarray(inputs, dtype=float)
        self.pos_idx = np.array([sys0.state_index(n) for n in sys0.position_names])
        self.vel_idx = np.array([sys0.state_index("v" + n) for n in sys0.position_names])
        self.reset()

    def reset(self) -> None:
        """A new run (the plan is kept)."""
        self.stats: list = []
        self.events: list = []

    def __call__(self, t: float, X: np.ndarray) -> np.ndarray:
        N = len(self.team)
        if self.inputs is None or not len(self.inputs):
            return np.zeros((N, self.m))
        k = min(int(math.floor(t / self.grid_dt + 1e-9)), len(self.inputs) - 1)
        return self.inputs[k].reshape(N, self.m)


@dataclass(frozen=True)
class StackedMILPResult:
    """The stacked MILP's plan and its replay.

    Attributes
    ----------
    milp : MILPResult
        HiGHS's outcome (status, model size, incumbents).
    replay : TeamResult
        The plan replayed at the scenario's ``dt`` and scored like a team run (zero input
        when there is no plan).
    has_plan : bool
    time_to_first_plan_s : float
        Encoding plus solve time until the first incumbent (nan: none).
    total_s : float
        Encoding plus the whole solve.
    """

    milp: Any
    replay: Any
    has_plan: bool
    time_to_first_plan_s: float
    total_s: float
    info: dict = field(default_factory=dict)

    @property
    def success(self) -> bool:
        """A plan whose replay satisfies every task without a collision."""
        return bool(self.has_plan and self.replay.satisfied)


def team_state_box(scen) -> dict[str, float]:
    """The stacked MILP's state box (big-M values come from it): every position within
    ``max |start coordinate| + 30 d`` of the origin, every other state (velocity) within
    ``4 sqrt(u_max d)``, twice the team controller's default cruise speed (d the
    separation, u_max the smallest input bound). The MILP's own default (100 m, 10 m/s)
    gives big-M values so loose that HiGHS found no plan for a 4-agent cover instance in
    60 s; this box found one."""
    team = scen.team
    d = team.separation if team.separation > 0 else 1.0
    reach = float(np.abs(team.starts()).max()) + 30 * d
    box: dict[str, float] = {}
    for a in team.agents:
        u = float(min(np.min(a.system.u_max), np.min(-np.asarray(a.system.u_min))))
        for st in a.system.state_names:
            box[system_name(f"{a.name}.{st}")] = (
                reach if st in a.system.position_names else 4 * math.sqrt(u * d))
    return box


def solve_stacked_milp(scen, time_limit: float = 60.0, grid_dt: float = GRID_DT,
                       sides: int = SIDES, objective: str = "none",
                       threads: int | None = None, between: str = "auto",
                       state_bounds=None) -> StackedMILPResult:
    """Plan the team of ``scen`` with one MILP over the stacked system (module doc).

    Parameters
    ----------
    scen : TeamScenario
        Double integrators (any linear model) with task bounds on the grid.
    time_limit : float, optional
        Seconds for HiGHS.
    grid_dt : float, optional
        The plan's grid (its inputs are held ``grid_dt`` seconds).
    sides : int, optional
        Polygon sides of every ball and of the separation.
    objective : {"none", "robustness", "input"}, optional
        ``"none"`` (default): stop at the first feasible plan (time to first plan).
    threads : int, optional
        HiGHS threads (None: HiGHS's default). HiGHS sizes its global thread pool at the
        first solve of the process and then does not run a model asking for another count
        (its status stays "Not Set"): pass the same value in every solve of a process
        (``benchmarks/multi_agent.py --milp-threads``, default 1).
    between : {"auto", "grid"}, optional
        ``"auto"``: every ``G`` operand (the separation) also between grid points (the
        hull); ``"grid"``: at grid points only (a weaker program; the replay still counts
        collisions between them).
    state_bounds : optional
        The state box over the stacked states (``name__state``), as
        :func:`~stlcontrol.control.milp.solve_milp` reads it (default:
        :func:`team_state_box`).
    """
    from ..control.milp import solve_milp
    from .simulate import simulate_team

    T = grid_dt * math.ceil(scen.t_final / grid_dt - 1e-9)
    system = stacked_system(scen.team)
    phi = team_formula(scen, T, sides)
    x0 = np.concatenate([np.asarray(a.x0, dtype=float) for a in scen.team.agents])
    if state_bounds is None:
        state_bounds = team_state_box(scen)
    t0 = time.perf_counter()
    res = solve_milp(system, phi, x0, T, grid_dt=grid_dt, sides=sides,
                     time_limit=time_limit, objective=objective, threads=threads,
                     sample_dt=scen.dt, replay=False, between=between,
                     state_bounds=state_bounds)
    total = time.perf_counter() - t0
    if res.status == "Not Set":
        # HiGHS did not run the model (another thread count than the process's first solve)
        raise SolverError(f"team {scen.name!r}: HiGHS did not run the stacked MILP (status"
                          f" 'Not Set'; threads = {threads!r}: a process must use one thread"
                          " count for every HiGHS solve)")
    has = bool(res.has_solution and res.inputs is not None)
    first = float("nan")
    if res.incumbents:
        first = res.setup_time_s + float(res.incumbents[0].time_s)
    elif has:
        first = total
    ctrl = PlanReplay(scen.team, res.inputs if has else None, grid_dt)
    replay = simulate_team(scen, ctrl)
    info = {"status": res.status, "binaries": res.n_binaries,
            "constraints": res.n_constraints, "setup_s": res.setup_time_s,
            "solve_s": res.solve_time_s}
    return StackedMILPResult(res, replay, has, first, total, info)
