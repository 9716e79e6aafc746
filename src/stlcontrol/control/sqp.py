"""The real-time fast path: sequential quadratic programming on the per-step program.

:class:`SQPSolver` solves the NLP that :class:`~stlcontrol.control.program.StepProgram`
builds (the same decision vector ``w = [U; S]``, parameters ``p``, objective ``J``, CBF rows
``g >= 0`` and bounds) in the real-time-iteration style of Diehl et al.: at each control step
the program is linearised once around the shifted previous plan ``w_bar`` (the warm start)
and one quadratic program in the step ``d = w - w_bar`` is solved::

    minimise    1/2 d' H d + (grad J(w_bar))' d
    subject to  lbw - w_bar <= d <= ubw - w_bar            (input bounds, slacks >= 0)
                g(w_bar) + dg/dw(w_bar) d >= 0             (HOCBF/DCBF rows, linearised)

The slacks keep their exact L1 penalty: they are variables with the bound ``S >= 0`` and the
linear cost ``slack_penalty * sum(S)``, so the QP is always feasible (each row has its own
slack) and a row that cannot hold shows up as a positive slack, as with IPOPT.

Hessian: Gauss-Newton. The objective is least squares plus the linear slack cost,
``J = 1/2 |r(w)|^2 + c'w`` (``StepProgram.residuals``), so ``H = Jr' Jr`` is positive
semidefinite by construction, costs no eigenvalue decomposition, and needs no multipliers;
it leaves out the curvature of the residuals and of the CBF rows, which is what makes it the
usual choice of real-time iterations (acados' default). The slack block of ``Jr' Jr`` is zero;
``hessian_regularization`` on the diagonal makes H positive definite, as DAQP needs.

One call of a single CasADi function (compiled C when a compiler works, see
:mod:`~stlcontrol.control.codegen`) returns all the QP data into preallocated buffers. The
QP is solved by DAQP (a dual active-set solver for small dense QPs), warm started with the
shifted multipliers of the previous step's QP (its active set).

A step stops after ``max_iter`` QPs (``max_iter_cold`` when there is no previous plan) or as
soon as ``|d|_inf <= tol``. A QP that DAQP does not solve (infeasible, iteration limit,
cycling, ...) makes the step a failure: ``success`` False and the status names DAQP's exit
flag; the input applied is then what DAQP returned, as with IPOPT's last iterate.

Options (``ProgramConfig.sqp``, the scenario's ``[controller] sqp`` table):

``max_iter`` (1), ``max_iter_cold`` (20), ``tol`` (1e-6), ``qp_iter_limit`` (1000),
``hessian_regularization`` (1e-6), ``codegen`` (True: compile the data function with the
system compiler and cache it; False: the interpreted CasADi function).
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

from ..errors import ControllerError

DEFAULT_SQP = {
    "max_iter": 1,
    "max_iter_cold": 20,
    "tol": 1e-6,
    "qp_iter_limit": 1000,
    "hessian_regularization": 1e-6,
    "codegen": True,
}

#: DAQP's exit flags (https://darnstrom.github.io/daqp/parameters).
DAQP_EXITFLAGS = {
    1: "optimal",
    2: "soft optimal",
    -1: "infeasible",
    -2: "cycling",
    -3: "unbounded",
    -4: "iteration limit",
    -5: "nonconvex",
    -6: "overdetermined initial active set",
}

# DAQP's bound for "no bound" (its DAQP_INF)
_INF = 1e30


def sqp_options(options: dict | None) -> dict:
    """The SQP options with defaults filled in, each checked (ControllerError names it)."""
    options = dict(options or {})
    unknown = sorted(set(options) - set(DEFAULT_SQP))
    if unknown:
        raise ControllerError(f"unknown sqp option(s) {unknown}; known: {sorted(DEFAULT_SQP)}")
    out = {**DEFAULT_SQP, **options}
    for key in ("max_iter", "max_iter_cold", "qp_iter_limit"):
        v = out[key]
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1:
            raise ControllerError(f"sqp option {key} must be a positive integer, got {v!r}")
    for key in ("tol", "hessian_regularization"):
        v = out[key]
        if isinstance(v, bool) or not isinstance(v, int | float) or not (
                np.isfinite(v) and v > 0):
            raise ControllerError(f"sqp option {key} must be a positive number, got {v!r}")
    if not isinstance(out["codegen"], bool):
        raise ControllerError(f"sqp option codegen must be true or false, got "
                              f"{out['codegen']!r}")
    return out


def qp_data_function(program) -> ca.Function:
    """One CasADi function ``(w_bar, p) -> data``: everything a QP of the step needs.

    ``data`` is one dense vector: H (n x n), grad J (n), the row Jacobian A (n_rows x n,
    row-major), the rows g (n_rows) and J itself, in that order.
    """
    w, p, r, g = program.w, program.p, program.residuals, program.g
    n = w.numel()
    jr = ca.jacobian(r, w)
    hess = ca.mtimes(jr.T, jr)
    grad = ca.mtimes(jr.T, r) + ca.DM(program.linear_cost)
    jg = ca.jacobian(g, w)
    obj = 0.5 * ca.sumsqr(r) + ca.dot(ca.DM(program.linear_cost), w)
    data = ca.vertcat(ca.vec(ca.densify(hess)), ca.densify(grad),
                      ca.vec(ca.densify(jg.T)), ca.densify(g), obj)
    assert data.numel() == n * n + n + g.numel() * n + g.numel() + 1
    return ca.Function("stl_qp_data", [w, p], [data])


class SQPSolver:
    """Real-time-iteration SQP on a :class:`StepProgram` (see the module docstring).

    Parameters
    ----------
    program : StepProgram
        The program whose ``w, p, residuals, g, linear_cost`` and bounds are solved.
    options : dict, optional
        SQP options (module docstring).
    """

    def __init__(self, program, options: dict | None = None):
        import daqp

        from .codegen import buffered_function

        self._daqp = daqp
        self.program = program
        self.options = sqp_options(options)
        self.n = n = program.w.numel()
        self.n_rows = nr = program.g.numel()
        self.n_u = program.m * program.N
        fn = qp_data_function(program)
        self._call, self._args, self._out, self.codegen_note = buffered_function(
            fn, compile_=self.options["codegen"])
        out = self._out
        o = 0
        self._H = out[o:o + n * n].reshape(n, n)
        o += n * n
        self._f = out[o:o + n]
        o += n
        self._A = out[o:o + nr * n].reshape(nr, n)
        o += nr * n
        self._g = out[o:o + nr]
        o += nr
        self._J = out[o:o + 1]
        self._reg = self.options["hessian_regularization"] * np.eye(n)
        self._lbw = np.where(np.isfinite(program.lbw), program.lbw, -_INF)
        self._ubw = np.where(np.isfinite(program.ubw), program.ubw, _INF)
        self._lbg = np.where(np.isfinite(program.lbg), program.lbg, -_INF)
        self._ubg = np.where(np.isfinite(program.ubg), program.ubg, _INF)
        self._bu = np.empty(n + nr)
        self._bl = np.empty(n + nr)
        self._sense = np.zeros(n + nr, dtype=np.int32)
        self._w_cold = np.clip(np.zeros(n), program.lbw, program.ubw)
        self._lam_cold = np.zeros(n + nr)

    def solve(self, p: np.ndarray, warm: dict | None = None) -> dict:
        """One control step: QPs from the warm start; the dict of ``StepProgram.solve``."""
        t0 = time.perf_counter()
        opts = self.options
        prog = self.program
        if warm is None:
            w = self._w_cold.copy()
            lam = self._lam_cold
            max_iter = opts["max_iter_cold"]
        else:
            w = warm["x"].copy()
            lam = warm["lam"]
            max_iter = opts["max_iter"]
        w_arg, p_arg = self._args
        p_arg[:] = p
        n, bu, bl = self.n, self._bu, self._bl
        success, status, qp_iters, it = True, "", 0, 0
        for it in range(1, max_iter + 1):  # noqa: B007 (it is read after the loop)
            w_arg[:] = w
            self._call()
            if not np.all(np.isfinite(self._out)):
                success, status = False, "non-finite QP data (NaN or inf in J, g or a derivative)"
                break
            bu[:n] = self._ubw - w
            bl[:n] = self._lbw - w
            bu[n:] = self._ubg - self._g
            bl[n:] = self._lbg - self._g
            d, _fval, flag, info = self._daqp.solve(
                self._H + self._reg, self._f, self._A, bu, bl, self._sense,
                iter_limit=opts["qp_iter_limit"], dual_start=lam)
            qp_iters += int(info["iterations"])
            lam = info["lam"]
            if flag < 1:
                success = False
                status = (f"QP {DAQP_EXITFLAGS.get(flag, 'failed')} (DAQP exit flag {flag})"
                          f" at SQP iteration {it}")
                if np.all(np.isfinite(d)):
                    w = w + d
                break
            w = w + d
            if float(np.max(np.abs(d), initial=0.0)) <= opts["tol"]:
                break
        if success:
            status = f"{'converged' if it < max_iter else 'RTI'}: {it} QP(s), DAQP optimal"
        elapsed = time.perf_counter() - t0
        U = w[: self.n_u].reshape(prog.N, prog.m)
        S = w[self.n_u:]
        return {
            "U": U,
            "slack": max(0.0, float(S.max())) if S.size else 0.0,
            "success": success,
            "status": status,
            "iterations": qp_iters,
            "solve_time_s": elapsed,
            # J at the last linearisation point (the data function returns it for free)
            "objective": float(self._J[0]),
            "warm": {
                "x": prog._shift(w, prog.m),
                "lam": np.concatenate([prog._shift(lam[:n], prog.m),
                                       prog._shift(lam[n:], 0)]),
            },
        }
