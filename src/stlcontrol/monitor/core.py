"""The :class:`Monitor` and its verdicts (see :mod:`stlcontrol.monitor`)."""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterator, Mapping
from dataclasses import dataclass

import numpy as np

from ..errors import MonitorError, STLTypeError, check_time_step, whole_steps
from ..stl.ast import (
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
from .interval import build_path
from .predicates import expr_range, scalar_function
from .stream import ImpliesN, NAryN, Node, NotN, Pred, TrueN, UntilN, WindowN

__all__ = ["OPEN", "SATISFIED", "VERDICTS", "VIOLATED", "Monitor", "Verdict", "Verdicts"]

SATISFIED, VIOLATED, OPEN = "satisfied", "violated", "open"
#: The values of :attr:`Verdict.verdict`.
VERDICTS = (SATISFIED, VIOLATED, OPEN)
INF = math.inf
_EMPTY = np.empty(0)
_ARRAYS = (np.ndarray, list, tuple)


@dataclass(frozen=True, slots=True)
class Verdict:
    """What the monitor knows after one sample.

    Attributes
    ----------
    time : float
        Time of the sample just read, ``n * dt`` for the n-th sample (from 0).
    lower, upper : float
        Interval of the robustness of the formula at time 0 over every continuation of the
        samples seen within the declared bounds (equal once ``time >= horizon``).
    delayed : float
        The exact robustness at ``time - horizon`` (nan while ``time < horizon``).
    verdict : str
        ``"satisfied"`` (``lower > 0``), ``"violated"`` (``upper < 0``) or ``"open"``; once
        ``time >= horizon`` it is the Boolean semantics of the prefix (as
        :func:`~stlcontrol.stl.semantics.satisfied`), which decides ``rho == 0`` too.
    """

    time: float
    lower: float
    upper: float
    delayed: float
    verdict: str

    @property
    def decided(self) -> bool:
        """Whether the verdict is final (not ``"open"``)."""
        return self.verdict != OPEN


@dataclass(frozen=True)
class Verdicts:
    """The verdicts of a chunk: one entry per sample, as arrays (iterable as :class:`Verdict`).

    Attributes
    ----------
    time, lower, upper, delayed : numpy.ndarray
        float64 arrays (see :class:`Verdict`).
    verdict : numpy.ndarray
        str array of ``"satisfied"``, ``"violated"``, ``"open"``.
    """

    time: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    delayed: np.ndarray
    verdict: np.ndarray

    def __len__(self) -> int:
        return int(self.time.shape[0])

    def __getitem__(self, i: int) -> Verdict:
        return Verdict(float(self.time[i]), float(self.lower[i]), float(self.upper[i]),
                       float(self.delayed[i]), str(self.verdict[i]))

    def __iter__(self) -> Iterator[Verdict]:
        for i in range(len(self)):
            yield self[i]


def _check_bounds(bounds, names: frozenset[str]) -> dict[str, tuple[float, float]]:
    if bounds is None:
        return {}
    if not isinstance(bounds, Mapping):
        raise MonitorError(f"bounds must be a mapping signal -> (lo, hi), got {bounds!r}")
    out = {}
    for key, pair in bounds.items():
        if key not in names:
            raise MonitorError(
                f"bounds name signal {key!r}, which the formula does not read; it reads:"
                f" {', '.join(sorted(names)) or '(none)'}")
        try:
            lo, hi = pair
            lo, hi = float(lo), float(hi)
        except (TypeError, ValueError):
            raise MonitorError(
                f"bounds of {key!r} must be a pair (lo, hi) of numbers, got {pair!r}") from None
        if isinstance(pair, str) or lo != lo or hi != hi or lo > hi or lo == INF or hi == -INF:
            raise MonitorError(
                f"bounds of {key!r} must be (lo, hi) with lo <= hi, lo < inf, hi > -inf and no"
                f" nan, got {pair!r}")
        out[key] = (lo, hi)
    return out


class _Builder:
    def __init__(self, dt: float, box, standard: bool):
        self.dt, self.box, self.standard = dt, box, standard

    def steps(self, node) -> tuple[int, int]:
        return tuple(  # type: ignore[return-value]
            whole_steps(v, self.dt, lambda: f"interval {node.OP}[{node.a:g}, {node.b:g}]",
                        MonitorError, context=lambda: f" in {node}")
            for v in (node.a, node.b))

    def __call__(self, f: Formula) -> Node:
        if isinstance(f, Predicate):
            lo, hi = expr_range(f.h, self.box)
            return Pred(f, scalar_function(f.h), lo, hi)
        if isinstance(f, TrueF):
            return TrueN(f)
        if isinstance(f, Not):
            return NotN(f, self(f.operand))
        if isinstance(f, And | Or):
            return NAryN(f, tuple(self(c) for c in f.operands), isinstance(f, And))
        if isinstance(f, Implies):
            return ImpliesN(f, self(f.left), self(f.right))
        if isinstance(f, Eventually | Always):
            a, b = self.steps(f)
            return WindowN(f, self(f.operand), a, b, isinstance(f, Always))
        if isinstance(f, Until):
            a, b = self.steps(f)
            return UntilN(f, self(f.left), self(f.right), a, b, self.standard)
        raise MonitorError(f"cannot monitor {type(f).__name__} node {f!r}")


class Monitor:
    """Online monitor of an STL formula: one sample (or a chunk of samples) at a time.

    Parameters
    ----------
    phi : Formula or str
        The formula (text is parsed with :func:`stlcontrol.parse`). Every formula of the
        language is bounded (intervals are finite), so every formula can be monitored.
    dt : float
        Sampling period in seconds, > 0; interval bounds must be whole multiples of it.
    bounds : mapping, optional
        Signal -> ``(lo, hi)``, the declared range of the signal's future samples (default
        ``(-inf, inf)``). A sample outside its range is refused.
    until : {"standard", "paper"}
        The Until semantics, as for :func:`~stlcontrol.stl.semantics.robustness`.

    Raises
    ------
    MonitorError
        Bad ``dt``, bounds, or an interval that is not a multiple of ``dt``.
    ParseError
        ``phi`` is text that does not parse.

    Examples
    --------
    >>> m = Monitor("G[0, 2] (x >= 0)", dt=1.0, bounds={"x": (-1, 1)})
    >>> m.update({"x": 0.5})
    Verdict(time=0.0, lower=-1.0, upper=0.5, delayed=nan, verdict='open')
    >>> m.update({"x": -0.25}).verdict
    'violated'
    """

    def __init__(self, phi: Formula | str, dt: float, bounds=None, *,
                 until: str = "standard"):
        if isinstance(phi, str):
            from ..stl.parser import parse

            phi = parse(phi)
        if not isinstance(phi, Formula):
            raise STLTypeError(f"phi must be a formula or its text, got {type(phi).__name__}:"
                               f" {phi!r}")
        self.formula = phi
        self.dt = check_time_step(dt, "dt", MonitorError, "Monitor()")
        self.until = check_until(until, "until=")
        self.signals = frozenset(phi.signals())
        self.bounds = _check_bounds(bounds, self.signals)
        self._checks = [(k, *self.bounds.get(k, (-INF, INF))) for k in sorted(self.signals)]
        self.reset()

    # ------------------------------------------------------------------ state

    def reset(self) -> None:
        """Forget every sample (start a new trace)."""
        root = _Builder(self.dt, self.bounds, self.until == "standard")(self.formula)
        self._root = root
        self._preds = [p for p in root.walk() if isinstance(p, Pred)]
        for p in self._preds:
            p.prefix = np.empty(root.H + 1)
        self._path = build_path(root)
        #: Horizon in samples.
        self.horizon_steps = root.H
        self._n = 0
        self._raw: dict[str, list[float]] = {k: [] for k in self.signals}
        self._final: tuple[float, str] | None = None

    @property
    def horizon(self) -> float:
        """Seconds of signal the value at time 0 depends on (``delayed`` lags by this)."""
        return self.horizon_steps * self.dt

    @property
    def samples(self) -> int:
        """Number of samples read since the start (or the last :meth:`reset`)."""
        return self._n

    # ------------------------------------------------------------------ input checks

    def _key_error(self, keys) -> MonitorError:
        keys = set(keys)
        unknown = sorted(keys - self.signals)
        missing = sorted(self.signals - keys)
        parts = []
        if unknown:
            parts.append(f"unknown signal(s) {', '.join(map(repr, unknown))}")
        if missing:
            parts.append(f"missing signal(s) {', '.join(map(repr, missing))}")
        return MonitorError(f"sample {self._n}: {' and '.join(parts)}; the formula reads"
                            f" {', '.join(sorted(self.signals)) or 'no signal'}")

    def _value_error(self, name: str, value, lo: float, hi: float, where: str) -> MonitorError:
        if value != value:
            return MonitorError(f"{where}: signal {name!r} is NaN")
        return MonitorError(f"{where}: signal {name!r} = {value!r} is outside its declared"
                            f" bounds [{lo:g}, {hi:g}]")

    def _sample(self, sample: Mapping) -> dict[str, float]:
        env = {}
        for name, lo, hi in self._checks:
            v = sample[name]
            if type(v) is not float:
                if isinstance(v, bool) or not isinstance(v, numbers.Real):
                    raise MonitorError(f"sample {self._n}: signal {name!r} must be a real"
                                       f" number, got {v!r} ({type(v).__name__})")
                v = float(v)
            if not lo <= v <= hi:
                raise self._value_error(name, v, lo, hi, f"sample {self._n}")
            env[name] = v
        return env

    # ------------------------------------------------------------------ updates

    def update(self, sample: Mapping) -> Verdict | Verdicts:
        """Read one sample, or a chunk of samples.

        Parameters
        ----------
        sample : mapping
            Signal name -> number (one sample) or -> 1-D array (a chunk; all the same
            length). It must hold exactly the signals the formula reads.

        Returns
        -------
        Verdict or Verdicts
            One :class:`Verdict` for a sample; a :class:`Verdicts` (one per sample) for a
            chunk.

        Raises
        ------
        MonitorError
            Unknown or missing signal, a value that is not a number, NaN, or outside its
            declared bounds, ragged chunks. The monitor's state is unchanged then (a chunk
            is checked whole before any of it is read).
        """
        if not isinstance(sample, Mapping):
            raise MonitorError(f"update() needs a mapping signal -> value, got"
                               f" {type(sample).__name__}: {sample!r}")
        if sample.keys() != self.signals:
            raise self._key_error(sample.keys())
        for v in sample.values():
            if type(v) is not float and isinstance(v, _ARRAYS):
                return self._update_chunk(sample)
            break
        env = self._sample(sample)
        for p in self._preds:
            v = p.fn(env)
            if v != v:
                raise MonitorError(f"sample {self._n}: predicate {p.formula} evaluates to NaN")
            p.cur = v
        return self._step(env)

    def _step(self, env: dict[str, float]) -> Verdict:
        """Advance by one sample whose predicates' values are set (``Pred.cur``)."""
        n = self._n
        d = self._root.push(env)
        self._n = n + 1
        final = self._final
        if final is None:
            if n >= self.horizon_steps:
                final = self._finish(env, d)
            else:
                for k, v in env.items():
                    self._raw[k].append(v)
                lo, hi = self._path.interval(n)
                verdict = SATISFIED if lo > 0 else VIOLATED if hi < 0 else OPEN
                return Verdict(n * self.dt, lo, hi, math.nan if d is None else d, verdict)
        rho, verdict = final
        return Verdict(n * self.dt, rho, rho, math.nan if d is None else d, verdict)

    def _finish(self, env: dict[str, float], rho: float | None) -> tuple[float, str]:
        """At the horizon: the exact value, and the Boolean verdict of the prefix."""
        from ..stl.semantics import satisfied

        assert rho is not None
        for k, v in env.items():
            self._raw[k].append(v)
        # A formula that reads no signal still has n samples (its windows must not be empty).
        trace = {k: np.asarray(v) for k, v in self._raw.items()} or {"_": np.zeros(self._n)}
        ok = satisfied(self.formula, trace, self.dt, until=self.until)
        self._final = (rho, SATISFIED if ok else VIOLATED)
        self._path.detach()
        for p in self._preds:
            p.record = False
            p.prefix = _EMPTY
        self._raw = {}
        return self._final

    def _update_chunk(self, sample: Mapping) -> Verdicts:
        arrays = {}
        m = None
        for name, lo, hi in self._checks:
            try:
                arr = np.asarray(sample[name], dtype=np.float64)
            except (TypeError, ValueError):
                raise MonitorError(f"chunk at sample {self._n}: signal {name!r} is not"
                                   " numeric") from None
            if arr.ndim != 1:
                raise MonitorError(f"chunk at sample {self._n}: signal {name!r} must be a"
                                   f" number or a 1-D array, got shape {arr.shape}")
            if m is None:
                m = arr.shape[0]
            elif arr.shape[0] != m:
                sizes = ", ".join(f"{k}: {np.shape(sample[k])[0]}" for k, *_ in self._checks)
                raise MonitorError(f"chunk at sample {self._n}: signals have different"
                                   f" lengths ({sizes})")
            ok = (arr >= lo) & (arr <= hi)
            if not ok.all():
                i = int(np.flatnonzero(~ok)[0])
                raise self._value_error(name, float(arr[i]), lo, hi, f"sample {self._n + i}")
            arrays[name] = arr
        if m is None:  # a formula without signals: a chunk of no length is not possible
            raise MonitorError("a formula that reads no signal takes one sample at a time")
        blocks = [p.evaluate_chunk(arrays, m, self._n) for p in self._preds]
        time = (self._n + np.arange(m)) * self.dt
        lower, upper, delayed = np.empty(m), np.empty(m), np.empty(m)
        verdict = np.empty(m, dtype="<U9")
        i = 0
        while i < m and self._final is None:  # the first horizon: one sample at a time
            for p, h in zip(self._preds, blocks, strict=True):
                p.cur = float(h[i])
            v = self._step({k: float(a[i]) for k, a in arrays.items()})
            lower[i], upper[i], delayed[i], verdict[i] = v.lower, v.upper, v.delayed, v.verdict
            i += 1
        if i < m:
            assert self._final is not None
            for p, h in zip(self._preds, blocks, strict=True):
                p.block = h[i:]
            d = self._root.push_chunk({}, m - i)
            for p in self._preds:
                p.block = _EMPTY
            self._n += m - i
            rho, final = self._final
            lower[i:] = upper[i:] = rho
            delayed[i:] = d
            verdict[i:] = final
        return Verdicts(time, lower, upper, delayed, verdict)
