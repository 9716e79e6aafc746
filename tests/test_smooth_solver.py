"""Item 9 of issue 8: the solver sees smoothed norms (no kink at a ball's centre), scoring
stays exact, and every failed step is reported with its time and status."""

import casadi as ca
import numpy as np
import pytest

import stlcontrol as sc
from stlcontrol.cli import run_warnings
from stlcontrol.control.decomposition import DecompositionController
from stlcontrol.control.program import ProgramConfig
from stlcontrol.dynamics.models import double_integrator, single_integrator
from stlcontrol.stl.expr import SOLVER_NORM_EPS, ExprError
from stlcontrol.stl.semantics import robustness

EPS = 0.01


def _h(text):
    return sc.parse(text).h


def _env(pts):
    return {"x": pts[:, 0], "y": pts[:, 1]}


@pytest.fixture
def points():
    rng = np.random.default_rng(3)
    pts = rng.normal(scale=0.05, size=(500, 2))
    pts[0] = 0.0  # the centre itself
    return pts


@pytest.mark.parametrize("text", ["norm([x, y] - [0, 0]) <= 0.5",    # target: norm enters -
                                  "norm([x, y] - [0, 0]) >= 0.5",    # obstacle: norm enters +
                                  "2 * norm([x, y]) - 1 >= 0",
                                  "-(norm([x, y]) / 4) >= -1"])
def test_smoothed_predicate_under_approximates_within_eps(text, points):
    h = _h(text)
    exact = np.asarray(h.evaluate(_env(points)))
    smooth = np.asarray(h.evaluate(_env(points), smooth_norm=EPS))
    gap = exact - smooth
    lip = 2.0 if text.startswith("2 *") else 0.25 if "/ 4" in text else 1.0
    assert np.all(gap >= -1e-12), "the solver's predicate must never exceed the exact one"
    assert np.all(gap <= lip * EPS + 1e-12)


def test_unknown_sign_uses_the_midpoint(points):
    h = _h("abs(norm([x, y]) - 0.2) <= 1")
    exact = np.asarray(h.evaluate(_env(points)))
    smooth = np.asarray(h.evaluate(_env(points), smooth_norm=EPS))
    assert np.max(np.abs(exact - smooth)) <= EPS / 2 + 1e-12


def test_smoothed_norm_has_bounded_curvature_at_the_centre():
    x = ca.SX.sym("x", 2)
    h = _h("norm([x, y] - [1, 2]) <= 0.5").evaluate({"x": x[0], "y": x[1]}, "casadi",
                                                      smooth_norm=EPS)
    hess = ca.Function("H", [x], [ca.hessian(h, x)[0]])
    at_centre = np.abs(hess([1.0, 2.0]).full()).max()
    assert at_centre == pytest.approx(1 / EPS)
    # The previous CasADi norm, sqrt(s + 1e-12), has curvature 1e6 there.
    raw = _h("norm([x, y] - [1, 2]) <= 0.5").evaluate({"x": x[0], "y": x[1]}, "casadi")
    assert np.abs(ca.Function("H", [x], [ca.hessian(raw, x)[0]])([1.0, 2.0]).full()).max() > 1e5


def test_bad_smoothing_length_is_refused():
    with pytest.raises(ExprError, match="smooth_norm"):
        _h("norm([x, y]) <= 1").evaluate({"x": 0.0, "y": 0.0}, smooth_norm=0.0)


def test_scoring_keeps_the_exact_norm():
    phi = sc.parse("G[0, 1] (norm([x, y] - [0, 0]) <= 0.5)")
    trace = {"x": np.zeros(11), "y": np.zeros(11)}
    assert robustness(phi, trace, 0.1)[0] == pytest.approx(0.5, abs=1e-9)


@pytest.mark.parametrize("system, x0", [(single_integrator(2), [1.0, 0.5]),
                                        (double_integrator(2), [1.0, 0.5, 0.0, 0.0])])
def test_robot_waiting_at_a_target_centre_gets_no_solver_failures(system, x0):
    # The potential pulls the robot to the centre of the target (r < target robustness) and
    # it waits there for the window; an Always ball around the same centre puts norm(p - c)
    # into the CBF rows too. With sqrt(s + 1e-12) this gave Maximum_Iterations_Exceeded on
    # most steps from t = 4.1-4.6 s on.
    phi = sc.parse("F[30, 40] (norm([x, y] - [0, 0]) <= 0.5) & "
                   "G[0, 40] (norm([x, y] - [0, 0]) <= 3)")
    ctrl = DecompositionController(system, phi, 0.1, ProgramConfig(step_dt=0.2, horizon=5))
    res = sc.simulate(system, ctrl, np.asarray(x0), 10.0, 0.1)
    # Near the centre the Always ball's b = 3 - norm(p) curves as 1 / norm(p) (v'Hv in the
    # second-order row), and the braking-aware row (docs/method.md) leaves less room there
    # than the linear one: the double integrator settles within 0.1 of the centre rather
    # than on it (measured 0.009-0.1 after 5 s). Half the target's radius is the bar.
    late = np.linalg.norm(res.states[res.times >= 6.0, :2], axis=1)
    assert late.max() < 0.25, "the robot must reach the centre and wait there"
    assert res.solver_failures_detail() == []
    assert res.metrics.solver_failures == 0
    assert SOLVER_NORM_EPS <= 0.05  # the documented bound of the conservatism (docs/method.md)


def test_every_failed_step_is_listed_with_time_and_status():
    system = single_integrator(2)
    phi = sc.parse("F[0, 2] (norm([x, y] - [3, 0]) <= 0.5) & "
                   "G[0, 2] (norm([x, y] - [1.5, 0.2]) >= 0.5)")
    cfg = ProgramConfig(step_dt=0.1, ipopt={"ipopt.max_iter": 1})
    res = sc.simulate(system, DecompositionController(system, phi, 0.1, cfg), np.zeros(2),
                      2.0, 0.1)
    failed = [(k, s) for k, s in enumerate(res.steps) if not s.success]
    assert len(failed) > 5
    detail = res.to_dict()["solver_failures_detail"]
    assert [d["t"] for d in detail] == pytest.approx([res.times[k] for k, _ in failed])
    assert all(d["status"] == s.status and d["iterations"] == s.iterations
               for d, (_, s) in zip(detail, failed, strict=True))
    assert '"solver_failures_detail"' in res.to_json()
    lines = run_warnings(res, shown=3)
    assert lines[0].startswith(f"{len(failed)} solver failures")
    assert failed[0][1].status in lines[1] and f"t={res.times[failed[0][0]]:g} s" in lines[1]
    assert lines[4] == f"  ... {len(failed) - 3} more"
