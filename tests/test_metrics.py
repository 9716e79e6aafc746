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


# ------------------------------------------------------------- every Always the run kept
#
# The reference below is written from the rules of the Metrics docstring with plain loops
# over samples (dt = 1), for the patterns the decomposition has: G, U, reach and stay,
# recurrence, a choice between tasks, and conjunctions of them.

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from stlcontrol.sim.metrics import violation_mask, violations_by_task  # noqa: E402

N = 12


def _atom_text(atom):
    sig, op, c = atom
    return f"({sig} {op} {c})"


def _h(atom, tr, k):
    sig, op, c = atom
    v = tr[sig][k]
    return v - c if op == ">=" else c - v


def _win(t, a, b):
    return range(t + a, min(t + b, N - 1) + 1)


def _text(f):
    kind = f[0]
    if kind == "G":
        return f"G[{f[1]}, {f[2]}] {_atom_text(f[3])}"
    if kind == "U":
        return f"{_atom_text(f[3])} U[{f[1]}, {f[2]}] {_atom_text(f[4])}"
    if kind == "FG":
        return f"F[{f[1]}, {f[2]}] G[{f[3]}, {f[4]}] {_atom_text(f[5])}"
    if kind == "GF":
        return f"G[{f[1]}, {f[2]}] F[{f[3]}, {f[4]}] {_atom_text(f[5])}"
    if kind == "choice":  # F[a,b] p | G[c,d] q
        return f"(F[{f[1]}, {f[2]}] {_atom_text(f[5])} | G[{f[3]}, {f[4]}] {_atom_text(f[6])})"
    raise AssertionError(kind)


def _ref(f, tr, until):
    """Violated sample indices of one pattern at t = 0, by loops."""
    def holds(atom, k):
        return _h(atom, tr, k) >= 0

    kind = f[0]
    if kind == "G":
        return {k for k in _win(0, f[1], f[2]) if not holds(f[3], k)}
    if kind == "U":
        a, b, left, right = f[1:]
        hits = [k for k in _win(0, a, b) if holds(right, k)]
        end = hits[0] if hits else min(b, N - 1)
        start = 0 if until == "standard" else a
        return {k for k in range(start, end + 1) if not holds(left, k)}
    if kind == "FG":
        a, b, c, d, p = f[1:]
        for t in _win(0, a, b):  # a time at which the dwell is kept in full
            if all(holds(p, k) for k in _win(t, c, d)):
                return set()
        for t in _win(0, a, b):  # else the first dwell entered
            if t + c < N and holds(p, t + c):
                return {k for k in _win(t, c, d) if not holds(p, k)}
        return set()
    if kind == "GF":
        a, b, c, d, p = f[1:]
        return {t for t in _win(0, a, b) if not any(holds(p, k) for k in _win(t, c, d))}
    if kind == "choice":
        a, b, c, d, p, q = f[1:]
        f_vals = [_h(p, tr, k) for k in _win(0, a, b)]
        g_vals = [_h(q, tr, k) for k in _win(0, c, d)]
        f_rho = max(f_vals, default=-np.inf)
        g_rho = min(g_vals, default=np.inf)
        f_sat, g_sat = f_rho >= 0 and any(v >= 0 for v in f_vals), all(v >= 0 for v in g_vals)
        take_g = (not f_sat) and (g_sat or g_rho > f_rho)
        return {k for k in _win(0, c, d) if not holds(q, k)} if take_g else set()
    raise AssertionError(kind)


atoms = st.tuples(st.sampled_from(["x", "y"]), st.sampled_from([">=", "<="]),
                  st.integers(-1, 1))


def _interval(lo=0, hi=6):
    return st.tuples(st.integers(lo, hi), st.integers(0, 4)).map(lambda p: (p[0], p[0] + p[1]))


patterns = st.one_of(
    st.tuples(st.just("G"), _interval(), atoms).map(lambda t: ("G", *t[1], t[2])),
    st.tuples(st.just("U"), _interval(), atoms, atoms).map(lambda t: ("U", *t[1], t[2], t[3])),
    st.tuples(_interval(), _interval(0, 4), atoms).map(lambda t: ("FG", *t[0], *t[1], t[2])),
    st.tuples(_interval(), _interval(0, 3), atoms).filter(lambda t: t[1][1] > t[1][0]).map(
        lambda t: ("GF", *t[0], *t[1], t[2])),
    st.tuples(_interval(), _interval(), atoms, atoms).filter(lambda t: t[0] != t[1]).map(
        lambda t: ("choice", *t[0], *t[1], t[2], t[3])),
)
signal_values = st.lists(st.sampled_from([-2.0, -1.0, 0.0, 1.0, 2.0]), min_size=N, max_size=N)


@settings(max_examples=300, deadline=None)
@given(st.lists(patterns, min_size=1, max_size=3), signal_values, signal_values,
       st.sampled_from(["standard", "paper"]))
def test_violations_match_a_reference_written_by_loops(parts, xs, ys, until):
    tr = {"x": np.array(xs), "y": np.array(ys)}
    phi = sc.parse(" & ".join(_text(f) for f in parts))
    expected = set().union(*(_ref(f, tr, until) for f in parts))
    assert set(np.flatnonzero(violation_mask(phi, tr, 1.0, until))) == expected
    assert violating_samples(phi, tr, 1.0, until) == len(expected)
    if sc.satisfied(phi, tr, 1.0, until=until):
        assert not expected
    # the per-task counts are the same rules, task by task
    by_task = violations_by_task(phi, tr, 1.0, until)
    assert sum(by_task.values()) >= len(expected)
    if len(parts) == 1:
        assert sum(by_task.values()) == len(expected)


def test_a_g_in_a_choice_a_dwell_and_a_recurrence_now_count():
    # x: 0 1 2 3 4 5 6 7 8 9 10 11
    x = np.array([0, 0, 1, 1, 0, 1, 1, 0, 0, 0, 0, 0], float)
    tr = {"x": x, "y": np.zeros(N)}
    # A choice neither branch of which holds: G[0, 5] (x >= 1) (rho -1) is judged, not
    # F[0, 11] (y >= 2) (rho -2).
    phi = sc.parse("F[0, 11] (y >= 2) | G[0, 5] (x >= 1)")
    assert violating_samples(phi, tr, 1.0) == 3  # samples 0, 1, 4
    assert violations_by_task(phi, tr, 1.0) == {"G1b1": 3}
    # Reach and stay, never kept in full: the dwell entered at 2, [2, 5], fails at 4.
    phi = sc.parse("let stay = x >= 1; F[0, 3] G[0, 3] stay")
    assert violating_samples(phi, tr, 1.0) == 1
    assert violations_by_task(phi, tr, 1.0) == {"F1": 1}
    # Recurrence: x >= 1 within every [t, t + 1] for t in [0, 8]: fails at t = 0, 7, 8.
    phi = sc.parse("G[0, 8] F[0, 1] (x >= 1)")
    assert violating_samples(phi, tr, 1.0) == 3
    # The old count (top-level G and U only) had 0 for all three; top-level G is unchanged.
    assert violating_samples(sc.parse("G[0, 5] (x >= 1)"), tr, 1.0) == 3


def test_a_dwell_kept_later_in_the_window_counts_nothing():
    # entered at 2 and left at 4 (a failed dwell), then kept in full from 5 to 8
    x = np.array([0, 0, 1, 1, 0, 1, 1, 1, 1, 0, 0, 0], float)
    phi = sc.parse("F[0, 6] G[0, 3] (x >= 1)")
    assert sc.satisfied(phi, {"x": x}, 1.0)
    assert violating_samples(phi, {"x": x}, 1.0) == 0


def test_violations_by_task_are_in_the_metrics_and_results_json():
    r = _result("G[0, 2] (x >= 0.5) & F[0, 2] (x >= 1)")
    m = r.metrics
    # x = 0, 0.1, ..., 0.4 fail x >= 0.5: samples 0-4
    assert m.violating_samples == 5 and m.violations_by_task == {"G1": 5}
    assert r.to_dict()["violations_by_task"] == {"G1": 5}
