"""Team scenarios: a TOML file with a ``[team]`` table and/or ``[[agents]]`` tables
(docs/teams.md). :func:`load_team_scenario` reads one; :func:`is_team_table` tells a team
table from a single-agent one (the CLI dispatches on it).

Every error is a :class:`~stlcontrol.team.model.TeamError` (a ScenarioError) naming the file,
the key and, where there is one, the agent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..dynamics import make_system
from ..errors import STLError, whole_steps
from ..stl.ast import TEMPORAL, And, Formula, TrueF
from .model import Agent, Team, TeamError, check_agent_name, goal_positions, layout_positions
from .spec import (
    CoverTask,
    PairTask,
    agent_values,
    expand,
    expand_cover,
    expand_pairs,
    parse_for_agent,
    parse_team,
)

_NUM = (int, float)

#: Keys of each table: key -> description (the type is checked by :func:`_check`).
KEYS: dict[str, dict[str, str]] = {
    "": {"name": "a string", "description": "a string", "team": "a table",
         "agents": "an array of tables", "simulation": "a table", "spec": "a table",
         "controller": "a table", "sweep": "a table"},
    "team": {"count": "an integer >= 1", "name": "a name template with {i} ('r{i}')",
             "system": "a table (as [system] of a scenario)",
             "layout": "'circle', 'grid' or 'line'", "radius": "a positive number",
             "spacing": "a positive number", "center": "an array of numbers",
             "columns": "an integer >= 1", "phase": "a number (radians)",
             "goals": "'antipodal' or 'start'", "separation": "a number >= 0",
             "jitter": "a number >= 0", "seed": "an integer >= 0"},
    "agents": {"name": "a string", "system": "a table", "start": "an array of numbers",
               "x0": "an array of numbers", "goal": "an array of numbers",
               "spec": "formula text over the agent's own signals"},
    "simulation": {"t_final": "a positive number", "dt": "a positive number"},
    "spec": {"each": "a template for every agent", "pairs": "a template for every pair",
             "pair_list": "an array of [name, name] pairs, or 'all'",
             "some": "a template: for every point, some agent",
             "points": "an array of positions", "text": "a team formula (qualified signals)"},
}
_TYPES: dict[str, Any] = {
    "a string": str, "a table": dict, "an array of tables": list, "an integer >= 1": int,
    "an array of numbers": list, "a positive number": _NUM, "a number >= 0": _NUM,
    "a number (radians)": _NUM, "an array of positions": list, "an integer >= 0": int,
}


@dataclass(frozen=True)
class TeamScenario:
    """A team, its tasks and the run's settings. Build it with :func:`load_team_scenario`.

    Attributes
    ----------
    agent_specs : dict
        Agent name -> its own formula (``each`` instance and its ``[[agents]] spec``, over
        its own signals; ``true`` when it has none).
    pair_tasks, cover_tasks : tuples
        The ``pairs`` and ``some`` tasks (:mod:`stlcontrol.team.spec`).
    extra : Formula or None
        ``spec.text``, over qualified signals.
    controller : dict
        ``[controller]`` keys of the team controller
        (:class:`~stlcontrol.team.controller.TeamConfig`).
    """

    name: str
    description: str
    source: str
    team: Team
    t_final: float
    dt: float
    agent_specs: dict
    pair_tasks: tuple[PairTask, ...] = ()
    cover_tasks: tuple[CoverTask, ...] = ()
    extra: Formula | None = None
    controller: dict = field(default_factory=dict)

    @property
    def separation(self) -> float:
        return self.team.separation

    @property
    def regions(self) -> tuple:
        """Every region of the team's tasks once (:class:`~stlcontrol.stl.shapes.Region`):
        goals, branch options and recurrences of every agent (unnamed: a team has many),
        cover points (named by number) and obstacles. What a sweep figure draws the runs
        over; the run figure draws each agent's in its colour instead."""
        from dataclasses import replace

        from ..stl.shapes import Region
        from .tasks import plan_tasks

        plan = plan_tasks(self)
        found: list[Region] = []
        for ap in plan.agents:
            found += [replace(g.region, name="") for g in ap.goals]
            found += [replace(g.region, name="") for br in ap.branches for g in br.options]
            found += [replace(rc.region, name="") for rc in ap.recurrences]
            found += [Region("", center=tuple(float(c) for c in ob.center),
                             radius=float(ob.radius), kind="obstacle") for ob in ap.obstacles]
        found += [replace(next(iter(per.values())).region, name=str(k + 1))
                  for k, per in enumerate(plan.cover)]
        # Region equality ignores its source text: one entry per geometry and name
        return tuple(dict.fromkeys(found))

    def config(self):
        """The :class:`~stlcontrol.team.controller.TeamConfig` of ``[controller]``."""
        from .controller import TeamConfig

        try:
            return TeamConfig(**self.controller)
        except (TypeError, ValueError) as exc:
            raise TeamError(f"{self.source}: [controller]: {exc}") from exc


def is_team_table(data: dict) -> bool:
    """Whether a scenario table is a team's (it has ``[team]`` or ``[[agents]]``)."""
    return "team" in data or "agents" in data


def shipped_team_scenarios() -> list[str]:
    """Names of the team scenarios that ship with the package (``scenarios/teams``)."""
    root = resources.files("stlcontrol") / "scenarios" / "teams"
    if not root.is_dir():
        return []
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def team_scenario_path(name: str) -> Path | None:
    """The file of shipped team scenario ``name``, or None."""
    root = resources.files("stlcontrol") / "scenarios" / "teams" / f"{name}.toml"
    return Path(str(root)) if root.is_file() else None


def _check(table: dict, section: str, where: str, source: str) -> None:
    keys = KEYS[section]
    for key, value in table.items():
        if key not in keys:
            raise TeamError(f"{source}: unknown key {where}{key!r}; known keys:"
                            f" {', '.join(sorted(keys))}")
        typ = _TYPES.get(keys[key])
        if typ is not None and (not isinstance(value, typ) or isinstance(value, bool)):
            raise TeamError(f"{source}: {where}{key} = {value!r} is not {keys[key]}")
        if typ is _NUM and not math.isfinite(value):
            raise TeamError(f"{source}: {where}{key} = {value!r} is not {keys[key]}")


def _numbers(value: Any, where: str, source: str) -> tuple[float, ...]:
    if not isinstance(value, list) or not all(
            isinstance(v, _NUM) and not isinstance(v, bool) and math.isfinite(v)
            for v in value):
        raise TeamError(f"{source}: {where} = {value!r} must be an array of finite numbers")
    return tuple(float(v) for v in value)


def _system(spec: Any, where: str, source: str):
    if not isinstance(spec, dict) or not isinstance(spec.get("kind"), str):
        raise TeamError(f"{source}: {where} needs a table with kind = 'double_integrator'"
                        " (or another model name)")
    try:
        return make_system(spec["kind"], **{k: v for k, v in spec.items() if k != "kind"})
    except (STLError, TypeError) as exc:
        raise TeamError(f"{source}: {where}: {exc}") from exc


def _state(sys_, start: tuple[float, ...], who: str, source: str) -> tuple[float, ...]:
    pos = sys_.position_names
    if len(start) != len(pos):
        raise TeamError(f"{source}: agent {who!r}: start = {list(start)} has {len(start)}"
                        f" entries; its position has {len(pos)} ({', '.join(pos)})")
    x0 = [0.0] * sys_.n
    for name, v in zip(pos, start, strict=True):
        x0[sys_.state_index(name)] = v
    return tuple(x0)


def _layout_agents(t: dict, source: str) -> list[Agent]:
    if "count" not in t:
        for key in ("jitter", "seed"):
            if key in t:
                raise TeamError(f"{source}: team.{key} = {t[key]!r} moves the layout's starts;"
                                " it needs team.count (named [[agents]] keep their start)")
        return []
    count = t["count"]
    if count < 1:
        raise TeamError(f"{source}: team.count = {count} must be >= 1")
    if "system" not in t:
        raise TeamError(f"{source}: [team] with count needs system = {{kind = ...}}")
    sys_ = _system(t["system"], "team.system", source)
    center = _numbers(t.get("center", [0.0, 0.0]), "team.center", source)
    if len(sys_.position_names) != 2 or len(center) != 2:
        raise TeamError(f"{source}: [team] layout rules place agents in a plane: system"
                        f" {sys_.name!r} has positions {list(sys_.position_names)}")
    starts = layout_positions(t.get("layout", "circle"), count,
                              radius=float(t.get("radius", 0.0)),
                              spacing=float(t.get("spacing", 0.0)), center=center,
                              columns=t.get("columns"), phase=float(t.get("phase", 0.0)),
                              where=f"{source}: [team]")
    goals = (goal_positions(t["goals"], starts, center, f"{source}: [team]")
             if "goals" in t else None)
    starts = jitter_starts(starts, float(t.get("jitter", 0.0)), t.get("seed", 0),
                           float(t.get("separation", 0.0)), source)
    template = t.get("name", "r{i}")
    out = []
    for i in range(count):
        name = expand(template, {"i": str(i + 1)}, f"{source}: team.name")
        check_agent_name(name, f"{source}: team.name = {template!r}")
        out.append(Agent(name, sys_, _state(sys_, tuple(starts[i]), name, source),
                         tuple(goals[i]) if goals is not None else ()))
    return out


def jitter_starts(starts: np.ndarray, jitter: float, seed: int, separation: float,
                  source: str) -> np.ndarray:
    """The layout's starts, each moved by a uniform draw in ``[-jitter, jitter]`` per
    coordinate from ``numpy.random.default_rng(seed)`` (``[team] jitter`` and ``seed``).

    The goals are the layout's own (computed before the jitter): the starts move, the tasks
    do not. A jitter that could bring two starts closer than the separation, whatever the
    seed (more than ``(s_min - d) / (2 sqrt 2)``, s_min the least distance between two
    layout starts), is refused, so that a seed never decides whether a file is valid.
    """
    if seed < 0:
        raise TeamError(f"{source}: team.seed = {seed} must be an integer >= 0")
    if jitter < 0:
        raise TeamError(f"{source}: team.jitter = {jitter:g} must be a number >= 0")
    if jitter == 0:
        return starts
    if len(starts) > 1:
        diff = starts[:, None, :] - starts[None, :, :]
        dist = np.linalg.norm(diff, axis=2)
        s_min = float(dist[np.triu_indices(len(starts), 1)].min())
        most = (s_min - separation) / (2 * math.sqrt(2))
        if jitter > most:
            raise TeamError(f"{source}: team.jitter = {jitter:g} could bring two starts closer"
                            f" than the separation {separation:g} (the layout's starts are"
                            f" {s_min:.4g} apart; at most {max(most, 0.0):.4g})")
    rng = np.random.default_rng(seed)
    return starts + rng.uniform(-jitter, jitter, size=starts.shape)


def parse_team_scenario(data: dict, source: str = "<team scenario>") -> TeamScenario:
    """Validate a team scenario table (as read from TOML) and build the TeamScenario."""
    _check(data, "", "", source)
    t = data.get("team", {})
    _check(t, "team", "team.", source)
    agents = _layout_agents(t, source)
    own_text: dict[str, str] = {}
    for k, entry in enumerate(data.get("agents", [])):
        where = f"agents[{k}]."
        if not isinstance(entry, dict):
            raise TeamError(f"{source}: agents[{k}] must be a table")
        _check(entry, "agents", where, source)
        if "name" not in entry:
            raise TeamError(f"{source}: missing key {where}name")
        name = check_agent_name(entry["name"], f"{source}: {where}name")
        spec = entry.get("system", t.get("system"))
        if spec is None:
            raise TeamError(f"{source}: agent {name!r}: no system (give {where}system or"
                            " team.system)")
        sys_ = _system(spec, f"agent {name!r} system", source)
        if ("start" in entry) == ("x0" in entry):
            raise TeamError(f"{source}: agent {name!r}: give exactly one of {where}start"
                            f" (a position) and {where}x0 (a full state)")
        if "start" in entry:
            x0 = _state(sys_, _numbers(entry["start"], where + "start", source), name, source)
        else:
            x0 = _numbers(entry["x0"], where + "x0", source)
        goal = _numbers(entry["goal"], where + "goal", source) if "goal" in entry else ()
        try:
            agents.append(Agent(name, sys_, x0, goal))
        except TeamError as exc:
            raise TeamError(f"{source}: {exc}") from None
        if "spec" in entry:
            own_text[name] = entry["spec"]
    try:
        team = Team(tuple(agents), float(t.get("separation", 0.0)))
    except TeamError as exc:
        raise TeamError(f"{source}: {exc}") from None
    sim = data.get("simulation")
    if sim is None:
        raise TeamError(f"{source}: missing table [simulation]")
    _check(sim, "simulation", "simulation.", source)
    for key in ("t_final", "dt"):
        if key not in sim or not sim[key] > 0:
            raise TeamError(f"{source}: simulation.{key} must be a positive number")
    t_final, dt = float(sim["t_final"]), float(sim["dt"])
    try:
        whole_steps(t_final, dt, "simulation.t_final", TeamError)
    except TeamError:
        raise TeamError(f"{source}: simulation.t_final = {t_final:g} is not a whole number"
                        f" of steps of simulation.dt = {dt:g}") from None
    spec = data.get("spec", {})
    _check(spec, "spec", "spec.", source)
    agent_specs: dict[str, Formula] = {}
    for i, agent in enumerate(team.agents, 1):
        parts = []
        if "each" in spec:
            text = expand(spec["each"], agent_values(agent, i),
                          f"{source}: spec.each, agent {agent.name!r}")
            parts.append(parse_for_agent(text, agent, f"{source}: spec.each"))
        if agent.name in own_text:
            parts.append(parse_for_agent(own_text[agent.name], agent,
                                         f"{source}: agents spec"))
        agent_specs[agent.name] = (TrueF() if not parts else parts[0] if len(parts) == 1
                                   else And(tuple(parts)))
    pair_tasks: tuple[PairTask, ...] = ()
    if "pairs" in spec:
        plist = spec.get("pair_list", "all")
        if plist == "all":
            names = team.names
            pairs = [(a, b) for i, a in enumerate(names) for b in names[i + 1:]]
        elif isinstance(plist, list) and all(
                isinstance(p, list) and len(p) == 2 and all(isinstance(n, str) for n in p)
                for p in plist):
            pairs = [(p[0], p[1]) for p in plist]
        else:
            raise TeamError(f"{source}: spec.pair_list = {plist!r} must be 'all' or an array"
                            " of [name, name] pairs")
        try:
            pair_tasks = expand_pairs(spec["pairs"], pairs, team)
        except TeamError as exc:
            raise TeamError(f"{source}: spec.pairs: {exc}") from None
    elif "pair_list" in spec:
        raise TeamError(f"{source}: spec.pair_list is given but spec.pairs (the template) is"
                        " not")
    cover: tuple[CoverTask, ...] = ()
    if ("some" in spec) != ("points" in spec):
        raise TeamError(f"{source}: spec.some and spec.points go together (the template and"
                        " the points it is written for)")
    if "some" in spec:
        dim = len(team.agents[0].system.position_names)
        pts = [_numbers(p, f"spec.points[{k}]", source) for k, p in enumerate(spec["points"])]
        for k, p in enumerate(pts):
            if len(p) != dim:
                raise TeamError(f"{source}: spec.points[{k}] = {list(p)} has {len(p)} entries;"
                                f" positions have {dim}")
        try:
            cover = expand_cover(spec["some"], pts, team)
        except TeamError as exc:
            raise TeamError(f"{source}: spec.some: {exc}") from None
    extra = parse_team(spec["text"], team, f"{source}: spec.text") if "text" in spec else None
    scen = TeamScenario(
        name=data.get("name", Path(source).stem), description=data.get("description", ""),
        source=source, team=team, t_final=t_final, dt=dt, agent_specs=agent_specs,
        pair_tasks=pair_tasks, cover_tasks=cover, extra=extra,
        controller=dict(data.get("controller", {})))
    for label, phi in _formulas(scen):
        _check_intervals(phi, dt, f"{source}: {label}")
        if phi.horizon > t_final + 1e-9:
            raise TeamError(f"{source}: {label}: simulation.t_final = {t_final:g} is shorter"
                            f" than the task's horizon {phi.horizon:g} s")
    scen.config()
    from .tasks import plan_tasks

    try:
        plan_tasks(scen)  # the controller's reading of every task: errors now, not mid-run
    except TeamError as exc:
        raise TeamError(f"{source}: {exc}") from None
    return scen


def _formulas(scen: TeamScenario):
    for name, phi in scen.agent_specs.items():
        yield f"agent {name!r}", phi
    for p in scen.pair_tasks:
        yield f"pair ({p.a}, {p.b})", p.formula
    for c in scen.cover_tasks:
        yield f"point {c.k}", c.formula
    if scen.extra is not None:
        yield "spec.text", scen.extra


def _check_intervals(phi: Formula, dt: float, where: str) -> None:
    for node in phi.walk():
        if isinstance(node, TEMPORAL):
            for bound in (node.a, node.b):
                r = bound / dt
                if abs(r - round(r)) > 1e-9 * max(1.0, abs(r)):
                    raise TeamError(f"{where}: interval [{node.a:g}, {node.b:g}] is not a"
                                    f" whole number of steps of simulation.dt = {dt:g}")


def load_team_scenario(name_or_path: str | Path) -> TeamScenario:
    """Load a shipped team scenario by name (``team-swap-16``) or a TOML file by path."""
    from ..scenario import read_scenario_table

    path = team_scenario_path(str(name_or_path)) if not Path(name_or_path).is_file() else None
    data, source = read_scenario_table(path if path is not None else name_or_path)
    if path is not None:
        source = f"{name_or_path}.toml"
    return parse_team_scenario(data, source)


def starts_array(team: Team) -> np.ndarray:
    """(N, n) start states (every agent must have the same number of states)."""
    return np.array([a.x0 for a in team.agents], dtype=float)
