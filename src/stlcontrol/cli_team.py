"""``stlcontrol run`` for team scenarios (a ``[team]`` or ``[[agents]]`` table): the run, its
table and its files (results.json, trajectory.csv, trajectory.png; with ``--animate``
trajectory.gif, and trajectory.mp4 where an ffmpeg is found). :func:`team_source`
tells the ``run`` command whether its argument is a team scenario."""

from __future__ import annotations

from pathlib import Path

from rich.console import Console
from rich.table import Table

from .errors import ScenarioError

#: Files a team run writes (results.json last).
TEAM_FILES = ("results.json", "trajectory.csv", "trajectory.png", "trajectory.gif",
              "trajectory.mp4")


def team_source(scenario: str) -> str | None:
    """``scenario`` if it names a team scenario (a shipped one under ``scenarios/teams`` or
    a file with a ``[team]`` or ``[[agents]]`` table), else None."""
    from .scenario import read_scenario_table
    from .team.scenario import is_team_table, team_scenario_path

    if not Path(scenario).is_file():
        return scenario if team_scenario_path(scenario) is not None else None
    try:
        data, _ = read_scenario_table(scenario)
    except ScenarioError:
        return None  # the single-agent loader reports it
    return scenario if is_team_table(data) else None


def team_table(result) -> Table:
    m = result.metrics()
    t = Table(title=f"team scenario {result.scenario.name} ({m['agents']} agents)")
    t.add_column("metric")
    t.add_column("value", justify="right")
    rows = [
        ("tasks satisfied", f"{m['tasks_satisfied']} / {m['tasks']}"),
        ("least robustness", f"{m['min_robustness']:.4g}"),
        ("separation d", f"{m['separation']:g}"),
        ("min distance (samples)", f"{m['min_distance_samples']:.4g}"),
        ("min distance (between samples)",
         f"{m['min_distance']:.4g} at t = {m['min_distance_time']:.3f} s"
         f" ({', '.join(m['min_distance_pair'])})"),
        ("collisions (pair-steps below d)",
         f"{m['collisions_between_samples']} ({m['colliding_pairs']} pairs)"),
        ("solver failures", str(m["solver_failures"])),
        ("relaxed QPs (barrier slack)", str(m["relaxed_qps"])),
        ("team step median / max", f"{1e3 * m['step_time_median_s']:.3f} /"
                                   f" {1e3 * m['step_time_max_s']:.2f} ms"),
    ]
    for k, v in rows:
        t.add_row(k, v)
    return t


def run_team(scenario: str, out: str, no_figures: bool, console: Console, progress=None,
             animate: bool = False):
    """Load, run and report a team scenario; return the result."""
    from .outputs import StagedOutputs, check_output_dir, remove_stale
    from .team import build_team_controller, load_team_scenario, simulate_team
    from .team.plots import save_team_animation, save_team_figure

    scen = load_team_scenario(scenario)
    outdir = Path(out)
    check_output_dir(outdir, TEAM_FILES)
    controller = build_team_controller(scen)
    result = simulate_team(scen, controller, progress=progress)
    console.print(team_table(result))
    failed = [t for t in result.tasks if not t["satisfied"]]
    for t in failed[:10]:
        console.print(f"[yellow]not satisfied: {t['task']} (robustness"
                      f" {t['robustness']:.3g})[/]", highlight=False)
    with StagedOutputs(outdir) as stage:
        d = stage.dir
        assert d is not None
        result.to_json(d / "results.json")
        result.to_csv(d / "trajectory.csv")
        names = ["results.json", "trajectory.csv"]
        if not no_figures:
            save_team_figure(result, d / "trajectory.png", controller)
            names.append("trajectory.png")
        if animate:
            from .report.video import mp4_available

            films = ["trajectory.gif"] + (["trajectory.mp4"] if mp4_available() else [])
            for name in films:
                save_team_animation(result, d / name, controller)
                names.append(name)
        stage.commit(last=["results.json"])
    remove_stale(outdir, TEAM_FILES, names)
    console.print(f"wrote {', '.join(names)} to {outdir}/", highlight=False)
    return result
