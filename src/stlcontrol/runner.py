"""Run a scenario with one method: build the controller, simulate, keep the set-up time."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from .control.methods import NLP_METHODS, PRESETS, method_value
from .errors import ScenarioError
from .scenario import Scenario
from .sim.simulate import simulate

#: Every method, in the order of the comparison table's columns.
METHODS = ("decomposition", "cbf_only", "robustness", "milp")

#: The comparison presets (``shared``: every NLP method with the scenario's shared settings;
#: ``paper-pure``: the paper's forms without the motion cost, K_v = 0).
PRESET_NAMES = tuple(PRESETS)


def method_label(method: str, preset: str = "shared") -> str:
    """The name a method's results carry under ``preset`` (``cbf_only_pure`` ...)."""
    return "milp" if method == "milp" else method_value(method, preset).name


def build_controller(scenario: Scenario, method: str = "decomposition",
                     preset: str = "shared", **overrides):
    """The controller of ``method`` for ``scenario``.

    ``method`` is a column of the comparison (:data:`METHODS`, turned into its form under
    ``preset``) or any named NLP method value (``cbf_only_pure``, ...).

    The NLP methods' program settings are, in order: the scenario's shared [controller]
    table, the scenario's ``[methods.<family>]`` table (``cbf_only`` for
    ``cbf_only_pure``) and ``[methods.<name>]`` table (if any), then ``overrides``, then the
    method's own definition (the ``paper-pure`` forms set K_v = 0, whatever the tables
    say). The same tables' ``deadline_fraction`` sets the method's Eventually ramp. All of
    them read [cbf_design]. ``milp`` reads [milp] (then
    ``overrides``).
    """
    return build_from_recipe(scenario, controller_recipe(scenario, method, preset, **overrides))


def controller_recipe(scenario: Scenario, method: str = "decomposition",
                      preset: str = "shared", **overrides) -> dict:
    """Everything :func:`build_controller` builds the controller from, resolved: two
    scenarios whose recipes print the same get the same controller (a sweep's cache key).

    The program settings depend on the start (``default_config`` picks the horizon, the
    step and the target from x0) and on the ``[methods.*]`` tables, so they are resolved
    here rather than keyed by the raw tables.
    """
    if method not in METHODS and method not in NLP_METHODS:
        known = dict.fromkeys([*METHODS, *NLP_METHODS])
        raise ScenarioError(f"unknown method {method!r}; known methods: {', '.join(known)}")
    if preset not in PRESETS:
        raise ScenarioError(f"unknown preset {preset!r}; known presets:"
                            f" {', '.join(PRESETS)}")
    common = {"system": scenario.system_spec, "spec": scenario.spec_text,
              "until": scenario.until, "dt": scenario.dt}
    if method == "milp":
        # Predicates are imposed between grid points at the simulation step by default.
        params = {"sample_dt": scenario.dt, **scenario.milp, **overrides}
        return {**common, "method": "milp", "t_final": scenario.t_final, "milp": params}
    value = method_value(method, preset)
    # A pure form reads its family's table too ([methods.cbf_only] for cbf_only_pure), so a
    # preset never drops a scenario's per-method setting; StepController then applies the
    # method's own overrides (its definition: K_v = 0 for a pure form) over this.
    rules = scenario.method_rules(value.name, value.family)
    if rules:
        value = value.with_rules(**rules)
    config = scenario.program_config(method=value.name, family=value.family, **overrides)
    return {**common, "method": value, "config": config, "cbf_design": scenario.cbf(),
            "supervisor": scenario.supervisor_config()}


def build_from_recipe(scenario: Scenario, recipe: dict):
    """The controller of a recipe made by :func:`controller_recipe` for ``scenario``."""
    if recipe["method"] == "milp":
        from .control.milp import MILPController

        return MILPController(scenario.system(), scenario.formula(), scenario.t_final,
                              **recipe["milp"])
    from .control.controller import StepController

    return StepController(scenario.system(), scenario.formula(), scenario.dt,
                          method=recipe["method"], config=recipe["config"],
                          cbf_design=recipe["cbf_design"], until=scenario.until,
                          supervisor=recipe["supervisor"])


def run_scenario(scenario: Scenario, method: str = "decomposition", progress=None,
                 preset: str = "shared", strict: bool = False, **overrides):
    """Simulate ``scenario`` closed loop; the result's ``setup_time_s`` is the build time and
    its ``settings`` the settings the controller ran with (scenario key names).

    Before the run, the up-front checks of :mod:`~stlcontrol.control.precheck` (a start in
    violation of an Always task, a deadline out of reach at the bounds) warn with a
    :class:`~stlcontrol.errors.FeasibilityWarning` each, or with ``strict`` raise a
    :class:`~stlcontrol.errors.PrecheckError` before anything is solved."""
    t0 = time.perf_counter()
    controller = build_controller(scenario, method, preset, **overrides)
    decomposition = getattr(controller, "decomposition", None)
    if decomposition is not None:
        from .control.precheck import precheck, warn_findings

        warn_findings(precheck(controller.system, decomposition, np.asarray(scenario.x0)),
                      strict=strict, stacklevel=3)
    setup = time.perf_counter() - t0
    result = simulate(controller.system, controller, np.asarray(scenario.x0),
                      scenario.t_final, scenario.dt, spec=scenario.formula(),
                      until=scenario.until, progress=progress)
    info = {}
    milp = getattr(result.final_state, "result", None)
    if milp is not None and hasattr(milp, "solver_info"):
        info = milp.solver_info()
    note = getattr(getattr(getattr(controller, "program", None), "backend", None),
                   "codegen_note", None)
    if note is not None:  # how the SQP backend evaluated its QP data (at the end of the run)
        info = {**info, "codegen": note}
    settings = getattr(controller, "settings", None)
    if settings is None:  # the MILP: its [milp] parameters, as build_controller passes them
        settings = {"sample_dt": scenario.dt, **scenario.milp, **overrides}
    return replace(result, setup_time_s=setup, solver_info=info, settings=dict(settings))
