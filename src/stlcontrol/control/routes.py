"""The supervisor's routes: geodesic guides (:mod:`~.guide`) built on demand, one per
(pursued task, barrier tasks on), and the direction along the route at a state.

A guide is built the first time the supervisor asks for that pair (when a tangential term
is about to choose its side), from the state at that time, and kept: the free space depends
only on which barriers are on. Its cost (a grid of up to ``GuideConfig.max_cells`` nodes and
a fast-marching solve: 0.2 to 2 s on the shipped scenarios, docs/method.md) is paid at most
once per pair. A guide whose target cannot be reached (or that cannot be built: not two
position states) gives no direction, and the supervisor's local rule decides; the reason is
kept in :attr:`RouteGuides.messages`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ControllerError
from .guide import GeodesicGuide, GuideConfig, guide_for_tasks

#: A chord along the route counts as straight when it is at least this fraction of the arc
#: it cuts (an arc of a circle bent through about 90 degrees has a chord of 0.9 times it).
STRAIGHT = 0.9


@dataclass(frozen=True)
class RouteDirection:
    """Where the route leads from a state.

    Attributes
    ----------
    local : (2,) array
        Unit direction from the position to the route's point ``lookahead`` further on, or
        to a nearer point where the route bends within that (:meth:`RouteGuides._chord`): a
        direction that does not cut a wall's end.
    detour : bool
        The route is longer than the straight line
        (:meth:`~.guide.GeodesicGuide.straight_is_free`).
    """

    local: np.ndarray
    detour: bool


class RouteGuides:
    """``route(i, x, on)``: a :class:`RouteDirection` along the geodesic route to Eventually
    task ``i`` with the barrier tasks ``on`` as obstacles from the position of ``x``; None
    where there is no route.

    Parameters
    ----------
    system : ControlAffineSystem
    eventually : sequence of Task
        The decomposition's Eventually tasks (``i`` indexes them).
    barrier_tasks : sequence of Task
        The barrier tasks (``on`` indexes them).
    position_index : sequence of two int
    length : float
        The length scale ``l`` (spec units).
    lookahead : float
        In units of ``l``.
    config : GuideConfig, optional
    branch_targets : mapping, optional
        ``(i, j)`` -> the objective pseudo-task of branch ``j`` of Eventually task ``i``
        (``F (p | q)``): a route with ``branch=j`` leads to that branch only. Without a
        branch the target is task ``i``'s whole set (its nearest branch).
    """

    def __init__(self, system, eventually, barrier_tasks, position_index, length: float,
                 lookahead: float, config: GuideConfig | None = None,
                 branch_targets=None):
        self.system = system
        self.eventually = tuple(eventually)
        self.branch_targets = dict(branch_targets or {})
        self.barrier_tasks = tuple(barrier_tasks)
        self.pos = list(position_index)
        self.length = float(length)
        self.lookahead = float(lookahead) * self.length
        self.config = config
        self.guides: dict[tuple[int, int | None, tuple[int, ...]], GeodesicGuide | None] = {}
        #: One line per guide that gives no direction: the task and the reason.
        self.messages: dict[tuple[int, int | None, tuple[int, ...]], str] = {}

    def guide(self, i: int, x: np.ndarray, on: tuple[int, ...],
              branch: int | None = None) -> GeodesicGuide | None:
        """The guide of task ``i`` (of its branch ``branch``, when it has that branch) with
        barriers ``on`` (built from ``x`` the first time)."""
        if branch is not None and (int(i), int(branch)) not in self.branch_targets:
            branch = None
        key = (int(i), None if branch is None else int(branch), tuple(on))
        if key not in self.guides:
            target = (self.eventually[i] if branch is None
                      else self.branch_targets[(int(i), int(branch))])
            try:
                g = guide_for_tasks(self.system, [self.barrier_tasks[j] for j in on],
                                    target, np.asarray(x, float)[self.pos],
                                    self.length, base_state=x, config=self.config)
            except ControllerError as exc:
                self.guides[key], self.messages[key] = None, str(exc)
            else:
                self.guides[key] = g
                if not g.reachable:
                    self.messages[key] = g.message
        return self.guides[key]

    def distance(self, i: int, x: np.ndarray, on: tuple[int, ...],
                 branch: int | None = None) -> float | None:
        """The geodesic distance (spec units) from the position of ``x`` to task ``i`` (its
        branch ``branch``) with barriers ``on``: inf where the target cannot be reached,
        None where there is no guide (it could not be built)."""
        g = self.guide(i, x, on, branch)
        if g is None:
            return None
        return float(g.distance(np.asarray(x, float)[self.pos])) if g.reachable else math.inf

    def __call__(self, i: int, x: np.ndarray, on: tuple[int, ...],
                 branch: int | None = None) -> RouteDirection | None:
        g = self.guide(i, x, on, branch)
        if g is None or not g.reachable:
            return None
        p = np.asarray(x, float)[self.pos]
        ahead = g.waypoint(p, self.lookahead) - p
        local = self._chord(g, p, ahead)
        n = float(np.linalg.norm(local))
        if n <= 1e-9 * self.length:
            return None
        return RouteDirection(local / n, not g.straight_is_free(p))

    def _chord(self, g: GeodesicGuide, p: np.ndarray, ahead: np.ndarray) -> np.ndarray:
        """From ``p`` to the route's point ``lookahead`` on, or nearer where the route bends
        within that: the lookahead is halved (down to one grid cell) until the chord is at
        least :data:`STRAIGHT` times the arc it cuts (the fall of the geodesic distance
        between its ends). At a wall's end the full chord cuts through the wall (the route
        turns round the end within the lookahead), and a robot that follows it presses on
        the wall; the shorter chord leads along the wall and round the end."""
        here = g.distance(p)
        span, chord = self.lookahead, ahead
        while True:
            arc = here - g.distance(p + chord)
            if span <= g.h or not (arc > 0) or float(np.linalg.norm(chord)) >= STRAIGHT * arc:
                return chord
            span *= 0.5
            chord = g.waypoint(p, span) - p
