"""Team scenario files: layouts, templates, qualified signals, and errors that name the
agent (stlcontrol.team.scenario)."""

from __future__ import annotations

import numpy as np
import pytest

from stlcontrol.errors import ParseError, ScenarioError
from stlcontrol.scenario import load_scenario, shipped_scenarios
from stlcontrol.stl.parser import parse
from stlcontrol.team import TeamError, load_team_scenario, parse_team_scenario
from stlcontrol.team.scenario import shipped_team_scenarios
from stlcontrol.team.tasks import plan_tasks, split_pair

DI = {"kind": "double_integrator", "dim": 2, "u_max": 1.0}


def table(**changes) -> dict:
    base = {
        "team": {"count": 4, "system": DI, "layout": "circle", "radius": 5.0,
                 "goals": "antipodal", "separation": 0.5},
        "simulation": {"t_final": 20.0, "dt": 0.1},
        "spec": {"each": "F[0, 15] norm(p - {goal}) <= 0.5"},
    }
    for key, value in changes.items():
        base[key] = value
    return base


def test_shipped_team_scenarios_load_and_are_apart_from_the_single_agent_ones():
    names = shipped_team_scenarios()
    assert {"team-swap-16", "team-rendezvous-4", "team-cover-8"} <= set(names)
    assert not set(names) & set(shipped_scenarios())
    swap = load_team_scenario("team-swap-16")
    assert len(swap.team) == 16 and swap.separation == 0.5
    # antipodal goals: each goal is the start mirrored through the centre
    for a in swap.team.agents:
        assert np.allclose(a.goal, -np.asarray(a.start))
    load_scenario("paper")  # single-agent scenarios unchanged


def test_layouts_place_the_count_of_agents():
    circle = parse_team_scenario(table(), "t")
    starts = circle.team.starts()
    assert starts.shape == (4, 2)
    assert np.allclose(np.linalg.norm(starts, axis=1), 5.0)
    grid = parse_team_scenario(table(team={"count": 6, "system": DI, "layout": "grid",
                                           "spacing": 2.0, "separation": 0.5},
                                     spec={}), "t")
    s = grid.team.starts()
    assert len(s) == 6 and np.isclose(np.min(np.ptp(s, axis=0)), 2.0)


def test_each_template_gives_one_task_per_agent_over_its_own_signals():
    scen = parse_team_scenario(table(), "t")
    assert set(scen.agent_specs) == {"r1", "r2", "r3", "r4"}
    for a in scen.team.agents:
        phi = scen.agent_specs[a.name]
        assert phi.signals() <= {"x", "y"}
        assert phi.horizon == 15


def test_named_agents_and_qualified_team_text():
    t = {"agents": [{"name": "scout", "system": DI, "start": [0, 0], "spec":
                     "F[0, 10] norm(p - [3, 0]) <= 0.5"},
                    {"name": "base", "system": DI, "start": [5, 5]}],
         "team": {"separation": 0.5},
         "simulation": {"t_final": 12.0, "dt": 0.1},
         "spec": {"text": "F[0, 10] scout.x >= base.x - 3"}}
    scen = parse_team_scenario(t, "t")
    assert scen.team.names == ("scout", "base")
    assert scen.extra.signals() == {"scout.x", "base.x"}


def test_the_grammar_reads_qualified_names_and_refuses_keywords_as_agents():
    f = parse("F[0, 1] norm(r1.p - r2.p) >= 1", signals={"r1.x", "r1.y", "r2.x", "r2.y"},
              aliases={"r1.p": ("r1.x", "r1.y"), "r2.p": ("r2.x", "r2.y")})
    assert f.signals() == {"r1.x", "r1.y", "r2.x", "r2.y"}
    with pytest.raises(ParseError):
        parse("F[0, 1] F.x >= 1")
    with pytest.raises(TeamError, match="agent name 'F'"):
        parse_team_scenario(table(team={**table()["team"], "name": "F"}, spec={}), "t")


def test_pairs_and_cover_templates_expand():
    scen = parse_team_scenario(table(spec={
        "pairs": "F[2, 10] norm({a}.p - {b}.p) <= 2", "pair_list": [["r1", "r3"]],
        "some": "F[0, 15] norm(p - {point}) <= 0.5", "points": [[1, 1], [2, -1]]}), "t")
    assert [(p.a, p.b) for p in scen.pair_tasks] == [("r1", "r3")]
    assert len(scen.cover_tasks) == 2
    c = scen.cover_tasks[0]
    assert set(c.instances) == {"r1", "r2", "r3", "r4"}
    assert c.formula.signals() == {f"r{i}.{s}" for i in range(1, 5) for s in "xy"}
    plan = plan_tasks(scen)
    assert len(plan.cover) == 2 and set(plan.cover[0]) == set(scen.team.names)
    all_pairs = parse_team_scenario(table(spec={
        "pairs": "F[2, 10] norm({a}.p - {b}.p) <= 2", "pair_list": "all"}), "t")
    assert len(all_pairs.pair_tasks) == 6


@pytest.mark.parametrize("mutate, match", [
    (lambda t: t["team"].update(colour=1), r"unknown key team\.'colour'"),
    (lambda t: t["team"].update(layout="spiral"), "layout = 'spiral'"),
    (lambda t: t["spec"].update(each="F[0, 15] norm(p - {gaol}) <= 0.5"),
     r"agent 'r1'.*unknown placeholder \{gaol\}"),
    (lambda t: t["spec"].update(each="F[0, 15] norm(q - {goal}) <= 0.5"),
     r"spec\.each: agent 'r1'.*q"),
    (lambda t: t["spec"].update(each="F[0, 15] x*y <= 0.5"), r"agent 'r1'.*cannot drive"),
    (lambda t: t["team"].pop("goals"), r"agent 'r1'.*\{goal\}.*no value"),
    (lambda t: t["spec"].update(pairs="F[0, 5] norm({a}.p - {b}.p) <= 1",
                                pair_list=[["r1", "r9"]]), "no agent 'r9'"),
    (lambda t: t["spec"].update(pairs="F[0, 5] norm({a}.p - {b}.p) <= 0.5",
                                pair_list=[["r1", "r2"]]), r"pair \(r1, r2\).*too tight"),
    (lambda t: t["spec"].update(pairs="F[0, 5] {a}.x <= {b}.x",
                                pair_list=[["r1", "r2"]]), r"pair \(r1, r2\).*splits"),
    (lambda t: t["spec"].update(each="F[0, 15.05] norm(p - {goal}) <= 0.5"),
     "whole number of steps"),
    (lambda t: t["spec"].update(each="F[0, 25] norm(p - {goal}) <= 0.5"), "shorter"),
    (lambda t: t.update(agents=[{"name": "r2", "start": [0, 0]}]), "'r2' is used twice"),
    (lambda t: t.update(agents=[{"name": "z", "x0": [0, 0, 0]}]),
     r"agent 'z'.*3 entries.*4 states"),
    (lambda t: t.update(controller={"brake": 2}), r"\[controller\]: brake"),
])
def test_errors_name_the_agent_key_or_pair(mutate, match):
    t = table()
    t["team"] = dict(t["team"])
    t["spec"] = dict(t["spec"])
    mutate(t)
    with pytest.raises(TeamError, match=match) as info:
        parse_team_scenario(t, "bad.toml")
    assert isinstance(info.value, ScenarioError) and isinstance(info.value, ValueError)
    assert "bad.toml" in str(info.value)


def test_pair_parts_imply_the_pair_task():
    # Sound split: any positions inside the two parts' balls satisfy the pair's predicate.
    scen = parse_team_scenario(table(spec={
        "pairs": "F[2, 10] norm({a}.p - {b}.p) <= 2 & F[12, 18] norm({a}.p - {b}.p) >= 3",
        "pair_list": [["r1", "r2"]]}), "t")
    from stlcontrol.stl.ast import conjuncts, to_text
    from stlcontrol.team.spec import PairTask

    task = scen.pair_tasks[0]
    rng = np.random.default_rng(0)
    for c, want in zip(conjuncts(task.formula), ("meet", "part"), strict=True):
        ga, gb = split_pair(PairTask("r1", "r2", c, to_text(c)), scen.team, 0.65)
        for _ in range(2000):
            pa = _in_ball(rng, ga.region.center, ga.region.radius)
            pb = _in_ball(rng, gb.region.center, gb.region.radius)
            s = np.linalg.norm(pa - pb)
            assert (s <= 2) if want == "meet" else (s >= 3)
        assert ga.until == gb.until == c.b  # both hold their part until the window's end


def _in_ball(rng, c, r):
    v = rng.normal(size=2)
    return np.asarray(c) + r * np.sqrt(rng.uniform()) * v / np.linalg.norm(v)
