"""The command line off the happy path: nothing to compare, traces the project writes."""

import json

import pytest
from click.testing import CliRunner

from stlcontrol.cli import main


def test_compare_with_nothing_to_run_says_why_and_exits_2(tmp_path):
    res = CliRunner().invoke(main, ["compare", "unicycle", "--methods", "milp",
                                    "--out", str(tmp_path / "cmp")])
    assert res.exit_code == 2, res.output
    assert res.exception is None or isinstance(res.exception, SystemExit)
    assert "Traceback" not in res.output
    assert "nothing to compare" in res.output
    assert "--methods milp" in res.output and "not linear" in res.output
    assert not (tmp_path / "cmp" / "comparison.json").exists()


TINY = """
name = "tiny"
[system]
kind = "double_integrator"
dim = 2
[simulation]
x0 = [0, 0, 0, 0]
t_final = 3.0
dt = 0.1
[spec]
text = "F[1, 3] (norm(p - [0.8, 0.3]) <= 0.5)"
[controller]
horizon = 6
K_v = 0.5
"""


def test_check_reads_the_trajectory_csv_that_run_writes(tmp_path):
    scen = tmp_path / "tiny.toml"
    scen.write_text(TINY)
    out = tmp_path / "out"
    res = CliRunner().invoke(main, ["run", str(scen), "--out", str(out), "--no-figures"])
    assert res.exit_code == 0, res.output
    trace = out / "trajectory.csv"
    assert trace.read_text().splitlines()[-1].endswith(",,,,,,,,")  # no input at the end
    res = CliRunner().invoke(main, ["check", "F[0, 3] (x >= 0.3)", "--trace", str(trace)])
    assert res.exit_code == 0, res.output
    assert "satisfied: True" in res.output
    rho = json.loads((out / "results.json").read_text())["robustness"]["standard"]
    assert rho > 0
    # A column the formula uses must still be complete: the error names line and column.
    n_lines = len(trace.read_text().splitlines())
    res = CliRunner().invoke(main, ["check", "F[0, 3] (ux >= -100)", "--trace", str(trace)])
    assert res.exit_code == 2
    assert f"line {n_lines}, column ux: an empty cell" in res.output


@pytest.mark.parametrize("method", ["cbf_only", "robustness", "milp"])
def test_run_one_method_alone_writes_the_run_outputs(tmp_path, method):
    scen = tmp_path / "tiny.toml"
    scen.write_text(TINY)
    out = tmp_path / "out"
    res = CliRunner().invoke(main, ["run", str(scen), "--method", method, "--out", str(out)])
    assert res.exit_code == 0, res.output
    data = json.loads((out / "results.json").read_text())
    assert data["controller"] == method
    assert {"satisfied", "distance", "robustness", "settings"} <= set(data)
    for name in ("trajectory.csv", "trajectory.png", "cbf.png", "robustness.png"):
        assert (out / name).is_file(), name
    assert method in res.output  # the table's column


def test_run_method_milp_on_a_nonlinear_system_is_an_error():
    res = CliRunner().invoke(main, ["run", "unicycle", "--method", "milp", "--out", "x"])
    assert res.exit_code == 2 and "not linear" in res.output
    res = CliRunner().invoke(main, ["run", "unicycle", "--method", "magic"])
    assert res.exit_code == 2 and "magic" in res.output
