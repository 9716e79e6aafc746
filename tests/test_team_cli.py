"""`stlcontrol run` on team scenarios: the dispatch, the files, and errors that name the
agent (exit status 2)."""

from __future__ import annotations

import csv
import json

from click.testing import CliRunner

from stlcontrol.cli import main

TEAM = """
[team]
count = 3
system = { kind = "double_integrator", dim = 2, u_max = 1.0 }
layout = "circle"
radius = 4.0
goals = "antipodal"
separation = 0.5

[simulation]
t_final = 20.0
dt = 0.1

[spec]
each = "F[0, 18] norm(p - {goal}) <= 0.4"
"""


def test_run_dispatches_a_shipped_team_scenario(tmp_path):
    out = tmp_path / "o"
    res = CliRunner().invoke(main, ["run", "team-rendezvous-4", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "tasks satisfied" in res.output
    data = json.loads((out / "results.json").read_text())
    m = data["metrics"]
    assert m["satisfied"] and m["collisions_between_samples"] == 0
    assert m["solver_failures"] == 0 and m["min_distance"] >= 0.5
    assert {t["task"] for t in data["tasks"]} == {"pair (r1, r4)", "pair (r2, r3)"}
    assert (out / "trajectory.png").stat().st_size > 0
    with open(out / "trajectory.csv") as fh:
        header = next(csv.reader(fh))
    assert header[:3] == ["t", "r1.x", "r1.y"] and "r4.ux" in header


def test_run_a_team_file_and_no_figures(tmp_path):
    p = tmp_path / "team.toml"
    p.write_text(TEAM)
    out = tmp_path / "o"
    res = CliRunner().invoke(main, ["run", str(p), "--out", str(out), "--no-figures"])
    assert res.exit_code == 0, res.output
    assert sorted(f.name for f in out.iterdir()) == ["results.json", "trajectory.csv"]
    assert json.loads((out / "results.json").read_text())["metrics"]["tasks_satisfied"] == 3


def test_team_errors_exit_2_and_name_the_agent(tmp_path):
    p = tmp_path / "team.toml"
    p.write_text(TEAM.replace("{goal}) <= 0.4", "{goal}) <= 0.4 & F[0, 5] z >= 1"))
    res = CliRunner().invoke(main, ["run", str(p), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert "agent 'r1'" in res.output and "z" in res.output
    res = CliRunner().invoke(main, ["run", "team-swap-16", "--method", "milp",
                                    "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "team scenarios" in res.output


def test_scenarios_lists_the_team_scenarios():
    res = CliRunner().invoke(main, ["scenarios"])
    assert res.exit_code == 0
    assert "team-swap-16 (team)" in res.output and "paper" in res.output
