"""Parse the text syntax of STL specifications into :mod:`stlcontrol.stl.ast` formulas.

The syntax is defined by ``grammar.lark`` next to this module (lark, LALR(1) parser: time
linear in the length of the text). A program is zero or more
``let NAME = formula-or-expression;`` bindings followed by one formula::

    let p = [x, y];
    let reach1 = norm(p - [10, 5]) <= 1.5;
    F[40, 60] reach1 & G[0, 150] norm(p - [5, 3]) >= 2.5

``let`` bindings are inlined (the AST has no ``let`` node); a formula bound to a name keeps the
name as its ``label``. Every problem, syntactic or not, is reported as a
:class:`~stlcontrol.errors.ParseError` with the line, the column and a caret under the text.

Size: about 850 lines, one module on purpose. Half of it is error reporting (the exact set of
tokens expected at an error, found by replaying the tokens into lark's interactive parser,
and the messages with their carets), and it reads the same grammar and parser state as the
tree builder (one method per grammar rule); kept together, the grammar file and this module
are the whole syntax.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
import re
import threading
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

from lark import Lark, Token, Tree
from lark.exceptions import (
    LarkError,
    UnexpectedCharacters,
    UnexpectedEOF,
    UnexpectedInput,
    UnexpectedToken,
)

from ..errors import ParseError, STLTypeError, UnknownSignalError
from .ast import (
    Always,
    And,
    Eventually,
    Formula,
    FormulaError,
    Implies,
    Not,
    Or,
    Predicate,
    TrueF,
    Until,
    fmt_time,
)
from .expr import FUNCTIONS, BinOp, Call, Const, Expr, ExprError, Neg, Var, Vector

__all__ = ["MAX_NESTING", "MAX_DEPTH", "parse", "get_parser"]

#: Most brackets (``(`` and ``[``) that may be open at once.
MAX_NESTING = 200
#: Deepest parse tree accepted (a bound on the recursion of the tree builder and of
#: everything that later walks the formula recursively).
MAX_DEPTH = 256

_GRAMMAR_PATH = Path(__file__).with_name("grammar.lark")
_PARSER: Lark | None = None
_LOCK = threading.Lock()


def get_parser() -> Lark:
    """Return the lark parser of the grammar, built on first use and cached.

    Returns
    -------
    lark.Lark
        An LALR(1) parser with a basic lexer and ``propagate_positions=True``.

    Notes
    -----
    Building it takes 30-100 ms, so lark's ``cache=True`` (which writes the analysed grammar
    to a file in the temporary directory) is not used: it would save little and add a file
    shared between processes.
    """
    global _PARSER
    if _PARSER is None:
        with _LOCK:
            if _PARSER is None:
                _PARSER = Lark(
                    _GRAMMAR_PATH.read_text(encoding="utf-8"),
                    parser="lalr",
                    lexer="basic",
                    propagate_positions=True,
                    maybe_placeholders=False,
                )
    return _PARSER


def parse(text: str, signals: Iterable[str] | None = None,
          aliases: Mapping[str, Sequence[str]] | None = None) -> Formula:
    """Parse a specification into a formula.

    Parameters
    ----------
    text : str
        Zero or more ``let NAME = ...;`` bindings followed by one formula. ``#`` starts a
        comment that runs to the end of the line.
    signals : iterable of str, optional
        The signal names the formula may read. When given, any other name used in an
        expression raises :class:`~stlcontrol.errors.UnknownSignalError`.
    aliases : mapping of str to sequence of str, optional
        Vector names such as ``{"p": ("x", "y")}`` (a system's aliases): ``p`` in the text
        becomes the vector ``[x, y]``, so the formula names only signals. A ``let`` of the
        same name takes precedence over an alias.

    Returns
    -------
    Formula
        The formula, with ``span = (line, column, start_pos, end_pos)`` on every node and
        ``label`` set to the ``let`` name on nodes bound by ``let``.

    Raises
    ------
    ParseError
        For any syntax error, bad interval, ill-formed expression, unknown or redefined name,
        or too deep nesting; the message gives the line and column and shows a caret.
    UnknownSignalError
        If ``signals`` is given and the text reads a signal that is not in it.
    """
    if not isinstance(text, str):
        raise STLTypeError(f"parse() needs a str, got {type(text).__name__}: {text!r}")
    if isinstance(signals, str):
        raise STLTypeError(f"signals must be an iterable of names, not a single str: {signals!r}")
    known = None if signals is None else frozenset(signals)
    vecs = tuple(sorted((str(k), tuple(str(c) for c in v)) for k, v in (aliases or {}).items()))
    return _parse_cached(text, known, vecs)


@functools.lru_cache(maxsize=256)
def _parse_cached(text: str, known: frozenset[str] | None,
                  aliases: tuple[tuple[str, tuple[str, ...]], ...] = ()) -> Formula:
    # Formulas are immutable, so one text parses to one shared object; scenarios and metrics
    # parse the same text many times.
    _check_nesting(text)
    try:
        tree = get_parser().parse(text)
    except UnexpectedInput as e:
        raise _syntax_error(text, e) from None
    except LarkError as e:  # pragma: no cover - other lark failures are not expected
        raise ParseError(f"cannot parse: {e}", text) from None
    _check_depth(tree, text)
    return _Builder(text, known, dict(aliases)).build(tree)


# ---------------------------------------------------------------------------- positions


def _line_col(text: str, pos: int) -> tuple[int, int]:
    line = text.count("\n", 0, pos) + 1
    column = pos - (text.rfind("\n", 0, pos) + 1) + 1
    return line, column


def _error_at(text: str, message: str, where, cls=ParseError) -> ParseError:
    """A ParseError at a lark Tree, Token or (start_pos, end_pos) pair."""
    if isinstance(where, Token):
        start, end = where.start_pos, where.end_pos
    elif isinstance(where, Tree):
        meta = where.meta
        start, end = (meta.start_pos, meta.end_pos) if not meta.empty else (0, 1)
    else:
        start, end = where
    start = start or 0
    end = max(end or start + 1, start + 1)
    line, column = _line_col(text, start)
    return cls(message, text, line, column, end - start)


def _span(node) -> tuple[int, int, int, int] | None:
    if isinstance(node, Token):
        return (node.line, node.column, node.start_pos, node.end_pos)  # type: ignore[return-value]
    meta = node.meta
    if meta.empty:
        return None
    return (meta.line, meta.column, meta.start_pos, meta.end_pos)


def _check_nesting(text: str) -> None:
    """Reject more than MAX_NESTING open brackets before lark sees the text."""
    depth = 0
    in_comment = False
    for i, ch in enumerate(text):
        if in_comment:
            in_comment = ch != "\n"
        elif ch == "#":
            in_comment = True
        elif ch in "([":
            depth += 1
            if depth > MAX_NESTING:
                raise _error_at(
                    text, f"brackets are nested more than {MAX_NESTING} levels deep", (i, i + 1)
                )
        elif ch in ")]":
            depth = max(depth - 1, 0)


#: Binary operators that build one tree level per operand when chained, and how to name them.
_CHAINS = {
    "implies": "'->' (right-associative: 'a -> b -> c' is 'a -> (b -> c)')",
    "until": "'U' (right-associative: 'a U[..] b U[..] c' is 'a U[..] (b U[..] c)')",
    "add": "'+' and '-' (left-associative: 'x - y - z' is '(x - y) - z')",
    "sub": "'+' and '-' (left-associative: 'x - y - z' is '(x - y) - z')",
    "mul": "'*' and '/' (left-associative: 'x / y / z' is '(x / y) / z')",
    "div": "'*' and '/' (left-associative: 'x / y / z' is '(x / y) / z')",
}


def _check_depth(tree: Tree, text: str) -> None:
    """Reject a parse tree deeper than MAX_DEPTH, without recursion.

    The LALR parser itself never recurses, so this runs after the parse (linear time) and
    before anything walks the tree recursively. A too long chain of a binary operator that
    nests (``->``, ``U``, arithmetic) gets a message that says so; ``&`` and ``|`` are n-ary
    and never nest.
    """
    stack: list[tuple[Tree, int, str | None, str | None]] = [(tree, 1, None, None)]
    while stack:
        node, depth, parent, grandparent = stack.pop()
        if depth > MAX_DEPTH:
            # An operand two levels down a chain of one operator: the chain is the cause.
            chain = _CHAINS.get(parent or "")
            if chain is not None and _CHAINS.get(grandparent or "") == chain:
                raise _error_at(
                    text,
                    f"formula is nested more than {MAX_DEPTH} levels deep: a chain of {chain} "
                    f"nests one level per operand, so it may have at most about {MAX_DEPTH} "
                    "operands",
                    node,
                )
            raise _error_at(text, f"formula is nested more than {MAX_DEPTH} levels deep", node)
        for child in node.children:
            if isinstance(child, Tree):
                stack.append((child, depth + 1, node.data, parent))


# ---------------------------------------------------------------------------- syntax errors

#: How terminals are named in error messages (anonymous string terminals are quoted).
_TERMINAL_NAMES = {
    "_LET": "'let'",
    "_IMPLIES": "'->'",
    "_OR": "'|'",
    "_AND": "'&'",
    "_UNTIL": "'U[a, b]'",
    "_NOT": "'!'",
    "_EVENTUALLY": "'F[a, b]'",
    "_ALWAYS": "'G[a, b]'",
    "_TRUE": "'true'",
    "_FALSE": "'false'",
    "CMP": "a comparison (<=, >=, <, >)",
    "NUMBER": "a number",
    "NAME": "a name",
}
_FORMULA_START = {"_NOT", "_EVENTUALLY", "_ALWAYS", "_TRUE", "_FALSE"}
_EXPR_START = {"NUMBER", "NAME", "MINUS", "LSQB", "LPAR"}
_ORDER = [
    "SEMICOLON",
    "RSQB",
    "RPAR",
    "COMMA",
    "COLON",
    "CMP",
    "_AND",
    "_OR",
    "_IMPLIES",
    "_UNTIL",
    "PLUS",
    "MINUS",
    "STAR",
    "SLASH",
    "EQUAL",
    "LSQB",
    "LPAR",
    "NUMBER",
    "NAME",
]
_WORD = re.compile(r"[A-Za-z0-9_.]+|<=|>=|->|\S")


def _describe_expected(names: Iterable[str]) -> str:
    names = set(names)
    words: list[str] = []
    if _FORMULA_START <= names:
        names -= _FORMULA_START | _EXPR_START
        words.append("a formula")
    elif {"NUMBER", "NAME", "LPAR"} <= names:
        names -= _EXPR_START
        words.append("an expression")
    rank = {n: i for i, n in enumerate(_ORDER)}
    parser = get_parser()
    for name in sorted(names, key=lambda n: (rank.get(n, len(rank)), n)):
        if name in _TERMINAL_NAMES:
            word = _TERMINAL_NAMES[name]
        else:
            try:
                pattern = parser.get_terminal(name).pattern
                word = repr(pattern.value) if pattern.type == "str" else name
            except KeyError:  # pragma: no cover - every terminal is in the grammar
                word = name
        if word not in words:
            words.append(word)
    if "'let'" in words:  # a binding is the least likely thing the author meant
        words.remove("'let'")
        words.append("'let'")
    if not words:
        return "something else"
    if len(words) == 1:
        return words[0]
    return ", ".join(words[:-1]) + " or " + words[-1]


def _source(text: str, tree: Tree) -> str:
    """The text of a node, shortened to fit in a message."""
    meta = tree.meta
    src = " ".join(text[meta.start_pos : meta.end_pos].split())
    return src if len(src) <= 40 else src[:37] + "..."


def _not_a_formula(text: str, tree: Tree) -> str:
    src = _source(text, tree)
    return f"{src!r} is an expression, not a formula; compare it to get one, e.g. '{src} > 0'"


def _not_an_expression(text: str, tree: Tree) -> str:
    return (
        f"{_source(text, tree)!r} is a formula; it cannot be used inside an expression "
        "(only in '&', '|', '->', 'U', '!', 'F', 'G' or parentheses)"
    )


#: Which children of a node must be formulas, and which must be expressions.
_FORMULA_OPERANDS = {
    "and_": None, "or_": None, "implies": None, "until": (0, 2), "not_": (0,),
    "eventually": (1,), "always": (1,),
}
_EXPR_OPERANDS = {
    "predicate": (0, 2), "add": None, "sub": None, "mul": None, "div": None, "neg": (0,),
    "call": (1,), "vector": None,
}


def _repeat_helpers() -> dict[str, str]:
    """lark's names of the helper rules of '(_AND x)+', '(_OR x)+', '("," x)*' -> kind."""
    kinds = {"__and_f": "formula", "__or_f": "formula", "__atom_nn": "expression"}
    out = {}
    for rule in get_parser().rules:
        name = str(rule.origin.name)
        for prefix, kind in kinds.items():
            if name.startswith(prefix + "_"):
                out[name] = kind
    return out


def _earlier_kind_error(text: str, values: list, pos: int) -> ParseError | None:
    """The first operand of the wrong kind before ``pos`` in a partial parse, if any.

    The tree builder finds such operands only in a complete parse; when the text also has a
    syntax error further on, this check of the parser's stack at that error reports the
    operand that comes first, as the old (typed) grammar did.
    """
    found: list[tuple[int, str, Tree]] = []
    _REPEATS = _repeat_helpers()  # noqa: N806 - a constant of this grammar

    def check(operand, needs: str) -> None:
        kind = _kind(operand)
        if isinstance(operand, Tree) and kind is not None and kind != needs:
            msg = _not_a_formula if needs == "formula" else _not_an_expression
            while operand.data == "paren":
                operand = operand.children[0]
            found.append((operand.meta.start_pos, msg(text, operand), operand))

    for i, value in enumerate(values):
        if isinstance(value, Token) and i > 0:  # an operator waiting for its right operand
            if value.type in _NEEDS_FORMULA:
                check(values[i - 1], "formula")
            elif value.type in _NEEDS_EXPR and not isinstance(values[i - 1], Token):
                check(values[i - 1], "expression")
        elif isinstance(value, Tree) and i > 0 and value.data in _REPEATS:
            # lark's helper for '(_AND until_f)+' etc. holds the operands after the first
            check(values[i - 1], _REPEATS[value.data])
    stack = [v for v in values if isinstance(v, Tree)]
    while stack:
        node = stack.pop()
        if node.data in _REPEATS:
            for child in node.children:
                check(child, _REPEATS[node.data])
        for rules, needs in ((_FORMULA_OPERANDS, "formula"), (_EXPR_OPERANDS, "expression")):
            if node.data in rules:
                idx = rules[node.data]
                for j in range(len(node.children)) if idx is None else idx:
                    if j < len(node.children):
                        check(node.children[j], needs)
        stack.extend(c for c in node.children if isinstance(c, Tree))
    found = [f for f in found if not f[2].meta.empty and f[0] < pos]
    if not found:
        return None
    _, message, operand = min(found, key=lambda f: f[0])
    return _error_at(text, message, operand)


def _syntax_error(text: str, e: UnexpectedInput) -> ParseError:
    at_end = isinstance(e, UnexpectedEOF) or (
        isinstance(e, UnexpectedToken) and e.token.type == "$END"
    )
    if at_end:
        if _only_comments(text):
            return ParseError("empty specification: expected a formula", text, 1, 1)
        end = _content_end(text)
        interactive = _prefix_parser(text, None)
        earlier = _earlier_kind_error(text, interactive.parser_state.value_stack, end)
        if earlier is not None:
            return earlier
        return _error_at(
            text,
            f"unexpected end of input; expected {_describe_expected(_expected(interactive))}",
            (end, end + 1),
        )
    pos = int(e.token.start_pos if isinstance(e, UnexpectedToken) else e.pos_in_stream or 0)
    interactive = _prefix_parser(text, pos)
    earlier = _earlier_kind_error(text, interactive.parser_state.value_stack, pos)
    if earlier is not None:
        return earlier
    m = _WORD.match(text, pos)
    bad = m.group(0) if m else text[pos : pos + 1]
    expected = _expected(interactive)
    return _error_at(
        text, f"unexpected {bad!r}; expected {_describe_expected(expected)}", (pos, pos + len(bad))
    )


def _expected_at(text: str, pos: int | None) -> set[str]:
    """The terminals that may follow the tokens of ``text`` that start before ``pos``."""
    return _expected(_prefix_parser(text, pos))


def _prefix_parser(text: str, pos: int | None):
    """A lark interactive parser fed with the tokens of ``text`` that start before ``pos``.

    The LALR tables' own expected set at an error is not exact (LALR merges the lookaheads of
    states with the same core, e.g. it would allow ')' after a name at the top level), so the
    tokens before the error are fed again to a fresh interactive parser and each terminal is
    tried there (``accepts``), which is exact. Run only on the error path. ``None`` means the
    whole text (an error at the end of input). The end of input itself is not listed.
    """
    parser = get_parser()
    interactive = parser.parse_interactive(text)
    try:
        for tok in parser.lex(text):
            if pos is not None and (tok.start_pos or 0) >= pos:
                break
            interactive.feed_token(tok)
    except UnexpectedCharacters:
        pass  # the lexer stops at the bad character; everything before it was fed
    return interactive


def _expected(interactive) -> set[str]:
    """The terminals an interactive parser can take next (see ``_prefix_parser``)."""
    expected = {t for t in interactive.accepts() - {"$END"} if _kind_fits(interactive, t)}
    if _in_expression(interactive.parser_state.value_stack):
        expected -= _FORMULA_START
    return expected


#: Tokens after which an operand (maybe after some '(') must be an expression.
_EXPR_OPERATORS = {"MINUS", "PLUS", "STAR", "SLASH", "CMP", "COMMA", "LSQB"}


def _in_expression(values: list) -> bool:
    """Whether the operand about to start must be an expression (``x + (``, ``norm(``)."""
    i = len(values) - 1
    while i >= 0 and isinstance(values[i], Token) and values[i].type == "LPAR":
        i -= 1
    prev = values[i] if i >= 0 else None
    if not isinstance(prev, Token):
        return False
    return prev.type in _EXPR_OPERATORS or (prev.type == "NAME" and i < len(values) - 1)


#: Terminals whose left operand must be a formula, and those whose left operand must be an
#: expression (when they follow an operand; a unary '-' follows an operator, which is neither).
_NEEDS_FORMULA = {"_AND", "_OR", "_IMPLIES", "_UNTIL"}
_NEEDS_EXPR = {"CMP", "PLUS", "MINUS", "STAR", "SLASH"}


def _kind_fits(interactive, terminal: str) -> bool:
    """Whether ``terminal`` may follow, given the kind of the operand before it.

    The grammar derives formulas and expressions from the same rules, so after ``x + 1`` it
    accepts ``&`` (which the tree builder then refuses). To list only what can really follow,
    the terminal is fed to a copy of the parser, which reduces the operand on its left, and
    that operand's kind is checked.
    """
    if terminal not in _NEEDS_FORMULA | _NEEDS_EXPR:
        return True
    try:
        trial = interactive.copy(deepcopy_values=False)  # the values are not changed
    except TypeError:  # pragma: no cover - lark < 1.2 has no deepcopy_values
        trial = interactive.copy()
    try:
        trial.feed_token(Token(terminal, ""))
    except UnexpectedInput:  # pragma: no cover - accepts() said it is accepted
        return True
    values = trial.parser_state.value_stack
    kind = _kind(values[-2]) if len(values) >= 2 else None
    if terminal in _NEEDS_FORMULA:
        return kind != "expression"
    return kind != "formula"


def _kind(value) -> str | None:
    """'formula', 'expression', or None (a bare name, which may be both, or not an operand)."""
    while isinstance(value, Tree) and value.data == "paren":
        value = value.children[0]
    if isinstance(value, Token):
        return "expression" if value.type == "NUMBER" else None
    if value.data == "var":
        return None
    if value.data in ("not_", "eventually", "always") and _kind(value.children[-1]) == "expression":
        return "expression"  # '!2.5' cannot be continued by '&': it is already wrong
    if value.data in _EXPR_RULES:
        return "expression"
    if value.data in _FORMULA_RULES:
        return "formula"
    return None


def _only_comments(text: str) -> bool:
    return all(not ln.strip() or ln.lstrip().startswith("#") for ln in text.split("\n"))


def _content_end(text: str) -> int:
    """Position just after the last character that is not whitespace or a comment."""
    lines = text.split("\n")
    offset = len(text)
    for ln in reversed(lines):
        offset -= len(ln)
        body = ln.split("#", 1)[0].rstrip()
        if body:
            return offset + len(body)
        offset -= 1  # the newline before this line
    return 0


# ---------------------------------------------------------------------------- tree -> AST


class _Builder:
    """Turn a lark parse tree into AST nodes, inlining ``let`` bindings."""

    def __init__(self, text: str, signals: frozenset[str] | None,
                 aliases: dict[str, tuple[str, ...]] | None = None):
        self.text = text
        self.signals = signals
        self.aliases = aliases or {}
        self.env: dict[str, Formula | Expr] = {}
        self.defined_at: dict[str, Token] = {}
        self.used_signals: dict[str, Token] = {}

    # -- helpers
    def error(self, message: str, where, cls=ParseError) -> ParseError:
        return _error_at(self.text, message, where, cls)

    def make(self, where, cls, *args, **kwargs):
        """Build a node; a FormulaError or ExprError becomes a ParseError at ``where``."""
        try:
            return cls(*args, span=_span(where), **kwargs)
        except (FormulaError, ExprError) as e:
            raise self.error(str(e), where) from None

    def where_defined(self, name: str) -> str:
        tok = self.defined_at[name]
        return f"line {tok.line}, column {tok.column}"

    # -- program
    def build(self, tree: Tree) -> Formula:
        *lets, body = tree.children
        for let in lets:
            self.let(let)
        return self.formula(body)

    def let(self, tree: Tree) -> None:
        name_tok, body = tree.children
        name = str(name_tok)
        if name in self.env:
            raise self.error(
                f"{name!r} is already defined (at {self.where_defined(name)}); "
                "a let name cannot be redefined",
                name_tok,
            )
        if self.signals is not None and name in self.signals:
            raise self.error(f"let {name!r} would hide the signal {name!r}", name_tok)
        if name in self.used_signals:
            used = self.used_signals[name]
            raise self.error(
                f"{name!r} is already used as a signal (at line {used.line}, column "
                f"{used.column}); a let name cannot also be a signal",
                name_tok,
            )
        inner = body
        while inner.data == "paren":
            inner = inner.children[0]
        if inner.data == "var":
            # A bare name is a formula or an expression: decide by what it is bound to.
            tok = inner.children[0]
            bound = self.env.get(str(tok))
            value = bound if isinstance(bound, Formula) else self.var(tok)  # type: ignore[arg-type]
        elif inner.data in _EXPR_RULES:
            value = self.expr(body)
        else:
            value = self.formula(body)
        if isinstance(value, Formula):
            value = dataclasses.replace(value, label=name)  # type: ignore[type-var]
        self.env[name] = value
        self.defined_at[name] = name_tok  # type: ignore[assignment]

    # -- formulas
    def formula(self, tree: Tree) -> Formula:
        # The grammar derives formulas and expressions from the same rules (see
        # grammar.lark); here an operand that must be a formula is checked to be one.
        handler = _FORMULA_RULES.get(tree.data)
        if handler is not None:
            return handler(self, tree)
        if tree.data == "var":  # a bare name: a let-bound formula or an error
            return self.f_name(tree)
        if tree.data in _EXPR_RULES:
            raise self.error(_not_a_formula(self.text, tree), tree)
        raise self.error(  # pragma: no cover - the grammar has no other rules
            f"internal error: unexpected rule {tree.data!r}", tree
        )


    def f_true(self, tree):
        return TrueF(span=_span(tree))

    def f_false(self, tree):
        return Not(TrueF(span=_span(tree)), span=_span(tree))

    def f_paren(self, tree):
        return self.formula(tree.children[0])

    def f_name(self, tree):
        tok = tree.children[0]
        name = str(tok)
        bound = self.env.get(name)
        if isinstance(bound, Formula):
            return bound
        if bound is not None:
            raise self.error(
                f"{name!r} is an expression (defined at {self.where_defined(name)}), not a "
                f"formula; compare it to get one, e.g. '{name} > 0'",
                tok,
            )
        if (self.signals is not None and name in self.signals) or name in self.used_signals:
            raise self.error(
                f"{name!r} is a signal, not a formula; compare it to get one, e.g. '{name} > 0'",
                tok,
            )
        formulas = sorted(n for n, v in self.env.items() if isinstance(v, Formula))
        if formulas:
            msg = f"unknown name {name!r}; defined names: {', '.join(formulas)}"
            close = difflib.get_close_matches(name, formulas, n=1)
            if close:
                msg += f" (did you mean {close[0]!r}?)"
        else:
            msg = (
                f"unknown name {name!r}; no formula is defined with let "
                f"(a signal must be compared, e.g. '{name} > 0')"
            )
        raise self.error(msg, tok)

    def f_predicate(self, tree):
        lhs, op, rhs = tree.children
        return self.make(tree, Predicate, self.expr(lhs), str(op), self.expr(rhs))

    def f_not(self, tree):
        return self.make(tree, Not, self.formula(tree.children[0]))

    def f_and(self, tree):
        return self.make(tree, And, tuple(self.formula(c) for c in tree.children))

    def f_or(self, tree):
        return self.make(tree, Or, tuple(self.formula(c) for c in tree.children))

    def f_implies(self, tree):
        left, right = tree.children
        return self.make(tree, Implies, self.formula(left), self.formula(right))

    def f_eventually(self, tree):
        interval, operand = tree.children
        a, b = self.interval(interval)
        return self.make(tree, Eventually, self.formula(operand), a, b)

    def f_always(self, tree):
        interval, operand = tree.children
        a, b = self.interval(interval)
        return self.make(tree, Always, self.formula(operand), a, b)

    def f_until(self, tree):
        left, interval, right = tree.children
        a, b = self.interval(interval)
        return self.make(tree, Until, self.formula(left), self.formula(right), a, b)

    def interval(self, tree: Tree) -> tuple[float, float]:
        a, b = (self.time(t) for t in tree.children)
        if a < 0:
            raise self.error(
                f"interval start must be >= 0, got [{fmt_time(a)}, {fmt_time(b)}]", tree
            )
        if a > b:
            raise self.error(f"interval needs a <= b, got [{fmt_time(a)}, {fmt_time(b)}]", tree)
        return a, b

    def time(self, tree: Tree) -> float:
        tok = tree.children[0]
        v = self.number(tok)  # type: ignore[arg-type]
        return -v if tree.data == "neg_time" else v

    def number(self, tok: Token) -> float:
        v = float(tok)
        if not math.isfinite(v):
            raise self.error(f"number {str(tok)!r} is too large", tok)
        return v

    # -- expressions
    def expr(self, tree: Tree) -> Expr:
        handler = _EXPR_RULES.get(tree.data)
        if handler is not None:
            return handler(self, tree)
        if tree.data in _FORMULA_RULES:
            raise self.error(_not_an_expression(self.text, tree), tree)
        raise self.error(  # pragma: no cover - the grammar has no other rules
            f"internal error: unexpected rule {tree.data!r}", tree
        )

    def var(self, tok: Token) -> Expr:
        name = str(tok)
        bound = self.env.get(name)
        if isinstance(bound, Expr):
            return bound
        if bound is not None:
            raise self.error(
                f"{name!r} is a formula (defined at {self.where_defined(name)}); it cannot be "
                "used inside an expression",
                tok,
            )
        if name in self.aliases:
            sp = _span(tok)
            return Vector(tuple(self.var_component(c, tok) for c in self.aliases[name]),
                          span=sp)
        if self.signals is not None and name not in self.signals:
            known = ", ".join(sorted(self.signals) + sorted(self.aliases)) or "(none)"
            msg = f"unknown signal {name!r}; known signals: {known}"
            close = difflib.get_close_matches(name, sorted(self.signals), n=1)
            if close:
                msg += f" (did you mean {close[0]!r}?)"
            raise self.error(msg, tok, UnknownSignalError)
        self.used_signals.setdefault(name, tok)
        return Var(name, span=_span(tok))

    def var_component(self, name: str, tok: Token) -> Var:
        """One component of an alias: a signal (checked against ``signals`` when given)."""
        if self.signals is not None and name not in self.signals:
            raise self.error(f"alias {str(tok)!r} names {name!r}, which is not a known signal",
                             tok, UnknownSignalError)
        return Var(name, span=_span(tok))

    def e_var(self, tree):
        return self.var(tree.children[0])

    def e_number(self, tree):
        return Const(self.number(tree.children[0]), span=_span(tree))

    def e_neg_number(self, tree):
        return Const(-self.number(tree.children[0]), span=_span(tree))

    def e_neg(self, tree):
        return self.make(tree, Neg, self.expr(tree.children[0]))

    def e_paren(self, tree):
        return self.expr(tree.children[0])

    def e_call(self, tree):
        fn_tok, arg = tree.children
        fn = str(fn_tok)
        if fn not in FUNCTIONS:
            raise self.error(
                f"unknown function {fn!r}; known functions: {', '.join(sorted(FUNCTIONS))}",
                fn_tok,
            )
        return self.make(tree, Call, fn, self.expr(arg))

    def e_vector(self, tree):
        return self.make(tree, Vector, tuple(self.expr(c) for c in tree.children))

    def _binop(self, tree, op):
        left, right = tree.children
        return self.make(tree, BinOp, op, self.expr(left), self.expr(right))

    def e_add(self, tree):
        return self._binop(tree, "+")

    def e_sub(self, tree):
        return self._binop(tree, "-")

    def e_mul(self, tree):
        return self._binop(tree, "*")

    def e_div(self, tree):
        return self._binop(tree, "/")


_FORMULA_RULES = {
    "true": _Builder.f_true,
    "false": _Builder.f_false,
    # "paren" is in both tables: its kind is its content's, checked by formula() / expr().
    "paren": _Builder.f_paren,
    "predicate": _Builder.f_predicate,
    "not_": _Builder.f_not,
    "and_": _Builder.f_and,
    "or_": _Builder.f_or,
    "implies": _Builder.f_implies,
    "eventually": _Builder.f_eventually,
    "always": _Builder.f_always,
    "until": _Builder.f_until,
}

_EXPR_RULES = {
    "var": _Builder.e_var,
    "number": _Builder.e_number,
    "neg_number": _Builder.e_neg_number,
    "neg": _Builder.e_neg,
    "paren": _Builder.e_paren,
    "call": _Builder.e_call,
    "vector": _Builder.e_vector,
    "add": _Builder.e_add,
    "sub": _Builder.e_sub,
    "mul": _Builder.e_mul,
    "div": _Builder.e_div,
}
