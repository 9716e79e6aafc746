"""Reachability bounds: the state box, interval reachable sets on the grid and between it.

The bounds give every big-M its value (the exact worst case of a predicate over the box at
that time) and fix predicates that cannot change yet (an obstacle out of reach).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ...errors import MILPEncodingError

__all__ = ["default_state_bounds", "interval_image", "reachable_boxes", "sample_boxes",
           "state_box"]


def interval_image(M: np.ndarray, lo: np.ndarray, hi: np.ndarray):
    """Bounds of ``M v`` for ``lo <= v <= hi`` (infinite bounds allowed; ``0 * inf = 0``)."""
    with np.errstate(invalid="ignore"):
        lo_t = np.where(M > 0, M * lo, np.where(M < 0, M * hi, 0.0))
        hi_t = np.where(M > 0, M * hi, np.where(M < 0, M * lo, 0.0))
    return lo_t.sum(axis=1), hi_t.sum(axis=1)


def reachable_boxes(Ad, Bd, u_min, u_max, x_known: np.ndarray, box: np.ndarray,
                    K_plan: int) -> np.ndarray:
    """Per-time state bounds: the known states, then interval reachability within the box.

    ``x_{k+1} = Ad x_k + Bd u_k`` is bounded by interval arithmetic from the bounds of
    ``x_k`` and the input box, and intersected with the state box (which the MILP enforces),
    so the bounds are valid for every feasible trajectory. They tighten big-M early in the
    horizon and fix predicates that cannot change yet.

    Parameters
    ----------
    Ad, Bd : numpy.ndarray
        Discrete-time dynamics.
    u_min, u_max : sequence of float
    x_known : numpy.ndarray, shape (k0 + 1, n)
    box : numpy.ndarray, shape (n, 2)
    K_plan : int

    Returns
    -------
    numpy.ndarray, shape (K_plan + 1, n, 2)
    """
    k0 = x_known.shape[0] - 1
    n = box.shape[0]
    out = np.empty((K_plan + 1, n, 2))
    out[: k0 + 1, :, 0] = x_known[: K_plan + 1]
    out[: k0 + 1, :, 1] = x_known[: K_plan + 1]
    ulo, uhi = interval_image(np.asarray(Bd, float), np.asarray(u_min, float),
                               np.asarray(u_max, float))
    for k in range(k0, K_plan):
        lo, hi = interval_image(np.asarray(Ad, float), out[k, :, 0], out[k, :, 1])
        lo, hi = np.maximum(lo + ulo, box[:, 0]), np.minimum(hi + uhi, box[:, 1])
        empty = ~(lo <= hi)  # nothing reachable in the box: keep the box, the MILP is infeasible
        lo[empty], hi[empty] = box[empty, 0], box[empty, 1]
        out[k + 1, :, 0], out[k + 1, :, 1] = lo, hi
    return out


def default_state_bounds(system) -> np.ndarray:
    """The default state box: ``|position| <= 100`` and ``|other state| <= 10``.

    Parameters
    ----------
    system : ControlAffineSystem

    Returns
    -------
    numpy.ndarray, shape (n, 2)
        Rows ``(lower, upper)`` in the order of ``system.state_names``.
    """
    pos = set(getattr(system, "position_names", ()) or ())
    out = np.empty((system.n, 2))
    for i, name in enumerate(system.state_names):
        r = 100.0 if name in pos else 10.0
        out[i] = (-r, r)
    return out


def state_box(system, state_bounds) -> np.ndarray:
    """The state box of ``state_bounds`` (see :func:`~.encode.encode_milp`) as an (n, 2) array.

    Raises
    ------
    MILPEncodingError
        On an unknown state name, a bad shape or lower > upper.
    """
    box = default_state_bounds(system)
    if state_bounds is None:
        return box
    if isinstance(state_bounds, Mapping):
        for name, value in state_bounds.items():
            if name not in system.state_names:
                raise MILPEncodingError(
                    f"state_bounds names unknown state {name!r}; states:"
                    f" {', '.join(system.state_names)}"
                )
            i = system.state_names.index(name)
            if isinstance(value, int | float):
                box[i] = (-abs(float(value)), abs(float(value)))
            else:
                lo, hi = value
                box[i] = (float(lo), float(hi))
    else:
        arr = np.asarray(state_bounds, dtype=float)
        if arr.ndim == 0:
            box[:] = (-abs(float(arr)), abs(float(arr)))
        elif arr.shape == (2,):
            box[:] = arr
        elif arr.shape == (system.n, 2):
            box = arr.copy()
        else:
            raise MILPEncodingError(
                "state_bounds must be None, a number, a (lower, upper) pair, an (n, 2) array or"
                f" a mapping state -> (lower, upper); got shape {arr.shape}"
            )
    if np.any(np.isnan(box)) or np.any(box[:, 0] > box[:, 1]):
        raise MILPEncodingError(f"state_bounds need lower <= upper, got {box.tolist()}")
    return box



def sample_boxes(phis: np.ndarray, gammas: np.ndarray, u_min, u_max,
                 boxes: np.ndarray) -> np.ndarray:
    """Bounds of the states at the samples strictly between grid points.

    The state ``x(t_k + s_i) = Phi_i x_k + Gamma_i u_k`` (exact ZOH over ``s_i``) is bounded
    by interval arithmetic from the grid box at ``k`` and the input box. These boxes are not
    imposed as constraints; they only size big-M and fix constant predicates.

    Parameters
    ----------
    phis, gammas : numpy.ndarray, shapes (r, n, n) and (r, n, m)
        ZOH matrices of the sample offsets ``s_1 < ... < s_r`` inside one grid step.
    u_min, u_max : sequence of float
    boxes : numpy.ndarray, shape (K_plan + 1, n, 2)
        Grid boxes (:func:`reachable_boxes`).

    Returns
    -------
    numpy.ndarray, shape (K_plan, r, n, 2)
        Entry ``[k, i]`` bounds the state at ``t_k + s_i``.
    """
    n_k = boxes.shape[0] - 1
    r, n = phis.shape[0], phis.shape[1]
    out = np.empty((max(n_k, 0), r, n, 2))
    u_lo, u_hi = np.asarray(u_min, float), np.asarray(u_max, float)
    for i in range(r):
        ulo, uhi = interval_image(gammas[i], u_lo, u_hi)
        for k in range(n_k):
            lo, hi = interval_image(phis[i], boxes[k, :, 0], boxes[k, :, 1])
            out[k, i, :, 0], out[k, i, :, 1] = lo + ulo, hi + uhi
    return out
