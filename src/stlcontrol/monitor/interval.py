"""The interval of the robustness at time 0 given a prefix and the declared signal bounds.

Interval semantics (robust online monitoring, Deshmukh, Donze, Ghosh, Jin, Juniwal and
Seshia, FMSD 2017): a predicate at a sample not seen yet ranges over the range of ``h`` on
the declared box (:func:`~stlcontrol.monitor.predicates.expr_range`); ``~`` swaps and
negates the ends; ``&``, ``|``, ``->``, ``F``, ``G`` and ``U`` are monotone, so they map the
lower ends to the lower end and the upper ends to the upper end.

Incremental form. The formula's value at 0 reads its temporal nodes at time 0 only through
Boolean nodes (which do not shift time), so the "time-0 path" is the root, its Boolean
descendants, and the first temporal node on each branch. A temporal path node at time 0
aggregates its child over the times ``[a, b]``, which at step ``n`` fall in three parts:

* ``j <= n - H_c``: the child's value at ``j`` is exact; it arrives from the child's stream
  (:mod:`.stream`) and is folded into a running min / max (or Until pair) once, O(1);
* ``n - H_c < j <= n``: partly seen; evaluated with numpy on the last ``H_c`` samples plus
  ``H_c`` samples of the unseen range, O(H_c) vectorised work (none for a predicate child);
* ``j > n``: nothing seen; the child's unseen range, a constant.

After the formula's horizon the interval is the exact value, and this module is not called.
"""

from __future__ import annotations

import math
from bisect import bisect_left

import numpy as np

from ..stl.sliding import window_max, window_min
from .stream import ImpliesN, NAryN, Node, NotN, Pred, TrueN, UntilN, WindowN, vector_until

__all__ = ["build_path", "local_interval"]

INF = math.inf


def _window(x: np.ndarray, a: int, b: int, is_min: bool) -> np.ndarray:
    """``window_min`` / ``window_max`` (the same doubling, the same values) without the
    argument checks: the local arrays are small, and the checks would cost more than the
    work."""
    if b - a >= 4096:
        return (window_min if is_min else window_max)(x, a, b)
    n = x.shape[0]
    op = np.minimum if is_min else np.maximum
    out = np.full(n, INF if is_min else -INF)
    if a >= n:
        return out
    w = min(b, n - 1) - a + 1
    k = n - a
    z = x[a:]
    res = out[:k]
    if w == 1:
        res[...] = z
        return out
    op(z[: k - 1], z[1:], out=res[: k - 1])
    res[k - 1] = z[k - 1]
    s = 2
    while 2 * s <= w:
        op(res[: k - s], res[s:], out=res[: k - s])
        s *= 2
    d = w - s
    if d:
        op(res[: k - d], res[d:], out=res[: k - d])
    return out


def _swap(v: np.ndarray, half: int) -> np.ndarray:
    return np.concatenate((v[half:], v[:half]))


def _veval(node: Node, p0: int, n: int, half: int) -> np.ndarray:
    """Lower and upper ends of ``node`` at samples ``p0 .. p0 + half - 1`` given samples up to
    ``n`` (later samples range over the bounds), stacked: lower ends first, then upper ends.

    One array holds both halves: a window of the lower half that runs into the upper half
    is never read, since every value used at a position needs samples up to ``n + H`` at
    most, which the lower half holds."""
    if isinstance(node, Pred):
        seen = node.prefix[p0 : n + 1]
        k = len(seen)
        out = np.empty(2 * half)
        out[:k] = seen
        out[k:half] = node.lo
        out[half : half + k] = seen
        out[half + k:] = node.hi
        return out
    if isinstance(node, TrueN):
        return np.ones(2 * half)
    if isinstance(node, NotN):
        return -_swap(_veval(node.child, p0, n, half), half)
    if isinstance(node, NAryN):
        vals = [_veval(c, p0, n, half) for c in node.children]
        return (np.minimum if node.is_min else np.maximum).reduce(vals)
    if isinstance(node, ImpliesN):
        left, right = node.children
        return np.maximum(-_swap(_veval(left, p0, n, half), half), _veval(right, p0, n, half))
    if isinstance(node, WindowN):
        return _window(_veval(node.child, p0, n, half), node.a, node.b, node.is_min)
    if isinstance(node, UntilN):
        left, right = node.children
        return vector_until(_veval(left, p0, n, half), _veval(right, p0, n, half), node.a,
                            node.b, node.standard)
    raise TypeError(f"unknown monitor node {type(node).__name__}")  # pragma: no cover


def local_interval(node: Node, q0: int, q1: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper ends of ``node`` at times ``q0 .. q1`` (``q1 <= n``) given the samples
    ``q0 .. n`` (kept by the predicates) and the bounds for later ones."""
    half = n - q0 + 1 + node.H
    k = q1 - q0 + 1
    v = _veval(node, q0, n, half)
    return v[:k], v[half : half + k]


class _Path:
    def interval(self, n: int) -> tuple[float, float]:  # pragma: no cover - abstract
        raise NotImplementedError

    def detach(self) -> None:
        """Stop listening to the streams (after the horizon)."""


class _Leaf(_Path):
    def __init__(self, node: Node):
        self.node = node

    def interval(self, n):
        if isinstance(self.node, Pred):
            v = float(self.node.prefix[0])
            return v, v
        return 1.0, 1.0


class _Not(_Path):
    def __init__(self, child: _Path):
        self.child = child

    def interval(self, n):
        lo, hi = self.child.interval(n)
        return -hi, -lo

    def detach(self):
        self.child.detach()


class _NAry(_Path):
    def __init__(self, children: list[_Path], is_min: bool):
        self.children = children
        self.op = min if is_min else max

    def interval(self, n):
        children = self.children
        lo, hi = children[0].interval(n)
        if self.op is min:
            for c in children[1:]:
                a, b = c.interval(n)
                lo, hi = (a if a < lo else lo), (b if b < hi else hi)
        else:
            for c in children[1:]:
                a, b = c.interval(n)
                lo, hi = (a if a > lo else lo), (b if b > hi else hi)
        return lo, hi

    def detach(self):
        for c in self.children:
            c.detach()


class _Implies(_Path):
    def __init__(self, left: _Path, right: _Path):
        self.left, self.right = left, right

    def interval(self, n):
        llo, lhi = self.left.interval(n)
        rlo, rhi = self.right.interval(n)
        return max(-lhi, rlo), max(-llo, rhi)

    def detach(self):
        self.left.detach()
        self.right.detach()


class _Window(_Path):
    """``F[a,b]`` / ``G[a,b]`` at time 0."""

    def __init__(self, node: WindowN):
        self.node = node
        self.is_min = node.is_min
        self.exact = INF if node.is_min else -INF
        node.hook = self._hook

    def _hook(self, j: int, v: float) -> None:
        node = self.node
        if node.a <= j <= node.b:
            e = self.exact
            self.exact = (v if v < e else e) if self.is_min else (v if v > e else e)

    def detach(self):
        self.node.hook = None

    def interval(self, n):
        node = self.node
        c = node.child
        op = min if self.is_min else max
        lo = hi = self.exact
        q0, q1 = max(node.a, n - c.H + 1), min(node.b, n)
        if c.H and q0 <= q1:
            if isinstance(c, WindowN) and c.child.H == 0:
                plo, phi = self._nested(c, q0, q1, n)
                lo, hi = op(lo, plo), op(hi, phi)
            else:
                alo, ahi = local_interval(c, q0, q1, n)
                if self.is_min:
                    lo, hi = op(lo, float(alo.min())), op(hi, float(ahi.min()))
                else:
                    lo, hi = op(lo, float(alo.max())), op(hi, float(ahi.max()))
        if node.b > n:
            lo, hi = op(lo, c.lo), op(hi, c.hi)
        return lo, hi


    def _nested(self, c: WindowN, q0: int, q1: int, n: int) -> tuple[float, float]:
        """The partly seen part when the child is a window over an exact stream (``G[a,b]
        F[a',b'] p`` and the like), in O(log w) from the child's wedge.

        At a partly seen time ``j`` the child is ``op'(S(j + a'), C)``: ``S(s)`` the op' of
        the seen samples ``s .. n`` (identity past ``n``), ``C`` the unseen range. ``S`` is
        monotone in ``s`` (a suffix min rises, a suffix max falls), so this node's op over
        ``j in [q0, q1]`` is reached at one end: ``q1`` when the two ops differ, ``q0`` when
        they agree. ``S(s)`` is the first wedge value at an index ``>= s``."""
        g = c.child
        s = (q1 if self.is_min != c.is_min else q0) + c.a
        if s > n:
            return g.lo, g.hi
        v = c.wv[bisect_left(c.wi, s)]
        if c.is_min:
            return min(v, g.lo), min(v, g.hi)
        return max(v, g.lo), max(v, g.hi)


class _Until(_Path):
    """``left U[a,b] right`` at time 0: a fold of Until pairs over times ``0 .. b``."""

    def __init__(self, node: UntilN):
        self.node = node
        self.V, self.M = -INF, INF
        node.hook = self._hook

    def _element(self, j: int, x1, x2):
        node = self.node
        if j >= node.a:
            return (x1 if x1 <= x2 else x2), x1
        if node.standard:
            return -INF, x1
        return -INF, INF

    def _hook(self, j: int, x1: float, x2: float) -> None:
        if j > self.node.b:
            return
        v, m = self._element(j, x1, x2)
        self.V = max(self.V, min(self.M, v))
        self.M = min(self.M, m)

    def detach(self):
        self.node.hook = None

    def _end(self, n: int, lower: bool, parts) -> float:
        node = self.node
        V, M = self.V, self.M
        if parts is not None:
            q0, l1, l2 = parts
            js = np.arange(q0, q0 + l1.shape[0])
            vj = np.where(js >= node.a, np.minimum(l1, l2), -INF)
            mj = l1 if node.standard else np.where(js >= node.a, l1, INF)
            run = np.minimum.accumulate(np.concatenate(([M], mj)))
            V = max(V, float(np.max(np.minimum(run[:-1], vj))))
            M = float(run[-1])
        if node.b > n:
            left, right = node.children
            c1 = left.lo if lower else left.hi
            c2 = right.lo if lower else right.hi
            V = max(V, min(M, c1, c2))
        return V

    def interval(self, n):
        node = self.node
        left, right = node.children
        q0, q1 = max(0, n - node.Hc + 1), min(node.b, n)
        lo_parts = hi_parts = None
        if node.Hc and q0 <= q1:
            l1lo, l1hi = local_interval(left, q0, q1, n)
            l2lo, l2hi = local_interval(right, q0, q1, n)
            lo_parts, hi_parts = (q0, l1lo, l2lo), (q0, l1hi, l2hi)
        return self._end(n, True, lo_parts), self._end(n, False, hi_parts)


def build_path(node: Node) -> _Path:
    """The time-0 interval structure of the stream tree rooted at ``node`` (hooks the
    temporal path nodes' streams)."""
    if isinstance(node, Pred | TrueN):
        return _Leaf(node)
    if isinstance(node, NotN):
        return _Not(build_path(node.child))
    if isinstance(node, NAryN):
        return _NAry([build_path(c) for c in node.children], node.is_min)
    if isinstance(node, ImpliesN):
        return _Implies(*(build_path(c) for c in node.children))
    if isinstance(node, WindowN):
        return _Window(node)
    if isinstance(node, UntilN):
        return _Until(node)
    raise TypeError(f"unknown monitor node {type(node).__name__}")  # pragma: no cover
