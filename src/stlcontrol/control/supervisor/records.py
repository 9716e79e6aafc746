"""The supervisor's data types: its input (:class:`TaskValues`), its explicit state
(:class:`SupervisorState`), its output (:class:`Decision`, :class:`DecisionRecord`,
:class:`Event`) and the barrier ramp design (:class:`CBFDesign`)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ...errors import ControllerError
from ..gamma import Ramp
from .choices import ChoiceState
from .dwell import DwellCommitment
from .stall import StallState


@dataclass(frozen=True)
class CBFDesign:
    """How gamma(t) is chosen for each Always predicate (see :func:`design_ramp`).

    Lengths are in units of the problem's length scale ``l`` and times in units of its time
    scale ``tau`` (:mod:`stlcontrol.control.scales`); :meth:`in_seconds` gives the copy the
    supervisor reads. With unit scales they are in the spec's own units and seconds.

    Attributes
    ----------
    margin : float
        Required margin r: the CBF keeps h >= r on the task's interval.
    relax : float
        How far below min(h, r) gamma starts when a term is switched on.
    min_ramp : float
        Ramp length when the predicate does not hold (or lacks the margin) at switch-on and
        the interval has already started.
    lead : float
        A task G[a, b] with a later than ``t0 + lead`` is switched on at ``a - lead``, with
        its ramp designed from the state then; before that it constrains nothing (the
        predicate need not hold before a).
    """

    margin: float = 0.15
    relax: float = 1.5
    min_ramp: float = 6.0
    lead: float = 12.0

    def __post_init__(self):
        checks = (("margin", self.margin >= 0, "a number >= 0"),
                  ("relax", self.relax > 0, "a positive number"),
                  ("min_ramp", self.min_ramp > 0, "a positive number"),
                  ("lead", self.lead > 0, "a positive number"))
        for name, ok, what in checks:
            if not (ok and np.isfinite(getattr(self, name))):
                raise ControllerError(f"{name} must be {what}, got {getattr(self, name)!r}")

    def in_seconds(self, tau: float) -> CBFDesign:
        """The copy with ``min_ramp`` and ``lead`` in seconds for a time scale ``tau``."""
        if tau == 1.0:
            return self
        return replace(self, min_ramp=self.min_ramp * tau, lead=self.lead * tau)


@dataclass(frozen=True)
class TaskValues:
    """What the supervisor measures at one state.

    Attributes
    ----------
    eventually : array
        Robustness of each Eventually task's conjunction (order of ``decomposition.eventually``).
    barrier : array
        Value h_j(x) of each barrier term (order of the barrier TermSet).
    state : array or None
        The state itself (for the geometry: best points, the tangential term); None turns
        those rules off for this step.
    choice : array or None
        Robustness of each task of a choice's branches (order of the supervisor's
        ``choice_terms.tasks``); None: taken from ``eventually`` / ``barrier``.
    """

    eventually: np.ndarray
    barrier: np.ndarray
    state: np.ndarray | None = None
    choice: np.ndarray | None = None


@dataclass(frozen=True)
class SupervisorState:
    """Explicit supervisor state; each field belongs to one rule (docs/supervisor.md).

    Attributes
    ----------
    satisfied_at : tuple of (float or None)
        Per Eventually task: the time it was met (a dwell committed, a chain complete), or
        None (progress rule).
    ramps : tuple of (Ramp or None)
        Per barrier term: its gamma ramp, None until the term is switched on (ramp rule).
    pursued : int or None
        The Eventually task pursued (pursuit rule).
    windows : tuple of (float, float)
        Per Eventually task: its current window (a recurrence chain moves it).
    commitments : tuple of (DwellCommitment or None)
        Per Eventually task: its committed dwell (dwell rule).
    visits : tuple of tuple of float
        Per Eventually task: its recurrence visits (recurrence rule).
    tangent_side : float or None
        Side of the tangential term (+1, -1), None while it is off (deadlock rule).
    branch : tuple of (int or None)
        Per Eventually task: the branch of a choice it is pulled towards (disjunct rule).
    stall : StallState
        Progress history of the pursued task (stall rule).
    choices : tuple of ChoiceState
        One per choice between tasks (decomposition order) (choice rule).
    best_points : tuple of (int, tuple of float)
        Best points already solved for: (objective task, position), sorted by task. They
        depend on the starting guess (the state at the first step that needed them), so
        they are state of the run, not of the controller.
    tangent_routed : bool
        Whether ``tangent_side`` was read from the route (deadlock rule with guidance).
    abandoned : tuple of frozenset of int
        Per Eventually task: the branches it stalled on and left (disjunct rule).
    reported : tuple of bool
        Per Eventually task: reported out of reach (reach rule).
    following : bool
        The pursued task's detour route is followed in place of its potential (deadlock
        rule with guidance).
    deepening : int or None
        The met Eventually task pulled on towards ``margin_goal`` (deepen rule).
    """

    satisfied_at: tuple[float | None, ...]
    ramps: tuple[Ramp | None, ...]
    pursued: int | None = None
    windows: tuple[tuple[float, float], ...] | None = None
    commitments: tuple[DwellCommitment | None, ...] = ()
    visits: tuple[tuple[float, ...], ...] = ()
    tangent_side: float | None = None
    branch: tuple[int | None, ...] = ()
    stall: StallState = StallState()
    choices: tuple[ChoiceState, ...] = ()
    best_points: tuple[tuple[int, tuple[float, ...]], ...] = ()
    tangent_routed: bool = False
    abandoned: tuple[frozenset[int], ...] = ()
    reported: tuple[bool, ...] = ()
    following: bool = False
    deepening: int | None = None


@dataclass(frozen=True)
class DecisionRecord:
    """What was decided at one step (names of tasks), for reports and figures.

    Attributes
    ----------
    active : tuple of str
        Eventually tasks pursued at this step (in the objective, or with live barrier rows).
    met : tuple of str
        Eventually tasks first met at this step.
    switched_on : tuple of str
        Barrier tasks whose gamma ramps were designed at this step.
    barrier_on : tuple of str
        Barrier tasks with at least one row switched on at this step (stage 0).
    events : tuple of Event
        The step's decisions, in the order the rules ran.
    """

    active: tuple[str, ...] = ()
    met: tuple[str, ...] = ()
    switched_on: tuple[str, ...] = ()
    barrier_on: tuple[str, ...] = ()
    events: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False)
class Decision:
    """The data the program needs at one step, and the record of how it was decided.

    Attributes
    ----------
    objective_mask : (n_objective_terms,) array of 0/1
    gamma : (3, n_barrier_terms, N + 1) array
        gamma, gamma' and gamma'' of every barrier term at every stage time.
    barrier_mask : (n_barrier_terms, N + 1) array of 0/1
    record : DecisionRecord
    tangent : (direction, weight) or None
        The tangential term (deadlock rule).
    restart : bool
        The pursued task has made no progress for a while: solve this step from more
        starting guesses than the warm start (the controller's multi-start).
    pull : float
        Multiplier w of the potential (:func:`~.pull.pull_weight`).
    """

    objective_mask: np.ndarray
    gamma: np.ndarray
    barrier_mask: np.ndarray
    record: DecisionRecord
    tangent: tuple | None = None
    restart: bool = False
    pull: float = 1.0
