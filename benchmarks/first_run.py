"""The SQP path on a problem it has not seen (issue 16 item 6): the first run's wall time
with an empty code-generation cache, against IPOPT's, in the same invocation.

For each generated instance (``stlcontrol.problems``, tuning seeds by default) the scenario
is run three times in one process, each with a fresh controller: IPOPT; SQP with an empty
cache folder (``STLCONTROL_CACHE_DIR`` set to a new temporary folder: the compiler starts in
the background and the run evaluates the QP data interpreted until the library is there);
SQP again in the same folder (the library ready if the compiler finished, else interpreted
again). Printed per instance: wall seconds of each run (set-up and closed loop), the ratio of
the first SQP run to IPOPT, and whether each run solved the instance (satisfied, 0 violating
samples, 0 solver failures).

Usage::

    python benchmarks/first_run.py [--families reach-avoid,either-or] [--seed 0]
        [--count 1] [--json PATH] [--markdown PATH]

Times are from one run on a possibly shared machine: compare the ratios.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time

import _report
from stlcontrol.problems import FAMILIES, instance
from stlcontrol.runner import run_scenario


def _timed(scenario, solver: str) -> dict:
    t0 = time.perf_counter()
    res = run_scenario(scenario, solver=solver)
    m = res.metrics
    return {"wall_s": time.perf_counter() - t0,
            "ok": bool(m.satisfied and m.violating_samples == 0 and m.solver_failures == 0),
            "codegen": str(res.solver_info.get("codegen", ""))}


def run_instance(family: str, seed: int) -> dict:
    scen = instance(family, seed).scenario
    old = os.environ.get("STLCONTROL_CACHE_DIR")
    with tempfile.TemporaryDirectory(prefix="stlc-first-run-") as cache:
        os.environ["STLCONTROL_CACHE_DIR"] = cache
        try:
            ipopt = _timed(scen, "ipopt")
            first = _timed(scen, "sqp")
            second = _timed(scen, "sqp")
        finally:
            if old is None:
                os.environ.pop("STLCONTROL_CACHE_DIR", None)
            else:
                os.environ["STLCONTROL_CACHE_DIR"] = old
    return {"name": scen.name, "family": family, "seed": seed, "ipopt": ipopt,
            "sqp_first": first, "sqp_second": second,
            "ratio_first": first["wall_s"] / ipopt["wall_s"]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--families", default="reach-avoid,multitarget,either-or,corridor")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--count", type=int, default=1, help="instances per family")
    ap.add_argument("--json", metavar="PATH")
    ap.add_argument("--markdown", metavar="PATH")
    args = ap.parse_args(argv)
    cmd = _report.command(__file__, argv)
    families = [f.strip() for f in args.families.split(",") if f.strip()]
    for f in families:
        if f not in FAMILIES:
            ap.error(f"--families: unknown family {f!r}; families: {', '.join(FAMILIES)}")
    rows = []
    for f in families:
        for s in range(args.seed, args.seed + args.count):
            print(f"  {f} {s} ...", file=sys.stderr, flush=True)
            rows.append(run_instance(f, s))
    head = ["instance", "IPOPT s", "SQP first s", "SQP second s", "first / IPOPT",
            "solved (IPOPT / first / second)"]
    body = [[r["name"], f"{r['ipopt']['wall_s']:.1f}", f"{r['sqp_first']['wall_s']:.1f}",
             f"{r['sqp_second']['wall_s']:.1f}", f"{r['ratio_first']:.2f}",
             " / ".join("yes" if r[k]["ok"] else "NO"
                        for k in ("ipopt", "sqp_first", "sqp_second"))] for r in rows]
    median = statistics.median(r["ratio_first"] for r in rows) if rows else float("nan")
    note = (f"Median first-SQP-run / IPOPT wall ratio: {median:.2f} over {len(rows)}"
            " instances. Wall time of one run = set-up (decomposition, program, the"
            " background compiler started) and closed loop; each run a fresh controller in"
            " the same process, the SQP runs with a new empty code-generation cache.")
    table = _report.markdown_table(head, body, {1, 2, 3, 4})
    print(table)
    print(note)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"command": cmd, "commit": _report.git_commit(),
                       "machine": _report.machine(), "date_utc": _report.utc_now(),
                       "rows": rows, "median_ratio_first": median}, fh, indent=1)
    if args.markdown:
        _report.write_markdown(args.markdown, cmd, table, notes=[note])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
