"""CasADi building blocks shared by the controllers: predicate terms, smooth min/max, masks.

A *term* is one top-level conjunct of one task i: a predicate function h_ij when the conjunct
is a literal (a task's conjunction contributes one term per predicate, as in the paper), or
the composed value of a Boolean tree (:func:`compose`) when it has a disjunction in it.

Composition along the tree (docs/method.md, "Beyond the paper's fragment"): a conjunction of
k values is the smooth minimum :func:`smooth_min_sx`, a disjunction the *under-approximating*
smooth maximum :func:`smooth_max_under_sx`, both with the same eta. With ``L = ln(k) / eta``::

    min(v) - L <= smooth_min(v)       <= min(v)
    max(v) - L <= smooth_max_under(v) <= max(v)

Both are monotone in every argument, so by induction on the tree the composed value is at
most the true robustness of the tree (and at least the true robustness minus the sum of the
L of the nodes on the longest root-to-leaf path). ``composed >= 0`` therefore implies that the
Boolean formula holds, which is what a barrier needs.

Terms of inactive tasks are switched off by adding a large constant (``OFF``) before the
smooth minimum, so one NLP built once serves every activity pattern:
exp(-eta * OFF) underflows to exactly 0 after the shift, which is the same as removing the
term.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from ..errors import ControllerError
from ..stl.decompose import Task
from ..stl.expr import SOLVER_NORM_EPS

#: Sharpness of the smooth min/max inside a Boolean tree term. Sharper than the eta of 10 that
#: composes terms: the tree's ln(k)/eta is paid in full where one branch dominates (outside a
#: box, away from its corners), and at 10 a box costs 0.14 m of clearance, which closes
#: stlpy's NarrowPassage (0.5 m wide); at 30 it is 0.046 m, with corners rounded over ~3 cm.
TREE_ETA = 30.0

#: Offset that switches a term off inside a smooth minimum.
OFF = 1.0e4


def smooth_min_sx(values: ca.SX, eta: float) -> ca.SX:
    """Stable shifted log-sum-exp under-approximation of min (eq. 9).

    ``m - (1/eta) ln sum exp(-eta (v - m))`` with ``m = min(v)``: equal to the paper's form
    for any m, and no term overflows however far the state runs.
    """
    if values.numel() == 1:
        return values
    m = ca.mmin(values)
    return m - ca.log(ca.sum1(ca.exp(-eta * (values - m)))) / eta


def smooth_min_np(values, eta: float) -> float:
    """:func:`smooth_min_sx` on numbers: ``m - (1/eta) ln sum exp(-eta (v - m))``,
    ``m = min(v)`` (the same expression, evaluated by numpy)."""
    v = np.asarray(values, float)
    m = v.min()
    return float(m - np.log(np.exp(-eta * (v - m)).sum()) / eta)


def smooth_max_under_sx(values: ca.SX, eta: float) -> ca.SX:
    """Log-sum-exp maximum shifted down by ln(k)/eta: an under-approximation of max.

    ``M + (1/eta) ln sum exp(eta (v - M)) - ln(k)/eta`` with ``M = max(v)``; the log-sum-exp
    lies in ``[max, max + ln(k)/eta]``, so the shifted value lies in ``[max - ln(k)/eta, max]``.
    """
    k = values.numel()
    if k == 1:
        return values
    m = ca.mmax(values)
    return m + ca.log(ca.sum1(ca.exp(eta * (values - m)))) / eta - np.log(k) / eta


#: Barrier terms of polytope obstacles as smooth signed distances (:func:`compose`).
POLYTOPE_BARRIERS = False
#: Smoothing length (in units of the length scale) of the signed distance to a polytope
#: (:func:`polytope_distance_sx`): the barrier is conservative by about 0.4 of it.
POLYTOPE_EPS = 0.02


def _affine_normal(val: ca.SX) -> float | None:
    """The gradient norm of ``val`` when it is affine in its symbols (else None)."""
    syms = ca.symvar(val)
    if not syms:
        return None
    v = ca.vertcat(*syms)
    grad = ca.jacobian(val, v)
    if ca.depends_on(grad, v):
        return None
    norm = float(np.linalg.norm(np.asarray(ca.DM(ca.evalf(grad))).ravel()))
    return norm if norm > 0 else None


def polytope_distance_sx(values: ca.SX, eps: float) -> ca.SX:
    """Smooth signed distance to the outside of the polytope ``{all d_i <= 0}`` from
    half-plane distances ``d_i`` (unit normals): ``sqrt(sum pos(d_i)^2) + min(0, max d_i)``
    with ``pos(d) = (d + sqrt(d^2 + eps^2)) / 2`` and the square root and the min smoothed
    on ``eps``. Outside it is the Euclidean distance where the normals are orthogonal (a
    box), the distance to the nearest face elsewhere; inside, the largest ``d_i``. Its sign
    is the sign of ``max d_i`` up to a band of about ``0.4 eps`` outside the polytope (so it
    is conservative), and it is smooth everywhere: a barrier on it does not ask for braking
    when the robot passes a corner along a face, which the maximum of the half-planes does
    (the face ahead of the corner counts as approached until the corner is passed)."""

    def pos(d):
        return 0.5 * (d + ca.sqrt(d * d + eps * eps))

    outside = ca.sqrt(ca.sumsqr(pos(values)) + eps * eps) - eps
    m = ca.mmax(values)
    return outside - pos(-m)


def compose(node, env: dict, eta: float, exact: bool = False,
            smooth_norm: float | None = None, length: float = 1.0,
            polytope: bool = False):
    """CasADi value of a Boolean tree in NNF: literals evaluated (divided by ``length``,
    the problem's length scale, so that ``eta`` is unit-free), ``&`` a smooth minimum, ``|``
    the under-approximating smooth maximum (``exact``: the true min and max, and exact
    norms). ``smooth_norm``: the literals' norms smoothed on that length (spec units) so that
    the value stays a lower bound (``Expr.evaluate(..., smooth_norm=...)``); ignored when
    ``exact``. ``polytope``: an ``|`` of affine literals (the outside of a polytope, e.g.
    ``!box``) is the smooth signed distance :func:`polytope_distance_sx` instead of the
    smooth maximum (barrier terms: not a lower bound of the robustness, but of the same sign
    up to a thin conservative band)."""
    from ..stl.ast import And, Or
    from ..stl.decompose import is_literal, literal_h

    if is_literal(node):
        if exact or smooth_norm is None:
            val = literal_h(node).evaluate(env, "casadi")
        else:
            val = literal_h(node).evaluate(env, "casadi", smooth_norm=smooth_norm)
        val = ca.SX(val) if not isinstance(val, ca.SX) else val
        return val / length if length != 1.0 else val
    if isinstance(node, And | Or):
        vals = ca.vertcat(*[compose(c, env, eta, exact, smooth_norm, length, polytope)
                            for c in node.operands])
        if (polytope and not exact and isinstance(node, Or) and len(node.operands) > 1
                and all(is_literal(c) for c in node.operands)):
            norms = [_affine_normal(vals[i]) for i in range(vals.numel())]
            if all(n is not None for n in norms):
                unit = vals / ca.DM([float(n) for n in norms if n is not None])
                return polytope_distance_sx(unit, POLYTOPE_EPS)
        if exact:
            return ca.mmin(vals) if isinstance(node, And) else ca.mmax(vals)
        return smooth_min_sx(vals, eta) if isinstance(node, And) else (
            smooth_max_under_sx(vals, eta))
    raise TypeError(f"cannot compose `{node}`: not a Boolean formula in negation normal form")


@dataclass(frozen=True)
class TermSet:
    """The predicate functions of a list of tasks, flattened into one vector.

    Attributes
    ----------
    tasks : tuple of Task
    task_of_term : numpy int array
        ``task_of_term[j]`` is the index (into ``tasks``) of the task term j belongs to.
    h : casadi.Function
        ``h(x) -> (n_terms, 1)``: every term's value (a tree composed smoothly, see
        :func:`compose`: a lower bound of its robustness), divided by ``length``.
    rho : casadi.Function
        The same with the true min and max: every term's robustness, divided by ``length``.
    length : float
        The length scale the values are measured in (1: the spec's own units).
    """

    tasks: tuple[Task, ...]
    task_of_term: np.ndarray
    h: ca.Function
    rho: ca.Function | None = None
    length: float = 1.0

    @property
    def n_terms(self) -> int:
        return int(self.task_of_term.size)

    @cached_property
    def _h_buffered(self):
        # Called every step: through a buffer (~1 us) rather than a DM call (~45 us).
        from .codegen import buffered_function

        call, (x_arg,), out, _ = buffered_function(self.h, compile_=False)
        return call, x_arg, out

    @cached_property
    def _rho_buffered(self):
        from .codegen import buffered_function

        call, (x_arg,), out, _ = buffered_function(self.rho or self.h, compile_=False)
        return call, x_arg, out

    def rho_values(self, x: np.ndarray) -> np.ndarray:
        """Every term's exact robustness at state x (a new array)."""
        call, x_arg, out = self._rho_buffered
        x_arg[:] = x
        call()
        return out.copy()

    def values(self, x: np.ndarray) -> np.ndarray:
        """Every term's value at state x (a new array; the same as ``h(x)``, faster)."""
        call, x_arg, out = self._h_buffered
        x_arg[:] = x
        call()
        return out.copy()

    def task_robustness(self, x: np.ndarray) -> np.ndarray:
        """Robustness of each task's conjunction at state x (min over its terms; exact, not
        the smooth lower bound the solver sees)."""
        vals = self.rho_values(x)
        out = np.full(len(self.tasks), np.inf)
        for j, i in enumerate(self.task_of_term):
            out[i] = min(out[i], vals[j])
        return out

    def term_mask(self, task_active: np.ndarray) -> np.ndarray:
        """Per-term 0/1 mask from a per-task boolean array."""
        return np.asarray(task_active, dtype=float)[self.task_of_term] if self.n_terms else (
            np.zeros(0)
        )


def build_terms(tasks: tuple[Task, ...], system, name: str, eta: float = TREE_ETA,
                length: float = 1.0, polytope: bool = False) -> TermSet:
    """Compile the terms of ``tasks`` for ``system`` into CasADi Functions.

    ``eta`` is the sharpness of the smooth min/max inside a tree term (literal terms do not
    use it; the program composes terms with its own eta1/eta2), on values divided by
    ``length`` (the problem's length scale, :mod:`~.scales`; 1 keeps the spec's units).
    ``polytope``: the solver's value of the outside of a polytope is its smooth signed
    distance (:func:`compose`; barrier terms).
    """
    length = float(length)
    if not (np.isfinite(length) and length > 0):
        raise ControllerError(f"the length scale must be a positive number, got {length!r}")
    x = ca.SX.sym("x", system.n)
    env = system.signal_env(x)
    exprs = []
    exact = []
    owner = []
    for i, task in enumerate(tasks):
        for conjunct in task.predicates:
            unknown = conjunct.signals() - set(env)
            if unknown:
                raise ControllerError(
                    f"task {task.name!r} reads {sorted(unknown)}, which system "
                    f"{system.name!r} does not have; its signals are {sorted(env)}"
                )
            # the solver's value: a smooth lower bound (trees composed smoothly, norms
            # smoothed); the exact robustness is kept apart for deciding when a task is met
            exprs.append(compose(conjunct, env, eta, smooth_norm=SOLVER_NORM_EPS * length,
                                 length=length, polytope=polytope))
            exact.append(compose(conjunct, env, eta, exact=True, length=length))
            owner.append(i)
    out = ca.vertcat(*exprs) if exprs else ca.SX(0, 1)
    out_exact = ca.vertcat(*exact) if exact else ca.SX(0, 1)
    return TermSet(tuple(tasks), np.asarray(owner, dtype=int), ca.Function(name, [x], [out]),
                   ca.Function(name + "_rho", [x], [out_exact]), length)
