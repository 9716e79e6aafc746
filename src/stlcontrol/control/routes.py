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

import numpy as np

from ..errors import ControllerError
from .guide import GeodesicGuide, GuideConfig, guide_for_tasks


class RouteGuides:
    """``route(i, x, on)``: ``(d, detour)`` with ``d`` the unit direction from the position
    of ``x`` to the point ``lookahead`` further along the geodesic route to Eventually task
    ``i`` with the barrier tasks ``on`` as obstacles, and ``detour`` whether the route is
    longer than the straight line (:meth:`~.guide.GeodesicGuide.straight_is_free`); None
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
    """

    def __init__(self, system, eventually, barrier_tasks, position_index, length: float,
                 lookahead: float, config: GuideConfig | None = None):
        self.system = system
        self.eventually = tuple(eventually)
        self.barrier_tasks = tuple(barrier_tasks)
        self.pos = list(position_index)
        self.length = float(length)
        self.lookahead = float(lookahead) * self.length
        self.config = config
        self.guides: dict[tuple[int, tuple[int, ...]], GeodesicGuide | None] = {}
        #: One line per guide that gives no direction: the task and the reason.
        self.messages: dict[tuple[int, tuple[int, ...]], str] = {}

    def guide(self, i: int, x: np.ndarray, on: tuple[int, ...]) -> GeodesicGuide | None:
        """The guide of task ``i`` with barriers ``on`` (built from ``x`` the first time)."""
        key = (int(i), tuple(on))
        if key not in self.guides:
            try:
                g = guide_for_tasks(self.system, [self.barrier_tasks[j] for j in on],
                                    self.eventually[i], np.asarray(x, float)[self.pos],
                                    self.length, base_state=x, config=self.config)
            except ControllerError as exc:
                self.guides[key], self.messages[key] = None, str(exc)
            else:
                self.guides[key] = g
                if not g.reachable:
                    self.messages[key] = g.message
        return self.guides[key]

    def __call__(self, i: int, x: np.ndarray,
                 on: tuple[int, ...]) -> tuple[np.ndarray, bool] | None:
        g = self.guide(i, x, on)
        if g is None or not g.reachable:
            return None
        p = np.asarray(x, float)[self.pos]
        d = g.waypoint(p, self.lookahead) - p
        n = float(np.linalg.norm(d))
        if n <= 1e-9 * self.length:
            return None
        return d / n, not g.straight_is_free(p)
