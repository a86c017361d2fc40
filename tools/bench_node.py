"""Measure estimate -> trajectory latency of ff-planner-node in another process.

usage: .venv/bin/python tools/bench_node.py [--runs N]
Starts the node (min_replan_period_s = 0), waits until its heartbeat says idle, then sends
one estimate at a time (the generic S/C target, fresh stamps) and times publish -> the
JointTrajectory's arrival. "cold" is the first plan after start-up; "from launch" adds the start-up
itself (process start, model, NLPs). The node is launched twice on one temporary NLP cache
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
    cold, warm = second.latencies[0], second.latencies[1:]
    print(f"estimate -> trajectory: cold {cold:.2f} s (from launch {second.ready_s + cold:.1f} s); "
          f"warm median {statistics.median(warm):.2f} s over {len(warm)} (min {min(warm):.2f}, max {max(warm):.2f})")
    for what, values in (("action goal -> result", second.goal_s), ("action cancel -> CANCELED", second.cancel_s)):
        print(f"{what}: median {statistics.median(values):.3f} s over {len(values)} (min {min(values):.3f}, max {max(values):.3f})")
    rclpy.try_shutdown()
    return 0


LEAD_S = 10.0
"""The node's start_delay_s: each plan starts 10 s after its estimate (longer than a plan
takes), where the estimate's target is in the paper's pose. Latency is still measured from
the estimate to the trajectory."""


@dataclass
class Launch:
    ready_s: float
    """Launch -> the node's heartbeat says idle and it has subscribed to the target."""
    latencies: list[float]
    """Estimate sent -> trajectory received, s; the first is the cold plan."""
    goal_s: list[float]
    """Action goal sent -> result received (SUCCEEDED), s."""
    cancel_s: list[float]
    """Cancel sent -> result received (CANCELED), s."""


def _launch(env: dict[str, str], runs: int) -> Launch:
    launch = time.monotonic()
    proc = subprocess.Popen(
        [str(Path(sys.prefix) / "bin" / "ff-planner-node"), "--ros-args", "-p", "min_replan_period_s:=0.0",
         "-p", "chaser_state_source:=assumed", "-p", f"start_delay_s:={LEAD_S}", "--log-level", "warn"],
        env=env,
    )
    n = Node("bench_gnc")
    trajs: list[float] = []
    state = {"idle": False}

    def on_diag(msg: DiagnosticArray) -> None:
        if reports_idle(msg):
            state["idle"] = True

    n.create_subscription(JointTrajectory, "/ff_planner/joint_trajectory", lambda _msg: trajs.append(time.monotonic()), LATCHED_QOS)
    n.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    pub = n.create_publisher(Odometry, "/target/odometry", QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE))
    try:
        while not state["idle"] or not pub.get_subscription_count():
            rclpy.spin_once(n, timeout_sec=0.1)
        ready = time.monotonic()
        latencies = []
        for _ in range(runs + 1):
            seen = len(trajs)
            o = _estimate(n)
            sent = time.monotonic()
            pub.publish(o)
            while len(trajs) == seen:
                rclpy.spin_once(n, timeout_sec=0.05)
            latencies.append(trajs[-1] - sent)
        goal_s, cancel_s = _time_the_action(n, runs)
        return Launch(ready - launch, latencies, goal_s, cancel_s)
    finally:
        n.destroy_node()
        proc.terminate()
        proc.wait(timeout=30)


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
        while not future.done():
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
            rclpy.spin_once(n, timeout_sec=0.01)
        asked = time.monotonic()
        handle.cancel_goal_async()
        response = until(result)
        assert response.status == GoalStatus.STATUS_CANCELED, response.result.status_text
        cancel_s.append(time.monotonic() - asked)
    return goal_s, cancel_s


if __name__ == "__main__":
    raise SystemExit(main())
