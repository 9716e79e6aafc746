"""A run shorter than its specification's horizon warns (Python and the command line)."""

import warnings

import click
import pytest
from click.testing import CliRunner

import stlcontrol as sc
from stlcontrol.cli import _command
from stlcontrol.control.decomposition import DecompositionController
from stlcontrol.control.program import ProgramConfig
from stlcontrol.dynamics import single_integrator
from stlcontrol.errors import HorizonWarning


def _controller(phi):
    return DecompositionController(single_integrator(1), phi, 0.1,
                                   ProgramConfig(step_dt=0.1, K_v=2.0))


def test_simulate_shorter_than_the_horizon_warns():
    phi = sc.parse("G[0, 20] (x <= 0.5)")
    with pytest.warns(HorizonWarning, match=r"t_final=4 s.*horizon is 20 s") as record:
        result = sc.simulate(single_integrator(1), _controller(phi), [0.0], 4, 0.1)
    assert issubclass(record[0].category, UserWarning)
    assert result.metrics.satisfied and not result.metrics.covers_horizon
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a run that covers the horizon does not warn
        sc.simulate(single_integrator(1), _controller(sc.parse("G[0, 2] (x <= 0.5)")),
                    [0.0], 2, 0.1)


def test_the_command_line_prints_a_warning_on_one_line():
    @click.command()
    @_command
    def short() -> None:
        phi = sc.parse("G[0, 20] (x <= 0.5)")
        sc.simulate(single_integrator(1), _controller(phi), [0.0], 4, 0.1)

    res = CliRunner().invoke(short, [])
    assert res.exit_code == 0, res.output
    lines = [ln for ln in res.output.splitlines() if "warning" in ln]
    assert len(lines) == 1 and lines[0].startswith("warning: ")
    assert "horizon is 20 s" in lines[0] and "Warning" not in lines[0]
