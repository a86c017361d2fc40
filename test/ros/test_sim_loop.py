"""The closed loop over ROS 2 (issue #10, item 5): ``ff-planner-sim`` plays the plant and the
GNC, ``ff-planner-node`` plans in tracking mode from its measured state and noisy estimates,
to contact. Both are separate processes on the simulator's clock, as a user runs them.

The simulator runs at a tenth of real time, so a solve of a few wall seconds takes a few
tenths of a second of the loop's time (the closed-loop study's 0.3 s latency, about): what is
tested is the plumbing (topics, clock, measured state, joins, the latency allowance), with
bounds a working loop meets on any machine, not the study's statistics (``make sim-study``).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from ff_planner.paths import repo_root

pytestmark = pytest.mark.slow  # every test here: their shared fixture runs the closed loop (~90 s)

BIN = Path(sys.prefix) / "bin"
LEAD_S = 4.0


@pytest.fixture(scope="module")
def loop(tmp_path_factory: pytest.TempPathFactory) -> dict:
    out = tmp_path_factory.mktemp("sim_loop")
    env = dict(os.environ, ROS_DOMAIN_ID=str(20 + int(os.environ.get("ROS_DOMAIN_ID", "0")) % 10))
    node_args = {
        "use_sim_time": "true",
        "tracking_rate_hz": "2.0",
        "start_delay_s": f"{LEAD_S}",  # the sim's capture window opens LEAD_S after its first estimate
        # the staged loop's start is given: no window search (whose receding-start t_f guess
        # gave a 4.3 s approach here; its fast joints made a join land 2.7e-6 rad off in the
        # controller's 0.05 s-point spline, over this test's 1e-6 rad bound, in one fresh clone)
        "capture_window_s": "0.0",
        "latency_allowance_s": "0.3",
        "trajectory_include_effort": "true",  # the simulated arm is torque-driven: the planned torque is its feed-forward
    }
    node = subprocess.Popen(
        [str(BIN / "ff-planner-node"), "--ros-args", *[a for k, v in node_args.items() for a in ("-p", f"{k}:={v}")]],
        stdout=(out / "node.log").open("w"),
        stderr=subprocess.STDOUT,
        cwd=repo_root(),
        env=env,
    )
    # the staged loop: the scene reaches the scenario's start LEAD_S after the first estimate
    sim_args = {
        "output": str(out / "result.json"),
        "seed": "0",
        "real_time_factor": "0.1",
        "lead_s": f"{LEAD_S}",
        "random_phase": "false",
        "max_time_s": "60.0",
        # past contact in MuJoCo (issue #25): grip, a 5 s lock, the wheels; 20x faster than real time
        "engine": "mujoco",
        "through_capture": "true",
        "capture_lock_time_s": "5.0",
        "capture_real_time_factor": "20.0",
    }
    try:
        sim = subprocess.run(
            [str(BIN / "ff-planner-sim"), "--ros-args", *[a for k, v in sim_args.items() for a in ("-p", f"{k}:={v}")]],
            capture_output=True,
            text=True,
            timeout=900,
            cwd=repo_root(),
            env=env,
        )
    finally:
        node.send_signal(signal.SIGINT)
        try:
            node_rc = node.wait(timeout=120)
        except subprocess.TimeoutExpired:
            node.kill()
            node_rc = -9
    log = (out / "node.log").read_text()
    assert sim.returncode == 0, sim.stdout[-3000:] + sim.stderr[-3000:] + log[-3000:]
    assert node_rc == 0, log[-3000:]
    result = json.loads((out / "result.json").read_text())
    result["_node_log"] = log
    return result


def test_the_loop_reaches_contact_tracking(loop: dict) -> None:
    assert loop["schema"] == "ff_planner.sim/2"
    assert loop["contact"] is not None, loop["failure"]
    followed = [r for r in loop["replans"] if r["used"]]
    first_start = followed[0]["t_join_s"]
    assert first_start == pytest.approx(LEAD_S, abs=1e-6)  # the first plan starts in the capture window
    # tracking: re-plans joined the approach after it had started
    assert any(r["t_join_s"] > first_start + 1e-6 for r in followed), loop["replans"]
    # continuous joins, as the controller sampled them (cubic Hermite between 50 ms points): what
    # is left is that interpolant's own error on the rate (measured 0.3-1.3e-4 rad/s, depending
    # on the plan's curvature at the join), not a step between the plans
    for r in followed[1:]:
        assert r["join_jump_rad"] <= 1e-6 and r["join_jump_rad_s"] <= 2e-4, r
    # no trajectory started in the past: each arrived before its start (give or take the
    # simulator's clock period, 10 ms, and the transport)
    for r in loop["replans"]:
        assert r["t_received_s"] <= r["t_join_s"] + 0.05, r
    assert loop["contact"]["time_s"] == pytest.approx(followed[-1]["contact_time_s"], abs=1e-6)


def test_the_loop_captures_within_bounds(loop: dict) -> None:
    """Bounds a working loop meets (measured on the dev machine, 2026-12-16: 4-32 mm and
    6-30 mm/s over four runs, the spread from how many re-plans the machine's solve times
    let through); the loop with the schedule bug (re-plans propagating the arm at rest
    through a pending join) missed by 67 and 162 mm."""
    c = loop["contact"]
    assert c["position_error_m"] <= 0.05, c
    assert c["velocity_error_mps"] <= 0.05, c
    assert c["axis_error_deg"] <= 2.0, c


def test_the_planner_planned_from_the_measured_state(loop: dict) -> None:
    assert any(r["status"] == 0 for r in loop["planner_results"])
    assert "joining the trajectory ending at" in loop["_node_log"]
    assert "Traceback" not in loop["_node_log"]


def test_the_loop_goes_on_through_capture_and_publishes_the_stack(loop: dict) -> None:
    """Past contact (MuJoCo): the grip closes inside its 20 mm envelope (the S/C loop's contact is
    within 10 mm, test above), the locked stack turns under 0.05 deg/s (the pre-load from a 3 %
    spin error leaves ~3 N m s: 0.014 deg/s in the capture study), the wheels bring it to rest,
    and the stack went out on stack/odometry while it ran."""
    c, p = loop["capture"], loop["post_capture"]
    assert c is not None and c["success"], c
    assert p is not None and p["stack_rate_deg_s"] <= 0.05, p
    assert p["momentum_drift"] <= 1e-6
    a = p["attitude_control"]
    assert a is not None and a["time_s"] is not None, a  # ~3 N m s left: the wheels ran and stopped the stack
    assert p["stabilisation_time_s"] == pytest.approx(p["duration_s"] + a["time_s"])
    assert loop["stack_odometry_messages"] >= 50 * 5  # 50 Hz over the 5 s lock at least
