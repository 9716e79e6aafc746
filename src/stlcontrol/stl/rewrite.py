"""Small pure rewrites of formulas (new nodes; the input is never changed)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

from .ast import Formula, Predicate
from .expr import BinOp, Call, Const, Expr, ExprError, Neg, Var, Vector


def _expr(e: Expr, aliases: Mapping[str, Sequence[str]]) -> Expr:
    if isinstance(e, Var):
        if e.name in aliases:
            return Vector(tuple(Var(c, span=e.span) for c in aliases[e.name]), span=e.span)
        return e
    if isinstance(e, Const):
        return e
    if isinstance(e, Vector):
        return dataclasses.replace(e, items=tuple(_expr(i, aliases) for i in e.items))
    if isinstance(e, BinOp):
        return dataclasses.replace(e, left=_expr(e.left, aliases), right=_expr(e.right, aliases))
    if isinstance(e, Neg):
        return dataclasses.replace(e, operand=_expr(e.operand, aliases))
    if isinstance(e, Call):
        return dataclasses.replace(e, arg=_expr(e.arg, aliases))
    raise ExprError(f"unknown expression node {type(e).__name__}")


def expand_aliases(phi: Formula, aliases: Mapping[str, Sequence[str]]) -> Formula:
    """Replace every vector alias (``p -> (x, y)``) by the vector of its signals.

    A formula built by hand with ``Var("p")`` then names states only and evaluates on a
    trajectory's trace. Spans and labels are kept.
    """
    if not aliases or not (phi.signals() & set(aliases)):
        return phi
    if isinstance(phi, Predicate):
        return dataclasses.replace(phi, lhs=_expr(phi.lhs, aliases), rhs=_expr(phi.rhs, aliases))
    node: Any = phi  # every concrete formula node is a dataclass (Formula itself is not)
    changes: dict[str, Formula | tuple[Formula, ...]] = {}
    for f in dataclasses.fields(node):
        v = getattr(node, f.name)
        if isinstance(v, Formula):
            changes[f.name] = expand_aliases(v, aliases)
        elif isinstance(v, tuple) and v and all(isinstance(c, Formula) for c in v):
            changes[f.name] = tuple(expand_aliases(c, aliases) for c in v)
    return dataclasses.replace(node, **changes)
