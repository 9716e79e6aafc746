"""Cooperative interruption of long computations (a Ctrl-C that solvers cannot swallow).

Native solvers either swallow a SIGINT (CasADi turns it into a failed IPOPT solve and goes on)
or ignore it until they return (HiGHS). Inside :func:`deferred_sigint` the first Ctrl-C only
sets a flag; the code polls it at safe points (after each control step, in a solver callback)
and raises :class:`KeyboardInterrupt` there with :func:`check`. A second Ctrl-C raises at once.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager

_flag = threading.Event()


def request() -> None:
    """Ask the running computation to stop at its next safe point."""
    _flag.set()


def requested() -> bool:
    """True once an interrupt has been requested (and not cleared)."""
    return _flag.is_set()


def clear() -> None:
    _flag.clear()


def check() -> None:
    """Raise :class:`KeyboardInterrupt` if an interrupt was requested."""
    if _flag.is_set():
        raise KeyboardInterrupt


_depth = 0


@contextmanager
def deferred_sigint() -> Iterator[None]:
    """Within the block, the first SIGINT sets the flag, a second one raises immediately.

    Re-entrant: a nested block (``simulate`` inside a CLI command) keeps the outer handler and
    the flag. The outermost block clears the flag on entry, so an interrupt that was handled
    earlier cannot stop the next computation (a pending one is still seen by ``check`` after
    the block). Only the main thread can install signal
    handlers; elsewhere the block changes nothing.
    """
    global _depth
    if threading.current_thread() is not threading.main_thread() or _depth > 0:
        _depth += 1
        try:
            yield
        finally:
            _depth -= 1
        return

    def handler(signum, frame):
        if _flag.is_set():
            raise KeyboardInterrupt
        _flag.set()

    previous = signal.signal(signal.SIGINT, handler)
    clear()
    _depth += 1
    try:
        yield
    finally:
        _depth -= 1
        signal.signal(signal.SIGINT, previous)


#: True in the ``stlcontrol`` process itself (set by its entry point), False under a test's
#: CliRunner or in a notebook.
in_program = False


def exit_interrupted() -> None:
    """Exit with status 130 after a handled Ctrl-C. In the ``stlcontrol`` process itself,
    without the interpreter's finalisation: a SIGINT met during clean-up (where Python has
    restored the default handler) once ended a run with signal 2 instead of status 130, and
    Dask's exit handlers would wait on a cluster that was torn down. Every output was
    committed or discarded before this is called."""
    if in_program:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(130)
    sys.exit(130)
