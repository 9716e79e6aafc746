"""Choice rule: the commitment rule for choices between tasks, as pure functions on explicit
state.

A choice is a top-level conjunct ``B_0 | B_1 | ...`` whose branches are conjunctions of
tasks (:class:`~stlcontrol.stl.decompose.Choice`). The supervisor pursues and enforces the
tasks of one branch per choice, the *chosen* one; the tasks of the other branches are neither
pulled towards nor kept by barriers. Rule (docs/supervisor.md):

* **Value of a task** at time t (:func:`task_value`): the robustness its conjunction has now
  divided by the time left to the moment it must hold, ``rho / max(T - t, floor)``: for an
  Eventually task ``T = b`` (a negative value is minus the mean approach speed the task
  needs), for an Always task not begun ``T = a``. A task with nothing left to do (an
  Eventually task met, an Always task whose window has begun and which holds, one whose
  window is over) has value +inf; a task that can no longer hold (an Eventually task unmet
  past b, an Always task false inside its window) has value -inf.
* **Value of a branch** (:func:`branch_value`): its worst task's value; -inf once the branch
  has *failed* (a task of it could no longer hold at some step; failure is remembered, since a
  violated Always task stays violated on every continuation of the trace).
* **Choice** (:func:`decide`): at the first step, the branch with the largest value (the
  first on a tie). While the chosen branch has not *started* (no Eventually task of it met,
  no Always task's window begun), another branch replaces it only when its value is larger by
  ``margin`` (hysteresis: two branches of nearly equal value do not alternate, which would
  stall the potential between them). Once started, the branch is *committed* and kept; it is
  left only if it fails, for the best branch that has not failed (then a new commitment).

Soundness: whichever branch is chosen, its tasks are a conjunct of the disjunction, so when
they hold the disjunction holds (``tests/test_choices.py`` checks this with the semantics
module, and that a branch reported failed is false on every continuation).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Literal

from .config import TIME_TOL, SupervisorConfig

#: Hysteresis of the choice, in robustness units per second: an uncommitted branch is
#: replaced only by one whose value is larger by this much (the default of
#: :attr:`SupervisorConfig.choice_margin`).
CHOICE_MARGIN = SupervisorConfig.choice_margin


@dataclass(frozen=True)
class TaskStatus:
    """What the rule needs of one task of a branch at one step.

    Attributes
    ----------
    kind : "eventually" or "always"
    a, b : float
        The window the task must be met in (Eventually) or hold on (Always) now; for an
        Until's left half released at t', ``b = t'``.
    rho : float
        Robustness of the task's conjunction at the current state.
    met : bool
        Eventually task: met inside its window (or, for a recurrence or reach-and-stay task,
        its first visit / its dwell committed). Ignored for Always tasks.
    """

    kind: Literal["eventually", "always"]
    a: float
    b: float
    rho: float
    met: bool = False


@dataclass(frozen=True)
class ChoiceState:
    """Explicit state of one choice.

    Attributes
    ----------
    index : int
        The choice's :attr:`~stlcontrol.stl.decompose.Choice.index`.
    chosen : int or None
        The branch pursued (None before the first step).
    committed : bool
        True once the chosen branch has started to be satisfied.
    failed : tuple of bool
        Per branch: a task of it could no longer hold at some step.
    """

    index: int
    chosen: int | None = None
    committed: bool = False
    failed: tuple[bool, ...] = ()


def task_value(s: TaskStatus, t: float, floor: float, tol: float = TIME_TOL) -> float:
    """Predicted value of one task at time t (see the module docstring); larger is better."""
    if s.kind == "eventually":
        if s.met:
            return math.inf
        if t > s.b + tol:
            return -math.inf
        return float(s.rho) / max(s.b - t, floor)
    if t > s.b + tol:
        return math.inf
    if t >= s.a - tol:
        return math.inf if s.rho >= 0 else -math.inf
    return float(s.rho) / max(s.a - t, floor)


def task_failed(s: TaskStatus, t: float, tol: float = TIME_TOL) -> bool:
    """True when the task can no longer hold, whatever the trace does from t on."""
    if s.kind == "eventually":
        return not s.met and t > s.b + tol
    return s.a - tol <= t <= s.b + tol and s.rho < 0


def task_started(s: TaskStatus, t: float, tol: float = TIME_TOL) -> bool:
    """An Eventually task met, or an Always task whose window has begun."""
    return s.met if s.kind == "eventually" else t >= s.a - tol


def branch_value(statuses: Sequence[TaskStatus], t: float, floor: float,
                 tol: float = TIME_TOL) -> float:
    """The worst task's value (+inf for a branch with nothing left to do)."""
    return min((task_value(s, t, floor, tol) for s in statuses), default=math.inf)


def decide(state: ChoiceState, branches: Sequence[Sequence[TaskStatus]], t: float,
           floor: float, margin: float = CHOICE_MARGIN,
           tol: float = TIME_TOL) -> tuple[ChoiceState, tuple[str, ...]]:
    """One step of the commitment rule: the new state and the events it records.

    Parameters
    ----------
    state : ChoiceState
    branches : sequence of sequence of TaskStatus
        Every branch's tasks, measured now.
    t : float
        Time of the step.
    floor : float
        Smallest time left a value is divided by (the control period), > 0.
    margin : float
        Hysteresis (see :data:`CHOICE_MARGIN`).
    tol : float
        Tolerance on times.
    """
    n = len(branches)
    old = state.failed or (False,) * n
    failed = tuple(bool(f or any(task_failed(s, t, tol) for s in br))
                   for f, br in zip(old, branches, strict=True))
    values = [-math.inf if failed[j] else branch_value(br, t, floor, tol)
              for j, br in enumerate(branches)]
    best = max(range(n), key=lambda j: (values[j], -j))
    shown = ", ".join(f"{v:.3g}" for v in values)
    where = f"choice {state.index}"
    events: list[str] = []
    chosen, committed = state.chosen, state.committed
    if chosen is None:
        chosen = best
        events.append(f"{where}: branch {best} chosen at {t:g} s (values {shown})")
    elif not committed and best != chosen and values[best] > values[chosen] + margin:
        events.append(f"{where}: branch {best} chosen at {t:g} s, was {chosen}"
                      f" (values {shown})")
        chosen = best
    elif committed and failed[chosen] and not failed[best]:
        events.append(f"{where}: branch {chosen} failed at {t:g} s; branch {best} chosen"
                      f" (values {shown})")
        chosen, committed = best, False
    if not committed and not failed[chosen] and any(task_started(s, t, tol)
                                                    for s in branches[chosen]):
        committed = True
        events.append(f"{where}: committed to branch {chosen} at {t:g} s")
    return replace(state, chosen=chosen, committed=committed, failed=failed), tuple(events)
