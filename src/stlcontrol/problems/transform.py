"""Exact transforms of a scenario: other length units, other time units, a rotation or a
mirror image of the position plane.

Each function takes a :class:`~stlcontrol.scenario.Scenario` (or a shipped scenario's name,
or a path) and returns the transformed Scenario; :func:`transform` also returns its TOML
text, which ``stlcontrol run file.toml`` accepts as it is::

    >>> from stlcontrol.problems.transform import scale_lengths
    >>> big = scale_lengths("stlpy-reach-avoid", 100.0)
    >>> big.x0
    (100.0, 200.0, 0.0, 0.0)

What each transform does (``c`` the factor; ``x' = M x + b`` the new state):

:func:`scale_lengths`
    Positions and their time derivatives times ``c`` (``x0``, the input bounds, the speed
    and state bounds); every predicate is rewritten so that its robustness is ``c`` times the
    original's on the image of any trajectory; ``[milp]`` ``rho_min``, ``rho_max`` and
    ``state_bounds``, the ``[[regions]]`` and the noise levels of ``[sweep]`` likewise.
    Times are unchanged.
:func:`scale_time`
    Every time times ``c`` (``dt``, ``t_final``, interval bounds, ``[milp]`` ``grid_dt``,
    ``sample_dt`` and ``mpc_horizon``, ``[controller]`` ``step_dt``); velocities divided by
    ``c``, accelerations by ``c**2``; lengths and robustness unchanged. The times of
    ``[cbf_design]`` and ``[supervisor]`` are in units of the problem's time scale
    (:mod:`stlcontrol.control.scales`), which follows the problem: they are kept.
:func:`rotate`, :func:`mirror`
    Positions and velocities turned (reflected) in the plane of the first two position
    states; a unicycle's heading shifted by the angle (reflected, and its turn rate
    negated); robustness unchanged.

Which states are lengths depends on the system kind: every state of a
``double_integrator`` and of a ``single_integrator``; ``x``, ``y`` and the speed input of a
``unicycle`` (its heading and turn rate are not). A ``linear`` system (states of unknown
units) can only be rescaled in time (``A / c``, ``B / c``, or a discrete model's ``dt``
times ``c``); ``python`` models cannot be transformed. Those raise
:class:`UnsupportedKindError`.

Exact means: the image ``x'(c t) = M x(t) + b`` of every trajectory of the original system
under input ``u`` is a trajectory of the new system under ``N u``, and ``rho(phi', x', c
t) = rho_factor * rho(phi, x, t)`` for every trajectory. Where the new scenario cannot be an
exact image it says so in :attr:`Transformed.notes` (also in its description and as TOML
comments): an input box turned by an angle that is not a multiple of 90 degrees is kept
along the axes (the problem generator's convention, :mod:`stlcontrol.problems`), a turned
``[milp]`` state box becomes its bounding box, a turned box region is not drawn, and a
``[sweep]`` that cannot be mapped is left out (``run`` ignores it).

Left unchanged on purpose: every key of ``[controller]``, ``[cbf_design]`` and
``[supervisor]`` other than ``step_dt`` (gains, weights, margins, robustness targets and the
supervisor's times are relative to the problem's own scales, which the transform carries
along), and ``[milp]`` ``time_limit``
(wall-clock seconds) and the other solver settings. ``true`` keeps robustness +1.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import STLError
from ..scenario import Scenario, parse_scenario, read_scenario_table
from ..stl.shapes import spec_regions
from .spec_map import CoordinateMap, formula_text, map_formula, nice
from .toml_text import dump_toml

__all__ = ["ScenarioTransform", "TransformError", "Transformed", "UnsupportedKindError",
           "mirror", "reflection", "rotate", "rotation", "scale_lengths", "scale_time",
           "scenario_table", "transform"]


class TransformError(STLError):
    """A transform that cannot be applied (a bad factor, angle or axis, or a scenario whose
    content it cannot map); the message names the value."""


class UnsupportedKindError(TransformError):
    """A system kind whose states' units are unknown to the transform (``python``, or
    ``linear`` for anything but a change of time units)."""


#: [system] keys each kind may have (anything else is refused: its units are unknown).
_SYSTEM_KEYS = {
    "double_integrator": {"kind", "dim", "u_max"},
    "single_integrator": {"kind", "n", "u_max", "names"},
    "unicycle": {"kind", "v_max", "v_min", "omega_max"},
    "linear": {"kind", "A", "B", "states", "inputs", "position", "u_max", "u_min", "dt",
               "name"},
}
#: Absolute times (seconds of the scenario's clock) in the tables otherwise left unchanged.
_TIME_KEYS = {"controller": ("step_dt", "time_scale"),
              "milp": ("grid_dt", "sample_dt", "mpc_horizon")}
_TOL = 1e-12


@dataclass(frozen=True)
class ScenarioTransform:
    """``p' = length * (L (p - center) + center)`` for the plane's positions, ``t' = time *
    t``; ``L`` (``linear``) is a 2 x 2 orthogonal matrix, rows first."""

    length: float = 1.0
    time: float = 1.0
    linear: tuple[tuple[float, float], tuple[float, float]] = ((1.0, 0.0), (0.0, 1.0))
    center: tuple[float, float] = (0.0, 0.0)
    #: What the transform is, for names, descriptions and messages.
    label: str = "identity"

    def __post_init__(self):
        for key in ("length", "time"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, int | float) or not (
                    math.isfinite(v) and v > 0):
                raise TransformError(f"the {key} factor must be a positive finite number,"
                                     f" got {v!r}")
        L = np.asarray(self.linear, dtype=float)
        if L.shape != (2, 2) or not np.all(np.isfinite(L)) or not np.allclose(
                L.T @ L, np.eye(2), atol=1e-9):
            raise TransformError(f"linear = {self.linear!r} must be a 2 x 2 orthogonal matrix")
        c = np.asarray(self.center, dtype=float)
        if c.shape != (2,) or not np.all(np.isfinite(c)):
            raise TransformError(f"center = {self.center!r} must be two finite numbers")

    @property
    def L(self) -> np.ndarray:
        return np.asarray(self.linear, dtype=float)

    @property
    def turns(self) -> bool:
        """Whether the plane is turned or reflected at all."""
        return not np.allclose(self.L, np.eye(2), rtol=0.0, atol=_TOL)

    def heading(self) -> tuple[float, float]:
        """``(sign, offset)`` with ``theta' = sign * theta + offset`` for a heading angle."""
        L = self.L
        angle = math.atan2(L[1, 0], L[0, 0])
        return (1.0, angle) if np.linalg.det(L) > 0 else (-1.0, angle)


@dataclass(frozen=True)
class Transformed:
    """A transformed scenario: the Scenario, its table (as :mod:`tomllib` reads it), its
    TOML text, and what is not an exact image (empty when all of it is)."""

    scenario: Scenario
    table: dict
    toml: str
    notes: tuple[str, ...] = ()


# ------------------------------------------------------------------ the system's frame

@dataclass
class _Frame:
    """The state map ``x' = M x + b``, the input map ``u' = N u``, the robustness factor and
    the new [system] table, for one system and transform."""

    names: tuple[str, ...]
    inputs: tuple[str, ...]
    M: np.ndarray
    b: np.ndarray
    N: np.ndarray
    rho: float
    system: dict
    positions: tuple[int, ...]
    notes: list[str] = field(default_factory=list)

    def coordinate_map(self, time: float) -> CoordinateMap:
        W = np.linalg.inv(self.M)
        return CoordinateMap(self.names, W, -W @ self.b, self.rho, time)

    def point(self, x) -> np.ndarray:
        return self.M @ np.asarray(x, dtype=float) + self.b


def _embed(L: np.ndarray, n: int, at: tuple[int, int]) -> np.ndarray:
    out = np.eye(n)
    out[np.ix_(at, at)] = L
    return out


def _signed_permutation(N: np.ndarray) -> bool:
    nz = np.abs(N) > _TOL * max(1.0, float(np.max(np.abs(N))))
    return bool(np.all(nz.sum(axis=0) == 1) and np.all(nz.sum(axis=1) == 1))


def _box_bounds(hi: Any, m: int, N: np.ndarray, key: str, kind: str, tf: ScenarioTransform,
                notes: list[str]) -> Any:
    """Symmetric input bounds ``|u_i| <= hi_i`` under ``u' = N u``, written like ``hi``."""
    vals = np.broadcast_to(np.asarray(hi, dtype=float), (m,)).astype(float)
    if _signed_permutation(N):
        new = np.abs(N) @ vals
    else:
        if not np.allclose(vals, vals[0]):
            raise TransformError(
                f"[system] {key} = {hi!r} of kind {kind!r}: an input box with different"
                f" bounds per axis cannot be turned but by multiples of 90 degrees ({tf.label})")
        new = vals * float(np.linalg.norm(N[:, 0]))
        notes.append(f"the input box |u_i| <= {key} stays along the axes (a box turned by"
                     " an angle that is not a multiple of 90 degrees is not a box): relative"
                     " to the layout the input set is turned back (it contains the same disc)")
    if not isinstance(hi, list):
        return nice(float(new[0]))
    return [nice(float(v)) for v in new]


def _frame(system_spec: dict, system, tf: ScenarioTransform) -> _Frame:
    kind = system_spec.get("kind")
    if kind not in _SYSTEM_KEYS or kind in ("linear",) and (tf.length != 1.0 or tf.turns):
        why = ("its states have no known units: only a change of time units applies to it"
               if kind == "linear" else "the units of its states are unknown")
        raise UnsupportedKindError(f"cannot transform ({tf.label}) a system of kind {kind!r}:"
                                   f" {why}; transformable kinds: double_integrator,"
                                   " single_integrator, unicycle (and linear in time only)")
    extra = sorted(set(system_spec) - _SYSTEM_KEYS[kind])
    if extra:
        raise UnsupportedKindError(f"cannot transform ({tf.label}) [system] key {extra[0]!r}"
                                   f" of kind {kind!r}: its units are unknown")
    names, inputs = tuple(system.state_names), tuple(system.input_names)
    n, m = len(names), len(inputs)
    c, tau, L = float(tf.length), float(tf.time), tf.L
    center = np.asarray(tf.center, dtype=float)
    shift = c * (center - L @ center)
    pos_idx = tuple(names.index(p) for p in system.position_names)
    notes: list[str] = []
    spec = dict(system_spec)

    def turned(k: int) -> np.ndarray:
        """L acting on the first two of k coordinates (the plane), the others kept."""
        if k >= 2:
            return _embed(L, k, (0, 1))
        if tf.turns:
            raise TransformError(f"cannot apply {tf.label} to kind {kind!r} with {k}"
                                 f" position state {list(system.position_names)}: it"
                                 " needs a plane (two position states)")
        return np.eye(k)

    if kind == "double_integrator":
        dim = n // 2
        Lx = turned(dim)
        M = np.zeros((n, n))
        M[:dim, :dim], M[dim:, dim:] = c * Lx, (c / tau) * Lx
        b = np.zeros(n)
        if dim >= 2:
            b[:2] = shift
        N = (c / tau**2) * Lx
        spec["u_max"] = _box_bounds(spec.get("u_max", 1.0), m, N, "u_max", kind, tf, notes)
    elif kind == "single_integrator":
        Lx = turned(n)
        M, N = c * Lx, (c / tau) * Lx
        b = np.zeros(n)
        if n >= 2:
            b[:2] = shift
        spec["u_max"] = _box_bounds(spec.get("u_max", 1.0), m, N, "u_max", kind, tf, notes)
    elif kind == "unicycle":
        sign, offset = tf.heading()
        M = np.zeros((3, 3))
        M[:2, :2], M[2, 2] = c * L, sign
        b = np.array([shift[0], shift[1], offset if tf.turns else 0.0])
        N = np.diag([c / tau, sign / tau])
        spec["v_max"] = nice(float(spec.get("v_max", 1.0)) * c / tau)
        if "v_min" in spec:
            spec["v_min"] = nice(float(spec["v_min"]) * c / tau)
        spec["omega_max"] = nice(float(spec.get("omega_max", 1.0)) / tau)
    else:  # linear, in time only: x'(tau t) = x(t)
        M, b, N = np.eye(n), np.zeros(n), np.eye(m)
        if "dt" in spec:
            spec["dt"] = nice(float(spec["dt"]) * tau)
        else:
            spec["A"] = [[nice(float(v) / tau) for v in row] for row in spec["A"]]
            spec["B"] = [[nice(float(v) / tau) for v in row] for row in spec["B"]]
    return _Frame(names, inputs, M, b, N, c, spec, pos_idx, notes)


# ------------------------------------------------------------------ tables

def _region_entry(r) -> dict:
    out: dict[str, Any] = {"name": r.name, "kind": r.kind}
    if r.shape == "ball":
        out.update(center=list(r.center), radius=r.radius)
    elif r.shape == "box":
        out.update(shape="box", bounds=list(r.bounds))
    else:
        out.update(shape="halfplane", a=list(r.a), b=r.b)
    return out


def scenario_table(scen: Scenario) -> dict:
    """The table (as :mod:`tomllib` would read it from a file) that loads to ``scen``: its
    ``[[regions]]`` are the regions the spec does not give, and those the spec gives whose
    kind differs from the one read from the spec. A ``[sweep]`` table is not part of a
    Scenario (``run`` ignores it), so it is not here."""
    data: dict[str, Any] = {"name": scen.name, "description": scen.description,
                            "system": dict(scen.system_spec),
                            "simulation": {"x0": [float(v) for v in scen.x0],
                                           "t_final": float(scen.t_final),
                                           "dt": float(scen.dt)},
                            "spec": {"text": scen.spec_text, "until": scen.until}}
    pos = tuple(getattr(scen.system(), "position_names", ()) or ())
    derived = {r.name: r for r in spec_regions(scen.formula(), pos)}
    entries = [_region_entry(r) for r in scen.regions
               if not r.source or (r.name in derived and derived[r.name].kind != r.kind)]
    if entries:
        data["regions"] = entries
    for key in ("controller", "cbf_design", "supervisor", "milp", "methods"):
        table = getattr(scen, key)
        if table:
            data[key] = _copy(table)
    return data


def _copy(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _copy(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_copy(x) for x in v]
    return v


def _times(table: dict, keys: tuple[str, ...], tau: float) -> dict:
    out = dict(table)
    for k in keys:
        if k in out:
            out[k] = nice(float(out[k]) * tau)
    return out


def _regions(entries: list, fr: _Frame, tf: ScenarioTransform, notes: list[str]) -> list:
    P = fr.M[np.ix_(fr.positions, fr.positions)]
    bp = fr.b[list(fr.positions)]
    c = tf.length
    out = []
    for e in entries:
        e = dict(e)
        shape = e.get("shape", "ball")
        if shape == "ball":
            e["center"] = [nice(v) for v in P @ np.asarray(e["center"], float) + bp]
            e["radius"] = nice(float(e["radius"]) * c)
        elif shape == "box":
            if not _signed_permutation(P):
                notes.append(f"region {e['name']!r} (a box) is not drawn: {tf.label}, it"
                             " is no longer a box")
                continue
            lo, hi = np.asarray(e["bounds"][::2], float), np.asarray(e["bounds"][1::2], float)
            a, bb = P @ lo + bp, P @ hi + bp
            e["bounds"] = [nice(v) for pair in zip(np.minimum(a, bb), np.maximum(a, bb),
                                                   strict=True) for v in pair]
        else:  # a'p <= b, p = W (p' - bp): (c a W)'p' <= c (b + a W bp)
            W = np.linalg.inv(P)
            a = np.asarray(e["a"], float)
            e["a"] = [nice(v) for v in c * (a @ W)]
            e["b"] = nice(c * (float(e["b"]) + float(a @ W @ bp)))
        out.append(e)
    return out


def _bound_entry(lo: float, hi: float) -> Any:
    if abs(lo + hi) <= _TOL * max(abs(lo), abs(hi), 1.0):
        return nice(hi)
    return [nice(lo), nice(hi)]


def _milp(table: dict, scen: Scenario, system, fr: _Frame, tf: ScenarioTransform,
          notes: list[str]) -> dict:
    from ..control.milp.reach import default_state_bounds, state_box

    out = _times(table, _TIME_KEYS["milp"], tf.time)
    for k in ("rho_min", "rho_max"):
        if k in out:
            out[k] = nice(float(out[k]) * fr.rho)
    if "input_weight" in out:
        f = np.abs(np.diag(fr.N)) if _signed_permutation(fr.N) else None
        if f is not None and np.allclose(np.abs(fr.N).sum(axis=1), f[0]) and not tf.turns:
            out["input_weight"] = nice(float(out["input_weight"]) * fr.rho / float(f[0]))
        elif float(out["input_weight"]) != 0.0:
            notes.append("[milp] input_weight is kept: the inputs change by different factors"
                         " (or turn), so no one weight keeps the objective's proportions")
    given = table.get("state_bounds")
    if given is None and not system.is_linear:
        return out  # the MILP needs a linear system; nothing to keep
    box = state_box(system, given)
    lo = fr.b + np.minimum(fr.M * box[:, 0], fr.M * box[:, 1]).sum(axis=1)
    hi = fr.b + np.maximum(fr.M * box[:, 0], fr.M * box[:, 1]).sum(axis=1)
    if not _signed_permutation(fr.M):
        notes.append(f"[milp] state_bounds: the turned state box is replaced by its bounding"
                     f" box ({tf.label})")
    default = default_state_bounds(system)
    bounds = {}
    for i, name in enumerate(fr.names):
        listed = given is not None and name in given
        if listed or not np.allclose([lo[i], hi[i]], default[i], rtol=1e-12, atol=0.0):
            bounds[name] = _bound_entry(float(lo[i]), float(hi[i]))
    if bounds:
        out["state_bounds"] = bounds
    else:
        out.pop("state_bounds", None)
    return out


def _scaled_dist(dist: dict, f: float, off: float) -> dict:
    """A [sweep.vary] distribution of ``v`` as one of ``f v + off``."""
    out = dict(dist)
    add = bool(dist.get("add", False))
    o = 0.0 if add else off
    if "uniform" in dist:
        lo, hi = (f * float(v) + o for v in dist["uniform"])
        out["uniform"] = [nice(min(lo, hi)), nice(max(lo, hi))]
    elif "normal" in dist:
        mean, std = dist["normal"]
        out["normal"] = [nice(f * float(mean) + o), nice(abs(f) * float(std))]
    elif "values" in dist:
        out["values"] = [nice(f * float(v) + o) for v in dist["values"]]
    return out


class _Skip(Exception):
    """A [sweep] entry that cannot be mapped (the table is left out)."""


def _level_value(value: Any, factors: np.ndarray) -> Any:
    """A noise level (one number for all components, or one per component) times the
    per-component ``factors``."""
    if isinstance(value, list):
        return [nice(float(v) * float(f)) for v, f in zip(value, factors, strict=True)]
    if np.allclose(factors, factors[0]):
        return nice(float(value) * float(factors[0]))
    return [nice(float(value) * float(f)) for f in factors]


def _level_dist(dist: dict, factors: np.ndarray) -> dict:
    out = dict(dist)
    if "values" in dist:
        out["values"] = [_level_value(v, factors) for v in dist["values"]]
        return out
    if not np.allclose(factors, factors[0]):
        raise _Skip("a drawn noise level is one number for every component, and the"
                    " components change by different factors")
    return _scaled_dist(dist, float(factors[0]), 0.0)


def _sweep(table: dict, fr: _Frame, tf: ScenarioTransform) -> dict:
    if not (np.count_nonzero(fr.M - np.diag(np.diag(fr.M))) == 0
            and np.count_nonzero(fr.N - np.diag(np.diag(fr.N))) == 0):
        raise _Skip(f"its x0 and noise entries are per coordinate, and {tf.label} mixes"
                    " coordinates")
    f, off, tau = np.diag(fr.M), fr.b, tf.time
    noise = {"process_noise": np.abs(f) / tau, "measurement_noise": np.abs(f),
             "input_noise": np.abs(np.diag(fr.N)), "input_gain": None}
    out = dict(table)
    vary = {}
    for name, dist in table.get("vary", {}).items():
        head, _, rest = name.partition(".")
        if name.startswith("x0["):
            i = int(name[3:-1])
        elif head == "x0":
            i = fr.names.index(rest)
        elif head == "uncertainty" and rest in noise:
            factors = noise[rest]
            vary[name] = dist if factors is None else _level_dist(dist, factors)
            continue
        elif head == "uncertainty" and rest.startswith("drag."):
            vary[name] = _scaled_dist(dist, 1.0 / tau, 0.0)
            continue
        elif head in _TIME_KEYS and rest in _TIME_KEYS[head]:
            vary[name] = _scaled_dist(dist, tau, 0.0)
            continue
        elif head in ("controller", "cbf_design"):
            vary[name] = dist
            continue
        else:
            raise _Skip(f"parameter {name!r} cannot be mapped (a let binding of the spec is"
                        " written out in the new spec)")
        vary[name] = _scaled_dist(dist, float(f[i]), float(off[i]))
    if vary:
        out["vary"] = vary
    fixed = dict(table.get("uncertainty", {}))
    for key, value in list(fixed.items()):
        if key in noise and noise[key] is not None:
            fixed[key] = _level_value(value, noise[key])
        elif key == "drag":
            fixed[key] = {s: nice(float(v) / tau) for s, v in value.items()}
    if fixed:
        out["uncertainty"] = fixed
    return out


# ------------------------------------------------------------------ the transform

def _source(source: Scenario | str | Path) -> tuple[Scenario, dict]:
    if isinstance(source, Scenario):
        return source, scenario_table(source)
    data, origin = read_scenario_table(source)
    return parse_scenario(data, origin), data


def _suffix(tf: ScenarioTransform) -> str:
    return tf.label.replace(" ", "-").replace("(", "").replace(")", "").replace(",", "")


def transform(source: Scenario | str | Path, tf: ScenarioTransform) -> Transformed:
    """The scenario ``source`` under ``tf`` (see the module docstring).

    Parameters
    ----------
    source : Scenario, str or Path
        A loaded scenario, or a shipped scenario's name or a TOML file's path (read as a table,
        so that its ``[sweep]`` is transformed too).
    tf : ScenarioTransform

    Returns
    -------
    Transformed

    Raises
    ------
    UnsupportedKindError
        For a system kind the transform cannot map (the message names it).
    TransformError
        For content it cannot map (an input box with different bounds per axis turned by
        an angle that is not a multiple of 90 degrees, a 1-D system turned).
    """
    scen, data = _source(source)
    system = scen.system()
    fr = _frame(scen.system_spec, system, tf)
    notes = fr.notes
    tau = tf.time
    cmap = fr.coordinate_map(tau)
    phi = map_formula(scen.formula(), cmap)
    text = formula_text(phi)
    out = {k: _copy(v) for k, v in data.items()}
    out["name"] = f"{scen.name}-{_suffix(tf)}"
    out["system"] = fr.system
    out["simulation"] = {"x0": [nice(v) + 0.0 for v in fr.point(scen.x0)],
                         "t_final": nice(scen.t_final * tau), "dt": nice(scen.dt * tau)}
    out["spec"] = {**data["spec"], "text": text}
    if "regions" in data:
        regions = _regions(data["regions"], fr, tf, notes)
        if regions:
            out["regions"] = regions
        else:
            out.pop("regions")
    for key in ("controller", "cbf_design", "supervisor"):
        if key in data:
            out[key] = _times(data[key], _TIME_KEYS.get(key, ()), tau)
    if "controller" in data:
        # the scales a scenario sets are absolute: a length and a time (control/scales.py)
        out["controller"] = _times(out["controller"], ("length_scale",), fr.rho)

    if "methods" in data:
        out["methods"] = {k: _times(v, _TIME_KEYS["controller"], tau)
                          for k, v in data["methods"].items()}
    if "milp" in data or system.is_linear:
        milp = _milp(data.get("milp", {}), scen, system, fr, tf, notes)
        if milp:
            out["milp"] = milp
    if "sweep" in data:
        try:
            out["sweep"] = _sweep(data["sweep"], fr, tf)
        except _Skip as why:
            del out["sweep"]
            notes.append(f"[sweep] is left out: {why}")
    head = f"{scen.name}, {tf.label}."
    lead = scen.description.rstrip() + "\n\n" if scen.description.strip() else ""
    out["description"] = (lead + f"Transformed: {tf.label}" + "".join(f"; {n}" for n in notes)
                          + ".")
    header = "\n".join([f"Made by stlcontrol.problems.transform from {head}",
                        *(f"Not exact: {n}." for n in notes)])
    toml = dump_toml(out, header)
    try:
        new = parse_scenario(tomllib.loads(toml), f"<{scen.source}: {tf.label}>")
    except STLError as exc:
        raise TransformError(f"{scen.source}: the scenario transformed by {tf.label} does not"
                             f" load: {exc}") from exc
    if new.formula() != phi:
        raise TransformError(f"{scen.source}: the transformed spec text does not read back"
                             f" as the transformed formula ({tf.label})")
    return Transformed(new, out, toml, tuple(notes))


def scale_lengths(source: Scenario | str | Path, c: float) -> Scenario:
    """``source`` with every length multiplied by ``c`` (times unchanged; module docstring).

    Robustness on the image of a trajectory is ``c`` times the original's.
    """
    return transform(source, ScenarioTransform(length=c, label=f"lengths x {c:g}")).scenario


def scale_time(source: Scenario | str | Path, c: float) -> Scenario:
    """``source`` with every time multiplied by ``c``: velocities divided by ``c``,
    accelerations by ``c**2``, lengths and robustness unchanged (module docstring)."""
    return transform(source, ScenarioTransform(time=c, label=f"times x {c:g}")).scenario


def rotate(source: Scenario | str | Path, angle: float, center=(0.0, 0.0), *,
           degrees: bool = False) -> Scenario:
    """``source`` turned counter-clockwise by ``angle`` (radians, or degrees with
    ``degrees=True``) about ``center`` in the plane of the first two position states.

    Robustness is unchanged; the input box of an integrator stays along the axes unless
    the angle is a multiple of 90 degrees (:attr:`Transformed.notes`).
    """
    return transform(source, rotation(angle, center, degrees=degrees)).scenario


def rotation(angle: float, center=(0.0, 0.0), *, degrees: bool = False) -> ScenarioTransform:
    """The :class:`ScenarioTransform` of :func:`rotate`."""
    if isinstance(angle, bool) or not isinstance(angle, int | float) or not math.isfinite(
            angle):
        raise TransformError(f"the angle must be a finite number, got {angle!r}")
    deg = float(angle) if degrees else math.degrees(angle)
    rad = math.radians(deg)
    co, si = _cos_sin(deg, rad)
    cx, cy = _center(center)
    return ScenarioTransform(linear=((co, -si), (si, co)), center=(cx, cy),
                             label=f"rotated {deg:g} deg" + _about(cx, cy))


def mirror(source: Scenario | str | Path, axis: str | float = "x", center=(0.0, 0.0)
           ) -> Scenario:
    """``source`` reflected across a line through ``center``: ``axis = "x"`` (the line along
    the first position axis: ``y -> -y``), ``"y"`` (``x -> -x``) or a number (the line's
    angle from the first axis, in radians).

    Robustness is unchanged; a unicycle's heading is reflected and its turn rate negated.
    """
    return transform(source, reflection(axis, center)).scenario


def reflection(axis: str | float = "x", center=(0.0, 0.0)) -> ScenarioTransform:
    """The :class:`ScenarioTransform` of :func:`mirror`."""
    if axis == "x":
        deg = 0.0
    elif axis == "y":
        deg = 90.0
    elif isinstance(axis, int | float) and not isinstance(axis, bool) and math.isfinite(axis):
        deg = math.degrees(axis)
    else:
        raise TransformError(f"mirror axis {axis!r} must be 'x', 'y' or an angle in radians")
    co, si = _cos_sin(2.0 * deg, math.radians(2.0 * deg))
    cx, cy = _center(center)
    name = f"axis {axis}" if isinstance(axis, str) else f"the line at {deg:g} deg"
    return ScenarioTransform(linear=((co, si), (si, -co)), center=(cx, cy),
                             label=f"mirrored across {name}" + _about(cx, cy))


def _cos_sin(deg: float, rad: float) -> tuple[float, float]:
    """cos and sin, exact at multiples of 90 degrees."""
    q, r = divmod(deg, 90.0)
    if r == 0.0:
        return [(1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)][int(q) % 4]
    return math.cos(rad), math.sin(rad)


def _center(center) -> tuple[float, float]:
    try:
        cx, cy = (float(v) for v in center)
    except (TypeError, ValueError):
        raise TransformError(f"center = {center!r} must be two numbers") from None
    return cx, cy


def _about(cx: float, cy: float) -> str:
    return "" if cx == 0.0 and cy == 0.0 else f" about ({cx:g}, {cy:g})"
