"""The pull that grows as a deadline nears (issue 9, item 6): the rule as a pure function,
the program's per-step multiplier, and a closed loop where it makes the difference."""

import casadi as ca
import numpy as np
import pytest

import stlcontrol as sc
from stlcontrol.control.decomposition import DecompositionController
from stlcontrol.control.defaults import default_config
from stlcontrol.control.problem import StepParameters
from stlcontrol.control.program import ProgramConfig
from stlcontrol.control.scales import travel_scales
from stlcontrol.control.supervisor import PULL_SLACK, pull_weight
from stlcontrol.dynamics.models import double_integrator, single_integrator, unicycle
from stlcontrol.errors import ConfigError
from stlcontrol.stl.decompose import decompose

NAN = float("nan")


def test_pull_weight_rule():
    # 4 m at 1 m/s is 4 s of travel; with 20 s left the fixed pull is enough
    assert pull_weight(4.0, 20.0, 1.0, NAN, 4.0) == 1.0
    # with 4 s left: slack * T_need / T_left = 2
    assert pull_weight(4.0, 4.0, 1.0, NAN, 4.0) == pytest.approx(PULL_SLACK)
    # capped, and off with pull_max 1, once the task holds, or without scales
    assert pull_weight(4.0, 0.5, 1.0, NAN, 4.0) == 4.0
    assert pull_weight(4.0, 0.5, 1.0, NAN, 1.0) == 1.0
    assert pull_weight(-0.2, 0.5, 1.0, NAN, 4.0) == 1.0
    assert pull_weight(4.0, 0.5, NAN, NAN, 4.0) == 1.0
    assert pull_weight(4.0, 0.5, float("inf"), NAN, 4.0) == 1.0
    # second order: rest to rest in 2 sqrt(d / a) = 4 s for d = 4, a = 1
    assert pull_weight(4.0, 8.0, NAN, 1.0, 4.0, slack=1.0) == 1.0
    assert pull_weight(4.0, 2.0, NAN, 1.0, 4.0, slack=1.0) == pytest.approx(2.0)


def test_travel_scales_of_the_models():
    s, a = travel_scales(single_integrator(2), np.zeros(2))
    assert s == pytest.approx(np.sqrt(2)) and np.isnan(a)
    s, a = travel_scales(double_integrator(2), np.zeros(4))
    assert np.isnan(s) and a == pytest.approx(np.sqrt(2))
    s, a = travel_scales(unicycle(), np.zeros(3))
    assert s == pytest.approx(1.0) and np.isnan(a)


def test_pull_max_is_checked():
    with pytest.raises(ConfigError, match="pull_max must be a number >= 1, got 0.5"):
        ProgramConfig(pull_max=0.5)


def test_the_multiplier_scales_the_potential_and_its_residual():
    spec = "F[0, 5] (norm([x, y] - [3, 0]) <= 0.5)"
    ctrl = DecompositionController(double_integrator(2), spec, 0.1,
                                   ProgramConfig(horizon=4, K_F=2.0))
    prog = ctrl.program.problem
    f = ca.Function("j", [prog.w, prog.p], [prog.J, 0.5 * ca.sumsqr(prog.residuals)])
    rng = np.random.default_rng(0)
    w = rng.normal(size=prog.w.numel())
    z = np.zeros((3, prog.n_c, prog.N + 1))
    x0 = np.zeros(4)

    def params(mask, pull):
        return prog.pack(StepParameters(x0, mask, z, z[0], None, pull))

    def j(pull):
        return [float(v) for v in f(w, params(np.ones(prog.n_e), pull))]

    j1, r1 = j(1.0)
    j3, r3 = j(3.0)
    assert j1 == pytest.approx(r1) and j3 == pytest.approx(r3)
    # only the potential grows: J(3) - J(1) = 2 * potential(1) = 2 * (J(1) - input cost)
    j_no_pull = float(f(w, params(np.zeros(prog.n_e), 1.0))[0])
    assert j3 - j1 == pytest.approx(2.0 * (j1 - j_no_pull), rel=1e-9)


def _tight(pull_max):
    """A double integrator 8 m from a goal with 5 s to get there: a strong motion cost (the
    damper K_v = K_F on speeds in units of l / tau, twice the default) slows the fixed pull
    too much."""
    text = "F[0, 5] (norm([x, y] - [8, 0]) <= 0.5)"
    system = double_integrator(2)
    cfg = default_config(system, decompose(text), np.zeros(4), 0.1, pull_max=pull_max,
                         K_v=10.0)
    ctrl = DecompositionController(system, text, 0.1, cfg)
    res = sc.simulate(system, ctrl, np.zeros(4), 6.0, 0.1)
    return float(sc.robustness(sc.parse(text), res.trace(), 0.1)[0]), res


def test_growing_pull_meets_a_tight_deadline_the_fixed_pull_misses():
    assert _tight(1.0)[0] < 0
    assert _tight(4.0)[0] > 0


def test_each_steps_pull_is_recorded_in_the_result_and_the_csv(tmp_path):
    _, fixed = _tight(1.0)
    assert np.all(fixed.pulls() == 1.0)
    _, grown = _tight(4.0)
    w = grown.pulls()
    assert w.shape == (len(grown.steps),)
    assert np.all((w >= 1.0) & (w <= 4.0))
    assert w.max() > 1.5  # the tight deadline makes it grow
    grown.to_csv(tmp_path / "t.csv")
    rows = np.genfromtxt(tmp_path / "t.csv", delimiter=",", names=True)
    np.testing.assert_allclose(rows["pull"][:-1], w, rtol=1e-3)
    assert np.isnan(rows["pull"][-1])  # the last row holds only the final state


def test_every_solve_of_a_step_uses_the_steps_pull():
    """The warm, cold and multi-start solves of one step all get the supervisor's pull
    (the multi-start once compared candidates solved with pull 1 against the warm one)."""
    from dataclasses import replace

    text = "F[0, 5] (norm([x, y] - [8, 0]) <= 0.5) & G[0, 5] (norm([x, y] - [4, 0]) >= 1)"
    system = double_integrator(2)
    ctrl = DecompositionController(system, text, 0.1, ProgramConfig(step_dt=0.1))
    seen = []
    solve = ctrl.program.solve

    def spy(params, start=None):
        seen.append(params.pull)
        return solve(params, start)

    ctrl.program.solve = spy
    x0 = np.zeros(4)
    state = ctrl.init(x0)
    sup = ctrl.supervisor
    decision, _ = sup.step(state.supervisor, sup.measure(x0), 0.0)
    decision = replace(decision, restart=True, pull=3.0)
    step = ctrl.solve_step(x0, decision, None)
    assert len(seen) == 1 + 3 ** system.m  # the first solve and every constant guess
    assert set(seen) == {3.0}
    assert [a.start for a in step.attempts] == ["cold"] + ["multi-start"] * 3 ** system.m
    assert step.result.success
