"""A GNC client that behaves like a real one (issue #22, item 5): it streams its CURRENT
estimates of a noise-free truth to ``ff-planner-node`` and checks what comes back.

**The truth.** The paper's generic S/C target (the ``target.*`` defaults of
``config/ff_planner.yaml``: 868.92 kg, 579.28 kg m^2, grasp point (0, -1.6, 0) m) spinning at
-5 deg/s about z, at an arbitrary phase: the paper's start geometry (the target at the
paper's t_0 pose, centre of mass (0.3149, 5.2615) m, yaw 0; the chaser at the origin, its arm
at rest at the Eq. 13 angles, its base with the Eq. 12 pre-load, ``preload_base_velocity``)
moved back by ``phase_s`` = D in [0, 72) s (a seedable random offset; 72 s is one target
revolution): at the client's t = D the scene is the paper's start. The target's motion is
``TargetMotion.retimed(-D)``; the chaser's state at t = 0 is ``chaser_state.rewind`` by D
from the paper's start, and it coasts rigidly (arm at rest) from there:
``chaser_state.propagate``.

**What it sends** (node clock = the client's clock; t = 0 when the client starts, or when it
first sees the planner idle with ``start_on_idle``):

* the measured chaser at ``chaser_rate_hz`` (50 Hz) on ``joint_states`` and
  ``chaser/odometry`` (``convert.chaser_state_messages``), stamped now; the estimates go out
  on the same timer, each at the first chaser tick at or after its time;
* mode ``stream``: the target's current truth on ``target/odometry`` at 10 Hz, stamped now
  (``convert.target_odometry``: pose in the inertial frame, twist in the body frame);
* mode ``per_second``: the same, once a second;
* mode ``action``: no topic estimates; ``wait_for_server()`` on ``<planner>/plan_capture``,
  then a goal at once with the current estimate (the chaser from the measured topics: the goal
  brings none); a rejected goal (the node not active yet) is sent again a second later.

The first estimate goes out ``FIRST_ESTIMATE_AFTER_S`` after t = 0, so that the node has a
measured chaser when it plans it.

**What it records**: every ``<planner>/joint_trajectory`` and ``<planner>/base_trajectory``
(paired by ``header.stamp``, the planned start) with its arrival time, the goal results'
trajectories, and a snapshot of the node's plan file (``output_dir``/plan.json, read when the
plan's PlanResult or goal result arrives: the node writes the file before answering).

**The checks** (``check``), against the truth, not against what the node believed:

* (i) the trajectory's start is in the future on arrival, at most ``MAX_LEAD_S`` after it;
* (ii) the base trajectory's first point is on the true chaser at the start (position
  within 2 mm, yaw within 0.05 deg), and the grasp frame at contact (numeric Pinocchio
  forward kinematics of the last point's arm joints and base pose) is on the TRUE grasp point
  at start + t_f (within 2 mm);
* (iii) the plan file replays independently (``replay_plan_file``: the method of
  test/test_plan_replay.py, RK4 with the file's torques linearly interpolated, Pinocchio's
  ABA; not ``ff_planner.verify``) onto the true grasp point within 2 mm and 2 mm/s.
"""

from __future__ import annotations

import json
import math
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pinocchio as pin
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.action import ActionClient
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory

from ff_planner.chaser_state import ChaserState, propagate, rewind
from ff_planner.model import Chaser, load_chaser
from ff_planner.momentum import preload_base_velocity
from ff_planner.online.requests import target_body
from ff_planner.paths import config_dir, data_root
from ff_planner.request import TargetEstimate
from ff_planner.ros.convert import chaser_state_messages, reports_idle, status_name, target_odometry, to_seconds
from ff_planner.ros.params import NodeConfig, defaults
from ff_planner.ros.qos import LATCHED_QOS, RESULT_QOS
from ff_planner.target import TargetMotion, TargetState
from ff_planner_msgs.action import PlanCapture
from ff_planner_msgs.msg import PlanResult

__all__ = [
    "Truth",
    "paper_truth",
    "random_phase",
    "StreamingGnc",
    "Received",
    "TrajectoryCheck",
    "replay_plan_file",
    "Mode",
    "PAPER_PERIOD_S",
]

Mode = Literal["stream", "per_second", "action"]
SPIN_DEG_S = -5.0
PAPER_PERIOD_S = 360.0 / abs(SPIN_DEG_S)
"""One target revolution, s (72 s): the phase is drawn in [0, this)."""
PAPER_COM = (0.3149, 5.2615, 0.0)
"""The target's centre of mass at the paper's start, m (its nozzle pointing at the chaser)."""
FIRST_ESTIMATE_AFTER_S = 0.1
"""The first target estimate goes out this long after t = 0 (the chaser state before it), s."""
MAX_LEAD_S = 80.0
"""(i): a trajectory's start is at most this long after its arrival, s."""
BASE_POSITION_TOL_M = 0.002
BASE_YAW_TOL_DEG = 0.05
GRASP_TOL_M = 0.002
REPLAY_POSITION_TOL_M = 0.002
REPLAY_VELOCITY_TOL_MPS = 0.002
REPLAY_FILE_WAIT_S = 30.0
"""(iii): how long the plan file of the last trajectory is waited for after it arrived, s."""
CHECKPOINT_S = 1.0
"""The truth chaser is kept every this many seconds of its march (queries propagate from the
nearest earlier one)."""


def random_phase(seed: int | None) -> float:
    """A phase D in [0, 72) s: seeded (reproducible) or, with None, from the OS's entropy."""
    return float(np.random.default_rng(seed).uniform(0.0, PAPER_PERIOD_S))


class Truth:
    """The noise-free scene at client time t (s; see the module text): the target's motion
    and the coasting chaser. Thread-safe; ``fork`` gives an independent copy (its own march),
    so that a long query (a check up to 80 s ahead) does not hold up the streaming."""

    def __init__(self, chaser: Chaser, target: TargetMotion, chaser0: ChaserState, phase_s: float) -> None:
        self.chaser = chaser
        self.target = target
        """Client time t -> the target (``TargetMotion`` with its reference at t = 0)."""
        self.chaser0 = chaser0
        """The chaser at t = 0 (stamp 0)."""
        self.phase_s = phase_s
        self._lock = threading.Lock()
        self._checkpoints: list[ChaserState] = [chaser0]
        self._cursor = chaser0

    def fork(self) -> Truth:
        return Truth(self.chaser, self.target, self.chaser0, self.phase_s)

    def chaser_at(self, t: float) -> ChaserState:
        """The chaser at client time t >= 0 (stamp t): coasting rigidly from t = 0, propagated
        from the latest state kept at or before t (the last answer, or a checkpoint every
        ``CHECKPOINT_S``): streaming queries step on by 20 ms at a time."""
        if t < 0:
            raise ValueError(f"the truth starts at t = 0, asked for t = {t}")
        with self._lock:
            k = int(t // CHECKPOINT_S)
            best = self._checkpoints[min(k, len(self._checkpoints) - 1)]
            if self._cursor.stamp_s <= t and self._cursor.stamp_s > best.stamp_s:
                best = self._cursor
            if t - best.stamp_s > CHECKPOINT_S:
                while len(self._checkpoints) <= k:
                    self._checkpoints.append(propagate(self.chaser, self._checkpoints[-1], CHECKPOINT_S))
                best = self._checkpoints[k]
            out = propagate(self.chaser, best, t - best.stamp_s) if t > best.stamp_s else best
            if out.stamp_s > self._cursor.stamp_s:
                self._cursor = out
            return out

    def estimate(self, t: float, stamp_s: float) -> TargetEstimate:
        """The target's true state at client time t as an estimate stamped ``stamp_s``."""
        st = self.target.state_at(t)
        return TargetEstimate(stamp_s, st.com_position, st.com_velocity, st.orientation, st.angular_velocity)


def paper_truth(phase_s: float, chaser: Chaser | None = None) -> Truth:
    """The paper's S/C target scene moved back by ``phase_s`` (the module text)."""
    cfg = NodeConfig(defaults())
    if chaser is None:
        chaser = load_chaser(config_dir() / "urdf" / "chaser_planar.urdf", cfg["root_joint"], cfg["grasp_frame"])
    body = target_body(cfg)
    at_paper_start = TargetState(
        0.0, np.array(PAPER_COM), np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), np.array([0.0, 0.0, math.radians(SPIN_DEG_S)])
    )
    paper = TargetMotion(body, at_paper_start)
    target = paper.retimed(-phase_s)
    q_start = chaser.configuration(np.radians(cfg["arm_initial_positions_deg"]))
    v_start = preload_base_velocity(chaser, q_start, paper.angular_momentum())
    chaser0 = rewind(chaser, ChaserState(phase_s, q_start, v_start), phase_s)
    return Truth(chaser, target, ChaserState(0.0, chaser0.q, chaser0.v), phase_s)


# -- the checks ---------------------------------------------------------------------------------
def _yaw(quat_xyzw: np.ndarray) -> float:
    x, y, z, w = quat_xyzw
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def _wrap_deg(a_rad: float) -> float:
    return abs(math.degrees(math.atan2(math.sin(a_rad), math.cos(a_rad))))


def replay_plan_file(data: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """The grasp frame's position and velocity (world) at t_f from the plan file alone: its
    initial state, its torques linearly interpolated, classical RK4 on the manifold with four
    steps per sample, Pinocchio's ABA (the method of test/test_plan_replay.py, independent of
    ``ff_planner.verify``). Planar root joint."""
    model = pin.buildModelFromUrdf(str(data_root() / data["urdf"]), pin.JointModelPlanar())
    model.gravity = pin.Motion.Zero()
    d = model.createData()
    p0, quat = np.array(data["base_position"][0]), np.array(data["base_orientation"][0])
    R = pin.Quaternion(quat[3], *quat[:3]).toRotationMatrix()
    v_lin = R.T @ np.array(data["base_linear_velocity"][0])
    w = R.T @ np.array(data["base_angular_velocity"][0])
    q = np.concatenate([p0[:2], [R[0, 0], R[1, 0]], data["q_arm"][0]])
    v = np.concatenate([v_lin[:2], [w[2]], data["v_arm"][0]])
    t, tau = np.array(data["t"]), np.array(data["tau"])
    steps = 4 * (len(t) - 1)
    h = t[-1] / steps
    full = np.zeros(model.nv)

    def acc(time_s: float, qq: np.ndarray, vv: np.ndarray) -> np.ndarray:
        full[3:] = [np.interp(time_s, t, col) for col in tau.T]
        return np.asarray(pin.aba(model, d, qq, vv, full))

    for k in range(steps):
        s = k * h
        a1 = acc(s, q, v)
        a2 = acc(s + h / 2, pin.integrate(model, q, h / 2 * v), v + h / 2 * a1)
        a3 = acc(s + h / 2, pin.integrate(model, q, h / 2 * (v + h / 2 * a1)), v + h / 2 * a2)
        a4 = acc(s + h, pin.integrate(model, q, h * (v + h / 2 * a2)), v + h * a3)
        q = pin.integrate(model, q, h / 6 * (6 * v + h * (a1 + a2 + a3)))
        v = v + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
    pin.forwardKinematics(model, d, q, v)
    pin.updateFramePlacements(model, d)
    fid = model.getFrameId(data["grasp_frame"])
    return d.oMf[fid].translation.copy(), pin.getFrameVelocity(model, d, fid, pin.LOCAL_WORLD_ALIGNED).linear.copy()


@dataclass
class Received:
    """One plan as it came back: its trajectories, when they arrived (client time), where
    from (``topic`` or ``action``) and the plan file's snapshot (None if not matched)."""

    start_stamp_s: float
    """header.stamp, node clock, s."""
    arrival_s: float
    source: str
    joint: JointTrajectory | None = None
    base: MultiDOFJointTrajectory | None = None
    plan_file: dict[str, Any] | None = None

    @property
    def complete(self) -> bool:
        return self.joint is not None and self.base is not None and len(self.joint.points) > 0 and len(self.base.points) > 0

    @property
    def tf_s(self) -> float:
        assert self.joint is not None
        return to_seconds_duration(self.joint.points[-1].time_from_start)


def to_seconds_duration(d: Any) -> float:
    return float(d.sec + 1e-9 * d.nanosec)


@dataclass
class TrajectoryCheck:
    """The checks' numbers for one trajectory (client times, s; errors in m, m/s, deg)."""

    source: str
    arrival_s: float
    start_s: float
    tf_s: float
    lead_s: float
    """start - arrival: (i) wants it in (0, MAX_LEAD_S]."""
    base_position_error_m: float
    base_yaw_error_deg: float
    grasp_error_m: float
    """(ii): FK at the last point against the true grasp point at start + t_f."""
    replay_position_error_m: float = math.nan
    replay_velocity_error_mps: float = math.nan
    """(iii): the plan file's replay against the true grasp point at start + t_f."""
    replay_vs_file_m: float = math.nan
    """The replay against the file's own grasp_position_tf (what the node believed)."""
    replayed: bool = False
    points: int = 0
    """The joint trajectory's points."""
    notes: list[str] = field(default_factory=list)

    def failures(self, replay: bool = True) -> list[str]:
        """What is out of bounds: (i), (ii), and (iii) if ``replay``."""
        out = []
        if not 0.0 < self.lead_s <= MAX_LEAD_S:
            out.append(f"(i) start {self.lead_s:.3f} s after arrival, not in (0, {MAX_LEAD_S}]")
        if not self.base_position_error_m <= BASE_POSITION_TOL_M:
            out.append(f"(ii) base start {1000 * self.base_position_error_m:.3f} mm off the true chaser")
        if not self.base_yaw_error_deg <= BASE_YAW_TOL_DEG:
            out.append(f"(ii) base yaw at the start {self.base_yaw_error_deg:.4f} deg off the true chaser")
        if not self.grasp_error_m <= GRASP_TOL_M:
            out.append(f"(ii) grasp frame at contact {1000 * self.grasp_error_m:.3f} mm off the true grasp point")
        if replay:
            if not self.replayed:
                out.append("(iii) no plan file matched this trajectory")
            elif not (self.replay_position_error_m <= REPLAY_POSITION_TOL_M and self.replay_velocity_error_mps <= REPLAY_VELOCITY_TOL_MPS):
                out.append(
                    f"(iii) the plan file replays {1000 * self.replay_position_error_m:.3f} mm, "
                    f"{1000 * self.replay_velocity_error_mps:.3f} mm/s off the true grasp point"
                )
        return out

    def line(self) -> str:
        s = (
            f"{self.source}: arrived t = {self.arrival_s:.2f} s, start t = {self.start_s:.2f} s ({self.lead_s:.2f} s ahead), "
            f"t_f {self.tf_s:.2f} s; base at start {1000 * self.base_position_error_m:.3f} mm / {self.base_yaw_error_deg:.4f} deg, "
            f"grasp at contact {1000 * self.grasp_error_m:.3f} mm"
        )
        if self.replayed:
            s += f"; plan file replay {1000 * self.replay_position_error_m:.3f} mm / {1000 * self.replay_velocity_error_mps:.3f} mm/s"
        return s


class StreamingGnc(Node):
    """The streaming GNC client (module text). ``planner`` is the planner node's fully
    qualified name; ``plan_file`` the node's plan.json (None: no snapshots, no check iii)."""

    def __init__(
        self,
        truth: Truth,
        *,
        mode: Mode = "stream",
        planner: str = "/ff_planner",
        plan_file: Path | None = None,
        start_on_idle: bool = False,
        target_rate_hz: float = 10.0,
        chaser_rate_hz: float = 50.0,
        frame_id: str = "inertial",
        name: str = "streaming_gnc",
        **kwargs: Any,
    ) -> None:
        super().__init__(name, **kwargs)
        self.truth = truth
        self._check_truth = truth.fork()
        self.mode = mode
        self.planner = planner.rstrip("/")
        self.plan_file = plan_file
        self.frame_id = frame_id
        self.start_on_idle = start_on_idle
        self.t0_s: float | None = None if start_on_idle else self._now_s()
        """The node clock at the client's t = 0."""
        self.idle_seen_s: float | None = None
        """Client time the planner was first seen idle."""
        self.first_estimate_after_idle_s: float | None = None
        """Client time of the first estimate (or goal) sent after that."""
        self.estimates_sent = 0
        self.goals_sent = 0
        self.goals_rejected = 0
        self.goal_results: list[Any] = []
        self.plan_results: list[PlanResult] = []
        self.received: list[Received] = []
        self._by_stamp: dict[int, Received] = {}
        self._lock = threading.Lock()
        self._status_name = status_name(self.planner)

        self._pub_joints = self.create_publisher(JointState, "joint_states", 10)
        self._pub_base = self.create_publisher(Odometry, "chaser/odometry", 10)
        self._pub_target = self.create_publisher(Odometry, "target/odometry", QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)
        self.create_subscription(JointTrajectory, f"{self.planner}/joint_trajectory", self._on_joint, LATCHED_QOS)
        self.create_subscription(MultiDOFJointTrajectory, f"{self.planner}/base_trajectory", self._on_base, LATCHED_QOS)
        self.create_subscription(PlanResult, f"{self.planner}/plan_result", self._on_result, RESULT_QOS)
        self.create_timer(1.0 / chaser_rate_hz, self._publish_chaser)
        self._action: ActionClient | None = None
        self._goal_pending = False
        self._next_goal_s = 0.0
        if mode == "action":
            self._action = ActionClient(self, PlanCapture, f"{self.planner}/plan_capture")
            self.create_timer(0.05, self._goal_tick)
        self._estimate_period_s = 1.0 / (target_rate_hz if mode == "stream" else 1.0)
        self._next_estimate_t = FIRST_ESTIMATE_AFTER_S
        """Client time of the next estimate (due at the first chaser tick at or after it)."""

    # -- time -------------------------------------------------------------------------------------
    def _now_s(self) -> float:
        return float(self.get_clock().now().nanoseconds * 1e-9)

    def client_time(self, node_clock_s: float) -> float:
        """Client time t of a node clock reading (NaN before t = 0)."""
        return node_clock_s - self.t0_s if self.t0_s is not None else math.nan

    def t(self) -> float:
        return self.client_time(self._now_s())

    # -- what it sends ----------------------------------------------------------------------------
    def _publish_chaser(self) -> None:
        if self.t0_s is None:
            return
        now = self._now_s()
        s = self.truth.chaser_at(now - self.t0_s)
        joints, odom = chaser_state_messages(self.truth.chaser, ChaserState(now, s.q, s.v), self.frame_id)
        self._pub_joints.publish(joints)
        self._pub_base.publish(odom)
        t = now - self.t0_s
        if self.mode != "action" and t >= self._next_estimate_t - 1e-3:
            self._next_estimate_t = max(self._next_estimate_t + self._estimate_period_s, t)
            self._publish_target()

    def current_estimate(self) -> Odometry | None:
        """The target's truth now, stamped now (None before t = 0 + FIRST_ESTIMATE_AFTER_S)."""
        if self.t0_s is None:
            return None
        now = self._now_s()
        t = now - self.t0_s
        if t < FIRST_ESTIMATE_AFTER_S:
            return None
        return target_odometry(self.truth.estimate(t, now), self.frame_id)

    def _note_sent(self) -> None:
        t = self.t()
        if self.idle_seen_s is not None and self.first_estimate_after_idle_s is None:
            self.first_estimate_after_idle_s = t

    def _publish_target(self) -> None:
        msg = self.current_estimate()
        if msg is None:
            return
        self._pub_target.publish(msg)
        self.estimates_sent += 1
        self._note_sent()

    def _goal_tick(self) -> None:
        """Action mode: once the server is there, a goal with the current estimate (again a
        second after a rejection)."""
        assert self._action is not None
        if self._goal_pending or self.goal_results or self.t0_s is None or self._now_s() < self._next_goal_s:
            return
        if not self._action.server_is_ready():
            return
        msg = self.current_estimate()
        if msg is None:
            return
        goal = PlanCapture.Goal(request_id=f"gnc-{self.goals_sent + 1}", target=msg)
        self._goal_pending = True
        self.goals_sent += 1
        sent_t = self.t()
        future = self._action.send_goal_async(goal)

        def on_response(f: Any) -> None:
            handle = f.result()
            if handle is None or not handle.accepted:
                self.goals_rejected += 1
                self._goal_pending = False
                self._next_goal_s = self._now_s() + 1.0
                return
            if self.first_estimate_after_idle_s is None:  # accepted: the node is active (idle or about to be)
                self.first_estimate_after_idle_s = sent_t
            handle.get_result_async().add_done_callback(on_result)

        def on_result(f: Any) -> None:
            arrival = self.t()
            result = f.result().result
            self.goal_results.append(result)
            self._goal_pending = False
            if result.status == PlanResult.STATUS_SOLVED and len(result.joint_trajectory.points) > 0:
                data = self._snapshot(to_seconds_duration(result.joint_trajectory.points[-1].time_from_start))
                with self._lock:  # the same plan also came on the topics: one record, the result's
                    stamp = to_seconds(result.joint_trajectory.header.stamp)
                    rec = self._by_stamp.get(round(stamp * 1e9)) or self._record(stamp, "joint")
                    rec.source, rec.arrival_s = "action", arrival
                    rec.joint, rec.base = result.joint_trajectory, result.base_trajectory
                    rec.plan_file = rec.plan_file or data

        future.add_done_callback(on_response)

    def wait_for_server(self, timeout_sec: float | None = None) -> bool:
        """Action mode: ``ActionClient.wait_for_server`` (call it off the executor's thread)."""
        assert self._action is not None
        return bool(self._action.wait_for_server(timeout_sec=timeout_sec))

    # -- what comes back --------------------------------------------------------------------------
    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        if self.idle_seen_s is None and reports_idle(msg, self._status_name):
            if self.t0_s is None:  # start_on_idle: t = 0 now, the chaser first
                self.t0_s = self._now_s()
                self._publish_chaser()
            self.idle_seen_s = self.t()

    def _record(self, stamp_s: float, slot: str) -> Received:
        """The record that waits for this plan's ``slot`` (``joint`` or ``base``): the node
        publishes a plan's two trajectories back to back, with the same stamp; a re-plan of the
        same start (a capture window re-planned from a later estimate) has that stamp too, and
        gets a record of its own."""
        key = round(stamp_s * 1e9)
        rec = self._by_stamp.get(key)
        if rec is None or getattr(rec, slot) is not None:
            rec = Received(stamp_s, self.t(), "topic")
            self._by_stamp[key] = rec
            self.received.append(rec)
        return rec

    def _on_joint(self, msg: JointTrajectory) -> None:
        with self._lock:
            self._record(to_seconds(msg.header.stamp), "joint").joint = msg

    def _on_base(self, msg: MultiDOFJointTrajectory) -> None:
        with self._lock:
            self._record(to_seconds(msg.header.stamp), "base").base = msg

    def _on_result(self, msg: PlanResult) -> None:
        self.plan_results.append(msg)
        if msg.status != PlanResult.STATUS_SOLVED:
            return
        data = self._snapshot(msg.final_time_s)
        if data is None:
            return
        with self._lock:  # the newest topic plan with that t_f
            for rec in reversed(self.received):
                if rec.source == "topic" and rec.complete and rec.plan_file is None and abs(rec.tf_s - msg.final_time_s) < 1e-6:
                    rec.plan_file = data
                    break

    def _snapshot(self, tf_s: float) -> dict[str, Any] | None:
        """The plan file if it holds the plan of duration ``tf_s`` (read now: the node wrote it
        before answering and writes the next one only after its next solve)."""
        if self.plan_file is None:
            return None
        try:
            data = json.loads(self.plan_file.read_text())
        except (OSError, ValueError):
            return None
        return data if abs(float(data["t"][-1]) - tf_s) < 1e-6 else None

    def completed(self) -> list[Received]:
        with self._lock:
            return [r for r in self.received if r.complete]

    # -- the checks -------------------------------------------------------------------------------
    def check(self, rec: Received, replay: bool = True) -> TrajectoryCheck:
        """(i)-(iii) for one trajectory (module text); (iii) only with ``replay`` and a plan file."""
        assert rec.joint is not None and rec.base is not None and self.t0_s is not None
        truth, chaser = self._check_truth, self.truth.chaser
        start = rec.start_stamp_s - self.t0_s
        tf = rec.tf_s
        first = rec.base.points[0].transforms[0]
        s = truth.chaser_at(max(start, 0.0))
        base_err = float(np.linalg.norm(np.array([first.translation.x, first.translation.y]) - s.q[:2]))
        yaw_planned = _yaw(np.array([first.rotation.x, first.rotation.y, first.rotation.z, first.rotation.w]))
        yaw_err = _wrap_deg(yaw_planned - math.atan2(s.q[3], s.q[2]))
        last = rec.base.points[-1]
        lt = last.transforms[0]
        if abs(to_seconds_duration(last.time_from_start) - tf) > 1e-6:
            raise ValueError("the joint and base trajectories end at different times")
        q = chaser.configuration(
            np.array(rec.joint.points[-1].positions),
            (lt.translation.x, lt.translation.y, lt.translation.z),
            (lt.rotation.x, lt.rotation.y, lt.rotation.z, lt.rotation.w),
        )
        d = chaser.model.createData()
        pin.framesForwardKinematics(chaser.model, d, q)
        tool = d.oMf[chaser.grasp_frame_id()].translation
        g_pos, g_vel, _ = truth.target.grasp(start + tf)
        out = TrajectoryCheck(
            source=rec.source,
            arrival_s=rec.arrival_s,
            start_s=start,
            tf_s=tf,
            lead_s=start - rec.arrival_s,
            base_position_error_m=base_err,
            base_yaw_error_deg=yaw_err,
            grasp_error_m=float(np.linalg.norm(tool - g_pos)),
            points=len(rec.joint.points),
        )
        if start < 0:
            out.notes.append("the start is before the client's t = 0: the base was compared with the chaser at t = 0")
        if replay and rec.plan_file is not None:
            p, v = replay_plan_file(rec.plan_file)
            out.replayed = True
            out.replay_position_error_m = float(np.linalg.norm(p - g_pos))
            out.replay_velocity_error_mps = float(np.linalg.norm(v - g_vel))
            out.replay_vs_file_m = float(np.linalg.norm(p - np.array(rec.plan_file["target"]["grasp_position_tf"])))
        return out

    def latency_s(self) -> float:
        """The first trajectory's arrival minus the first estimate sent after the planner was
        seen idle, s (NaN if either is missing)."""
        done = self.completed()
        if not done or self.first_estimate_after_idle_s is None:
            return math.nan
        return min(r.arrival_s for r in done) - self.first_estimate_after_idle_s


def spin_checking(
    spin_once: Callable[[], None],
    gnc: StreamingGnc,
    *,
    want: int,
    timeout_s: float,
    replay_last: bool = True,
    alive: Callable[[], bool] = lambda: True,
) -> list[TrajectoryCheck]:
    """Spin (``spin_once``) until ``want`` complete trajectories have arrived or ``timeout_s``
    passed (or ``alive()`` says the planner is gone), then check them all: (i)-(ii) for each,
    (iii) for the last with ``replay_last`` (its plan file is waited for a few more seconds)."""
    import time

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and len(gnc.completed()) < want and alive():
        spin_once()
    done = gnc.completed()
    if replay_last and done and done[-1].plan_file is None:
        # the node writes the plan file after publishing the trajectory and before its
        # PlanResult; a long (stretched) plan's file and figure take seconds to write (a 55 s
        # plan was not matched within the 5 s waited before), so the file is read again until
        # it holds this plan (same t_f) or REPLAY_FILE_WAIT_S pass; and the plan's answer (a
        # solved PlanResult or goal result, which the node sends after the file) is waited for too
        last = done[-1]
        until = time.monotonic() + REPLAY_FILE_WAIT_S
        next_read = 0.0

        def answered() -> bool:
            return any(int(r.status) == PlanResult.STATUS_SOLVED for r in [*gnc.plan_results, *gnc.goal_results])

        while time.monotonic() < until and (last.plan_file is None or not answered()):
            spin_once()
            if last.plan_file is None and time.monotonic() >= next_read:
                next_read = time.monotonic() + 0.25
                data = gnc._snapshot(last.tf_s)
                if data is not None:
                    last.plan_file = data
    return [gnc.check(r, replay=replay_last and k == len(done) - 1) for k, r in enumerate(done)]


# -- a session against a node in its own process (the demo, the ROS test) -----------------------
@dataclass
class Session:
    """What one client run against a node measured (client times, s)."""

    mode: str
    phase_s: float
    staged: bool
    checks: list[TrajectoryCheck]
    latency_s: float
    """First trajectory's arrival minus the first estimate (or accepted goal) sent after the
    node was seen idle."""
    idle_seen_s: float | None
    first_estimate_after_idle_s: float | None
    trajectories: int
    estimates_sent: int
    goals_sent: int
    goals_rejected: int
    plan_results: list[tuple[int, str]]
    """(status, status_text) of the PlanResults (and goal results) received."""
    node_returncode: int | None
    node_log: str

    def failures(self, *, want: int, max_latency_s: float, replay_last: bool = True) -> list[str]:
        """Why the run does not meet the brief: latency, count, (i) for all, (ii) for all
        (only the last is required, but every one is reported), (iii) for the last."""
        out = []
        if not self.latency_s <= max_latency_s:
            out.append(f"first trajectory {self.latency_s:.2f} s after the first estimate sent once idle (at most {max_latency_s} s)")
        if self.trajectories < want:
            out.append(f"{self.trajectories} trajectories, wanted {want}")
        for k, c in enumerate(self.checks):
            last = k == len(self.checks) - 1
            fails = c.failures(replay=replay_last and last)
            out += [f"trajectory {k + 1}: {f}" for f in fails if last or f.startswith("(i)")]
        return out

    def summary(self) -> str:
        def at(t: float | None) -> str:
            return "-" if t is None else f"{t:.2f}"

        sent = "the accepted goal sent" if self.mode == "action" else "first estimate after it"
        lines = [
            f"{self.mode}{' (staged)' if self.staged else ''}: phase D = {self.phase_s:.2f} s; node idle seen at t = "
            f"{at(self.idle_seen_s)} s, {sent} at t = {at(self.first_estimate_after_idle_s)} s; "
            f"first trajectory {self.latency_s:.2f} s later; {self.trajectories} trajectories; "
            f"{self.estimates_sent} estimates, {self.goals_sent} goals ({self.goals_rejected} rejected) sent",
        ]
        lines += [f"  {k + 1}. {c.line()}" for k, c in enumerate(self.checks)]
        statuses: dict[str, int] = {}
        for status, text in self.plan_results:
            key = f"{status} ({text[:120]})" if status else "0 (solved)"
            statuses[key] = statuses.get(key, 0) + 1
        lines += [f"  plan result {k}: x{n}" for k, n in statuses.items()]
        return "\n".join(lines)


def run_session(
    mode: Mode,
    *,
    phase_s: float,
    output_dir: Path,
    node_exe: Path,
    domain_id: int,
    want: int,
    timeout_s: float,
    staged: bool = False,
    node_params: dict[str, str] | None = None,
    node_cwd: Path | None = None,
    replay_last: bool = True,
    echo: Callable[[str], None] | None = None,
    start_on_idle: bool | None = None,
) -> Session:
    """Start ``node_exe`` (its default parameters, ``output_dir`` and ``node_params``; with
    ``staged`` also ``start_delay_s`` = D - ``FIRST_ESTIMATE_AFTER_S`` and the client's clock
    starting when the node is idle: the old staging, a plan at the paper's instant) on
    ``domain_id``, run the client in ``mode`` from phase ``phase_s`` until ``want``
    trajectories (``timeout_s`` after the client starts), check them, stop the node.

    ``start_on_idle`` (default: staged, or a streaming mode): the truth's t = 0 is when the
    node first reports itself idle, so that the phase is the phase the planner meets (a node
    start-up of 10-25 s would otherwise move it on); the action mode sends its goal at once,
    while the node still configures, so its clock starts with the client."""
    import os
    import subprocess
    import tempfile

    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    output_dir = Path(output_dir).resolve()
    output_dir.mkdir(parents=True, exist_ok=True)
    params = {"output_dir": str(output_dir), **(node_params or {})}
    if staged:
        params["start_delay_s"] = f"{max(phase_s - FIRST_ESTIMATE_AFTER_S, 0.0):.6f}"
    args = [str(node_exe), "--ros-args", *[a for k, v in params.items() for a in ("-p", f"{k}:={v}")]]
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    log = tempfile.TemporaryFile(mode="w+")  # a file, not a pipe: a full pipe would stall the node
    proc = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, text=True, env=env, cwd=node_cwd)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    executor = SingleThreadedExecutor(context=ctx)
    gnc: StreamingGnc | None = None
    try:
        truth = paper_truth(phase_s)
        on_idle = (staged or mode != "action") if start_on_idle is None else start_on_idle
        gnc = StreamingGnc(truth, mode=mode, plan_file=output_dir / "plan.json", start_on_idle=on_idle, context=ctx)
        executor.add_node(gnc)
        if echo:
            echo(f"client: {mode}, phase D = {phase_s:.2f} s{' (staged)' if staged else ''}; waiting for the node ...")
        checks = spin_checking(
            lambda: executor.spin_once(timeout_sec=0.02), gnc, want=want, timeout_s=timeout_s, replay_last=replay_last,
            alive=lambda: proc.poll() is None,
        )
        results = [(int(r.status), str(r.status_text)) for r in gnc.plan_results]
        results += [(int(r.status), str(r.status_text)) for r in gnc.goal_results]
        session = Session(
            mode=mode,
            phase_s=phase_s,
            staged=staged,
            checks=checks,
            latency_s=gnc.latency_s(),
            idle_seen_s=gnc.idle_seen_s,
            first_estimate_after_idle_s=gnc.first_estimate_after_idle_s,
            trajectories=len(gnc.completed()),
            estimates_sent=gnc.estimates_sent,
            goals_sent=gnc.goals_sent,
            goals_rejected=gnc.goals_rejected,
            plan_results=results,
            node_returncode=None,
            node_log="",
        )
    finally:
        if gnc is not None:
            gnc.destroy_node()
        executor.shutdown()
        ctx.try_shutdown()
        if proc.poll() is None:
            proc.send_signal(2)  # SIGINT: the node stops its worker and exits
        try:
            rc: int | None = proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            rc = proc.wait(timeout=10)
        log.seek(0)
        text = log.read()
        log.close()
    session.node_returncode = rc
    session.node_log = text
    return session
