"""Disjunct rule: the branch a pursued choice-task (``F (p | q)``, ``F (G p | G q)``) is
pulled towards, picked once and kept until the task is met.

The branch the tour chose (:mod:`.pursuit`) when there was a tour; else the branch with the
least predicted distance: from here to the branch plus, from the branch's best point, to the
next pending Eventually task (its -rho there). The distance to the branch is the geodesic one
through the free space when there is a route (``guidance = "geodesic"``: the branch whose
straight line is shorter may lie behind a wall, and a potential pulling to it while the
route leads to the other one stalls the robot between them), else its -rho now (0 when it
holds). A branch the route cannot reach is not chosen while another can be. Without a
state, branch 0.

A branch on which the pursued task stays stalled (:mod:`.stall`) for ``stall_window`` after
more starting guesses were tried is *abandoned*: the task is pulled to the best branch not
abandoned, and never back (a robot parked in front of a gap the barriers do not let it
through gains nothing from the same step solved again). With every other branch abandoned
the task keeps its branch.
"""

from __future__ import annotations

import numpy as np

from .events import Event


def choose_branches(graph, names, obj_terms, ev_terms, branch, active, satisfied, windows,
                    values, events: list, best_point, preferred=None,
                    route_distance=None, stuck: int | None = None,
                    abandoned: tuple = ()) -> tuple[tuple, tuple]:
    """The new per-task branch tuple (``branch[k]``: None until picked) and the new
    per-task sets of abandoned branches.

    ``route_distance(k, j, x)``: the geodesic distance, in units of ``l``, from ``x`` to
    branch ``j`` of task ``k`` (inf: unreachable; None: no route), or None (no routes).
    ``stuck``: the task whose branch is to be abandoned at this step (None: none).
    """
    out = list(branch)
    n = len(names)
    left = list(abandoned) if abandoned else [frozenset()] * n
    if stuck is not None and out[stuck] is not None:
        rows = graph.branch_rows[stuck]
        gone = left[stuck] | {int(out[stuck])}
        if len(gone) < len(rows):
            events.append(Event("branch", names[stuck], f"{names[stuck]} stalled on branch"
                                f" {out[stuck]}: it is abandoned"))
            left[stuck], out[stuck] = frozenset(gone), None
    for k in range(n):
        rows = graph.branch_rows[k]
        if not rows or out[k] is not None or not active[k]:
            continue
        if preferred and k in preferred and int(preferred[k]) not in left[k]:
            out[k] = int(preferred[k])
            events.append(Event("branch", names[k], f"{names[k]} pursues branch {out[k]}"
                                " (first task of the shortest tour)"))
            continue
        if values.state is None:
            out[k] = 0
            continue
        x = values.state
        rho = obj_terms.task_robustness(x)
        pending = [i for i in range(n) if i != k and satisfied[i] is None
                   and windows[i][1] >= windows[k][1]]
        nxt = min(pending, key=lambda i: windows[i][1]) if pending else None
        reach = ([route_distance(k, j, x) for j in range(len(rows))]
                 if route_distance is not None else [])
        # geodesic when every branch has a route and one at least can be reached
        geodesic = bool(reach) and all(d is not None for d in reach) and any(
            np.isfinite(d) for d in reach)
        costs = []
        for j, i in enumerate(rows):
            if j in left[k]:
                costs.append(np.inf)
                continue
            cost = float(reach[j]) if geodesic else max(0.0, -float(rho[i]))
            if nxt is not None and np.isfinite(cost):
                point = best_point(i, x)
                cost += max(0.0, -float(ev_terms.task_robustness(point)[nxt]))
            costs.append(cost)
        # the first branch not abandoned on a tie (all unreachable: inf everywhere)
        out[k] = min((j for j in range(len(rows)) if j not in left[k]),
                     key=lambda j: costs[j])
        kind = "geodesic" if geodesic else "predicted"
        events.append(Event("branch", names[k], f"{names[k]} pursues branch {out[k]}"
                            f" ({kind} distances " + ", ".join(f"{c:.2f}" for c in costs)
                            + ")"))
    return tuple(out), tuple(left)
