"""The attempt policy: every solve of a step recorded, retries counted, the best kept."""

import json
from dataclasses import replace

import numpy as np
import pytest

import stlcontrol as sc
from stlcontrol.control.attempts import AttemptPolicy
from stlcontrol.control.backends import SolveResult, rank
from stlcontrol.control.decomposition import DecompositionController
from stlcontrol.control.problem import WarmStart
from stlcontrol.control.program import ProgramConfig
from stlcontrol.dynamics import double_integrator

SPEC = "F[0, 5] (norm([x, y] - [3, 0]) <= 0.5) & G[0, 5] (norm([x, y] - [1.5, 0.1]) >= 0.5)"


def _result(success=True, slack=0.0, objective=1.0, status="Solve_Succeeded", t=0.001):
    return SolveResult(U=np.zeros((1, 2)), success=success, status=status, iterations=3,
                       solve_time_s=t, objective=objective, slack=slack, row_violation=0.0,
                       warm=WarmStart(np.zeros(2), {}))


def test_rank_prefers_success_then_less_slack_then_lower_objective():
    ok = _result()
    assert rank(ok) > rank(_result(success=False, objective=0.0))
    assert rank(ok) > rank(_result(slack=0.1, objective=0.0))
    assert rank(_result(objective=0.5)) > rank(ok)


@pytest.mark.parametrize("first, retried", [
    (_result(success=False, status="Maximum_Iterations_Exceeded"), True),
    (_result(slack=0.01), True),
    (_result(slack=1e-4), False),
    (_result(), False),
])
def test_a_warm_attempt_is_retried_cold_when_it_fails_or_uses_slack(first, retried):
    calls = []

    def solve(start):
        calls.append(start)
        return first if start is not None else _result(objective=2.0)

    step = AttemptPolicy().run(solve, WarmStart(np.zeros(2), {}), False, list)
    assert (step.retry_reason is not None) == retried
    assert [a.start for a in step.attempts] == (["warm", "cold"] if retried else ["warm"])
    assert len(calls) == len(step.attempts)
    assert step.solve_time_s == pytest.approx(0.001 * len(calls))


def test_the_kept_attempt_is_the_best_and_a_failed_warm_one_is_not_kept():
    def solve(start):
        return _result(success=False, status="Infeasible") if start is not None else _result()

    step = AttemptPolicy().run(solve, WarmStart(np.zeros(2), {}), False, list)
    assert step.kept == 1 and step.result.success
    assert step.attempts[0].status == "Infeasible"
    assert "warm solve failed: Infeasible" in step.retry_reason


def test_no_retry_when_the_policy_says_so():
    def solve(start):
        return _result(success=False)

    step = AttemptPolicy(retry_cold=False).run(solve, WarmStart(np.zeros(2), {}), False, list)
    assert len(step.attempts) == 1 and step.retry_reason is None and not step.result.success


def test_retry_slack_is_checked():
    with pytest.raises(ValueError, match="retry_slack must be a number >= 0, got -1"):
        AttemptPolicy(retry_slack=-1)


def _forced_run(tmp_path):
    """A run whose warm solves fail every third step (a real solve made to look failed),
    each rescued by the cold solve."""
    system = double_integrator(2)
    ctrl = DecompositionController(system, SPEC, 0.1, ProgramConfig(step_dt=0.1, horizon=5))
    solve = ctrl.program.solve
    count = {"warm": 0}

    def flaky(params, start=None):
        res = solve(params, start)
        if start is not None:
            count["warm"] += 1
            if count["warm"] % 3 == 0:
                return replace(res, success=False, status="Restoration_Failed")
        return res

    ctrl.program.solve = flaky
    result = sc.simulate(system, ctrl, np.zeros(4), 3.0, 0.1, spec=sc.parse(SPEC))
    return result


def test_a_warm_failure_rescued_by_a_cold_solve_is_counted(tmp_path):
    result = _forced_run(tmp_path)
    retried = [s for s in result.steps if s.retried]
    assert len(retried) >= 5
    assert all(s.rescued and s.success for s in retried)
    assert all(s.first_status == "Restoration_Failed" for s in retried)
    assert result.metrics.solver_failures == 0
    assert result.metrics.solver_retries == len(retried)
    data = json.loads(result.to_json())
    assert data["solver_retries"] == len(retried)
    detail = data["solver_retries_detail"]
    assert len(detail) == len(retried)
    assert detail[0]["first_status"] == "Restoration_Failed"
    assert detail[0]["kept_start"] == "cold" and detail[0]["rescued"] is True
    assert detail[0]["reason"].startswith("warm solve failed")
    assert [a["start"] for a in detail[0]["attempts"]] == ["warm", "cold"]
    result.to_csv(tmp_path / "t.csv")
    rows = np.genfromtxt(tmp_path / "t.csv", delimiter=",", names=True)
    assert int(np.nansum(rows["retried"])) == len(retried)
    assert set(rows["attempts"][:-1].astype(int)) <= {1, 2}


def test_retried_steps_are_marked_in_the_time_series_figures(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    result = _forced_run(tmp_path)
    ax = result.plot("robustness")
    labels = [line.get_label() for line in ax.get_lines()]
    n = sum(s.rescued for s in result.steps)
    assert f"success only by a cold retry ({n} steps)" in labels


def test_both_backends_record_the_same_settings():
    system = double_integrator(2)
    a = DecompositionController(system, SPEC, 0.1, ProgramConfig(step_dt=0.1))
    b = DecompositionController(system, SPEC, 0.1,
                                ProgramConfig(step_dt=0.1, solver="sqp",
                                              sqp={"codegen": False}))
    sa, sb = a.settings, b.settings
    differ = {k for k in sa if sa[k] != sb.get(k)}
    assert differ == {"solver", "sqp"}
