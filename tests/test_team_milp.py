"""The stacked MILP baseline of a team (stlcontrol.team.milp): its polygons imply the round
predicates, its plan keeps the separation between samples, and it refuses what it cannot
encode, naming the agent."""

from __future__ import annotations

import numpy as np
import pytest

from stlcontrol.control.milp.encode import encode_milp
from stlcontrol.errors import SolverError
from stlcontrol.stl.semantics import robustness
from stlcontrol.team import parse_team_scenario
from stlcontrol.team.milp import (
    BOX_MARGIN,
    _difference_polygon,
    separation_pairs,
    solve_stacked_milp,
    stacked_system,
    team_formula,
    team_state_box,
)
from stlcontrol.team.model import TeamError
from stlcontrol.team.spec import parse_team

DI = {"kind": "double_integrator", "dim": 2, "u_max": 1.0}


def _crossing(t_final: float = 12.0):
    data = {"team": {"separation": 0.5},
            "agents": [{"name": "a", "system": DI, "start": [-3.0, 0.0], "goal": [3.0, 0.0]},
                       {"name": "b", "system": DI, "start": [3.0, 0.2], "goal": [-3.0, 0.2]}],
            "simulation": {"t_final": t_final, "dt": 0.1},
            "spec": {"each": "F[0, 10] norm(p - {goal}) <= 0.5"}}
    return parse_team_scenario(data, "crossing")


@pytest.mark.parametrize("op", ["<=", ">="])
def test_the_difference_polygon_implies_the_round_predicate(op):
    scen = _crossing()
    r = 0.7
    pred = parse_team(f"norm(a.p - b.p) {op} {r}", scen.team, "test")
    poly = _difference_polygon(pred, 8)
    assert poly is not None
    rng = np.random.default_rng(3)
    D = rng.uniform(-1.2, 1.2, size=(4000, 2))
    trace = {"a.x": D[:, 0], "a.y": D[:, 1], "b.x": np.zeros(len(D)), "b.y": np.zeros(len(D))}
    # each sample on its own: robustness of the predicate itself at every time
    holds_poly = np.array([robustness(poly, {k: v[i:i + 1] for k, v in trace.items()}, 1.0)[0]
                           >= 0 for i in range(0, len(D), 10)])
    dist = np.linalg.norm(D[::10], axis=1)
    round_ok = dist <= r if op == "<=" else dist >= r
    assert np.all(round_ok[holds_poly])          # the polygon implies the disc (or outside)
    assert holds_poly.sum() > 0.5 * round_ok.sum()  # and is not empty


def test_the_team_formula_has_every_pairs_separation():
    data = {"team": {"count": 4, "name": "r{i}", "system": DI, "layout": "line",
                     "spacing": 2.0, "separation": 0.5},
            "simulation": {"t_final": 10.0, "dt": 0.1},
            "spec": {"each": "F[0, 8] norm(p - {start}) <= 0.5"}}
    scen = parse_team_scenario(data, "line")
    text = str(team_formula(scen, 10.0))
    for i in range(1, 5):
        for j in range(i + 1, 5):
            assert f"r{i}__x - r{j}__x" in text.replace("(", "").replace(")", "")
    assert "." not in "".join(stacked_system(scen.team).state_names)


def test_the_plan_keeps_the_separation_between_samples():
    scen = _crossing()
    out = solve_stacked_milp(scen, time_limit=60.0)
    assert out.has_plan and out.time_to_first_plan_s <= out.total_s
    res = out.replay
    assert res.sep.min_between >= scen.separation    # exact, between samples
    assert res.collisions == 0
    assert all(t["satisfied"] for t in res.tasks)
    assert out.success


def test_unicycles_are_refused_naming_the_agent():
    UNI = {"kind": "unicycle", "v_max": 1.0, "omega_max": 2.0}
    data = {"team": {"separation": 0.5},
            "agents": [{"name": "rover", "system": UNI, "x0": [0.0, 0.0, 0.0]},
                       {"name": "b", "system": UNI, "x0": [3.0, 0.0, 0.0]}],
            "simulation": {"t_final": 5.0, "dt": 0.1},
            "spec": {"each": "F[0, 4] norm(p - [1, 1]) <= 0.5"}}
    scen = parse_team_scenario(data, "uni")
    with pytest.raises(TeamError, match="rover"):
        solve_stacked_milp(scen, time_limit=1.0)


def test_a_model_that_highs_did_not_run_is_an_error_not_a_missing_plan():
    # HiGHS sizes its thread pool at a process's first solve and then leaves a model that
    # asks for another count unsolved ("Not Set"): that must not read as "no plan found"
    scen = _crossing()
    solve_stacked_milp(scen, time_limit=10.0)            # the process's thread count
    with pytest.raises(SolverError, match="did not run"):
        solve_stacked_milp(scen, time_limit=10.0, threads=97)


def _spread():
    # r3 far from r1 and r2: the task box keeps it out of their reach
    data = {"team": {"separation": 0.5},
            "agents": [{"name": "r1", "system": DI, "start": [0.0, 0.0], "goal": [2.0, 0.0]},
                       {"name": "r2", "system": DI, "start": [3.0, 0.0], "goal": [1.0, 0.5]},
                       {"name": "r3", "system": DI, "start": [20.0, 0.0], "goal": [21.0, 1.0]}],
            "simulation": {"t_final": 8.0, "dt": 0.1},
            "spec": {"each": "F[0, 6] norm(p - {goal}) <= 0.6"}}
    return parse_team_scenario(data, "spread")


def test_the_task_box_holds_each_agents_start_and_goals():
    scen = _spread()
    box = team_state_box(scen)
    d, m = scen.separation, BOX_MARGIN
    assert box["r1__x"] == pytest.approx((0.0 - m * d, 2.0 + m * d))
    assert box["r3__y"] == pytest.approx((0.0 - m * d, 1.0 + m * d))
    team = team_state_box(scen, "team")
    R = 20.0 + 30 * d
    assert team["r1__x"] == pytest.approx((-R, R))
    assert box["r1__vx"] == team["r1__vx"]
    # a predicate on a position of another form: that agent keeps the team box
    data = {"team": {"separation": 0.5},
            "agents": [{"name": "a", "system": DI, "start": [0.0, 0.0],
                        "spec": "F[0, 4] norm(p - [1, 0]) <= 0.6"},
                       {"name": "b", "system": DI, "start": [3.0, 0.0],
                        "spec": "F[0, 4] norm(p - [3, 1]) <= 0.6"}],
            "simulation": {"t_final": 5.0, "dt": 0.1}, "spec": {"text": "F[0, 4] a.x >= 2"}}
    scen = parse_team_scenario(data, "linear")
    box = team_state_box(scen)
    assert box["a__x"] == pytest.approx((-(3.0 + 15.0), 3.0 + 15.0))
    assert box["b__y"] == pytest.approx((-3.0, 4.0))


def test_left_out_pairs_do_not_change_the_program():
    # the pairs the box keeps apart would be folded to constants by the encoder: the same
    # binaries and rows with and without them
    scen = _spread()
    box = team_state_box(scen)
    pairs = separation_pairs(scen.team, box, 1.0)
    assert pairs == [(0, 1)]
    system = stacked_system(scen.team)
    x0 = np.concatenate([np.asarray(a.x0, dtype=float) for a in scen.team.agents])
    sizes = []
    for p in (None, pairs):
        m = encode_milp(system, team_formula(scen, 8.0, pairs=p), x0, 8.0, 1.0,
                        state_bounds=box, sample_dt=scen.dt, objective="none",
                        between="auto")
        sizes.append((m.n_binaries, m.n_continuous, m.n_constraints))
    assert sizes[0] == sizes[1]
    out = solve_stacked_milp(scen, time_limit=60.0)
    assert out.success and out.info["pairs"] == 1
    assert out.replay.sep.min_between >= scen.separation


def test_a_state_box_of_any_form_is_read():
    # a single number bounds every state (solve_milp's forms); the pairs are read from it
    scen = _crossing()
    out = solve_stacked_milp(scen, time_limit=5.0, state_bounds=20.0)
    assert out.info["pairs"] == 1
