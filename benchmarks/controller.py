"""Time the closed loop of the decomposition controller per scenario, solver, CBF and horizon.

For each ``--scenarios`` x ``--cbf`` x ``--horizons`` x ``--solvers`` value the scenario is
simulated once with :func:`stlcontrol.runner.run_scenario` (method ``decomposition``) and one
row is printed: set-up time, per-step solve time (median, p99, max, total), wall time of the
whole loop, and the trajectory's outcome beside the times (spec satisfied, violating
samples, solver failures, path length). ``speedup`` is the IPOPT row's median solve time over
the row's, for the same scenario, CBF and horizon (1.00 on the IPOPT rows).

Without ``--cbf`` / ``--horizons`` each scenario runs with its own [controller] cbf and
horizon; ``--step-dt`` overrides every scenario's prediction step. The default scenarios are
``paper``, ``warehouse``, ``unicycle`` and every shipped scenario whose name starts with
``stlpy``.

A configuration that fails the spec (horizon 1 may) is a result, not an error; an exception
while building or running one is caught and printed in its row.

Usage::

    python benchmarks/controller.py [--scenarios paper warehouse unicycle]
        [--solvers ipopt sqp] [--cbf hocbf dcbf] [--horizons 5 10 20] [--step-dt 0.2]
        [--json out.json]

Times are from one run each on a possibly shared machine: compare ratios, not absolutes.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import os
import platform
import sys
import time
import traceback

import casadi
import numpy as np

from stlcontrol.runner import run_scenario
from stlcontrol.scenario import load_scenario, shipped_scenarios

DEFAULT_CBF = "hocbf"
DEFAULT_HORIZON = 10


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return ""


def default_scenarios() -> list[str]:
    """paper, warehouse, unicycle and the shipped stlpy-* scenarios (where they exist)."""
    shipped = shipped_scenarios()
    return ([n for n in ("paper", "warehouse", "unicycle") if n in shipped]
            + [n for n in shipped if n.startswith("stlpy")])


def header_lines() -> list[str]:
    proc = platform.processor() or platform.machine()
    model = cpu_model()
    return [
        f"machine: {platform.platform()} | processor: {proc}"
        + (f" | cpu: {model}" if model else "")
        + f" | cpu_count: {os.cpu_count()}",
        f"date: {_dt.datetime.now().astimezone().isoformat(timespec='seconds')}"
        f" | python {platform.python_version()} | casadi {casadi.__version__}"
        f" | numpy {np.__version__}",
        "method decomposition | one run per row",
    ]


def scenario_line(scenario) -> str:
    c = scenario.program_config()  # the file's values, the rest from control/defaults.py
    return (f"scenario {scenario.name}: t_final {scenario.t_final:g} s, dt {scenario.dt:g} s,"
            f" {int(round(scenario.t_final / scenario.dt))} steps; own cbf"
            f" {c.cbf}, horizon {c.horizon}, step_dt {c.step_dt:g}")


def run_one(scenario, solver: str, cbf: str, horizon: int, step_dt: float) -> dict:
    row = {"scenario": scenario.name, "solver": solver, "cbf": cbf, "horizon": horizon,
           "step_dt": step_dt}
    t0 = time.perf_counter()
    try:
        res = run_scenario(scenario, method="decomposition", cbf=cbf, horizon=horizon,
                           step_dt=step_dt, solver=solver)
        m = res.metrics
    except Exception as exc:  # a failing configuration is a row, not the end of the run
        traceback.print_exc(file=sys.stderr)
        row.update(error=f"{type(exc).__name__}: {exc}",
                   elapsed_s=time.perf_counter() - t0)
        return row
    st = m.solve_time_ms
    row.update(
        setup_s=float(res.setup_time_s),
        solve_median_ms=st["median"],
        solve_p99_ms=st["p99"],
        solve_max_ms=st["max"],
        solve_total_ms=st["total"],
        loop_s=float(res.wall_time_s),
        steps=len(res.steps),
        satisfied=bool(m.satisfied),
        robustness=float(m.robustness["standard"]),
        distance=float(m.distance),
        violating_samples=int(m.violating_samples),
        solver_failures=int(m.solver_failures),
        max_slack=float(m.max_slack),
        error=None,
    )
    return row


COLUMNS = [
    # (title, key, format)
    ("scenario", "scenario", "{}"),
    ("solver", "solver", "{}"),
    ("cbf", "cbf", "{}"),
    ("N", "horizon", "{}"),
    ("step_dt", "step_dt", "{:g}"),
    ("setup s", "setup_s", "{:.2f}"),
    ("median ms", "solve_median_ms", "{:.3f}"),
    ("p99 ms", "solve_p99_ms", "{:.3f}"),
    ("max ms", "solve_max_ms", "{:.2f}"),
    ("total s", "solve_total_s", "{:.3f}"),
    ("loop s", "loop_s", "{:.2f}"),
    ("speedup", "speedup", "{:.1f}"),
    ("sat", "satisfied", "{}"),
    ("viol", "violating_samples", "{}"),
    ("fail", "solver_failures", "{}"),
    ("distance", "distance", "{:.2f}"),
]


def _cell(row: dict, key: str, fmt: str) -> str:
    v = row.get(key)
    if v is None:
        return "-"
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    if isinstance(v, bool):
        return "yes" if v else "NO"
    return fmt.format(v)


def format_table(rows: list[dict]) -> str:
    cells = [[_cell(r, key, fmt) for _, key, fmt in COLUMNS] for r in rows]
    titles = [t for t, _, _ in COLUMNS]
    widths = [max(len(titles[i]), *(len(c[i]) for c in cells)) for i in range(len(titles))]
    left = {0, 1, 2}

    def line(vals):
        return "  ".join(v.ljust(w) if i in left else v.rjust(w)
                         for i, (v, w) in enumerate(zip(vals, widths, strict=True)))

    out = [line(titles), line(["-" * w for w in widths])]
    for r, c in zip(rows, cells, strict=True):
        text = line(c)
        if r.get("reference_only"):
            text += "  (IPOPT reference, not requested)"
        if r.get("error"):
            text += f"  ERROR {r['error']}"
        out.append(text)
    return "\n".join(out)


def _json_safe(obj):
    """Non-finite floats as null, so the file is strict JSON."""
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenarios", nargs="+", default=None,
                    help="shipped names or TOML paths (default: paper warehouse unicycle"
                         " stlpy-*)")
    ap.add_argument("--solvers", nargs="+", default=["ipopt", "sqp"], choices=["ipopt", "sqp"])
    ap.add_argument("--cbf", nargs="+", default=None, choices=["hocbf", "dcbf"],
                    help="CBF variants (default: each scenario's own)")
    ap.add_argument("--horizons", nargs="+", type=int, default=None,
                    help="horizons in steps (default: each scenario's own)")
    ap.add_argument("--step-dt", type=float, default=None,
                    help="prediction step (default: each scenario's [controller] step_dt, "
                         "else its simulation dt)")
    ap.add_argument("--json", metavar="PATH", help="write the rows as a JSON list")
    args = ap.parse_args(argv)

    for line in header_lines():
        print(line)
    scenarios = [load_scenario(n) for n in (args.scenarios or default_scenarios())]
    for scen in scenarios:
        print(scenario_line(scen))
    print(flush=True)

    plan = []
    for scen in scenarios:
        # the scenario's own settings, with the values it leaves out chosen from the problem
        # (control/defaults.py), exactly as `stlcontrol run` uses them
        own = scen.program_config()
        step_dt = float(args.step_dt if args.step_dt is not None else own.step_dt)
        for cbf in args.cbf or [own.cbf]:
            for horizon in args.horizons or [int(own.horizon)]:
                # IPOPT first: the reference of the speedup column (run even when not asked)
                for solver in ["ipopt"] + [s_ for s_ in args.solvers if s_ != "ipopt"]:
                    plan.append((scen, solver, cbf, int(horizon), step_dt,
                                 solver not in args.solvers))
    rows = []
    for i, (scen, solver, cbf, horizon, step_dt, ref_only) in enumerate(plan, 1):
        print(f"[{i}/{len(plan)}] {scen.name} {solver} {cbf} N={horizon} step_dt={step_dt:g}"
              " ...", file=sys.stderr, flush=True)
        row = run_one(scen, solver, cbf, horizon, step_dt)
        row["reference_only"] = ref_only
        rows.append(row)

    by_key = {(r["scenario"], r["cbf"], r["horizon"], r["step_dt"]): r
              for r in rows if r["solver"] == "ipopt"}
    for r in rows:
        ref = by_key.get((r["scenario"], r["cbf"], r["horizon"], r["step_dt"]), {})
        med, ref_med = r.get("solve_median_ms"), ref.get("solve_median_ms")
        r["speedup"] = ref_med / med if med and ref_med else None
        if r.get("solve_total_ms") is not None:
            r["solve_total_s"] = r["solve_total_ms"] / 1e3

    print(format_table(rows))
    print()
    print("median/p99/max ms = per-step solve time; total s = sum of the solve times; loop s ="
          " closed-loop wall time (set-up excluded); speedup = IPOPT's median / the row's"
          " (same scenario, cbf, N); viol = violating samples; fail = solver failures;"
          " distance = path length")
    for r in rows:
        if r.get("error") is None and r.get("loop_s"):
            share = r["solve_total_ms"] / 1e3 / r["loop_s"]
            r["solve_share"] = share

    if args.json:
        with open(args.json, "w") as fh:
            json.dump([_json_safe(r) for r in rows], fh, indent=2)
            fh.write("\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
