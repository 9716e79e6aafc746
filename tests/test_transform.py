"""Exact transforms of a scenario (stlcontrol.problems.transform): on the image of any
trajectory, the transformed spec's robustness is the original's times the length factor (1
for time units, rotations and mirror images), and the transformed system moves along the
image of the original's trajectory.

The state maps here are written out independently of the module: positions ``p' = c (L (p -
center) + center)``, velocities ``(c / tau) L v``, a unicycle's heading ``theta + angle``
(``2 beta - theta`` for a mirror across the line at angle beta).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import tomllib
from importlib import resources

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from stlcontrol.dynamics import discrete_step
from stlcontrol.problems.spec_map import CoordinateMap, formula_text, map_formula
from stlcontrol.problems.toml_text import dump_toml
from stlcontrol.problems.transform import (
    ScenarioTransform,
    TransformError,
    UnsupportedKindError,
    mirror,
    reflection,
    rotate,
    rotation,
    scale_lengths,
    scale_time,
    transform,
)
from stlcontrol.scenario import load_scenario, parse_scenario, shipped_scenarios
from stlcontrol.stl import ast as A
from stlcontrol.stl.expr import BinOp, Call, Const, Neg, Var, Vector
from stlcontrol.stl.parser import parse
from stlcontrol.stl.semantics import robustness
from stlcontrol.sweeps.api import load_sweep

SHIPPED = shipped_scenarios()


@functools.cache
def shipped(name: str):
    return load_scenario(name)


# ------------------------------------------------------------------ the maps, written out

def turn(deg: float) -> np.ndarray:
    r = math.radians(deg)
    return np.array([[math.cos(r), -math.sin(r)], [math.sin(r), math.cos(r)]])


def reflect(beta_deg: float) -> np.ndarray:
    r = math.radians(2 * beta_deg)
    return np.array([[math.cos(r), math.sin(r)], [math.sin(r), -math.cos(r)]])


def image(kind: str, X: np.ndarray, c=1.0, tau=1.0, L=None, center=(0.0, 0.0),
          heading=(1.0, 0.0)) -> np.ndarray:
    """States X (samples x n) of a system of ``kind`` in the new frame."""
    L = np.eye(2) if L is None else L
    ctr = np.asarray(center, float)
    Y = np.array(X, dtype=float)
    if kind == "unicycle":
        Y[:, :2] = c * ((X[:, :2] - ctr) @ L.T + ctr)
        Y[:, 2] = heading[0] * X[:, 2] + heading[1]
        return Y
    n = X.shape[1]
    dim = n // 2 if kind == "double_integrator" else n
    Y[:, :2] = c * ((X[:, :2] - ctr) @ L.T + ctr)
    Y[:, 2:dim] = c * X[:, 2:dim]
    if kind == "double_integrator":
        Y[:, dim:dim + 2] = (c / tau) * X[:, dim:dim + 2] @ L.T
        Y[:, dim + 2:] = (c / tau) * X[:, dim + 2:]
    return Y


def random_trace(scen, seed: int) -> np.ndarray:
    """A random walk (samples x states) over the spec's layout: the predicates change sign."""
    rng = np.random.default_rng(seed)
    steps = int(round(scen.t_final / scen.dt)) + 1
    x0 = np.asarray(scen.x0, float)
    span = max(1.0, float(np.max(np.abs(x0))))
    for r in scen.regions:
        for v in (*r.center, *r.bounds):
            span = max(span, abs(v))
    walk = np.cumsum(rng.normal(0.0, 0.08 * span, (steps, len(x0))), axis=0)
    return x0 + walk


def rho(scen, X: np.ndarray) -> np.ndarray:
    names = scen.system().state_names
    return robustness(scen.formula(), {n: X[:, i] for i, n in enumerate(names)}, scen.dt,
                      until=scen.until)


def assert_same_robustness(new: np.ndarray, old: np.ndarray, factor: float = 1.0) -> None:
    """``new == factor * old`` at every sample (the same infinities; finite values to a
    relative 1e-9 of the largest)."""
    want = factor * old
    assert new.shape == want.shape
    fin = np.isfinite(want)
    assert np.array_equal(fin, np.isfinite(new))
    assert np.array_equal(new[~fin], want[~fin])
    scale = float(np.max(np.abs(want[fin]), initial=0.0)) + abs(factor)
    np.testing.assert_allclose(new[fin], want[fin], rtol=0.0, atol=1e-9 * scale)


def kind_of(scen) -> str:
    return scen.system_spec["kind"]


# ------------------------------------------------------------------ shipped specs, random traces

@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(SHIPPED), k=st.floats(-3.0, 3.0), seed=st.integers(0, 10_000))
def test_lengths_multiply_robustness(name, k, seed):
    c = 10.0 ** k
    scen = shipped(name)
    new = scale_lengths(scen, c)
    X = random_trace(scen, seed)
    assert_same_robustness(rho(new, image(kind_of(scen), X, c=c)), rho(scen, X), c)


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(SHIPPED), tau=st.sampled_from([0.1, 0.25, 2.0, 10.0]),
       seed=st.integers(0, 10_000))
def test_time_units_keep_robustness_on_the_resampled_trace(name, tau, seed):
    scen = shipped(name)
    new = scale_time(scen, tau)
    assert new.dt == pytest.approx(tau * scen.dt, rel=1e-15)
    assert new.t_final == pytest.approx(tau * scen.t_final, rel=1e-15)
    X = random_trace(scen, seed)  # sample k is at k dt, and at k (tau dt) in the new units
    assert_same_robustness(rho(new, image(kind_of(scen), X, tau=tau)), rho(scen, X))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(SHIPPED), deg=st.floats(-360.0, 360.0),
       center=st.tuples(st.floats(-20, 20), st.floats(-20, 20)), seed=st.integers(0, 10_000))
def test_rotation_keeps_robustness(name, deg, center, seed):
    scen = shipped(name)
    new = rotate(scen, deg, center, degrees=True)
    X = random_trace(scen, seed)
    Y = image(kind_of(scen), X, L=turn(deg), center=center, heading=(1.0, math.radians(deg)))
    assert_same_robustness(rho(new, Y), rho(scen, X))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(SHIPPED), axis=st.sampled_from(["x", "y", 0.3, -2.0]),
       seed=st.integers(0, 10_000))
def test_mirror_keeps_robustness(name, axis, seed):
    scen = shipped(name)
    new = mirror(scen, axis)
    beta = {"x": 0.0, "y": 90.0}.get(axis) if isinstance(axis, str) else math.degrees(axis)
    X = random_trace(scen, seed)
    Y = image(kind_of(scen), X, L=reflect(beta), heading=(-1.0, math.radians(2 * beta)))
    assert_same_robustness(rho(new, Y), rho(scen, X))


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(SHIPPED), k=st.floats(-3.0, 3.0), seed=st.integers(0, 10_000))
def test_round_trip_gives_the_original_back(name, k, seed):
    c = 10.0 ** k
    scen = shipped(name)
    back = scale_lengths(scale_lengths(scen, c), 1.0 / c)
    slow_back = scale_time(scale_time(scen, c), 1.0 / c)
    X = random_trace(scen, seed)
    for other in (back, slow_back):
        np.testing.assert_allclose(other.x0, scen.x0, rtol=1e-12, atol=1e-12)
        assert other.dt == pytest.approx(scen.dt, rel=1e-12)
        assert_same_robustness(rho(other, X), rho(scen, X))


# ------------------------------------------------------------------ any formula

SIGNALS = ("x", "y", "vx", "vy")


def exprs(depth: int):
    leaf = st.one_of(st.sampled_from(SIGNALS).map(Var),
                     st.floats(-5, 5, allow_nan=False).map(lambda v: Const(round(v, 3))))
    if depth == 0:
        return leaf
    sub = exprs(depth - 1)
    return st.one_of(
        leaf,
        st.tuples(st.sampled_from("+-*"), sub, sub).map(lambda t: BinOp(*t)),
        st.tuples(sub, st.sampled_from([2.0, -0.5, 3.0])).map(
            lambda t: BinOp("/", t[0], Const(t[1]))),
        sub.map(Neg),
        sub.map(lambda e: Call("abs", e)),
        # sqrt away from 0, where it is Lipschitz: rounding stays rounding
        sub.map(lambda e: Call("sqrt", BinOp("+", Call("abs", e), Const(1.0)))),
        st.tuples(sub, sub).map(lambda t: Call("norm", Vector(t))),
    )


def predicates():
    return st.tuples(exprs(2), st.sampled_from(["<=", ">=", "<", ">"]), exprs(1)).map(
        lambda t: A.Predicate(*t))


def windows():
    return st.tuples(st.integers(0, 5), st.integers(0, 10)).map(
        lambda ab: (ab[0] * 0.1, (ab[0] + ab[1]) * 0.1))


def formulas():
    return st.recursive(
        predicates(),
        lambda sub: st.one_of(
            sub.map(A.Not),
            st.lists(sub, min_size=2, max_size=3).map(lambda o: A.And(tuple(o))),
            st.lists(sub, min_size=2, max_size=3).map(lambda o: A.Or(tuple(o))),
            st.tuples(sub, sub).map(lambda t: A.Implies(*t)),
            st.tuples(sub, windows()).map(lambda t: A.Eventually(t[0], *t[1])),
            st.tuples(sub, windows()).map(lambda t: A.Always(t[0], *t[1])),
            st.tuples(sub, sub, windows()).map(lambda t: A.Until(t[0], t[1], *t[2])),
        ),
        max_leaves=5,
    )


def di_map(c: float, tau: float, L: np.ndarray, center) -> tuple[np.ndarray, np.ndarray]:
    """x' = M x + b of the planar double integrator."""
    M = np.zeros((4, 4))
    M[:2, :2], M[2:, 2:] = c * L, (c / tau) * L
    ctr = np.asarray(center, float)
    b = np.concatenate([c * (ctr - L @ ctr), np.zeros(2)])
    return M, b


@settings(max_examples=150, deadline=None)
@given(phi=formulas(), k=st.floats(-2, 2), tau=st.sampled_from([1.0, 0.5, 4.0]),
       deg=st.floats(-180, 180), flip=st.booleans(),
       center=st.tuples(st.floats(-3, 3), st.floats(-3, 3)), seed=st.integers(0, 1000),
       until=st.sampled_from(["standard", "paper"]))
def test_any_formula_maps_exactly(phi, k, tau, deg, flip, center, seed, until):
    c = 10.0 ** k
    L = turn(deg) @ (np.diag([1.0, -1.0]) if flip else np.eye(2))
    M, b = di_map(c, tau, L, center)
    W = np.linalg.inv(M)
    new = map_formula(phi, CoordinateMap(SIGNALS, W, -W @ b, rho=c, time=tau))
    X = np.random.default_rng(seed).normal(0.0, 3.0, (40, 4))
    Y = X @ M.T + b
    old_r = robustness(phi, dict(zip(SIGNALS, X.T, strict=True)), 0.1, until=until)
    new_r = robustness(new, dict(zip(SIGNALS, Y.T, strict=True)), 0.1 * tau, until=until)
    assert_same_robustness(new_r, old_r, c)
    # the text reads back as the same formula
    assert parse(formula_text(new), signals=set(SIGNALS)) == new


@settings(max_examples=100, deadline=None)
@given(phi=formulas())
def test_text_with_lets_reads_back_equal_with_its_labels(phi):
    labelled = A.And((A.Eventually(phi, 0.0, 1.0), A.Always(phi, 0.0, 1.0)))
    # label some sub-formulas as a parser would (one label per binding)
    named = dataclasses.replace(phi, label="inner")
    outer = dataclasses.replace(A.And((A.Eventually(named, 0.0, 1.0),
                                       A.Always(named, 0.5, 1.0))), label="outer")
    for f in (labelled, outer):
        text = formula_text(f)
        back = parse(text, signals=set(SIGNALS))
        assert back == f
        assert {n.label for n in back.walk()} == {n.label for n in f.walk()}


# ------------------------------------------------------------------ natural forms, regions

def test_natural_text_for_boxes_discs_and_speeds():
    big = scale_lengths("paper", 100.0).spec_text
    assert "let reach1 = norm([x, y] - [1000, 500]) <= 150;" in big
    assert "let avoid1 = norm([x, y] - [500, 300]) >= 250;" in big
    small = scale_lengths("stlpy-either-or", 0.01).spec_text
    assert "let goal = (x >= 0.07) & (x <= 0.08) & (y >= 0.08) & (y <= 0.09);" in small
    assert "(vx >= -0.01) & (vx <= 0.01)" in small
    quarter = rotate("stlpy-reach-avoid", 90.0, degrees=True).spec_text
    assert "let goal = (y >= 7) & (y <= 8) & (x <= -8) & (x >= -9);" in quarter


@pytest.mark.parametrize("name", SHIPPED)
def test_regions_are_the_images_of_the_original_regions(name):
    scen = shipped(name)
    c = 100.0
    new = scale_lengths(scen, c)
    assert [r.name for r in new.regions] == [r.name for r in scen.regions]
    for old, r in zip(scen.regions, new.regions, strict=True):
        assert (r.kind, r.shape) == (old.kind, old.shape)
        np.testing.assert_allclose(r.center, np.multiply(old.center, c), rtol=1e-12)
        np.testing.assert_allclose(r.bounds, np.multiply(old.bounds, c), rtol=1e-12)
        assert r.radius == pytest.approx(c * old.radius, rel=1e-12)
        if r.shape == "halfplane":
            assert r.b / np.linalg.norm(r.a) == pytest.approx(
                c * old.b / np.linalg.norm(old.a), rel=1e-12)


def test_x0_bounds_and_milp_tables_are_mapped(tmp_path):
    scen = load_scenario("paper")
    t = transform("paper", ScenarioTransform(length=0.01, label="lengths x 0.01"))
    new = t.scenario
    assert new.system_spec["u_max"] == pytest.approx(0.01)
    assert new.milp["rho_min"] == pytest.approx(0.01 * scen.milp["rho_min"])
    assert new.milp["rho_max"] == pytest.approx(0.01 * scen.milp["rho_max"])
    assert new.milp["state_bounds"] == {"x": [-0.05, 0.15], "y": [-0.05, 0.2], "vx": 0.01,
                                        "vy": 0.01}
    assert new.milp["grid_dt"] == scen.milp["grid_dt"]
    assert new.milp["time_limit"] == scen.milp["time_limit"]  # wall-clock seconds
    assert new.controller == scen.controller and new.cbf_design == scen.cbf_design
    # absolute settings of [controller] follow; the relative ones (in the problem's scales,
    # control/scales.py) and those of [cbf_design] and [supervisor] are kept
    text = (resources.files("stlcontrol") / "scenarios" / "paper.toml").read_text()
    path = tmp_path / "p.toml"
    path.write_text(text + "\n[controller]\nstep_dt = 0.2\nK_v = 3.0\nlength_scale = 1.5\n"
                    "time_scale = 1.0\n[cbf_design]\nmin_ramp = 5.0\n")
    slow = scale_time(str(path), 10.0)
    assert slow.system_spec["u_max"] == pytest.approx(0.01)  # accelerations / c^2
    assert slow.milp["grid_dt"] == 20.0
    assert slow.milp["state_bounds"]["vx"] == pytest.approx(0.1)  # velocities / c
    assert slow.controller["step_dt"] == pytest.approx(2.0)
    assert slow.controller["time_scale"] == pytest.approx(10.0)
    assert slow.controller["length_scale"] == pytest.approx(1.5)
    assert slow.controller["K_v"] == 3.0 and slow.cbf_design["min_ramp"] == 5.0
    small = scale_lengths(str(path), 0.01)
    assert small.controller["length_scale"] == pytest.approx(0.015)
    assert small.controller["time_scale"] == 1.0 and small.controller["step_dt"] == 0.2
    uni = scale_time(scale_lengths("unicycle", 10.0), 2.0)
    assert uni.system_spec["v_max"] == pytest.approx(5.0)  # 1 * 10 / 2
    assert uni.system_spec["omega_max"] == pytest.approx(0.5)  # turn rate / 2 only


def test_default_milp_box_is_written_out_when_it_changes():
    """The MILP's default box (|position| <= 100, other <= 10) is absolute: the image of it
    is written explicitly."""
    new = scale_lengths("stlpy-reach-avoid", 0.01)
    assert new.milp["state_bounds"] == {"x": 1.0, "y": 1.0, "vx": 0.1, "vy": 0.1}
    assert "state_bounds" not in scale_lengths("stlpy-reach-avoid", 1.0).milp


def test_sweep_table_is_mapped_and_valid():
    big = transform("paper", ScenarioTransform(length=100.0, label="lengths x 100"))
    vary = big.table["sweep"]["vary"]
    assert vary["x0.x"] == {"uniform": [-50.0, 50.0]}
    assert vary["uncertainty.process_noise"] == {"values": [0.0, 5.0, 10.0, 20.0]}
    slow = transform("paper", ScenarioTransform(time=10.0, label="times x 10"))
    levels = slow.table["sweep"]["vary"]["uncertainty.process_noise"]["values"]
    assert levels[1] == pytest.approx([0.005, 0.005, 0.0005, 0.0005])  # m/s / c, m/s^2 / c^2
    for t in (big, slow):
        load_sweep(t.table)  # stlcontrol sweep accepts it
    turned = transform("paper", rotation(37.0, degrees=True))
    assert "sweep" not in turned.table
    assert any("[sweep] is left out" in n for n in turned.notes)


def test_notes_say_what_is_not_exact():
    t = transform("stlpy-reach-avoid", rotation(37.0, degrees=True))
    assert any("input box" in n for n in t.notes)
    assert all(f"Not exact: {n}." in t.toml for n in t.notes)
    for exact in (rotation(90.0, degrees=True), reflection("y"),
                  ScenarioTransform(length=3.0, time=0.5, label="both")):
        assert transform("stlpy-reach-avoid", exact).notes == ()
    assert transform("unicycle", rotation(37.0, degrees=True)).notes == ()


def test_toml_text_loads_as_the_same_scenario(tmp_path):
    for name in ("paper", "unicycle", "stlpy-door-puzzle"):
        t = transform(name, rotation(37.0, (1.0, 2.0), degrees=True))
        path = tmp_path / f"{name}.toml"
        path.write_text(t.toml)
        again = load_scenario(path)
        assert again.spec_text == t.scenario.spec_text
        assert again.x0 == t.scenario.x0 and again.system_spec == t.scenario.system_spec
        assert again.formula() == t.scenario.formula()


def test_dump_toml_round_trips():
    table = {"name": 'a "quoted" \\ name', "n": 3, "f": -0.0, "big": float("inf"),
             "flag": True, "text": "line 1\nline 'two'\n",
             "t": {"list": [1.0, 2, "s"], "sub": {"k": [1, 2]}, "in": [{"a": 1}]},
             "rows": [{"name": "r", "center": [0.5, 1e-300]}],
             "sweep": {"vary": {"x0.x": {"uniform": [-1.0, 1.0]}}}}
    assert tomllib.loads(dump_toml(table, "a header\nline two")) == table


# ------------------------------------------------------------------ the dynamics

def rollout(system, x0, U, dt):
    step = discrete_step(system, dt)
    xs = [np.asarray(x0, float)]
    for u in U:
        xs.append(np.asarray(step(xs[-1], u), float).ravel())
    return np.array(xs)


SYSTEMS = {
    "double_integrator": {"kind": "double_integrator", "dim": 2, "u_max": 0.5},
    "double_integrator_3d": {"kind": "double_integrator", "dim": 3, "u_max": 0.5},
    "single_integrator": {"kind": "single_integrator", "n": 2, "u_max": 0.7},
    "unicycle": {"kind": "unicycle", "v_max": 2.0, "omega_max": 1.0},
}


def scenario_with(system: dict, x0, spec: str = "F[0, 1] (x >= 100)"):
    return parse_scenario({"system": system, "simulation": {"x0": list(x0), "t_final": 2.0,
                                                             "dt": 0.1},
                           "spec": {"text": spec}}, "<test>")


@pytest.mark.parametrize("which", list(SYSTEMS))
@pytest.mark.parametrize("case", ["length", "time", "turn", "mirror"])
def test_new_system_moves_along_the_image(which, case):
    spec = SYSTEMS[which]
    kind = spec["kind"]
    probe = scenario_with(spec, [0.0] * {"double_integrator": 2 * spec.get("dim", 2),
                                         "single_integrator": 2, "unicycle": 3}[kind])
    n, m = probe.system().n, probe.system().m
    rng = np.random.default_rng(7)
    x0 = rng.normal(size=n)
    scen = scenario_with(spec, x0)
    c, tau, L, ctr, heading = 1.0, 1.0, np.eye(2), (0.0, 0.0), (1.0, 0.0)
    if case == "length":
        c, tf = 37.0, ScenarioTransform(length=37.0, label="l")
    elif case == "time":
        tau, tf = 3.0, ScenarioTransform(time=3.0, label="t")
    elif case == "turn":
        L, ctr, heading = turn(90.0), (1.0, -2.0), (1.0, math.pi / 2)
        tf = rotation(90.0, ctr, degrees=True)
    else:
        L, heading = reflect(0.0), (-1.0, 0.0)
        tf = reflection("x")
    new = transform(scen, tf).scenario
    U = rng.uniform(-0.5, 0.5, (15, m))
    if kind == "unicycle":
        V = U * np.array([c / tau, heading[0] / tau])
    else:
        full = np.eye(m)
        full[:2, :2] = L
        V = (c / tau ** (2 if kind == "double_integrator" else 1)) * U @ full.T
    X = rollout(scen.system(), x0, U, scen.dt)
    Y = rollout(new.system(), new.x0, V, new.dt)
    np.testing.assert_allclose(Y, image(kind, X, c, tau, L, ctr, heading), rtol=1e-9,
                               atol=1e-9 * max(1.0, c))


def test_linear_system_in_time_only():
    A = [[0.0, 1.0], [-2.0, -0.3]]
    B = [[0.0], [1.0]]
    table = {"kind": "linear", "A": A, "B": B, "states": ["q", "w"], "inputs": ["f"]}
    scen = parse_scenario({"system": table, "simulation": {"x0": [1.0, 0.0], "t_final": 2.0,
                                                             "dt": 0.1},
                           "spec": {"text": "G[0, 2] (q <= 3)"}}, "<lin>")
    new = scale_time(scen, 4.0)
    U = np.random.default_rng(1).uniform(-1, 1, (20, 1))
    X = rollout(scen.system(), scen.x0, U, scen.dt)
    Y = rollout(new.system(), new.x0, U, new.dt)
    np.testing.assert_allclose(Y, X, rtol=1e-9, atol=1e-12)
    with pytest.raises(UnsupportedKindError, match="'linear'"):
        scale_lengths(scen, 2.0)
    with pytest.raises(UnsupportedKindError, match="'linear'"):
        rotate(scen, 0.5)


def test_python_model_is_refused(tmp_path):
    (tmp_path / "mymodel.py").write_text(
        "from stlcontrol.dynamics import single_integrator\n"
        "def build():\n    return single_integrator(2)\n")
    (tmp_path / "s.toml").write_text(
        '[system]\nkind = "python"\nmodel = "mymodel:build"\n'
        "[simulation]\nx0 = [0.0, 0.0]\nt_final = 1.0\ndt = 0.1\n"
        '[spec]\ntext = "F[0, 1] (x >= 1)"\n')
    with pytest.raises(UnsupportedKindError, match="'python'") as err:
        scale_time(tmp_path / "s.toml", 2.0)
    assert isinstance(err.value, ValueError)


def test_bad_arguments_are_refused():
    with pytest.raises(TransformError, match="length factor"):
        scale_lengths("paper", 0.0)
    with pytest.raises(TransformError, match="time factor"):
        scale_time("paper", float("inf"))
    with pytest.raises(TransformError, match="mirror axis 'z'"):
        mirror("paper", "z")
    one_d = scenario_with({"kind": "double_integrator", "dim": 1}, [0.0, 0.0])
    with pytest.raises(TransformError, match="needs a plane"):
        rotate(one_d, 0.3)
    scale_lengths(one_d, 2.0)  # no plane needed
    lopsided = scenario_with({"kind": "double_integrator", "dim": 2, "u_max": [1.0, 2.0]},
                             [0.0] * 4)
    with pytest.raises(TransformError, match="multiples of 90"):
        rotate(lopsided, 0.3)
    assert rotate(lopsided, 90.0, degrees=True).system_spec["u_max"] == [2.0, 1.0]
