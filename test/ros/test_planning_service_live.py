"""ff-planner-node in-process, as a live service: start delays, verification failures, warm
starts, re-plans of a published window, the measured chaser, the learnt allowance, late plans,
efforts. One node (NLPs built once) serves the module."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from planning_harness import LEAD_S, Harness, _publish_chaser, _result_for

from ff_planner_msgs.msg import PlanResult


@pytest.mark.slow
def test_start_delay_propagates_the_target_and_stamps_the_trajectory(h: Harness) -> None:
    try:
        # the estimate is 1.5 s before the usual pose: after the delay the target is where the
        # undelayed tests see it, so the plan must be the same manoeuvre
        h.requests.publish(h.request("undelayed-reference"))
        reference = _result_for(h, "undelayed-reference")
        assert reference.status == PlanResult.STATUS_SOLVED, (reference.status_text, reference.estimate_age_s)
        (res,) = h.set_params(start_delay_s=LEAD_S + 1.5)
        assert res.successful
        odom = h.odometry(lead_s=LEAD_S + 1.5)
        n = len(h.trajectories)
        h.requests.publish(h.request("delayed", odom))
        result = _result_for(h, "delayed")
        assert result.status == PlanResult.STATUS_SOLVED, result.status_text
        assert result.final_time_s == pytest.approx(reference.final_time_s, abs=0.05)
        assert h.wait(lambda: len(h.trajectories) > n, 10)
        stamp = h.trajectories[-1].header.stamp
        sent = odom.header.stamp
        assert (stamp.sec + 1e-9 * stamp.nanosec) - (sent.sec + 1e-9 * sent.nanosec) == pytest.approx(LEAD_S + 1.5, abs=1e-6)
    finally:
        h.set_params(start_delay_s=LEAD_S)


@pytest.mark.slow
def test_a_plan_that_fails_verification_is_answered_so_and_not_published(h: Harness) -> None:
    """The re-simulated grasp error of the paper case is about 1e-8 m: demanding 1e-12 m makes
    the same plan fail verification, answered STATUS_VERIFICATION_FAILED naming the check,
    and no trajectory goes out for it. max_refined_nodes at the collocation nodes answers it
    without the refinement rounds (45 and 60 nodes: two NLP builds, about 2 min here; the
    core's refinement is tested in test/test_service.py)."""
    nodes = h.node.get_parameter("nodes").value
    (res, res2) = h.set_params(**{"verification.grasp_position_m": 1e-12, "max_refined_nodes": nodes})
    assert res.successful and res2.successful, (res.reason, res2.reason)
    try:
        n, n_markers = len(h.trajectories), len(h.markers)
        h.requests.publish(h.request("too-strict"))
        result = _result_for(h, "too-strict", timeout_s=600)
        assert result.status == PlanResult.STATUS_VERIFICATION_FAILED, result.status_text
        assert "grasp position" in result.status_text
        assert len(h.trajectories) == n
        # the last plan's markers are cleared: DELETEALL and the status text
        from visualization_msgs.msg import Marker

        assert h.wait(lambda: len(h.markers) > n_markers, 10)
        clear, text = h.markers[-1].markers
        assert clear.action == Marker.DELETEALL and text.type == Marker.TEXT_VIEW_FACING
        assert text.text.startswith("verification_failed") and "grasp position" in text.text
    finally:
        (res, res2) = h.set_params(**{"verification.grasp_position_m": 0.002, "max_refined_nodes": 60})
        assert res.successful and res2.successful
    (res,) = h.set_params(**{"verification.grasp_position_m": 0.0})
    assert not res.successful and "verification.grasp_position_m" in res.reason


@pytest.mark.slow
def test_an_estimate_is_planned_warm_from_the_last_solved_plan(h: Harness) -> None:
    def warm_flags() -> list[str]:
        return [kv.value for d in h.diagnostics for s in d.status for kv in s.values if kv.key == "warm_started"]

    (res,) = h.set_params(min_replan_period_s=0.0)
    assert res.successful
    # an earlier test's window may still wait: an estimate would then re-plan it, and one
    # that is ~2 s from its start is answered late (measured in a fresh clone: 2.05 and 2.49 s
    # ahead, 28-32 warm iterations, stopped), which is the node's rule, not this test's case
    h.node.live.executing = None
    try:
        for spin_deg_s, warm in ((-5.0, None), (-5.1, "True")):
            n, k = len(h.trajectories), len(warm_flags())
            odom = h.odometry(spin_deg_s)
            h.estimates.publish(odom)
            assert h.wait(lambda n=n: len(h.trajectories) > n, 120), "no trajectory for a good estimate"
            assert h.wait(lambda k=k: len(warm_flags()) > k, 10)
            if warm is not None:  # the first may be warm from an earlier test's plan
                assert warm_flags()[-1] == warm
        (res,) = h.set_params(warm_start=False)
        assert res.successful
        n, k = len(h.trajectories), len(warm_flags())
        h.estimates.publish(h.odometry())
        assert h.wait(lambda: len(h.trajectories) > n, 120)
        assert h.wait(lambda: len(warm_flags()) > k, 10)
        assert warm_flags()[-1] == "False"
    finally:
        h.set_params(min_replan_period_s=5.0, warm_start=True)


@pytest.mark.slow
def test_later_estimates_replan_the_same_window(h: Harness) -> None:
    """Issue #22, streams: once a window's trajectory is published, a later estimate of the
    same target re-plans the same start (not a new search), warm from the published plan, and
    the new trajectory replaces it with the same stamp; a fresh search follows once capture
    windows are off (the check can fail: its start is then the estimate's own)."""

    def modes() -> list[str]:
        return [kv.value for d in h.diagnostics for s in d.status for kv in s.values if kv.key == "mode"]

    (res,) = h.set_params(min_replan_period_s=0.0)
    assert res.successful
    h.node.live.executing = None  # an earlier test's window may still wait
    try:
        n, k = len(h.trajectories), len(modes())
        odom = h.odometry()
        at_pose = odom.header.stamp.sec + 1e-9 * odom.header.stamp.nanosec + LEAD_S  # the target at the paper's pose then
        h.estimates.publish(odom)
        assert h.wait(lambda: len(h.trajectories) > n and len(modes()) > k, 120), "no trajectory for the first estimate"
        first = h.trajectories[-1]
        assert modes()[-1] == "window", modes()
        assert h.node.live.executing is not None
        start = h.node.live.executing.latest.start_s
        n, k = len(h.trajectories), len(modes())
        time.sleep(0.5)
        now = h.node.get_clock().now().nanoseconds * 1e-9
        h.estimates.publish(h.odometry(lead_s=at_pose - now))  # the same target, estimated later
        assert h.wait(lambda: len(h.trajectories) > n and len(modes()) > k, 120), "no trajectory for the later estimate"
        again = h.trajectories[-1]
        assert modes()[-1] == "same window", modes()
        stamp = lambda t: t.header.stamp.sec + 1e-9 * t.header.stamp.nanosec  # noqa: E731
        assert stamp(again) == pytest.approx(stamp(first), abs=1e-6) == pytest.approx(start, abs=1e-6)
        flags = [kv.value for d in h.diagnostics for s in d.status for kv in s.values if kv.key == "warm_started"]
        assert flags[-1] == "True"
        # the same geometry planned twice: the same trajectory, within what IPOPT's tolerance
        # leaves along the objective's flat directions between a cold and a warm solve
        # (measured up to 1.5e-3 rad in a fresh clone, against 1e-3 before)
        q1 = np.array([p.positions for p in first.points])
        q2 = np.array([p.positions for p in again.points])
        assert q1.shape == q2.shape and np.max(np.abs(q1 - q2)) < 5e-3
    finally:
        h.set_params(min_replan_period_s=5.0)
        h.node.live.executing = None  # the next tests plan fresh windows


@pytest.mark.slow
def test_the_measured_chaser_is_planned_from_and_refused_when_missing_stale_or_incomplete(h: Harness) -> None:
    # the estimate's own age is not under test here (the chaser state's is): the good request's
    # estimate is made before the chaser is rewound and published, which takes seconds of RK4 on
    # a loaded machine, so its age limit is widened (well inside LEAD_S) for this test only
    # the chaser state's age limit is widened to 3 s: the first message on a new publisher took
    # ~0.5 s to reach the node here (DDS matching), the 0.5 s default then refused a fresh state;
    # the stale state below is 5 s old
    age_limit = h.node.get_parameter("max_estimate_age_s").value
    chaser_age_limit = h.node.get_parameter("max_chaser_state_age_s").value
    assert all(r.successful for r in h.set_params(chaser_state_source="measured", max_estimate_age_s=15.0, max_chaser_state_age_s=3.0))
    try:
        # nothing received yet
        h.requests.publish(h.request("measured-none"))
        none = _result_for(h, "measured-none")
        assert none.status == PlanResult.STATUS_REFUSED and "no measured chaser state" in none.status_text, none.status_text
        # stale, then a joint missing
        start = h.node.get_clock().now().nanoseconds * 1e-9 + LEAD_S
        _publish_chaser(h, start, age_s=5.0)
        assert h.wait(lambda: h.node._chaser_odometry is not None, 5)
        h.requests.publish(h.request("measured-stale"))
        stale = _result_for(h, "measured-stale")
        assert stale.status == PlanResult.STATUS_REFUSED and "stale" in stale.status_text, stale.status_text
        _publish_chaser(h, start, drop_joint=True)
        time.sleep(0.3)
        h.requests.publish(h.request("measured-partial"))
        partial = _result_for(h, "measured-partial")
        assert partial.status == PlanResult.STATUS_REFUSED and "joint_1" in partial.status_text, partial.status_text
        # fresh and complete: planned from it. The manoeuvre starts LEAD_S after the estimate's
        # stamp (start_delay_s); the chaser, measured 0.2 s after the estimate, is propagated
        # there, where it is the paper's: the trajectory starts at the measured joints (held at
        # rest) and the plan conserves the measured momentum
        before, n_mom = len(h.trajectories), len(h.momenta)
        estimate = h.odometry()
        start = estimate.header.stamp.sec + 1e-9 * estimate.header.stamp.nanosec + LEAD_S
        time.sleep(0.2)
        q_arm = _publish_chaser(h, start)
        assert h.wait(lambda: h.node._joint_states is not None and list(h.node._joint_states.name) == h.node.chaser.arm_joint_names, 5)
        h.requests.publish(h.request("measured-good", estimate))
        good = _result_for(h, "measured-good")
        assert good.status == PlanResult.STATUS_SOLVED, good.status_text
        assert h.wait(lambda: len(h.trajectories) > before and len(h.momenta) > n_mom, 10)
        traj = h.trajectories[-1]
        np.testing.assert_allclose(traj.points[0].positions, q_arm, atol=1e-9)
        np.testing.assert_allclose(traj.points[0].velocities, 0.0, atol=1e-9)

        def secs(stamp) -> float:
            return stamp.sec + 1e-9 * stamp.nanosec

        assert secs(traj.header.stamp) == pytest.approx(start, abs=1e-6)  # float seconds round the ns
        # the measured momentum is the paper's pre-load: L = -L_t, so the base ends near rest
        m = h.momenta[-1]
        L = np.array([m.l_b[0].z + m.l_bm[0].z + m.l_p[0].z])
        assert L[0] == pytest.approx(-579.28 * math.radians(-5.0), rel=1e-6)
    finally:
        assert all(
            r.successful for r in h.set_params(chaser_state_source="assumed", max_estimate_age_s=age_limit, max_chaser_state_age_s=chaser_age_limit)
        )


@pytest.mark.slow
def test_a_stretched_approach_teaches_the_latency_allowance_nothing(h: Harness) -> None:
    """The measured chaser and the target reach the paper's start geometry 30 s from now; a
    window of 12 s ends among the starts that would wait for that pass, so the answer is a
    stretched approach from within it (a long manoeuvre planned far ahead of its start):
    solved and published, and its duration is not recorded (the allowance is for the near
    plans; ff_planner.window.WindowScreen.stretch_starts)."""
    age_limit = h.node.get_parameter("max_estimate_age_s").value
    chaser_age_limit = h.node.get_parameter("max_chaser_state_age_s").value  # widened: see the measured-chaser test
    assert all(
        r.successful
        for r in h.set_params(
            chaser_state_source="measured", max_estimate_age_s=15.0, max_chaser_state_age_s=3.0, start_delay_s=0.0, capture_window_s=12.0
        )
    )
    recorded = list(h.node._latency.recent_s)
    try:
        n = len(h.trajectories)
        lead = 30.0
        odom = h.odometry(lead_s=lead)
        _publish_chaser(h, odom.header.stamp.sec + odom.header.stamp.nanosec * 1e-9 + lead)
        assert h.wait(lambda: h.node._chaser_odometry is not None, 5)
        time.sleep(0.3)
        h.requests.publish(h.request("stretched", odom))
        result = _result_for(h, "stretched")
        assert result.status == PlanResult.STATUS_SOLVED, result.status_text
        plan = h.node.live.warm_plan
        assert plan is not None and plan.stretched and plan.tf > 15.0, plan and plan.window
        assert h.wait(lambda: len(h.trajectories) > n, 10)
        assert list(h.node._latency.recent_s) == recorded
    finally:
        h.node.live.executing = None  # its window waits ~13 s: not for the tests after this one
        assert all(
            r.successful
            for r in h.set_params(
                chaser_state_source="assumed",
                max_estimate_age_s=age_limit,
                max_chaser_state_age_s=chaser_age_limit,
                start_delay_s=LEAD_S,
                capture_window_s=120.0,
            )
        )


@pytest.mark.slow
def test_a_plan_ready_after_its_start_is_late_and_not_published(h: Harness) -> None:
    """No capture window, no start delay and no latency allowance: the plan starts when it is
    begun, so it can never be ready before its start: its solve is stopped at once and it is
    answered STATUS_LATE, with no trajectory; with the harness's lead it is published again
    (the check can pass as well as fail)."""
    assert all(r.successful for r in h.set_params(start_delay_s=0.0, latency_allowance_s=0.0, capture_window_s=0.0))
    try:
        n = len(h.trajectories)
        h.requests.publish(h.request("late", h.odometry(lead_s=0.0)))
        late = _result_for(h, "late")
        assert late.status == PlanResult.STATUS_LATE, late.status_text
        assert "could no longer be ready before its start" in late.status_text
        time.sleep(0.5)
        assert len(h.trajectories) == n
    finally:
        assert all(r.successful for r in h.set_params(start_delay_s=LEAD_S, latency_allowance_s=1.0, capture_window_s=120.0))
    h.requests.publish(h.request("on-time"))
    on_time = _result_for(h, "on-time")
    assert on_time.status == PlanResult.STATUS_SOLVED, on_time.status_text
    assert h.wait(lambda: len(h.trajectories) > n, 10)


def test_the_planned_torques_go_into_effort_only_when_asked(h: Harness) -> None:
    assert all(r.successful for r in h.set_params(trajectory_include_effort=True))
    try:
        n = len(h.trajectories)
        h.requests.publish(h.request("with-effort"))
        assert (r := _result_for(h, "with-effort")).status == PlanResult.STATUS_SOLVED, r.status_text
        assert h.wait(lambda: len(h.trajectories) > n, 10)
        points = h.trajectories[-1].points
        assert all(len(p.effort) == 4 and np.all(np.isfinite(p.effort)) for p in points)
        assert max(abs(e) for p in points for e in p.effort) > 0.1  # the planned torques, N m
    finally:
        assert all(r.successful for r in h.set_params(trajectory_include_effort=False))
