"""A control method is a value: which tasks go to the objective, which to barrier rows.

Every NLP method of the comparison runs the same machinery (one
:class:`~stlcontrol.control.controller.StepController`, one
:class:`~stlcontrol.control.program.StepProgram` per step, one
:class:`~stlcontrol.control.supervisor.Supervisor`). What differs is only this description:

* :data:`DECOMPOSITION` (the paper's method, Section III): Eventually tasks in the objective
  (potential field), Always tasks as time-varying CBF rows.
* :data:`CBF_ONLY` (the paper's Approach 1, after Lindemann and Dimarogonas 2019): every task
  is a barrier; an Eventually task's gamma ramps up to its margin inside its window
  (:class:`EventuallyRamp`), the objective has no potential.
* :data:`ROBUSTNESS` (the paper's Approach 2, after Haghighi et al. 2019): every task in the
  objective (the smooth minimum of all active conjuncts), no barrier rows, by definition.

By default the three run with the same program settings (Q, K_v, horizon, step_dt, CBF gains,
slack penalty). ``overrides`` changes settings as part of a method's definition; the only
shipped use is the paper's pure forms (:data:`DECOMPOSITION_PURE`, :data:`CBF_ONLY_PURE`,
:data:`ROBUSTNESS_PURE`), which drop the motion cost (K_v = 0) that the paper does not have.
They form the comparison preset ``paper-pure`` (:data:`PRESETS`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from typing import Any

from ..errors import ControllerError
from .gamma import Ramp
from .program import ProgramConfig

TASK_KINDS = ("eventually", "always")

#: Keys of a scenario's ``[methods.<name>]`` table that set one of the method's own rules
#: (not a program setting); only for methods that put Eventually tasks in barrier rows.
RULE_KEYS = ("deadline_fraction",)


@dataclass(frozen=True)
class EventuallyRamp:
    """How the gamma ramp of an Eventually task ``F[a, b] psi`` in barrier rows is made.

    When the task becomes active at t_on (the supervisor's earliest-deadline rule), gamma
    ramps from ``min(h(x), margin) - relax`` to ``margin`` at
    ``t* = a + deadline_fraction (b - a)``, at least ``min_ramp`` after t_on and at most b.
    Reaching ``margin`` by t* forces the region to be entered inside the window; the term
    leaves once the task is met or no longer pursued.

    The default 0 asks for the region by the window's opening (or ``min_ramp`` after t_on
    if that is later): as early as the window allows, which is what a CBF designer wanting
    the task met would ask for, and CBF-only's best showing (docs/method.md, "Baselines";
    tests/test_comparison.py). A scenario sets
    it per method: ``[methods.cbf_only] deadline_fraction = 0.5``.
    """

    deadline_fraction: float = 0.0

    def __post_init__(self):
        if (isinstance(self.deadline_fraction, bool)
                or not isinstance(self.deadline_fraction, int | float)
                or not 0.0 <= self.deadline_fraction <= 1.0):
            raise ControllerError("EventuallyRamp.deadline_fraction must lie in [0, 1], got"
                                  f" {self.deadline_fraction!r}")

    def ramp(self, h: float, t_on: float, task, design) -> Ramp:
        """The ramp for one predicate with value ``h`` at switch-on time ``t_on``."""
        t_star = task.a + self.deadline_fraction * (task.b - task.a)
        t_star = min(max(t_star, t_on + design.min_ramp), task.b)
        return Ramp(min(h, design.margin) - design.relax, design.margin, t_on,
                    max(t_star, t_on))


@dataclass(frozen=True)
class Method:
    """One NLP control method.

    Attributes
    ----------
    name : str
        The method's name in tables and results (``decomposition``, ``cbf_only_pure``, ...).
    objective_kinds : tuple of str
        Task kinds ("eventually", "always") whose conjunctions enter the potential field.
    barrier_kinds : tuple of str
        Task kinds enforced by time-varying CBF rows.
    eventually_ramp : EventuallyRamp or None
        How an Eventually task in barrier rows gets its gamma ramp (required when
        "eventually" is in ``barrier_kinds``).
    overrides : mapping
        Program settings (:class:`~stlcontrol.control.program.ProgramConfig` field names)
        that are part of the method's definition; applied over the shared settings.
    family : str
        The method this one is a form of (``cbf_only`` for ``cbf_only_pure``). A scenario's
        ``[methods.<family>]`` table applies to every form, then ``[methods.<name>]`` over
        it, then the method's own ``overrides``.
    summary : str
        One line for tables and docs.
    """

    name: str
    objective_kinds: tuple[str, ...]
    barrier_kinds: tuple[str, ...]
    eventually_ramp: EventuallyRamp | None = None
    overrides: Mapping[str, Any] = field(default_factory=dict)
    family: str = ""
    summary: str = ""

    def __post_init__(self):
        for attr in ("objective_kinds", "barrier_kinds"):
            kinds = tuple(getattr(self, attr))
            bad = [k for k in kinds if k not in TASK_KINDS]
            if bad:
                raise ControllerError(f"method {self.name!r}: {attr} has unknown task kinds"
                                      f" {bad}; use {TASK_KINDS}")
            object.__setattr__(self, attr, kinds)
        both = set(self.objective_kinds) & set(self.barrier_kinds)
        if both:
            raise ControllerError(f"method {self.name!r}: task kinds {sorted(both)} are in"
                                  " both the objective and the barrier rows")
        if "eventually" in self.barrier_kinds and self.eventually_ramp is None:
            raise ControllerError(f"method {self.name!r} puts Eventually tasks in barrier rows"
                                  " and needs an eventually_ramp rule")
        known = {f.name for f in fields(ProgramConfig)}
        bad = sorted(set(self.overrides) - known)
        if bad:
            raise ControllerError(f"method {self.name!r}: overrides {bad} are not program"
                                  f" settings; known: {', '.join(sorted(known))}")
        object.__setattr__(self, "overrides", dict(self.overrides))
        if not self.family:
            object.__setattr__(self, "family", self.name)

    def __hash__(self) -> int:
        return hash((self.name, self.objective_kinds, self.barrier_kinds, self.eventually_ramp,
                     tuple(sorted(self.overrides.items())), self.family))

    def apply(self, config):
        """``config`` with this method's own setting overrides applied."""
        return replace(config, **self.overrides) if self.overrides else config

    def assignment(self) -> dict:
        """The task assignment as settings (for the comparison's settings list)."""
        out: dict[str, Any] = {"objective": list(self.objective_kinds),
                               "barrier": list(self.barrier_kinds)}
        if self.eventually_ramp is not None and "eventually" in self.barrier_kinds:
            out["deadline_fraction"] = self.eventually_ramp.deadline_fraction
        return out

    def rule_keys(self) -> tuple[str, ...]:
        """The :data:`RULE_KEYS` this method has (``deadline_fraction`` needs an Eventually
        ramp)."""
        return RULE_KEYS if "eventually" in self.barrier_kinds else ()

    def with_rules(self, **rules) -> Method:
        """This method with its own rules set (``deadline_fraction=0.5``); same name.

        Raises
        ------
        ControllerError
            For a rule the method does not have (the message lists the ones it has).
        """
        bad = sorted(set(rules) - set(self.rule_keys()))
        if bad:
            have = ", ".join(self.rule_keys()) or "none"
            raise ControllerError(f"method {self.name!r} has no rule {bad}; its rules: {have}")
        if "deadline_fraction" in rules:
            return replace(self, eventually_ramp=EventuallyRamp(rules["deadline_fraction"]))
        return self

    def pure(self) -> Method:
        """The paper's form of this method: no motion cost (K_v = 0)."""
        return replace(self, name=f"{self.name}_pure", overrides={**self.overrides, "K_v": 0.0},
                       family=self.family,
                       summary=f"{self.summary} (paper's pure form: K_v = 0)")


DECOMPOSITION = Method(
    "decomposition", objective_kinds=("eventually",), barrier_kinds=("always",),
    summary="Eventually tasks in the potential field, Always tasks as CBF rows (the paper)")

CBF_ONLY = Method(
    "cbf_only", objective_kinds=(), barrier_kinds=("eventually", "always"),
    eventually_ramp=EventuallyRamp(),
    summary="every task as a time-varying CBF row, no potential (Approach 1)")

ROBUSTNESS = Method(
    "robustness", objective_kinds=("eventually", "always"), barrier_kinds=(),
    summary="smooth robustness of every task in the objective, no CBF rows (Approach 2)")

DECOMPOSITION_PURE = DECOMPOSITION.pure()
CBF_ONLY_PURE = CBF_ONLY.pure()
ROBUSTNESS_PURE = ROBUSTNESS.pure()

#: Every named method value, by name.
NLP_METHODS: dict[str, Method] = {m.name: m for m in (
    DECOMPOSITION, CBF_ONLY, ROBUSTNESS, DECOMPOSITION_PURE, CBF_ONLY_PURE, ROBUSTNESS_PURE)}

#: Comparison presets: the method value each method name runs as. ``shared`` is the default
#: (every method with the shared settings); ``paper-pure`` runs the paper's pure forms.
PRESETS: dict[str, dict[str, Method]] = {
    "shared": {m.name: m for m in (DECOMPOSITION, CBF_ONLY, ROBUSTNESS)},
    "paper-pure": {m.family: m for m in (DECOMPOSITION_PURE, CBF_ONLY_PURE, ROBUSTNESS_PURE)},
}


def method_value(method: str | Method, preset: str = "shared") -> Method:
    """The :class:`Method` for a name (``decomposition``, ``cbf_only_pure``, ...) or a value.

    A family name (``cbf_only``) is looked up in ``preset`` first, so ``paper-pure`` turns
    ``cbf_only`` into ``cbf_only_pure``.
    """
    if isinstance(method, Method):
        return method
    if preset not in PRESETS:
        raise ControllerError(f"unknown preset {preset!r}; known presets:"
                              f" {', '.join(PRESETS)}")
    if method in PRESETS[preset]:
        return PRESETS[preset][method]
    if method in NLP_METHODS:
        return NLP_METHODS[method]
    raise ControllerError(f"unknown NLP method {method!r}; known methods:"
                          f" {', '.join(NLP_METHODS)}")
