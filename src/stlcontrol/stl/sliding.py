"""Sliding-window minimum and maximum over a forward window, in O(n) for any window length.

``window_min(x, lo, hi)[t] = min(x[t+lo], ..., x[t+hi])`` with the window truncated at the end
of the array: indices ``>= len(x)`` do not exist and are left out. A window that lies wholly
past the end (``t + lo >= len(x)``) is empty, and its value is the identity of the operation:
``+inf`` for the minimum and ``-inf`` for the maximum (``True`` and ``False`` for a boolean
array, where the minimum is "all" and the maximum is "any").

The algorithm is van Herk / Gil-Werman, vectorised: the shifted array is padded with the
identity to a whole number of blocks of the window length ``w``, and reshaped to ``(m/w, w)``;
a prefix accumulate (``np.minimum.accumulate`` along the rows) and a suffix accumulate (the
same on the reversed rows) give, for every position, the minimum from the start of its block
and to the end of its block. A window of length ``w`` starting at ``t`` covers the end of the
block of ``t`` and the start of the next one, so its minimum is
``min(suffix[t], prefix[t + w - 1])``: three passes over the data whatever ``w`` is, and no
Python loop over samples. Windows up to ``_DOUBLING_MAX`` (4096) samples use a doubling
scheme instead (minima of windows of length 1, 2, 4, ... combined by shifted element-wise
minima: at most 1 + log2(w) passes), which measured 1.3-3x faster than the accumulates at
n = 1e6; the cost stays O(n) for any window because the doubling length is bounded.

Integer arrays are converted to float64 (so that the empty value ``+-inf`` exists); float
arrays keep their dtype; boolean arrays stay boolean. The input is never modified.
"""

from __future__ import annotations

import numpy as np

from ..errors import STLError, STLTypeError

__all__ = ["window_max", "window_min"]

#: Windows up to this length use the doubling scheme (at most 1 + log2(w) passes, which is
#: faster than van Herk/Gil-Werman's accumulates in practice); longer ones use van Herk/Gil-Werman.
_DOUBLING_MAX = 1 << 12


def _prepare(x, lo, hi, what: str) -> tuple[np.ndarray, int, int]:
    arr = np.asarray(x)
    if arr.ndim != 1:
        raise STLError(f"{what}: expected a 1-D array, got shape {arr.shape}")
    if arr.dtype != np.bool_ and not np.issubdtype(arr.dtype, np.floating):
        if not np.issubdtype(arr.dtype, np.number):
            raise STLTypeError(
                f"{what}: expected a numeric or boolean array, got dtype {arr.dtype}"
            )
        arr = arr.astype(np.float64)
    bad_bounds = f"{what}: window bounds must be integers, got [{lo!r}, {hi!r}]"
    try:
        ilo, ihi = int(lo), int(hi)
    except (TypeError, ValueError):
        raise STLTypeError(bad_bounds) from None
    if ilo != lo or ihi != hi:
        raise STLTypeError(bad_bounds)
    if ilo < 0 or ilo > ihi:
        raise STLError(f"{what}: window needs 0 <= lo <= hi, got [{lo}, {hi}]")
    return arr, ilo, ihi


def _empty_value(dtype, op) -> object:
    if dtype == np.bool_:
        return op is np.minimum
    return np.inf if op is np.minimum else -np.inf


def _sliding(x, lo: int, hi: int, op, what: str) -> np.ndarray:
    arr, lo, hi = _prepare(x, lo, hi, what)
    n = arr.shape[0]
    empty = _empty_value(arr.dtype, op)
    out = np.empty(n, dtype=arr.dtype)
    if lo >= n:
        out.fill(empty)
        return out
    # Indices past n - 1 do not exist: capping hi changes no window.
    hi = min(hi, n - 1)
    w = hi - lo + 1
    k = n - lo  # samples t whose window is not empty
    z = arr[lo:]
    out[k:] = empty
    res = out[:k]
    if w == 1:
        res[...] = z
        return out
    if w <= _DOUBLING_MAX:
        # Doubling: after the step with span s, res[t] is the op over z[t .. t + 2s - 1]
        # (truncated at the end). Two overlapping power-of-two windows then cover any w.
        # The first step reads z itself (no copy of z into res first).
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
    m = -(-(k + w - 1) // w) * w
    buf = np.empty(m, dtype=arr.dtype)
    buf[:k] = z
    buf[k:] = empty
    blocks = buf.reshape(-1, w)
    suffix = np.empty_like(blocks)
    op.accumulate(blocks[:, ::-1], axis=1, out=suffix[:, ::-1])
    op.accumulate(blocks, axis=1, out=blocks)  # prefix, in place
    op(suffix.reshape(-1)[:k], buf[w - 1 : w - 1 + k], out=res)
    return out


def window_min(x, lo: int, hi: int) -> np.ndarray:
    """Forward sliding-window minimum.

    Parameters
    ----------
    x : array_like
        1-D numeric or boolean array.
    lo, hi : int
        Window offsets, ``0 <= lo <= hi``, in samples: the window of ``t`` is
        ``x[t+lo .. t+hi]`` (both ends included).

    Returns
    -------
    numpy.ndarray
        ``y`` with ``y[t] = min(x[t+lo .. min(t+hi, n-1)])``, and ``+inf`` (``True`` for a
        boolean array) where ``t + lo >= n``. Same length as ``x``; float64 for integer input.

    Examples
    --------
    >>> window_min([3.0, 1.0, 2.0, 5.0], 0, 1)
    array([1., 1., 2., 5.])
    >>> window_min([3.0, 1.0, 2.0, 5.0], 2, 3)
    array([ 2.,  5., inf, inf])
    """
    return _sliding(x, lo, hi, np.minimum, "window_min")


def window_max(x, lo: int, hi: int) -> np.ndarray:
    """Forward sliding-window maximum.

    Parameters
    ----------
    x : array_like
        1-D numeric or boolean array.
    lo, hi : int
        Window offsets, ``0 <= lo <= hi``, in samples.

    Returns
    -------
    numpy.ndarray
        ``y`` with ``y[t] = max(x[t+lo .. min(t+hi, n-1)])``, and ``-inf`` (``False`` for a
        boolean array) where ``t + lo >= n``.

    Examples
    --------
    >>> window_max([3.0, 1.0, 2.0, 5.0], 1, 2)
    array([  2.,   5.,   5., -inf])
    """
    return _sliding(x, lo, hi, np.maximum, "window_max")
