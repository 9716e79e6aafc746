"""Exceptions raised by stlcontrol.

Every error subclasses :class:`ValueError` or :class:`TypeError` so that callers who do not
care about the details can catch the builtin, and each message names the bad value and where
it came from.
"""

from __future__ import annotations


def caret_excerpt(text: str, line: int, column: int, width: int = 1) -> str:
    """Return the 1-based ``line`` of ``text`` with a caret line under ``column``.

    Parameters
    ----------
    text : str
        The whole source text.
    line, column : int
        1-based position of the first bad character.
    width : int
        Number of characters to underline (at least one caret is drawn).
    """
    lines = text.splitlines() or [""]
    line = min(max(line, 1), len(lines))
    src = lines[line - 1]
    width = max(1, min(width, max(1, len(src) - column + 1)))
    return f"  {src}\n  {' ' * (column - 1)}{'^' * width}"


class STLError(ValueError):
    """Base class of the value errors raised by stlcontrol."""


class ParseError(STLError):
    """A formula's text could not be parsed.

    Attributes
    ----------
    line, column : int
        1-based position of the offending text.
    text : str
        The whole source text.
    """

    def __init__(self, message: str, text: str = "", line: int = 1, column: int = 1,
                 width: int = 1):
        self.reason = message
        self.text = text
        self.line = line
        self.column = column
        full = f"line {line}, column {column}: {message}"
        if text:
            full += "\n" + caret_excerpt(text, line, column, width)
        super().__init__(full)


class UnknownSignalError(ParseError):
    """A formula refers to a signal name that the trace or system does not have."""


class FragmentError(STLError):
    """A formula lies outside the fragment the decomposition supports (Problem 1)."""


class TraceError(STLError):
    """A trace is malformed (ragged arrays, missing signals, bad time step)."""


class ScenarioError(STLError):
    """A scenario file has an unknown key or a bad value."""


class DynamicsError(STLError):
    """A system definition is malformed (shapes, names, bounds)."""


class ControllerError(STLError):
    """A controller cannot be built for this spec and system (e.g. a CBF predicate whose
    relative degree the CBF variants do not handle)."""


class SolverError(STLError):
    """A solver could not be set up (not raised for failed solves: those are recorded)."""


class MILPEncodingError(STLError):
    """A formula or problem cannot be encoded as a MILP (non-linear predicate, bad interval)."""
