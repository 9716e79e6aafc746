"""The compiled (numba) robustness path against the numpy one: same values, same errors.

stlcontrol.stl.kernels chooses the path; the tests here run the compiled kernels and need
numba, which the dev extra installs (without it they fail, the first one saying why). Values
are compared with ``np.array_equal`` (exact; ``-0.0 == 0.0``: the sign of a zero is not
specified by either path).
"""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stlcontrol.errors import STLError, TraceError
from stlcontrol.stl import kernels, semantics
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
from stlcontrol.stl.expr import BinOp, Call, Const, Neg, Var, norm, signal
from stlcontrol.stl.semantics import robustness
from stlcontrol.stl.sliding import window_max, window_min

INF = math.inf
x, y = signal("x"), signal("y")



def test_numba_is_installed_with_the_dev_extra():
    """The compiled path's tests below need numba, which ``pip install -e '.[dev]'``
    installs: without it they fail here first, with the reason, rather than being skipped."""
    assert kernels.numba_available(), "numba is missing: pip install -e '.[dev]'"


class _NumpyPathRan(AssertionError):
    pass


def compiled(phi, tr, dt=1.0, **kw):
    """numba's robustness, checked not to have fallen back to the numpy path (a silent
    fallback would make every comparison trivially true)."""
    original = semantics._Evaluator

    def boom(*a, **k):
        raise _NumpyPathRan("the numpy path ran")

    semantics._Evaluator = boom  # type: ignore[misc, assignment]
    try:
        out = robustness(phi, tr, dt, kernel="numba", **kw)
    finally:
        semantics._Evaluator = original  # type: ignore[misc]
    assert out.dtype == np.float64
    return out


def _both(phi, tr, dt=1.0, **kw):
    """(numpy's, numba's) robustness."""
    ref = robustness(phi, tr, dt, kernel="numpy", **kw)
    got = compiled(phi, tr, dt, **kw)
    assert got.shape == ref.shape
    return ref, got


# --------------------------------------------------------------------------------------------
# Choosing the path (no numba needed)


def test_choose_reads_argument_then_environment(monkeypatch):
    monkeypatch.delenv(kernels.ENV_VAR, raising=False)
    assert kernels.choose("numpy", 10**7) == "numpy"
    assert kernels.choose(None, 10) == "numpy"  # auto, short trace
    monkeypatch.setenv(kernels.ENV_VAR, "numpy")
    assert kernels.choose(None, 10**7) == "numpy"
    monkeypatch.setenv(kernels.ENV_VAR, "fast")
    with pytest.raises(STLError, match="STLCONTROL_KERNEL must be one of"):
        kernels.choose(None, 10)
    with pytest.raises(STLError, match="kernel= must be one of"):
        kernels.choose("cuda", 10)
    with pytest.raises(STLError, match="kernel= must be one of"):
        robustness(x >= 0, {"x": [1.0]}, kernel="cuda")


def test_auto_uses_numba_only_on_long_traces(monkeypatch):
    monkeypatch.delenv(kernels.ENV_VAR, raising=False)
    expected = "numba" if kernels.numba_available() else "numpy"
    assert kernels.choose("auto", kernels.AUTO_MIN_SAMPLES - 1) == "numpy"
    assert kernels.choose("auto", kernels.AUTO_MIN_SAMPLES) == expected


def test_forcing_numba_without_it_is_an_error_and_auto_falls_back(monkeypatch):
    monkeypatch.setattr(kernels, "_module", None)
    monkeypatch.setattr(kernels, "_import_error", "numba is not installed")
    with pytest.raises(STLError, match=r"'numba' asked for, but numba is not installed"):
        kernels.choose("numba", 10)
    with pytest.raises(STLError, match="stlcontrol\\[fast\\]"):
        robustness(x >= 0, {"x": [1.0]}, kernel="numba")
    assert kernels.choose("auto", 10**7) == "numpy"
    rho = robustness(Always(x >= 0, 0, 2), {"x": np.arange(30000.0)})  # auto: numpy
    assert rho[0] == 0.0


def test_importing_stlcontrol_imports_no_numba():
    code = ("import sys, stlcontrol, stlcontrol.stl.semantics, stlcontrol.stl.kernels;"
            " assert 'numba' not in sys.modules, 'numba imported'")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_satisfaction_has_no_kernel_choice():
    with pytest.raises(TypeError):
        semantics.satisfaction(x >= 0, {"x": [1.0]}, kernel="numba")


# --------------------------------------------------------------------------------------------
# Affine predicates: read as x * a + c, bit for bit as numpy computes h


SPECIAL = np.array([0.0, -0.0, 1.0, -1.0, 0.1, -2.5, 1e308, -1e308, 5e-324, INF, -INF, 3.0,
                    1 / 3, 2.0 ** -1074, 7.0])


@pytest.mark.parametrize("h", [
    Var("x"), Neg(Var("x")),
    x - 1.0, 1.0 - x, x + 0.25, 0.25 + x, x - (-3.0), -3.0 - x,
    x * 3.0, 3.0 * x, 2.5 * x - 1.0, 1.0 - 2.5 * x, x * -0.1 + 0.3, -x + 2.0, 2.0 - (-x),
    x - 0.0, 0.0 - x, x + (-0.0), x - BinOp("*", Const(2.0), Const(3.0)),
    x - Call("sqrt", Const(2.0)), x * 0.0 + 1.0,
])
def test_affine_form_is_exact(h):
    form = kernels.affine_form(h)
    assert form is not None and form[0] == "x"
    _, a, c = form
    with np.errstate(invalid="ignore", over="ignore"):
        want = np.asarray(h.evaluate({"x": SPECIAL}), dtype=float)
        got = SPECIAL * a + c
    # bit for bit, NaN and the sign of zero included
    assert np.array_equal(want.view(np.int64), got.view(np.int64)), (want, got)


@pytest.mark.parametrize("h", [
    x / 2.0, (x + 1.0) - 2.0, x * y, x - y, 2.0 * (x - 1.0), Call("abs", x), norm([x, y]),
    Const(1.0), x * x, 1.0 / x,
])
def test_other_expressions_have_no_affine_form(h):
    assert kernels.affine_form(h) is None


# --------------------------------------------------------------------------------------------
# The window kernel against stl/sliding.py


def _kernel():
    module = kernels._load()
    assert module is not None
    return module


def _window(v, lo, hi, op, acc=None):
    """The kernel's window of ``v`` (identity source), optionally combined with ``acc``."""
    k = _kernel()
    out = np.empty(len(v)) if acc is None else acc.copy()
    mode = {("min", False): k.MIN, ("min", True): k.MIN_ACC, ("max", False): k.MAX,
            ("max", True): k.MAX_ACC}[op, acc is not None]
    a, c = (1.0, -0.0) if op == "min" else (-1.0, 0.0)
    assert k.window(np.ascontiguousarray(v, dtype=float), a, c, lo, hi, out, mode) == 0
    return out


def _ref(v, lo, hi, op, acc=None):
    w = (window_min if op == "min" else window_max)(v, lo, hi)
    if acc is None:
        return w
    return (np.minimum if op == "min" else np.maximum)(acc, w)


@pytest.mark.parametrize("n", [1, 2, 7, 23, 24, 25, 100, 1023, 1024, 1025, 5000, 9001])
@pytest.mark.parametrize("w", [1, 2, 3, 8, 16, 23, 24, 25, 40, 101, 4095, 4096, 4097, 9001])
def test_window_kernel_matches_sliding(n, w):
    rng = np.random.default_rng(n * 10007 + w)
    v = rng.normal(size=n)
    v[rng.random(n) < 0.05] = INF
    v[rng.random(n) < 0.05] = -INF
    acc = rng.normal(size=n)
    for lo in sorted({0, 1, 3, n - 1, n, n + 5}):
        if lo < 0:
            continue
        for op in ("min", "max"):
            for a in (None, acc):
                got = _window(v, lo, lo + w - 1, op, a)
                want = _ref(v, lo, lo + w - 1, op, a)
                assert np.array_equal(got, want), (n, w, lo, op, a is None)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.sampled_from([-1.0, 0.0, 1.0, 2.0, INF, -INF]) | st.floats(-5, 5),
                min_size=1, max_size=300),
       st.integers(0, 40), st.integers(0, 400), st.sampled_from(["min", "max"]),
       st.booleans())
def test_window_kernel_random(vals, lo, w, op, acc):
    v = np.array(vals)
    a = np.linspace(-3, 3, len(v)) if acc else None
    assert np.array_equal(_window(v, lo, lo + w, op, a), _ref(v, lo, lo + w, op, a))


def test_window_kernel_counts_nan_and_reads_only_from_lo():
    k = _kernel()
    v = np.arange(50.0)
    v[3] = np.nan
    out = np.empty(50)
    assert k.window(v, 1.0, -0.0, 0, 30, out, k.MIN) == 1
    assert k.window(v, 1.0, -0.0, 4, 30, out, k.MIN) == 0  # v[3] is not read
    assert k.nan_count(v, 1.0, -0.0, 0, 4) == 1
    assert k.nan_count(v, 0.0, 1.0, 0, 50) == 1
    v[3] = INF
    assert k.nan_count(v, 0.0, 1.0, 0, 50) == 1  # 0 * inf


# --------------------------------------------------------------------------------------------
# The fused kernels: the lazy window maxima and the four-way Until chain, directly


def _signal(kind, n, rng):
    """Test signals: random, ties, monotone (windows never decided by a few samples, chains
    without resets), a saw tooth (some windows decided, some not), infinities."""
    if kind == "normal":
        return rng.normal(0.0, 2.0, n)
    if kind == "ties":
        return rng.integers(-2, 3, n).astype(float)
    if kind == "up":
        return np.linspace(-5.0, 5.0, n)
    if kind == "down":
        return np.linspace(5.0, -5.0, n)
    if kind == "saw":
        return (np.arange(n) % 97) / 10.0 - 4.0
    v = rng.normal(0.0, 2.0, n)
    v[rng.random(n) < 0.05] = INF
    v[rng.random(n) < 0.05] = -INF
    return v


KINDS = ["normal", "ties", "up", "down", "saw", "inf"]


@pytest.mark.parametrize("w", [1, 2, 7, 8, 9, 21, 41, 48, 49, 151])
@pytest.mark.parametrize("level", ["none", "few", "many", "all"])
@pytest.mark.parametrize("neg", [False, True])
def test_lazy_window_maximum_is_the_whole_window(w, level, neg):
    """``_lazy_max`` (``o = min(o, max of -h over the window)``) on each of its paths:
    nothing to compute, a few windows one by one, all windows (``o`` above every window)."""
    k = _kernel()
    rng = np.random.default_rng(w * 7 + len(level))
    m = 1000
    h = rng.normal(size=m + w - 1)
    pad = np.full(k._hlen(w, k._TILE_F) + k._TILE_F + w, INF)
    pad[:h.size] = h
    want_w = -np.lib.stride_tricks.sliding_window_view(h, w).min(axis=1)
    o = {"none": np.full(m, -INF), "all": np.full(m, INF),
         "few": np.where(rng.random(m) < 0.003, INF, -INF),
         "many": rng.normal(1.0, 1.0, m)}[level]
    want = np.minimum(o, want_w)
    bufs = [np.empty(k._TILE_F + w) for _ in range(3)]
    got = -o if neg else o.copy()
    k._lazy_max(got, pad, m, w, *bufs, neg)
    assert np.array_equal(-got if neg else got, want)


@pytest.mark.parametrize("live", [0, 1, 127, 128, 129, 130, 131, 1000, 2048])
@pytest.mark.parametrize("kinds", [("normal", "normal"), ("up", "down"), ("down", "up"),
                                   ("ties", "ties"), ("saw", "inf")])
def test_four_way_until_chain_equals_one_chain(live, kinds):
    """``_chain`` (four chains, three started from -inf and then corrected) equals the one
    backward chain, also where the corrections run a whole quarter (no resets)."""
    k = _kernel()
    rng = np.random.default_rng(live)
    r1 = _signal(kinds[0], live, rng)
    r2 = _signal(kinds[1], live, rng)
    for u in (-INF, 0.5, INF):
        want = np.empty(live)
        v = u
        for i in range(live - 1, -1, -1):
            v = min(r1[i], max(r2[i], v))
            want[i] = v
        got = np.empty(live)
        back = k._chain(r2, r1, live, u, got, r1, 0, r2, 0)
        assert np.array_equal(got, want), (u, kinds)
        assert back == (want[0] if live else u)


@pytest.mark.parametrize("n", [1, 5, 1023, 1024, 1025, 2047, 2048, 2049, 4100])
@pytest.mark.parametrize("kinds", [("normal", "normal"), ("up", "down"), ("down", "up"),
                                   ("ties", "saw"), ("saw", "normal"), ("inf", "ties")])
def test_fused_kernels_at_tile_boundaries(n, kinds):
    """The pair and Until kernels over several tiles, on signals that take each of their
    paths (lazy maxima decided or not, chains with and without resets)."""
    rng = np.random.default_rng(n)
    tr = {"x": _signal(kinds[0], n, rng), "y": _signal(kinds[1], n, rng)}
    formulas = [
        Eventually(x >= 1, 40, 60) & Always(y <= 2, 0, 150),
        Always(y <= 2, 0, 150) & Eventually(x >= 1, 40, 60),
        Eventually(x >= 1, 40, 60) | Always(y <= 2, 0, 150),
        Always(x >= 1, 3, 30) | Eventually(y <= 2, 0, 200),
        Eventually(x >= 1, 0, 20) & Eventually(y <= 2, 5, 9),
        Always(x >= 1, 0, 1500) & Always(y <= 2, 5, 60),
        (x >= 0) & Eventually(x >= 1, 40, 60) & Always(y <= 2, 0, 150),
        (y >= 0) | Always(x >= 1, 1, 2) | Eventually(y <= -2, 0, 7),
        Until(x >= 0, y >= 1, 10, 50),
        Until(x >= 0, y >= 1, 0, 50),
        Until(x >= 0, y >= 1, 60, 200),
        Until(y <= 1, x >= -1, 3, 3),
        Until(x >= 0, y >= 1, 2000, 2100),
    ]
    with np.errstate(invalid="ignore"):
        for phi in formulas:
            for until in ("standard", "paper"):
                try:
                    ref = robustness(phi, tr, until=until, kernel="numpy")
                except TraceError:  # inf - inf
                    continue
                assert np.array_equal(ref, compiled(phi, tr, until=until)), (phi, until)


# --------------------------------------------------------------------------------------------
# Whole formulas: numba's values equal numpy's


def _predicates():
    k = st.sampled_from([-1.0, 0.0, 0.5, 1.0, -0.0]) | st.floats(-3, 3, allow_subnormal=False)
    s = st.sampled_from([-2.0, -1.0, 0.5, 1.0, 3.0])
    sig = st.sampled_from([x, y])

    @st.composite
    def one(draw):
        v = draw(sig)
        form = draw(st.integers(0, 5))
        c = draw(k)
        if form == 0:
            lhs = v
        elif form == 1:
            lhs = draw(s) * v
        elif form == 2:
            lhs = v * draw(s) + c
        elif form == 3:
            lhs = -v
        elif form == 4:
            lhs = draw(s) * x + draw(s) * y  # two signals: the generic path
        else:
            lhs = Call("abs", v)
        return Predicate(lhs, draw(st.sampled_from(["<=", ">=", "<", ">"])), Const(draw(k)))

    return one()


@st.composite
def _formulas(draw, depth=3, span=60):
    if depth == 0 or draw(st.integers(0, 4)) == 0:
        return draw(_predicates()) if draw(st.integers(0, 9)) else TrueF()
    kind = draw(st.sampled_from(["not", "and", "or", "implies", "F", "G", "U", "U", "F", "G"]))
    sub = _formulas(depth - 1, span)
    if kind == "not":
        return Not(draw(sub))
    if kind in ("and", "or"):
        ops = tuple(draw(sub) for _ in range(draw(st.integers(2, 3))))
        return And(ops) if kind == "and" else Or(ops)
    if kind == "implies":
        return Implies(draw(sub), draw(sub))
    a = draw(st.integers(0, 12))
    b = a + draw(st.integers(0, span))
    if kind == "F":
        return Eventually(draw(sub), a, b)
    if kind == "G":
        return Always(draw(sub), a, b)
    return Until(draw(sub), draw(sub), a, b)


@st.composite
def _traces(draw, max_n=400):
    n = draw(st.integers(1, max_n))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    kind = draw(st.integers(0, 2))
    if kind == 0:
        tr = {s: rng.integers(-2, 3, n).astype(float) for s in "xy"}  # ties, zeros
    else:
        tr = {s: rng.normal(0.0, 2.0, n) for s in "xy"}
    if kind == 2:  # infinities
        for s in "xy":
            tr[s][rng.random(n) < 0.03] = INF
            tr[s][rng.random(n) < 0.03] = -INF
    return tr


@settings(max_examples=300, deadline=None)
@given(_formulas(), _traces(), st.sampled_from(["standard", "paper"]))
def test_random_formulas_same_values(phi, tr, until):
    with np.errstate(invalid="ignore"):
        try:
            ref = robustness(phi, tr, until=until, kernel="numpy")
        except TraceError:  # NaN from infinities (inf - inf): the error tests cover it
            with pytest.raises(TraceError):
                robustness(phi, tr, until=until, kernel="numba")
            return
    assert np.array_equal(ref, compiled(phi, tr, until=until)), phi


@settings(max_examples=40, deadline=None)
@given(_formulas(depth=2, span=3000), _traces(max_n=12000), st.sampled_from(["standard", "paper"]))
def test_random_formulas_long_windows(phi, tr, until):
    tr = {s: np.nan_to_num(v, posinf=9.0, neginf=-9.0) for s, v in tr.items()}
    ref, got = _both(phi, tr, until=until)
    assert np.array_equal(ref, got), phi


def _brute(phi, tr, until, n):
    """The robustness from the definitions, one sample at a time (O(n w^2); tiny traces),
    and whether a predicate evaluated to NaN somewhere (inf - inf: both paths raise then,
    while Python's min and max can hide a NaN operand)."""
    memo = {}
    saw_nan = []

    def rho(node):
        if id(node) in memo:
            return memo[id(node)]
        if isinstance(node, Predicate):
            v = np.broadcast_to(np.asarray(node.h.evaluate(tr), dtype=float), (n,)).copy()
            if np.isnan(v).any():
                saw_nan.append(True)
        elif isinstance(node, TrueF):
            v = np.ones(n)
        elif isinstance(node, Not):
            v = -rho(node.operand)
        elif isinstance(node, And | Or):
            pick = min if isinstance(node, And) else max
            vals = [rho(c) for c in node.operands]
            v = np.array([pick(c[t] for c in vals) for t in range(n)])
        elif isinstance(node, Implies):
            left, right = rho(node.left), rho(node.right)
            v = np.array([max(-left[t], right[t]) for t in range(n)])
        elif isinstance(node, Eventually | Always):
            a, b, r = int(node.a), int(node.b), rho(node.operand)
            pick, empty = (max, -INF) if isinstance(node, Eventually) else (min, INF)
            v = np.array([pick((r[s] for s in range(t + a, min(t + b, n - 1) + 1)), default=empty)
                          for t in range(n)])
        else:  # Until: sup over t' in [t+a, t+b] of min(r2(t'), inf of r1 over [start, t'])
            a, b = int(node.a), int(node.b)
            r1, r2 = rho(node.left), rho(node.right)
            v = np.full(n, -INF)
            for t in range(n):
                start = t if until == "standard" else t + a
                for tp in range(t + a, min(t + b, n - 1) + 1):
                    v[t] = max(v[t], min(r2[tp], min(r1[start:tp + 1])))
        memo[id(node)] = v
        return v

    out = rho(phi)
    return out, bool(saw_nan)


@settings(max_examples=200, deadline=None)
@given(_formulas(depth=3, span=12), _traces(max_n=40), st.sampled_from(["standard", "paper"]))
def test_random_formulas_match_the_definitions(phi, tr, until):
    """Both paths against the definitions."""
    n = len(tr["x"])
    with np.errstate(invalid="ignore"):
        want, saw_nan = _brute(phi, tr, until, n)
    if saw_nan or np.isnan(want).any():  # inf - inf: an error on both paths (tested elsewhere)
        return
    assert np.array_equal(robustness(phi, tr, until=until, kernel="numpy"), want), phi
    assert np.array_equal(compiled(phi, tr, until=until), want), phi


@pytest.mark.parametrize("phi, x_values, want", [
    # table: hand-computed values (truncated windows, empty windows, both Untils)
    (Always(x >= 1, 0, 2), [3, 1, 4, 2, 5], [0, 0, 1, 1, 4]),
    (Eventually(x >= 1, 1, 2), [3, 1, 4, 2, 5], [3, 3, 4, 4, -INF]),
    (Always(x >= 1, 4, 9), [3, 1, 4, 2, 5], [4, INF, INF, INF, INF]),
    (Until(x >= 0, x >= 2, 1, 2), [1, -1, 3, 0, 2], [-1, -1, 0, 0, -INF]),
    (Until(x >= 0, x >= 2, 2, 3), [5, -1, 3, 0, 2], [-1, -1, 0, -INF, -INF]),
    (Not(Eventually(x >= 1, 0, 1)) | (x <= 0), [3, 1, 4, 2, 5], [-2, -1, -3, -2, -4]),
])
@pytest.mark.parametrize("kernel", ["numpy", "numba"])
def test_table_of_values(phi, x_values, want, kernel):
    tr = {"x": np.array(x_values, dtype=float)}
    got = robustness(phi, tr, kernel="numpy") if kernel == "numpy" else compiled(phi, tr)
    assert np.array_equal(got, np.array(want, dtype=float)), got
    assert np.array_equal(_brute(phi, tr, "standard", len(x_values))[0], got)


def test_an_unimportable_numba_falls_back_to_numpy(tmp_path):
    """A numba that is found but cannot be imported (a broken install, a numpy it refuses):
    auto uses numpy, kernel="numba" says why."""
    fake = tmp_path / "numba"
    fake.mkdir()
    (fake / "__init__.py").write_text("raise ImportError('simulated broken numba')\n")
    code = (
        "import numpy as np\n"
        "from stlcontrol.errors import STLError\n"
        "from stlcontrol.stl import kernels\n"
        "from stlcontrol.stl.ast import Always\n"
        "from stlcontrol.stl.expr import signal\n"
        "from stlcontrol.stl.semantics import robustness\n"
        "phi = Always(signal('x') >= 0, 0, 5)\n"
        "tr = {'x': np.sin(np.arange(50000.0))}\n"
        "assert kernels.choose('auto', 50000) == 'numpy'\n"
        "assert np.array_equal(robustness(phi, tr), robustness(phi, tr, kernel='numpy'))\n"
        "try:\n"
        "    robustness(phi, tr, kernel='numba')\n"
        "except STLError as exc:\n"
        "    assert 'simulated broken numba' in str(exc), exc\n"
        "else:\n"
        "    raise SystemExit('kernel=numba did not fail')\n"
    )
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(tmp_path)] + sys.path)
    env.pop(kernels.ENV_VAR, None)
    subprocess.run([sys.executable, "-c", code], check=True, env=env)


def test_compiled_kernels_are_cached_on_disk(tmp_path):
    """A second process loads the kernels from numba's cache instead of compiling them."""
    code = (
        "import numpy as np\n"
        "from stlcontrol.stl import _numba_kernels as k\n"
        "from stlcontrol.stl.ast import Always, Eventually, Until\n"
        "from stlcontrol.stl.expr import signal\n"
        "from stlcontrol.stl.semantics import robustness\n"
        "x, y = signal('x'), signal('y')\n"
        "tr = {'x': np.sin(np.arange(3000.0)), 'y': np.cos(np.arange(3000.0))}\n"
        "for phi in (Always(x >= 0, 0, 5), Eventually(x >= 0, 2, 90) & Always(y <= 0, 0, 40),\n"
        "            Until(x >= 0, y >= 0, 3, 9)):\n"
        "    robustness(phi, tr, kernel='numba')\n"
        "used = (k.window, k.window_pair, k.until_fused)\n"
        "misses = sum(len(f.stats.cache_misses) for f in used)\n"
        "hits = sum(len(f.stats.cache_hits) for f in used)\n"
        "print(hits, misses)\n"
    )
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    env["PYTHONPATH"] = os.pathsep.join(sys.path)
    runs = [subprocess.run([sys.executable, "-c", code], check=True, env=env,
                           capture_output=True, text=True).stdout.split() for _ in range(2)]
    first, second = ([int(v) for v in r] for r in runs)
    assert first[1] > 0  # the first process compiled (the cache directory was empty)
    assert second == [first[0] + first[1], 0], (first, second)


ISSUE = {
    "a": Always(x >= -3, 0, 100),
    "b": Eventually(x >= 1, 40, 60) & Always(y <= 2, 0, 150),
    "c": Until(x >= 0, y >= 1, 10, 50),
    "d": Always(Eventually(x >= 0.5, 0, 50), 0, 1000),
}


@pytest.mark.parametrize("key", list(ISSUE))
@pytest.mark.parametrize("n", [1, 50, 151, 1001, 1051, 30000])
@pytest.mark.parametrize("until", ["standard", "paper"])
def test_issue_formulas(key, n, until):
    rng = np.random.default_rng(n)
    tr = {"x": rng.normal(0, 2, n), "y": rng.normal(0, 2, n)}
    ref, got = _both(ISSUE[key], tr, until=until)
    assert np.array_equal(ref, got)


def test_shared_nodes_and_mixed_operators():
    n = 5000
    rng = np.random.default_rng(3)
    tr = {"x": rng.normal(0, 2, n), "y": rng.normal(0, 2, n)}
    p = x >= 0.5
    g = Always(p, 0, 30)
    f = Eventually(y <= 1, 2, 40)
    phis = [
        g & g, g & Always(p, 0, 30) & f, Or((f, g, Eventually(p, 0, 5))), g | f, f & g,
        And((g, Always(y >= 0, 3, 60), p)), Not(g) & f, Implies(g, f), Until(g, f, 0, 20),
        Until(p, p, 3, 3), Until(Not(p), f, 5, 200, ), Always(Until(p, f, 1, 9), 0, 50),
        And((Always(p, 0, 4), Always(p, 0, 4))), Eventually(TrueF(), 0, 10) & g,
    ]
    for phi in phis:
        for until in ("standard", "paper"):
            ref, got = _both(phi, tr, until=until)
            assert np.array_equal(ref, got), phi


# --------------------------------------------------------------------------------------------
# Traces: layouts, dtypes, dt, names, errors


def test_layouts_dtypes_names_and_dt():
    n = 3000
    rng = np.random.default_rng(5)
    big = rng.normal(0, 2, (2 * n, 2))
    phi = Eventually(x >= 1, 2, 20) & Always(y <= 2, 0, 150)
    strided = {"x": big[::2, 0], "y": big[::2, 1]}  # not contiguous
    ref, got = _both(phi, strided)
    assert np.array_equal(ref, got)
    ints = {"x": rng.integers(-3, 4, n), "y": rng.integers(-3, 4, n)}
    ref, got = _both(phi, ints)
    assert np.array_equal(ref, got)
    arr = np.ascontiguousarray(big[:n])
    ref, got = _both(phi, arr, names=["x", "y"])
    assert np.array_equal(ref, got)
    phi_dt = Eventually(x >= 1, 0.5, 5.0) & Always(y <= 2, 0, 7.5)
    ref, got = _both(phi_dt, strided, dt=0.5)
    assert np.array_equal(ref, got)
    before = {k: v.copy() for k, v in strided.items()}
    compiled(phi, strided)
    assert all(np.array_equal(before[k], strided[k]) for k in before)  # inputs untouched


def _error(phi, tr, **kw):
    with pytest.raises(STLError) as info:
        robustness(phi, tr, **kw)
    return type(info.value), str(info.value)


@pytest.mark.parametrize("where", [0, 2, 9, 500, 2999])
@pytest.mark.parametrize("phi", [
    Always(x >= 0, 0, 10), Eventually(x >= 0, 5, 40), Eventually(x >= 0, 4000, 5000),
    Until(x >= 0, y >= 0, 10, 50), Until(y >= 0, x >= 0, 10, 50), Until(x >= 0, y >= 0, 4000, 4001),
    Always(x - y >= 0, 3, 8), Always(Call("sqrt", x) >= 0, 3, 8), Not(x >= 0) & (y >= 1),
])
@pytest.mark.parametrize("until", ["standard", "paper"])
def test_nan_in_trace_same_error(phi, where, until):
    n = 3000
    rng = np.random.default_rng(1)
    tr = {"x": rng.normal(0, 2, n), "y": rng.normal(0, 2, n)}
    tr["x"][where] = np.nan
    assert _error(phi, tr, until=until, kernel="numba") == \
        _error(phi, tr, until=until, kernel="numpy")


@pytest.mark.parametrize("phi", [
    Always(Call("sqrt", x) >= 0, 0, 10),  # sqrt of a negative sample: NaN
    Always(0.0 * x >= 0, 0, 10),  # 0 * inf
    Eventually(x - x >= 0, 0, 30),  # inf - inf
    Always(Predicate(Var("x"), ">=", Const(INF)), 0, 3),  # inf - inf at the inf sample
])
def test_nan_from_predicate_same_error(phi):
    n = 2000
    tr = {"x": np.linspace(-1, 1, n), "y": np.zeros(n)}
    tr["x"][700] = INF
    with np.errstate(invalid="ignore"):
        assert _error(phi, tr, kernel="numba") == _error(phi, tr, kernel="numpy")


def test_other_trace_errors_unchanged():
    tr = {"x": np.zeros(3000), "y": np.zeros(3000)}
    bad = dict(tr, x=np.where(np.arange(3000) == 7, np.nan, 0.0))
    cases = [
        (Always(x >= 0, 0, 0.3), tr, 0.2),  # interval not a multiple of dt
        (Always(x >= 0, 0, 0.3), bad, 0.2),  # ... and a NaN: the NaN is reported first
        (Always(signal("z") >= 0, 0, 3), tr, 1.0),  # missing signal
    ]
    for phi, trace, dt in cases:
        assert _error(phi, trace, dt=dt, kernel="numba") == \
            _error(phi, trace, dt=dt, kernel="numpy")


def test_agrees_with_rtamt_on_long_traces():
    import rtamt
    n = 3000
    rng = np.random.default_rng(11)
    tr = {"x": rng.normal(0, 2, n), "y": rng.normal(0, 2, n)}
    for key, text in (("a", "always[0:100](x >= -3)"),
                      ("b", "(eventually[40:60](x >= 1)) and (always[0:150](y <= 2))"),
                      ("d", "always[0:1000](eventually[0:50](x >= 0.5))")):
        spec = rtamt.StlDiscreteTimeSpecification()
        spec.declare_var("x", "float")
        spec.declare_var("y", "float")
        spec.spec = text
        spec.parse()
        data = {"time": list(range(n)), "x": tr["x"].tolist(), "y": tr["y"].tolist()}
        theirs = np.array([v for _, v in spec.evaluate(data)])
        assert np.array_equal(compiled(ISSUE[key], tr), theirs), key


def test_the_prefetch_hint_compiles_on_this_numba():
    # The Until's chain prefetches through an LLVM intrinsic named by hand; where it does not
    # lower, _numba_kernels drops the hint (values unchanged; the speed not measured). A failure
    # here means this numba is such a one: see _numba_kernels._prefetch_lowers.
    kernels = pytest.importorskip("stlcontrol.stl._numba_kernels")
    assert kernels._prefetch_lowers()
