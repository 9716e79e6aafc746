"""The relations between tasks, built once: which Eventually task each objective and barrier
row belongs to, its branch, its stay relation, its Until partner.

Task ids are :data:`EvId` values, positions in ``decomposition.eventually`` (the order of every
per-task tuple in :class:`~.records.SupervisorState`). A row's task is found by name (names
are unique in a decomposition); a derived task (a branch pseudo-task, a stay task) names its
Eventually task in :attr:`~stlcontrol.stl.decompose.Task.parent`, an Until half its other half
in :attr:`~stlcontrol.stl.decompose.Task.partner`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NewType

from ...errors import ControllerError

#: Position of an Eventually task in ``decomposition.eventually``.
EvId = NewType("EvId", int)
#: (choice index, branch) of a task of a choice between tasks.
Branch = tuple[int, int]


@dataclass(frozen=True)
class TaskGraph:
    """Every relation the rules need, per row of the objective / barrier task lists.

    Attributes
    ----------
    obj_ev : tuple of (EvId or None)
        Per objective task: its Eventually task (None: an Always task, or a branch
        pseudo-task).
    obj_branch : tuple of ((EvId, int) or None)
        Per objective task: the (Eventually task, branch) of a branch pseudo-task.
    branch_rows : tuple of tuple of int
        Per Eventually task: its branch pseudo-tasks' objective rows, in branch order
        (empty: not a choice).
    bar_ev : tuple of (EvId or None)
        Per barrier task: its Eventually task (CBF-only methods), else None.
    bar_stay : tuple of ((EvId, int) or None)
        Per barrier task: the (reach-and-stay task, branch) a stay task keeps.
    bar_until : tuple of (EvId or None)
        Per barrier task: for the left half of an Until (origin ``until``), the right half.
    stay_rows : tuple of tuple of tuple of int
        Per Eventually task, per branch: the barrier term rows of its stay task.
    choice_ev : tuple of (EvId or None)
        Per choice task (the supervisor's ``choice_tasks``): its Eventually task.
    choice_until : tuple of (EvId or None)
        Per choice task: for an Until's left half, the right half.
    choice_bar_rows : tuple of tuple of int
        Per choice task: the barrier term rows of the same task.
    obj_choice, bar_choice, ev_choice : tuple of ((int, int) or None)
        Per objective / barrier / Eventually task: its (choice, branch), None for a task
        that must always hold.
    """

    obj_ev: tuple[EvId | None, ...]
    obj_branch: tuple[tuple[EvId, int] | None, ...]
    branch_rows: tuple[tuple[int, ...], ...]
    bar_ev: tuple[EvId | None, ...]
    bar_stay: tuple[tuple[EvId, int] | None, ...]
    bar_until: tuple[EvId | None, ...]
    stay_rows: tuple[tuple[tuple[int, ...], ...], ...]
    choice_ev: tuple[EvId | None, ...]
    choice_until: tuple[EvId | None, ...]
    choice_bar_rows: tuple[tuple[int, ...], ...]
    obj_choice: tuple[Branch | None, ...]
    bar_choice: tuple[Branch | None, ...]
    ev_choice: tuple[Branch | None, ...]

    @classmethod
    def build(cls, eventually, obj_tasks, bar_tasks, bar_task_of_term,
              choice_tasks) -> TaskGraph:
        """The relations of one controller's task lists.

        Raises
        ------
        ControllerError
            Two Eventually tasks share a name, or a derived task names an unknown parent.
        """
        ids: dict[str, EvId] = {}
        for k, task in enumerate(eventually):
            if task.name in ids:
                raise ControllerError(f"two Eventually tasks are named {task.name!r}: task"
                                      " names must be unique in a decomposition")
            ids[task.name] = EvId(k)

        def own(task) -> EvId | None:
            if task.kind != "eventually" or task.origin in ("stay", "branch"):
                return None
            return ids.get(task.name)

        def derived(task, origin: str) -> tuple[EvId, int] | None:
            if task.origin != origin:
                return None
            if task.parent not in ids or task.part is None:
                raise ControllerError(f"{origin} task {task.name!r} names parent"
                                      f" {task.parent!r}, which is no Eventually task")
            return ids[task.parent], int(task.part)

        def until_right(task) -> EvId | None:
            if task.kind != "always" or task.origin != "until" or task.partner is None:
                return None
            return ids.get(task.partner)

        def tag(task) -> Branch | None:
            return None if task.choice is None else (task.choice, task.branch_of)

        obj_branch = tuple(derived(t, "branch") for t in obj_tasks)
        rows: list[list[int]] = [[] for _ in eventually]
        pairs = [(r, i) for i, r in enumerate(obj_branch) if r is not None]
        for (k, _), i in sorted(pairs):
            rows[k].append(i)
        bar_stay = tuple(derived(t, "stay") for t in bar_tasks)
        stay: list[dict[int, list[int]]] = [{} for _ in eventually]
        for j, i in enumerate(bar_task_of_term):
            rel = bar_stay[int(i)]
            if rel is not None:
                stay[rel[0]].setdefault(rel[1], []).append(j)
        stay_rows = tuple(tuple(tuple(d.get(b, ())) for b in range(max(d, default=-1) + 1))
                          for d in stay)
        by_name = {t.name: i for i, t in enumerate(bar_tasks)}
        choice_bar_rows = tuple(
            tuple(j for j, i in enumerate(bar_task_of_term) if int(i) == by_name.get(t.name))
            for t in choice_tasks)
        return cls(
            obj_ev=tuple(own(t) for t in obj_tasks),
            obj_branch=obj_branch,
            branch_rows=tuple(tuple(r) for r in rows),
            bar_ev=tuple(own(t) for t in bar_tasks),
            bar_stay=bar_stay,
            bar_until=tuple(until_right(t) for t in bar_tasks),
            stay_rows=stay_rows,
            choice_ev=tuple(own(t) for t in choice_tasks),
            choice_until=tuple(until_right(t) for t in choice_tasks),
            choice_bar_rows=choice_bar_rows,
            obj_choice=tuple(tag(t) for t in obj_tasks),
            bar_choice=tuple(tag(t) for t in bar_tasks),
            ev_choice=tuple(tag(t) for t in eventually),
        )


def stay_tasks(decomposition) -> tuple:
    """The "stay" barrier tasks of the reach-and-stay tasks: one per branch, named
    ``<task>.stay<j>``, kind ``always`` with origin ``stay`` (``parent``: the task, ``part``:
    j); off until the supervisor commits to the branch (their window is the latest the dwell
    can end)."""
    from ...stl.decompose import Task

    out = []
    for task in decomposition.eventually:
        if task.dwell <= 0:
            continue
        branches = task.branches or (task.predicates,)
        for j, preds in enumerate(branches):
            out.append(Task("always", task.a, task.b + task.dwell, tuple(preds),
                            f"{task.name}.stay{j}", "stay", task.source,
                            choice=task.choice, branch_of=task.branch_of,
                            parent=task.name, part=j))
    return tuple(out)


def branch_tasks(task) -> tuple:
    """The objective pseudo-tasks of a choice: one per branch, named ``<task>.branch<j>``
    (origin ``branch``, ``parent``: the task, ``part``: j); empty for any other task.

    A choice is a reach-and-stay choice (``task.branches``) or an Eventually task with one
    disjunction among its conjuncts, ``F[a,b] ((p | q) & r)``: its branches are ``p & r``
    and ``q & r``. The potential then pulls towards one branch at a time (a smooth maximum
    over both pulls towards whichever is nearer, which need not be the one the tour wants,
    and between two equally near ones it pulls towards neither).
    """
    from ...stl.ast import And, Or
    from ...stl.decompose import Task

    if task.kind != "eventually":
        return ()
    branches = task.branches
    if not branches and task.dwell <= 0 and task.recur is None:
        ors = [c for c in task.predicates if isinstance(c, Or)]
        if len(ors) == 1:
            rest = tuple(c for c in task.predicates if c is not ors[0])
            branches = tuple(
                rest + (tuple(d.operands) if isinstance(d, And) else (d,))
                for d in ors[0].operands)
    if not branches:
        return ()
    return tuple(Task("eventually", task.a, task.b, tuple(preds), f"{task.name}.branch{j}",
                      "branch", task.source, choice=task.choice, branch_of=task.branch_of,
                      parent=task.name, part=j)
                 for j, preds in enumerate(branches))
