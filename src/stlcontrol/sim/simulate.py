"""Closed-loop simulation: ``simulate(system, controller, x0, t_final, dt)``."""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable

import numpy as np

from .. import interrupt
from ..control.base import StepInfo
from ..errors import ConfigError, HorizonWarning, check_time_step, whole_steps
from ..stl.ast import check_until
from ..stl.rewrite import expand_aliases
from .result import SimulationResult
from .uncertainty import Plant, Uncertainty


def simulate(system, controller, x0, t_final: float, dt: float, *, spec=None,
             until: str | None = None,
             progress: Callable[[int, int], None] | None = None,
             uncertainty: Uncertainty | None = None,
             stop_when_decided: bool = False) -> SimulationResult:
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
    stop_when_decided : bool
        Stop as soon as the spec is certainly violated on the true trajectory: an online
        :class:`~stlcontrol.monitor.Monitor` (unbounded signals, so "certain" means no
        continuation whatever could satisfy it, e.g. a violated Always) reads each sample,
        and the run ends at the first one whose verdict is ``"violated"``. The result then
        covers ``[0, decided_at]`` and records the verdict in ``early_verdict`` (time and
        the robustness interval then, whose upper end is negative). A spec that is only
        decided as satisfied runs to ``t_final`` (the rest of the run is still measured).

    Returns
    -------
    SimulationResult

    Warns
    -----
    HorizonWarning
        ``t_final`` is shorter than the horizon of the spec: windows past the end of the run
        are empty, so the verdict does not decide the spec (``covers_horizon`` is False).

    Raises
    ------
    ConfigError
        ``dt`` or ``t_final`` is not a real number > 0 (``True``, ``"0.1"`` are refused),
        ``t_final`` is not a whole number of steps, or ``until`` is not a known semantics.
        Also: ``x0`` is not ``system.n`` finite numbers, or no ``spec`` to score.
    """
    from ..dynamics import discrete_step

    if not isinstance(getattr(system, "n", None), int):
        raise ConfigError(f"simulate(): system must be a ControlAffineSystem, got {system!r}")
    dt = check_time_step(dt, "dt", ConfigError, "simulate()")
    t_final = check_time_step(t_final, "t_final", ConfigError, "simulate()")
    n_steps = whole_steps(t_final, dt, lambda: f"simulate(): t_final={t_final:g}", ConfigError)
    if until is not None:
        check_until(until, "simulate(until=...)")
    try:
        x0 = np.asarray(x0, dtype=float).ravel()
    except (TypeError, ValueError):
        raise ConfigError(f"simulate(): x0 must be numbers, got {x0!r}") from None
    if not np.all(np.isfinite(x0)):
        raise ConfigError(f"simulate(): x0 must be finite numbers, got {x0.tolist()}")
    if x0.size != system.n:
        raise ConfigError(
            f"simulate(): x0 has {x0.size} entries but system {system.name!r} has {system.n}"
            f" states {list(system.state_names)}"
        )
    dec = getattr(controller, "decomposition", None)
    if spec is None:
        if dec is None:
            raise ConfigError(f"simulate(): controller {type(controller).__name__} has no"
                              " decomposition: pass spec= to score the run")
        spec = dec.original
    if until is None:
        until = dec.until if dec is not None else "standard"
    # The trace holds one array per state; a spec reading a vector alias (p = [x, y])
    # is scored with the alias written out.
    spec = expand_aliases(spec, getattr(system, "aliases", {}) or {})
    monitor = _EarlyStop(spec, dt, until, system) if stop_when_decided else None
    true_plant = (Plant(system, dt, uncertainty)
                  if uncertainty is not None and uncertainty.active else None)
    model = discrete_step(system, dt)
    states = np.empty((n_steps + 1, system.n))
    inputs = np.empty((n_steps, system.m))
    infos: list[StepInfo] = []
    states[0] = x0
    wall0 = time.perf_counter()
    # Ctrl-C only sets a flag inside the loop (CasADi would turn it into a failed solve);
    # it is raised at the next check, after the step it interrupted, which is not recorded.
    with interrupt.deferred_sigint():
        state = controller.init(x0, 0.0)
        interrupt.check()  # a Ctrl-C during the set-up solve (the MILP plans in init)
        done = n_steps
        if monitor is not None and monitor.read(states[0]):
            done = 0
        for k in range(done):
            t = k * dt
            seen = true_plant.measure(states[k]) if true_plant is not None else states[k]
            out = controller.step(state, seen, t)
            interrupt.check()  # a Ctrl-C during this solve: discard the step, never record it
            state = out.state
            u = np.asarray(out.u, dtype=float).ravel()
            inputs[k] = u
            infos.append(out.info)
            states[k + 1] = (true_plant.step(states[k], u, t) if true_plant is not None
                             else model.step(states[k], u))
            if progress is not None:
                progress(k + 1, n_steps)
            if monitor is not None and monitor.read(states[k + 1]):
                done = k + 1
                break
    wall = time.perf_counter() - wall0
    states, inputs = states[: done + 1], inputs[:done]
    if monitor is None and spec.horizon > n_steps * dt + 1e-9:  # Metrics.covers_horizon
        warnings.warn(HorizonWarning(
            f"the run lasts t_final={t_final:g} s but the specification's horizon is"
            f" {spec.horizon:g} s: its verdict (satisfied, robustness) does not decide the"
            " specification"), stacklevel=2)
    return SimulationResult(
        system=system,
        spec=spec,
        controller_name=getattr(controller, "name", type(controller).__name__),
        dt=float(dt),
        times=np.arange(done + 1) * dt,
        states=states,
        inputs=inputs,
        steps=tuple(infos),
        wall_time_s=wall,
        final_state=state,
        until=until,
        uncertainty=uncertainty.to_dict() if uncertainty is not None else {},
        early_verdict=monitor.decided if monitor is not None else None,
    )


class _EarlyStop:
    """The online monitor of ``simulate(stop_when_decided=True)``: ``read(x)`` takes the next
    true state and returns True once the spec is certainly violated."""

    def __init__(self, spec, dt: float, until: str, system):
        from ..monitor import Monitor

        self.monitor = Monitor(spec, dt, until=until)
        names = list(system.state_names)
        self.index = {s: names.index(s) for s in self.monitor.signals if s in names}
        self.decided: dict | None = None

    def read(self, x: np.ndarray) -> bool:
        v = self.monitor.update({s: float(x[i]) for s, i in self.index.items()})
        if v.verdict == "violated":
            self.decided = {"time": float(v.time), "lower": float(v.lower),
                            "upper": float(v.upper)}
            return True
        return False
