"""The tiny sweep scenario shared by the sweep test modules, and a helper that writes it."""

from __future__ import annotations

import textwrap

TINY = """
name = "tiny"
[system]
kind = "single_integrator"
n = 2
u_max = 1.0
[simulation]
x0 = [0.0, 0.0]
t_final = 3.0
dt = 0.1
[spec]
text = "F[0, 3] (norm([x, y] - [1.5, 0]) <= 0.5) & G[0, 3] (y <= 1)"
[controller]
horizon = 3
[sweep]
samples = 6
seed = 1
time_limit = 60.0
[sweep.vary]
"x0.y" = {uniform = [-0.2, 0.2]}
"uncertainty.process_noise" = {values = [0.0, 0.05]}
"""


def write(tmp_path, text=TINY, name="tiny.toml"):
    """Write ``text`` as the scenario file ``name`` under ``tmp_path``; its path."""
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p
