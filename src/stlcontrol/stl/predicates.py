"""Builders for the common predicates: half-planes, balls and boxes.

Each returns an ordinary :class:`~stlcontrol.stl.ast.Predicate` (or an :class:`And` of them
for a box), so it prints, parses back, evaluates on numpy traces and builds CasADi expressions
exactly like a predicate written as text.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from ..errors import FormulaError
from .ast import And, Predicate
from .expr import Const, Expr, Var, Vector, as_expr, norm


def _names_vector(names: Sequence[str]) -> Vector:
    if isinstance(names, str):
        names = [names]
    if len(names) == 0:
        raise FormulaError("a region needs at least one signal name")
    return Vector(tuple(Var(n) for n in names))


def _center(center: Sequence[float], k: int, what: str) -> Vector:
    c = [float(v) for v in center]
    if len(c) != k:
        raise FormulaError(f"{what}: center {list(center)} has {len(c)} entries, expected {k}")
    return Vector(tuple(Const(v) for v in c))


def linear(coefficients: Mapping[str, float], bound: float) -> Predicate:
    """The half-space ``sum_i a_i x_i <= b``.

    Parameters
    ----------
    coefficients : mapping of signal name to coefficient ``a_i``
    bound : float
        Right-hand side ``b``.
    """
    if not coefficients:
        raise FormulaError("linear predicate needs at least one coefficient")
    terms = [Const(float(a)) * Var(name) for name, a in coefficients.items()]
    return Predicate(_balanced_sum(terms), "<=", as_expr(float(bound)))


def _balanced_sum(terms: list[Expr]) -> Expr:
    """``t1 + t2 + ...`` as a balanced tree: depth log2(k), so any number of terms fits under
    :data:`~stlcontrol.stl.expr.MAX_DEPTH` (a left-deep chain of k terms is k levels)."""
    while len(terms) > 1:
        pairs = [terms[i] + terms[i + 1] for i in range(0, len(terms) - 1, 2)]
        terms = pairs + ([terms[-1]] if len(terms) % 2 else [])
    return terms[0]


def inside_ball(names: Sequence[str], center: Sequence[float], radius: float) -> Predicate:
    """``norm(p - c) <= r`` with ``p`` the vector of the named signals."""
    if radius <= 0:
        raise FormulaError(f"inside_ball: radius must be > 0, got {radius}")
    p = _names_vector(names)
    return Predicate(norm(p - _center(center, p.size, "inside_ball")), "<=", Const(float(radius)))


def outside_ball(names: Sequence[str], center: Sequence[float], radius: float) -> Predicate:
    """``norm(p - c) >= r`` with ``p`` the vector of the named signals."""
    if radius <= 0:
        raise FormulaError(f"outside_ball: radius must be > 0, got {radius}")
    p = _names_vector(names)
    return Predicate(norm(p - _center(center, p.size, "outside_ball")), ">=", Const(float(radius)))


def inside_box(names: Sequence[str], lower: Sequence[float], upper: Sequence[float]) -> And:
    """``lower_i <= x_i <= upper_i`` for every named signal: a conjunction of half-spaces."""
    if isinstance(names, str):
        names = [names]
    if not (len(names) == len(lower) == len(upper)):
        raise FormulaError(
            f"inside_box: {len(names)} names, {len(lower)} lower and {len(upper)} upper bounds"
        )
    parts = []
    for n, lo, hi in zip(names, lower, upper, strict=True):
        if lo > hi:
            raise FormulaError(f"inside_box: lower bound {lo} > upper bound {hi} for {n!r}")
        parts.append(Predicate(Var(n), ">=", Const(float(lo))))
        parts.append(Predicate(Var(n), "<=", Const(float(hi))))
    return And(tuple(parts))
