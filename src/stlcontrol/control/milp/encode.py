"""The big-M builder: an STL formula on a time grid as a MILP (Raman et al. 2014).

Size: about 850 lines: one encoder per operator and per between-samples mode, each beside
the rows it must agree with; the encoding is read and checked as one piece (its tests replay
every plan through the semantics module).

The encoding follows Raman et al. (2014), "Model predictive control with signal temporal logic
specifications", and Belta & Sadraddini (2019), "Formal methods for control synthesis: an
optimization perspective". :func:`encode_milp` compiles the polygon formula
(:func:`~.rewrite.polygon_formula`) on the grid ``t_k = k * grid_dt``, ``k = 0 .. K``
(``K = T / grid_dt``):

- continuous states ``x_k`` and inputs ``u_k`` tied by the exact zero-order-hold dynamics;
- one binary ``z`` per (linear predicate, time) with the big-M row
  ``a . x_k + b - M (1 - z) >= rho`` (``z = 1`` forces ``h(x_k) >= rho``), where ``rho`` is
  the constant ``rho_min`` or, with ``objective="robustness"``, the margin variable ``r``;
- one continuous ``z in [0, 1]`` per Boolean/temporal node and time with the one-sided rows
  ``z <= z_i`` (and) or ``z <= sum_i z_i`` (or); the top node is fixed to 1. In negation
  normal form every node is monotone in its children, so ``z > 0`` implies the node holds
  (sound) and the truth values of any satisfying trajectory are a feasible assignment
  (complete at the grid). Only predicate variables are integer, and a conjunction of linear
  predicates at one time (an inscribed polygon) shares a single binary.

Between grid points (``between``). For a linear system the state at ``t_k + s`` is
``Phi(s) x_k + Gamma(s) u_k`` (exact ZOH, the input held), an affine function of the grid
variables. Wherever the semantics needs a predicate on a whole stretch of time (the operand
of ``G``, the left side of ``U``), the predicate's binary at grid time ``k`` also gets big-M
rows at points between ``t_k`` and ``t_{k+1}``, so that one binary covers the whole step
(the rows add no binaries):

- ``"samples"``: the samples ``t_k + i sample_dt``, ``0 < i < r`` (``r = grid_dt /
  sample_dt``): exact at the simulation's samples, ``r - 1`` rows per predicate and step;
- ``"hull"`` (systems with nilpotent ``A``, e.g. integrator chains): on a step the state is a
  polynomial of degree ``d`` in time (``A^d = 0``), and a polynomial curve lies in the convex
  hull of its Bernstein (Bezier) control points ``b_0 = x_k, b_1, .., b_d = x_{k+1}``, each
  affine in ``(x_k, u_k)``. A half-plane that holds at every control point holds on the whole
  continuous step, so ``d`` rows per predicate and step (2 for the double integrator:
  ``p_k + v_k h / 2`` and ``x_{k+1}``) make the plan safe at every instant, not only at the
  samples. It is conservative (the hull is larger than the curve);
- ``"grid"``: none (the predicates hold at the grid times only). ``F`` and the right side of
``U`` need the predicate at one instant only, and the MILP chooses a grid time for it (sound;
complete only for plans whose witnesses lie on the grid). Nested operators in such a stretch
are handled conservatively (``F[a,b]`` then uses the grid times ``k+1+a .. k+b``, so that one
witness serves every sample of ``[t_k, t_{k+1})``).

Big-M. Every free ``x_k`` is bounded by the state box (``state_bounds``; default
``|position| <= 100``, ``|other state| <= 10``) intersected with the interval reachable set
(:mod:`.reach`). Each row's ``M`` is the exact worst case over the box at that time (or the
sample's box), and a predicate constant over it becomes a constant (no binary). Predicates
at known states (``x_0``; the past in MPC) are evaluated numerically; between known grid
states (the MPC past) the samples are not re-checked (they were imposed when planned). The
rows use ``rho + NUMERIC_MARGIN`` (1e-6) so that a solution within HiGHS's tolerances still
satisfies ``h >= rho``.

End-of-grid convention (as in :mod:`stlcontrol.stl.semantics`): windows running past ``K``
are truncated; an empty ``F``/``U`` window is false and an empty ``G`` window true.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...errors import MILPEncodingError, SolverError
from ...stl.ast import (
    Always,
    And,
    Eventually,
    Formula,
    Not,
    Or,
    Predicate,
    TrueF,
    Until,
)
from .affine import describe, state_row
from .reach import reachable_boxes, sample_boxes, state_box
from .rewrite import MULTIPLE_RTOL, grid_steps, polygon_formula

__all__ = ["BETWEEN", "MILPModel", "OBJECTIVES", "bezier_matrices", "check_grid", "encode_milp",
           "nilpotency_index", "sample_count"]

#: Literal codes for constant truth values (column indices are >= 0).
_TRUE = -1
_FALSE = -2

#: Predicates at grid times whose state is known (x_0, or the past in MPC) are evaluated
#: numerically; they count as holding when ``h >= rho_min - KNOWN_TOL``.
KNOWN_TOL = 1e-6

#: Added to ``rho`` in the big-M rows of free states, so that a solution within HiGHS's
#: feasibility tolerances (1e-7 primal) still has ``h(x_k) >= rho`` exactly.
NUMERIC_MARGIN = 1e-6

#: How predicates may be imposed between grid points (``"auto"``: hull if possible).
BETWEEN = ("auto", "hull", "samples", "grid")

#: The objectives :func:`encode_milp` offers.
OBJECTIVES = ("robustness", "input", "none")

#: Upper bound of the robustness margin above ``rho_min`` (a bounded objective; a predicate
#: whose worst case over its box exceeds ``rho_min + DEFAULT_RHO_SPAN`` is constant).
DEFAULT_RHO_SPAN = 1.0


@dataclass(eq=False)
class MILPModel:
    """A MILP ``min c.x  s.t.  row_lower <= A x <= row_upper,  col_lower <= x <= col_upper``.

    Attributes
    ----------
    cost, col_lower, col_upper : numpy.ndarray
        Per column; bounds may be ``+-inf``.
    integer : numpy.ndarray of bool
        Which columns are binary (their bounds are [0, 1]).
    A : scipy.sparse.csc_matrix
    row_lower, row_upper : numpy.ndarray
    x_cols : numpy.ndarray of int, shape (K_plan + 1, n)
        Column of state i at grid time k.
    u_cols : numpy.ndarray of int, shape (K_plan, m)
        Column of input i on [t_k, t_k+1); -1 for steps before the known past (MPC).
    times : numpy.ndarray
        Grid times ``k * grid_dt``, ``k = 0 .. K_plan``.
    grid_dt : float
    K : int
        Grid steps of the specification horizon ``T``.
    k_known : int
        States ``x_0 .. x_k_known`` are fixed (0 unless re-planning with a known past).
    spec, polygon_spec : Formula
        The original formula and the polygon formula that was encoded.
    big_m : numpy.ndarray
        The big-M of every predicate row (for diagnostics).
    setup_time_s : float
        Wall time of the encoding.
    objective : str
        ``"robustness"``, ``"input"`` or ``"none"`` (see :func:`encode_milp`).
    r_col : int
        Column of the robustness margin ``r`` (-1 unless ``objective == "robustness"``).
    between : str
        How predicates are imposed between grid points: ``"grid"`` (not), ``"samples"`` or
        ``"hull"`` (see the module docstring).
    s_cols : numpy.ndarray of int
        Columns ``s >= |u|`` of the L1 input effort (empty for ``objective="none"``).
    d_cols : numpy.ndarray of int
        Columns of the L1 path length over the position states (``path=True``; cost 0: a
        second phase minimises their sum; see :func:`encode_milp`).
    scale : float
        Size of the problem: the widest finite range of a position state in the state box
        (at least 1). A second phase keeps the robustness margin to within a fraction of it.
    sample_dt : float or None
        Step of the samples between grid points (``between == "samples"``).
    n_between_rows : int
        Big-M rows at those samples.
    """

    cost: np.ndarray
    col_lower: np.ndarray
    col_upper: np.ndarray
    integer: np.ndarray
    A: Any
    row_lower: np.ndarray
    row_upper: np.ndarray
    x_cols: np.ndarray
    u_cols: np.ndarray
    times: np.ndarray
    grid_dt: float
    K: int
    k_known: int
    spec: Formula
    polygon_spec: Formula
    big_m: np.ndarray
    setup_time_s: float
    objective: str = "input"
    r_col: int = -1
    sample_dt: float | None = None
    n_between_rows: int = 0
    between: str = "grid"
    s_cols: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    d_cols: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    scale: float = 1.0

    @property
    def n_binaries(self) -> int:
        return int(np.count_nonzero(self.integer))

    @property
    def n_continuous(self) -> int:
        return int(self.integer.size - np.count_nonzero(self.integer))

    @property
    def n_constraints(self) -> int:
        return int(self.row_lower.size)


class _Builder:
    """Collects columns and sparse rows."""

    def __init__(self):
        self.lb: list[float] = []
        self.ub: list[float] = []
        self.cost: list[float] = []
        self.integer: list[bool] = []
        self.ri: list[np.ndarray] = []
        self.ci: list[np.ndarray] = []
        self.vi: list[np.ndarray] = []
        self.rlo: list[float] = []
        self.rhi: list[float] = []

    @property
    def n_cols(self) -> int:
        return len(self.lb)

    def cols(self, count: int, lb, ub, cost=0.0, integer: bool = False) -> np.ndarray:
        start = len(self.lb)
        self.lb.extend(np.broadcast_to(np.asarray(lb, dtype=float), (count,)).tolist())
        self.ub.extend(np.broadcast_to(np.asarray(ub, dtype=float), (count,)).tolist())
        self.cost.extend(np.broadcast_to(np.asarray(cost, dtype=float), (count,)).tolist())
        self.integer.extend([integer] * count)
        return np.arange(start, start + count)

    def row(self, cols, vals, lo: float, hi: float) -> None:
        r = len(self.rlo)
        cols = np.asarray(cols, dtype=np.int64)
        self.ri.append(np.full(cols.size, r, dtype=np.int64))
        self.ci.append(cols)
        self.vi.append(np.asarray(vals, dtype=float))
        self.rlo.append(float(lo))
        self.rhi.append(float(hi))

    def rows(self, r_local, cols, vals, lo, hi) -> None:
        """A block of rows: ``r_local`` numbers them from 0 within the block."""
        base = len(self.rlo)
        lo = np.asarray(lo, dtype=float).ravel()
        hi = np.asarray(hi, dtype=float).ravel()
        self.ri.append(np.asarray(r_local, dtype=np.int64).ravel() + base)
        self.ci.append(np.asarray(cols, dtype=np.int64).ravel())
        self.vi.append(np.asarray(vals, dtype=float).ravel())
        self.rlo.extend(lo.tolist())
        self.rhi.extend(hi.tolist())

    def matrix(self):
        import scipy.sparse as sp

        n_rows, n_cols = len(self.rlo), len(self.lb)
        if self.ri:
            ri, ci, vi = (np.concatenate(v) for v in (self.ri, self.ci, self.vi))
        else:
            ri = ci = np.zeros(0, dtype=np.int64)
            vi = np.zeros(0)
        keep = vi != 0.0
        return sp.coo_matrix((vi[keep], (ri[keep], ci[keep])), shape=(n_rows, n_cols)).tocsc()


@dataclass(frozen=True)
class _Grid:
    """What the encoder needs to know about the time grid and the states on it."""

    K: int
    K_plan: int
    k_known: int
    x_known: np.ndarray
    x_cols: np.ndarray
    u_cols: np.ndarray
    boxes: np.ndarray
    phis: np.ndarray  # (r, n, n): ZOH state matrices of the offsets between grid points
    gammas: np.ndarray  # (r, n, m)
    sboxes: np.ndarray  # (K_plan, r, n, 2)


class _Encoder:
    def __init__(self, b: _Builder, system, grid: _Grid, rho_min: float, r_col: int,
                 rho_max: float, big_m: float, steps):
        self.b = b
        self.system = system
        self.g = grid
        self.K = grid.K
        self.rho_min = rho_min
        self.r_col = r_col
        # A predicate row is surely true when its worst case clears the largest rho it may
        # have to meet: rho_min, or the margin variable's upper bound.
        self.rho_top = (rho_max if r_col >= 0 else rho_min) + NUMERIC_MARGIN
        self.big_m_default = big_m
        self.steps = steps
        self.memo: dict[tuple[int, int, bool], int] = {}
        self.lin: dict[int, tuple[np.ndarray, float]] = {}
        self.big_ms: list[float] = []
        self.n_between_rows = 0
        self.has_samples = grid.phis.shape[0] > 0

    # ---------------------------------------------------------------- Boolean combinations
    def AND(self, lits) -> int:
        out: list[int] = []
        for v in lits:
            if v == _FALSE:
                return _FALSE
            if v != _TRUE and v not in out:
                out.append(v)
        if not out:
            return _TRUE
        if len(out) == 1:
            return out[0]
        z = int(self.b.cols(1, 0.0, 1.0)[0])
        k = len(out)
        self.b.rows(np.repeat(np.arange(k), 2), np.column_stack([np.full(k, z), out]),
                    np.tile([1.0, -1.0], k), np.full(k, -np.inf), np.zeros(k))
        return z

    def OR(self, lits) -> int:
        out: list[int] = []
        for v in lits:
            if v == _TRUE:
                return _TRUE
            if v != _FALSE and v not in out:
                out.append(v)
        if not out:
            return _FALSE
        if len(out) == 1:
            return out[0]
        z = int(self.b.cols(1, 0.0, 1.0)[0])
        self.b.row([z, *out], [1.0] + [-1.0] * len(out), -np.inf, 0.0)
        return z

    # ---------------------------------------------------------------- predicates
    def _linear(self, node: Predicate) -> tuple[np.ndarray, float]:
        got = self.lin.get(id(node))
        if got is None:
            got = state_row(node, self.system)
            self.lin[id(node)] = got
        return got

    def _span(self, k: int, span: bool) -> bool:
        """Whether samples after grid time k exist and are asked for (normalised memo key)."""
        return span and self.has_samples and k < min(self.K, self.g.K_plan)

    def _points(self, a: np.ndarray, b0: float, k: int, span: bool):
        """The affine forms ``cols . vals + c0`` of ``a . x + b0`` at the points of (k, span).

        Yields ``(cols, vals, c0, hmin, hmax, is_sample)`` for free points, and
        ``(None, None, h, h, h, False)`` for a known grid state.
        """
        g = self.g
        if k <= g.k_known:
            h = float(a @ g.x_known[k] + b0)
            yield None, None, h, h, h, False
        else:
            lo, hi = g.boxes[k, :, 0], g.boxes[k, :, 1]
            nz = np.flatnonzero(a)
            hmin = b0 + float(np.sum(np.minimum(a[nz] * lo[nz], a[nz] * hi[nz])))
            hmax = b0 + float(np.sum(np.maximum(a[nz] * lo[nz], a[nz] * hi[nz])))
            yield g.x_cols[k, nz], a[nz], b0, hmin, hmax, False
        if not span or k < g.k_known:
            return  # the MPC past between grid points is not re-checked
        for i in range(g.phis.shape[0]):
            ax, au = a @ g.phis[i], a @ g.gammas[i]
            lo, hi = g.sboxes[k, i, :, 0], g.sboxes[k, i, :, 1]
            hmin = b0 + float(np.sum(np.minimum(a * lo, a * hi)))
            hmax = b0 + float(np.sum(np.maximum(a * lo, a * hi)))
            nu = np.flatnonzero(au)
            if k == g.k_known:
                c0 = b0 + float(ax @ g.x_known[k])
                cols, vals = g.u_cols[k, nu], au[nu]
            else:
                nx = np.flatnonzero(ax)
                cols = np.concatenate([g.x_cols[k, nx], g.u_cols[k, nu]])
                vals = np.concatenate([ax[nx], au[nu]])
                c0 = b0
            yield cols, vals, c0, hmin, hmax, True

    def constant(self, node: Predicate, k: int, span: bool = False) -> int | None:
        """TRUE or FALSE if the predicate's value at (k, span) is already known, else None."""
        if k > self.g.K_plan:
            return _TRUE  # beyond a receding planning window: optimistic (free)
        a, b0 = self._linear(node)
        out: int | None = _TRUE
        for cols, _, _, hmin, hmax, _ in self._points(a, b0, k, span):
            if cols is None:  # known state
                if hmin < self.rho_min - KNOWN_TOL:
                    return _FALSE
                continue
            if hmax < self.rho_min + NUMERIC_MARGIN:
                return _FALSE
            if hmin < self.rho_top:
                out = None
        return out

    def predicate(self, node: Predicate, k: int, span: bool) -> int:
        const = self.constant(node, k, span)
        if const is not None:
            return const
        z = int(self.b.cols(1, 0.0, 1.0, integer=True)[0])
        self._big_m_rows(node, k, span, z)
        return z

    def conjunction(self, preds: list[Predicate], k: int, span: bool) -> int:
        """One binary ``z`` with ``z = 1 => h_i >= rho`` for every predicate."""
        live = []
        for p in preds:
            const = self.constant(p, k, span)
            if const == _FALSE:
                return _FALSE
            if const is None:
                live.append(p)
        if not live:
            return _TRUE
        if len(live) == 1:
            return self(live[0], k, span)
        z = int(self.b.cols(1, 0.0, 1.0, integer=True)[0])
        for p in live:
            self._big_m_rows(p, k, span, z)
        return z

    def _big_m_rows(self, node: Predicate, k: int, span: bool, z: int) -> None:
        a, b0 = self._linear(node)
        rho_const = 0.0 if self.r_col >= 0 else self.rho_min
        for cols, vals, c0, hmin, _, is_sample in self._points(a, b0, k, span):
            if cols is None or hmin >= self.rho_top:
                continue  # a known state (checked by constant) or surely true here
            if math.isfinite(hmin):
                big_m = (self.rho_top - hmin) * (1.0 + 1e-9) + 1e-9
            else:
                big_m = self.big_m_default
            self.big_ms.append(big_m)
            # vals . x + c0 - r >= eps - M (1 - z)  <=>  vals . x - r - M z >= eps - c0 - M
            # (r the margin column, or the constant rho_min moved to the right-hand side).
            cs, vs = [*cols.tolist(), z], [*vals.tolist(), -big_m]
            if self.r_col >= 0:
                cs.append(self.r_col)
                vs.append(-1.0)
            self.b.row(cs, vs, rho_const + NUMERIC_MARGIN - c0 - big_m, np.inf)
            self.n_between_rows += int(is_sample)

    # ---------------------------------------------------------------- formulas
    def __call__(self, node: Formula, k: int, span: bool = False) -> int:
        span = self._span(k, span)
        key = (id(node), k, span)
        out = self.memo.get(key)
        if out is None:
            out = self._encode(node, k, span)
            self.memo[key] = out
        return out

    def _encode(self, node: Formula, k: int, span: bool) -> int:
        """Literal of ``node`` at grid time k, or on all samples of [t_k, t_k+1) if span."""
        K = self.K
        if isinstance(node, Predicate):
            return self.predicate(node, k, span)
        if isinstance(node, TrueF):
            return _TRUE
        if isinstance(node, Not) and isinstance(node.operand, TrueF):
            return _FALSE
        if isinstance(node, And):
            preds = [c for c in node.operands if isinstance(c, Predicate)]
            rest = [c for c in node.operands if not isinstance(c, Predicate)]
            if len(preds) >= 2:
                # A conjunction of linear predicates (a polygon) shares one binary.
                return self.AND([self.conjunction(preds, k, span),
                                 *[self(c, k, span) for c in rest]])
            return self.AND([self(c, k, span) for c in node.operands])
        if isinstance(node, Or):
            # A disjunct already true (e.g. an obstacle edge out of reach) decides it before
            # any binary is made for the others.
            for c in node.operands:
                if isinstance(c, Predicate) and self.constant(c, k, span) == _TRUE:
                    return _TRUE
            return self.OR([self(c, k, span) for c in node.operands])
        if isinstance(node, Always):
            a, b = self.steps[id(node)]
            hi = min(k + b, K)
            # The operand on every sample of [t_k + a, t_k + b] (and up to t_k+1 + b if span).
            return self.AND([self(node.operand, j, j < hi or span)
                             for j in range(k + a, hi + 1)])
        if isinstance(node, Eventually):
            a, b = self.steps[id(node)]
            # One grid witness; with span it must serve every t in [t_k, t_k+1).
            lo = k + a + int(span)
            return self.OR([self(node.operand, j) for j in range(lo, min(k + b, K) + 1)])
        if isinstance(node, Until):
            a, b = self.steps[id(node)]
            lo, hi = k + a + int(span), min(k + b, K)
            if lo > hi:
                return _FALSE
            # right at a grid time t_j in the window, left on every sample of [t_k, t_j].
            pre = self.AND([self(node.left, i, True) for i in range(k, lo)])
            terms = []
            for j in range(lo, hi + 1):
                if pre == _FALSE:
                    break
                terms.append(self.AND([self(node.right, j), pre, self(node.left, j)]))
                pre = self.AND([pre, self(node.left, j, True)])
            return self.OR(terms)
        raise MILPEncodingError(
            f"internal: node {type(node).__name__} `{describe(node)}` is not in negation"
            " normal form"
        )


def check_grid(T: float, grid_dt: float) -> int:
    """``T / grid_dt`` as an int.

    Raises
    ------
    MILPEncodingError
        If either is not a finite positive number or T is not a multiple of grid_dt.
    """
    try:
        T, grid_dt = float(T), float(grid_dt)
    except (TypeError, ValueError):
        raise MILPEncodingError(f"T and grid_dt must be numbers, got {T!r}, {grid_dt!r}") from None
    if not (math.isfinite(T) and T > 0 and math.isfinite(grid_dt) and grid_dt > 0):
        raise MILPEncodingError(f"T and grid_dt must be finite and > 0, got T={T}, "
                                f"grid_dt={grid_dt}")
    q = T / grid_dt
    K = round(q)
    if abs(q - K) > MULTIPLE_RTOL * max(1.0, q):
        raise MILPEncodingError(f"T={T:g} is not a whole multiple of grid_dt={grid_dt:g}")
    return int(K)


def sample_count(grid_dt: float, sample_dt: float | None) -> int:
    """Samples per grid step (``grid_dt / sample_dt``; 1 for None).

    Raises
    ------
    MILPEncodingError
        If ``sample_dt`` is not positive or does not divide ``grid_dt``.
    """
    if sample_dt is None:
        return 1
    try:
        sample_dt = float(sample_dt)
    except (TypeError, ValueError):
        raise MILPEncodingError(f"sample_dt must be a number, got {sample_dt!r}") from None
    if not (math.isfinite(sample_dt) and sample_dt > 0):
        raise MILPEncodingError(f"sample_dt must be finite and > 0, got {sample_dt}")
    q = grid_dt / sample_dt
    r = round(q)
    if r < 1 or abs(q - r) > MULTIPLE_RTOL * max(1.0, q):
        raise MILPEncodingError(
            f"sample_dt={sample_dt:g} must divide grid_dt={grid_dt:g} a whole number of times"
        )
    return int(r)


def nilpotency_index(A: np.ndarray) -> int | None:
    """The smallest ``d >= 1`` with ``A^d = 0``, or None if ``A`` is not nilpotent."""
    A = np.asarray(A, dtype=float)
    scale = max(1.0, float(np.max(np.abs(A), initial=0.0)))
    P = np.eye(A.shape[0])
    for d in range(1, A.shape[0] + 1):
        P = P @ A
        if float(np.max(np.abs(P), initial=0.0)) <= 1e-12 * scale**d:
            return d
    return None


def bezier_matrices(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Bernstein control points ``b_i = P_i x_k + G_i u_k``, ``i = 1 .. d``, of one ZOH step.

    For ``A^d = 0`` the state on ``[t_k, t_k + h]`` with the input held is the polynomial
    ``x(t_k + tau h) = sum_j a_j tau^j``, ``a_j = h^j (A^j x_k + A^(j-1) B u_k) / j!``; its
    Bernstein coefficients are ``b_i = sum_{j <= i} C(i, j) / C(d, j) a_j``, and the curve lies
    in their convex hull. ``b_0 = x_k`` is left out, ``b_d = x_{k+1}``.

    Returns
    -------
    P, G : numpy.ndarray, shapes (d, n, n) and (d, n, m)

    Raises
    ------
    MILPEncodingError
        If ``A`` is not nilpotent.
    """
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    d = nilpotency_index(A)
    if d is None:
        raise MILPEncodingError(
            "between='hull' needs a nilpotent A (e.g. integrator chains); use"
            " between='samples' with sample_dt for this system"
        )
    n, m = B.shape
    X = [np.eye(n)]
    U = [np.zeros((n, m))]
    Apow = np.eye(n)  # A^(j-1)
    for j in range(1, d + 1):
        U.append(h**j * Apow @ B / math.factorial(j))
        Apow = Apow @ A
        X.append(h**j * Apow / math.factorial(j))
    P = np.zeros((d, n, n))
    G = np.zeros((d, n, m))
    for i in range(1, d + 1):
        for j in range(i + 1):
            w = math.comb(i, j) / math.comb(d, j)
            P[i - 1] += w * X[j]
            G[i - 1] += w * U[j]
    return P, G


def _path_columns(b: _Builder, x_cols: np.ndarray, u_cols: np.ndarray, steps, pos: list[int],
                  inner_p: np.ndarray, inner_g: np.ndarray) -> np.ndarray:
    """Columns ``d >= |q_{j+1,i} - q_{j,i}|`` (cost 0) along each step's chain of points
    ``q_0 = x_k``, ``q_j = inner_p[j-1] x_k + inner_g[j-1] u_k``, ``q_last = x_{k+1}``, for
    the position states ``pos``: their sum is the L1 length of the chain."""
    n, m = x_cols.shape[1], u_cols.shape[1]
    eye = np.eye(n)
    d_all = []
    for k in steps:
        # each point as coefficients on (x_k, u_k, x_{k+1})
        points = [(eye, np.zeros((n, m)), np.zeros((n, n)))]
        points += [(inner_p[j], inner_g[j], np.zeros((n, n))) for j in range(len(inner_p))]
        points.append((np.zeros((n, n)), np.zeros((n, m)), eye))
        cols_k = np.concatenate([x_cols[k], u_cols[k], x_cols[k + 1]])
        for (p0, g0, e0), (p1, g1, e1) in zip(points[:-1], points[1:], strict=True):
            diff = np.hstack([p1 - p0, g1 - g0, e1 - e0])  # (n, 2n + m)
            for i in pos:
                d = int(b.cols(1, 0.0, np.inf, cost=0.0)[0])
                row = diff[i]
                nz = np.flatnonzero(row)
                for sign in (1.0, -1.0):  # d - sign * (q_{j+1} - q_j)_i >= 0
                    b.row([d, *cols_k[nz].tolist()], [1.0, *(-sign * row[nz]).tolist()],
                          0.0, np.inf)
                d_all.append(d)
    return np.asarray(d_all, dtype=np.int64)


def encode_milp(system, phi: Formula, x0, T: float, grid_dt: float = 1.0, *, sides: int = 8,
                rho_min: float = 0.0, state_bounds=None, big_m: float = 1e4,
                plan_steps: int | None = None, sample_dt: float | None = None,
                objective: str = "input", rho_max: float | None = None,
                input_weight: float | None = None, between: str = "grid",
                path: bool = False) -> MILPModel:
    """Build the big-M MILP of ``phi`` for a linear system (see the module docstring).

    Parameters
    ----------
    system : ControlAffineSystem
        Must be linear (``system.linear`` not None); discretised exactly at ``grid_dt``.
    phi : Formula
        Linear and ball predicates over the states (and aliases), any operators.
    x0 : array_like, shape (n,) or (k0 + 1, n)
        The initial state, or the known states at grid times ``0 .. k0`` (re-planning with a
        fixed past: those states are fixed, their predicates evaluated numerically, and the
        dynamics start at ``x_k0``).
    T : float
        Horizon in seconds, a multiple of ``grid_dt``: grid ``t_k = k grid_dt``, ``k <= K``.
    grid_dt : float, optional
        Grid step in seconds; every interval bound must be a multiple of it.
    sides : int, optional
        Polygon edges for 2-D balls (see :func:`~.rewrite.polygon_formula`).
    rho_min : float, optional
        Required margin: a predicate counts as true only if ``h >= rho_min``.
    state_bounds : optional
        The state box, enforced as bounds on every free ``x_k`` and used to compute each
        predicate's big-M: None (``|position| <= 100``, ``|other| <= 10``, see
        :func:`~.reach.default_state_bounds`), a number ``r`` (all states in ``[-r, r]``), a
        pair ``(lower, upper)``, an ``(n, 2)`` array, or a mapping state name -> ``r`` or
        ``(lower, upper)`` (unlisted states keep the default). Infinite bounds are allowed.
    big_m : float, optional
        The big-M of predicates whose range over the box is unbounded.
    plan_steps : int, optional
        Plan only ``plan_steps`` grid steps past ``k0`` (receding horizon); predicates later
        than that are treated as satisfiable (optimistic). None: up to ``K``.
    sample_dt : float, optional
        Step of the samples between grid points for ``between="samples"`` (must divide
        ``grid_dt``).
    between : {"grid", "samples", "hull", "auto"}, optional
        Impose the predicates of every ``G`` operand and ``U`` left side also between grid
        points: at the samples ``t_k + i sample_dt`` (``"samples"``), on the Bernstein
        control points of each step (``"hull"``, continuous-time safe, needs a nilpotent
        ``A``), or not (``"grid"``). ``"auto"``: hull if ``A`` is nilpotent, else samples
        (grid if ``sample_dt`` is None). See the module docstring.
    objective : {"input", "robustness", "none"}, optional
        ``"input"``: minimise ``sum_k sum_i |u_k,i|``. ``"robustness"``: maximise the margin
        ``r`` with which every predicate row holds, ``rho_min <= r <= rho_max`` (as stlpy's
        MICP), plus ``input_weight * sum |u|``. ``"none"``: a feasibility problem.
    rho_max : float, optional
        Upper bound of ``r`` (default ``rho_min + 1``).
    input_weight : float, optional
        Weight of ``sum |u|`` with the robustness objective (default 0: none).
    path : bool, optional
        Add the columns of the L1 path length of the position states on the free steps, at
        cost 0 (``MILPModel.d_cols``; a second phase of :func:`~.highs.solve_model`
        minimises their sum): each step's length is measured along ``x_k``, the points
        between grid points (the hull's Bernstein control points, which bound the curve's
        length from above, or the samples of ``sample_dt``) and ``x_{k+1}``.

    Returns
    -------
    MILPModel

    Raises
    ------
    SolverError
        If the system is not linear.
    MILPEncodingError
        On a non-linear non-ball predicate, a predicate on inputs or unknown signals, an
        interval or ``T`` that is not a multiple of ``grid_dt``, bad ``state_bounds``,
        ``sample_dt`` or ``objective``.
    """
    from ...dynamics import exact_zoh

    t_start = time.perf_counter()
    if getattr(system, "linear", None) is None:
        raise SolverError(
            f"system {getattr(system, 'name', system)!r} is not linear (system.linear is None);"
            " the MILP baseline needs linear dynamics xdot = A x + B u"
        )
    if isinstance(phi, str):
        from ...stl.parser import parse

        phi = parse(phi)
    if objective not in OBJECTIVES:
        raise MILPEncodingError(
            f"objective must be one of {', '.join(map(repr, OBJECTIVES))}, got {objective!r}"
        )
    if between not in BETWEEN:
        raise MILPEncodingError(
            f"between must be one of {', '.join(map(repr, BETWEEN))}, got {between!r}"
        )
    K = check_grid(T, grid_dt)
    grid_dt = float(grid_dt)
    n_sub = sample_count(grid_dt, sample_dt)
    A_c, B_c = system.linear
    if between == "auto":
        if nilpotency_index(A_c) is not None:
            between = "hull"
        else:
            between = "grid" if sample_dt is None else "samples"
    if between == "samples" and sample_dt is None:
        raise MILPEncodingError("between='samples' needs sample_dt (the simulation step)")
    rho_min = float(rho_min)
    rho_max = rho_min + DEFAULT_RHO_SPAN if rho_max is None else float(rho_max)
    if objective == "robustness" and not rho_max >= rho_min:
        raise MILPEncodingError(f"rho_max={rho_max:g} must be >= rho_min={rho_min:g}")
    weight = float(input_weight or 0.0) if objective == "robustness" else 1.0
    n, m = system.n, system.m
    x_known = np.atleast_2d(np.asarray(x0, dtype=float))
    if x_known.ndim != 2 or x_known.shape[1] != n or not np.all(np.isfinite(x_known)):
        raise MILPEncodingError(
            f"x0 must be {n} finite numbers (states {list(system.state_names)}) or an array of"
            f" known states of shape (k0 + 1, {n}); got shape {np.shape(x0)}"
        )
    k_known = x_known.shape[0] - 1
    if k_known > K:
        raise MILPEncodingError(f"{k_known + 1} known states but the grid has only {K + 1}")
    K_plan = K if plan_steps is None else min(K, k_known + max(1, int(plan_steps)))
    box = state_box(system, state_bounds)
    if k_known == 0:
        bad = (x_known[0] < box[:, 0]) | (x_known[0] > box[:, 1])
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            raise MILPEncodingError(
                f"x0[{system.state_names[i]}] = {x_known[0, i]:g} is outside the state bounds"
                f" [{box[i, 0]:g}, {box[i, 1]:g}]; widen state_bounds"
            )

    poly = polygon_formula(phi, sides, aliases=system.aliases, dt=grid_dt)
    steps: dict[int, tuple[int, int]] = {}
    for node in poly.walk():
        if isinstance(node, Eventually | Always | Until) and id(node) not in steps:
            steps[id(node)] = (grid_steps(node.a, grid_dt, node),
                               grid_steps(node.b, grid_dt, node))

    Ad, Bd = exact_zoh(A_c, B_c, grid_dt)
    boxes = reachable_boxes(Ad, Bd, system.u_min, system.u_max, x_known, box, K_plan)
    if between == "hull":
        phis, gammas = bezier_matrices(A_c, B_c, grid_dt)
    elif between == "samples" and sample_dt is not None:
        subs = [exact_zoh(A_c, B_c, i * float(sample_dt)) for i in range(1, n_sub)]
        phis = np.array([s[0] for s in subs]).reshape(n_sub - 1, n, n)
        gammas = np.array([s[1] for s in subs]).reshape(n_sub - 1, n, m)
    else:
        phis, gammas = np.zeros((0, n, n)), np.zeros((0, n, m))
    sboxes = sample_boxes(phis, gammas, system.u_min, system.u_max, boxes)

    b = _Builder()
    # States: x_0 .. x_k_known fixed, later ones in the state box (tightened by reachability).
    x_cols = b.cols((K_plan + 1) * n, 0.0, 0.0).reshape(K_plan + 1, n)
    for k in range(K_plan + 1):
        for i in range(n):
            b.lb[x_cols[k, i]] = boxes[k, i, 0]
            b.ub[x_cols[k, i]] = boxes[k, i, 1]
    r_col = -1
    if objective == "robustness":
        r_col = int(b.cols(1, rho_min, rho_max, cost=-1.0)[0])
    # Inputs on the steps still to plan, and s >= |u| for the L1 objective.
    n_u = K_plan - k_known
    u_cols = np.full((K_plan, m), -1, dtype=np.int64)
    s_cols = np.zeros(0, dtype=np.int64)
    if n_u > 0:
        u_new = b.cols(n_u * m, np.tile(system.u_min, n_u), np.tile(system.u_max, n_u))
        u_cols[k_known:] = u_new.reshape(n_u, m)
        # The robustness objective always gets them (cost input_weight, maybe 0): a second
        # phase (``then="input"``) minimises sum |u| on the same model.
        if objective == "robustness" or (objective == "input" and weight > 0):
            s_new = b.cols(n_u * m, 0.0, np.inf, cost=weight)
            s_cols = s_new
            cnt = n_u * m
            rl = np.repeat(np.arange(2 * cnt), 2)
            cols = np.column_stack([np.repeat(s_new, 2), np.repeat(u_new, 2)]).reshape(-1, 2)
            vals = np.tile([[1.0, -1.0], [1.0, 1.0]], (cnt, 1))
            b.rows(rl, cols, vals, np.zeros(2 * cnt), np.full(2 * cnt, np.inf))
        # Dynamics x_{k+1} - Ad x_k - Bd u_k = 0 for k = k_known .. K_plan - 1.
        ks = np.arange(k_known, K_plan)
        nk = ks.size
        # Row (k, i): +1 on x_{k+1,i}, -Ad[i, j] on x_{k,j}, -Bd[i, j] on u_{k,j}.
        r_loc = np.arange(nk * n).reshape(nk, n)
        parts_r = [r_loc.ravel()]
        parts_c = [x_cols[ks + 1].ravel()]
        parts_v = [np.ones(nk * n)]
        parts_r.append(np.repeat(r_loc[:, :, None], n, axis=2).ravel())
        parts_c.append(np.repeat(x_cols[ks][:, None, :], n, axis=1).ravel())
        parts_v.append(np.tile(-Ad, (nk, 1, 1)).ravel())
        parts_r.append(np.repeat(r_loc[:, :, None], m, axis=2).ravel())
        parts_c.append(np.repeat(u_cols[ks][:, None, :], n, axis=1).ravel())
        parts_v.append(np.tile(-Bd, (nk, 1, 1)).ravel())
        b.rows(np.concatenate(parts_r), np.concatenate(parts_c), np.concatenate(parts_v),
               np.zeros(nk * n), np.zeros(nk * n))

    pos = [list(system.state_names).index(nm) for nm in
           (getattr(system, "position_names", ()) or system.state_names)]
    d_cols = np.zeros(0, dtype=np.int64)
    if path and n_u > 0:
        # The chain x_k -> (points between) -> x_{k+1}: the hull's control points (the curve
        # is no longer than its control polygon) or the samples; else the grid states.
        inner_p, inner_g = (phis[:-1], gammas[:-1]) if between == "hull" else (phis, gammas)
        d_cols = _path_columns(b, x_cols, u_cols, range(k_known, K_plan), pos, inner_p,
                               inner_g)
    widths = box[pos, 1] - box[pos, 0]
    widths = widths[np.isfinite(widths)]
    scale = max(1.0, float(widths.max())) if widths.size else 1.0

    grid = _Grid(K=K, K_plan=K_plan, k_known=k_known, x_known=x_known, x_cols=x_cols,
                 u_cols=u_cols, boxes=boxes, phis=phis, gammas=gammas, sboxes=sboxes)
    enc = _Encoder(b, system, grid, rho_min, r_col, rho_max, float(big_m), steps)
    top = enc(poly, 0)
    if top == _FALSE:
        # The formula is false whatever the inputs: an explicitly infeasible row.
        z = int(b.cols(1, 0.0, 0.0)[0])
        b.row([z], [1.0], 1.0, np.inf)
    elif top != _TRUE:
        b.lb[top] = 1.0

    A = b.matrix()
    return MILPModel(
        cost=np.asarray(b.cost), col_lower=np.asarray(b.lb), col_upper=np.asarray(b.ub),
        integer=np.asarray(b.integer, dtype=bool), A=A, row_lower=np.asarray(b.rlo),
        row_upper=np.asarray(b.rhi), x_cols=x_cols, u_cols=u_cols,
        times=np.arange(K_plan + 1) * grid_dt, grid_dt=grid_dt, K=K, k_known=k_known,
        spec=phi, polygon_spec=poly, big_m=np.asarray(enc.big_ms),
        setup_time_s=time.perf_counter() - t_start, objective=objective, r_col=r_col,
        sample_dt=float(sample_dt) if between == "samples" and sample_dt is not None else None,
        n_between_rows=enc.n_between_rows, between=between, s_cols=s_cols,
        d_cols=d_cols, scale=scale,
    )
