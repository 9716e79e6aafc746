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


# -- the deepen rule (supervisor/deepen.py) ---------------------------------------------

from stlcontrol.control.supervisor import SupervisorConfig  # noqa: E402
from stlcontrol.control.supervisor.deepen import deepen_step  # noqa: E402

TWO = decompose("F[0, 10] (x >= 1) & F[0, 20] (y >= 1)").eventually
NAMES = tuple(t.name for t in TWO)
WINDOWS = ((0.0, 10.0), (0.0, 20.0))
CFG = SupervisorConfig()  # pull_slack 2


def _deepen(deepening, old, new, rho, t, travel=(1.0, float("nan")), stalled=False,
            goal=0.5):
    return deepen_step(CFG, TWO, NAMES, goal, deepening, old, new, WINDOWS, (False, False),
                       np.asarray(rho, float), t, 0.1, travel, stalled)


def test_a_task_just_met_starts_to_deepen_and_stops_at_its_margin():
    k, ev = _deepen(None, (None, None), (3.0, None), [0.05, -1.0], 3.0)
    assert k == 0 and ev[0].kind == "deepen"
    k, ev = _deepen(0, (3.0, None), (3.0, None), [0.3, -1.0], 4.0)
    assert k == 0 and not ev
    k, ev = _deepen(0, (3.0, None), (3.0, None), [0.5, -1.0], 5.0)
    assert k is None and ev[0].kind == "deepen_end" and "margin reached" in ev[0]


def test_deepening_is_off_without_a_margin_goal_or_time_left():
    assert _deepen(None, (None, None), (3.0, None), [0.05, -1.0], 3.0, goal=0.0) == (None, [])
    # met in the last step of its window: nothing to gain
    assert _deepen(None, (None, None), (9.95, None), [0.05, -1.0], 9.95)[0] is None
    k, ev = _deepen(0, (3.0, None), (3.0, None), [0.2, -1.0], 9.95)
    assert k is None and "window closes" in ev[0]
    k, ev = _deepen(0, (3.0, None), (3.0, None), [0.2, -1.0], 5.0, stalled=True)
    assert k is None and "no deeper point" in ev[0]


@pytest.mark.parametrize("t, pressing", [(3.5, False), (4.5, True)])
def test_deepening_ends_when_another_deadline_presses(t, pressing):
    """F2 is 8 l away at speed 1 l/s: 8 s of travel; it presses once 2 x 8 s exceeds the
    time to its deadline (20 - t): at 4.5 s (15.5 s left) it does, at 3.5 s (16.5 s) not."""
    k, ev = _deepen(0, (3.0, None), (3.0, None), [0.2, -8.0], t)
    assert (k is None) == pressing
    if pressing:
        assert "F2's deadline presses" in ev[0]


def test_deepening_raises_the_robustness_of_an_eventually_task():
    """With a margin goal the met task is pulled on into its region while the window is
    open: the spec's robustness (bound by how deep the goal is entered) rises well above
    the soft margin's alone; measured on the simulated trajectory."""
    soft, _ = _run(margin_goal=0.6, margin_weight=100.0)
    events = [e for s in soft.steps for e in s.events]
    assert any(e.kind == "deepen" for e in events)
    task = decompose(SPEC).eventually[0]
    from stlcontrol.stl.semantics import robustness

    assert float(robustness(task.formula, soft.trace(), 0.1)[0]) > 0.2  # 0.4 l of 0.5 l
    assert soft.metrics.violating_samples == 0 and soft.metrics.solver_failures == 0
