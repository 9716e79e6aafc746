"""Stall rule: no progress of the pursued Eventually task.

Stalled when over the last ``stall_window`` seconds the pursued task's robustness rose by
less than ``stall_gain`` (and the history spans the window); while its detour route is
followed (:mod:`.tangent`), the progress is minus the geodesic distance to it instead, both in
units of l (a new measure starts a new history). A stalled step asks the
controller for more starting guesses (``Decision.restart``), at most once per window: the
per-step NLP has local minima in front of a box corner. ``StallState.since`` is when the
current stall began: a stall that outlasts a window after its restart is one more starting
guesses did not end, and the disjunct rule then leaves the branch (:mod:`.disjunct`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import TIME_TOL, SupervisorConfig
from .events import Event


@dataclass(frozen=True)
class StallState:
    """Progress history for stall detection: (time, progress of the pursued task), and
    what the progress measures (``"robustness"``, or ``"route"``: minus the geodesic
    distance while a detour route is followed)."""

    history: tuple[tuple[float, float], ...] = ()
    #: the last time the controller was asked for more starting guesses
    restarted_at: float = -np.inf
    #: when the current stall began (None: not stalled)
    since: float | None = None
    measure: str = "robustness"

    def stalled_for(self, t: float) -> float:
        """How long the pursued task has been stalled at time t (0 when it is not)."""
        return 0.0 if self.since is None else float(t - self.since)


def update_stall(state: StallState, t: float, rho: float, window: float = 1.5,
                 min_gain: float = 0.05, tol: float = TIME_TOL) -> tuple[StallState, bool]:
    """Append (t, rho); stalled when over the last ``window`` seconds the robustness rose by
    less than ``min_gain`` (and the history spans the window)."""
    hist = tuple(h for h in state.history if h[0] >= t - window - tol) + ((t, rho),)
    spans = hist[-1][0] - hist[0][0] >= window - tol
    stalled = bool(spans and hist[-1][1] - hist[0][1] < min_gain)
    since = (state.since if state.since is not None else float(t)) if stalled else None
    return StallState(hist, state.restarted_at, since, state.measure), stalled


def stall_step(config: SupervisorConfig, stall: StallState, old: int | None,
               pursued: int | None, rho: float, t: float, name: str,
               events: list) -> tuple[StallState, bool]:
    """Progress of the pursued task (robustness ``rho`` now); ``restart`` once per window
    while it is stalled. A new pursued task starts a new history."""
    if pursued is None:
        return StallState(), False
    if pursued != old:
        stall = StallState(measure=stall.measure)
    window, tol = config.stall_window, config.time_tol
    stall, stalled = update_stall(stall, t, rho, window, config.stall_gain, tol)
    restart = stalled and t - stall.restarted_at >= window - tol
    if restart:
        stall = StallState(stall.history, float(t), stall.since, stall.measure)
        events.append(Event("stall", name, f"stall: {name} gained < {config.stall_gain:g}"
                            f" in {window:g} s; more starting guesses"))
    return stall, restart
