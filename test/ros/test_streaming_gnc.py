"""A GNC client that behaves like a real one (issue #22, item 5): ``ff-planner-node`` with its
DEFAULT parameters (only ``output_dir``), in its own process as a user runs it, and the
streaming client of ``ff_planner.sim.streaming_gnc`` sending its CURRENT estimates of the
paper's S/C target at a seeded random phase (no start_delay_s staging). What comes back is
checked against the truth: (i) every trajectory starts in the future on arrival, at most
80 s after it; (ii) the base's start is on the true chaser (2 mm, 0.05 deg) and the grasp frame
at contact on the true grasp point (2 mm); (iii) the node's plan file replays independently
onto the true grasp point (2 mm, 2 mm/s).

A node that plans for "now + latency" whatever the target's phase (the policy before the
capture windows of issue #22) fails here: its plans start where the grasp point is out of
reach, or come late. The same client against such a node staged by hand (``tools/demo_gnc.py
--staged``: start_delay_s set so that it plans at the paper's instant) passes the checks at
0.00 mm.

The seed is ``FF_PLANNER_GNC_SEED`` if set (to reproduce a run), else fixed per test; the node
is ``FF_PLANNER_GNC_NODE`` if set (an executable: another checkout's node, an installed one),
else ``ff-planner-node`` next to this Python.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from ff_planner.paths import repo_root
from ff_planner.sim.gnc_session import Session, run_session
from ff_planner.sim.gnc_truth import random_phase

BUDGET_S = 120.0
"""The client's budget per run (from its start, the node's NLP build included), s."""
MAX_LATENCY_S = 10.0
"""The first trajectory at most this long after the first estimate sent once the node is idle, s."""
WANT = 3
NODE = Path(os.environ.get("FF_PLANNER_GNC_NODE") or Path(sys.prefix) / "bin" / "ff-planner-node")


def _domain(offset: int) -> int:
    """A domain of this module's own (225-232: see test/conftest.py), apart from the session's."""
    return 225 + (int(os.environ.get("ROS_DOMAIN_ID", "0")) + offset) % 8


def _seed(default: int) -> int:
    return int(os.environ.get("FF_PLANNER_GNC_SEED", default))


def _run(mode: str, tmp_path: Path, seed: int, want: int, offset: int) -> Session:
    session = run_session(
        mode,
        phase_s=random_phase(seed),
        output_dir=tmp_path / "out",
        node_exe=NODE,
        domain_id=_domain(offset),
        want=want,
        timeout_s=BUDGET_S,
        node_cwd=repo_root(),
    )
    print(session.summary())
    assert session.node_returncode == 0, session.node_log[-3000:]
    assert "Traceback" not in session.node_log, session.node_log[-3000:]
    return session


@pytest.mark.parametrize("mode", ["stream", "per_second"])
@pytest.mark.slow
def test_streamed_estimates_get_checked_trajectories(mode: str, tmp_path: Path) -> None:
    """10 Hz (or one a second) current estimates, stamped now: the first trajectory within
    10 s of the first estimate sent once the node is idle, at least 3 of them, (i) for all,
    (ii) and (iii) for the last."""
    s = _run(mode, tmp_path, _seed(22 if mode == "stream" else 23), WANT, 0 if mode == "stream" else 2)
    fails = s.failures(want=WANT, max_latency_s=MAX_LATENCY_S)
    assert not fails, "\n".join(fails) + "\n" + s.summary() + "\nthe node's log ends:\n" + s.node_log[-2000:]


@pytest.mark.slow
def test_the_action_with_the_current_estimate_gets_a_checked_trajectory(tmp_path: Path) -> None:
    """wait_for_server, then a goal at once with the current estimate (the chaser from the
    measured topics): its result's trajectories meet (i) and (ii)."""
    s = _run("action", tmp_path, _seed(0), 1, 4)  # D = 45.9 s from the client's start (the node's start-up included)
    assert s.checks, s.summary() + "\nthe node's log ends:\n" + s.node_log[-2000:]
    fails = s.checks[0].failures(replay=False)
    assert not fails, "\n".join(fails) + "\n" + s.summary()


def test_the_checks_see_a_trajectory_off_the_truth() -> None:
    """The checks are not vacuous: a base trajectory on the true chaser passes (ii)'s base
    check at 0 mm, one 3 mm off or 0.1 deg turned fails it, and an arm left at rest is not on
    the grasp point at contact; a start in the past fails (i). No planner: messages built here."""
    import math

    import rclpy
    from builtin_interfaces.msg import Duration
    from geometry_msgs.msg import Quaternion, Transform, Vector3
    from rclpy.context import Context
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint, MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

    from ff_planner.ros.convert import to_time
    from ff_planner.sim.streaming_gnc import Received, StreamingGnc, paper_truth

    truth = paper_truth(random_phase(5))
    ctx = Context()
    rclpy.init(context=ctx, domain_id=_domain(6))
    try:
        gnc = StreamingGnc(truth, context=ctx)
        assert gnc.t0_s is not None
        start, tf = 5.0, 4.0

        def point(t: float, dx: float = 0.0, dyaw: float = 0.0) -> MultiDOFJointTrajectoryPoint:
            s = truth.chaser_at(t)
            yaw = math.atan2(s.q[3], s.q[2]) + dyaw
            tr = Transform(translation=Vector3(x=float(s.q[0]) + dx, y=float(s.q[1]), z=0.0),
                           rotation=Quaternion(z=math.sin(yaw / 2), w=math.cos(yaw / 2)))
            return MultiDOFJointTrajectoryPoint(transforms=[tr], time_from_start=Duration(sec=int(t - start)))

        def received(arrival: float, dx: float = 0.0, dyaw: float = 0.0) -> Received:
            rest = truth.chaser_at(start + tf).q[truth.chaser.nq_base:].tolist()
            joint = JointTrajectory(points=[JointTrajectoryPoint(positions=rest, time_from_start=Duration(sec=0)),
                                            JointTrajectoryPoint(positions=rest, time_from_start=Duration(sec=int(tf)))])
            base = MultiDOFJointTrajectory(points=[point(start, dx, dyaw), point(start + tf)])
            joint.header.stamp = base.header.stamp = to_time(gnc.t0_s + start)
            return Received(gnc.t0_s + start, arrival, "topic", joint, base)

        good = gnc.check(received(1.0), replay=False)
        assert good.base_position_error_m < 1e-9 and good.base_yaw_error_deg < 1e-9 and 0 < good.lead_s <= 80
        assert [f[:4] for f in good.failures(replay=False)] == ["(ii)"] and good.grasp_error_m > 0.01  # the arm at rest misses
        assert any("mm off the true chaser" in f for f in gnc.check(received(1.0, dx=0.003), replay=False).failures(replay=False))
        assert any("yaw" in f for f in gnc.check(received(1.0, dyaw=math.radians(0.1)), replay=False).failures(replay=False))
        assert any(f.startswith("(i)") for f in gnc.check(received(start + 0.5), replay=False).failures(replay=False))
        gnc.destroy_node()
    finally:
        ctx.try_shutdown()
