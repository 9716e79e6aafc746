"""Reading user files: text in a known encoding, and CSV traces for ``stlcontrol check``.

A trace file has a header row of signal names and one row per sample, every cell a finite
number. A column named ``t`` or ``time`` holds the sample times (not a signal): they must
increase by a constant step, which is the trace's ``dt``. Every problem raises
:class:`~stlcontrol.errors.TraceError` naming the file, the line and the column, e.g.
``trace.csv line 3, column x: 'abc' is not a number``. Headers are never renamed: a header
that is not a signal name, or one that appears twice, is an error.

Given the signals a formula uses (``used``), only their columns and the time column must be
complete: a cell of any other column may be empty or non-finite (read as NaN). So the
``trajectory.csv`` that ``stlcontrol run`` writes, whose last row has no input and no step
diagnostics (nothing is applied at the final time), is read as it is by ``stlcontrol
check`` for a formula over the states; a formula over an input still gets the error naming
the last line and the input's column.
"""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import TraceError

#: Header names taken as the sample-time column (never as signals).
TIME_COLUMNS = ("t", "time")

_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


def decode_text(data: bytes, source: str, error: type[Exception] = TraceError) -> str:
    """``data`` as UTF-8 text (a leading UTF-8 byte-order mark is dropped).

    Raises ``error`` naming ``source`` and the encoding for UTF-16/32 text (a byte-order mark
    or NUL bytes) and for bytes that are not UTF-8 (a Latin-1 or Windows-1252 file), with the
    line and column of the first bad byte.
    """
    boms = {b"\xff\xfe\x00\x00": "UTF-32", b"\x00\x00\xfe\xff": "UTF-32",
            b"\xff\xfe": "UTF-16", b"\xfe\xff": "UTF-16"}
    for bom, name in boms.items():
        if data.startswith(bom):
            raise error(f"{source}: the file is {name} encoded; save it as UTF-8")
    if b"\x00" in data:
        raise error(f"{source}: the file holds NUL bytes (UTF-16 or binary?); save it as UTF-8"
                    " text")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        before = data[: exc.start]
        line = before.count(b"\n") + 1
        column = exc.start - (before.rfind(b"\n") + 1) + 1
        raise error(f"{source}: line {line}, column {column}: byte 0x{data[exc.start]:02x} is"
                    " not UTF-8 (a Latin-1 or Windows-1252 file?); save the file as UTF-8"
                    ) from None


def read_text(path: str | Path, error: type[Exception] = TraceError) -> str:
    """The UTF-8 text of the file ``path`` (see :func:`decode_text`)."""
    return decode_text(Path(path).read_bytes(), str(path), error)


@dataclass(frozen=True)
class Trace:
    """A trace read from a file.

    Attributes
    ----------
    signals : dict of str to (K,) float array
        One array per signal column, in file order.
    times : (K,) float array or None
        The ``t``/``time`` column, if the file has one.
    dt : float or None
        The constant step of ``times`` (None without a time column or with one sample).
    time_column : str or None
    source : str
    """

    signals: dict[str, np.ndarray]
    times: np.ndarray | None
    dt: float | None
    time_column: str | None
    source: str

    @property
    def n_samples(self) -> int:
        return len(next(iter(self.signals.values())))


def _delimiter(header: str) -> str:
    """',' if the header has one; else ';' or a tab (spreadsheets in locales with a decimal
    comma write ';'); a single column has none."""
    for d in (",", ";", "\t"):
        if d in header:
            return d
    return ","


def parse_trace(text: str, source: str = "<trace>",
                used: Iterable[str] | None = None) -> Trace:
    """Parse the CSV ``text`` of a trace (see the module docstring).

    ``used`` names the signals whose columns must be complete (every cell a finite number);
    None (the default) means every column. Empty and non-finite cells of the other columns
    are read as NaN; a cell that is not a number is an error in any column.
    """
    strict = None if used is None else set(used)
    lines = text.removeprefix("\ufeff").splitlines()
    first = next((i for i, ln in enumerate(lines) if ln.strip()), None)
    if first is None:
        raise TraceError(f"{source} is empty: expected a header row of signal names and one"
                         " row per sample")
    delim = _delimiter(lines[first])
    rows = csv.reader(lines[first:], delimiter=delim, skipinitialspace=True)
    header = [h.strip() for h in next(rows)]
    hline = first + 1
    seen: dict[str, int] = {}
    for j, name in enumerate(header, 1):
        if not name:
            raise TraceError(f"{source} line {hline}, column {j}: empty header name")
        if not _NAME.match(name):
            raise TraceError(f"{source} line {hline}, column {j}: header {name!r} is not a"
                             " signal name (letters, digits and '_', not starting with a"
                             " digit)")
        if name in seen:
            raise TraceError(f"{source} line {hline}, column {j}: header {name!r} appears"
                             f" twice (also column {seen[name]})")
        seen[name] = j
    data: list[list[float]] = []
    for offset, row in enumerate(rows):
        line = hline + 1 + offset
        if not row or all(not c.strip() for c in row):
            continue  # blank line
        if len(row) != len(header):
            raise TraceError(f"{source} line {line}: {len(row)} cell{'s' * (len(row) != 1)},"
                             " but the header has"
                             f" {len(header)} ({', '.join(header)})")
        values = []
        for name, cell in zip(header, row, strict=True):
            cell = cell.strip()
            lenient = strict is not None and name not in strict and name not in TIME_COLUMNS
            if lenient and not cell:
                values.append(math.nan)
                continue
            try:
                v = float(cell)
            except ValueError:
                what = "an empty cell" if not cell else f"{cell!r} is not a number"
                if delim == ";" and "," in cell:
                    what += " (decimal comma? write 1.5, not 1,5)"
                raise TraceError(f"{source} line {line}, column {name}: {what}") from None
            if not math.isfinite(v) and not lenient:
                raise TraceError(f"{source} line {line}, column {name}: {cell!r} is not a"
                                 " finite number")
            values.append(v)
        data.append(values)
    if not data:
        raise TraceError(f"{source} has a header but no samples")
    arr = np.array(data, dtype=float)
    time_col = next((n for n in header if n in TIME_COLUMNS), None)
    if time_col is not None and sum(n in TIME_COLUMNS for n in header) > 1:
        raise TraceError(f"{source}: both 't' and 'time' columns; keep one time column")
    signals = {n: arr[:, j] for j, n in enumerate(header) if n != time_col}
    if not signals:
        raise TraceError(f"{source}: no signal columns (only the time column {time_col!r})")
    times = dt = None
    if time_col is not None:
        times = arr[:, header.index(time_col)]
        dt = _uniform_step(times, time_col, source, hline)
    return Trace(signals, times, dt, time_col, source)


def _uniform_step(times: np.ndarray, name: str, source: str, hline: int) -> float | None:
    """The constant step of the time column, or an error naming the first uneven line."""
    if len(times) < 2:
        return None
    steps = np.diff(times)
    first = float(steps[0])
    if not first > 0:
        raise TraceError(f"{source} line {hline + 2}, column {name}: {times[1]:g} after"
                         f" {times[0]:g}: the times must increase")
    # Times are printed with finitely many digits: allow a relative error of 1e-6 of a step.
    bad = np.flatnonzero(np.abs(steps - first) > 1e-6 * first + 1e-12 * np.abs(times[1:]))
    if bad.size:
        k = int(bad[0])
        raise TraceError(
            f"{source} line {hline + 2 + k}, column {name}: {times[k + 1]:g} after"
            f" {times[k]:g} is a step of {steps[k]:g}, but the first step is {first:g}: the"
            " samples must be evenly spaced"
        )
    return float(times[-1] - times[0]) / (len(times) - 1)


def read_trace(path: str | Path, used: Iterable[str] | None = None) -> Trace:
    """Read the CSV trace file ``path`` (UTF-8, an optional byte-order mark; see
    :func:`parse_trace`, which ``used`` is passed to)."""
    path = Path(path)
    return parse_trace(read_text(path, TraceError), str(path), used)
