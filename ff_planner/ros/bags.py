"""Record and replay ROS 2 bags (MCAP) with the rosbags library, through rclpy.

* ``replay``: publishes a bag's messages as recorded (CDR bytes, unchanged) on their topics,
  paced by their bag timestamps, with ``/clock`` at bag time, so that a node with
  ``use_sim_time`` sees the recorded stream as it happened.
* ``Recorder``: subscribes to topics as raw CDR and writes them to an MCAP bag, with the
  message definitions (ff_planner_msgs included) registered in the bag's typestore.
* ``write_estimates``: writes a list of ``nav_msgs/Odometry`` (rosbags message objects) as a
  bag; ``tools/make_test_bag.py`` uses it for the bundled GNC estimate stream.
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore
from rosgraph_msgs.msg import Clock

from ff_planner.paths import msg_dir

__all__ = ["typestore", "write_estimates", "read_messages", "replay", "Recorder"]

ODOMETRY = "nav_msgs/msg/Odometry"


def get_message(msgtype: str) -> type:
    """The rclpy message class of a ROS type name ``pkg/msg/Type``."""
    pkg, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def typestore() -> Typestore:
    """ROS 2 Jazzy's types plus ff_planner_msgs (from msg_defs/, or the installed share/)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict[str, Any] = {}
    for path in sorted(msg_dir().glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"ff_planner_msgs/msg/{path.stem}"))
    store.register(types)
    return store


def write_estimates(path: Path, topic: str, messages: Iterable[tuple[int, Any]]) -> Path:
    """Write (timestamp_ns, Odometry) pairs to a new MCAP bag at ``path``."""
    store = typestore()
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection(topic, ODOMETRY, typestore=store)
        for stamp_ns, msg in messages:
            w.write(conn, stamp_ns, bytes(store.serialize_cdr(msg, ODOMETRY)))
    return path


def read_messages(path: Path, topics: Sequence[str] | None = None) -> list[tuple[str, str, int, bytes]]:
    """(topic, msgtype, timestamp_ns, CDR bytes) of a bag, in time order."""
    out = []
    with Reader(path) as r:
        conns = [c for c in r.connections if topics is None or c.topic in topics]
        for conn, stamp, raw in r.messages(connections=conns):
            out.append((conn.topic, conn.msgtype, stamp, bytes(raw)))
    return out


def replay(node: Node, path: Path, *, rate: float = 1.0, clock: bool = True, spin: Callable[[], None] | None = None) -> int:
    """Publish the bag's messages from ``node`` at their recorded pace; returns the count.

    ``spin``, if given, is called while waiting (e.g. to spin an executor in a test).
    """
    messages = read_messages(path)
    if not messages:
        return 0
    pubs = {}
    for topic, msgtype, _, _ in messages:
        if topic not in pubs:
            pubs[topic] = node.create_publisher(get_message(msgtype), topic, QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE))
    clock_pub = node.create_publisher(Clock, "/clock", 10) if clock else None
    t_bag0 = messages[0][2]
    if clock_pub is not None:
        # Start the subscribers' sim clock before the first message: otherwise a node may see
        # the first estimate while its clock still reads 0 (and refuse it as from the future).
        c = Clock()
        c.clock.sec, c.clock.nanosec = divmod(t_bag0, 1_000_000_000)
        clock_pub.publish(c)
        settle = time.monotonic() + 0.5
        while time.monotonic() < settle:
            if spin is not None:
                spin()
            else:
                time.sleep(0.01)
    t_wall0 = time.monotonic()
    for _, (topic, _, stamp, raw) in enumerate(messages):
        due = t_wall0 + (stamp - t_bag0) * 1e-9 / rate
        while time.monotonic() < due:
            if spin is not None:
                spin()
            else:
                time.sleep(min(0.01, max(0.0, due - time.monotonic())))
        if clock_pub is not None:
            c = Clock()
            c.clock.sec, c.clock.nanosec = divmod(stamp, 1_000_000_000)
            clock_pub.publish(c)
        pubs[topic].publish(raw)
    return len(messages)


class Recorder:
    """Records the given topics (raw CDR) from ``node`` into an MCAP bag on ``close()``."""

    def __init__(self, node: Node, topics: dict[str, str], qos: QoSProfile | None = None) -> None:
        """``topics`` maps topic names to ROS types (``pkg/msg/Type``)."""
        self.node = node
        self.topics = topics
        self.buffer: list[tuple[str, int, bytes]] = []
        qos = qos or QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        for topic, msgtype in topics.items():
            node.create_subscription(get_message(msgtype), topic, self._callback(topic), qos, raw=True)

    def _callback(self, topic: str) -> Callable[[bytes], None]:
        def record(raw: bytes) -> None:
            self.buffer.append((topic, self.node.get_clock().now().nanoseconds, bytes(raw)))

        return record

    def close(self, path: Path) -> Path:
        store = typestore()
        with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
            conns = {t: w.add_connection(t, m, typestore=store) for t, m in self.topics.items()}
            for topic, stamp, raw in self.buffer:
                w.write(conns[topic], stamp, raw)
        return path


def replay_main(bag: Path, *, rate: float, clock: bool) -> int:
    """``ff-planner replay``: publish a bag into a running graph (for use_sim_time nodes)."""
    import rclpy

    rclpy.init()
    node = rclpy.create_node("ff_planner_replay")
    try:
        time.sleep(1.0)  # let discovery match the subscribers before the first message
        n = replay(node, bag, rate=rate, clock=clock)
        print(f"replayed {n} messages from {bag}")
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


DEFAULT_RECORD_TOPICS = {
    "/ff_planner/plan_result": "ff_planner_msgs/msg/PlanResult",
    "/ff_planner/momentum": "ff_planner_msgs/msg/MomentumDiagnostics",
    "/ff_planner/joint_trajectory": "trajectory_msgs/msg/JointTrajectory",
    "/ff_planner/base_trajectory": "trajectory_msgs/msg/MultiDOFJointTrajectory",
    "/target/odometry": "nav_msgs/msg/Odometry",
}


def record_main(out: Path, *, duration_s: float, topics: dict[str, str] | None = None) -> int:
    """``ff-planner record``: record the node's outputs for ``duration_s`` into an MCAP bag."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    rclpy.init()
    node = rclpy.create_node("ff_planner_record")
    rec = Recorder(node, topics or DEFAULT_RECORD_TOPICS)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    end = time.monotonic() + duration_s
    try:
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    finally:
        rec.close(out)
        print(f"recorded {len(rec.buffer)} messages into {out}")
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
