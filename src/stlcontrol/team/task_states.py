"""What was known of every task at every sample of a team run: satisfied, violated or still
open, read from the simulated trajectory by the online monitor
(:class:`stlcontrol.monitor.Monitor`, unbounded signals).

A task is *satisfied* at sample k once every continuation of the trajectory up to k
satisfies it (the monitor's lower bound of its robustness is positive, e.g. a goal reached
and held for its stay), *violated* once none can (an Always broken, an Eventually whose
window has closed), and *open* before. A verdict never changes once given, and at the end of
the run (the tasks' horizons are within ``t_final``) every task is decided: the last sample's
states are the run's verdicts. The team animation draws them (docs/teams.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..monitor import Monitor
from .metrics import task_trace, team_tasks

#: Values of :attr:`TaskStates.states`.
SATISFIED, OPEN, VIOLATED = 1, 0, -1


@dataclass(frozen=True, eq=False)
class TaskStates:
    """Every task's state at every sample of a run.

    Attributes
    ----------
    tasks : tuple of str
        The tasks' labels, in the order of the run's verdicts (``agent r1``, ``pair (r1,
        r4)``, ``point 3``, ``spec.text``).
    agents : tuple of tuples of int
        The agents each task is of (their indices in the team): one for an agent's own
        task, two for a pair task, none for a cover point (any agent may visit it) and for
        ``spec.text``.
    states : (K+1, T) int8 array
        :data:`SATISFIED`, :data:`OPEN` or :data:`VIOLATED` of task t after sample k.
    """

    tasks: tuple[str, ...]
    agents: tuple[tuple[int, ...], ...]
    states: np.ndarray

    def counts(self, k: int) -> tuple[int, int, int]:
        """(satisfied, violated, open) tasks after sample ``k``."""
        row = self.states[k]
        return (int(np.sum(row == SATISFIED)), int(np.sum(row == VIOLATED)),
                int(np.sum(row == OPEN)))

    def agent_states(self, k: int, n_agents: int) -> np.ndarray:
        """(N,) the state of each agent's tasks (its own and its pair tasks) after sample
        ``k``: :data:`VIOLATED` if one of them is, :data:`SATISFIED` if every one is,
        :data:`OPEN` otherwise and for an agent with none."""
        worst = np.full(n_agents, SATISFIED, dtype=np.int8)
        has = np.zeros(n_agents, dtype=bool)
        for t, members in enumerate(self.agents):
            for i in members:
                worst[i] = min(worst[i], self.states[k, t])
                has[i] = True
        return np.where(has, worst, OPEN).astype(np.int8)


def task_states(result) -> TaskStates:
    """The :class:`TaskStates` of ``result`` (a :class:`~stlcontrol.team.simulate.
    TeamResult`), from its states by one monitor per task."""
    scen = result.scenario
    K1 = len(result.times)
    labels: list[str] = []
    agents: list[tuple[int, ...]] = []
    cols = []
    full: dict[str, np.ndarray] = {}  # the team's qualified trace, built when first read
    for label, who, phi, i in team_tasks(scen):
        if i is None and not full:
            full = task_trace(scen, result.states, None)
        trace = full if i is None else task_trace(scen, result.states, i)
        monitor = Monitor(phi, scen.dt)
        verdict = np.asarray(monitor.update({s: trace[s] for s in monitor.signals}).verdict)
        col = np.zeros(K1, dtype=np.int8)
        col[verdict == "satisfied"] = SATISFIED
        col[verdict == "violated"] = VIOLATED
        labels.append(label)
        agents.append(tuple(scen.team.index(n) for n in who.split(",")) if who else ())
        cols.append(col)
    states = np.column_stack(cols) if cols else np.zeros((K1, 0), dtype=np.int8)
    return TaskStates(tuple(labels), tuple(agents), states)
