"""Team specifications: templates written once and expanded for every agent, pair or point,
and agents' formulas qualified by agent name.

A template is formula text with placeholders in braces:

- ``each`` (one task for every agent): ``{i}`` (1-based index), ``{name}``, ``{goal}`` and
  ``{start}`` (position vectors ``[x, y]``); the agent's own signals are written unqualified
  (``p``, ``x``, ``vx``).
- ``pairs`` (one task for every listed pair): ``{a}``, ``{b}`` (the two names), ``{i}``;
  signals qualified (``{a}.p``).
- ``some`` (for every point, some agent): ``{point}``, ``{k}``; the agent's own signals,
  as in ``each``: the task holds when *some* agent satisfies its instance.

An unknown placeholder, or a formula that does not parse for an agent, raises
:class:`~stlcontrol.team.model.TeamError` naming the agent (or pair, or point).
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

from ..errors import STLError
from ..stl.ast import Formula, Or, to_text
from ..stl.expr import Node, Var
from ..stl.parser import parse
from .model import Agent, Team, TeamError

_PLACEHOLDER = re.compile(r"\{([A-Za-z_][A-Za-z0-9_]*)\}")


def vector_text(v: Sequence[float]) -> str:
    """``[1.5, -2]``: a position as a formula's vector literal (exact floats)."""
    return "[" + ", ".join(repr(float(x)) for x in v) + "]"


def expand(template: str, values: Mapping[str, str], where: str) -> str:
    """``template`` with each ``{key}`` replaced by ``values[key]``.

    Raises
    ------
    TeamError
        For a placeholder not in ``values`` (naming ``where``, the agent or pair).
    """
    def sub(m: re.Match) -> str:
        key = m.group(1)
        if key not in values:
            raise TeamError(f"{where}: unknown placeholder {{{key}}} in the template; known:"
                            f" {', '.join('{' + k + '}' for k in values)}")
        value = values[key]
        if value == "":
            raise TeamError(f"{where}: the template uses {{{key}}} but it has no value there"
                            " (give the agent a goal, or a [team] goals rule)")
        return value

    return _PLACEHOLDER.sub(sub, template)


def agent_values(agent: Agent, i: int) -> dict[str, str]:
    """The placeholders of an ``each`` template for ``agent`` (``i`` is 1-based)."""
    return {"i": str(i), "name": agent.name,
            "goal": vector_text(agent.goal) if agent.goal else "",
            "start": vector_text(agent.start)}


def parse_for_agent(text: str, agent: Agent, where: str) -> Formula:
    """Parse ``text`` over ``agent``'s own (unqualified) signals; errors name the agent."""
    sys_ = agent.system
    try:
        return parse(text, signals=set(sys_.state_names), aliases=dict(sys_.aliases))
    except STLError as exc:
        raise TeamError(f"{where}: agent {agent.name!r}: {exc}") from exc


def qualified_text(phi: Formula, agent: Agent) -> str:
    """The text of ``phi`` (over ``agent``'s own signals) with every signal qualified:
    ``x`` -> ``r1.x``."""
    names = set(agent.system.state_names)
    return re.sub(r"(?<![A-Za-z0-9_.])([A-Za-z_][A-Za-z0-9_]*)(?![A-Za-z0-9_(])",
                  lambda m: f"{agent.name}.{m.group(1)}" if m.group(1) in names
                  else m.group(1), to_text(phi))


def rename_signals(node, prefix: str | Callable[[str], str]):
    """A copy of a formula or expression tree with every signal ``s`` renamed
    ``prefix + s`` (``prefix`` a string), or ``prefix(s)`` (a callable); built node by
    node: no parse."""
    if isinstance(node, Var):
        return Var(prefix(node.name) if callable(prefix) else prefix + node.name)
    if not dataclasses.is_dataclass(node):
        return node
    changes = {}
    for f in dataclasses.fields(node):
        if f.name in ("span", "label"):
            continue
        v = getattr(node, f.name)
        if isinstance(v, Node):
            changes[f.name] = rename_signals(v, prefix)
        elif isinstance(v, tuple) and v and all(isinstance(x, Node) for x in v):
            changes[f.name] = tuple(rename_signals(x, prefix) for x in v)
    return dataclasses.replace(node, **changes) if changes else node  # type: ignore[type-var]


def qualify(phi: Formula, agent: Agent, team: Team) -> Formula:
    """``phi`` (over ``agent``'s own signals) with every signal qualified: ``x`` -> ``r1.x``."""
    return parse_team(qualified_text(phi, agent), team, f"agent {agent.name!r}")


def parse_team(text: str, team: Team, where: str) -> Formula:
    """Parse ``text`` over the team's qualified signals (``r1.x``, ``r1.p``)."""
    try:
        return parse(text, signals=team.signals(), aliases=team.aliases())
    except STLError as exc:
        raise TeamError(f"{where}: {exc}") from exc


@dataclass(frozen=True)
class PairTask:
    """A task of two agents (``pairs`` template), over qualified signals."""

    a: str
    b: str
    formula: Formula
    text: str


@dataclass(frozen=True)
class CoverTask:
    """For point ``k``: some agent satisfies its instance of the ``some`` template.

    Attributes
    ----------
    point : tuple of float
    instances : dict
        Agent name -> its instance (over its own signals).
    formula : Formula
        The disjunction of the qualified instances (the team-level verdict).
    """

    k: int
    point: tuple[float, ...]
    instances: dict
    formula: Formula


def expand_pairs(template: str, pairs: Sequence[tuple[str, str]], team: Team
                 ) -> tuple[PairTask, ...]:
    out = []
    for i, (a, b) in enumerate(pairs, 1):
        team.index(a)
        team.index(b)
        if a == b:
            raise TeamError(f"spec.pair_list[{i - 1}]: pair ({a!r}, {b!r}) names one agent"
                            " twice")
        text = expand(template, {"a": a, "b": b, "i": str(i)}, f"pair ({a}, {b})")
        out.append(PairTask(a, b, parse_team(text, team, f"pair ({a}, {b})"), text))
    return tuple(out)


def expand_cover(template: str, points: Sequence[Sequence[float]], team: Team
                 ) -> tuple[CoverTask, ...]:
    out = []
    for k, pt in enumerate(points, 1):
        instances = {}
        for i, agent in enumerate(team.agents, 1):
            values = {**agent_values(agent, i), "point": vector_text(pt), "k": str(k)}
            text = expand(template, values, f"point {k} {vector_text(pt)}")
            instances[agent.name] = parse_for_agent(text, agent, f"spec.some (point {k})")
        # renamed node by node (a parse of the N-way disjunction costs ~1 ms per agent)
        qualified = [rename_signals(f, n + ".") for n, f in instances.items()]
        formula = qualified[0] if len(qualified) == 1 else Or(tuple(qualified))
        out.append(CoverTask(k, tuple(float(v) for v in pt), instances, formula))
    return tuple(out)
