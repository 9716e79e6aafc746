"""Time the QP solvers available here on the QPs of the SQP fast path.

The scenario is run once closed loop with ``solver = "sqp"`` (DAQP) and every QP the SQP
solver sets up is recorded (H, gradient, row Jacobian, bounds, the warm-start multipliers).
Each candidate then solves every recorded QP, warm started the way it allows, called the
cheapest way from Python (CasADi's conic plugins through ``Function.buffer``, so without the
DM conversions of an ordinary call). Printed per solver: median and p99 time per QP (us),
the number of QPs it did not solve, and its largest distance to DAQP's solution.

Usage::

    python benchmarks/qp_solvers.py [--scenario paper] [--solvers daqp proxsuite ...]

The Python solvers other than DAQP (``osqp``, ``proxsuite``) are not dependencies of the
package; a solver that cannot be imported gets an ERROR row.

Times are from one run on a possibly shared machine: compare ratios, not absolutes.
"""

from __future__ import annotations

import argparse
import sys
import time

import casadi as ca
import numpy as np

import _report
from stlcontrol.runner import build_controller
from stlcontrol.scenario import load_scenario
from stlcontrol.sim.simulate import simulate

INF = 1e30


def record_qps(scenario) -> tuple[list[dict], int, int, list]:
    """Run the SQP closed loop and record every QP (as DAQP saw it) and every step's
    ``(p, warm)`` arguments."""
    ctrl = build_controller(scenario, solver="sqp")
    sqp = ctrl.program.backend
    daqp_mod = sqp._daqp
    qps = []
    calls = []
    solve = sqp.solve

    def recording_solve(p, warm=None):
        calls.append((p.copy(), warm))
        return solve(p, warm)

    class Recorder:
        @staticmethod
        def solve(H, f, A, bu, bl, sense, **kw):
            qps.append({"H": H.copy(), "f": f.copy(), "A": A.copy(), "bu": bu.copy(),
                        "bl": bl.copy(), "lam": np.array(kw["dual_start"], float)})
            return daqp_mod.solve(H, f, A, bu, bl, sense, **kw)

    sqp._daqp = Recorder
    sqp.solve = recording_solve
    simulate(ctrl.system, ctrl, np.asarray(scenario.x0), scenario.t_final, scenario.dt,
             spec=scenario.formula())
    sqp._daqp = daqp_mod
    del sqp.solve
    return qps, sqp.n, sqp.n_rows, (sqp, calls)


def step_breakdown(sqp, calls, repeat: int = 5) -> dict:
    """Median per step (us) of the whole SQP step, its data-function call and its DAQP
    call, replayed on the recorded steps after the first (warm started); the rest is the
    Python around them. Each figure is the best of ``repeat`` passes (least disturbed)."""
    warm_calls = [c for c in calls if c[1] is not None]

    def best(fn):
        times = []
        for _ in range(repeat):
            t = []
            for p, warm in warm_calls:
                t0 = time.perf_counter()
                fn(p, warm)
                t.append(time.perf_counter() - t0)
            times.append(np.median(t))
        return float(min(times)) * 1e6

    def data(p, warm):
        sqp._args[0][:] = warm.w
        sqp._args[1][:] = p
        sqp._data.call()

    daqp_mod = sqp._daqp
    captured = []

    class Capture:
        @staticmethod
        def solve(*a, **kw):
            captured.append((a, kw))
            return daqp_mod.solve(*a, **kw)

    sqp._daqp = Capture
    for p, warm in warm_calls:
        sqp.solve(p, warm)
    sqp._daqp = daqp_mod
    qp_args = [([x.copy() for x in a], dict(kw)) for a, kw in captured]
    counter = [0]

    def qp(p, warm):  # the QPs of the steps in order (one per warm step)
        a, kw = qp_args[counter[0] % len(qp_args)]
        counter[0] += 1
        daqp_mod.solve(*a, **kw)

    total = best(sqp.solve)
    t_data = best(data)
    t_qp = best(qp)
    return {"step": total, "data": t_data, "qp": t_qp, "python": total - t_data - t_qp}


def feasible(q, x, n, tol=1e-5) -> bool:
    """x satisfies the QP's bounds and rows to within tol (and is finite)."""
    ax = np.concatenate([x, q["A"] @ x])
    return bool(np.all(np.isfinite(x)) and np.all(ax >= q["bl"] - tol)
                and np.all(ax <= q["bu"] + tol))


def time_daqp(qps, n, nr, warm: bool = True):
    import daqp

    sense = np.zeros(n + nr, dtype=np.int32)
    out = []
    for q in qps:
        kw = {"dual_start": q["lam"]} if warm else {}
        t0 = time.perf_counter()
        d, _, flag, _ = daqp.solve(q["H"], q["f"], q["A"], q["bu"], q["bl"], sense, **kw)
        out.append((time.perf_counter() - t0, flag >= 1, d))
    return out


def time_proxsuite(qps, n, nr):
    import proxsuite

    dense = proxsuite.proxqp.dense
    qp = dense.QP(n, 0, nr, True)
    qp.settings.eps_abs = 1e-8
    qp.settings.verbose = False
    qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
    first = qps[0]
    qp.init(first["H"], first["f"], None, None, first["A"], first["bl"][n:], first["bu"][n:],
            first["bl"][:n], first["bu"][:n])
    out = []
    for q in qps:
        t0 = time.perf_counter()
        qp.update(q["H"], q["f"], None, None, q["A"], q["bl"][n:], q["bu"][n:],
                  q["bl"][:n], q["bu"][:n])
        qp.solve()
        ok = qp.results.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
        out.append((time.perf_counter() - t0, ok, np.array(qp.results.x)))
    return out


def time_osqp(qps, n, nr):
    import osqp
    import scipy.sparse as sp

    first = qps[0]
    P = sp.triu(sp.csc_matrix(np.ones((n, n)))).tocsc()
    A = sp.csc_matrix(np.vstack([np.eye(n), np.ones((nr, n))]))
    solver = osqp.OSQP()

    def vals(q):
        Pd = sp.triu(sp.csc_matrix(q["H"] + 0 * np.ones((n, n)))).tocsc()
        Ad = sp.csc_matrix(np.vstack([np.eye(n), q["A"]]) + 0 * A.toarray())
        return Pd, Ad

    Pd, Ad = vals(first)
    solver.setup(P=Pd, q=first["f"], A=Ad, l=np.maximum(first["bl"], -INF),
                 u=np.minimum(first["bu"], INF), verbose=False, eps_abs=1e-6, eps_rel=1e-6,
                 polish=True, warm_starting=True)
    out = []
    for q in qps:
        Pd, Ad = vals(q)  # sparsity fixed (all entries stored), values change
        t0 = time.perf_counter()
        solver.update(Px=Pd.data, Ax=Ad.data, q=q["f"], l=q["bl"], u=q["bu"])
        res = solver.solve()
        ok = res.info.status_val in (1, 2)  # solved, solved inaccurate
        out.append((time.perf_counter() - t0, ok, np.asarray(res.x)))
    del P
    return out


def time_conic(plugin: str, opts: dict):
    def run(qps, n, nr):
        H = ca.Sparsity.dense(n, n)
        A = ca.Sparsity.dense(nr, n)
        solver = ca.conic("qp", plugin, {"h": H, "a": A}, {"error_on_fail": False, **opts})
        names_in = solver.name_in()
        args = {nm: np.zeros(solver.nnz_in(i)) for i, nm in enumerate(names_in)}
        x_out = np.zeros(n)
        lam_a = np.zeros(nr)
        lam_x = np.zeros(n)
        cost = np.zeros(1)
        buf, call = solver.buffer()
        for i, nm in enumerate(names_in):
            buf.set_arg(i, memoryview(args[nm]))
        outs = {"x": x_out, "cost": cost, "lam_a": lam_a, "lam_x": lam_x}
        for i, nm in enumerate(solver.name_out()):
            buf.set_res(i, memoryview(outs[nm]))
        out = []
        for q in qps:
            t0 = time.perf_counter()
            args["h"][:] = q["H"].ravel(order="F")
            args["g"][:] = q["f"]
            args["a"][:] = q["A"].ravel(order="F")
            args["lbx"][:] = q["bl"][:n]
            args["ubx"][:] = q["bu"][:n]
            args["lba"][:] = q["bl"][n:]
            args["uba"][:] = q["bu"][n:]
            args["lam_x0"][:] = q["lam"][:n]
            args["lam_a0"][:] = q["lam"][n:]
            call()
            elapsed = time.perf_counter() - t0
            # Function.buffer gives no stats: judge by primal feasibility of the answer
            out.append((elapsed, feasible(q, x_out, n), x_out.copy()))
        return out

    return run


CANDIDATES = {
    "daqp": time_daqp,
    "daqp-cold": lambda qps, n, nr: time_daqp(qps, n, nr, warm=False),
    "proxsuite": time_proxsuite,
    "osqp": time_osqp,
    "casadi-daqp": time_conic("daqp", {}),
    "casadi-qpoases": time_conic("qpoases", {"printLevel": "none", "sparse": False}),
    "casadi-qrqp": time_conic("qrqp", {"print_iter": False, "print_header": False}),
    "casadi-proxqp": time_conic("proxqp", {}),
    "casadi-osqp": time_conic("osqp", {"osqp": {"verbose": False}}),
    "casadi-hpipm": time_conic("hpipm", {}),
    "casadi-highs": time_conic("highs", {"highs": {"output_flag": False}}),
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="paper")
    ap.add_argument("--solvers", nargs="+", default=list(CANDIDATES), choices=list(CANDIDATES))
    ap.add_argument("--markdown", metavar="PATH",
                    help="write the table as a markdown file (e.g. docs/tables/qp_solvers.md)")
    args = ap.parse_args(argv)
    scenario = load_scenario(args.scenario)
    qps, n, nr, (sqp, calls) = record_qps(scenario)
    print(f"scenario {scenario.name}: {len(qps)} QPs, {n} variables, {nr} rows;"
          f" QP data function {sqp.codegen_note}")
    b = step_breakdown(sqp, calls)
    split = (f"SQP step (median over the warm-started steps, best of 5 passes): {b['step']:.1f}"
             f" us = data function {b['data']:.1f} + DAQP {b['qp']:.1f} + Python"
             f" {b['python']:.1f}")
    print(split)
    md_rows = []
    ref = None
    rows = []
    for name in args.solvers:
        try:
            res = CANDIDATES[name](qps, n, nr)
        except Exception as exc:  # a solver that cannot run is a row, not the end
            rows.append((name, f"ERROR {type(exc).__name__}: {exc}"))
            md_rows.append([name, f"ERROR {type(exc).__name__}: {exc}".splitlines()[0][:120],
                            "-", "-", "-"])
            continue
        t = np.array([r[0] for r in res]) * 1e6
        fails = sum(not r[1] for r in res)
        xs = np.array([r[2] for r in res])
        if ref is None and name == "daqp":
            ref = xs
        dist = float(np.max(np.abs(xs - ref))) if ref is not None else float("nan")
        rows.append((name, f"{np.median(t):9.1f} {np.percentile(t, 99):9.1f} {fails:6d}"
                           f" {dist:12.2e}"))
        md_rows.append([name, f"{np.median(t):.1f}", f"{np.percentile(t, 99):.1f}", str(fails),
                        f"{dist:.1e}"])
    print(f"{'solver':16s} {'median us':>9s} {'p99 us':>9s} {'fails':>6s} {'max |x - daqp|':>12s}")
    for name, text in rows:
        print(f"{name:16s} {text}")
    if args.markdown:
        titles = ["solver", "median us", "p99 us", "not solved", "max distance to DAQP's x"]
        _report.write_markdown(
            args.markdown, _report.command(__file__, argv),
            _report.markdown_table(titles, md_rows, right=[1, 2, 3, 4]),
            notes=[f"Scenario {scenario.name}: {len(qps)} QPs of {n} variables and {nr} rows,"
                   " recorded from one closed-loop SQP run; each solver warm started the way"
                   " it allows, CasADi's plugins called through `Function.buffer`. 'not"
                   " solved': answers failing the feasibility check (1e-5).", split + "."])
    return 0


if __name__ == "__main__":
    sys.exit(main())
