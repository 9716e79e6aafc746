"""The ``[sweep]`` table of a team scenario (a ``[team]`` or ``[[agents]]`` table): what
varies, and the scenario table of one run.

::

    [sweep]
    samples = 20
    seed = 0
    design = "random"          # or "grid"
    time_limit = 120.0
    method = "decentralised"   # or "centralised" (the baseline, docs/teams.md)

    [sweep.vary]
    "team.jitter" = {values = [0.0, 0.2, 0.4]}   # starts moved by up to this much
    "controller.margin" = {uniform = [0.1, 0.5]}
    "team.count" = {values = [8, 16]}

Names: ``team.<key>`` for the layout's numbers (``count``, ``separation``, ``jitter``,
``seed``, and those the layout rule reads: ``radius`` and ``phase`` for a circle,
``spacing`` for a grid or a line, ``columns`` for a grid; ``center``), and
``controller.<key>`` for every field of :class:`~stlcontrol.team.controller.TeamConfig`.
Each run's seed (:func:`~stlcontrol.sweeps.run.run_seed`) is its ``team.seed``, the seed of
the start jitter, unless ``team.seed`` itself varies. A team run has no noise model (the
team simulator is exact), so ``uncertainty.*`` and ``[sweep.uncertainty]`` are refused.
"""

from __future__ import annotations

import copy
import dataclasses
from typing import Any

from ..errors import ScenarioError, STLError
from .spec import SweepSpec, _parse_distribution, candidates, run_settings

#: The controllers a team sweep may run (``sweep.method``).
TEAM_SWEEP_METHODS = ("decentralised", "centralised")
#: The keys of a team scenario's [sweep] table.
TEAM_SWEEP_KEYS = ("samples", "seed", "design", "time_limit", "method", "vary")
#: ``[team]`` keys a sweep may vary, and the layout rules that read each (None: every one).
TEAM_VARY: dict[str, tuple[str, ...] | None] = {
    "count": None, "separation": None, "jitter": None, "seed": None, "center": None,
    "radius": ("circle",), "phase": ("circle",), "spacing": ("grid", "line"),
    "columns": ("grid",),
}
#: ``[team]`` keys that need a layout (``team.count``); the rest apply to any team.
_LAYOUT_ONLY = tuple(k for k in TEAM_VARY if k != "separation")
#: Names ``add = true`` applies to (added to the scenario's own value or the default).
TEAM_ADDABLE = ("team.radius", "team.spacing", "team.phase", "team.separation",
                "team.jitter", "team.count", "controller.")


def controller_keys() -> tuple[str, ...]:
    """The team controller's settings (fields of ``TeamConfig``)."""
    from ..team.controller import TeamConfig

    return tuple(f.name for f in dataclasses.fields(TeamConfig))


def parse_team_sweep(table: Any, source: str, data: dict) -> SweepSpec:
    """Validate the ``[sweep]`` table of the team scenario ``data`` key by key (errors name
    ``sweep.<key>`` and the file)."""
    def bad(key, value, what):
        raise ScenarioError(f"{source}: sweep.{key} = {value!r} {what}")

    if not isinstance(table, dict):
        raise ScenarioError(f"{source}: [sweep] must be a table")
    if "uncertainty" in table:
        raise ScenarioError(f"{source}: sweep.uncertainty does not apply to a team scenario:"
                            " the team simulator has no noise model; vary team.jitter (the"
                            " starts) or controller settings instead")
    for key in table:
        if key not in TEAM_SWEEP_KEYS:
            raise ScenarioError(f"{source}: unknown key sweep.{key!r} of a team scenario;"
                                f" known keys: {', '.join(sorted(TEAM_SWEEP_KEYS))}")
    samples, seed, design, limit = run_settings(table, bad)
    method = table.get("method", "decentralised")
    if method not in TEAM_SWEEP_METHODS:
        bad("method", method, "is not 'decentralised' or 'centralised' (a team scenario's"
                              " controllers)")
    vary = table.get("vary", {})
    if not isinstance(vary, dict):
        bad("vary", vary, "must be a table of parameter = distribution")
    params = []
    for name, dist in vary.items():
        check_team_name(name, source, data)
        params.append(_parse_distribution(
            name, dist, source, design, TEAM_ADDABLE,
            "team.radius, spacing, phase, separation, jitter, count and controller values"
            " only"))
    return SweepSpec(int(samples), int(seed), design, float(limit), method, tuple(params),
                     (), team=True)


def check_team_name(name: Any, source: str, data: dict) -> None:
    """A ``sweep.vary`` name of a team scenario, or a ScenarioError naming it and what can
    vary instead."""
    head, _, rest = str(name).partition(".")
    team = data.get("team", {})
    layout = team.get("layout", "circle")
    where = f"{source}: sweep.vary key {name!r}"
    if head == "controller":
        keys = controller_keys()
        if rest not in keys:
            raise ScenarioError(f"{where} is not a team controller setting (keys:"
                                f" {', '.join(keys)})")
        return
    if head == "team":
        if rest not in TEAM_VARY:
            raise ScenarioError(f"{where} names nothing that can vary (team keys:"
                                f" {', '.join(TEAM_VARY)})")
        if rest in _LAYOUT_ONLY and "count" not in team:
            raise ScenarioError(f"{where}: team.{rest} belongs to the layout rule, and this"
                                " scenario has no team.count (named [[agents]] only); only"
                                " team.separation and controller.<key> vary here")
        rules = TEAM_VARY[rest]
        if rules is not None and layout not in rules:
            raise ScenarioError(f"{where} has no effect: layout {layout!r} does not read"
                                f" {rest} (it is read by layout {' or '.join(rules)})")
        return
    hint = ("a team run has no noise model (the team simulator is exact)"
            if head == "uncertainty" else
            "a team's starts come from the layout: vary team.jitter and team.seed"
            if head == "x0" else "names of a team sweep start with team. or controller.")
    raise ScenarioError(f"{where} does not apply to a team scenario ({hint})")


def apply_team_params(data: dict, params: dict, seed: int,
                      adds: tuple[str, ...] = ()) -> dict:
    """The team scenario table of one run: ``params`` applied (those in ``adds`` added to
    the scenario's own value), and ``seed`` as ``team.seed`` (the start jitter's seed)
    when the team has a layout and ``team.seed`` does not vary."""
    data = copy.deepcopy(data)
    data.pop("sweep", None)
    if "count" in data.get("team", {}) and "team.seed" not in params:
        data["team"]["seed"] = int(seed)
    for name, value in params.items():
        head, _, rest = name.partition(".")
        table = data.setdefault(head, {})
        if isinstance(value, tuple):
            value = list(value)
        if name in adds:
            value = _own_value(head, rest, table) + value
        table[rest] = value
    return data


def _own_value(head: str, key: str, table: dict):
    """The scenario's value of ``[head] key``, or the default when unset."""
    if key in table:
        return table[key]
    if head == "controller":
        from ..team.controller import TeamConfig

        default = TeamConfig.__dataclass_fields__[key].default
    else:
        default = {"jitter": 0.0, "separation": 0.0, "phase": 0.0}.get(key)
    if not isinstance(default, int | float) or isinstance(default, bool):
        raise ScenarioError(f"sweep: add = true on {head}.{key}, which has no numeric"
                            " default; set it in the scenario")
    return default


def check_team_values(data: dict, source: str, spec: SweepSpec) -> None:
    """Before any run: apply every swept value (one parameter at a time) to the team
    scenario and build its controller, so that a bad value is an error naming
    ``sweep.vary.<name> = <value>`` instead of a column of error rows. The values tried are
    those of :func:`stlcontrol.sweeps.spec.candidates` (list values, a uniform's ends and
    middle, a normal's mean and 3 standard deviations either side)."""
    from ..team import build_team_controller, parse_team_scenario

    adds = tuple(p.name for p in spec.parameters if p.add)
    checks: list[tuple[str, dict]] = [("the scenario", {})]
    checks += [(f"sweep.vary.{p.name!r} = {v!r}{note}", {p.name: v})
               for p in spec.parameters for v, note in candidates(p)]
    for where, params in checks:
        try:
            table = apply_team_params(data, params, 0, adds)
            scen = parse_team_scenario(table, where)
            build_team_controller(scen, centralised=spec.method == "centralised")
        except ScenarioError as exc:
            raise ScenarioError(f"{source}: {exc}") from exc
        except (STLError, TypeError, ValueError) as exc:
            raise ScenarioError(f"{source}: {where}: {exc}") from exc

