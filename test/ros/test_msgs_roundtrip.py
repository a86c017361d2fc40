"""Each ff_planner_msgs message is published and received through rclpy, in-process."""

from __future__ import annotations

import math

import pytest
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Vector3
from rclpy.node import Node
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy
from rclpy_helpers import ros_context, spin_until

from ff_planner_msgs.msg import MomentumDiagnostics, PlanRequest, PlanResult


def _momentum() -> MomentumDiagnostics:
    m = MomentumDiagnostics(request_id="r-1", l_b_final_norm=1.5, eq6_satisfied=True)
    m.header.frame_id = "inertial"
    m.time_from_start = [Duration(sec=0), Duration(sec=1, nanosec=500_000_000)]
    m.l_b = [Vector3(z=50.55), Vector3(z=1.5)]
    m.l_bm = [Vector3(), Vector3(z=49.05)]
    m.l_p = [Vector3(), Vector3()]
    m.l_t = Vector3(z=-50.55)
    return m


def _request() -> PlanRequest:
    r = PlanRequest(request_id="r-2", target_mass=868.92, override_grasp_point=True)
    r.target.header.frame_id = "inertial"
    r.target.child_frame_id = "target"
    r.target.pose.pose.position.y = 5.2
    r.target.pose.pose.orientation.w = 1.0
    r.target.twist.twist.angular.z = math.radians(-5.0)
    r.target_inertia = [579.28, 0.0, 0.0, 0.0, 579.28, 0.0, 0.0, 0.0, 579.28]
    r.grasp_point.y = -1.6
    return r


def _result() -> PlanResult:
    return PlanResult(
        request_id="r-3",
        status=PlanResult.STATUS_TIMEOUT,
        status_text="solver time limit of 5 s reached",
        solve_time_s=5.0,
    )


@pytest.mark.parametrize(
    ("msg_type", "make"),
    [(MomentumDiagnostics, _momentum), (PlanRequest, _request), (PlanResult, _result)],
    ids=["MomentumDiagnostics", "PlanRequest", "PlanResult"],
)
def test_publish_and_receive(msg_type, make) -> None:
    sent = make()
    received: list = []
    qos = QoSProfile(
        depth=5,
        reliability=QoSReliabilityPolicy.RELIABLE,
        durability=QoSDurabilityPolicy.TRANSIENT_LOCAL,
    )
    with ros_context() as (ctx, executor):
        pub_node = Node("pub", context=ctx)
        sub_node = Node("sub", context=ctx)
        pub = pub_node.create_publisher(msg_type, "ff_planner_test/msg", qos)
        sub_node.create_subscription(msg_type, "ff_planner_test/msg", received.append, qos)
        executor.add_node(pub_node)
        executor.add_node(sub_node)
        pub.publish(sent)
        assert spin_until(executor, lambda: bool(received), timeout_s=10.0), "message not received"
        pub_node.destroy_node()
        sub_node.destroy_node()
    assert received[0] == sent


def test_status_constants_are_distinct() -> None:
    names = [n for n in dir(PlanResult) if n.startswith("STATUS_")]
    codes = {getattr(PlanResult, n) for n in names}
    assert len(codes) == len(names) == 9


def test_stamps_round_to_the_nanosecond_and_carry_into_the_second() -> None:
    """1002.9999999999 s is 1003 s: a fraction rounding up to a whole second must carry (it
    once wrapped to 1002 s, putting estimates of a simulated GNC one second in the past)."""
    from ff_planner.ros.convert import _duration, to_seconds, to_time

    for seconds in (1002.9999999999, 1003.0, 1003.0000000001, 0.15, 12.345678901):
        t = to_time(seconds)
        assert 0 <= t.nanosec < 1_000_000_000
        assert to_seconds(t) == pytest.approx(seconds, abs=1e-9)
    d = _duration(2.9999999999)
    assert (d.sec, d.nanosec) == (3, 0)
