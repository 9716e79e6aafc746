"""Task states of a team run (satisfied / violated / open at every sample) and the team
animation that draws them: checked against what the positions say, computed here by hand
from the simulated trajectory."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.colors import to_rgba  # noqa: E402

from stlcontrol.team import build_team_controller, load_team_scenario, simulate_team  # noqa: E402
from stlcontrol.team.plots import (  # noqa: E402
    STATE_COLOURS,
    animation_frames,
    save_team_animation,
)
from stlcontrol.team.task_states import OPEN, SATISFIED, VIOLATED, task_states  # noqa: E402


@pytest.fixture(scope="module")
def runs():
    out = {}
    for name in ("team-swap-16", "team-cover-8", "team-rendezvous-4"):
        scen = load_team_scenario(name)
        ctrl = build_team_controller(scen)
        out[name] = (simulate_team(scen, ctrl), ctrl)
    return out


def _first(mask: np.ndarray) -> int | None:
    idx = np.flatnonzero(mask)
    return int(idx[0]) if len(idx) else None


def test_a_reach_and_stay_task_is_satisfied_once_the_stay_is_done(runs):
    res, _ = runs["team-swap-16"]
    ts = task_states(res)
    P = res.states[:, :, :2]  # double integrators: x, y first
    stay, last_start = 50, 400  # G[0, 5] at dt 0.1; F[0, 40]
    for t, label in enumerate(ts.tasks):
        i = res.scenario.team.index(label.removeprefix("agent "))
        goal = np.asarray(res.scenario.team.agents[i].goal)
        inside = np.linalg.norm(P[:, i] - goal, axis=1) < 0.4
        # first sample k = j + stay at which some j <= last_start starts a whole stay inside
        ends = [j + stay for j in range(last_start + 1) if inside[j:j + stay + 1].all()]
        expect = min(ends)
        col = ts.states[:, t]
        assert _first(col == SATISFIED) == expect, label
        assert (col[:expect] == OPEN).all() and (col[expect:] == SATISFIED).all()


def test_cover_points_and_the_obstacle_task(runs):
    res, _ = runs["team-cover-8"]
    ts = task_states(res)
    scen = res.scenario
    P = res.states[:, :, :2]
    K = len(res.times) - 1
    for t, label in enumerate(ts.tasks):
        col = ts.states[:, t]
        if label.startswith("point "):
            c = scen.cover_tasks[int(label.split()[1]) - 1]
            near = (np.linalg.norm(P - np.asarray(c.point), axis=2) < 0.5).any(axis=1)
            expect = _first(near[:401])
            assert _first(col == SATISFIED) == expect, label
            assert (col[:expect] == OPEN).all()
        else:  # G[0, 45] outside the disc: decided only when the whole run is read
            assert (col[:K] == OPEN).all() and col[K] == SATISFIED, label
    assert ts.agents[0] == (0,) and ts.agents[-1] == ()
    # the last sample's states are the run's verdicts
    verdicts = np.array([SATISFIED if v["satisfied"] else VIOLATED for v in res.tasks])
    assert (ts.states[-1] == verdicts).all()


def test_pair_tasks_colour_both_agents(runs):
    res, _ = runs["team-rendezvous-4"]
    ts = task_states(res)
    assert ts.tasks == ("pair (r1, r4)", "pair (r2, r3)")
    assert ts.agents == ((0, 3), (1, 2))
    # part F[25, 35] |pA - pB| >= 6 after meet F[10, 20]: decided when both are done
    P = res.states[:, :, :2]
    for t, (a, b) in enumerate(ts.agents):
        d = np.linalg.norm(P[:, a] - P[:, b], axis=1)
        met = _first(d[100:201] < 2) is not None
        parted = _first(d[250:351] > 6)
        assert met and parted is not None
        first = _first(ts.states[:, t] == SATISFIED)
        assert first is not None and first >= 250 + parted
        assert (ts.agent_states(first, 4)[[a, b]] == SATISFIED).all()
    assert (ts.agent_states(0, 4) == OPEN).all()


def test_a_violated_task_is_drawn_violated():
    scen = load_team_scenario("team-swap-16")
    # far too slow to arrive: every agent's F[0, 40] window closes unvisited
    res = simulate_team(scen, build_team_controller(scen, speed=0.05))
    ts = task_states(res)
    assert (ts.states[-1] == VIOLATED).all()
    # violated at the first sample k >= 400 (the window's last start) after which every
    # start j <= 400 has a sample outside the goal within [j, j + 50]
    P = res.states[:, 0, :2]
    outside = np.linalg.norm(P - np.asarray(scen.team.agents[0].goal), axis=1) >= 0.4
    broken = [j + _first(outside[j:j + 51]) for j in range(401)]
    assert _first(ts.states[:, 0] == VIOLATED) == max(400, *broken)
    anim = animation_frames(res)
    anim.update(anim.frames[-1])
    assert anim.counts.get_text() == "tasks: 0 satisfied, 16 violated, 0 open"
    edges = anim.dots.get_edgecolors()
    assert np.allclose(edges, to_rgba(STATE_COLOURS[VIOLATED]))


def test_the_animation_frames_show_the_states(runs, tmp_path):
    res, ctrl = runs["team-cover-8"]
    ts = task_states(res)
    anim = animation_frames(res, ctrl)
    assert set(anim.points) == {f"point {k}" for k in range(1, 9)}
    anim.update(0)
    assert anim.counts.get_text() == "tasks: 0 satisfied, 0 violated, 16 open"
    assert all(p.get_facecolor()[3] == 0 for p in anim.points.values())
    mid = next(k for k in anim.frames if 0 < ts.counts(k)[0] < 16)
    anim.update(mid)
    sat, viol, open_ = ts.counts(mid)
    assert anim.counts.get_text() == f"tasks: {sat} satisfied, {viol} violated, {open_} open"
    for t, label in enumerate(ts.tasks):
        if label in anim.points:
            filled = anim.points[label].get_facecolor()[3] > 0
            assert filled == (ts.states[mid, t] == SATISFIED), label
    anim.update(anim.frames[-1])
    assert anim.counts.get_text() == "tasks: 16 satisfied, 0 violated, 0 open"
    assert np.allclose(anim.dots.get_edgecolors(), to_rgba(STATE_COLOURS[SATISFIED]))
    path = save_team_animation(res, tmp_path / "cover.gif", ctrl, max_frames=12)
    from PIL import Image

    with Image.open(path) as im:
        assert im.n_frames == len(animation_frames(res, ctrl, max_frames=12).frames)


def test_goal_regions_are_clear_while_open_and_filled_once_satisfied(runs):
    # a patch alpha once overrode the fill's: open goals were drawn dark grey
    res, ctrl = runs["team-rendezvous-4"]
    anim = animation_frames(res, ctrl)
    patches = [p for ps in anim.goals for p in ps]
    assert len(patches) == 8
    anim.update(0)
    assert all(p.get_facecolor()[3] == 0 for p in patches)
    assert all(p.get_edgecolor()[3] == pytest.approx(0.7) for p in patches)
    anim.update(anim.frames[-1])
    assert all(p.get_facecolor() == pytest.approx(to_rgba(STATE_COLOURS[SATISFIED], 0.25))
               for p in patches)
