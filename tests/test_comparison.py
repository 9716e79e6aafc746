"""The comparison's claims, checked on a small shared scenario, and every method value run on
the same reference scenarios (one table-driven test).

Everything is measured on the simulated states (distances to the obstacle centre, the
semantics module's robustness and task times), never taken from what a controller reported.
"""

import json
from types import SimpleNamespace

import numpy as np
import pytest
from click.testing import CliRunner

import stlcontrol as sc
from stlcontrol.cli import main
from stlcontrol.control.controller import StepController
from stlcontrol.control.methods import (
    CBF_ONLY,
    DECOMPOSITION,
    NLP_METHODS,
    PRESETS,
    ROBUSTNESS,
    Method,
)
from stlcontrol.control.program import ProgramConfig
from stlcontrol.dynamics import double_integrator
from stlcontrol.errors import ControllerError, ScenarioError
from stlcontrol.report.tables import settings_differences, table_rows
from stlcontrol.runner import build_controller, run_scenario
from stlcontrol.scenario import load_scenario, parse_scenario

OBSTACLE = ((4.3, 3.0), 1.0)

#: Two sequential reach tasks and an obstacle between them (double integrator, 20 s).
#: The obstacle sits 0.3 m off the straight line from the first region to the second.
TWO_REACH = {
    "name": "two_reach_one_obstacle",
    "system": {"kind": "double_integrator", "dim": 2, "u_max": 1.0},
    "simulation": {"x0": [0.0, 0.0, 0.0, 0.0], "t_final": 20.0, "dt": 0.1},
    "spec": {"text": "let p = [x, y];\n"
             "F[5, 10] (norm(p - [4, 0]) <= 0.6) & F[14, 20] (norm(p - [4, 6]) <= 0.6) & "
             "G[0, 20] (norm(p - [4.3, 3]) >= 1)"},
    # no [controller] table: every NLP method runs on the problem-derived defaults
    # (control/defaults.py), shared
    "milp": {"grid_dt": 1.0, "sides": 8, "time_limit": 30.0},
}

#: Reach-avoid written with Until (rewritten soundly to G[0, 20] avoid & F[8, 20] reach).
UNTIL = {
    "name": "until",
    "system": {"kind": "double_integrator", "dim": 2, "u_max": 1.0},
    "simulation": {"x0": [0.0, 0.0, 0.0, 0.0], "t_final": 20.0, "dt": 0.1},
    "spec": {"text": "let p = [x, y];\n"
                     "(norm(p - [3, 1.2]) >= 1) U[8, 20] (norm(p - [6, 2]) <= 1)"},
    "milp": {"grid_dt": 1.0, "sides": 8, "time_limit": 30.0},
}
UNTIL_OBSTACLE = ((3.0, 1.2), 1.0)

REFERENCE = {"two_reach": (TWO_REACH, OBSTACLE), "until": (UNTIL, UNTIL_OBSTACLE)}

_RUNS: dict = {}


def _run(scenario_key: str, method: str):
    """One closed-loop run per (scenario, method), shared by the tests of this module."""
    key = (scenario_key, method)
    if key not in _RUNS:
        table, _ = REFERENCE[scenario_key]
        _RUNS[key] = run_scenario(parse_scenario(table, "<test>"), method)
    return _RUNS[key]


def _clearance(res, obstacle) -> float:
    """Clearance while the obstacle is a barrier: up to an exact Until's release (its
    obstacle is the Until's left operand, free once the right one is met)."""
    center, radius = obstacle
    released = [k for k, s in enumerate(res.steps)
                if any("released" in e for e in getattr(s, "events", ()))]
    states = res.states[: released[0] + 1] if released else res.states
    return float(np.min(np.linalg.norm(states[:, :2] - np.asarray(center), axis=1))
                 - radius)


def _task_times(res, table) -> dict:
    """When each Eventually task was met, by the semantics on the states: the first sample
    inside [a, b] at which the task's conjunction has rho >= 0."""
    dec = sc.decompose(parse_scenario(table, "<test>").formula())
    out = {}
    for task in dec.eventually:
        rho = sc.robustness(task.psi, res.trace(), res.dt)
        lo, hi = int(round(task.a / res.dt)), int(round(task.b / res.dt))
        hits = np.flatnonzero(rho[lo:hi + 1] >= 0)
        out[task.name] = None if hits.size == 0 else float(res.times[lo + hits[0]])
    return out


# -- the claims (shared settings) ----------------------------------------------------------

def test_decomposition_and_cbf_only_both_meet_each_task_in_its_window():
    """Measured on TWO_REACH with shared settings and CBF-only's default ramp
    (deadline_fraction = 0: the region by the window's opening): both methods meet F1 at
    5.0 s, the window's first sample, and F2 (window [14, 20]) at 14.0 s, and both satisfy
    the whole spec with every sample outside the obstacle. Task times are no advantage of
    the decomposition under fair settings (on `paper` CBF-only meets R3 earlier,
    docs/method.md)."""
    dec, cbf = _run("two_reach", "decomposition"), _run("two_reach", "cbf_only")
    t_dec, t_cbf = _task_times(dec, TWO_REACH), _task_times(cbf, TWO_REACH)
    assert set(t_dec) == set(t_cbf) == {"F1", "F2"}
    assert t_dec["F1"] == t_cbf["F1"] == 5.0
    assert t_cbf["F2"] == 14.0 and 14.0 <= t_dec["F2"] <= 20.0
    phi = parse_scenario(TWO_REACH, "<test>").formula()
    for res in (dec, cbf):
        assert sc.satisfied(phi, res.trace(), res.dt)
        assert _clearance(res, OBSTACLE) >= 0


def test_decomposition_keeps_a_larger_robustness_margin_on_two_reach():
    """The one measurable advantage of the decomposition on TWO_REACH under fair settings:
    rho(phi) at t = 0 (semantics module, on the states) is 0.186 against 0.091 for CBF-only,
    whose rows pull each region in only as far as the margin. This is this scenario's
    measurement, not a property of the method: on `paper` CBF-only's rho is the larger
    (docs/method.md)."""
    phi = parse_scenario(TWO_REACH, "<test>").formula()
    runs = {m: _run("two_reach", m) for m in ("decomposition", "cbf_only")}
    rho = {m: float(sc.robustness(phi, r.trace(), r.dt)[0]) for m, r in runs.items()}
    assert rho["decomposition"] > 1.5 * rho["cbf_only"] > 0, rho


def test_cbf_only_default_ramp_is_its_best_showing():
    """The default deadline_fraction 0 is CBF-only's strongest setting: with 0.5 (the value
    before) it meets each task later (6.3/15.8 s against 5.0/14.0 s) with a smaller
    robustness; the scenario key sets it and the settings list shows it."""
    late = run_scenario(parse_scenario(
        {**TWO_REACH, "methods": {"cbf_only": {"deadline_fraction": 0.5}}}, "<test>"),
        "cbf_only")
    best = _run("two_reach", "cbf_only")
    assert late.settings["deadline_fraction"] == 0.5 and best.settings["deadline_fraction"] == 0
    t_late, t_best = _task_times(late, TWO_REACH), _task_times(best, TWO_REACH)
    for name in t_best:
        assert t_best[name] < t_late[name], name
    phi = parse_scenario(TWO_REACH, "<test>").formula()
    assert sc.satisfied(phi, late.trace(), late.dt)
    assert sc.robustness(phi, best.trace(), best.dt)[0] > sc.robustness(phi, late.trace(),
                                                                         late.dt)[0]


def test_robustness_objective_violates_the_always_task_the_others_keep():
    """The obstacle lies 0.3 m off the straight line between the two regions. The robustness
    method puts the obstacle's predicate into the same smooth minimum as the reach tasks and
    pulls that minimum up with a one-sided potential: while the robot is far from the next
    region, the reach term is the smaller one and decides the gradient, so the obstacle term
    only acts once the robot is inside the disc, too late for a double integrator moving at
    speed. Measured: it cuts through the disc (13 samples, clearance -0.74) while meeting
    both reach tasks; the decomposition and CBF-only enforce the obstacle by CBF rows and
    keep out of it (clearance >= 0 at every sample)."""
    rob = _run("two_reach", "robustness")
    assert _clearance(rob, OBSTACLE) < 0
    assert all(t is not None for t in _task_times(rob, TWO_REACH).values())
    phi = parse_scenario(TWO_REACH, "<test>").formula()
    assert not sc.satisfied(phi, rob.trace(), rob.dt)
    for method in ("decomposition", "cbf_only"):
        assert _clearance(_run("two_reach", method), OBSTACLE) >= 0, method


def test_methods_run_with_the_same_settings_except_the_task_assignment():
    runs = {m: _run("two_reach", m) for m in ("decomposition", "cbf_only", "robustness")}
    assignment = {"objective", "barrier", "deadline_fraction"}
    ref = runs["decomposition"].settings
    assert ref["K_v"] == 5.0  # the default rule's K_F / 2, shared by every method
    for name, res in runs.items():
        s = res.settings
        differing = {k for k in set(ref) | set(s) if s.get(k) != ref.get(k)}
        assert differing <= assignment, (name, differing)
    lines = settings_differences(runs)
    assert any(line.startswith("robustness:") and "no CBF rows" in line for line in lines)
    assert not any("K_v" in line for line in lines[1:])


# -- one table-driven test over every method value ----------------------------------------

@pytest.mark.parametrize("scenario_key", sorted(REFERENCE))
@pytest.mark.parametrize("method", [*NLP_METHODS, "milp"])
def test_every_method_value_on_the_reference_scenarios(method, scenario_key):
    """Every named method runs the same reference scenarios; what each must show follows
    from its definition, measured on the states:

    * inputs within their bounds, one step record per control step;
    * a method with Always tasks in barrier rows keeps out of the obstacle whenever no slack
      was used (the CBF rows then held exactly);
    * the supervisor's record of when a task was met is the semantics' task time;
    * the MILP's replay passes through its planned grid states and its plan satisfies the
      polygon spec at the grid times.
    """
    table, obstacle = REFERENCE[scenario_key]
    res = _run(scenario_key, method)
    scen = parse_scenario(table, "<test>")
    assert len(res.steps) == 200 and res.states.shape == (201, 4)
    assert np.all(np.abs(res.inputs) <= 1.0 + 1e-7), "input bounds"
    if method == "milp":
        from stlcontrol.control.milp import polygon_formula

        milp = res.final_state.result  # the plan the controller replayed
        assert milp.has_solution, milp.status
        assert res.metrics.solver_failures == 0
        info = res.to_dict()["solver_info"]
        assert info["n_binaries"] == milp.n_binaries > 0 and info["has_solution"]
        grid = milp.trace(scen.system().state_names)
        poly = polygon_formula(scen.formula(), table["milp"]["sides"])
        assert sc.satisfied(poly, grid, table["milp"]["grid_dt"])
        k = int(round(table["milp"]["grid_dt"] / scen.dt))
        assert np.allclose(res.states[::k], milp.states, atol=1e-6)
        return
    value = NLP_METHODS[method]
    if "always" in value.barrier_kinds and res.metrics.max_slack <= 1e-6:
        assert _clearance(res, obstacle) >= -1e-6
    met = {}
    for t, info in zip(res.times, res.steps, strict=False):
        for name in info.met:
            assert name not in met, f"{name} met twice"
            met[name] = float(t)
    expected = _task_times(res, table)
    assert met == {k: v for k, v in expected.items() if v is not None}
    assert res.settings["objective"] == list(value.objective_kinds)


def test_every_shared_method_satisfies_or_fails_as_measured():
    """Outcome of each shared-settings method on the reference scenarios (measured): the
    decomposition and CBF-only satisfy both; the robustness objective violates the Always
    task of TWO_REACH (see the claim above) and of UNTIL."""
    outcome = {}
    for key, (table, _) in REFERENCE.items():
        phi = parse_scenario(table, "<test>").formula()
        for method in ("decomposition", "cbf_only", "robustness"):
            res = _run(key, method)
            outcome[key, method] = sc.satisfied(phi, res.trace(), res.dt)
    assert outcome == {("two_reach", "decomposition"): True, ("two_reach", "cbf_only"): True,
                       ("two_reach", "robustness"): False, ("until", "decomposition"): True,
                       ("until", "cbf_only"): True, ("until", "robustness"): False}


# -- method values, presets, settings ------------------------------------------------------

def test_method_values_and_presets():
    assert DECOMPOSITION.objective_kinds == ("eventually",)
    assert DECOMPOSITION.barrier_kinds == ("always",)
    assert CBF_ONLY.objective_kinds == () and CBF_ONLY.eventually_ramp is not None
    assert ROBUSTNESS.barrier_kinds == ()
    for m in (DECOMPOSITION, CBF_ONLY, ROBUSTNESS):
        assert m.overrides == {}, "shared settings: no method changes a program setting"
        pure = PRESETS["paper-pure"][m.name]
        assert pure.overrides == {"K_v": 0.0} and pure.family == m.name
        assert pure.name == f"{m.name}_pure"
    with pytest.raises(ControllerError, match="eventually_ramp"):
        Method("bad", (), ("eventually",))
    with pytest.raises(ControllerError, match="both"):
        Method("bad", ("always",), ("always",))
    with pytest.raises(ControllerError, match="not program settings"):
        Method("bad", ("eventually",), (), overrides={"Kv": 0})
    assert len({DECOMPOSITION, DECOMPOSITION.pure(), CBF_ONLY}) == 3


def test_barrier_task_without_rows_is_an_error_naming_the_tasks():
    system = double_integrator(2)
    phi = sc.parse("F[0, 10] (x >= 1) & G[0, 10] (norm([x, y] - [3, 0]) >= 1)")
    with pytest.raises(ControllerError, match=r"always task 'G\d'.*cbf = 'none'"):
        StepController(system, phi, 0.1, method=DECOMPOSITION,
                       config=ProgramConfig(cbf="none"))
    with pytest.raises(ControllerError, match="eventually task 'F1'"):
        StepController(system, phi, 0.1, method=CBF_ONLY, config=ProgramConfig(cbf="none"))
    # No barrier tasks, no error: the robustness method has no CBF rows by definition.
    ctrl = StepController(system, phi, 0.1, method=ROBUSTNESS, config=ProgramConfig(cbf="none"))
    assert ctrl.program.n_rows == 0


def test_pure_preset_sets_only_the_motion_cost_to_zero():
    scen = parse_scenario(TWO_REACH, "<test>")
    for family in ("decomposition", "cbf_only", "robustness"):
        shared = build_controller(scen, family).settings
        pure = build_controller(scen, family, preset="paper-pure").settings
        assert {k for k in shared if shared[k] != pure[k]} == {"K_v"}, family
        assert pure["K_v"] == 0.0


def test_scenario_overrides_a_setting_for_one_method(tmp_path):
    table = {**TWO_REACH, "methods": {"cbf_only": {"K_v": 1.5, "horizon": 4}}}
    scen = parse_scenario(table, "<test>")
    assert build_controller(scen, "cbf_only").settings["K_v"] == 1.5
    assert build_controller(scen, "cbf_only").config.horizon == 4
    assert build_controller(scen, "decomposition").settings["K_v"] == 5.0  # the default
    for bad, text in (({"magic": {"K_v": 1.0}}, "unknown method [methods.magic]"),
                      ({"cbf_only": {"K_w": 1.0}}, "methods.cbf_only.'K_w'"),
                      ({"cbf_only": {"K_v": "x"}}, "methods.cbf_only.K_v = 'x'"),
                      ({"cbf_only": {"K_v": -1.0}}, "K_v must be a number >= 0"),
                      ({"cbf_only": {"motion_states": ["q"]}}, "motion_states")):
        with pytest.raises(ScenarioError, match=None) as err:
            parse_scenario({**TWO_REACH, "methods": bad}, "<bad>")
        assert text in str(err.value) and "<bad>" in str(err.value)


def test_deadline_fraction_is_a_checked_per_method_rule():
    scen = parse_scenario({**TWO_REACH, "methods": {"cbf_only": {"deadline_fraction": 0.25,
                                                                 "horizon": 4}}}, "<test>")
    ctrl = build_controller(scen, "cbf_only")
    assert ctrl.method.eventually_ramp.deadline_fraction == 0.25
    assert ctrl.config.horizon == 4 and ctrl.settings["deadline_fraction"] == 0.25
    assert build_controller(scen, "decomposition").method.eventually_ramp is None
    assert "deadline_fraction" not in build_controller(scen, "decomposition").settings
    for bad, text in (({"decomposition": {"deadline_fraction": 0.0}},
                       "methods.decomposition.deadline_fraction: method 'decomposition' puts"
                       " no Eventually task in barrier rows"),
                      ({"cbf_only": {"deadline_fraction": 1.5}},
                       "methods.cbf_only.deadline_fraction = 1.5 is not a number in [0, 1]"),
                      ({"cbf_only": {"deadline_fraction": True}}, "is not a number in [0, 1]"),
                      ({"cbf_only": {"deadline_fraction": "0"}}, "is not a number in [0, 1]")):
        with pytest.raises(ScenarioError) as err:
            parse_scenario({**TWO_REACH, "methods": bad}, "<bad>")
        assert text in str(err.value) and "<bad>" in str(err.value)
    with pytest.raises(ControllerError, match="has no rule"):
        DECOMPOSITION.with_rules(deadline_fraction=0.0)
    with pytest.raises(ControllerError, match=r"\[0, 1\]"):
        CBF_ONLY.with_rules(deadline_fraction=-0.1)


def test_pure_form_inherits_its_family_table_then_sets_k_v_to_zero():
    """[methods.cbf_only] applies to cbf_only_pure too (a preset must not drop it), then
    [methods.cbf_only_pure] over it, then the pure form's own K_v = 0."""
    table = {**TWO_REACH, "methods": {"cbf_only": {"horizon": 8, "K_v": 3.0,
                                                   "deadline_fraction": 0.5},
                                      "cbf_only_pure": {"k1": 2.0}}}
    scen = parse_scenario(table, "<test>")
    pure = build_controller(scen, "cbf_only", preset="paper-pure")
    assert pure.name == "cbf_only_pure"
    assert pure.config.horizon == 8 and pure.config.k1 == 2.0 and pure.config.K_v == 0.0
    assert pure.method.eventually_ramp.deadline_fraction == 0.5
    shared = build_controller(scen, "cbf_only")
    # the pure table's k1 = 2 does not leak: the shared k1 is the default rule's
    default_k1 = build_controller(scen, "decomposition").config.k1
    assert shared.config.k1 == default_k1 != 2.0 and shared.config.K_v == 3.0
    # [methods.cbf_only] does not leak into the other families
    default_horizon = build_controller(scen, "decomposition").config.horizon
    assert build_controller(scen, "decomposition", preset="paper-pure").config.horizon == (
        default_horizon) != 8


def test_cbf_settings_of_a_method_without_rows_are_marked_as_without_effect():
    scen = parse_scenario({**TWO_REACH, "methods": {"robustness": {"k1": 2.0, "K_F": 2.0}}},
                          "<test>")
    runs = {m: SimpleNamespace(settings=build_controller(scen, m).settings)
            for m in ("decomposition", "robustness")}
    line = next(x for x in settings_differences(runs) if x.startswith("robustness:"))
    # decomposition: the default rule's k1 = 3 (per tau) and K_F = 10 (control/defaults.py)
    assert "k1 = 2 (decomposition: 3) (no effect: no CBF rows)" in line
    assert "K_F = 2 (decomposition: 10);" in line  # the objective's setting does matter


def test_motion_states_are_a_program_setting():
    system = double_integrator(2)
    phi = sc.parse("F[0, 10] (x >= 1)")
    ctrl = StepController(system, phi, 0.1, config=ProgramConfig(motion_states=("x",)))
    assert ctrl.program.motion_states == ("x",)
    assert StepController(system, phi, 0.1).program.motion_states == ("x", "y")
    with pytest.raises(ControllerError, match="'vz'"):
        StepController(system, phi, 0.1, config=ProgramConfig(motion_states=("vz",)))


def test_table_rows_and_cli_compare_report_settings(tmp_path):
    runs = {m: _run("two_reach", m) for m in ("decomposition", "cbf_only")}
    rows = {r.key: r for r in table_rows(runs)}
    assert rows["F1.satisfied_at"].exact == ("5", "5")
    assert rows["violating_samples"].shown == ("0", "0")
    assert "time_to_first_plan_s" not in rows
    p = tmp_path / "s.toml"
    p.write_text("""
[system]
kind = "double_integrator"
dim = 2
[simulation]
x0 = [0, 0, 0, 0]
t_final = 6.0
dt = 0.1
[spec]
text = "F[2, 6] (norm(p - [1.5, 0.5]) <= 0.5) & G[0, 6] (norm(p - [0.5, 1.5]) >= 0.3)"
[controller]
horizon = 8
K_v = 0.5
[methods.cbf_only]
K_v = 1.0
""")
    out = tmp_path / "cmp"
    res = CliRunner().invoke(main, ["compare", str(p), "--methods",
                                    "decomposition,cbf_only,robustness", "--out", str(out),
                                    "--no-figures"])
    assert res.exit_code == 0, res.output
    assert "cbf_only: K_v = 1 (decomposition: 0.5)" in res.output
    assert "no CBF rows, by its definition" in res.output
    data = json.loads((out / "comparison.json").read_text())
    assert data["cbf_only"]["settings"]["K_v"] == 1.0
    # the default rule's, per tau: 3, or 0.5 tau / dt where that is smaller (defaults.py)
    k1 = data["decomposition"]["settings"]["k1"]
    assert 0 < k1 <= 3.0 and k1 == build_controller(load_scenario(p)).config.k1
    res = CliRunner().invoke(main, ["compare", str(p), "--methods", "decomposition",
                                    "--preset", "paper-pure", "--out", str(out),
                                    "--no-figures"])
    assert res.exit_code == 0, res.output
    data = json.loads((out / "comparison.json").read_text())
    assert set(data) == {"decomposition_pure"}
    assert data["decomposition_pure"]["settings"]["K_v"] == 0.0
