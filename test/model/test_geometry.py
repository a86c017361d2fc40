"""One owner of the chaser's collision geometry: the pairs the NLP keeps apart are the pairs
the coal check verifies, adjacent and SRDF-disabled bodies excluded."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ff_planner.model.geometry import TARGET_OBJECT
from ff_planner.ocp.collision import chaser_collision_model
from ff_planner.target import TargetBody


def _target() -> TargetBody:
    return TargetBody(900.0, np.eye(3) * 500.0, "cylinder", (1.0, 3.0), np.zeros(3), np.array([0.0, 1.0, 0.0]))


def test_pairs_skip_adjacent_and_disabled_bodies(chaser) -> None:
    geometry = chaser.geometry
    model = chaser.model
    objs = geometry.model.geometryObjects
    disabled = chaser.disabled_collision_pairs
    assert geometry.pairs, "every bundled chaser has non-adjacent links"
    for i, j in geometry.pairs:
        a, b = objs[i].parentJoint, objs[j].parentJoint
        assert a != b and model.parents[a] != b and model.parents[b] != a
        assert frozenset((geometry.bodies[i], geometry.bodies[j])) not in disabled
    # and every pair that is neither adjacent nor disabled is checked
    n = len(objs)
    for i in range(n):
        for j in range(i + 1, n):
            a, b = objs[i].parentJoint, objs[j].parentJoint
            free = not (a == b or model.parents[a] == b or model.parents[b] == a)
            free = free and frozenset((geometry.bodies[i], geometry.bodies[j])) not in disabled
            assert geometry.checked(i, j) == free == geometry.checked(j, i)


def test_nlp_spheres_use_the_same_pairs(chaser) -> None:
    cm = chaser_collision_model(chaser)
    geometry = chaser.geometry
    for i, j in cm.sphere_pairs:
        assert geometry.checked(cm.spheres[i].obj, cm.spheres[j].obj)
    for b, s in cm.box_pairs:
        assert geometry.checked(cm.boxes[b].obj, cm.spheres[s].obj)
    # a checked object pair of two link cylinders appears among the sphere pairs
    covered = {(cm.spheres[i].obj, cm.spheres[j].obj) for i, j in cm.sphere_pairs}
    covered |= {(cm.boxes[b].obj, cm.spheres[s].obj) for b, s in cm.box_pairs}
    assert {tuple(sorted(p)) for p in covered} == set(geometry.pairs)


def test_with_target_adds_the_target_to_a_clone(chaser) -> None:
    geometry = chaser.geometry
    n = geometry.model.ngeoms
    scene = geometry.with_target(_target())  # grasp point at the centre: no feature to model
    geom, target_id = scene.model, scene.target_id
    assert geometry.model.ngeoms == n  # the chaser's own model is untouched
    assert geom.ngeoms == n + 1 and geom.geometryObjects[target_id].name == TARGET_OBJECT
    assert scene.feature_id is None
    pairs = {(p.first, p.second) for p in geom.collisionPairs}
    assert pairs == set(geometry.pairs) | {(i, target_id) for i in range(n)}


def test_the_grasp_feature_is_kept_clear_of_every_body_but_the_gripper(chaser) -> None:
    """A nozzle 0.6 m out of a 2 m box: a cylinder from the grasp point along the approach
    axis to the body's centre plane; every chaser object is checked against it except the
    ones of the body holding the grasp frame."""
    import dataclasses as dc

    from ff_planner.model.geometry import FEATURE_OBJECT

    body = dc.replace(_target(), shape="box", size=(2.0, 2.0, 2.0), grasp_point_body=np.array([0.0, -1.6, 0.0]), feature_radius=0.1)
    g, a, length = body.feature_segment()
    assert length == pytest.approx(1.6) and a @ np.array([0.0, 1.0, 0.0]) == pytest.approx(1.0)
    shape, placement = body.feature_geometry()
    np.testing.assert_allclose(placement.translation, [0.0, -0.8, 0.0], atol=1e-12)
    np.testing.assert_allclose(placement.rotation[:, 2], a, atol=1e-12)  # cylinder axis z along a
    geometry = chaser.geometry
    scene = geometry.with_target(body)
    assert scene.feature_id is not None and scene.model.geometryObjects[scene.feature_id].name == FEATURE_OBJECT
    with_feature = {p.first for p in scene.model.collisionPairs if p.second == scene.feature_id}
    gripper = {i for i in range(geometry.model.ngeoms) if geometry.touches_feature(i)}
    assert gripper and "grasp_tool" in {geometry.bodies[i] for i in gripper}
    assert with_feature == set(range(geometry.model.ngeoms)) - gripper
    assert not body.__class__(**{**body.__dict__, "feature_radius": 0.0}).has_feature


SRDF_SAMPLES = 20000
"""Random configurations within the joint limits per disabled pair (the SRDF says so)."""


def _configurations(chaser, n: int, seed: int = 1):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield chaser.configuration(rng.uniform(chaser.q_arm_lower, chaser.q_arm_upper))


def test_a_disabled_pair_never_touches_within_the_joint_limits() -> None:
    """Every SRDF-disabled pair of the bundled 3D chaser keeps a positive distance over a
    dense sample of the joint limits (tolerance: 1 mm of clearance at least)."""
    from ff_planner.model.geometry import closest_approach
    from ff_planner.model.robot import load_chaser
    from ff_planner.paths import resolve_repo_path

    chaser = load_chaser(resolve_repo_path("config/urdf/chaser_3d.urdf"), "free_flyer", "grasp_tool")
    assert chaser.disabled_collision_pairs, "the 3D chaser has an SRDF"
    for pair in chaser.disabled_collision_pairs:
        a, b = sorted(pair)
        distance, q = closest_approach(chaser.model, chaser.geometry, a, b, _configurations(chaser, SRDF_SAMPLES))
        assert distance > 1e-3, f"{a} / {b} is disabled in the SRDF but touches ({distance:.3f} m) at q = {q}"


def test_the_sampled_check_finds_the_pairs_that_do_touch() -> None:
    """The check can fail: the pairs the SRDF must not disable (base_link / link_2, the upper
    arm entering the base past about 115 deg on joint_2; the folding wrist) are found in
    contact by the same sampling, and they are checked (not disabled)."""
    from ff_planner.model.geometry import closest_approach
    from ff_planner.model.robot import load_chaser
    from ff_planner.paths import resolve_repo_path

    chaser = load_chaser(resolve_repo_path("config/urdf/chaser_3d.urdf"), "free_flyer", "grasp_tool")
    geometry = chaser.geometry
    index = {b: k for k, b in enumerate(geometry.bodies)}
    for a, b in (("base_link", "link_2"), ("link_3", "link_5"), ("link_4", "link_6")):
        distance, q = closest_approach(chaser.model, geometry, a, b, _configurations(chaser, SRDF_SAMPLES))
        assert distance < 0.0, f"{a} / {b}: sampling should find contact, closest {distance:.3f} m"
        assert geometry.checked(index[a], index[b]), f"{a} / {b} touches, so it must be checked"
    # base_link / link_2 at rest (joint_2 = 0): clear; folded to 150 deg: inside the base
    q = np.zeros(chaser.n_arm)
    clear, _ = closest_approach(chaser.model, geometry, "base_link", "link_2", [chaser.configuration(q)])
    q[1] = np.radians(150.0)
    inside, _ = closest_approach(chaser.model, geometry, "base_link", "link_2", [chaser.configuration(q)])
    assert clear > 0.2 and inside < 0.0


def test_pairs_no_motion_changes_are_left_out_of_the_nlp() -> None:
    """Spheres on the joints of a short link keep one distance in every configuration: the
    NLP leaves such pairs out (their cover may overlap for good), and keeps every pair whose
    distance changes."""
    from ff_planner.model.robot import load_chaser
    from ff_planner.paths import resolve_repo_path

    chaser = load_chaser(resolve_repo_path("config/urdf/chaser_3d.urdf"), "free_flyer", "grasp_tool")
    cm = chaser_collision_model(chaser)
    assert cm.constant_pairs > 0
    m, d = chaser.model, chaser.model.createData()
    rng = np.random.default_rng(5)
    dist = []
    for _ in range(20):
        pin.forwardKinematics(m, d, chaser.configuration(rng.uniform(chaser.q_arm_lower, chaser.q_arm_upper)))
        c = [d.oMi[s.joint].act(s.center) for s in cm.spheres]
        dist.append([np.linalg.norm(c[i] - c[j]) for i, j in cm.sphere_pairs])
    assert np.ptp(np.array(dist), axis=0).min() > 1e-6, "every kept sphere pair moves"
