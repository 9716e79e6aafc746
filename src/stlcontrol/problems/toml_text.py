"""Scenario tables (as :mod:`tomllib` reads them) written back as TOML text.

Only what scenario files hold: strings, booleans, integers, floats (``inf``, ``nan``),
arrays, tables and arrays of tables. ``tomllib.loads(dump_toml(t)) == t`` for every such
table (checked by :func:`dump_toml` itself).
"""

from __future__ import annotations

import json
import math
import re
import tomllib
from typing import Any

__all__ = ["dump_toml"]

_BARE = re.compile(r"[A-Za-z0-9_-]+\Z")


def _key(k: str) -> str:
    return k if _BARE.match(k) else _string(k)


def _string(s: str) -> str:
    if "\n" in s and "'''" not in s and not s.endswith("'") and "\r" not in s:
        return "'''\n" + s + "'''"  # a newline right after the opening quotes is dropped
    return json.dumps(s, ensure_ascii=False).replace("\x7f", "\\u007f")


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"dump_toml: cannot write {type(v).__name__} value {v!r}")


def _tables(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def _emit(out: list[str], path: list[str], table: dict, header: bool) -> None:
    # Tables two levels down ([sweep.vary]) hold their tables inline, as scenario files do.
    inline = len(path) >= 2

    def sub(v: Any) -> bool:
        return not inline and (isinstance(v, dict) or _tables(v))

    plain = {k: v for k, v in table.items() if not sub(v)}
    if header:
        out.append("")
        out.append(f"[{'.'.join(_key(p) for p in path)}]")
    for k, v in plain.items():
        out.append(f"{_key(k)} = {_value(v)}")
    for k, v in table.items():
        if not sub(v):
            continue
        if isinstance(v, dict):
            _emit(out, [*path, k], v, True)
        else:
            for item in v:
                out.append("")
                out.append(f"[[{'.'.join(_key(p) for p in [*path, k])}]]")
                for kk, vv in item.items():
                    out.append(f"{_key(kk)} = {_value(vv)}")


def dump_toml(table: dict, header: str = "") -> str:
    """``table`` as TOML text (``header``, comment lines, first).

    Raises
    ------
    TypeError
        A value TOML cannot hold (None, an object).
    ValueError
        If the text does not read back equal to ``table`` (a bug of this writer).
    """
    out = [f"# {line}" if line else "#" for line in header.splitlines()]
    _emit(out, [], table, False)
    text = "\n".join(out).strip("\n") + "\n"
    back = tomllib.loads(text)
    if not _same(back, table):
        raise ValueError("dump_toml: the text does not read back equal to the table")
    return text


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list | tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return bool(a == b) and type(a) is type(b)
