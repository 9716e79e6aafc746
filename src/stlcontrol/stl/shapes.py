"""The regions a formula's predicates describe in the position plane: discs, boxes and
half-planes, each with a name and a kind, for the figures.

:func:`spec_regions` reads them from a parsed formula and the system's position signals
(``("x", "y")``); a predicate it does not recognise is not drawn (never an error):

* a disc: ``norm(p - c) <= r`` (inside) or ``norm(p - c) >= r`` (outside), ``p`` the
  position vector (its components in any order and sign, ``norm([y - 2, x - 6])``), the
  comparison either way round, any positive scale (``2 * norm(p - c) <= 2 * r``);
* an axis-aligned box: a conjunction that bounds every position signal from both sides
  (``x >= 3 & x <= 5 & y >= 4 & y <= 6``, bounds in any order and either way round,
  ``3 <= x``; the tightest bound of a side wins; other conjuncts are read on their own), or
  the disjunction of the opposite bounds (``x < 3 | x > 5 | ...``: outside the box);
* a half-plane: a predicate affine in the position signals alone (``x >= 1``,
  ``x + 2 * y <= 3``), the set ``a'p <= b`` of :class:`Region`.

The kind comes from where the predicate sits, negations followed down to it: inside an
Eventually (``F``, also ``F[a,b] G[c,d] p`` and ``G[a,b] F[c,d] p``) or on the right of an
Until, the region is a ``target`` (the run must reach it); under an Always (``G``) or on the
left of an Until, inside is a ``safe`` set (the run must stay in it: a workspace) and outside
an ``obstacle``. "Outside" a disc or box under ``F`` has no region; a half-plane's outside is
the other half-plane. The operands of a disjunction under ``G`` (``G (A | B)``: neither must
hold alone) are not drawn; under ``F`` they are alternatives, all targets.

Names: the ``let`` name the predicate comes from (the nearest labelled node above it,
``<name>_1``, ``<name>_2``, ... when it holds several regions); otherwise a name built like
the task names of :func:`~stlcontrol.stl.decompose.decompose` from the top-level conjunct
(``F1``, ``G3``, ``U2_G``, ``F1b0``). A region found twice is drawn once (a binding used
in two places, in its first use's kind).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .ast import Always, And, Eventually, Formula, Implies, Not, Or, Predicate, Until, conjuncts
from .expr import BinOp, Call, Const, Expr, Neg, Var, Vector

#: Region shapes and the fields each one uses.
REGION_SHAPES = {"ball": ("center", "radius"), "box": ("bounds",), "halfplane": ("a", "b")}
#: Region kinds: reach it, stay out of it, stay in it.
REGION_KINDS = ("target", "obstacle", "safe")
#: Relative tolerance of :func:`region_mismatch` (relative to the larger of the two numbers
#: and the region's size).
REGION_RTOL = 1e-4


@dataclass(frozen=True)
class Region:
    """A region drawn on the trajectory figure (targets green, obstacles red hatched, safe
    sets a dashed outline).

    ``shape`` is ``ball`` (``center``, ``radius``), ``box`` (``bounds`` = lower, upper bound
    per position coordinate: [xmin, xmax, ymin, ymax]) or ``halfplane`` (the set a'p <= b).
    ``source`` is the formula text the region was read from (empty for a ``[[regions]]``
    entry); it takes no part in equality.
    """

    name: str
    center: tuple[float, ...] = ()
    radius: float = 0.0
    kind: str = "target"
    shape: str = "ball"
    bounds: tuple[float, ...] = ()
    a: tuple[float, ...] = ()
    b: float = 0.0
    source: str = field(default="", compare=False, repr=False)

    @property
    def dim(self) -> int:
        """Number of position coordinates the region is given in."""
        return {"ball": len(self.center), "box": len(self.bounds) // 2,
                "halfplane": len(self.a)}[self.shape]

    def geometry(self) -> dict:
        """The shape's fields (``center``/``radius``, ``bounds`` or ``a``/``b``) by name."""
        return {k: getattr(self, k) for k in REGION_SHAPES[self.shape]}


# ------------------------------------------------------------------ affine expressions

Affine = tuple[dict[str, float], float]  # sum_i c_i s_i + k


def _affine(e: Expr) -> Affine | None:
    """``e`` as ``(coefficients, constant)`` when it is an affine scalar expression."""
    if isinstance(e, Const):
        return {}, float(e.value)
    if isinstance(e, Var):
        return {e.name: 1.0}, 0.0
    if isinstance(e, Vector) and len(e.items) == 1:
        return _affine(e.items[0])
    if isinstance(e, Neg):
        inner = _affine(e.operand)
        return None if inner is None else _scale(inner, -1.0)
    if isinstance(e, BinOp):
        left, right = _affine(e.left), _affine(e.right)
        if left is None or right is None:
            return None
        if e.op in "+-":
            sign = 1.0 if e.op == "+" else -1.0
            coef = dict(left[0])
            for k, v in right[0].items():
                coef[k] = coef.get(k, 0.0) + sign * v
            return coef, left[1] + sign * right[1]
        if e.op == "*" and not left[0]:
            return _scale(right, left[1])
        if e.op == "*" and not right[0]:
            return _scale(left, right[1])
        if e.op == "/" and not right[0] and right[1] != 0:
            return _scale(left, 1.0 / right[1])
    return None


def _scale(aff: Affine, s: float) -> Affine:
    return {k: s * v for k, v in aff[0].items()}, s * aff[1]


def _affine_vector(e: Expr) -> list[Affine] | None:
    """The components of a vector expression, each affine, or None."""
    if isinstance(e, Vector):
        items = [_affine(i) for i in e.items]
        return None if any(i is None for i in items) else items  # type: ignore[return-value]
    if isinstance(e, Neg):
        inner = _affine_vector(e.operand)
        return None if inner is None else [_scale(c, -1.0) for c in inner]
    if isinstance(e, BinOp) and e.size > 1:
        left = _affine_vector(e.left) if e.left.size > 1 else None
        right = _affine_vector(e.right) if e.right.size > 1 else None
        if e.op in "+-" and left is not None and right is not None:
            sign = 1.0 if e.op == "+" else -1.0
            out = []
            for (cl, kl), (cr, kr) in zip(left, right, strict=True):
                coef = dict(cl)
                for k, v in cr.items():
                    coef[k] = coef.get(k, 0.0) + sign * v
                out.append((coef, kl + sign * kr))
            return out
        scalar = _affine(e.right if left is not None else e.left)
        if scalar is not None and not scalar[0] and e.op in "*/":
            vec = left if left is not None else right
            if vec is not None and (e.op == "*" or (left is not None and scalar[1] != 0)):
                s = scalar[1] if e.op == "*" else 1.0 / scalar[1]
                return [_scale(c, s) for c in vec]
    return None


def _norm_form(e: Expr) -> tuple[float, float, list[Affine] | None] | None:
    """``e`` as ``alpha * norm(v) + beta`` (``v`` None when alpha = 0), or None."""
    if isinstance(e, Call) and e.fn == "norm":
        if e.arg.size > 1:
            v = _affine_vector(e.arg)
        else:
            one = _affine(e.arg)
            v = None if one is None else [one]
        return None if v is None else (1.0, 0.0, v)
    aff = _affine(e)
    if aff is not None:
        return (0.0, aff[1], None) if not aff[0] else None
    if isinstance(e, Neg):
        inner = _norm_form(e.operand)
        return None if inner is None else (-inner[0], -inner[1], inner[2])
    if isinstance(e, BinOp):
        left, right = _norm_form(e.left), _norm_form(e.right)
        if left is None or right is None:
            return None
        if e.op in "+-":
            if left[2] is not None and right[2] is not None:
                return None
            sign = 1.0 if e.op == "+" else -1.0
            return left[0] + sign * right[0], left[1] + sign * right[1], left[2] or right[2]
        if e.op == "*" and left[2] is None:
            return left[1] * right[0], left[1] * right[1], right[2]
        if e.op == "*" and right[2] is None:
            return right[1] * left[0], right[1] * left[1], left[2]
        if e.op == "/" and right[2] is None and right[1] != 0:
            return left[0] / right[1], left[1] / right[1], left[2]
    return None


# ------------------------------------------------------------------ one predicate

def _halfplane(h: Expr, pos: tuple[str, ...]) -> tuple[tuple[float, ...], float] | None:
    """``h >= 0`` as ``a'p <= b`` when h is affine in the position signals alone."""
    aff = _affine(h)
    if aff is None:
        return None
    coef, k = aff
    coef = {s: v for s, v in coef.items() if v != 0}
    if not coef or any(s not in pos for s in coef):
        return None
    return tuple(-coef.get(s, 0.0) + 0.0 for s in pos), k + 0.0


def _disc(h: Expr, pos: tuple[str, ...]) -> tuple[tuple[float, ...], float, bool] | None:
    """``h >= 0`` as (centre, radius, inside) when it is ``|p - c| <= r`` or ``>= r``."""
    form = _norm_form(h)
    if form is None or form[2] is None or form[0] == 0 or len(form[2]) != len(pos):
        return None
    alpha, beta, comps = form[0], form[1], form[2]
    center: dict[str, float] = {}
    for coef, k in comps:
        coef = {s: v for s, v in coef.items() if v != 0}
        if len(coef) != 1:
            return None
        ((s, sigma),) = coef.items()
        if s not in pos or s in center or abs(abs(sigma) - 1.0) > 1e-12:
            return None
        center[s] = -k / sigma + 0.0
    radius = -beta / alpha
    if not radius > 0:
        return None
    return tuple(center[s] for s in pos), radius, alpha < 0


def _bound(node: Formula, pol: int, pos: tuple[str, ...]) -> tuple[str, str, float] | None:
    """A literal at polarity ``pol`` as (signal, "lo"/"hi", value) when it bounds one
    position signal."""
    while isinstance(node, Not):
        node, pol = node.operand, -pol
    if not isinstance(node, Predicate):
        return None
    aff = _affine(node.h)
    if aff is None:
        return None
    coef = {s: v for s, v in aff[0].items() if v != 0}
    if len(coef) != 1:
        return None
    ((s, c),) = coef.items()
    if s not in pos:
        return None
    c, k = pol * c, pol * aff[1]  # c s + k >= 0
    return (s, "lo" if c > 0 else "hi", -k / c + 0.0)  # + 0.0: no -0.0


def _box(bounds: list[tuple[str, str, float]], pos: tuple[str, ...]) -> tuple[float, ...] | None:
    out: list[float] = []
    for s in pos:
        los = [v for n, side, v in bounds if n == s and side == "lo"]
        his = [v for n, side, v in bounds if n == s and side == "hi"]
        if not los or not his or max(los) >= min(his):
            return None
        out += [max(los), min(his)]
    return tuple(out)


# ------------------------------------------------------------------ the walk

@dataclass
class _Hit:
    region: Region  # name and kind not yet final
    owner: str      # let label, or the generated name


class _Walk:
    def __init__(self, pos: tuple[str, ...]):
        self.pos = pos
        self.hits: list[_Hit] = []

    def add(self, node: Formula, owner: str, ctx: str | None, inside: bool, **shape) -> None:
        if ctx is None:
            return
        if shape.get("shape") == "halfplane" and not inside and ctx == "F":
            shape["a"] = tuple(-v for v in shape["a"])
            shape["b"] = -shape["b"]
            inside = True
        if ctx == "F" and not inside:
            return
        kind = "target" if ctx == "F" else "safe" if inside else "obstacle"
        self.hits.append(_Hit(Region(owner, kind=kind, source=str(node), **shape), owner))

    def walk(self, node: Formula, pol: int, ctx: str | None, owner: str) -> None:
        owner = node.label or owner
        if isinstance(node, Not):
            self.walk(node.operand, -pol, ctx, owner)
        elif isinstance(node, Implies):
            self.junction(node, Or, (Not(node.left), node.right), pol, ctx, owner)
        elif isinstance(node, And | Or):
            self.junction(node, type(node), node.operands, pol, ctx, owner)
        elif isinstance(node, Eventually | Always):
            f_like = isinstance(node, Eventually) == (pol > 0)
            self.walk(node.operand, pol, "F" if f_like or ctx == "F" else "G", owner)
        elif isinstance(node, Until):
            if pol > 0:
                self.walk(node.left, pol, "F" if ctx == "F" else "G", _half(owner, node, "G"))
                self.walk(node.right, pol, "F", _half(owner, node, "F"))
        elif isinstance(node, Predicate):
            self.predicate(node, pol, ctx, owner)

    def predicate(self, node: Predicate, pol: int, ctx: str | None, owner: str) -> None:
        disc = _disc(node.h, self.pos)
        if disc is not None:
            center, radius, inside = disc
            self.add(node, owner, ctx, inside == (pol > 0), center=center, radius=radius)
            return
        half = _halfplane(node.h, self.pos)
        if half is not None:  # the set where the predicate as written holds
            self.add(node, owner, ctx, pol > 0, shape="halfplane", a=half[0], b=half[1])

    def junction(self, node: Formula, cls: type, parts, pol: int, ctx: str | None,
                 owner: str) -> None:
        conj = (cls is And) == (pol > 0)  # a conjunction once the negations are pushed in
        if conj:
            bounds: list[tuple[str, str, float]] = []
            rest: list[Formula] = []
            for p in parts:
                b = _bound(p, pol, self.pos)
                if b is not None:
                    bounds.append(b)
                else:
                    rest.append(p)
            box = _box(bounds, self.pos)
            if box is not None:
                self.add(node, owner, ctx, True, shape="box", bounds=box)
                parts = rest
            for p in parts:
                self.walk(p, pol, ctx, owner)
            return
        flipped = [_bound(p, -pol, self.pos) for p in parts]
        if all(flipped):
            box = _box(flipped, self.pos)  # type: ignore[arg-type]
            if box is not None:
                self.add(node, owner, ctx, False, shape="box", bounds=box)
                return
        for p in parts:
            if ctx != "G" or _temporal(p):
                self.walk(p, pol, ctx, owner)


def _temporal(node: Formula) -> bool:
    return any(isinstance(n, Eventually | Always | Until) for n in node.walk())


def _half(owner: str, node: Until, side: str) -> str:
    """Generated names of an Until's sides (``U2_G``/``U2_F``; a label is kept as is)."""
    return owner if node.label else f"{owner}_{side}"


def _prefix(node: Formula) -> str:
    pol = 1
    while isinstance(node, Not):
        node, pol = node.operand, -pol
    if isinstance(node, Until):
        return "U"
    if isinstance(node, Always) and not isinstance(node.operand, Eventually):
        return "G" if pol > 0 else "F"
    if isinstance(node, Eventually):
        return "F" if pol > 0 else "G"
    return "F"


def spec_regions(phi: Formula, position_names) -> tuple[Region, ...]:
    """The regions the predicates of ``phi`` describe in the position plane (module doc).

    Parameters
    ----------
    phi : Formula
        The parsed formula (vector aliases such as ``p = [x, y]`` expanded).
    position_names : sequence of str
        The system's position signals, in plot order (``("x", "y")``); none: no regions.

    Returns
    -------
    tuple of Region
        In the order their predicates appear in the formula.

    Examples
    --------
    >>> from stlcontrol.stl.parser import parse
    >>> phi = parse("let goal = norm([x, y] - [6, 2]) <= 1; F[0, 9] goal & G[0, 9] (x >= 0)")
    >>> [(r.name, r.kind, r.shape) for r in spec_regions(phi, ("x", "y"))]
    [('goal', 'target', 'ball'), ('G2', 'safe', 'halfplane')]
    """
    pos = tuple(position_names or ())
    if not pos:
        return ()
    walk = _Walk(pos)
    for i, c in enumerate(conjuncts(phi), 1):
        if isinstance(c, Or) and _temporal(c) and not c.label:
            for j, branch in enumerate(c.operands):
                parts = conjuncts(branch)
                for k, part in enumerate(parts, 1):
                    key = f"{i}b{j}" + (f"_{k}" if len(parts) > 1 else "")
                    walk.walk(part, 1, None, _prefix(part) + key)
        else:
            walk.walk(c, 1, None, f"{_prefix(c)}{i}")
    return _named(walk.hits)


def _key(r: Region) -> tuple:
    return (r.shape, r.kind, tuple(sorted(r.geometry().items())))


def _named(hits: list[_Hit]) -> tuple[Region, ...]:
    """Final names: one region per owner keeps the owner's name, several are numbered; a
    region found twice is kept once, and a name given to two regions gets ``#2``, ..."""
    from dataclasses import replace

    by_owner: dict[str, list[Region]] = {}
    for h in hits:  # one binding used twice (F[0,2] R & F[5,6] R) is one region
        group = by_owner.setdefault(h.owner, [])
        if all(_key(r)[::2] != _key(h.region)[::2] for r in group):
            group.append(h.region)
    seen: set[tuple] = set()
    names: dict[str, int] = {}
    out = []
    for owner, group in by_owner.items():
        for k, r in enumerate(group, 1):
            if _key(r) in seen:
                continue
            seen.add(_key(r))
            name = owner if len(group) == 1 else f"{owner}_{k}"
            names[name] = names.get(name, 0) + 1
            if names[name] > 1:
                name = f"{name}#{names[name]}"
            out.append(replace(r, name=name))
    return tuple(out)


# ------------------------------------------------------------------ cross-check

def region_mismatch(given: Region, derived: Region, rtol: float = REGION_RTOL
                    ) -> tuple[str, object, object] | None:
    """The first field in which two descriptions of one region disagree, as (field, given
    value, derived value), or None when shape, centre/bounds/normal and size agree to
    ``rtol`` (relative to the larger number and the region's size; a half-plane is compared
    with its normal scaled to length 1)."""
    if given.shape != derived.shape:
        return "shape", given.shape, derived.shape
    g, d = given.geometry(), derived.geometry()
    if given.shape == "halfplane":
        g, d = _unit(given), _unit(derived)
    scale = _size(derived)
    for key in REGION_SHAPES[given.shape]:
        u, v = g[key], d[key]
        us = u if isinstance(u, tuple) else (u,)
        vs = v if isinstance(v, tuple) else (v,)
        if len(us) != len(vs) or not all(
                abs(p - q) <= rtol * max(abs(p), abs(q), scale)
                for p, q in zip(us, vs, strict=False)):
            return key, given.geometry()[key], derived.geometry()[key]
    return None


def _unit(r: Region) -> dict:
    n = math.hypot(*r.a)
    return {"a": tuple(v / n for v in r.a), "b": r.b / n}


def _size(r: Region) -> float:
    if r.shape == "ball":
        return r.radius
    if r.shape == "box":
        return max(hi - lo for lo, hi in zip(r.bounds[::2], r.bounds[1::2], strict=True))
    return 1.0


#: The affine and norm analyses of predicates, for other modules reading the same forms
#: (problems/spec_map.py maps them through a change of coordinates).
affine_form = _affine
norm_form = _norm_form
