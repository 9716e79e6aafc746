"""Which kernels compute the offline robustness: compiled (numba) ones or numpy's.

:func:`stlcontrol.stl.semantics.robustness` has two implementations that give the same
values: the numpy one (:mod:`.semantics` with :mod:`.sliding`, always there) and a compiled
one (this module with :mod:`._numba_kernels`), used when numba is installed (the optional
extra ``stlcontrol[fast]``). The compiled path fuses what numpy does in several passes over
the trace: a predicate on one signal of the form ``x * a + c`` (``x >= 1``, ``2 * x <= 3``,
...) is read inside the window that uses it, a window is one streaming sweep whatever its
length, the windows of an ``&`` or ``|`` are computed two at a time in one sweep (an Eventually
against an Always lazily: only where it can change the result), a further Always of an ``&``
(Eventually of an ``|``) is taken inside its window, and the Until is one sweep (its two
windows and its backward chain, tile by tile; see :mod:`._numba_kernels`). Measured figures:
docs/language.md, "Complexity".

Choice (``kernel=`` of ``robustness``, else the environment variable
``STLCONTROL_KERNEL``, else ``"auto"``):

``"auto"``
    numba when it can be imported and the trace has at least :data:`AUTO_MIN_SAMPLES`
    samples (below that numpy takes microseconds and numba's first call in a process, which
    loads the compiled code from numba's cache, is not worth it); numpy otherwise.
``"numba"``
    always the compiled kernels (:class:`~stlcontrol.errors.STLError` if numba cannot be
    imported).
``"numpy"``
    always the numpy path.

Nothing is imported or compiled when this module is imported: the probe is
``importlib.util.find_spec("numba")``, and numba is imported on the first call that uses it.
The compiled functions are cached on disk by numba (``cache=True``), so the compilation (a few
seconds) happens once per installation, not once per process.

Errors and NaN. The compiled path does not scan the signals for NaN first: each kernel counts
the NaN values of what it reads (a NaN signal sample makes ``x * a + c`` NaN, and every
sample of a signal a predicate reads is read), and on any NaN, or any other problem with a
predicate (a wrong shape, an expression that raises), the whole formula is evaluated again on
the numpy path, which raises the error it always raises. Only the values of a valid trace come
from the kernels.
"""

from __future__ import annotations

import importlib.util
import os
from types import ModuleType

import numpy as np

from ..errors import STLError
from .ast import (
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
)
from .expr import BinOp, Expr, Neg, Var

__all__ = ["AUTO_MIN_SAMPLES", "ENV_VAR", "KERNELS", "choose", "numba_available"]

#: The values of ``kernel=`` and of the environment variable.
KERNELS = ("auto", "numba", "numpy")
#: The environment variable read when ``kernel=`` is not given.
ENV_VAR = "STLCONTROL_KERNEL"
#: ``"auto"`` uses numba from this many samples on.
AUTO_MIN_SAMPLES = 20_000

# The probe: whether numba is installed (cheap; it does not import numba).
_FOUND = importlib.util.find_spec("numba") is not None
_module: ModuleType | None = None
_import_error: str | None = None if _FOUND else "numba is not installed"


def _load() -> ModuleType | None:
    """The compiled kernels' module, imported on first use (None if numba cannot be)."""
    global _module, _import_error
    if _module is None and _import_error is None:
        try:
            from . import _numba_kernels
        except Exception as exc:  # ImportError, or numba refusing this numpy version
            _import_error = f"numba cannot be imported: {type(exc).__name__}: {exc}"
        else:
            _module = _numba_kernels
    return _module


def numba_available() -> bool:
    """Whether the compiled kernels can be used (imports numba on the first call)."""
    return _load() is not None


def choose(kernel: str | None, n: int) -> str:
    """``"numba"`` or ``"numpy"``: the path for a trace of ``n`` samples (see the module doc).

    Raises
    ------
    STLError
        ``kernel`` (or ``STLCONTROL_KERNEL``) is not one of :data:`KERNELS`, or it is
        ``"numba"`` and numba cannot be imported.
    """
    source = "kernel="
    if kernel is None:
        kernel = os.environ.get(ENV_VAR, "").strip().lower() or "auto"
        source = ENV_VAR
    if kernel not in KERNELS:
        raise STLError(f"{source} must be one of {', '.join(map(repr, KERNELS))},"
                       f" got {kernel!r}")
    if kernel == "numpy":
        return "numpy"
    if kernel == "auto":
        if not _FOUND or n < AUTO_MIN_SAMPLES:
            return "numpy"
        return "numba" if _load() is not None else "numpy"
    if _load() is None:
        raise STLError(f"{source} 'numba' asked for, but {_import_error}"
                       " (install the extra: pip install 'stlcontrol[fast]')")
    return "numba"


# --------------------------------------------------------------------------------------------
# The compiled path


class Fallback(Exception):
    """The trace or a predicate is not valid (NaN, shape...): the numpy path must run."""


#: ``v * 1 + (-0.0)`` is ``v`` bit for bit (``+0.0 + -0.0 = +0.0``, ``-0.0 + -0.0 = -0.0``).
_IDENTITY = (1.0, -0.0)


def _const(e: Expr) -> float | None:
    """The value numpy's evaluation gives a signal-free expression (None if it fails)."""
    if e.signals():
        return None
    try:
        v = e.evaluate({})
    except Exception:
        return None
    if isinstance(v, list):
        return None
    return float(v)


def _scaled(e: Expr) -> tuple[str, float] | None:
    """``(x, s)`` when numpy computes ``e`` as ``x * s`` exactly (``x``, ``-x``, ``k * x``)."""
    if isinstance(e, Var):
        return e.name, 1.0
    if isinstance(e, Neg) and isinstance(e.operand, Var):
        return e.operand.name, -1.0  # -x == x * -1, bit for bit
    if isinstance(e, BinOp) and e.op == "*":
        for v, k in ((e.left, e.right), (e.right, e.left)):
            if isinstance(v, Var):
                s = _const(k)
                if s is not None:
                    return v.name, s  # k * x == x * k (commutative, one rounding)
    return None


def affine_form(h: Expr) -> tuple[str, float, float] | None:
    """``(x, a, c)`` such that ``x * a + c`` (two roundings) is the value numpy computes for
    ``h``, or None if ``h`` has no such form.

    The forms: ``S``, ``S + k``, ``k + S``, ``S - k``, ``k - S`` with ``S`` one of ``x``,
    ``-x``, ``k * x``, ``x * k`` and ``k`` a signal-free expression. Exact because IEEE
    arithmetic gives ``p - k == p + (-k)``, ``k - p == (-p) + k``, ``x * -1 == -x`` and
    ``p + (-0.0) == p`` bit for bit.
    """
    s = _scaled(h)
    if s is not None:
        return s[0], s[1], -0.0
    if isinstance(h, BinOp) and h.op in "+-":
        left, right = _scaled(h.left), _scaled(h.right)
        if left is not None and right is None:
            k = _const(h.right)
            if k is not None:
                return left[0], left[1], (k if h.op == "+" else -k)
        if right is not None and left is None:
            k = _const(h.left)
            if k is not None:
                return right[0], (right[1] if h.op == "+" else -right[1]), k
    return None


def _parents(phi: Formula) -> dict[int, int]:
    """How many times each node (by id) is an operand (walk() repeats shared nodes)."""
    count: dict[int, int] = {}
    for node in phi.walk():
        for child in node.children:
            count[id(child)] = count.get(id(child), 0) + 1
    return count


Source = tuple[np.ndarray, float, float, bool]


class FastEvaluator:
    """The robustness of every node, with the compiled kernels (same values as numpy's).

    Every value it returns is a fresh array. Raises :class:`Fallback` where the numpy path
    must decide (it raises the error).
    """

    def __init__(self, env: dict[str, np.ndarray], n: int, steps: dict[int, tuple[int, int]],
                 until: str, phi: Formula):
        module = _load()
        assert module is not None, "choose() returned 'numba' without numba"
        self.k = module
        # contiguous arrays only: each memory layout would be another compiled specialisation
        self.env = {name: np.ascontiguousarray(v) for name, v in env.items()}
        self.n = n
        self.steps = steps
        self.until = until
        self.parents = _parents(phi)
        self.memo: dict[int, np.ndarray] = {}
        self.affine: dict[int, tuple[str, float, float] | None] = {}
        self.checked: set[str] = set()

    def __call__(self, node: Formula) -> np.ndarray:
        key = id(node)
        out = self.memo.get(key)
        if out is None:
            out = self._eval(node)
            self.memo[key] = out
        return out

    def _owned(self, node: Formula) -> np.ndarray:
        """The value of ``node`` as an array the caller may overwrite."""
        if self.parents.get(id(node), 0) <= 1 and id(node) not in self.memo:
            return self._eval(node)  # read by nobody else, and fresh
        return self(node).copy()

    # Sources: what a window reads.

    def _form(self, node: Predicate) -> tuple[str, float, float] | None:
        key = id(node)
        if key not in self.affine:
            self.affine[key] = affine_form(node.h)
        return self.affine[key]

    def source(self, node: Formula) -> Source:
        """``(v, a, c, raw)``: the node's values are ``v * a + c``; ``raw`` when ``v`` is a
        signal nobody has checked for NaN (the reader checks the samples it skips)."""
        if isinstance(node, Predicate) and id(node) not in self.memo:
            form = self._form(node)
            if form is not None:
                name, a, c = form
                return self.env[name], a, c, True
        return self(node), *_IDENTITY, False

    def _check(self, bad: int) -> None:
        if bad:
            raise Fallback

    def _head(self, src: Source, stop: int) -> None:
        """NaN check of the samples ``[0, stop)`` a reader of ``src`` skips."""
        v, a, c, raw = src
        if raw and stop > 0:
            self._check(self.k.nan_count(v, a, c, 0, min(stop, self.n)))

    def _window(self, src: Source, lo: int, hi: int, out: np.ndarray, mode: int) -> None:
        v, a, c, _ = src
        if mode >= self.k.MAX:
            a, c = -a, -c
        self._check(self.k.window(v, a, c, lo, hi, out, mode))
        self._head(src, lo)  # the window does not read src[:lo]; numpy checks every sample

    # Nodes.

    def _predicate(self, node: Predicate) -> np.ndarray:
        n = self.n
        form = self._form(node)
        if form is not None:
            name, a, c = form
            out = np.empty(n)
            self._check(self.k.affine(self.env[name], a, c, out))
            return out
        for name in node.signals():  # as the numpy path: signals first
            if name not in self.checked:
                self._check(self.k.nan_count(self.env[name], *_IDENTITY, 0, n))
                self.checked.add(name)
        try:
            h = np.asarray(node.h.evaluate(self.env), dtype=np.float64)
        except Exception:
            raise Fallback from None
        if h.ndim == 0:
            h = np.full(n, float(h))
        elif h.shape != (n,):
            raise Fallback
        elif any(np.may_share_memory(h, s) for s in self.env.values()):
            h = h.copy()
        self._check(self.k.nan_count(h, *_IDENTITY, 0, n))
        return h

    def _nary(self, node: And | Or) -> np.ndarray:
        """The windows among the operands (read by nobody else) are computed two at a time
        (:meth:`_pair`), an Eventually with an Always first (of ``&``: the Eventually is
        then lazy); a window left over is taken inside its window's loop when it is an
        Always of ``&`` (Eventually of ``|``), else evaluated like any other operand."""
        is_and = isinstance(node, And)
        same = Always if is_and else Eventually  # can be taken inside the window's loop
        windows: list[Always | Eventually] = []  # windows over sources, computed in pairs
        rest: list[Formula] = []
        for c in node.operands:
            if (isinstance(c, Always | Eventually) and self.parents.get(id(c), 0) <= 1
                    and id(c) not in self.memo and all(c is not f for f in windows)):
                windows.append(c)
            else:
                rest.append(c)
        mins = [f for f in windows if isinstance(f, same)]
        maxes = [f for f in windows if not isinstance(f, same)]
        k = min(len(mins), len(maxes))
        windows = [f for pair in zip(maxes[:k], mins[:k], strict=True) for f in pair]
        windows += maxes[k:] + mins[k:]  # then pairs of one kind
        single = [] if len(windows) % 2 == 0 else [windows.pop()]
        if single and not isinstance(single[0], same):
            rest.append(single.pop())
        if not rest and not windows:
            rest.append(single.pop())
        out = self._owned(rest[0]) if rest else np.empty(self.n)
        op = np.minimum if is_and else np.maximum
        for c in rest[1:]:
            op(out, self(c), out=out)
        has_prev = bool(rest)
        for f, g in zip(windows[::2], windows[1::2], strict=True):
            self._pair(f, g, is_and, out, has_prev)
            has_prev = True
        mode = self.k.MIN_ACC if is_and else self.k.MAX_ACC
        for f in single:
            lo, hi = self.steps[id(f)]
            self._window(self.source(f.operand), lo, hi, out, mode)
        return out

    def _pair(self, f: Always | Eventually, g: Always | Eventually, is_and: bool,
              out: np.ndarray, has_prev: bool) -> None:
        """``out = f & g`` (``f | g``), combined with ``out`` when ``has_prev``: one sweep
        (:func:`~._numba_kernels.window_pair`)."""
        args: list[object] = []
        heads = []
        for w in (f, g):
            src = self.source(w.operand)
            v, a, c, _ = src
            lo, hi = self.steps[id(w)]
            is_f = isinstance(w, Eventually)
            if is_f:  # max h = -min(-h)
                a, c = -a, -c
            args += [v, a, c, lo, hi, 1.0 if is_f != is_and else -1.0]
            heads.append((src, lo))
        self._check(self.k.window_pair(*args, out, has_prev, not is_and))
        for src, lo in heads:
            self._head(src, lo)

    def _until(self, node: Until) -> np.ndarray:
        n, k = self.n, self.k
        a, b = self.steps[id(node)]
        s1, s2 = self.source(node.left), self.source(node.right)
        out = np.empty(n)
        if a >= n:
            self._head(s1, n)
            self._head(s2, n)
            out.fill(-np.inf)
            return out
        v1, a1, c1, _ = s1
        v2, a2, c2, _ = s2
        left = self.until == "standard" and a > 0  # G[0,a] r1 reads all of r1
        self._check(k.until_fused(v1, a1, c1, v2, a2, c2, a, b, left, out))
        self._head(s2, a)
        if not left:
            self._head(s1, a)
        return out

    def _eval(self, node: Formula) -> np.ndarray:
        if isinstance(node, Predicate):
            return self._predicate(node)
        if isinstance(node, TrueF):
            return np.full(self.n, 1.0)
        if isinstance(node, Not):
            return np.negative(self(node.operand))
        if isinstance(node, And | Or):
            return self._nary(node)
        if isinstance(node, Implies):
            return np.maximum(np.negative(self(node.left)), self(node.right))
        if isinstance(node, Eventually | Always):
            lo, hi = self.steps[id(node)]
            out = np.empty(self.n)
            mode = self.k.MAX if isinstance(node, Eventually) else self.k.MIN
            self._window(self.source(node.operand), lo, hi, out, mode)
            return out
        if isinstance(node, Until):
            return self._until(node)
        raise STLError(f"unsupported formula node {type(node).__name__}")
