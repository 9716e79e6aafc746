"""Sweeps of team scenarios (issue 18 item 4): the rows are the runs that `stlcontrol run`
would make from the same table (measured by running them directly), the starts move by the
jitter drawn from each run's seed, bad names and values are refused before any run, and the
files keep one schema."""

from __future__ import annotations

import copy
import json
import math
import tomllib

import numpy as np
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from stlcontrol.cli import main
from stlcontrol.errors import ScenarioError
from stlcontrol.scenario import read_scenario_table
from stlcontrol.sweeps import plan_jobs, sweep
from stlcontrol.sweeps.api import load_sweep
from stlcontrol.sweeps.run import TEAM_COLUMNS, run_job
from stlcontrol.sweeps.store import TEAM_TYPES
from stlcontrol.team import build_team_controller, parse_team_scenario, simulate_team
from stlcontrol.team.model import layout_positions
from stlcontrol.team.scenario import team_scenario_path

SWAP = """
name = "swap-4"
[team]
count = 4
system = { kind = "double_integrator", dim = 2, u_max = 1.0 }
layout = "circle"
radius = 3.0
goals = "antipodal"
separation = 0.5

[simulation]
t_final = 20.0
dt = 0.1

[spec]
each = "F[0, 18] norm(p - {goal}) <= 0.4"

[sweep]
samples = 2
seed = 5
"""


def _cover() -> dict:
    data, _ = read_scenario_table(team_scenario_path("team-cover-8"))
    return data


def _with_sweep(data: dict, sweep_table: dict) -> dict:
    data = copy.deepcopy(data)
    data["sweep"] = sweep_table
    return data


def _direct(data: dict, team_keys: dict, controller: dict | None = None):
    """Run the team scenario ``data`` with ``[team]`` keys and ``[controller]`` keys set, as
    `stlcontrol run` would (no sweep code)."""
    table = copy.deepcopy(data)
    table.pop("sweep", None)
    table["team"].update(team_keys)
    if controller:
        table.setdefault("controller", {}).update(controller)
    scen = parse_team_scenario(table, "direct")
    return scen, simulate_team(scen, build_team_controller(scen))


def test_a_cover_sweep_over_two_seeds_gives_the_direct_runs_metrics(tmp_path):
    data = _with_sweep(_cover(), {"samples": 2, "seed": 3,
                                  "vary": {"team.jitter": {"values": [0.4]}}})
    df = sweep(data, workers=0, out=tmp_path / "s", figures=False)
    assert len(df) == 2 and df["error"].isna().all()
    assert df["seed"].nunique() == 2
    dists = []
    for _, row in df.iterrows():
        scen, res = _direct(data, {"jitter": 0.4, "seed": int(row["seed"])})
        m = res.metrics()
        assert row["min_distance"] == pytest.approx(m["min_distance"], rel=1e-12)
        assert row["min_distance_samples"] == pytest.approx(m["min_distance_samples"],
                                                            rel=1e-12)
        assert row["collisions"] == res.collisions
        assert row["solver_failures"] == m["solver_failures"]
        assert row["tasks"] == len(res.tasks) == 16
        assert row["tasks_satisfied"] == sum(t["satisfied"] for t in res.tasks)
        assert bool(row["satisfied"]) == res.satisfied
        for t in res.tasks:
            assert row[f"rho:{t['task']}"] == pytest.approx(t["robustness"], rel=1e-12)
        assert row["robustness"] == pytest.approx(min(t["robustness"] for t in res.tasks))
        assert row["step_ms_median"] > 0 and row["agents"] == 8
        # the starts: the layout's, moved by the uniform draws of the run's seed
        nominal = layout_positions("line", 8, spacing=2.0, center=(0.0, -8.0))
        moved = nominal + np.random.default_rng(int(row["seed"])).uniform(-0.4, 0.4, (8, 2))
        xs = np.asarray(row["trace_x"])
        firsts = np.r_[0, np.flatnonzero(np.isnan(xs)) + 1]
        assert np.allclose(xs[firsts], moved[:, 0], atol=1e-12)
        assert np.allclose(scen.team.starts(), moved, atol=1e-12)
        dists.append(row["min_distance"])
    assert dists[0] != dists[1]  # two seeds, two layouts


def test_controller_settings_reach_the_team_controller(tmp_path):
    data = _with_sweep(tomllib.loads(SWAP), {
        "design": "grid", "vary": {"controller.margin": {"values": [0.0, 0.6]}}})
    df = sweep(data, workers=0, out=tmp_path / "s", figures=False)
    for _, row in df.iterrows():
        _, res = _direct(data, {"seed": int(row["seed"])},
                         {"margin": float(row["param:controller.margin"])})
        assert row["min_distance"] == pytest.approx(res.metrics()["min_distance"], rel=1e-12)
    assert df["min_distance"].iloc[0] != df["min_distance"].iloc[1]


def test_the_agent_count_varies_where_the_layout_places_any_count(tmp_path):
    data = _with_sweep(tomllib.loads(SWAP), {
        "design": "grid", "vary": {"team.count": {"values": [3, 6]}}})
    df = sweep(data, workers=0, out=tmp_path / "s", figures=False)
    assert df["agents"].tolist() == [3, 6] and df["tasks"].tolist() == [3, 6]
    _, res = _direct(data, {"count": 6, "seed": int(df["seed"].iloc[1])})
    assert df["min_distance"].iloc[1] == pytest.approx(res.metrics()["min_distance"],
                                                       rel=1e-12)


def test_dask_workers_give_the_serial_rows(tmp_path):
    data = _with_sweep(_cover(), {"samples": 2, "seed": 1,
                                  "vary": {"team.jitter": {"uniform": [0.1, 0.5]}}})
    serial = sweep(data, workers=0, out=tmp_path / "a", figures=False)
    dask = sweep(data, workers=2, out=tmp_path / "b", figures=False)
    assert serial["key"].tolist() == dask["key"].tolist()
    assert np.allclose(serial["min_distance"], dask["min_distance"], rtol=1e-9)
    assert serial["tasks_satisfied"].tolist() == dask["tasks_satisfied"].tolist()
    assert dask["worker_pid"].notna().all()


def test_summary_and_resume(tmp_path):
    data = _with_sweep(tomllib.loads(SWAP), {"samples": 2})
    out = tmp_path / "s"
    df = sweep(data, workers=0, out=out)
    s = json.loads((out / "summary.json").read_text())
    assert s["team"]["min_distance"] == pytest.approx(df["min_distance"].min())
    assert s["team"]["tasks"] == 8
    assert s["team"]["tasks_satisfied"] == int(df["tasks_satisfied"].sum())
    assert s["team"]["runs_with_collisions"] == int((df["collisions"] > 0).sum())
    assert s["method"] == "decentralised"
    assert (out / "sweep_trajectories.png").is_file()
    again = sweep(data, workers=0, out=out, figures=False)
    s2 = json.loads((out / "summary.json").read_text())
    assert s2["resumed_runs"] == 2 and s2["timing"]["runs_executed"] == 0
    assert again["min_distance"].tolist() == df["min_distance"].tolist()


def test_the_centralised_method_runs_the_baseline(tmp_path):
    data = _with_sweep(tomllib.loads(SWAP), {"samples": 1, "method": "centralised"})
    df = sweep(data, workers=0, out=tmp_path / "s", figures=False)
    table = copy.deepcopy(data)
    table.pop("sweep")
    table["team"]["seed"] = int(df["seed"].iloc[0])
    scen = parse_team_scenario(table, "direct")
    res = simulate_team(scen, build_team_controller(scen, centralised=True))
    assert df["method"].iloc[0] == "centralised"
    assert df["min_distance"].iloc[0] == pytest.approx(res.metrics()["min_distance"],
                                                       rel=1e-12)


@pytest.mark.parametrize(("sweep_table", "match"), [
    ({"vary": {"team.radius": {"values": [4.0]}}},
     r"'team.radius' has no effect: layout 'line' does not read radius"),
    ({"vary": {"uncertainty.process_noise": {"values": [0.1]}}},
     r"'uncertainty.process_noise' does not apply to a team scenario \(a team run has no"
     r" noise model"),
    ({"vary": {"x0.x": {"values": [0.1]}}}, r"'x0.x' does not apply to a team scenario"),
    ({"vary": {"controller.nope": {"values": [1]}}},
     r"'controller.nope' is not a team controller setting \(keys: margin, speed"),
    ({"vary": {"team.colour": {"values": [1]}}}, r"'team.colour' names nothing that can"),
    ({"method": "cbf_only"}, r"sweep.method = 'cbf_only' is not 'decentralised' or"),
    ({"uncertainty": {"process_noise": 0.1}}, r"sweep.uncertainty does not apply to a team"),
    ({"vary": {"team.jitter": {"values": [0.2, 0.9]}}},
     r"sweep.vary.'team.jitter' = 0.9: team.jitter = 0.9 could bring two starts closer"),
    ({"vary": {"team.count": {"uniform": [4, 8]}}},
     r"sweep.vary.'team.count' = 4.0: team.count = 4.0 is not an integer >= 1"),
    ({"vary": {"controller.margin": {"normal": [0.1, 0.1]}}},
     r"sweep.vary.'controller.margin' = -0.2\d* \(the normal's mean - 3 std.*"
     r"margin = -0.2\d* must be"),
    ({"vary": {"controller.share": {"values": ["half", "all"]}}},
     r"sweep.vary.'controller.share' = 'all'.*share = 'all' is not 'half' or 'load'"),
    ({"vary": {"team.center": {"values": [[0.0, 0.0]], "add": True}}},
     r"add = true applies to team.radius"),
    ({"samples": 0}, r"sweep.samples = 0 must be a positive integer"),
])
def test_bad_team_sweeps_name_the_key_and_value(sweep_table, match):
    with pytest.raises(ScenarioError, match=match):
        load_sweep(_with_sweep(_cover(), sweep_table))


def test_layout_keys_need_a_layout():
    data = {"agents": [{"name": "a", "system": {"kind": "double_integrator", "dim": 2},
                        "start": [0.0, 0.0]},
                       {"name": "b", "system": {"kind": "double_integrator", "dim": 2},
                        "start": [3.0, 0.0]}],
            "team": {"separation": 0.5},
            "simulation": {"t_final": 5.0, "dt": 0.1},
            "sweep": {"vary": {"team.jitter": {"values": [0.1]}}}}
    with pytest.raises(ScenarioError, match=r"team.jitter belongs to the layout rule"):
        load_sweep(data)
    data["sweep"] = {"vary": {"team.separation": {"values": [0.2, 0.5]}}, "samples": 1}
    _, _, spec = load_sweep(data)
    assert spec.team and [p.name for p in spec.parameters] == ["team.separation"]


def test_a_team_file_without_a_sweep_table_is_refused():
    with pytest.raises(ScenarioError, match=r"team-swap-16.toml: no \[sweep\] table"):
        load_sweep("team-swap-16")


def test_an_all_failed_team_sweep_keeps_the_team_column_types(tmp_path):
    data = _with_sweep(tomllib.loads(SWAP), {"samples": 2, "time_limit": 1e-9})
    df = sweep(data, workers=0, out=tmp_path / "s", figures=False)
    assert df["error"].str.startswith("timeout").all() and not df["satisfied"].any()
    schema = pq.read_schema(tmp_path / "s" / "runs.parquet")
    for name, typ in TEAM_TYPES.items():
        assert schema.field(name).type == typ


def test_team_columns_have_their_types_and_single_agent_jobs_refuse_team_ones():
    assert set(TEAM_TYPES) == set(TEAM_COLUMNS)
    data = _with_sweep(tomllib.loads(SWAP), {"samples": 1})
    _, _, spec = load_sweep(data)
    job = plan_jobs(data, spec)[0]
    assert job.team and not job.stop_when_decided
    with pytest.raises(ScenarioError, match="team_run.run_team_job"):
        run_job(job)


def test_the_jitter_keys_of_a_team_scenario():
    base = tomllib.loads(SWAP)
    base.pop("sweep")
    nominal = parse_team_scenario(base, "x")
    moved_t = copy.deepcopy(base)
    moved_t["team"].update(jitter=0.3, seed=7)
    moved = parse_team_scenario(moved_t, "x")
    draw = np.random.default_rng(7).uniform(-0.3, 0.3, (4, 2))
    assert np.allclose(moved.team.starts(), nominal.team.starts() + draw)
    # the goals stay the layout's (the starts move, the tasks do not)
    assert [a.goal for a in moved.team.agents] == [a.goal for a in nominal.team.agents]
    too_far = copy.deepcopy(base)
    too_far["team"]["jitter"] = 2.0
    most = (3.0 * math.sqrt(2) - 0.5) / (2 * math.sqrt(2))
    with pytest.raises(ScenarioError, match=rf"team.jitter = 2 .*at most {most:.4g}"):
        parse_team_scenario(too_far, "x")
    neg = copy.deepcopy(base)
    neg["team"]["seed"] = -1
    with pytest.raises(ScenarioError, match=r"team.seed = -1 must be an integer >= 0"):
        parse_team_scenario(neg, "x")


def test_the_cli_sweeps_the_shipped_cover_scenario(tmp_path):
    out = tmp_path / "o"
    res = CliRunner().invoke(main, ["sweep", "team-cover-8", "--samples", "2", "--workers",
                                    "0", "--out", str(out), "--no-figures"])
    assert res.exit_code == 0, res.output
    assert "team: " in res.output and "tasks satisfied" in res.output
    assert "violating samples" not in res.output
    t = pq.read_table(out / "runs.parquet")
    assert t.num_rows == 2 and "min_distance" in t.schema.names
    bad = CliRunner().invoke(main, ["sweep", "team-swap-16", "--workers", "0", "--out",
                                    str(tmp_path / "b")])
    assert bad.exit_code == 2 and "no [sweep] table" in bad.output


def test_the_team_regions_are_its_tasks_regions_once_each():
    from stlcontrol.team import load_team_scenario

    regs = load_team_scenario("team-cover-8").regions
    targets = [r for r in regs if r.kind == "target"]
    obstacles = [r for r in regs if r.kind == "obstacle"]
    assert sorted(r.name for r in targets) == [str(k) for k in range(1, 9)]
    assert len(obstacles) == 1  # every agent keeps out of it: drawn once
    assert obstacles[0].center == (0.0, 0.0) and obstacles[0].radius == 2.0
    swap = load_team_scenario("team-swap-16").regions
    assert len(swap) == 16 and all(r.kind == "target" and r.name == "" for r in swap)


def test_the_sweep_figure_draws_the_team_regions_and_says_they_are_as_written(tmp_path):
    from matplotlib.patches import Circle

    from stlcontrol.report.sweep_plots import plot_overlay
    from stlcontrol.sweeps.api import _figure_scenario

    data, source, spec = load_sweep("team-cover-8")
    scen = _figure_scenario(data, source, spec)
    assert "team.jitter varied" in scen.name
    ax = plot_overlay([], scen.regions)
    discs = [p for p in ax.patches if isinstance(p, Circle)]
    assert len(discs) == 9
