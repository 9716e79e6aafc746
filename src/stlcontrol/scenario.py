"""Scenarios: a system, an initial state, a horizon, a spec, regions to draw and controller
parameters, in one TOML file (read with :mod:`tomllib`, validated key by key).

A shipped scenario is named by its file stem in ``stlcontrol/scenarios`` (``paper``, ...);
any other argument is a path. An unknown key or a bad value raises :class:`ScenarioError`
naming the key and the file.

Size: about 630 lines: the key tables (the one source of the format, which
:mod:`stlcontrol.scenario_schema` also reads) and the checks of every table, in the order
docs/scenarios.md section 4 lists them.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

from .errors import ScenarioError, STLError, whole_steps
from .stl.ast import TEMPORAL, UNTIL_SEMANTICS, Formula
from .stl.shapes import REGION_KINDS, REGION_SHAPES, Region, region_mismatch, spec_regions

_NUM = (int, float)

#: Most simulation steps (``t_final / dt``) a scenario may ask for. A run stores every state
#: and every step's solver record, and each step solves an NLP in about 2 ms: a million steps
#: is about half an hour and a few hundred MB. Past it the run is surely a typo (``dt = 1e-9``)
#: and would end in a memory error or never, so it is refused before anything is built.
MAX_STEPS = 1_000_000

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
        "supervisor": (dict, "a table of the supervisor's thresholds (docs/supervisor.md)"),
        "methods": (dict, "a table of per-method [controller] overrides"),
        "milp": (dict, "a table"),
        # read by `stlcontrol sweep` (validated there, see stlcontrol.sweeps.spec); `run`
        # ignores it
        "sweep": (dict, "a table"),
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
        "kind": (str, "'target', 'obstacle' or 'safe'"),
        "shape": (str, "'ball', 'box' or 'halfplane'"),
        "bounds": (list, "an array of numbers [xmin, xmax, ymin, ymax]"),
        "a": (list, "an array of numbers (the normal a of a'p <= b)"),
        "b": (_NUM, "a number (the bound b of a'p <= b)"),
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
        "brake": (_NUM, "a number in [0, 1) (braking share of a second-order HOCBF row)"),
        "slack_penalty": (_NUM, "a positive number"),
        "cbf_rows": (str, "'composed' or 'per_term'"),
        "motion_states": (list, "an array of state names"),
        "solver": (str, "'ipopt' or 'sqp'"),
        "sqp": (dict, "a table of SQP options (docs/scenarios.md)"),
        "pull_max": (_NUM, "a number >= 1 (cap of the pull that grows near a deadline)"),
        "margin_goal": (_NUM, "a number >= 0 (soft margin beyond the barrier's; 0: off)"),
        "margin_weight": (_NUM, "a positive number (weight of the soft margin)"),
        "length_scale": (_NUM, "a positive number (the length scale l, spec units)"),
        "time_scale": (_NUM, "a positive number (the time scale tau, seconds)"),
    },
    "supervisor": {
        "tangent_on": (_NUM, "a number (composed barrier value switching the tangent on)"),
        "tangent_hysteresis": (_NUM, "a number >= 0"),
        "tangent_weight": (_NUM, "a number >= 0 (0: no tangential term)"),
        "head_on_tie": (_NUM, "a number in [-1, 1]"),
        "stall_window": (_NUM, "a positive number (in units of the time scale)"),
        "stall_gain": (_NUM, "a number >= 0"),
        "commit_margin": (_NUM, "a number >= 0"),
        "stay_margin": (_NUM, "a number >= 0"),
        "choice_margin": (_NUM, "a number >= 0"),
        "pull_slack": (_NUM, "a positive number"),
        "guidance": (str, "\"geodesic\" or \"none\" (the side of a tangential term)"),
        "guide_lookahead": (_NUM, "a positive number (in units of the length scale)"),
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
        "secondary": (str, "'auto', 'path', 'input' or 'none'"),
    },
}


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
    #: The regions drawn on the figures: the spec's own (read from its predicates by
    #: :func:`~stlcontrol.stl.shapes.spec_regions`), then the ``[[regions]]`` entries that
    #: name none of them (docs/scenarios.md).
    regions: tuple[Region, ...]
    controller: dict = field(default_factory=dict)
    cbf_design: dict = field(default_factory=dict)
    supervisor: dict = field(default_factory=dict)
    milp: dict = field(default_factory=dict)
    #: Per NLP method (by name), [controller] keys that override the shared table for it.
    methods: dict = field(default_factory=dict)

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

    def method_table(self, method: str | None, family: str | None = None) -> dict:
        """The ``[methods.*]`` keys for ``method``: its family's table (``cbf_only`` for
        ``cbf_only_pure``), then its own table over it."""
        if not method:
            return {}
        own = dict(self.methods.get(family, {})) if family and family != method else {}
        own.update(self.methods.get(method, {}))
        return own

    def method_rules(self, method: str | None, family: str | None = None) -> dict:
        """The method's own rules set by its ``[methods.*]`` tables (``deadline_fraction``)."""
        from .control.methods import RULE_KEYS

        return {k: v for k, v in self.method_table(method, family).items() if k in RULE_KEYS}

    def program_config(self, method: str | None = None, family: str | None = None,
                       **overrides):
        """The program settings: [controller], then [methods.<family>] and
        [methods.<method>] (program settings only; rules such as ``deadline_fraction`` are
        :meth:`method_rules`), then ``overrides``; the values none of them give are chosen
        from the problem (control/defaults.py)."""
        from .control.defaults import default_config
        from .control.methods import RULE_KEYS
        from .stl.decompose import decompose

        own = {k: v for k, v in self.method_table(method, family).items()
               if k not in RULE_KEYS}
        params = {**self.controller, **own, **overrides}
        if "motion_states" in params and isinstance(params["motion_states"], list):
            params["motion_states"] = tuple(params["motion_states"])
        if "Q" in params and not isinstance(params["Q"], list | tuple):
            params["Q"] = (float(params["Q"]),)
        elif "Q" in params:
            params["Q"] = tuple(float(q) for q in params["Q"])
        try:
            dec = decompose(self.formula(), until=self.until)
            return default_config(self.system(), dec, self.x0, self.dt, **params)
        except (TypeError, ValueError) as exc:
            used = [n for n in dict.fromkeys([family, method]) if n and n in self.methods]
            where = " and ".join(["[controller]", *(f"[methods.{n}]" for n in used)])
            raise ScenarioError(f"{self.source}: {where}: {exc}") from exc

    def supervisor_config(self):
        """The :class:`~stlcontrol.control.supervisor.SupervisorConfig` of ``[supervisor]``
        (defaults for the keys it leaves out)."""
        from .control.supervisor import SupervisorConfig

        try:
            return SupervisorConfig(**self.supervisor)
        except (TypeError, ValueError) as exc:
            raise ScenarioError(f"{self.source}: [supervisor]: {exc}") from exc

    def cbf(self):
        from .control.supervisor import CBFDesign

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
    if until not in UNTIL_SEMANTICS:
        raise ScenarioError(f"{source}: spec.until = {until!r} is not 'standard' or 'paper'")
    regions = []
    for i, reg in enumerate(data.get("regions", [])):
        where = f"regions[{i}]."
        if not isinstance(reg, dict):
            raise ScenarioError(f"{source}: regions[{i}] must be a table")
        _check_keys(reg, "region", where, source)
        regions.append(_region(reg, where, source))
    for sec in ("controller", "cbf_design", "supervisor", "milp"):
        _check_keys(data.get(sec, {}), sec, sec + ".", source)
    methods = _check_methods(data.get("methods", {}), source)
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
        supervisor=dict(data.get("supervisor", {})),
        milp=dict(data.get("milp", {})),
        methods=methods,
    )
    # Check everything that can be checked before a run starts.
    _check_step_count(scen, source)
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
    tables = {"controller": scen.controller,
              **{f"methods.{k}": v for k, v in scen.methods.items()}}
    for where, table in tables.items():
        q = table.get("Q")
        if isinstance(q, list) and (
            not all(isinstance(v, _NUM) and not isinstance(v, bool) and v > 0 for v in q)
            or len(q) not in (1, sys_.m)
        ):
            raise ScenarioError(f"{source}: {where}.Q = {q!r} must be a positive number or"
                                f" {sys_.m} positive numbers (one per input"
                                f" {list(sys_.input_names)})")
        names = table.get("motion_states")
        if names is not None:
            bad = [n for n in names if n not in sys_.state_names]
            if bad or not names:
                raise ScenarioError(f"{source}: {where}.motion_states = {names!r} must name"
                                    f" states of system {sys_.name!r}"
                                    f" ({', '.join(sys_.state_names)})")
    scen.cbf()
    scen.supervisor_config()
    _check_milp(scen, sys_, source)
    pos = tuple(getattr(sys_, "position_names", ()) or ())
    for i, reg in enumerate(scen.regions):
        if reg.dim != len(pos):
            key, value = {"ball": ("center", reg.center), "box": ("bounds", reg.bounds),
                          "halfplane": ("a", reg.a)}[reg.shape]
            raise ScenarioError(
                f"{source}: regions[{i}].{key} = {list(value)} has {len(value)}"
                f" entries; the plot plane of system {sys_.name!r} has {len(pos)}"
                f" ({', '.join(pos)})" + (", two bounds each" if reg.shape == "box" else "")
            )
    explicit_kind = [isinstance(r, dict) and "kind" in r for r in data.get("regions", [])]
    scen = replace(scen, regions=_drawn_regions(phi, pos, scen.regions, explicit_kind, source))
    from .stl.decompose import decompose

    try:
        # From the text, so that the error shows a caret under the offending sub-formula.
        decompose(scen.spec_text, until=scen.until)
    except STLError as exc:
        raise ScenarioError(f"{source}: [spec] text: {exc}") from exc
    scen.program_config()  # after the fragment check: the defaults read the tasks
    for name in scen.methods:
        scen.program_config(method=name, family=_family(name))
    _check_prediction_horizon(scen, "controller.horizon", source)
    return scen


def _family(name: str) -> str:
    from .control.methods import NLP_METHODS

    return NLP_METHODS[name].family


def _check_methods(table: dict, source: str) -> dict:
    """``[methods.<name>]`` tables: NLP method names, each with [controller] keys and the
    method's own rules (``deadline_fraction``, for methods with Eventually tasks in barrier
    rows: a number in [0, 1])."""
    from .control.methods import NLP_METHODS, RULE_KEYS

    out = {}
    for name, sub in table.items():
        if name not in NLP_METHODS:
            raise ScenarioError(f"{source}: unknown method [methods.{name}]; NLP methods:"
                                f" {', '.join(NLP_METHODS)}")
        if not isinstance(sub, dict):
            raise ScenarioError(f"{source}: methods.{name} must be a table of [controller]"
                                " keys")
        rules = {k: v for k, v in sub.items() if k in RULE_KEYS}
        has = NLP_METHODS[name].rule_keys()
        for key, value in rules.items():
            if key not in has:
                raise ScenarioError(
                    f"{source}: methods.{name}.{key}: method {name!r} puts no Eventually task"
                    " in barrier rows, so it has no Eventually ramp to set"
                    " (deadline_fraction is a setting of cbf_only and cbf_only_pure)")
            if (isinstance(value, bool) or not isinstance(value, _NUM)
                    or not 0.0 <= value <= 1.0):
                raise ScenarioError(f"{source}: methods.{name}.{key} = {value!r} is not a"
                                    " number in [0, 1]")
        _check_keys({k: v for k, v in sub.items() if k not in RULE_KEYS}, "controller",
                    f"methods.{name}.", source)
        out[name] = dict(sub)
    return out


def _check_step_count(scen: Scenario, source: str) -> None:
    """The run must have at most :data:`MAX_STEPS` steps (checked before anything is built)."""
    steps = scen.t_final / scen.dt
    if steps > MAX_STEPS:
        raise ScenarioError(
            f"{source}: simulation.t_final = {scen.t_final:g} with simulation.dt ="
            f" {scen.dt:g} is {steps:.3g} steps; at most {MAX_STEPS:,} are allowed"
            " (raise dt or shorten t_final)"
        )


def _check_prediction_horizon(scen: Scenario, key: str, source: str) -> None:
    """An explicit controller.horizon must not predict past the end of the run: the NLP grows
    with the horizon (horizon 400 took minutes per run) and gains nothing beyond t_final."""
    if "horizon" not in scen.controller:
        return
    n = scen.controller["horizon"]
    step_dt = scen.controller.get("step_dt", scen.dt)
    steps = int(round(scen.t_final / scen.dt))
    if n * step_dt > scen.t_final * (1 + 1e-9):
        raise ScenarioError(
            f"{source}: {key} = {n} prediction steps of {step_dt:g} s ({n * step_dt:g} s) is"
            f" longer than the run (simulation.t_final = {scen.t_final:g} s, {steps} steps)"
        )


def override(scen: Scenario, flag: str, section: str, key: str, value) -> Scenario:
    """``scen`` with ``[section] key = value`` (a command-line flag), validated exactly as the
    same key in the file would be; an error names ``flag`` in place of the file.

    Parameters
    ----------
    scen : Scenario
    flag : str
        The flag that gave the value (``--horizon``), used in error messages.
    section : {"controller", "milp"}
    key : str
    value : object
    """
    from dataclasses import replace

    _check_keys({key: value}, section, f"{section}.", flag)
    changes: dict[str, Any] = {section: {**getattr(scen, section), key: value}}
    new = replace(scen, **changes)
    as_flag = replace(new, source=flag)
    if section == "controller":
        as_flag.program_config()
        _check_prediction_horizon(as_flag, f"{section}.{key}", flag)
    elif section == "milp":
        _check_milp(as_flag, None, flag)
    return new


def _region(reg: dict, where: str, source: str) -> Region:
    """One ``[[regions]]`` table: its shape's keys are required, other shapes' keys refused."""
    shape = reg.get("shape", "ball")
    if shape not in REGION_SHAPES:
        raise ScenarioError(f"{source}: {where}shape = {shape!r} is not one of"
                            f" {', '.join(repr(k) for k in REGION_SHAPES)}")
    for key in ("name", *REGION_SHAPES[shape]):
        if key not in reg:
            raise ScenarioError(f"{source}: missing key {where}{key} (needed by shape {shape})")
    for other in {k for keys in REGION_SHAPES.values() for k in keys} - set(
            REGION_SHAPES[shape]):
        if other in reg:
            raise ScenarioError(f"{source}: {where}{other} is not used by shape {shape!r}"
                                f" (it needs {', '.join(REGION_SHAPES[shape])})")
    kind = reg.get("kind", "target")
    if kind not in REGION_KINDS:
        raise ScenarioError(f"{source}: {where}kind = {kind!r} is not one of"
                            f" {', '.join(repr(k) for k in REGION_KINDS)}")
    if shape == "ball":
        return Region(reg["name"], _numbers(reg["center"], where + "center", source),
                      _positive(reg["radius"], where + "radius", source), kind)
    if shape == "box":
        bounds = _numbers(reg["bounds"], where + "bounds", source)
        if not bounds or len(bounds) % 2 or any(lo >= hi for lo, hi in
                                                zip(bounds[::2], bounds[1::2], strict=True)):
            raise ScenarioError(f"{source}: {where}bounds = {list(bounds)} must be pairs"
                                " lower < upper, one per coordinate: [xmin, xmax, ymin, ymax]")
        return Region(reg["name"], kind=kind, shape="box", bounds=bounds)
    a = _numbers(reg["a"], where + "a", source)
    if not a or not any(a):
        raise ScenarioError(f"{source}: {where}a = {list(a)} must have a nonzero entry")
    return Region(reg["name"], kind=kind, shape="halfplane", a=a, b=float(reg["b"]))


def _drawn_regions(phi: Formula, pos: tuple[str, ...], entries: tuple[Region, ...],
                   explicit_kind: list[bool], source: str) -> tuple[Region, ...]:
    """The regions to draw: those of the spec's predicates (:func:`spec_regions`), then the
    ``[[regions]]`` entries that name none of them. An entry that names a spec region must
    agree with it (shape, centre/bounds/normal and size, to a relative tolerance); its
    ``kind``, when written, replaces the derived one."""
    derived = {r.name: r for r in spec_regions(phi, pos)}
    extra = []
    for i, (entry, has_kind) in enumerate(zip(entries, explicit_kind, strict=True)):
        spec_r = derived.get(entry.name)
        if spec_r is None:
            extra.append(entry)
            continue
        bad = region_mismatch(entry, spec_r)
        if bad is not None:
            key, given, want = bad
            raise ScenarioError(
                f"{source}: regions[{i}].{key} = {_show(given)} does not match the spec's"
                f" region {entry.name!r} ({spec_r.shape} {_geometry_text(spec_r)}, from"
                f" `{spec_r.source}`): {key} {_show(want)}; the spec gives this region, so"
                " the entry can be removed, or renamed to draw another one")
        if has_kind:
            derived[entry.name] = replace(spec_r, kind=entry.kind)
    return (*derived.values(), *extra)


def _show(value) -> str:
    if isinstance(value, tuple):
        return "[" + ", ".join(f"{v:g}" for v in value) + "]"
    return f"{value:g}" if isinstance(value, float) else repr(value)


def _geometry_text(r: Region) -> str:
    return ", ".join(f"{k} {_show(v)}" for k, v in r.geometry().items())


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
        if not isinstance(node, TEMPORAL):
            continue
        for bound in (node.a, node.b):
            try:
                whole_steps(bound, dt, "bound", ScenarioError)
            except ScenarioError:
                raise ScenarioError(
                    f"{source}: spec.text: interval [{node.a:g}, {node.b:g}] of `{node}` is not"
                    f" a whole number of steps of simulation.dt = {dt:g}"
                ) from None


def read_scenario_table(name_or_path: str | Path) -> tuple[dict, str]:
    """The raw table of a scenario (as read from TOML) and its source name, unvalidated."""
    p = Path(name_or_path)
    if p.suffix != ".toml" and not p.is_file():
        root = resources.files("stlcontrol") / "scenarios" / f"{name_or_path}.toml"
        if not root.is_file() and p.is_dir():
            raise ScenarioError(f"scenario {str(p)!r} is a directory, not a TOML file")
        if not root.is_file():
            raise ScenarioError(
                f"no scenario {str(name_or_path)!r}: not a file, and not a shipped scenario"
                f" ({', '.join(shipped_scenarios())})"
            )
        text, source = root.read_text(), f"{name_or_path}.toml"
        folder = Path(str(root)).parent
    else:
        if p.is_dir():
            raise ScenarioError(f"scenario {str(p)!r} is a directory, not a TOML file")
        if not p.is_file():
            raise ScenarioError(f"scenario file {str(p)!r} does not exist")
        from .traceio import read_text

        text, source = read_text(p, ScenarioError), str(p)
        folder = p.parent
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: not valid TOML: {exc}") from exc
    return _with_model_folder(data, folder), source


def _with_model_folder(data: dict, folder: Path) -> dict:
    """A ``kind = "python"`` [system] gets ``folder``, the absolute folder its ``model``
    module is looked up in: the scenario file's, or the file's ``folder`` key taken relative
    to it (so that a sweep's workers, which get the table, find the module too)."""
    system = data.get("system")
    if not isinstance(system, dict) or system.get("kind") != "python":
        return data
    given = system.get("folder", ".")
    if not isinstance(given, str):
        return data  # python_model names the bad value
    return {**data, "system": {**system, "folder": str((folder / given).resolve())}}


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a shipped scenario by name (``paper``) or a TOML file by path."""
    data, source = read_scenario_table(name_or_path)
    return parse_scenario(data, source)
