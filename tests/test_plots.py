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
    # the task's name, then its operator once: "F1: F[2, 8]", not "F F1"
    assert "window of F1" in labels
    assert "F1: F[2, 8]" in labels and "G2: G[0, 8]" in labels
    assert not any(lab.startswith(("F F", "G G")) for lab in labels)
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
        "[controller]", "[[regions]]\nname = \"r\"\n" + region_lines + "[controller]")),
        "s.toml")


def _entry(region_lines: str):
    """The ``[[regions]]`` entry named r (the spec's own region F1 comes first)."""
    spec_r, r = _scenario(region_lines).regions
    assert spec_r.name == "F1"
    return r


def test_scenario_region_shapes_are_parsed_and_checked():
    r = _entry('shape = "box"\nbounds = [1.0, 2.0]\n')
    assert (r.shape, r.bounds) == ("box", (1.0, 2.0))
    r = _entry('shape = "halfplane"\nkind = "obstacle"\na = [1.0]\nb = 3\n')
    assert (r.shape, r.a, r.b, r.kind) == ("halfplane", (1.0,), 3.0, "obstacle")
    r = _entry("center = [2.0]\nradius = 0.5\n")
    assert r.shape == "ball"
    assert _entry('shape = "box"\nbounds = [0.0, 3.0]\nkind = "safe"\n').kind == "safe"
    for lines, msg in (('shape = "blob"\n', "shape = 'blob' is not one of"),
                       ('shape = "box"\n', "missing key regions[0].bounds"),
                       ('shape = "box"\nbounds = [2.0, 1.0]\n', "lower < upper"),
                       ('shape = "box"\nbounds = [1.0, 2.0, 0.0, 1.0]\n', "two bounds each"),
                       ('shape = "box"\nbounds = [1.0, 2.0]\nradius = 1\n',
                        "regions[0].radius is not used by shape 'box'"),
                       ('shape = "halfplane"\na = [0.0]\nb = 1\n', "nonzero"),
                       ('shape = "halfplane"\na = [1.0]\nb = "x"\n', "regions[0].b = 'x'"),
                       ('center = [2.0]\nradius = 0.5\nkind = "wall"\n',
                        "kind = 'wall' is not one of 'target', 'obstacle', 'safe'")):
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


# -- the supervisor's decisions on the figures (issue 9, item 5) ---------------------------

DOOR = "(x >= 1.5 & x <= 2 & y >= -3 & y <= 3)"
DECISIONS_SPEC = (f"!{DOOR} U[0, 10] (norm([x, y] - [0, 1.5]) <= 0.4)"
                  " & F[0, 10] G[0, 2] (norm([x, y] - [3, 0]) <= 0.5)"
                  " & G[0, 12] (y <= 3 & y >= -3)")


@pytest.fixture(scope="module")
def decisions_run():
    """A key behind which a door opens (exact Until), then a reach-and-stay goal behind the
    door: a task met, a barrier released and a dwell committed, in one run."""
    from stlcontrol.control.defaults import default_config
    from stlcontrol.stl.decompose import decompose

    system = single_integrator(2)
    cfg = default_config(system, decompose(DECISIONS_SPEC), np.zeros(2), 0.1)
    ctrl = DecompositionController(system, DECISIONS_SPEC, 0.1, cfg)
    res = sc.simulate(system, ctrl, np.zeros(2), 12.0, 0.1)
    assert sc.satisfied(sc.parse(DECISIONS_SPEC), res.trace(), 0.1)
    return res


def _event_time(res, kind):
    return next(float(t) for t, s in zip(res.times, res.steps, strict=False)
                for e in s.events if e.kind == kind)


def test_supervisor_events_are_structured_and_still_read_as_text(decisions_run):
    import pickle

    events = [e for s in decisions_run.steps for e in s.events]
    kinds = [e.kind for e in events]
    assert "release" in kinds and "commit" in kinds
    release = events[kinds.index("release")]
    assert release.task == "U1_G" and release.startswith("U1_G released (U1_F met at")
    commit = events[kinds.index("commit")]
    assert commit.end == pytest.approx(_event_time(decisions_run, "commit") + 2.0)
    # the results file keeps the readable text; a pickled run keeps the structure
    texts = [d["event"] for d in decisions_run.to_dict()["decisions"]]
    assert texts == [str(e) for e in events]
    again = pickle.loads(pickle.dumps(events))
    assert [(e.kind, e.task, e.end) for e in again] == [(e.kind, e.task, e.end) for e in events]


def test_classify_event_kinds():
    from stlcontrol.control.supervisor import Event

    (m,) = plots.classify_event(Event("release", "U1_G", "U1_G released (U1_F met at 1 s)"), 1.0)
    assert (m.kind, m.task, m.t) == ("release", "U1_G", 1.0)
    start, end = plots.classify_event(Event("commit", "F2", "F2 committed to branch 1:"
                                            " G[3, 5]", 5.0), 3.0)
    assert (start.kind, start.t, end.kind, end.t) == ("commit", 3.0, "dwell_end", 5.0)
    (m,) = plots.classify_event(Event("branch", "F1", "F1 pursues branch 1 (predicted"
                                      " distances 2.00, 1.00)"), 0.0)
    assert m.kind == "branch" and "distances" not in m.text
    (m,) = plots.classify_event("a plain string from an older run", 2.0)
    assert m.kind == "other"
    (m,) = plots.classify_event(Event("choice", "choice 1", "choice 1: branch 0 chosen at 0 s"
                                      " (values -0.4, -0.2)"), 0.0)
    assert (m.kind, m.text) == ("choice", "choice 1: branch 0 chosen at 0 s")
    # the tour's pick and a stall's extra starts are kept in the results, not drawn
    assert plots.classify_event(Event("tour", "F1", "tour F1 -> F2 (3.00 m straight-line)"),
                                0.0) == ()
    assert plots.classify_event(Event("stall", "F1", "stall: F1 gained < 0.05 in 1.5 s;"
                                      " more starting guesses"), 4.0) == ()


def test_trajectory_marks_every_decision_at_the_robots_position(decisions_run):
    res = decisions_run
    ax = plots.plot_trajectory(res)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    numbered = [lab for lab in labels if lab.startswith("(")]
    assert [lab.split(")")[0] for lab in numbered] == [f"({i}" for i in
                                                        range(1, len(numbered) + 1)]
    expected = {"met at t = ": "met", "released at t = ": "release",
                "committed to branch 0": "commit", "dwell ends at t = ": "dwell_end"}
    for words, kind in expected.items():
        lab = next(lab for lab in numbered if words in lab)
        line = next(ln for ln in ax.lines if ln.get_label() == lab)
        assert line.get_marker() == plots.DECISION_STYLE[kind][0]
        t = (_event_time(res, kind) if kind in ("release", "commit") else
             res.metrics.task_times["U1_F"].satisfied_at if kind == "met" else
             _event_time(res, "commit") + 2.0)
        k = int(np.argmin(np.abs(res.times - t)))
        np.testing.assert_allclose([line.get_xdata()[0], line.get_ydata()[0]],
                                   res.states[k, :2])
    # the reach-and-stay task's "met" is its commitment: not marked twice
    assert not any("F2 met" in lab for lab in labels)
    plt.close(ax.figure)


@pytest.mark.parametrize("kind", ["cbf", "robustness"])
def test_time_series_have_a_line_at_each_decision(decisions_run, kind):
    res = decisions_run
    ax = res.plot(kind)
    marks = [m for m in plots.decision_marks(res) if m.kind not in plots.TANGENT_KINDS]
    vlines = [(round(float(ln.get_xdata()[0]), 6), ln.get_label()) for ln in ax.lines
              if ln.get_label().startswith("decision: ")]
    assert len(vlines) == len(marks)
    for m in marks:
        assert round(m.t, 6) in {t for t, _ in vlines}, (m, vlines)
    words = {lab for _, lab in vlines}
    assert {"decision: barrier released", "decision: committed, dwell starts",
            "decision: dwell ends", "decision: met"} <= words
    texts = [t.get_text() for t in ax.texts]
    assert any(t.endswith(" release") for t in texts) and any(t.endswith(" dwell")
                                                             for t in texts)
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "decision: barrier released" in legend
    _check_readable(ax)
    plt.close(ax.figure)


def test_tangential_term_is_a_thin_unnumbered_mark_and_a_band(decisions_run):
    from stlcontrol.control.supervisor import Event

    res = decisions_run
    # the run's own tangential events (if any) removed, two placed by hand
    steps = [replace(s, events=tuple(e for e in s.events if getattr(e, "kind", "")
                                     not in ("tangent_on", "tangent_off")))
             for s in res.steps]
    steps[20] = replace(steps[20], events=(Event("tangent_on", "", "tangential term on,"
                                                 " side +1"),))
    steps[30] = replace(steps[30], events=(Event("tangent_off", "", "tangential term off"),))
    res = replace(res, steps=tuple(steps))
    ax = plots.plot_trajectory(res)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "tangential term on" in labels
    assert not any(lab.startswith("(") and "tangential" in lab for lab in labels)
    line = next(ln for ln in ax.lines if ln.get_label() == "tangential term on")
    np.testing.assert_allclose([line.get_xdata()[0], line.get_ydata()[0]], res.states[20, :2])
    plt.close(ax.figure)
    ax = plots.plot_robustness(res)
    band = next(p for p in ax.patches if p.get_label() == "tangential term on")
    xs = band.get_path().transformed(band.get_patch_transform()).vertices[:, 0]
    assert xs.min() == pytest.approx(res.times[20]) and xs.max() == pytest.approx(res.times[30])
    plt.close(ax.figure)


def test_without_regions_a_figure_draws_the_spec_s_own(runs, tmp_path):
    """SPEC's target disc, obstacle disc and the safe half-plane y >= -1, with nothing passed;
    regions=() draws none."""
    ax = plots.plot_trajectory(runs["decomposition"])
    circles = sorted((p.center, p.radius) for p in ax.patches if isinstance(p, Circle))
    assert circles == [((2.0, 0.3), 0.7), ((4.0, 1.0), 0.6)]
    safe = [a for a in ax.get_children() if isinstance(a, Polygon) and not a.get_fill()]
    assert len(safe) == 1 and safe[0].get_linestyle() == "--"
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert {"target region", "obstacle", "safe set (stay inside)"} <= set(labels)
    plt.close(ax.figure)
    ax = plots.plot_trajectory(runs["decomposition"], regions=())
    assert not [p for p in ax.patches if isinstance(p, Circle)]
    plt.close(ax.figure)


def test_a_safe_box_is_an_outline_that_does_not_widen_the_view(runs):
    far = Region("ws", kind="safe", shape="box", bounds=(-50.0, 50.0, -50.0, 50.0))
    near = Region("room", kind="safe", shape="box", bounds=(-0.5, 4.8, -0.5, 1.8))
    ax = plots.plot_trajectory(runs["decomposition"], regions=(far,))
    x0, x1 = ax.get_xlim()
    assert x1 - x0 < 20, "a workspace far larger than the path must not squash it"
    rects = [a for a in ax.get_children() if isinstance(a, Rectangle) and not a.get_fill()]
    assert len(rects) == 1
    plt.close(ax.figure)
    ax = plots.plot_trajectory(runs["decomposition"], regions=(near,))
    assert ax.get_xlim()[1] > 4.8 and ax.get_ylim()[0] < -0.5, "near edges are shown"
    plt.close(ax.figure)
