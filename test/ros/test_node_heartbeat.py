"""The node reports on /diagnostics at 1 Hz, and a bad model is reported, not crashed."""

from __future__ import annotations

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy_helpers import ros_context, spin_until

from ff_planner.ros.node import FFPlannerNode


def _heartbeat(overrides: list[Parameter] | None = None, level: bytes | None = None) -> DiagnosticStatus:
    """The first heartbeat (of ``level``, if given: a failed configure is reported once the
    autostart has tried it)."""
    got: list[DiagnosticArray] = []

    def seen() -> bool:
        return any(level is None or s.level == level for d in got for s in d.status)

    with ros_context() as (ctx, executor):
        node = FFPlannerNode(context=ctx, parameter_overrides=overrides or [])
        probe = Node("probe", context=ctx)
        probe.create_subscription(DiagnosticArray, "/diagnostics", got.append, 10)
        executor.add_node(node)
        executor.add_node(probe)
        assert node.get_name() == "ff_planner"
        try:
            assert spin_until(executor, seen, timeout_s=20.0), "no /diagnostics heartbeat"
        finally:
            node.shutdown()
            node.destroy_node()
            probe.destroy_node()
    status = next(s for d in got for s in d.status if level is None or s.level == level)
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
    status = _heartbeat([Parameter("grasp_frame", value="no_such_frame")], level=DiagnosticStatus.ERROR)
    assert status.level == DiagnosticStatus.ERROR
    assert "no_such_frame" in status.message


@pytest.mark.slow
def test_the_heartbeat_beats_under_sim_time_with_the_clock_standing_still() -> None:
    """Under ``use_sim_time`` with no /clock (sim time stands at 0), the node still reports
    at 1 Hz once idle: a simulator that holds its clock until the planner says "idle" must
    not wait forever for a beat it missed (a ROS-time timer never fires here; measured: 0
    beats in 3.5 s before the heartbeat moved to the steady clock)."""
    import time

    from ff_planner.ros.convert import reports_idle

    got: list[tuple[float, DiagnosticArray]] = []
    with ros_context() as (ctx, executor):
        node = FFPlannerNode(context=ctx, parameter_overrides=[Parameter("use_sim_time", value=True)])
        probe = Node("probe", context=ctx)
        probe.create_subscription(DiagnosticArray, "/diagnostics", lambda m: got.append((time.monotonic(), m)), 10)
        executor.add_node(node)
        executor.add_node(probe)
        try:
            assert spin_until(executor, lambda: any(reports_idle(m) for _, m in got), timeout_s=120.0), "the node never said idle"
            idle_at = time.monotonic()
            spin_until(executor, lambda: False, timeout_s=3.5)
        finally:
            node.shutdown()
            node.destroy_node()
            probe.destroy_node()
    later = [m for t, m in got if t > idle_at]
    assert len(later) >= 2, f"{len(later)} heartbeats in the 3.5 s after idle"
    assert all(reports_idle(m) for m in later)
