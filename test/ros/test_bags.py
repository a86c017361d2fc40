"""Recording and replay: the recorder matches best-effort and latched publishers, records
/clock and /diagnostics, and writes as it goes (a killed recorder loses nothing it received);
replay offers latched topics as transient local and publishes /clock at >= 50 Hz."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from types import SimpleNamespace

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy_helpers import ros_context, spin_until
from rosgraph_msgs.msg import Clock
from trajectory_msgs.msg import JointTrajectory

from ff_planner.ros.bags import Recorder, adapted_qos, read_messages, replay
from ff_planner.ros.node import LATCHED_QOS

BEST_EFFORT = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
RELIABLE = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE)
DOMAIN = 50 + int(os.environ.get("ROS_DOMAIN_ID", "0")) % 10
"""This module's own ROS domain: it counts endpoints and messages exactly."""
TOPICS = {
    "/target/odometry": "nav_msgs/msg/Odometry",
    "/ff_planner/joint_trajectory": "trajectory_msgs/msg/JointTrajectory",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "/clock": "rosgraph_msgs/msg/Clock",
}


def _info(reliability: ReliabilityPolicy, durability: DurabilityPolicy) -> SimpleNamespace:
    return SimpleNamespace(qos_profile=QoSProfile(depth=1, reliability=reliability, durability=durability))


def test_the_subscription_qos_matches_every_publisher() -> None:
    R, B = ReliabilityPolicy.RELIABLE, ReliabilityPolicy.BEST_EFFORT
    T, V = DurabilityPolicy.TRANSIENT_LOCAL, DurabilityPolicy.VOLATILE
    q = adapted_qos([_info(R, V), _info(B, V)])
    assert q.reliability == B and q.durability == V  # a reliable subscription would miss the best-effort one
    q = adapted_qos([_info(R, T)])
    assert q.reliability == R and q.durability == T  # latched: the last message before we came
    q = adapted_qos([_info(R, T), _info(R, V)])
    assert q.durability == V  # a transient-local subscription would not match the volatile one


def test_recorder_gets_best_effort_latched_clock_and_diagnostics(tmp_path: Path) -> None:
    with ros_context(DOMAIN) as (ctx, executor):
        pub_node = Node("bag_publisher", context=ctx)
        rec_node = Node("bag_recorder", context=ctx)
        executor.add_node(pub_node)
        executor.add_node(rec_node)
        estimates = pub_node.create_publisher(Odometry, "/target/odometry", BEST_EFFORT)
        trajectory = pub_node.create_publisher(JointTrajectory, "/ff_planner/joint_trajectory", LATCHED_QOS)
        diagnostics = pub_node.create_publisher(DiagnosticArray, "/diagnostics", 10)
        clock = pub_node.create_publisher(Clock, "/clock", 10)
        trajectory.publish(JointTrajectory(joint_names=["latched before the recorder"]))
        spin_until(executor, lambda: False, 0.3)
        rec = Recorder(rec_node, TOPICS, tmp_path / "bag")
        assert spin_until(executor, lambda: len(rec.qos) == 4, 10), rec.qos
        assert rec.qos["/target/odometry"].reliability == ReliabilityPolicy.BEST_EFFORT
        assert rec.qos["/ff_planner/joint_trajectory"].durability == DurabilityPolicy.TRANSIENT_LOCAL
        # matched both ways (other tests' endpoints may linger in the graph: counts are >= 1)
        assert spin_until(executor, lambda: rec.matched() and estimates.get_subscription_count() >= 1 and clock.get_subscription_count() >= 1, 10)
        for k in range(10):
            estimates.publish(Odometry(child_frame_id=f"e{k}"))
            diagnostics.publish(DiagnosticArray())
            clock.publish(Clock())
            executor.spin_once(timeout_sec=0.01)
        assert spin_until(executor, lambda: rec.count >= 31, 10), rec.count
        rec.close()
        pub_node.destroy_node()
        rec_node.destroy_node()
    got = read_messages(tmp_path / "bag")
    by_topic = {t: sum(1 for m in got if m[0] == t) for t in TOPICS}
    assert by_topic == {"/target/odometry": 10, "/ff_planner/joint_trajectory": 1, "/diagnostics": 10, "/clock": 10}


RECORDER_SCRIPT = textwrap.dedent(
    """
    import sys, rclpy
    from rclpy.executors import SingleThreadedExecutor
    from ff_planner.ros.bags import Recorder
    rclpy.init()
    node = rclpy.create_node("killed_recorder")
    rec = Recorder(node, {"/target/odometry": "nav_msgs/msg/Odometry"}, sys.argv[1])
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    seen, said = 0, False
    while True:
        ex.spin_once(timeout_sec=0.05)
        if rec.matched() and not said:
            said = True
            print("matched", flush=True)
        if rec.count != seen:
            seen = rec.count
            print(f"recorded {seen}", flush=True)
    """
)


def test_a_killed_recorder_loses_nothing_it_received(tmp_path: Path) -> None:
    bag = tmp_path / "killed"
    env = dict(os.environ, ROS_DOMAIN_ID=str(90 + int(os.environ.get("ROS_DOMAIN_ID", "0")) % 10))
    proc = subprocess.Popen([sys.executable, "-c", RECORDER_SCRIPT, str(bag)], stdout=subprocess.PIPE, text=True, env=env)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(env["ROS_DOMAIN_ID"]))  # the recorder's domain
    try:
        node = Node("gnc", context=ctx)
        pub = node.create_publisher(Odometry, "/target/odometry", RELIABLE)
        assert proc.stdout is not None
        assert proc.stdout.readline().strip() == "matched", "the recorder did not subscribe"  # blocks until it has
        deadline = time.monotonic() + 10
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        for k in range(7):
            pub.publish(Odometry(child_frame_id=f"m{k}"))
            time.sleep(0.02)
        line = ""
        deadline = time.monotonic() + 15
        while line.strip() != "recorded 7" and time.monotonic() < deadline:
            line = proc.stdout.readline()
        assert line.strip() == "recorded 7", line
        proc.send_signal(signal.SIGKILL)  # no close(): no metadata.yaml
        proc.wait(timeout=10)
        node.destroy_node()
    finally:
        ctx.try_shutdown()
        if proc.poll() is None:
            proc.kill()
    assert not (bag / "metadata.yaml").exists()
    got = read_messages(bag / "killed.db3")
    assert len(got) == 7 and all(topic == "/target/odometry" for topic, *_ in got)


def test_replay_offers_latched_topics_transient_local_and_clock_at_50_hz(tmp_path: Path) -> None:
    bag = tmp_path / "replayed"
    with ros_context(DOMAIN) as (ctx, executor):
        pub_node = Node("src", context=ctx)
        rec_node = Node("rec", context=ctx)
        executor.add_node(pub_node)
        executor.add_node(rec_node)
        estimates = pub_node.create_publisher(Odometry, "/target/odometry", RELIABLE)
        trajectory = pub_node.create_publisher(JointTrajectory, "/ff_planner/joint_trajectory", LATCHED_QOS)
        recorded_clock = pub_node.create_publisher(Clock, "/clock", 10)
        topics = {t: TOPICS[t] for t in ("/target/odometry", "/ff_planner/joint_trajectory", "/clock")}
        rec = Recorder(rec_node, topics, bag)
        assert spin_until(executor, lambda: len(rec.qos) == 3, 10)
        matched = (rec.matched, lambda: estimates.get_subscription_count() >= 1, lambda: trajectory.get_subscription_count() >= 1)
        assert spin_until(executor, lambda: all(m() for m in matched), 10)
        trajectory.publish(JointTrajectory(joint_names=["plan"]))
        old = Clock()
        old.clock.sec = 5  # another session's sim time, recorded: replay must not send it
        recorded_clock.publish(old)
        for k in range(5):  # five estimates over 1 s
            estimates.publish(Odometry(child_frame_id=f"e{k}"))
            spin_until(executor, lambda: False, 0.25)
        assert spin_until(executor, lambda: rec.count == 7, 10)
        rec.close()
        pub_node.destroy_node()
        rec_node.destroy_node()

    with ros_context(DOMAIN) as (ctx, executor):
        player = Node("player", context=ctx)
        probe = Node("probe", context=ctx)
        executor.add_node(player)
        executor.add_node(probe)
        ticks: list[Clock] = []
        probe.create_subscription(Clock, "/clock", ticks.append, QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        n = replay(player, bag, rate=1.0, spin=lambda: executor.spin_once(timeout_sec=0.001))
        assert n == 6  # the recorded /clock is not replayed
        spin_until(executor, lambda: False, 0.2)
        # a subscriber that comes after the replay still gets the latched trajectory
        late: list[JointTrajectory] = []
        probe.create_subscription(JointTrajectory, "/ff_planner/joint_trajectory", late.append, LATCHED_QOS)
        assert spin_until(executor, lambda: bool(late), 20) and late[0].joint_names == ["plan"]
        received = [t.clock.sec * 10**9 + t.clock.nanosec for t in ticks]
        assert all(b >= a for a, b in zip(received, received[1:], strict=False)), "/clock went back"
        assert 5 * 10**9 not in received
        stamps = sorted(set(received))
        span_s = (stamps[-1] - stamps[0]) * 1e-9
        assert span_s > 0.7, span_s
        # distinct bag times per bag second (rate 1): at least 50 Hz
        assert (len(stamps) - 1) / span_s >= 50.0, (len(stamps), span_s)
        player.destroy_node()
        probe.destroy_node()


def test_a_topic_of_a_type_the_bag_cannot_hold_is_reported_and_the_rest_recorded(tmp_path: Path) -> None:
    from nav_msgs.msg import Goals  # known to rclpy, not to rosbags' Jazzy typestore

    with ros_context(DOMAIN) as (ctx, executor):
        pub_node = Node("src2", context=ctx)
        rec_node = Node("rec2", context=ctx)
        executor.add_node(pub_node)
        executor.add_node(rec_node)
        goals = pub_node.create_publisher(Goals, "/goals", RELIABLE)
        estimates = pub_node.create_publisher(Odometry, "/target/odometry", RELIABLE)
        rec = Recorder(rec_node, {"/goals": "nav_msgs/msg/Goals", "/target/odometry": "nav_msgs/msg/Odometry"}, tmp_path / "bag")
        assert spin_until(executor, lambda: rec.matched() and estimates.get_subscription_count() >= 1, 10)
        assert any("/goals" in e and "typestore" in e for e in rec.errors), rec.errors
        goals.publish(Goals())
        estimates.publish(Odometry())
        assert spin_until(executor, lambda: rec.count == 1, 10)
        rec.close()
        pub_node.destroy_node()
        rec_node.destroy_node()
    assert [t for t, *_ in read_messages(tmp_path / "bag")] == ["/target/odometry"]
