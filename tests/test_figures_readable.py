"""Figures a new user can read: every robustness curve inside the axes, legends inside a
plainly saved image, task windows that stay readable where they overlap, a straight path
not drawn as a sliver, a comparison framed on the regions, the projection of a 3-D system
named, task labels and table cells in words, violations marked on the trajectory, and the
animation of a run.

Most tests use hand-made runs (a trace written as states, no controller), so that each
figure's case is exactly the one tested.
"""

import io
import itertools
import os

os.environ.setdefault("MPLBACKEND", "Agg")  # no display in CI

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from click.testing import CliRunner  # noqa: E402
from PIL import Image  # noqa: E402

import stlcontrol as sc  # noqa: E402
from stlcontrol.cli import main  # noqa: E402
from stlcontrol.control.base import StepInfo  # noqa: E402
from stlcontrol.control.supervisor import Event  # noqa: E402
from stlcontrol.dynamics.models import double_integrator, single_integrator  # noqa: E402
from stlcontrol.errors import ConfigError  # noqa: E402
from stlcontrol.report import animate as anim  # noqa: E402
from stlcontrol.report import plots, sweep_plots  # noqa: E402
from stlcontrol.report.tables import table_rows  # noqa: E402
from stlcontrol.sim.result import SimulationResult  # noqa: E402


def _run(spec: str, xy, dt: float = 0.1, system=None, name: str = "decomposition",
         steps=None, **kw) -> SimulationResult:
    """A hand-made run of a single integrator (or ``system``) along the positions ``xy``."""
    system = system or single_integrator(2)
    xy = np.asarray(xy, float)
    n = system.n
    states = np.zeros((len(xy), n))
    states[:, :xy.shape[1]] = xy
    k = len(xy) - 1
    if steps is None:
        steps = tuple(StepInfo(True, "ok", 1, 0.0, 1e-3, cbf_value=1.0) for _ in range(k))
    return SimulationResult(system=system, spec=sc.parse(spec), controller_name=name, dt=dt,
                            times=np.arange(k + 1) * dt, states=states,
                            inputs=np.zeros((k, system.m)), steps=steps, wall_time_s=0.1,
                            **kw)


def _line(a, b, n: int = 51) -> np.ndarray:
    return np.linspace(a, b, n)


def _close(ax):
    plt.close(ax.figure)


# 1. every robustness curve inside the axes -----------------------------------------------

def test_robustness_axes_hold_every_curve_of_a_far_target():
    # the target is 100 m away: its robustness is about -100 all along
    res = _run("F[0, 5] (x >= 100) & G[0, 5] (y >= -1)", _line([0, 0], [1, 0]))
    ax = plots.plot_robustness(res)
    lo, hi = ax.get_ylim()
    curves = [ln for ln in ax.get_lines() if len(ln.get_ydata()) == len(res.times)]
    assert len(curves) == 2
    for ln in curves:
        y = np.asarray(ln.get_ydata(), float)
        y = y[np.isfinite(y)]
        assert lo <= y.min() and y.max() <= hi, (ln.get_label(), y.min(), (lo, hi))
    assert ax.get_yscale() == "symlog"  # a spread of 100 m: the small values stay readable
    _close(ax)


def test_robustness_axis_stays_linear_for_a_small_spread():
    res = _run("F[0, 5] (x >= 1)", _line([0, 0], [2, 0]))
    ax = plots.plot_robustness(res)
    assert ax.get_yscale() == "linear"
    _close(ax)


# 2. legends inside a plainly saved figure --------------------------------------------------

@pytest.mark.parametrize("kind", ["trajectory", "cbf", "robustness"])
def test_plot_legend_is_inside_a_figure_saved_without_bbox_inches(kind):
    res = _run("F[0, 5] (norm([x, y] - [4, 1]) <= 0.6) & G[0, 5] (norm([x, y] - [2, 0.3])"
               " >= 0.7)", _line([0, 0], [4, 1]))
    ax = res.plot(kind)
    fig = ax.figure
    fig.savefig(io.BytesIO(), format="png")  # as the README's example: no bbox_inches
    renderer = fig.canvas.get_renderer()
    legend = ax.get_legend()
    assert legend is not None
    box, frame = legend.get_window_extent(renderer), fig.bbox
    assert (box.x0 >= frame.x0 - 1 and box.x1 <= frame.x1 + 1 and box.y0 >= frame.y0 - 1
            and box.y1 <= frame.y1 + 1), (box, frame)
    _close(ax)


# 3. overlapping task windows and the tangential term ---------------------------------------

def test_overlapping_windows_are_not_two_filled_spans():
    # two Eventually windows overlapping on [2, 4], the tangential term on during [1, 3]
    steps = [StepInfo(True, "ok", 1, 0.0, 1e-3) for _ in range(50)]
    steps[10] = StepInfo(True, "ok", 1, 0.0, 1e-3,
                         events=(Event("tangent_on", "G3", "tangential term on"),))
    steps[30] = StepInfo(True, "ok", 1, 0.0, 1e-3,
                         events=(Event("tangent_off", "G3", "tangential term off"),))
    res = _run("F[0, 4] (x >= 1) & F[2, 5] (y >= 1) & G[0, 5] (x >= -5)",
               _line([0, 0], [2, 2]), steps=tuple(steps))
    ax = plots.plot_robustness(res)
    renderer = ax.figure.canvas.get_renderer()
    ax.figure.canvas.draw()
    filled = [p for p in ax.patches if p.get_fill() and p.get_facecolor()[3] > 0]
    hatched = [p for p in ax.patches if p.get_hatch()]
    assert len(hatched) == 2  # the two windows: hatched outlines
    for p, q in itertools.combinations(filled, 2):
        assert not p.get_window_extent(renderer).overlaps(q.get_window_extent(renderer)), (
            p.get_label(), q.get_label())
    _close(ax)


# 4. a straight path ------------------------------------------------------------------------

def test_straight_path_keeps_equal_aspect_without_a_sliver():
    res = _run("F[0, 5] (norm([x, y] - [10, 0]) <= 0.5)", _line([0, 0], [10, 0]))
    ax = plots.plot_trajectory(res)
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    assert ax.get_aspect() == 1.0
    assert y1 - y0 >= (x1 - x0) * plots.MIN_ASPECT_FRACTION - 1e-9
    _close(ax)


# 5. a comparison with one far-away path ----------------------------------------------------

COMPARE_SPEC = ("F[0, 5] (norm([x, y] - [4, 4]) <= 1) & G[0, 5] (norm([x, y] - [2, 2])"
                " >= 0.5)")


def test_comparison_frames_the_regions_when_a_path_goes_far_away():
    near = _run(COMPARE_SPEC, _line([0, 0], [4, 4]))
    far = _run(COMPARE_SPEC, np.vstack([_line([0, 0], [4, 4]), _line([4, 4], [400, 4])]),
               name="milp")
    ax = plots.plot_trajectories({"decomposition": near, "milp": far})
    # the frame: the target [3, 5] x [3, 5], the obstacle [1.5, 2.5]^2, the start (0, 0)
    m = plots.FRAME_MARGIN * 5.0
    np.testing.assert_allclose(ax.get_xlim(), (0 - m, 5 + m))
    np.testing.assert_allclose(ax.get_ylim(), (0 - m, 5 + m))
    notes = [t.get_text() for t in ax.texts]
    assert "path leaves the frame: milp" in notes
    _close(ax)


def test_comparison_without_a_far_path_shows_every_path():
    near = _run(COMPARE_SPEC, _line([0, 0], [4, 4]))
    other = _run(COMPARE_SPEC, _line([0, 0], [5.5, 4]), name="cbf_only")
    ax = plots.plot_trajectories({"decomposition": near, "cbf_only": other})
    assert ax.get_xlim()[1] >= 5.5
    assert not any("leaves the frame" in t.get_text() for t in ax.texts)
    _close(ax)


# 6. a 3-D system ---------------------------------------------------------------------------

SPEC_3D = ("F[0, 5] (norm([x, y, z] - [1, 1, 2]) <= 0.3) & G[0, 5] (norm([x, y, z]"
           " - [0.5, 0.5, 1]) >= 0.2) & G[0, 5] (z >= -1)")


def test_three_position_states_are_drawn_in_3d(tmp_path):
    res = _run(SPEC_3D, _line([0, 0, 0], [1, 1, 2]), system=double_integrator(3))
    ax = res.plot("trajectory")
    assert ax.name == "3d"
    assert ax.get_zlabel() == "z [m]"
    (path,) = [ln for ln in ax.lines if ln.get_label() == "decomposition"]
    np.testing.assert_allclose(path.get_data_3d()[2], res.states[:, 2])
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any(lab.startswith("G2 violated (") for lab in labels)  # through the sphere
    _close(ax)
    paths = plots.save_run_figures(res, tmp_path)
    assert (tmp_path / "trajectory.png") in paths


def test_three_position_states_on_plane_axes_say_which_projection():
    res = _run("F[0, 5] (z >= 1)", _line([0, 0, 0], [1, 1, 2]), system=double_integrator(3))
    fig, axs = plots.file_axes((6, 5))
    ax = plots.plot_trajectory(res, ax=axs[0][0])
    assert "x-y projection of (x, y, z)" in ax.get_title()
    flat = _run("F[0, 5] (y >= 1)", _line([0, 0], [1, 2]), system=double_integrator(2))
    ax = plots.plot_trajectory(flat)
    assert "projection" not in ax.get_title()
    _close(ax)


# 7. words: task labels, table cells, the task-met label, sweep figures ---------------------

def test_tables_say_not_met_and_n_a():
    missed = _run("F[0, 5] (x >= 100)", _line([0, 0], [1, 0]))
    # a plan solved once, then followed: the per-step times are 0 on most steps
    plan = tuple(StepInfo(True, "ok", 1, 0.0, 0.5 if k == 0 else 0.0) for k in range(50))
    milp = _run("F[0, 5] (x >= 100)", _line([0, 0], [1, 0]), name="milp", steps=plan)
    rows = {r.key: r for r in table_rows({"decomposition": missed, "milp": milp})}
    assert rows["F1.satisfied_at"].shown == ("not met", "not met")
    assert rows["F1.first_entry"].shown == ("never", "never")
    assert rows["solve_time_ms.median"].shown[1] == "n/a"
    assert rows["solve_time_ms.p99"].shown[1] == "n/a"
    assert rows["solve_time_ms.median"].shown[0] == "1.00"
    assert not any("None" in c for r in rows.values() for c in r.shown)


def test_task_entered_before_its_window_counts_from_the_window():
    # the region x >= 1 is entered at t = 1 s; the window opens at 3 s
    res = _run("F[3, 5] (x >= 1)", _line([0, 0], [5, 0]))
    assert res.metrics.task_times["F1"].first_entry == pytest.approx(1.0)
    (mark,) = [m for m in plots.decision_marks(res) if m.kind == "met"]
    assert mark.text == "F1 counts from t = 3 s (entered at t = 1 s)"
    arrived = _run("F[0, 5] (x >= 1)", _line([0, 0], [5, 0]))
    (mark,) = [m for m in plots.decision_marks(arrived) if m.kind == "met"]
    assert mark.text == "F1 met at t = 1 s"


def test_sweep_success_plot_has_counts_and_units():
    rows = [{"param:x0.x": float(v), "satisfied": v < 0.3}
            for v in np.linspace(-0.5, 0.5, 40)]
    ax = sweep_plots.plot_success_vs(rows, "param:x0.x", bins=4)
    counts = [t.get_text() for t in ax.texts if t.get_text().startswith("n = ")]
    assert counts == ["n = 10"] * 4
    assert ax.get_xlabel() == "x0.x [m]"
    assert "[fraction of runs]" in ax.get_ylabel()
    rows = [{"param:uncertainty.process_noise": lv, "satisfied": True}
            for lv in (0.0, 0.1, 0.1)]
    ax = sweep_plots.plot_success_vs(rows, "param:uncertainty.process_noise")
    assert sorted(t.get_text() for t in ax.texts) == ["n = 1", "n = 2"]
    assert ax.get_xlabel().endswith("[std, state units]")


# 8. violations on the trajectory -----------------------------------------------------------

def test_violated_samples_are_marked_on_the_trajectory():
    # straight through the obstacle (centre (2, 0), radius 0.5)
    res = _run("F[0, 5] (x >= 4) & G[0, 5] (norm([x, y] - [2, 0]) >= 0.5)",
               _line([0, 0], [4, 0]))
    count = res.metrics.violations_by_task["G2"]
    assert count > 0
    ax = plots.plot_trajectory(res)
    (line,) = [ln for ln in ax.lines if ln.get_label() == f"G2 violated ({count} samples)"]
    x, y = np.asarray(line.get_xdata()), np.asarray(line.get_ydata())
    assert x.size == count
    assert np.all(np.hypot(x - 2.0, y) < 0.5 + 1e-9)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert f"G2 violated ({count} samples)" in labels
    _close(ax)
    kept = _run("F[0, 5] (x >= 4) & G[0, 5] (norm([x, y] - [2, 3]) >= 0.5)",
                _line([0, 0], [4, 0]))
    ax = plots.plot_trajectory(kept)
    assert not any("violated" in ln.get_label() for ln in ax.lines)
    _close(ax)


# 9. the animation ------------------------------------------------------------------------

ANIM_SPEC = "F[2, 5] (norm([x, y] - [4, 0]) <= 0.5) & G[0, 5] (norm([x, y] - [2, 0]) >= 0.5)"


def test_animation_writes_a_gif_with_the_expected_frames(tmp_path):
    res = _run(ANIM_SPEC, _line([0, 0], [4, 0]))  # 51 samples
    path = tmp_path / "run.gif"
    out = res.animate(path, fps=10, stride=5)
    assert out is not None and hasattr(out, "save")  # a matplotlib animation
    with Image.open(path) as im:
        assert im.format == "GIF"
        assert im.n_frames == 11  # samples 0, 5, ..., 50
    assert path.stat().st_size < 10e6
    plt.close("all")


def test_frame_indices_bound_the_frames_and_keep_the_last_sample():
    idx = anim.frame_indices(1501)
    assert len(idx) <= anim.MAX_FRAMES + 1 and idx[0] == 0 and idx[-1] == 1500
    np.testing.assert_array_equal(anim.frame_indices(7, stride=3), [0, 3, 6])
    np.testing.assert_array_equal(anim.frame_indices(8, stride=3), [0, 3, 6, 7])
    with pytest.raises(ConfigError, match="stride"):
        anim.frame_indices(10, stride=0)


def test_regions_take_their_tasks_states():
    # the obstacle is crossed from t = 1.9 s; the target is reached at 4.4 s, in its window
    # [2, 5]
    res = _run(ANIM_SPEC, _line([0, 0], [4, 0]))
    states = anim.task_states(res)
    owner = anim.region_tasks(res, plots._regions_of(res, None))
    assert owner == {"F1": "F1", "G2": "G2"}
    t = res.times
    f1, g2 = np.array(states["F1"]), np.array(states["G2"])
    assert set(f1[t < 2 - 1e-9]) == {"pending"}
    assert f1[-1] == "met"
    assert g2[0] == "active" and g2[-1] == "violated"
    missed = _run(ANIM_SPEC.replace("[4, 0]", "[9, 9]"), _line([0, 3], [1, 3]))
    assert anim.task_states(missed)["F1"][-1] == "violated"


def test_cli_run_animate_writes_the_gif(tmp_path):
    scenario = tmp_path / "tiny.toml"
    scenario.write_text('''name = "tiny"
[system]
kind = "single_integrator"
n = 2
[simulation]
x0 = [0, 0]
t_final = 3.0
dt = 0.1
[spec]
text = "F[1, 3] (norm([x, y] - [1.5, 0.5]) <= 0.5)"
[controller]
horizon = 5
''')
    out = tmp_path / "out"
    res = CliRunner().invoke(main, ["run", str(scenario), "--out", str(out), "--animate",
                                    "--no-figures"])
    assert res.exit_code == 0, res.output
    with Image.open(out / "trajectory.gif") as im:
        assert im.n_frames == 31
    # a rerun without --animate removes the older run's animation
    res = CliRunner().invoke(main, ["run", str(scenario), "--out", str(out), "--no-figures"])
    assert res.exit_code == 0, res.output
    assert not (out / "trajectory.gif").exists()


def test_animate_refuses_a_run_not_in_the_plane():
    from stlcontrol.dynamics.models import double_integrator as di

    res = _run("F[0, 5] (x >= 1)", _line([0], [2]), system=di(1))
    with pytest.raises(ConfigError, match="two"):
        res.animate()
    with pytest.raises(ConfigError, match="fps"):
        anim.animate(_run("F[0, 5] (x >= 1)", _line([0, 0], [2, 0])), fps=0)


def test_patches_are_not_rectangles_of_full_height_for_the_tangential_term():
    # the tangential term is a strip along the bottom edge, not a band over the curves
    steps = [StepInfo(True, "ok", 1, 0.0, 1e-3) for _ in range(50)]
    steps[5] = StepInfo(True, "ok", 1, 0.0, 1e-3,
                        events=(Event("tangent_on", "G2", "tangential term on"),))
    res = _run("F[0, 5] (x >= 1) & G[0, 5] (x >= -5)", _line([0, 0], [2, 0]),
               steps=tuple(steps))
    ax = plots.plot_robustness(res)
    (strip,) = [p for p in ax.patches if p.get_label() == "tangential term on"]
    ax.figure.canvas.draw()
    box = strip.get_window_extent(ax.figure.canvas.get_renderer())
    assert box.height <= 0.05 * ax.get_window_extent().height
    _close(ax)


def test_mp4_path_grabs_every_blitted_frame(tmp_path, monkeypatch):
    # no ffmpeg needed: a writer with FFMpegWriter's interface that keeps the frames
    import matplotlib.animation as mpl_anim

    grabbed = []

    class Recorder(mpl_anim.AbstractMovieWriter):
        def setup(self, fig, outfile, dpi=None):
            super().setup(fig, outfile, dpi)

        def grab_frame(self, **kw):
            buf = io.BytesIO()
            self.fig.savefig(buf, format="rgba", dpi=self.dpi)
            grabbed.append(buf.getvalue())

        def finish(self):
            pass

    monkeypatch.setattr(mpl_anim, "FFMpegWriter", Recorder)
    res = _run(ANIM_SPEC, _line([0, 0], [4, 0]))
    anim.write_animation(res, tmp_path / "run.mp4", stride=10)
    assert len(grabbed) == 6
    assert len(set(grabbed)) == 6  # the robot moves: every frame differs


def test_animation_of_a_3d_run_names_its_projection(tmp_path):
    res = _run(SPEC_3D, _line([0, 0, 0], [1, 1, 2]), system=double_integrator(3))
    animation = anim.animate(res, tmp_path / "run.gif", stride=25, pyplot=False)
    assert "x-y projection of (x, y, z)" in animation._fig.axes[0].texts[-1].get_text()
    with Image.open(tmp_path / "run.gif") as im:
        assert im.n_frames == 3
