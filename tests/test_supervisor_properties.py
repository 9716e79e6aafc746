"""Properties of :meth:`Supervisor.step` itself, on random small decompositions driven by
random measured values (no solver: the values are drawn, the state is the supervisor's)."""

import copy

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import stlcontrol as sc
from stlcontrol.control.methods import DECOMPOSITION
from stlcontrol.control.supervisor import (
    CBFDesign,
    Supervisor,
    SupervisorConfig,
    TaskValues,
    branch_tasks,
    stay_tasks,
)
from stlcontrol.control.terms import build_terms
from stlcontrol.dynamics import double_integrator

DT = 0.5
TOL = SupervisorConfig().time_tol
SYSTEM = double_integrator(2)


def _part(kind: int, a: int, w: int, d: int, n: int) -> str:
    """One conjunct of the random specification (predicates numbered by n)."""
    b = a + w
    p, q = f"(x >= {n})", f"(y >= {n})"
    return [
        f"F[{a}, {b}] {p}",
        f"F[{a}, {b}] G[0, {d}] {p}",
        f"F[{a}, {b}] (G[0, {d}] {p} | G[0, {d}] {q})",
        f"(x <= {n + 5}) U[{a}, {b}] {q}",
        f"F[{a}, {b}] {p} | G[{a}, {b + 2}] (y <= {n + 3})",
        f"G[{a}, {b + 2}] F[0, {d + 1}] {q}",
        f"F[{a}, {b}] ({p} | {q})",
        f"G[{a}, {b}] (x <= {n + 9})",
        f"F[{a}, {b}] G[0, {d}] {p} | F[{a}, {b + 1}] {q}",
    ][kind]


PARTS = st.tuples(st.integers(0, 8), st.integers(0, 3), st.integers(1, 4), st.integers(1, 2))
SPECS = st.lists(PARTS, min_size=1, max_size=3).map(
    lambda ps: " & ".join(f"({_part(*p, n)})" for n, p in enumerate(ps)))


def _supervisor(text: str) -> Supervisor:
    """A supervisor set up the way the controller sets it up (branch and stay tasks)."""
    dec = sc.decompose(text)
    obj = sum((branch_tasks(t) or (t,) for t in dec.eventually), ())
    bar = dec.always + stay_tasks(dec)
    return Supervisor(DECOMPOSITION, dec, build_terms(dec.eventually, SYSTEM, "e"),
                      build_terms(obj, SYSTEM, "o"), build_terms(bar, SYSTEM, "b"), 3, DT,
                      CBFDesign(lead=2.0), dt=DT)


def _runs(draw_values, sup: Supervisor, steps: int):
    """(t, values, state before, decision, state after) of every step."""
    n_ev, n_bar = len(sup.decomposition.eventually), sup.cbf_terms.n_terms
    vals = [TaskValues(np.asarray(draw_values(n_ev), float),
                       np.asarray(draw_values(n_bar), float)) for _ in range(steps + 1)]
    state = sup.init(vals[0], 0.0)
    out = []
    for k in range(steps):
        t = k * DT
        decision, new = sup.step(state, vals[k], t)
        out.append((t, vals[k], state, decision, new))
        state = new
    return out


@st.composite
def _cases(draw):
    text = draw(SPECS)
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)

    def values(n):  # robustness near 0 so that tasks are met, committed and missed
        return np.round(rng.uniform(-0.6, 0.6, n), 2)

    return text, values


@settings(max_examples=40, deadline=None)
@given(_cases())
def test_step_keeps_its_invariants_on_random_decompositions(case):
    text, values = case
    sup = _supervisor(text)
    dec, graph = sup.decomposition, sup.graph
    for t, vals, before, decision, after in _runs(values, sup, 24):
        windows = before.windows
        # a task is met only inside its window; a plain or recurrence task with rho >= 0
        for k, task in enumerate(dec.eventually):
            if before.satisfied_at[k] is None and after.satisfied_at[k] is not None:
                a, b = windows[k]
                assert a - TOL <= t <= b + TOL, (text, task.name, t, windows[k])
                assert after.satisfied_at[k] == t
                if task.dwell <= 0:
                    assert vals.eventually[k] >= 0
                else:  # a dwell is committed only by a task of a chosen branch
                    assert task.choice is None or task.branch_of == {
                        c.index: c.chosen for c in after.choices}[task.choice]
        # at most one task pursued (ties included)
        assert len(decision.record.active) <= 1
        # a branch not chosen: neither pulled towards nor enforced
        chosen = {c.index: c.chosen for c in after.choices}
        obj_rows = sup.obj_terms.task_of_term
        for j, i in enumerate(obj_rows):
            task = sup.obj_terms.tasks[i]
            if task.choice is not None and chosen[task.choice] != task.branch_of:
                assert decision.objective_mask[j] == 0.0, (text, task.name, t)
        for j, i in enumerate(sup.cbf_terms.task_of_term):
            task = sup.cbf_terms.tasks[i]
            off = task.choice is not None and chosen[task.choice] != task.branch_of
            if off:
                assert not decision.barrier_mask[j].any(), (text, task.name, t)
            # a committed dwell's stay rows are on exactly over [t*, t* + dwell]
            stay = graph.bar_stay[i]
            if stay is not None:
                c = after.commitments[stay[0]]
                for s in range(sup.horizon + 1):
                    tk = t + s * sup.step_dt
                    want = (not off and c is not None and c.branch == stay[1]
                            and c.start - TOL <= tk <= c.end + TOL)
                    assert decision.barrier_mask[j, s] == float(want), (text, task.name, t)
                if c is not None:
                    assert c.end - c.start == dec.eventually[stay[0]].dwell
            # exact Until: the left half's rows are off after its right half was met
            k_right = graph.bar_until[i]
            if k_right is not None and after.satisfied_at[k_right] is not None:
                met = after.satisfied_at[k_right]
                for s in range(sup.horizon + 1):
                    if t + s * sup.step_dt > met + TOL:
                        assert decision.barrier_mask[j, s] == 0.0, (text, task.name, t)


@settings(max_examples=25, deadline=None)
@given(_cases())
def test_step_is_a_pure_function_of_state_values_and_time(case):
    text, values = case
    sup = _supervisor(text)
    for t, vals, before, decision, after in _runs(values, sup, 16):
        kept = copy.deepcopy(before)
        again, after2 = sup.step(before, vals, t)
        assert before == kept  # the input state is not changed
        assert after2 == after
        assert again.record == decision.record
        for name in ("objective_mask", "gamma", "barrier_mask"):
            assert np.array_equal(getattr(again, name), getattr(decision, name))
        assert (again.restart, again.pull, again.tangent) == (
            decision.restart, decision.pull, decision.tangent)
