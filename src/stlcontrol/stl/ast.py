"""STL formula nodes: frozen dataclasses, built by the parser or with Python operators.

``a & b`` builds :class:`And`, ``a | b`` :class:`Or`, ``~a`` :class:`Not`; chains flatten into
one n-ary node (``a & b & c`` is ``And((a, b, c))``). Times are in seconds, ``0 <= a <= b``.

``span`` (where the node came from in parsed text) and ``label`` (the ``let`` name it was bound
to) never take part in equality, so a parsed formula equals the same formula built by hand.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..errors import STLError
from .expr import Expr, Span, _fmt_number, as_expr


class FormulaError(STLError):
    """A formula node was built with bad arguments (interval bounds, operand types)."""


class Formula:
    """Base class of formula nodes."""

    span: Span
    label: str | None

    @property
    def children(self) -> tuple[Formula, ...]:
        return ()

    @property
    def horizon(self) -> float:
        """Seconds of future signal the formula's value at t depends on (from t)."""
        return max((c.horizon for c in self.children), default=0.0)

    def signals(self) -> frozenset[str]:
        """Names of all signals the formula reads."""
        return frozenset().union(*(c.signals() for c in self.children))

    def __and__(self, other: Formula) -> And:
        return And(_flatten(And, (self, _check_formula(other))))

    def __or__(self, other: Formula) -> Or:
        return Or(_flatten(Or, (self, _check_formula(other))))

    def __invert__(self) -> Not:
        return Not(self)

    def __str__(self) -> str:
        from .printer import to_text

        return to_text(self)

    def walk(self):
        """Yield this node and every descendant, parents first."""
        yield self
        for c in self.children:
            yield from c.walk()

    __hash__ = object.__hash__


def _check_formula(x) -> Formula:
    if not isinstance(x, Formula):
        raise FormulaError(f"expected a formula, got {type(x).__name__}: {x!r}")
    return x


def _flatten(cls, items) -> tuple[Formula, ...]:
    out: list[Formula] = []
    for it in items:
        # Only unlabelled nodes are merged: a let-bound sub-formula keeps its identity.
        if type(it) is cls and it.label is None:
            out.extend(it.children)
        else:
            out.append(it)
    return tuple(out)


def _check_interval(a: float, b: float, what: str) -> tuple[float, float]:
    try:
        a, b = float(a), float(b)
    except (TypeError, ValueError):
        raise FormulaError(f"{what}: interval bounds must be numbers, got [{a!r}, {b!r}]") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise FormulaError(f"{what}: interval bounds must be finite, got [{a}, {b}]")
    if a < 0:
        raise FormulaError(f"{what}: interval start must be >= 0, got [{a}, {b}]")
    if a > b:
        raise FormulaError(f"{what}: interval needs a <= b, got [{a}, {b}]")
    return a, b


COMPARATORS = ("<=", ">=", "<", ">")


@dataclass(frozen=True, eq=True)
class Predicate(Formula):
    """``lhs op rhs``; its predicate function is ``h = rhs - lhs`` for ``<=`` and
    ``h = lhs - rhs`` for ``>=``, and it holds where ``h >= 0``.

    Strict comparisons are kept for printing but mean the same as the non-strict ones: on
    sampled real-valued signals the difference has measure zero, and robustness is the same.
    """

    lhs: Expr
    op: str
    rhs: Expr
    span: Span = field(default=None, compare=False, repr=False)
    label: str | None = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        if self.op not in COMPARATORS:
            raise FormulaError(f"unknown comparison {self.op!r}; use one of {COMPARATORS}")
        object.__setattr__(self, "lhs", as_expr(self.lhs))
        object.__setattr__(self, "rhs", as_expr(self.rhs))
        if self.lhs.size != 1 or self.rhs.size != 1:
            raise FormulaError(
                f"both sides of a predicate must be scalars: {self.lhs} {self.op} {self.rhs}"
                " (use norm(...) for a vector)"
            )

    @property
    def h(self) -> Expr:
        """The predicate function: the predicate holds where ``h >= 0``."""
        if self.op in ("<=", "<"):
            return self.rhs - self.lhs
        return self.lhs - self.rhs

    def signals(self) -> frozenset[str]:
        return self.lhs.signals() | self.rhs.signals()

    __hash__ = Formula.__hash__


@dataclass(frozen=True, eq=True)
class TrueF(Formula):
    """The constant True (robustness +1, as in the paper)."""

    span: Span = field(default=None, compare=False, repr=False)
    label: str | None = field(default=None, compare=False, repr=False)

    __hash__ = Formula.__hash__


@dataclass(frozen=True, eq=True)
class Not(Formula):
    operand: Formula
    span: Span = field(default=None, compare=False, repr=False)
    label: str | None = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        _check_formula(self.operand)

    @property
    def children(self):
        return (self.operand,)

    __hash__ = Formula.__hash__


@dataclass(frozen=True, eq=True)
class And(Formula):
    operands: tuple[Formula, ...]
    span: Span = field(default=None, compare=False, repr=False)
    label: str | None = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        object.__setattr__(self, "operands", tuple(self.operands))
        if len(self.operands) < 2:
            raise FormulaError("And needs at least two operands")
        for o in self.operands:
            _check_formula(o)

    @property
    def children(self):
        return self.operands

    __hash__ = Formula.__hash__


@dataclass(frozen=True, eq=True)
class Or(Formula):
    operands: tuple[Formula, ...]
    span: Span = field(default=None, compare=False, repr=False)
    label: str | None = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        object.__setattr__(self, "operands", tuple(self.operands))
        if len(self.operands) < 2:
            raise FormulaError("Or needs at least two operands")
        for o in self.operands:
            _check_formula(o)

    @property
    def children(self):
        return self.operands

    __hash__ = Formula.__hash__


@dataclass(frozen=True, eq=True)
class Implies(Formula):
    """``left -> right``, i.e. ``~left | right``."""

    left: Formula
    right: Formula
    span: Span = field(default=None, compare=False, repr=False)
    label: str | None = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        _check_formula(self.left)
        _check_formula(self.right)

    @property
    def children(self):
        return (self.left, self.right)

    __hash__ = Formula.__hash__


@dataclass(frozen=True, eq=True)
class Eventually(Formula):
    """``F[a,b] operand``: operand holds at some t' in [t+a, t+b]."""

    operand: Formula
    a: float
    b: float
    span: Span = field(default=None, compare=False, repr=False)
    label: str | None = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        _check_formula(self.operand)
        a, b = _check_interval(self.a, self.b, "F")
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", b)

    @property
    def children(self):
        return (self.operand,)

    @property
    def horizon(self) -> float:
        return self.b + self.operand.horizon

    __hash__ = Formula.__hash__


@dataclass(frozen=True, eq=True)
class Always(Formula):
    """``G[a,b] operand``: operand holds at every t' in [t+a, t+b]."""

    operand: Formula
    a: float
    b: float
    span: Span = field(default=None, compare=False, repr=False)
    label: str | None = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        _check_formula(self.operand)
        a, b = _check_interval(self.a, self.b, "G")
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", b)

    @property
    def children(self):
        return (self.operand,)

    @property
    def horizon(self) -> float:
        return self.b + self.operand.horizon

    __hash__ = Formula.__hash__


@dataclass(frozen=True, eq=True)
class Until(Formula):
    """``left U[a,b] right``: right holds at some t' in [t+a, t+b] and left holds before.

    Whether "before" starts at t (standard STL) or at t+a (the paper's Section II-B) is a
    choice of the semantics, not of the node: see :mod:`stlcontrol.stl.semantics`.
    """

    left: Formula
    right: Formula
    a: float
    b: float
    span: Span = field(default=None, compare=False, repr=False)
    label: str | None = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        _check_formula(self.left)
        _check_formula(self.right)
        a, b = _check_interval(self.a, self.b, "U")
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", b)

    @property
    def children(self):
        return (self.left, self.right)

    @property
    def horizon(self) -> float:
        return self.b + max(self.left.horizon, self.right.horizon)

    __hash__ = Formula.__hash__


TEMPORAL = (Eventually, Always, Until)


def true() -> TrueF:
    return TrueF()


def F(a: float, b: float, operand: Formula) -> Eventually:
    """``F[a,b] operand``."""
    return Eventually(operand, a, b)


def G(a: float, b: float, operand: Formula) -> Always:
    """``G[a,b] operand``."""
    return Always(operand, a, b)


def U(left: Formula, a: float, b: float, right: Formula) -> Until:
    """``left U[a,b] right``."""
    return Until(left, right, a, b)


def fmt_time(v: float) -> str:
    return _fmt_number(v)
