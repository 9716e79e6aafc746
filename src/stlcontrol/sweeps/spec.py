"""The ``[sweep]`` table of a scenario: what varies, how it is drawn, how many runs.

::

    [sweep]
    samples = 200          # runs (random design) -- the grid design runs every combination
    seed = 0               # seeds the parameter draws and every run's noise
    design = "random"      # or "grid"
    time_limit = 120.0     # seconds per run; a run past it is a row with its error
    method = "decomposition"

    [sweep.uncertainty]    # fixed uncertainty of every run (keys of sim.uncertainty)
    process_noise_kind = "gaussian"

    [sweep.vary]           # parameter name = distribution
    "x0.x" = {uniform = [-0.5, 0.5]}
    "uncertainty.process_noise" = {values = [0.0, 0.05, 0.1]}

Parameter names: ``x0.<state>`` (or ``x0[i]``), ``spec.<name>`` (the value of a
``let <name> = ...;`` binding of the spec text: a number or an array of numbers),
``controller.<key>`` and ``cbf_design.<key>`` (any key of those tables),
``uncertainty.<field>`` (``process_noise``, ``input_noise``, ``measurement_noise``,
``input_gain``) and ``uncertainty.drag.<state>``. Distributions: ``{uniform = [lo, hi]}``,
``{normal = [mean, std]}``, ``{values = [...]}`` (a random design draws one of them
uniformly; the grid design takes every one), and ``add = true`` to add the draw to the
scenario's own value (x0 entries, controller keys) instead of replacing it.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ScenarioError

DESIGNS = ("random", "grid")
DISTRIBUTIONS = ("uniform", "normal", "values")
UNCERTAINTY_FIELDS = ("process_noise", "input_noise", "measurement_noise", "input_gain")
FIXED_UNCERTAINTY = (*UNCERTAINTY_FIELDS, "process_noise_kind", "drag")
_NUM = (int, float)
#: The keys of [sweep] (the scenario schema, stlcontrol.scenario_schema, reads them too).
SWEEP_KEYS = ("samples", "seed", "design", "time_limit", "method", "vary", "uncertainty")
_KEYS = set(SWEEP_KEYS)
#: The methods a sweep may run.
SWEEP_METHODS = ("decomposition", "cbf_only", "robustness")


def _is_num(v: Any) -> bool:
    return isinstance(v, _NUM) and not isinstance(v, bool) and math.isfinite(v)


@dataclass(frozen=True)
class Parameter:
    """One swept quantity: its name, distribution and arguments."""

    name: str
    distribution: str
    args: tuple
    add: bool = False

    def draw(self, rng: np.random.Generator):
        if self.distribution == "uniform":
            return float(rng.uniform(*self.args))
        if self.distribution == "normal":
            return float(rng.normal(*self.args))
        return self.args[int(rng.integers(len(self.args)))]


@dataclass(frozen=True)
class SweepSpec:
    """A validated ``[sweep]`` table (see the module docstring)."""

    samples: int = 100
    seed: int = 0
    design: str = "random"
    time_limit: float = 300.0
    method: str = "decomposition"
    parameters: tuple[Parameter, ...] = ()
    uncertainty: tuple[tuple[str, Any], ...] = ()
    #: A team scenario's sweep (:mod:`.team_spec`): its runs are team runs.
    team: bool = False

    def draws(self, samples: int | None = None, seed: int | None = None) -> list[dict]:
        """Parameter values of every run, in order. Run i's values depend only on the seed
        and i (a longer sweep with the same seed starts with the same runs)."""
        seed = self.seed if seed is None else seed
        if self.design == "grid":
            grids = [p.args for p in self.parameters]
            combos = [dict(zip([p.name for p in self.parameters], c, strict=True))
                      for c in _product(grids)]
            return combos if samples is None else combos[:samples]
        n = self.samples if samples is None else samples
        out = []
        for i in range(n):
            rng = np.random.default_rng([seed, i])
            out.append({p.name: p.draw(rng) for p in self.parameters})
        return out


#: A normal distribution is checked at its mean and this many standard deviations either
#: side: a draw outside the key's range would be an error row, counted as a failure.
NORMAL_CHECK_STDS = 3.0


def candidates(p: Parameter) -> list[tuple[Any, str]]:
    """Values that stand for a distribution when the sweep's values are checked, each with
    a note for the error message: every listed value; both ends and the middle of a uniform
    range (the middle is not an integer where the ends are, which an integer key refuses);
    the mean of a normal and 3 standard deviations either side of it."""
    if p.distribution == "values":
        return [(v, "") for v in p.args]
    if p.distribution == "uniform":
        lo, hi = p.args
        return [(lo, ""), (hi, ""), (0.5 * (lo + hi), "")]
    mean, std = p.args
    k = NORMAL_CHECK_STDS

    def note(sign: str) -> str:
        return (f" (the normal's mean {sign} {k:g} std: a draw this far out would be an error"
                " row; use a uniform range or a smaller std)")

    return [(mean, ""), (mean - k * std, note("-")), (mean + k * std, note("+"))]


def _product(lists):
    if not lists:
        return [()]
    rest = _product(lists[1:])
    return [(v, *r) for v in lists[0] for r in rest]


def run_settings(table: dict, bad) -> tuple[int, int, str, float]:
    """``samples``, ``seed``, ``design`` and ``time_limit`` of a ``[sweep]`` table, checked
    (single-agent and team sweeps alike); ``bad(key, value, what)`` raises."""
    samples = table.get("samples", 100)
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        bad("samples", samples, "must be a positive integer")
    seed = table.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        bad("seed", seed, "must be an integer >= 0")
    design = table.get("design", "random")
    if design not in DESIGNS:
        bad("design", design, f"is not one of {DESIGNS}")
    limit = table.get("time_limit", 300.0)
    if not _is_num(limit) or limit <= 0:
        bad("time_limit", limit, "must be a positive number of seconds")
    return int(samples), int(seed), str(design), float(limit)


def parse_sweep(table: dict, source: str, state_names, controller_keys,
                cbf_keys, spec_text: str) -> SweepSpec:
    """Validate a ``[sweep]`` table key by key (errors name ``sweep.<key>`` and the file)."""
    def bad(key, value, what):
        raise ScenarioError(f"{source}: sweep.{key} = {value!r} {what}")

    if not isinstance(table, dict):
        raise ScenarioError(f"{source}: [sweep] must be a table")
    for key in table:
        if key not in _KEYS:
            raise ScenarioError(f"{source}: unknown key sweep.{key!r}; known keys: "
                                f"{', '.join(sorted(_KEYS))}")
    samples, seed, design, limit = run_settings(table, bad)
    method = table.get("method", "decomposition")
    if method not in SWEEP_METHODS:
        bad("method", method, "is not 'decomposition', 'cbf_only' or 'robustness'")
    vary = table.get("vary", {})
    if not isinstance(vary, dict):
        bad("vary", vary, "must be a table of parameter = distribution")
    params = []
    lets = set(re.findall(r"\blet\s+([A-Za-z_]\w*)\s*=", mask_comments(spec_text)))
    x0_entries: dict[int, str] = {}
    for name, dist in vary.items():
        _check_name(name, source, state_names, controller_keys, cbf_keys, lets)
        params.append(_parse_distribution(name, dist, source, design))
        entry = _x0_entry(name, state_names)
        if entry is not None:
            if entry in x0_entries:  # x0.y and x0[1]: one would overwrite the other
                raise ScenarioError(f"{source}: sweep.vary keys {x0_entries[entry]!r} and"
                                    f" {name!r} both set x0 entry {entry}"
                                    f" ({state_names[entry]}); keep one")
            x0_entries[entry] = name
    fixed = table.get("uncertainty", {})
    if not isinstance(fixed, dict):
        bad("uncertainty", fixed, "must be a table")
    for key, value in fixed.items():
        if key not in FIXED_UNCERTAINTY:
            raise ScenarioError(f"{source}: unknown key sweep.uncertainty.{key!r}; known keys:"
                                f" {', '.join(FIXED_UNCERTAINTY)}")
        _check_fixed(key, value, source, state_names)
    return SweepSpec(int(samples), int(seed), design, float(limit), method, tuple(params),
                     tuple(sorted(fixed.items())))


def _x0_entry(name: str, state_names: tuple[str, ...]) -> int | None:
    """The index of the x0 entry a checked ``sweep.vary`` name sets (None: not an x0)."""
    m = re.fullmatch(r"x0\[(\d+)\]", name)
    if m:
        return int(m.group(1))
    head, _, rest = name.partition(".")
    return state_names.index(rest) if head == "x0" else None


def _check_fixed(key: str, value, source: str, state_names: tuple[str, ...]) -> None:
    """The shape of one ``[sweep.uncertainty]`` value (its range is checked by
    ``Uncertainty`` itself when the values are tried, under the name of this key)."""
    where = f"{source}: sweep.uncertainty.{key} = {value!r}"
    if key == "drag":
        if not isinstance(value, dict):
            raise ScenarioError(f"{where}: must be a table of state = damping rate, e.g."
                                f" {{ {state_names[0]} = 0.1 }}")
        for state, rate in value.items():
            if state not in state_names:
                raise ScenarioError(f"{where}: unknown state {state!r}; states:"
                                    f" {', '.join(state_names)}")
            if not _is_num(rate):
                raise ScenarioError(f"{where}: the rate of {state!r} must be a number")
    elif key == "process_noise_kind":
        if not isinstance(value, str):
            raise ScenarioError(f"{where}: must be a string")
    elif not (_is_num(value) or (isinstance(value, list) and value
                                 and all(_is_num(v) for v in value))):
        raise ScenarioError(f"{where}: must be a number or an array of numbers")


def mask_comments(text: str) -> str:
    """``text`` with every comment (``#`` to the end of the line, as in grammar.lark)
    replaced by spaces of the same length: a search in it finds only code, at the same
    offsets as in ``text`` (a commented-out ``let c = ...;`` must not be the one a sweep
    varies)."""
    return re.sub(r"#[^\n]*", lambda m: " " * len(m.group(0)), text)


def _check_name(name, source, state_names, controller_keys, cbf_keys, lets) -> None:
    head, _, rest = name.partition(".")
    ok = False
    if head == "x0" and rest in state_names:
        ok = True
    m = re.fullmatch(r"x0\[(\d+)\]", name)
    if m and int(m.group(1)) < len(state_names):
        ok = True
    if head == "spec" and rest in lets:
        ok = True
    if head == "controller" and rest in controller_keys:
        ok = True
    if head == "cbf_design" and rest in cbf_keys:
        ok = True
    if head == "uncertainty" and (rest in UNCERTAINTY_FIELDS or (
            rest.startswith("drag.") and rest[5:] in state_names)):
        ok = True
    if not ok:
        hint = {
            "x0": f"states: {', '.join(state_names)}",
            "spec": f"let bindings of the spec text: {', '.join(sorted(lets)) or 'none'}",
            "controller": f"keys: {', '.join(sorted(controller_keys))}",
            "cbf_design": f"keys: {', '.join(sorted(cbf_keys))}",
            "uncertainty": f"fields: {', '.join(UNCERTAINTY_FIELDS)}, drag.<state>",
        }.get(head, "names start with x0., spec., controller., cbf_design. or uncertainty.")
        raise ScenarioError(f"{source}: sweep.vary key {name!r} names nothing that can vary"
                            f" ({hint})")


#: The parameter names ``add = true`` applies to (single-agent scenarios).
ADDABLE = ("x0.", "x0[", "controller.", "cbf_design.")


def _parse_distribution(name, dist, source, design, addable: tuple[str, ...] = ADDABLE,
                        add_note: str = "x0, controller and cbf_design values only (a spec"
                                        " binding or a noise level is set, not added)"
                        ) -> Parameter:
    where = f"{source}: sweep.vary.{name!r}"
    if not isinstance(dist, dict):
        raise ScenarioError(f"{where} = {dist!r} must be a table such as "
                            "{uniform = [lo, hi]} or {values = [...]}")
    add = dist.get("add", False)
    if not isinstance(add, bool):
        raise ScenarioError(f"{where}: add = {add!r} must be true or false")
    kinds = [k for k in dist if k != "add"]
    if len(kinds) != 1 or kinds[0] not in DISTRIBUTIONS:
        raise ScenarioError(f"{where} = {dist!r} needs exactly one of {', '.join(DISTRIBUTIONS)}"
                            " (and optionally add = true)")
    if add and not name.startswith(addable):
        raise ScenarioError(f"{where}: add = true applies to {add_note}")
    kind = kinds[0]
    args = dist[kind]
    if not isinstance(args, list):
        raise ScenarioError(f"{where}: {kind} = {args!r} must be an array")
    if kind in ("uniform", "normal"):
        if design == "grid":
            raise ScenarioError(f"{where}: the grid design needs values = [...], not {kind}")
        if len(args) != 2 or not all(_is_num(a) for a in args):
            raise ScenarioError(f"{where}: {kind} = {args!r} must be two numbers")
        if kind == "uniform" and not args[0] < args[1]:
            raise ScenarioError(f"{where}: uniform = {args!r} needs lo < hi")
        if kind == "normal" and not args[1] > 0:
            raise ScenarioError(f"{where}: normal = {args!r} needs a positive std")
        return Parameter(name, kind, tuple(float(a) for a in args), add)
    if not args:
        raise ScenarioError(f"{where}: values = [] is empty")
    for a in args:
        if not (_is_num(a) or isinstance(a, str) or (
                isinstance(a, list) and all(_is_num(v) for v in a))):
            raise ScenarioError(f"{where}: value {a!r} must be a number, a string or an array"
                                " of numbers")
    return Parameter(name, "values", tuple(tuple(a) if isinstance(a, list) else a
                                           for a in args), add)
