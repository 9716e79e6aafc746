"""Test-session settings shared by every test module."""

from __future__ import annotations

import signal

import pytest


@pytest.fixture(autouse=True, scope="session")
def _python_handles_sigint():
    """The Ctrl-C tests need Python's own SIGINT handler, here and in the subprocesses they
    start. A shell without job control starts a background job with SIGINT ignored, and
    Python then leaves it ignored (and so do its children, which inherit SIG_IGN): the tests
    would see a run that cannot be interrupted. Measured: `.ci/run &` from a script failed
    four Ctrl-C tests this way. A handler set here is reset to the default on exec, so the
    children start with Python's handler again."""
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
