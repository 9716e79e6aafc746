"""STL formula nodes: frozen dataclasses, built by the parser or with Python operators.

``a & b`` builds :class:`And`, ``a | b`` :class:`Or`, ``~a`` :class:`Not`; chains flatten into
one n-ary node (``a & b & c`` is ``And((a, b, c))``). Times are in seconds, ``0 <= a <= b``.

``span`` (where the node came from in parsed text) and ``label`` (the ``let`` name it was bound
to) never take part in equality nor in the hash, so a parsed formula equals the same formula
built by hand, and equal formulas are one key of a dict or a set.

A formula is not a bool: ``if phi:`` or ``phi and psi`` raise
:class:`~stlcontrol.errors.TruthValueError` (use ``&``, ``|``, ``~`` to combine formulas, and
:func:`~stlcontrol.stl.semantics.satisfied` to ask whether a trace satisfies one). Trees are
at most :data:`~stlcontrol.stl.expr.MAX_DEPTH` levels deep.

The text rendering (:func:`to_text`, ``str(phi)``) lives in this module, on top of
:func:`~stlcontrol.stl.expr.expr_to_text`; :mod:`.printer` re-exports both.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import ClassVar

from ..errors import FormulaError, STLError, TruthValueError
from .expr import (
    MAX_DEPTH,
    Expr,
    Node,
    Span,
    _fmt_number,
    as_expr,
    expr_to_text,
    register_predicate_factory,
)

__all__ = [
    "TEMPORAL", "UNTIL_SEMANTICS", "Always", "And", "Eventually", "F", "Formula",
    "FormulaError", "G", "Implies", "Not", "Or", "Predicate", "TrueF", "U", "Until",
    "check_until", "conjuncts", "fmt_time", "to_text", "true",
]

#: The two Until semantics (see :mod:`stlcontrol.stl.semantics`): ``"standard"`` checks the
#: left side on ``[t, t']``, ``"paper"`` on ``[t + a, t']``. Every ``until=`` option in the
#: library accepts exactly these.
UNTIL_SEMANTICS = ("standard", "paper")


def check_until(until: object, where: str = "until") -> str:
    """Return ``until`` if it names an Until semantics, else raise :class:`STLError`.

    Examples
    --------
    >>> check_until("paper")
    'paper'
    """
    if not isinstance(until, str) or until not in UNTIL_SEMANTICS:
        raise STLError(f"{where} must be one of {UNTIL_SEMANTICS}, got {until!r}")
    return until


class Formula(Node):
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
        """Names of all signals the formula reads (computed once per node: nodes are
        immutable, and the semantics asks on every call)."""
        cached = self.__dict__.get("_signals")
        if cached is None:
            out: set[str] = set()
            for node in self.walk():
                if isinstance(node, Predicate):
                    out |= node.lhs.signals() | node.rhs.signals()
            cached = self.__dict__["_signals"] = frozenset(out)
        return cached

    def __and__(self, other: Formula) -> And:
        return And(_flatten(And, (self, _check_formula(other))))

    def __or__(self, other: Formula) -> Or:
        return Or(_flatten(Or, (self, _check_formula(other))))

    def __invert__(self) -> Not:
        return Not(self)

    def __str__(self) -> str:
        return to_text(self)

    def __bool__(self) -> bool:
        kind = "predicate" if isinstance(self, Predicate) else "formula"
        raise TruthValueError(
            f"the truth value of the STL {kind} `{self}` is ambiguous: it holds or not"
            " depending on a trace. Use stlcontrol.satisfied(phi, trace, dt) or"
            " stlcontrol.robustness(phi, trace, dt), and combine formulas with &, |, ~"
            " (not with and, or, not)"
        )

    def walk(self) -> Iterator[Formula]:
        """Yield this node and every descendant, parents first (depth-first, in order)."""
        stack: list[Formula] = [self]
        while stack:
            node = stack.pop()
            yield node
            stack.extend(reversed(node.children))

    def _depth_error(self, depth: int) -> STLError:
        return FormulaError(
            f"formula is nested more than MAX_DEPTH={MAX_DEPTH} levels deep"
            " (stlcontrol.stl.expr.MAX_DEPTH, predicates' expressions included)"
        )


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


@dataclass(frozen=True, eq=False)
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
        self._set_depth(self.lhs, self.rhs)

    @property
    def h(self) -> Expr:
        """The predicate function: the predicate holds where ``h >= 0`` (built once)."""
        h = self.__dict__.get("_h")
        if h is None:
            h = self.rhs - self.lhs if self.op in ("<=", "<") else self.lhs - self.rhs
            self.__dict__["_h"] = h
        return h


@dataclass(frozen=True, eq=False)
class TrueF(Formula):
    """The constant True (robustness +1, as in the paper)."""

    span: Span = field(default=None, compare=False, repr=False)
    label: str | None = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        self._set_depth()


@dataclass(frozen=True, eq=False)
class Not(Formula):
    operand: Formula
    span: Span = field(default=None, compare=False, repr=False)
    label: str | None = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        _check_formula(self.operand)
        self._set_depth(self.operand)

    @property
    def children(self):
        return (self.operand,)


@dataclass(frozen=True, eq=False)
class _NAry(Formula):
    """What And and Or share: two or more operands (they differ in name only)."""

    operands: tuple[Formula, ...]
    span: Span = field(default=None, compare=False, repr=False)
    label: str | None = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        object.__setattr__(self, "operands", tuple(self.operands))
        if len(self.operands) < 2:
            raise FormulaError(f"{type(self).__name__} needs at least two operands")
        for o in self.operands:
            _check_formula(o)
        self._set_depth(*self.operands)

    @property
    def children(self):
        return self.operands


@dataclass(frozen=True, eq=False)
class And(_NAry):
    """``operands[0] & operands[1] & ...``."""


@dataclass(frozen=True, eq=False)
class Or(_NAry):
    """``operands[0] | operands[1] | ...``."""


@dataclass(frozen=True, eq=False)
class Implies(Formula):
    """``left -> right``, i.e. ``~left | right``."""

    left: Formula
    right: Formula
    span: Span = field(default=None, compare=False, repr=False)
    label: str | None = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        _check_formula(self.left)
        _check_formula(self.right)
        self._set_depth(self.left, self.right)

    @property
    def children(self):
        return (self.left, self.right)


@dataclass(frozen=True, eq=False)
class _Window(Formula):
    """``OP[a,b] operand``: what Eventually and Always share (they differ in name only)."""

    operand: Formula
    a: float
    b: float
    span: Span = field(default=None, compare=False, repr=False)
    label: str | None = field(default=None, compare=False, repr=False)

    #: The operator's letter in the syntax and in messages.
    OP: ClassVar[str] = "?"

    def __post_init__(self):
        _check_formula(self.operand)
        self._set_depth(self.operand)
        a, b = _check_interval(self.a, self.b, self.OP)
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", b)

    @property
    def children(self):
        return (self.operand,)

    @property
    def horizon(self) -> float:
        return self.b + self.operand.horizon


@dataclass(frozen=True, eq=False)
class Eventually(_Window):
    """``F[a,b] operand``: operand holds at some t' in [t+a, t+b]."""

    OP: ClassVar[str] = "F"


@dataclass(frozen=True, eq=False)
class Always(_Window):
    """``G[a,b] operand``: operand holds at every t' in [t+a, t+b]."""

    OP: ClassVar[str] = "G"


@dataclass(frozen=True, eq=False)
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

    OP: ClassVar[str] = "U"

    def __post_init__(self):
        _check_formula(self.left)
        _check_formula(self.right)
        self._set_depth(self.left, self.right)
        a, b = _check_interval(self.a, self.b, self.OP)
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", b)

    @property
    def children(self):
        return (self.left, self.right)

    @property
    def horizon(self) -> float:
        return self.b + max(self.left.horizon, self.right.horizon)



TEMPORAL = (Eventually, Always, Until)


def conjuncts(phi: Formula) -> list[Formula]:
    """The top-level conjuncts of ``phi``, nested unlabelled-or-labelled Ands flattened, in
    order (``[phi]`` when ``phi`` is not an And)."""
    out: list[Formula] = []
    stack = [phi]
    while stack:
        node = stack.pop()
        if isinstance(node, And):
            stack.extend(reversed(node.operands))
        else:
            out.append(node)
    return out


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


register_predicate_factory(Predicate)


# ---------------------------------------------------------------------------- text
#
# Operators are printed as ``F[a, b]``, ``G[a, b]``, ``U[a, b]``, ``&``, ``|``, ``!``, ``->``
# and ``true`` (``!true`` is printed ``false``); see :mod:`.printer` for the rules.

# Formula precedence levels (higher binds tighter), as in grammar.lark.
_IMPLIES, _OR, _AND, _UNTIL, _UNARY, _ATOM = 1, 2, 3, 4, 5, 6


def to_text(formula: Formula) -> str:
    """Print a formula in the short syntax; the parser reads it back to an equal formula.

    Parameters
    ----------
    formula : Formula
        Any formula node.

    Returns
    -------
    str
        One line of text, e.g. ``F[40, 60] (x >= 1) & G[0, 10] !(y < 0)``.

    Examples
    --------
    >>> from stlcontrol.stl.expr import signal
    >>> to_text(F(0, 5, signal("x") >= 1) & G(0, 10, ~(signal("y") <= -1)))
    'F[0, 5] (x >= 1) & G[0, 10] !(y <= -1)'
    """
    return _formula_text(formula)[0]


def _wrap(f: Formula, min_prec: int) -> str:
    """Text of ``f`` as an operand that needs precedence >= ``min_prec`` to stand bare."""
    text, prec = _formula_text(f)
    if isinstance(f, Predicate) or prec < min_prec:
        return f"({text})"
    return text


def _interval(a: float, b: float) -> str:
    return f"[{fmt_time(a)}, {fmt_time(b)}]"


def _formula_text(f: Formula) -> tuple[str, int]:
    if isinstance(f, Predicate):
        return f"{expr_to_text(f.lhs)} {f.op} {expr_to_text(f.rhs)}", _ATOM
    if isinstance(f, TrueF):
        return "true", _ATOM
    if isinstance(f, Not):
        if type(f.operand) is TrueF:
            return "false", _ATOM
        return "!" + _wrap(f.operand, _UNARY), _UNARY
    if isinstance(f, _Window):
        return f"{f.OP}{_interval(f.a, f.b)} {_wrap(f.operand, _UNARY)}", _UNARY
    if isinstance(f, Until):
        # Right-associative: a bare Until may stand on the right, not on the left.
        left = _wrap(f.left, _UNTIL + 1)
        right = _wrap(f.right, _UNTIL)
        return f"{left} {f.OP}{_interval(f.a, f.b)} {right}", _UNTIL
    if isinstance(f, And):
        # A bare And operand would be merged into this one: it needs parentheses.
        return " & ".join(_wrap(o, _AND + 1) for o in f.operands), _AND
    if isinstance(f, Or):
        return " | ".join(_wrap(o, _OR + 1) for o in f.operands), _OR
    if isinstance(f, Implies):
        return f"{_wrap(f.left, _IMPLIES + 1)} -> {_wrap(f.right, _IMPLIES)}", _IMPLIES
    raise FormulaError(f"cannot print {type(f).__name__}: not a formula node")
