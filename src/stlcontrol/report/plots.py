"""The paper's figures: trajectory with regions (Figs. 2-3), CBF value (Fig. 4a) and task
robustness over time (Fig. 4b-c), for one run or overlaid for several methods.

Regions are any objects with ``name``, ``kind`` ("target", "obstacle" or "safe") and
``shape``: ``ball`` (``center``, ``radius``), ``box`` (``bounds`` = [xmin, xmax, ymin,
ymax]) or ``halfplane`` (the set ``a'p <= b``, drawn clipped to the axes); objects without
``shape`` are balls. Without ``regions`` (None) a figure draws the regions of the run's spec
(:func:`stlcontrol.stl.shapes.spec_regions`). A system with one position coordinate is drawn
as position against time, with the regions' intervals shaded.

Every figure has a title, axis labels with units and its legend outside the data area.
Colours: targets green, obstacles red with a hatch, safe sets (workspaces) a dashed grey
outline that does not widen the view; the methods take distinct colours of the
Okabe-Ito colour-blind-safe palette without its red and green (``method_color``).

No backend is chosen here: ``result.plot()`` uses the user's (pyplot), and the files are drawn
on :class:`matplotlib.figure.Figure` objects made without pyplot (:func:`file_axes`), which
need no backend and open no window.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Patch, Polygon, Rectangle

TARGET_COLOR = "#2ca02c"
OBSTACLE_COLOR = "#d62728"
OBSTACLE_HATCH = "///"
SAFE_COLOR = "#555555"
COLORS = {"target": TARGET_COLOR, "obstacle": OBSTACLE_COLOR, "safe": SAFE_COLOR}
_KIND_LABELS = {"target": "target region", "obstacle": "obstacle",
                "safe": "safe set (stay inside)"}

#: Okabe-Ito palette (colour-blind safe), in the order methods and tasks take it.
OKABE_ITO = ("#0072B2", "#E69F00", "#CC79A7", "#000000", "#56B4E9", "#009E73", "#D55E00",
             "#F0E442")
#: Methods never take red or green (the obstacles' and targets' colours).
METHOD_COLORS = {"decomposition": "#0072B2", "cbf_only": "#E69F00", "robustness": "#CC79A7",
                 "milp": "#000000"}
_METHOD_CYCLE = ("#0072B2", "#E69F00", "#CC79A7", "#000000", "#56B4E9", "#F0E442")

#: Half-width of the square a half-plane is clipped to before the axes clip it.
_FAR = 1.0e4


def method_color(name: str, index: int = 0) -> str:
    """The colour of a method's curves: fixed for the shipped methods, else by position."""
    return METHOD_COLORS.get(name, _METHOD_CYCLE[index % len(_METHOD_CYCLE)])


def _axes(ax, figsize=(6, 5)):
    if ax is None:
        import matplotlib.pyplot as plt  # interactive use only: the user's backend

        # constrained layout makes room for the legends placed outside the axes, so that a
        # plain ``savefig`` (without bbox_inches="tight") keeps them inside the image
        _, ax = plt.subplots(figsize=figsize, layout="constrained")
    return ax


def file_axes(figsize, rows: int = 1, cols: int = 1):
    """A figure for a file (no pyplot, no backend) and its axes, as ``plt.subplots`` gives
    with ``squeeze=False``."""
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(rows, cols, squeeze=False)


def _shape(region) -> str:
    return getattr(region, "shape", "ball")


def _region_dim(region) -> int:
    shape = _shape(region)
    if shape == "box":
        return len(region.bounds) // 2
    if shape == "halfplane":
        return len(region.a)
    return len(region.center)


def _in_plane(region) -> bool:
    """Is the region drawable in the plane of the first two position coordinates? A
    half-plane whose normal has a component along a third coordinate is not a half-plane of
    that plane (nor is one with no component in it)."""
    if _region_dim(region) < 2:
        return False
    if _shape(region) == "halfplane":
        a = np.asarray(region.a, dtype=float)
        return bool(np.any(a[:2] != 0) and not np.any(a[2:] != 0))
    return True


def _style(region, first: set) -> dict:
    """Fill style of a region; the first region of each kind carries the legend label."""
    kind = region.kind if region.kind in COLORS else "target"
    label = "_nolegend_"
    if kind not in first:
        first.add(kind)
        label = _KIND_LABELS[kind]
    if kind == "safe":
        return {"fill": False, "edgecolor": SAFE_COLOR, "alpha": 0.8, "lw": 1.2, "ls": "--",
                "label": label}
    style = {"facecolor": COLORS[kind], "edgecolor": COLORS[kind], "alpha": 0.3, "lw": 1.0,
             "label": label}
    if kind == "obstacle":
        style["hatch"] = OBSTACLE_HATCH
    return style


def _regions_of(result, regions):
    """``regions``, or the regions of the run's spec when None."""
    if regions is not None:
        return regions
    from ..stl.shapes import spec_regions

    return spec_regions(result.spec, getattr(result.system, "position_names", ()) or ())


def clip_halfplane(a, b: float, box) -> np.ndarray:
    """Vertices of ``{p : a'p <= b}`` inside the rectangle ``box = (x0, x1, y0, y1)``.

    Sutherland-Hodgman with a single clipping edge; an empty array when the rectangle lies
    outside the half-plane.
    """
    x0, x1, y0, y1 = box
    a = np.asarray(a, dtype=float)
    rect = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    out = []
    for i in range(4):
        p, q = rect[i], rect[(i + 1) % 4]
        fp, fq = a @ p - b, a @ q - b
        if fp <= 0:
            out.append(p)
        if (fp < 0 < fq) or (fq < 0 < fp):
            out.append(p + fp / (fp - fq) * (q - p))
    return np.array(out).reshape(-1, 2)


def _far_box(a, b: float):
    a = np.asarray(a, dtype=float)
    foot = a * b / float(a @ a)
    return (foot[0] - _FAR, foot[0] + _FAR, foot[1] - _FAR, foot[1] + _FAR)


def draw_regions(ax, regions) -> None:
    """Draw the regions in the plane (balls, boxes, half-planes) with their names.

    Half-planes and safe sets are added without widening the axes limits (a workspace may
    be far larger than the path); call :func:`fit_halfplanes` and :func:`label_halfplanes`
    once the limits are final to show their edges and name the half-planes.
    """
    first: set = set()
    for r in regions or ():
        if not _in_plane(r):
            continue
        shape = _shape(r)
        style = _style(r, first)
        text_kw = {"fontsize": 8, "zorder": 5,
                   "bbox": {"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none",
                            "alpha": 0.75}}
        # add_artist: no autoscaling (a safe set must not widen the view)
        add = ax.add_artist if r.kind == "safe" else ax.add_patch
        if shape == "box":
            x0, x1, y0, y1 = r.bounds[:4]
            add(Rectangle((x0, y0), x1 - x0, y1 - y0, **style))
            ax.annotate(r.name, (x0, y1), xytext=(2, -2), textcoords="offset points",
                        ha="left", va="top", **text_kw)
        elif shape == "halfplane":
            poly = Polygon(clip_halfplane(r.a[:2], r.b, _far_box(r.a[:2], r.b)), **style)
            ax.add_artist(poly)  # add_artist: no autoscaling to the far clip box
        else:
            cx, cy = r.center[:2]
            add(Circle((cx, cy), r.radius, **style))
            # The name above the disc: task-time marks sit inside targets.
            ax.annotate(r.name, (cx, cy + r.radius), xytext=(0, 2), textcoords="offset points",
                        ha="center", va="bottom", **text_kw)


def _widened(lo: float, hi: float, edge: float) -> tuple[float, float]:
    """Limits (lo, hi) widened to show a strip of 5% of the span on both sides of a
    half-plane's boundary ``edge``; boundaries farther than one span from the view are left
    out (they would squash the data)."""
    span = hi - lo
    if not (lo - span <= edge <= hi + span):
        return lo, hi
    pad = 0.05 * span
    return min(lo, edge - pad), max(hi, edge + pad)


def fit_halfplanes(ax, regions) -> None:
    """Widen the limits so that axis-aligned half-planes near the data (walls) show as a
    strip, and the edges of safe boxes near the data show; other half-planes are only
    clipped to the view."""
    for r in regions or ():
        if _shape(r) == "box" and getattr(r, "kind", "") == "safe" and _region_dim(r) >= 2:
            for edge in r.bounds[0:2]:
                lo, hi = ax.get_xlim()
                ax.set_xlim(*_widened(lo, hi, edge))
            for edge in r.bounds[2:4]:
                lo, hi = ax.get_ylim()
                ax.set_ylim(*_widened(lo, hi, edge))
        if _shape(r) != "halfplane" or not _in_plane(r):
            continue
        a1, a2 = r.a[:2]
        if a2 == 0:
            lo, hi = ax.get_xlim()
            ax.set_xlim(*_widened(lo, hi, r.b / a1))
        elif a1 == 0:
            lo, hi = ax.get_ylim()
            ax.set_ylim(*_widened(lo, hi, r.b / a2))


def label_halfplanes(ax, regions) -> None:
    """Name each half-plane region at the centre of its visible part (if any is visible),
    written along the strip when the strip is tall and thin."""
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    for r in regions or ():
        if _shape(r) != "halfplane" or not _in_plane(r):
            continue
        poly = clip_halfplane(r.a[:2], r.b, (x0, x1, y0, y1))
        if len(poly) >= 3:
            cx, cy = poly.mean(axis=0)
            w = (poly[:, 0].max() - poly[:, 0].min()) / (x1 - x0)
            h = (poly[:, 1].max() - poly[:, 1].min()) / (y1 - y0)
            ax.annotate(r.name, (cx, cy), ha="center", va="center", fontsize=7, zorder=5,
                        rotation=90 if h > w else 0, clip_on=True)


def _region_legend_handles(regions, plane: bool = True) -> list:
    """Legend keys of the region kinds present (patches added with add_artist are not
    collected by matplotlib's legend); with ``plane``, of the regions drawn in the plane."""
    kinds = {r.kind for r in regions or () if not plane or _in_plane(r)}
    out = []
    if "target" in kinds:
        out.append(Patch(facecolor=TARGET_COLOR, edgecolor=TARGET_COLOR, alpha=0.3,
                         label="target region"))
    if "obstacle" in kinds:
        out.append(Patch(facecolor=OBSTACLE_COLOR, edgecolor=OBSTACLE_COLOR, alpha=0.3,
                         hatch=OBSTACLE_HATCH, label="obstacle"))
    if "safe" in kinds:
        out.append(Patch(fill=False, edgecolor=SAFE_COLOR, ls="--", label=_KIND_LABELS["safe"]))
    return out


def legend_outside(ax, extra=(), where: str = "right", ncol: int = 1):
    """The legend outside the data area (right of it, or below it), labels deduplicated."""
    handles, labels = ax.get_legend_handles_labels()
    seen = {}
    for h, lab in [*zip(handles, labels, strict=True), *((h, h.get_label()) for h in extra)]:
        if lab and not lab.startswith("_") and lab not in seen:
            seen[lab] = h
    if not seen:
        return None
    if where == "below":
        return ax.legend(seen.values(), seen.keys(), loc="upper center", fontsize=7,
                         bbox_to_anchor=(0.5, -0.2), ncol=ncol, frameon=False)
    return ax.legend(seen.values(), seen.keys(), loc="upper left", fontsize=7,
                     bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, frameon=False)


def _value_unit(result) -> str:
    """Unit of robustness values: metres when every predicate reads position signals only
    (then h is a distance, as for balls and half-planes with unit normals), else h's own."""
    from ..errors import STLError
    from ..stl.decompose import decompose

    pos = set(getattr(result.system, "position_names", ()) or ())
    try:
        tasks = decompose(result.spec, result.until).tasks
    except STLError:
        return "units of h"
    sigs = set().union(*(p.signals() for t in tasks for p in t.predicates)) if tasks else set()
    return "m" if pos and sigs and sigs <= pos else "units of h"


def _no_solution_note(result) -> str | None:
    info = getattr(result, "solver_info", None) or {}
    if info and info.get("has_solution") is False:
        return f"no solution ({info.get('status', 'no status')}): zero input applied"
    return None


def _title(what: str, result, note: bool) -> str:
    """``what (method)``, with a second line saying so when the method found no solution
    (its panel is otherwise blank: the robot stays at x0)."""
    text = _no_solution_note(result) if note else None
    return f"{what} ({result.controller_name})" + (f"\n{text}" if text else "")


#: Marker, colour and words of each decision kind: (marker, colour, legend words, short
#: label on the time axes). Okabe-Ito colours; "met" keeps the black star of the paper's
#: figures. Hollow markers for the ends of things (dwell end, recurrence visit).
DECISION_STYLE = {
    "met": ("*", "#000000", "met", "met"),
    "branch": ("D", "#CC79A7", "branch chosen", "branch"),
    "choice": ("d", "#009E73", "choice between tasks", "choice"),
    "commit": ("s", "#0072B2", "committed, dwell starts", "dwell"),
    "dwell_end": ("s", "#56B4E9", "dwell ends", "end"),
    "visit": ("o", "#E69F00", "recurrence visit", "visit"),
    "chain": ("P", "#E69F00", "recurrence chain complete", "chain"),
    "release": ("^", "#D55E00", "barrier released", "release"),
    "other": ("X", "#999999", "decision", "other"),
}
#: Kinds drawn without a number or legend entry of their own (see :func:`decision_marks`).
TANGENT_KINDS = ("tangent_on", "tangent_off")
#: Height of the strip marking the tangential term on a time axis, in axes fraction.
TANGENT_STRIP = 0.02
#: Hatches of the Eventually tasks' windows on the robustness figure, in task order: two
#: overlapping windows cross their hatches instead of mixing two fills.
WINDOW_HATCHES = ("//", "\\\\", "||", "--", "++", "xx")
#: Above this spread of the curves (max - min, in the values' units) the robustness figure
#: uses a symmetric-log y-axis, so that a far target's curve is drawn without flattening
#: the others.
SYMLOG_SPREAD = 40.0
#: Kinds not drawn (they stay in ``results.json``): the tour's pick of the next tied task
#: happens at the step the previous one is met (its star is there already), and a stall's
#: extra starting guesses are a solver matter.
UNDRAWN_KINDS = ("tour", "stall")


@dataclass(frozen=True)
class DecisionMark:
    """One supervisor decision to draw: its kind (a key of :data:`DECISION_STYLE`, or one of
    :data:`TANGENT_KINDS`), time, the task it is about and the legend text."""

    kind: str
    t: float
    task: str
    text: str


def classify_event(event, t: float) -> tuple[DecisionMark, ...]:
    """The marks of one supervisor event at time t.

    Structured events (:class:`~stlcontrol.control.supervisor.Event`) carry their kind; a
    reach-and-stay commitment gives two marks, the dwell's start (now) and its end. A plain
    string (another controller, an older run) is kind ``"other"`` with its text.
    """
    kind = getattr(event, "kind", "other")
    task = getattr(event, "task", "")
    if kind in UNDRAWN_KINDS:
        return ()
    if kind not in DECISION_STYLE and kind not in TANGENT_KINDS:
        kind = "other"
    if kind == "commit":
        end = getattr(event, "end", None)
        out = [DecisionMark("commit", t, task, str(event))]  # its text says when
        if end is not None:
            out.append(DecisionMark("dwell_end", float(end), task,
                                    f"{task} dwell ends at t = {float(end):g} s"))
        return tuple(out)
    if kind == "release":
        return (DecisionMark(kind, t, task, f"{task} released at t = {t:g} s"),)
    if kind == "choice":
        return (DecisionMark(kind, t, task, str(event).split(" (")[0]),)
    if kind == "branch":
        branch = str(event).split(" (")[0]  # "X pursues branch 1": the distances stay in JSON
        return (DecisionMark(kind, t, task, f"{branch} at t = {t:g} s"),)
    if kind == "visit":
        return (DecisionMark(kind, t, task, str(event).split(",")[0]),)
    return (DecisionMark(kind, t, task, str(event) if kind == "chain" or kind == "other"
                         else f"{event} at t = {t:g} s"),)


def met_text(name: str, tt) -> str:
    """Legend words of an Eventually task met inside its window: ``name met at t = ... s``
    when the robot arrived inside the window, else ``name counts from t = a s (entered at
    t = e s)``: the region was entered before the window opened, and the task counts as met
    from the window's first sample on (``tt`` a :class:`~stlcontrol.sim.metrics.TaskTime`)."""
    sat, entry = float(tt.satisfied_at), tt.first_entry
    if entry is not None and float(entry) < sat - 1e-9:
        return f"{name} counts from t = {sat:g} s (entered at t = {float(entry):g} s)"
    return f"{name} met at t = {sat:g} s"


def decision_marks(result) -> tuple[DecisionMark, ...]:
    """Every decision of a run in time order: the Eventually tasks met inside their windows
    (measured on the trajectory, so every method has them) and the supervisor's events of
    each step (:func:`classify_event`); times past the end of the run are left out."""
    out = [DecisionMark("met", float(tt.satisfied_at), name, met_text(name, tt))
           for name, tt in result.metrics.task_times.items() if tt.satisfied_at is not None]
    for t, info in zip(result.times, result.steps, strict=False):
        for event in getattr(info, "events", ()):
            out.extend(classify_event(event, float(t)))
    # a reach-and-stay task is drawn as its commitment and the dwell's end: the measured
    # "met" (the region entered, possibly before the commitment margin) would be a third mark
    committed = {m.task for m in out if m.kind == "commit"}
    end = float(result.times[-1]) + 1e-9
    keep = (m for m in out if m.t <= end and not (m.kind == "met" and m.task in committed))
    # stable sort: at equal times, met first (a release or commitment follows from it)
    return tuple(sorted(keep, key=lambda m: m.t))


def _numbered(marks) -> list[tuple[int, DecisionMark]]:
    """(legend number, mark) of the marks that get a number (all but the tangential term)."""
    return list(enumerate((m for m in marks if m.kind not in TANGENT_KINDS), 1))


def _sample(result, t: float) -> int:
    return int(np.argmin(np.abs(np.asarray(result.times) - t)))


def _draw_decisions(ax, result, xy, extent: float) -> None:
    """Decision markers at the robot's position (``xy(k)`` of sample k), numbered in time
    order with one legend entry each; the tangential term switched on as a thin unnumbered
    marker (it can toggle many times in front of one obstacle: a numbered entry per toggle
    would push the decisions out of the legend)."""
    marks = decision_marks(result)
    numbered = _numbered(marks)
    placed: list[tuple[float, float]] = []
    for i, m in numbered:
        marker, color, _, _ = DECISION_STYLE[m.kind]
        k = _sample(result, m.t)
        x, y = xy(k)
        hollow = m.kind in ("dwell_end", "visit")
        ax.plot(x, y, marker, color=color, mfc="none" if hollow else color, mec=color,
                ms=9 if m.kind == "met" else 6, zorder=4, ls="none", label=f"({i}) {m.text}")
        # numbers of marks within 5% of the path's extent of each other: side by side
        stack = sum(1 for px, py in placed if np.hypot(px - x, py - y) <= 0.05 * extent)
        placed.append((x, y))
        ax.annotate(str(i), (x, y), xytext=(4 + 8 * stack, -10), textcoords="offset points",
                    fontsize=7, fontweight="bold", zorder=5)
    tangent = [m for m in marks if m.kind == "tangent_on"]
    for j, m in enumerate(tangent):
        x, y = xy(_sample(result, m.t))
        ax.plot(x, y, "x", color="0.4", ms=4, mew=0.8, zorder=4, ls="none",
                label="tangential term on" if j == 0 else "_nolegend_")


def _tangent_spans(result, marks) -> list[tuple[float, float]]:
    """Intervals during which the tangential term was on."""
    spans, start = [], None
    for m in marks:
        if m.kind == "tangent_on" and start is None:
            start = m.t
        elif m.kind == "tangent_off" and start is not None:
            spans.append((start, m.t))
            start = None
    if start is not None:
        spans.append((start, float(result.times[-1])))
    return spans


def draw_decision_lines(ax, result) -> None:
    """Vertical lines at the decisions' times on a time axis, each with its number (as on the
    trajectory) and a short word at the top; one legend entry per kind. The tangential term
    is a light band while it is on."""
    marks = decision_marks(result)
    span = float(result.times[-1] - result.times[0]) or 1.0
    last: list[float] = []
    for i, m in _numbered(marks):
        _, color, words, short = DECISION_STYLE[m.kind]
        ax.axvline(m.t, color=color, ls=":", lw=1.0, zorder=2, label=f"decision: {words}")
        # labels of lines closer than 4% of the run stack downwards
        stack = sum(1 for s in last if m.t - s < 0.04 * span)
        last.append(m.t)
        # left of its line near the end of the run (the legend starts right of the axes)
        right = m.t - float(result.times[0]) > 0.9 * span
        ax.annotate(f"{i} {short}", (m.t, 1.0), xycoords=("data", "axes fraction"),
                    xytext=(-2 if right else 2, -3 - 8 * stack), textcoords="offset points",
                    fontsize=6, color=color, va="top", ha="right" if right else "left",
                    zorder=5)
    for j, (a, b) in enumerate(_tangent_spans(result, marks)):
        # a strip along the bottom edge, not a full-height band: it stays readable where it
        # overlaps the task windows (drawn as hatched outlines)
        ax.axvspan(a, b, ymin=0.0, ymax=TANGENT_STRIP, facecolor="0.55", lw=0,
                   label="tangential term on" if j == 0 else "_nolegend_")


#: The short axis of a trajectory figure spans at least this fraction of the long one (a
#: straight path would otherwise give an equal-aspect sliver with colliding tick labels).
MIN_ASPECT_FRACTION = 1.0 / 3.0
#: Colour and markers of the samples where an Always task is violated (one marker per task).
VIOLATION_COLOR = "#D55E00"
VIOLATION_MARKERS = ("o", "s", "D", "v", "p", "h")


def pad_short_axis(ax, fraction: float = MIN_ASPECT_FRACTION) -> None:
    """Widen the shorter of the two axis ranges, about its centre, to at least ``fraction``
    of the longer one."""
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    wx, wy = x1 - x0, y1 - y0
    if wy < fraction * wx:
        c, h = 0.5 * (y0 + y1), 0.5 * fraction * wx
        ax.set_ylim(c - h, c + h)
    elif wx < fraction * wy:
        c, h = 0.5 * (x0 + x1), 0.5 * fraction * wy
        ax.set_xlim(c - h, c + h)


def violation_masks(result) -> dict[str, np.ndarray]:
    """Per task that keeps an Always: the samples where it is violated, by the rules of the
    metrics (:func:`stlcontrol.sim.metrics.violations_by_task` counts these masks); empty
    outside the decomposition's fragment."""
    from ..errors import FragmentError
    from ..sim.metrics import _task_masks

    try:
        return _task_masks(result.spec, result.trace(), result.dt, result.until)
    except FragmentError:
        return {}


def draw_violations(ax, result, xy) -> None:
    """Mark the samples where an Always task is violated (``xy(mask)`` gives their
    coordinates, two or three arrays), one legend entry per violated task with the count of
    samples."""
    masks = [(n, m) for n, m in violation_masks(result).items() if np.any(m)]
    for j, (name, mask) in enumerate(masks):
        ax.plot(*xy(np.asarray(mask, bool)), ls="none",
                marker=VIOLATION_MARKERS[j % len(VIOLATION_MARKERS)],
                mfc="none", mec=VIOLATION_COLOR, ms=4, mew=0.9, zorder=4,
                label=f"{name} violated ({int(np.sum(mask))} samples)")


def _projection_note(result) -> str:
    """``x-y projection of (x, y, z)`` for a system with more than two position states."""
    names = tuple(result.system.position_names)
    return f"{names[0]}-{names[1]} projection of ({', '.join(names)})" if len(names) > 2 else ""


def plot_trajectory(result, ax=None, regions=None, label=None, color=None, marks=True,
                    legend=True, index: int = 0, note: bool = True):
    """Path in the plane with the regions, the times each Eventually task was met and the
    samples where an Always task is violated.

    A system with one position coordinate is drawn as position against time instead (with
    the regions' intervals shaded); a system without declared positions draws its states.
    A system with three or more position coordinates is drawn in 3-D
    (:func:`plot_trajectory_3d`) on new axes or on 3-D axes given; on 2-D axes (the
    comparison's overlay) it is drawn as the projection on its first two coordinates, said
    so in the title.
    """
    regions = _regions_of(result, regions)
    pos = result.positions()
    if pos is None or pos.shape[1] < 2:
        return plot_position_time(result, ax=ax, regions=regions, label=label, color=color,
                                  marks=marks, legend=legend, index=index, note=note)
    if pos.shape[1] >= 3 and (ax is None or getattr(ax, "name", "") == "3d"):
        return plot_trajectory_3d(result, ax=ax, regions=regions, label=label, color=color,
                                  marks=marks, legend=legend, index=index, note=note)
    ax = _axes(ax)
    name = label or result.controller_name
    color = color or method_color(result.controller_name, index)
    draw_regions(ax, regions)
    ax.plot(pos[:, 0], pos[:, 1], lw=1.5, label=name, color=color, zorder=3)
    ax.plot(pos[0, 0], pos[0, 1], "o", color="k", ms=4, label="start", zorder=4)
    if marks:
        _draw_decisions(ax, result, lambda k: (pos[k, 0], pos[k, 1]),
                        float(np.ptp(pos[:, :2], axis=0).max()))
        draw_violations(ax, result, lambda m: (pos[m, 0], pos[m, 1]))
    ax.set_aspect("equal")
    ax.margins(0.08)  # room for the region names written above the discs
    ax.autoscale_view()
    pad_short_axis(ax)
    names = result.system.position_names
    ax.set_xlabel(f"{names[0]} [m]")
    ax.set_ylabel(f"{names[1]} [m]")
    proj = _projection_note(result)
    ax.set_title(_title("trajectory", result, note) + (f"\n{proj}" if proj else ""))
    ax.grid(alpha=0.3)
    fit_halfplanes(ax, regions)
    label_halfplanes(ax, regions)
    if legend:
        legend_outside(ax, _region_legend_handles(regions))
    return ax


def _sphere(ax, center, radius: float, color: str) -> None:
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 24), np.linspace(0, np.pi, 12))
    ax.plot_surface(center[0] + radius * np.cos(u) * np.sin(v),
                    center[1] + radius * np.sin(u) * np.sin(v),
                    center[2] + radius * np.cos(v), color=color, alpha=0.25, lw=0,
                    shade=False)


def _box_edges(ax, bounds, color: str, ls: str) -> None:
    lo, hi = np.asarray(bounds[0::2][:3], float), np.asarray(bounds[1::2][:3], float)
    corners = np.array([[(lo, hi)[i][0], (lo, hi)[j][1], (lo, hi)[k][2]]
                        for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    for a in range(8):
        for b in range(a + 1, 8):
            if np.sum(np.abs(corners[a] - corners[b]) > 0) == 1:  # an edge: one coordinate
                ax.plot(*zip(corners[a], corners[b], strict=True), color=color, lw=0.8,
                        ls=ls)


def plot_trajectory_3d(result, ax=None, regions=None, label=None, color=None, marks=True,
                       legend=True, index: int = 0, note: bool = True):
    """The path of a system with three position coordinates in 3-D axes (mplot3d): balls as
    translucent spheres, boxes as their edges (half-spaces are not drawn), the start, the
    times the Eventually tasks were met (stars, numbered in the legend as on the plane) and
    the samples where an Always task is violated."""
    regions = _regions_of(result, regions)
    pos = result.positions()
    if ax is None:
        import matplotlib.pyplot as plt  # interactive use only: the user's backend

        fig = plt.figure(figsize=(7, 5.5), layout="constrained")
        ax = fig.add_subplot(projection="3d")
    name = label or result.controller_name
    color = color or method_color(result.controller_name, index)
    kinds = set()
    for r in regions or ():
        if _region_dim(r) < 3 or _shape(r) == "halfplane":
            continue
        c = COLORS.get(r.kind, TARGET_COLOR)
        kinds.add(r.kind)
        if _shape(r) == "box":
            _box_edges(ax, r.bounds, c, "--" if r.kind == "safe" else "-")
        else:
            _sphere(ax, r.center, r.radius, c)
            ax.text(r.center[0], r.center[1], r.center[2] + r.radius, r.name, fontsize=7,
                    ha="center", va="bottom")
    ax.plot(pos[:, 0], pos[:, 1], pos[:, 2], lw=1.5, color=color, label=name)
    ax.plot([pos[0, 0]], [pos[0, 1]], [pos[0, 2]], "o", color="k", ms=4, label="start")
    if marks:
        for i, m in _numbered(decision_marks(result)):
            marker, mcolor, _, _ = DECISION_STYLE[m.kind]
            k = _sample(result, m.t)
            ax.plot([pos[k, 0]], [pos[k, 1]], [pos[k, 2]], marker, color=mcolor, ls="none",
                    ms=9 if m.kind == "met" else 6, label=f"({i}) {m.text}")
        draw_violations(ax, result, lambda msk: (pos[msk, 0], pos[msk, 1], pos[msk, 2]))
    names = result.system.position_names
    ax.set_xlabel(f"{names[0]} [m]")
    ax.set_ylabel(f"{names[1]} [m]")
    ax.set_zlabel(f"{names[2]} [m]")
    ax.set_title(_title("trajectory", result, note))
    if legend:
        legend_outside(ax, [h for h in _region_legend_handles(regions, plane=False)
                            if h.get_label() in {_KIND_LABELS[k] for k in kinds}])
    return ax


#: Margin around the regions and starts framed by the comparison figure, as a fraction of
#: the frame's larger side.
FRAME_MARGIN = 0.1
#: A comparison frames the regions when a path reaches farther than this fraction of the
#: frame's larger side outside it; otherwise the view holds every path.
FRAME_SLACK = 0.25


def region_frame(regions, starts) -> tuple[float, float, float, float] | None:
    """(x0, x1, y0, y1) of the bounded regions that are not safe sets (balls, boxes) and the
    start points; None when there is no such region."""
    xs, ys = [], []
    for r in regions or ():
        if _region_dim(r) < 2 or r.kind == "safe":
            continue
        if _shape(r) == "box":
            xs += list(r.bounds[0:2])
            ys += list(r.bounds[2:4])
        elif _shape(r) == "ball":
            xs += [r.center[0] - r.radius, r.center[0] + r.radius]
            ys += [r.center[1] - r.radius, r.center[1] + r.radius]
    if not xs:
        return None
    for p in starts:
        xs.append(float(p[0]))
        ys.append(float(p[1]))
    return min(xs), max(xs), min(ys), max(ys)


def framed_limits(frame, margin: float = FRAME_MARGIN):
    """The frame widened by ``margin`` times its larger side on every edge."""
    x0, x1, y0, y1 = frame
    m = margin * max(x1 - x0, y1 - y0, 1e-9)
    return x0 - m, x1 + m, y0 - m, y1 + m


def frame_paths(ax, paths: dict, regions, note: str = "below") -> list[str]:
    """Frame a comparison on the regions and starts when a path goes far outside them.

    ``paths`` maps a method name to its (K, 2) positions and colour. When every path stays
    within :data:`FRAME_SLACK` of the frame, nothing changes. Otherwise the limits become the
    frame plus :data:`FRAME_MARGIN`, each path that leaves gets an arrow at the point where it
    crosses the frame's edge, and a note "path leaves the frame: NAME" goes under the axes
    (``note="below"``) or on a second line of the title (``note="title"``). Returns the names
    of the paths that leave.
    """
    frame = region_frame(regions, [p[0] for p, _ in paths.values() if len(p)])
    if frame is None:
        return []
    x0, x1, y0, y1 = frame
    slack = FRAME_SLACK * max(x1 - x0, y1 - y0)
    far = [n for n, (p, _) in paths.items() if len(p) and (
        p[:, 0].min() < x0 - slack or p[:, 0].max() > x1 + slack
        or p[:, 1].min() < y0 - slack or p[:, 1].max() > y1 + slack)]
    if not far:
        return []
    lx0, lx1, ly0, ly1 = framed_limits(frame)
    ax.set_xlim(lx0, lx1)
    ax.set_ylim(ly0, ly1)
    for name in far:
        p, color = paths[name]
        inside = ((p[:, 0] >= lx0) & (p[:, 0] <= lx1) & (p[:, 1] >= ly0) & (p[:, 1] <= ly1))
        exits = np.flatnonzero(inside[:-1] & ~inside[1:])
        for k in exits:
            a, b = p[k], p[k + 1]
            # the arrow points from the last sample inside along the path's direction
            d = (b - a) / (np.linalg.norm(b - a) or 1.0)
            ax.annotate("", xy=(a[0], a[1]), xytext=(a[0] - 0.04 * (lx1 - lx0) * d[0],
                                                   a[1] - 0.04 * (ly1 - ly0) * d[1]),
                        arrowprops={"arrowstyle": "-|>", "color": color, "lw": 1.5},
                        zorder=6, annotation_clip=False)
    text = "path leaves the frame: " + ", ".join(far)
    if note == "title":  # the space under the axes holds a legend
        ax.set_title(f"{ax.get_title()}\n{text}")
    else:
        ax.text(0.5, -0.13, text, transform=ax.transAxes, ha="center", va="top", fontsize=8,
                color="0.2")
    return far


def _draw_intervals(ax, regions, names) -> None:
    """1-D regions as horizontal bands: balls [c - r, c + r], boxes [lo, hi], half-lines."""
    first: set = set()
    bounded = []
    for r in regions or ():
        if _region_dim(r) != 1:
            continue
        shape = _shape(r)
        if shape == "halfplane":
            continue
        lo, hi = (r.bounds[0], r.bounds[1]) if shape == "box" else (
            r.center[0] - r.radius, r.center[0] + r.radius)
        ax.axhspan(lo, hi, **_style(r, first))
        bounded.append((r.name, hi))
    ax.autoscale_view()
    y0, y1 = ax.get_ylim()
    for r in regions or ():
        if _region_dim(r) == 1 and _shape(r) == "halfplane":
            y0, y1 = _widened(y0, y1, r.b / r.a[0])
    for r in regions or ():
        if _region_dim(r) != 1 or _shape(r) != "halfplane":
            continue
        edge = r.b / r.a[0]
        lo, hi = (-_FAR, edge) if r.a[0] > 0 else (edge, _FAR)
        rect = Rectangle((0, lo), 1, hi - lo, transform=ax.get_yaxis_transform(),
                         **_style(r, first))
        ax.add_artist(rect)  # unbounded: must not widen the limits
        vis = (max(lo, y0), min(hi, y1))
        if vis[0] < vis[1]:
            bounded.append((r.name, vis[1]))
    ax.set_ylim(y0, y1)
    for rname, top in bounded:
        ax.annotate(rname, (0.01, top), xycoords=("axes fraction", "data"), xytext=(0, -2),
                    textcoords="offset points", ha="left", va="top", fontsize=8)


def plot_position_time(result, ax=None, regions=None, label=None, color=None, marks=True,
                       legend=True, index: int = 0, note: bool = True):
    """Position against time (systems with one position coordinate, or none declared)."""
    ax = _axes(ax, (7, 3.5))
    regions = _regions_of(result, regions)
    pos = result.positions()
    if pos is not None and pos.shape[1] >= 1:
        names, unit = tuple(result.system.position_names)[:1], "m"
        values = pos[:, :1]
    else:
        names, unit = tuple(result.system.state_names), "state units"
        values = result.states
    color = color or method_color(result.controller_name, index)
    name = label or result.controller_name
    for j, sname in enumerate(names):
        lab = name if len(names) == 1 else f"{name}: {sname}"
        ax.plot(result.times, values[:, j], lw=1.5, color=color, label=lab, zorder=3,
                ls=("-", "--", ":", "-.")[j % 4])
    if marks and values.shape[1] == 1:
        _draw_decisions(ax, result, lambda k: (result.times[k], values[k, 0]),
                        float(max(np.ptp(result.times), np.ptp(values[:, 0]))))
    _draw_intervals(ax, regions, names)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"{names[0]} [{unit}]" if len(names) == 1 else f"state [{unit}]")
    ax.set_title(_title("position over time", result, note))
    ax.grid(alpha=0.3)
    if legend:
        legend_outside(ax, _region_legend_handles([r for r in regions or ()
                                                   if _region_dim(r) == 1], plane=False))
    return ax


def _why_no_cbf(result) -> str:
    from ..errors import STLError
    from ..stl.decompose import decompose

    try:
        always = decompose(result.spec, result.until).always
    except STLError:
        return "(the spec is outside the decomposition's fragment)"
    return "(this method enforces no CBF)" if always else "(the spec has no Always task)"


def draw_solver_marks(ax, result) -> None:
    """Mark on a time axis the control steps whose solve failed (red crosses) and those
    whose first solve was retried (orange triangles; filled when the step is a success only
    by the retry), along the bottom edge of the axes."""
    steps = getattr(result, "steps", ())
    times = np.asarray(result.times)[:len(steps)]
    groups = (
        ([not s.success for s in steps], dict(marker="x", color="#D55E00", ls="none", ms=6),
         "solver failure"),
        ([bool(getattr(s, "rescued", False)) for s in steps],
         dict(marker="^", color="#E69F00", ls="none", ms=6), "success only by a cold retry"),
        ([bool(getattr(s, "retry_reason", None)) and not getattr(s, "rescued", False)
          and s.success for s in steps],
         dict(marker="^", mfc="none", color="#E69F00", ls="none", ms=6),
         "warm solve retried (slack)"),
    )
    for mask, style, label in groups:
        hit = np.flatnonzero(mask)
        if hit.size:
            ax.plot(times[hit], np.full(hit.size, 0.03), transform=ax.get_xaxis_transform(),
                    clip_on=False, label=f"{label} ({hit.size} steps)", **style)


def plot_cbf(result, ax=None, regions=None, legend=True, index: int = 0, marks: bool = True):
    """Composed CBF b(x, t) along the run (gaps where no Always task is active); a method
    without CBF rows gets a note instead of empty axes."""
    ax = _axes(ax, (7, 3))
    vals = result.cbf_values()
    unit = _value_unit(result)
    ax.set_title(f"composed CBF ({result.controller_name})")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"b(x, t) [{unit}]")
    ax.set_xlim(result.times[0], result.times[-1])
    if vals.size == 0 or not np.any(np.isfinite(vals)):
        ax.text(0.5, 0.5, "no CBF rows\n" + _why_no_cbf(result),
                transform=ax.transAxes, ha="center", va="center", fontsize=9, color="0.3")
        ax.set_yticks([])
        return ax
    ax.plot(result.times[:-1], vals, lw=1.2, color=method_color(result.controller_name, index),
            label="b(x, t) of the active Always tasks")
    ax.axhline(0, color="k", lw=0.8, label="b = 0 (boundary of the safe set)")
    if marks:
        draw_decision_lines(ax, result)
        draw_solver_marks(ax, result)
    ax.grid(alpha=0.3)
    if legend:
        legend_outside(ax)
    return ax


def task_label(task) -> str:
    """Legend name of a task: its name, then its operator and window once
    (``reach1: F[40, 60]``, ``G2: G[0, 8]``; a task named ``F1`` is not ``F F1``)."""
    op = "F" if task.kind == "eventually" else "G"
    return f"{task.name}: {op}[{task.a:g}, {task.b:g}]"


def robustness_limits(curves) -> tuple[float, float, bool]:
    """y-limits that show every finite value of every curve, and whether the axis should be
    symmetric-log (the spread exceeds :data:`SYMLOG_SPREAD`). The range always includes
    [-3, 3] around 0 so that the zero line and small values stay readable."""
    finite = [r[np.isfinite(r)] for r in curves if np.any(np.isfinite(r))]
    lo = min([-3.0, *(float(f.min()) for f in finite)])
    hi = max([3.0, *(float(f.max()) for f in finite)])
    log = hi - lo > SYMLOG_SPREAD
    if log:  # symlog: pad by a factor, not by a fraction of a huge span
        return lo * 1.3 if lo < 0 else lo, hi * 1.3 if hi > 0 else hi, True
    pad = 0.05 * (hi - lo)
    return lo - pad, hi + pad, False


def plot_robustness(result, ax=None, regions=None, legend=True, index: int = 0,
                    legend_where: str = "right", marks: bool = True):
    """rho(psi_i, t) of every task (F solid, G dashed), each Eventually task's window a
    hatched outline in the task's colour (Always windows are given in the labels).

    Every curve is drawn in full: the y-axis is linear, or symmetric-log when the values
    spread over more than :data:`SYMLOG_SPREAD` (a far target, a MILP's long detour).
    """
    from ..stl.decompose import decompose

    ax = _axes(ax, (7, 3.5))
    dec = decompose(result.spec, result.until)
    curves = result.task_robustness()
    n_f = 0
    for j, ((_, rho), task) in enumerate(zip(curves.items(), dec.tasks, strict=True)):
        color = OKABE_ITO[j % len(OKABE_ITO)]
        eventually = task.kind == "eventually"
        ax.plot(result.times, rho, lw=1.2, color=color, ls="-" if eventually else "--",
                label=task_label(task))
        if eventually:
            ax.axvspan(task.a, task.b, facecolor="none", edgecolor=color, lw=0.8,
                       hatch=WINDOW_HATCHES[n_f % len(WINDOW_HATCHES)], alpha=0.3,
                       label=f"window of {task.name}")
            n_f += 1
    ax.axhline(0, color="k", lw=0.8)
    if marks:
        draw_decision_lines(ax, result)
        draw_solver_marks(ax, result)
    lo, hi, log = robustness_limits(list(curves.values()))
    if log:
        ax.set_yscale("symlog", linthresh=1.0)
    ax.set_ylim(lo, hi)
    ax.set_xlim(result.times[0], result.times[-1])
    ax.set_xlabel("t [s]")
    scale = ", symlog scale" if log else ""
    ax.set_ylabel(f"rho(psi, t) [{_value_unit(result)}]{scale}")
    ax.set_title(f"task robustness ({result.controller_name})")
    ax.grid(alpha=0.3)
    if legend:
        legend_outside(ax, where=legend_where, ncol=2 if legend_where == "below" else 1)
    return ax


def _save(fig, path, dpi=110) -> Path:
    from ..outputs import save_figure

    # bbox_inches="tight" keeps the legends placed outside the axes inside the image.
    return save_figure(fig, path, dpi=dpi, bbox_inches="tight")


def save_run_figures(result, outdir, regions=None) -> list:
    """Write trajectory.png, cbf.png and robustness.png to ``outdir``; return the paths."""
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    paths = []
    for kind, fn, size in (("trajectory", plot_trajectory, (6, 5)), ("cbf", plot_cbf, (7, 3)),
                           ("robustness", plot_robustness, (7, 3.5))):
        if kind == "trajectory" and _is_1d(result):
            size = (7, 3.5)
        if kind == "trajectory" and _is_3d(result):
            fig = Figure(figsize=(7, 5.5))
            plot_trajectory_3d(result, ax=fig.add_subplot(projection="3d"), regions=regions)
            paths.append(_save(fig, outdir / f"{kind}.png"))
            continue
        fig, axes = file_axes(size)
        fn(result, ax=axes[0][0], regions=regions)
        paths.append(_save(fig, outdir / f"{kind}.png"))
    return paths


def _is_3d(result) -> bool:
    pos = result.positions()
    return pos is not None and pos.shape[1] >= 3


def _is_1d(result) -> bool:
    pos = result.positions()
    return pos is None or pos.shape[1] < 2


def _paths(results: dict) -> dict:
    """Method name -> (positions in the plane, colour) of the results drawn in the plane."""
    out = {}
    for i, (name, r) in enumerate(results.items()):
        pos = r.positions()
        if pos is not None and pos.shape[1] >= 2:
            out[name] = (pos[:, :2], method_color(r.controller_name, i))
    return out


def plot_trajectories(results: dict, ax=None, regions=None):
    """Every method's path overlaid on the regions (method name -> SimulationResult).

    When one path goes far outside the regions and the starts, the view frames them instead
    and the path is marked where it leaves (:func:`frame_paths`).
    """
    ax = _axes(ax, (6.5, 6))
    if results:
        regions = _regions_of(next(iter(results.values())), regions)
    draw_regions(ax, regions)
    notes = []
    for i, r in enumerate(results.values()):
        # The methods' notes go under the axes, not stacked in the title.
        plot_trajectory(r, ax=ax, regions=(), marks=False, legend=False, index=i, note=False)
        if _no_solution_note(r):
            notes.append(f"{r.controller_name}: {_no_solution_note(r)}")
    far = frame_paths(ax, _paths(results), regions)
    if notes:
        ax.text(0.5, -0.18 if far else -0.12, "\n".join(notes), transform=ax.transAxes,
                ha="center", va="top", fontsize=8)
    ax.set_title("trajectories of every method")
    fit_halfplanes(ax, regions)
    label_halfplanes(ax, regions)
    legend_outside(ax, _region_legend_handles(regions))
    return ax


def save_comparison_figures(results: dict, outdir, regions=None) -> list:
    """trajectories.png (every method's path overlaid) and panels.png (one column per
    method: trajectory, CBF value, task robustness); return the paths."""
    outdir = Path(outdir)
    if results:
        regions = _regions_of(next(iter(results.values())), regions)
    fig, axs = file_axes((6.5, 6))
    plot_trajectories(results, ax=axs[0][0], regions=regions)
    paths = [_save(fig, outdir / "trajectories.png")]
    n = len(results)
    fig, axes = file_axes((4.6 * n, 13), 3, n)
    for col, (k, r) in enumerate(results.items()):
        plot_trajectory(r, ax=axes[0][col], regions=regions, index=col, legend=False)
        frame_paths(axes[0][col], _paths({k: r}), regions, note="title")
        legend_outside(axes[0][col], _region_legend_handles(regions), where="below")
        plot_cbf(r, ax=axes[1][col], index=col, legend=False)
        legend_outside(axes[1][col], where="below")
        plot_robustness(r, ax=axes[2][col], index=col, legend_where="below")
    fig.suptitle("per method: trajectory, composed CBF, task robustness")
    fig.tight_layout()
    paths.append(_save(fig, outdir / "panels.png", dpi=100))
    return paths
