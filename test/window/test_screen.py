"""The capture-window screen (ff_planner.window, window_screen): bands, aims, horizons, the chaser coasting, checked by independent computations."""

from __future__ import annotations

import dataclasses
import itertools
import math
import re

import numpy as np
import pinocchio as pin
import pytest
from window_cases import (
    REVOLUTION_S,
    _aim_problems,
    _far,
    _state_mismatch,
    _target_mismatch,
)

from ff_planner.chaser_state import ChaserState, propagate
from ff_planner.errors import RequestError
from ff_planner.momentum import preload_base_velocity
from ff_planner.refinement import REFINE_FACTOR
from ff_planner.settings import STRETCH_NODES, PlannerSettings
from ff_planner.status import PlanStatus
from ff_planner.window import (
    CONTINUE_MAX_SHIFT,
    STRETCH_ATTEMPTS,
    STRETCH_SPACING_S,
    STRETCH_TF_MARGIN_S,
    continued_guess,
    live_horizon_s,
    request_at,
    start_grid_step,
    window_horizon_s,
)
from ff_planner.window_screen import ChaserCoast, screen_starts


# -- 1. the screen ---------------------------------------------------------------------------
def test_screen_bands_of_the_d50_case(screen50, d50, max_lead) -> None:
    bands = screen50.bands()
    ok = [b for b in bands if b[0] == "ok"]
    assert len(ok) == 1, bands
    _, a, b = ok[0]
    assert a <= 50.0 + 1e-9 <= b, f"the ok band {a}-{b} s does not contain the paper's start at 50 s"
    # the run of admissible contacts ends at ~64.6 s: a later start than 64.6 - t_f_min - 2 s
    # chases a grasp point that leaves the bounds too soon ("past")
    assert 61.0 < b < 62.0, f"the ok band ends at {b} s"
    # starts around 20 s wait ~38 s for the grasp point: left to the later starts
    for st in screen50.starts:
        if 15.0 <= st.offset_s <= 25.0:
            assert st.reason == "early", st
            assert st.lead_s > max_lead
    # every ok start aims within max_lead (before tf_min: receding, the guess half way to the
    # end of the run); every early one beyond; past ones before tf_min with a short run
    for st in screen50.starts:
        if st.reason == "ok":
            assert st.lead_s <= max_lead + 1e-9, st
            guess = st.tf_guess_s(d50.tf_min_s, d50.tf_max_s)
            if st.lead_s >= d50.tf_min_s:
                assert guess == pytest.approx(st.lead_s, abs=1e-12)
            else:
                assert st.run_end_s >= d50.tf_min_s + 2.0 - 1e-9, st
                assert guess == pytest.approx(min(0.5 * (d50.tf_min_s + st.run_end_s), max_lead), abs=1e-12)
            assert st.distance_m <= screen50.reach_m
        elif st.reason == "early":
            assert st.lead_s > max_lead, st
        elif st.reason == "past":
            assert st.lead_s < d50.tf_min_s and st.run_end_s < d50.tf_min_s + 2.0, st
    # the grid: 2 deg of a 5 deg/s spin = 0.4 s
    assert start_grid_step(d50) == pytest.approx(0.4, abs=1e-12)
    assert screen50.starts[1].offset_s - screen50.starts[0].offset_s == pytest.approx(0.4, abs=1e-9)
    assert screen50.starts[0].offset_s == 0.0 and screen50.starts[-1].offset_s == pytest.approx(REVOLUTION_S, abs=1e-9)
    # the bands tile the starts in order
    assert bands[0][1] == 0.0 and bands[-1][2] == pytest.approx(REVOLUTION_S, abs=1e-9)
    assert all(x[2] < y[1] for x, y in itertools.pairwise(bands))


def test_screen_text_names_each_band_with_its_starts(screen50) -> None:
    text = screen50.describe()
    words = {
        "ok": "worth solving",
        "early": "later than the t_f guess",
        "past": "receding",
        "out of reach": "out of reach",
        "arm turned away": "the base turned away",
    }
    parts = text.split("; ")
    assert len(parts) == len(screen50.bands()), text
    for (reason, a, b), part in zip(screen50.bands(), parts, strict=True):
        assert words[reason] in part, (reason, part)
        found = re.search(r"for starts (\d+\.\d)(?:-(\d+\.\d))? s$", part)
        assert found, part
        assert float(found[1]) == pytest.approx(a, abs=0.05)
        assert float(found[2] or found[1]) == pytest.approx(b, abs=0.05)
    ok = next(b for b in screen50.bands() if b[0] == "ok")
    assert f"worth solving for starts {ok[1]:.1f}-{ok[2]:.1f} s" in text
    assert "later than the t_f guess after the start" in text and "for starts 0.0-49.6 s" in text
    assert "receding" in text


def test_screen_aim_is_the_nearest_contact_in_reach_by_an_independent_computation(chaser, screen50, distance50) -> None:
    ok = screen50.promising
    assert ok
    aims = {round(st.offset_s + st.lead_s, 6) for st in ok}
    assert len(aims) == 1, f"the ok starts aim at different contacts: {aims}"
    times, dist = distance50
    for st in ok:
        aim = st.offset_s + st.lead_s
        assert _aim_problems(chaser, distance50, aim) == [], st
        k = int(np.argmin(np.abs(times - aim)))
        assert dist[k] == pytest.approx(st.distance_m, abs=1e-6)
    # the checker rejects a wrong aim: 1 s off the nearest point; half a revolution off
    aim = ok[0].offset_s + ok[0].lead_s
    assert any("not at the aim" in p for p in _aim_problems(chaser, distance50, aim + 1.0))
    assert any("beyond R_max" in p for p in _aim_problems(chaser, distance50, aim - 12.0))


def test_screen_of_a_target_never_in_reach(chaser, d50, max_lead) -> None:
    screen = screen_starts(chaser, _far(d50), 0.0, REVOLUTION_S, max_lead_s=max_lead)
    assert {s.reason for s in screen.starts} == {"out of reach"}
    assert screen.promising == []
    assert all(math.isinf(s.lead_s) for s in screen.starts)
    assert screen.bands() == [("out of reach", 0.0, pytest.approx(REVOLUTION_S, abs=1e-9))]
    assert screen.describe() == "out of reach for starts 0.0-72.0 s"
    # and the near one is not (the checker can tell them apart)
    near = screen_starts(chaser, d50, 0.0, REVOLUTION_S, max_lead_s=max_lead)
    assert "out of reach" not in {s.reason for s in near.starts}


def test_screen_tells_the_arm_turned_away_by_an_independent_computation(chaser, d50, screen50) -> None:
    """One target revolution after the paper's window the grasp point is in reach of the
    centre of mass again, but the base has turned ~181 deg: the shoulder (propagated here
    directly, 10 ms steps) is farther from the grasp point than the arm reaches + the slack.
    At the paper's window it is not (the check tells them apart)."""
    from ff_planner.prechecks import arm_reach
    from ff_planner.window import SHOULDER_SLACK_M

    turned = [st for st in screen50.starts if 64.5 <= st.offset_s <= 72.0]
    assert turned and {st.reason for st in turned} == {"arm turned away"}, screen50.describe()
    joint, reach = arm_reach(chaser)
    assert reach == pytest.approx(3.0, abs=1e-9)  # the planar arm: 4 links
    m, d = chaser.model, chaser.model.createData()
    start = ChaserState(0.0, d50.q0, preload_base_velocity(chaser, d50.q0, d50.target_motion.angular_momentum()))

    def shoulder_gap(t: float) -> float:
        pin.forwardKinematics(m, d, propagate(chaser, start, t).q)
        return float(np.linalg.norm(d50.target_motion.grasp(t)[0] - d.oMi[joint].translation))

    assert shoulder_gap(50.0 + 72.0 + 8.0) > reach + SHOULDER_SLACK_M  # the next pass: turned away
    assert shoulder_gap(50.0 + 8.0) < reach  # the paper's pass: facing


def test_screen_of_a_target_at_rest_in_reach(chaser, paper_request, max_lead) -> None:
    """A target that does not turn is in reach at every instant: every start is worth
    solving, from the request's own t_f guess (no nearest instant to aim at), not a guess
    half way to t_f_max."""
    st = paper_request.target_state
    # the paper's contact geometry, held still, the chaser at the paper's start (its arm
    # facing it): the grasp point 3.4 m from the chaser's centre of mass
    still = dataclasses.replace(
        paper_request,
        state_at_tf=False,
        target_state=dataclasses.replace(st, t=0.0, angular_velocity=np.zeros(3), orientation=np.array([0.0, 0.0, 0.0, 1.0])),
    )
    screen = screen_starts(chaser, still, 0.0, 20.0, max_lead_s=max_lead)
    assert {s.reason for s in screen.starts} == {"ok"}, screen.describe()
    assert start_grid_step(still) == 0.5 and len(screen.starts) == 41
    guesses = {round(s.tf_guess_s(still.tf_min_s, still.tf_max_s), 9) for s in screen.starts}
    assert guesses == {round(max_lead, 9)}, guesses


def test_screen_refuses_bad_input(chaser, paper_request, d50, max_lead) -> None:
    with pytest.raises(RequestError, match="state_time: t0"):
        screen_starts(chaser, paper_request, 0.0, 10.0, max_lead_s=max_lead)
    for first, horizon in ((-1.0, 10.0), (0.0, -1.0), (0.0, math.inf), (math.nan, 1.0)):
        with pytest.raises(RequestError, match="finite and >= 0"):
            screen_starts(chaser, d50, first, horizon, max_lead_s=max_lead)
    assert window_horizon_s(d50, 10.0) == 10.0


def test_window_horizon_is_one_revolution_only_where_the_scene_repeats(chaser, d50) -> None:
    """The pre-loaded chaser turns: the whole window is searched. A chaser at rest (measured
    v0 = 0) in front of a target that does not drift sees the same scene after one revolution;
    a drifting target does not."""
    assert window_horizon_s(d50, 120.0) == 120.0  # assumed chaser: pre-loaded, turning
    turning = dataclasses.replace(d50, v0=preload_base_velocity(chaser, d50.q0, d50.target_motion.angular_momentum()))
    assert window_horizon_s(turning, 120.0) == 120.0
    still = dataclasses.replace(d50, v0=np.zeros(chaser.model.nv))
    assert window_horizon_s(still, 120.0) == pytest.approx(REVOLUTION_S, abs=1e-9)
    assert window_horizon_s(still, 10.0) == 10.0
    st = still.target_state
    drifting = dataclasses.replace(still, target_state=dataclasses.replace(st, com_velocity=np.array([0.0, 0.01, 0.0])))
    assert window_horizon_s(drifting, 120.0) == 120.0


def test_live_horizon_is_at_most_one_revolution(d50) -> None:
    """The node's search: a trajectory starts at most one revolution after its estimate, even
    where the scene repeats later (the pre-loaded, turning chaser)."""
    assert live_horizon_s(d50, 120.0) == pytest.approx(REVOLUTION_S, abs=1e-9)
    assert live_horizon_s(d50, 30.0) == 30.0
    st = d50.target_state
    at_rest = dataclasses.replace(d50, target_state=dataclasses.replace(st, angular_velocity=np.zeros(3)))
    assert live_horizon_s(at_rest, 120.0) == 120.0


def test_stretch_starts_are_the_latest_early_starts_of_the_horizon(chaser, d100, max_lead, screen50) -> None:
    screen = screen_starts(chaser, d100, 0.0, REVOLUTION_S, max_lead_s=max_lead)
    assert screen.bands()[-1][0] == "early" and screen.bands()[-1][2] == REVOLUTION_S
    stretch = screen.stretch_starts(d100.tf_max_s)
    assert [s.offset_s for s in stretch] == pytest.approx([REVOLUTION_S - k * STRETCH_SPACING_S for k in range(STRETCH_ATTEMPTS)], abs=0.21)
    for s in stretch:
        assert s.reason == "early" and s.lead_s > max_lead
        assert s.first_contact_s <= s.lead_s <= d100.tf_max_s - STRETCH_TF_MARGIN_S
        # the pass they reach is the one the 120 s window's short approach reaches (start ~100 s)
        assert 100.0 <= s.offset_s + s.first_contact_s <= 102.0
        assert s.tf_guess_s(d100.tf_min_s, d100.tf_max_s) == pytest.approx(min(s.lead_s, d100.tf_max_s))
    # a t_f bound that leaves the aim less than the margin inside it leaves them out (earlier
    # starts have longer leads); so does a screen not ending in early starts
    assert screen.stretch_starts(stretch[0].lead_s + STRETCH_TF_MARGIN_S - 0.1) == []
    assert [s.offset_s for s in screen.stretch_starts(stretch[0].lead_s + STRETCH_TF_MARGIN_S + 0.1)] == [stretch[0].offset_s]
    assert screen50.bands()[-1][0] != "early" and screen50.stretch_starts(d100.tf_max_s) == []


@pytest.mark.slow
def test_plan_window_stretches_an_approach_to_a_pass_beyond_the_horizon(service, d100, max_lead) -> None:
    """With a one-revolution horizon (the node's) the short approaches to the next pass start
    too late (from ~100 s): a start within the horizon reaches that pass with a longer t_f."""
    off = service.plan_window(d100, horizon_s=REVOLUTION_S, stretch=False)
    assert off.status is PlanStatus.INFEASIBLE and off.window is not None and off.window["attempts"] == []
    assert "later than the t_f guess after the start (a later start reaches it) for starts 41.2-72.0 s" in off.status_text
    plan = service.plan_window(d100, horizon_s=REVOLUTION_S)
    assert plan.status is PlanStatus.SOLVED, plan.status_text
    w = plan.window
    assert w is not None and w["stretched"] is True and w["attempts"][-1]["stretched"] is True and plan.stretched
    assert REVOLUTION_S - STRETCH_SPACING_S * (STRETCH_ATTEMPTS - 1) - 0.5 <= plan.start_offset_s <= REVOLUTION_S + 1e-9
    assert plan.tf > 3 * max_lead
    assert 100.0 <= plan.start_offset_s + plan.tf <= 110.0  # that pass: contacts 100.8-107.7 s
    assert plan.verification.passed


D141_FIRST_S = 12.0
"""After the pass that the D = 141 s request's first starts reach (it recedes out of reach
from ~10.4 s): the one after it is the paper's, at 141 s."""


def test_a_pass_beyond_tf_max_gives_stretch_starts_only_with_a_longer_stretch_bound(chaser, d141, max_lead) -> None:
    screen = screen_starts(chaser, d141, D141_FIRST_S, REVOLUTION_S, max_lead_s=max_lead)
    assert screen.stretch_starts(d141.tf_max_s) == []  # the pass is more than t_f_max - the margin from every start
    long = screen_starts(chaser, dataclasses.replace(d141, tf_max_s=90.0), D141_FIRST_S, REVOLUTION_S, max_lead_s=max_lead)
    stretch = long.stretch_starts(90.0)
    assert long.bands()[-1][0] == "early" and stretch and stretch[0].offset_s == pytest.approx(D141_FIRST_S + REVOLUTION_S, abs=0.21)
    for s in stretch:
        assert d141.tf_max_s < s.lead_s <= 90.0 - STRETCH_TF_MARGIN_S
        assert 141.0 <= s.offset_s + s.first_contact_s <= 150.0  # the paper's pass


@pytest.mark.slow
def test_plan_window_stretches_beyond_tf_max_with_the_stretch_bound(service, d141) -> None:
    """The node's case at D = 3 s: only a ~65 s approach from within the horizon reaches the
    next pass; the short approaches keep the request's 60 s bound, the stretched one takes 90."""
    off = service.plan_window(d141, earliest_start_s=D141_FIRST_S, horizon_s=REVOLUTION_S)
    assert off.status is PlanStatus.INFEASIBLE and off.window is not None and off.window["stretch_starts"] == []
    plan = service.plan_window(d141, earliest_start_s=D141_FIRST_S, horizon_s=REVOLUTION_S, stretch_tf_max_s=90.0)
    assert plan.status is PlanStatus.SOLVED, plan.status_text
    assert plan.stretched and plan.window is not None and plan.window["stretch_tf_max_s"] == 90.0
    assert d141.tf_max_s < plan.tf <= 90.0 and 141.0 <= plan.start_offset_s + plan.tf <= 152.0
    assert plan.verification.passed
    assert plan.solve.clearance_rows == "smooth_min"  # settings.STRETCH_CLEARANCE_ROWS
    assert plan.solve.nodes in (service.settings.stretch_nodes, math.ceil(REFINE_FACTOR * service.settings.stretch_nodes))
    assert service.settings.stretch_nodes == min(service.settings.nodes, STRETCH_NODES) < 30


def test_continued_guess_retimes_the_stopped_path_to_the_same_contact() -> None:
    t = np.linspace(0.0, 8.0, 5)
    X, U = np.arange(10.0).reshape(2, 5), np.ones((1, 5))
    t2, X2, U2 = continued_guess((t, X, U), 2.0, 1.0)
    assert t2[0] == 0.0 and t2[-1] == pytest.approx(6.0) and np.allclose(np.diff(t2), 1.5)
    assert X2 is X and U2 is U
    assert continued_guess((t, X, U), CONTINUE_MAX_SHIFT * 8.0 + 0.01, 1.0) is None  # too far on
    assert continued_guess((t, X, U), 2.0, 6.5) is None  # t_f - delay below t_f_min
    assert continued_guess((t, X, U), -0.5, 1.0) is None  # an earlier start is not a continuation


# -- 2. the chaser's coast and the moved request ---------------------------------------------
def test_chaser_coast_is_propagate_in_any_order(chaser, d50) -> None:
    coast = ChaserCoast(chaser, d50)
    assert coast.assumed
    v0 = preload_base_velocity(chaser, d50.q0, d50.target_motion.angular_momentum())
    origin = ChaserState(0.0, d50.q0, v0)
    offsets = [0.0, 1.3, 4.07, 9.5, 9.5, 12.25]
    for s in offsets + offsets[::-1]:
        got, want = coast.at(s), propagate(chaser, origin, s)
        assert got.stamp_s == pytest.approx(s, abs=1e-12)
        assert _state_mismatch(got, want) <= 1e-9, s
    # the comparison tells a wrong offset apart
    assert _state_mismatch(coast.at(10.0), propagate(chaser, origin, 10.5)) > 1e-3
    # the momentum is the pre-load's
    assert coast.momentum() == pytest.approx(ChaserState(0.0, d50.q0, v0).momentum(chaser), abs=1e-9)
    for bad in (-0.1, math.nan, math.inf):
        with pytest.raises(RequestError, match="start offset"):
            coast.at(bad)


def test_chaser_coast_of_a_measured_chaser(chaser, d50) -> None:
    """A measured state (v0 given: a base twist that is not the pre-load, the arm at rest)."""
    v0 = preload_base_velocity(chaser, d50.q0, d50.target_motion.angular_momentum())
    v0 = v0 + np.array([0.003, -0.002, 0.01] + [0.0] * chaser.n_arm)
    measured = dataclasses.replace(d50, v0=v0)
    coast = ChaserCoast(chaser, measured)
    assert not coast.assumed
    origin = ChaserState(0.0, d50.q0, v0)
    for s in (3.5, 9.0, 2.0, 12.0):
        assert _state_mismatch(coast.at(s), propagate(chaser, origin, s)) <= 1e-9, s
    moved = request_at(measured, 9.0, coast.at(9.0), coast.assumed)
    assert moved.v0 is not None and np.allclose(moved.v0, propagate(chaser, origin, 9.0).v, atol=1e-9)


def test_request_at_moves_the_target_and_the_chaser(chaser, d50, paper_request) -> None:
    coast = ChaserCoast(chaser, d50)
    moved = request_at(d50, 20.0, coast.at(20.0), coast.assumed)
    rot, pos = _target_mismatch(moved.target_motion, d50.target_motion, 20.0)
    assert rot <= 1e-9 and pos <= 1e-9
    assert moved.target_state.t == 0.0 and not moved.state_at_tf and moved.v0 is None
    assert np.allclose(moved.q0, coast.at(20.0).q, atol=1e-12)
    assert request_at(d50, 0.0, coast.at(0.0), True).target_state is d50.target_state
    # the checker tells a wrong time apart (the target turns 5 deg/s)
    assert _target_mismatch(moved.target_motion, d50.target_motion, 20.5)[0] > 1e-2
    with pytest.raises(RequestError, match="state_time: t0"):
        request_at(paper_request, 1.0, ChaserCoast(chaser, paper_request).at(1.0), True)


def test_a_stretched_approach_plans_on_fewer_nodes_never_more_than_the_settings() -> None:
    assert PlannerSettings(nodes=30).stretch_nodes == STRETCH_NODES == 24
    assert PlannerSettings(nodes=20).stretch_nodes == 20
    assert PlannerSettings(nodes=30).stretch_key.nodes == 24
    assert PlannerSettings(nodes=30).stretch_key.clearance_rows == "smooth_min"
