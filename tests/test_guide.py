"""The geodesic guide (stlcontrol.control.guide): routes round obstacles, symmetric under a
mirror, scale-free, honest about unreachable targets, straight where nothing is in the way.

Every expected value comes from the layout's geometry (corners, centres, the cell size), not
from the guide's own output.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from stlcontrol.control.guide import (
    GuideConfig,
    build_guide,
    guide_for_tasks,
    position_only_rows,
)
from stlcontrol.control.terms import build_terms
from stlcontrol.dynamics import make_system
from stlcontrol.errors import ConfigError, ControllerError
from stlcontrol.problems import Box, Transform, instance
from stlcontrol.stl.decompose import decompose
from stlcontrol.stl.parser import parse

# A U-shaped wall whose pocket opens towards the start (the mouth at x = 4): the straight
# pull from the start runs into the pocket and parks against its back (x = 6).
U_SPEC = """
let goal = x >= {gx0} & x <= {gx1} & y >= {gy0} & y <= {gy1};
let back = x >= {bx0} & x <= {bx1} & y >= {ay0} & y <= {ay1};
let top = x >= {ax0} & x <= {bx1} & y >= {ty0} & y <= {ay1};
let bottom = x >= {ax0} & x <= {bx1} & y >= {ay0} & y <= {by1};
let ws = x >= {wx0} & x <= {wx1} & y >= {wy0} & y <= {wy1};
F[0, 30] goal & G[0, 30] (!back & !top & !bottom) & G[0, 30] ws
"""
U_BASE = dict(gx0=9.0, gx1=10.0, gy0=-0.5, gy1=0.5, bx0=6.0, bx1=6.4, ax0=4.0,
              ay0=-2.0, ay1=2.0, ty0=1.6, by1=-1.6, wx0=-1.0, wx1=11.0, wy0=-5.0, wy1=5.0)
U_START = (1.0, 0.3)
U_L = 0.5  # the goal box's half side


def _u_spec(scale: float = 1.0, mirror: bool = False) -> str:
    vals = {k: v * scale for k, v in U_BASE.items()}
    if mirror:  # x -> -x: every x bound swaps with its negative
        for a, b in (("gx0", "gx1"), ("bx0", "bx1"), ("wx0", "wx1")):
            vals[a], vals[b] = -vals[b], -vals[a]
        vals["ax0"] = -vals["ax0"]
        text = U_SPEC.replace("x >= {ax0} & x <= {bx1}", "x >= {bx0} & x <= {ax0}")
        return text.format(**vals)
    return U_SPEC.format(**vals)


def _single():
    return make_system("single_integrator", n=2)


def _guide(spec: str, start, l, system=None, target=0, config=None):
    system = _single() if system is None else system
    dec = decompose(parse(spec, signals=set(system.state_names), aliases=dict(system.aliases)))
    return guide_for_tasks(system, dec.always, dec.eventually[target], start, l,
                           config=config)


@pytest.fixture(scope="module")
def u_guide():
    return _guide(_u_spec(), U_START, U_L)


def _in_pocket(p) -> bool:
    return 4.0 < p[0] < 6.0 and abs(p[1]) < 1.6


# ------------------------------------------------------------------ the U-shaped wall

def test_the_route_goes_round_the_u_wall(u_guide):
    g = u_guide
    assert g.reachable, g.message
    # the shortest way round is over a corner of the U's outline (4, 2) and (6.4, 2) (the
    # start is above the axis), and the route keeps the clearance c from it
    top = (math.dist(U_START, (4.0, 2.0)) + 2.4 + math.dist((6.4, 2.0), (9.0, 0.5)))
    assert top <= g.start_distance <= top + 2 * math.pi * g.clearance + 4 * g.h
    assert g.detour(U_START) > 1.1
    assert not g.straight_is_free(U_START)
    path = g.descent_path(U_START)
    assert g.distance(path[-1]) <= 0.01 * g.h  # it ends in the goal
    assert not any(_in_pocket(q) for q in path)
    assert all(abs(q[1]) >= 2.0 for q in path if 4.0 <= q[0] <= 6.4)  # over the wall's end


def test_a_waypoint_in_the_pocket_leads_out_of_its_mouth(u_guide):
    g = u_guide
    for p in ((5.5, 0.2), (5.0, -0.5), (4.5, 1.0)):
        for lookahead in (0.5, 1.0):
            w = g.waypoint(p, lookahead)
            assert w[0] < p[0]  # towards the mouth at x = 4, not deeper into the pocket
            assert g.distance(w) < g.distance(p)
        # the direction points out of the pocket too
        assert g.direction(p)[0] < 0
    w = g.waypoint(U_START, 2.0)
    assert not _in_pocket(w) and w[1] > 0.3  # leaves the axis towards the top corner


def test_the_waypoint_follows_the_descent_path(u_guide):
    g = u_guide
    path = g.descent_path(U_START, step=0.1 * g.h)
    arc = np.r_[0.0, np.cumsum(np.hypot(*np.diff(path, axis=0).T))]
    for lookahead in (0.3, 1.0, 3.0, 6.0):
        on_path = path[min(np.searchsorted(arc, lookahead), len(path) - 1)]
        assert math.dist(g.waypoint(U_START, lookahead), on_path) <= g.h
    # past the goal the waypoint stops in it
    assert g.distance(g.waypoint(U_START, 10 * g.start_distance)) <= g.h


def test_a_mirrored_layout_gives_the_mirrored_waypoint(u_guide):
    g, m = u_guide, _guide(_u_spec(mirror=True), (-U_START[0], U_START[1]), U_L)
    assert m.shape == g.shape and m.h == pytest.approx(g.h, rel=1e-12)
    rng = np.random.default_rng(7)
    points = [U_START, (5.5, 0.2), (5.0, -0.5), (2.0, 3.5), (8.0, -3.0)]
    points += [tuple(rng.uniform((-0.5, -4.5), (10.5, 4.5))) for _ in range(20)]
    for p in points:
        q = (-p[0], p[1])
        assert m.distance(q) == pytest.approx(g.distance(p), rel=1e-9, abs=1e-9 * g.h)
        for lookahead in (0.5, 2.0):
            w, wm = g.waypoint(p, lookahead), m.waypoint(q, lookahead)
            assert math.dist((-w[0], w[1]), wm) <= g.h


@pytest.mark.parametrize("scale", [100.0, 0.01])
def test_scaling_every_length_scales_the_distances(u_guide, scale):
    g = u_guide
    s = _guide(_u_spec(scale), (U_START[0] * scale, U_START[1] * scale), U_L * scale)
    assert s.shape == g.shape
    assert s.h == pytest.approx(scale * g.h, rel=1e-9)
    rng = np.random.default_rng(3)
    points = [U_START, (5.5, 0.2)] + [tuple(rng.uniform((-0.5, -4.5), (10.5, 4.5)))
                                      for _ in range(20)]
    for p in points:
        q = (p[0] * scale, p[1] * scale)
        # relative 1e-6 of the cell: round-off only, the grids are the same
        assert abs(s.distance(q) - scale * g.distance(p)) <= 1e-6 * s.h
        # the waypoint chains jumps of fixed lengths: a lookahead equal to a sum of them up
        # to round-off may chain them differently, by a small fraction of a cell (measured:
    # 1 % of a cell)
        w = s.waypoint(q, 1.0 * scale) / scale
        assert math.dist(w, g.waypoint(p, 1.0)) <= 0.05 * g.h


# ------------------------------------------------------------------ reachability

CLOSED = """
let goal = norm([x, y] - [8, 0]) <= 0.5;
let ring = x >= 6.5 & x <= 9.5 & y >= -1.5 & y <= 1.5;
let hole = x >= 6.8 & x <= 9.2 & y >= -1.2 & y <= 1.2;
let ws = x >= -1 & x <= 11 & y >= -5 & y <= 5;
F[0, 30] goal & G[0, 30] (hole | !ring) & G[0, 30] ws
"""


def test_a_goal_behind_a_closed_wall_is_reported_unreachable():
    g = _guide(CLOSED, (1.0, 0.0), 0.5)
    assert not g.reachable and g.status == "unreachable"
    assert "cannot be reached" in g.message
    # the queries answer, they do not raise
    assert math.isinf(g.distance((1.0, 0.0))) and math.isinf(g.detour((1.0, 0.0)))
    assert np.array_equal(g.direction((1.0, 0.0)), np.zeros(2))
    assert np.array_equal(g.waypoint((1.0, 0.0), 1.0), np.array([1.0, 0.0]))
    # inside the ring the goal is reachable
    assert math.dist(g.waypoint((7.1, 0.9), 5.0), (8.0, 0.0)) <= 0.5 + g.h


def test_a_target_outside_the_workspace_has_no_goal_nodes():
    spec = ("let goal = norm([x, y] - [20, 0]) <= 0.5;\n"
            "F[0, 9] goal & G[0, 9] (x >= 0 & x <= 10 & y >= 0 & y <= 10)")
    g = _guide(spec, (1.0, 1.0), 0.5)
    assert g.status == "no_goal" and not g.reachable
    assert math.isinf(g.distance((1.0, 1.0)))


# ------------------------------------------------------------------ no obstacles

@pytest.mark.parametrize("workspace", [True, False])
def test_with_no_obstacles_the_direction_is_the_straight_one(workspace):
    centre = np.array([6.0, 2.0])
    spec = "let goal = norm([x, y] - [6, 2]) <= 0.5;\nF[0, 9] goal"
    if workspace:
        spec += " & G[0, 9] (x >= -5 & x <= 10 & y >= -5 & y <= 8)"
    g = _guide(spec, (-3.0, -3.0), 0.5)
    assert g.reachable
    rng = np.random.default_rng(11)
    worst = 0.0
    # inside the grid's box (beyond it a distance is the way to its edge plus the edge's)
    box_lo, box_hi = g.origin, g.origin + g.h * (np.array(g.shape) - 1)
    for _ in range(200):
        p = rng.uniform(np.maximum((-4.0, -4.0), box_lo), np.minimum((9.0, 7.0), box_hi))
        r = np.linalg.norm(centre - p)
        if r < 0.5 + 5 * g.h:
            continue
        d = g.direction(p)
        cosine = float(d @ (centre - p) / r)
        worst = max(worst, math.degrees(math.acos(min(1.0, cosine))))
        # the first-order scheme: within a cell and 1 % of the straight distance
        assert abs(g.distance(p) - (r - 0.5)) <= g.h + 0.01 * r
        assert g.straight_is_free(p) and g.detour(p) == pytest.approx(1.0, abs=1e-9)
        # a lookahead of 1, or to the goal's boundary when that is nearer
        ahead = min(1.0, r - 0.5)
        assert math.dist(g.waypoint(p, 1.0), p + ahead * (centre - p) / r) <= g.h
    assert worst <= 3.0  # degrees: the first-order eikonal scheme's direction error


# ------------------------------------------------------------------ rows and arguments

def test_the_rows_are_chosen_by_their_dependence_not_their_names():
    system = make_system("double_integrator", dim=2)
    spec = ("let wall = vx <= 1 & vx >= -1;\nlet speed_ok = !(x >= 1 & x <= 2 & y >= 1"
            " & y <= 2);\nlet both = x + vx <= 5;\nF[0, 9] (x >= 8) & G[0, 9] wall"
            " & G[0, 9] speed_ok & G[0, 9] both")
    dec = decompose(parse(spec, signals=set(system.state_names),
                          aliases=dict(system.aliases)))
    terms = build_terms(dec.always, system, "always")
    rows = position_only_rows(terms, [0, 1])
    names = [terms.tasks[terms.task_of_term[j]].name for j in rows]
    assert names == ["speed_ok"]  # the obstacle, named like a speed box; not `both`


def test_bad_arguments_are_refused():
    system = make_system("single_integrator", n=3)
    dec = decompose(parse("F[0, 5] (x >= 1) & G[0, 5] (y <= 2)",
                          signals=set(system.state_names)))
    always = build_terms(dec.always, system, "a")
    target = build_terms(dec.eventually, system, "t")
    with pytest.raises(ControllerError, match="planar"):
        build_guide([0, 1, 2], always, target, (0, 0), 1.0)
    with pytest.raises(ControllerError, match="length_scale"):
        build_guide([0, 1], always, target, (0, 0), -1.0)
    with pytest.raises(ControllerError, match="start"):
        build_guide([0, 1], always, target, (0, math.nan), 1.0)
    with pytest.raises(ConfigError, match="clearance"):
        GuideConfig(clearance=0.0)
    with pytest.raises(ConfigError, match="max_cells"):
        GuideConfig(max_cells=3)


def test_the_cap_coarsens_the_grid_and_says_so():
    g = _guide(_u_spec(), U_START, U_L, config=GuideConfig(max_cells=2000))
    assert g.capped and g.cells <= 2000 and "capped" in g.message
    assert g.h > 0.5 * 0.2 * U_L  # coarser than the uncapped c / 2


# ------------------------------------------------------------------ generated instances

def _inner(inst, names) -> float:
    return min(min(s.half) for s in inst.shapes if s.name in names and isinstance(s, Box))


def _check_descent(inst, always, target, l):
    sc = inst.scenario
    system = sc.system()
    start = np.asarray(sc.x0[:2])
    g = guide_for_tasks(system, always, target, start, l)
    assert g.reachable, g.message
    path = g.descent_path(start)
    assert g.distance(path[-1]) <= 0.01 * g.h
    # the path stays out of every obstacle (exact robustness of the position rows >= 0)
    terms = build_terms(tuple(always), system, "check")
    rows = list(position_only_rows(terms, [0, 1]))
    x = np.zeros(system.n)
    worst = math.inf
    for q in path:
        x[:2] = q
        worst = min(worst, float(np.min(terms.rho_values(x)[rows])))
    assert worst >= 0.0, f"{inst.name}: the descent enters an obstacle by {-worst:.3g}"
    # and ends in the target
    tgt = build_terms((target,), system, "goal")
    x[:2] = path[-1]
    assert float(np.min(tgt.rho_values(x))) >= -g.h
    return g


@pytest.mark.parametrize("mirror", [False, True])
@pytest.mark.parametrize("seed", [0, 1])
def test_narrow_passage_instances(seed, mirror):
    tf = Transform(angle=0.7 + seed, mirror=mirror, scale_exp=0.5 - seed, offset=(1.0, -2.0))
    inst = instance("narrow-passage", seed, transform=tf)
    dec = decompose(inst.scenario.formula())
    l = _inner(inst, ("goal1", "goal2"))
    _check_descent(inst, dec.always, dec.eventually[0], l)


@pytest.mark.parametrize("mirror", [False, True])
@pytest.mark.parametrize("seed", [0, 2])
def test_door_puzzle_instances(seed, mirror):
    tf = Transform(angle=2.0 + seed, mirror=mirror, scale_exp=-0.3 * seed, offset=(0.0, 3.0))
    inst = instance("door-puzzle", seed, transform=tf)
    dec = decompose(inst.scenario.formula())
    keys = [t for t in dec.eventually if t.name.startswith("key")]
    goal = next(t for t in dec.eventually if t.name == "goal")
    l = _inner(inst, [t.name for t in (*keys, goal)])
    walls = [t for t in dec.always if t.origin == "always"]
    # the doors open: the goal at the end of the corridor
    _check_descent(inst, walls, goal, l)
    # the doors shut: the first key, round them
    _check_descent(inst, dec.always, keys[0], l)
