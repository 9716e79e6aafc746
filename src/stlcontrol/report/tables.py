"""The paper's Table I, in one place: rows of (label, CSV key, cells per method), and the list
of settings in which a method differs from the decomposition.

:mod:`stlcontrol.cli` renders the rows with rich, :mod:`stlcontrol.report.compare` writes
them to ``comparison.csv``; both read :func:`table_rows`, so the two cannot drift apart.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class TableRow:
    """One row of Table I.

    Attributes
    ----------
    label : str
        Text for the printed table.
    key : str
        Key in ``comparison.csv`` (dotted like the JSON keys).
    shown : tuple of str
        One cell per method for the printed table.
    exact : tuple of str
        One cell per method for the CSV file (more digits; empty for a missing value).
    """

    label: str
    key: str
    shown: tuple[str, ...]
    exact: tuple[str, ...]


def _fmt(v, spec: str, missing: str) -> str:
    return missing if v is None else format(v, spec)


def _total_time(r) -> float:
    return r.metrics.total_time_s


#: (label, csv key, value of a result, printed format, CSV format)
_METRIC_ROWS: tuple[tuple[str, str, Callable, str, str], ...] = (
    ("satisfied", "satisfied", lambda r: r.metrics.satisfied, "", ""),
    ("distance", "distance", lambda r: r.metrics.distance, ".3f", ".6g"),
    ("violating samples", "violating_samples", lambda r: r.metrics.violating_samples, "d",
     "d"),
    ("violating time [s]", "violating_time_s", lambda r: r.metrics.violating_time_s, "g",
     "g"),
    ("rho(phi) at t=0", "robustness.standard", lambda r: r.metrics.robustness["standard"],
     ".4f", ".6g"),
    ("rho(phi), paper's Until", "robustness.paper", lambda r: r.metrics.robustness["paper"],
     ".4f", ".6g"),
    ("rho_o score", "robustness.observable", lambda r: r.metrics.robustness["observable"],
     ".4f", ".6g"),
    ("solve time median [ms]", "solve_time_ms.median",
     lambda r: r.metrics.solve_time_ms["median"], ".2f", ".4g"),
    ("solve time p99 [ms]", "solve_time_ms.p99", lambda r: r.metrics.solve_time_ms["p99"],
     ".2f", ".4g"),
    ("total time [s]", "total_time_s", _total_time, ".2f", ".4g"),
    ("solver failures", "solver_failures", lambda r: r.metrics.solver_failures, "d", "d"),
    ("solver retries", "solver_retries", lambda r: r.metrics.solver_retries, "d", "d"),
    ("max CBF slack", "max_slack", lambda r: max(r.metrics.max_slack, 0.0), ".2g", ".4g"),
)


def per_step_solves(result) -> bool:
    """Does the method solve a program at most control steps? The MILP plans once (or every
    few steps in its receding-horizon mode) and reports 0 s on the other steps, so its
    per-step times would print as 0.00 ms; the table prints "n/a" for it instead."""
    steps = result.steps
    return bool(steps) and 2 * sum(s.solve_time_s > 0 for s in steps) > len(steps)


def table_rows(results: dict) -> list[TableRow]:
    """Table I rows for ``results`` (method name -> SimulationResult), one cell per method.

    Task times first (when each Eventually task was met inside its window, and when its
    region was first entered at all; "not met" and "never" when it was not), then the
    trajectory's measurements, then times (the per-step solve times "n/a" for a method that
    does not solve at most steps, :func:`per_step_solves`; other missing values "n/a"). A MILP
    result with ``solver_info["time_to_first_plan_s"]`` adds the row "time to first plan".
    """
    runs = list(results.values())
    rows: list[TableRow] = []
    if not runs:  # no method ran: no rows (the CLI refuses an empty comparison before this)
        return rows
    first = runs[0]
    for task in first.metrics.task_times:
        for key, label in (("satisfied_at", "satisfied"), ("first_entry", "first entry")):
            vals = []
            for r in runs:
                tt = r.metrics.task_times.get(task)
                vals.append(None if tt is None else getattr(tt, key))
            missing = "not met" if key == "satisfied_at" else "never"
            rows.append(TableRow(f"t({task}) {label} [s]", f"{task}.{key}",
                                 tuple(_fmt(v, "g", missing) for v in vals),
                                 tuple(_fmt(v, "g", "") for v in vals)))
    for label, key, fn, shown, exact in _METRIC_ROWS:
        vals = [fn(r) for r in runs]
        cells = [_fmt(v, shown, "n/a") for v in vals]
        if key.startswith("solve_time_ms."):
            cells = ["n/a" if not per_step_solves(r) else c for r, c in zip(runs, cells,
                                                                             strict=True)]
        rows.append(TableRow(label, key, tuple(cells),
                             tuple(_fmt(v, exact, "") for v in vals)))
    firsts = [r.solver_info.get("time_to_first_plan_s") for r in runs]
    if any(v is not None for v in firsts):
        rows.append(TableRow("MILP time to first plan [s]", "time_to_first_plan_s",
                             tuple(_fmt(v, ".2f", "-") for v in firsts),
                             tuple(_fmt(v, ".4g", "") for v in firsts)))
    return rows


#: Settings that only shape CBF rows (the program's row form and slack, the gamma-ramp
#: design): a method without barrier rows runs the same whatever they are.
CBF_ROW_SETTINGS = frozenset({"cbf", "k1", "k2", "brake", "dcbf_rate", "slack_penalty", "margin",
                              "relax", "min_ramp", "lead"})


def _is_nlp(settings: dict) -> bool:
    return "objective" in settings and "barrier" in settings


def _show(v) -> str:
    if v is None:
        return "unset"
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_show(x) for x in v) + "]" if v else "none"
    if isinstance(v, float):
        return format(v, "g")
    return str(v)


def settings_differences(results: dict, reference: str | None = None) -> list[str]:
    """One line per method: every setting in which it differs from the reference method.

    The reference is ``reference`` if given, else the first result whose method is a form of
    the decomposition (its settings put Eventually tasks in the objective and Always tasks
    in barrier rows), else the first NLP result. Keys are the scenario's (``Q``, ``K_v``,
    ``horizon``, ``step_dt``, ``k1``, ``k2``, ``margin``, ..., and the task assignment
    ``objective`` / ``barrier``, and ``deadline_fraction`` for a method with Eventually ramps).
    A method with no barrier rows is said so, and a difference in one of its
    :data:`CBF_ROW_SETTINGS` is marked "(no effect: no CBF rows)". The MILP has its own
    [milp] settings, listed as such.
    """
    nlp = {n: r.settings for n, r in results.items() if _is_nlp(r.settings)}
    if reference is None:
        reference = next((n for n, s in nlp.items() if s["objective"] == ["eventually"]
                          and s["barrier"] == ["always"]), next(iter(nlp), None))
    lines = []
    ref = nlp.get(reference) if reference is not None else None
    for name, r in results.items():
        s = r.settings
        if not s:
            continue
        if not _is_nlp(s):
            own = ", ".join(f"{k} = {_show(v)}" for k, v in s.items())
            lines.append(f"{name}: its own [milp] settings ({own or 'defaults'})")
            continue
        if ref is None or name == reference:
            continue
        keys = list(dict.fromkeys([*ref, *s]))
        inert = not s["barrier"]
        diff = [f"{k} = {_show(s.get(k))} ({reference}: {_show(ref.get(k))})"
                + (" (no effect: no CBF rows)" if inert and k in CBF_ROW_SETTINGS else "")
                for k in keys if s.get(k) != ref.get(k)]
        note = "; no CBF rows, by its definition" if inert else ""
        lines.append(f"{name}: " + ("; ".join(diff) if diff else "no difference") + note)
    if ref is not None:
        lines.insert(0, f"settings of {reference} (the reference): "
                     + ", ".join(f"{k} = {_show(v)}" for k, v in ref.items()))
    return lines
