"""Compiled (numba) kernels of the offline robustness: sliding windows and the bounded Until.

Imported only by :mod:`stlcontrol.stl.kernels`, on the first call that uses them (importing
numba takes a few tenths of a second; compiling these functions a few seconds, once: they are
cached on disk, ``cache=True``). Every function works on float64 arrays; nothing here checks
its arguments (the caller, :class:`stlcontrol.stl.kernels.FastEvaluator`, does).

Sources. A window or Until reads its operand as ``h(v) = v * a + c`` of a float64 array
``v``: a predicate ``x >= k`` is read from the signal ``x`` itself with ``a = 1, c = -k``
(``x * 1 + (-k)`` is ``x - k`` exactly in IEEE arithmetic, as ``x * -1 + k`` is ``k - x``,
so the values are those numpy computes for ``h``), and an operand that was computed already
with ``a = 1, c = -0.0`` (the identity, bit for bit: ``v + (-0.0) = v`` for every ``v``).
No fused multiply-add is formed (numba compiles without ``fastmath``), so ``v * a + c`` is
rounded twice, as numpy does. The kernels count the NaN values of ``h`` they read and return
the count: the caller then reruns the formula on the numpy path, which raises the error.

Windows (minimum; a maximum is the minimum of the source negated, ``a, c -> -a, -c``, stored
negated). With ``w`` the window length (capped at the samples left):

* ``w <= _SMALL`` (24): base-4 doubling inside tiles of ``_TILE`` samples that stay in the L1
  cache (``1 + log4(w)`` vectorised loops over the tile, each the minimum of four shifted
  views, the last one storing the result as the mode says);
* longer: van Herk / Gil-Werman, streaming over tiles of whole blocks of ``w`` samples: the
  tile's values of ``h`` are computed first (a vectorised loop that also counts NaN values),
  then one scalar loop per block runs two independent chains (the prefix minimum of block
  ``j + 1``, combined with the stored suffix minima of block ``j`` into the outputs, and the
  suffix minima of block ``j + 1`` from its other end): about 10 instructions per sample
  whatever ``w`` is, against ``1 + log2(w)`` whole-array passes for numpy's doubling. The
  accumulating modes (``&`` of an Always) combine with ``out`` in that loop.

Each window costs about 2 cycles per sample, whatever its length: it is bound by the
instructions of those loops, not by memory (the same per-sample time at 10^5 samples, in the
caches, as at 10^6). Measured alternatives that were slower here: one-lane van Herk /
Gil-Werman without tiles with ``h`` computed in the loop, van Herk / Gil-Werman over 4 or 8
interleaved lanes or over rows of 4 samples (numba/LLVM keeps the lanes' chains scalar: numba
turns LLVM's SLP vectoriser off, so only loops along the array are vectorised, and the extra
passes cost more than they save), binary doubling (one more pass per doubling), a monotone
deque (a branch per sample), and two threads (the machine's other core is rarely free).

Fused kernels. An ``&`` or ``|`` of two windows (:func:`window_pair`) and the Until
(:func:`until_fused`) make one sweep over tiles (of :data:`_TILE_F` and :data:`_TILE_U`
outputs): per tile, the sources' values are loaded into buffers that stay in the caches, the
windows are computed there (doubling up to :data:`_SMALL_F` samples, with its last step
taken by the loop that combines; van Herk / Gil-Werman above, streamed for the longer window
of a pair), and the output is written once. Two more things cut the work:

* Lazy maxima (:func:`_lazy_max`). In ``min(X, max_window(-h))`` (an ``F`` in an ``&`` with a
  ``G``, a ``G`` in an ``|`` with an ``F``) the window matters only where it is below ``X``;
  it is at least the maximum of any of its samples, so a check of six of them skips it
  wherever they reach ``X``. The windows the check does not decide are computed exactly, one
  by one, or all of them when there are many. The values are those of the whole window
  either way; only the time depends on the data (on random traces almost every window is
  decided by the check).
* The Until (:func:`until_fused`) reads each signal once per tile, in one vectorised loop
  that stores both its values ``h`` and their extrema of four (the first step of the
  doubling of its ``G`` window; the lazy check of its ``F`` window, which reads 12 samples,
  its first 8 and its last 4, as three maxima of four). ``h = v * a + c`` is monotone, so
  the extremum of four values of ``h`` is ``h`` of the extremum of the four samples: no
  second loop over the values. Its chain (:func:`_chain`) runs as four independent chains
  over the quarters of a tile, the top quarter from the true value, the others from
  ``-inf``, each then rerun from the true value above it until it meets the value already
  stored (from there on the two agree: same recurrence, same value). A sample where ``r2 >=
  r1`` sets ``U = r1`` whatever came before, so on most traces the reruns stop within a few
  samples; at worst (no such sample) they cost one more chain. The chain also prefetches the
  next tile's samples (``llvm.prefetch``, :func:`_prefetch`), so that the loads of the next
  tile read the caches, not memory: the chain's scalar loop leaves the memory system idle
  otherwise. One loop writes the output: the minimum of the ``G`` window and the chain, and
  the count of the lazy check. Per sample, with the data in the caches (2.45 GHz EPYC, 10^5
  samples), measured: each signal's loop about 1 cycle, the chain 1.3, the output 1, about
  4.5 in all (it was 6.2 before: a loop per step of each window, a separate check, a chain
  on signed indices); about 5 at 10^6 samples (8.5 before). Measured no faster: eight chains
  (the chain is bound by the throughput of its ``max`` and ``min``, not their latency), one
  prefetch per cache line instead of two per four samples, prefetching the output too or
  into L2 only, non-temporal stores (LLVM makes them scalar ``movntsd``), tiles of 512 to
  4096 outputs, the lazy check read from the values directly (no maxima of four: more
  windows undecided), no multiply when ``a = 1``.

Until (standard, ``r1 U[a,b] r2``): with ``U(s) = max_{j>=0} min(r2(s+j), min_{i<=j} r1(s+i))``
(the unbounded Until, truncated at the end of the trace, ``U(s) = min(r1(s), max(r2(s),
U(s+1)))`` backwards), ``U0_c(s) = min(max_{j<=c} r2(s+j), U(s))``: the terms of ``U`` with
``j > c`` are at most ``min_{i<=c} r1(s+i)``, below the term of the ``j <= c`` that reaches the
window's maximum of ``r2``. So ``U[a,b](t) = min(G[0,a] r1 (t), F[a,b] r2 (t), U(t + a))``:
two windows and one backward chain, computed tile by tile from the end of the trace. All
values are minima and maxima of the operands' values, so they equal the numpy path's exactly
(as values: the sign of a zero is not specified).
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import config as numba_config
from numba import njit, types, uint64
from numba.core import cgutils
from numba.extending import intrinsic

_jit = njit(cache=True, nogil=True)

#: Windows up to this length use the base-4 doubling in tiles, longer ones van Herk /
#: Gil-Werman.
_SMALL = 24
#: Outputs per tile of the doubling (its buffers stay in the L1 cache).
_TILE = 1024
#: Outputs per tile of van Herk / Gil-Werman (at least one block).
_TILE_VHGW = 4096

MIN, MIN_ACC, MAX, MAX_ACC = 0, 1, 2, 3


# --------------------------------------------------------------------------------------------
# Vector loops (each a plain loop over distinct arrays, so that LLVM vectorises it)


@_jit
def _affine(dst, src, a, c):
    """``dst = src * a + c``; returns how many of the values are NaN."""
    bad = 0
    for r in range(dst.shape[0]):
        v = src[r] * a + c
        dst[r] = v
        bad += v != v
    return bad


@_jit
def _fill(dst, v):
    for r in range(dst.shape[0]):
        dst[r] = v


@_jit
def _store(dst, v, mode):
    """Write the window minima ``v`` into ``dst`` as ``mode`` says (see :func:`window`)."""
    m = dst.shape[0]
    if mode == MIN:
        for r in range(m):
            dst[r] = v[r]
    elif mode == MIN_ACC:
        for r in range(m):
            u = dst[r]
            w = v[r]
            dst[r] = u if u < w else w
    elif mode == MAX:
        for r in range(m):
            dst[r] = -v[r]
    else:
        for r in range(m):
            u = dst[r]
            w = -v[r]
            dst[r] = u if u > w else w


# --------------------------------------------------------------------------------------------
# Sliding window


@_jit
def _load(buf, z, t0, e, k, a, c):
    """``buf[r] = h(z[t0 + r])`` for ``r < e``, ``+inf`` past ``k``; returns the NaN count."""
    have = min(e, k - t0)
    if have < 0:
        have = 0
    bad = _affine(buf[:have], z[t0:t0 + have], a, c)
    _fill(buf[have:e], np.inf)
    return bad


@_jit
def _load_counted(buf, z, t0, e, k, a, c, fresh):
    """:func:`_load`, counting the NaN values of the first ``fresh`` entries only (the rest is
    read again, and counted, by the next tile)."""
    have = min(e, k - t0)
    if have < 0:
        have = 0
    counted = min(have, fresh)
    bad = _affine(buf[:counted], z[t0:t0 + counted], a, c)
    _affine(buf[counted:have], z[t0 + counted:t0 + have], a, c)
    _fill(buf[have:e], np.inf)
    return bad


@_jit
def _min4(dst, p, q, r, s):
    """``dst = min(p, q, r, s)`` element-wise (four shifted views of one buffer)."""
    for i in range(dst.shape[0]):
        a0 = p[i]
        a1 = q[i]
        a2 = r[i]
        a3 = s[i]
        u = a0 if a0 < a1 else a1
        v = a2 if a2 < a3 else a3
        dst[i] = u if u < v else v


@_jit
def _min4_store(dst, p, q, r, s, mode):
    """``min(p, q, r, s)`` written into ``dst`` as ``mode`` says (see :func:`window`)."""
    m = dst.shape[0]
    if mode == MIN:
        for i in range(m):
            a0 = p[i]
            a1 = q[i]
            a2 = r[i]
            a3 = s[i]
            u = a0 if a0 < a1 else a1
            v = a2 if a2 < a3 else a3
            dst[i] = u if u < v else v
    elif mode == MIN_ACC:
        for i in range(m):
            a0 = p[i]
            a1 = q[i]
            a2 = r[i]
            a3 = s[i]
            u = a0 if a0 < a1 else a1
            v = a2 if a2 < a3 else a3
            u = u if u < v else v
            o = dst[i]
            dst[i] = o if o < u else u
    elif mode == MAX:
        for i in range(m):
            a0 = p[i]
            a1 = q[i]
            a2 = r[i]
            a3 = s[i]
            u = a0 if a0 < a1 else a1
            v = a2 if a2 < a3 else a3
            dst[i] = -(u if u < v else v)
    else:
        for i in range(m):
            a0 = p[i]
            a1 = q[i]
            a2 = r[i]
            a3 = s[i]
            u = a0 if a0 < a1 else a1
            v = a2 if a2 < a3 else a3
            u = -(u if u < v else v)
            o = dst[i]
            dst[i] = o if o > u else u


@_jit
def _window_small(z, k, w, a, c, out, mode):
    """Windows of ``w <= _SMALL`` samples: base-4 doubling in tiles of ``_TILE`` outputs.

    With ``W_L(t)`` the minimum of ``h`` over ``[t, t + L - 1]``, one vectorised loop gives
    ``W_4L(t) = min(W_L(t), W_L(t + L), W_L(t + 2L), W_L(t + 3L))``; once ``4L > w`` the window
    is covered by the four windows of length ``L`` at ``0, min(L, w-L), min(2L, w-L), w - L``
    (overlaps change no minimum), read by the loop that stores the result. ``1 + log4(w)``
    loops over a tile that stays in the L1 cache.
    """
    bad = 0
    e0 = _TILE + w - 1
    d0 = np.empty(e0, np.float64)
    d1 = np.empty(e0, np.float64)
    for t0 in range(0, k, _TILE):
        m = min(_TILE, k - t0)
        bad += _load_counted(d0, z, t0, e0, k, a, c, m)
        cur, oth = d0, d1
        e = e0  # entries of cur that hold a whole window of length L
        L = 1
        while 4 * L <= w:
            e -= 3 * L
            _min4(oth[:e], cur[:e], cur[L:L + e], cur[2 * L:2 * L + e], cur[3 * L:3 * L + e])
            cur, oth = oth, cur
            L *= 4
        o1 = min(L, w - L)
        o2 = min(2 * L, w - L)
        o3 = w - L
        _min4_store(out[t0:t0 + m], cur[:m], cur[o1:o1 + m], cur[o2:o2 + m], cur[o3:o3 + m],
                    mode)
    return bad


@_jit
def _vhgw_tile(h, nbt, w, S, S2, o, sign):
    """``nbt`` blocks of van Herk / Gil-Werman, outputs times ``sign`` into ``o``.

    ``S`` holds the suffix minima of the tile's block 0, ``h`` the values of blocks
    ``1 .. nbt``. For ``t = jw + r`` the window minimum is ``min(S_j[r], min(h_{j+1}[:r]))``:
    one loop per block runs that prefix chain and, from the block's other end, the suffix chain
    of block ``j + 1``. Returns the buffers ``(S, S2)`` with ``S`` the suffix minima of block
    ``nbt`` (the next tile's block 0).
    """
    for j in range(nbt):
        hn = h[j * w:(j + 1) * w]
        hr = hn[::-1]
        ob = o[j * w:(j + 1) * w]
        S2r = S2[::-1]
        ob[0] = sign * S[0]
        p = np.inf
        s = np.inf
        for r in range(w - 1):
            v = hn[r]
            p = v if v < p else p
            u = S[r + 1]
            ob[r + 1] = sign * (u if u < p else p)
            q = hr[r]
            s = q if q < s else s
            S2r[r] = s
        q = hn[0]
        S2[0] = q if q < s else s
        S, S2 = S2, S
    return S, S2


@_jit
def _vhgw_tile_acc(h, nbt, w, S, S2, o, negate):
    """:func:`_vhgw_tile` for the accumulating modes: ``o = min(o, window minima)``, or with
    ``negate`` ``o = max(o, -window minima)``, in the same loop (no pass of its own)."""
    for j in range(nbt):
        hn = h[j * w:(j + 1) * w]
        hr = hn[::-1]
        ob = o[j * w:(j + 1) * w]
        S2r = S2[::-1]
        p = np.inf
        s = np.inf
        for r in range(w):
            u = S[r]  # output r: min(S_j[r], prefix of block j + 1 up to r - 1)
            m = u if u < p else p
            x = ob[r]
            if negate:
                m = -m
                ob[r] = x if x > m else m
            else:
                ob[r] = x if x < m else m
            v = hn[r]
            p = v if v < p else p
            q = hr[r]
            s = q if q < s else s
            S2r[r] = s
        S, S2 = S2, S
    return S, S2


@_jit
def _window_vhgw(z, k, w, a, c, out, mode):
    """Windows of ``w > _SMALL`` samples: van Herk / Gil-Werman, streaming over tiles.

    Blocks of ``w`` samples; the tiles hold whole blocks. The values of ``h`` for a tile are
    computed into a buffer first (a vectorised loop, which also counts NaN values); the
    scalar loops of :func:`_vhgw_tile` then read only that buffer. Only the last tile (when
    it is not whole) goes through a buffer of outputs.
    """
    nbt = max(1, _TILE_VHGW // w)
    T = nbt * w
    h = np.empty(T, np.float64)
    ob = np.empty(T, np.float64)
    S = np.empty(w, np.float64)
    S2 = np.empty(w, np.float64)
    bad = _load(h[:w], z, 0, w, k, a, c)
    hr = h[:w][::-1]
    Sr = S[::-1]
    s = np.inf
    for i in range(w):
        v = hr[i]
        s = v if v < s else s
        Sr[i] = s
    for t0 in range(0, k, T):
        m = min(T, k - t0)
        bad += _load(h, z, t0 + w, T, k, a, c)
        if m < T:  # the last tile, not whole
            S, S2 = _vhgw_tile(h, nbt, w, S, S2, ob, 1.0)
            _store(out[t0:t0 + m], ob[:m], mode)
        elif mode == MIN or mode == MAX:
            S, S2 = _vhgw_tile(h, nbt, w, S, S2, out[t0:t0 + T], -1.0 if mode == MAX else 1.0)
        else:
            S, S2 = _vhgw_tile_acc(h, nbt, w, S, S2, out[t0:t0 + T], mode == MAX_ACC)
    return bad


@_jit
def window(src, a, c, lo, hi, out, mode):
    """Forward sliding minimum of ``h = src * a + c`` over ``[t + lo, t + hi]`` into ``out``.

    ``mode``: ``MIN`` writes the minima, ``MIN_ACC`` their minimum with ``out``; ``MAX`` and
    ``MAX_ACC`` the same for the maxima, given the *negated* source (``-a, -c``): they store
    ``-min``. Windows are truncated at the end of the trace; empty ones (``t + lo >= n``) give
    ``+inf`` (``MIN``) or ``-inf`` (``MAX``), and leave ``out`` as it is with ``*_ACC``.
    Needs ``0 <= lo <= hi``. Returns the number of NaN values of ``h`` read (samples
    ``lo ..`` of ``src``: the caller checks ``src[:lo]`` if it must).
    """
    n = src.shape[0]
    if lo >= n:
        if mode == MIN:
            _fill(out, np.inf)
        elif mode == MAX:
            _fill(out, -np.inf)
        return 0
    k = n - lo
    w = min(hi, n - 1) - lo + 1
    z = src[lo:]
    if mode == MIN:
        _fill(out[k:], np.inf)
    elif mode == MAX:
        _fill(out[k:], -np.inf)
    if w <= _SMALL:
        return _window_small(z, k, w, a, c, out, mode)
    return _window_vhgw(z, k, w, a, c, out, mode)


@_jit
def affine(src, a, c, out):
    """``out = src * a + c``; returns the NaN count."""
    return _affine(out, src, a, c)


@_jit
def nan_count(src, a, c, lo, hi):
    """NaN values of ``src[lo:hi] * a + c``."""
    bad = 0
    for r in range(lo, hi):
        v = src[r] * a + c
        bad += v != v
    return bad


# --------------------------------------------------------------------------------------------
# Fused kernels: two windows (or the Until's windows and chain) per tile, one write of the output

#: Outputs per tile of the pair of windows (its buffers stay in the L1 cache).
_TILE_F = 1024
#: Outputs per tile of the Until (measured about 5% faster than 1024: fewer tiles to start).
_TILE_U = 2048
#: In the fused kernels, windows up to this length use the doubling (no state between tiles);
#: longer ones van Herk / Gil-Werman.
_SMALL_F = 48


@_jit
def _min2(dst, p, q):
    for i in range(dst.shape[0]):
        u = p[i]
        v = q[i]
        dst[i] = u if u < v else v


@_jit
def _wlen(n, lo, hi):
    """The length of the window ``[t + lo, t + hi]`` capped at the trace (1 when empty: the
    tile loads pad with ``+inf``, so an empty window gives ``+inf``)."""
    if lo >= n:
        return 1
    return min(hi, n - 1) - lo + 1


@_jit
def _hlen(w, T):
    """Size of a tile buffer of source values for a window of ``w`` samples, ``T`` outputs."""
    return (T // w + 2) * w


@_jit
def _stages(h, t1, t2, m, w):
    """The doubling without its last step: ``(W, d)`` with ``min(h[i : i + w]) =
    min(W[i], W[i + d])`` for ``i < m`` (``h`` holds ``m + w - 1`` values and is not
    written; ``W`` is ``h``, ``t1`` or ``t2``). Base-4 steps, then one base-2 step if it
    fits; the consumer takes the minimum of the two overlapping windows ``[0, L)`` and
    ``[w - L, w)`` in its own loop."""
    e = m + w - 1
    cur = h
    k = 0
    L = 1
    while 4 * L <= w:
        e -= 3 * L
        nxt = t1 if k % 2 == 0 else t2
        _min4(nxt[:e], cur[:e], cur[L:L + e], cur[2 * L:2 * L + e], cur[3 * L:3 * L + e])
        cur = nxt
        k += 1
        L *= 4
    if 2 * L <= w:
        e -= L
        nxt = t1 if k % 2 == 0 else t2
        _min2(nxt[:e], cur[:e], cur[L:L + e])
        cur = nxt
        L *= 2
    return cur, w - L


@_jit
def _tile_load(v, a, c, lo, w, t0, m, n, hbuf):
    """Load into ``hbuf`` the values of ``h = v * a + c`` that the windows
    ``[t + lo, t + lo + w)``, ``t = t0 + i``, ``i < m``, read (``+inf`` past the trace; whole
    blocks for van Herk / Gil-Werman); returns their NaN count (tiles overlap, so some
    samples are counted twice)."""
    if w <= _SMALL_F:
        e = m + w - 1
    else:
        e = ((m + w - 1) // w + 1) * w
    return _load(hbuf[:e], v, t0 + lo, e, n, a, c)


@_jit
def _tile_min(hbuf, m, w, t1, t2, dst):
    """The window minima of a tile loaded by :func:`_tile_load`, as ``(W, d)``: the minimum
    of ``hbuf[i : i + w]`` is ``min(W[i], W[i + d])``. No state between tiles: windows up to
    :data:`_SMALL_F` by :func:`_stages`, longer ones by van Herk / Gil-Werman over the tile
    (the suffix minima of its first block computed here)."""
    if w <= _SMALL_F:
        return _stages(hbuf, t1, t2, m, w)
    nb = (m + w - 1) // w
    S = t1[:w]
    hr = hbuf[:w][::-1]
    Sr = S[::-1]
    s = np.inf
    for i in range(w):
        q = hr[i]
        s = q if q < s else s
        Sr[i] = s
    _vhgw_tile(hbuf[w:], nb, w, S, t2[:w], dst, 1.0)
    return dst, 0


@_jit
def _tile_src(v, a, c, lo, w, t0, m, n, hbuf, t1, t2, dst):
    """:func:`_tile_load` then :func:`_tile_min`: ``(bad, W, d)``."""
    bad = _tile_load(v, a, c, lo, w, t0, m, n, hbuf)
    W, d = _tile_min(hbuf, m, w, t1, t2, dst)
    return bad, W, d


@_jit
def _lazy_fix(o, h, g, w, neg, k1, k2, k3, k4, k5):
    """``o[i] = min(o[i], -min(h[i : i + w]))`` (``o`` and the result negated with ``neg``)
    wherever the check of :func:`_lazy_max` (on ``g``) does not decide: a direct loop over
    the window."""
    for i in range(o.shape[0]):
        x = -o[i] if neg else o[i]
        u = _min6(g[i], g[i + k1], g[i + k2], g[i + k3], g[i + k4], g[i + k5])
        if u > -x:
            mn = np.inf
            for j in range(i, i + w):
                q = h[j]
                mn = q if q < mn else mn
            f = -mn
            x = x if x < f else f
            o[i] = -x if neg else x


@_jit
def _min6(a, b, c, d, e, f):
    u = a if a < b else b
    v = c if c < d else d
    z = e if e < f else f
    u = u if u < v else v
    return u if u < z else z


@_jit
def _lazy_count(o, h0, h1, h2, h3, h4, h5, neg):
    """How many ``i`` have ``min(h0[i], ..., h5[i]) > -o[i]`` (``o`` negated with ``neg``):
    the windows where ``min(o, max(-h))`` may differ from ``o``. Elsewhere one of the six
    values of ``-h`` is ``>= o[i]``, so the window's maximum is too."""
    c = 0
    sg = 1.0 if neg else -1.0
    for i in range(o.shape[0]):
        u = _min6(h0[i], h1[i], h2[i], h3[i], h4[i], h5[i])
        c += u > sg * o[i]
    return c


@_jit
def _lazy_max(o, h, m, w, t1, t2, dst, neg):
    """``o = min(o, -W)``, ``W`` the window minima of the loaded tile ``h`` (``o`` negated
    before and after with ``neg``), ``m`` outputs.

    Lazy: the maximum of ``-h`` over a window is at least the maximum over any of its
    samples, so where that already reaches ``o[i]`` the window cannot change ``o[i]``. The
    check (:func:`_lazy_count`) reads six samples spread over the window. The windows it
    does not decide are computed one by one when they are few (:func:`_lazy_fix`), else all
    of them (:func:`_tile_min`). Either way the values are those of the whole window."""
    if w < 8:
        W, d = _tile_min(h, m, w, t1, t2, dst)
        _max_into(o, W[:m], W[d:d + m], neg)
        return
    g = h
    k1, k2, k3, k4 = (w - 1) // 5, 2 * (w - 1) // 5, 3 * (w - 1) // 5, 4 * (w - 1) // 5
    k5 = w - 1
    total = _lazy_count(o, g[:m], g[k1:k1 + m], g[k2:k2 + m], g[k3:k3 + m], g[k4:k4 + m],
                        g[k5:k5 + m], neg)
    if total == 0:
        return
    if total * w > 2 * m:
        W, d = _tile_min(h, m, w, t1, t2, dst)
        _max_into(o, W[:m], W[d:d + m], neg)
        return
    _lazy_fix(o, h, g, w, neg, k1, k2, k3, k4, k5)


@_jit
def _max_into(o, W0, W1, neg):
    """``o = min(o, -min(W0, W1))`` (``o`` negated before and after with ``neg``)."""
    if neg:
        for i in range(o.shape[0]):
            x = W0[i]
            y = W1[i]
            f = x if x < y else y
            q = o[i]
            o[i] = q if q > f else f
    else:
        for i in range(o.shape[0]):
            x = W0[i]
            y = W1[i]
            f = -(x if x < y else y)
            q = o[i]
            o[i] = q if q < f else f


@_jit
def _combine(o, has_prev, A0, A1, sA, B0, B1, sB, neg):
    """``o[i] = R`` (``-R`` with ``neg``), ``R = min(o', sA min(A0[i], A1[i]),
    sB min(B0[i], B1[i]))``, ``o' = o[i]`` (``-o[i]`` with ``neg``) only when ``has_prev``.
    ``s * x`` with ``s = +-1`` is ``x`` or ``-x`` bit for bit. (Shifted reads are views, not
    ``A[i + d]``: an index numba cannot prove non-negative is not vectorised.)"""
    m = o.shape[0]
    if neg and has_prev:
        for i in range(m):
            x = A0[i]
            y = A1[i]
            u = sA * (x if x < y else y)
            x = B0[i]
            y = B1[i]
            v = sB * (x if x < y else y)
            r = u if u < v else v
            q = -o[i]
            o[i] = -(q if q < r else r)
    elif neg:
        for i in range(m):
            x = A0[i]
            y = A1[i]
            u = sA * (x if x < y else y)
            x = B0[i]
            y = B1[i]
            v = sB * (x if x < y else y)
            o[i] = -(u if u < v else v)
    elif has_prev:
        for i in range(m):
            x = A0[i]
            y = A1[i]
            u = sA * (x if x < y else y)
            x = B0[i]
            y = B1[i]
            v = sB * (x if x < y else y)
            r = u if u < v else v
            q = o[i]
            o[i] = q if q < r else r
    else:
        for i in range(m):
            x = A0[i]
            y = A1[i]
            u = sA * (x if x < y else y)
            x = B0[i]
            y = B1[i]
            v = sB * (x if x < y else y)
            o[i] = u if u < v else v


@_jit
def _combine1(o, has_prev, B0, B1, sB, neg):
    """:func:`_combine` with one operand: ``o[i] = R`` (``-R`` with ``neg``),
    ``R = min(o', sB min(B0[i], B1[i]))``."""
    m = o.shape[0]
    if neg and has_prev:
        for i in range(m):
            x = B0[i]
            y = B1[i]
            v = sB * (x if x < y else y)
            q = -o[i]
            o[i] = -(q if q < v else v)
    elif neg:
        for i in range(m):
            x = B0[i]
            y = B1[i]
            o[i] = -(sB * (x if x < y else y))
    elif has_prev:
        for i in range(m):
            x = B0[i]
            y = B1[i]
            v = sB * (x if x < y else y)
            q = o[i]
            o[i] = q if q < v else v
    else:
        for i in range(m):
            x = B0[i]
            y = B1[i]
            o[i] = sB * (x if x < y else y)


@_jit
def window_pair(vA, aA, cA, loA, hiA, sA, vB, aB, cB, loB, hiB, sB, out, has_prev, neg):
    """Two windows and their minimum in one sweep over tiles: ``out = R`` (``-R`` with
    ``neg``), ``R = min(out', sA WA, sB WB)`` (``out'`` = ``out``, negated with ``neg``,
    only when ``has_prev``), ``WA`` the forward sliding minimum of ``vA * aA + cA`` over
    ``[t + loA, t + hiA]`` (``+inf`` when empty), ``WB`` the same for B, ``sA, sB = +-1``.

    An ``&`` of ``G[a,b] p`` is ``s = 1`` with the source of ``p``, of ``F[a,b] p`` is
    ``s = -1`` with the source negated (``max h = -min(-h)``); an ``|`` is the negated ``&``
    of the negated operands (``neg``). The longer window, when longer than
    :data:`_SMALL_F`, streams as in :func:`window` (tiles of whole blocks, state carried);
    the other is computed per tile (:func:`_tile_src`). Returns the NaN count of the
    sources over ``[lo, n)`` (the caller checks the samples before ``lo``).
    """
    n = out.shape[0]
    wA = _wlen(n, loA, hiA)
    wB = _wlen(n, loB, hiB)
    lazy = (sA < 0.0) != (sB < 0.0)  # a maximum, A, against a minimum: see _lazy_max
    if (sA > 0.0) if lazy else (wA > wB):
        vA, aA, cA, loA, wA, sA, vB, aB, cB, loB, wB, sB = (
            vB, aB, cB, loB, wB, sB, vA, aA, cA, loA, wA, sA)
    stream = wB > _SMALL_F
    T = max(1, _TILE_F // wB) * wB if stream else _TILE_F
    hA = np.empty(max(_hlen(wA, T), T + wA), np.float64)
    a1 = np.empty(T + wA, np.float64)
    a2 = np.empty(T + wA, np.float64)
    dA = np.empty(T + wA, np.float64)
    hB = np.empty(max(_hlen(wB, T), T + wB), np.float64)
    b1 = np.empty(T + wB, np.float64)
    b2 = np.empty(T + wB, np.float64)
    dB = np.empty(T + wB, np.float64)
    bad = 0
    S = b1[:wB]
    S2 = b2[:wB]
    if stream:  # the suffix minima of block 0 (as _window_vhgw)
        bad += _load(hB[:wB], vB, loB, wB, n, aB, cB)
        hr = hB[:wB][::-1]
        Sr = S[::-1]
        s = np.inf
        for i in range(wB):
            q = hr[i]
            s = q if q < s else s
            Sr[i] = s
    for t0 in range(0, n, T):
        m = min(T, n - t0)
        o = out[t0:t0 + m]
        direct = False  # B written into o by the window's own loop
        if stream:
            bad += _load(hB[:T], vB, loB + t0 + wB, T, n, aB, cB)
            direct = lazy and not has_prev and m == T
            if direct:
                S, S2 = _vhgw_tile(hB, T // wB, wB, S, S2, o, -sB if neg else sB)
            else:
                S, S2 = _vhgw_tile(hB, T // wB, wB, S, S2, dB, 1.0)
            WB = dB
            db = 0
        else:
            bB, WB, db = _tile_src(vB, aB, cB, loB, wB, t0, m, n, hB, b1, b2, dB)
            bad += bB
        if lazy:
            bad += _tile_load(vA, aA, cA, loA, wA, t0, m, n, hA)
            if not direct:
                _combine1(o, has_prev, WB[:m], WB[db:db + m], sB, neg)
            _lazy_max(o, hA, m, wA, a1, a2, dA, neg)
        else:
            bA, WA, da = _tile_src(vA, aA, cA, loA, wA, t0, m, n, hA, a1, a2, dA)
            bad += bA
            _combine(o, has_prev, WA[:m], WA[da:da + m], sA, WB[:m], WB[db:db + m], sB, neg)
    return bad




# --------------------------------------------------------------------------------------------
# The Until: one sweep over tiles from the end of the trace
#
# Indices in these loops are unsigned (``uint64``): numba wraps a signed index that may be
# negative (``A[i + d]``, or ``A[j]`` in a loop that counts down) with a select per access,
# which keeps LLVM from vectorising the loop (or, in the chain, doubles its instructions);
# an unsigned index has no such check. A shifted read is then ``A[i + d]`` of one array
# rather than a view per shift, so a loop reads few distinct arrays (LLVM gives up on
# vectorising when it needs more than 8 run-time alias checks).

_U1 = uint64(1)
_U2 = uint64(2)
_U3 = uint64(3)
_U4 = uint64(4)


def _prefetch_py(arr, idx):
    """:func:`_prefetch` uncompiled (``NUMBA_DISABLE_JIT=1``): nothing to do."""


@intrinsic
def _prefetch(typingctx, arr, idx):
    """Prefetch the cache line of ``arr[idx]`` for reading (``llvm.prefetch``; no bounds
    check: a prefetch of an address outside the array does nothing)."""
    sig = types.void(arr, idx)

    def codegen(context, builder, signature, args):
        ary = context.make_array(signature.args[0])(context, builder, args[0])
        i8p = ir.IntType(8).as_pointer()
        ptr = builder.bitcast(builder.gep(ary.data, [args[1]]), i8p)
        i32 = ir.IntType(32)
        fnty = ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.prefetch.p0i8")
        builder.call(fn, [ptr, i32(0), i32(3), i32(1)])  # read, keep in all levels, data
        return context.get_dummy_value()

    return sig, codegen


@_jit
def _prefetch_probe(arr):
    _prefetch(arr, uint64(0))


def _prefetch_lowers() -> bool:
    """Whether this numba and LLVM compile :func:`_prefetch`. The intrinsic names an LLVM
    function by hand (``llvm.prefetch.p0i8``, which LLVM's auto-upgrade maps to the
    opaque-pointer ``p0`` form); checked on numba 0.68 only. Elsewhere a failure to compile
    it would break every Until: the prefetch is a hint, so it is dropped instead."""
    try:
        _prefetch_probe(np.zeros(1))
    except Exception:  # numba's lowering errors have no common base beyond Exception
        return False
    return True


if getattr(numba_config, "DISABLE_JIT", False) or not _prefetch_lowers():
    # an intrinsic cannot run uncompiled; nor where it does not lower: the no-op stands in
    _prefetch = _jit(_prefetch_py)  # type: ignore[assignment]


@_jit
def _load4(H, H4, src, a, c, e, have, pad, is_min):
    """``H[i] = h(src[i])`` (``h = src * a + c``) for ``i < have``, ``pad`` up to ``e``, and
    ``H4[i]`` the minimum (``is_min``) or maximum of ``H[i : i + 4]`` for ``i < e - 3``, in
    one pass; returns the NaN count of ``H[:have]``.

    ``h`` is monotone (non-decreasing for ``a >= 0``, else non-increasing: each of its two
    roundings is), so the extremum of four values of ``h`` is ``h`` of the extremum of the
    four samples, computed from the samples in the same loop. (With a NaN sample the count
    is not zero and the caller discards everything.)"""
    k = min(have, e) - 3
    if k < 0:
        k = 0
    bad = 0
    if (a >= 0.0) == is_min:  # the minimum of four values of h is h(min of the samples)
        for i in range(uint64(k)):
            a0 = src[i]
            a1 = src[i + _U1]
            a2 = src[i + _U2]
            a3 = src[i + _U3]
            v = a0 * a + c
            H[i] = v
            bad += v != v
            u = a0 if a0 < a1 else a1
            w = a2 if a2 < a3 else a3
            u = u if u < w else w
            H4[i] = u * a + c
    else:
        for i in range(uint64(k)):
            a0 = src[i]
            a1 = src[i + _U1]
            a2 = src[i + _U2]
            a3 = src[i + _U3]
            v = a0 * a + c
            H[i] = v
            bad += v != v
            u = a0 if a0 > a1 else a1
            w = a2 if a2 > a3 else a3
            u = u if u > w else w
            H4[i] = u * a + c
    for i in range(k, min(have, e)):
        v = src[i] * a + c
        H[i] = v
        bad += v != v
    for i in range(max(have, 0), e):
        H[i] = pad
    for i in range(k, e - 3):  # the last few, from H (they read the padding)
        a0 = H[i]
        a1 = H[i + 1]
        a2 = H[i + 2]
        a3 = H[i + 3]
        if is_min:
            u = a0 if a0 < a1 else a1
            w = a2 if a2 < a3 else a3
            H4[i] = u if u < w else w
        else:
            u = a0 if a0 > a1 else a1
            w = a2 if a2 > a3 else a3
            H4[i] = u if u > w else w
    return bad


@_jit
def _load1(H, src, a, c, e, have, pad):
    """``H[i] = h(src[i])`` for ``i < have``, ``pad`` up to ``e``; returns the NaN count."""
    have = max(0, min(have, e))
    bad = _affine(H[:have], src[:have], a, c)
    _fill(H[have:e], pad)
    return bad


@_jit
def _run(P, R, u, U, lo, hi):
    """``U[i] = u = min(R[i], max(P[i], u))`` for ``i`` from ``hi - 1`` down to ``lo``;
    returns the last ``u``. (``u if u > v else v`` is ``max`` with its memory operand
    second, which x86 folds into the instruction.)"""
    i = uint64(hi)
    lo = uint64(lo)
    while i > lo:
        i -= _U1
        u = u if u > P[i] else P[i]
        u = u if u < R[i] else R[i]
        U[i] = u
    return u


@_jit
def _rerun(P, R, c, U, lo, hi):
    """:func:`_run` from ``c`` over ``[lo, hi)``, first run from ``-inf``, until it meets the
    value stored (from there on both agree); returns the true ``U[lo]``."""
    i = uint64(hi)
    lo = uint64(lo)
    while i > lo:
        i -= _U1
        c = c if c > P[i] else P[i]
        c = c if c < R[i] else R[i]
        if c == U[i]:
            return U[lo]
        U[i] = c
    return c


@_jit
def _chain(P, R, live, u, U, zx, bx, zy, by):
    """The unbounded Until backwards over one tile: ``U[i] = min(R[i], max(P[i], U[i + 1]))``
    for ``i < live``, from ``U[live] = u`` (``P`` = ``r2``, ``R`` = ``r1``); returns ``U[0]``.

    Four chains at once, for the latency of ``max`` then ``min``: the top quarter starts
    from ``u``, the others from ``-inf``; each of those is then run again from the true
    value above it until it meets the value already stored (from there on the two agree:
    same recurrence, same value), usually after a few samples (a sample where
    ``r2 >= r1`` sets ``U = r1`` whatever came before). The loop also prefetches the next
    tile's samples, ``zx[bx:]`` and ``zy[by:]`` (four of each per step, the tile's length in
    all), so that the next tile's loads find them in the cache.
    """
    q = live // 4
    if q < 32:
        return _run(P, R, u, U, 0, live)
    u3 = _run(P, R, u, U, 4 * q, live)
    uq = uint64(q)
    q2 = uq + uq
    q3 = q2 + uq
    bx = uint64(bx)
    by = uint64(by)
    u2 = -np.inf
    u1 = -np.inf
    u0 = -np.inf
    j = uq
    while j > 0:
        j -= _U1
        _prefetch(zx, bx + _U4 * j)
        _prefetch(zy, by + _U4 * j)
        k = j + q3
        u3 = u3 if u3 > P[k] else P[k]
        u3 = u3 if u3 < R[k] else R[k]
        U[k] = u3
        k = j + q2
        u2 = u2 if u2 > P[k] else P[k]
        u2 = u2 if u2 < R[k] else R[k]
        U[k] = u2
        k = j + uq
        u1 = u1 if u1 > P[k] else P[k]
        u1 = u1 if u1 < R[k] else R[k]
        U[k] = u1
        u0 = u0 if u0 > P[j] else P[j]
        u0 = u0 if u0 < R[j] else R[j]
        U[j] = u0
    c = U[3 * q]
    for k in range(2, -1, -1):  # the true values, from the top quarter down
        c = _rerun(P, R, c, U, k * q, (k + 1) * q)
    return c


@_jit
def _until_out(o, W, o1, o2, U, Q, k1, k2, live):
    """``o[i] = min(W[i], W[i + o1], W[i + o2], U[i])`` for ``i < live`` (the window of
    ``r1``, as three overlapping windows of the doubling, and the chain); returns how many
    ``i`` have ``max(Q[i], Q[i + k1], Q[i + k2]) < o[i]`` (the windows of ``r2`` the lazy
    check does not decide)."""
    o1 = uint64(o1)
    o2 = uint64(o2)
    k1 = uint64(k1)
    k2 = uint64(k2)
    c = 0
    for i in range(uint64(live)):
        a0 = W[i]
        a1 = W[i + o1]
        a2 = W[i + o2]
        x = a0 if a0 < a1 else a1
        g = x if x < a2 else a2
        x = U[i]
        r = g if g < x else x
        o[i] = r
        a0 = Q[i]
        a1 = Q[i + k1]
        a2 = Q[i + k2]
        x = a0 if a0 > a1 else a1
        x = x if x > a2 else a2
        c += x < r
    return c


@_jit
def _until_out4(o, W, o1, o2, o3, U, Q, k1, k2, live):
    """:func:`_until_out` with ``G`` as four overlapping windows (``3L < w < 4L``)."""
    o1 = uint64(o1)
    o2 = uint64(o2)
    o3 = uint64(o3)
    k1 = uint64(k1)
    k2 = uint64(k2)
    c = 0
    for i in range(uint64(live)):
        a0 = W[i]
        a1 = W[i + o1]
        a2 = W[i + o2]
        a3 = W[i + o3]
        x = a0 if a0 < a1 else a1
        y = a2 if a2 < a3 else a3
        g = x if x < y else y
        x = U[i]
        r = g if g < x else x
        o[i] = r
        a0 = Q[i]
        a1 = Q[i + k1]
        a2 = Q[i + k2]
        x = a0 if a0 > a1 else a1
        x = x if x > a2 else a2
        c += x < r
    return c


@_jit
def _until_fix(o, P, Q, w, k1, k2):
    """``o[i] = min(o[i], max(P[i : i + w]))`` where the check of :func:`_until_out` does
    not decide (a direct loop over the window)."""
    for i in range(o.shape[0]):
        x = o[i]
        a0 = Q[i]
        a1 = Q[i + k1]
        a2 = Q[i + k2]
        p = a0 if a0 > a1 else a1
        p = p if p > a2 else a2
        if p < x:
            mx = -np.inf
            for j in range(i, i + w):
                v = P[j]
                mx = v if v > mx else mx
            o[i] = x if x < mx else mx


@_jit
def _entries(m, w):
    """Source values a tile of ``m`` outputs loads for a window of ``w`` samples (whole
    blocks for van Herk / Gil-Werman)."""
    if w <= _SMALL_F:
        return m + w - 1
    return ((m + w - 1) // w + 1) * w


@_jit
def until_fused(x1, a1, c1, x2, a2, c2, a, b, left, out):
    """``r1 U[a,b] r2`` into ``out`` (``r1 = x1 * a1 + c1``, ``r2 = x2 * a2 + c2``, needs
    ``a < n``): ``min(G[0,a] r1 (t)`` (when ``left``: the standard Until with ``a > 0``),
    ``F[a,b] r2 (t), U(t + a))``, ``U`` the unbounded Until (see the module doc), in one
    sweep over tiles from the end of the trace. Per tile:

    1. one pass over each signal (:func:`_load4`): ``P = r2`` on ``[t + a, t + b]`` with
       ``Q`` its maxima of four, ``R = r1`` on ``[t, t + a]`` with its minima of four (the
       first step of the doubling of ``G[0,a]``; further steps when ``a >= 15``, van Herk /
       Gil-Werman over the tile when ``a >= 48``);
    2. the chain of ``U`` (:func:`_chain`), which also prefetches the next tile's samples;
    3. one write of the output (:func:`_until_out`): the minimum of ``G`` and ``U``, with
       the lazy check of ``F`` (12 samples of the window, its first 8 and its last 4, read
       as 3 maxima of four); the windows it does not decide are computed
       exactly (:func:`_until_fix`, or the whole tile when they are many).

    Returns the NaN count of ``r2`` over ``[a, n)`` and of ``r1`` over ``[0, n)`` (``left``)
    or ``[a, n)``."""
    n = out.shape[0]
    T = _TILE_U
    wF = _wlen(n, a, b)
    wG = a + 1 if left else 1
    eF = _entries(T, wF)
    P = np.empty(eF, np.float64)
    Q = np.empty(eF, np.float64)
    sF = np.empty(eF, np.float64)
    f1 = np.empty(T + wF, np.float64)
    f2 = np.empty(T + wF, np.float64)
    dF = np.empty(T + wF, np.float64)
    R = np.empty(max(_entries(T, wG), T + a), np.float64)
    g1 = np.empty(T + wG + 4, np.float64)
    g2 = np.empty(T + wG + 4, np.float64)
    dG = np.empty(T + wG + 4, np.float64)
    Ub = np.empty(T, np.float64)
    near = wF >= 8  # else F is computed whole
    k1, k2 = (4, wF - 4) if near else (0, 0)  # Q: samples 0-7 and the last 4
    W = R  # G = min(W[i], W[i + o1], W[i + o2], W[i + o3]); R itself without G (o = 0)
    o1 = o2 = o3 = 0
    u = -np.inf
    bad = 0
    for ti in range((n - 1) // T, -1, -1):
        t0 = ti * T
        m = min(T, n - t0)
        live = max(0, min(m, n - a - t0))  # outputs with t + a < n
        e = _entries(m, wF)
        s2 = min(t0 + a, n)
        if near:
            bad += _load4(P, Q, x2[s2:], a2, c2, e, n - s2, -np.inf, False)
        else:
            bad += _load1(P, x2[s2:], a2, c2, e, n - s2, -np.inf)
        if left:
            eg = _entries(m, wG)
            if wG > _SMALL_F:
                bad += _load1(R, x1[t0:], a1, c1, eg, n - t0, np.inf)
                W, d = _tile_min(R, m, wG, g1, g2, dG)
                o1 = o2 = o3 = d
            elif wG < 4:
                bad += _load1(R, x1[t0:], a1, c1, eg, n - t0, np.inf)
                W = R
                o1 = min(1, wG - 1)
                o2 = min(2, wG - 1)
                o3 = wG - 1
            else:  # base-4 doubling, its first step in the load
                bad += _load4(R, g1, x1[t0:], a1, c1, eg, n - t0, np.inf, True)
                cur = g1
                ee = m + wG - 4
                k = 1
                L = 4
                while 4 * L <= wG:
                    ee -= 3 * L
                    nxt = g1 if k % 2 == 0 else g2
                    _min4(nxt[:ee], cur[:ee], cur[L:L + ee], cur[2 * L:2 * L + ee],
                          cur[3 * L:3 * L + ee])
                    cur = nxt
                    k += 1
                    L *= 4
                W = cur
                o1 = min(L, wG - L)
                o2 = min(2 * L, wG - L)
                o3 = wG - L
            Rc = R[a:]
        else:
            s1 = min(t0 + a, n)
            bad += _load1(R, x1[s1:], a1, c1, m, n - s1, np.inf)
            Rc = R
        nb = max(t0 - T, 0)  # the next tile
        u = _chain(P, Rc, live, u, Ub, x1, nb, x2, min(nb + a, n - 1))
        o = out[t0:t0 + m]
        _fill(o[live:], -np.inf)
        Qc = Q if near else P  # without the check, any array (F is computed whole)
        if o2 == o1 or o2 == o3:
            cnt = _until_out(o, W, o1, o3, Ub, Qc, k1, k2, live)
        else:
            cnt = _until_out4(o, W, o1, o2, o3, Ub, Qc, k1, k2, live)
        if not near:
            cnt = live
        if cnt == 0:
            continue
        if not near or cnt * wF > 2 * live:  # F over the whole tile
            for i in range(e):
                sF[i] = -P[i]
            WF, df = _tile_min(sF, live, wF, f1, f2, dF)
            _max_into(o[:live], WF[:live], WF[df:df + live], False)
        else:
            _until_fix(o[:live], P, Q, wF, k1, k2)
    return bad
