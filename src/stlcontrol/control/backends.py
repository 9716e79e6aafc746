"""Backends of the per-step program: each solves a :class:`~.problem.StepProblem` and
returns one :class:`SolveResult`.

Two backends exist: :class:`IpoptBackend` (here; the reference, an interior-point method
through CasADi's ``nlpsol``) and :class:`~stlcontrol.control.sqp.SQPBackend` (the real-time
SQP fast path). Both report the objective J and the CBF rows g of the problem at the plan
they return, so candidates from either backend are ranked by the same numbers (:func:`rank`):
IPOPT returns J and g at its solution itself; the SQP backend evaluates them once after its
last QP (:class:`PlanEvaluator`, the problem's ``evaluate`` function).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Protocol

import casadi as ca
import numpy as np

from .config import DEFAULT_IPOPT
from .problem import StepProblem, WarmStart


@dataclass(frozen=True, eq=False)
class SolveResult:
    """One solve of the step's program.

    Attributes
    ----------
    U : (N, m) array
        Planned inputs; ``U[0]`` is applied.
    success : bool
        The backend reported success.
    status : str
        The backend's own status text.
    iterations : int
        IPOPT iterations, or QP iterations of the SQP backend.
    solve_time_s : float
        Wall time of the backend call.
    objective : float
        J at the returned plan.
    slack : float
        Largest CBF slack variable in the returned plan (0 when none is used).
    row_violation : float
        Largest violation ``max(0, -g)`` of a CBF row (slack included) at the returned plan:
        0 for a converged IPOPT solve; the linearisation error of an SQP step.
    warm : WarmStart
        The receding-horizon start for the next step.
    """

    U: np.ndarray
    success: bool
    status: str
    iterations: int
    solve_time_s: float
    objective: float
    slack: float
    row_violation: float
    warm: WarmStart
    w: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))


class Backend(Protocol):
    """What a backend offers: ``solve(p, start)``; ``start`` None is a cold start."""

    name: str

    def solve(self, p: np.ndarray, start: WarmStart | None = None) -> SolveResult: ...


def rank(result: SolveResult) -> tuple:
    """Sort key of candidate solutions, larger is better: success, then the least CBF slack
    plus row violation, then the least objective (all at the returned plan)."""
    return (result.success, -(result.slack + result.row_violation), -result.objective)


class PlanEvaluator:
    """``(w, p) -> (J, largest slack, largest row violation)`` through a preallocated buffer
    (one CasADi call, no conversions; compiled to C with ``compile_``, as the SQP backend's
    QP data are)."""

    def __init__(self, problem: StepProblem, compile_: bool | str = False):
        from .codegen import BackgroundCompiled

        self.problem = problem
        self._fn = BackgroundCompiled(problem.evaluate, compile_)
        (self._w, self._p), self._out = self._fn.args, self._fn.out

    def refresh(self) -> None:
        """Swap in the compiled function once its background compile is done."""
        if self._fn.pending:
            self._fn.refresh()

    def __call__(self, w: np.ndarray, p: np.ndarray) -> tuple[float, float, float]:
        self._w[:] = w
        self._p[:] = p
        self._fn.call()
        g = self._out[1:]
        _, S = self.problem.plan(w)
        slack = float(S.max()) if S.size else 0.0
        violation = float(-g.min()) if g.size else 0.0
        return float(self._out[0]), max(0.0, slack), max(0.0, violation)


class IpoptBackend:
    """IPOPT on the problem (options: :data:`~.config.DEFAULT_IPOPT`, then ``options``)."""

    name = "ipopt"

    def __init__(self, problem: StepProblem, options: dict | None = None):
        self.problem = problem
        opts: dict[str, Any] = dict(DEFAULT_IPOPT)
        opts.update(options or {})
        self.options = opts
        self.solver = ca.nlpsol("step", "ipopt", {"x": problem.w, "p": problem.p,
                                                  "f": problem.J, "g": problem.g}, opts)

    def solve(self, p: np.ndarray, start: WarmStart | None = None) -> SolveResult:
        pr = self.problem
        start = start or pr.cold_start()
        args = {"p": p, "lbx": pr.lbw, "ubx": pr.ubw, "lbg": pr.lbg, "ubg": pr.ubg,
                "x0": start.w}
        if "lam_x" in start.duals:
            args["lam_x0"] = start.duals["lam_x"]
            args["lam_g0"] = start.duals["lam_g"]
        t0 = time.perf_counter()
        sol = self.solver(**args)
        elapsed = time.perf_counter() - t0
        stats = self.solver.stats()
        w = np.asarray(sol["x"]).ravel()
        # IPOPT returns J and g at the plan it returns: no second evaluation
        objective = float(sol["f"])
        g = np.asarray(sol["g"]).ravel()
        violation = max(0.0, float(-g.min())) if g.size else 0.0
        U, S = pr.plan(w)
        slack = max(0.0, float(S.max())) if S.size else 0.0
        return SolveResult(
            U=U, success=bool(stats.get("success", False)),
            status=str(stats.get("return_status", "unknown")),
            iterations=int(stats.get("iter_count", -1)), solve_time_s=elapsed,
            objective=objective, slack=slack, row_violation=violation,
            warm=WarmStart(pr.shift(w, pr.m), {
                "lam_x": pr.shift(sol["lam_x"].full().ravel(), pr.m),
                "lam_g": pr.shift(sol["lam_g"].full().ravel(), 0)}),
            w=w)
