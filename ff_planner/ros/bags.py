"""Record and replay ROS 2 bags (MCAP) with the rosbags library, through rclpy.

* ``replay``: publishes a bag's messages as recorded (CDR bytes, unchanged) on their topics,
  paced by their bag timestamps, with ``/clock`` at bag time (at ``clock_rate_hz``, 100 Hz by
  default, between the messages too), so that a node with ``use_sim_time`` sees the recorded
  stream as it happened. Topics recorded from transient-local publishers (the node's latched
  outputs) are offered transient local again, so a late subscriber still gets them.
* ``Recorder``: subscribes to topics as raw CDR and writes each message to a rosbag2 (sqlite3
  storage) as it arrives, with the message definitions (ff_planner_msgs included); its QoS
  is adapted to the publishers it finds, as rosbag2's recorder does (best effort when one of
  them is, transient local when all are).
* ``write_estimates``: writes a list of ``nav_msgs/Odometry`` (rosbags message objects) as a
  bag; ``tools/make_test_bag.py`` uses it for the bundled GNC estimate stream.
"""

from __future__ import annotations

import importlib
import queue
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore
from rosgraph_msgs.msg import Clock

from ff_planner.paths import msg_dir

__all__ = ["typestore", "write_estimates", "read_messages", "replay", "Recorder", "adapted_qos", "DEFAULT_RECORD_TOPICS"]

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


TRANSIENT_LOCAL_TOPICS = frozenset(
    {"/ff_planner/joint_trajectory", "/ff_planner/base_trajectory", "/ff_planner/momentum", "/ff_planner/markers"}
)
"""The node's latched outputs: replayed transient local even from a bag without QoS metadata."""
CLOCK_RATE_HZ = 100.0


def _offered_transient_local(conn: Any) -> bool:
    """The recording says the topic's publishers were transient local (its connection's
    ``offered_qos_profiles``)."""
    profiles = getattr(getattr(conn, "ext", None), "offered_qos_profiles", ()) or ()
    return any(getattr(q, "durability", None) == QosDurability.TRANSIENT_LOCAL for q in profiles)


def replay(
    node: Node,
    path: Path,
    *,
    rate: float = 1.0,
    clock: bool = True,
    clock_rate_hz: float = CLOCK_RATE_HZ,
    spin: Callable[[], None] | None = None,
) -> int:
    """Publish the bag's messages from ``node`` at their recorded pace; returns the count.

    ``/clock`` (with ``clock``) is published at bag time, with each message and at
    ``clock_rate_hz`` of wall time in between; a ``/clock`` recorded in the bag is then not
    replayed. ``spin``, if given, is called while waiting (e.g. to spin an executor in a test).
    """
    messages = read_messages(path)
    if clock:
        # the replay's own /clock is bag time; a recorded /clock (another session's sim time)
        # would contradict it
        messages = [m for m in messages if m[0] != "/clock"]
    if not messages:
        return 0
    latched = set(TRANSIENT_LOCAL_TOPICS)
    with Reader(path) as r:
        latched |= {c.topic for c in r.connections if _offered_transient_local(c)}
    pubs = {}
    for topic, msgtype, _, _ in messages:
        if topic not in pubs:
            durability = DurabilityPolicy.TRANSIENT_LOCAL if topic in latched else DurabilityPolicy.VOLATILE
            qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE, durability=durability)
            pubs[topic] = node.create_publisher(get_message(msgtype), topic, qos)
    clock_pub = node.create_publisher(Clock, "/clock", 10) if clock else None
    t_bag0 = messages[0][2]

    def tick(t_bag_ns: int) -> None:
        if clock_pub is not None:
            c = Clock()
            c.clock.sec, c.clock.nanosec = divmod(int(t_bag_ns), 1_000_000_000)
            clock_pub.publish(c)

    def wait_until(due: float, t_wall0: float | None) -> None:
        """Sleep (or spin) until wall time ``due``, ticking /clock at ``clock_rate_hz``."""
        period = 1.0 / clock_rate_hz
        next_tick = time.monotonic()
        while (now := time.monotonic()) < due:
            if t_wall0 is not None and now >= next_tick:
                tick(t_bag0 + int((now - t_wall0) * rate * 1e9))
                next_tick = now + period
            if spin is not None:
                spin()
            else:
                time.sleep(min(0.005, max(0.0, due - time.monotonic())))

    if clock_pub is not None:
        # Start the subscribers' sim clock before the first message: otherwise a node may see
        # the first estimate while its clock still reads 0 (and refuse it as from the future).
        tick(t_bag0)
        wait_until(time.monotonic() + 0.5, None)
        tick(t_bag0)
    t_wall0 = time.monotonic()
    for topic, _, stamp, raw in messages:
        wait_until(t_wall0 + (stamp - t_bag0) * 1e-9 / rate, t_wall0 if clock_pub is not None else None)
        tick(stamp)
        pubs[topic].publish(raw)
    return len(messages)


def adapted_qos(publishers: Sequence[Any], depth: int = 100) -> QoSProfile:
    """The subscription QoS that matches every publisher found (``TopicEndpointInfo``s), as
    rosbag2's recorder chooses it: best effort if any publisher is best effort (a reliable
    subscription would not match it), else reliable; transient local if every publisher is
    (their last message is then received even if published before the recorder started),
    else volatile."""
    profiles = [info.qos_profile for info in publishers]
    best_effort = any(q.reliability == ReliabilityPolicy.BEST_EFFORT for q in profiles)
    latched = bool(profiles) and all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in profiles)
    return QoSProfile(
        depth=depth,
        history=HistoryPolicy.KEEP_LAST,
        reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched and not best_effort else DurabilityPolicy.VOLATILE,
    )


def _bag_qos(qos: QoSProfile) -> Qos:
    """The QoS as rosbags stores it in a connection's ``offered_qos_profiles`` (rmw's
    numbering, which rclpy's policies share)."""
    never = QosTime(sec=2147483647, nsec=4294967295)
    return Qos(
        history=QosHistory.KEEP_LAST,
        depth=qos.depth,
        reliability=QosReliability(int(qos.reliability)),
        durability=QosDurability(int(qos.durability)),
        deadline=never,
        lifespan=never,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=never,
        avoid_ros_namespace_conventions=False,
    )


class Recorder:
    """Records ``topics`` (raw CDR) from ``node`` into the rosbag2 ``path`` as they arrive.

    - **Written as it goes.** Storage is sqlite3 (rosbag2's crash-safe default). Each message
      is written and committed before its callback returns (``synchronous = OFF``: it is then
      in the operating system's hands), so a crash of this process loses nothing already
      received. ``close()`` writes ``metadata.yaml``; after a crash the bag's ``.db3`` file
      still reads with rosbags' ``Reader`` (``read_messages(path / (path.name + ".db3"))``).
      sqlite3 objects belong to the thread that made them, so one writer thread owns the bag
      and the callbacks (from any executor thread) hand it their messages.
    - **QoS adapted to the publishers** (``adapted_qos``): a topic is subscribed once a
      publisher of it is seen (checked every 0.5 s), matching best-effort and latched
      publishers alike.
    - Timestamps are the node's clock at reception (sim time under ``use_sim_time``).
    """

    def __init__(self, node: Node, topics: dict[str, str], path: Path) -> None:
        """``topics`` maps topic names to ROS types (``pkg/msg/Type``); ``path`` must not exist."""
        self.node = node
        self.topics = dict(topics)
        self.path = Path(path)
        self.count = 0
        self.qos: dict[str, QoSProfile] = {}
        """The QoS each topic was subscribed with."""
        self.errors: list[str] = []
        """What could not be recorded (a topic whose type the bag's typestore lacks, ...)."""
        self._queue: queue.Queue[tuple[Any, ...] | None] = queue.Queue()
        self._subscribed: set[str] = set()
        self._types = set(typestore().fielddefs)
        self._subscriptions: list[Any] = []
        self._closed = False
        opened = threading.Event()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._write_loop, args=(opened,), name="ff_planner_recorder", daemon=True)
        self._thread.start()
        opened.wait(timeout=30)
        if self._error is not None:
            raise self._error
        self._timer = node.create_timer(0.5, self._subscribe_found)
        self._subscribe_found()

    # -- the writer thread (owns the bag) -------------------------------------------------------
    def _write_loop(self, opened: threading.Event) -> None:
        try:
            writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.SQLITE3)
            writer.open()
        except BaseException as exc:  # noqa: BLE001 - handed to the constructor
            self._error = exc
            opened.set()
            return
        db = getattr(writer.storage, "conn", None)
        """rosbags' sqlite3 connection: committed after each message (rosbags has no flush)."""
        if db is not None:
            db.execute("PRAGMA synchronous = OFF")
        store = typestore()
        connections: dict[str, Any] = {}
        opened.set()
        while (item := self._queue.get()) is not None:
            kind, topic, payload, done = item
            try:
                if kind == "connect":
                    msgtype, qos = payload
                    connections[topic] = writer.add_connection(topic, msgtype, typestore=store, offered_qos_profiles=[_bag_qos(qos)])
                elif topic in connections:
                    stamp, raw = payload
                    writer.write(connections[topic], stamp, raw)
                    self.count += 1
                if db is not None:
                    db.commit()
            except Exception as exc:  # noqa: BLE001 - one bad item (an unknown type, a full disk) is reported, the rest recorded
                self.errors.append(f"{topic}: {exc}")
            finally:
                done.set()
        writer.close()

    def _hand(self, kind: str, topic: str, payload: tuple[Any, ...]) -> None:
        """Give the writer one item and wait until it is committed."""
        if not self._thread.is_alive():
            return
        done = threading.Event()
        self._queue.put((kind, topic, payload, done))
        done.wait(timeout=10)

    # -- the node's side ----------------------------------------------------------------------------
    def _subscribe_found(self) -> None:
        for topic, msgtype in self.topics.items():
            if topic in self._subscribed or self._closed:
                continue
            publishers = self.node.get_publishers_info_by_topic(topic)
            if not publishers:
                continue
            qos = adapted_qos(publishers)
            self._subscribed.add(topic)
            if msgtype not in self._types:
                self.errors.append(f"{topic}: the type {msgtype} is not in the bag's typestore: not recorded")
                continue
            self._hand("connect", topic, (msgtype, qos))
            self.qos[topic] = qos
            self._subscriptions.append(self.node.create_subscription(get_message(msgtype), topic, self._callback(topic), qos, raw=True))

    def matched(self) -> bool:
        """Every recordable topic is subscribed and its subscription has met a publisher."""
        recordable = [t for t in self.topics if t not in self._subscribed or t in self.qos]
        return len(self._subscriptions) == len(recordable) and all(sub.get_publisher_count() > 0 for sub in self._subscriptions)

    def _callback(self, topic: str) -> Callable[[bytes], None]:
        def record(raw: bytes) -> None:
            if not self._closed:
                self._hand("write", topic, (self.node.get_clock().now().nanoseconds, bytes(raw)))

        return record

    def close(self) -> Path:
        """Stop recording and finish the bag (``metadata.yaml``); returns its path."""
        if not self._closed:
            self._closed = True
            self._timer.cancel()
            self.node.destroy_timer(self._timer)
            for sub in self._subscriptions:
                self.node.destroy_subscription(sub)
            self._queue.put(None)
            self._thread.join(timeout=30)
        return self.path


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
    "/ff_planner/markers": "visualization_msgs/msg/MarkerArray",
    "/target/odometry": "nav_msgs/msg/Odometry",
    "/joint_states": "sensor_msgs/msg/JointState",
    "/chaser/odometry": "nav_msgs/msg/Odometry",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "/clock": "rosgraph_msgs/msg/Clock",
}


def record_main(out: Path, *, duration_s: float, topics: dict[str, str] | None = None) -> int:
    """``ff-planner record``: record the node's inputs and outputs, /diagnostics and /clock
    for ``duration_s`` into a rosbag2 (sqlite3, written as it goes)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    rclpy.init()
    node = rclpy.create_node("ff_planner_record")
    rec = Recorder(node, topics or DEFAULT_RECORD_TOPICS, out)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    end = time.monotonic() + duration_s
    try:
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    finally:
        rec.close()
        print(f"recorded {rec.count} messages into {out}")
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
