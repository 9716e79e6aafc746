"""The decentralised team controller in closed loop: the shipped team scenarios are solved
(every task's robustness >= 0, no pair closer than the separation, also between samples,
no solver failure), and the tie-break is what resolves the symmetric swap."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stlcontrol.scenario import read_scenario_table
from stlcontrol.stl.semantics import robustness
from stlcontrol.team import (
    build_team_controller,
    load_team_scenario,
    parse_team_scenario,
    simulate_team,
)
from stlcontrol.team.scenario import team_scenario_path


def _fine_min_distance(res, sub: int = 50) -> float:
    """Least pairwise distance on the exact trajectory sampled ``sub`` times per step."""
    X, U, dt = res.states, res.inputs, res.scenario.dt
    P, V = X[:, :, :2], X[:, :, 2:]
    s = np.linspace(0, dt, sub + 1)
    N = P.shape[1]
    iu = np.triu_indices(N, 1)
    best = np.inf
    for k in range(len(U)):
        Pk = P[k][:, None] + V[k][:, None] * s[None, :, None] + \
            0.5 * U[k][:, None] * s[None, :, None] ** 2
        D = np.linalg.norm(Pk[:, None] - Pk[None], axis=3)[iu]
        best = min(best, float(D.min()))
    return best


@pytest.mark.parametrize("name", ["team-swap-16", "team-rendezvous-4", "team-cover-8"])
def test_shipped_team_scenarios_are_solved(name):
    scen = load_team_scenario(name)
    res = simulate_team(scen, build_team_controller(scen))
    d = scen.separation
    # verdicts recomputed here from the trajectory, not read from the result
    for i, a in enumerate(scen.team.agents):
        trace = {s: res.states[:, i, j] for j, s in enumerate(a.system.state_names)}
        assert robustness(scen.agent_specs[a.name], trace, scen.dt)[0] >= 0, a.name
    full = scen.team.trace(res.states)
    for p in scen.pair_tasks:
        assert robustness(p.formula, full, scen.dt)[0] >= 0, (p.a, p.b)
    for c in scen.cover_tasks:
        assert robustness(c.formula, full, scen.dt)[0] >= 0, c.point
    assert _fine_min_distance(res) >= d
    assert res.sep.min_between >= d and res.collisions == 0
    assert res.solver_failures == 0
    # the input box is kept
    u_max = np.array(scen.team.agents[0].system.u_max)
    assert np.all(np.abs(res.inputs) <= u_max + 1e-9)


def _swap(phase: float = 0.0, **team):
    data, _ = read_scenario_table(team_scenario_path("team-swap-16"))
    data = {**data, "team": {**data["team"], "phase": phase, **team}}
    return parse_team_scenario(data, "swap")


@pytest.mark.parametrize("count", [2])
def test_without_the_tie_break_an_exactly_symmetric_swap_deadlocks(count):
    # Agents on the axes (exact coordinates) swap through the centre: every row of every
    # filter is along the line of approach, so without the tie-break no input leaves it.
    DI = {"kind": "double_integrator", "dim": 2, "u_max": 1.0}
    starts = [[-6.0, 0.0], [6.0, 0.0], [0.0, -6.0], [0.0, 6.0]][:count]
    data = {"team": {"separation": 0.5},
            "agents": [{"name": f"r{i + 1}", "system": DI, "start": p,
                        "goal": [-p[0], -p[1]]} for i, p in enumerate(starts)],
            "simulation": {"t_final": 30.0, "dt": 0.1},
            "spec": {"each": "F[0, 25] G[0, 3] norm(p - {goal}) <= 0.4"}}
    scen = parse_team_scenario(data, "symmetric")
    res = simulate_team(scen, build_team_controller(scen, tie_break=0.0))
    assert not any(t["satisfied"] for t in res.tasks)
    assert res.collisions == 0  # the barriers still hold: a deadlock, not a crash
    res = simulate_team(scen, build_team_controller(scen))
    assert res.satisfied and res.solver_failures == 0


@pytest.mark.parametrize("phase", [0.3, 1.0, math.pi / 5])
def test_the_swap_is_solved_in_any_orientation(phase):
    scen = _swap(phase)
    res = simulate_team(scen, build_team_controller(scen))
    assert res.satisfied and res.solver_failures == 0
    assert _fine_min_distance(res) >= scen.separation


def test_the_tie_break_turns_the_same_way_in_every_orientation():
    # The rule is a rotation of the commanded velocity: rotating the whole scene rotates
    # the turned command by the same angle (a right-hand rule has no preferred axis).
    scen = _swap()
    ctrl = build_team_controller(scen)
    rng = np.random.default_rng(1)
    P = rng.uniform(-1, 1, size=(6, 2))
    goal = rng.uniform(-8, 8, size=(6, 2))
    E = goal - P
    dist = np.linalg.norm(E, axis=1)
    direction = E / dist[:, None]
    Vdes = direction * 1.3
    pairs = np.array([(i, j) for i in range(6) for j in range(i + 1, 6)])
    parked = np.zeros(6, dtype=bool)
    base = ctrl._tie_break(P, Vdes, direction, dist, pairs, 10.0, parked)
    assert not np.allclose(base, Vdes)  # some agent turned
    for ang in (0.4, 2.0, -1.1):
        R = np.array([[math.cos(ang), -math.sin(ang)], [math.sin(ang), math.cos(ang)]])
        out = ctrl._tie_break(P @ R.T, Vdes @ R.T, direction @ R.T, dist, pairs, 10.0, parked)
        assert np.allclose(out, base @ R.T)
    # clockwise: the turned command has a component to the right of the direction
    turned = ~np.all(np.isclose(base, Vdes), axis=1)
    right = np.column_stack([direction[:, 1], -direction[:, 0]])
    assert np.all(np.einsum("ij,ij->i", base[turned], right[turned]) > 0)


@pytest.mark.parametrize("family", ["cover", "seq", "branch", "loop", "rendezvous"])
def test_random_team_instances_parse_and_are_solved_at_small_n(family):
    from stlcontrol.team.problems import team_instance

    table = team_instance(family, 4, 0)   # a tuning seed
    assert team_instance(family, 4, 0) == table  # the same triple gives the same table
    scen = parse_team_scenario(table, table["name"])
    res = simulate_team(scen, build_team_controller(scen))
    assert res.satisfied and res.solver_failures == 0
    assert _fine_min_distance(res) >= scen.separation


def _fine_min_distance_unicycle(res, sub: int = 50) -> float:
    """Least pairwise distance of a unicycle team on its exact arcs, ``sub`` times a step
    (the arcs written out here, not the simulator's step function)."""
    X, U, dt = res.states, res.inputs, res.scenario.dt
    s = np.linspace(0, dt, sub + 1)[None, :]
    iu = np.triu_indices(X.shape[1], 1)
    best = np.inf
    for k in range(len(U)):
        x, y, th = (X[k, :, i][:, None] for i in range(3))
        v, w = U[k, :, 0][:, None], U[k, :, 1][:, None]
        turning = np.abs(w) > 1e-12
        wsafe = np.where(turning, w, 1.0)
        px = np.where(turning, x + v / wsafe * (np.sin(th + w * s) - np.sin(th)),
                      x + v * s * np.cos(th))
        py = np.where(turning, y - v / wsafe * (np.cos(th + w * s) - np.cos(th)),
                      y + v * s * np.sin(th))
        Pk = np.stack([px, py], axis=2)                       # (N, sub+1, 2)
        D = np.linalg.norm(Pk[:, None] - Pk[None], axis=3)[iu]
        best = min(best, float(D.min()))
    return best


@pytest.mark.parametrize("family", ["cover", "seq", "branch", "loop", "rendezvous"])
def test_unicycle_teams_are_solved_without_a_collision_between_samples(family):
    from stlcontrol.team.problems import team_instance

    table = team_instance(family, 8, 1, model="unicycle")   # a tuning seed
    scen = parse_team_scenario(table, table["name"])
    assert all(a.system.name == "unicycle" for a in scen.team.agents)
    res = simulate_team(scen, build_team_controller(scen))
    assert res.solver_failures == 0
    assert res.satisfied, [t["task"] for t in res.tasks if not t["satisfied"]]
    fine = _fine_min_distance_unicycle(res)
    assert fine >= scen.separation
    # the reported between-sample minimum is the sampled arcs' (20 sub-steps): within the
    # distance the two agents cover in one of them
    v_max = float(scen.team.agents[0].system.u_max[0])
    assert res.sep.min_between >= fine - 1e-9
    assert res.sep.min_between <= fine + 2 * v_max * scen.dt / 20
    assert res.sep.min_between <= res.sep.min_samples + 1e-12
    u_max = np.array(scen.team.agents[0].system.u_max)
    assert np.all(np.abs(res.inputs) <= u_max + 1e-9)


def test_the_unicycle_filter_turns_a_unicycle_that_faces_its_neighbour():
    # a heads at -0.6 rad (the tie-break's turn of its way to the goal on the x axis) and
    # b's look-ahead point is 0.3 rad off that heading, exactly at the barrier's edge
    # (|q_a - q_b| = d_q): the row is then almost all on a's speed v. Projected in
    # (v, omega), a would stop (its nominal omega is ~0); projected in the look-ahead
    # point's velocity, the sideways part of the nominal is kept, which is a turn.
    UNI = {"kind": "unicycle", "v_max": 1.0, "omega_max": 2.0}
    heading = -0.6
    data = {"team": {"separation": 0.5},
            "agents": [{"name": "a", "system": UNI, "x0": [0.0, 0.0, heading],
                        "goal": [8.0, 0.0]},
                       {"name": "b", "system": UNI, "x0": [0.0, -5.0, 0.0],
                        "goal": [0.0, -5.0]}],
            "simulation": {"t_final": 20.0, "dt": 0.1},
            "spec": {"each": "F[0, 18] norm(p - {goal}) <= 0.4"}}
    scen = parse_team_scenario(data, "facing")
    ctrl = build_team_controller(scen)
    ell, d_q = ctrl.ell, ctrl.d_q
    q_a = ell * np.array([math.cos(heading), math.sin(heading)])
    q_b = q_a + d_q * np.array([math.cos(heading + 0.3), math.sin(heading + 0.3)])
    X = np.array([[0.0, 0.0, heading], [q_b[0] - ell, q_b[1], 0.0]])
    U = ctrl(0.0, X)
    assert U[0, 1] < -1.0                 # a turns (clockwise, away from b) ...
    dq = q_a - q_b                        # ... and its look-ahead point does not close in
    w = np.array([math.cos(heading) * U[0, 0] - ell * math.sin(heading) * U[0, 1],
                  math.sin(heading) * U[0, 0] + ell * math.cos(heading) * U[0, 1]])
    assert dq @ w >= -1e-9


@pytest.mark.parametrize("phase", [0.0, 0.3])
def test_the_unicycle_swap_is_solved(phase):
    # 16 unicycles swap through the centre; at phase 0.3 with the points' old gain
    # (point_gamma 0.25) and without backing off (patience = 0) they lock in a ring there,
    # which this test also checks; the default gain (0.5) alone flows through it
    uni = {"kind": "unicycle", "v_max": 1.0, "omega_max": 2.0}
    scen = _swap(phase, system=uni)
    res = simulate_team(scen, build_team_controller(scen))
    assert res.satisfied and res.solver_failures == 0
    assert _fine_min_distance_unicycle(res) >= scen.separation
    if phase == 0.3:
        res = simulate_team(scen, build_team_controller(scen, patience=0.0,
                                                        point_gamma=0.25))
        assert not res.satisfied
        assert res.collisions == 0  # a deadlock, not a crash
        res = simulate_team(scen, build_team_controller(scen, patience=0.0))
        assert res.satisfied and res.collisions == 0


@pytest.mark.parametrize("value", [0.0, -0.5, 1.5, True, float("nan")])
def test_point_gamma_is_checked(value):
    from stlcontrol.team import TeamError
    from stlcontrol.team.controller import TeamConfig
    with pytest.raises(TeamError, match="point_gamma"):
        TeamConfig(point_gamma=value)
