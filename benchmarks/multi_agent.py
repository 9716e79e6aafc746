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

Usage::

    python benchmarks/multi_agent.py                       # every family, N = 4 .. 100
    python benchmarks/multi_agent.py --families cover,seq --ns 4,16 --count 3
    python benchmarks/multi_agent.py --models double_integrator,unicycle --count 3
    python benchmarks/multi_agent.py --json /tmp/ma.json --markdown docs/tables/multi_agent.md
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
from stlcontrol.team.problems import FAMILIES, MODELS, SPACING, team_instance  # noqa: E402

HELD_OUT_START = 1_000_000


def _ints(text: str) -> list[int]:
    return [int(v) for v in text.split(",") if v]


def run_one(family: str, n: int, seed: int, centralised: bool = False,
            spacing: float = SPACING, model: str = "double_integrator") -> dict:
    table = team_instance(family, n, seed, spacing, model=model)
    scen = parse_team_scenario(table, table["name"])
    ctrl = build_team_controller(scen, centralised=centralised)
    t0 = time.perf_counter()
    res = simulate_team(scen, ctrl)
    m = res.metrics()
    ok = bool(res.satisfied and res.solver_failures == 0)
    return {"family": family, "model": model, "n": len(scen.team), "seed": seed,
            "controller": "centralised" if centralised else "decentralised", "success": ok,
            "tasks": m["tasks"], "tasks_satisfied": m["tasks_satisfied"],
            "min_distance": m["min_distance"], "separation": m["separation"],
            "collisions": res.collisions, "solver_failures": m["solver_failures"],
            "relaxed_qps": m["relaxed_qps"], "step_median_ms": 1e3 * m["step_time_median_s"],
            "step_p95_ms": 1e3 * float(np.percentile(res.step_times_s, 95)),
            "step_max_ms": 1e3 * m["step_time_max_s"], "steps": len(res.step_times_s),
            "run_s": time.perf_counter() - t0}


def summarise(rows: list[dict]) -> list[dict]:
    out = []
    keys = sorted({(r["model"], r["family"], r["n"], r["controller"]) for r in rows},
                  key=lambda k: (MODELS.index(k[0]), FAMILIES.index(k[1]), k[2],
                                 k[3] != "decentralised"))
    for model, fam, n, ctrl in keys:
        rs = [r for r in rows if r["model"] == model and r["family"] == fam and r["n"] == n
              and r["controller"] == ctrl]
        out.append({
            "model": model, "family": fam, "n": n, "controller": ctrl, "instances": len(rs),
            "success": f"{sum(r['success'] for r in rs)}/{len(rs)}",
            "success_rate": sum(r["success"] for r in rs) / len(rs),
            "step_median_ms": float(np.median([r["step_median_ms"] for r in rs])),
            "step_p95_ms": float(np.median([r["step_p95_ms"] for r in rs])),
            "step_max_ms": float(np.max([r["step_max_ms"] for r in rs])),
            "min_distance_over_d": float(min(r["min_distance"] / r["separation"] for r in rs)),
            "collisions": sum(r["collisions"] for r in rs),
            "relaxed_qps": sum(r["relaxed_qps"] for r in rs),
            "failures": sum(r["solver_failures"] for r in rs),
        })
    return out


COLUMNS = [("model", "model", "{}"), ("family", "family", "{}"), ("N", "n", "{}"),
           ("controller", "controller", "{}"),
           ("success", "success", "{}"),
           ("step median (ms)", "step_median_ms", "{:.2f}"),
           ("step p95 (ms)", "step_p95_ms", "{:.2f}"), ("step max (ms)", "step_max_ms", "{:.1f}"),
           ("min dist / d", "min_distance_over_d", "{:.3f}"),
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
    rows = []
    for model in models:
        # the centralised baseline drives double integrators only
        central_max = args.centralised_max_n if model == "double_integrator" else 0
        for fam in fams:
            for n in args.ns:
                for seed in range(args.seed, args.seed + args.count):
                    for central in (False, True) if n <= central_max else (False,):
                        r = run_one(fam, n, seed, central, args.spacing, model)
                        rows.append(r)
                        print(f"{model[:7]} {fam:10s} N={r['n']:3d} {r['controller'][:7]}"
                              f" seed={seed}: "
                              f"{'ok  ' if r['success'] else 'FAIL'} tasks"
                              f" {r['tasks_satisfied']}/{r['tasks']} min dist"
                              f" {r['min_distance']:.3f} step median"
                              f" {r['step_median_ms']:.2f} ms ({r['run_s']:.1f} s)", flush=True)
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
            f" (defaults; the centralised baseline at N <= {args.centralised_max_n},"
            " double integrators only)."
            " Success: every task satisfied, 0 collisions (samples and between them), 0"
            " solver failures."])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
