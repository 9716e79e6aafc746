"""The MILP's robustness objective, then a lexicographic second phase: short paths when the
robustness bound rho_max is reached by many plans."""

import numpy as np
import pytest

from stlcontrol.control.milp import MILPController, solve_milp
from stlcontrol.control.milp.highs import ROBUSTNESS_TOL
from stlcontrol.dynamics import double_integrator
from stlcontrol.errors import MILPEncodingError
from stlcontrol.sim.simulate import simulate
from stlcontrol.stl.parser import parse

CENTRES = np.array([[8.0, 2.0], [8.0, 12.0]])
SPEC = ("let p = [x, y];\n"
        "F[0, 20] (norm(p - [8, 2]) <= 3) & F[20, 40] (norm(p - [8, 12]) <= 3)")


def _run(**milp):
    system = double_integrator(2)
    phi = parse(SPEC, aliases=system.aliases)
    ctrl = MILPController(system, phi, 40.0, 2.0, sample_dt=0.1, time_limit=30.0, **milp)
    return simulate(system, ctrl, np.zeros(4), 40.0, 0.1, spec=phi), ctrl


def test_after_the_robustness_phase_the_path_is_short():
    # Both discs are 3 m wide, so every plan through their inner 2 m discs reaches the
    # robustness bound rho_max = 1: the robustness alone leaves the path to chance.
    centre_path = np.linalg.norm(CENTRES[0]) + np.linalg.norm(CENTRES[1] - CENTRES[0])
    result, ctrl = _run()  # objective "robustness", secondary "auto": the path
    info = ctrl.milp_result.solver_info()
    assert result.metrics.satisfied
    assert info["objective_kind"] == "robustness, then path"
    assert info["phase1_margin"] == pytest.approx(1.0, abs=1e-5)  # the bound rho_max
    # The margin is kept to the tolerance (the default state box is 200 m wide).
    tol = ROBUSTNESS_TOL * 200.0 + 1e-3 * info["phase1_margin"]
    assert info["margin_floor"] == pytest.approx(info["phase1_margin"] - tol)
    assert info["margin"] >= info["margin_floor"] - 1e-7
    assert result.metrics.distance < centre_path  # 18.25 m centre to centre
    # Without the second phase: the robustness phase's plan, much longer.
    alone, ctrl = _run(secondary="none")
    assert alone.metrics.satisfied
    assert ctrl.milp_result.solver_info()["objective_kind"] == "robustness"
    assert alone.metrics.distance > 2 * result.metrics.distance


def test_input_as_the_second_phase_and_bad_values():
    result, ctrl = _run(secondary="input")
    assert result.metrics.satisfied
    assert ctrl.milp_result.objective_kind == "robustness, then input"
    system = double_integrator(2)
    with pytest.raises(MILPEncodingError, match="secondary = 'path' follows the robustness"):
        MILPController(system, parse(SPEC, aliases=system.aliases), 40.0, 2.0,
                       objective="input", secondary="path")
    with pytest.raises(MILPEncodingError, match="secondary must be one of"):
        solve_milp(system, parse(SPEC, aliases=system.aliases), np.zeros(4), 40.0, 2.0,
                   secondary="shortest")
