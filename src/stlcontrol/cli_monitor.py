"""``stlcontrol monitor``: an online monitor over CSV rows on stdin, and ``check
--per-sample``'s robustness file.

``monitor`` reads a header row of signal names (a ``t`` or ``time`` column holds the sample
times and is not a signal; other columns the formula does not read are ignored) and then one
row per sample, and writes one row ``time,lower,upper,delayed,verdict`` per sample to
stdout, flushed at once, so that it can sit in a pipe behind a live process. Every problem
raises an :class:`~stlcontrol.errors.STLError` naming the line and the column; the command
prints it and exits 2 (after the rows already written).
"""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import IO

import numpy as np

from .errors import MonitorError, STLError
from .monitor import VIOLATED, Monitor, Verdict
from .traceio import TIME_COLUMNS

__all__ = ["OUTPUT_COLUMNS", "parse_bounds", "run_monitor", "write_per_sample"]

#: The columns ``monitor`` writes.
OUTPUT_COLUMNS = ("time", "lower", "upper", "delayed", "verdict")

_BOUND = re.compile(r"\s*([A-Za-z_][A-Za-z0-9_]*)\s*=\s*([^:]+):(.+)\Z")


def parse_bounds(items: Sequence[str]) -> dict[str, tuple[float, float]]:
    """``("x=-10:10", "y=0:inf")`` -> ``{"x": (-10.0, 10.0), "y": (0.0, inf)}``.

    Examples
    --------
    >>> parse_bounds(["x=-10:10", "y=0:inf"])
    {'x': (-10.0, 10.0), 'y': (0.0, inf)}
    """
    out: dict[str, tuple[float, float]] = {}
    for item in items:
        m = _BOUND.match(item)
        try:
            if m is None:
                raise ValueError
            lo, hi = float(m.group(2)), float(m.group(3))
        except ValueError:
            raise STLError(f"--bounds {item!r}: expected NAME=LO:HI, e.g. x=-10:10 (inf and"
                           " -inf allowed)") from None
        name = m.group(1)
        if name in out:
            raise STLError(f"--bounds gives signal {name!r} twice")
        out[name] = (lo, hi)
    return out


def _fmt(v: float) -> str:
    return repr(float(v)) if math.isfinite(v) else str(float(v))


def run_monitor(phi, dt: float, bounds: dict, stop_on_violation: bool, rows: IO[str],
                out: IO[str], source: str = "stdin") -> int:
    """Monitor the CSV ``rows`` and write the verdicts to ``out``; the exit status.

    Returns 1 when ``stop_on_violation`` is set and the formula is certainly violated (after
    writing that sample's row), else 0.
    """
    m = Monitor(phi, dt, bounds)
    reader = csv.reader(rows, skipinitialspace=True)
    line = 0
    header: list[str] | None = None
    for row in reader:
        line += 1
        if not any(c.strip() for c in row):
            continue
        header = [c.strip().removeprefix("\ufeff") for c in row]
        break
    if header is None:
        raise STLError(f"{source} is empty: expected a header row of signal names")
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise STLError(f"{source} line {line}: header {dup[0]!r} appears twice")
    missing = sorted(m.signals - set(header))
    if missing:
        raise STLError(f"{source} line {line}: no column for signal(s)"
                       f" {', '.join(map(repr, missing))} (the header has"
                       f" {', '.join(header)})")
    cols = [(name, header.index(name)) for name in sorted(m.signals)]
    tcol = next((header.index(c) for c in TIME_COLUMNS if c in header), None)
    out.write(",".join(OUTPUT_COLUMNS) + "\n")
    out.flush()
    t0 = None
    k = 0
    for row in reader:
        line += 1
        if not any(c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise STLError(f"{source} line {line}: {len(row)} cell(s), the header has"
                           f" {len(header)}")
        sample = {name: _number(row[j], source, line, name) for name, j in cols}
        t = k * dt
        if tcol is not None:
            t = _number(row[tcol], source, line, header[tcol])
            if t0 is None:
                t0 = t
            expected = t0 + k * dt
            if abs(t - expected) > 1e-6 * dt + 1e-9 * abs(expected):
                raise STLError(f"{source} line {line}: {header[tcol]} = {t:g}, but --dt {dt:g}"
                               f" gives {expected:g} for sample {k}")
        try:
            v = m.update(sample)
        except MonitorError as exc:
            raise STLError(f"{source} line {line}: {exc}") from exc
        assert isinstance(v, Verdict)  # one sample in, one verdict out
        out.write(f"{_fmt(t)},{_fmt(v.lower)},{_fmt(v.upper)},{_fmt(v.delayed)},"
                  f"{v.verdict}\n")
        out.flush()
        k += 1
        if stop_on_violation and v.verdict == VIOLATED:
            return 1
    return 0


def _number(cell: str, source: str, line: int, name: str) -> float:
    try:
        v = float(cell)
    except ValueError:
        raise STLError(f"{source} line {line}, column {name}: {cell.strip()!r} is not a"
                       " number") from None
    if not math.isfinite(v):
        raise STLError(f"{source} line {line}, column {name}: {cell.strip()!r} is not finite")
    return v


def write_per_sample(path: str | Path, times: Iterable[float], rho: np.ndarray,
                     sat: np.ndarray) -> Path:
    """Write ``time,robustness,satisfied`` (one row per sample) to ``path``, atomically."""
    from .outputs import write_text

    lines = ["time,robustness,satisfied"]
    lines += [f"{_fmt(t)},{_fmt(r)},{str(bool(s)).lower()}"
              for t, r, s in zip(times, rho, sat, strict=True)]
    return write_text(path, "\n".join(lines) + "\n")
