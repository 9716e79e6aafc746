"""Which solves a control step makes, and which one it keeps: an explicit policy, every
attempt recorded.

The per-step program is non-convex (the barrier rows of a box, the smooth minimum, the L1
slack penalty), so the warm start (the shifted previous plan) can end in a local solution
that fails or leans on slack where another start does not: measured on stlpy's door puzzle,
slack 4.35 from the warm start and 0 from a cold one at the same state. The policy:

1. ``warm``: solve from the shifted previous plan (a cold start at the first step).
2. ``cold``: when the warm attempt failed, or used more than ``retry_slack`` of slack (the
   largest slack plus row violation), solve again from zero inputs. This is a *retry*: the
   step's record says why (``StepInfo.retry_reason``) and the run's ``solver_retries``
   counts it, whether or not the cold attempt was better.
3. ``multi-start``: when the supervisor reports the pursued task stalled
   (``Decision.restart``) and ``multi_start`` is on, solve from every constant input with
   each entry at its lower bound, midpoint or upper bound (3^m guesses).

The attempt kept is the best by :func:`~.backends.rank` (success, least slack, least
objective, each at the plan returned), so a step is never worse for the program than its
warm attempt. The time of every attempt is counted in the step's solve time.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from ..errors import ConfigError
from .backends import SolveResult, rank
from .problem import WarmStart


@dataclass(frozen=True)
class Attempt:
    """One solve of a step: how it was started and what came out (at the returned plan)."""

    start: str  # "warm", "cold" or "multi-start"
    success: bool
    status: str
    iterations: int
    slack: float
    row_violation: float
    objective: float
    solve_time_s: float

    @classmethod
    def of(cls, start: str, result: SolveResult) -> Attempt:
        return cls(start, result.success, result.status, result.iterations, result.slack,
                   result.row_violation, result.objective, result.solve_time_s)

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class AttemptPolicy:
    """The attempts of a step (module docstring).

    Attributes
    ----------
    retry_cold : bool
        Retry a failed or slack-using warm attempt from a cold start.
    retry_slack : float
        Slack (plus row violation) above which a successful warm attempt is retried.
    multi_start : bool
        Solve a stalled step from more constant-input guesses.
    """

    retry_cold: bool = True
    retry_slack: float = 1.0e-3
    multi_start: bool = True

    def __post_init__(self):
        if not (isinstance(self.retry_slack, int | float) and np.isfinite(self.retry_slack)
                and self.retry_slack >= 0):
            raise ConfigError(f"retry_slack must be a number >= 0, got {self.retry_slack!r}")

    def retry_reason(self, first: SolveResult) -> str | None:
        """Why the first attempt is retried (None: it is not)."""
        if not self.retry_cold:
            return None
        if not first.success:
            return f"warm solve failed: {first.status}"
        used = first.slack + first.row_violation
        if used > self.retry_slack:
            return f"warm solve used slack {used:.3g} > retry_slack {self.retry_slack:g}"
        return None

    def run(self, solve: Callable[[WarmStart | None], SolveResult], warm: WarmStart | None,
            restart: bool, guesses: Callable[[], list[WarmStart]]) -> StepSolve:
        """Make the step's attempts; ``solve(start)`` solves from a start (None: cold),
        ``guesses()`` the multi-start starting points."""
        first = solve(warm)
        attempts = [Attempt.of("warm" if warm is not None else "cold", first)]
        results = [first]
        reason = self.retry_reason(first) if warm is not None else None
        if reason is not None:
            cold = solve(None)
            attempts.append(Attempt.of("cold", cold))
            results.append(cold)
        if restart and self.multi_start:
            for start in guesses():
                cand = solve(start)
                attempts.append(Attempt.of("multi-start", cand))
                results.append(cand)
        kept = max(range(len(results)), key=lambda i: (rank(results[i]), -i))
        return StepSolve(results[kept], tuple(attempts), kept, reason)


@dataclass(frozen=True, eq=False)
class StepSolve:
    """The outcome of a step's attempts: the result kept and the record of every attempt."""

    result: SolveResult
    attempts: tuple[Attempt, ...]
    kept: int
    retry_reason: str | None

    @property
    def solve_time_s(self) -> float:
        return float(sum(a.solve_time_s for a in self.attempts))


def constant_input_guesses(problem, lo: np.ndarray, hi: np.ndarray) -> list[WarmStart]:
    """Every constant input with each entry at its lower bound, midpoint or upper bound
    (finite ones only)."""
    levels = [np.unique([l_, 0.5 * (l_ + h_), h_]) for l_, h_ in zip(lo, hi, strict=True)]
    out = []
    for u in itertools.product(*levels):
        U = np.tile(np.asarray(u, float), (problem.N, 1))
        if np.all(np.isfinite(U)):
            out.append(problem.start_from(U))
    return out
