"""Online (runtime) monitoring of STL formulas: :class:`Monitor`.

``Monitor(phi, dt, bounds)`` reads a trace sample by sample (or chunk by chunk) and after
every sample reports a :class:`Verdict`:

* ``lower``, ``upper``: an interval that contains the robustness of ``phi`` at time 0 for
  every continuation of the samples seen so far whose unseen samples lie within the declared
  ``bounds`` (interval semantics, Deshmukh et al. 2017; see :mod:`.interval`). It shrinks as
  samples arrive and is the exact value once the formula's horizon has been read;
* ``delayed``: the exact robustness at ``time - horizon``, computed in streaming form
  (:mod:`.stream`: Lemire's wedge for ``F`` / ``G``, a two-stack queue for ``U``), equal to
  :func:`~stlcontrol.stl.semantics.robustness` of the whole trace at that time;
* ``verdict``: ``"satisfied"`` when ``lower > 0``, ``"violated"`` when ``upper < 0``,
  ``"open"`` otherwise; at the horizon the Boolean semantics decides (also ``rho == 0``).

The reference page is ``docs/monitor.md``.
"""

from .core import OPEN, SATISFIED, VERDICTS, VIOLATED, Monitor, Verdict, Verdicts

__all__ = ["OPEN", "SATISFIED", "VERDICTS", "VIOLATED", "Monitor", "Verdict", "Verdicts"]
