"""Uncertainty in simulate: each kind checked against its closed-form effect on simple plants."""

from __future__ import annotations

import numpy as np
import pytest

import stlcontrol as sc
from stlcontrol.control.base import StepInfo, StepOutput
from stlcontrol.dynamics import double_integrator, single_integrator, unicycle
from stlcontrol.errors import STLError
from stlcontrol.sim.uncertainty import Plant, Pulse, Uncertainty, UncertaintyError


class ConstantInput:
    """A controller that applies a fixed input and records what it saw."""

    name = "constant"

    def __init__(self, u, system):
        self.u = np.asarray(u, float)
        self.system = system
        self.seen: list[np.ndarray] = []

    def init(self, x0, t0=0.0):
        return None

    def step(self, state, x, t):
        self.seen.append(np.array(x, float))
        info = StepInfo(success=True, status="ok", iterations=0, slack=0.0, solve_time_s=0.0)
        return StepOutput(u=self.u.copy(), info=info, state=None)


SPEC = sc.parse("G[0, 1] (x >= -1000)")


def run(system, u, unc, t_final=2.0, dt=0.1, x0=None):
    ctrl = ConstantInput(u, system)
    x0 = np.zeros(system.n) if x0 is None else np.asarray(x0, float)
    res = sc.simulate(system, ctrl, x0, t_final, dt, spec=SPEC, uncertainty=unc)
    return res, ctrl


def test_inactive_uncertainty_is_the_nominal_run():
    sys_ = double_integrator(2)
    nominal, _ = run(sys_, [0.3, -0.2], None)
    same, _ = run(sys_, [0.3, -0.2], Uncertainty(seed=7))
    np.testing.assert_array_equal(nominal.states, same.states)
    assert same.uncertainty["seed"] == 7 and not nominal.uncertainty


def test_zero_noise_plant_matches_the_model_step_for_nonlinear_systems():
    sys_ = unicycle(v_max=2.0, omega_max=2.0)
    plant = Plant(sys_, 0.1, Uncertainty(drag={"x": 0.0}))
    x, u = np.array([0.0, 0.0, 0.3]), np.array([1.0, 0.5])
    # exact solution of the unicycle under constant (v, omega)
    th1 = 0.3 + 0.05
    expected = [1.0 / 0.5 * (np.sin(th1) - np.sin(0.3)), -1.0 / 0.5 * (np.cos(th1) - np.cos(0.3)),
                th1]
    np.testing.assert_allclose(plant.step(x, u, 0.0), expected, atol=1e-7)


def test_same_seed_same_run_other_seed_other_run():
    sys_ = double_integrator(2)
    a, _ = run(sys_, [0.0, 0.0], Uncertainty(process_noise=0.5, seed=3))
    b, _ = run(sys_, [0.0, 0.0], Uncertainty(process_noise=0.5, seed=3))
    c, _ = run(sys_, [0.0, 0.0], Uncertainty(process_noise=0.5, seed=4))
    np.testing.assert_array_equal(a.states, b.states)
    assert not np.allclose(a.states, c.states)


@pytest.mark.parametrize("kind", ["gaussian", "uniform"])
def test_process_noise_has_the_stated_variance(kind):
    # single integrator, u = 0: x_{k+1} = x_k + dt w_k, so Var x_K = K dt^2 var(w)
    sys_ = single_integrator(1)
    level, dt, K = 2.0, 0.1, 50
    plant = Plant(sys_, dt, Uncertainty(process_noise=level, process_noise_kind=kind, seed=1))
    finals = []
    for _ in range(2000):
        x = np.zeros(1)
        for k in range(K):
            x = plant.step(x, np.zeros(1), k * dt)
        finals.append(x[0])
    var_w = level**2 if kind == "gaussian" else level**2 / 3
    assert np.var(finals) == pytest.approx(K * dt**2 * var_w, rel=0.1)
    assert abs(np.mean(finals)) < 0.1


def test_measurement_noise_reaches_the_controller_not_the_scored_trace():
    sys_ = single_integrator(1)
    res, ctrl = run(sys_, [0.0], Uncertainty(measurement_noise=0.3, seed=2))
    np.testing.assert_array_equal(res.states, 0.0)  # true state never moves
    seen = np.array(ctrl.seen).ravel()
    assert 0.2 < np.std(seen) < 0.4


def test_drag_input_gain_and_pulses_have_their_closed_form_effect():
    sys_ = double_integrator(1)
    res, _ = run(sys_, [0.0], Uncertainty(drag={"vx": 0.5}), t_final=2.0,
                 x0=[0.0, 1.0])
    np.testing.assert_allclose(res.states[-1, 1], np.exp(-0.5 * 2.0), rtol=1e-9)
    s1 = single_integrator(1)
    res, _ = run(s1, [1.0], Uncertainty(input_gain=0.5), t_final=2.0)
    np.testing.assert_allclose(res.states[-1, 0], 1.0, rtol=1e-9)
    res, _ = run(s1, [0.0], Uncertainty(pulses=(Pulse(0.5, 1.0, (2.0,)),)), t_final=2.0)
    np.testing.assert_allclose(res.states[-1, 0], 1.0, rtol=1e-9)


def test_input_noise_is_added_to_the_applied_input():
    s1 = single_integrator(1)
    res, _ = run(s1, [0.0], Uncertainty(input_noise=1.0, seed=5), t_final=10.0)
    steps = np.diff(res.states[:, 0]) / 0.1
    assert 0.8 < np.std(steps) < 1.2


@pytest.mark.parametrize("kwargs, field", [
    ({"process_noise": -1.0}, "process_noise"),
    ({"process_noise_kind": "cauchy"}, "process_noise_kind"),
    ({"input_gain": 0.0}, "input_gain"),
    ({"drag": {"nope": 0.1}}, "nope"),
    ({"measurement_noise": [0.1, 0.2, 0.3]}, "measurement_noise"),
    ({"seed": -3}, "seed"),
])
def test_bad_uncertainty_names_the_field(kwargs, field):
    with pytest.raises(UncertaintyError, match=field) as info:
        Plant(double_integrator(1), 0.1, Uncertainty(**kwargs))
    assert isinstance(info.value, STLError)
