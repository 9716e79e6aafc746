"""CasADi building blocks shared by the controllers: predicate terms, smooth minimum, masks.

A *term* is one predicate function h_ij of one task i (a task's conjunction contributes one
term per predicate). Terms of inactive tasks are switched off by adding a large constant
(``OFF``) before the smooth minimum, so one NLP built once serves every activity pattern:
exp(-eta * OFF) underflows to exactly 0 after the shift, which is the same as removing the
term.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from ..errors import ControllerError
from ..stl.decompose import Task
from ..stl.expr import SOLVER_NORM_EPS

#: Offset that switches a term off inside a smooth minimum.
OFF = 1.0e4


def smooth_min_sx(values: ca.SX, eta: float) -> ca.SX:
    """Stable shifted log-sum-exp under-approximation of min (eq. 9).

    ``m - (1/eta) ln sum exp(-eta (v - m))`` with ``m = min(v)``: equal to the paper's form
    for any m, and no term overflows however far the state runs.
    """
    if values.numel() == 1:
        return values
    m = ca.mmin(values)
    return m - ca.log(ca.sum1(ca.exp(-eta * (values - m)))) / eta


@dataclass(frozen=True)
class TermSet:
    """The predicate functions of a list of tasks, flattened into one vector.

    Attributes
    ----------
    tasks : tuple of Task
    task_of_term : numpy int array
        ``task_of_term[j]`` is the index (into ``tasks``) of the task term j belongs to.
    h : casadi.Function
        ``h(x) -> (n_terms, 1)``: every term's value.
    """

    tasks: tuple[Task, ...]
    task_of_term: np.ndarray
    h: ca.Function

    @property
    def n_terms(self) -> int:
        return int(self.task_of_term.size)

    @cached_property
    def _h_buffered(self):
        # Called every step: through a buffer (~1 us) rather than a DM call (~45 us).
        from .codegen import buffered_function

        call, (x_arg,), out, _ = buffered_function(self.h, compile_=False)
        return call, x_arg, out

    def values(self, x: np.ndarray) -> np.ndarray:
        """Every term's value at state x (a new array; the same as ``h(x)``, faster)."""
        call, x_arg, out = self._h_buffered
        x_arg[:] = x
        call()
        return out.copy()

    def task_robustness(self, x: np.ndarray) -> np.ndarray:
        """Robustness of each task's conjunction at state x (min over its terms)."""
        vals = self.values(x)
        out = np.full(len(self.tasks), np.inf)
        for j, i in enumerate(self.task_of_term):
            out[i] = min(out[i], vals[j])
        return out

    def term_mask(self, task_active: np.ndarray) -> np.ndarray:
        """Per-term 0/1 mask from a per-task boolean array."""
        return np.asarray(task_active, dtype=float)[self.task_of_term] if self.n_terms else (
            np.zeros(0)
        )


def build_terms(tasks: tuple[Task, ...], system, name: str) -> TermSet:
    """Compile the predicate functions of ``tasks`` for ``system`` into one CasADi Function."""
    x = ca.SX.sym("x", system.n)
    env = system.signal_env(x)
    exprs = []
    owner = []
    for i, task in enumerate(tasks):
        for h in task.h_exprs:
            unknown = h.signals() - set(env)
            if unknown:
                raise ControllerError(
                    f"task {task.name!r} reads {sorted(unknown)}, which system "
                    f"{system.name!r} does not have; its signals are {sorted(env)}"
                )
            val = h.evaluate(env, "casadi", smooth_norm=SOLVER_NORM_EPS)  # under-approximates h
            exprs.append(ca.SX(val) if not isinstance(val, ca.SX) else val)
            owner.append(i)
    out = ca.vertcat(*exprs) if exprs else ca.SX(0, 1)
    return TermSet(tuple(tasks), np.asarray(owner, dtype=int), ca.Function(name, [x], [out]))
