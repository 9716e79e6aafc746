"""Scenarios: a system, an initial state, a horizon, a spec, regions to draw and controller
parameters, in one TOML file (read with :mod:`tomllib`, validated key by key).

A shipped scenario is named by its file stem in ``stlcontrol/scenarios`` (``paper``, ...);
any other argument is a path. An unknown key or a bad value raises :class:`ScenarioError`
naming the key and the file.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from .errors import ScenarioError, STLError
from .stl.ast import Formula

_NUM = (int, float)

# section -> key -> (type check, description). A missing section/key takes the default.
_SCHEMA: dict[str, dict[str, tuple[Any, str]]] = {
    "": {
        "name": (str, "a string"),
        "description": (str, "a string"),
        "system": (dict, "a table"),
        "simulation": (dict, "a table"),
        "spec": (dict, "a table"),
        "regions": (list, "an array of tables"),
        "controller": (dict, "a table"),
        "cbf_design": (dict, "a table"),
        "milp": (dict, "a table"),
    },
    "simulation": {
        "x0": (list, "an array of numbers"),
        "t_final": (_NUM, "a positive number"),
        "dt": (_NUM, "a positive number"),
    },
    "spec": {
        "text": (str, "the formula text"),
        "until": (str, "'standard' or 'paper'"),
    },
    "region": {
        "name": (str, "a string"),
        "center": (list, "an array of numbers"),
        "radius": (_NUM, "a positive number"),
        "kind": (str, "'target' or 'obstacle'"),
    },
    "controller": {
        "horizon": (int, "a positive integer"),
        "step_dt": (_NUM, "a positive number"),
        "cbf": (str, "'hocbf' or 'dcbf'"),
        "K_F": (_NUM, "a positive number"),
        "K_v": (_NUM, "a number >= 0"),
        "eta1": (_NUM, "a positive number"),
        "eta2": (_NUM, "a positive number"),
        "Q": ((list, *_NUM), "a number or an array of numbers"),
        "target": (_NUM, "a number"),
        "k1": (_NUM, "a positive number"),
        "k2": (_NUM, "a positive number"),
        "dcbf_rate": (_NUM, "a number in (0, 1]"),
        "slack_penalty": (_NUM, "a positive number"),
    },
    "cbf_design": {
        "margin": (_NUM, "a number >= 0"),
        "relax": (_NUM, "a positive number"),
        "min_ramp": (_NUM, "a positive number"),
        "lead": (_NUM, "a positive number"),
    },
    "milp": {
        "grid_dt": (_NUM, "a positive number"),
        "sides": (int, "an integer >= 3"),
        "time_limit": (_NUM, "a positive number"),
        "mip_gap": (_NUM, "a number >= 0"),
        "rho_min": (_NUM, "a number (robustness margin required at the grid times)"),
        "mode": (str, "'open_loop' or 'mpc'"),
        "mpc_horizon": (_NUM, "a positive number of seconds"),
        "highs_options": (dict, "a table of HiGHS options (name = value)"),
        "objective": (str, "'robustness', 'input' or 'none'"),
        "sample_dt": (_NUM, "a positive number (predicates imposed between grid points)"),
        "rho_max": (_NUM, "a number >= rho_min (bound of the robustness margin)"),
        "input_weight": (_NUM, "a number >= 0 (weight of sum |u| with objective robustness)"),
        "between": (str, "'auto', 'hull', 'samples' or 'grid'"),
        "state_bounds": (dict, "a table state name = bound r or [lower, upper]"),
        "then": (str, "'input' (minimise sum |u| after the first satisfying plan)"),
    },
}


@dataclass(frozen=True)
class Region:
    """A disc drawn on the trajectory figure (targets green, obstacles red)."""

    name: str
    center: tuple[float, ...]
    radius: float
    kind: str = "target"


@dataclass(frozen=True)
class Scenario:
    """Everything one run needs. Build it with :func:`load_scenario`."""

    name: str
    description: str
    source: str
    system_spec: dict
    x0: tuple[float, ...]
    t_final: float
    dt: float
    spec_text: str
    until: str
    regions: tuple[Region, ...]
    controller: dict = field(default_factory=dict)
    cbf_design: dict = field(default_factory=dict)
    milp: dict = field(default_factory=dict)

    def system(self):
        """The dynamics model (built fresh each call)."""
        from .dynamics import make_system

        params = {k: v for k, v in self.system_spec.items() if k != "kind"}
        try:
            return make_system(self.system_spec["kind"], **params)
        except STLError as exc:
            raise ScenarioError(f"{self.source}: [system]: {exc}") from exc

    def formula(self) -> Formula:
        from .stl.parser import parse

        # The system's vector aliases (p = [x, y]) are expanded while parsing, so the formula
        # names states only and evaluates on a trajectory's trace (one array per state).
        sys_ = self.system()
        try:
            return parse(self.spec_text, signals=set(sys_.state_names),
                         aliases=dict(sys_.aliases))
        except STLError as exc:
            raise ScenarioError(f"{self.source}: [spec] text: {exc}") from exc

    def program_config(self, **overrides):
        from .control.program import ProgramConfig

        params = {"step_dt": self.dt, **self.controller, **overrides}
        if "Q" in params and not isinstance(params["Q"], list | tuple):
            params["Q"] = (float(params["Q"]),)
        elif "Q" in params:
            params["Q"] = tuple(float(q) for q in params["Q"])
        try:
            return ProgramConfig(**params)
        except (TypeError, ValueError) as exc:
            raise ScenarioError(f"{self.source}: [controller]: {exc}") from exc

    def cbf(self):
        from .control.decomposition import CBFDesign

        try:
            return CBFDesign(**self.cbf_design)
        except (TypeError, ValueError) as exc:
            raise ScenarioError(f"{self.source}: [cbf_design]: {exc}") from exc


def shipped_scenarios() -> list[str]:
    """Names of the scenarios that ship with the package."""
    root = resources.files("stlcontrol") / "scenarios"
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def _check_keys(table: dict, section: str, where: str, source: str) -> None:
    schema = _SCHEMA[section]
    for key, value in table.items():
        if key not in schema:
            raise ScenarioError(
                f"{source}: unknown key {where}{key!r}; known keys: {', '.join(sorted(schema))}"
            )
        types, desc = schema[key]
        ok = isinstance(value, types) and not isinstance(value, bool)
        if ok and isinstance(value, float) and not math.isfinite(value):
            ok = False
        if not ok:
            raise ScenarioError(f"{source}: {where}{key} = {value!r} is not {desc}")


def _positive(value, key: str, source: str) -> float:
    if not value > 0:
        raise ScenarioError(f"{source}: {key} = {value!r} must be positive")
    return float(value)


def _numbers(value, key: str, source: str) -> tuple[float, ...]:
    if not all(isinstance(v, _NUM) and not isinstance(v, bool) for v in value):
        raise ScenarioError(f"{source}: {key} = {value!r} must be an array of numbers")
    return tuple(float(v) for v in value)


def parse_scenario(data: dict, source: str = "<scenario>") -> Scenario:
    """Validate a scenario table (as read from TOML) and build the Scenario."""
    _check_keys(data, "", "", source)
    for sec in ("system", "simulation", "spec"):
        if sec not in data:
            raise ScenarioError(f"{source}: missing table [{sec}]")
    system = dict(data["system"])
    if "kind" not in system or not isinstance(system["kind"], str):
        raise ScenarioError(f"{source}: [system] needs kind = 'double_integrator' (or another"
                            " model name)")
    sim = data["simulation"]
    _check_keys(sim, "simulation", "simulation.", source)
    for key in ("x0", "t_final", "dt"):
        if key not in sim:
            raise ScenarioError(f"{source}: missing key simulation.{key}")
    spec = data["spec"]
    _check_keys(spec, "spec", "spec.", source)
    if "text" not in spec:
        raise ScenarioError(f"{source}: missing key spec.text")
    until = spec.get("until", "standard")
    if until not in ("standard", "paper"):
        raise ScenarioError(f"{source}: spec.until = {until!r} is not 'standard' or 'paper'")
    regions = []
    for i, reg in enumerate(data.get("regions", [])):
        where = f"regions[{i}]."
        if not isinstance(reg, dict):
            raise ScenarioError(f"{source}: regions[{i}] must be a table")
        _check_keys(reg, "region", where, source)
        for key in ("name", "center", "radius"):
            if key not in reg:
                raise ScenarioError(f"{source}: missing key {where}{key}")
        kind = reg.get("kind", "target")
        if kind not in ("target", "obstacle"):
            raise ScenarioError(f"{source}: {where}kind = {kind!r} is not 'target' or 'obstacle'")
        regions.append(Region(reg["name"], _numbers(reg["center"], where + "center", source),
                              _positive(reg["radius"], where + "radius", source), kind))
    for sec in ("controller", "cbf_design", "milp"):
        _check_keys(data.get(sec, {}), sec, sec + ".", source)
    scen = Scenario(
        name=data.get("name", Path(source).stem),
        description=data.get("description", ""),
        source=source,
        system_spec=system,
        x0=_numbers(sim["x0"], "simulation.x0", source),
        t_final=_positive(sim["t_final"], "simulation.t_final", source),
        dt=_positive(sim["dt"], "simulation.dt", source),
        spec_text=spec["text"],
        until=until,
        regions=tuple(regions),
        controller=dict(data.get("controller", {})),
        cbf_design=dict(data.get("cbf_design", {})),
        milp=dict(data.get("milp", {})),
    )
    # Check everything that can be checked before a run starts.
    sys_ = scen.system()
    if len(scen.x0) != sys_.n:
        raise ScenarioError(
            f"{source}: simulation.x0 has {len(scen.x0)} entries but system"
            f" {sys_.name!r} has {sys_.n} states {list(sys_.state_names)}"
        )
    steps = scen.t_final / scen.dt
    if abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
        raise ScenarioError(f"{source}: simulation.t_final = {scen.t_final} is not a whole"
                            f" number of steps of simulation.dt = {scen.dt}")
    if not all(math.isfinite(v) for v in scen.x0):
        raise ScenarioError(f"{source}: simulation.x0 = {list(scen.x0)} must be finite numbers")
    phi = scen.formula()
    _check_intervals(phi, scen.dt, source)
    if phi.horizon > scen.t_final + 1e-9:
        raise ScenarioError(
            f"{source}: simulation.t_final = {scen.t_final:g} is shorter than the spec's"
            f" horizon {phi.horizon:g} s: the run could not decide the spec"
        )
    q = scen.controller.get("Q")
    if isinstance(q, list) and (
        not all(isinstance(v, _NUM) and not isinstance(v, bool) and v > 0 for v in q)
        or len(q) not in (1, sys_.m)
    ):
        raise ScenarioError(f"{source}: controller.Q = {q!r} must be a positive number or"
                            f" {sys_.m} positive numbers (one per input {list(sys_.input_names)})")
    scen.program_config()
    scen.cbf()
    _check_milp(scen, sys_, source)
    pos = tuple(getattr(sys_, "position_names", ()) or ())
    for i, reg in enumerate(scen.regions):
        if len(reg.center) != len(pos):
            raise ScenarioError(
                f"{source}: regions[{i}].center = {list(reg.center)} has {len(reg.center)}"
                f" entries; the plot plane of system {sys_.name!r} has {len(pos)}"
                f" ({', '.join(pos)})"
            )
    from .stl.decompose import decompose

    try:
        # From the text, so that the error shows a caret under the offending sub-formula.
        decompose(scen.spec_text, until=scen.until)
    except STLError as exc:
        raise ScenarioError(f"{source}: [spec] text: {exc}") from exc
    return scen


def _check_milp(scen: Scenario, sys_, source: str) -> None:
    """Range checks of [milp] (its controller is only built by `compare`)."""
    m = scen.milp

    def bad(key, what):
        raise ScenarioError(f"{source}: milp.{key} = {m[key]!r} {what}")

    if "sides" in m and m["sides"] < 3:
        bad("sides", "must be an integer >= 3")
    for key in ("time_limit", "grid_dt", "mpc_horizon"):
        if key in m and not m[key] > 0:
            bad(key, "must be positive")
    if "mip_gap" in m and m["mip_gap"] < 0:
        bad("mip_gap", "must be >= 0")
    if "mode" in m and m["mode"] not in ("open_loop", "mpc"):
        bad("mode", "is not 'open_loop' or 'mpc'")
    if "grid_dt" in m:

        def whole(r):
            return abs(r - round(r)) <= 1e-9 * max(1.0, abs(r))

        if not whole(m["grid_dt"] / scen.dt):
            bad("grid_dt", f"must be a whole number of simulation.dt = {scen.dt:g}")
        if not whole(scen.t_final / m["grid_dt"]):
            bad("grid_dt", f"must divide simulation.t_final = {scen.t_final:g}")


def _check_intervals(phi: Formula, dt: float, source: str) -> None:
    """Every interval bound must be a whole number of simulation steps (checked before a run,
    not when the trajectory is scored)."""
    for node in phi.walk():
        for bound in (getattr(node, "a", None), getattr(node, "b", None)):
            if bound is None:
                continue
            k = bound / dt
            if abs(k - round(k)) > 1e-9 * max(1.0, abs(k)):
                raise ScenarioError(
                    f"{source}: spec.text: interval [{node.a:g}, {node.b:g}] of `{node}` is not"
                    f" a whole number of steps of simulation.dt = {dt:g}"
                )


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a shipped scenario by name (``paper``) or a TOML file by path."""
    p = Path(name_or_path)
    if p.suffix != ".toml" and not p.exists():
        root = resources.files("stlcontrol") / "scenarios" / f"{name_or_path}.toml"
        if not root.is_file():
            raise ScenarioError(
                f"no scenario {str(name_or_path)!r}: not a file, and not a shipped scenario"
                f" ({', '.join(shipped_scenarios())})"
            )
        text, source = root.read_text(), f"{name_or_path}.toml"
    else:
        if not p.is_file():
            raise ScenarioError(f"scenario file {str(p)!r} does not exist")
        text, source = p.read_text(), str(p)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: not valid TOML: {exc}") from exc
    return parse_scenario(data, source)
