"""Exceptions raised by stlcontrol, and the small checks that raise them.

Every error is an :class:`STLError` (a :class:`ValueError`) or an :class:`STLTypeError` (a
:class:`TypeError`), so that callers who do not care about the details can catch the builtin,
and each message names the bad value and where it came from::

    STLError (ValueError)
        ParseError
            UnknownSignalError
        FormulaError, ExprError       bad arguments to a formula / expression node
        FragmentError                 outside the decomposition's fragment
        TraceError                    malformed trace or time step
            MonitorError              a bad sample, signal name or bound given to a monitor
        ScenarioError                 scenario files
        DynamicsError                 system definitions
        ConfigError                   controller, program and simulation settings
        ControllerError               a controller cannot be built for this spec and system
        SolverError                   a solver could not be set up
    STLTypeError (TypeError)
        TruthValueError               a formula or expression used as a bool
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable
from typing import Any


def caret_excerpt(text: str, line: int, column: int, width: int = 1, window: int = 80) -> str:
    """Return the 1-based ``line`` of ``text`` with a caret line under ``column``.

    A line longer than ``window`` characters is clipped to ``window`` characters around the
    column, with ``...`` marking the cut ends, so that a 10,000-character line does not fill
    the terminal; the caret stays under the same character.

    Parameters
    ----------
    text : str
        The whole source text.
    line, column : int
        1-based position of the first bad character.
    width : int
        Number of characters to underline (at least one caret is drawn).
    window : int
        Most characters of the line shown.
    """
    lines = text.splitlines() or [""]
    line = min(max(line, 1), len(lines))
    src = lines[line - 1]
    width = max(1, min(width, max(1, len(src) - column + 1)))
    if len(src) > window:
        start = max(0, min(column - 1 - window // 2, len(src) - window))
        end = start + window
        head = "..." if start > 0 else ""
        src = head + src[start:end] + ("..." if end < len(src) else "")
        column = len(head) + column - start
        width = max(1, min(width, len(head) + window - column + 1))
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


class FormulaError(STLError):
    """A formula node was built with bad arguments (interval bounds, operand types, depth)."""


class ExprError(STLError):
    """An expression is ill-formed (vector size mismatch, unknown function, depth, ...)."""


class FragmentError(STLError):
    """A formula lies outside the fragment the decomposition supports (Problem 1)."""


class TraceError(STLError):
    """A trace is malformed (ragged arrays, missing signals, bad time step)."""


class MonitorError(TraceError):
    """An online monitor was given a bad sample (unknown or missing signal, NaN, a value
    outside its declared bounds), bad bounds, or a formula it cannot monitor."""


class ScenarioError(STLError):
    """A scenario file has an unknown key or a bad value."""


class DynamicsError(STLError):
    """A system definition is malformed (shapes, names, bounds)."""


class ConfigError(STLError):
    """A controller, program or simulation setting has a bad value (``ProgramConfig``,
    ``CBFDesign``, a controller's ``dt``, ``simulate``'s ``x0``, ``dt`` and ``t_final``)."""


class ControllerError(STLError):
    """A controller cannot be built for this spec and system (e.g. a CBF predicate whose
    relative degree the CBF variants do not handle)."""


class SolverError(STLError):
    """A solver could not be set up (not raised for failed solves: those are recorded)."""


class STLTypeError(TypeError):
    """Base class of the type errors raised by stlcontrol (a value of the wrong kind)."""


class TruthValueError(STLTypeError):
    """A formula or expression was used where Python needs a bool (``if``, ``and``, ``or``).

    ``norm(p) <= 1`` builds a :class:`~stlcontrol.stl.ast.Predicate`, not a bool: whether it
    holds depends on a trace, so its truth value is ambiguous (as for numpy arrays and cvxpy
    constraints).
    """


def check_time_step(value: Any, name: str = "dt", error: type[STLError] = STLError,
                    where: str = "") -> float:
    """Return ``value`` as a float if it is a real, finite number > 0, else raise ``error``.

    ``bool`` and ``str`` are refused (``True`` is not a time step of 1 s, ``"0.1"`` is text);
    numpy scalars are accepted.

    Parameters
    ----------
    value : object
        The time step the user passed.
    name : str
        The argument's name, as the user wrote it (``dt``, ``step_dt``, ``grid_dt``).
    error : type
        The :class:`STLError` subclass to raise.
    where : str
        Where the value came from, e.g. ``"simulate()"``; prefixed to the message.

    Examples
    --------
    >>> check_time_step(0.1)
    0.1
    >>> check_time_step(True)
    Traceback (most recent call last):
    ...
    stlcontrol.errors.STLError: dt must be a real number of seconds > 0, got True (bool)
    """
    prefix = f"{where}: " if where else ""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise error(f"{prefix}{name} must be a real number of seconds > 0, got {value!r}"
                    f" ({type(value).__name__})")
    v = float(value)
    if not (math.isfinite(v) and v > 0):
        raise error(f"{prefix}{name} must be a finite number of seconds > 0, got {value!r}")
    return v


def whole_steps(value: float, dt: float, what: str | Callable[[], str],
                error: type[STLError] = STLError, dt_name: str = "dt",
                context: str | Callable[[], str] = "", rtol: float = 1e-9) -> int:
    """``value / dt`` as an int when ``value`` is a whole multiple of ``dt``, else raise.

    The one test of "is this duration a whole number of steps" (interval bounds against a
    trace's ``dt``, ``t_final`` against a simulation step, bounds against a MILP grid).

    Parameters
    ----------
    value, dt : float
        A duration and the step, in seconds (``dt > 0``).
    what : str or callable
        What ``value`` is, for the message (e.g. ``"interval F[0, 0.25]"``, ``"t_final=3"``);
        a function returning it is called only on an error (a hot path need not format it).
    error : type
        The :class:`STLError` subclass to raise.
    dt_name : str
        The step's name in the message (``dt``, ``grid_dt``).
    context : str or callable
        Appended to the message (e.g. ``" in <formula>"``); a function as for ``what``.
    rtol : float
        Relative tolerance on ``value / dt`` (floating-point sums such as 0.1 + 0.2).

    Examples
    --------
    >>> whole_steps(0.3, 0.1, "t_final=0.3")
    3
    >>> whole_steps(0.25, 0.1, "t_final=0.25")
    Traceback (most recent call last):
    ...
    stlcontrol.errors.STLError: t_final=0.25 is not a whole multiple of dt=0.1 (0.25 / 0.1 = 2.5)
    """
    q = value / dt
    k = round(q)
    if abs(q - k) > rtol * max(1.0, abs(q)):
        what = what() if callable(what) else what
        context = context() if callable(context) else context
        raise error(f"{what} is not a whole multiple of {dt_name}={dt:g}"
                    f" ({value:g} / {dt:g} = {q:.12g}){context}")
    return int(k)


class MILPEncodingError(STLError):
    """A formula or problem cannot be encoded as a MILP (non-linear predicate, bad interval)."""


class STLWarning(UserWarning):
    """Base class of the warnings stlcontrol emits (the command line prints each as one
    ``warning: ...`` line)."""


class HorizonWarning(STLWarning):
    """A run is shorter than its specification's horizon: part of the formula is evaluated on
    empty windows, so its verdict does not decide the specification
    (``Metrics.covers_horizon`` is False)."""


class FeasibilityWarning(STLWarning):
    """An up-front check found a problem the run will likely not solve: the start violates an
    Always task, or an Eventually task is farther than its deadline allows at the bounds
    (:mod:`stlcontrol.control.precheck`)."""


class PrecheckError(STLError):
    """An up-front check failed and the caller asked for it to be an error (``--strict``)."""
