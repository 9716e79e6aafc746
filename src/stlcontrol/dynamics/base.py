"""Control-affine systems ``xdot = f(x) + g(x) u``.

A :class:`ControlAffineSystem` holds the drift ``f`` and the input matrix ``g`` as plain Python
callables written with CasADi-compatible operations (indexing, ``+ - * /``, ``casadi.cos``, ...),
so one definition serves both the symbolic backend (optimisation, barrier functions) and the
numeric backend (simulation). The callables may return CasADi expressions, numpy arrays, or
(nested) lists of scalars; :meth:`ControlAffineSystem.f_casadi` and
:meth:`ControlAffineSystem.g_casadi` normalise the result to a CasADi column of shape ``(n, 1)``
and a matrix of shape ``(n, m)``.

Size: about 600 lines: :class:`ControlAffineSystem` is one class with the validation of every
field (names, bounds, the callables' shapes on both backends), whose messages name the system
and the bad value; the models are in :mod:`~stlcontrol.dynamics.models`.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np

from ..errors import DynamicsError

#: Names of the numeric and symbolic types a state vector may have.
_SYMBOLIC = (ca.SX, ca.MX)
_CASADI = (ca.SX, ca.MX, ca.DM)

#: Random test points used to check a declared ``linear`` pair against ``f`` and ``g``.
_LINEAR_CHECK_POINTS = 3
_LINEAR_CHECK_TOL = 1e-9


def casadi_name(name: str, suffix: str = "") -> str:
    """Turn ``name`` (plus ``_suffix``) into a valid CasADi function name.

    CasADi accepts a letter followed by letters, digits and non-consecutive underscores.

    Parameters
    ----------
    name : str
        Any string, typically a system name.
    suffix : str, optional
        Appended after an underscore, e.g. ``"step"``.

    Returns
    -------
    str
        ``name`` with every other character replaced by ``_``, runs of underscores collapsed,
        prefixed with ``s_`` when it does not start with a letter.
    """
    clean = re.sub(r"[^0-9A-Za-z_]", "_", f"{name}_{suffix}" if suffix else name)
    if not clean or not clean[0].isalpha():
        clean = "s_" + clean
    clean = re.sub(r"_+", "_", clean).rstrip("_")
    return clean


def to_numpy(value: Any) -> np.ndarray:
    """A float numpy array from a CasADi DM (via ``full()``), array or sequence."""
    if isinstance(value, ca.DM):
        return value.full()
    return np.asarray(value, dtype=float)


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float | np.integer | np.floating) and not isinstance(v, bool)


def _as_names(value: Any, what: str, system: str) -> tuple[str, ...]:
    """Validate a sequence of signal names: non-empty identifiers."""
    if isinstance(value, str):
        raise DynamicsError(
            f"system {system!r}: {what} must be a sequence of names, got the string {value!r}"
        )
    try:
        names = tuple(value)
    except TypeError:
        raise DynamicsError(
            f"system {system!r}: {what} must be a sequence of names, got {value!r}"
        ) from None
    for nm in names:
        if not isinstance(nm, str) or not nm.isidentifier():
            raise DynamicsError(
                f"system {system!r}: {what} entry {nm!r} is not a valid signal name "
                "(use letters, digits and underscores, not starting with a digit)"
            )
    return names


def _check_unique(names: Sequence[str], what: str, system: str) -> None:
    seen: set[str] = set()
    for nm in names:
        if nm in seen:
            raise DynamicsError(f"system {system!r}: duplicate {what} name {nm!r}")
        seen.add(nm)


def as_bounds(value: Any, m: int, what: str, system: str) -> tuple[float, ...]:
    """Turn a scalar or a length-``m`` sequence into a tuple of ``m`` floats (``+-inf`` allowed).

    Parameters
    ----------
    value : float or sequence of float
        A scalar is repeated ``m`` times.
    m : int
        Number of inputs.
    what : str
        ``"u_min"`` or ``"u_max"``, used in error messages.
    system : str
        System name, used in error messages.

    Raises
    ------
    DynamicsError
        On a wrong length, a non-number or NaN.
    """
    if _is_number(value):
        items: list[Any] = [value] * m
    elif value is None or isinstance(value, str | bytes | Mapping):
        raise DynamicsError(f"system {system!r}: {what} must be numbers, got {value!r}")
    else:
        items = list(np.asarray(value, dtype=object).ravel())
        if len(items) != m:
            raise DynamicsError(
                f"system {system!r}: {what} has {len(items)} entries but the system has "
                f"{m} inputs: {value!r}"
            )
    out = []
    for i, v in enumerate(items):
        if not _is_number(v) or math.isnan(float(v)):
            raise DynamicsError(f"system {system!r}: {what}[{i}] must be a number, got {v!r}")
        out.append(float(v))
    return tuple(out)


def _scalar(v: Any):
    """One scalar entry of a nested list: a number or a 1x1 CasADi expression."""
    if isinstance(v, _CASADI):
        if v.shape != (1, 1):
            raise DynamicsError(f"expected a scalar entry, got a CasADi matrix of shape {v.shape}")
        return v
    if _is_number(v):
        return float(v)
    if isinstance(v, np.ndarray) and v.size == 1:
        return _scalar(v.reshape(()).item())
    raise DynamicsError(f"expected a number or CasADi scalar, got {v!r}")


def _to_casadi(value: Any):
    """Normalise a CasADi matrix, numpy array, nested list or scalar to a CasADi matrix."""
    if isinstance(value, _CASADI):
        return value
    if isinstance(value, np.ndarray) and value.dtype != object:
        arr = np.asarray(value, dtype=float)
        if arr.ndim > 2:
            raise DynamicsError(f"expected a vector or matrix, got an array of shape {arr.shape}")
        return ca.DM(arr.reshape(-1, 1) if arr.ndim == 1 else arr)
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, list | tuple):
        if len(value) == 0:
            raise DynamicsError("expected a non-empty vector or matrix, got an empty sequence")
        if all(isinstance(r, list | tuple | np.ndarray) for r in value):
            rows = [list(np.asarray(r, dtype=object).ravel()) for r in value]
            return ca.vertcat(*[ca.horzcat(*[_scalar(e) for e in row]) for row in rows])
        return ca.vertcat(*[_scalar(e) for e in value])
    return ca.DM(_scalar(value)) if _is_number(value) else _scalar(value)


def _cast_like(mat, x):
    """Cast a constant DM result to the symbolic type of ``x`` (SX or MX)."""
    if isinstance(mat, ca.DM):
        return ca.MX(mat) if isinstance(x, ca.MX) else ca.SX(mat)
    return mat


@dataclass(frozen=True, eq=False)
class ControlAffineSystem:
    """A control-affine system ``xdot = f(x) + g(x) u`` with box input bounds.

    Equality and hashing are by identity (the fields hold callables and arrays).

    Parameters
    ----------
    name : str
        A label used in messages and CasADi function names.
    state_names : tuple of str
        Names of the ``n`` states, in order; these are the signal names a specification uses.
    input_names : tuple of str
        Names of the ``m`` inputs, in order.
    u_min, u_max : tuple of float
        Box bounds on the inputs (``-inf`` / ``+inf`` for unbounded). A scalar is broadcast.
    f_fn : callable
        ``f_fn(x) -> f``: takes a state vector (numpy 1-D array or CasADi SX/MX column of length
        ``n``) and returns the drift, a length-``n`` vector (CasADi column, numpy array or list).
    g_fn : callable
        ``g_fn(x) -> g``: returns the ``n x m`` input matrix (CasADi matrix, numpy array or list
        of rows).
    aliases : dict of str to tuple of str, optional
        Vector signals made of states, such as ``{"p": ("x", "y")}``.
    linear : tuple of (A, B) or None, optional
        Continuous-time matrices ``(A, B)`` if ``f(x) = A x`` and ``g(x) = B``; checked against
        ``f`` and ``g``. ``None`` for a nonlinear (or undeclared) system.
    position_names : tuple of str, optional
        States to plot as positions. Defaults to the alias ``p`` if there is one, else the first
        (up to) two states.

    Raises
    ------
    DynamicsError
        On duplicate or invalid names, bounds of the wrong length or with ``u_min > u_max``,
        aliases naming unknown states, ``f``/``g`` of the wrong shape or failing on a CasADi
        symbol, or a ``linear`` pair of the wrong shape or disagreeing with ``f``/``g``.
    """

    name: str
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    u_min: tuple[float, ...]
    u_max: tuple[float, ...]
    f_fn: Callable[[Any], Any]
    g_fn: Callable[[Any], Any]
    aliases: dict[str, tuple[str, ...]] = field(default_factory=dict)
    linear: tuple[np.ndarray, np.ndarray] | None = None
    position_names: tuple[str, ...] = ()

    # ------------------------------------------------------------------ validation
    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise DynamicsError(f"system name must be a non-empty string, got {self.name!r}")
        nm = self.name
        states = _as_names(self.state_names, "state_names", nm)
        inputs = _as_names(self.input_names, "input_names", nm)
        if not states:
            raise DynamicsError(f"system {nm!r}: state_names is empty; need at least one state")
        if not inputs:
            raise DynamicsError(f"system {nm!r}: input_names is empty; need at least one input")
        _check_unique(states, "state", nm)
        _check_unique(inputs, "input", nm)
        both = set(states) & set(inputs)
        if both:
            raise DynamicsError(
                f"system {nm!r}: name {sorted(both)[0]!r} is both a state and an input"
            )
        object.__setattr__(self, "state_names", states)
        object.__setattr__(self, "input_names", inputs)

        m = len(inputs)
        lo = as_bounds(self.u_min, m, "u_min", nm)
        hi = as_bounds(self.u_max, m, "u_max", nm)
        for i, (a, b) in enumerate(zip(lo, hi, strict=True)):
            if a > b:
                raise DynamicsError(
                    f"system {nm!r}: u_min[{i}] = {a!r} > u_max[{i}] = {b!r} "
                    f"for input {inputs[i]!r}"
                )
        object.__setattr__(self, "u_min", lo)
        object.__setattr__(self, "u_max", hi)

        object.__setattr__(self, "aliases", self._check_aliases(self.aliases))
        object.__setattr__(self, "position_names", self._check_positions(self.position_names))

        for what, fn in (("f_fn", self.f_fn), ("g_fn", self.g_fn)):
            if not callable(fn):
                raise DynamicsError(f"system {nm!r}: {what} must be callable, got {fn!r}")
        # Evaluate once on a symbol: checks shapes and builds the cached numeric function.
        _ = self._fg_function
        object.__setattr__(self, "linear", self._check_linear(self.linear))

    def _check_aliases(self, aliases: Any) -> dict[str, tuple[str, ...]]:
        nm = self.name
        if aliases is None:
            return {}
        if not isinstance(aliases, Mapping):
            raise DynamicsError(
                f"system {nm!r}: aliases must be a mapping name -> state names, got {aliases!r}"
            )
        taken = set(self.state_names) | set(self.input_names)
        out: dict[str, tuple[str, ...]] = {}
        for key, comps in aliases.items():
            if not isinstance(key, str) or not key.isidentifier():
                raise DynamicsError(f"system {nm!r}: alias name {key!r} is not a valid name")
            if key in taken:
                raise DynamicsError(
                    f"system {nm!r}: alias {key!r} clashes with a state or input of that name"
                )
            comps_t = _as_names(comps, f"alias {key!r}", nm)
            if not comps_t:
                raise DynamicsError(f"system {nm!r}: alias {key!r} has no components")
            for c in comps_t:
                if c not in self.state_names:
                    raise DynamicsError(
                        f"system {nm!r}: alias {key!r} refers to unknown state {c!r}; "
                        f"states: {', '.join(self.state_names)}"
                    )
            out[key] = comps_t
        return out

    def _check_positions(self, positions: Any) -> tuple[str, ...]:
        nm = self.name
        pos = _as_names(positions if positions is not None else (), "position_names", nm)
        if not pos:
            return self.aliases.get("p", self.state_names[: min(2, len(self.state_names))])
        for c in pos:
            if c not in self.state_names:
                raise DynamicsError(
                    f"system {nm!r}: position_names entry {c!r} is not a state; "
                    f"states: {', '.join(self.state_names)}"
                )
        return pos

    def _check_linear(self, linear: Any) -> tuple[np.ndarray, np.ndarray] | None:
        if linear is None:
            return None
        nm, n, m = self.name, self.n, self.m
        try:
            a_mat, b_mat = linear
        except (TypeError, ValueError):
            raise DynamicsError(
                f"system {nm!r}: linear must be a pair (A, B) or None, got {linear!r}"
            ) from None
        mats = []
        for label, mat, shape in (("A", a_mat, (n, n)), ("B", b_mat, (n, m))):
            try:
                arr = np.array(mat, dtype=float)
            except (TypeError, ValueError):
                raise DynamicsError(
                    f"system {nm!r}: linear {label} must be a numeric matrix, got {mat!r}"
                ) from None
            if arr.shape != shape:
                raise DynamicsError(
                    f"system {nm!r}: linear {label} has shape {arr.shape}, expected {shape}"
                )
            if not np.all(np.isfinite(arr)):
                raise DynamicsError(f"system {nm!r}: linear {label} has non-finite entries")
            arr.flags.writeable = False
            mats.append(arr)
        a_arr, b_arr = mats
        rng = np.random.default_rng(0)
        for _ in range(_LINEAR_CHECK_POINTS):
            x = rng.uniform(-2.0, 2.0, size=n)
            f_num, g_num = self.f_numeric(x), self.g_numeric(x)
            if not np.allclose(f_num, a_arr @ x, rtol=_LINEAR_CHECK_TOL, atol=_LINEAR_CHECK_TOL):
                raise DynamicsError(
                    f"system {nm!r}: linear A disagrees with f_fn at x = {x.tolist()}: "
                    f"f(x) = {f_num.tolist()}, A x = {(a_arr @ x).tolist()}"
                )
            if not np.allclose(g_num, b_arr, rtol=_LINEAR_CHECK_TOL, atol=_LINEAR_CHECK_TOL):
                raise DynamicsError(
                    f"system {nm!r}: linear B disagrees with g_fn at x = {x.tolist()}: "
                    f"g(x) = {g_num.tolist()}, B = {b_arr.tolist()}"
                )
        return a_arr, b_arr

    # ------------------------------------------------------------------ sizes
    @property
    def n(self) -> int:
        """Number of states."""
        return len(self.state_names)

    @property
    def m(self) -> int:
        """Number of inputs."""
        return len(self.input_names)

    @property
    def is_linear(self) -> bool:
        """Whether the system is declared linear time-invariant (``linear`` is not None)."""
        return self.linear is not None

    # ------------------------------------------------------------------ symbolic
    def _check_state_sym(self, x) -> None:
        if not isinstance(x, _SYMBOLIC):
            raise DynamicsError(
                f"system {self.name!r}: expected a CasADi SX/MX state, got {type(x).__name__}"
            )
        if x.shape != (self.n, 1):
            raise DynamicsError(
                f"system {self.name!r}: state has shape {x.shape}, expected ({self.n}, 1)"
            )

    def _call_user(self, fn, fname: str, x):
        """Call a user function (f_fn or g_fn) on a state symbol; errors name the system."""
        self._check_state_sym(x)
        try:
            raw = fn(x)
        except DynamicsError:
            raise
        except Exception as exc:  # user code: report which system and function failed
            raise DynamicsError(
                f"system {self.name!r}: {fname} failed on a CasADi symbol: {exc}"
            ) from exc
        try:
            return _to_casadi(raw)
        except DynamicsError as exc:
            raise DynamicsError(
                f"system {self.name!r}: {fname} returned a bad value: {exc}"
            ) from None

    def f_casadi(self, x):
        """Drift ``f(x)`` as a CasADi column of shape ``(n, 1)``.

        Parameters
        ----------
        x : casadi.SX or casadi.MX
            State column of shape ``(n, 1)``.

        Returns
        -------
        casadi.SX or casadi.MX
            Same symbolic type as ``x``.
        """
        val = self._call_user(self.f_fn, "f_fn", x)
        n = self.n
        if val.shape == (1, n):
            val = val.T
        if val.shape != (n, 1):
            raise DynamicsError(
                f"system {self.name!r}: f_fn returned shape {val.shape}, expected ({n},) "
                f"(one entry per state {', '.join(self.state_names)})"
            )
        return _cast_like(val, x)

    def g_casadi(self, x):
        """Input matrix ``g(x)`` as a CasADi matrix of shape ``(n, m)``.

        Parameters
        ----------
        x : casadi.SX or casadi.MX
            State column of shape ``(n, 1)``.

        Returns
        -------
        casadi.SX or casadi.MX
            Same symbolic type as ``x``.
        """
        val = self._call_user(self.g_fn, "g_fn", x)
        n, m = self.n, self.m
        if val.shape == (m, n) and (n == 1 or m == 1):
            val = val.T
        if val.shape != (n, m):
            raise DynamicsError(
                f"system {self.name!r}: g_fn returned shape {val.shape}, expected ({n}, {m}) "
                "(states x inputs)"
            )
        return _cast_like(val, x)

    def xdot_casadi(self, x, u):
        """Symbolic ``f(x) + g(x) u`` of shape ``(n, 1)``.

        Parameters
        ----------
        x : casadi.SX or casadi.MX
            State column ``(n, 1)``.
        u : casadi.SX or casadi.MX
            Input column ``(m, 1)``.
        """
        if not hasattr(u, "shape") or tuple(u.shape) != (self.m, 1):
            shape = getattr(u, "shape", None)
            raise DynamicsError(
                f"system {self.name!r}: input has shape {shape}, expected ({self.m}, 1)"
            )
        return self.f_casadi(x) + ca.mtimes(self.g_casadi(x), u)

    @cached_property
    def _fg_function(self) -> ca.Function:
        """CasADi Function ``x -> (f, g)``, built once (also validates ``f_fn``/``g_fn``)."""
        x = ca.SX.sym("x", self.n)
        f, g = self.f_casadi(x), self.g_casadi(x)
        try:
            return ca.Function(casadi_name(self.name, "fg"), [x], [f, g], ["x"], ["f", "g"])
        except RuntimeError as exc:
            raise DynamicsError(
                f"system {self.name!r}: f_fn/g_fn must depend only on the state vector "
                f"(CasADi reported: {str(exc).splitlines()[-1]})"
            ) from None

    # ------------------------------------------------------------------ numeric
    def _state_array(self, x: Any) -> np.ndarray:
        arr = to_numpy(x)
        if arr.shape != (self.n,):
            if arr.size == self.n and arr.ndim == 2 and 1 in arr.shape:
                return arr.ravel()
            raise DynamicsError(
                f"system {self.name!r}: state has shape {arr.shape}, expected ({self.n},)"
            )
        return arr

    def _input_array(self, u: Any) -> np.ndarray:
        arr = to_numpy(u)
        if arr.shape != (self.m,):
            if arr.size == self.m and arr.ndim == 2 and 1 in arr.shape:
                return arr.ravel()
            raise DynamicsError(
                f"system {self.name!r}: input has shape {arr.shape}, expected ({self.m},)"
            )
        return arr

    def f_numeric(self, x: Any) -> np.ndarray:
        """Drift ``f(x)`` at a numeric state, shape ``(n,)``."""
        f, _ = self._fg_function(self._state_array(x))
        return to_numpy(f).reshape(self.n)

    def g_numeric(self, x: Any) -> np.ndarray:
        """Input matrix ``g(x)`` at a numeric state, shape ``(n, m)``."""
        _, g = self._fg_function(self._state_array(x))
        return to_numpy(g).reshape(self.n, self.m)

    def xdot(self, x: Any, u: Any) -> np.ndarray:
        """Numeric ``f(x) + g(x) u``.

        Parameters
        ----------
        x : array_like, shape (n,)
        u : array_like, shape (m,)

        Returns
        -------
        numpy.ndarray, shape (n,)
        """
        xa, ua = self._state_array(x), self._input_array(u)
        f, g = self._fg_function(xa)
        f = to_numpy(f).reshape(self.n)
        g = to_numpy(g).reshape(self.n, self.m)
        return f + g @ ua

    def clip_input(self, u: Any) -> np.ndarray:
        """Clip ``u`` (shape ``(m,)`` or ``(T, m)``) to ``[u_min, u_max]`` component-wise."""
        arr = np.asarray(u, dtype=float)
        if arr.ndim not in (1, 2) or arr.shape[-1] != self.m:
            raise DynamicsError(
                f"system {self.name!r}: input has shape {arr.shape}, expected ({self.m},) "
                f"or (T, {self.m})"
            )
        return np.clip(arr, np.asarray(self.u_min), np.asarray(self.u_max))

    # ------------------------------------------------------------------ signals
    def signal_env(self, x: Any, u: Any = None) -> dict[str, Any]:
        """Map signal names to components of a state (and optionally an input).

        Parameters
        ----------
        x : array_like or casadi.SX or casadi.MX
            A numpy state of shape ``(n,)`` (entries are scalars), a trajectory of shape
            ``(T, n)`` (entries are length-``T`` columns), or a CasADi column ``(n, 1)``
            (entries are 1x1 expressions).
        u : same kinds as ``x`` with ``m`` in place of ``n``, optional
            If given, the input names are added too.

        Returns
        -------
        dict
            Each state name maps to its component; each alias maps to a list of components.
        """
        env: dict[str, Any] = {}
        comps = self._components(x, self.n, "state")
        env.update(zip(self.state_names, comps, strict=True))
        for key, names in self.aliases.items():
            env[key] = [env[c] for c in names]
        if u is not None:
            env.update(zip(self.input_names, self._components(u, self.m, "input"), strict=True))
        return env

    def _components(self, x: Any, k: int, what: str) -> list[Any]:
        if isinstance(x, _SYMBOLIC):
            if x.shape not in ((k, 1), (1, k)):
                raise DynamicsError(
                    f"system {self.name!r}: {what} has shape {x.shape}, expected ({k}, 1)"
                )
            return [x[i] for i in range(k)]
        if isinstance(x, ca.DM):
            x = x.full()
            if 1 in x.shape:
                x = x.ravel()
        arr = np.asarray(x, dtype=float)
        if arr.ndim == 1 and arr.shape[0] == k:
            return [arr[i] for i in range(k)]
        if arr.ndim == 2 and arr.shape[1] == k:
            return [arr[:, i] for i in range(k)]
        raise DynamicsError(
            f"system {self.name!r}: {what} has shape {arr.shape}, expected ({k},) or (T, {k})"
        )

    def state_index(self, name: str) -> int:
        """Index of the state called ``name``.

        Raises
        ------
        DynamicsError
            If there is no such state.
        """
        try:
            return self.state_names.index(name)
        except ValueError:
            raise DynamicsError(
                f"system {self.name!r} has no state {name!r}; states: {', '.join(self.state_names)}"
            ) from None

    def __repr__(self) -> str:
        kind = "linear" if self.linear is not None else "nonlinear"
        return (
            f"ControlAffineSystem({self.name!r}, {kind}, states={list(self.state_names)}, "
            f"inputs={list(self.input_names)})"
        )
