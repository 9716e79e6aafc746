"""A formula under an affine change of state coordinates, a robustness factor and a time
factor; and its text with the ``let`` bindings kept.

:func:`map_formula` is exact for any formula: every signal is replaced by its expression in
the new coordinates (``x = W x' + w``), every predicate function is multiplied by the
robustness factor ``rho`` and every interval bound by the time factor. Where a predicate
function is affine in the states (``x >= 7``, ``0.8 x + 0.6 y <= 3``) or a multiple of the
norm of an affine vector plus a constant (``norm(p - c) <= r``), the result is written in the
same natural form (``x >= 700``, ``norm([x, y] - [1000, 500]) <= 150``); otherwise it is the
substituted expression times ``rho``. ``true`` keeps robustness +1 (it has no units).

:func:`formula_text` prints a formula so that the parser reads it back equal to it, with
each labelled sub-formula as its own ``let`` binding (so the regions keep their names).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..stl.ast import (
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
from ..stl.expr import BinOp, Call, Const, Expr, Neg, Var, Vector, expr_to_text
from ..stl.shapes import affine_form as shapes_affine
from ..stl.shapes import norm_form as shapes_norm_form

__all__ = ["CoordinateMap", "formula_text", "map_formula", "nice"]

#: Coefficients below this fraction of the largest one of their row are rounding (a
#: rotation by 90 degrees gives cos = 6e-17) and are dropped.
_ZERO = 1e-14


def nice(value: float) -> float:
    """``value`` with its shortest decimal of at most 15 digits when that is within a few
    units in the last place (``0.14100000000000001`` -> ``0.141``), else unchanged."""
    v = float(value)
    if v == 0.0 or not math.isfinite(v):
        return 0.0 if v == 0.0 else v
    short = float(f"{v:.15g}")
    return short if abs(short - v) <= 4e-16 * abs(v) else v


@dataclasses.dataclass(frozen=True)
class CoordinateMap:
    """Old states in terms of new ones, ``x = W x' + w``, in the order of ``names``; the
    robustness factor ``rho`` (> 0) and the time factor ``time`` (> 0)."""

    names: tuple[str, ...]
    W: np.ndarray
    w: np.ndarray
    rho: float = 1.0
    time: float = 1.0

    def __post_init__(self):
        n = len(self.names)
        if self.W.shape != (n, n) or self.w.shape != (n,):
            raise ValueError(f"CoordinateMap: W {self.W.shape} and w {self.w.shape} do not fit"
                             f" {n} states {list(self.names)}")


# ------------------------------------------------------------------ affine forms

Aff = tuple[np.ndarray, float]  # coefficients over CoordinateMap.names, constant


def _as_array(form, idx: dict[str, int]) -> Aff | None:
    """A :mod:`~stlcontrol.stl.shapes` affine form (coefficients by name) over ``idx``'s
    states; None when it reads another signal."""
    coef, const = form
    if set(coef) - set(idx):
        return None
    a = np.zeros(len(idx))
    for name, v in coef.items():
        a[idx[name]] = v
    return a, float(const)


def _affine(e: Expr, idx: dict[str, int]) -> Aff | None:
    """``e`` as ``(a, k)`` with ``a`` over ``idx``'s states (the analysis of
    :mod:`~stlcontrol.stl.shapes`), or None."""
    form = shapes_affine(e)
    return None if form is None else _as_array(form, idx)


NormForm = tuple[float, float, list[Aff]]  # alpha * norm(rows) + beta


def _norm_form(e: Expr, idx: dict[str, int]) -> tuple[float, float, list[Aff] | None] | None:
    """``e`` as ``alpha * norm(v) + beta`` with ``v`` affine over ``idx``'s states (``v``
    None when there is no norm: a constant), or None (the analysis of
    :mod:`~stlcontrol.stl.shapes`)."""
    form = shapes_norm_form(e)
    if form is None:
        return None
    alpha, beta, rows = form
    if rows is None:
        return alpha, beta, None
    out = [_as_array(r, idx) for r in rows]
    return None if any(r is None for r in out) else (alpha, beta, out)  # type: ignore[return-value]


# ------------------------------------------------------------------ building predicates

def _clean(a: np.ndarray) -> np.ndarray:
    top = float(np.max(np.abs(a))) if a.size else 0.0
    out = np.where(np.abs(a) <= _ZERO * top, 0.0, a)
    return np.array([nice(v) for v in out])


def _linear_expr(a: np.ndarray, names: tuple[str, ...]) -> Expr | None:
    """``sum a_i x_i`` (unit coefficients written bare), or None when every a_i is 0."""
    out: Expr | None = None
    for coef, name in zip(a, names, strict=True):
        if coef == 0.0:
            continue
        mag = abs(float(coef))
        term: Expr = Var(name) if mag == 1.0 else BinOp("*", Const(mag), Var(name))
        if out is None:
            out = term if coef > 0 else Neg(term)
        else:
            out = BinOp("+" if coef > 0 else "-", out, term)
    return out


def _strict(op: str) -> bool:
    return op in ("<", ">")


def _affine_predicate(a: np.ndarray, k: float, scale: float, names: tuple[str, ...],
                      strict: bool) -> Predicate:
    """The predicate ``a'x + k >= 0`` as ``a'x >= -k`` or ``(-a)'x <= k`` (leading
    coefficient positive)."""
    a = _clean(a)
    k = 0.0 if abs(k) <= _ZERO * scale else nice(k)
    nz = np.flatnonzero(a)
    if nz.size == 0:
        return Predicate(Const(k), ">" if strict else ">=", Const(0.0))
    positive = a[nz[0]] > 0
    lhs = _linear_expr(a if positive else -a, names)
    if lhs is None:  # not reached: a has a nonzero coefficient
        raise ValueError(f"no linear expression for the coefficients {a!r}")
    if positive:
        return Predicate(lhs, ">" if strict else ">=", Const(nice(-k) + 0.0))
    return Predicate(lhs, "<" if strict else "<=", Const(k + 0.0))


def _norm_predicate(kappa: float, rows: list[Aff], beta: float, names: tuple[str, ...],
                    strict: bool) -> Predicate | None:
    """``kappa * norm(A x + d) + beta >= 0`` as ``norm([x_J] - c) <= r`` and the like, when
    the columns J of A that are not zero form ``s`` times an orthogonal matrix."""
    A = np.array([a for a, _ in rows])
    d = np.array([k for _, k in rows])
    top = float(np.max(np.abs(A))) if A.size else 0.0
    if top == 0.0:
        return None
    cols = [j for j in range(A.shape[1]) if np.max(np.abs(A[:, j])) > _ZERO * top]
    if len(cols) != A.shape[0]:
        return None
    B = A[:, cols]
    gram = B.T @ B
    s2 = float(np.mean(np.diag(gram)))
    if not np.allclose(gram, s2 * np.eye(len(cols)), rtol=0.0, atol=1e-12 * s2):
        return None
    s = math.sqrt(s2)
    center = -(B.T @ d) / s2  # norm(B x + d) = s norm(x - center)
    kappa *= s
    csize = float(np.max(np.abs(center))) if center.size else 0.0
    center = np.array([0.0 if abs(c) <= _ZERO * max(csize, top) else nice(c) for c in center])
    sel = [Var(names[j]) for j in cols]
    vec: Expr = sel[0] if len(sel) == 1 else Vector(tuple(sel))
    if center.any():
        off: Expr = Const(float(center[0])) if len(sel) == 1 else Vector(
            tuple(Const(float(c)) for c in center))
        vec = BinOp("-", vec, off)
    norm_e: Expr = Call("norm", vec)
    mag = nice(abs(kappa))
    if abs(mag - 1.0) <= 1e-13:
        mag = 1.0
    lhs = norm_e if mag == 1.0 else BinOp("*", Const(mag), norm_e)
    beta = nice(beta)
    if kappa < 0:
        return Predicate(lhs, "<" if strict else "<=", Const(beta + 0.0))
    return Predicate(lhs, ">" if strict else ">=", Const(nice(-beta) + 0.0))


def _signal_expr(row: np.ndarray, const: float, names: tuple[str, ...]) -> Expr:
    """``sum row_j x'_j + const`` as an expression."""
    lin = _linear_expr(_clean(row), names)
    c = nice(const)
    if lin is None:
        return Const(c)
    if c == 0.0:
        return lin
    return BinOp("+" if c > 0 else "-", lin, Const(abs(c)))


def _substitute(e: Expr, env: dict[str, Expr]) -> Expr:
    if isinstance(e, Var):
        return env.get(e.name, e)
    if isinstance(e, Const):
        return dataclasses.replace(e, span=None)
    if isinstance(e, Vector):
        return Vector(tuple(_substitute(i, env) for i in e.items))
    if isinstance(e, BinOp):
        return BinOp(e.op, _substitute(e.left, env), _substitute(e.right, env))
    if isinstance(e, Neg):
        return Neg(_substitute(e.operand, env))
    if isinstance(e, Call):
        return Call(e.fn, _substitute(e.arg, env))
    raise TypeError(f"cannot substitute into {type(e).__name__}: {e!r}")


class _Mapper:
    def __init__(self, cmap: CoordinateMap):
        self.m = cmap
        self.idx = {n: i for i, n in enumerate(cmap.names)}
        self.env = {n: _signal_expr(cmap.W[i], float(cmap.w[i]), cmap.names)
                    for i, n in enumerate(cmap.names)
                    if not (cmap.W[i, i] == 1.0 and np.count_nonzero(cmap.W[i]) == 1
                            and cmap.w[i] == 0.0)}
        self.memo: dict[int, Formula] = {}

    def predicate(self, p: Predicate) -> Predicate:
        m, strict = self.m, _strict(p.op)
        h = p.h
        aff = _affine(h, self.idx)
        if aff is not None:
            a, k = aff
            scale = m.rho * (abs(k) + float(np.abs(a) @ np.abs(m.w)))
            return _affine_predicate(m.rho * (a @ m.W), m.rho * (k + float(a @ m.w)),
                                     scale, m.names, strict)
        form = _norm_form(h, self.idx)
        if form is not None and form[2] is not None and form[0] != 0.0:
            alpha, beta, rows = form[0], form[1], form[2]
            new_rows = [(a @ m.W, k + float(a @ m.w)) for a, k in rows]
            out = _norm_predicate(m.rho * alpha, new_rows, m.rho * beta, m.names, strict)
            if out is not None:
                return out
        lhs, rhs = _substitute(p.lhs, self.env), _substitute(p.rhs, self.env)
        if m.rho != 1.0:
            lhs, rhs = BinOp("*", Const(m.rho), lhs), BinOp("*", Const(m.rho), rhs)
        return Predicate(lhs, p.op, rhs)

    def __call__(self, f: Formula) -> Formula:
        done = self.memo.get(id(f))
        if done is not None:
            return done
        tau = self.m.time
        out: Formula
        if isinstance(f, Predicate):
            out = self.predicate(f)
            out = dataclasses.replace(out, label=f.label)
        elif isinstance(f, TrueF):
            out = dataclasses.replace(f, span=None)
        elif isinstance(f, Not):
            out = dataclasses.replace(f, operand=self(f.operand), span=None)
        elif isinstance(f, And | Or):
            out = dataclasses.replace(f, operands=tuple(self(o) for o in f.operands), span=None)
        elif isinstance(f, Implies):
            out = dataclasses.replace(f, left=self(f.left), right=self(f.right), span=None)
        elif isinstance(f, Eventually | Always):
            out = dataclasses.replace(f, operand=self(f.operand), a=nice(f.a * tau),
                                      b=nice(f.b * tau), span=None)
        elif isinstance(f, Until):
            out = dataclasses.replace(f, left=self(f.left), right=self(f.right),
                                      a=nice(f.a * tau), b=nice(f.b * tau), span=None)
        else:
            raise TypeError(f"cannot map formula node {type(f).__name__}: {f!r}")
        self.memo[id(f)] = out
        return out


def map_formula(phi: Formula, cmap: CoordinateMap) -> Formula:
    """``phi`` in new coordinates: ``rho(phi', x', tau t) = cmap.rho * rho(phi, x, t)`` for
    every trace, where ``x = W x' + w`` (module docstring). Labels are kept; a node that
    occurs twice is mapped once (and stays one node)."""
    return _Mapper(cmap)(phi)


# ------------------------------------------------------------------ text with lets

_IMPLIES, _OR, _AND, _UNTIL, _UNARY, _ATOM = 1, 2, 3, 4, 5, 6


class _Printer:
    def __init__(self, phi: Formula):
        self.lets: dict[str, Formula] = {}
        self.order: list[str] = []
        self._collect(phi, set())

    def _collect(self, f: Formula, seen: set[int]) -> None:
        if id(f) in seen:
            return
        seen.add(id(f))
        for c in f.children:
            self._collect(c, seen)
        if f.label and f.label not in self.lets:
            self.lets[f.label] = f
            self.order.append(f.label)

    def _ref(self, f: Formula, defining: Formula | None) -> bool:
        return (f is not defining and f.label is not None and f.label in self.lets
                and self.lets[f.label] == f)

    def text(self, f: Formula, defining: Formula | None = None) -> tuple[str, int]:
        if self._ref(f, defining):
            return f.label or "", _ATOM
        if isinstance(f, Predicate):
            return f"{expr_to_text(f.lhs)} {f.op} {expr_to_text(f.rhs)}", _ATOM
        if isinstance(f, TrueF):
            return "true", _ATOM
        if isinstance(f, Not):
            if type(f.operand) is TrueF and not self._ref(f.operand, defining):
                return "false", _ATOM
            return "!" + self.wrap(f.operand, _UNARY, defining), _UNARY
        if isinstance(f, Eventually | Always):
            return (f"{f.OP}[{fmt_time(f.a)}, {fmt_time(f.b)}] "
                    f"{self.wrap(f.operand, _UNARY, defining)}"), _UNARY
        if isinstance(f, Until):
            left = self.wrap(f.left, _UNTIL + 1, defining)
            right = self.wrap(f.right, _UNTIL, defining)
            return f"{left} U[{fmt_time(f.a)}, {fmt_time(f.b)}] {right}", _UNTIL
        if isinstance(f, And):
            return " & ".join(self.wrap(o, _AND + 1, defining) for o in f.operands), _AND
        if isinstance(f, Or):
            return " | ".join(self.wrap(o, _OR + 1, defining) for o in f.operands), _OR
        if isinstance(f, Implies):
            return (f"{self.wrap(f.left, _IMPLIES + 1, defining)} -> "
                    f"{self.wrap(f.right, _IMPLIES, defining)}"), _IMPLIES
        raise TypeError(f"cannot print formula node {type(f).__name__}: {f!r}")

    def wrap(self, f: Formula, min_prec: int, defining: Formula | None) -> str:
        text, prec = self.text(f, defining)
        if (isinstance(f, Predicate) and not self._ref(f, defining)) or prec < min_prec:
            return f"({text})"
        return text


def formula_text(phi: Formula) -> str:
    """``phi`` as spec text: one ``let`` per label (in an order where each binding uses only
    earlier ones), then the formula; the parser reads it back equal to ``phi``, with the same
    labels. A label given to two different sub-formulas is bound to the first; the second is
    written out in place."""
    pr = _Printer(phi)
    lines = [f"let {name} = {pr.text(pr.lets[name], pr.lets[name])[0]};" for name in pr.order]
    lines.append(pr.text(phi)[0])
    return "\n".join(lines)
