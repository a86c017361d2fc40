"""Capture windows (ff_planner.window, PlanningService.plan_window, ff-planner plan --window-s).

The cases are the paper's S/C target (config/scenarios/paper_sc_target.yaml: contact at the
scenario's pose after t_f = 7.199 s, the paper's optimum) seen from an earlier instant: D s
before the paper's start, the target retimed by -D and the pre-loaded chaser (arm at Eq. 13,
at rest) rewound by D. A start D s after that instant is the paper's start; the target turns
-5 deg/s (one revolution: 72 s).
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import re
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml

from ff_planner.chaser_state import ChaserState, propagate, rewind
from ff_planner.cli import main as cli_main
from ff_planner.errors import RequestError
from ff_planner.model import load_chaser
from ff_planner.momentum import preload_base_velocity
from ff_planner.paths import config_dir
from ff_planner.plan import Plan
from ff_planner.planner import default_tf_guess
from ff_planner.prechecks import reach_bound
from ff_planner.request import CaptureRequest
from ff_planner.scenario import load_scenario, request_from_scenario
from ff_planner.service import PlannerSettings, PlanningService
from ff_planner.status import PlanStatus
from ff_planner.target import TargetMotion, quat_to_matrix
from ff_planner.window import (
    CONTACT_STEP_S,
    CONTINUE_LEAD_S,
    CONTINUE_MAX_SHIFT,
    LATE_LEAD_GROWTH,
    RATE_NEED_MAX,
    REACH_MISS_M,
    RETRY_STEP_S,
    STRETCH_ATTEMPTS,
    STRETCH_SPACING_S,
    STRETCH_TF_MARGIN_S,
    WindowScreen,
    continued_guess,
    live_horizon_s,
    reach_check_tfs,
    request_at,
    start_grid_step,
    window_horizon_s,
)
from ff_planner.window_screen import ChaserCoast, screen_starts

SCENARIO = config_dir() / "scenarios" / "paper_sc_target.yaml"
PAPER_TF_S = 7.199
"""The paper's optimum t_f: the scenario's target pose is at this time after its start."""
REVOLUTION_S = 72.0
FAR_OFFSET_M = np.array([0.0, 30.0, 0.0])
"""A target moved this far (world) is never within the chaser's reach (R_max 3.8 m)."""


# -- the cases -------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def sc():
    return load_scenario(SCENARIO)


@pytest.fixture(scope="module")
def chaser(sc):
    return load_chaser(sc.chaser.urdf, sc.chaser.root_joint, sc.chaser.grasp_frame)


@pytest.fixture(scope="module")
def paper_request(sc, chaser) -> CaptureRequest:
    """The scenario as it is: state_time t_f."""
    return request_from_scenario(sc, chaser)


@pytest.fixture(scope="module")
def motion0(paper_request) -> TargetMotion:
    """The target's motion from the paper's start (t = 0 at the start, contact pose at t_f)."""
    st = dataclasses.replace(paper_request.target_state, t=PAPER_TF_S)
    return dataclasses.replace(paper_request, target_state=st).target_motion.retimed(0.0)


def _chaser_before(chaser, paper_request, motion0, D: float) -> ChaserState:
    """The pre-loaded chaser of the paper's start, D s earlier (stamp -D)."""
    v_pre = preload_base_velocity(chaser, paper_request.q0, motion0.angular_momentum())
    return rewind(chaser, ChaserState(0.0, paper_request.q0, v_pre), D)


def _earlier(chaser, paper_request, motion0, D: float) -> CaptureRequest:
    """The request at the instant D s before the paper's start (state_time t0, assumed chaser)."""
    back = _chaser_before(chaser, paper_request, motion0, D)
    return dataclasses.replace(paper_request, target_state=motion0.retimed(-D).state, state_at_tf=False, q0=back.q, v0=None)


def _far(request: CaptureRequest) -> CaptureRequest:
    st = request.target_state
    return dataclasses.replace(request, target_state=dataclasses.replace(st, com_position=np.asarray(st.com_position) + FAR_OFFSET_M))


@pytest.fixture(scope="module")
def d50(chaser, paper_request, motion0) -> CaptureRequest:
    return _earlier(chaser, paper_request, motion0, 50.0)


@pytest.fixture(scope="module")
def max_lead(d50) -> float:
    """What plan_window passes as max_lead_s: the t_f guess (the scenario has none: the
    geometric mean of the bounds, sqrt(60) = 7.746 s)."""
    return default_tf_guess(d50.tf_min_s, d50.tf_max_s)


@pytest.fixture(scope="module")
def screen50(chaser, d50, max_lead) -> WindowScreen:
    return screen_starts(chaser, d50, 0.0, REVOLUTION_S, max_lead_s=max_lead)


@pytest.fixture(scope="module")
def service(chaser) -> PlanningService:
    """One service for the module (the scenario's settings: the CLI's NLPs, from the cache)."""
    svc = PlanningService(chaser, PlannerSettings(nodes=30, step1_nodes=20))
    svc.warm_up()
    return svc


@pytest.fixture(scope="module")
def plan50(service, d50) -> Plan:
    return service.plan_window(d50, horizon_s=REVOLUTION_S)


# -- independent checks ----------------------------------------------------------------------
def _same_rotation(q_a: np.ndarray, q_b: np.ndarray) -> float:
    """Largest entry of R(q_a) - R(q_b) (quaternions x y z w; the sign of q is not compared)."""
    return float(np.max(np.abs(quat_to_matrix(np.asarray(q_a)) - quat_to_matrix(np.asarray(q_b)))))


def _target_mismatch(motion: TargetMotion, reference: TargetMotion, t_ref: float) -> tuple[float, float]:
    """(rotation, position) differences between ``motion`` at its t = 0 and ``reference`` at t_ref."""
    want = reference.state_at(t_ref)
    rot = _same_rotation(motion.state.orientation, want.orientation)
    pos = float(np.max(np.abs(np.asarray(motion.state.com_position) - want.com_position)))
    return rot, pos


def _state_mismatch(a: ChaserState, b: ChaserState) -> float:
    return float(max(np.max(np.abs(a.q - b.q)), np.max(np.abs(a.v - b.v)), abs(a.stamp_s - b.stamp_s)))


GRID_STEP_S = 0.01


@pytest.fixture(scope="module")
def distance50(chaser, d50):
    """The grasp point's distance to the chaser's centre of mass on a 10 ms grid over 45-70 s
    of the D = 50 request, computed directly: TargetMotion.grasp and pinocchio.centerOfMass
    of the chaser propagated (``chaser_state.propagate``) from its pre-loaded state at t = 0."""
    v0 = preload_base_velocity(chaser, d50.q0, d50.target_motion.angular_momentum())
    state = propagate(chaser, ChaserState(0.0, d50.q0, v0), 45.0)
    times = 45.0 + GRID_STEP_S * np.arange(int(round(25.0 / GRID_STEP_S)) + 1)
    data = chaser.model.createData()
    motion = d50.target_motion
    dist = []
    for t in times:
        if t > state.stamp_s:
            state = propagate(chaser, state, t - state.stamp_s)
        com = np.array(pin.centerOfMass(chaser.model, data, state.q))
        dist.append(float(np.linalg.norm(motion.grasp(float(t))[0] - com)))
    return times, np.array(dist)


def _aim_problems(chaser, distance, aim_s: float) -> list[str]:
    """Why ``aim_s`` (s after the request's state time) is not the nearest contact in reach
    of its run of in-reach contact times (empty: it is, within one CONTACT_STEP_S)."""
    times, dist = distance
    r_max = reach_bound(chaser)
    k = int(np.argmin(np.abs(times - aim_s)))
    if abs(times[k] - aim_s) > GRID_STEP_S:
        return [f"the aim {aim_s:.2f} s is outside the checked times {times[0]:.2f}-{times[-1]:.2f} s"]
    problems = []
    if dist[k] > r_max:
        problems.append(f"the grasp point is {dist[k]:.3f} m from the centre of mass at the aim, beyond R_max {r_max:.3f} m")
        return problems
    lo, hi = k, k
    while lo > 0 and dist[lo - 1] <= r_max:
        lo -= 1
    while hi < len(dist) - 1 and dist[hi + 1] <= r_max:
        hi += 1
    if lo == 0 or hi == len(dist) - 1:
        problems.append("the run of in-reach contact times is not inside the checked times")
    nearest = lo + int(np.argmin(dist[lo : hi + 1]))
    if abs(times[nearest] - aim_s) > CONTACT_STEP_S + 1e-9:
        problems.append(f"the nearest contact of the run is at {times[nearest]:.2f} s ({dist[nearest]:.4f} m), not at the aim {aim_s:.2f} s")
    return problems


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


@pytest.mark.slow
def test_plan_window_finds_a_start_more_than_one_revolution_out(service, chaser, paper_request, motion0) -> None:
    """Described 100 s before the paper's start (the scene repeats after ~144 s, not after the
    target's 72 s revolution: the base turned 181 deg by then): the 120 s window finds it."""
    req = _earlier(chaser, paper_request, motion0, 100.0)
    plan = service.plan_window(req, horizon_s=window_horizon_s(req, 120.0))
    assert plan.status is PlanStatus.SOLVED, plan.status_text
    assert plan.start_offset_s == pytest.approx(100.0, abs=0.5)


@pytest.fixture(scope="module")
def d100(chaser, paper_request, motion0) -> CaptureRequest:
    """100 s before the paper's start: the next pass of the grasp point (contacts from ~100.8 s)
    is reached by short approaches only from starts beyond a one-revolution horizon."""
    return _earlier(chaser, paper_request, motion0, 100.0)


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


def test_continued_guess_retimes_the_stopped_path_to_the_same_contact() -> None:
    t = np.linspace(0.0, 8.0, 5)
    X, U = np.arange(10.0).reshape(2, 5), np.ones((1, 5))
    t2, X2, U2 = continued_guess((t, X, U), 2.0, 1.0)
    assert t2[0] == 0.0 and t2[-1] == pytest.approx(6.0) and np.allclose(np.diff(t2), 1.5)
    assert X2 is X and U2 is U
    assert continued_guess((t, X, U), CONTINUE_MAX_SHIFT * 8.0 + 0.01, 1.0) is None  # too far on
    assert continued_guess((t, X, U), 2.0, 6.5) is None  # t_f - delay below t_f_min
    assert continued_guess((t, X, U), -0.5, 1.0) is None  # an earlier start is not a continuation


def test_an_attempt_stopped_late_in_step_2_is_continued_warm_at_a_near_start(service, d50) -> None:
    """A live search (a test clock) whose first attempt runs out of time in step 2: the next
    start only CONTINUE_LEAD_S after the clock is tried from that attempt's last iterate (without
    the continuation the grown lead, LATE_LEAD_GROWTH x 4.2 s, would put it ~8.4 s later)."""
    finish = 0.8
    screen = screen_starts(service.chaser, d50, 0.0, REVOLUTION_S, max_lead_s=default_tf_guess(d50.tf_min_s, d50.tf_max_s))
    s1 = screen.promising[0].offset_s
    clock = {"now": s1 - 5.0}
    seen: list[str] = []

    def progress(p) -> None:
        seen.append(p.stage)
        # the first attempt's step 2, 8 iterations in: its start is now too near (late)
        if p.stage == "step 2" and p.iteration >= 8 and seen.count("prechecks") == 1:
            clock["now"] = s1 - finish + 0.01

    plan = service.plan_window(
        d50, earliest_start_s=s1, horizon_s=REVOLUTION_S, clock=lambda: clock["now"], lead_s=5.0, finish_s=finish, progress=progress, stretch=False
    )
    assert plan.status is PlanStatus.SOLVED, plan.status_text
    first, second = plan.window["attempts"][:2]
    assert first["start_offset_s"] == pytest.approx(s1) and first["status"] == "late"
    assert second["continued_from_s"] == pytest.approx(s1), plan.window["attempts"]
    now = s1 - finish + 0.01
    assert now + CONTINUE_LEAD_S <= second["start_offset_s"] <= now + CONTINUE_LEAD_S + 0.5
    assert plan.start_offset_s == second["start_offset_s"] and plan.solve.warm_started
    assert plan.verification.passed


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


# -- 3. plan_window on the D = 50 case -------------------------------------------------------
def test_plan_window_finds_the_papers_start(plan50, d50) -> None:
    assert plan50.status is PlanStatus.SOLVED, plan50.status_text
    assert not plan50.stretched and plan50.window is not None and plan50.window["stretch_starts"] == []
    assert plan50.start_offset_s == pytest.approx(50.0, abs=0.5)
    w = plan50.window
    assert w is not None
    assert w["earliest_start_s"] == 0.0 and w["horizon_s"] == REVOLUTION_S
    assert w["screened_starts"] == 181 and w["start_step_s"] == pytest.approx(0.4, abs=1e-9)
    assert "worth solving for starts 50.0-61.6 s" in w["screen"]
    attempts = w["attempts"]
    assert attempts and attempts[-1]["status"] == "solved"
    assert attempts[-1]["start_offset_s"] == plan50.start_offset_s
    assert all(a["status"] != "solved" for a in attempts[:-1])
    assert d50.tf_min_s <= attempts[-1]["tf_guess_s"] <= d50.tf_max_s
    assert plan50.tf <= d50.tf_max_s


def test_plan_window_states_are_at_its_start(plan50, d50, chaser) -> None:
    s = plan50.start_offset_s
    rot, pos = _target_mismatch(plan50.target, d50.target_motion, s)
    assert rot <= 1e-9 and pos <= 1e-6
    assert _target_mismatch(plan50.target, d50.target_motion, s + 0.4)[0] > 1e-2  # the check can fail
    v0 = preload_base_velocity(chaser, d50.q0, d50.target_motion.angular_momentum())
    want = propagate(chaser, ChaserState(0.0, d50.q0, v0), s)
    assert plan50.chaser_start is not None
    assert np.max(np.abs(plan50.chaser_start.q0 - want.q)) <= 1e-6
    assert np.max(np.abs(plan50.chaser_start.v0 - want.v)) <= 1e-6
    # the base pose of the first sample: planar q = (x, y, cos th, sin th, arm)
    assert np.max(np.abs(np.asarray(plan50.base_position)[0, :2] - want.q[:2])) <= 1e-6
    quat = np.asarray(plan50.base_orientation)[0]
    theta = math.atan2(want.q[3], want.q[2])
    assert _same_rotation(quat, np.array([0.0, 0.0, math.sin(theta / 2), math.cos(theta / 2)])) <= 1e-6
    assert np.max(np.abs(np.asarray(plan50.q_arm)[0] - want.q[4:])) <= 1e-6
    # the chaser 1 s off the start is told apart
    off = propagate(chaser, ChaserState(0.0, d50.q0, v0), s + 1.0)
    assert np.max(np.abs(plan50.chaser_start.q0 - off.q)) > 1e-3


def test_plan_file_keeps_the_window(plan50, tmp_path: Path) -> None:
    path = tmp_path / "plan.json"
    plan50.save(path)
    back = Plan.load(path)
    assert back.start_offset_s == plan50.start_offset_s
    assert back.window == plan50.window
    assert back.status is PlanStatus.SOLVED
    # an older file, without the keys
    data = json.loads(path.read_text())
    assert "start_offset_s" in data and "window" in data
    del data["start_offset_s"], data["window"]
    old = tmp_path / "old.json"
    old.write_text(json.dumps(data))
    older = Plan.load(old)
    assert older.start_offset_s == 0.0 and older.window is None


# -- 4. plan_window: nothing in reach, and against a clock ------------------------------------
def test_plan_window_target_never_in_reach(service, d50) -> None:
    plan = service.plan_window(_far(d50), horizon_s=REVOLUTION_S)
    assert plan.status is PlanStatus.INFEASIBLE
    assert plan.window is not None and plan.window["attempts"] == []
    assert "out of reach for starts 0.0-72.0 s" in plan.status_text
    assert any("out of reach for starts 0.0-72.0 s" in d for d in plan.diagnosis)
    assert plan.start_offset_s == 0.0 and len(plan.t) < 2


BOX_SCENARIO = {
    "name": "madeup_box",
    "description": "a made-up 600 kg box spinning +4 deg/s, its grasp point 1.3 m out",
    "chaser": {
        "urdf": str(config_dir() / "urdf" / "chaser_planar.urdf"),
        "root_joint": "planar",
        "grasp_frame": "grasp_tool",
        "base_position": [0.0, 0.0, 0.0],
        "base_orientation": [0.0, 0.0, 0.0, 1.0],
        "q_arm0_deg": [-50.0, 40.0, 40.0, -30.0],
    },
    "target": {
        "mass": 600.0,
        "inertia": [[400.0, 0, 0], [0, 400.0, 0], [0, 0, 400.0]],
        "shape": "box",
        "size": [1.6, 1.6, 1.6],
        "state_time": "t0",
        "com_position": [0.2, 4.9, 0.0],
        "orientation": [0, 0, 0.7071068, 0.7071068],
        "angular_velocity_deg_s": [0.0, 0.0, 4.0],
        "com_velocity": [0.0, 0.0, 0.0],
        "grasp_point_body": [0.0, -1.3, 0.0],
        "approach_axis_body": [0.0, 1.0, 0.0],
    },
    "problem": {
        "tf_min_s": 1.0,
        "tf_max_s": 60.0,
        "nodes": 30,
        "step1_nodes": 20,
        "kappa": [1.0, 0.02, 0.001],
        "collision_margin_m": 0.05,
        "momentum_condition": "eq6",
        "mayer_omega_unit": "deg/s",
    },
}
"""A capture whose starts 59.5-71 s pass every bound of the screen (reach of the centre of mass,
grasp speed and rate, the shoulder heuristic) while the arm cannot put its tool on the grasp
point from any of them: before the reach check, plan_window spent 4 attempts (8 step-1
starts of 150 iterations, 16 s of IPOPT) to answer infeasible."""


@pytest.fixture(scope="module")
def box_request(tmp_path_factory, chaser) -> CaptureRequest:
    path = tmp_path_factory.mktemp("box") / "box.yaml"
    path.write_text(yaml.safe_dump(BOX_SCENARIO))
    return request_from_scenario(load_scenario(path), chaser)


def test_reach_check_of_a_start_that_captures(service, d50, screen50) -> None:
    """The paper's start (50 s into the D = 50 case): the reaching guess puts the tool
    within 2 cm of the grasp point (measured 1.0 cm; REACH_MISS_M is 25 cm)."""
    cand = next(c for c in screen50.promising if c.offset_s >= 50.0)
    at = request_at(d50, cand.offset_s, ChaserCoast(service.chaser, d50).at(cand.offset_s), True)
    miss, tf = service._planner.reach_miss(at, reach_check_tfs(cand, d50.tf_min_s, d50.tf_max_s))
    assert miss <= 0.02
    assert d50.tf_min_s <= tf <= d50.tf_max_s


def test_reach_check_sees_a_grasp_point_moved_out_of_the_arms_reach(service, d50, screen50) -> None:
    """The same start with the target 1.5 m farther along +y (world): the tool misses the grasp
    point by about that much (the arm reaches 3.0 m from its shoulder, the grasp point was
    ~2.8 m from it)."""
    cand = next(c for c in screen50.promising if c.offset_s >= 50.0)
    at = request_at(d50, cand.offset_s, ChaserCoast(service.chaser, d50).at(cand.offset_s), True)
    st = at.target_state
    moved = dataclasses.replace(at, target_state=dataclasses.replace(st, com_position=np.asarray(st.com_position) + [0.0, 1.5, 0.0]))
    miss, _tf = service._planner.reach_miss(moved, reach_check_tfs(cand, d50.tf_min_s, d50.tf_max_s))
    assert miss > REACH_MISS_M
    assert 0.9 <= miss <= 1.6


def test_reach_check_rate_need_scales_with_the_rate_limits(service, d50, screen50) -> None:
    """The paper's start: the reaching guess's joint travel needs 0.16-0.30 of the rate
    limits (15 deg/s) at the t_f tried (measured; the paper's plan is a slow 7.2 s one); with
    the limits divided by 8 the same travel needs exactly 8 x that, over RATE_NEED_MAX."""
    cand = next(c for c in screen50.promising if c.offset_s >= 50.0)
    at = request_at(d50, cand.offset_s, ChaserCoast(service.chaser, d50).at(cand.offset_s), True)
    tfs = reach_check_tfs(cand, d50.tf_min_s, d50.tf_max_s)
    needs = service._planner.reach_needs(at, tfs)
    assert [n[0] for n in needs] == pytest.approx(tfs)
    assert all(n[1] <= REACH_MISS_M for n in needs)
    assert all(0.1 <= n[2] <= 0.4 for n in needs), needs
    slow = dataclasses.replace(at, v_arm_limit=np.asarray(at.limits(service.chaser).v_limit) / 8.0)
    slow_needs = service._planner.reach_needs(slow, tfs)
    np.testing.assert_allclose([n[2] for n in slow_needs], [8.0 * n[2] for n in needs], rtol=1e-9)
    np.testing.assert_allclose([n[1] for n in slow_needs], [n[1] for n in needs], rtol=1e-9)  # the same guess
    assert min(n[2] for n in slow_needs) > RATE_NEED_MAX


def test_plan_window_answers_an_arm_slow_case_without_solving(service, d50) -> None:
    """The D = 50 case with joints 8 x slower: its window (starts 50-60 s) passes the screen
    and the reach miss, but the travel to the grasp pose needs more than the rate limits give
    at every t_f tried: "arm slow", no IPOPT attempt (without the rate check: attempts)."""
    slow = dataclasses.replace(d50, v_arm_limit=np.asarray(d50.limits(service.chaser).v_limit) / 8.0)
    plan = service.plan_window(slow, earliest_start_s=50.0, horizon_s=10.0)
    assert plan.status is PlanStatus.INFEASIBLE, plan.status_text
    w = plan.window
    assert w is not None and w["attempts"] == []
    checks = w["reach_checks"]
    assert checks and all(c["miss_m"] <= REACH_MISS_M and c["rate_need"] > RATE_NEED_MAX for c in checks), checks
    assert "the arm too slow for the grasp pose" in plan.status_text
    assert "worth solving" not in plan.status_text


def test_plan_window_answers_an_arm_short_case_without_solving(service, box_request) -> None:
    plan = service.plan_window(box_request, horizon_s=window_horizon_s(box_request, 120.0))
    assert plan.status is PlanStatus.INFEASIBLE, plan.status_text
    w = plan.window
    assert w is not None
    assert w["attempts"] == []  # no IPOPT: every start worth solving failed the reach check
    checks = w["reach_checks"]
    assert checks and all(c["miss_m"] > REACH_MISS_M for c in checks)
    # one check per second of the band (a start ruled out shadows the next RETRY_STEP_S)
    starts = [c["start_offset_s"] for c in checks]
    assert starts[0] == pytest.approx(59.5, abs=0.6)
    assert all(b - a >= RETRY_STEP_S - 1e-9 for a, b in itertools.pairwise(starts))
    short = r"the arm short of the grasp point \(its reaching guess misses it by more than 25 cm\)"
    assert re.search(short + r" for starts 59\.\d-7\d\.\d s", plan.status_text)
    assert "worth solving" not in plan.status_text


def test_plan_window_with_a_clock_searches_from_now(service, d50) -> None:
    """A clock at 100 s: the starts are 100-110 s (28-38 s into a revolution: none worth
    solving), none before. (Not 1000 s: the chaser is propagated to the first start, at
    about 30 ms per second of offset.)"""
    plan = service.plan_window(d50, horizon_s=10.0, clock=lambda: 100.0)
    assert not plan.solved and plan.status is PlanStatus.INFEASIBLE
    assert plan.window is not None and plan.window["earliest_start_s"] == 100.0
    assert plan.window["attempts"] == []
    assert plan.start_offset_s >= 100.0
    assert "starts 100.0-110.0 s" in plan.status_text


def test_plan_window_with_a_clock_past_every_candidate_attempts_nothing(service, d50) -> None:
    """The clock reads 0 when the starts are screened, then 1000 s: every candidate is past."""
    reads = itertools.chain([0.0], itertools.repeat(1000.0))
    plan = service.plan_window(d50, horizon_s=REVOLUTION_S, clock=lambda: next(reads))
    assert not plan.solved
    assert plan.window is not None and plan.window["attempts"] == []
    assert "no verified capture for starts 0.0-72.0 s" in plan.status_text


def test_plan_window_with_a_clock_past_every_candidate_says_so(service, d50) -> None:
    """The answer says why the starts worth solving were not attempted: the clock had passed
    them (the screen alone calls 50.0-56.4 s worth solving)."""
    reads = itertools.chain([0.0], itertools.repeat(1000.0))
    plan = service.plan_window(d50, horizon_s=REVOLUTION_S, clock=lambda: next(reads))
    assert plan.window is not None and plan.window["attempts"] == []
    assert re.search(r"\b(late|clock|passed|too late|already past)\b", plan.status_text), plan.status_text


def test_plan_window_with_a_fast_clock_stops_late_attempts(service, d50) -> None:
    """The clock starts at 30 s and every read adds 0.5 s: an attempt at ~50 s is overtaken."""
    reads = itertools.count(30.0, 0.5)
    last = [0.0]

    def clock() -> float:
        last[0] = next(reads)
        return last[0]

    plan = service.plan_window(d50, horizon_s=REVOLUTION_S, clock=clock)
    assert plan.window is not None
    assert plan.window["earliest_start_s"] >= 30.0
    attempts = plan.window["attempts"]
    assert attempts, plan.status_text
    assert attempts[0]["status"] == "late", attempts
    assert "could no longer be ready before its start" in attempts[0]["text"]
    assert all(a["start_offset_s"] >= plan.window["earliest_start_s"] for a in attempts)
    # no start in the past answered as solved
    assert not (plan.solved and plan.start_offset_s <= last[0]), (plan.start_offset_s, last[0])
    if all(a["status"] == "late" for a in attempts):
        assert plan.status is PlanStatus.LATE, plan.status_text


@pytest.mark.slow
def test_plan_window_after_a_late_attempt_expects_more_time(service, d50) -> None:
    """A live clock (wall time) 2.5 s before the window (starts 50.0-61.6 s) and a lead of
    0.5 s: the first attempt has ~1.5 s, less than a plan takes, and is stopped late; the next
    attempted start is then at least LATE_LEAD_GROWTH x what the first had + the finish margin
    after the clock, not the next start on the grid (which would be as late again)."""
    begun = time.monotonic()

    def clock() -> float:
        return 47.5 + (time.monotonic() - begun)

    finish = 0.8
    plan = service.plan_window(d50, horizon_s=20.0, clock=clock, lead_s=0.5, finish_s=finish)
    w = plan.window
    assert w is not None
    attempts = w["attempts"]
    assert attempts and attempts[0]["status"] == "late", attempts
    had = attempts[0]["start_offset_s"] - finish - attempts[0]["clock_begun_s"]
    assert had < 3.0  # it had too little time
    if len(attempts) > 1:
        stopped = attempts[0]["clock_begun_s"] + attempts[0]["duration_s"]
        if attempts[1]["continued_from_s"] is not None:  # stopped in step 2: continued from its iterate
            assert attempts[1]["continued_from_s"] == attempts[0]["start_offset_s"]
            assert attempts[1]["start_offset_s"] >= stopped + CONTINUE_LEAD_S - 0.3
        else:
            assert attempts[1]["start_offset_s"] >= stopped + LATE_LEAD_GROWTH * had + finish - 0.3
        for a, b in itertools.pairwise(attempts[1:]):  # a continuation is never continued
            assert not (a["continued_from_s"] is not None and b["continued_from_s"] is not None)
    assert w["lead_s"] >= LATE_LEAD_GROWTH * had + finish - 0.3
    assert not (plan.solved and plan.start_offset_s <= clock())


# -- 5. step 1's budget and starts -----------------------------------------------------------
@pytest.mark.parametrize("max_starts", [1, 2])
def test_step1_budget_answers_infeasible_naming_it(service, d50, max_starts: int) -> None:
    """At the D = 50 request's own instant the grasp point is ~50 s away: step 1 cannot be
    feasible within one iteration."""
    plan = service.plan(d50, max_starts=max_starts, step1_max_iter=1)
    assert plan.status is PlanStatus.INFEASIBLE, plan.status_text
    assert "step-1 iteration budget" in plan.status_text
    assert f"from {max_starts} start{'s' if max_starts > 1 else ''} " in plan.status_text
    assert len(plan.solve.tf_guesses) == max_starts
    assert plan.solve.step1_status == "Step1_Budget_Exhausted"
    assert plan.solve.step2_status == "not run"
    assert plan.solve.step1_s < 0.5


def test_planner_refuses_no_starts(service, d50) -> None:
    with pytest.raises(RequestError, match="max_starts"):
        service.planner.solve(d50, max_starts=0)


# -- 6. the command line ---------------------------------------------------------------------
def _t0_scenario(tmp_path: Path, chaser, paper_request, motion0, D: float, name: str, target_offset: np.ndarray | None = None) -> Path:
    """The paper's scenario file with state_time t0, at the instant D s before its start."""
    data = yaml.safe_load(SCENARIO.read_text())
    st = motion0.retimed(-D).state
    back = _chaser_before(chaser, paper_request, motion0, D)
    theta = math.atan2(back.q[3], back.q[2])
    data["name"] = name
    data["chaser"]["base_position"] = [float(back.q[0]), float(back.q[1]), 0.0]
    data["chaser"]["base_orientation"] = [0.0, 0.0, math.sin(theta / 2), math.cos(theta / 2)]
    data["chaser"]["q_arm0_deg"] = [float(a) for a in np.degrees(back.q[4:])]
    data["target"]["state_time"] = "t0"
    shift = np.zeros(3) if target_offset is None else target_offset
    data["target"]["com_position"] = [float(x) for x in np.asarray(st.com_position) + shift]
    data["target"]["orientation"] = [float(x) for x in st.orientation]
    data["target"]["angular_velocity_deg_s"] = [float(x) for x in np.degrees(st.angular_velocity)]
    data["target"]["com_velocity"] = [float(x) for x in st.com_velocity]
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.slow
def test_cli_window_finds_the_start(tmp_path: Path, chaser, paper_request, motion0, capsys) -> None:
    f = _t0_scenario(tmp_path, chaser, paper_request, motion0, 40.0, "d40")
    # the file is the case it means to be: arm at Eq. 13, the target 40 s before the paper's start
    req = request_from_scenario(load_scenario(f), chaser)
    assert np.degrees(req.q0[4:]) == pytest.approx([-60.0, 45.0, 45.0, -30.0], abs=1e-9)
    assert _target_mismatch(req.target_motion.retimed(40.0), motion0, 0.0)[0] <= 1e-9
    out = tmp_path / "plan.json"
    rc = cli_main(["plan", "--scenario", str(f), "--output", str(out), "--window-s", "120", "--quiet"])
    printed = capsys.readouterr().out
    assert rc == 0, printed
    data = json.loads(out.read_text())
    assert data["status"] == "solved"
    assert data["start_offset_s"] == pytest.approx(40.0, abs=0.5)
    assert data["window"]["horizon_s"] == pytest.approx(120.0, abs=1e-9)  # the chaser turns: the whole window
    assert re.search(r"start\s+: (\d+\.\d\d) s after the scenario's state time", printed)


def test_cli_window_target_never_in_reach(tmp_path: Path, chaser, paper_request, motion0, capsys) -> None:
    f = _t0_scenario(tmp_path, chaser, paper_request, motion0, 40.0, "far", FAR_OFFSET_M)
    rc = cli_main(["plan", "--scenario", str(f), "--output", str(tmp_path / "p.json"), "--window-s", "120", "--quiet"])
    captured = capsys.readouterr()
    assert rc == 3
    text = captured.out + captured.err
    assert "infeasible" in text
    assert re.search(r"diagnosis\s+: screen: out of reach for starts 0\.0-120\.0 s", text), text


def test_cli_window_refuses_a_negative_window(tmp_path: Path, chaser, paper_request, motion0, capsys) -> None:
    f = _t0_scenario(tmp_path, chaser, paper_request, motion0, 40.0, "neg")
    rc = cli_main(["plan", "--scenario", str(f), "--output", str(tmp_path / "p.json"), "--window-s", "-1", "--quiet"])
    assert rc == 2
    assert "--window-s" in capsys.readouterr().err
    assert not (tmp_path / "p.json").exists()


def test_cli_window_refuses_a_state_at_contact(tmp_path: Path, capsys) -> None:
    rc = cli_main(["plan", "--scenario", str(SCENARIO), "--output", str(tmp_path / "p.json"), "--window-s", "10", "--quiet"])
    assert rc == 2
    assert "state_time" in capsys.readouterr().err
    assert not (tmp_path / "p.json").exists()


def test_a_window_attempts_step_1_starts_from_the_reaching_guess(service, d50, screen50) -> None:
    """WINDOW_STEP1_FIRST_GUESS: a window attempt's first step-1 start is the reaching guess;
    a plan of the same start outside a window search starts from the planar chaser's own
    (coasting); any other name is refused."""
    from ff_planner.errors import RequestError

    said: list[str] = []
    planner = service._planner
    before = planner.progress
    planner.progress = said.append
    try:
        plan = service.plan_window(d50, earliest_start_s=50.0, horizon_s=2.0)
        assert plan.solved, plan.status_text
        window_first = next(m for m in said if m.startswith("step 1 ("))
        said.clear()
        cand = next(c for c in screen50.promising if c.offset_s >= 50.0)
        at = request_at(d50, cand.offset_s, ChaserCoast(service.chaser, d50).at(cand.offset_s), True)
        assert service.plan(at).solved
        plain_first = next(m for m in said if m.startswith("step 1 ("))
    finally:
        planner.progress = before
    assert window_first.endswith("reaching): min_torque, trapezoidal, 20 nodes ..."), window_first
    assert plain_first.endswith("coasting): min_torque, trapezoidal, 20 nodes ..."), plain_first
    with pytest.raises(RequestError, match="step1_first_guess"):
        planner.solve(at, step1_first_guess="straight")  # type: ignore[arg-type]
