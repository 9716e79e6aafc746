"""Relative degree of barrier terms, decided from the symbolic Lie derivatives.

A term h(x) of a control-affine system ``xdot = f(x) + g(x) u`` has relative degree 1 when
``L_g h = dh/dx g`` is not identically zero, and 2 when ``L_g h`` is identically zero but
``L_g L_f h`` is not. "Identically zero" is decided on the CasADi expression graph: an entry
is zero when CasADi's construction of the product already reduces it to the constant 0
(a zero of ``g`` times anything, a derivative with respect to a state the term does not
read). This is a property of the model's equations, not of sampled states, so a term whose
``L_g h`` vanishes only at some states (a unicycle's position predicate at headings
perpendicular to the gradient of h) is of degree 1 at every state, as it must be: the CBF
row of degree 1 is the right one, and near those headings it has little authority (the
slack of the row shows it).

The rule is sound in one direction: an entry reported nonzero may still vanish everywhere
by an identity CasADi does not apply (``sin(x)^2 + cos(x)^2 - 1``); the model would then
be read as degree 1 where it is 2, and the degree-1 row, without the input in it, would
need slack at every step. None of the shipped models writes its equations that way.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..errors import ControllerError
from .terms import TermSet


def _structurally_nonzero(rows: ca.SX) -> np.ndarray:
    """Per row of an SX matrix: does any entry differ from the constant 0?"""
    n_r, n_c = rows.shape
    return np.array([any(not rows[i, j].is_zero() for j in range(n_c)) for i in range(n_r)],
                    dtype=bool)


def relative_degrees(system, terms: TermSet) -> np.ndarray:
    """Relative degree (1 or 2) of every term of ``terms`` on ``system``.

    Raises
    ------
    ControllerError
        For a term that does not depend on the state, or whose input appears in neither of
        its first two time derivatives (degree above 2): the CBF rows here cannot enforce
        it. The message names the predicate and its task.
    """
    if terms.n_terms == 0:
        return np.zeros(0, dtype=int)
    x = ca.SX.sym("x", system.n)
    h = terms.h(x)
    f, g = system.f_casadi(x), system.g_casadi(x)
    dh = ca.jacobian(h, x)
    lg = ca.mtimes(dh, g)
    lglf = ca.mtimes(ca.jacobian(ca.mtimes(dh, f), x), g)
    reads_state = _structurally_nonzero(dh)
    deg1 = _structurally_nonzero(lg)
    deg2 = _structurally_nonzero(lglf)
    deg = np.where(deg1, 1, np.where(deg2, 2, 0))
    bad = np.flatnonzero(deg == 0)
    if bad.size:
        j = int(bad[0])
        task = terms.tasks[terms.task_of_term[j]]
        k = j - int(np.flatnonzero(terms.task_of_term == terms.task_of_term[j])[0])
        pred = task.predicates[k]
        if not reads_state[j]:
            why = "does not depend on the state (a constant predicate); remove it"
        else:
            why = (f"has relative degree above 2 on system {system.name!r}: no input appears"
                   " in its first two time derivatives, so the CBFs here cannot enforce it")
        raise ControllerError(f"predicate `{pred}` of task {task.name!r} {why}")
    return deg


def relative_degree(system, terms: TermSet) -> int:
    """The largest relative degree of the terms (1 when there are none)."""
    deg = relative_degrees(system, terms)
    return int(deg.max()) if deg.size else 1
