"""The mixed-integer (MILP) baseline: big-M encoding of STL solved with HiGHS.

Modules, in dependency order:

- :mod:`.affine` -- affine detection of predicate functions;
- :mod:`.rewrite` -- negation normal form with balls replaced by polygons (a pure rewrite);
- :mod:`.reach` -- the state box and interval reachable sets (big-M values);
- :mod:`.encode` -- the big-M builder (:func:`encode_milp`, :class:`MILPModel`);
- :mod:`.highs` -- the HiGHS glue with its incumbent / interrupt callback;
- :mod:`.controller` -- :func:`solve_milp` and :class:`MILPController`.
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
