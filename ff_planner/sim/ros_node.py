"""``ff-planner-sim``: the closed loop of ``ff_planner.sim.closed_loop`` over ROS 2 (node name
``ff_planner_sim``). It plays the plant and the GNC for ``ff-planner-node``:

* **Clock.** It owns the clock: ``/clock`` (both nodes on ``use_sim_time``) at
  ``clock_rate_hz``, starting at ``T0_S``; the plant's time t = clock - ``T0_S``. The loop
  runs at ``real_time_factor`` of the wall clock (below 1 the planner's solves take less
  simulated time: a faster computer).
* **Truth.** The scenario's start geometry at t = D, the phase: by default (``random_phase``)
  D is drawn from ``seed`` in [0, one target revolution) — an arbitrary phase, for a planner
  with its default parameters that finds its capture window itself; ``phase_s`` >= 0 sets
  D (before ``random_phase``); with neither, D = ``lead_s`` (the staged loop: the
  planner's ``start_delay_s`` should be ``lead_s``). A phase whose next window the planner
  cannot see yet (more than one target revolution away: the chaser's base turns too) is
  reached within ``max_time_s`` of simulated time (240 s).
* **The GNC.** At t = 0 it pre-loads the base from its first estimate, with the planner's
  model: the chaser is the one that reaches the scenario's start at D with the
  estimated pre-load (Eq. 12), rewound from there (``chaser_state.rewind``); the arm at
  rest. It publishes the plant's state on ``joint_states`` and ``chaser/odometry`` at
  ``state_rate_hz`` and noisy target estimates (``noise``: a model name or YAML file,
  ``ff_planner.sim.noise``; the grasp-point error is not sent, odometry has no field for it)
  on ``target/odometry`` at ``estimate_rate_hz`` (0: the model's rate, 10 Hz for the
  default), each the current estimate stamped now.
* **The plant** (``ff_planner.sim.plant``): Pinocchio with the base inertia off by the noise
  model's error, driven at ``controller_rate_hz`` by the joint controller following the
  latest trajectory received on ``/ff_planner/joint_trajectory`` (sampled as
  joint_trajectory_controller does, ``ff_planner.sampled_trajectory``). A new trajectory takes over at
  its ``header.stamp`` (a joining re-plan); until the first one starts the arm is held.
* **Contact** at the executing trajectory's end: the grasp frame against the true grasp
  feature. The result (``"schema": "ff_planner.sim/2"``: ``contact``, ``replans`` — every
  trajectory received, with its jump against the executing one at its start —, ``noise``,
  ``series``) is written to ``output`` and the node stops.
* **Through capture** (``through_capture``, needs ``engine`` ``mujoco``: the plant is then
  ``ff_planner.sim.mujoco_plant.MujocoPlant`` holding the true target): at contact the loop
  goes on as ``ff-planner simulate --through-capture`` does (``ff_planner.sim.capture``, as the
  scenario's ``capture`` section sets it: the grip closes inside its envelope, the joints
  servo-lock for ``capture_lock_time_s`` (0: the section's, default 20 s), then the reaction
  wheels stabilise the stack unless ``attitude_control`` is false), at ``capture_real_time_factor``
  of the wall clock, publishing the clock, ``joint_states``, ``chaser/odometry`` and the stack
  as one body on ``stack/odometry`` (nav_msgs/Odometry, frame ``inertial``, child ``stack``:
  its centre of mass, the base's orientation, that centre's velocity and the rigid stack's
  rate, body frame) at ``state_rate_hz``; the result gains ``capture`` and ``post_capture``.

Parameters are read once at start-up (``ros2 run``-style overrides); bad values are refused
with the reason and the node exits with code 2.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from ff_planner.chaser_state import ChaserState, rewind
from ff_planner.errors import FFPlannerError, RefusedInput, SettingsError
from ff_planner.model import load_chaser
from ff_planner.momentum import momentum_to_balance, preload_base_velocity
from ff_planner.paths import resolve_repo_path
from ff_planner.plan import json_safe
from ff_planner.request import TargetEstimate
from ff_planner.ros.convert import chaser_state_messages, reports_idle, target_odometry, to_time
from ff_planner.ros.qos import LATCHED_QOS, RESULT_QOS
from ff_planner.ros.validate import check_joint_trajectory
from ff_planner.sampled_trajectory import SampledTrajectory
from ff_planner.scenario import load_scenario, request_from_scenario
from ff_planner.sim.capture import CaptureOutcome, CaptureRun, CaptureSettings, PostCapture
from ff_planner.sim.closed_loop import ENGINES, SCHEMA, Contact, axis_error_deg
from ff_planner.sim.mujoco_plant import MujocoPlant
from ff_planner.sim.noise import Estimator, load_noise
from ff_planner.sim.plant import ControllerGains, JointTrackingController, Plant
from ff_planner.target import TargetMotion, matrix_to_quat
from ff_planner_msgs.msg import PlanResult

__all__ = ["SimNode", "main", "T0_S"]

T0_S = 1000.0
"""The clock at the plant's t = 0, s (a clock at 0 reads as "no stamp" to some tools)."""

PARAMETERS: dict[str, Any] = {
    "scenario": "config/scenarios/paper_sc_target.yaml",
    "noise": "default",
    "seed": 0,
    "lead_s": 4.0,
    "phase_s": -1.0,
    "random_phase": True,
    "estimate_rate_hz": 0.0,
    "real_time_factor": 0.25,
    "controller_rate_hz": 500.0,
    "bandwidth_hz": 2.0,
    "state_rate_hz": 50.0,
    "clock_rate_hz": 100.0,
    "max_time_s": 240.0,
    "wait_for_planner_s": 300.0,
    "trajectory_topic": "/ff_planner/joint_trajectory",
    "result_topic": "/ff_planner/plan_result",
    "output": "",
    "engine": "pinocchio",
    "through_capture": False,
    "capture_lock_time_s": 0.0,
    "attitude_control": True,
    "capture_real_time_factor": 1.0,
}
"""Name -> default; the type of the default is the parameter's."""


@dataclass
class _Received:
    trajectory: SampledTrajectory
    received_t_s: float
    jump_rad: float = math.nan
    jump_rad_s: float = math.nan
    used: bool = False


class SimNode(Node):
    """Node ``ff_planner_sim`` (module text). Raises FFPlannerError on a bad parameter."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("ff_planner_sim", **kwargs)
        for name, default in PARAMETERS.items():
            self.declare_parameter(name, default)
        p = {name: self.get_parameter(name).value for name in PARAMETERS}
        self.params = p
        for name in ("lead_s", "real_time_factor", "controller_rate_hz", "bandwidth_hz", "state_rate_hz", "clock_rate_hz", "max_time_s"):
            if not (isinstance(p[name], float) and math.isfinite(p[name]) and p[name] > 0):
                raise RefusedInput(f"parameter {name} must be a finite number > 0, got {p[name]!r}")
        if not 10 <= p["controller_rate_hz"] <= 10000:
            raise RefusedInput(f"parameter controller_rate_hz must be in [10, 10000] Hz, got {p['controller_rate_hz']}")
        if not (isinstance(p["phase_s"], float) and math.isfinite(p["phase_s"])):
            raise RefusedInput(f"parameter phase_s must be a finite number (< 0: lead_s), got {p['phase_s']!r}")
        if not (isinstance(p["estimate_rate_hz"], float) and 0 <= p["estimate_rate_hz"] <= 1000):
            raise RefusedInput(f"parameter estimate_rate_hz must be in [0, 1000] Hz (0: the noise model's), got {p['estimate_rate_hz']!r}")
        if p["engine"] not in ENGINES:
            raise RefusedInput(f"parameter engine must be one of {list(ENGINES)}, got {p['engine']!r}")
        if p["through_capture"] and p["engine"] != "mujoco":
            raise RefusedInput(f"parameter through_capture needs engine 'mujoco' (its plant holds the target and the grip), got {p['engine']!r}")
        factor = p["capture_real_time_factor"]
        if not (isinstance(factor, float) and math.isfinite(factor) and factor > 0):
            raise RefusedInput(f"parameter capture_real_time_factor must be a finite number > 0, got {p['capture_real_time_factor']!r}")
        sc = load_scenario(resolve_repo_path(p["scenario"]))
        try:
            # the scenario's capture section; capture_lock_time_s > 0 sets its lock time, and
            # attitude_control false turns its wheels off
            given: dict[str, Any] = dict(sc.capture)
            if not (isinstance(p["capture_lock_time_s"], float) and math.isfinite(p["capture_lock_time_s"]) and p["capture_lock_time_s"] >= 0):
                raise SettingsError(f"capture_lock_time_s must be a finite number >= 0 (0: the scenario's), got {p['capture_lock_time_s']!r}")
            if p["capture_lock_time_s"] > 0:
                given["lock_time_s"] = p["capture_lock_time_s"]
            given["attitude_control"] = bool(given.get("attitude_control", True)) and p["attitude_control"] is True
            self.capture_settings = dataclasses.replace(CaptureSettings(), **given).checked()
        except FFPlannerError as exc:
            raise RefusedInput(f"the scenario's capture section or parameter capture_lock_time_s / attitude_control: {exc}") from exc
        self.noise = load_noise(p["noise"])
        self.chaser = load_chaser(sc.chaser.urdf, sc.chaser.root_joint, sc.chaser.grasp_frame)
        request = request_from_scenario(sc, self.chaser)
        self.lead = p["lead_s"]
        if p["phase_s"] >= 0:
            self.lead = p["phase_s"]
        elif p["random_phase"]:  # one revolution of the scenario's target (a steady spin's period)
            spin = float(np.linalg.norm(sc.target.state.angular_velocity))
            period = 2 * math.pi / spin if spin > 0 else 60.0
            self.lead = float(np.random.default_rng([int(p["seed"]), 22]).uniform(0.0, period))
        self.estimate_rate_hz = p["estimate_rate_hz"] or self.noise.estimate_rate_hz
        # the truth: the scenario's target at its pose at t = lead (the phase D)
        self.truth = TargetMotion(sc.target.body, sc.target.state).retimed(-self.lead)
        self.estimator = Estimator(self.truth, self.noise, np.random.default_rng(int(p["seed"])), self.chaser.planar)
        first, _ = self.estimator.estimate(0.0)
        body0 = self.estimator.body(0.0)
        q_start = np.array(request.q0, dtype=float)
        L_est = momentum_to_balance(self.chaser, q_start, TargetMotion(body0, first.state_at_start(body0)))
        at_start = ChaserState(self.lead, q_start, preload_base_velocity(self.chaser, q_start, L_est))
        s0 = rewind(self.chaser, at_start, self.lead)
        if p["engine"] == "mujoco":
            target = self.truth if p["through_capture"] else None
            self.plant: Plant | MujocoPlant = MujocoPlant(self.chaser, self.noise.base_inertia_error, s0.q, s0.v, target=target)
        else:
            self.plant = Plant(self.chaser, self.noise.base_inertia_error, s0.q, s0.v)
        self.tau_limit = request.limits(self.chaser).tau_limit
        self.gains = ControllerGains.critically_damped(self.chaser, q_start, p["bandwidth_hz"], rate_hz=p["controller_rate_hz"])
        self.controller = JointTrackingController(self.chaser, self.gains, request.limits(self.chaser).tau_limit)
        rest = np.zeros((2, self.chaser.n_arm))
        q_arm = q_start[self.chaser.nq_base :]
        self._hold = SampledTrajectory(0.0, np.array([0.0, 1.0]), np.vstack([q_arm, q_arm]), rest, rest)
        """Before the first trajectory starts: the arm held at the scenario's angles."""
        self.executing: _Received | None = None
        self.received: list[_Received] = []
        self.refused: list[str] = []
        self._warned_effort = False
        self._lock = threading.Lock()
        self._pending: list[_Received] = []
        self.series: dict[str, list[float]] = {k: [] for k in ("t", "tool_to_grasp_m", "tracking_error_rad", "base_x_m", "base_y_m", "base_yaw_rad")}
        self.contact: Contact | None = None
        self.capture: CaptureOutcome | None = None
        self.post_capture: PostCapture | None = None
        self.failure = ""
        self.done = threading.Event()
        self.planner_ready = threading.Event()

        self._pub_clock = self.create_publisher(Clock, "/clock", 10)
        self._pub_joints = self.create_publisher(JointState, "joint_states", 10)
        self._pub_base = self.create_publisher(Odometry, "chaser/odometry", 10)
        self._pub_target = self.create_publisher(Odometry, "target/odometry", QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self._pub_stack = self.create_publisher(Odometry, "stack/odometry", 10) if p["through_capture"] else None
        self.stack_messages = 0
        self.create_subscription(JointTrajectory, p["trajectory_topic"], self._on_trajectory, LATCHED_QOS)
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)
        self.planner_results: list[dict[str, Any]] = []
        """What the planner answered (``~/plan_result``), for the result file."""
        self.create_subscription(PlanResult, p["result_topic"], self._on_result, RESULT_QOS)
        self._thread = threading.Thread(target=self._run, name="ff_planner_sim_loop", daemon=True)

    # -- inputs -------------------------------------------------------------------------------
    def _on_result(self, msg: PlanResult) -> None:
        entry = {"t_s": self.plant.t, "status": int(msg.status), "status_text": msg.status_text, "t_f_s": msg.final_time_s}
        self.planner_results.append(entry)
        self.get_logger().info(f"t = {self.plant.t:.3f} s: plan result {msg.status} ({msg.status_text})")

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        if reports_idle(msg):
            self.planner_ready.set()

    def _on_trajectory(self, msg: JointTrajectory) -> None:
        try:
            traj = check_joint_trajectory(msg, self.chaser.arm_joint_names)
        except RefusedInput as exc:
            self.get_logger().warn(f"trajectory refused: {exc}")
            self.refused.append(str(exc))
            return
        if not msg.points[0].effort and not self._warned_effort:
            self._warned_effort = True
            self.get_logger().warn(
                "the trajectory has no effort: the controller runs on feedback alone "
                "(run ff-planner-node with trajectory_include_effort:=true for the planned feed-forward torque)"
            )
        shifted = SampledTrajectory(traj.start_s - T0_S, traj.t, traj.q, traj.v, traj.tau)
        with self._lock:
            self._pending.append(_Received(shifted, self.plant.t))

    # -- the loop -----------------------------------------------------------------------------
    def start(self) -> None:
        self._thread.start()

    def _publish_clock(self) -> None:
        self._pub_clock.publish(Clock(clock=to_time(T0_S + self.plant.t)))

    def _publish_state(self) -> None:
        joints, odom = chaser_state_messages(self.chaser, ChaserState(T0_S + self.plant.t, self.plant.q, self.plant.v), "inertial")
        self._pub_joints.publish(joints)
        self._pub_base.publish(odom)

    def _publish_estimate(self, t: float) -> None:
        est, _ = self.estimator.estimate(t)
        est = type(est)(T0_S + est.stamp_s, est.com_position, est.com_velocity, est.orientation, est.angular_velocity)
        self._pub_target.publish(target_odometry(est, "inertial"))

    def _reference(self) -> SampledTrajectory:
        return self.executing.trajectory if self.executing is not None else self._hold

    def _take_over(self, t: float) -> None:
        """A pending trajectory whose start has come replaces the executing one."""
        with self._lock:
            due = [r for r in self._pending if r.trajectory.start_s <= t + 1e-9]
            self._pending = [r for r in self._pending if r.trajectory.start_s > t + 1e-9]
        for r in due:
            if self.executing is not None:
                q_e, v_e, _ = self.executing.trajectory.at(r.trajectory.start_s)
                r.jump_rad = float(np.max(np.abs(r.trajectory.q[0] - q_e)))
                r.jump_rad_s = float(np.max(np.abs(r.trajectory.v[0] - v_e)))
            r.used = True
            self.received.append(r)
            self.executing = r
            self.get_logger().info(f"t = {t:.3f} s: following a trajectory to t = {r.trajectory.end_s:.3f} s (jump {r.jump_rad:.2e} rad)")

    def _run(self) -> None:
        p = self.params
        try:
            deadline = time.monotonic() + p["wait_for_planner_s"]
            self._publish_clock()
            while not self.planner_ready.is_set() and time.monotonic() < deadline and not self.done.is_set():
                self._publish_clock()
                self._publish_state()
                time.sleep(0.1)
            if not self.planner_ready.is_set():
                self._finish(f"the planner did not report itself idle within {p['wait_for_planner_s']} s")
                return
            dt = 1.0 / p["controller_rate_hz"]
            every_clock = max(1, round(p["controller_rate_hz"] / p["clock_rate_hz"]))
            every_state = max(1, round(p["controller_rate_hz"] / p["state_rate_hz"]))
            every_estimate = max(1, round(p["controller_rate_hz"] / self.estimate_rate_hz))
            every_record = max(1, round(p["controller_rate_hz"] / 50.0))
            wall0, step = time.monotonic(), 0
            while not self.done.is_set() and rclpy.ok(context=self.context):
                t = self.plant.t
                self._take_over(t)
                if self.executing is not None and t >= self.executing.trajectory.end_s - 1e-9:
                    self._contact()
                    return
                if t > p["max_time_s"]:
                    self._finish(f"no contact by t = {p['max_time_s']} s ({len(self.received)} trajectories followed)")
                    return
                if step % every_clock == 0:
                    self._publish_clock()
                if step % every_state == 0:
                    self._publish_state()
                if step % every_estimate == 0:
                    self._publish_estimate(t)
                ref = self._reference().at(t)
                if step % every_record == 0:
                    tool, _ = self.plant.tool()
                    self.series["t"].append(t)
                    self.series["tool_to_grasp_m"].append(float(np.linalg.norm(tool.translation - self.truth.grasp(t)[0])))
                    self.series["tracking_error_rad"].append(float(np.max(np.abs(ref[0] - self.plant.q[self.chaser.nq_base :]))))
                    base = self.plant.base_placement()
                    self.series["base_x_m"].append(float(base.translation[0]))
                    self.series["base_y_m"].append(float(base.translation[1]))
                    self.series["base_yaw_rad"].append(float(np.arctan2(base.rotation[1, 0], base.rotation[0, 0])))
                tau = self.controller.torque(self.plant.q, self.plant.v, ref)
                end = self.executing.trajectory.end_s if self.executing is not None else math.inf
                self.plant.step(tau, min(dt, max(end - t, 1e-9)))
                step += 1
                ahead = self.plant.t / p["real_time_factor"] - (time.monotonic() - wall0)
                if ahead > 0:
                    time.sleep(ahead)
        except Exception as exc:  # noqa: BLE001 - reported in the result, the node stops
            self._finish(f"simulation error: {exc!r}")

    def _contact(self) -> None:
        tool, twist = self.plant.tool()
        g_pos, g_vel, g_axis = self.truth.grasp(self.plant.t)
        self.contact = Contact(
            time_s=self.plant.t,
            position_error_m=float(np.linalg.norm(tool.translation - g_pos)),
            velocity_error_mps=float(np.linalg.norm(twist.linear - g_vel)),
            axis_error_deg=axis_error_deg(tool.rotation, g_axis),
        )
        self.get_logger().info(
            f"contact at t = {self.contact.time_s:.3f} s: {1000 * self.contact.position_error_m:.1f} mm, "
            f"{1000 * self.contact.velocity_error_mps:.1f} mm/s, {self.contact.axis_error_deg:.2f} deg"
        )
        if self.params["through_capture"] and isinstance(self.plant, MujocoPlant):
            self._through_capture(self.plant)
        self._finish("")

    def _through_capture(self, plant: MujocoPlant) -> None:
        """Past contact (module text): the capture run stepped at ``capture_real_time_factor``,
        the chaser and the stack published while it runs."""
        p = self.params
        dt = 1.0 / p["controller_rate_hz"]
        run = CaptureRun(plant, self.tau_limit, self.capture_settings, dt)
        self.capture = run.outcome
        self.get_logger().info(f"capture: {'the grip closes' if run.outcome.success else 'failed: ' + run.outcome.reason}")
        wall0, t0 = time.monotonic(), plant.t
        next_state = next_clock = t0
        phase = run.phase
        while not run.done and not self.done.is_set() and rclpy.ok(context=self.context):
            run.step()
            if run.phase != phase:
                phase = run.phase
                self.get_logger().info(f"t = {plant.t:.2f} s: {phase}")
            if plant.t >= next_clock - 1e-9:
                self._publish_clock()
                next_clock += 1.0 / p["clock_rate_hz"]
            if plant.t >= next_state - 1e-9:
                self._publish_state()
                self._publish_stack(plant)
                next_state += 1.0 / p["state_rate_hz"]
            ahead = (plant.t - t0) / p["capture_real_time_factor"] - (time.monotonic() - wall0)
            if ahead > 0:
                time.sleep(ahead)
        self.capture = run.outcome
        self.post_capture = run.post_capture()
        if self.post_capture is not None:
            pc = self.post_capture
            rest = "not at rest" if pc.stabilisation_time_s is None else f"at rest {pc.stabilisation_time_s:.1f} s after contact"
            self.get_logger().info(
                f"after capture: stack {pc.stack_rate_deg_s:.4f} deg/s once locked, {pc.momentum_to_absorb_nms:.3g} N m s to absorb; {rest}"
            )

    def _publish_stack(self, plant: MujocoPlant) -> None:
        if self._pub_stack is None or not plant.gripped:
            return
        centre, velocity, rate = plant.stack_state()
        quat = matrix_to_quat(plant.base_placement().rotation)
        state = TargetEstimate(T0_S + plant.t, centre, velocity, quat, rate)
        self._pub_stack.publish(target_odometry(state, "inertial", child_frame_id="stack"))
        self.stack_messages += 1

    def _finish(self, failure: str) -> None:
        self.failure = failure
        if failure:
            self.get_logger().error(failure)
        if self.params["output"]:
            out = Path(self.params["output"])
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_text(json.dumps(json_safe(self.result()), indent=1))
        self.done.set()

    def result(self) -> dict[str, Any]:
        with self._lock:
            pending = list(self._pending)
        return {
            "schema": SCHEMA,
            "source": "ff-planner-sim (ROS 2)",
            "scenario": self.params["scenario"],
            "seed": self.params["seed"],
            "phase_s": self.lead,
            "parameters": dict(self.params),
            "noise": self.noise.to_dict(),
            "controller": self.gains.to_dict(),
            "contact": None if self.contact is None else self.contact.to_dict(),
            "capture": None if self.capture is None else dataclasses.asdict(self.capture),
            "post_capture": None if self.post_capture is None else dataclasses.asdict(self.post_capture),
            "stack_odometry_messages": self.stack_messages,
            "failure": self.failure,
            "replans": [
                {
                    "t_received_s": r.received_t_s,
                    "t_join_s": r.trajectory.start_s,
                    "contact_time_s": r.trajectory.end_s,
                    "join_jump_rad": r.jump_rad,
                    "join_jump_rad_s": r.jump_rad_s,
                    "used": r.used,
                }
                for r in [*self.received, *pending]
            ],
            "refused": list(self.refused),
            "planner_results": list(self.planner_results),
            "series": self.series,
        }


def main(argv: Sequence[str] | None = None) -> int:
    rclpy.init(args=list(argv) if argv is not None else sys.argv)
    try:
        node = SimNode()
    except Exception as exc:  # noqa: BLE001 - a bad parameter or file: the reason, exit 2
        print(f"ff-planner-sim: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    node.start()
    try:
        while rclpy.ok() and not node.done.is_set():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        node.done.set()
    finally:
        node.done.set()
        node.destroy_node()
        rclpy.try_shutdown()
    if node.contact is None or node.failure:
        return 3
    return 0


if __name__ == "__main__":
    sys.exit(main())
