"""Ctrl-C: the first SIGINT stops a run at the next safe point, prints what was interrupted,
exits with status 130 and leaves no output that looks like a finished run (issue 8, item 1)."""

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from click.testing import CliRunner

from stlcontrol import interrupt
from stlcontrol.cli import main
from stlcontrol.scenario import load_scenario
from stlcontrol.sim.simulate import simulate
from test_scenario_cli import GOOD, _write

_STEPS = re.compile(rb"(\d+)/(\d+) steps")


@pytest.fixture(autouse=True)
def _clear_the_flag():
    yield
    interrupt.clear()  # an interrupt requested in a test must not stop the next one


def test_cli_clears_the_flag_after_an_interrupted_command(tmp_path, monkeypatch):
    _interrupt_at_step(monkeypatch, "decomposition", 5)
    p = _write(tmp_path, GOOD)
    assert CliRunner().invoke(main, ["run", str(p), "--out", str(tmp_path)]).exit_code == 130
    assert not interrupt.requested()


class _Run:
    """A real ``stlcontrol run`` subprocess whose progress bar is read as it is drawn."""

    def __init__(self, args, cwd):
        env = {**os.environ, "TTY_COMPATIBLE": "1", "TTY_INTERACTIVE": "1",
               "COLUMNS": "120"}
        self.proc = subprocess.Popen([sys.executable, "-m", "stlcontrol.cli", *args], cwd=cwd,
                                     env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        self.out = b""
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self):
        while chunk := self.proc.stdout.read1(4096):
            self.out += chunk

    def steps_done(self) -> int:
        found = _STEPS.findall(self.out)
        return int(found[-1][0]) if found else -1

    def wait_for(self, k: int, timeout: float = 120.0) -> None:
        t0 = time.monotonic()
        while self.steps_done() < k:
            assert self.proc.poll() is None, "the run ended before the interrupt was sent"
            assert time.monotonic() - t0 < timeout
            time.sleep(0.02)


@pytest.mark.parametrize("at_step", [0, 300, 597], ids=["set-up", "mid-run", "near-end"])
def test_sigint_to_a_real_run_exits_130_without_results(tmp_path, at_step):
    out = tmp_path / "out"
    scen = _write(tmp_path, GOOD.replace("t_final = 6.0", "t_final = 60.0"))  # 600 steps
    run = _Run(["run", str(scen), "--out", str(out)], tmp_path)
    run.wait_for(at_step)
    run.proc.send_signal(signal.SIGINT)
    t0 = time.monotonic()
    rc = run.proc.wait(timeout=30)
    elapsed = time.monotonic() - t0
    err = run.proc.stderr.read().decode()
    assert rc == 130, err
    assert elapsed < 2.0, elapsed
    assert "Traceback" not in err
    assert "interrupted" in err
    assert not (out / "results.json").exists()
    # No half-written file and no staging directory is left either.
    assert not out.exists() or list(out.iterdir()) == []


def test_interrupt_while_loading_the_scenario(tmp_path, monkeypatch):
    import stlcontrol.scenario as scenario

    original = scenario.load_scenario

    def load(name):
        os.kill(os.getpid(), signal.SIGINT)
        return original(name)

    monkeypatch.setattr(scenario, "load_scenario", load)
    p = _write(tmp_path, GOOD)
    res = CliRunner().invoke(main, ["run", str(p), "--out", str(tmp_path / "o")])
    assert res.exit_code == 130
    assert "interrupted while loading scenario" in res.stderr
    assert not (tmp_path / "o").exists()


def _interrupt_at_step(monkeypatch, method: str, at: int):
    """Make run_scenario send SIGINT to this process once ``method`` has done ``at`` steps."""
    import stlcontrol.runner as runner

    original = runner.run_scenario

    def run_scenario(scen, name="decomposition", progress=None, **kw):
        def prog(k, n):
            progress(k, n)
            if name == method and k == at:
                os.kill(os.getpid(), signal.SIGINT)

        return original(scen, name, progress=prog, **kw)

    monkeypatch.setattr(runner, "run_scenario", run_scenario)


def test_interrupt_mid_run_names_the_step_and_writes_nothing(tmp_path, monkeypatch):
    _interrupt_at_step(monkeypatch, "decomposition", 30)
    p = _write(tmp_path, GOOD)
    out = tmp_path / "o"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    res = CliRunner().invoke(main, ["run", str(p), "--out", str(out)])
    assert res.exit_code == 130, res.output
    assert "scenario tiny, method decomposition, during step 31 of 60 (t = 3 s)" in res.stderr
    assert "no results.json was written" in res.stderr
    assert sorted(q.name for q in out.iterdir()) == ["notes.txt"]


def test_interrupt_while_writing_figures_leaves_no_file(tmp_path, monkeypatch):
    import stlcontrol.report.plots as plots

    original = plots.save_run_figures

    def figures(*args, **kw):
        paths = original(*args, **kw)
        os.kill(os.getpid(), signal.SIGINT)  # outside the solver: raises at once
        return paths

    monkeypatch.setattr(plots, "save_run_figures", figures)
    p = _write(tmp_path, GOOD)
    out = tmp_path / "o"
    res = CliRunner().invoke(main, ["run", str(p), "--out", str(out)])
    assert res.exit_code == 130, res.output
    assert "interrupted while writing the outputs" in res.stderr
    assert list(out.iterdir()) == []  # trajectory.csv was staged, never moved into place


def test_interrupted_compare_keeps_the_finished_methods_marked(tmp_path, monkeypatch):
    _interrupt_at_step(monkeypatch, "robustness", 10)
    p = _write(tmp_path, GOOD)
    out = tmp_path / "cmp"
    out.mkdir()
    for old in ("comparison.csv", "panels.png"):  # an older comparison's files
        (out / old).write_text("old")
    res = CliRunner().invoke(main, ["compare", str(p), "--methods",
                                    "decomposition,robustness", "--out", str(out)])
    assert res.exit_code == 130, res.output
    assert "method robustness, during step 11 of 60" in res.stderr
    assert "not finished: robustness" in res.stderr
    data = json.loads((out / "comparison.json").read_text())
    assert set(data) == {"decomposition"}
    assert data["decomposition"]["interrupted"] is True
    assert data["decomposition"]["satisfied"] is True
    assert sorted(q.name for q in out.iterdir()) == ["comparison.json"]


def test_simulate_discards_the_interrupted_step(monkeypatch):
    """Inside deferred_sigint a SIGINT during a real IPOPT solve only sets the flag: the solve
    completes (not a failure), and simulate raises KeyboardInterrupt after it instead of
    recording it."""
    from stlcontrol.runner import build_controller

    scen = load_scenario("paper")
    ctrl = build_controller(scen)
    seen = []
    step = ctrl.step

    def spy(state, x, t):
        if len(seen) == 20:
            # Sent from another thread while this step's IPOPT solve runs.
            threading.Timer(0.0005, os.kill, (os.getpid(), signal.SIGINT)).start()
        out = step(state, x, t)
        seen.append(out.info)
        return out

    monkeypatch.setattr(ctrl, "step", spy)
    with interrupt.deferred_sigint(), pytest.raises(KeyboardInterrupt):
        simulate(ctrl.system, ctrl, np.asarray(scen.x0), scen.t_final, scen.dt,
                 spec=scen.formula())
    assert 21 <= len(seen) <= 25
    assert all(info.success for info in seen), [i.status for i in seen if not i.success]


def test_python_api_simulate_raises_keyboard_interrupt_after_the_step():
    """From Python (no CLI), a SIGINT during a step is raised after it, never swallowed."""
    import os
    import signal

    import numpy as np

    import stlcontrol as sc
    from stlcontrol.control.base import StepInfo, StepOutput
    from stlcontrol.dynamics import single_integrator

    class Interrupting:
        name = "interrupting"
        steps = 0

        def init(self, x0, t0=0.0):
            return None

        def step(self, state, x, t):
            Interrupting.steps += 1
            if Interrupting.steps == 3:
                os.kill(os.getpid(), signal.SIGINT)  # lands "inside the solver"
            info = StepInfo(success=True, status="ok", iterations=0, slack=0.0,
                            solve_time_s=0.0)
            return StepOutput(u=np.zeros(1), info=info, state=None)

    with pytest.raises(KeyboardInterrupt):
        sc.simulate(single_integrator(1), Interrupting(), [0.0], 1.0, 0.1,
                    spec=sc.parse("G[0, 1] (x >= -1)"))
    assert Interrupting.steps == 3
