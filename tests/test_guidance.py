"""The route the tangent rule reads (guidance = "geodesic", control/routes.py) and the lost
task report: measured on the simulated states, against the local rule alone."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import stlcontrol as sc
from stlcontrol.control.controller import StepController
from stlcontrol.control.supervisor import SupervisorConfig
from stlcontrol.dynamics import double_integrator
from stlcontrol.errors import ConfigError, ScenarioError
from stlcontrol.problems.transform import mirror
from stlcontrol.runner import build_controller, run_scenario
from stlcontrol.scenario import load_scenario


def _rho(scen, res):
    return float(sc.robustness(scen.formula(), res.trace(), scen.dt)[0])


@pytest.fixture(scope="module")
def mirrored_passage():
    return mirror("stlpy-narrow-passage", "x")


def test_the_route_solves_the_mirrored_narrow_passage_the_local_rule_does_not(
        mirrored_passage):
    """Mirrored, the passage's head-on tie broken counter-clockwise leads into a dead end:
    the local rule alone parks the robot; the route leads it through."""
    scen = mirrored_passage
    local = dataclasses.replace(scen, supervisor={"guidance": "none"})
    res_local, res_route = run_scenario(local), run_scenario(scen)
    assert _rho(local, res_local) < 0
    assert _rho(scen, res_route) > 0
    assert res_route.metrics.violating_samples == 0
    assert res_route.metrics.solver_failures == 0


def test_a_mirrored_scenario_gives_the_mirrored_path(mirrored_passage):
    """The route and the rules are orientation-free: the mirrored run is the original's
    mirror image, to well below the passage's width (0.5 m; measured 0.083 m at most: the
    grid's nodes are not placed symmetrically about the mirror line)."""
    orig = run_scenario(load_scenario("stlpy-narrow-passage"))
    res = run_scenario(mirrored_passage)
    flipped = res.states[:, :2] * np.array([1.0, -1.0])
    assert res.states.shape == orig.states.shape
    assert np.max(np.linalg.norm(flipped - orig.states[:, :2], axis=1)) < 0.15


def test_the_route_is_built_once_per_task_and_barriers(mirrored_passage):
    ctrl = build_controller(mirrored_passage)
    assert ctrl.routes is not None
    sc.simulate(ctrl.system, ctrl, np.asarray(mirrored_passage.x0, float), 3.0,
                mirrored_passage.dt)
    keys = list(ctrl.routes.guides)
    assert keys and len(keys) == len(set(keys))
    assert all(g is not None and g.reachable for g in ctrl.routes.guides.values())


def test_guidance_none_builds_no_route():
    ctrl = StepController(double_integrator(2), "F[0, 5] (x >= 1) & G[0, 5] (y <= 2)", 0.1,
                          supervisor=SupervisorConfig(guidance="none"))
    assert ctrl.routes is None and ctrl.settings["supervisor"]["guidance"] == "none"


def test_a_bad_guidance_is_named():
    with pytest.raises(ConfigError, match="guidance must be one of.*got 'fmm'"):
        SupervisorConfig(guidance="fmm")
    with pytest.raises(ConfigError, match="guide_weight must be a number >= 0, got -1"):
        SupervisorConfig(guide_weight=-1.0)
    scen = load_scenario("paper")
    bad = dataclasses.replace(scen, supervisor={"guidance": "fmm"})
    with pytest.raises(ScenarioError, match=r"\[supervisor\].*guidance"):
        bad.supervisor_config()


def test_a_task_whose_window_closes_unmet_is_reported_lost_when_it_happens():
    system = double_integrator(2, u_max=0.5)
    spec = "F[0, 2] (x >= 50) & F[0, 6] (y >= 1)"
    ctrl = StepController(system, spec, 0.1)
    res = sc.simulate(system, ctrl, np.zeros(4), 4.0, 0.1)
    lost = [(t, e) for t, s in zip(res.times, res.steps, strict=False) for e in s.events
            if e.startswith("lost")]
    # first the reach rule, at the start: the input box |u_i| <= 0.5 accelerates at most
    # 0.5 sqrt(2) m/s^2 (a corner), so 50 m from rest takes at least
    # sqrt(2 * 50 / (0.5 sqrt(2))) = 11.9 s, and the window closes in 2 s; then the window
    # closing
    assert len(lost) == 2
    t0, early = lost[0]
    assert t0 == 0.0 and early.startswith("lost F1: 50 away at 0 s;")
    need = float(early.split("takes at least ")[1].split(" s")[0])
    assert need == pytest.approx(np.sqrt(2 * 50 / (0.5 * np.sqrt(2))), rel=1e-3)
    assert early.endswith("its window closes in 2 s")
    t, text = lost[1]
    assert 2.0 < t <= 2.1 + 1e-9
    assert text.startswith("lost F1: its window closed at 2 s unmet (robustness -")
    # its robustness then, in the spec's units: by t <= 2.1 s, x has moved at most
    # 0.5 * 2.1^2 / 2 = 1.1 m
    assert float(text.split("robustness ")[1].rstrip(")")) <= -48.8


#: Goal A is 3 m to the right of the start but behind a wall (x in [1.5, 2], |y| <= 8, a
#: detour of about 16 m); goal B is 5 m to the left with nothing in between.
BEHIND_A_WALL = ("F[0, 30] ((x >= 2.5 & x <= 3.5 & y >= -0.5 & y <= 0.5)"
                 " | (x >= -5.5 & x <= -4.5 & y >= -0.5 & y <= 0.5))"
                 " & G[0, 30] !(x >= 1.5 & x <= 2 & y >= -8 & y <= 8)"
                 " & G[0, 30] (x >= -10 & x <= 10 & y >= -10 & y <= 10)")


@pytest.mark.parametrize("mirrored", [False, True])
def test_a_branch_behind_a_wall_loses_to_the_one_the_route_reaches_first(mirrored):
    """The disjunct rule measures the way to each branch along the route: the nearer goal in
    a straight line (A, 3 m, behind a 16 m wall) loses to the free one (B, 5 m); without a
    route (``guidance = "none"``) the straight distances choose A. In the mirror image
    (x -> -x) the same, with the branches' roles kept."""
    spec = BEHIND_A_WALL
    if mirrored:
        spec = (spec.replace("x >= ", "X_GE ").replace("x <= ", "x >= -")
                .replace("X_GE ", "x <= -").replace("--", ""))
    system = double_integrator(2, u_max=1.0)
    picks = {}
    for guidance in ("geodesic", "none"):
        ctrl = StepController(system, spec, 0.1,
                              supervisor=SupervisorConfig(guidance=guidance))
        res = sc.simulate(system, ctrl, np.zeros(4), 15.0 if guidance == "geodesic" else 0.2,
                          0.1)
        events = [e for s in res.steps for e in s.events if "pursues branch" in e]
        assert events, guidance
        picks[guidance] = int(events[0].split("pursues branch ")[1].split()[0])
        if guidance == "geodesic":
            assert "geodesic distances" in events[0]
            goal_b = np.array([5.0 if mirrored else -5.0, 0.0])
            # it reaches B: within the goal's half-width of its centre at some sample
            near = np.min(np.abs(res.states[:, :2] - goal_b).max(axis=1))
            assert near <= 0.5, near
            assert res.metrics.violating_samples == 0 and res.metrics.solver_failures == 0
    assert picks == {"geodesic": 1, "none": 0}


def test_the_reach_rule_reports_only_what_full_input_cannot_reach_in_time():
    """Brute force over a grid of (distance, speed now, time left): a task is reported out of
    reach exactly when accelerating at a all the way from v0 cannot cover d in the time left
    (v0 T + a T^2 / 2 < d), and once."""
    from stlcontrol.control.supervisor.reach import reach_step

    a = 0.5
    for d in (0.0, 0.3, 1.0, 5.0, 50.0):
        for v0 in (0.0, 0.4, 2.0):
            for left in (0.1, 1.0, 3.0, 20.0):
                reported, events = reach_step(["F1"], [(0.0, left)], [None], [False],
                                              [-d], 0.0, (float("nan"), a), v0, (), 1.0,
                                              1e-9)
                can = v0 * left + 0.5 * a * left**2 >= d
                assert reported == (not can,) and len(events) == (0 if can else 1)
                again, more = reach_step(["F1"], [(0.0, left)], [None], [False], [-d], 0.0,
                                         (float("nan"), a), v0, reported, 1.0, 1e-9)
                assert again == reported and more == []
    # a task met, or of a branch not chosen, or past its window, is not reported
    for satisfied, off, t in ((1.0, False, 0.0), (None, True, 0.0), (None, False, 5.0)):
        reported, events = reach_step(["F1"], [(0.0, 1.0)], [satisfied], [off], [-50.0], t,
                                      (float("nan"), a), 0.0, (), 1.0, 1e-9)
        assert reported == (False,) and events == []


#: A wall from the bottom of the room to 4 m below its top, the goal behind it and below
#: the wall's end: the attraction pulls down (the goal's nearer face) while the way out is
#: up round the end.
BEHIND_A_WALL_END = ("F[0, 40] (x >= 2.5 & x <= 3.5 & y >= -0.5 & y <= 0.5)"
                     " & G[0, 40] !(x >= 0.5 & x <= 0.9 & y >= -6.5 & y <= 4)"
                     " & G[0, 40] (x >= -5 & x <= 5 & y >= -6 & y <= 6)"
                     " & G[0, 40] (vx >= -1 & vx <= 1 & vy >= -1 & vy <= 1)")


@pytest.mark.parametrize("transposed", [False, True])
def test_a_followed_route_leads_round_the_end_of_a_wall(transposed):
    """Added to the potential, the route's term is cancelled by the attraction (pointing
    down the wall, towards the goal's nearer face) before the wall's end, and the chord to
    the route's point 3 l on cuts through the end of the wall: either parks the robot at
    the wall. The route followed in place of the potential, with a chord that does not cut
    the bend, leads round it. Transposed (x <-> y), the same."""
    spec, x0 = BEHIND_A_WALL_END, np.array([0.0, -3.0, 0.0, 0.0])
    if transposed:
        spec = (spec.replace("vx", "VX").replace("vy", "vx").replace("VX", "vy")
                .replace("x ", "X ").replace("y ", "x ").replace("X ", "y "))
        x0 = x0[[1, 0, 3, 2]]
    system = double_integrator(2, u_max=0.5)
    ctrl = StepController(system, spec, 0.1)
    res = sc.simulate(system, ctrl, x0, 40.0, 0.1)
    events = [e for s in res.steps for e in s.events]
    assert any(e.kind == "route_on" for e in events)
    assert float(sc.robustness(sc.parse(spec), res.trace(), 0.1)[0]) > 0
    assert res.metrics.violating_samples == 0 and res.metrics.solver_failures == 0
