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
:mod:`~stlcontrol.control.codegen`) returns the QP data that depend on the linearisation
point into preallocated buffers (:func:`qp_data_function`); numpy assembles H, grad J and
the row Jacobian from them into arrays allocated once. The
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

from ..errors import ControllerError
from .backends import SolveResult
from .config import DEFAULT_SQP, sqp_options  # noqa: F401  (re-exported)
from .problem import WarmStart

#: DAQP's exit flags (https://darnstrom.github.io/daqp/parameters).
#: Slack of the bound check of a failed QP's step: DAQP's default primal tolerance (the
#: variables are scaled to O(1)).
BOUND_TOL = 1e-6


def _within(d: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    """``lo <= d <= hi`` up to :data:`BOUND_TOL` (infinite bounds hold)."""
    return bool(np.all(d >= lo - BOUND_TOL) and np.all(d <= hi + BOUND_TOL))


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


def qp_data_function(program) -> ca.Function:
    """One CasADi function ``(w_bar, p) -> data``: the part of a QP's data that depends on
    the linearisation point.

    ``data`` is one dense vector: the residuals' Jacobian over the inputs ``Jr_U`` (n_r x
    n_u, row-major), the residuals ``r`` (n_r), the gradient of the tangential reward over
    the inputs (n_u), the rows' Jacobian over the inputs ``A_U`` (n_rows x n_u, row-major)
    and the rows ``g`` (n_rows). The rest is assembled in numpy by :class:`SQPBackend`, which
    keeps the generated C small (a compile of a program with many per-term rows took minutes
    with the Hessian and the slack blocks in it): the residuals do not read the slacks, so
    ``H = blockdiag(Jr_U' Jr_U, 0) + reg I``; each row reads exactly its own slack, so
    ``A = [A_U | I]`` (checked here); the slacks' gradient is the constant penalty.
    """
    w, p, r, g = program.w, program.p, program.residuals, program.g
    n_u = program.m * program.N
    U, S = w[:n_u], w[n_u:]
    n_rows = g.numel()
    if n_rows:
        jg_s = ca.Function("jg_s", [w, p], [ca.densify(ca.jacobian(g, S))])
        probe = np.asarray(jg_s(np.zeros(w.numel()), np.zeros(p.numel())))
        constant = not ca.depends_on(ca.jacobian(g, S), w)
        if not (constant and np.array_equal(probe, np.eye(n_rows))):
            raise ControllerError("internal: the CBF rows' slack Jacobian is not the identity")
    if r.numel() and ca.depends_on(r, S):
        raise ControllerError("internal: a residual reads a slack")
    jr = ca.densify(ca.jacobian(r, U)) if r.numel() else ca.SX(0, n_u)
    grad_extra = ca.densify(ca.gradient(program.J_extra, U))
    jg = ca.densify(ca.jacobian(g, U)) if n_rows else ca.SX(0, n_u)
    data = ca.vertcat(ca.vec(jr.T), ca.densify(r), grad_extra, ca.vec(jg.T), ca.densify(g))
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
        n_u, n_r = self.n_u, int(program.residuals.numel())
        reg = float(self.options["hessian_regularization"])
        fn = qp_data_function(program)
        self._data = BackgroundCompiled(fn, self.options["codegen"])
        self._args, self._out = self._data.args, self._data.out
        out = self._out
        o = 0
        self._Jr = out[o:o + n_r * n_u].reshape(n_r, n_u)
        o += n_r * n_u
        self._r = out[o:o + n_r]
        o += n_r
        self._ge = out[o:o + n_u]
        o += n_u
        self._AU = out[o:o + nr * n_u].reshape(nr, n_u)
        o += nr * n_u
        self._g = out[o:o + nr]
        # The QP's matrices, allocated once; the constant blocks are filled here.
        self._H = reg * np.eye(n)
        self._HU = self._H[:n_u, :n_u]
        self._reg_u = reg * np.eye(n_u)
        self._f = np.array(program.linear_cost, float)
        self._A = np.zeros((nr, n))
        self._A[:, n_u:] = np.eye(nr)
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
        n_u = self.n_u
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
            # H, grad J and A from the data (module docstring of qp_data_function)
            np.matmul(self._Jr.T, self._Jr, out=self._HU)
            self._HU += self._reg_u
            np.matmul(self._Jr.T, self._r, out=self._f[:n_u])
            self._f[:n_u] += self._ge
            self._A[:, :n_u] = self._AU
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
                # A failed QP's iterate need not be feasible: after cycling, DAQP's left the
                # input box 17-fold (warehouse, 20 steps of 0.1 s). Take it only while it
                # keeps the variables' bounds; else the plan stays at the last point whose
                # QP was solved (the warm start or the previous iterate, within the box).
                if math.isfinite(d.sum()) and _within(d[:n], bl[:n], bu[:n]):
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
        # the decision variables are the inputs over their scales (problem.py, "Units")
        U, _ = self.program.plan(w)
        return SolveResult(
            U=U, success=success,
            status=status, iterations=qp_iters, solve_time_s=time.perf_counter() - t0,
            objective=objective, slack=slack, row_violation=violation,
            warm=WarmStart(w[self._shift_w], {"lam": lam[self._shift_lam]}), w=w)
