"""Every run-time decision about tasks, as a pipeline of small rules on explicit state.

The per-step program (:class:`~stlcontrol.control.program.StepProgram`) knows nothing of the
formula: it takes an objective mask and CBF stage data. The supervisor turns the task list of
a decomposition and a :class:`~stlcontrol.control.methods.Method` into that data, step by
step::

    sup = Supervisor(method, decomposition, ev_terms, obj_terms, cbf_terms, horizon, step_dt,
                     cbf_design, config=SupervisorConfig())
    state = sup.init(sup.measure(x0), t0)
    decision, state = sup.step(state, sup.measure(x), t)
    program.solve(x, decision.objective_mask, *decision.gamma, decision.barrier_mask, warm)

:meth:`Supervisor.step` runs the rules in the order of :data:`~.core.RULES`, each a module of
this package with its own part of :class:`SupervisorState` and its own fields of
:class:`SupervisorConfig`:

=============  ====================================================================
``choice``     :mod:`.choices`, :mod:`.choice_rule`: one branch per choice between tasks
``progress``   :mod:`.progress` (:mod:`.dwell`, :mod:`.recurrence`): met, committed, visited
``reach``      :mod:`.reach`: a task that can no longer be met in time, reported
``deepen``     :mod:`.deepen`: a met task pulled on towards ``margin_goal`` while time allows
``pursuit``    :mod:`.pursuit`: earliest deadline, one task among ties, the shortest tour
``disjunct``   :mod:`.disjunct`: the branch a pursued choice-task is pulled towards
``stall``      :mod:`.stall`: no progress, more starting guesses
``ramps``      :mod:`.stage`: barrier rows switched on, their gamma ramps
``objective``  :mod:`.stage`: the objective mask
``stage``      :mod:`.stage` (:mod:`.until`): the barrier rows at every stage
``until``      :mod:`.until`: an exact Until's left half released
``tangent``    :mod:`.tangent`: the deadlock term along a barrier
``pull``       :mod:`.pull`: the growing weight of the potential
=============  ====================================================================

The relations between tasks (which Eventually task a row belongs to, its branch, its stay
and Until relations) are built once in a :class:`~.graph.TaskGraph`; the geometry (best
points, gradients) is :mod:`stlcontrol.control.geometry`. docs/supervisor.md is the
reference; docs/method.md gives the reasons.
"""

from .choices import ChoiceState, TaskStatus, decide
from .config import TIME_TOL, SupervisorConfig
from .core import RULES, Supervisor
from .dwell import COMMIT_MARGIN, STAY_MARGIN, DwellCommitment, commit_dwell
from .events import Event
from .graph import EvId, TaskGraph, branch_tasks, stay_tasks
from .pull import PULL_SLACK, pull_weight
from .pursuit import best_tour, pick_tied
from .records import CBFDesign, Decision, DecisionRecord, SupervisorState, TaskValues
from .recurrence import next_recurrence_window
from .stall import StallState, update_stall

__all__ = [
    "COMMIT_MARGIN", "PULL_SLACK", "RULES", "STAY_MARGIN", "TIME_TOL", "CBFDesign",
    "ChoiceState", "Decision", "DecisionRecord", "DwellCommitment", "EvId", "Event",
    "StallState", "Supervisor", "SupervisorConfig", "SupervisorState", "TaskGraph",
    "TaskStatus", "TaskValues", "best_tour", "branch_tasks", "commit_dwell", "decide",
    "next_recurrence_window", "pick_tied", "pull_weight", "stay_tasks", "update_stall",
]
