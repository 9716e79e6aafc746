"""Time the closed loop of the decomposition controller per CBF variant and horizon.

For each ``--cbf`` variant x ``--horizons`` value the scenario is simulated once with
:func:`stlcontrol.runner.run_scenario` (method ``decomposition``) and one row is printed:
set-up time, per-step IPOPT solve time (median, p99, max), wall time of the whole loop, and
the trajectory's metrics (spec satisfied, path length, violating samples, solver failures).
``ratio`` is the row's median solve time over the scenario's own configuration's (its
[controller] cbf and horizon, same step_dt), which is run as a reference even when it is not
asked for.

A configuration that fails the spec (horizon 1 may) is a result, not an error; an exception
while building or running one is caught and printed in its row.

Usage::

    python benchmarks/controller.py [--scenario paper] [--cbf hocbf dcbf]
        [--horizons 1 5 10 20] [--step-dt 0.1] [--json out.json]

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
from stlcontrol.scenario import load_scenario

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


def header_lines(scenario, step_dt: float) -> list[str]:
    proc = platform.processor() or platform.machine()
    model = cpu_model()
    return [
        f"machine: {platform.platform()} | processor: {proc}"
        + (f" | cpu: {model}" if model else "")
        + f" | cpu_count: {os.cpu_count()}",
        f"date: {_dt.datetime.now().astimezone().isoformat(timespec='seconds')}"
        f" | python {platform.python_version()} | casadi {casadi.__version__}"
        f" | numpy {np.__version__}",
        f"scenario: {scenario.name} (t_final {scenario.t_final:g} s, dt {scenario.dt:g} s,"
        f" {int(round(scenario.t_final / scenario.dt))} steps) | step_dt {step_dt:g}"
        f" | method decomposition | one run per row",
    ]


def run_one(scenario, cbf: str, horizon: int, step_dt: float) -> dict:
    row = {"cbf": cbf, "horizon": horizon, "step_dt": step_dt}
    t0 = time.perf_counter()
    try:
        res = run_scenario(scenario, method="decomposition", cbf=cbf, horizon=horizon,
                           step_dt=step_dt)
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
    ("cbf", "cbf", "{}"),
    ("N", "horizon", "{}"),
    ("step_dt", "step_dt", "{:g}"),
    ("setup s", "setup_s", "{:.3f}"),
    ("median ms", "solve_median_ms", "{:.3f}"),
    ("p99 ms", "solve_p99_ms", "{:.3f}"),
    ("max ms", "solve_max_ms", "{:.3f}"),
    ("loop s", "loop_s", "{:.2f}"),
    ("ratio", "ratio_median", "{:.2f}"),
    ("sat", "satisfied", "{}"),
    ("distance", "distance", "{:.2f}"),
    ("viol", "violating_samples", "{}"),
    ("fail", "solver_failures", "{}"),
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
    left = {0}

    def line(vals):
        return "  ".join(v.ljust(w) if i in left else v.rjust(w)
                         for i, (v, w) in enumerate(zip(vals, widths, strict=True)))

    out = [line(titles), line(["-" * w for w in widths])]
    for r, c in zip(rows, cells, strict=True):
        text = line(c)
        if r.get("reference_only"):
            text += "  (reference, not requested)"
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
    ap.add_argument("--scenario", default="paper", help="shipped name or TOML path")
    ap.add_argument("--cbf", nargs="+", default=["hocbf", "dcbf"], choices=["hocbf", "dcbf"])
    ap.add_argument("--horizons", nargs="+", type=int, default=[1, 5, 10, 20])
    ap.add_argument("--step-dt", type=float, default=None,
                    help="prediction step (default: the scenario's [controller] step_dt, "
                         "else its simulation dt)")
    ap.add_argument("--json", metavar="PATH", help="write the rows as a JSON list")
    args = ap.parse_args(argv)

    scenario = load_scenario(args.scenario)
    step_dt = float(args.step_dt if args.step_dt is not None
                    else scenario.controller.get("step_dt", scenario.dt))
    for line in header_lines(scenario, step_dt):
        print(line)
    print(flush=True)

    configs = [(c, int(h)) for c in args.cbf for h in args.horizons]
    # The reference is the scenario's own configuration (what `stlcontrol run` uses).
    ref_key = (scenario.controller.get("cbf", DEFAULT_CBF),
               int(scenario.controller.get("horizon", DEFAULT_HORIZON)))
    plan = list(configs) + ([] if ref_key in configs else [ref_key])
    rows = []
    for i, (cbf, horizon) in enumerate(plan, 1):
        print(f"[{i}/{len(plan)}] {cbf} N={horizon} step_dt={step_dt:g} ...",
              file=sys.stderr, flush=True)
        row = run_one(scenario, cbf, horizon, step_dt)
        row["reference_only"] = (cbf, horizon) not in configs
        rows.append(row)

    ref = next(r for r in rows if (r["cbf"], r["horizon"]) == ref_key)
    ref_median = ref.get("solve_median_ms")
    for r in rows:
        med = r.get("solve_median_ms")
        r["ratio_median"] = (med / ref_median if med is not None and ref_median else None)

    print(format_table(rows))
    print()
    print(f"ratio = row's median solve time / the scenario's configuration's ({ref_key[0]}, "
          f"horizon {ref_key[1]}, step_dt {step_dt:g}); loop s = closed-loop wall time "
          f"(set-up excluded); viol = violating samples; fail = solver failures")
    if ref.get("error") is None:
        share = ref["solve_total_ms"] / 1e3 / ref["loop_s"]
        print(f"reference ({ref_key[0]}, N={ref_key[1]}): solve time "
              f"{ref['solve_total_ms'] / 1e3:.2f} s of {ref['loop_s']:.2f} s loop wall time "
              f"= {share:.1%} of the loop in IPOPT solves ({ref['steps']} steps)")
        ref["solve_share"] = share
    else:
        print(f"reference ({ref_key[0]}, N={ref_key[1]}) failed: {ref['error']}")

    if args.json:
        with open(args.json, "w") as fh:
            json.dump([_json_safe(r) for r in rows], fh, indent=2)
            fh.write("\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
