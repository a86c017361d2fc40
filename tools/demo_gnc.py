"""The demo: a GNC-like client talks to ff-planner-node over ROS 2.

Starts ``ff-planner-node`` in its own process (default parameters: the paper's generic
spacecraft scenario, ``output_dir:=out``, ``start_delay_s:=LEAD_S``). Once the node reports
itself idle (its NLPs are ready), the GNC fixes the capture window's start t_0 = now +
``LEAD_S`` and sends one target estimate on ``target/odometry``: the target as it is now, which
reaches the paper's pose at t_0. It publishes the chaser's measured state as a GNC stack and
the arm's drivers would (``joint_states`` and ``chaser/odometry`` at 5 Hz): the chaser that
is at the paper's start at t_0 (arm at rest at the paper's angles, base at the origin with its
Eq. 12 pre-load), rewound from there (``ff_planner.chaser_state.rewind``; before the estimate,
that start state itself). The node plans from them, starting at t_0 (the estimate's stamp +
``start_delay_s``, later than now + its latency allowance), so the trajectory is published
before it starts. The demo waits for the trajectory, the momentum diagnostics and the plan
result, and prints what came back. The node writes out/plan.json and out/plan.png.

usage: .venv/bin/python tools/demo_gnc.py [--timeout S] [--output-dir DIR] [--node EXE]
``--node`` runs another ff_planner node executable (test/ros/test_colcon.py: the one a
``colcon build`` installed, ``install/ff_planner/lib/ff_planner/ff_planner_node``).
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

from ff_planner.chaser_state import ChaserState, rewind
from ff_planner.model import load_chaser
from ff_planner.momentum import preload_base_velocity
from ff_planner.paths import config_dir
from ff_planner.ros.convert import chaser_state_messages, reports_idle, to_time
from ff_planner.ros.node import LATCHED_QOS, RESULT_QOS
from ff_planner_msgs.msg import MomentumDiagnostics, PlanResult

REPO = Path(__file__).resolve().parent.parent
LEAD_S = 10.0
"""The capture window starts this long after the estimate is sent, s (longer than a cold plan
takes on a slow machine)."""
SPIN_DEG_S = -5.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--timeout", type=float, default=180.0)
    ap.add_argument("--output-dir", default="out", help="where the node writes plan.json and plan.png")
    ap.add_argument("--node", help="the node executable (default: ff-planner-node next to this Python)")
    args = ap.parse_args()
    env = dict(os.environ)
    env.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(100, 200)))
    os.environ["ROS_DOMAIN_ID"] = env["ROS_DOMAIN_ID"]
    node_exe = Path(args.node) if args.node else Path(sys.prefix) / "bin" / "ff-planner-node"
    print(f"demo: starting {node_exe.name} (ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}) ...", flush=True)
    node_args = ["--ros-args", "-p", f"output_dir:={args.output_dir}", "-p", f"start_delay_s:={LEAD_S}", "--log-level", "warn"]
    proc = subprocess.Popen([str(node_exe), *node_args], cwd=None if args.node else REPO, env=env)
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
    chaser = load_chaser(config_dir() / "urdf" / "chaser_planar.urdf", "planar", "grasp_tool")
    q_arm = np.radians([-60.0, 45.0, 45.0, -30.0])
    L_t = np.array([0.0, 0.0, 579.28 * math.radians(SPIN_DEG_S)])  # the target's I w, about its centre at rest
    q_start = chaser.configuration(q_arm)
    v_start = preload_base_velocity(chaser, q_start, L_t)
    clock: dict[str, float] = {}
    """t0: the capture window's start on the ROS clock (set when the estimate is sent)."""
    rewound: list[ChaserState] = []
    """The chaser at t0, t0 - 0.1 s, ... back to the send (computed once, at the send)."""
    idle = {"seen": False}

    def on_diag(msg: DiagnosticArray) -> None:
        if reports_idle(msg):
            idle["seen"] = True

    gnc.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)

    def now_s() -> float:
        return gnc.get_clock().now().nanoseconds * 1e-9

    def publish_chaser() -> None:
        now = now_s()
        if not rewound:  # before the estimate: the start state itself, stamped now
            state = ChaserState(now, q_start, v_start)
        else:  # the latest rewound state at or before now (at most 0.1 s old)
            k = min(len(rewound) - 1, max(0, math.ceil((clock["t0"] - now) / 0.1)))
            state = rewound[k] if rewound[k].stamp_s <= now else rewound[-1]
        js, b = chaser_state_messages(chaser, state, "inertial")
        joints_pub.publish(js)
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
            if ready and sent_at is None:
                now = now_s()
                clock["t0"] = now + LEAD_S
                state = ChaserState(clock["t0"], q_start, v_start)
                rewound.append(state)
                while state.stamp_s > now - 0.2:
                    state = rewind(chaser, state, 0.1)
                    rewound.append(state)
                publish_chaser()
                o = Odometry()
                o.header.stamp = to_time(now)
                o.header.frame_id = "inertial"
                o.child_frame_id = "target"
                o.pose.pose.position.x, o.pose.pose.position.y = 0.3149, 5.2615
                yaw = -math.radians(SPIN_DEG_S) * (clock["t0"] - now)  # at the paper's pose (yaw 0) at t0
                o.pose.pose.orientation.z, o.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
                o.twist.twist.angular.z = math.radians(SPIN_DEG_S)
                pub.publish(o)
                sent_at = time.monotonic()
                print(
                    f"demo: GNC sent the target estimate (generic S/C, {SPIN_DEG_S} deg/s flat spin) on /target/odometry; "
                    f"the capture window opens in {LEAD_S:.0f} s",
                    flush=True,
                )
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
