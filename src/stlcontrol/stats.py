"""Small statistics shared by the sweep engine and its figures."""

from __future__ import annotations

import math


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """95% Wilson score interval of a success rate ``successes / n`` (``(0, 1)`` when n = 0).

    The bounds are clamped so that ``lo <= successes / n <= hi`` also after rounding (for
    ``successes = n`` the formula's upper bound is 1 up to a rounding error).

    >>> [round(v, 4) for v in wilson_interval(5, 10)]
    [0.2366, 0.7634]
    """
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (min(p, max(0.0, centre - half)), max(p, min(1.0, centre + half)))
