"""Run a scenario with one method: build the controller, simulate, keep the set-up time."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from .scenario import Scenario
from .sim.simulate import simulate

#: Every method, in the order of the comparison table's columns.
METHODS = ("decomposition", "cbf_only", "robustness", "milp")


def build_controller(scenario: Scenario, method: str = "decomposition", **overrides):
    """The controller of ``method`` for ``scenario`` (its [controller] table, then overrides).

    The NLP methods share the scenario's [controller] and [cbf_design] tables, so they are
    compared with the same horizon, weights and CBF gains; ``milp`` reads [milp].
    """
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; known methods: {', '.join(METHODS)}")
    if method == "milp":
        from .control.milp import MILPController

        # Predicates are imposed between grid points at the simulation step by default.
        params = {"sample_dt": scenario.dt, **scenario.milp, **overrides}
        return MILPController(scenario.system(), scenario.formula(), scenario.t_final,
                              **params)
    from .control.baselines import CBFOnlyController, RobustnessController
    from .control.decomposition import DecompositionController

    cls = {"decomposition": DecompositionController, "cbf_only": CBFOnlyController,
           "robustness": RobustnessController}[method]
    return cls(scenario.system(), scenario.formula(), scenario.dt,
               scenario.program_config(**overrides), scenario.cbf(), until=scenario.until)


def run_scenario(scenario: Scenario, method: str = "decomposition", progress=None,
                 **overrides):
    """Simulate ``scenario`` closed loop; the result's ``setup_time_s`` is the build time."""
    t0 = time.perf_counter()
    controller = build_controller(scenario, method, **overrides)
    setup = time.perf_counter() - t0
    result = simulate(controller.system, controller, np.asarray(scenario.x0),
                      scenario.t_final, scenario.dt, spec=scenario.formula(),
                      until=scenario.until, progress=progress)
    info = {}
    milp = getattr(result.final_state, "result", None)
    if milp is not None and hasattr(milp, "solver_info"):
        info = milp.solver_info()
    return replace(result, setup_time_s=setup, solver_info=info)
