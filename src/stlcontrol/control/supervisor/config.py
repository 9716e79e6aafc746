"""Every threshold of the supervisor, in one validated frozen dataclass.

:class:`SupervisorConfig` holds the numbers the run-time rules compare against; each rule
reads only its own fields. The numbers are in the problem's scales
(:mod:`stlcontrol.control.scales`): robustness and barrier values in units of the length
scale ``l`` (the controller measures every term in it), times in units of the time scale
``tau``; :meth:`SupervisorConfig.in_seconds` converts the times for the rules, which compare
with the clock (docs/supervisor.md, "Configuration"). With unit scales every number is in
the spec's own units.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace

from ...errors import ConfigError

#: Tolerance on times: task windows are compared with sample times built by multiplication
#: (``k * dt``), which are off by a few ulps. The one definition; rules read
#: :attr:`SupervisorConfig.time_tol`, whose default this is.
TIME_TOL = 1e-9

#: The values of :attr:`SupervisorConfig.guidance`.
GUIDANCE = ("geodesic", "none")


@dataclass(frozen=True)
class SupervisorConfig:
    """The supervisor's thresholds (docs/supervisor.md lists their meaning and use).

    Attributes
    ----------
    tangent_on : float
        Deadlock rule: the tangential term switches on when the composed barrier value
        falls below this.
    tangent_hysteresis : float
        ... and switches off (its side forgotten) above ``tangent_on + tangent_hysteresis``.
    tangent_weight : float
        Weight of the tangential term relative to the potential (0 turns it off).
    head_on_tie : float
        The side of a new tangential term: counter-clockwise when the pull's component
        along it (cosine) is at least this, else clockwise; the small negative value makes
        a head-on approach turn counter-clockwise.
    stall_window : float
        Stall rule: the window (in units of tau) over which the pursued task's progress is
        measured, and the shortest time between two restarts.
    stall_gain : float
        Stalled when the pursued task's robustness rose by less than this over the window.
    commit_margin : float
        Dwell rule: a reach-and-stay branch is committed when its composed barrier value
        reaches this inside the window.
    stay_margin : float
        gamma of the stay barrier during a committed dwell (below ``commit_margin``).
    choice_margin : float
        Choice rule: an uncommitted branch is replaced only by one whose value (robustness
        per unit of time left, in l per tau) is larger by this.
    pull_slack : float
        Pull rule: the potential grows once less than this many times the full-speed travel
        time is left before the pursued task's deadline.
    time_tol : float
        Tolerance on times (see :data:`TIME_TOL`).
    guidance : str
        ``"geodesic"``: the side of a new tangential term is the one the geodesic route to
        the pursued task leads along (:mod:`stlcontrol.control.guide`), the tie rule only
        where the route gives none; ``"none"``: the local rule alone (the paper's form).
    guide_lookahead : float
        How far along the route (in units of l) the side is read: the direction from the
        position to the route's point this far on.
    guide_weight : float
        Weight of the route term relative to the potential (it replaces the tangential
        term where the route is a detour), times the robustness deficit like that term's.

    Raises
    ------
    ConfigError
        A field that is not a finite number in its range; the message names it and its value.
    """

    tangent_on: float = 4.0
    tangent_hysteresis: float = 1.0
    tangent_weight: float = 0.5
    head_on_tie: float = -0.05
    stall_window: float = 2.0
    stall_gain: float = 0.15
    commit_margin: float = 0.15
    stay_margin: float = 0.1
    choice_margin: float = 0.15
    pull_slack: float = 2.0
    time_tol: float = TIME_TOL
    guidance: str = "geodesic"
    guide_lookahead: float = 3.0
    guide_weight: float = 1.5

    def __post_init__(self):
        rules = {
            "tangent_on": (lambda v: True, "a finite number"),
            "tangent_hysteresis": (lambda v: v >= 0, "a number >= 0"),
            "tangent_weight": (lambda v: v >= 0, "a number >= 0"),
            "head_on_tie": (lambda v: -1 <= v <= 1, "a number in [-1, 1] (a cosine)"),
            "stall_window": (lambda v: v > 0, "a positive number"),
            "stall_gain": (lambda v: v >= 0, "a number >= 0"),
            "commit_margin": (lambda v: v >= 0, "a number >= 0"),
            "stay_margin": (lambda v: v >= 0, "a number >= 0"),
            "choice_margin": (lambda v: v >= 0, "a number >= 0"),
            "pull_slack": (lambda v: v > 0, "a positive number"),
            "time_tol": (lambda v: 0 < v < 1e-3, "a positive number below 1e-3 s"),
            "guide_lookahead": (lambda v: v > 0, "a positive number"),
            "guide_weight": (lambda v: v >= 0, "a number >= 0"),

        }
        if self.guidance not in GUIDANCE:
            raise ConfigError(f"SupervisorConfig.guidance must be one of {list(GUIDANCE)},"
                              f" got {self.guidance!r}")
        for f in fields(self):
            if f.name == "guidance":
                continue
            value = getattr(self, f.name)
            ok, what = rules[f.name]
            if (isinstance(value, bool) or not isinstance(value, int | float)
                    or not math.isfinite(value) or not ok(value)):
                raise ConfigError(f"SupervisorConfig.{f.name} must be {what}, got {value!r}")

    #: Fields measured in units of time (multiplied by tau) and per unit of time (divided).
    TIME_FIELDS = ("stall_window",)
    RATE_FIELDS = ("choice_margin",)

    def in_seconds(self, tau: float) -> SupervisorConfig:
        """The copy the rules read: times in seconds for a time scale of ``tau`` seconds."""
        if tau == 1.0:
            return self
        changes = {k: getattr(self, k) * tau for k in self.TIME_FIELDS}
        changes.update({k: getattr(self, k) / tau for k in self.RATE_FIELDS})
        return replace(self, **changes)

    def to_dict(self) -> dict:
        """The fields as a plain dict (what the controller's ``settings`` record)."""
        return {k: v if isinstance(v, str) else float(v) for k, v in asdict(self).items()}
