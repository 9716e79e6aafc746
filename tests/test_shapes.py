"""The regions read from a spec's predicates (stl/shapes.py): discs, boxes, half-planes, their
kinds from where they sit, their names from the let bindings."""

import pytest

from stlcontrol.stl.parser import parse
from stlcontrol.stl.shapes import Region, region_mismatch, spec_regions

POS = ("x", "y")


def regions(text, pos=POS):
    return spec_regions(parse(text, aliases={"p": ("x", "y")}), pos)


def one(text, pos=POS):
    (r,) = regions(text, pos)
    return r


@pytest.mark.parametrize("text", [
    "F[0, 5] (norm(p - [6, 2]) <= 1.5)",
    "F[0, 5] (1.5 >= norm(p - [6, 2]))",
    "F[0, 5] (norm([y - 2, x - 6]) <= 1.5)",       # components in another order
    "F[0, 5] (norm([6, 2] - p) <= 1.5)",           # and sign
    "F[0, 5] (2 * norm(p - [6, 2]) - 3 <= 0)",     # a scale and an offset
])
def test_a_disc_in_either_orientation_is_a_target(text):
    r = one(text)
    assert (r.shape, r.kind, r.center, r.radius) == ("ball", "target", (6.0, 2.0), 1.5)


@pytest.mark.parametrize("text, kind", [
    ("G[0, 5] (norm(p - [6, 2]) >= 1.5)", "obstacle"),
    ("G[0, 5] (1.5 <= norm(p - [6, 2]))", "obstacle"),
    ("G[0, 5] !(norm(p - [6, 2]) <= 1.5)", "obstacle"),
    ("!F[0, 5] (norm(p - [6, 2]) <= 1.5)", "obstacle"),  # = G[0, 5] !disc
    ("G[0, 5] (norm(p - [6, 2]) <= 1.5)", "safe"),
    ("G[0, 5] !(norm(p - [6, 2]) > 1.5)", "safe"),
    ("F[0, 5] G[0, 2] (norm(p - [6, 2]) <= 1.5)", "target"),   # reach and stay
    ("G[0, 5] F[0, 2] (norm(p - [6, 2]) <= 1.5)", "target"),   # recurrence
    ("(norm(p - [6, 2]) >= 1.5) U[0, 5] (x >= 9)", "obstacle"),
])
def test_the_kind_comes_from_where_the_predicate_sits(text, kind):
    r = regions(text)[0]
    assert (r.shape, r.kind, r.center, r.radius) == ("ball", kind, (6.0, 2.0), 1.5)


def test_outside_a_disc_under_f_is_not_a_region():
    assert regions("F[0, 5] (norm(p - [6, 2]) >= 1.5)") == ()


@pytest.mark.parametrize("body", [
    "x >= 1 & x <= 3 & y >= 0 & y <= 2",
    "1 <= x & 3 >= x & 0 <= y & 2 >= y",
    "y <= 2 & x >= 1 & 0 <= y & 3 >= x",         # mixed order and orientation
    "x >= 1 & x <= 3 & y >= 0 & y <= 2 & x >= 0.5",  # the tightest bound wins
    "!(x < 1) & !(x > 3) & y >= 0 & y <= 2",
])
def test_a_box_from_bounds_in_any_order(body):
    r = one(f"F[0, 5] ({body})")
    assert (r.shape, r.kind, r.bounds) == ("box", "target", (1.0, 3.0, 0.0, 2.0))


@pytest.mark.parametrize("text", [
    "G[0, 5] !(x >= 1 & x <= 3 & y >= 0 & y <= 2)",
    "G[0, 5] (x < 1 | x > 3 | y < 0 | y > 2)",      # the outside written out
    "G[0, 5] (3 < x | y > 2 | 1 > x | y < 0)",
])
def test_outside_a_box_under_g_is_an_obstacle(text):
    r = one(text)
    assert (r.shape, r.kind, r.bounds) == ("box", "obstacle", (1.0, 3.0, 0.0, 2.0))


def test_a_box_with_other_conjuncts_keeps_them():
    rs = regions("let ws = x >= 0 & x <= 10 & y >= 0 & y <= 8 & vx <= 1"
                 " & norm(p - [5, 5]) >= 1; G[0, 9] ws")
    assert [(r.name, r.kind, r.shape) for r in rs] == [("ws_1", "safe", "box"),
                                                      ("ws_2", "obstacle", "ball")]
    assert rs[0].bounds == (0.0, 10.0, 0.0, 8.0)


@pytest.mark.parametrize("text, kind, a, b", [
    ("G[0, 5] (x >= 1)", "safe", (-1.0, 0.0), -1.0),
    ("G[0, 5] (1 <= x)", "safe", (-1.0, 0.0), -1.0),
    ("G[0, 5] !(x <= 2)", "obstacle", (1.0, 0.0), 2.0),
    ("F[0, 5] !(x <= 2)", "target", (-1.0, 0.0), -2.0),   # the other half-plane
    ("F[0, 5] (x + 2 * y <= 3)", "target", (1.0, 2.0), 3.0),
    ("G[0, 5] (2 >= y)", "safe", (0.0, 1.0), 2.0),
])
def test_half_planes(text, kind, a, b):
    r = one(text)
    assert (r.shape, r.kind, r.a, r.b) == ("halfplane", kind, a, b)


def test_a_slab_is_two_half_planes():
    rs = regions("G[0, 5] (x >= 0 & x <= 10)")
    assert [(r.name, r.a, r.b) for r in rs] == [("G1_1", (-1.0, 0.0), 0.0),
                                               ("G1_2", (1.0, 0.0), 10.0)]


@pytest.mark.parametrize("text", [
    "F[0, 5] (norm([vx, vy]) <= 1)",           # not positions
    "F[0, 5] (x * y <= 1)",                     # not affine
    "F[0, 5] (x + vx <= 1)",                    # mixes a position and another signal
    "G[0, 5] (norm(p - [6, 2]) <= 1 | y >= 3)",  # neither has to hold alone
    "G[0, 5] (x <= 1 -> y <= 2)",
    "x >= 1",                                   # outside any temporal operator
    "F[0, 5] (norm(p - [6, 2]) <= 0 + 0)",       # no radius
])
def test_what_is_not_recognised_is_not_drawn(text):
    assert regions(text) == ()


def test_no_positions_no_regions():
    assert regions("F[0, 5] (x >= 1)", pos=()) == ()


def test_one_d_regions():
    (r,) = regions("F[0, 5] (norm([x] - [2]) <= 0.5) & G[0, 5] (x >= 0 & x <= 3)", pos=("x",))[:1]
    assert (r.shape, r.center, r.radius) == ("ball", (2.0,), 0.5)
    assert regions("G[0, 5] (x >= 0 & x <= 3)", pos=("x",))[0].bounds == (0.0, 3.0)


def test_names_from_let_bindings_and_generated_like_the_tasks():
    rs = regions("""
        let goal = norm(p - [6, 2]) <= 1;
        let clear = norm(p - [3, 3]) >= 1 & norm(p - [1, 4]) >= 0.5;
        F[0, 9] goal & G[0, 9] clear & F[2, 9] (x >= 8)
        & (norm(p - [0, 1]) >= 0.2) U[0, 9] (norm(p - [5, 5]) <= 1)
        & (F[0, 9] (y >= 7) | G[0, 9] (y <= 8))
        & F[0, 4] goal
    """)
    assert [(r.name, r.kind) for r in rs] == [
        ("goal", "target"), ("clear_1", "obstacle"), ("clear_2", "obstacle"),
        ("F3", "target"), ("U4_G", "obstacle"), ("U4_F", "target"),
        ("F5b0", "target"), ("G5b1", "safe")]


def test_a_negated_labelled_box_keeps_its_name_and_a_binding_used_twice_is_one_region():
    rs = regions("let door = x >= 1 & x <= 2 & y >= 0 & y <= 1;"
                 " !door U[0, 9] (norm(p - [5, 5]) <= 1) & F[0, 9] door & G[0, 9] !door")
    assert [(r.name, r.kind) for r in rs] == [("door", "obstacle"), ("U1_F", "target")]


def test_region_mismatch_compares_shape_geometry_and_size():
    ball = Region("r", (6.0, 2.0), 1.0)
    assert region_mismatch(Region("r", (6.00001, 2.0), 1.0), ball) is None
    assert region_mismatch(Region("r", (6.1, 2.0), 1.0), ball) == ("center", (6.1, 2.0),
                                                                   (6.0, 2.0))
    assert region_mismatch(Region("r", (6.0, 2.0), 1.2), ball) == ("radius", 1.2, 1.0)
    box = Region("r", shape="box", bounds=(5.0, 7.0, 1.0, 3.0))
    assert region_mismatch(box, ball) == ("shape", "box", "ball")
    assert region_mismatch(Region("r", shape="box", bounds=(5.0, 7.0, 1.0, 3.5)), box)[0] == \
        "bounds"
    half = Region("w", shape="halfplane", a=(1.0, 0.0), b=2.0)
    assert region_mismatch(Region("w", shape="halfplane", a=(2.0, 0.0), b=4.0), half) is None
    assert region_mismatch(Region("w", shape="halfplane", a=(0.0, 1.0), b=2.0), half)[0] == "a"


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_ATOMS = ["x >= 1", "1 <= y", "x + 2 * y <= 3", "x * y <= 1", "vx <= 1", "norm(p - [1, 2]) <= 1",
          "norm([y, x]) >= 0.5", "2 * norm(p) - 1 <= 0", "norm([x]) <= 1", "abs(x - 1) <= 2",
          "x / 2 >= 0", "x / 0.5 + y <= 4", "-x <= 0", "norm(p - [1, 2]) <= 0 * x",
          "true", "x >= 1 & x <= 2 & y >= 0 & y <= 1"]


def _formulas():
    leaf = st.sampled_from(_ATOMS).map(lambda a: f"({a})")

    def extend(inner):
        return st.one_of(
            st.tuples(inner, inner).map(lambda t: f"({t[0]} & {t[1]})"),
            st.tuples(inner, inner).map(lambda t: f"({t[0]} | {t[1]})"),
            st.tuples(inner, inner).map(lambda t: f"({t[0]} -> {t[1]})"),
            inner.map(lambda f: f"!{f}"),
            inner.map(lambda f: f"F[0, 2] {f}"),
            inner.map(lambda f: f"G[1, 3] {f}"),
            st.tuples(inner, inner).map(lambda t: f"({t[0]} U[0, 2] {t[1]})"),
        )
    return st.recursive(leaf, extend, max_leaves=8)


@settings(max_examples=300, deadline=None)
@given(_formulas())
def test_any_formula_gives_regions_or_none_never_an_error(text):
    for r in regions(text):
        assert r.kind in ("target", "obstacle", "safe") and r.dim == 2 and r.name
