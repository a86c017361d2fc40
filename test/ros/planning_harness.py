"""The in-process ff-planner-node harness of the planning-service tests: one node (NLPs built once)
serves a test module (fixture ``h``), with publishers of estimates, requests and the chaser's state, and
the answers it sends."""

from __future__ import annotations

import itertools
import math
import os
import threading
import time
from collections.abc import Callable

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.context import Context
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from ff_planner.ros.node import LATCHED_QOS, RESULT_QOS, FFPlannerNode
from ff_planner_msgs.msg import MomentumDiagnostics, PlanRequest, PlanResult

SC_COM = (0.3149, 5.2615)  # the paper's generic S/C target: nozzle at r_gf, pointing at the chaser


LEAD_S = 20.0
"""The shared node's start_delay_s: a plan starts this long after its estimate's stamp, s."""

_HARNESSES = itertools.count()


def harness_domain(index: int) -> int:
    """The ROS domain of the session's ``index``-th harness: 10-19, offset by the session's
    default domain (test/conftest.py), so that two modules' harnesses never share one. On the
    session's domain a node of an earlier module answered this module's PlanRequest (stop 33's
    CI: REFUSED, t_f 0, for a request the module's own node then solved). The index steps by
    two: under pytest-xdist the two workers' defaults differ in their last digit by one
    (test/conftest.py), so one worker takes the even domains and the other the odd ones."""
    return 10 + (int(os.environ.get("ROS_DOMAIN_ID", "0")) + 2 * index) % 10


class Harness:
    def __init__(self) -> None:
        self.domain_id = harness_domain(next(_HARNESSES))
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=self.domain_id)
        # the shared node plans for the assumed chaser; the measured one is tested on its own
        # plans start LEAD_S after the estimate's stamp (longer than a plan takes, so none is
        # late) and the estimates describe a target reaching the paper's pose then
        self.overrides = {
            "chaser_state_source": "assumed",
            "start_delay_s": LEAD_S,
            "latency_allowance_s": 1.0,
            "learn_latency_allowance": False,
        }
        self.node = FFPlannerNode(context=self.ctx, parameter_overrides=[Parameter(k, value=v) for k, v in self.overrides.items()])
        self.client = Node("gnc_test_client", context=self.ctx)
        self.results: list[PlanResult] = []
        self.trajectories: list[JointTrajectory] = []
        self.momenta: list[MomentumDiagnostics] = []
        self.markers: list[MarkerArray] = []
        self.diagnostics: list[DiagnosticArray] = []
        c = self.client
        c.create_subscription(PlanResult, "/ff_planner/plan_result", self.results.append, RESULT_QOS)
        c.create_subscription(JointTrajectory, "/ff_planner/joint_trajectory", self.trajectories.append, LATCHED_QOS)
        c.create_subscription(MomentumDiagnostics, "/ff_planner/momentum", self.momenta.append, LATCHED_QOS)
        c.create_subscription(MarkerArray, "/ff_planner/markers", self.markers.append, LATCHED_QOS)
        c.create_subscription(DiagnosticArray, "/diagnostics", self.diagnostics.append, 50)
        self.estimates = c.create_publisher(Odometry, "/target/odometry", QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE))
        self.joint_states = c.create_publisher(JointState, "/joint_states", 10)
        self.chaser_odometry = c.create_publisher(Odometry, "/chaser/odometry", 10)
        self.requests = c.create_publisher(PlanRequest, "/ff_planner/plan_request", QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE))
        self.set_client = c.create_client(SetParameters, "/ff_planner/set_parameters")
        self.get_client = c.create_client(GetParameters, "/ff_planner/get_parameters")
        self.executor = MultiThreadedExecutor(num_threads=2, context=self.ctx)
        self.executor.add_node(self.node)
        self.executor.add_node(c)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def wait(self, done: Callable[[], bool], timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if done():
                return True
            time.sleep(0.02)
        return done()

    def odometry(self, spin_deg_s: float = -5.0, lead_s: float = LEAD_S) -> Odometry:
        """The paper's S/C target as estimated now: spinning at ``spin_deg_s`` and at the
        paper's pose (yaw 0) ``lead_s`` after the stamp."""
        o = Odometry()
        o.header.frame_id = "inertial"
        o.child_frame_id = "target"
        o.header.stamp = self.node.get_clock().now().to_msg()
        o.pose.pose.position.x, o.pose.pose.position.y = SC_COM
        yaw = -math.radians(spin_deg_s) * lead_s
        o.pose.pose.orientation.z, o.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
        o.twist.twist.angular.z = math.radians(spin_deg_s)
        return o

    def request(self, request_id: str, odom: Odometry | None = None) -> PlanRequest:
        return PlanRequest(request_id=request_id, target=odom or self.odometry())

    def set_params(self, **values: object) -> list:
        msgs = []
        for name, value in values.items():
            pv = ParameterValue()
            if isinstance(value, bool):
                pv.type, pv.bool_value = ParameterType.PARAMETER_BOOL, value
            elif isinstance(value, int):
                pv.type, pv.integer_value = ParameterType.PARAMETER_INTEGER, value
            elif isinstance(value, float):
                pv.type, pv.double_value = ParameterType.PARAMETER_DOUBLE, value
            elif isinstance(value, str):
                pv.type, pv.string_value = ParameterType.PARAMETER_STRING, value
            else:
                pv.type, pv.double_array_value = ParameterType.PARAMETER_DOUBLE_ARRAY, list(value)
            msgs.append(ParameterMsg(name=name.replace("__", "."), value=pv))
        assert self.set_client.wait_for_service(timeout_sec=10)
        future = self.set_client.call_async(SetParameters.Request(parameters=msgs))
        assert self.wait(future.done, 10)
        return future.result().results

    def strangers(self) -> list[str]:
        """Nodes on this harness's domain other than its own two (another run's, or a node an
        earlier test left behind): requests would be answered by them too."""
        own = {("ff_planner", "/"), ("gnc_test_client", "/")}
        return [f"{ns.rstrip('/')}/{name}" for name, ns in self.client.get_node_names_and_namespaces() if (name, ns) not in own]

    def close(self) -> None:
        """Stop the node's worker, the executor and its thread, and destroy both nodes: a node
        left alive keeps its subscriptions (and, spinning, its answers) on the domain."""
        self.node.shutdown()
        self.executor.shutdown()
        self.thread.join(timeout=10)
        self.node.destroy_node()
        self.client.destroy_node()
        self.ctx.try_shutdown()


def _result_for(h: Harness, request_id: str, timeout_s: float = 120) -> PlanResult:
    """The one PlanResult answering ``request_id`` (a second answer fails: another node on the
    domain heard the request too)."""
    assert h.wait(lambda: any(r.request_id == request_id for r in h.results), timeout_s), f"no result for {request_id}"
    found = [r for r in h.results if r.request_id == request_id]
    assert len(found) == 1, f"{request_id} answered {len(found)} times: {[(r.status, r.status_text) for r in found]}"
    return found[0]


def _check_markers(array: MarkerArray) -> None:
    """What RViz needs: DELETEALL first, then markers with unit quaternions, finite points, a
    frame; the arm drawn at 5 instants (base, 4 joints, grasp frame: 6 points each)."""
    from visualization_msgs.msg import Marker

    first, *rest = array.markers
    assert first.action == Marker.DELETEALL
    for m in rest:
        o = m.pose.orientation
        assert m.header.frame_id == "inertial" and m.action == Marker.ADD
        assert abs(math.sqrt(o.x**2 + o.y**2 + o.z**2 + o.w**2) - 1.0) < 1e-9, (m.ns, m.id)
        assert all(math.isfinite(c) for p in m.points for c in (p.x, p.y, p.z))
    arms = [m for m in rest if m.ns == "ff_planner/arm"]
    assert len(arms) == 5 and all(len(m.points) == 6 for m in arms)
    assert len({(m.ns, m.id) for m in rest}) == len(rest)  # unique ids: none replaces another
    (text,) = [m for m in rest if m.type == Marker.TEXT_VIEW_FACING]
    assert text.text.startswith("solved")


BAD = {
    "wrong_frame": (lambda o: setattr(o.header, "frame_id", "map"), "inertial frame"),
    "nan_position": (lambda o: setattr(o.pose.pose.position, "x", float("nan")), "non-finite"),
    "zero_quaternion": (lambda o: [setattr(o.pose.pose.orientation, c, 0.0) for c in "xyzw"], "zero quaternion"),
    "non_unit_quaternion": (lambda o: setattr(o.pose.pose.orientation, "w", 1.2), "not a unit quaternion"),
    "stale": (lambda o: setattr(o.header.stamp, "sec", o.header.stamp.sec - 60), "stale"),
    "spin_too_fast": (lambda o: setattr(o.twist.twist.angular, "z", math.radians(90.0)), "spin rate"),
    "inf_twist": (lambda o: setattr(o.twist.twist.linear, "y", float("inf")), "non-finite"),
    "huge_position": (lambda o: setattr(o.pose.pose.position, "x", 1e308), "max_target_distance_m"),
    "huge_speed": (lambda o: setattr(o.twist.twist.linear, "x", 1e308), "max_target_speed_mps"),
    "huge_spin": (lambda o: setattr(o.twist.twist.angular, "x", 1e155), "spin rate"),
}


def _publish_chaser(h: Harness, start_s: float, *, age_s: float = 0.0, drop_joint: bool = False) -> np.ndarray:
    """The chaser's measured state as its drivers and GNC publish it, stamped now - ``age_s``:
    the chaser that reaches the paper's start at clock time ``start_s`` (base at the origin,
    turning with the Eq. 12 pre-load; the arm at rest at the paper's angles), rewound from
    there (``chaser_state.rewind``). Returns q_arm."""
    from ff_planner.chaser_state import ChaserState, propagate, rewind
    from ff_planner.momentum import preload_base_velocity
    from ff_planner.ros.convert import chaser_state_messages

    chaser = h.node.chaser
    q_arm = np.radians([-60.0, 45.0, 45.0, -30.0])
    q = chaser.configuration(q_arm)
    at_start = ChaserState(start_s, q, preload_base_velocity(chaser, q, np.array([0, 0, 579.28 * math.radians(-5.0)])))
    now = h.node.get_clock().now().nanoseconds * 1e-9 - age_s
    state = rewind(chaser, at_start, start_s - now)  # seconds of RK4 steps on a loaded machine: then forward to now
    state = propagate(chaser, state, h.node.get_clock().now().nanoseconds * 1e-9 - age_s - now)
    js, b = chaser_state_messages(chaser, state, "inertial")
    if drop_joint:
        js.name, js.position, js.velocity = js.name[1:], js.position[1:], js.velocity[1:]
    h.joint_states.publish(js)
    h.chaser_odometry.publish(b)
    return q_arm
