"""Random problem instances: stlpy's benchmark families and three more, in random frames.

``generate(family, seed)`` returns a :class:`~stlcontrol.scenario.Scenario` built from
scenario TOML text (``instance(family, seed).toml``), so every instance can be saved and run
with ``stlcontrol run file.toml``. The same ``(family, seed)`` always gives the same text: a
:class:`numpy.random.Generator` is seeded from the pair (the layout and the transform draw
from two independent streams of it).

Seeds
-----
:data:`TUNING_SEEDS` (0 to 9 999) are for developing and tuning the controller.
:data:`HELD_OUT_SEEDS` (1 000 000 to 1 009 999) are for reporting and CI only: never tune
on them, or they stop measuring what the controller does on problems nobody tuned on.

How an instance is made
-----------------------
1. The family's layout is drawn in a base frame in metres (seconds for times). Every family
   keeps a workspace box (``G[0, T] workspace``) and, with the double integrator, a speed box
   (``G[0, T] speed_ok``); boxes are conjunctions of four half-planes with unit normals, so
   robustness is a length.
2. The deadline ``T`` (whole seconds) is ``slack * L / v_max + 2``, plus ``(stops + 1)
   v_max / u_max`` for the double integrator, where ``L`` is a straight-line path length
   (through the family's waypoints, times a detour factor), ``stops`` the number of regions to
   visit and ``slack`` drawn per instance (1.3-2.0 by family). This makes an instance
   plausibly feasible; the MILP baseline is the witness.
3. The layout is mapped by ``p -> s (R M p + t)``: ``R`` a rotation by an angle uniform in
   [0, 360) degrees, ``M`` the mirror image ``y -> -y`` with probability 1/2, ``t`` uniform in
   [-10, 10]^2 base metres, and the unit scale ``s = 10**k`` with ``k`` uniform in [-2, 2].
   Lengths, speeds and accelerations are multiplied by ``s`` (the input bound ``u_max``, the
   speed box, the MILP's ``rho_min`` and state box); times are unchanged. The speed box turns
   with the layout; the input box is the system's, ``|u_i| <= s u_max`` along the axes of the
   instance frame, so a rotated instance has the base input set turned by ``-angle`` relative
   to its layout (it contains the same disc of radius ``s u_max``).
4. Systems: the 2-D double integrator from rest, or (reach-avoid, multitarget, corridor,
   maze-lite, cluttered-start, with probability 1/4) the 2-D single integrator, whose input
   is the velocity. ``dt = 0.1`` s.

Families (base frame)
---------------------
reach-avoid
    stlpy ReachAvoid: a box obstacle (half sizes 0.7-1.5 m, centre in [4, 6]^2), the start
    3.5-4.5 m before it and a 1 m goal box 3-4 m beyond it (within 0.5 rad of the line);
    workspace [0, 10]^2, ``|u| <= 0.5``, ``|v| <= 1``; slack 1.4-1.8, detour 1.2.
multitarget
    stlpy RandomMultitarget: 1-2 obstacles 2 x 2 m, 3-5 groups of two 1 m targets (clear of
    the obstacles), uniform in the workspace [0, 10]^2; ``F (t_i1 | t_i2)`` per group;
    ``L`` the shortest tour through one target per group; slack 1.3-1.6, detour 1.15.
narrow-passage
    stlpy NarrowPassage: its four obstacles with every edge moved by up to 0.2 m, its two
    goals by up to 0.5 m, the start by up to 0.3 m; slack 1.6-2.0, detour 1.3.
either-or
    stlpy EitherOr: an obstacle about the middle, the start near one corner, the goal near the
    opposite one, two targets off the line (one on each side of the obstacle, or one on the
    goal's side); dwell 3-5 s in one target before ``T - dwell``; ``L`` through the nearer
    target, detour 1.2, slack 1.4-1.7, plus the dwell.
door-puzzle
    stlpy DoorPuzzle, 15 x 10 m: 1-3 key/door pairs (``!door_i U[0, T] key_i``), the goal at
    the end of the corridor behind the doors; the corridor's walls, the three inner walls,
    the keys (within their rooms) and the start moved by up to a few tenths of a metre;
    ``|v| <= 2``; ``L`` through the keys (best order) and the corridor's entrance; slack
    1.3-1.6; the MILP is given 60 s.
corridor
    An L-shaped corridor 0.9-2 m wide: a leg of 8-14 m, a right-angle bend, a leg of 4-9 m
    (the free space is the workspace minus one block); the goal at the far end.
maze-lite
    A 12 x 10 m room crossed by 2-3 walls 0.3-0.5 m thick, each leaving a gap of 1.5-2.5 m at
    alternating ends; from the west side to a goal on the east side; ``L`` through the gaps.
cluttered-start
    3-6 obstacles (turned boxes of 0.6-1.4 m, or discs of radius 0.3-0.7 m) 1-3 m from the
    start with gaps of at least 0.6 m; the goal 7-10 m away in a random direction.

The new families draw ``u_max`` in [0.4, 1] and ``v_max`` in [0.7, 1.5]; slack 1.3-1.6.

Boxes that the rotation turns are not listed in ``[[regions]]`` (the scenario format has no
polygon shape); they are in the spec, and ``Instance.shapes`` has their geometry.
"""

from __future__ import annotations

from ..scenario import Scenario
from .families import LAYOUTS, Layout
from .geometry import Box, Disc, Transform
from .instance import DT, FAMILIES, Instance, UnknownFamilyError, instance, random_transform

__all__ = ["DT", "FAMILIES", "HELD_OUT_SEEDS", "LAYOUTS", "TUNING_SEEDS", "Box", "Disc",
           "Instance", "Layout", "Transform", "UnknownFamilyError", "generate", "instance",
           "random_transform"]

#: Seeds to develop and tune on.
TUNING_SEEDS = range(0, 10_000)

#: Seeds for reporting and CI only (never tune on them).
HELD_OUT_SEEDS = range(1_000_000, 1_010_000)


def generate(family: str, seed: int) -> Scenario:
    """The scenario of instance ``(family, seed)`` (see the module docstring).

    Parameters
    ----------
    family : str
        One of :data:`FAMILIES`.
    seed : int
        A non-negative integer.

    Returns
    -------
    Scenario

    Raises
    ------
    UnknownFamilyError
        If ``family`` is not one of :data:`FAMILIES`.
    """
    return instance(family, seed).scenario
