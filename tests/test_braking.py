"""Braking-aware second-order barrier rows (control/problem.py, ``StepProblem._alpha1``).

The property that makes a second-order HOCBF row safe with bounded inputs: an adversary
that pushes a double integrator towards a wall as hard as the row allows never finds the
row infeasible inside the input box and never crosses the wall, at any orientation and in
any units. The linear class-K function of Xiao and Belta (``brake = 0``) fails it: far
from the wall it admits approach speeds that the input cannot stop."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest
from scipy.optimize import linprog

from stlcontrol.runner import build_controller
from stlcontrol.scenario import parse_scenario

A = 0.5  # input bound per axis (a box)
WALL = 4.0  # n . p <= WALL


def _problem(angle: float, c: float, brake: float):
    n = (math.cos(angle), math.sin(angle))
    t = (-n[1], n[0])

    def lin(v):
        return f"({v[0]} * x + {v[1]} * y)"

    spec = (f"F[0, 20] ({lin(n)} >= {6 * c} & {lin(n)} <= {7 * c} & {lin(t)} >= {-c}"
            f" & {lin(t)} <= {c}) & G[0, 20] ({lin(n)} <= {WALL * c})")
    text = f"""
name = "wall"
[system]
kind = "double_integrator"
dim = 2
u_max = {A * c}
[simulation]
x0 = [0.0, 0.0, 0.0, 0.0]
t_final = 20.0
dt = 0.1
[spec]
text = "{spec}"
[controller]
brake = {brake}
"""
    ctrl = build_controller(parse_scenario(tomllib.loads(text), "wall"))
    problem = ctrl.program.problem
    j = [t.name for t in ctrl.cbf_terms.tasks].index("G2")
    members = np.array([j])
    row = problem._hocbf_row_fn(2, members)
    n_c = problem.n_c
    zeros, mask = np.zeros(n_c), np.zeros(n_c)
    mask[j] = 1.0

    def row_affine(x):
        """(row at u = 0, d row / d u) at state x: the row is affine in u."""
        r0 = float(row(x, np.zeros(2), zeros, zeros, zeros, mask))
        grad = np.array([float(row(x, e, zeros, zeros, zeros, mask)) - r0
                         for e in np.eye(2)])
        return r0, grad

    return np.array(n), row_affine, ctrl.scales


def _push(angle: float, c: float, brake: float):
    """Simulate the adversary: each period, the input in the box that drives the robot
    fastest towards the wall subject to the row (an LP); exact ZOH of the double
    integrator. Returns (least clearance / c, row infeasible somewhere)."""
    n, row_affine, scales = _problem(angle, c, brake)
    dt = 0.02 * scales.time
    x = np.zeros(4)
    infeasible = False
    least = math.inf
    for _ in range(int(12 * scales.time / dt) + 1):
        r0, grad = row_affine(x)
        bounds = [(-A * c, A * c)] * 2
        sol = linprog(-n, A_ub=-grad[None, :], b_ub=[r0], bounds=bounds, method="highs")
        if sol.status != 0:  # no input in the box keeps the row: brake as hard as possible
            infeasible = True
            u = -A * c * np.sign(n)
        else:
            u = sol.x
        p, v = x[:2], x[2:]
        x = np.concatenate([p + v * dt + 0.5 * u * dt**2, v + u * dt])
        least = min(least, WALL * c - float(n @ x[:2]))
    return least / c, infeasible


@pytest.mark.parametrize("angle", [0.0, 0.17, 0.65, math.pi / 4, 2.5])
@pytest.mark.parametrize("c", [0.01, 1.0, 100.0])
def test_an_adversary_pushing_to_the_rows_limit_never_crosses_the_wall(angle, c):
    least, infeasible = _push(angle, c, brake=0.8)
    assert not infeasible
    assert least >= 0.0


def test_the_linear_class_k_function_admits_speeds_the_input_cannot_stop():
    # the same adversary against k1 b: the row becomes infeasible and the wall is crossed
    least, infeasible = _push(0.0, 1.0, brake=0.0)
    assert infeasible
    assert least < 0.0


@pytest.mark.parametrize("bad", [-0.1, 1.0, float("nan")])
def test_a_brake_outside_zero_one_is_refused_with_the_value(bad):
    from stlcontrol.control.config import ProgramConfig
    from stlcontrol.errors import ConfigError

    with pytest.raises(ConfigError, match="brake"):
        ProgramConfig(brake=bad)
