"""Smooth collision-avoidance terms for the NLP, derived from the URDF's collision geometry.

The chaser's link cylinders (and capsules, spheres) are covered by chains of spheres: a
cylinder of radius r and length L gets n = ceil(L / spacing) + 1 centres along its axis and
the covering radius rho = sqrt(r^2 + (L / (2 (n - 1)))^2), so the spheres contain it. Boxes
(the base) and the target body are obstacles described by inflated super-ellipsoids in their
own frame, for a point p (body frame) and an inflation delta:

  box, half-extents a:        F(p) = sum_i (p_i / (k (a_i + delta)))^P
  cylinder (axis y), r, h:    F(p) = ((p_x^2 + p_z^2) / (k (r + delta))^2)^(P/2) + (p_y / (k (h + delta)))^P

with P = 12 and k = 3^(1/P) (2^(1/P) for the cylinder), which makes the level set F = 1
contain the inflated box or cylinder (corners included). The clearance constraint is
log F(p) >= 0: smooth, and well scaled away from the obstacle. Sphere pairs use
|c_a - c_b|^2 - (rho_a + rho_b + margin)^2 >= 0.

Pairs: every sphere against the target body; spheres against a box of the chaser and
against each other only when their URDF objects are a checked pair of the chaser's geometry
(``ff_planner.model.geometry``: bodies neither the same nor adjacent, nor disabled in the
SRDF), the same pairs the exact coal check of ``ff_planner.verify`` uses. Of those, a sphere
pair (or box-sphere pair) whose relative position is the same in every configuration (for
example the spheres at both ends of a short link, centred on the joints: link_3's last and
link_5's first sphere of the 3D chaser are always 0.3 m apart) is left out: no motion changes
its clearance, so there is nothing to plan, and its covering spheres may overlap for good
even where the exact shapes never touch (the coal check still covers the whole objects).
Constancy is measured on ``CONSTANT_PAIR_SAMPLES`` random configurations within the joint
limits (ptp of the distance below ``CONSTANT_PAIR_TOL_M``).

Every row is a dimensionless relative clearance, 0 where the pair touches with the margin
and positive apart. A node's rows can also enter the NLP as one row, their smooth minimum
(``smooth_min``, the Kreisselmeier-Steinhauser function): it never exceeds the smallest row,
so smooth_min >= 0 implies every row >= 0 (conservative, by at most ln(n) / beta, and by
~0 when one pair is much closer than the others).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import coal
import numpy as np
import pinocchio as pin

from ff_planner.errors import ModelError
from ff_planner.model.robot import Chaser

__all__ = [
    "Sphere",
    "BoxObstacle",
    "ChaserCollisionModel",
    "chaser_collision_model",
    "superellipsoid_log",
    "smooth_min",
    "SMOOTH_MIN_SHARPNESS",
]

POWER = 12
SPHERE_SPACING_M = 0.3
CONSTANT_PAIR_SAMPLES = 64
CONSTANT_PAIR_TOL_M = 1e-9
SMOOTH_MIN_SHARPNESS = 100.0
"""beta of ``smooth_min`` for the clearance rows (dimensionless): at most ln(n) / beta below the
true minimum of n rows, 0.044 for 85 rows, i.e. 2.2 % of a sphere pair's required distance
or 0.4 % of an obstacle's inflated size where all rows are equally close."""


@dataclass(frozen=True)
class Sphere:
    joint: int
    """Pinocchio joint the sphere moves with."""
    center: np.ndarray
    """Centre in that joint's frame, m."""
    radius: float
    body: str
    obj: int
    """Index of the URDF collision object it covers (``ChaserGeometry``)."""


@dataclass(frozen=True)
class BoxObstacle:
    joint: int
    placement: pin.SE3
    """Box frame in the joint frame."""
    half_extents: np.ndarray
    body: str
    obj: int
    """Index of the URDF collision object (``ChaserGeometry``)."""


@dataclass(frozen=True)
class ChaserCollisionModel:
    spheres: list[Sphere]
    boxes: list[BoxObstacle]
    sphere_pairs: list[tuple[int, int]]
    """Index pairs into ``spheres`` that must keep apart."""
    box_pairs: list[tuple[int, int]]
    """(box index, sphere index) pairs that must keep apart."""
    constant_pairs: int = 0
    """Checked sphere / box-sphere pairs left out because no configuration changes them."""
    feature_spheres: list[int] = field(default_factory=list)
    """Spheres kept clear of the target's grasp feature: all but the gripper's own (the body
    of the grasp frame's joint) and those at a fixed distance from the grasp frame in every
    configuration (they ride with the hand, e.g. on the wrist's roll axis just behind it, and
    at contact their clearance to the feature is fixed by the grasp; coal still checks the
    exact shapes)."""


def chaser_collision_model(chaser: Chaser, spacing: float = SPHERE_SPACING_M) -> ChaserCollisionModel:
    """Spheres and boxes covering the chaser's URDF collision geometry."""
    geometry = chaser.geometry
    spheres: list[Sphere] = []
    boxes: list[BoxObstacle] = []
    for k, g in enumerate(geometry.model.geometryObjects):
        body = geometry.bodies[k]
        shape = g.geometry
        M = g.placement
        if isinstance(shape, coal.Box):
            boxes.append(BoxObstacle(g.parentJoint, M, np.asarray(shape.halfSide, dtype=float), body, k))
        elif isinstance(shape, coal.Sphere):
            spheres.append(Sphere(g.parentJoint, M.translation.copy(), float(shape.radius), body, k))
        elif isinstance(shape, coal.Cylinder | coal.Capsule):
            half = float(shape.halfLength)
            r = float(shape.radius)
            n = max(2, math.ceil(2 * half / spacing) + 1)
            rho = math.hypot(r, half / (n - 1)) if isinstance(shape, coal.Cylinder) else r
            for z in np.linspace(-half, half, n):
                spheres.append(Sphere(g.parentJoint, M.act(np.array([0.0, 0.0, z])), rho, body, k))
        else:
            raise ModelError(
                f"collision geometry of '{body}' is a {type(shape).__name__}; the NLP supports "
                "boxes, cylinders, capsules and spheres"
            )
    sphere_pairs = [
        (i, j)
        for i in range(len(spheres))
        for j in range(i + 1, len(spheres))
        if geometry.checked(spheres[i].obj, spheres[j].obj)
    ]
    box_pairs = [
        (b, s) for b in range(len(boxes)) for s in range(len(spheres)) if geometry.checked(boxes[b].obj, spheres[s].obj)
    ]
    centres, box_frames, tool = _sampled_placements(chaser, spheres, boxes)
    moving_spheres = [
        (i, j) for i, j in sphere_pairs if np.ptp(np.linalg.norm(centres[:, i] - centres[:, j], axis=1)) > CONSTANT_PAIR_TOL_M
    ]
    moving_boxes = []
    for b, i in box_pairs:
        R, p = box_frames[b]
        local = np.einsum("kji,kj->ki", R, centres[:, i] - p)  # R^T (c - p) per sample
        if np.ptp(local, axis=0).max() > CONSTANT_PAIR_TOL_M:
            moving_boxes.append((b, i))
    dropped = len(sphere_pairs) - len(moving_spheres) + len(box_pairs) - len(moving_boxes)
    to_tool = np.linalg.norm(centres - tool[:, None, :], axis=2)  # samples x spheres
    feature = [
        i
        for i, sp in enumerate(spheres)
        if not geometry.touches_feature(sp.obj) and np.ptp(to_tool[:, i]) > CONSTANT_PAIR_TOL_M
    ]
    return ChaserCollisionModel(spheres, boxes, moving_spheres, moving_boxes, dropped, feature)


def _sampled_placements(
    chaser: Chaser, spheres: list[Sphere], boxes: list[BoxObstacle]
) -> tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray]], np.ndarray]:
    """Sphere centres (samples x spheres x 3), box frames (R: samples x 3 x 3, p: samples x
    3, per box) and grasp frame positions (samples x 3) in the world at
    ``CONSTANT_PAIR_SAMPLES`` random arm configurations within the joint limits (fixed seed:
    the same pairs every build)."""
    m = chaser.model
    d = m.createData()
    rng = np.random.default_rng(0)
    n = CONSTANT_PAIR_SAMPLES
    centres = np.zeros((n, len(spheres), 3))
    box_R = np.zeros((len(boxes), n, 3, 3))
    box_p = np.zeros((len(boxes), n, 3))
    tool = np.zeros((n, 3))
    fid = chaser.grasp_frame_id()
    for k in range(n):
        q = chaser.configuration(rng.uniform(chaser.q_arm_lower, chaser.q_arm_upper))
        pin.forwardKinematics(m, d, q)
        tool[k] = pin.updateFramePlacement(m, d, fid).translation
        for i, sp in enumerate(spheres):
            centres[k, i] = d.oMi[sp.joint].act(sp.center)
        for b, box in enumerate(boxes):
            M = d.oMi[box.joint] * box.placement
            box_R[b, k], box_p[b, k] = M.rotation, M.translation
    return centres, [(box_R[b], box_p[b]) for b in range(len(boxes))], tool


def superellipsoid_log(p: ca.SX, semi_axes: ca.SX, delta: ca.SX | float, is_cylinder: ca.SX | float) -> ca.SX:
    """log F(p) of the inflated box (is_cylinder = 0) or y-axis cylinder (1); >= 0 outside.

    ``semi_axes`` are the half-extents (box) or (r, h, r) (cylinder), in the body frame.
    """
    k3 = 3.0 ** (1.0 / POWER)
    k2 = 2.0 ** (1.0 / POWER)
    half = POWER // 2
    box = sum(((p[i] / (k3 * (semi_axes[i] + delta))) ** 2) ** half for i in range(3))
    radial = (p[0] ** 2 + p[2] ** 2) / (k2 * (semi_axes[0] + delta)) ** 2
    cyl = radial**half + ((p[1] / (k2 * (semi_axes[1] + delta))) ** 2) ** half
    F = is_cylinder * cyl + (1 - is_cylinder) * box
    return ca.log(F + 1e-12)


def smooth_min(values: ca.SX, sharpness: float) -> ca.SX:
    """The Kreisselmeier-Steinhauser lower bound of min_i g_i, for a column ``values`` = g:

      KS(g) = m - ln(sum_i exp(-beta (g_i - m))) / beta,   m = min_i g_i,

    with min_i g_i - ln(n) / beta <= KS(g) <= min_i g_i. Smooth in g (m cancels: the
    exponent's shift is exact, and its derivative multiplies 1 - sum_i w_i = 0), and free of
    overflow for any g (every exponent is <= 0)."""
    if sharpness <= 0 or not math.isfinite(sharpness):
        raise ModelError(f"smooth_min: the sharpness must be finite and > 0, got {sharpness!r}")
    m = ca.mmin(values)
    return m - ca.log(ca.sum1(ca.exp(-sharpness * (values - m)))) / sharpness
