"""Fragment membership and the decomposition (Problem 1, Lemma 1, Theorem 1)."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import stlcontrol as sc
from stlcontrol.stl.ast import Always, And, Eventually, Implies, Not, Or, Predicate, TrueF, Until
from stlcontrol.stl.decompose import check_fragment, decompose

PAPER = """
let p = [x, y];
let reach1 = norm(p - [10, 5]) <= 1.5;
let reach2 = norm(p - [10, 15]) <= 1.5;
let reach3 = norm(p - [0, 15]) <= 1.5;
let avoid1 = norm(p - [5, 3]) >= 2.5;
let avoid2 = norm(p - [5, 15]) >= 2.5;
F[40, 60] reach1 & F[80, 100] reach2 & G[0, 150] avoid1 & avoid2 U[100, 150] reach3
"""


def test_paper_decomposition_standard_and_paper_until():
    dec = decompose(PAPER)
    assert [(t.name, t.a, t.b, t.origin) for t in dec.eventually] == [
        ("reach1", 40, 60, "eventually"), ("reach2", 80, 100, "eventually"),
        ("reach3", 100, 150, "until")]
    assert [(t.name, t.a, t.b, t.origin) for t in dec.always] == [
        ("avoid1", 0, 150, "always"), ("avoid2", 0, 150, "until")]
    # The paper's own rewriting keeps the Until's start for the G half.
    dec_p = decompose(PAPER, until="paper")
    assert [(t.name, t.a, t.b) for t in dec_p.always] == [("avoid1", 0, 150),
                                                          ("avoid2", 100, 150)]
    # Each task's predicates are the original predicate nodes.
    assert isinstance(dec.eventually[0].predicates[0], Predicate)
    assert dec.eventually[0].predicates[0] == sc.parse(PAPER).operands[0].operand


def test_conjunction_and_negation_inside_psi():
    dec = decompose("G[0, 5] (x >= 0 & !(y >= 2) & true) & F[1, 2] (x <= 3 & y >= 1)")
    g = dec.always[0]
    assert len(g.predicates) == 3
    assert isinstance(g.predicates[1], Not) and isinstance(g.predicates[2], TrueF)
    assert g.is_conjunction
    # h of a negated predicate is -h; of true it is 1
    env = {"x": np.array([1.0]), "y": np.array([0.5])}
    vals = [float(np.asarray(h.evaluate(env))[0]) if np.ndim(h.evaluate(env)) else
            float(h.evaluate(env)) for h in g.h_exprs]
    assert vals == [1.0, 1.5, 1.0]
    assert len(dec.eventually[0].predicates) == 2


@pytest.mark.parametrize("text, fragment, why", [
    ("(F[0, 5] (x >= 1)) U[0, 10] (x >= 0)", "F[0, 5] (x >= 1)", "on the left of an Until"),
    ("(x >= 1) U[0, 10] (F[0, 5] (x >= 0) & F[0, 5] (y >= 0))", "F[0, 5] (x >= 0) &",
     "one time"),
    ("F[0, 10] (G[0, 5] (x >= 0) & y >= 1)", "G[0, 5]", "reach and stay"),
    ("F[0, 10] (G[0, 5] (x >= 0) | G[0, 4] (y >= 1))", "F[0, 10]", "different dwell"),
    ("F[0, 1] (x >= 0) | (G[0, 1] (y >= 0) & (F[0, 2] (x >= 1) | G[0, 3] (y <= 0)))",
     "F[0, 2] (x >= 1) | G[0, 3]", "nested choice"),
    ("!((x >= 0) U[0, 1] (y >= 0))", "!", "negated Until"),
    ("x >= 0 & F[0, 1] (y >= 0)", "x >= 0", "only t = 0"),
    ("G[0, 1] (x >= 0 | F[0, 2] (y >= 0))", "F[0, 2]", "nested temporal"),
    ("F[0, 1] (x >= 0) | (G[0, 1] (y >= 0) & (F[0, 1] (x >= 0) -> G[0, 1] (y >= 0)))",
     "G[0, 1] !(x >= 0) | G[0, 1]", "nested choice"),
    ("F[0, 1] (x >= 0) | (x >= 2)", "x >= 2", "only t = 0"),
    ("F[0, 1] (x >= 0) | !((x >= 0) U[0, 1] (y >= 0))", "!", "negated Until"),
])
def test_outside_fragment_names_the_subformula_and_position(text, fragment, why):
    with pytest.raises(sc.FragmentError) as err:
        decompose(text)
    msg = str(err.value)
    assert why in msg
    assert fragment in msg
    assert "line 1, column" in msg and "^" in msg
    assert "fix:" in msg


def test_fragment_error_caret_points_at_the_nested_operator():
    text = "F[0, 1] (x >= 0) &\n  x >= 1 U[0, 10] F[2, 3] G[0, 1] (y >= 1)"
    with pytest.raises(sc.FragmentError) as err:
        decompose(text)
    msg = str(err.value)
    assert "line 2, column 27" in msg
    lines = msg.splitlines()
    caret_line = lines[lines.index("    x >= 1 U[0, 10] F[2, 3] G[0, 1] (y >= 1)") + 1]
    assert caret_line.index("^") == 2 + 26  # excerpt indent + column - 1


def test_boolean_trees_inside_temporal_operators_are_in_the_fragment():
    """A box obstacle written as a negated conjunction becomes one disjunctive conjunct."""
    dec = decompose("G[0, 10] !(x >= 3 & x <= 5 & y >= 4 & y <= 6) & F[0, 5] (x >= 1 -> y >= 2)")
    g = dec.always[0]
    assert len(g.predicates) == 1 and isinstance(g.predicates[0], Or)
    assert all(isinstance(c, Not) for c in g.predicates[0].operands)
    assert not g.is_conjunction
    with pytest.raises(TypeError, match="Boolean tree"):
        g.h_exprs  # noqa: B018
    f = dec.eventually[0]
    assert isinstance(f.predicates[0], Or)
    # negation in front of F / G is pushed through by duality
    dec2 = decompose("!F[0, 2] (x >= 1) & !G[1, 3] (y <= 0)")
    assert [(t.kind, t.a, t.b) for t in dec2.tasks] == [("eventually", 1, 3), ("always", 0, 2)]


def test_same_interval_eventually_choice_is_merged():
    dec = decompose("F[0, 25] (x >= 7 & y >= 8) | F[0, 25] (x <= 1) | F[0, 25] (y <= 0)")
    assert len(dec.eventually) == 1 and not dec.always
    body = dec.eventually[0].predicates[0]
    assert isinstance(body, Or) and len(body.operands) == 3


def test_check_fragment_accepts_the_paper_spec_and_rejects_nesting():
    check_fragment(sc.parse(PAPER))
    with pytest.raises(sc.FragmentError):
        check_fragment(Always(Eventually(Predicate(sc.signal("x"), ">=", 0), 1, 1), 0, 2))
    with pytest.raises(sc.FragmentError):
        check_fragment(Until(Eventually(Predicate(sc.signal("x"), ">=", 0), 0, 1),
                             Predicate(sc.signal("y"), ">=", 0), 0, 2))


def test_nested_patterns_become_run_time_tasks():
    dec = decompose("F[0, 15] (G[0, 5] (x >= 1 & x <= 2) | G[0, 5] (y >= 3))"
                    " & G[2, 10] F[0, 3] (y <= 1) & F[1, 4] G[2, 3] (x <= 0)")
    choice, recur, stay = dec.eventually
    assert (choice.origin, choice.a, choice.b, choice.dwell) == ("reach_stay", 0, 15, 5)
    assert len(choice.branches) == 2 and isinstance(choice.predicates[0], Or)
    assert (recur.origin, recur.a, recur.b, recur.recur) == ("recurrence", 2, 5, (0, 3, 10))
    assert (stay.a, stay.b, stay.dwell, stay.branches) == (3, 6, 1, ())
    # the tasks' formulas are equivalent to the source conjuncts (shifted windows)
    trace = {"x": np.linspace(-1, 3, 40), "y": np.linspace(4, -2, 40)}
    for t in dec.eventually:
        assert np.isclose(sc.robustness(t.formula, trace, 0.5)[0],
                          sc.robustness(t.source, trace, 0.5)[0])


def test_paper_rewriting_is_unsound_for_standard_until():
    """psi1 fails at t = 0 but holds on [a, b]: the paper's G[a,b] psi1 & F[a,b] psi2 holds,
    the standard Until does not; the sound rewriting G[0,b] psi1 & F[a,b] psi2 does not hold."""
    phi = sc.parse("(x >= 0) U[1, 2] (y >= 0)")
    trace = {"x": np.array([-1.0, 1.0, 1.0]), "y": np.array([-1.0, -1.0, 1.0])}
    assert not sc.satisfied(phi, trace, 1.0, until="standard")
    assert sc.satisfied(phi, trace, 1.0, until="paper")
    assert sc.satisfied(decompose(phi, until="paper").formula, trace, 1.0)
    assert not sc.satisfied(decompose(phi, until="standard").formula, trace, 1.0)


PRED = st.sampled_from([
    Predicate(sc.signal("x"), ">=", 0.0), Predicate(sc.signal("y"), "<=", 0.5),
    Predicate(sc.signal("x") + sc.signal("y"), "<=", 1.0),
])


def boolean_trees(depth: int = 2):
    """Boolean combinations of PRED with every connective (normalised by decompose)."""
    leaf = PRED | PRED.map(Not) | st.just(TrueF())
    if depth == 0:
        return leaf

    def node(kids):
        return st.one_of(
            st.lists(kids, min_size=2, max_size=3).map(lambda c: And(tuple(c))),
            st.lists(kids, min_size=2, max_size=3).map(lambda c: Or(tuple(c))),
            kids.map(Not),
            st.tuples(kids, kids).map(lambda lr: Implies(*lr)),
        )

    return st.recursive(leaf, node, max_leaves=5)


@st.composite
def fragment_formulas(draw):
    n = draw(st.integers(1, 3))
    parts = []
    for _ in range(n):
        kind = draw(st.sampled_from(["F", "G", "U"]))
        a = draw(st.integers(0, 4))
        b = a + draw(st.integers(0, 4))
        p1, p2 = draw(boolean_trees()), draw(boolean_trees())
        if kind == "F":
            parts.append(Eventually(p1, a, b))
        elif kind == "G":
            parts.append(Always(p1, a, b))
        else:
            parts.append(Until(p1, p2, a, b))
    return parts[0] if n == 1 else And(tuple(parts))


@settings(max_examples=200, deadline=None)
@given(fragment_formulas(), st.lists(st.tuples(st.integers(-2, 2), st.integers(-2, 2)),
                                     min_size=10, max_size=14),
       st.sampled_from(["standard", "paper"]))
def test_rewriting_implies_the_original(phi, samples, until):
    """Theorem 1 as used: the decomposed formula implies the original, for either semantics,
    and its robustness is a lower bound."""
    trace = {"x": np.array([s[0] for s in samples], float) + 0.25,
             "y": np.array([s[1] for s in samples], float) - 0.25}
    try:
        rewritten = decompose(phi, until=until).formula
    except sc.FragmentError as err:  # a conjunct `false` (from ~true) is refused, rightly
        assert "can never be satisfied" in str(err)
        assume(False)
    if sc.satisfied(rewritten, trace, 1.0, until=until):
        assert sc.satisfied(phi, trace, 1.0, until=until)
    r_new = sc.robustness(rewritten, trace, 1.0, until=until)[0]
    r_old = sc.robustness(phi, trace, 1.0, until=until)[0]
    assert r_new <= r_old


def test_task_names_from_labels_and_generated():
    dec = decompose("let a = x >= 0; F[0, 1] a & G[0, 2] (y >= 0) & (x <= 1) U[0, 3] (y <= 2)")
    assert [t.name for t in dec.eventually] == ["a", "U3_F"]
    assert [t.name for t in dec.always] == ["G2", "U3_G"]
    assert len({t.name for t in dec.tasks}) == 4
    assert "Eventually part (2 tasks)" in str(dec)


def test_bad_until_choice():
    with pytest.raises(ValueError, match="until must be one of"):
        decompose("F[0, 1] (x >= 0)", until="rtamt")
