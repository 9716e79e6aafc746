"""Reach rule: an Eventually task that can no longer be met in time is reported at once.

At each step, for every Eventually task not met, whose window has not closed and that
belongs to no branch left aside: its distance ``d = -rho`` (its robustness now, in units of
``l``; 0 when it holds) and the least time to cover it at full input,
:func:`~stlcontrol.control.precheck.least_time` (at the largest speed when the input sets the
velocity, else accelerating all the way from the current speed, no braking). When that
time exceeds the time left to the window's end, the task is reported ``lost`` with the
numbers, once, long before the window closes (the progress rule's own ``lost`` event comes
when it closes). The distance is the one the up-front check uses (``-rho``: exact for a
disc, the largest violated face of a box whose normals have unit length, and scaled with a
predicate written with a longer normal): the report is as sound as the check before a run.
"""

from __future__ import annotations

import math

from ..precheck import least_time, travel_phrase
from .events import Event


def reach_step(names, windows, satisfied, ev_off, rho, t: float, travel, speed_now: float,
               reported: tuple, length: float, tol: float) -> tuple[tuple, list]:
    """(reported, events): ``reported[k]`` True once task k was reported out of reach.

    ``rho``: the tasks' robustness now (units of ``l``); ``travel``: (speed, acceleration) at
    full input in units of ``l``; ``speed_now``: the current speed in units of ``l`` per s.
    """
    out = list(reported) if reported else [False] * len(names)
    events: list = []
    speed, accel = travel
    for k, name in enumerate(names):
        a, b = windows[k]
        if out[k] or satisfied[k] is not None or ev_off[k] or t > b + tol:
            continue
        distance = max(0.0, -float(rho[k]))
        need = least_time(distance, speed, accel, speed_now)
        left = b - t
        if not (math.isfinite(need) and need > left + tol):
            continue
        out[k] = True
        how = travel_phrase(speed * length, accel * length, speed_now * length)
        events.append(Event("lost", name, f"lost {name}: {distance * length:.4g} away at"
                            f" {t:g} s; covering it {how} takes at least {need:.4g} s, and"
                            f" its window closes in {left:.4g} s"))
    return tuple(out), events
