"""Teams of robots (issue 18): several agents, each a system with a start, their tasks and
a decentralised controller (docs/teams.md).

- :mod:`.model`: :class:`Agent`, :class:`Team`, layout rules; errors are :class:`TeamError`.
- :mod:`.spec`: task templates (``each``, ``pairs``, ``some``) and qualified signals.
- :mod:`.scenario`: team scenario files (:func:`load_team_scenario`).
- :mod:`.tasks`: the controller's reading of the tasks (goals, pair parts, cover points).
- :mod:`.controller`: :class:`TeamController` (nominal + per-agent barrier QP).
- :mod:`.simulate`, :mod:`.metrics`: closed loop, separation between samples, verdicts.
- :mod:`.milp`: the stacked MILP baseline (:func:`~.milp.solve_stacked_milp`).
"""

from .controller import TeamConfig, TeamController
from .model import Agent, Team, TeamError
from .scenario import TeamScenario, is_team_table, load_team_scenario, parse_team_scenario
from .simulate import TeamResult, build_team_controller, simulate_team

__all__ = [
    "Agent",
    "Team",
    "TeamConfig",
    "TeamController",
    "TeamError",
    "TeamResult",
    "TeamScenario",
    "build_team_controller",
    "is_team_table",
    "load_team_scenario",
    "parse_team_scenario",
    "simulate_team",
]
