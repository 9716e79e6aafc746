"""One open-loop MILP solve on a scenario with chosen settings: time to the first satisfying plan.

    python benchmarks/milp_variants.py                                # paper's [milp] table
    python benchmarks/milp_variants.py --grid-dt 1 --objective none --box default
    python benchmarks/milp_variants.py --between samples --then none --json out/v.json

Builds the model with ``encode_milp`` from the scenario's [milp] table, overridden by the
options given, solves it with ``solve_model`` and replays every incumbent at the simulation
step through the exact ZOH (``make_replay``). Prints the model size, the encoding time, each
incumbent (seconds since the HiGHS solve started, objective, replay verdict and robustness),
and the final plan's input effort and path length at the simulation step. These are the
figures of the table in docs/method.md (section "The MILP baseline").
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from stlcontrol.control.milp import encode_milp, make_replay, solve_model  # noqa: E402
from stlcontrol.dynamics import exact_zoh  # noqa: E402
from stlcontrol.scenario import load_scenario  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="paper")
    ap.add_argument("--grid-dt", type=float, default=None)
    ap.add_argument("--between", choices=("auto", "hull", "samples", "grid"), default=None)
    ap.add_argument("--objective", choices=("robustness", "input", "none"), default=None)
    ap.add_argument("--then", choices=("none", "input"), default=None)
    ap.add_argument("--input-weight", type=float, default=None)
    ap.add_argument("--box", choices=("scenario", "default"), default="scenario",
                    help="default: drop [milp.state_bounds] (|position| <= 100, |other| <= 10)")
    ap.add_argument("--vmax", type=float, default=None,
                    help="override the speed bound of every non-position state")
    ap.add_argument("--time-limit", type=float, default=None)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)

    scen = load_scenario(args.scenario)
    system, phi = scen.system(), scen.formula()
    cfg = dict(scen.milp)
    for key, value in (("grid_dt", args.grid_dt), ("between", args.between),
                       ("objective", args.objective), ("input_weight", args.input_weight),
                       ("time_limit", args.time_limit)):
        if value is not None:
            cfg[key] = value
    if args.then is not None:
        cfg["then"] = None if args.then == "none" else args.then
    bounds = dict(cfg.get("state_bounds") or {}) if args.box == "scenario" else {}
    if args.vmax is not None:
        pos = set(system.position_names or ())
        bounds.update({n: args.vmax for n in system.state_names if n not in pos})
    grid_dt = float(cfg.get("grid_dt", 1.0))
    t0 = time.perf_counter()
    model = encode_milp(system, phi, np.asarray(scen.x0), scen.t_final, grid_dt,
                        sides=cfg.get("sides", 8), rho_min=cfg.get("rho_min", 0.0),
                        rho_max=cfg.get("rho_max"), state_bounds=bounds or None,
                        sample_dt=scen.dt, between=cfg.get("between", "auto"),
                        objective=cfg.get("objective", "robustness"),
                        input_weight=cfg.get("input_weight"))
    encode_s = time.perf_counter() - t0
    print(f"scenario {scen.name}: {cfg}")
    print(f"model: {model.n_binaries} binaries, {model.n_constraints} rows "
          f"({model.n_between_rows} between grid points, {model.between}), encoded in "
          f"{encode_s:.2f} s")
    replay = make_replay(system, phi, grid_dt, scen.dt)
    res = solve_model(model, time_limit=cfg.get("time_limit", 60.0),
                      mip_gap=cfg.get("mip_gap", 1e-3), highs_options=cfg.get("highs_options"),
                      replay=replay, then=cfg.get("then"))
    print(f"{res.status}: solve {res.solve_time_s:.2f} s, first satisfying plan "
          f"{res.time_to_first_plan_s - res.setup_time_s:.2f} s into the solve "
          f"({res.time_to_first_plan_s:.2f} s from the start of the encoding)")
    for inc in res.incumbents:
        print(f"  t {inc.time_s:8.2f} s  phase {inc.phase}  objective {inc.objective:10.4f}  "
              f"replay {'satisfied' if inc.satisfied else 'VIOLATED'}  rho {inc.robustness:.4f}")
    out = res.solver_info()
    if res.has_solution:
        Ad, Bd = exact_zoh(*system.linear, scen.dt)
        r = int(round(grid_dt / scen.dt))
        x, pts = res.states[0], [res.states[0]]
        for k in range(res.inputs.shape[0]):
            for _ in range(r):
                x = Ad @ x + Bd @ res.inputs[k]
                pts.append(x)
        pts = np.array(pts)
        ipos = [system.state_names.index(n) for n in (system.position_names or ())]
        dist = float(np.sum(np.linalg.norm(np.diff(pts[:, ipos], axis=0), axis=1)))
        out |= {"sum_abs_u": float(np.sum(np.abs(res.inputs))), "distance": dist}
        print(f"final plan: sum |u| {out['sum_abs_u']:.3f}, distance {dist:.2f} m")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
