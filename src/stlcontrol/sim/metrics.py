"""The numbers of the paper's Table I, measured on a simulated trajectory.

All of them are measured from the states, with the semantics module, never taken from what a
controller believed: a task counts as satisfied only if the sampled trajectory satisfies it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..errors import FragmentError
from ..stl.ast import Always, And, Eventually, Formula, Or, Until, conjuncts
from ..stl.decompose import decompose
from ..stl.nnf import normalise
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
    than the spec's horizon (then empty windows make G vacuously true: undecided).

    ``violating_samples`` counts the samples at which an Always obligation the run had to
    keep is violated (a sample counts once however many it violates), on the negation normal
    form of the spec at t = 0, from these rules (``[t+a, t+b]`` clipped to the run):

    * ``G[a,b] psi`` (psi Boolean): the samples of ``[t+a, t+b]`` where psi is false. With a
      temporal psi, at each sample s of the window where psi is false: psi's own violated
      samples at s, or s itself when psi has none there. So ``G[a,b] G[c,d] p`` counts the
      samples of ``[a+c, b+d]`` where p fails, and a recurrence ``G[a,b] F[c,d] p`` the
      samples t of ``[a, b]`` where no sample of ``[t+c, t+d]`` has p.
    * ``psi1 U[a,b] psi2``: psi1 (read as the G above) on ``[t, t']`` (the paper's Until:
      ``[t+a, t']``), t' the first sample of ``[t+a, t+b]`` where psi2 holds, else the entry
      of psi2's dwell (next rule) when psi2 is ``G[c,d] q``, else ``t+b``; plus psi2's own
      obligations at t'.
    * ``F[a,b] phi`` with an Always in phi: phi's obligations at the first sample of
      ``[t+a, t+b]`` where phi holds. When none does and phi is a dwell ``G[c,d] p`` (or a
      disjunction of dwells, reach and stay): the dwell actually entered, that is the first
      s in ``[t+a, t+b]`` with p at ``s+c`` (the first such branch), and the samples of
      ``[s+c, s+d]`` where p fails. No entry: nothing (the Eventually part failed).
    * A disjunction with temporal operands (a choice between tasks): the obligations of the
      first operand the run satisfies, else of the operand with the largest robustness.
    * ``&``: every operand's; Eventually and Boolean formulas keep no Always.

    A satisfied spec therefore has 0 violating samples. ``violations_by_task`` gives the
    count of every task of the decomposition that keeps an Always (task name, as
    :func:`~stlcontrol.stl.decompose.decompose` names them, -> samples; tasks of a branch the
    run is not judged by are 0); empty outside the fragment.
    """

    satisfied: bool
    until: str
    covers_horizon: bool
    robustness: dict
    violating_samples: int
    violating_time_s: float
    violations_by_task: dict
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


def _temporal(node: Formula) -> bool:
    return any(isinstance(n, Eventually | Always | Until) for n in node.walk())


class _Kept:
    """The violated samples of the Always obligations a run had to keep (rules in
    :class:`Metrics`), on one trace; satisfaction and robustness arrays computed once per
    node."""

    def __init__(self, trace, dt: float, until: str):
        self.trace, self.dt, self.until = trace, dt, until
        self.n = len(next(iter(trace.values())))
        self._cache: dict[tuple[int, str], tuple[Formula, np.ndarray]] = {}

    def _arr(self, node: Formula, what: str) -> np.ndarray:
        hit = self._cache.get((id(node), what))
        if hit is None:
            fn = satisfaction if what == "sat" else robustness
            hit = (node, fn(node, self.trace, self.dt, until=self.until))
            self._cache[(id(node), what)] = hit  # the node is kept: its id stays unique
        return hit[1]

    def sat(self, node: Formula) -> np.ndarray:
        return self._arr(node, "sat")

    def window(self, t: int, a: float, b: float) -> tuple[int, int]:
        """Sample indices [t + a, t + b] clipped to the trace (lo > hi when empty)."""
        return t + int(round(a / self.dt)), min(t + int(round(b / self.dt)), self.n - 1)

    def zeros(self) -> np.ndarray:
        return np.zeros(self.n, dtype=bool)

    def mask(self, node: Formula, t: int) -> np.ndarray:
        """Violated samples of the Always obligations of ``node`` evaluated at sample ``t``."""
        if not _temporal(node):
            return self.zeros()
        if isinstance(node, And):
            out = self.zeros()
            for c in node.operands:
                out |= self.mask(c, t)
            return out
        if isinstance(node, Or):
            return self.mask(self.branch(node, t), t)
        if isinstance(node, Always):
            return self.over(node.operand, *self.window(t, node.a, node.b))
        if isinstance(node, Eventually):
            lo, hi = self.window(t, node.a, node.b)
            hits = np.flatnonzero(self.sat(node.operand)[lo:hi + 1] if lo <= hi else [])
            if hits.size:
                return self.mask(node.operand, lo + int(hits[0]))
            entered = self.entry(node.operand, lo, hi)
            return self.mask(entered[1], entered[0]) if entered else self.zeros()
        if isinstance(node, Until):
            left, right = self.until_parts(node, t)
            return left | right
        return self.zeros()  # a negated Until (no Always to name)

    def over(self, op: Formula, lo: int, hi: int) -> np.ndarray:
        """An Always of ``op`` on samples [lo, hi]: where ``op`` fails, the violated samples of
        ``op``'s own Always obligations, or the sample itself when ``op`` has none there."""
        out = self.zeros()
        if lo > hi:
            return out
        fails = ~self.sat(op)[lo:hi + 1]
        if not _temporal(op):
            out[lo:hi + 1] = fails
            return out
        for s in lo + np.flatnonzero(fails):
            inner = self.mask(op, int(s))
            if inner.any():
                out |= inner
            else:
                out[s] = True
        return out

    def branch(self, node: Or, t: int) -> Formula:
        """The operand a disjunction is judged by at ``t``: the first satisfied, else the one
        with the largest robustness (the first of equals)."""
        for c in node.operands:
            if self.sat(c)[t]:
                return c
        return node.operands[int(np.argmax([self._arr(c, "rho")[t] for c in node.operands]))]

    def entered(self, node: Formula, lo: int, hi: int) -> np.ndarray:
        """Per sample s in [lo, hi]: does a dwell ``G[c,d] p`` of ``node`` start there (p holds
        at s + c)? Defined for such a G and a disjunction of them; False otherwise."""
        out = np.zeros(max(hi - lo + 1, 0), dtype=bool)
        if isinstance(node, Always) and not _temporal(node.operand) and lo <= hi:
            k = int(round(node.a / self.dt))
            p = self.sat(node.operand)
            idx = np.arange(lo, hi + 1) + k
            ok = idx < self.n
            out[ok] = p[idx[ok]]
        elif isinstance(node, Or):
            for c in node.operands:
                out |= self.entered(c, lo, hi)
        return out

    def entry(self, node: Formula, lo: int, hi: int) -> tuple[int, Formula] | None:
        """The first dwell entered in [lo, hi] (sample, the G entered), or None."""
        first = np.flatnonzero(self.entered(node, lo, hi))
        if not first.size:
            return None
        s = lo + int(first[0])
        if isinstance(node, Or):
            for c in node.operands:
                hit = self.entry(c, s, s)
                if hit:
                    return hit
        return s, node

    def until_parts(self, node: Until, t: int) -> tuple[np.ndarray, np.ndarray]:
        """(left, right) violated samples of ``left U[a,b] right`` at ``t``: the left operand
        is kept from t (the paper's Until: t + a) to the first t' in [t + a, t + b] where the
        right operand holds (the entered dwell's start for a right operand G[c,d] p that is
        never kept in full; t + b when neither); the right operand's own obligations at t'."""
        lo, hi = self.window(t, node.a, node.b)
        hits = np.flatnonzero(self.sat(node.right)[lo:hi + 1] if lo <= hi else [])
        right = self.zeros()
        if hits.size:
            end = lo + int(hits[0])
            right = self.mask(node.right, end)
        else:
            entered = self.entry(node.right, lo, hi)
            end = entered[0] if entered else hi
            if entered:
                right = self.mask(entered[1], entered[0])
        start = t if self.until == "standard" else lo
        return self.over(node.left, start, end), right


def violation_mask(phi: Formula, trace, dt: float, until: str = "standard") -> np.ndarray:
    """Per sample: is an Always obligation the run had to keep violated there?

    The rules are those of :class:`Metrics` (``violating_samples``), applied to the negation
    normal form of ``phi`` at t = 0. A sample that violates two obligations counts once.
    """
    return _Kept(trace, dt, until).mask(normalise(phi), 0)


def violating_samples(phi: Formula, trace, dt: float, until: str = "standard") -> int:
    """Number of samples flagged by :func:`violation_mask`."""
    return int(np.sum(violation_mask(phi, trace, dt, until)))


def violations_by_task(phi: Formula, trace, dt: float, until: str = "standard"
                       ) -> dict[str, int]:
    """Violated samples of every task of the decomposition that keeps an Always (Always
    tasks, the Always half of an Until, reach-and-stay and recurrence tasks), by task name.

    A task of a choice counts only in the branch the run is judged by (:class:`Metrics`); the
    other branches' tasks are 0. Raises :class:`~stlcontrol.errors.FragmentError` outside the
    fragment.
    """
    return {name: int(m.sum()) for name, m in _task_masks(phi, trace, dt, until).items()}


def _task_masks(phi: Formula, trace, dt: float, until: str) -> dict[str, np.ndarray]:
    dec = decompose(phi, until)
    kept = _Kept(trace, dt, until)
    chosen = {}
    for c in dec.choices:  # a choice's source is the disjunction of its branches
        branches = c.source.children
        pick = kept.branch(Or(branches), 0)
        chosen[c.index] = next(j for j, b in enumerate(branches) if b is pick)
    out: dict[str, np.ndarray] = {}
    for task in dec.tasks:
        if not (task.kind == "always" or task.dwell > 0 or task.recur is not None):
            continue
        if task.choice is not None and chosen[task.choice] != task.branch_of:
            out[task.name] = kept.zeros()
        elif isinstance(task.source, Until):
            left, right = kept.until_parts(task.source, 0)
            out[task.name] = left if task.kind == "always" else right
        else:
            out[task.name] = kept.mask(task.source, 0)
    return out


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
        by_task = violations_by_task(phi, trace, dt, until)
    except FragmentError:  # outside the fragment: no tasks (other errors propagate)
        times, by_task = {}, {}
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
        violations_by_task=by_task,
        distance=path_length(pos) if pos is not None else float("nan"),
        task_times=times,
        solve_time_ms=solve_time_summary(np.array([s.solve_time_s for s in steps])),
        solver_failures=int(sum(not s.success for s in steps)),
        solver_retries=int(sum(bool(getattr(s, "retry_reason", None)) for s in steps)),
        max_slack=float(max((s.slack for s in steps), default=0.0)),
        total_time_s=float(result.wall_time_s + result.setup_time_s),
    )
