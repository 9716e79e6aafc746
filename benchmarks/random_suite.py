"""Random instances of stlpy's families and three more (stlcontrol.problems): the MILP
baseline as the feasibility witness, then the decomposition controller with its defaults.

Instances ``S, S+1, ..., S+N-1`` are spread over the families round-robin (instance ``S + i``
is family ``i mod F`` with seed ``S + i``). For each one:

- ``milp_feasible``: the MILP baseline (``run_scenario(scen, "milp", time_limit=...,
  objective=...)``, the instance's ``[milp]`` table; ``--milp-time-limit`` overrides its time
  limit) applied open loop satisfies the spec with 0 violating samples. By default the MILP
  has no objective (``--milp-objective none``): it stops at its first plan, whose margin is
  then about ``rho_min``, so its robustness is not a best value; with the robustness
  objective HiGHS missed plans of feasible instances within 30 s;
- ``success``: the decomposition controller (``run_scenario(scen, solver=...)``, defaults)
  satisfies the spec with 0 violating samples and 0 solver failures, within
  ``--run-time-limit`` seconds of wall time (checked after each step).

Robustness and distance are also reported divided by the instance's unit scale (base
metres), so that instances drawn at different scales can be compared. The medians of the
table are over the runs that finished (a run stopped at ``--run-time-limit`` has none); the
MILP's are over the MILP-feasible instances.

Tune on ``stlcontrol.problems.TUNING_SEEDS`` only; ``HELD_OUT_SEEDS`` are for reporting.

Usage::

    python benchmarks/random_suite.py --count 30 --seed 0 --solver ipopt --json out.json
    python benchmarks/random_suite.py --count 8 --seed 0 --families corridor --no-milp
    python benchmarks/random_suite.py --count 3 --seed 0 --save out/toml --figures out/fig
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import shlex
import statistics
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path

import numpy as np

from stlcontrol.jsonsafe import json_safe
from stlcontrol.problems import FAMILIES, HELD_OUT_SEEDS, TUNING_SEEDS, Box, Disc, instance
from stlcontrol.runner import run_scenario


class RunTimeout(Exception):
    """A run went past ``--run-time-limit``."""


def machine() -> dict:
    """Where the numbers were measured."""
    versions = {}
    for pkg in ("numpy", "casadi", "highspy", "daqp"):
        try:
            versions[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            versions[pkg] = None
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import os

    return {"platform": platform.platform(), "python": platform.python_version(),
            "cpu": cpu, "cpus": os.cpu_count(), "versions": versions}


def commit() -> str | None:
    """The git commit of this tree (``+dirty`` if it has uncommitted changes)."""
    root = Path(__file__).resolve().parents[1]
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True,
                              text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=root, capture_output=True, text=True,
                               check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None
    return head + ("+dirty" if dirty else "")


def _timer(limit: float):
    t0 = time.perf_counter()

    def progress(done: int, total: int) -> None:
        if time.perf_counter() - t0 > limit:
            raise RunTimeout(f"run exceeded {limit:g} s at step {done} of {total}")

    return progress


def _run(scen, method: str, limit: float, **kw) -> dict:
    """One run's outcome as a row (``error`` set when it raised)."""
    t0 = time.perf_counter()
    try:
        res = run_scenario(scen, method, progress=_timer(limit), **kw)
    except RunTimeout as exc:
        return {"wall_s": time.perf_counter() - t0, "timeout": True, "error": str(exc)}
    except Exception as exc:  # a bug or a refusal: recorded, the suite goes on
        return {"wall_s": time.perf_counter() - t0, "timeout": False,
                "error": f"{type(exc).__name__}: {exc}"}
    m = res.metrics
    return {"wall_s": time.perf_counter() - t0, "timeout": False, "error": None,
            "satisfied": bool(m.satisfied), "robustness": float(m.robustness["standard"]),
            "distance": float(m.distance), "violating_samples": int(m.violating_samples),
            "solver_failures": int(m.solver_failures), "max_slack": float(m.max_slack),
            "solver_retries": int(m.solver_retries),
            "status": res.solver_info.get("status"),
            "stalls": [f"{st.task} {st.t_start:g}-{st.t_end:g} s" for st in
                       res.diagnostics.stalls] if method != "milp" else [],
            "_result": res}


def run_instance(family: str, seed: int, args) -> tuple[dict, object, object]:
    """Row of one instance, and the two runs' results (None if skipped or failed)."""
    inst = instance(family, seed)
    scen, s = inst.scenario, inst.transform.scale
    row: dict = {"name": inst.name, "family": family, "seed": seed,
                 "transform": inst.transform.to_dict(), "system": inst.layout.system,
                 "horizon_s": inst.layout.horizon, "scale": s}
    milp_res = None
    if args.no_milp:
        row["milp_feasible"] = None
    else:
        limit = args.milp_time_limit or float(scen.milp.get("time_limit", 30.0))
        milp = _run(scen, "milp", 10 * limit + 60, time_limit=limit,
                    objective=args.milp_objective)
        milp_res = milp.pop("_result", None)
        row["milp_feasible"] = bool(milp.get("satisfied") and milp["violating_samples"] == 0)
        row["milp_time_limit"] = limit
        row["milp_objective"] = args.milp_objective
        row.update({f"milp_{k}": v for k, v in milp.items()})
    ours = _run(scen, "decomposition", args.run_time_limit, solver=args.solver)
    res = ours.pop("_result", None)
    row["success"] = bool(ours.get("satisfied") and ours["violating_samples"] == 0
                          and ours["solver_failures"] == 0)
    row.update(ours)
    for key in ("robustness", "distance", "milp_robustness", "milp_distance"):
        if row.get(key) is not None:
            row[f"{key}_base"] = row[key] / s
    if args.save:
        out = Path(args.save)
        out.mkdir(parents=True, exist_ok=True)
        (out / f"{inst.name}.toml").write_text(inst.toml)
    if args.figures and res is not None:
        draw(inst, res, milp_res, Path(args.figures) / f"{inst.name}.png")
    return row, res, milp_res


def draw(inst, res, milp_res, path: Path) -> None:
    """The instance's shapes (turned boxes included) and both trajectories."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Polygon

    fig, ax = plt.subplots(figsize=(6, 6))
    ax.add_patch(Polygon(inst.workspace.corners(), fill=False, ls="--", color="0.5"))
    for sh in inst.shapes:
        color = "tab:red" if sh.kind == "obstacle" else "tab:green"
        if isinstance(sh, Disc):
            patch = Circle(sh.center, sh.radius, alpha=0.4, color=color)
        else:
            assert isinstance(sh, Box)
            patch = Polygon(sh.corners(), alpha=0.4, color=color)
        ax.add_patch(patch)
        ax.annotate(sh.name, sh.center, ha="center", va="center", fontsize=7)
    for r, label, style in ((milp_res, "MILP", ":"), (res, "decomposition", "-")):
        if r is not None:
            ax.plot(r.states[:, 0], r.states[:, 1], style, label=label)
            ax.plot(r.states[-1, 0], r.states[-1, 1], "o", ms=4)
    ax.plot(*res.states[0, :2], "k*", ms=10, label="start")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.legend(fontsize=7)
    ax.set_title(f"{inst.name}: success {bool(res.metrics.satisfied)}", fontsize=9)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _median(values) -> float:
    vals = [v for v in values if v is not None and math.isfinite(v)]
    return statistics.median(vals) if vals else math.nan


def summary(rows: list[dict]) -> list[dict]:
    """Per family, then all: counts, medians (base units), wall times."""
    out = []
    for fam in [*dict.fromkeys(r["family"] for r in rows), "all"]:
        rs = [r for r in rows if fam in ("all", r["family"])]
        feas = [r for r in rs if r["milp_feasible"]]
        out.append({
            "family": fam, "instances": len(rs),
            "milp_feasible": sum(bool(r["milp_feasible"]) for r in rs),
            "success_of_feasible": sum(r["success"] for r in feas),
            "success": sum(r["success"] for r in rs),
            "rho": _median(r.get("robustness_base") for r in rs),
            "milp_rho": _median(r.get("milp_robustness_base") for r in feas),
            "dist": _median(r.get("distance_base") for r in rs),
            "milp_dist": _median(r.get("milp_distance_base") for r in feas),
            "wall_med": _median(r["wall_s"] for r in rs),
            "wall_max": max(r["wall_s"] for r in rs),
        })
    return out


COLUMNS = (("family", "family", "{}"), ("instances", "n", "{}"),
           ("milp_feasible", "MILP ok", "{}"), ("success_of_feasible", "ours ok of MILP ok", "{}"),
           ("success", "ours ok", "{}"), ("rho", "rho/s", "{:.3f}"),
           ("milp_rho", "MILP rho/s", "{:.3f}"), ("dist", "dist/s", "{:.2f}"),
           ("milp_dist", "MILP dist/s", "{:.2f}"), ("wall_med", "wall med s", "{:.1f}"),
           ("wall_max", "wall max s", "{:.1f}"))


def table_text(summ: list[dict]) -> str:
    """The summary as a fixed-width text table."""
    cells = [[head for _, head, _ in COLUMNS]]
    cells += [[fmt.format(row[key]) for key, _, fmt in COLUMNS] for row in summ]
    widths = [max(len(r[i]) for r in cells) for i in range(len(COLUMNS))]
    lines = ["  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in
                       enumerate(zip(r, widths, strict=True))) for r in cells]
    lines.insert(1, "-" * len(lines[0]))
    return "\n".join(lines)


def table_markdown(summ: list[dict]) -> str:
    """The summary as a Markdown table."""
    head = "| " + " | ".join(h for _, h, _ in COLUMNS) + " |"
    sep = "|" + "|".join("---" if i == 0 else "---:" for i in range(len(COLUMNS))) + "|"
    body = ["| " + " | ".join(fmt.format(r[k]) for k, _, fmt in COLUMNS) + " |"
            for r in summ]
    return "\n".join([head, sep, *body])


def outcome(row: dict) -> str:
    """A short label of what happened in our run."""
    if row["success"]:
        return "ok"
    if row.get("timeout"):
        return "timeout"
    if row.get("error"):
        return "error"
    parts = []
    if row["solver_failures"]:
        parts.append(f"{row['solver_failures']} solver failures")
    if row["violating_samples"]:
        parts.append(f"{row['violating_samples']} violating samples")
    if not row["satisfied"]:
        parts.append("unsatisfied")
    return ", ".join(parts)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--count", type=int, default=len(FAMILIES))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--solver", choices=("ipopt", "sqp"), default="ipopt")
    ap.add_argument("--families", default=",".join(FAMILIES),
                    help="comma-separated families (default: all)")
    ap.add_argument("--json", help="write the rows and the summary to this file")
    ap.add_argument("--markdown", help="write the summary table as Markdown to this file")
    ap.add_argument("--no-milp", action="store_true", help="skip the MILP witness")
    ap.add_argument("--milp-time-limit", type=float, default=None,
                    help="HiGHS seconds per instance (default: the instance's [milp])")
    ap.add_argument("--milp-objective", choices=("none", "robustness", "input"),
                    default="none",
                    help="the MILP's objective (default none: stop at the first plan with"
                    " margin rho_min; maximising robustness missed plans within 30 s)")
    ap.add_argument("--run-time-limit", type=float, default=60.0,
                    help="wall seconds of one controller run before it counts as failed")
    ap.add_argument("--save", help="directory for each instance's scenario TOML")
    ap.add_argument("--figures", help="directory for a trajectory figure per instance")
    args = ap.parse_args(argv)
    fams = [f.strip() for f in args.families.split(",") if f.strip()]
    bad = [f for f in fams if f not in FAMILIES]
    if bad or not fams or args.count < 1:
        ap.error(f"--families: unknown {bad}; families: {', '.join(FAMILIES)}" if bad
                 else "--count must be >= 1 and --families not empty")
    last = args.seed + args.count - 1
    if args.seed < HELD_OUT_SEEDS.stop and last >= HELD_OUT_SEEDS.start:
        print(f"note: seeds {args.seed}-{last} include held-out seeds (report only, never"
              " tune on them)", file=sys.stderr)
    elif not (args.seed in TUNING_SEEDS and last in TUNING_SEEDS):
        print(f"note: seeds {args.seed}-{last} are outside the tuning range", file=sys.stderr)

    rows = []
    tree = commit()  # before the runs: the code they ran with
    t_start = time.perf_counter()
    for i in range(args.count):
        fam, seed = fams[i % len(fams)], args.seed + i
        row, _, _ = run_instance(fam, seed, args)
        row["outcome"] = outcome(row)
        rows.append(row)
        milp = ("-" if row["milp_feasible"] is None else
                "plan" if row["milp_feasible"] else "no plan")
        rho = row.get("robustness_base")
        print(f"{row['name']:<22} {row['system'][:6]:<6} scale {row['scale']:9.3g}"
              f"  MILP {milp:<7}  ours {row['outcome']:<40}"
              f" rho/s {rho if rho is None else f'{rho:7.3f}'}  {row['wall_s']:6.1f} s",
              flush=True)
    summ = summary(rows)
    print()
    print(table_text(summ))
    print(f"\ntotal {time.perf_counter() - t_start:.0f} s")
    doc = {"instances": rows, "summary": summ,
           "command": " ".join(shlex.quote(a) for a in [sys.argv[0], *(argv or sys.argv[1:])]),
           "machine": machine(), "commit": tree,
           "date_utc": time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime())}
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(json_safe(doc), indent=1))
    if args.markdown:
        Path(args.markdown).parent.mkdir(parents=True, exist_ok=True)
        Path(args.markdown).write_text(table_markdown(summ) + "\n")
    return 0


if __name__ == "__main__":
    np.seterr(all="ignore")
    sys.exit(main())
