"""Readiness (issue #22, item 4): ``wait_for_server()`` returning means a goal is accepted.
A goal that comes while the node configures waits for it and is planned once active; one
the node cannot plan (not active, no transition under way; configure failed) is accepted and
answered with the reason, never rejected without one. Inputs that come before the node is
active are dropped, counted per topic, and the heartbeat says so at WARN."""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
from rclpy.action import ActionClient
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy_helpers import paper_sc_odometry, ros_context, spin_until
from sensor_msgs.msg import JointState

from ff_planner.chaser_state import ChaserState
from ff_planner.model import load_chaser
from ff_planner.online.live import LivePlanner
from ff_planner.paths import config_dir
from ff_planner.ros.convert import chaser_state_messages
from ff_planner.ros.node import RESULT_QOS, FFPlannerNode
from ff_planner_msgs.action import PlanCapture
from ff_planner_msgs.msg import PlanRequest, PlanResult

LEAD_S = 20.0
DOMAIN = 30 + int(os.environ.get("ROS_DOMAIN_ID", "0")) % 10
"""A domain of its own (conftest: 30s readiness): goals go to this test's node only."""
OVERRIDES = {"chaser_state_source": "assumed", "start_delay_s": LEAD_S, "learn_latency_allowance": False}


@dataclass
class Rig:
    ctx: Context
    executor: SingleThreadedExecutor
    node: FFPlannerNode
    probe: Node
    client: ActionClient
    diagnostics: list[DiagnosticArray]
    results: list[PlanResult]

    def spin(self, done: Callable[[], bool], timeout_s: float = 30.0) -> bool:
        return spin_until(self.executor, done, timeout_s)

    def goal(self, request_id: str) -> PlanCapture.Goal:
        return PlanCapture.Goal(request_id=request_id, target=paper_sc_odometry(self.probe.get_clock().now().to_msg(), LEAD_S))

    def send(self, goal: PlanCapture.Goal, feedback: list | None = None) -> Any:
        """Send ``goal``; the goal handle (accepted or not)."""
        sent = self.client.send_goal_async(goal, feedback_callback=feedback.append if feedback is not None else None)
        assert self.spin(sent.done, 10), "the goal was not answered"
        return sent.result()

    def result(self, handle: Any, timeout_s: float = 120.0) -> Any:
        future = handle.get_result_async()
        assert self.spin(future.done, timeout_s), "no result"
        return future.result()

    def heartbeats(self) -> list[DiagnosticStatus]:
        return [s for d in self.diagnostics for s in d.status if any(kv.key == "lifecycle" for kv in s.values)]


@contextmanager
def _rig(overrides: dict[str, Any], gate: threading.Event | None = None) -> Iterator[Rig]:
    """The node (``overrides``) and a probe with an action client on one executor; ``gate``
    is opened before the node is shut down (a failed test must not leave configure held)."""
    with ros_context(DOMAIN) as (ctx, executor):
        node = FFPlannerNode(context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])
        probe = Node("readiness_probe", context=ctx)
        diagnostics: list[DiagnosticArray] = []
        results: list[PlanResult] = []
        probe.create_subscription(DiagnosticArray, "/diagnostics", diagnostics.append, 100)
        probe.create_subscription(PlanResult, "/ff_planner/plan_result", results.append, RESULT_QOS)
        client = ActionClient(probe, PlanCapture, "/ff_planner/plan_capture")
        executor.add_node(node)
        executor.add_node(probe)
        try:
            yield Rig(ctx, executor, node, probe, client, diagnostics, results)
        finally:
            if gate is not None:
                gate.set()
            node.shutdown()
            client.destroy()
            node.destroy_node()
            probe.destroy_node()


@pytest.fixture
def gate(monkeypatch: pytest.MonkeyPatch) -> Iterator[threading.Event]:
    """Configure waits (before it builds the NLPs) until the event is set: a configure as
    slow as the test needs."""
    release = threading.Event()
    build = LivePlanner.ensure_service

    def gated(self: LivePlanner, cfg: Any, **kwargs: Any) -> Any:
        assert release.wait(60), "the test never let configure go on"
        return build(self, cfg, **kwargs)

    monkeypatch.setattr(LivePlanner, "ensure_service", gated)
    try:
        yield release
    finally:
        release.set()


@pytest.mark.slow
def test_a_goal_sent_once_the_server_is_up_is_accepted_and_planned() -> None:
    """Autostart: configure really loads the chaser and the NLPs (seconds); a goal sent as
    soon as wait_for_server() returns waits for it, then is planned."""
    with _rig(OVERRIDES) as rig:
        assert rig.client.wait_for_server(timeout_sec=10)
        before = rig.node.lifecycle_state()
        began = time.monotonic()
        feedback: list = []
        handle = rig.send(rig.goal("early"), feedback)
        assert before != "active" and not rig.node._active, "the node was ready before the goal: nothing tested"
        assert handle.accepted, "a goal sent once wait_for_server() returned was rejected"
        response = rig.result(handle)
        r = response.result
        print(f"accepted while {before}; answered {r.status_text!r} after {time.monotonic() - began:.1f} s")
        assert response.status == GoalStatus.STATUS_SUCCEEDED, r.status_text
        assert r.status == PlanResult.STATUS_SOLVED and len(r.joint_trajectory.points) > 10
        assert feedback and feedback[0].feedback.stage == "queued"


@pytest.mark.slow
def test_a_goal_to_a_node_that_is_not_active_is_answered_with_the_reason() -> None:
    """autostart false, never activated: the goal is accepted, then ABORTED with REFUSED and
    the lifecycle state; the same once configured (inactive), with no transition under way."""
    with _rig({**OVERRIDES, "autostart": False}) as rig:
        assert rig.client.wait_for_server(timeout_sec=10)
        for state in ("unconfigured", "inactive"):
            if state == "inactive":
                assert rig.node.trigger_configure() == TransitionCallbackReturn.SUCCESS
                assert rig.node.lifecycle_state() == "inactive"
            handle = rig.send(rig.goal(f"to_{state}"))
            assert handle.accepted, f"a goal to an {state} node was rejected (without a reason)"
            response = rig.result(handle, 10)
            assert response.status == GoalStatus.STATUS_ABORTED
            assert response.result.status == PlanResult.STATUS_REFUSED
            assert response.result.status_text == f"the node is not active (lifecycle state: {state})"


def test_a_goal_waiting_for_a_failed_configure_is_answered_with_its_reason() -> None:
    with _rig({**OVERRIDES, "tf_min_s": 50.0, "tf_max_s": 10.0}) as rig:
        assert rig.client.wait_for_server(timeout_sec=10)
        handle = rig.send(rig.goal("doomed"))
        assert handle.accepted
        response = rig.result(handle, 30)
        assert response.status == GoalStatus.STATUS_ABORTED
        assert response.result.status == PlanResult.STATUS_REFUSED
        assert "configure failed: tf_min_s (50.0) must be < tf_max_s (10.0)" in response.result.status_text


@pytest.mark.parametrize("autostart", [True, False], ids=["autostart", "manual_configure"])
@pytest.mark.slow
def test_inputs_before_active_are_counted_and_the_heartbeat_warns(gate: threading.Event, autostart: bool) -> None:
    """Estimates, joint states and a PlanRequest while configure runs (held by ``gate``):
    dropped, counted per topic in a WARN heartbeat; the request answered REFUSED; goals wait
    (the newest winning, cancel working); once active the heartbeat is back to normal."""
    with _rig({**OVERRIDES, "autostart": autostart}, gate) as rig:
        node, probe = rig.node, rig.probe
        transitions = None
        if not autostart:  # a lifecycle manager's configure + activate, the executor still spinning

            def manager() -> None:
                if node.trigger_configure() == TransitionCallbackReturn.SUCCESS:
                    node.trigger_activate()

            transitions = threading.Thread(target=manager, daemon=True)
            transitions.start()
        qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
        estimates = probe.create_publisher(Odometry, "/target/odometry", qos)
        joints = probe.create_publisher(JointState, "/joint_states", qos)
        requests = probe.create_publisher(PlanRequest, "/ff_planner/plan_request", qos)
        assert rig.spin(lambda: min(p.get_subscription_count() for p in (estimates, joints, requests)) >= 1, 10)
        assert node.lifecycle_state() == "configuring"
        # goals wait for configure: the newer replaces the older, a cancel ends the newest
        assert rig.client.wait_for_server(timeout_sec=10)
        older, newer = rig.send(rig.goal("older")), rig.send(rig.goal("newer"))
        assert older.accepted and newer.accepted
        superseded = rig.result(older, 10)
        assert superseded.status == GoalStatus.STATUS_ABORTED and superseded.result.status == PlanResult.STATUS_SUPERSEDED
        cancel = newer.cancel_goal_async()
        assert rig.spin(cancel.done, 5)
        asked = time.monotonic()
        cancelled = rig.result(newer, 5)
        assert cancelled.status == GoalStatus.STATUS_CANCELED and time.monotonic() - asked < 1.0
        # inputs: dropped and counted; the request still gets its one PlanResult
        requests.publish(PlanRequest(request_id="early", target=paper_sc_odometry(probe.get_clock().now().to_msg(), LEAD_S)))
        sent = {"target/odometry": 0, "joint_states": 0}

        def stream() -> bool:
            estimates.publish(paper_sc_odometry(probe.get_clock().now().to_msg(), LEAD_S))
            joints.publish(JointState(name=["j1"], position=[0.0], velocity=[0.0]))
            sent["target/odometry"] += 1
            sent["joint_states"] += 1
            return False

        def warned() -> DiagnosticStatus | None:
            beats = [s for s in rig.heartbeats() if "dropped before active: " in s.message and "kept for when active: joint_states" in s.message]
            return beats[-1] if beats else None

        assert rig.spin(lambda: stream() or warned() is not None, 10), [s.message for s in rig.heartbeats()]
        beat = warned()
        assert beat is not None and beat.level == DiagnosticStatus.WARN
        assert beat.message.startswith("configuring; dropped before active: ") or beat.message.startswith("building the NLPs; dropped"), beat.message
        values = {kv.key: kv.value for kv in beat.values}
        assert 1 <= int(values["dropped target/odometry"]) <= sent["target/odometry"]
        # the chaser's state is kept (a goal queued meanwhile starts from it), and said so
        assert 1 <= int(values["kept joint_states"]) <= sent["joint_states"] and "dropped joint_states" not in values
        assert values["dropped plan_request"] == "1" and values["lifecycle"] == "configuring"
        assert f"target/odometry {values['dropped target/odometry']}" in beat.message
        assert rig.spin(lambda: any(r.request_id == "early" for r in rig.results), 5)
        (early,) = [r for r in rig.results if r.request_id == "early"]
        assert early.status == PlanResult.STATUS_REFUSED
        assert early.status_text == "the node is not active yet (lifecycle state: configuring)"
        # once active, as before: no more warning for what came before
        gate.set()
        assert rig.spin(lambda: node.lifecycle_state() == "active", 60)
        if transitions is not None:
            transitions.join(10)
        n = len(rig.heartbeats())
        assert rig.spin(lambda: len(rig.heartbeats()) > n + 1, 5)
        after = rig.heartbeats()[-1]
        assert "dropped" not in after.message and after.level == DiagnosticStatus.OK, after.message
        assert len([r for r in rig.results if r.request_id == "early"]) == 1


@pytest.mark.slow
def test_a_goal_with_its_own_chaser_start_is_checked_once_the_model_is_loaded(gate: threading.Event) -> None:
    """Its chaser start needs the model, which configure has not loaded when the goal comes:
    checked when the worker takes it (a stale one refused, naming it). The target estimate's age
    bound is widened: on a loaded machine the NLPs took 8 s to load and the goal's estimate,
    checked first, had gone stale instead (2.5 s against 2 s)."""
    chaser = load_chaser(config_dir() / "urdf" / "chaser_planar.urdf", "planar", "grasp_tool")
    with _rig({**OVERRIDES, "max_estimate_age_s": 60.0}, gate) as rig:
        assert rig.client.wait_for_server(timeout_sec=10)
        q = chaser.configuration(np.radians([-60.0, 45.0, 45.0, -30.0]))
        stale = ChaserState(rig.probe.get_clock().now().nanoseconds * 1e-9 - 60.0, q, np.zeros(chaser.model.nv))
        js, base = chaser_state_messages(chaser, stale, "inertial")
        goal = rig.goal("own_chaser")
        goal.chaser_joints, goal.chaser_base = js, base
        handle = rig.send(goal)
        assert handle.accepted and rig.node.lifecycle_state() == "configuring"
        gate.set()
        response = rig.result(handle, 60)
        assert response.status == GoalStatus.STATUS_ABORTED
        assert response.result.status == PlanResult.STATUS_REFUSED
        text = response.result.status_text
        assert "plan_capture: chaser_joints / chaser_base: " in text and "max_chaser_state_age_s" in text, text
