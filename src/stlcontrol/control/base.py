"""The controller interface every method implements, and its per-step records.

A controller is used in two calls with explicit state (no hidden mutation between steps)::

    state = controller.init(x0, t0)
    out = controller.step(state, x, t)     # out.u, out.info, out.state

``out.info`` records what the solver did. A failed solve is recorded there (``success`` False,
the solver's status string) together with the input actually applied, which is the solver's
last iterate: it is never silently replaced by another input.
"""

from __future__ import annotations

from dataclasses import dataclass, field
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
        Names of the Eventually tasks in the objective at this step.
    """

    success: bool
    status: str
    iterations: int
    slack: float
    solve_time_s: float
    cbf_value: float = float("nan")
    objective: float = float("nan")
    active: tuple[str, ...] = ()


@dataclass(frozen=True)
class StepOutput:
    u: np.ndarray
    info: StepInfo
    state: Any


@dataclass(frozen=True)
class TaskProgress:
    """Explicit controller state about the Eventually tasks.

    ``satisfied_at[i]`` is the time task i was first seen satisfied inside its window, or None.
    """

    satisfied_at: tuple[float | None, ...]
    warm: Any = field(default=None, compare=False)


class Controller(Protocol):
    name: str

    def init(self, x0: np.ndarray, t0: float = 0.0) -> Any: ...

    def step(self, state: Any, x: np.ndarray, t: float) -> StepOutput: ...


def active_eventually(tasks, satisfied_at, t: float, tol: float = 1e-9) -> np.ndarray:
    """Which Eventually tasks are in the objective at time t.

    Rule (the paper is silent): among the tasks not yet satisfied whose deadline b has not
    passed, those with the earliest deadline. Sequential tasks (R1 by 60 s, then R2 by 100 s,
    then R3 by 150 s) are pursued one after the other; tasks with equal deadlines are pursued
    together through the smooth minimum. A task whose deadline passed unsatisfied is dropped
    (the specification is already violated; chasing it would only delay the others).
    """
    n = len(tasks)
    live = [
        satisfied_at[i] is None and t <= tasks[i].b + tol for i in range(n)
    ]
    if not any(live):
        return np.zeros(n, dtype=bool)
    first = min(tasks[i].b for i in range(n) if live[i])
    return np.array([live[i] and tasks[i].b <= first + tol for i in range(n)])


def update_satisfied(tasks, satisfied_at, rho_now: np.ndarray, t: float, tol: float = 1e-9):
    """Mark tasks whose conjunction holds (rho >= 0) now, with t inside their window."""
    out = list(satisfied_at)
    for i, task in enumerate(tasks):
        if out[i] is None and task.a - tol <= t <= task.b + tol and rho_now[i] >= 0:
            out[i] = float(t)
    return tuple(out)
