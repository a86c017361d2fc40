"""A stream of good estimates at 20 Hz mixed with three times as many garbage ones (and
garbage requests, joint_states and chaser odometry) into ``ff-planner-node`` in its own
process: the node stays up and planning, publishes nothing non-finite, and its memory stays
bounded.

``make test`` runs it for ``FF_PLANNER_STREAM_S`` = 20 s; ``make soak`` for 120 s (issue #11's
two minutes).
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.srv import GetState
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy_helpers import paper_sc_odometry
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from ff_planner.ros.convert import reports_idle
from ff_planner.ros.node import LATCHED_QOS, RESULT_QOS
from ff_planner_msgs.msg import MomentumDiagnostics, PlanRequest, PlanResult

LEAD_S = 20.0
GOOD_HZ = 20.0
GARBAGE_PER_GOOD = 3


def _finite(msg: Any) -> bool:
    if isinstance(msg, float):
        return math.isfinite(msg)
    if isinstance(msg, list | tuple) or type(msg).__name__ == "ndarray":
        return all(_finite(x) for x in msg)
    if hasattr(msg, "get_fields_and_field_types"):
        return all(_finite(getattr(msg, f)) for f in msg.get_fields_and_field_types())
    return True


def _rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS")


_AT_POSE: list[float] = []
"""The node-clock time at which the streamed target is in the paper's pose: LEAD_S after the
first good estimate, the same for every later one (a GNC streams one target, consistently)."""


def _good(node: Node) -> Odometry:
    now = node.get_clock().now()
    t = now.nanoseconds * 1e-9
    if not _AT_POSE:
        _AT_POSE.append(t + LEAD_S)
    return paper_sc_odometry(now.to_msg(), _AT_POSE[0] - t)


def _garbage(node: Node, k: int) -> Odometry:
    o = _good(node)
    p, q, v, w = o.pose.pose.position, o.pose.pose.orientation, o.twist.twist.linear, o.twist.twist.angular
    kind = k % 12
    if kind == 0:
        p.x = math.nan
    elif kind == 1:
        v.y = math.inf
    elif kind == 2:
        p.x = 1e308
    elif kind == 3:
        w.x = 1e155
    elif kind == 4:
        q.x = q.y = q.z = q.w = 0.0
    elif kind == 5:
        q.w = 7.0
    elif kind == 6:
        o.header.frame_id = "map"
    elif kind == 7:
        o.header.stamp.sec -= 60
    elif kind == 8:
        o.header.stamp.sec += 60
    elif kind == 9:
        o.header.frame_id = "\x00" * (k % 7) + "inertial"
    elif kind == 10:
        v.x = -1e300
    else:
        w.z = -math.inf
    return o


@pytest.mark.slow
def test_good_estimates_among_garbage_keep_the_node_up_planning_and_finite() -> None:
    duration = float(os.environ.get("FF_PLANNER_STREAM_S", "20"))
    domain = 80 + int(os.environ.get("ROS_DOMAIN_ID", "0")) % 10
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    # max_refined_nodes = nodes: no refinement. A refined NLP (45, 60 nodes) is
    # loaded once and kept by design, a step of 40-200 MB in RSS that a 20 s floor comparison
    # cannot tell from a leak (the fresh-clone CI of 3786bcc: 632 -> 676 MB floors, 852 MB at
    # the end); the bound on those NLPs is max_refined_nodes, not the message handling this
    # test is about.
    params = {
        "chaser_state_source": "assumed",
        "start_delay_s": LEAD_S,
        "learn_latency_allowance": False,
        "min_replan_period_s": 0.0,
        "max_refined_nodes": 30,
    }
    args = [a for k, v in params.items() for a in ("-p", f"{k}:={v}")]
    exe = Path(sys.prefix) / "bin" / "ff-planner-node"
    cmd = [str(exe), "--ros-args", *args, "--log-level", "error"]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = Node("garbage_gnc", context=ctx)
    out: dict[str, list] = {"traj": [], "result": [], "momentum": []}
    idle = threading.Event()
    node.create_subscription(JointTrajectory, "/ff_planner/joint_trajectory", out["traj"].append, LATCHED_QOS)
    node.create_subscription(PlanResult, "/ff_planner/plan_result", out["result"].append, RESULT_QOS)
    node.create_subscription(MomentumDiagnostics, "/ff_planner/momentum", out["momentum"].append, LATCHED_QOS)
    node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: idle.set() if reports_idle(m) else None, 50)
    reliable = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
    estimates = node.create_publisher(Odometry, "/target/odometry", reliable)
    requests = node.create_publisher(PlanRequest, "/ff_planner/plan_request", reliable)
    joints = node.create_publisher(JointState, "/joint_states", reliable)
    chaser = node.create_publisher(Odometry, "/chaser/odometry", reliable)
    get_state = node.create_client(GetState, "/ff_planner/get_state")
    executor = MultiThreadedExecutor(num_threads=2, context=ctx)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        deadline = time.monotonic() + 180
        while not (idle.is_set() and estimates.get_subscription_count()) and time.monotonic() < deadline:
            assert proc.poll() is None, proc.stdout.read() if proc.stdout else ""
            time.sleep(0.1)
        assert idle.is_set(), "the node did not become idle"
        # the node's first answer, and the files it writes after it, first: the plot imports
        # matplotlib and sets up its figure, a one-time step of tens of MB that lands inside
        # the stream otherwise (fresh-clone CI: floors 639 -> 728 MB, flat from there on)
        estimates.publish(_good(node))
        deadline = time.monotonic() + 120
        while not out["traj"] and time.monotonic() < deadline:
            time.sleep(0.1)
        assert out["traj"], "no trajectory for the first good estimate"
        time.sleep(5.0)  # plan.json and plan.png are written after the answer (a few seconds)
        start = time.monotonic()  # (that first plan counts among the solved ones below)
        rss: list[tuple[float, float]] = []
        k = 0
        period = 1.0 / (GOOD_HZ * (1 + GARBAGE_PER_GOOD))
        while time.monotonic() - start < duration:
            if k % (1 + GARBAGE_PER_GOOD) == 0:
                estimates.publish(_good(node))
            else:
                estimates.publish(_garbage(node, k))
                if k % 8 == 1:  # and the other doors, now and then
                    bad = PlanRequest(request_id="" if k % 16 == 1 else f"bad{k}", target=_garbage(node, k + 3))
                    bad.target_mass = math.nan if k % 3 else -1.0
                    requests.publish(bad)
                    js = JointState(name=["joint_1", "nope"], position=[math.nan], velocity=[1e308, 2.0, 3.0])
                    js.header.stamp = node.get_clock().now().to_msg()
                    joints.publish(js)
                    chaser.publish(_garbage(node, k + 5))
            k += 1
            if k % 40 == 0:  # every 0.5 s
                rss.append((time.monotonic() - start, _rss_mb(proc.pid)))
            time.sleep(max(0.0, start + k * period - time.monotonic()))  # on a fixed schedule: 80 messages a second
        sent_good = k // (1 + GARBAGE_PER_GOOD)
        time.sleep(1.0)
        assert proc.poll() is None, "the node died: " + (proc.stdout.read() if proc.stdout else "")
        assert get_state.wait_for_service(timeout_sec=10)
        state = get_state.call_async(GetState.Request())
        deadline = time.monotonic() + 10
        while not state.done() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert state.done() and state.result().current_state.label == "active"
        solved = [r for r in out["result"] if r.status == PlanResult.STATUS_SOLVED and r.request_id == ""]
        refused = [r for r in out["result"] if r.status == PlanResult.STATUS_REFUSED]
        print(
            f"{duration:.0f} s: {sent_good} good estimates and {k - sent_good} garbage ones sent; {len(solved)} plans solved, "
            f"{len(out['traj'])} trajectories, {len(refused)} requests refused; RSS {rss[0][1]:.0f} -> {rss[-1][1]:.0f} MB"
        )
        # up and planning: a plan takes 2-5 s here; latest-wins keeps the node busy throughout
        assert len(solved) >= max(2, int(duration / 10)), len(solved)
        assert len(out["traj"]) >= len(solved)
        assert refused, "the garbage requests were answered"
        for kind, msgs in out.items():
            assert all(_finite(m) for m in msgs), f"non-finite {kind}"
        # memory bounded: after the first quarter (imports, NLPs, first plans) its floor does
        # not rise. The floor, not the peak: a plan in flight holds tens of MB for a moment
        # (measured on a fresh clone: 634 -> 723 -> 682 MB within 5 s, and with the code
        # before this change 619 -> 678 MB), while a leak raises every later sample (the march
        # leak of 2026-12-18 grew ~6 MB/s: +126 MB in 20 s, +45 MB between these halves' floors)
        after_warmup = [mb for t, mb in rss if t >= duration / 4]
        half = len(after_warmup) // 2
        assert half >= 2, rss
        assert min(after_warmup[half:]) - min(after_warmup[:half]) < 40.0, rss
    finally:
        executor.shutdown()
        ctx.try_shutdown()
        proc.terminate()
        try:
            proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
