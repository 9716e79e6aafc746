"""Deadlock rule: a tangential term along a barrier's level set.

When the pull of the pursued task (the gradient of its smooth robustness over the positions)
points into a barrier that is nearly active (the composed value of the obstacle rows on, gamma
included, below ``tangent_on``), the objective gets a term along the barrier's level set: the
direction is the barrier gradient turned by 90 degrees, the side the one the pull leans to
(counter-clockwise when head-on: cosine >= ``head_on_tie``), kept until the composed value
rises above ``tangent_on + tangent_hysteresis``. Stay barriers are left out: sliding along the
boundary of a region the robot must stay in only adds sampling error. Planar positions only.
"""

from __future__ import annotations

import numpy as np

from .config import SupervisorConfig
from .events import Event

#: Gradients shorter than this give no direction.
NORM_EPS = 1e-9


def tangent_step(config: SupervisorConfig, grads, graph, cbf_terms, ev_terms, values, gamma,
                 mask, active, side, target: float):
    """The tangential term (direction, weight) or None, and the side kept (None: off).

    ``grads``: the :func:`~stlcontrol.control.geometry.gradient_functions` pair, or None
    (the rule is off).
    """
    if grads is None or values.state is None or not active.any():
        return None, None
    b_fn, r_fn = grads
    x = values.state
    m0 = np.array([0.0 if graph.bar_stay[int(i)] is not None else float(mask[j, 0])
                   for j, i in enumerate(cbf_terms.task_of_term)])
    if not np.any(m0):
        return None, None
    b, nb = b_fn(x, gamma[0][:, 0], m0)
    r, g = r_fn(x, ev_terms.term_mask(active))
    b, r = float(b), float(r)
    n, g = np.asarray(nb).ravel(), np.asarray(g).ravel()
    if b > config.tangent_on + config.tangent_hysteresis:
        return None, None
    nn, gn = np.linalg.norm(n), np.linalg.norm(g)
    if b > config.tangent_on or nn < NORM_EPS or gn < NORM_EPS or n @ g >= 0 or n.size != 2:
        return None, side
    n = n / nn
    direction = np.array([-n[1], n[0]])
    if side is None:  # the side the pull leans to; counter-clockwise when head-on
        side = 1.0 if direction @ g / gn >= config.head_on_tie else -1.0
    weight = config.tangent_weight * max(1.0, target - r)
    return (side * direction, weight), side


def tangent_events(old_side, side) -> list:
    """A ``tangent_on`` / ``tangent_off`` event when the side changed."""
    if side == old_side:
        return []
    return [Event("tangent_off" if side is None else "tangent_on", "",
                  "tangential term " + ("off" if side is None else f"on, side {side:+g}"))]
