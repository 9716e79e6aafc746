"""Tests of the sampled-trace semantics (stlcontrol.stl.semantics) and sliding windows."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stlcontrol.errors import STLError, TraceError
from stlcontrol.stl import sliding
from stlcontrol.stl.ast import (
    Always,
    And,
    Eventually,
    Implies,
    Not,
    Or,
    Predicate,
    TrueF,
    Until,
)
from stlcontrol.stl.expr import Const, signal
from stlcontrol.stl.semantics import (
    observable_robustness,
    robustness,
    satisfaction,
    satisfied,
    smooth_max,
    smooth_min,
)
from stlcontrol.stl.sliding import window_max, window_min

INF = math.inf
x, y = signal("x"), signal("y")
PX = x >= 0  # h = x
PY = y >= 0  # h = y

# ---------------------------------------------------------------------------------------------
# Hand-computed values on tiny traces

T1 = {"x": np.array([1.0, -2.0, 3.0, 0.0]), "y": np.array([0.0, 1.0, -1.0, 2.0])}
T2 = {"x": np.array([-5.0, 2.0, 3.0, 1.0]), "y": np.array([0.0, 1.0, -1.0, 2.0])}


def _eq(a, b):
    a = np.asarray(a)
    assert a.dtype == np.float64
    assert np.array_equal(a, np.asarray(b, dtype=float)), (a, b)


@pytest.mark.parametrize(
    ("phi", "expected"),
    [
        (TrueF(), [1, 1, 1, 1]),
        (PX, [1, -2, 3, 0]),
        (x <= 0.5, [-0.5, 2.5, -2.5, 0.5]),
        (Not(PX), [-1, 2, -3, 0]),
        (And((PX, PY)), [0, -2, -1, 0]),
        (And((PX, PY, x <= 2)), [0, -2, -1, 0]),
        (Or((PX, PY)), [1, 1, 3, 2]),
        (Implies(PX, PY), [0, 2, -1, 2]),
        (Eventually(PX, 1, 2), [3, 3, 0, -INF]),
        (Always(PX, 1, 2), [-2, 0, 0, INF]),
        (Eventually(PX, 0, 0), [1, -2, 3, 0]),
        (Always(PX, 0, 10), [-2, -2, 0, 0]),
        (Eventually(PX, 4, 9), [-INF] * 4),
        (Always(PX, 4, 9), [INF] * 4),
        (Not(Eventually(PX, 3, 3)), [0, INF, INF, INF]),
    ],
)
def test_hand_computed_robustness(phi, expected):
    _eq(robustness(phi, T1), expected)


def test_hand_computed_until_both_variants():
    phi = Until(PX, PY, 1, 2)
    _eq(robustness(phi, T2), [-5, 1, 1, -INF])
    _eq(robustness(phi, T2, until="paper"), [1, 1, 1, -INF])
    assert satisfaction(phi, T2).tolist() == [False, True, True, False]
    assert satisfaction(phi, T2, until="paper").tolist() == [True, True, True, False]
    # a = 0: both definitions agree; the window is truncated at the end.
    phi0 = Until(PX, PY, 0, 1)
    _eq(robustness(phi0, T2), [-5, 1, 1, 1])
    _eq(robustness(phi0, T2, until="paper"), [-5, 1, 1, 1])
    # a = b: right side at t+a, left side on [t, t+a] (standard) or at t+a (paper).
    phi1 = Until(PX, PY, 1, 1)
    _eq(robustness(phi1, T2), [-5, -1, 1, -INF])
    _eq(robustness(phi1, T2, until="paper"), [1, -1, 1, -INF])


def test_until_left_checked_at_t_prime():
    # Right side true at t'=1 but left side false there: closed [t, t'] window fails.
    tr = {"x": [1.0, -1.0], "y": [-1.0, 1.0]}
    _eq(robustness(Until(PX, PY, 1, 1), tr), [-1, -INF])


def test_dt_half_converts_intervals_to_samples():
    _eq(robustness(Eventually(PX, 0.5, 1.0), T1, dt=0.5), [3, 3, 0, -INF])
    _eq(robustness(Until(PX, PY, 0.5, 1.0), T2, dt=0.5), [-5, 1, 1, -INF])
    # 0.3 / 0.1 is 2.9999999999999996: accepted as 3 samples.
    _eq(robustness(Always(PX, 0.0, 0.3), T1, dt=0.1), [-2, -2, 0, 0])


def test_boolean_semantics_at_zero():
    tr = {"x": [0.0, -0.0, -1e-300, 1e-300], "y": [0.0] * 4}
    assert satisfaction(PX, tr).tolist() == [True, True, False, True]
    assert satisfaction(Not(PX), tr).tolist() == [False, False, True, False]
    rho = robustness(PX, tr)
    assert rho[0] == 0 and rho[1] == 0  # robustness 0 carries no sign information
    assert satisfied(x <= 0, {"x": [0.0]})
    assert satisfied(Always(PX, 0, 1), {"x": [0.0, 0.0]})
    assert not satisfied(Eventually(x >= 1, 0, 1), {"x": [0.0, 0.0, 5.0]})
    assert satisfied(Eventually(x >= 1, 0, 2), {"x": [0.0, 0.0, 5.0]})


def test_satisfied_uses_until_keyword():
    phi = Until(PX, PY, 1, 2)
    assert not satisfied(phi, T2)
    assert satisfied(phi, T2, until="paper")
    with pytest.raises(TypeError):
        satisfied(phi, T2, bogus=1)


def test_constant_predicate_and_vector_norm():
    from stlcontrol.stl.expr import norm

    tr = {"x": [3.0, 0.0], "y": [4.0, 1.0]}
    _eq(robustness(Predicate(Const(1.0), ">=", Const(0.0)), tr), [1, 1])
    _eq(robustness(norm([x, y]) <= 5, tr), [0, 4])


def test_observable_robustness_hand_computed():
    tr = {"x": np.array([0.0, 2.0, -1.0]), "y": np.array([3.0, 1.0, 0.5])}
    phi = Eventually(x >= 1, 40, 60) & Always(y <= 2, 0, 150)
    _eq(observable_robustness(phi, tr), [-1, 1, -2])
    _eq(observable_robustness(Until(PX, PY, 3, 7), tr), [0, 1, -1])
    _eq(observable_robustness(Not(Always(PX, 1, 2)), tr), [-0.0, -2, 1])
    _eq(observable_robustness(Or((PX, PY)) | TrueF(), tr), [3, 2, 1])
    _eq(observable_robustness(Implies(PX, PY), tr), [3, 1, 1])
    # Intervals need not be multiples of dt: they are not used.
    _eq(observable_robustness(Eventually(PX, 0.3, 0.7), tr, dt=1.0), [0, 2, -1])


# ---------------------------------------------------------------------------------------------
# Independent brute-force reference: plain Python loops over t and t'.


def reference(phi, trace, dt, until="standard", boolean=False):
    """The paper's definitions (both Until variants) with the end-of-trace convention:
    windows truncated to the samples that exist, empty sup = bottom, empty inf = top."""
    n = len(trace["x"])
    top, bottom = (True, False) if boolean else (INF, -INF)

    def neg(v):
        return (not v) if boolean else -v

    def k(v):
        return int(round(v / dt))

    def ev(node):
        if isinstance(node, TrueF):
            return [True if boolean else 1.0] * n
        if isinstance(node, Predicate):
            out = []
            for t in range(n):
                env = {name: float(trace[name][t]) for name in trace}
                h = float(node.h.evaluate(env))
                out.append(h >= 0 if boolean else h)
            return out
        if isinstance(node, Not):
            return [neg(v) for v in ev(node.operand)]
        if isinstance(node, And | Or):
            f = min if isinstance(node, And) else max
            cols = [ev(c) for c in node.operands]
            return [f(col[t] for col in cols) for t in range(n)]
        if isinstance(node, Implies):
            left, right = ev(node.left), ev(node.right)
            return [max(neg(left[t]), right[t]) for t in range(n)]
        if isinstance(node, Eventually | Always):
            c = ev(node.operand)
            a, b = k(node.a), k(node.b)
            out = []
            for t in range(n):
                window = [c[s] for s in range(t + a, t + b + 1) if s < n]
                if isinstance(node, Eventually):
                    out.append(max(window, default=bottom))
                else:
                    out.append(min(window, default=top))
            return out
        if isinstance(node, Until):
            c1, c2 = ev(node.left), ev(node.right)
            a, b = k(node.a), k(node.b)
            out = []
            for t in range(n):
                best = bottom
                for tp in range(t + a, t + b + 1):
                    if tp >= n:
                        break
                    start = t if until == "standard" else t + a
                    inf1 = min((c1[s] for s in range(start, tp + 1)), default=top)
                    best = max(best, min(c2[tp], inf1))
                out.append(best)
            return out
        raise AssertionError(type(node))

    return np.array(ev(phi), dtype=bool if boolean else float)


# Strategies ----------------------------------------------------------------------------------

COEF = st.sampled_from([-2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 3.0])


@st.composite
def predicates(draw):
    cx, cy = draw(COEF), draw(COEF)
    c0 = draw(st.sampled_from([-1.0, 0.0, 0.5, 1.0]) | st.floats(-3, 3, allow_subnormal=False))
    op = draw(st.sampled_from(["<=", ">=", "<", ">"]))
    return Predicate(cx * x + cy * y, op, Const(c0))


@st.composite
def formulas(draw, dt, depth=3):
    if depth == 0 or draw(st.integers(0, 4)) == 0:
        return draw(predicates()) if draw(st.integers(0, 9)) else TrueF()
    kind = draw(st.sampled_from(["not", "and", "or", "implies", "F", "G", "U", "U"]))
    sub = formulas(dt, depth - 1)
    if kind == "not":
        return Not(draw(sub))
    if kind in ("and", "or"):
        ops = tuple(draw(sub) for _ in range(draw(st.integers(2, 3))))
        return And(ops) if kind == "and" else Or(ops)
    if kind == "implies":
        return Implies(draw(sub), draw(sub))
    a = draw(st.integers(0, 5))
    b = a + draw(st.integers(0, 8))
    if kind == "F":
        return Eventually(draw(sub), a * dt, b * dt)
    if kind == "G":
        return Always(draw(sub), a * dt, b * dt)
    return Until(draw(sub), draw(sub), a * dt, b * dt)


@st.composite
def traces(draw):
    n = draw(st.integers(1, 40))
    if draw(st.booleans()):
        vals = st.integers(-2, 2).map(float)  # ties
    else:
        vals = st.floats(-5, 5, allow_nan=False, allow_subnormal=False)
    return {
        "x": np.array(draw(st.lists(vals, min_size=n, max_size=n)), dtype=float),
        "y": np.array(draw(st.lists(vals, min_size=n, max_size=n)), dtype=float),
    }


DTS = st.sampled_from([1.0, 0.5])


@st.composite
def cases(draw):
    dt = draw(DTS)
    return draw(formulas(dt)), draw(traces()), dt


UNTILS = st.sampled_from(["standard", "paper"])
PROPERTY = settings(max_examples=250, deadline=None)


@PROPERTY
@given(cases(), UNTILS)
def test_robustness_matches_reference_exactly(case, until):
    phi, tr, dt = case
    copy = {k: v.copy() for k, v in tr.items()}
    rho = robustness(phi, tr, dt, until=until)
    assert rho.dtype == np.float64 and rho.shape == (len(tr["x"]),)
    assert np.array_equal(rho, reference(phi, tr, dt, until))
    for k in tr:  # inputs never mutated
        assert np.array_equal(tr[k], copy[k])


@PROPERTY
@given(cases(), UNTILS)
def test_satisfaction_matches_reference_and_robustness_sign(case, until):
    phi, tr, dt = case
    sat = satisfaction(phi, tr, dt, until=until)
    assert sat.dtype == np.bool_
    assert np.array_equal(sat, reference(phi, tr, dt, until, boolean=True))
    rho = robustness(phi, tr, dt, until=until)
    assert np.all(sat[rho > 0])
    assert not np.any(sat[rho < 0])
    assert satisfied(phi, tr, dt, until=until) == bool(sat[0])


@PROPERTY
@given(cases(), UNTILS)
def test_negation_duality(case, until):
    phi, tr, dt = case
    assert np.array_equal(
        robustness(Not(phi), tr, dt, until=until), -robustness(phi, tr, dt, until=until)
    )
    assert np.array_equal(
        satisfaction(Not(phi), tr, dt, until=until), ~satisfaction(phi, tr, dt, until=until)
    )


@PROPERTY
@given(cases(), st.integers(0, 6), st.integers(0, 6))
def test_always_below_eventually_on_nonempty_windows(case, a, w):
    phi, tr, dt = case
    n = len(tr["x"])
    g = robustness(Always(phi, a * dt, (a + w) * dt), tr, dt)
    f = robustness(Eventually(phi, a * dt, (a + w) * dt), tr, dt)
    nonempty = np.arange(n) + a < n
    assert np.all(g[nonempty] <= f[nonempty])
    assert np.all(g[~nonempty] == INF) and np.all(f[~nonempty] == -INF)


@PROPERTY
@given(cases())
def test_paper_until_implied_by_decomposition(case):
    # Lemma 1 under the paper's definition; G[0,b] psi1 & F[a,b] psi2 under the standard one.
    phi, tr, dt = case
    for until, left_from in (("paper", None), ("standard", 0.0)):
        u = Until(phi, Not(phi) | (x >= 0), dt, 3 * dt)
        ga = u.a if left_from is None else left_from
        dec = Always(u.left, ga, u.b) & Eventually(u.right, u.a, u.b)
        lhs = robustness(dec, tr, dt, until=until)
        assert np.all(lhs <= robustness(u, tr, dt, until=until))
        assert not np.any(satisfaction(dec, tr, dt, until=until) & ~satisfaction(
            u, tr, dt, until=until))


# ---------------------------------------------------------------------------------------------
# Evaluation details


def test_each_subformula_evaluated_once(monkeypatch):
    calls = []
    original = Predicate.h

    def counting(self):
        calls.append(self)
        return original.fget(self)

    monkeypatch.setattr(Predicate, "h", property(counting))
    p, q = x >= 0, y <= 1
    shared = Eventually(p, 0, 2)
    phi = And((shared, Always(shared, 1, 3), Until(p, q, 1, 4), Not(q)))
    robustness(phi, T1)
    assert len(calls) == 2
    calls.clear()
    satisfaction(phi, T1)
    assert len(calls) == 2


def test_readonly_and_integer_inputs_are_accepted_and_not_mutated():
    xs = np.array([1.0, -2.0, 3.0])
    xs.flags.writeable = False
    ys = np.array([0, 1, 2])  # integer dtype
    tr = {"x": xs, "y": ys}
    _eq(robustness(And((PX, PY)), tr), [0, -2, 2])
    _eq(robustness(PX, tr), [1, -2, 3])
    rho = robustness(PX, tr)
    rho[0] = 99.0  # the result is the caller's own array
    assert xs[0] == 1.0


def test_two_d_array_trace_with_names():
    arr = np.column_stack([T2["x"], T2["y"]])
    before = arr.copy()
    phi = Until(PX, PY, 1, 2)
    _eq(robustness(phi, arr, names=["x", "y"]), [-5, 1, 1, -INF])
    _eq(robustness(phi, arr, names=("y", "x")), robustness(Until(PY, PX, 1, 2), T2))
    assert np.array_equal(arr, before)
    with pytest.raises(TraceError, match="names="):
        robustness(phi, arr)
    with pytest.raises(TraceError, match="1 name"):
        robustness(phi, arr, names=["x"])
    with pytest.raises(TraceError, match="2-D"):
        robustness(phi, arr[:, 0], names=["x"])
    with pytest.raises(TraceError, match="duplicates"):
        robustness(phi, arr, names=["x", "x"])
    with pytest.raises(TraceError, match="mapping"):
        robustness(phi, T2, names=["x", "y"])


def test_trace_validation_errors():
    with pytest.raises(TraceError, match=r"different lengths.*x: 3.*y: 2"):
        robustness(PX, {"x": [1.0, 2.0, 3.0], "y": [1.0, 2.0]})
    with pytest.raises(TraceError) as info:
        robustness(signal("z") >= 0, {"x": [1.0], "y": [2.0]})
    assert "'z'" in str(info.value) and "x, y" in str(info.value)
    with pytest.raises(TraceError, match="empty"):
        robustness(PX, {"x": np.array([])})
    with pytest.raises(TraceError, match="no signals"):
        robustness(TrueF(), {})
    with pytest.raises(TraceError, match="1-D"):
        robustness(PX, {"x": np.zeros((2, 2))})
    with pytest.raises(TraceError, match="NaN"):
        robustness(PX, {"x": [0.0, math.nan]})
    for bad_dt in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(TraceError, match="dt"):
            robustness(PX, {"x": [0.0]}, dt=bad_dt)
    with pytest.raises(STLError, match="until="):
        robustness(PX, {"x": [0.0]}, until="strict")
    with pytest.raises(ValueError):  # TraceError is a ValueError
        robustness(PX, {"x": [1.0], "y": [1.0, 2.0]})


def test_interval_not_a_multiple_of_dt():
    with pytest.raises(TraceError) as info:
        robustness(Eventually(PX, 0.0, 0.3), {"x": [0.0, 1.0]}, dt=0.2)
    msg = str(info.value)
    assert "F[0, 0.3]" in msg and "dt=0.2" in msg
    with pytest.raises(TraceError, match=r"U\[0.5, 1\]"):
        satisfaction(Until(PX, PY, 0.5, 1.0), T1, dt=1.0)
    with pytest.raises(TraceError, match=r"G\[1, 2.5\]"):
        satisfied(Always(PX, 1, 2.5), T1)


# ---------------------------------------------------------------------------------------------
# Sliding windows


def _window_ref(v, lo, hi, f, empty):
    n = len(v)
    return np.array([f(v[t + lo : t + hi + 1]) if t + lo < n else empty for t in range(n)])


@settings(max_examples=300, deadline=None)
@given(
    st.lists(st.integers(-3, 3), max_size=50),
    st.integers(0, 30),
    st.integers(0, 60),
    st.booleans(),
)
def test_sliding_windows_match_brute_force(vals, lo, w, vhgw):
    v = np.array(vals, dtype=float)
    old = sliding._DOUBLING_MAX
    sliding._DOUBLING_MAX = 1 if vhgw else old  # exercise both algorithms
    try:
        got_min, got_max = window_min(v, lo, lo + w), window_max(v, lo, lo + w)
        b = v > 0
        got_all, got_any = window_min(b, lo, lo + w), window_max(b, lo, lo + w)
    finally:
        sliding._DOUBLING_MAX = old
    assert np.array_equal(got_min, _window_ref(v, lo, lo + w, np.min, INF))
    assert np.array_equal(got_max, _window_ref(v, lo, lo + w, np.max, -INF))
    assert got_all.dtype == np.bool_ and got_any.dtype == np.bool_
    assert np.array_equal(got_all, _window_ref(b, lo, lo + w, np.all, True))
    assert np.array_equal(got_any, _window_ref(b, lo, lo + w, np.any, False))


def test_sliding_long_window_against_stride_tricks():
    rng = np.random.default_rng(3)
    v = rng.standard_normal(12_000)
    before = v.copy()
    for lo, w in [(0, 5000), (7, 9000), (3, 4096), (0, 4097), (11_990, 5000)]:
        got = window_min(v, lo, lo + w - 1)
        pad = np.concatenate([v[lo:], np.full(w - 1, INF)])
        want = np.lib.stride_tricks.sliding_window_view(pad, w).min(axis=1)
        want = np.concatenate([want[: len(v) - lo], np.full(lo, INF)])[: len(v)]
        assert np.array_equal(got, want), (lo, w)
    # A window longer than the array: the suffix minimum / maximum.
    assert np.array_equal(window_min(v, 0, 40_000), np.minimum.accumulate(v[::-1])[::-1])
    assert np.array_equal(window_max(v, 2, 40_000)[:-2], np.maximum.accumulate(v[::-1])[::-1][2:])
    assert np.array_equal(v, before)


def test_sliding_argument_errors_and_int_input():
    assert window_min(np.array([3, 1, 2]), 0, 1).tolist() == [1.0, 1.0, 2.0]
    assert window_min([], 0, 3).shape == (0,)
    with pytest.raises(ValueError):
        window_min([1.0], 2, 1)
    with pytest.raises(ValueError):
        window_min([1.0], -1, 1)
    with pytest.raises(TypeError):
        window_max([1.0], 0, 1.5)
    with pytest.raises(ValueError):
        window_max(np.zeros((2, 2)), 0, 1)


# ---------------------------------------------------------------------------------------------
# Smooth min / max


@settings(max_examples=300, deadline=None)
@given(
    st.lists(st.floats(-1e3, 1e3, allow_nan=False), min_size=1, max_size=12),
    st.floats(0.05, 200),
)
def test_smooth_min_bounds(vals, eta):
    v = np.array(vals)
    m, k = v.min(), len(v)
    s = smooth_min(v, eta)
    assert s <= m
    assert s >= m - math.log(k) / eta - 1e-9 * (1 + abs(m))
    s_max = smooth_max(v, eta)
    assert v.max() <= s_max <= v.max() + math.log(k) / eta + 1e-9 * (1 + abs(v.max()))


def test_smooth_min_no_overflow_and_infinities():
    s = smooth_min(np.array([1e4, 1e4 + 1.0]), 10.0)
    assert math.isfinite(s)
    assert s == pytest.approx(1e4 - math.log1p(math.exp(-10.0)) / 10.0, rel=0, abs=1e-9)
    assert smooth_min([-1e4, 5.0], 10.0) == pytest.approx(-1e4)
    assert smooth_max([1e4, -1e4], 10.0) == pytest.approx(1e4)
    assert smooth_min([INF, 1.0, 1.0], 2.0) == pytest.approx(1.0 - math.log(2.0) / 2.0)
    assert smooth_min([INF, INF], 2.0) == INF
    assert smooth_min([-INF, 1.0], 2.0) == -INF
    assert smooth_max([-INF, 3.0], 2.0) == 3.0
    assert smooth_min([2.0], 5.0) == 2.0
    with pytest.raises(STLError):
        smooth_min([1.0], 0.0)


def test_smooth_min_axis():
    v = np.array([[0.0, 5.0, INF], [0.0, 5.0, INF]])
    out0 = smooth_min(v, 1.0, axis=0)
    assert out0.shape == (3,)
    assert out0[0] == pytest.approx(-math.log(2.0)) and out0[2] == INF
    out1 = smooth_min(v, 1.0, axis=1)
    assert np.allclose(out1, -math.log1p(math.exp(-5.0)))
    assert smooth_min(v, 1.0, axis=None) == pytest.approx(-math.log(2 + 2 * math.exp(-5.0)))


# ---------------------------------------------------------------------------------------------
# rtamt agreement (optional: only where rtamt is installed)


def _rtamt_eval(text, tr):
    rtamt = pytest.importorskip("rtamt")
    spec = rtamt.StlDiscreteTimeSpecification()
    spec.declare_var("x", "float")
    spec.declare_var("y", "float")
    spec.spec = text
    spec.parse()
    n = len(tr["x"])
    out = spec.evaluate(
        {"time": list(range(n)), "x": list(map(float, tr["x"])), "y": list(map(float, tr["y"]))}
    )
    return np.array([v for _, v in out])


@pytest.mark.parametrize(
    ("text", "phi"),
    [
        ("eventually[1:3](x >= 0)", Eventually(PX, 1, 3)),
        ("always[0:4](y <= 1)", Always(y <= 1, 0, 4)),
        (
            "(eventually[2:5](x >= 1)) and (always[0:3](y <= 2))",
            Eventually(x >= 1, 2, 5) & Always(y <= 2, 0, 3),
        ),
        ("always[0:6](eventually[0:2](x >= 0.5))", Always(Eventually(x >= 0.5, 0, 2), 0, 6)),
    ],
)
def test_agrees_with_rtamt_on_eventually_always(text, phi):
    rng = np.random.default_rng(len(text))
    tr = {"x": rng.integers(-3, 4, 25).astype(float), "y": rng.standard_normal(25)}
    assert np.array_equal(robustness(phi, tr), _rtamt_eval(text, tr))


def test_rtamt_until_leaves_left_unchecked_at_t_prime():
    # Documented difference: rtamt checks phi1 on [t, t') only.
    tr = {"x": np.array([1.0, -1.0, 0.0]), "y": np.array([-1.0, 1.0, 0.0])}
    theirs = _rtamt_eval("(x >= 0) until[1:1] (y >= 0)", tr)
    ours = robustness(Until(PX, PY, 1, 1), tr)
    assert theirs[0] == 1.0 and ours[0] == -1.0
