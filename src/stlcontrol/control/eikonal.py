"""Geodesic distance on a planar grid: the eikonal equation ``|grad u| = 1`` solved to first
order, and a vectorised descent along ``-grad u``.

Solver. scikit-fmm (``skfmm.distance`` with a mask) is the usual tool, but it is published
here as a source archive only, with no wheel for Python 3.11, and a build step is not an
ordinary dependency; so the solver is written on numpy: the first-order Godunov upwind update
of the fast marching method,

    u = a + h                                    if |a - b| >= h
    u = (a + b + sqrt(2 h^2 - (a - b)^2)) / 2    otherwise,

``a``, ``b`` the smaller neighbour along x and along y, iterated on an *active front* (the
neighbours of the nodes whose value dropped at the last sweep, as in the fast iterative
method of Jeong and Whitaker, 2008) until no value drops. Every sweep is one vectorised
update of the front, and values only decrease, so the result is the fixed point the fast
marching method computes, in about as many sweeps as the longest path has cells. A
4-connected graph search (``scipy.sparse.csgraph.dijkstra``) would be as fast but measures
an octagonal or 16-gon metric: directions come out in steps of 45 or 22.5 degrees, where the
eikonal update gives them within a few degrees (``tests/test_guide.py``).

The update is symmetric in the two directions of each axis and order-free (every sweep reads
the previous values only), so a layout mirrored about a grid axis gives the mirrored field,
and a grid scaled with the layout gives the field scaled by the same factor.
"""

from __future__ import annotations

import numpy as np

#: A value counts as lower when it drops by more than this fraction of the cell size (round
#: off must not keep the front alive).
DROP_TOL = 1e-12

#: A descent has reached the goal where the distance left is below this fraction of a cell.
REACHED = 1e-3


def solve_eikonal(free: np.ndarray, sources: np.ndarray, init: np.ndarray, h: float,
                  max_sweeps: int | None = None) -> np.ndarray:
    """First-order geodesic distance to ``sources`` through ``free`` nodes.

    Parameters
    ----------
    free : (nx, ny) bool array
        The nodes the distance may be updated at (a path passes through them).
    sources : (nx, ny) bool array
        Distance 0 (kept whether free or not).
    init : (nx, ny) float array
        Starting values (inf, or a distance known below one cell, e.g. next to the
        sources); a value is only ever lowered. Taken at non-free nodes as they are.
    h : float
        The grid spacing (both axes).
    max_sweeps : int, optional
        Stop after this many sweeps (default ``8 * nx * ny``: never reached in practice).

    Returns
    -------
    (nx, ny) float array
        inf where no free path reaches.
    """
    nx, ny = free.shape
    s = ny + 2  # stride of the padded grid; the padding ring is never free
    upd = np.zeros((nx + 2, s), bool)
    upd[1:-1, 1:-1] = free & ~sources
    u = np.full((nx + 2, s), np.inf)
    u[1:-1, 1:-1] = np.where(sources, 0.0, init)
    upd_f, u_f = upd.ravel(), u.ravel()
    offsets = np.array([1, -1, s, -s])
    active = _neighbours(np.flatnonzero(np.isfinite(u_f)), offsets, upd_f)
    stamp = np.zeros(u_f.size, np.int64)
    count = np.arange(4 * u_f.size, dtype=np.int64)
    h2, tol = 2.0 * h * h, DROP_TOL * h
    sweeps, limit = 0, (8 * nx * ny if max_sweeps is None else int(max_sweeps))
    with np.errstate(invalid="ignore"):
        while active.size and sweeps < limit:
            sweeps += 1
            ux = np.minimum(u_f[active - s], u_f[active + s])
            uy = np.minimum(u_f[active - 1], u_f[active + 1])
            a, b = np.minimum(ux, uy), np.maximum(ux, uy)
            d = b - a  # inf when one side is unknown (then a + h), nan when both are
            new = np.where(d >= h, a + h, 0.5 * (a + b + np.sqrt(np.maximum(h2 - d * d, 0.0))))
            drop = new < u_f[active] - tol
            changed = active[drop]
            u_f[changed] = new[drop]
            nb = (changed[:, None] + offsets).ravel()
            nb = nb[upd_f[nb]]
            stamp[nb] = count[: nb.size]  # one entry per node: the last write wins
            active = nb[stamp[nb] == count[: nb.size]]
    return u[1:-1, 1:-1].copy()


def _neighbours(idx: np.ndarray, offsets: np.ndarray, upd: np.ndarray) -> np.ndarray:
    nb = np.unique((idx[:, None] + offsets).ravel())
    return nb[upd[nb]]


def bilinear(u: np.ndarray, origin: np.ndarray, h: float, pts: np.ndarray):
    """Bilinear value and gradient of the node field ``u`` at points ``pts`` (M, 2) (clamped
    to the grid). A cell with an infinite corner gives inf and a nan gradient."""
    nx, ny = u.shape
    f = (pts - origin) / h
    fx = np.clip(f[:, 0], 0.0, nx - 1.0)
    fy = np.clip(f[:, 1], 0.0, ny - 1.0)
    i = np.minimum(fx.astype(np.int64), nx - 2)
    j = np.minimum(fy.astype(np.int64), ny - 2)
    tx, ty = fx - i, fy - j
    u00, u01, u10, u11 = u[i, j], u[i, j + 1], u[i + 1, j], u[i + 1, j + 1]
    with np.errstate(invalid="ignore"):
        val = ((1 - tx) * ((1 - ty) * u00 + ty * u01) + tx * ((1 - ty) * u10 + ty * u11))
        gx = ((1 - ty) * (u10 - u00) + ty * (u11 - u01)) / h
        gy = ((1 - tx) * (u01 - u00) + tx * (u11 - u10)) / h
    return val, gx, gy


def descend(u: np.ndarray, origin: np.ndarray, h: float, pts: np.ndarray, length: float,
            step: float) -> tuple[np.ndarray, np.ndarray]:
    """Follow ``-grad u`` from every point of ``pts`` (M, 2) for arc length ``length`` in
    steps of ``step`` (the last step of a path that reaches ``u = 0`` is shortened to the
    value left, so a path ends on the goal's boundary, not beyond it).

    Returns the end points (M, 2) and the arc length each path covered (shorter than
    ``length`` where it reached the goal, stalled on a flat gradient, or met an infinite
    cell).
    """
    p = np.array(pts, float)
    arc = np.zeros(len(p))
    live = np.arange(len(p))
    floor = REACHED * h
    for _ in range(int(np.ceil(length / step))):
        if not live.size:
            break
        val, gx, gy = bilinear(u, origin, h, p[live])
        norm = np.hypot(gx, gy)
        go = np.isfinite(val) & (val > floor) & (norm > 0) & np.isfinite(norm)
        live, val, gx, gy, norm = live[go], val[go], gx[go], gy[go], norm[go]
        ds = np.minimum(np.minimum(step, val), length - arc[live])
        p[live, 0] -= ds * gx / norm
        p[live, 1] -= ds * gy / norm
        arc[live] += ds
        live = live[arc[live] < length * (1 - 1e-12)]
    return p, arc
