"""Streaming robustness: one node per position of the formula tree, exact values one
horizon late.

At step ``n`` (the sample ``n`` has just arrived) a node of horizon ``H`` (in samples) emits
its exact robustness at time ``n - H``, or ``None`` while ``n < H``; that value depends on
samples ``n - H .. n`` only, so it is final. A parent of horizon ``H`` reads a child of
horizon ``H_c < H`` through a delay line of ``H - H_c`` values.

* ``F[a,b]`` / ``G[a,b]``: the child's stream of time ``j`` gives the window
  ``[j - (b - a), j]`` of time ``j - b``; its max / min is kept by Lemire's monotone wedge
  (a deque of indices with monotone values: each value is pushed and popped at most once,
  so O(1) amortised per sample, whatever the window length).
* ``U[a,b]``: the windows of an Until compose by the associative (not commutative) operation
  ``(V1, M1) . (V2, M2) = (max(V1, min(M1, V2)), min(M1, M2))`` on pairs ``(V, M)`` =
  (Until value, min of the left side) with the element ``(min(r1, r2), r1)`` per sample;
  a sliding window over it is a two-stack queue (every element is moved from the back stack
  to the front stack once: O(1) amortised). The standard semantics also takes the min of the
  left side on ``[k, k + a]``: a wedge over the left side delayed by ``b - a``.

Chunks (:meth:`push_chunk`) are evaluated with the offline numpy kernels
(:mod:`stlcontrol.stl.sliding`) over the node's retained tail concatenated with the chunk:
O(chunk + window) vectorised work per node. Each node keeps its tail (the last child values
its windows and delay lines need) as a deque in both modes; after a chunk the per-sample
structures (wedges, two-stack queue) are stale and are rebuilt from the tail, by replaying
it, on the next one-sample push.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Mapping

import numpy as np

from ..errors import MonitorError
from ..stl.semantics import _shift, _until0
from ..stl.sliding import window_max, window_min

__all__ = ["Node", "vector_until"]

INF = math.inf
_EMPTY = np.empty(0)


def vector_until(r1: np.ndarray, r2: np.ndarray, a: int, b: int, standard: bool) -> np.ndarray:
    """Offline ``r1 U[a,b] r2`` on arrays (windows truncated at the end), as the semantics."""
    n = r1.shape[0]
    if a >= n:
        return np.full(n, -INF)
    u = _shift(_until0(r1, r2, b - a), a, -INF)
    if standard and a > 0:
        u = np.minimum(window_min(r1, 0, a), u)
    return u


def _delay_chunk(q: deque, d: int, c: np.ndarray) -> np.ndarray:
    """The chunk ``c`` through a delay line of ``d`` values held in ``q`` (updated)."""
    if d == 0:
        return c
    z = np.concatenate((np.fromiter(q, np.float64, len(q)), c)) if q else c
    q.clear()
    q.extend(z[-d:].tolist())
    return z[: max(0, z.shape[0] - d)]


class Node:
    """A streaming node: :meth:`push` one sample, :meth:`push_chunk` many.

    Attributes
    ----------
    formula : Formula
        The sub-formula at this position.
    H : int
        Horizon in samples.
    children : tuple of Node
    lo, hi : float
        Range of the node's robustness when none of its samples has been seen (the declared
        signal bounds propagated by interval semantics).
    """

    H: int = 0
    children: tuple[Node, ...] = ()
    lo: float = -INF
    hi: float = INF

    def __init__(self, formula):
        self.formula = formula

    def push(self, s: Mapping[str, float]) -> float | None:  # pragma: no cover - abstract
        raise NotImplementedError

    def push_chunk(self, s: Mapping[str, np.ndarray], m: int) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def walk(self):
        yield self
        for c in self.children:
            yield from c.walk()


class Pred(Node):
    """A predicate: ``h`` of the current sample (horizon 0).

    The monitor evaluates every predicate of a sample (:meth:`evaluate`) before any node is
    pushed, so that a sample whose predicate is NaN changes nothing; :meth:`push` then
    returns the value. The first values (the prefix the time-0 interval needs) are kept
    while ``record`` is set."""

    def __init__(self, formula, fn: Callable, lo: float, hi: float):
        super().__init__(formula)
        self.fn = fn
        self.lo, self.hi = lo, hi
        self.record = True
        #: The first values (``k`` of them), preallocated by the monitor to its horizon + 1.
        self.prefix = np.empty(0)
        self.k = 0
        self.cur = math.nan
        self.block = _EMPTY

    def evaluate_chunk(self, s: Mapping[str, np.ndarray], m: int, first: int) -> np.ndarray:
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):  # as one sample
            h = np.asarray(self.formula.h.evaluate(dict(s)), dtype=np.float64)
        if h.ndim == 0:
            h = np.full(m, float(h))
        bad = np.flatnonzero(np.isnan(h))
        if bad.size:
            raise MonitorError(f"sample {first + int(bad[0])}: predicate {self.formula}"
                               " evaluates to NaN")
        return h

    def push(self, s):
        v = self.cur
        if self.record:
            self.prefix[self.k] = v
            self.k += 1
        return v

    def push_chunk(self, s, m):
        return self.block


class TrueN(Node):
    lo = hi = 1.0

    def push(self, s):
        return 1.0

    def push_chunk(self, s, m):
        return np.ones(m)


class NotN(Node):
    def __init__(self, formula, child: Node):
        super().__init__(formula)
        self.children = (child,)
        self.child = child
        self.H = child.H
        self.lo, self.hi = -child.hi, -child.lo

    def push(self, s):
        v = self.child.push(s)
        return None if v is None else -v

    def push_chunk(self, s, m):
        return -self.child.push_chunk(s, m)


class _Aligned(Node):
    """A node reading several children at one time: each through a delay line."""

    def __init__(self, formula, children: tuple[Node, ...]):
        super().__init__(formula)
        self.children = children
        self.H = max(c.H for c in children)
        self.delays = [self.H - c.H for c in children]
        self.queues: list[deque[float]] = [deque(maxlen=d) for d in self.delays]

    def aligned(self, s) -> list[float] | None:
        out: list[float] = []
        ok = True
        for c, d, q in zip(self.children, self.delays, self.queues, strict=True):
            v = c.push(s)
            if v is None:
                ok = False
            elif d:
                if len(q) == d:
                    out.append(q[0])
                else:
                    ok = False
                q.append(v)
            else:
                out.append(v)
        return out if ok else None

    def aligned_chunk(self, s, m) -> list[np.ndarray]:
        return [_delay_chunk(q, d, c.push_chunk(s, m))
                for c, d, q in zip(self.children, self.delays, self.queues, strict=True)]


class NAryN(_Aligned):
    """And (``is_min``) or Or."""

    def __init__(self, formula, children, is_min: bool):
        super().__init__(formula, children)
        self.is_min = is_min
        op = min if is_min else max
        self.op = op
        self.lo = op(c.lo for c in children)
        self.hi = op(c.hi for c in children)

    def push(self, s):
        vals = self.aligned(s)
        return None if vals is None else self.op(vals)

    def push_chunk(self, s, m):
        vals = self.aligned_chunk(s, m)
        return (np.minimum if self.is_min else np.maximum).reduce(vals)


class ImpliesN(_Aligned):
    def __init__(self, formula, left: Node, right: Node):
        super().__init__(formula, (left, right))
        self.lo = max(-left.hi, right.lo)
        self.hi = max(-left.lo, right.hi)

    def push(self, s):
        vals = self.aligned(s)
        if vals is None:
            return None
        a, b = vals
        return b if b >= -a else -a

    def push_chunk(self, s, m):
        a, b = self.aligned_chunk(s, m)
        return np.maximum(-a, b)


class WindowN(Node):
    """``G[a,b]`` (``is_min``) or ``F[a,b]`` over the child's stream (Lemire's wedge)."""

    def __init__(self, formula, child: Node, a: int, b: int, is_min: bool):
        super().__init__(formula)
        self.children = (child,)
        self.child = child
        self.a, self.b, self.w = a, b, b - a + 1
        self.is_min = is_min
        self.H = b + child.H
        self.lo, self.hi = child.lo, child.hi
        self.tail: deque[float] = deque(maxlen=self.w - 1)  # the last w - 1 child values
        self.wi: deque[int] = deque()  # wedge: child times, oldest first
        self.wv: deque[float] = deque()  # wedge: their values, monotone
        self.j = -1  # child time of the last child value
        self.stale = False
        #: Called with (j, value) for every child value while the time-0 interval needs it.
        self.hook: Callable[[int, float], None] | None = None

    def _wedge(self, j: int, v: float) -> None:
        wv, wi = self.wv, self.wi
        if self.is_min:
            while wv and wv[-1] >= v:
                wv.pop()
                wi.pop()
        else:
            while wv and wv[-1] <= v:
                wv.pop()
                wi.pop()
        wv.append(v)
        wi.append(j)
        if wi[0] <= j - self.w:
            wi.popleft()
            wv.popleft()

    def _rebuild(self) -> None:
        self.wi.clear()
        self.wv.clear()
        j0 = self.j - len(self.tail) + 1
        for k, v in enumerate(self.tail):
            self._wedge(j0 + k, v)
        self.stale = False

    def push(self, s):
        v = self.child.push(s)
        if v is None:
            return None
        if self.stale:
            self._rebuild()
        self.j = j = self.j + 1
        if self.hook is not None:
            self.hook(j, v)
        wv, wi = self.wv, self.wi  # Lemire's wedge, as in _wedge (inlined: the hot path)
        if self.is_min:
            while wv and wv[-1] >= v:
                wv.pop()
                wi.pop()
        else:
            while wv and wv[-1] <= v:
                wv.pop()
                wi.pop()
        wv.append(v)
        wi.append(j)
        if wi[0] <= j - self.w:
            wi.popleft()
            wv.popleft()
        self.tail.append(v)
        return wv[0] if j >= self.b else None

    def push_chunk(self, s, m):
        c = self.child.push_chunk(s, m)
        L = c.shape[0]
        if L == 0:
            return _EMPTY
        k = len(self.tail)
        z = np.concatenate((np.fromiter(self.tail, np.float64, k), c)) if k else c
        j0 = self.j + 1
        self.j += L
        if self.w > 1:
            self.tail.clear()
            self.tail.extend(z[-(self.w - 1):].tolist())
        self.stale = True
        first = max(j0, self.b)
        count = self.j - first + 1
        if count <= 0:
            return _EMPTY
        p = first - self.w + 1 - (j0 - k)  # position in z of the first window's start
        op = window_min if self.is_min else window_max
        return op(z[p:], 0, self.w - 1)[:count]


class UntilN(_Aligned):
    """``left U[a,b] right``: a two-stack sliding window over the Until pairs."""

    def __init__(self, formula, left: Node, right: Node, a: int, b: int, standard: bool):
        super().__init__(formula, (left, right))
        self.Hc = self.H
        self.H = b + self.Hc
        self.a, self.b, self.w = a, b, b - a + 1
        self.standard = standard
        self.use_g = standard and a > 0
        self.lo = min(left.lo, right.lo)
        self.hi = min(left.hi, right.hi)
        self.t1: deque[float] = deque(maxlen=b)  # the last b aligned values of each side
        self.t2: deque[float] = deque(maxlen=b)
        self.j = -1
        self.stale = False
        self.hook: Callable[[int, float, float], None] | None = None
        self._reset_scalar()

    def _reset_scalar(self) -> None:
        self.front: list[tuple[float, float]] = []  # suffix aggregates, oldest last
        self.back: list[tuple[float, float]] = []  # raw pairs, oldest first
        self.bv, self.bm = -INF, INF  # aggregate of the back stack
        self.size = 0
        self.d1: deque[float] = deque(maxlen=self.b - self.a)  # left side, delayed by b - a
        self.gi: deque[int] = deque()  # wedge of the delayed left side (min, width a + 1)
        self.gv: deque[float] = deque()

    def _consume(self, x1: float, x2: float) -> float | None:
        self.j = j = self.j + 1
        # Two-stack queue: push (min(x1, x2), x1), pop the oldest beyond w.
        v = x1 if x1 <= x2 else x2
        self.back.append((v, x1))
        bv, bm = self.bv, self.bm
        self.bv = bv if bv >= (bm if bm <= v else v) else (bm if bm <= v else v)
        self.bm = bm if bm <= x1 else x1
        if self.size == self.w:
            front = self.front
            if not front:
                av, am = -INF, INF
                for pv, pm in reversed(self.back):
                    t = pm if pm <= av else av
                    av = pv if pv >= t else t
                    am = pm if pm <= am else am
                    front.append((av, am))
                self.back.clear()
                self.bv, self.bm = -INF, INF
            front.pop()
        else:
            self.size += 1
        g = None
        if self.use_g:
            d = self.b - self.a
            q = self.d1
            r = None
            if d == 0:
                r = x1
            elif len(q) == d:
                r = q[0]
            if d:
                q.append(x1)
            if r is not None:
                jd = j - d
                gv, gi = self.gv, self.gi
                while gv and gv[-1] >= r:
                    gv.pop()
                    gi.pop()
                gv.append(r)
                gi.append(jd)
                if gi[0] <= jd - self.a - 1:
                    gi.popleft()
                    gv.popleft()
                g = gv[0]
        if j < self.b:
            return None
        if self.front:
            fv, fm = self.front[-1]
            bv = self.bv
            t = fm if fm <= bv else bv
            u = fv if fv >= t else t
        else:
            u = self.bv
        if g is not None and g < u:
            u = g
        return u

    def _rebuild(self) -> None:
        self._reset_scalar()
        pairs = list(zip(self.t1, self.t2, strict=True))
        self.j -= len(pairs)
        for x1, x2 in pairs:
            self._consume(x1, x2)
        self.stale = False

    def push(self, s):
        vals = self.aligned(s)
        if vals is None:
            return None
        if self.stale:
            self._rebuild()
        x1, x2 = vals
        if self.hook is not None:
            self.hook(self.j + 1, x1, x2)
        u = self._consume(x1, x2)
        self.t1.append(x1)
        self.t2.append(x2)
        return u

    def push_chunk(self, s, m):
        c1, c2 = self.aligned_chunk(s, m)
        L = c1.shape[0]
        if L == 0:
            return _EMPTY
        k = len(self.t1)
        if k:
            z1 = np.concatenate((np.fromiter(self.t1, np.float64, k), c1))
            z2 = np.concatenate((np.fromiter(self.t2, np.float64, k), c2))
        else:
            z1, z2 = c1, c2
        j0 = self.j + 1
        self.j += L
        if self.b:
            self.t1.clear()
            self.t2.clear()
            self.t1.extend(z1[-self.b:].tolist())
            self.t2.extend(z2[-self.b:].tolist())
        self.stale = True
        first = max(j0, self.b)
        count = self.j - first + 1
        if count <= 0:
            return _EMPTY
        p = first - self.b - (j0 - k)  # position in z of the first output time
        return vector_until(z1[p:], z2[p:], self.a, self.b, self.standard)[:count]
