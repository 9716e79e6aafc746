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

Closed loop against open loop under noise (``--noise STD``)
------------------------------------------------------------
Every instance is run with Gaussian process noise ``w`` on the state derivative
(:class:`stlcontrol.sim.uncertainty.Uncertainty`, ``process_noise``, drawn once per sample
and held over it) by three methods:

- ``ours``: the decomposition controller, closed loop, defaults;
- ``open_loop``: the MILP's plan from ``x0`` replayed whatever the state (the MILP
  baseline's default mode). The plan is solved once and replayed twice, without noise (the
  witness ``milp_feasible``) and with it;
- ``mpc``: the MILP in receding-horizon mode (``mode="mpc"``): a re-solve at every grid step
  (``[milp] grid_dt``) with the measured states at the past grid times fixed. Its horizon is
  ``--mpc-horizon-fraction`` (default 0.5) of the instance's deadline ``T``, rounded up to
  whole grid steps; its per-solve HiGHS time limit is ``--mpc-time-limit`` seconds
  (default: one grid step, the period between re-solves, so that a re-solve could run in
  real time). Its objective is ``--mpc-objective`` (default ``robustness``, the MILP's own
  default): each re-solve fixes the measured past, whose predicates must keep the margin
  ``rho_min``, and with ``none`` a plan has only that margin, so a measured state a little
  off it left later re-solves infeasible (even without noise, by solver tolerance); with
  ``robustness`` the plan keeps what margin it can.

``STD`` is in base units: the level given to the simulator is ``STD * s`` on every state,
with ``s`` the instance's unit scale (``Instance.transform.scale``; positions, velocities
and accelerations all scale with ``s``, so ``w`` has the same effect relative to the layout
at every scale). The noise seed of an instance is its seed, the same for its three methods:
every method sees the same sequence of draws. ``--noise 0`` runs the same three methods
without noise.

Per method: ``success`` (satisfied, 0 violating samples, 0 solver failures; for the MILP a
failure is a step without a MILP solution), ``robustness`` (also ``/ s``), and
``compute_per_s``: the sum of the steps' solve times (the MILP's HiGHS time of every solve;
the controller's per-step solve time) divided by ``t_final``, seconds of compute per second
of motion. The table gives per family and overall the successes of each method out of the
instances, and medians over the runs that finished.

Tune on ``stlcontrol.problems.TUNING_SEEDS`` only; ``HELD_OUT_SEEDS`` are for reporting.

Usage::

    python benchmarks/random_suite.py --count 30 --seed 0 --solver ipopt --json out.json
    python benchmarks/random_suite.py --count 8 --seed 0 --families corridor --no-milp
    python benchmarks/random_suite.py --count 3 --seed 0 --save out/toml --figures out/fig
    python benchmarks/random_suite.py --count 16 --seed 100 --solver sqp --noise 0.05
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
from stlcontrol.runner import build_controller, run_scenario
from stlcontrol.sim.simulate import simulate
from stlcontrol.sim.uncertainty import Uncertainty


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


#: The methods of a ``--noise`` run, in the table's order.
NOISE_METHODS = ("ours", "open_loop", "mpc")


class _Replay:
    """An open-loop MILP controller whose plan is already solved: ``init`` returns it."""

    def __init__(self, ctrl, state):
        self.ctrl, self.state0, self.name, self.system = ctrl, state, ctrl.name, ctrl.system

    def init(self, x0, t0: float = 0.0):
        return self.state0

    def step(self, state, x, t: float):
        return self.ctrl.step(state, x, t)


def _simulate(scen, ctrl, limit: float, unc: Uncertainty | None) -> dict:
    """One closed-loop run of ``ctrl`` as a method row (``error`` set when it raised)."""
    t0 = time.perf_counter()
    try:
        res = simulate(ctrl.system, ctrl, np.asarray(scen.x0), scen.t_final, scen.dt,
                       spec=scen.formula(), until=scen.until, progress=_timer(limit),
                       uncertainty=unc)
    except RunTimeout as exc:
        return {"wall_s": time.perf_counter() - t0, "timeout": True, "error": str(exc),
                "success": False}
    except Exception as exc:  # a bug or a refusal: recorded, the suite goes on
        return {"wall_s": time.perf_counter() - t0, "timeout": False,
                "error": f"{type(exc).__name__}: {exc}", "success": False}
    m = res.metrics
    solve_s = float(sum(st.solve_time_s for st in res.steps))
    row = {"wall_s": time.perf_counter() - t0, "timeout": False, "error": None,
           "satisfied": bool(m.satisfied), "robustness": float(m.robustness["standard"]),
           "violating_samples": int(m.violating_samples),
           "solver_failures": int(m.solver_failures), "solve_s": solve_s,
           "compute_per_s": solve_s / float(scen.t_final)}
    row["success"] = bool(row["satisfied"] and row["violating_samples"] == 0
                          and row["solver_failures"] == 0)
    solves = getattr(res.final_state, "solves", None)
    if solves is not None:
        row["milp_solves"] = len(solves)
        row["milp_solves_without_solution"] = sum(not r.has_solution for r in solves)
    return row


def mpc_settings(scen, args) -> tuple[float, float]:
    """The MPC horizon (s, whole grid steps) and per-solve time limit (s) of an instance."""
    grid = float(scen.milp.get("grid_dt", 1.0))
    steps = max(1, math.ceil(args.mpc_horizon_fraction * scen.t_final / grid - 1e-9))
    horizon = min(steps * grid, float(scen.t_final))
    return horizon, (args.mpc_time_limit if args.mpc_time_limit else grid)


def run_noise_instance(family: str, seed: int, args) -> tuple[dict, list[dict]]:
    """Row of one instance under ``--noise``, and one row per method."""
    inst = instance(family, seed)
    scen, s = inst.scenario, inst.transform.scale
    unc = Uncertainty(process_noise=args.noise * s, seed=int(seed))
    row: dict = {"name": inst.name, "family": family, "seed": seed,
                 "transform": inst.transform.to_dict(), "system": inst.layout.system,
                 "horizon_s": inst.layout.horizon, "scale": s, "noise_std_base": args.noise,
                 "process_noise": args.noise * s, "noise_seed": int(seed)}
    runs: dict[str, dict] = {}
    ours = build_controller(scen, "decomposition", solver=args.solver)
    runs["ours"] = _simulate(scen, ours, args.run_time_limit, unc)
    limit = args.milp_time_limit or float(scen.milp.get("time_limit", 30.0))
    row["milp_time_limit"] = limit
    t0 = time.perf_counter()
    try:
        milp = build_controller(scen, "milp", time_limit=limit, objective=args.milp_objective)
        plan = milp.init(np.asarray(scen.x0))
    except Exception as exc:  # recorded, the suite goes on
        err = {"wall_s": time.perf_counter() - t0, "timeout": False,
               "error": f"{type(exc).__name__}: {exc}", "success": False}
        runs["open_loop"], row["milp_feasible"] = err, False
    else:
        replay = _Replay(milp, plan)
        clean = _simulate(scen, replay, 10 * limit + 60, None)
        row["milp_feasible"] = bool(clean.get("satisfied")
                                    and clean.get("violating_samples") == 0)
        runs["open_loop"] = (clean if args.noise == 0 else
                             _simulate(scen, replay, 10 * limit + 60, unc))
        if "solve_s" in runs["open_loop"]:  # the plan's solve, counted in each replay
            runs["open_loop"]["milp_solves"] = 1
    horizon, per_solve = mpc_settings(scen, args)
    row["mpc_horizon_s"], row["mpc_time_limit"] = horizon, per_solve
    row["mpc_objective"], row["milp_objective"] = args.mpc_objective, args.milp_objective
    try:
        mpc = build_controller(scen, "milp", mode="mpc", mpc_horizon=horizon,
                               time_limit=per_solve, objective=args.mpc_objective)
    except Exception as exc:
        runs["mpc"] = {"wall_s": 0.0, "timeout": False,
                       "error": f"{type(exc).__name__}: {exc}", "success": False}
    else:
        n_solves = math.ceil(scen.t_final / float(scen.milp.get("grid_dt", 1.0))) + 1
        runs["mpc"] = _simulate(scen, mpc, 3 * n_solves * per_solve + 60, unc)
    methods = []
    for name in NOISE_METHODS:
        r = runs[name]
        if r.get("robustness") is not None:
            r["robustness_base"] = r["robustness"] / s
        row[f"{name}_success"] = r["success"]
        methods.append({"name": inst.name, "family": family, "seed": seed, "method": name,
                        "noise_std_base": args.noise, "process_noise": args.noise * s,
                        "noise_seed": int(seed), "scale": s, "t_final": float(scen.t_final),
                        **r})
    if args.save:
        out = Path(args.save)
        out.mkdir(parents=True, exist_ok=True)
        (out / f"{inst.name}.toml").write_text(inst.toml)
    return row, methods


def noise_summary(rows: list[dict], methods: list[dict]) -> list[dict]:
    """Per family, then all: successes of each method, median robustness (base units) and
    median compute per second of motion."""
    out = []
    for fam in [*dict.fromkeys(r["family"] for r in rows), "all"]:
        rs = [r for r in rows if fam in ("all", r["family"])]
        entry = {"family": fam, "instances": len(rs),
                 "milp_feasible": sum(bool(r["milp_feasible"]) for r in rs)}
        for name in NOISE_METHODS:
            ms = [m for m in methods if m["method"] == name and fam in ("all", m["family"])]
            entry[f"{name}_success"] = sum(bool(m["success"]) for m in ms)
            entry[f"{name}_rho"] = _median(m.get("robustness_base") for m in ms)
            entry[f"{name}_cps"] = _median(m.get("compute_per_s") for m in ms)
        out.append(entry)
    return out


NOISE_COLUMNS = (("family", "family", "{}"), ("instances", "n", "{}"),
                 ("milp_feasible", "MILP plan ok", "{}"),
                 ("ours_success", "ours ok", "{}"), ("open_loop_success", "open loop ok", "{}"),
                 ("mpc_success", "MPC ok", "{}"), ("ours_rho", "ours rho/s", "{:.3f}"),
                 ("open_loop_rho", "open loop rho/s", "{:.3f}"),
                 ("mpc_rho", "MPC rho/s", "{:.3f}"),
                 ("ours_cps", "ours compute s/s", "{:.3f}"),
                 ("open_loop_cps", "open loop compute s/s", "{:.3f}"),
                 ("mpc_cps", "MPC compute s/s", "{:.3f}"))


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


def table_text(summ: list[dict], columns=COLUMNS) -> str:
    """The summary as a fixed-width text table."""
    cells = [[head for _, head, _ in columns]]
    cells += [[fmt.format(row[key]) for key, _, fmt in columns] for row in summ]
    widths = [max(len(r[i]) for r in cells) for i in range(len(columns))]
    lines = ["  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in
                       enumerate(zip(r, widths, strict=True))) for r in cells]
    lines.insert(1, "-" * len(lines[0]))
    return "\n".join(lines)


def table_markdown(summ: list[dict], columns=COLUMNS) -> str:
    """The summary as a Markdown table."""
    head = "| " + " | ".join(h for _, h, _ in columns) + " |"
    sep = "|" + "|".join("---" if i == 0 else "---:" for i in range(len(columns))) + "|"
    body = ["| " + " | ".join(fmt.format(r[k]) for k, _, fmt in columns) + " |"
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
    ap.add_argument("--noise", type=float, default=None, metavar="STD",
                    help="run ours, the open-loop MILP plan and the MILP in MPC mode under"
                    " Gaussian process noise of this std (base units, times the unit scale)")
    ap.add_argument("--mpc-horizon-fraction", type=float, default=0.5,
                    help="with --noise: the MPC horizon as a fraction of T (whole grid steps)")
    ap.add_argument("--mpc-time-limit", type=float, default=None,
                    help="with --noise: HiGHS seconds per MPC solve (default: one grid step)")
    ap.add_argument("--mpc-objective", choices=("none", "robustness", "input"),
                    default="robustness", help="with --noise: the MPC re-solves' objective")
    ap.add_argument("--render", metavar="JSON[,JSON...]",
                    help="only write --markdown from the JSON of finished --noise runs (one"
                    " header, table and note each, in the order given)")
    ap.add_argument("--instances", metavar="JSON",
                    help="run the instances listed in this file (a JSON list of"
                    " {family, seed}, e.g. benchmarks/ci_heldout.json) instead of --count,"
                    " --seed and --families")
    ap.add_argument("--min-success", type=int, default=None, metavar="N",
                    help="exit 1 when fewer than N instances succeed (of the MILP-feasible"
                    " ones when the MILP runs, else of all): the CI gate")
    ap.add_argument("--save", help="directory for each instance's scenario TOML")
    ap.add_argument("--figures", help="directory for a trajectory figure per instance")
    args = ap.parse_args(argv)
    if args.render:
        if not args.markdown:
            ap.error("--render needs --markdown")
        Path(args.markdown).parent.mkdir(parents=True, exist_ok=True)
        docs = [json.loads(Path(f).read_text()) for f in args.render.split(",") if f]
        Path(args.markdown).write_text("\n".join(noise_markdown(d) for d in docs))
        return 0
    fams = [f.strip() for f in args.families.split(",") if f.strip()]
    bad = [f for f in fams if f not in FAMILIES]
    if bad or not fams or args.count < 1:
        ap.error(f"--families: unknown {bad}; families: {', '.join(FAMILIES)}" if bad
                 else "--count must be >= 1 and --families not empty")
    if args.instances:
        try:
            listed = read_instance_list(Path(args.instances))
        except (OSError, ValueError) as exc:
            ap.error(f"--instances {args.instances}: {exc}")
    else:
        listed = [(fams[i % len(fams)], args.seed + i) for i in range(args.count)]
    if args.min_success is not None and args.noise is not None:
        ap.error("--min-success counts the plain runs' successes; it does not take --noise")
    if args.noise is not None and not (math.isfinite(args.noise) and args.noise >= 0):
        ap.error(f"--noise {args.noise!r} must be a number >= 0")
    if not 0 < args.mpc_horizon_fraction <= 1:
        ap.error(f"--mpc-horizon-fraction {args.mpc_horizon_fraction!r} must be in (0, 1]")
    if args.noise is not None and (args.no_milp or args.figures):
        ap.error("--noise runs the MILP (no --no-milp) and draws no figures")
    seeds = [seed for _, seed in listed]
    first, last = min(seeds), max(seeds)
    if any(seed in HELD_OUT_SEEDS for seed in seeds):
        print(f"note: seeds {first}-{last} include held-out seeds (report only, never"
              " tune on them)", file=sys.stderr)
    elif not all(seed in TUNING_SEEDS for seed in seeds):
        print(f"note: seeds {first}-{last} are outside the tuning range", file=sys.stderr)

    if args.noise is not None:
        return main_noise(args, listed, argv)
    rows = []
    tree = commit()  # before the runs: the code they ran with
    t_start = time.perf_counter()
    for fam, seed in listed:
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
    if args.min_success is not None:
        counted = [r for r in rows if r["milp_feasible"] is not False]
        wins = sum(bool(r["success"]) for r in counted)
        verdict = "ok" if wins >= args.min_success else "FAILED"
        print(f"\ngate: {wins} of {len(counted)} solved, at least {args.min_success}"
              f" needed: {verdict}")
        if wins < args.min_success:
            for r in counted:
                if not r["success"]:
                    print(f"  not solved: {r['name']} ({r['outcome']})")
            return 1
    return 0


def read_instance_list(path: Path) -> list[tuple[str, int]]:
    """The ``(family, seed)`` pairs of an ``--instances`` file: a JSON list of objects with
    a ``family`` (one of :data:`~stlcontrol.problems.FAMILIES`) and an integer ``seed``, or
    an object whose ``instances`` key holds that list (the form ``ci_heldout.json`` has,
    with the command that chose them beside it)."""
    data = json.loads(path.read_text())
    items = data.get("instances") if isinstance(data, dict) else data
    if not isinstance(items, list) or not items:
        raise ValueError("expected a non-empty list of {family, seed} objects"
                         " (or an object with an 'instances' list)")
    out = []
    for k, item in enumerate(items):
        fam = item.get("family") if isinstance(item, dict) else None
        seed = item.get("seed") if isinstance(item, dict) else None
        if fam not in FAMILIES:
            raise ValueError(f"entry {k}: family {fam!r} is not one of {', '.join(FAMILIES)}")
        if not isinstance(seed, int) or isinstance(seed, bool):
            raise ValueError(f"entry {k}: seed {seed!r} is not an integer")
        out.append((fam, seed))
    return out


def _span(values: list[float]) -> str:
    return "-" if not values else (f"{values[0]:.2f}" if values[0] == values[-1] else
                                   f"{values[0]:.2f}-{values[-1]:.2f}")


def noise_markdown(doc: dict) -> str:
    """The table file of a ``--noise`` run's JSON document: a header line (command, commit,
    date, machine), the table, a note on the settings."""
    mach = doc["machine"]
    rows = doc["instances"]
    grids = sorted({r["mpc_horizon_s"] / r["horizon_s"] for r in rows if "mpc_horizon_s" in r})
    limits = sorted({r["mpc_time_limit"] for r in rows if "mpc_time_limit" in r})
    head = (f"Measured with `python {doc['command']}` at commit `{doc['commit']}`,"
            f" {doc['date_utc']} UTC, on {mach['cpu']} ({mach['cpus']} cores), Python"
            f" {mach['python']}" + "".join(f", {k} {v}" for k, v in mach["versions"].items()
                                           if v) + ".")
    std = rows[0]["noise_std_base"] if rows else math.nan
    note = (f"Process noise std {std:g} base units (times each instance's unit scale)"
            + (", the same draws for the three methods of an instance." if std else ".")
            + " Successes are counted out of"
            " the n instances; MILP plan ok: the open-loop plan satisfies the spec without"
            f" noise. MPC: horizon {_span(grids)} of the deadline T (whole grid steps),"
            f" {', '.join(f'{v:g}' for v in limits)} s per solve,"
            f" objective {rows[0].get('mpc_objective', '-') if rows else '-'}. compute s/s:"
            " solve time per second of motion (median).")
    if not doc.get("complete", True):
        note += f" Stopped after {len(rows)} instances."
    return "\n\n".join([head, table_markdown(doc["summary"], NOISE_COLUMNS), note]) + "\n"


def _write(args, doc: dict) -> None:
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(json_safe(doc), indent=1))
    if args.markdown:
        Path(args.markdown).parent.mkdir(parents=True, exist_ok=True)
        Path(args.markdown).write_text(noise_markdown(json_safe(doc)))


def main_noise(args, listed: list[tuple[str, int]], argv) -> int:
    """The ``--noise`` run: three methods per instance under the same noise draws."""
    rows: list[dict] = []
    methods: list[dict] = []
    tree = commit()
    t_start = time.perf_counter()
    command = " ".join(shlex.quote(a) for a in [sys.argv[0], *(argv or sys.argv[1:])])
    for i, (fam, seed) in enumerate(listed):
        row, ms = run_noise_instance(fam, seed, args)
        rows.append(row)
        methods.extend(ms)
        cells = "  ".join(
            f"{m['method']} {'ok' if m['success'] else 'FAIL'}"
            f" rho/s {m.get('robustness_base', math.nan):7.3f}"
            f" {m.get('compute_per_s', math.nan):6.3f} s/s" for m in ms)
        print(f"{row['name']:<22} {row['system'][:6]:<6} scale {row['scale']:9.3g}"
              f"  plan {'ok' if row['milp_feasible'] else 'no':<3} {cells}", flush=True)
        summ = noise_summary(rows, methods)
        # written after every instance, so that a stopped run leaves its finished rows
        _write(args, {"instances": rows, "methods": methods, "summary": summ,
                      "complete": i + 1 == len(listed), "command": command,
                      "machine": machine(), "commit": tree,
                      "date_utc": time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime())})
    summ = noise_summary(rows, methods)
    print()
    print(table_text(summ, NOISE_COLUMNS))
    print(f"\nnoise std {args.noise:g} base units; compute s/s: solve time per second of"
          f" motion; total {time.perf_counter() - t_start:.0f} s")
    return 0


if __name__ == "__main__":
    np.seterr(all="ignore")
    sys.exit(main())
