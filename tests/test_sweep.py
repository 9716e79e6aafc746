"""Sweeps: the [sweep] table, resumable Parquet rows, Dask with a killed worker, Ctrl-C."""

from __future__ import annotations

import json
import os
import signal

import numpy as np
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

import stlcontrol as sc
from stlcontrol import interrupt
from stlcontrol.errors import ScenarioError
from stlcontrol.sweeps import load_sweep, plan_jobs, wilson_interval
from stlcontrol.sweeps.run import apply_params
from sweep_cases import TINY, write  # tests/sweep_cases.py (tests/ is on sys.path)


def test_state_names_of_the_tiny_system_are_what_the_table_uses(tmp_path):
    data, _, spec = load_sweep(write(tmp_path))
    assert [p.name for p in spec.parameters] == ["x0.y", "uncertainty.process_noise"]


@pytest.mark.parametrize("patch, fragment", [
    ('"x0.y" = {uniform = [-0.2, 0.2]}', '"x0.nope" = {uniform = [0, 1]}'),
    ('"x0.y" = {uniform = [-0.2, 0.2]}', '"x0.y" = {uniform = [1, 0]}'),
    ('"x0.y" = {uniform = [-0.2, 0.2]}', '"x0.y" = {beta = [1, 2]}'),
    ('samples = 6', 'samples = 0'),
    ('seed = 1', 'seeds = 1'),
    ('time_limit = 60.0', 'time_limit = -1.0'),
    ('"x0.y" = {uniform = [-0.2, 0.2]}',
     '"x0.y" = {uniform = [-0.2, 0.2]}\n"x0[1]" = {values = [0.1]}'),
])
def test_bad_sweep_tables_name_the_key(tmp_path, patch, fragment):
    text = TINY.replace(patch, fragment)
    with pytest.raises(ScenarioError, match=r"sweep\."):
        load_sweep(write(tmp_path, text))


def test_draws_are_seeded_and_a_longer_sweep_starts_with_the_same_runs(tmp_path):
    data, _, spec = load_sweep(write(tmp_path))
    a = spec.draws(4, seed=3)
    b = spec.draws(8, seed=3)
    c = spec.draws(4, seed=4)
    assert a == b[:4] and a != c
    keys = [j.key for j in plan_jobs(data, spec, 8, 3)]
    assert len(set(keys)) == 8 and keys[:4] == [j.key for j in plan_jobs(data, spec, 4, 3)]


def test_grid_design_takes_every_combination(tmp_path):
    text = TINY.replace('"x0.y" = {uniform = [-0.2, 0.2]}', '"x0.y" = {values = [0, 0.1, 0.2]}')
    text = text.replace("seed = 1", 'seed = 1\ndesign = "grid"')
    _, _, spec = load_sweep(write(tmp_path, text))
    draws = spec.draws()
    assert len(draws) == 6
    assert {(d["x0.y"], d["uncertainty.process_noise"]) for d in draws} == {
        (x, w) for x in (0, 0.1, 0.2) for w in (0.0, 0.05)}


def test_apply_params_sets_x0_spec_lets_controller_and_noise():
    data = {"simulation": {"x0": [0.0, 0.0]}, "spec": {"text": "let c = [1, 2];\nF[0,1] x1>=0"},
            "controller": {"K_v": 1.0}}
    out, unc = apply_params(data, {"x0[1]": 0.5, "spec.c": (3.0, 4.0), "controller.K_v": 0.5,
                                   "uncertainty.process_noise": 0.1}, seed=9,
                            adds=("controller.K_v",))
    assert out["simulation"]["x0"] == [0.0, 0.5]
    assert "let c = [3.0, 4.0];" in out["spec"]["text"]
    assert out["controller"]["K_v"] == 1.5
    assert unc.process_noise == 0.1 and unc.seed == 9
    assert data["simulation"]["x0"] == [0.0, 0.0]  # the input table is not mutated


def test_wilson_interval_matches_known_values():
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=1e-4)
    lo, hi = wilson_interval(5, 10)
    assert (lo, hi) == (pytest.approx(0.2366, abs=1e-4), pytest.approx(0.7634, abs=1e-4))


def test_serial_sweep_writes_rows_and_summary_and_resumes(tmp_path):
    scen = write(tmp_path)
    out = tmp_path / "out"
    df = sc.sweep(scen, out=out, workers=0, figures=True)
    assert len(df) == 6 and df["key"].is_unique and df["error"].isna().all()
    table = pq.read_table(out / "runs.parquet")
    assert table.num_rows == 6
    summary = json.loads((out / "summary.json").read_text())
    k = int(df["satisfied"].sum())
    assert summary["satisfied"] == k
    assert summary["success_rate_wilson95"] == pytest.approx(list(wilson_interval(k, 6)))
    assert (out / "sweep_trajectories.png").exists()
    # resume: nothing reruns; a longer sweep runs only the new ones
    seen = []
    df2 = sc.sweep(scen, out=out, workers=0, figures=False, on_row=lambda r, f, t: seen.append(r))
    assert seen == [] and len(df2) == 6
    df3 = sc.sweep(scen, out=out, workers=0, samples=8, figures=False,
                   on_row=lambda r, f, t: seen.append(r))
    assert len(seen) == 2 and len(df3) == 8 and df3["key"].is_unique
    assert pq.read_table(out / "runs.parquet").num_rows == 8


def test_a_run_past_its_time_limit_is_a_row_with_its_error(tmp_path):
    df = sc.sweep(write(tmp_path), out=tmp_path / "o", workers=0, samples=2, time_limit=1e-4,
                  figures=False)
    assert len(df) == 2
    assert all(str(e).startswith("timeout") for e in df["error"])
    assert not df["satisfied"].any()


def test_ctrl_c_leaves_a_valid_parquet_of_what_finished(tmp_path):
    out = tmp_path / "o"

    def stop_after_two(row, finished, total):
        if finished == 2:
            interrupt.request()

    with pytest.raises(KeyboardInterrupt):
        sc.sweep(write(tmp_path), out=out, workers=0, figures=False, on_row=stop_after_two)
    interrupt.clear()
    table = pq.read_table(out / "runs.parquet")
    assert table.num_rows == 2
    assert not list((out / "parts").glob("*"))


def test_killed_worker_loses_no_row_and_duplicates_none(tmp_path):
    from dask.distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        killed = []

        def kill_one(row, finished, total):
            if not killed:
                # a real kill (SIGKILL) of the process that ran this row; its nanny restarts
                # it and Dask reschedules what it held
                os.kill(int(row["worker_pid"]), signal.SIGKILL)
                killed.append(row["worker_pid"])

        # workers=0 with a client: the client runs them (and the summary says so)
        df = sc.sweep(write(tmp_path), out=tmp_path / "o", client=client, samples=8,
                      workers=0, figures=False, on_row=kill_one)
    assert killed
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["timing"]["workers"] == "client"
    assert len(df) == 8 and df["key"].is_unique
    assert sorted(df["index"]) == list(range(8))
    assert df["error"].isna().all(), df["error"].tolist()


def test_cli_sweep_command(tmp_path):
    from stlcontrol.cli import main

    res = CliRunner().invoke(main, ["sweep", str(write(tmp_path)), "--workers", "0",
                                    "--samples", "2", "--out", str(tmp_path / "c"),
                                    "--no-figures"])
    assert res.exit_code == 0, res.output
    assert "success rate" in res.output
    assert pq.read_table(tmp_path / "c" / "runs.parquet").num_rows == 2
    # a longer sweep into the same directory: 2 rows resumed, and the bar says its count of
    # unsatisfied runs covers only the new ones
    more = CliRunner().invoke(main, ["sweep", str(write(tmp_path)), "--workers", "0",
                                     "--samples", "3", "--out", str(tmp_path / "c"),
                                     "--no-figures"], env={"COLUMNS": "300"})
    assert more.exit_code == 0, more.output
    assert "2 resumed, 0 of the new not satisfied" in more.output, more.output
    assert "over the 1 runs made now (2 resumed)" in more.output, more.output
    # the same sweep again: nothing to run, so no throughput (null in summary.json, not 0)
    again = CliRunner().invoke(main, ["sweep", str(write(tmp_path)), "--workers", "0",
                                      "--samples", "3", "--out", str(tmp_path / "c"),
                                      "--no-figures"], env={"COLUMNS": "300"})
    assert again.exit_code == 0, again.output
    assert "no runs made now (3 resumed)" in again.output, again.output
    timing = json.loads((tmp_path / "c" / "summary.json").read_text())["timing"]
    assert timing["runs_executed"] == 0 and timing["runs_per_s"] is None
    bad = CliRunner().invoke(main, ["sweep", str(write(tmp_path)), "--samples", "0"])
    assert bad.exit_code == 2


def test_rows_report_measured_robustness(tmp_path):
    """A row's robustness is the semantics module's value on the run's true trajectory:
    the run is repeated here outside the sweep (same values, same noise seed, measurement
    noise on) and its true states scored with stlcontrol.robustness."""
    from stlcontrol.runner import build_controller
    from stlcontrol.scenario import parse_scenario

    text = TINY.replace("[sweep.vary]", "[sweep.uncertainty]\nmeasurement_noise = 0.05\n"
                        "[sweep.vary]")
    path = write(tmp_path, text)
    df = sc.sweep(path, out=tmp_path / "o", workers=0, samples=2, figures=False)
    data, _, spec = load_sweep(path)
    for job in plan_jobs(data, spec, 2):
        table, unc = apply_params(job.data, job.params, job.seed, job.fixed_uncertainty)
        assert unc.measurement_noise == 0.05
        scen = parse_scenario(table, "again")
        res = sc.simulate(scen.system(), build_controller(scen), np.asarray(scen.x0),
                          scen.t_final, scen.dt, uncertainty=unc)
        rho = float(sc.robustness(scen.formula(), res.trace(), scen.dt)[0])
        row = df[df["key"] == job.key].iloc[0]
        assert row["robustness"] == pytest.approx(rho, abs=1e-12)
        assert bool(row["satisfied"]) == (rho >= 0)


def test_success_plot_survives_groups_where_every_run_succeeds():
    """Wilson's upper bound for n/n rounds to 0.999...: error bars must not go negative."""
    from stlcontrol.report.sweep_plots import plot_success_vs

    for n in (4, 10, 34, 69):
        plot_success_vs([{"param:a": 0.0, "satisfied": True}] * n, "param:a")
        plot_success_vs([{"param:a": 0.0, "satisfied": False}] * n, "param:a")
    for n in range(1, 200):
        for k in (0, n):
            lo, hi = wilson_interval(k, n)
            assert lo <= k / n <= hi


@pytest.mark.parametrize("patch, fragment, where", [
    ('"x0.y" = {uniform = [-0.2, 0.2]}', '"controller.horizon" = {values = [0]}',
     "controller.horizon"),
    ('"x0.y" = {uniform = [-0.2, 0.2]}', '"controller.horizon" = {uniform = [3, 8]}',
     "controller.horizon"),
    ('"x0.y" = {uniform = [-0.2, 0.2]}', '"controller.cbf" = {values = ["bogus"]}',
     "controller.cbf"),
    ('"x0.y" = {uniform = [-0.2, 0.2]}', '"uncertainty.input_noise" = {values = [-1.0]}',
     "input_noise"),
    ('"x0.y" = {uniform = [-0.2, 0.2]}', '"x0.y" = {values = ["a"]}', "x0.y"),
    ('"x0.y" = {uniform = [-0.2, 0.2]}',
     '"uncertainty.measurement_noise" = {values = [0.1], add = true}', "add"),
    ('time_limit = 60.0', 'time_limit = 60.0\n[sweep.uncertainty]\nprocess_noise_kind = "laplace"',
     "process_noise_kind"),
])
def test_bad_sweep_values_are_refused_before_any_run(tmp_path, patch, fragment, where):
    text = TINY.replace(patch, fragment)
    with pytest.raises(ScenarioError, match=where):
        load_sweep(write(tmp_path, text))


def test_add_on_an_unset_controller_key_adds_to_the_library_default():
    from stlcontrol.control.program import ProgramConfig

    data = {"simulation": {"x0": [0.0]}, "spec": {"text": "F[0,1] x>=0"}}
    out, _ = apply_params(data, {"controller.K_v": 0.5}, seed=0, adds=("controller.K_v",))
    assert out["controller"]["K_v"] == ProgramConfig().K_v + 0.5


def test_resume_keys_cover_the_fixed_uncertainty_and_errors_run_again(tmp_path):
    scen = write(tmp_path)
    out = tmp_path / "o"
    sc.sweep(scen, out=out, workers=0, samples=2, time_limit=1e-4, figures=False)
    df = sc.sweep(scen, out=out, workers=0, samples=2, figures=False)
    assert df["error"].isna().all() and len(df) == 2  # the timeouts ran again
    summary = json.loads((out / "summary.json").read_text())
    assert summary["timing"]["runs_executed"] == 2
    sc.sweep(scen, out=out, workers=0, samples=2, figures=False)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["timing"]["runs_executed"] == 0 and summary["resumed_runs"] == 2
    other = TINY.replace("time_limit = 60.0", "time_limit = 60.0\n[sweep.uncertainty]\n"
                         "measurement_noise = 0.01")
    seen = []
    sc.sweep(write(tmp_path, other, "other.toml"), out=out, workers=0, samples=2,
             figures=False, on_row=lambda r, f, t: seen.append(r))
    assert len(seen) == 2  # another study: nothing reused


def test_rows_have_one_schema_and_the_file_is_readable_by_others(tmp_path):
    out = tmp_path / "o"
    df = sc.sweep(write(tmp_path), out=out, workers=0, samples=1, time_limit=1e-4,
                  figures=False)
    for col in ("robustness", "distance", "violating_samples", "solve_ms_median"):
        assert col in df.columns
    mode = (out / "runs.parquet").stat().st_mode & 0o777
    assert mode & 0o044 == 0o044 & ~os.umask(os.umask(0))


def test_our_local_cluster_starts_workers_without_dask_malloc_trim_or_profiler(tmp_path,
                                                                              monkeypatch):
    """Dask's nanny would start each worker with MALLOC_TRIM_THRESHOLD_=65536 (2-28% slower
    runs, benchmarks/sweep.py) and a stack profiler; our own cluster turns both off, and the
    caller's Dask config is left as it was."""
    import dask
    import dask.distributed  # noqa: F401  (registers the distributed.* config)

    from stlcontrol.sweeps.engine import execute_dask

    data, _, spec = load_sweep(write(tmp_path))
    jobs = plan_jobs(data, spec, 2)
    rows = []

    def probe(job):  # runs on the worker (pickled by value: a local function)
        import os

        import dask

        return {"key": job.key, "trim": os.environ.get("MALLOC_TRIM_THRESHOLD_"),
                "profile": dask.config.get("distributed.worker.profile.enabled")}

    before_profile = dask.config.get("distributed.worker.profile.enabled")
    # what an earlier nanny in this process (a LocalCluster started without our settings,
    # as the killed-worker test does) leaves in os.environ for every later spawn to inherit
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "65536")
    execute_dask(jobs, rows.append, workers=1, fn=probe)
    assert len(rows) == 2
    assert all(r["trim"] is None for r in rows), rows
    assert not any(r["profile"] for r in rows), rows
    assert "MALLOC_TRIM_THRESHOLD_" not in os.environ  # Dask's value taken back
    assert dask.config.get("distributed.worker.profile.enabled") == before_profile


FAR_AND_NEAR = """
name = "di"
[system]
kind = "double_integrator"
[simulation]
x0 = [1.0, 0.0, 0.0, 0.0]
t_final = 4.0
dt = 0.1
[spec]
text = "F[0, 4] (norm([x, y] - [2, 0]) <= 0.5)"
[sweep]
design = "grid"
seed = 7
time_limit = 60.0
[sweep.vary]
"x0.x" = {values = [-6.0, 1.0]}
"""


def test_a_runs_row_does_not_depend_on_what_its_process_ran_before(tmp_path):
    """The program settings are chosen from x0 (the horizon, the step, the target) and
    from the [methods.*] tables; a controller cached by the raw tables once served a run
    a program chosen for another start (robustness 0.049 fresh, 0.083 after a far start)."""
    from stlcontrol.sweeps import run as run_mod
    from stlcontrol.sweeps.run import run_job

    data, _, spec = load_sweep(write(tmp_path, FAR_AND_NEAR, "di.toml"))
    jobs = plan_jobs(data, spec, 2)
    near = next(j for j in jobs if j.params["x0.x"] == 1.0)
    far = next(j for j in jobs if j.params["x0.x"] == -6.0)
    run_mod._CACHE.clear()
    fresh = run_job(near)
    run_mod._CACHE.clear()
    run_job(far)
    after = run_job(near)
    assert fresh["error"] is None and after["error"] is None
    assert after["robustness"] == fresh["robustness"]
    assert after["distance"] == fresh["distance"]
    # a [methods.decomposition] table shapes the program too
    with_k = TINY.replace("[controller]\n", "[methods.decomposition]\nK_F = 20.0\n[controller]\n")
    d1, _, s1 = load_sweep(write(tmp_path, TINY))
    d2, _, s2 = load_sweep(write(tmp_path, with_k, "k.toml"))
    j1, j2 = plan_jobs(d1, s1, 1)[0], plan_jobs(d2, s2, 1)[0]
    run_mod._CACHE.clear()
    fresh_k = run_job(j2)
    run_mod._CACHE.clear()
    run_job(j1)
    assert run_job(j2)["robustness"] == fresh_k["robustness"]


def test_a_spec_parameter_sets_the_binding_not_a_commented_out_one(tmp_path):
    text = "# earlier layout: let c = [9, 9];\nlet c = [1.5, 0];\nF[0,1] x1>=0"
    data = {"simulation": {"x0": [0.0, 0.0]}, "spec": {"text": text}}
    out, _ = apply_params(data, {"spec.c": (-1.5, 0.0)}, seed=1)
    assert out["spec"]["text"] == ("# earlier layout: let c = [9, 9];\nlet c = [-1.5, 0.0];\n"
                                   "F[0,1] x1>=0")
    # a name bound only inside a comment is no parameter of the spec
    only_comment = TINY.replace('text = "F[0, 3]', 'text = "# let r = 1;\\nF[0, 3]').replace(
        '"x0.y" = {uniform = [-0.2, 0.2]}', '"spec.r" = {values = [1.0, 2.0]}')
    with pytest.raises(ScenarioError, match="let bindings of the spec text: none"):
        load_sweep(write(tmp_path, only_comment))


@pytest.mark.parametrize("fixed, message", [
    ('drag = "abc"', r"sweep\.uncertainty\.drag = 'abc': must be a table of state = damping"),
    ("drag = {x = \"a\"}", r"sweep\.uncertainty\.drag = .*the rate of 'x' must be a number"),
    ("drag = {q = 0.1}", r"sweep\.uncertainty\.drag = .*unknown state 'q'; states: x, y"),
    ("process_noise = [0.1, 0.1, 0.1]", r"sweep\.uncertainty: .*process_noise"),
    ('process_noise = "big"', r"sweep\.uncertainty\.process_noise = 'big': must be a number"),
])
def test_a_bad_fixed_uncertainty_is_named_as_such(tmp_path, fixed, message):
    text = TINY.replace("[sweep.vary]", f"[sweep.uncertainty]\n{fixed}\n[sweep.vary]")
    with pytest.raises(ScenarioError, match=message) as info:
        load_sweep(write(tmp_path, text))
    assert "sweep.vary" not in str(info.value)


def test_a_normal_that_reaches_outside_the_keys_range_is_refused(tmp_path):
    text = TINY.replace('"uncertainty.process_noise" = {values = [0.0, 0.05]}',
                        '"uncertainty.process_noise" = {normal = [0.02, 0.05]}')
    with pytest.raises(ScenarioError, match=r"process_noise.*= -0\.13.*mean - 3 std"):
        load_sweep(write(tmp_path, text))
    ok = text.replace("{normal = [0.02, 0.05]}", "{normal = [0.2, 0.05]}")
    assert load_sweep(write(tmp_path, ok))[2].parameters[1].distribution == "normal"


def test_run_seeds_are_distinct_over_a_large_sweep():
    """32-bit seeds gave two of 100 000 runs the same noise (indices 2983 and 68855)."""
    from stlcontrol.sweeps.run import run_seed

    seeds = [run_seed(0, i) for i in range(100_000)]
    assert len(set(seeds)) == len(seeds)
    assert run_seed(0, 2983) != run_seed(0, 68855)
    assert all(0 <= s < 2**63 for s in seeds)  # a Parquet int64


def test_summary_median_of_an_even_count_is_the_mean_of_the_middle_two(tmp_path):
    from stlcontrol.sweeps.api import summarise

    _, _, spec = load_sweep(write(tmp_path))
    rows = [{"key": str(i), "satisfied": True, "total_time_s": t, "violating_samples": 0}
            for i, t in enumerate([1.0, 2.0, 3.0, 10.0])]
    assert summarise(rows, spec, 1.0, "serial")["timing"]["run_total_s_median"] == 2.5


def test_the_overlay_draws_box_and_halfplane_regions_as_the_run_figures_do(tmp_path):
    from matplotlib.patches import Circle, Polygon, Rectangle

    from stlcontrol.report.sweep_plots import plot_overlay
    from stlcontrol.scenario import parse_scenario

    regions = """
[[regions]]
name = "goal"
center = [1.5, 0.0]
radius = 0.5
[[regions]]
name = "wall"
shape = "box"
bounds = [0.5, 1.0, 0.6, 1.2]
kind = "obstacle"
[[regions]]
name = "ceiling"
shape = "halfplane"
a = [0.0, 1.0]
b = 1.0
kind = "obstacle"
"""
    data, _, _ = load_sweep(write(tmp_path, TINY + regions))
    scen = parse_scenario(data, "tiny")
    rows = [{"trace_x": [0.0, 1.5], "trace_y": [0.0, 0.0], "satisfied": True}]
    ax = plot_overlay(rows, scen.regions)
    drawn = [type(p) for p in ax.patches] + [type(a) for a in ax.artists]
    assert Circle in drawn and Rectangle in drawn and Polygon in drawn
