"""Affine detection: the coefficients of a linear predicate function, and its state row."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ...errors import MILPEncodingError
from ...stl.ast import Predicate
from ...stl.expr import Expr

__all__ = ["describe", "linear_form", "state_row"]


def describe(node: Any) -> str:
    """The text of a node for an error message (never fails)."""
    try:
        return str(node)
    except Exception:  # never fail while reporting an error
        return repr(node)


def _scalar_names(expr: Expr, aliases: Mapping[str, tuple[str, ...]]) -> list[str]:
    names: list[str] = []
    for s in sorted(expr.signals()):
        for c in aliases.get(s, (s,)):
            if c not in names:
                names.append(c)
    return names


def linear_form(expr: Expr, aliases: Mapping[str, tuple[str, ...]] | None = None):
    """Coefficients of an affine scalar expression, or None if it is not affine.

    The expression is built with CasADi on one scalar symbol per signal (an alias maps to the
    list of its components' symbols) and is affine iff its gradient does not depend on the
    symbols (checked symbolically, then at three random points).

    Parameters
    ----------
    expr : Expr
        A scalar expression, typically a predicate function ``Predicate.h``.
    aliases : mapping of str to tuple of str, optional
        Vector signals, e.g. ``{"p": ("x", "y")}``.

    Returns
    -------
    tuple of (dict of str to float, float) or None
        ``(a, b)`` with ``expr = sum_i a[name_i] * name_i + b``, or None if not affine.
    """
    import casadi as ca

    aliases = dict(aliases or {})
    names = _scalar_names(expr, aliases)
    syms = {c: ca.SX.sym(c) for c in names}
    env: dict[str, Any] = dict(syms)
    for s in expr.signals():
        if s in aliases:
            env[s] = [syms[c] for c in aliases[s]]
    value = expr.evaluate(env, backend="casadi")
    if isinstance(value, list):
        raise MILPEncodingError(
            f"expression `{describe(expr)}` is a vector (an alias used as a scalar?);"
            " predicates must compare scalars"
        )
    value = ca.SX(value)
    x = ca.vertcat(*[syms[c] for c in names]) if names else ca.SX(0, 1)
    grad = ca.gradient(value, x) if names else ca.SX(0, 1)
    if names and ca.depends_on(grad, x):
        return None
    fn = ca.Function("affine_check", [x], [value, grad])
    v0, g0 = fn(np.zeros(len(names)))
    b = float(v0)
    a = np.asarray(g0, dtype=float).ravel()
    if not (math.isfinite(b) and np.all(np.isfinite(a))):
        return None
    rng = np.random.default_rng(12345)
    for _ in range(3):
        p = rng.uniform(-3.0, 3.0, size=len(names))
        v = float(fn(p)[0])
        if not math.isfinite(v) or abs(v - (a @ p + b)) > 1e-8 * (1.0 + abs(v)):
            return None
    return {c: float(a[i]) for i, c in enumerate(names)}, b



def state_row(pred: Predicate, system) -> tuple[np.ndarray, float]:
    """``(a, b0)`` with ``pred.h(x) = a . x + b0`` over the system's state vector.

    Raises
    ------
    MILPEncodingError
        If ``pred.h`` is not affine, or reads an input or an unknown signal.
    """
    form = linear_form(pred.h, system.aliases)
    if form is None:
        raise MILPEncodingError(
            f"predicate `{describe(pred)}` is not linear; the MILP baseline needs linear"
            " predicates or balls"
        )
    coeffs, b0 = form
    a = np.zeros(system.n)
    for name, v in coeffs.items():
        if name in system.state_names:
            a[system.state_names.index(name)] += v
        elif name in system.input_names:
            raise MILPEncodingError(
                f"predicate `{describe(pred)}` reads input {name!r}; the MILP baseline"
                " supports predicates on states only"
            )
        else:
            known = ", ".join(list(system.state_names) + list(system.aliases))
            raise MILPEncodingError(
                f"predicate `{describe(pred)}` reads unknown signal {name!r};"
                f" known signals: {known}"
            )
    return a, b0
