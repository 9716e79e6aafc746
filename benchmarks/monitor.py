"""Time the online monitor (:class:`stlcontrol.monitor.Monitor`), and rtamt's if installed.

Formulas (dt = 1), as in ``benchmarks/robustness.py``:

(a) ``G[0,100](x >= -3)``
(b) ``F[40,60](x >= 1) & G[0,150](y <= 2)``
(c) ``(x >= 0) U[10,50] (y >= 1)``
(d) ``G[0,1000](F[0,50](x >= 0.5))``

Usage::

    python benchmarks/monitor.py [--samples 20000] [--chunk-samples 1000000] [--chunk 1000]
                                 [--repeat 3] [--json out.json] [--markdown docs/tables/monitor.md]

Per formula, on a random trace (x, y ~ N(0, 2), unbounded):

* one sample per ``update`` call over ``--samples`` samples: throughput (samples/s, the whole
  loop), and the median and 99th percentile of one call (``time.perf_counter`` around each
  call), over all samples and over the first horizon only (while the interval at time 0 is
  still being narrowed, the costlier part);
* chunks of ``--chunk`` samples over ``--chunk-samples`` samples: throughput, best of
  ``--repeat``; the delayed values are checked against the offline ``robustness``;
* rtamt's online monitor (``StlDiscreteTimeSpecification``, ``pastify``, ``update`` per
  sample) over ``--rtamt-samples`` samples when ``import rtamt`` works (otherwise a note is
  printed), its values compared with our delayed values.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from stlcontrol.monitor import Monitor
from stlcontrol.stl.parser import parse
from stlcontrol.stl.semantics import robustness

FORMULAS = {
    "a": ("G[0,100](x >= -3)", "always[0:100](x >= -3)"),
    "b": ("F[40,60](x >= 1) & G[0,150](y <= 2)",
          "(eventually[40:60](x >= 1)) and (always[0:150](y <= 2))"),
    "c": ("(x >= 0) U[10,50] (y >= 1)", "(x >= 0) until[10:50] (y >= 1)"),
    "d": ("G[0,1000](F[0,50](x >= 0.5))", "always[0:1000](eventually[0:50](x >= 0.5))"),
}


def make_trace(n: int, seed: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {"x": rng.normal(0.0, 2.0, n), "y": rng.normal(0.0, 2.0, n)}


def one_sample(text: str, trace: dict[str, np.ndarray]) -> dict:
    m = Monitor(text, 1.0)
    names = sorted(m.signals)
    n = len(trace["x"])
    rows = np.column_stack([trace[k] for k in names]).tolist()
    samples = [dict(zip(names, r, strict=True)) for r in rows]
    times = np.empty(n)
    clock = time.perf_counter
    update = m.update
    t_start = clock()
    for i, s in enumerate(samples):
        t0 = clock()
        update(s)
        times[i] = clock() - t0
    total = clock() - t_start
    H = m.horizon_steps
    first = times[: min(H, n)]
    return {
        "horizon_steps": H,
        "samples": n,
        "per_sample_per_s": n / total,
        "median_us": float(np.median(times) * 1e6),
        "p99_us": float(np.percentile(times, 99) * 1e6),
        "first_horizon_median_us": float(np.median(first) * 1e6) if first.size else None,
        "after_horizon_median_us": float(np.median(times[H:]) * 1e6) if n > H else None,
    }


def chunked(text: str, trace: dict[str, np.ndarray], chunk: int, repeat: int) -> dict:
    phi = parse(text)
    names = sorted(phi.signals())
    n = len(trace["x"])
    best, delayed = float("inf"), None
    for _ in range(repeat):
        m = Monitor(phi, 1.0)
        parts = []
        t0 = time.perf_counter()
        for i in range(0, n, chunk):
            parts.append(m.update({k: trace[k][i:i + chunk] for k in names}).delayed)
        best = min(best, time.perf_counter() - t0)
        delayed = np.concatenate(parts)
    assert delayed is not None
    H = phi_steps = Monitor(phi, 1.0).horizon_steps
    off = robustness(phi, {k: trace[k] for k in names}, 1.0)
    agree = bool(np.array_equal(delayed[H:], off[: n - phi_steps]))
    return {"chunk": chunk, "chunk_samples": n, "chunk_per_s": n / best, "agree": agree}


def rtamt_online(rtamt_text: str, text: str, trace: dict[str, np.ndarray],
                 n: int) -> tuple[float, bool]:
    """rtamt's online throughput, and whether its outputs equal our delayed values once
    both have warmed up (from twice the horizon on: rtamt's pastified conjunction of
    operands of unequal horizons stays -inf a little longer)."""
    import rtamt

    spec = rtamt.StlDiscreteTimeSpecification()
    spec.declare_var("x", "float")
    spec.declare_var("y", "float")
    spec.spec = rtamt_text
    spec.parse()
    spec.pastify()
    xs, ys = trace["x"][:n].tolist(), trace["y"][:n].tolist()
    out = []
    t0 = time.perf_counter()
    for i in range(n):
        out.append(spec.update(i, [("x", xs[i]), ("y", ys[i])]))
    rate = n / (time.perf_counter() - t0)
    m = Monitor(text, 1.0)
    ours = m.update({k: trace[k][:n] for k in sorted(m.signals)}).delayed
    start = 2 * m.horizon_steps
    return rate, bool(np.array_equal(np.asarray(out[start:], dtype=float), ours[start:]))


COLUMNS = [
    ("formula", "label", "{}"),
    ("H", "horizon_steps", "{}"),
    ("one sample: samples/s", "per_sample_per_s", "{:.3g}"),
    ("median us", "median_us", "{:.1f}"),
    ("p99 us", "p99_us", "{:.1f}"),
    ("median us, first H", "first_horizon_median_us", "{:.1f}"),
    ("median us, after H", "after_horizon_median_us", "{:.1f}"),
    ("chunks: samples/s", "chunk_per_s", "{:.3g}"),
    ("delayed = offline", "agree", "{}"),
    ("rtamt online: samples/s", "rtamt_per_s", "{:.3g}"),
    ("rtamt = delayed", "rtamt_agree", "{}"),
]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--samples", type=int, default=20000, help="one-sample updates per formula")
    p.add_argument("--chunk-samples", type=int, default=1_000_000,
                   help="samples per formula in the chunked run")
    p.add_argument("--chunk", type=int, default=1000, help="samples per chunk")
    p.add_argument("--repeat", type=int, default=3, help="best of this many chunked runs")
    p.add_argument("--rtamt-samples", type=int, default=5000,
                   help="samples given to rtamt's online monitor")
    p.add_argument("--formulas", nargs="+", default=list(FORMULAS), choices=list(FORMULAS))
    p.add_argument("--json", type=Path, help="also write the results to this JSON file")
    p.add_argument("--markdown", type=Path,
                   help="write the table as a markdown file (e.g. docs/tables/monitor.md)")
    args = p.parse_args(argv)
    if min(args.samples, args.chunk_samples, args.chunk, args.repeat) < 1:
        p.error("--samples, --chunk-samples, --chunk and --repeat must be >= 1")

    import _report

    print(f"machine: {_report.machine_text()}")
    print(f"commit: {_report.git_commit()}")
    have_rtamt, note = True, ""
    try:
        import rtamt  # noqa: F401
    except ImportError as exc:
        have_rtamt = False
        note = f"rtamt not available ({exc}): its online monitor was not timed."
    else:
        from importlib import metadata

        try:
            note = f"rtamt {metadata.version('rtamt')}."
        except metadata.PackageNotFoundError:
            note = "rtamt (version unknown)."
    print(note)

    rows = []
    for key in args.formulas:
        text, rt_text = FORMULAS[key]
        row: dict = {"formula": key, "label": f"({key}) `{text}`", "text": text}
        row.update(one_sample(text, make_trace(args.samples, seed=1)))
        row.update(chunked(text, make_trace(args.chunk_samples, seed=2), args.chunk,
                           args.repeat))
        row["rtamt_per_s"] = row["rtamt_agree"] = None
        if have_rtamt:
            try:
                row["rtamt_per_s"], row["rtamt_agree"] = rtamt_online(
                    rt_text, text, make_trace(args.rtamt_samples, 3), args.rtamt_samples)
            except Exception as exc:  # rtamt's API differs between versions: report, go on
                print(f"rtamt failed on ({key}): {type(exc).__name__}: {exc}")
        rows.append(row)
        print(" | ".join(f"{title}: {_report.cell(row.get(k), fmt)}"
                         for title, k, fmt in COLUMNS), flush=True)

    table = _report.table_from_columns(COLUMNS, rows, right=range(1, len(COLUMNS)))
    print()
    print(table)
    notes = [f"One sample per call over {args.samples} samples (median and 99th percentile of"
             f" one call); chunks of {args.chunk} over {args.chunk_samples} samples, best of"
             f" {args.repeat}. x, y ~ N(0, 2), no bounds declared. \"first H\": the calls"
             " before the horizon, while the interval at time 0 is narrowed. rtamt: one"
             f" `update` per sample over {args.rtamt_samples} samples of its pastified"
             " formula; its values are compared with ours from twice the horizon on; (c)"
             " differs by definition (rtamt's Until checks the left side on [t, t'), ours"
             " on [t, t'], see docs/language.md)."]
    if note:
        notes.append(note)
    if args.json:
        out = {"machine": _report.machine(), "commit": _report.git_commit(),
               "command": _report.command(__file__, argv), "rows": rows, "notes": notes}
        args.json.write_text(json.dumps(out, indent=2) + "\n", encoding="utf-8")
        print(f"wrote {args.json}")
    if args.markdown:
        _report.write_markdown(args.markdown, _report.command(__file__, argv), table,
                               notes=notes)
    return 0


if __name__ == "__main__":
    sys.exit(main())
