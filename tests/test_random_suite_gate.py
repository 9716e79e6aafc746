"""The random suite's CI gate: ``--instances FILE`` runs listed instances, ``--min-success N``
exits 1 below N successes, and a bad list is refused with the entry named."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

from stlcontrol.problems import FAMILIES, HELD_OUT_SEEDS

ROOT = Path(__file__).resolve().parents[1]


def _suite():
    spec = importlib.util.spec_from_file_location("_bench_random_suite",
                                                  ROOT / "benchmarks" / "random_suite.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def test_the_ci_list_is_twenty_held_out_milp_feasible_instances():
    data = json.loads((ROOT / "benchmarks" / "ci_heldout.json").read_text())
    pairs = _suite().read_instance_list(ROOT / "benchmarks" / "ci_heldout.json")
    assert len(pairs) == 20 and len(set(pairs)) == 20
    assert all(seed in HELD_OUT_SEEDS for _, seed in pairs)
    assert all(item["milp_feasible"] for item in data["instances"])
    assert data["command"].startswith("python benchmarks/random_suite.py")
    assert data["issue_bar"] == 19 and 0 < data["min_success"] <= 20


@pytest.mark.parametrize("content, message", [
    ("[]", "non-empty list"),
    ('[{"family": "maze", "seed": 3}]', "entry 0: family 'maze'"),
    ('[{"family": "corridor", "seed": 1}, {"family": "corridor", "seed": "2"}]',
     "entry 1: seed '2'"),
])
def test_a_bad_instance_list_is_refused_with_the_entry_named(tmp_path, content, message):
    path = tmp_path / "list.json"
    path.write_text(content)
    with pytest.raises(ValueError, match=message):
        _suite().read_instance_list(path)


def test_the_gate_fails_below_its_bar_and_passes_at_it(tmp_path, capsys):
    suite = _suite()
    path = tmp_path / "list.json"
    path.write_text(json.dumps([{"family": FAMILIES[0], "seed": 0}]))
    out = tmp_path / "rows.json"
    # one instance: a bar of 2 cannot be met whatever the run does
    assert suite.main(["--instances", str(path), "--no-milp", "--min-success", "2",
                       "--json", str(out)]) == 1
    rows = json.loads(out.read_text())["instances"]
    assert [(r["family"], r["seed"]) for r in rows] == [(FAMILIES[0], 0)]
    text = capsys.readouterr().out
    assert "gate: " in text and "at least 2 needed: FAILED" in text
    wins = int(rows[0]["success"])
    # a bar equal to the measured successes passes (0 always does)
    assert suite.main(["--instances", str(path), "--no-milp", "--min-success",
                       str(wins)]) == 0
