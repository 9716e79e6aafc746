"""Until-release rule (exact Until, ``exact_until=True``): ``p U[a,b] q`` is decomposed into
``G[0,b] p`` (the left half, origin ``until``) and ``F[a,b] q`` (the right half); the left
half's rows are on only up to the time ``t'`` the right half was met, and off after it (the
static rewrite keeps them on to b). Sound: p held up to ``t'`` and q held at ``t'`` in
``[a, b]``, which is the standard Until (tests/test_supervisor_rules.py checks the expression
below with the semantics module). A left half ``G[c,d] p`` is never released early.
"""

from __future__ import annotations

from .config import TIME_TOL
from .events import Event


def left_end(end: float, met_at: float | None, exact: bool = True) -> float:
    """Last time the left half's rows are on: ``end``, or the time its right half was met
    (exact Until) when that is earlier."""
    if exact and met_at is not None:
        return min(end, met_at)
    return end


def row_on(tk: float, start: float, end: float, tol: float = TIME_TOL) -> bool:
    """A barrier row is on at stage time ``tk`` when ``tk`` is in ``[start, end]``."""
    return start - tol <= tk <= end + tol


def release_events(bar_until, bar_names, ev_names, old_satisfied, satisfied,
                   exact: bool) -> list:
    """One ``release`` event per left half whose right half was met at this step."""
    out: list[Event] = []
    if not exact:
        return out
    for i, k in enumerate(bar_until):
        if k is not None and satisfied[k] is not None and old_satisfied[k] is None:
            name = bar_names[i]
            out.append(Event("release", name, f"{name} released ({ev_names[k]} met at"
                             f" {satisfied[k]:g} s)"))
    return out
