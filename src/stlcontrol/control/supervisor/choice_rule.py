"""Choice rule, applied to the supervisor's tasks: every choice's branch at t from the tasks'
values now (:func:`~.choices.decide`), and which tasks belong to a branch not chosen."""

from __future__ import annotations

import numpy as np

from .choices import ChoiceState, TaskStatus, decide
from .context import Context
from .events import Event


def choice_step(ctx: Context, state, windows, visits, values, t: float):
    """(choices, events): the new :class:`~.choices.ChoiceState` of every choice.

    An Eventually task counts as met when it was met before or is met now (inside its
    window with rho >= 0); a recurrence once visited; a reach-and-stay task once its dwell
    is committed. An Until's left half ends where its right half was met (exact Until).
    """
    dec, graph, cfg = ctx.decomposition, ctx.graph, ctx.config
    if not dec.choices:
        return (), []
    tol = cfg.time_tol
    old = state.choices or tuple(ChoiceState(c.index) for c in dec.choices)
    sat = state.satisfied_at
    rho = choice_values(ctx, values)
    statuses: dict[tuple[int, int], list[TaskStatus]] = {}
    for i, task in enumerate(ctx.choice_tasks):
        if task.kind == "eventually":
            k = graph.choice_ev[i]
            a, b = windows[k]
            now = (task.dwell <= 0 and a - tol <= t <= b + tol
                   and values.eventually[k] >= 0)
            met = sat[k] is not None or bool(visits[k]) or now
            st = TaskStatus("eventually", a, b, float(rho[i]), met)
        else:
            b = task.b
            half = graph.choice_until[i]
            if ctx.exact_until and half is not None and sat[half] is not None:
                b = min(b, sat[half])
            st = TaskStatus("always", task.a, b, float(rho[i]))
        statuses.setdefault((task.choice, task.branch_of), []).append(st)
    out: list[ChoiceState] = []
    events: list[Event] = []
    for c, cs in zip(dec.choices, old, strict=True):
        branches = [statuses.get((c.index, j), []) for j in range(c.n_branches)]
        new, ev_c = decide(cs, branches, t, ctx.dt, cfg.choice_margin, tol)
        out.append(new)
        events.extend(Event("choice", f"choice {c.index}", e) for e in ev_c)
    return tuple(out), events


def choice_values(ctx: Context, values) -> np.ndarray:
    """Robustness of every choice task now (see the supervisor's ``choice_terms``)."""
    if values.choice is not None:
        return np.asarray(values.choice, float)
    graph = ctx.graph
    out = np.zeros(len(ctx.choice_tasks))
    for i in range(len(ctx.choice_tasks)):
        k = graph.choice_ev[i]
        if k is not None:
            out[i] = values.eventually[k]
            continue
        rows = list(graph.choice_bar_rows[i])
        out[i] = float(np.min(np.asarray(values.barrier)[rows])) if rows else 0.0
    return out


def not_chosen(choices, tags) -> list[bool]:
    """Per task (its ``(choice, branch)`` tag, None for a task outside every choice): True
    when it belongs to a branch not chosen."""
    chosen = {c.index: c.chosen for c in choices}
    return [tag is not None and tag[0] in chosen and chosen[tag[0]] != tag[1] for tag in tags]
