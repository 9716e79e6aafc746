"""``[controller] nominal = "program"``: per-agent step programs on the SQP path
(stlcontrol.team.program). The stage-0 pair row is the safety filter's row, one program
serves the team, the team packing equals the problem's own, and in closed loop the shipped
scenarios are solved with the separation kept between samples (checked on the trajectory)."""

from __future__ import annotations

import numpy as np
import pytest

from stlcontrol.stl.semantics import robustness
from stlcontrol.team import (
    build_team_controller,
    load_team_scenario,
    parse_team_scenario,
    simulate_team,
)
from stlcontrol.team.controller import TeamConfig
from stlcontrol.team.model import TeamError
from stlcontrol.team.problems import team_instance

PROGRAM = {"nominal": "program", "program_codegen": False}


def _fine_min_distance(res, sub: int = 50) -> float:
    """Least pairwise distance on the exact trajectory (constant input over each step),
    sampled ``sub`` times per step: written out here, not the library's exact minimum."""
    X, U, dt = res.states, res.inputs, res.scenario.dt
    P, V = X[:, :, :2], X[:, :, 2:]
    s = np.linspace(0, dt, sub + 1)
    iu = np.triu_indices(P.shape[1], 1)
    best = np.inf
    for k in range(len(U)):
        Pk = P[k][:, None] + V[k][:, None] * s[None, :, None] + \
            0.5 * U[k][:, None] * s[None, :, None] ** 2
        D = np.linalg.norm(Pk[:, None] - Pk[None], axis=3)[iu]
        best = min(best, float(D.min()))
    return best


@pytest.mark.parametrize(("key", "value", "message"), [
    ("nominal", "programme", "nominal = 'programme' is not 'filter' or 'program'"),
    ("program_slots", 0, "program_slots = 0 must be a positive integer"),
    ("program_horizon", 2.5, "program_horizon = 2.5 must be a positive integer"),
    ("program_iterations", True, "program_iterations = True must be a positive integer"),
    ("program_tangent", -1.0, "program_tangent = -1.0 must be a number >= 0"),
    ("program_codegen", "later", "program_codegen = 'later' is not true, false or 'wait'"),
])
def test_bad_program_settings_name_the_key_and_the_value(key, value, message):
    with pytest.raises(TeamError, match=message):
        TeamConfig(**{key: value})


def test_a_scenario_file_sets_the_nominal_and_a_bad_value_names_the_key():
    table = team_instance("cover", 4, 0)
    scen = parse_team_scenario({**table, "controller": {"nominal": "program"}}, "t")
    assert scen.config().nominal == "program"
    with pytest.raises(TeamError, match=r"t: \[controller\]: nominal = 'mpc' is not"):
        parse_team_scenario({**table, "controller": {"nominal": "mpc"}}, "t")


def test_unicycles_are_refused_with_the_setting_named():
    table = team_instance("cover", 4, 0, model="unicycle")
    scen = parse_team_scenario(table, table["name"])
    with pytest.raises(TeamError, match="nominal = 'program' drives planar double integrators"):
        build_team_controller(scen, **PROGRAM)


def _controller():
    return build_team_controller(load_team_scenario("team-swap-16"), **PROGRAM)


def test_the_first_stage_pair_row_is_the_filter_row():
    # the program's row function against the filter's rows (TeamController._rows), both
    # sides of every pair, at random states and inputs
    ctrl = _controller()
    prog = ctrl.program
    fn = prog.problem.extra_rows.fn
    rng = np.random.default_rng(3)
    for _ in range(20):
        P = rng.uniform(-2, 2, size=(3, 2))
        V = rng.normal(size=(3, 2))
        if np.min(np.linalg.norm(P[:, None] - P[None], axis=2)[np.triu_indices(3, 1)]) < 0.7:
            continue  # the filter's row is smoothed within 1e-3 D of the boundary
        pairs = np.array([[0, 1], [0, 2], [1, 2]])
        shares = np.full(3, 0.5)
        ag, G, g = ctrl._rows(P, V, pairs)
        tgt = rng.uniform(-5, 5, size=(3, 2))   # any frame: the row does not depend on it
        table = prog.slot_table(P, V, tgt, pairs, shares, ctrl.d_safe, 2 * ctrl.alpha, [],
                                ctrl.alpha)
        for k in range(3):
            u = rng.uniform(-1, 1, size=2)
            x = np.concatenate([P[k] - tgt[k], V[k]])
            mine = sorted(float(fn(x, u, table[k][:, j], 0.0)) * ctrl.a
                          for j in range(prog.slots) if table[k][7, j] == 1.0)
            theirs = sorted(g[ag == k] - G[ag == k] @ u)
            assert len(mine) == 2
            np.testing.assert_allclose(mine, theirs, rtol=1e-9, atol=1e-9)


def test_the_team_packing_equals_the_problem_pack():
    ctrl = _controller()
    prog = ctrl.program
    rng = np.random.default_rng(0)
    N = 5
    X = rng.normal(size=(N, 4))
    tgt = rng.normal(size=(N, 2))
    active = np.array([True, False, True, True, False])
    table = rng.normal(size=(N, 8, prog.slots))
    tangent = rng.normal(size=(N, 2))
    tangent[2] = 0.0
    Pm = prog.pack_all(X, tgt, active, table, tangent, 0.7)
    for k, params in enumerate(prog.params(X, tgt, active, table, tangent, 0.7)):
        np.testing.assert_array_equal(Pm[k], prog.problem.pack(params))


def test_slots_take_the_nearest_neighbours_first():
    ctrl = _controller()
    prog = ctrl.program
    P = np.array([[0.0, 0.0], [3.0, 0.0], [1.0, 0.0], [0.0, 2.0]] + [[9.0, 9.0]] * 8)
    V = np.zeros_like(P)
    pairs = np.array([[0, j] for j in range(1, len(P))])
    table = prog.slot_table(P, V, np.zeros_like(P), pairs, np.full(len(pairs), 0.5),
                            ctrl.d_safe, 2 * ctrl.alpha, [], ctrl.alpha)
    on = table[0][7] == 1.0
    assert on.sum() == prog.slots < len(pairs)   # more neighbours than slots
    gaps = np.linalg.norm(table[0][0:2, on].T, axis=1)
    np.testing.assert_allclose(gaps[:3], [1.0, 2.0, 3.0])   # nearest first


@pytest.mark.parametrize("name", ["team-swap-16", "team-rendezvous-4", "team-cover-8"])
def test_shipped_team_scenarios_are_solved_by_the_programs(name):
    scen = load_team_scenario(name)
    ctrl = build_team_controller(scen, **PROGRAM)
    res = simulate_team(scen, ctrl)
    # verdicts recomputed from the trajectory
    for i, a in enumerate(scen.team.agents):
        trace = {s: res.states[:, i, j] for j, s in enumerate(a.system.state_names)}
        assert robustness(scen.agent_specs[a.name], trace, scen.dt)[0] >= 0, a.name
    full = scen.team.trace(res.states)
    for p in scen.pair_tasks:
        assert robustness(p.formula, full, scen.dt)[0] >= 0, (p.a, p.b)
    for c in scen.cover_tasks:
        assert robustness(c.formula, full, scen.dt)[0] >= 0, c.point
    assert _fine_min_distance(res) >= scen.separation
    assert res.solver_failures == 0
    u_max = np.array(scen.team.agents[0].system.u_max)
    assert np.all(np.abs(res.inputs) <= u_max + 1e-9)
    # every agent's input came from its program, every step; one program for the team
    N = len(scen.team)
    assert all(s.program_solves >= N for s in res.stats)
    assert len(ctrl.program.warm) == N
    assert res.controller_name == "team-decentralised-program"


def test_the_programs_drive_differently_from_the_filter_nominal():
    # the same scenario, the two nominals: the inputs differ (the program is not a relabel)
    scen = load_team_scenario("team-rendezvous-4")
    a = simulate_team(scen, build_team_controller(scen))
    b = simulate_team(scen, build_team_controller(scen, **PROGRAM))
    assert np.max(np.abs(a.inputs - b.inputs)) > 0.1


def test_neighbours_beyond_the_slots_are_held_by_the_filter():
    # one slot per agent: the filter projects whatever the program's input breaks of the
    # rows it left out, so the separation is still kept (checked between samples)
    scen = load_team_scenario("team-cover-8")
    res = simulate_team(scen, build_team_controller(scen, **PROGRAM, program_slots=1))
    assert sum(s.corrected for s in res.stats) > 0
    assert _fine_min_distance(res) >= scen.separation and res.collisions == 0


@pytest.mark.parametrize("family", ["cover", "seq", "branch", "loop", "rendezvous"])
def test_random_team_instances_are_solved_by_the_programs_at_small_n(family):
    # loop and branch send agents to regions that are not goals at load (recurrences,
    # branch options): the program's target task must be as small as those
    table = team_instance(family, 4, 0)   # a tuning seed
    scen = parse_team_scenario(table, table["name"])
    res = simulate_team(scen, build_team_controller(scen, **PROGRAM))
    for i, a in enumerate(scen.team.agents):
        trace = {s: res.states[:, i, j] for j, s in enumerate(a.system.state_names)}
        assert robustness(scen.agent_specs[a.name], trace, scen.dt)[0] >= 0, a.name
    full = scen.team.trace(res.states)
    for t in (*scen.pair_tasks, *scen.cover_tasks):
        assert robustness(t.formula, full, scen.dt)[0] >= 0
    assert res.solver_failures == 0
    assert _fine_min_distance(res) >= scen.separation


def _failing(backend, when):
    """Wrap ``backend.solve`` so that a solve from a start for which ``when(start)`` holds
    reports failure (its plan kept)."""
    from dataclasses import replace

    solve = backend.solve

    def patched(p, start=None):
        res = solve(p, start)
        return replace(res, success=False, status="forced") if when(start) else res
    backend.solve = patched


def test_a_failed_warm_step_is_solved_again_cold_and_not_counted_as_a_failure():
    scen = load_team_scenario("team-rendezvous-4")
    ctrl = build_team_controller(scen, **PROGRAM)
    _failing(ctrl.program.backend, lambda start: start is not None)
    X = np.array([a.x0 for a in scen.team.agents], float)
    for k in range(3):
        ctrl(k * scen.dt, X)
    st = ctrl.stats
    assert st[0].program_solves == 4                      # the first step is cold already
    assert all(s.program_solves == 8 for s in st[1:])     # every warm step retried cold
    assert all(s.failures == 0 for s in st)


def test_an_agent_whose_program_fails_brakes_and_counts_as_a_failure():
    scen = load_team_scenario("team-rendezvous-4")
    ctrl = build_team_controller(scen, **PROGRAM)
    _failing(ctrl.program.backend, lambda start: True)
    X = np.array([a.x0 for a in scen.team.agents], float)
    X[:, 2:] = [[0.3, 0.4], [0.0, -1.0], [0.0, 0.0], [-0.6, 0.8]]
    U = ctrl(0.0, X)
    assert ctrl.stats[-1].failures == 4
    a = float(scen.team.agents[0].system.u_max[0])
    V = X[:, 2:]
    for k in (0, 1, 3):   # at the bound, against the velocity
        np.testing.assert_allclose(U[k], -a * V[k] / np.linalg.norm(V[k]))
    np.testing.assert_allclose(U[2], 0.0)
