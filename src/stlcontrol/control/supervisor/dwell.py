"""Dwell rule: reach and stay ``F[a,b] G[c,d] p`` (task window ``[a+c, b+c]``,
``dwell = d - c``).

When a branch's composed stay-barrier value first reaches ``commit_margin`` inside the window
at ``t*``, the task commits to ``G[t*, t* + dwell]`` of that branch (the branch with the
largest value; the first one on a tie). Sound: ``p`` held on ``[t*, t* + dwell]`` gives
``G[c,d] p`` at ``t = t* - c`` in ``[a, b]``, so the original holds (tests/test_supervisor_rules.py
checks it with the semantics module). A task of a choice's branch that is not chosen does not
commit (the choice rule runs first and the progress rule passes its verdict in).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..terms import smooth_min_np
from .config import TIME_TOL, SupervisorConfig

#: Default of :attr:`SupervisorConfig.commit_margin`.
COMMIT_MARGIN = SupervisorConfig.commit_margin
#: Default of :attr:`SupervisorConfig.stay_margin`: gamma of the barrier that keeps p during
#: the dwell (p is kept with this margin, which absorbs the sampling error of the
#: continuous-time barrier: measured up to 0.011 per 0.1 s step for a single integrator
#: sliding at 1 m/s along a disc of radius 0.5).
STAY_MARGIN = SupervisorConfig.stay_margin


@dataclass(frozen=True)
class DwellCommitment:
    """``G[start, end] branch`` committed for a reach-and-stay task."""

    task: str
    branch: int
    start: float
    end: float


def commit_dwell(task, t: float, branch_rho, margin: float = COMMIT_MARGIN,
                 tol: float = TIME_TOL) -> DwellCommitment | None:
    """The commitment of a reach-and-stay ``task`` at time ``t`` (None: not yet).

    ``branch_rho`` is the value of each branch at t (one value when the task has no
    branches). Commits at the first t inside the task's window where a branch has a value
    >= ``margin``.
    """
    rho = np.atleast_1d(np.asarray(branch_rho, float))
    if not (task.a - tol <= t <= task.b + tol) or rho.max() < margin:
        return None
    j = int(np.argmax(rho))
    return DwellCommitment(task.name, j, float(t), float(t) + float(task.dwell))


def branch_values(k: int, task, stay_rows, barrier: np.ndarray, rho_k: float,
                  eta: float) -> list[float]:
    """Composed barrier value (smooth min, gamma = 0) of each branch's stay terms of
    reach-and-stay task ``k``; the task's exact robustness when the method has no stay
    barrier. ``stay_rows[j]``: the barrier term rows of branch j."""
    out = []
    for j in range(max(1, len(task.branches))):
        rows = stay_rows[j] if j < len(stay_rows) else ()
        if not rows:
            out.append(float(rho_k))
            continue
        out.append(float(smooth_min_np(np.asarray(barrier, float)[list(rows)], eta)))
    return out


def active_dwell_end(commitments, t: float, tol: float = TIME_TOL) -> float | None:
    """End of the latest dwell running at t (None: no dwell running)."""
    return max((c.end for c in commitments if c is not None
                and c.start - tol <= t <= c.end + tol), default=None)
