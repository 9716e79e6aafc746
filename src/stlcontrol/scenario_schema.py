"""A JSON Schema (draft 2020-12) of the scenario file format, for TOML editors.

Generated from the tables the loader checks a file with, so the two cannot drift apart:
:data:`stlcontrol.scenario._SCHEMA` (every section's keys, their types and the descriptions
its error messages use), the model functions of :data:`stlcontrol.dynamics.SYSTEMS` (the
keys of ``[system]``, one set per ``kind``, typed from their annotations), the NLP method
names of ``[methods.NAME]`` and the keys of ``[sweep]`` (:mod:`stlcontrol.sweeps.spec`).
A value the tables describe as a list of quoted words (``"'hocbf' or 'dcbf'"``) becomes an
``enum``.

The schema uses only keywords that draft 4 already has (``type``, ``properties``,
``additionalProperties``, ``required``, ``enum``, ``items``, ``anyOf``, ``oneOf``,
``minimum``, ``description``), so an editor whose validator implements an older draft
reads it the same. What a schema cannot express (a value range that depends on another key,
a formula that parses, a TOML float where an integer is needed) is still checked by the
loader only.
"""

from __future__ import annotations

import inspect
import re
from typing import Any

from .control.methods import NLP_METHODS, RULE_KEYS
from .dynamics import SYSTEMS
from .scenario import _SCHEMA, REGION_SHAPES
from .sweeps.spec import DESIGNS, DISTRIBUTIONS, FIXED_UNCERTAINTY, SWEEP_METHODS

DRAFT = "https://json-schema.org/draft/2020-12/schema"
_NUMBER: dict[str, Any] = {"type": "number"}
_WORDS = re.compile(r"'([A-Za-z_]+)'")
_ONLY_WORDS = re.compile(r"\s*'[A-Za-z_]+'(\s*(,|or)\s*'[A-Za-z_]+')*\s*\Z")


def _value(types: Any, desc: str) -> dict:
    """The schema of one key of a key table: its type check ``types`` and description."""
    if not isinstance(types, tuple):
        types = (types,)
    out: dict[str, Any]
    kinds = set(types)
    if kinds == {list, int, float}:
        out = {"anyOf": [dict(_NUMBER), {"type": "array", "items": dict(_NUMBER)}]}
    elif kinds <= {int, float} and float in kinds:
        out = dict(_NUMBER)
    elif kinds == {int}:
        out = {"type": "integer"}
    elif kinds == {str}:
        out = {"type": "string"}
        if _ONLY_WORDS.match(desc):
            out["enum"] = _WORDS.findall(desc)
    elif kinds == {list}:
        out = {"type": "array"}
        if "numbers" in desc:
            out["items"] = dict(_NUMBER)
        elif "names" in desc:
            out["items"] = {"type": "string"}
    elif kinds == {dict}:
        out = {"type": "object"}
    else:  # pragma: no cover - a new type in the tables must be mapped here
        raise TypeError(f"no JSON Schema for the key type {types!r}")
    out["description"] = desc
    return out


def _table(section: str, required: tuple[str, ...] = (), **extra: dict) -> dict:
    props = {k: _value(t, d) for k, (t, d) in _SCHEMA[section].items()}
    props.update(extra)
    out: dict[str, Any] = {"type": "object", "properties": props, "additionalProperties": False}
    if required:
        out["required"] = list(required)
    return out


def _annotation(text: str) -> dict:
    """The schema of a model parameter from its annotation (as text)."""
    parts = {p.strip() for p in str(text).split("|")} - {"None"}
    if "Sequence[Sequence[float]]" in parts:
        return {"type": "array", "items": {"type": "array", "items": dict(_NUMBER)}}
    if "Sequence[str]" in parts:
        return {"type": "array", "items": {"type": "string"}}
    if parts == {"float", "Sequence[float]"}:
        return {"anyOf": [dict(_NUMBER), {"type": "array", "items": dict(_NUMBER)}]}
    if parts == {"float"}:
        return dict(_NUMBER)
    if parts == {"int"}:
        return {"type": "integer"}
    if parts == {"str"}:
        return {"type": "string"}
    return {}


def _system() -> dict:
    """``[system]``: one branch per kind, with that model function's parameters."""
    branches = []
    for kind, factory in SYSTEMS.items():
        params = inspect.signature(factory).parameters.values()
        props: dict[str, Any] = {"kind": {"enum": [kind]}}
        required = ["kind"]
        open_ = False
        for p in params:
            if p.kind is p.VAR_KEYWORD:
                open_ = True  # kind = "python": the function's own keys
                continue
            props[p.name] = _annotation(p.annotation)
            if p.default is p.empty:
                required.append(p.name)
        if kind == "python":
            props["model"]["description"] = "'module:function' of a file in the folder"
            props["folder"]["description"] = "where the module is (default: the file's folder)"
        branches.append({"type": "object", "properties": props, "required": required,
                         "additionalProperties": open_})
    return {"type": "object", "description": "the system model, by kind",
            "properties": {"kind": {"enum": list(SYSTEMS)}}, "required": ["kind"],
            "oneOf": branches}


def _methods() -> dict:
    controller = _table("controller")
    rules = {k: {"type": "number", "minimum": 0, "maximum": 1,
                 "description": "a number in [0, 1] (cbf_only, cbf_only_pure)"}
             for k in RULE_KEYS}
    per_method = {**controller, "properties": {**controller["properties"], **rules}}
    return {"type": "object", "description": "[controller] keys per NLP method",
            "properties": {name: per_method for name in NLP_METHODS},
            "additionalProperties": False}


def _sweep() -> dict:
    distribution: dict[str, Any] = {
        "type": "object",
        "properties": {**{d: {"type": "array"} for d in DISTRIBUTIONS},
                       "add": {"type": "boolean"}},
        "additionalProperties": False,
    }
    props: dict[str, Any] = {
        "samples": {"type": "integer", "minimum": 1},
        "seed": {"type": "integer", "minimum": 0},
        "design": {"enum": list(DESIGNS)},
        "time_limit": dict(_NUMBER),
        "method": {"enum": list(SWEEP_METHODS)},
        "vary": {"type": "object", "additionalProperties": distribution,
                 "description": "parameter name = distribution"},
        "uncertainty": {"type": "object", "properties": {k: {} for k in FIXED_UNCERTAINTY},
                        "additionalProperties": False},
    }
    return {"type": "object", "description": "read by stlcontrol sweep (docs/sweeps.md)",
            "properties": props, "additionalProperties": False}


def scenario_schema() -> dict:
    """The JSON Schema of a scenario file (a dict, ready for :func:`json.dumps`)."""
    region = _table("region", ("name",))
    region["properties"]["shape"]["enum"] = list(REGION_SHAPES)
    top = {k: _value(t, d) for k, (t, d) in _SCHEMA[""].items()}
    top.update({
        "system": _system(),
        "simulation": _table("simulation", ("x0", "t_final", "dt")),
        "spec": _table("spec", ("text",)),
        "regions": {"type": "array", "items": region,
                    "description": "regions drawn on the figures"},
        "controller": _table("controller"),
        "cbf_design": _table("cbf_design"),
        "methods": _methods(),
        "milp": _table("milp"),
        "sweep": _sweep(),
    })
    return {
        "$schema": DRAFT,
        "$id": "https://stlcontrol.invalid/scenario.schema.json",
        "title": "stlcontrol scenario",
        "description": "A scenario file of stlcontrol (docs/scenarios.md).",
        "type": "object",
        "properties": top,
        "required": ["system", "simulation", "spec"],
        "additionalProperties": False,
    }
