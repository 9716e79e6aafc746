"""MP4 animations written with a real ffmpeg (imageio-ffmpeg's, from the dev extra) and read
back frame by frame; where the ffmpeg comes from (stlcontrol.report.video)."""

from __future__ import annotations

import os
import stat
import sys

import matplotlib

matplotlib.use("Agg")

import matplotlib as mpl  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import stlcontrol as sc  # noqa: E402
from stlcontrol.control.base import StepInfo  # noqa: E402
from stlcontrol.dynamics.models import single_integrator  # noqa: E402
from stlcontrol.errors import ConfigError  # noqa: E402
from stlcontrol.report import animate as anim  # noqa: E402
from stlcontrol.report import video  # noqa: E402
from stlcontrol.sim.result import SimulationResult  # noqa: E402

imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")  # a dev dependency: CI has it

SPEC = "F[2, 5] (norm([x, y] - [4, 0]) <= 0.5) & G[0, 5] (norm([x, y] - [2, 1]) >= 0.5)"


def _line_run(n: int = 51) -> SimulationResult:
    system = single_integrator(2)
    xy = np.linspace([0.0, 0.0], [4.0, 0.0], n)
    steps = tuple(StepInfo(True, "ok", 1, 0.0, 1e-3, cbf_value=1.0) for _ in range(n - 1))
    return SimulationResult(system=system, spec=sc.parse(SPEC), controller_name="decomposition",
                            dt=0.1, times=np.arange(n) * 0.1, states=xy,
                            inputs=np.zeros((n - 1, 2)), steps=steps, wall_time_s=0.1)


def _read(path):
    """(metadata, frames as H x W x 3 arrays) of a video, decoded by ffmpeg."""
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    w, h = meta["size"]
    frames = [np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in reader]
    return meta, frames


def test_a_run_is_written_as_an_mp4_with_one_frame_per_drawn_sample(tmp_path):
    res = _line_run()
    path = anim.write_animation(res, tmp_path / "run.mp4", fps=10, stride=10)
    meta, frames = _read(path)
    assert len(frames) == 6  # samples 0, 10, ..., 50
    assert meta["fps"] == pytest.approx(10)
    w, h = meta["size"]
    assert abs(w - 6.0 * 72) <= 2 and abs(h - 4.6 * 72) <= 2  # the figure's size, made even
    # the robot moves right: the frames differ, and the picture is not blank
    pairs = zip(frames, frames[1:], strict=False)
    assert all(np.abs(a.astype(int) - b).sum() > 0 for a, b in pairs)
    assert frames[0].std() > 5


def test_the_mp4_shows_what_the_gif_shows(tmp_path):
    from PIL import Image

    res = _line_run()
    anim.write_animation(res, tmp_path / "run.gif", stride=25)
    _, frames = _read(anim.write_animation(res, tmp_path / "run.mp4", stride=25))
    with Image.open(tmp_path / "run.gif") as im:
        gif = []
        for k in range(im.n_frames):
            im.seek(k)
            gif.append(np.asarray(im.convert("RGB")))
    assert len(gif) == len(frames) == 3
    for g, m in zip(gif, frames, strict=True):
        h, w = min(g.shape[0], m.shape[0]), min(g.shape[1], m.shape[1])
        # lossy codec and a 64-colour palette: equal up to compression noise
        assert np.abs(g[:h, :w].astype(int) - m[:h, :w]).mean() < 12


def test_save_animation_writes_both_files_when_an_ffmpeg_is_found(tmp_path):
    paths = anim.save_animation(_line_run(), tmp_path)
    assert [p.name for p in paths] == ["trajectory.gif", "trajectory.mp4"]
    assert all(p.stat().st_size > 1000 for p in paths)


def test_a_team_run_is_written_as_an_mp4(tmp_path):
    from stlcontrol.team import build_team_controller, load_team_scenario, simulate_team
    from stlcontrol.team.plots import animation_frames, save_team_animation

    scen = load_team_scenario("team-rendezvous-4")
    ctrl = build_team_controller(scen)
    res = simulate_team(scen, ctrl)
    path = save_team_animation(res, tmp_path / "team.mp4", ctrl, max_frames=8)
    meta, frames = _read(path)
    assert len(frames) == len(animation_frames(res, ctrl, max_frames=8).frames)
    assert np.abs(frames[0].astype(int) - frames[-1]).sum() > 0


def test_other_suffixes_are_refused_with_the_path(tmp_path):
    from stlcontrol.team.plots import save_team_animation

    with pytest.raises(ConfigError, match=r"run\.avi"):
        anim.write_animation(_line_run(), tmp_path / "run.avi")
    with pytest.raises(ConfigError, match=r"team\.webm"):
        save_team_animation(None, tmp_path / "team.webm")


@pytest.mark.skipif(sys.platform == "win32", reason="a shell script stands in for ffmpeg")
def test_a_configured_system_ffmpeg_wins_over_the_bundled_one(tmp_path, monkeypatch):
    fake = tmp_path / "my-ffmpeg"
    fake.write_text("#!/bin/sh\nexit 0\n")
    fake.chmod(fake.stat().st_mode | stat.S_IEXEC)
    monkeypatch.setitem(mpl.rcParams, "animation.ffmpeg_path", str(fake))
    assert video.ffmpeg_executable() == str(fake)
    # not runnable: the bundled one
    monkeypatch.setitem(mpl.rcParams, "animation.ffmpeg_path", str(tmp_path / "none"))
    assert video.ffmpeg_executable() == imageio_ffmpeg.get_ffmpeg_exe()


def test_without_any_ffmpeg_an_mp4_is_refused_with_how_to_get_one(tmp_path, monkeypatch):
    monkeypatch.setitem(mpl.rcParams, "animation.ffmpeg_path", str(tmp_path / "none"))
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # import fails
    monkeypatch.setenv("PATH", os.fspath(tmp_path))
    assert video.ffmpeg_executable() is None
    assert not video.mp4_available()
    with pytest.raises(ConfigError, match=r"stlcontrol\[video\]"):
        anim.write_animation(_line_run(), tmp_path / "run.mp4")
    # the GIF does not need it
    assert [p.name for p in anim.save_animation(_line_run(), tmp_path)] == ["trajectory.gif"]
