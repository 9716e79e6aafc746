"""simulate(stop_when_decided=True): the run stops at the first sample after which no
continuation can satisfy the spec, and not before; measured against the full run."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

import stlcontrol as sc
from stlcontrol.dynamics import single_integrator


@dataclass
class _Out:
    u: np.ndarray
    info: object
    state: object


class ConstantInput:
    """Drives a single integrator at a fixed velocity (a controller that ignores the spec)."""

    name = "constant"

    def __init__(self, u):
        self.u = np.asarray(u, float)

    def init(self, x0, t0=0.0):
        return None

    def step(self, state, x, t):
        from stlcontrol.control.base import StepInfo

        return _Out(self.u, StepInfo(success=True, status="constant", iterations=0,
                                     slack=0.0, solve_time_s=0.0), None)


SYSTEM = single_integrator(2)


def _run(spec, u, stop):
    return sc.simulate(SYSTEM, ConstantInput(u), np.zeros(2), 10.0, 0.1,
                       spec=sc.parse(spec), stop_when_decided=stop)


def test_a_violated_always_stops_the_run_at_the_first_violating_sample():
    spec = "G[0, 10] (x <= 1) & F[5, 10] (y >= 100)"
    full, early = _run(spec, [0.5, 0.0], False), _run(spec, [0.5, 0.0], True)
    x = full.states[:, 0]
    first = int(np.flatnonzero(x > 1)[0])  # x = 0.5 t exceeds 1 after t = 2
    assert early.times[-1] == pytest.approx(full.times[first])
    assert early.early_verdict["time"] == pytest.approx(full.times[first])
    assert early.early_verdict["upper"] < 0
    # the certain bound holds for the whole run's robustness
    rho_full = float(sc.robustness(full.spec, full.trace(), 0.1)[0])
    assert rho_full <= early.early_verdict["upper"] + 1e-12
    assert not early.metrics.satisfied and not full.metrics.satisfied
    np.testing.assert_array_equal(early.states, full.states[: first + 1])
    assert full.early_verdict is None and len(full.steps) == 100
    assert "early_verdict" in early.to_dict() and "early_verdict" not in full.to_dict()


def test_a_spec_that_can_still_be_met_runs_to_the_end():
    # F[5, 10] (x >= 4) is open until t = 8 (x = 0.5 t); it is then met: no early stop
    early = _run("F[5, 10] (x >= 4) & G[0, 10] (y <= 1)", [0.5, 0.0], True)
    assert early.early_verdict is None and early.times[-1] == pytest.approx(10.0)
    assert early.metrics.satisfied


def test_an_eventually_that_can_no_longer_be_met_stops_at_its_deadline():
    early = _run("F[0, 3] (x >= 4)", [0.5, 0.0], True)  # x = 1.5 at t = 3
    assert early.early_verdict is not None
    assert early.times[-1] == pytest.approx(3.0)


def test_a_sweep_stops_runs_at_a_certain_violation_with_the_same_verdicts(tmp_path):
    """Half the runs start inside the forbidden band (x0.y = 1.5 > 1): violated at t = 0.
    With early stops their rows record decided_at 0 and the monitor's bound, the verdicts
    are those of the full runs, and the stopped runs take less time."""
    from stlcontrol.sweeps.api import sweep
    from sweep_cases import TINY, write

    text = TINY.replace('"x0.y" = {uniform = [-0.2, 0.2]}', '"x0.y" = {values = [0.0, 1.5]}')
    text = text.replace("seed = 1", 'seed = 1\ndesign = "grid"')
    path = write(tmp_path, text)
    early = sweep(str(path), out=tmp_path / "a", workers=0, figures=False)
    full = sweep(str(path), out=tmp_path / "b", workers=0, figures=False,
                 stop_when_decided=False)
    e, f = early.sort_values("index"), full.sort_values("index")
    assert list(e["satisfied"]) == list(f["satisfied"])
    bad = e["param:x0.y"] == 1.5
    assert bad.any() and (~bad).any()
    assert (e.loc[bad, "decided_at"] == 0.0).all() and e.loc[~bad, "decided_at"].isna().all()
    assert f["decided_at"].isna().all()
    assert (e.loc[bad, "robustness"] < 0).all()
    # every full run's robustness is below the bound the early row recorded
    assert (f.loc[bad.values, "robustness"].values <= e.loc[bad, "robustness"].values
            + 1e-9).all()
    assert e.loc[bad, "total_time_s"].sum() < f.loc[bad.values, "total_time_s"].sum()
