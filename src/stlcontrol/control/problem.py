"""The per-step program (eq. 18) as one symbolic problem that every backend solves.

Decision variables ``w = [U; S]``: the inputs ``u_0 .. u_{N-1}`` over a prediction horizon
of N stages of ``step_dt`` seconds (single shooting through the exact or RK4
discretisation), and one slack ``s >= 0`` per CBF row with an exact (L1) penalty. N = 1 is
the paper's one-step program.

The objective is built from its residuals and cannot drift from them::

    J(w; p) = 1/2 |r(w; p)|^2 + c'w + J_tangent(w; p)

with the residuals (each stage k, N stages)

* ``sqrt(2 Q / N) u_k``: the input cost ``(1/N) u_k' Q u_k``;
* ``sqrt(K_F w_pull / N) max(0, r* - rho~(x_k))``: the attractive potential (eq. 11/14);
  rho~ is the shifted log-sum-exp smooth minimum (eta_1) of the active Eventually terms, r*
  the target robustness (the paper's rho(True) = 1), w_pull >= 1 the supervisor's per-step
  multiplier. The paper's eq. (15) uses |r* - rho~|, whose kink at rho~ = r* makes the
  objective non-smooth; the square (its eq. 11) is smooth, and the one-sided max stops the
  pull once the target is reached;
* ``sqrt(K_F m_w / (N w_pull)) M_jk max(0, m_goal - h_j(x_k))`` for every barrier term j on
  at stage k (mask M), only when ``margin_goal > 0``: a soft margin beyond the barrier's
  hard one, which fades as the pull grows near a deadline (``ProgramConfig.margin_goal``);
* ``sqrt(2 K_v / N) dp_k / step_dt``: the motion cost on the predicted speed of the motion
  states (the paper has none; without it a double integrator orbits each target: the
  potential is a spring with no damper);

``c = [0; slack_penalty]`` (the L1 slack cost), and the tangential reward
``J_tangent = -(K_F w_pull TK / N) sum_k TD . dp_k``, the supervisor's way out of a deadlock
in front of an obstacle (a reward for motion along the unit direction TD, weight TK, zero
when off; it is not least squares, and the SQP backend adds its gradient only).

CBF rows ``g(w; p) >= 0``, on the composed ``b = smoothmin_eta2(h_j(x) - gamma_j(t))`` of
the active terms (``cbf_rows = "composed"``: one row per relative degree) or on each term
(``"per_term"``):

* ``hocbf`` (Xiao and Belta): degree 1, ``db/dt + k1 b >= -s``; degree 2 (position
  predicates of a double integrator, where L_g b = 0 and the paper's eq. 17 has no u in it),
  ``psi1 = db/dt + alpha1(b)`` and ``dpsi1/dt + k2 psi1 >= -s``. Total time derivatives, the
  dependence through gamma(t) included, come from CasADi; every stage has its rows.
  ``alpha1`` is braking-aware (:meth:`StepProblem._alpha1`): ``k1 b`` near the boundary,
  ``sqrt(2 a_bar b)`` far from it, with ``a_bar`` = ``brake`` (0.8) times the input's capacity
  to raise ``d2b/dt2``; ``brake = 0`` gives the linear ``k1 b`` of Xiao and Belta, which with
  bounded inputs lets the robot approach faster than it can stop (docs/method.md, "HOCBF gains
  and braking-aware rows").
* ``dcbf`` (Zeng, Zhang and Sreenath): ``b(x_{k+1}, t_{k+1}) >= (1 - g) b(x_k, t_k) - s``.

**Extra parameterised rows** (:class:`ExtraRows`, optional; none by default): ``slots``
rows per stage of one given function ``row(x_k, u_k, q_j, t_k) >= -s``, each slot j reading
its own column ``q_j`` of the parameter ``extra`` (``StepParameters.extra``), ``t_k`` the
stage's time from now. The team controller puts its neighbours' predicted positions there
(one compiled program for every agent, whatever its neighbours). They follow the CBF rows
of their stage, each with its own slack; without them the program is exactly the one
above (the same symbols, layout and rows).

The parameters ``p`` are named (:class:`StepParameters`) and packed by :meth:`StepProblem.pack`
in the layout :attr:`StepProblem.layout` records.

**Units.** The program is written in the problem's scales (:class:`~.scales.ProblemScales`):
the terms arrive divided by the length scale ``l`` (their TermSets are built so), the
decision variables are the inputs divided by their scales (``U = diag(u_scale) U~``, bounds
likewise), speeds are measured in ``l / tau`` and each HOCBF row of order k is multiplied
by ``tau^k`` (with ``k1``, ``k2`` read in units of ``1 / tau``). Every number the solver sees
is then unit-free, and the same problem written in other units is the same NLP. With unit
scales (the default) the program is in the spec's own units.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import ConfigError, ControllerError
from .config import ProgramConfig, motion_state_names
from .degree import relative_degrees
from .scales import ProblemScales
from .terms import OFF, TermSet, smooth_min_sx


@dataclass(frozen=True, eq=False)
class ExtraRows:
    """Rows ``fn(x_k, u_k, q_j, t_k) + s >= 0`` for every stage k and slot j (module
    docstring, "Extra parameterised rows").

    Attributes
    ----------
    fn : casadi.Function
        ``(x (n,), u (m,), q (n_q,), t (1,)) -> (1,)``: one row, unit-free (in the program's
        scales), ``x`` and ``u`` in their own units (as ``discrete_fn`` reads them).
    slots : int
        Rows per stage (columns of the parameter ``extra``, shape ``(n_q, slots)``).
    """

    fn: ca.Function
    slots: int

    def __post_init__(self):
        if isinstance(self.slots, bool) or not isinstance(self.slots, int | np.integer) or (
                self.slots < 1):
            raise ConfigError(f"extra rows: slots must be a positive integer, got"
                              f" {self.slots!r}")
        if self.fn.n_in() != 4 or self.fn.n_out() != 1 or self.fn.size_out(0) != (1, 1):
            raise ConfigError("extra rows: fn must map (x, u, q, t) to one row")

    @property
    def n_q(self) -> int:
        """Parameters per slot."""
        return int(self.fn.size1_in(2))


@dataclass(frozen=True, eq=False)
class StepParameters:
    """The data of one step's program, by name.

    Attributes
    ----------
    x0 : (n,) array
        Current state.
    objective_mask : (n_objective_terms,) array of 0/1
        Which objective terms pull at this step.
    gamma : (3, n_barrier_terms, N + 1) array
        gamma, gamma' and gamma'' of every barrier term at every stage time.
    barrier_mask : (n_barrier_terms, N + 1) array of 0/1
        Which barrier terms are on at each stage.
    tangent : (direction, weight) or None
        The tangential term (None: off).
    pull : float
        The potential's multiplier (>= 1).
    extra : (n_q, slots) array or None
        The extra rows' parameters, one column per slot (:class:`ExtraRows`; None: the
        program has none).
    """

    x0: np.ndarray
    objective_mask: np.ndarray
    gamma: np.ndarray
    barrier_mask: np.ndarray
    tangent: tuple | None = None
    pull: float = 1.0
    extra: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class WarmStart:
    """A starting point: the decision vector ``w`` and the backend's multipliers (``duals``,
    by the backend's own names; empty: zeros)."""

    w: np.ndarray
    duals: dict


class StepProblem:
    """The symbolic program of eq. (18) for a system, objective and CBF terms.

    Parameters
    ----------
    system : ControlAffineSystem
    objective_terms : TermSet
        Terms of the potential field (may have none).
    cbf_terms : TermSet
        Terms enforced by CBF rows (may have none).
    config : ProgramConfig
    discrete_fn : casadi.Function
        ``(x, u) -> x_next`` over one stage.
    warm_shift : int
        Stages of the previous plan used up by one control step.
    scales : ProblemScales, optional
        The units of the program (module docstring); default unit scales. The TermSets must
        have been built with ``length = scales.length``.
    extra_rows : ExtraRows, optional
        Parameterised rows after each stage's CBF rows (module docstring); default none.

    Attributes
    ----------
    w, p, residuals, J_extra, g : casadi.SX
        Decision vector, parameters, residuals, tangential reward, CBF rows.
    J : casadi.SX
        ``1/2 |residuals|^2 + linear_cost' w + J_extra``.
    lbw, ubw, lbg, ubg : ndarray
        Bounds.
    layout : dict
        Parameter name -> (offset, shape) in ``p``.
    """

    def __init__(self, system, objective_terms: TermSet, cbf_terms: TermSet,
                 config: ProgramConfig, discrete_fn: ca.Function, warm_shift: int = 1,
                 scales: ProblemScales | None = None, extra_rows: ExtraRows | None = None):
        if config.step_dt is None:
            raise ConfigError("config.step_dt must be set (controllers default it to their dt)")
        self.system, self.config = system, config
        self.step_dt = float(config.step_dt)
        self.scales = scales if scales is not None else ProblemScales()
        for terms in (objective_terms, cbf_terms):
            if terms.n_terms and not np.isclose(terms.length, self.scales.length, rtol=1e-12):
                raise ConfigError(f"terms built with length {terms.length} for a program in"
                                  f" length scale {self.scales.length}")
        self.u_scale = self.scales.input_scale(system.m)
        self.obj_terms, self.cbf_terms = objective_terms, cbf_terms
        n, m, N = system.n, system.m, int(config.horizon)
        self.n, self.m, self.N = n, m, N
        self.n_e, self.n_c = n_e, n_c = objective_terms.n_terms, cbf_terms.n_terms
        self.cbf_kind = config.cbf if n_c > 0 else "none"
        self._row_groups()
        self.extra_rows = extra_rows
        self.n_extra = extra_rows.slots if extra_rows is not None else 0
        #: rows of one stage: the CBF row groups, then the extra rows
        self.n_stage_rows = self.n_groups + self.n_extra
        self.warm_shift = int(warm_shift)
        names = tuple(getattr(system, "position_names", ()) or ())
        self.position_index = [list(system.state_names).index(s) for s in names]
        self.n_pos = len(self.position_index)
        self.motion_states = motion_state_names(system, config)

        K = N + 1
        sx = ca.SX  # scalar expressions: the fastest to evaluate and differentiate
        sym = {"x0": sx.sym("x0", n), "objective_mask": sx.sym("emask", n_e),
               "gamma0": sx.sym("G0", n_c, K), "gamma1": sx.sym("G1", n_c, K),
               "gamma2": sx.sym("G2", n_c, K), "barrier_mask": sx.sym("CM", n_c, K),
               "tangent_direction": sx.sym("TD", self.n_pos),
               "tangent_weight": sx.sym("TK"), "pull": sx.sym("WP")}
        if extra_rows is not None:
            sym["extra"] = sx.sym("XR", extra_rows.n_q, extra_rows.slots)
        #: the named parameter symbols (``p`` is their column-major concatenation)
        self.symbols = sym
        self.layout: dict[str, tuple[int, tuple[int, ...]]] = {}
        offset = 0
        for key, s in sym.items():
            self.layout[key] = (offset, tuple(s.shape))
            offset += int(s.numel())
        self.n_p = offset
        U_scaled = sx.sym("U", m, N)  # the decision variables: inputs over their scales
        U = ca.diag(ca.DM(self.u_scale)) @ U_scaled if not np.all(self.u_scale == 1) else (
            U_scaled)
        # stage-major: every group (then every extra row) of stage 0, then of stage 1, ...
        self.n_rows = N * self.n_stage_rows
        S = sx.sym("S", self.n_rows)
        xs = [sym["x0"]]
        for k in range(N):
            xs.append(discrete_fn(xs[-1], U[:, k]))

        self.residuals = self._residuals(xs, U, sym)
        self.J_extra = self._tangent_reward(xs, sym)
        self.g = self._rows(xs, U, S, sym)
        self.w = ca.vertcat(ca.vec(U_scaled), S)
        self.p = ca.vertcat(*[ca.vec(s) for s in sym.values()])
        self.linear_cost = np.concatenate([np.zeros(m * N),
                                           np.full(self.n_rows, config.slack_penalty)])
        self.J = (0.5 * ca.sumsqr(self.residuals) + ca.dot(ca.DM(self.linear_cost), self.w)
                  + self.J_extra)
        lo = np.broadcast_to(np.asarray(system.u_min, float), (m,)) / self.u_scale
        hi = np.broadcast_to(np.asarray(system.u_max, float), (m,)) / self.u_scale
        self.lbw = np.concatenate([np.tile(lo, N), np.zeros(self.n_rows)])
        self.ubw = np.concatenate([np.tile(hi, N), np.full(self.n_rows, np.inf)])
        self.lbg = np.zeros(self.n_rows)
        self.ubg = np.full(self.n_rows, np.inf)
        #: (w, p) -> [J; g]: the objective and the rows at a plan (every backend reports them
        #: at the plan it returns)
        self.evaluate = ca.Function("step_eval", [self.w, self.p], [ca.vertcat(self.J, self.g)])

    # -- construction -------------------------------------------------------------------
    def _row_groups(self) -> None:
        """Which terms share a CBF row, and the row's order (relative degree)."""
        n_c = self.n_c
        if self.cbf_kind == "hocbf":
            self.degrees = relative_degrees(self.system, self.cbf_terms)
            if self.config.cbf_rows == "per_term":
                self.groups = [np.array([j]) for j in range(n_c)]
                self.group_orders = [int(d) for d in self.degrees]
            else:
                # one composed b per degree: a single global order would drop u from the
                # rows of the terms of the other degree
                present = [d for d in (1, 2) if np.any(self.degrees == d)]
                self.groups = [np.flatnonzero(self.degrees == d) for d in present]
                self.group_orders = present
        else:
            self.degrees = np.zeros(n_c, dtype=int)
            self.groups = [np.arange(n_c)] if self.cbf_kind == "dcbf" else []
            self.group_orders = [0] * len(self.groups)
        self.order = max(self.group_orders, default=0)
        self.n_groups = len(self.groups)

    def _residuals(self, xs, U, sym) -> ca.SX:
        cfg, N = self.config, self.N
        Q = np.broadcast_to(np.asarray(cfg.Q, dtype=float), (self.m,))
        # the input cost on the inputs over their scales (unit scales: the inputs themselves)
        U_scaled = U / ca.DM(self.u_scale)
        res = [ca.sqrt(2 * Q / N) * U_scaled[:, k] for k in range(N)]
        if self.n_e > 0:
            for k in range(1, N + 1):
                vals = self.obj_terms.h(xs[k]) + (1 - sym["objective_mask"]) * OFF
                rho = smooth_min_sx(vals, cfg.eta1)
                res.append(ca.sqrt(cfg.K_F * sym["pull"] / N) * ca.fmax(0, cfg.target - rho))
        if cfg.margin_goal > 0 and self.n_c > 0:
            # the soft margin (ProgramConfig.margin_goal): every barrier term on at stage k
            # is pulled towards h >= margin_goal, more weakly as the pull w grows
            weight = ca.sqrt(cfg.K_F * cfg.margin_weight / (N * sym["pull"]))
            for k in range(1, N + 1):
                h = self.cbf_terms.h(xs[k])
                res.append(weight * sym["barrier_mask"][:, k] * ca.fmax(0, cfg.margin_goal - h))
        if cfg.K_v > 0:
            idx = [list(self.system.state_names).index(s) for s in self.motion_states]
            for k in range(N):
                dp = (xs[k + 1][idx] - xs[k][idx]) / (self.step_dt * self.scales.speed)
                res.append(np.sqrt(2 * cfg.K_v / N) * dp)
        return ca.vertcat(*res) if res else ca.SX(0, 1)

    def _tangent_reward(self, xs, sym) -> ca.SX:
        cfg, pos = self.config, self.position_index
        out = ca.SX(0)
        for k in range(self.N):
            dp = (xs[k + 1][pos] - xs[k][pos]) / (self.step_dt * self.scales.speed)
            out -= (cfg.K_F * sym["pull"] * sym["tangent_weight"]
                    * ca.dot(sym["tangent_direction"], dp) / self.N)
        return out

    def _rows(self, xs, U, S, sym) -> ca.SX:
        G0, G1, G2, CM = (sym[k] for k in ("gamma0", "gamma1", "gamma2", "barrier_mask"))
        rows = []
        width = self.n_stage_rows
        if self.cbf_kind == "hocbf":
            fns = [self._hocbf_row_fn(order, members)
                   for order, members in zip(self.group_orders, self.groups, strict=True)]
        elif self.cbf_kind == "dcbf":
            b_fn = self._b_fn()
        for k in range(self.N):
            if self.cbf_kind == "hocbf":
                for i, fn in enumerate(fns):
                    row = fn(xs[k], U[:, k], G0[:, k], G1[:, k], G2[:, k], CM[:, k])
                    rows.append(row + S[k * width + i])
            elif self.cbf_kind == "dcbf":
                bk = b_fn(xs[k], G0[:, k], CM[:, k])
                bk1 = b_fn(xs[k + 1], G0[:, k + 1], CM[:, k + 1])
                rows.append(bk1 - (1 - self.config.dcbf_rate) * bk + S[k * width])
            if self.extra_rows is not None:
                fn, Q = self.extra_rows.fn, sym["extra"]
                for j in range(self.n_extra):
                    row = fn(xs[k], U[:, k], Q[:, j], k * self.step_dt)
                    rows.append(row + S[k * width + self.n_groups + j])
        return ca.vertcat(*rows) if rows else ca.SX(0, 1)

    def _b_fn(self) -> ca.Function:
        x = ca.SX.sym("x", self.n)
        gam = ca.SX.sym("gam", self.n_c)
        mask = ca.SX.sym("mask", self.n_c)
        b = smooth_min_sx(self.cbf_terms.h(x) - gam + (1 - mask) * OFF, self.config.eta2)
        return ca.Function("b", [x, gam, mask], [b])

    def _hocbf_row_fn(self, order: int, members: np.ndarray) -> ca.Function:
        """HOCBF row of the given order on the composed b of the terms ``members``."""
        n, m, n_c, cfg = self.n, self.m, self.n_c, self.config
        x, u, tau = ca.SX.sym("x", n), ca.SX.sym("u", m), ca.SX.sym("tau")
        g0, g1, g2 = (ca.SX.sym(s, n_c) for s in ("g0", "g1", "g2"))
        mask = ca.SX.sym("mask", n_c)
        gam = g0 + g1 * tau + 0.5 * g2 * tau**2  # exact to 2nd order at tau = 0
        terms = (self.cbf_terms.h(x) - gam + (1 - mask) * OFF)[[int(j) for j in members]]
        b = smooth_min_sx(terms, cfg.eta2)
        f = self.system.f_casadi(x)
        xdot = f + ca.mtimes(self.system.g_casadi(x), u)

        T = self.scales.time  # derivatives in units of 1 / tau: the row is unit-free

        def ddt(expr, flow):
            return T * (ca.mtimes(ca.jacobian(expr, x), flow) + ca.jacobian(expr, tau))

        if order == 1:
            row = ddt(b, xdot) + cfg.k1 * b
        else:
            lf_b = ddt(b, f)
            psi1 = lf_b + self._alpha1(b, ca.jacobian(ddt(lf_b, xdot), u))
            row = ddt(psi1, xdot) + cfg.k2 * psi1
        row = ca.substitute(row, tau, 0)
        return ca.Function("hocbf_row", [x, u, g0, g1, g2, mask], [row])

    def _alpha1(self, b: ca.SX, gain: ca.SX) -> ca.SX:
        """The first class-K function of a second-order row, braking-aware.

        ``alpha1(b) = k1 b / sqrt(1 + k1^2 |b| / (2 a_bar))``: ``k1 b`` for small ``b``
        (slope k1 at the boundary), ``sqrt(2 a_bar b)`` far from it, and below both. On
        ``psi1 = 0`` keeping ``psi1 >= 0`` needs ``d2b/dt2 >= alpha1' alpha1``, which is at
        most ``a_bar`` at every ``b``: the speed the row allows towards the boundary can
        always be stopped by raising ``d2b/dt2`` by ``a_bar``. ``a_bar = brake x c(x)``
        with ``c = max_u gain u`` over the input box (its support function, ``gain c_u +
        sum_i w_i |gain_i|`` for centre ``c_u`` and half-widths ``w``, each ``|.|`` smoothed
        from below), ``gain`` the input gain of ``d2b/dt2`` in row units: the largest
        ``d2b/dt2`` the inputs can add. ``brake < 1`` keeps the rest of the capacity for the sampled
        loop (the input is held over a control period) and for other rows that share the
        input. The linear form ``k1 b`` (``brake = 0``) has no
        such bound: its approach speed ``k1 b`` exceeds the braking curve
        ``sqrt(2 a b)`` for ``b > 2 a / k1^2``.
        """
        cfg = self.config
        if cfg.brake <= 0:
            return cfg.k1 * b
        centre, half = self._input_box()
        # the box's support function max_u gain u = gain c + sum_i w_i |gain_i| (each |.|
        # smoothed from below); at least a millionth of a unit, so that a_bar > 0
        spread = gain * ca.DM(half).T
        capacity = ca.fmax(ca.mtimes(gain, ca.DM(centre))
                           + ca.sum2(ca.sqrt(spread**2 + 1e-12) - 1e-6), 1e-6)
        a_bar = cfg.brake * capacity
        # |b| smoothed over 1e-3 l: the row's Jacobian stays smooth where b changes sign
        magnitude = ca.sqrt(b**2 + 1e-6) - 1e-3
        return cfg.k1 * b / ca.sqrt(1 + cfg.k1**2 * magnitude / (2 * a_bar))

    def _input_box(self) -> tuple[np.ndarray, np.ndarray]:
        """Centre and half-width of each input's range (physical units); an unbounded side
        counts as 1e6 of the input's scale (alpha1 is then the linear ``k1 b``)."""
        m, big = self.m, 1e6 * self.u_scale
        lo = np.maximum(np.broadcast_to(np.asarray(self.system.u_min, float), (m,)), -big)
        hi = np.minimum(np.broadcast_to(np.asarray(self.system.u_max, float), (m,)), big)
        return 0.5 * (lo + hi), 0.5 * (hi - lo)

    # -- data ---------------------------------------------------------------------------
    def pack(self, params: StepParameters) -> np.ndarray:
        """The parameter vector ``p`` of ``params`` (shapes checked; called every solve, so
        written for speed: one preallocated layout, slices filled in place)."""
        lay = self.layout
        n_c, K = self.n_c, self.N + 1
        gamma = np.asarray(params.gamma, float)
        mask = np.asarray(params.barrier_mask, float)
        x0 = np.asarray(params.x0, float)
        emask = np.asarray(params.objective_mask, float)
        for key, arr, shape in (("x0", x0, (self.n,)), ("objective_mask", emask, (self.n_e,)),
                                ("gamma", gamma, (3, n_c, K)), ("barrier_mask", mask, (n_c, K))):
            if arr.shape != shape:
                raise ControllerError(f"step parameter {key!r} must have shape {shape}, got"
                                      f" {arr.shape}")
        p = np.empty(self.n_p)
        o = lay["x0"][0]
        p[o:o + self.n] = x0
        o = lay["objective_mask"][0]
        p[o:o + self.n_e] = emask
        # gamma0, gamma1, gamma2 and the mask follow each other, each column-major (CasADi's
        # vec): the transpose's row-major order
        o = lay["gamma0"][0]
        size = n_c * K
        p[o:o + 3 * size] = gamma.transpose(0, 2, 1).ravel()
        o = lay["barrier_mask"][0]
        p[o:o + size] = mask.T.ravel()
        o = lay["tangent_direction"][0]
        if params.tangent is None:
            p[o:o + self.n_pos] = 0.0
            p[lay["tangent_weight"][0]] = 0.0
        else:
            p[o:o + self.n_pos] = np.asarray(params.tangent[0], float).ravel()
            p[lay["tangent_weight"][0]] = float(params.tangent[1])
        p[lay["pull"][0]] = float(params.pull)
        if self.extra_rows is not None:
            shape = (self.extra_rows.n_q, self.n_extra)
            extra = np.asarray(params.extra if params.extra is not None else (), float)
            if extra.shape != shape:
                raise ControllerError(f"step parameter 'extra' must have shape {shape}, got"
                                      f" {extra.shape}")
            o = lay["extra"][0]
            p[o:o + extra.size] = extra.T.ravel()  # column-major (CasADi's vec)
        return p

    def plan(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(inputs U as N x m in the inputs' own units, slacks S) of a decision vector."""
        k = self.m * self.N
        return w[:k].reshape(self.N, self.m) * self.u_scale, w[k:]

    def start_from(self, U: np.ndarray) -> WarmStart:
        """A starting point from the inputs ``U`` (N x m, the inputs' own units) with zero
        slacks and multipliers."""
        w0 = np.zeros(int(self.w.numel()))
        w0[:U.size] = (np.asarray(U, float).reshape(-1, self.m) / self.u_scale).ravel()
        return WarmStart(np.clip(w0, self.lbw, self.ubw), {})

    def cold_start(self) -> WarmStart:
        """Zero inputs (clipped to the bounds), zero slacks and multipliers."""
        return WarmStart(np.clip(np.zeros(self.lbw.size), self.lbw, self.ubw), {})

    def shift(self, v: np.ndarray, n_u: int) -> np.ndarray:
        """Receding-horizon shift of a vector laid out as [N x n_u stage blocks, N x
        n_stage_rows stage blocks] (the decision vector and its bound multipliers) or, with
        n_u = 0, [N x n_stage_rows] (the row multipliers): drop ``warm_shift`` stages that the
        control step has consumed and repeat the last stage."""
        N, k = self.N, self.warm_shift
        parts = []
        for width, block in ((n_u, v[: N * n_u]), (self.n_stage_rows, v[N * n_u:])):
            if width == 0:
                continue
            B = block.reshape(N, width)
            if 0 < k < N:
                B = np.vstack([B[k:], np.repeat(B[-1:], k, axis=0)])
            parts.append(B.ravel())
        return np.concatenate(parts) if parts else v.copy()
