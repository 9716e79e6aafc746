"""The paper's method (Section III): Eventually tasks in a potential field, Always tasks as
time-varying CBFs, one NLP per step.

It is the method value :data:`~stlcontrol.control.methods.DECOMPOSITION` run by the one
:class:`~stlcontrol.control.controller.StepController`; the task rules (which Eventually task
is pursued, when a task is met, when a CBF term is switched on and its gamma ramp) live in
:mod:`~stlcontrol.control.supervisor`. This module keeps the historical entry point::

    controller = DecompositionController(system, phi, dt=0.1)
"""

from __future__ import annotations

from ..stl.ast import Formula
from ..stl.decompose import Decomposition
from .controller import ControllerState, StepController
from .methods import DECOMPOSITION
from .program import ProgramConfig
from .supervisor import CBFDesign

__all__ = ["CBFDesign", "ControllerState", "DecompositionController", "StepController"]


def DecompositionController(system, spec: Formula | str | Decomposition, dt: float,
                            config: ProgramConfig | None = None,
                            cbf_design: CBFDesign | None = None,
                            until: str = "standard", **options) -> StepController:
    """The paper's method: ``StepController(..., method=DECOMPOSITION)``.

    Parameters as :class:`~stlcontrol.control.controller.StepController` (``options``:
    ``exact_until``, ``tangent_weight``, ``multi_start``).
    """
    return StepController(system, spec, dt, method=DECOMPOSITION, config=config,
                          cbf_design=cbf_design, until=until, **options)
