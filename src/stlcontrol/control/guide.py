"""A global guide for the pull: the geodesic distance to a target through the free space.

The pull of an Eventually task (its smooth robustness) is local: in front of an obstacle
whose straight line to the target is blocked the robot parks (a deadlock), and a local
tie-break (``supervisor/tangent.py``) can only guess a side. :class:`GeodesicGuide` knows the
way round: a navigation potential, the geodesic distance to the target's region through the
free space of the position-only Always terms, computed once on a grid. The barriers stay the
safety layer; the guide only says where to go.

Construction (:func:`build_guide`)
---------------------------------
* **Free-space rows.** The rows of the Always terms whose value depends on the position
  states and on nothing else, decided from the Jacobian's sparsity
  (:func:`position_only_rows`), not from names: a speed box drops out, a wall stays.
* **Box.** The box of the workspace: the half-planes among those rows (rows whose gradient is
  constant in the positions) bound the positions, found by a linear program per side. A side
  they leave open is taken from the hull of the start, the target's best point and each other
  row's deepest point (IPOPT, from the start), grown by ``margin * l + depth``, at least a
  quarter of the hull's diameter (``depth``: the deepest row's largest ``-h``). The start
  is always inside.
* **Clearance.** A node is free when every row is at least ``c = clearance * l``
  (``l``: the length scale, the smallest target's inner size; the rows are the solver's smooth
  values, the ones the barriers enforce). The route keeps ``c`` from obstacles, and gaps
  narrower than ``2 c`` are closed to it (not to the robot: the barriers decide that).
* **Resolution.** ``h = min(c / cells_per_clearance, max(w, gap_floor * c) / cells_per_gap)``
  with ``w`` the narrowest free band between the clearance sets of two rows (``h_i < c``
  and ``h_j < c``: the smallest node distance between the two, less one cell, measured with
  Euclidean distance transforms on a first grid at ``c / cells_per_clearance``; two rows whose
  sets meet or touch make no band). The defaults give ``h = l / 10`` without narrow gaps and
  at least three cells across every band wider than ``c / 2``; a single row with a gap inside
  it (one non-convex obstacle) is not measured. The grid's nodes are centred on the box, so a
  layout mirrored about the box's middle gives the mirrored grid.
* **Cap.** More than ``max_cells`` nodes: the spacing grows until the grid fits, and
  :attr:`GeodesicGuide.capped` is set: bands narrower than about three of the larger cells may
  close, and the route may pass closer than ``c`` by up to a cell.
* **Goal.** Nodes where the target's exact robustness (the minimum over its rows, the other
  states at ``base_state``) is positive and every free-space row is non-negative. Nodes next
  to it start at the distance to the zero crossing of the robustness interpolated along the
  grid edge (a fraction of a cell), so the distance is right to well below a cell there.
* **Field.** :func:`~stlcontrol.control.eikonal.solve_eikonal` through the free nodes (scipy,
  not scikit-fmm, which has no wheel here: see that module); the blocked nodes get the value
  of their nearest free node plus the distance to it (a robot inside the clearance band is
  led out of it and on along the route); the nodes of a free component that the target's
  does not reach stay inf. A second field without obstacles (every node free, the same goal)
  gives the straight-line distance the queries compare with.
* **Waypoints.** From every node, the descent along ``-grad u`` for ``jump_cells`` cells
  (vectorised, in half cells), kept as a table; tables of 4, 16, ... times as long are
  chained from it (as a query chains them, below) up to the grid's diagonal, so that a
  waypoint query takes a few jumps whatever its lookahead.

Queries (every control step; pure Python on lists, a few microseconds each)
--------------------------------------------------------------------------
:meth:`~GeodesicGuide.distance`, :meth:`~GeodesicGuide.direction`,
:meth:`~GeodesicGuide.waypoint`, :meth:`~GeodesicGuide.detour`,
:meth:`~GeodesicGuide.straight_is_free`. A target that the start cannot reach is reported by
:attr:`~GeodesicGuide.reachable`, :attr:`~GeodesicGuide.status` and
:attr:`~GeodesicGuide.message`, never by an exception in the loop: the queries answer inf or
the zero vector there.

Planar positions only (two position states).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from typing import Any

import casadi as ca
import numpy as np
from scipy import ndimage
from scipy.optimize import linprog

from ..errors import ConfigError, ControllerError
from .codegen import buffered_function
from .eikonal import REACHED, descend, solve_eikonal
from .terms import TermSet, build_terms, smooth_min_sx

__all__ = ["GeodesicGuide", "GuideConfig", "build_guide", "guide_for_tasks",
           "position_only_rows"]

#: Relative width of the ties at thresholds (free, goal): a node whose value equals a
#: threshold up to round-off falls on one side whatever the unit scale.
TIE = 1e-9

_QUIET: dict[str, Any] = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                          "ipopt.max_iter": 200}


@dataclass(frozen=True)
class GuideConfig:
    """How the grid is laid (module docstring). Every length is relative to ``l``.

    Attributes
    ----------
    clearance : float
        ``c = clearance * l``: a node is free where every row is at least ``c``.
    cells_per_clearance : float
        ``h <= c / cells_per_clearance``.
    cells_per_gap : float
        ``h <= max(w, gap_floor * c) / cells_per_gap`` for the narrowest band ``w``.
    gap_floor : float
        Bands narrower than ``gap_floor * c`` do not refine the grid further.
    max_cells : int
        The most nodes; past it the spacing grows (:attr:`GeodesicGuide.capped`).
    margin : float
        Growth of the hull, in units of ``l``, on the sides no workspace row bounds.
    jump_cells : float
        Length of one waypoint jump, in cells.
    """

    clearance: float = 0.2
    cells_per_clearance: float = 2.0
    cells_per_gap: float = 3.0
    gap_floor: float = 0.5
    max_cells: int = 250_000
    margin: float = 4.0
    jump_cells: float = 4.0

    def __post_init__(self):
        for name in ("clearance", "cells_per_clearance", "cells_per_gap", "gap_floor",
                     "margin", "jump_cells"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not (
                    math.isfinite(v) and v > 0):
                raise ConfigError(f"GuideConfig.{name} = {v!r} must be a positive number")
        if isinstance(self.max_cells, bool) or not isinstance(self.max_cells, int) or (
                self.max_cells < 16):
            raise ConfigError(f"GuideConfig.max_cells = {self.max_cells!r} must be an integer"
                              " of at least 16")


# ------------------------------------------------------------------ rows and evaluation

def position_only_rows(terms: TermSet, position_index) -> tuple[int, ...]:
    """The rows of ``terms`` whose value depends on some position state and on no other
    state (from the structural sparsity of the Jacobian ``dh/dx``)."""
    pos = set(int(i) for i in position_index)
    if terms.n_terms == 0:
        return ()
    dense = np.asarray(ca.DM(terms.h.sparsity_jac(0, 0), 1)).astype(bool)
    out = []
    for j, row in enumerate(dense):
        used = set(np.flatnonzero(row).tolist())
        if used and used <= pos:
            out.append(j)
    return tuple(out)


def _state(p: ca.SX, pos: list[int], base: np.ndarray) -> ca.SX:
    return ca.vertcat(*[p[pos.index(r)] if r in pos else float(base[r])
                        for r in range(base.size)])


#: Points per call of the mapped evaluation (through a buffer: no DM conversions).
_BLOCK = 4096


def _evaluate(fn: ca.Function, pts: np.ndarray) -> np.ndarray:
    """``fn`` (2 -> m) at every column of ``pts`` (2, N): (m, N)."""
    m, n = fn.size_out(0)[0], pts.shape[1]
    out = np.empty((m, n))
    if n == 0 or m == 0:
        return out
    block = min(_BLOCK, n)
    call, (arg,), res, _ = buffered_function(fn.map(block), compile_=False)
    chunk = np.zeros((2, block))
    for s in range(0, n, block):
        e = min(n, s + block)
        chunk[:, : e - s] = pts[:, s:e]
        arg[:] = chunk.ravel(order="F")
        call()
        out[:, s:e] = res.reshape((m, block), order="F")[:, : e - s]
    return out


# ------------------------------------------------------------------ the box

def _halfplane_box(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    """Bounds of ``{p : a p + b >= 0}`` per coordinate (nan: unbounded); False when empty."""
    lo, hi = np.full(2, np.nan), np.full(2, np.nan)
    if not len(a):
        return lo, hi, True
    for k in range(2):
        for sign, out in ((1.0, lo), (-1.0, hi)):
            c = np.zeros(2)
            c[k] = sign
            res = linprog(c, A_ub=-a, b_ub=b, bounds=[(None, None)] * 2, method="highs")
            if res.status == 2:
                return lo, hi, False
            if res.status == 0:
                out[k] = float(res.x[k])
    return lo, hi, True


def _maximise(expr: ca.SX, p: ca.SX, start: np.ndarray, radius: float, l: float):
    """IPOPT's maximiser of ``expr`` within ``radius`` of ``start`` (inf norm), or None
    where it failed or stopped on the bound. Solved in ``q = p / l`` on ``expr / l`` (both
    unit-free), so that IPOPT's absolute tolerances mean the same in any units."""
    q = ca.SX.sym("q", p.numel())
    scaled = ca.substitute(expr, p, l * q) / l
    nlp = ca.nlpsol("guide_max", "ipopt", {"x": q, "f": -scaled}, _QUIET)
    q0, rq = start / l, radius / l
    sol = nlp(x0=q0, lbx=q0 - rq, ubx=q0 + rq)
    x = np.asarray(sol["x"]).ravel()
    if not nlp.stats().get("success", False) or not np.all(np.isfinite(x)):
        return None
    if np.max(np.abs(x - q0)) > 0.999 * rq:
        return None
    return l * x, float(-sol["f"]) * l


def _box(rows_expr: ca.SX, affine: np.ndarray, p: ca.SX, target_expr: ca.SX,
         start: np.ndarray, l: float, margin: float) -> tuple[np.ndarray, np.ndarray, bool]:
    """The grid's box (lower and upper corner) and whether the workspace rows are
    consistent."""
    n = rows_expr.numel()
    aff = [j for j in range(n) if affine[j]]
    if aff:
        jac = ca.Function("guide_jac", [p], [ca.jacobian(rows_expr[aff], p), rows_expr[aff]])
        a, b0 = (np.asarray(v) for v in jac(np.zeros(2)))
        lo, hi, ok = _halfplane_box(a, b0.ravel())
    else:
        lo, hi, ok = np.full(2, np.nan), np.full(2, np.nan), True
    if not ok or np.isnan(lo).any() or np.isnan(hi).any():
        pts, depth = [start], 0.0
        goal = _maximise(target_expr, p, start, 100.0 * l, l)
        if goal is not None:
            pts.append(goal[0])
        reach = max(margin * l, 2.0 * max(float(np.max(np.abs(q - start))) for q in pts))
        for j in range(n):
            if affine[j]:
                continue
            deep = _maximise(-rows_expr[j], p, start, reach, l)
            if deep is not None and deep[1] > 0:
                pts.append(deep[0])
                depth = max(depth, deep[1])
        hull = np.array(pts)
        h_lo, h_hi = hull.min(axis=0), hull.max(axis=0)
        grow = max(margin * l, 0.25 * float(np.linalg.norm(h_hi - h_lo))) + depth
        lo = np.where(np.isnan(lo), h_lo - grow, lo)
        hi = np.where(np.isnan(hi), h_hi + grow, hi)
    return np.minimum(lo, start), np.maximum(hi, start), ok


# ------------------------------------------------------------------ the grid

@dataclass(frozen=True)
class _Grid:
    origin: np.ndarray  # node (0, 0)
    h: float
    shape: tuple[int, int]
    capped: bool

    def points(self) -> np.ndarray:
        """Every node, (2, nx * ny), node (i, j) at column ``i * ny + j``."""
        nx, ny = self.shape
        xs = self.origin[0] + self.h * np.arange(nx)
        ys = self.origin[1] + self.h * np.arange(ny)
        return np.vstack([np.repeat(xs, ny), np.tile(ys, nx)])


def _grid(lo: np.ndarray, hi: np.ndarray, h: float, max_cells: int) -> _Grid:
    """Nodes ``h`` apart covering ``[lo, hi]``, centred on it; coarser when over the cap."""
    width = np.maximum(hi - lo, 0.0)
    capped = False
    while True:
        counts = [int(math.ceil(w / h - TIE)) + 1 for w in width]
        counts = [max(c, 2) for c in counts]
        if counts[0] * counts[1] <= max_cells:
            break
        capped = True
        h *= math.sqrt(counts[0] * counts[1] / max_cells) * (1.0 + 1e-6)
    nx, ny = counts
    centre = 0.5 * (lo + hi)
    origin = centre - 0.5 * h * np.array([nx - 1, ny - 1], float)
    return _Grid(origin, float(h), (nx, ny), capped)


def _narrowest_band(values: np.ndarray, c: float, shape: tuple[int, int], h: float) -> float:
    """The narrowest free band between the clearance sets of two rows (inf: none)."""
    sets = [v.reshape(shape) < c * (1 - TIE) for v in values]
    sets = [s for s in sets if s.any() and not s.all()]
    dist = [ndimage.distance_transform_edt(~s) for s in sets]
    best = math.inf
    for i in range(len(sets)):
        for j in range(i + 1, len(sets)):
            d = float(dist[j][sets[i]].min())
            if d > 1.0 + 1e-9:  # at least one node strictly between the two sets
                best = min(best, (d - 1.0) * h)
    return best


def _edge_start(g: np.ndarray, goal: np.ndarray, h: float) -> np.ndarray:
    """Distance to the goal's boundary at the nodes next to it: the zero of ``g``
    interpolated along each grid edge to a goal node (``h g_o / (g_o - g_i)``, the smallest
    over the edges), inf elsewhere."""
    out = np.full(g.shape, np.inf)
    for axis in (0, 1):
        for shift in (1, -1):
            gi = np.roll(g, shift, axis=axis)
            inside = np.roll(goal, shift, axis=axis)
            edge = [slice(None), slice(None)]
            edge[axis] = slice(0, 1) if shift == 1 else slice(-1, None)
            inside[tuple(edge)] = False  # no wrap-around
            near = inside & ~goal
            with np.errstate(divide="ignore", invalid="ignore"):
                t = np.clip(g / (g - gi), 0.0, 1.0)
            out = np.where(near, np.minimum(out, h * t), out)
    out[goal] = 0.0
    return out


# ------------------------------------------------------------------ the guide

@dataclass(frozen=True, eq=False)
class GeodesicGuide:
    """The geodesic distance to one target through the free space, on a grid, and the
    queries of the control loop (built by :func:`build_guide`; module docstring).

    Attributes
    ----------
    origin : (2,) array
        Position of node (0, 0); node (i, j) is at ``origin + h * (i, j)``.
    h : float
        The grid spacing.
    shape : (nx, ny)
    field : (nx, ny) array
        Geodesic distance to the goal at the nodes (inf: unreachable).
    straight_field : (nx, ny) array
        The same with every node free: the straight-line distance to the same goal set.
    free, goal : (nx, ny) bool arrays
        The free nodes (every row at least ``clearance``) and the goal nodes.
    start : (2,) array
    length_scale, clearance : float
        ``l`` and ``c``.
    gap : float
        The narrowest free band measured (inf: none), which set ``h`` when it is narrow.
    capped : bool
        The grid was made coarser to fit ``max_cells`` nodes.
    rows : tuple of int
        The rows of the Always terms used (the position-only ones).
    status : str
        ``"ok"``, ``"no_goal"`` (no node of the target on the grid is feasible: the target
        lies outside the box, inside obstacles, or is smaller than a cell), or
        ``"unreachable"`` (the start's free component does not reach it).
    message : str
        One sentence for the report.
    jumps : tuple of ((nx * ny, 2) array, (nx * ny,) array)
        Per level m, each node's displacement along its descent of ``jump_length * 4**m``
        and the arc length covered (shorter where the descent reached the goal, 0 in the
        goal or where unreachable); node (i, j) is row ``i * ny + j``.
    jump_length : float
        The arc length of a level-0 jump.
    """

    origin: np.ndarray
    h: float
    shape: tuple[int, int]
    field: np.ndarray
    straight_field: np.ndarray
    free: np.ndarray
    goal: np.ndarray
    start: np.ndarray
    length_scale: float
    clearance: float
    gap: float
    capped: bool
    rows: tuple[int, ...]
    status: str
    message: str
    jumps: tuple[tuple[np.ndarray, np.ndarray], ...]
    jump_length: float
    _tables: tuple = dataclass_field(init=False, repr=False)
    _levels: tuple = dataclass_field(init=False, repr=False)

    def __post_init__(self):
        nx, ny = self.shape
        object.__setattr__(self, "_tables", (
            self.field.ravel().tolist(), self.straight_field.ravel().tolist(),
            float(self.origin[0]), float(self.origin[1]), float(self.h), nx, ny))
        # per level, longest first: (length, its "ended in the goal" bound, dx, dy, arc)
        levels = [(self.jump_length * 4.0 ** m, self.jump_length * 4.0 ** m * (1 - 1e-9),
                   d[:, 0].tolist(), d[:, 1].tolist(), a.tolist())
                  for m, (d, a) in enumerate(self.jumps)]
        object.__setattr__(self, "_levels", tuple(reversed(levels)))

    def __repr__(self) -> str:
        return (f"GeodesicGuide({self.status}, {self.shape[0]} x {self.shape[1]} nodes,"
                f" h={self.h:.4g}, start={self.start.tolist()})")

    # -- status ---------------------------------------------------------------------
    @property
    def reachable(self) -> bool:
        """Whether the target can be reached from the start through the free space."""
        return self.status == "ok"

    @property
    def start_distance(self) -> float:
        """The geodesic distance from the start (inf when unreachable)."""
        return self.distance(self.start)

    @property
    def cells(self) -> int:
        return int(self.shape[0] * self.shape[1])

    # -- interpolation --------------------------------------------------------------
    def _value(self, table: list, p) -> float:
        ox, oy, h, nx, ny = self._tables[2:]
        x, y = float(p[0]), float(p[1])
        fx, fy = (x - ox) / h, (y - oy) / h
        cx = min(max(fx, 0.0), nx - 1.0)
        cy = min(max(fy, 0.0), ny - 1.0)
        out = math.hypot(fx - cx, fy - cy) * h  # beyond the grid: the way to its edge
        i, j = min(int(cx), nx - 2), min(int(cy), ny - 2)
        tx, ty = cx - i, cy - j
        k = i * ny + j
        corners = (table[k], table[k + 1], table[k + ny], table[k + ny + 1])
        weights = ((1 - tx) * (1 - ty), (1 - tx) * ty, tx * (1 - ty), tx * ty)
        if math.isinf(max(corners)):
            num = den = 0.0
            for u, w in zip(corners, weights, strict=True):
                if not math.isinf(u) and w > 0:
                    num += w * u
                    den += w
            return num / den + out if den > 0 else math.inf
        return out + sum(u * w for u, w in zip(corners, weights, strict=True))

    def distance(self, p) -> float:
        """Geodesic distance from position ``p`` to the target (bilinear in the nodes; inf
        where unreachable; beyond the grid, plus the distance to its edge)."""
        return self._value(self._tables[0], p)

    def straight_distance(self, p) -> float:
        """The distance from ``p`` to the same goal set with no obstacles (same grid)."""
        return self._value(self._tables[1], p)

    def direction(self, p) -> np.ndarray:
        """Unit vector along ``-grad distance`` at ``p`` (the zero vector in the goal, where
        unreachable, or where the gradient vanishes)."""
        u = self._tables[0]
        ox, oy, h, nx, ny = self._tables[2:]
        fx = min(max((float(p[0]) - ox) / h, 0.0), nx - 1.0)
        fy = min(max((float(p[1]) - oy) / h, 0.0), ny - 1.0)
        i, j = min(int(fx), nx - 2), min(int(fy), ny - 2)
        tx, ty = fx - i, fy - j
        k = i * ny + j
        u00, u01, u10, u11 = u[k], u[k + 1], u[k + ny], u[k + ny + 1]
        if math.isinf(max(u00, u01, u10, u11)):
            return np.zeros(2)
        gx = (1 - ty) * (u10 - u00) + ty * (u11 - u01)
        gy = (1 - tx) * (u01 - u00) + tx * (u11 - u10)
        n = math.hypot(gx, gy)
        if n <= 1e-12 * h:
            return np.zeros(2)
        return np.array([-gx / n, -gy / n])

    def waypoint(self, p, lookahead: float) -> np.ndarray:
        """A point on the descent from ``p`` about ``lookahead`` further along it (arc
        length), or where the descent ends (the goal) when that is nearer; ``p`` itself in
        the goal or where unreachable.

        The descent is chained from the jump tables: from the node nearest the current
        point, that node's displacement is added to the point (a parallel shift of less than
        a cell), the longest jump that fits in what is left first, the last jump in part; a
        jump that ends in the goal ends at the node's own end point.
        """
        ox, oy, h, nx, ny = self._tables[2:]
        levels = self._levels
        x, y = float(p[0]), float(p[1])
        left = float(lookahead)
        shortest = levels[-1][0]
        while left > 0:
            level = levels[-1]
            for candidate in levels:
                if candidate[0] <= left or candidate[0] == shortest:
                    level = candidate
                    break
            _, full, dx, dy, arc = level
            fx = (x - ox) / h + 0.5
            fy = (y - oy) / h + 0.5
            i = min(max(int(fx), 0), nx - 1) if fx > 0 else 0
            j = min(max(int(fy), 0), ny - 1) if fy > 0 else 0
            k = i * ny + j
            a = arc[k]
            if a <= 0:
                break
            if a < full and a <= left:  # this jump ends in the goal: at the node's end
                return np.array([ox + i * h + dx[k], oy + j * h + dy[k]])
            frac = 1.0 if a <= left else left / a
            x += frac * dx[k]
            y += frac * dy[k]
            left -= a
        return np.array([x, y])

    def detour(self, p) -> float:
        """Geodesic over straight-line distance at ``p``: about 1 where the straight pull
        is fine, larger where obstacles are in the way (inf: unreachable; 1 in the goal)."""
        d, d0 = self.distance(p), self.straight_distance(p)
        if d0 <= REACHED * self.h:
            return 1.0 if d <= self.h else math.inf
        return d / d0

    def excess(self, p) -> float:
        """Geodesic less straight-line distance at ``p`` (a length; inf: unreachable)."""
        return self.distance(p) - self.straight_distance(p)

    def straight_is_free(self, p, tolerance: float = 0.05) -> bool:
        """Whether the straight pull from ``p`` is as good as the route: the excess is at
        most two cells or ``tolerance`` times the straight-line distance."""
        d0 = self.straight_distance(p)
        return self.excess(p) <= max(2.0 * self.h, tolerance * d0)

    # -- paths ----------------------------------------------------------------------
    def descent_path(self, p, step: float | None = None,
                     max_length: float | None = None) -> np.ndarray:
        """The descent from ``p`` along ``-grad distance`` in steps of ``step`` (default a
        quarter cell), to the goal or ``max_length`` (default twice the distance, plus ten
        cells): the points, (K, 2), ``p`` first."""
        step = 0.25 * self.h if step is None else float(step)
        d = self.distance(p)
        if not math.isfinite(d):
            return np.array([np.asarray(p, float)])
        total = 2.0 * d + 10.0 * self.h if max_length is None else float(max_length)
        pts = [np.asarray(p, float)]
        run = 0.0
        while run < total:
            q, a = descend(self.field, self.origin, self.h, pts[-1][None, :], step, step)
            if a[0] <= 0:
                break
            pts.append(q[0])
            run += float(a[0])
        return np.array(pts)


# ------------------------------------------------------------------ building

def build_guide(position_index, always_terms: TermSet, target_terms: TermSet, start,
                length_scale: float, base_state=None,
                config: GuideConfig | None = None) -> GeodesicGuide:
    """Build the guide of one target through the free space of the Always terms.

    Parameters
    ----------
    position_index : sequence of two int
        The position states of the system.
    always_terms : TermSet
        The Always terms to keep out of (any: the position-only rows are used, see
        :func:`position_only_rows`).
    target_terms : TermSet
        The target: the goal set is where the minimum of its rows' exact robustness is
        positive.
    start : sequence of two float
        The start position.
    length_scale : float
        ``l``: the smallest target's inner size (its largest robustness, e.g. a box's
        smaller half side); every length of the grid is relative to it.
    base_state : sequence of float, optional
        The state the non-position states are taken from when the terms are evaluated
        (default zeros).
    config : GuideConfig, optional

    Returns
    -------
    GeodesicGuide

    Raises
    ------
    ControllerError
        Not two position states, a target with no rows, a length scale that is not a
        positive number, or a start that is not two finite numbers.
    """
    cfg = GuideConfig() if config is None else config
    pos = [int(i) for i in position_index]
    if len(pos) != 2:
        raise ControllerError(f"the geodesic guide is planar: position_index {pos} must"
                              " name two states")
    if target_terms.n_terms == 0:
        raise ControllerError("the guide's target has no terms (tasks"
                              f" {[t.name for t in target_terms.tasks]})")
    lsc = float(length_scale)
    if not (math.isfinite(lsc) and lsc > 0):
        raise ControllerError(f"length_scale = {length_scale!r} must be a positive number")
    start = np.asarray(start, float).ravel()
    if start.shape != (2,) or not np.all(np.isfinite(start)):
        raise ControllerError(f"start = {start.tolist()} must be two finite numbers")
    n = target_terms.h.size_in(0)[0]
    base = np.zeros(n) if base_state is None else np.asarray(base_state, float).ravel()
    if base.shape != (n,):
        raise ControllerError(f"base_state has {base.size} values, the system {n} states")

    rows = position_only_rows(always_terms, pos) if always_terms.n_terms else ()
    p = ca.SX.sym("p", 2)
    x = _state(p, pos, base)
    # the terms' values are in units of their length scale (control/scales.py): back to the
    # spec's units, which every length of the grid is in
    la, lt = always_terms.length, target_terms.length
    rows_expr = la * always_terms.h(x)[list(rows)] if rows else ca.SX(0, 1)
    target_rho = lt * ca.mmin(target_terms.rho(x) if target_terms.rho is not None
                              else target_terms.h(x))
    target_smooth = smooth_min_sx(lt * target_terms.h(x), 20.0 / lsc)
    # the rows and the target's robustness (last), evaluated together
    grid_fn = ca.Function("guide_grid", [p], [ca.vertcat(rows_expr, target_rho)])
    affine = np.array([not ca.depends_on(ca.jacobian(rows_expr[j], p), p)
                       for j in range(len(rows))], bool)

    lo, hi, consistent = _box(rows_expr, affine, p, target_smooth, start, lsc, cfg.margin)
    c = cfg.clearance * lsc
    h0 = c / cfg.cells_per_clearance
    grid = _grid(lo, hi, h0, cfg.max_cells)
    vals = _evaluate(grid_fn, grid.points())
    gap = _narrowest_band(vals[:-1], c, grid.shape, grid.h)
    want = min(h0, max(gap, cfg.gap_floor * c) / cfg.cells_per_gap)
    if want < grid.h * (1 - 1e-9):
        finer = _grid(lo, hi, want, cfg.max_cells)
        if finer.h < grid.h * (1 - 1e-9):
            grid = finer
            vals = _evaluate(grid_fn, grid.points())
    shape, h = grid.shape, grid.h
    pts = grid.points()
    g, vals = vals[-1].reshape(shape), vals[:-1]
    low = vals.min(axis=0).reshape(shape) if len(rows) else np.full(shape, np.inf)
    free = low >= c * (1 - TIE)
    goal = (g > TIE * lsc) & (low >= -TIE * c)
    edge = _edge_start(g, goal, h)
    field_ = solve_eikonal(free, goal, np.where(free, edge, np.inf), h)
    if free.any():
        blocked = ~free & ~goal
        dist, (ii, jj) = ndimage.distance_transform_edt(~free, return_indices=True)
        field_[blocked] = field_[ii[blocked], jj[blocked]] + h * dist[blocked]
    straight = solve_eikonal(np.ones(shape, bool), goal, edge, h)

    jump_length = cfg.jump_cells * h
    jumps = _jump_tables(field_, grid, pts.T, jump_length)

    guide = GeodesicGuide(grid.origin, h, shape, field_, straight, free, goal, start, lsc, c,
                          gap, grid.capped, tuple(rows), "ok", "", jumps, jump_length)
    status, message = _status(guide, consistent)
    object.__setattr__(guide, "status", status)
    object.__setattr__(guide, "message", message)
    return guide


def _jump_tables(field_: np.ndarray, grid: _Grid, nodes: np.ndarray, length: float):
    """Level 0: every node's descent of ``length`` (half-cell steps); level m + 1: four
    level-m jumps chained from every node as :meth:`GeodesicGuide.waypoint` chains them,
    until a level is as long as the grid's diagonal."""
    h, (nx, ny) = grid.h, grid.shape
    end = nodes.copy()
    arc = np.zeros(len(nodes))
    flat = field_.ravel()
    go = np.flatnonzero(np.isfinite(flat) & (flat > REACHED * h))
    if go.size:
        end[go], arc[go] = descend(field_, grid.origin, h, nodes[go], length, 0.5 * h)
    levels = [(end - nodes, arc)]
    diagonal = h * math.hypot(nx, ny)
    while length < diagonal:
        disp, step_arc = levels[-1]
        q = nodes.copy()
        total = np.zeros(len(nodes))
        live = np.ones(len(nodes), bool)
        for _ in range(4):
            idx = np.flatnonzero(live)
            f = np.floor((q[idx] - grid.origin) / h + 0.5).astype(np.int64)
            k = np.clip(f[:, 0], 0, nx - 1) * ny + np.clip(f[:, 1], 0, ny - 1)
            a = step_arc[k]
            short = a < length * (1 - 1e-9)  # a shorter jump ends in the goal
            q[idx] += disp[k]
            q[idx[short]] = grid.origin + h * np.column_stack(
                [k[short] // ny, k[short] % ny]) + disp[k[short]]
            total[idx] += a
            live[idx] = ~short
        levels.append((q - nodes, total))
        length *= 4.0
    return tuple(levels)


def _status(guide: GeodesicGuide, consistent: bool) -> tuple[str, str]:
    names = ""
    where = (f"on a {guide.shape[0]} x {guide.shape[1]} grid, cell {guide.h:.3g}"
             + (" (capped)" if guide.capped else ""))
    if not consistent:
        names = "; the workspace half-planes have no common point"
    if not guide.goal.any():
        return "no_goal", (f"no grid node is in the target and clear of the Always terms"
                           f" {where}{names}")
    d = guide.start_distance
    if not math.isfinite(d):
        return "unreachable", (f"the target cannot be reached from the start"
                               f" {guide.start.tolist()} through the free space (clearance"
                               f" {guide.clearance:.3g}) {where}{names}")
    return "ok", f"geodesic distance {d:.4g} from the start {where}"


def guide_for_tasks(system, always_tasks, target, start, length_scale: float,
                    base_state=None, config: GuideConfig | None = None) -> GeodesicGuide:
    """:func:`build_guide` from tasks: the terms are compiled here, the position states are
    the system's ``position_names``.

    Parameters
    ----------
    system : ControlAffineSystem
    always_tasks : sequence of Task
        The Always tasks to keep out of (their position-only rows are used).
    target : Task or sequence of Task
        The target (several: their conjunction).
    start, length_scale, base_state, config
        As :func:`build_guide`.
    """
    names = tuple(getattr(system, "position_names", ()) or ())
    pos = [list(system.state_names).index(s) for s in names]
    targets = tuple(target) if isinstance(target, list | tuple) else (target,)
    # in units of the length scale, so that the smooth minima are the same in any units
    always = build_terms(tuple(always_tasks), system, "guide_always", length=length_scale)
    goal = build_terms(targets, system, "guide_target", length=length_scale)
    return build_guide(pos, always, goal, start, length_scale, base_state, config)
