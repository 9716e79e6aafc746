"""Quantitative and Boolean semantics of STL on sampled traces.

A trace is sampled at ``t_k = k * dt``, ``k = 0 .. n-1``. :func:`robustness` returns the
robustness signal ``rho(x, t_k, phi)`` of the paper's Section II-B at every sample,
:func:`satisfaction` the Boolean semantics at every sample (computed on booleans, not by
thresholding robustness: a predicate holds where ``h >= 0``, so at ``h == 0`` too), and
:func:`observable_robustness` the paper's ``rho_o`` of Section IV-B (temporal operators
dropped). :func:`smooth_min` and :func:`smooth_max` are the log-sum-exp approximations of
eq. (9), in the shifted form that cannot overflow.

Size: about 600 lines: one function per operator and per semantics (quantitative, Boolean,
observable), each next to its reference definition; the sliding-window kernels are in
:mod:`~stlcontrol.stl.sliding`.

Until
-----
Two definitions are offered, chosen by ``until=``:

``"standard"`` (the default)
    ``sup_{t' in [t+a, t+b]} min(rho2(t'), inf_{t'' in [t, t']} rho1(t''))``: ``phi1`` must
    hold from ``t`` on. This is the usual STL definition (Maler-Nickovic, Donze), the one
    rtamt and stlrom implement, and the one for which the paper's decomposition of
    ``psi1 U[a,b] psi2`` is sound only in the form ``G[0,b] psi1 & F[a,b] psi2``.
``"paper"``
    The paper's Section II-B: the ``phi1`` window starts at ``t + a``, ``inf_{t'' in [t+a,
    t']}``. Under this definition ``G[a,b] psi1 & F[a,b] psi2`` implies the Until.

Both windows are closed. rtamt's discrete-time Until differs from both in one more point:
it checks ``phi1`` on ``[t, t')`` only, not at ``t'`` itself.

End of the trace
----------------
A window that runs past the last sample is truncated to the samples that exist. A window that
lies wholly past the end is empty: ``sup`` of nothing is ``-inf`` (``F`` false), ``inf`` of
nothing is ``+inf`` (``G`` true), and an empty Until is ``-inf`` (false). So
``F[a,b] phi`` at ``t_k`` with ``k + a/dt >= n`` is ``-inf`` and ``G[a,b] phi`` there ``+inf``.

This is also what rtamt (0.4) does offline in discrete time: its interpreter pads the future
of ``always`` (and of the left side of ``until``) with ``+inf`` and that of ``eventually``
(and of the right side of ``until``) with ``-inf`` and slices the window, so windows are
truncated and empty windows give ``+-inf``. We choose truncation because

* duality is kept exactly: ``rho(~phi) = -rho(phi)`` at every sample, ``F = ~G~``, since
  ``sup`` and ``inf`` run over the same (truncated) index set and ``-(-inf) = +inf``;
* values are exact wherever the trace covers the horizon: ``rho(x, t_k, phi)`` depends only
  on samples ``k .. k + horizon/dt``, so when ``(n-1) dt >= t_k + phi.horizon`` (for ``t = 0``:
  the trace lasts at least ``phi.horizon``) the value is the one of every longer trace;
* the sign still agrees with the Boolean semantics computed with the same convention
  (``rho > 0`` implies satisfied, ``rho < 0`` violated), everywhere.

Values near the end of a too-short trace are therefore *optimistic for G and pessimistic for
F*; check ``phi.horizon`` against the trace length if that matters.

Intervals and complexity
------------------------
Interval bounds are seconds and must be whole multiples of ``dt`` (relative tolerance 1e-9);
they become sample counts ``round(a / dt)``. Every node of the formula tree is evaluated once
(a node object that occurs twice is evaluated once). ``F`` and ``G`` cost O(n) whatever the
window (:mod:`stlcontrol.stl.sliding`). Until uses, with ``U0_c`` the standard Until on
``[0, c]``:

* paper: ``U[a,b](t) = U0_{b-a}(t + a)``;
* standard: ``U[a,b](t) = min(G[0,a] rho1 (t), U0_{b-a}(t + a))``, since for ``t' >= t + a``
  ``inf_[t, t'] rho1 = min(inf_[t, t+a] rho1, inf_[t+a, t'] rho1)`` and the first term does
  not depend on ``t'`` (closed intervals; an empty Until window gives ``-inf`` either way);
* ``U0_c`` by doubling, in O(n log c): with ``V_L(s) = max_{j<L} min(rho2(s+j),
  min_{i<=j} rho1(s+i))`` and ``M_L(s) = min_{i<L} rho1(s+i)``, windows concatenate as
  ``V(s) = max(V1(s), min(M1(s), V2(s+L1)))``, ``M(s) = min(M1(s), M2(s+L1))``, where samples
  past the end contribute nothing (``V = -inf``, ``M = +inf`` there).

The Boolean semantics runs the same algorithms on boolean arrays (min = and, max = or).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from ..errors import STLError, STLTypeError, TraceError, check_time_step, whole_steps
from .ast import (
    UNTIL_SEMANTICS,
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
    check_until,
)
from .kernels import Fallback, FastEvaluator, choose
from .sliding import window_max, window_min

__all__ = [
    "UNTIL_SEMANTICS",
    "observable_robustness",
    "robustness",
    "satisfaction",
    "satisfied",
    "smooth_max",
    "smooth_min",
]


# --------------------------------------------------------------------------------------------
# Traces


def _describe(node: Formula) -> str:
    try:
        return str(node)
    except Exception:  # the printer may be unavailable; never fail while reporting an error
        return repr(node)


def _as_signals(trace, names) -> dict[str, np.ndarray]:
    """Turn ``trace`` into name -> 1-D float64 array (read-only views or fresh copies)."""
    if isinstance(trace, Mapping):
        if names is not None:
            raise TraceError("names= is only used with a 2-D array trace, not with a mapping")
        if not trace:
            raise TraceError("the trace has no signals")
        env: dict[str, np.ndarray] = {}
        for key, value in trace.items():
            if not isinstance(key, str):
                raise TraceError(f"trace signal names must be strings, got {key!r}")
            try:
                arr = np.asarray(value, dtype=np.float64)
            except (TypeError, ValueError):
                raise TraceError(
                    f"trace signal {key!r} is not numeric: {type(value).__name__}"
                ) from None
            if arr.ndim != 1:
                raise TraceError(
                    f"trace signal {key!r} must be a 1-D array, got shape {arr.shape}"
                )
            env[key] = arr
        lengths = {k: v.shape[0] for k, v in env.items()}
        if len(set(lengths.values())) > 1:
            detail = ", ".join(f"{k}: {m}" for k, m in lengths.items())
            raise TraceError(f"trace signals have different lengths ({detail})")
    else:
        try:
            arr = np.asarray(trace, dtype=np.float64)
        except (TypeError, ValueError):
            raise TraceError(
                "a trace is a mapping name -> 1-D array or a 2-D array (samples x signals),"
                f" got {type(trace).__name__}"
            ) from None
        if arr.ndim != 2:
            raise TraceError(
                f"an array trace must be 2-D (samples x signals), got shape {arr.shape}"
            )
        if names is None:
            raise TraceError(
                f"a 2-D array trace needs names= giving its {arr.shape[1]} column name(s)"
            )
        if isinstance(names, str) or not isinstance(names, Sequence):
            raise TraceError(f"names= must be a sequence of strings, got {names!r}")
        names = list(names)
        if len(names) != arr.shape[1]:
            raise TraceError(
                f"names= has {len(names)} name(s) but the trace has {arr.shape[1]} column(s)"
            )
        if not all(isinstance(s, str) for s in names):
            raise TraceError(f"names= must be strings, got {names!r}")
        if len(set(names)) != len(names):
            raise TraceError(f"names= has duplicates: {names!r}")
        if not names:
            raise TraceError("the trace has no signals")
        env = {s: np.ascontiguousarray(arr[:, j]) for j, s in enumerate(names)}
    n = next(iter(env.values())).shape[0]
    if n == 0:
        raise TraceError(f"the trace is empty (0 samples; signals: {', '.join(env)})")
    out = {}
    for key, arr in env.items():
        view = arr.view()
        view.flags.writeable = False  # predicates must never write into the caller's data
        out[key] = view
    return out


def _samples(value: float, dt: float, node: Eventually | Always | Until, a: float,
             b: float) -> int:
    return whole_steps(value, dt, lambda: f"interval {node.OP}[{a:g}, {b:g}]", TraceError,
                       context=lambda: f" in {_describe(node)}")


def _check_nan(phi: Formula, env: dict[str, np.ndarray]) -> None:
    for name in phi.signals():
        bad = np.flatnonzero(np.isnan(env[name]))
        if bad.size:
            raise TraceError(f"trace signal {name!r} is NaN at sample {bad[0]}")


def _prepare(phi, trace, dt, names, *, intervals: bool, compiled: bool = False,
             kernel: str | None = None):
    """``(env, n, dt, steps, fast)``. ``compiled``: the caller can use the compiled kernels
    (robustness), ``kernel`` its choice; ``fast``: they are used (and check for NaN)."""
    if not isinstance(phi, Formula):
        raise STLError(f"expected a formula, got {type(phi).__name__}: {phi!r}")
    dt = check_time_step(dt, "dt", TraceError)
    env = _as_signals(trace, names)
    missing = sorted(phi.signals() - env.keys())
    if missing:
        raise TraceError(
            f"the formula reads signal(s) {', '.join(map(repr, missing))} not in the trace;"
            f" trace signals: {', '.join(env)}"
        )
    n = next(iter(env.values())).shape[0]
    # The compiled kernels count NaN values where they read them (stl/kernels.py).
    fast = compiled and choose(kernel, n) == "numba"
    if not fast:
        _check_nan(phi, env)
    steps: dict[int, tuple[int, int]] = {}
    if intervals:
        try:
            for node in phi.walk():
                if isinstance(node, Eventually | Always | Until):
                    steps[id(node)] = (
                        _samples(node.a, dt, node, node.a, node.b),
                        _samples(node.b, dt, node, node.a, node.b),
                    )
        except TraceError:
            if fast:  # a NaN is reported first, as on the numpy path
                _check_nan(phi, env)
            raise
    return env, n, dt, steps, fast


# --------------------------------------------------------------------------------------------
# Evaluation


class _Real:
    """Robustness values: float64, min/max, negation."""

    dtype = np.float64
    top = np.inf
    bottom = -np.inf
    one = 1.0

    @staticmethod
    def neg(v):
        return np.negative(v)

    @staticmethod
    def predicate(h):
        return h


class _Bool:
    """Truth values: bool, and (= min), or (= max), not."""

    dtype = np.bool_
    top = True
    bottom = False
    one = True

    @staticmethod
    def neg(v):
        return np.logical_not(v)

    @staticmethod
    def predicate(h):
        return h >= 0


def _shift(v: np.ndarray, k: int, fill) -> np.ndarray:
    """``out[t] = v[t + k]``, and ``fill`` past the end."""
    n = v.shape[0]
    if k == 0:
        return v
    out = np.empty_like(v)
    if k < n:
        out[: n - k] = v[k:]
        out[n - k :] = fill
    else:
        out.fill(fill)
    return out


def _until0(r1: np.ndarray, r2: np.ndarray, c: int) -> np.ndarray:
    """Standard Until on ``[0, c]`` samples: ``max_{j<=c} min(r2[s+j], min_{i<=j} r1[s+i])``.

    Doubling over the bits of the window length: ``(pv, pm)`` is the power-of-two block
    (Until value, left-side minimum), ``(rv, rm)`` the result so far; a block is appended
    with ``V = max(V1, min(M1, V2 shifted))``, ``M = min(M1, M2 shifted)``. Every update is
    in place in arrays this function owns (the inputs are never written), through one
    scratch buffer: three passes per doubling.
    """
    n = r1.shape[0]
    length = min(c, n - 1) + 1  # window offsets past n - 1 never exist
    pv = np.minimum(r1, r2)  # the block's Until values (owned)
    pm: np.ndarray | None = None  # its left-side minima, owned once the block is doubled
    plen = 1
    rv: np.ndarray | None = None
    rm: np.ndarray | None = None
    rlen = 0
    tmp = np.empty(n, dtype=pv.dtype)
    while True:
        bm = r1 if pm is None else pm
        if length & 1:
            if rv is None:
                rv = pv.copy()
                rm = bm.copy() if length > 1 else None
            elif rlen < n:  # past the end the block contributes nothing
                assert rm is not None
                k = n - rlen
                t = np.minimum(rm[:k], pv[rlen:], out=tmp[:k])
                np.maximum(rv[:k], t, out=rv[:k])
                if length > 1:
                    np.minimum(rm[:k], bm[rlen:], out=rm[:k])
            rlen += plen
        length >>= 1
        if not length:
            assert rv is not None  # length >= 1, so the loop took at least one block
            return rv
        if plen < n:
            k = n - plen
            t = np.minimum(bm[:k], pv[plen:], out=tmp[:k])
            np.maximum(pv[:k], t, out=pv[:k])
            if pm is None:
                pm = r1.copy()
            np.minimum(pm[:k], pm[plen:], out=pm[:k])
        plen *= 2


def _nary(node: And | Or, vals: list[np.ndarray]) -> np.ndarray:
    """min (And) or max (Or) of the operands' values, into one fresh array."""
    op = np.minimum if isinstance(node, And) else np.maximum
    out = op(vals[0], vals[1])
    for v in vals[2:]:
        op(out, v, out=out)
    return out


class _Evaluator:
    def __init__(self, env, n, steps, until, dom):
        self.env = env
        self.n = n
        self.steps = steps
        self.until = until
        self.dom = dom
        self.memo: dict[int, np.ndarray] = {}

    def __call__(self, node: Formula) -> np.ndarray:
        key = id(node)
        out = self.memo.get(key)
        if out is None:
            out = self._eval(node)
            self.memo[key] = out
        return out

    def _eval(self, node: Formula) -> np.ndarray:
        dom, n = self.dom, self.n
        if isinstance(node, Predicate):
            h = node.h.evaluate(self.env)
            h = np.asarray(h, dtype=np.float64)
            if h.ndim == 0:
                h = np.full(n, float(h))
            elif h.shape != (n,):
                raise TraceError(
                    f"predicate {_describe(node)} evaluates to shape {h.shape}, expected ({n},)"
                )
            bad = np.flatnonzero(np.isnan(h))
            if bad.size:
                raise TraceError(
                    f"predicate {_describe(node)} evaluates to NaN at sample {bad[0]}"
                )
            out = dom.predicate(h)
            if any(np.may_share_memory(out, a) for a in self.env.values()):
                out = out.copy()
            return out
        if isinstance(node, TrueF):
            return np.full(n, dom.one, dtype=dom.dtype)
        if isinstance(node, Not):
            return dom.neg(self(node.operand))
        if isinstance(node, And | Or):
            return _nary(node, [self(c) for c in node.operands])
        if isinstance(node, Implies):
            return np.maximum(dom.neg(self(node.left)), self(node.right))
        if isinstance(node, Eventually):
            a, b = self.steps[id(node)]
            return window_max(self(node.operand), a, b)
        if isinstance(node, Always):
            a, b = self.steps[id(node)]
            return window_min(self(node.operand), a, b)
        if isinstance(node, Until):
            a, b = self.steps[id(node)]
            r1, r2 = self(node.left), self(node.right)
            if a >= n:
                return np.full(n, dom.bottom, dtype=dom.dtype)
            u = _shift(_until0(r1, r2, b - a), a, dom.bottom)
            if self.until == "standard" and a > 0:
                # The left side must also hold on [t, t+a].
                u = np.minimum(window_min(r1, 0, a), u)
            return u
        raise STLError(f"unsupported formula node {type(node).__name__}")


def _check_until(until: str) -> str:
    return check_until(until, "until=")


def _run(phi, trace, dt, until, names, dom, kernel: str | None = None) -> np.ndarray:
    """The semantics ``dom`` at every sample; robustness (``_Real``) may be compiled."""
    until = _check_until(until)
    env, n, dt, steps, fast = _prepare(phi, trace, dt, names, intervals=True,
                                       compiled=dom is _Real, kernel=kernel)
    if fast:
        try:
            return FastEvaluator(env, n, steps, until, phi)(phi)
        except Fallback:  # a NaN or a bad predicate: the numpy path raises the error
            env, n, dt, steps, _ = _prepare(phi, trace, dt, names, intervals=True)
    out = _Evaluator(env, n, steps, until, dom)(phi)
    return np.asarray(out, dtype=dom.dtype)


def robustness(phi: Formula, trace, dt: float = 1.0, *, until: str = "standard",
               names: Sequence[str] | None = None, kernel: str | None = None) -> np.ndarray:
    """Robustness signal ``rho(x, t_k, phi)`` at every sample ``t_k = k dt``.

    Parameters
    ----------
    phi : Formula
        The formula. Interval bounds (seconds) must be whole multiples of ``dt``.
    trace : Mapping[str, array_like] or array_like
        Signal name -> 1-D array (all the same length), or a 2-D array of shape
        ``(n_samples, n_signals)`` whose columns ``names`` names.
    dt : float
        Sampling period in seconds, > 0.
    until : {"standard", "paper"}
        Which Until: ``phi1`` must hold on ``[t, t']`` (standard STL, the default) or on
        ``[t+a, t']`` (the paper's Section II-B). See the module docstring.
    names : sequence of str, optional
        Column names of a 2-D array trace (required then, not allowed with a mapping).
    kernel : {"auto", "numba", "numpy"}, optional
        Which implementation computes the values (the same values either way):
        :mod:`stlcontrol.stl.kernels`. Default: the environment variable
        ``STLCONTROL_KERNEL``, else ``"auto"`` (numba's compiled kernels when numba is
        installed and the trace has at least 20000 samples, numpy otherwise).

    Returns
    -------
    numpy.ndarray
        float64 array, one value per sample. Windows are truncated at the end of the trace and
        empty windows give ``-inf`` (F, U) or ``+inf`` (G); see the module docstring.

    Raises
    ------
    TraceError
        Malformed trace (ragged, empty, missing signal, NaN), a ``dt`` that is not a real
        number > 0 (``True`` and ``"0.1"`` are refused), or an interval that is not a whole
        multiple of ``dt``.
    STLError
        ``phi`` is not a formula, ``until`` is not one of ``UNTIL_SEMANTICS``, or
        ``kernel`` is not one of ``"auto"``, ``"numba"``, ``"numpy"`` (or is ``"numba"``
        without numba).

    Examples
    --------
    >>> from stlcontrol.stl.ast import Eventually
    >>> from stlcontrol.stl.expr import signal
    >>> robustness(Eventually(signal("x") >= 1, 0, 1), {"x": [0.0, 2.0, 0.5]})
    array([ 1. ,  1. , -0.5])
    """
    return _run(phi, trace, dt, until, names, _Real, kernel)


def satisfaction(phi: Formula, trace, dt: float = 1.0, *, until: str = "standard",
                 names: Sequence[str] | None = None) -> np.ndarray:
    """Boolean semantics ``(x, t_k) |= phi`` at every sample.

    Computed on booleans (a predicate holds where ``h >= 0``), not by thresholding
    robustness, with the same end-of-trace convention as :func:`robustness` (empty ``F`` and
    ``U`` windows are false, empty ``G`` windows true). Parameters as for :func:`robustness`.

    Returns
    -------
    numpy.ndarray
        bool array, one value per sample.
    """
    return _run(phi, trace, dt, until, names, _Bool)


def satisfied(phi: Formula, trace, dt: float = 1.0, **kw) -> bool:
    """Whether the trace satisfies ``phi`` at ``t = 0``.

    Only the samples up to ``phi.horizon`` are evaluated. Keywords (``until``, ``names``) as
    for :func:`satisfaction`.
    """
    names = kw.pop("names", None)
    until = kw.pop("until", "standard")
    if kw:
        raise STLTypeError(f"satisfied() got unexpected keyword(s): {', '.join(kw)}")
    until = _check_until(until)
    env, n, dt, steps, _ = _prepare(phi, trace, dt, names, intervals=True)
    # The value at t = 0 depends only on samples 0 .. horizon/dt (also with truncation).
    need = int(round(phi.horizon / dt)) + 1
    if need < n:
        env = {k: v[:need] for k, v in env.items()}
        n = need
    return bool(_Evaluator(env, n, steps, until, _Bool)(phi)[0])


# --------------------------------------------------------------------------------------------
# Observable robustness (Section IV-B)


def observable_robustness(phi: Formula, trace, dt: float = 1.0,
                          names: Sequence[str] | None = None) -> np.ndarray:
    """The paper's observable robustness ``rho_o(x, t_k, phi)`` at every sample.

    Temporal operators are dropped: ``rho_o(F[a,b] phi) = rho_o(G[a,b] phi) = rho_o(phi)`` at
    the same ``t``, and ``rho_o(phi1 U[a,b] phi2) = min(rho_o(phi2), rho_o(phi1))``. True is 1,
    predicates are ``h``, ``~`` negates, ``&`` is min; ``|`` is max and ``phi1 -> phi2`` is
    ``max(-rho_o(phi1), rho_o(phi2))``, by the same rules as :func:`robustness`.

    Parameters
    ----------
    phi : Formula
    trace : Mapping[str, array_like] or array_like
        As for :func:`robustness`.
    dt : float
        Sampling period, > 0 (the intervals are not used, so they need not be multiples).
    names : sequence of str, optional
        Column names of a 2-D array trace.

    Returns
    -------
    numpy.ndarray
        float64 array, one value per sample.
    """
    env, n, dt, _, _ = _prepare(phi, trace, dt, names, intervals=False)
    ev = _Evaluator(env, n, {}, "standard", _Real)
    memo: dict[int, np.ndarray] = {}

    def rec(node: Formula) -> np.ndarray:
        key = id(node)
        if key in memo:
            return memo[key]
        if isinstance(node, Predicate | TrueF):
            out = ev(node)
        elif isinstance(node, Not):
            out = -rec(node.operand)
        elif isinstance(node, And | Or):
            out = _nary(node, [rec(c) for c in node.operands])
        elif isinstance(node, Implies):
            out = np.maximum(-rec(node.left), rec(node.right))
        elif isinstance(node, Eventually | Always):
            out = rec(node.operand)
        elif isinstance(node, Until):
            out = np.minimum(rec(node.right), rec(node.left))
        else:
            raise STLError(f"unsupported formula node {type(node).__name__}")
        memo[key] = out
        return out

    return rec(phi)


# --------------------------------------------------------------------------------------------
# Smooth min / max, eq. (9)


def _check_eta(eta) -> float:
    try:
        eta = float(eta)
    except (TypeError, ValueError):
        raise STLError(f"eta must be a number, got {eta!r}") from None
    if not (math.isfinite(eta) and eta > 0):
        raise STLError(f"eta must be a finite number > 0, got {eta}")
    return eta


def _as_values(values) -> np.ndarray:
    try:
        return np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise STLError(f"smooth_min/smooth_max need numbers, got {values!r}") from None


def smooth_min(values, eta: float, axis: int | None = 0) -> np.ndarray | float:
    """Log-sum-exp under-approximation of the minimum, eq. (9).

    ``-(1/eta) ln sum_i exp(-eta v_i)``, computed as ``m - (1/eta) ln sum_i exp(-eta (v_i -
    m))`` with ``m = min_i v_i``, which never overflows. It satisfies
    ``min - ln(k)/eta <= smooth_min <= min`` for ``k`` values.

    Parameters
    ----------
    values : array_like
        The values; reduced along ``axis``.
    eta : float
        Sharpness, > 0; larger is closer to the minimum.
    axis : int or None
        Axis to reduce (``None``: all values).

    Returns
    -------
    numpy.ndarray or float
        The reduced values. ``+inf`` entries drop out (they add ``exp(-inf) = 0``); all
        ``+inf`` gives ``+inf``; any ``-inf`` gives ``-inf``.
    """
    eta = _check_eta(eta)
    v = _as_values(values)
    if v.ndim == 0:
        return float(v)
    if axis is None:
        v = v.reshape(-1)
        axis = 0
    if v.shape[axis] == 0:
        raise STLError("smooth_min of an empty set of values")
    m = np.min(v, axis=axis, keepdims=True)
    finite = np.isfinite(m)
    m_safe = np.where(finite, m, 0.0)
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        s = np.sum(np.exp(-eta * (v - m_safe)), axis=axis, keepdims=True)
        out = m_safe - np.log(s) / eta
    out = np.where(finite, out, m)
    out = np.squeeze(out, axis=axis)
    return float(out) if out.ndim == 0 else out


def smooth_max(values, eta: float, axis: int | None = 0) -> np.ndarray | float:
    """Log-sum-exp over-approximation of the maximum: ``-smooth_min(-values)``.

    ``max <= smooth_max <= max + ln(k)/eta``; ``-inf`` entries drop out. Parameters as for
    :func:`smooth_min`.
    """
    out = smooth_min(np.negative(_as_values(values)), eta, axis)
    return -out
