"""Discretisation of control-affine systems under a zero-order hold on the input.

Linear time-invariant systems are discretised exactly (matrix exponential of the augmented
matrix); other systems with the classical fourth-order Runge-Kutta scheme, optionally with
several substeps per sample.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
import scipy.linalg

from ..errors import DynamicsError, check_time_step
from .base import ControlAffineSystem, casadi_name

#: Discretisation methods accepted by :func:`discrete_step`.
METHODS = ("auto", "zoh", "rk4")


def _check_dt(dt: Any) -> float:
    return check_time_step(dt, "time step dt", DynamicsError)


def _check_substeps(substeps: Any) -> int:
    if isinstance(substeps, bool) or not isinstance(substeps, int | np.integer) or substeps < 1:
        raise DynamicsError(f"substeps must be a positive integer, got {substeps!r}")
    return int(substeps)


def exact_zoh(A: Any, B: Any, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation of ``xdot = A x + B u``.

    Computes ``expm([[A, B], [0, 0]] dt) = [[Ad, Bd], [0, I]]``, so that
    ``x(t + dt) = Ad x(t) + Bd u`` for ``u`` held constant over the step.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    dt : float
        Sampling time, positive.

    Returns
    -------
    Ad : numpy.ndarray, shape (n, n)
    Bd : numpy.ndarray, shape (n, m)

    Raises
    ------
    DynamicsError
        On non-square ``A``, mismatched ``B`` or a non-positive ``dt``.
    """
    dt = _check_dt(dt)
    a_arr = np.atleast_2d(np.asarray(A, dtype=float))
    b_arr = np.asarray(B, dtype=float)
    if a_arr.ndim != 2 or a_arr.shape[0] != a_arr.shape[1]:
        raise DynamicsError(f"A must be a square matrix, got shape {a_arr.shape}")
    n = a_arr.shape[0]
    if b_arr.ndim == 1 and b_arr.shape[0] == n:
        b_arr = b_arr.reshape(n, 1)
    if b_arr.ndim != 2 or b_arr.shape[0] != n:
        raise DynamicsError(
            f"B must have {n} rows to match A of shape {a_arr.shape}, got shape {b_arr.shape}"
        )
    m = b_arr.shape[1]
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = a_arr
    aug[:n, n:] = b_arr
    e = scipy.linalg.expm(aug * dt)
    return e[:n, :n].copy(), e[:n, n:].copy()


def rk4_step(
    system: ControlAffineSystem, x: Any, u: Any, dt: float, substeps: int = 1
) -> np.ndarray:
    """One numeric RK4 step of ``system`` with ``u`` held constant.

    Parameters
    ----------
    system : ControlAffineSystem
    x : array_like, shape (n,)
    u : array_like, shape (m,)
    dt : float
        Step length, positive.
    substeps : int, optional
        Number of equal RK4 substeps within ``dt``.

    Returns
    -------
    numpy.ndarray, shape (n,)
    """
    xk = system._state_array(x).copy()
    return _rk4(system.xdot, xk, system._input_array(u), _check_dt(dt), _check_substeps(substeps))


def rk4_casadi(system: ControlAffineSystem, x: Any, u: Any, dt: float, substeps: int = 1):
    """Symbolic RK4 step of ``system`` with ``u`` held constant.

    Parameters
    ----------
    system : ControlAffineSystem
    x : casadi.SX or casadi.MX, shape (n, 1)
    u : casadi.SX or casadi.MX, shape (m, 1)
    dt : float
        Step length, positive.
    substeps : int, optional
        Number of equal RK4 substeps within ``dt``.

    Returns
    -------
    casadi.SX or casadi.MX, shape (n, 1)
        The state after ``dt``.
    """
    return _rk4(system.xdot_casadi, x, u, _check_dt(dt), _check_substeps(substeps))


def _rk4(xdot: Callable[[Any, Any], Any], x: Any, u: Any, dt: float, substeps: int) -> Any:
    """Classical RK4 with ``substeps`` equal substeps, on numpy arrays or CasADi symbols
    alike (only ``+``, ``*`` by a float and ``xdot`` are used)."""
    h = dt / substeps
    xk = x
    for _ in range(substeps):
        k1 = xdot(xk, u)
        k2 = xdot(xk + 0.5 * h * k1, u)
        k3 = xdot(xk + 0.5 * h * k2, u)
        k4 = xdot(xk + h * k3, u)
        xk = xk + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return xk


@dataclass(frozen=True, eq=False)
class DiscreteStep:
    """A sampled model ``x[k+1] = F(x[k], u[k])`` of a system, symbolic and numeric.

    Unpacks as ``F, step = discrete_step(system, dt)``.

    Attributes
    ----------
    system : ControlAffineSystem
    dt : float
        Sampling time.
    method : str
        ``"zoh"`` (exact, linear systems) or ``"rk4"``.
    substeps : int
        RK4 substeps per sample (1 for ``"zoh"``).
    F : casadi.Function
        ``F(x, u) -> x_next`` with inputs named ``x`` (n x 1) and ``u`` (m x 1) and output
        ``x_next``; call it on SX, MX or numbers, or ``F.map(N)`` for a horizon.
    Ad, Bd : numpy.ndarray or None
        The discrete matrices for ``"zoh"``, else None.
    """

    system: ControlAffineSystem
    dt: float
    method: str
    substeps: int
    F: ca.Function
    Ad: np.ndarray | None = None
    Bd: np.ndarray | None = None

    def step(self, x: Any, u: Any) -> np.ndarray:
        """Numeric next state (``Ad x + Bd u`` for ``"zoh"``), shape ``(n,)``.

        The input is used as given (not clipped to the bounds).
        """
        xa = self.system._state_array(x)
        ua = self.system._input_array(u)
        if self.Ad is not None and self.Bd is not None:
            return self.Ad @ xa + self.Bd @ ua
        return self.F(xa, ua).full().reshape(self.system.n)

    def __call__(self, x: Any, u: Any):
        """``F(x, u)`` for CasADi symbols (SX/MX), :meth:`step` for numeric arguments."""
        if isinstance(x, ca.SX | ca.MX) or isinstance(u, ca.SX | ca.MX):
            return self.F(x, u)
        return self.step(x, u)

    def __iter__(self):
        return iter((self.F, self.step))


def discrete_step(
    system: ControlAffineSystem, dt: float, *, method: str = "auto", substeps: int = 1
) -> DiscreteStep:
    """Sample ``system`` with period ``dt`` under a zero-order hold on the input.

    Parameters
    ----------
    system : ControlAffineSystem
    dt : float
        Sampling time, positive.
    method : {"auto", "zoh", "rk4"}, optional
        ``"auto"`` uses the exact ZOH for linear systems (``system.linear`` set) and RK4
        otherwise; ``"zoh"`` requires a linear system.
    substeps : int, optional
        RK4 substeps per sample.

    Returns
    -------
    DiscreteStep
        Holds the CasADi Function ``F(x, u) -> x_next`` and the numpy ``step(x, u)``; unpacks
        as ``F, step``.

    Raises
    ------
    DynamicsError
        On a bad ``dt``, ``substeps`` or ``method``, or ``"zoh"`` for a nonlinear system.
    """
    if not isinstance(system, ControlAffineSystem):
        raise DynamicsError(f"expected a ControlAffineSystem, got {type(system).__name__}")
    dt = _check_dt(dt)
    substeps = _check_substeps(substeps)
    if method not in METHODS:
        raise DynamicsError(f"unknown discretisation method {method!r}; use one of {METHODS}")
    if method == "auto":
        method = "zoh" if system.linear is not None else "rk4"
    if method == "zoh" and system.linear is None:
        raise DynamicsError(
            f"method 'zoh' needs a linear system, but {system.name!r} has linear=None"
        )
    x = ca.SX.sym("x", system.n)
    u = ca.SX.sym("u", system.m)
    fname = casadi_name(system.name, "step")
    if method == "zoh":
        a_mat, b_mat = system.linear  # type: ignore[misc]
        ad, bd = exact_zoh(a_mat, b_mat, dt)
        ad.flags.writeable = False
        bd.flags.writeable = False
        x_next = ca.mtimes(ca.DM(ad), x) + ca.mtimes(ca.DM(bd), u)
        fun = ca.Function(fname, [x, u], [x_next], ["x", "u"], ["x_next"])
        return DiscreteStep(system, dt, "zoh", 1, fun, ad, bd)
    x_next = rk4_casadi(system, x, u, dt, substeps)
    fun = ca.Function(fname, [x, u], [x_next], ["x", "u"], ["x_next"])
    return DiscreteStep(system, dt, "rk4", substeps, fun)
