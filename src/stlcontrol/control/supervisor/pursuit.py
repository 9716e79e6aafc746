"""Pursuit rule: which Eventually task the potential pulls towards, and the tour among ties.

* **Earliest deadline**: among the tasks not yet met whose current window has not closed
  (and that belong to no branch not chosen), those with the earliest deadline. A task whose
  deadline passed unmet is dropped (the specification is already violated; chasing it would
  only delay the others). While a dwell is running, only tasks due before it ends are
  pursued: a later task's pull would press the robot against the stay barrier for nothing.
* **One task among ties**, kept until met (:func:`pick_tied`; hysteresis: no switching back
  and forth between equally far goals, which stalls a potential field between them). When
  the pursued task leaves the tie and positions are known, the next one is the first of the
  shortest straight-line tour from the robot through one point of every tied task
  (:func:`best_tour`; a choice ``p | q`` offers one point per disjunct, so the tour also picks
  the disjunct); otherwise the one with the largest robustness now (the closest). Greedy
  nearest-first ordering leaves a far group for last (stlpy's MultiTarget).
"""

from __future__ import annotations

import numpy as np

from .config import TIME_TOL
from .dwell import active_dwell_end
from .events import Event


def pick_tied(deadlines, rho_now, unmet, current: int | None, tol: float = TIME_TOL):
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


def pursue(graph, names, satisfied, windows, values, t: float, pursued, commitments,
           excluded, best_point, pos, events: list, tol: float = TIME_TOL):
    """The pursuit rule at t: (active mask, pursued task, {task: branch the tour chose}).

    ``excluded[k]``: task k belongs to a branch not chosen. ``best_point(i, x)``: x with its
    positions at objective task i's best point; ``pos``: the position states (None: no tour).
    """
    n = len(satisfied)
    live = np.array([satisfied[i] is None and t <= windows[i][1] + tol and not excluded[i]
                     for i in range(n)], dtype=bool)
    dwell_end = active_dwell_end(commitments, t, tol)
    if dwell_end is not None:
        live &= np.array([w[1] <= dwell_end + tol for w in windows], dtype=bool)
    active = np.zeros(n, dtype=bool)
    if not live.any():
        return active, None, {}
    deadlines = np.array([w[1] for w in windows])
    earliest = deadlines[live].min()
    tied = [int(i) for i in np.flatnonzero(live & (deadlines <= earliest + tol))]
    preferred: dict[int, int] = {}
    tour = None
    if len(tied) > 1 and pursued not in tied and pos is not None and values.state is not None:
        tour = _tour_first(graph, names, tied, values.state, best_point, pos, events)
    if tour is not None:
        k, preferred = tour
    else:
        k = pick_tied(deadlines, values.eventually, live, pursued, tol)
    if k is None:
        return active, None, {}
    active[k] = True
    return active, k, preferred


def _tour_first(graph, names, tied, x, best_point, pos, events):
    """The first task of the shortest tour through the tied tasks and its branch, or None
    when a tied task is not in the objective (CBF-only: no best point to go to)."""
    nodes = []
    for k in tied:
        rows = graph.branch_rows[k] or [i for i, kk in enumerate(graph.obj_ev) if kk == k]
        if not rows:
            return None
        nodes.append(np.array([best_point(i, x)[pos] for i in rows]))
    order, length = best_tour(x[pos], nodes)
    first, node = order[0]
    k = tied[first]
    events.append(Event("tour", names[k], "tour " + " -> ".join(
        names[tied[i]] for i, _ in order) + f" ({length:.2f} m straight-line)"))
    return k, ({k: node} if graph.branch_rows[k] else {})
