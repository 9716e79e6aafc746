"""Predicate functions for the monitor: one sample at a time, and their range over a box.

:func:`scalar_function` compiles the predicate function ``h`` of a predicate into a Python
closure of one sample (``{name: float} -> float``), so that a one-sample update does not
walk the expression tree through :meth:`~stlcontrol.stl.expr.Expr.evaluate`. The closure
performs the same floating-point operations in the same order as the numpy backend
(``+ - * /``, ``abs`` and ``sqrt`` are correctly rounded in both; ``exp`` calls numpy's), so
its values equal the offline semantics' bit for bit.

:func:`expr_range` encloses the values of an expression over a box of signal values
(interval arithmetic, one pass over the tree). The enclosure is exact (the tightest
interval) when every signal occurs once in the expression; it is wider otherwise
(``x - x`` over ``x in [-1, 1]`` gives ``[-2, 2]``). Floating-point rounding is monotone in
every operation used, so a value computed at a point of the box lies inside the interval
computed at its corners.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

import numpy as np

from ..errors import MonitorError
from ..stl.expr import BinOp, Call, Const, Expr, Neg, Var, Vector

__all__ = ["expr_range", "scalar_function"]

INF = math.inf

Interval = tuple[float, float]
Sample = Mapping[str, float]


# -------------------------------------------------------------------------------- closures


def _div(a: float, b: float) -> float:
    try:
        return a / b
    except ZeroDivisionError:  # numpy's x / 0: +-inf, or nan for 0 / 0
        with np.errstate(divide="ignore", invalid="ignore"):
            return float(np.float64(a) / np.float64(b))


def _sqrt(a: float) -> float:
    return math.sqrt(a) if a >= 0 else math.nan


def _exp(a: float) -> float:
    with np.errstate(over="ignore"):
        return float(np.exp(a))


_FUNCS: dict[str, Callable[[float], float]] = {"abs": abs, "sqrt": _sqrt, "exp": _exp}


def _neg(g: Callable[[Sample], float]) -> Callable[[Sample], float]:
    return lambda s: -g(s)


def _apply(fn: Callable[[float], float],
           g: Callable[[Sample], float]) -> Callable[[Sample], float]:
    return lambda s: fn(g(s))


def _compile(e: Expr) -> Callable[[Sample], float] | list[Callable[[Sample], float]]:
    """A closure of one sample, or a list of them (one per component) for a vector."""
    if isinstance(e, Const):
        c = float(e.value)
        return lambda s: c
    if isinstance(e, Var):
        name = e.name
        return lambda s: s[name]
    if isinstance(e, Vector):
        return [_scalar(it) for it in e.items]
    if isinstance(e, Neg):
        f = _compile(e.operand)
        if isinstance(f, list):
            return [_neg(g) for g in f]
        return lambda s: -f(s)
    if isinstance(e, BinOp):
        lf, rf = _compile(e.left), _compile(e.right)
        if isinstance(lf, list) or isinstance(rf, list):
            size = e.size
            ls = lf if isinstance(lf, list) else [lf] * size
            rs = rf if isinstance(rf, list) else [rf] * size
            return [_binop(e.op, a, b) for a, b in zip(ls, rs, strict=True)]
        return _binop(e.op, lf, rf)
    if isinstance(e, Call):
        arg = _compile(e.arg)
        if e.fn == "norm":
            comps = arg if isinstance(arg, list) else [arg]

            def norm(s, comps=comps):
                c = comps[0](s)
                sq = c * c
                for g in comps[1:]:
                    c = g(s)
                    sq = sq + c * c
                return _sqrt(sq)

            return norm
        fn = _FUNCS[e.fn]
        if isinstance(arg, list):
            return [_apply(fn, g) for g in arg]
        return lambda s: fn(arg(s))
    raise MonitorError(f"cannot monitor the expression {e!r}: unknown node")


def _scalar(e: Expr) -> Callable[[Sample], float]:
    f = _compile(e)
    if isinstance(f, list):
        raise MonitorError(f"expected a scalar expression, got the vector {e}")
    return f


def _binop(op: str, a, b) -> Callable[[Sample], float]:
    if op == "+":
        return lambda s: a(s) + b(s)
    if op == "-":
        return lambda s: a(s) - b(s)
    if op == "*":
        return lambda s: a(s) * b(s)
    return lambda s: _div(a(s), b(s))


def scalar_function(h: Expr) -> Callable[[Sample], float]:
    """``h`` as a closure of one sample: ``{name: float} -> float``.

    Parameters
    ----------
    h : Expr
        A scalar expression (a predicate function).

    Returns
    -------
    callable
        ``f(sample) -> float``; the same value as ``h.evaluate(sample)`` on the numpy backend.

    Examples
    --------
    >>> from stlcontrol.stl.expr import signal
    >>> scalar_function(2 * signal("x") - 1)({"x": 3.0})
    5.0
    """
    # Specialise the common shapes `x - c` and `c - x` (no nested closures).
    if isinstance(h, BinOp) and h.op == "-":
        if isinstance(h.left, Var) and isinstance(h.right, Const):
            name, c = h.left.name, float(h.right.value)
            return lambda s: s[name] - c
        if isinstance(h.left, Const) and isinstance(h.right, Var):
            name, c = h.right.name, float(h.left.value)
            return lambda s: c - s[name]
    return _scalar(h)


# ------------------------------------------------------------------------ interval ranges


def _clean(lo: float, hi: float) -> Interval:
    # An undefined corner (inf - inf, 0 * inf) widens the interval instead of poisoning it.
    return (-INF if lo != lo else lo, INF if hi != hi else hi)


def _mul_corner(x: float, y: float) -> float:
    return 0.0 if x == 0.0 or y == 0.0 else x * y


def _mul(a: Interval, b: Interval) -> Interval:
    c = [_mul_corner(x, y) for x in a for y in b]
    return _clean(min(c), max(c))


def _div_range(a: Interval, b: Interval) -> Interval:
    if b[0] <= 0.0 <= b[1]:
        return (-INF, INF)
    with np.errstate(invalid="ignore"):
        c = [float(np.float64(x) / np.float64(y)) for x in a for y in b]
    if any(v != v for v in c):
        return (-INF, INF)
    return (min(c), max(c))


def _abs_range(a: Interval) -> Interval:
    lo, hi = a
    if lo >= 0:
        return a
    if hi <= 0:
        return (-hi, -lo)
    return (0.0, max(-lo, hi))


def _range(e: Expr, box: Mapping[str, Interval]) -> Interval | list[Interval]:
    if isinstance(e, Const):
        return (float(e.value), float(e.value))
    if isinstance(e, Var):
        return box.get(e.name, (-INF, INF))
    if isinstance(e, Vector):
        return [_range_scalar(it, box) for it in e.items]
    if isinstance(e, Neg):
        v = _range(e.operand, box)
        if isinstance(v, list):
            return [(-hi, -lo) for lo, hi in v]
        return (-v[1], -v[0])
    if isinstance(e, BinOp):
        lv, rv = _range(e.left, box), _range(e.right, box)
        if isinstance(lv, list) or isinstance(rv, list):
            size = e.size
            ls = lv if isinstance(lv, list) else [lv] * size
            rs = rv if isinstance(rv, list) else [rv] * size
            return [_binop_range(e.op, a, b) for a, b in zip(ls, rs, strict=True)]
        return _binop_range(e.op, lv, rv)
    if isinstance(e, Call):
        v = _range(e.arg, box)
        if e.fn == "norm":
            comps = v if isinstance(v, list) else [v]
            sq = (0.0, 0.0)
            for c in comps:
                lo, hi = _abs_range(c)
                sq = (sq[0] + lo * lo, sq[1] + hi * hi)
            return (_sqrt(sq[0]), _sqrt(sq[1]))
        if isinstance(v, list):
            return [_call_range(e.fn, c) for c in v]
        return _call_range(e.fn, v)
    raise MonitorError(f"cannot monitor the expression {e!r}: unknown node")


def _range_scalar(e: Expr, box: Mapping[str, Interval]) -> Interval:
    v = _range(e, box)
    if isinstance(v, list):
        raise MonitorError(f"expected a scalar expression, got the vector {e}")
    return v


def _binop_range(op: str, a: Interval, b: Interval) -> Interval:
    if op == "+":
        return _clean(a[0] + b[0], a[1] + b[1])
    if op == "-":
        return _clean(a[0] - b[1], a[1] - b[0])
    if op == "*":
        return _mul(a, b)
    return _div_range(a, b)


def _call_range(fn: str, a: Interval) -> Interval:
    if fn == "abs":
        return _abs_range(a)
    if fn == "sqrt":
        return (_sqrt(max(a[0], 0.0)), _sqrt(max(a[1], 0.0)))
    return (_exp(a[0]), _exp(a[1]))


def expr_range(e: Expr, box: Mapping[str, Interval]) -> Interval:
    """An interval enclosing the values of ``e`` when each signal ranges over ``box``.

    Parameters
    ----------
    e : Expr
        A scalar expression.
    box : mapping
        Signal name -> ``(lo, hi)``; a signal not in it ranges over ``(-inf, inf)``.

    Returns
    -------
    tuple of float
        ``(lo, hi)``, ``lo <= hi``, possibly infinite.

    Examples
    --------
    >>> from stlcontrol.stl.expr import signal
    >>> expr_range(signal("x") - 3, {"x": (-10.0, 10.0)})
    (-13.0, 7.0)
    >>> expr_range(signal("x") * signal("y"), {"x": (-1.0, 2.0)})
    (-inf, inf)
    """
    return _range_scalar(e, box)
