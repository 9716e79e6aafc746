"""Arithmetic expressions over named signals, the left and right sides of predicates.

One expression tree evaluates on two backends: numpy (a trace: each name maps to a 1-D array,
or a scalar) and CasADi (each name maps to a scalar symbolic expression). Vectors such as
``[x, y]`` evaluate to Python lists of components on both backends, so element-wise arithmetic
and ``norm`` never depend on array shapes or on how a backend broadcasts.

Nodes are frozen dataclasses. ``span`` (source position) never takes part in equality.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from ..errors import STLError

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


class ExprError(STLError):
    """An expression is ill-formed (vector size mismatch, unknown function, ...)."""


class _NumpyBackend:
    name = "numpy"

    @staticmethod
    def sqrt(v):
        import numpy as np

        return np.sqrt(v)

    @staticmethod
    def exp(v):
        import numpy as np

        return np.exp(v)

    @staticmethod
    def abs(v):
        import numpy as np

        return np.abs(v)

    @staticmethod
    def norm_sq_to_norm(sq):
        import numpy as np

        return np.sqrt(sq)


class _CasadiBackend:
    name = "casadi"

    @staticmethod
    def sqrt(v):
        import casadi as ca

        return ca.sqrt(v)

    @staticmethod
    def exp(v):
        import casadi as ca

        return ca.exp(v)

    @staticmethod
    def abs(v):
        import casadi as ca

        return ca.fabs(v)

    @staticmethod
    def norm_sq_to_norm(sq):
        import casadi as ca

        return ca.sqrt(sq + NORM_EPS_SQ)


BACKENDS = {"numpy": _NumpyBackend, "casadi": _CasadiBackend}


def _fmt_number(v: float) -> str:
    if float(v).is_integer() and abs(v) < 1e15:
        return str(int(v))
    return repr(float(v))


class Expr:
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
        from .ast import Predicate

        return Predicate(self, "<=", as_expr(other))

    def __ge__(self, other):
        from .ast import Predicate

        return Predicate(self, ">=", as_expr(other))

    __hash__ = object.__hash__


@dataclass(frozen=True, eq=True)
class Const(Expr):
    """A numeric constant."""

    value: float
    span: Span = field(default=None, compare=False, repr=False)

    def _eval(self, env, be):
        return float(self.value)

    def __str__(self) -> str:
        return _fmt_number(self.value)

    __hash__ = Expr.__hash__


@dataclass(frozen=True, eq=True)
class Var(Expr):
    """A named signal (a state or input name)."""

    name: str
    span: Span = field(default=None, compare=False, repr=False)

    def _eval(self, env, be):
        try:
            return env[self.name]
        except KeyError:
            known = ", ".join(sorted(env)) or "(none)"
            raise ExprError(f"unknown signal {self.name!r}; known signals: {known}") from None

    def signals(self) -> frozenset[str]:
        return frozenset({self.name})

    def __str__(self) -> str:
        return self.name

    __hash__ = Expr.__hash__


@dataclass(frozen=True, eq=True)
class Vector(Expr):
    """A vector of scalar expressions, ``[x, y]``."""

    items: tuple[Expr, ...]
    span: Span = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        if len(self.items) < 1:
            raise ExprError("a vector needs at least one component")
        for it in self.items:
            if it.size != 1:
                raise ExprError(f"vector components must be scalars, got {it}")

    def _eval(self, env, be):
        return [it._eval(env, be) for it in self.items]

    def signals(self) -> frozenset[str]:
        return frozenset().union(*(it.signals() for it in self.items))

    @property
    def size(self) -> int:
        return len(self.items)

    def __str__(self) -> str:
        return "[" + ", ".join(str(i) for i in self.items) + "]"

    __hash__ = Expr.__hash__


_PREC = {"+": 1, "-": 1, "*": 2, "/": 2}


def _apply(op: str, a, b):
    if op == "+":
        return a + b
    if op == "-":
        return a - b
    if op == "*":
        return a * b
    return a / b


@dataclass(frozen=True, eq=True)
class BinOp(Expr):
    """``left op right`` with op in ``+ - * /``; element-wise on vectors, scalars broadcast."""

    op: str
    left: Expr
    right: Expr
    span: Span = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        if self.op not in _PREC:
            raise ExprError(f"unknown operator {self.op!r}; use one of + - * /")
        ls, rs = self.left.size, self.right.size
        if ls != 1 and rs != 1 and ls != rs:
            raise ExprError(
                f"vector sizes differ in {self.left} {self.op} {self.right}: {ls} and {rs}"
            )

    @property
    def size(self) -> int:
        return max(self.left.size, self.right.size)

    def _eval(self, env, be):
        a = self.left._eval(env, be)
        b = self.right._eval(env, be)
        if isinstance(a, list) or isinstance(b, list):
            n = self.size
            aa = a if isinstance(a, list) else [a] * n
            bb = b if isinstance(b, list) else [b] * n
            return [_apply(self.op, x, y) for x, y in zip(aa, bb, strict=True)]
        return _apply(self.op, a, b)

    def signals(self) -> frozenset[str]:
        return self.left.signals() | self.right.signals()

    def __str__(self) -> str:
        p = _PREC[self.op]

        def wrap(e: Expr, right: bool) -> str:
            s = str(e)
            if isinstance(e, BinOp):
                q = _PREC[e.op]
                # Left-associative: a right child of equal precedence needs parentheses.
                if q < p or (right and q == p):
                    return f"({s})"
            if isinstance(e, Const) and e.value < 0:
                return f"({s})"
            return s

        return f"{wrap(self.left, False)} {self.op} {wrap(self.right, True)}"

    __hash__ = Expr.__hash__


@dataclass(frozen=True, eq=True)
class Neg(Expr):
    """Unary minus."""

    operand: Expr
    span: Span = field(default=None, compare=False, repr=False)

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

    def __str__(self) -> str:
        s = str(self.operand)
        # -(1) rather than -1: the parser reads "-1" as the constant Const(-1).
        if isinstance(self.operand, BinOp | Neg | Const):
            s = f"({s})"
        return f"-{s}"

    __hash__ = Expr.__hash__


@dataclass(frozen=True, eq=True)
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

    def __str__(self) -> str:
        return f"{self.fn}({self.arg})"

    __hash__ = Expr.__hash__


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
        a = _eval_smooth(e.left, env, be, eps, sl)
        b = _eval_smooth(e.right, env, be, eps, sr)
        if isinstance(a, list) or isinstance(b, list):
            n = e.size
            aa = a if isinstance(a, list) else [a] * n
            bb = b if isinstance(b, list) else [b] * n
            return [_apply(e.op, x, y) for x, y in zip(aa, bb, strict=True)]
        return _apply(e.op, a, b)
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
