"""The soft margin (margin_goal): off by default, and where time allows it raises the
robustness the barrier's hard margin leaves."""

import numpy as np
import pytest

import stlcontrol as sc
from stlcontrol.control.decomposition import DecompositionController
from stlcontrol.control.defaults import default_config
from stlcontrol.control.program import ProgramConfig
from stlcontrol.dynamics import double_integrator
from stlcontrol.errors import ConfigError
from stlcontrol.stl.decompose import decompose

SPEC = ("F[4, 12] (norm([x, y] - [5, 0]) <= 0.5) & G[0, 12] (vx <= 1) & G[0, 12] (vx >= -1)"
        " & G[0, 12] (vy <= 1) & G[0, 12] (vy >= -1)")


def _run(**kw):
    system = double_integrator(2, u_max=1.0)
    cfg = default_config(system, decompose(SPEC), np.zeros(4), 0.1, **kw)
    ctrl = DecompositionController(system, SPEC, 0.1, cfg)
    res = sc.simulate(system, ctrl, np.zeros(4), 12.0, 0.1, spec=sc.parse(SPEC))
    return res, ctrl


def _always_rho(res):
    from stlcontrol.stl.semantics import robustness

    task = decompose(SPEC).always[0]  # G[0, 12] (vx <= 1), the one the robot presses on
    return float(robustness(task.formula, res.trace(), 0.1)[0])


def test_the_soft_margin_raises_the_robustness_where_time_allows():
    """Without it the robot drives at the speed limit less the barrier margin (0.15 l, with
    the length scale l = 0.5, the goal's radius); with it (0.6 l = 0.3), slower, where the
    deadline leaves time. (The spec's robustness is then bound by how
    deep the goal is entered: the task counts as met at its first sample inside.)"""
    plain, _ = _run()
    soft, _ = _run(margin_goal=0.6, margin_weight=100.0)
    assert plain.metrics.satisfied and soft.metrics.satisfied
    assert soft.metrics.violating_samples == 0 and soft.metrics.solver_failures == 0
    assert _always_rho(plain) == pytest.approx(0.15 * 0.5, abs=0.01)
    assert _always_rho(soft) > 0.2
    assert soft.metrics.robustness["standard"] >= plain.metrics.robustness["standard"]


def test_off_by_default_and_the_program_is_unchanged():
    _, plain = _run()
    _, off = _run(margin_goal=0.0, margin_weight=50.0)
    _, on = _run(margin_goal=0.3)
    n_plain = plain.program.problem.residuals.numel()
    assert off.program.problem.residuals.numel() == n_plain
    prob = on.program.problem
    assert prob.residuals.numel() == n_plain + prob.n_c * prob.N


@pytest.mark.parametrize("key, value, msg", [
    ("margin_goal", -0.1, "margin_goal must be a number >= 0, got -0.1"),
    ("margin_weight", 0.0, "margin_weight must be a positive number, got 0.0"),
])
def test_margin_settings_are_checked(key, value, msg):
    with pytest.raises(ConfigError, match=msg):
        ProgramConfig(**{key: value})
