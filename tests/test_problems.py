"""stlcontrol.problems: deterministic, loadable instances whose transform keeps the geometry."""

from __future__ import annotations

import itertools
import math
import tomllib

import numpy as np
import pytest

from stlcontrol.problems import (
    FAMILIES,
    HELD_OUT_SEEDS,
    TUNING_SEEDS,
    Box,
    Disc,
    Transform,
    UnknownFamilyError,
    generate,
    instance,
)
from stlcontrol.runner import run_scenario
from stlcontrol.scenario import parse_scenario
from stlcontrol.stl.parser import parse
from stlcontrol.stl.semantics import robustness


def _centres(inst) -> np.ndarray:
    return np.array([sh.center for sh in inst.shapes])


def _pairwise(points: np.ndarray) -> np.ndarray:
    return np.array([math.dist(a, b) for a, b in itertools.combinations(points, 2)])


def test_the_seed_ranges_are_disjoint():
    assert set(TUNING_SEEDS).isdisjoint(HELD_OUT_SEEDS)
    assert len(TUNING_SEEDS) == len(HELD_OUT_SEEDS) == 10_000


@pytest.mark.parametrize("family", FAMILIES)
def test_same_seed_same_text_other_seed_other_text(family):
    a, b = instance(family, 3), instance(family, 3)
    assert a.toml == b.toml
    assert instance(family, 4).toml != a.toml


@pytest.mark.parametrize("family", FAMILIES)
def test_every_family_builds_and_its_text_loads(family):
    for seed in range(3):
        inst = instance(family, seed)
        # the text is a scenario file: loading it again gives the same scenario
        again = parse_scenario(tomllib.loads(inst.toml), "again.toml")
        assert again.spec_text == inst.scenario.spec_text
        assert again.x0 == inst.scenario.x0
        assert inst.scenario.name == f"{family}-{seed}"
        assert inst.scenario.t_final == inst.layout.horizon
        # the start is in the workspace and out of every obstacle
        p0 = inst.scenario.x0[:2]
        assert inst.workspace.contains(p0)
        assert not any(sh.contains(p0) for sh in inst.shapes if sh.kind == "obstacle")
    assert generate(family, 0).spec_text == instance(family, 0).scenario.spec_text


def test_an_unknown_family_or_a_bad_seed_is_refused():
    with pytest.raises(UnknownFamilyError, match="'maze'"):
        generate("maze", 0)
    with pytest.raises(ValueError, match="-1"):
        generate("corridor", -1)


@pytest.mark.parametrize("family", FAMILIES)
def test_the_transform_scales_distances_by_the_unit_factor(family):
    base = instance(family, 5, Transform())
    inst = instance(family, 5)
    tf = inst.transform
    assert tf.angle != 0.0 and tf.scale_exp != 0.0
    d0, d = _pairwise(_centres(base)), _pairwise(_centres(inst))
    np.testing.assert_allclose(d, tf.scale * d0, rtol=1e-12)
    # a rotation alone (and a mirror image) keeps them
    turned = instance(family, 5, Transform(angle=1.234, mirror=True))
    np.testing.assert_allclose(_pairwise(_centres(turned)), d0, rtol=1e-12)
    # sizes scale too
    for a, b in zip(base.shapes, inst.shapes, strict=True):
        np.testing.assert_allclose(_size(b), tf.scale * _size(a), rtol=1e-12)


def _size(shape) -> np.ndarray:
    return np.atleast_1d(shape.radius if isinstance(shape, Disc) else np.array(shape.half))


@pytest.mark.parametrize("family", ["reach-avoid", "cluttered-start", "door-puzzle"])
def test_the_spec_text_says_where_the_shapes_are(family):
    # The depth of a shape's centre in its own predicate is its smallest half size (box) or
    # its radius (disc): the spec text puts each transformed shape where Instance.shapes does.
    inst = instance(family, 2)
    names = set(inst.scenario.system().state_names)
    for sh in inst.shapes:
        phi = parse(sh.inside_text(), signals=names)
        trace = {n: np.zeros(1) for n in names}
        trace["x"], trace["y"] = np.array([sh.center[0]]), np.array([sh.center[1]])
        depth = sh.radius if isinstance(sh, Disc) else min(sh.half)
        assert float(robustness(phi, trace, 0.1)[0]) == pytest.approx(depth, rel=1e-9)
        assert sh.name in inst.scenario.spec_text


def test_a_box_turned_by_the_rotation_keeps_its_corners_apart():
    box = Box("b", "obstacle", (1.0, 2.0), (0.5, 0.25), 0.3)
    tf = Transform(angle=2.0, mirror=True, scale_exp=-1.5, offset=(3.0, -4.0))
    img = tf.shape(box)
    c0, c1 = box.corners(), img.corners()
    np.testing.assert_allclose(_pairwise(c1), tf.scale * _pairwise(c0), rtol=1e-12)
    # the image's corners are the images of the corners (in some order)
    mapped = np.array([tf.point(c) for c in c0])
    assert sorted(map(tuple, np.round(mapped, 9))) == sorted(map(tuple, np.round(c1, 9)))


def test_the_scale_multiplies_bounds_and_keeps_times():
    base = instance("corridor", 1, Transform())
    big = instance("corridor", 1, Transform(scale_exp=2.0))
    assert big.scenario.t_final == base.scenario.t_final
    assert big.scenario.dt == base.scenario.dt
    u0 = base.scenario.system_spec["u_max"]
    assert big.scenario.system_spec["u_max"] == pytest.approx(100.0 * u0, rel=1e-11)
    assert big.scenario.milp["rho_min"] == pytest.approx(100.0 * base.scenario.milp["rho_min"])


def test_the_milp_finds_a_plan_for_a_small_instance():
    inst = instance("reach-avoid", 1)
    res = run_scenario(inst.scenario, "milp", time_limit=15.0)
    assert res.metrics.satisfied
    assert res.metrics.violating_samples == 0
    assert res.metrics.robustness["standard"] >= inst.scenario.milp["rho_min"] * 0.999
