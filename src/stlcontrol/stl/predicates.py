"""Builders for the common predicates: half-planes, balls and boxes.

Each returns an ordinary :class:`~stlcontrol.stl.ast.Predicate` (or an :class:`And` of them
for a box), so it prints, parses back, evaluates on numpy traces and builds CasADi expressions
exactly like a predicate written as text.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence

import numpy as np

from ..errors import FormulaError
from .ast import And, Predicate
from .expr import Const, Expr, Var, Vector, norm


def _names_vector(names: Sequence[str]) -> Vector:
    if isinstance(names, str):
        names = [names]
    if len(names) == 0:
        raise FormulaError("a region needs at least one signal name")
    return Vector(tuple(Var(n) for n in names))


def _number(value, what: str) -> float:
    """``value`` as a finite float, or a FormulaError naming it."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise FormulaError(f"{what} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise FormulaError(f"{what} must be finite, got {value!r}")
    return v


def _center(center: Sequence[float], k: int, what: str) -> Vector:
    if isinstance(center, str) or not isinstance(center, Sequence | np.ndarray):
        raise FormulaError(f"{what}: center must be a sequence of numbers, got {center!r}")
    c = [_number(v, f"{what}: center entry") for v in center]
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
    terms = [Const(_number(a, f"linear: coefficient of {name!r}")) * Var(name)
             for name, a in coefficients.items()]
    return Predicate(_balanced_sum(terms), "<=", Const(_number(bound, "linear: bound")))


def _balanced_sum(terms: list[Expr]) -> Expr:
    """``t1 + t2 + ...`` as a balanced tree: depth log2(k), so any number of terms fits under
    :data:`~stlcontrol.stl.expr.MAX_DEPTH` (a left-deep chain of k terms is k levels)."""
    while len(terms) > 1:
        pairs = [terms[i] + terms[i + 1] for i in range(0, len(terms) - 1, 2)]
        terms = pairs + ([terms[-1]] if len(terms) % 2 else [])
    return terms[0]


def inside_ball(names: Sequence[str], center: Sequence[float], radius: float) -> Predicate:
    """``norm(p - c) <= r`` with ``p`` the vector of the named signals."""
    if _number(radius, "inside_ball: radius") <= 0:
        raise FormulaError(f"inside_ball: radius must be > 0, got {radius}")
    p = _names_vector(names)
    return Predicate(norm(p - _center(center, p.size, "inside_ball")), "<=", Const(float(radius)))


def outside_ball(names: Sequence[str], center: Sequence[float], radius: float) -> Predicate:
    """``norm(p - c) >= r`` with ``p`` the vector of the named signals."""
    if _number(radius, "outside_ball: radius") <= 0:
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
        lo = _number(lo, f"inside_box: lower bound of {n!r}")
        hi = _number(hi, f"inside_box: upper bound of {n!r}")
        if lo > hi:
            raise FormulaError(f"inside_box: lower bound {lo} > upper bound {hi} for {n!r}")
        parts.append(Predicate(Var(n), ">=", Const(float(lo))))
        parts.append(Predicate(Var(n), "<=", Const(float(hi))))
    return And(tuple(parts))
