"""``ff-planner-node``: the ff_planner ROS 2 node (foundation preview).

This is the foundation's node: it declares the model parameters, loads the chaser (numeric
Pinocchio model and symbolic CasADi functions, built once at start-up) and publishes a 1 Hz
``/diagnostics`` heartbeat named ``ff_planner: planning`` that says planning is not
available yet. It subscribes to nothing and publishes no trajectory: the planning service is
issue #4, on top of the planner of issue #3.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from ff_planner.errors import FFPlannerError
from ff_planner.model import load_chaser
from ff_planner.paths import config_dir

__all__ = ["FFPlannerNode", "main"]


class FFPlannerNode(Node):
    """Node ``ff_planner``: loads the chaser model and reports its state on /diagnostics."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__("ff_planner", **kwargs)
        self.declare_parameter(
            "robot_description_path",
            str(config_dir() / "urdf" / "chaser_planar.urdf"),
            ParameterDescriptor(description="chaser URDF file", read_only=True),
        )
        self.declare_parameter(
            "root_joint",
            "planar",
            ParameterDescriptor(
                description="root joint of the free-floating base: planar or free_flyer",
                read_only=True,
            ),
        )
        self.declare_parameter(
            "grasp_frame", "grasp_tool", ParameterDescriptor(description="chaser frame that grasps")
        )
        self.declare_parameter(
            "inertial_frame",
            "inertial",
            ParameterDescriptor(description="frame id of the inertial planning frame"),
        )
        urdf = self.get_parameter("robot_description_path").value
        root = self.get_parameter("root_joint").value
        grasp = self.get_parameter("grasp_frame").value
        self._level = DiagnosticStatus.WARN
        try:
            self.chaser = load_chaser(urdf, root, grasp)
            self._message = "model loaded; planning not available yet (preview node)"
        except FFPlannerError as exc:
            self.chaser = None
            self._level = DiagnosticStatus.ERROR
            self._message = f"model not loaded: {exc}"
            self.get_logger().error(self._message)
        self._diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_timer(1.0, self._heartbeat)
        self.get_logger().info(f"ff_planner preview node: {self._message}")

    def _heartbeat(self) -> None:
        status = DiagnosticStatus(
            level=self._level,
            name="ff_planner: planning",
            message=self._message,
            hardware_id="ff_planner",
        )
        if self.chaser is not None:
            status.values = [
                KeyValue(key="urdf", value=str(self.chaser.urdf_path)),
                KeyValue(key="root_joint", value=self.chaser.root_joint),
                KeyValue(key="arm_joints", value=",".join(self.chaser.arm_joint_names)),
            ]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics.publish(msg)


def main(argv: Sequence[str] | None = None) -> int:
    rclpy.init(args=list(argv) if argv is not None else sys.argv)
    node = FFPlannerNode()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
