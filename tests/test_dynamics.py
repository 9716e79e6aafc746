"""Tests of the dynamics layer: models, validation, signal environments and discretisation."""

from __future__ import annotations

import math
import pickle

import casadi as ca
import numpy as np
import pytest

from stlcontrol.dynamics import (
    SYSTEMS,
    ControlAffineSystem,
    custom_system,
    discrete_step,
    double_integrator,
    exact_zoh,
    make_system,
    rk4_step,
    single_integrator,
    unicycle,
)
from stlcontrol.dynamics.discretize import rk4_casadi
from stlcontrol.errors import DynamicsError


def _system(**overrides):
    """A valid 2-state, 1-input system with fields overridable for the error tests."""
    kw = dict(
        name="toy",
        state_names=("a", "b"),
        input_names=("w",),
        u_min=(-1.0,),
        u_max=(1.0,),
        f_fn=lambda x: [x[1], -x[0]],
        g_fn=lambda x: [[0.0], [1.0]],
    )
    kw.update(overrides)
    return ControlAffineSystem(**kw)


# ---------------------------------------------------------------------- discretisation
@pytest.mark.parametrize("dt", [0.05, 0.1, 0.7])
def test_exact_zoh_double_integrator_matches_closed_form(dt):
    sys = double_integrator()
    ad, bd = exact_zoh(*sys.linear, dt)
    rng = np.random.default_rng(1)
    for _ in range(5):
        x = rng.normal(size=4)
        u = rng.normal(size=2)
        p, v = x[:2], x[2:]
        expected = np.concatenate([p + v * dt + 0.5 * u * dt**2, v + u * dt])
        np.testing.assert_allclose(ad @ x + bd @ u, expected, rtol=1e-12, atol=1e-12)
    # The discrete model uses the exact ZOH too, symbolically and numerically.
    disc = discrete_step(sys, dt)
    assert disc.method == "zoh"
    x, u = np.array([1.0, -2.0, 0.5, 0.25]), np.array([0.3, -0.8])
    expected = np.concatenate([x[:2] + x[2:] * dt + 0.5 * u * dt**2, x[2:] + u * dt])
    np.testing.assert_allclose(disc.step(x, u), expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(disc.F(x, u).full().ravel(), expected, rtol=1e-12, atol=1e-12)


def test_exact_zoh_3d_double_integrator_and_bad_arguments():
    sys = double_integrator(dim=3)
    ad, bd = exact_zoh(*sys.linear, 0.2)
    assert ad.shape == (6, 6) and bd.shape == (6, 3)
    np.testing.assert_allclose(bd[:3], 0.5 * 0.04 * np.eye(3), atol=1e-14)
    np.testing.assert_allclose(bd[3:], 0.2 * np.eye(3), atol=1e-14)
    with pytest.raises(DynamicsError, match="-0.1"):
        exact_zoh(*sys.linear, -0.1)
    with pytest.raises(DynamicsError, match=r"square.*\(2, 3\)"):
        exact_zoh(np.zeros((2, 3)), np.zeros((2, 1)), 0.1)
    with pytest.raises(DynamicsError, match=r"\(3, 1\)"):
        exact_zoh(np.zeros((2, 2)), np.zeros((3, 1)), 0.1)


def _circle_exact(t, v=1.0, omega=1.0):
    r = v / omega
    return np.array([r * math.sin(omega * t), r * (1.0 - math.cos(omega * t)), omega * t])


def _rk4_error(sys, dt, t_final=2.0):
    steps = round(t_final / dt)
    x = np.zeros(3)
    u = np.array([1.0, 1.0])
    for _ in range(steps):
        x = rk4_step(sys, x, u, dt)
    return float(np.max(np.abs(x - _circle_exact(steps * dt))))


def test_rk4_converges_fourth_order_on_unicycle_circle():
    sys = unicycle()
    dts = [0.2, 0.1, 0.05]  # to t = 2 (not a whole lap, where the errors would cancel)
    errs = [_rk4_error(sys, dt) for dt in dts]
    assert errs[-1] < 1e-5
    for coarse, fine in zip(errs, errs[1:], strict=False):
        assert 12.0 < coarse / fine < 20.0, errs


def test_rk4_substeps_equal_smaller_steps():
    sys = unicycle()
    x, u = np.array([0.1, -0.2, 0.3]), np.array([0.7, -0.4])
    two = rk4_step(sys, rk4_step(sys, x, u, 0.05), u, 0.05)
    np.testing.assert_allclose(rk4_step(sys, x, u, 0.1, substeps=2), two, rtol=1e-14)
    assert not np.allclose(rk4_step(sys, x, u, 0.1), two, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("factory", [unicycle, double_integrator, single_integrator])
def test_casadi_function_and_numpy_step_agree(factory):
    sys = factory()
    disc = discrete_step(sys, 0.1, substeps=3) if sys.linear is None else discrete_step(sys, 0.1)
    F, step = disc  # unpacks
    assert F.size1_in(0) == sys.n and F.size1_in(1) == sys.m and F.size1_out(0) == sys.n
    rng = np.random.default_rng(7)
    for _ in range(5):
        x, u = rng.normal(size=sys.n), rng.normal(size=sys.m)
        np.testing.assert_allclose(F(x, u).full().ravel(), step(x, u), rtol=1e-12, atol=1e-14)
        # The symbolic path (SX and MX) agrees with the numeric one as well.
        for sym in (ca.SX, ca.MX):
            xs, us = sym.sym("x", sys.n), sym.sym("u", sys.m)
            g = ca.Function("g", [xs, us], [disc(xs, us)])
            np.testing.assert_allclose(g(x, u).full().ravel(), step(x, u), rtol=1e-12, atol=1e-14)


def test_nonlinear_discrete_step_matches_numeric_rk4():
    sys = unicycle()
    disc = discrete_step(sys, 0.2, substeps=2)
    assert disc.method == "rk4" and disc.Ad is None
    x, u = np.array([0.0, 1.0, 0.4]), np.array([0.8, -0.6])
    np.testing.assert_allclose(disc.step(x, u), rk4_step(sys, x, u, 0.2, 2), rtol=1e-13)
    xs, us = ca.SX.sym("x", 3), ca.SX.sym("u", 2)
    sym = ca.Function("s", [xs, us], [rk4_casadi(sys, xs, us, 0.2, 2)])
    np.testing.assert_allclose(sym(x, u).full().ravel(), disc.step(x, u), rtol=1e-13)


def test_discrete_step_method_errors():
    with pytest.raises(DynamicsError, match="unicycle"):
        discrete_step(unicycle(), 0.1, method="zoh")
    with pytest.raises(DynamicsError, match="'euler'"):
        discrete_step(unicycle(), 0.1, method="euler")
    with pytest.raises(DynamicsError, match="0"):
        discrete_step(unicycle(), 0.0)
    with pytest.raises(DynamicsError, match="substeps.*1.5"):
        discrete_step(unicycle(), 0.1, substeps=1.5)
    # RK4 on a linear system is allowed but not exact.
    di = double_integrator()
    rk = discrete_step(di, 0.5, method="rk4")
    exact = discrete_step(di, 0.5)
    x, u = np.array([0.0, 0.0, 1.0, 0.0]), np.array([1.0, 0.0])
    np.testing.assert_allclose(rk.step(x, u), exact.step(x, u), atol=1e-12)  # RK4 exact on cubics
    assert rk.method == "rk4" and exact.method == "zoh"


# ---------------------------------------------------------------------- models and shapes
@pytest.mark.parametrize(
    ("sys", "n", "m"),
    [
        (single_integrator(), 2, 2),
        (single_integrator(3), 3, 3),
        (double_integrator(), 4, 2),
        (double_integrator(dim=3), 6, 3),
        (unicycle(), 3, 2),
    ],
)
def test_f_g_shapes(sys, n, m):
    assert (sys.n, sys.m) == (n, m)
    xs = ca.SX.sym("x", n)
    assert sys.f_casadi(xs).shape == (n, 1)
    assert sys.g_casadi(xs).shape == (n, m)
    assert isinstance(sys.f_casadi(xs), ca.SX)
    xm = ca.MX.sym("x", n)
    assert isinstance(sys.g_casadi(xm), ca.MX) and sys.g_casadi(xm).shape == (n, m)
    x = np.linspace(0.1, 0.9, n)
    assert sys.xdot(x, np.ones(m)).shape == (n,)
    assert len(sys.u_min) == len(sys.u_max) == m


def test_model_names_and_dynamics():
    di = double_integrator()
    assert di.state_names == ("x", "y", "vx", "vy") and di.input_names == ("ux", "uy")
    np.testing.assert_allclose(di.xdot([1, 2, 3, 4], [5, 6]), [3, 4, 5, 6])
    assert double_integrator(dim=3).state_names == ("x", "y", "z", "vx", "vy", "vz")
    si = single_integrator(3, u_max=2.0)
    assert si.input_names == ("ux", "uy", "uz") and si.u_min == (-2.0, -2.0, -2.0)
    np.testing.assert_allclose(si.xdot([1, 2, 3], [0.5, -1, 2]), [0.5, -1, 2])
    assert single_integrator(2, names=("a", "b")).input_names == ("ua", "ub")
    uni = unicycle(v_max=2.0, omega_max=0.5)
    assert uni.linear is None
    assert uni.u_min == (-2.0, -0.5) and uni.u_max == (2.0, 0.5)
    th = 0.3
    np.testing.assert_allclose(
        uni.xdot([0, 0, th], [2.0, 0.25]), [2 * math.cos(th), 2 * math.sin(th), 0.25]
    )
    assert unicycle(v_min=0.0).u_min[0] == 0.0
    # Models pickle (module-level functions), so they can go to worker processes.
    np.testing.assert_allclose(
        pickle.loads(pickle.dumps(uni)).xdot([0, 0, th], [1, 0]), uni.xdot([0, 0, th], [1, 0])
    )


def test_custom_system_detects_linearity():
    osc = custom_system(
        "osc", ("a", "b"), ("w",), lambda x: [x[1], -x[0]], lambda x: [[0.0], [1.0]], -1.0, 1.0
    )
    assert osc.linear is not None
    np.testing.assert_allclose(osc.linear[0], [[0, 1], [-1, 0]])
    np.testing.assert_allclose(osc.linear[1], [[0], [1]])
    pend = custom_system(
        "pend",
        ("a", "b"),
        ("w",),
        lambda x: [x[1], -ca.sin(x[0])],
        lambda x: [0.0, 1.0],
        -1.0,
        1.0,
        aliases={"q": ("a",)},
    )
    assert pend.linear is None
    np.testing.assert_allclose(pend.xdot([0.5, 0.2], [0.3]), [0.2, -math.sin(0.5) + 0.3])
    affine = custom_system(
        "drift", ("a",), ("w",), lambda x: [x[0] + 1.0], lambda x: [[1.0]], -1.0, 1.0
    )
    assert affine.linear is None  # constant term: not x' = A x + B u
    forced = custom_system(
        "osc2",
        ("a", "b"),
        ("w",),
        lambda x: [x[1], -x[0]],
        lambda x: [[0.0], [1.0]],
        -1.0,
        1.0,
        linear=None,
    )
    assert forced.linear is None


def test_clip_input():
    uni = unicycle(v_max=1.0, omega_max=0.5)
    np.testing.assert_allclose(uni.clip_input([3.0, -2.0]), [1.0, -0.5])
    np.testing.assert_allclose(uni.clip_input([[0.2, 0.1], [-5, 5]]), [[0.2, 0.1], [-1, 0.5]])
    free = single_integrator(2, u_max=math.inf)
    np.testing.assert_allclose(free.clip_input([1e9, -1e9]), [1e9, -1e9])
    with pytest.raises(DynamicsError, match=r"\(3,\)"):
        uni.clip_input([1.0, 2.0, 3.0])


# ---------------------------------------------------------------------- signal environments
def test_signal_env_numpy_and_alias_components():
    di = double_integrator()
    env = di.signal_env(np.array([1.0, 2.0, 3.0, 4.0]))
    assert env["x"] == 1.0 and env["vy"] == 4.0
    assert isinstance(env["p"], list) and env["p"] == [1.0, 2.0]
    assert env["v"] == [3.0, 4.0]
    traj = np.arange(12.0).reshape(3, 4)
    env = di.signal_env(traj)
    np.testing.assert_array_equal(env["y"], [1.0, 5.0, 9.0])
    assert len(env["p"]) == 2
    np.testing.assert_array_equal(env["p"][0], traj[:, 0])
    np.testing.assert_array_equal(env["p"][1], traj[:, 1])
    env = di.signal_env([0, 0, 0, 0], u=[0.5, -0.5])
    assert env["ux"] == 0.5 and env["uy"] == -0.5
    with pytest.raises(DynamicsError, match=r"\(3,\)"):
        di.signal_env(np.zeros(3))


def test_signal_env_casadi():
    uni = unicycle()
    xs = ca.SX.sym("s", 3)
    env = uni.signal_env(xs)
    assert set(env) == {"x", "y", "theta", "p"}
    fn = ca.Function("e", [xs], [env["theta"], *env["p"]])
    out = [float(v) for v in fn([1.0, 2.0, 3.0])]
    assert out == [3.0, 1.0, 2.0]


def test_position_names_default_to_alias():
    assert double_integrator(dim=3).position_names == ("x", "y", "z")
    assert unicycle().position_names == ("x", "y")
    assert _system().position_names == ("a", "b")
    assert _system(aliases={"p": ("b",)}).position_names == ("b",)


# ---------------------------------------------------------------------- validation errors
@pytest.mark.parametrize(
    ("overrides", "pattern"),
    [
        ({"state_names": ("a", "a")}, "duplicate state name 'a'"),
        ({"input_names": ("a",)}, "'a' is both a state and an input"),
        ({"state_names": ("a", "2b")}, "'2b'"),
        ({"state_names": ()}, "state_names is empty"),
        ({"u_min": (2.0,)}, r"u_min\[0\] = 2.0 > u_max\[0\] = 1.0.*'w'"),
        ({"u_max": (1.0, 2.0)}, "u_max has 2 entries.*1 inputs"),
        ({"u_min": (float("nan"),)}, r"u_min\[0\].*nan"),
        ({"f_fn": lambda x: [x[0]]}, r"f_fn returned shape \(1, 1\), expected \(2,\)"),
        ({"g_fn": lambda x: [[1.0, 0.0], [0.0, 1.0]]}, r"g_fn returned shape \(2, 2\).*\(2, 1\)"),
        ({"f_fn": lambda x: [x[5], x[0]]}, "f_fn failed"),
        ({"g_fn": "nope"}, "g_fn must be callable.*'nope'"),
        ({"f_fn": lambda x: [x[1] * ca.SX.sym("k"), x[0]]}, "depend only on the state"),
        ({"aliases": {"p": ("a", "zz")}}, "unknown state 'zz'"),
        ({"aliases": {"a": ("a",)}}, "alias 'a' clashes"),
        ({"position_names": ("q",)}, "'q' is not a state"),
        ({"linear": (np.zeros((2, 2)), np.zeros((2, 1)))}, "linear A disagrees"),
        ({"linear": (np.eye(3), np.zeros((2, 1)))}, r"linear A has shape \(3, 3\)"),
        ({"linear": ([[0, 1], [-1, 0]], [[0], [2]])}, "linear B disagrees"),
        ({"name": ""}, "non-empty"),
    ],
)
def test_bad_definitions_raise(overrides, pattern):
    with pytest.raises(DynamicsError, match=pattern):
        _system(**overrides)


def test_good_definition_and_linear_accepted():
    sys = _system(linear=([[0, 1], [-1, 0]], [[0], [1]]))
    assert sys.linear is not None and not sys.linear[0].flags.writeable
    assert isinstance(DynamicsError("x"), ValueError)


def test_numeric_shape_errors_name_shape():
    di = double_integrator()
    with pytest.raises(DynamicsError, match=r"state has shape \(3,\)"):
        di.xdot(np.zeros(3), np.zeros(2))
    with pytest.raises(DynamicsError, match=r"input has shape \(4,\)"):
        di.xdot(np.zeros(4), np.zeros(4))
    with pytest.raises(DynamicsError, match=r"\(5, 1\)"):
        di.f_casadi(ca.SX.sym("x", 5))


def test_model_parameter_errors():
    with pytest.raises(DynamicsError, match="dim.*4"):
        double_integrator(dim=4)
    with pytest.raises(DynamicsError, match=r"u_max.*-1.0"):
        single_integrator(u_max=-1.0)
    with pytest.raises(DynamicsError, match="omega_max.*0.0"):
        unicycle(omega_max=0.0)
    with pytest.raises(DynamicsError, match="2 names"):
        single_integrator(3, names=("a", "b"))


# ---------------------------------------------------------------------- registry
def test_make_system_builds_registered_models():
    assert set(SYSTEMS) == {"single_integrator", "double_integrator", "unicycle", "linear",
                            "python"}
    sys = make_system("double_integrator", dim=3, u_max=2.0)
    assert sys.n == 6 and sys.u_max == (2.0, 2.0, 2.0)
    assert make_system("unicycle", v_max=0.5).u_max == (0.5, 1.0)


def test_make_system_errors():
    with pytest.raises(DynamicsError, match="'bicycle'.*double_integrator.*unicycle"):
        make_system("bicycle")
    with pytest.raises(DynamicsError, match="'speed'.*'unicycle'.*v_max, omega_max"):
        make_system("unicycle", speed=2.0)
    with pytest.raises(DynamicsError, match="dim.*0"):
        make_system("double_integrator", dim=0)
