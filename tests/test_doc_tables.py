"""The docs' measured tables are copies of the files their benchmarks write.

A table sits between ``<!-- table: tables/NAME.md -->`` and ``<!-- /table -->``; the file
(``docs/tables/NAME.md``) is written by a benchmark's ``--markdown`` option and pasted by
``benchmarks/update_doc_tables.py``.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _load(name: str):
    """A module of benchmarks/ by file (benchmarks/ is not put on sys.path: its module names,
    ``sweep``, ``parse``, ... would shadow others)."""
    spec = importlib.util.spec_from_file_location(f"_bench_{name}", ROOT / "benchmarks"
                                                  / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


_report = _load("_report")
udt = _load("update_doc_tables")

DOCS = udt.docs(ROOT)


@pytest.mark.parametrize("doc", DOCS, ids=[d.name for d in DOCS])
def test_every_marked_table_equals_its_file(doc):
    assert udt.problems(doc) == []


def test_every_table_file_is_pasted_somewhere():
    used = {b.target for d in DOCS for b in udt.blocks(d)}
    files = {p.resolve() for p in (ROOT / "docs" / "tables").glob("*.md")}
    assert files - used == set(), "table files no doc shows"


def _doc(tmp_path: Path, body: str, table: str | None) -> Path:
    (tmp_path / "tables").mkdir()
    if table is not None:
        (tmp_path / "tables" / "t.md").write_text(table)
    doc = tmp_path / "d.md"
    doc.write_text(body)
    return doc


def test_a_table_that_differs_from_its_file_is_reported(tmp_path):
    doc = _doc(tmp_path, "x\n<!-- table: tables/t.md -->\n| a |\n<!-- /table -->\ny\n",
               "| b |\n")
    (msg,) = udt.problems(doc)
    assert "differs from" in msg and "d.md:2" in msg


def test_a_marker_naming_a_missing_file_is_reported(tmp_path):
    doc = _doc(tmp_path, "<!-- table: tables/nothere.md -->\n<!-- /table -->\n", None)
    (msg,) = udt.problems(doc)
    assert "missing file" in msg and "nothere.md" in msg


@pytest.mark.parametrize("body", [
    "<!-- table: tables/t.md -->\n| a |\n",
    "<!-- table: tables/t.md -->\n<!-- table: tables/t.md -->\n<!-- /table -->\n",
    "text\n<!-- /table -->\n",
])
def test_unbalanced_markers_are_reported(tmp_path, body):
    doc = _doc(tmp_path, body, "| a |\n")
    (msg,) = udt.problems(doc)
    assert "table" in msg and "d.md:" in msg


def test_update_pastes_the_file_and_then_the_check_passes(tmp_path):
    doc = _doc(tmp_path, "before\n\n<!-- table: tables/t.md -->\nold\n<!-- /table -->\n\nafter\n",
               "Measured with `x`.\n\n| a |\n|---|\n| 1 |\n")
    assert udt.problems(doc)
    assert udt.update(doc) is True
    assert udt.problems(doc) == []
    text = doc.read_text()
    assert text.startswith("before\n\n<!-- table: tables/t.md -->\n\nMeasured with `x`.")
    assert text.endswith("| 1 |\n\n<!-- /table -->\n\nafter\n")
    assert udt.update(doc) is False  # idempotent


def test_update_refuses_a_marker_naming_a_missing_file(tmp_path):
    doc = _doc(tmp_path, "<!-- table: tables/nothere.md -->\n<!-- /table -->\n", None)
    with pytest.raises(FileNotFoundError, match="nothere.md"):
        udt.update(doc)


def test_table_file_header_names_command_commit_date_and_machine(tmp_path, monkeypatch):
    monkeypatch.setattr(_report, "git_commit", lambda root=_report.ROOT: "abc1234+dirty")
    table = _report.table_from_columns([("name", "n", "{}"), ("value", "v", "{:.2f}")],
                                       [{"n": "a|b", "v": 1.0}, {"n": "c", "v": None}],
                                       right=[1])
    path = _report.write_markdown(tmp_path / "t.md", "python benchmarks/x.py --y 1", table,
                                  notes=["A note."])
    text = path.read_text()
    head, body, note = text.rstrip("\n").split("\n\n")
    assert head.startswith("Measured with `python benchmarks/x.py --y 1` at commit"
                           " `abc1234+dirty`, ")
    assert " UTC, on " in head and f"Python {_report.platform.python_version()}" in head
    assert f"({_report.os.cpu_count()} cores)" in head
    assert body.splitlines() == ["| name | value |", "|---|---:|", "| a\\|b | 1.00 |",
                                 "| c | - |"]
    assert note == "A note."


def test_a_row_of_the_wrong_width_is_refused():
    with pytest.raises(ValueError, match="2 cells"):
        _report.markdown_table(["a"], [["1", "2"]])


def test_command_is_relative_to_the_repository():
    cmd = _report.command(str(ROOT / "benchmarks" / "controller.py"),
                          ["--markdown", "docs/tables/a b.md"])
    assert cmd == "python benchmarks/controller.py --markdown 'docs/tables/a b.md'"


def _controller_benchmark():
    sys.modules.setdefault("_report", _report)  # benchmarks/controller.py imports it by name
    return _load("controller")


def _row(ip_settings: dict, sq_settings: dict) -> dict:
    run = {"error": None, "satisfied": True, "robustness": 0.1, "distance": 1.0,
           "violating_samples": 0, "solver_failures": 0, "median_ms": 2.0, "p99_ms": 4.0}
    return {"scenario": "s", "horizon": 10, "step_dt": 0.3, "cbf": "hocbf",
            "ipopt": {**run, "settings": ip_settings},
            "sqp": {**run, "median_ms": 0.5, "settings": sq_settings},
            "settings_differ": None, "speedup": 4.0}


def test_controller_benchmark_flags_settings_that_differ_besides_the_solver():
    bench = _controller_benchmark()
    same = bench.settings_differences({"solver": "ipopt", "horizon": 10},
                                      {"solver": "sqp", "horizon": 10})
    assert same == []
    ip = {"solver": "ipopt", "cbf_rows": "per_term", "horizon": 10}
    sq = {"solver": "sqp", "cbf_rows": "composed", "horizon": 10, "extra": 1}
    row = _row(ip, sq)
    row["settings_differ"] = bench.settings_differences(ip, sq)
    assert row["settings_differ"] == ["cbf_rows", "extra"]
    (warning,) = bench.warnings([row])
    assert warning.startswith("WARNING s:") and "cbf_rows = 'per_term' / 'composed'" in warning
    line = bench.table([row]).splitlines()[2]
    assert "DIFFER: cbf_rows, extra" in line and "| 4.0 |" in line
    assert "2.000 / 0.500" in line


def test_controller_benchmark_says_same_when_only_the_solver_differs():
    bench = _controller_benchmark()
    row = _row({"solver": "ipopt"}, {"solver": "sqp"})
    row["settings_differ"] = []
    assert bench.warnings([row]) == []
    assert bench.table([row]).splitlines()[2].endswith("| same |")
