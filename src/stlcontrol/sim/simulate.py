"""Closed-loop simulation: ``simulate(system, controller, x0, t_final, dt)``."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from ..control.base import StepInfo
from ..stl.rewrite import expand_aliases
from .result import SimulationResult
from .uncertainty import Plant, Uncertainty


def simulate(system, controller, x0, t_final: float, dt: float, *, spec=None,
             until: str | None = None,
             progress: Callable[[int, int], None] | None = None,
             uncertainty: Uncertainty | None = None) -> SimulationResult:
    """Run ``controller`` on ``system`` from ``x0`` for ``t_final`` seconds with period ``dt``.

    The input is held constant over each period (zero-order hold) and the plant is advanced
    with the exact discretisation for linear systems and RK4 otherwise.

    Parameters
    ----------
    system : ControlAffineSystem
    controller : Controller
        Anything with ``init(x0, t0)`` and ``step(state, x, t)``.
    x0 : array_like
        Initial state, length ``system.n``.
    t_final, dt : float
        Horizon and control period in seconds; ``t_final / dt`` must be a whole number.
    spec : Formula, optional
        The specification to score; defaults to ``controller.decomposition.original``.
    until : {"standard", "paper"}, optional
        Until semantics of the scoring; defaults to the controller's decomposition's.
    progress : callable, optional
        Called as ``progress(k, n_steps)`` after each step (for progress bars).
    uncertainty : Uncertainty, optional
        Noise, disturbances and model mismatch of the true plant (see
        :mod:`~stlcontrol.sim.uncertainty`); the controller sees the measured state, the spec
        is scored on the true one. Recorded in the result.

    Returns
    -------
    SimulationResult
    """
    from ..dynamics import discrete_step

    x0 = np.asarray(x0, dtype=float).ravel()
    if not np.all(np.isfinite(x0)):
        raise ValueError(f"x0 must be finite numbers, got {x0.tolist()}")
    if x0.size != system.n:
        raise ValueError(
            f"x0 has {x0.size} entries but system {system.name!r} has {system.n} states"
            f" {list(system.state_names)}"
        )
    if not (dt > 0 and t_final > 0):
        raise ValueError(f"t_final and dt must be positive, got t_final={t_final}, dt={dt}")
    n_steps = int(round(t_final / dt))
    if abs(n_steps * dt - t_final) > 1e-9 * max(1.0, t_final):
        raise ValueError(f"t_final={t_final} is not a whole number of steps of dt={dt}")
    noisy = uncertainty is not None and uncertainty.active
    plant = Plant(system, dt, uncertainty) if noisy else discrete_step(system, dt)
    states = np.empty((n_steps + 1, system.n))
    inputs = np.empty((n_steps, system.m))
    infos: list[StepInfo] = []
    states[0] = x0
    wall0 = time.perf_counter()
    state = controller.init(x0, 0.0)
    for k in range(n_steps):
        t = k * dt
        seen = plant.measure(states[k]) if noisy else states[k]
        out = controller.step(state, seen, t)
        state = out.state
        u = np.asarray(out.u, dtype=float).ravel()
        inputs[k] = u
        infos.append(out.info)
        states[k + 1] = plant.step(states[k], u, t) if noisy else plant.step(states[k], u)
        if progress is not None:
            progress(k + 1, n_steps)
    wall = time.perf_counter() - wall0
    dec = getattr(controller, "decomposition", None)
    if spec is None:
        if dec is None:
            raise ValueError(f"controller {type(controller).__name__} has no decomposition:"
                             " pass spec= to score the run")
        spec = dec.original
    if until is None:
        until = dec.until if dec is not None else "standard"
    # The trace holds one array per state; a spec reading a vector alias (p = [x, y])
    # is scored with the alias written out.
    spec = expand_aliases(spec, getattr(system, "aliases", {}) or {})
    return SimulationResult(
        system=system,
        spec=spec,
        controller_name=getattr(controller, "name", type(controller).__name__),
        dt=float(dt),
        times=np.arange(n_steps + 1) * dt,
        states=states,
        inputs=inputs,
        steps=tuple(infos),
        wall_time_s=wall,
        final_state=state,
        until=until,
        uncertainty=uncertainty.to_dict() if uncertainty is not None else {},
    )
