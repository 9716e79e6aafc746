"""Compiling in the background: interpreted at once, compiled when ready, same numbers."""

import shutil

import casadi as ca
import numpy as np
import pytest

from stlcontrol.control.codegen import BackgroundCompiled, find_compiler

needs_cc = pytest.mark.skipif(find_compiler() is None, reason="no C compiler on this machine")


def _fn():
    x = ca.SX.sym("x", 3)
    y = ca.SX.sym("y", 2)
    return ca.Function("bg_probe", [x, y], [ca.vertcat(ca.sin(x) * y[0], ca.sumsqr(x) + y[1])])


@needs_cc
def test_interpreted_until_the_compiler_is_done_then_the_same_numbers(tmp_path):
    f = BackgroundCompiled(_fn(), True, directory=tmp_path)
    assert f.pending and f.note.startswith("interpreted until compiled")
    f.args[0][:] = [0.1, 0.2, 0.3]
    f.args[1][:] = [2.0, -1.0]
    f.call()
    before = f.out.copy()
    f._proc.wait(timeout=120)
    assert f.refresh() and not f.pending
    assert f.note.startswith("compiled")
    f.call()
    np.testing.assert_allclose(f.out, before, rtol=1e-12)
    # the library is in the cache: the next one is compiled at once
    g = BackgroundCompiled(_fn(), True, directory=tmp_path)
    assert not g.pending and g.note.startswith("compiled")
    assert not [p for p in tmp_path.iterdir() if p.is_dir()]  # the work folder is removed


def test_no_compiler_means_interpreted_with_the_reason(tmp_path, monkeypatch):
    monkeypatch.setattr(shutil, "which", lambda name: None)
    monkeypatch.delenv("CC", raising=False)
    f = BackgroundCompiled(_fn(), True, directory=tmp_path)
    assert not f.pending and "no C compiler" in f.note


@needs_cc
def test_a_failing_compiler_leaves_the_interpreted_function(tmp_path):
    f = BackgroundCompiled(_fn(), True, compiler="/bin/false", directory=tmp_path)
    f._proc.wait(timeout=30)
    assert not f.refresh()
    assert "compiler failed" in f.note
    f.args[0][:] = 1.0
    f.call()
    assert np.all(np.isfinite(f.out))


def _other_fn():
    x = ca.SX.sym("x", 2)
    return ca.Function("bg_other", [x], [ca.exp(x) + 1])


@needs_cc
def test_one_background_compile_at_a_time_and_a_second_run_waits_for_the_same_library(
        tmp_path):
    first = BackgroundCompiled(_fn(), True, directory=tmp_path)
    assert first.pending
    # the same function in another run: it watches for the library being built
    same = BackgroundCompiled(_fn(), True, directory=tmp_path)
    assert same.pending and same._proc is None and "another process" in same.note
    # another function while a compile runs: interpreted, no second compiler
    other = BackgroundCompiled(_other_fn(), True, directory=tmp_path)
    assert not other.pending and "already running" in other.note
    first._proc.wait(timeout=120)
    assert first.refresh()
    assert same.refresh() and same.note.startswith("compiled")
    # once nothing runs, the other function gets its compile
    again = BackgroundCompiled(_other_fn(), True, directory=tmp_path)
    assert again.pending
    again._proc.wait(timeout=120)
    assert again.refresh()


def test_a_dead_compilers_work_folder_is_removed(tmp_path):
    import subprocess

    from stlcontrol.control.codegen import _running_compiles

    proc = subprocess.Popen(["true"])
    proc.wait()
    work = tmp_path / "stlcontrol-cg-dead"
    work.mkdir()
    (work / "pid").write_text(f"{proc.pid} x.so\n")
    assert _running_compiles(tmp_path) == {}
    assert not work.exists()
