"""Margin functions gamma(t) of the time-varying CBFs ``b(x, t) = h(x) - gamma(t)``.

The paper leaves gamma unspecified. Lindemann and Dimarogonas (2019) use an exponential that
rises from below h(x0) to a level r. We use a quintic "smootherstep" ramp instead:

    gamma(t) = g0 + (r - g0) s((t - t0) / (t1 - t0)),  s(u) = 6u^5 - 15u^4 + 10u^3,

held at g0 before t0 and at r after t1. s has zero first and second derivatives at both ends,
so gamma is C^2 (a high-order CBF of order 2 needs gamma'' to exist) and gamma'(t0) = 0, which
makes the HOCBF condition psi_1 >= 0 hold at the start whenever b(x0, t0) > 0 and the robot is
at rest. It reaches r exactly at t1 (no asymptote to tune, unlike the exponential).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import ControllerError


@dataclass(frozen=True)
class Ramp:
    """A C^2 ramp from ``g0`` (until ``t0``) to ``r`` (from ``t1`` on)."""

    g0: float
    r: float
    t0: float
    t1: float

    def __post_init__(self):
        if self.t1 < self.t0:
            raise ControllerError(f"ramp end t1={self.t1} is before its start t0={self.t0}")

    def derivatives(self, t: float) -> tuple[float, float, float]:
        """gamma(t), gamma'(t), gamma''(t)."""
        if self.t1 <= self.t0 or t >= self.t1:
            return (self.r, 0.0, 0.0)
        if t <= self.t0:
            return (self.g0, 0.0, 0.0)
        T = self.t1 - self.t0
        u = (t - self.t0) / T
        s = u**3 * (10 - 15 * u + 6 * u * u)
        ds = 30 * u * u * (1 - u) ** 2
        dds = 60 * u * (1 - u) * (1 - 2 * u)
        d = self.r - self.g0
        return (self.g0 + d * s, d * ds / T, d * dds / (T * T))

    def __call__(self, t: float) -> float:
        return self.derivatives(t)[0]


def design_ramp(h0: float, t_start: float, a: float, r: float, relax: float,
                min_duration: float) -> Ramp:
    """The ramp for one predicate ``h`` of an Always task ``G[a, b]``.

    Parameters
    ----------
    h0 : float
        h(x0) at the controller's start time ``t_start``.
    t_start : float
        When the CBF term is switched on (the controller's start, or for a task whose
        interval starts later, ``a - lead``: see :class:`~stlcontrol.control.supervisor.
        CBFDesign`).
    a : float
        Start of the task's interval: gamma must be at ``r`` from ``a`` on.
    r : float
        Required margin (``h >= r`` on [a, b]); 0 enforces the predicate exactly.
    relax : float
        How far below min(h0, r) gamma starts, so that b(x0, t_start) >= relax > 0.
    min_duration : float
        Shortest ramp when the predicate is violated at the start and ``a <= t_start`` (the
        task cannot be met then; the CBF pulls it back as fast as this allows).
    """
    if a <= t_start:
        if h0 >= r:
            return Ramp(r, r, t_start, t_start)
        if h0 >= 0:
            # Holds, but with less than the margin: gamma starts at or below h0 and never
            # below 0, so the predicate itself is kept while the margin is built up.
            return Ramp(max(0.0, h0 - relax), r, t_start, t_start + min_duration)
        return Ramp(h0 - relax, r, t_start, t_start + min_duration)
    return Ramp(min(h0, r) - relax, r, t_start, a)
