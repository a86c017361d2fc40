"""Bag regression: replay the bundled noisy GNC estimate stream (with /clock) into the node
running on sim time, record its outputs with the shared Recorder, read them back with
rosbags and compare against stored expectations, with tolerances (not bytes)."""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
import yaml
from rclpy.context import Context
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from ff_planner.paths import repo_root
from ff_planner.ros.bags import Recorder, read_messages, replay, typestore
from ff_planner.ros.node import FFPlannerNode
from ff_planner_msgs.msg import PlanResult

pytestmark = pytest.mark.slow  # every test here: their shared fixture records and replays a bag (~28 s)

DATA = repo_root() / "test" / "data"
BAG = DATA / "gnc_sc_estimates"
EXPECTED = DATA / "gnc_sc_estimates.expected.yaml"
OUTPUTS = {
    "/ff_planner/plan_result": "ff_planner_msgs/msg/PlanResult",
    "/ff_planner/momentum": "ff_planner_msgs/msg/MomentumDiagnostics",
    "/ff_planner/joint_trajectory": "trajectory_msgs/msg/JointTrajectory",
}


def run_replay(bag: Path, out: Path, rate: float = 0.5) -> dict[str, list]:
    """Replay ``bag`` into a fresh node (use_sim_time), record its outputs into ``out``.

    At rate 0.5 the bag's clock runs at half the wall clock's, so the first plan (a few
    seconds of wall time) is ready well within the bag's 8 s lead (``tools/make_test_bag.py``):
    it starts 8 s of bag time after its estimate (``start_delay_s``; the latency allowance of
    1 s is shorter), deterministically, and is not late."""
    ctx = Context()
    # its own domain: a latched trajectory of another test's node, still in the graph, must
    # not reach the (transient-local) recorder
    rclpy.init(context=ctx, domain_id=40 + int(os.environ.get("ROS_DOMAIN_ID", "0")) % 10)
    # one estimate-triggered plan per 60 s of bag time: the first estimate only
    # the bag holds target estimates only: the node plans for the assumed chaser
    overrides = [
        Parameter("use_sim_time", value=True),
        Parameter("min_replan_period_s", value=60.0),
        Parameter("chaser_state_source", value="assumed"),
        Parameter("start_delay_s", value=8.0),
        Parameter("latency_allowance_s", value=1.0),
        Parameter("learn_latency_allowance", value=False),
        # the expectations are of plans at the estimate's stamp + 8 s (a fixed start): the
        # bag regression tests the replay, not the capture-window search (test/window/,
        # test_planning_service.py, test_streaming_gnc.py do)
        Parameter("capture_window_s", value=0.0),
    ]
    node = FFPlannerNode(context=ctx, parameter_overrides=overrides)
    player = Node("bag_player", context=ctx)
    recorder_node = Node("bag_recorder", context=ctx)
    recorder = Recorder(recorder_node, OUTPUTS, out)
    ex = MultiThreadedExecutor(num_threads=2, context=ctx)
    for n in (node, player, recorder_node):
        ex.add_node(n)
    spinner = threading.Thread(target=ex.spin, daemon=True)
    spinner.start()
    t_start = time.monotonic()
    try:
        deadline = time.monotonic() + 120
        while not node.idle() and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(1.0)  # discovery between the player and the node
        replay(player, bag, rate=rate)
        deadline = time.monotonic() + 120
        # a planned estimate, not only superseded ones, must have been answered
        while time.monotonic() < deadline and not (node.idle() and node.plans_done >= 1):
            time.sleep(0.1)
        time.sleep(1.0)
        print(f"replay: {time.monotonic() - t_start:.1f} s in all")
    finally:
        node.shutdown()
        ex.shutdown()
        ctx.try_shutdown()
    recorder.close()
    store = typestore()
    decoded: dict[str, list] = {t: [] for t in OUTPUTS}
    for topic, msgtype, _, raw in read_messages(out):
        decoded[topic].append(store.deserialize_cdr(raw, msgtype))
    return decoded


@pytest.fixture(scope="module")
def replayed(tmp_path_factory: pytest.TempPathFactory) -> dict[str, list]:
    return run_replay(BAG, tmp_path_factory.mktemp("bags") / "outputs")


def test_bag_replay_matches_expectations(replayed: dict[str, list]) -> None:
    exp = yaml.safe_load(EXPECTED.read_text())
    answers = replayed["/ff_planner/plan_result"]
    results = [r for r in answers if r.status != PlanResult.STATUS_SUPERSEDED]
    assert exp["min_plans"] <= len(results) <= exp["max_plans"]
    # estimates that a newer one replaced before they were planned are answered as such
    superseded = [r for r in answers if r.status == PlanResult.STATUS_SUPERSEDED]
    assert len(superseded) >= exp["min_superseded"]
    assert all(r.request_id == "" and "newer estimate" in r.status_text for r in superseded)
    first = results[0]
    assert first.status == 0, first.status_text
    assert first.final_time_s == pytest.approx(exp["t_f_s"], abs=exp["t_f_tol_s"])
    assert first.l_b_final_norm <= exp["l_b_final_norm_max"]
    assert first.final_position_error_m <= 0.002 and first.final_velocity_error_mps <= 0.002  # verification tolerances
    # the planned manoeuvre starts start_delay_s (8 s) after the estimate's (bag, sim) time
    traj = replayed["/ff_planner/joint_trajectory"][0]
    assert traj.header.stamp.sec == exp["first_stamp_sec"] and traj.header.stamp.nanosec == 0
    final = np.degrees(traj.points[-1].positions)
    np.testing.assert_allclose(final, exp["final_joint_positions_deg"], atol=exp["joint_tol_deg"])
    mom = replayed["/ff_planner/momentum"][0]
    assert mom.eq6_satisfied
    assert mom.l_t.z == pytest.approx(exp["l_t_z"], abs=exp["l_t_tol"])


def test_recorded_bag_round_trips(replayed: dict[str, list]) -> None:
    # every recorded output deserialises with the bag's typestore (ff_planner_msgs included)
    assert all(replayed[t] for t in OUTPUTS)
    for traj in replayed["/ff_planner/joint_trajectory"]:
        t = [p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in traj.points]
        assert np.all(np.diff(t) > 0)
