"""Team metrics: the least inter-agent distance at the samples and between them (exact for
double integrators under a piecewise-constant input), collisions, and every task's verdict.

Between samples k and k+1 a pair's relative position is ``r(s) = r0 + v0 s + a s^2 / 2`` (s
in [0, dt], a the relative input), so ``|r(s)|^2`` is a quartic whose minimum lies at an end
or at a real root of its derivative, the cubic ``r(s) . r'(s)``. The roots of a batch of
cubics are the eigenvalues of their companion matrices (one numpy call).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..stl.ast import TrueF
from ..stl.semantics import robustness


def pair_min_between(r0: np.ndarray, v0: np.ndarray, a: np.ndarray, dt: float
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Least ``|r0 + v0 s + a s^2 / 2|`` over s in [0, dt], and its s, for each row.

    Parameters
    ----------
    r0, v0, a : (K, dim) arrays
        Relative position, velocity and (constant) acceleration at the start of the step.
    dt : float

    Returns
    -------
    dist, s : (K,) arrays
    """
    r0, v0, a = (np.atleast_2d(np.asarray(z, dtype=float)) for z in (r0, v0, a))
    K = len(r0)
    c3 = 0.5 * np.einsum("ij,ij->i", a, a)
    c2 = 1.5 * np.einsum("ij,ij->i", v0, a)
    c1 = np.einsum("ij,ij->i", v0, v0) + np.einsum("ij,ij->i", r0, a)
    c0 = np.einsum("ij,ij->i", r0, v0)
    cand = [np.zeros(K), np.full(K, dt)]
    scale = np.abs(c1) * dt + np.abs(c2) * dt * dt + np.abs(c0) + 1e-300
    cubic = c3 * dt ** 3 > 1e-12 * scale
    if cubic.any():
        k = np.flatnonzero(cubic)
        M = np.zeros((len(k), 3, 3))
        M[:, 0, 0] = -c2[k] / c3[k]
        M[:, 0, 1] = -c1[k] / c3[k]
        M[:, 0, 2] = -c0[k] / c3[k]
        M[:, 1, 0] = 1.0
        M[:, 2, 1] = 1.0
        roots = np.linalg.eigvals(M).real  # real parts of complex roots are harmless extras
        for col in range(3):
            s = np.zeros(K)
            s[k] = roots[:, col]
            cand.append(s)
    lin = ~cubic
    if lin.any():  # a ~ 0: the quadratic |r0 + v0 s|^2 (plus the small a) has s* = -c0/c1
        s = np.zeros(K)
        ok = lin & (np.abs(c1) > 0)
        s[ok] = -c0[ok] / c1[ok]
        cand.append(s)
    S = np.clip(np.column_stack(cand), 0.0, dt)
    R = r0[:, None, :] + v0[:, None, :] * S[..., None] + 0.5 * a[:, None, :] * S[..., None] ** 2
    D = np.linalg.norm(R, axis=2)
    best = np.argmin(D, axis=1)
    rows = np.arange(K)
    return D[rows, best], S[rows, best]


@dataclass(frozen=True)
class Separation:
    """The least inter-agent distance and the collisions of a run.

    Attributes
    ----------
    min_samples : float
        Least distance between two agents at the samples.
    min_between : float
        Least distance over the whole run (samples and between them, exact).
    time, pair : float, tuple of str
        When (seconds) and between whom ``min_between`` occurred.
    collision_steps : int
        (pair, step) intervals in which a pair came closer than the separation d.
    collision_pairs : int
        Distinct pairs that did.
    collisions_at_samples : int
        (pair, sample) with distance below d.
    """

    min_samples: float
    min_between: float
    time: float
    pair: tuple[str, str]
    collision_steps: int
    collision_pairs: int
    collisions_at_samples: int


def separation(names, P: np.ndarray, V: np.ndarray, U: np.ndarray, dt: float, d: float
               ) -> Separation:
    """The :class:`Separation` of positions P (K+1, N, dim), velocities V and inputs U
    (K, N, dim; the accelerations of double integrators, held over each step)."""
    K1, N = P.shape[:2]
    if N < 2:
        return Separation(np.inf, np.inf, 0.0, ("", ""), 0, 0, 0)
    min_s = np.inf
    at_samples = 0
    for k in range(K1):
        tree = cKDTree(P[k])
        dd, _ = tree.query(P[k], k=2)
        min_s = min(min_s, float(dd[:, 1].min()))
        if d > 0:
            at_samples += len(tree.query_pairs(d * (1 - 1e-9), output_type="ndarray"))
    # The step minima include both ends (s = 0 and s = dt): every sample is covered.
    best = (np.inf, 0.0, (0, 1))
    steps = 0
    hit_pairs: set = set()
    ref = max(d, min_s)
    for k in range(K1 - 1):
        vmax = float(np.max(np.linalg.norm(V[k], axis=1)))
        amax = float(np.max(np.linalg.norm(U[k], axis=1)))
        reach = 2 * vmax * dt + amax * dt * dt
        pairs = cKDTree(P[k]).query_pairs(ref + reach, output_type="ndarray")
        if not len(pairs):
            continue
        i, j = pairs[:, 0], pairs[:, 1]
        dist, s = pair_min_between(P[k, i] - P[k, j], V[k, i] - V[k, j], U[k, i] - U[k, j], dt)
        m = int(np.argmin(dist))
        if dist[m] < best[0]:
            best = (float(dist[m]), k * dt + float(s[m]), (int(i[m]), int(j[m])))
        if d > 0:
            hit = dist < d * (1 - 1e-9)
            steps += int(hit.sum())
            hit_pairs.update(zip(i[hit].tolist(), j[hit].tolist(), strict=True))
    a, b = best[2]
    return Separation(min_s, best[0], best[1], (names[a], names[b]), steps, len(hit_pairs),
                      at_samples)


def team_tasks(scen):
    """Every task of ``scen`` in the order of :func:`verdicts`: ``(label, agent, formula,
    i)`` with ``i`` the index of the agent whose own trace the formula reads (its own
    formula), or None for a formula over the team's qualified trace (a pair task, a cover
    point, ``spec.text``). Agents without a formula of their own are left out."""
    for i, agent in enumerate(scen.team.agents):
        phi = scen.agent_specs[agent.name]
        if not isinstance(phi, TrueF):  # no task of its own (only pair or cover tasks)
            yield f"agent {agent.name}", agent.name, phi, i
    for p in scen.pair_tasks:
        yield f"pair ({p.a}, {p.b})", f"{p.a},{p.b}", p.formula, None
    for c in scen.cover_tasks:
        yield f"point {c.k}", "", c.formula, None
    if scen.extra is not None:
        yield "spec.text", "", scen.extra, None


def task_trace(scen, states: np.ndarray, i: int | None) -> dict[str, np.ndarray]:
    """The trace a task reads: agent ``i``'s own signals, or (None) the team's qualified
    trace."""
    if i is None:
        return scen.team.trace(states)
    agent = scen.team.agents[i]
    return {s: states[:, i, j] for j, s in enumerate(agent.system.state_names)}


def verdicts(scen, states: np.ndarray, dt: float) -> list[dict]:
    """Every task's robustness at time 0 and verdict: each agent's own formula (on its own
    trace), each pair task, each cover point, and ``spec.text``."""
    out = []
    full: dict[str, np.ndarray] = {}  # the team's qualified trace, built when first read
    for label, who, phi, i in team_tasks(scen):
        if i is None and not full:
            full = task_trace(scen, states, None)
        trace = full if i is None else task_trace(scen, states, i)
        rho = float(robustness(phi, trace, dt)[0])
        out.append({"task": label, "agent": who, "robustness": rho,
                    "satisfied": bool(rho >= 0)})
    return out


def separation_sampled(names, X: np.ndarray, U: np.ndarray, dt: float, d: float, step,
                       sub: int = 20) -> Separation:
    """The :class:`Separation` of a team whose motion within a step is not quadratic
    (unicycles): each step's candidate pairs are evaluated at ``sub`` sub-steps of the exact
    motion ``step(x, u, s)`` (positions the first two states). Between the sub-steps it is
    a sampled value: within ``v_max dt / sub`` of the true minimum."""
    K1, N = X.shape[:2]
    if N < 2:
        return Separation(np.inf, np.inf, 0.0, ("", ""), 0, 0, 0)
    P = X[:, :, :2]
    min_s, at_samples = np.inf, 0
    for k in range(K1):
        tree = cKDTree(P[k])
        dd, _ = tree.query(P[k], k=2)
        min_s = min(min_s, float(dd[:, 1].min()))
        if d > 0:
            at_samples += len(tree.query_pairs(d * (1 - 1e-9), output_type="ndarray"))
    ref = max(d, min_s)
    s = np.linspace(0.0, dt, sub + 1)
    best = (np.inf, 0.0, (0, 1))
    steps = 0
    hit_pairs: set[tuple[int, int]] = set()
    vmax = float(np.max(np.abs(U[..., 0]), initial=0.0))
    for k in range(K1 - 1):
        pairs = cKDTree(P[k]).query_pairs(ref + 2 * vmax * dt, output_type="ndarray")
        if not len(pairs):
            continue
        i, j = pairs[:, 0], pairs[:, 1]
        Xi = step(X[k, i][:, None, :], U[k, i][:, None, :], s[None, :])   # (pairs, sub+1, 3)
        Xj = step(X[k, j][:, None, :], U[k, j][:, None, :], s[None, :])
        D = np.linalg.norm(Xi[..., :2] - Xj[..., :2], axis=2)
        m = D.min(axis=1)
        a = int(np.argmin(m))
        if m[a] < best[0]:
            best = (float(m[a]), k * dt + float(s[int(np.argmin(D[a]))]), (int(i[a]), int(j[a])))
        if d > 0:
            hit = m < d * (1 - 1e-9)
            steps += int(hit.sum())
            hit_pairs.update(zip(i[hit].tolist(), j[hit].tolist(), strict=True))
    a, b = best[2]
    return Separation(min_s, best[0], best[1], (names[a], names[b]), steps, len(hit_pairs),
                      at_samples)
