"""The ``~/plan_capture`` action, from an rclpy ActionClient in this process to
``ff-planner-node`` in its own: a verified trajectory with feedback, cancel, the newest goal
winning, refusals with reasons, a goal bringing its own chaser start state."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import rclpy
from action_msgs.msg import GoalStatus
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.action import ActionClient
from rclpy.context import Context
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node

from ff_planner.chaser_state import ChaserState, rewind
from ff_planner.model import load_chaser
from ff_planner.momentum import preload_base_velocity
from ff_planner.paths import config_dir
from ff_planner.ros.convert import chaser_state_messages, reports_idle
from ff_planner_msgs.action import PlanCapture
from ff_planner_msgs.msg import PlanResult

LEAD_S = 20.0
"""The node's start_delay_s: a plan starts this long after its estimate's stamp, s."""
SC_COM = (0.3149, 5.2615)
ARM_DEG = [-60.0, 45.0, 45.0, -30.0]


class Client:
    """ff-planner-node in a subprocess (its own ROS domain) and an ActionClient here."""

    def __init__(self) -> None:
        domain = str(70 + int(os.environ.get("ROS_DOMAIN_ID", "0")) % 10)
        params = {
            "chaser_state_source": "assumed",
            "start_delay_s": LEAD_S,
            "latency_allowance_s": 1.0,
            "learn_latency_allowance": False,
            "max_chaser_state_age_s": 5.0,  # a goal's chaser start is rewound 20 s (Python RK4) before it is sent
        }
        args = [a for k, v in params.items() for a in ("-p", f"{k}:={v}")]
        exe = Path(sys.prefix) / "bin" / "ff-planner-node"
        self.log = tempfile.TemporaryFile(mode="w+")  # a file, not a pipe: a full pipe would stall the node
        env = dict(os.environ, ROS_DOMAIN_ID=domain)
        self.proc = subprocess.Popen([str(exe), "--ros-args", *args], stdout=self.log, stderr=subprocess.STDOUT, text=True, env=env)
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=int(domain))
        self.node = Node("action_test_client", context=self.ctx)
        self.idle = threading.Event()
        self.node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: self.idle.set() if reports_idle(m) else None, 10)
        self.action = ActionClient(self.node, PlanCapture, "/ff_planner/plan_capture")
        self.executor = MultiThreadedExecutor(num_threads=2, context=self.ctx)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def now(self) -> float:
        return self.node.get_clock().now().nanoseconds * 1e-9

    def goal(self, request_id: str, spin_deg_s: float = -5.0, **fields: Any) -> PlanCapture.Goal:
        """The paper's S/C target as estimated now, reaching the paper's pose LEAD_S later."""
        o = Odometry()
        o.header.frame_id, o.child_frame_id = "inertial", "target"
        o.header.stamp = self.node.get_clock().now().to_msg()
        o.pose.pose.position.x, o.pose.pose.position.y = SC_COM
        yaw = -math.radians(spin_deg_s) * LEAD_S
        o.pose.pose.orientation.z, o.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
        o.twist.twist.angular.z = math.radians(spin_deg_s)
        goal = PlanCapture.Goal(request_id=request_id, target=o)
        for name, value in fields.items():
            setattr(goal, name, value)
        return goal

    def send(self, goal: PlanCapture.Goal, feedback: list | None = None) -> Any:
        """Send ``goal``; returns the accepted goal handle."""
        future = self.action.send_goal_async(goal, feedback_callback=(feedback.append if feedback is not None else None))
        assert wait(future.done, 30), "the goal was not answered"
        handle = future.result()
        assert handle.accepted
        return handle

    def close(self) -> None:
        self.executor.shutdown()
        self.ctx.try_shutdown()
        self.proc.terminate()
        try:
            self.proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            self.proc.kill()


def wait(done: Callable[[], bool], timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if done():
            return True
        time.sleep(0.01)
    return done()


def result_of(handle: Any, timeout_s: float = 180) -> Any:
    future = handle.get_result_async()
    assert wait(future.done, timeout_s), "no result"
    return future.result()


@pytest.fixture(scope="module")
def c() -> Iterator[Client]:
    client = Client()
    try:
        ok = client.action.wait_for_server(timeout_sec=60) and wait(client.idle.is_set, 180)
        assert ok, "the node's action server did not come up"
        yield client
    finally:
        client.close()
        client.log.seek(0)
        out = client.log.read()
        assert "Traceback" not in out, out


@pytest.mark.slow
def test_a_goal_gets_a_verified_trajectory_with_feedback(c: Client) -> None:
    feedback: list = []
    sent = c.now()
    handle = c.send(c.goal("g1"), feedback)
    response = result_of(handle)
    r = response.result
    assert response.status == GoalStatus.STATUS_SUCCEEDED, r.status_text
    assert r.status == PlanResult.STATUS_SOLVED
    stages = [f.feedback.stage for f in feedback]
    assert stages[0] == "queued"
    for stage in ("prechecks", "step 1", "step 2", "verifying"):
        assert stage in stages, stages
    step2 = [f.feedback for f in feedback if f.feedback.stage == "step 2" and f.feedback.iteration > 0]
    assert step2 and all(math.isfinite(f.objective) for f in step2)
    assert all(b.iteration > a.iteration for a, b in zip(step2, step2[1:], strict=False))
    # the verified plan: the re-simulated grasp error within the default tolerances (2 mm, 2 mm/s)
    assert r.final_position_error_m < 2e-3 and r.final_velocity_error_mps < 2e-3
    assert 0.1 < r.final_time_s < 60 and r.solve_time_s > 0
    t = r.joint_trajectory
    assert len(t.joint_names) == 4 and len(t.points) > 10
    assert all(len(p.effort) == 0 for p in t.points)  # trajectory_include_effort defaults to false
    stamp = t.header.stamp.sec + 1e-9 * t.header.stamp.nanosec
    assert stamp == pytest.approx(sent + LEAD_S, abs=0.5)  # the estimate's stamp + start_delay_s
    end = t.points[-1].time_from_start
    assert end.sec + 1e-9 * end.nanosec == pytest.approx(r.final_time_s, abs=1e-6)
    np.testing.assert_allclose(np.degrees(t.points[0].positions), ARM_DEG, atol=1e-6)  # the assumed start
    assert len(r.base_trajectory.points) > 10 and len(r.momentum.l_b) > 10
    assert r.momentum.request_id == "g1"


@pytest.mark.slow
def test_a_cancelled_goal_ends_canceled(c: Client) -> None:
    feedback: list = []
    handle = c.send(c.goal("to_cancel", spin_deg_s=-5.2), feedback)
    assert wait(lambda: any(f.feedback.stage.startswith("step") and f.feedback.iteration > 0 for f in feedback), 120)
    asked = time.monotonic()
    cancel = handle.cancel_goal_async()
    assert wait(cancel.done, 10)
    assert len(cancel.result().goals_canceling) == 1
    response = result_of(handle, 30)
    took = time.monotonic() - asked
    print(f"cancel -> CANCELED in {took:.3f} s")  # the bound (1 s) is measured in make bench
    assert response.status == GoalStatus.STATUS_CANCELED, response.result.status_text
    assert response.result.status == PlanResult.STATUS_CANCELLED
    assert "cancelled" in response.result.status_text
    assert len(response.result.joint_trajectory.points) == 0
    # the node goes on: the next goal plans
    assert result_of(c.send(c.goal("after_cancel"))).status == GoalStatus.STATUS_SUCCEEDED


@pytest.mark.slow
def test_the_newest_goal_wins(c: Client) -> None:
    first_feedback: list = []
    first = c.send(c.goal("older", spin_deg_s=-4.8), first_feedback)
    assert wait(lambda: any(f.feedback.stage.startswith("step") for f in first_feedback), 120)
    second = c.send(c.goal("newer"))
    older = result_of(first)
    assert older.status == GoalStatus.STATUS_ABORTED
    assert older.result.status == PlanResult.STATUS_SUPERSEDED, older.result.status_text
    assert "newer goal" in older.result.status_text
    assert result_of(second).status == GoalStatus.STATUS_SUCCEEDED


@pytest.mark.parametrize(
    ("fields", "reason"),
    [
        ({"request_id": ""}, "request_id is empty"),
        ({"tf_min_s": 30.0, "tf_max_s": 10.0}, "tf_min_s"),
        ({"tf_min_s": float("nan")}, "finite"),
        ({"override_weights": True, "kappa": [-1.0, 0.0, 0.0]}, "kappa[0] must be in [0, 1e+06]"),
        ({"target_mass": -5.0}, "target_mass"),
        ({"target_mass": 1e-4}, "target_mass must be in [0.001, 1e+07] kg"),  # the request's bounds, at the door
    ],
)
def test_a_bad_goal_is_aborted_with_the_reason(c: Client, fields: dict, reason: str) -> None:
    goal = c.goal("bad")
    for name, value in fields.items():
        setattr(goal, name, value)
    response = result_of(c.send(goal), 30)
    assert response.status == GoalStatus.STATUS_ABORTED
    assert response.result.status == PlanResult.STATUS_REFUSED
    assert reason in response.result.status_text


@pytest.mark.slow
def test_a_goal_brings_its_own_chaser_start_and_bounds(c: Client) -> None:
    chaser = load_chaser(config_dir() / "urdf" / "chaser_planar.urdf", "planar", "grasp_tool")
    arm = np.radians(ARM_DEG)
    q = chaser.configuration(arm)
    L_t = np.array([0.0, 0.0, 579.28 * math.radians(-5.0)])
    # the measured chaser as it is now: the one at the paper's start (arm at rest, pre-loaded)
    # when the plan starts, LEAD_S later, rewound to now
    now = c.now()
    at_start = ChaserState(now + LEAD_S, q, preload_base_velocity(chaser, q, L_t))
    js, base = chaser_state_messages(chaser, rewind(chaser, at_start, LEAD_S), "inertial")
    goal = c.goal("own_chaser", chaser_joints=js, chaser_base=base, tf_min_s=3.0, tf_max_s=12.0)
    response = result_of(c.send(goal))
    r = response.result
    assert response.status == GoalStatus.STATUS_SUCCEEDED, r.status_text
    assert 3.0 <= r.final_time_s <= 12.0
    np.testing.assert_allclose(r.joint_trajectory.points[0].positions, arm, atol=1e-9)
    # a stale chaser state is refused, naming it
    js.header.stamp.sec -= 60
    base.header.stamp.sec -= 60
    stale = result_of(c.send(c.goal("stale_chaser", chaser_joints=js, chaser_base=base)), 30)
    assert stale.result.status == PlanResult.STATUS_REFUSED
    assert "chaser_joints" in stale.result.status_text and "max_chaser_state_age_s" in stale.result.status_text
