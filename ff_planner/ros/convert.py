"""Messages <-> core types. No planning here: only unit-, frame- and layout-true copies.

Frames: ``nav_msgs/Odometry`` gives the target pose in the inertial frame and its twist in
the target body frame (``child_frame_id``), as nav_msgs defines; the core wants the angular
and linear velocity in the world (inertial) frame, so they are rotated by the pose.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, Quaternion, Transform, Twist, Vector3
from nav_msgs.msg import Odometry
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint, MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from ff_planner.model.robot import Chaser
from ff_planner.plan import Plan
from ff_planner.planner import PlanInput
from ff_planner.ros.params import NodeConfig
from ff_planner_msgs.msg import MomentumDiagnostics, PlanRequest, PlanResult
from ff_planner.target import TargetBody, TargetMotion, TargetState, matrix_to_quat, quat_to_matrix

__all__ = [
    "STATUS_CODES",
    "target_from_odometry",
    "manoeuvre_start",
    "plan_input",
    "joint_trajectory",
    "base_trajectory",
    "momentum_diagnostics",
    "plan_result",
    "markers",
    "to_time",
    "to_seconds",
    "diagnostic_status",
]

STATUS_CODES = {
    "solved": PlanResult.STATUS_SOLVED,
    "infeasible": PlanResult.STATUS_INFEASIBLE,
    "not_converged": PlanResult.STATUS_INFEASIBLE,
    "timeout": PlanResult.STATUS_TIMEOUT,
    "refused": PlanResult.STATUS_REFUSED,
    "verification_failed": PlanResult.STATUS_VERIFICATION_FAILED,
    "superseded": PlanResult.STATUS_SUPERSEDED,
    "error": PlanResult.STATUS_ERROR,
}


def to_seconds(t: Time) -> float:
    return t.sec + 1e-9 * t.nanosec


def to_time(seconds: float) -> Time:
    sec = int(np.floor(seconds))
    return Time(sec=sec, nanosec=int(round((seconds - sec) * 1e9)) % 1_000_000_000)


def _duration(seconds: float) -> Duration:
    sec = int(np.floor(seconds))
    return Duration(sec=sec, nanosec=min(999_999_999, int(round((seconds - sec) * 1e9))))


def _vec(v: np.ndarray) -> Vector3:
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def target_from_odometry(
    msg: Odometry, quaternion_xyzw: np.ndarray, cfg: NodeConfig, request: PlanRequest | None = None
) -> tuple[TargetBody, TargetState]:
    """The target's body (parameters, or the request's overrides) and its state at t = 0 of
    the plan: the estimate propagated (torque-free) by ``start_delay_s``."""
    mass = cfg["target.mass"]
    inertia = np.asarray(cfg["target.inertia"], dtype=float).reshape(3, 3)
    grasp = np.asarray(cfg["target.grasp_point"], dtype=float)
    if request is not None:
        if request.target_mass > 0:
            mass = request.target_mass
        if any(request.target_inertia):
            inertia = np.asarray(request.target_inertia, dtype=float).reshape(3, 3)
        g = request.grasp_point
        if request.override_grasp_point or any((g.x, g.y, g.z)):
            grasp = np.array([g.x, g.y, g.z])
    axis = np.asarray(cfg["target.approach_axis"], dtype=float)
    body = TargetBody(
        mass=float(mass),
        inertia=inertia,
        shape=cfg["target.shape"],
        size=tuple(float(s) for s in cfg["target.size"]),
        grasp_point_body=grasp,
        approach_axis_body=axis / np.linalg.norm(axis),
    )
    R = quat_to_matrix(quaternion_xyzw)
    p, tw = msg.pose.pose.position, msg.twist.twist
    state = TargetState(
        t=0.0,
        com_position=np.array([p.x, p.y, p.z]),
        com_velocity=R @ np.array([tw.linear.x, tw.linear.y, tw.linear.z]),
        orientation=np.asarray(quaternion_xyzw, dtype=float),
        angular_velocity=R @ np.array([tw.angular.x, tw.angular.y, tw.angular.z]),
    )
    delay = float(cfg["start_delay_s"])
    if delay > 0:
        state = dataclasses.replace(TargetMotion(body, state).state_at(delay), t=0.0)
    return body, state


def manoeuvre_start(msg: Odometry, cfg: NodeConfig) -> Time:
    """Stamp of the plan's t = 0: the estimate's stamp plus ``start_delay_s``."""
    return to_time(to_seconds(msg.header.stamp) + float(cfg["start_delay_s"]))


def plan_input(cfg: NodeConfig, chaser: Chaser, body: TargetBody, state: TargetState) -> PlanInput:
    """A live request: the target's state is at t_0 (the estimate's stamp)."""
    t_max = cfg["kinetic_energy_max_j"]
    return PlanInput(
        target_body=body,
        target_state=state,
        state_at_tf=False,
        q0=chaser.configuration(np.radians(cfg["arm_initial_positions_deg"])),
        tf_min_s=cfg["tf_min_s"],
        tf_max_s=cfg["tf_max_s"],
        kappa=(cfg["kappa1"], cfg["kappa2"], cfg["kappa3"]),
        kinetic_energy_max_j=t_max if t_max > 0 else None,
        collision_margin_m=cfg["collision_margin_m"],
        mayer_omega_unit=cfg["mayer_omega_unit"],
    )


def joint_trajectory(plan: Plan, stamp: Time, frame_id: str) -> JointTrajectory:
    """The arm trajectory for joint_trajectory_controller: header.stamp = manoeuvre start."""
    msg = JointTrajectory(joint_names=list(plan.joint_names))
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    for k, t in enumerate(plan.t):
        msg.points.append(
            JointTrajectoryPoint(
                positions=plan.q_arm[k].tolist(),
                velocities=plan.v_arm[k].tolist(),
                accelerations=plan.a_arm[k].tolist(),
                effort=plan.tau[k].tolist(),
                time_from_start=_duration(float(t)),
            )
        )
    return msg


def base_trajectory(plan: Plan, stamp: Time, frame_id: str) -> MultiDOFJointTrajectory:
    """Predicted base pose and twist (world frame) over the plan; joint name ``base``."""
    msg = MultiDOFJointTrajectory(joint_names=["base"])
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    for k, t in enumerate(plan.t):
        q = plan.base_orientation[k]
        msg.points.append(
            MultiDOFJointTrajectoryPoint(
                transforms=[
                    Transform(
                        translation=_vec(plan.base_position[k]),
                        rotation=Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
                    )
                ],
                velocities=[Twist(linear=_vec(plan.base_linear_velocity[k]), angular=_vec(plan.base_angular_velocity[k]))],
                time_from_start=_duration(float(t)),
            )
        )
    return msg


def momentum_diagnostics(plan: Plan, stamp: Time, frame_id: str, request_id: str) -> MomentumDiagnostics:
    m = plan.momentum
    msg = MomentumDiagnostics(request_id=request_id)
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.time_from_start = [_duration(float(t)) for t in plan.t]
    msg.l_b = [_vec(v) for v in m["L_b"]]
    msg.l_bm = [_vec(v) for v in m["L_bm"]]
    msg.l_p = [_vec(v) for v in m["L_p"]]
    msg.l_t = _vec(m["L_t"])
    msg.l_b_final_norm = float(plan.extra["L_b_tf_norm"])
    msg.l_b_final_ratio = float(plan.extra["L_b_tf_ratio"])
    drift = plan.verification.get("momentum_drift_nms")
    msg.momentum_drift = float(drift) if drift is not None else float("nan")
    msg.eq6_satisfied = bool(plan.extra["eq6_satisfied"])
    return msg


def plan_result(
    request_id: str, status: str, text: str, stamp: Time, frame_id: str, *, plan: Plan | None = None, estimate_age_s: float = 0.0
) -> PlanResult:
    msg = PlanResult(request_id=request_id, status=STATUS_CODES[status], status_text=text, estimate_age_s=float(estimate_age_s))
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    if plan is not None:
        msg.solve_time_s = float(plan.solve["step1_s"] + (plan.solve["step2_s"] if np.isfinite(plan.solve["step2_s"]) else 0.0))
        msg.final_time_s = float(plan.tf)
        msg.final_position_error_m = float(plan.final_errors["position_m"])
        msg.final_velocity_error_mps = float(plan.final_errors["velocity_mps"])
        msg.l_b_final_norm = float(plan.extra["L_b_tf_norm"])
    return msg


def markers(plan: Plan, stamp: Time, frame_id: str) -> MarkerArray:
    """Planned grasp-frame path, the target body at t_f and the grasp point at t_f."""
    path = Marker(ns="ff_planner", id=0, type=Marker.LINE_STRIP, action=Marker.ADD)
    path.scale.x = 0.02
    path.color.b, path.color.a = 1.0, 1.0
    path.points = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in plan.grasp_position]
    tg = plan.target
    motion = plan.target_motion()
    R, _ = motion.rotation_and_rate(plan.tf)
    q = matrix_to_quat(R)
    body = Marker(ns="ff_planner", id=1, action=Marker.ADD)
    body.type = Marker.CUBE if tg["shape"] == "box" else Marker.CYLINDER
    c = motion.com_position(plan.tf)
    body.pose.position = Point(x=float(c[0]), y=float(c[1]), z=float(c[2]))
    if tg["shape"] == "cylinder":  # marker cylinders are along z, the target's axis is body y
        q = matrix_to_quat(R @ pin.utils.rpyToMatrix(-np.pi / 2, 0.0, 0.0))
        r, length = tg["size"]
        body.scale = Vector3(x=2 * r, y=2 * r, z=length)
    else:
        body.scale = Vector3(x=tg["size"][0], y=tg["size"][1], z=tg["size"][2])
    body.pose.orientation = Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))
    body.color.r, body.color.a = 1.0, 0.5
    g = np.asarray(tg["grasp_position_tf"], dtype=float)
    grasp = Marker(ns="ff_planner", id=2, type=Marker.SPHERE, action=Marker.ADD)
    grasp.pose.position = Point(x=float(g[0]), y=float(g[1]), z=float(g[2]))
    grasp.pose.orientation.w = 1.0
    grasp.scale = Vector3(x=0.1, y=0.1, z=0.1)
    grasp.color.g, grasp.color.a = 1.0, 1.0
    for m in (path, body, grasp):
        m.header.stamp = stamp
        m.header.frame_id = frame_id
    return MarkerArray(markers=[path, body, grasp])


def diagnostic_status(level: int, message: str, values: dict[str, str]) -> DiagnosticStatus:
    return DiagnosticStatus(
        level=level,
        name="ff_planner: planning",
        message=message,
        hardware_id="ff_planner",
        values=[KeyValue(key=k, value=v) for k, v in values.items()],
    )
