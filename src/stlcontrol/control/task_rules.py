"""Run-time task rules beyond the paper's fragment, as pure functions on explicit state.

The supervisor calls these; each returns new values and never mutates its arguments. Every
rule is sound: the tasks it commits to imply the original formula (docs/supervisor.md,
and tests/test_supervisor_rules.py, which checks it with the semantics module).

* **Reach and stay** (``F[a,b] G[c,d] p``, task window ``[a+c, b+c]``, ``dwell = d - c``):
  when ``p`` first holds inside the window at ``t*`` with at least ``commit_margin`` of
  robustness, commit to ``G[t*, t* + dwell] p``. With branches (``F (G p1 | G p2)``) the
  branch with the largest robustness at ``t*`` is chosen (first one on a tie).
* **Recurrence** (``G[a,b] F[c,d] p``): the chain's next window after a visit at ``t_i`` is
  ``[t_i + dt, t_i + (d - c)]``; the chain ends once ``t_i - c >= b``.
* **Exact Until** (``p U[a,b] q``): ``p`` is a barrier until ``q`` has been met at some
  ``t'`` in ``[a, b]``; it is released after ``t'`` (``p`` held at ``t'`` too).
* **Ties between Eventually tasks** with the same earliest deadline: one at a time, the one
  with the largest robustness now (the closest), kept until it is met (hysteresis: no
  switching back and forth between equally far goals, which stalls a potential field between
  them).
* **Order of tied tasks** (:func:`best_tour`): when the pursued task is met and several tasks
  share the earliest deadline, the next one is the first of the shortest straight-line tour
  from the robot through one point of every tied task (a choice ``p | q`` offers one point
  per disjunct, so the tour also picks the disjunct). Greedy nearest-first ordering leaves
  a far group for last (stlpy's MultiTarget: the far-left group is 8 m away at t = 19 s
  of 25 s at 1 m/s).
* **Stall** (item 7): no progress of the active Eventually robustness over ``window`` seconds
  while unmet (:func:`update_stall`): the controller re-solves the step from several
  starting guesses and keeps the best (the per-step NLP has local minima in front of a box
  corner).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Robustness a reach-and-stay task must have at t* before the dwell is committed: the
#: barrier that keeps p during the dwell starts from this much margin.
COMMIT_MARGIN = 0.05
#: gamma of the barrier that keeps p during the dwell (p is kept with this margin, which
#: absorbs the sampling error of the continuous-time barrier: measured up to 0.011 per 0.1 s
#: step for a single integrator sliding at 1 m/s along a disc of radius 0.5)
STAY_MARGIN = 0.03


@dataclass(frozen=True)
class DwellCommitment:
    """``G[start, end] branch`` committed for a reach-and-stay task."""

    task: str
    branch: int
    start: float
    end: float


def commit_dwell(task, t: float, branch_rho, margin: float = COMMIT_MARGIN,
                 tol: float = 1e-9) -> DwellCommitment | None:
    """The commitment of a reach-and-stay ``task`` at time ``t`` (None: not yet).

    ``branch_rho`` is the robustness of each branch at t (one value when the task has no
    branches). Commits at the first t inside the task's window where a branch has robustness
    >= ``margin``.
    """
    rho = np.atleast_1d(np.asarray(branch_rho, float))
    if not (task.a - tol <= t <= task.b + tol) or rho.max() < margin:
        return None
    j = int(np.argmax(rho))
    return DwellCommitment(task.name, j, float(t), float(t) + float(task.dwell))


def next_recurrence_window(task, t_met: float, dt: float) -> tuple[float, float] | None:
    """Window of the next visit of a recurrence chain met at ``t_met`` (None: chain done)."""
    c, d, b_outer = task.recur
    if t_met - c >= b_outer - 1e-9:
        return None
    return (t_met + dt, t_met + (d - c))


def until_released(met_at: float | None, t: float) -> bool:
    """The left operand of an exact Until is released after its right operand was met."""
    return met_at is not None and t > met_at + 1e-9


def pick_tied(deadlines, rho_now, unmet, current: int | None, tol: float = 1e-9):
    """Index of the one Eventually task to pursue among the unmet ones with the earliest
    deadline: ``current`` while it is among them, else the one with the largest robustness.

    Returns None when every task is met or expired (``unmet`` all False)."""
    deadlines = np.asarray(deadlines, float)
    unmet = np.asarray(unmet, bool)
    if not unmet.any():
        return None
    earliest = deadlines[unmet].min()
    tied = np.flatnonzero(unmet & (deadlines <= earliest + tol))
    if current is not None and current in tied:
        return int(current)
    rho = np.asarray(rho_now, float)[tied]
    return int(tied[int(np.argmax(rho))])


def best_tour(start, nodes, exact_limit: int = 7) -> tuple[list[tuple[int, int]], float]:
    """Shortest path from ``start`` through one node of every task, as straight lines.

    Parameters
    ----------
    start : (d,) array
        The robot's position.
    nodes : sequence of (k_i, d) arrays
        For each task, the points that would meet it (one per disjunct of a choice).
    exact_limit : int
        Up to this many tasks the tour is optimal (dynamic programming over subsets,
        Held-Karp: 2^n n^2 k^2 steps); beyond it, nearest-first.

    Returns
    -------
    order : list of (task position, node index)
        The tour, first task first.
    length : float
        Its length.
    """
    start = np.asarray(start, float)
    pts = [np.atleast_2d(np.asarray(n, float)) for n in nodes]
    n = len(pts)
    if n == 0:
        return [], 0.0
    if n > exact_limit:
        return _nearest_first(start, pts)
    flat = [(i, j) for i in range(n) for j in range(len(pts[i]))]
    where = np.array([pts[i][j] for i, j in flat])
    d0 = np.linalg.norm(where - start, axis=1)
    dd = np.linalg.norm(where[:, None, :] - where[None, :, :], axis=2)
    # best[(mask, v)] = (length, previous node) of the shortest path from start that meets
    # the tasks in mask and ends at node v (whose task is in mask)
    best: dict[tuple[int, int], tuple[float, int]] = {}
    for v, (i, _) in enumerate(flat):
        best[(1 << i, v)] = (float(d0[v]), -1)
    for mask in range(1, 1 << n):
        for v in range(len(flat)):
            cur = best.get((mask, v))
            if cur is None:
                continue
            for w, (i2, _) in enumerate(flat):
                if mask & (1 << i2):
                    continue
                key = (mask | (1 << i2), w)
                cand = cur[0] + float(dd[v, w])
                if key not in best or cand < best[key][0]:
                    best[key] = (cand, v)
    full = (1 << n) - 1
    end = min((v for v in range(len(flat)) if (full, v) in best),
              key=lambda v: best[(full, v)][0])
    length = best[(full, end)][0]
    order, mask, v = [], full, end
    while v >= 0:
        order.append(flat[v])
        prev = best[(mask, v)][1]
        mask &= ~(1 << flat[v][0])
        v = prev
    return order[::-1], float(length)


def _nearest_first(start, pts):
    left = set(range(len(pts)))
    here, order, length = start, [], 0.0
    while left:
        d, i, j = min((float(np.linalg.norm(pts[i][j] - here)), i, j)
                      for i in left for j in range(len(pts[i])))
        order.append((i, j))
        length += d
        here = pts[i][j]
        left.remove(i)
    return order, length


@dataclass(frozen=True)
class StallState:
    """Progress history for stall detection: (time, robustness of the pursued task)."""

    history: tuple[tuple[float, float], ...] = ()
    detour_until: float = -np.inf
    waypoint: tuple[float, ...] | None = None
    #: the last time the controller was asked for more starting guesses
    restarted_at: float = -np.inf


def update_stall(state: StallState, t: float, rho: float, window: float = 1.5,
                 min_gain: float = 0.05) -> tuple[StallState, bool]:
    """Append (t, rho); stalled when over the last ``window`` seconds the robustness rose by
    less than ``min_gain`` (and the history spans the window)."""
    hist = tuple(h for h in state.history if h[0] >= t - window - 1e-9) + ((t, rho),)
    new = StallState(hist, state.detour_until, state.waypoint, state.restarted_at)
    spans = hist[-1][0] - hist[0][0] >= window - 1e-9
    return new, bool(spans and hist[-1][1] - hist[0][1] < min_gain)


def detour_waypoint(p: np.ndarray, normal: np.ndarray, goal_dir: np.ndarray,
                    length: float, b_at) -> np.ndarray:
    """A waypoint ``length`` along the obstacle's tangent from position ``p``.

    ``normal`` is the gradient of the blocking barrier in the plane of p (away from the
    obstacle), ``goal_dir`` the direction of the pull. Of the two tangents the one with the
    larger component along the pull is taken; on a tie (head-on) the one where the barrier
    ``b_at(point)`` is larger (more room), then counter-clockwise. The waypoint is also pushed
    out by ``length / 2`` along the normal so the robot keeps off the boundary.
    """
    n = np.asarray(normal, float)
    n = n / (np.linalg.norm(n) + 1e-12)
    tangent = np.array([-n[1], n[0]])
    g = np.asarray(goal_dir, float)
    score = float(tangent @ g)
    if abs(score) < 0.1 * (np.linalg.norm(g) + 1e-12):
        plus = p + length * tangent + 0.5 * length * n
        minus = p - length * tangent + 0.5 * length * n
        return plus if b_at(plus) >= b_at(minus) - 1e-9 else minus
    side = 1.0 if score > 0 else -1.0
    return p + side * length * tangent + 0.5 * length * n
