"""Rows of a sweep on disk: one Parquet part per finished run, merged into ``runs.parquet``.

Each finished run is written at once as ``parts/<key>.parquet`` (temporary name, then
``os.replace``), so a crash, a killed worker or a Ctrl-C never loses a finished row nor
leaves a half-written file. :meth:`RunStore.consolidate` merges the parts with the files
already there (one row per key, the newest kept) and writes the rows of the current sweep's
keys to ``runs.parquet`` and every other stored row (another seed, an edited scenario, a
second study sharing the directory) to ``other_runs.parquet``, both the same atomic way. A
rerun reads all of them to skip the keys already done.

Every file has one schema whatever the outcomes: the fixed columns have the Arrow types of
:data:`FIXED_TYPES` (a team sweep's team metrics those of :data:`TEAM_TYPES`),
``t_satisfied:<task>`` and ``rho:<task>`` columns are float64, and a ``param:<name>``
column is float64 when each of its values is a number and a string otherwise (arrays as
JSON, as :func:`stlcontrol.sweeps.run._cell` writes them). So an all-failed sweep's file has
the types of a successful one, and files of several sweeps concatenate.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import STLError
from .run import METRIC_COLUMNS, _cell

RUNS = "runs.parquet"
#: The stored rows of keys that are not the last consolidated sweep's.
OTHER_RUNS = "other_runs.parquet"

#: Arrow type of every column a row always has (run.py: ``run_job``'s row).
FIXED_TYPES: dict[str, pa.DataType] = {
    "key": pa.string(), "index": pa.int64(), "seed": pa.int64(), "method": pa.string(),
    "worker_pid": pa.int64(),
    "satisfied": pa.bool_(), "robustness": pa.float64(), "violating_samples": pa.int64(),
    "distance": pa.float64(), "solve_ms_median": pa.float64(), "solve_ms_p99": pa.float64(),
    "solver_failures": pa.int64(), "solver_retries": pa.int64(), "total_time_s": pa.float64(),
    "decided_at": pa.float64(), "error": pa.string(),
    "error_traceback": pa.string(), "trace_x": pa.list_(pa.float64()),
    "trace_y": pa.list_(pa.float64()),
}
#: Arrow type of every team metric column (run.py: ``TEAM_COLUMNS``), present in the rows of
#: a team scenario's sweep.
TEAM_TYPES: dict[str, pa.DataType] = {
    "agents": pa.int64(), "tasks": pa.int64(), "tasks_satisfied": pa.int64(),
    "min_distance": pa.float64(), "min_distance_time": pa.float64(),
    "min_distance_pair": pa.string(), "min_distance_samples": pa.float64(),
    "collisions": pa.int64(), "collisions_between_samples": pa.int64(),
    "collisions_at_samples": pa.int64(), "colliding_pairs": pa.int64(),
    "relaxed_qps": pa.int64(), "qp_solves": pa.int64(), "step_ms_median": pa.float64(),
    "step_ms_max": pa.float64(),
}
#: The columns before the ``param:*`` ones.
_HEAD = ("key", "index", "seed", "method", "worker_pid")

PARAM_PREFIX = "param:"
TASK_TIME_PREFIX = "t_satisfied:"
#: A team task's robustness (team_run.py: ``TASK_RHO_PREFIX``).
TASK_RHO_PREFIX = "rho:"


class StoreError(STLError):
    """A row's value does not fit its column's type."""


def _atomic_write_table(table: pa.Table, path: Path) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        pq.write_table(table, tmp)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; outputs are world-readable
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _is_number(v) -> bool:
    # a bool is not a swept number: it would come back as 1.0
    return isinstance(v, int | float) and not isinstance(v, bool)


def _int(v) -> int:
    if isinstance(v, float) and not v.is_integer():
        raise ValueError(f"{v!r} is not an integer")
    return int(v)


def _param_text(v) -> str:
    return v if isinstance(v, str) else str(_cell(v))


_CONVERT: dict[pa.DataType, Callable] = {
    pa.string(): str, pa.int64(): _int, pa.float64(): float, pa.bool_(): bool,
    pa.list_(pa.float64()): lambda v: [float(x) for x in v],
}


def column_type(name: str, values: Iterable) -> pa.DataType | None:
    """The Arrow type of column ``name`` holding ``values`` (None: inferred from them)."""
    if name in FIXED_TYPES:
        return FIXED_TYPES[name]
    if name in TEAM_TYPES:
        return TEAM_TYPES[name]
    if name.startswith((TASK_TIME_PREFIX, TASK_RHO_PREFIX)):
        return pa.float64()
    if name.startswith(PARAM_PREFIX):
        ok = all(v is None or _is_number(v) for v in values)
        return pa.float64() if ok else pa.string()
    return None


def _array(name: str, values: list, keys: list) -> pa.Array:
    typ = column_type(name, values)
    if typ is None:  # a column this module does not know: as the values say
        try:
            return pa.array(values)
        except (pa.ArrowInvalid, pa.ArrowTypeError):  # mixed kinds: text
            return pa.array([None if v is None else str(v) for v in values], type=pa.string())
    convert = _CONVERT[typ]
    if name.startswith(PARAM_PREFIX) and typ == pa.string():
        convert = _param_text  # arrays as JSON text, as run_job writes them
    out = []
    for v, key in zip(values, keys, strict=True):
        try:
            out.append(None if v is None else convert(v))
        except (TypeError, ValueError) as exc:
            raise StoreError(f"run {key}: column {name!r} is {typ}, and {v!r} is not one"
                             f" ({exc})") from None
    return pa.array(out, type=typ)


def _table(rows: list[dict]) -> pa.Table:
    """One table of ``rows``, with every fixed column (null where a row lacks it). Columns
    in run_job's order: the run's identity, ``param:*``, the metrics, the team metrics
    (a team sweep's rows), ``t_satisfied:*`` or ``rho:*``, then any other column, each
    group in the order the rows name them."""
    seen: dict[str, None] = {}
    for r in rows:
        seen.update(dict.fromkeys(r))
    params = [k for k in seen if k.startswith(PARAM_PREFIX)]
    team = [k for k in TEAM_TYPES if k in seen]
    tasks = [k for k in seen if k.startswith((TASK_TIME_PREFIX, TASK_RHO_PREFIX))]
    grouped = {*FIXED_TYPES, *team, *params, *tasks}
    others = [k for k in seen if k not in grouped]
    names = [*_HEAD, *params, *METRIC_COLUMNS, *team, *tasks, *others]
    keys = [r.get("key") for r in rows]
    return pa.table({k: _array(k, [r.get(k) for r in rows], keys) for k in names})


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
        """Keys of the runs on disk that need not run again: those without an error (a
        failed or timed-out run is run again by a rerun, and its new row replaces it)."""
        return {r["key"] for r in self.rows() if not r.get("error")}

    def append(self, row: dict) -> None:
        """Write one finished run's row (atomically)."""
        _atomic_write_table(_table([row]), self.parts / f"{row['key']}.parquet")

    def rows(self) -> list[dict]:
        """One row per key, in run order, from every file: a part (newest) replaces a row of
        ``runs.parquet``, which replaces one of ``other_runs.parquet``."""
        by_key: dict[str, dict] = {}
        merged = [self.dir / OTHER_RUNS, self.dir / RUNS]
        sources = [pq.read_table(p) for p in merged if p.exists()] + [
            pq.read_table(p) for p in sorted(self.parts.glob("*.parquet"))]
        for t in sources:
            for r in t.to_pylist():
                by_key[r["key"]] = r
        return sorted(by_key.values(), key=lambda r: r.get("index") or 0)

    def consolidate(self, keys: set[str] | None = None) -> pa.Table:
        """Merge everything on disk, write ``runs.parquet`` and remove the merged parts.

        Parameters
        ----------
        keys : set of str, optional
            The keys of the current sweep's runs: ``runs.parquet`` gets only their rows, and
            the rows of every other key go to ``other_runs.parquet`` (kept, so that a rerun
            of that other sweep resumes them). None: every row goes to ``runs.parquet``.

        Returns
        -------
        pyarrow.Table
            What was written to ``runs.parquet``.
        """
        parts = sorted(self.parts.glob("*.parquet"))
        rows = self.rows()
        if keys is None:
            mine, others = rows, []
        else:
            mine = [r for r in rows if r["key"] in keys]
            others = [r for r in rows if r["key"] not in keys]
        other_path = self.dir / OTHER_RUNS
        # Order: each row is in some file at every moment, so a crash loses none (rows()
        # keeps one per key when a row is in two files).
        if others:
            _atomic_write_table(_table(others), other_path)
        table = _table(mine)
        _atomic_write_table(table, self.dir / RUNS)
        for p in parts:
            p.unlink(missing_ok=True)
        if not others:
            other_path.unlink(missing_ok=True)
        return table
