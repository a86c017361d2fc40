"""The chaser's collision geometry and which body pairs are checked: one owner for both the
NLP's smooth clearances (``ff_planner.ocp.collision``) and the exact coal check
(``ff_planner.verify``).

Objects come from the URDF's ``<collision>`` elements (``pin.buildGeomFromUrdfString``). Two
objects are checked against each other unless their bodies are the same or adjacent
(parent/child joints) in the kinematic tree, or the pair is disabled in the chaser's SRDF
(``Chaser.disabled_collision_pairs``). The target's body is checked against every chaser
object; its grasp feature (the nozzle, ``TargetBody.feature_geometry``) against every chaser
object but those of the body that holds the grasp frame (it is there to touch the feature).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ff_planner.target import TargetBody, TargetMotion

__all__ = ["ChaserGeometry", "TargetCollision", "TARGET_OBJECT", "FEATURE_OBJECT", "closest_approach"]

TARGET_OBJECT = "target_body"
"""Name of the target's object in ``ChaserGeometry.with_target``'s geometry model."""
FEATURE_OBJECT = "target_feature"
"""Name of the target's grasp feature (nozzle) object there."""


@dataclass
class TargetCollision:
    """A chaser geometry model with the target's body (and grasp feature) added and every
    checked pair registered; ``place`` moves the target's objects to their pose at t."""

    model: pin.GeometryModel
    target_id: int
    feature_id: int | None

    def place(self, motion: TargetMotion, t: float) -> None:
        """Put the target's objects where ``motion`` has them at t (world)."""
        self.model.geometryObjects[self.target_id].placement = motion.shape_placement(t)
        if self.feature_id is not None:
            self.model.geometryObjects[self.feature_id].placement = motion.feature_placement(t)

    def place_along(self, motion: TargetMotion, times: Sequence[float] | np.ndarray) -> Iterator[float]:
        """For each of ``times`` in turn: put the target's objects where ``motion`` has them
        then, and yield that time (the placements from one march of the motion)."""
        for t, (shape, feature) in zip(times, motion.placements(np.asarray(times, dtype=float)), strict=True):
            self.model.geometryObjects[self.target_id].placement = shape
            if self.feature_id is not None and feature is not None:
                self.model.geometryObjects[self.feature_id].placement = feature
            yield float(t)

    def is_target(self, i: int) -> bool:
        return i in (self.target_id, self.feature_id)


@dataclass(frozen=True)
class ChaserGeometry:
    """Collision objects of one chaser and the index pairs to check.

    Attributes:
        model: the chaser's Pinocchio geometry model (collision objects only; not to be
            mutated: ``with_target`` works on a clone).
        bodies: the body (link) name of each object, by object index.
        pairs: (i, j), i < j, object index pairs that must keep apart.
    """

    model: pin.GeometryModel
    bodies: tuple[str, ...]
    pairs: tuple[tuple[int, int], ...]
    grasp_joint: int = 0
    """The joint the grasp frame moves with: its objects may touch the grasp feature."""
    _pair_set: frozenset[tuple[int, int]] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_pair_set", frozenset(self.pairs))

    @classmethod
    def of(cls, model: pin.Model, urdf_xml: str, disabled: frozenset[frozenset[str]], grasp_joint: int = 0) -> ChaserGeometry:
        """Build the geometry of the chaser ``model`` from its URDF text and SRDF pairs;
        ``grasp_joint`` is the joint of the grasp frame."""
        geom = pin.buildGeomFromUrdfString(model, urdf_xml, pin.GeometryType.COLLISION)
        objs = geom.geometryObjects
        bodies = tuple(model.frames[g.parentFrame].name for g in objs)
        joints = [g.parentJoint for g in objs]

        def checked(i: int, j: int) -> bool:
            a, b = joints[i], joints[j]
            adjacent = a == b or model.parents[a] == b or model.parents[b] == a
            return not adjacent and frozenset((bodies[i], bodies[j])) not in disabled

        pairs = tuple((i, j) for i in range(len(objs)) for j in range(i + 1, len(objs)) if checked(i, j))
        return cls(geom, bodies, pairs, grasp_joint)

    def checked(self, i: int, j: int) -> bool:
        """Whether objects i and j (any order) are checked against each other."""
        return (min(i, j), max(i, j)) in self._pair_set

    def touches_feature(self, i: int) -> bool:
        """Whether chaser object i belongs to the body holding the grasp frame."""
        return bool(self.model.geometryObjects[i].parentJoint == self.grasp_joint)

    def with_target(self, body: TargetBody) -> TargetCollision:
        """A clone of the chaser's geometry model with the target's shape added (object
        ``TARGET_OBJECT``) and, if modelled, its grasp feature (``FEATURE_OBJECT``), both
        placed in the world per instant (``TargetCollision.place``), and every checked pair
        registered."""
        geom = self.model.clone()
        n = geom.ngeoms
        target_id = geom.addGeometryObject(
            pin.GeometryObject(TARGET_OBJECT, 0, 0, pin.SE3.Identity(), body.collision_geometry())
        )
        feature_id = None
        if body.has_feature:
            shape, _ = body.feature_geometry()
            feature_id = geom.addGeometryObject(pin.GeometryObject(FEATURE_OBJECT, 0, 0, pin.SE3.Identity(), shape))
        for i, j in self.pairs:
            geom.addCollisionPair(pin.CollisionPair(i, j))
        for i in range(n):
            geom.addCollisionPair(pin.CollisionPair(i, target_id))
            if feature_id is not None and not self.touches_feature(i):
                geom.addCollisionPair(pin.CollisionPair(i, feature_id))
        return TargetCollision(geom, target_id, feature_id)


def closest_approach(
    model: pin.Model, geometry: ChaserGeometry, body_a: str, body_b: str, configurations: Iterable[np.ndarray]
) -> tuple[float, np.ndarray | None]:
    """The smallest coal distance (m, negative when the shapes overlap) between the collision
    objects of links ``body_a`` and ``body_b`` over ``configurations`` (full q vectors), and
    the configuration where it occurs. This is how an SRDF ``disable_collisions`` entry is
    justified: only a pair whose closest approach stays positive over a dense sample of the
    joint limits may be disabled."""
    geom = geometry.model.clone()
    objects_a = [k for k, b in enumerate(geometry.bodies) if b == body_a]
    objects_b = [k for k, b in enumerate(geometry.bodies) if b == body_b]
    if not objects_a or not objects_b:
        missing = body_a if not objects_a else body_b
        raise ValueError(f"link {missing!r} has no collision object (links with some: {sorted(set(geometry.bodies))})")
    for i in objects_a:
        for j in objects_b:
            geom.addCollisionPair(pin.CollisionPair(min(i, j), max(i, j)))
    data, gdata = model.createData(), pin.GeometryData(geom)
    best, where = float("inf"), None
    for q in configurations:
        pin.computeDistances(model, data, geom, gdata, q)
        d = min(r.min_distance for r in gdata.distanceResults)
        if d < best:
            best, where = float(d), np.array(q, dtype=float)
    return best, where
