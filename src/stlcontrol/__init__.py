"""stlcontrol: Signal Temporal Logic specifications to controllers.

The public API::

    phi = stlcontrol.parse("F[40, 60] (norm([x, y] - [10, 5]) <= 1.5)")
    rho = stlcontrol.robustness(phi, trace, dt=0.1)      # signal, one value per sample
    ok = stlcontrol.satisfied(phi, trace, dt=0.1)
    m = stlcontrol.Monitor(phi, dt=0.1)                  # online: m.update({"x": 1.0, ...})
    dec = stlcontrol.decompose(phi)                      # .eventually, .always
    result = stlcontrol.simulate(system, controller, x0, t_final, dt)
    table = stlcontrol.sweep("paper", samples=200, workers=2)   # Monte Carlo, on Dask
"""

from .errors import (
    ConfigError,
    ControllerError,
    DynamicsError,
    ExprError,
    FormulaError,
    FragmentError,
    MonitorError,
    ParseError,
    ScenarioError,
    SolverError,
    STLError,
    STLTypeError,
    TraceError,
    TruthValueError,
    UnknownSignalError,
)
from .monitor import Monitor, Verdict, Verdicts
from .stl.ast import (
    Always,
    And,
    Eventually,
    Formula,
    Implies,
    Not,
    Or,
    Predicate,
    TrueF,
    Until,
)
from .stl.decompose import Decomposition, Task, decompose
from .stl.expr import norm, signal, signals
from .stl.parser import parse
from .stl.predicates import inside_ball, inside_box, linear, outside_ball
from .stl.semantics import (
    observable_robustness,
    robustness,
    satisfaction,
    satisfied,
    smooth_max,
    smooth_min,
)

__version__ = "0.1.0"


def simulate(system, controller, x0, t_final, dt, **kwargs):
    """Closed-loop simulation; see :func:`stlcontrol.sim.simulate.simulate`."""
    from .sim.simulate import simulate as _simulate

    return _simulate(system, controller, x0, t_final, dt, **kwargs)


def sweep(scenario, **kwargs):
    """Monte Carlo study / parameter sweep of a scenario's ``[sweep]`` table; returns a pandas
    DataFrame with one row per run. See :func:`stlcontrol.sweeps.api.sweep`."""
    from .sweeps.api import sweep as _sweep

    return _sweep(scenario, **kwargs)


__all__ = [
    "ConfigError", "ExprError", "FormulaError", "STLTypeError", "TruthValueError",
    "Always", "And", "ControllerError", "Decomposition", "DynamicsError", "Eventually", "Formula",
    "FragmentError", "Implies", "Monitor", "MonitorError", "Not", "Or", "ParseError",
    "Predicate", "STLError",
    "ScenarioError", "SolverError", "Task", "TraceError", "TrueF", "UnknownSignalError",
    "Until", "Verdict", "Verdicts", "decompose", "inside_ball", "inside_box", "linear", "norm",
    "observable_robustness", "outside_ball", "parse", "robustness", "satisfaction",
    "satisfied", "signal", "signals", "simulate", "smooth_max", "smooth_min", "sweep",
]
