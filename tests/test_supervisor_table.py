"""The scenario's [supervisor] table: every threshold settable, checked, recorded."""

import pytest

from stlcontrol.errors import ScenarioError
from stlcontrol.runner import build_controller
from stlcontrol.scenario import load_scenario

BASE = """
name = "t"
[system]
kind = "double_integrator"
[simulation]
x0 = [0.0, 0.0, 0.0, 0.0]
t_final = 2.0
dt = 0.1
[spec]
text = "F[0, 2] (norm([x, y] - [1, 0]) <= 0.5) & G[0, 2] (norm([x, y] - [0.5, 0.6]) >= 0.2)"
"""


def _write(tmp_path, extra):
    path = tmp_path / "s.toml"
    path.write_text(BASE + extra)
    return path


def test_a_supervisor_table_sets_the_thresholds_and_the_results_record_them(tmp_path):
    scen = load_scenario(str(_write(tmp_path, "[supervisor]\nstall_window = 2.5\n"
                                              "commit_margin = 0.1\ntangent_weight = 0\n")))
    ctrl = build_controller(scen)
    sup = ctrl.settings["supervisor"]
    assert (sup["stall_window"], sup["commit_margin"], sup["tangent_weight"]) == (2.5, 0.1, 0.0)
    # the rules read the window in seconds: 2.5 time scales
    tau = ctrl.settings["scales"]["time"]
    assert ctrl.supervisor.config.stall_window == pytest.approx(2.5 * tau)


def test_an_unknown_supervisor_key_is_named(tmp_path):
    with pytest.raises(ScenarioError, match="unknown key supervisor.'stall_windw'"):
        load_scenario(str(_write(tmp_path, "[supervisor]\nstall_windw = 2.5\n")))


def test_a_bad_supervisor_value_is_named(tmp_path):
    with pytest.raises(ScenarioError, match=r"\[supervisor\].*stall_window must be a positive"
                                            r" number, got -1"):
        load_scenario(str(_write(tmp_path, "[supervisor]\nstall_window = -1\n")))
