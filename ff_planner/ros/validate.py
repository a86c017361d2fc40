"""Every incoming message is checked and converted here, in one pass, before any work: a
refusal says what and why; what passes comes out as a core type.

Checks (nav2's validate_messages style): frame ids, finite numbers, unit quaternions (tiny
errors are normalised with a warning, the rest refused), stamp age against the node's clock
(``use_sim_time`` honoured by the caller's clock), plausible spin rate and target
parameters, and a non-empty request id.

Frames: ``nav_msgs/Odometry`` gives the target pose in the inertial frame and its twist in
the target body frame (``child_frame_id``), as nav_msgs defines; the core's
``TargetEstimate`` has every vector in the world (inertial) frame, so the twist is rotated by
the pose here.
"""

from __future__ import annotations

import math

import numpy as np
from nav_msgs.msg import Odometry

from ff_planner.errors import RefusedInput
from ff_planner.request import TargetEstimate
from ff_planner.target import inertia_problem, quat_to_matrix
from ff_planner_msgs.msg import PlanRequest

__all__ = ["check_odometry", "check_request", "QUATERNION_NORMALISE_TOL"]

QUATERNION_NORMALISE_TOL = 1e-3
"""|norm - 1| up to this is normalised with a warning; beyond it the estimate is refused."""

def _finite(name: str, values: list[float]) -> None:
    if not all(math.isfinite(v) for v in values):
        raise RefusedInput(f"{name} has a non-finite value ({values})")


def check_odometry(
    msg: Odometry, *, inertial_frame: str, now_s: float, max_age_s: float, max_spin_rate_deg_s: float, where: str = "target/odometry"
) -> TargetEstimate:
    """Validate a target estimate and convert it to the core's ``TargetEstimate`` (world
    frame); raises RefusedInput with the reason."""
    if msg.header.frame_id != inertial_frame:
        raise RefusedInput(f"{where}: header.frame_id is '{msg.header.frame_id}', expected the inertial frame '{inertial_frame}'")
    p = msg.pose.pose.position
    o = msg.pose.pose.orientation
    v = msg.twist.twist.linear
    w = msg.twist.twist.angular
    _finite(f"{where}: pose.position", [p.x, p.y, p.z])
    _finite(f"{where}: pose.orientation", [o.x, o.y, o.z, o.w])
    _finite(f"{where}: twist.linear", [v.x, v.y, v.z])
    _finite(f"{where}: twist.angular", [w.x, w.y, w.z])
    q = np.array([o.x, o.y, o.z, o.w])
    n = float(np.linalg.norm(q))
    warnings: list[str] = []
    if n == 0.0:
        raise RefusedInput(f"{where}: pose.orientation is the zero quaternion")
    if abs(n - 1.0) > QUATERNION_NORMALISE_TOL:
        raise RefusedInput(f"{where}: pose.orientation is not a unit quaternion (norm {n:.6f})")
    if abs(n - 1.0) > 1e-9:
        warnings.append(f"{where}: pose.orientation norm {n:.6f} normalised")
    stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
    if stamp == 0.0:
        raise RefusedInput(f"{where}: header.stamp is zero")
    age = now_s - stamp
    if age > max_age_s:
        raise RefusedInput(f"{where}: estimate is stale ({age:.3f} s old, max_estimate_age_s = {max_age_s})")
    if age < -max_age_s:
        raise RefusedInput(f"{where}: header.stamp is {-age:.3f} s in the future of the node's clock")
    rate = math.degrees(math.hypot(w.x, w.y, w.z))  # hypot: no overflow for huge components
    if not rate <= max_spin_rate_deg_s:
        raise RefusedInput(f"{where}: spin rate {rate:.2f} deg/s exceeds max_spin_rate_deg_s = {max_spin_rate_deg_s}")
    if not msg.child_frame_id:
        warnings.append(f"{where}: child_frame_id is empty (twist taken in the target body frame)")
    quat = q / n
    R = quat_to_matrix(quat)
    return TargetEstimate(
        stamp_s=stamp,
        com_position=np.array([p.x, p.y, p.z]),
        com_velocity=R @ np.array([v.x, v.y, v.z]),
        orientation=quat,
        angular_velocity=R @ np.array([w.x, w.y, w.z]),
        age_s=age,
        warnings=tuple(warnings),
    )


def check_request(msg: PlanRequest) -> None:
    """Validate the PlanRequest fields beyond the estimate; raises RefusedInput."""
    if not msg.request_id:
        raise RefusedInput("plan_request: request_id is empty")
    _finite("plan_request: target_mass", [msg.target_mass])
    if msg.target_mass < 0:
        raise RefusedInput(f"plan_request: target_mass must be >= 0 (0: use the parameter), got {msg.target_mass}")
    inertia = list(msg.target_inertia)
    _finite("plan_request: target_inertia", inertia)
    if any(inertia):
        problem = inertia_problem(np.asarray(inertia).reshape(3, 3))
        if problem:
            raise RefusedInput(f"plan_request: target_inertia is not a physical inertia: {problem}")
    g = msg.grasp_point
    _finite("plan_request: grasp_point", [g.x, g.y, g.z])
