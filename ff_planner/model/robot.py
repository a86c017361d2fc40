"""The chaser: a free-floating base with a serial arm, as one numeric Pinocchio model plus
its symbolic CasADi views (both built from the same URDF text).

Root joints (Pinocchio's, named ``root_joint``):
  * ``planar``: ``JointModelPlanar``, q_base = (x, y, cos th, sin th), v_base = (vx, vy, wz)
    in the base's LOCAL frame; the motion stays in the inertial x-y plane.
  * ``free_flyer``: ``JointModelFreeFlyer``, q_base = (x, y, z, qx, qy, qz, qw),
    v_base = (v, w) in the base's LOCAL frame.
The arm joints follow in URDF order (one q and one v each; revolute or prismatic only).
No gravity acts (orbit: free fall); both models are built with zero gravity.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Literal
from xml.etree import ElementTree

import numpy as np
import pinocchio as pin

from ff_planner.errors import ModelError
from ff_planner.model.geometry import ChaserGeometry
from ff_planner.model.symbolic import SymbolicModel, load_symbolic_model

__all__ = ["Chaser", "RootJoint", "load_chaser"]

RootJoint = Literal["planar", "free_flyer"]
_ROOT_SIZES = {"planar": (4, 3), "free_flyer": (7, 6)}


@dataclass(frozen=True)
class Chaser:
    """A free-floating chaser spacecraft with a manipulator.

    Attributes:
        urdf_path: the URDF file it was read from (``None`` if given as text).
        urdf_xml: the URDF text.
        root_joint: ``"planar"`` or ``"free_flyer"``.
        grasp_frame: the frame that grasps (an operational frame of the URDF).
        model: numeric Pinocchio model (root joint first, then the arm).
        symbolic: CasADi functions of the same model.
    """

    urdf_path: Path | None
    urdf_xml: str
    root_joint: RootJoint
    grasp_frame: str
    model: pin.Model
    symbolic: SymbolicModel

    # -- collision geometry -----------------------------------------------------------------
    @cached_property
    def geometry(self) -> ChaserGeometry:
        """The collision objects and checked pairs (built once per chaser)."""
        grasp_joint = int(self.model.frames[self.grasp_frame_id()].parentJoint)
        return ChaserGeometry.of(self.model, self.urdf_xml, self.disabled_collision_pairs, grasp_joint)

    @property
    def disabled_collision_pairs(self) -> frozenset[frozenset[str]]:
        """Body pairs never checked for collision: ``<disable_collisions>`` of the SRDF next to
        the URDF (same name, ``.srdf``), if there is one. Adjacent bodies are skipped anyway."""
        if self.urdf_path is None:
            return frozenset()
        srdf = self.urdf_path.with_suffix(".srdf")
        if not srdf.is_file():
            return frozenset()
        try:
            root = ElementTree.parse(srdf).getroot()
        except ElementTree.ParseError as exc:
            raise ModelError(f"SRDF {srdf} could not be parsed: {exc}") from exc
        return frozenset(frozenset((e.get("link1", ""), e.get("link2", ""))) for e in root.iter("disable_collisions"))

    def fingerprint(self) -> dict[str, object]:
        """What the symbolic problem of this chaser is built from, as JSON-able data (part of
        the NLP cache key, ``ff_planner.ocp.nlp_cache``): the URDF text's SHA-256, root joint,
        grasp frame, disabled collision pairs and the bridge's cache key."""
        return {
            "urdf_sha256": hashlib.sha256(self.urdf_xml.encode()).hexdigest(),
            "root_joint": self.root_joint,
            "grasp_frame": self.grasp_frame,
            "disabled_collision_pairs": sorted(sorted(pair) for pair in self.disabled_collision_pairs),
            "bridge": self.symbolic.key,
        }

    # -- sizes and index sets -------------------------------------------------------------
    @property
    def planar(self) -> bool:
        """True for a planar root (motion in the inertial x-y plane)."""
        return self.root_joint == "planar"

    @property
    def momentum_rows(self) -> list[int]:
        """Rows of the momentum (P, L), linear first, that the root joint moves in and so
        conserves as free: (P_x, P_y, L_z) for a planar root, all six for a free flyer."""
        return [0, 1, 5] if self.planar else list(range(6))

    @property
    def nq_base(self) -> int:
        return _ROOT_SIZES[self.root_joint][0]

    @property
    def nv_base(self) -> int:
        return _ROOT_SIZES[self.root_joint][1]

    @property
    def n_arm(self) -> int:
        """Number of arm joints (degrees of freedom of the manipulator)."""
        return self.model.nv - self.nv_base

    @property
    def arm_joint_names(self) -> list[str]:
        """Arm joint names in URDF (model) order."""
        return list(self.model.names)[2:]

    @property
    def base_angular_velocity_indices(self) -> list[int]:
        """Indices in v of the base angular velocity (LOCAL frame): [2] planar, [3, 4, 5] 3D."""
        return [2] if self.root_joint == "planar" else [3, 4, 5]

    @property
    def base_linear_velocity_indices(self) -> list[int]:
        """Indices in v of the base linear velocity (LOCAL frame)."""
        return [0, 1] if self.root_joint == "planar" else [0, 1, 2]

    def base_velocity_world(self, R_base: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(linear, angular) velocity of the base in the world, m/s and rad/s, from the
        generalized velocity ``v`` (base twist in the LOCAL frame) and the base rotation."""
        if self.planar:
            return R_base @ np.array([v[0], v[1], 0.0]), R_base @ np.array([0.0, 0.0, v[2]])
        return R_base @ v[0:3], R_base @ v[3:6]

    @property
    def total_mass(self) -> float:
        """Mass of the whole chaser, kg."""
        return float(sum(inertia.mass for inertia in self.model.inertias))

    # -- limits (arm only) ------------------------------------------------------------------
    @property
    def q_arm_lower(self) -> np.ndarray:
        return np.asarray(self.model.lowerPositionLimit[self.nq_base :], dtype=float)

    @property
    def q_arm_upper(self) -> np.ndarray:
        return np.asarray(self.model.upperPositionLimit[self.nq_base :], dtype=float)

    @property
    def v_arm_limit(self) -> np.ndarray:
        """Joint rate limits, rad/s (symmetric), from the URDF ``velocity`` attribute."""
        return np.asarray(self.model.velocityLimit[self.nv_base :], dtype=float)

    @property
    def tau_arm_limit(self) -> np.ndarray:
        """Joint torque limits, N m (symmetric), from the URDF ``effort`` attribute."""
        return np.asarray(self.model.effortLimit[self.nv_base :], dtype=float)

    # -- configurations -----------------------------------------------------------------------
    def configuration(
        self,
        q_arm: Sequence[float] | np.ndarray,
        base_position: Sequence[float] | np.ndarray = (0.0, 0.0, 0.0),
        base_orientation: Sequence[float] | np.ndarray = (0.0, 0.0, 0.0, 1.0),
    ) -> np.ndarray:
        """Full configuration q from base pose (world) and arm joint positions.

        Args:
            q_arm: arm joint positions, rad (URDF order).
            base_position: base origin in the world, m (z is ignored for a planar root).
            base_orientation: unit quaternion (x, y, z, w) of the base in the world; for a
                planar root only the yaw about z is used.
        """
        arm = np.asarray(q_arm, dtype=float)
        if arm.shape != (self.n_arm,):
            raise ModelError(f"q_arm must have {self.n_arm} entries, got shape {arm.shape}")
        p = np.asarray(base_position, dtype=float)
        quat = np.asarray(base_orientation, dtype=float)
        if self.root_joint == "planar":
            yaw = pin.Quaternion(quat[3], quat[0], quat[1], quat[2]).toRotationMatrix()
            theta = float(np.arctan2(yaw[1, 0], yaw[0, 0]))
            base = np.array([p[0], p[1], np.cos(theta), np.sin(theta)])
        else:
            base = np.concatenate([p[:3], quat / np.linalg.norm(quat)])
        return np.concatenate([base, arm])

    def random_state(self, rng: np.random.Generator, *, scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """A random (q, v): q = neutral (+) a random tangent vector, arm angles within limits."""
        dq = rng.normal(scale=scale, size=self.model.nv)
        q = pin.integrate(self.model, pin.neutral(self.model), dq)
        q[self.nq_base :] = rng.uniform(self.q_arm_lower, self.q_arm_upper)
        v = rng.normal(scale=scale, size=self.model.nv)
        return q, v

    def grasp_frame_id(self) -> int:
        return int(self.model.getFrameId(self.grasp_frame))


def load_chaser(
    urdf: str | os.PathLike[str],
    root_joint: RootJoint,
    grasp_frame: str,
    *,
    frames: Sequence[str] | None = None,
) -> Chaser:
    """Build the chaser from a URDF file path or URDF XML text.

    Args:
        urdf: path of a URDF file, or the URDF XML itself (text starting with ``<``).
        root_joint: ``"planar"`` or ``"free_flyer"``.
        grasp_frame: name of the grasping frame; must exist in the URDF.
        frames: frames to export symbolic placement/velocity functions for (default: all).

    Raises:
        ModelError: the file cannot be read, the URDF is invalid, the root joint is unknown,
            the grasp frame is missing, or an arm joint is not a 1-DOF joint.
    """
    if root_joint not in _ROOT_SIZES:
        raise ModelError(f"root_joint must be 'planar' or 'free_flyer', got {root_joint!r}")
    text = os.fspath(urdf)
    path: Path | None = None
    if text.lstrip().startswith("<"):
        xml = text
    else:
        path = Path(text).resolve()
        try:
            xml = path.read_text()
        except OSError as exc:
            raise ModelError(f"cannot read URDF {path}: {exc.strerror}") from exc
    where = str(path) if path else "<urdf text>"
    root = pin.JointModelPlanar() if root_joint == "planar" else pin.JointModelFreeFlyer()
    try:
        model = pin.buildModelFromXML(xml, root)
    except (RuntimeError, ValueError) as exc:
        raise ModelError(f"URDF {where} could not be parsed: {exc}") from exc
    # In orbit the chaser is in free fall: no gravity in the inertial planning frame (the
    # bridge does the same). Pinocchio's default is -9.81 m/s^2 along z.
    model.gravity = pin.Motion.Zero()
    if not model.existFrame(grasp_frame):
        raise ModelError(f"URDF {where}: grasp frame '{grasp_frame}' does not exist")
    nq_base, nv_base = _ROOT_SIZES[root_joint]
    if model.nq - nq_base != model.nv - nv_base:
        raise ModelError(f"URDF {where}: every arm joint must have one position and one velocity")
    symbolic = load_symbolic_model(xml, root_joint, frames)
    if (symbolic.nq, symbolic.nv) != (model.nq, model.nv):
        raise ModelError(
            f"URDF {where}: bridge model has nq={symbolic.nq}, nv={symbolic.nv} but Pinocchio "
            f"has nq={model.nq}, nv={model.nv}"
        )
    return Chaser(
        urdf_path=path,
        urdf_xml=xml,
        root_joint=root_joint,
        grasp_frame=grasp_frame,
        model=model,
        symbolic=symbolic,
    )
