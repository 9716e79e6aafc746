"""The per-step nonlinear program (eq. 18), built once and solved with parameters by IPOPT.

Decision variables: the inputs ``u_0 .. u_{N-1}`` over a prediction horizon of N steps of
``step_dt`` seconds (single shooting through the exact or RK4 discretisation), and one slack
``s_k >= 0`` per CBF row with an exact (L1) penalty. N = 1 is the paper's one-step program.

Objective::

    (1/N) sum_k u_k' Q u_k
      + (K_F w/N) sum_{k=1..N} 1/2 max(0, r* - rho~(x_k))^2    (attractive potential, eq. 11/14)
      + penalty * sum_k s_k

where rho~ is the shifted log-sum-exp smooth minimum (eta_1) of the active Eventually terms and
r* is the target robustness (rho(True) = 1 in the paper). The paper's eq. (15) uses
|r* - rho~|, whose kink at rho~ = r* gives gradient methods a non-smooth objective; the square
(its eq. 11) is smooth, and the one-sided max stops the pull once the target is reached.
w in [1, ``pull_max``] is a per-step parameter set by the supervisor
(:func:`~stlcontrol.control.supervisor.pull_weight`): a pull that grows as a deadline nears.

CBF rows, on the composed b(x, t) = smoothmin_eta2(h_j(x) - gamma_j(t)) of the active terms:

* ``hocbf`` (Xiao and Belta): with relative degree 1, ``db/dt + k1 b >= -s``; with relative
  degree 2 (position predicates of a double integrator, where L_g b = 0 and the paper's eq. 17
  has no u in it), ``psi1 = db/dt + k1 b`` and ``dpsi1/dt + k2 psi1 >= -s``. Total time
  derivatives, the explicit dependence through gamma(t) included, come from CasADi. The
  condition is imposed at every stage of the horizon on the predicted state.
* ``dcbf`` (Zeng, Zhang and Sreenath): ``b(x_{k+1}, t_{k+1}) >= (1 - g) b(x_k, t_k) - s`` on
  every stage. u reaches position only through dt^2/2 per step, so this needs a horizon long
  enough to brake.

Time enters through parameters: gamma_j and its first two derivatives at each stage time, and
a 0/1 activity mask per term and stage.

``ProgramConfig.solver`` chooses who solves it: IPOPT (default, the reference) or the SQP
real-time iteration of :mod:`stlcontrol.control.sqp`, which reads the symbolic pieces kept
here (``w``, ``p``, ``J``, ``residuals``, ``g``, bounds) and returns the same dict.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from ..errors import ConfigError, ControllerError

if TYPE_CHECKING:
    from .sqp import SQPSolver

from .terms import OFF, TermSet, smooth_min_sx

CBF_KINDS = ("hocbf", "dcbf", "none")
#: HOCBF row layouts: one row per relative degree on the composed b, or one row per term.
CBF_ROWS = ("composed", "per_term")
#: Solvers of the per-step program: IPOPT (the reference) or the SQP real-time-iteration
#: fast path of :mod:`stlcontrol.control.sqp`.
SOLVERS = ("ipopt", "sqp")

DEFAULT_IPOPT = {
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "print_time": False,
    "ipopt.max_iter": 200,
    "ipopt.tol": 1e-6,
    "ipopt.acceptable_tol": 1e-4,
    "ipopt.acceptable_iter": 5,
    "ipopt.warm_start_init_point": "yes",
    "ipopt.warm_start_bound_push": 1e-6,
    "ipopt.warm_start_mult_bound_push": 1e-6,
    "ipopt.mu_init": 1e-3,
    # Measured on `paper`: half the iterations of the monotone strategy after a warm start
    # (1.2 against 2.3 per step), the same trajectory.
    "ipopt.mu_strategy": "adaptive",
}


@dataclass(frozen=True)
class ProgramConfig:
    """Numbers of the per-step program (see the module docstring for their roles)."""

    horizon: int = 10
    step_dt: float | None = None  # None: the controller's control period dt
    cbf: str = "hocbf"
    K_F: float = 1.0
    K_v: float = 1.0
    eta1: float = 10.0
    eta2: float = 10.0
    Q: tuple[float, ...] = (1.0,)
    target: float = 1.0
    k1: float = 1.0
    k2: float = 1.0
    dcbf_rate: float = 0.3
    slack_penalty: float = 1.0e4
    #: HOCBF rows: one per relative degree on the composed b ("composed"), or one per
    #: barrier term ("per_term").
    cbf_rows: str = "composed"
    #: States whose predicted speed the motion cost K_v penalises; None: the system's
    #: ``position_names`` (all states when it has none).
    motion_states: tuple[str, ...] | None = None
    ipopt: dict = field(default_factory=dict)
    solver: str = "ipopt"
    sqp: dict = field(default_factory=dict)  # options of the SQP path (see control/sqp.py)
    #: Largest multiplier w of the potential the supervisor may set as a deadline nears
    #: (docs/method.md "Defaults"); 1 keeps the potential's weight fixed at K_F.
    pull_max: float = 4.0

    def __post_init__(self):
        if self.cbf not in CBF_KINDS:
            raise ConfigError(f"cbf must be one of {CBF_KINDS}, got {self.cbf!r}")
        if self.cbf_rows not in CBF_ROWS:
            raise ConfigError(f"cbf_rows must be one of {CBF_ROWS}, got {self.cbf_rows!r}")
        if self.solver not in SOLVERS:
            raise ConfigError(f"solver must be one of {SOLVERS}, got {self.solver!r}")
        from .sqp import sqp_options

        sqp_options(self.sqp)  # checked whichever solver is chosen: a typo fails early
        if (isinstance(self.horizon, bool) or not isinstance(self.horizon, int | np.integer)
                or self.horizon < 1):
            raise ConfigError(f"horizon must be a positive integer, got {self.horizon!r}")
        if not (np.isfinite(self.K_v) and self.K_v >= 0):
            raise ConfigError(f"K_v must be a number >= 0, got {self.K_v!r}")
        for name in ("step_dt", "K_F", "k1", "k2", "slack_penalty"):
            v = getattr(self, name)
            if name == "step_dt" and v is None:
                continue
            if not (np.isfinite(v) and v > 0):
                raise ConfigError(f"{name} must be a positive number, got {v!r}")
        for name in ("eta1", "eta2"):
            # A switched-off term sits OFF = 1e4 above the others; eta * OFF must be large
            # for it to drop out of the smooth minimum (exp(-100) ~ 4e-44).
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0.01):
                raise ConfigError(f"{name} must be a number >= 0.01, got {v!r}")
        if not (np.isfinite(self.pull_max) and self.pull_max >= 1):
            raise ConfigError(f"pull_max must be a number >= 1, got {self.pull_max!r}")
        if not np.isfinite(self.target):
            raise ConfigError(f"target must be a finite number, got {self.target!r}")
        q = np.atleast_1d(np.asarray(self.Q, dtype=float))
        if q.ndim != 1 or q.size < 1 or not np.all(np.isfinite(q)) or not np.all(q > 0):
            raise ConfigError(f"Q must be positive numbers (the diagonal of Q), got {self.Q!r}")
        if not (0 < self.dcbf_rate <= 1):
            raise ConfigError(f"dcbf_rate must lie in (0, 1], got {self.dcbf_rate!r}")
        if self.motion_states is not None:
            names = self.motion_states
            if isinstance(names, str) or not all(isinstance(n, str) for n in names):
                raise ConfigError(f"motion_states must be a list of state names, got {names!r}")
            object.__setattr__(self, "motion_states", tuple(names))


def motion_state_names(system, config: ProgramConfig) -> tuple[str, ...]:
    """The states of the motion cost: ``config.motion_states``, else the system's
    ``position_names``, else every state. An unknown name is a ControllerError."""
    names = config.motion_states
    if names is None:
        names = tuple(getattr(system, "position_names", ()) or ()) or tuple(system.state_names)
    unknown = [n for n in names if n not in system.state_names]
    if unknown:
        raise ControllerError(f"motion_states {list(unknown)} are not states of system"
                              f" {system.name!r}; its states are {list(system.state_names)}")
    return tuple(names)


def relative_degrees(system, terms: TermSet, samples: int = 16, seed: int = 0) -> np.ndarray:
    """Relative degree (1 or 2) of every CBF term, checked on random states.

    Degree 1 where L_g h is nonzero at some sample, degree 2 where L_g h vanishes at every
    sample but L_g L_f h does not. A term of higher degree (or with no input in its first two
    derivatives) cannot be enforced by these CBFs and raises a ValueError naming it.
    """
    if terms.n_terms == 0:
        return np.zeros(0, dtype=int)
    x = ca.SX.sym("x", system.n)
    h = terms.h(x)
    f, g = system.f_casadi(x), system.g_casadi(x)
    dh = ca.jacobian(h, x)
    lg = ca.mtimes(dh, g)
    lglf = ca.mtimes(ca.jacobian(ca.mtimes(dh, f), x), g)
    fn = ca.Function("lie", [x], [dh, lg, lglf])
    rng = np.random.default_rng(seed)
    m0 = np.zeros(terms.n_terms)
    m1 = np.zeros(terms.n_terms)
    m2 = np.zeros(terms.n_terms)
    for _ in range(samples):
        d, a, b = fn(rng.normal(scale=5.0, size=system.n))
        m0 = np.maximum(m0, np.max(np.abs(d.full()), axis=1))
        m1 = np.maximum(m1, np.max(np.abs(a.full()), axis=1))
        m2 = np.maximum(m2, np.max(np.abs(b.full()), axis=1))
    deg = np.where(m1 > 1e-10, 1, np.where(m2 > 1e-10, 2, 0))
    bad = np.flatnonzero(deg == 0)
    if bad.size:
        j = int(bad[0])
        task = terms.tasks[terms.task_of_term[j]]
        k = j - int(np.flatnonzero(terms.task_of_term == terms.task_of_term[j])[0])
        pred = task.predicates[k]
        if m0[j] <= 1e-10:
            why = "does not depend on the state (a constant predicate); remove it"
        else:
            why = (f"has relative degree above 2 on system {system.name!r}: no input appears"
                   " in its first two time derivatives, so the CBFs here cannot enforce it")
        raise ControllerError(f"predicate `{pred}` of task {task.name!r} {why}")
    return deg


def relative_degree(system, terms: TermSet, samples: int = 16, seed: int = 0) -> int:
    """The largest relative degree of the terms (1 when there are none)."""
    deg = relative_degrees(system, terms, samples, seed)
    return int(deg.max()) if deg.size else 1


class StepProgram:
    """One NLP of eq. (18) for a system, objective terms and CBF terms; solve it with data.

    Parameters
    ----------
    system : ControlAffineSystem
    objective_terms : TermSet
        Eventually terms for the potential field (may have no terms).
    cbf_terms : TermSet
        Terms enforced by the CBF rows (may have no terms).
    config : ProgramConfig
    """

    def __init__(self, system, objective_terms: TermSet, cbf_terms: TermSet,
                 config: ProgramConfig, discrete_fn: ca.Function, warm_shift: int = 1):
        if config.step_dt is None:
            raise ConfigError("config.step_dt must be set (controllers default it to their dt)")
        self.system = system
        self.config = config
        self.obj_terms = objective_terms
        self.cbf_terms = cbf_terms
        n, m, N = system.n, system.m, int(config.horizon)
        self.n, self.m, self.N = n, m, N
        n_e, n_c = objective_terms.n_terms, cbf_terms.n_terms
        self.n_e, self.n_c = n_e, n_c
        cbf_kind = config.cbf if n_c > 0 else "none"
        self.cbf_kind = cbf_kind
        # HOCBF rows are built per relative degree: one composed b over the degree-1 terms
        # (first-order condition) and one over the degree-2 terms (second order). A single
        # global order would drop u from the rows of the terms of the other degree.
        if cbf_kind == "hocbf":
            self.degrees = relative_degrees(system, cbf_terms)
            if config.cbf_rows == "per_term":
                self.groups = [np.array([j]) for j in range(n_c)]
                self.group_orders = [int(d) for d in self.degrees]
            else:
                self.groups = [np.flatnonzero(self.degrees == d) for d in (1, 2)
                               if np.any(self.degrees == d)]
                self.group_orders = [d for d in (1, 2) if np.any(self.degrees == d)]
        else:
            self.degrees = np.zeros(n_c, dtype=int)
            self.groups = [np.arange(n_c)] if cbf_kind == "dcbf" else []
            self.group_orders = [0] * len(self.groups)
        self.order = max(self.group_orders, default=0)
        self.n_groups = len(self.groups)
        self.warm_shift = int(warm_shift)

        U = ca.SX.sym("U", m, N)
        x0 = ca.SX.sym("x0", n)
        emask = ca.SX.sym("emask", n_e)
        # Stage data for the CBF terms: stage k has gamma, gamma', gamma'' and a mask.
        K = N + 1
        G0 = ca.SX.sym("G0", n_c, K)
        G1 = ca.SX.sym("G1", n_c, K)
        G2 = ca.SX.sym("G2", n_c, K)
        CM = ca.SX.sym("CM", n_c, K)
        n_rows = N * self.n_groups  # stage-major: all groups of stage 0, then stage 1, ...
        S = ca.SX.sym("S", n_rows)

        xs = [x0]
        for k in range(N):
            xs.append(discrete_fn(xs[-1], U[:, k]))

        Q = np.broadcast_to(np.asarray(config.Q, dtype=float), (m,))
        # J is also kept as least squares, J = 1/2 |r|^2 + c'w (r: ``residuals``, c: the
        # slack penalty), for the Gauss-Newton Hessian of the SQP path; every term added to
        # J below adds its residual (tests check that the two agree).
        J: ca.SX = ca.SX(0)
        res = []
        WP = ca.SX.sym("WP")  # the pull's multiplier w (>= 1, set per step by the supervisor)
        for k in range(N):
            J += ca.sumsqr(ca.sqrt(Q) * U[:, k]) / N
            res.append(ca.sqrt(2 * Q / N) * U[:, k])
        if n_e > 0:
            for k in range(1, N + 1):
                vals = objective_terms.h(xs[k]) + (1 - emask) * OFF
                rho = smooth_min_sx(vals, config.eta1)
                J += 0.5 * config.K_F * WP * ca.fmax(0, config.target - rho) ** 2 / N
                res.append(ca.sqrt(config.K_F * WP / N) * ca.fmax(0, config.target - rho))
        self.motion_states = motion_state_names(system, config)
        if config.K_v > 0:
            # Motion cost on the predicted speed of the motion states (by default the
            # position). The paper has none; without it a double integrator orbits each
            # target (the potential is a spring with no damper) and coasts away once the last
            # task is met.
            idx = [list(system.state_names).index(n) for n in self.motion_states]
            for k in range(N):
                dp = (xs[k + 1][idx] - xs[k][idx]) / config.step_dt
                J += config.K_v * ca.sumsqr(dp) / N
                res.append(np.sqrt(2 * config.K_v / N) * dp)
        # Tangential term (the supervisor's way out of the potential/CBF deadlock in front
        # of an obstacle, docs/supervisor.md): a reward, on the scale of the
        # potential, for predicted motion of the position states along the unit direction
        # TD (tangent to the blocking barrier), weighted by TK (0: off) times the pull's
        # multiplier WP (the term keeps its size relative to the potential).
        pos = [list(system.state_names).index(n)
               for n in tuple(getattr(system, "position_names", ()) or ())]
        self.n_pos = len(pos)
        TD = ca.SX.sym("TD", self.n_pos)
        TK = ca.SX.sym("TK")
        # Not a least-squares term: kept apart (J_extra) so that the SQP path adds its
        # gradient (its curvature is 0 for linear systems, and Gauss-Newton drops it anyway).
        J_extra: ca.SX = ca.SX(0)
        for k in range(N):
            dp = (xs[k + 1][pos] - xs[k][pos]) / config.step_dt
            J_extra -= config.K_F * WP * TK * ca.dot(TD, dp) / N
        J += J_extra
        if n_rows:
            J += config.slack_penalty * ca.sum1(S)

        g_rows = []
        if cbf_kind == "hocbf":
            row_fns = [self._hocbf_row_fn(order, members)
                       for order, members in zip(self.group_orders, self.groups, strict=True)]
            for k in range(N):
                for i, row_fn in enumerate(row_fns):
                    row = row_fn(xs[k], U[:, k], G0[:, k], G1[:, k], G2[:, k], CM[:, k])
                    g_rows.append(row + S[k * self.n_groups + i])
        elif cbf_kind == "dcbf":
            b_fn = self._b_fn()
            for k in range(N):
                bk = b_fn(xs[k], G0[:, k], CM[:, k])
                bk1 = b_fn(xs[k + 1], G0[:, k + 1], CM[:, k + 1])
                g_rows.append(bk1 - (1 - config.dcbf_rate) * bk + S[k])

        w = ca.vertcat(ca.vec(U), S)
        p = ca.vertcat(x0, emask, ca.vec(G0), ca.vec(G1), ca.vec(G2), ca.vec(CM), TD, TK, WP)
        g = ca.vertcat(*g_rows) if g_rows else ca.SX(0, 1)
        # The symbolic program, kept for the SQP path (control/sqp.py builds its QP data
        # from exactly these pieces).
        self.w, self.p, self.J, self.g = w, p, J, g
        self.J_extra = J_extra
        self.residuals = ca.vertcat(*res) if res else ca.SX(0, 1)
        self.n_rows = n_rows
        self.linear_cost = np.concatenate([np.zeros(m * N), np.full(n_rows,
                                                                    config.slack_penalty)])
        lo = np.broadcast_to(np.asarray(system.u_min, float), (m,))
        hi = np.broadcast_to(np.asarray(system.u_max, float), (m,))
        self.lbw = np.concatenate([np.tile(lo, N), np.zeros(n_rows)])
        self.ubw = np.concatenate([np.tile(hi, N), np.full(n_rows, np.inf)])
        self.lbg = np.zeros(n_rows)
        self.ubg = np.full(n_rows, np.inf)
        self._b_now = self._b_fn() if n_c else None
        if self._b_now is not None:
            # Called every step: through a buffer (~1 us) rather than a DM call (~45 us).
            from .codegen import buffered_function

            self._b_call, self._b_args, self._b_out, _ = buffered_function(self._b_now,
                                                                          compile_=False)
        if config.solver == "sqp":
            from .sqp import SQPSolver

            self.solver = None
            self.sqp: SQPSolver | None = SQPSolver(self, config.sqp)
        else:
            opts: dict[str, Any] = dict(DEFAULT_IPOPT)
            opts.update(config.ipopt)
            self.solver = ca.nlpsol("step", "ipopt", {"x": w, "p": p, "f": J, "g": g}, opts)
            self.sqp = None

    # -- CBF pieces ---------------------------------------------------------------------
    def _b_fn(self) -> ca.Function:
        n, n_c = self.n, self.n_c
        x = ca.SX.sym("x", n)
        gam = ca.SX.sym("gam", n_c)
        mask = ca.SX.sym("mask", n_c)
        b = smooth_min_sx(self.cbf_terms.h(x) - gam + (1 - mask) * OFF, self.config.eta2)
        return ca.Function("b", [x, gam, mask], [b])

    def _hocbf_row_fn(self, order: int, members: np.ndarray) -> ca.Function:
        """HOCBF row of the given order on the composed b of the terms ``members``."""
        n, m, n_c = self.n, self.m, self.n_c
        cfg = self.config
        x = ca.SX.sym("x", n)
        u = ca.SX.sym("u", m)
        tau = ca.SX.sym("tau")
        g0 = ca.SX.sym("g0", n_c)
        g1 = ca.SX.sym("g1", n_c)
        g2 = ca.SX.sym("g2", n_c)
        mask = ca.SX.sym("mask", n_c)
        gam = g0 + g1 * tau + 0.5 * g2 * tau**2  # exact to 2nd order at tau = 0
        idx = [int(j) for j in members]
        terms = (self.cbf_terms.h(x) - gam + (1 - mask) * OFF)[idx]
        b = smooth_min_sx(terms, cfg.eta2)
        f = self.system.f_casadi(x)
        xdot = f + ca.mtimes(self.system.g_casadi(x), u)

        def ddt(expr, flow):
            return ca.mtimes(ca.jacobian(expr, x), flow) + ca.jacobian(expr, tau)

        if order == 1:
            row = ddt(b, xdot) + cfg.k1 * b
        else:
            psi1 = ddt(b, f) + cfg.k1 * b
            row = ddt(psi1, xdot) + cfg.k2 * psi1
        row = ca.substitute(row, tau, 0)
        return ca.Function("hocbf_row", [x, u, g0, g1, g2, mask], [row])

    def cbf_value(self, x: np.ndarray, gamma: np.ndarray, mask: np.ndarray) -> float:
        """Composed b(x, t) for the current state (nan without CBF terms)."""
        if self._b_now is None:
            return float("nan")
        if not np.any(mask):
            return float("nan")
        x_arg, gamma_arg, mask_arg = self._b_args
        x_arg[:] = x
        gamma_arg[:] = gamma
        mask_arg[:] = mask
        self._b_call()
        return float(self._b_out[0])

    # -- solving ------------------------------------------------------------------------
    def parameters(self, x0, emask, gam, gam1, gam2, cmask, tangent=None,
                   pull: float = 1.0) -> np.ndarray:
        """The parameter vector p of the program from the stage data.

        ``tangent``: (direction, weight) of the tangential term (None: off); ``pull``: the
        potential's multiplier w (>= 1)."""
        if tangent is None:
            wp, wk = np.zeros(self.n_pos), 0.0
        else:
            wp, wk = np.asarray(tangent[0], float).ravel(), float(tangent[1])
        return np.concatenate([
            np.asarray(x0, float).ravel(),
            np.asarray(emask, float).ravel(),
            np.asarray(gam, float).ravel(order="F"),
            np.asarray(gam1, float).ravel(order="F"),
            np.asarray(gam2, float).ravel(order="F"),
            np.asarray(cmask, float).ravel(order="F"),
            wp, [wk], [float(pull)],
        ])

    def solve(self, x0, emask, gam, gam1, gam2, cmask, warm=None, tangent=None,
              pull: float = 1.0) -> dict:
        """Solve with stage data (arrays of shape (n_c, N+1)); returns plan and statistics.

        ``tangent``: (direction, weight) of the tangential term (None: off); ``pull``: the
        potential's multiplier w (>= 1)."""
        p = self.parameters(x0, emask, gam, gam1, gam2, cmask, tangent, pull)
        if self.sqp is not None:
            return self.sqp.solve(p, warm)
        assert self.solver is not None  # built in __init__ when the solver is "ipopt"
        args = {"p": p, "lbx": self.lbw, "ubx": self.ubw, "lbg": self.lbg, "ubg": self.ubg}
        if warm is not None:
            args["x0"] = warm["x"]
            args["lam_x0"] = warm["lam_x"]
            args["lam_g0"] = warm["lam_g"]
        else:
            args["x0"] = np.clip(np.zeros(self.lbw.size), self.lbw, self.ubw)
        t0 = time.perf_counter()
        sol = self.solver(**args)
        elapsed = time.perf_counter() - t0
        stats = self.solver.stats()
        w = np.asarray(sol["x"]).ravel()
        U = w[: self.m * self.N].reshape(self.N, self.m)
        S = w[self.m * self.N:]
        return {
            "U": U,
            "slack": max(0.0, float(S.max())) if S.size else 0.0,
            "success": bool(stats.get("success", False)),
            "status": str(stats.get("return_status", "unknown")),
            "iterations": int(stats.get("iter_count", -1)),
            "solve_time_s": elapsed,
            "objective": float(sol["f"]),
            "warm": {
                "x": self._shift(w, self.m),
                "lam_x": self._shift(sol["lam_x"].full().ravel(), self.m),
                "lam_g": self._shift(sol["lam_g"].full().ravel(), 0),
            },
        }

    def start_from(self, U: np.ndarray) -> dict:
        """A warm start (the ``warm`` argument of :meth:`solve`) from the inputs ``U``
        (N x m, stage-major) with zero slacks and zero multipliers, for either solver."""
        n_w = int(self.w.numel())
        w0 = np.zeros(n_w)
        w0[:U.size] = np.asarray(U, float).ravel()
        w0 = np.clip(w0, self.lbw, self.ubw)
        if self.sqp is not None:
            return {"x": w0, "lam": np.zeros_like(self.sqp._lam_cold)}
        return {"x": w0, "lam_x": np.zeros(n_w), "lam_g": np.zeros(int(self.g.numel()))}

    def _shift(self, v: np.ndarray, n_u: int) -> np.ndarray:
        """Receding-horizon warm start of a vector laid out as [N x n_u stage blocks, N x
        n_groups stage blocks] (the decision vector and its bound multipliers) or, with
        n_u = 0, [N x n_groups] (the row multipliers): drop ``warm_shift`` stages that the
        control step has consumed and repeat the last stage."""
        N, k = self.N, self.warm_shift
        parts = []
        for width, block in ((n_u, v[: N * n_u]), (self.n_groups, v[N * n_u:])):
            if width == 0:
                continue
            B = block.reshape(N, width)
            if 0 < k < N:
                B = np.vstack([B[k:], np.repeat(B[-1:], k, axis=0)])
            parts.append(B.ravel())
        return np.concatenate(parts) if parts else v.copy()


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

