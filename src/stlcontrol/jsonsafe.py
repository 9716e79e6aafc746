"""JSON-safe copies of result data (used by the results and comparison files)."""

from __future__ import annotations

import math

import numpy as np


def json_safe(obj):
    """JSON-safe copy: tuples to lists, numpy scalars and arrays to Python values, inf/nan to
    strings (``"inf"``, ``"-inf"``) and None.

    >>> json_safe({"a": (1, float("inf")), "b": np.float64(0.5)})
    {'a': [1, 'inf'], 'b': 0.5}
    """
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, np.ndarray):
        obj = obj.tolist()
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None if math.isnan(obj) else ("inf" if obj > 0 else "-inf")
    return obj
