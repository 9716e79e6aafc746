"""The documentation's examples run, and their pasted outputs are what the code prints.

Every fenced block of README.md and docs/*.md is classified by its info string:

- ```python: executed (the blocks of one file share one namespace, in file order);
- ```pycon: run as a doctest (``>>>`` lines executed, outputs compared, with ELLIPSIS and
  NORMALIZE_WHITESPACE), sharing the file's namespace;
- a block whose info string has ``file=NAME`` (e.g. ```toml file=reach.toml): written to
  NAME in the working directory before any example of the file runs, so that examples can
  load the files the text shows;
- ```console run: a shell session whose output is deterministic; each ``$ command`` runs
  in bash (``stlcontrol`` is this checkout's CLI) and its output (stdout and stderr) must be
  the lines that follow it, up to the next ``$``;
- ```python no-run, ```console, ```text, ```toml and bare fences: not run (most shell
  sessions print timings). Their number is pinned below too, so that turning a runnable
  example into a non-runnable one is a visible change of this test, not a silent skip.

Each file runs in a fresh interpreter (a subprocess), in a temporary directory, with
``MPLBACKEND=Agg`` so that figures render without a display. The numpydoc ``Examples`` of
the source modules run as doctests too.
"""

from __future__ import annotations

import doctest
import importlib
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"^```([^\n`]*)\n(.*?)^```[ \t]*$", re.S | re.M)
FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE

#: Per file: how many python blocks are executed, pycon blocks run as doctests, console
#: sessions run, and blocks not run. Update when the docs change.
EXPECTED = {
    "README.md": {"python": 1, "pycon": 0, "console": 0, "not_run": 3},
    "language.md": {"python": 0, "pycon": 25, "console": 1, "not_run": 8},
    "method.md": {"python": 0, "pycon": 0, "console": 0, "not_run": 0},
    "monitor.md": {"python": 0, "pycon": 2, "console": 1, "not_run": 0},
    "scenarios.md": {"python": 1, "pycon": 16, "console": 0, "not_run": 17},
    "supervisor.md": {"python": 0, "pycon": 0, "console": 0, "not_run": 1},
    "sweeps.md": {"python": 1, "pycon": 0, "console": 0, "not_run": 6},
    "teams.md": {"python": 1, "pycon": 0, "console": 0, "not_run": 2},
}

#: Source modules whose docstrings hold ``>>>`` examples (found by scanning; pinned so that
#: a module losing its examples shows).
DOCTEST_MODULES = [
    "stlcontrol.cli_monitor",
    "stlcontrol.errors",
    "stlcontrol.jsonsafe",
    "stlcontrol.monitor.core",
    "stlcontrol.monitor.predicates",
    "stlcontrol.problems.transform",
    "stlcontrol.stats",
    "stlcontrol.stl.ast",
    "stlcontrol.stl.expr",
    "stlcontrol.stl.semantics",
    "stlcontrol.stl.shapes",
    "stlcontrol.stl.sliding",
]


def _blocks(text: str):
    """Yield (info words, body, first line number) of every fenced block."""
    for m in FENCE.finditer(text):
        words = m.group(1).split()
        yield words, m.group(2), text.count("\n", 0, m.start()) + 2


def run_examples(path: str) -> dict:
    """Run the examples of one Markdown file in the current directory; a JSON-able report."""
    text = Path(path).read_text()
    name = Path(path).name
    blocks = list(_blocks(text))
    for words, body, _ in blocks:
        for w in words[1:]:
            if w.startswith("file="):
                Path(w[len("file="):]).write_text(body)
    globs: dict = {"__name__": "__docs__"}
    counts = {"python": 0, "pycon": 0, "console": 0, "not_run": 0}
    failures: list[str] = []
    examples = 0
    for words, body, line in blocks:
        lang = words[0] if words else ""
        where = f"{name}:{line}"
        if lang == "python" and "no-run" not in words:
            counts["python"] += 1
            try:
                exec(compile(body, where, "exec"), globs)
            except Exception as exc:  # report every failing block, not only the first
                failures.append(f"{where}: python block raised {type(exc).__name__}: {exc}")
        elif lang == "pycon":
            counts["pycon"] += 1
            test = doctest.DocTestParser().get_doctest(body, globs, where, path, line - 1)
            examples += len(test.examples)
            out: list[str] = []
            runner = doctest.DocTestRunner(optionflags=FLAGS)
            result = runner.run(test, out=out.append, clear_globs=False)
            globs.update(test.globs)
            if result.failed:
                failures.append("".join(out))
        elif lang == "console" and "run" in words:
            counts["console"] += 1
            failures.extend(_run_console(body, where))
        else:
            counts["not_run"] += 1
    return {"counts": counts, "examples": examples, "failures": failures}


def _run_console(body: str, where: str) -> list[str]:
    """Run the ``$`` commands of a console block; a failure message per mismatch."""
    sessions: list[tuple[str, list[str]]] = []
    for line in body.splitlines():
        if line.startswith("$ "):
            sessions.append((line[2:], []))
        elif sessions:
            sessions[-1][1].append(line)
    failures = []
    cli = f"{sys.executable} -m stlcontrol.cli"
    for command, expected in sessions:
        cmd = re.sub(r"^stlcontrol\b", cli, command)
        proc = subprocess.run(["bash", "-c", cmd], capture_output=True, text=True, timeout=300)
        got = [ln.rstrip() for ln in (proc.stdout + proc.stderr).splitlines()]
        if got != [ln.rstrip() for ln in expected]:
            failures.append(f"{where}: `$ {command}` printed\n" + "\n".join(got)
                            + "\ninstead of\n" + "\n".join(expected))
    return failures


@pytest.mark.parametrize("doc", DOCS, ids=[d.name for d in DOCS])
def test_docs_examples_run_and_print_what_they_show(doc, tmp_path):
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONPATH=os.pathsep.join(
        [str(ROOT / "src"), str(ROOT / "tests"), os.environ.get("PYTHONPATH", "")]))
    code = ("import json, sys, test_docs_examples as t;"
            "print('@@' + json.dumps(t.run_examples(sys.argv[1])))")
    proc = subprocess.run([sys.executable, "-c", code, str(doc)], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout.rsplit("@@", 1)[1])
    assert not report["failures"], "\n\n".join(report["failures"])
    assert report["counts"] == EXPECTED[doc.name], (
        f"{doc.name}: the number of (run / not run) examples changed: {report['counts']};"
        " update EXPECTED if that was meant"
    )
    if report["counts"]["pycon"]:
        assert report["examples"] > 0
    if doc.name == "README.md":  # the example saves its figure (a script shows nothing)
        assert (tmp_path / "trajectory.png").stat().st_size > 0


def test_every_doc_file_is_covered():
    assert sorted(d.name for d in DOCS) == sorted(EXPECTED)


def _modules_with_examples() -> list[str]:
    out = []
    for path in sorted((ROOT / "src" / "stlcontrol").rglob("*.py")):
        if ">>>" in path.read_text():
            rel = path.relative_to(ROOT / "src").with_suffix("")
            out.append(".".join(p for p in rel.parts if p != "__init__"))
    return out


def test_the_doctest_module_list_is_complete():
    assert _modules_with_examples() == DOCTEST_MODULES


@pytest.mark.parametrize("module", DOCTEST_MODULES)
def test_source_docstring_examples(module):
    mod = importlib.import_module(module)
    result = doctest.testmod(mod, optionflags=FLAGS, verbose=False)
    assert result.attempted > 0, f"{module}: no examples found"
    assert result.failed == 0, f"{module}: {result.failed} of {result.attempted} examples failed"
