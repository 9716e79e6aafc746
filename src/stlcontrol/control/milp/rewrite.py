"""Formula rewriting for the MILP: negation normal form with balls replaced by polygons.

:func:`polygon_formula` is a pure rewrite (new nodes; the input is never changed). Negations
are pushed down to the predicates (``->`` rewritten), and every ball predicate is replaced by
a polygon: the *inscribed* regular polygon for "inside the ball" (a conjunction of
half-planes, so the polygon lies inside the disc) and the outside of the *circumscribed*
polygon for "outside the ball" (a disjunction of "beyond this edge" half-planes; the polygon
contains the disc). Either way the polygon formula implies the original one for the true round
regions. Linear predicates are kept.

Negation of a predicate flips its comparison (``~(h >= 0)`` becomes ``h <= 0``); the two
differ only where ``h == 0`` exactly. Negation of an Until has no dual operator in the grammar,
so it is expanded on the grid: ``~(l U[a,b] r) = &_{j} (G[j,j] ~r | F[0,j] ~l)`` over the
grid offsets ``j`` of ``[a, b]`` (exact under the truncation convention of the semantics).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...errors import MILPEncodingError
from ...stl.ast import (
    Always,
    And,
    Eventually,
    Formula,
    Implies,
    Not,
    Or,
    Predicate,
    TrueF,
    Until,
)
from ...stl.expr import BinOp, Call, Const, Expr, Var, Vector
from .affine import describe, linear_form

__all__ = ["grid_steps", "polygon_formula"]

#: Relative tolerance for interval bounds (and T) to count as whole multiples of grid_dt.
MULTIPLE_RTOL = 1e-9

_FLIP = {"<=": ">", "<": ">=", ">=": "<", ">": "<="}


@dataclass(frozen=True)
class _Ball:
    names: tuple[str, ...]
    center: tuple[float, ...]
    radius: float
    inside: bool


def _vector_names(e: Expr, aliases, pred) -> tuple[str, ...] | None:
    if isinstance(e, Vector) and all(isinstance(i, Var) for i in e.items):
        return tuple(i.name for i in e.items if isinstance(i, Var))
    if isinstance(e, Var):
        if e.name in aliases:
            return tuple(aliases[e.name])
        raise MILPEncodingError(
            f"predicate `{describe(pred)}`: signal {e.name!r} is used as a vector but is not a"
            " known alias; pass the system's aliases (e.g. {'p': ('x', 'y')})"
        )
    return None


def _const_vector(e: Expr) -> tuple[float, ...] | None:
    if isinstance(e, Const):
        return (float(e.value),)
    if isinstance(e, Vector) and all(isinstance(i, Const) for i in e.items):
        return tuple(float(i.value) for i in e.items if isinstance(i, Const))
    return None


def _ball_of(pred: Predicate, aliases) -> _Ball | None:
    """Recognise ``norm(v - c) op r`` (and the mirrored ``r op norm(v - c)``)."""
    if isinstance(pred.lhs, Call) and pred.lhs.fn == "norm" and isinstance(pred.rhs, Const):
        call, r, inside = pred.lhs, float(pred.rhs.value), pred.op in ("<=", "<")
    elif isinstance(pred.rhs, Call) and pred.rhs.fn == "norm" and isinstance(pred.lhs, Const):
        call, r, inside = pred.rhs, float(pred.lhs.value), pred.op in (">=", ">")
    else:
        return None
    arg = call.arg
    names = center = None
    if isinstance(arg, BinOp) and arg.op == "-":
        names, center = _vector_names(arg.left, aliases, pred), _const_vector(arg.right)
        if names is None or center is None:  # norm(c - v) is the same ball
            names, center = _vector_names(arg.right, aliases, pred), _const_vector(arg.left)
    else:
        names = _vector_names(arg, aliases, pred)
        center = (0.0,) * len(names) if names is not None else None
    if names is None or center is None:
        return None
    if len(center) == 1 and len(names) > 1:
        center = center * len(names)
    if len(center) != len(names):
        return None
    if not r > 0:
        raise MILPEncodingError(
            f"ball predicate `{describe(pred)}` has radius {r:g}; the MILP baseline needs r > 0"
        )
    return _Ball(names, center, r, inside)


def _halfplane(names, normal, bound: float, op: str) -> Predicate:
    """``sum_i normal_i * names_i op bound``."""
    terms: Expr | None = None
    for name, a in zip(names, normal, strict=True):
        a = float(a)
        if abs(a) < 1e-12:
            continue
        t = Var(name) if a == 1.0 else Const(a) * Var(name)
        terms = t if terms is None else terms + t
    if terms is None:  # cannot happen for unit normals
        terms = Const(0.0)
    return Predicate(terms, op, Const(float(bound)))


def _ball_formula(ball: _Ball, inside: bool, sides: int) -> Formula:
    """Inscribed polygon (inside) or outside of the circumscribed polygon (outside)."""
    d = len(ball.names)
    c = np.asarray(ball.center, dtype=float)
    if d == 2:
        phis = 2.0 * np.pi * np.arange(sides) / sides
        normals = np.stack([np.cos(phis), np.sin(phis)], axis=1)
        normals[np.abs(normals) < 1e-12] = 0.0
        apothem = ball.radius * math.cos(math.pi / sides) if inside else ball.radius
    else:
        # 1-D: the interval (exact). d >= 3: the inscribed / circumscribed cube.
        normals = np.vstack([np.eye(d), -np.eye(d)])
        apothem = ball.radius / math.sqrt(d) if inside else ball.radius
    parts = []
    for nrm in normals:
        if inside:
            parts.append(_halfplane(ball.names, nrm, float(nrm @ c) + apothem, "<="))
        else:
            parts.append(_halfplane(ball.names, nrm, float(nrm @ c) + apothem, ">="))
    return And(tuple(parts)) if inside else Or(tuple(parts))


def _false() -> Formula:
    return Not(TrueF())


def _join(cls, parts: Sequence[Formula]) -> Formula:
    if len(parts) == 1:
        return parts[0]
    return cls(tuple(parts))


def grid_steps(value: float, dt: float, node: Any) -> int:
    """``value / dt`` as an int, for an interval bound of ``node`` on a grid of step ``dt``.

    Raises
    ------
    MILPEncodingError
        If ``value`` is not a whole multiple of ``dt``.
    """
    q = value / dt
    k = round(q)
    if abs(q - k) > MULTIPLE_RTOL * max(1.0, abs(q)):
        op = {Eventually: "F", Always: "G", Until: "U"}[type(node)]
        raise MILPEncodingError(
            f"interval {op}[{node.a:g}, {node.b:g}] is not a whole multiple of grid_dt={dt:g}"
            f" ({value:g} / {dt:g} = {q:.12g}) in `{describe(node)}`"
        )
    return int(k)


class _Polygoniser:
    def __init__(self, sides: int, aliases, dt: float | None):
        self.sides = sides
        self.aliases = aliases
        self.dt = dt
        self.memo: dict[tuple[int, bool], Formula] = {}
        self.keep: list[Formula] = []  # keep nodes alive so that ids stay unique

    def __call__(self, node: Formula, neg: bool) -> Formula:
        key = (id(node), neg)
        out = self.memo.get(key)
        if out is None:
            out = self._convert(node, neg)
            self.memo[key] = out
            self.keep.append(node)
        return out

    def _convert(self, node: Formula, neg: bool) -> Formula:
        if isinstance(node, Predicate):
            ball = _ball_of(node, self.aliases)
            if ball is not None:
                return _ball_formula(ball, ball.inside != neg, self.sides)
            if linear_form(node.h, self.aliases) is None:
                raise MILPEncodingError(
                    f"predicate `{describe(node)}` is not linear and not a ball; the MILP"
                    " baseline needs linear predicates or balls `norm([x, y] - [cx, cy]) <= r`"
                    " (or >= r)"
                )
            if not neg:
                return node
            return Predicate(node.lhs, _FLIP[node.op], node.rhs)
        if isinstance(node, TrueF):
            return _false() if neg else node
        if isinstance(node, Not):
            return self(node.operand, not neg)
        if isinstance(node, And | Or):
            cls = (And if isinstance(node, And) else Or) if not neg else (
                Or if isinstance(node, And) else And)
            return _join(cls, [self(c, neg) for c in node.operands])
        if isinstance(node, Implies):
            if neg:
                return And((self(node.left, False), self(node.right, True)))
            return Or((self(node.left, True), self(node.right, False)))
        if isinstance(node, Eventually | Always):
            dual = isinstance(node, Eventually) == neg  # G if (F and neg) or (G and not neg)
            op = self(node.operand, neg)
            return Always(op, node.a, node.b) if dual else Eventually(op, node.a, node.b)
        if isinstance(node, Until):
            if not neg:
                return Until(self(node.left, False), self(node.right, False), node.a, node.b)
            if self.dt is None:
                raise MILPEncodingError(
                    f"the negation of `{describe(node)}` is expanded on the time grid;"
                    " pass dt= (the grid step) to polygon_formula"
                )
            ja, jb = grid_steps(node.a, self.dt, node), grid_steps(node.b, self.dt, node)
            nl, nr = self(node.left, True), self(node.right, True)
            parts: list[Formula] = []
            for j in range(ja, jb + 1):
                tj = j * self.dt
                parts.append(Or((Always(nr, tj, tj), Eventually(nl, 0.0, tj))))
            return _join(And, parts)
        raise MILPEncodingError(f"unsupported formula node {type(node).__name__}")


def polygon_formula(phi: Formula, sides: int = 8, *,
                    aliases: Mapping[str, tuple[str, ...]] | None = None,
                    dt: float | None = None) -> Formula:
    """The polygon formula the MILP encodes: NNF with balls replaced by polygons.

    Parameters
    ----------
    phi : Formula
        Predicates must be linear in the signals or balls ``norm(v - c) <= r`` /
        ``norm(v - c) >= r`` (also mirrored: ``r >= norm(v - c)``, and ``norm(c - v)``),
        with ``v`` a vector of signals ``[x, y]`` or an alias such as ``p``.
    sides : int, optional
        Edges of the regular polygons replacing 2-D balls (>= 3). Inside a ball becomes the
        *inscribed* polygon (a conjunction of half-planes), outside a ball the outside of the
        *circumscribed* polygon (a disjunction), so the result implies ``phi`` (up to the
        boundary ``h == 0`` of negated linear predicates). 1-D balls become the exact interval;
        balls in 3 or more dimensions the inscribed / circumscribed cube.
    aliases : mapping, optional
        Vector signal names, e.g. ``system.aliases`` (``{"p": ("x", "y")}``).
    dt : float, optional
        Grid step; needed only to expand a negated Until (see the module docstring).

    Returns
    -------
    Formula
        An ordinary formula in negation normal form (``Not`` only as ``Not(TrueF())``, the
        constant false) over scalar signals, to be evaluated with
        :mod:`stlcontrol.stl.semantics`.

    Raises
    ------
    MILPEncodingError
        On a predicate that is neither linear nor a ball, ``sides < 3``, a ball of radius
        ``<= 0``, or a negated Until without ``dt``.
    """
    if not isinstance(phi, Formula):
        raise MILPEncodingError(f"expected a formula, got {type(phi).__name__}: {phi!r}")
    if isinstance(sides, bool) or not isinstance(sides, int | np.integer) or sides < 3:
        raise MILPEncodingError(f"sides must be an integer >= 3, got {sides!r}")
    al = {k: tuple(v) for k, v in (aliases or {}).items()}
    return _Polygoniser(int(sides), al, None if dt is None else float(dt))(phi, False)


