"""Measure estimate -> trajectory latency of ff-planner-node in another process.

usage: .venv/bin/python tools/bench_node.py [--runs N]
Starts the node (min_replan_period_s = 0), waits until its heartbeat says idle, then sends
one estimate at a time (the generic S/C target, fresh stamps) and times publish -> the
JointTrajectory's arrival. "cold" is the first plan after start-up; "from launch" adds the start-up
itself (process start, model, NLPs). The node is launched twice on one temporary NLP cache
(``FF_PLANNER_NLP_CACHE_DIR``): the first launch builds the NLPs and stores them, the second
loads them (its ready time is the "warm cache" figure) and is the one whose latency is timed.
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

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from trajectory_msgs.msg import JointTrajectory

from ff_planner.ros.convert import reports_idle
from ff_planner.ros.node import LATCHED_QOS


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
            o = Odometry()
            o.header.stamp = n.get_clock().now().to_msg()
            o.header.frame_id, o.child_frame_id = "inertial", "target"
            o.pose.pose.position.x, o.pose.pose.position.y = 0.3149, 5.2615
            yaw = math.radians(5.0) * LEAD_S  # the paper's pose (yaw 0) when the plan starts
            o.pose.pose.orientation.z, o.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
            o.twist.twist.angular.z = math.radians(-5.0)
            sent = time.monotonic()
            pub.publish(o)
            while len(trajs) == seen:
                rclpy.spin_once(n, timeout_sec=0.05)
            latencies.append(trajs[-1] - sent)
        return Launch(ready - launch, latencies)
    finally:
        n.destroy_node()
        proc.terminate()
        proc.wait(timeout=30)


if __name__ == "__main__":
    raise SystemExit(main())
