"""Every method on one scenario: time to a whole trajectory and whether it satisfies the spec.

    python benchmarks/compare.py                        # paper, all methods
    python benchmarks/compare.py --methods decomposition,milp --milp-time-limit 120
    python benchmarks/compare.py --json out/compare_bench.json
    python benchmarks/compare.py --methods decomposition,cbf_only,robustness --preset paper-pure

Total time is the wall time from nothing to the whole trajectory: controller set-up (NLP
construction, MILP encoding) plus the closed loop (every NLP solve, or the MILP solve and the
replay through the true dynamics). Satisfaction is measured on the simulated trajectory.
Ratios are against the decomposition controller in the same run (the machines are noisy).
Every NLP method runs with the scenario's shared settings (``--preset shared``) or in the
paper's pure form without the motion cost (``--preset paper-pure``); the settings in which a
method differs from the decomposition are printed under the table.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

import _report  # noqa: E402
from stlcontrol.report.tables import settings_differences  # noqa: E402
from stlcontrol.runner import METHODS, PRESET_NAMES, method_label, run_scenario  # noqa: E402
from stlcontrol.scenario import load_scenario  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="paper")
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--milp-time-limit", type=float, default=None,
                    help="override the scenario's [milp] time_limit (s)")
    ap.add_argument("--preset", choices=PRESET_NAMES, default="shared")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--markdown", type=Path, default=None,
                    help="write the table and the settings as a markdown file"
                         " (e.g. docs/tables/compare_paper.md)")
    args = ap.parse_args(argv)

    scen = load_scenario(args.scenario)
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    print(f"machine: {platform.platform()} | {platform.processor()} | cpus {os.cpu_count()}")
    print(f"date: {datetime.datetime.now().isoformat(timespec='seconds')} | scenario "
          f"{scen.name} | T {scen.t_final:g} s, dt {scen.dt:g} s")
    rows = []
    results = {}
    for method in methods:
        overrides = {}
        if method == "milp" and args.milp_time_limit is not None:
            overrides["time_limit"] = args.milp_time_limit
        print(f"running {method} ...", file=sys.stderr, flush=True)
        res = run_scenario(scen, method, preset=args.preset, **overrides)
        label = method_label(method, args.preset)
        results[label] = res
        m = res.metrics
        rows.append({
            "method": label,
            "total_time_s": res.wall_time_s + res.setup_time_s,
            "setup_s": res.setup_time_s,
            "satisfied": m.satisfied,
            "robustness": m.robustness["standard"],
            "violating_samples": m.violating_samples,
            "distance": m.distance,
            "solver_failures": m.solver_failures,
            "median_step_ms": m.solve_time_ms["median"],
            "task_times": {k: v.satisfied_at for k, v in m.task_times.items()},
            "time_to_first_plan_s": res.solver_info.get("time_to_first_plan_s"),
            "settings": res.settings,
        })
    ref = next((r["total_time_s"] for r in rows if r["method"].startswith("decomposition")),
               None)
    print()
    print(f"{'method':18s} {'total s':>9s} {'setup s':>8s} {'x decomp':>9s} {'sat':>4s} "
          f"{'rho':>8s} {'viol':>5s} {'dist':>7s} {'fail':>5s}")
    for r in rows:
        ratio = f"{r['total_time_s'] / ref:9.1f}" if ref else f"{'-':>9s}"
        print(f"{r['method']:18s} {r['total_time_s']:9.2f} {r['setup_s']:8.2f} {ratio} "
              f"{'yes' if r['satisfied'] else 'NO':>4s} {r['robustness']:8.3f} "
              f"{r['violating_samples']:5d} {r['distance']:7.2f} {r['solver_failures']:5d}")
    print("\nx decomp = total time / the decomposition controller's total time, same run")
    for r in rows:
        times = ", ".join(f"{k} {'-' if v is None else format(v, 'g')}"
                          for k, v in r["task_times"].items())
        first = r["time_to_first_plan_s"]
        extra = "" if first is None else f"; time to first plan {first:.1f} s"
        print(f"{r['method']}: task times [s] {times}{extra}")
    print(f"settings (preset {args.preset}):")
    for line in settings_differences(results):
        print(f"  {line}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=2) + "\n")
        print(f"wrote {args.json}")
    if args.markdown:
        _report.write_markdown(args.markdown, _report.command(__file__, argv),
                               markdown(rows, ref),
                               notes=["Task times: the first sample at which each task is met;"
                                      " total s: set-up plus closed loop (the MILP: encoding,"
                                      " solve to its time limit, replay); x decomp: total time"
                                      " over the decomposition's, same run. Settings in which"
                                      " a method differs from the decomposition:",
                                      "\n".join(f"- {line}" for line in
                                                settings_differences(results)),
                                      *(f"{r['method']}: first plan whose replay satisfies"
                                        f" the spec after {r['time_to_first_plan_s']:.2f} s"
                                        " (`time_to_first_plan_s`)." for r in rows
                                        if r["time_to_first_plan_s"] is not None)])
    return 0


def markdown(rows: list[dict], ref: float | None) -> str:
    """The comparison as a markdown table, one column per task time."""
    tasks = list(dict.fromkeys(k for r in rows for k in r["task_times"]))
    titles = ["method", *(f"t({k}) s" for k in tasks), "satisfied", "rho", "violating",
              "distance", "median step ms", "total s", "x decomp"]
    body = []
    for r in rows:
        ratio = r["total_time_s"] / ref if ref else None
        body.append([r["method"], *(_report.cell(r["task_times"].get(k), "{:g}")
                                    for k in tasks),
                     _report.cell(r["satisfied"]), _report.cell(r["robustness"], "{:.4f}"),
                     _report.cell(r["violating_samples"]), _report.cell(r["distance"], "{:.2f}"),
                     _report.cell(None if r["method"] == "milp" else r["median_step_ms"],
                                  "{:.2f}"),
                     _report.cell(r["total_time_s"], "{:.2f}"), _report.cell(ratio, "{:.2f}")])
    n = len(tasks)
    return _report.markdown_table(titles, body, right=[*range(1, n + 1), *range(n + 2, n + 8)])


if __name__ == "__main__":
    raise SystemExit(main())
