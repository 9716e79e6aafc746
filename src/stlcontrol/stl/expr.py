"""Arithmetic expressions over named signals, the left and right sides of predicates.

One expression tree evaluates on two backends: numpy (a trace: each name maps to a 1-D array,
or a scalar) and CasADi (each name maps to a scalar symbolic expression). Vectors such as
``[x, y]`` evaluate to Python lists of components on both backends, so element-wise arithmetic
and ``norm`` never depend on array shapes or on how a backend broadcasts.

Nodes are frozen dataclasses with structural equality and hashing (:class:`Node`): two equal
trees are equal and hash equal, whether parsed or built by hand. ``span`` (source position)
never takes part in equality. A node is at most :data:`MAX_DEPTH` levels deep (checked when it
is built), so every recursive walk over a tree stays far below Python's recursion limit.

Size: about 650 lines, one module on purpose: each node class carries its own evaluation on
both backends, its printing and its checks, so a new operation is added in one place.

This module is the bottom of the ``stl`` layer: it imports no other formula module. The text
rendering of expressions lives here (:func:`expr_to_text`); :mod:`.ast` builds on it.
"""

from __future__ import annotations

import dataclasses
import math
import operator
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from ..errors import ExprError, STLError, TruthValueError

__all__ = [
    "MAX_DEPTH", "BinOp", "Call", "Const", "Expr", "ExprError", "Neg", "Node", "Var", "Vector",
    "as_expr", "expr_to_text", "norm", "signal", "signals",
]

Span = tuple[int, int, int, int] | None  # (line, column, start_pos, end_pos), 1-based line/col

#: Functions callable in expressions, with their arity.
FUNCTIONS: dict[str, int] = {"abs": 1, "sqrt": 1, "exp": 1, "norm": 1}

#: Offset under the square root of ``norm`` on the CasADi backend: keeps the gradient finite
#: at the centre of a ball (the value changes by at most 1e-6).
NORM_EPS_SQ = 1e-12

#: Smoothing length (in the units of the norm's argument, metres for positions) of ``norm`` in
#: the predicates the controllers' solvers see (``evaluate(..., smooth_norm=SOLVER_NORM_EPS)``).
#: With 1e-6 (``NORM_EPS_SQ``) the curvature of ``norm`` near a ball's centre is ~1e6 and
#: IPOPT stops at its iteration limit step after step while a robot waits there; at 1e-2 the
#: curvature is <= 100 and the solver's predicate is at most 1 cm more conservative
#: (docs/method.md, "Smoothed norm in the solver").
SOLVER_NORM_EPS = 1e-2

#: Deepest formula or expression tree that can be built (levels, a leaf is 1; a predicate
#: counts its expressions' levels). Printing, comparing, evaluating and decomposing a tree
#: recurse once or twice per level, so this keeps them well under Python's default recursion
#: limit (1000) wherever they are called from. A 5000-term sum written ``x1 + x2 + ...`` is a
#: 5000-level tree: build long sums balanced (``linear()`` does) or as a vector ``norm``.
MAX_DEPTH = 200

_KEY_GETTERS: dict[type, Callable[[Any], tuple]] = {}


def _key_getter(cls: type) -> Callable[[Any], tuple]:
    """``node -> tuple of its compared fields`` for a node class (built once per class)."""
    getter = _KEY_GETTERS.get(cls)
    if getter is None:
        names = tuple(f.name for f in dataclasses.fields(cls) if f.compare)
        if len(names) == 1:
            one = operator.attrgetter(names[0])

            def getter(node, _one=one):
                return (_one(node),)
        elif names:
            getter = operator.attrgetter(*names)
        else:
            def getter(node):
                return ()
        _KEY_GETTERS[cls] = getter
    return getter


#: Per-instance caches of derived values, left out of pickles.
_CACHES = frozenset({"_hash", "_signals", "_h"})


class Node:
    """Structural equality, cached hashing and a depth bound for frozen dataclass nodes.

    Subclasses are ``@dataclass(frozen=True, eq=False)`` and call :meth:`_set_depth` in
    ``__post_init__``. Equality compares the fields with ``compare=True`` (so not ``span`` nor
    ``label``); the hash is computed from the same fields once, on first use, and kept on the
    instance (never pickled: string hashes differ between processes). Two nodes whose hashes
    are both known and differ are unequal without a walk.
    """

    _depth: int

    def _key(self) -> tuple:
        return _key_getter(type(self))(self)

    def __eq__(self, other: object) -> bool:
        if self is other:
            return True
        if type(other) is not type(self):
            return NotImplemented
        h1 = self.__dict__.get("_hash")
        if h1 is not None:
            h2 = other.__dict__.get("_hash")
            if h2 is not None and h1 != h2:
                return False
        getter = _key_getter(type(self))
        return getter(self) == getter(other)

    def __hash__(self) -> int:
        h = self.__dict__.get("_hash")
        if h is None:
            h = hash((type(self), _key_getter(type(self))(self)))
            self.__dict__["_hash"] = h  # frozen: written past __setattr__, like the depth
        return h

    def __copy__(self) -> Node:
        return self

    def __deepcopy__(self, memo: dict) -> Node:
        # Nodes are immutable: a copy would be equal and interchangeable (like a tuple's).
        return self

    def __getstate__(self) -> dict:
        # Only the fields and the depth travel; caches (hash, signals, h) are rebuilt.
        return {k: v for k, v in self.__dict__.items() if k not in _CACHES}

    def _set_depth(self, *children: Node) -> None:
        depth = 0
        for c in children:
            d = c._depth
            if d > depth:
                depth = d
        depth += 1
        if depth > MAX_DEPTH:
            raise self._depth_error(depth)
        self.__dict__["_depth"] = depth

    def _depth_error(self, depth: int) -> STLError:  # pragma: no cover - overridden
        return STLError(f"tree deeper than MAX_DEPTH={MAX_DEPTH}")

    @property
    def depth(self) -> int:
        """Levels of the tree below and including this node (a leaf is 1)."""
        return self._depth


@dataclass(frozen=True)
class _Backend:
    """The functions an expression needs from a numeric library."""

    name: str
    sqrt: Callable[[Any], Any]
    exp: Callable[[Any], Any]
    abs: Callable[[Any], Any]
    norm_sq_to_norm: Callable[[Any], Any]


def _make_backend(name: str) -> _Backend:
    # Imported on first use: casadi takes a while to import and a trace never needs it.
    if name == "numpy":
        import numpy as np

        return _Backend("numpy", np.sqrt, np.exp, np.abs, np.sqrt)
    if name == "casadi":
        import casadi as ca

        return _Backend("casadi", ca.sqrt, ca.exp, ca.fabs,
                        lambda sq: ca.sqrt(sq + NORM_EPS_SQ))
    raise ExprError(f"unknown backend {name!r}; use one of {BACKEND_NAMES}")


#: The accepted ``backend=`` names of :meth:`Expr.evaluate`.
BACKEND_NAMES = ("numpy", "casadi")


class _Backends(dict):
    """name -> :class:`_Backend`, each built on first use."""

    def __missing__(self, name: str) -> _Backend:
        backend = self[name] = _make_backend(name)
        return backend


BACKENDS: dict[str, _Backend] = _Backends()


def _fmt_number(v: float) -> str:
    if float(v).is_integer() and abs(v) < 1e15:
        return str(int(v))
    return repr(float(v))


class Expr(Node):
    """Base class of expression nodes."""

    def evaluate(self, env: dict[str, Any], backend: str = "numpy",
                 smooth_norm: float | None = None):
        """Evaluate on ``env`` (name -> value) with the ``numpy`` or ``casadi`` backend.

        Parameters
        ----------
        env : dict
            Signal name -> value (arrays for numpy, scalar symbols for CasADi).
        backend : {"numpy", "casadi"}
        smooth_norm : float, optional
            If given (eps > 0), every ``norm(v)`` is replaced by a smooth function of
            ``s = |v|^2`` chosen so that the whole expression, read as a predicate function
            ``h`` of ``h >= 0``, is *under*-approximated: ``sqrt(s + eps^2) - eps`` (in
            ``[|v| - eps, |v|]``) where ``h`` increases with that norm (``norm(p - c) >= r``),
            ``sqrt(s + eps^2)`` (in ``[|v|, |v| + eps]``) where it decreases
            (``r - norm(p - c) >= 0``). Both have curvature at most ``1/eps``. The sign is
            followed through ``+ - neg``, products and quotients with a constant, ``sqrt``
            and ``exp``; under ``abs`` or a product of two non-constants it is unknown and the
            midpoint ``sqrt(s + eps^2) - eps/2`` is used (error <= eps/2 either way). So
            ``h_smooth <= h <= h_smooth + eps * L`` with L the sum over the norms of
            ``|dh/dnorm|`` (L = 1 for a ball predicate) whenever every sign is known.
            Meant for the solvers (:func:`stlcontrol.control.terms.build_terms`); scoring
            uses the exact norm.

        Returns a scalar-valued object, or a list of them for a vector expression.
        """
        be = BACKENDS[backend]
        if smooth_norm is None:
            return self._eval(env, be)
        eps = float(smooth_norm)
        if not (math.isfinite(eps) and eps > 0):
            raise ExprError(f"smooth_norm must be a positive number, got {smooth_norm!r}")
        return _eval_smooth(self, env, be, eps, 1)

    def _eval(self, env, be):  # pragma: no cover - abstract
        raise NotImplementedError

    def signals(self) -> frozenset[str]:
        """Names of the signals the expression reads."""
        return frozenset()

    @property
    def size(self) -> int:
        """1 for a scalar expression, k for a k-vector."""
        return 1

    # Operator sugar so Python users can build predicates: ``norm(p - c) <= 1.5``.
    def __add__(self, other):
        return BinOp("+", self, as_expr(other))

    def __radd__(self, other):
        return BinOp("+", as_expr(other), self)

    def __sub__(self, other):
        return BinOp("-", self, as_expr(other))

    def __rsub__(self, other):
        return BinOp("-", as_expr(other), self)

    def __mul__(self, other):
        return BinOp("*", self, as_expr(other))

    def __rmul__(self, other):
        return BinOp("*", as_expr(other), self)

    def __truediv__(self, other):
        return BinOp("/", self, as_expr(other))

    def __rtruediv__(self, other):
        return BinOp("/", as_expr(other), self)

    def __neg__(self):
        return Neg(self)

    def __le__(self, other):
        return _make_predicate(self, "<=", as_expr(other))

    def __ge__(self, other):
        return _make_predicate(self, ">=", as_expr(other))

    def __bool__(self) -> bool:
        raise TruthValueError(
            f"the truth value of the expression `{self}` is ambiguous: it is a signal, not a"
            " number. Evaluate it with .evaluate({name: value}), or compare it (expr <= 1) to"
            " build a predicate and check that with stlcontrol.satisfied(...) /"
            " robustness(...)"
        )

    def __str__(self) -> str:
        return expr_to_text(self)

    def _depth_error(self, depth: int) -> STLError:
        return ExprError(
            f"expression is nested more than MAX_DEPTH={MAX_DEPTH} levels deep"
            f" (stlcontrol.stl.expr.MAX_DEPTH); write a long sum as a balanced tree"
            " (stlcontrol.linear() does) or as a vector"
        )



#: Builds ``lhs op rhs`` as a formula node. :mod:`.ast` (which defines ``Predicate`` on top of
#: this module) registers it on import: this module cannot import ast without a cycle.
_predicate_factory: Callable[[Expr, str, Expr], Any] | None = None


def register_predicate_factory(factory: Callable[[Expr, str, Expr], Any]) -> None:
    """Let ``expr <= other`` and ``expr >= other`` build formulas with ``factory``."""
    global _predicate_factory
    _predicate_factory = factory


def _make_predicate(lhs: Expr, op: str, rhs: Expr):
    if _predicate_factory is None:  # pragma: no cover - stlcontrol/__init__ imports ast
        raise ExprError("comparisons need stlcontrol.stl.ast: import stlcontrol first")
    return _predicate_factory(lhs, op, rhs)


@dataclass(frozen=True, eq=False)
class Const(Expr):
    """A numeric constant."""

    value: float
    span: Span = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        self._set_depth()

    def _eval(self, env, be):
        return float(self.value)


@dataclass(frozen=True, eq=False)
class Var(Expr):
    """A named signal (a state or input name)."""

    name: str
    span: Span = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise ExprError(f"a signal name must be a non-empty str, got {self.name!r}")
        self._set_depth()

    def _eval(self, env, be):
        try:
            return env[self.name]
        except KeyError:
            known = ", ".join(sorted(env)) or "(none)"
            raise ExprError(f"unknown signal {self.name!r}; known signals: {known}") from None

    def signals(self) -> frozenset[str]:
        return frozenset({self.name})


@dataclass(frozen=True, eq=False)
class Vector(Expr):
    """A vector of scalar expressions, ``[x, y]``."""

    items: tuple[Expr, ...]
    span: Span = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        object.__setattr__(self, "items", tuple(self.items))
        if len(self.items) < 1:
            raise ExprError("a vector needs at least one component")
        for it in self.items:
            if not isinstance(it, Expr):
                raise ExprError(f"vector components must be expressions, got {it!r}")
            if it.size != 1:
                raise ExprError(f"vector components must be scalars, got {it}")
        self._set_depth(*self.items)

    def _eval(self, env, be):
        return [it._eval(env, be) for it in self.items]

    def signals(self) -> frozenset[str]:
        return frozenset().union(*(it.signals() for it in self.items))

    @property
    def size(self) -> int:
        return len(self.items)


_PREC = {"+": 1, "-": 1, "*": 2, "/": 2}


def _apply(op: str, a, b):
    if op == "+":
        return a + b
    if op == "-":
        return a - b
    if op == "*":
        return a * b
    return a / b


def _apply_broadcast(op: str, a, b, n: int):
    """``_apply`` element-wise when either side is a vector (a list of n), a scalar repeated."""
    if isinstance(a, list) or isinstance(b, list):
        aa = a if isinstance(a, list) else [a] * n
        bb = b if isinstance(b, list) else [b] * n
        return [_apply(op, x, y) for x, y in zip(aa, bb, strict=True)]
    return _apply(op, a, b)


def _check_operand(e, where: str) -> Expr:
    if not isinstance(e, Expr):
        raise ExprError(f"{where}: expected an expression, got {type(e).__name__}: {e!r}")
    return e


@dataclass(frozen=True, eq=False)
class BinOp(Expr):
    """``left op right`` with op in ``+ - * /``; element-wise on vectors, scalars broadcast."""

    op: str
    left: Expr
    right: Expr
    span: Span = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        if self.op not in _PREC:
            raise ExprError(f"unknown operator {self.op!r}; use one of + - * /")
        _check_operand(self.left, f"left operand of {self.op!r}")
        _check_operand(self.right, f"right operand of {self.op!r}")
        ls, rs = self.left.size, self.right.size
        if ls != 1 and rs != 1 and ls != rs:
            raise ExprError(
                f"vector sizes differ in {self.left} {self.op} {self.right}: {ls} and {rs}"
            )
        self._set_depth(self.left, self.right)

    @property
    def size(self) -> int:
        return max(self.left.size, self.right.size)

    def _eval(self, env, be):
        return _apply_broadcast(self.op, self.left._eval(env, be), self.right._eval(env, be),
                                self.size)

    def signals(self) -> frozenset[str]:
        return self.left.signals() | self.right.signals()


@dataclass(frozen=True, eq=False)
class Neg(Expr):
    """Unary minus."""

    operand: Expr
    span: Span = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        _check_operand(self.operand, "operand of unary minus")
        self._set_depth(self.operand)

    @property
    def size(self) -> int:
        return self.operand.size

    def _eval(self, env, be):
        v = self.operand._eval(env, be)
        if isinstance(v, list):
            return [-c for c in v]
        return -v

    def signals(self) -> frozenset[str]:
        return self.operand.signals()


@dataclass(frozen=True, eq=False)
class Call(Expr):
    """A function call: ``abs``, ``sqrt``, ``exp`` (element-wise) or ``norm`` (Euclidean)."""

    fn: str
    arg: Expr
    span: Span = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        if self.fn not in FUNCTIONS:
            raise ExprError(
                f"unknown function {self.fn!r}; known functions: {', '.join(sorted(FUNCTIONS))}"
            )
        _check_operand(self.arg, f"argument of {self.fn}()")
        self._set_depth(self.arg)

    @property
    def size(self) -> int:
        return 1 if self.fn == "norm" else self.arg.size

    def _eval(self, env, be):
        v = self.arg._eval(env, be)
        if self.fn == "norm":
            comps = v if isinstance(v, list) else [v]
            sq = comps[0] * comps[0]
            for c in comps[1:]:
                sq = sq + c * c
            return be.norm_sq_to_norm(sq)
        f = getattr(be, self.fn)
        if isinstance(v, list):
            return [f(c) for c in v]
        return f(v)

    def signals(self) -> frozenset[str]:
        return self.arg.signals()


# ---------------------------------------------------------------------------- text

# Expression precedence levels (higher binds tighter), as in grammar.lark.
_E_SUM, _E_PRODUCT, _E_UNARY, _E_ATOM = 1, 2, 3, 4
_E_PREC = {"+": _E_SUM, "-": _E_SUM, "*": _E_PRODUCT, "/": _E_PRODUCT}


def expr_to_text(expr: Expr) -> str:
    """Print an arithmetic expression so that the parser reads it back to an equal one.

    ``str(expr)`` is this text. The negation of a non-negative constant is printed ``-(1)``:
    the parser reads ``-1`` as the constant -1, not as ``Neg(Const(1))``.

    Parameters
    ----------
    expr : Expr
        Any expression node.

    Returns
    -------
    str
        The expression text, e.g. ``norm([x, y] - [10, 5])``.

    Examples
    --------
    >>> expr_to_text(norm(signals("x", "y") - [10, 5]))
    'norm([x, y] - [10, 5])'
    """
    return _expr_text(expr)[0]


def _expr_text(e: Expr) -> tuple[str, int]:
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
        text, prec = _expr_text(e.operand)
        # `-1` would read back as the constant -1, `--x` is hard to read: parenthesise both.
        if isinstance(e.operand, Const | Neg) or prec < _E_UNARY:
            text = f"({text})"
        return "-" + text, _E_UNARY
    if isinstance(e, BinOp):
        p = _E_PREC[e.op]
        left, lp = _expr_text(e.left)
        right, rp = _expr_text(e.right)
        if lp < p or _negative_const(e.left):
            left = f"({left})"
        # Left-associative: a right operand of equal precedence needs parentheses.
        if rp <= p or _negative_const(e.right):
            right = f"({right})"
        return f"{left} {e.op} {right}", p
    raise ExprError(f"cannot print {type(e).__name__}: not an expression node")


def _negative_const(e: Expr) -> bool:
    return isinstance(e, Const) and _fmt_number(e.value).startswith("-")


def _eval_smooth(e: Expr, env, be, eps: float, sign: int):
    """Evaluate ``e`` with smoothed norms (see :meth:`Expr.evaluate`).

    ``sign`` is +1 where a larger value of ``e`` makes the predicate function larger, -1
    where smaller, 0 where unknown; each norm is shifted so that it moves ``h`` down.
    """
    if isinstance(e, Call):
        if e.fn == "norm":
            v = _eval_smooth(e.arg, env, be, eps, 0)
            comps = v if isinstance(v, list) else [v]
            sq = comps[0] * comps[0]
            for c in comps[1:]:
                sq = sq + c * c
            base = be.sqrt(sq + eps * eps)
            return base - (eps if sign > 0 else 0.0 if sign < 0 else 0.5 * eps)
        # sqrt and exp increase; abs does not have a sign.
        v = _eval_smooth(e.arg, env, be, eps, sign if e.fn in ("sqrt", "exp") else 0)
        f = getattr(be, e.fn)
        return [f(c) for c in v] if isinstance(v, list) else f(v)
    if isinstance(e, Neg):
        v = _eval_smooth(e.operand, env, be, eps, -sign)
        return [-c for c in v] if isinstance(v, list) else -v
    if isinstance(e, Vector):
        return [_eval_smooth(it, env, be, eps, sign) for it in e.items]
    if isinstance(e, BinOp):
        if e.op in "+-":
            sl, sr = sign, (sign if e.op == "+" else -sign)
        elif e.op == "*" and isinstance(e.right, Const):
            sl, sr = sign * _sgn(e.right.value), 0
        elif e.op == "*" and isinstance(e.left, Const):
            sl, sr = 0, sign * _sgn(e.left.value)
        elif e.op == "/" and isinstance(e.right, Const):
            sl, sr = sign * _sgn(e.right.value), 0
        else:
            sl = sr = 0
        return _apply_broadcast(e.op, _eval_smooth(e.left, env, be, eps, sl),
                                _eval_smooth(e.right, env, be, eps, sr), e.size)
    return e._eval(env, be)  # Const, Var: no norm below


def _sgn(v: float) -> int:
    return 1 if v > 0 else -1 if v < 0 else 0


ExprLike = Expr | float | int | list | tuple


def as_expr(value: ExprLike) -> Expr:
    """Turn a number, a name-free sequence of numbers/expressions, or an Expr into an Expr."""
    if isinstance(value, Expr):
        return value
    if isinstance(value, bool):
        raise ExprError(f"expected a number or expression, got {value!r}")
    if isinstance(value, int | float):
        if not math.isfinite(value):
            raise ExprError(f"constants must be finite, got {value!r}")
        return Const(float(value))
    if isinstance(value, list | tuple):
        return Vector(tuple(as_expr(v) for v in value))
    try:
        import numpy as np

        if isinstance(value, np.ndarray):
            return as_expr(value.tolist())
        if isinstance(value, np.generic):
            return as_expr(float(value))
    except ImportError:  # pragma: no cover
        pass
    raise ExprError(f"expected a number or expression, got {value!r}")


def signal(name: str) -> Var:
    """A signal reference for building predicates in Python: ``signal('x') >= 0``."""
    return Var(name)


def signals(*names: str) -> Vector:
    """A vector of signals: ``signals('x', 'y')`` is ``[x, y]``."""
    return Vector(tuple(Var(n) for n in names))


def norm(e: ExprLike) -> Call:
    """Euclidean norm of a vector expression."""
    return Call("norm", as_expr(e))
