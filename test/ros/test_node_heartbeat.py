"""The node reports on /diagnostics at 1 Hz, and a bad model is reported, not crashed."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy_helpers import ros_context, spin_until

from ff_planner.ros.node import FFPlannerNode


def _heartbeat(overrides: list[Parameter] | None = None) -> DiagnosticStatus:
    got: list[DiagnosticArray] = []
    with ros_context() as (ctx, executor):
        node = FFPlannerNode(context=ctx, parameter_overrides=overrides or [])
        probe = Node("probe", context=ctx)
        probe.create_subscription(DiagnosticArray, "/diagnostics", got.append, 10)
        executor.add_node(node)
        executor.add_node(probe)
        assert node.get_name() == "ff_planner"
        try:
            assert spin_until(executor, lambda: bool(got), timeout_s=10.0), "no /diagnostics heartbeat"
        finally:
            node.shutdown()
            node.destroy_node()
            probe.destroy_node()
    (status,) = got[0].status
    assert status.name == "ff_planner: planning"
    return status


def test_heartbeat_reports_the_worker_state() -> None:
    status = _heartbeat()
    assert status.level == DiagnosticStatus.OK
    values = {kv.key: kv.value for kv in status.values}
    assert values["state"] in ("unconfigured", "configuring", "building the NLPs", "inactive", "idle")
    assert values["lifecycle"] in ("unconfigured", "configuring", "inactive", "activating", "active")
    assert values["queued"] == "0"


def test_bad_model_is_reported_not_crashed() -> None:
    status = _heartbeat([Parameter("grasp_frame", value="no_such_frame")])
    assert status.level == DiagnosticStatus.ERROR
    assert "no_such_frame" in status.message
