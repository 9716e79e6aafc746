"""One instance: a family's layout, a random transform, the scenario TOML text, the Scenario.

The text is loaded with :func:`stlcontrol.scenario.parse_scenario`, so every instance is
also a scenario file (``Instance.toml``) that ``stlcontrol run`` accepts as it is.
"""

from __future__ import annotations

import math
import tomllib
import zlib
from dataclasses import dataclass

import numpy as np

from ..scenario import Scenario, parse_scenario
from .families import LAYOUTS, Layout
from .geometry import Box, Disc, Shape, Transform, fmt

__all__ = ["DT", "FAMILIES", "Instance", "instance", "random_transform", "render"]

#: The families, in the order the benchmark cycles through them.
FAMILIES = tuple(LAYOUTS)

#: Control period and sampling period of every instance, in seconds (times are not scaled).
DT = 0.1


class UnknownFamilyError(ValueError):
    """A family name that is not one of :data:`FAMILIES`."""


@dataclass(frozen=True)
class Instance:
    """A generated problem.

    Attributes
    ----------
    family : str
    seed : int
    layout : Layout
        The base-frame layout (before the transform).
    transform : Transform
    shapes : tuple of Box or Disc
        The layout's shapes after the transform (what the spec text says).
    workspace : Box
        The workspace after the transform.
    toml : str
        The scenario file.
    scenario : Scenario
        ``toml`` loaded by the scenario loader.
    """

    family: str
    seed: int
    layout: Layout
    transform: Transform
    shapes: tuple[Shape, ...]
    workspace: Box
    toml: str
    scenario: Scenario

    @property
    def name(self) -> str:
        """``family-seed``."""
        return self.scenario.name


def _generators(family: str, seed: int) -> tuple[np.random.Generator, np.random.Generator]:
    """Independent streams for the layout and the transform, fixed by (family, seed)."""
    if family not in LAYOUTS:
        raise UnknownFamilyError(f"unknown family {family!r}; families: {', '.join(FAMILIES)}")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed {seed!r} must be a non-negative integer")
    ss = np.random.SeedSequence([zlib.crc32(family.encode()), int(seed)])
    a, b = ss.spawn(2)
    return np.random.default_rng(a), np.random.default_rng(b)


def random_transform(rng: np.random.Generator) -> Transform:
    """Rotation uniform in [0, 360) degrees, mirror with probability 1/2, unit scale
    ``10**k`` with ``k`` uniform in [-2, 2], offset uniform in [-10, 10]^2 base metres."""
    angle = float(rng.uniform(0.0, 2.0 * math.pi))
    mirror = bool(rng.random() < 0.5)
    k = float(rng.uniform(-2.0, 2.0))
    off = rng.uniform(-10.0, 10.0, 2)
    return Transform(angle, mirror, k, (float(off[0]), float(off[1])))


def instance(family: str, seed: int, transform: Transform | None = None) -> Instance:
    """The instance ``(family, seed)``; ``transform`` replaces the drawn one if given (the
    layout stays that of the seed)."""
    layout_rng, transform_rng = _generators(family, seed)
    layout = LAYOUTS[family](layout_rng)
    drawn = random_transform(transform_rng)
    tf = drawn if transform is None else transform
    text = render(layout, tf, family, seed)
    source = f"<problems {family} {seed}>"
    scen = parse_scenario(tomllib.loads(text), source)
    return Instance(family, int(seed), layout, tf, tuple(tf.shape(s) for s in layout.shapes),
                    tf.shape(layout.workspace), text, scen)  # type: ignore[arg-type]


def _axis_aligned(box: Box) -> bool:
    return abs(math.sin(2.0 * box.angle)) < 1e-9


def _region_toml(shape: Shape) -> str:
    if isinstance(shape, Disc):
        return (f'[[regions]]\nname = "{shape.name}"\nkind = "{shape.kind}"\n'
                f"center = [{fmt(shape.center[0])}, {fmt(shape.center[1])}]\n"
                f"radius = {fmt(shape.radius)}\n")
    c, (hx, hy) = shape.center, shape.half
    if abs(math.sin(shape.angle)) > 0.5:  # turned by 90 degrees: the half sizes swap
        hx, hy = hy, hx
    bounds = [c[0] - hx, c[0] + hx, c[1] - hy, c[1] + hy]
    return (f'[[regions]]\nname = "{shape.name}"\nkind = "{shape.kind}"\nshape = "box"\n'
            f"bounds = [{', '.join(fmt(v) for v in bounds)}]\n")


def _speed_text(tf: Transform, v_max: float) -> tuple[str, float]:
    """``speed_ok``: the base speed box ``|v_i| <= v_max`` turned and scaled; and the bound
    of ``|vx|``, ``|vy|`` over it (the MILP's state box)."""
    lin = tf.linear()
    bound = tf.scale * v_max
    axis = lin[:, 0]  # the image of the base x axis; the other axis is perpendicular to it
    box = Box("speed_ok", "", (0.0, 0.0), (bound, bound), math.atan2(axis[1], axis[0]))
    # |vx| <= V (|L00| + |L01|) over the turned box, and |vy| likewise
    reach = bound * float(np.abs(lin).sum(axis=1).max())
    return box.inside_text(("vx", "vy")), reach


def render(layout: Layout, tf: Transform, family: str, seed: int) -> str:
    """The scenario TOML text of ``layout`` under ``tf``."""
    s = tf.scale
    shapes = [tf.shape(sh) for sh in layout.shapes]
    ws = tf.shape(layout.workspace)
    assert isinstance(ws, Box)
    T = layout.horizon
    di = layout.system == "double_integrator"
    lets = [f"let {sh.name} = {sh.inside_text()};" for sh in shapes]
    lets.append(f"let workspace = {ws.inside_text()};")
    body = f"{layout.body}\n& G[0, {T}] workspace"
    v_reach = 0.0
    if di:
        speed, v_reach = _speed_text(tf, layout.v_max)
        lets.append(f"let speed_ok = {speed};")
        body += f" & G[0, {T}] speed_ok"
    start = tf.point(layout.start)
    x0 = [start[0], start[1], 0.0, 0.0] if di else [start[0], start[1]]
    t = tf.to_dict()
    header = (f"# Generated by stlcontrol.problems: family {family}, seed {seed}.\n"
              f"# Transform of the base layout: rotation {t['angle_deg']:.6f} deg, mirror"
              f" {str(tf.mirror).lower()}, unit scale 10^{tf.scale_exp:.6f} = {s:.6g},"
              f" offset ({t['offset'][0]:.6f}, {t['offset'][1]:.6f}) base m.\n")
    turned = [sh.name for sh in shapes if isinstance(sh, Box) and not _axis_aligned(sh)]
    u_max = layout.u_max if di else layout.v_max  # the single integrator's input is v
    desc = (f"{layout.description}; {layout.system.replace('_', ' ')}, |u| <="
            f" {u_max:.3g}" + (f", |v| <= {layout.v_max:.3g}" if di else "")
            + f" (base units), T = {T} s; rotated {t['angle_deg']:.1f} deg"
            + (", mirrored" if tf.mirror else "") + f", lengths x {s:.4g}")
    dims = "dim = 2" if di else "n = 2"
    system = f'[system]\nkind = "{layout.system}"\n{dims}\nu_max = {fmt(s * u_max)}\n'
    corners = ws.corners()
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    pad = 0.05 * float(np.linalg.norm(hi - lo))
    bounds = (f"x = [{fmt(lo[0] - pad)}, {fmt(hi[0] + pad)}]\n"
              f"y = [{fmt(lo[1] - pad)}, {fmt(hi[1] + pad)}]\n")
    if di:
        bounds += f"vx = {fmt(1.01 * v_reach)}\nvy = {fmt(1.01 * v_reach)}\n"
    regions = "\n".join(_region_toml(sh) for sh in shapes
                        if isinstance(sh, Disc) or _axis_aligned(sh))
    note = ""
    if turned:
        note = ("# Boxes turned by the rotation are not drawn (no polygon region shape): "
                + ", ".join(turned) + "\n")
    spec = "\n".join(lets) + "\n" + body
    return (
        header
        + f'name = "{family}-{seed}"\n'
        + f'description = """{desc}"""\n\n'
        + system + "\n"
        + "[simulation]\n"
        + f"x0 = [{', '.join(fmt(v) for v in x0)}]\n"
        + f"t_final = {T}.0\ndt = {DT}\n\n"
        + f'[spec]\ntext = """\n{spec}\n"""\n\n'
        + note + (regions + "\n" if regions else "")
        + "[milp]\ngrid_dt = 1.0\n"
        + f"time_limit = {fmt(layout.milp_time_limit)}\n"
        + f"rho_min = {fmt(0.05 * s)}\n"
        + "mip_gap = 0.01\n\n"
        + "[milp.state_bounds]\n" + bounds
    )
