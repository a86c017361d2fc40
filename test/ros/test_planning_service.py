"""ff-planner-node in-process with real rclpy: estimate -> trajectory, refusals, parameters,
concurrency, request/result pairing. One node (NLPs built once) serves the module."""

from __future__ import annotations

import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from planning_harness import BAD, LEAD_S, Harness, _check_markers, _result_for
from rcl_interfaces.srv import GetParameters

from ff_planner.ros.params import SPECS, defaults
from ff_planner_msgs.msg import PlanResult


@pytest.mark.slow
def test_defaults_equal_the_params_file(h: Harness) -> None:
    d = defaults()
    for spec in SPECS:
        value = h.node.get_parameter(spec.name).value
        expected = h.overrides.get(spec.name, d[spec.name])
        assert (list(value) if isinstance(value, list | tuple | np.ndarray) else value) == expected, spec.name
    assert d["chaser_state_source"] == "measured"  # the default: plan from the measured chaser


def test_estimate_gives_a_valid_trajectory(h: Harness) -> None:
    n_before = len(h.trajectories)
    h.estimates.publish(h.odometry())
    assert h.wait(lambda: len(h.trajectories) > n_before, 120), "no trajectory for a good estimate"
    traj = h.trajectories[-1]
    assert traj.joint_names == ["joint_1", "joint_2", "joint_3", "joint_4"]
    t = np.array([p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in traj.points])
    # one point every trajectory_point_period_s (0.05 s) at most, from 0 to t_f
    assert t[0] == 0.0 and np.all(np.diff(t) > 0) and np.max(np.diff(t)) <= 0.05 + 1e-9
    assert t[-1] >= 1.0  # t_f >= tf_min_s
    for p in traj.points:
        for field in (p.positions, p.velocities, p.accelerations):
            assert len(field) == 4 and np.all(np.isfinite(field))
        assert len(p.effort) == 0  # trajectory_include_effort is false by default
    # not in the past when published: the plan starts LEAD_S after its estimate
    now = h.node.get_clock().now().nanoseconds * 1e-9
    assert traj.header.stamp.sec + 1e-9 * traj.header.stamp.nanosec > now
    # the plan ends at contact moving with the target: non-zero final joint rates
    assert np.linalg.norm(traj.points[-1].velocities) > 1e-3
    assert h.wait(lambda: bool(h.momenta) and bool(h.markers), 10)
    assert h.momenta[-1].eq6_satisfied and h.momenta[-1].l_b_final_ratio <= 0.05
    _check_markers(h.markers[-1])


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_request_is_refused_with_a_reason(h: Harness, case: str) -> None:
    edit, reason = BAD[case]
    odom = h.odometry()
    edit(odom)
    n_traj = len(h.trajectories)
    h.requests.publish(h.request(f"bad-{case}", odom))
    result = _result_for(h, f"bad-{case}", 30)
    assert result.status == PlanResult.STATUS_REFUSED
    assert reason in result.status_text
    assert len(h.trajectories) == n_traj


@pytest.mark.parametrize("case", ["wrong_frame", "non_unit_quaternion", "stale"])
def test_bad_estimate_is_refused_on_diagnostics(h: Harness, case: str) -> None:
    edit, reason = BAD[case]
    odom = h.odometry()
    edit(odom)
    n_traj = len(h.trajectories)
    n_diag = len(h.diagnostics)
    h.estimates.publish(odom)

    def refused() -> bool:
        return any(
            s.level == DiagnosticStatus.WARN and "refused" in s.message and reason in s.message for d in h.diagnostics[n_diag:] for s in d.status
        )

    assert h.wait(refused, 10)
    time.sleep(0.5)
    assert len(h.trajectories) == n_traj


def test_request_with_bad_fields_and_then_a_good_one(h: Harness) -> None:
    bad = h.request("bad-inertia")
    bad.target_inertia = [1.0, 0, 0, 0, 1.0, 0, 0, 0, 5.0]
    h.requests.publish(bad)
    h.requests.publish(h.request("good-after-bad"))
    assert (r := _result_for(h, "bad-inertia")).status == PlanResult.STATUS_REFUSED, r.status_text
    good = _result_for(h, "good-after-bad")
    assert good.status == PlanResult.STATUS_SOLVED, good.status_text
    assert good.final_position_error_m <= 0.03 and good.final_velocity_error_mps <= 0.01


def test_slightly_off_quaternion_is_normalised(h: Harness) -> None:
    odom = h.odometry()
    o = odom.pose.pose.orientation
    o.z, o.w = 1.0004 * o.z, 1.0004 * o.w
    h.requests.publish(h.request("normalised", odom))
    assert (r := _result_for(h, "normalised")).status == PlanResult.STATUS_SOLVED, r.status_text


@pytest.mark.slow
def test_parameter_refusals_and_acceptance(h: Harness) -> None:
    refused = {
        "tf_min_s": 80.0,  # not < tf_max_s
        "collocation_method": "radau",
        "target.inertia": [1.0, 0, 0, 0, 1.0, 0, 0, 0, 5.0],
        "kappa": [-1.0, 0.02, 0.001],
        "kappa1": -1.0,  # a deprecated name is checked as its new one
        "robot_description_path": "/tmp/other.urdf",
        "grasp_frame": "no_such_frame",
    }
    for name, value in refused.items():
        (res,) = h.set_params(**{name: value})
        assert not res.successful, name
        assert res.reason, name
    assert h.node.get_parameter("tf_min_s").value == 1.0
    # accepted, and in force on the next plan (the unconstrained optimum is t_f = 3.77 s)
    (res,) = h.set_params(tf_max_s=3.3)
    assert res.successful, res.reason
    try:
        h.requests.publish(h.request("short-tf"))
        result = _result_for(h, "short-tf")
        assert result.status == PlanResult.STATUS_SOLVED, result.status_text
        assert result.final_time_s == pytest.approx(3.3, abs=1e-6)
    finally:
        (res,) = h.set_params(tf_max_s=defaults()["tf_max_s"])
        assert res.successful


def test_parameter_service_answers_during_a_solve(h: Harness) -> None:
    n = len(h.results)
    h.requests.publish(h.request("long-one"))
    assert h.wait(lambda: h.node._state == "planning", 30)
    assert h.get_client.wait_for_service(timeout_sec=5)
    future = h.get_client.call_async(GetParameters.Request(names=["tf_min_s"]))
    assert h.wait(future.done, 5)
    answered_while_planning = h.node._state == "planning" and len(h.results) == n
    assert future.result().values[0].double_value == 1.0
    _result_for(h, "long-one")
    assert answered_while_planning, "the parameter service waited for the solve"


@pytest.mark.slow
def test_burst_of_100_requests_each_answered_once_in_order(h: Harness) -> None:
    ids = [f"burst-{k:03d}" for k in range(100)]
    good = {ids[0], ids[50], ids[99]}
    n = len(h.results)
    for rid in ids:
        odom = h.odometry()
        if rid not in good:
            odom.header.stamp.sec -= 60  # stale: refused, cheaply, but still answered
        h.requests.publish(h.request(rid, odom))
    assert h.wait(lambda: sum(r.request_id.startswith("burst-") for r in h.results[n:]) >= 100, 240)
    time.sleep(0.5)
    got = [r for r in h.results[n:] if r.request_id.startswith("burst-")]
    assert [r.request_id for r in got] == ids
    for r in got:
        expected = PlanResult.STATUS_SOLVED if r.request_id in good else PlanResult.STATUS_REFUSED
        assert r.status == expected, (r.request_id, r.status_text)


def test_solver_time_limit_gives_timeout(h: Harness) -> None:
    """A plan that ran out of time says so, and does not teach the latency allowance (only
    solved plans do: issue #22's allowance ran away on failed searches); a solved one does."""
    (res,) = h.set_params(solver_time_limit_s=0.1)
    assert res.successful
    recorded = h.node._latency.recent_s
    try:
        h.requests.publish(h.request("too-slow"))
        result = _result_for(h, "too-slow")
        assert result.status == PlanResult.STATUS_TIMEOUT, result.status_text
        assert h.node._latency.recent_s == recorded
    finally:
        h.set_params(solver_time_limit_s=60.0)
    h.requests.publish(h.request("in-time"))
    assert (r := _result_for(h, "in-time")).status == PlanResult.STATUS_SOLVED, r.status_text
    assert len(h.node._latency.recent_s) == min(5, len(recorded) + 1) and h.node._latency.recent_s != recorded


@pytest.mark.slow
def test_structural_change_rebuilds_the_nlp_once(h: Harness) -> None:
    """A structural change is rebuilt at once, while the node is idle, not on the next plan's
    latency path (which took 15 s in a fresh clone whose NLP cache had evicted the 24-node
    entry); the plans after it rebuild nothing."""
    lead = 90.0
    assert h.wait(h.node.idle, 120)
    assert all(r.successful for r in h.set_params(nodes=24, start_delay_s=lead))
    try:
        # with no request sent, the worker builds the 24-node NLP and is idle again
        rebuilt = lambda: h.node.service is not None and h.node.service.settings.nodes == 24 and h.node.idle()  # noqa: E731
        assert h.wait(rebuilt, 180), "the structural change was not rebuilt while idle"
        assert any(k.nodes == 24 and k.objective == "bolza" for k in h.node.service.planner.built)
        h.requests.publish(h.request("nodes-24", h.odometry(lead_s=lead)))
        first = _result_for(h, "nodes-24", 180)
        assert first.status == PlanResult.STATUS_SOLVED, first.status_text
        service = h.node.service
        assert service is not None and service.settings.nodes == 24
        nlps = dict(service.planner._nlps)
        assert {k.nodes for k in nlps if k.objective == "bolza"} == {24}  # the 30-node NLP was dropped
        h.requests.publish(h.request("nodes-24-again", h.odometry(lead_s=lead)))
        assert (r := _result_for(h, "nodes-24-again")).status == PlanResult.STATUS_SOLVED, r.status_text
        # not rebuilt for an unchanged structure
        assert h.node.service is service and service.planner._nlps.keys() == nlps.keys()
        assert all(service.planner._nlps[k] is v for k, v in nlps.items())
    finally:
        h.set_params(nodes=30, start_delay_s=LEAD_S)


@pytest.mark.slow
def test_newer_estimate_supersedes_one_not_yet_started(h: Harness) -> None:
    assert h.wait(h.node.idle, 120)
    (res,) = h.set_params(min_replan_period_s=3600.0)  # estimates now wait in the mailbox
    assert res.successful
    n0 = len(h.results)
    try:
        h.estimates.publish(h.odometry())
        # it waits behind the period if an estimate was planned before; in a fresh node it is
        # planned now. "Held" is decided with the worker idle: an estimate seen waiting a moment
        # before the worker takes it is not held (that race failed this test once the worker
        # rebuilt the NLPs of the test before it while idle)
        held = lambda: h.node.queue.estimate_waiting and h.node.idle()  # noqa: E731
        planned = lambda: any(r.request_id == "" for r in h.results[n0:])  # noqa: E731
        assert h.wait(lambda: held() or planned(), 120), "first estimate neither held nor planned"
        if not held():
            assert h.wait(h.node.idle, 60)
            h.estimates.publish(h.odometry())
            assert h.wait(held, 10), "estimate not held by the replan period"
        n0 = len(h.results)
        h.estimates.publish(h.odometry())  # replaces the waiting one, which had not started
        assert h.wait(lambda: any(r.status == PlanResult.STATUS_SUPERSEDED for r in h.results[n0:]), 10)
        superseded = [r for r in h.results[n0:] if r.status == PlanResult.STATUS_SUPERSEDED]
        assert len(superseded) == 1
        assert superseded[0].request_id == "" and "newer estimate" in superseded[0].status_text
        assert h.node.queue.estimate_waiting  # the newer one still waits
    finally:
        h.set_params(min_replan_period_s=5.0)
    # the newer estimate is then planned as usual
    assert h.wait(lambda: any(r.request_id == "" and r.status == PlanResult.STATUS_SOLVED for r in h.results[n0:]), 120)
    assert h.wait(h.node.idle, 60)
