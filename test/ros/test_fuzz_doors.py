"""Property-based fuzzing (hypothesis) of every door of the node: target and chaser odometry,
joint_states, PlanRequest, action goals, parameter changes (run time and start-up).

Each input is built from extreme, non-finite and malformed values mixed with plausible ones.
The property, at each door: it is refused with a reason (``RefusedInput`` / a refusal string)
or comes out as a core type whose numbers are all finite; nothing else is raised. Then the
same inputs go through a live node's callbacks: none raises, nothing non-finite is published,
and the next good input plans.
"""

from __future__ import annotations

import dataclasses as dc
import math
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy_helpers import ros_context, spin_until
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from ff_planner.errors import RefusedInput
from ff_planner.model import load_chaser
from ff_planner.paths import config_dir
from ff_planner.request import TargetEstimate
from ff_planner.ros.node import LATCHED_QOS, RESULT_QOS, FFPlannerNode
from ff_planner.ros.params import SPECS, defaults, validate_changes
from ff_planner.ros.validate import check_chaser_state, check_odometry, check_request, goal_changes
from ff_planner_msgs.action import PlanCapture
from ff_planner_msgs.msg import MomentumDiagnostics, PlanRequest, PlanResult

NOW_S = 1000.0
FUZZ = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

WILD = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e308, -1e308, 1e155, -1e155, 5e-324, 1e-300, math.inf, -math.inf, math.nan]),
)


def _num(plausible: st.SearchStrategy[float]) -> st.SearchStrategy[float]:
    """Mostly plausible, sometimes wild."""
    return st.one_of(plausible, plausible, WILD)


FRAMES = st.one_of(st.just("inertial"), st.just("inertial"), st.text(max_size=12))
NAMES = ["joint_1", "joint_2", "joint_3", "joint_4"]


@st.composite
def odometry(draw: Any, frame: str = "inertial") -> Odometry:
    o = Odometry()
    o.header.frame_id = draw(FRAMES) if frame == "inertial" else draw(st.one_of(st.just(frame), st.text(max_size=12)))
    o.child_frame_id = draw(st.one_of(st.just("target"), st.text(max_size=8)))
    age = draw(st.one_of(st.floats(-0.2, 3.0), st.floats(-1e6, 1e6)))
    stamp = max(0.0, NOW_S - age)
    o.header.stamp.sec, o.header.stamp.nanosec = int(stamp), int((stamp % 1.0) * 1e9) % 1_000_000_000
    p, q, v, w = o.pose.pose.position, o.pose.pose.orientation, o.twist.twist.linear, o.twist.twist.angular
    p.x, p.y, p.z = (draw(_num(st.floats(-10, 10))) for _ in range(3))
    yaw = draw(st.floats(-math.pi, math.pi))
    q.x, q.y = draw(_num(st.just(0.0))), draw(_num(st.just(0.0)))
    q.z, q.w = draw(_num(st.just(math.sin(yaw / 2)))), draw(_num(st.just(math.cos(yaw / 2))))
    v.x, v.y, v.z = (draw(_num(st.floats(-0.5, 0.5))) for _ in range(3))
    w.x, w.y, w.z = (draw(_num(st.floats(-0.2, 0.2))) for _ in range(3))
    return o


@st.composite
def joint_states(draw: Any) -> JointState:
    js = JointState()
    age = draw(st.one_of(st.floats(-0.05, 1.0), st.floats(-1e6, 1e6)))
    stamp = max(0.0, NOW_S - age)
    js.header.stamp.sec, js.header.stamp.nanosec = int(stamp), int((stamp % 1.0) * 1e9) % 1_000_000_000
    names = draw(st.one_of(st.permutations(NAMES), st.lists(st.one_of(st.sampled_from(NAMES), st.text(max_size=8)), max_size=6)))
    js.name = list(names)
    n = len(js.name)
    js.position = draw(st.lists(_num(st.floats(-1.5, 1.5)), min_size=max(0, n - 1), max_size=n + 1))
    js.velocity = draw(st.lists(_num(st.floats(-0.1, 0.1)), min_size=max(0, n - 1), max_size=n + 1))
    return js


@st.composite
def plan_requests(draw: Any) -> PlanRequest:
    r = PlanRequest(request_id=draw(st.one_of(st.just("r"), st.text(max_size=6))), target=draw(odometry()))
    r.target_mass = draw(_num(st.sampled_from([0.0, 868.92])))
    r.target_inertia = [draw(_num(st.sampled_from([0.0, 579.28]))) for _ in range(9)]
    r.grasp_point.x, r.grasp_point.y, r.grasp_point.z = (draw(_num(st.floats(-2, 2))) for _ in range(3))
    r.override_grasp_point = draw(st.booleans())
    return r


@st.composite
def goals(draw: Any) -> PlanCapture.Goal:
    r = draw(plan_requests())
    g = PlanCapture.Goal(request_id=r.request_id, target=r.target, target_mass=r.target_mass, target_inertia=r.target_inertia)
    g.grasp_point, g.override_grasp_point = r.grasp_point, r.override_grasp_point
    g.tf_min_s, g.tf_max_s = draw(_num(st.sampled_from([0.0, 2.0]))), draw(_num(st.sampled_from([0.0, 30.0])))
    g.override_weights = draw(st.booleans())
    g.kappa = [draw(_num(st.floats(0, 10))) for _ in range(3)]
    if draw(st.booleans()):
        g.chaser_joints = draw(joint_states())
        g.chaser_base = draw(odometry())
    return g


def _any_value() -> st.SearchStrategy[Any]:
    return st.one_of(WILD, st.integers(), st.booleans(), st.text(max_size=10), st.lists(st.one_of(WILD, st.integers()), max_size=12))


def _all_finite(x: Any) -> bool:
    return bool(np.all(np.isfinite(np.asarray(x, dtype=float))))


# -- the doors, as functions ----------------------------------------------------------------


@pytest.fixture(scope="module")
def chaser():
    return load_chaser(config_dir() / "urdf" / "chaser_planar.urdf", "planar", "grasp_tool")


@FUZZ
@given(odometry())
def test_target_odometry_is_refused_or_finite(msg: Odometry) -> None:
    try:
        est = check_odometry(
            msg, inertial_frame="inertial", now_s=NOW_S, max_age_s=2.0, max_spin_rate_deg_s=30.0, max_distance_m=100.0, max_speed_mps=5.0
        )
    except RefusedInput as exc:
        assert str(exc)
        return
    assert isinstance(est, TargetEstimate)
    for part in (est.com_position, est.com_velocity, est.orientation, est.angular_velocity):
        assert _all_finite(part)
    assert abs(np.linalg.norm(est.orientation) - 1.0) < 1e-9
    assert np.linalg.norm(est.com_position) <= 100.0 and np.linalg.norm(est.com_velocity) <= 5.0 + 1e-9


@FUZZ
@given(joint_states(), odometry())
def test_chaser_state_is_refused_or_finite(chaser, js: JointState, base: Odometry) -> None:
    try:
        state = check_chaser_state(js, base, chaser, inertial_frame="inertial", now_s=NOW_S, max_age_s=0.5, max_spin_rate_deg_s=30.0)
    except RefusedInput as exc:
        assert str(exc)
        return
    assert _all_finite(state.q) and _all_finite(state.v) and math.isfinite(state.stamp_s)


@FUZZ
@given(plan_requests())
def test_plan_request_is_refused_or_accepted(msg: PlanRequest) -> None:
    try:
        check_request(msg)
    except RefusedInput as exc:
        assert "plan_request" in str(exc)
        return
    assert msg.request_id and math.isfinite(msg.target_mass) and msg.target_mass >= 0
    assert _all_finite(list(msg.target_inertia))


@FUZZ
@given(goals())
def test_goal_overrides_are_refused_or_valid(goal: PlanCapture.Goal) -> None:
    try:
        check_request(goal, "plan_capture")
        changes = goal_changes(goal)
    except RefusedInput as exc:
        assert "plan_capture" in str(exc)
        return
    reason = validate_changes(defaults(), changes, n_arm=4, frames={"grasp_tool"})
    if reason is None:
        merged = {**defaults(), **changes}
        assert 0.01 <= merged["tf_min_s"] < merged["tf_max_s"] <= 3600.0
        assert len(merged["kappa"]) == 3 and all(0.0 <= k <= 1e6 for k in merged["kappa"])


@FUZZ
@given(st.sampled_from([s.name for s in SPECS]), _any_value())
def test_a_parameter_change_is_refused_with_a_reason_or_valid(name: str, value: Any) -> None:
    current = defaults()
    for frozen in (True, False):
        reason = validate_changes(current, {name: value}, n_arm=4, frames={"grasp_tool", "link_4"}, frozen=frozen)
        assert reason is None or (isinstance(reason, str) and reason)
        if reason is None and isinstance(value, float):
            assert math.isfinite(value)


def test_a_huge_approach_axis_is_a_direction_not_a_zero_vector() -> None:
    from ff_planner.online.requests import target_body
    from ff_planner.ros.params import NodeConfig

    for axis in ([1e200, 0.0, 0.0], [1e160, 1e160, 0.0]):
        assert validate_changes(defaults(), {"target.approach_axis_body": axis}, n_arm=4, frames={"grasp_tool"}) is None
        body = target_body(NodeConfig({**defaults(), "target.approach_axis_body": axis}))
        np.testing.assert_allclose(np.linalg.norm(body.approach_axis_body), 1.0, atol=1e-12)


def test_a_full_grasp_needs_an_x_axis_perpendicular_to_the_approach_axis() -> None:
    from ff_planner.online.requests import target_body
    from ff_planner.ros.params import NodeConfig

    base = {**defaults(), "target.grasp_match": "full"}
    bad = (
        ([0.0, 1.0, 0.1], "perpendicular"),
        ([0.0, 0.0, 0.0], "non-zero"),
        ([1.0, 0.2, 0.0], "perpendicular"),
        ([1e200, 1e200, 0.0], "perpendicular"),  # 45 deg off; its norm would overflow
    )
    for x, needle in bad:
        reason = validate_changes(base, {"target.grasp_x_axis_body": x}, n_arm=4, frames={"grasp_tool"})
        assert reason is not None and needle in reason and "target.grasp_x_axis_body" in reason, reason
    # the default approach axis is body +y: body +z and a huge x are perpendicular to it
    for x in ([0.0, 0.0, 1.0], [1e200, 0.0, 0.0]):
        assert validate_changes(base, {"target.grasp_x_axis_body": x}, n_arm=4, frames={"grasp_tool"}) is None
        body = target_body(NodeConfig({**base, "target.grasp_x_axis_body": x}))
        assert body.grasp_match == "full" and body.grasp_frame_problem() is None
        assert dc.replace(body, grasp_x_axis_body=np.array([1e200, 1e200, 0.0])).grasp_frame_problem() is not None
        np.testing.assert_allclose(body.grasp_rotation_body()[:, 0], np.asarray(x) / max(x), atol=1e-12)
    # axis-only ignores the x axis, even one along the approach axis
    assert validate_changes(defaults(), {"target.grasp_x_axis_body": [0.0, 1.0, 0.0]}, n_arm=4, frames={"grasp_tool"}) is None
    assert target_body(NodeConfig(defaults())).grasp_x_axis_body is None


# -- the doors of a live node ---------------------------------------------------------------


def _finite_message(msg: Any) -> bool:
    """Every float in a ROS message (recursively) is finite."""
    if isinstance(msg, float):
        return math.isfinite(msg)
    if isinstance(msg, list | tuple | np.ndarray):
        return all(_finite_message(x) for x in msg)
    if hasattr(msg, "get_fields_and_field_types"):
        return all(_finite_message(getattr(msg, f)) for f in msg.get_fields_and_field_types())
    return True


class _Handle:
    """What the node's goal door reads of a ServerGoalHandle."""

    def __init__(self, goal: PlanCapture.Goal) -> None:
        self.request = goal


@pytest.fixture(scope="module")
def live() -> Iterator[tuple[FFPlannerNode, Node, Any, dict[str, list]]]:
    with ros_context() as (ctx, executor):
        overrides = {"chaser_state_source": "assumed", "start_delay_s": 20.0, "learn_latency_allowance": False, "min_replan_period_s": 0.0}
        node = FFPlannerNode(context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])
        probe = Node("fuzz_probe", context=ctx)
        out: dict[str, list] = {"traj": [], "result": [], "momentum": []}
        probe.create_subscription(JointTrajectory, "/ff_planner/joint_trajectory", out["traj"].append, LATCHED_QOS)
        probe.create_subscription(PlanResult, "/ff_planner/plan_result", out["result"].append, RESULT_QOS)
        probe.create_subscription(MomentumDiagnostics, "/ff_planner/momentum", out["momentum"].append, LATCHED_QOS)
        executor.add_node(node)
        executor.add_node(probe)
        assert spin_until(executor, node.idle, 120)
        try:
            yield node, probe, executor, out
        finally:
            node.shutdown()
            node.destroy_node()
            probe.destroy_node()


LIVE = settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))


@LIVE
@given(st.data())
@pytest.mark.slow
def test_no_input_raises_out_of_a_callback(live, data: st.DataObject) -> None:
    node, _, executor, _ = live
    node.set_parameters([Parameter("plan_on_estimate", value=False)])  # the callbacks run, plans do not pile up
    # stamps relative to the node's clock, so some inputs pass the door
    global NOW_S
    NOW_S = node.get_clock().now().nanoseconds * 1e-9
    node._on_estimate(data.draw(odometry()))
    node._on_request(data.draw(plan_requests()))
    node._on_joint_states(data.draw(joint_states()))
    node._on_chaser_odometry(data.draw(odometry()))
    job = node._goals._job(_Handle(data.draw(goals())))
    assert job.refusal is None or job.refusal
    name = data.draw(st.sampled_from([s.name for s in SPECS if s.kind != "bool"]))
    value = data.draw(_any_value())
    try:
        param = Parameter(name, value=value)
    except Exception:  # noqa: BLE001 - rclpy cannot even hold it: nothing reaches the node
        return
    result = node._validate_parameters([param])
    assert result.successful or result.reason
    executor.spin_once(timeout_sec=0.0)


@pytest.mark.slow
def test_after_the_fuzz_nothing_non_finite_was_published_and_a_good_request_plans(live) -> None:
    node, probe, executor, out = live
    node.set_parameters([Parameter("plan_on_estimate", value=True)])
    # the fuzzed requests queued on the worker (most refused): let it answer them
    assert spin_until(executor, node.idle, 600)
    pub = probe.create_publisher(PlanRequest, "/ff_planner/plan_request", QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    assert spin_until(executor, lambda: pub.get_subscription_count() >= 1, 10)
    good = PlanRequest(request_id="good-after-fuzz")
    o = good.target
    o.header.frame_id, o.child_frame_id = "inertial", "target"
    o.header.stamp = node.get_clock().now().to_msg()
    o.pose.pose.position.x, o.pose.pose.position.y = 0.3149, 5.2615
    yaw = math.radians(5.0) * 20.0
    o.pose.pose.orientation.z, o.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    o.twist.twist.angular.z = math.radians(-5.0)
    pub.publish(good)
    assert spin_until(executor, lambda: any(r.request_id == "good-after-fuzz" for r in out["result"]), 180)
    result = next(r for r in out["result"] if r.request_id == "good-after-fuzz")
    assert result.status == PlanResult.STATUS_SOLVED, result.status_text
    time.sleep(0.2)
    spin_until(executor, lambda: False, 0.3)
    for kind, msgs in out.items():
        assert all(_finite_message(m) for m in msgs), kind
