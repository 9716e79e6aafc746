"""Big-M mixed-integer encoding of STL on a time grid (the MILP baseline's model builder).

The encoding follows Raman et al. (2014), "Model predictive control with signal temporal logic
specifications", and Belta & Sadraddini (2019), "Formal methods for control synthesis: an
optimization perspective":

1. :func:`polygon_formula` puts the formula in negation normal form (negations pushed down to
   the predicates; ``->`` rewritten) and replaces every ball predicate by a polygon: the
   *inscribed* regular polygon for "inside the ball" (a conjunction of half-planes, so the
   polygon formula implies the original) and the *circumscribed* polygon for "outside the
   ball" (a disjunction of "beyond this edge" half-planes). Linear predicates are kept.
2. :func:`encode_milp` compiles the result on the grid ``t_k = k * grid_dt``, ``k = 0 .. K``
   (``K = T / grid_dt``): continuous states ``x_k`` and inputs ``u_k`` tied by the exact
   zero-order-hold dynamics, one binary ``z`` per (linear predicate, time) with the big-M row
   ``a . x_k + b - M (z - 1) >= rho_min`` (``z = 1`` forces ``h(x_k) >= rho_min``), and one
   continuous ``z in [0, 1]`` per Boolean/temporal node and time with the one-sided rows
   ``z <= z_i`` (and) or ``z <= sum_i z_i`` (or); the top node is fixed to 1. In negation
   normal form every node is monotone in its children, so by induction ``z > 0`` implies the
   node holds (sound) and the 0/1 truth values of any satisfying trajectory are a feasible
   assignment (complete): the MILP is feasible iff some input sequence satisfies the polygon
   formula at the grid times. Only predicate variables need to be integer, and a conjunction
   of linear predicates at one time (an inscribed polygon) shares a single binary.
3. The objective is the L1 input effort ``sum_k sum_i |u_k,i|`` (auxiliary ``s >= |u|``).

Big-M. Every free state ``x_k`` is bounded by the state box (``state_bounds``; default
``|position| <= 100``, ``|other state| <= 10``) intersected with the interval reachable set
from the known states under the input bounds (:func:`reachable_boxes`). Each row's ``M`` is
the exact worst case of ``rho_min - h`` over that box at that time, so it is as tight as the
box allows; a predicate that is constant over the box becomes a constant (no binary).
Predicates at known states (``x_0``; the past in MPC) are evaluated numerically. The rows
use ``rho_min + NUMERIC_MARGIN`` (1e-6) so that a solution within HiGHS's tolerances still
satisfies ``h >= rho_min`` at the grid.

End-of-grid convention (as in :mod:`stlcontrol.stl.semantics`): windows running past ``K``
are truncated; an empty ``F``/``U`` window is false and an empty ``G`` window true.

Negation of a predicate flips its comparison (``~(h >= 0)`` becomes ``h <= 0``); the two
differ only where ``h == 0`` exactly. Negation of an Until has no dual operator in the grammar,
so it is expanded on the grid: ``~(l U[a,b] r) = &_{j} (G[j,j] ~r | F[0,j] ~l)`` over the
grid offsets ``j`` of ``[a, b]`` (exact under the truncation convention).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import SolverError, STLError
from ..stl.ast import (
    Always,
    And,
    Eventually,
    Formula,
    Implies,
    Not,
    Or,
    Predicate,
    TrueF,
    Until,
)
from ..stl.expr import BinOp, Call, Const, Expr, Var, Vector

__all__ = [
    "MILPEncodingError",
    "MILPModel",
    "default_state_bounds",
    "encode_milp",
    "linear_form",
    "polygon_formula",
]

#: Relative tolerance for interval bounds (and T) to count as whole multiples of grid_dt.
_MULTIPLE_RTOL = 1e-9

#: Literal codes for constant truth values (column indices are >= 0).
_TRUE = -1
_FALSE = -2

#: Predicates at grid times whose state is known (x_0, or the past in MPC) are evaluated
#: numerically; they count as holding when ``h >= rho_min - KNOWN_TOL``.
KNOWN_TOL = 1e-6

#: Added to ``rho_min`` in the big-M rows of free states, so that a solution within HiGHS's
#: feasibility tolerances (1e-7 primal) still has ``h(x_k) >= rho_min`` exactly.
NUMERIC_MARGIN = 1e-6

_FLIP = {"<=": ">", "<": ">=", ">=": "<", ">": "<="}


class MILPEncodingError(STLError):
    """A formula or problem cannot be encoded as a MILP (non-linear predicate, bad interval)."""


def _describe(node: Any) -> str:
    try:
        return str(node)
    except Exception:  # never fail while reporting an error
        return repr(node)


# --------------------------------------------------------------------------------------------
# Predicate analysis


def _scalar_names(expr: Expr, aliases: Mapping[str, tuple[str, ...]]) -> list[str]:
    names: list[str] = []
    for s in sorted(expr.signals()):
        for c in aliases.get(s, (s,)):
            if c not in names:
                names.append(c)
    return names


def linear_form(expr: Expr, aliases: Mapping[str, tuple[str, ...]] | None = None):
    """Coefficients of an affine scalar expression, or None if it is not affine.

    The expression is built with CasADi on one scalar symbol per signal (an alias maps to the
    list of its components' symbols) and is affine iff its gradient does not depend on the
    symbols (checked symbolically, then at three random points).

    Parameters
    ----------
    expr : Expr
        A scalar expression, typically a predicate function ``Predicate.h``.
    aliases : mapping of str to tuple of str, optional
        Vector signals, e.g. ``{"p": ("x", "y")}``.

    Returns
    -------
    tuple of (dict of str to float, float) or None
        ``(a, b)`` with ``expr = sum_i a[name_i] * name_i + b``, or None if not affine.
    """
    import casadi as ca

    aliases = dict(aliases or {})
    names = _scalar_names(expr, aliases)
    syms = {c: ca.SX.sym(c) for c in names}
    env: dict[str, Any] = dict(syms)
    for s in expr.signals():
        if s in aliases:
            env[s] = [syms[c] for c in aliases[s]]
    value = expr.evaluate(env, backend="casadi")
    if isinstance(value, list):
        raise MILPEncodingError(
            f"expression `{_describe(expr)}` is a vector (an alias used as a scalar?);"
            " predicates must compare scalars"
        )
    value = ca.SX(value)
    x = ca.vertcat(*[syms[c] for c in names]) if names else ca.SX(0, 1)
    grad = ca.gradient(value, x) if names else ca.SX(0, 1)
    if names and ca.depends_on(grad, x):
        return None
    fn = ca.Function("affine_check", [x], [value, grad])
    v0, g0 = fn(np.zeros(len(names)))
    b = float(v0)
    a = np.asarray(g0, dtype=float).ravel()
    if not (math.isfinite(b) and np.all(np.isfinite(a))):
        return None
    rng = np.random.default_rng(12345)
    for _ in range(3):
        p = rng.uniform(-3.0, 3.0, size=len(names))
        v = float(fn(p)[0])
        if not math.isfinite(v) or abs(v - (a @ p + b)) > 1e-8 * (1.0 + abs(v)):
            return None
    return {c: float(a[i]) for i, c in enumerate(names)}, b


@dataclass(frozen=True)
class _Ball:
    names: tuple[str, ...]
    center: tuple[float, ...]
    radius: float
    inside: bool


def _vector_names(e: Expr, aliases, pred) -> tuple[str, ...] | None:
    if isinstance(e, Vector) and all(isinstance(i, Var) for i in e.items):
        return tuple(i.name for i in e.items if isinstance(i, Var))
    if isinstance(e, Var):
        if e.name in aliases:
            return tuple(aliases[e.name])
        raise MILPEncodingError(
            f"predicate `{_describe(pred)}`: signal {e.name!r} is used as a vector but is not a"
            " known alias; pass the system's aliases (e.g. {'p': ('x', 'y')})"
        )
    return None


def _const_vector(e: Expr) -> tuple[float, ...] | None:
    if isinstance(e, Const):
        return (float(e.value),)
    if isinstance(e, Vector) and all(isinstance(i, Const) for i in e.items):
        return tuple(float(i.value) for i in e.items if isinstance(i, Const))
    return None


def _ball_of(pred: Predicate, aliases) -> _Ball | None:
    """Recognise ``norm(v - c) op r`` (and the mirrored ``r op norm(v - c)``)."""
    if isinstance(pred.lhs, Call) and pred.lhs.fn == "norm" and isinstance(pred.rhs, Const):
        call, r, inside = pred.lhs, float(pred.rhs.value), pred.op in ("<=", "<")
    elif isinstance(pred.rhs, Call) and pred.rhs.fn == "norm" and isinstance(pred.lhs, Const):
        call, r, inside = pred.rhs, float(pred.lhs.value), pred.op in (">=", ">")
    else:
        return None
    arg = call.arg
    names = center = None
    if isinstance(arg, BinOp) and arg.op == "-":
        names, center = _vector_names(arg.left, aliases, pred), _const_vector(arg.right)
        if names is None or center is None:  # norm(c - v) is the same ball
            names, center = _vector_names(arg.right, aliases, pred), _const_vector(arg.left)
    else:
        names = _vector_names(arg, aliases, pred)
        center = (0.0,) * len(names) if names is not None else None
    if names is None or center is None:
        return None
    if len(center) == 1 and len(names) > 1:
        center = center * len(names)
    if len(center) != len(names):
        return None
    if not r > 0:
        raise MILPEncodingError(
            f"ball predicate `{_describe(pred)}` has radius {r:g}; the MILP baseline needs r > 0"
        )
    return _Ball(names, center, r, inside)


def _halfplane(names, normal, bound: float, op: str) -> Predicate:
    """``sum_i normal_i * names_i op bound``."""
    terms: Expr | None = None
    for name, a in zip(names, normal, strict=True):
        a = float(a)
        if abs(a) < 1e-12:
            continue
        t = Var(name) if a == 1.0 else Const(a) * Var(name)
        terms = t if terms is None else terms + t
    if terms is None:  # cannot happen for unit normals
        terms = Const(0.0)
    return Predicate(terms, op, Const(float(bound)))


def _ball_formula(ball: _Ball, inside: bool, sides: int) -> Formula:
    """Inscribed polygon (inside) or outside of the circumscribed polygon (outside)."""
    d = len(ball.names)
    c = np.asarray(ball.center, dtype=float)
    if d == 2:
        phis = 2.0 * np.pi * np.arange(sides) / sides
        normals = np.stack([np.cos(phis), np.sin(phis)], axis=1)
        normals[np.abs(normals) < 1e-12] = 0.0
        apothem = ball.radius * math.cos(math.pi / sides) if inside else ball.radius
    else:
        # 1-D: the interval (exact). d >= 3: the inscribed / circumscribed cube.
        normals = np.vstack([np.eye(d), -np.eye(d)])
        apothem = ball.radius / math.sqrt(d) if inside else ball.radius
    parts = []
    for nrm in normals:
        if inside:
            parts.append(_halfplane(ball.names, nrm, float(nrm @ c) + apothem, "<="))
        else:
            parts.append(_halfplane(ball.names, nrm, float(nrm @ c) + apothem, ">="))
    return And(tuple(parts)) if inside else Or(tuple(parts))


def _false() -> Formula:
    return Not(TrueF())


def _join(cls, parts: list[Formula]) -> Formula:
    if len(parts) == 1:
        return parts[0]
    return cls(tuple(parts))


def _steps(value: float, dt: float, node: Eventually | Always | Until) -> int:
    q = value / dt
    k = round(q)
    if abs(q - k) > _MULTIPLE_RTOL * max(1.0, abs(q)):
        op = {Eventually: "F", Always: "G", Until: "U"}[type(node)]
        raise MILPEncodingError(
            f"interval {op}[{node.a:g}, {node.b:g}] is not a whole multiple of grid_dt={dt:g}"
            f" ({value:g} / {dt:g} = {q:.12g}) in `{_describe(node)}`"
        )
    return int(k)


class _Polygoniser:
    def __init__(self, sides: int, aliases, dt: float | None):
        self.sides = sides
        self.aliases = aliases
        self.dt = dt
        self.memo: dict[tuple[int, bool], Formula] = {}
        self.keep: list[Formula] = []  # keep nodes alive so that ids stay unique

    def __call__(self, node: Formula, neg: bool) -> Formula:
        key = (id(node), neg)
        out = self.memo.get(key)
        if out is None:
            out = self._convert(node, neg)
            self.memo[key] = out
            self.keep.append(node)
        return out

    def _convert(self, node: Formula, neg: bool) -> Formula:
        if isinstance(node, Predicate):
            ball = _ball_of(node, self.aliases)
            if ball is not None:
                return _ball_formula(ball, ball.inside != neg, self.sides)
            if linear_form(node.h, self.aliases) is None:
                raise MILPEncodingError(
                    f"predicate `{_describe(node)}` is not linear and not a ball; the MILP"
                    " baseline needs linear predicates or balls `norm([x, y] - [cx, cy]) <= r`"
                    " (or >= r)"
                )
            if not neg:
                return node
            return Predicate(node.lhs, _FLIP[node.op], node.rhs)
        if isinstance(node, TrueF):
            return _false() if neg else node
        if isinstance(node, Not):
            return self(node.operand, not neg)
        if isinstance(node, And | Or):
            cls = (And if isinstance(node, And) else Or) if not neg else (
                Or if isinstance(node, And) else And)
            return _join(cls, [self(c, neg) for c in node.operands])
        if isinstance(node, Implies):
            if neg:
                return And((self(node.left, False), self(node.right, True)))
            return Or((self(node.left, True), self(node.right, False)))
        if isinstance(node, Eventually):
            window = Always if neg else Eventually
            return window(self(node.operand, neg), node.a, node.b)
        if isinstance(node, Always):
            window = Eventually if neg else Always
            return window(self(node.operand, neg), node.a, node.b)
        if isinstance(node, Until):
            if not neg:
                return Until(self(node.left, False), self(node.right, False), node.a, node.b)
            if self.dt is None:
                raise MILPEncodingError(
                    f"the negation of `{_describe(node)}` is expanded on the time grid;"
                    " pass dt= (the grid step) to polygon_formula"
                )
            ja, jb = _steps(node.a, self.dt, node), _steps(node.b, self.dt, node)
            nl, nr = self(node.left, True), self(node.right, True)
            parts: list[Formula] = []
            for j in range(ja, jb + 1):
                tj = j * self.dt
                parts.append(Or((Always(nr, tj, tj), Eventually(nl, 0.0, tj))))
            return _join(And, parts)
        raise MILPEncodingError(f"unsupported formula node {type(node).__name__}")


def polygon_formula(phi: Formula, sides: int = 8, *,
                    aliases: Mapping[str, tuple[str, ...]] | None = None,
                    dt: float | None = None) -> Formula:
    """The polygon formula the MILP encodes: NNF with balls replaced by polygons.

    Parameters
    ----------
    phi : Formula
        Predicates must be linear in the signals or balls ``norm(v - c) <= r`` /
        ``norm(v - c) >= r`` (also mirrored: ``r >= norm(v - c)``, and ``norm(c - v)``),
        with ``v`` a vector of signals ``[x, y]`` or an alias such as ``p``.
    sides : int, optional
        Edges of the regular polygons replacing 2-D balls (>= 3). Inside a ball becomes the
        *inscribed* polygon (a conjunction of half-planes), outside a ball the outside of the
        *circumscribed* polygon (a disjunction), so the result implies ``phi`` (up to the
        boundary ``h == 0`` of negated linear predicates). 1-D balls become the exact interval;
        balls in 3 or more dimensions the inscribed / circumscribed cube.
    aliases : mapping, optional
        Vector signal names, e.g. ``system.aliases`` (``{"p": ("x", "y")}``).
    dt : float, optional
        Grid step; needed only to expand a negated Until (see the module docstring).

    Returns
    -------
    Formula
        An ordinary formula in negation normal form (``Not`` only as ``Not(TrueF())``, the
        constant false) over scalar signals, to be evaluated with
        :mod:`stlcontrol.stl.semantics`.

    Raises
    ------
    MILPEncodingError
        On a predicate that is neither linear nor a ball, ``sides < 3``, a ball of radius
        ``<= 0``, or a negated Until without ``dt``.
    """
    if not isinstance(phi, Formula):
        raise MILPEncodingError(f"expected a formula, got {type(phi).__name__}: {phi!r}")
    if isinstance(sides, bool) or not isinstance(sides, int | np.integer) or sides < 3:
        raise MILPEncodingError(f"sides must be an integer >= 3, got {sides!r}")
    al = {k: tuple(v) for k, v in (aliases or {}).items()}
    return _Polygoniser(int(sides), al, None if dt is None else float(dt))(phi, False)


# --------------------------------------------------------------------------------------------
# The model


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


def default_state_bounds(system) -> np.ndarray:
    """The default state box: ``|position| <= 100`` and ``|other state| <= 10``.

    Parameters
    ----------
    system : ControlAffineSystem

    Returns
    -------
    numpy.ndarray, shape (n, 2)
        Rows ``(lower, upper)`` in the order of ``system.state_names``.
    """
    pos = set(getattr(system, "position_names", ()) or ())
    out = np.empty((system.n, 2))
    for i, name in enumerate(system.state_names):
        r = 100.0 if name in pos else 10.0
        out[i] = (-r, r)
    return out


def _state_bounds(system, state_bounds) -> np.ndarray:
    box = default_state_bounds(system)
    if state_bounds is None:
        return box
    if isinstance(state_bounds, Mapping):
        for name, value in state_bounds.items():
            if name not in system.state_names:
                raise MILPEncodingError(
                    f"state_bounds names unknown state {name!r}; states:"
                    f" {', '.join(system.state_names)}"
                )
            i = system.state_names.index(name)
            if isinstance(value, int | float):
                box[i] = (-abs(float(value)), abs(float(value)))
            else:
                lo, hi = value
                box[i] = (float(lo), float(hi))
    else:
        arr = np.asarray(state_bounds, dtype=float)
        if arr.ndim == 0:
            box[:] = (-abs(float(arr)), abs(float(arr)))
        elif arr.shape == (2,):
            box[:] = arr
        elif arr.shape == (system.n, 2):
            box = arr.copy()
        else:
            raise MILPEncodingError(
                "state_bounds must be None, a number, a (lower, upper) pair, an (n, 2) array or"
                f" a mapping state -> (lower, upper); got shape {arr.shape}"
            )
    if np.any(np.isnan(box)) or np.any(box[:, 0] > box[:, 1]):
        raise MILPEncodingError(f"state_bounds need lower <= upper, got {box.tolist()}")
    return box


class _Encoder:
    def __init__(self, b: _Builder, system, x_cols, x_known, k_known, K, K_plan, boxes,
                 rho_min, big_m, steps):
        self.b = b
        self.system = system
        self.x_cols = x_cols
        self.x_known = x_known
        self.k_known = k_known
        self.K = K
        self.K_plan = K_plan
        self.boxes = boxes
        self.rho_min = rho_min
        self.big_m_default = big_m
        self.steps = steps
        self.memo: dict[tuple[int, int], int] = {}
        self.lin: dict[int, tuple[np.ndarray, float]] = {}
        self.big_ms: list[float] = []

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
    def _linear(self, node: Predicate):
        key = id(node)
        got = self.lin.get(key)
        if got is not None:
            return got
        system = self.system
        form = linear_form(node.h, system.aliases)
        if form is None:
            raise MILPEncodingError(
                f"predicate `{_describe(node)}` is not linear; the MILP baseline needs linear"
                " predicates or balls"
            )
        coeffs, b0 = form
        a = np.zeros(system.n)
        for name, v in coeffs.items():
            if name in system.state_names:
                a[system.state_names.index(name)] += v
            elif name in system.input_names:
                raise MILPEncodingError(
                    f"predicate `{_describe(node)}` reads input {name!r}; the MILP baseline"
                    " supports predicates on states only"
                )
            else:
                known = ", ".join(list(system.state_names) + list(system.aliases))
                raise MILPEncodingError(
                    f"predicate `{_describe(node)}` reads unknown signal {name!r};"
                    f" known signals: {known}"
                )
        got = (a, b0)
        self.lin[key] = got
        return got

    def _range(self, a: np.ndarray, b0: float, k: int) -> tuple[float, float]:
        """Bounds of ``a . x_k + b0`` over the state box at grid time k."""
        lo, hi = self.boxes[k, :, 0], self.boxes[k, :, 1]
        nz = a != 0.0
        hmin = b0 + float(np.sum(np.minimum(a[nz] * lo[nz], a[nz] * hi[nz])))
        hmax = b0 + float(np.sum(np.maximum(a[nz] * lo[nz], a[nz] * hi[nz])))
        return hmin, hmax

    def constant(self, node: Predicate, k: int) -> int | None:
        """TRUE or FALSE if the predicate's value at k is already known, else None."""
        a, b0 = self._linear(node)
        if k <= self.k_known:
            h = float(a @ self.x_known[k] + b0)
            return _TRUE if h >= self.rho_min - KNOWN_TOL else _FALSE
        if k > self.K_plan:
            return _TRUE  # beyond a receding planning window: optimistic (free)
        rho = self.rho_min + NUMERIC_MARGIN
        hmin, hmax = self._range(a, b0, k)
        if hmin >= rho:
            return _TRUE
        if hmax < rho:
            return _FALSE
        return None

    def predicate(self, node: Predicate, k: int) -> int:
        const = self.constant(node, k)
        if const is not None:
            return const
        z = int(self.b.cols(1, 0.0, 1.0, integer=True)[0])
        self._big_m_row(node, k, z)
        return z

    def conjunction(self, preds: list[Predicate], k: int) -> int:
        """One binary ``z`` with ``z = 1 => h_i(x_k) >= rho_min`` for every predicate."""
        live = []
        for p in preds:
            const = self.constant(p, k)
            if const == _FALSE:
                return _FALSE
            if const is None:
                live.append(p)
        if not live:
            return _TRUE
        if len(live) == 1:
            return self(live[0], k)
        z = int(self.b.cols(1, 0.0, 1.0, integer=True)[0])
        for p in live:
            self._big_m_row(p, k, z)
        return z

    def _big_m_row(self, node: Predicate, k: int, z: int) -> None:
        a, b0 = self._linear(node)
        hmin, _ = self._range(a, b0, k)
        rho = self.rho_min + NUMERIC_MARGIN
        if math.isfinite(hmin):
            big_m = (rho - hmin) * (1.0 + 1e-9) + 1e-9
        else:
            big_m = self.big_m_default
        self.big_ms.append(big_m)
        nz = np.flatnonzero(a)
        # a . x_k + b0 >= rho - M (1 - z)   <=>   a . x_k - M z >= rho - b0 - M
        self.b.row([*self.x_cols[k, nz].tolist(), z], [*a[nz].tolist(), -big_m],
                   rho - b0 - big_m, np.inf)

    # ---------------------------------------------------------------- formulas
    def __call__(self, node: Formula, k: int) -> int:
        key = (id(node), k)
        out = self.memo.get(key)
        if out is None:
            out = self._encode(node, k)
            self.memo[key] = out
        return out

    def _encode(self, node: Formula, k: int) -> int:
        K = self.K
        if isinstance(node, Predicate):
            return self.predicate(node, k)
        if isinstance(node, TrueF):
            return _TRUE
        if isinstance(node, Not) and isinstance(node.operand, TrueF):
            return _FALSE
        if isinstance(node, And):
            preds = [c for c in node.operands if isinstance(c, Predicate)]
            rest = [c for c in node.operands if not isinstance(c, Predicate)]
            if len(preds) >= 2:
                # A conjunction of linear predicates (a polygon) shares one binary.
                return self.AND([self.conjunction(preds, k), *[self(c, k) for c in rest]])
            return self.AND([self(c, k) for c in node.operands])
        if isinstance(node, Or):
            # A disjunct already true at k (e.g. an obstacle edge out of reach) decides it
            # before any binary is made for the others.
            for c in node.operands:
                if isinstance(c, Predicate) and self.constant(c, k) == _TRUE:
                    return _TRUE
            return self.OR([self(c, k) for c in node.operands])
        if isinstance(node, Eventually | Always):
            a, b = self.steps[id(node)]
            js = range(k + a, min(k + b, K) + 1)
            if isinstance(node, Eventually):
                return self.OR([self(node.operand, j) for j in js])
            return self.AND([self(node.operand, j) for j in js])
        if isinstance(node, Until):
            a, b = self.steps[id(node)]
            lo, hi = k + a, min(k + b, K)
            if lo > hi:
                return _FALSE
            # phi2 at some j in [k+a, k+b] and phi1 on [k, j] (standard semantics).
            pre = self.AND([self(node.left, i) for i in range(k, lo + 1)])
            terms = []
            for j in range(lo, hi + 1):
                if j > lo:
                    pre = self.AND([pre, self(node.left, j)])
                if pre == _FALSE:
                    break
                terms.append(self.AND([self(node.right, j), pre]))
            return self.OR(terms)
        raise MILPEncodingError(
            f"internal: node {type(node).__name__} `{_describe(node)}` is not in negation"
            " normal form"
        )


def _interval_image(M: np.ndarray, lo: np.ndarray, hi: np.ndarray):
    """Bounds of ``M v`` for ``lo <= v <= hi`` (infinite bounds allowed; ``0 * inf = 0``)."""
    with np.errstate(invalid="ignore"):
        lo_t = np.where(M > 0, M * lo, np.where(M < 0, M * hi, 0.0))
        hi_t = np.where(M > 0, M * hi, np.where(M < 0, M * lo, 0.0))
    return lo_t.sum(axis=1), hi_t.sum(axis=1)


def reachable_boxes(Ad, Bd, u_min, u_max, x_known: np.ndarray, box: np.ndarray,
                    K_plan: int) -> np.ndarray:
    """Per-time state bounds: the known states, then interval reachability within the box.

    ``x_{k+1} = Ad x_k + Bd u_k`` is bounded by interval arithmetic from the bounds of
    ``x_k`` and the input box, and intersected with the state box (which the MILP enforces),
    so the bounds are valid for every feasible trajectory. They tighten big-M early in the
    horizon and fix predicates that cannot change yet.

    Parameters
    ----------
    Ad, Bd : numpy.ndarray
        Discrete-time dynamics.
    u_min, u_max : sequence of float
    x_known : numpy.ndarray, shape (k0 + 1, n)
    box : numpy.ndarray, shape (n, 2)
    K_plan : int

    Returns
    -------
    numpy.ndarray, shape (K_plan + 1, n, 2)
    """
    k0 = x_known.shape[0] - 1
    n = box.shape[0]
    out = np.empty((K_plan + 1, n, 2))
    out[: k0 + 1, :, 0] = x_known[: K_plan + 1]
    out[: k0 + 1, :, 1] = x_known[: K_plan + 1]
    ulo, uhi = _interval_image(np.asarray(Bd, float), np.asarray(u_min, float),
                               np.asarray(u_max, float))
    for k in range(k0, K_plan):
        lo, hi = _interval_image(np.asarray(Ad, float), out[k, :, 0], out[k, :, 1])
        lo, hi = np.maximum(lo + ulo, box[:, 0]), np.minimum(hi + uhi, box[:, 1])
        empty = ~(lo <= hi)  # nothing reachable in the box: keep the box, the MILP is infeasible
        lo[empty], hi[empty] = box[empty, 0], box[empty, 1]
        out[k + 1, :, 0], out[k + 1, :, 1] = lo, hi
    return out


def _check_grid(T: float, grid_dt: float) -> int:
    try:
        T, grid_dt = float(T), float(grid_dt)
    except (TypeError, ValueError):
        raise MILPEncodingError(f"T and grid_dt must be numbers, got {T!r}, {grid_dt!r}") from None
    if not (math.isfinite(T) and T > 0 and math.isfinite(grid_dt) and grid_dt > 0):
        raise MILPEncodingError(f"T and grid_dt must be finite and > 0, got T={T}, "
                                f"grid_dt={grid_dt}")
    q = T / grid_dt
    K = round(q)
    if abs(q - K) > _MULTIPLE_RTOL * max(1.0, q):
        raise MILPEncodingError(f"T={T:g} is not a whole multiple of grid_dt={grid_dt:g}")
    return int(K)


def encode_milp(system, phi: Formula, x0, T: float, grid_dt: float = 1.0, *, sides: int = 8,
                rho_min: float = 0.0, state_bounds=None, big_m: float = 1e4,
                plan_steps: int | None = None) -> MILPModel:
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
        Polygon edges for 2-D balls (see :func:`polygon_formula`).
    rho_min : float, optional
        Required margin: a predicate counts as true at ``t_k`` only if ``h(x_k) >= rho_min``.
    state_bounds : optional
        The state box, enforced as bounds on every free ``x_k`` and used to compute each
        predicate's big-M: None (``|position| <= 100``, ``|other| <= 10``, see
        :func:`default_state_bounds`), a number ``r`` (all states in ``[-r, r]``), a pair
        ``(lower, upper)``, an ``(n, 2)`` array, or a mapping state name -> ``r`` or
        ``(lower, upper)`` (unlisted states keep the default). Infinite bounds are allowed.
    big_m : float, optional
        The big-M of predicates whose range over the box is unbounded.
    plan_steps : int, optional
        Plan only ``plan_steps`` grid steps past ``k0`` (receding horizon); predicates later
        than that are treated as satisfiable (optimistic). None: up to ``K``.

    Returns
    -------
    MILPModel

    Raises
    ------
    SolverError
        If the system is not linear.
    MILPEncodingError
        On a non-linear non-ball predicate, a predicate on inputs or unknown signals, an
        interval or ``T`` that is not a multiple of ``grid_dt``, or bad ``state_bounds``.
    """
    from ..dynamics import exact_zoh

    t_start = time.perf_counter()
    if getattr(system, "linear", None) is None:
        raise SolverError(
            f"system {getattr(system, 'name', system)!r} is not linear (system.linear is None);"
            " the MILP baseline needs linear dynamics xdot = A x + B u"
        )
    if isinstance(phi, str):
        from ..stl.parser import parse

        phi = parse(phi)
    K = _check_grid(T, grid_dt)
    grid_dt = float(grid_dt)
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
    box = _state_bounds(system, state_bounds)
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
            steps[id(node)] = (_steps(node.a, grid_dt, node), _steps(node.b, grid_dt, node))

    A_c, B_c = system.linear
    Ad, Bd = exact_zoh(A_c, B_c, grid_dt)
    boxes = reachable_boxes(Ad, Bd, system.u_min, system.u_max, x_known, box, K_plan)

    b = _Builder()
    # States: x_0 .. x_k_known fixed, later ones in the state box (tightened by reachability).
    x_cols = b.cols((K_plan + 1) * n, 0.0, 0.0).reshape(K_plan + 1, n)
    for k in range(K_plan + 1):
        for i in range(n):
            b.lb[x_cols[k, i]] = boxes[k, i, 0]
            b.ub[x_cols[k, i]] = boxes[k, i, 1]
    # Inputs on the steps still to plan, and s >= |u| for the L1 objective.
    n_u = K_plan - k_known
    u_cols = np.full((K_plan, m), -1, dtype=np.int64)
    if n_u > 0:
        u_new = b.cols(n_u * m, np.tile(system.u_min, n_u), np.tile(system.u_max, n_u))
        u_cols[k_known:] = u_new.reshape(n_u, m)
        s_new = b.cols(n_u * m, 0.0, np.inf, cost=1.0)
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

    enc = _Encoder(b, system, x_cols, x_known, k_known, K, K_plan, boxes, float(rho_min),
                   float(big_m), steps)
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
        setup_time_s=time.perf_counter() - t_start,
    )
