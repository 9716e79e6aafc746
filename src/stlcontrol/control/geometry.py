"""Geometry of the task terms over the position states: best points, the largest
robustness, and the gradients of the composed barrier and robustness.

Every NLP here is solved by IPOPT and its return status is checked:

* :meth:`BestPoints.solve` returns a :class:`PointSolve` that says whether IPOPT succeeded;
  on a failure the point is IPOPT's last iterate when it is finite, else the starting guess,
  and the caller records the failure (the supervisor emits a ``geometry`` event);
* :func:`max_robustness` raises :class:`~stlcontrol.errors.ControllerError` on a failure.

Nothing is cached here beyond what a constructor builds (the compiled NLPs); solved points are
returned to the caller, which keeps them in its explicit state.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ..errors import ControllerError
from .terms import OFF, TermSet, smooth_min_sx

#: The first box of a best-point retry (half-width, units of l), the number of times it may
#: double, and how near its edge (as a fraction of it) an answer counts as on the edge.
BOX_START = 64.0
BOX_DOUBLINGS = 12
BOX_EDGE = 1e-3

_QUIET: dict[str, Any] = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"}


def _state_of(p: ca.SX, pos: list[int], base) -> ca.SX:
    """The state vector with the position states from ``p`` and the others from ``base``."""
    return ca.vertcat(*[p[pos.index(r)] if r in pos else base[r] for r in range(base.numel())])


def _robustness_nlp(terms: TermSet, rows: list[int], pos: list[int], base, eta: float,
                    name: str, options: dict):
    """IPOPT maximising the smooth minimum of ``terms`` rows over the position states, in
    units of the terms' length scale (its variable is the position over ``terms.length``:
    the same numbers in any units)."""
    p = ca.SX.sym("p", len(pos))
    vals = terms.h(_state_of(p * terms.length, pos, base))
    rho = smooth_min_sx(vals[rows], eta)
    return ca.nlpsol(name, "ipopt", {"x": p, "f": -rho}, {**_QUIET, **options})


@dataclass(frozen=True)
class PointSolve:
    """One best-point solve: the position, and how IPOPT ended (``success`` False: the
    position is IPOPT's last iterate, or the starting guess when that is not finite)."""

    position: np.ndarray
    success: bool
    status: str


class BestPoints:
    """For each objective task: where its conjunction's smooth robustness is largest, over
    the position states (the other states at 0), by IPOPT from a given starting guess.

    Parameters
    ----------
    terms : TermSet
        The objective terms.
    tasks : iterable of int
        The objective tasks that may be asked for (their NLPs are built here, once).
    position_index : list of int
    eta : float
        Sharpness of the smooth minimum of the task's terms.
    options : dict, optional
        More CasADi / IPOPT options (e.g. ``{"ipopt.max_iter": 50}``).
    """

    def __init__(self, terms: TermSet, tasks, position_index, eta: float,
                 options: dict | None = None):
        self.position_index = list(position_index)
        self.length = terms.length
        n = terms.h.size_in(0)[0]
        base = ca.DM(np.zeros(n))
        self._nlp = {}
        for i in tasks:
            rows = [j for j, ii in enumerate(terms.task_of_term) if ii == i]
            if rows:
                self._nlp[int(i)] = _robustness_nlp(terms, rows, self.position_index, base,
                                                    eta, f"best_point{i}", options or {})

    def solve(self, i: int, start: np.ndarray) -> PointSolve:
        """Best position of objective task ``i`` from the starting positions ``start``."""
        if i not in self._nlp:
            raise ControllerError(f"objective task {i} has no best-point NLP (known:"
                                  f" {sorted(self._nlp)})")
        nlp = self._nlp[i]
        start = np.asarray(start, float)
        p0 = start / self.length
        out = np.asarray(nlp(x0=p0)["x"]).ravel()
        stats = nlp.stats()
        ok = bool(stats.get("success", False))
        if not ok:
            out, stats, ok = self._bounded(nlp, p0, stats)
        out = out * self.length
        if not ok and not np.all(np.isfinite(out)):
            out = start.copy()
        return PointSolve(out, ok, str(stats.get("return_status", "unknown")))

    @staticmethod
    def _bounded(nlp, p0: np.ndarray, stats):
        """The solve again within a box about the start, grown while the answer is on its
        edge. Far from the target the smooth minimum of affine terms is nearly flat (no
        curvature), and IPOPT's Newton steps run off to infinity ("Diverging_Iterates", a
        door puzzle 200 l from its key); within bounds the barrier keeps each step finite.
        The objective is concave for affine terms, so the boxed solve is well posed."""
        radius = BOX_START
        x, last = p0, stats
        for _ in range(BOX_DOUBLINGS):
            sol = np.asarray(nlp(x0=x, lbx=p0 - radius, ubx=p0 + radius)["x"]).ravel()
            last = nlp.stats()
            if not bool(last.get("success", False)) or not np.all(np.isfinite(sol)):
                return sol, last, False
            if np.max(np.abs(sol - p0)) < (1.0 - BOX_EDGE) * radius:
                return sol, last, True
            x, radius = sol, 2.0 * radius
        return x, last, False


def max_robustness(terms: TermSet, position_index, x0: np.ndarray, box: float,
                   eta: float, max_iter: int = 100) -> float:
    """Largest smooth robustness of all of ``terms`` over the position states (others at
    x0), within ``box`` (in units of ``terms.length``) of x0; inf when it reaches ``box / 2``
    (unbounded there). The value is in the terms' units.

    Raises
    ------
    ControllerError
        IPOPT did not succeed; the message gives its return status.
    """
    pos = list(position_index)
    x0 = np.asarray(x0, float)
    solver = _robustness_nlp(terms, list(range(terms.n_terms)), pos, ca.SX(x0), eta,
                             "rho_max", {"ipopt.max_iter": max_iter})
    start = x0[pos] / terms.length
    sol = solver(x0=start, lbx=start - box, ubx=start + box)
    stats = solver.stats()
    if not stats.get("success", False):
        names = ", ".join(t.name for t in terms.tasks)
        raise ControllerError(f"the largest robustness of {names} was not found: IPOPT ended"
                              f" with {stats.get('return_status', 'unknown')!r} from x0 ="
                              f" {x0.tolist()}")
    val = float(-sol["f"])
    if val > box / 2:  # the robustness grows without bound (a half-plane): no cap from it
        return float("inf")
    return val


def gradient_functions(cbf_terms: TermSet, ev_terms: TermSet, eta: float, pos: list[int]):
    """CasADi functions ``b_grad(x, gamma, mask) -> (b, db/dpos)`` (the composed barrier of
    the rows on) and ``rho_grad(x, ev_mask) -> (rho, drho/dpos)`` (the smooth robustness of
    the Eventually terms on)."""
    n = cbf_terms.h.size_in(0)[0]
    x = ca.SX.sym("x", n)
    gam = ca.SX.sym("gam", cbf_terms.n_terms)
    mask = ca.SX.sym("mask", cbf_terms.n_terms)
    b = smooth_min_sx(cbf_terms.h(x) - gam + (1 - mask) * OFF, eta)
    em = ca.SX.sym("em", ev_terms.n_terms)
    r = smooth_min_sx(ev_terms.h(x) + (1 - em) * OFF, eta)
    return (ca.Function("b_grad", [x, gam, mask], [b, ca.jacobian(b, x)[pos]]),
            ca.Function("rho_grad", [x, em], [r, ca.jacobian(r, x)[pos]]))
