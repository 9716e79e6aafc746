"""Negation normal form (NNF) and the choice normalisation, as pure rewrites of formulas.

:func:`nnf` returns a formula with the same robustness at every time on every trace in which

* ``->`` is gone (``a -> b`` is ``~a | b``),
* every ``~`` sits directly on a predicate or on ``true`` (``~true`` is *false*),
* nested unlabelled ``&`` / ``|`` chains are flattened. Constants are kept: ``true`` has
  robustness +1 (the paper's convention), so ``p & true`` is ``min(rho_p, 1)``, not ``rho_p``.

Negation is pushed through the temporal operators by duality (``~F[a,b] p = G[a,b] ~p``,
``~G[a,b] p = F[a,b] ~p``); a negated Until has no dual in this grammar (no Release) and is
kept as ``~(p U q)`` so that the fragment check can name it.

A negated predicate ``~(h >= 0)`` is the literal ``h < 0``, whose predicate function is
``-h``: it is treated as ``-h >= 0``. Strict and non-strict comparisons have the same
robustness (see :class:`~stlcontrol.stl.ast.Predicate`), so the only difference is the
boundary ``h = 0``, where the robustness is 0 either way; the controllers keep a positive
margin and never rely on that boundary.

:func:`normalise` is :func:`nnf` followed by the one choice rewrite that is exact:
``F[a,b] p | F[a,b] q`` equals ``F[a,b] (p | q)`` (max commutes with max over the same window).

Labels: a rewritten node keeps the label of the node it replaces; the NNF of a negated
labelled sub-formula ``~obs`` is labelled ``not_obs``. Spans are kept.
"""

from __future__ import annotations

from typing import Any

from .ast import Always, And, Eventually, Formula, Implies, Not, Or, Predicate, TrueF, Until


def _neg_label(node: Formula) -> str | None:
    return f"not_{node.label}" if node.label else None


def _junction(cls, parts: list[Formula], span, label) -> Formula:
    """Flatten and build an n-ary And or Or."""
    flat: list[Formula] = []
    for p in parts:
        if type(p) is cls and p.label is None:
            flat.extend(p.operands)  # type: ignore[attr-defined]
        else:
            flat.append(p)
    if len(flat) == 1:
        one = flat[0]
        if label and not one.label:
            return _relabel(one, label)
        return one
    return cls(tuple(flat), span=span, label=label)


def _relabel(node: Formula, label: str | None) -> Formula:
    from dataclasses import replace

    return replace(node, label=label)  # type: ignore[type-var]


def nnf(phi: Formula) -> Formula:
    """The negation normal form of ``phi`` (see the module docstring)."""
    return _pos(phi)


def _pos(node: Formula) -> Formula:
    if isinstance(node, Predicate | TrueF):
        return node
    if isinstance(node, Not):
        return _neg(node.operand, node)
    if isinstance(node, And):
        return _junction(And, [_pos(c) for c in node.operands], node.span, node.label)
    if isinstance(node, Or):
        return _junction(Or, [_pos(c) for c in node.operands], node.span, node.label)
    if isinstance(node, Implies):
        return _junction(Or, [_neg(node.left, None), _pos(node.right)], node.span, node.label)
    if isinstance(node, Eventually):
        return Eventually(_pos(node.operand), node.a, node.b, span=node.span, label=node.label)
    if isinstance(node, Always):
        return Always(_pos(node.operand), node.a, node.b, span=node.span, label=node.label)
    if isinstance(node, Until):
        return Until(_pos(node.left), _pos(node.right), node.a, node.b, span=node.span,
                     label=node.label)
    raise TypeError(f"nnf: unknown formula node {type(node).__name__}")


def _neg(node: Formula, wrapper: Not | None) -> Formula:
    """NNF of ``~node``; ``wrapper`` is the Not node being removed (for span and label)."""
    span = wrapper.span if wrapper is not None and wrapper.span is not None else node.span
    label = (wrapper.label if wrapper is not None else None) or _neg_label(node)
    if isinstance(node, Predicate):
        out = Not(node, span=span, label=label)
        return out
    if isinstance(node, TrueF):
        return Not(node, span=span, label=label)
    if isinstance(node, Not):
        inner = _pos(node.operand)
        return _relabel(inner, label or inner.label) if label and not inner.label else inner
    if isinstance(node, And):
        return _junction(Or, [_neg(c, None) for c in node.operands], span, label)
    if isinstance(node, Or):
        return _junction(And, [_neg(c, None) for c in node.operands], span, label)
    if isinstance(node, Implies):
        return _junction(And, [_pos(node.left), _neg(node.right, None)], span, label)
    if isinstance(node, Eventually):
        return Always(_neg(node.operand, None), node.a, node.b, span=span, label=label)
    if isinstance(node, Always):
        return Eventually(_neg(node.operand, None), node.a, node.b, span=span, label=label)
    if isinstance(node, Until):
        return Not(_pos(node), span=span, label=label)
    raise TypeError(f"nnf: unknown formula node {type(node).__name__}")


def merge_eventually_choices(node: Formula) -> Formula:
    """Rewrite ``F[a,b] p | F[a,b] q | r`` to ``F[a,b] (p | q) | r`` everywhere (exact)."""
    if isinstance(node, Or):
        kids = [merge_eventually_choices(c) for c in node.operands]
        groups: dict[tuple[float, float], list[Eventually]] = {}
        rest: list[Formula] = []
        order: list[Any] = []
        for k in kids:
            if isinstance(k, Eventually):
                key = (k.a, k.b)
                if key not in groups:
                    groups[key] = []
                    order.append(key)
                groups[key].append(k)
            else:
                order.append(k)
                rest.append(k)
        parts: list[Formula] = []
        for item in order:
            if isinstance(item, tuple):
                evs = groups[item]
                if len(evs) == 1:
                    parts.append(evs[0])
                else:
                    body = _junction(Or, [e.operand for e in evs], evs[0].span, None)
                    parts.append(Eventually(body, item[0], item[1], span=evs[0].span))
            else:
                parts.append(item)
        return _junction(Or, parts, node.span, node.label)
    if isinstance(node, And):
        return _junction(And, [merge_eventually_choices(c) for c in node.operands], node.span,
                         node.label)
    if isinstance(node, Eventually | Always):
        return type(node)(merge_eventually_choices(node.operand), node.a, node.b,
                          span=node.span, label=node.label)
    if isinstance(node, Until):
        return Until(merge_eventually_choices(node.left), merge_eventually_choices(node.right),
                     node.a, node.b, span=node.span, label=node.label)
    return node


def normalise(phi: Formula) -> Formula:
    """:func:`nnf`, then :func:`merge_eventually_choices`: same robustness, fewer choices."""
    return merge_eventually_choices(nnf(phi))


def is_boolean(node: Formula) -> bool:
    """True when ``node`` has no temporal operator in it."""
    return not any(isinstance(n, Eventually | Always | Until) for n in node.walk())
