"""The sweep's rows on disk: one schema whatever the outcomes, KilledWorker rows in the
format of run rows, other sweeps' rows kept apart, a worker killed inside a running task, and
the Ctrl-C drain on Dask."""

from __future__ import annotations

import json
import time
from types import SimpleNamespace

import pyarrow as pa
import pyarrow.parquet as pq

import stlcontrol as sc
from stlcontrol import interrupt
from stlcontrol.sweeps import load_sweep, plan_jobs
from stlcontrol.sweeps.engine import _error_row, execute_dask
from stlcontrol.sweeps.run import run_job
from stlcontrol.sweeps.store import RunStore
from sweep_cases import TINY, write  # tests/sweep_cases.py (tests/ is on sys.path)

# the same with the goal's centre a swept array (a `spec.<name>` parameter)
TINY_CENTRE = TINY.replace(
    'text = "F[0, 3] (norm([x, y] - [1.5, 0]) <= 0.5) & G[0, 3] (y <= 1)"',
    'text = "let c = [1.5, 0];\\nF[0, 3] (norm([x, y] - c) <= 0.5) & G[0, 3] (y <= 1)"',
).replace('"x0.y" = {uniform = [-0.2, 0.2]}', '"spec.c" = {values = [[1.5, 0.0], [1.4, 0.1]]}')

#: What a reader of runs.parquet can rely on, whatever the outcomes.
EXPECTED_TYPES = {
    "key": pa.string(), "index": pa.int64(), "seed": pa.int64(), "method": pa.string(),
    "worker_pid": pa.int64(), "satisfied": pa.bool_(), "robustness": pa.float64(),
    "distance": pa.float64(), "solve_ms_median": pa.float64(), "solve_ms_p99": pa.float64(),
    "total_time_s": pa.float64(), "violating_samples": pa.int64(),
    "solver_failures": pa.int64(), "solver_retries": pa.int64(), "error": pa.string(),
    "error_traceback": pa.string(),
    "trace_x": pa.list_(pa.float64()), "trace_y": pa.list_(pa.float64()),
    "param:x0.y": pa.float64(), "param:uncertainty.process_noise": pa.float64(),
}


def _types(schema: pa.Schema) -> dict[str, pa.DataType]:
    return {f.name: f.type for f in schema}


def test_an_all_failed_sweep_has_the_schema_of_a_successful_one(tmp_path):
    scen = write(tmp_path)
    raw_ok, raw_failed = [], []
    sc.sweep(scen, out=tmp_path / "ok", workers=0, samples=2, figures=False,
             on_row=lambda r, f, t: raw_ok.append(r))
    failed = sc.sweep(scen, out=tmp_path / "failed", workers=0, samples=2, time_limit=1e-9,
                      figures=False, on_row=lambda r, f, t: raw_failed.append(r))
    assert failed["error"].str.startswith("timeout").all()  # every run failed
    ok = pq.read_table(tmp_path / "ok" / "runs.parquet")
    bad = pq.read_table(tmp_path / "failed" / "runs.parquet")
    assert ok.column("error").null_count == 2  # every run ran
    for name, typ in EXPECTED_TYPES.items():
        assert _types(ok.schema)[name] == typ, name
        assert _types(bad.schema)[name] == typ, name
    tasks = [n for n in ok.column_names if n.startswith("t_satisfied:")]
    assert tasks and all(_types(ok.schema)[n] == pa.float64() for n in tasks)
    # a reader concatenating the two sweeps needs no casts
    both = pa.concat_tables([ok.select(bad.column_names), bad])
    assert both.num_rows == 4
    # a part file too, and a t_satisfied column that is null in every row is a float one
    store = RunStore(tmp_path / "parts_only")
    never = {**raw_ok[0], "key": "never", **dict.fromkeys(tasks)}
    store.append(never)
    store.append(raw_failed[0])
    part = _types(pq.read_schema(store.parts / "never.parquet"))
    part_failed = _types(pq.read_schema(store.parts / f"{raw_failed[0]['key']}.parquet"))
    for name, typ in EXPECTED_TYPES.items():
        assert part[name] == typ and part_failed[name] == typ, name
    assert all(part[n] == pa.float64() for n in tasks)


def test_param_columns_are_numbers_or_text_whatever_the_mix(tmp_path):
    store = RunStore(tmp_path)
    store.append({"key": "a", "index": 0, "param:n": 3, "param:mix": 1.5,
                  "param:c": json.dumps([1.0, 2.0]), "param:s": None})
    store.append({"key": "b", "index": 1, "param:n": 4.5, "param:mix": "gaussian",
                  "param:c": [3.0, 4.0], "param:s": None})
    table = store.consolidate()
    types = _types(table.schema)
    assert types["param:n"] == pa.float64() and table.column("param:n").to_pylist() == [3, 4.5]
    assert types["param:mix"] == pa.string()
    assert table.column("param:mix").to_pylist() == ["1.5", "gaussian"]
    # an array is JSON text in every row, also one that reached the store as a list
    assert types["param:c"] == pa.string()
    assert [json.loads(v) for v in table.column("param:c").to_pylist()] == [[1, 2], [3, 4]]
    assert types["param:s"] == pa.float64()  # no value at all: not Arrow's null type


def test_a_killed_worker_row_has_the_cells_and_formats_of_a_run_row(tmp_path):
    from distributed import KilledWorker

    data, _, spec = load_sweep(write(tmp_path, TINY_CENTRE))
    jobs = plan_jobs(data, spec, 2, time_limit=1e-9)
    ran = run_job(jobs[0])  # a failed run (past its time limit)
    assert ran["error"].startswith("timeout")
    last_worker = SimpleNamespace(address="tcp://127.0.0.1:1")  # a WorkerState's address
    killed = _error_row(jobs[1], KilledWorker(f"stlcontrol-run-{jobs[1].key}", last_worker, 3))
    assert list(killed) == list(ran)  # same columns, same order
    assert killed["worker_pid"] is None and killed["satisfied"] is False
    assert killed["error"].startswith("KilledWorker")
    for row, job in ((ran, jobs[0]), (killed, jobs[1])):
        assert json.loads(row["param:spec.c"]) == list(job.params["spec.c"])
    store = RunStore(tmp_path / "o")
    store.append(ran)
    store.append(killed)
    ran_part = pq.read_schema(store.parts / f"{ran['key']}.parquet")
    killed_part = pq.read_schema(store.parts / f"{killed['key']}.parquet")
    assert killed_part.equals(ran_part)
    table = store.consolidate({j.key for j in jobs})
    assert table.schema.equals(ran_part)
    cells = table.column("param:spec.c").to_pylist()
    assert [json.loads(c) for c in cells] == [list(j.params["spec.c"]) for j in jobs]


def test_two_sweeps_in_one_directory_keep_their_own_rows(tmp_path):
    scen = write(tmp_path)
    out = tmp_path / "o"
    first = sc.sweep(scen, out=out, workers=0, samples=2, seed=1, figures=False)
    second = sc.sweep(scen, out=out, workers=0, samples=2, seed=2, figures=False)
    assert not set(first["key"]) & set(second["key"])
    runs = pq.read_table(out / "runs.parquet")
    assert sorted(runs.column("key").to_pylist()) == sorted(second["key"])
    others = pq.read_table(out / "other_runs.parquet")
    assert sorted(others.column("key").to_pylist()) == sorted(first["key"])
    # the first study again: every run resumed from the kept rows, none made
    seen = []
    again = sc.sweep(scen, out=out, workers=0, samples=2, seed=1, figures=False,
                     on_row=lambda r, f, t: seen.append(r))
    assert seen == []
    summary = json.loads((out / "summary.json").read_text())
    assert summary["timing"]["runs_executed"] == 0 and summary["resumed_runs"] == 2
    assert again.sort_values("index")["robustness"].tolist() == \
        first.sort_values("index")["robustness"].tolist()
    runs = pq.read_table(out / "runs.parquet")
    assert sorted(runs.column("key").to_pylist()) == sorted(first["key"])
    others = pq.read_table(out / "other_runs.parquet")
    assert sorted(others.column("key").to_pylist()) == sorted(second["key"])
    # no keys given: everything goes to runs.parquet, as before
    assert RunStore(out).consolidate().num_rows == 4
    assert not (out / "other_runs.parquet").exists()


def _dask_jobs(tmp_path, n):
    data, _, spec = load_sweep(write(tmp_path))
    return plan_jobs(data, spec, n)


def _cluster():
    from dask.distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                           dashboard_address=None)
    return cluster, Client(cluster)


def test_a_worker_killed_inside_a_running_task_loses_no_row(tmp_path):
    jobs = _dask_jobs(tmp_path, 6)
    marker = tmp_path / "killed_pid"
    victim = jobs[0].key

    def run(job):  # runs on a worker (a local function: pickled by value)
        import os
        import signal
        import time

        if job.key == victim and not marker.exists():  # its first attempt only
            marker.write_text(str(os.getpid()))
            os.kill(os.getpid(), signal.SIGKILL)
        time.sleep(0.1)
        return {"key": job.key, "index": job.index, "seed": job.seed, "method": job.method,
                "worker_pid": os.getpid(), "satisfied": True, "error": None}

    store = RunStore(tmp_path / "o")
    rows = []

    def record(row):
        store.append(row)
        rows.append(row)

    cluster, client = _cluster()
    with cluster, client:
        execute_dask(jobs, record, client=client, fn=run)
    killed_pid = int(marker.read_text())  # the victim's first attempt did die
    assert sorted(r["index"] for r in rows) == list(range(6))  # one row per job
    # the killed task ran again (Dask reschedules a dead worker's tasks), on another process
    assert all(r["error"] is None for r in rows), [r["error"] for r in rows]
    (again,) = [r for r in rows if r["key"] == victim]
    assert again["worker_pid"] != killed_pid
    table = store.consolidate({j.key for j in jobs})
    assert table.num_rows == 6 and len(set(table.column("key").to_pylist())) == 6


def test_ctrl_c_on_dask_keeps_the_rows_that_finished_meanwhile(tmp_path):
    jobs = _dask_jobs(tmp_path, 3)

    def run(job):
        import time

        time.sleep(0.3)  # one at a time on one worker: they finish 0.3 s apart
        return {"key": job.key, "index": job.index}

    rows = []

    def record(row):
        rows.append(row)
        if len(rows) == 1:
            interrupt.request()  # a Ctrl-C while this row is handled ...
            time.sleep(3.0)  # ... and the other runs finish meanwhile

    from dask.distributed import Client, LocalCluster

    try:
        with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                          dashboard_address=None) as cluster, Client(cluster) as client:
            try:
                execute_dask(jobs, record, client=client, fn=run)
            except KeyboardInterrupt:
                pass
            else:
                raise AssertionError("the interrupt was not raised")
    finally:
        interrupt.clear()
    assert sorted(r["index"] for r in rows) == [0, 1, 2]


def test_a_task_that_kills_every_worker_it_runs_on_is_a_row_of_the_usual_format(tmp_path):
    """Past Dask's allowed failures (0 here) a dead worker's task is a KilledWorker error:
    its row has run_job's columns, in its order, and array values as JSON text."""
    import dask
    import distributed  # noqa: F401  (its config defaults, before we set one of them)

    data, _, spec = load_sweep(write(tmp_path, TINY_CENTRE))
    jobs = plan_jobs(data, spec, 3, time_limit=1e-9)
    victim = jobs[0].key

    def run(job):
        import os
        import signal

        if job.key == victim:  # every attempt
            os.kill(os.getpid(), signal.SIGKILL)
        return {"key": job.key, "index": job.index, "error": None}

    rows = []
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        cluster, client = _cluster()
    with cluster, client:
        execute_dask(jobs, rows.append, client=client, fn=run)
    assert sorted(r["index"] for r in rows) == [0, 1, 2]
    (killed,) = [r for r in rows if r["key"] == victim]
    assert killed["error"].startswith("KilledWorker"), killed["error"]
    ran = run_job(jobs[0])  # the same job as a failed run (past its time limit), here
    assert list(killed) == list(ran)
    assert killed["worker_pid"] is None
    assert killed["param:spec.c"] == ran["param:spec.c"]
    assert json.loads(killed["param:spec.c"]) == list(jobs[0].params["spec.c"])


def test_every_fixed_column_of_a_run_row_has_a_stored_type():
    """A new metric column in run.py needs its Arrow type in store.FIXED_TYPES."""
    from stlcontrol.sweeps.run import METRIC_COLUMNS
    from stlcontrol.sweeps.store import _HEAD, FIXED_TYPES

    assert set(FIXED_TYPES) == {*_HEAD, *METRIC_COLUMNS}
