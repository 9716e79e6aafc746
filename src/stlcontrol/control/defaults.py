"""Controller parameters chosen from the problem, so that a scenario needs no tuning.

:func:`default_config` maps (system, decomposition, x0, dt) to a :class:`ProgramConfig`; any
value the caller passes overrides the rule. Every number of the rule is relative to the
problem's scales (:mod:`~.scales`: length ``l``, time ``tau``, input scales), which the
config carries, so the rule gives the same program in any units (docs/method.md,
"Defaults"):

* **Scales** from :func:`~.scales.problem_scales`; ``length_scale`` and ``time_scale``
  overrides replace the derived ``l`` and ``tau``.
* **Scale of the objective.** The potential weight is fixed, ``K_F = 10``; everything else is
  relative to it.
* **Input cost** ``Q_i = q_rel K_F`` on the inputs over their scales, ``q_rel = 1e-3``: using
  the whole range of an input costs a thousandth of the potential at a robustness error of
  ``l``, so the pull wins wherever the task is unmet, whatever the units of the inputs.
* **Target robustness** ``r* = l / 2``: when ``l`` is the smallest target's size (its
  largest robustness, the rule of :mod:`~.scales`), half the robustness that target can
  reach. The paper's ``rho(True) = 1`` asks a goal of radius 0.75 for a robustness it can
  never have, which keeps the pull at full strength inside the goal and stalls IPOPT at its
  iteration limit; half the attainable robustness puts the target well inside the region.
* **Motion cost** ``K_v``: 0 when the position predicates have relative degree 1 (the input
  sets the velocity: nothing to damp), ``K_F / 2`` on speeds in units of ``l / tau`` at
  relative degree 2 (the potential is a spring; without a damper a double integrator orbits
  its target).
* **HOCBF gains** at relative degree 2: ``k1 = k2 = 3 / tau`` (1 / tau at degree 1), at
  most ``0.5 / dt``: a row held over a control period dt keeps ``b(t + dt) >= (1 - k dt)
  b(t)``, which overshoots the boundary once ``k dt > 1`` (``SAMPLED_GAIN``). The first
  class-K function of a second-order row is braking-aware (``ProgramConfig.brake``,
  :meth:`~.problem.StepProblem._alpha1`): slope k1 at the boundary, the braking curve
  ``sqrt(2 a_bar d)`` of 0.8 of the input's capacity far from it, so every speed the row
  allows towards a boundary can be stopped before it.
* **Barrier rows** at relative degree 2: one HOCBF row per barrier term (``per_term``); at
  degree 1 the composed row. Per-term rows keep each term's own second-order condition
  (the composed b's second derivative mixes the terms' curvatures through the smooth
  minimum). The rule is the same for both backends: they solve the same program.
* **Horizon in seconds from the stopping time at full speed.** At relative degree 2 with
  acceleration bound ``a`` (the smallest finite input bound), the speed reached crossing the
  largest initial distance ``d`` with bang-bang input is ``sqrt(a d)`` and the stopping time
  from it ``t_stop = sqrt(d / a)``; the lookahead is ``clip(t_stop, 1.3 tau, 4 tau)``. At
  relative degree 1 a robot stops at once and the lookahead is ``1.3 tau``. It is cut into
  10 steps of a multiple of the control period. A ``horizon`` given without ``step_dt`` keeps
  ``step_dt = dt`` (a horizon in steps of the control period).

Everything else keeps the :class:`ProgramConfig` defaults (read in the same scales).
"""

from __future__ import annotations

from dataclasses import fields

import numpy as np

from .config import ProgramConfig
from .degree import relative_degrees
from .scales import ProblemScales, problem_scales, travel_scales
from .terms import build_terms

K_F_DEFAULT = 10.0
Q_REL = 1.0e-3
K_V_REL = 0.5
#: Target robustness of the pull, in units of the length scale l.
TARGET_REL = 0.5
HORIZON_STEPS = 10
#: The lookahead's range, in units of the time scale tau.
LOOKAHEAD_TAU = (1.3, 4.0)
#: HOCBF gains k1 = k2 at relative degree 2, in units of 1 / tau: the row's speed bound
#: touches the braking curve at a distance l / 9 from the boundary.
HOCBF_GAIN = 3.0
#: Largest ``k dt`` of a CBF gain k at control period dt: a row ``db/dt >= -k b`` held
#: over one period gives ``b(t + dt) >= (1 - k dt) b(t)``, which changes sign (the sampled
#: loop overshoots the boundary and oscillates) once ``k dt > 1``; half of that keeps a margin.
SAMPLED_GAIN = 0.5


def _degree(system, tasks) -> int:
    if not tasks:
        return 1
    deg = relative_degrees(system, build_terms(tuple(tasks), system, "deg"))
    return int(deg.max()) if deg.size else 1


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
    known = {f.name for f in fields(ProgramConfig)} | {"length_scale", "time_scale"}
    unknown = set(overrides) - known
    if unknown:
        raise ValueError(f"unknown ProgramConfig fields {sorted(unknown)}; known: {sorted(known)}")
    overrides = dict(overrides)
    x0 = np.asarray(x0, float)
    tasks_e = tuple(decomposition.eventually)
    K_F = float(overrides.get("K_F", K_F_DEFAULT))
    scales = overrides.pop("scales", None) or problem_scales(system, decomposition, x0)
    length = overrides.pop("length_scale", None)
    time = overrides.pop("time_scale", None)
    if length is not None or time is not None:
        scales = ProblemScales(float(length) if length is not None else scales.length,
                               float(time) if time is not None else scales.time,
                               scales.inputs, scales.rule + "; overridden")
    Q = tuple(Q_REL * K_F for _ in range(system.m))

    degree = _degree(system, tasks_e)
    u_hi = np.abs(np.broadcast_to(np.asarray(system.u_max, float), (system.m,)))
    finite = u_hi[np.isfinite(u_hi) & (u_hi > 0)]
    if tasks_e:
        rho0 = build_terms(tasks_e, system, "rho0").task_robustness(x0)
        dist = float(np.max(np.maximum(0.0, -rho0)))
    else:
        dist = 0.0
    # half the smallest target's size when the rule chose it as l, else half of l
    target = TARGET_REL

    tau = scales.time
    if degree >= 2 and finite.size and dist > 0:
        a = float(finite.min())
        lookahead = float(np.clip(np.sqrt(dist / a), LOOKAHEAD_TAU[0] * tau,
                                  LOOKAHEAD_TAU[1] * tau))
    elif dist > 0 and finite.size:
        # the input sets the velocity: the time to cross the largest distance at full speed
        speed = travel_scales(system, x0)[0]
        lookahead = float(np.clip(dist / speed if np.isfinite(speed) and speed > 0 else 0.0,
                                  LOOKAHEAD_TAU[0] * tau, LOOKAHEAD_TAU[1] * tau))
    else:
        lookahead = LOOKAHEAD_TAU[0] * tau
    step = round(max(1, int(round(lookahead / HORIZON_STEPS / dt))) * float(dt), 9)
    horizon = max(1, int(round(lookahead / step)))
    # the gains in units of 1 / tau, capped by the control period (SAMPLED_GAIN)
    gain = min(HOCBF_GAIN, SAMPLED_GAIN * tau / float(dt))
    rule = {
        "K_F": K_F,
        **({"k1": gain, "k2": gain} if degree >= 2 else
           {"k1": min(1.0, SAMPLED_GAIN * tau / float(dt))}),
        "Q": Q,
        "K_v": 0.0 if degree < 2 else K_V_REL * K_F,
        "cbf_rows": "per_term" if degree >= 2 else "composed",
        "target": target,
        "horizon": horizon,
        "step_dt": step,
        "scales": scales,
    }
    if "horizon" in overrides and "step_dt" not in overrides:
        rule["step_dt"] = float(dt)  # a horizon given in steps counts control periods
    params = {**rule, **overrides}
    if "Q" in overrides and not isinstance(overrides["Q"], list | tuple):
        params["Q"] = (float(overrides["Q"]),)
    return ProgramConfig(**params)
