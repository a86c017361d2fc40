"""Core types -> messages: Plans as trajectories, momentum diagnostics, results, markers and
diagnostics, with unit-, frame- and layout-true copies (the markers' arm poses come from
``ff_planner.arm_pose``). Incoming messages are validated and converted to core types by
``ff_planner.ros.validate``; the core request is built from them and the parameters by
``ff_planner.online.requests``.
"""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, Quaternion, Transform, Twist, Vector3
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint, MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from ff_planner.arm_pose import arm_chains
from ff_planner.chaser_state import ChaserState
from ff_planner.interpolation import uniform_times
from ff_planner.model.robot import Chaser
from ff_planner.plan import Plan
from ff_planner.request import TargetEstimate
from ff_planner.ros.status import result_code
from ff_planner.status import PlanStatus
from ff_planner.target import matrix_to_quat, quat_to_matrix
from ff_planner_msgs.action import PlanCapture
from ff_planner_msgs.msg import MomentumDiagnostics, PlanResult

__all__ = [
    "joint_trajectory",
    "base_trajectory",
    "momentum_diagnostics",
    "plan_result",
    "capture_result",
    "markers",
    "failed_markers",
    "status_text_marker",
    "to_time",
    "to_seconds",
    "diagnostic_status",
    "reports_idle",
    "STATUS_NAME",
    "status_name",
    "chaser_state_messages",
    "target_odometry",
]


def to_seconds(t: Time) -> float:
    return float(t.sec + 1e-9 * t.nanosec)


def to_time(seconds: float) -> Time:
    """A stamp from seconds, rounded to the nanosecond (a fraction that rounds up to a whole
    second carries into ``sec``: 2.9999999999 s is 3 s, not 2 s)."""
    sec, nanosec = divmod(int(round(seconds * 1e9)), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def _duration(seconds: float) -> Duration:
    sec, nanosec = divmod(int(round(seconds * 1e9)), 1_000_000_000)
    return Duration(sec=sec, nanosec=nanosec)


def _vec(v: np.ndarray) -> Vector3:
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def joint_trajectory(plan: Plan, stamp: Time, frame_id: str, point_period_s: float = 0.05, include_effort: bool = False) -> JointTrajectory:
    """The arm trajectory for joint_trajectory_controller: header.stamp = manoeuvre start,
    points every ``point_period_s`` at most (0 and t_f included), positions, velocities and
    accelerations (the controller interpolates them with quintic splines), and the planned
    torques in ``effort`` only with ``include_effort`` (a position or velocity controller
    rejects a trajectory carrying effort)."""
    msg = JointTrajectory(joint_names=list(plan.joint_names))
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    times = uniform_times(plan.tf, point_period_s)
    q, v, a, tau = plan.arm_at(times)
    for k, t in enumerate(times):
        msg.points.append(
            JointTrajectoryPoint(
                positions=q[k].tolist(),
                velocities=v[k].tolist(),
                accelerations=a[k].tolist(),
                effort=tau[k].tolist() if include_effort else [],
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
    msg.l_b = [_vec(v) for v in m.L_b]
    msg.l_bm = [_vec(v) for v in m.L_bm]
    msg.l_p = [_vec(v) for v in m.L_p]
    msg.l_t = _vec(m.L_t)
    msg.l_b_final_norm = float(plan.summary.L_b_tf_norm)
    msg.l_b_final_ratio = float(plan.summary.L_b_tf_ratio)
    msg.momentum_drift = float(plan.verification.momentum_drift)
    msg.eq6_satisfied = bool(plan.summary.eq6_satisfied)
    return msg


def plan_result(
    request_id: str,
    status: PlanStatus,
    text: str,
    stamp: Time,
    frame_id: str,
    *,
    plan: Plan | None = None,
    estimate_age_s: float = 0.0,
) -> PlanResult:
    msg = PlanResult(request_id=request_id, status=result_code(status), status_text=text, estimate_age_s=_finite_or_zero(estimate_age_s))
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    if plan is not None:
        _plan_figures(msg, plan)
    return msg


def _finite_or_zero(x: float) -> float:
    """What is published is finite: a figure not computed (an unsolved plan's errors) is 0."""
    x = float(x)
    return x if math.isfinite(x) else 0.0


def _plan_figures(msg: PlanResult | PlanCapture.Result, plan: Plan) -> None:
    msg.solve_time_s = _finite_or_zero(plan.solve.solve_s)
    msg.final_time_s = _finite_or_zero(plan.tf)
    msg.final_position_error_m = _finite_or_zero(plan.final_errors.position_m)
    msg.final_velocity_error_mps = _finite_or_zero(plan.final_errors.velocity_mps)
    msg.l_b_final_norm = _finite_or_zero(plan.summary.L_b_tf_norm)


def capture_result(
    status: PlanStatus,
    text: str,
    plan: Plan | None,
    messages: tuple[JointTrajectory, MultiDOFJointTrajectory, MomentumDiagnostics] | None,
) -> PlanCapture.Result:
    """A PlanCapture goal's result: the status and reason, the plan's figures when it ran,
    and the published messages (trajectories, momentum) when it was solved."""
    result = PlanCapture.Result(status=result_code(status), status_text=text)
    if plan is not None:
        _plan_figures(result, plan)
    if messages is not None:
        result.joint_trajectory, result.base_trajectory, result.momentum = messages
    return result


MARKER_NS = "ff_planner"
ARM_POSES = 5
"""The arm is drawn at this many instants of the plan, t = 0 to t_f."""


def _marker(mid: int, kind: int, stamp: Time, frame_id: str, ns: str = MARKER_NS) -> Marker:
    """A marker RViz accepts: stamped, framed, identity orientation until set."""
    m = Marker(ns=ns, id=mid, type=kind, action=Marker.ADD)
    m.header.stamp = stamp
    m.header.frame_id = frame_id
    m.pose.orientation = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
    m.scale = Vector3(x=1.0, y=1.0, z=1.0)
    return m


def _delete_all(stamp: Time, frame_id: str) -> Marker:
    m = Marker(action=Marker.DELETEALL)
    m.header.stamp = stamp
    m.header.frame_id = frame_id
    return m


def _arm_chain(chaser: Chaser, plan: Plan, times: np.ndarray) -> list[list[Point]]:
    """The chaser's joint origins and grasp frame (inertial frame) at ``times``
    (``ff_planner.arm_pose.arm_chains``) as marker points."""
    return [[Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in chain] for chain in arm_chains(chaser, plan, times)]


def markers(plan: Plan, stamp: Time, frame_id: str, chaser: Chaser | None = None) -> MarkerArray:
    """What RViz / Foxglove draw of a solved plan: DELETEALL first (nothing of an older
    plan stays), the planned grasp-frame path, the target body and the grasp point at t_f,
    the arm (joint origins to the grasp frame) at ``ARM_POSES`` instants when ``chaser`` is
    given, and a status text. Every orientation is a unit quaternion."""
    path = _marker(0, Marker.LINE_STRIP, stamp, frame_id)
    path.scale = Vector3(x=0.02, y=0.0, z=0.0)
    path.color.b, path.color.a = 1.0, 1.0
    path.points = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in plan.grasp_position]
    motion = plan.target
    placement = motion.shape_placement(plan.tf)  # marker cylinders are along z, as coal's
    q = matrix_to_quat(placement.rotation)
    body = _marker(1, Marker.CYLINDER if motion.body.is_cylinder else Marker.CUBE, stamp, frame_id)
    c = placement.translation
    body.pose.position = Point(x=float(c[0]), y=float(c[1]), z=float(c[2]))
    body.scale = _vec(motion.body.shape_extents)
    body.pose.orientation = Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))
    body.color.r, body.color.a = 1.0, 0.5
    g, _, _ = motion.grasp(plan.tf)
    grasp = _marker(2, Marker.SPHERE, stamp, frame_id)
    grasp.pose.position = Point(x=float(g[0]), y=float(g[1]), z=float(g[2]))
    grasp.scale = Vector3(x=0.1, y=0.1, z=0.1)
    grasp.color.g, grasp.color.a = 1.0, 1.0
    label = f"{plan.status}: t_f {plan.tf:.2f} s, |L_b(t_f)| {plan.summary.L_b_tf_norm:.3f} N m s"
    text = status_text_marker(label, stamp, frame_id, (float(g[0]), float(g[1]), float(g[2]) + 0.5))
    out = [_delete_all(stamp, frame_id), path, body, grasp, text]
    if chaser is not None:
        for k, chain in enumerate(_arm_chain(chaser, plan, np.linspace(0.0, plan.tf, ARM_POSES))):
            arm = _marker(k, Marker.LINE_STRIP, stamp, frame_id, ns=f"{MARKER_NS}/arm")
            arm.scale = Vector3(x=0.04, y=0.0, z=0.0)
            arm.color.r = arm.color.g = arm.color.b = 0.8
            arm.color.a = 0.25 + 0.75 * k / max(1, ARM_POSES - 1)  # fading in towards contact
            arm.points = chain
            out.append(arm)
    return MarkerArray(markers=out)


def status_text_marker(text: str, stamp: Time, frame_id: str, at: tuple[float, float, float] = (0.0, 0.0, 1.0)) -> Marker:
    """A camera-facing text (the plan's status) at ``at`` in ``frame_id``."""
    m = _marker(3, Marker.TEXT_VIEW_FACING, stamp, frame_id)
    m.pose.position = Point(x=at[0], y=at[1], z=at[2])
    m.scale = Vector3(x=0.0, y=0.0, z=0.2)  # text height, m
    m.color.r = m.color.g = m.color.b = m.color.a = 1.0
    m.text = text
    return m


def failed_markers(status: PlanStatus, text: str, stamp: Time, frame_id: str) -> MarkerArray:
    """After a plan that did not succeed: DELETEALL (the last plan is no longer what will be
    flown) and the status text at the frame's origin."""
    return MarkerArray(markers=[_delete_all(stamp, frame_id), status_text_marker(f"{status}: {text}"[:200], stamp, frame_id)])


def chaser_state_messages(chaser: Chaser, state: ChaserState, frame_id: str, base_frame: str = "base_link") -> tuple[JointState, Odometry]:
    """The chaser's ``joint_states`` and ``chaser/odometry`` for a state (what a simulated
    plant, a GNC stack and the arm's drivers publish; the inverse of
    ``validate.check_chaser_state``): the base pose in ``frame_id``, its twist in the base frame
    (nav_msgs' convention, Pinocchio's LOCAL base velocity), the arm joints by name."""
    stamp = to_time(state.stamp_s)
    nqb, nb = chaser.nq_base, chaser.nv_base
    joints = JointState(name=list(chaser.arm_joint_names), position=state.q[nqb:].tolist(), velocity=state.v[nb:].tolist())
    joints.header.stamp = stamp
    odom = Odometry(child_frame_id=base_frame)
    odom.header.stamp, odom.header.frame_id = stamp, frame_id
    qb, vb = state.q[:nqb], state.v[:nb]
    if chaser.planar:  # (x, y, cos, sin), (vx, vy, w) in the base frame
        yaw = float(np.arctan2(qb[3], qb[2]))
        position, quat = np.array([qb[0], qb[1], 0.0]), np.array([0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)])
        linear, angular = np.array([vb[0], vb[1], 0.0]), np.array([0.0, 0.0, vb[2]])
    else:  # (p, quaternion x y z w), (v, w) in the base frame
        position, quat, linear, angular = qb[:3], qb[3:7], vb[:3], vb[3:6]
    odom.pose.pose.position = Point(x=float(position[0]), y=float(position[1]), z=float(position[2]))
    odom.pose.pose.orientation = Quaternion(x=float(quat[0]), y=float(quat[1]), z=float(quat[2]), w=float(quat[3]))
    odom.twist.twist = Twist(linear=_vec(linear), angular=_vec(angular))
    return joints, odom


def target_odometry(estimate: TargetEstimate, frame_id: str, child_frame_id: str = "target") -> Odometry:
    """A target estimate as ``target/odometry`` (what a GNC stack publishes; the inverse of
    ``validate.check_odometry``): the centre-of-mass pose in ``frame_id``, the twist in the
    target body frame (nav_msgs' convention)."""
    odom = Odometry(child_frame_id=child_frame_id)
    odom.header.stamp, odom.header.frame_id = to_time(estimate.stamp_s), frame_id
    quat = np.asarray(estimate.orientation, dtype=float)
    R = quat_to_matrix(quat)
    p = estimate.com_position
    odom.pose.pose.position = Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))
    odom.pose.pose.orientation = Quaternion(x=float(quat[0]), y=float(quat[1]), z=float(quat[2]), w=float(quat[3]))
    odom.twist.twist = Twist(linear=_vec(R.T @ estimate.com_velocity), angular=_vec(R.T @ estimate.angular_velocity))
    return odom


def status_name(node_fqn: str) -> str:
    """The name of a planner node's status on ``/diagnostics``: its fully qualified name
    (without the leading slash) and the task, ``ff_planner: planning`` for the default node,
    ``robot1/ff_planner: planning`` in namespace ``robot1``."""
    return f"{node_fqn.lstrip('/')}: planning"


STATUS_NAME = status_name("/ff_planner")
"""The status name of the node ``/ff_planner`` (no namespace, not renamed)."""


def reports_idle(msg: DiagnosticArray, name: str = STATUS_NAME) -> bool:
    """True if ``msg`` holds the planner's status (``name``) saying ``state: idle`` (it is
    active, its NLPs are ready and nothing runs): what a client waits for before sending work."""
    return any(st.name == name and any(kv.key == "state" and kv.value == "idle" for kv in st.values) for st in msg.status)


def diagnostic_status(level: bytes, message: str, values: dict[str, str], name: str = STATUS_NAME) -> DiagnosticStatus:
    return DiagnosticStatus(
        level=level,
        name=name,
        message=message,
        hardware_id="ff_planner",
        values=[KeyValue(key=k, value=v) for k, v in values.items()],
    )
