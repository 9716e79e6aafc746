"""Diagnostics found on a finished trajectory: stalls of Eventually tasks.

A *stall* is a stretch of time in which the Eventually task being pursued makes no progress
while its deadline approaches (the CBF + potential-field deadlock in front of an obstacle is
the typical cause). Detection is a pure function of the trajectory and the specification:
it reads the decomposition's tasks and the semantics module, never the controller, so every
method's run is diagnosed by the same rule.

The rule (docs/method.md, "Stall detection"), at each sample time t and for each Eventually
task i with window [a, b] and robustness rho_i(t) of its conjunction psi_i:

1. *active*: i is not yet met (no sample in [a, b] up to t with rho_i >= 0), b has not
   passed, and b is the earliest deadline among such tasks (the controllers' rule), and i
   has been active without a break since t_act <= t - W;
2. *no progress*: rho_i(t) - rho_i(t - W) < min_progress, with rho_i(t) < 0;
3. *deadline near*: b - t <= deadline_fraction * (b - t_act);
4. *deadline at risk*: the linear extrapolation rho_i(t) + max(0, progress) / W * (b - t)
   is still below 0 at b.

Consecutive flagged samples of one task form one stall, reported from the start of its first
window (t - W: the time progress stopped) to its last flagged sample.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..errors import STLError


@dataclass(frozen=True)
class StallRule:
    """Parameters of the stall rule (see the module docstring).

    Attributes
    ----------
    window_s : float
        W, the look-back window [s] over which progress is measured.
    min_progress : float
        Least robustness increase over W that counts as progress (robustness units: metres
        for ball predicates of positions).
    deadline_fraction : float
        A stall is reported only in the last ``deadline_fraction`` of the time between the
        task becoming active and its deadline.
    """

    window_s: float = 5.0
    min_progress: float = 0.05
    deadline_fraction: float = 0.5

    def __post_init__(self):
        for name in ("window_s", "min_progress"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (np.isfinite(v) and v > 0):
                raise ValueError(f"StallRule.{name} must be a positive number, got {v!r}")
        f = self.deadline_fraction
        if isinstance(f, bool) or not (np.isfinite(f) and 0 < f <= 1):
            raise ValueError(f"StallRule.deadline_fraction must lie in (0, 1], got {f!r}")


@dataclass(frozen=True)
class Stall:
    """One stall: ``task`` made no progress on [t_start, t_end]; ``rho`` is its robustness
    at t_end (negative: not met)."""

    task: str
    t_start: float
    t_end: float
    rho: float


@dataclass(frozen=True)
class Diagnostics:
    """What :func:`diagnose` found."""

    stalls: tuple[Stall, ...]
    rule: StallRule

    def to_dict(self) -> dict:
        return {"stalls": [asdict(s) for s in self.stalls], "stall_rule": asdict(self.rule)}


def find_stalls(tasks, trace: dict, dt: float, n_samples: int,
                rule: StallRule = StallRule()) -> tuple[Stall, ...]:
    """Stalls of the Eventually ``tasks`` on a sampled trajectory (the rule of the module).

    Parameters
    ----------
    tasks : sequence of Task
        Eventually tasks (from :func:`stlcontrol.stl.decompose.decompose`).
    trace : dict
        Signal name -> samples, as for the semantics.
    dt : float
        Sample time [s].
    n_samples : int
        Number of samples in the trace.
    rule : StallRule
    """
    from ..stl.semantics import robustness

    tasks = [t for t in tasks if t.kind == "eventually"]
    if not tasks or n_samples < 2:
        return ()
    times = np.arange(n_samples) * dt
    rho = np.array([np.asarray(robustness(t.psi, trace, dt), dtype=float)[:n_samples]
                    for t in tasks])
    tol = 1e-9
    a = np.array([t.a for t in tasks])
    b = np.array([t.b for t in tasks])
    # met[i, k]: task i met at some sample <= k inside its window.
    in_window = (times[None, :] >= a[:, None] - tol) & (times[None, :] <= b[:, None] + tol)
    met = np.maximum.accumulate(in_window & (rho >= 0), axis=1)
    live = ~met & (times[None, :] <= b[:, None] + tol)
    first_deadline = np.where(live, b[:, None], np.inf).min(axis=0)
    active = live & (b[:, None] <= first_deadline[None, :] + tol)
    w = max(1, int(round(rule.window_s / dt)))
    stalls: list[Stall] = []
    idx = np.arange(n_samples)
    for i, task in enumerate(tasks):
        act = active[i]
        # Index of the sample where the current run of activity began (t_act).
        run_start = np.maximum.accumulate(np.where(act & ~np.r_[False, act[:-1]], idx, 0))
        back = idx - w
        ok = act & (back >= run_start) & (rho[i] < 0)
        prev = rho[i][np.maximum(back, 0)]
        progress = rho[i] - prev
        remaining = b[i] - times
        extrapolated = rho[i] + np.maximum(progress, 0.0) / (w * dt) * remaining
        flagged = (ok & (progress < rule.min_progress)
                   & (remaining <= rule.deadline_fraction * (b[i] - times[run_start]) + tol)
                   & (extrapolated < 0))
        k = 0
        while k < n_samples:
            if not flagged[k]:
                k += 1
                continue
            j = k
            while j + 1 < n_samples and flagged[j + 1]:
                j += 1
            stalls.append(Stall(task.name, round(float(times[k - w]), 9), round(float(times[j]), 9),
                                float(rho[i, j])))
            k = j + 1
    return tuple(sorted(stalls, key=lambda s: (s.t_start, s.task)))


def diagnose(result, rule: StallRule = StallRule()) -> Diagnostics:
    """Diagnostics of a :class:`~stlcontrol.sim.result.SimulationResult`.

    A spec outside the decomposition's fragment has no tasks, hence no stalls.
    """
    from ..stl.decompose import decompose

    try:
        dec = decompose(result.spec, result.until)
        tasks = _pursued_branches(dec, result.trace(), result.dt)
    except STLError:
        tasks = ()
    stalls = find_stalls(tasks, result.trace(), result.dt, len(result.times), rule)
    return Diagnostics(stalls, rule)


def _pursued_branches(dec, trace: dict, dt: float) -> tuple:
    """The Eventually tasks, without those of a choice's branch that failed on the trace while
    another branch of the same choice holds (a branch not taken is not a stall)."""
    from ..stl.semantics import satisfied

    drop = set()
    for c in dec.choices:
        ok = [all(satisfied(t.formula, trace, dt, until=dec.until)
                  for t in dec.branch_tasks(c.index, j)) for j in range(c.n_branches)]
        if any(ok):
            drop |= {(c.index, j) for j in range(c.n_branches) if not ok[j]}
    return tuple(t for t in dec.eventually if (t.choice, t.branch_of) not in drop)
