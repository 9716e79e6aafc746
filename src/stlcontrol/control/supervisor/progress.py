"""Progress rule: which Eventually tasks are met, committed or visited at t.

Per task, in decomposition order:

* a plain task is met at the first sample inside its window with rho >= 0;
* a reach-and-stay task commits its dwell (:mod:`.dwell`), unless it belongs to a branch
  not chosen (``excluded``);
* a recurrence task records a visit and moves its window, or completes its chain
  (:mod:`.recurrence`).
"""

from __future__ import annotations

from .context import Context
from .dwell import branch_values, commit_dwell
from .events import Event
from .recurrence import next_recurrence_window


def progress_step(ctx: Context, satisfied_at, windows, commitments, visits, values, t: float,
                  excluded):
    """(satisfied, windows, commitments, visits, events) after the step at t."""
    tasks_e = ctx.decomposition.eventually
    tol, cfg = ctx.config.time_tol, ctx.config
    sat, win, com, vis = list(satisfied_at), list(windows), list(commitments), list(visits)
    events: list[Event] = []
    for k, task in enumerate(tasks_e):
        if sat[k] is not None:
            continue
        a, b = win[k]
        inside = a - tol <= t <= b + tol
        if task.dwell > 0:
            if not inside or excluded[k]:
                continue
            vals = branch_values(k, task, ctx.graph.stay_rows[k], values.barrier,
                                 values.eventually[k], ctx.eta)
            c = commit_dwell(task, t, vals, cfg.commit_margin, tol)
            if c is not None:
                sat[k], com[k] = float(t), c
                events.append(Event("commit", task.name, f"{task.name} committed to"
                                    f" branch {c.branch}: G[{c.start:g}, {c.end:g}]", c.end))
        elif task.recur is not None:
            if inside and values.eventually[k] >= 0:
                vis[k] = vis[k] + (float(t),)
                nxt = next_recurrence_window(task, t, ctx.dt, tol)
                if nxt is None:
                    sat[k] = float(t)
                    events.append(Event("chain", task.name,
                                        f"{task.name} chain complete at {t:g} s"))
                else:
                    win[k] = nxt
                    events.append(Event("visit", task.name, f"{task.name} visit"
                                        f" {len(vis[k])} at {t:g} s, next window"
                                        f" [{nxt[0]:g}, {nxt[1]:g}]"))
        elif inside and values.eventually[k] >= 0:
            sat[k] = float(t)
    return tuple(sat), tuple(win), tuple(com), tuple(vis), events
