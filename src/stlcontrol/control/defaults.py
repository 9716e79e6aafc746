"""Controller parameters chosen from the problem, so that a scenario needs no tuning.

:func:`default_config` maps (system, decomposition, x0, dt) to a :class:`ProgramConfig`; any
value the caller passes overrides the rule. The rule (docs/method.md, "Defaults"):

* **Scale.** The potential weight is fixed, ``K_F = 10``; everything else is relative to it.
* **Input cost normalised by the input bounds**: ``Q_i = q_rel K_F / u_max_i^2`` with
  ``q_rel = 1e-3``: using the whole range of input i costs a thousandth of the potential at
  unit robustness error, so the pull wins wherever the task is unmet, whatever the units of
  the inputs (a unicycle's 10 m/s and 5 rad/s get the same relative weight). An unbounded
  input gets ``q_rel K_F``.
* **Target robustness** ``r* = min(1, rho_max / 2)`` with ``rho_max`` the smallest, over the
  Eventually tasks, of the largest robustness the task's conjunction reaches (found by a small
  NLP over the position states): the paper's ``rho(True) = 1`` asks a goal of radius 0.75 for
  a robustness it can never have, which keeps the pull at full strength inside the goal and
  stalls IPOPT at its iteration limit; half the attainable robustness puts the target well
  inside the region.
* **Motion cost** ``K_v``: 0 when the position predicates have relative degree 1 (the input
  sets the velocity: nothing to damp), ``K_F / 4`` at relative degree 2 (the potential is a
  spring; without a damper a double integrator orbits its target; ``K_F / 2`` slowed stlpy's
  DoorPuzzle enough to enter its goal only at 28.5 s of 30).
* **HOCBF gains** at relative degree 2 with acceleration bound ``a``: ``k1 = k2 =
  sqrt(a / d_t)``, ``d_t = 0.05 m``. With ``k1 = k2 = k`` the second-order row can be kept
  while the approach speed is below ``a / (2k) + k d / 2``, a line tangent to the braking
  curve ``sqrt(a d)`` at ``d = a / k^2 = d_t``: near contact the row allows the speed from
  which half the input bound stops the robot, instead of ``d`` m/s with ``k = 1``.
* **Barrier rows** at relative degree 2: one HOCBF row per barrier term (``per_term``); at
  degree 1 the composed row. Per-term rows keep each term's own second-order condition
  (the composed b's second derivative mixes the terms' curvatures through the smooth
  minimum) and solved stlpy's DoorPuzzle with more margin and in less time than the composed
  row with either backend. The rule is the same for both backends: they solve the same
  program.
* **Horizon in seconds from the stopping time at full speed.** At relative degree 2 with
  acceleration bound ``a`` (the smallest finite input bound), the speed reached crossing the
  largest initial distance ``d`` with bang-bang input is ``sqrt(a d)`` and the stopping time
  from it ``t_stop = sqrt(d / a)``; the lookahead is ``clip(t_stop, 1 s, 3 s)``. At relative
  degree 1 a robot stops at once and the lookahead is 1 s. It is cut into 10 steps of a
  multiple of the control period. A ``horizon`` given without ``step_dt`` keeps
  ``step_dt = dt`` (a horizon in steps of the control period, as before the rule).

Everything else keeps the :class:`ProgramConfig` defaults.
"""

from __future__ import annotations

from dataclasses import fields

import numpy as np

from . import geometry
from .config import ProgramConfig
from .degree import relative_degrees
from .terms import build_terms

K_F_DEFAULT = 10.0
Q_REL = 1.0e-3
HORIZON_STEPS = 10
LOOKAHEAD_S = (1.0, 3.0)
#: Distance (m) from a barrier's boundary at which the second-order barrier row's speed bound
#: touches the braking curve (the HOCBF gain rule; the CBF margin's size).
HOCBF_TANGENT_M = 0.05


def _position_index(system) -> list[int]:
    names = tuple(getattr(system, "position_names", ()) or ()) or tuple(system.state_names)
    return [list(system.state_names).index(n) for n in names]


def max_robustness(system, task, x0: np.ndarray, box: float = 100.0) -> float:
    """Largest robustness of ``task``'s conjunction over the position states (others at x0),
    within ``box`` of x0; a smooth lower bound found by IPOPT (inf if unbounded there).

    Raises
    ------
    ControllerError
        IPOPT did not succeed (:func:`~stlcontrol.control.geometry.max_robustness`).
    """
    terms = build_terms((task,), system, "rho_max", eta=10.0)
    # the smooth minimum of the terms (eta 10): a lower bound of the conjunction's robustness
    return geometry.max_robustness(terms, _position_index(system), x0, box, eta=10.0)


def _degree(system, tasks) -> int:
    if not tasks:
        return 1
    deg = relative_degrees(system, build_terms(tuple(tasks), system, "deg"))
    return int(deg.max()) if deg.size else 1


def _hocbf_gains(degree: int, finite: np.ndarray) -> dict:
    """k1 = k2 = sqrt(a / d_t) at relative degree 2 with acceleration bound a (else none)."""
    if degree < 2 or not finite.size:
        return {}
    k = float(np.sqrt(float(finite.min()) / HOCBF_TANGENT_M))
    return {"k1": k, "k2": k}


def default_config(system, decomposition, x0, dt: float, **overrides) -> ProgramConfig:
    """The :class:`ProgramConfig` of the module rule for this problem, then ``overrides``.

    Parameters
    ----------
    system : ControlAffineSystem
    decomposition : Decomposition
        The tasks (their distances, deadlines and reachable robustness set the scales).
    x0 : array_like
        Initial state.
    dt : float
        Control period; the prediction step is a whole multiple of it.
    **overrides
        Any :class:`ProgramConfig` field; a given value is kept as it is.
    """
    known = {f.name for f in fields(ProgramConfig)}
    unknown = set(overrides) - known
    if unknown:
        raise ValueError(f"unknown ProgramConfig fields {sorted(unknown)}; known: {sorted(known)}")
    x0 = np.asarray(x0, float)
    tasks_e = tuple(decomposition.eventually)
    K_F = float(overrides.get("K_F", K_F_DEFAULT))
    u_lo = np.abs(np.broadcast_to(np.asarray(system.u_min, float), (system.m,)))
    u_hi = np.abs(np.broadcast_to(np.asarray(system.u_max, float), (system.m,)))
    u_range = np.maximum(u_lo, u_hi)
    u_range = np.where(np.isfinite(u_range) & (u_range > 0), u_range, 1.0)
    Q = tuple(float(q) for q in Q_REL * K_F / u_range**2)

    degree = _degree(system, tasks_e)
    finite = u_hi[np.isfinite(u_hi) & (u_hi > 0)]
    if tasks_e:
        rho0 = build_terms(tasks_e, system, "rho0").task_robustness(x0)
        dist = float(np.max(np.maximum(0.0, -rho0)))
        rho_max = min(max_robustness(system, t, x0) for t in tasks_e)
    else:
        dist, rho_max = 0.0, float("inf")
    target = float(min(1.0, 0.5 * rho_max)) if rho_max > 0 else 1.0

    if degree >= 2 and finite.size and dist > 0:
        a = float(finite.min())
        lookahead = float(np.clip(np.sqrt(dist / a), *LOOKAHEAD_S))
    else:
        lookahead = LOOKAHEAD_S[0]
    step = round(max(1, int(round(lookahead / HORIZON_STEPS / dt))) * float(dt), 9)
    horizon = max(1, int(round(lookahead / step)))
    rule = {
        "K_F": K_F,
        **_hocbf_gains(degree, finite),
        "Q": Q,
        "K_v": 0.0 if degree < 2 else 0.25 * K_F,
        "cbf_rows": "per_term" if degree >= 2 else "composed",
        "target": target,
        "horizon": horizon,
        "step_dt": step,
    }
    if "horizon" in overrides and "step_dt" not in overrides:
        rule["step_dt"] = float(dt)  # a horizon given in steps counts control periods
    params = {**rule, **overrides}
    if "Q" in overrides and not isinstance(overrides["Q"], list | tuple):
        params["Q"] = (float(overrides["Q"]),)
    return ProgramConfig(**params)
