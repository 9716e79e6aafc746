"""The shipped scenarios written another way (other length or time units, mirrored, rotated)
are solved with the defaults, as the originals are, and the scaled runs are the original's
scaled (problems/transform.py makes the copies; control/scales.py makes the controller
unit-free).

Every verdict is measured on the simulated states with the semantics module.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import stlcontrol as sc
from stlcontrol.problems.transform import mirror, rotate, scale_lengths, scale_time
from stlcontrol.runner import run_scenario
from stlcontrol.scenario import load_scenario

STLPY = ("stlpy-reach-avoid", "stlpy-either-or", "stlpy-multitarget", "stlpy-narrow-passage",
         "stlpy-door-puzzle", "stlpy-nonlinear-reach-avoid")
SHIPPED = ("paper", "warehouse", "unicycle", *STLPY)

COPIES = {
    "lengths x 0.01": lambda name: scale_lengths(name, 0.01),
    "lengths x 100": lambda name: scale_lengths(name, 100.0),
    "mirrored": lambda name: mirror(name, "x"),
    "rotated 37 deg": lambda name: rotate(name, 37.0, degrees=True),
}
CASES = [(n, k) for k in ("lengths x 0.01", "lengths x 100") for n in SHIPPED if n != "paper"]
CASES += [(n, k) for k in ("mirrored", "rotated 37 deg") for n in SHIPPED]
#: Known failures, each with its reason (NOTES.md): none is hidden by a skip.
KNOWN = {
    ("stlpy-door-puzzle", "rotated 37 deg"):
        "key2 met at 17.4 s, then 12 m to the goal in 12.6 s (at least 8.3 s at full"
        " input): the robot covers 6.4 m in 7 s, reaches an obstacle at 24.5 s and misses"
        " the goal's 30 s deadline (rho -1.07)",
}


def _verdict(scen, res):
    rho = float(sc.robustness(scen.formula(), res.trace(), scen.dt)[0])
    return rho, res.metrics.violating_samples, res.metrics.solver_failures


@pytest.mark.parametrize("name, copy", [
    pytest.param(n, k, id=f"{n}-{k}",
                 marks=[pytest.mark.xfail(reason=KNOWN[(n, k)], strict=True)]
                 if (n, k) in KNOWN else [])
    for n, k in CASES])
def test_a_copy_of_a_shipped_scenario_is_solved_with_the_defaults(name, copy):
    """Run every case, the known failures too (strict: one that passes fails the test, so
    KNOWN cannot go stale)."""
    scen = COPIES[copy](name)
    rho, violations, failures = _verdict(scen, run_scenario(scen))
    assert rho > 0 and violations == 0 and failures == 0, (rho, violations, failures)


@functools.cache
def _original(guidance: str):
    scen = load_scenario("stlpy-reach-avoid")
    scen = dataclasses.replace(scen, supervisor={"guidance": guidance})
    return scen, run_scenario(scen)


def _positions(res):
    return res.states[:, :2]


@settings(max_examples=4, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.floats(-3.0, 3.0))
def test_lengths_scaled_by_c_give_the_trajectory_scaled_by_c(log_c):
    """Every length, speed and acceleration times c (1e-3 to 1e3): the trajectory is the
    original's times c to 1e-3 of the layout's extent, with the same verdict. Without the route:
    the program and the local rules are the same numbers in any units, to round-off (exact when
    c is a power of two). Round-off can still end one step's solve an iterate earlier or later
    at the solver's tolerance (1e-6 on unit-free inputs), and a discrete decision near its
    threshold (a retry on slack above 1e-3, a stall's restart) can then flip: measured 3.5e-7
    of the extent at c = 3.7 and 10 (at c = 2 exactly 0), and 2.3e-4 at c = 1 + 2e-12 when
    the test runs alone (hypothesis's draw; in the whole file the same draw passed at 1e-5).
    A unit error moves the path by a fraction of the extent, far above 1e-3. With the route
    the verdict is the same (next test) but not always the path: its waypoints are chained
    from grid nodes, so round-off can move one by a fraction of a cell, and where the two
    ways round an obstacle are nearly as long the closed loop may then take the other one
    (measured 3.5 m apart on this scenario at c = 100)."""
    c = 10.0 ** log_c
    scen0, res0 = _original("none")
    scen = scale_lengths(scen0, c)
    res = run_scenario(scen)
    assert res.states.shape == res0.states.shape
    extent = np.max(np.abs(_positions(res0)))
    err = np.max(np.abs(_positions(res) / c - _positions(res0)))
    assert err <= 1e-3 * extent, err
    rho0, rho = _verdict(scen0, res0)[0], _verdict(scen, res)[0]
    assert (rho > 0) == (rho0 > 0) and abs(rho / c - rho0) <= 1e-3 * extent


@pytest.mark.parametrize("c", [1e-3, 1e3])
def test_with_the_route_a_scaled_scenario_gets_the_same_verdict(c):
    scen0, res0 = _original("geodesic")
    scen = scale_lengths(scen0, c)
    rho0, rho = _verdict(scen0, res0), _verdict(scen, run_scenario(scen))
    assert rho0[0] > 0 and rho[0] > 0 and rho[1:] == rho0[1:] == (0, 0)


@settings(max_examples=3, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.floats(-1.0, 1.0))
def test_times_scaled_by_c_give_the_same_path_at_the_scaled_times(log_c):
    """Every time times c (0.1 to 10), speeds / c and accelerations / c^2: the same path,
    sample for sample (the control period scales too), to 1e-5 of the layout's extent
    (measured: 2.3e-7 at c = 10, the solver's tolerance as above; the transform writes
    times rounded to 15 digits), with
    the same verdict (without the route, as above)."""
    c = 10.0 ** log_c
    scen0, res0 = _original("none")
    scen = scale_time(scen0, c)
    res = run_scenario(scen)
    assert res.states.shape == res0.states.shape
    assert np.allclose(res.times, c * res0.times, rtol=1e-12, atol=1e-12)
    err = np.max(np.abs(_positions(res) - _positions(res0)))
    assert err <= 1e-5 * np.max(np.abs(_positions(res0))), err
    assert (_verdict(scen, res)[0] > 0) == (_verdict(scen0, res0)[0] > 0)


@pytest.mark.parametrize("c", [0.01, 100.0])
def test_the_sqp_path_solves_a_scaled_scenario(c):
    """The SQP backend returns the inputs in their own units (its decision variables are
    the inputs over their scales): a scenario in other units is solved as the original."""
    scen = scale_lengths("stlpy-reach-avoid", c)
    rho, violations, failures = _verdict(scen, run_scenario(scen, solver="sqp"))
    assert rho > 0 and violations == 0 and failures == 0, (rho, violations, failures)
