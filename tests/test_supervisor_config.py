"""SupervisorConfig (validation, defaults, the controller's record of it) and the geometry
service's handling of a failed IPOPT solve."""

import math

import numpy as np
import pytest

import stlcontrol as sc
from stlcontrol.control import geometry
from stlcontrol.control.supervisor import Event, SupervisorConfig
from stlcontrol.control.terms import build_terms
from stlcontrol.dynamics import single_integrator


def test_defaults_are_the_measured_thresholds():
    c = SupervisorConfig()
    assert (c.tangent_on, c.tangent_hysteresis, c.tangent_weight, c.head_on_tie) == (
        4.0, 1.0, 0.5, -0.05)
    assert (c.stall_window, c.stall_gain) == (2.0, 0.15)  # in tau and l
    assert (c.commit_margin, c.stay_margin, c.choice_margin, c.pull_slack) == (
        0.15, 0.1, 0.15, 2.0)
    assert c.time_tol == 1e-9


@pytest.mark.parametrize("field, value", [
    ("stall_window", 0.0), ("stall_gain", -0.1), ("tangent_weight", -1.0),
    ("head_on_tie", 1.5), ("pull_slack", math.inf), ("time_tol", 0.0),
    ("commit_margin", float("nan")), ("choice_margin", "0.05"), ("tangent_on", True),
])
def test_a_bad_field_is_refused_by_name_and_value(field, value):
    with pytest.raises(sc.ConfigError, match=rf"SupervisorConfig\.{field} must be .*got") as err:
        SupervisorConfig(**{field: value})
    assert repr(value) in str(err.value)


def test_the_controller_records_its_supervisor_config():
    from stlcontrol.control.controller import StepController

    ctrl = StepController(single_integrator(2), "F[0, 5] (x >= 1)", 0.1, tangent_weight=0.25)
    assert ctrl.supervisor.config == SupervisorConfig(tangent_weight=0.25)
    assert ctrl.settings["supervisor"] == SupervisorConfig(tangent_weight=0.25).to_dict()


def _disc_terms():
    system = single_integrator(2)
    task = sc.decompose("F[0, 5] (norm([x, y] - [3, 1]) <= 0.5)").eventually[0]
    return system, build_terms((task,), system, "t", eta=10.0)


def test_best_point_reports_a_failed_solve_and_keeps_a_finite_point():
    _, terms = _disc_terms()
    ok = geometry.BestPoints(terms, [0], [0, 1], 10.0).solve(0, np.zeros(2))
    assert ok.success and np.allclose(ok.position, [3.0, 1.0], atol=1e-4)
    failed = geometry.BestPoints(terms, [0], [0, 1], 10.0,
                                 {"ipopt.max_iter": 0}).solve(0, np.zeros(2))
    assert not failed.success and "Maximum_Iterations" in failed.status
    assert np.all(np.isfinite(failed.position))


@pytest.mark.parametrize("angle", [0.0, 0.5, 2.0])
def test_best_point_of_a_far_turned_box_is_its_centre(angle):
    """200 sizes from a turned box, the smooth minimum of its faces is flat (no curvature)
    and IPOPT's unbounded Newton steps diverge (door-puzzle-12); the boxed retry finds the
    centre. A brute-force check: the answer is within a tenth of the size of the centre."""
    c, s = np.cos(angle), np.sin(angle)
    size = 0.01
    centre = np.array([2.0, -1.0])
    u, v = centre @ [c, s], centre @ [-s, c]
    text = (f"F[0, 5] ({c}*x + {s}*y >= {u - size} & {c}*x + {s}*y <= {u + size}"
            f" & {-s}*x + {c}*y >= {v - size} & {-s}*x + {c}*y <= {v + size})")
    system = single_integrator(2)
    task = sc.decompose(text).eventually[0]
    terms = build_terms((task,), system, "t", eta=30.0, length=size)
    sol = geometry.BestPoints(terms, [0], [0, 1], 30.0).solve(0, np.zeros(2))
    assert sol.success, sol.status
    assert np.linalg.norm(sol.position - centre) < 0.1 * size


def test_max_robustness_raises_on_a_failed_solve():
    system, terms = _disc_terms()
    # the radius, less the smoothing of the solver's norm
    assert geometry.max_robustness(terms, [0, 1], np.zeros(2), 100.0, 10.0) == pytest.approx(
        0.5, abs=0.02)
    with pytest.raises(sc.ControllerError, match="Maximum_Iterations_Exceeded"):
        geometry.max_robustness(terms, [0, 1], np.zeros(2), 100.0, 10.0, max_iter=0)


def test_a_failed_best_point_is_recorded_as_an_event():
    """Two tied goals: the tour needs both best points; with IPOPT stopped at once, each
    failure is a ``geometry`` event of the step (and the points stay in the run's state)."""
    from stlcontrol.control.controller import StepController

    text = ("F[0, 5] (norm([x, y] - [3, 1]) <= 0.5) & F[0, 5] (norm([x, y] - [-3, 1]) <= 0.5)")
    ctrl = StepController(single_integrator(2), text, 0.1)
    sup = ctrl.supervisor
    sup._points = geometry.BestPoints(sup.obj_terms, [0, 1], [0, 1], sup.eta,
                                      {"ipopt.max_iter": 0})
    x0 = np.zeros(2)
    decision, state = sup.step(sup.init(sup.measure(x0), 0.0), sup.measure(x0), 0.0)
    kinds = [e.kind for e in decision.record.events if isinstance(e, Event)]
    assert kinds.count("geometry") == 2 and "tour" in kinds
    assert [i for i, _ in state.best_points] == [0, 1]
    again, _ = sup.step(state, sup.measure(x0), 0.1)  # solved once per run: no new event
    assert not any(e.kind == "geometry" for e in again.record.events)
