"""The real-time fast path: sequential quadratic programming on the per-step program.

:class:`SQPBackend` solves the :class:`~stlcontrol.control.problem.StepProblem` that IPOPT
solves (the same decision vector ``w = [U; S]``, parameters ``p``, objective ``J``, CBF rows
``g >= 0`` and bounds, built once for both) in the real-time-iteration style of Diehl et
al.: at each control step the program is linearised once around the shifted previous plan
``w_bar`` (the warm start) and one quadratic program in the step ``d = w - w_bar`` is solved::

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

The result reports J and the rows g at the plan returned (one evaluation of the problem's
``evaluate`` function after the last QP), not at the last linearisation point: the rows
of the returned plan may be violated by the linearisation error, which ``row_violation``
shows and the attempt policy ranks by.

Options (``ProgramConfig.sqp``, the scenario's ``[controller] sqp`` table):

``max_iter`` (3), ``max_iter_cold`` (20), ``tol`` (1e-6), ``qp_iter_limit`` (1000),
``hessian_regularization`` (1e-6), ``codegen`` (True: compile the data functions with the
system compiler in the background, interpreted until the library is in the cache;
``"wait"``: compile before the first step; False: the interpreted CasADi functions).
"""

from __future__ import annotations

import math
import time

import casadi as ca
import numpy as np

from .backends import SolveResult
from .config import DEFAULT_SQP, sqp_options  # noqa: F401  (re-exported)
from .problem import WarmStart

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


def qp_data_function(program, regularization: float) -> ca.Function:
    """One CasADi function ``(w_bar, p) -> data``: everything a QP of the step needs.

    ``data`` is one dense vector: H (n x n, Gauss-Newton plus ``regularization`` times the
    identity), grad J (n), the row Jacobian A (n_rows x n, row-major), the rows g (n_rows)
    and J itself, in that order.
    """
    w, p, r, g = program.w, program.p, program.residuals, program.g
    n = w.numel()
    jr = ca.jacobian(r, w)
    hess = ca.mtimes(jr.T, jr) + regularization * ca.DM.eye(n)
    extra = getattr(program, "J_extra", ca.SX(0))
    grad = ca.mtimes(jr.T, r) + ca.DM(program.linear_cost) + ca.gradient(extra, w)
    jg = ca.jacobian(g, w)
    obj = 0.5 * ca.sumsqr(r) + ca.dot(ca.DM(program.linear_cost), w) + extra
    data = ca.vertcat(ca.vec(ca.densify(hess)), ca.densify(grad),
                      ca.vec(ca.densify(jg.T)), ca.densify(g), obj)
    assert data.numel() == n * n + n + g.numel() * n + g.numel() + 1
    return ca.Function("stl_qp_data", [w, p], [data])


class SQPBackend:
    """Real-time-iteration SQP on a :class:`~.problem.StepProblem` (module docstring).

    Parameters
    ----------
    program : StepProblem
        The problem whose ``w, p, residuals, g, linear_cost`` and bounds are solved.
    options : dict, optional
        SQP options (module docstring).
    """

    name = "sqp"

    def __init__(self, program, options: dict | None = None):
        import daqp

        from .backends import PlanEvaluator
        from .codegen import BackgroundCompiled

        self._daqp = daqp
        self.program = program
        self.options = sqp_options(options)
        self.n = n = program.w.numel()
        self.n_rows = nr = program.g.numel()
        self.n_u = program.m * program.N
        fn = qp_data_function(program, self.options["hessian_regularization"])
        self._data = BackgroundCompiled(fn, self.options["codegen"])
        self._args, self._out = self._data.args, self._data.out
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
        lbw = np.where(np.isfinite(program.lbw), program.lbw, -_INF)
        ubw = np.where(np.isfinite(program.ubw), program.ubw, _INF)
        lbg = np.where(np.isfinite(program.lbg), program.lbg, -_INF)
        ubg = np.where(np.isfinite(program.ubg), program.ubg, _INF)
        # Bounds of the QP in d: [ubw; ubg] - [w_bar; g(w_bar)] (and the same for lower).
        # One subtraction per bound fills both parts: a stacked [w_bar; g] view of the
        # buffers would need a copy, so w_bar is written next to g (see solve).
        self._ub = np.concatenate([ubw, ubg])
        self._lb = np.concatenate([lbw, lbg])
        self._wg = np.empty(n + nr)
        self._bu = np.empty(n + nr)
        self._bl = np.empty(n + nr)
        self._sense = np.zeros(n + nr, dtype=np.int32)
        self._w_cold = np.clip(np.zeros(n), program.lbw, program.ubw)
        self._lam_cold = np.zeros(n + nr)
        # The receding-horizon shift of the plan and of the QP multipliers as one fancy
        # index each (StepProgram._shift applied to the positions).
        self._shift_w = program.shift(np.arange(n), program.m).astype(np.intp)
        self._shift_lam = np.concatenate([self._shift_w,
                                          n + program.shift(np.arange(nr), 0).astype(np.intp)])
        self._qp_iter_limit = int(self.options["qp_iter_limit"])
        self._evaluate = PlanEvaluator(program, compile_=self.options["codegen"])

    @property
    def codegen_note(self) -> str:
        """How the QP data function is evaluated (compiled, interpreted, or interpreted until
        the background compile is done)."""
        if not self.options["codegen"]:
            return "interpreted: sqp option codegen = false"
        return self._data.note

    def solve(self, p: np.ndarray, start: WarmStart | None = None) -> SolveResult:
        """One control step: QPs from ``start`` (None: cold, ``max_iter_cold`` QPs)."""
        t0 = time.perf_counter()
        if self._data.pending:  # the compiled data function may have become ready
            self._data.refresh()
            self._evaluate.refresh()
        opts = self.options
        if start is None:
            w = self._w_cold
            lam = self._lam_cold
            max_iter = opts["max_iter_cold"]
        else:
            w = start.w
            lam = start.duals.get("lam", self._lam_cold)
            max_iter = opts["max_iter"]
        w_arg, p_arg = self._args
        p_arg[:] = p
        n, wg, bu, bl, out = self.n, self._wg, self._bu, self._bl, self._out
        g_view = self._g
        success, status, qp_iters, it = True, "", 0, 0
        for it in range(1, max_iter + 1):  # noqa: B007 (it is read after the loop)
            w_arg[:] = w
            self._data.call()
            # One sum is NaN or inf when any entry is (cheaper than isfinite on each).
            if not math.isfinite(out.sum()):
                success = False
                status = "non-finite QP data (NaN or inf in J, g or a derivative)"
                break
            wg[:n] = w
            wg[n:] = g_view
            np.subtract(self._ub, wg, out=bu)
            np.subtract(self._lb, wg, out=bl)
            d, _fval, flag, info = self._daqp.solve(
                self._H, self._f, self._A, bu, bl, self._sense,
                iter_limit=self._qp_iter_limit, dual_start=lam)
            qp_iters += info["iterations"]
            lam = info["lam"]
            if flag < 1:
                success = False
                status = (f"QP {DAQP_EXITFLAGS.get(flag, 'failed')} (DAQP exit flag {flag})"
                          f" at SQP iteration {it}")
                if math.isfinite(d.sum()):
                    w = w + d
                break
            w = w + d
            if max_iter > 1 and np.abs(d).max() <= opts["tol"]:
                break
        if success:
            status = ("RTI: 1 QP, DAQP optimal" if max_iter == 1
                      else f"{'converged' if it < max_iter else 'iteration limit'}: {it} QPs,"
                           " DAQP optimal")
        objective, slack, violation = self._evaluate(w, p)
        return SolveResult(
            U=w[: self.n_u].reshape(self.program.N, self.program.m), success=success,
            status=status, iterations=qp_iters, solve_time_s=time.perf_counter() - t0,
            objective=objective, slack=slack, row_violation=violation,
            warm=WarmStart(w[self._shift_w], {"lam": lam[self._shift_lam]}), w=w)
