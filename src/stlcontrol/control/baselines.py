"""The paper's two baselines as controllers of the same interface (same NLP machinery).

* :class:`CBFOnlyController` (Approach 1, Lindemann and Dimarogonas 2019): every task, the
  Eventually ones included, is a time-varying CBF; the objective is input effort only.
* :class:`RobustnessController` (Approach 2, after Haghighi et al. 2019): no CBF; the smooth
  (log-sum-exp) minimum of the robustness of every active conjunct, Always ones included, is
  pulled up by the same potential over the predicted horizon, i.e. the cumulative robustness
  of eq. (13) summed over predicted stages, without decomposing the formula.
"""

from __future__ import annotations

from dataclasses import replace

from .decomposition import StepController
from .gamma import Ramp
from .program import ProgramConfig


class CBFOnlyController(StepController):
    """Approach 1: all tasks as time-varying CBFs, objective ``u'Qu`` only.

    An Eventually task ``F[a,b] psi`` gets its CBF when it becomes active (the same rule as
    the decomposition controller: unsatisfied tasks with the earliest deadline). Its gamma
    ramps from ``h(x) - relax`` at activation to ``margin`` at
    ``t* = max(a + deadline_fraction (b - a), t_activation + min_ramp)`` (capped at b), so the
    CBF forces the region to be reached inside the window; the term leaves once the task is
    satisfied or b passes.
    """

    name = "cbf_only"
    objective_kinds = ()
    cbf_kinds = ("eventually", "always")
    deadline_fraction = 0.5

    def _adjust_config(self, config: ProgramConfig) -> ProgramConfig:
        cfg = replace(config, K_v=0.0)
        return cfg if cfg.cbf != "none" else replace(cfg, cbf="hocbf")

    def _eventually_ramps(self, ramps, x, t, active_ev) -> tuple:
        d = self.cbf_design
        out = list(ramps)
        h = None
        for j, i in enumerate(self.cbf_terms.task_of_term):
            task = self.cbf_tasks[i]
            if task.kind != "eventually" or out[j] is not None or not active_ev[id(task)]:
                continue
            if h is None:
                h = self.cbf_terms.h(x).full().ravel()
            t_star = task.a + self.deadline_fraction * (task.b - task.a)
            t_star = min(max(t_star, t + d.min_ramp), task.b)
            out[j] = Ramp(min(float(h[j]), d.margin) - d.relax, d.margin, t, max(t_star, t))
        return tuple(out)


class RobustnessController(StepController):
    """Approach 2: smooth robustness of the whole formula in the objective, no CBF rows.

    The Always conjuncts enter the potential's smooth minimum while t is in their window, the
    Eventually ones by the same activity rule as the decomposition controller.
    """

    name = "robustness"
    objective_kinds = ("eventually", "always")
    cbf_kinds = ()

    def _adjust_config(self, config: ProgramConfig) -> ProgramConfig:
        return replace(config, cbf="none")
