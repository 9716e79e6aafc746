"""The run-time task rules on hand-made traces: each is sound (what it commits to implies the
original formula), checked with the semantics module."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import stlcontrol as sc
from stlcontrol.control.supervisor import (
    StallState,
    best_tour,
    commit_dwell,
    next_recurrence_window,
    pick_tied,
    update_stall,
)
from stlcontrol.control.supervisor.until import left_end, row_on
from stlcontrol.stl.decompose import decompose

DT = 0.5
TRACES = st.lists(st.integers(-3, 3), min_size=30, max_size=40).map(
    lambda v: np.asarray(v, float) / 2 + 0.25)


def _g(start, end, text):
    """G[start, end] text, evaluated at 0 (the committed task)."""
    return sc.parse(f"G[{start:g}, {end:g}] ({text})")


@settings(max_examples=150, deadline=None)
@given(TRACES, st.integers(0, 4), st.integers(0, 4), st.integers(0, 3), st.integers(0, 4))
def test_reach_and_stay_commitment_implies_the_original(xs, a, w, c, dw):
    b, d = a + w, c + dw
    text = f"F[{a}, {b}] G[{c}, {d}] (x >= 0)"
    task = decompose(text).eventually[0]
    trace = {"x": xs}
    times = np.arange(xs.size) * DT
    commit = None
    for k, t in enumerate(times):
        commit = commit_dwell(task, t, [xs[k]], margin=0.0)
        if commit is not None:
            break
    if commit is None:
        return
    kept = sc.satisfied(_g(commit.start, commit.end, "x >= 0"), trace, DT)
    if kept:
        assert sc.satisfied(sc.parse(text), trace, DT)


@settings(max_examples=150, deadline=None)
@given(TRACES, TRACES, st.integers(0, 3))
def test_reach_and_stay_choice_commits_to_a_branch_that_implies_the_original(xs, ys, a):
    text = f"F[{a}, {a + 4}] (G[0, 2] (x >= 0) | G[0, 2] (y >= 0))"
    task = decompose(text).eventually[0]
    n = min(xs.size, ys.size)
    trace = {"x": xs[:n], "y": ys[:n]}
    for k in range(n):
        commit = commit_dwell(task, k * DT, [xs[k], ys[k]], margin=0.0)
        if commit is not None:
            branch = ("x >= 0", "y >= 0")[commit.branch]
            if sc.satisfied(_g(commit.start, commit.end, branch), trace, DT):
                assert sc.satisfied(sc.parse(text), trace, DT)
            return


@settings(max_examples=300, deadline=None)
@given(TRACES, st.integers(0, 3), st.integers(2, 6), st.integers(1, 3), st.integers(1, 4))
def test_recurrence_chain_met_throughout_implies_the_original(xs, a, w, c, dw):
    b, d = a + w, c + dw
    text = f"G[{a}, {b}] F[{c}, {d}] (x >= 0)"
    task = decompose(text).eventually[0]
    trace = {"x": xs}
    times = np.arange(xs.size) * DT
    window = (task.a, task.b)
    done = False
    for k, t in enumerate(times):
        if t > window[1] + 1e-9:
            return  # a visit missed: the chain (and the run) failed; nothing to check
        if window[0] - 1e-9 <= t and xs[k] >= 0:
            window = next_recurrence_window(task, t, DT)
            if window is None:
                done = True
                break
    if done:
        assert sc.satisfied(sc.parse(text), trace, DT)


@settings(max_examples=150, deadline=None)
@given(TRACES, TRACES, st.integers(0, 3), st.integers(0, 4))
def test_exact_until_release_implies_the_standard_until(ls, rs, a, w):
    """Left kept until the right side is first met inside [a, b], then released: whatever the
    left does afterwards, the standard Until holds."""
    b = a + w
    n = min(ls.size, rs.size)
    ls, rs = ls[:n].copy(), rs[:n]
    met = None
    for k in range(n):
        t = k * DT
        if met is None and a - 1e-9 <= t <= b + 1e-9 and rs[k] >= 0:
            met = t
        # the supervisor's own expression: the left half's row at t is on while t is in
        # [0, left_end(b, met)] (stage.stage_data)
        if not row_on(t, 0.0, left_end(b, met)):
            ls[k] = -5.0  # released: the left operand may fail from now on
    text = f"(l >= 0) U[{a}, {b}] (r >= 0)"
    trace = {"l": ls, "r": rs}
    kept = met is not None and bool(np.all(ls[: int(round(met / DT)) + 1] >= 0))
    if kept:
        assert sc.satisfied(sc.parse(text), trace, DT, until="standard")


def test_pick_tied_keeps_the_current_task_and_else_takes_the_closest():
    deadlines = [25, 25, 25, 40]
    assert pick_tied(deadlines, [-3, -1, -2, 0], [True] * 4, None) == 1
    assert pick_tied(deadlines, [-3, -1, -2, 0], [True] * 4, 2) == 2  # hysteresis
    assert pick_tied(deadlines, [-3, -1, -2, 0], [True, False, True, True], 1) == 2
    assert pick_tied(deadlines, [0, 0, 0, -9], [False, False, False, True], None) == 3
    assert pick_tied(deadlines, [0, 0, 0, 0], [False] * 4, None) is None


def test_stall_is_no_progress_over_the_window():
    s = StallState()
    stalled = []
    for k, rho in enumerate([-3.0, -2.8, -2.6, -2.58, -2.57, -2.57, -2.57, -2.57]):
        s, flag = update_stall(s, 0.5 * k, rho, window=1.5, min_gain=0.05)
        stalled.append(flag)
    assert stalled == [False, False, False, False, False, True, True, True]
    # the stall began at the first stalled step and lasts while no progress is made
    assert s.since == pytest.approx(2.5) and s.stalled_for(3.5) == pytest.approx(1.0)
    s, flag = update_stall(s, 4.0, -2.0, window=1.5, min_gain=0.05)
    assert not flag and s.since is None and s.stalled_for(4.0) == 0.0


class _Graph:
    """The one field of a TaskGraph the disjunct rule reads: task 0 has three branches
    (objective rows 0, 1, 2)."""

    branch_rows = ((0, 1, 2),)


class _Terms:
    def __init__(self, rho):
        self.rho = np.asarray(rho, float)

    def task_robustness(self, x):
        return self.rho


def _choose(branch, stuck, abandoned=(), rho=(-1.0, -2.0, -3.0)):
    from types import SimpleNamespace

    from stlcontrol.control.supervisor.disjunct import choose_branches

    events: list = []
    out = choose_branches(_Graph(), ["F1"], _Terms(rho), _Terms([0.0]), branch,
                          np.array([True]), [None], [(0.0, 10.0)],
                          SimpleNamespace(state=np.zeros(2)), events,
                          lambda i, x: x, stuck=stuck, abandoned=abandoned)
    return out, [str(e) for e in events]


def test_a_branch_stalled_on_is_abandoned_for_the_next_best_and_never_taken_again():
    (branch, left), _ = _choose((None,), None)
    assert branch == (0,) and left == (frozenset(),)  # the nearest (-rho 1)
    (branch, left), events = _choose((0,), 0)
    assert branch == (1,) and left == (frozenset({0}),)
    assert any("stalled on branch 0" in e for e in events)
    (branch, left), _ = _choose((1,), 0, left)
    assert branch == (2,) and left == (frozenset({0, 1}),)
    # every other branch abandoned: the task keeps the one it has
    (branch, left), _ = _choose((2,), 0, left)
    assert branch == (2,) and left == (frozenset({0, 1}),)
    # not stuck: the pick is kept, whatever the costs now say
    (branch, _), _ = _choose((1,), None, (frozenset({0}),), rho=(0.0, -5.0, -0.1))
    assert branch == (1,)


# -- each construct in a small closed loop, measured with the semantics module ------------

def _closed_loop(text, t_final, x0=(0.0, 0.0), **options):
    from stlcontrol.control.decomposition import DecompositionController
    from stlcontrol.control.defaults import default_config
    from stlcontrol.dynamics.models import single_integrator

    system = single_integrator(2)
    config = default_config(system, decompose(text), np.asarray(x0, float), 0.1)
    ctrl = DecompositionController(system, text, 0.1, config, **options)
    res = sc.simulate(system, ctrl, np.asarray(x0, float), t_final, 0.1)
    # solver failures are recorded, not asserted away: the single integrator with the
    # default weights has a few IPOPT iteration-limit steps on arrival (see the report)
    assert res.metrics.solver_failures <= 0.05 * len(res.steps)
    events = [(round(float(t), 1), e) for t, s in zip(res.times, res.steps, strict=False)
              for e in s.events]
    return res, events


def test_reach_and_stay_closed_loop_dwells_the_committed_time():
    text = "F[0, 8] G[0, 3] (norm([x, y] - [3, 1]) <= 0.5) & F[0, 18] (x <= -1)"
    res, events = _closed_loop(text, 18.0)
    assert sc.satisfied(sc.parse(text), res.trace(), 0.1)
    assert any("committed to branch 0" in e for _, e in events)


def test_choice_of_reach_and_stay_closed_loop_reports_the_branch():
    text = ("F[0, 10] (G[0, 2] (norm([x, y] - [-3, 0]) <= 0.5)"
            " | G[0, 2] (norm([x, y] - [3, 0]) <= 0.5)) & F[0, 16] (norm([x, y] - [5, 3]) <= 0.5)")
    res, events = _closed_loop(text, 16.0)
    assert sc.satisfied(sc.parse(text), res.trace(), 0.1)
    # the branch on the way to the next goal is picked, and the commitment is recorded
    assert any("pursues branch 1" in e for _, e in events)
    assert any("committed to branch 1" in e for _, e in events)


def test_recurrence_closed_loop_patrols_two_regions():
    text = ("G[0, 10] F[0, 5] (norm([x, y] - [1.2, 0]) <= 0.5)"
            " & G[0, 10] F[0, 5] (norm([x, y] - [-1.2, 0]) <= 0.5)")
    res, events = _closed_loop(text, 15.0)
    assert sc.satisfied(sc.parse(text), res.trace(), 0.1)
    assert sum("visit" in e for _, e in events) >= 2


def test_exact_until_closed_loop_crosses_the_door_after_the_key():
    """The goal lies behind a door that may be crossed once the key was visited: the static
    rewrite keeps the door shut for the whole window and misses the goal; the exact Until
    releases it and the whole spec holds (standard semantics)."""
    door = "(x >= 2 & x <= 3 & y >= -3 & y <= 3)"
    text = (f"!{door} U[0, 20] (norm([x, y] - [0, 2]) <= 0.5)"
            " & F[0, 20] (norm([x, y] - [5, 0]) <= 0.5)"
            " & G[0, 20] (y <= 3 & y >= -3)")
    res, events = _closed_loop(text, 20.0)
    assert sc.satisfied(sc.parse(text), res.trace(), 0.1)
    assert any("released" in e for _, e in events)
    static, _ = _closed_loop(text, 20.0, exact_until=False)
    assert not sc.satisfied(sc.parse(text), static.trace(), 0.1)


def test_methods_without_the_supervisor_split_refuse_run_time_tasks():
    import pytest

    from stlcontrol.control.controller import StepController
    from stlcontrol.dynamics.models import single_integrator

    with pytest.raises(sc.ControllerError, match="reach-and-stay and recurrence") as err:
        StepController(single_integrator(2), "F[0, 5] G[0, 1] (x >= 1)", 0.1,
                       method="cbf_only")
    assert "F1" in str(err.value) and "use the decomposition method" in str(err.value)


def test_results_report_the_branch_taken_and_when():
    text = ("F[0, 10] (G[0, 1] (norm([x, y] - [-3, 0]) <= 0.5)"
            " | G[0, 1] (norm([x, y] - [2, 0]) <= 0.5))")
    res, events = _closed_loop(text, 10.0)
    data = res.to_dict()
    assert any("committed to branch 1" in d["event"] for d in data["decisions"])
    t = next(d["t"] for d in data["decisions"] if "committed" in d["event"])
    d = np.linalg.norm(res.states[int(round(t / 0.1)), :2] - np.array([2.0, 0.0]))
    assert d <= 0.5  # committed where the branch holds


def _tour_length(start, nodes, order):
    here, total = np.asarray(start, float), 0.0
    for i, j in order:
        total += float(np.linalg.norm(nodes[i][j] - here))
        here = nodes[i][j]
    return total


POINTS = st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), min_size=1, max_size=2)


@settings(max_examples=80, deadline=None)
@given(st.lists(POINTS, min_size=1, max_size=5), st.tuples(st.floats(-5, 5), st.floats(-5, 5)))
def test_best_tour_is_the_shortest_by_brute_force(groups, start):
    """Every order and every choice of one node per task, enumerated: none is shorter."""
    import itertools

    nodes = [np.array(g, float) for g in groups]
    order, length = best_tour(start, nodes)
    assert sorted(i for i, _ in order) == list(range(len(nodes)))  # each task once
    assert length == pytest.approx(_tour_length(start, nodes, order), abs=1e-9)
    brute = min(
        _tour_length(start, nodes, list(zip(perm, pick, strict=True)))
        for perm in itertools.permutations(range(len(nodes)))
        for pick in itertools.product(*[range(len(nodes[i])) for i in perm]))
    assert length <= brute + 1e-9


def test_best_tour_beats_nearest_first_where_greedy_strands_a_far_task():
    # greedy from 0 goes right (1, then 2, 3) and leaves -1.5 for last: 3 + 4.5 = 7.5;
    # the tour goes left first: 1.5 + 4.5 = 6
    nodes = [np.array([[1.0, 0]]), np.array([[2.0, 0]]), np.array([[3.0, 0]]),
             np.array([[-1.5, 0]])]
    order, length = best_tour(np.zeros(2), nodes)
    assert length == pytest.approx(6.0)
    assert order[0][0] == 3
    greedy, g_len = best_tour(np.zeros(2), nodes, exact_limit=0)
    assert greedy[0][0] == 0 and g_len == pytest.approx(7.5)
