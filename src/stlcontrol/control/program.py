"""The per-step program of a controller: one :class:`~.problem.StepProblem` and the backend
that solves it.

``StepProgram(system, objective_terms, cbf_terms, config, discrete_fn)`` builds the problem
(:mod:`~stlcontrol.control.problem`: decision variables, named parameters, residuals and
objective, CBF rows) once, and the backend ``config.solver`` names: IPOPT
(:class:`~.backends.IpoptBackend`, the reference) or the SQP real-time iteration
(:class:`~.sqp.SQPBackend`). Both return a :class:`~.backends.SolveResult` with the
objective and the rows evaluated at the plan they return. The program settings
(:class:`~.config.ProgramConfig`) mean the same for both backends.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .backends import Backend, IpoptBackend, SolveResult
from .config import (  # noqa: F401  (re-exported: the program's settings live in config)
    CBF_KINDS,
    CBF_ROWS,
    DEFAULT_IPOPT,
    SOLVERS,
    ProgramConfig,
    motion_state_names,
)
from .degree import relative_degree, relative_degrees  # noqa: F401  (re-exported)
from .problem import StepParameters, StepProblem, WarmStart
from .terms import TermSet


class StepProgram:
    """The step's problem and its backend.

    Parameters
    ----------
    system : ControlAffineSystem
    objective_terms : TermSet
        Eventually terms for the potential field (may have no terms).
    cbf_terms : TermSet
        Terms enforced by the CBF rows (may have no terms).
    config : ProgramConfig
    discrete_fn : casadi.Function
        ``(x, u) -> x_next`` over one stage of ``config.step_dt``.
    warm_shift : int
        Stages of the previous plan used up by one control step.
    """

    def __init__(self, system, objective_terms: TermSet, cbf_terms: TermSet,
                 config: ProgramConfig, discrete_fn: ca.Function, warm_shift: int = 1):
        self.config = config
        self.problem = problem = StepProblem(system, objective_terms, cbf_terms, config,
                                             discrete_fn, warm_shift, config.scales)
        self.N, self.m = problem.N, problem.m
        self.backend: Backend
        if config.solver == "sqp":
            from .sqp import SQPBackend

            self.backend = SQPBackend(problem, config.sqp)
        else:
            self.backend = IpoptBackend(problem, config.ipopt)
        self._b_now = problem._b_fn() if problem.n_c else None
        if self._b_now is not None:
            # Called every step: through a buffer (~1 us) rather than a DM call (~45 us).
            from .codegen import buffered_function

            self._b_call, self._b_args, self._b_out, _ = buffered_function(self._b_now,
                                                                          compile_=False)

    @property
    def motion_states(self) -> tuple[str, ...]:
        return self.problem.motion_states

    @property
    def n_rows(self) -> int:
        return self.problem.n_rows

    def solve(self, params: StepParameters, start: WarmStart | None = None) -> SolveResult:
        """Solve the step with ``params`` from ``start`` (None: a cold start)."""
        return self.backend.solve(self.problem.pack(params), start)

    def start_from(self, U: np.ndarray) -> WarmStart:
        """A start from the inputs ``U`` (N x m) with zero slacks and multipliers."""
        return self.problem.start_from(U)

    def cbf_value(self, x: np.ndarray, gamma: np.ndarray, mask: np.ndarray) -> float:
        """Composed b(x, t) for the current state (nan without CBF terms or none on)."""
        if self._b_now is None or not np.any(mask):
            return float("nan")
        x_arg, gamma_arg, mask_arg = self._b_args
        x_arg[:] = x
        gamma_arg[:] = gamma
        mask_arg[:] = mask
        self._b_call()
        # in the spec's units (the program's b is measured in the length scale)
        return float(self._b_out[0]) * self.problem.scales.length
