"""Up-front checks: a start in an obstacle, a deadline out of reach; warnings or --strict."""

import warnings

import numpy as np
import pytest

import stlcontrol as sc
from stlcontrol.control.precheck import least_time, precheck, warn_findings
from stlcontrol.dynamics import double_integrator, single_integrator
from stlcontrol.errors import FeasibilityWarning, PrecheckError
from stlcontrol.scenario import load_scenario
from stlcontrol.stl.decompose import decompose


def _dec(text):
    return decompose(sc.parse(text))


def test_a_start_inside_an_obstacle_is_named():
    d = _dec("F[0, 10] (norm([x, y] - [5, 0]) <= 1) & G[0, 10] (norm([x, y] - [0, 0.2]) >= 0.5)")
    found = precheck(double_integrator(2), d, np.zeros(4))
    assert [f.kind for f in found] == ["start_violation"]
    assert "'G2'" in found[0].message and "-0.3" in found[0].message


def test_an_always_task_due_later_is_not_a_start_violation():
    d = _dec("F[0, 10] (norm([x, y] - [5, 0]) <= 1) & G[5, 10] (norm([x, y] - [0, 0.2]) >= 0.5)")
    assert precheck(double_integrator(2), d, np.zeros(4)) == []


@pytest.mark.parametrize("deadline, flagged", [(3.0, True), (3.5, True), (3.7, False)])
def test_a_deadline_out_of_reach_is_flagged_and_only_then(deadline, flagged):
    # 9 m at sqrt(2) m/s^2 from rest (the corner of the input box): at least sqrt(18/1.414)
    # = 3.568 s; any controller needs that long
    d = _dec(f"F[0, {deadline}] (norm([x, y] - [10, 0]) <= 1)")
    found = precheck(double_integrator(2, u_max=1.0), d, np.zeros(4))
    assert bool(found) == flagged
    if flagged:
        assert "3.568 s" in found[0].message and f"{deadline:g} s" in found[0].message


def test_the_least_time_is_a_lower_bound_of_a_simulated_bang_bang_run():
    """Full acceleration along the line reaches the region no sooner than least_time."""
    a, d, v0, dt = 1.0, 9.0, 0.5, 1e-4
    x, v, t = 0.0, v0, 0.0
    while x < d:
        v += a * dt
        x += v * dt
        t += dt
    assert least_time(d, float("nan"), a, v0) <= t + 1e-3


def test_single_integrator_uses_the_speed():
    d = _dec("F[0, 4] (x >= 5)")
    found = precheck(single_integrator(1, u_max=1.0), d, np.zeros(1))
    assert found and "at the largest speed 1 takes at least 5 s" in found[0].message


def test_predicates_on_other_states_are_not_judged_by_distance():
    d = _dec("F[0, 0.1] (vx >= 5)")
    assert precheck(double_integrator(2), d, np.zeros(4)) == []


def test_findings_warn_or_raise_with_strict():
    d = _dec("F[0, 1] (norm([x, y] - [10, 0]) <= 1)")
    found = precheck(double_integrator(2), d, np.zeros(4))
    with pytest.warns(FeasibilityWarning, match="deadline leaves 1 s"):
        warn_findings(found)
    with pytest.raises(PrecheckError, match="F1"):
        warn_findings(found, strict=True)


def test_no_shipped_scenario_is_flagged():
    from stlcontrol.runner import build_controller

    for name in ("paper", "warehouse", "unicycle", "stlpy-reach-avoid", "stlpy-door-puzzle",
                 "stlpy-nonlinear-reach-avoid"):
        scen = load_scenario(name)
        ctrl = build_controller(scen)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            assert precheck(ctrl.system, ctrl.decomposition, np.asarray(scen.x0)) == [], name


FAR = """
name = "far"
[system]
kind = "double_integrator"
[simulation]
x0 = [0.0, 0.0, 0.0, 0.0]
t_final = 1.0
dt = 0.1
[spec]
text = "F[0, 1] (norm([x, y] - [10, 0]) <= 1)"
"""


def test_the_cli_warns_and_with_strict_stops_before_the_run(tmp_path):
    from click.testing import CliRunner

    from stlcontrol.cli import main

    path = tmp_path / "far.toml"
    path.write_text(FAR)
    res = CliRunner().invoke(main, ["run", str(path), "--out", str(tmp_path / "o"),
                                    "--no-figures", "--strict"])
    assert res.exit_code == 2
    assert "up-front checks failed" in res.output and "'F1'" in res.output
    assert not (tmp_path / "o" / "results.json").exists()
    res = CliRunner().invoke(main, ["run", str(path), "--out", str(tmp_path / "o"),
                                    "--no-figures"])
    assert res.exit_code == 0
    assert "warning: Eventually task 'F1' is 9 away" in res.output
