"""Formula and expression nodes: structural equality and hashing, no truth value, depth bound."""

import copy
import pickle
import subprocess
import sys

import numpy as np
import pytest

import stlcontrol as sc
from stlcontrol.errors import ExprError, FormulaError, STLError, TruthValueError
from stlcontrol.stl.ast import Always, And, Eventually, Not, Predicate, TrueF, Until
from stlcontrol.stl.expr import MAX_DEPTH, BinOp, Const, Var, norm, signal, signals

SPEC = "F[40, 60] (norm([x, y] - [10, 5]) <= 1.5) & G[0, 150] (x >= 0) & (y >= 0) U[0, 5] (x > 1)"


def _by_hand():
    p = signals("x", "y")
    x, y = signal("x"), signal("y")
    return And((
        Eventually(norm(p - [10, 5]) <= 1.5, 40, 60),
        Always(x >= 0, 0, 150),
        Until(y >= 0, Predicate(x, ">", Const(1.0)), 0, 5),
    ))


# ------------------------------------------------------------------ structural hashing


def test_parsed_and_hand_built_formulas_are_one_dict_key():
    parsed = sc.parse(SPEC)
    built = _by_hand()
    assert parsed is not built
    assert parsed == built and hash(parsed) == hash(built)
    d = {parsed: "parsed"}
    d[built] = "built"
    assert len(d) == 1 and d[parsed] == "built"
    assert len({parsed, built, sc.parse(SPEC + " ")}) == 1


def test_spans_and_labels_are_not_part_of_the_hash():
    labelled = sc.parse("let reach = F[0, 5] (x >= 1); reach & G[0, 2] (x <= 9)")
    plain = sc.parse("F[0,5](x>=1)&G[0,2](x<=9)")
    assert labelled.operands[0].label == "reach" and plain.operands[0].label is None
    assert labelled.operands[0].span != plain.operands[0].span
    assert labelled == plain and hash(labelled) == hash(plain)


def test_different_formulas_are_different_keys():
    x = signal("x")
    variants = [
        Eventually(x >= 1, 0, 5), Eventually(x >= 1, 0, 6), Always(x >= 1, 0, 5),
        Eventually(x <= 1, 0, 5), Eventually(x >= 2, 0, 5), Eventually(signal("y") >= 1, 0, 5),
        Not(Eventually(x >= 1, 0, 5)), TrueF(), Not(TrueF()),
    ]
    assert len(set(variants)) == len(variants)
    assert len({v: i for i, v in enumerate(variants)}) == len(variants)


def test_expressions_hash_structurally():
    a = norm(signals("x", "y") - [1, 2]) * 2 + signal("z")
    b = norm(signals("x", "y") - [1, 2]) * 2 + signal("z")
    assert a is not b and a == b and hash(a) == hash(b)
    assert len({a, b, a + 1}) == 2
    assert Const(1) == Const(1.0) and hash(Const(1)) == hash(Const(1.0))
    assert BinOp("+", Var("x"), Var("y")) != BinOp("+", Var("y"), Var("x"))
    # an expression is never equal to a formula
    assert Var("x") != (Var("x") >= 0)


def test_hash_survives_pickling_into_another_process():
    # A cached hash must not travel: str hashes differ between processes (PYTHONHASHSEED).
    code = (
        "import pickle, sys, stlcontrol as sc;"
        f"phi = sc.parse({SPEC!r}); hash(phi);"
        "sys.stdout.buffer.write(pickle.dumps(phi))"
    )
    env = {"PYTHONHASHSEED": "12345", "PATH": ""}
    import os

    env["PYTHONPATH"] = os.pathsep.join(sys.path)
    blob = subprocess.run([sys.executable, "-c", code], capture_output=True, check=True,
                          env=env).stdout
    other = pickle.loads(blob)
    here = _by_hand()
    assert other == here
    assert hash(other) == hash(here)
    assert other in {here}


def test_copies_are_equal_and_hash_equal():
    phi = sc.parse(SPEC)
    for c in (copy.copy(phi), copy.deepcopy(phi), pickle.loads(pickle.dumps(phi))):
        assert c == phi and hash(c) == hash(phi)


# ------------------------------------------------------------------ no truth value


def test_a_predicate_used_as_a_bool_raises_with_a_hint():
    p = signals("x", "y")
    with pytest.raises(TruthValueError, match=r"satisfied\(.*robustness\("):
        if norm(p) <= 1:  # the bug this guards against: silently true before
            pass
    with pytest.raises(TypeError):  # a TypeError, as numpy and cvxpy raise
        bool(signal("x") >= 0)


def test_formulas_and_expressions_have_no_truth_value():
    phi = sc.parse("F[0, 1] (x >= 1)")
    psi = sc.parse("G[0, 1] (x <= 3)")
    with pytest.raises(TruthValueError, match=r"F\[0, 1\] \(x >= 1\)"):
        _ = phi and psi  # `and` on formulas: use `&`
    with pytest.raises(TruthValueError):
        _ = not phi
    with pytest.raises(TruthValueError, match="expression"):
        bool(signal("x") + 1)
    with pytest.raises(TruthValueError):
        _ = 0 <= signal("x") <= 1  # a chained comparison asks the first for its truth value
    # & | ~ still build formulas
    assert isinstance(phi & psi, And) and isinstance(~phi, Not)


def test_library_never_asks_a_node_for_its_truth_value():
    # Whole pipeline on a formula with every kind of node: parse, print, decompose, evaluate.
    phi = sc.parse(SPEC)
    trace = {"x": np.linspace(0, 12, 1601), "y": np.linspace(0, 6, 1601)}
    sc.robustness(phi, trace, dt=0.1)
    sc.satisfied(phi, trace, dt=0.1)
    sc.observable_robustness(phi, trace, dt=0.1)
    dec = sc.decompose(phi)
    assert sc.parse(str(dec.formula)) == dec.formula


# ------------------------------------------------------------------ depth


def test_deep_not_chain_is_refused_at_construction_with_the_limit():
    phi = signal("x") >= 0
    with pytest.raises(FormulaError, match=f"MAX_DEPTH={MAX_DEPTH}"):
        for _ in range(5000):
            phi = Not(phi)
    assert phi.depth == MAX_DEPTH


def test_long_python_sum_is_refused_at_construction_with_the_limit():
    with pytest.raises(ExprError, match=f"MAX_DEPTH={MAX_DEPTH}"):
        sum(signal(f"x{i}") for i in range(5000))


def test_linear_builds_long_sums_balanced():
    coeffs = {f"x{i}": float(i % 7 - 3) for i in range(5000)}
    pred = sc.linear(coeffs, 2.0)
    assert pred.depth < 20
    trace = {k: np.array([1.0, 2.0]) for k in coeffs}
    total = sum(coeffs.values())
    np.testing.assert_allclose(sc.robustness(pred, trace), [2.0 - total, 2.0 - 2 * total])


@pytest.mark.parametrize("shape", ["not", "until", "sum"])
def test_trees_at_the_limit_work_deep_inside_a_call_stack(shape):
    x = signal("x")
    if shape == "sum":
        e = x
        while e.depth < MAX_DEPTH - 1:
            e = e + 1
        phi = e >= 0
    else:
        phi = x >= 0
        while phi.depth < MAX_DEPTH:
            phi = Not(phi) if shape == "not" else Until(x >= 0, phi, 0, 1)
    assert phi.depth == MAX_DEPTH
    twin = copy.deepcopy(phi)
    trace = {"x": np.linspace(-1, 1, 30)}

    def nested(k):  # the caller's own frames (a notebook, a test runner, a web handler)
        if k:
            return nested(k - 1)
        text = str(phi)
        assert repr(phi) and phi.horizon >= 0 and phi.signals() == {"x"}
        assert phi == twin and hash(phi) == hash(twin)
        sc.robustness(phi, trace, 1.0)
        sc.satisfied(phi, trace, 1.0)
        pickle.loads(pickle.dumps(phi))
        return text

    assert nested(250)


def test_depth_is_an_stl_error():
    phi = signal("x") >= 0
    with pytest.raises(STLError):
        while True:
            phi = Eventually(phi, 0, 1)
