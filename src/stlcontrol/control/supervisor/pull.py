"""Pull rule: the growing weight of the potential as a deadline nears."""

from __future__ import annotations

import numpy as np

from .config import SupervisorConfig

#: Default of :attr:`SupervisorConfig.pull_slack`: the pull starts to grow once less than
#: this many times the full-speed travel time is left before the pursued task's deadline.
PULL_SLACK = SupervisorConfig.pull_slack
#: Smallest time left (s) the travel time is divided by.
MIN_TIME_LEFT = 1e-6


def travel_time(distance: float, speed: float, accel: float) -> float:
    """Least time to cover ``distance`` in a straight line at full input: ``distance /
    speed`` when the input sets the velocity (``speed`` finite), else ``2 sqrt(distance /
    accel)`` (rest to rest, bang-bang); nan when neither scale is known."""
    if not distance > 0:
        return 0.0
    if np.isfinite(speed) and speed > 0:
        return float(distance / speed)
    if np.isfinite(accel) and accel > 0:
        return 2.0 * float(np.sqrt(distance / accel))
    return float("nan")


def pull_weight(distance: float, time_left: float, speed: float, accel: float,
                pull_max: float, slack: float = PULL_SLACK) -> float:
    """Multiplier w of the potential: ``clip(slack * T_need / T_left, 1, pull_max)``.

    ``T_need`` is the time to cover ``distance`` (the pursued task's -rho, 0 once it holds) at
    full input in a straight line: ``distance / speed`` when the input sets the velocity, else
    ``2 sqrt(distance / accel)`` (rest to rest, bang-bang); a lower bound of the time the task
    needs. ``T_left`` is the time to its deadline. 1 when ``pull_max`` is 1, when the task
    holds, or when the scales are unknown (nan) or infinite.
    """
    if pull_max <= 1 or not distance > 0:
        return 1.0
    t_need = travel_time(distance, speed, accel)
    if not np.isfinite(t_need):
        return 1.0
    return float(np.clip(slack * t_need / max(time_left, MIN_TIME_LEFT), 1.0, pull_max))


def pull_step(config: SupervisorConfig, values, windows, active, t: float, travel,
              pull_max: float) -> float:
    """The step's pull: the largest over the pursued tasks (1 when none is pursued)."""
    speed, accel = travel
    return max((pull_weight(-float(values.eventually[k]), windows[k][1] - t, speed, accel,
                            pull_max, config.pull_slack) for k in np.flatnonzero(active)),
               default=1.0)
