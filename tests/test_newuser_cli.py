"""The command line off the happy path: nothing to compare, traces the project writes."""

import json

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
