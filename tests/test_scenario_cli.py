"""Scenario files (validation with clear errors) and the command line."""

import json

import pytest
from click.testing import CliRunner

from stlcontrol.cli import main
from stlcontrol.errors import ScenarioError
from stlcontrol.scenario import load_scenario, parse_scenario, shipped_scenarios

GOOD = """
name = "tiny"
[system]
kind = "double_integrator"
dim = 2
[simulation]
x0 = [0, 0, 0, 0]
t_final = 6.0
dt = 0.1
[spec]
text = "F[2, 6] (norm(p - [1.5, 0.5]) <= 0.5)"
[[regions]]
name = "goal"
center = [1.5, 0.5]
radius = 0.5
[controller]
horizon = 8
K_v = 0.5
"""


def _write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_shipped_scenarios_load():
    names = shipped_scenarios()
    assert {"paper", "warehouse", "unicycle"} <= set(names)
    paper = load_scenario("paper")
    assert paper.x0 == (0.0, 0.0, 0.0, 0.0) and paper.t_final == 150.0 and paper.dt == 0.1
    assert [r.name for r in paper.regions] == ["reach1", "reach2", "avoid1", "avoid2",
                                                "reach3"]
    assert paper.system().u_max == (1.0, 1.0)


@pytest.mark.parametrize("edit, key_text", [
    (("K_v = 0.5", "K_v = 0.5\nspeed = 3"), "unknown key controller.'speed'"),
    (("dt = 0.1", "dt = -0.1"), "simulation.dt = -0.1 must be positive"),
    (("dt = 0.1", "dt = 'fast'"), "simulation.dt = 'fast' is not a positive number"),
    (("x0 = [0, 0, 0, 0]", "x0 = [0, 0]"), "simulation.x0 has 2 entries"),
    (("radius = 0.5", "radius = 0"), "regions[0].radius = 0 must be positive"),
    (("horizon = 8", "horizon = 0"), "[controller]: horizon must be a positive integer"),
    (("[2, 6]", "[6, 2]"), "interval needs a <= b"),
    (("norm(p", "norm(q"), "unknown signal 'q'"),
    (('kind = "double_integrator"', 'kind = "submarine"'), "submarine"),
    (("[simulation]", "colour = 1\n[simulation]"), "[system]: unknown parameter 'colour'"),
    (('name = "tiny"', 'name = "tiny"\ncolour = 1'), "unknown key 'colour'"),
    (("F[2, 6]", "F[2.05, 6]"), "not a whole number of steps of simulation.dt = 0.1"),
    (("K_v = 0.5", "K_v = 0.5\nQ = [1, 2, 3]"), "controller.Q = [1, 2, 3] must be"),
    (("K_v = 0.5", "K_v = 0.5\nQ = [1, 'a']"), "controller.Q = [1, 'a'] must be"),
    (("[controller]", "[cbf_design]\nmargin = -1.0\n[controller]"),
     "[cbf_design]: margin must be a number >= 0"),
    (("[controller]", "[milp]\nsides = 2\n[controller]"), "milp.sides = 2 must be"),
    (("[controller]", "[milp]\ntime_limit = -1\n[controller]"), "milp.time_limit = -1"),
    (("[controller]", "[milp]\nmode = 'foo'\n[controller]"), "milp.mode = 'foo'"),
    (("[controller]", "[milp]\ngrid_dt = 0.15\n[controller]"), "milp.grid_dt = 0.15"),
    (("center = [1.5, 0.5]", "center = [1.5]"), "regions[0].center = [1.5] has 1"),
    (("F[2, 6] (", "(F[0, 1] (x >= 0)) U[0, 2] ("), "outside the supported fragment"),
])
def test_bad_scenario_names_the_key_and_the_file(tmp_path, edit, key_text):
    old, new = edit
    assert old in GOOD
    p = _write(tmp_path, GOOD.replace(old, new, 1))
    with pytest.raises(ScenarioError) as err:
        load_scenario(p)
    msg = str(err.value)
    assert str(p) in msg
    assert key_text in msg


#: The [[regions]] tables of the shipped scenarios before their regions were read from the
#: spec (inputs, copied from the files): (name, kind, shape, geometry).
FORMER_REGIONS = {
    "paper": [
        ("R1", "target", "ball", {"center": (10.0, 5.0), "radius": 1.5}),
        ("R2", "target", "ball", {"center": (10.0, 15.0), "radius": 1.5}),
        ("R3", "target", "ball", {"center": (0.0, 15.0), "radius": 1.5}),
        ("O1", "obstacle", "ball", {"center": (5.0, 3.0), "radius": 2.5}),
        ("O2", "obstacle", "ball", {"center": (5.0, 15.0), "radius": 2.5}),
    ],
    "stlpy-door-puzzle": [
        ("goal", "target", "box", {"bounds": (14.1, 14.9, 4.1, 5.9)}),
        ("obs1", "obstacle", "box", {"bounds": (8.0, 15.01, -0.01, 4.0)}),
        ("obs2", "obstacle", "box", {"bounds": (8.0, 15.01, 6.0, 10.01)}),
        ("obs3", "obstacle", "box", {"bounds": (3.5, 5.0, -0.01, 2.5)}),
        ("obs4", "obstacle", "box", {"bounds": (-0.01, 2.5, 4.0, 6.0)}),
        ("obs5", "obstacle", "box", {"bounds": (3.5, 5.0, 7.5, 10.01)}),
        ("door1", "obstacle", "box", {"bounds": (12.8, 14.0, 3.99, 6.01)}),
        ("door2", "obstacle", "box", {"bounds": (11.5, 12.7, 3.99, 6.01)}),
        ("key1", "target", "box", {"bounds": (1.0, 2.0, 1.0, 2.0)}),
        ("key2", "target", "box", {"bounds": (1.0, 2.0, 8.0, 9.0)}),
    ],
    "stlpy-either-or": [
        ("goal", "target", "box", {"bounds": (7.0, 8.0, 8.0, 9.0)}),
        ("target1", "target", "box", {"bounds": (1.0, 2.0, 6.0, 7.0)}),
        ("target2", "target", "box", {"bounds": (7.0, 8.0, 4.5, 5.5)}),
        ("obstacle", "obstacle", "box", {"bounds": (3.0, 5.0, 4.0, 6.0)}),
    ],
    "stlpy-multitarget": [
        ("obs1", "obstacle", "box", {"bounds": (4.93932, 6.93932, 6.4367, 8.4367)}),
        ("t1_1", "target", "box", {"bounds": (5.42487, 6.42487, 4.90395, 5.90395)}),
        ("t1_2", "target", "box", {"bounds": (3.81289, 4.81289, 5.81305, 6.81305)}),
        ("t2_1", "target", "box", {"bounds": (3.93828, 4.93828, 8.02596, 9.02596)}),
        ("t2_2", "target", "box", {"bounds": (8.67296, 9.67296, 3.45097, 4.45097)}),
        ("t3_1", "target", "box", {"bounds": (7.12553, 8.12553, 4.76005, 5.76005)}),
        ("t3_2", "target", "box", {"bounds": (5.1124, 6.1124, 8.33037, 9.33037)}),
        ("t4_1", "target", "box", {"bounds": (0.639325, 1.63932, 0.784164, 1.78416)}),
        ("t4_2", "target", "box", {"bounds": (0.181966, 1.18197, 7.49358, 8.49358)}),
        ("t5_1", "target", "box", {"bounds": (7.00341, 8.00341, 7.83011, 8.83011)}),
        ("t5_2", "target", "box", {"bounds": (8.80757, 9.80757, 7.19243, 8.19243)}),
    ],
    "stlpy-narrow-passage": [
        ("goal1", "target", "box", {"bounds": (7.0, 8.0, 8.0, 9.0)}),
        ("goal2", "target", "box", {"bounds": (9.5, 10.5, 1.5, 2.5)}),
        ("obs1", "obstacle", "box", {"bounds": (2.0, 5.0, 4.0, 6.0)}),
        ("obs2", "obstacle", "box", {"bounds": (5.5, 9.0, 3.8, 5.7)}),
        ("obs3", "obstacle", "box", {"bounds": (4.6, 8.0, 0.5, 3.5)}),
        ("obs4", "obstacle", "box", {"bounds": (2.2, 4.4, 6.4, 11.0)}),
    ],
    "stlpy-nonlinear-reach-avoid": [
        ("goal", "target", "ball", {"center": (7.5, 8.5), "radius": 0.75}),
        ("O", "obstacle", "ball", {"center": (3.5, 5.0), "radius": 1.5}),
    ],
    "stlpy-reach-avoid": [
        ("goal", "target", "box", {"bounds": (7.0, 8.0, 8.0, 9.0)}),
        ("obstacle", "obstacle", "box", {"bounds": (3.0, 5.0, 4.0, 6.0)}),
    ],
    "unicycle": [
        ("A", "target", "ball", {"center": (7.0, 1.0), "radius": 1.0}),
        ("B", "target", "ball", {"center": (6.0, 8.0), "radius": 1.0}),
        ("O1", "obstacle", "ball", {"center": (3.5, 0.5), "radius": 1.2}),
        ("O2", "obstacle", "ball", {"center": (6.5, 4.5), "radius": 1.0}),
    ],
    "warehouse": [
        ("A", "target", "ball", {"center": (8.0, 1.5), "radius": 1.0}),
        ("B", "target", "ball", {"center": (8.0, 9.0), "radius": 1.0}),
        ("C", "target", "ball", {"center": (2.0, 9.0), "radius": 1.0}),
        ("P1", "obstacle", "ball", {"center": (4.5, 1.5), "radius": 1.2}),
        ("P2", "obstacle", "ball", {"center": (8.0, 5.5), "radius": 1.2}),
        ("P3", "obstacle", "ball", {"center": (5.0, 8.5), "radius": 1.0}),
    ],
}


def test_every_shipped_scenario_draws_the_regions_its_regions_tables_drew():
    assert set(FORMER_REGIONS) == set(shipped_scenarios())
    for name, former in FORMER_REGIONS.items():
        drawn = load_scenario(name).regions
        for rname, kind, shape, geometry in former:
            same = [r for r in drawn if (r.kind, r.shape) == (kind, shape)
                    and all(getattr(r, k) == pytest.approx(v, rel=1e-5, abs=1e-9)
                            for k, v in geometry.items())]
            assert len(same) == 1, f"{name}: {rname} is not drawn (or drawn twice)"


def _region_entry(center="[1.5, 0.5]", radius="0.5", extra=""):
    return GOOD.replace('name = "goal"\ncenter = [1.5, 0.5]\nradius = 0.5',
                        f'name = "F1"\ncenter = {center}\nradius = {radius}{extra}')


@pytest.mark.parametrize("center, radius, extra, key, values", [
    ("[1.5, 0.6]", "0.5", "", "regions[0].center = [1.5, 0.6]", "center [1.5, 0.5]"),
    ("[1.5, 0.5]", "0.4", "", "regions[0].radius = 0.4", "radius 0.5"),
    ("[1.5, 0.5]", "0.5", '\nshape = "box"\nbounds = [1, 2, 0, 1]', None, None),
])
def test_a_regions_entry_naming_a_spec_region_must_agree_with_it(tmp_path, center, radius,
                                                                 extra, key, values):
    text = _region_entry(center, radius, extra)
    if "bounds" in extra:  # a box: no center nor radius
        text = text.replace(f"center = {center}\nradius = {radius}\n", "")
        key, values = "regions[0].shape = 'box'", "shape 'ball'"
    p = _write(tmp_path, text)
    with pytest.raises(ScenarioError) as err:
        load_scenario(p)
    msg = str(err.value)
    assert str(p) in msg and key in msg and values in msg and "F1" in msg


def test_a_regions_entry_that_agrees_is_drawn_once_with_its_kind(tmp_path):
    scen = load_scenario(_write(tmp_path, _region_entry("[1.50001, 0.5]", "0.5",
                                                        '\nkind = "obstacle"')))
    assert [(r.name, r.kind, r.center) for r in scen.regions] == [
        ("F1", "obstacle", (1.5, 0.5))]
    # another name: drawn as well (the spec's region first)
    scen = load_scenario(_write(tmp_path, GOOD))
    assert [r.name for r in scen.regions] == ["F1", "goal"]


def test_bad_formula_in_scenario_shows_a_caret(tmp_path):
    p = _write(tmp_path, GOOD.replace("F[2, 6] (", "F[2, 6 ("))
    with pytest.raises(ScenarioError) as err:
        load_scenario(p)
    assert "^" in str(err.value) and "line 1, column" in str(err.value)


def test_unknown_scenario_name_lists_the_shipped_ones():
    with pytest.raises(ScenarioError, match="paper"):
        load_scenario("no_such_scenario")


def test_missing_section():
    with pytest.raises(ScenarioError, match=r"missing table \[spec\]"):
        parse_scenario({"system": {"kind": "double_integrator"},
                        "simulation": {"x0": [0, 0, 0, 0], "t_final": 1.0, "dt": 0.1}}, "x")


def test_cli_run_writes_results(tmp_path):
    p = _write(tmp_path, GOOD)
    out = tmp_path / "out"
    res = CliRunner().invoke(main, ["run", str(p), "--out", str(out)])
    assert res.exit_code == 0, res.output
    data = json.loads((out / "results.json").read_text())
    assert data["satisfied"] is True
    assert data["solver_failures"] == 0
    for key in ("robustness", "violating_samples", "distance", "task_times", "solve_time_ms",
                "total_time_s"):
        assert key in data
    assert {"median", "p99"} <= set(data["solve_time_ms"])
    lines = (out / "trajectory.csv").read_text().splitlines()
    assert lines[0].startswith("t,x,y,vx,vy,ux,uy") and len(lines) == 62
    for fig in ("trajectory.png", "cbf.png", "robustness.png"):
        assert (out / fig).stat().st_size > 1000
    assert "distance" in res.output


def test_cli_run_bad_scenario_exits_2(tmp_path):
    p = _write(tmp_path, GOOD.replace("K_v = 0.5", "K_v = 'x'"))
    res = CliRunner().invoke(main, ["run", str(p), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert "controller.K_v" in res.output


def test_cli_check_prints_decomposition_and_fragment_errors(tmp_path):
    res = CliRunner().invoke(main, ["check", "F[0, 2] (x >= 1) & (y >= 0) U[1, 2] (x <= 3)"])
    assert res.exit_code == 0, res.output
    assert "Eventually part (2 tasks)" in res.output
    assert "G[0, 2] (y >= 0)" in res.output  # sound rewriting for the standard Until
    res = CliRunner().invoke(main, ["check", "(F[0, 1] (x >= 0)) U[0, 2] (x >= 1)"])
    assert res.exit_code == 0
    assert "outside the supported fragment" in res.output
    trace = _write(tmp_path, "x,y\n0,1\n2,1\n0.5,1\n", "t.csv")
    res = CliRunner().invoke(main, ["check", "F[0, 2] (x >= 1)", "--trace", str(trace),
                                    "--dt", "1"])
    assert "robustness at t=0: 1" in res.output and "satisfied: True" in res.output
    res = CliRunner().invoke(main, ["check", "F[0, 2] (x >= "])
    assert res.exit_code == 2 and "^" in res.output


def test_cli_compare_runs_methods(tmp_path):
    p = _write(tmp_path, GOOD)
    out = tmp_path / "cmp"
    res = CliRunner().invoke(main, ["compare", str(p), "--methods",
                                    "decomposition,robustness", "--out", str(out)])
    assert res.exit_code == 0, res.output
    data = json.loads((out / "comparison.json").read_text())
    assert set(data) == {"decomposition", "robustness"}
    for method in data.values():
        assert {"satisfied", "distance", "solve_time_ms", "total_time_s"} <= set(method)
    assert (out / "trajectories.png").exists() and (out / "panels.png").exists()
    assert (out / "comparison.csv").read_text().startswith("metric,decomposition,robustness")
    res = CliRunner().invoke(main, ["compare", str(p), "--methods", "magic"])
    assert res.exit_code == 2 and "magic" in res.output


def test_cli_run_constant_predicate_is_a_clear_error(tmp_path):
    p = _write(tmp_path, GOOD.replace('text = "F[2, 6] (norm(p - [1.5, 0.5]) <= 0.5)"',
                                      'text = "F[2, 6] (norm(p - [1.5, 0.5]) <= 0.5) & '
                                      'G[0, 6] (2 >= 1)"'))
    res = CliRunner().invoke(main, ["run", str(p), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2, res.output
    assert "does not depend on the state" in res.output and "2 >= 1" in res.output
