"""Shapes of a layout in its base frame, the random similarity transform, and their text.

A layout is drawn in a base frame in metres (workspace about 10 m across). An instance is
the layout mapped by ``p -> s (R M p + t)``: ``M`` the identity or the mirror image
``(x, y) -> (x, -y)``, ``R`` a rotation, ``t`` a translation in base metres and ``s`` the
unit scale. Distances are multiplied by ``s`` exactly and angles are kept (or mirrored).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Box", "Disc", "Transform", "fmt", "linear_text"]


def fmt(value: float) -> str:
    """A number as the scenario text writes it (12 significant digits, no ``-0``)."""
    v = float(value)
    if v == 0.0:
        return "0"
    return f"{v:.12g}"


def linear_text(a: np.ndarray, names: tuple[str, str]) -> str:
    """``a[0]*x + a[1]*y`` with terms below 1e-12 left out (an axis-aligned row)."""
    terms = []
    for coef, name in zip(a, names, strict=True):
        if abs(coef) < 1e-12:
            continue
        mag = abs(float(coef))
        body = name if abs(mag - 1.0) < 1e-12 else f"{fmt(mag)}*{name}"
        sign = "-" if coef < 0 else "+"
        terms.append((sign, body))
    if not terms:
        raise ValueError(f"linear_text: coefficient vector {list(a)} is zero")
    first_sign, first = terms[0]
    text = ("-" if first_sign == "-" else "") + first
    for sign, body in terms[1:]:
        text += f" {sign} {body}"
    return text


@dataclass(frozen=True)
class Box:
    """A rectangle: ``center``, half sizes ``half`` along its own axes, turned by ``angle``
    (radians) from the x axis. ``kind`` is ``"target"`` or ``"obstacle"``."""

    name: str
    kind: str
    center: tuple[float, float]
    half: tuple[float, float]
    angle: float = 0.0

    def axes(self) -> np.ndarray:
        """The box's two unit axes as rows."""
        c, s = math.cos(self.angle), math.sin(self.angle)
        return np.array([[c, s], [-s, c]])

    def corners(self) -> np.ndarray:
        """The four corners, counter-clockwise in the box's frame, shape (4, 2)."""
        u = self.axes()
        c = np.asarray(self.center, float)
        hx, hy = self.half
        return np.array([c + sx * hx * u[0] + sy * hy * u[1]
                         for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))])

    def contains(self, p, margin: float = 0.0) -> bool:
        """Whether ``p`` lies inside the box grown by ``margin``."""
        d = self.axes() @ (np.asarray(p, float) - np.asarray(self.center, float))
        return bool(abs(d[0]) <= self.half[0] + margin and abs(d[1]) <= self.half[1] + margin)

    def radius(self) -> float:
        """Radius of the circumscribed circle."""
        return math.hypot(*self.half)

    def inside_text(self, names: tuple[str, str] = ("x", "y")) -> str:
        """The conjunction of the four half-planes (unit normals, so robustness is metres)."""
        c = np.asarray(self.center, float)
        rows = []
        for u, h in zip(self.axes(), self.half, strict=True):
            mid = float(u @ c)
            lhs = linear_text(u, names)
            rows.append(f"{lhs} >= {fmt(mid - h)}")
            rows.append(f"{lhs} <= {fmt(mid + h)}")
        return " & ".join(rows)


@dataclass(frozen=True)
class Disc:
    """A disc (``norm(p - center) <= radius``)."""

    name: str
    kind: str
    center: tuple[float, float]
    radius: float

    def contains(self, p, margin: float = 0.0) -> bool:
        """Whether ``p`` lies inside the disc grown by ``margin``."""
        d = np.asarray(p, float) - np.asarray(self.center, float)
        return bool(math.hypot(*d) <= self.radius + margin)

    def inside_text(self, names: tuple[str, str] = ("x", "y")) -> str:
        """``norm([x, y] - [cx, cy]) <= r``."""
        cx, cy = self.center
        return (f"norm([{names[0]}, {names[1]}] - [{fmt(cx)}, {fmt(cy)}])"
                f" <= {fmt(self.radius)}")


Shape = Box | Disc


@dataclass(frozen=True)
class Transform:
    """``p -> scale * (R(angle) M p + offset)``; ``M`` mirrors y when ``mirror``.

    Attributes
    ----------
    angle : float
        Rotation in radians.
    mirror : bool
        Whether the layout is mirrored (``y -> -y``) before the rotation.
    scale_exp : float
        ``k`` of the unit scale ``10**k`` (lengths, speeds, accelerations; times unchanged).
    offset : tuple of float
        Translation in base metres (applied before the scale).
    """

    angle: float = 0.0
    mirror: bool = False
    scale_exp: float = 0.0
    offset: tuple[float, float] = (0.0, 0.0)

    @property
    def scale(self) -> float:
        """The unit factor ``10**scale_exp``."""
        return float(10.0 ** self.scale_exp)

    def linear(self) -> np.ndarray:
        """``R M`` (orthogonal; determinant -1 when mirrored)."""
        c, s = math.cos(self.angle), math.sin(self.angle)
        rot = np.array([[c, -s], [s, c]])
        return rot @ np.diag([1.0, -1.0 if self.mirror else 1.0])

    def point(self, p) -> np.ndarray:
        """The image of a base point."""
        return self.scale * (self.linear() @ np.asarray(p, float) + np.asarray(self.offset))

    def vector(self, v) -> np.ndarray:
        """The image of a base vector (a velocity): scaled and turned, not translated."""
        return self.scale * (self.linear() @ np.asarray(v, float))

    def shape(self, shape: Shape) -> Shape:
        """The image of a box or a disc."""
        c = tuple(float(v) for v in self.point(shape.center))
        if isinstance(shape, Disc):
            return Disc(shape.name, shape.kind, c, self.scale * shape.radius)  # type: ignore[arg-type]
        u = self.linear() @ shape.axes()[0]
        return Box(shape.name, shape.kind, c,  # type: ignore[arg-type]
                   (self.scale * shape.half[0], self.scale * shape.half[1]),
                   math.atan2(u[1], u[0]))

    def to_dict(self) -> dict:
        """The transform as JSON/TOML-friendly values (angle in degrees)."""
        return {"angle_deg": math.degrees(self.angle), "mirror": self.mirror,
                "scale_exp": self.scale_exp, "scale": self.scale,
                "offset": [float(v) for v in self.offset]}
