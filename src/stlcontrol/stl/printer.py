"""Print formulas in the short text syntax, so that ``parse(to_text(phi)) == phi``.

Operators are printed as ``F[a, b]``, ``G[a, b]``, ``U[a, b]``, ``&``, ``|``, ``!``, ``->`` and
``true`` (``!true`` is printed ``false``). Parentheses are added only where the grammar needs
them, plus around every predicate that is an operand, for readability::

    F[40, 60] (norm([x, y] - [10, 5]) <= 1.5) & G[0, 150] (x >= 0)

A conjunction that is an operand of a conjunction is parenthesised (likewise a disjunction in
a disjunction), because the parser merges an unparenthesised chain into one n-ary node.
Numbers are printed exactly (integers without a decimal point, other floats with ``repr``).
Let labels are not printed: the output has the bindings inlined.
"""

from __future__ import annotations

from .ast import (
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
    fmt_time,
)
from .expr import BinOp, Call, Const, Expr, Neg, Var, Vector, _fmt_number

__all__ = ["to_text", "expr_to_text"]

# Formula precedence levels (higher binds tighter), as in grammar.lark.
_IMPLIES, _OR, _AND, _UNTIL, _UNARY, _ATOM = 1, 2, 3, 4, 5, 6

# Expression precedence levels.
_E_SUM, _E_PRODUCT, _E_UNARY, _E_ATOM = 1, 2, 3, 4
_E_PREC = {"+": _E_SUM, "-": _E_SUM, "*": _E_PRODUCT, "/": _E_PRODUCT}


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
    """
    return _formula(formula)[0]


def expr_to_text(expr: Expr) -> str:
    """Print an arithmetic expression so that the parser reads it back to an equal one.

    Unlike ``str(expr)``, the negation of a non-negative constant is printed ``-(1)``: the
    parser reads ``-1`` as the constant -1, not as ``Neg(Const(1))``.

    Parameters
    ----------
    expr : Expr
        Any expression node.

    Returns
    -------
    str
        The expression text, e.g. ``norm([x, y] - [10, 5])``.
    """
    return _expr(expr)[0]


# ---------------------------------------------------------------------------- formulas


def _wrap(f: Formula, min_prec: int) -> str:
    """Text of ``f`` as an operand that needs precedence >= ``min_prec`` to stand bare."""
    text, prec = _formula(f)
    if isinstance(f, Predicate) or prec < min_prec:
        return f"({text})"
    return text


def _interval(a: float, b: float) -> str:
    return f"[{fmt_time(a)}, {fmt_time(b)}]"


def _formula(f: Formula) -> tuple[str, int]:
    if isinstance(f, Predicate):
        return f"{expr_to_text(f.lhs)} {f.op} {expr_to_text(f.rhs)}", _ATOM
    if isinstance(f, TrueF):
        return "true", _ATOM
    if isinstance(f, Not):
        if type(f.operand) is TrueF:
            return "false", _ATOM
        return "!" + _wrap(f.operand, _UNARY), _UNARY
    if isinstance(f, Eventually):
        return f"F{_interval(f.a, f.b)} {_wrap(f.operand, _UNARY)}", _UNARY
    if isinstance(f, Always):
        return f"G{_interval(f.a, f.b)} {_wrap(f.operand, _UNARY)}", _UNARY
    if isinstance(f, Until):
        # Right-associative: a bare Until may stand on the right, not on the left.
        left = _wrap(f.left, _UNTIL + 1)
        right = _wrap(f.right, _UNTIL)
        return f"{left} U{_interval(f.a, f.b)} {right}", _UNTIL
    if isinstance(f, And):
        # A bare And operand would be merged into this one: it needs parentheses.
        return " & ".join(_wrap(o, _AND + 1) for o in f.operands), _AND
    if isinstance(f, Or):
        return " | ".join(_wrap(o, _OR + 1) for o in f.operands), _OR
    if isinstance(f, Implies):
        return f"{_wrap(f.left, _IMPLIES + 1)} -> {_wrap(f.right, _IMPLIES)}", _IMPLIES
    raise TypeError(f"cannot print {type(f).__name__}: not a formula node")


# ---------------------------------------------------------------------------- expressions


def _expr(e: Expr) -> tuple[str, int]:
    if isinstance(e, Const):
        text = _fmt_number(e.value)
        return text, (_E_UNARY if text.startswith("-") else _E_ATOM)
    if isinstance(e, Var):
        return e.name, _E_ATOM
    if isinstance(e, Vector):
        return "[" + ", ".join(expr_to_text(i) for i in e.items) + "]", _E_ATOM
    if isinstance(e, Call):
        return f"{e.fn}({expr_to_text(e.arg)})", _E_ATOM
    if isinstance(e, Neg):
        text, prec = _expr(e.operand)
        # `-1` would read back as the constant -1, `--x` is hard to read: parenthesise both.
        if isinstance(e.operand, Const | Neg) or prec < _E_UNARY:
            text = f"({text})"
        return "-" + text, _E_UNARY
    if isinstance(e, BinOp):
        p = _E_PREC[e.op]
        left, lp = _expr(e.left)
        right, rp = _expr(e.right)
        if lp < p or _negative_const(e.left):
            left = f"({left})"
        # Left-associative: a right operand of equal precedence needs parentheses.
        if rp <= p or _negative_const(e.right):
            right = f"({right})"
        return f"{left} {e.op} {right}", p
    raise TypeError(f"cannot print {type(e).__name__}: not an expression node")


def _negative_const(e: Expr) -> bool:
    return isinstance(e, Const) and _fmt_number(e.value).startswith("-")
