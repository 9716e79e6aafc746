"""Unit tests of the controller pieces: gamma ramps, the supervisor, smooth min, HOCBF rows."""

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import stlcontrol as sc
from stlcontrol.control.gamma import Ramp, design_ramp
from stlcontrol.control.program import (
    ProgramConfig,
    StepProgram,
    relative_degree,
    relative_degrees,
)
from stlcontrol.control.terms import build_terms, smooth_min_sx
from stlcontrol.dynamics import discrete_step, double_integrator, single_integrator, unicycle
from stlcontrol.stl.expr import SOLVER_NORM_EPS


def test_ramp_is_c2_and_hits_its_ends():
    r = Ramp(-3.0, 0.5, 2.0, 12.0)
    assert r(0.0) == -3.0 and r(2.0) == -3.0
    assert r(12.0) == 0.5 and r(50.0) == 0.5
    # derivatives match finite differences of the value and of the first derivative
    for t in np.linspace(2.01, 11.99, 37):
        g, dg, ddg = r.derivatives(t)
        e = 1e-5
        assert dg == pytest.approx((r(t + e) - r(t - e)) / (2 * e), abs=1e-6)
        d1p, d1m = r.derivatives(t + e)[1], r.derivatives(t - e)[1]
        assert ddg == pytest.approx((d1p - d1m) / (2 * e), abs=1e-5)
    # C^2 at the joints: first and second derivatives vanish at both ends
    for t in (2.0 + 1e-9, 12.0 - 1e-9):
        _, dg, ddg = r.derivatives(t)
        assert abs(dg) < 1e-6 and abs(ddg) < 1e-4


def test_design_ramp_cases():
    # predicate holds at the start of an interval starting now: constant margin
    assert design_ramp(3.0, 0.0, 0.0, 0.1, 0.5, 5.0) == Ramp(0.1, 0.1, 0.0, 0.0)
    # violated now, interval starts later: starts below h0 and reaches the margin at a
    r = design_ramp(-4.0, 0.0, 20.0, 0.1, 0.5, 5.0)
    assert r(0.0) == pytest.approx(-4.5) and r(20.0) == pytest.approx(0.1)
    assert -4.0 - r(0.0) >= 0.5  # b(x0, 0) = h0 - gamma(0) >= relax
    # violated now and the interval already started: shortest ramp
    r = design_ramp(-1.0, 3.0, 0.0, 0.0, 0.5, 5.0)
    assert r.t1 == 8.0 and r(8.0) == 0.0
    # holds now but with less than the margin: gamma never drops below 0 (h stays >= 0)
    r = design_ramp(0.02, 0.0, 0.0, 0.05, 0.5, 5.0)
    assert r(0.0) == 0.0 and r(5.0) == pytest.approx(0.05)
    assert min(r(t) for t in np.linspace(0, 6, 61)) >= 0.0


def _supervisor(method, text, horizon=3, step_dt=0.5):
    from stlcontrol.control.supervisor import CBFDesign, Supervisor

    system = double_integrator(2)
    dec = sc.decompose(sc.parse(text))
    obj = tuple(t for t in dec.tasks if t.kind in method.objective_kinds)
    bar = tuple(t for t in dec.tasks if t.kind in method.barrier_kinds)
    return Supervisor(method, dec, build_terms(dec.eventually, system, "e"),
                      build_terms(obj, system, "o"), build_terms(bar, system, "b"),
                      horizon, step_dt, CBFDesign(lead=10.0)), dec


def test_supervisor_decisions_are_a_pure_function_of_state_and_values():
    from stlcontrol.control.methods import CBF_ONLY, DECOMPOSITION
    from stlcontrol.control.supervisor import TaskValues

    text = "F[0, 10] (x >= 1) & F[20, 30] (y >= 1) & G[25, 40] (x <= 5)"
    sup, dec = _supervisor(DECOMPOSITION, text)
    f1, f2 = (t.name for t in dec.eventually)
    vals = TaskValues(np.array([-1.0, -1.0]), np.array([4.0]))
    s0 = sup.init(vals, 0.0)
    assert s0.ramps == (None,)  # G[25, 40] waits until 25 - lead = 15
    d, s1 = sup.step(s0, vals, 0.0)
    assert d.record.active == (f1,) and d.record.met == ()
    assert d.objective_mask.tolist() == [1.0, 0.0] and not d.barrier_mask.any()
    again, s1b = sup.step(s0, vals, 0.0)  # same inputs, same decision, input state untouched
    assert s1b == s1 and np.array_equal(again.gamma, d.gamma) and s0.ramps == (None,)
    # F1 met at t = 2 (inside [0, 10]): it leaves, F2 is pursued from the same step on
    d, s2 = sup.step(s1, TaskValues(np.array([0.1, -1.0]), np.array([4.0])), 2.0)
    assert d.record.met == (f1,) and d.record.active == (f2,)
    assert s2.satisfied_at == (2.0, None)
    # the Always term is switched on at 15 = a - lead with a ramp reaching the margin at 25
    d, s3 = sup.step(s2, TaskValues(np.array([0.1, -1.0]), np.array([4.0])), 15.0)
    assert d.record.switched_on == (dec.always[0].name,)
    assert d.record.barrier_on == (dec.always[0].name,)
    ramp = s3.ramps[0]
    assert (ramp.t0, ramp.t1, ramp.r) == (15.0, 25.0, 0.15)  # the default margin
    assert d.barrier_mask[0].tolist() == [1.0] * 4
    assert np.allclose(d.gamma[:, 0, 0], ramp.derivatives(15.0))
    # CBF-only: an Eventually term gets its ramp when the task becomes active
    sup, dec = _supervisor(CBF_ONLY, text)
    vals = TaskValues(np.array([-1.0, -1.0]), np.array([-1.0, -1.0, 4.0]))
    d, s = sup.step(sup.init(vals, 0.0), vals, 0.0)
    assert d.record.switched_on == (f1,) and d.objective_mask.size == 0
    assert s.ramps[0] is not None and s.ramps[1] is None  # F2 not active yet
    assert s.ramps[0].t1 == 6.0  # max(a + 0 (b - a), t_on + min_ramp = 6 tau): default rule
    assert d.barrier_mask[:, 0].tolist() == [1.0, 0.0, 0.0]


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-1e3, 1e3), min_size=1, max_size=6), st.floats(0.5, 50))
def test_smooth_min_sx_matches_numpy_and_bound(values, eta):
    v = np.array(values)
    got = float(ca.Function("f", [], [smooth_min_sx(ca.SX(ca.DM(v)), eta)])()["o0"])
    assert got == pytest.approx(float(sc.smooth_min(v, eta)), rel=1e-9, abs=1e-9)
    assert v.min() - np.log(v.size) / eta - 1e-9 <= got <= v.min() + 1e-9


def _ball_task(center, r, op=">="):
    text = f"G[0, 10] (norm([x, y] - [{center[0]}, {center[1]}]) {op} {r})"
    return sc.decompose(text).always


def test_relative_degree_detection():
    tasks = _ball_task((5, 3), 2.5)
    assert relative_degree(double_integrator(2), build_terms(tasks, double_integrator(2), "h")) == 2
    assert relative_degree(single_integrator(2), build_terms(tasks, single_integrator(2), "h")) == 1
    assert relative_degree(unicycle(), build_terms(tasks, unicycle(), "h")) == 1


def test_mixed_relative_degrees_get_a_row_each():
    """A velocity predicate (degree 1) next to a position predicate (degree 2): each group
    keeps u in its own row; one global order would drop u from the position row."""
    system = double_integrator(2)
    tasks = sc.decompose("G[0, 10] (norm([x, y] - [5, 3]) >= 2.5) & G[0, 10] (vx <= 50)").always
    terms = build_terms(tasks, system, "h")
    assert relative_degrees(system, terms).tolist() == [2, 1]
    prog = StepProgram(system, build_terms((), system, "e"), terms,
                       ProgramConfig(horizon=2, step_dt=0.1), discrete_step(system, 0.1).F)
    assert prog.problem.group_orders == [1, 2] and prog.n_rows == 4
    x = ca.SX.sym("x", 4)
    u = ca.SX.sym("u", 2)
    prob = prog.problem
    for order, members in zip(prob.group_orders, prob.groups, strict=True):
        row = prob._hocbf_row_fn(order, members)(x, u, 0, 0, 0, 1)
        assert ca.depends_on(row, u), f"row of order {order} must contain u"


def test_relative_degree_above_two_is_an_error():
    from stlcontrol.dynamics import custom_system

    triple = custom_system(
        "triple", ["x", "v", "a"], ["j"],
        lambda s: [s[1], s[2], 0], lambda s: [[0], [0], [1]], -1.0, 1.0)
    terms = build_terms(sc.decompose("G[0, 10] (x <= 5)").always, triple, "h")
    with pytest.raises(ValueError, match="relative degree above 2"):
        relative_degrees(triple, terms)


def test_hocbf_row_matches_closed_form_for_double_integrator():
    """Row = grad_h'u + v'Hv - g'' + (k1+k2)(grad_h'v - g') + k1 k2 (h - g) (Xiao and Belta;
    the linear first class-K function, brake = 0)."""
    system = double_integrator(2)
    c = np.array([5.0, 3.0])
    terms = build_terms(_ball_task(c, 2.5), system, "h")
    k1, k2 = 0.7, 1.3
    cfg = ProgramConfig(horizon=1, step_dt=0.1, k1=k1, k2=k2, eta2=10.0, brake=0.0)
    empty = build_terms((), system, "e")
    prog = StepProgram(system, empty, terms, cfg, discrete_step(system, 0.1).F)
    assert prog.problem.group_orders == [2]
    row = prog.problem._hocbf_row_fn(2, np.array([0]))
    rng = np.random.default_rng(1)
    for _ in range(20):
        p, v, u = rng.normal(size=2) * 4, rng.normal(size=2), rng.normal(size=2)
        g0, g1, g2 = rng.normal(size=3)
        # The solver's norm is smoothed (stl/expr.py SOLVER_NORM_EPS): for an obstacle
        # h = sqrt(|d|^2 + eps^2) - eps - r, an under-approximation of |d| - r.
        d = p - c
        nd = np.sqrt(d @ d + SOLVER_NORM_EPS**2)
        h = nd - SOLVER_NORM_EPS - 2.5
        grad = d / nd
        hess = (np.eye(2) - np.outer(grad, grad)) / nd
        expect = grad @ u + v @ hess @ v - g2 + (k1 + k2) * (grad @ v - g1) + k1 * k2 * (h - g0)
        got = float(row(np.r_[p, v], u, g0, g1, g2, 1.0))
        assert got == pytest.approx(expect, rel=1e-6, abs=1e-6)


@pytest.mark.parametrize("brake", [0.3, 0.8])
def test_braking_aware_row_matches_its_closed_form_on_a_wall(brake):
    """A wall h = n'p + k (|n| = 1, inputs in [-1, 1]^2): b = h - g, the capacity of
    d2b/dt2 is sum_i |n_i| (the box's support function), a = brake x capacity,
    alpha(b) = k1 b / sqrt(1 + k1^2 |b| / (2 a)), psi1 = n'v - g' + alpha(b) and the row
    is n'u - g'' + alpha'(b) (n'v - g') + k2 psi1."""
    system = double_integrator(2)
    n = np.array([0.6, -0.8])
    tasks = sc.decompose("G[0, 10] (0.6 * x - 0.8 * y + 2 >= 0)").always
    terms = build_terms(tasks, system, "h")
    k1, k2 = 0.7, 1.3
    cfg = ProgramConfig(horizon=1, step_dt=0.1, k1=k1, k2=k2, eta2=10.0, brake=brake)
    prog = StepProgram(system, build_terms((), system, "e"), terms, cfg,
                       discrete_step(system, 0.1).F)
    row = prog.problem._hocbf_row_fn(2, np.array([0]))
    a = brake * np.abs(n).sum()
    rng = np.random.default_rng(2)
    for _ in range(20):
        p, v, u = rng.normal(size=2) * 4, rng.normal(size=2), rng.uniform(-1, 1, size=2)
        g0, g1, g2 = rng.normal(size=3)
        b = n @ p + 2 - g0
        bdot = n @ v - g1
        q = 1 + k1**2 * abs(b) / (2 * a)
        alpha = k1 * b / np.sqrt(q)
        # d/db of k1 b q^(-1/2): k1 q^(-1/2) - k1 b q^(-3/2) k1^2 sign(b) / (4 a)
        dalpha = k1 / np.sqrt(q) - k1 * b * k1**2 * np.sign(b) / (4 * a) * q**-1.5
        expect = n @ u - g2 + dalpha * bdot + k2 * (bdot + alpha)
        got = float(row(np.r_[p, v], u, g0, g1, g2, 1.0))
        # |b| is smoothed over 1e-3 (problem.py), so the match is to about 1e-3 near b = 0
        assert got == pytest.approx(expect, rel=1e-3, abs=1e-3), (b, got, expect)


def test_program_config_rejects_bad_values():
    with pytest.raises(ValueError, match="horizon"):
        ProgramConfig(horizon=0)
    with pytest.raises(ValueError, match="cbf"):
        ProgramConfig(cbf="qp")
    with pytest.raises(ValueError, match="K_F"):
        ProgramConfig(K_F=-1.0)
    with pytest.raises(ValueError, match="dcbf_rate"):
        ProgramConfig(dcbf_rate=1.5)
    with pytest.raises(ValueError, match="Q must be positive"):
        ProgramConfig(Q=(-1.0,))
    with pytest.raises(ValueError, match="target"):
        ProgramConfig(target=float("nan"))
    with pytest.raises(ValueError, match="horizon"):
        ProgramConfig(horizon=True)
    with pytest.raises(ValueError, match="eta2"):
        ProgramConfig(eta2=1e-4)


def test_task_on_unknown_signal_is_rejected():
    tasks = sc.decompose("G[0, 1] (z >= 0)").always
    with pytest.raises(ValueError, match="'z'.*signals are"):
        build_terms(tasks, double_integrator(2), "h")
