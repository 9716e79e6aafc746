"""Ready-made systems (single and double integrators, unicycle, a linear system given by its
matrices, a system built by the user's Python function) and a registry.

Every model function returns a :class:`~stlcontrol.dynamics.base.ControlAffineSystem`. The
drift and input matrix are module-level functions (bound with :func:`functools.partial`), so
the models pickle.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Mapping, Sequence
from functools import partial
from typing import Any, Literal

import casadi as ca
import numpy as np

from ..errors import DynamicsError
from .base import ControlAffineSystem, as_bounds
from .loaded import python_model

_AXES = ("x", "y", "z")


# ---------------------------------------------------------------------- helpers
def _symbolic(x: Any) -> bool:
    return isinstance(x, ca.SX | ca.MX)


def _vector(items: Sequence[Any], like: Any):
    """A column built from scalars: CasADi if ``like`` is symbolic, else a numpy array."""
    if _symbolic(like):
        return ca.vertcat(*items)
    return np.array([float(v) for v in items], dtype=float)


def _matrix(rows: Sequence[Sequence[Any]], like: Any):
    """A matrix built from rows of scalars: CasADi if ``like`` is symbolic, else numpy."""
    if _symbolic(like):
        return ca.vertcat(*[ca.horzcat(*row) for row in rows])
    return np.array([[float(v) for v in row] for row in rows], dtype=float)


def _check_int(value: Any, what: str, lo: int, hi: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise DynamicsError(f"{what} must be an integer, got {value!r}")
    value = int(value)
    if value < lo or (hi is not None and value > hi):
        rng = f"{lo}..{hi}" if hi is not None else f">= {lo}"
        raise DynamicsError(f"{what} must be in {rng}, got {value!r}")
    return value


def _positive_bounds(value: Any, k: int, what: str, system: str) -> tuple[float, ...]:
    """Symmetric bound magnitudes: positive numbers (``inf`` allowed)."""
    out = as_bounds(value, k, what, system)
    for i, v in enumerate(out):
        if not v > 0.0:
            raise DynamicsError(
                f"system {system!r}: {what} must be positive, got {what}[{i}] = {v!r}"
            )
    return out


# ---------------------------------------------------------------------- drift / input matrices
def _zero_drift(x: Any, n: int):
    return _vector([0.0] * n, x)


def _identity_g(x: Any, n: int):
    return _matrix([[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)], x)


def _double_integrator_f(x: Any, dim: int):
    return _vector([x[dim + i] for i in range(dim)] + [0.0] * dim, x)


def _double_integrator_g(x: Any, dim: int):
    zeros = [[0.0] * dim for _ in range(dim)]
    eye = [[1.0 if i == j else 0.0 for j in range(dim)] for i in range(dim)]
    return _matrix(zeros + eye, x)


def _unicycle_g(x: Any):
    th = x[2]
    if _symbolic(x):
        c, s = ca.cos(th), ca.sin(th)
    else:
        c, s = math.cos(float(th)), math.sin(float(th))
    return _matrix([[c, 0.0], [s, 0.0], [0.0, 1.0]], x)


# ---------------------------------------------------------------------- models
def single_integrator(
    n: int = 2, u_max: float | Sequence[float] = 1.0, names: Sequence[str] | None = None
) -> ControlAffineSystem:
    """Single integrator ``xdot = u`` in ``n`` dimensions.

    Parameters
    ----------
    n : int, optional
        Number of states (and inputs). Without ``names``, 1 to 3.
    u_max : float or sequence of float, optional
        Input bound magnitude, ``-u_max <= u <= u_max`` (``inf`` for unbounded).
    names : sequence of str, optional
        State names; defaults to ``x, y, z`` (first ``n``). Inputs are ``"u" + name``.

    Returns
    -------
    ControlAffineSystem
        Linear, with the alias ``p`` for the whole state.
    """
    if names is None:
        n = _check_int(n, "single_integrator: n", 1, len(_AXES))
        names_t = _AXES[:n]
    else:
        names_t = tuple(names) if not isinstance(names, str) else (names,)
        n = _check_int(n, "single_integrator: n", 1)
        if len(names_t) != n:
            raise DynamicsError(
                f"single_integrator: {len(names_t)} names {list(names_t)!r} for n = {n} states"
            )
    hi = _positive_bounds(u_max, n, "u_max", "single_integrator")
    return ControlAffineSystem(
        name="single_integrator",
        state_names=names_t,
        input_names=tuple(f"u{s}" for s in names_t),
        u_min=tuple(-v for v in hi),
        u_max=hi,
        f_fn=partial(_zero_drift, n=n),
        g_fn=partial(_identity_g, n=n),
        aliases={"p": names_t} if "p" not in names_t else {},
        linear=(np.zeros((n, n)), np.eye(n)),
        position_names=names_t[: min(n, 3)],
    )


def double_integrator(dim: int = 2, u_max: float | Sequence[float] = 1.0) -> ControlAffineSystem:
    """Double integrator ``pddot = u`` in ``dim`` dimensions.

    The state is ``[x, y, vx, vy]`` for ``dim = 2`` (``[x, y, z, vx, vy, vz]`` for 3, ``[x, vx]``
    for 1) and the input ``[ux, uy]`` (``[ux, uy, uz]``, ``[ux]``).

    Parameters
    ----------
    dim : int, optional
        Spatial dimension, 1 to 3.
    u_max : float or sequence of float, optional
        Acceleration bound magnitude per axis (``inf`` for unbounded).

    Returns
    -------
    ControlAffineSystem
        Linear, with aliases ``p`` (positions) and ``v`` (velocities).
    """
    dim = _check_int(dim, "double_integrator: dim", 1, len(_AXES))
    pos = _AXES[:dim]
    vel = tuple(f"v{s}" for s in pos)
    hi = _positive_bounds(u_max, dim, "u_max", "double_integrator")
    a_mat = np.zeros((2 * dim, 2 * dim))
    a_mat[:dim, dim:] = np.eye(dim)
    b_mat = np.vstack([np.zeros((dim, dim)), np.eye(dim)])
    return ControlAffineSystem(
        name="double_integrator",
        state_names=pos + vel,
        input_names=tuple(f"u{s}" for s in pos),
        u_min=tuple(-v for v in hi),
        u_max=hi,
        f_fn=partial(_double_integrator_f, dim=dim),
        g_fn=partial(_double_integrator_g, dim=dim),
        aliases={"p": pos, "v": vel},
        linear=(a_mat, b_mat),
        position_names=pos,
    )


def unicycle(
    v_max: float = 1.0, omega_max: float = 1.0, *, v_min: float | None = None
) -> ControlAffineSystem:
    """Unicycle ``xdot = v cos(theta), ydot = v sin(theta), thetadot = omega``.

    Parameters
    ----------
    v_max : float, optional
        Forward speed bound, positive (``inf`` for unbounded).
    omega_max : float, optional
        Turn rate bound magnitude, positive.
    v_min : float, optional
        Lower speed bound; defaults to ``-v_max`` (reversing allowed). Use 0 for forward-only.

    Returns
    -------
    ControlAffineSystem
        Nonlinear (``linear=None``), states ``x, y, theta``, inputs ``v, omega``, alias ``p``.
    """
    (v_hi,) = _positive_bounds(v_max, 1, "v_max", "unicycle")
    (w_hi,) = _positive_bounds(omega_max, 1, "omega_max", "unicycle")
    v_lo = -v_hi if v_min is None else as_bounds(v_min, 1, "v_min", "unicycle")[0]
    return ControlAffineSystem(
        name="unicycle",
        state_names=("x", "y", "theta"),
        input_names=("v", "omega"),
        u_min=(v_lo, -w_hi),
        u_max=(v_hi, w_hi),
        f_fn=partial(_zero_drift, n=3),
        g_fn=_unicycle_g,
        aliases={"p": ("x", "y")},
        linear=None,
        position_names=("x", "y"),
    )


def _detect_linear(
    probe: ControlAffineSystem,
) -> tuple[np.ndarray, np.ndarray] | None:
    """``(A, B)`` if ``f`` is linear in ``x`` (no constant term) and ``g`` is constant."""
    x = ca.SX.sym("x", probe.n)
    f, g = probe.f_casadi(x), probe.g_casadi(x)
    if ca.depends_on(g, x) or not (f.is_zero() or ca.is_linear(f, x)):
        return None
    if not f.is_zero():
        f0 = ca.Function("f0", [x], [f])(np.zeros(probe.n))
        if np.any(f0.full() != 0.0):
            return None
    a_fun = ca.Function("linear_ab", [x], [ca.jacobian(f, x), g])
    a_mat, b_mat = a_fun(np.zeros(probe.n))
    return a_mat.full(), b_mat.full()


def custom_system(
    name: str,
    state_names: Sequence[str],
    input_names: Sequence[str],
    f: Callable[[Any], Any],
    g: Callable[[Any], Any],
    u_min: float | Sequence[float],
    u_max: float | Sequence[float],
    aliases: Mapping[str, Sequence[str]] | None = None,
    *,
    linear: tuple[Any, Any] | None | Literal["auto"] = "auto",
    position_names: Sequence[str] | None = None,
) -> ControlAffineSystem:
    """A system from two Python functions ``f(x)`` and ``g(x)``.

    Parameters
    ----------
    name : str
    state_names, input_names : sequence of str
    f : callable
        ``f(x)`` -> length-``n`` drift, written with CasADi-compatible operations (``x[i]``,
        arithmetic, ``casadi.sin``...); may return a list, numpy array or CasADi column.
    g : callable
        ``g(x)`` -> ``n x m`` input matrix (list of rows, numpy array or CasADi matrix).
    u_min, u_max : float or sequence of float
        Input bounds (a scalar is broadcast; ``+-inf`` allowed).
    aliases : mapping, optional
        Vector signals, e.g. ``{"p": ("x", "y")}``.
    linear : (A, B), None or "auto", optional
        ``"auto"`` (default) detects a linear time-invariant system symbolically (``f`` linear
        in ``x`` without constant term, ``g`` constant); ``None`` forces the nonlinear path.
    position_names : sequence of str, optional
        States to plot as positions.

    Returns
    -------
    ControlAffineSystem

    Raises
    ------
    DynamicsError
        If the definition is malformed (see :class:`ControlAffineSystem`).
    """
    aliases_d: Any = aliases
    if isinstance(aliases, Mapping):
        aliases_d = {k: v if isinstance(v, str) else tuple(v) for k, v in aliases.items()}
    positions = () if position_names is None else tuple(position_names)
    kwargs = dict(
        name=name,
        state_names=state_names,
        input_names=input_names,
        u_min=u_min,
        u_max=u_max,
        f_fn=f,
        g_fn=g,
        aliases=aliases_d,
        position_names=positions,
    )
    if isinstance(linear, str):
        if linear != "auto":
            raise DynamicsError(
                f"system {name!r}: linear must be (A, B), None or 'auto', got {linear!r}"
            )
        probe = ControlAffineSystem(**kwargs, linear=None)
        detected = _detect_linear(probe)
        if detected is None:
            return probe
        return ControlAffineSystem(**kwargs, linear=detected)
    return ControlAffineSystem(**kwargs, linear=linear)


# ---------------------------------------------------------------------- linear systems
def _linear_f(x: Any, a: np.ndarray):
    if _symbolic(x):
        return ca.mtimes(ca.sparsify(ca.DM(a)), x)  # no terms for the zero entries
    return a @ np.asarray(x, dtype=float).ravel()


def _linear_g(x: Any, b: np.ndarray):
    return ca.sparsify(ca.DM(b)) if _symbolic(x) else b.copy()


def _matrix_of(value: Any, what: str, rows: int, cols: int, rows_of: str, cols_of: str
               ) -> np.ndarray:
    """``value`` (an array of rows) as a finite ``rows x cols`` float matrix."""
    if isinstance(value, str | bytes) or not isinstance(value, Sequence | np.ndarray):
        raise DynamicsError(f"linear system: {what} must be an array of rows of numbers, got"
                            f" {value!r}")
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise DynamicsError(f"linear system: {what} = {value!r} must be an array of rows of"
                            " numbers, all rows of the same length") from None
    if arr.ndim == 1 and cols == 1 and arr.size == rows:
        arr = arr.reshape(rows, 1)  # B of a single input may be written as a column
    if arr.shape != (rows, cols):
        raise DynamicsError(f"linear system: {what} has shape {arr.shape}, expected"
                            f" ({rows}, {cols}): one row per state of {rows_of}, one column per"
                            f" {cols_of}")
    if not np.all(np.isfinite(arr)):
        raise DynamicsError(f"linear system: {what} has non-finite entries")
    return arr


def continuous_from_discrete(a_d: np.ndarray, b_d: np.ndarray, dt: float
                             ) -> tuple[np.ndarray, np.ndarray]:
    """The continuous ``(A, B)`` whose zero-order-hold sampling with period ``dt`` is the
    discrete model ``x[k+1] = A_d x[k] + B_d u[k]``, exactly.

    ``[[A, B], [0, 0]] dt`` is the real principal matrix logarithm of ``[[A_d, B_d], [0,
    I]]``. It exists when no eigenvalue of ``A_d`` is 0 or a negative real number (a
    discrete model with such an eigenvalue, e.g. a pure delay or a sign-alternating mode, is
    the sampling of no continuous linear system), and its sampling at ``dt`` gives back
    ``(A_d, B_d)``, which is checked.

    Raises
    ------
    DynamicsError
        Naming the eigenvalue of ``A_d`` that has no real logarithm.
    """
    from scipy.linalg import expm, logm

    n, m = b_d.shape
    eig = np.linalg.eigvals(a_d)
    bad = [z for z in eig if abs(z.imag) <= 1e-12 * max(1.0, abs(z)) and z.real <= 1e-12]
    if bad:
        raise DynamicsError(
            f"linear system: the discrete A (dt = {dt:g}) has the eigenvalue"
            f" {float(bad[0].real):g}, which has no real logarithm: no continuous system"
            " samples to it (give the continuous A and B without dt)")
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:], big[n:, n:] = a_d, b_d, np.eye(m)
    log = logm(big)
    log = np.real_if_close(log, tol=1e6)
    if np.iscomplexobj(log):
        raise DynamicsError(f"linear system: the discrete model (dt = {dt:g}) has no real"
                            " continuous counterpart (give the continuous A and B without dt)")
    log = np.asarray(log, dtype=float) / dt
    a_c, b_c = log[:n, :n], log[:n, n:]
    back = np.zeros_like(big)
    back[:n, :n], back[:n, n:] = a_c * dt, b_c * dt
    if not np.allclose(expm(back)[:n], big[:n], rtol=1e-9, atol=1e-9 * max(1.0, np.abs(
            big).max())):
        raise DynamicsError(f"linear system: converting the discrete model (dt = {dt:g}) to"
                            " a continuous one was not exact (give the continuous A and B)")
    # Entries that are zero up to rounding are zero (a structural zero of the model).
    scale = max(1.0, float(np.abs(log).max()))
    for mat in (a_c, b_c):
        mat[np.abs(mat) < 1e-12 * scale] = 0.0
    return a_c, b_c


def linear_system(
    A: Sequence[Sequence[float]],
    B: Sequence[Sequence[float]],
    states: Sequence[str],
    inputs: Sequence[str],
    position: Sequence[str] | None = None,
    u_max: float | Sequence[float] = 1.0,
    u_min: float | Sequence[float] | None = None,
    dt: float | None = None,
    name: str = "linear",
) -> ControlAffineSystem:
    """A linear time-invariant system ``xdot = A x + B u`` (scenario ``kind = "linear"``).

    Parameters
    ----------
    A, B : array of rows
        ``n x n`` and ``n x m`` matrices (rows of numbers). With ``dt``, the discrete model
        ``x[k+1] = A x[k] + B u[k]`` of sample time ``dt`` instead, converted exactly to
        the continuous model whose zero-order-hold sampling at ``dt`` it is
        (:func:`continuous_from_discrete`).
    states, inputs : sequence of str
        The ``n`` state names (the signals of a spec) and the ``m`` input names.
    position : sequence of str, optional
        States plotted as positions (and the plane of ``[[regions]]``); they also form the
        alias ``p`` unless a state is named ``p``. Default: no position (the first two
        states are plotted).
    u_max : float or sequence of float, optional
        Upper input bounds (a scalar for every input).
    u_min : float or sequence of float, optional
        Lower input bounds; default ``-u_max``.
    dt : float, optional
        The sample time of a discrete ``A``, ``B``.
    name : str, optional
        The system's name.

    Returns
    -------
    ControlAffineSystem
        Linear, ``linear = (A, B)`` (continuous).
    """
    names_s = _names_of(states, "states")
    names_i = _names_of(inputs, "inputs")
    n, m = len(names_s), len(names_i)
    a_mat = _matrix_of(A, "A", n, n, f"states {list(names_s)}", "state")
    b_mat = _matrix_of(B, "B", n, m, f"states {list(names_s)}",
                       f"input of inputs {list(names_i)}")
    if dt is not None:
        if isinstance(dt, bool) or not isinstance(dt, int | float) or not (
                math.isfinite(dt) and dt > 0):
            raise DynamicsError(f"linear system: dt = {dt!r} must be a positive number of"
                                " seconds (the sample time of the discrete A and B)")
        a_mat, b_mat = continuous_from_discrete(a_mat, b_mat, float(dt))
    hi = as_bounds(u_max, m, "u_max", name)
    lo = tuple(-v for v in hi) if u_min is None else as_bounds(u_min, m, "u_min", name)
    pos = () if position is None else _names_of(position, "position")
    aliases = {"p": pos} if pos and "p" not in names_s and "p" not in names_i else {}
    return ControlAffineSystem(
        name=name, state_names=names_s, input_names=names_i, u_min=lo, u_max=hi,
        f_fn=partial(_linear_f, a=a_mat), g_fn=partial(_linear_g, b=b_mat),
        aliases=aliases, linear=(a_mat, b_mat), position_names=pos)


def _names_of(value: Any, what: str) -> tuple[str, ...]:
    if isinstance(value, str) or not isinstance(value, Sequence) or not all(
            isinstance(v, str) for v in value):
        raise DynamicsError(f"linear system: {what} = {value!r} must be an array of names")
    return tuple(value)


# ---------------------------------------------------------------------- registry
#: Model factories by kind, for scenario files and the command line.
SYSTEMS: dict[str, Callable[..., ControlAffineSystem]] = {
    "single_integrator": single_integrator,
    "double_integrator": double_integrator,
    "unicycle": unicycle,
    "linear": linear_system,
    "python": python_model,
}


def make_system(kind: str, **params: Any) -> ControlAffineSystem:
    """Build a registered model by kind name.

    Parameters
    ----------
    kind : str
        A key of :data:`SYSTEMS`.
    **params
        Keyword arguments of that model function.

    Raises
    ------
    DynamicsError
        Naming an unknown ``kind`` (and listing the known ones) or an unknown parameter (and
        listing the accepted ones), or a bad parameter value.
    """
    try:
        factory = SYSTEMS[kind]
    except (KeyError, TypeError):
        raise DynamicsError(
            f"unknown system kind {kind!r}; known kinds: {', '.join(sorted(SYSTEMS))}"
        ) from None
    sig = inspect.signature(factory).parameters.values()
    accepted = [p.name for p in sig if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]
    if any(p.kind is p.VAR_KEYWORD for p in sig):
        return factory(**params)  # it checks its own keys (kind = "python")
    for key in params:
        if key not in accepted:
            raise DynamicsError(
                f"unknown parameter {key!r} for system kind {kind!r}; "
                f"accepted parameters: {', '.join(accepted)}"
            )
    return factory(**params)
