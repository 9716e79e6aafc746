"""The two backends of the per-step program, IPOPT and SQP, on every shipped scenario.

For each scenario (default: every one ``stlcontrol scenarios`` lists) and each ``--cbf`` x
``--horizons`` value, the scenario is simulated twice with
:func:`stlcontrol.runner.run_scenario` (method ``decomposition``): once with
``solver="ipopt"`` and once with ``solver="sqp"``, every other override the same. One row
gives both runs side by side: spec satisfied, robustness, path length, violating samples,
solver failures, the per-step solve time (median and p99) and the speed-up (IPOPT's median
over SQP's), all from the same invocation.

The comparison is meaningful only when the two runs solve the same program at the same
settings: the benchmark compares the settings each run reports (``result.settings``) and
flags a row whose settings differ in anything but ``solver`` (column ``settings``, and a
warning printed and written under the table).

Without ``--cbf`` / ``--horizons`` / ``--step-dt`` every scenario runs with its own settings
(its [controller] table, the rest from control/defaults.py), exactly as ``stlcontrol run``.
A configuration that fails the spec is a result, not an error; an exception while building
or running one is caught and shown in its row.

Usage::

    python benchmarks/controller.py [--scenarios paper warehouse ...] [--cbf hocbf dcbf]
        [--horizons 5 10 20] [--step-dt 0.2] [--json out.json] [--markdown PATH]

Times are from one run each: compare the ratios of one invocation, not absolutes.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import traceback
from pathlib import Path

import _report
from stlcontrol.runner import run_scenario
from stlcontrol.scenario import load_scenario, shipped_scenarios

BACKENDS = ("ipopt", "sqp")


def run_one(scenario, solver: str, overrides: dict) -> dict:
    """One closed-loop run; a dict of its outcome and times (or of its error)."""
    out: dict = {"solver": solver}
    t0 = time.perf_counter()
    try:
        res = run_scenario(scenario, method="decomposition", solver=solver, **overrides)
    except Exception as exc:  # a failing configuration is a row, not the end of the run
        traceback.print_exc(file=sys.stderr)
        out.update(error=f"{type(exc).__name__}: {exc}", elapsed_s=time.perf_counter() - t0)
        return out
    m = res.metrics
    st = m.solve_time_ms
    out.update(
        error=None,
        satisfied=bool(m.satisfied),
        robustness=float(m.robustness["standard"]),
        distance=float(m.distance),
        violating_samples=int(m.violating_samples),
        solver_failures=int(m.solver_failures),
        solver_retries=getattr(m, "solver_retries", None),
        max_slack=float(m.max_slack),
        median_ms=float(st["median"]),
        p99_ms=float(st["p99"]),
        max_ms=float(st["max"]),
        total_solve_s=float(st["total"]) / 1e3,
        setup_s=float(res.setup_time_s),
        loop_s=float(res.wall_time_s),
        steps=len(res.steps),
        settings=dict(res.settings),
    )
    return out


def settings_differences(a: dict, b: dict, allowed=("solver",)) -> list[str]:
    """The setting names in which ``a`` and ``b`` differ, besides ``allowed``."""
    keys = dict.fromkeys([*a, *b])
    return [k for k in keys if k not in allowed and a.get(k, "<unset>") != b.get(k, "<unset>")]


def compare(scenario, overrides: dict) -> dict:
    """Both backends on one configuration; the row of the table."""
    runs = {}
    for solver in BACKENDS:
        print(f"  {scenario.name} {solver} {overrides or ''} ...", file=sys.stderr, flush=True)
        runs[solver] = run_one(scenario, solver, overrides)
    ip, sq = runs["ipopt"], runs["sqp"]
    settings = ip.get("settings") or {}
    row: dict = {"scenario": scenario.name, "overrides": dict(overrides),
                 "horizon": settings.get("horizon"), "step_dt": settings.get("step_dt"),
                 "cbf": settings.get("cbf"), "ipopt": ip, "sqp": sq}
    if ip.get("error") or sq.get("error"):
        row["settings_differ"] = None
    else:
        row["settings_differ"] = settings_differences(ip["settings"], sq["settings"])
    if ip.get("median_ms") and sq.get("median_ms"):
        row["speedup"] = ip["median_ms"] / sq["median_ms"]
    else:
        row["speedup"] = None
    return row


def _pair(row: dict, key: str, fmt: str) -> str:
    return " / ".join(_report.cell(row[b].get(key), fmt) for b in BACKENDS)


def _settings_cell(row: dict) -> str:
    diff = row["settings_differ"]
    if diff is None:
        return "-"
    return "same" if not diff else "DIFFER: " + ", ".join(diff)


COLUMNS = [
    # (title, function of the row)
    ("scenario", lambda r: r["scenario"]),
    ("N x step_dt", lambda r: f"{r['horizon']} x {r['step_dt']:g}" if r["horizon"] else "-"),
    ("cbf", lambda r: r["cbf"] or "-"),
    ("satisfied", lambda r: _pair(r, "satisfied", "{}")),
    ("rho", lambda r: _pair(r, "robustness", "{:.3f}")),
    ("distance", lambda r: _pair(r, "distance", "{:.2f}")),
    ("violating", lambda r: _pair(r, "violating_samples", "{}")),
    ("failures", lambda r: _pair(r, "solver_failures", "{}")),
    ("median ms", lambda r: _pair(r, "median_ms", "{:.3f}")),
    ("p99 ms", lambda r: _pair(r, "p99_ms", "{:.3f}")),
    ("speed-up", lambda r: _report.cell(r["speedup"], "{:.1f}")),
    ("settings", _settings_cell),
]
RIGHT = {4, 5, 6, 7, 8, 9, 10}

LEGEND = ("Each cell with a `/` is IPOPT / SQP. median ms and p99 ms: per-step solve time;"
          " speed-up: IPOPT's median over SQP's, same scenario and settings, same invocation;"
          " rho: standard robustness of the spec on the trajectory; violating: samples"
          " violating an Always task; failures: steps whose solve failed; settings: whether"
          " the two runs' settings differ in anything but `solver`.")


def warnings(rows: list[dict]) -> list[str]:
    out = []
    for r in rows:
        for b in BACKENDS:
            if r[b].get("error"):
                out.append(f"ERROR {r['scenario']} {b}: {r[b]['error']}")
        if r["settings_differ"]:
            ip, sq = r["ipopt"]["settings"], r["sqp"]["settings"]
            diffs = "; ".join(f"{k} = {ip.get(k)!r} / {sq.get(k)!r}"
                              for k in r["settings_differ"])
            out.append(f"WARNING {r['scenario']}: the IPOPT and SQP runs do not solve the"
                       f" same program; their settings differ besides `solver`: {diffs}")
    return out


def table(rows: list[dict]) -> str:
    body = [[f(r) for _, f in COLUMNS] for r in rows]
    return _report.markdown_table([t for t, _ in COLUMNS], body, RIGHT)


def plain_table(rows: list[dict]) -> str:
    """The same table for the console, columns padded."""
    cells = [[t for t, _ in COLUMNS]] + [[f(r) for _, f in COLUMNS] for r in rows]
    widths = [max(len(c[i]) for c in cells) for i in range(len(COLUMNS))]
    lines = ["  ".join(v.rjust(w) if i in RIGHT else v.ljust(w)
                       for i, (v, w) in enumerate(zip(c, widths, strict=True)))
             for c in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _json_safe(obj):
    """Non-finite floats as null, so the file is strict JSON."""
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenarios", nargs="+", default=None,
                    help="shipped names or TOML paths (default: every shipped scenario)")
    ap.add_argument("--cbf", nargs="+", default=None, choices=["hocbf", "dcbf"],
                    help="CBF variants (default: each scenario's own)")
    ap.add_argument("--horizons", nargs="+", type=int, default=None,
                    help="horizons in steps (default: each scenario's own)")
    ap.add_argument("--step-dt", type=float, default=None,
                    help="prediction step (default: each scenario's own)")
    ap.add_argument("--json", metavar="PATH", help="write the rows as a JSON list")
    ap.add_argument("--markdown", metavar="PATH",
                    help="write the table as a markdown file (e.g. docs/tables/controller.md)")
    args = ap.parse_args(argv)
    cmd = _report.command(__file__, argv)

    print(f"{cmd}\ncommit {_report.git_commit()}, {_report.utc_now()}\n"
          f"{_report.machine_text()}\n", flush=True)
    names = args.scenarios or shipped_scenarios()
    base = {} if args.step_dt is None else {"step_dt": float(args.step_dt)}
    rows = []
    for name in names:
        scen = load_scenario(name)
        for cbf in args.cbf or [None]:
            for horizon in args.horizons or [None]:
                overrides = dict(base)
                if cbf is not None:
                    overrides["cbf"] = cbf
                if horizon is not None:
                    overrides["horizon"] = int(horizon)
                rows.append(compare(scen, overrides))

    print(plain_table(rows))
    print()
    print(LEGEND)
    warns = warnings(rows)
    for w in warns:
        print(w)

    if args.json:
        Path(args.json).write_text(json.dumps(
            {"command": cmd, "commit": _report.git_commit(), "date": _report.utc_now(),
             "machine": _report.machine(), "rows": _json_safe(rows)}, indent=2) + "\n")
        print(f"wrote {args.json}")
    if args.markdown:
        _report.write_markdown(args.markdown, cmd, table(rows), notes=[LEGEND, *warns])
    return 0


if __name__ == "__main__":
    sys.exit(main())
