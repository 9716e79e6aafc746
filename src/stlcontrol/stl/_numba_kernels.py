"""Compiled (numba) kernels of the offline robustness: sliding windows and the bounded Until.

Imported only by :mod:`stlcontrol.stl.kernels`, on the first call that uses them (importing
numba takes a few tenths of a second; compiling these functions a few seconds, once: they are
cached on disk, ``cache=True``). Every function works on float64 arrays; nothing here checks
its arguments (the callers in :mod:`stlcontrol.stl.fast` do).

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

* ``w < _SMALL`` (24): doubling inside tiles of ``_TILE`` samples that stay in the L1 cache
  (``1 + log2(w)`` vectorised loops over the tile, each ``min(d[r], d[r + s])``);
* longer: van Herk / Gil-Werman, streaming over tiles of whole blocks of ``w`` samples: the
  tile's values of ``h`` are computed first (a vectorised loop that also counts NaN values),
  then one scalar loop per block runs two independent chains (the prefix minimum of block
  ``j + 1``, combined with the stored suffix minima of block ``j`` into the outputs, and the
  suffix minima of block ``j + 1`` from its other end): about 10 instructions per sample
  whatever ``w`` is, against ``1 + log2(w)`` whole-array passes for numpy's doubling.

Measured alternatives that were slower here: one-lane van Herk / Gil-Werman without tiles
with ``h`` computed in the loop, a van Herk / Gil-Werman over 8 interleaved lanes (every loop
vectorised, but five passes over each tile), a monotone deque (a branch per sample).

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

#: Windows shorter than this use the doubling in tiles, longer ones van Herk / Gil-Werman.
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
def _min2(dst, x, y):
    for r in range(dst.shape[0]):
        u = x[r]
        v = y[r]
        dst[r] = u if u < v else v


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
def _window_small(z, k, w, a, c, out, mode):
    """Windows of ``w < 2L`` samples: doubling in tiles."""
    bad = 0
    d0 = np.empty(_TILE + w, np.float64)
    d1 = np.empty(_TILE + w, np.float64)
    for t0 in range(0, k, _TILE):
        m = min(_TILE, k - t0)
        e = m + w - 1
        bad += _load(d0, z, t0, e, k, a, c)
        cur, oth = d0, d1
        s = 1
        while 2 * s <= w:
            n2 = e - (2 * s - 1)  # entries whose window of 2s exists in the buffer
            _min2(oth[:n2], cur[:n2], cur[s:s + n2])
            cur, oth = oth, cur
            s *= 2
        d = w - s
        if d:
            _min2(oth[:m], cur[:m], cur[d:d + m])
            cur = oth
        _store(out[t0:t0 + m], cur[:m], mode)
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
def _window_vhgw(z, k, w, a, c, out, mode):
    """Windows of ``w >= _SMALL`` samples: van Herk / Gil-Werman, streaming over tiles.

    Blocks of ``w`` samples; the tiles hold whole blocks. The values of ``h`` for a tile are
    computed into a buffer first (a vectorised loop, which also counts NaN values); the
    scalar loops of :func:`_vhgw_tile` then read only that buffer.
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
    direct = mode == MIN or mode == MAX
    sign = -1.0 if mode == MAX else 1.0
    for t0 in range(0, k, T):
        m = min(T, k - t0)
        bad += _load(h, z, t0 + w, T, k, a, c)
        if direct and m == T:
            S, S2 = _vhgw_tile(h, nbt, w, S, S2, out[t0:t0 + T], sign)
        else:
            S, S2 = _vhgw_tile(h, nbt, w, S, S2, ob, 1.0)
            _store(out[t0:t0 + m], ob[:m], mode)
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
    if w == 1:
        return _window_small(z, k, 1, a, c, out, mode)
    if w < _SMALL:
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
def until_back(x1, a1, c1, x2, a2, c2, a, out):
    """``out[t] = min(out[t], U(t + a))`` for ``t + a < n``: the backward pass of the Until.

    ``U(s) = min(r1(s), max(r2(s), U(s+1)))`` with ``U(n) = -inf``, ``r1 = x1 * a1 + c1``,
    ``r2 = x2 * a2 + c2`` computed on the fly (no scratch arrays: numba's large arrays are not
    on huge pages, and first touching their 4 KiB pages costs more than this pass). Returns
    the NaN count of ``r1`` and ``r2`` over ``[a, n)``. (Two independent chains over two
    halves, the first started ``b - a`` samples late, measured no faster: the loop is bound
    by its instructions, not by the chain's latency.)
    """
    g1 = x1[a:][::-1]
    g2 = x2[a:][::-1]
    o = out[:x1.shape[0] - a][::-1]
    u = -np.inf
    bad = 0
    for i in range(g1.shape[0]):
        v = g2[i] * a2 + c2
        w = g1[i] * a1 + c1
        bad += (v != v) + (w != w)
        u = v if v > u else u
        u = w if w < u else u
        x = o[i]
        o[i] = x if x < u else u
    return bad
