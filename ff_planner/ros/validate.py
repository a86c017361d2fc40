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
from typing import Any

import numpy as np
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from ff_planner.chaser_state import ChaserState
from ff_planner.errors import RefusedInput, RequestError
from ff_planner.model.robot import Chaser
from ff_planner.prechecks import PLANE_OFFSET_M, PLANE_SPEED_MPS, PLANE_TILT_DEG
from ff_planner.request import TargetEstimate
from ff_planner.request_schema import check as check_field
from ff_planner.sampled_trajectory import SampledTrajectory
from ff_planner.target import inertia_problem, quat_to_matrix
from ff_planner_msgs.msg import PlanRequest

__all__ = [
    "check_odometry",
    "check_request",
    "goal_changes",
    "goal_has_chaser",
    "check_chaser_state",
    "QUATERNION_NORMALISE_TOL",
    "CHASER_STAMP_SKEW_S",
]

QUATERNION_NORMALISE_TOL = 1e-3
"""|norm - 1| up to this is normalised with a warning; beyond it the estimate is refused."""

CHASER_STAMP_SKEW_S = 0.1
"""joint_states and chaser/odometry further apart in time than this are refused, s."""
PLANAR_OUT_OF_PLANE_RATE_DEG_S = 0.5
"""A planar chaser's base may turn about x and y at most this fast (GNC noise), deg/s."""


def _stamp_and_age(msg: JointState | Odometry, where: str, now_s: float, max_age_s: float, what: str, param: str) -> tuple[float, float]:
    """(stamp, age) of ``msg`` on the node's clock, s; refused when zero, older than
    ``max_age_s`` or as far in the future."""
    stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
    if stamp == 0.0:
        raise RefusedInput(f"{where}: header.stamp is zero")
    age = now_s - stamp
    if age > max_age_s:
        raise RefusedInput(f"{where}: {what} is stale ({age:.3f} s old, {param} = {max_age_s})")
    if age < -max_age_s:
        raise RefusedInput(f"{where}: header.stamp is {-age:.3f} s in the future of the node's clock")
    return stamp, age


def _finite(name: str, values: list[float]) -> None:
    if not all(math.isfinite(v) for v in values):
        raise RefusedInput(f"{name} has a non-finite value ({values})")


def check_odometry(
    msg: Odometry,
    *,
    inertial_frame: str,
    now_s: float,
    max_age_s: float,
    max_spin_rate_deg_s: float,
    where: str = "target/odometry",
    max_distance_m: float = math.inf,
    max_speed_mps: float = math.inf,
) -> TargetEstimate:
    """Validate a target estimate and convert it to the core's ``TargetEstimate`` (world
    frame); raises RefusedInput with the reason. Besides finiteness, the target must be
    plausible: its centre of mass within ``max_distance_m`` of the inertial origin and its
    speed at most ``max_speed_mps`` (norms by ``math.hypot``, which does not overflow)."""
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
    n = math.hypot(o.x, o.y, o.z, o.w)  # no overflow for huge components
    warnings: list[str] = []
    if n == 0.0:
        raise RefusedInput(f"{where}: pose.orientation is the zero quaternion")
    if abs(n - 1.0) > QUATERNION_NORMALISE_TOL:
        raise RefusedInput(f"{where}: pose.orientation is not a unit quaternion (norm {n:.6f})")
    if abs(n - 1.0) > 1e-9:
        warnings.append(f"{where}: pose.orientation norm {n:.6f} normalised")
    distance = math.hypot(p.x, p.y, p.z)
    if not distance <= max_distance_m:
        raise RefusedInput(f"{where}: the target is {distance:.4g} m from the inertial origin, more than max_target_distance_m = {max_distance_m}")
    speed = math.hypot(v.x, v.y, v.z)
    if not speed <= max_speed_mps:
        raise RefusedInput(f"{where}: the target moves at {speed:.4g} m/s, more than max_target_speed_mps = {max_speed_mps}")
    stamp, age = _stamp_and_age(msg, where, now_s, max_age_s, "estimate", "max_estimate_age_s")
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


def check_request(msg: PlanRequest | Any, where: str = "plan_request") -> None:
    """Validate the PlanRequest fields beyond the estimate (also a PlanCapture goal's, which
    has the same fields); raises RefusedInput naming ``where``."""
    if not msg.request_id:
        raise RefusedInput(f"{where}: request_id is empty")
    _finite(f"{where}: target_mass", [msg.target_mass])
    if msg.target_mass != 0:  # 0: use the parameter; else the request's bounds, at the door
        reason = check_field("mass", msg.target_mass)
        if reason is not None:
            raise RefusedInput(f"{where}: target_mass {reason} (0: use the parameter)")
    inertia = list(msg.target_inertia)
    _finite(f"{where}: target_inertia", inertia)
    if any(inertia):
        problem = inertia_problem(np.asarray(inertia).reshape(3, 3))
        if problem:
            raise RefusedInput(f"{where}: target_inertia is not a physical inertia: {problem}")
    g = msg.grasp_point
    _finite(f"{where}: grasp_point", [g.x, g.y, g.z])


def goal_changes(goal: Any) -> dict[str, Any]:
    """A PlanCapture goal's problem overrides as parameter changes (to be validated with
    ``params.validate_changes``, like a run-time parameter change): t_f bounds given as
    non-zero, the weights when ``override_weights``, ``window_s`` as ``capture_window_s`` when
    non-zero (negative: 0, no search); raises RefusedInput on non-finite values."""
    changes: dict[str, Any] = {}
    for name in ("tf_min_s", "tf_max_s"):
        value = float(getattr(goal, name))
        _finite(f"plan_capture: {name}", [value])
        if value != 0.0:
            changes[name] = value
    window = float(getattr(goal, "window_s", 0.0))
    _finite("plan_capture: window_s", [window])
    if window != 0.0:
        changes["capture_window_s"] = max(0.0, window)
    if goal.override_weights:
        kappa = [float(k) for k in goal.kappa]
        _finite("plan_capture: kappa", kappa)
        changes["kappa"] = kappa
    return changes


def goal_has_chaser(goal: Any) -> bool:
    """The goal carries its own chaser start state (joint names or a base frame given)."""
    return bool(len(goal.chaser_joints.name)) or bool(goal.chaser_base.header.frame_id)


def check_chaser_state(
    joints: JointState | None,
    odom: Odometry | None,
    chaser: Chaser,
    *,
    inertial_frame: str,
    now_s: float,
    max_age_s: float,
    max_spin_rate_deg_s: float,
) -> ChaserState:
    """The measured chaser (Pinocchio q, v) from the latest ``joint_states`` and
    ``chaser/odometry``; raises RefusedInput naming what is missing, stale or inconsistent.

    ``chaser/odometry``: the base pose in ``inertial_frame`` and its twist in the base frame
    (nav_msgs' convention, which is Pinocchio's LOCAL base velocity). A planar chaser's base
    must stay near the plane (``ff_planner.prechecks`` tolerances); what is out of the plane is
    dropped. ``joint_states``: every arm joint by name (other joints are ignored), positions
    and velocities. The state is stamped with the odometry's stamp; the two stamps may differ
    by at most ``CHASER_STAMP_SKEW_S``."""
    if joints is None or odom is None:
        missing = [name for name, msg in (("joint_states", joints), ("chaser/odometry", odom)) if msg is None]
        raise RefusedInput(f"no measured chaser state: nothing received on {' and '.join(missing)} (chaser_state_source = measured)")
    stamps = {}
    for where, msg in (("joint_states", joints), ("chaser/odometry", odom)):
        stamps[where], _ = _stamp_and_age(msg, where, now_s, max_age_s, "the chaser state", "max_chaser_state_age_s")
    skew = abs(stamps["joint_states"] - stamps["chaser/odometry"])
    if skew > CHASER_STAMP_SKEW_S:
        raise RefusedInput(f"joint_states and chaser/odometry are {skew:.3f} s apart (at most {CHASER_STAMP_SKEW_S} s)")
    # -- the arm
    names = list(joints.name)
    n = len(names)
    if len(joints.position) != n or len(joints.velocity) != n:
        raise RefusedInput(
            f"joint_states: {n} names, {len(joints.position)} positions and {len(joints.velocity)} velocities (the measured state needs all three)"
        )
    index = {name: k for k, name in enumerate(names)}
    arm = chaser.arm_joint_names
    absent = [j for j in arm if j not in index]
    if absent:
        raise RefusedInput(f"joint_states: no {absent} (the arm's joints are {arm})")
    q_arm = np.array([joints.position[index[j]] for j in arm], dtype=float)
    v_arm = np.array([joints.velocity[index[j]] for j in arm], dtype=float)
    _finite("joint_states: position", q_arm.tolist())
    _finite("joint_states: velocity", v_arm.tolist())
    lo, hi = chaser.q_arm_lower, chaser.q_arm_upper
    for j, name in enumerate(arm):
        if not lo[j] - 1e-3 <= q_arm[j] <= hi[j] + 1e-3:
            raise RefusedInput(
                f"joint_states: {name} at {math.degrees(q_arm[j]):.2f} deg is outside its limits "
                f"[{math.degrees(lo[j]):.1f}, {math.degrees(hi[j]):.1f}] deg"
            )
        if abs(v_arm[j]) > 10 * chaser.v_arm_limit[j]:
            raise RefusedInput(f"joint_states: {name} moves at {math.degrees(v_arm[j]):.3g} deg/s, ten times its rate limit or more")
    # -- the base
    if odom.header.frame_id != inertial_frame:
        raise RefusedInput(f"chaser/odometry: header.frame_id is '{odom.header.frame_id}', expected the inertial frame '{inertial_frame}'")
    p, o = odom.pose.pose.position, odom.pose.pose.orientation
    v, w = odom.twist.twist.linear, odom.twist.twist.angular
    for part, values in (
        ("pose.position", [p.x, p.y, p.z]),
        ("pose.orientation", [o.x, o.y, o.z, o.w]),
        ("twist.linear", [v.x, v.y, v.z]),
        ("twist.angular", [w.x, w.y, w.z]),
    ):
        _finite(f"chaser/odometry: {part}", values)
    quat = np.array([o.x, o.y, o.z, o.w])
    norm = float(np.linalg.norm(quat))
    if not abs(norm - 1.0) <= QUATERNION_NORMALISE_TOL:
        raise RefusedInput(f"chaser/odometry: pose.orientation is not a unit quaternion (norm {norm:.6g})")
    rate = math.degrees(math.hypot(w.x, w.y, w.z))
    if not rate <= max_spin_rate_deg_s:
        raise RefusedInput(f"chaser/odometry: base turns at {rate:.3g} deg/s, more than max_spin_rate_deg_s = {max_spin_rate_deg_s}")
    R = quat_to_matrix(quat / norm)
    lin, ang = np.array([v.x, v.y, v.z]), np.array([w.x, w.y, w.z])
    if chaser.planar:
        tilt = math.degrees(math.acos(float(np.clip(R[2, 2], -1.0, 1.0))))
        v_world = R @ lin
        checks = (
            ("base tilted", tilt, PLANE_TILT_DEG, "deg out of the x-y plane"),
            ("base z", abs(p.z), PLANE_OFFSET_M, "m off the plane"),
            ("base speed along z", abs(float(v_world[2])), PLANE_SPEED_MPS, "m/s"),
            ("base turn rate about x, y", math.degrees(math.hypot(w.x, w.y)), PLANAR_OUT_OF_PLANE_RATE_DEG_S, "deg/s"),
        )
        for what, value, limit, unit in checks:
            if value > limit:
                raise RefusedInput(f"chaser/odometry: {what} {value:.3g} {unit}, more than a planar chaser allows ({limit})")
        yaw = math.atan2(R[1, 0], R[0, 0])
        q_base = np.array([p.x, p.y, math.cos(yaw), math.sin(yaw)])
        v_base = np.array([lin[0], lin[1], ang[2]])
    else:
        q_base = np.concatenate([[p.x, p.y, p.z], quat / norm])
        v_base = np.concatenate([lin, ang])
    try:
        q, v_full = np.concatenate([q_base, q_arm]), np.concatenate([v_base, v_arm])
        return ChaserState.checked(chaser, stamps["chaser/odometry"], q, v_full, "measured chaser")
    except RequestError as exc:
        raise RefusedInput(str(exc)) from exc


def check_joint_trajectory(msg: JointTrajectory, joint_names: list[str], where: str = "joint_trajectory") -> SampledTrajectory:
    """A received JointTrajectory as the plant's reference: every joint of ``joint_names`` by
    name (reordered), positions and velocities at every point (effort optional), finite,
    strictly increasing ``time_from_start`` from 0; raises RefusedInput with the reason."""
    names = list(msg.joint_names)
    missing = [j for j in joint_names if j not in names]
    if missing:
        raise RefusedInput(f"{where}: no {missing} (the arm's joints are {joint_names})")
    order = [names.index(j) for j in joint_names]
    n = len(msg.points)
    if n < 2:
        raise RefusedInput(f"{where}: {n} points (at least 2)")
    t = np.empty(n)
    q, v, tau = (np.zeros((n, len(joint_names))) for _ in range(3))
    for k, p in enumerate(msg.points):
        t[k] = p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec
        if len(p.positions) != len(names) or len(p.velocities) != len(names):
            raise RefusedInput(f"{where}: point {k} has {len(p.positions)} positions and {len(p.velocities)} velocities for {len(names)} joints")
        if len(p.effort) not in (0, len(names)):
            raise RefusedInput(f"{where}: point {k} has {len(p.effort)} efforts for {len(names)} joints")
        q[k] = [p.positions[i] for i in order]
        v[k] = [p.velocities[i] for i in order]
        if len(p.effort):
            tau[k] = [p.effort[i] for i in order]
    stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
    try:
        return SampledTrajectory(stamp, t, q, v, tau).checked()
    except RequestError as exc:
        raise RefusedInput(f"{where}: {exc}") from exc
