"""Choices between tasks (issue 9, item 2): decomposition, the commitment rule on hand-made
values and traces (soundness checked with the semantics module), and closed loops whose
outcome is measured with the semantics module."""

import math
import tomllib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import stlcontrol as sc
from stlcontrol.control.supervisor.choices import (
    ChoiceState,
    TaskStatus,
    branch_value,
    decide,
    task_failed,
    task_value,
)
from stlcontrol.stl.decompose import decompose
from stlcontrol.stl.semantics import robustness

DT = 0.5


def _shape(dec):
    """(name, kind, a, b, choice, branch) of every task."""
    return [(t.name, t.kind, t.a, t.b, t.choice, t.branch_of) for t in dec.tasks]


# -- decomposition ------------------------------------------------------------------------
def test_eventually_or_always_is_a_choice_of_two_branches():
    dec = decompose("F[0, 10] (x >= 1) | G[0, 20] (y >= 1)")
    assert _shape(dec) == [("F1b0", "eventually", 0, 10, 1, 0),
                           ("G1b1", "always", 0, 20, 1, 1)]
    assert [(c.index, c.n_branches) for c in dec.choices] == [(1, 2)]
    assert "Choice 1" in str(dec) and "branch 1: G1b1" in str(dec)


def test_a_branch_is_a_conjunction_of_tasks():
    dec = decompose("G[0, 30] (x <= 9) & ((G[0, 5] (x >= 0) & F[2, 8] (y >= 1))"
                    " | F[0, 12] (x <= 3))")
    assert sorted(_shape(dec)) == sorted([
        ("F2b0_2", "eventually", 2, 8, 2, 0), ("F2b1", "eventually", 0, 12, 2, 1),
        ("G1", "always", 0, 30, None, None), ("G2b0_1", "always", 0, 5, 2, 0)])
    assert [t.name for t in dec.branch_tasks(2, 0)] == ["F2b0_2", "G2b0_1"]


def test_different_intervals_make_a_choice_and_one_interval_is_merged():
    dec = decompose("F[0, 5] (x >= 1) | F[3, 9] (y >= 2)")
    assert [(t.a, t.b, t.branch_of) for t in dec.eventually] == [(0, 5, 0), (3, 9, 1)]
    merged = decompose("F[0, 5] (x >= 1) | F[0, 5] (y >= 2)")
    assert merged.choices == () and len(merged.eventually) == 1
    assert merged.eventually[0].choice is None


def test_branches_use_the_existing_rules():
    dec = decompose("F[0, 10] G[0, 2] (x >= 1) | G[0, 10] F[0, 3] (y >= 1)"
                    " | (x >= 0) U[1, 5] (y >= 2)")
    kinds = {t.name: (t.origin, t.branch_of) for t in dec.tasks}
    assert kinds == {"F1b0": ("reach_stay", 0), "F1b1": ("recurrence", 1),
                     "U1b2_F": ("until", 2), "U1b2_G": ("until", 2)}
    assert dec.eventually[0].dwell == 2


def test_a_negated_conjunction_of_tasks_is_a_choice():
    dec = decompose("!(G[0, 5] (x >= 1) & F[0, 3] (y >= 1))")
    assert [(t.kind, t.branch_of) for t in dec.tasks] == [("eventually", 0), ("always", 1)]


def test_labels_name_branch_tasks_and_duplicates_stay_apart():
    dec = decompose("let R = x >= 1; F[0, 2] R | F[5, 6] R")
    names = [t.name for t in dec.tasks]
    assert len(set(names)) == 2


@pytest.mark.parametrize("text, fragment, why", [
    ("F[0, 1] (x >= 0) | (G[0, 1] (y >= 0) & (F[0, 2] (x >= 1) | G[0, 3] (y <= 0)))",
     "F[0, 2] (x >= 1) | G[0, 3] (y <= 0)", "nested choice"),
    ("F[0, 1] (x >= 0) | !((x >= 0) U[0, 1] (y >= 0))", "U[0, 1]", "negated Until"),
    ("F[0, 1] (x >= 0) | (y >= 0)", "y >= 0", "only t = 0"),
])
def test_what_stays_refused_is_named_with_a_caret(text, fragment, why):
    with pytest.raises(sc.FragmentError) as err:
        decompose(text)
    msg = str(err.value)
    assert why in msg and fragment in msg and "^" in msg and "fix:" in msg


TRACES = st.lists(st.integers(-3, 3), min_size=24, max_size=24).map(
    lambda v: np.asarray(v, float) / 2 + 0.25)
CHOICE_SPECS = ["F[0, 3] (x >= 0) | G[1, 4] (y >= 0)",
                "(G[0, 2] (x >= 0) & F[1, 4] (y >= 0)) | F[0, 6] (x <= 0 & y <= 0)",
                "F[0, 2] (x >= 1) | F[3, 5] (y >= 1)",
                "G[0, 6] (x >= -1) & (F[0, 2] (y >= 1) | (x >= 0) U[1, 4] (y >= 0))"]


@settings(max_examples=100, deadline=None)
@given(TRACES, TRACES, st.sampled_from(CHOICE_SPECS))
def test_the_rebuilt_formula_and_every_branch_imply_the_original(xs, ys, text):
    trace = {"x": xs, "y": ys}
    dec = decompose(text)
    original = sc.satisfied(dec.original, trace, DT)
    if sc.satisfied(dec.formula, trace, DT):
        assert original
    for c in dec.choices:
        for j in range(c.n_branches):
            fixed = [t.formula for t in dec.tasks if t.choice is None]
            branch = [t.formula for t in dec.branch_tasks(c.index, j)]
            if all(sc.satisfied(f, trace, DT) for f in fixed + branch):
                assert original


# -- the rule on hand-made values ---------------------------------------------------------
def test_task_values():
    ev = TaskStatus("eventually", 0, 10, -2.0)
    assert task_value(ev, 6.0, 0.1) == pytest.approx(-0.5)  # 2 to go in 4 s
    assert task_value(TaskStatus("eventually", 0, 10, -2.0, met=True), 6.0, 0.1) == math.inf
    assert task_value(ev, 10.5, 0.1) == -math.inf and task_failed(ev, 10.5)
    g = TaskStatus("always", 4, 8, -1.0)
    assert task_value(g, 2.0, 0.1) == pytest.approx(-0.5)  # reach it by a = 4
    assert task_value(g, 5.0, 0.1) == -math.inf and task_failed(g, 5.0)
    assert task_value(TaskStatus("always", 4, 8, 0.3), 5.0, 0.1) == math.inf
    assert task_value(TaskStatus("always", 4, 8, -1.0), 9.0, 0.1) == math.inf
    assert branch_value([ev, g], 2.0, 0.1) == pytest.approx(-0.5)
    assert branch_value([], 2.0, 0.1) == math.inf


def _ev(rho, b=10.0, met=False, a=0.0):
    return [TaskStatus("eventually", a, b, rho, met)]


def test_first_step_chooses_the_best_branch():
    s, events = decide(ChoiceState(1), [_ev(-4.0), _ev(-2.0)], 0.0, 0.1)
    assert s.chosen == 1 and not s.committed
    assert events == ("choice 1: branch 1 chosen at 0 s (values -0.4, -0.2)",)


def test_hysteresis_keeps_an_uncommitted_branch_against_a_small_advantage():
    s, _ = decide(ChoiceState(1), [_ev(-2.0), _ev(-2.1)], 0.0, 0.1)
    assert s.chosen == 0
    s, events = decide(s, [_ev(-2.0), _ev(-1.8)], 1.0, 0.1)  # 0.022 better: kept
    assert s.chosen == 0 and events == ()
    s, events = decide(s, [_ev(-2.0), _ev(-0.5)], 2.0, 0.1)  # 0.19 better: switched
    assert s.chosen == 1 and "was 0" in events[0]


def test_commitment_once_a_task_of_the_branch_is_met_or_an_always_window_begins():
    s, _ = decide(ChoiceState(1), [_ev(-2.0), _ev(-3.0)], 0.0, 0.1)
    s, events = decide(s, [_ev(0.1, met=True), _ev(-3.0)], 1.0, 0.1)
    assert s.committed and events == ("choice 1: committed to branch 0 at 1 s",)
    # committed: a far better branch no longer takes over
    s, events = decide(s, [_ev(-5.0, b=20), _ev(5.0)], 2.0, 0.1)
    assert s.chosen == 0 and events == ()
    g = [TaskStatus("always", 3, 8, 0.5)]
    s, _ = decide(ChoiceState(2), [g, _ev(-9.0)], 0.0, 0.1)
    assert s.chosen == 0 and not s.committed  # G not begun: value 0.5/3 > -0.9
    s, events = decide(s, [g, _ev(-9.0)], 3.0, 0.1)
    assert s.committed and "committed to branch 0" in events[0]


def test_a_failed_branch_is_left_and_remembered():
    g = [TaskStatus("always", 0, 8, -0.2)]  # false inside its window: failed at once
    s, events = decide(ChoiceState(1), [g, _ev(-5.0)], 0.0, 0.1)
    assert s.chosen == 1 and s.failed == (True, False)
    g_ok = [TaskStatus("always", 0, 8, 1.0)]
    s, _ = decide(s, [g_ok, _ev(-5.0)], 1.0, 0.1)
    assert s.chosen == 1 and s.failed == (True, False)  # a violated G stays violated
    # a committed branch that fails (its G becomes false) is left for one still possible
    br0 = _ev(0.2, met=True) + [TaskStatus("always", 0, 8, 0.5)]
    s, _ = decide(ChoiceState(3), [br0, _ev(-3.0, b=9)], 1.0, 0.1)
    assert s.chosen == 0 and s.committed
    br0 = _ev(0.2, met=True) + [TaskStatus("always", 0, 8, -0.1)]
    s, events = decide(s, [br0, _ev(-3.0, b=9)], 2.0, 0.1)
    assert s.chosen == 1 and events[0].startswith("choice 3: branch 0 failed at 2 s")
    assert not s.committed


def _statuses(dec, c, trace, k, met):
    """TaskStatus of every branch of choice c at sample k (met: per task name)."""
    out = []
    for j in range(c.n_branches):
        br = []
        for task in dec.branch_tasks(c.index, j):
            rho = float(robustness(task.psi, trace, DT)[k])
            br.append(TaskStatus(task.kind, task.a, task.b, rho, met.get(task.name, False)))
        out.append(br)
    return out


@settings(max_examples=100, deadline=None)
@given(TRACES, TRACES, TRACES, st.sampled_from(CHOICE_SPECS[:3]), st.integers(1, 20))
def test_the_rule_on_traces_is_sound(xs, ys, other, text, cut):
    """Run the rule along a trace: the chosen branch's tasks imply the original, and a branch
    reported failed at step k is false on every continuation (here: the trace with its
    samples after k replaced)."""
    trace = {"x": xs, "y": ys}
    dec = decompose(text)
    (c,) = dec.choices
    state, met = ChoiceState(c.index), {}
    failed_at = {}
    for k in range(xs.size):
        t = k * DT
        for task in dec.tasks:
            rho = robustness(task.psi, trace, DT)[k]
            if task.kind == "eventually" and task.a <= t <= task.b and rho >= 0:
                met[task.name] = True
        state, _ = decide(state, _statuses(dec, c, trace, k, met), t, DT)
        for j, f in enumerate(state.failed):
            if f:
                failed_at.setdefault(j, k)
    chosen = [t.formula for t in dec.branch_tasks(c.index, state.chosen)]
    if all(sc.satisfied(f, trace, DT) for f in chosen):
        assert sc.satisfied(dec.original, trace, DT)
    for j, k in failed_at.items():
        for cont in (trace, {"x": np.r_[xs[:k + 1], other[k + 1:]],
                             "y": np.r_[ys[:k + 1], other[k + 1:]]}):
            branch = [t.formula for t in dec.branch_tasks(c.index, j)]
            assert not all(sc.satisfied(f, cont, DT) for f in branch)


# -- closed loop --------------------------------------------------------------------------
def test_not_chosen_branch_is_neither_pursued_nor_enforced():
    """`G[0, 6] (x <= -1)` is false at x0 = 0: its branch fails at once, so its barrier must
    be off (it would push the robot away from the goal of the other branch)."""
    from stlcontrol.control.controller import StepController
    from stlcontrol.dynamics import single_integrator

    spec = "F[0, 6] (x >= 2) | G[0, 6] (x <= -1)"
    ctrl = StepController(single_integrator(1), spec, 0.1)
    sup = ctrl.supervisor
    s0 = sup.init(sup.measure(np.zeros(1)))
    decision, s1 = sup.step(s0, sup.measure(np.zeros(1)), 0.0)
    assert s1.choices[0].chosen == 0 and not decision.barrier_mask.any()
    res = sc.simulate(ctrl.system, ctrl, np.zeros(1), 6.0, 0.1, spec=ctrl.decomposition.original)
    assert robustness(sc.parse(spec), res.trace(), 0.1)[0] >= 0
    events = [e for s in res.steps for e in s.events]
    assert events[0].startswith("choice 1: branch 0 chosen at 0 s")
    assert any(e.startswith("choice 1: committed to branch 0") for e in events)


def test_supervisor_switches_an_uncommitted_branch_and_masks_the_other_on_hand_made_values():
    from stlcontrol.control.controller import StepController
    from stlcontrol.control.supervisor import TaskValues
    from stlcontrol.dynamics import single_integrator

    ctrl = StepController(single_integrator(1), "F[0, 8] (x >= 2) | F[0, 10] (x <= -2)", 0.1)
    sup = ctrl.supervisor
    names = [t.name for t in sup.obj_terms.tasks]
    assert names == ["F1b0", "F1b1"]

    def vals(r0, r1):
        r = np.array([r0, r1])
        return TaskValues(r, np.zeros(0), np.zeros(1), choice=r)

    state = sup.init(vals(-2.0, -2.0))
    d, state = sup.step(state, vals(-2.0, -2.0), 0.0)  # -2/8 < -2/10: branch 1
    assert d.objective_mask.tolist() == [0.0, 1.0] and d.record.active == ("F1b1",)
    d, state = sup.step(state, vals(-0.5, -2.5), 1.0)  # -0.07 against -0.28: switched
    assert d.objective_mask.tolist() == [1.0, 0.0] and state.choices[0].chosen == 0
    assert d.record.events[0].startswith("choice 1: branch 0 chosen at 1 s, was 1")
    d, state = sup.step(state, vals(0.1, -3.0), 2.0)  # F1b0 met: committed
    assert state.choices[0].committed and d.record.met == ("F1b0",)
    d, state = sup.step(state, vals(0.1, 5.0), 3.0)  # committed: kept
    assert state.choices[0].chosen == 0 and not d.objective_mask.any()


SPEC = ("G[0, 9] !(norm(p - [1.2, 0.3]) <= 0.4)"
        " & (F[0, 5] (norm(p - [2.5, 0]) <= 0.5) | F[3, 9] (norm(p - [0, 2]) <= 0.5))")
SCENARIO = f"""
name = "choice"
[system]
kind = "double_integrator"
dim = 2
[simulation]
x0 = [0, 0, 0, 0]
t_final = 9.0
dt = 0.1
[spec]
text = "{SPEC}"
[controller]
horizon = 8
"""


@pytest.mark.parametrize("method", ["decomposition", "cbf_only", "robustness"])
def test_closed_loop_choice_with_different_intervals(method, tmp_path):
    from stlcontrol.runner import run_scenario
    from stlcontrol.scenario import parse_scenario

    scen = parse_scenario(tomllib.loads(SCENARIO), "test")
    res = run_scenario(scen, method)
    rho = robustness(scen.formula(), res.trace(), scen.dt)[0]
    assert rho >= 0, method
    events = [(t, e) for t, s in zip(res.times, res.steps, strict=False) for e in s.events
              if e.startswith("choice")]
    # branch 1 (goal at distance 1.5, deadline 9 s) asks a lower approach speed at t = 0
    # (1.5 / 9 = 0.167) than branch 0 (2 / 5 = 0.4); the supervisor measures robustness in
    # units of the length scale, here the goals' radius 0.5
    assert events[0] == (0.0, "choice 2: branch 1 chosen at 0 s (values -0.8, -0.333)")
    assert any("committed to branch 1" in e for _, e in events)
    # the chosen branch did the work
    (b1,) = decompose(scen.formula()).branch_tasks(2, 1)
    assert robustness(b1.formula, res.trace(), scen.dt)[0] >= 0
    # the branch not taken (its goal never approached) is not reported as a stall
    from stlcontrol.sim.diagnostics import diagnose

    assert [s.task for s in diagnose(res).stalls if s.task == "F2b0"] == []


def test_closed_loop_choice_between_a_goal_and_a_goal_then_a_region():
    """`G !O1 & (F[0,4] A | (F[0,6] B & G[5,8] C))`: B is nearer per second left (1 m in 6 s
    against 2.5 m in 4 s), so the second branch is taken, committed when B is reached."""
    from stlcontrol.runner import run_scenario
    from stlcontrol.scenario import parse_scenario

    spec = ("G[0, 8] !(norm(p - [0.8, 1.0]) <= 0.4) & (F[0, 4] (norm(p - [3, 0]) <= 0.5)"
            " | (F[0, 6] (norm(p - [0, 1.5]) <= 0.5) & G[5, 8] (y >= 0.5)))")
    text = SCENARIO.replace(SPEC, spec).replace("t_final = 9.0", "t_final = 8.0")
    scen = parse_scenario(tomllib.loads(text), "test")
    res = run_scenario(scen, "decomposition")
    assert robustness(scen.formula(), res.trace(), scen.dt)[0] >= 0
    events = [e for s in res.steps for e in s.events if e.startswith("choice")]
    # robustness per second left in units of l = 0.5 (the goals' radius)
    assert events[0] == "choice 2: branch 1 chosen at 0 s (values -1.25, -0.333)"
    assert events[1].startswith("choice 2: committed to branch 1 at")
    dec = decompose(scen.formula())
    assert all(sc.satisfied(t.formula, res.trace(), scen.dt) for t in dec.branch_tasks(2, 1))


def test_the_milp_encodes_the_choice():
    from stlcontrol.runner import run_scenario
    from stlcontrol.scenario import parse_scenario

    scen = parse_scenario(tomllib.loads(SCENARIO + "[milp]\ntime_limit = 10\n"), "test")
    res = run_scenario(scen, "milp")
    assert robustness(scen.formula(), res.trace(), scen.dt)[0] >= 0


# -- temporal operators inside the operands of U (issue 9, item 3) -----------------------
WINDOWS = st.tuples(st.integers(0, 3), st.integers(0, 3), st.integers(0, 2), st.integers(0, 2))


def _until_forms(a, w, c, dw):
    b, d = a + w, c + dw
    return [f"(x >= 0) U[{a}, {b}] F[{c}, {d}] (y >= 0)",
            f"(x >= 0) U[{a}, {b}] G[{c}, {d}] (y >= 0)",
            f"G[{c}, {d}] (x >= 0) U[{a}, {b}] (y >= 0)",
            f"G[{c}, {d}] (x >= 0) U[{a}, {b}] F[{c}, {d}] (y >= 0)"]


def test_until_operands_decompose_into_shifted_tasks():
    dec = decompose("(x >= 0) U[1, 4] F[1, 2] (y >= 0)")
    assert [(t.kind, t.a, t.b, t.origin) for t in dec.tasks] == [
        ("eventually", 2, 6, "until"), ("always", 0, 4, "until")]
    dec = decompose("(x >= 0) U[1, 4] G[1, 3] (y >= 0)")
    assert [(t.kind, t.a, t.b, t.dwell) for t in dec.tasks] == [
        ("eventually", 2, 5, 2), ("always", 0, 4, 0)]
    dec = decompose("G[1, 2] (x >= 0) U[1, 4] (y >= 0)", until="paper")
    # psi1 on [a + c, b + d], never released early (origin always)
    assert [(t.kind, t.a, t.b, t.origin) for t in dec.tasks] == [
        ("eventually", 1, 4, "until"), ("always", 2, 6, "always")]


@settings(max_examples=150, deadline=None)
@given(TRACES, TRACES, WINDOWS, st.sampled_from(["standard", "paper"]))
def test_until_operand_rewrites_imply_the_original(xs, ys, win, until):
    trace = {"x": xs, "y": ys}
    for text in _until_forms(*win):
        dec = decompose(text, until=until)
        if sc.satisfied(dec.formula, trace, DT, until=until):
            assert sc.satisfied(dec.original, trace, DT, until=until), text


def _first(values, lo, hi):
    """First sample index in [lo, hi] (seconds) with a value >= 0, or None."""
    for k in range(int(round(lo / DT)), int(round(hi / DT)) + 1):
        if values[k] >= 0:
            return k
    return None


@settings(max_examples=150, deadline=None)
@given(TRACES, TRACES, WINDOWS)
def test_exact_release_inside_until_operands_is_sound(xs, ys, win):
    """The supervisor releases the left operand when the Eventually half is met (F on the
    right: q first holds in [a+c, b+d]; G on the right: the dwell commitment at t*, then q
    kept over [t*, t* + d - c]); the left operand held up to then implies the original."""
    a, w, c, dw = win
    b, d = a + w, c + dw
    trace = {"x": xs, "y": ys}
    k = _first(ys, a + c, b + d)
    if k is not None and np.all(xs[:k + 1] >= 0):
        assert sc.satisfied(sc.parse(f"(x >= 0) U[{a}, {b}] F[{c}, {d}] (y >= 0)"), trace, DT)
    k = _first(ys, a + c, b + c)
    if (k is not None and np.all(xs[:k + 1] >= 0)
            and np.all(ys[k:k + int(round((d - c) / DT)) + 1] >= 0)):
        assert sc.satisfied(sc.parse(f"(x >= 0) U[{a}, {b}] G[{c}, {d}] (y >= 0)"), trace, DT)


@pytest.mark.parametrize("refused, why", [
    ("(F[0, 1] (x >= 0)) U[0, 5] (y >= 0)", "on the left of an Until"),
    ("(x >= 0) U[0, 5] (F[0, 1] (y >= 0) | G[0, 1] (x >= 1))", "one time"),
    ("(x >= 0) U[0, 5] F[0, 1] G[0, 1] (y >= 0)", "nested inside the F or G"),
    ("(x >= 0) U[0, 5] ((x >= 1) U[0, 1] (y >= 0))", "an Until inside an Until"),
])
def test_until_operands_that_stay_refused(refused, why):
    with pytest.raises(sc.FragmentError, match=why) as err:
        decompose(refused)
    assert "^" in str(err.value) and "fix:" in str(err.value)


def test_closed_loop_until_with_an_eventually_operand():
    """`(y <= 0.5) U[0, 4] F[0, 3] goal`: the region y <= 0.5 is kept until the goal (above
    it) is reached, then released; measured with the semantics module."""
    from stlcontrol.control.controller import StepController
    from stlcontrol.dynamics import single_integrator

    spec = "(y <= 0.5) U[0, 4] F[0, 3] (norm([x, y] - [2, 1.2]) <= 0.4)"
    ctrl = StepController(single_integrator(2), spec, 0.1)
    res = sc.simulate(ctrl.system, ctrl, np.zeros(2), 7.0, 0.1,
                      spec=ctrl.decomposition.original)
    assert robustness(sc.parse(spec), res.trace(), 0.1)[0] >= 0
    assert any("released" in e for s in res.steps for e in s.events)
