"""The least inter-agent distance between samples (stlcontrol.team.metrics): against a
brute-force reference sampled finely, and collisions that no sample sees."""

from __future__ import annotations

import numpy as np
import pytest

from stlcontrol.team.metrics import pair_min_between, separation


def _brute(r0, v0, a, dt, n=20001):
    s = np.linspace(0.0, dt, n)
    R = r0[None] + v0[None] * s[:, None] + 0.5 * a[None] * s[:, None] ** 2
    return np.linalg.norm(R, axis=1).min()


@pytest.mark.parametrize("seed", range(5))
def test_exact_minimum_matches_fine_sampling(seed):
    rng = np.random.default_rng(seed)
    K, dt = 300, 0.4
    r0 = rng.normal(size=(K, 2))
    v0 = rng.normal(size=(K, 2)) * 3
    a = rng.normal(size=(K, 2)) * 2
    a[:20] = 0.0                      # no relative input: a quadratic
    a[20:30] *= 1e-9                  # almost none
    v0[30:40] = 0.0                   # from rest
    dist, s = pair_min_between(r0, v0, a, dt)
    ref = np.array([_brute(r0[k], v0[k], a[k], dt) for k in range(K)])
    # exact: never above the sampled reference, and no lower than the true minimum
    assert np.all(dist <= ref + 1e-12)
    assert np.all(dist >= ref - 1e-6 * (1 + ref))  # reference resolution dt/20000
    assert np.all((s >= 0) & (s <= dt))
    R = r0 + v0 * s[:, None] + 0.5 * a * s[:, None] ** 2
    assert np.allclose(np.linalg.norm(R, axis=1), dist)


def test_a_crossing_between_samples_is_counted():
    # Two agents pass through each other between two samples: at both samples they are
    # 2 m apart, in between at 0.
    dt, d = 1.0, 0.5
    P = np.array([[[-1.0, 0.0], [1.0, 0.0]], [[1.0, 0.0], [-1.0, 0.0]]])
    V = np.array([[[2.0, 0.0], [-2.0, 0.0]], [[2.0, 0.0], [-2.0, 0.0]]])
    U = np.zeros((1, 2, 2))
    sep = separation(("a", "b"), P, V, U, dt, d)
    assert sep.min_samples == pytest.approx(2.0)
    assert sep.min_between == pytest.approx(0.0, abs=1e-12)
    assert sep.time == pytest.approx(0.5)
    assert sep.collision_steps == 1 and sep.collision_pairs == 1
    assert sep.collisions_at_samples == 0


def test_separation_of_a_random_team_matches_brute_force():
    rng = np.random.default_rng(3)
    N, K, dt, d = 12, 30, 0.2, 0.5
    P0 = rng.uniform(-2, 2, size=(N, 2))
    V0 = rng.normal(size=(N, 2))
    U = rng.uniform(-1, 1, size=(K, N, 2))
    P = np.zeros((K + 1, N, 2))
    V = np.zeros((K + 1, N, 2))
    P[0], V[0] = P0, V0
    for k in range(K):
        P[k + 1] = P[k] + V[k] * dt + 0.5 * U[k] * dt * dt
        V[k + 1] = V[k] + U[k] * dt
    sep = separation(tuple(f"r{i}" for i in range(N)), P, V, U, dt, d)
    # brute force: every pair, every step, 400 points per step
    s = np.linspace(0, dt, 401)
    best, steps = np.inf, 0
    for k in range(K):
        Pk = P[k][:, None] + V[k][:, None] * s[None, :, None] + 0.5 * U[k][:, None] * \
            s[None, :, None] ** 2                                  # (N, S, 2)
        D = np.linalg.norm(Pk[:, None] - Pk[None], axis=3)        # (N, N, S)
        iu = np.triu_indices(N, 1)
        m = D[iu].min(axis=1)
        best = min(best, m.min())
        steps += int((m < d).sum())
    assert sep.min_between <= best + 1e-12
    assert sep.min_between >= best - 1e-3
    assert sep.collision_steps == steps
