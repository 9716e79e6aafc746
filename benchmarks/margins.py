"""The soft margin (``[controller] margin_goal``, ``margin_weight``) against path length.

Every shipped scenario (or ``--scenarios``) is run with the decomposition controller and its
defaults, once without the soft margin and once per ``--settings`` pair ``goal:weight``; one
row per scenario gives, per setting, whether the spec is satisfied, its robustness, the path
length and the wall time of the run, all from one invocation.

Usage::

    python benchmarks/margins.py [--scenarios ...] [--settings 0.2:100 0.2:300]
        [--json PATH] [--markdown PATH]
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import _report
from stlcontrol.runner import run_scenario
from stlcontrol.scenario import load_scenario, shipped_scenarios


def run_one(scenario, goal: float, weight: float) -> dict:
    kw = {} if goal == 0 else {"margin_goal": goal, "margin_weight": weight}
    t0 = time.perf_counter()
    res = run_scenario(scenario, **kw)
    m = res.metrics
    return {"goal": goal, "weight": weight, "satisfied": bool(m.satisfied),
            "ok": bool(m.satisfied and m.violating_samples == 0 and m.solver_failures == 0),
            "robustness": float(m.robustness["standard"]), "distance": float(m.distance),
            "wall_s": time.perf_counter() - t0}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenarios", nargs="+", default=None)
    ap.add_argument("--settings", nargs="+", default=["0.2:100", "0.2:300"],
                    help="goal:weight pairs (default 0.2:100 0.2:300)")
    ap.add_argument("--json", metavar="PATH")
    ap.add_argument("--markdown", metavar="PATH")
    args = ap.parse_args(argv)
    cmd = _report.command(__file__, argv)
    names = args.scenarios or shipped_scenarios()
    settings = [(0.0, 0.0)] + [tuple(float(v) for v in s.split(":")) for s in args.settings]
    rows = []
    for name in names:
        scen = load_scenario(name)
        runs = []
        for goal, weight in settings:
            print(f"  {name} goal {goal:g} weight {weight:g} ...", file=sys.stderr, flush=True)
            runs.append(run_one(scen, goal, weight))
        rows.append({"scenario": name, "runs": runs})
    head = ["scenario"] + [("off" if g == 0 else f"goal {g:g}, weight {w:g}")
                           + ": ok / rho / distance / s" for g, w in settings]
    body = [[r["scenario"]] + [f"{'yes' if x['ok'] else 'NO'} / {x['robustness']:.3f} /"
                               f" {x['distance']:.2f} / {x['wall_s']:.1f}" for x in r["runs"]]
            for r in rows]
    table = _report.markdown_table(head, body, set())
    print(table)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"command": cmd, "rows": rows}, f, indent=2)
    if args.markdown:
        note = ("ok: satisfied with 0 violating samples and 0 solver failures; rho: standard"
                " robustness of the spec; s: wall time of the run (set-up and closed loop),"
                " same invocation.")
        _report.write_markdown(args.markdown, cmd, table, notes=[note])
    return 0


if __name__ == "__main__":
    sys.exit(main())
