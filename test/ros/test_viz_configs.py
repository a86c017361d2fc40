"""config/ff_planner.rviz and config/ff_planner.foxglove.json name what the node publishes:
topics that exist with the QoS they need, marker namespaces the node uses, message fields
that exist. (Neither GUI runs here: the files are checked against the node's interface.)"""

from __future__ import annotations

import json
import re

import yaml
from rclpy.qos import DurabilityPolicy
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from ff_planner.paths import config_dir
from ff_planner.ros.convert import MARKER_NS
from ff_planner.ros.node import LATCHED_QOS
from ff_planner_msgs.msg import MomentumDiagnostics, PlanResult

PUBLISHED = {
    "/ff_planner/markers",
    "/ff_planner/momentum",
    "/ff_planner/joint_trajectory",
    "/ff_planner/plan_result",
    "/diagnostics",
    "/target/odometry",  # the inputs, shown too
    "/chaser/odometry",
}


def test_rviz_config_shows_the_latched_markers_in_the_inertial_frame() -> None:
    cfg = yaml.safe_load((config_dir() / "ff_planner.rviz").read_text())
    manager = cfg["Visualization Manager"]
    assert manager["Global Options"]["Fixed Frame"] == "inertial"
    displays = {d["Class"]: d for d in manager["Displays"] if d["Class"] != "rviz_default_plugins/Odometry"}
    markers = displays["rviz_default_plugins/MarkerArray"]
    assert markers["Topic"]["Value"] == "/ff_planner/markers"
    assert LATCHED_QOS.durability == DurabilityPolicy.TRANSIENT_LOCAL and markers["Topic"]["Durability Policy"] == "Transient Local"
    assert set(markers["Namespaces"]) == {MARKER_NS, f"{MARKER_NS}/arm"}
    topics = {d["Topic"]["Value"] for d in manager["Displays"] if "Topic" in d}
    assert topics <= PUBLISHED, topics - PUBLISHED


def test_foxglove_layout_names_topics_and_fields_that_exist() -> None:
    layout = json.loads((config_dir() / "ff_planner.foxglove.json").read_text())
    panels = layout["configById"]
    leaves = set(re.findall(r'"([A-Za-z0-9]+![A-Za-z0-9]+)"', json.dumps(layout["layout"])))
    assert leaves == set(panels), "every panel is placed, every placed panel is configured"
    types = {"/ff_planner/momentum": MomentumDiagnostics, "/ff_planner/joint_trajectory": JointTrajectory, "/ff_planner/plan_result": PlanResult}
    for key, panel in panels.items():
        for path in panel.get("paths", []):
            topic, _, fields = path["value"].partition(".")
            assert topic in PUBLISHED, (key, topic)
            first = re.match(r"[a-z_]+", fields).group(0)
            assert first in types[topic].get_fields_and_field_types(), (key, path["value"])
            if topic == "/ff_planner/joint_trajectory":
                assert "positions" in JointTrajectoryPoint.get_fields_and_field_types()
        for field in ("topicPath", "topicToRender"):
            if field in panel:
                assert panel[field] in PUBLISHED, (key, panel[field])
        for topic in panel.get("topics", {}):
            assert topic in PUBLISHED, (key, topic)
