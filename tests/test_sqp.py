"""The SQP fast path: same outcomes as IPOPT, failures recorded, the codegen fallback.

Outcomes are measured on the simulated states (the semantics module's robustness, distances
to the obstacle centre), never taken from what a controller reported.
"""

import json
import os
import stat
from dataclasses import replace
from importlib import resources

import casadi as ca
import numpy as np
import pytest
from click.testing import CliRunner

import stlcontrol as sc
from stlcontrol.cli import main
from stlcontrol.control.codegen import (
    buffered_function,
    find_compiler,
    generated_source,
    library_path,
)
from stlcontrol.control.decomposition import DecompositionController
from stlcontrol.control.problem import StepParameters
from stlcontrol.control.program import ProgramConfig
from stlcontrol.dynamics import double_integrator, unicycle
from stlcontrol.errors import ScenarioError
from stlcontrol.scenario import load_scenario

# Two regions in order and an obstacle on the straight line from the first to the second.
SPEC = ("F[5, 12] (norm([x, y] - [4, 0]) <= 0.7) & F[15, 24] (norm([x, y] - [4, 5]) <= 0.7)"
        " & G[0, 24] (norm([x, y] - [4.3, 2.5]) >= 1)")
OBSTACLE, RADIUS = (4.3, 2.5), 1.0
DT = 0.1


def _config(solver, **sqp):
    return ProgramConfig(horizon=5, step_dt=0.2, K_v=2.0, solver=solver, sqp=sqp)


def _run(solver, system=None, t_final=24.0, x0=None, **sqp):
    system = system or double_integrator(2)
    ctrl = DecompositionController(system, SPEC, DT, _config(solver, **sqp))
    x0 = np.zeros(system.n) if x0 is None else x0
    return sc.simulate(system, ctrl, x0, t_final, DT), ctrl


def _clearance(states):
    return float(np.min(np.linalg.norm(states[:, :2] - np.asarray(OBSTACLE), axis=1)) - RADIUS)


@pytest.fixture(scope="module")
def both_runs():
    return {s: _run(s)[0] for s in ("ipopt", "sqp")}


@pytest.mark.parametrize("solver", ["ipopt", "sqp"])
def test_sqp_and_ipopt_both_satisfy_the_spec(both_runs, solver):
    res = both_runs[solver]
    phi = sc.parse(SPEC)
    trace = res.trace()
    assert sc.robustness(phi, trace, DT)[0] > 0
    assert sc.satisfied(phi, trace, DT)
    assert _clearance(res.states) >= 0  # no sample inside the obstacle, measured directly
    assert all(s.success for s in res.steps)


def test_sqp_follows_ipopt_closely(both_runs):
    """Same outcome and nearly the same path: one QP per step tracks the NLP's optimum."""
    a, b = both_runs["ipopt"].states, both_runs["sqp"].states
    length = [float(np.sum(np.linalg.norm(np.diff(s[:, :2], axis=0), axis=1))) for s in (a, b)]
    assert length[1] == pytest.approx(length[0], rel=0.05)
    assert float(np.max(np.linalg.norm(a[:, :2] - b[:, :2], axis=1))) < 0.05


def test_sqp_matches_ipopt_on_a_nonlinear_system():
    """Unicycle: relative degree 1 rows, linearised at every stage."""
    system = unicycle()
    spec = "F[0, 15] (norm([x, y] - [5, 1]) <= 0.7) & G[0, 15] (norm([x, y] - [2.5, 0.3]) >= 0.8)"
    phi = sc.parse(spec)
    for solver in ("ipopt", "sqp"):
        cfg = ProgramConfig(horizon=10, step_dt=0.3, K_v=0.5, target=0.6, solver=solver,
                            sqp={"codegen": False})  # no compile in the test run
        ctrl = DecompositionController(system, spec, DT, cfg)
        res = sc.simulate(system, ctrl, np.zeros(3), 15.0, DT)
        assert sc.satisfied(phi, res.trace(), DT), solver
        assert np.min(np.linalg.norm(res.states[:, :2] - [2.5, 0.3], axis=1)) >= 0.8, solver


def test_objective_is_the_least_squares_form_the_sqp_uses():
    """J = 1/2 |r|^2 + c'w + J_extra (the tangential term, linear in the predicted motion),
    the identity the Gauss-Newton Hessian rests on."""
    rng = np.random.default_rng(3)
    for cbf in ("hocbf", "dcbf"):
        ctrl = DecompositionController(double_integrator(2), SPEC, DT,
                                       replace(_config("ipopt"), cbf=cbf))
        prog = ctrl.program.problem
        f = ca.Function("chk", [prog.w, prog.p],
                        [prog.J, 0.5 * ca.sumsqr(prog.residuals)
                         + ca.dot(ca.DM(prog.linear_cost), prog.w) + prog.J_extra])
        for _ in range(5):
            w = rng.normal(size=prog.w.numel())
            p = rng.uniform(0, 1, size=prog.p.numel())
            j, ls = (float(v) for v in f(w, p))
            assert ls == pytest.approx(j, rel=1e-12, abs=1e-12)


def test_qp_iteration_limit_is_recorded_as_a_failure():
    res, _ = _run("sqp", t_final=3.0, qp_iter_limit=1)
    failed = [s for s in res.steps if not s.success]
    assert failed, "one DAQP iteration cannot solve the first QP: failures expected"
    assert all("iteration limit" in s.status for s in failed)
    assert all(s.solve_time_s > 0 and np.isfinite(s.slack) for s in failed)
    assert res.metrics.solver_failures == len(failed)


def test_nonfinite_qp_data_is_a_failure_not_a_silent_input():
    _, ctrl = _run("sqp", t_final=0.1)
    prob = ctrl.program.problem
    z = np.zeros((3, prob.n_c, prob.N + 1))
    out = ctrl.program.solve(StepParameters(np.array([np.nan, 0, 0, 0]), np.ones(prob.n_e),
                                            z, z[0] + 1))
    assert out.success is False
    assert "non-finite" in out.status


def test_a_failed_qp_step_outside_the_box_is_not_applied(monkeypatch):
    # DAQP cycling returned an iterate 17 times the input bound (warehouse, horizon 20 at
    # 0.1 s); the plan of a failed step must stay within the input box
    _, ctrl = _run("sqp", t_final=0.1)
    backend = ctrl.program.backend
    real = backend._daqp

    class Cycling:
        @staticmethod
        def solve(H, f, A, bu, bl, sense, **kw):
            d, fval, _, info = real.solve(H, f, A, bu, bl, sense, **kw)
            return d + 50.0, fval, -2, info  # far outside the box, flagged as cycling

    monkeypatch.setattr(backend, "_daqp", Cycling)
    prob = ctrl.program.problem
    z = np.zeros((3, prob.n_c, prob.N + 1))
    out = ctrl.program.solve(StepParameters(np.zeros(4), np.ones(prob.n_e), z, z[0] + 1))
    assert out.success is False and "cycling" in out.status
    assert np.all(np.abs(out.U) <= 1.0 + 1e-9), out.U  # double_integrator(2): |u| <= 1
    # a failed step that keeps the box is still taken (the iteration-limit test's case)
    class Inside(Cycling):
        @staticmethod
        def solve(H, f, A, bu, bl, sense, **kw):
            d, fval, _, info = real.solve(H, f, A, bu, bl, sense, **kw)
            return d, fval, -4, info

    monkeypatch.setattr(backend, "_daqp", Inside)
    inside = ctrl.program.solve(StepParameters(np.zeros(4), np.ones(prob.n_e), z, z[0] + 1))
    assert inside.success is False and "iteration limit" in inside.status
    assert np.abs(inside.U).max() > 0.5  # the QP's step was taken: the robot accelerates


def test_sqp_options_are_checked():
    with pytest.raises(ValueError, match="unknown sqp option"):
        ProgramConfig(solver="sqp", sqp={"max_iters": 2})
    with pytest.raises(ValueError, match="qp_iter_limit"):
        ProgramConfig(solver="sqp", sqp={"qp_iter_limit": 0})
    with pytest.raises(ValueError, match="solver must be one of"):
        ProgramConfig(solver="osqp")


def test_scenario_solver_key(tmp_path):
    scen = load_scenario("paper")
    assert scen.program_config(solver="sqp").solver == "sqp"
    text = (resources.files("stlcontrol") / "scenarios" / "paper.toml").read_text()
    bad = text + '\n[controller]\nsolver = "fast"\n'
    assert "\n[controller]" not in text  # the table added is the only one
    p = tmp_path / "bad.toml"
    p.write_text(bad)
    with pytest.raises(ScenarioError, match="solver"):
        load_scenario(str(p))


def test_cli_run_with_sqp(tmp_path):
    text = f"""
name = "tiny"
[system]
kind = "double_integrator"
dim = 2
[simulation]
x0 = [0, 0, 0, 0]
t_final = 24.0
dt = 0.1
[spec]
text = "{SPEC}"
[controller]
horizon = 5
step_dt = 0.2
K_v = 2.0
"""
    p = tmp_path / "s.toml"
    p.write_text(text)
    out = tmp_path / "out"
    res = CliRunner().invoke(main, ["run", str(p), "--solver", "sqp", "--no-figures",
                                    "--out", str(out)])
    assert res.exit_code == 0, res.output
    data = json.loads((out / "results.json").read_text())
    assert data["satisfied"] is True and data["solver_failures"] == 0
    states = np.genfromtxt(out / "trajectory.csv", delimiter=",", skip_header=1,
                           usecols=(1, 2))
    assert float(np.min(np.linalg.norm(states - OBSTACLE, axis=1))) >= RADIUS


def _small_function():
    x = ca.SX.sym("x", 3)
    p = ca.SX.sym("p", 2)
    return ca.Function("stl_test_fn", [x, p], [ca.vertcat(ca.sin(x) * p[0], ca.sumsqr(x) + p[1])])


def _expected(x, p):
    return np.asarray(_small_function()(x, p)).ravel()


def test_codegen_compiles_once_and_caches(tmp_path, monkeypatch):
    monkeypatch.setenv("STLCONTROL_CACHE_DIR", str(tmp_path / "cache"))
    call, (x, p), out, note = buffered_function(_small_function())
    if note.startswith("interpreted"):
        pytest.fail(f"a C compiler is on this machine but compiling failed: {note}")
    libs = list((tmp_path / "cache").glob("*.so"))
    assert len(libs) == 1
    mtime = libs[0].stat().st_mtime_ns
    x[:] = [0.1, -2.0, 3.0]
    p[:] = [2.0, 0.5]
    call()
    np.testing.assert_allclose(out, _expected(x, p), rtol=1e-14)
    buffered_function(_small_function())  # the same source: the cached library, no compile
    assert [lib.stat().st_mtime_ns for lib in (tmp_path / "cache").glob("*.so")] == [mtime]


def test_codegen_compiles_a_damaged_cache_entry_again(tmp_path):
    x = ca.SX.sym("x", 2)
    fn = ca.Function("stl_test_damaged", [x], [ca.cos(x) * 3])  # never loaded before
    compiler = find_compiler()
    assert compiler is not None, "this machine has a C compiler (gcc)"
    lib = library_path(fn, generated_source(fn), compiler, tmp_path)
    lib.write_bytes(b"not a shared library")
    call, (x_arg,), out, note = buffered_function(fn, directory=tmp_path)
    assert note.startswith("compiled"), note
    x_arg[:] = [0.5, -1.0]
    call()
    np.testing.assert_allclose(out, 3 * np.cos([0.5, -1.0]), rtol=1e-14)
    assert lib.read_bytes()[:4] == b"\x7fELF"


def test_codegen_falls_back_to_the_interpreted_function(tmp_path, monkeypatch):
    broken = tmp_path / "cc"
    broken.write_text("#!/bin/sh\necho 'no compiler here' >&2\nexit 1\n")
    broken.chmod(broken.stat().st_mode | stat.S_IEXEC)
    monkeypatch.setenv("CC", str(broken))
    monkeypatch.setenv("STLCONTROL_CACHE_DIR", str(tmp_path / "cache"))
    call, (x, p), out, note = buffered_function(_small_function())
    assert note.startswith("interpreted") and "no compiler here" in note
    x[:] = [0.3, 0.2, -1.0]
    p[:] = [-1.0, 4.0]
    call()
    np.testing.assert_allclose(out, _expected(x, p), rtol=1e-14)
    # The whole controller runs on the fallback and still meets the spec.
    res, ctrl = _run("sqp", t_final=24.0)
    assert ctrl.program.backend.codegen_note.startswith("interpreted")
    assert sc.satisfied(sc.parse(SPEC), res.trace(), DT)
    assert not any(f.suffix == ".so" for f in (tmp_path / "cache").rglob("*"))
    assert os.environ["CC"] == str(broken)
