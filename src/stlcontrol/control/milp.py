"""The mixed-integer (MILP) baseline: big-M encoding of STL solved with HiGHS.

:func:`solve_milp` encodes a formula over a whole horizon (:mod:`.milp_encoding`: balls become
polygons, predicates binaries, dynamics exact ZOH on the grid, objective ``sum |u|``) and
solves it with HiGHS (``highspy``; the constraint matrix is passed in one ``passModel`` call).
:class:`MILPController` wraps it in the controller interface of :mod:`.base`: it solves once
on ``init`` (or, with ``mode="mpc"``, again at every grid step with the past fixed) and holds
each grid input over its interval.

The result is never invented: if HiGHS reports no feasible point, ``has_solution`` is False,
``states`` and ``inputs`` are None, and the controller applies zeros and says so.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..errors import SolverError
from ..stl.ast import Formula
from .base import StepInfo, StepOutput
from .milp_encoding import (
    MILPEncodingError,
    MILPModel,
    _check_grid,
    encode_milp,
    polygon_formula,
)

__all__ = [
    "MILPController",
    "MILPControllerState",
    "MILPEncodingError",
    "MILPModel",
    "MILPResult",
    "encode_milp",
    "polygon_formula",
    "solve_milp",
    "solve_model",
]

#: Text appended to the status when no MILP solution exists and zeros are applied.
NO_SOLUTION = "no MILP solution; zero input applied"


@dataclass(frozen=True, eq=False)
class MILPResult:
    """Outcome of one MILP solve.

    Attributes
    ----------
    status : str
        HiGHS model status string (``"Optimal"``, ``"Time limit reached"``, ``"Infeasible"``..).
    has_solution : bool
        HiGHS holds a feasible point (possibly not proven optimal).
    gap : float
        Relative MIP gap of that point (``inf`` without a solution, 0 for a pure LP optimum).
    objective : float
        ``sum_k sum_i |u_k,i|`` of the solution (nan without one).
    dual_bound : float
        HiGHS's lower bound on the objective.
    solve_time_s, setup_time_s : float
        Wall time of ``Highs.run`` and of encoding plus ``passModel``.
    n_binaries, n_continuous, n_constraints : int
        Model size (constraints are rows, not counting variable bounds).
    times : numpy.ndarray, shape (K + 1,)
        Grid times.
    states : numpy.ndarray, shape (K + 1, n), or None
    inputs : numpy.ndarray, shape (K, m), or None
        ``inputs[k]`` is held on ``[t_k, t_k+1)``; rows before a fixed past (MPC) are nan.
    max_violation : float
        Largest violation of a row, bound or integrality by the returned point (nan if none).
    spec, polygon_spec : Formula
        The original formula and the polygon formula that was encoded.
    grid_dt : float
    node_count : int
        Branch-and-bound nodes.
    """

    status: str
    has_solution: bool
    gap: float
    objective: float
    solve_time_s: float
    setup_time_s: float
    n_binaries: int
    n_continuous: int
    n_constraints: int
    times: np.ndarray
    states: np.ndarray | None
    inputs: np.ndarray | None
    dual_bound: float = float("nan")
    max_violation: float = float("nan")
    spec: Formula | None = field(default=None, repr=False)
    polygon_spec: Formula | None = field(default=None, repr=False)
    grid_dt: float = 1.0
    node_count: int = 0

    def trace(self, state_names) -> dict[str, np.ndarray]:
        """The grid state trajectory as a trace (name -> samples) for the semantics module.

        Raises
        ------
        SolverError
            If there is no solution.
        """
        if self.states is None:
            raise SolverError(f"the MILP has no solution (status {self.status!r}): no trace")
        return {name: self.states[:, i] for i, name in enumerate(state_names)}


def _import_highspy():
    try:
        import highspy
    except ImportError:  # pragma: no cover - highspy is a dev dependency
        raise SolverError(
            "the MILP baseline needs highspy: pip install 'stlcontrol[milp]'"
        ) from None
    return highspy


def _violation(model: MILPModel, x: np.ndarray) -> float:
    act = model.A @ x
    worst = 0.0
    with np.errstate(invalid="ignore"):
        worst = max(worst, float(np.max(model.row_lower - act, initial=0.0)))
        worst = max(worst, float(np.max(act - model.row_upper, initial=0.0)))
        worst = max(worst, float(np.max(model.col_lower - x, initial=0.0)))
        worst = max(worst, float(np.max(x - model.col_upper, initial=0.0)))
    xi = x[model.integer]
    if xi.size:
        worst = max(worst, float(np.max(np.abs(xi - np.round(xi)))))
    return worst


def solve_model(model: MILPModel, *, time_limit: float = 60.0, mip_gap: float = 1e-3,
                threads: int | None = None, verbose: bool = False,
                seed: int = 0, highs_options: dict | None = None) -> MILPResult:
    """Solve an encoded model with HiGHS.

    Parameters
    ----------
    model : MILPModel
        From :func:`~stlcontrol.control.milp_encoding.encode_milp` (its bounds may be edited).
    time_limit : float, optional
        HiGHS ``time_limit`` in seconds.
    mip_gap : float, optional
        HiGHS ``mip_rel_gap``: stop when the relative gap is below it.
    threads : int, optional
        HiGHS ``threads`` (None: HiGHS's default). HiGHS sizes its global thread pool on the
        first solve of the process, so later changes may only take effect after
        ``Highs.resetGlobalScheduler``.
    verbose : bool, optional
        Print the HiGHS log.
    seed : int, optional
        HiGHS ``random_seed``.
    highs_options : dict, optional
        Further HiGHS options by name (e.g. ``{"mip_heuristic_effort": 0.3}``), set last.

    Returns
    -------
    MILPResult

    Raises
    ------
    SolverError
        If highspy is missing or HiGHS rejects the model or an option.
    """
    highspy = _import_highspy()
    t0 = time.perf_counter()
    h = highspy.Highs()
    opts: dict[str, Any] = {
        "output_flag": bool(verbose),
        "time_limit": float(time_limit),
        "mip_rel_gap": float(mip_gap),
        "random_seed": int(seed),
    }
    if threads is not None:
        opts["threads"] = int(threads)
    opts.update(highs_options or {})
    for key, value in opts.items():
        if h.setOptionValue(key, value) == highspy.HighsStatus.kError:
            raise SolverError(f"HiGHS rejected option {key}={value!r}")
    inf = highspy.kHighsInf
    lp = highspy.HighsLp()
    A = model.A.tocsc()
    lp.num_col_ = int(A.shape[1])
    lp.num_row_ = int(A.shape[0])
    lp.col_cost_ = np.asarray(model.cost, dtype=float)
    lp.col_lower_ = np.nan_to_num(model.col_lower, neginf=-inf, posinf=inf)
    lp.col_upper_ = np.nan_to_num(model.col_upper, neginf=-inf, posinf=inf)
    lp.row_lower_ = np.nan_to_num(model.row_lower, neginf=-inf, posinf=inf)
    lp.row_upper_ = np.nan_to_num(model.row_upper, neginf=-inf, posinf=inf)
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.num_col_ = int(A.shape[1])
    lp.a_matrix_.num_row_ = int(A.shape[0])
    lp.a_matrix_.start_ = A.indptr.astype(np.int32)
    lp.a_matrix_.index_ = A.indices.astype(np.int32)
    lp.a_matrix_.value_ = A.data.astype(float)
    is_mip = bool(np.any(model.integer))
    if is_mip:
        cont, integ = highspy.HighsVarType.kContinuous, highspy.HighsVarType.kInteger
        lp.integrality_ = [integ if v else cont for v in model.integer]
    if h.passModel(lp) == highspy.HighsStatus.kError:
        raise SolverError(
            f"HiGHS rejected the model ({lp.num_col_} columns, {lp.num_row_} rows)"
        )
    setup = model.setup_time_s + (time.perf_counter() - t0)

    t1 = time.perf_counter()
    h.run()
    solve_time = time.perf_counter() - t1
    ms = h.getModelStatus()
    status = h.modelStatusToString(ms)
    info = h.getInfo()
    feasible = int(info.primal_solution_status) == 2  # kSolutionStatusFeasible
    states = inputs = None
    objective = math.nan
    gap = math.inf
    viol = math.nan
    if feasible:
        x = np.asarray(h.getSolution().col_value, dtype=float)
        viol = _violation(model, x)
        states = x[model.x_cols]
        inputs = np.full(model.u_cols.shape, np.nan)
        mask = model.u_cols >= 0
        inputs[mask] = x[model.u_cols[mask]]
        objective = float(info.objective_function_value)
        if is_mip:
            gap = float(info.mip_gap)
        else:
            gap = 0.0 if ms == highspy.HighsModelStatus.kOptimal else math.nan
    dual = float(info.mip_dual_bound) if is_mip else objective
    return MILPResult(
        status=status, has_solution=feasible, gap=gap, objective=objective,
        solve_time_s=solve_time, setup_time_s=setup, n_binaries=model.n_binaries,
        n_continuous=model.n_continuous, n_constraints=model.n_constraints,
        times=model.times.copy(), states=states, inputs=inputs, dual_bound=dual,
        max_violation=viol, spec=model.spec, polygon_spec=model.polygon_spec,
        grid_dt=model.grid_dt, node_count=int(info.mip_node_count) if is_mip else 0,
    )


def solve_milp(system, phi: Formula, x0, T: float, grid_dt: float = 1.0, sides: int = 8,
               time_limit: float = 60.0, mip_gap: float = 1e-3, rho_min: float = 0.0,
               state_bounds=None, threads: int | None = None, *, big_m: float = 1e4,
               verbose: bool = False, highs_options: dict | None = None) -> MILPResult:
    """Plan the whole horizon ``[0, T]`` with the big-M MILP and HiGHS.

    Minimises the L1 input effort ``sum_k sum_i |u_k,i|`` subject to the exact ZOH dynamics
    on the grid ``t_k = k grid_dt``, the input bounds, the state box and the polygon formula
    of ``phi`` holding at ``t = 0`` (checked at the grid times only).

    Parameters
    ----------
    system : ControlAffineSystem
        Linear (``system.linear`` is not None).
    phi : Formula
        Linear and ball predicates over states (see :func:`polygon_formula`).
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
        Margin every predicate must hold by at the grid times.
    state_bounds : optional
        State box (see :func:`~stlcontrol.control.milp_encoding.encode_milp`; default
        ``|position| <= 100``, ``|other state| <= 10``). It bounds the states and sets big-M.
    threads : int, optional
        HiGHS threads.
    big_m : float, optional
        Big-M for predicates unbounded over the box.
    verbose : bool, optional
        Print the HiGHS log.
    highs_options : dict, optional
        Further HiGHS options by name.

    Returns
    -------
    MILPResult

    Raises
    ------
    SolverError
        For a non-linear system (or missing highspy).
    MILPEncodingError
        For a predicate that is neither linear nor a ball, or misaligned intervals.
    """
    model = encode_milp(system, phi, x0, T, grid_dt, sides=sides, rho_min=rho_min,
                        state_bounds=state_bounds, big_m=big_m)
    return solve_model(model, time_limit=time_limit, mip_gap=mip_gap, threads=threads,
                       verbose=verbose, highs_options=highs_options)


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
    """

    t0: float
    result: MILPResult
    solved_k: int = 0
    reported: bool = False
    history: tuple[np.ndarray, ...] = ()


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
        The polygon formula the MILP enforces at the grid times.
    milp_result : MILPResult or None
        The latest plan (set by ``init`` and by MPC re-solves).
    """

    name = "milp"

    def __init__(self, system, spec: Formula | str, T: float, grid_dt: float = 1.0, *,
                 sides: int = 8, time_limit: float = 60.0, mip_gap: float = 1e-3,
                 rho_min: float = 0.0, state_bounds=None, threads: int | None = None,
                 big_m: float = 1e4, mode: str = "open_loop",
                 mpc_horizon: float | None = None, highs_options: dict | None = None):
        if getattr(system, "linear", None) is None:
            raise SolverError(
                f"system {getattr(system, 'name', system)!r} is not linear (system.linear is"
                " None); the MILP baseline needs linear dynamics xdot = A x + B u"
            )
        if isinstance(spec, str):
            from ..stl.parser import parse

            spec = parse(spec)
        if mode not in ("open_loop", "mpc"):
            raise MILPEncodingError(f"mode must be 'open_loop' or 'mpc', got {mode!r}")
        self.system = system
        self.spec = spec
        self.T = float(T)
        self.grid_dt = float(grid_dt)
        self.K = _check_grid(T, grid_dt)
        self.sides = sides
        self.time_limit = float(time_limit)
        self.mip_gap = float(mip_gap)
        self.rho_min = float(rho_min)
        self.state_bounds = state_bounds
        self.threads = threads
        self.big_m = float(big_m)
        self.highs_options = dict(highs_options or {})
        self.mode = mode
        self.plan_steps: int | None = None
        if mpc_horizon is not None:
            self.plan_steps = _check_grid(mpc_horizon, grid_dt)
        # Validates the predicates and intervals now rather than at init.
        self.polygon_spec = polygon_formula(spec, sides, aliases=system.aliases, dt=grid_dt)
        self.milp_result: MILPResult | None = None

    def _solve(self, known: np.ndarray) -> MILPResult:
        plan = self.plan_steps if self.mode == "mpc" else None
        model = encode_milp(self.system, self.spec, known, self.T, self.grid_dt,
                            sides=self.sides, rho_min=self.rho_min,
                            state_bounds=self.state_bounds, big_m=self.big_m, plan_steps=plan)
        res = solve_model(model, time_limit=self.time_limit, mip_gap=self.mip_gap,
                          threads=self.threads, highs_options=self.highs_options)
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
                                   history=(x0.copy(),))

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
                                        history=hist)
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
        u = np.asarray(res.inputs[k], dtype=float).copy()
        info = StepInfo(success=True, status=res.status, iterations=-1, slack=0.0,
                        solve_time_s=solve_time, objective=res.objective)
        return StepOutput(u=u, info=info, state=new_state)
