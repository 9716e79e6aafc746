"""Closed-loop tests: simulate and measure the outcome on the trajectory itself.

Every check here is computed from the simulated states (distances to obstacle centres, the
robustness of the formula by the semantics module), never from what a controller reported.
"""

from dataclasses import replace

import numpy as np
import pytest

import stlcontrol as sc
from stlcontrol.control.decomposition import DecompositionController
from stlcontrol.control.problem import StepParameters
from stlcontrol.control.program import ProgramConfig
from stlcontrol.dynamics import double_integrator, single_integrator
from stlcontrol.runner import run_scenario
from stlcontrol.scenario import load_scenario, parse_scenario


def _min_clearance(states, center, radius):
    return float(np.min(np.linalg.norm(states[:, :2] - np.asarray(center), axis=1)) - radius)


@pytest.fixture(scope="module")
def paper_result():
    return run_scenario(load_scenario("paper"))


def test_paper_all_tasks_satisfied(paper_result):
    res = paper_result
    trace = res.trace()
    phi = load_scenario("paper").formula()
    rho0 = sc.robustness(phi, trace, res.dt)[0]
    assert rho0 > 0
    assert sc.satisfied(phi, trace, res.dt)
    # Obstacles measured directly from the states, at every sample.
    assert _min_clearance(res.states, (5, 3), 2.5) >= 0
    assert _min_clearance(res.states, (5, 15), 2.5) >= 0
    # Each region entered inside its window, measured directly.
    p = res.states[:, :2]
    for c, (a, b) in (((10, 5), (40, 60)), ((10, 15), (80, 100)), ((0, 15), (100, 150))):
        lo, hi = int(round(a / res.dt)), int(round(b / res.dt))
        assert np.min(np.linalg.norm(p[lo:hi + 1] - np.asarray(c), axis=1)) <= 1.5


def test_paper_metrics_targets(paper_result):
    m = paper_result.metrics
    assert m.violating_samples == 0
    assert m.solver_failures == 0
    assert all(s.success for s in paper_result.steps)
    assert m.distance <= 35.0
    # The path passes through the states at the three task times, so its length is at least
    # the polygon through them (triangle inequality): a lower bound the metric must respect.
    p = paper_result.states[:, :2]
    ks = [0] + [int(round(tt.satisfied_at / paper_result.dt)) for tt in m.task_times.values()]
    chord = sum(float(np.linalg.norm(p[b] - p[a])) for a, b in zip(ks, ks[1:], strict=False))
    assert chord > 20.0  # x0 -> R1 -> R2 -> R3 spans about 31 m less the region radii
    assert m.distance >= chord - 1e-9


def _reach_avoid(system, obstacle, goal=(10.0, 0.0), t=30.0):
    text = (f"F[0, {t}] (norm([x, y] - [{goal[0]}, {goal[1]}]) <= 1) & "
            f"G[0, {t}] (norm([x, y] - [{obstacle[0]}, {obstacle[1]}]) >= 1.5)")
    return sc.parse(text)


@pytest.mark.parametrize("cbf", ["hocbf", "dcbf"])
def test_cbf_keeps_robot_out_of_obstacle_on_straight_path(cbf):
    system = double_integrator(2)
    phi = _reach_avoid(system, obstacle=(5.0, 0.4))
    ctrl = DecompositionController(system, phi, 0.1, ProgramConfig(step_dt=0.1, K_v=2.0,
                                                                   cbf=cbf))
    res = sc.simulate(system, ctrl, np.zeros(4), 30.0, 0.1)
    # without the CBF the straight line to the goal passes 0.4 from the centre
    assert _min_clearance(res.states, (5.0, 0.4), 1.5) >= -1e-6
    assert sc.satisfied(phi, res.trace(), 0.1)


def test_without_cbf_the_same_path_hits_the_obstacle():
    """The check above can fail: the potential field alone drives through the obstacle."""
    system = double_integrator(2)
    phi = _reach_avoid(system, obstacle=(5.0, 0.4))
    reach_only = sc.parse("F[0, 30] (norm([x, y] - [10, 0]) <= 1)")
    ctrl = DecompositionController(system, reach_only, 0.1, ProgramConfig(step_dt=0.1, K_v=2.0))
    res = sc.simulate(system, ctrl, np.zeros(4), 30.0, 0.1, spec=phi)
    assert _min_clearance(res.states, (5.0, 0.4), 1.5) < 0
    assert not sc.satisfied(phi, res.trace(), 0.1)


def test_potential_field_reaches_a_single_region():
    system = double_integrator(2)
    phi = sc.parse("F[5, 20] (norm([x, y] - [6, -4]) <= 0.8)")
    ctrl = DecompositionController(system, phi, 0.1, ProgramConfig(step_dt=0.1, K_v=2.0))
    res = sc.simulate(system, ctrl, np.zeros(4), 20.0, 0.1)
    d = np.linalg.norm(res.states[:, :2] - np.array([6.0, -4.0]), axis=1)
    assert d[int(5 / 0.1):].min() <= 0.8
    assert sc.robustness(phi, res.trace(), 0.1)[0] > 0


@pytest.mark.parametrize("make, x0", [(single_integrator, np.zeros(2)),
                                       (double_integrator, np.zeros(4))])
def test_no_deadlock_when_robot_obstacle_and_goal_line_up(make, x0):
    """CBF + potential field has a boundary equilibrium: with the obstacle exactly on the line
    to the goal and a symmetric start, the robot used to stop in front of the obstacle. The
    supervisor's tangential term (docs/method.md, "Deadlock") takes it round: the goal is
    reached and the obstacle kept clear, measured on the trace."""
    system = make(2)
    phi = sc.parse("F[0, 20] (norm([x, y] - [10, 0]) <= 1) & "
                   "G[0, 20] (norm([x, y] - [5, 0]) >= 1.5)")
    ctrl = DecompositionController(system, phi, 0.1, ProgramConfig(step_dt=0.1, K_v=0.5))
    res = sc.simulate(system, ctrl, x0, 20.0, 0.1)
    assert _min_clearance(res.states, (5.0, 0.0), 1.5) >= -1e-6
    assert sc.satisfied(phi, res.trace(), 0.1)
    assert np.max(np.abs(res.states[:, 1])) > 0.5  # it left the symmetry line
    events = [e for s in res.steps for e in s.events]
    assert any(e.startswith("tangential term on") for e in events)
    # with the term switched off the deadlock is still there (the test can fail)
    stuck = DecompositionController(system, phi, 0.1, ProgramConfig(step_dt=0.1, K_v=0.5),
                                    tangent_weight=0.0)
    res0 = sc.simulate(system, stuck, x0, 20.0, 0.1)
    assert not sc.satisfied(phi, res0.trace(), 0.1)


def test_solver_failure_is_reported_not_hidden():
    system = double_integrator(2)
    phi = _reach_avoid(system, obstacle=(5.0, 0.4))
    cfg = ProgramConfig(step_dt=0.1, ipopt={"ipopt.max_iter": 1})
    ctrl = DecompositionController(system, phi, 0.1, cfg)
    res = sc.simulate(system, ctrl, np.zeros(4), 2.0, 0.1)
    failed = [s for s in res.steps if not s.success]
    assert failed, "an iteration cap of 1 must make some solves fail"
    assert res.metrics.solver_failures == len(failed)
    assert all(s.status != "Solve_Succeeded" for s in failed)
    assert f'"solver_failures": {len(failed)}' in res.to_json()


def test_failed_solve_applies_the_solver_iterate():
    system = double_integrator(2)
    phi = _reach_avoid(system, obstacle=(5.0, 0.4))
    cfg = ProgramConfig(step_dt=0.1, ipopt={"ipopt.max_iter": 1})
    ctrl = DecompositionController(system, phi, 0.1, cfg)
    state = ctrl.init(np.zeros(4))
    out = ctrl.step(state, np.zeros(4), 0.0)
    assert not out.info.success
    # The same solve again (deterministic) gives the iterate; the controller applied it.
    sup = ctrl.supervisor
    decision, _ = sup.step(state.supervisor, sup.measure(np.zeros(4)), 0.0)
    again = ctrl.program.solve(StepParameters(np.zeros(4), decision.objective_mask,
                                              decision.gamma, decision.barrier_mask,
                                              decision.tangent, decision.pull))
    assert np.array_equal(out.u, again.U[0])
    assert np.any(out.u != 0)


def test_always_task_starting_later_does_not_constrain_before_its_lead():
    """G[50,100] (x <= 1) must not stop the robot reaching x >= 5 during [0, 20]."""
    system = double_integrator(2)
    phi = sc.parse("F[0, 20] (x >= 5) & G[50, 100] (x <= 1)")
    ctrl = DecompositionController(system, phi, 0.1, ProgramConfig(K_v=0.5))
    res = sc.simulate(system, ctrl, np.zeros(4), 100.0, 0.1)
    x = res.states[:, 0]
    assert x[: int(20 / 0.1) + 1].max() >= 5.0
    assert x[int(50 / 0.1):].max() <= 1.0
    assert sc.satisfied(phi, res.trace(), 0.1)


def test_predicate_holding_with_less_than_the_margin_is_kept():
    """x0 = 0.02 satisfies G (x >= 0) but not its 0.05 margin: the CBF must keep x >= 0
    while the margin is built, even with a target pulling to x < 0."""
    system = single_integrator(2)
    phi = sc.parse("F[0, 20] (norm([x, y] - [-0.5, 5]) <= 1.2) & G[0, 20] (x >= 0)")
    ctrl = DecompositionController(system, phi, 0.1, ProgramConfig(K_v=0.5))
    res = sc.simulate(system, ctrl, np.array([0.02, 0.0]), 20.0, 0.1)
    assert res.states[:, 0].min() >= -1e-6
    assert res.metrics.violating_samples == 0
    assert sc.satisfied(phi, res.trace(), 0.1)


# -- the DCBF variant on a small reach-avoid scenario (every method: tests/test_comparison.py)

SMALL = {
    "name": "small",
    "system": {"kind": "double_integrator", "dim": 2, "u_max": 1.0},
    "simulation": {"x0": [0.0, 0.0, 0.0, 0.0], "t_final": 20.0, "dt": 0.1},
    "spec": {"text": "let p = [x, y];\n"
                     "F[8, 16] (norm(p - [6, 2]) <= 1) & G[0, 20] (norm(p - [3, 1.2]) >= 1)"},
    "controller": {"horizon": 10, "K_v": 0.5},
}


def _g_violations(res, center, radius):
    d = np.linalg.norm(res.states[:, :2] - np.asarray(center), axis=1)
    return int(np.sum(d < radius))


def test_dcbf_variant_satisfies_small_scenario():
    scen = parse_scenario(SMALL, "<test>")
    res = run_scenario(scen, "decomposition", cbf="dcbf")
    assert sc.satisfied(scen.formula(), res.trace(), scen.dt)
    assert _g_violations(res, (3, 1.2), 1.0) == 0


def test_shipped_scenarios_are_solved():
    for name in ("warehouse", "unicycle"):
        scen = load_scenario(name)
        res = run_scenario(scen)
        assert sc.robustness(scen.formula(), res.trace(), scen.dt)[0] > 0, name
        assert res.metrics.solver_failures == 0, name


def test_result_json_has_stable_keys(paper_result, tmp_path):
    import json

    data = json.loads(paper_result.to_json(tmp_path / "r.json"))
    for key in ("satisfied", "robustness", "violating_samples", "distance", "task_times",
                "solve_time_ms", "solver_failures", "total_time_s"):
        assert key in data
    assert set(data["solve_time_ms"]) >= {"median", "p99"}
    # The total covers set-up and every solve (both measured separately).
    solves = sum(s.solve_time_s for s in paper_result.steps)
    assert paper_result.setup_time_s > 0
    assert data["total_time_s"] >= solves + paper_result.setup_time_s
    assert data["settings"]["K_v"] == 5.0 and data["settings"]["objective"] == ["eventually"]
    assert set(data["task_times"]) == {"reach1", "reach2", "reach3"}
    replace(paper_result)  # frozen dataclass stays copyable


def test_spec_written_with_the_system_alias_is_scored():
    """A formula built with the alias p (not expanded by the parser) runs and is scored."""
    system = double_integrator(2)
    phi = sc.parse("F[5, 20] (norm(p - [6, -4]) <= 0.8)")
    assert "p" in phi.signals()
    ctrl = DecompositionController(system, phi, 0.1, ProgramConfig(K_v=2.0))
    res = sc.simulate(system, ctrl, np.zeros(4), 20.0, 0.1)
    assert res.spec.signals() == {"x", "y"}
    d = np.linalg.norm(res.states[:, :2] - np.array([6.0, -4.0]), axis=1)
    assert res.metrics.satisfied == bool(d[50:].min() <= 0.8)
    assert res.metrics.satisfied
    assert "distance" in res.to_json()
