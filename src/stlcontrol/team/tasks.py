"""The team controller's reading of a team's tasks: each agent's formula, the pair tasks
split into per-agent parts, and the cover tasks' per-agent candidates.

An agent's formula is read conjunct by conjunct (the decomposition's fragment, the forms the
fast controller drives):

============================  =====================================================
``F[a,b] R``                  :class:`Goal`: be in region R at some t in [a, b]
``F[a,b] G[0,c] R``           :class:`Goal` with ``hold = c``
``G[a,b] R`` (R a region)     :class:`Goal` reached by a and held to b
``G[a,b] outside a ball``     :class:`Obstacle` (a barrier row of the agent's filter)
``G[a,b] F[0,c] R``           :class:`Recurrence`: visit R at least every c seconds
``F.. | F.. | ...``           :class:`Branch`: one option, chosen at the start
============================  =====================================================

R is a ball (``norm(p - c) <= r``) or a box of bounds on the position. Anything else raises
:class:`~stlcontrol.team.model.TeamError` naming the agent and the conjunct.

Pair tasks (``F[a,b] norm(A.p - B.p) <= r`` meet, ``>= D`` part) are split by a rule that
is sound: each agent's part implies the pair's task (docs/teams.md, "Pair tasks").
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..stl.ast import Always, And, Eventually, Formula, Or, Predicate, TrueF, conjuncts, to_text
from ..stl.shapes import Region, spec_regions
from .model import TeamError
from .spec import PairTask

#: Fraction of a meeting half-distance r/2 the parts aim inside (both within
#: (1 - MEET_MARGIN) r/2 of the meeting point: distance <= r with room to spare).
MEET_MARGIN = 0.25
#: The parting points are (1 + PART_MARGIN) D apart; each part's ball has radius
#: PART_MARGIN D / 2, so that any two points of the balls are >= D apart.
PART_MARGIN = 0.3


@dataclass(frozen=True)
class Goal:
    """Be in ``region`` at some time t in [a, b] and stay ``hold`` seconds; ``until``: stay
    at least until that time too (pair parts)."""

    region: Region
    a: float
    b: float
    hold: float = 0.0
    until: float = -np.inf
    owner: str = ""
    text: str = ""

    @property
    def center(self) -> np.ndarray:
        return region_center(self.region)


@dataclass(frozen=True)
class Recurrence:
    """``G[a,b] F[0,c] region``: at every t in [a, b] a visit within [t, t + c]."""

    region: Region
    a: float
    b: float
    c: float
    owner: str = ""
    text: str = ""


@dataclass(frozen=True)
class Branch:
    """A disjunction of goals: the controller picks one at the start (least arrival time)."""

    options: tuple[Goal, ...]
    owner: str = ""
    text: str = ""


@dataclass(frozen=True)
class Obstacle:
    """A ball to keep out of: ``norm(p - center) >= radius``."""

    center: tuple[float, ...]
    radius: float
    owner: str = ""


@dataclass(frozen=True)
class AgentPlan:
    """Everything one agent's controller pursues and keeps (its own and its parts)."""

    name: str
    goals: tuple[Goal, ...] = ()
    branches: tuple[Branch, ...] = ()
    recurrences: tuple[Recurrence, ...] = ()
    obstacles: tuple[Obstacle, ...] = ()


@dataclass(frozen=True)
class TeamPlan:
    """Per-agent plans and the cover tasks (point k -> agent name -> that agent's goal)."""

    agents: tuple[AgentPlan, ...]
    cover: tuple[dict, ...] = field(default_factory=tuple)
    cover_points: tuple[tuple[float, ...], ...] = ()


def region_center(r: Region) -> np.ndarray:
    if r.shape == "ball":
        return np.asarray(r.center, dtype=float)
    b = np.asarray(r.bounds, dtype=float)
    return 0.5 * (b[::2] + b[1::2])


def region_size(r: Region) -> float:
    """The inner radius of a goal region (ball radius, half the box's shortest side)."""
    if r.shape == "ball":
        return float(r.radius)
    b = np.asarray(r.bounds, dtype=float)
    return float(0.5 * np.min(b[1::2] - b[::2]))


def inside(r: Region, p: np.ndarray, margin: float = 0.0) -> bool:
    """``p`` in region ``r`` shrunk by ``margin`` (a fraction of its inner size)."""
    m = margin * region_size(r)
    if r.shape == "ball":
        return bool(np.linalg.norm(p - np.asarray(r.center)) <= r.radius - m)
    b = np.asarray(r.bounds, dtype=float)
    return bool(np.all(p >= b[::2] + m) and np.all(p <= b[1::2] - m))


def _unsupported(owner: str, c: Formula, why: str) -> TeamError:
    return TeamError(f"{owner}: the team controller cannot drive `{to_text(c)}`: {why}. It"
                     " reads F[a,b] R, F[a,b] G[0,c] R, G[a,b] R, G[a,b] outside a ball,"
                     " G[a,b] F[0,c] R and disjunctions of F tasks, R a ball or a box"
                     " (docs/teams.md)")


def _region(c: Formula, pos: tuple[str, ...], owner: str, kinds=("target", "safe")) -> Region:
    regs = spec_regions(c, pos)
    if len(regs) != 1:
        raise _unsupported(owner, c, "its operand is not one region of the position")
    r = regs[0]
    if r.shape not in ("ball", "box") or r.kind not in kinds:
        raise _unsupported(owner, c, f"its region is a {r.kind} {r.shape}")
    return r


def _goal(c: Formula, pos, owner: str) -> Goal:
    if isinstance(c, Eventually):
        op = c.operand
        if isinstance(op, Predicate) or (isinstance(op, And)):
            return Goal(_region(c, pos, owner), c.a, c.b, owner=owner, text=to_text(c))
        if isinstance(op, Always) and op.a == 0:
            return Goal(_region(c, pos, owner), c.a, c.b, hold=op.b, owner=owner,
                        text=to_text(c))
    raise _unsupported(owner, c, "not F[a,b] R or F[a,b] G[0,c] R")


def read_agent(name: str, phi: Formula, pos: tuple[str, ...], owner: str | None = None
               ) -> AgentPlan:
    """The :class:`AgentPlan` of one agent's formula (over its own signals)."""
    owner = owner or f"agent {name!r}"
    goals, branches, recs, obs = [], [], [], []
    for c in conjuncts(phi):
        if isinstance(c, TrueF):
            continue
        if isinstance(c, Eventually):
            goals.append(_goal(c, pos, owner))
        elif isinstance(c, Always) and isinstance(c.operand, Eventually) and c.operand.a == 0:
            r = _region(c.operand, pos, owner)
            recs.append(Recurrence(r, c.a, c.b, c.operand.b, owner, to_text(c)))
        elif isinstance(c, Always):
            regs = spec_regions(c, pos)
            if len(regs) == 1 and regs[0].kind == "obstacle" and regs[0].shape == "ball":
                obs.append(Obstacle(regs[0].center, regs[0].radius, owner))
            elif len(regs) == 1 and regs[0].kind in ("target", "safe") and \
                    regs[0].shape in ("ball", "box") and isinstance(c.operand, Predicate | And):
                goals.append(Goal(regs[0], c.a, c.a, hold=c.b - c.a, owner=owner,
                                  text=to_text(c)))
            else:
                raise _unsupported(owner, c, "not outside a ball, nor inside a region")
        elif isinstance(c, Or):
            branches.append(Branch(tuple(_goal(o, pos, owner) for o in c.operands), owner,
                                   to_text(c)))
        else:
            raise _unsupported(owner, c, "not a temporal task")
    return AgentPlan(name, tuple(goals), tuple(branches), tuple(recs), tuple(obs))


def _pair_form(task, team) -> tuple[float, float, int, float]:
    """``(a, b, sign, r)`` of a pair task ``F[a,b] norm(A.p - B.p) <= r`` (sign -1) or
    ``>= r`` (sign +1), read by probing its predicate function at a few configurations:
    h must equal sign * (|pA - pB| - r) there."""
    c = task.formula
    where = f"pair ({task.a}, {task.b})"
    if not (isinstance(c, Eventually) and isinstance(c.operand, Predicate)):
        raise TeamError(f"{where}: `{task.text}`: the team controller splits pair tasks"
                        " F[a,b] norm(A.p - B.p) <= r (meet) and >= r (part) only")
    h = c.operand.h
    A, B = team.agent(task.a), team.agent(task.b)
    rng = np.random.default_rng(0)
    vals = []
    for _ in range(4):
        env = {}
        pa, pb = rng.normal(size=2) * 3, rng.normal(size=2) * 3
        for ag, p in ((A, pa), (B, pb)):
            for s in ag.system.state_names:
                env[f"{ag.name}.{s}"] = 0.0
            for s, v in zip(ag.system.position_names, p, strict=True):
                env[f"{ag.name}.{s}"] = float(v)
        vals.append((float(np.linalg.norm(pa - pb)), float(h.evaluate(env))))
    (s0, h0), (s1, h1) = vals[0], vals[1]
    slope = (h1 - h0) / (s1 - s0)
    sign = int(round(slope))
    ok = sign in (-1, 1) and all(abs(hv - sign * (sv - (s0 - sign * h0))) <= 1e-9 * (1 + sv)
                                 for sv, hv in vals)
    if not ok:
        raise TeamError(f"{where}: `{task.text}`: the predicate is not norm(A.p - B.p) <= r"
                        " or >= r (the forms the team controller splits)")
    r = s0 - sign * h0
    return c.a, c.b, sign, r


def split_pair(task, team, d_safe: float) -> tuple[Goal, Goal]:
    """The two agents' parts of a pair task (docs/teams.md, "Pair tasks").

    Meet (``norm(A.p - B.p) <= r`` within [a, b]): both go to the midpoint m of their starts
    and stay within rho = (1 - MEET_MARGIN) r / 2 of it from their arrival until b: at time b
    both are within r/2 of m, so |pA - pB| <= r (triangle inequality). Part (``>= D``): A goes
    to m + e (1 + PART_MARGIN) D / 2, B to m - e ..., e the unit vector from B's start to A's,
    each within PART_MARGIN D / 2 of its point until b: then |pA - pB| >= D.
    """
    a, b, sign, r = _pair_form(task, team)
    A, B = team.agent(task.a), team.agent(task.b)
    pa, pb = np.asarray(A.start), np.asarray(B.start)
    m = 0.5 * (pa + pb)
    where = f"pair ({task.a}, {task.b})"
    if sign < 0:
        rho = (1 - MEET_MARGIN) * r / 2
        if rho <= 0.6 * d_safe:
            raise TeamError(f"{where}: `{task.text}`: meeting within r = {r:g} is too tight"
                            f" for the separation kept ({d_safe:g}): r must exceed"
                            f" {1.2 * d_safe / (1 - MEET_MARGIN):g}")
        reg = Region(f"meet {task.a}-{task.b}", tuple(m), rho)
        return (Goal(reg, a, b, until=b, owner=where, text=task.text),
                Goal(reg, a, b, until=b, owner=where, text=task.text))
    e = pa - pb
    n = np.linalg.norm(e)
    e = e / n if n > 0 else np.eye(len(pa))[0]
    off = (1 + PART_MARGIN) * r / 2
    rho = PART_MARGIN * r / 2
    return (Goal(Region(f"part {task.a}", tuple(m + off * e), rho), a, b, until=b,
                 owner=where, text=task.text),
            Goal(Region(f"part {task.b}", tuple(m - off * e), rho), a, b, until=b,
                 owner=where, text=task.text))


def plan_tasks(scen, d_safe: float | None = None) -> TeamPlan:
    """The :class:`TeamPlan` of a :class:`~stlcontrol.team.scenario.TeamScenario`."""
    team = scen.team
    if d_safe is None:
        d_safe = team.separation * (1 + scen.config().margin)
    parts: dict[str, list[Goal]] = {a.name: [] for a in team.agents}
    for task in scen.pair_tasks:
        for c in conjuncts(task.formula):  # each conjunct of a pair task is split alone
            ga, gb = split_pair(PairTask(task.a, task.b, c, to_text(c)), team, d_safe)
            parts[task.a].append(ga)
            parts[task.b].append(gb)
    plans = []
    for agent in team.agents:
        pos = agent.system.position_names
        p = read_agent(agent.name, scen.agent_specs[agent.name], pos)
        plans.append(AgentPlan(p.name, p.goals + tuple(parts[agent.name]), p.branches,
                               p.recurrences, p.obstacles))
    cover = []
    seen: dict = {}  # instances are often equal for every agent: read each once
    for ct in scen.cover_tasks:
        per = {}
        for name, phi in ct.instances.items():
            pos = team.agent(name).system.position_names
            key = (phi, pos)
            if key not in seen:
                ap = read_agent(name, phi, pos, owner=f"point {ct.k}, agent {name!r}")
                if len(ap.goals) != 1 or ap.branches or ap.recurrences or ap.obstacles:
                    raise TeamError(f"point {ct.k}: spec.some must be one F task of a region"
                                    f" (agent {name!r} reads {len(ap.goals)} goals)")
                seen[key] = ap.goals[0]
            per[name] = seen[key]
        cover.append(per)
    return TeamPlan(tuple(plans), tuple(cover), tuple(c.point for c in scen.cover_tasks))
