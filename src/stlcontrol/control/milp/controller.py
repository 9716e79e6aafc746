"""The MILP baseline as a controller: plan with HiGHS, hold each grid input (ZOH).

:func:`solve_milp` encodes a formula over a whole horizon (:mod:`.encode`) and solves it
(:mod:`.highs`). :class:`MILPController` wraps it in the controller interface of
:mod:`stlcontrol.control.base`: it solves once on ``init`` (or, with ``mode="mpc"``, again at
every grid step with the past fixed) and holds each grid input over its interval. Each
incumbent of an open-loop solve is replayed at ``sample_dt`` through the exact ZOH dynamics
and scored with :mod:`stlcontrol.stl.semantics` on the original (round) specification, so
the result knows when the first satisfying plan appeared.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ...errors import MILPEncodingError, SolverError
from ...stl.ast import Formula
from ..base import StepInfo, StepOutput
from .encode import BETWEEN, OBJECTIVES, check_grid, encode_milp, sample_count
from .highs import MILPResult, solve_model
from .rewrite import polygon_formula

__all__ = ["NO_SOLUTION", "MILPController", "MILPControllerState", "Replay", "make_replay",
           "solve_milp"]

#: Text appended to the status when no MILP solution exists and zeros are applied.
NO_SOLUTION = "no MILP solution; zero input applied"


def _require_linear(system) -> None:
    if getattr(system, "linear", None) is None:
        raise SolverError(
            f"system {getattr(system, 'name', system)!r} is not linear (system.linear is"
            " None); the MILP baseline needs linear dynamics xdot = A x + B u"
        )


@dataclass(frozen=True, eq=False)
class Replay:
    """``replay(states, inputs) -> (satisfied, robustness)`` of a grid plan from its ``x_0``.

    The grid inputs are held over each grid step and the state is propagated at ``dt`` with
    the exact ZOH of the linear system (what the simulation does); the specification (its
    round regions, aliases expanded) is scored on that trace by :mod:`stlcontrol.stl.semantics`.

    Attributes
    ----------
    Ad, Bd : numpy.ndarray
        The ZOH matrices of one step ``dt``.
    per_grid : int
        Steps ``dt`` per grid step.
    phi : Formula
    state_names : tuple of str
    dt : float
    """

    Ad: np.ndarray
    Bd: np.ndarray
    per_grid: int
    phi: Formula
    state_names: tuple[str, ...]
    dt: float

    def __call__(self, states: np.ndarray, inputs: np.ndarray) -> tuple[bool, float]:
        from ...stl.semantics import robustness

        K, r = inputs.shape[0], self.per_grid
        traj = np.empty((K * r + 1, states.shape[1]))
        x = traj[0] = states[0]
        for k in range(K):
            bu = self.Bd @ inputs[k]
            for i in range(r):
                x = self.Ad @ x + bu
                traj[k * r + i + 1] = x
        trace = {name: traj[:, i] for i, name in enumerate(self.state_names)}
        rho = float(robustness(self.phi, trace, self.dt)[0])
        return rho >= 0.0, rho


def make_replay(system, spec: Formula, grid_dt: float, sample_dt: float) -> Replay:
    """The :class:`Replay` of ``spec`` for plans on a ``grid_dt`` grid, at ``sample_dt``."""
    from ...dynamics import exact_zoh
    from ...stl.rewrite import expand_aliases

    A_c, B_c = system.linear
    Ad, Bd = exact_zoh(A_c, B_c, float(sample_dt))
    return Replay(Ad=Ad, Bd=Bd, per_grid=sample_count(grid_dt, sample_dt),
                  phi=expand_aliases(spec, system.aliases),
                  state_names=tuple(system.state_names), dt=float(sample_dt))


def solve_milp(system, phi: Formula, x0, T: float, grid_dt: float = 1.0, sides: int = 8,
               time_limit: float = 60.0, mip_gap: float = 1e-3, rho_min: float = 0.0,
               state_bounds=None, threads: int | None = None, *, big_m: float = 1e4,
               verbose: bool = False, highs_options: dict | None = None,
               sample_dt: float | None = None, objective: str = "robustness",
               rho_max: float | None = None, input_weight: float | None = None,
               between: str = "auto", replay: bool = True,
               then: str | None = None, secondary: str | None = "auto") -> MILPResult:
    """Plan the whole horizon ``[0, T]`` with the big-M MILP and HiGHS.

    Subject to the exact ZOH dynamics on the grid ``t_k = k grid_dt``, the input bounds, the
    state box and the polygon formula of ``phi`` holding at ``t = 0`` (at the grid times, and
    with ``sample_dt`` also between them where the semantics needs it).

    Parameters
    ----------
    system : ControlAffineSystem
        Linear (``system.linear`` is not None).
    phi : Formula
        Linear and ball predicates over states (see :func:`~.rewrite.polygon_formula`).
    x0 : array_like, shape (n,)
    T : float
        Horizon, a multiple of ``grid_dt``.
    grid_dt : float, optional
        Grid step; interval bounds must be multiples of it.
    sides : int, optional
        Polygon edges replacing each 2-D ball.
    time_limit : float, optional
        Seconds for HiGHS.
    mip_gap : float, optional
        Relative gap at which HiGHS stops.
    rho_min : float, optional
        Margin every predicate must hold by.
    state_bounds : optional
        State box (see :func:`~.encode.encode_milp`; default ``|position| <= 100``,
        ``|other state| <= 10``). It bounds the states and sets big-M.
    threads : int, optional
        HiGHS threads.
    big_m : float, optional
        Big-M for predicates unbounded over the box.
    verbose : bool, optional
        Print the HiGHS log.
    highs_options : dict, optional
        Further HiGHS options by name.
    sample_dt, objective, rho_max, input_weight, between
        See :func:`~.encode.encode_milp` (defaults as for :class:`MILPController`:
        the robustness objective, and ``between="auto"``).
    then : {None, "input"}, optional
        A second phase after the first satisfying plan (see :func:`~.highs.solve_model`).
    secondary : {"auto", "path", "input", "none"}, optional
        The lexicographic second phase of the robustness objective (see
        :class:`MILPController`).
    replay : bool, optional
        Replay every incumbent at ``sample_dt`` (or ``grid_dt``) and score ``phi`` on it
        (gives ``MILPResult.time_to_first_plan_s``).

    Returns
    -------
    MILPResult

    Raises
    ------
    SolverError
        For a non-linear system (or missing highspy).
    MILPEncodingError
        For a predicate that is neither linear nor a ball, or misaligned intervals.
    KeyboardInterrupt
        When :func:`stlcontrol.interrupt.request` was called during the solve.
    """
    _require_linear(system)
    if isinstance(phi, str):
        from ...stl.parser import parse

        phi = parse(phi, aliases=system.aliases)
    second = resolve_secondary(secondary, objective, then)
    model = encode_milp(system, phi, x0, T, grid_dt, sides=sides, rho_min=rho_min,
                        state_bounds=state_bounds, big_m=big_m, sample_dt=sample_dt,
                        objective=objective, rho_max=rho_max, input_weight=input_weight,
                        between=between, path=second == "path")
    hook = None
    if replay:
        hook = make_replay(system, phi, grid_dt, grid_dt if sample_dt is None else sample_dt)
    return solve_model(model, time_limit=time_limit, mip_gap=mip_gap, threads=threads,
                       verbose=verbose, highs_options=highs_options, replay=hook, then=then,
                       secondary=second)


#: Values of ``secondary`` (``"auto"``: ``"path"`` for the robustness objective without
#: ``then``, else none).
SECONDARY = ("auto", "path", "input", "none")


def resolve_secondary(secondary: str | None, objective: str, then: str | None) -> str | None:
    """The second phase :func:`~.highs.solve_model` runs: ``"path"``, ``"input"`` or None."""
    if secondary not in (*SECONDARY, None):
        raise MILPEncodingError(f"secondary must be one of {', '.join(map(repr, SECONDARY))},"
                                f" got {secondary!r}")
    if secondary in ("auto", None):
        return "path" if objective == "robustness" and then is None else None
    if secondary == "none":
        return None
    if objective != "robustness" or then is not None:
        raise MILPEncodingError(
            f"secondary = {secondary!r} follows the robustness phase: it needs objective"
            f" 'robustness' and no then (got objective {objective!r}, then {then!r})")
    return secondary


@dataclass(frozen=True, eq=False)
class MILPControllerState:
    """Explicit state of :class:`MILPController`.

    Attributes
    ----------
    t0 : float
        Time of ``init``; grid time ``k`` is ``t0 + k grid_dt``.
    result : MILPResult
        The current plan.
    solved_k : int
        Grid index at which the current plan was computed.
    reported : bool
        Whether the plan's solve time was already reported in a StepInfo.
    history : tuple of numpy.ndarray
        Measured states at grid times ``0 .. solved_k`` (the fixed past of MPC re-solves).
    solves : tuple of MILPResult
        Every solve so far (one in open loop; one per grid step in MPC).
    """

    t0: float
    result: MILPResult
    solved_k: int = 0
    reported: bool = False
    history: tuple[np.ndarray, ...] = ()
    solves: tuple[MILPResult, ...] = ()


class MILPController:
    """The MILP baseline as a controller: plan with HiGHS, hold each grid input (ZOH).

    Parameters
    ----------
    system : ControlAffineSystem
        Linear; otherwise :class:`~stlcontrol.errors.SolverError` at construction.
    spec : Formula or str
    T : float
        Planning horizon in seconds (a multiple of ``grid_dt``).
    grid_dt : float, optional
        MILP grid step. The simulation step should divide it.
    sides, time_limit, mip_gap, rho_min, state_bounds, threads, big_m, highs_options
        As for :func:`solve_milp` (``time_limit`` applies to every solve).
    sample_dt : float, optional
        The simulation's step: incumbents are replayed at it, and ``between="samples"``
        imposes the predicates at its samples between grid points. None: ``grid_dt``.
    between : {"auto", "hull", "samples", "grid"}, optional
        How predicates are imposed between grid points (:func:`~.encode.encode_milp`);
        ``"auto"`` (default): on the Bernstein hull of each step for integrator-like systems
        (safe at every instant), else at the samples of ``sample_dt``.
    objective : {"robustness", "input", "none"}, optional
        See :func:`~.encode.encode_milp`.
    rho_max, input_weight : float, optional
        See :func:`~.encode.encode_milp`.
    then : {None, "input"}, optional
        ``"input"``: after the first satisfying plan, minimise ``sum |u|`` for the rest of the
        time limit (needs ``objective="robustness"``; see :func:`~.highs.solve_model`).
    secondary : {"auto", "path", "input", "none"}, optional
        After the robustness phase (``objective="robustness"``, no ``then``): keep the
        margin it reached, to a tolerance, and minimise the L1 path length of the position
        states (``"path"``, the default through ``"auto"``) or ``sum |u|`` (``"input"``);
        ``"none"``: the robustness phase's plan (see the package docstring).
    mode : {"open_loop", "mpc"}, optional
        ``"open_loop"``: one whole-horizon solve on ``init``; ``step`` ignores the measured
        state. ``"mpc"``: at every grid time after the first, re-solve with the measured
        states at the past grid times fixed (their predicates evaluated on them) and the
        dynamics starting at the current measurement.
    mpc_horizon : float, optional
        In ``"mpc"`` mode, seconds planned ahead of the current grid time (a multiple of
        ``grid_dt``); predicates later than that are treated as satisfiable (optimistic, so
        recursive feasibility is not guaranteed). None: up to ``T`` (shrinking horizon).

    Attributes
    ----------
    name : str
        ``"milp"``.
    spec : Formula
        The original formula.
    polygon_spec : Formula
        The polygon formula the MILP enforces.
    milp_result : MILPResult or None
        The latest plan (set by ``init`` and by MPC re-solves).
    """

    name = "milp"

    def __init__(self, system, spec: Formula | str, T: float, grid_dt: float = 1.0, *,
                 sides: int = 8, time_limit: float = 60.0, mip_gap: float = 1e-3,
                 rho_min: float = 0.0, state_bounds=None, threads: int | None = None,
                 big_m: float = 1e4, mode: str = "open_loop",
                 mpc_horizon: float | None = None, highs_options: dict | None = None,
                 sample_dt: float | None = None, objective: str = "robustness",
                 rho_max: float | None = None, input_weight: float | None = None,
                 between: str = "auto", then: str | None = None,
                 secondary: str | None = "auto"):
        _require_linear(system)
        if isinstance(spec, str):
            from ...stl.parser import parse

            spec = parse(spec, aliases=system.aliases)
        if mode not in ("open_loop", "mpc"):
            raise MILPEncodingError(f"mode must be 'open_loop' or 'mpc', got {mode!r}")
        if objective not in OBJECTIVES:
            raise MILPEncodingError(
                f"objective must be one of {', '.join(map(repr, OBJECTIVES))}, got"
                f" {objective!r}"
            )
        if between not in BETWEEN:
            raise MILPEncodingError(
                f"between must be one of {', '.join(map(repr, BETWEEN))}, got {between!r}"
            )
        if then not in (None, "input") or (then == "input" and objective != "robustness"):
            raise MILPEncodingError(
                f"then must be None or 'input' (with objective 'robustness'), got {then!r}"
                f" with objective {objective!r}"
            )
        self.then = then
        self.secondary = resolve_secondary(secondary, objective, then)
        self.system = system
        self.spec = spec
        self.T = float(T)
        self.grid_dt = float(grid_dt)
        self.K = check_grid(T, grid_dt)
        sample_count(self.grid_dt, sample_dt)  # validates now rather than at init
        self.sample_dt = None if sample_dt is None else float(sample_dt)
        self.sides = sides
        self.time_limit = float(time_limit)
        self.mip_gap = float(mip_gap)
        self.rho_min = float(rho_min)
        self.rho_max = rho_max
        self.input_weight = input_weight
        self.objective = objective
        self.between = between
        self.state_bounds = state_bounds
        self.threads = threads
        self.big_m = float(big_m)
        self.highs_options = dict(highs_options or {})
        self.mode = mode
        self.plan_steps: int | None = None
        if mpc_horizon is not None:
            self.plan_steps = check_grid(mpc_horizon, grid_dt)
        # Validates the predicates and intervals now rather than at init.
        self.polygon_spec = polygon_formula(spec, sides, aliases=system.aliases, dt=grid_dt)
        self._replay = make_replay(system, spec, self.grid_dt,
                                   self.grid_dt if self.sample_dt is None else self.sample_dt)
        self.milp_result: MILPResult | None = None

    def _solve(self, known: np.ndarray) -> MILPResult:
        plan = self.plan_steps if self.mode == "mpc" else None
        model = encode_milp(self.system, self.spec, known, self.T, self.grid_dt,
                            sides=self.sides, rho_min=self.rho_min,
                            state_bounds=self.state_bounds, big_m=self.big_m, plan_steps=plan,
                            sample_dt=self.sample_dt, objective=self.objective,
                            rho_max=self.rho_max, input_weight=self.input_weight,
                            between=self.between, path=self.secondary == "path")
        # Incumbents are replayed only for a whole-horizon plan from x_0 (an MPC re-solve's
        # past between grid points is not in the model).
        whole = model.k_known == 0 and model.u_cols.shape[0] == self.K
        res = solve_model(model, time_limit=self.time_limit, mip_gap=self.mip_gap,
                          threads=self.threads, highs_options=self.highs_options,
                          replay=self._replay if whole else None, then=self.then,
                          secondary=self.secondary)
        self.milp_result = res
        return res

    def init(self, x0, t0: float = 0.0) -> MILPControllerState:
        """Solve the MILP from ``x0`` (grid time 0 is ``t0``).

        Parameters
        ----------
        x0 : array_like, shape (n,)
        t0 : float, optional

        Returns
        -------
        MILPControllerState
        """
        x0 = np.asarray(x0, dtype=float).ravel()
        res = self._solve(x0)
        return MILPControllerState(t0=float(t0), result=res, solved_k=0, reported=False,
                                   history=(x0.copy(),), solves=(res,))

    def _grid_index(self, state: MILPControllerState, t: float) -> int:
        q = (float(t) - state.t0) / self.grid_dt
        return max(0, int(math.floor(q + 1e-9)))

    def step(self, state: MILPControllerState, x, t: float) -> StepOutput:
        """The planned input at ``t`` (held over its grid interval).

        Parameters
        ----------
        state : MILPControllerState
        x : array_like, shape (n,)
            Measured state (used only in ``"mpc"`` mode, at grid times).
        t : float

        Returns
        -------
        StepOutput
            ``info.success`` is whether the plan in use has a MILP solution; without one the
            input is zero and ``info.status`` says ``"no MILP solution; zero input applied"``.
            ``solve_time_s`` is the MILP's on the first step after a solve, 0 otherwise.
        """
        k = self._grid_index(state, t)
        if self.mode == "mpc" and state.solved_k < k < self.K:
            if k != state.solved_k + 1:
                raise MILPEncodingError(
                    f"MPC mode needs a step at every grid time: last re-solve at grid index"
                    f" {state.solved_k}, now t = {t:g} is grid index {k}"
                )
            hist = (*state.history, np.asarray(x, dtype=float).ravel().copy())
            res = self._solve(np.vstack(hist))
            state = MILPControllerState(t0=state.t0, result=res, solved_k=k, reported=False,
                                        history=hist, solves=(*state.solves, res))
        res = state.result
        solve_time = 0.0 if state.reported else res.solve_time_s
        new_state = replace(state, reported=True)
        zero = np.zeros(self.system.m)
        if not res.has_solution:
            info = StepInfo(success=False, status=f"{res.status}: {NO_SOLUTION}", iterations=-1,
                            slack=0.0, solve_time_s=solve_time)
            return StepOutput(u=zero, info=info, state=new_state)
        if k >= self.K:
            info = StepInfo(success=True,
                            status=f"{res.status}; past the MILP horizon T={self.T:g}: zero"
                                   " input applied",
                            iterations=-1, slack=0.0, solve_time_s=solve_time,
                            objective=res.objective)
            return StepOutput(u=zero, info=info, state=new_state)
        assert res.inputs is not None  # has_solution
        u = np.array(res.inputs[k], dtype=float)
        info = StepInfo(success=True, status=res.status, iterations=-1, slack=0.0,
                        solve_time_s=solve_time, objective=res.objective)
        return StepOutput(u=u, info=info, state=new_state)
