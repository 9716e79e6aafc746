"""Up-front checks of a problem, before any step is solved.

:func:`precheck` looks at the start and the tasks and returns the :class:`Finding` s that
say the run will likely fail, each naming the task and the numbers:

* **start in violation**: an Always task already due at the start (``a <= t0``) whose
  predicate is false at ``x0`` (``h < 0``), e.g. a start inside an obstacle;
* **deadline out of reach**: an Eventually task whose predicates read position states only,
  whose straight-line distance at the start (``-rho(x0)``, a lower bound of the Euclidean
  distance to the region for discs, boxes and half-planes) takes longer to cover at full input
  than its deadline leaves: ``T_need > b - t0``, with ``T_need = d / v`` when the input sets
  the velocity, and otherwise the time to cover ``d`` accelerating all the way from the
  start's speed ``v0`` (``v0 T + a T^2 / 2 = d``, no braking) (``v``, ``a`` the largest over
  the input box, from :func:`~stlcontrol.control.scales.travel_scales`). ``T_need`` is a
  lower bound of the time any controller needs, so the finding is sound: such a task cannot
  be met. Tasks pursued one
  after another are checked one at a time from the start, which misses a chain that is too
  slow only in total.

:func:`warn_findings` turns them into :class:`~stlcontrol.errors.FeasibilityWarning` s, or,
with ``strict``, raises :class:`~stlcontrol.errors.PrecheckError` listing them.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from ..errors import FeasibilityWarning, PrecheckError
from .scales import travel_scales
from .terms import build_terms

#: Tolerance on times (windows are compared with the start time).
_TOL = 1e-9


@dataclass(frozen=True)
class Finding:
    """One up-front finding: its ``kind`` (``"start_violation"`` or ``"deadline"``), the
    task's name, and the sentence that says what and by how much."""

    kind: str
    task: str
    message: str

    def __str__(self) -> str:
        return self.message


def _position_only(task, system) -> bool:
    names = set(getattr(system, "position_names", ()) or ())
    aliases = {k for k, v in (getattr(system, "aliases", None) or {}).items()
               if set(v) <= names}
    if not names:
        return False
    return all(p.signals() <= names | aliases for p in task.predicates)


def least_time(distance: float, speed: float, accel: float, v0: float) -> float:
    """Least time to cover ``distance``: at ``speed`` when the input sets the velocity, else
    accelerating at ``accel`` from the speed ``v0`` (nan when neither scale is known)."""
    if not distance > 0:
        return 0.0
    if np.isfinite(speed) and speed > 0:
        return float(distance / speed)
    if np.isfinite(accel) and accel > 0:
        return float((-v0 + np.sqrt(v0 * v0 + 2.0 * accel * distance)) / accel)
    return float("nan")


def travel_phrase(speed: float, accel: float, v0: float) -> str:
    """How :func:`least_time` covered the distance, for messages (same units as given)."""
    if np.isfinite(speed) and speed > 0:
        return f"at the largest speed {speed:.4g}"
    return f"at the largest acceleration {accel:.4g} from speed {v0:.4g}"


def drift_speed(system, x0: np.ndarray) -> float:
    """Speed of the position states at x0 with zero input (the drift's position part)."""
    names = tuple(getattr(system, "position_names", ()) or ())
    if not names:
        return 0.0
    idx = [list(system.state_names).index(n) for n in names]
    f = np.asarray(system.f_numeric(x0), float).ravel()
    return float(np.linalg.norm(f[idx]))


def precheck(system, decomposition, x0, t0: float = 0.0) -> list[Finding]:
    """The findings of the module's checks for ``system`` started at ``x0`` at ``t0``."""
    x0 = np.asarray(x0, float)
    out: list[Finding] = []
    due = tuple(t for t in decomposition.always if t.a <= t0 + _TOL <= t.b + 2 * _TOL)
    if due:
        terms = build_terms(due, system, "precheck_always")
        h = terms.rho_values(x0)
        for j, value in enumerate(h):
            if value < 0:
                i = int(terms.task_of_term[j])
                task = terms.tasks[i]
                k = j - int(np.flatnonzero(terms.task_of_term == i)[0])
                out.append(Finding("start_violation", task.name,
                                   f"the start violates Always task {task.name!r}: predicate"
                                   f" `{task.predicates[k]}` is {value:.4g} < 0 at x0 ="
                                   f" {x0.tolist()} (t = {t0:g} s, inside its window"
                                   f" [{task.a:g}, {task.b:g}])"))
    tasks = tuple(t for t in decomposition.eventually if _position_only(t, system))
    if tasks:
        rho = build_terms(tasks, system, "precheck_eventually").task_robustness(x0)
        speed, accel = travel_scales(system, x0)
        v0 = drift_speed(system, x0)
        for task, r in zip(tasks, rho, strict=True):
            distance = max(0.0, -float(r))
            need = least_time(distance, speed, accel, v0)
            left = task.b - t0
            if np.isfinite(need) and need > left + _TOL:
                how = travel_phrase(speed, accel, v0)
                out.append(Finding("deadline", task.name,
                                   f"Eventually task {task.name!r} is {distance:.4g} away at"
                                   f" the start: covering it {how} takes at least"
                                   f" {need:.4g} s, but its deadline leaves {left:.4g} s"))
    return out


def warn_findings(findings, strict: bool = False, stacklevel: int = 2) -> None:
    """Warn about each finding (:class:`FeasibilityWarning`), or raise them all together
    (:class:`PrecheckError`) when ``strict``."""
    findings = list(findings)
    if strict and findings:
        raise PrecheckError("up-front checks failed:\n" + "\n".join(f"  - {f}" for f in findings))
    for f in findings:
        warnings.warn(str(f), FeasibilityWarning, stacklevel=stacklevel)
