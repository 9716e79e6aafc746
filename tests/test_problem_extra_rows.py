"""Extra parameterised rows of the step problem (StepProblem(extra_rows=...)): each slot
reads its own column of the parameter, the rows follow each stage's CBF rows, the shift
keeps the stage blocks, and the SQP path holds them; without them the problem is unchanged."""

import casadi as ca
import numpy as np
import pytest

from stlcontrol.control.decomposition import DecompositionController
from stlcontrol.control.problem import ExtraRows, StepParameters, StepProblem
from stlcontrol.control.program import ProgramConfig
from stlcontrol.control.sqp import SQPBackend
from stlcontrol.dynamics import discrete_step, double_integrator
from stlcontrol.errors import ConfigError, ControllerError

SPEC = "F[0, 5] (norm([x, y] - [3, 0]) <= 0.5) & G[0, 5] (norm([x, y] - [1.5, 0.1]) >= 0.5)"


def _cap_row() -> ca.Function:
    """``q[0] - q[1] u_x >= 0``: caps the first input by the slot's parameters."""
    x, u, q, t = ca.SX.sym("x", 4), ca.SX.sym("u", 2), ca.SX.sym("q", 2), ca.SX.sym("t")
    return ca.Function("cap", [x, u, q, t], [q[0] - q[1] * u[0] + 0 * t])


def _problem(slots: int, spec: str = SPEC, horizon: int = 3) -> StepProblem:
    sys_ = double_integrator(2)
    ctrl = DecompositionController(sys_, spec, 0.1, ProgramConfig(step_dt=0.1, horizon=horizon,
                                                                   solver="sqp",
                                                                   sqp={"codegen": False}))
    base = ctrl.program.problem
    return StepProblem(sys_, base.obj_terms, base.cbf_terms, base.config,
                       discrete_step(sys_, 0.1).F, 1, base.scales,
                       extra_rows=ExtraRows(_cap_row(), slots))


def _params(prob: StepProblem, x0, extra) -> StepParameters:
    K = prob.N + 1
    return StepParameters(np.asarray(x0, float), np.ones(prob.n_e),
                          np.zeros((3, prob.n_c, K)), np.ones((prob.n_c, K)), None, 1.0,
                          np.asarray(extra, float))


def test_each_slot_reads_its_own_column_and_follows_its_stage_cbf_rows():
    prob = _problem(slots=2)
    assert prob.n_stage_rows == prob.n_groups + 2
    assert prob.n_rows == prob.N * prob.n_stage_rows
    extra = np.array([[0.3, 0.7], [1.0, 2.0]])
    p = prob.pack(_params(prob, [0, 0, 0, 0], extra))
    got = np.asarray(ca.Function("read", [prob.p], [prob.symbols["extra"]])(p))
    np.testing.assert_array_equal(got, extra)
    # rows at a plan with u_x = 0.25 at every stage: slot j's row is q0_j - q1_j * 0.25
    U = np.zeros((prob.N, 2))
    U[:, 0] = 0.25
    w = prob.start_from(U).w
    g = np.asarray(ca.Function("g", [prob.w, prob.p], [prob.g])(w, p)).ravel()
    for k in range(prob.N):
        block = g[k * prob.n_stage_rows:(k + 1) * prob.n_stage_rows]
        np.testing.assert_allclose(block[prob.n_groups:], extra[0] - extra[1] * 0.25)


def test_the_shift_moves_whole_stage_blocks_with_the_extra_rows():
    prob = _problem(slots=2)
    n_u = prob.m * prob.N
    v = np.arange(n_u + prob.n_rows, dtype=float)
    out = prob.shift(v, prob.m)
    W = prob.n_stage_rows
    rows = v[n_u:].reshape(prob.N, W)
    np.testing.assert_array_equal(out[n_u:].reshape(prob.N, W),
                                  np.vstack([rows[1:], rows[-1:]]))


def test_the_sqp_path_holds_an_extra_row_at_the_first_stage():
    prob = _problem(slots=1, spec="F[0, 5] (norm([x, y] - [3, 0]) <= 0.5)")
    sqp = SQPBackend(prob, {"codegen": False})
    free = sqp.solve(prob.pack(_params(prob, [0, 0, 0, 0], [[10.0], [1.0]])))
    assert free.success and free.U[0, 0] > 0   # the pull towards x = 3
    cap = 0.5 * free.U[0, 0]
    capped = sqp.solve(prob.pack(_params(prob, [0, 0, 0, 0], [[cap], [1.0]])))
    assert capped.success
    assert capped.U[0, 0] <= cap + 1e-9        # the row holds, without its slack
    assert capped.U[0, 0] > 0.9 * cap and capped.slack < 1e-6


def test_extra_parameters_of_the_wrong_shape_are_named():
    prob = _problem(slots=2)
    with pytest.raises(ControllerError, match=r"'extra' must have shape \(2, 2\)"):
        prob.pack(_params(prob, [0, 0, 0, 0], np.zeros((2, 3))))
    with pytest.raises(ConfigError, match="slots must be a positive integer, got 0"):
        ExtraRows(_cap_row(), 0)


def test_without_extra_rows_the_layout_has_no_extra_parameter():
    ctrl = DecompositionController(double_integrator(2), SPEC, 0.1,
                                   ProgramConfig(step_dt=0.1, horizon=3))
    prob = ctrl.program.problem
    assert "extra" not in prob.layout and prob.n_extra == 0
    assert prob.n_stage_rows == prob.n_groups and prob.n_rows == prob.N * prob.n_groups
