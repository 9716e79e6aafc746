"""Recurrence rule: ``G[a,b] F[c,d] p`` as a chain of windows.

The first window is the task's ``[a+c, a+d]``; after a visit at ``t_i`` (p holds inside the
window) the next window is ``[t_i + dt, t_i + (d - c)]``, and the chain is complete once
``t_i - c >= b``: every ``t`` in ``[a, b]`` then has a visit in ``[t+c, t+d]``, so the
original holds (tests/test_supervisor_rules.py checks it with the semantics module).
"""

from __future__ import annotations

from .config import TIME_TOL


def next_recurrence_window(task, t_met: float, dt: float,
                           tol: float = TIME_TOL) -> tuple[float, float] | None:
    """Window of the next visit of a recurrence chain met at ``t_met`` (None: chain done)."""
    c, d, b_outer = task.recur
    if t_met - c >= b_outer - tol:
        return None
    return (t_met + dt, t_met + (d - c))
