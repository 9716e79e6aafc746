"""Items 11-12 of issue 8: readable figures (titles, units, legends outside the data, keyed
task windows, distinct method colours, notes instead of empty panels), box and half-plane
regions, and 1-D systems drawn as position over time."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")  # no display in CI

import itertools  # noqa: E402
from dataclasses import replace  # noqa: E402

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from click.testing import CliRunner  # noqa: E402
from matplotlib.patches import Circle, Polygon, Rectangle  # noqa: E402

import stlcontrol as sc  # noqa: E402
from stlcontrol.cli import main  # noqa: E402
from stlcontrol.control.baselines import RobustnessController  # noqa: E402
from stlcontrol.control.decomposition import DecompositionController  # noqa: E402
from stlcontrol.control.program import ProgramConfig  # noqa: E402
from stlcontrol.dynamics.models import double_integrator, single_integrator  # noqa: E402
from stlcontrol.errors import ScenarioError  # noqa: E402
from stlcontrol.report import plots  # noqa: E402
from stlcontrol.scenario import Region, parse_scenario  # noqa: E402

SPEC = ("F[2, 8] (norm([x, y] - [4, 1]) <= 0.6) & G[0, 8] (norm([x, y] - [2, 0.3]) >= 0.7) & "
        "G[0, 8] (y >= -1)")
REGIONS = (Region("T", (4.0, 1.0), 0.6, "target"), Region("O", (2.0, 0.3), 0.7, "obstacle"),
           Region("floor", kind="obstacle", shape="halfplane", a=(0.0, 1.0), b=-1.0),
           Region("dock", kind="target", shape="box", bounds=(-0.5, 0.5, -0.5, 0.5)))


@pytest.fixture(scope="module")
def runs():
    system = single_integrator(2)
    phi = sc.parse(SPEC)
    cfg = ProgramConfig(step_dt=0.2, horizon=5, K_v=0.5)
    out = {}
    for name, cls in (("decomposition", DecompositionController),
                      ("robustness", RobustnessController)):
        ctrl = cls(system, phi, 0.1, cfg)
        out[name] = sc.simulate(system, ctrl, np.zeros(2), 8.0, 0.1)
    assert out["decomposition"].metrics.task_times["F1"].satisfied_at is not None
    return out


def _drawn(ax):
    ax.figure.canvas.draw()
    return ax.figure.canvas.get_renderer()


def _check_readable(ax):
    assert ax.get_title(), "every figure has a title"
    assert "[" in ax.get_xlabel() and "]" in ax.get_xlabel(), ax.get_xlabel()
    assert "[" in ax.get_ylabel() and "]" in ax.get_ylabel(), ax.get_ylabel()
    leg = ax.get_legend()
    assert leg is not None
    renderer = _drawn(ax)
    lb = leg.get_window_extent(renderer)
    axb = ax.get_window_extent(renderer)
    assert lb.x0 >= axb.x1 - 1 or lb.y1 <= axb.y0 + 1, "legend must sit outside the data"


@pytest.mark.parametrize("kind", ["trajectory", "cbf", "robustness"])
def test_every_run_figure_has_title_units_and_an_outside_legend(runs, kind):
    ax = runs["decomposition"].plot(kind, regions=REGIONS)
    _check_readable(ax)
    plt.close(ax.figure)


def test_labels_do_not_collide(runs):
    ax = plots.plot_trajectory(runs["decomposition"], regions=REGIONS)
    renderer = _drawn(ax)
    boxes = [t.get_window_extent(renderer) for t in ax.texts if t.get_text()]
    assert len(boxes) >= 4  # T, O, dock, floor and the task mark's number
    for b1, b2 in itertools.combinations(boxes, 2):
        assert not b1.overlaps(b2)
    # The task time is said in the legend, not written over the regions.
    labels = ax.get_legend_handles_labels()[1]
    assert any("F1 met at t = " in lab for lab in labels)
    plt.close(ax.figure)


def test_task_windows_have_a_legend_key(runs):
    ax = plots.plot_robustness(runs["decomposition"])
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "window of F F1" in labels
    assert any(lab.startswith("G G2, window [0, 8] s") for lab in labels)
    plt.close(ax.figure)


def test_method_without_cbf_gets_a_note_not_empty_axes(runs):
    ax = plots.plot_cbf(runs["robustness"])
    assert any(t.get_text().startswith("no CBF rows") for t in ax.texts)
    assert len(ax.get_yticks()) == 0 and not ax.lines
    assert ax.get_xlim() == (0.0, 8.0)
    plt.close(ax.figure)


def test_milp_without_solution_is_said_on_its_panel(runs):
    res = replace(runs["robustness"], controller_name="milp",
                  solver_info={"has_solution": False, "status": "Time limit reached"})
    ax = plots.plot_trajectory(res, regions=REGIONS)
    assert "no solution (Time limit reached)" in ax.get_title()
    plt.close(ax.figure)


def test_methods_have_distinct_colours_never_the_obstacles_red(runs, tmp_path):
    names = ["decomposition", "cbf_only", "robustness", "milp", "other1", "other2"]
    cols = [plots.method_color(n, i) for i, n in enumerate(names)]
    assert len(set(cols[:4])) == 4
    assert not {plots.OBSTACLE_COLOR, plots.TARGET_COLOR} & set(cols)
    paths = plots.save_comparison_figures(runs, tmp_path, REGIONS)
    assert [p.name for p in paths] == ["trajectories.png", "panels.png"]
    assert all(p.stat().st_size > 10_000 for p in paths)


def test_box_and_halfplane_regions_are_drawn(runs):
    ax = plots.plot_trajectory(runs["decomposition"], regions=REGIONS)
    rects = [p for p in ax.patches if isinstance(p, Rectangle)]
    assert any(np.allclose(r.get_bbox().bounds, (-0.5, -0.5, 1.0, 1.0)) for r in rects)
    assert any(isinstance(p, Circle) for p in ax.patches)
    polys = [a for a in ax.get_children() if isinstance(a, Polygon)]
    assert polys, "the half-plane y <= -1 is drawn"
    assert ax.get_ylim()[0] < -1.0, "the wall's strip is in view"
    obstacle_hatches = {p.get_hatch() for p in [*ax.patches, *polys]
                        if p.get_label() in ("obstacle", "_nolegend_")}
    assert plots.OBSTACLE_HATCH in obstacle_hatches
    plt.close(ax.figure)


def test_clip_halfplane():
    poly = plots.clip_halfplane((1.0, 0.0), 0.0, (-1, 1, -1, 1))  # x <= 0 in [-1, 1]^2
    x, y = poly[:, 0], poly[:, 1]
    area = 0.5 * abs(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1)))
    assert area == pytest.approx(2.0)
    assert plots.clip_halfplane((1.0, 1.0), -5.0, (-1, 1, -1, 1)).size == 0


@pytest.mark.parametrize("system, x0", [(single_integrator(1), [0.0]),
                                        (double_integrator(1), [0.0, 0.0])])
def test_one_dimensional_systems_are_drawn_against_time(system, x0, tmp_path):
    phi = sc.parse("F[1, 4] (norm([x] - [2]) <= 0.5) & G[0, 4] (x <= 3)")
    ctrl = DecompositionController(system, phi, 0.1, ProgramConfig(step_dt=0.2, horizon=5))
    res = sc.simulate(system, ctrl, np.asarray(x0), 4.0, 0.1)
    regions = (Region("goal", (2.0,), 0.5), Region("wall", kind="obstacle",
                                                   shape="halfplane", a=(-1.0,), b=-3.0),
               Region("home", shape="box", bounds=(-0.2, 0.2)))
    paths = plots.save_run_figures(res, tmp_path, regions)
    assert [p.name for p in paths] == ["trajectory.png", "cbf.png", "robustness.png"]
    ax = plots.plot_trajectory(res, regions=regions)
    assert ax.get_xlabel() == "t [s]" and ax.get_ylabel() == "x [m]"
    np.testing.assert_allclose(ax.lines[0].get_xdata(), res.times)
    spans = [p.get_path().transformed(p.get_patch_transform()).vertices[:, 1]
             for p in ax.patches]
    assert any(np.isclose(v.min(), 1.5) and np.isclose(v.max(), 2.5) for v in spans)
    assert any(np.isclose(v.min(), -0.2) and np.isclose(v.max(), 0.2) for v in spans)
    assert ax.get_ylim()[1] > 3.0, "the wall x >= 3 is in view"
    _check_readable(ax)
    plt.close("all")


ONE_D = """
name = "line"
[system]
kind = "double_integrator"
dim = 1
[simulation]
x0 = [0.0, 0.0]
t_final = 4.0
dt = 0.1
[spec]
text = "F[1, 4] (norm([x] - [2]) <= 0.5)"
[[regions]]
name = "goal"
shape = "box"
bounds = [1.5, 2.5]
[controller]
horizon = 5
step_dt = 0.2
"""


def test_cli_run_of_a_1d_scenario_writes_every_figure(tmp_path):
    p = tmp_path / "line.toml"
    p.write_text(ONE_D)
    out = tmp_path / "o"
    res = CliRunner().invoke(main, ["run", str(p), "--out", str(out)])
    assert res.exit_code == 0, res.output
    for name in ("results.json", "trajectory.csv", "trajectory.png", "cbf.png",
                 "robustness.png"):
        assert (out / name).exists(), name


def _scenario(region_lines: str):
    import tomllib

    return parse_scenario(tomllib.loads(ONE_D.replace(
        '[[regions]]\nname = "goal"\nshape = "box"\nbounds = [1.5, 2.5]\n',
        "[[regions]]\nname = \"r\"\n" + region_lines)), "s.toml")


def test_scenario_region_shapes_are_parsed_and_checked():
    (r,) = _scenario('shape = "box"\nbounds = [1.0, 2.0]\n').regions
    assert (r.shape, r.bounds) == ("box", (1.0, 2.0))
    (r,) = _scenario('shape = "halfplane"\nkind = "obstacle"\na = [1.0]\nb = 3\n').regions
    assert (r.shape, r.a, r.b, r.kind) == ("halfplane", (1.0,), 3.0, "obstacle")
    (r,) = _scenario("center = [2.0]\nradius = 0.5\n").regions
    assert r.shape == "ball"
    for lines, msg in (('shape = "blob"\n', "shape = 'blob' is not one of"),
                       ('shape = "box"\n', "missing key regions[0].bounds"),
                       ('shape = "box"\nbounds = [2.0, 1.0]\n', "lower < upper"),
                       ('shape = "box"\nbounds = [1.0, 2.0, 0.0, 1.0]\n', "two bounds each"),
                       ('shape = "box"\nbounds = [1.0, 2.0]\nradius = 1\n',
                        "regions[0].radius is not used by shape 'box'"),
                       ('shape = "halfplane"\na = [0.0]\nb = 1\n', "nonzero"),
                       ('shape = "halfplane"\na = [1.0]\nb = "x"\n', "regions[0].b = 'x'")):
        with pytest.raises(ScenarioError, match=msg.replace("[", r"\[").replace("(", r"\(")):
            _scenario(lines)


def test_figures_of_a_spec_with_boolean_trees(tmp_path):
    """A box obstacle is a Boolean tree (!(x >= 3 & ...)): the figure step must not ask its
    task for a single predicate expression (it once raised there, after the run)."""
    import numpy as np

    import stlcontrol as sc
    from stlcontrol.control.decomposition import DecompositionController
    from stlcontrol.dynamics import single_integrator
    from stlcontrol.report.plots import save_run_figures

    phi = sc.parse("F[0, 4] (x >= 2 & y >= 1) & G[0, 4] !(x >= 0.8 & x <= 1.2 & y >= 0.3"
                   " & y <= 0.6)")
    system = single_integrator(2)
    ctrl = DecompositionController(system, phi, 0.1)
    res = sc.simulate(system, ctrl, np.zeros(2), 4.0, 0.1)
    paths = save_run_figures(res, tmp_path)
    assert [p.name for p in paths] == ["trajectory.png", "cbf.png", "robustness.png"]
    assert all(p.stat().st_size > 0 for p in paths)
