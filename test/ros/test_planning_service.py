"""ff-planner-node in-process with real rclpy: estimate -> trajectory, refusals, parameters,
concurrency, request/result pairing. One node (NLPs built once) serves the module."""

from __future__ import annotations

import math
import re
import threading
import time
from collections.abc import Callable, Iterator

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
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
from ff_planner.ros.params import SPECS, defaults
from ff_planner_msgs.msg import MomentumDiagnostics, PlanRequest, PlanResult

SC_COM = (0.3149, 5.2615)  # the paper's generic S/C target: nozzle at r_gf, pointing at the chaser
LEAD_S = 20.0
"""The shared node's start_delay_s: a plan starts this long after its estimate's stamp, s."""


class Harness:
    def __init__(self) -> None:
        self.ctx = Context()
        rclpy.init(context=self.ctx)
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

    def close(self) -> None:
        self.node.shutdown()
        self.executor.shutdown()
        self.ctx.try_shutdown()


@pytest.fixture(scope="module")
def h() -> Iterator[Harness]:
    harness = Harness()
    assert harness.wait(harness.node.idle, 120), "the node did not finish building its NLPs"
    yield harness
    harness.close()


def _result_for(h: Harness, request_id: str, timeout_s: float = 120) -> PlanResult:
    assert h.wait(lambda: any(r.request_id == request_id for r in h.results), timeout_s), f"no result for {request_id}"
    return next(r for r in h.results if r.request_id == request_id)


@pytest.mark.slow
def test_defaults_equal_the_params_file(h: Harness) -> None:
    d = defaults()
    for spec in SPECS:
        value = h.node.get_parameter(spec.name).value
        expected = h.overrides.get(spec.name, d[spec.name])
        assert (list(value) if isinstance(value, list | tuple | np.ndarray) else value) == expected, spec.name
    assert d["chaser_state_source"] == "measured"  # the default: plan from the measured chaser


def test_estimate_gives_a_valid_trajectory(h: Harness) -> None:
    n_before = len(h.trajectories)
    h.estimates.publish(h.odometry())
    assert h.wait(lambda: len(h.trajectories) > n_before, 120), "no trajectory for a good estimate"
    traj = h.trajectories[-1]
    assert traj.joint_names == ["joint_1", "joint_2", "joint_3", "joint_4"]
    t = np.array([p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in traj.points])
    # one point every trajectory_point_period_s (0.05 s) at most, from 0 to t_f
    assert t[0] == 0.0 and np.all(np.diff(t) > 0) and np.max(np.diff(t)) <= 0.05 + 1e-9
    assert t[-1] >= 1.0  # t_f >= tf_min_s
    for p in traj.points:
        for field in (p.positions, p.velocities, p.accelerations):
            assert len(field) == 4 and np.all(np.isfinite(field))
        assert len(p.effort) == 0  # trajectory_include_effort is false by default
    # not in the past when published: the plan starts LEAD_S after its estimate
    now = h.node.get_clock().now().nanoseconds * 1e-9
    assert traj.header.stamp.sec + 1e-9 * traj.header.stamp.nanosec > now
    # the plan ends at contact moving with the target: non-zero final joint rates
    assert np.linalg.norm(traj.points[-1].velocities) > 1e-3
    assert h.wait(lambda: bool(h.momenta) and bool(h.markers), 10)
    assert h.momenta[-1].eq6_satisfied and h.momenta[-1].l_b_final_ratio <= 0.05
    _check_markers(h.markers[-1])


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


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_request_is_refused_with_a_reason(h: Harness, case: str) -> None:
    edit, reason = BAD[case]
    odom = h.odometry()
    edit(odom)
    n_traj = len(h.trajectories)
    h.requests.publish(h.request(f"bad-{case}", odom))
    result = _result_for(h, f"bad-{case}", 30)
    assert result.status == PlanResult.STATUS_REFUSED
    assert reason in result.status_text
    assert len(h.trajectories) == n_traj


@pytest.mark.parametrize("case", ["wrong_frame", "non_unit_quaternion", "stale"])
def test_bad_estimate_is_refused_on_diagnostics(h: Harness, case: str) -> None:
    edit, reason = BAD[case]
    odom = h.odometry()
    edit(odom)
    n_traj = len(h.trajectories)
    n_diag = len(h.diagnostics)
    h.estimates.publish(odom)

    def refused() -> bool:
        return any(
            s.level == DiagnosticStatus.WARN and "refused" in s.message and reason in s.message
            for d in h.diagnostics[n_diag:]
            for s in d.status
        )

    assert h.wait(refused, 10)
    time.sleep(0.5)
    assert len(h.trajectories) == n_traj


def test_request_with_bad_fields_and_then_a_good_one(h: Harness) -> None:
    bad = h.request("bad-inertia")
    bad.target_inertia = [1.0, 0, 0, 0, 1.0, 0, 0, 0, 5.0]
    h.requests.publish(bad)
    h.requests.publish(h.request("good-after-bad"))
    assert _result_for(h, "bad-inertia").status == PlanResult.STATUS_REFUSED
    good = _result_for(h, "good-after-bad")
    assert good.status == PlanResult.STATUS_SOLVED, good.status_text
    assert good.final_position_error_m <= 0.03 and good.final_velocity_error_mps <= 0.01


def test_slightly_off_quaternion_is_normalised(h: Harness) -> None:
    odom = h.odometry()
    o = odom.pose.pose.orientation
    o.z, o.w = 1.0004 * o.z, 1.0004 * o.w
    h.requests.publish(h.request("normalised", odom))
    assert _result_for(h, "normalised").status == PlanResult.STATUS_SOLVED


@pytest.mark.slow
def test_parameter_refusals_and_acceptance(h: Harness) -> None:
    refused = {
        "tf_min_s": 80.0,  # not < tf_max_s
        "collocation_method": "radau",
        "target.inertia": [1.0, 0, 0, 0, 1.0, 0, 0, 0, 5.0],
        "kappa1": -1.0,
        "robot_description_path": "/tmp/other.urdf",
        "grasp_frame": "no_such_frame",
    }
    for name, value in refused.items():
        (res,) = h.set_params(**{name: value})
        assert not res.successful, name
        assert res.reason, name
    assert h.node.get_parameter("tf_min_s").value == 1.0
    # accepted, and in force on the next plan (the unconstrained optimum is t_f = 3.77 s)
    (res,) = h.set_params(tf_max_s=3.3)
    assert res.successful, res.reason
    try:
        h.requests.publish(h.request("short-tf"))
        result = _result_for(h, "short-tf")
        assert result.status == PlanResult.STATUS_SOLVED, result.status_text
        assert result.final_time_s == pytest.approx(3.3, abs=1e-6)
    finally:
        (res,) = h.set_params(tf_max_s=60.0)
        assert res.successful


def test_parameter_service_answers_during_a_solve(h: Harness) -> None:
    n = len(h.results)
    h.requests.publish(h.request("long-one"))
    assert h.wait(lambda: h.node._state == "planning", 30)
    assert h.get_client.wait_for_service(timeout_sec=5)
    future = h.get_client.call_async(GetParameters.Request(names=["kappa1"]))
    assert h.wait(future.done, 5)
    answered_while_planning = h.node._state == "planning" and len(h.results) == n
    assert future.result().values[0].double_value == 1.0
    _result_for(h, "long-one")
    assert answered_while_planning, "the parameter service waited for the solve"


@pytest.mark.slow
def test_burst_of_100_requests_each_answered_once_in_order(h: Harness) -> None:
    ids = [f"burst-{k:03d}" for k in range(100)]
    good = {ids[0], ids[50], ids[99]}
    n = len(h.results)
    for rid in ids:
        odom = h.odometry()
        if rid not in good:
            odom.header.stamp.sec -= 60  # stale: refused, cheaply, but still answered
        h.requests.publish(h.request(rid, odom))
    assert h.wait(lambda: sum(r.request_id.startswith("burst-") for r in h.results[n:]) >= 100, 240)
    time.sleep(0.5)
    got = [r for r in h.results[n:] if r.request_id.startswith("burst-")]
    assert [r.request_id for r in got] == ids
    for r in got:
        expected = PlanResult.STATUS_SOLVED if r.request_id in good else PlanResult.STATUS_REFUSED
        assert r.status == expected, (r.request_id, r.status_text)


def test_solver_time_limit_gives_timeout(h: Harness) -> None:
    """A plan that ran out of time says so, and does not teach the latency allowance (only
    solved plans do: issue #22's allowance ran away on failed searches); a solved one does."""
    (res,) = h.set_params(solver_time_limit_s=0.1)
    assert res.successful
    recorded = h.node._latency.recent_s
    try:
        h.requests.publish(h.request("too-slow"))
        result = _result_for(h, "too-slow")
        assert result.status == PlanResult.STATUS_TIMEOUT, result.status_text
        assert h.node._latency.recent_s == recorded
    finally:
        h.set_params(solver_time_limit_s=60.0)
    h.requests.publish(h.request("in-time"))
    assert _result_for(h, "in-time").status == PlanResult.STATUS_SOLVED
    assert len(h.node._latency.recent_s) == min(5, len(recorded) + 1) and h.node._latency.recent_s != recorded


@pytest.mark.slow
def test_structural_change_rebuilds_the_nlp_once(h: Harness) -> None:
    """A structural change is rebuilt at once, while the node is idle, not on the next plan's
    latency path (which took 15 s in a fresh clone whose NLP cache had evicted the 24-node
    entry); the plans after it rebuild nothing."""
    lead = 90.0
    assert h.wait(h.node.idle, 120)
    assert all(r.successful for r in h.set_params(collocation_nodes=24, start_delay_s=lead))
    try:
        # with no request sent, the worker builds the 24-node NLP and is idle again
        rebuilt = lambda: h.node.service is not None and h.node.service.settings.nodes == 24 and h.node.idle()  # noqa: E731
        assert h.wait(rebuilt, 180), "the structural change was not rebuilt while idle"
        assert any(k.nodes == 24 and k.objective == "bolza" for k in h.node.service.planner.built)
        h.requests.publish(h.request("nodes-24", h.odometry(lead_s=lead)))
        assert _result_for(h, "nodes-24", 180).status == PlanResult.STATUS_SOLVED
        service = h.node.service
        assert service is not None and service.settings.nodes == 24
        nlps = dict(service.planner._nlps)
        assert {k.nodes for k in nlps if k.objective == "bolza"} == {24}  # the 30-node NLP was dropped
        h.requests.publish(h.request("nodes-24-again", h.odometry(lead_s=lead)))
        assert _result_for(h, "nodes-24-again").status == PlanResult.STATUS_SOLVED
        # not rebuilt for an unchanged structure
        assert h.node.service is service and service.planner._nlps.keys() == nlps.keys()
        assert all(service.planner._nlps[k] is v for k, v in nlps.items())
    finally:
        h.set_params(collocation_nodes=30, start_delay_s=LEAD_S)


@pytest.mark.slow
def test_newer_estimate_supersedes_one_not_yet_started(h: Harness) -> None:
    assert h.wait(h.node.idle, 120)
    (res,) = h.set_params(min_replan_period_s=3600.0)  # estimates now wait in the mailbox
    assert res.successful
    n0 = len(h.results)
    try:
        h.estimates.publish(h.odometry())
        # it waits behind the period if an estimate was planned before; in a fresh node it is
        # planned now. "Held" is decided with the worker idle: an estimate seen waiting a moment
        # before the worker takes it is not held (that race failed this test once the worker
        # rebuilt the NLPs of the test before it while idle)
        held = lambda: h.node.queue.estimate_waiting and h.node.idle()  # noqa: E731
        planned = lambda: any(r.request_id == "" for r in h.results[n0:])  # noqa: E731
        assert h.wait(lambda: held() or planned(), 120), "first estimate neither held nor planned"
        if not held():
            assert h.wait(h.node.idle, 60)
            h.estimates.publish(h.odometry())
            assert h.wait(held, 10), "estimate not held by the replan period"
        n0 = len(h.results)
        h.estimates.publish(h.odometry())  # replaces the waiting one, which had not started
        assert h.wait(lambda: any(r.status == PlanResult.STATUS_SUPERSEDED for r in h.results[n0:]), 10)
        superseded = [r for r in h.results[n0:] if r.status == PlanResult.STATUS_SUPERSEDED]
        assert len(superseded) == 1
        assert superseded[0].request_id == "" and "newer estimate" in superseded[0].status_text
        assert h.node.queue.estimate_waiting  # the newer one still waits
    finally:
        h.set_params(min_replan_period_s=5.0)
    # the newer estimate is then planned as usual
    assert h.wait(lambda: any(r.request_id == "" and r.status == PlanResult.STATUS_SOLVED for r in h.results[n0:]), 120)
    assert h.wait(h.node.idle, 60)


@pytest.mark.parametrize(("sig", "sim_time"), [("SIGINT", False), ("SIGTERM", False), ("SIGTERM", True)])
@pytest.mark.slow
def test_node_process_shuts_down_cleanly(sig: str, sim_time: bool) -> None:
    """SIGINT and SIGTERM stop the node, also on sim time with no /clock publisher (no timer
    is ever due: a Python SIGTERM handler never ran there, and the node ran on)."""
    import os
    import signal
    import subprocess
    import sys
    from pathlib import Path

    exe = Path(sys.prefix) / "bin" / "ff-planner-node"
    env = dict(os.environ, ROS_DOMAIN_ID=str(220 + int(os.environ.get("ROS_DOMAIN_ID", "0")) % 10))
    args = [str(exe), "--ros-args", "-p", "use_sim_time:=true"] if sim_time else [str(exe)]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    time.sleep(3.0)  # up and building its NLPs
    assert proc.poll() is None, proc.stdout.read()
    proc.send_signal(getattr(signal, sig))
    try:
        rc = proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    out = proc.stdout.read()
    assert rc == 0, out
    assert "Traceback" not in out, out


@pytest.mark.slow
def test_gnc_client_in_another_process_gets_a_trajectory(tmp_path) -> None:
    import os
    import subprocess
    import sys
    from pathlib import Path

    from ff_planner.paths import repo_root

    # another domain: this module's in-process node must not answer the demo's estimate
    domain = str(201 + int(os.environ.get("ROS_DOMAIN_ID", "0")) % 15)
    proc = subprocess.run(
        [sys.executable, str(repo_root() / "tools" / "demo_gnc.py"), "--output-dir", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
        env=dict(os.environ, ROS_DOMAIN_ID=domain),
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "plan result: status 0" in proc.stdout, proc.stdout
    # one point every trajectory_point_period_s (0.05 s) from 0 to t_f
    tf = float(re.search(r"t_f ([0-9.]+) s", proc.stdout).group(1))
    points = int(re.search(r"joint trajectory: (\d+) points", proc.stdout).group(1))
    assert abs(points - (tf / 0.05 + 1)) <= 1.5, (points, tf)
    assert (Path(tmp_path) / "plan.json").is_file() and (Path(tmp_path) / "plan.png").is_file()


@pytest.mark.slow
def test_start_delay_propagates_the_target_and_stamps_the_trajectory(h: Harness) -> None:
    try:
        # the estimate is 1.5 s before the usual pose: after the delay the target is where the
        # undelayed tests see it, so the plan must be the same manoeuvre
        h.requests.publish(h.request("undelayed-reference"))
        reference = _result_for(h, "undelayed-reference")
        (res,) = h.set_params(start_delay_s=LEAD_S + 1.5)
        assert res.successful
        odom = h.odometry(lead_s=LEAD_S + 1.5)
        n = len(h.trajectories)
        h.requests.publish(h.request("delayed", odom))
        result = _result_for(h, "delayed")
        assert result.status == PlanResult.STATUS_SOLVED, result.status_text
        assert result.final_time_s == pytest.approx(reference.final_time_s, abs=0.05)
        assert h.wait(lambda: len(h.trajectories) > n, 10)
        stamp = h.trajectories[-1].header.stamp
        sent = odom.header.stamp
        assert (stamp.sec + 1e-9 * stamp.nanosec) - (sent.sec + 1e-9 * sent.nanosec) == pytest.approx(LEAD_S + 1.5, abs=1e-6)
    finally:
        h.set_params(start_delay_s=LEAD_S)


@pytest.mark.slow
def test_a_plan_that_fails_verification_is_answered_so_and_not_published(h: Harness) -> None:
    """The re-simulated grasp error of the paper case is about 1e-8 m: demanding 1e-12 m makes
    the same plan fail verification, answered STATUS_VERIFICATION_FAILED naming the check,
    and no trajectory goes out for it. max_refined_nodes at the collocation nodes answers it
    without the refinement rounds (45 and 60 nodes: two NLP builds, about 2 min here; the
    core's refinement is tested in test/test_service.py)."""
    nodes = h.node.get_parameter("collocation_nodes").value
    (res, res2) = h.set_params(**{"verification.grasp_position_m": 1e-12, "max_refined_nodes": nodes})
    assert res.successful and res2.successful, (res.reason, res2.reason)
    try:
        n, n_markers = len(h.trajectories), len(h.markers)
        h.requests.publish(h.request("too-strict"))
        result = _result_for(h, "too-strict", timeout_s=600)
        assert result.status == PlanResult.STATUS_VERIFICATION_FAILED, result.status_text
        assert "grasp position" in result.status_text
        assert len(h.trajectories) == n
        # the last plan's markers are cleared: DELETEALL and the status text
        from visualization_msgs.msg import Marker

        assert h.wait(lambda: len(h.markers) > n_markers, 10)
        clear, text = h.markers[-1].markers
        assert clear.action == Marker.DELETEALL and text.type == Marker.TEXT_VIEW_FACING
        assert text.text.startswith("verification_failed") and "grasp position" in text.text
    finally:
        (res, res2) = h.set_params(**{"verification.grasp_position_m": 0.002, "max_refined_nodes": 60})
        assert res.successful and res2.successful
    (res,) = h.set_params(**{"verification.grasp_position_m": 0.0})
    assert not res.successful and "verification.grasp_position_m" in res.reason


@pytest.mark.slow
def test_an_estimate_is_planned_warm_from_the_last_solved_plan(h: Harness) -> None:
    def warm_flags() -> list[str]:
        return [kv.value for d in h.diagnostics for s in d.status for kv in s.values if kv.key == "warm_started"]

    (res,) = h.set_params(min_replan_period_s=0.0)
    assert res.successful
    # an earlier test's window may still wait: an estimate would then re-plan it, and one
    # that is ~2 s from its start is answered late (measured in a fresh clone: 2.05 and 2.49 s
    # ahead, 28-32 warm iterations, stopped), which is the node's rule, not this test's case
    h.node.live.executing = None
    try:
        for spin_deg_s, warm in ((-5.0, None), (-5.1, "True")):
            n, k = len(h.trajectories), len(warm_flags())
            odom = h.odometry(spin_deg_s)
            h.estimates.publish(odom)
            assert h.wait(lambda n=n: len(h.trajectories) > n, 120), "no trajectory for a good estimate"
            assert h.wait(lambda k=k: len(warm_flags()) > k, 10)
            if warm is not None:  # the first may be warm from an earlier test's plan
                assert warm_flags()[-1] == warm
        (res,) = h.set_params(warm_start=False)
        assert res.successful
        n, k = len(h.trajectories), len(warm_flags())
        h.estimates.publish(h.odometry())
        assert h.wait(lambda: len(h.trajectories) > n, 120)
        assert h.wait(lambda: len(warm_flags()) > k, 10)
        assert warm_flags()[-1] == "False"
    finally:
        h.set_params(min_replan_period_s=5.0, warm_start=True)


@pytest.mark.slow
def test_later_estimates_replan_the_same_window(h: Harness) -> None:
    """Issue #22, streams: once a window's trajectory is published, a later estimate of the
    same target re-plans the same start (not a new search), warm from the published plan, and
    the new trajectory replaces it with the same stamp; a fresh search follows once capture
    windows are off (the check can fail: its start is then the estimate's own)."""

    def modes() -> list[str]:
        return [kv.value for d in h.diagnostics for s in d.status for kv in s.values if kv.key == "mode"]

    (res,) = h.set_params(min_replan_period_s=0.0)
    assert res.successful
    h.node.live.executing = None  # an earlier test's window may still wait
    try:
        n, k = len(h.trajectories), len(modes())
        odom = h.odometry()
        at_pose = odom.header.stamp.sec + 1e-9 * odom.header.stamp.nanosec + LEAD_S  # the target at the paper's pose then
        h.estimates.publish(odom)
        assert h.wait(lambda: len(h.trajectories) > n and len(modes()) > k, 120), "no trajectory for the first estimate"
        first = h.trajectories[-1]
        assert modes()[-1] == "window", modes()
        assert h.node.live.executing is not None
        start = h.node.live.executing.latest.start_s
        n, k = len(h.trajectories), len(modes())
        time.sleep(0.5)
        now = h.node.get_clock().now().nanoseconds * 1e-9
        h.estimates.publish(h.odometry(lead_s=at_pose - now))  # the same target, estimated later
        assert h.wait(lambda: len(h.trajectories) > n and len(modes()) > k, 120), "no trajectory for the later estimate"
        again = h.trajectories[-1]
        assert modes()[-1] == "same window", modes()
        stamp = lambda t: t.header.stamp.sec + 1e-9 * t.header.stamp.nanosec  # noqa: E731
        assert stamp(again) == pytest.approx(stamp(first), abs=1e-6) == pytest.approx(start, abs=1e-6)
        flags = [kv.value for d in h.diagnostics for s in d.status for kv in s.values if kv.key == "warm_started"]
        assert flags[-1] == "True"
        # the same geometry planned twice: the same trajectory, within what IPOPT's tolerance
        # leaves along the objective's flat directions between a cold and a warm solve
        # (measured up to 1.5e-3 rad in a fresh clone, against 1e-3 before)
        q1 = np.array([p.positions for p in first.points])
        q2 = np.array([p.positions for p in again.points])
        assert q1.shape == q2.shape and np.max(np.abs(q1 - q2)) < 5e-3
    finally:
        h.set_params(min_replan_period_s=5.0)
        h.node.live.executing = None  # the next tests plan fresh windows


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


@pytest.mark.slow
def test_the_measured_chaser_is_planned_from_and_refused_when_missing_stale_or_incomplete(h: Harness) -> None:
    # the estimate's own age is not under test here (the chaser state's is): the good request's
    # estimate is made before the chaser is rewound and published, which takes seconds of RK4 on
    # a loaded machine, so its age limit is widened (well inside LEAD_S) for this test only
    age_limit = h.node.get_parameter("max_estimate_age_s").value
    assert all(r.successful for r in h.set_params(chaser_state_source="measured", max_estimate_age_s=15.0))
    try:
        # nothing received yet
        h.requests.publish(h.request("measured-none"))
        none = _result_for(h, "measured-none")
        assert none.status == PlanResult.STATUS_REFUSED and "no measured chaser state" in none.status_text, none.status_text
        # stale, then a joint missing
        start = h.node.get_clock().now().nanoseconds * 1e-9 + LEAD_S
        _publish_chaser(h, start, age_s=5.0)
        assert h.wait(lambda: h.node._chaser_odometry is not None, 5)
        h.requests.publish(h.request("measured-stale"))
        stale = _result_for(h, "measured-stale")
        assert stale.status == PlanResult.STATUS_REFUSED and "stale" in stale.status_text, stale.status_text
        _publish_chaser(h, start, drop_joint=True)
        time.sleep(0.3)
        h.requests.publish(h.request("measured-partial"))
        partial = _result_for(h, "measured-partial")
        assert partial.status == PlanResult.STATUS_REFUSED and "joint_1" in partial.status_text, partial.status_text
        # fresh and complete: planned from it. The manoeuvre starts LEAD_S after the estimate's
        # stamp (start_delay_s); the chaser, measured 0.2 s after the estimate, is propagated
        # there, where it is the paper's: the trajectory starts at the measured joints (held at
        # rest) and the plan conserves the measured momentum
        before, n_mom = len(h.trajectories), len(h.momenta)
        estimate = h.odometry()
        start = estimate.header.stamp.sec + 1e-9 * estimate.header.stamp.nanosec + LEAD_S
        time.sleep(0.2)
        q_arm = _publish_chaser(h, start)
        assert h.wait(lambda: h.node._joint_states is not None and list(h.node._joint_states.name) == h.node.chaser.arm_joint_names, 5)
        h.requests.publish(h.request("measured-good", estimate))
        good = _result_for(h, "measured-good")
        assert good.status == PlanResult.STATUS_SOLVED, good.status_text
        assert h.wait(lambda: len(h.trajectories) > before and len(h.momenta) > n_mom, 10)
        traj = h.trajectories[-1]
        np.testing.assert_allclose(traj.points[0].positions, q_arm, atol=1e-9)
        np.testing.assert_allclose(traj.points[0].velocities, 0.0, atol=1e-9)

        def secs(stamp) -> float:
            return stamp.sec + 1e-9 * stamp.nanosec

        assert secs(traj.header.stamp) == pytest.approx(start, abs=1e-6)  # float seconds round the ns
        # the measured momentum is the paper's pre-load: L = -L_t, so the base ends near rest
        m = h.momenta[-1]
        L = np.array([m.l_b[0].z + m.l_bm[0].z + m.l_p[0].z])
        assert L[0] == pytest.approx(-579.28 * math.radians(-5.0), rel=1e-6)
    finally:
        assert all(r.successful for r in h.set_params(chaser_state_source="assumed", max_estimate_age_s=age_limit))


@pytest.mark.slow
def test_a_stretched_approach_teaches_the_latency_allowance_nothing(h: Harness) -> None:
    """The measured chaser and the target reach the paper's start geometry 30 s from now; a
    window of 12 s ends among the starts that would wait for that pass, so the answer is a
    stretched approach from within it (a long manoeuvre planned far ahead of its start):
    solved and published, and its duration is not recorded (the allowance is for the near
    plans; ff_planner.window.WindowScreen.stretch_starts)."""
    age_limit = h.node.get_parameter("max_estimate_age_s").value
    assert all(
        r.successful for r in h.set_params(chaser_state_source="measured", max_estimate_age_s=15.0, start_delay_s=0.0, capture_window_s=12.0)
    )
    recorded = list(h.node._latency.recent_s)
    try:
        n = len(h.trajectories)
        lead = 30.0
        odom = h.odometry(lead_s=lead)
        _publish_chaser(h, odom.header.stamp.sec + odom.header.stamp.nanosec * 1e-9 + lead)
        assert h.wait(lambda: h.node._chaser_odometry is not None, 5)
        time.sleep(0.3)
        h.requests.publish(h.request("stretched", odom))
        result = _result_for(h, "stretched")
        assert result.status == PlanResult.STATUS_SOLVED, result.status_text
        plan = h.node.live.warm_plan
        assert plan is not None and plan.stretched and plan.tf > 15.0, plan and plan.window
        assert h.wait(lambda: len(h.trajectories) > n, 10)
        assert list(h.node._latency.recent_s) == recorded
    finally:
        h.node.live.executing = None  # its window waits ~13 s: not for the tests after this one
        assert all(
            r.successful
            for r in h.set_params(chaser_state_source="assumed", max_estimate_age_s=age_limit, start_delay_s=LEAD_S, capture_window_s=120.0)
        )


@pytest.mark.slow
def test_a_plan_ready_after_its_start_is_late_and_not_published(h: Harness) -> None:
    """No capture window, no start delay and no latency allowance: the plan starts when it is
    begun, so it can never be ready before its start: its solve is stopped at once and it is
    answered STATUS_LATE, with no trajectory; with the harness's lead it is published again
    (the check can pass as well as fail)."""
    assert all(r.successful for r in h.set_params(start_delay_s=0.0, latency_allowance_s=0.0, capture_window_s=0.0))
    try:
        n = len(h.trajectories)
        h.requests.publish(h.request("late", h.odometry(lead_s=0.0)))
        late = _result_for(h, "late")
        assert late.status == PlanResult.STATUS_LATE, late.status_text
        assert "could no longer be ready before its start" in late.status_text
        time.sleep(0.5)
        assert len(h.trajectories) == n
    finally:
        assert all(r.successful for r in h.set_params(start_delay_s=LEAD_S, latency_allowance_s=1.0, capture_window_s=120.0))
    h.requests.publish(h.request("on-time"))
    on_time = _result_for(h, "on-time")
    assert on_time.status == PlanResult.STATUS_SOLVED, on_time.status_text
    assert h.wait(lambda: len(h.trajectories) > n, 10)


def test_the_planned_torques_go_into_effort_only_when_asked(h: Harness) -> None:
    assert all(r.successful for r in h.set_params(trajectory_include_effort=True))
    try:
        n = len(h.trajectories)
        h.requests.publish(h.request("with-effort"))
        assert _result_for(h, "with-effort").status == PlanResult.STATUS_SOLVED
        assert h.wait(lambda: len(h.trajectories) > n, 10)
        points = h.trajectories[-1].points
        assert all(len(p.effort) == 4 and np.all(np.isfinite(p.effort)) for p in points)
        assert max(abs(e) for p in points for e in p.effort) > 0.1  # the planned torques, N m
    finally:
        assert all(r.successful for r in h.set_params(trajectory_include_effort=False))
