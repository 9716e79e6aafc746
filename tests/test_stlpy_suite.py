"""stlpy's benchmark suite as shipped scenarios, and the problem-derived defaults."""

from dataclasses import replace

import numpy as np
import pytest

import stlcontrol as sc
from stlcontrol.control.defaults import default_config
from stlcontrol.dynamics.models import double_integrator, unicycle
from stlcontrol.runner import run_scenario
from stlcontrol.scenario import load_scenario, shipped_scenarios
from stlcontrol.stl.decompose import decompose

SUITE = [n for n in shipped_scenarios() if n.startswith("stlpy-")]


def test_the_suite_ships_and_loads():
    assert {"stlpy-reach-avoid", "stlpy-narrow-passage", "stlpy-multitarget",
            "stlpy-door-puzzle", "stlpy-nonlinear-reach-avoid"} <= set(SUITE)
    for name in SUITE:
        scen = load_scenario(name)
        assert scen.dt == 0.1
        assert scen.formula().horizon <= scen.t_final


def test_multitarget_boxes_are_stlpys_seeded_draws():
    """RandomMultitarget(1, 5, 2, seed=0) draws with numpy's legacy global generator: the
    obstacle's x, y, then every target's x, y, each uniform(0, 9)."""
    rs = np.random.RandomState(0)  # the generator np.random.seed(0) resets
    draws = [rs.uniform(0, 9) for _ in range(2 * (1 + 5 * 2))]
    text = load_scenario("stlpy-multitarget").spec_text
    ox, oy = draws[0], draws[1]
    assert f"x >= {ox!r} & x <= {ox + 2!r} & y >= {oy!r} & y <= {oy + 2!r}" in text
    for k in range(10):
        tx, ty = draws[2 + 2 * k], draws[3 + 2 * k]
        assert f"x >= {tx!r} & x <= {tx + 1!r} & y >= {ty!r} & y <= {ty + 1!r}" in text


def test_defaults_follow_the_problem():
    di = double_integrator(2, u_max=0.5)
    dec = decompose("F[0, 15] (norm([x, y] - [7.5, 8.5]) <= 0.75)")
    cfg = default_config(di, dec, np.array([1.0, 2.0, 0, 0]), 0.1)
    # scales: l = the goal's radius, tau = sqrt(l / a) with a the largest acceleration at the
    # input box's corners (0.5 sqrt(2)), inputs scaled by their bounds
    assert cfg.scales.length == pytest.approx(0.75, abs=1e-6)
    assert cfg.scales.time == pytest.approx(np.sqrt(0.75 / (0.5 * np.sqrt(2))), rel=1e-6)
    assert cfg.scales.inputs == (0.5, 0.5)
    assert cfg.Q == pytest.approx((1e-3 * cfg.K_F,) * 2)  # on the inputs over their bounds
    assert cfg.K_v == pytest.approx(cfg.K_F / 2)  # relative degree 2: a damper
    # HOCBF gains 3 / tau (the program measures time in tau), one row per term
    assert (cfg.k1, cfg.k2) == (3.0, 3.0)
    assert cfg.cbf_rows == "per_term"
    # the rule does not depend on the backend: both solve the same program
    sqp = default_config(di, dec, np.array([1.0, 2.0, 0, 0]), 0.1, solver="sqp")
    assert replace(sqp, solver="ipopt") == cfg
    assert cfg.target == 0.5  # half the goal's radius, in units of l
    # lookahead sqrt(d / u_max) with d the distance to the goal's boundary, cut to
    # [1.3, 4] tau and into 10 steps: from (1, 2), d = 9.19 - 0.75 = 8.44,
    # sqrt(8.44 / 0.5) = 4.1 s -> 4 tau = 4.12 s -> 10 steps of 0.4 s
    assert (cfg.horizon, cfg.step_dt) == (10, pytest.approx(0.4))
    # from (4.75, 8.5), d = 2.75 - 0.75 = 2, sqrt(2 / 0.5) = 2 s: 10 steps of 0.2 s
    cfg_near = default_config(di, dec, np.array([4.75, 8.5, 0, 0]), 0.1)
    assert (cfg_near.horizon, cfg_near.step_dt) == (10, pytest.approx(0.2))
    uni = unicycle(v_max=10.0, v_min=0.0, omega_max=5.0)
    cfg_u = default_config(uni, dec, np.array([1.0, 2.0, 0.0]), 0.1)
    assert cfg_u.K_v == 0.0 and cfg_u.Q == pytest.approx((1e-2, 1e-2))
    assert cfg_u.scales.time == pytest.approx(0.75 / 10)  # tau = l / v at degree 1
    # relative degree 1: the ProgramConfig gains and the composed rows are kept
    # k1 = 1 / tau, capped at 0.5 / dt (defaults.SAMPLED_GAIN): tau = 0.075 s < dt = 0.1 s
    assert (cfg_u.k1, cfg_u.cbf_rows) == (pytest.approx(0.5 * 0.075 / 0.1), "composed")
    # d / v = 0.84 s, cut to 4 tau = 0.3 s: 3 steps of the control period
    assert cfg_u.horizon * cfg_u.step_dt == pytest.approx(0.3)
    # a value given is kept; a horizon in steps keeps the control period as step
    cfg_o = default_config(di, dec, np.array([1.0, 2.0, 0, 0]), 0.1, K_v=0.25, horizon=7)
    assert (cfg_o.K_v, cfg_o.horizon, cfg_o.step_dt) == (0.25, 7, 0.1)
    # length and time scales can be set
    cfg_s = default_config(di, dec, np.array([1.0, 2.0, 0, 0]), 0.1, length_scale=2.0,
                           time_scale=3.0)
    assert (cfg_s.scales.length, cfg_s.scales.time) == (2.0, 3.0)
    with pytest.raises(ValueError, match="unknown ProgramConfig fields"):
        default_config(di, dec, np.zeros(4), 0.1, speed=3)


def test_nonlinear_reach_avoid_is_solved_with_the_defaults():
    scen = load_scenario("stlpy-nonlinear-reach-avoid")
    res = run_scenario(scen)
    assert sc.robustness(scen.formula(), res.trace(), scen.dt)[0] > 0
    assert res.metrics.solver_failures == 0


def test_multitarget_is_solved_with_the_defaults():
    """Five groups, one target of each, 25 s at <= 1 m/s: nearest-first ordering strands the
    far-left group (8 m away at t = 19 s); the tour through the tied tasks does not."""
    scen = load_scenario("stlpy-multitarget")
    res = run_scenario(scen)
    assert sc.robustness(scen.formula(), res.trace(), scen.dt)[0] > 0
    assert res.metrics.solver_failures == 0
    events = [e for s in res.steps for e in s.events]
    assert any(e.startswith("tour ") for e in events)


def test_door_puzzle_is_solved_with_the_defaults():
    """Key1, key2, then the goal behind both doors, round five boxes, in 30 s at |u| <= 0.5:
    it needs the HOCBF gains from the acceleration bound and the tangential term switched on
    from b < 1.5 (with k1 = k2 = 1 and 0.5 the robot never reaches the goal)."""
    scen = load_scenario("stlpy-door-puzzle")
    res = run_scenario(scen)
    assert sc.robustness(scen.formula(), res.trace(), scen.dt)[0] > 0
    assert res.metrics.solver_failures == 0
    assert res.metrics.violating_samples == 0
