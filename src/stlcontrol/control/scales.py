"""Problem scales: the units the controller's numbers are measured in.

Every threshold and weight of the per-step program, the barrier design and the supervisor
is a number relative to these scales, so the same settings solve a problem written in
millimetres or kilometres, in seconds or hours (docs/method.md, "Problem scales"):

* **length** ``l``: the inner size of the smallest target: over the target regions the spec
  describes (discs and boxes under an Eventually, :mod:`~stlcontrol.stl.shapes`), the
  smallest largest-robustness (a disc's radius, half a box's shortest side). For a spec
  whose targets are other sets, the smallest, over the Eventually tasks, of the largest
  robustness the task's conjunction reaches: exactly, by a linear program per disjunct, when
  every predicate of the task is affine in the position states (a turned box, any convex
  polygon: the value is then invariant under rotations and mirror images, as the box rule is),
  else by a small NLP over the position states on the predicates divided by a scale, so that its
  own numbers are unit-free: from ``d0`` (the largest ``|h_j(x0)|``), divided by 10 while the
  smooth value is not positive, then twice by the value found. Without a bounded Eventually
  task, ``d0`` itself; without any term, 1.
* **inputs** ``u_i``: the larger of ``|u_min_i|`` and ``|u_max_i|`` (1 for an unbounded
  input: its units cannot be told).
* **time** ``tau``: the time to cross ``l`` at full input from rest, ``sqrt(l / a)`` where
  the input sets the acceleration of the position states (relative degree 2), ``l / v``
  where it sets their velocity (degree 1), with ``a`` / ``v`` the largest acceleration or
  speed of the positions at the corners of the input box (:func:`travel_scales`).
  Unknown (no position states, an unbounded input): a tenth of the shortest task window,
  else 1.
* **speed** ``l / tau``: the unit of the motion cost and of the tangential reward.

Under a change of length units by ``c`` (lengths, speeds and accelerations times c) ``l`` is
multiplied by c and ``tau`` is unchanged; under a change of time units by ``c`` (times times
c, speeds over c, accelerations over c^2) ``tau`` is multiplied by c and ``l`` unchanged. The
NLP the solvers see is then the same numbers in every unit system.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import ConfigError
from ..stl.ast import And, Formula, Or
from ..stl.shapes import affine_form, spec_regions

#: Most disjuncts the exact (linear-program) rule expands a task's Boolean tree into.
MAX_DISJUNCTS = 64


@dataclass(frozen=True)
class ProblemScales:
    """Length, time and input scales of one problem (see the module docstring).

    Attributes
    ----------
    length : float
        ``l``, in the spec's units of robustness.
    time : float
        ``tau``, in seconds (the spec's time unit).
    inputs : tuple of float
        One scale per input, in its own units.
    rule : str
        Which rule gave the length and the time (recorded in results.json).
    """

    length: float = 1.0
    time: float = 1.0
    inputs: tuple[float, ...] = ()
    rule: str = "unit"

    def __post_init__(self):
        for name in ("length", "time"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not (
                    math.isfinite(v) and v > 0):
                raise ConfigError(f"scales.{name} must be a positive number, got {v!r}")
        vals = tuple(float(u) for u in self.inputs)
        if not all(math.isfinite(u) and u > 0 for u in vals):
            raise ConfigError(f"scales.inputs must be positive numbers, got {self.inputs!r}")
        object.__setattr__(self, "inputs", vals)
        object.__setattr__(self, "length", float(self.length))
        object.__setattr__(self, "time", float(self.time))

    @property
    def speed(self) -> float:
        """``l / tau``."""
        return self.length / self.time

    def input_scale(self, m: int) -> np.ndarray:
        """The input scales as an (m,) array (ones when none were given)."""
        if not self.inputs:
            return np.ones(m)
        if len(self.inputs) != m:
            raise ConfigError(f"scales.inputs has {len(self.inputs)} values for a system"
                              f" with {m} inputs")
        return np.asarray(self.inputs, float)

    @property
    def is_unit(self) -> bool:
        """Whether every scale is 1 (the numbers are in the spec's own units)."""
        return self.length == 1.0 and self.time == 1.0 and all(u == 1.0 for u in self.inputs)

    def to_dict(self) -> dict:
        """The scales as plain numbers (results.json's ``settings.scales``)."""
        return {"length": self.length, "time": self.time, "speed": self.speed,
                "inputs": list(self.inputs), "rule": self.rule}


def input_scales(system) -> tuple[float, ...]:
    """``max(|u_min_i|, |u_max_i|)`` per input, 1 where unbounded or zero."""
    lo = np.abs(np.broadcast_to(np.asarray(system.u_min, float), (system.m,)))
    hi = np.abs(np.broadcast_to(np.asarray(system.u_max, float), (system.m,)))
    rng = np.maximum(lo, hi)
    return tuple(float(u) for u in np.where(np.isfinite(rng) & (rng > 0), rng, 1.0))


def _position_index(system) -> list[int]:
    names = tuple(getattr(system, "position_names", ()) or ()) or tuple(system.state_names)
    return [list(system.state_names).index(n) for n in names]


def _inner_size(region) -> float:
    """Largest robustness inside a target region: a disc's radius, half a box's shortest
    side."""
    if region.shape == "ball":
        return float(region.radius)
    b = region.bounds
    return 0.5 * min(hi - lo for lo, hi in zip(b[::2], b[1::2], strict=True))


def _disjuncts(node: Formula) -> list[list[Formula]] | None:
    """The literals of each disjunct of ``node`` (an NNF tree of And / Or over literals);
    None when it has more than :data:`MAX_DISJUNCTS` or a node of another kind."""
    from ..stl.decompose import is_literal

    if is_literal(node):
        return [[node]]
    if isinstance(node, Or):
        out: list[list[Formula]] = []
        for part in node.operands:
            sub = _disjuncts(part)
            if sub is None or len(out) + len(sub) > MAX_DISJUNCTS:
                return None
            out += sub
        return out
    if isinstance(node, And):
        acc: list[list[Formula]] = [[]]
        for part in node.operands:
            sub = _disjuncts(part)
            if sub is None or len(acc) * len(sub) > MAX_DISJUNCTS:
                return None
            acc = [a + b for a in acc for b in sub]
        return acc
    return None


def affine_largest_robustness(task, position_names) -> float | None:
    """``max_p min_i h_i(p)`` over the best disjunct of the task's conjunction, exactly,
    when every ``h_i`` is affine in the position states: per disjunct the linear program
    ``max t  s.t.  c_i' p + k_i >= t`` (HiGHS through scipy). inf when a disjunct is
    unbounded (a half-plane); None when a predicate is not affine in the positions alone or
    the tree is too large."""
    from scipy.optimize import linprog

    from ..stl.decompose import literal_h

    names = list(position_names)
    alternatives = task.branches or (task.predicates,)
    best = -math.inf
    for conj in alternatives:
        if not conj:
            return math.inf
        disjuncts = _disjuncts(And(tuple(conj)) if len(conj) > 1 else conj[0])
        if disjuncts is None:
            return None
        for literals in disjuncts:
            rows = []
            for lit in literals:
                aff = affine_form(literal_h(lit))
                if aff is None or not set(aff[0]) <= set(names):
                    return None
                rows.append(([aff[0].get(n, 0.0) for n in names], aff[1]))
            if not rows:
                return math.inf
            # variables (p, t): minimise -t subject to -c'p + t <= k
            A = np.array([[-v for v in c] + [1.0] for c, _ in rows])
            k = np.array([k for _, k in rows])
            cost = np.zeros(len(names) + 1)
            cost[-1] = -1.0
            sol = linprog(cost, A_ub=A, b_ub=k, bounds=[(None, None)] * (len(names) + 1),
                          method="highs")
            if sol.status == 3:  # unbounded
                return math.inf
            if sol.status != 0:
                return None
            best = max(best, float(-sol.fun))
    return best


def _largest_robustness(system, task, pos, x0, d0: float) -> float:
    """The task's largest robustness, measured in its own size: from the scale ``d0``, the
    scale is divided by 10 while the smooth value (whose under-approximation is relative to
    the scale) is not positive, then replaced twice by the value found (kept when a
    refinement ends at a local maximum that is not positive)."""
    from . import geometry
    from .terms import build_terms

    scale, value = d0, math.nan
    for _ in range(8):
        terms = build_terms((task,), system, "scale_rho_max", length=scale)
        value = geometry.max_robustness(terms, pos, x0, box=100.0, eta=30.0) * scale
        if not math.isfinite(value) or value > 0:
            break
        scale /= 10.0
    if not (math.isfinite(value) and value > 0):
        return value
    for _ in range(2):
        terms = build_terms((task,), system, "scale_rho_max", length=value)
        refined = geometry.max_robustness(terms, pos, x0, box=100.0, eta=30.0) * value
        if not (math.isfinite(refined) and refined > 0):
            break  # a local maximum of a disjunction from x0: keep the value found
        value = refined
    return value


def length_scale(system, decomposition, x0: np.ndarray) -> tuple[float, str]:
    """``l`` and the rule that gave it (module docstring)."""
    from .terms import build_terms

    x0 = np.asarray(x0, float)
    tasks = tuple(decomposition.tasks)
    if not tasks:
        return 1.0, "no tasks"
    h0 = np.abs(build_terms(tasks, system, "scale_h0").rho_values(x0))
    h0 = h0[np.isfinite(h0) & (h0 > 0)]
    d0 = float(h0.max()) if h0.size else 1.0
    names = tuple(getattr(system, "position_names", ()) or ())
    sizes = [_inner_size(r) for r in spec_regions(decomposition.formula, names)
             if r.kind == "target" and r.shape in ("ball", "box")] if names else []
    sizes = [v for v in sizes if v > 0]
    if sizes:
        return min(sizes), "smallest target"
    pos = _position_index(system)
    best = math.inf
    for task in decomposition.eventually:
        exact = affine_largest_robustness(task, names) if names else None
        value = exact if exact is not None else _largest_robustness(system, task, pos, x0, d0)
        if math.isfinite(value) and value > 0:
            best = min(best, value)
    if math.isfinite(best):
        return best, "smallest target"
    return d0, "largest |h(x0)|"


def problem_scales(system, decomposition, x0) -> ProblemScales:
    """The :class:`ProblemScales` of a problem by the module rule."""

    length, rule = length_scale(system, decomposition, x0)
    speed, accel = travel_scales(system, np.asarray(x0, float))
    if math.isfinite(accel) and accel > 0:
        time, trule = math.sqrt(length / accel), "sqrt(l / a)"
    elif math.isfinite(speed) and speed > 0:
        time, trule = length / speed, "l / v"
    else:
        widths = [t.b - t.a for t in decomposition.tasks if math.isfinite(t.b - t.a)
                  and t.b > t.a]
        time, trule = (0.1 * min(widths), "window / 10") if widths else (1.0, "1 s")
    return ProblemScales(length, time, input_scales(system), f"{rule}; tau = {trule}")


def travel_scales(system, x: np.ndarray) -> tuple[float, float]:
    """(speed, acceleration) of the position states at full input from state x: the largest
    ``|dp/dt|`` over the corners of the input box when the input reaches the positions
    directly (relative degree 1; acceleration nan), else the largest ``|d2p/dt2|`` from rest
    (speed nan). inf when an input bound is infinite; (nan, nan) without position states."""
    names = tuple(getattr(system, "position_names", ()) or ())
    if not names:
        return float("nan"), float("nan")
    pos = [list(system.state_names).index(n) for n in names]
    lo = np.broadcast_to(np.asarray(system.u_min, float), (system.m,))
    hi = np.broadcast_to(np.asarray(system.u_max, float), (system.m,))
    xs = ca.SX.sym("x", system.n)
    g = system.g_casadi(xs)
    lglf = ca.mtimes(ca.jacobian(system.f_casadi(xs)[pos], xs), g)
    fn = ca.Function("scales", [xs], [g[pos, :], lglf])
    gp, a = (np.asarray(v.full()) for v in fn(np.asarray(x, float)))
    rows, index = (gp, 0) if np.abs(gp).max() > 1e-10 else (a, 1)
    if not np.all(np.isfinite(np.concatenate([lo, hi]))):
        value = float("inf")
    else:
        corners = np.array(np.meshgrid(*zip(lo, hi, strict=True))).reshape(system.m, -1)
        value = float(np.linalg.norm(rows @ corners, axis=0).max())
    out = [float("nan"), float("nan")]
    out[index] = value
    return out[0], out[1]

