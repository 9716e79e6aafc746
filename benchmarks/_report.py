"""What every benchmark that feeds a documentation table shares: the machine it ran on, the
commit it measured, the exact command, and a markdown table writer.

A table file (``--markdown PATH``, conventionally ``docs/tables/<name>.md``) is one header
line (command, commit, UTC date, machine), a blank line, the table, and optional notes. The
docs hold a copy of it between ``<!-- table: tables/<name>.md -->`` and ``<!-- /table -->``
(``benchmarks/update_doc_tables.py`` pastes it; ``tests/test_doc_tables.py`` checks it).
"""

from __future__ import annotations

import datetime as _dt
import math
import os
import platform
import shlex
import subprocess
import sys
from collections.abc import Iterable, Sequence
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: Packages whose versions the header names (those installed).
KEY_PACKAGES = ("numpy", "scipy", "casadi", "daqp", "highspy", "dask", "distributed", "numba",
                "rtamt")


def cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo ('' where there is none)."""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def package_versions(names: Iterable[str] = KEY_PACKAGES) -> dict[str, str]:
    """Installed version of each package of ``names`` (the missing ones left out)."""
    out = {}
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return out


def machine() -> dict:
    """CPU model, cores, OS, Python and the key packages' versions."""
    return {
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "os": platform.platform(),
        "python": platform.python_version(),
        "packages": package_versions(),
    }


def machine_text(info: dict | None = None) -> str:
    """One line: ``CPU (N cores), OS, Python x.y.z, pkg a.b, ...``."""
    info = machine() if info is None else info
    pkgs = ", ".join(f"{k} {v}" for k, v in info["packages"].items())
    return (f"{info['cpu']} ({info['cores']} cores), {info['os']}, Python {info['python']}"
            + (f", {pkgs}" if pkgs else ""))


def git_commit(root: Path = ROOT) -> str:
    """Short hash of HEAD, with ``+dirty`` when a tracked file differs from it."""
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root,
                              capture_output=True, text=True, check=True).stdout.strip()
        status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                                cwd=root, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("+dirty" if status.strip() else "")


def command(script: str, argv: Sequence[str] | None = None) -> str:
    """The command line that ran ``script`` with ``argv`` (default ``sys.argv[1:]``), with
    the script's path relative to the repository root."""
    argv = list(sys.argv[1:] if argv is None else argv)
    path = Path(script).resolve()
    try:
        shown = str(path.relative_to(ROOT))
    except ValueError:
        shown = str(path)
    return shlex.join(["python", shown, *argv])


def utc_now() -> str:
    return _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")


def header(cmd: str) -> str:
    """The header line of a table file."""
    return (f"Measured with `{cmd}` at commit `{git_commit()}`, {utc_now()}, on"
            f" {machine_text()}.")


def cell(value, fmt: str = "{}") -> str:
    """A table cell: ``-`` for None, ``yes``/``NO`` for booleans, ``nan``/``inf`` as such,
    ``|`` escaped."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "NO"
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    text = fmt.format(value) if isinstance(value, (int, float)) else str(value)
    return text.replace("|", "\\|").replace("\n", " ")


def markdown_table(titles: Sequence[str], rows: Iterable[Sequence[str]],
                   right: Iterable[int] = ()) -> str:
    """A GitHub markdown table; columns listed in ``right`` are right-aligned."""
    right = set(right)
    lines = ["| " + " | ".join(titles) + " |",
             "|" + "|".join("---:" if i in right else "---" for i in range(len(titles))) + "|"]
    for row in rows:
        if len(row) != len(titles):
            raise ValueError(f"row {list(row)!r} has {len(row)} cells, the table"
                             f" {len(titles)} columns")
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def table_from_columns(columns: Sequence[tuple[str, str, str]], rows: Iterable[dict],
                       right: Iterable[int] = ()) -> str:
    """A markdown table from ``(title, key, format)`` columns over dict rows."""
    titles = [c[0] for c in columns]
    body = [[cell(r.get(key), fmt) for _, key, fmt in columns] for r in rows]
    return markdown_table(titles, body, right)


def write_markdown(path: str | os.PathLike, cmd: str, *tables: str,
                   notes: Sequence[str] = ()) -> Path:
    """Write a table file: the header line, each table, then each note as a paragraph."""
    parts = [header(cmd), *tables, *notes]
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n\n".join(p.strip() for p in parts) + "\n", encoding="utf-8")
    print(f"wrote {out}")
    return out
