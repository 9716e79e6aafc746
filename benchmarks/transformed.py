"""Every shipped scenario and its copies in other units and orientations, run with the
defaults: the verdict, violating samples, solver failures, robustness and path length of
each (`problems/transform.py` makes the copies).

Usage::

    python benchmarks/transformed.py [--scenarios paper,warehouse] [--copies mirror,rot37]
                                     [--solver ipopt|sqp] [--supervisor KEY=VALUE ...]
                                     [--let NAME=TEXT ...] [--json out.json]

Copies: ``orig``, ``L0.01`` and ``L100`` (every length, speed and acceleration times the
factor), ``T10`` (every time times 10), ``mirror`` (``y -> -y``), ``rotA`` (turned by ``A``
degrees about the origin, e.g. ``rot37``). ``--supervisor`` sets a ``[supervisor]`` key of
every run (numbers or text); ``--let`` replaces the spec's ``let NAME = ...;`` binding by
``let NAME = TEXT;`` in every copy (after the transform). Robustness and distance are
printed in the copy's own units (a length copy's are the original's times its factor when
the run is the same); slack is the largest CBF slack of any step.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import re
import sys
import time
import warnings
from pathlib import Path

import stlcontrol as sc
from _report import machine
from stlcontrol.problems.transform import mirror, rotate, scale_lengths, scale_time
from stlcontrol.runner import run_scenario
from stlcontrol.scenario import load_scenario

SHIPPED = ("paper", "warehouse", "unicycle", "stlpy-reach-avoid", "stlpy-either-or",
           "stlpy-multitarget", "stlpy-narrow-passage", "stlpy-door-puzzle",
           "stlpy-nonlinear-reach-avoid")
COPIES = {
    "orig": load_scenario,
    "L0.01": lambda n: scale_lengths(n, 0.01),
    "L100": lambda n: scale_lengths(n, 100.0),
    "T10": lambda n: scale_time(n, 10.0),
    "mirror": lambda n: mirror(n, "x"),
    "rot37": lambda n: rotate(n, 37.0, degrees=True),
}


def make(name: str, copy: str):
    if copy.startswith("rot") and copy != "rot37":
        return rotate(name, float(copy[3:]), degrees=True)
    return COPIES[copy](name)


def _value(text: str):
    try:
        return float(text)
    except ValueError:
        return text


def run(name: str, copy: str, solver: str, supervisor: dict | None = None,
        lets: dict | None = None) -> dict:
    scen = make(name, copy)
    if supervisor:
        scen = dataclasses.replace(scen, supervisor={**scen.supervisor, **supervisor})
    for let, text in (lets or {}).items():
        new, n = re.subn(rf"let {re.escape(let)} = [^;]*;", f"let {let} = {text};",
                         scen.spec_text)
        if n != 1:
            raise SystemExit(f"--let {let}: the spec has no single `let {let} = ...;`")
        scen = dataclasses.replace(scen, spec_text=new)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = run_scenario(scen, solver=solver)
    rho = float(sc.robustness(scen.formula(), res.trace(), scen.dt)[0])
    m = res.metrics
    return {"scenario": name, "copy": copy, "solver": solver, "robustness": rho,
            "violating_samples": int(m.violating_samples),
            "solver_failures": int(m.solver_failures), "distance": float(m.distance),
            "max_slack": float(max((st.slack for st in res.steps), default=0.0)),
            "success": bool(rho > 0 and m.violating_samples == 0 and m.solver_failures == 0),
            "wall_s": time.perf_counter() - t0}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenarios", default=",".join(SHIPPED))
    ap.add_argument("--copies", default="orig,L0.01,L100,mirror,rot37")
    ap.add_argument("--solver", choices=("ipopt", "sqp"), default="ipopt")
    ap.add_argument("--supervisor", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--let", action="append", default=[], metavar="NAME=TEXT")
    ap.add_argument("--json", help="write the rows to this file")
    args = ap.parse_args(argv)
    sup = {k: _value(v) for k, v in (a.split("=", 1) for a in args.supervisor)}
    lets = dict(a.split("=", 1) for a in args.let)
    copies = [c for c in args.copies.split(",") if c]
    bad = [c for c in copies if c not in COPIES and not re.fullmatch(r"rot-?[0-9.]+", c)]
    if bad:
        ap.error(f"--copies: unknown {bad}; known: {', '.join(COPIES)}")
    rows = []
    print(f"{'scenario':<28} {'copy':<7} {'ok':<4} {'rho':>10} {'viol':>5} {'fail':>5}"
          f" {'distance':>11} {'slack':>8} {'wall s':>7}")
    for name in [s for s in args.scenarios.split(",") if s]:
        for copy in copies:
            r = run(name, copy, args.solver, sup, lets)
            rows.append(r)
            print(f"{name:<28} {copy:<7} {'yes' if r['success'] else 'NO':<4}"
                  f" {r['robustness']:10.4g} {r['violating_samples']:5d}"
                  f" {r['solver_failures']:5d} {r['distance']:11.4g}"
                  f" {r['max_slack']:8.3g} {r['wall_s']:7.1f}",
                  flush=True)
    ok = sum(r["success"] for r in rows)
    print(f"\n{ok} of {len(rows)} solved (satisfied, 0 violating samples, 0 solver failures)")
    if args.json:
        Path(args.json).write_text(json.dumps({"rows": rows, "machine": machine(),
                                               "command": " ".join(sys.argv)}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
