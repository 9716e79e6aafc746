"""CSV traces for ``stlcontrol check`` (issue 8, item 4)."""

import numpy as np
import pytest
from click.testing import CliRunner

from stlcontrol.cli import main
from stlcontrol.errors import TraceError
from stlcontrol.stl.parser import parse
from stlcontrol.stl.semantics import robustness
from stlcontrol.traceio import parse_trace, read_trace


@pytest.mark.parametrize("text, message", [
    ("", "trace.csv is empty"),
    ("\n\n  \n", "trace.csv is empty"),
    ("x,y\n", "trace.csv has a header but no samples"),
    ("x,y\n1,2\n3,abc\n", "trace.csv line 3, column y: 'abc' is not a number"),
    ("x,y\n1,2\n,4\n", "trace.csv line 3, column x: an empty cell"),
    ("x,y\n1,2\n3,nan\n", "trace.csv line 3, column y: 'nan' is not a finite number"),
    ("x,y\n1,2\n3\n", "trace.csv line 3: 1 cell, but the header has 2 (x, y)"),
    ("x,y\n1,2\n3,4,5\n", "trace.csv line 3: 3 cells, but the header has 2"),
    ("x-pos,y\n1,2\n", "trace.csv line 1, column 1: header 'x-pos' is not a signal name"),
    ("x,1st\n1,2\n", "column 2: header '1st' is not a signal name"),
    ("x,,y\n1,2,3\n", "trace.csv line 1, column 2: empty header name"),
    ("x,y,x\n1,2,3\n", "trace.csv line 1, column 3: header 'x' appears twice (also column 1)"),
    ("x;y\n1;2\n1,5;3\n", "line 3, column x: '1,5' is not a number (decimal comma?"),
    ("t,x\n0,1\n0.1,2\n0.3,3\n", "line 4, column t: 0.3 after 0.1 is a step of 0.2, but the"
                                 " first step is 0.1"),
    ("t,x\n0,1\n0,2\n", "line 3, column t: 0 after 0: the times must increase"),
    ("t,time,x\n0,0,1\n", "both 't' and 'time' columns"),
    ("t\n0\n1\n", "no signal columns"),
])
def test_bad_traces_name_file_line_and_column(text, message):
    with pytest.raises(TraceError) as err:
        parse_trace(text, "trace.csv")
    assert message in str(err.value)


def test_bom_semicolons_tabs_blank_lines_and_time_column():
    for text in ("\ufefft,x,y\n0,1,2\n0.5,3,4\n\n1.0,5,6\n", "t;x;y\n0;1;2\n0.5;3;4\n1;5;6\n",
                 "t\tx\ty\n0\t1\t2\n0.5\t3\t4\n1\t5\t6\n",
                 "t, x, y\r\n0, 1, 2\r\n0.5,3,4\r\n1,5,6"):
        tr = parse_trace(text, "trace.csv")
        assert list(tr.signals) == ["x", "y"]  # the time column is not a signal
        assert tr.dt == pytest.approx(0.5) and tr.time_column == "t"
        np.testing.assert_array_equal(tr.signals["y"], [2, 4, 6])


def test_printed_times_with_rounding_are_uniform():
    times = [f"{0.1 * k:.6g}" for k in range(50)]
    tr = parse_trace("time,x\n" + "\n".join(f"{t},1" for t in times), "f")
    assert tr.dt == pytest.approx(0.1)


def test_read_trace_file_with_bom_and_latin1(tmp_path):
    p = tmp_path / "trace.csv"
    p.write_bytes(b"\xef\xbb\xbfx,y\n1,2\n")
    assert list(read_trace(p).signals) == ["x", "y"]
    p.write_bytes("x,y\n1,2\n# caf\xe9\n".encode("latin-1"))
    with pytest.raises(TraceError, match=r"trace.csv: line 3, column 6: byte 0xe9 is not UTF-8"):
        read_trace(p)


def _check(*args):
    return CliRunner().invoke(main, ["check", *map(str, args)])


def test_check_infers_dt_from_the_t_column(tmp_path):
    p = tmp_path / "trace.csv"
    # x reaches 1 at t = 1.5; with dt = 0.5 the window [0, 2] has 5 samples.
    p.write_text("t,x\n0,0\n0.5,0.2\n1.0,0.4\n1.5,1.2\n2.0,0.3\n")
    res = _check("F[0, 2] (x >= 1)", "--trace", p)
    assert res.exit_code == 0, res.output
    rho = robustness(parse("F[0, 2] (x >= 1)"), {"x": np.array([0, 0.2, 0.4, 1.2, 0.3])}, 0.5)
    assert f"robustness at t=0: {rho[0]:.6g}; satisfied: True" in res.stdout
    # Read as a signal, t would have entered the formula's signals; it is not one:
    res = _check("F[0, 2] (t >= 1)", "--trace", p)
    assert res.exit_code == 2 and "'t'" in res.stderr
    # --dt that agrees is fine, one that does not is an error.
    assert _check("F[0, 2] (x >= 1)", "--trace", p, "--dt", 0.5).exit_code == 0
    res = _check("F[0, 2] (x >= 1)", "--trace", p, "--dt", 1)
    assert res.exit_code == 2
    assert "--dt 1 disagrees with the 't' column" in res.stderr and "step is 0.5" in res.stderr


def test_check_needs_dt_without_a_time_column(tmp_path):
    p = tmp_path / "trace.csv"
    p.write_text("x\n0\n2\n0.5\n")
    res = _check("F[0, 2] (x >= 1)", "--trace", p)
    assert res.exit_code == 2 and "give --dt" in res.stderr and "no 't' or 'time'" in res.stderr
    for bad in ("0", "-1", "nan"):
        res = _check("F[0, 2] (x >= 1)", "--trace", p, "--dt", bad)
        assert res.exit_code == 2 and f"--dt {float(bad)!r} must be a positive" in res.stderr


def test_check_refuses_a_trace_shorter_than_the_horizon(tmp_path):
    p = tmp_path / "trace.csv"
    p.write_text("t,x\n0,0\n1,0\n2,0\n")
    res = _check("G[0, 5] (x >= 1)", "--trace", p)  # was: inf, satisfied: True
    assert res.exit_code == 2
    assert "lasts 2 s (3 samples of 1 s) but the formula's horizon is 5 s" in res.stderr
    assert "satisfied" not in res.stdout
    # Exactly the horizon is enough.
    assert _check("G[0, 2] (x >= -1)", "--trace", p).exit_code == 0


@pytest.mark.parametrize("content, message", [
    ("", "is empty"),
    ("x,y\n1,2\n3,abc\n", "line 3, column y: 'abc' is not a number"),
    ("x-pos\n1\n", "header 'x-pos' is not a signal name"),
])
def test_check_trace_errors_are_clean(tmp_path, content, message):
    p = tmp_path / "trace.csv"
    p.write_text(content)
    res = _check("F[0, 1] (x >= 1)", "--trace", p, "--dt", 1)
    assert res.exit_code == 2 and "Traceback" not in res.output
    assert res.stderr.startswith(f"error: {p}") and message in res.stderr


def test_columns_the_formula_does_not_use_may_be_empty():
    text = "t,x,u,c\n0,1,2,nan\n1,2,,\n"
    tr = parse_trace(text, "trace.csv", used={"x"})
    np.testing.assert_array_equal(tr.signals["x"], [1, 2])
    assert np.isnan(tr.signals["u"][1]) and np.isnan(tr.signals["c"]).all()
    with pytest.raises(TraceError, match="line 3, column u: an empty cell"):
        parse_trace(text, "trace.csv", used={"x", "u"})
    with pytest.raises(TraceError, match="line 2, column c: 'nan' is not a finite"):
        parse_trace(text, "trace.csv")  # every column, by default
    with pytest.raises(TraceError, match="line 3, column t: an empty cell"):
        parse_trace("t,x\n0,1\n,2\n", "trace.csv", used={"x"})  # the time column, always
    with pytest.raises(TraceError, match="column u: 'abc' is not a number"):
        parse_trace("x,u\n1,abc\n", "trace.csv", used={"x"})
