"""Teams of agents: :class:`Agent` (a name, a system and a start) and :class:`Team`, with the
layout rules that place many identical agents (``circle``, ``grid``, ``line``).

A team's signals are qualified by agent: signal ``x`` of agent ``r1`` is ``r1.x`` and its
position alias ``r1.p``. :meth:`Team.signals` and :meth:`Team.aliases` give the names a team
formula may read; :meth:`Team.trace` turns a team's states into that trace.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..dynamics import ControlAffineSystem
from ..errors import ScenarioError

#: An agent name: a signal-name word (so that ``r1.x`` parses), not a formula keyword.
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_KEYWORDS = frozenset({"F", "G", "U", "eventually", "always", "until", "and", "or", "not",
                       "implies", "true", "false", "let"})

#: The layout rules of ``[team] layout``.
LAYOUTS = ("circle", "grid", "line")


class TeamError(ScenarioError):
    """A bad team: an agent's name, system, start, task or goal (the message names the
    agent)."""


def check_agent_name(name: Any, where: str) -> str:
    """``name`` if it can qualify a signal (``name.x``), else :class:`TeamError`."""
    if not isinstance(name, str) or not _NAME.match(name) or name in _KEYWORDS:
        raise TeamError(f"{where}: agent name {name!r} must be a word of letters, digits and"
                        " '_' that starts with a letter and is not a formula keyword"
                        " (it qualifies the agent's signals: name.x)")
    return name


@dataclass(frozen=True)
class Agent:
    """One agent of a team.

    Attributes
    ----------
    name : str
        Qualifies the agent's signals (``name.x``) and names it in errors.
    system : ControlAffineSystem
    x0 : tuple of float
        The full start state (``system.n`` numbers).
    goal : tuple of float
        A position given by the layout rule or the ``[[agents]]`` table (``{goal}`` in a
        task template); empty when there is none.
    """

    name: str
    system: ControlAffineSystem
    x0: tuple[float, ...]
    goal: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        check_agent_name(self.name, "Agent")
        if len(self.x0) != self.system.n:
            raise TeamError(f"agent {self.name!r}: start x0 has {len(self.x0)} entries but"
                            f" system {self.system.name!r} has {self.system.n} states"
                            f" {list(self.system.state_names)}")
        if not all(math.isfinite(v) for v in self.x0):
            raise TeamError(f"agent {self.name!r}: start x0 = {list(self.x0)} must be finite")
        pos = self.system.position_names
        if self.goal and len(self.goal) != len(pos):
            raise TeamError(f"agent {self.name!r}: goal = {list(self.goal)} has"
                            f" {len(self.goal)} entries; its position has {len(pos)}"
                            f" ({', '.join(pos)})")

    @property
    def start(self) -> tuple[float, ...]:
        """The start position (the entries of ``x0`` at the system's position names)."""
        return tuple(self.x0[self.system.state_index(n)] for n in self.system.position_names)


@dataclass(frozen=True)
class Team:
    """Named agents, and the separation ``d`` every pair keeps (``G norm(p_i - p_j) >= d``;
    0: none).

    Parameters
    ----------
    agents : sequence of Agent
        Distinct names.
    separation : float, optional
    """

    agents: tuple[Agent, ...]
    separation: float = 0.0
    _index: dict = field(default_factory=dict, init=False, repr=False, compare=False)
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "agents", tuple(self.agents))
        if not self.agents:
            raise TeamError("a team needs at least one agent")
        for a in self.agents:
            if not isinstance(a, Agent):
                raise TeamError(f"Team: {a!r} is not an Agent")
            if a.name in self._index:
                raise TeamError(f"agent name {a.name!r} is used twice")
            self._index[a.name] = len(self._index)
        if not (isinstance(self.separation, int | float) and math.isfinite(self.separation)
                and self.separation >= 0):
            raise TeamError(f"separation = {self.separation!r} must be a number >= 0")
        dims = {len(a.system.position_names) for a in self.agents}
        if len(dims) > 1:
            raise TeamError("every agent must move in the same plane: position dimensions "
                            + ", ".join(f"{a.name}: {len(a.system.position_names)}"
                                        for a in self.agents))

    def __len__(self) -> int:
        return len(self.agents)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(a.name for a in self.agents)

    def index(self, name: str) -> int:
        """Position of agent ``name`` in :attr:`agents` (TeamError naming it if unknown)."""
        try:
            return self._index[name]
        except KeyError:
            raise TeamError(f"no agent {name!r} in the team ({', '.join(self.names)})") from None

    def agent(self, name: str) -> Agent:
        return self.agents[self.index(name)]

    def signals(self) -> set[str]:
        """Every qualified signal: ``name.state`` for each agent and state."""
        if "signals" not in self._cache:
            self._cache["signals"] = frozenset(
                f"{a.name}.{s}" for a in self.agents for s in a.system.state_names)
        return set(self._cache["signals"])

    def aliases(self) -> dict[str, tuple[str, ...]]:
        """Qualified vector aliases: ``name.p`` = (``name.x``, ``name.y``), ..."""
        if "aliases" not in self._cache:
            self._cache["aliases"] = {f"{a.name}.{k}": tuple(f"{a.name}.{s}" for s in v)
                                      for a in self.agents for k, v in a.system.aliases.items()}
        return dict(self._cache["aliases"])

    def starts(self) -> np.ndarray:
        """(N, dim) start positions."""
        return np.array([a.start for a in self.agents], dtype=float)

    def trace(self, states: np.ndarray) -> dict[str, np.ndarray]:
        """The qualified trace of ``states`` (K, N, n): ``name.state`` -> (K,) array."""
        out = {}
        for i, a in enumerate(self.agents):
            for j, s in enumerate(a.system.state_names):
                out[f"{a.name}.{s}"] = states[:, i, j]
        return out


def layout_positions(rule: str, count: int, *, radius: float = 0.0, spacing: float = 0.0,
                     center: Sequence[float] = (0.0, 0.0), columns: int | None = None,
                     phase: float = 0.0, where: str = "[team]") -> np.ndarray:
    """Start positions (count, 2) by a layout rule.

    Parameters
    ----------
    rule : {"circle", "grid", "line"}
        ``circle``: evenly on a circle of ``radius`` (first agent at angle ``phase``,
        counter-clockwise); ``grid``: rows of ``columns`` (default ceil(sqrt(count))) at
        ``spacing``, centred; ``line``: along x at ``spacing``, centred.
    count : int
    radius, spacing : float
        The circle's radius, the grid's or line's spacing.
    center : sequence of float
    """
    c = np.asarray(center, dtype=float)
    if rule == "circle":
        if not radius > 0:
            raise TeamError(f"{where}: layout = 'circle' needs radius > 0 (got {radius!r})")
        ang = phase + 2 * np.pi * np.arange(count) / count
        return c + radius * np.column_stack([np.cos(ang), np.sin(ang)])
    if rule in ("grid", "line"):
        if not spacing > 0:
            raise TeamError(f"{where}: layout = {rule!r} needs spacing > 0 (got {spacing!r})")
        cols = count if rule == "line" else (columns or math.ceil(math.sqrt(count)))
        k = np.arange(count)
        ij = np.column_stack([k % cols, k // cols]).astype(float)
        ij -= ij.mean(axis=0)
        return c + spacing * ij
    raise TeamError(f"{where}: layout = {rule!r} is not one of {', '.join(LAYOUTS)}")


def goal_positions(rule: str, starts: np.ndarray, center: Sequence[float],
                   where: str = "[team]") -> np.ndarray:
    """Goals by rule: ``antipodal`` (the start mirrored through ``center``), ``start``."""
    c = np.asarray(center, dtype=float)
    if rule == "antipodal":
        return 2 * c - starts
    if rule == "start":
        return starts.copy()
    raise TeamError(f"{where}: goals = {rule!r} is not 'antipodal' or 'start'")
