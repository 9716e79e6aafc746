"""Random team instances (``benchmarks/multi_agent.py``): families ``cover``, ``seq``,
``branch``, ``loop`` and ``rendezvous`` of N double integrators on a grid.

:func:`team_instance` returns the scenario table (as TOML would give it), so an instance can
be parsed with :func:`~stlcontrol.team.scenario.parse_team_scenario` and saved as a file.
The same ``(family, n, seed)`` always gives the same table (a generator seeded from the
triple). The arena grows with sqrt(N) so that the density of agents is the same at every N:
agents start on a jittered grid of spacing ``SPACING`` separations (``spacing=`` for
denser or sparser teams), and goals are within a few grid spacings of them.
"""

from __future__ import annotations

import math
import zlib

import numpy as np

#: The families of :func:`team_instance`.
FAMILIES = ("cover", "seq", "branch", "loop", "rendezvous")
#: Separation of every instance (m); the start grid's spacing and the goals' sizes are
#: multiples of it.
SEPARATION = 0.5
SPACING = 6.0    # start grid spacing / d
GOAL = 1.2       # goal radius / d
U_MAX = 1.0      # double integrators: acceleration bound
#: The models of :func:`team_instance`.
MODELS = ("double_integrator", "unicycle")
V_MAX = 1.0      # unicycles: speed bound (m/s, reversing allowed)
OMEGA_MAX = 2.0  # unicycles: turn rate bound (rad/s)


def _rng(family: str, n: int, seed: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([zlib.crc32(family.encode()), n,
                                                         int(seed)]))


def _vec(p) -> str:
    return "[" + ", ".join(f"{float(v):.4f}" for v in p) + "]"


def _points(rng, k: int, half: float, min_gap: float, avoid=()) -> np.ndarray:
    out: list[np.ndarray] = []
    tries = 0
    while len(out) < k:
        p = rng.uniform(-half, half, size=2)
        tries += 1
        if tries > 10000 or all(np.linalg.norm(p - q) >= min_gap for q in [*out, *avoid]):
            out.append(p)
    return np.array(out)


def team_instance(family: str, n: int, seed: int, spacing: float = SPACING,
                  model: str = "double_integrator") -> dict:
    """The scenario table of instance ``(family, n, seed)``.

    Parameters
    ----------
    family : {"cover", "seq", "branch", "loop", "rendezvous"}
    n : int
        Number of agents (``rendezvous``: rounded down to an even number).
    seed : int
    spacing : float, optional
        The start grid's spacing in separations (the density: agents per area).
    model : {"double_integrator", "unicycle"}, optional
        Every agent's system. Unicycles start with a random heading; the instance's
        geometry and random draws are the same for both models (the deadlines differ: they
        follow the controller's default cruise speed of the model).
    """
    if family not in FAMILIES:
        raise ValueError(f"family {family!r} is not one of {', '.join(FAMILIES)}")
    if model not in MODELS:
        raise ValueError(f"model {model!r} is not one of {', '.join(MODELS)}")
    rng = _rng(family, n, seed) if spacing == SPACING else _rng(f"{family}@{spacing:g}", n, seed)
    d = SEPARATION
    if family == "rendezvous":
        n -= n % 2
    cols = math.ceil(math.sqrt(n))
    spacing = spacing * d
    k = np.arange(n)
    starts = np.column_stack([k % cols, k // cols]).astype(float)
    starts = (starts - starts.mean(axis=0)) * spacing
    starts += rng.uniform(-0.15, 0.15, size=starts.shape) * spacing
    half = 0.5 * spacing * cols
    # the controller's default cruise speed (TeamConfig speed 2 and brake 0.8)
    v = 2.0 * math.sqrt(U_MAX * d) if model == "double_integrator" else 0.8 * V_MAX
    r = GOAL * d
    if model == "unicycle":
        # a generator of its own, so that the other draws are those of the double integrator
        heading = _rng(f"{family}@heading", n, seed).uniform(-np.pi, np.pi, size=n)
        agents = [{"name": f"r{i + 1}", "system": {"kind": "unicycle", "v_max": V_MAX,
                                                   "omega_max": OMEGA_MAX},
                   "x0": [float(starts[i, 0]), float(starts[i, 1]), float(heading[i])]}
                  for i in range(n)]
    else:
        agents = [{"name": f"r{i + 1}", "system": {"kind": "double_integrator", "dim": 2,
                                                  "u_max": U_MAX},
                   "start": [float(x) for x in starts[i]]} for i in range(n)]
    table: dict = {
        "name": f"{family}-{n}-{seed}" + (f"-s{spacing:g}" if spacing != SPACING else "")
        + ("-uni" if model == "unicycle" else ""),
        "team": {"separation": d},
        "agents": agents,
        "simulation": {"dt": 0.1},
        "spec": {},
    }
    spec = table["spec"]

    def deadline(dist) -> float:
        return float(math.ceil(8 + 1.6 * dist / v))

    if family == "cover":
        pts = _points(rng, n, half, 2.5 * r)
        far = max(np.min(np.linalg.norm(starts[:, None] - pts[None], axis=2), axis=0).max(),
                  np.linalg.norm(pts - pts.mean(axis=0), axis=1).max())
        T = deadline(far + half)
        spec["some"] = f"F[0, {T:g}] norm(p - {{point}}) <= {r:g}"
        spec["points"] = [[float(x) for x in p] for p in pts]
        t_final = T + 2
    elif family in ("seq", "branch"):
        reach = 2.0 * spacing
        texts, worst = [], 0.0
        for i in range(n):
            a = starts[i] + rng.uniform(-reach, reach, size=2)
            b = a + rng.uniform(-reach, reach, size=2)
            if family == "seq":
                t1 = deadline(np.linalg.norm(a - starts[i]))
                t2 = t1 + deadline(np.linalg.norm(b - a))
                texts.append(f"F[0, {t1:g}] norm(p - {_vec(a)}) <= {r:g} &"
                             f" F[{t1:g}, {t2:g}] norm(p - {_vec(b)}) <= {r:g}")
                worst = max(worst, t2)
            else:
                t1 = deadline(max(np.linalg.norm(a - starts[i]), np.linalg.norm(b - starts[i])))
                texts.append(f"F[0, {t1:g}] norm(p - {_vec(a)}) <= {r:g} |"
                             f" F[0, {t1:g}] norm(p - {_vec(b)}) <= {r:g}")
                worst = max(worst, t1)
        for i, text in enumerate(texts):
            table["agents"][i]["spec"] = text
        t_final = worst + 2
    elif family == "loop":
        gap = 2.5 * spacing / 2
        c = float(math.ceil(2.0 * deadline(gap) - 8))
        T = 3 * c
        for i in range(n):
            ang = rng.uniform(0, 2 * np.pi)
            off = 0.5 * gap * np.array([math.cos(ang), math.sin(ang)])
            a, b = starts[i] + off, starts[i] - off
            table["agents"][i]["spec"] = (
                f"G[0, {T:g}] F[0, {c:g}] norm(p - {_vec(a)}) <= {r:g} &"
                f" G[0, {T:g}] F[0, {c:g}] norm(p - {_vec(b)}) <= {r:g}")
        t_final = T + c
    else:  # rendezvous: agents 2j and 2j+1 (grid neighbours) meet, then part
        pairs = [[f"r{2 * j + 1}", f"r{2 * j + 2}"] for j in range(n // 2)]
        gap = float(max(np.linalg.norm(starts[2 * j] - starts[2 * j + 1])
                        for j in range(n // 2)))
        t1 = deadline(gap / 2)
        t2 = t1 + 10
        t3 = t2 + 5
        t4 = t3 + deadline(2.5 * d * 4)
        spec["pairs"] = (f"F[{t1:g}, {t2:g}] norm({{a}}.p - {{b}}.p) <= {8 * d:g} &"
                         f" F[{t3:g}, {t4:g}] norm({{a}}.p - {{b}}.p) >= {4 * d:g}")
        spec["pair_list"] = pairs
        t_final = t4 + 2
    table["simulation"]["t_final"] = float(math.ceil(t_final))
    return table
