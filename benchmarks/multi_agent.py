"""Teams of N double integrators or unicycles on random instances (stlcontrol.team.problems):
success rate, team step time and least separation by family, model and N, decentralised
controller (and the centralised baseline at small N, double integrators only).

Instance ``(family, N, seed)`` for seeds ``S .. S + count - 1`` (default S = 1,000,000: the
held-out range of stlcontrol.problems; tune on ``--seed 0``, the tuning range 0..9999).
``success``: every task satisfied (robustness >= 0 at time 0 of each agent's formula, each
pair task, each cover point), 0 collisions (no pair closer than the separation d at the
samples or between them: exact for double integrators, on 20 sub-steps of the exact arcs
for unicycles) and 0 solver failures.

The team step time is the wall time of one call of the whole team's controller (every
agent's targets, nominal inputs, neighbour search and QPs), on one core, sequentially.

Controllers: ``decentralised`` (the default nominal and safety filter), ``program`` (the
same controller with ``nominal = "program"``: every agent's input from its per-agent step
program on the SQP path, stlcontrol.team.program; compiled before the first step,
``program_codegen = "wait"``, so the times are of the compiled program), ``centralised``
and ``milp`` (the baselines).

Usage::

    python benchmarks/multi_agent.py                       # every family, N = 4 .. 100
    python benchmarks/multi_agent.py --families cover,seq --ns 4,16 --count 3
    python benchmarks/multi_agent.py --models double_integrator,unicycle --count 3
    python benchmarks/multi_agent.py --json /tmp/ma.json --markdown docs/tables/multi_agent.md
    python benchmarks/multi_agent.py --controllers decentralised,program --ns 4,8,16,32,100
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import command, machine, table_from_columns, write_markdown  # noqa: E402
from stlcontrol.team import build_team_controller, parse_team_scenario, simulate_team  # noqa: E402
from stlcontrol.team.milp import solve_stacked_milp  # noqa: E402
from stlcontrol.team.problems import FAMILIES, MODELS, SPACING, team_instance  # noqa: E402

HELD_OUT_START = 1_000_000


def _ints(text: str) -> list[int]:
    return [int(v) for v in text.split(",") if v]


CONTROLLERS = ("decentralised", "program", "centralised", "milp")


def run_one(family: str, n: int, seed: int, controller: str = "decentralised",
            spacing: float = SPACING, model: str = "double_integrator",
            milp_time_limit: float = 60.0, milp_threads: int | None = 1,
            milp_box: str = "tasks") -> dict:
    table = team_instance(family, n, seed, spacing, model=model)
    scen = parse_team_scenario(table, table["name"])
    t0 = time.perf_counter()
    plan_s = float("nan")
    milp_info: dict = {}
    if controller == "milp":
        out = solve_stacked_milp(scen, time_limit=milp_time_limit, threads=milp_threads,
                                 box=milp_box)
        res = out.replay
        plan_s = out.time_to_first_plan_s
        ok = out.success
        has_plan = out.has_plan
        milp_info = out.info
    else:
        overrides = ({"nominal": "program", "program_codegen": "wait"}
                     if controller == "program" else {})
        ctrl = build_team_controller(scen, centralised=controller == "centralised",
                                     **overrides)
        res = simulate_team(scen, ctrl)
        ok = bool(res.satisfied and res.solver_failures == 0)
        has_plan = True
    m = res.metrics()
    steps = controller != "milp"   # the MILP's replay has no controller steps to time
    nan = float("nan")
    return {"family": family, "model": model, "n": len(scen.team), "seed": seed,
            "controller": controller, "success": ok,
            "tasks": m["tasks"], "tasks_satisfied": m["tasks_satisfied"],
            # without a plan the MILP's replay stands still: no distance to report
            "min_distance": m["min_distance"] if has_plan else nan,
            "separation": m["separation"], "collisions": res.collisions,
            "solver_failures": m["solver_failures"],
            "relaxed_qps": m["relaxed_qps"],
            "step_median_ms": 1e3 * m["step_time_median_s"] if steps else nan,
            "step_p95_ms": 1e3 * float(np.percentile(res.step_times_s, 95)) if steps else nan,
            "step_max_ms": 1e3 * m["step_time_max_s"] if steps else nan,
            "steps": len(res.step_times_s), "first_plan_s": plan_s,
            "run_s": time.perf_counter() - t0, "milp": milp_info}


def _median_or_dash(values, fmt: str) -> str:
    """The median of the finite values, formatted; "-" when there are none."""
    v = [x for x in values if np.isfinite(x)]
    return fmt.format(float(np.median(v))) if v else "-"


def _max_or_dash(values, fmt: str) -> str:
    v = [x for x in values if np.isfinite(x)]
    return fmt.format(float(np.max(v))) if v else "-"


def _min_or_dash(values, fmt: str) -> str:
    v = [x for x in values if np.isfinite(x)]
    return fmt.format(float(np.min(v))) if v else "-"


def summarise(rows: list[dict]) -> list[dict]:
    out = []
    keys = sorted({(r["model"], r["family"], r["n"], r["controller"]) for r in rows},
                  key=lambda k: (MODELS.index(k[0]), FAMILIES.index(k[1]), k[2],
                                 CONTROLLERS.index(k[3])))
    for model, fam, n, ctrl in keys:
        rs = [r for r in rows if r["model"] == model and r["family"] == fam and r["n"] == n
              and r["controller"] == ctrl]
        out.append({
            "model": model, "family": fam, "n": n, "controller": ctrl, "instances": len(rs),
            "success": f"{sum(r['success'] for r in rs)}/{len(rs)}",
            "success_rate": sum(r["success"] for r in rs) / len(rs),
            "first_plan_s": _median_or_dash([r["first_plan_s"] for r in rs], "{:.1f}"),
            "step_median_ms": _median_or_dash([r["step_median_ms"] for r in rs], "{:.2f}"),
            "step_p95_ms": _median_or_dash([r["step_p95_ms"] for r in rs], "{:.2f}"),
            "step_max_ms": _max_or_dash([r["step_max_ms"] for r in rs], "{:.1f}"),
            "min_distance_over_d": _min_or_dash([r["min_distance"] / r["separation"]
                                                 for r in rs], "{:.3f}"),
            "collisions": sum(r["collisions"] for r in rs),
            "relaxed_qps": sum(r["relaxed_qps"] for r in rs),
            "failures": sum(r["solver_failures"] for r in rs),
        })
    return out


COLUMNS = [("model", "model", "{}"), ("family", "family", "{}"), ("N", "n", "{}"),
           ("controller", "controller", "{}"),
           ("success", "success", "{}"), ("first plan (s)", "first_plan_s", "{}"),
           ("step median (ms)", "step_median_ms", "{}"),
           ("step p95 (ms)", "step_p95_ms", "{}"), ("step max (ms)", "step_max_ms", "{}"),
           ("min dist / d", "min_distance_over_d", "{}"),
           ("collisions", "collisions", "{}"), ("relaxed QPs", "relaxed_qps", "{}"),
           ("solver failures", "failures", "{}")]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--families", default=",".join(FAMILIES))
    ap.add_argument("--models", default="double_integrator",
                    help=f"comma-separated, of {', '.join(MODELS)}")
    ap.add_argument("--ns", type=_ints, default=[4, 8, 16, 32, 64, 100])
    ap.add_argument("--count", type=int, default=5, help="instances per family and N")
    ap.add_argument("--seed", type=int, default=HELD_OUT_START,
                    help="first seed (default: the held-out range; tune on 0..9999)")
    ap.add_argument("--centralised-max-n", type=int, default=32,
                    help="also run the centralised baseline at N up to this (0: never)")
    ap.add_argument("--controllers", default="decentralised,centralised",
                    help=f"comma-separated, of {', '.join(CONTROLLERS)} (program: the"
                         " decentralised controller with per-agent step programs; milp: the"
                         " stacked MILP; both double integrators only)")
    ap.add_argument("--milp-max-n", type=int, default=32,
                    help="run the stacked MILP (when listed) at N up to this")
    ap.add_argument("--milp-time-limit", type=float, default=60.0,
                    help="seconds for HiGHS per stacked MILP")
    ap.add_argument("--milp-box", default="tasks", choices=("tasks", "team"),
                    help="the stacked MILP's state box (stlcontrol.team.milp.team_state_box;"
                         " default tasks: each agent near the points its tasks name)")
    ap.add_argument("--milp-threads", type=int, default=1,
                    help="HiGHS threads of the stacked MILP (default 1; 0: HiGHS's default)")
    ap.add_argument("--spacing", type=float, default=SPACING,
                    help=f"start grid spacing in separations (default {SPACING:g}; smaller:"
                         " denser teams)")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--markdown", type=Path, default=None)
    args = ap.parse_args(argv)
    fams = [f for f in args.families.split(",") if f]
    bad = [f for f in fams if f not in FAMILIES]
    if bad:
        ap.error(f"unknown families {bad}; known: {', '.join(FAMILIES)}")
    models = [m for m in args.models.split(",") if m]
    bad = [m for m in models if m not in MODELS]
    if bad:
        ap.error(f"unknown models {bad}; known: {', '.join(MODELS)}")
    ctrls = [c for c in args.controllers.split(",") if c]
    bad = [c for c in ctrls if c not in CONTROLLERS]
    if bad:
        ap.error(f"unknown controllers {bad}; known: {', '.join(CONTROLLERS)}")
    rows = []
    for model in models:
        # the baselines drive double integrators only
        di = model == "double_integrator"
        max_n = {"decentralised": 10 ** 9, "program": 10 ** 9 if di else 0,
                 "centralised": args.centralised_max_n if di else 0,
                 "milp": args.milp_max_n if di else 0}
        for fam in fams:
            for n in args.ns:
                for seed in range(args.seed, args.seed + args.count):
                    for ctrl in [c for c in ctrls if n <= max_n[c]]:
                        r = run_one(fam, n, seed, ctrl, args.spacing, model,
                                    args.milp_time_limit, args.milp_threads or None,
                                    args.milp_box)
                        rows.append(r)
                        print(f"{model[:7]} {fam:10s} N={r['n']:3d} {r['controller'][:7]}"
                              f" seed={seed}: "
                              f"{'ok  ' if r['success'] else 'FAIL'} tasks"
                              f" {r['tasks_satisfied']}/{r['tasks']} min dist"
                              f" {r['min_distance']:.3f} step median"
                              f" {r['step_median_ms']:.2f} ms first plan"
                              f" {r['first_plan_s']:.1f} s ({r['run_s']:.1f} s)"
                              + (f" MILP {r['milp']['binaries']} binaries,"
                                 f" {r['milp']['constraints']} rows, {r['milp']['pairs']}"
                                 f" pairs, {r['milp']['status']}" if r["milp"] else ""),
                              flush=True)
    summary = summarise(rows)
    table = table_from_columns(COLUMNS, summary, right=range(1, len(COLUMNS)))
    print()
    print(table)
    cmd = command(__file__, argv)
    if args.json:
        args.json.write_text(json.dumps({"command": cmd, "machine": machine(), "rows": rows,
                                         "summary": summary}, indent=2) + "\n")
        print(f"wrote {args.json}")
    if args.markdown:
        write_markdown(args.markdown, cmd, table, notes=[
            f"Seeds {args.seed}..{args.seed + args.count - 1} per family and N, start grid"
            f" spacing {args.spacing:g} d, models {', '.join(models)}"
            f" (defaults; controllers {', '.join(ctrls)}: the centralised baseline at"
            f" N <= {args.centralised_max_n}, the stacked MILP at N <= {args.milp_max_n} with"
            f" {args.milp_time_limit:g} s for HiGHS ({args.milp_box} box), both double"
            " integrators only (unicycles are not linear); program:"
            " nominal = \"program\", per-agent step programs on the SQP path, compiled)."
            " Success: every task satisfied, 0 collisions (samples and between them), 0"
            " solver failures."])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
