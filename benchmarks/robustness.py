"""Time :func:`stlcontrol.stl.semantics.robustness` on random traces, and rtamt if installed.

Formulas (dt = 1, intervals in samples):

(a) ``G[0,100](x >= -3)``
(b) ``F[40,60](x >= 1) & G[0,150](y <= 2)``
(c) ``(x >= 0) U[10,50] (y >= 1)``
(d) ``G[0,1000](F[0,50](x >= 0.5))``

Usage::

    python benchmarks/robustness.py [--sizes 1e3 1e4 1e5 1e6] [--repeat 5] [--json out.json]
                                    [--kernel auto|numba|numpy]

Times are the best of ``--repeat`` runs (seconds), after one untimed call; ``first call`` is
the time of that first call of the process for the formula (for the compiled kernels it
includes importing numba and loading the kernels from numba's on-disk cache, or compiling
them when the cache is cold), reported apart and not counted in the per-call time.
``--kernel`` is passed to ``robustness`` (default: its own default, ``auto``). ``numpy pass``
is the best time of one numpy pass over the same array (``x - 0.5``: one read and one write of
N floats), timed alternately with the robustness so that a busy moment of the machine falls on
both, and ``/pass`` the ratio of the robustness time to it: how far the semantics is from
memory speed. rtamt (offline, discrete time) runs on the same
traces up to the size where one run would take more than ``--rtamt-budget`` seconds (estimated
from the previous size, linearly in N); larger sizes print ``skipped``. For (a), (b), (d) the
values are also compared with rtamt's (they must agree exactly); for (c) they differ by
definition (rtamt checks the left side on ``[t, t')``, we on ``[t, t']``), so only the time is
compared.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

from stlcontrol.stl.ast import Always, Eventually, Until
from stlcontrol.stl.expr import signal
from stlcontrol.stl.kernels import KERNELS, choose
from stlcontrol.stl.semantics import robustness

x, y = signal("x"), signal("y")

FORMULAS = {
    "a": (
        "G[0,100](x >= -3)",
        Always(x >= -3, 0, 100),
        "always[0:100](x >= -3)",
    ),
    "b": (
        "F[40,60](x >= 1) & G[0,150](y <= 2)",
        Eventually(x >= 1, 40, 60) & Always(y <= 2, 0, 150),
        "(eventually[40:60](x >= 1)) and (always[0:150](y <= 2))",
    ),
    "c": (
        "(x >= 0) U[10,50] (y >= 1)",
        Until(x >= 0, y >= 1, 10, 50),
        "(x >= 0) until[10:50] (y >= 1)",
    ),
    "d": (
        "G[0,1000](F[0,50](x >= 0.5))",
        Always(Eventually(x >= 0.5, 0, 50), 0, 1000),
        "always[0:1000](eventually[0:50](x >= 0.5))",
    ),
}


def machine() -> str:
    u = platform.uname()
    proc = platform.processor() or u.machine
    cpu = ""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        import numba

        extra = f" | numba {numba.__version__}"
    except ImportError:
        extra = " | numba not installed"
    return (
        f"{u.system} {u.release} {u.machine} | processor: {proc} | cpu: {cpu or '?'} |"
        f" nproc: {os.cpu_count()} | python {platform.python_version()} | numpy {np.__version__}"
        + extra
    )


def best_of_pair(fn, ref, repeat: int) -> tuple[float, float, object]:
    """Best times of ``fn`` and ``ref``, called alternately (so that a busy moment of the
    machine falls on both), and the last value of ``fn``."""
    best, best_ref, out = float("inf"), float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        t1 = time.perf_counter()
        ref()
        t2 = time.perf_counter()
        best, best_ref = min(best, t1 - t0), min(best_ref, t2 - t1)
    return best, best_ref, out


def make_trace(n: int, seed: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {"x": rng.normal(0.0, 2.0, n), "y": rng.normal(0.0, 2.0, n)}


def rtamt_spec(text: str):
    import rtamt

    spec = rtamt.StlDiscreteTimeSpecification()
    spec.declare_var("x", "float")
    spec.declare_var("y", "float")
    spec.spec = text
    spec.parse()
    return spec


def rtamt_run(spec, trace, n):
    # rtamt may extend the lists it is given: build fresh ones for every run (not timed).
    data = {"time": list(range(n)), "x": trace["x"].tolist(), "y": trace["y"].tolist()}
    t0 = time.perf_counter()
    out = spec.evaluate(data)
    return time.perf_counter() - t0, np.array([v for _, v in out])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sizes", type=float, nargs="+", default=[1e3, 1e4, 1e5, 1e6])
    p.add_argument("--repeat", type=int, default=5, help="best of this many runs (default 5)")
    p.add_argument("--rtamt-repeat", type=int, default=1, help="runs of rtamt per size")
    p.add_argument("--rtamt-budget", type=float, default=30.0,
                   help="skip rtamt where one run is expected to exceed this (seconds)")
    p.add_argument("--no-rtamt", action="store_true", help="do not run rtamt")
    p.add_argument("--formulas", nargs="+", default=list(FORMULAS), choices=list(FORMULAS))
    p.add_argument("--kernel", choices=KERNELS, default=None,
                   help="robustness(kernel=...): the compiled or the numpy path (default auto)")
    p.add_argument("--json", metavar="PATH", help="write the results to this JSON file")
    p.add_argument("--markdown", type=Path,
                   help="write the table as a markdown file (docs/tables/robustness.md)")
    args = p.parse_args(argv)
    sizes = [int(s) for s in args.sizes]

    have_rtamt = False
    if not args.no_rtamt:
        try:
            import rtamt  # noqa: F401

            have_rtamt = True
        except ImportError as exc:
            print(f"rtamt not available ({exc}); timing stlcontrol only")

    print(f"machine: {machine()}")
    print(f"best of {args.repeat} (stlcontrol), {args.rtamt_repeat} (rtamt); seconds;"
          f" kernel={args.kernel or 'auto'}")
    header = (f"{'formula':<40} {'N':>9} {'path':>5} {'first call':>10} {'stlcontrol':>11}"
              f" {'numpy pass':>11} {'/pass':>6}")
    if have_rtamt:
        header += f" {'rtamt':>10} {'ratio':>9}  agree"
    print(header)
    print("-" * len(header))

    results = []
    for key in args.formulas:
        label, phi, text = FORMULAS[key]
        spec = rtamt_spec(text) if have_rtamt else None
        prev = None  # (n, seconds) of the last rtamt run
        for n in sizes:
            trace = make_trace(n, seed=n)
            path = choose(args.kernel, n)
            t0 = time.perf_counter()
            robustness(phi, trace, kernel=args.kernel)  # first call: not counted below
            t_first = time.perf_counter() - t0
            t_ours, t_pass, rho = best_of_pair(
                lambda phi=phi, trace=trace: robustness(phi, trace, kernel=args.kernel),
                lambda trace=trace: np.subtract(trace["x"], 0.5), args.repeat)
            row = {"formula": key, "text": label, "n": n, "kernel": path,
                   "first_call_s": t_first, "stlcontrol_s": t_ours,
                   "numpy_pass_s": t_pass, "ratio_to_pass": t_ours / t_pass}
            line = (f"({key}) {label:<36} {n:>9} {path:>5} {t_first:>10.3e} {t_ours:>11.3e}"
                    f" {t_pass:>11.3e} {t_ours / t_pass:>6.1f}")
            if have_rtamt:
                estimate = None if prev is None else prev[1] * n / prev[0]
                if estimate is not None and estimate > args.rtamt_budget:
                    line += f" {'skipped':>10} {'':>9}  (est. {estimate:.0f} s)"
                    row["rtamt_s"] = None
                else:
                    t_rt, rho_rt = float("inf"), None
                    for _ in range(args.rtamt_repeat):
                        t, rho_rt = rtamt_run(spec, trace, n)
                        t_rt = min(t_rt, t)
                    prev = (n, t_rt)
                    same = bool(np.array_equal(rho, rho_rt))
                    agree = "yes" if same else ("differs (U)" if key == "c" else "NO")
                    line += f" {t_rt:>10.3e} {t_rt / t_ours:>8.0f}x  {agree}"
                    row.update(rtamt_s=t_rt, ratio=t_rt / t_ours, agree=same)
            print(line, flush=True)
            results.append(row)

    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"machine": machine(), "repeat": args.repeat, "kernel": args.kernel,
                       "results": results}, fh, indent=2)
        print(f"wrote {args.json}")
    if args.markdown:
        write_markdown(args, argv, results, have_rtamt)
    return 0


def write_markdown(args, argv, results: list[dict], have_rtamt: bool) -> None:
    """The table of docs/language.md, "Complexity" (benchmarks/_report.py's format)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import _report

    titles = ["formula", "N", "path", "first call s", "robustness ms", "numpy pass ms",
              "/ pass"]
    if have_rtamt:
        titles += ["rtamt s", "agrees with rtamt"]
    body = []
    for row in results:
        cells = [f"({row['formula']}) `{row['text']}`", str(row["n"]), row["kernel"],
                 _report.cell(row["first_call_s"], "{:.3f}"),
                 _report.cell(row["stlcontrol_s"] * 1e3, "{:.2f}"),
                 _report.cell(row["numpy_pass_s"] * 1e3, "{:.3f}"),
                 _report.cell(row["ratio_to_pass"], "{:.1f}")]
        if have_rtamt:
            agree = row.get("agree")
            if agree is not None and not agree and row["formula"] == "c":
                agree = "differs by definition"
            cells += [_report.cell(row.get("rtamt_s"), "{:.1f}"), _report.cell(agree)]
        body.append(cells)
    notes = [f"Best of {args.repeat} calls after one untimed first call (its time is the"
             " `first call` column: for numba, importing it and loading the kernels from its"
             " on-disk cache); `numpy pass` is `x - 0.5` over the same array, timed"
             " alternately with the robustness; `/ pass` is their ratio."]
    _report.write_markdown(args.markdown, _report.command(__file__, argv),
                           _report.markdown_table(titles, body, right=[1, 3, 4, 5, 6, 7]),
                           notes=notes)


if __name__ == "__main__":
    sys.exit(main())
