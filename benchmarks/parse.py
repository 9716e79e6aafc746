"""Time :func:`stlcontrol.stl.parser.parse` on short and very long specifications.

Cases: the paper's spec (``scenarios/paper.toml``), a multi-line spec with ten ``let``
bindings, conjunctions of 100 to 3000 predicates, chains of 1000 and 3000 ``U`` and ``->``
operands (right-associative, so they nest one level per operand and are refused past
``MAX_DEPTH``: the time is the time to the ``ParseError``), and 1000-deep ``!`` and
bracket nesting (refused).

Usage::

    python benchmarks/parse.py [--repeat 5] [--earley] [--budget 20] [--json out.json]

Times are the best of ``--repeat`` runs, in milliseconds, of the whole
:func:`~stlcontrol.stl.parser.parse` (lexing, parsing, checks, building the formula), with the
parse cache cleared before each run and the lark parser built beforehand (its build time is
printed on its own). The ``parse`` column is the module's own parser (LALR). ``--earley`` also
times lark's Earley parser (dynamic lexer, the kind of parser used before) on the same grammar
file, for the ratio (this grammar is harder for Earley than the old one, so these Earley times
are above the old parser's); a case that takes longer than ``--budget`` seconds runs once,
and the larger cases of its family are skipped. To time the code of another checkout, put its
``src`` first on ``PYTHONPATH``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
import tomllib
from pathlib import Path

from lark import Lark

from stlcontrol.errors import ParseError
from stlcontrol.stl import parser as stl_parser

_PAPER_TOML = Path(stl_parser.__file__).parents[1] / "scenarios" / "paper.toml"

MULTI_LINE = """\
# ten regions, three of them visited in order, two avoided throughout
let p = [x, y];
let r1 = norm(p - [10, 5]) <= 1.5;
let r2 = norm(p - [10, 15]) <= 1.5;
let r3 = norm(p - [0, 15]) <= 1.5;
let r4 = norm(p - [3, 3]) <= 1;
let r5 = norm(p - [7, 9]) <= 1;
let o1 = norm(p - [5, 3]) >= 2.5;
let o2 = norm(p - [5, 15]) >= 2.5;
let box = abs(x - 5) <= 10 & abs(y - 8) <= 10;
let slow = x * x + y * y <= 400;
F[40, 60] r1
  & F[80, 100] r2
  & G[0, 150] (o1 & box)
  & o2 U[100, 150] r3
  & (F[0, 20] r4 | F[0, 30] r5)
  & (G[0, 10] slow -> F[10, 20] r4)
  & !F[0, 5] (x >= 20)
"""


def paper_spec() -> str:
    """The spec text of ``scenarios/paper.toml``."""
    with _PAPER_TOML.open("rb") as f:
        return tomllib.load(f)["spec"]["text"]


def conjunction(n: int) -> str:
    return " & ".join(f"s{i} >= {i}" for i in range(n))


def chain(n: int, op: str) -> str:
    return f" {op} ".join(f"s{i} > 0" for i in range(n))


def cases() -> list[tuple[str, str, str]]:
    """(family, name, text), smallest first within a family."""
    out = [("paper", "paper spec", paper_spec()), ("multi", "multi-line spec", MULTI_LINE)]
    out += [("and", f"{n}-predicate conjunction", conjunction(n)) for n in (100, 1000, 2000, 3000)]
    out += [("until", f"{n}-operand U chain", chain(n, "U[0, 1]")) for n in (1000, 3000)]
    out += [("implies", f"{n}-operand -> chain", chain(n, "->")) for n in (1000, 3000)]
    out += [("not", "1000-deep ! nesting", "!" * 1000 + "x > 0")]
    out += [("paren", "1000-deep ( nesting", "(" * 1000 + "x > 0" + ")" * 1000)]
    return out


def earley_parser() -> Lark:
    """lark's Earley parser on the same grammar file (the parser used before LALR)."""
    return Lark(stl_parser._GRAMMAR_PATH.read_text(encoding="utf-8"), parser="earley",
                lexer="dynamic", propagate_positions=True, maybe_placeholders=False)


def time_case(text: str, repeat: int, budget: float) -> dict:
    """Best time of ``repeat`` parses (fewer if one exceeds ``budget`` s) and the outcome."""
    best = float("inf")
    outcome = "?"
    for _ in range(repeat):
        stl_parser._parse_cached.cache_clear()
        t0 = time.perf_counter()
        try:
            stl_parser.parse(text)
            outcome = "ok"
        except ParseError as e:
            outcome = "ParseError: " + e.reason[:48]
        except RecursionError:
            outcome = "RecursionError"
        dt = time.perf_counter() - t0
        best = min(best, dt)
        if dt > budget:
            break
    return {"seconds": best, "outcome": outcome}


def run(parsers: list[str], repeat: int, budget: float) -> dict:
    t0 = time.perf_counter()
    lalr = stl_parser.get_parser()
    build = {"lalr": time.perf_counter() - t0}
    built = {"lalr": lalr}
    if "earley" in parsers:
        t0 = time.perf_counter()
        built["earley"] = earley_parser()
        build["earley"] = time.perf_counter() - t0
    rows = []
    over_budget: dict[str, set[str]] = {p: set() for p in parsers}
    for family, name, text in cases():
        row = {"case": name, "chars": len(text)}
        for p in parsers:
            if family in over_budget[p]:
                row[p] = None
                continue
            stl_parser._PARSER = built[p]
            try:
                row[p] = time_case(text, repeat, budget)
            finally:
                stl_parser._PARSER = lalr
            if row[p]["seconds"] > budget:
                over_budget[p].add(family)
        rows.append(row)
        print_row(row, parsers)
    return {"build_seconds": build, "rows": rows}


#: Column labels: "parse" is the module's own parser (LALR here; Earley in a checkout from
#: before the switch), "earley" is lark's Earley parser on this checkout's grammar file.
_LABELS = {"lalr": "parse", "earley": "earley"}


def print_header(parsers: list[str]) -> None:
    cols = "".join(f"{_LABELS[p] + ' (ms)':>14}" for p in parsers)
    ratio = f"{'ratio':>9}" if len(parsers) == 2 else ""
    print(f"{'case':<28}{'chars':>8}{cols}{ratio}  outcome")


def print_row(row: dict, parsers: list[str]) -> None:
    cells = ""
    for p in parsers:
        r = row[p]
        cells += f"{'skipped':>14}" if r is None else f"{r['seconds'] * 1e3:>14.2f}"
    ratio = ""
    if len(parsers) == 2:
        a, b = row[parsers[0]], row[parsers[1]]
        ratio = f"{b['seconds'] / a['seconds']:>8.0f}x" if a and b else f"{'-':>9}"
    outcome = next((row[p]["outcome"] for p in parsers if row[p] is not None), "skipped")
    print(f"{row['case']:<28}{row['chars']:>8}{cells}{ratio}  {outcome}", flush=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=5, help="runs per case (best is kept)")
    ap.add_argument("--earley", action="store_true",
                    help="also time lark's Earley parser on the same grammar")
    ap.add_argument("--budget", type=float, default=20.0,
                    help="seconds after which a case is not repeated and its family stops")
    ap.add_argument("--json", type=Path, help="also write the results to this JSON file")
    ap.add_argument("--markdown", type=Path,
                    help="write the table as a markdown file (e.g. docs/tables/parse.md)")
    args = ap.parse_args(argv)
    if args.repeat < 1 or args.budget <= 0:
        ap.error("--repeat must be >= 1 and --budget > 0")
    parsers = ["lalr", "earley"] if args.earley else ["lalr"]
    print(f"stlcontrol.stl.parser from {stl_parser.__file__}")
    print_header(parsers)
    result = run(parsers, args.repeat, args.budget)
    builds = ", ".join(f"{p} {s * 1e3:.0f} ms" for p, s in result["build_seconds"].items())
    print(f"parser build (once per process): {builds}")
    if args.json:
        result.update(python=sys.version.split()[0], platform=platform.platform(),
                      cpus=os.cpu_count(), repeat=args.repeat, budget=args.budget)
        args.json.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
        print(f"wrote {args.json}")
    if args.markdown:
        import _report

        titles = ["case", "chars", *(f"{_LABELS[p]} ms" for p in parsers), "outcome"]
        body = []
        for row in result["rows"]:
            times = [_report.cell(None if row[p] is None else row[p]["seconds"] * 1e3, "{:.2f}")
                     for p in parsers]
            outcome = next((row[p]["outcome"] for p in parsers if row[p] is not None),
                           "skipped")
            body.append([row["case"], str(row["chars"]), *times, _report.cell(outcome)])
        _report.write_markdown(
            args.markdown, _report.command(__file__, argv),
            _report.markdown_table(titles, body, right=range(1, 2 + len(parsers))),
            notes=[f"Best of {args.repeat} runs of the whole `parse` per case, parse cache"
                   f" cleared; building the parser (once per process): {builds}."])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
