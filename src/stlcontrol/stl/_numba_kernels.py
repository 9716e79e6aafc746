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

Each window costs about 2.3 cycles per sample, whatever its length: it is bound by the
instructions of those loops, not by memory (the same per-sample time at 10^5 samples, in the
caches, as at 10^6). Measured alternatives that were slower here: one-lane van Herk /
Gil-Werman without tiles with ``h`` computed in the loop, van Herk / Gil-Werman over 4 or 8
interleaved lanes or over rows of 4 samples (numba/LLVM keeps the lanes' chains scalar, and
the extra passes cost more than they save), binary doubling (one more pass per doubling), a
monotone deque (a branch per sample), two or four independent Until chains (the tile loads
they need cost what the shorter chain saves), and two threads (the machine's other core is
rarely free).

Until (standard, ``r1 U[a,b] r2``): with ``U(s) = max_{j>=0} min(r2(s+j), min_{i<=j} r1(s+i))``
(the unbounded Until, truncated at the end of the trace, ``U(s) = min(r1(s), max(r2(s),
U(s+1)))`` backwards), ``U0_c(s) = min(max_{j<=c} r2(s+j), U(s))``: the terms of ``U`` with
``j > c`` are at most ``min_{i<=c} r1(s+i)``, below the term of the ``j <= c`` that reaches the
window's maximum of ``r2``. So ``U[a,b](t) = min(G[0,a] r1 (t), F[a,b] r2 (t), U(t + a))``:
two windows and one backward pass. All values are minima and maxima of the operands' values,
so they equal the numpy path's exactly (as values: the sign of a zero is not specified).
"""

from __future__ import annotations

import numpy as np
from numba import njit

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
# Until


@_jit
def until_back(x1, a1, c1, x2, a2, c2, a, out, count1):
    """``out[t] = min(out[t], U(t + a))`` for ``t + a < n``: the backward pass of the Until.

    ``U(s) = min(r1(s), max(r2(s), U(s+1)))`` with ``U(n) = -inf``, ``r1 = x1 * a1 + c1``,
    ``r2 = x2 * a2 + c2`` computed on the fly (no scratch arrays: numba's large arrays are not
    on huge pages, and first touching their 4 KiB pages costs more than this pass). Returns
    the NaN count of ``r1`` over ``[a, n)`` when ``count1`` (else 0). ``r2`` is never
    counted: the caller's window ``F[a,b] r2`` reads the same samples and counts them, as
    ``G[0,a] r1`` counts ``r1`` when it runs (the count costs a third of this loop). Two
    independent chains over two halves, and tiles of ``r1``, ``r2`` computed first by
    vectorised loops, measured no faster.
    """
    g1 = x1[a:][::-1]
    g2 = x2[a:][::-1]
    o = out[:x1.shape[0] - a][::-1]
    u = -np.inf
    bad = 0
    if count1:
        for i in range(g1.shape[0]):
            v = g2[i] * a2 + c2
            w = g1[i] * a1 + c1
            bad += w != w
            u = v if v > u else u
            u = w if w < u else u
            x = o[i]
            o[i] = x if x < u else u
    else:
        for i in range(g1.shape[0]):
            v = g2[i] * a2 + c2
            w = g1[i] * a1 + c1
            u = v if v > u else u
            u = w if w < u else u
            x = o[i]
            o[i] = x if x < u else u
    return bad
