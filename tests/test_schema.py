"""`stlcontrol schema`: a JSON Schema of the scenario format, from the loader's key tables."""

import json
import tomllib

import jsonschema
import pytest
from click.testing import CliRunner

from stlcontrol.cli import main
from stlcontrol.errors import ScenarioError
from stlcontrol.scenario import _SCHEMA, parse_scenario, read_scenario_table, shipped_scenarios
from stlcontrol.scenario_schema import scenario_schema
from stlcontrol.sweeps.spec import SWEEP_KEYS
from sweep_cases import TINY


@pytest.fixture(scope="module")
def validator():
    res = CliRunner().invoke(main, ["schema"])
    assert res.exit_code == 0, res.output
    schema = json.loads(res.output)
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


@pytest.mark.parametrize("name", shipped_scenarios())
def test_every_shipped_scenario_validates(validator, name):
    data, _ = read_scenario_table(name)
    assert [e.message for e in validator.iter_errors(data)] == []


def test_the_test_scenarios_validate(validator):
    assert not list(validator.iter_errors(tomllib.loads(TINY)))  # with a [sweep] table
    linear = {"system": {"kind": "linear", "A": [[0.0]], "B": [[1.0]], "states": ["x"],
                         "inputs": ["u"], "dt": 0.1},
              "simulation": {"x0": [0], "t_final": 1, "dt": 0.1}, "spec": {"text": "x"}}
    assert not list(validator.iter_errors(linear))
    python = {**linear, "system": {"kind": "python", "model": "m:f", "anything": 1}}
    assert not list(validator.iter_errors(python))


def _with(data, path, key, value):
    data = json.loads(json.dumps(data))
    table = data
    for p in path:
        table = table[p]
    table[key] = value
    return data


@pytest.mark.parametrize("path, key", [
    ((), "controler"),
    (("controller",), "horizn"),
    (("simulation",), "t_finale"),
    (("spec",), "txt"),
    (("regions", 0), "radious"),
    (("milp",), "time_limt"),
    (("system",), "dimm"),
    (("sweep",), "sample"),
    (("sweep", "vary", "x0.y"), "unifrom"),
])
def test_a_typo_key_is_rejected_by_the_schema_and_the_loader(validator, path, key):
    base = tomllib.loads(TINY)
    base["regions"] = [{"name": "goal", "center": [1.5, 0.0], "radius": 0.5}]
    base["milp"] = {"time_limit": 5.0}
    base["system"] = {"kind": "double_integrator", "dim": 2}
    base["simulation"]["x0"] = [0, 0, 0, 0]
    assert not list(validator.iter_errors(base))
    bad = _with(base, path, key, 1)
    errors = list(validator.iter_errors(bad))
    assert errors, f"{key} was accepted"
    if path and path[0] == "sweep":
        return  # the sweep table is checked by `stlcontrol sweep`, not by the loader
    with pytest.raises(ScenarioError, match=key):
        parse_scenario(bad, "typo.toml")


def test_a_bad_enum_value_and_a_missing_key_are_rejected(validator):
    base = tomllib.loads(TINY)
    assert list(validator.iter_errors(_with(base, ("controller",), "cbf", "cbff")))
    assert list(validator.iter_errors(_with(base, ("system",), "kind", "bicycle")))
    del base["simulation"]["dt"]
    assert list(validator.iter_errors(base))


def test_the_schema_lists_every_key_of_the_tables():
    schema = scenario_schema()
    props = schema["properties"]
    assert set(props) == set(_SCHEMA[""])
    for section in ("simulation", "spec", "controller", "cbf_design", "milp"):
        assert set(props[section]["properties"]) == set(_SCHEMA[section]), section
    assert set(props["regions"]["items"]["properties"]) == set(_SCHEMA["region"])
    assert set(props["sweep"]["properties"]) == set(SWEEP_KEYS)
