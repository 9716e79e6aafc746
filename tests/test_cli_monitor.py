"""``stlcontrol monitor`` (CSV rows on stdin) and ``stlcontrol check --per-sample``."""

from __future__ import annotations

import csv
import io
import math

import numpy as np
import pytest
from click.testing import CliRunner

from stlcontrol import parse, robustness, satisfaction
from stlcontrol.cli import main
from stlcontrol.cli_monitor import parse_bounds, run_monitor
from stlcontrol.errors import STLError
from stlcontrol.monitor import Monitor


def _csv(header, rows) -> str:
    return "\n".join([",".join(header)] + [",".join(map(str, r)) for r in rows]) + "\n"


def _rows(text: str) -> list[dict]:
    return list(csv.DictReader(io.StringIO(text)))


def test_monitor_writes_one_row_per_sample_as_the_monitor():
    rng = np.random.default_rng(3)
    xs, ys = np.round(rng.uniform(-2, 2, 30), 3), np.round(rng.uniform(-2, 2, 30), 3)
    text = "F[0, 4] (x >= 1) & G[0, 3] (y <= 1.5)"
    stdin = _csv(["time", "x", "y", "other"],
                 [(0.5 * k, a, b, "") for k, (a, b) in enumerate(zip(xs, ys, strict=True))])
    res = CliRunner().invoke(main, ["monitor", text, "--dt", "0.5", "--bounds", "x=-2:2",
                                    "--bounds", "y=-2:2"], input=stdin)
    assert res.exit_code == 0, res.output
    rows = _rows(res.stdout)
    assert list(rows[0]) == ["time", "lower", "upper", "delayed", "verdict"]
    m = Monitor(text, 0.5, {"x": (-2, 2), "y": (-2, 2)})
    for k, row in enumerate(rows):
        v = m.update({"x": float(xs[k]), "y": float(ys[k])})
        assert float(row["time"]) == 0.5 * k
        assert (float(row["lower"]), float(row["upper"])) == (v.lower, v.upper)
        assert row["verdict"] == v.verdict
        assert (math.isnan(v.delayed) and row["delayed"] == "nan"
                or float(row["delayed"]) == v.delayed)
    off = robustness(parse(text), {"x": xs, "y": ys}, 0.5)
    H = m.horizon_steps
    assert [float(r["delayed"]) for r in rows[H:]] == off[: len(rows) - H].tolist()


def test_stop_on_violation_exits_1_at_the_first_certain_violation():
    stdin = _csv(["x"], [[1], [0.5], [-1], [2], [3]])
    res = CliRunner().invoke(main, ["monitor", "G[0, 3] (x >= 0)", "--dt", "1",
                                    "--stop-on-violation"], input=stdin)
    assert res.exit_code == 1
    rows = _rows(res.stdout)
    assert [r["verdict"] for r in rows] == ["open", "open", "violated"]
    res = CliRunner().invoke(main, ["monitor", "G[0, 3] (x >= 0)", "--dt", "1"], input=stdin)
    assert res.exit_code == 0 and len(_rows(res.stdout)) == 5


def test_the_monitor_flushes_every_row():
    """Every row is flushed before the next line is read (a pipe behind a live process)."""

    class Out(io.StringIO):
        flushed = ""

        def flush(self):
            self.flushed = self.getvalue()

    class Rows:
        def __init__(self, out):
            self.out = out
            self.lines = iter(["x\n", "1\n", "2\n", "3\n"])
            self.seen: list[int] = []

        def __iter__(self):
            return self

        def __next__(self):
            self.seen.append(self.out.flushed.count("\n"))
            return next(self.lines)

    out = Out()
    rows = Rows(out)
    status = run_monitor(parse("F[0, 5] (x >= 2)"), 1.0, {}, False, rows, out)  # type: ignore[arg-type]
    assert status == 0
    assert rows.seen == [0, 1, 2, 3, 4]  # the header, then each sample's row


@pytest.mark.parametrize("stdin, args, match", [
    ("x\n1\nabc\n", [], "stdin line 3, column x: 'abc' is not a number"),
    ("y\n1\n", [], "no column for signal.*'x'"),
    ("x,x\n1,1\n", [], "header 'x' appears twice"),
    ("", [], "stdin is empty"),
    ("x\n1\n20\n", ["--bounds", "x=-10:10"], "stdin line 3: sample 1: signal 'x' = 20.0 is"
                                             " outside its declared bounds"),
    ("x\n1\n", ["--bounds", "x=10:-10"], "lo <= hi"),
    ("x\n1\n", ["--bounds", "x=1"], "expected NAME=LO:HI"),
    ("x\n1\n", ["--bounds", "z=0:1"], "'z', which the formula does not read"),
    ("time,x\n0,1\n2,1\n", [], "time = 2, but --dt 1 gives 1 for sample 1"),
    ("x\n1,2\n", [], "2 cell"),
])
def test_monitor_errors_name_the_line_and_exit_2(stdin, args, match):
    res = CliRunner().invoke(main, ["monitor", "G[0, 2] (x >= 0)", "--dt", "1", *args],
                             input=stdin)
    assert res.exit_code == 2, res.output
    assert "error:" in res.stderr
    import re

    assert re.search(match, " ".join(res.stderr.split())), res.stderr


def test_monitor_needs_a_positive_dt():
    res = CliRunner().invoke(main, ["monitor", "x >= 0", "--dt", "0"], input="x\n1\n")
    assert res.exit_code == 2 and "--dt" in res.stderr
    res = CliRunner().invoke(main, ["monitor", "x >= 0"], input="x\n1\n")
    assert res.exit_code == 2 and "--dt" in res.output


def test_parse_bounds():
    assert parse_bounds(["x=-1.5:2", "y = -inf:0"]) == {"x": (-1.5, 2.0), "y": (-math.inf, 0.0)}
    with pytest.raises(STLError, match="twice"):
        parse_bounds(["x=0:1", "x=0:2"])


def test_check_per_sample_writes_the_robustness_signal(tmp_path):
    rng = np.random.default_rng(1)
    xs = np.round(rng.uniform(-1, 2, 12), 3)
    trace = tmp_path / "trace.csv"
    trace.write_text(_csv(["t", "x"], [(0.1 * k + 1.0, v) for k, v in enumerate(xs)]))
    out = tmp_path / "rho.csv"
    text = "F[0, 0.3] (x >= 0.5)"
    res = CliRunner().invoke(main, ["check", text, "--trace", str(trace), "--per-sample",
                                    str(out)])
    assert res.exit_code == 0, res.output
    assert "rho.csv" in res.stdout
    rows = _rows(out.read_text())
    phi = parse(text)
    rho = robustness(phi, {"x": xs}, 0.1)
    sat = satisfaction(phi, {"x": xs}, 0.1)
    assert [float(r["robustness"]) for r in rows] == rho.tolist()
    assert [r["satisfied"] == "true" for r in rows] == sat.tolist()
    assert [float(r["time"]) for r in rows] == pytest.approx(1.0 + 0.1 * np.arange(12))


def test_check_per_sample_needs_a_trace(tmp_path):
    res = CliRunner().invoke(main, ["check", "x >= 0", "--per-sample", str(tmp_path / "r.csv")])
    assert res.exit_code == 2 and "--per-sample needs --trace" in res.stderr
