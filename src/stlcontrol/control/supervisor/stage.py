"""Ramp rule and stage data: when each barrier row is switched on, its gamma ramp, and the
masks the per-step program takes.

* An Always task ``G[a, b]`` is switched on at ``a - lead`` (ramp from
  :func:`~stlcontrol.control.gamma.design_ramp`); an Eventually task given to the barrier
  rows (CBF-only) when it becomes active (the method's
  :class:`~stlcontrol.control.methods.EventuallyRamp`); a stay task when its dwell is
  committed (constant gamma ``stay_margin``, below the ``commit_margin`` the branch had).
* A row is on at stage time ``tk`` while ``tk`` is in its window: ``[-inf, b]`` for an
  Always task (the left half of an exact Until only up to when its right half was met),
  the dwell ``[t*, t* + dwell]`` for a stay task; an Eventually row only while its task is
  pursued.
* The objective: the rows of pursued Eventually tasks (of a choice only the chosen
  branch's pseudo-task), and of Always tasks given to the objective (robustness method)
  while t is in ``[a, b]``.
* A task of a branch not chosen has no ramp (it is designed anew when the branch is
  chosen), no barrier row and no objective row.
"""

from __future__ import annotations

import numpy as np

from ...errors import ControllerError
from ..gamma import Ramp, design_ramp
from .context import Context
from .until import left_end, row_on


def ramps_step(ctx: Context, ramps, values, t: float, active, commitments, bar_off):
    """New ramps at t and the barrier tasks switched on: (ramps, [task index, ...]).

    ``bar_off[i]``: barrier task i belongs to a branch not chosen.
    """
    d, tol = ctx.design, ctx.config.time_tol
    terms, graph = ctx.cbf_terms, ctx.graph
    out = [None if bar_off[int(i)] else r for i, r in zip(terms.task_of_term, ramps,
                                                          strict=True)]
    switched = []
    for j, i in enumerate(terms.task_of_term):  # Always tasks due at t
        task = terms.tasks[i]
        if (bar_off[int(i)] or task.kind != "always" or task.origin == "stay"
                or out[j] is not None or t < task.a - d.lead - tol):
            continue
        out[j] = design_ramp(float(values.barrier[j]), t, task.a, d.margin, d.relax,
                             d.min_ramp)
        switched.append(int(i))
    rule = ctx.method.eventually_ramp
    for j, i in enumerate(terms.task_of_term):  # Eventually tasks that became active
        k = graph.bar_ev[i]
        if k is None or out[j] is not None or not active[k]:
            continue
        if rule is None:  # Method validates this; kept as a guard for hand-made methods
            raise ControllerError(f"method {ctx.method.name!r} puts Eventually tasks in"
                                  " barrier rows but has no eventually_ramp rule")
        out[j] = rule.ramp(float(values.barrier[j]), t, terms.tasks[i], d)
        switched.append(int(i))
    margin = ctx.config.stay_margin
    for j, i in enumerate(terms.task_of_term):  # stay tasks of a committed branch
        key = graph.bar_stay[i]
        if key is None or out[j] is not None:
            continue
        c = commitments[key[0]]
        if c is not None and c.branch == key[1]:
            out[j] = Ramp(margin, margin, float(t), float(t))
    return tuple(out), switched


def objective_mask(ctx: Context, active, t: float, branch, obj_off) -> np.ndarray:
    """Per objective term 0/1 (see the module docstring)."""
    tol, graph = ctx.config.time_tol, ctx.graph
    flags = []
    for i, task in enumerate(ctx.obj_terms.tasks):
        rel, k = graph.obj_branch[i], graph.obj_ev[i]
        if obj_off[i]:
            flags.append(False)
        elif rel is not None:  # only the chosen branch of a pursued choice pulls
            kk, j = rel
            flags.append(bool(active[kk]) and branch is not None and branch[kk] == j)
        elif k is not None:
            flags.append(bool(active[k]))
        else:  # an Always task in the objective counts while t is in its window
            flags.append(task.a - tol <= t <= task.b + tol)
    return ctx.obj_terms.term_mask(np.array(flags, dtype=bool))


def stage_data(ctx: Context, ramps, t: float, active, commitments, satisfied, bar_off):
    """gamma derivatives (3, n_terms, N + 1) and the barrier mask (n_terms, N + 1)."""
    N, n_c, tol, graph = ctx.horizon, ctx.cbf_terms.n_terms, ctx.config.time_tol, ctx.graph
    G = np.zeros((3, n_c, N + 1))
    M = np.zeros((n_c, N + 1))
    for j, i in enumerate(ctx.cbf_terms.task_of_term):
        task = ctx.cbf_terms.tasks[i]
        k_ev = graph.bar_ev[i]
        on_now = k_ev is None or bool(active[k_ev])
        if bar_off[int(i)] or not on_now or ramps[j] is None:
            continue  # not switched on (yet), no longer pursued, or a branch not chosen
        start, end = -np.inf, task.b
        stay = graph.bar_stay[i]
        if stay is not None:
            c = commitments[stay[0]]
            if c is None or c.branch != stay[1]:
                continue
            start, end = c.start, c.end
        k_until = graph.bar_until[i]
        if k_until is not None:
            end = left_end(end, satisfied[k_until], ctx.exact_until)
        for k in range(N + 1):
            tk = t + k * ctx.step_dt
            G[:, j, k] = ramps[j].derivatives(tk)
            M[j, k] = 1.0 if row_on(tk, start, end, tol) else 0.0
    return G, M
