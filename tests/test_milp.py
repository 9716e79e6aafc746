"""Tests of the MILP baseline: polygonisation, big-M encoding, HiGHS solve, controller."""

from __future__ import annotations

import json
import math
import random

import numpy as np
import pytest

pytest.importorskip("highspy")

from stlcontrol.control.milp import (  # noqa: E402
    NO_SOLUTION,
    MILPController,
    MILPEncodingError,
    encode_milp,
    linear_form,
    make_replay,
    polygon_formula,
    solve_milp,
    solve_model,
)
from stlcontrol.dynamics import double_integrator, single_integrator, unicycle  # noqa: E402
from stlcontrol.errors import SolverError  # noqa: E402
from stlcontrol.sim.simulate import simulate  # noqa: E402
from stlcontrol.stl.ast import (  # noqa: E402
    Always,
    And,
    Eventually,
    Implies,
    Not,
    Or,
    Predicate,
    Until,
)
from stlcontrol.stl.expr import Const, Var, Vector, norm, signal  # noqa: E402
from stlcontrol.stl.predicates import inside_ball, outside_ball  # noqa: E402
from stlcontrol.stl.semantics import robustness, satisfied  # noqa: E402

XY = ("x", "y")


# --------------------------------------------------------------------------------------------
# (a) Encoding against brute force: fix the whole trajectory, compare with the semantics.

GRID_DT = 0.5
K = 6  # T = 3 s
NAMES = ("x", "y")


def _random_predicate(rng: random.Random) -> Predicate:
    a1, a2 = rng.uniform(-1, 1), rng.uniform(-1, 1)
    lhs = Const(round(a1, 3)) * Var("x") + Const(round(a2, 3)) * Var("y")
    return Predicate(lhs, rng.choice(["<=", ">="]), Const(round(rng.uniform(-1, 1), 3)))


def _random_formula(rng: random.Random, depth: int, preds: list[Predicate]):
    if depth == 0 or rng.random() < 0.25:
        if preds and rng.random() < 0.3:
            return rng.choice(preds)  # a shared node: exercises the memo
        p = _random_predicate(rng)
        preds.append(p)
        return p
    kind = rng.choice(["and", "or", "not", "implies", "F", "G", "U", "U"])
    sub = lambda: _random_formula(rng, depth - 1, preds)  # noqa: E731
    a = rng.randint(0, 3)
    b = a + rng.randint(0, 3)
    ta, tb = a * GRID_DT, b * GRID_DT
    if kind == "and":
        return And((sub(), sub()))
    if kind == "or":
        return Or((sub(), sub(), sub()))
    if kind == "not":
        return Not(sub())
    if kind == "implies":
        return Implies(sub(), sub())
    if kind == "F":
        return Eventually(sub(), ta, tb)
    if kind == "G":
        return Always(sub(), ta, tb)
    return Until(sub(), sub(), ta, tb)


def _random_trace(rng: random.Random, preds: list[Predicate]) -> dict[str, np.ndarray]:
    """A trace on which no predicate is within 0.05 of zero."""
    while True:
        tr = {n: np.array([rng.uniform(-3, 3) for _ in range(K + 1)]) for n in NAMES}
        if all(np.min(np.abs(p.h.evaluate(tr))) > 0.05 for p in preds):
            return tr


def _feasible_with_fixed_trace(phi, trace) -> bool:
    system = single_integrator(2, u_max=math.inf)
    x = np.column_stack([trace[n] for n in NAMES])
    model = encode_milp(system, phi, x[0], K * GRID_DT, GRID_DT, state_bounds=10.0)
    # Equality bounds on x_1 .. x_K (x_0 is the initial state); the single integrator with
    # unbounded input reaches any trace, so only the formula can make the MILP infeasible.
    for k in range(1, K + 1):
        model.col_lower[model.x_cols[k]] = x[k]
        model.col_upper[model.x_cols[k]] = x[k]
    res = solve_model(model, time_limit=10.0)
    assert res.status in ("Optimal", "Infeasible"), res.status
    return res.has_solution


def test_encoding_matches_semantics_on_fixed_traces():
    rng = random.Random(20240501)
    outcomes = []
    for _ in range(70):
        preds: list[Predicate] = []
        phi = _random_formula(rng, 3, preds)
        trace = _random_trace(rng, preds)
        want = satisfied(phi, trace, GRID_DT)
        got = _feasible_with_fixed_trace(phi, trace)
        assert got == want, f"MILP feasible={got}, semantics={want} for {phi}"
        outcomes.append(want)
    # Both outcomes must be exercised, or the comparison proves little.
    assert 15 <= sum(outcomes) <= 55


def test_until_window_and_truncation_cases():
    x = signal("x")
    p, q = x >= -1.5, x <= -1.0  # both hold at x = -1.2
    cases = [
        # (formula, x trace on the 0.5 s grid, satisfied?)
        (Until(p, q, 1.0, 2.0), [2, 2, -1.2, 0, 0, 0, 0], True),
        (Until(p, q, 1.0, 2.0), [2, -2, -1.2, 0, 0, 0, 0], False),  # left side breaks before
        (Until(p, q, 1.0, 2.0), [2, 2, -2, 0, 0, 0, 0], False),  # left side fails at t'
        (Until(p, q, 0.5, 0.5), [2, 2, -1.2, 0, 0, 0, 0], False),  # right side too late
        (Eventually(q, 2.5, 9.0), [0, 0, 0, 0, 0, 0, -2], True),  # truncated window
        (Eventually(q, 3.5, 9.0), [-2] * 7, False),  # window wholly past the end
        (Always(q, 3.5, 9.0), [0] * 7, True),  # empty G window is true
        (Not(Until(p, q, 0.0, 0.5)), [2, -2, 0, 0, 0, 0, 0], True),
        (Not(Until(p, q, 0.0, 0.5)), [2, -1.2, 0, 0, 0, 0, 0], False),
    ]
    for phi, xs, want in cases:
        trace = {"x": np.asarray(xs, float), "y": np.zeros(7)}
        assert satisfied(phi, trace, GRID_DT) == want, phi
        assert _feasible_with_fixed_trace(phi, trace) == want, phi


def test_shared_subformula_encoded_once():
    system = single_integrator(1)
    p = signal("x") >= 0.5
    phi = Always(p, 0, 5) & Eventually(p, 0, 5)
    model = encode_milp(system, phi, [1.0], 5.0, 1.0)
    # One binary per grid time 1..5 (t = 0 is evaluated on x0), shared by G and F.
    assert model.n_binaries == 5


# --------------------------------------------------------------------------------------------
# Polygons


def test_polygons_are_inner_and_outer_approximations():
    rng = np.random.default_rng(3)
    c, r = (1.0, -2.0), 1.5
    inside, outside = inside_ball(XY, c, r), outside_ball(XY, c, r)
    pin = polygon_formula(inside, 8)
    pout = polygon_formula(outside, 8)
    assert isinstance(pin, And) and len(pin.operands) == 8
    assert isinstance(pout, Or) and len(pout.operands) == 8
    pts = rng.uniform(-3, 3, size=(4000, 2)) + np.asarray(c)
    tr = {"x": pts[:, 0], "y": pts[:, 1]}
    d = np.hypot(pts[:, 0] - c[0], pts[:, 1] - c[1])
    from stlcontrol.stl.semantics import satisfaction

    in_poly = satisfaction(pin, tr)
    out_poly = satisfaction(pout, tr)
    assert np.all(d[in_poly] <= r + 1e-12)  # inscribed: polygon => disc
    assert np.all(d[out_poly] >= r - 1e-12)  # circumscribed: outside polygon => outside disc
    # ... and tight: the apothems are r cos(pi/8) and r.
    assert np.all(in_poly[d <= r * math.cos(math.pi / 8) - 1e-9])
    assert np.all(out_poly[d >= r / math.cos(math.pi / 8) + 1e-9])
    # Negation swaps the approximations.
    assert polygon_formula(Not(inside), 8) == pout


def test_ball_forms_aliases_and_linear_predicates():
    p = Var("p")
    aliases = {"p": XY}
    a = polygon_formula(norm(p - Vector((Const(1.0), Const(2.0)))) <= 1.0, 6, aliases=aliases)
    b = polygon_formula(Predicate(Const(1.0), ">=", norm(Vector((Var("x"), Var("y")))
                                                        - Vector((Const(1.0), Const(2.0))))),
                        6)
    c = polygon_formula(inside_ball(XY, (1.0, 2.0), 1.0), 6)
    assert a == b == c and len(c.operands) == 6
    lin = 2 * (signal("x") - 1) + signal("y") / 4 >= 0.3
    assert polygon_formula(lin) is lin
    coeffs, off = linear_form(lin.h)
    assert coeffs == pytest.approx({"x": 2.0, "y": 0.25}) and off == pytest.approx(-2.3)
    assert linear_form((signal("x") * signal("y") >= 1).h) is None
    with pytest.raises(MILPEncodingError, match="not a known alias"):
        polygon_formula(norm(p - Vector((Const(1.0), Const(2.0)))) <= 1.0)


# --------------------------------------------------------------------------------------------
# (b) Reach-avoid with the double integrator


def _reach_avoid():
    return (Eventually(inside_ball(XY, (4.0, 2.0), 1.0), 5.0, 10.0)
            & Always(outside_ball(XY, (2.0, 1.0), 0.8), 0.0, 12.0))


def test_reach_avoid_plan_satisfies_polygon_and_original_spec():
    system = double_integrator(2)
    phi = _reach_avoid()
    poly = polygon_formula(phi, 8, dt=1.0)
    x0 = np.zeros(4)
    ctrl = MILPController(system, phi, 12.0, 1.0, rho_min=0.1, rho_max=0.4, sample_dt=0.1,
                          between="samples", time_limit=20.0)
    sim = simulate(system, ctrl, x0, 12.0, 0.1, spec=phi)
    res = ctrl.milp_result
    assert res.has_solution and res.status == "Optimal", res.status
    assert res.objective_kind == "robustness, then path" and 0.1 <= res.margin <= 0.4 + 1e-6
    assert res.n_binaries > 0 and res.max_violation < 1e-6
    assert np.all(np.abs(res.inputs) <= 1.0 + 1e-9)
    trace = res.trace(system.state_names)
    # The polygon formula holds at the grid times with the margin the solver reports.
    assert robustness(poly, trace, 1.0)[0] >= res.margin - 1e-5
    assert satisfied(phi, trace, 1.0)
    # The controller holds the grid inputs: the 0.1 s simulation passes through the plan ...
    assert np.allclose(sim.states[::10], res.states, atol=1e-7)
    assert sim.steps[0].success and sim.steps[0].solve_time_s > 0
    assert sim.steps[0].iterations == -1 and sim.steps[1].solve_time_s == 0.0
    # ... and between grid points it keeps the margin too (rows at every 0.1 s sample).
    assert robustness(phi, sim.trace(), 0.1)[0] >= 0.1 - 1e-6


def _corner_case():
    """A single integrator that can jump an obstacle between two grid points."""
    system = single_integrator(2, u_max=2.0)
    phi = (Eventually(inside_ball(XY, (4.0, 0.0), 0.5), 2.0, 2.0)
           & Always(outside_ball(XY, (2.0, 0.0), 0.4), 0.0, 3.0))
    return system, phi


def test_grid_only_plan_cuts_the_obstacle_and_the_sampled_plan_does_not():
    system, phi = _corner_case()
    sims = {}
    for between, sample_dt in (("grid", None), ("samples", 0.1)):
        ctrl = MILPController(system, phi, 3.0, 1.0, objective="input", sample_dt=sample_dt,
                              between=between, time_limit=20.0)
        sim = simulate(system, ctrl, np.zeros(2), 3.0, 0.1, spec=phi)
        res = ctrl.milp_result
        assert res.has_solution, res.status
        # Both satisfy the polygon formula at the grid times ...
        assert satisfied(polygon_formula(phi, 8, dt=1.0), res.trace(system.state_names), 1.0)
        assert np.allclose(sim.states[::10], res.states, atol=1e-7)
        sims[sample_dt] = sim
    # ... but the grid-only plan goes straight through the disc between t = 1 and t = 2
    # (measured on the replay, by distance and by the semantics of the round regions),
    d = np.hypot(sims[None].states[:, 0] - 2.0, sims[None].states[:, 1])
    assert np.sum(d < 0.4) >= 1
    assert not satisfied(phi, sims[None].trace(), 0.1)
    # while the plan with rows at the 0.1 s samples goes around it.
    d = np.hypot(sims[0.1].states[:, 0] - 2.0, sims[0.1].states[:, 1])
    assert np.all(d >= 0.4)
    assert robustness(phi, sims[0.1].trace(), 0.1)[0] >= 0.0


def test_sample_rows_add_no_binaries_and_are_counted():
    system, phi = _corner_case()
    grid = encode_milp(system, phi, np.zeros(2), 3.0, 1.0)
    fine = encode_milp(system, phi, np.zeros(2), 3.0, 1.0, sample_dt=0.1, between="samples")
    # The sample rows reuse the binary of their grid step; the only new binaries are for the
    # first step, whose start x_0 is known (a constant) but whose samples are not (<= 8 edges).
    assert 0 < fine.n_binaries - grid.n_binaries <= 8 and grid.n_between_rows == 0
    assert fine.n_between_rows > 0 and fine.sample_dt == 0.1
    assert fine.n_constraints >= grid.n_constraints + fine.n_between_rows
    with pytest.raises(MILPEncodingError, match="sample_dt=0.3 must divide grid_dt=1"):
        encode_milp(system, phi, np.zeros(2), 3.0, 1.0, sample_dt=0.3, between="samples")
    with pytest.raises(MILPEncodingError, match="objective must be one of"):
        encode_milp(system, phi, np.zeros(2), 3.0, 1.0, objective="fast")


def test_mpc_mode_replans_with_the_past_fixed():
    system = double_integrator(1)
    phi = Eventually(signal("x") >= 1.5, 3.0, 4.0) & Always(signal("x") <= 1.8, 0.0, 6.0)
    ctrl = MILPController(system, phi, 6.0, 1.0, mode="mpc", rho_min=0.01, time_limit=10.0)
    sim = simulate(system, ctrl, np.zeros(2), 6.0, 0.5, spec=phi)
    assert all(s.success for s in sim.steps)
    solves = [s.solve_time_s > 0 for s in sim.steps]
    assert solves == [True, False] * 6  # one solve per grid step (the first at init)
    last = ctrl.milp_result.inputs  # the last re-solve, at t = 5
    assert np.all(np.isnan(last[:5])) and np.isfinite(last[5, 0])  # the past is fixed
    assert robustness(phi, sim.trace(), 0.5)[0] > 0
    # A 2 s receding horizon with the minimum-effort objective is myopic: it waits until t = 2,
    # then must reach x = 1.5 at t = 4 with speed 1, too fast to stop before 1.8; the re-solve
    # at t = 3 (which sees t = 5) is infeasible and says so instead of inventing an input.
    ctrl2 = MILPController(system, phi, 6.0, 1.0, mode="mpc", mpc_horizon=2.0,
                           objective="input", time_limit=10.0)
    state = ctrl2.init(np.zeros(2))
    assert ctrl2.milp_result.times[-1] == pytest.approx(2.0)
    sim2 = simulate(system, ctrl2, np.zeros(2), 6.0, 1.0, spec=phi)
    ok = [s.success for s in sim2.steps]
    assert ok == [True, True, True, False, False, False]
    assert NO_SOLUTION in sim2.steps[3].status
    assert np.all(sim2.inputs[3:] == 0.0) and sim2.inputs[2, 0] == pytest.approx(1.0)
    assert state.result.has_solution


# --------------------------------------------------------------------------------------------
# (c) Errors


def test_nonlinear_predicate_is_rejected_with_its_text():
    system = double_integrator(2)
    phi = Eventually(Predicate(Var("x"), "<=", Const(1.0)) & (abs_x_le_1()), 0.0, 3.0)
    with pytest.raises(ValueError, match=r"abs\(x\) <= 1.*not linear and not a ball"):
        solve_milp(system, phi, np.zeros(4), 3.0)
    with pytest.raises(MILPEncodingError, match="not linear and not a ball"):
        MILPController(system, signal("x") * signal("y") >= 1, 3.0)


def abs_x_le_1() -> Predicate:
    from stlcontrol.stl.expr import Call

    return Predicate(Call("abs", Var("x")), "<=", Const(1.0))


def test_nonlinear_system_and_bad_grid_are_rejected():
    phi = Eventually(signal("x") >= 1.0, 0.0, 2.0)
    with pytest.raises(SolverError, match="not linear"):
        solve_milp(unicycle(), phi, np.zeros(3), 3.0)
    with pytest.raises(SolverError, match="not linear"):
        MILPController(unicycle(), phi, 3.0)
    with pytest.raises(MILPEncodingError, match=r"F\[0, 1.5\] is not a whole multiple"):
        solve_milp(double_integrator(2), Eventually(signal("x") >= 1, 0.0, 1.5),
                   np.zeros(4), 3.0)
    with pytest.raises(MILPEncodingError, match="reads input 'ux'"):
        solve_milp(double_integrator(2), Eventually(signal("ux") >= 1, 0.0, 1.0),
                   np.zeros(4), 3.0)
    with pytest.raises(MILPEncodingError, match="T=2.5 is not a whole multiple"):
        solve_milp(double_integrator(2), phi, np.zeros(4), 2.5)


# --------------------------------------------------------------------------------------------
# (d) Infeasible problems are reported, not raised


def test_infeasible_problem_has_no_solution_and_controller_applies_zero():
    system = double_integrator(2)
    phi = Eventually(inside_ball(XY, (50.0, 0.0), 1.0), 0.0, 5.0)  # |u| <= 1: out of reach
    res = solve_milp(system, phi, np.zeros(4), 5.0, time_limit=10.0)
    assert not res.has_solution
    assert res.inputs is None and res.states is None and math.isnan(res.objective)
    assert res.status == "Infeasible"
    ctrl = MILPController(system, phi, 5.0, time_limit=10.0)
    state = ctrl.init(np.zeros(4))
    out = ctrl.step(state, np.zeros(4), 0.0)
    assert not out.info.success
    assert NO_SOLUTION in out.info.status and "Infeasible" in out.info.status
    assert np.array_equal(out.u, np.zeros(2))
    # A formula that is false whatever the inputs (already violated at t = 0).
    res0 = solve_milp(system, Always(signal("x") >= 1.0, 0.0, 2.0), np.zeros(4), 3.0)
    assert not res0.has_solution and res0.inputs is None


def test_state_box_and_reachability_bound_the_states_and_big_m():
    system = double_integrator(2)
    phi = Always(outside_ball(XY, (4.0, 0.0), 1.0), 0.0, 6.0)
    model = encode_milp(system, phi, np.zeros(4), 6.0, 1.0,
                        state_bounds={"x": (-2.0, 50.0)})
    lo, hi = model.col_lower[model.x_cols], model.col_upper[model.x_cols]
    # After one step from rest with |u| <= 1: |p| <= 0.5, |v| <= 1; later the box caps them.
    assert np.allclose(hi[1], [0.5, 0.5, 1.0, 1.0]) and np.allclose(lo[1], -hi[1])
    assert lo[6, 0] == -2.0 and hi[6, 2] == 6.0 and hi[6, 1] == 18.0
    # The obstacle is out of reach at t = 1, 2 (|x| <= 2): no binaries. At t = 3 (|x| <= 4.5)
    # the edge facing away (x >= 5) cannot hold, so 7 binaries; then 8 at each of t = 4 .. 6.
    assert model.n_binaries == 7 + 3 * 8
    # M is the exact worst case over each time's box, e.g. for the edge (y - x) / sqrt(2) >=
    # 1 - 4 / sqrt(2) at t = 6 (x <= 18, y >= -18): M = 36 / sqrt(2) - 4 / sqrt(2) + 1 (+ 1e-6),
    # far below the ~145 that the |p| <= 100 box alone would give.
    assert model.big_m.max() == pytest.approx(32 / math.sqrt(2) + 1 + 1e-6, rel=1e-6)


# --------------------------------------------------------------------------------------------
# (e) Between grid points on the Bernstein hull, incumbents, interrupts, package layout


def test_bezier_control_points_bound_the_continuous_step():
    from stlcontrol.control.milp.encode import bezier_matrices, nilpotency_index
    from stlcontrol.dynamics import exact_zoh

    system = double_integrator(2)
    A, B = system.linear
    assert nilpotency_index(A) == 2 and nilpotency_index(np.eye(2)) is None
    P, G = bezier_matrices(A, B, 2.0)
    rng = np.random.default_rng(7)
    x, u = rng.normal(size=4), rng.uniform(-1, 1, size=2)
    # The last control point is the next grid state; the middle one p + v h / 2.
    Ad, Bd = exact_zoh(A, B, 2.0)
    assert np.allclose(P[-1] @ x + G[-1] @ u, Ad @ x + Bd @ u)
    assert np.allclose((P[0] @ x + G[0] @ u)[:2], x[:2] + x[2:] * 1.0)
    # Every intermediate state of the step is a convex combination of b_0, b_1, b_2.
    pts = np.stack([x, P[0] @ x + G[0] @ u, P[1] @ x + G[1] @ u])
    for s in np.linspace(0.0, 2.0, 21):
        As, Bs = exact_zoh(A, B, s) if s > 0 else (np.eye(4), np.zeros((4, 2)))
        tau = s / 2.0
        w = np.array([(1 - tau) ** 2, 2 * tau * (1 - tau), tau**2])
        assert np.allclose(As @ x + Bs @ u, w @ pts)
    with pytest.raises(MILPEncodingError, match="nilpotent"):
        bezier_matrices(-np.eye(2), np.eye(2), 1.0)


def test_hull_plan_is_safe_at_every_instant():
    system = double_integrator(2)
    # A 2 s grid: long enough for a grid-only plan to swing through the disc.
    phi = (Eventually(inside_ball(XY, (6.0, 0.0), 1.0), 8.0, 10.0)
           & Always(outside_ball(XY, (3.0, 0.0), 1.0), 0.0, 12.0))
    results = {}
    for between in ("grid", "hull"):
        res = solve_milp(system, phi, np.zeros(4), 12.0, 2.0, between=between,
                         objective="input", sample_dt=0.05, time_limit=20.0)
        assert res.has_solution and res.between == between, res.status
        results[between] = res
    assert results["hull"].max_violation < 1e-6
    # Replayed at 0.01 s (finer than anything the MILP saw) through the exact dynamics.
    fine = make_replay(system, phi, 2.0, 0.01)
    ok_grid, rho_grid = fine(results["grid"].states, results["grid"].inputs)
    ok_hull, rho_hull = fine(results["hull"].states, results["hull"].inputs)
    assert not ok_grid and rho_grid < 0  # the grid-only plan enters the disc between points
    assert ok_hull and rho_hull >= 0


def test_incumbents_are_recorded_with_times_and_replays():
    system = double_integrator(2)
    phi = _reach_avoid()
    res = solve_milp(system, phi, np.zeros(4), 12.0, 1.0, objective="robustness",
                     between="hull", sample_dt=0.1, time_limit=20.0, secondary="none")
    assert res.has_solution and res.incumbents
    times = [i.time_s for i in res.incumbents]
    assert times == sorted(times) and 0 <= times[0] <= res.solve_time_s
    objs = [i.objective for i in res.incumbents]
    assert all(b <= a + 1e-9 for a, b in zip(objs, objs[1:], strict=False))  # improving
    assert objs[-1] == pytest.approx(res.objective, abs=1e-6)
    assert res.objective == pytest.approx(-res.margin, abs=1e-6)
    # Every incumbent was replayed at 0.1 s; the hull makes each one satisfy the round spec.
    assert all(i.satisfied for i in res.incumbents)
    ctrl_replay = make_replay(system, phi, 1.0, 0.1)
    ok, rho = ctrl_replay(res.states, res.inputs)
    assert ok and rho == pytest.approx(res.incumbents[-1].robustness, abs=1e-9)
    info = res.solver_info()
    # Counted from the start of the encoding: set-up plus the first incumbent's solve time.
    total = info["setup_time_s"] + info["solve_time_s"]
    assert info["setup_time_s"] < info["time_to_first_plan_s"] <= total
    assert info["time_to_first_plan_s"] == pytest.approx(res.setup_time_s + times[0])
    assert [d["time_s"] for d in info["incumbents"]] == times
    assert info["replay_dt"] == 0.1 and info["between"] == "hull"
    json.dumps(info)  # plain values only


def _hard_model():
    """A model HiGHS needs tens of seconds to close (its margin bound 5 is unreachable)."""
    from stlcontrol.stl.parser import parse

    system = double_integrator(2)
    phi = parse("let p = [x, y];\n"
                "F[20, 30] (norm(p - [10, 5]) <= 1.5) & F[40, 50] (norm(p - [10, 15]) <= 1.5)"
                " & G[0, 60] (norm(p - [5, 3]) >= 2.5) & G[0, 60] (norm(p - [5, 15]) >= 2.5)",
                aliases=system.aliases)
    return encode_milp(system, phi, np.zeros(4), 60.0, 2.0, objective="robustness",
                       rho_max=5.0)


def test_interrupt_request_stops_a_solve_within_about_a_second():
    import threading
    import time

    from stlcontrol import interrupt

    model = _hard_model()
    interrupt.clear()
    timer = threading.Timer(0.5, interrupt.request)
    t0 = time.perf_counter()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            solve_model(model, time_limit=60.0, mip_gap=0.0)
        elapsed = time.perf_counter() - t0
    finally:
        timer.cancel()
        interrupt.clear()
    # Uninterrupted the solve runs for ~30 s (measured); stopped, it returns at once.
    assert elapsed < 3.0
    # With the flag clear the same call returns normally (the time limit ends it).
    res = solve_model(model, time_limit=0.5, mip_gap=0.0)
    assert res.status == "Time limit reached"


def test_package_layout_and_error_class():
    import importlib

    import stlcontrol.control.milp as pkg
    from stlcontrol import errors

    for mod in ("rewrite", "affine", "encode", "reach", "highs", "controller"):
        importlib.import_module(f"stlcontrol.control.milp.{mod}")
    assert pkg.MILPController.__module__ == "stlcontrol.control.milp.controller"
    assert pkg.MILPEncodingError is errors.MILPEncodingError
    assert issubclass(errors.MILPEncodingError, errors.STLError)
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module("stlcontrol.control.milp_encoding")


def test_then_input_improves_effort_from_the_first_satisfying_plan():
    system = double_integrator(2)
    phi = _reach_avoid()
    res = solve_milp(system, phi, np.zeros(4), 12.0, 1.0, objective="robustness",
                     between="hull", sample_dt=0.1, time_limit=5.0, then="input")
    assert res.has_solution and res.objective_kind == "robustness, then input"
    # Phase 2 runs to optimality or the time limit, not stopped by phase 1's stop request.
    assert res.status in ("Optimal", "Time limit reached"), res.status
    phases = [i.phase for i in res.incumbents]
    assert phases[0] == 1 and phases.count(1) == 1  # phase 1 stops at its first plan
    assert 2 in phases and res.phase2_start_s <= res.solve_time_s
    # The final objective is the L1 effort of the returned inputs, and no larger than that of
    # the phase-1 plan (phase 2's first incumbent is that plan, scored by effort); every
    # predicate still holds with margin rho_min = 0.
    effort = float(np.sum(np.abs(res.inputs)))
    assert res.objective == pytest.approx(effort, abs=1e-5)
    start = next(i for i in res.incumbents if i.phase == 2)
    assert effort <= start.objective + 1e-6
    assert res.margin >= -1e-9
    ok, rho = make_replay(system, phi, 1.0, 0.1)(res.states, res.inputs)
    assert ok and rho >= 0


def test_sigint_during_a_solve_raises_keyboard_interrupt():
    import os
    import signal
    import threading
    import time

    from stlcontrol import interrupt

    model = _hard_model()
    interrupt.clear()
    timer = threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT))
    t0 = time.perf_counter()
    timer.start()
    try:
        # Without the deferred handler the KeyboardInterrupt was lost inside HiGHS's callback
        # machinery and the solve returned "Solve error" (measured).
        with pytest.raises(KeyboardInterrupt):
            solve_model(model, time_limit=60.0, mip_gap=0.0)
        elapsed = time.perf_counter() - t0
    finally:
        timer.cancel()
        interrupt.clear()
    assert elapsed < 3.0
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored
