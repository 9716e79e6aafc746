"""Uncertainty in a closed-loop run: noise, disturbances and a plant that differs from the model.

:class:`Uncertainty` describes what differs between the controller's world and the true one;
:class:`Plant` advances the true state. Every random draw comes from one
:class:`numpy.random.Generator` seeded by ``Uncertainty.seed``, so a run is repeatable.

The true plant is

    xdot = f(x) + g(x) (input_gain * u + d_u) + w + d(t) - drag * x

with ``u`` the controller's (bounded) input held over the sample, ``d_u`` an input disturbance
and ``w`` process noise, both drawn once per sample and held over it (zero-order hold, like
the input), ``d(t)`` the deterministic profile taken at the middle of the sample, and
``drag`` a per-state linear damping (a coefficient per named state). Linear models keep the
exact discretisation (the disturbances enter as extra held inputs); others use RK4 with four
substeps. The controller sees ``x + v`` with ``v`` measurement noise; the specification is
scored on the true state.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from ..errors import STLError

NOISE_KINDS = ("gaussian", "uniform")


class UncertaintyError(STLError):
    """An uncertainty description has a bad value (names the field and the value)."""


def _level(value: Any, size: int, what: str, names: Sequence[str]) -> np.ndarray:
    """A noise level: one number for every component, or one per component (>= 0)."""
    if isinstance(value, bool):
        raise UncertaintyError(f"{what} = {value!r} must be a number >= 0 or {size} of them")
    arr = np.atleast_1d(np.asarray(value, dtype=float)) if _numeric(value) else None
    if arr is None or arr.ndim != 1 or arr.size not in (1, size) or not np.all(
            np.isfinite(arr)) or np.any(arr < 0):
        raise UncertaintyError(f"{what} = {value!r} must be a number >= 0 or {size} numbers >= 0"
                               f" (one per {', '.join(names)})")
    return np.broadcast_to(arr, (size,)).copy()


def _numeric(value: Any) -> bool:
    if isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool):
        return True
    return isinstance(value, list | tuple | np.ndarray) and all(
        isinstance(v, int | float | np.integer | np.floating) and not isinstance(v, bool)
        for v in np.ravel(np.asarray(value, dtype=object)))


@dataclass(frozen=True)
class Pulse:
    """A deterministic disturbance: ``force`` (one entry per state, added to xdot) on
    ``[t_start, t_end)``."""

    t_start: float
    t_end: float
    force: tuple[float, ...]


@dataclass(frozen=True)
class Uncertainty:
    """What differs between the controller's model and the true plant (all off by default).

    Parameters
    ----------
    process_noise : float or sequence of float
        Level of the additive noise ``w`` on the state derivative, per state (a number is used
        for every state): the standard deviation for ``"gaussian"``, the bound of the uniform
        distribution on ``[-level, level]`` for ``"uniform"``.
    process_noise_kind : {"gaussian", "uniform"}
    input_noise : float or sequence of float
        Standard deviation of the input disturbance ``d_u`` per input (added after the
        controller's bounds: the plant may receive more than ``u_max``).
    measurement_noise : float or sequence of float
        Standard deviation of the noise on each state the controller sees.
    input_gain : float
        The plant applies ``input_gain * u`` (1 is the model).
    drag : mapping of state name to float
        Linear damping ``-c x_i`` added to ``xdot_i`` (e.g. ``{"vx": 0.05, "vy": 0.05}``).
    pulses : sequence of Pulse
        Deterministic disturbance profile.
    seed : int
    """

    process_noise: float | tuple[float, ...] = 0.0
    process_noise_kind: str = "gaussian"
    input_noise: float | tuple[float, ...] = 0.0
    measurement_noise: float | tuple[float, ...] = 0.0
    input_gain: float = 1.0
    drag: Mapping[str, float] = field(default_factory=dict)
    pulses: tuple[Pulse, ...] = ()
    seed: int = 0

    def __post_init__(self):
        if self.process_noise_kind not in NOISE_KINDS:
            raise UncertaintyError(f"process_noise_kind = {self.process_noise_kind!r} is not one"
                                   f" of {NOISE_KINDS}")
        if (isinstance(self.input_gain, bool) or not isinstance(self.input_gain, int | float)
                or not math.isfinite(self.input_gain) or self.input_gain <= 0):
            raise UncertaintyError(f"input_gain = {self.input_gain!r} must be a positive number")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer) or (
                self.seed < 0):
            raise UncertaintyError(f"seed = {self.seed!r} must be an integer >= 0")
        for name, c in dict(self.drag).items():
            if isinstance(c, bool) or not isinstance(c, int | float) or not math.isfinite(c):
                raise UncertaintyError(f"drag[{name!r}] = {c!r} must be a finite number")
        for i, p in enumerate(self.pulses):
            if not isinstance(p, Pulse) or not p.t_end > p.t_start:
                raise UncertaintyError(f"pulses[{i}] = {p!r} must be a Pulse with t_end > "
                                       "t_start")

    @property
    def active(self) -> bool:
        """False when the plant is exactly the model and nothing is noisy."""
        return bool(np.any(np.asarray(self.process_noise, float) > 0)
                    or np.any(np.asarray(self.input_noise, float) > 0)
                    or np.any(np.asarray(self.measurement_noise, float) > 0)
                    or self.input_gain != 1.0 or any(dict(self.drag).values()) or self.pulses)

    def to_dict(self) -> dict:
        return {
            "process_noise": _plain(self.process_noise),
            "process_noise_kind": self.process_noise_kind,
            "input_noise": _plain(self.input_noise),
            "measurement_noise": _plain(self.measurement_noise),
            "input_gain": float(self.input_gain),
            "drag": {k: float(v) for k, v in dict(self.drag).items()},
            "pulses": [{"t_start": p.t_start, "t_end": p.t_end, "force": list(p.force)}
                       for p in self.pulses],
            "seed": int(self.seed),
        }


def _plain(v):
    return float(v) if np.ndim(v) == 0 else [float(x) for x in v]


class Plant:
    """The true plant of a run: ``step(x, u, t) -> x_next`` and ``measure(x) -> x_seen``.

    Parameters
    ----------
    system : ControlAffineSystem
        The model the controller uses; the plant is this model perturbed by ``uncertainty``.
    dt : float
        Sample time.
    uncertainty : Uncertainty
    """

    def __init__(self, system, dt: float, uncertainty: Uncertainty):
        n, m = system.n, system.m
        names = list(system.state_names)
        u = uncertainty
        self.n, self.m, self.dt = n, m, float(dt)
        self.uncertainty = u
        self.rng = np.random.default_rng(u.seed)
        self.w_level = _level(u.process_noise, n, "process_noise", names)
        self.du_level = _level(u.input_noise, m, "input_noise", list(system.input_names))
        self.v_level = _level(u.measurement_noise, n, "measurement_noise", names)
        drag = np.zeros(n)
        for name, c in dict(u.drag).items():
            if name not in names:
                raise UncertaintyError(f"drag names state {name!r}, which system "
                                       f"{system.name!r} does not have; its states are {names}")
            drag[names.index(name)] = float(c)
        for i, p in enumerate(u.pulses):
            if len(p.force) != n:
                raise UncertaintyError(f"pulses[{i}].force has {len(p.force)} entries; system "
                                       f"{system.name!r} has {n} states {names}")
        self.pulses = [(p.t_start, p.t_end, np.asarray(p.force, float)) for p in u.pulses]
        gain = float(u.input_gain)
        # Extra held inputs: d = [d_u (m), w + d(t) (n)].
        if system.linear is not None:
            from ..dynamics import exact_zoh

            A, B = (np.asarray(M, float) for M in system.linear)
            A_true = A - np.diag(drag)
            B_true = np.hstack([gain * B, B, np.eye(n)])
            self.Ad, self.Bd = exact_zoh(A_true, B_true, self.dt)
            self._F = None
        else:
            self.Ad = self.Bd = None
            x = ca.SX.sym("x", n)
            uu = ca.SX.sym("u", m)
            d = ca.SX.sym("d", m + n)

            def xdot(xs):
                g = system.g_casadi(xs)
                return (system.f_casadi(xs) + ca.mtimes(g, gain * uu + d[:m]) + d[m:]
                        - ca.DM(drag) * xs)

            h = self.dt / 4
            xk = x
            for _ in range(4):
                k1 = xdot(xk)
                k2 = xdot(xk + 0.5 * h * k1)
                k3 = xdot(xk + 0.5 * h * k2)
                k4 = xdot(xk + h * k3)
                xk = xk + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
            self._F = ca.Function("plant", [x, uu, d], [xk])

    def _process(self) -> np.ndarray:
        if not np.any(self.w_level):
            return np.zeros(self.n)
        if self.uncertainty.process_noise_kind == "uniform":
            return self.rng.uniform(-self.w_level, self.w_level)
        return self.rng.normal(0.0, 1.0, self.n) * self.w_level

    def disturbance(self, t: float) -> np.ndarray:
        """The deterministic profile d(t) (zeros outside every pulse)."""
        out = np.zeros(self.n)
        for t0, t1, force in self.pulses:
            if t0 <= t < t1:
                out = out + force
        return out

    def step(self, x: np.ndarray, u: np.ndarray, t: float) -> np.ndarray:
        """True next state from ``x`` under input ``u`` held on ``[t, t + dt)``."""
        du = (self.rng.normal(0.0, 1.0, self.m) * self.du_level if np.any(self.du_level)
              else np.zeros(self.m))
        w = self._process() + self.disturbance(t + 0.5 * self.dt)
        d = np.concatenate([du, w])
        if self.Ad is not None:
            return self.Ad @ x + self.Bd @ np.concatenate([u, d])
        return np.asarray(self._F(x, u, d)).reshape(self.n)

    def measure(self, x: np.ndarray) -> np.ndarray:
        """What the controller sees of the true state ``x``."""
        if not np.any(self.v_level):
            return x
        return x + self.rng.normal(0.0, 1.0, self.n) * self.v_level
