"""Table I metrics against values computed by hand on tiny traces."""

import numpy as np
import pytest

import stlcontrol as sc
from stlcontrol.sim.metrics import (
    observable_score,
    path_length,
    solve_time_summary,
    task_times,
    violating_samples,
)


def test_violating_samples_always_and_until_by_hand():
    x = np.array([1.0, -1.0, -1.0, 1.0, -1.0, 1.0])
    tr = {"x": x, "y": np.array([0.0, 0.0, 0.0, 2.0, 0.0, 0.0])}
    # G[1,3] (x >= 0): samples 1, 2 violate (3 holds)
    assert violating_samples(sc.parse("G[1, 3] (x >= 0)"), tr, 1.0) == 2
    # (x >= 0) U[2,5] (y >= 1): psi2 first holds at 3; psi1 checked on [0, 3] (standard):
    # samples 1, 2 violate; with the paper's semantics on [2, 3]: sample 2 only
    phi = sc.parse("(x >= 0) U[2, 5] (y >= 1)")
    assert violating_samples(phi, tr, 1.0, "standard") == 2
    assert violating_samples(phi, tr, 1.0, "paper") == 1
    # psi2 never holds: psi1 checked up to b = 5 (standard): samples 1, 2, 4
    phi = sc.parse("(x >= 0) U[2, 5] (y >= 5)")
    assert violating_samples(phi, tr, 1.0) == 3
    # F conjuncts do not count
    assert violating_samples(sc.parse("F[0, 5] (x >= 5)"), tr, 1.0) == 0


def test_a_sample_violating_two_conjuncts_counts_once():
    tr = {"x": -np.ones(11)}
    phi = sc.parse("G[0, 10] (x >= 0) & G[0, 10] (x >= 1)")
    assert violating_samples(phi, tr, 1.0) == 11


def test_task_times_by_hand():
    tr = {"x": np.array([0.0, 2.0, 0.0, 0.0, 2.0, 2.0, 0.0])}
    phi = sc.parse("let r = x >= 1; F[3, 5] r & F[0, 6] (x >= 3) & (x <= 5) U[2, 6] r")
    times = task_times(phi, tr, 1.0)
    assert set(times) == {"r#1", "F2", "r#3"}
    r1 = times["r#1"]
    assert (r1.window, r1.satisfied_at, r1.first_entry) == ((3.0, 5.0), 4.0, 1.0)
    assert times["F2"].satisfied_at is None and times["F2"].first_entry is None
    assert times["r#3"].satisfied_at == 4.0


def test_observable_score_by_hand():
    tr = {"x": np.array([-2.0, 1.0, 3.0]), "y": np.array([0.5, -1.0, 2.0])}
    # F[1,2] (x >= 0): max over [1,2] of x = 3; G[0,1] (y >= 0): min over [0,1] = -1
    assert observable_score(sc.parse("F[1, 2] (x >= 0) & G[0, 1] (y >= 0)"), tr, 1.0) == -1.0
    # U[0,2]: max over [0,2] of min(x, y) = max(-2, -1, 2) = 2
    assert observable_score(sc.parse("(y >= 0) U[0, 2] (x >= 0)"), tr, 1.0) == 2.0


def test_path_length_and_solve_time_summary():
    p = np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 5.0]])
    assert path_length(p) == 6.0
    s = solve_time_summary(np.array([0.001, 0.002, 0.003]))
    assert s["median"] == pytest.approx(2.0) and s["total"] == pytest.approx(6.0)
    assert s["max"] == pytest.approx(3.0)


def _result(spec: str):
    from stlcontrol.dynamics import single_integrator
    from stlcontrol.sim.result import SimulationResult

    n = 21
    x = np.linspace(0.0, 2.0, n)
    return SimulationResult(
        system=single_integrator(1), spec=sc.parse(spec), controller_name="by hand", dt=0.1,
        times=np.arange(n) * 0.1, states=x[:, None], inputs=np.zeros((n - 1, 1)), steps=(),
        wall_time_s=0.0,
    )


def test_spec_outside_the_fragment_gets_no_task_times():
    m = _result("F[0, 1] (x >= 1) | (G[0, 2] (x >= 0) & (F[0, 1] (x >= 1) | G[0, 2] (x >= 0)))"
                ).metrics
    assert m.task_times == {} and m.satisfied


def test_a_trace_error_in_the_task_times_is_not_hidden(monkeypatch):
    # metrics used to catch every ValueError, so any TraceError became "no task times".
    import stlcontrol.sim.metrics as metrics

    def broken(*args, **kwargs):
        raise sc.TraceError("trace signal 'x' is NaN at sample 3")

    monkeypatch.setattr(metrics, "task_times", broken)
    with pytest.raises(sc.TraceError, match="NaN at sample 3"):
        metrics.compute_metrics(_result("F[0, 1] (x >= 1)"))
