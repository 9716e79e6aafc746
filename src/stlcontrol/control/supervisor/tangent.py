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
  the term's direction is the route's, with weight ``guide_weight``;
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


def tangent_step(config: SupervisorConfig, grads, graph, cbf_terms, ev_terms, values, gamma,
                 mask, active, side, target: float, route=None, routed: bool = False):
    """The tangential term (direction, weight) or None, the side kept (None: off), and
    whether the side was read from the route (``routed``: the kept side's).

    ``grads``: the :func:`~stlcontrol.control.geometry.gradient_functions` pair, or None
    (the rule is off). ``route``: None, or a callable ``route(x, on)`` giving the unit
    direction along the route at state ``x`` with the barrier tasks ``on`` (indices into
    ``cbf_terms.tasks``) as obstacles, or None where it has none; called at each step the
    term is on.
    """
    if grads is None or values.state is None or not active.any():
        return None, None, False
    b_fn, r_fn = grads
    x = values.state
    m0 = _route_mask(graph, cbf_terms, mask)
    if not np.any(m0):
        return None, None, False
    b, nb = b_fn(x, gamma[0][:, 0], m0)
    r, g = r_fn(x, ev_terms.term_mask(active))
    b, r = float(b), float(r)
    n, g = np.asarray(nb).ravel(), np.asarray(g).ravel()
    if b > config.tangent_on + config.tangent_hysteresis:
        return None, None, False
    nn, gn = np.linalg.norm(n), np.linalg.norm(g)
    if b > config.tangent_on or nn < NORM_EPS or gn < NORM_EPS or n @ g >= 0 or n.size != 2:
        return None, side, routed
    n = n / nn
    direction = np.array([-n[1], n[0]])
    weight = config.tangent_weight * max(1.0, target - r)
    found = _route_direction(route, x, cbf_terms, m0)
    if found is not None:
        along, detour = found
        if detour:  # the straight pull is blocked: follow the route
            return (along, config.guide_weight * max(1.0, target - r)), (
                1.0 if side is None else side), routed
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
    return (side * direction, weight), side, routed


def _route_mask(graph, cbf_terms, mask) -> np.ndarray:
    """Per barrier term: its mask now (first stage), 0 for a stay barrier."""
    return np.array([0.0 if graph.bar_stay[int(i)] is not None else float(mask[j, 0])
                     for j, i in enumerate(cbf_terms.task_of_term)])


def barriers_on(graph, cbf_terms, mask) -> tuple[int, ...]:
    """The barrier tasks a route keeps out of at this step (the ``on`` of ``route(x, on)``):
    those with a term on in the first stage of ``mask``, stay barriers left out."""
    m0 = _route_mask(graph, cbf_terms, mask)
    return tuple(sorted({int(cbf_terms.task_of_term[j]) for j in np.flatnonzero(m0)}))


def _route_direction(route, x, cbf_terms, m0) -> tuple[np.ndarray, bool] | None:
    """The route's unit direction at ``x`` with the barriers of ``m0`` on and whether it is
    a detour, or None."""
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
