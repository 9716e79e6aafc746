"""Problem scales (control/scales.py): the rule, its behaviour under changes of units, and
the program's numbers being the same in every unit system."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stlcontrol.control.defaults import default_config
from stlcontrol.control.scales import ProblemScales, problem_scales
from stlcontrol.dynamics import double_integrator, unicycle
from stlcontrol.errors import ConfigError
from stlcontrol.stl.decompose import decompose
from stlcontrol.stl.parser import parse


def _spec(c: float) -> str:
    """A reach-avoid spec with every length times c (goal box 1 x 2, disc obstacle)."""
    return (f"F[0, 15] (x >= {7 * c} & x <= {8 * c} & y >= {8 * c} & y <= {10 * c})"
            f" & G[0, 15] norm([x, y] - [{4 * c}, {5 * c}]) >= {1.2 * c}")


def _scales(c: float, time: float = 1.0, system=None):
    system = system or double_integrator(dim=2, u_max=0.5 * c / time**2)
    dec = decompose(parse(_spec(c).replace("15]", f"{15 * time}]")))
    return problem_scales(system, dec, np.array([c, 2 * c, 0, 0])[:system.n])


def test_length_is_the_smallest_target_inner_size_and_tau_the_time_to_cross_it():
    s = _scales(1.0)
    assert s.length == pytest.approx(0.5)  # half the box's shorter side
    a = math.hypot(0.5, 0.5)  # the largest acceleration over the input box's corners
    assert s.time == pytest.approx(math.sqrt(0.5 / a))
    assert s.inputs == (0.5, 0.5)
    assert s.speed == pytest.approx(s.length / s.time)


@pytest.mark.parametrize("c", [1e-3, 0.01, 7.0, 1e3])
def test_a_change_of_length_units_scales_l_and_leaves_tau(c):
    base, scaled = _scales(1.0), _scales(c)
    assert scaled.length == pytest.approx(c * base.length, rel=1e-9)
    assert scaled.time == pytest.approx(base.time, rel=1e-9)
    assert np.allclose(scaled.inputs, np.multiply(c, base.inputs), rtol=1e-12)


@pytest.mark.parametrize("c", [0.01, 3.0, 100.0])
def test_a_change_of_time_units_scales_tau_and_leaves_l(c):
    base, scaled = _scales(1.0), _scales(1.0, time=c)
    assert scaled.length == pytest.approx(base.length, rel=1e-9)
    assert scaled.time == pytest.approx(c * base.time, rel=1e-9)


def test_degree_one_time_scale_is_length_over_speed():
    system = unicycle(v_max=2.0, omega_max=1.0)
    dec = decompose(parse("F[0, 20] norm([x, y] - [5, 5]) <= 0.8"))
    s = problem_scales(system, dec, np.zeros(3))
    assert s.length == pytest.approx(0.8)
    assert s.time == pytest.approx(0.8 / 2.0)


def test_a_target_that_is_no_shape_gets_its_largest_robustness_from_the_nlp():
    # a target written as a norm of a scaled vector is not read as a disc
    dec = decompose(parse("F[0, 20] (1 - (x - 3) * (x - 3) - (y - 1) * (y - 1) >= 0)"))
    s = problem_scales(double_integrator(dim=2, u_max=1.0), dec, np.zeros(4))
    assert s.length == pytest.approx(1.0, rel=0.05)  # the largest value of 1 - r^2 is 1


def test_the_default_program_is_the_same_numbers_in_other_length_units():
    """Every parameter the solver sees (after the scales) is unit-free: the default config's
    numbers do not change with the units, only its scales do."""
    out = []
    for c in (1.0, 1e-2, 1e2):
        system = double_integrator(dim=2, u_max=0.5 * c)
        dec = decompose(parse(_spec(c)))
        cfg = default_config(system, dec, np.array([c, 2 * c, 0, 0]), 0.1)
        out.append(cfg)
    for cfg in out[1:]:
        for name in ("K_F", "K_v", "Q", "target", "k1", "k2", "eta1", "eta2", "horizon",
                     "step_dt", "slack_penalty"):
            assert getattr(cfg, name) == pytest.approx(getattr(out[0], name), rel=1e-9), name


def test_given_scales_replace_the_derived_ones():
    system = double_integrator(dim=2, u_max=0.5)
    dec = decompose(parse(_spec(1.0)))
    cfg = default_config(system, dec, np.array([1, 2, 0, 0.0]), 0.1, length_scale=2.0,
                         time_scale=3.0)
    assert (cfg.scales.length, cfg.scales.time) == (2.0, 3.0)
    assert "overridden" in cfg.scales.rule


@pytest.mark.parametrize("bad", [{"length": 0.0}, {"time": -1.0}, {"length": math.inf},
                                 {"inputs": (1.0, 0.0)}])
def test_bad_scales_are_refused_with_the_value(bad):
    with pytest.raises(ConfigError, match="scales"):
        ProblemScales(**bad)


def _turned_box_spec(angle: float, half: tuple[float, float], centre=(6.0, 4.0)) -> str:
    """``F`` of a box of half-sides ``half`` about ``centre``, turned by ``angle``: four
    half-planes with unit normals, which no box rule can read."""
    c, s = math.cos(angle), math.sin(angle)
    parts = []
    for (nx, ny), h in (((c, s), half[0]), ((-s, c), half[1])):
        m = nx * centre[0] + ny * centre[1]
        parts += [f"({nx} * x + {ny} * y >= {m - h})", f"({nx} * x + {ny} * y <= {m + h})"]
    return "F[0, 20] (" + " & ".join(parts) + ")"


@pytest.mark.parametrize("angle", [0.0, 0.3, 0.7854, 1.2, 2.9])
def test_a_turned_box_has_the_same_length_scale_as_the_upright_one(angle):
    # the exact (linear-program) rule: half the shorter side at every angle; the NLP it
    # replaces gave 0.0148 for stlpy's narrow passage turned by 10 degrees
    dec = decompose(parse(_turned_box_spec(angle, (1.0, 0.25))))
    s = problem_scales(double_integrator(dim=2, u_max=1.0), dec, np.zeros(4))
    assert s.length == pytest.approx(0.25, rel=1e-7)


@given(st.lists(st.tuples(st.floats(0, 2 * math.pi), st.floats(0.2, 3.0)), min_size=3,
                max_size=7), st.floats(-5, 5), st.floats(-5, 5))
@settings(max_examples=40, deadline=None)
def test_the_exact_rule_matches_a_brute_force_search_over_the_plane(faces, cx, cy):
    # a convex polygon about (cx, cy): faces n_i . (p - c) <= d_i with unit normals n_i
    from stlcontrol.control.scales import affine_largest_robustness

    preds = [f"({-math.cos(a)} * x + {-math.sin(a)} * y >= "
             f"{-(math.cos(a) * cx + math.sin(a) * cy + d)})" for a, d in faces]
    task = decompose(parse("F[0, 5] (" + " & ".join(preds) + ")")).eventually[0]
    value = affine_largest_robustness(task, ("x", "y"))
    normals = np.array([[math.cos(a), math.sin(a)] for a, _ in faces])
    offsets = np.array([math.cos(a) * cx + math.sin(a) * cy + d for a, d in faces])
    bounded = all(np.any(normals @ [math.cos(t), math.sin(t)] > 1e-9)
                  for t in np.linspace(0, 2 * math.pi, 721))
    # brute force: the largest min_i h_i over a fine grid of the polygon's bounding box (the
    # best point is inside the polygon, which holds the centre; a long thin polygon reaches
    # far beyond a fixed box about the centre); the box from the polygon's vertices, every
    # feasible crossing of two faces
    corners = [np.linalg.solve(normals[[i, j]], offsets[[i, j]])
               for i in range(len(faces)) for j in range(i)
               if abs(np.linalg.det(normals[[i, j]])) > 1e-9]
    corners = [q for q in corners if np.all(normals @ q <= offsets + 1e-9)]
    if bounded and corners:
        lo, hi = np.min(corners, axis=0), np.max(corners, axis=0)
    else:
        lo, hi = np.array([cx - 6.0, cy - 6.0]), np.array([cx + 6.0, cy + 6.0])
    X, Y = np.meshgrid(np.linspace(lo[0], hi[0], 481), np.linspace(lo[1], hi[1], 481))
    h = np.min([o - n[0] * X - n[1] * Y for n, o in zip(normals, offsets, strict=True)],
               axis=0)
    if not bounded:
        assert value == math.inf or value >= h.max() - 1e-9
        return
    step = float(np.max(hi - lo)) / 480
    assert value >= h.max() - 1e-9  # never below a point's value
    assert value <= h.max() + step + 1e-9  # within one grid step of the best point
