"""The step problem: named parameters packed where the symbols read them; J from residuals;
relative degree from the model's equations."""

import casadi as ca
import numpy as np
import pytest

import stlcontrol as sc
from stlcontrol.control.decomposition import DecompositionController
from stlcontrol.control.degree import relative_degrees
from stlcontrol.control.problem import StepParameters
from stlcontrol.control.program import ProgramConfig
from stlcontrol.control.terms import build_terms
from stlcontrol.dynamics import double_integrator, unicycle

SPEC = ("F[0, 5] (norm([x, y] - [3, 0]) <= 0.5) & G[0, 5] (norm([x, y] - [1.5, 0.1]) >= 0.5)"
        " & G[0, 5] (x <= 4)")


def test_every_named_parameter_lands_where_its_symbol_reads_it():
    ctrl = DecompositionController(double_integrator(2), SPEC, 0.1,
                                   ProgramConfig(step_dt=0.1, horizon=4))
    prob = ctrl.program.problem
    rng = np.random.default_rng(0)
    K = prob.N + 1
    gamma = rng.normal(size=(3, prob.n_c, K))
    params = StepParameters(rng.normal(size=prob.n), rng.uniform(size=prob.n_e), gamma,
                            rng.uniform(size=(prob.n_c, K)), (np.array([0.6, 0.8]), 0.3), 2.5)
    p = prob.pack(params)
    names = list(prob.symbols)
    read = ca.Function("read", [prob.p], [prob.symbols[k] for k in names])(p)
    got = dict(zip(names, (np.asarray(v) for v in read), strict=True))
    np.testing.assert_array_equal(got["x0"].ravel(), params.x0)
    np.testing.assert_array_equal(got["objective_mask"].ravel(), params.objective_mask)
    for i in range(3):
        np.testing.assert_array_equal(got[f"gamma{i}"], gamma[i])
    np.testing.assert_array_equal(got["barrier_mask"], params.barrier_mask)
    np.testing.assert_array_equal(got["tangent_direction"].ravel(), [0.6, 0.8])
    assert got["tangent_weight"].item() == 0.3 and got["pull"].item() == 2.5


def test_a_parameter_of_the_wrong_shape_is_named():
    ctrl = DecompositionController(double_integrator(2), SPEC, 0.1, ProgramConfig(step_dt=0.1))
    prob = ctrl.program.problem
    K = prob.N + 1
    bad = StepParameters(np.zeros(3), np.ones(prob.n_e), np.zeros((3, prob.n_c, K)),
                         np.zeros((prob.n_c, K)))
    with pytest.raises(ValueError, match=r"step parameter 'x0' must have shape \(4,\), got \(3,\)"):
        prob.pack(bad)


def test_the_objective_is_its_residuals_squared_plus_the_linear_terms():
    ctrl = DecompositionController(double_integrator(2), SPEC, 0.1,
                                   ProgramConfig(step_dt=0.1, horizon=3))
    prob = ctrl.program.problem
    f = ca.Function("j", [prob.w, prob.p], [prob.J, prob.residuals, prob.J_extra])
    rng = np.random.default_rng(1)
    for _ in range(5):
        w, p = rng.normal(size=prob.w.numel()), rng.uniform(size=prob.n_p)
        J, r, extra = (np.asarray(v).ravel() for v in f(w, p))
        expected = 0.5 * r @ r + prob.linear_cost @ w + extra[0]
        assert J[0] == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_the_evaluation_reports_the_plan_it_is_given():
    """The objective a backend reports is J at the returned plan: evaluate(w) = J(w)."""
    ctrl = DecompositionController(double_integrator(2), SPEC, 0.1, ProgramConfig(step_dt=0.1))
    x0 = np.zeros(4)
    state = ctrl.init(x0)
    decision, _ = ctrl.supervisor.step(state.supervisor, ctrl.supervisor.measure(x0), 0.0)
    params = StepParameters(x0, decision.objective_mask, decision.gamma,
                            decision.barrier_mask, decision.tangent, decision.pull)
    res = ctrl.program.solve(params)
    prob = ctrl.program.problem
    J = float(ca.Function("j", [prob.w, prob.p], [prob.J])(res.w, prob.pack(params)))
    assert res.objective == pytest.approx(J, rel=1e-12)


def test_relative_degree_is_a_property_of_the_equations_not_of_sampled_states():
    """A unicycle's position predicate has L_g h = (h_x cos th + h_y sin th, 0), which
    vanishes at the headings perpendicular to grad h; the degree is 1 at every state."""
    system = unicycle()
    tasks = sc.decompose("G[0, 10] (x <= 5)").always  # grad h = (-1, 0): L_g h = -cos th
    terms = build_terms(tasks, system, "h")
    assert relative_degrees(system, terms).tolist() == [1]
    # at the headings where L_g h vanishes, it does vanish (the rule is not a sample)
    x = ca.SX.sym("x", system.n)
    lg = ca.Function("lg", [x], [ca.mtimes(ca.jacobian(terms.h(x), x), system.g_casadi(x))])
    for th in (np.pi / 2, -np.pi / 2):
        assert np.allclose(np.asarray(lg(np.array([1.0, 2.0, th]))), 0.0, atol=1e-12)
    disc = sc.decompose("G[0, 10] (norm([x, y] - [3, 1]) >= 1)").always
    assert relative_degrees(system, build_terms(disc, system, "h")).tolist() == [1]
    assert relative_degrees(double_integrator(2),
                            build_terms(disc, double_integrator(2), "h")).tolist() == [2]
