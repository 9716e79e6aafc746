"""Tests of the STL grammar, parser and printer (stlcontrol.stl.parser / printer)."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from stlcontrol.errors import ParseError, UnknownSignalError
from stlcontrol.stl.ast import (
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
)
from stlcontrol.stl.expr import BinOp, Call, Const, Neg, Var, Vector
from stlcontrol.stl.parser import MAX_NESTING, parse
from stlcontrol.stl.printer import expr_to_text, to_text

X, Y, Z = Var("x"), Var("y"), Var("z")
A = Predicate(X, ">", Const(0))
B = Predicate(Y, ">", Const(0))
C = Predicate(Z, ">", Const(0))
LETS = "let a = x > 0; let b = y > 0; let c = z > 0;\n"

CASE_STUDY = """\
# Case study of the paper (Section IV)
let p = [x, y];
let reach1 = norm(p - [10, 5]) <= 1.5;
let reach2 = norm(p - [10, 15]) <= 1.5;
let reach3 = norm(p - [0, 15]) <= 1.5;
let avoid1 = norm(p - [5, 3]) >= 2.5;
let avoid2 = norm(p - [5, 15]) >= 2.5;
F[40, 60] reach1 & F[80, 100] reach2 & G[0, 150] avoid1 & avoid2 U[100, 150] reach3
"""


def ball(cx: float, cy: float, op: str, r: float) -> Predicate:
    center = Vector((Const(cx), Const(cy)))
    return Predicate(Call("norm", BinOp("-", Vector((X, Y)), center)), op, Const(r))


def parse_abc(body: str) -> Formula:
    return parse(LETS + body)


# ---------------------------------------------------------------------------- spellings


@pytest.mark.parametrize(
    "short, long, expected",
    [
        ("F[0, 5] a", "eventually[0, 5] a", Eventually(A, 0, 5)),
        ("G[1, 2] a", "always[1, 2] a", Always(A, 1, 2)),
        ("a U[0, 3] b", "a until[0, 3] b", Until(A, B, 0, 3)),
        ("a & b", "a and b", And((A, B))),
        ("a | b", "a or b", Or((A, B))),
        ("!a", "not a", Not(A)),
        ("~a", "not a", Not(A)),
        ("a -> b", "a implies b", Implies(A, B)),
        ("F[40:60] a", "eventually[40, 60] a", Eventually(A, 40, 60)),
        ("false", "!true", Not(TrueF())),
        ("true & a", "true and a", And((TrueF(), A))),
    ],
)
def test_spellings_parse_to_the_same_ast(short, long, expected):
    assert parse_abc(short) == expected
    assert parse_abc(long) == expected


def test_keywords_need_a_word_boundary():
    # 'notx' and 'andy' are signal names, not keywords followed by a name.
    assert parse("notx > 0") == Predicate(Var("notx"), ">", Const(0))
    assert parse("x > 0 & andy < 1") == And((A, Predicate(Var("andy"), "<", Const(1))))
    with pytest.raises(ParseError):
        parse("F > 0")  # keywords are not signal names


def test_comments_and_whitespace_are_free():
    text = "# header\nlet a = x > 0;  # first\n\n\tF[0,\n 5]   # split interval\n a\n# tail"
    assert parse(text) == Eventually(A, 0, 5)


# ---------------------------------------------------------------------------- precedence


@pytest.mark.parametrize(
    "body, expected",
    [
        ("a & b | c", Or((And((A, B)), C))),
        ("a | b & c", Or((A, And((B, C))))),
        ("a -> b -> c", Implies(A, Implies(B, C))),
        ("(a -> b) -> c", Implies(Implies(A, B), C)),
        ("a | b -> c", Implies(Or((A, B)), C)),
        ("!a & b", And((Not(A), B))),
        ("!(a & b)", Not(And((A, B)))),
        ("!!a", Not(Not(A))),
        ("F[0, 1] a U[0, 2] b", Until(Eventually(A, 0, 1), B, 0, 2)),
        ("a U[0, 1] b & c", And((Until(A, B, 0, 1), C))),
        ("a U[0, 1] b U[2, 3] c", Until(A, Until(B, C, 2, 3), 0, 1)),
        ("(a U[0, 1] b) U[2, 3] c", Until(Until(A, B, 0, 1), C, 2, 3)),
        ("G[0, 1] F[2, 3] a", Always(Eventually(A, 2, 3), 0, 1)),
        ("a & b & c", And((A, B, C))),
        ("(a & b) & c", And((And((A, B)), C))),
        ("a & (b & c)", And((A, And((B, C))))),
        ("a | b | c", Or((A, B, C))),
        ("(a | b) | c", Or((Or((A, B)), C))),
        ("F[0, 1] x + 1 > 0", Eventually(Predicate(BinOp("+", X, Const(1)), ">", Const(0)), 0, 1)),
    ],
)
def test_formula_precedence(body, expected):
    got = parse_abc(body)
    assert got == expected


@pytest.mark.parametrize(
    "text, expected",
    [
        ("x - y - z", BinOp("-", BinOp("-", X, Y), Z)),
        ("x - (y - z)", BinOp("-", X, BinOp("-", Y, Z))),
        ("x + y * z", BinOp("+", X, BinOp("*", Y, Z))),
        ("(x + y) * z", BinOp("*", BinOp("+", X, Y), Z)),
        ("x / y / z", BinOp("/", BinOp("/", X, Y), Z)),
        ("-x * y", BinOp("*", Neg(X), Y)),
        ("-(x * y)", Neg(BinOp("*", X, Y))),
        ("-1", Const(-1)),
        ("-(1)", Neg(Const(1))),
        ("--1", Neg(Const(-1))),
        ("2 * -3", BinOp("*", Const(2), Const(-3))),
        ("1e-3", Const(0.001)),
        ("2.5E+2", Const(250)),
        (
            "abs(x) + sqrt(y) + exp(z)",
            BinOp("+", BinOp("+", Call("abs", X), Call("sqrt", Y)), Call("exp", Z)),
        ),
        (
            "norm([x, y] - [1, -2])",
            Call("norm", BinOp("-", Vector((X, Y)), Vector((Const(1), Const(-2))))),
        ),
    ],
)
def test_expression_precedence(text, expected):
    assert parse(f"{text} <= 0") == Predicate(expected, "<=", Const(0))


# ---------------------------------------------------------------------------- the paper


def test_case_study_parses_to_the_expected_structure():
    phi = parse(CASE_STUDY)
    reach1 = ball(10, 5, "<=", 1.5)
    reach2 = ball(10, 15, "<=", 1.5)
    reach3 = ball(0, 15, "<=", 1.5)
    avoid1 = ball(5, 3, ">=", 2.5)
    avoid2 = ball(5, 15, ">=", 2.5)
    expected = And(
        (
            Eventually(reach1, 40, 60),
            Eventually(reach2, 80, 100),
            Always(avoid1, 0, 150),
            Until(avoid2, reach3, 100, 150),
        )
    )
    assert phi == expected
    assert isinstance(phi, And) and len(phi.operands) == 4
    f1, f2, g, u = phi.operands
    assert (f1.a, f1.b, f2.a, f2.b, g.a, g.b, u.a, u.b) == (40, 60, 80, 100, 0, 150, 100, 150)
    # let names become labels, spans point into the text
    assert [f1.operand.label, f2.operand.label, g.operand.label] == ["reach1", "reach2", "avoid1"]
    assert (u.left.label, u.right.label) == ("avoid2", "reach3")
    line, column, start, end = f1.span
    assert (line, column) == (8, 1)
    assert CASE_STUDY[start:end] == "F[40, 60] reach1"
    assert CASE_STUDY[slice(*u.span[2:])] == "avoid2 U[100, 150] reach3"
    assert phi.signals() == {"x", "y"}
    assert parse(CASE_STUDY, signals=["x", "y"]) == expected


def test_let_aliases_and_expression_bindings():
    phi = parse("let a = x > 0; let b = a; let q = [x, y]; let r = (q); b & norm(r) < 1")
    assert phi == And((A, Predicate(Call("norm", Vector((X, Y))), "<", Const(1))))
    assert phi.operands[0].label == "b"
    assert parse("let k = 2; x * k >= k") == Predicate(BinOp("*", X, Const(2)), ">=", Const(2))


def test_let_bound_conjunction_is_not_merged():
    phi = parse("let ab = x > 0 & y > 0; ab & z > 0")
    assert phi == And((And((A, B)), Predicate(Z, ">", Const(0))))
    assert parse(to_text(phi)) == phi


# ---------------------------------------------------------------------------- printer


@pytest.mark.parametrize(
    "phi, text",
    [
        (Eventually(A, 40, 60), "F[40, 60] (x > 0)"),
        (Always(Not(A), 0, 1.5), "G[0, 1.5] !(x > 0)"),
        (Until(A, B, 0, 2), "(x > 0) U[0, 2] (y > 0)"),
        (And((And((A, B)), C)), "((x > 0) & (y > 0)) & (z > 0)"),
        (Or((And((A, B)), C)), "(x > 0) & (y > 0) | (z > 0)"),
        (Implies(A, Implies(B, C)), "(x > 0) -> (y > 0) -> (z > 0)"),
        (Implies(Implies(A, B), C), "((x > 0) -> (y > 0)) -> (z > 0)"),
        (Not(Not(TrueF())), "!false"),
        (A, "x > 0"),
        (Predicate(X, "<=", Const(-1)), "x <= -1"),
        (Predicate(Neg(Const(1)), "<=", X), "-(1) <= x"),
        (Predicate(BinOp("-", X, Const(-0.1)), ">=", Const(0)), "x - (-0.1) >= 0"),
    ],
)
def test_printer_output(phi, text):
    assert to_text(phi) == text
    assert str(phi) == text
    assert parse(text) == phi


def test_printer_keeps_floats_exact():
    v = 0.1 + 0.2  # 0.30000000000000004
    phi = Eventually(Predicate(X, "<=", Const(v)), 0.1, v)
    back = parse(to_text(phi))
    assert back == phi
    assert back.b == v and back.operand.rhs.value == v


def test_negated_constant_round_trips():
    # "-1" reads back as the constant Const(-1), so Neg(Const(1)) must print as "-(1)",
    # both in the printer and in str() of the expression.
    e = Neg(Const(1))
    assert expr_to_text(e) == "-(1)" == str(e)
    assert parse(f"{expr_to_text(e)} < x").lhs == e
    assert parse(f"{e} < x").lhs == e
    assert parse("-1 < x").lhs == Const(-1)


# ---------------------------------------------------------------------------- round trip

_NUM = st.one_of(
    st.integers(-1000, 1000).map(float),
    st.floats(allow_nan=False, allow_infinity=False),
    st.sampled_from([0.1, -0.1, 1e-3, 2.5, -0.0, 1e20, 5e-324]),
)
_SCALAR_LEAF = st.one_of(st.sampled_from([X, Y, Z]), _NUM.map(Const))


def _vector(scalars, size):
    return st.tuples(*([scalars] * size)).map(Vector)


def _extend_scalar(s):
    vec2 = st.one_of(
        _vector(s, 2),
        st.tuples(st.sampled_from("+-*/"), _vector(s, 2), _vector(s, 2)).map(lambda t: BinOp(*t)),
        st.tuples(st.sampled_from("+-*/"), s, _vector(s, 2)).map(lambda t: BinOp(*t)),
        _vector(s, 2).map(Neg),
    )
    return st.one_of(
        s.map(Neg),
        st.tuples(st.sampled_from("+-*/"), s, s).map(lambda t: BinOp(*t)),
        st.tuples(st.sampled_from(["abs", "sqrt", "exp"]), s).map(lambda t: Call(*t)),
        vec2.map(lambda v: Call("norm", v)),
        _vector(s, 1),
    )


_SCALARS = st.recursive(_SCALAR_LEAF, _extend_scalar, max_leaves=4)
_BIG_SCALARS = st.recursive(_SCALAR_LEAF, _extend_scalar, max_leaves=10)
_PREDICATES = st.builds(Predicate, _SCALARS, st.sampled_from(["<=", ">=", "<", ">"]), _SCALARS)


@st.composite
def _interval(draw):
    a = draw(st.one_of(st.integers(0, 200).map(float), st.floats(0, 200), st.just(0.1)))
    b = a + draw(st.one_of(st.integers(0, 100).map(float), st.floats(0, 100)))
    return a, b


def _extend_formula(f):
    return st.one_of(
        f.map(Not),
        st.tuples(f, _interval()).map(lambda t: Eventually(t[0], *t[1])),
        st.tuples(f, _interval()).map(lambda t: Always(t[0], *t[1])),
        st.tuples(f, f, _interval()).map(lambda t: Until(t[0], t[1], *t[2])),
        st.lists(f, min_size=2, max_size=3).map(lambda xs: And(tuple(xs))),
        st.lists(f, min_size=2, max_size=3).map(lambda xs: Or(tuple(xs))),
        st.tuples(f, f).map(lambda t: Implies(*t)),
    )


FORMULAS = st.recursive(
    st.one_of(_PREDICATES, st.just(TrueF()), st.just(Not(TrueF()))),
    _extend_formula,
    max_leaves=6,
)

_SETTINGS = settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@_SETTINGS
@given(FORMULAS)
def test_print_parse_round_trip(phi):
    text = to_text(phi)
    back = parse(text)
    assert back == phi, text
    assert to_text(back) == text


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_BIG_SCALARS, _BIG_SCALARS)
def test_expression_print_parse_round_trip(lhs, rhs):
    text = f"{expr_to_text(lhs)} <= {expr_to_text(rhs)}"
    assert parse(text) == Predicate(lhs, "<=", rhs), text


@pytest.mark.parametrize(
    "e, text",
    [
        (BinOp("-", X, BinOp("-", Y, Z)), "x - (y - z)"),
        (BinOp("-", X, BinOp("+", Y, Z)), "x - (y + z)"),
        (BinOp("/", X, BinOp("*", Y, Z)), "x / (y * z)"),
        (BinOp("*", BinOp("+", X, Y), Z), "(x + y) * z"),
        (BinOp("+", BinOp("+", X, Y), Z), "x + y + z"),
        (BinOp("*", X, Neg(Y)), "x * -y"),
        (Neg(Neg(X)), "-(-x)"),
        (Neg(BinOp("+", X, Y)), "-(x + y)"),
        (BinOp("+", Const(-2), X), "(-2) + x"),
        (
            Call("norm", BinOp("-", Vector((X, Y)), Vector((Const(1), Const(2))))),
            "norm([x, y] - [1, 2])",
        ),
    ],
)
def test_expression_printer_output(e, text):
    assert expr_to_text(e) == text
    assert parse(f"{text} > 0").lhs == e


# ---------------------------------------------------------------------------- garbage


def _parse_or_parse_error(text, signals=None):
    try:
        result = parse(text, signals=signals)
    except ParseError as e:
        assert e.line >= 1 and e.column >= 1
        assert f"line {e.line}, column {e.column}:" in str(e)
        return None
    assert isinstance(result, Formula)
    return result


@settings(max_examples=150, deadline=None)
@given(st.text(max_size=60))
def test_random_text_raises_only_parse_error(text):
    _parse_or_parse_error(text)


_TOKENS = (
    "F G U eventually always until and or not implies true false let = ; [ ] , : ( ) & | ! ~ "
    "-> <= >= < > + - * / x y z p abs sqrt exp norm foo 0 1 2.5 1e-3 .5 # \n"
).split(" ")


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.sampled_from(_TOKENS), max_size=30),
    st.sampled_from([" ", ""]),
    st.sampled_from([None, ("x", "y")]),
)
def test_random_token_soup_raises_only_parse_error(tokens, sep, signals):
    phi = _parse_or_parse_error(sep.join(tokens), signals)
    if phi is not None:  # whatever parses also prints and parses back
        assert parse(to_text(phi)) == phi


def test_deep_nesting_is_a_parse_error_not_a_recursion_error():
    ok = "(" * MAX_NESTING + "x > 0" + ")" * MAX_NESTING
    assert parse(ok) == A
    with pytest.raises(ParseError, match="nested"):
        parse("(" * (MAX_NESTING + 1) + "x > 0" + ")" * (MAX_NESTING + 1))
    with pytest.raises(ParseError, match="nested"):
        parse("!" * 400 + "x > 0")
    with pytest.raises(ParseError, match="nested"):
        parse("-" * 400 + "x > 0")


# ---------------------------------------------------------------------------- error messages


def _caret_column(err: ParseError) -> int:
    """1-based column of the first caret in the rendered message."""
    caret_line = str(err).splitlines()[-1]
    return caret_line.index("^") - 2 + 1  # the excerpt is indented by two spaces


def test_syntax_error_has_line_column_and_caret():
    with pytest.raises(ParseError) as info:
        parse("F[0 1] x > 0")
    err = info.value
    assert (err.line, err.column) == (1, 5)
    assert str(err).startswith("line 1, column 5: unexpected '1'; expected ',' or ':'")
    assert str(err).splitlines()[1] == "  F[0 1] x > 0"
    assert _caret_column(err) == 5


def test_unclosed_interval_says_what_is_expected():
    with pytest.raises(ParseError, match=r"expected '\]'") as info:
        parse("let a = x > 0;\nF[0, 1 a")
    assert (info.value.line, info.value.column) == (2, 8)
    assert _caret_column(info.value) == 8


def test_unexpected_end_of_input_points_after_the_text():
    with pytest.raises(ParseError, match="end of input") as info:
        parse("x > 0 &\n  y <   # trailing comment\n\n")
    assert (info.value.line, info.value.column) == (2, 6)
    assert _caret_column(info.value) == 6


def test_empty_text_is_a_parse_error():
    for text in ["", "  \n", "# only a comment\n", "let a = x > 0;"]:
        with pytest.raises(ParseError):
            parse(text)


def test_bad_interval_points_at_the_interval():
    text = "let a = x > 0;\nF[0, 1] a &\n   G[60, 40] a"
    with pytest.raises(ParseError, match=r"interval needs a <= b, got \[60, 40\]") as info:
        parse(text)
    err = info.value
    assert (err.line, err.column) == (3, 5)
    assert str(err).splitlines()[-1] == "  " + " " * 4 + "^" * len("[60, 40]")
    with pytest.raises(ParseError, match=r"must be >= 0, got \[-1, 2\]"):
        parse("x > 0 U[-1, 2] y > 0")


def test_unknown_signal_lists_the_known_ones():
    with pytest.raises(UnknownSignalError) as info:
        parse("F[0, 1] x + q > 0", signals=["y", "x"])
    err = info.value
    assert isinstance(err, ParseError)
    assert "unknown signal 'q'; known signals: x, y" in str(err)
    assert (err.line, err.column) == (1, 13)
    assert _caret_column(err) == 13
    # without a signal list every name is a signal
    assert parse("F[0, 1] x + q > 0").signals() == {"x", "q"}


def test_unknown_formula_name_lists_defined_names():
    text = "let reach1 = x > 0; let reach2 = y > 0; let p = [x, y];\nreach1 & reach4"
    with pytest.raises(ParseError) as info:
        parse(text)
    msg = str(info.value)
    assert "unknown name 'reach4'; defined names: reach1, reach2" in msg
    assert "p" not in msg.split("defined names:")[1].split("(")[0]  # p is an expression
    assert (info.value.line, info.value.column) == (2, 10)


def test_let_redefinition_is_an_error():
    with pytest.raises(ParseError, match="'a' is already defined") as info:
        parse("let a = x > 0;\nlet a = y > 0;\na")
    assert (info.value.line, info.value.column) == (2, 5)
    with pytest.raises(ParseError, match="hide the signal"):
        parse("let x = y > 0; x", signals=["x", "y"])


@pytest.mark.parametrize(
    "text, message",
    [
        ("foo(x) > 0", "unknown function 'foo'"),
        ("[x, y] > 0", "must be scalars"),
        ("[x, y] - [1, 2, 3] > 0", "vector sizes differ"),
        ("let p = [x, y]; p", "'p' is an expression"),
        ("let a = x > 0; a + 1 > 0", "'a' is a formula"),
        ("x", "unknown name 'x'"),
        ("1e999 > x", "too large"),
    ],
)
def test_semantic_errors_are_parse_errors(text, message):
    with pytest.raises(ParseError, match=message) as info:
        parse(text)
    assert type(info.value) is ParseError
    assert "^" in str(info.value)


def test_system_aliases_expand_to_vectors_and_let_takes_precedence():
    aliases = {"p": ("x", "y")}
    phi = parse("F[0, 1] (norm(p - [1, 2]) <= 1)", signals={"x", "y"}, aliases=aliases)
    assert phi == parse("F[0, 1] (norm([x, y] - [1, 2]) <= 1)")
    assert phi.signals() == {"x", "y"}
    own = parse("let p = [y, x]; F[0, 1] (norm(p - [1, 2]) <= 1)", signals={"x", "y"},
                aliases=aliases)
    assert own == parse("F[0, 1] (norm([y, x] - [1, 2]) <= 1)")
    with pytest.raises(UnknownSignalError, match="known signals: x, y, p"):
        parse("F[0, 1] (norm(q - [1, 2]) <= 1)", signals={"x", "y"}, aliases=aliases)


def test_expand_aliases_rewrites_every_node_and_keeps_labels():
    from stlcontrol.stl.rewrite import expand_aliases

    phi = parse("let r = norm(p - [1, 2]) <= 1; F[0, 1] r & (p - p + [0, 0] >= 0 | false) -> "
                "G[0, 2] !(norm(-p) >= 3)".replace("p - p + [0, 0] >= 0", "norm(p) >= 0"))
    out = expand_aliases(phi, {"p": ("x", "y")})
    assert out.signals() == {"x", "y"}
    assert "p" not in str(out) and str(out).count("[x, y]") == 3
    assert out.left.operands[0].operand.label == "r"
    assert expand_aliases(out, {"p": ("x", "y")}) is out  # nothing left to expand


# ---------------------------------------------------------------------------- long formulas


def _timed(fn, *args):
    import time

    t0 = time.perf_counter()
    try:
        return fn(*args), time.perf_counter() - t0
    except ParseError as e:
        return e, time.perf_counter() - t0


def _uncached_parse(text):
    from stlcontrol.stl.parser import _parse_cached

    return _parse_cached.__wrapped__(text, None)


def test_2000_predicate_conjunction_parses_fast_and_flat():
    text = " & ".join(f"s{i} >= {i}" for i in range(2000))
    phi, seconds = _timed(_uncached_parse, text)
    assert isinstance(phi, And) and len(phi.operands) == 2000
    assert phi.operands[1999] == Predicate(Var("s1999"), ">=", Const(1999))
    assert seconds < 2.0, f"2000-predicate conjunction took {seconds:.2f} s"  # Earley: ~10 s


def test_paper_spec_parses_in_milliseconds():
    best = min(_timed(_uncached_parse, CASE_STUDY)[1] for _ in range(5))
    assert best < 0.05, f"paper spec took {best * 1e3:.1f} ms"  # Earley: ~50 ms


@pytest.mark.parametrize("op, cls", [("&", And), ("|", Or), ("and", And), ("or", Or)])
def test_3000_operand_and_or_chains_are_not_nesting(op, cls):
    phi = _uncached_parse(f" {op} ".join(f"x > {i}" for i in range(3000)))
    assert isinstance(phi, cls) and len(phi.operands) == 3000


@pytest.mark.parametrize("text", ["!" * 1000 + "x > 0", "(" * 1000 + "x > 0" + ")" * 1000,
                                  "G[0, 1] " * 1000 + "x > 0", "-" * 1000 + "x > 0"])
def test_1000_deep_nesting_is_refused_fast_with_a_parse_error(text):
    err, seconds = _timed(_uncached_parse, text)
    assert isinstance(err, ParseError), err
    assert "nested more than" in str(err)
    assert err.line == 1 and err.column >= 1 and "^" in str(err)
    assert seconds < 1.0, f"refusing took {seconds:.2f} s"


@pytest.mark.parametrize("op, name", [("->", "'->'"), ("U[0, 1]", "'U'")])
def test_long_right_associative_chains_are_refused_with_a_clear_message(op, name):
    short = _uncached_parse(f" {op} ".join(["x > 0", "y > 0", "z > 0"]))
    assert short == (Implies(A, Implies(B, C)) if op == "->" else Until(A, Until(B, C, 0, 1), 0, 1))
    ok = _uncached_parse(f" {op} ".join(f"x > {i}" for i in range(100)))
    depth = 0
    while isinstance(ok, (Implies, Until)):
        ok, depth = (ok.right, depth + 1)
    assert depth == 99 and ok == Predicate(X, ">", Const(99))
    text = f" {op} ".join(f"x > {i}" for i in range(3000))
    err, seconds = _timed(_uncached_parse, text)
    assert isinstance(err, ParseError), err
    assert f"a chain of {name}" in err.reason and "right-associative" in err.reason
    assert err.line == 1 and "^" in str(err)
    assert seconds < 2.0, f"refusing took {seconds:.2f} s"  # Earley: over 100 s


def test_long_sum_is_refused_with_a_chain_message():
    assert len(_uncached_parse(" + ".join(["x"] * 100) + " > 0").signals()) == 1
    with pytest.raises(ParseError, match=r"a chain of '\+' and '-' \(left-associative"):
        _uncached_parse(" + ".join(["x"] * 300) + " > 0")
    with pytest.raises(ParseError) as info:
        _uncached_parse("!" * 300 + "x > 0 -> y > 0")  # not a chain: the plain message
    assert info.value.reason == "formula is nested more than 256 levels deep"


# ---------------------------------------------------------------------------- kinds, LALR errors


@pytest.mark.parametrize(
    "text, message, column",
    [
        ("x + 1 & y > 0", "'x + 1' is an expression, not a formula", 1),
        ("F[0, 1] 3", "'3' is an expression, not a formula", 9),
        ("(x > 0) + 1 > 0", "'x > 0' is a formula; it cannot be used inside an expression", 2),
        ("norm((x > 0)) < 1", "'x > 0' is a formula; it cannot be used inside an expression", 7),
        ("let k = x + 1; k & y > 0", "'k' is an expression", 16),
    ],
)
def test_an_operand_of_the_wrong_kind_is_a_parse_error_at_the_operand(text, message, column):
    with pytest.raises(ParseError) as info:
        parse(text)
    assert message in info.value.reason
    assert (info.value.line, info.value.column) == (1, column)
    assert _caret_column(info.value) == column


@pytest.mark.parametrize(
    "text, expected",
    [
        # after an expression only what continues an expression (no '&': LALR's own table
        # would list it, and ')' at the top level)
        ("0 = 1", "expected a comparison (<=, >=, <, >), '+', '-', '*' or '/'"),
        ("(x > 0) = 1", "expected '&', '|', '->' or 'U[a, b]'"),
        ("x - (", "expected an expression"),
        ("norm((", "expected an expression"),
        ("x > 0 & (", "expected a formula"),
        ("x > 0 ) & y > 0", "expected '&', '|', '->', 'U[a, b]', '+', '-', '*' or '/'"),
        ("x @ 1", "expected a comparison (<=, >=, <, >), '&', '|', '->', 'U[a, b]', '+', '-', "
                  "'*', '/' or '('"),
    ],
)
def test_syntax_errors_list_exactly_what_may_follow(text, expected):
    with pytest.raises(ParseError) as info:
        parse(text)
    assert str(info.value).splitlines()[0].endswith(expected), str(info.value)


@pytest.mark.parametrize(
    "text, message, column",
    [
        ("1 & & x > 0", "'1' is an expression, not a formula", 1),
        ("x + 1 & y > 0 & &", "'x + 1' is an expression, not a formula", 1),
        ("x > 0 | y + 1 | |", "'y + 1' is an expression, not a formula", 9),
        ("norm((x > 0)) < 1 &", "'x > 0' is a formula; it cannot be used inside an expression", 7),
    ],
)
def test_a_wrong_kind_operand_before_a_syntax_error_is_reported_first(text, message, column):
    with pytest.raises(ParseError) as info:
        parse(text)
    assert message in info.value.reason
    assert (info.value.line, info.value.column) == (1, column)
