"""The controller interface every method implements, and its per-step records.

A controller is used in two calls with explicit state (no hidden mutation between steps)::

    state = controller.init(x0, t0)
    out = controller.step(state, x, t)     # out.u, out.info, out.state

``out.info`` records what the solver did. A failed solve is recorded there (``success`` False,
the solver's status string) together with the input actually applied, which is the solver's
last iterate: it is never silently replaced by another input.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np


@dataclass(frozen=True)
class StepInfo:
    """Diagnostics of one control step.

    Attributes
    ----------
    success : bool
        The solver reported success.
    status : str
        The solver's own status string (IPOPT's ``return_status``).
    iterations : int
    slack : float
        Largest CBF slack in the solution (0 when every CBF row holds without it).
    solve_time_s : float
        Wall time of the solver call.
    cbf_value : float
        Composed CBF b(x, t) at the current state (nan when there is no Always task).
    objective : float
    active : tuple of str
        Names of the Eventually tasks pursued at this step (the supervisor's decision).
    met : tuple of str
        Eventually tasks the supervisor saw met for the first time at this step.
    switched_on : tuple of str
        Barrier tasks whose gamma ramps were designed (switched on) at this step.
    barrier_on : tuple of str
        Barrier tasks with a CBF row switched on at this step.
    events : tuple of str
        Other supervisor decisions at this step (branch commitments, Until releases,
        recurrence visits, the tangential term switched on or off).
    pull : float
        The multiplier w of the attractive potential at this step, as the supervisor set it
        (1 when the pull does not grow or no Eventually task is pursued; nan for a controller
        without a potential, such as the MILP).
    attempts : tuple of Attempt
        Every solve the step made (:mod:`~stlcontrol.control.attempts`): how it was started
        (``warm``, ``cold``, ``multi-start``) and what it returned; empty for a controller
        that does not record them (the MILP).
    kept : int
        Index in ``attempts`` of the solve whose input was applied.
    retry_reason : str or None
        Why the first attempt was retried from a cold start (None: it was not). ``success``
        and ``status`` are the kept attempt's; ``first_status`` the first attempt's.
    """

    success: bool
    status: str
    iterations: int
    slack: float
    solve_time_s: float
    cbf_value: float = float("nan")
    objective: float = float("nan")
    active: tuple[str, ...] = ()
    met: tuple[str, ...] = ()
    switched_on: tuple[str, ...] = ()
    barrier_on: tuple[str, ...] = ()
    events: tuple[str, ...] = ()
    pull: float = float("nan")
    attempts: tuple = ()
    kept: int = 0
    retry_reason: str | None = None

    @property
    def retried(self) -> bool:
        """The first attempt failed or used slack, and the step was solved again."""
        return self.retry_reason is not None

    @property
    def first_status(self) -> str:
        """Status of the step's first attempt (``status`` when none is recorded)."""
        return self.attempts[0].status if self.attempts else self.status

    @property
    def rescued(self) -> bool:
        """The first attempt failed and the attempt kept succeeded: a success only by a
        retry."""
        return bool(self.attempts) and not self.attempts[0].success and self.success


@dataclass(frozen=True)
class StepOutput:
    u: np.ndarray
    info: StepInfo
    state: Any


class Controller(Protocol):
    name: str

    def init(self, x0: np.ndarray, t0: float = 0.0) -> Any: ...

    def step(self, state: Any, x: np.ndarray, t: float) -> StepOutput: ...
