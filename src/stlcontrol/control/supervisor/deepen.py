"""Deepen rule: a met Eventually task pulled on towards a margin while no deadline presses.

A plain Eventually task (no dwell, no recurrence, no branches) counts as met at its first
sample inside its region, and an ``F`` task's robustness is the best of its window: entered
at the edge, the spec's robustness is that edge's. With ``[controller] margin_goal > 0``
the task stays pursued after it is met (it is *deepening*) until the first of:

* its robustness reaches ``min(margin_goal, target)`` (units of l; the potential pulls no
  further than ``target``);
* its window closes (the next step would be past it);
* another task's deadline presses: for some Eventually task j not met, in its window or
  before it, ``pull_slack * T_need > T_left``, with ``T_need`` the full-input travel times
  (:func:`~.pull.travel_time`, from each task's ``-rho``) of every such task due no later
  than j, summed, and ``T_left`` the time to j's deadline: the pull rule's measure of
  urgency, for the tasks in any order;
* the stall rule finds it stalled (the region has no deeper point reachable now).

Only one task deepens at a time (the one just met); while it does, it is the pursued task.
A task with branches (``F (p | q)``) does not deepen: the disjunct rule's branch state is
kept for tasks not met.
The barrier soft margin (the program's ``margin_goal`` residuals) is the other half of the
setting; this rule is inert when ``margin_goal`` is 0 (the default).
"""

from __future__ import annotations

from .config import SupervisorConfig
from .events import Event
from .pull import travel_time


def deepen_step(config: SupervisorConfig, tasks, names, goal: float, deepening: int | None,
                old_satisfied, satisfied, windows, ev_off, rho, t: float, dt: float,
                travel, stalled: bool) -> tuple[int | None, list]:
    """(the task deepening after this step or None, events).

    ``goal``: the margin aimed for (units of l; 0: the rule is off); ``deepening``: the task
    deepening before this step; ``rho``: the tasks' robustness now (units of l); ``travel``:
    (speed, acceleration) at full input in units of l; ``stalled``: the stall rule found the
    deepening task stalled at the previous step.
    """
    events: list = []
    if not goal > 0:
        return None, events
    tol = config.time_tol
    k = deepening
    if k is None:  # a plain task just met, with time left in its window, starts
        for i, task in enumerate(tasks):
            if (old_satisfied[i] is None and satisfied[i] is not None and task.dwell == 0
                    and task.recur is None and not task.branches and not ev_off[i]
                    and t + dt < windows[i][1] - tol and float(rho[i]) < goal):
                k = i
                events.append(Event("deepen", names[i], f"deepen {names[i]}: met at"
                                    f" robustness {float(rho[i]):.3g} l, pulled on towards"
                                    f" {goal:.3g} l"))
                break
        return k, events
    why = None
    if float(rho[k]) >= goal:
        why = "its margin reached"
    elif t + dt > windows[k][1] + tol:
        why = "its window closes"
    elif stalled:
        why = "no deeper point gained"
    else:
        why = _pressing(config, names, satisfied, windows, ev_off, rho, t, travel)
    if why is None:
        return k, events
    events.append(Event("deepen_end", names[k], f"deepen {names[k]} ended at robustness"
                        f" {float(rho[k]):.3g} l: {why}"))
    return None, events


def _pressing(config, names, satisfied, windows, ev_off, rho, t, travel) -> str | None:
    """Why another task's deadline presses (None: none does)."""
    speed, accel = travel
    tol = config.time_tol
    pending = [j for j in range(len(names)) if satisfied[j] is None and not ev_off[j]
               and t <= windows[j][1] + tol]
    for j in pending:
        need = sum(travel_time(max(0.0, -float(rho[i])), speed, accel) for i in pending
                   if windows[i][1] <= windows[j][1] + tol)
        left = windows[j][1] - t
        if need != need:  # nan: the scales are unknown, so nothing is known to be safe
            return f"{names[j]}'s travel time is unknown"
        if config.pull_slack * need > left:
            return (f"{names[j]}'s deadline presses ({config.pull_slack:g} x {need:.3g} s"
                    f" of travel > {left:.3g} s left)")
    return None
