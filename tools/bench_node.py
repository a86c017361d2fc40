"""Measure estimate -> trajectory latency of ff-planner-node in another process.

usage: .venv/bin/python tools/bench_node.py [--runs N]
Starts the node (min_replan_period_s = 0), waits until its heartbeat says idle, then sends
one estimate at a time (the generic S/C target, fresh stamps) and times publish -> the
JointTrajectory's arrival. Each run is two estimates: one after the last published plan's
contact (the node searches a window, warm from its last plan) and one at once after that
trajectory (the node plans the published window again); while a published window's start is
within the node's lead, it holds that plan and plans nothing new, so no estimate is sent then.
"cold" is the first plan after start-up; "from launch" adds the start-up itself (process
start, model, NLPs). The node is launched twice on one temporary NLP cache
(``FF_PLANNER_NLP_CACHE_DIR``): the first launch builds the NLPs and stores them, the second
loads them (its ready time is the "warm cache" figure) and is the one whose latency is timed.
On the second launch the action ``~/plan_capture`` is timed too: goal -> result, and cancel ->
CANCELED (cancelled at the first step-2 iteration's feedback; issue #11 asks for <= 1 s).
"""

from __future__ import annotations

import argparse
import math
import os
import random
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import rclpy
from action_msgs.msg import GoalStatus
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.action import ActionClient
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from trajectory_msgs.msg import JointTrajectory

from ff_planner.ros.convert import reports_idle
from ff_planner.ros.qos import LATCHED_QOS
from ff_planner_msgs.action import PlanCapture


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=5)
    args = ap.parse_args()
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(100, 200)))
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    rclpy.init()
    with tempfile.TemporaryDirectory(prefix="ff_planner_nlp_cache.") as cache:
        # the first launch builds the NLPs into an empty cache, the second loads them from it
        env = dict(os.environ, FF_PLANNER_NLP_CACHE_DIR=cache)
        first = _launch(env, runs=0)
        second = _launch(env, runs=args.runs)
    print(f"node ready {first.ready_s:.1f} s after launch with an empty NLP cache, {second.ready_s:.1f} s with a warm one")
    cold = second.latencies[0]
    print(f"estimate -> trajectory: cold {cold:.2f} s (from launch {second.ready_s + cold:.1f} s)")
    for what, values in (
        ("estimate -> trajectory, a window search warm from the last plan", second.latencies[1:]),
        ("estimate -> trajectory, the published window planned again", second.replans),
        ("action goal -> result", second.goal_s),
        ("action cancel -> CANCELED", second.cancel_s),
    ):
        got = [v for v in values if not math.isnan(v)]  # a missed estimate is counted below, not timed
        if got:
            print(f"{what}: median {statistics.median(got):.3f} s over {len(got)} (min {min(got):.3f}, max {max(got):.3f})")
    rclpy.try_shutdown()
    missed = sum(math.isnan(v) for v in first.latencies + second.latencies + second.replans)
    if missed:
        print(f"{missed} estimate(s) got no trajectory within {ESTIMATE_TIMEOUT_S:.0f} s")
    return 1 if missed else 0


LEAD_S = 10.0
"""The node's start_delay_s: each plan starts 10 s after its estimate (longer than a plan
takes), where the estimate's target is in the paper's pose. Latency is still measured from
the estimate to the trajectory."""


@dataclass
class Launch:
    ready_s: float
    """Launch -> the node's heartbeat says idle and it has subscribed to the target."""
    latencies: list[float]
    """Estimate sent -> trajectory received, s, each after the last plan's contact (a window
    search); the first is the cold plan. NaN: no trajectory within ``ESTIMATE_TIMEOUT_S``."""
    replans: list[float]
    """The same for an estimate sent at once after a window's trajectory: the node plans the
    published window again (warm from its plan)."""
    goal_s: list[float]
    """Action goal sent -> result received (SUCCEEDED), s."""
    cancel_s: list[float]
    """Cancel sent -> result received (CANCELED), s."""


def _launch(env: dict[str, str], runs: int) -> Launch:
    launch = time.monotonic()
    proc = subprocess.Popen(
        [
            str(Path(sys.prefix) / "bin" / "ff-planner-node"),
            "--ros-args",
            "-p",
            "min_replan_period_s:=0.0",
            "-p",
            "chaser_state_source:=assumed",
            "-p",
            f"start_delay_s:={LEAD_S}",
            "--log-level",
            "warn",
        ],
        env=env,
    )
    n = Node("bench_gnc")
    trajs: list[float] = []
    state = {"idle": False}

    def on_diag(msg: DiagnosticArray) -> None:
        if reports_idle(msg):
            state["idle"] = True

    ends: list[float] = []

    def on_trajectory(msg: JointTrajectory) -> None:
        trajs.append(time.monotonic())
        last = msg.points[-1].time_from_start if msg.points else None
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        ends.append(stamp + (last.sec + 1e-9 * last.nanosec if last is not None else 0.0))

    n.create_subscription(JointTrajectory, "/ff_planner/joint_trajectory", on_trajectory, LATCHED_QOS)
    n.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    pub = n.create_publisher(Odometry, "/target/odometry", QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE))
    try:
        while not state["idle"] or not pub.get_subscription_count():
            rclpy.spin_once(n, timeout_sec=0.1)
        ready = time.monotonic()
        latencies: list[float] = []
        replans: list[float] = []
        for k in range(runs + 1):
            _wait_until_contact(n, ends)  # the node holds a window it published until its contact
            latencies.append(_planned(n, pub, trajs))
            if k and runs:  # at once another estimate: the published window planned again
                replans.append(_planned(n, pub, trajs))
        _wait_until_contact(n, ends)
        goal_s, cancel_s = _time_the_action(n, runs)
        return Launch(ready - launch, latencies, replans, goal_s, cancel_s)
    finally:
        n.destroy_node()
        proc.terminate()
        proc.wait(timeout=30)


ESTIMATE_TIMEOUT_S = 60.0
"""An estimate that gets no trajectory within this time is counted as NaN (and the tool
exits 1), instead of being waited for forever."""


def _planned(n: Node, pub: Any, trajs: list[float]) -> float:
    """Publish one estimate; seconds until the next trajectory arrives (NaN: none in time)."""
    seen = len(trajs)
    pub.publish(_estimate(n))
    sent = time.monotonic()
    while len(trajs) == seen and time.monotonic() - sent < ESTIMATE_TIMEOUT_S:
        rclpy.spin_once(n, timeout_sec=0.05)
    if len(trajs) == seen:
        print(f"no trajectory {ESTIMATE_TIMEOUT_S:.0f} s after an estimate", file=sys.stderr)
        return math.nan
    return trajs[-1] - sent


def _wait_until_contact(n: Node, ends: list[float]) -> None:
    """Until the last published trajectory has ended (its stamp + its last point's time, on the
    node's clock, the system clock here) and half a second more: until then the node holds the
    window it published and plans no new estimate (docs/ros.md, "Capture windows")."""
    while ends and time.time() < ends[-1] + 0.5:
        rclpy.spin_once(n, timeout_sec=0.05)


def _estimate(n: Node) -> Odometry:
    o = Odometry()
    o.header.stamp = n.get_clock().now().to_msg()
    o.header.frame_id, o.child_frame_id = "inertial", "target"
    o.pose.pose.position.x, o.pose.pose.position.y = 0.3149, 5.2615
    yaw = math.radians(5.0) * LEAD_S  # the paper's pose (yaw 0) when the plan starts
    o.pose.pose.orientation.z, o.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    o.twist.twist.angular.z = math.radians(-5.0)
    return o


def _time_the_action(n: Node, runs: int) -> tuple[list[float], list[float]]:
    """``runs`` goals to completion and ``runs`` goals cancelled at their first step-2
    iteration: (goal -> result, cancel -> result) in s."""
    if runs == 0:
        return [], []
    client = ActionClient(n, PlanCapture, "/ff_planner/plan_capture")
    assert client.wait_for_server(timeout_sec=30), "no action server"

    def until(future: Any) -> Any:
        asked = time.monotonic()
        while not future.done():
            if time.monotonic() - asked > ESTIMATE_TIMEOUT_S:
                raise TimeoutError(f"the action answered nothing in {ESTIMATE_TIMEOUT_S:.0f} s")
            rclpy.spin_once(n, timeout_sec=0.01)
        return future.result()

    goal_s, cancel_s = [], []
    for k in range(2 * runs):
        feedback: list = []
        sent = time.monotonic()
        handle = until(client.send_goal_async(PlanCapture.Goal(request_id=f"bench{k}", target=_estimate(n)), feedback_callback=feedback.append))
        result = handle.get_result_async()
        if k < runs:
            response = until(result)
            assert response.status == GoalStatus.STATUS_SUCCEEDED, response.result.status_text
            goal_s.append(time.monotonic() - sent)
            continue
        while not any(f.feedback.stage == "step 2" and f.feedback.iteration > 0 for f in feedback):
            if time.monotonic() - sent > ESTIMATE_TIMEOUT_S:
                raise TimeoutError(f"no step-2 feedback {ESTIMATE_TIMEOUT_S:.0f} s after the goal")
            rclpy.spin_once(n, timeout_sec=0.01)
        asked = time.monotonic()
        handle.cancel_goal_async()
        response = until(result)
        assert response.status == GoalStatus.STATUS_CANCELED, response.result.status_text
        cancel_s.append(time.monotonic() - asked)
    return goal_s, cancel_s


if __name__ == "__main__":
    raise SystemExit(main())
