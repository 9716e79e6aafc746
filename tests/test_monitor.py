"""The online monitor against the offline semantics and brute-force references.

* ``delayed`` equals :func:`robustness` of the whole trace one horizon back, exactly;
* every interval contains the offline robustness at 0 of random completions of the prefix
  within the bounds, and for one-predicate formulas it is the tightest interval (its ends are
  reached by the completions at the bounds);
* the verdict is never wrong, never changes once decided, and is decided at the horizon;
* chunks and single samples give the same verdicts, in any mix;
* bad input raises a :class:`MonitorError` naming the bad value, and leaves the state as it was.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from stlcontrol import parse, robustness, satisfied
from stlcontrol.errors import MonitorError, ParseError, STLError, STLTypeError
from stlcontrol.monitor import OPEN, SATISFIED, VIOLATED, Monitor, Verdict, Verdicts
from stlcontrol.stl.ast import Always, And, Eventually, Implies, Not, Or, TrueF, Until
from stlcontrol.stl.expr import Call, norm, signal

x, y = signal("x"), signal("y")
BOUNDS = {"x": (-3.0, 3.0), "y": (-3.0, 3.0)}


def _predicate(rng):
    c = float(rng.choice([-1.0, -0.5, 0.0, 0.5, 1.0]))
    k = int(rng.integers(10))
    return [x >= c, x <= c, y >= c, y <= c, x + y <= c, Call("abs", x - y) >= c,
            2 * x - y >= c, norm([x, y]) <= c + 2, Call("exp", x / 2) - 1 >= c,
            -(y * x) / 3 <= c][k]


def random_formula(rng, depth: int, dt: float = 1.0):
    """A random formula of every node kind, intervals of 0-4 steps."""
    if depth == 0 or rng.random() < 0.2:
        return TrueF() if rng.random() < 0.05 else _predicate(rng)
    kind = int(rng.integers(8))
    a = int(rng.integers(0, 3))
    b = a + int(rng.integers(0, 3))
    sub = lambda: random_formula(rng, depth - 1, dt)  # noqa: E731
    if kind == 0:
        return Not(sub())
    if kind == 1:
        return And((sub(), sub()))
    if kind == 2:
        return Or((sub(), sub(), sub()))
    if kind == 3:
        return Implies(sub(), sub())
    if kind in (4, 5):
        return (Eventually if kind == 4 else Always)(sub(), a * dt, b * dt)
    return Until(sub(), sub(), a * dt, b * dt)


def random_trace(rng, n: int, lo: float = -3.0, hi: float = 3.0, ties: bool = False):
    tr = {k: rng.uniform(lo, hi, n) for k in ("x", "y")}
    if ties:  # few distinct values: the wedges' ties are exercised
        tr = {k: np.round(v) for k, v in tr.items()}
    return tr


def _used(phi, tr):
    return {k: v for k, v in tr.items() if k in phi.signals()}


def run_samples(m: Monitor, tr) -> list[Verdict]:
    n = len(next(iter(tr.values()))) if tr else 0
    return [m.update({k: float(v[i]) for k, v in tr.items()}) for i in range(n)]


def _field(vs, name):
    return np.array([getattr(v, name) for v in vs])


# ------------------------------------------------------------------ delayed values


@pytest.mark.parametrize("seed", range(300))
def test_delayed_equals_offline_robustness(seed):
    rng = np.random.default_rng(seed)
    dt = 0.5 if seed % 3 == 0 else 1.0
    phi = random_formula(rng, 3, dt)
    until = "paper" if seed % 5 == 0 else "standard"
    tr = _used(phi, random_trace(rng, int(rng.integers(1, 40)), ties=seed % 2 == 0))
    if not tr:
        tr = {}
    m = Monitor(phi, dt, until=until)
    n = len(next(iter(tr.values()))) if tr else 12
    vs = run_samples(m, tr) if tr else [m.update({}) for _ in range(n)]
    H = m.horizon_steps
    d = _field(vs, "delayed")
    assert np.isnan(d[:H]).all()
    if n > H:
        off = robustness(phi, tr or {"_": np.zeros(n)}, dt, until=until)
        np.testing.assert_array_equal(d[H:], off[: n - H])
    assert m.horizon == pytest.approx(phi.horizon)


@pytest.mark.parametrize("text", [
    "G[0,100](x >= -3)",
    "F[40,60](x >= 1) & G[0,150](y <= 2)",
    "(x >= 0) U[10,50] (y >= 1)",
    "G[0,1000](F[0,50](x >= 0.5))",
    "(x >= 0) U[0,30] (F[0, 5] (y >= 1))",
])
def test_long_windows_against_offline_in_mixed_chunks(text):
    """Long windows (the wedges' expiry, the two-stack queue's flips), chunks of every size
    between single samples (the per-sample structures rebuilt from the tails)."""
    phi = parse(text)
    rng = np.random.default_rng(7)
    n = 4000
    tr = _used(phi, {"x": rng.normal(0, 2, n), "y": rng.normal(0, 2, n)})
    off = robustness(phi, tr, 1.0)
    m = Monitor(phi, 1.0)
    out = []
    i = 0
    for size in [1, 700, 1, 1, 33, 1500, 1, 2, 999] * 10:
        if i >= n:
            break
        if size == 1:
            out.append(m.update({k: float(v[i]) for k, v in tr.items()}).delayed)
        else:
            out.extend(m.update({k: v[i:i + size] for k, v in tr.items()}).delayed)
        i += size
    d = np.array(out)
    H = m.horizon_steps
    np.testing.assert_array_equal(d[H:], off[: len(d) - H])


# ------------------------------------------------------------------ chunks


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10**6), cuts=st.lists(st.integers(1, 12), min_size=1, max_size=8))
def test_chunks_and_single_samples_agree(seed, cuts):
    rng = np.random.default_rng(seed)
    phi = random_formula(rng, 3)
    tr = _used(phi, random_trace(rng, int(rng.integers(1, 45)), ties=seed % 2 == 0))
    if not tr:
        return
    n = len(next(iter(tr.values())))
    ref = run_samples(Monitor(phi, 1.0, {k: BOUNDS[k] for k in tr}), tr)
    m = Monitor(phi, 1.0, {k: BOUNDS[k] for k in tr})
    got: list[Verdict] = []
    i, c = 0, 0
    while i < n:
        size = cuts[c % len(cuts)]
        c += 1
        if size == 1:
            got.append(m.update({k: float(v[i]) for k, v in tr.items()}))
        else:
            vs = m.update({k: v[i:i + size] for k, v in tr.items()})
            assert isinstance(vs, Verdicts) and len(vs) == min(size, n - i)
            got.extend(vs)
        i += size
    assert len(got) == n
    for name in ("time", "lower", "upper", "delayed"):
        np.testing.assert_array_equal(_field(got, name), _field(ref, name))
    assert [v.verdict for v in got] == [v.verdict for v in ref]


# ------------------------------------------------------------------ intervals at time 0


def _completion(rng, prefix, length, kind):
    out = {}
    for k, v in prefix.items():
        lo, hi = BOUNDS[k]
        tail = length - len(v)
        if kind == "lo":
            t = np.full(tail, lo)
        elif kind == "hi":
            t = np.full(tail, hi)
        elif kind == "corners":
            t = rng.choice([lo, hi], tail)
        else:
            t = rng.uniform(lo, hi, tail)
        out[k] = np.concatenate((v, t))
    return out


@pytest.mark.parametrize("seed", range(200))
def test_intervals_contain_every_completion(seed):
    rng = np.random.default_rng(1000 + seed)
    phi = random_formula(rng, 3)
    until = "paper" if seed % 4 == 0 else "standard"
    tr = _used(phi, random_trace(rng, 60, ties=seed % 2 == 1))
    if not tr:
        return
    m = Monitor(phi, 1.0, {k: BOUNDS[k] for k in tr}, until=until)
    H = m.horizon_steps
    vs = run_samples(m, {k: v[: H + 3] for k, v in tr.items()})
    total = H + 1
    for p, v in enumerate(vs):
        assert v.lower <= v.upper
        prefix = {k: a[: p + 1] for k, a in tr.items()}
        for kind in ("lo", "hi", "corners", "uniform", "uniform"):
            comp = _completion(rng, prefix, max(total, p + 1), kind)
            rho = robustness(phi, comp, 1.0, until=until)[0]
            assert v.lower <= rho <= v.upper, (p, kind, v, rho)
        if p >= H:
            assert v.lower == v.upper == vs[H].delayed


@pytest.mark.parametrize("seed", range(60))
def test_one_predicate_intervals_are_tightest(seed):
    """With one predicate ``x >= c`` (or ``<=``) the ends of the interval are the values of
    the completions that stay at a bound."""
    rng = np.random.default_rng(5000 + seed)

    def one(depth):
        if depth == 0:
            return x >= 0.5 if rng.random() < 0.5 else x <= -0.5
        kind = int(rng.integers(4))
        a = int(rng.integers(0, 3))
        b = a + int(rng.integers(0, 4))
        if kind == 0:
            return Not(one(depth - 1))
        if kind == 1:
            return Eventually(one(depth - 1), a, b)
        if kind == 2:
            return Always(one(depth - 1), a, b)
        return Or((one(depth - 1), TrueF())) if rng.random() < 0.3 else one(depth - 1)

    phi = one(3)
    tr = {"x": rng.uniform(-3, 3, 30)}
    m = Monitor(phi, 1.0, {"x": BOUNDS["x"]})
    H = m.horizon_steps
    for p, v in enumerate(run_samples(m, tr)[: H + 1]):
        prefix = {"x": tr["x"][: p + 1]}
        ends = [robustness(phi, _completion(rng, prefix, max(H + 1, p + 1), kind), 1.0)[0]
                for kind in ("lo", "hi")]
        assert (v.lower, v.upper) == (min(ends), max(ends)), (p, v, ends)


def test_interval_of_the_documented_example():
    m = Monitor("G[0,100](x >= -3)", 1.0, {"x": (-10, 10)})
    v = m.update({"x": 0.0})
    assert (v.lower, v.upper, v.verdict) == (-7.0, 3.0, OPEN)
    v = m.update({"x": -1.0})
    assert (v.lower, v.upper) == (-7.0, 2.0)
    m = Monitor("G[0,100](x >= -3)", 1.0)  # unbounded signal: nothing known of the future
    assert m.update({"x": 5.0}).lower == -math.inf


# ------------------------------------------------------------------ verdicts


@pytest.mark.parametrize("seed", range(200))
def test_verdicts_are_never_wrong_and_decided_at_the_horizon(seed):
    rng = np.random.default_rng(9000 + seed)
    phi = random_formula(rng, 3)
    tr = _used(phi, random_trace(rng, 40, ties=True))
    if not tr:
        return
    m = Monitor(phi, 1.0, {k: BOUNDS[k] for k in tr})
    H = m.horizon_steps
    n = max(H + 1, 1)
    tr = {k: np.resize(v, n) for k, v in tr.items()}
    truth = satisfied(phi, tr, 1.0)
    decided = None
    for k, v in enumerate(run_samples(m, tr)):
        assert v.verdict in (SATISFIED, VIOLATED, OPEN)
        if v.verdict != OPEN:
            assert v.verdict == (SATISFIED if truth else VIOLATED)
            decided = v.verdict if decided is None else decided
            assert v.verdict == decided  # never changes once decided
        else:
            assert decided is None
        if k >= H:
            assert v.decided


def test_zero_robustness_is_decided_as_the_boolean_semantics():
    m = Monitor("G[0,1] (x >= 0)", 1.0)
    assert m.update({"x": 0.0}).verdict == OPEN
    v = m.update({"x": 0.0})
    assert (v.lower, v.upper, v.verdict) == (0.0, 0.0, SATISFIED)
    v = Monitor("!(x >= 0)", 1.0).update({"x": 0.0})
    assert v.upper == 0.0 and v.verdict == VIOLATED
    assert Monitor("true", 1.0).update({}).verdict == SATISFIED


# ------------------------------------------------------------------ bad input


def test_bad_samples_are_refused_and_leave_the_state_unchanged():
    m = Monitor("F[0, 3] (x >= 1) & (y <= 2)", 1.0, {"x": (-5, 5)})
    m.update({"x": 0.0, "y": 0.0})
    with pytest.raises(MonitorError, match="unknown signal.*'z'.*reads x, y"):
        m.update({"x": 0.0, "y": 0.0, "z": 1.0})
    with pytest.raises(MonitorError, match="missing signal.*'y'"):
        m.update({"x": 0.0})
    with pytest.raises(MonitorError, match="'x' = 7.0 is outside its declared bounds"):
        m.update({"x": 7.0, "y": 0.0})
    with pytest.raises(MonitorError, match="'y' is NaN"):
        m.update({"x": 0.0, "y": math.nan})
    with pytest.raises(MonitorError, match="'x' must be a real number, got 'a'"):
        m.update({"x": "a", "y": 0.0})
    with pytest.raises(MonitorError, match="sample 6: signal 'x' = 9.0 is outside"):
        m.update({"x": np.array([0.0, 1.0, 2.0, 3.0, 4.0, 9.0]), "y": np.zeros(6)})
    with pytest.raises(MonitorError, match="different lengths"):
        m.update({"x": np.zeros(3), "y": np.zeros(2)})
    with pytest.raises(MonitorError, match="1-D array"):
        m.update({"x": np.zeros((2, 2)), "y": np.zeros((2, 2))})
    with pytest.raises(MonitorError, match="mapping"):
        m.update([0.0, 0.0])  # type: ignore[arg-type]
    assert m.samples == 1
    assert m.update({"x": 2.0, "y": 0.0}).time == 1.0


@pytest.mark.parametrize("bounds, match", [
    ({"x": (1, -1)}, "lo <= hi"),
    ({"x": (0, math.nan)}, "no nan"),
    ({"x": (math.inf, math.inf)}, "lo < inf"),
    ({"x": 3}, "pair"),
    ({"x": "ab"}, "pair"),
    ({"z": (0, 1)}, "'z', which the formula does not read"),
    ([("x", (0, 1))], "mapping"),
])
def test_bad_bounds_are_refused(bounds, match):
    with pytest.raises(MonitorError, match=match):
        Monitor("x >= 0", 1.0, bounds)


def test_bad_formula_dt_and_intervals_are_refused():
    with pytest.raises(MonitorError, match="dt must be"):
        Monitor("x >= 0", 0.0)
    with pytest.raises(MonitorError, match=r"interval F\[0, 0.25\] is not a whole multiple"):
        Monitor("F[0, 0.25] (x >= 0)", 0.1)
    with pytest.raises(ParseError):
        Monitor("F[0, 1] (x >= ", 1.0)
    with pytest.raises(STLTypeError, match="formula or its text"):
        Monitor(3, 1.0)  # type: ignore[arg-type]
    with pytest.raises(STLError, match="until= must be one of"):
        Monitor("x >= 0", 1.0, until="weak")
    m = Monitor("sqrt(x) >= 1", 1.0)
    with pytest.raises(MonitorError, match="NaN"):
        m.update({"x": -1.0})


def test_monitor_error_is_a_value_error():
    assert issubclass(MonitorError, ValueError)


def test_reset_starts_a_new_trace():
    m = Monitor("F[0, 2] (x >= 1)", 1.0)
    first = [m.update({"x": v}) for v in (0.0, 2.0, 0.0)]
    m.reset()
    assert [m.update({"x": v}) for v in (0.0, 2.0, 0.0)] == first


def test_a_nan_predicate_changes_nothing():
    m = Monitor("F[0, 2] (x >= 0) & G[0, 1] (sqrt(x) >= 1)", 1.0)
    ref = Monitor("F[0, 2] (x >= 0) & G[0, 1] (sqrt(x) >= 1)", 1.0)
    for v in (4.0, 2.0, 9.0):
        m.update({"x": v})
        ref.update({"x": v})
    with pytest.raises(MonitorError, match="sample 3: predicate sqrt.*NaN"):
        m.update({"x": -1.0})
    with pytest.raises(MonitorError, match="sample 5: predicate sqrt.*NaN"):
        m.update({"x": np.array([1.0, 1.0, -1.0])})
    tail = np.array([3.0, 0.5, 2.0, 7.0])
    assert list(m.update({"x": tail})) == list(ref.update({"x": tail}))


def test_formulas_without_signals_are_decided_at_their_horizon():
    for text, verdict in [("F[1, 2] true", SATISFIED), ("G[1, 2] !true", VIOLATED),
                          ("true U[2, 3] true", SATISFIED)]:
        m = Monitor(text, 1.0)
        vs = [m.update({}) for _ in range(m.horizon_steps + 1)]
        assert vs[-1].verdict == verdict, text
        rho = robustness(parse(text), {"_": np.zeros(len(vs))}, 1.0)[0]
        assert vs[-1].lower == vs[-1].upper == rho


@pytest.mark.parametrize("text", ["G[0,30] F[0,10] (x >= 0.5)", "F[5,25] G[0,8] (x <= 1)",
                                  "!(G[0,20] F[2,6] (x >= 0))", "F[0,12] G[3,9] F[0,4] (x >= 1)"])
def test_nested_windows_intervals_are_tightest_at_every_step(text):
    """Partly seen inner windows (the numpy part of the time-0 interval), checked at every
    sample against the completions at the bounds."""
    phi = parse(text)
    rng = np.random.default_rng(11)
    m = Monitor(phi, 1.0, {"x": BOUNDS["x"]})
    H = m.horizon_steps
    tr = {"x": np.round(rng.uniform(-3, 3, H + 5), 1)}
    for p, v in enumerate(run_samples(m, tr)):
        prefix = {"x": tr["x"][: p + 1]}
        ends = [robustness(phi, _completion(rng, prefix, max(H + 1, p + 1), kind), 1.0)[0]
                for kind in ("lo", "hi")]
        assert (v.lower, v.upper) == (min(ends), max(ends)), (p, v, ends)


# ------------------------------------------------------------------ predicate functions


def _random_expr(rng, depth):
    from stlcontrol.stl.expr import BinOp, Const, Neg, Var, Vector

    if depth == 0 or rng.random() < 0.25:
        return Var(str(rng.choice(["x", "y"]))) if rng.random() < 0.7 else Const(
            float(rng.choice([-2.0, -0.5, 0.0, 1.0, 3.0])))
    kind = int(rng.integers(7))
    sub = lambda: _random_expr(rng, depth - 1)  # noqa: E731
    if kind <= 3:
        return BinOp("+-*/"[kind], sub(), sub())
    if kind == 4:
        return Neg(sub())
    if kind == 5:
        return Call(str(rng.choice(["abs", "sqrt", "exp"])), sub())
    return Call("norm", Vector((sub(), sub())))


@pytest.mark.parametrize("seed", range(300))
def test_predicate_closures_and_ranges(seed):
    """The one-sample closure gives the numpy backend's value bit for bit, and the interval
    range of an expression contains its value at every point of the box."""
    from stlcontrol.monitor.predicates import expr_range, scalar_function

    rng = np.random.default_rng(seed)
    e = _random_expr(rng, 4)
    box = {"x": (-2.0, 1.5), "y": (0.0, 3.0)} if seed % 2 else {"x": (-1.0, -1.0)}
    lo, hi = expr_range(e, box)
    assert lo <= hi
    f = scalar_function(e)
    pts = {k: np.concatenate(([a, b], rng.uniform(a, b, 30))) for k, (a, b) in box.items()}
    pts.setdefault("y", rng.normal(0, 5, 32))
    with np.errstate(all="ignore"):
        ref = np.broadcast_to(np.asarray(e.evaluate(pts), dtype=float), (32,))
    for i in range(32):
        v = f({k: float(a[i]) for k, a in pts.items()})
        assert (math.isnan(v) and math.isnan(ref[i])) or v == ref[i], (str(e), i, v, ref[i])
        if not math.isnan(v):
            assert lo <= v <= hi, (str(e), v, lo, hi)
