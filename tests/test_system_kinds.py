"""Systems given in a scenario file by their matrices (kind = "linear") or by the user's own
Python function (kind = "python")."""

import textwrap

import numpy as np
import pytest
from scipy.linalg import expm

from stlcontrol.dynamics.models import continuous_from_discrete
from stlcontrol.errors import ScenarioError
from stlcontrol.runner import run_scenario
from stlcontrol.scenario import load_scenario

REST = """
[simulation]
x0 = [0, 0, 0, 0]
t_final = 4.0
dt = 0.1
[spec]
text = "F[1, 4] (norm(p - [1.2, 0.4]) <= 0.4) & G[0, 4] (y <= 0.8)"
[controller]
horizon = 8
K_v = 0.5
"""
DOUBLE = '[system]\nkind = "double_integrator"\ndim = 2\nu_max = 1.5\n'
A_C = [[0, 0, 1, 0], [0, 0, 0, 1], [0, 0, 0, 0], [0, 0, 0, 0]]
B_C = [[0, 0], [0, 0], [1, 0], [0, 1]]


def _linear(a, b, extra=""):
    return textwrap.dedent(f"""
    [system]
    kind = "linear"
    A = {a}
    B = {b}
    states = ["x", "y", "vx", "vy"]
    inputs = ["ux", "uy"]
    position = ["x", "y"]
    u_max = 1.5
    {extra}
    """)


def _load(tmp_path, system, name="s.toml"):
    p = tmp_path / name
    p.write_text(system + REST)
    return load_scenario(p)


def test_a_double_integrator_given_by_A_and_B_runs_as_the_built_in_one(tmp_path):
    ref = run_scenario(_load(tmp_path, DOUBLE, "ref.toml"))
    lin = run_scenario(_load(tmp_path, _linear(A_C, B_C), "lin.toml"))
    assert ref.metrics.satisfied
    np.testing.assert_allclose(lin.states, ref.states, rtol=0, atol=1e-8)
    np.testing.assert_allclose(lin.inputs, ref.inputs, rtol=0, atol=1e-8)


def test_a_discrete_model_with_dt_is_its_exact_continuous_model(tmp_path):
    dt = 0.1
    big = np.zeros((6, 6))
    big[:4, :4], big[:4, 4:] = A_C, B_C
    sampled = expm(big * dt)
    a_d, b_d = sampled[:4, :4].tolist(), sampled[:4, 4:].tolist()
    scen = _load(tmp_path, _linear(a_d, b_d, f"dt = {dt}"))
    a_c, b_c = scen.system().linear
    np.testing.assert_allclose(a_c, A_C, atol=1e-12)
    np.testing.assert_allclose(b_c, B_C, atol=1e-12)
    ref = run_scenario(_load(tmp_path, DOUBLE, "ref.toml"))
    np.testing.assert_allclose(run_scenario(scen).states, ref.states, atol=1e-8)


@pytest.mark.parametrize("change, message", [
    (("A = ", "A = [[1, 2]] #"), r"A has shape \(1, 2\), expected \(4, 4\)"),
    (("B = ", "B = [[1], [0], [0], [0]] #"), r"B has shape \(4, 1\), expected \(4, 2\)"),
    (("states = ", 'states = "x" #'), "states = 'x' must be an array of names"),
    (("position = ", 'position = ["x", "q"] #'), "q"),
    (("u_max = 1.5", "u_max = [1, 2, 3]"), "u_max"),
    (("u_max = 1.5", "colour = 1"), "unknown parameter 'colour' for system kind 'linear'"),
])
def test_bad_linear_systems_name_the_key(tmp_path, change, message):
    text = _linear(A_C, B_C).replace(*change)
    with pytest.raises(ScenarioError, match=message) as err:
        _load(tmp_path, text)
    assert "[system]" in str(err.value)


def test_a_discrete_model_without_a_continuous_one_is_refused():
    with pytest.raises(ValueError, match="eigenvalue -0.5, which has no real logarithm"):
        continuous_from_discrete(np.array([[-0.5]]), np.array([[1.0]]), 0.1)


BICYCLE = '''
import casadi as ca
from stlcontrol.dynamics import custom_system


def make(wheelbase=1.0, v_max=1.0, steer_rate_max=1.0):
    """A kinematic bicycle: (x, y, heading, steering angle); inputs speed, steering rate."""
    def g(s):
        return [[ca.cos(s[2]), 0], [ca.sin(s[2]), 0], [ca.tan(s[3]) / wheelbase, 0], [0, 1]]

    return custom_system("bicycle", ["x", "y", "theta", "delta"], ["v", "steer_rate"],
                         f=lambda s: [0, 0, 0, 0], g=g, u_min=[-v_max, -steer_rate_max],
                         u_max=[v_max, steer_rate_max], aliases={"p": ["x", "y"]},
                         position_names=["x", "y"])


def not_a_system():
    return 42


def broken():
    raise RuntimeError("no wheels")
'''
PY_REST = """
[simulation]
x0 = [0, 0, 0, 0]
t_final = 6.0
dt = 0.1
[spec]
text = "F[2, 6] (norm(p - [2, 0.6]) <= 0.4)"
"""


def _python(tmp_path, system, folder="models"):
    d = tmp_path / folder
    d.mkdir(exist_ok=True)
    (d / "bicycle.py").write_text(BICYCLE)
    p = tmp_path / folder / "scen.toml"
    p.write_text("[system]\nkind = \"python\"\n" + system + PY_REST)
    return p


def test_a_python_model_is_resolved_from_the_scenario_folder(tmp_path, monkeypatch):
    p = _python(tmp_path, 'model = "bicycle:make"\nwheelbase = 0.5\n')
    monkeypatch.chdir(tmp_path)  # not the scenario's folder
    scen = load_scenario(p)
    sys_ = scen.system()
    assert sys_.state_names == ("x", "y", "theta", "delta") and sys_.linear is None
    result = run_scenario(scen)
    assert result.metrics.satisfied


@pytest.mark.parametrize("system, message", [
    ('model = "bicycle"', "model = 'bicycle' must be 'module:function'"),
    ('model = "wheels:make"', "model = 'wheels:make': no file .*wheels.py"),
    ('model = "bicycle:make_it"', "bicycle.py has no function 'make_it'; its functions:"
                                  " broken, make, not_a_system"),
    ('model = "bicycle:not_a_system"', "not_a_system\\(\\) returned int, not a system"),
    ('model = "bicycle:broken"', "broken\\(\\) raised RuntimeError: no wheels"),
    ('model = "bicycle:make"\nwheels = 3', "model = 'bicycle:make': the \\[system\\] keys"
                                           " \\['wheels'\\] do not fit make"),
])
def test_python_model_errors_name_the_key_and_the_problem(tmp_path, system, message):
    with pytest.raises(ScenarioError, match=message) as err:
        load_scenario(_python(tmp_path, system))
    assert "scen.toml: [system]" in str(err.value)
