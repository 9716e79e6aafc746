"""Rows of a sweep on disk: one Parquet part per finished run, merged into ``runs.parquet``.

Each finished run is written at once as ``parts/<key>.parquet`` (temporary name, then
``os.replace``), so a crash, a killed worker or a Ctrl-C never loses a finished row nor
leaves a half-written file. :meth:`RunStore.consolidate` merges the parts with an existing
``runs.parquet`` (one row per key, first one kept) into a new ``runs.parquet``, written the
same atomic way. A rerun reads both to skip the keys already done.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

RUNS = "runs.parquet"


def _atomic_write_table(table: pa.Table, path: Path) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        pq.write_table(table, tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _table(rows: list[dict]) -> pa.Table:
    cols: dict[str, list] = {}
    for r in rows:
        for k in r:
            cols.setdefault(k, [])
    for r in rows:
        for k, col in cols.items():
            col.append(r.get(k))
    return pa.table({k: _array(v) for k, v in cols.items()})


def _array(values: list) -> pa.Array:
    try:
        return pa.array(values)
    except (pa.ArrowInvalid, pa.ArrowTypeError):  # mixed kinds (e.g. str and float): text
        return pa.array([None if v is None else str(v) for v in values], type=pa.string())


class RunStore:
    """The rows of one sweep directory.

    Parameters
    ----------
    directory : path
        Created if missing.
    """

    def __init__(self, directory: str | Path):
        self.dir = Path(directory)
        self.parts = self.dir / "parts"
        self.parts.mkdir(parents=True, exist_ok=True)

    def done_keys(self) -> set[str]:
        """Keys of every run already on disk (merged file and parts)."""
        keys: set[str] = set()
        runs = self.dir / RUNS
        if runs.exists():
            keys |= set(pq.read_table(runs, columns=["key"]).column("key").to_pylist())
        keys |= {p.stem for p in self.parts.glob("*.parquet")}
        return keys

    def append(self, row: dict) -> None:
        """Write one finished run's row (atomically)."""
        _atomic_write_table(_table([row]), self.parts / f"{row['key']}.parquet")

    def rows(self) -> list[dict]:
        out: list[dict] = []
        seen: set[str] = set()
        runs = self.dir / RUNS
        sources = ([pq.read_table(runs)] if runs.exists() else []) + [
            pq.read_table(p) for p in sorted(self.parts.glob("*.parquet"))]
        for t in sources:
            for r in t.to_pylist():
                if r["key"] not in seen:
                    seen.add(r["key"])
                    out.append(r)
        return sorted(out, key=lambda r: r.get("index", 0))

    def consolidate(self) -> pa.Table:
        """Merge everything into ``runs.parquet`` and remove the merged parts."""
        parts = sorted(self.parts.glob("*.parquet"))
        rows = self.rows()
        table = _table(rows) if rows else pa.table({"key": pa.array([], pa.string())})
        _atomic_write_table(table, self.dir / RUNS)
        for p in parts:
            p.unlink(missing_ok=True)
        return table
