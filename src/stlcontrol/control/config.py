"""Settings of the per-step program (:class:`ProgramConfig`), shared by both backends.

Every field means the same whichever backend solves the program: IPOPT (``solver =
"ipopt"``, the reference) or the SQP real-time iteration (``solver = "sqp"``). The defaults
chosen from the problem are in :mod:`~stlcontrol.control.defaults`; they do not depend on the
backend.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError, ControllerError
from .scales import ProblemScales

CBF_KINDS = ("hocbf", "dcbf", "none")
#: HOCBF row layouts: one row per relative degree on the composed b, or one row per term.
CBF_ROWS = ("composed", "per_term")
#: Solvers of the per-step program: IPOPT (the reference) or the SQP real-time-iteration
#: fast path of :mod:`stlcontrol.control.sqp`.
SOLVERS = ("ipopt", "sqp")

DEFAULT_IPOPT = {
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "print_time": False,
    "ipopt.max_iter": 200,
    "ipopt.tol": 1e-6,
    "ipopt.acceptable_tol": 1e-4,
    "ipopt.acceptable_iter": 5,
    "ipopt.warm_start_init_point": "yes",
    "ipopt.warm_start_bound_push": 1e-6,
    "ipopt.warm_start_mult_bound_push": 1e-6,
    "ipopt.mu_init": 1e-3,
    # Measured on `paper`: half the iterations of the monotone strategy after a warm start
    # (1.2 against 2.3 per step), the same trajectory.
    "ipopt.mu_strategy": "adaptive",
}


@dataclass(frozen=True)
class ProgramConfig:
    """Numbers of the per-step program (see the module docstring for their roles)."""

    horizon: int = 10
    step_dt: float | None = None  # None: the controller's control period dt
    cbf: str = "hocbf"
    K_F: float = 1.0
    K_v: float = 1.0
    eta1: float = 10.0
    eta2: float = 10.0
    Q: tuple[float, ...] = (1.0,)
    target: float = 1.0
    k1: float = 1.0
    k2: float = 1.0
    dcbf_rate: float = 0.3
    #: Fraction of the input's capacity to raise d2b/dt2 that a second-order HOCBF row's
    #: first class-K function assumes for braking (:meth:`StepProblem._alpha1`); 0 gives
    #: the linear ``k1 b`` (Xiao and Belta), which ignores the input bounds.
    brake: float = 0.8
    slack_penalty: float = 1.0e4
    #: HOCBF rows: one per relative degree on the composed b ("composed"), or one per
    #: barrier term ("per_term").
    cbf_rows: str = "composed"
    #: States whose predicted speed the motion cost K_v penalises; None: the system's
    #: ``position_names`` (all states when it has none).
    motion_states: tuple[str, ...] | None = None
    ipopt: dict = field(default_factory=dict)
    solver: str = "ipopt"
    sqp: dict = field(default_factory=dict)  # options of the SQP path (see control/sqp.py)
    #: Largest multiplier w of the potential the supervisor may set as a deadline nears
    #: (docs/method.md "Defaults"); 1 keeps the potential's weight fixed at K_F.
    pull_max: float = 4.0
    #: Margin the program aims for beyond the barrier margin where time allows: a soft
    #: term pulls every active barrier term towards h >= margin_goal (spec units), weighted
    #: by ``margin_weight * K_F / w`` so that it fades as the pull w grows near a deadline.
    #: 0 turns it off (the paper's program).
    margin_goal: float = 0.0
    margin_weight: float = 1.0
    #: The units every other number is read in (:mod:`~.scales`): None keeps the spec's own
    #: units (lengths in the spec's units, times in seconds, inputs as they are);
    #: :func:`~.defaults.default_config` sets the problem's derived scales.
    scales: ProblemScales | None = None

    def __post_init__(self):
        if self.scales is not None and not isinstance(self.scales, ProblemScales):
            raise ConfigError(f"scales must be a ProblemScales or None, got {self.scales!r}")
        if self.cbf not in CBF_KINDS:
            raise ConfigError(f"cbf must be one of {CBF_KINDS}, got {self.cbf!r}")
        if self.cbf_rows not in CBF_ROWS:
            raise ConfigError(f"cbf_rows must be one of {CBF_ROWS}, got {self.cbf_rows!r}")
        if self.solver not in SOLVERS:
            raise ConfigError(f"solver must be one of {SOLVERS}, got {self.solver!r}")
        sqp_options(self.sqp)  # checked whichever solver is chosen: a typo fails early
        if (isinstance(self.horizon, bool) or not isinstance(self.horizon, int | np.integer)
                or self.horizon < 1):
            raise ConfigError(f"horizon must be a positive integer, got {self.horizon!r}")
        if not (np.isfinite(self.K_v) and self.K_v >= 0):
            raise ConfigError(f"K_v must be a number >= 0, got {self.K_v!r}")
        for name in ("step_dt", "K_F", "k1", "k2", "slack_penalty"):
            v = getattr(self, name)
            if name == "step_dt" and v is None:
                continue
            if not (np.isfinite(v) and v > 0):
                raise ConfigError(f"{name} must be a positive number, got {v!r}")
        for name in ("eta1", "eta2"):
            # A switched-off term sits OFF = 1e4 above the others; eta * OFF must be large
            # for it to drop out of the smooth minimum (exp(-100) ~ 4e-44).
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0.01):
                raise ConfigError(f"{name} must be a number >= 0.01, got {v!r}")
        if not (np.isfinite(self.brake) and 0 <= self.brake < 1):
            raise ConfigError(f"brake must be a number in [0, 1), got {self.brake!r}")
        if not (np.isfinite(self.margin_goal) and self.margin_goal >= 0):
            raise ConfigError(f"margin_goal must be a number >= 0, got {self.margin_goal!r}")
        if not (np.isfinite(self.margin_weight) and self.margin_weight > 0):
            raise ConfigError(f"margin_weight must be a positive number, got"
                              f" {self.margin_weight!r}")
        if not (np.isfinite(self.pull_max) and self.pull_max >= 1):
            raise ConfigError(f"pull_max must be a number >= 1, got {self.pull_max!r}")
        if not np.isfinite(self.target):
            raise ConfigError(f"target must be a finite number, got {self.target!r}")
        q = np.atleast_1d(np.asarray(self.Q, dtype=float))
        if q.ndim != 1 or q.size < 1 or not np.all(np.isfinite(q)) or not np.all(q > 0):
            raise ConfigError(f"Q must be positive numbers (the diagonal of Q), got {self.Q!r}")
        if not (0 < self.dcbf_rate <= 1):
            raise ConfigError(f"dcbf_rate must lie in (0, 1], got {self.dcbf_rate!r}")
        if self.motion_states is not None:
            names = self.motion_states
            if isinstance(names, str) or not all(isinstance(n, str) for n in names):
                raise ConfigError(f"motion_states must be a list of state names, got {names!r}")
            object.__setattr__(self, "motion_states", tuple(names))


def motion_state_names(system, config: ProgramConfig) -> tuple[str, ...]:
    """The states of the motion cost: ``config.motion_states``, else the system's
    ``position_names``, else every state. An unknown name is a ControllerError."""
    names = config.motion_states
    if names is None:
        names = tuple(getattr(system, "position_names", ()) or ()) or tuple(system.state_names)
    unknown = [n for n in names if n not in system.state_names]
    if unknown:
        raise ControllerError(f"motion_states {list(unknown)} are not states of system"
                              f" {system.name!r}; its states are {list(system.state_names)}")
    return tuple(names)


DEFAULT_SQP = {
    # Up to 3 QPs per step (it stops earlier once the step is below tol): with 1, the
    # stlpy either-or scenario's reach-and-stay commitment was missed (rho -0.054) where IPOPT
    # met it; 3 meets it (0.026) and leaves paper's median well under 0.1 ms.
    "max_iter": 3,
    "max_iter_cold": 20,
    "tol": 1e-6,
    "qp_iter_limit": 1000,
    "hessian_regularization": 1e-6,
    "codegen": True,
}


def sqp_options(options: dict | None) -> dict:
    """The SQP options with defaults filled in, each checked (ControllerError names it)."""
    options = dict(options or {})
    unknown = sorted(set(options) - set(DEFAULT_SQP))
    if unknown:
        raise ControllerError(f"unknown sqp option(s) {unknown}; known: {sorted(DEFAULT_SQP)}")
    out = {**DEFAULT_SQP, **options}
    for key in ("max_iter", "max_iter_cold", "qp_iter_limit"):
        v = out[key]
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1:
            raise ControllerError(f"sqp option {key} must be a positive integer, got {v!r}")
    for key in ("tol", "hessian_regularization"):
        v = out[key]
        if isinstance(v, bool) or not isinstance(v, int | float) or not (
                np.isfinite(v) and v > 0):
            raise ControllerError(f"sqp option {key} must be a positive number, got {v!r}")
    if not (isinstance(out["codegen"], bool) or out["codegen"] == "wait"):
        raise ControllerError(f"sqp option codegen must be true, false or \"wait\", got "
                              f"{out['codegen']!r}")
    return out
