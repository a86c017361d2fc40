"""The window search (PlanningService.plan_window): starts found, stretched approaches, reach checks, clocks and late attempts."""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import re
import time
from pathlib import Path

import numpy as np
import pytest
from window_cases import (
    REVOLUTION_S,
    _earlier,
    _far,
    _same_rotation,
    _target_mismatch,
)

from ff_planner.chaser_state import ChaserState, propagate
from ff_planner.errors import RequestError
from ff_planner.momentum import preload_base_velocity
from ff_planner.plan import Plan
from ff_planner.planner import default_tf_guess
from ff_planner.progress import Progress
from ff_planner.status import PlanStatus
from ff_planner.window import (
    CONTINUE_LEAD_S,
    LATE_LEAD_GROWTH,
    RATE_NEED_MAX,
    REACH_MISS_M,
    RETRY_STEP_S,
    reach_check_tfs,
    request_at,
    window_horizon_s,
)
from ff_planner.window_screen import ChaserCoast, screen_starts
from ff_planner.window_search import _VerdictBudget, attempt_options


@pytest.mark.slow
def test_plan_window_finds_a_start_more_than_one_revolution_out(service, chaser, paper_request, motion0) -> None:
    """Described 100 s before the paper's start (the scene repeats after ~144 s, not after the
    target's 72 s revolution: the base turned 181 deg by then): the 120 s window finds it."""
    req = _earlier(chaser, paper_request, motion0, 100.0)
    plan = service.plan_window(req, horizon_s=window_horizon_s(req, 120.0))
    assert plan.status is PlanStatus.SOLVED, plan.status_text
    assert plan.start_offset_s == pytest.approx(100.0, abs=0.5)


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


# -- 3. plan_window on the D = 50 case -------------------------------------------------------
def test_plan_window_finds_the_papers_start(plan50, d50) -> None:
    assert plan50.status is PlanStatus.SOLVED, plan50.status_text
    assert not plan50.stretched and plan50.window is not None and plan50.window["stretch_starts"] == []
    assert plan50.solve.clearance_rows == "pairs"  # a short approach: the paper's rows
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
    """A live clock (wall time) 1.3 s before the window (starts 50.0-61.6 s) and a lead of
    0.5 s: the first attempt has ~0.5 s, less than a plan takes, and is stopped late (with
    1.7 s it solved in a fresh clone on a quiet machine, 2026-12-24); the next
    attempted start is then at least LATE_LEAD_GROWTH x what the first had + the finish margin
    after the clock, not the next start on the grid (which would be as late again)."""
    begun = time.monotonic()

    def clock() -> float:
        return 48.7 + (time.monotonic() - begun)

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


def test_an_unconverged_window_attempt_is_answered_without_sampling(service, d50) -> None:
    """``verify_unsolved=False`` (a window attempt's, ``attempt_options``): a step 1 stopped by
    its budget is answered with one sample, the same status, text and most violated rows; by
    default the stopped iterate is sampled and verified."""
    assert attempt_options(False)["verify_unsolved"] is False
    quick = service.plan(d50, max_starts=1, step1_max_iter=1, verify_unsolved=False)
    full = service.plan(d50, max_starts=1, step1_max_iter=1)
    assert quick.status is full.status is PlanStatus.INFEASIBLE
    assert quick.status_text == full.status_text and quick.diagnosis == full.diagnosis
    assert any("violated by" in d for d in quick.diagnosis), quick.diagnosis
    assert len(quick.t) == 1 and len(full.t) > 1
    assert quick.solve.step1_status == full.solve.step1_status == "Step1_Budget_Exhausted"


def test_planner_refuses_no_starts(service, d50) -> None:
    with pytest.raises(RequestError, match="max_starts"):
        service.planner.solve(d50, max_starts=0)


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


# -- 6. the verdict budget --------------------------------------------------------------------
def test_the_verdict_budget_answers_a_window_the_solver_cannot_capture_at_once(service, d50) -> None:
    """The arm's torques at 1 % of the URDF's: the screen (reach, rates) finds the paper's
    window worth solving, IPOPT cannot capture it (measured without the budget: 2 attempts,
    5.2 s, no step 1 converged). With a budget of 1 step-1 iteration,
    the first attempt runs both its starts (it always does) and no other is begun; the answer
    names the budget and what blocked the attempt (IPOPT's verdict, the most violated rows)."""
    weak = dataclasses.replace(d50, tau_limit=np.asarray(service.chaser.tau_arm_limit) * 0.01)
    plan = service.plan_window(weak, horizon_s=REVOLUTION_S, verdict_iterations=1)
    assert plan.status is PlanStatus.INFEASIBLE, plan.status_text
    w = plan.window or {}
    assert w["verdict_expired"] is True and w["verdict_iterations"] == 1
    assert len(w["attempts"]) == 1, w["attempts"]
    assert len(plan.solve.tf_guesses) == 2  # both step-1 starts of the first attempt ran
    assert "the last attempt: trapezoidal (min_torque) step: " in plan.status_text and "the most violated: " in plan.status_text
    assert "no step 1 converged within the verdict budget (1 step-1 iterations): the later starts were not tried" in plan.status_text


def test_a_converged_step_1_lifts_the_verdict_budget() -> None:
    """_VerdictBudget on made-up progress reports: step-1 iterations count, other stages' do
    not; past the limit a step 1 is stopped once the budget is armed (after the first attempt); once a step 2 follows a step 1 (that step
    1 converged) nothing is stopped; a warm step 2 before any step 1 lifts nothing; the
    caller's sink hears every report, and one that raises is dropped."""
    heard: list[str] = []

    def report(stage: str, iteration: int = 0) -> Progress:
        return Progress(stage, iteration, math.nan, 0.0)

    budget = _VerdictBudget(3, lambda p: heard.append(p.stage))
    budget.sink(report("step 2 (warm start)"))
    budget.sink(report("step 2 (warm start)", 1))
    budget.sink(report("step 1"))
    budget.sink(report("step 1", 1))
    budget.sink(report("step 1", 2))
    budget.sink(report("step 1", 3))
    assert budget.used == 3 and not budget.spent() and not budget.stops_step1()  # the first attempt runs on
    budget.armed = True  # a second attempt
    budget.sink(report("step 1"))
    assert budget.spent() and budget.stops_step1() and budget.expired
    assert heard == ["step 2 (warm start)"] * 2 + ["step 1"] * 5

    lifted = _VerdictBudget(3, None)
    lifted.armed = True
    for k in range(3):
        lifted.sink(report("step 1", k))
    lifted.sink(report("step 2"))
    for k in range(1, 5):
        lifted.sink(report("step 1", k))  # a later attempt's step 1: not counted against it
    assert not lifted.spent() and not lifted.stops_step1() and not lifted.expired

    def loud(_p: Progress) -> None:
        raise RuntimeError("a caller's sink that raises")

    dropped = _VerdictBudget(None, loud)
    dropped.sink(report("step 1", 1))  # does not raise: dropped
    assert not dropped.spent() and not dropped.stops_step1()


@pytest.mark.parametrize("bad", [0, -1, 2.5, True])
def test_plan_window_refuses_a_bad_verdict_budget(service, d50, bad) -> None:
    with pytest.raises(RequestError, match="verdict_iterations"):
        service.plan_window(d50, horizon_s=REVOLUTION_S, verdict_iterations=bad)
