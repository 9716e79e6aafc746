"""The families' layout rules, in the base frame (metres, seconds; before the transform).

Each ``layout_<family>(rng)`` draws one :class:`Layout` from a :class:`numpy.random.Generator`.
The rules (sizes, positions, deadlines) are listed in the package docstring.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from .geometry import Box, Disc, Shape

__all__ = ["LAYOUTS", "Layout", "deadline"]


@dataclass(frozen=True)
class Layout:
    """One instance before the transform.

    Attributes
    ----------
    shapes : tuple of Box or Disc
        Named regions; the formula refers to them by name.
    workspace : Box
        Kept by ``G[0, T] workspace``.
    start : tuple of float
        Initial position (at rest for the double integrator).
    body : str
        The formula without the workspace and speed conjuncts, over the shapes' names.
    horizon : int
        ``T`` in seconds (every interval bound of ``body`` lies in ``[0, T]``).
    system : str
        ``"double_integrator"`` or ``"single_integrator"``.
    u_max : float
        Acceleration bound per axis (double integrator).
    v_max : float
        Speed bound per base axis: ``speed_ok`` for the double integrator, the input bound
        of the single integrator.
    description : str
    milp_time_limit : float
        Seconds the MILP witness is given by default.
    """

    shapes: tuple[Shape, ...]
    workspace: Box
    start: tuple[float, float]
    body: str
    horizon: int
    system: str
    u_max: float
    v_max: float
    description: str
    milp_time_limit: float = 30.0


def deadline(length: float, v_max: float, u_max: float, system: str, stops: int,
             slack: float) -> int:
    """Whole seconds to cover ``length`` m at ``v_max`` with ``slack`` to spare, plus one
    speed-up/slow-down ``v_max / u_max`` per stop for the double integrator, plus 2 s."""
    t = slack * length / v_max + 2.0
    if system == "double_integrator":
        t += (stops + 1) * v_max / u_max
    return int(math.ceil(t))


def _box(name, kind, x0, x1, y0, y1) -> Box:
    return Box(name, kind, ((x0 + x1) / 2, (y0 + y1) / 2), ((x1 - x0) / 2, (y1 - y0) / 2))


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _system(rng: np.random.Generator, single_ok: bool) -> str:
    """The single integrator with probability 1/4 where the family allows it."""
    return "single_integrator" if single_ok and rng.random() < 0.25 else "double_integrator"


def _free(p, shapes, margin: float) -> bool:
    return not any(s.contains(p, margin) for s in shapes)


def _overlaps(a: Shape, shapes, gap: float) -> bool:
    """Conservative: circumscribed circles closer than ``gap``."""
    ra = a.radius() if isinstance(a, Box) else a.radius
    for b in shapes:
        rb = b.radius() if isinstance(b, Box) else b.radius
        if math.dist(a.center, b.center) < ra + rb + gap:
            return True
    return False


def _dist(a, b) -> float:
    return math.dist(a, b)


def layout_reach_avoid(rng: np.random.Generator) -> Layout:
    """stlpy ReachAvoid: one box obstacle between the start and a goal box."""
    system = _system(rng, True)
    while True:
        c = np.array([_u(rng, 4, 6), _u(rng, 4, 6)])
        obs = Box("obstacle", "obstacle", (float(c[0]), float(c[1])),
                  (_u(rng, 0.7, 1.5), _u(rng, 0.7, 1.5)))
        phi = _u(rng, 0, 2 * math.pi)
        d = np.array([math.cos(phi), math.sin(phi)])
        start = np.clip(c - _u(rng, 3.5, 4.5) * d, 0.5, 9.5)
        psi = phi + _u(rng, -0.5, 0.5)
        gc = np.clip(c + _u(rng, 3.0, 4.0) * np.array([math.cos(psi), math.sin(psi)]), 1, 9)
        goal = Box("goal", "target", (float(gc[0]), float(gc[1])), (0.5, 0.5))
        if _free(start, [obs], 0.5) and not _overlaps(goal, [obs], 0.2):
            break
    u_max, v_max = 0.5, 1.0
    length = 1.2 * _dist(start, gc)
    T = deadline(length, v_max, u_max, system, 0, _u(rng, 1.4, 1.8))
    return Layout((goal, obs), _box("workspace", "", 0, 10, 0, 10),
                  (float(start[0]), float(start[1])),
                  f"F[0, {T}] goal & G[0, {T}] !obstacle", T, system, u_max, v_max,
                  "reach the goal box past the box obstacle (stlpy ReachAvoid)")


def layout_multitarget(rng: np.random.Generator) -> Layout:
    """stlpy RandomMultitarget: one target of each group, avoiding 1-2 obstacles."""
    system = _system(rng, True)
    n_obs, n_groups = int(rng.integers(1, 3)), int(rng.integers(3, 6))
    shapes: list[Shape] = []
    for i in range(n_obs):
        while True:
            x, y = _u(rng, 0, 8), _u(rng, 0, 8)
            ob = _box(f"obs{i + 1}", "obstacle", x, x + 2, y, y + 2)
            if not _overlaps(ob, shapes, 0.3):
                break
        shapes.append(ob)
    obstacles = list(shapes)
    groups = []
    for g in range(n_groups):
        group = []
        for j in range(2):
            while True:
                x, y = _u(rng, 0, 9), _u(rng, 0, 9)
                t = _box(f"t{g + 1}_{j + 1}", "target", x, x + 1, y, y + 1)
                if not _overlaps(t, obstacles, 0.3):
                    break
            group.append(t)
            shapes.append(t)
        groups.append(group)
    while True:
        start = (_u(rng, 0.5, 9.5), _u(rng, 0.5, 9.5))
        if _free(start, obstacles, 0.5):
            break
    length = _best_tour(start, [[t.center for t in g] for g in groups])
    u_max, v_max = 0.5, 1.0
    T = deadline(1.15 * length, v_max, u_max, system, n_groups, _u(rng, 1.3, 1.6))
    body = " & ".join(f"(F[0, {T}] {a.name} | F[0, {T}] {b.name})" for a, b in groups)
    body += "".join(f" & G[0, {T}] !{o.name}" for o in obstacles)
    return Layout(tuple(shapes), _box("workspace", "", 0, 10, 0, 10), start, body, T, system,
                  u_max, v_max, f"visit one target of each of {n_groups} groups, avoid"
                  f" {n_obs} box obstacle(s) (stlpy RandomMultitarget)")


def _best_tour(start, groups) -> float:
    """Shortest straight-line path from ``start`` through one point of every group."""
    best = math.inf
    for order in itertools.permutations(range(len(groups))):
        for pick in itertools.product(*(range(len(groups[g])) for g in order)):
            p, length = start, 0.0
            for g, j in zip(order, pick, strict=True):
                q = groups[g][j]
                length += _dist(p, q)
                p = q
                if length >= best:
                    break
            best = min(best, length)
    return best


def layout_narrow_passage(rng: np.random.Generator) -> Layout:
    """stlpy NarrowPassage: its four obstacles with every edge moved by up to 0.2 m, its two
    goals moved by up to 0.5 m, the start by up to 0.3 m."""
    def jit(v, r):
        return v + _u(rng, -r, r)

    base = [(2, 5, 4, 6), (5.5, 9, 3.8, 5.7), (4.6, 8, 0.5, 3.5), (2.2, 4.4, 6.4, 11)]
    obs = [_box(f"obs{i + 1}", "obstacle", *(jit(v, 0.2) for v in b))
           for i, b in enumerate(base)]
    goals = []
    for i, (gx, gy) in enumerate(((7.5, 8.5), (10.0, 2.0))):
        goals.append(Box(f"goal{i + 1}", "target", (jit(gx, 0.5), jit(gy, 0.5)), (0.5, 0.5)))
    while True:
        start = (jit(3.0, 0.3), jit(3.6, 0.3))
        if _free(start, obs, 0.15):
            break
    u_max, v_max = 0.5, 1.0
    length = 1.3 * min(_dist(start, g.center) for g in goals)
    T = deadline(length, v_max, u_max, "double_integrator", 2, _u(rng, 1.6, 2.0))
    body = (f"F[0, {T}] (goal1 | goal2) & G[0, {T}] ("
            + " & ".join(f"!{o.name}" for o in obs) + ")")
    return Layout((*goals, *obs), _box("workspace", "", 0, 10.5, 0, 10), start, body, T,
                  "double_integrator", u_max, v_max,
                  "reach one of two goals through the gaps between four box obstacles"
                  " (stlpy NarrowPassage)")


def layout_either_or(rng: np.random.Generator) -> Layout:
    """stlpy EitherOr: dwell in one of two targets on either side of an obstacle, then reach
    the goal beyond it."""
    c = (_u(rng, 4.3, 5.7), _u(rng, 4.3, 5.7))
    obs = Box("obstacle", "obstacle", c, (_u(rng, 0.8, 1.2), _u(rng, 0.8, 1.2)))
    start = (_u(rng, 1, 3), _u(rng, 1, 3))
    goal = Box("goal", "target", (_u(rng, 7.5, 9), _u(rng, 7.5, 9)), (0.5, 0.5))
    # the targets sit off the start-goal line, one on each side of the obstacle
    t1 = Box("target1", "target", (_u(rng, 1, 2.5), _u(rng, 5.5, 7.5)), (0.5, 0.5))
    t2 = Box("target2", "target", (_u(rng, 5.5, 7.5), _u(rng, 1, 2.5)), (0.5, 0.5))
    if rng.random() < 0.5:  # one of them on the goal's side instead
        t2 = Box("target2", "target", (_u(rng, 7.6, 8.6), _u(rng, 4, 5.5)), (0.5, 0.5))
    dwell = int(rng.integers(3, 6))
    u_max, v_max = 0.5, 1.0
    length = min(_dist(start, t.center) + _dist(t.center, goal.center) for t in (t1, t2))
    T = deadline(1.2 * length, v_max, u_max, "double_integrator", 1,
                 _u(rng, 1.4, 1.7)) + dwell
    body = (f"F[0, {T - dwell}] (G[0, {dwell}] target1 | G[0, {dwell}] target2)"
            f" & F[0, {T}] goal & G[0, {T}] !obstacle")
    return Layout((goal, t1, t2, obs), _box("workspace", "", 0, 10, 0, 10), start, body, T,
                  "double_integrator", u_max, v_max,
                  f"stay {dwell} s in one of two targets, then reach the goal, avoiding the"
                  " box obstacle (stlpy EitherOr)")


def layout_door_puzzle(rng: np.random.Generator) -> Layout:
    """stlpy DoorPuzzle: 1-3 key/door pairs; the walls, keys and start moved a little."""
    n = int(rng.integers(1, 4))
    lo, hi = _u(rng, 3.8, 4.2), _u(rng, 5.8, 6.2)  # the corridor to the goal
    walls = [
        _box("obs1", "obstacle", 8, 15.01, -0.01, lo),
        _box("obs2", "obstacle", 8, 15.01, hi, 10.01),
        _box("obs3", "obstacle", _u(rng, 3.2, 3.8), 5, -0.01, _u(rng, 2.2, 2.8)),
        _box("obs4", "obstacle", -0.01, _u(rng, 2.2, 2.8), _u(rng, 3.8, 4.2), _u(rng, 5.8, 6.2)),
        _box("obs5", "obstacle", _u(rng, 3.2, 3.8), 5, _u(rng, 7.2, 7.8), 10.01),
    ]
    doors = [_box(f"door{i + 1}", "obstacle", x0, x0 + 1.2, lo - 0.01, hi + 0.01)
             for i, x0 in enumerate((12.8, 11.5, 10.2)[:n])]
    key_boxes = [(0.8, 2.2, 0.8, 2.8), (0.8, 2.2, 7.2, 9.0), (5.6, 7.2, 7.6, 9.0)]
    keys = []
    for i in range(n):
        x0, x1, y0, y1 = key_boxes[i]
        x, y = _u(rng, x0, x1 - 1), _u(rng, y0, y1 - 1)
        keys.append(_box(f"key{i + 1}", "target", x, x + 1, y, y + 1))
    gh = min(0.9, (hi - lo) / 2 - 0.1)
    goal = _box("goal", "target", 14.1, 14.9, (lo + hi) / 2 - gh, (lo + hi) / 2 + gh)
    start = (_u(rng, 5.6, 6.6), _u(rng, 0.7, 1.5))
    entrance = (8.0, (lo + hi) / 2)
    length = min(
        sum(_dist(a, b) for a, b in itertools.pairwise(
            [start, *(keys[i].center for i in order), entrance, goal.center]))
        for order in itertools.permutations(range(n)))
    u_max, v_max = 0.5, 2.0
    T = deadline(length, v_max, u_max, "double_integrator", n + 1, _u(rng, 1.3, 1.6))
    body = " & ".join(f"!door{i + 1} U[0, {T}] key{i + 1}" for i in range(n))
    body += f" & F[0, {T}] goal & G[0, {T}] (" + " & ".join(f"!{w.name}" for w in walls) + ")"
    return Layout((goal, *keys, *walls, *doors), _box("workspace", "", 0, 15, 0, 10), start,
                  body, T, "double_integrator", u_max, v_max,
                  f"visit {n} key(s) before their doors, then reach the goal behind the"
                  " doors, avoiding five walls (stlpy DoorPuzzle)", milp_time_limit=60.0)


def layout_corridor(rng: np.random.Generator) -> Layout:
    """An L-shaped corridor: a first leg of 8-14 m, a right-angle bend, a second leg of
    4-9 m, width 0.9-2 m; the goal at the far end."""
    system = _system(rng, True)
    l1, l2, w = _u(rng, 8, 14), _u(rng, 4, 9), _u(rng, 0.9, 2.0)
    # free space: the workspace [-1, l1 + w/2] x [-w/2, l2 + 1] minus the inner block
    ws = _box("workspace", "", -1, l1 + w / 2, -w / 2, l2 + 1)
    block = _box("block", "obstacle", -1.01, l1 - w / 2, w / 2, l2 + 1.01)
    g = min(0.8, 0.8 * w)
    goal = Box("goal", "target", (l1, l2 + 1 - g / 2 - 0.05), (g / 2 * 0.9, g / 2))
    start = (-0.5, _u(rng, -w / 4, w / 4))
    u_max, v_max = _u(rng, 0.4, 1.0), _u(rng, 0.7, 1.5)
    length = (l1 - start[0]) + (goal.center[1])
    T = deadline(length, v_max, u_max, system, 1, _u(rng, 1.3, 1.6))
    return Layout((goal, block), ws, start, f"F[0, {T}] goal & G[0, {T}] !block", T, system,
                  u_max, v_max, f"follow a corridor {w:.2f} m wide round a right-angle bend"
                  f" ({l1:.1f} m then {l2:.1f} m) to the goal")


def layout_maze_lite(rng: np.random.Generator) -> Layout:
    """2-3 walls across a 12 x 10 m room, each leaving a gap of 1.5-2.5 m at alternating
    ends: the path zigzags from the west side to a goal on the east side."""
    system = _system(rng, True)
    n = int(rng.integers(2, 4))
    xs = np.linspace(3.0, 9.0, n) + rng.uniform(-0.5, 0.5, n)
    walls, waypoints = [], []
    first_top = bool(rng.random() < 0.5)
    for i, x in enumerate(xs):
        gap, th = _u(rng, 1.5, 2.5), _u(rng, 0.3, 0.5)
        gap_top = first_top if i % 2 == 0 else not first_top
        if gap_top:
            walls.append(_box(f"wall{i + 1}", "obstacle", x - th / 2, x + th / 2, -0.01,
                              10 - gap))
            waypoints.append((float(x), 10 - gap / 2))
        else:
            walls.append(_box(f"wall{i + 1}", "obstacle", x - th / 2, x + th / 2, gap,
                              10.01))
            waypoints.append((float(x), gap / 2))
    start = (_u(rng, 0.7, 1.8), _u(rng, 1, 9))
    goal = Box("goal", "target", (_u(rng, 10.6, 11.3), _u(rng, 1, 9)), (0.5, 0.5))
    length = sum(_dist(a, b) for a, b in itertools.pairwise([start, *waypoints, goal.center]))
    u_max, v_max = _u(rng, 0.4, 1.0), _u(rng, 0.7, 1.5)
    T = deadline(length, v_max, u_max, system, n, _u(rng, 1.3, 1.6))
    body = f"F[0, {T}] goal & G[0, {T}] (" + " & ".join(f"!{w.name}" for w in walls) + ")"
    return Layout((goal, *walls), _box("workspace", "", 0, 12, 0, 10), start, body, T, system,
                  u_max, v_max, f"go round {n} walls with gaps at alternating ends to the"
                  " goal")


def layout_cluttered_start(rng: np.random.Generator) -> Layout:
    """3-6 obstacles (boxes of 0.6-1.4 m, or discs) 1-3 m from the start, gaps >= 0.6 m;
    the goal 7-10 m away in a random direction."""
    system = _system(rng, True)
    start = (0.0, 0.0)
    obstacles: list[Shape] = []
    n = int(rng.integers(3, 7))
    tries = 0
    while len(obstacles) < n and tries < 500:
        tries += 1
        r, a = _u(rng, 1.0, 3.0), _u(rng, 0, 2 * math.pi)
        c = (r * math.cos(a), r * math.sin(a))
        name = f"obs{len(obstacles) + 1}"
        ob: Shape
        if rng.random() < 0.5:
            ob = Box(name, "obstacle", c, (_u(rng, 0.3, 0.7), _u(rng, 0.3, 0.7)),
                     _u(rng, 0, math.pi))
        else:
            ob = Disc(name, "obstacle", c, _u(rng, 0.3, 0.7))
        if not ob.contains(start, 0.5) and not _overlaps(ob, obstacles, 0.6):
            obstacles.append(ob)
    a = _u(rng, 0, 2 * math.pi)
    gd = _u(rng, 7, 10)
    goal = Box("goal", "target", (gd * math.cos(a), gd * math.sin(a)), (0.5, 0.5))
    u_max, v_max = _u(rng, 0.4, 1.0), _u(rng, 0.7, 1.5)
    T = deadline(1.2 * gd, v_max, u_max, system, 1, _u(rng, 1.3, 1.6))
    body = f"F[0, {T}] goal & G[0, {T}] (" + " & ".join(f"!{o.name}" for o in obstacles) + ")"
    return Layout((goal, *obstacles), _box("workspace", "", -11, 11, -11, 11), start, body, T,
                  system, u_max, v_max, f"leave a start surrounded by {len(obstacles)}"
                  " obstacles for a goal 7-10 m away")


#: family name -> layout rule.
LAYOUTS = {
    "reach-avoid": layout_reach_avoid,
    "multitarget": layout_multitarget,
    "narrow-passage": layout_narrow_passage,
    "either-or": layout_either_or,
    "door-puzzle": layout_door_puzzle,
    "corridor": layout_corridor,
    "maze-lite": layout_maze_lite,
    "cluttered-start": layout_cluttered_start,
}
