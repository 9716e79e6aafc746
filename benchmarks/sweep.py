"""Sweep throughput and a noise study on `paper` (a benchmark, not a test).

Four parts, each printed as a table (``--json PATH`` writes them all):

1. throughput: runs per second of the same runs (``paper``, jittered start, no noise) in this
   process, on a Dask LocalCluster of 1 worker and of 2 workers; the ratio to serial;
2. engine overhead: seconds per run of a run that does nothing, serial and on 2 workers;
3. noise study: ``paper`` with Gaussian process noise at several levels, N runs each, success
   rate with its 95% Wilson interval (also drawn to ``--figure``);
4. malloc: seconds per run of the same runs in a fresh process, with glibc's adaptive trim
   threshold and with ``MALLOC_TRIM_THRESHOLD_=65536`` (what Dask's nanny sets for its workers
   unless told otherwise; see ``stlcontrol.sweeps.engine.LOCAL_WORKER_CONFIG``).

    python benchmarks/sweep.py --runs 200 --levels 0,0.05,0.1,0.2 --json out/sweep_bench.json
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import platform
import tempfile
import time

import _report
from stlcontrol.scenario import read_scenario_table
from stlcontrol.sweeps import sweep, wilson_interval
from stlcontrol.sweeps.api import load_sweep, plan_jobs
from stlcontrol.sweeps.engine import execute_dask, execute_serial


def noop(job):
    return {"key": job.key, "index": job.index}


SOLVER: str | None = None  # --solver: the per-step solver of every run (None: the scenario's)


def paper_table(level: float | None, samples: int) -> dict:
    data, _ = read_scenario_table("paper")
    data = copy.deepcopy(data)
    if SOLVER is not None:
        data.setdefault("controller", {})["solver"] = SOLVER
    data["sweep"] = {"samples": samples, "seed": 0, "time_limit": 300.0,
                     "vary": {"x0.x": {"uniform": [-0.5, 0.5]},
                              "x0.y": {"uniform": [-0.5, 0.5]}}}
    if level is not None:
        data["sweep"]["uncertainty"] = {"process_noise": level}
    return data


def throughput(runs: int, modes: tuple[int, ...] = (0, 1, 2)) -> list[dict]:
    """Runs per second of the same sweep in this process (0) and on k workers (k >= 1), each
    from a cold start (the cluster's start and the workers' imports are part of the time)."""
    rows = []
    data = paper_table(None, runs)
    labels = {0: "serial", 1: "1 worker"}
    for label, workers in ((labels.get(k, f"{k} workers"), k) for k in modes):
        with tempfile.TemporaryDirectory() as out:
            t0 = time.perf_counter()
            df = sweep(data, out=out, workers=workers, figures=False)
            wall = time.perf_counter() - t0
        rows.append({"mode": label, "runs": len(df), "wall_s": wall,
                     "runs_per_s": len(df) / wall, "satisfied": int(df["satisfied"].sum())})
    base = rows[0]["runs_per_s"]
    for r in rows:
        r["speedup_vs_serial"] = r["runs_per_s"] / base
    return rows


def overhead(runs: int) -> list[dict]:
    data, _, spec = load_sweep(paper_table(None, runs))
    jobs = plan_jobs(data, spec, runs)
    out = []
    t0 = time.perf_counter()
    execute_serial(jobs, lambda r: None, fn=noop)
    out.append({"mode": "serial", "runs": runs,
                "s_per_run": (time.perf_counter() - t0) / runs})
    t0 = time.perf_counter()
    execute_dask(jobs, lambda r: None, workers=2, fn=noop)
    total = time.perf_counter() - t0
    out.append({"mode": "2 workers (incl. cluster start)", "runs": runs,
                "s_per_run": total / runs})
    import dask
    from dask.distributed import Client, LocalCluster

    from stlcontrol.sweeps.engine import LOCAL_WORKER_CONFIG

    # our workers' settings: a nanny without them would also leave Dask's trim threshold in
    # this process's environment for the clusters started after it
    with dask.config.set(LOCAL_WORKER_CONFIG), \
            LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        t0 = time.perf_counter()
        execute_dask(jobs, lambda r: None, client=client, fn=noop)
        out.append({"mode": "2 workers (cluster running)", "runs": runs,
                    "s_per_run": (time.perf_counter() - t0) / runs})
    return out


def per_run_in_child(runs: int, env: dict[str, str | None]) -> float:
    """Seconds per run of ``runs`` runs of run_job in a fresh Python process with ``env``
    changed (None unsets a variable); the first run (which builds the controller) is not
    counted."""
    import subprocess
    import sys

    child_env = dict(os.environ)
    for k, v in env.items():
        child_env.pop(k, None)
        if v is not None:
            child_env[k] = v
    out = subprocess.run([sys.executable, __file__, "--child-runs", str(runs)], env=child_env,
                         capture_output=True, text=True, check=True).stdout
    return float(out.split()[-1])


def child_runs(runs: int) -> None:
    from stlcontrol.sweeps.run import run_job

    data, _, spec = load_sweep(paper_table(None, runs + 1))
    jobs = plan_jobs(data, spec, runs + 1)
    run_job(jobs[0])
    t0 = time.perf_counter()
    for job in jobs[1:]:
        run_job(job)
    print((time.perf_counter() - t0) / runs)


def malloc(runs: int) -> list[dict]:
    rows = [{"malloc_trim_threshold": label, "runs": runs,
             "s_per_run": per_run_in_child(runs, {"MALLOC_TRIM_THRESHOLD_": value})}
            for label, value in (("glibc adaptive", None), ("65536 (Dask nanny)", "65536"))]
    for r in rows:
        r["ratio_to_adaptive"] = r["s_per_run"] / rows[0]["s_per_run"]
    return rows


def noise_study(levels: list[float], runs: int, workers: int) -> list[dict]:
    rows = []
    for level in levels:
        with tempfile.TemporaryDirectory() as out:
            t0 = time.perf_counter()
            df = sweep(paper_table(level, runs), out=out, workers=workers, figures=False)
            wall = time.perf_counter() - t0
        k, n = int(df["satisfied"].sum()), len(df)
        lo, hi = wilson_interval(k, n)
        viol = df["violating_samples"].fillna(0)
        rows.append({"process_noise": level, "runs": n, "satisfied": k, "success_rate": k / n,
                     "wilson95_lo": lo, "wilson95_hi": hi,
                     "runs_with_violations": int((viol > 0).sum()),
                     "errors": int(df["error"].notna().sum()), "wall_s": wall})
    return rows


def table(title: str, rows: list[dict]) -> None:
    print(f"\n{title}")
    if not rows:
        return
    cols = list(rows[0])
    print(" | ".join(f"{c:>14}" for c in cols))
    for r in rows:
        print(" | ".join(f"{r[c]:>14.4g}" if isinstance(r[c], float) else f"{r[c]!s:>14}"
                         for c in cols))


TITLES = {
    "throughput": "Throughput (paper, jittered start, no noise, each mode from a cold start)",
    "overhead": "Engine overhead per run (a run that does nothing)",
    "malloc": "Seconds per run in one fresh process, by glibc's trim threshold",
    "noise": "paper under Gaussian process noise",
}


def markdown(rows: list[dict]) -> str:
    """A part's rows as a markdown table (columns: the rows' keys)."""
    if not rows:
        return "(no rows)"
    cols = list(rows[0])
    body = [[_report.cell(r[c], "{:.4g}") for c in cols] for r in rows]
    right = [i for i, c in enumerate(cols) if isinstance(rows[0][c], (int, float))]
    return _report.markdown_table(cols, body, right)


def figure(rows: list[dict], path: str) -> None:
    from matplotlib.figure import Figure

    ax = Figure(figsize=(6, 4)).add_subplot()
    x = [r["process_noise"] for r in rows]
    y = [r["success_rate"] for r in rows]
    err = [[r["success_rate"] - r["wilson95_lo"] for r in rows],
           [r["wilson95_hi"] - r["success_rate"] for r in rows]]
    ax.errorbar(x, y, yerr=err, fmt="o-", capsize=3, color="#7570b3")
    ax.set_xlabel("process noise std per state (m/s, m/s^2)")
    ax.set_ylabel("success rate (95% Wilson interval)")
    ax.set_ylim(-0.05, 1.05)
    ax.set_title(f"paper: success rate under process noise ({rows[0]['runs']} runs each)")
    ax.grid(alpha=0.3)
    ax.figure.savefig(path, dpi=120, bbox_inches="tight")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--throughput-runs", type=int, default=20)
    ap.add_argument("--modes", default="0,1,2",
                    help="throughput modes: 0 = in this process, k = a LocalCluster of k workers")
    ap.add_argument("--overhead-runs", type=int, default=200)
    ap.add_argument("--runs", type=int, default=200, help="runs per noise level")
    ap.add_argument("--levels", default="0,0.05,0.1,0.2")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--malloc-runs", type=int, default=6)
    ap.add_argument("--skip", default="", help="comma list of parts to skip: "
                    "throughput,overhead,noise,malloc")
    ap.add_argument("--child-runs", type=int, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--solver", default=None, choices=["ipopt", "sqp"],
                    help="per-step solver of every run (default: the scenario's, IPOPT)")
    ap.add_argument("--json", default=None)
    ap.add_argument("--markdown", default=None,
                    help="write the parts' tables as a markdown file (e.g. docs/tables/sweep.md)")
    ap.add_argument("--figure", default="sweep_noise.png")
    args = ap.parse_args()
    if args.child_runs is not None:
        child_runs(args.child_runs)
        return
    global SOLVER
    SOLVER = args.solver
    skip = set(filter(None, args.skip.split(",")))
    print(f"machine: {platform.node()} {platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}; solver: {SOLVER or 'the scenario own (ipopt)'}")
    report = {}
    if "throughput" not in skip:
        report["throughput"] = throughput(args.throughput_runs,
                                          tuple(int(k) for k in args.modes.split(",")))
        table("throughput (paper, jittered start, no noise)", report["throughput"])
    if "overhead" not in skip:
        report["overhead"] = overhead(args.overhead_runs)
        table("engine overhead per run (a run that does nothing)", report["overhead"])
    if "malloc" not in skip:
        report["malloc"] = malloc(args.malloc_runs)
        table("seconds per run in one process, by glibc trim threshold", report["malloc"])
    if "noise" not in skip:
        levels = [float(v) for v in args.levels.split(",")]
        report["noise"] = noise_study(levels, args.runs, args.workers)
        table("paper under process noise", report["noise"])
        figure(report["noise"], args.figure)
        print(f"figure: {args.figure}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(report, fh, indent=2)
    if args.markdown:
        tables = [f"**{TITLES[part]}**\n\n" + markdown(rows) for part, rows in report.items()]
        _report.write_markdown(args.markdown, _report.command(__file__), *tables,
                               notes=[f"Per-step solver: {SOLVER or 'the scenario own (ipopt)'};"
                                      f" noise study on {args.workers} workers."])


if __name__ == "__main__":
    main()
