"""Item 10 of issue 8: stall detection on the finished trajectory (sim/diagnostics.py)."""

import json

import numpy as np
import pytest

import stlcontrol as sc
from stlcontrol.cli import run_warnings
from stlcontrol.control.decomposition import DecompositionController
from stlcontrol.control.program import ProgramConfig
from stlcontrol.dynamics.models import double_integrator, single_integrator
from stlcontrol.sim.diagnostics import StallRule, find_stalls
from stlcontrol.stl.decompose import decompose

DEADLOCK = ("F[0, 20] (norm([x, y] - [10, 0]) <= 1) & "
            "G[0, 20] (norm([x, y] - [5, 0]) >= 1.5)")


@pytest.mark.parametrize("system, x0", [(single_integrator(2), np.zeros(2)),
                                        (double_integrator(2), np.zeros(4))])
def test_deadlock_in_front_of_an_obstacle_is_reported_as_a_stall(system, x0):
    # With the supervisor's tangential term and its multi-start on a stall off, the deadlock
    # is the old one; with them on, the robot gets round (tests/test_closed_loop.py).
    phi = sc.parse(DEADLOCK)
    ctrl = DecompositionController(system, phi, 0.1, ProgramConfig(step_dt=0.1, K_v=0.5),
                                   tangent_weight=0.0, multi_start=False)
    res = sc.simulate(system, ctrl, x0, 20.0, 0.1)
    assert not sc.satisfied(phi, res.trace(), 0.1)
    assert res.states[-1, 0] < 3.6  # stuck in front of the obstacle (the pinned deadlock)
    (stall,) = res.diagnostics.stalls
    assert stall.task == "F1"
    assert stall.t_end == pytest.approx(20.0)
    assert stall.t_start <= 10.0
    assert stall.rho < -5  # 6.5 m from the goal's boundary
    data = json.loads(res.to_json())
    assert data["diagnostics"]["stalls"][0]["task"] == "F1"
    assert any(line.startswith("stall: task F1") for line in run_warnings(res))


def test_a_run_that_reaches_its_goal_has_no_stall():
    system = single_integrator(2)
    phi = sc.parse("F[0, 20] (norm([x, y] - [10, 0]) <= 1) & "
                   "G[0, 20] (norm([x, y] - [5, 3]) >= 1.5)")
    ctrl = DecompositionController(system, phi, 0.1, ProgramConfig(step_dt=0.1, K_v=0.5))
    res = sc.simulate(system, ctrl, np.zeros(2), 20.0, 0.1)
    assert sc.satisfied(phi, res.trace(), 0.1)
    assert res.diagnostics.stalls == ()
    assert json.loads(res.to_json())["diagnostics"]["stalls"] == []
    assert not any(line.startswith("stall") for line in run_warnings(res))


def _stalls(xs, spec="F[0, 20] (x >= 10)", dt=0.1, rule=None):
    tasks = decompose(sc.parse(spec)).eventually
    return find_stalls(tasks, {"x": np.asarray(xs, dtype=float)}, dt, len(xs), rule or StallRule())


def test_the_rule_on_hand_made_traces():
    t = np.arange(201) * 0.1
    # Standing still at x = 2: stalled from the first window in the last half (t >= 10).
    (s,) = _stalls(np.full(201, 2.0))
    assert (s.t_start, s.t_end, s.rho) == pytest.approx((5.0, 20.0, -8.0))
    # Slow but on time (reaches 10 at t = 20): never a stall.
    assert _stalls(0.5 * t) == ()
    # Slow and late (x = 0.3 t reaches 6 at t = 20): progress 1.5 per 5 s is progress.
    assert _stalls(0.3 * t) == ()
    # Stops at 5 at t = 5 and never moves again: at risk of missing the deadline.
    (s,) = _stalls(np.minimum(t, 5.0))
    assert s.t_start == pytest.approx(5.0) and s.rho == pytest.approx(-5.0)
    # Met at t = 8, then stands still: met tasks do not stall.
    assert _stalls(np.minimum(1.25 * t, 10.0)) == ()
    # A looser rule that needs more progress flags the slow robot too.
    assert _stalls(0.3 * t, rule=StallRule(min_progress=2.0))


def test_a_later_task_is_only_judged_while_it_is_the_active_one():
    t = np.arange(301) * 0.1
    # Task A (x >= 10 by 10 s) is met at t = 10; task B (x <= -1 by 30 s) is pursued after,
    # and the robot sits at 10 for the rest of the run: B stalls, A never does.
    xs = np.minimum(t, 10.0)
    stalls = _stalls(xs, "F[0, 10] (x >= 10) & F[0, 30] (x <= -1)")
    assert [s.task for s in stalls] == ["F2"]
    assert stalls[0].t_start >= 10.0 - 1e-9


def test_bad_rule_parameters_are_refused():
    with pytest.raises(ValueError, match="window_s"):
        StallRule(window_s=0)
    with pytest.raises(ValueError, match="deadline_fraction"):
        StallRule(deadline_fraction=1.5)


def test_unicycle_facing_an_obstacle_with_a_short_lookahead_is_reported():
    # The case: the shipped unicycle scenario with a 1 s lookahead (10 steps of dt),
    # the library's fixed weights of session 1 (ProgramConfig's own defaults, not the
    # problem-derived ones of control/defaults.py, which get round) and without the
    # supervisor's tangential term stops in front of O1; both Eventually tasks are stalls.
    from stlcontrol.scenario import load_scenario

    scen = load_scenario("unicycle")
    own = {k: v for k, v in scen.controller.items() if k not in ("horizon", "step_dt", "Q")}
    ctrl = DecompositionController(scen.system(), scen.formula(), scen.dt,
                                   ProgramConfig(horizon=10, step_dt=scen.dt, **own),
                                   scen.cbf(), tangent_weight=0.0)
    res = sc.simulate(ctrl.system, ctrl, np.asarray(scen.x0), scen.t_final, scen.dt)
    assert not res.metrics.satisfied
    assert [s.task for s in res.diagnostics.stalls] == ["at_a", "at_b"]
    assert res.diagnostics.stalls[0].t_end == pytest.approx(25.0)  # at_a's deadline
