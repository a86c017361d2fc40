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

from ff_planner.chaser_state import ChaserState
from ff_planner.ros.convert import chaser_state_messages, reports_idle, status_name, target_odometry, to_seconds
from ff_planner.ros.qos import LATCHED_QOS, RESULT_QOS
from ff_planner.sim.gnc_truth import (  # noqa: F401 - re-exported
    CHECKPOINT_S,
    PAPER_COM,
    PAPER_PERIOD_S,
    SPIN_DEG_S,
    Truth,
    paper_truth,
    random_phase,
    replay_plan_file,
    wrap_deg,
    yaw_of,
)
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
        yaw_planned = yaw_of(np.array([first.rotation.x, first.rotation.y, first.rotation.z, first.rotation.w]))
        yaw_err = wrap_deg(yaw_planned - math.atan2(s.q[3], s.q[2]))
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
