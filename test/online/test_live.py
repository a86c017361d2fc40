"""The live policy without ROS (``ff_planner.online.live.LivePlanner``): which start each
job gets, and what the clock makes of its outcome. The planning service is a stand-in that
records what it was asked and answers with a plan of the status the test sets, on a clock
the test moves; requests, target propagation and horizons are the real ones."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest

from ff_planner.latency import LatencyAllowance
from ff_planner.online.jobs import Job
from ff_planner.online.live import LivePlanner, finish_margin
from ff_planner.online.params import NodeConfig, defaults
from ff_planner.request import CaptureRequest, TargetEstimate
from ff_planner.service import FINISH_MARGIN_S
from ff_planner.status import PlanStatus
from ff_planner.window_search import STEP1_MAX_ITER


@dataclass
class FakePlan:
    status: PlanStatus
    status_text: str = ""
    tf: float = 8.0
    start_offset_s: float = 0.0
    window: dict[str, Any] | None = None
    chaser_start: Any = None

    @property
    def solved(self) -> bool:
        return self.status is PlanStatus.SOLVED

    @property
    def stretched(self) -> bool:
        return bool((self.window or {}).get("stretched"))


@dataclass
class Clock:
    now: float = 100.0

    def __call__(self) -> float:
        return self.now


@dataclass
class FakeService:
    chaser: Any
    clock: Clock
    answer: FakePlan = field(default_factory=lambda: FakePlan(PlanStatus.SOLVED))
    takes_s: float = 1.0
    calls: list[tuple[str, CaptureRequest, dict[str, Any]]] = field(default_factory=list)
    during: Callable[[dict[str, Any]], None] | None = None
    warmed_stretch: bool = False

    def warm_up(self, stretch: bool = False) -> float:
        self.warmed_stretch = stretch
        return 0.0

    def reconfigure(self, *_: Any, **__: Any) -> None:
        pass

    def close(self) -> None:
        pass

    def cancel(self) -> None:
        pass

    def _solve(self, kind: str, request: CaptureRequest, kwargs: dict[str, Any]) -> FakePlan:
        self.calls.append((kind, request, kwargs))
        self.clock.now += self.takes_s
        if self.during is not None:
            self.during(kwargs)
        return dataclasses.replace(self.answer)

    def plan(self, request: CaptureRequest, **kwargs: Any) -> FakePlan:
        return self._solve("plan", request, kwargs)

    def plan_window(self, request: CaptureRequest, **kwargs: Any) -> FakePlan:
        return self._solve("window", request, kwargs)


@pytest.fixture
def rig(planar_chaser):
    clock = Clock()
    box: dict[str, FakeService] = {}

    def make(chaser: Any, settings: Any, **_: Any) -> FakeService:
        box["service"] = FakeService(chaser, clock)
        return box["service"]

    live = LivePlanner(planar_chaser, clock, latency=LatencyAllowance(2.0), make_service=make)
    live.ensure_service(_cfg())
    return live, box["service"], clock


def _cfg(**changes: Any) -> NodeConfig:
    return NodeConfig({**defaults(), **changes})


def _estimate(stamp_s: float) -> Job:
    spin = np.radians([0.0, 0.0, -5.0])
    state = TargetEstimate(stamp_s, np.array([2.0, 0.0, 0.0]), np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), spin)
    return Job("estimate", state)


def test_an_estimate_searches_the_window_from_now_with_the_allowance_as_lead(rig) -> None:
    live, service, clock = rig
    cfg = _cfg(chaser_state_source="assumed", latency_allowance_s=2.0, learn_latency_allowance=False)
    service.answer = FakePlan(PlanStatus.SOLVED, start_offset_s=12.0)
    outcome = live.plan(_estimate(99.5), cfg, None)
    (kind, request, kwargs), = service.calls
    assert kind == "window" and outcome.mode == "window"
    assert kwargs["lead_s"] == 2.0 and kwargs["finish_s"] == finish_margin(2.0) == min(FINISH_MARGIN_S, 1.0)
    assert kwargs["earliest_start_s"] == 0.0 and kwargs["horizon_s"] == pytest.approx(72.0)  # one revolution at 5 deg/s
    assert kwargs["clock"]() == pytest.approx(1.0)  # the search's clock: s after its time base (100 s), now 101 s
    # the target was propagated from its stamp to the time base, 0.5 s at -5 deg/s
    yaw = 2 * math.atan2(request.target_state.orientation[2], request.target_state.orientation[3])
    assert yaw == pytest.approx(np.radians(-2.5), abs=1e-9)
    assert outcome.publish and outcome.start_s == pytest.approx(112.0)
    assert live.executing is not None and live.executing.latest.start_s == pytest.approx(112.0) and live.warm_plan is outcome.plan


def test_a_newer_estimate_plans_the_published_window_again_warm(rig) -> None:
    live, service, clock = rig
    cfg = _cfg(chaser_state_source="assumed", latency_allowance_s=2.0, learn_latency_allowance=False)
    service.answer = FakePlan(PlanStatus.SOLVED, start_offset_s=20.0)
    first = live.plan(_estimate(100.0), cfg, None)
    clock.now = 105.0
    second = live.plan(_estimate(105.0), cfg, None)
    kind, request, kwargs = service.calls[-1]
    assert kind == "plan" and second.mode == "same window" and second.start_s == first.start_s == pytest.approx(120.0)
    assert kwargs["warm_start"] is first.plan and kwargs["stretched"] is False  # not stretched: the settings' step 2
    assert service.warmed_stretch  # the node's service loads the stretched step 2 with the others
    # the window search's step-1 settings, should the warm start fail
    assert kwargs["step1_max_iter"] == STEP1_MAX_ITER and kwargs["step1_first_guess"] == "reaching"
    # its stop: a plan that can no longer be ready before the window's start
    clock.now = 120.0 - finish_margin(2.0) + 1e-3
    assert kwargs["should_stop"]()
    # within the allowance of that start, estimates are held (the published plan goes on)
    clock.now = 119.0
    assert live.holding(cfg, clock.now) and not live.holding(cfg, 130.0)


def test_a_stretched_window_is_planned_again_with_its_own_bound_and_stays_stretched(rig) -> None:
    live, service, clock = rig
    cfg = _cfg(chaser_state_source="assumed", latency_allowance_s=2.0, learn_latency_allowance=True, stretch_tf_max_s=90.0)
    service.answer = FakePlan(PlanStatus.SOLVED, tf=70.0, start_offset_s=70.0, window={"stretched": True})
    first = live.plan(_estimate(100.0), cfg, None)
    assert service.calls[-1][2]["stretch_tf_max_s"] == 90.0 and service.calls[-1][1].tf_max_s == 60.0  # short ones: 60 s
    service.answer = FakePlan(PlanStatus.SOLVED, tf=70.0)  # a plain re-plan, as service.plan returns it
    for now in (105.0, 110.0):  # a re-plan of a re-plan too
        clock.now = now
        again = live.plan(_estimate(now), cfg, None)
        kind, request, kwargs = service.calls[-1]
        assert kind == "plan" and again.mode == "same window" and again.start_s == first.start_s
        assert request.tf_max_s == 90.0 and again.plan.stretched  # its bound, and still no latency to learn
        assert kwargs["stretched"] is True  # and its step 2 (settings.stretch_key)
    assert live.latency.recent_s == ()


def test_a_plan_ready_after_its_start_is_late_and_not_published(rig) -> None:
    live, service, clock = rig
    cfg = _cfg(chaser_state_source="assumed", capture_window_s=0.0, latency_allowance_s=2.0, learn_latency_allowance=False)
    service.takes_s = 3.0  # begun at 100 s for a start at 102 s
    outcome = live.plan(_estimate(100.0), cfg, None)
    assert outcome.mode == "fixed start" and outcome.start_s == pytest.approx(102.0)
    assert outcome.plan.status is PlanStatus.LATE and not outcome.publish
    assert "after its start" in outcome.plan.status_text and live.executing is None and live.warm_plan is None
    service.takes_s = 1.0
    assert live.plan(_estimate(101.0), cfg, None).publish  # 1 s is in time


def test_a_solve_stopped_by_the_clock_is_answered_late(rig) -> None:
    live, service, clock = rig
    cfg = _cfg(chaser_state_source="assumed", capture_window_s=0.0, latency_allowance_s=2.0, learn_latency_allowance=False)
    service.answer = FakePlan(PlanStatus.CANCELLED, "stopped")

    def overrun(kwargs: dict[str, Any]) -> None:
        assert kwargs["should_stop"]()  # the clock is past the start minus the finish margin

    service.takes_s, service.during = 2.0, overrun
    outcome = live.plan(_estimate(100.0), cfg, None)
    assert outcome.plan.status is PlanStatus.LATE and "could no longer be ready" in outcome.plan.status_text


def test_a_fixed_start_waits_for_the_stamp_plus_delay(rig) -> None:
    live, service, clock = rig
    cfg = _cfg(chaser_state_source="assumed", capture_window_s=0.0, start_delay_s=30.0, latency_allowance_s=2.0)
    outcome = live.plan(_estimate(100.0), cfg, None)
    assert outcome.start_s == pytest.approx(130.0)
    (kind, _, kwargs), = service.calls
    assert kind == "plan" and kwargs["warm_start"] is None  # nothing solved before


def test_a_superseded_or_cancelled_goal_is_not_published(rig) -> None:
    live, service, clock = rig
    cfg = _cfg(chaser_state_source="assumed", latency_allowance_s=2.0)
    service.answer = FakePlan(PlanStatus.SOLVED, start_offset_s=30.0)
    goal = dataclasses.replace(_estimate(100.0), kind="goal")
    service.during = lambda _kwargs: goal.supersede()  # a newer goal came while it was planned
    outcome = live.plan(goal, cfg, None)
    assert outcome.plan.status is PlanStatus.SUPERSEDED and not outcome.publish and live.executing is None
    cancelled = dataclasses.replace(_estimate(100.0), kind="goal")
    service.during = lambda _kwargs: cancelled.stop.set()
    outcome = live.plan(cancelled, cfg, None)
    assert outcome.plan.status is PlanStatus.CANCELLED and "after it was solved" in outcome.plan.status_text


def test_a_plan_solved_after_the_node_stopped_serving_is_not_published(rig) -> None:
    live, service, clock = rig
    service.answer = FakePlan(PlanStatus.SOLVED, start_offset_s=30.0)
    outcome = live.plan(_estimate(100.0), _cfg(chaser_state_source="assumed"), None, serving=lambda: False)
    assert outcome.plan.status is PlanStatus.CANCELLED and not outcome.publish and live.executing is None


def test_only_solved_unstretched_plans_teach_the_allowance(rig) -> None:
    live, service, clock = rig
    cfg = _cfg(chaser_state_source="assumed", latency_allowance_s=2.0, learn_latency_allowance=True, max_latency_allowance_s=10.0)
    service.takes_s = 4.0
    service.answer = FakePlan(PlanStatus.INFEASIBLE)
    live.plan(_estimate(clock.now), cfg, None)
    assert live.latency.recent_s == ()
    service.answer = FakePlan(PlanStatus.SOLVED, start_offset_s=60.0, window={"stretched": True})
    live.plan(_estimate(clock.now), cfg, None)
    assert live.latency.recent_s == ()
    live.executing = None
    service.answer = FakePlan(PlanStatus.SOLVED, start_offset_s=60.0)
    live.plan(_estimate(clock.now), cfg, None)
    assert live.latency.recent_s == (4.0,) and live.latency.allowance_s() == pytest.approx(5.0)  # 1.25 x 4 s


def test_tracking_needs_the_measured_chaser(rig) -> None:
    live, service, clock = rig
    cfg = _cfg(chaser_state_source="assumed", tracking_rate_hz=2.0, latency_allowance_s=2.0)
    service.answer = FakePlan(PlanStatus.SOLVED, start_offset_s=5.0)
    live.plan(_estimate(100.0), cfg, None)
    clock.now = 106.0  # executing: started at 105 s, contact at 113 s
    assert live.tracking(cfg, clock.now) and live.replan_period_s(cfg, clock.now) == 0.5
    from ff_planner.errors import RefusedInput

    with pytest.raises(RefusedInput, match="chaser_state_source: measured"):
        live.plan(_estimate(106.0), cfg, None)
    assert not live.tracking(cfg, 114.0) and live.replan_period_s(cfg, 114.0) == cfg["min_replan_period_s"]


def test_a_structural_change_rebuilds_and_forgets_the_plans(rig) -> None:
    live, service, clock = rig
    cfg = _cfg(chaser_state_source="assumed")
    service.answer = FakePlan(PlanStatus.SOLVED, start_offset_s=30.0)
    live.plan(_estimate(100.0), cfg, None)
    changed = _cfg(chaser_state_source="assumed", nodes=24)
    assert live.structure_stale(changed) and not live.structure_stale(cfg)
    assert live.rebuild(changed) is None
    assert not live.structure_stale(changed) and live.executing is None and live.warm_plan is None
