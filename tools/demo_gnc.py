"""The demo: a GNC-like client talks to ff-planner-node over ROS 2.

Starts ``ff-planner-node`` in its own process (default parameters: the paper's generic
spacecraft scenario, ``output_dir:=out``), publishes the chaser's measured state as a GNC
stack and the arm's drivers would (``joint_states`` and ``chaser/odometry`` at 5 Hz: the arm
at rest at the paper's angles, the base turning with its Eq. 12 pre-load from the moment the
estimate is sent, the paper's t_0) and, once the node reports itself idle (its NLPs are
ready), one target estimate on ``target/odometry``, waits for the trajectory, the momentum diagnostics and the
plan result, and prints what came back. The node writes out/plan.json and
out/plan.png.

usage: .venv/bin/python tools/demo_gnc.py [--timeout S]
"""

from __future__ import annotations

import argparse
import math
import os
import random
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from ff_planner.model import load_chaser
from ff_planner.momentum import preload_base_velocity
from ff_planner.ros.node import LATCHED_QOS, RESULT_QOS
from ff_planner_msgs.msg import MomentumDiagnostics, PlanResult

REPO = Path(__file__).resolve().parent.parent


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--timeout", type=float, default=180.0)
    ap.add_argument("--output-dir", default="out", help="where the node writes plan.json and plan.png")
    args = ap.parse_args()
    env = dict(os.environ)
    env.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(100, 200)))
    os.environ["ROS_DOMAIN_ID"] = env["ROS_DOMAIN_ID"]
    node_exe = Path(sys.prefix) / "bin" / "ff-planner-node"
    print(f"demo: starting {node_exe.name} (ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}) ...", flush=True)
    proc = subprocess.Popen(
        [str(node_exe), "--ros-args", "-p", f"output_dir:={args.output_dir}", "--log-level", "warn"], cwd=REPO, env=env
    )
    rclpy.init()
    gnc = Node("gnc_demo")
    got: dict[str, Any] = {}

    def keep(key: str) -> Callable[[Any], None]:
        def first(msg: Any) -> None:
            got.setdefault(key, msg)

        return first

    gnc.create_subscription(JointTrajectory, "/ff_planner/joint_trajectory", keep("traj"), LATCHED_QOS)
    gnc.create_subscription(MomentumDiagnostics, "/ff_planner/momentum", keep("momentum"), LATCHED_QOS)
    superseded: list[PlanResult] = []

    def on_result(m: PlanResult) -> None:
        # an estimate that a newer one replaced before the node planned it (it was busy
        # building its NLPs) is answered SUPERSEDED: keep waiting for the planned one
        if m.status == PlanResult.STATUS_SUPERSEDED:
            superseded.append(m)
            print(f"demo: plan result: status {m.status} ({m.status_text})", flush=True)
        else:
            got.setdefault("result", m)

    gnc.create_subscription(PlanResult, "/ff_planner/plan_result", on_result, RESULT_QOS)
    joints_pub = gnc.create_publisher(JointState, "/joint_states", 10)
    base_pub = gnc.create_publisher(Odometry, "/chaser/odometry", 10)
    chaser = load_chaser(REPO / "config" / "urdf" / "chaser_planar.urdf", "planar", "grasp_tool")
    q_arm = np.radians([-60.0, 45.0, 45.0, -30.0])
    L_t = np.array([0.0, 0.0, 579.28 * math.radians(-5.0)])  # the target's I w, about its centre at rest
    w_base = float(preload_base_velocity(chaser, chaser.configuration(q_arm), L_t)[2])
    # the GNC pre-loads the base when it asks for the plan: the base's yaw starts from 0 at
    # the first estimate (until then it is published at yaw 0), as the paper's t_0
    clock: dict[str, float] = {}
    idle = {"seen": False}

    def on_diag(msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name == "ff_planner: planning" and any(kv.key == "state" and kv.value == "idle" for kv in st.values):
                idle["seen"] = True

    gnc.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)

    def publish_chaser() -> None:
        stamp = gnc.get_clock().now().to_msg()
        js = JointState(name=chaser.arm_joint_names, position=q_arm.tolist(), velocity=[0.0] * len(q_arm))
        js.header.stamp = stamp
        joints_pub.publish(js)
        yaw = w_base * (time.monotonic() - clock["t0"]) if "t0" in clock else 0.0
        b = Odometry()
        b.header.stamp, b.header.frame_id, b.child_frame_id = stamp, "inertial", "base_link"
        b.pose.pose.orientation.z, b.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
        b.twist.twist.angular.z = w_base
        base_pub.publish(b)
    pub = gnc.create_publisher(Odometry, "/target/odometry", QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE))
    try:
        # wait for the node to subscribe, then send the estimate once a second until a plan starts
        t_start = time.monotonic()
        sent_at: float | None = None
        while time.monotonic() - t_start < args.timeout and "result" not in got:
            rclpy.spin_once(gnc, timeout_sec=0.2)
            publish_chaser()
            if proc.poll() is not None:
                print(f"demo: the node exited with code {proc.returncode}", file=sys.stderr)
                return 1
            ready = idle["seen"] and pub.get_subscription_count()
            if ready and (sent_at is None or time.monotonic() - sent_at > 5.0) and "traj" not in got:
                clock.setdefault("t0", time.monotonic())
                o = Odometry()
                o.header.stamp = gnc.get_clock().now().to_msg()
                o.header.frame_id = "inertial"
                o.child_frame_id = "target"
                o.pose.pose.position.x, o.pose.pose.position.y = 0.3149, 5.2615
                o.pose.pose.orientation.w = 1.0
                o.twist.twist.angular.z = math.radians(-5.0)
                pub.publish(o)
                sent_at = time.monotonic()
                print("demo: GNC sent the target estimate (generic S/C, -5 deg/s flat spin) on /target/odometry", flush=True)
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline and not ("traj" in got and "momentum" in got):
            rclpy.spin_once(gnc, timeout_sec=0.1)
        if "result" not in got:
            print("demo: no plan result within the timeout", file=sys.stderr)
            return 1
        r = got["result"]
        latency = time.monotonic() - sent_at if sent_at is not None else float("nan")
        print(f"demo: plan result: status {r.status} ({r.status_text}); latency {latency:.1f} s after the estimate")
        print(f"      t_f {r.final_time_s:.2f} s, solve {r.solve_time_s:.2f} s, |L_b(t_f)| {r.l_b_final_norm:.4f} N m s, "
              f"grasp error {100 * r.final_position_error_m:.4f} cm / {100 * r.final_velocity_error_mps:.4f} cm/s (re-simulated)")
        if "traj" in got:
            t = got["traj"]
            last = t.points[-1]
            print(f"      joint trajectory: {len(t.points)} points, joints {list(t.joint_names)}, "
                  f"final rates {np.round(np.degrees(last.velocities), 2).tolist()} deg/s")
        if "momentum" in got:
            m = got["momentum"]
            print(f"      momentum: L_t z {m.l_t.z:.2f} N m s; L_b z {m.l_b[0].z:.2f} -> {m.l_b[-1].z:.2f}, "
                  f"L_bm z {m.l_bm[0].z:.2f} -> {m.l_bm[-1].z:.2f} N m s; Eq. 6 {'holds' if m.eq6_satisfied else 'fails'}")
        print(f"demo: the node wrote {args.output_dir}/plan.json and {args.output_dir}/plan.png")
        return 0 if r.status == PlanResult.STATUS_SOLVED else 3
    finally:
        gnc.destroy_node()
        rclpy.try_shutdown()
        proc.terminate()
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()


if __name__ == "__main__":
    raise SystemExit(main())
