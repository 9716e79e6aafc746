"""What every rule may read of its supervisor: the tasks, their terms and relations, and the
settings, fixed at construction (the rules' changing data is in the state)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..terms import TermSet
from .config import SupervisorConfig
from .graph import TaskGraph
from .records import CBFDesign


@dataclass(frozen=True)
class Context:
    """The fixed inputs of the rules (see :class:`~.core.Supervisor` for each)."""

    method: Any
    decomposition: Any
    graph: TaskGraph
    ev_terms: TermSet
    obj_terms: TermSet
    cbf_terms: TermSet
    choice_tasks: tuple
    design: CBFDesign
    config: SupervisorConfig
    horizon: int
    step_dt: float
    dt: float
    eta: float
    exact_until: bool
