"""The MILP baseline in MPC mode on a scenario: one receding-horizon re-solve per grid step.

    python benchmarks/milp_mpc.py                                  # paper, 20 s horizon
    python benchmarks/milp_mpc.py --mpc-horizon 30 --solve-time-limit 20 --json out/mpc.json
    python benchmarks/milp_mpc.py --also-open-loop                 # plus the open-loop plan

The re-solves use the scenario's [milp] table except ``then`` (``--then``, default none: the
first phase only, which stops when HiGHS proves the margin optimal or at the time limit).

Every grid step (the scenario's [milp] grid_dt) re-solves the MILP with the measured states at
the past grid times fixed and ``--mpc-horizon`` seconds planned ahead (predicates later than
that are treated as satisfiable, so recursive feasibility is not guaranteed). The trajectory
is the closed loop through the true dynamics at the simulation step; satisfaction, violating
samples and distance are measured on it (stlcontrol.sim.metrics). Per-solve times are the
HiGHS times of the re-solves; total is set-up plus the whole closed loop.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

import _report  # noqa: E402
from stlcontrol.runner import run_scenario  # noqa: E402
from stlcontrol.scenario import load_scenario  # noqa: E402


def run(scen, mode: str, overrides: dict) -> dict:
    res = run_scenario(scen, "milp", mode=mode, **overrides)
    m = res.metrics
    solves = res.final_state.solves
    times = np.array([s.solve_time_s for s in solves])
    found = [s.has_solution for s in solves]
    return {
        "mode": mode,
        "satisfied": bool(m.satisfied),
        "robustness": float(m.robustness["standard"]),
        "violating_samples": int(m.violating_samples),
        "distance": float(m.distance),
        "solves": len(solves),
        "solves_without_solution": int(len(found) - sum(found)),
        "solve_s_median": float(np.median(times)),
        "solve_s_max": float(np.max(times)),
        "solve_s_sum": float(np.sum(times)),
        "setup_s": float(res.setup_time_s),
        "total_time_s": float(res.wall_time_s + res.setup_time_s),
        "first_solve": res.solver_info if mode == "open_loop" else solves[0].solver_info(),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="paper")
    ap.add_argument("--mpc-horizon", type=float, default=20.0,
                    help="seconds planned ahead at each re-solve (a multiple of grid_dt)")
    ap.add_argument("--solve-time-limit", type=float, default=10.0,
                    help="HiGHS time limit of each MPC re-solve (s)")
    ap.add_argument("--then", choices=("none", "input"), default="none",
                    help="second phase of each re-solve (default none: with 'input' every"
                         " re-solve runs to its time limit)")
    ap.add_argument("--also-open-loop", action="store_true",
                    help="also run the open-loop plan (one whole-horizon solve)")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--markdown", type=Path, default=None,
                    help="write the table as a markdown file (e.g. docs/tables/milp_mpc.md)")
    args = ap.parse_args(argv)

    scen = load_scenario(args.scenario)
    print(f"machine: {platform.platform()} | {platform.processor()} | cpus {os.cpu_count()}")
    print(f"date: {datetime.datetime.now().isoformat(timespec='seconds')} | scenario "
          f"{scen.name} | T {scen.t_final:g} s, dt {scen.dt:g} s | [milp] {scen.milp}")
    rows = []
    then = None if args.then == "none" else args.then
    mpc = {"mpc_horizon": args.mpc_horizon, "time_limit": args.solve_time_limit, "then": then}
    print(f"running mpc (horizon {args.mpc_horizon:g} s, {args.solve_time_limit:g} s per"
          " solve) ...", file=sys.stderr, flush=True)
    rows.append(run(scen, "mpc", mpc))
    if args.also_open_loop:
        print("running open loop ...", file=sys.stderr, flush=True)
        rows.append(run(scen, "open_loop", {}))
    print()
    print(f"{'mode':10s} {'sat':>4s} {'rho':>7s} {'viol':>5s} {'dist':>7s} {'solves':>6s} "
          f"{'no sol':>6s} {'med s':>7s} {'max s':>7s} {'sum s':>8s} {'total s':>8s}")
    for r in rows:
        print(f"{r['mode']:10s} {'yes' if r['satisfied'] else 'NO':>4s} "
              f"{r['robustness']:7.3f} {r['violating_samples']:5d} {r['distance']:7.2f} "
              f"{r['solves']:6d} {r['solves_without_solution']:6d} {r['solve_s_median']:7.2f} "
              f"{r['solve_s_max']:7.2f} {r['solve_s_sum']:8.2f} {r['total_time_s']:8.2f}")
    print("\nmed/max/sum s: HiGHS time per solve; total s: set-up plus the closed loop")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"args": vars(args) | {"json": str(args.json)},
                                         "rows": rows}, indent=2) + "\n")
        print(f"wrote {args.json}")
    if args.markdown:
        cols = [("mode", "mode", "{}"), ("satisfied", "satisfied", "{}"),
                ("rho", "robustness", "{:.3f}"), ("violating", "violating_samples", "{}"),
                ("distance", "distance", "{:.2f}"), ("solves", "solves", "{}"),
                ("without solution", "solves_without_solution", "{}"),
                ("median solve s", "solve_s_median", "{:.2f}"),
                ("max solve s", "solve_s_max", "{:.2f}"), ("sum solve s", "solve_s_sum", "{:.2f}"),
                ("total s", "total_time_s", "{:.2f}")]
        _report.write_markdown(
            args.markdown, _report.command(__file__, argv),
            _report.table_from_columns(cols, rows, right=range(2, 11)),
            notes=[f"Scenario {scen.name}; solve times are HiGHS's per re-solve; total s is"
                   " set-up plus the closed loop."])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
