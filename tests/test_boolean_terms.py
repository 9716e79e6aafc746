"""Boolean trees as controller terms: the smooth max/min bounds and the composed value."""

import casadi as ca
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import stlcontrol as sc
from stlcontrol.control.decomposition import DecompositionController
from stlcontrol.control.program import ProgramConfig, relative_degrees
from stlcontrol.control.terms import build_terms, smooth_max_under_sx, smooth_min_sx
from stlcontrol.dynamics.models import double_integrator, single_integrator
from stlcontrol.stl.decompose import decompose

VALUES = st.lists(st.floats(-50, 50, allow_nan=False), min_size=1, max_size=6)
ETA = st.sampled_from([0.5, 1.0, 10.0, 50.0])


def _num(fn, v, eta):
    x = ca.SX.sym("v", len(v))
    return float(ca.Function("f", [x], [fn(x, eta)])(np.asarray(v)))


@settings(max_examples=200, deadline=None)
@given(VALUES, ETA)
def test_smooth_max_under_is_within_ln_k_over_eta_below_max(v, eta):
    s = _num(smooth_max_under_sx, v, eta)
    bound = np.log(len(v)) / eta
    assert s <= max(v) + 1e-9
    assert s >= max(v) - bound - 1e-9


@settings(max_examples=200, deadline=None)
@given(VALUES, ETA)
def test_smooth_min_is_within_ln_k_over_eta_below_min(v, eta):
    s = _num(smooth_min_sx, v, eta)
    assert s <= min(v) + 1e-9
    assert s >= min(v) - np.log(len(v)) / eta - 1e-9


BOX = "!(x >= 3 & x <= 5 & y >= 4 & y <= 6)"
TREES = [
    BOX,
    "(x >= 7 & x <= 8 & y >= 8 & y <= 9) | (x >= 9.5 & x <= 10.5 & y >= 1.5 & y <= 2.5)",
    "(x >= 1 -> y <= 2) & !(x <= 0 | y >= 5)",
    "(x + y >= 1 | x - y <= -2) & (norm([x, y] - [1, 1]) >= 0.5 | x >= 3)",
]


@settings(max_examples=150, deadline=None)
@given(st.sampled_from(TREES), st.floats(-2, 12), st.floats(-2, 12), ETA)
def test_composed_tree_under_approximates_the_true_robustness(tree, x, y, eta):
    """b(x) <= rho(x) (so b >= 0 implies the Boolean formula), and rho(x) is what the exact
    composition returns, measured with the semantics module."""
    task = decompose(f"G[0, 1] ({tree})").always[0]
    system = single_integrator(2)
    terms = build_terms((task,), system, "h", eta=eta)
    b = float(np.min(terms.h(np.array([x, y])).full()))
    exact = float(terms.task_robustness(np.array([x, y]))[0])
    trace = {"x": np.array([x]), "y": np.array([y])}
    rho = float(sc.robustness(sc.parse(tree), trace, 1.0)[0])
    assert np.isclose(exact, rho, atol=1e-9)
    assert b <= rho + 1e-9
    # the gap is at most the sum of ln(k)/eta along the tree (here depth <= 3, k <= 4)
    assert b >= rho - 3 * np.log(4) / eta - 1e-9


def test_outside_box_is_one_barrier_term_of_degree_two_for_a_double_integrator():
    dec = decompose(f"G[0, 10] ({BOX}) & G[0, 10] (vx <= 1 & vx >= -1)")
    system = double_integrator(2)
    terms = build_terms(dec.always, system, "h")
    assert terms.n_terms == 3  # one tree + two velocity literals
    assert relative_degrees(system, terms).tolist() == [2, 1, 1]
    assert relative_degrees(single_integrator(2), build_terms(dec.always[:1],
                                                             single_integrator(2), "h")) == [1]


def test_robot_goes_round_a_box_obstacle_closed_loop():
    """A box obstacle (one barrier term: a disjunction of four half-planes) that the robot
    meets on its face and must slide along: goal reached, box avoided, measured on the trace
    with the semantics module. (Head-on into a corner is the deadlock of item 7.)"""
    box = "!(x >= 2.5 & x <= 4.5 & y >= 4 & y <= 6)"
    text = f"F[0, 25] (norm([x, y] - [7.5, 8.5]) <= 0.5) & G[0, 25] ({box})"
    system = double_integrator(2, u_max=0.5)
    ctrl = DecompositionController(system, text, 0.1, ProgramConfig(K_v=2.0))
    res = sc.simulate(system, ctrl, np.array([1.0, 2.0, 0.0, 0.0]), t_final=25.0, dt=0.1)
    assert all(s.success for s in res.steps)
    trace = res.trace()
    assert sc.satisfied(sc.parse(text), trace, 0.1)
    # it did pass the box: some sample lies right of the box's left edge below its bottom
    assert np.any((trace["x"] > 2.5) & (trace["x"] < 4.5) & (trace["y"] < 4))
