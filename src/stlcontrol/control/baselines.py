"""The paper's two baselines, as method values of the same step controller.

* Approach 1, CBF-only (Lindemann and Dimarogonas 2019): :data:`~stlcontrol.control.methods.
  CBF_ONLY`. Every task, the Eventually ones included, is a time-varying CBF; the objective
  has no potential (u'Qu and the shared motion cost).
* Approach 2, robustness objective (after Haghighi et al. 2019): :data:`~stlcontrol.control.
  methods.ROBUSTNESS`. No CBF rows; the smooth (log-sum-exp) minimum of the robustness of
  every active conjunct, Always ones included, is pulled up by the same potential over the
  predicted horizon (the cumulative robustness of eq. 13 summed over predicted stages).

Both run with the same program settings as the decomposition controller unless a setting is
overridden explicitly. The factories below keep the historical class names importable.
"""

from __future__ import annotations

from ..stl.ast import Formula
from ..stl.decompose import Decomposition
from .controller import StepController
from .methods import CBF_ONLY, ROBUSTNESS
from .program import ProgramConfig
from .supervisor import CBFDesign

__all__ = ["CBFOnlyController", "RobustnessController"]


def CBFOnlyController(system, spec: Formula | str | Decomposition, dt: float,
                      config: ProgramConfig | None = None, cbf_design: CBFDesign | None = None,
                      until: str = "standard") -> StepController:
    """Approach 1: ``StepController(..., method=CBF_ONLY)`` (parameters as there)."""
    return StepController(system, spec, dt, method=CBF_ONLY, config=config,
                          cbf_design=cbf_design, until=until)


def RobustnessController(system, spec: Formula | str | Decomposition,
                         dt: float, config: ProgramConfig | None = None,
                         cbf_design: CBFDesign | None = None,
                         until: str = "standard") -> StepController:
    """Approach 2: ``StepController(..., method=ROBUSTNESS)`` (parameters as there)."""
    return StepController(system, spec, dt, method=ROBUSTNESS, config=config,
                          cbf_design=cbf_design, until=until)
