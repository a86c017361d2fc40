"""One owner of the chaser's collision geometry: the pairs the NLP keeps apart are the pairs
the coal check verifies, adjacent and SRDF-disabled bodies excluded."""

from __future__ import annotations

import numpy as np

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
    geom, target_id = geometry.with_target(_target())
    assert geometry.model.ngeoms == n  # the chaser's own model is untouched
    assert geom.ngeoms == n + 1 and geom.geometryObjects[target_id].name == TARGET_OBJECT
    pairs = {(p.first, p.second) for p in geom.collisionPairs}
    assert pairs == set(geometry.pairs) | {(i, target_id) for i in range(n)}
