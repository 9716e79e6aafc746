"""Print formulas in the short text syntax, so that ``parse(to_text(phi)) == phi``.

Operators are printed as ``F[a, b]``, ``G[a, b]``, ``U[a, b]``, ``&``, ``|``, ``!``, ``->`` and
``true`` (``!true`` is printed ``false``). Parentheses are added only where the grammar needs
them, plus around every predicate that is an operand, for readability::

    F[40, 60] (norm([x, y] - [10, 5]) <= 1.5) & G[0, 150] (x >= 0)

A conjunction that is an operand of a conjunction is parenthesised (likewise a disjunction in
a disjunction), because the parser merges an unparenthesised chain into one n-ary node.
Numbers are printed exactly (integers without a decimal point, other floats with ``repr``).
Let labels are not printed: the output has the bindings inlined.

The rendering lives with the nodes (:func:`stlcontrol.stl.ast.to_text` for formulas,
:func:`stlcontrol.stl.expr.expr_to_text` for expressions), so that ``str(node)`` needs no
import of this module and the modules form no import cycle; this module is the public name.
"""

from __future__ import annotations

from .ast import to_text
from .expr import expr_to_text

__all__ = ["to_text", "expr_to_text"]
