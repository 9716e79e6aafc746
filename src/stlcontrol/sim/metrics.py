"""The numbers of the paper's Table I, measured on a simulated trajectory.

All of them are measured from the states, with the semantics module, never taken from what a
controller believed: a task counts as satisfied only if the sampled trajectory satisfies it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..errors import FragmentError
from ..stl.ast import Always, Eventually, Formula, Until, conjuncts
from ..stl.decompose import decompose
from ..stl.semantics import observable_robustness, robustness, satisfaction, satisfied


@dataclass(frozen=True)
class TaskTime:
    """When an Eventually task (or the Eventually half of an Until) was met.

    ``satisfied_at``: first sample time in the window [a, b] with rho(psi) >= 0, or None.
    ``first_entry``: first sample time at all with rho(psi) >= 0 (entry into the region).
    """

    window: tuple[float, float]
    satisfied_at: float | None
    first_entry: float | None


@dataclass(frozen=True)
class Metrics:
    """Table I numbers. ``satisfied`` and ``violating_samples`` use the run's Until semantics
    (``until``); ``robustness`` has both. ``covers_horizon`` is False when the run is shorter
    than the spec's horizon (then empty windows make G vacuously true: undecided)."""

    satisfied: bool
    until: str
    covers_horizon: bool
    robustness: dict
    violating_samples: int
    violating_time_s: float
    distance: float
    task_times: dict
    solve_time_ms: dict
    solver_failures: int
    solver_retries: int
    max_slack: float
    total_time_s: float

    def to_dict(self) -> dict:
        d = asdict(self)
        d["task_times"] = {k: asdict(v) if isinstance(v, TaskTime) else v
                           for k, v in self.task_times.items()}
        return d


def _index_window(a: float, b: float, dt: float, n: int) -> tuple[int, int]:
    lo = int(round(a / dt))
    hi = min(int(round(b / dt)), n - 1)
    return lo, hi


def violation_mask(phi: Formula, trace, dt: float, until: str = "standard") -> np.ndarray:
    """Per sample: is some active Always constraint of the original formula violated?

    ``G[a,b] psi``: samples in [a, b] where psi is false. ``psi1 U[a,b] psi2``: samples where
    psi1 is false between the start of its window (0 for the standard semantics, a for the
    paper's) and the first time t' in [a, b] that psi2 holds (b when it never does). Other
    conjuncts (and conjuncts that are not top-level G or U) contribute nothing. A sample
    that violates two conjuncts counts once.
    """
    n = len(next(iter(trace.values())))
    bad = np.zeros(n, dtype=bool)
    for c in conjuncts(phi):
        if isinstance(c, Always):
            ok = satisfaction(c.operand, trace, dt)
            lo, hi = _index_window(c.a, c.b, dt, n)
            bad[lo:hi + 1] |= ~ok[lo:hi + 1]
        elif isinstance(c, Until):
            left = satisfaction(c.left, trace, dt)
            right = satisfaction(c.right, trace, dt)
            lo, hi = _index_window(c.a, c.b, dt, n)
            hits = np.flatnonzero(right[lo:hi + 1])
            end = lo + int(hits[0]) if hits.size else hi
            start = 0 if until == "standard" else lo
            bad[start:end + 1] |= ~left[start:end + 1]
    return bad


def violating_samples(phi: Formula, trace, dt: float, until: str = "standard") -> int:
    """Number of samples flagged by :func:`violation_mask`."""
    return int(np.sum(violation_mask(phi, trace, dt, until)))


def observable_score(phi: Formula, trace, dt: float) -> float:
    """The paper's rho_o turned into one number (its Section IV-B judgement).

    The paper calls ``F[a,b] phi`` satisfied when rho_o > 0 at some t' in [a, b], ``G`` when
    rho_o > 0 at every t', and ``U`` when rho_o(U) = min(rho_o(phi2), rho_o(phi1)) > 0 at some
    t'. The score is the min over top-level conjuncts of max (F, U) or min (G) of rho_o over
    the window, so score > 0 exactly when the paper would call every conjunct satisfied.
    """
    n = len(next(iter(trace.values())))
    scores = []
    for c in conjuncts(phi):
        ro = observable_robustness(c, trace, dt)
        if isinstance(c, Eventually | Until | Always):
            lo, hi = _index_window(c.a, c.b, dt, n)
            seg = ro[lo:hi + 1]
            if seg.size == 0:
                scores.append(-np.inf if not isinstance(c, Always) else np.inf)
            else:
                scores.append(float(seg.min() if isinstance(c, Always) else seg.max()))
        else:
            scores.append(float(ro[0]))
    return float(min(scores))


def task_times(phi: Formula, trace, dt: float, until: str = "standard"
               ) -> dict[str, TaskTime]:
    """Satisfaction and first-entry time of every Eventually task of the decomposition."""
    dec = decompose(phi, until)
    n = len(next(iter(trace.values())))
    times = np.arange(n) * dt
    out: dict[str, TaskTime] = {}
    for task in dec.eventually:
        rho = robustness(task.psi, trace, dt)
        lo, hi = _index_window(task.a, task.b, dt, n)
        inside = np.flatnonzero(rho[lo:hi + 1] >= 0)
        anywhere = np.flatnonzero(rho >= 0)
        out[task.name] = TaskTime(
            (task.a, task.b),
            round(float(times[lo + inside[0]]), 9) if inside.size else None,
            round(float(times[anywhere[0]]), 9) if anywhere.size else None,
        )
    return out


def path_length(positions: np.ndarray) -> float:
    """Sum of the Euclidean lengths of the sampled path's segments."""
    if positions.shape[0] < 2:
        return 0.0
    return float(np.sum(np.linalg.norm(np.diff(positions, axis=0), axis=1)))


def solve_time_summary(seconds: np.ndarray) -> dict:
    ms = np.asarray(seconds, float) * 1e3
    if ms.size == 0:
        return {"median": float("nan"), "p99": float("nan"), "max": float("nan"), "total": 0.0}
    return {
        "median": float(np.median(ms)),
        "p99": float(np.percentile(ms, 99)),
        "max": float(ms.max()),
        "total": float(ms.sum()),
    }


def compute_metrics(result) -> Metrics:
    """All metrics of a :class:`~stlcontrol.sim.result.SimulationResult`."""
    trace = result.trace()
    dt = result.dt
    phi = result.spec
    until = result.until
    rho_std = float(robustness(phi, trace, dt, until="standard")[0])
    rho_paper = float(robustness(phi, trace, dt, until="paper")[0])
    viol = violating_samples(phi, trace, dt, until)
    try:
        times = task_times(phi, trace, dt, until)
    except FragmentError:  # outside the fragment: no task times (other errors propagate)
        times = {}
    pos = result.positions()
    steps = result.steps
    return Metrics(
        satisfied=bool(satisfied(phi, trace, dt, until=until)),
        until=until,
        covers_horizon=bool(result.times[-1] + 1e-9 >= phi.horizon),
        robustness={
            "standard": rho_std,
            "paper": rho_paper,
            "observable": observable_score(phi, trace, dt),
        },
        violating_samples=viol,
        violating_time_s=viol * dt,
        distance=path_length(pos) if pos is not None else float("nan"),
        task_times=times,
        solve_time_ms=solve_time_summary(np.array([s.solve_time_s for s in steps])),
        solver_failures=int(sum(not s.success for s in steps)),
        solver_retries=int(sum(bool(getattr(s, "retry_reason", None)) for s in steps)),
        max_slack=float(max((s.slack for s in steps), default=0.0)),
        total_time_s=float(result.wall_time_s + result.setup_time_s),
    )
