"""The dynamics layer: control-affine systems ``xdot = f(x) + g(x) u`` and their sampling.

- :class:`ControlAffineSystem` holds the model (names, bounds, ``f``/``g`` callables written
  with CasADi-compatible operations, aliases such as ``p -> (x, y)``, optional LTI matrices).
- :mod:`.models` provides the single and double integrators, the unicycle, ``custom_system``
  and the ``SYSTEMS`` registry behind :func:`make_system`.
- :mod:`.discretize` samples a system under a zero-order hold: exact for linear systems,
  Runge-Kutta 4 otherwise.
"""

from .base import ControlAffineSystem
from .discretize import DiscreteStep, discrete_step, exact_zoh, rk4_casadi, rk4_step
from .models import (
    SYSTEMS,
    custom_system,
    double_integrator,
    make_system,
    single_integrator,
    unicycle,
)

__all__ = [
    "SYSTEMS",
    "ControlAffineSystem",
    "DiscreteStep",
    "custom_system",
    "discrete_step",
    "double_integrator",
    "exact_zoh",
    "make_system",
    "rk4_casadi",
    "rk4_step",
    "single_integrator",
    "unicycle",
]
