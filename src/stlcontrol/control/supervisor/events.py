"""The supervisor's structured decisions."""

from __future__ import annotations


class Event(str):
    """One supervisor decision: its readable text (what ``StepInfo.events`` and the results
    file's ``decisions`` carry, so it compares and serialises as a string) with what the
    figures need as attributes.

    ``kind``: ``"branch"`` (a choice pulled towards a branch), ``"choice"`` (a choice between
    tasks: a branch chosen, committed or failed; ``task`` is ``"choice <i>"``), ``"tour"`` (the
    next tied task picked by the shortest tour), ``"stall"`` (more starting guesses for a
    stalled task), ``"commit"`` (reach-and-stay committed: the dwell starts; ``end`` is when
    it ends), ``"visit"`` (a recurrence visit), ``"chain"`` (a recurrence chain complete),
    ``"release"`` (an Until's barrier released), ``"tangent_on"`` / ``"tangent_off"``,
    ``"route_on"`` / ``"route_off"`` (a detour route followed in place of the potential),
    ``"deepen"`` / ``"deepen_end"`` (a met task pulled on towards the margin, and why that
    ended),
    ``"geometry"`` (a best-point solve failed; its fallback is named), ``"lost"`` (an
    Eventually task's window closed unmet: the specification is violated). ``task``: the task the
    decision is about.
    """

    kind: str
    task: str
    end: float | None

    def __new__(cls, kind: str, task: str, text: str, end: float | None = None):
        self = super().__new__(cls, text)
        self.kind, self.task, self.end = kind, task, end
        return self

    def __reduce__(self):  # pickles with its attributes (str's own would drop them)
        return (Event, (self.kind, self.task, str(self), self.end))
