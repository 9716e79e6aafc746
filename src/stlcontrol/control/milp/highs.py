"""The HiGHS glue: pass an encoded model in one call, solve it, record its incumbents.

:func:`solve_model` hands the constraint matrix to HiGHS (``highspy``) in one ``passModel``
call and registers one callback for three events:

- ``kCallbackMipImprovingSolution``: every new incumbent is recorded with its time since the
  solve started and its objective (:class:`Incumbent`); an optional ``replay`` hook maps the
  incumbent's grid plan to whether its replay satisfies the specification, so the result
  knows the time of the first *satisfying* plan, not only of the first incumbent;
- ``kCallbackMipInterrupt`` and ``kCallbackSimplexInterrupt``: poll
  :func:`stlcontrol.interrupt.requested` and ask HiGHS to stop when it is set. After the solve
  a requested interrupt raises :class:`KeyboardInterrupt` (a Ctrl-C stops a MILP within a
  callback interval, well under a second, instead of at its time limit).

The result is never invented: if HiGHS reports no feasible point, ``has_solution`` is False,
``states`` and ``inputs`` are None.

Size: about 550 lines, the whole HiGHS interface in one place: the model build through
highspy's arrays, the callbacks, the phases of the objective and the reading of HiGHS's
statuses, which must agree with each other.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ... import interrupt
from ...errors import SolverError
from ...stl.ast import Formula
from .encode import MILPModel

__all__ = ["Incumbent", "MILPResult", "solve_model"]

#: ``replay(states, inputs) -> (satisfied, robustness)`` for an incumbent's grid plan.
ReplayFn = Callable[[np.ndarray, np.ndarray], tuple[bool, float]]


@dataclass(frozen=True)
class Incumbent:
    """One improving solution found by HiGHS.

    Attributes
    ----------
    time_s : float
        Seconds since the solve started (``Highs.run``).
    objective : float
        Its objective value (for ``objective="robustness"``: ``-r`` plus any input cost).
    satisfied : bool or None
        Whether its replay satisfies the specification (None: not replayed).
    robustness : float
        Robustness of the replay (nan if not replayed).
    phase : int
        1, or 2 for the second phase (``then="input"`` or ``secondary``).
    """

    time_s: float
    objective: float
    satisfied: bool | None = None
    robustness: float = float("nan")
    phase: int = 1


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
    incumbents : tuple of Incumbent
        Every improving solution, in the order HiGHS found them.
    objective_kind : str
        The model's objective (``"robustness"``, ``"input"`` or ``"none"``).
    margin : float
        The robustness margin ``r`` of the solution (``objective="robustness"``; else nan).
    sample_dt : float or None
        Step of the samples between grid points at which the predicates were imposed.
    between : str
        How the predicates were imposed between grid points (``"grid"``, ``"samples"``,
        ``"hull"``; see :mod:`.encode`).
    phase2_start_s : float
        Seconds into the solve at which the second phase started (nan: none).
    phase1_margin : float
        With ``secondary``: the margin ``r`` the robustness phase reached (nan: none).
    margin_floor : float
        With ``secondary``: the bound ``r >= phase1_margin - tolerance`` the second phase
        kept (nan: none).
    phase2_status : str
        With ``secondary``: HiGHS's status at the end of the second phase (``status`` is
        then the robustness phase's; empty: no such phase).
    replay_dt : float or None
        Step at which the incumbents were replayed (the replay hook's ``dt``; None: none).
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
    incumbents: tuple[Incumbent, ...] = ()
    objective_kind: str = "input"
    margin: float = float("nan")
    sample_dt: float | None = None
    between: str = "grid"
    phase2_start_s: float = float("nan")
    replay_dt: float | None = None
    phase1_margin: float = float("nan")
    margin_floor: float = float("nan")
    phase2_status: str = ""

    @property
    def time_to_first_incumbent_s(self) -> float:
        """Seconds from the start of the encoding to HiGHS's first incumbent (nan if none).

        ``setup_time_s`` (encoding and ``passModel``) plus the incumbent's ``time_s``.
        """
        if not self.incumbents:
            return math.nan
        return self.setup_time_s + self.incumbents[0].time_s

    @property
    def time_to_first_plan_s(self) -> float:
        """Seconds from the start of the encoding to the first incumbent whose replay
        satisfies the spec (nan if none; incumbents not replayed do not count)."""
        for inc in self.incumbents:
            if inc.satisfied:
                return self.setup_time_s + inc.time_s
        return math.nan

    def solver_info(self) -> dict[str, Any]:
        """The solver facts a comparison reports (plain Python values, JSON-ready)."""
        return {
            "status": self.status, "has_solution": bool(self.has_solution),
            "gap": float(self.gap), "objective": float(self.objective),
            "objective_kind": self.objective_kind, "margin": float(self.margin),
            "solve_time_s": float(self.solve_time_s), "setup_time_s": float(self.setup_time_s),
            "n_binaries": int(self.n_binaries), "n_continuous": int(self.n_continuous),
            "n_constraints": int(self.n_constraints), "grid_dt": float(self.grid_dt),
            "sample_dt": self.sample_dt, "between": self.between,
            "phase2_start_s": float(self.phase2_start_s), "replay_dt": self.replay_dt,
            "phase1_margin": float(self.phase1_margin),
            "margin_floor": float(self.margin_floor), "phase2_status": self.phase2_status,
            "time_to_first_incumbent_s": float(self.time_to_first_incumbent_s),
            "time_to_first_plan_s": float(self.time_to_first_plan_s),
            "incumbents": [
                {"time_s": float(i.time_s), "objective": float(i.objective),
                 "satisfied": i.satisfied, "robustness": float(i.robustness),
                 "phase": i.phase}
                for i in self.incumbents
            ],
        }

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
                threads: int | None = None, verbose: bool = False, seed: int = 0,
                highs_options: dict | None = None,
                replay: ReplayFn | None = None, then: str | None = None,
                secondary: str | None = None) -> MILPResult:
    """Solve an encoded model with HiGHS, recording every incumbent.

    Parameters
    ----------
    model : MILPModel
        From :func:`~.encode.encode_milp` (its bounds may be edited).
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
    replay : callable, optional
        ``replay(states, inputs) -> (satisfied, robustness)``, called in the callback on each
        incumbent's grid plan.
    then : {None, "input"}, optional
        ``"input"``: stop the first phase at its first satisfying incumbent (the first one if
        there is no replay hook), then minimise ``sum |u|`` (the model's ``s_cols``; the
        margin ``r`` keeps only its bound ``r >= rho_min``) from that plan for the rest of
        the time limit (HiGHS ``setSolution``: the plan is the second phase's incumbent).
    secondary : {None, "path", "input"}, optional
        A lexicographic second phase for ``objective="robustness"`` (without ``then``): the
        robustness phase runs to its end (optimal, ``mip_gap``, or
        ``1 - SECONDARY_SHARE`` of the time limit); then the margin is kept,
        ``r >= r_1 - tol`` with ``tol = ROBUSTNESS_TOL * model.scale + mip_gap |r_1|``,
        and, with every binary fixed at its phase-1 value (an LP: the phase-1 plan's
        discrete choices are kept), the L1 path length (``"path"``, the model's ``d_cols``)
        or ``sum |u|`` (``"input"``) is minimised within the rest of the time limit.
        Then the binaries are freed and HiGHS searches from the LP's plan for at most as
        long as the robustness phase took (``SECONDARY_MIN_S`` at least). ``status``,
        ``gap``, ``dual_bound`` and ``node_count`` are then the robustness phase's
        (``phase2_status``: the second phase's).

    Returns
    -------
    MILPResult

    Raises
    ------
    SolverError
        If highspy is missing or HiGHS rejects the model or an option.
    KeyboardInterrupt
        If :func:`stlcontrol.interrupt.requested` is set when the solve returns (HiGHS was
        asked to stop at its next callback).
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
    recorder = _Recorder(model, replay)
    cbt = highspy.cb.HighsCallbackType
    h.setCallback(recorder, None)
    for kind in (cbt.kCallbackMipImprovingSolution, cbt.kCallbackMipInterrupt,
                 cbt.kCallbackSimplexInterrupt, cbt.kCallbackIpmInterrupt):
        h.startCallback(kind)
    recorder.improving = int(cbt.kCallbackMipImprovingSolution)
    setup = model.setup_time_s + (time.perf_counter() - t0)

    if then not in (None, "input"):
        raise SolverError(f"then must be None or 'input', got {then!r}")
    if then == "input" and model.s_cols.size == 0:
        raise SolverError("then='input' needs the L1 columns of objective='robustness'")
    if secondary not in (None, "path", "input"):
        raise SolverError(f"secondary must be None, 'path' or 'input', got {secondary!r}")
    if secondary is not None and (then is not None or model.r_col < 0):
        raise SolverError("secondary needs objective='robustness' and no then")
    if secondary == "path" and model.d_cols.size == 0 and model.s_cols.size:
        raise SolverError("secondary='path' needs the path columns (encode_milp(path=True))")
    recorder.stop_at_plan = then is not None

    if interrupt.requested():
        raise KeyboardInterrupt
    # A Ctrl-C during the solve only sets the flag, which the callback polls: a
    # KeyboardInterrupt raised inside HiGHS's callback machinery would turn into a "Solve
    # error" and be lost (measured with highspy 1.16).
    with interrupt.deferred_sigint():
        t1 = time.perf_counter()
        phase2_start, floor1, facts1 = _run(h, highspy, model, recorder, then,
                                            float(time_limit), t1, secondary, float(mip_gap))
    solve_time = time.perf_counter() - t1
    if recorder.error is not None:
        raise recorder.error
    if interrupt.requested():
        raise KeyboardInterrupt
    ms = h.getModelStatus()
    status = h.modelStatusToString(ms)
    phase2_status = ""
    if facts1 is not None:  # the robustness phase's status; the second phase's apart
        status, phase2_status = facts1[3], status
    info = h.getInfo()
    feasible = int(info.primal_solution_status) == 2  # kSolutionStatusFeasible
    states = inputs = None
    objective = margin = math.nan
    gap = math.inf
    viol = math.nan
    if feasible or recorder.fallback is not None:
        x = (np.asarray(h.getSolution().col_value, dtype=float) if recorder.fallback is None
             else recorder.fallback)
        feasible = True
        viol = _violation(model, x)
        states, inputs = _plan(model, x)
        objective = (float(info.objective_function_value) if recorder.fallback is None
                     else float(model.cost @ x))
        if model.r_col >= 0:
            margin = float(x[model.r_col])
        if facts1 is not None:  # the gap of the MIP (phase 1), not of the phase-2 LP
            gap = facts1[0]
        elif is_mip:
            gap = float(info.mip_gap)
        else:
            gap = 0.0 if ms == highspy.HighsModelStatus.kOptimal else math.nan
    dual = float(info.mip_dual_bound) if is_mip else objective
    nodes = int(info.mip_node_count) if is_mip else 0
    if facts1 is not None:
        dual, nodes = facts1[1], facts1[2]
    return MILPResult(
        status=status, has_solution=feasible, gap=gap, objective=objective,
        solve_time_s=solve_time, setup_time_s=setup, n_binaries=model.n_binaries,
        n_continuous=model.n_continuous, n_constraints=model.n_constraints,
        times=model.times.copy(), states=states, inputs=inputs, dual_bound=dual,
        max_violation=viol, spec=model.spec, polygon_spec=model.polygon_spec,
        grid_dt=model.grid_dt, node_count=nodes,
        incumbents=tuple(recorder.incumbents),
        objective_kind=(f"{model.objective}, then {then or secondary}"
                        if (then or secondary) else model.objective),
        margin=margin, sample_dt=model.sample_dt, between=model.between,
        phase2_start_s=phase2_start, replay_dt=getattr(replay, "dt", None),
        phase1_margin=floor1[0], margin_floor=floor1[1], phase2_status=phase2_status,
    )


#: With ``secondary``, the share of the time limit kept for the second phase (the robustness
#: phase stops at ``1 - SECONDARY_SHARE`` of it if it has not finished).
SECONDARY_SHARE = 0.25
#: With ``secondary``, the least seconds of the second phase's MIP search (which otherwise
#: gets as long as the robustness phase took).
SECONDARY_MIN_S = 1.0
#: With ``secondary``, the margin may drop by this fraction of the problem's size
#: (``MILPModel.scale``, the widest position range of the state box), plus ``mip_gap |r_1|``.
ROBUSTNESS_TOL = 1e-5


def _run(h, highspy, model: MILPModel, recorder: _Recorder, then: str | None,
         time_limit: float, t1: float, secondary: str | None = None, mip_gap: float = 0.0
         ) -> tuple[float, tuple[float, float], tuple[float, float, int, str] | None]:
    """Phase 1 (and phase 2 for ``then="input"`` or ``secondary``); returns phase 2's start
    (nan: none) and, for ``secondary``, (phase-1 margin, margin floor) (nan: none) and the
    phase-1 MIP's (gap, dual bound, node count, status) (None: no such phase 2)."""
    recorder.start = t1
    if secondary is not None:
        h.setOptionValue("time_limit", (1.0 - SECONDARY_SHARE) * time_limit)
    h.run()
    if recorder.error is not None:  # an exception in the callback is not swallowed
        raise recorder.error
    if interrupt.requested():
        raise KeyboardInterrupt
    phase2_start = math.nan
    floor = (math.nan, math.nan)
    remaining = time_limit - (time.perf_counter() - t1)
    feasible = int(h.getInfo().primal_solution_status) == 2
    if secondary is not None and feasible and remaining > 0:
        # Phase 2: keep the margin phase 1 reached (to a tolerance) and its discrete choices
        # (every binary fixed at its phase-1 value: an LP, solved in a fraction of the time
        # the MIP took), and minimise the path length or sum |u|.
        info1 = h.getInfo()
        facts = (float(info1.mip_gap), float(info1.mip_dual_bound),
                 int(info1.mip_node_count), h.modelStatusToString(h.getModelStatus()))
        x1 = np.asarray(h.getSolution().col_value, dtype=float)
        r1 = float(x1[model.r_col])
        tol = ROBUSTNESS_TOL * model.scale + mip_gap * abs(r1)
        lo = max(float(model.col_lower[model.r_col]), r1 - tol)
        h.changeColBounds(model.r_col, lo, float(model.col_upper[model.r_col]))
        floor = (r1, lo)
        ints = np.flatnonzero(model.integer).astype(np.int32)
        if ints.size:
            vals = np.round(x1[ints])
            h.changeColsBounds(ints.size, ints, vals, vals)
            h.changeColsIntegrality(ints.size, ints, np.array(
                [highspy.HighsVarType.kContinuous] * ints.size))
        cost = np.zeros(model.cost.size)
        cost[model.d_cols if secondary == "path" and model.d_cols.size else model.s_cols] = 1.0
        h.changeColsCost(cost.size, np.arange(cost.size, dtype=np.int32), cost)
        h.setOptionValue("time_limit", remaining)
        recorder.phase, recorder.stop = 2, False
        phase2_start = time.perf_counter() - t1
        h.run()
        if int(h.getInfo().primal_solution_status) != 2:
            recorder.fallback = x1  # no LP solution in the time left: the phase-1 plan stands
            return phase2_start, floor, facts
        # Then the binaries are freed again (other sides of an obstacle, other times of a
        # visit) and HiGHS searches from the LP's plan, for at most as long as phase 1 took.
        remaining = time_limit - (time.perf_counter() - t1)
        budget = min(remaining, max(SECONDARY_MIN_S, phase2_start))
        if ints.size and budget > 0:
            x2 = np.asarray(h.getSolution().col_value, dtype=float)
            h.changeColsIntegrality(ints.size, ints, np.array(
                [highspy.HighsVarType.kInteger] * ints.size))
            h.changeColsBounds(ints.size, ints, model.col_lower[ints], model.col_upper[ints])
            start = highspy.HighsSolution()
            start.col_value = x2.tolist()
            start.value_valid = True
            h.setSolution(start)
            h.setOptionValue("time_limit", budget)
            h.run()
            if int(h.getInfo().primal_solution_status) != 2:
                recorder.fallback = x2
        return phase2_start, floor, facts
    if (then == "input" and feasible and remaining > 0):
        # Phase 2: same model, objective sum |u|, warm-started at the phase-1 plan.
        x1 = np.asarray(h.getSolution().col_value, dtype=float)
        cost = np.zeros(model.cost.size)
        cost[model.s_cols] = 1.0
        h.changeColsCost(cost.size, np.arange(cost.size, dtype=np.int32), cost)
        start = highspy.HighsSolution()
        start.col_value = x1.tolist()
        start.value_valid = True
        h.setSolution(start)
        h.setOptionValue("time_limit", remaining)
        recorder.phase, recorder.stop_at_plan, recorder.stop = 2, False, False
        phase2_start = time.perf_counter() - t1
        h.run()
    return phase2_start, floor, None


def _plan(model: MILPModel, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Grid states and inputs of a solution vector (inputs of the fixed past are nan)."""
    states = x[model.x_cols]
    inputs = np.full(model.u_cols.shape, np.nan)
    mask = model.u_cols >= 0
    inputs[mask] = x[model.u_cols[mask]]
    return states, inputs


class _Recorder:
    """The HiGHS callback: records incumbents, polls the interrupt flag.

    HiGHS calls it from C++; an exception raised here would be lost, so it is kept and
    raised after the solve.
    """

    def __init__(self, model: MILPModel, replay: ReplayFn | None):
        self.model = model
        self.replay = replay
        self.incumbents: list[Incumbent] = []
        self.start = time.perf_counter()
        self.improving = -1
        self.phase = 1
        self.stop_at_plan = False  # end phase 1 at its first satisfying incumbent
        self.stop = False
        self.error: BaseException | None = None
        self.fallback: np.ndarray | None = None  # the plan if a second phase found none

    def __call__(self, callback_type, message, data_out, data_in, user_data) -> None:
        try:
            if int(callback_type) == self.improving:
                self._record(data_out)
            elif data_in is not None:
                # Assigned both ways: HiGHS keeps the flag between runs of one Highs object.
                data_in.user_interrupt = bool(self.stop or interrupt.requested())
        except BaseException as exc:  # noqa: BLE001 - re-raised after the solve
            self.error = exc
            if data_in is not None:
                data_in.user_interrupt = True

    def _record(self, data_out) -> None:
        # Wall time since the start, including the replays of earlier incumbents (a few ms
        # each): what a user checking each plan would wait.
        t = time.perf_counter() - self.start
        objective = float(data_out.objective_function_value)
        satisfied, rho = None, math.nan
        if self.replay is not None:
            x = np.asarray(data_out.mip_solution, dtype=float)
            if x.size == self.model.cost.size:
                states, inputs = _plan(self.model, x)
                satisfied, rho = self.replay(states, inputs)
                satisfied, rho = bool(satisfied), float(rho)
        self.incumbents.append(Incumbent(t, objective, satisfied, rho, self.phase))
        if self.stop_at_plan and satisfied is not False:
            self.stop = True


