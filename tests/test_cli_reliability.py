"""The command line as a new user meets it off the happy path (issue 8, items 2, 3, 5, 6)."""

import json
import os
import time

import pytest
from click.testing import CliRunner

from stlcontrol.cli import main
from stlcontrol.errors import ScenarioError, caret_excerpt
from stlcontrol.outputs import atomic_path, write_text
from stlcontrol.scenario import MAX_STEPS, load_scenario, override
from test_scenario_cli import GOOD, _write


def _invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def _assert_error(res, *fragments):
    """``error: ...`` on stderr (nothing of it on stdout), exit 2, no traceback."""
    assert res.exit_code == 2, res.output
    assert res.stderr.startswith("error: "), res.stderr
    assert "Traceback" not in res.output
    assert "error:" not in res.stdout
    for f in fragments:
        assert f in res.stderr, res.stderr


# ---- item 2: work that cannot end is refused before anything is built -------------------

@pytest.mark.parametrize("edit, text", [
    (("dt = 0.1", "dt = 1e-9"), "is 6e+09 steps; at most 1,000,000"),
    (("t_final = 6.0", "t_final = 1e12"), "is 1e+13 steps"),
    (("horizon = 8", "horizon = 100000"), "controller.horizon = 100000 prediction steps"),
])
def test_endless_runs_are_refused_at_load(tmp_path, edit, text):
    p = _write(tmp_path, GOOD.replace(*edit))
    t0 = time.perf_counter()
    with pytest.raises(ScenarioError, match=str(p)) as err:
        load_scenario(p)
    assert text in str(err.value)
    assert time.perf_counter() - t0 < 2.0


def test_step_limit_is_inclusive(tmp_path):
    # Exactly MAX_STEPS steps load (the run would be long, but it ends).
    p = _write(tmp_path, GOOD.replace("t_final = 6.0", f"t_final = {MAX_STEPS / 10:.1f}"))
    assert load_scenario(p).t_final / 0.1 == pytest.approx(MAX_STEPS)


def test_cli_horizon_longer_than_the_run(tmp_path):
    p = _write(tmp_path, GOOD)
    out = tmp_path / "o"
    t0 = time.perf_counter()
    res = _invoke("run", p, "--out", out, "--horizon", 100000)
    _assert_error(res, "--horizon: controller.horizon = 100000 prediction steps of 0.1 s",
                  "longer than the run (simulation.t_final = 6 s, 60 steps)")
    assert time.perf_counter() - t0 < 5.0
    assert not out.exists()
    # A horizon of the whole run is allowed.
    assert override(load_scenario(p), "--horizon", "controller", "horizon", 60).controller[
        "horizon"] == 60


# ---- item 5: flag values are validated as the scenario keys are -------------------------

@pytest.mark.parametrize("value, text", [
    ("0", "--milp-time-limit: milp.time_limit = 0.0 must be positive"),
    ("-5", "--milp-time-limit: milp.time_limit = -5.0 must be positive"),
    ("nan", "--milp-time-limit: milp.time_limit = nan is not a positive number"),
    ("inf", "--milp-time-limit: milp.time_limit = inf is not a positive number"),
])
def test_milp_time_limit_flag_is_validated(tmp_path, value, text):
    p = _write(tmp_path, GOOD)
    out = tmp_path / "o"
    res = _invoke("compare", p, "--methods", "milp", "--milp-time-limit", value, "--out", out)
    _assert_error(res, text)
    assert not out.exists()


@pytest.mark.parametrize("value, text", [
    ("0", "--horizon: [controller]: horizon must be a positive integer, got 0"),
    ("-3", "--horizon: [controller]: horizon must be a positive integer, got -3"),
])
def test_horizon_flag_is_validated(tmp_path, value, text):
    res = _invoke("run", _write(tmp_path, GOOD), "--horizon", value, "--out", tmp_path / "o")
    _assert_error(res, text)


# ---- item 3: outputs ---------------------------------------------------------------------

def test_output_dir_problems_are_found_before_the_run(tmp_path, monkeypatch):
    import stlcontrol.runner as runner

    def no_run(*a, **k):
        raise AssertionError("the run started")

    monkeypatch.setattr(runner, "run_scenario", no_run)
    p = _write(tmp_path, GOOD)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    res = _invoke("run", p, "--out", blocker)  # click's own check of --out
    assert res.exit_code == 2 and "is a file" in res.stderr
    _assert_error(_invoke("run", p, "--out", blocker / "sub"), "is not a directory")
    out = tmp_path / "o"
    (out / "cbf.png").mkdir(parents=True)
    _assert_error(_invoke("run", p, "--out", out), "cbf.png': it is a directory")
    (out / "cbf.png").rmdir()
    (out / "comparison.json").mkdir()
    _assert_error(_invoke("compare", p, "--out", out), "comparison.json': it is a directory")
    _assert_error(_invoke("run", p, "--out", "/proc/stlcontrol-test"),
                  "cannot create output directory '/proc/stlcontrol-test' in '/proc'")


def test_unwritable_output_dir(tmp_path, monkeypatch):
    """A directory the process may not write to (chmod does not stop root, so the probe's
    file creation is made to fail as the OS would)."""
    import tempfile

    import stlcontrol.outputs as outputs

    def denied(*a, **k):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(tempfile, "mkstemp", denied)
    out = tmp_path / "ro"
    out.mkdir()
    with pytest.raises(OSError, match="cannot write to output directory .*Permission denied"):
        outputs.check_output_dir(out, ["results.json"])


def test_atomic_write_keeps_the_old_file_on_failure(tmp_path):
    target = tmp_path / "results.json"
    write_text(target, "old\n")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("crash while writing")
    assert target.read_text() == "old\n"
    assert os.listdir(tmp_path) == ["results.json"]
    mode = target.stat().st_mode & 0o777
    umask = os.umask(0)
    os.umask(umask)
    assert mode == 0o666 & ~umask


def test_no_figures_removes_an_older_runs_figures(tmp_path):
    p = _write(tmp_path, GOOD)
    out = tmp_path / "o"
    assert _invoke("run", p, "--out", out).exit_code == 0
    assert (out / "cbf.png").exists()
    (out / "mine.png").write_text("not ours")
    res = _invoke("run", p, "--out", out, "--no-figures")
    assert res.exit_code == 0, res.output
    assert "removed trajectory.png, cbf.png, robustness.png of an older run" in res.stdout
    assert sorted(q.name for q in out.iterdir()) == ["mine.png", "results.json",
                                                     "trajectory.csv"]


def test_run_leaves_no_temporary_files(tmp_path):
    out = tmp_path / "o"
    assert _invoke("run", _write(tmp_path, GOOD), "--out", out).exit_code == 0
    assert not [q for q in out.iterdir() if q.name.startswith(".")]
    assert json.loads((out / "results.json").read_text())["satisfied"] is True


# ---- item 6: bad input -------------------------------------------------------------------

def test_errors_go_to_stderr(tmp_path):
    res = _invoke("run", _write(tmp_path, GOOD.replace("K_v = 0.5", "K_v = 'x'")))
    _assert_error(res, "controller.K_v")
    assert res.stdout == ""


def test_missing_formula_file_is_a_missing_file(tmp_path):
    for arg in ("spec.stl", "specs/reach.txt", str(tmp_path / "nope" / "spec")):
        _assert_error(_invoke("check", arg), f"formula file '{arg}' does not exist")
    _assert_error(_invoke("check", tmp_path), "is a directory")
    # Formula text with a division is still text.
    assert _invoke("check", "G[0, 1] (x / 2 >= 1)").exit_code == 0


def test_parse_error_in_a_formula_file_names_the_file(tmp_path):
    spec = tmp_path / "bad.stl"
    spec.write_text("F[0,1] (x >= 1) &&\n")
    _assert_error(_invoke("check", spec), f"{spec} line 1, column 18: unexpected '&'")
    res = _invoke("check", "F[0,1] (x >= 1) &&")  # text, not a file: no name to give
    _assert_error(res, "error: line 1, column 18")


@pytest.mark.parametrize("encoding, text", [
    ("utf-16", "UTF-16 encoded"),
    ("latin-1", "line 2, column 24: byte 0xe9 is not UTF-8"),
])
def test_non_utf8_files_name_the_file_and_the_encoding(tmp_path, encoding, text):
    spec = tmp_path / "spec.stl"
    spec.write_bytes("G[0, 1] (x >= 1)\n# Zielgebiet erreicht: é\n".encode(encoding))
    _assert_error(_invoke("check", spec), str(spec), text)
    scen = tmp_path / "s.toml"
    scen.write_bytes(GOOD.replace('"tiny"', '"café"').encode(encoding))
    _assert_error(_invoke("run", scen, "--out", tmp_path / "o"), str(scen))


def test_utf8_bom_in_a_scenario_is_accepted(tmp_path):
    scen = tmp_path / "s.toml"
    scen.write_bytes(b"\xef\xbb\xbf" + GOOD.encode())
    assert load_scenario(scen).name == "tiny"


def test_directory_as_scenario(tmp_path):
    _assert_error(_invoke("run", tmp_path), f"scenario '{tmp_path}' is a directory")


@pytest.mark.parametrize("methods", [",", " , ,", ""])
def test_methods_naming_nothing(tmp_path, methods):
    _assert_error(_invoke("compare", _write(tmp_path, GOOD), "--methods", methods),
                  "names no method; choose from decomposition")


def test_unknown_method_is_named(tmp_path):
    _assert_error(_invoke("compare", _write(tmp_path, GOOD), "--methods", "decomposition,x"),
                  "unknown method(s) 'x'")


def test_a_long_bad_line_is_clipped_around_the_caret():
    # 10,000 characters in few tokens (long names), so that the test parses fast.
    bad = f"(x{'a' * 5000} >= 1) & (x >= ) & (y{'b' * 5000} <= 2)"
    res = _invoke("check", bad)
    _assert_error(res)
    src, caret = res.stderr.splitlines()[-2:]
    assert len(src) < 100 and src.strip().startswith("...") and src.endswith("...")
    col = caret.index("^")
    assert src[col] == ")"  # the caret stays under the offending character


def test_caret_excerpt_clipping_keeps_alignment():
    line = "a" * 300 + "XYZ" + "b" * 300
    src, caret = caret_excerpt(line, 1, 301, 3).splitlines()
    assert src[caret.index("^"):caret.index("^") + 3] == "XYZ"
    assert caret.count("^") == 3 and len(src) <= 2 + 80 + 6
    # Near either end only one side is cut.
    src, caret = caret_excerpt(line, 1, 2).splitlines()
    assert not src.strip().startswith("...") and src.endswith("...") and caret == "   ^"
    short = caret_excerpt("x >= ", 1, 6)
    assert short == "  x >= \n       ^"


def test_unexpected_exceptions_keep_their_traceback(tmp_path, monkeypatch):
    import stlcontrol.scenario as scenario

    def bug(name):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(scenario, "load_scenario", bug)
    res = _invoke("run", "paper")
    assert res.exit_code == 1 and isinstance(res.exception, ZeroDivisionError)
