"""Deadlock rule: a tangential term along a barrier's level set.

When the pull of the pursued task (the gradient of its smooth robustness over the positions)
points into a barrier that is nearly active (the composed value of the obstacle rows on, gamma
included, below ``tangent_on``), the objective gets a term along the barrier's level set: the
direction is the barrier gradient turned by 90 degrees, the side the one the pull leans to
(counter-clockwise when head-on: cosine >= ``head_on_tie``), kept until the composed value
rises above ``tangent_on + tangent_hysteresis``.

With a route (``guidance = "geodesic"``: the direction from the position to a point further
along the geodesic route to the pursued task, :mod:`stlcontrol.control.guide`):

* where the route is a detour (longer than the straight line: the straight pull is blocked),
  the term's direction is the route's, with weight ``guide_weight``. Where, in addition, the
  pull opposes the route (their cosine below ``FOLLOW_START``), the route *replaces* the
  potential (``TangentOutcome.follows``: the supervisor switches the pursued tasks'
  attraction off). A robustness potential is not a navigation function: behind a wall it
  can pull along the wall away from the wall's end, and added to the route's term it
  cancels it short of the end (a robot parked 0.7 m short of a wall's end, maze-lite). Once
  followed, the route is followed while it is a detour and the pull still leans against it
  (cosine below ``FOLLOW_KEEP``), also away from the barrier (otherwise the attraction
  returns as soon as the robot leaves the wall and pulls it back). Where the pull agrees
  with the route (a mild detour round an obstacle between the robot and the goal) the two
  terms add: the potential keeps the path short;
* elsewhere the term stays along the level set, on the side the route leads along (the
  cosine between the route and the side's direction at least ``ROUTE_TIE`` in magnitude),
  also replacing a side the local rule chose before a route was known, and changed when the
  route clearly leads the other way (cosine below ``-ROUTE_FLIP``).

The local rule cannot know where a side leads (a head-on tie broken counter-clockwise is the
way out in one orientation of a layout only, and next to two barriers the composed level set
mixes them); the route does. Where the route gives no direction (an unreachable target, a
non-planar system) the local rule decides. Stay barriers are left out:
sliding along the boundary of a region the robot must stay in only adds sampling error.
Planar positions only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import SupervisorConfig
from .events import Event

#: Gradients shorter than this give no direction.
NORM_EPS = 1e-9
#: Where the straight line is free, the route chooses the tangential term's side when the
#: cosine between them is at least this in magnitude (a route straight into the barrier
#: says nothing about a side).
ROUTE_TIE = 0.1
#: ... and a side read from the route changes when the cosine with it is below minus this.
ROUTE_FLIP = 0.3
#: On a detour the route is followed alone (the potential off) once the pull's cosine with
#: the route's direction is below FOLLOW_START (the pull has a component against the
#: route), and while it stays below FOLLOW_KEEP (hysteresis: no chatter about 90 degrees).
FOLLOW_START = 0.0
FOLLOW_KEEP = 0.3


@dataclass(frozen=True)
class TangentOutcome:
    """What the deadlock rule decided at one step.

    Attributes
    ----------
    term : (direction, weight) or None
        The tangential term (None: off).
    side : float or None
        The side kept (+1, -1; None: off).
    routed : bool
        Whether the kept side was read from the route.
    follows : bool
        The term follows a detour route, which replaces the pursued tasks' potential.
    """

    term: tuple | None = None
    side: float | None = None
    routed: bool = False
    follows: bool = False


def tangent_step(config: SupervisorConfig, grads, graph, cbf_terms, ev_terms, values, gamma,
                 mask, active, side, target: float, route=None, routed: bool = False,
                 following: bool = False) -> TangentOutcome:
    """The tangential term of this step (:class:`TangentOutcome`).

    ``grads``: the :func:`~stlcontrol.control.geometry.gradient_functions` pair, or None
    (the rule is off). ``route``: None, or a callable ``route(x, on)`` giving the
    :class:`~stlcontrol.control.routes.RouteDirection` at state ``x`` with the barrier tasks
    ``on`` (indices into ``cbf_terms.tasks``), or None where it has none; called at
    each step the term is on or the route is followed. ``side``, ``routed``, ``following``:
    the previous step's outcome (for the same pursued task).
    """
    if grads is None or values.state is None or not active.any():
        return TangentOutcome()
    b_fn, r_fn = grads
    x = values.state
    m0 = _route_mask(graph, cbf_terms, mask)
    if not np.any(m0):
        return TangentOutcome()
    r, g = r_fn(x, ev_terms.term_mask(active))
    r, g = float(r), np.asarray(g).ravel()
    if following:  # keep following while the route is a detour the pull opposes
        found = _route_direction(route, x, cbf_terms, m0)
        if found is not None and found.detour and _opposes(g, found.local, FOLLOW_KEEP):
            return TangentOutcome((found.local, config.guide_weight * max(1.0, target - r)),
                                  1.0 if side is None else side, routed, True)
    b, nb = b_fn(x, gamma[0][:, 0], m0)
    b = float(b)
    n = np.asarray(nb).ravel()
    if b > config.tangent_on + config.tangent_hysteresis:
        return TangentOutcome()
    nn, gn = np.linalg.norm(n), np.linalg.norm(g)
    if b > config.tangent_on or nn < NORM_EPS or gn < NORM_EPS or n @ g >= 0 or n.size != 2:
        return TangentOutcome(None, side, routed)
    n = n / nn
    direction = np.array([-n[1], n[0]])
    weight = config.tangent_weight * max(1.0, target - r)
    found = _route_direction(route, x, cbf_terms, m0)
    if found is not None:
        along = found.local  # the route's direction (a chord that does not cut a bend)
        if found.detour:  # the straight pull is blocked: the route's term
            weight = config.guide_weight * max(1.0, target - r)
            if _opposes(g, found.local, FOLLOW_START):  # followed alone: the potential off
                return TangentOutcome((found.local, weight), 1.0 if side is None else side,
                                      routed, True)
            return TangentOutcome((along, weight), 1.0 if side is None else side, routed)
        # the side the route leads along: chosen when there is none or the kept one came
        # from the local rule (chosen while no route was known, e.g. behind a closed door),
        # changed only when the route clearly leads the other way (a near tie of the two
        # ways round must not make the side chatter)
        cos = float(direction @ along)
        if (side is None or not routed) and abs(cos) > ROUTE_TIE:
            side, routed = (1.0 if cos > 0 else -1.0), True
        elif routed and side is not None and side * cos < -ROUTE_FLIP:
            side = -side
    else:
        routed = False
    if side is None:  # the side the pull leans to; counter-clockwise when head-on
        side = 1.0 if direction @ g / gn >= config.head_on_tie else -1.0
    return TangentOutcome((side * direction, weight), side, routed)


def _opposes(pull: np.ndarray, along: np.ndarray, cos_max: float) -> bool:
    """Whether the pull's cosine with the route's direction is below ``cos_max``."""
    n = float(np.linalg.norm(pull))
    return n >= NORM_EPS and float(pull @ along) / n < cos_max


def _route_mask(graph, cbf_terms, mask) -> np.ndarray:
    """Per barrier term: its mask now (first stage), 0 for a stay barrier."""
    return np.array([0.0 if graph.bar_stay[int(i)] is not None else float(mask[j, 0])
                     for j, i in enumerate(cbf_terms.task_of_term)])


def barriers_on(graph, cbf_terms, mask) -> tuple[int, ...]:
    """The barrier tasks a route keeps out of at this step (the ``on`` of ``route(x, on)``):
    those with a term on in the first stage of ``mask``, stay barriers left out."""
    m0 = _route_mask(graph, cbf_terms, mask)
    return tuple(sorted({int(cbf_terms.task_of_term[j]) for j in np.flatnonzero(m0)}))


def _route_direction(route, x, cbf_terms, m0):
    """The route's :class:`~stlcontrol.control.routes.RouteDirection` at ``x`` with the
    barriers of ``m0`` on, or None."""
    if route is None:
        return None
    on = tuple(sorted({int(cbf_terms.task_of_term[j]) for j in np.flatnonzero(m0)}))
    return route(x, on)


def tangent_events(old_side, side) -> list:
    """A ``tangent_on`` / ``tangent_off`` event when the side changed."""
    if side == old_side:
        return []
    return [Event("tangent_off" if side is None else "tangent_on", "",
                  "tangential term " + ("off" if side is None else f"on, side {side:+g}"))]


def follow_events(was: bool, now: bool) -> list:
    """A ``route_on`` / ``route_off`` event when following a detour route starts or ends."""
    if was == now:
        return []
    return [Event("route_on" if now else "route_off", "",
                  "following the route (the potential off)" if now
                  else "route no longer a detour (the potential back)")]
