"""The mixed-integer (MILP) baseline: big-M encoding of STL solved with HiGHS.

Modules, in dependency order:

- :mod:`.affine` -- affine detection of predicate functions;
- :mod:`.rewrite` -- negation normal form with balls replaced by polygons (a pure rewrite);
- :mod:`.reach` -- the state box and interval reachable sets (big-M values);
- :mod:`.encode` -- the big-M builder (:func:`encode_milp`, :class:`MILPModel`);
- :mod:`.highs` -- the HiGHS glue with its incumbent / interrupt callback;
- :mod:`.controller` -- :func:`solve_milp` and :class:`MILPController`.

The objective, in phases (:func:`~.highs.solve_model`):

1. ``objective="robustness"`` maximises the margin ``r`` with which every predicate row
   holds, ``rho_min <= r <= rho_max``, plus ``input_weight * sum |u|``. ``"input"``
   minimises ``sum |u|`` with every predicate at ``rho_min``; ``"none"`` is feasibility.
2. After the robustness phase, unless ``then`` is set, a lexicographic second phase
   (``secondary``, default ``"path"``): the margin ``r_1`` it reached is kept as the bound
   ``r >= r_1 - tol``, ``tol = ROBUSTNESS_TOL * scale + mip_gap * |r_1|`` (``scale``: the
   widest position range of the state box), and the L1 path length of the position
   states is minimised, measured along each step's Bernstein control points
   (``between="hull"``) or samples (``between="samples"``), else between grid states
   (``secondary="input"``: ``sum |u|``): first with every binary fixed at its phase-1
   value (an LP), then with the binaries free, from the LP's plan, for at most as long as
   the robustness phase took. The robustness phase gets at most
   ``1 - SECONDARY_SHARE`` of the time limit. Without it, a margin that reaches
   ``rho_max`` is met by many plans, and the one returned may be arbitrarily long.
3. ``then="input"`` is the other order: the robustness phase stops at its first plan
   whose replay satisfies the spec, then ``sum |u|`` is minimised with every predicate
   kept at ``rho_min`` only.
"""

from ...errors import MILPEncodingError
from .affine import linear_form
from .controller import (
    NO_SOLUTION,
    MILPController,
    MILPControllerState,
    Replay,
    make_replay,
    solve_milp,
)
from .encode import OBJECTIVES, MILPModel, encode_milp
from .highs import Incumbent, MILPResult, solve_model
from .reach import default_state_bounds, reachable_boxes
from .rewrite import polygon_formula

__all__ = [
    "NO_SOLUTION",
    "OBJECTIVES",
    "Incumbent",
    "MILPController",
    "MILPControllerState",
    "MILPEncodingError",
    "MILPModel",
    "MILPResult",
    "Replay",
    "default_state_bounds",
    "encode_milp",
    "linear_form",
    "make_replay",
    "polygon_formula",
    "reachable_boxes",
    "solve_milp",
    "solve_model",
]
