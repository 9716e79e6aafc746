"""stlpy's benchmark suite (the shipped ``stlpy-*`` scenarios), every method, one table.

    python benchmarks/stlpy_suite.py                          # all six scenarios, all methods
    python benchmarks/stlpy_suite.py --methods decomposition --json out/stlpy.json
    python benchmarks/stlpy_suite.py --scenarios stlpy-reach-avoid --milp-time-limit 30

The MILP runs only on the scenarios with linear dynamics (the double-integrator ones). A
scenario a method refuses (e.g. a formula outside the controller's fragment) gets a row with
the refusal instead of numbers. Total time is set-up plus closed loop, as in
``benchmarks/compare.py``; satisfaction, robustness and violating samples are measured on the
simulated trajectory with the semantics module. The machines are noisy: compare within a run.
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
from stlcontrol.errors import STLError  # noqa: E402
from stlcontrol.runner import METHODS, run_scenario  # noqa: E402
from stlcontrol.scenario import load_scenario, shipped_scenarios  # noqa: E402

SUITE = tuple(n for n in shipped_scenarios() if n.startswith("stlpy-"))


def run_one(name: str, method: str, milp_time_limit: float | None) -> dict:
    """One (scenario, method) row; a refusal or an error is recorded, not raised."""
    row = {"scenario": name, "method": method}
    try:
        scen = load_scenario(name)
        if method == "milp" and scen.system().linear is None:
            return {**row, "skipped": "nonlinear dynamics (the MILP needs linear ones)"}
        overrides = {}
        if method == "milp" and milp_time_limit is not None:
            overrides["time_limit"] = milp_time_limit
        res = run_scenario(scen, method, **overrides)
    except (STLError, ValueError) as exc:
        return {**row, "skipped": str(exc).splitlines()[0][:160]}
    m = res.metrics
    return {**row,
            "satisfied": bool(m.satisfied),
            "robustness": float(m.robustness["standard"]),
            "violating_samples": int(m.violating_samples),
            "distance": float(m.distance),
            "solver_failures": int(m.solver_failures),
            "total_time_s": float(res.wall_time_s + res.setup_time_s),
            "median_step_ms": float(m.solve_time_ms["median"])}


def table(rows: list[dict]) -> str:
    head = (f"{'scenario':28s} {'method':14s} {'sat':>4s} {'rho':>8s} {'viol':>5s} "
            f"{'dist':>7s} {'fail':>5s} {'total s':>8s}")
    out = [head, "-" * len(head)]
    for r in rows:
        if "skipped" in r:
            out.append(f"{r['scenario']:28s} {r['method']:14s} skipped: {r['skipped']}")
            continue
        out.append(f"{r['scenario']:28s} {r['method']:14s} "
                   f"{'yes' if r['satisfied'] else 'NO':>4s} {r['robustness']:8.3f} "
                   f"{r['violating_samples']:5d} {r['distance']:7.2f} "
                   f"{r['solver_failures']:5d} {r['total_time_s']:8.2f}")
    return "\n".join(out)


MD_COLUMNS = [
    ("scenario", "scenario", "{}"),
    ("method", "method", "{}"),
    ("satisfied", "satisfied", "{}"),
    ("rho", "robustness", "{:.3f}"),
    ("violating", "violating_samples", "{}"),
    ("distance", "distance", "{:.2f}"),
    ("failures", "solver_failures", "{}"),
    ("total s", "total_time_s", "{:.2f}"),
]


def markdown(rows: list[dict]) -> str:
    """The table as markdown; a refusal is a row whose outcome cells say why."""
    shown = [r if "skipped" not in r else
             {"scenario": r["scenario"], "method": r["method"],
              "satisfied": f"skipped: {r['skipped']}"} for r in rows]
    return _report.table_from_columns(MD_COLUMNS, shown, right=[3, 4, 5, 6, 7])


LEGEND = ("rho: standard robustness of the spec on the simulated trajectory; violating:"
          " samples violating an Always task; failures: steps whose solve failed; total s:"
          " set-up plus closed loop. A skipped row is a method refusing the scenario, with"
          " its reason.")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default=",".join(SUITE))
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--milp-time-limit", type=float, default=None,
                    help="override each scenario's [milp] time_limit (s)")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--markdown", type=Path, default=None,
                    help="write the table as a markdown file (e.g. docs/tables/stlpy_suite.md)")
    args = ap.parse_args(argv)
    names = [s.strip() for s in args.scenarios.split(",") if s.strip()]
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    print(f"machine: {platform.platform()} | {platform.processor()} | cpus {os.cpu_count()}")
    print(f"date: {datetime.datetime.now().isoformat(timespec='seconds')}")
    rows = []
    for name in names:
        for method in methods:
            print(f"running {name} / {method} ...", file=sys.stderr, flush=True)
            rows.append(run_one(name, method, args.milp_time_limit))
    print()
    print(table(rows))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=2) + "\n")
        print(f"wrote {args.json}")
    if args.markdown:
        _report.write_markdown(args.markdown, _report.command(__file__, argv), markdown(rows),
                               notes=[LEGEND])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
