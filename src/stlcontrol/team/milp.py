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
from ..stl.expr import BinOp, Call, Const, Expr, Var, Vector
from .model import Team, TeamError
from .spec import parse_team, qualify, rename_signals

#: Default MILP grid step (s) and polygon sides of the stacked baseline.
GRID_DT = 1.0
SIDES = 8
#: HiGHS options of the stacked baseline (on top of :func:`~stlcontrol.control.milp.solve_milp`'s).
HIGHS_OPTIONS: dict = {}
#: Sides of the separation's circumscribed polygon (one binary per side, pair and step): 4,
#: the square ``|dx| >= d or |dy| >= d`` of MILP collision avoidance (Richards & How
#: 2002); stricter than 8 (its corners are sqrt(2) d out) but half the binaries, and on the
#: tuning seeds it found plans for *branch* at N = 8 that 8 sides did not within 60 s.
SEPARATION_SIDES = 4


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


def separation_text(team: Team, T: float, pairs=None) -> str:
    """``G[0, T]`` of ``norm(a.p - b.p) >= d`` for every pair ``(a, b)`` (or the pairs
    ``pairs`` of agent indices ``(i, j)``, ``i < j``)."""
    d = team.separation
    if pairs is None:
        pairs = [(i, j) for i in range(len(team)) for j in range(i + 1, len(team))]
    parts = [f"norm({team.agents[i].name}.p - {team.agents[j].name}.p) >= {d:g}"
             for i, j in pairs]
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


def team_formula(scen, T: float, sides: int = SIDES, pairs=None,
                 separation_sides: int | None = None) -> Formula:
    """The conjunction of every task of ``scen`` (qualified) and, with a separation,
    ``G[0, T]`` of every pair's (or of the pairs ``pairs``, agent indices ``(i, j)``:
    :func:`separation_pairs`); inter-agent distances as polygons
    (:func:`_difference_polygon`, ``sides`` edges; the separation's
    ``separation_sides``, default ``sides``); signals named as the stacked system's
    (:func:`system_name`)."""
    team = scen.team
    sep_sides = sides if separation_sides is None else int(separation_sides)
    parts: list[Formula] = []
    for a in team.agents:
        phi = scen.agent_specs[a.name]
        if not isinstance(phi, TrueF):
            parts.append(qualify(phi, a, team))
    parts += [p.formula for p in scen.pair_tasks]
    parts += [c.formula for c in scen.cover_tasks]
    if scen.extra is not None:
        parts.append(scen.extra)
    parts = [_map_predicates(p, lambda q: _difference_polygon(q, sides)) for p in parts]
    if team.separation > 0 and len(team) > 1 and (pairs is None or len(pairs)):
        sep = parse_team(separation_text(team, T, pairs), team, "separation")
        parts.append(_map_predicates(sep, lambda q: _difference_polygon(q, sep_sides)))
    if not parts:
        return TrueF()
    phi = parts[0] if len(parts) == 1 else And(tuple(parts))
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


#: Margin (in separations d) of an agent's position box beyond the points its tasks name
#: (:func:`team_state_box`, ``box = "tasks"``).
BOX_MARGIN = 6.0
#: The state boxes :func:`team_state_box` offers.
BOXES = ("tasks", "team")


def _task_points(scen) -> dict[str, list[np.ndarray] | None]:
    """Per agent, the positions its tasks name: its start, the centre of every
    ``norm(a.p - c) op r`` over its position, and the start of every agent a
    ``norm(a.p - b.p) op r`` pairs it with (the cover points are in every agent's
    instance). None: a predicate on its position of another form (no box from the tasks)."""
    team = scen.team
    out: dict[str, list[np.ndarray] | None] = {a.name: [np.asarray(a.start, float)]
                                               for a in team.agents}
    starts = {a.name: np.asarray(a.start, float) for a in team.agents}
    pos = {f"{a.name}.{s}": a.name for a in team.agents for s in a.system.position_names}

    def owner(vec) -> str | None:
        names = {pos.get(v.name) for v in vec.items if isinstance(v, Var)}
        if len(names) == 1 and all(isinstance(v, Var) for v in vec.items) and None not in names:
            return names.pop()
        return None

    def visit(pred: Predicate):
        e = pred.lhs
        agents = {pos[s] for s in pred.signals() if s in pos}
        if (isinstance(e, Call) and e.fn == "norm" and isinstance(e.arg, BinOp)
                and e.arg.op == "-" and isinstance(e.arg.left, Vector)
                and isinstance(e.arg.right, Vector)):
            a, b = owner(e.arg.left), owner(e.arg.right)
            right = e.arg.right.items
            if a is not None and all(isinstance(c, Const) for c in right):
                points = out[a]
                if points is not None:
                    points.append(np.array([float(c.value) for c in right
                                            if isinstance(c, Const)]))
                return None
            if a is not None and b is not None:
                for x, y in ((a, b), (b, a)):
                    points = out[x]
                    if points is not None:
                        points.append(starts[y])
                return None
        for a in agents:
            out[a] = None
        return None

    parts: list[Formula] = [qualify(scen.agent_specs[a.name], a, team) for a in team.agents]
    parts += [p.formula for p in scen.pair_tasks]
    parts += [c.formula for c in scen.cover_tasks]
    if scen.extra is not None:
        parts.append(scen.extra)
    for phi in parts:
        _map_predicates(phi, visit)
    return out


def team_state_box(scen, box: str = "tasks", margin: float = BOX_MARGIN
                   ) -> dict[str, tuple[float, float]]:
    """The stacked MILP's state box (big-M values come from it; the plan stays in it).

    ``box = "team"``: every position within ``R = max |start coordinate| + 30 d`` of the
    origin (the MILP's own default, 100 m and 10 m/s, gives big-M values so loose that
    HiGHS found no plan for a 4-agent cover instance in 60 s; this box found one).
    ``box = "tasks"`` (default): each agent's position within the bounding box of the
    points its tasks name (:func:`_task_points`: its start, its goals, the cover points,
    its pair partners' starts), widened by ``margin`` d on every side, and within the
    team box (an agent whose tasks name no points keeps the team box). Either way every
    other state (velocity) is within ``4 sqrt(u_max d)``, twice the team controller's
    default cruise speed (d the separation, u_max the smallest input bound).

    The box restricts the plans the MILP may find (it is complete only within it); it is
    not part of the specification, so every plan it finds is still scored on the tasks.
    """
    if box not in BOXES:
        raise TeamError(f"box must be one of {', '.join(BOXES)}, got {box!r}")
    team = scen.team
    d = team.separation if team.separation > 0 else 1.0
    reach = float(np.abs(team.starts()).max()) + 30 * d
    points = _task_points(scen) if box == "tasks" else {}
    out: dict[str, tuple[float, float]] = {}
    for a in team.agents:
        u = float(min(np.min(a.system.u_max), np.min(-np.asarray(a.system.u_min))))
        pts = points.get(a.name)
        if pts is not None:
            P = np.array(pts, dtype=float)
            lo = np.maximum(P.min(axis=0) - margin * d, -reach)
            hi = np.minimum(P.max(axis=0) + margin * d, reach)
        for st in a.system.state_names:
            key = system_name(f"{a.name}.{st}")
            if st in a.system.position_names:
                i = a.system.position_names.index(st)
                out[key] = (float(lo[i]), float(hi[i])) if pts is not None else (-reach, reach)
            else:
                v = 4 * math.sqrt(u * d)
                out[key] = (-v, v)
    return out


def separation_pairs(team: Team, state_bounds, grid_dt: float, sides: int = SIDES
                     ) -> list[tuple[int, int]]:
    """The pairs ``(i, j)`` whose separation the state box does not already imply.

    A pair is left out when, for some edge normal ``n`` of the separation's polygon,
    ``n' (p_i - p_j) >= d + NUMERIC_MARGIN`` everywhere on the two agents' position boxes
    widened by ``v_max grid_dt / 2`` (``v_max`` the velocity bound of the box): every
    position of a step (and every Bernstein control point the hull rows use, and every
    sample) lies within that distance of a grid position, so the pair's polygon rows would
    be constant (true) there and the encoder would fold them away. Leaving them out does
    not change the program (the feasible set, binaries and rows are those of the full
    conjunction); it saves their encoding time.
    """
    from ..control.milp.encode import NUMERIC_MARGIN

    d = team.separation
    boxes = []
    for a in team.agents:
        b = []
        w = 0.0
        for st in a.system.state_names:
            lo, hi = state_bounds[system_name(f"{a.name}.{st}")]
            if st not in a.system.position_names:
                w = max(w, abs(lo), abs(hi))
        for st in a.system.position_names:
            lo, hi = state_bounds[system_name(f"{a.name}.{st}")]
            b.append((lo, hi))
        boxes.append((np.array(b, float), w * grid_dt / 2))
    ang = 2 * math.pi * np.arange(sides) / sides
    normals = np.column_stack([np.cos(ang), np.sin(ang)])
    out = []
    for i in range(len(team)):
        bi, wi = boxes[i]
        for j in range(i + 1, len(team)):
            bj, wj = boxes[j]
            # the least of n' (p_i - p_j) over the widened boxes, for every normal
            lo = bi[:, 0] - wi - (bj[:, 1] + wj)
            hi = bi[:, 1] + wi - (bj[:, 0] - wj)
            least = np.minimum(normals * lo, normals * hi).sum(axis=1)
            if not np.any(least >= d + 2 * NUMERIC_MARGIN):
                out.append((i, j))
    return out


def solve_stacked_milp(scen, time_limit: float = 60.0, grid_dt: float = GRID_DT,
                       sides: int = SIDES, objective: str = "none",
                       threads: int | None = None, between: str = "auto",
                       state_bounds=None, box: str = "tasks",
                       highs_options: dict | None = None,
                       separation_sides: int | None = None) -> StackedMILPResult:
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
        The state box over the stacked states (``name__state``): a mapping to ``(lower,
        upper)`` (default: :func:`team_state_box` of ``box``).
    box : {"tasks", "team"}, optional
        The default state box (:func:`team_state_box`).
    highs_options : dict, optional
        Further HiGHS options (default :data:`HIGHS_OPTIONS`).
    separation_sides : int, optional
        Sides of the separation's polygon (default :data:`SEPARATION_SIDES`).
    """
    from ..control.milp import solve_milp
    from .simulate import simulate_team

    T = grid_dt * math.ceil(scen.t_final / grid_dt - 1e-9)
    t0 = time.perf_counter()
    system = stacked_system(scen.team)
    if state_bounds is None:
        state_bounds = team_state_box(scen, box)
    sep_sides = SEPARATION_SIDES if separation_sides is None else int(separation_sides)
    pairs = None
    if between != "grid" and scen.team.separation > 0:
        # the box in any form solve_milp reads, as name -> (lower, upper)
        from ..control.milp.reach import state_box

        arr = state_box(system, state_bounds)
        named = {n: (float(arr[i, 0]), float(arr[i, 1]))
                 for i, n in enumerate(system.state_names)}
        pairs = separation_pairs(scen.team, named, grid_dt, sep_sides)
    phi = team_formula(scen, T, sides, pairs, sep_sides)
    x0 = np.concatenate([np.asarray(a.x0, dtype=float) for a in scen.team.agents])
    t_form = time.perf_counter() - t0
    res = solve_milp(system, phi, x0, T, grid_dt=grid_dt, sides=sides,
                     time_limit=time_limit, objective=objective, threads=threads,
                     sample_dt=scen.dt, replay=False, between=between,
                     state_bounds=state_bounds,
                     highs_options=HIGHS_OPTIONS if highs_options is None else highs_options)
    total = time.perf_counter() - t0
    if res.status == "Not Set":
        # HiGHS did not run the model (another thread count than the process's first solve)
        raise SolverError(f"team {scen.name!r}: HiGHS did not run the stacked MILP (status"
                          f" 'Not Set'; threads = {threads!r}: a process must use one thread"
                          " count for every HiGHS solve)")
    has = bool(res.has_solution and res.inputs is not None)
    first = float("nan")
    if res.incumbents:
        first = t_form + res.setup_time_s + float(res.incumbents[0].time_s)
    elif has:
        first = total
    ctrl = PlanReplay(scen.team, res.inputs if has else None, grid_dt)
    replay = simulate_team(scen, ctrl)
    n = len(scen.team)
    info = {"status": res.status, "binaries": res.n_binaries,
            "continuous": res.n_continuous, "constraints": res.n_constraints,
            "pairs": n * (n - 1) // 2 if pairs is None else len(pairs),
            "setup_s": t_form + res.setup_time_s, "solve_s": res.solve_time_s}
    return StackedMILPResult(res, replay, has, first, total, info)
